// The field editor in the console (issue 12, item 7): a stored field's boundary as corners to
// drag over the map, its headland width and row bearing, previewed live by the server and saved
// as a new version (a new field; the first version stays). A real browser (Debian's chromium,
// playwright-core) against a real `rowpilot serve` on a free loopback port, serving the built
// console (npm run build). Screenshots go to test-artifacts/ui/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, sleep, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-field-edit-token";
const SHOTS = join(REPO, "test-artifacts", "ui");
let server, browser, page, base;
/** The first version as imported, and the second as saved by the editor. */
let v1, v2;
const previewsSent = [];

// A 30 m × 80 m boundary near 52.52° N 5.70° E, as Google Earth saves a drawn polygon.
const LAT0 = 52.52, LON0 = 5.70, M_PER_DEG_LAT = 111_320, M_PER_DEG_LON = 111_320 * Math.cos((LAT0 * Math.PI) / 180);
const RING = [[0, 0], [30, 0], [30, 80], [0, 80], [0, 0]].map(([x, y]) => `${(LON0 + x / M_PER_DEG_LON).toFixed(9)},${(LAT0 + y / M_PER_DEG_LAT).toFixed(9)},0`);
const KML = `<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><name>noordkavel.kml</name><Placemark><name>Noordkavel</name><Polygon><tessellate>1</tessellate><outerBoundaryIs><LinearRing><coordinates>
	${RING.join(" ")}
</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></Document></kml>
`;

const auth = { Authorization: `Bearer ${TOKEN}` };
const getJson = async (path) => (await fetch(base + path)).json();
const postJson = async (path, body) => {
  const r = await fetch(base + path, { method: "POST", body: JSON.stringify(body), headers: { ...auth, "Content-Type": "application/json" } });
  return { status: r.status, body: await r.json() };
};
const shot = (name) => page.screenshot({ path: join(SHOTS, `${name}.png`) });
const editor = () => page.evaluate(() => {
  const e = window.rowpilot.editor;
  return { outline: e.outline, selected: e.selected, previews: e.previews, preview: e.preview && { outline: e.preview.edit.outline, main: e.preview.frame.main, summary: e.preview.summary } };
});
/** Wait until the server's last preview is of the edit as it stands (nothing left to send). */
const settled = () => page.waitForFunction(() => {
  const e = window.rowpilot.editor, p = e.preview?.edit.outline;
  return p && p.length === e.outline.length && p.every((q, i) => Math.hypot(q[0] - e.outline[i][0], q[1] - e.outline[i][1]) < 1e-6) &&
    !document.getElementById("edit-status").hidden;
});
/** Field-frame points to WGS84 [lat, lon] by the console's own projection (the map's FieldFrame class). */
const toWgs84 = (frame, points) => page.evaluate(([f, pts]) => {
  const FieldFrame = window.rowpilot.app.map.frame.constructor;
  const fr = new FieldFrame(f.lat0_deg, f.lon0_deg, f.x0_m, f.y0_m);
  return pts.map(([x, y]) => fr.toWgs84(x, y));
}, [frame, points]);
/** The centre of corner i's handle on the page, and where the map's transform puts the corner. */
const corner = (i) => page.evaluate((i) => {
  const map = window.rowpilot.app.map, c = map.canvas.getBoundingClientRect();
  const h = document.querySelector(`#handles .vertex[data-i="${i}"]`).getBoundingClientRect();
  const [sx, sy] = map.toScreen(...window.rowpilot.editor.outline[i]);
  return { handle: [h.x + h.width / 2, h.y + h.height / 2], map: [c.x + sx, c.y + sy], scale: map.view.scale };
}, i);

before(async () => {
  mkdirSync(SHOTS, { recursive: true });
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-edit-"));
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN, "--fields", join(REPO, "fields"),
    "--surveys", join(dir, "surveys"), "--viewer-port", "0"]));
  const form = new FormData();
  form.append("files", new Blob([KML]), "noordkavel.kml");
  form.append("headland_width_m", "12");
  const up = await fetch(`${base}/api/fields`, { method: "POST", body: form, headers: auth });
  const created = await up.text();
  assert.equal(up.status, 201, created);
  v1 = await getJson(`/api/fields/${JSON.parse(created).id}`);
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  page.on("request", (r) => { if (r.url().endsWith(`/api/fields/${v1.id}/preview`)) previewsSent.push(Date.now()); });
  await openConsole(page, base, TOKEN);
  await page.waitForFunction(() => window.rowpilot.app.field != null);
  await page.selectOption("#field", { label: "Noordkavel" });
  await page.waitForFunction((id) => window.rowpilot.app.field?.id === id, v1.id);
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("drag a corner 6 m out, along the rows: the server's preview of the edit is drawn and its numbers shown", async () => {
  await page.click("#field-edit");
  await page.waitForSelector("#editor:not([hidden])");
  assert.equal(await page.inputValue("#edit-headland"), "12");
  assert.equal(await page.textContent("#edit-passes"), String(v1.summary.passes));
  assert.equal(await page.textContent("#edit-area"), v1.summary.main_area_m2.toFixed(0));
  assert.equal(await page.locator("#handles .vertex").count(), v1.edit.outline.length);
  assert.ok(await page.isDisabled("#start"), "no run starts from the editor's preview");
  // Each handle sits where the map's transform puts its corner.
  for (let i = 0; i < v1.edit.outline.length; i++) {
    const c = await corner(i);
    assert.ok(Math.hypot(c.handle[0] - c.map[0], c.handle[1] - c.map[1]) < 1.5, `corner ${i}: handle ${c.handle}, map ${c.map}`);
  }

  // The north-east corner (the largest x + y), 6 m north (the rows run north), with the mouse,
  // over about a second. (6 m east would add little: the main field lies between the passes'
  // side lines, and a slanted side's excess goes to the headlands.)
  const ne = v1.edit.outline.reduce((best, p, i, all) => (p[0] + p[1] > all[best][0] + all[best][1] ? i : best), 0);
  const before = v1.edit.outline[ne];
  const c = await corner(ne);
  const steps = 12, dy = 6 * c.scale;
  const sent0 = previewsSent.length, t0 = Date.now();
  await page.mouse.move(...c.handle);
  await page.mouse.down();
  for (let k = 1; k <= steps; k++) { await page.mouse.move(c.handle[0], c.handle[1] - (dy * k) / steps); await sleep(80); }
  const during = previewsSent.length - sent0, seconds = (Date.now() - t0) / 1000;
  await page.mouse.up();
  await settled();
  // Live while dragging, throttled to about 4 a second.
  assert.ok(during >= 2, `${during} previews during the drag`);
  assert.ok(during <= Math.ceil(seconds * 4) + 1, `${during} previews in ${seconds.toFixed(2)} s of dragging`);
  const e = await editor();
  const moved = e.outline[ne];
  assert.ok(Math.abs(moved[0] - before[0]) < 2 / c.scale && Math.abs(moved[1] - before[1] - 6) < 2 / c.scale,
    `the corner went from ${before} to ${moved}: 6 m north, within 2 px`);
  // What the console shows is the server's answer for this very edit.
  const api = await postJson(`/api/fields/${v1.id}/preview`, { outline: e.outline, headland_width_m: 12, row_bearing_deg: null });
  assert.equal(api.status, 200);
  assert.equal(await page.textContent("#edit-passes"), String(api.body.summary.passes));
  assert.equal(await page.textContent("#edit-area"), api.body.summary.main_area_m2.toFixed(0));
  assert.ok(api.body.summary.main_area_m2 > v1.summary.main_area_m2 + 50,
    `the main field grew: ${v1.summary.main_area_m2.toFixed(0)} → ${api.body.summary.main_area_m2.toFixed(0)} m²`);
  assert.notEqual(await page.textContent("#edit-area"), v1.summary.main_area_m2.toFixed(0));
  const drawn = await page.evaluate(() => window.rowpilot.app.map.field);
  assert.deepEqual(drawn.main, api.body.frame.main, "the map draws the previewed main field");
  assert.equal(drawn.passes.length, api.body.pass_plan.length, "and its pass plan");
  await shot("field-edit-dragged");
});

test("a headland too shallow shows the server's reason; the edit and the last good preview stay", async () => {
  const good = await editor();
  await page.fill("#edit-headland", "6");
  await page.waitForSelector("#edit-error:not([hidden])");
  assert.match(await page.textContent("#edit-error"), /a headland of 6 m is too shallow for the robot's turns.*give a headland width of 10 m or more$/);
  assert.ok(await page.isVisible("#editor"));
  const now = await editor();
  assert.deepEqual(now.outline, good.outline, "the edit is kept");
  assert.deepEqual(now.preview.main, good.preview.main, "the last good preview stays");
  assert.deepEqual((await page.evaluate(() => window.rowpilot.app.map.field)).main, good.preview.main, "and stays drawn");
  await shot("field-edit-error");

  await page.fill("#edit-headland", "14");
  await page.waitForSelector("#edit-error", { state: "hidden" });
  await page.waitForFunction(() => window.rowpilot.editor.preview?.summary.headlands.headland_width_m === 14);
  const api = await postJson(`/api/fields/${v1.id}/preview`, { outline: now.outline, headland_width_m: 14, row_bearing_deg: null });
  assert.equal(await page.textContent("#edit-passes"), String(api.body.summary.passes));
  assert.equal(await page.textContent("#edit-area"), api.body.summary.main_area_m2.toFixed(0));
  assert.match(await page.textContent("#edit-layout"), /^end headlands 14 m, /);
});

test("save as new version: 'Noordkavel (v2)' is stored, listed and selected; the first version stays", async () => {
  const edited = (await editor()).outline;
  await page.click("#edit-save");
  await page.waitForFunction(() => /saved/.test(document.getElementById("message").textContent));
  const m = (await page.textContent("#message")).match(/^field Noordkavel \(v2\) saved \(id (\d+), (\d+) passes, version 2\); Noordkavel is kept$/);
  assert.ok(m, await page.textContent("#message"));
  assert.ok(await page.isHidden("#editor"));
  assert.equal(await page.locator("#handles .vertex").count(), 0);
  v2 = await getJson(`/api/fields/${m[1]}`);
  assert.equal(Number(m[2]), v2.summary.passes, "the pass count shown is the server's");
  assert.deepEqual([v2.name, v2.version, v2.lineage], ["Noordkavel (v2)", 2, v1.id]);
  assert.equal(v2.edit.headland_width_m, 14);
  // Stored in a frame of its own: compared in WGS84, projected by the console's geo.ts.
  const [want, got] = [await toWgs84(v1.frame, edited), await toWgs84(v2.frame, v2.edit.outline)];
  assert.equal(got.length, want.length);
  got.forEach(([lat, lon], i) => assert.ok(Math.hypot((lat - want[i][0]) * M_PER_DEG_LAT, (lon - want[i][1]) * M_PER_DEG_LON) < 1e-3,
    `corner ${i} as edited: ${got[i]} against ${want[i]}`));
  // Listed and selected, its numbers in the mission panel.
  const listed = await getJson("/api/fields");
  assert.deepEqual(listed.map((f) => [f.name, f.version, f.lineage]),
    [["wageningen-2008", 1, 1], ["Noordkavel", 1, v1.id], ["Noordkavel (v2)", 2, v1.id]]);
  assert.deepEqual(await page.$$eval("#field option", (os) => os.map((o) => o.textContent)), listed.map((f) => f.name));
  assert.equal(await page.$eval("#field", (s) => s.selectedOptions[0].textContent), "Noordkavel (v2)");
  const summary = await page.textContent("#field-summary");
  assert.ok(summary.startsWith(`${v2.summary.passes} passes · `) && summary.endsWith(" · version 2"), summary);
  // Start is enabled once the route check of the new version (the server's) says it fits.
  await page.waitForFunction(() => document.getElementById("route-line").textContent.startsWith("route: "));
  const route = await getJson(`/api/fields/${v2.id}/route`);
  assert.equal(await page.textContent("#route-line"), route.line);
  assert.ok(route.fits, route.line);
  assert.ok(await page.isEnabled("#start"));
  // The first version is untouched.
  const first = await getJson(`/api/fields/${v1.id}`);
  assert.deepEqual([first.name, first.version, first.edit.outline, first.summary.passes], [v1.name, 1, v1.edit.outline, v1.summary.passes]);
  await shot("field-edit-saved");
});

test("click an edge to add a corner, double-click or Delete to remove one (never below 3), touch drags; cancel restores", async () => {
  await page.click("#field-edit");
  await page.waitForSelector("#editor:not([hidden])");
  const n = v2.edit.outline.length;
  // A click in the middle of the first edge adds a corner there.
  const [a, b] = [v2.edit.outline[0], v2.edit.outline[1]];
  const mid = await page.evaluate(([x, y]) => {
    const map = window.rowpilot.app.map, c = map.canvas.getBoundingClientRect(), [sx, sy] = map.toScreen(x, y);
    return [c.x + sx, c.y + sy];
  }, [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]);
  await page.mouse.click(mid[0], mid[1] + 3);
  assert.equal(await page.locator("#handles .vertex").count(), n + 1);
  let e = await editor();
  assert.equal(e.selected, 1);
  assert.ok(Math.hypot(e.outline[1][0] - (a[0] + b[0]) / 2, e.outline[1][1] - (a[1] + b[1]) / 2) < 5 / (await corner(0)).scale, `added at ${e.outline[1]}`);
  await settled();

  // The keyboard moves the selected corner; a touch drags one.
  await page.focus(`#handles .vertex[data-i="1"]`);
  await page.keyboard.press("ArrowDown");
  e = await editor();
  assert.ok(Math.abs(e.outline[1][1] - ((a[1] + b[1]) / 2 - 0.5)) < 5 / (await corner(0)).scale);
  const c = await corner(1);
  const cdp = await page.context().newCDPSession(page);
  const touch = (type, [x, y]) => cdp.send("Input.dispatchTouchEvent", { type, touchPoints: type === "touchEnd" ? [] : [{ x, y, id: 1 }] });
  await touch("touchStart", c.handle);
  for (let k = 1; k <= 5; k++) { await touch("touchMove", [c.handle[0], c.handle[1] + k * c.scale]); await sleep(30); }
  await touch("touchEnd", c.handle);
  await settled();
  e = await editor();
  assert.ok(Math.abs(e.outline[1][1] - ((a[1] + b[1]) / 2 - 0.5 - 5)) < 3 / c.scale, `a touch dragged it 5 m south: ${e.outline[1]}`);

  // Double-click removes it; Delete removes the selected one, but never below three corners.
  await page.dblclick(`#handles .vertex[data-i="1"]`);
  assert.equal(await page.locator("#handles .vertex").count(), n);
  for (let k = n; k > 3; k--) {
    await page.click(`#handles .vertex[data-i="0"]`);
    await page.keyboard.press("Delete");
    assert.equal(await page.locator("#handles .vertex").count(), k - 1);
  }
  await page.click(`#handles .vertex[data-i="0"]`);
  assert.ok(await page.isDisabled("#edit-delete"));
  await page.keyboard.press("Delete");
  assert.equal(await page.locator("#handles .vertex").count(), 3);
  assert.equal(await page.textContent("#edit-vertices"), "a field needs at least 3 corners");
  // "add corner" (keyboard reachable) puts one in the middle of the selected corner's edge.
  await page.click("#edit-add");
  assert.equal(await page.locator("#handles .vertex").count(), 4);

  const fields = (await getJson("/api/fields")).length;
  await page.click("#edit-cancel");
  await page.waitForSelector("#editor", { state: "hidden" });
  assert.equal(await page.locator("#handles .vertex").count(), 0);
  await page.waitForFunction((main) => JSON.stringify(window.rowpilot.app.map.field?.main) === JSON.stringify(main), v2.frame.main);
  assert.equal((await getJson("/api/fields")).length, fields, "nothing stored");
  assert.equal(await page.$eval("#field", (s) => s.selectedOptions[0].textContent), "Noordkavel (v2)");
});
