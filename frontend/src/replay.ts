// Run replay: the stored runs, and one run on a timeline (play, pause, speed, scrub) with the
// map, the error plots, the lamps-free status line and Table 1 following the cursor; planned
// against driven path; the paper-style statistics per pass and per turn; exports.
//
// A run of any length opens at once: the whole run comes as OVERVIEW samples decimated on the
// server, and the few seconds around the cursor at full rate once the cursor rests.
import type { Console } from "./console";
import { escapeHtml, fieldShape, percent, RESUMABLE, runPassShapes, turnShape } from "./console";
import { errorText, renderBehaviours, type BehaviourStates } from "./live";
import type { TrackPoint, TurnShape, XY } from "./map";
import { ErrorPlots } from "./plots";
import type { Coverage, RunInfo, Sample } from "./types";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
const OVERVIEW = 2000;
const DETAIL_S = 20; // full-rate window either side of a resting cursor
const VIEWER_MS = 100; // the 3D view follows the cursor at up to 10 Hz

export class Replay {
  run: RunInfo | null = null;
  overview: Sample[] = [];
  detail: { from: number; to: number; samples: Sample[] } | null = null;
  turns: { t: number; shape: TurnShape }[] = [];
  names: string[] = [];
  t = 0;
  playing = false;
  readonly plots: ErrorPlots;
  private detailTimer: number | undefined;
  private viewerAt = 0;
  private viewerTimer: number | undefined;
  private lastWall = 0;
  /** The overview's driven track (samples with a position, with their times), built once. */
  private track: (TrackPoint & { t: number })[] = [];
  private detailSeq = 0;
  private rowLines: XY[][] = [];
  private rowPoints: { t: number; p: XY }[] = [];
  private viewerOn = false;

  constructor(private app: Console) {
    this.plots = new ErrorPlots($("replay-lateral"), $("replay-heading"));
    $("runs-refresh").addEventListener("click", () => void app.act(() => this.list()));
    $<HTMLInputElement>("scrub").addEventListener("input", (e) => {
      this.seek(Number((e.target as HTMLInputElement).value));
    });
    $("play").addEventListener("click", () => this.toggle());
    $("replay-close").addEventListener("click", () => void app.act(() => this.close()));
  }

  async list() {
    const runs = await this.app.must(this.app.api.GET("/api/runs"));
    $("runs").querySelector("tbody")!.innerHTML = runs.map((r) => {
      const name = (r.settings as { field_name?: string } | null)?.field_name ?? `field ${r.field_id ?? "–"}`;
      const started = new Date(r.started_at * 1000).toLocaleString();
      return `<tr><td>${r.id}</td><td>${escapeHtml(name)}<br><small>${started}</small></td><td class="status-${r.status}">${r.status}</td>` +
        `<td><button data-open="${r.id}">open</button>` +
        (RESUMABLE.has(r.status) && (r.stats?.passes_completed ?? 0) < (r.stats?.pass_count ?? Infinity)
          ? ` <button data-resume="${r.id}" title="take the run up where its work stopped">resume</button>` : "") +
        `</td></tr>`;
    }).join("") || `<tr><td colspan="4">no runs stored yet</td></tr>`;
    $("runs").querySelectorAll<HTMLButtonElement>("button[data-open]").forEach((b) =>
      b.addEventListener("click", () => void this.app.act(() => this.open(Number(b.dataset.open)))));
    $("runs").querySelectorAll<HTMLButtonElement>("button[data-resume]").forEach((b) =>
      b.addEventListener("click", () => void this.app.act(async () => {
        if (this.run) await this.close();
        await this.app.resumeRun(Number(b.dataset.resume));
        this.app.setTab("mission");
      })));
  }

  async open(id: number) {
    const api = this.app.api, must = this.app.must.bind(this.app);
    const path = { params: { path: { run_id: id } } };
    const [run, overview, events, behaviours] = await Promise.all([
      must(api.GET("/api/runs/{run_id}", path)),
      must(api.GET("/api/runs/{run_id}/samples", { params: { path: { run_id: id }, query: { max: OVERVIEW } } })),
      must(api.GET("/api/runs/{run_id}/events", path)),
      must(api.GET("/api/behaviours")),
    ]);
    if (!overview.length) throw new Error(`run ${id} has no samples to replay`);
    this.run = run; this.overview = overview; this.detail = null; this.names = behaviours.names;
    const located = overview.filter((q) => q.x != null && q.y != null);
    this.track = located.map((q) => ({ x: q.x!, y: q.y!, e: q.lateral_error_m ?? 0, t: q.t }));
    this.viewerOn = (await must(api.GET("/api/viewer"))).enabled;
    // The row map of a mapping run: the fused rows, and the positions as mapped.
    const rows = await must(api.GET("/api/runs/{run_id}/export.rows.geojson", path));
    const xy = (p: Record<string, unknown>) => {
      const xs = (p.x as number[] | undefined) ?? [], ys = (p.y as number[] | undefined) ?? [];
      return xs.map((x, i) => [x, ys[i]] as XY);
    };
    this.rowLines = rows.features.filter((f) => f.properties.feature === "mapped_row").map((f) => xy(f.properties));
    this.rowPoints = rows.features.filter((f) => f.properties.feature === "mapped_row_points").flatMap((f) => {
      const ts = (f.properties.t as number[] | undefined) ?? [];
      return xy(f.properties).map((p, i) => ({ t: ts[i] ?? 0, p }));
    }).sort((a, b) => a.t - b.t);
    this.turns = events.filter((e) => e.kind === "headland_path" && e.data)
      .map((e) => ({ t: e.t, shape: turnShape(e.data as { points?: Record<string, number[]>; path?: number[][] }) }));
    this.app.replaying = true;
    const map = this.app.map;
    if (run.field_id != null) {
      await this.app.showField(run.field_id);
      const turn = (run.settings as { first_turn?: "left" | "right" } | null)?.first_turn;
      const planned = await must(api.GET("/api/fields/{field_id}/first-turn", {
        params: { path: { field_id: run.field_id }, query: turn ? { first_turn: turn } : {} },
      }));
      const count = (run.settings as { passes?: number } | null)?.passes ?? planned.passes.length;
      if (map.field) map.field.passes = runPassShapes(planned.passes.slice(0, count), this.app.field?.pass_plan);
    } else if (this.app.field) map.field = fieldShape(this.app.field);
    map.preview = null;
    this.app.clearRoute();
    map.follow = false; $<HTMLInputElement>("follow").checked = false;
    const t0 = overview[0].t, t1 = overview[overview.length - 1].t;
    const scrub = $<HTMLInputElement>("scrub");
    scrub.min = String(t0); scrub.max = String(t1); scrub.step = "0.1"; scrub.value = String(t0);
    this.plots.offset = t0;
    this.plots.set({ t: overview.map((s) => s.t), lat: overview.map((s) => s.lateral_error_m ?? NaN), head: overview.map((s) => s.heading_error_rad ?? NaN) });
    $("replay-title").textContent = `run ${run.id}: ${run.status}${run.outcome ? ` — ${run.outcome}` : ""}`;
    $("replay-body").hidden = false;
    for (const fmt of ["geojson", "csv", "mcap"]) $<HTMLAnchorElement>(`export-${fmt}`).href = `/api/runs/${run.id}/export.${fmt}`;
    $<HTMLAnchorElement>("export-worked-geojson").href = `/api/runs/${run.id}/export.worked.geojson`;
    $<HTMLAnchorElement>("export-worked-shp").href = `/api/runs/${run.id}/export.worked.shp.zip`;
    $<HTMLAnchorElement>("export-isoxml").href = `/api/runs/${run.id}/export.isoxml.zip`;
    this.renderStats(); // before the coverage's fetch: the body is already on screen
    await this.showCoverage(run.id);
    const pts = overview.filter((s) => s.x != null).map((s) => [s.x!, s.y!] as XY);
    if (map.field) pts.push(...map.field.main);
    map.fit(pts);
    this.seek(t0);
  }

  /** The run's worked area on the map, its figures under the title (none: a run without a
   * field to measure against). */
  private async showCoverage(id: number) {
    const line = $("replay-coverage");
    let c: Coverage;
    try {
      c = await this.app.must(this.app.api.GET("/api/runs/{run_id}/coverage", { params: { path: { run_id: id } } }));
    } catch (e) { this.app.showCoverage(null); line.textContent = `worked area: ${(e as Error).message}`; return; }
    if (this.run?.id !== id) return;
    this.app.showCoverage(c);
    const gaps = c.gaps.features.length;
    line.textContent = `worked ${percent(c.fraction)} of the planned passes (${c.worked_area_m2.toFixed(1)} of ${c.target_area_m2.toFixed(1)} m²)` +
      ` · ${gaps} missed strip${gaps === 1 ? "" : "s"} over 5 cm · worked twice ${c.overlap_m2.toFixed(1)} m²` +
      (c.true ? ` · by the simulator's truth ${percent(c.true.fraction)}` : "");
  }

  async close() {
    this.playing = false;
    this.run = null; this.overview = []; this.detail = null;
    this.app.replaying = false;
    const map = this.app.map;
    map.track = []; map.trackCursor = null; map.turns = []; map.mappedRows = []; map.mappedPoints = [];
    $("replay-body").hidden = true;
    this.app.showCoverage(null);
    await fetch("/api/viewer/replay", { method: "DELETE" }).catch(() => undefined);
    await this.app.preview();
    if (this.app.field) await this.app.showFieldCoverage(this.app.field.id);
    map.changed();
  }

  toggle() {
    if (!this.run) return;
    this.playing = !this.playing;
    $("play").textContent = this.playing ? "❚❚ pause" : "▶ play";
    if (this.playing) {
      if (this.t >= this.end()) this.seek(this.overview[0].t);
      this.lastWall = performance.now();
      requestAnimationFrame(() => this.step());
    }
  }

  private end(): number { return this.overview.length ? this.overview[this.overview.length - 1].t : 0; }

  private step() {
    if (!this.playing) return;
    const now = performance.now();
    const speed = Number($<HTMLSelectElement>("replay-speed").value);
    const t = Math.min(this.end(), this.t + ((now - this.lastWall) / 1000) * speed);
    this.lastWall = now;
    this.seek(t, true);
    if (t >= this.end()) { this.toggle(); return; }
    requestAnimationFrame(() => this.step());
  }

  /** Move the cursor: map, plots, status and Table 1 follow. */
  seek(t: number, playing = false) {
    if (!this.run) return;
    this.t = t;
    $<HTMLInputElement>("scrub").value = String(t);
    const t0 = this.overview[0].t;
    $("replay-time").textContent = `${fmtTime(t - t0)} / ${fmtTime(this.end() - t0)}`;
    const s = this.sampleAt(t);
    const map = this.app.map;
    map.track = this.track;
    map.trackCursor = upper(this.track, t);
    map.turns = this.turns.filter((q) => q.t <= t).map((q) => q.shape);
    map.mappedRows = this.rowLines;
    map.mappedPoints = this.rowPoints.slice(0, upper(this.rowPoints, t)).map((q) => q.p);
    map.setRobot(s.x != null && s.y != null && s.heading != null
      ? { x: s.x, y: s.y, heading: s.heading, wheels: [s.wheel_fl_rad ?? null, s.wheel_fr_rad ?? null, s.wheel_rl_rad ?? null, s.wheel_rr_rad ?? null], estop: !!s.estop }
      : null);
    this.plots.setCursor(t);
    $("replay-status").textContent = `pass ${(s.pass_index ?? 0) + 1} · ${s.mode} · GPS ${s.gps_quality} · active ${s.behaviour ?? "none"} · ` +
      errorText({ ...s, emergency_sources: s.estop ? { estop: "emergency stop engaged" } : {} });
    renderBehaviours($("replay-behaviours").querySelector("tbody")!, this.states(s.behaviours), s.behaviour);
    document.querySelectorAll<HTMLTableRowElement>("#replay-stats tr[data-t0]").forEach((row) => {
      row.classList.toggle("current", Number(row.dataset.t0) <= t && t <= Number(row.dataset.t1));
    });
    if (!playing) {
      clearTimeout(this.detailTimer);
      this.detailTimer = window.setTimeout(() => void this.loadDetail(t), 150);
    }
    this.syncViewer();
  }

  /** Table 1 at the cursor, from the sample's bitmask (bit 2i released, 2i+1 suppressed). */
  states(bits: number | null | undefined): BehaviourStates {
    const out: BehaviourStates = {};
    this.names.forEach((n, i) => {
      out[n] = { released: bits != null && ((bits >> (2 * i)) & 1) === 1, suppressed: bits != null && ((bits >> (2 * i + 1)) & 1) === 1 };
    });
    return out;
  }

  /** The sample at t: from the full-rate window if it covers t, else the overview. */
  sampleAt(t: number): Sample {
    const d = this.detail;
    const a = d && d.from <= t && t <= d.to && d.samples.length ? d.samples : this.overview;
    const i = upper(a, t);
    return a[Math.max(0, i - 1)];
  }

  private async loadDetail(t: number) {
    const run = this.run;
    if (!run) return;
    const d = this.detail;
    if (d && d.from <= t - 2 && t + 2 <= d.to) return;
    const from = t - DETAIL_S, to = t + DETAIL_S, seq = ++this.detailSeq;
    const samples = await this.app.must(this.app.api.GET("/api/runs/{run_id}/samples", {
      params: { path: { run_id: run.id }, query: { from, to, max: 1000 } },
    }));
    if (this.run !== run || seq !== this.detailSeq) return; // a newer window was asked for
    this.detail = { from, to, samples };
    if (Math.abs(this.t - t) < 1e-9) this.seek(t, true);
  }

  private syncViewer() {
    const run = this.run;
    if (!run || !this.viewerOn) return;
    const wait = this.viewerAt + VIEWER_MS - performance.now();
    clearTimeout(this.viewerTimer);
    if (wait > 0) { this.viewerTimer = window.setTimeout(() => this.syncViewer(), wait); return; }
    this.viewerAt = performance.now();
    void this.app.api.PUT("/api/viewer/replay", { body: { run_id: run.id, t: this.t } }).catch(() => undefined);
  }

  private renderStats() {
    const st = this.run?.stats ?? null;
    const n = (v: number | null | undefined, d = 1) => (v == null || Number.isNaN(v) ? "–" : v.toFixed(d));
    if (!st) { $("replay-stats").innerHTML = "<p>No statistics stored (the run did not end normally).</p>"; return; }
    const passes = (st.passes ?? []).map((p) =>
      `<tr data-t0="${p.t_start_s}" data-t1="${p.t_end_s}"><td>${p.pass}</td><td>${p.samples}</td><td>${n(p.lateral_error_cm?.std, 2)}</td>` +
      `<td>${n(p.lateral_error_cm?.mean, 2)}</td><td>${n(Math.max(Math.abs(p.lateral_error_cm?.min ?? NaN), Math.abs(p.lateral_error_cm?.max ?? NaN)), 2)}</td>` +
      `<td>${n(p.heading_error_rad?.std, 4)}</td></tr>`).join("");
    const turns = (st.turns ?? []).map((q) =>
      `<tr data-t0="${q.t_start_s}" data-t1="${q.t_end_s}"><td>${q.from_pass}→${q.from_pass + 1}</td><td>${n(q.start_lateral_error_cm)}</td>` +
      `<td>${n(q.max_lateral_error_cm)}</td><td>${n(q.max_heading_error_rad, 3)}</td><td>${n(q.exit_lateral_error_cm)}</td><td>${n(q.exit_heading_error_rad, 3)}</td></tr>`).join("");
    $("replay-stats").innerHTML =
      `<p>${st.passes_completed ?? "–"} of ${st.pass_count ?? "–"} passes completed${st.stopped_outside_field ? " · StopOutsideField stopped the robot" : ""}</p>` +
      `<table><thead><tr><th>pass</th><th>n</th><th>lat σ cm</th><th>mean cm</th><th>max |e| cm</th><th>head σ rad</th></tr></thead><tbody>${passes || `<tr><td colspan="6">no pass in the main field</td></tr>`}</tbody></table>` +
      `<table><thead><tr><th>turn</th><th>start cm</th><th>max cm</th><th>max rad</th><th>exit cm</th><th>exit rad</th></tr></thead><tbody>${turns || `<tr><td colspan="6">no headland turn</td></tr>`}</tbody></table>`;
  }
}

/** Index of the first sample later than t (binary search). */
function upper(a: { t: number }[], t: number): number {
  let lo = 0, hi = a.length;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (a[mid].t <= t) lo = mid + 1; else hi = mid; }
  return lo;
}

function fmtTime(s: number): string {
  const m = Math.floor(s / 60), sec = Math.floor(s % 60);
  return `${m}:${String(sec).padStart(2, "0")}`;
}
