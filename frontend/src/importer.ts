// Field import by drag and drop (or a file picker): one GeoJSON, KML, ISO 11783 TASKDATA or
// shapefile .zip, or the plain-text folder's files together. Each drop is one upload; the
// server's validation message (file and line or feature) is shown next to the file names.
// A boundary alone (a farm export) is imported with a headland width (and a row bearing) the
// server derives the headlands and rows from: when it asks for one, the width input is marked
// and focused, and "import again" sends the same files again. A file of several fields shows
// them on the map to pick one, by a click on the map or from the list.
import { ApiError, isFieldChoices, uploadField, type FieldChoice, type FieldUploadOptions } from "./api/client";
import type { Console } from "./console";
import { escapeHtml, headlandText, noGoText } from "./console";
import { FieldFrame } from "./geo";
import { pointInRing, type CandidateShape, type XY } from "./map";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
const FOLDER_FILES = new Set(["field.txt", "headland1.txt", "headland2.txt", "path.txt", "field.toml"]);
/** Candidates farther than this from the map's frame get a frame of their own (m). */
const FRAME_REACH_M = 20_000;
/** The server's words for a file that needs a headland width (missing, too shallow, or asked for). */
const NEEDS_HEADLAND = /headland_width_m|headland width/;

/** One upload: its files, the field picked in them, and its line in the log. */
type Group = { files: File[]; feature?: string; li: HTMLLIElement };

/** The fields of a file on offer, in the map's frame, until one is picked or the pick cancelled. */
type Offer = {
  group: Group;
  choices: (FieldChoice & { ring: XY[] })[];
  /** What the map showed before, when the offer needed a frame of its own. */
  saved: { frame: FieldFrame | null; field: Console["map"]["field"]; preview: Console["map"]["preview"]; route: Console["map"]["route"] } | null;
  done: (picked: FieldChoice | null) => void;
};

export class Importer {
  /** Uploads refused for want of a headland width, to send again with the inputs filled. */
  pending: Group[] = [];
  /** The fields on offer (read by tests: window.rowpilot.importer.offer). */
  offer: Offer | null = null;

  constructor(private app: Console) {
    const zone = $("dropzone");
    zone.addEventListener("dragover", (e) => { e.preventDefault(); zone.classList.add("over"); });
    zone.addEventListener("dragleave", () => zone.classList.remove("over"));
    zone.addEventListener("drop", (e) => {
      e.preventDefault(); zone.classList.remove("over");
      const files = Array.from(e.dataTransfer?.files ?? []);
      if (files.length) void this.upload(files);
    });
    $<HTMLInputElement>("import-files").addEventListener("change", (e) => {
      const input = e.target as HTMLInputElement;
      const files = Array.from(input.files ?? []);
      input.value = "";
      if (files.length) void this.upload(files);
    });
    // Enter in an input, or "import again": the refused files go again with what is filled in now.
    $("import-form").addEventListener("submit", (e) => { e.preventDefault(); void this.again(); });
    $("candidates-cancel").addEventListener("click", () => this.settle(null));
    $("candidates").addEventListener("keydown", (e) => { if (e.key === "Escape") this.settle(null); });
  }

  /** Upload one set of files; the plain-text folder's files go together, others one by one. */
  async upload(files: File[]) {
    this.settle(null);
    this.pending = [];
    this.markHeadland(false);
    const folder = files.filter((f) => FOLDER_FILES.has(f.name));
    const single = files.filter((f) => !FOLDER_FILES.has(f.name));
    const groups = [...(folder.length ? [folder] : []), ...single.map((f) => [f])];
    for (const group of groups) {
      const li = document.createElement("li");
      li.innerHTML = `<span class="files">${group.map((f) => escapeHtml(f.name)).join(", ")}</span> <span class="result"></span>`;
      $("import-log").prepend(li);
      await this.send({ files: group, li });
    }
    this.renderPending();
  }

  /** Send the refused uploads again, with the inputs as they are now. */
  async again() {
    const groups = this.pending;
    if (!groups.length) return;
    this.pending = [];
    this.markHeadland(false);
    for (const g of groups) await this.send(g);
    this.renderPending();
  }

  /** The form fields besides the files: the name and the headland inputs, when filled. */
  private options(feature?: string): FieldUploadOptions {
    const num = (id: string) => { const v = $<HTMLInputElement>(id).value.trim(); return v === "" ? undefined : Number(v); };
    return {
      name: $<HTMLInputElement>("import-name").value.trim() || undefined,
      feature, headland_width_m: num("import-headland"), row_bearing_deg: num("import-bearing"),
    };
  }

  /** One upload; a file of several fields waits for the operator's pick and goes again with it. */
  private async send(g: Group) {
    const result = g.li.querySelector<HTMLElement>(".result")!;
    result.textContent = "uploading…";
    g.li.className = "";
    try {
      const r = await uploadField(this.app.api, g.files, this.options(g.feature));
      await this.app.loadFields(r.id);
      const f = this.app.field?.id === r.id ? this.app.field : null;
      const layout = f ? ` · ${headlandText(f.summary.headlands)}${noGoText(f.summary.no_go_zones)}` : "";
      const cells = f && f.summary.cells > 1 ? ` in ${f.summary.cells} cells` : "";
      result.textContent = `imported as field ${r.name} (id ${r.id}, ${r.passes} passes${cells})${layout}`;
      g.li.className = "ok";
    } catch (e) {
      result.textContent = (e as Error).message;
      g.li.className = "bad";
      const body = e instanceof ApiError ? e.body : null;
      if (isFieldChoices(body)) {
        result.textContent = `${body.choices.length} fields in the file: pick one on the map or in the list`;
        g.li.className = "ask";
        const picked = await this.choose(g, body.choices);
        if (!picked) { result.textContent = `${body.choices.length} fields in the file: none picked, nothing imported`; g.li.className = "bad"; return; }
        g.feature = String(picked.index);
        g.li.querySelector(".files")!.textContent = `${g.files.map((f) => f.name).join(", ")} · field ${picked.index}${picked.name ? ` (${picked.name})` : ""}`;
        await this.send(g);
      } else if (e instanceof ApiError && e.status === 422 && NEEDS_HEADLAND.test(e.message)) {
        this.pending.push(g);
        this.markHeadland(true);
      }
    }
  }

  private renderPending() {
    $("import-again-box").hidden = !this.pending.length;
    $("import-pending").textContent = this.pending.map((g) => g.files.map((f) => f.name).join(", ")).join("; ");
  }

  /** Mark the headland-width input as the one the server asked for, and put the cursor in it. */
  private markHeadland(on: boolean) {
    const input = $<HTMLInputElement>("import-headland");
    input.classList.toggle("needed", on);
    input.setAttribute("aria-invalid", String(on));
    if (on) { input.focus(); input.select(); }
  }

  // --- picking one of several fields -----------------------------------------------------

  /** Show the choices on the map and in the list; resolves to the pick, or null on cancel. */
  private choose(group: Group, choices: FieldChoice[]): Promise<FieldChoice | null> {
    this.settle(null);
    const map = this.app.map;
    const all = choices.flatMap((c) => c.outline.map(([lon, lat]) => ({ lat, lon })));
    // The map's own frame when the file's fields are near it (the field shown stays as context).
    const near = map.frame && all.every(({ lat, lon }) => Math.hypot(...map.frame!.toLocal(lat, lon)) < FRAME_REACH_M);
    const saved = near ? null : { frame: map.frame, field: map.field, preview: map.preview, route: map.route };
    if (!near) { map.frame = FieldFrame.around(all); map.field = null; map.preview = null; map.route = null; }
    const frame = map.frame!;
    return new Promise((done) => {
      this.offer = { group, saved, done, choices: choices.map((c) => ({ ...c, ring: c.outline.map(([lon, lat]) => frame.toLocal(lat, lon)) })) };
      $("candidates-title").textContent = `${group.files.map((f) => f.name).join(", ")}: ${choices.length} fields — which one?`;
      const list = $("candidate-list");
      list.innerHTML = "";
      for (const c of this.offer.choices) {
        const li = document.createElement("li");
        const b = document.createElement("button");
        b.type = "button";
        b.dataset.index = String(c.index);
        b.textContent = choiceLabel(c) + noGoText(c.inner_rings);
        b.addEventListener("click", () => this.settle(c));
        b.addEventListener("mouseenter", () => this.hot(c.index));
        b.addEventListener("focus", () => this.hot(c.index));
        b.addEventListener("mouseleave", () => this.hot(null));
        li.append(b);
        list.append(li);
      }
      $("candidates").hidden = false;
      this.hot(null);
      $<HTMLInputElement>("follow").checked = map.follow = false;
      map.fit(this.offer.choices.flatMap((c) => c.ring), 1.3);
      list.querySelector<HTMLButtonElement>("button")?.focus();
    });
  }

  private hot(index: number | null) {
    if (!this.offer) return;
    this.app.map.candidates = this.offer.choices.map((c): CandidateShape => ({ ring: c.ring, label: choiceLabel(c), hot: c.index === index }));
    this.app.map.changed();
  }

  /** A click on the map: inside one of the fields on offer, that one is picked. */
  click(x: number, y: number): boolean {
    // The smallest containing one: a field drawn inside another is still reachable.
    const inside = this.offer?.choices.filter((c) => pointInRing([x, y], c.ring)).sort((a, b) => a.area_ha - b.area_ha)[0];
    if (!inside) return false;
    this.settle(inside);
    return true;
  }

  /** End the offer (a pick, or null: cancelled): the candidates leave the map and the list. */
  settle(picked: FieldChoice | null) {
    const offer = this.offer;
    if (!offer) return;
    this.offer = null;
    const map = this.app.map;
    map.candidates = [];
    if (offer.saved) Object.assign(map, offer.saved);
    map.changed();
    $("candidates").hidden = true;
    $("candidate-list").innerHTML = "";
    if (!picked && this.app.map.field) this.app.fitField();
    offer.done(picked);
  }
}

/** "2 · Akker midden · 0.36 ha" */
function choiceLabel(c: FieldChoice): string {
  return `${c.index}${c.name ? ` · ${c.name}` : ""} · ${c.area_ha.toFixed(2)} ha`;
}
