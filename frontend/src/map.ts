// The map: a canvas in the field's local metric frame (x east, y north, metres) with a metric
// grid, the field geometry, paths, the GPS track and the robot to scale. It works offline; a
// web-mercator tile layer is drawn underneath only when the operator configures a tile URL.
import type { FieldFrame } from "./geo";
import { errorColourOf, PALETTES, type MapPalette } from "./theme";

export type XY = [number, number];
export type TrackPoint = { x: number; y: number; e: number };
export type RobotShape = {
  contour: XY[];
  wheels: XY[];
  wheelRadius: number;
  wheelWidth: number;
  hoe: XY;
  antennas: XY[];
  camera: XY[];
};
export type RobotPose = { x: number; y: number; heading: number; wheels: (number | null)[]; estop: boolean };
/** A planned pass: where it starts and ends, and its path (a curve's waypoints; [start, end] if
 * straight); the cell it works (null: not known, as for a first turn the plan does not list) and
 * the transit from its end through the headland to the next pass, in another cell (or none). */
export type PassShape = { start: XY; end: XY; path: XY[]; cell: number | null; transit: XY[] };
/** A field to draw; `noGo` its no-go zones, `cells` how many parts its main field is worked in. */
export type FieldShape = { main: XY[]; headlands: XY[][]; rows: XY[][]; passes: PassShape[]; noGo: XY[][]; cells: number };
export type TurnShape = { points: Record<string, XY>; path: XY[] };
/** One stretch of the route check (a pass or a turn): the area the robot's contour sweeps on it,
 * whether it fits, and where its clearance is smallest. */
export type RouteStretchShape = { label: string; fits: boolean; outline: XY[]; at: XY };
/** The route check drawn before the start: every stretch in driving order. */
export type RouteShape = { fits: boolean; stretches: RouteStretchShape[] };
/** What the route layer drew last (tests read it back; the canvas carries it as data-route-*). */
export type RouteDrawn = { fit: number; misfit: number; markers: number };
/** What the hoe worked (a run's or a field's coverage): polygons as rings, the first ring the
 * outline and the rest holes, in the map's frame; the gaps are the unworked strips over 5 cm. */
export type CoverageShape = { worked: XY[][][]; gaps: XY[][][] };
/** What the coverage layer drew last (the canvas carries it as data-coverage-*). */
export type CoverageDrawn = { worked: number; gaps: number };
/** One field of several in an imported file, offered to pick: its boundary in the map's frame. */
export type CandidateShape = { ring: XY[]; label: string; hot: boolean };

/** The robot as the paper gives it (§2.1), until the server's /api/robot geometry arrives. */
export const DEFAULT_ROBOT: RobotShape = {
  contour: [[1.33, 0.875], [-1.47, 0.875], [-1.47, -0.875], [1.33, -0.875]],
  wheels: [[0.955, 0.75], [0.955, -0.75], [-0.955, 0.75], [-0.955, -0.75]],
  wheelRadius: 0.375, wheelWidth: 0.16, hoe: [-1.4, 0], antennas: [[-1.4, 0], [0.6, 0]],
  camera: [],
};

const ERROR_FULL_SCALE_M = 0.06; // the paper's 6 cm limit: red at and beyond it

/** The colour of the passes of a cell (the plain pass colour when the cell is not known). */
export function cellColour(cell: number | null, p: MapPalette = PALETTES.day): string {
  return cell == null ? p.pass : p.cells[cell % p.cells.length];
}

/** Dark red diagonal hatching over a pale red ground, in screen space. */
function hatchPattern(ctx: CanvasRenderingContext2D, p: MapPalette): CanvasPattern | null {
  const tile = document.createElement("canvas");
  tile.width = tile.height = 10;
  const t = tile.getContext("2d")!;
  t.fillStyle = p.noGo.ground; t.fillRect(0, 0, 10, 10);
  t.strokeStyle = p.noGo.hatch; t.lineWidth = 2.5; t.beginPath();
  for (const k of [-10, 0, 10]) { t.moveTo(k, 10); t.lineTo(k + 10, 0); }
  t.stroke();
  return ctx.createPattern(tile, "repeat");
}

/** Green (0) to red (>= 6 cm) for a lateral error, in a theme's palette. */
export function errorColour(e: number, p: MapPalette = PALETTES.day): string {
  return errorColourOf(p, e, ERROR_FULL_SCALE_M);
}

export class MapView {
  readonly canvas: HTMLCanvasElement;
  private readonly ctx: CanvasRenderingContext2D;
  view = { cx: 0, cy: 0, scale: 12 };
  follow = true;
  /** The view is the whole field, as fitField left it: it is fitted again when the map's size
   * changes (a window resized, a tablet turned), until the operator pans or zooms. */
  autoFit = false;
  /** Called when the map's size changes while autoFit holds (the console fits the field). */
  onRefit: () => void = () => {};
  /** The theme's colours (theme.ts). */
  pal: MapPalette = PALETTES.day;
  /** The canvas's size in CSS pixels (its backing store is that times devicePixelRatio). */
  private w = 0;
  private h = 0;
  /** Backing-store pixels per CSS pixel, as measure() sized the canvas. */
  private dpr = 1;
  frame: FieldFrame | null = null;
  field: FieldShape | null = null;
  /** The first turn the mission will make, drawn before the start. */
  preview: TurnShape | null = null;
  /** The route check's swept contour, drawn before the start (null: none to draw). */
  route: RouteShape | null = null;
  /** The route layer is shown (the map's "route contour" toggle). */
  showRoute = true;
  routeDrawn: RouteDrawn = { fit: 0, misfit: 0, markers: 0 };
  /** What the hoe worked, with the gaps (null: nothing to show). */
  coverage: CoverageShape | null = null;
  /** The coverage layer is shown (the map's "worked area" toggle). */
  showCoverage = true;
  coverageDrawn: CoverageDrawn = { worked: 0, gaps: 0 };
  /** Headland paths generated during the run (live or replayed). */
  turns: TurnShape[] = [];
  track: TrackPoint[] = [];
  /** In replay: the track is drawn up to this index, and faint after it (null: all of it). */
  trackCursor: number | null = null;
  plannedPath: XY[] = [];
  /** The row map: fused mapped crop rows (replay), and the positions as mapped (c1, c2). */
  mappedRows: XY[][] = [];
  mappedPoints: XY[] = [];
  survey: { points: Record<string, XY>; next: string | null } | null = null;
  /** Fields of a file to pick one from (the importer), drawn over everything but the robot. */
  candidates: CandidateShape[] = [];
  /** The boundary in the field editor (its corners are handles over the map, not drawn here). */
  outline: XY[] | null = null;
  /** The no-go zones in the field editor, and the one selected (their vertices are handles too). */
  zones: XY[][] = [];
  zoneSelected: number | null = null;
  /** A no-go zone being drawn in the field editor: its points so far, a line on to the pointer. */
  drawing: XY[] | null = null;
  /** Where the pointer last was over the map (field frame), for the zone being drawn. */
  pointer: XY | null = null;
  robot: RobotPose | null = null;
  robotShape: RobotShape = DEFAULT_ROBOT;
  tileUrl = "";
  onCursor: (x: number, y: number) => void = () => {};
  onPick: (x: number, y: number) => void = () => {};
  /** A click (press and release without panning, no shift) at field (x, y). */
  onClick: (x: number, y: number) => void = () => {};
  /** A double-click at field (x, y) (after its two clicks). */
  onDoubleClick: (x: number, y: number) => void = () => {};
  /** After every redraw: for elements placed over the map (the editor's vertex handles). */
  onDraw: () => void = () => {};
  private tiles = new Map<string, HTMLImageElement>();
  private dirty = true;
  private hatch: CanvasPattern | null = null;

  constructor(canvas: HTMLCanvasElement) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d")!;
    let drag: [number, number] | null = null;
    let moved = 0;
    // Two fingers pinch-zoom about their midpoint (the ratio of their distances is the zoom
    // factor) and pan with it; while following the robot, the zoom is about the robot.
    const touches = new Map<number, XY>();
    let pinch = 0;
    const spread = () => { const [a, b] = [...touches.values()]; return Math.hypot(a[0] - b[0], a[1] - b[1]); };
    const middle = (): XY => { const [a, b] = [...touches.values()]; return [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]; };
    let pinchAt: XY = [0, 0];
    // The operator moved the view: it is theirs now, not refitted when the window changes.
    const taken = () => { this.autoFit = false; };
    // Two quick taps of a finger make a dblclick too: on a touch screen they are two taps (the
    // next points of a zone), not a double-click (which would close it).
    let pointerType = "mouse";
    canvas.addEventListener("pointerdown", (e) => {
      pointerType = e.pointerType;
      drag = [e.offsetX, e.offsetY]; moved = 0; canvas.setPointerCapture(e.pointerId);
      touches.set(e.pointerId, [e.offsetX, e.offsetY]);
      if (touches.size === 2) { pinch = spread(); pinchAt = middle(); drag = null; }
    });
    const lift = (e: PointerEvent) => { touches.delete(e.pointerId); if (touches.size < 2) pinch = 0; };
    canvas.addEventListener("pointercancel", (e) => { lift(e); drag = null; });
    canvas.addEventListener("pointerup", (e) => {
      lift(e);
      if (drag && moved < 4) {
        if (e.shiftKey) this.onPick(...this.toField(e.offsetX, e.offsetY));
        else this.onClick(...this.toField(e.offsetX, e.offsetY));
      }
      drag = null;
    });
    canvas.addEventListener("pointermove", (e) => {
      if (touches.has(e.pointerId)) touches.set(e.pointerId, [e.offsetX, e.offsetY]);
      if (pinch && touches.size === 2) {
        const now = spread();
        if (now > 0) {
          taken();
          const at = middle(), held = this.toField(...pinchAt); // the field point under the fingers
          this.zoom(now / pinch);
          if (!this.follow) {
            const [gx, gy] = this.toField(...at);
            this.view.cx += held[0] - gx; this.view.cy += held[1] - gy;
          }
          pinch = now; pinchAt = at;
        }
        return;
      }
      if (drag) {
        const dx = e.offsetX - drag[0], dy = e.offsetY - drag[1];
        moved += Math.abs(dx) + Math.abs(dy);
        if (moved >= 4) {
          this.follow = false; taken();
          this.view.cx -= dx / this.view.scale; this.view.cy += dy / this.view.scale;
          drag = [e.offsetX, e.offsetY];
          this.changed();
        }
      }
      this.pointer = this.toField(e.offsetX, e.offsetY);
      if (this.drawing) this.changed();
      this.onCursor(...this.pointer);
    });
    canvas.addEventListener("pointerleave", () => { this.pointer = null; if (this.drawing) this.changed(); });
    canvas.addEventListener("dblclick", (e) => { e.preventDefault(); if (pointerType !== "touch") this.onDoubleClick(...this.toField(e.offsetX, e.offsetY)); });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault(); taken();
      const [fx, fy] = this.toField(e.offsetX, e.offsetY);
      const k = e.deltaY < 0 ? 1.2 : 1 / 1.2;
      this.view.scale = Math.min(400, Math.max(0.5, this.view.scale * k));
      if (!this.follow) { // zoom about the cursor
        const [gx, gy] = this.toField(e.offsetX, e.offsetY);
        this.view.cx += fx - gx; this.view.cy += fy - gy;
      }
      this.changed();
    }, { passive: false });
    this.measure();
    new ResizeObserver(() => {
      this.measure();
      if (this.autoFit) this.onRefit();
      this.changed();
    }).observe(canvas);
    const loop = () => { if (this.dirty) this.draw(); requestAnimationFrame(loop); };
    requestAnimationFrame(loop);
  }

  changed() { this.dirty = true; }

  /** A theme's colours: the map is drawn in them from the next frame. */
  setPalette(p: MapPalette) { this.pal = p; this.hatch = null; this.changed(); }

  /** The canvas's CSS size, and its backing store sized to it at the screen's pixel ratio. */
  private measure() {
    const r = this.canvas.getBoundingClientRect(), dpr = (this.dpr = window.devicePixelRatio || 1);
    this.w = r.width; this.h = r.height;
    const bw = Math.round(r.width * dpr), bh = Math.round(r.height * dpr);
    if (this.canvas.width !== bw || this.canvas.height !== bh) { this.canvas.width = bw; this.canvas.height = bh; }
  }

  /** Zoom about the centre of the view (the + and − buttons: the operator's view from now on). */
  zoomBy(factor: number) { this.autoFit = false; this.zoom(factor); }

  /** Zoom about the centre of the view. */
  zoom(factor: number) {
    this.view.scale = Math.min(400, Math.max(0.5, this.view.scale * factor));
    this.changed();
  }

  /** Centre and zoom on a set of points. */
  fit(points: XY[], margin = 1.15) {
    if (!points.length) return;
    const xs = points.map((p) => p[0]), ys = points.map((p) => p[1]);
    const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
    this.view.cx = (x0 + x1) / 2; this.view.cy = (y0 + y1) / 2;
    const r = this.canvas.getBoundingClientRect();
    const w = Math.max(1, r.width), h = Math.max(1, r.height);
    this.view.scale = Math.max(0.5, Math.min(400, Math.min(w / ((x1 - x0 || 1) * margin), h / ((y1 - y0 || 1) * margin))));
    this.changed();
  }

  toScreen(x: number, y: number): XY {
    const { cx, cy, scale } = this.view;
    return [this.w / 2 + (x - cx) * scale, this.h / 2 - (y - cy) * scale];
  }

  toField(sx: number, sy: number): XY {
    const { cx, cy, scale } = this.view;
    return [cx + (sx - this.w / 2) / scale, cy - (sy - this.h / 2) / scale];
  }

  setRobot(pose: RobotPose | null) {
    this.robot = pose;
    if (pose && this.follow) { this.view.cx = pose.x; this.view.cy = pose.y; }
    this.changed();
  }

  private path(points: XY[], close: boolean) {
    const ctx = this.ctx;
    ctx.beginPath();
    points.forEach(([x, y], i) => { const [sx, sy] = this.toScreen(x, y); if (i) ctx.lineTo(sx, sy); else ctx.moveTo(sx, sy); });
    if (close) ctx.closePath();
  }

  private poly(points: XY[], stroke: string, fill?: string | CanvasPattern, close = true, width = 1) {
    if (points.length < 2) return;
    this.path(points, close);
    if (fill) { this.ctx.fillStyle = fill; this.ctx.fill(); }
    this.ctx.lineWidth = width; this.ctx.strokeStyle = stroke; this.ctx.stroke();
    this.ctx.lineWidth = 1;
  }

  private dot(p: XY, r: number, fill: string, label?: string) {
    const ctx = this.ctx, [sx, sy] = this.toScreen(...p);
    ctx.fillStyle = fill; ctx.beginPath(); ctx.arc(sx, sy, r, 0, 2 * Math.PI); ctx.fill();
    if (label) {
      ctx.font = "bold 12px system-ui, sans-serif"; ctx.lineWidth = 3; ctx.strokeStyle = this.pal.halo;
      ctx.strokeText(label, sx + r + 2, sy - r - 2); ctx.fillStyle = this.pal.text; ctx.fillText(label, sx + r + 2, sy - r - 2);
      ctx.lineWidth = 1;
    }
  }

  draw() {
    this.dirty = false;
    const canvas = this.canvas, ctx = this.ctx;
    this.measure();
    ctx.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    ctx.fillStyle = this.pal.background; ctx.fillRect(0, 0, this.w, this.h);
    if (this.tileUrl && this.frame) this.drawTiles();
    this.drawGrid();
    const f = this.field;
    this.routeDrawn = { fit: 0, misfit: 0, markers: 0 };
    if (f) {
      const pal = this.pal;
      const headland = (h: XY[]) => this.poly(h, pal.headland.line, this.tileUrl ? pal.headlandOverTiles : pal.headland.fill);
      // The end headlands (or the ring) under the main field; the headlands around no-go zones
      // (frame.headlands[2:]) lie inside the main field's outline, so over it.
      f.headlands.slice(0, 2).forEach(headland);
      this.poly(f.main, pal.main.line, this.tileUrl ? pal.mainOverTiles : pal.main.fill, true, 2);
      f.headlands.slice(2).forEach(headland);
      f.noGo.forEach((z) => this.drawNoGo(z));
      this.drawCoverage();
      this.drawRoute();
      this.ctx.setLineDash([2, 3]);
      f.rows.forEach((row) => this.poly(row, pal.row, undefined, false));
      const colour = (p: PassShape) => (f.cells > 1 ? cellColour(p.cell, pal) : pal.pass);
      this.ctx.setLineDash([8, 5]);
      f.passes.forEach((p) => this.poly(p.path.length >= 2 ? p.path : [p.start, p.end], colour(p), undefined, false, 1.5));
      this.ctx.setLineDash([5, 4]);
      f.passes.forEach((p) => { if (p.transit.length >= 2) this.drawTransit(p.transit); });
      this.ctx.setLineDash([]);
      f.passes.forEach((p, i) => this.dot(p.start, 3, colour(p), `${i + 1}`));
      if (f.cells > 1) this.drawCellLabels(f.passes);
    }
    if (this.plannedPath.length) {
      this.ctx.setLineDash([4, 4]);
      this.poly(this.plannedPath, this.pal.pass, undefined, false, 2);
      this.ctx.setLineDash([]);
    }
    if (this.preview) this.drawTurn(this.preview, this.pal.preview, true);
    this.turns.forEach((t) => this.drawTurn(t, this.pal.turn, false));
    if (f) this.drawMisfitMarkers();
    this.mappedRows.forEach((row) => this.poly(row, this.pal.mappedRow, undefined, false, 2.5));
    if (this.mappedPoints.length) {
      const ctx = this.ctx, r = Math.max(1, Math.min(3, 0.02 * this.view.scale));
      ctx.fillStyle = this.pal.mappedPoint;
      ctx.beginPath();
      for (const p of this.mappedPoints) { const [sx, sy] = this.toScreen(...p); ctx.rect(sx - r, sy - r, 2 * r, 2 * r); }
      ctx.fill();
    }
    if (this.trackCursor == null) this.drawTrack(this.track, 1);
    else {
      const i = Math.min(this.track.length, this.trackCursor);
      this.drawTrack(this.track, 0.25, Math.max(0, i - 1));
      this.drawTrack(this.track, 1, 0, i);
    }
    if (this.survey) this.drawSurvey(this.survey.points, this.survey.next);
    this.candidates.forEach((c) => this.drawCandidate(c));
    if (this.outline) {
      this.ctx.setLineDash([6, 4]);
      this.poly(this.outline, this.pal.outline, undefined, true, 2.5);
      this.zones.forEach((z, i) => this.poly(z, i === this.zoneSelected ? this.pal.zoneSelected : this.pal.zone, undefined, true, i === this.zoneSelected ? 3.5 : 2.5));
      this.ctx.setLineDash([]);
    }
    if (this.drawing) this.drawZoneDrawn(this.drawing);
    if (this.robot) this.drawRobot(this.robot);
    this.drawScale();
    const d = canvas.dataset, drawn = this.routeDrawn;
    d.routeFit = String(drawn.fit); d.routeMisfit = String(drawn.misfit); d.routeMarkers = String(drawn.markers);
    d.coverageWorked = String(this.coverageDrawn.worked); d.coverageGaps = String(this.coverageDrawn.gaps);
    this.onDraw();
  }

  /** The swept contour of every stretch of the route, under the passes: those that fit quiet,
   * the misfits red on top of them. Counts what it drew into routeDrawn and the canvas. */
  private drawRoute() {
    const drawn = this.routeDrawn;
    const stretches = this.route && this.showRoute ? this.route.stretches.filter((s) => s.outline.length >= 3) : [];
    for (const fits of [true, false]) {
      for (const s of stretches) {
        if (s.fits !== fits) continue;
        if (fits) this.poly(s.outline, this.pal.routeFit.line, this.pal.routeFit.fill, true, 1);
        else this.poly(s.outline, this.pal.routeMisfit.line, this.pal.routeMisfit.fill, true, 2.5);
        drawn[fits ? "fit" : "misfit"]++;
      }
    }
  }

  /** A red ringed dot at each misfit's worst point, labelled with the stretch, over the paths. */
  private drawMisfitMarkers() {
    const misfits = this.route && this.showRoute ? this.route.stretches.filter((s) => !s.fits) : [];
    const ctx = this.ctx;
    for (const s of misfits) {
      const [sx, sy] = this.toScreen(...s.at);
      ctx.beginPath(); ctx.arc(sx, sy, 7, 0, 2 * Math.PI);
      ctx.fillStyle = this.pal.routeMisfit.line; ctx.fill();
      ctx.lineWidth = 2.5; ctx.strokeStyle = this.pal.halo; ctx.stroke(); ctx.lineWidth = 1;
      ctx.font = "bold 12px system-ui, sans-serif"; ctx.lineWidth = 3; ctx.strokeStyle = this.pal.halo;
      ctx.strokeText(s.label, sx + 10, sy - 8); ctx.fillStyle = this.pal.routeMisfit.line; ctx.fillText(s.label, sx + 10, sy - 8);
      ctx.lineWidth = 1;
    }
    this.routeDrawn.markers = misfits.length;
  }

  /** A no-go zone: dark red, hatched, outlined and labelled — nothing may drive there. */
  /** The worked area over the field (its holes left open), the gaps over it, outlined so that
   * a strip a few centimetres wide still shows at field scale. */
  private drawCoverage() {
    const drawn = { worked: 0, gaps: 0 }, c = this.showCoverage ? this.coverage : null;
    this.coverageDrawn = drawn;
    if (!c) return;
    const ctx = this.ctx;
    const fill = (polys: XY[][][], fillStyle: string, line: string, width: number) => {
      for (const rings of polys) {
        ctx.beginPath();
        for (const ring of rings) {
          ring.forEach(([x, y], i) => { const [sx, sy] = this.toScreen(x, y); if (i) ctx.lineTo(sx, sy); else ctx.moveTo(sx, sy); });
          ctx.closePath();
        }
        ctx.fillStyle = fillStyle; ctx.fill("evenodd");
        ctx.lineWidth = width; ctx.strokeStyle = line; ctx.stroke();
      }
      ctx.lineWidth = 1;
      return polys.length;
    };
    drawn.worked = fill(c.worked, this.pal.worked.fill, this.pal.worked.line, 0.5);
    drawn.gaps = fill(c.gaps, this.pal.gap.fill, this.pal.gap.line, 2);
  }

  private drawNoGo(z: XY[]) {
    this.hatch ??= hatchPattern(this.ctx, this.pal);
    this.poly(z, this.pal.noGo.line, this.hatch ?? this.pal.noGo.ground, true, 2.5);
    this.label(ringCentroid(z), "no-go", this.pal.noGo.line);
  }

  /** A transit from one cell to the next: dashed (the caller's dash), with an arrow at its end. */
  private drawTransit(path: XY[]) {
    this.poly(path, this.pal.transit, undefined, false, 2.5);
    const [a, b] = [this.toScreen(...path[path.length - 2]), this.toScreen(...path[path.length - 1])];
    const ang = Math.atan2(b[1] - a[1], b[0] - a[0]), ctx = this.ctx, r = 9;
    ctx.fillStyle = this.pal.transit; ctx.beginPath(); ctx.moveTo(b[0], b[1]);
    ctx.lineTo(b[0] - r * Math.cos(ang - 0.4), b[1] - r * Math.sin(ang - 0.4));
    ctx.lineTo(b[0] - r * Math.cos(ang + 0.4), b[1] - r * Math.sin(ang + 0.4)); ctx.fill();
  }

  /** "cell 1", "cell 2"… at the middle of each cell's passes, in the cell's colour. */
  private drawCellLabels(passes: PassShape[]) {
    const mids = new Map<number, XY[]>();
    for (const p of passes) {
      if (p.cell == null) continue;
      const list = mids.get(p.cell) ?? [];
      list.push([(p.start[0] + p.end[0]) / 2, (p.start[1] + p.end[1]) / 2]);
      mids.set(p.cell, list);
    }
    for (const [cell, pts] of mids) {
      const c: XY = [pts.reduce((s, q) => s + q[0], 0) / pts.length, pts.reduce((s, q) => s + q[1], 0) / pts.length];
      this.label(c, `cell ${cell + 1}`, cellColour(cell, this.pal), 14);
    }
  }

  /** The zone being drawn: its points, the first one ringed (a click there closes it). */
  private drawZoneDrawn(points: XY[]) {
    const line = this.pointer ? [...points, this.pointer] : points;
    this.ctx.setLineDash([4, 3]);
    this.poly(line, this.pal.noGo.line, points.length >= 2 ? "rgba(150,20,20,0.18)" : undefined, points.length >= 2, 2);
    this.ctx.setLineDash([]);
    const ctx = this.ctx;
    points.forEach((p, i) => {
      const [sx, sy] = this.toScreen(...p);
      ctx.beginPath(); ctx.arc(sx, sy, i === 0 ? 8 : 4, 0, 2 * Math.PI);
      ctx.fillStyle = i === 0 ? this.pal.halo : this.pal.noGo.line; ctx.fill();
      ctx.lineWidth = 2; ctx.strokeStyle = this.pal.noGo.line; ctx.stroke(); ctx.lineWidth = 1;
    });
  }

  /** Centred text with a white halo. */
  private label(p: XY, text: string, colour: string, size = 12) {
    const [sx, sy] = this.toScreen(...p), ctx = this.ctx;
    ctx.font = `bold ${size}px system-ui, sans-serif`; ctx.textAlign = "center"; ctx.textBaseline = "middle";
    ctx.lineWidth = 3; ctx.strokeStyle = this.pal.halo; ctx.strokeText(text, sx, sy); ctx.fillStyle = colour; ctx.fillText(text, sx, sy);
    ctx.textAlign = "start"; ctx.textBaseline = "alphabetic"; ctx.lineWidth = 1;
  }

  private drawCandidate(c: CandidateShape) {
    const k = this.pal.candidate;
    this.poly(c.ring, c.hot ? k.hotLine : k.line, c.hot ? k.hotFill : k.fill, true, c.hot ? 3 : 2);
    const [sx, sy] = this.toScreen(...ringCentroid(c.ring)), ctx = this.ctx;
    ctx.font = "bold 13px system-ui, sans-serif"; ctx.textAlign = "center"; ctx.lineWidth = 3; ctx.strokeStyle = this.pal.halo;
    ctx.strokeText(c.label, sx, sy); ctx.fillStyle = k.text; ctx.fillText(c.label, sx, sy);
    ctx.textAlign = "start"; ctx.lineWidth = 1;
  }

  private drawGrid() {
    const ctx = this.ctx, { w, h } = this;
    const [x0, y1] = this.toField(0, 0), [x1, y0] = this.toField(w, h);
    const grid = this.pal.grid;
    for (const [step, colour] of [[1, grid[0]], [10, grid[1]], [100, grid[2]]] as [number, string][]) {
      if (step * this.view.scale < 6) continue;
      ctx.strokeStyle = colour; ctx.beginPath();
      for (let x = Math.floor(x0 / step) * step; x <= x1; x += step) { const [sx] = this.toScreen(x, 0); ctx.moveTo(sx, 0); ctx.lineTo(sx, h); }
      for (let y = Math.floor(y0 / step) * step; y <= y1; y += step) { const [, sy] = this.toScreen(0, y); ctx.moveTo(0, sy); ctx.lineTo(w, sy); }
      ctx.stroke();
    }
  }

  private drawScale() {
    // A scale bar: the largest of 1-2-5 × 10^k metres that fits in 120 px.
    const ctx = this.ctx, px = 120 / this.view.scale;
    const k = Math.pow(10, Math.floor(Math.log10(px)));
    const m = [5, 2, 1].map((s) => s * k).find((v) => v <= px) ?? k;
    const w = m * this.view.scale, x = this.w - w - 16, y = this.h - 16;
    ctx.fillStyle = this.pal.scale.ground; ctx.fillRect(x - 6, y - 18, w + 12, 24);
    ctx.strokeStyle = this.pal.scale.ink; ctx.lineWidth = 2; ctx.beginPath();
    ctx.moveTo(x, y - 5); ctx.lineTo(x, y); ctx.lineTo(x + w, y); ctx.lineTo(x + w, y - 5); ctx.stroke(); ctx.lineWidth = 1;
    ctx.fillStyle = this.pal.scale.ink; ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(m >= 1 ? `${m} m` : `${Math.round(m * 100)} cm`, x + w / 2 - 12, y - 7);
  }

  private drawTurn(t: TurnShape, colour: string, labelled: boolean) {
    this.poly(t.path, colour, undefined, false, labelled ? 2.5 : 2);
    for (const [name, p] of Object.entries(t.points)) this.dot(p, labelled ? 4 : 2.5, colour, labelled ? name : undefined);
  }

  private drawTrack(track: TrackPoint[], alpha: number, from = 0, to = track.length) {
    // One path per colour band: a long track is a few strokes, not one per segment.
    const BANDS = 12, paths: Path2D[] = [];
    for (let i = Math.max(1, from); i < to; i++) {
      const a = track[i - 1], b = track[i];
      if (Math.abs(b.x - a.x) + Math.abs(b.y - a.y) > 5) continue; // a jump (robot placed elsewhere)
      const band = Math.min(BANDS - 1, Math.floor((Math.abs(b.e) / ERROR_FULL_SCALE_M) * (BANDS - 1) + 0.5));
      const path = (paths[band] ??= new Path2D());
      path.moveTo(...this.toScreen(a.x, a.y)); path.lineTo(...this.toScreen(b.x, b.y));
    }
    const ctx = this.ctx;
    ctx.globalAlpha = alpha; ctx.lineWidth = 2.5;
    paths.forEach((path, band) => { ctx.strokeStyle = errorColour((band / (BANDS - 1)) * ERROR_FULL_SCALE_M, this.pal); ctx.stroke(path); });
    ctx.globalAlpha = 1; ctx.lineWidth = 1;
  }

  private drawSurvey(points: Record<string, XY>, next: string | null) {
    const get = (labels: string[]) => labels.map((l) => points[l]).filter((p): p is XY => !!p);
    const { main, headland } = this.pal;
    const rings: [string[], string, string][] = [
      [["P1", "P2", "P4", "P3"], headland.line, headland.fill],
      [["P3", "P4", "P6", "P5"], main.line, main.fill],
      [["P5", "P6", "P8", "P7"], headland.line, headland.fill],
    ];
    for (const [labels, stroke, fill] of rings) {
      const ring = get(labels);
      this.poly(ring, stroke, ring.length === 4 ? fill : undefined, ring.length === 4, 2);
    }
    for (const pair of [["A", "B"], ["C", "D"]]) this.poly(get(pair), this.pal.pass, undefined, false, 2);
    for (const [label, p] of Object.entries(points)) this.dot(p, 5, label === next ? this.pal.surveyNext : this.pal.surveyPoint, label);
  }

  private drawRobot(r: RobotPose) {
    const shape = this.robotShape, c = Math.cos(r.heading), s = Math.sin(r.heading), k = this.pal.robot;
    const at = ([vx, vy]: XY): XY => [r.x + c * vx - s * vy, r.y + s * vx + c * vy];
    if (shape.camera.length) this.poly(shape.camera.map(at), this.pal.camera.line, this.pal.camera.fill);
    this.poly(shape.contour.map(at), r.estop ? k.estopLine : k.line, r.estop ? k.estopFill : k.fill, true, 2);
    shape.wheels.forEach((w, i) => {
      const a = r.heading + (r.wheels[i] ?? 0);
      const [wx, wy] = at(w);
      const dx = Math.cos(a) * shape.wheelRadius, dy = Math.sin(a) * shape.wheelRadius;
      this.poly([[wx - dx, wy - dy], [wx + dx, wy + dy]], k.wheel, undefined, false, Math.max(3, shape.wheelWidth * this.view.scale));
    });
    // the heading: a line from the middle to the front
    this.poly([at([0, 0]), at([1.0, 0])], k.line, undefined, false, 1.5);
    this.dot(at(shape.hoe), Math.max(3, 0.12 * this.view.scale), this.pal.hoe);
  }

  // --- the optional tile layer (web mercator XYZ tiles under the field frame) -------------
  private drawTiles() {
    const frame = this.frame!, ctx = this.ctx;
    const [lat, lon] = frame.toWgs84(this.view.cx, this.view.cy);
    const mpp = 1 / this.view.scale; // metres per screen pixel
    const z = Math.max(0, Math.min(21, Math.round(Math.log2(156543.034 * Math.cos((lat * Math.PI) / 180) / mpp))));
    const n = 2 ** z;
    const tx = (lo: number) => ((lo + 180) / 360) * n;
    const ty = (la: number) => { const r = (la * Math.PI) / 180; return ((1 - Math.log(Math.tan(r) + 1 / Math.cos(r)) / Math.PI) / 2) * n; };
    const lonOf = (x: number) => (x / n) * 360 - 180;
    const latOf = (y: number) => (Math.atan(Math.sinh(Math.PI * (1 - (2 * y) / n))) * 180) / Math.PI;
    const [la0, lo0] = frame.toWgs84(...this.toField(0, this.h));
    const [la1, lo1] = frame.toWgs84(...this.toField(this.w, 0));
    const x0 = Math.floor(tx(Math.min(lo0, lo1))), x1 = Math.floor(tx(Math.max(lo0, lo1)));
    const y0 = Math.floor(ty(Math.max(la0, la1))), y1 = Math.floor(ty(Math.min(la0, la1)));
    if ((x1 - x0 + 1) * (y1 - y0 + 1) > 64) return;
    for (let x = x0; x <= x1; x++) {
      for (let y = y0; y <= y1; y++) {
        const url = this.tileUrl.replace("{z}", String(z)).replace("{x}", String(((x % n) + n) % n)).replace("{y}", String(y));
        let img = this.tiles.get(url);
        if (!img) {
          img = new Image(); img.crossOrigin = "anonymous"; img.onload = () => this.changed(); img.src = url;
          this.tiles.set(url, img);
          if (this.tiles.size > 400) this.tiles.delete(this.tiles.keys().next().value!);
        }
        if (!img.complete || !img.naturalWidth) continue;
        // Three tile corners in screen space give the affine transform of the image.
        const corner = (cx: number, cy: number) => this.toScreen(...frame.toLocal(latOf(cy), lonOf(cx)));
        const [ax, ay] = corner(x, y), [bx, by] = corner(x + 1, y), [cx, cy] = corner(x, y + 1);
        const size = img.naturalWidth;
        ctx.save();
        const dpr = this.dpr;
        ctx.setTransform(dpr * (bx - ax) / size, dpr * (by - ay) / size, dpr * (cx - ax) / size, dpr * (cy - ay) / size, dpr * ax, dpr * ay);
        ctx.drawImage(img, 0, 0);
        ctx.restore();
      }
    }
  }
}

// --- plane geometry for picking on the map (field-frame metres) ---------------------------

/** The area centroid of a simple polygon (no closing vertex); its vertex mean if degenerate. */
export function ringCentroid(ring: XY[]): XY {
  let a = 0, cx = 0, cy = 0;
  ring.forEach(([x0, y0], i) => {
    const [x1, y1] = ring[(i + 1) % ring.length], k = x0 * y1 - x1 * y0;
    a += k; cx += (x0 + x1) * k; cy += (y0 + y1) * k;
  });
  if (Math.abs(a) < 1e-12) return [ring.reduce((s, p) => s + p[0], 0) / ring.length, ring.reduce((s, p) => s + p[1], 0) / ring.length];
  return [cx / (3 * a), cy / (3 * a)];
}

/** Whether p lies inside the polygon (even-odd rule). */
export function pointInRing(p: XY, ring: XY[]): boolean {
  let inside = false;
  for (let i = 0, j = ring.length - 1; i < ring.length; j = i++) {
    const [xi, yi] = ring[i], [xj, yj] = ring[j];
    if ((yi > p[1]) !== (yj > p[1]) && p[0] < ((xj - xi) * (p[1] - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}

/** The point of segment a–b nearest to p. */
export function nearestOnSegment(p: XY, a: XY, b: XY): XY {
  const dx = b[0] - a[0], dy = b[1] - a[1], len2 = dx * dx + dy * dy;
  const t = len2 > 0 ? Math.max(0, Math.min(1, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2)) : 0;
  return [a[0] + t * dx, a[1] + t * dy];
}
