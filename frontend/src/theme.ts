// The console's two themes: "day", high contrast for bright sun (text and controls at WCAG AAA,
// 7:1), and "night", dark for dusk. The operator switches them in the header; the choice is
// remembered in local storage (the first time, the browser's colour preference decides). The
// page's colours are CSS custom properties (style.css); the map's are a palette here, drawn
// on the canvas and also set as CSS properties so that the map legend's swatches match.

export type ThemeName = "day" | "night";
type RGB = [number, number, number];
type Stroke = { fill: string; line: string };

/** Everything the map draws in colour. */
export type MapPalette = {
  background: string;
  /** The metric grid at 1, 10 and 100 m. */
  grid: [string, string, string];
  /** Text on the map and the halo behind it. */
  text: string;
  halo: string;
  main: Stroke;
  headland: Stroke;
  /** The field fills over a tile layer (translucent). */
  mainOverTiles: string;
  headlandOverTiles: string;
  row: string;
  pass: string;
  /** One colour per cell (repeating after six), none of them the no-go zones' red. */
  cells: string[];
  preview: string;
  turn: string;
  transit: string;
  mappedRow: string;
  mappedPoint: string;
  routeFit: Stroke;
  routeMisfit: Stroke;
  worked: Stroke;
  gap: Stroke;
  noGo: { line: string; ground: string; hatch: string };
  candidate: { line: string; fill: string; hotLine: string; hotFill: string; text: string };
  outline: string;
  zone: string;
  zoneSelected: string;
  surveyPoint: string;
  surveyNext: string;
  robot: { line: string; fill: string; estopLine: string; estopFill: string; wheel: string };
  camera: Stroke;
  hoe: string;
  scale: { ground: string; ink: string };
  /** The track's lateral-error colours: at 0, at half and at the paper's 6 cm limit. */
  error: [RGB, RGB, RGB];
};

const DAY: MapPalette = {
  background: "#ffffff",
  grid: ["rgba(0,0,0,0.08)", "rgba(0,0,0,0.22)", "rgba(0,0,0,0.4)"],
  text: "#000000",
  halo: "#ffffff",
  main: { fill: "#e2f2dd", line: "#1b5e20" },
  headland: { fill: "#f0e6cc", line: "#6b4e16" },
  mainOverTiles: "rgba(212,236,208,0.35)",
  headlandOverTiles: "rgba(233,220,192,0.35)",
  row: "#3d7a2e",
  pass: "#1f3f9e",
  cells: ["#1f3f9e", "#8a1f84", "#006770", "#8f4a00", "#4a2a99", "#535d00"],
  preview: "#a3241b",
  turn: "#b8470f",
  transit: "#1b1f5e",
  mappedRow: "#075e2c",
  mappedPoint: "rgba(7,94,44,0.6)",
  routeFit: { fill: "rgba(50,70,60,0.12)", line: "rgba(50,70,60,0.6)" },
  routeMisfit: { fill: "rgba(225,25,25,0.4)", line: "#c00018" },
  worked: { fill: "rgba(22,130,60,0.55)", line: "rgba(10,90,40,0.9)" },
  gap: { fill: "rgba(230,0,140,0.75)", line: "#9c005e" },
  noGo: { line: "#7a0000", ground: "rgba(200,40,40,0.45)", hatch: "#8b0000" },
  candidate: { line: "#a85400", fill: "rgba(230,160,0,0.25)", hotLine: "#8a4000", hotFill: "rgba(230,140,0,0.45)", text: "#3a2000" },
  outline: "#c04800",
  zone: "#5a0000",
  zoneSelected: "#e09b00",
  surveyPoint: "#6a1a8f",
  surveyNext: "#c06800",
  robot: { line: "#000000", fill: "rgba(255,255,255,0.75)", estopLine: "#c00000", estopFill: "rgba(255,200,200,0.75)", wheel: "#000000" },
  camera: { line: "rgba(20,70,180,0.8)", fill: "rgba(60,120,230,0.15)" },
  hoe: "#b0201a",
  scale: { ground: "rgba(255,255,255,0.92)", ink: "#000000" },
  error: [[0, 110, 40], [170, 100, 0], [190, 0, 30]],
};

const NIGHT: MapPalette = {
  background: "#0b0e0c",
  grid: ["rgba(255,255,255,0.07)", "rgba(255,255,255,0.18)", "rgba(255,255,255,0.34)"],
  text: "#ffffff",
  halo: "#000000",
  main: { fill: "#15291a", line: "#6fcf7a" },
  headland: { fill: "#2e2615", line: "#d2b26a" },
  mainOverTiles: "rgba(20,50,28,0.45)",
  headlandOverTiles: "rgba(60,48,22,0.45)",
  row: "#7dbf6a",
  pass: "#8fb0ff",
  cells: ["#8fb0ff", "#f08ae6", "#5fd8e3", "#f0a860", "#b59cff", "#d6e060"],
  preview: "#ff8a80",
  turn: "#ffae6b",
  transit: "#b8bcff",
  mappedRow: "#56e08b",
  mappedPoint: "rgba(86,224,139,0.6)",
  routeFit: { fill: "rgba(200,220,210,0.10)", line: "rgba(200,220,210,0.5)" },
  routeMisfit: { fill: "rgba(255,60,60,0.4)", line: "#ff5a5a" },
  worked: { fill: "rgba(40,190,90,0.45)", line: "rgba(120,230,150,0.9)" },
  gap: { fill: "rgba(255,60,190,0.75)", line: "#ff8ad8" },
  noGo: { line: "#ff6b6b", ground: "rgba(200,40,40,0.4)", hatch: "#ff6b6b" },
  candidate: { line: "#ffb347", fill: "rgba(255,170,40,0.2)", hotLine: "#ffd089", hotFill: "rgba(255,170,40,0.4)", text: "#ffe0b0" },
  outline: "#ff9a4d",
  zone: "#ff6b6b",
  zoneSelected: "#ffd24d",
  surveyPoint: "#d59cff",
  surveyNext: "#ffc04d",
  robot: { line: "#ffffff", fill: "rgba(30,30,30,0.75)", estopLine: "#ff5a5a", estopFill: "rgba(120,0,0,0.75)", wheel: "#e0e0e0" },
  camera: { line: "rgba(140,180,255,0.85)", fill: "rgba(100,150,255,0.15)" },
  hoe: "#ff6b6b",
  scale: { ground: "rgba(0,0,0,0.8)", ink: "#ffffff" },
  error: [[90, 220, 120], [255, 200, 60], [255, 90, 90]],
};

export const PALETTES: Record<ThemeName, MapPalette> = { day: DAY, night: NIGHT };

const STORE_KEY = "rowpilot-theme";
/** Dispatched on the document after a theme is applied (the plots draw again). */
export const THEME_EVENT = "rowpilot:theme";

/** The theme the operator chose last, else the browser's preference. */
export function storedTheme(): ThemeName {
  const t = localStorage.getItem(STORE_KEY);
  if (t === "day" || t === "night") return t;
  return matchMedia("(prefers-color-scheme: dark)").matches ? "night" : "day";
}

/** Apply a theme to the page (data-theme on <html>, the legend's swatches) and remember it. */
export function applyTheme(name: ThemeName, remember = true): MapPalette {
  const p = PALETTES[name], root = document.documentElement;
  root.dataset.theme = name;
  const vars: Record<string, string> = {
    "--map-bg": p.background, "--map-main": p.main.fill, "--map-main-line": p.main.line,
    "--map-headland": p.headland.fill, "--map-headland-line": p.headland.line, "--map-pass": p.pass,
    "--map-preview": p.preview, "--map-turn": p.turn, "--map-mapped-row": p.mappedRow, "--map-outline": p.outline,
    "--map-candidate": p.candidate.fill, "--map-transit": p.transit, "--map-camera": p.camera.fill,
    "--map-route-fit": p.routeFit.fill, "--map-route-fit-line": p.routeFit.line,
    "--map-route-misfit": p.routeMisfit.fill, "--map-route-misfit-line": p.routeMisfit.line,
    "--map-worked": p.worked.fill, "--map-worked-line": p.worked.line, "--map-gap": p.gap.fill, "--map-gap-line": p.gap.line,
    "--map-no-go": p.noGo.ground, "--map-no-go-line": p.noGo.hatch,
    "--map-error-0": rgb(p.error[0]), "--map-error-1": rgb(p.error[1]), "--map-error-2": rgb(p.error[2]),
  };
  for (const [k, v] of Object.entries(vars)) root.style.setProperty(k, v);
  document.querySelector('meta[name="theme-color"]')?.setAttribute("content", name === "day" ? "#0f1411" : "#000000");
  if (remember) localStorage.setItem(STORE_KEY, name);
  document.dispatchEvent(new Event(THEME_EVENT));
  return p;
}

const rgb = (c: RGB) => `rgb(${c[0]}, ${c[1]}, ${c[2]})`;

/** The colour of a lateral error `e` (m): the palette's ramp from 0 to `full` (and beyond). */
export function errorColourOf(p: MapPalette, e: number, full: number): string {
  const k = Math.min(1, Math.abs(e) / full), [a, b, c] = p.error;
  const [from, to, t] = k < 0.5 ? [a, b, k * 2] : [b, c, k * 2 - 1];
  return rgb([0, 1, 2].map((i) => Math.round(from[i] + (to[i] - from[i]) * t)) as RGB);
}

// --- contrast (WCAG 2): what the tests check the palettes and the page with -----------------

/** An sRGB colour "#rrggbb" or "rgb(r, g, b)" as [r, g, b] (0–255); alpha is ignored. */
export function parseColour(c: string): RGB {
  const hex = /^#([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})/i.exec(c);
  if (hex) return [1, 2, 3].map((i) => parseInt(hex[i], 16)) as RGB;
  const m = /rgba?\(\s*([\d.]+)[,\s]+([\d.]+)[,\s]+([\d.]+)/.exec(c);
  if (!m) throw new Error(`not a colour: ${c}`);
  return [Number(m[1]), Number(m[2]), Number(m[3])];
}

/** WCAG relative luminance of an sRGB colour. */
export function luminance([r, g, b]: RGB): number {
  const lin = (v: number) => { const s = v / 255; return s <= 0.04045 ? s / 12.92 : ((s + 0.055) / 1.055) ** 2.4; };
  return 0.2126 * lin(r) + 0.7152 * lin(g) + 0.0722 * lin(b);
}

/** WCAG contrast ratio of two colours (1 to 21). */
export function contrast(a: string, b: string): number {
  const [la, lb] = [luminance(parseColour(a)), luminance(parseColour(b))];
  return (Math.max(la, lb) + 0.05) / (Math.min(la, lb) + 0.05);
}
