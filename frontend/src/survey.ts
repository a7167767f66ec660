// The survey wizard (paper §3.1, Fig. 2): drive the robot to P1–P8 and A–D, capture each with
// its fix quality and averaging shown, watch the headlands, main field and rows form on the
// map, fix a wrong point by capturing it again, and save the survey as a field; delete a survey
// (a broken one, whose file cannot be read, too).
import { escapeHtml, type Console } from "./console";
import { Joystick } from "./joystick";
import type { XY } from "./map";
import type { Survey, SurveyLabel } from "./types";

const LABELS = ["P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "A", "B", "C", "D"];
// Where each point sits in the diagram (a schematic of Fig. 2: headland 1 at the bottom, the
// main field, headland 2 on top; P1, P3, P5, P7 along the left long side).
const DIAGRAM: Record<string, XY> = {
  P1: [30, 290], P2: [150, 290], P3: [30, 240], P4: [150, 240], P5: [30, 60], P6: [150, 60], P7: [30, 10], P8: [150, 10],
  A: [60, 240], B: [60, 60], C: [90, 240], D: [90, 60],
};

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;

export class SurveyWizard {
  survey: Survey | null = null;
  /** The point the operator is about to capture (the next missing one unless chosen). */
  target: string | null = null;
  readonly joystick: Joystick;
  /** Why each stored survey's file cannot be read (absent: it can). */
  private broken = new Map<string, string>();

  constructor(private app: Console) {
    this.joystick = new Joystick($("joypad"), $("joyknob"), $<HTMLSelectElement>("steering"), $<HTMLInputElement>("joymax"),
      async (cmd) => { await app.must(app.api.POST("/api/control/drive", { body: cmd })); },
      (text) => { $("joyout").textContent = text; });
    this.joystick.enabled = () => app.tab === "survey";
    this.drawDiagram();
    $("survey-new").addEventListener("submit", (e) => { e.preventDefault(); void app.act(() => this.create()); });
    $<HTMLSelectElement>("survey-select").addEventListener("change", (e) =>
      void app.act(() => this.open((e.target as HTMLSelectElement).value)));
    $("capture").addEventListener("click", () => void app.act(() => this.capture()));
    $("survey-save").addEventListener("click", () => void app.act(() => this.save()));
    $("survey-delete").addEventListener("click", () => void app.act(() => this.remove()));
    $("place").addEventListener("click", () => void app.act(() => this.place()));
    // The diagram's points are small; the same choice as a finger-sized list.
    $<HTMLSelectElement>("survey-target").innerHTML = LABELS.map((l) => `<option>${l}</option>`).join("");
    $<HTMLSelectElement>("survey-target").addEventListener("change", (e) => {
      if (this.survey) { this.target = (e.target as HTMLSelectElement).value; this.render(); }
    });
  }

  async refreshList(select?: string) {
    const surveys = await this.app.must(this.app.api.GET("/api/surveys"));
    this.broken = new Map(surveys.filter((s) => s.broken != null).map((s) => [s.name, s.broken!]));
    const sel = $<HTMLSelectElement>("survey-select");
    sel.innerHTML = `<option value="">— choose a survey —</option>` + surveys.map(({ name, broken }) => broken == null
      ? `<option value="${escapeHtml(name)}">${escapeHtml(name)}</option>`
      : `<option value="${escapeHtml(name)}" class="broken" title="${escapeHtml(broken)}">${escapeHtml(name)} (broken)</option>`).join("");
    sel.value = select ?? "";
    await this.open(sel.value);
  }

  private async create() {
    const name = $<HTMLInputElement>("survey-name").value.trim();
    const width = $<HTMLInputElement>("survey-width").value;
    const turn = $<HTMLSelectElement>("survey-turn").value;
    if (!name) throw new Error("give the survey a name");
    await this.app.must(this.app.api.POST("/api/surveys", {
      body: { name, ...(width ? { working_width_m: Number(width) } : {}), ...(turn ? { first_turn: turn as "left" | "right" } : {}) },
    }));
    await this.refreshList(name);
    this.app.say(`survey ${name} started: drive to ${this.target}`, true);
  }

  async open(name: string) {
    $<HTMLButtonElement>("survey-delete").disabled = !name;
    const broken = this.broken.get(name);
    if (!name || broken != null) {
      this.show(null);
      if (broken != null) throw new Error(`survey ${name} cannot be read (${broken}): delete it`);
      return;
    }
    this.show(await this.app.must(this.app.api.GET("/api/surveys/{name}", { params: { path: { name } } })));
  }

  /** Delete the chosen survey, after the operator confirms. */
  private async remove() {
    const name = $<HTMLSelectElement>("survey-select").value;
    if (!name || !window.confirm(`Delete survey ${name}? Its captured points are lost.`)) return;
    await this.app.must(this.app.api.DELETE("/api/surveys/{name}", { params: { path: { name } } }));
    await this.refreshList();
    this.app.say(`survey ${name} deleted`, true);
  }

  private show(s: Survey | null) {
    this.survey = s;
    this.target = s ? (s.next ?? null) : null;
    this.render();
  }

  /** Survey points in the map's frame. */
  mapPoints(): Record<string, XY> {
    const out: Record<string, XY> = {};
    const frame = this.app.map.frame;
    if (!this.survey || !frame) return out;
    for (const [label, p] of Object.entries(this.survey.points)) out[label] = frame.toLocal(p.lat, p.lon);
    return out;
  }

  render() {
    const s = this.survey;
    $("survey-body").hidden = !s;
    this.app.map.survey = s && this.app.tab === "survey" ? { points: this.mapPoints(), next: this.target } : null;
    this.app.map.changed();
    if (!s) return;
    for (const label of LABELS) {
      const g = document.querySelector<SVGGElement>(`#diagram g[data-label="${label}"]`)!;
      g.classList.toggle("done", label in s.points);
      g.classList.toggle("target", label === this.target);
    }
    const t = this.target;
    const pick = $<HTMLSelectElement>("survey-target");
    if (t) pick.value = t;
    else pick.selectedIndex = -1;
    $("target").innerHTML = t
      ? `Drive the hoe to <b>${t}</b>: ${escapeHtml(s.labels[t] ?? "")}`
      : s.missing.length ? "Choose a point in the diagram" : "All 12 points captured: save the field.";
    $<HTMLButtonElement>("capture").disabled = !t;
    $<HTMLButtonElement>("capture").textContent = t ? (t in s.points ? `capture ${t} again` : `capture ${t}`) : "capture";
    $<HTMLButtonElement>("survey-save").disabled = s.missing.length > 0;
    $("survey-missing").textContent = s.missing.length ? `missing: ${s.missing.join(", ")}` : "complete";
    $("points").querySelector("tbody")!.innerHTML = LABELS.filter((l) => l in s.points).map((l) => {
      const p = s.points[l];
      return `<tr data-label="${l}"><td><b>${l}</b></td><td>${p.lat.toFixed(8)}<br>${p.lon.toFixed(8)}</td>` +
        `<td class="${p.fix === "rtk_fixed" ? "yes" : "sup"}">${p.fix}</td><td>${p.samples} × <br>σ ${(p.std_m * 100).toFixed(1)} cm</td>` +
        `<td><button data-redo="${l}" title="capture this point again">redo</button><button data-del="${l}" title="delete this point">×</button></td></tr>`;
    }).join("");
    $("points").querySelectorAll<HTMLButtonElement>("button[data-redo]").forEach((b) =>
      b.addEventListener("click", () => { this.target = b.dataset.redo!; this.render(); }));
    $("points").querySelectorAll<HTMLButtonElement>("button[data-del]").forEach((b) =>
      b.addEventListener("click", () => void this.app.act(async () => {
        const name = this.survey!.name, label = b.dataset.del! as SurveyLabel;
        this.show(await this.app.must(this.app.api.DELETE("/api/surveys/{name}/points/{label}", { params: { path: { name, label } } })));
      })));
  }

  private drawDiagram() {
    const svg = $("diagram");
    const rect = (a: string, b: string, cls: string) => {
      const [x0, y0] = DIAGRAM[a], [x1, y1] = DIAGRAM[b];
      return `<rect class="${cls}" x="${Math.min(x0, x1)}" y="${Math.min(y0, y1)}" width="${Math.abs(x1 - x0)}" height="${Math.abs(y1 - y0)}"/>`;
    };
    const line = (a: string, b: string) => `<line class="row" x1="${DIAGRAM[a][0]}" y1="${DIAGRAM[a][1]}" x2="${DIAGRAM[b][0]}" y2="${DIAGRAM[b][1]}"/>`;
    svg.innerHTML = rect("P1", "P4", "headland") + rect("P3", "P6", "main") + rect("P5", "P8", "headland") +
      line("A", "B") + line("C", "D") +
      `<text x="90" y="270" class="area">headland 1</text><text x="90" y="150" class="area">main field</text><text x="90" y="38" class="area">headland 2</text>` +
      LABELS.map((l) => {
        const [x, y] = DIAGRAM[l];
        const dx = l.startsWith("P") ? (x < 90 ? -16 : 16) : 0, dy = l.startsWith("P") ? 4 : l === "A" || l === "C" ? 16 : -8;
        return `<g data-label="${l}" tabindex="0"><circle cx="${x}" cy="${y}" r="7"/><text x="${x + dx}" y="${y + dy}">${l}</text></g>`;
      }).join("");
    svg.querySelectorAll<SVGGElement>("g[data-label]").forEach((g) =>
      g.addEventListener("click", () => { if (this.survey) { this.target = g.dataset.label!; this.render(); } }));
  }

  private async capture() {
    const s = this.survey, label = this.target;
    if (!s || !label) throw new Error("open a survey and choose a point");
    const samples = Number($<HTMLInputElement>("samples").value);
    const force = $<HTMLInputElement>("force").checked;
    const btn = $<HTMLButtonElement>("capture");
    btn.disabled = true;
    $("capturing").textContent = `averaging ${samples} GNSS samples for ${label}…`;
    try {
      const next = await this.app.must(this.app.api.POST("/api/surveys/{name}/points/{label}", {
        params: { path: { name: s.name, label: label as SurveyLabel } }, body: { samples, force },
      }));
      const p = next.points[label];
      $("capturing").textContent = `${label}: ${p.fix}, ${p.samples} samples, σ ${(p.std_m * 100).toFixed(1)} cm`;
      this.show(next);
    } catch (e) {
      $("capturing").textContent = "";
      throw e;
    } finally {
      btn.disabled = false;
    }
  }

  private async save() {
    const s = this.survey;
    if (!s) return;
    const r = await this.app.must(this.app.api.POST("/api/surveys/{name}/field", { params: { path: { name: s.name } } }));
    await this.app.loadFields(r.id);
    this.app.say(`field ${r.name} saved (id ${r.id}, ${r.passes} passes)`, true);
  }

  /** Simulator only: put the simulated robot's hoe at the given position. */
  private async place() {
    const lat = Number($<HTMLInputElement>("place-lat").value), lon = Number($<HTMLInputElement>("place-lon").value);
    const heading = (Number($<HTMLInputElement>("place-heading").value) * Math.PI) / 180;
    if (!Number.isFinite(lat) || !Number.isFinite(lon)) throw new Error("give a latitude and longitude (or shift-click the map)");
    await this.app.must(this.app.api.POST("/api/sim/place", { body: { lat, lon, heading_rad: heading } }));
  }

  /** Shift-click on the map: fill the place form with that position. */
  pick(x: number, y: number) {
    const frame = this.app.map.frame;
    if (!frame) return;
    const [lat, lon] = frame.toWgs84(x, y);
    $<HTMLInputElement>("place-lat").value = lat.toFixed(9);
    $<HTMLInputElement>("place-lon").value = lon.toFixed(9);
  }
}
