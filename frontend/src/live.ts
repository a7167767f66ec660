// Live status: the telemetry WebSocket (with the console's heartbeats), the header pills, the
// five-lamp stack, Table 1 as it happens and the scrolling error plots.
import type { Frame, RunEvent } from "./types";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;

/** The paper's five lamps, top to bottom (§2.1), with their colours. */
export const LAMPS: [string, string, string][] = [
  ["headland_path_suppressed", "#f4f4f4", "white: FollowHeadlandPath suppressed"],
  ["emergency", "#e02020", "red: emergency stop"],
  ["gps_accurate", "#20b030", "green: GPS accurate (RTK fixed)"],
  ["manual", "#f0b400", "yellow: manual mode"],
  ["autonomous", "#1a6ef0", "blue: autonomous mode"],
];

export function setPill(id: string, text: string, ok: boolean | null) {
  const el = $(id);
  el.textContent = text;
  el.className = "pill" + (ok === null ? "" : ok ? " ok" : " bad");
}

export function renderLamps(el: HTMLElement, lamps: Record<string, boolean>) {
  el.innerHTML = LAMPS.map(([name, colour, title]) =>
    `<span title="${title}" data-lamp="${name}" class="${lamps[name] ? "on" : ""}" style="--c:${colour}"></span>`).join("");
}

export type BehaviourStates = Record<string, { released: boolean; suppressed: boolean }>;

/** Table 1 as it happens: released and suppressed per behaviour, the transmitting one marked. */
export function renderBehaviours(tbody: HTMLElement, states: BehaviourStates, transmitted: string | null | undefined) {
  tbody.innerHTML = Object.entries(states).map(([name, b]) =>
    `<tr class="${name === transmitted ? "active" : ""}"><td>${name}${name === transmitted ? " ◀" : ""}</td>` +
    `<td class="${b.released ? "yes" : "no"}">${b.released ? "1" : "0"}</td>` +
    `<td class="${b.suppressed ? "sup" : "no"}">${b.suppressed ? "1" : "0"}</td></tr>`).join("");
}

export function errorText(f: { estop?: boolean | null; emergency_sources?: Record<string, string> | null; lateral_error_m?: number | null;
  heading_error_rad?: number | null; speed_mps?: number | null; speed_setpoint_mps?: number | null }): string {
  if (f.estop) return `EMERGENCY STOP — ${Object.values(f.emergency_sources ?? {}).join("; ")}`;
  const cm = ((f.lateral_error_m ?? 0) * 100).toFixed(1), rad = (f.heading_error_rad ?? 0).toFixed(3);
  return `lateral ${cm} cm · heading ${rad} rad · speed ${(f.speed_mps ?? 0).toFixed(2)} / ${(f.speed_setpoint_mps ?? 0).toFixed(2)} m/s`;
}

/** The telemetry socket. Reconnects by itself; sends heartbeats while it has the token. The
 * token goes in the socket's first message ({"type": "auth"}), not in its URL: it is never in a
 * request line (nor in a proxy's or the server's access log).
 * Its frames have the generated types of the REST API: a telemetry frame is what
 * GET /api/state returns (TelemetryFrame), an event frame a stored run's event (RunEvent). */
export class Telemetry {
  private ws: WebSocket | null = null;
  private heartbeat: number | undefined;
  connected = false;
  /** The server took the token (its answer to the auth message); null: not answered yet. */
  operator: boolean | null = null;
  lastFrameWall = 0;

  constructor(
    private token: () => string,
    private onFrame: (f: Frame) => void,
    private onEvent: (e: RunEvent) => void,
    private onConnection: (up: boolean) => void,
  ) {}

  connect() {
    const old = this.ws;
    this.ws = null;
    old?.close();
    const t = this.token();
    const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws/telemetry`;
    const ws = new WebSocket(url);
    this.ws = ws;
    this.operator = null;
    ws.onopen = () => {
      if (t) ws.send(JSON.stringify({ type: "auth", token: t }));
      this.connected = true; this.onConnection(true);
    };
    ws.onclose = () => {
      if (this.ws !== ws) return;
      this.connected = false; this.onConnection(false);
      setTimeout(() => { if (this.ws === ws) this.connect(); }, 1000);
    };
    ws.onmessage = (msg) => {
      const f = JSON.parse(msg.data as string);
      this.lastFrameWall = performance.now();
      if (f.type === "auth") this.operator = f.operator === true;
      else if (f.type === "telemetry") this.onFrame(f as Frame);
      else if (f.type === "event") this.onEvent(f as RunEvent);
    };
    clearInterval(this.heartbeat);
    this.heartbeat = window.setInterval(() => {
      if (ws.readyState === WebSocket.OPEN && this.token()) ws.send(JSON.stringify({ type: "heartbeat" }));
    }, 250);
  }
}
