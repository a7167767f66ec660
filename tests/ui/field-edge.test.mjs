// The console at the field edge (issue 17): a phone in portrait and a tablet in landscape, both
// touch screens, in Debian's chromium with touch emulation. The operator opens the link
// `rowpilot serve` printed (the token in its fragment), sees the robot on the map, starts a run
// and stops it with the thumb, and replays it; every control is finger-sized and uncovered; the
// map refits the field when the tablet turns, pans and pinches under one and two fingers, and the
// joystick drives by touch; the day and night themes. Screenshots go to test-artifacts/ui/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, SIZES, sleep, serveWithLink, launchChromium } from "./lib.mjs";

const TOKEN = "field-edge-token";
const SHOTS = join(REPO, "test-artifacts", "ui");
let server, browser, base, link;

const api = async (path, init = {}) => {
  const r = await fetch(base + path, { ...init, headers: { Authorization: `Bearer ${TOKEN}`, "Content-Type": "application/json" } });
  return r.headers.get("content-type")?.includes("json") ? r.json() : r;
};

before(async () => {
  mkdirSync(SHOTS, { recursive: true });
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-edge-"));
  ({ server, base, link } = await serveWithLink(["--db", join(dir, "r.sqlite"), "--token", TOKEN, "--fields", join(REPO, "fields"),
    "--surveys", join(dir, "surveys"), "--viewer-port", "0", "--no-qr"]));
  assert.equal((await api("/api/surveys", { method: "POST", body: JSON.stringify({ name: "edge" }) })).name, "edge");
  browser = await launchChromium();
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

/** A page of a fresh browser context at `size` (SIZES), what it requested and the sockets it
 * opened recorded, a CDP session for touch input. */
async function open(size, theme = "day") {
  const context = await browser.newContext(SIZES[size]);
  await context.addInitScript((t) => { if (!localStorage.getItem("rowpilot-theme")) localStorage.setItem("rowpilot-theme", t); }, theme);
  const page = await context.newPage();
  const requested = [];
  page.on("request", (r) => requested.push(r.url()));
  page.on("websocket", (ws) => requested.push(ws.url()));
  page.on("dialog", (d) => void d.accept());
  const cdp = await context.newCDPSession(page);
  const shot = (name) => page.screenshot({ path: join(SHOTS, `${size}-${name}.png`) });
  return { context, page, cdp, requested, shot };
}

/** Fingers on the screen: `frames` is a list of moments, each the fingers' [x, y] (page px). */
async function touchPath(cdp, frames, holdMs = 0) {
  const points = (f) => f.map(([x, y], i) => ({ x, y, id: i + 1, radiusX: 4, radiusY: 4, force: 1 }));
  await cdp.send("Input.dispatchTouchEvent", { type: "touchStart", touchPoints: points(frames[0]) });
  for (const f of frames.slice(1)) {
    await cdp.send("Input.dispatchTouchEvent", { type: "touchMove", touchPoints: points(f) });
    await sleep(16);
  }
  if (holdMs) await sleep(holdMs);
  await cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });
}
/** n + 1 positions of each finger from `from` to `to` (lists of [x, y], one per finger). */
const lerp = (from, to, n) => Array.from({ length: n + 1 }, (_, k) => from.map(([x, y], i) => [x + ((to[i][0] - x) * k) / n, y + ((to[i][1] - y) * k) / n]));

const frame = (page) => page.evaluate(() => window.rowpilot.app.frame);
const box = async (page, sel) => page.locator(sel).boundingBox();
const sheetOpen = (page) => page.evaluate(() => document.body.classList.contains("sheet-open"));
/** Open a tab of the panel (on a phone, the sheet first), with a finger or else the mouse. */
async function tab(page, name, phone, touch = true) {
  if (phone && !(await sheetOpen(page))) await page.tap("#sheet-handle");
  const b = `nav.tabs button[data-tab=${name}]`;
  await (touch ? page.tap(b) : page.click(b));
}

/** Every visible control under `roots`: those smaller than `min` x `min` CSS px, and those another
 * element covers (the point under the control's middle, once scrolled into view, is not in it).
 * A checkbox is measured by its label, a hidden file input by the label that opens it. */
const audit = (page, roots, min) => page.evaluate(([roots, min]) => {
  const out = { count: 0, small: [], covered: [] };
  const name = (el) => el.id ? `#${el.id}` : `${el.tagName.toLowerCase()} "${(el.textContent ?? "").trim().slice(0, 24)}"`;
  const shown = (el) => {
    if (el.closest("[hidden]") || !el.checkVisibility({ checkVisibilityCSS: true })) return false; // also: in a closed <details>
    const r = el.getBoundingClientRect(), cs = getComputedStyle(el);
    return r.width > 0 && r.height > 0 && cs.visibility !== "hidden" && cs.display !== "none";
  };
  const seen = new Set();
  for (const root of roots.flatMap((s) => [...document.querySelectorAll(s)])) {
    for (let el of root.querySelectorAll("button, select, input, summary, a[href], textarea")) {
      if (el.type === "checkbox" || el.type === "radio" || el.type === "file") el = el.closest("label");
      if (!el || seen.has(el) || !shown(el)) continue;
      seen.add(el);
      out.count++;
      el.scrollIntoView({ block: "center", inline: "nearest" });
      const r = el.getBoundingClientRect();
      if (r.width < min - 0.5 || r.height < min - 0.5) out.small.push(`${name(el)} ${r.width.toFixed(0)}×${r.height.toFixed(0)}`);
      const hit = document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2);
      if (!hit || !el.contains(hit)) out.covered.push(`${name(el)} under ${hit ? name(hit) : "nothing"}`);
    }
  }
  return out;
}, [roots, min]);

/** Where the field's outline lies on the screen, and the canvas's size (CSS px). */
const fieldOnScreen = (page) => page.evaluate(() => {
  const map = window.rowpilot.app.map, f = map.field, pts = [...f.main, ...f.headlands.flat()].map(([x, y]) => map.toScreen(x, y));
  const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]), r = map.canvas.getBoundingClientRect();
  return { x0: Math.min(...xs), x1: Math.max(...xs), y0: Math.min(...ys), y1: Math.max(...ys), w: r.width, h: r.height, scale: map.view.scale };
});

/** The operator's main steps by touch: the printed link, the robot on the map, start, e-stop,
 * reset, and the run replayed. */
async function mainSteps(size) {
  const phone = size === "phone";
  const { context, page, requested, shot } = await open(size);
  try {
    // One tap to log in: the link as printed, no typing; the address bar loses the token.
    assert.match(link, new RegExp(`^http://127\\.0\\.0\\.1:\\d+/#token=${TOKEN}$`));
    await page.goto(link);
    await page.waitForFunction(() => document.getElementById("conn").textContent === "connected");
    assert.equal(new URL(page.url()).hash, "", "the token is gone from the address bar");
    assert.equal(await page.inputValue("#token"), TOKEN);
    await page.waitForFunction(() => window.rowpilot.app.telemetry.operator === true);
    await page.waitForFunction(() => window.rowpilot.app.map.robot != null && window.rowpilot.app.map.field != null);
    // The robot and the field on the map: the canvas covers the screen's width.
    const canvas = await box(page, "#map"), vp = page.viewportSize();
    if (phone) {
      assert.equal(Math.round(canvas.width), vp.width, "the map is full width");
      assert.ok(canvas.height > 0.6 * vp.height, `the map is ${canvas.height} px of ${vp.height} px high`);
    } else {
      const aside = await box(page, "aside");
      assert.ok(aside.x >= canvas.x + canvas.width - 1 && canvas.width > 0.55 * vp.width, "tablet: the map and the panel side by side");
    }
    const robot = await page.evaluate(() => { const m = window.rowpilot.app.map, r = m.robot; return m.toScreen(r.x, r.y); });
    assert.ok(robot[0] > 0 && robot[0] < canvas.width && robot[1] > 0 && robot[1] < canvas.height, `the robot is on the map at ${robot}`);
    await shot("connected");

    // Start a run with a tap (on the phone, from the sheet, which then folds to show the map).
    await tab(page, "mission", phone);
    await page.waitForFunction(() => /route: fits/.test(document.getElementById("route-line").textContent));
    await page.tap("#start");
    await page.waitForFunction(() => window.rowpilot.app.frame?.run_id != null && window.rowpilot.app.frame.mode === "autonomous");
    if (phone) {
      assert.equal(await sheetOpen(page), false, "the sheet folded away after the start");
      await sleep(400); // its slide
      const tabs = await box(page, "nav.tabs"), handle = await box(page, "#sheet-handle"), sheet = await box(page, "aside");
      assert.ok(handle.y >= sheet.y - 1 && tabs.y >= handle.y + handle.height - 1 && tabs.y + tabs.height <= sheet.y + sheet.height + 1,
        `folded, the sheet shows its handle and its tabs: ${JSON.stringify({ sheet, handle, tabs })}`);
    }
    await page.waitForFunction(() => (window.rowpilot.app.frame?.speed_mps ?? 0) > 0.1, null, { timeout: 30000 });
    const runId = (await frame(page)).run_id;
    await shot("running");

    // The emergency stop: big, at the thumb, on screen whatever the sheet shows, one tap.
    if (phone) {
      await page.tap("#sheet-handle");
      await page.evaluate(() => { const a = document.querySelector("aside"); a.scrollTop = a.scrollHeight; });
    }
    const stop = await box(page, "#estop");
    assert.ok(stop.height >= 64, `the e-stop is ${stop.height} px high`);
    assert.ok(stop.y >= 0 && stop.y + stop.height <= vp.height, "the e-stop is on screen");
    if (phone) assert.ok(stop.y > 0.8 * vp.height && stop.width > 0.6 * vp.width, `the e-stop lies along the bottom edge: ${JSON.stringify(stop)}`);
    assert.equal(await page.evaluate(([x, y]) => document.elementFromPoint(x, y)?.id, [stop.x + stop.width / 2, stop.y + stop.height / 2]), "estop");
    await page.tap("#estop");
    await page.waitForFunction(() => window.rowpilot.app.frame?.estop === true);
    await page.waitForFunction(() => Math.abs(window.rowpilot.app.frame?.speed_mps ?? 1) < 0.01, null, { timeout: 15000 });
    await shot("estopped");
    await page.tap("#reset"); // confirmed by the dialog handler
    await page.waitForFunction(() => window.rowpilot.app.frame?.estop === false);
    await api(`/api/runs/${runId}/stop`, { method: "POST" });
    await page.waitForFunction(() => window.rowpilot.app.frame?.run_id == null);

    // The run replayed.
    await tab(page, "replay", phone);
    await page.tap(`#runs button[data-open="${runId}"]`);
    await page.waitForSelector("#replay-body:not([hidden])");
    await page.waitForFunction(() => document.getElementById("replay-stats").textContent.length > 0);
    await page.waitForFunction(() => window.rowpilot.app.map.track.length > 10);
    await page.tap("#play");
    await page.waitForFunction(() => Number(document.getElementById("scrub").value) > 0);
    await shot("replay");

    // No request line carried the token: not the page, not its assets, not the socket.
    assert.ok(requested.length > 5);
    assert.deepEqual(requested.filter((u) => u.includes(TOKEN)), []);
  } finally {
    await context.close();
  }
}

test("phone: the printed link logs in; start, e-stop with the thumb and replay by touch", () => mainSteps("phone"));

test("tablet: the printed link logs in; start, e-stop and replay by touch, map and panel side by side", () => mainSteps("tablet"));

// 48 px on the touch screens; on a desktop WCAG 2.2's 24 px (its mouse is precise).
for (const [size, min] of [["phone", 48], ["tablet", 48], ["landscape", 48], ["desktop", 24]]) {
  test(`${size}: every control is at least ${min} x ${min} px and nothing covers another, on every tab`, async () => {
    const phone = size === "phone";
    const { context, page, shot } = await open(size);
    try {
      await page.goto(link);
      await page.waitForFunction(() => document.getElementById("conn").textContent === "connected");
      await page.waitForFunction(() => /route:/.test(document.getElementById("route-line").textContent));
      const problems = [];
      let counted = 0;
      const check = async (what, roots) => {
        const r = await audit(page, roots, min);
        counted += r.count;
        problems.push(...r.small.map((s) => `${what}: small ${s}`), ...r.covered.map((s) => `${what}: covered ${s}`));
      };
      const stop = await box(page, "#estop");
      if (size !== "desktop") assert.ok(stop.height >= 64, `the e-stop is ${stop.height} px high`);
      await check("map", ["header", ".work"]);
      for (const name of ["mission", "survey", "import", "replay"]) {
        await tab(page, name, phone, size !== "desktop");
        if (name === "survey") {
          await page.selectOption("#survey-select", "edge");
          await page.waitForSelector("#survey-body:not([hidden])");
        }
        await check(name, ["aside", ".stopbar", ".mapctl", ".viewbar"]);
      }
      await shot("sheet-replay");
      if (phone) await page.tap("#sheet-handle");
      for (const id of ["legend", "layers"]) {
        if (!(await page.evaluate((id) => document.getElementById(id).open, id))) await page.click(`#${id} summary`);
        await check(`${id} open`, [`#${id}`, ".mapctl", ".viewbar", ".stopbar"]);
      }
      await shot("layers");
      assert.ok(counted > 60, `${counted} controls checked`);
      assert.deepEqual(problems, [], problems.join("\n"));
    } finally {
      await context.close();
    }
  });
}

test("tablet: the map refits the field when it turns, until the operator pans; pinch zooms", async () => {
  const { context, page, cdp, shot } = await open("tablet");
  try {
    await page.goto(link);
    await page.waitForFunction(() => window.rowpilot.app.map.field != null && window.rowpilot.app.map.autoFit);
    await sleep(300);
    const fits = (s, what) => {
      // Fitted: the field's extent fills the canvas in its limiting direction (1.15 margin) and is centred.
      const fill = Math.max((s.x1 - s.x0) / s.w, (s.y1 - s.y0) / s.h);
      assert.ok(fill > 0.8 && fill < 0.9, `${what}: the field fills ${(fill * 100).toFixed(0)} % of the map`);
      assert.ok(Math.abs((s.x0 + s.x1) / 2 - s.w / 2) < 2 && Math.abs((s.y0 + s.y1) / 2 - s.h / 2) < 2, `${what}: centred`);
    };
    const landscape = await fieldOnScreen(page);
    fits(landscape, "landscape");
    // Turned to portrait (and then a phone's width: the sheet layout): fitted again each time.
    await page.setViewportSize({ width: 700, height: 1024 });
    await sleep(400);
    const portrait = await fieldOnScreen(page);
    fits(portrait, "portrait");
    assert.ok(portrait.scale > landscape.scale * 1.2, `portrait zooms in (${landscape.scale.toFixed(2)} → ${portrait.scale.toFixed(2)} px/m)`);
    await shot("turned");
    // One finger pans the view: it is the operator's now, and stays through a resize.
    const c = await box(page, "#map");
    const [mx, my] = [c.x + c.width / 2, c.y + c.height / 2];
    const before = await page.evaluate(() => ({ ...window.rowpilot.app.map.view }));
    await touchPath(cdp, lerp([[mx, my]], [[mx + 120, my + 60]], 8));
    const panned = await page.evaluate(() => ({ ...window.rowpilot.app.map.view, autoFit: window.rowpilot.app.map.autoFit }));
    assert.ok(Math.abs((panned.cx - before.cx) * panned.scale + 120) < 8, `panned east by a finger's 120 px: ${JSON.stringify(panned)}`);
    assert.ok(Math.abs((panned.cy - before.cy) * panned.scale - 60) < 8, "and north by 60 px");
    assert.equal(panned.autoFit, false);
    // Two fingers spread from 100 to 300 px apart: three times the scale.
    await touchPath(cdp, lerp([[mx - 50, my], [mx + 50, my]], [[mx - 150, my], [mx + 150, my]], 10));
    const pinched = await page.evaluate(() => window.rowpilot.app.map.view.scale);
    assert.ok(Math.abs(pinched / panned.scale - 3) < 0.25, `pinch: ${panned.scale.toFixed(2)} → ${pinched.toFixed(2)} px/m`);
    // Off the centre, the point between the fingers stays between them while they spread and
    // move 40 px right: it is at the new midpoint.
    const [px, py] = [c.x + c.width * 0.3, c.y + c.height * 0.7];
    const under = await page.evaluate(([x, y]) => window.rowpilot.app.map.toField(x, y), [px - c.x, py - c.y]);
    await touchPath(cdp, lerp([[px - 40, py], [px + 40, py]], [[px - 40, py], [px + 120, py]], 10));
    const now = await page.evaluate(([x, y]) => window.rowpilot.app.map.toScreen(x, y), under);
    assert.ok(Math.hypot(now[0] + c.x - (px + 40), now[1] + c.y - py) < 3, `the pinched point is under the fingers: ${now}`);
    const zoomed = await page.evaluate(() => window.rowpilot.app.map.view.scale);
    assert.ok(Math.abs(zoomed / pinched - 2) < 0.2, `80 → 160 px apart doubles the scale: ${pinched.toFixed(2)} → ${zoomed.toFixed(2)}`);
    await page.setViewportSize({ width: 1024, height: 700 });
    await sleep(400);
    assert.equal(await page.evaluate(() => window.rowpilot.app.map.view.scale), zoomed, "a moved view is not refitted");
    // "whole field" gives the field back, and refitting with it.
    await page.tap("#fit");
    fits(await fieldOnScreen(page), "whole field");
    await page.setViewportSize({ width: 800, height: 600 });
    await sleep(400);
    fits(await fieldOnScreen(page), "resized after whole field");
  } finally {
    await context.close();
  }
});

test("phone: the joystick drives the robot by touch and stops it when let go", async () => {
  const { context, page, cdp, shot } = await open("phone");
  try {
    await page.goto(link);
    await page.waitForFunction(() => window.rowpilot.app.frame?.mode === "manual");
    await tab(page, "survey", true);
    await page.locator("#joypad").scrollIntoViewIfNeeded();
    const pad = await box(page, "#joypad");
    assert.ok(pad.width >= 100, `the joystick is ${pad.width} px wide`);
    const [cx, cy] = [pad.x + pad.width / 2, pad.y + pad.height / 2];
    // The thumb pushes the stick halfway forward and holds it there.
    const hold = touchPath(cdp, lerp([[cx, cy]], [[cx, cy - pad.height / 4]], 6), 1500);
    await page.waitForFunction(() => /^0\.25 m\/s/.test(document.getElementById("joyout").textContent));
    await page.waitForFunction(() => (window.rowpilot.app.frame?.speed_mps ?? 0) > 0.15, null, { timeout: 5000 });
    await shot("joystick");
    await hold;
    await page.waitForFunction(() => /^0\.00 m\/s/.test(document.getElementById("joyout").textContent));
    await page.waitForFunction(() => Math.abs(window.rowpilot.app.frame?.speed_mps ?? 1) < 0.02, null, { timeout: 5000 });
  } finally {
    await context.close();
  }
});

test("the day and the night theme: switched by the operator, remembered, the map's colours readable in both", async () => {
  const { context, page, shot } = await open("phone", "day");
  try {
    await page.goto(link);
    await page.waitForFunction(() => window.rowpilot.app.map.field != null);
    // The map's ground: the commonest colour of a corner patch (grid lines cross it).
    const ground = () => page.evaluate(() => {
      const c = window.rowpilot.app.map.canvas, d = c.getContext("2d").getImageData(0, c.height - 40, 40, 40).data, n = new Map();
      for (let i = 0; i < d.length; i += 4) { const k = `${d[i]},${d[i + 1]},${d[i + 2]}`; n.set(k, (n.get(k) ?? 0) + 1); }
      return [...n.entries()].sort((a, b) => b[1] - a[1])[0][0].split(",").map(Number);
    });
    assert.equal(await page.evaluate(() => document.documentElement.dataset.theme), "day");
    await sleep(200);
    assert.deepEqual(await ground(), [255, 255, 255]);
    await page.tap("#theme");
    assert.equal(await page.evaluate(() => document.documentElement.dataset.theme), "night");
    await sleep(200);
    assert.deepEqual(await ground(), [11, 14, 12]);
    await shot("night");
    await page.reload();
    await page.waitForFunction(() => window.rowpilot.app.map.field != null);
    assert.equal(await page.evaluate(() => document.documentElement.dataset.theme), "night", "remembered");
    // The lateral-error colouring and the planned passes against the grounds they are drawn
    // on, in both themes: at least 3:1 (WCAG's contrast for graphics), from 0 to beyond 6 cm.
    const worst = await page.evaluate(() => {
      const { PALETTES, contrast, errorColourOf } = window.rowpilot.theme, out = {};
      for (const [name, p] of Object.entries(PALETTES)) {
        const grounds = [p.background, p.main.fill, p.headland.fill];
        const inks = [0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.1].map((e) => errorColourOf(p, e, 0.06)).concat([p.pass, p.preview, p.turn, p.text]);
        out[name] = Math.min(...grounds.flatMap((g) => inks.map((c) => contrast(c, g))));
      }
      return out;
    });
    for (const [name, ratio] of Object.entries(worst)) assert.ok(ratio >= 3, `${name}: the weakest map colour is ${ratio.toFixed(2)}:1`);
    await page.tap("#theme");
    assert.equal(await page.evaluate(() => localStorage.getItem("rowpilot-theme")), "day");
  } finally {
    await context.close();
  }
});
