// Manual driving (Listen2RemoteControl): an on-screen joystick and the keyboard (arrow keys or
// W/A/S/D), in a chosen steering mode. While the stick is off centre the console repeats the
// command every 100 ms; the server takes the speed back to zero if it hears nothing for 0.5 s.

import type { DriveCommand, SteeringMode } from "./types";

const MAX_STEER_RAD = (85 * Math.PI) / 180;
const REPEAT_MS = 100;

export class Joystick {
  /** Stick position, each in [-1, 1]: forward speed and steering (positive to the left). */
  private stick = { fwd: 0, left: 0 };
  private keys = new Set<string>();
  private timer: number | undefined;
  private wasMoving = false;
  enabled = () => true;

  constructor(
    private pad: HTMLElement,
    private knob: HTMLElement,
    private mode: HTMLSelectElement,
    private maxSpeed: HTMLInputElement,
    private send: (cmd: DriveCommand) => Promise<void>,
    private show: (text: string) => void,
  ) {
    const setFromPointer = (e: PointerEvent) => {
      const r = pad.getBoundingClientRect();
      const nx = ((e.clientX - r.left) / r.width) * 2 - 1, ny = ((e.clientY - r.top) / r.height) * 2 - 1;
      const len = Math.hypot(nx, ny), k = len > 1 ? 1 / len : 1;
      this.stick = { fwd: -ny * k, left: -nx * k };
      this.update();
    };
    pad.addEventListener("pointerdown", (e) => { pad.setPointerCapture(e.pointerId); setFromPointer(e); });
    pad.addEventListener("pointermove", (e) => { if (pad.hasPointerCapture(e.pointerId)) setFromPointer(e); });
    const release = () => { this.stick = { fwd: 0, left: 0 }; this.update(); };
    pad.addEventListener("pointerup", release);
    pad.addEventListener("pointercancel", release);
    const driveKeys: Record<string, string> = {
      ArrowUp: "up", KeyW: "up", ArrowDown: "down", KeyS: "down", ArrowLeft: "left", KeyA: "left", ArrowRight: "right", KeyD: "right",
    };
    document.addEventListener("keydown", (e) => {
      const k = driveKeys[e.code];
      if (!k || !this.enabled() || isTyping(e.target)) return;
      e.preventDefault(); this.keys.add(k); this.fromKeys();
    });
    document.addEventListener("keyup", (e) => {
      const k = driveKeys[e.code];
      if (!k) return;
      this.keys.delete(k); this.fromKeys();
    });
    window.addEventListener("blur", () => { this.keys.clear(); release(); });
  }

  private fromKeys() {
    const has = (k: string) => (this.keys.has(k) ? 1 : 0);
    this.stick = { fwd: has("up") - has("down"), left: has("left") - has("right") };
    this.update();
  }

  command(): DriveCommand {
    return {
      speed_mps: Math.round(this.stick.fwd * Number(this.maxSpeed.value) * 100) / 100,
      steer_rad: Math.round(this.stick.left * MAX_STEER_RAD * 1000) / 1000,
      steering_mode: this.mode.value as SteeringMode,
    };
  }

  private update() {
    const { fwd, left } = this.stick;
    this.knob.style.transform = `translate(${-left * 50}%, ${-fwd * 50}%)`;
    const cmd = this.command();
    this.show(`${cmd.speed_mps.toFixed(2)} m/s, steer ${((cmd.steer_rad * 180) / Math.PI).toFixed(0)}° (${cmd.steering_mode})`);
    const moving = fwd !== 0 || left !== 0;
    if (moving && this.timer === undefined) {
      const tick = () => { void this.send(this.command()).catch(() => {}); };
      tick();
      this.timer = window.setInterval(tick, REPEAT_MS);
    } else if (!moving && this.timer !== undefined) {
      clearInterval(this.timer); this.timer = undefined;
    }
    if (!moving && this.wasMoving) void this.send(this.command()).catch(() => {}); // stop at once
    this.wasMoving = moving;
  }
}

export function isTyping(target: EventTarget | null): boolean {
  return target instanceof HTMLInputElement || target instanceof HTMLSelectElement || target instanceof HTMLTextAreaElement;
}
