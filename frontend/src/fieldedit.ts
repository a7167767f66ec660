// The field editor (issue 12, item 7): a stored field's whole boundary as corners to drag over
// the map (mouse, pen or touch: pointer events; or the keyboard), its headland width and row
// bearing. Every change is previewed by the server (POST /api/fields/{id}/preview: headlands,
// rows and the pass plan, in the field's frame, drawn live; at most ~4 a second while a corner
// is dragged, and once more when it is let go). A change the server cannot make a field of shows
// its reason and keeps the edit and the last good preview. "Save as new version" stores the edit
// as a new field (POST /api/fields/{id}/versions): runs keep pointing at the version they drove.
import { errorDetail, type FieldEdit } from "./api/client";
import { bearingText, fieldShape, headlandText, type Console } from "./console";
import { nearestOnSegment, type XY } from "./map";
import type { FieldDetail } from "./types";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
/** The least time between two previews while a corner is dragged (~4 a second). */
const PREVIEW_INTERVAL_MS = 250;
/** How near an edge a click must be to add a corner there (screen pixels). */
const EDGE_PICK_PX = 8;
const MIN_CORNERS = 3;
/** Arrow keys move the selected corner this far (m); with Shift, BIG_STEP_M. */
const STEP_M = 0.5;
const BIG_STEP_M = 5;

export class FieldEditor {
  /** The stored field being edited (null: the editor is closed). */
  field: FieldDetail | null = null;
  /** The boundary as edited, field-frame metres, no closing vertex. */
  outline: XY[] = [];
  selected: number | null = null;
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
  private drag: { i: number; pointer: number; offset: XY; moved: boolean } | null = null;
  private handles: HTMLButtonElement[] = [];
  /** The bearing input as prefilled: unchanged, the field's own rows are kept (null is sent). */
  private bearingStart = "";

  constructor(private app: Console) {
    $("field-edit").addEventListener("click", () => void app.act(() => this.open()));
    $("edit-cancel").addEventListener("click", () => void app.act(() => this.cancel()));
    $("edit-save").addEventListener("click", () => void this.save());
    $("edit-delete").addEventListener("click", () => this.remove(this.selected));
    $("edit-add").addEventListener("click", () => this.addAfter(this.selected ?? this.outline.length - 1));
    for (const id of ["edit-headland", "edit-bearing"]) $(id).addEventListener("input", () => this.changed(false));
    document.addEventListener("keydown", (e) => {
      const typing = e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement || e.target instanceof HTMLTextAreaElement;
      if (this.field && this.selected != null && !typing && (e.key === "Delete" || e.key === "Backspace")) { e.preventDefault(); this.remove(this.selected); }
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
    this.selected = null;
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
    $<HTMLButtonElement>("start").disabled = true;
    this.error(null);
    this.app.map.preview = null;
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
    this.selected = null;
    this.drag = null;
    this.wanted = this.urgent = false;
    if (this.timer != null) { clearTimeout(this.timer); this.timer = null; }
    this.app.editing = false;
    $("editor").hidden = true;
    $<HTMLButtonElement>("field-edit").disabled = false;
    $<HTMLButtonElement>("start").disabled = false;
    this.render();
  }

  /** Store the edit as the field's next version, and select it in the console. */
  private async save() {
    const field = this.field;
    const body = this.body();
    if (!field) return;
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
    $("edit-area").textContent = d.summary.main_area_m2.toFixed(0);
    $("edit-layout").textContent = headlandText(d.summary.headlands);
  }

  private error(text: string | null) {
    const el = $("edit-error");
    el.hidden = !text;
    el.textContent = text ?? "";
  }

  // --- corners -----------------------------------------------------------------------------

  private select(i: number | null) {
    this.selected = i;
    this.render();
  }

  /** Delete corner i (never below three). */
  private remove(i: number | null) {
    if (i == null || !this.field) return;
    if (this.outline.length <= MIN_CORNERS) { this.note(`a field needs at least ${MIN_CORNERS} corners`); return; }
    this.outline.splice(i, 1);
    this.selected = Math.min(i, this.outline.length - 1);
    this.changed(true);
    this.handles[this.selected]?.focus();
  }

  /** Add a corner in the middle of the edge from corner i to the next. */
  private addAfter(i: number) {
    if (!this.field) return;
    const a = this.outline[i], b = this.outline[(i + 1) % this.outline.length];
    this.insert(i + 1, [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]);
  }

  private insert(at: number, p: XY) {
    this.outline.splice(at, 0, p);
    this.selected = at;
    this.changed(true);
    this.handles[at]?.focus();
  }

  /** A click on the map (mission tab): on an edge, a corner is added there. */
  click(x: number, y: number): boolean {
    if (!this.field) return false;
    const n = this.outline.length;
    let best: { i: number; p: XY; d: number } | null = null;
    for (let i = 0; i < n; i++) {
      const p = nearestOnSegment([x, y], this.outline[i], this.outline[(i + 1) % n]);
      const d = Math.hypot(p[0] - x, p[1] - y);
      if (!best || d < best.d) best = { i, p, d };
    }
    if (best && best.d * this.app.map.view.scale <= EDGE_PICK_PX) { this.insert(best.i + 1, best.p); return true; }
    this.select(null);
    return false;
  }

  private note(text: string) {
    $("edit-vertices").textContent = text;
    $("edit-vertices").className = "warn";
  }

  /** The outline and its corner handles on the map (only while the mission tab is open). */
  render() {
    const map = this.app.map;
    const on = this.field != null && this.app.tab === "mission";
    map.outline = on ? this.outline : null;
    map.changed();
    const box = $("handles");
    box.hidden = !on;
    if (!on) { box.innerHTML = ""; this.handles = []; return; }
    if (this.handles.length !== this.outline.length) {
      box.innerHTML = "";
      this.handles = this.outline.map((_, i) => this.handle(i));
      box.append(...this.handles);
    }
    const n = this.outline.length;
    this.handles.forEach((h, i) => {
      const [x, y] = this.outline[i];
      h.classList.toggle("selected", i === this.selected);
      h.setAttribute("aria-pressed", String(i === this.selected));
      h.setAttribute("aria-label", `corner ${i + 1} of ${n}, x ${x.toFixed(2)} m, y ${y.toFixed(2)} m`);
    });
    $<HTMLButtonElement>("edit-delete").disabled = this.selected == null || n <= MIN_CORNERS;
    const s = this.selected;
    $("edit-vertices").className = "hint";
    $("edit-vertices").textContent = `${n} corners` +
      (s != null ? ` · corner ${s + 1} selected at x ${this.outline[s][0].toFixed(2)} m, y ${this.outline[s][1].toFixed(2)} m` : "");
  }

  /** After every map redraw: the handles follow the map's pan and zoom. */
  place() {
    const map = this.app.map;
    this.handles.forEach((h, i) => {
      const p = this.outline[i];
      if (!p) return;
      const [sx, sy] = map.toScreen(p[0], p[1]);
      h.style.left = `${sx}px`;
      h.style.top = `${sy}px`;
    });
  }

  /** A corner's handle: drag it, double-click it away, or move it with the arrow keys. */
  private handle(i: number): HTMLButtonElement {
    const b = document.createElement("button");
    b.type = "button";
    b.className = "vertex";
    b.dataset.i = String(i);
    b.title = "drag to move; double-click or Delete to remove";
    const map = this.app.map;
    const at = (e: PointerEvent): XY => {
      const r = map.canvas.getBoundingClientRect();
      return map.toField(e.clientX - r.left, e.clientY - r.top);
    };
    b.addEventListener("pointerdown", (e) => {
      if (e.button !== 0) return;
      e.preventDefault();
      b.setPointerCapture(e.pointerId);
      b.focus();
      const p = at(e), v = this.outline[i];
      this.drag = { i, pointer: e.pointerId, offset: [p[0] - v[0], p[1] - v[1]], moved: false };
      this.select(i);
    });
    b.addEventListener("pointermove", (e) => {
      const d = this.drag;
      if (!d || d.pointer !== e.pointerId) return;
      const p = at(e);
      this.outline[d.i] = [p[0] - d.offset[0], p[1] - d.offset[1]];
      d.moved = true;
      map.onCursor(...this.outline[d.i]);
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
    b.addEventListener("dblclick", (e) => { e.preventDefault(); this.remove(i); });
    b.addEventListener("focus", () => { if (this.selected !== i) this.select(i); });
    b.addEventListener("keydown", (e) => {
      const step = e.shiftKey ? BIG_STEP_M : STEP_M;
      const move: Record<string, XY> = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
      const m = move[e.key];
      if (!m) return;
      e.preventDefault();
      const v = this.outline[i];
      this.outline[i] = [v[0] + m[0], v[1] + m[1]];
      this.changed(false);
    });
    return b;
  }
}
