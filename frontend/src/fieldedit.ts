// The field editor (issue 12, item 7): a stored field's whole boundary as corners to drag over
// the map (mouse, pen or touch: pointer events; or the keyboard), its no-go zones (ponds, power
// poles: drawn point by point on the map, their points dragged like the corners), its headland
// width and row bearing. Every change is previewed by the server (POST /api/fields/{id}/preview:
// headlands, rows and the pass plan, in the field's frame, drawn live; at most ~4 a second while
// a point is dragged, and once more when it is let go). A change the server cannot make a field
// of shows its reason and keeps the edit and the last good preview. "Save as new version" stores
// the edit as a new field (POST /api/fields/{id}/versions): runs keep pointing at the version
// they drove.
import { errorDetail, type FieldEdit } from "./api/client";
import { bearingText, fieldShape, headlandText, type Console } from "./console";
import { nearestOnSegment, pointInRing, type XY } from "./map";
import type { FieldDetail } from "./types";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
/** The least time between two previews while a point is dragged (~4 a second). */
const PREVIEW_INTERVAL_MS = 250;
/** How near an edge a click must be to add a point there (screen pixels). */
const EDGE_PICK_PX = 8;
/** How near the first point of a zone being drawn a click must be to close it (screen pixels). */
const CLOSE_PICK_PX = 10;
/** A click this near the zone's last point adds none (the second click of a double-click). */
const SAME_POINT_PX = 4;
/** A boundary and a no-go zone each keep at least three points. */
const MIN_POINTS = 3;
/** Arrow keys move the selected point this far (m); with Shift, BIG_STEP_M. */
const STEP_M = 0.5;
const BIG_STEP_M = 5;

/** A point of the edit: a boundary corner (zone null) or point i of no-go zone `zone`. */
type Vertex = { zone: number | null; i: number };

export class FieldEditor {
  /** The stored field being edited (null: the editor is closed). */
  field: FieldDetail | null = null;
  /** The boundary as edited, field-frame metres, no closing vertex. */
  outline: XY[] = [];
  /** The boundary corner selected. */
  selected: number | null = null;
  /** The no-go zones as edited (field frame, no closing vertex), all sent with every preview. */
  zones: XY[][] = [];
  /** The zone selected ("delete zone"), and its point selected, if one is. */
  zone: number | null = null;
  zonePoint: number | null = null;
  /** The points of the no-go zone being drawn (null: none is). */
  drawing: XY[] | null = null;
  /** The server's last good preview of the edit: what the map shows. */
  preview: FieldDetail | null = null;
  /** Preview requests sent since the editor opened (tests read it). */
  previews = 0;
  private inflight = false;
  /** An edit not previewed yet, and whether it should go without waiting out the interval. */
  private wanted = false;
  private urgent = false;
  private lastSent = -Infinity;
  private timer: number | null = null;
  private drag: { v: Vertex; pointer: number; offset: XY; moved: boolean } | null = null;
  private handles: HTMLButtonElement[] = [];
  private zoneHandles: HTMLButtonElement[][] = [];
  /** The bearing input as prefilled: unchanged, the field's own rows are kept (null is sent). */
  private bearingStart = "";

  constructor(private app: Console) {
    $("field-edit").addEventListener("click", () => void app.act(() => this.open()));
    $("edit-cancel").addEventListener("click", () => void app.act(() => this.cancel()));
    $("edit-save").addEventListener("click", () => void this.save());
    $("edit-delete").addEventListener("click", () => this.removeSelected());
    $("edit-add").addEventListener("click", () => {
      if (this.zone != null) this.addAfter({ zone: this.zone, i: this.zonePoint ?? this.zones[this.zone].length - 1 });
      else this.addAfter({ zone: null, i: this.selected ?? this.outline.length - 1 });
    });
    $("edit-zone-draw").addEventListener("click", () => { if (this.drawing) this.closeZone(); else this.drawZone(); });
    $("edit-zone-cancel").addEventListener("click", () => this.cancelZone());
    $("edit-zone-delete").addEventListener("click", () => this.deleteZone(this.zone));
    for (const id of ["edit-headland", "edit-bearing"]) $(id).addEventListener("input", () => this.changed(false));
    document.addEventListener("keydown", (e) => {
      if (!this.field) return;
      const typing = e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement || e.target instanceof HTMLTextAreaElement;
      if (this.drawing && e.key === "Escape") { e.preventDefault(); this.cancelZone(); return; }
      // preventDefault: a focused button ("close zone") is not pressed as well.
      if (this.drawing && e.key === "Enter" && !typing) { e.preventDefault(); this.closeZone(); return; }
      if (!typing && !this.drawing && (e.key === "Delete" || e.key === "Backspace")) { e.preventDefault(); this.removeSelected(); }
    });
  }

  /** Open the editor on the field shown in the mission panel. */
  async open() {
    const id = this.app.field?.id;
    if (id == null) throw new Error("no field to edit: import or survey one first");
    if (this.app.frame?.run_id != null) throw new Error("a run is in progress: edit the field when it has ended");
    const d = await this.app.must(this.app.api.GET("/api/fields/{field_id}", { params: { path: { field_id: id } } }));
    this.field = d;
    this.preview = d;
    this.outline = d.edit.outline.map((p) => [p[0], p[1]] as XY);
    this.zones = d.edit.no_go.map((z) => z.map((p) => [p[0], p[1]] as XY));
    this.selected = this.zone = this.zonePoint = null;
    this.drawing = null;
    this.previews = 0;
    this.app.editing = true;
    const e = d.edit;
    $<HTMLInputElement>("edit-headland").value = e.headland_width_m != null ? String(e.headland_width_m) : "";
    const bearing = $<HTMLInputElement>("edit-bearing");
    this.bearingStart = e.guidance ? "" : String(Number(bearingText(e.row_bearing_deg)));
    bearing.value = this.bearingStart;
    bearing.placeholder = e.guidance ? `guidance line (${bearingText(e.row_bearing_deg)}°)` : "the field's rows";
    $("edit-bearing-hint").textContent = (e.headland_width_m == null
      ? "The headlands were surveyed: give a headland width to derive them from the boundary. " : "") +
      (e.guidance ? "Empty: the rows follow the file's guidance line." : `Rows now at ${bearingText(e.row_bearing_deg)}° from north; change it to turn them.`);
    $("edit-title").textContent = `${d.name} (version ${d.version})`;
    $<HTMLInputElement>("edit-name").value = "";
    $("editor").hidden = false;
    $<HTMLButtonElement>("field-edit").disabled = true;
    this.error(null);
    this.app.map.preview = null;
    this.app.clearRoute();
    this.app.map.field = fieldShape(d);
    this.status(d);
    this.render();
    $<HTMLInputElement>("follow").checked = this.app.map.follow = false;
    this.app.map.fit(this.outline, 1.4);
    $<HTMLInputElement>("edit-headland").focus();
  }

  /** Close without saving: the stored field is shown again. */
  async cancel() {
    const id = this.field?.id;
    this.close();
    if (id != null) await this.app.showField(id, false);
  }

  /** Another field is being shown: the edit is let go (nothing was stored). */
  abandon() {
    if (this.field) this.close();
  }

  private close() {
    this.field = null;
    this.preview = null;
    this.outline = [];
    this.zones = [];
    this.selected = this.zone = this.zonePoint = null;
    this.drawing = null;
    this.drag = null;
    this.wanted = this.urgent = false;
    if (this.timer != null) { clearTimeout(this.timer); this.timer = null; }
    this.app.editing = false;
    $("editor").hidden = true;
    $<HTMLButtonElement>("field-edit").disabled = false;
    this.app.gateStart();
    this.render();
  }

  /** Store the edit as the field's next version, and select it in the console. */
  private async save() {
    const field = this.field;
    if (!field) return;
    if (this.drawing) { this.error("close the no-go zone being drawn (Enter), or cancel it (Escape), before saving"); return; }
    const body = this.body();
    if (typeof body === "string") { this.error(body); return; }
    const name = $<HTMLInputElement>("edit-name").value.trim();
    const btn = $<HTMLButtonElement>("edit-save");
    btn.disabled = true;
    try {
      const r = await this.app.api.POST("/api/fields/{field_id}/versions", {
        params: { path: { field_id: field.id } }, body: { ...body, ...(name ? { name } : {}) },
      });
      if (!r.data) { this.error(errorDetail(r.error, r.response)); return; }
      const saved = r.data;
      this.close();
      await this.app.act(async () => {
        await this.app.loadFields(saved.id);
        this.app.say(`field ${saved.name} saved (id ${saved.id}, ${saved.passes} passes, version ${saved.version}); ${field.name} is kept`, true);
      });
    } catch (e) {
      this.error((e as Error).message);
    } finally {
      btn.disabled = false;
    }
  }

  // --- the edit and its preview ----------------------------------------------------------

  /** The edit as the server takes it, or why there is none yet. */
  private body(): FieldEdit | string {
    const w = $<HTMLInputElement>("edit-headland").value.trim();
    if (w === "") return "give a headland width (m) to preview the field";
    const b = $<HTMLInputElement>("edit-bearing").value.trim();
    return {
      outline: this.outline.map((p) => [p[0], p[1]]),
      // Always all of them ([] when none is left): null would keep the stored field's.
      no_go: this.zones.map((z) => z.map((p) => [p[0], p[1]])),
      headland_width_m: Number(w),
      row_bearing_deg: b === "" || b === this.bearingStart ? null : Number(b),
    };
  }

  /** The edit changed: redraw it, and preview it (now, or when the interval has passed). */
  private changed(now: boolean) {
    if (!this.field) return;
    this.render();
    this.wanted = true;
    this.urgent ||= now;
    this.pump();
  }

  private pump() {
    if (!this.wanted || this.inflight || !this.field) return;
    const wait = this.urgent ? 0 : this.lastSent + PREVIEW_INTERVAL_MS - performance.now();
    if (wait > 0) {
      this.timer ??= window.setTimeout(() => { this.timer = null; this.pump(); }, wait);
      return;
    }
    if (this.timer != null) { clearTimeout(this.timer); this.timer = null; }
    void this.send();
  }

  /** One preview at a time, of the edit as it is when it goes; a newer edit waits for it. */
  private async send() {
    const field = this.field!;
    const body = this.body();
    this.wanted = this.urgent = false;
    if (typeof body === "string") { this.error(body); return; }
    this.inflight = true;
    this.lastSent = performance.now();
    this.previews++;
    try {
      const r = await this.app.api.POST("/api/fields/{field_id}/preview", { params: { path: { field_id: field.id } }, body });
      if (this.field !== field) return; // closed meanwhile
      if (r.data) this.show(r.data);
      else this.error(errorDetail(r.error, r.response));
    } catch (e) {
      if (this.field === field) this.error(`preview failed: ${(e as Error).message}`);
    } finally {
      this.inflight = false;
      this.pump();
    }
  }

  private show(d: FieldDetail) {
    this.preview = d;
    this.app.map.field = fieldShape(d);
    this.app.map.changed();
    this.status(d);
    this.error(null);
  }

  private status(d: FieldDetail) {
    $("edit-passes").textContent = String(d.summary.passes);
    $("edit-cells").textContent = String(d.summary.cells);
    $("edit-cells-unit").textContent = d.summary.cells === 1 ? "cell" : "cells";
    $("edit-area").textContent = d.summary.main_area_m2.toFixed(0);
    $("edit-layout").textContent = headlandText(d.summary.headlands);
  }

  private error(text: string | null) {
    const el = $("edit-error");
    el.hidden = !text;
    el.textContent = text ?? "";
  }

  // --- corners and zone points -------------------------------------------------------------

  private ring(v: Vertex): XY[] {
    return v.zone == null ? this.outline : this.zones[v.zone];
  }

  /** Select a boundary corner or a zone's point (null: nothing); a zone's point selects its zone. */
  private select(v: Vertex | null) {
    this.selected = v && v.zone == null ? v.i : null;
    this.zone = v?.zone ?? null;
    this.zonePoint = v && v.zone != null ? v.i : null;
    this.render();
  }

  private selectZone(z: number | null) {
    this.selected = null;
    this.zone = z;
    this.zonePoint = null;
    this.render();
  }

  private handleOf(v: Vertex): HTMLButtonElement | undefined {
    return v.zone == null ? this.handles[v.i] : this.zoneHandles[v.zone]?.[v.i];
  }

  /** Delete or Backspace, "delete corner": the selected point goes; a selected zone (no point selected) goes whole. */
  private removeSelected() {
    if (this.selected != null) this.remove({ zone: null, i: this.selected });
    else if (this.zone != null && this.zonePoint != null) this.remove({ zone: this.zone, i: this.zonePoint });
    else if (this.zone != null) this.deleteZone(this.zone);
  }

  /** Delete a corner or a zone's point (never below three). */
  private remove(v: Vertex) {
    if (!this.field) return;
    const ring = this.ring(v);
    if (ring.length <= MIN_POINTS) {
      this.note(v.zone == null ? `a field needs at least ${MIN_POINTS} corners` : `a no-go zone needs at least ${MIN_POINTS} points: "delete zone" removes it`);
      return;
    }
    ring.splice(v.i, 1);
    const next = { zone: v.zone, i: Math.min(v.i, ring.length - 1) };
    this.select(next);
    this.changed(true);
    this.handleOf(next)?.focus();
  }

  /** Add a point in the middle of the edge from point v to the next. */
  private addAfter(v: Vertex) {
    if (!this.field) return;
    const ring = this.ring(v);
    const a = ring[v.i], b = ring[(v.i + 1) % ring.length];
    this.insert({ zone: v.zone, i: v.i + 1 }, [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]);
  }

  private insert(v: Vertex, p: XY) {
    this.ring(v).splice(v.i, 0, p);
    this.select(v);
    this.changed(true);
    this.handleOf(v)?.focus();
  }

  /** A click on the map (mission tab): the next point of a zone being drawn (its first point
   * closes it); else on an edge a point is added there, inside a zone the zone is selected. */
  click(x: number, y: number): boolean {
    if (!this.field) return false;
    const px = this.app.map.view.scale;
    if (this.drawing) {
      const pts = this.drawing, first = pts[0], last = pts[pts.length - 1];
      if (pts.length >= MIN_POINTS && Math.hypot(x - first[0], y - first[1]) * px <= CLOSE_PICK_PX) this.closeZone();
      else if (!last || Math.hypot(x - last[0], y - last[1]) * px > SAME_POINT_PX) { pts.push([x, y]); this.render(); }
      return true;
    }
    // The zones' edges first: a zone lies inside the boundary, and is the smaller target.
    const rings: [number | null, XY[]][] = [...this.zones.map((z, k): [number, XY[]] => [k, z]), [null, this.outline]];
    for (const [zone, ring] of rings) {
      const n = ring.length;
      let best: { v: Vertex; p: XY; d: number } | null = null;
      for (let i = 0; i < n; i++) {
        const p = nearestOnSegment([x, y], ring[i], ring[(i + 1) % n]);
        const d = Math.hypot(p[0] - x, p[1] - y);
        if (!best || d < best.d) best = { v: { zone, i: i + 1 }, p, d };
      }
      if (best && best.d * px <= EDGE_PICK_PX) { this.insert(best.v, best.p); return true; }
    }
    const inside = this.zones.findIndex((z) => pointInRing([x, y], z));
    this.selectZone(inside >= 0 ? inside : null);
    return inside >= 0;
  }

  /** A double-click on the map: it closes the zone being drawn (its clicks added the last point). */
  doubleClick() {
    if (this.field && this.drawing) this.closeZone();
  }

  // --- no-go zones -----------------------------------------------------------------------------

  /** Start drawing a no-go zone: each click on the map is its next point. */
  private drawZone() {
    if (!this.field) return;
    this.selected = this.zone = this.zonePoint = null;
    this.drawing = [];
    this.error(null);
    this.render();
  }

  /** Close the zone being drawn (three points or more): it joins the edit and is previewed. */
  private closeZone() {
    const pts = this.drawing;
    if (!pts) return;
    if (pts.length < MIN_POINTS) { this.note(`a no-go zone needs at least ${MIN_POINTS} points: click on the map to add them`); return; }
    this.drawing = null;
    this.zones.push(pts);
    this.selectZone(this.zones.length - 1);
    this.changed(true);
  }

  /** Drop the zone being drawn (Escape). */
  private cancelZone() {
    if (!this.drawing) return;
    this.drawing = null;
    this.render();
  }

  /** "Delete zone": the selected zone leaves the edit. */
  private deleteZone(z: number | null) {
    if (z == null || !this.field || !this.zones[z]) return;
    this.zones.splice(z, 1);
    this.selectZone(null);
    this.changed(true);
  }

  private note(text: string) {
    $("edit-vertices").textContent = text;
    $("edit-vertices").className = "warn";
  }

  // --- on the map --------------------------------------------------------------------------

  /** The outline, the zones and their point handles on the map (only while the mission tab is open). */
  render() {
    const map = this.app.map;
    const on = this.field != null && this.app.tab === "mission";
    map.outline = on ? this.outline : null;
    map.zones = on ? this.zones : [];
    map.zoneSelected = on ? this.zone : null;
    map.drawing = on ? this.drawing : null;
    map.changed();
    const box = $("handles");
    box.hidden = !on;
    box.classList.toggle("drawing", this.drawing != null);
    map.canvas.classList.toggle("drawing", on && this.drawing != null);
    if (!on) { box.innerHTML = ""; this.handles = []; this.zoneHandles = []; return; }
    // A handle stands for a point by its place (ring, index): rebuilt when the counts change.
    const counts = (rings: unknown[][]) => rings.map((r) => r.length).join(",");
    if (counts([this.outline, ...this.zones]) !== counts([this.handles, ...this.zoneHandles])) {
      box.innerHTML = "";
      this.handles = this.outline.map((_, i) => this.handle({ zone: null, i }));
      this.zoneHandles = this.zones.map((z, k) => z.map((_, i) => this.handle({ zone: k, i })));
      box.append(...this.handles, ...this.zoneHandles.flat());
    }
    const n = this.outline.length;
    this.handles.forEach((h, i) => {
      const [x, y] = this.outline[i];
      h.classList.toggle("selected", i === this.selected);
      h.setAttribute("aria-pressed", String(i === this.selected));
      h.setAttribute("aria-label", `corner ${i + 1} of ${n}, x ${x.toFixed(2)} m, y ${y.toFixed(2)} m`);
    });
    this.zoneHandles.forEach((hs, k) => hs.forEach((h, i) => {
      const [x, y] = this.zones[k][i], on = k === this.zone && i === this.zonePoint;
      h.classList.toggle("selected", on);
      h.classList.toggle("in-selected", k === this.zone);
      h.setAttribute("aria-pressed", String(on));
      h.setAttribute("aria-label", `no-go zone ${k + 1}, point ${i + 1} of ${hs.length}, x ${x.toFixed(2)} m, y ${y.toFixed(2)} m`);
    }));
    const draw = $<HTMLButtonElement>("edit-zone-draw");
    draw.textContent = this.drawing ? "close zone" : "draw no-go zone";
    draw.setAttribute("aria-pressed", String(this.drawing != null));
    $("edit-zone-cancel").hidden = this.drawing == null;
    $<HTMLButtonElement>("edit-zone-delete").disabled = this.zone == null || this.drawing != null;
    const point = this.selected != null ? this.outline.length : this.zonePoint != null && this.zone != null ? this.zones[this.zone].length : 0;
    $<HTMLButtonElement>("edit-delete").disabled = point <= MIN_POINTS || this.drawing != null;
    $<HTMLButtonElement>("edit-add").disabled = this.drawing != null;
    $("edit-vertices").className = "hint";
    $("edit-vertices").textContent = this.drawing
      ? `drawing a no-go zone: ${this.drawing.length} point${this.drawing.length === 1 ? "" : "s"} · click its first point, double-click or press Enter to close it; Escape cancels`
      : this.selectionText();
  }

  private selectionText(): string {
    const n = this.zones.length, at = (p: XY) => `x ${p[0].toFixed(2)} m, y ${p[1].toFixed(2)} m`;
    const s = this.selected, z = this.zone;
    return `${this.outline.length} corners` + (n ? ` · ${n} no-go zone${n === 1 ? "" : "s"}` : "") +
      (s != null ? ` · corner ${s + 1} selected at ${at(this.outline[s])}` : "") +
      (z != null ? ` · no-go zone ${z + 1} selected` + (this.zonePoint != null ? `, its point ${this.zonePoint + 1} at ${at(this.zones[z][this.zonePoint])}` : "") : "");
  }

  /** After every map redraw: the handles follow the map's pan and zoom. */
  place() {
    const map = this.app.map;
    const put = (h: HTMLButtonElement, p: XY | undefined) => {
      if (!p) return;
      const [sx, sy] = map.toScreen(p[0], p[1]);
      h.style.left = `${sx}px`;
      h.style.top = `${sy}px`;
    };
    this.handles.forEach((h, i) => put(h, this.outline[i]));
    this.zoneHandles.forEach((hs, k) => hs.forEach((h, i) => put(h, this.zones[k]?.[i])));
  }

  /** A point's handle: drag it, double-click it away, or move it with the arrow keys. */
  private handle(v: Vertex): HTMLButtonElement {
    const b = document.createElement("button");
    b.type = "button";
    b.className = v.zone == null ? "vertex" : "zone-vertex";
    b.dataset.i = String(v.i);
    if (v.zone != null) b.dataset.zone = String(v.zone);
    b.title = "drag to move; double-click or Delete to remove";
    const map = this.app.map;
    const at = (e: PointerEvent): XY => {
      const r = map.canvas.getBoundingClientRect();
      return map.toField(e.clientX - r.left, e.clientY - r.top);
    };
    const selected = () => (v.zone == null ? this.selected === v.i : this.zone === v.zone && this.zonePoint === v.i);
    b.addEventListener("pointerdown", (e) => {
      if (e.button !== 0) return;
      e.preventDefault();
      b.setPointerCapture(e.pointerId);
      b.focus();
      const p = at(e), q = this.ring(v)[v.i];
      this.drag = { v, pointer: e.pointerId, offset: [p[0] - q[0], p[1] - q[1]], moved: false };
      this.select(v);
    });
    b.addEventListener("pointermove", (e) => {
      const d = this.drag;
      if (!d || d.pointer !== e.pointerId) return;
      const p = at(e), ring = this.ring(d.v);
      ring[d.v.i] = [p[0] - d.offset[0], p[1] - d.offset[1]];
      d.moved = true;
      map.onCursor(...ring[d.v.i]);
      this.changed(false);
    });
    const drop = (e: PointerEvent) => {
      const d = this.drag;
      if (!d || d.pointer !== e.pointerId) return;
      this.drag = null;
      if (d.moved) this.changed(true);
    };
    b.addEventListener("pointerup", drop);
    b.addEventListener("pointercancel", drop);
    b.addEventListener("dblclick", (e) => { e.preventDefault(); this.remove(v); });
    b.addEventListener("focus", () => { if (!selected()) this.select(v); });
    b.addEventListener("keydown", (e) => {
      const step = e.shiftKey ? BIG_STEP_M : STEP_M;
      const move: Record<string, XY> = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
      const m = move[e.key];
      if (!m) return;
      e.preventDefault();
      const ring = this.ring(v), q = ring[v.i];
      ring[v.i] = [q[0] + m[0], q[1] + m[1]];
      this.changed(false);
    });
    return b;
  }
}
