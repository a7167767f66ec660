// Error plots (uPlot), like the paper's Figs 5, 6, 8 and 9: lateral error in cm and heading
// error in rad against time. Live, they scroll over the last minute; in replay they show the
// whole run with a vertical line at the replay cursor.
import uPlot from "uplot";
import { THEME_EVENT } from "./theme";

export type Series = { t: number[]; lat: number[]; head: number[] };

/** A colour of the page's theme (a CSS custom property of style.css), read when a plot draws. */
const themed = (name: string, fallback: string) => () =>
  getComputedStyle(document.documentElement).getPropertyValue(name).trim() || fallback;
const INK = themed("--ink", "#000"), GRID = themed("--soft-line", "#ccc");

export class ErrorPlots {
  readonly lateral: uPlot;
  readonly heading: uPlot;
  /** The replay cursor (s), drawn as a vertical line; null live. */
  cursor: number | null = null;
  /** Times are shown from this one (the run's start), so the axis reads seconds into the run. */
  offset = 0;

  constructor(latEl: HTMLElement, headEl: HTMLElement, width = 330) {
    const marker = (u: uPlot) => {
      if (this.cursor == null) return;
      const x = u.valToPos(this.cursor - this.offset, "x", true), ctx = u.ctx;
      ctx.save(); ctx.strokeStyle = "#1f4fd1"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(x, u.bbox.top); ctx.lineTo(x, u.bbox.top + u.bbox.height); ctx.stroke(); ctx.restore();
    };
    // At least ±span on the y axis, so centimetre noise is not blown up to fill the plot.
    const make = (el: HTMLElement, title: string, digits: number, colour: string, span: number) => new uPlot({
      title, width, height: 150, legend: { show: false },
      scales: { x: { time: false }, y: { range: (_u, lo, hi) => [Math.min(lo ?? 0, -span), Math.max(hi ?? 0, span)] } },
      axes: [{ label: "t into the run (s)", size: 36, stroke: INK, grid: { stroke: GRID }, ticks: { stroke: GRID } },
        { size: 48, stroke: INK, grid: { stroke: GRID }, ticks: { stroke: GRID } }],
      hooks: { draw: [marker] },
      series: [{}, { stroke: colour, width: 1.5, value: (_u, v) => (v == null ? "–" : v.toFixed(digits)) }],
    }, [[], []], el);
    this.lateral = make(latEl, "lateral error (cm)", 1, "#c0392b", 6);
    this.heading = make(headEl, "heading error (rad)", 3, "#1f6fb2", 0.03);
    // As wide as the panel they are in (a phone's sheet, a tablet's narrower panel).
    for (const [el, plot] of [[latEl, this.lateral], [headEl, this.heading]] as const) {
      new ResizeObserver(() => {
        const w = Math.round(el.clientWidth);
        if (w > 0 && Math.abs(w - plot.width) > 1) plot.setSize({ width: w, height: 150 });
      }).observe(el);
    }
    document.addEventListener(THEME_EVENT, () => this.redraw());
  }

  set(s: Series) {
    const t = s.t.map((v) => v - this.offset);
    this.lateral.setData([t, s.lat.map((v) => v * 100)]);
    this.heading.setData([t, s.head]);
  }

  /** Draw again (in the theme's colours, after a switch). */
  redraw() { this.lateral.redraw(false, true); this.heading.redraw(false, true); }

  setCursor(t: number | null) {
    this.cursor = t;
    this.lateral.redraw(false, false);
    this.heading.redraw(false, false);
  }
}

/** A time series that keeps only its last `seconds`. */
export class Scrolling implements Series {
  t: number[] = []; lat: number[] = []; head: number[] = [];
  constructor(private seconds: number) {}
  push(t: number, lat: number, head: number) {
    if (this.t.length && t < this.t[this.t.length - 1]) this.clear(); // a new run or clock
    this.t.push(t); this.lat.push(lat); this.head.push(head);
    let drop = 0;
    while (drop < this.t.length && this.t[drop] < t - this.seconds) drop++;
    if (drop) { this.t.splice(0, drop); this.lat.splice(0, drop); this.head.splice(0, drop); }
  }
  clear() { this.t = []; this.lat = []; this.head = []; }
}
