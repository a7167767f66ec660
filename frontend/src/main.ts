// Rowpilot operator console: map, mission panel, emergency stop, live status.
import "./style.css";
import "uplot/dist/uPlot.min.css";
import uPlot from "uplot";

type Pose = { x: number; y: number; heading: number; lat?: number; lon?: number };
type Wheel = { angle_rad: number | null; angle_setpoint_rad: number };
type Frame = {
  type: "telemetry"; t: number; mode: string; estop: boolean; emergency_sources: Record<string, string>;
  paused: boolean; run_id: number | null; pass: number | null; field_id: number | null;
  pose: Pose | null; true_pose: Pose | null; speed_setpoint_mps: number; speed_mps: number;
  lateral_error_m: number | null; heading_error_rad: number | null; gps_quality: string;
  transmitted: string | null; behaviours: Record<string, { released: boolean; suppressed: boolean }>;
  lamps: Record<string, boolean>; wheels: Wheel[];
};
type FieldDetail = {
  id: number; name: string;
  frame: { main: number[][]; headlands: number[][][]; rows: number[][][] };
  pass_plan: { start: number[]; end: number[] }[];
};

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
const LAMP_COLOURS: Record<string, string> = {
  headland_path_suppressed: "#fff", emergency: "#e00", gps_accurate: "#0a0", manual: "#eb0", autonomous: "#06f",
};
// The robot, vehicle frame (x forward, y left): contour and wheel positions (paper §2.1).
const CONTOUR = [[1.33, 0.875], [-1.47, 0.875], [-1.47, -0.875], [1.33, -0.875]];
const WHEELS = [[0.955, 0.75], [0.955, -0.75], [-0.955, 0.75], [-0.955, -0.75]];

const state = {
  field: null as FieldDetail | null,
  frame: null as Frame | null,
  track: [] as { x: number; y: number; e: number }[],
  headlandPath: [] as number[][],
  view: { cx: 0, cy: 0, scale: 12 },
  ws: null as WebSocket | null,
};

const tokenInput = $<HTMLInputElement>("token");
tokenInput.value = localStorage.getItem("rowpilot-token") ?? "";
tokenInput.addEventListener("change", () => {
  localStorage.setItem("rowpilot-token", tokenInput.value.trim());
  connect();
});
const token = () => tokenInput.value.trim();

async function api(method: string, path: string, body?: unknown): Promise<any> {
  const headers: Record<string, string> = { "Content-Type": "application/json" };
  if (token()) headers.Authorization = `Bearer ${token()}`;
  const r = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const data = r.headers.get("content-type")?.includes("json") ? await r.json() : null;
  if (!r.ok) throw new Error(data?.detail ?? `${r.status} ${r.statusText}`);
  return data;
}

function say(text: string) { $("message").textContent = text; }

async function run(action: () => Promise<unknown>) {
  try { say(""); await action(); } catch (e) { say((e as Error).message); }
}

// --- emergency stop: always visible, also on the Space key ----------------------------------
async function estop() {
  await fetch("/api/estop", { method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ source: "console", reason: "console button" }) });
}
$("estop").addEventListener("click", () => void estop());
document.addEventListener("keydown", (ev) => {
  if (ev.code === "Space" && !(ev.target instanceof HTMLInputElement || ev.target instanceof HTMLSelectElement)) {
    ev.preventDefault();
    void estop();
  }
});
$("reset").addEventListener("click", () => {
  if (confirm("Release the emergency stop? The robot may move again.")) {
    void run(async () => {
      const r = await api("POST", "/api/estop/reset");
      if (r.estop) say(`still active: ${r.sources.join(", ")}`);
    });
  }
});

// --- mission panel ----------------------------------------------------------------------------
async function loadFields() {
  const fields: { id: number; name: string }[] = await api("GET", "/api/fields");
  const select = $<HTMLSelectElement>("field");
  select.innerHTML = fields.map((f) => `<option value="${f.id}">${f.name}</option>`).join("");
  if (fields.length) await showField(fields[0].id);
}
async function showField(id: number) {
  state.field = await api("GET", `/api/fields/${id}`);
  state.headlandPath = [];
  const main = state.field!.frame.main;
  state.view.cx = main.reduce((s, p) => s + p[0], 0) / main.length;
  state.view.cy = main.reduce((s, p) => s + p[1], 0) / main.length;
}
$<HTMLSelectElement>("field").addEventListener("change", (ev) => void showField(Number((ev.target as HTMLSelectElement).value)));
$("start").addEventListener("click", () => void run(async () => {
  const turn = $<HTMLSelectElement>("turn").value;
  const r = await api("POST", "/api/runs", {
    field_id: Number($<HTMLSelectElement>("field").value),
    speed_mps: Number($<HTMLInputElement>("speed").value),
    ...(turn ? { first_turn: turn } : {}),
  });
  state.track = [];
  say(`run ${r.id} started`);
}));
for (const action of ["pause", "resume", "stop"]) {
  $(action).addEventListener("click", () => void run(async () => {
    const id = state.frame?.run_id;
    if (id == null) throw new Error("no run in progress");
    await api("POST", `/api/runs/${id}/${action}`);
  }));
}

// --- telemetry ----------------------------------------------------------------------------------
let heartbeat: number | undefined;
function connect() {
  state.ws?.close();
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/telemetry` +
    (token() ? `?token=${encodeURIComponent(token())}` : "");
  const ws = new WebSocket(url);
  state.ws = ws;
  ws.onopen = () => { setPill("conn", "connected", true); };
  ws.onclose = () => { setPill("conn", "offline", false); if (state.ws === ws) setTimeout(connect, 1000); };
  ws.onmessage = (msg) => {
    const f = JSON.parse(msg.data);
    if (f.type === "telemetry") onFrame(f as Frame);
    else if (f.type === "event" && f.kind === "headland_path") state.headlandPath = f.data.path;
  };
  clearInterval(heartbeat);
  heartbeat = window.setInterval(() => {
    if (ws.readyState === WebSocket.OPEN && token()) ws.send(JSON.stringify({ type: "heartbeat" }));
  }, 250);
}

function setPill(id: string, text: string, ok: boolean | null) {
  const el = $(id);
  el.textContent = text;
  el.className = "pill" + (ok === null ? "" : ok ? " ok" : " bad");
}

function onFrame(f: Frame) {
  state.frame = f;
  setPill("mode", f.mode, null);
  setPill("gps", `GPS ${f.gps_quality}`, f.gps_quality === "rtk_fixed");
  setPill("run", f.run_id == null ? "no run" : `run ${f.run_id}, pass ${f.pass}${f.paused ? " (paused)" : ""}`, null);
  $("estop").classList.toggle("active", f.estop);
  $("estop").dataset.active = String(f.estop);
  $("lamps").innerHTML = Object.entries(f.lamps)
    .map(([name, on]) => `<span title="${name}" class="${on ? "on" : ""}" style="background:${LAMP_COLOURS[name] ?? "#888"}"></span>`)
    .join("");
  $("errors").textContent = f.estop
    ? `EMERGENCY STOP: ${Object.values(f.emergency_sources).join("; ")}`
    : `lateral ${((f.lateral_error_m ?? 0) * 100).toFixed(1)} cm, heading ${(f.heading_error_rad ?? 0).toFixed(3)} rad, ` +
      `speed ${f.speed_mps.toFixed(2)} / ${f.speed_setpoint_mps.toFixed(2)} m/s, ${f.transmitted ?? "–"}`;
  $("behaviours").querySelector("tbody")!.innerHTML = Object.entries(f.behaviours)
    .map(([n, b]) => `<tr><td>${n}</td><td class="${b.released ? "yes" : ""}">${b.released ? 1 : 0}</td>` +
      `<td class="${b.suppressed ? "sup" : ""}">${b.suppressed ? 1 : 0}</td></tr>`).join("");
  const p = f.pose;
  if (p && f.run_id != null) {
    const last = state.track[state.track.length - 1];
    if (!last || Math.hypot(p.x - last.x, p.y - last.y) > 0.05) state.track.push({ x: p.x, y: p.y, e: f.lateral_error_m ?? 0 });
  }
  if (p && $<HTMLInputElement>("follow").checked) { state.view.cx = p.x; state.view.cy = p.y; }
  if (f.run_id != null) plotFrame(f);
}

// --- scrolling plots of the lateral and heading error (like the paper's Figs 5, 6, 8, 9) ----
const PLOT_SECONDS = 60;
const series = { t: [] as number[], lat: [] as number[], head: [] as number[] };
function makePlot(id: string, label: string, scale: number): uPlot {
  return new uPlot(
    { title: label, width: 320, height: 150, legend: { show: false },
      scales: { x: { time: false } },
      axes: [{ label: "t (s)" }, {}],
      series: [{}, { stroke: "#d03020", scale: "y", value: (_u, v) => (v == null ? "–" : (v * scale).toFixed(2)) }] },
    [[], []],
    $(id),
  );
}
const plots = {
  lateral: makePlot("plot-lateral", "lateral error (m)", 1),
  heading: makePlot("plot-heading", "heading error (rad)", 1),
};
function plotFrame(f: Frame) {
  if (f.lateral_error_m == null || f.heading_error_rad == null) return;
  series.t.push(f.t); series.lat.push(f.lateral_error_m); series.head.push(f.heading_error_rad);
  while (series.t.length && series.t[0] < f.t - PLOT_SECONDS) { series.t.shift(); series.lat.shift(); series.head.shift(); }
  plots.lateral.setData([series.t, series.lat]);
  plots.heading.setData([series.t, series.head]);
}
(window as unknown as { rowpilot: unknown }).rowpilot = { plots, series };

// --- map: a local metric grid and the field geometry, drawn on a canvas (works offline) -------
const canvas = $<HTMLCanvasElement>("map");
const ctx = canvas.getContext("2d")!;
function toScreen(x: number, y: number): [number, number] {
  const { cx, cy, scale } = state.view;
  return [canvas.width / 2 + (x - cx) * scale, canvas.height / 2 - (y - cy) * scale];
}
function toField(sx: number, sy: number): [number, number] {
  const { cx, cy, scale } = state.view;
  return [cx + (sx - canvas.width / 2) / scale, cy - (sy - canvas.height / 2) / scale];
}
function poly(points: number[][], stroke: string, fill?: string, close = true) {
  if (points.length < 2) return;
  ctx.beginPath();
  points.forEach(([x, y], i) => { const [sx, sy] = toScreen(x, y); if (i) ctx.lineTo(sx, sy); else ctx.moveTo(sx, sy); });
  if (close) ctx.closePath();
  if (fill) { ctx.fillStyle = fill; ctx.fill(); }
  ctx.strokeStyle = stroke; ctx.stroke();
}
function draw() {
  const r = canvas.getBoundingClientRect();
  if (canvas.width !== Math.round(r.width) || canvas.height !== Math.round(r.height)) {
    canvas.width = Math.round(r.width); canvas.height = Math.round(r.height);
  }
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  // grid: 1 m lines, 10 m lines darker
  const [x0, y1] = toField(0, 0), [x1, y0] = toField(canvas.width, canvas.height);
  for (const [step, colour] of [[1, "#eee"], [10, "#ccc"]] as [number, string][]) {
    if (step * state.view.scale < 4) continue;
    ctx.strokeStyle = colour; ctx.beginPath();
    for (let x = Math.floor(x0 / step) * step; x <= x1; x += step) { const [sx] = toScreen(x, 0); ctx.moveTo(sx, 0); ctx.lineTo(sx, canvas.height); }
    for (let y = Math.floor(y0 / step) * step; y <= y1; y += step) { const [, sy] = toScreen(0, y); ctx.moveTo(0, sy); ctx.lineTo(canvas.width, sy); }
    ctx.stroke();
  }
  const f = state.field;
  if (f) {
    f.frame.headlands.forEach((h) => poly(h, "#a08040", "#e9dcc0"));
    poly(f.frame.main, "#3a8a3a", "#d4ecd0");
    ctx.setLineDash([6, 4]);
    f.pass_plan.forEach((p) => poly([p.start, p.end], "#3a5ac8", undefined, false));
    ctx.setLineDash([]);
  }
  poly(state.headlandPath, "#d03020", undefined, false);
  for (let i = 1; i < state.track.length; i++) {
    const a = state.track[i - 1], b = state.track[i];
    const e = Math.min(1, Math.abs(b.e) / 0.06);
    ctx.strokeStyle = `rgb(${Math.round(255 * e)}, ${Math.round(160 * (1 - e))}, 40)`;
    ctx.beginPath(); ctx.moveTo(...toScreen(a.x, a.y)); ctx.lineTo(...toScreen(b.x, b.y)); ctx.stroke();
  }
  const fr = state.frame, p = fr?.pose;
  if (p) {
    const c = Math.cos(p.heading), s = Math.sin(p.heading);
    const at = ([vx, vy]: number[]) => [p.x + c * vx - s * vy, p.y + s * vx + c * vy];
    poly(CONTOUR.map(at), fr!.estop ? "#c00" : "#222", "rgba(255,255,255,0.6)");
    WHEELS.forEach((w, i) => {
      const a = p.heading + (fr!.wheels[i]?.angle_rad ?? 0);
      const [wx, wy] = at(w);
      const dx = Math.cos(a) * 0.375, dy = Math.sin(a) * 0.375;
      ctx.lineWidth = 4; poly([[wx - dx, wy - dy], [wx + dx, wy + dy]], "#111", undefined, false); ctx.lineWidth = 1;
    });
    const [hx, hy] = toScreen(...(at([-1.4, 0]) as [number, number]));
    ctx.fillStyle = "#c00"; ctx.beginPath(); ctx.arc(hx, hy, 4, 0, 2 * Math.PI); ctx.fill();
  }
  requestAnimationFrame(draw);
}
let drag: [number, number] | null = null;
canvas.addEventListener("mousedown", (e) => { drag = [e.offsetX, e.offsetY]; $<HTMLInputElement>("follow").checked = false; });
window.addEventListener("mouseup", () => { drag = null; });
canvas.addEventListener("mousemove", (e) => {
  if (drag) { state.view.cx -= (e.offsetX - drag[0]) / state.view.scale; state.view.cy += (e.offsetY - drag[1]) / state.view.scale; drag = [e.offsetX, e.offsetY]; }
  const [x, y] = toField(e.offsetX, e.offsetY);
  $("cursor").textContent = `x ${x.toFixed(2)} m, y ${y.toFixed(2)} m (field frame)`;
});
canvas.addEventListener("wheel", (e) => { e.preventDefault(); state.view.scale = Math.min(200, Math.max(1, state.view.scale * (e.deltaY < 0 ? 1.2 : 1 / 1.2))); }, { passive: false });

void loadFields().catch((e) => say((e as Error).message));
connect();
requestAnimationFrame(draw);
