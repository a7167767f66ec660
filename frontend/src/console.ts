// The console: one object that owns the REST client, the map, the tabs and the live state, and
// hands them to the survey wizard, the importer and the replay.
import { createApiClient, unwrap, type ApiClient, type ApiError } from "./api/client";
import { FieldFrame } from "./geo";
import { Layout } from "./layout";
import { errorText, renderBehaviours, renderLamps, setPill, Telemetry } from "./live";
import { takeTokenFromAddress } from "./login";
import { MapView, type CoverageShape, type FieldShape, type PassShape, type RobotShape, type RouteShape, type TurnShape, type XY } from "./map";
import { ErrorPlots, Scrolling } from "./plots";
import { PALETTES } from "./theme";
import type { FieldDetail, FirstTurn, Frame, RobotGeometry, RouteCheck, RouteStretch, RunEvent } from "./types";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
/** How long the speed or margin input rests before the route is checked again (ms). */
const ROUTE_CHECK_DELAY_MS = 300;
/** How often a run's worked area is fetched while it runs (ms). */
const COVERAGE_EVERY_MS = 3000;
/** The ended runs the server takes up again where their work stopped (`runs.writes.RESUMABLE`). */
export const RESUMABLE: ReadonlySet<string> = new Set(["interrupted", "stopped"]);
export type Tab = "mission" | "survey" | "import" | "replay";

export class Console {
  readonly api: ApiClient;
  readonly map: MapView;
  readonly telemetry: Telemetry;
  readonly plots: ErrorPlots;
  readonly series = new Scrolling(60);
  readonly layout = new Layout();
  tab: Tab = "mission";
  field: FieldDetail | null = null;
  frame: Frame | null = null;
  /** While replaying, live frames do not move the map's robot. */
  replaying = false;
  onTab: (tab: Tab) => void = () => {};
  onFrame: (f: Frame) => void = () => {};
  /** Before a field is shown (any field, whoever asked): the field editor lets go of its edit. */
  onFieldShown: (id: number) => void = () => {};
  /** The field editor is open: the map shows its preview, not the stored field's first turn. */
  editing = false;
  /** The route check for the run the mission panel would start (null: none, or it failed). */
  route: RouteCheck | null = null;
  private liveRun: number | null = null;
  private previewSeq = 0;
  private routeSeq = 0;
  private routeTimer: number | null = null;
  private coverageAt = 0;
  /** The field's run that was interrupted and may be resumed (null: none). */
  interruptedRun: number | null = null;
  private coverageBusy = false;

  constructor() {
    const tokenInput = $<HTMLInputElement>("token");
    // Opened from the link `rowpilot serve` prints (…/#token=…): logged in, the address cleaned.
    const fromAddress = takeTokenFromAddress();
    if (fromAddress) localStorage.setItem("rowpilot-token", fromAddress);
    tokenInput.value = localStorage.getItem("rowpilot-token") ?? "";
    this.api = createApiClient({ token: () => this.token() });
    this.map = new MapView($<HTMLCanvasElement>("map"));
    this.map.setPalette(PALETTES[this.layout.theme]);
    this.layout.onTheme = (p) => this.map.setPalette(p);
    // A resized window or a turned tablet: the whole field again, unless the operator moved the
    // view (or it follows the robot).
    this.map.onRefit = () => { if (!this.map.follow) this.fitField(); };
    this.map.tileUrl = localStorage.getItem("rowpilot-tiles") ?? "";
    $<HTMLInputElement>("tiles").value = this.map.tileUrl;
    $("tiles").addEventListener("change", (e) => {
      this.map.tileUrl = (e.target as HTMLInputElement).value.trim();
      localStorage.setItem("rowpilot-tiles", this.map.tileUrl);
      this.map.changed();
    });
    this.map.onCursor = (x, y) => {
      const geo = this.map.frame?.toWgs84(x, y);
      $("cursor").textContent = `field x ${x.toFixed(2)} m, y ${y.toFixed(2)} m` +
        (geo ? ` · WGS84 ${geo[0].toFixed(8)}°, ${geo[1].toFixed(8)}°` : "");
    };
    $<HTMLInputElement>("follow").addEventListener("change", (e) => { this.map.follow = (e.target as HTMLInputElement).checked; });
    $("fit").addEventListener("click", () => this.fitField());
    // Buttons as well as the wheel: a tablet at the field edge has no wheel.
    $("zoom-in").addEventListener("click", () => this.map.zoomBy(1.5));
    $("zoom-out").addEventListener("click", () => this.map.zoomBy(1 / 1.5));
    this.plots = new ErrorPlots($("plot-lateral"), $("plot-heading"));
    this.telemetry = new Telemetry(() => this.token(), (f) => this.live(f), (e) => this.event(e),
      (up) => setPill("conn", up ? "connected" : "offline", up));
    tokenInput.addEventListener("change", () => {
      localStorage.setItem("rowpilot-token", this.token());
      this.telemetry.connect();
    });
    this.wireEstop();
    this.wireMission();
    this.wireTabs();
    this.wireView();
    // A frame older than 2 s: the link is as good as gone.
    setInterval(() => {
      if (this.telemetry.connected && performance.now() - this.telemetry.lastFrameWall > 2000) setPill("conn", "no telemetry", false);
    }, 500);
  }

  token(): string { return $<HTMLInputElement>("token").value.trim(); }

  /** Await a typed REST call; throw the server's `detail` text on a 4xx. */
  must<D>(call: Promise<{ data?: D; error?: unknown; response: Response }>): Promise<D> { return unwrap(call); }

  say(text: string, good = false) {
    const el = $("message");
    el.textContent = text;
    el.className = "message" + (good ? " good" : "");
  }

  /** Run an action, showing its error (the server's words) in the message line. */
  async act(action: () => Promise<unknown>) {
    try { this.say(""); await action(); } catch (e) { this.say((e as Error).message); }
  }

  start() {
    this.telemetry.connect();
    void this.act(async () => {
      const geometry = await this.must(this.api.GET("/api/robot"));
      this.map.robotShape = robotShape(geometry);
      await this.loadFields();
    });
  }

  // --- fields ----------------------------------------------------------------------------

  async loadFields(select?: number) {
    const fields = await this.must(this.api.GET("/api/fields"));
    const sel = $<HTMLSelectElement>("field");
    sel.innerHTML = fields.map((f) => `<option value="${f.id}">${escapeHtml(f.name)}</option>`).join("");
    const id = select ?? (this.field && fields.some((f) => f.id === this.field!.id) ? this.field.id : fields[0]?.id);
    if (id != null) { sel.value = String(id); await this.showField(id); }
  }

  async showField(id: number, fit = true) {
    const detail = await this.must(this.api.GET("/api/fields/{field_id}", { params: { path: { field_id: id } } }));
    this.onFieldShown(id);
    if (this.route && this.route.field_id !== id) this.clearRoute();
    this.field = detail;
    const fr = detail.frame;
    this.map.frame = new FieldFrame(fr.lat0_deg, fr.lon0_deg, fr.x0_m, fr.y0_m);
    this.map.field = fieldShape(detail);
    $<HTMLSelectElement>("field").value = String(id);
    const s = detail.summary;
    $("field-summary").textContent = `${passText(s)} · working width ${s.working_width_m} m · first turn ${s.first_turn}` +
      ` · ${headlandText(s.headlands)}${noGoText(s.no_go_zones)} · version ${detail.version}`;
    $<HTMLInputElement>("margin").placeholder = `the field's: ${s.boundary_margin_m} m`;
    if (fit) this.fitField();
    await Promise.all([
      this.preview(),
      this.liveRun == null && !this.replaying ? this.showFieldCoverage(id) : null,
      this.showInterrupted(id),
    ]);
  }

  /** The field's last run, if it was interrupted (the server stopped or was killed while it
   * ran) or stopped with work left: what happened, and a button that takes it up where its
   * work stopped. */
  async showInterrupted(id: number) {
    const runs = await this.must(this.api.GET("/api/runs"));
    const last = runs.find((r) => r.field_id === id);
    const resumable = last && RESUMABLE.has(last.status) &&
      (last.stats?.passes_completed ?? 0) < (last.stats?.pass_count ?? Infinity) ? last : null;
    if (this.field?.id !== id) return;
    this.interruptedRun = this.liveRun == null ? resumable?.id ?? null : null;
    $("interrupted").hidden = this.interruptedRun == null;
    if (resumable) $("interrupted-text").textContent = `Run ${resumable.id} ${resumable.outcome ?? "interrupted"}.`;
    $("resume-interrupted").textContent = resumable ? `resume run ${resumable.id}` : "resume";
  }

  /** Take an interrupted run up where it stopped. */
  async resumeRun(id: number) {
    await this.must(this.api.POST("/api/runs/{run_id}/resume", { params: { path: { run_id: id } } }));
    this.interruptedRun = null;
    $("interrupted").hidden = true;
    this.map.track = []; this.map.turns = []; this.series.clear();
    $<HTMLInputElement>("follow").checked = this.map.follow = true;
    this.say(`run ${id} resumed where it stopped`, true);
  }

  /** The field's worked area over all its runs, on the map and in the mission panel. */
  async showFieldCoverage(id: number) {
    const c = await this.must(this.api.GET("/api/fields/{field_id}/coverage", { params: { path: { field_id: id } } }));
    if (this.field?.id !== id || this.liveRun != null || this.replaying) return;
    this.showCoverage(c);
    const left = c.passes.filter((p) => p.fraction < 0.98).length;
    $("finish").hidden = !c.run_ids.length || !left;
    $("finish").textContent = `finish this field (${left} pass${left === 1 ? "" : "es"} left)`;
    $("field-coverage").textContent = c.run_ids.length
      ? `field worked ${percent(c.fraction)} over ${c.run_ids.length} run${c.run_ids.length === 1 ? "" : "s"}` +
        ` · ${c.gaps.features.length} missed strip${c.gaps.features.length === 1 ? "" : "s"} over 5 cm`
      : "field not worked yet";
  }

  /** A coverage (a run's or a field's) on the map (null: none). */
  showCoverage(c: CoverageLike | null) {
    this.map.coverage = c && this.map.frame ? coverageShape(c, this.map.frame) : null;
    this.map.changed();
  }

  /** The live run's worked area: fetched every few seconds while it runs, and once at its end. */
  private async liveCoverage(runId: number, force = false) {
    const now = performance.now();
    if (this.coverageBusy || (!force && now - this.coverageAt < COVERAGE_EVERY_MS)) return;
    this.coverageBusy = true; this.coverageAt = now;
    try {
      const c = await this.must(this.api.GET("/api/runs/{run_id}/coverage", { params: { path: { run_id: runId } } }));
      if (this.replaying || (this.liveRun !== runId && !force)) return;
      this.showCoverage(c);
      setPill("worked", `worked ${percent(c.fraction)}`, c.gaps.features.length === 0 ? null : false);
      $("worked").hidden = false;
      $("worked").title = `the hoe has worked ${c.worked_area_m2.toFixed(1)} of ${c.target_area_m2.toFixed(1)} m² of run ${runId}'s passes` +
        `; ${c.gaps.features.length} missed strip${c.gaps.features.length === 1 ? "" : "s"} over 5 cm`;
    } catch { /* the next frame asks again */ } finally { this.coverageBusy = false; }
  }

  fitField() {
    const f = this.map.field;
    if (!f) return;
    $<HTMLInputElement>("follow").checked = this.map.follow = false;
    this.map.fit([...f.main, ...f.headlands.flat()]);
    this.map.autoFit = true;
  }

  /** The first turn the run will make with the chosen direction, drawn before the start, and
   * the route check for the whole run. */
  async preview() {
    const seq = ++this.previewSeq;
    if (!this.field || this.liveRun != null || this.editing) return;
    const route = this.checkRoute();
    // The first turn as the run would drive it: its direction, speed and boundary margin.
    const { speed_mps, ...rest } = this.runSettings();
    const query = { ...rest, ...(Number.isFinite(speed_mps) && speed_mps > 0 ? { speed_mps } : {}) };
    const r = await this.must(this.api.GET("/api/fields/{field_id}/first-turn", {
      params: { path: { field_id: this.field.id }, query },
    }));
    if (seq !== this.previewSeq || this.editing) return;
    this.applyPreview(r);
    await route;
  }

  /** The run's settings as the mission panel would start it (what the route check is asked). */
  private runSettings() {
    const turn = $<HTMLSelectElement>("turn").value;
    const margin = $<HTMLInputElement>("margin").value.trim();
    return {
      speed_mps: Number($<HTMLInputElement>("speed").value),
      ...(turn ? { first_turn: turn as "left" | "right" } : {}),
      ...(margin !== "" ? { boundary_margin_m: Number(margin) } : {}),
    };
  }

  /** Check the route the run would drive (the server sweeps the robot's contour along it): draw
   * it, say whether it fits, and let Start go only when it does or the operator overrides. Its
   * errors go to the route line, not the message line: they come while the operator types. */
  async checkRoute() {
    const seq = ++this.routeSeq;
    if (this.routeTimer != null) { clearTimeout(this.routeTimer); this.routeTimer = null; }
    if (!this.field || this.liveRun != null || this.editing) return;
    const { speed_mps, ...rest } = this.runSettings();
    const query = { ...rest, ...(Number.isFinite(speed_mps) && speed_mps > 0 ? { speed_mps } : {}) };
    let r: RouteCheck;
    try {
      r = await this.must(this.api.GET("/api/fields/{field_id}/route", { params: { path: { field_id: this.field.id }, query } }));
    } catch (e) {
      if (seq === this.routeSeq) this.showRoute(null, `route not checked: ${(e as Error).message}`);
      return;
    }
    if (seq !== this.routeSeq || this.liveRun != null || this.editing || r.field_id !== this.field?.id) return;
    this.showRoute(r);
  }

  /** The first turn and the route check again once the input has rested (the speed or margin
   * being typed: the turn chosen depends on both). */
  private checkRouteSoon() {
    if (this.routeTimer != null) clearTimeout(this.routeTimer);
    this.routeTimer = window.setTimeout(() => { this.routeTimer = null; void this.preview(); }, ROUTE_CHECK_DELAY_MS);
  }

  /** Show a route check (null: none; `why` says why not) on the map and in the panel. */
  showRoute(r: RouteCheck | null, why = "") {
    const override = $<HTMLInputElement>("route-override");
    // An override is for the misfits the operator saw: another answer asks again.
    if (!r || r.fits || r.line !== this.route?.line) override.checked = false;
    this.route = r;
    this.map.route = r ? routeShape(r) : null;
    // A start refused for the route: its words no longer hold once the route fits.
    if (r?.fits && /^route does not fit/.test($("message").textContent ?? "")) this.say("");
    const line = $("route-line");
    line.textContent = r ? r.line : why;
    line.className = "route-line " + (r ? (r.fits ? "good" : "bad") : "");
    const misfits = r ? r.stretches.filter((s) => !s.fits) : [];
    const list = $("route-misfits");
    list.innerHTML = "";
    for (const s of misfits) {
      const li = document.createElement("li");
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = misfitText(s);
      b.title = (s.words ?? s.problem ?? s.label) + " — click to show it on the map";
      b.addEventListener("click", () => {
        $<HTMLInputElement>("follow").checked = this.map.follow = false;
        this.map.view.cx = s.at[0]; this.map.view.cy = s.at[1];
        this.map.view.scale = Math.max(this.map.view.scale, 30);
        this.map.changed();
      });
      li.append(b);
      list.append(li);
    }
    list.hidden = !misfits.length;
    this.gateStart();
    this.map.changed();
  }

  /** Start is for a route that fits, or one the operator has explicitly chosen to start anyway;
   * never from the field editor's preview. */
  gateStart() {
    const misfit = this.route != null && !this.route.fits;
    $("route-override-box").hidden = !misfit;
    $<HTMLButtonElement>("start").disabled = this.editing || (misfit && !$<HTMLInputElement>("route-override").checked);
  }

  /** No route to show (a run is on, the field is being edited, another view has the map). */
  clearRoute() {
    this.routeSeq++;
    if (this.routeTimer != null) { clearTimeout(this.routeTimer); this.routeTimer = null; }
    this.showRoute(null);
  }

  private applyPreview(r: FirstTurn) {
    if (this.map.field) this.map.field.passes = runPassShapes(r.passes, this.field?.pass_plan);
    this.map.preview = r.turn ? turnShape(r.turn) : null;
    $("preview").textContent = r.turn
      ? `first turn: ${r.first_turn}, ${r.pass_count} passes` + (r.warning ? ` — ${r.warning}` : "")
      : `${r.pass_count} pass${r.pass_count === 1 ? "" : "es"}, no turn` + (r.warning ? ` — ${r.warning}` : "");
    $("preview").className = r.warning ? "warn" : "";
    this.map.changed();
  }

  // --- emergency stop, on every screen ----------------------------------------------------

  private wireEstop() {
    const estop = async () => {
      // No token, no typed wrapper: nothing may stand between the button and the request.
      await fetch("/api/estop", { method: "POST", headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ source: "console", reason: "console button" }) });
    };
    $("estop").addEventListener("click", () => void estop());
    document.addEventListener("keydown", (ev) => {
      if (ev.code === "Space" && !(ev.target instanceof HTMLInputElement || ev.target instanceof HTMLSelectElement || ev.target instanceof HTMLTextAreaElement)) {
        ev.preventDefault();
        void estop();
      }
    });
    $("reset").addEventListener("click", () => {
      if (!confirm("Release the emergency stop? Check that the robot and the field are safe. A run it stopped stays paused until you resume it.")) return;
      void this.act(async () => {
        const r = await this.must(this.api.POST("/api/estop/reset"));
        if (r.estop) this.say(`still active: ${r.sources.join(", ")}`);
      });
    });
  }

  // --- mission panel ------------------------------------------------------------------------

  private wireMission() {
    $<HTMLSelectElement>("field").addEventListener("change", (ev) =>
      void this.act(() => this.showField(Number((ev.target as HTMLSelectElement).value))));
    $<HTMLSelectElement>("turn").addEventListener("change", () => void this.act(() => this.preview()));
    for (const id of ["speed", "margin"]) $(id).addEventListener("input", () => this.checkRouteSoon());
    $("route-override").addEventListener("change", () => this.gateStart());
    $("resume-interrupted").addEventListener("click", () => void this.act(async () => {
      if (this.interruptedRun != null) await this.resumeRun(this.interruptedRun);
    }));
    $<HTMLInputElement>("show-route").addEventListener("change", (e) => { this.map.showRoute = (e.target as HTMLInputElement).checked; this.map.changed(); });
    $<HTMLInputElement>("show-coverage").addEventListener("change", (e) => { this.map.showCoverage = (e.target as HTMLInputElement).checked; this.map.changed(); });
    $("finish").addEventListener("click", () => void this.act(() => this.startRun(true)));
    $("start").addEventListener("click", () => void this.act(() => this.startRun(false)));
    for (const action of ["pause", "resume", "stop"] as const) {
      $(action).addEventListener("click", () => void this.act(async () => {
        const id = this.frame?.run_id;
        if (id == null) throw new Error("no run in progress");
        const path = `/api/runs/{run_id}/${action}` as const;
        await this.must(this.api.POST(path, { params: { path: { run_id: id } } }));
      }));
    }
  }

  /** Start a run with the mission panel's settings (``finish``: only the passes left). */
  private async startRun(finish: boolean) {
    const overridden = $<HTMLInputElement>("route-override").checked;
    const call = this.api.POST("/api/runs", { body: {
      field_id: Number($<HTMLSelectElement>("field").value),
      mission: $<HTMLSelectElement>("mission").value as "gps" | "map-rows" | "follow-rows",
      ...this.runSettings(),
      allow_misfit: overridden,
      finish,
    } });
    let r;
    try { r = await this.must(call); } catch (e) {
      // The server checked a route the panel had not (yet): show the one it refused.
      if ((e as ApiError).status === 422 && /route does not fit/.test((e as Error).message)) void this.checkRoute();
      throw e;
    }
    this.map.track = []; this.map.turns = []; this.map.mappedPoints = []; this.map.mappedRows = []; this.series.clear();
    this.showCoverage(null);
    $<HTMLInputElement>("follow").checked = this.map.follow = true;
    // On a phone the sheet folds away: the operator watches the robot on the map.
    if (this.layout.phone) this.layout.openSheet(false);
    this.say(finish ? `run ${r.id} started: finishing the field` : `run ${r.id} started`, true);
  }

  private wireTabs() {
    document.querySelectorAll<HTMLButtonElement>("nav.tabs button").forEach((b) => b.addEventListener("click", () => {
      this.setTab(b.dataset.tab as Tab);
      if (this.layout.phone) this.layout.openSheet(true);
    }));
  }

  setTab(tab: Tab) {
    if (tab !== this.tab) this.say("");
    this.tab = tab;
    document.querySelectorAll<HTMLButtonElement>("nav.tabs button").forEach((b) => b.classList.toggle("on", b.dataset.tab === tab));
    document.querySelectorAll<HTMLElement>("aside section[data-tab]").forEach((s) => { s.hidden = s.dataset.tab !== tab; });
    this.onTab(tab);
  }

  /** Map or 3D view in the main area. */
  private wireView() {
    const show3d = async (on: boolean) => {
      $("view-map").classList.toggle("on", !on); $("view-3d").classList.toggle("on", on);
      $("map-pane").hidden = on; $("pane-3d").hidden = !on;
      if (on) {
        const frame = $<HTMLIFrameElement>("viewer");
        const v = await this.must(this.api.GET("/api/viewer"));
        if (!v.enabled || v.port == null) { $("viewer-off").hidden = false; frame.hidden = true; return; }
        const url = `${location.protocol}//${location.hostname}:${v.port}/`;
        $<HTMLAnchorElement>("viewer-link").href = url;
        if (frame.src !== url) frame.src = url;
        $("viewer-off").hidden = true; frame.hidden = false;
      }
    };
    $("view-map").addEventListener("click", () => void this.act(() => show3d(false)));
    $("view-3d").addEventListener("click", () => void this.act(() => show3d(true)));
  }

  // --- live telemetry ---------------------------------------------------------------------

  private live(f: Frame) {
    this.frame = f;
    setPill("mode", f.mode ?? "–", null);
    setPill("gps", `GPS ${f.gps_quality ?? "–"}`, f.gps_quality === "rtk_fixed");
    const hitch = f.hitch;
    setPill("hitch", hitch ? `hitch ${(hitch.height_m * 100).toFixed(0)} cm` : "hitch –", null);
    setPill("run", f.run_id == null ? "no run" : `run ${f.run_id}, pass ${f.pass}${f.paused ? " (paused)" : ""}`, null);
    setPill("active", `active: ${f.transmitted ?? "none"}`, null);
    const store = $("store");
    store.hidden = f.store?.ok !== false;
    store.title = f.store?.reason ?? "the run store";
    // Why the robot stands: a paused run waits for the operator, whatever stopped it.
    const state = $("run-state");
    const paused = f.run_status === "paused";
    const why = [
      paused ? `Paused: ${f.pause_reason ?? "by the operator"}.` : "",
      f.store?.ok === false ? `The run store cannot write: ${f.store.reason ?? "unknown"}.` : "",
      paused ? (f.estop ? "Reset the emergency stop, then resume when it is safe." : "Resume when it is safe.") : "",
    ].filter(Boolean).join(" ");
    state.hidden = !why;
    state.textContent = why;
    $("resume").classList.toggle("due", paused && !f.estop);
    $("estop").classList.toggle("active", !!f.estop);
    $("estop").dataset.active = String(!!f.estop);
    document.body.classList.toggle("estopped", !!f.estop);
    renderLamps($("lamps"), f.lamps ?? {});
    $("errors").textContent = errorText(f);
    renderBehaviours($("behaviours").querySelector("tbody")!, f.behaviours ?? {}, f.transmitted);
    if (f.run_id !== this.liveRun) {
      const started = f.run_id != null, ended = this.liveRun;
      this.liveRun = f.run_id ?? null;
      // The run that ended: its last worked area, then (when the map is free) the field's.
      if (ended != null && !this.replaying) void this.liveCoverage(ended, true).then(() => {
        if (this.liveRun == null && !this.replaying && this.field) {
          void this.showFieldCoverage(this.field.id).catch(() => {});
          void this.showInterrupted(this.field.id).catch(() => {});
        }
      });
      if (started) $("interrupted").hidden = $("finish").hidden = true;
      if (started) {
        this.map.preview = null;
        this.clearRoute();
        this.plots.offset = f.t ?? 0;
        this.series.clear();
        if (this.map.follow) this.map.view.scale = Math.max(this.map.view.scale, 25);
        if (f.field_id != null && f.field_id !== this.field?.id) void this.act(() => this.showField(f.field_id!, false));
      } else void this.act(() => this.preview());
    }
    const p = this.posOf(f);
    if (!this.replaying) {
      this.map.setRobot(p ? { ...p, wheels: (f.wheels ?? []).map((w) => w.angle_rad ?? null), estop: !!f.estop } : null);
      if (p && f.run_id != null) {
        const last = this.map.track[this.map.track.length - 1];
        if (!last || Math.hypot(p.x - last.x, p.y - last.y) > 0.05) this.map.track.push({ x: p.x, y: p.y, e: f.lateral_error_m ?? 0 });
      }
    }
    if (f.run_id != null && !this.replaying) void this.liveCoverage(f.run_id);
    if (f.run_id != null && f.t != null && f.lateral_error_m != null && f.heading_error_rad != null) {
      this.series.push(f.t, f.lateral_error_m, f.heading_error_rad);
      this.plots.set(this.series);
    }
    this.onFrame(f);
  }

  /** The robot's position in the map's frame (from WGS84, so any field's frame works). */
  posOf(f: Frame): { x: number; y: number; heading: number } | null {
    const p = f.pose;
    if (!p) return null;
    if (this.map.frame && p.lat != null && p.lon != null) {
      const [x, y] = this.map.frame.toLocal(p.lat, p.lon);
      return { x, y, heading: p.heading };
    }
    return { x: p.x, y: p.y, heading: p.heading };
  }

  private event(e: RunEvent) {
    if (this.replaying || !e.data) return;
    if (e.kind === "headland_path") {
      this.map.turns.push(turnShape(e.data as { points?: Record<string, number[]>; path?: number[][] }));
      this.map.changed();
    } else if (e.kind === "mapped_rows") {
      // FollowRow's c1 and c2 of each image, in the run's field frame (= the map's in a run).
      for (const p of (e.data as { points?: number[][] }).points ?? []) this.map.mappedPoints.push([p[0], p[1]]);
      this.map.changed();
    }
  }
}

export function fieldShape(d: FieldDetail): FieldShape {
  return {
    main: d.frame.main as XY[],
    headlands: d.frame.headlands as XY[][],
    rows: d.frame.rows as XY[][],
    passes: d.pass_plan.map(passShape),
    noGo: d.frame.no_go.map((z) => z.map((p) => [p[0], p[1]] as XY)),
    cells: d.summary.cells,
  };
}

type PassLike = { start: number[]; end: number[]; path?: number[][] | null; cell?: number | null; transit?: number[][] | null };

/** A pass to draw: its path when it has one (a curved pass), else start to end; its cell and
 * transit when it comes with them (a pass of the field's plan). */
export function passShape(p: PassLike): PassShape {
  const start: XY = [p.start[0], p.start[1]], end: XY = [p.end[0], p.end[1]];
  const path = (p.path ?? []).map((q) => [q[0], q[1]] as XY);
  const transit = (p.transit ?? []).map((q) => [q[0], q[1]] as XY);
  return { start, end, path: path.length >= 2 ? path : [start, end], cell: p.cell ?? null, transit };
}

/** How far a run's pass may lie from the plan's pass of the same index and still be that pass (m). */
const SAME_PASS_M = 0.01;

/** A run's passes (`/first-turn`, which has no cells): each takes its cell and transit from the
 * field's plan when it is the plan's pass of the same index; the last one driven has no transit. */
export function runPassShapes(passes: PassLike[], plan: FieldDetail["pass_plan"] | undefined): PassShape[] {
  const near = (a: number[], b: number[]) => Math.hypot(a[0] - b[0], a[1] - b[1]) < SAME_PASS_M;
  return passes.map((p, k) => {
    const q = plan?.[k];
    const same = q != null && near(p.start, q.start) && near(p.end, q.end);
    return passShape({ ...p, cell: same ? q.cell : null, transit: same && k < passes.length - 1 ? q.transit : [] });
  });
}

/** "47 passes in 4 cells" ("40 passes" for a field worked in one part). */
export function passText(s: FieldDetail["summary"]): string {
  return `${s.passes} passes` + (s.cells > 1 ? ` in ${s.cells} cells` : "");
}

/** " · 1 no-go zone" ("" for none). */
export function noGoText(zones: number): string {
  return zones ? ` · ${zones} no-go zone${zones === 1 ? "" : "s"}` : "";
}

/** A bearing to one decimal in [0, 360): 359.99998 is "0.0". */
export function bearingText(deg: number): string {
  return ((((Math.round(deg * 10) / 10) % 360) + 360) % 360).toFixed(1);
}

/** Where the headlands come from, in words: "end headlands 12 m, rows by the longest edge (0.0°)". */
export function headlandText(h: FieldDetail["summary"]["headlands"]): string {
  if (h.layout === "surveyed") return "surveyed headlands";
  const width = h.headland_width_m != null ? ` ${h.headland_width_m} m` : "";
  const bearing = h.row_bearing_deg != null ? ` (${bearingText(h.row_bearing_deg)}°)` : "";
  const from = h.direction_from === "row bearing" ? "rows by the bearing given" : h.direction_from ? `rows by the ${h.direction_from}` : "rows";
  return `${h.layout}${width}, ${from}${bearing}`;
}

/** A route check as the map draws it. */
export function routeShape(r: RouteCheck): RouteShape {
  return {
    fits: r.fits,
    stretches: r.stretches.map((s) => ({
      label: s.label, fits: s.fits, at: [s.at[0], s.at[1]] as XY, outline: s.outline.map((p) => [p[0], p[1]] as XY),
    })),
  };
}

/** A misfit in a few words: "turn 1: 0.12 m out", "turn 3: cannot be built". */
export function misfitText(s: RouteStretch): string {
  if (s.clearance_m == null) return `${s.label}: cannot be built`;
  return `${s.label}: ${(-s.clearance_m).toFixed(2)} m out`;
}

export function turnShape(t: { points?: Record<string, number[]> | null; path?: number[][] | null }): TurnShape {
  const points: Record<string, XY> = {};
  for (const [k, v] of Object.entries(t.points ?? {})) points[k] = [v[0], v[1]];
  return { points, path: (t.path ?? []).map((p) => [p[0], p[1]] as XY) };
}

function robotShape(g: RobotGeometry): RobotShape {
  const xy = (p: number[]) => [p[0], p[1]] as XY;
  return {
    contour: g.contour.map(xy), wheels: g.wheels.map((w) => [w.x, w.y] as XY), wheelRadius: g.wheel_radius_m,
    wheelWidth: g.wheel_width_m, hoe: xy(g.hoe), antennas: g.antennas.map((a) => [a.x, a.y] as XY), camera: g.camera.footprint.map(xy),
  };
}

/** A coverage's polygons: what the map draws of a run's or a field's worked area. */
export type CoverageLike = { worked: GeoPolygons; gaps: GeoPolygons };
type GeoPolygons = { features: { geometry: { [key: string]: unknown } | null }[] };

/** The worked area and the gaps of a coverage (GeoJSON, [lon, lat]) in the map's frame. */
export function coverageShape(c: CoverageLike, frame: FieldFrame): CoverageShape {
  const polygons = (fc: GeoPolygons): XY[][][] => fc.features.flatMap((f) => {
    const g = f.geometry as { type?: string; coordinates?: unknown } | null;
    const list = (g?.type === "Polygon" ? [g.coordinates] : g?.type === "MultiPolygon" ? g.coordinates : []) as number[][][][];
    return list.map((rings) => rings.map((ring) => ring.map(([lon, lat]) => frame.toLocal(lat, lon) as XY)));
  });
  return { worked: polygons(c.worked), gaps: polygons(c.gaps) };
}

/** A fraction as a percentage with one decimal. */
export function percent(f: number): string { return `${(100 * f).toFixed(1)} %`; }

export function escapeHtml(s: string): string {
  return s.replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]!);
}
