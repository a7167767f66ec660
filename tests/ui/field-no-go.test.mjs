// No-go zones in the field editor (a pond, a power pole): drawn point by point on the map,
// previewed by the server (a headland around the zone, the main field worked in cells, transits
// through the headland between them), saved with the new version, shown and editable when it
// is edited again, and deleted. A real browser (Debian's chromium, playwright-core) against a
// real `rowpilot serve` on a free loopback port, serving the built console (npm run build).
// Screenshots go to test-artifacts/ui/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, sleep, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-field-no-go-token";
const SHOTS = join(REPO, "test-artifacts", "ui");
let server, browser, page, base;
/** The field as imported, and the version saved with the zone. */
let v1, v2;
/** The zone as clicked: its points in v1's field frame, by the map's transform at the click. */
let clicked;
/** Every preview the console sent: its body, and the server's answer; and how many were sent. */
const previews = [];
let previewsSent = 0;

// A 64 m × 90 m boundary near 52.52° N 5.70° E, as Google Earth saves a drawn polygon.
const LAT0 = 52.52, LON0 = 5.70, M_PER_DEG_LAT = 111_320, M_PER_DEG_LON = 111_320 * Math.cos((LAT0 * Math.PI) / 180);
const RING = [[0, 0], [64, 0], [64, 90], [0, 90], [0, 0]].map(([x, y]) => `${(LON0 + x / M_PER_DEG_LON).toFixed(9)},${(LAT0 + y / M_PER_DEG_LAT).toFixed(9)},0`);
const KML = `<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><name>vijverkavel.kml</name><Placemark><name>Vijverkavel</name><Polygon><tessellate>1</tessellate><outerBoundaryIs><LinearRing><coordinates>
	${RING.join(" ")}
</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></Document></kml>
`;
/** The zone: 7 points on a circle 8 m across. */
const ZONE_POINTS = 7, ZONE_RADIUS_M = 4;

const auth = { Authorization: `Bearer ${TOKEN}` };
const getJson = async (path) => (await fetch(base + path)).json();
const postJson = async (path, body) => {
  const r = await fetch(base + path, { method: "POST", body: JSON.stringify(body), headers: { ...auth, "Content-Type": "application/json" } });
  return { status: r.status, body: await r.json() };
};
const shot = (name) => page.screenshot({ path: join(SHOTS, `${name}.png`) });
const editor = () => page.evaluate(() => {
  const e = window.rowpilot.editor;
  return { outline: e.outline, zones: e.zones, zone: e.zone, drawing: e.drawing, previews: e.previews };
});
const same = (a, b, tol = 1e-6) => a.length === b.length && a.every((p, i) => Math.hypot(p[0] - b[i][0], p[1] - b[i][1]) < tol);
/** Wait until the server's last preview is of the edit as it stands (outline and zones), no error shown. */
const settled = () => page.waitForFunction(() => {
  const e = window.rowpilot.editor, p = e.preview?.edit;
  const same = (a, b) => a.length === b.length && a.every((q, i) => Math.hypot(q[0] - b[i][0], q[1] - b[i][1]) < 1e-6);
  return p && same(p.outline, e.outline) && p.no_go.length === e.zones.length && p.no_go.every((z, k) => same(z, e.zones[k])) &&
    document.getElementById("edit-error").hidden;
});
/** The console's last preview: what it sent, and the server's answer (intercepted), once every one sent is answered. */
const lastPreview = async () => {
  for (let i = 0; i < 100 && previews.length < previewsSent; i++) await sleep(20);
  assert.equal(previews.length, previewsSent, "every preview sent is answered");
  return previews[previews.length - 1];
};
/** The server's answer to the edit as it stands, good (drawn) or refused (its reason shown). */
const answered = async () => {
  await page.waitForFunction(() => {
    const e = window.rowpilot.editor, p = e.preview?.edit;
    const same = (a, b) => a.length === b.length && a.every((q, i) => Math.hypot(q[0] - b[i][0], q[1] - b[i][1]) < 1e-6);
    const good = p && p.no_go.length === e.zones.length && p.no_go.every((z, k) => same(z, e.zones[k]));
    return good || !document.getElementById("edit-error").hidden;
  });
  return lastPreview();
};
/** Field-frame points to page coordinates, by the map's transform. */
const toPage = (points) => page.evaluate((pts) => {
  const map = window.rowpilot.app.map, c = map.canvas.getBoundingClientRect();
  return pts.map(([x, y]) => { const [sx, sy] = map.toScreen(x, y); return [c.x + sx, c.y + sy]; });
}, points);
/** Page coordinates to the field frame, by the map's transform. */
const toField = (points) => page.evaluate((pts) => {
  const map = window.rowpilot.app.map, c = map.canvas.getBoundingClientRect();
  return pts.map(([px, py]) => map.toField(px - c.x, py - c.y));
}, points);
/** Field-frame points to WGS84 [lat, lon] by the console's own projection (the map's FieldFrame class). */
const toWgs84 = (frame, points) => page.evaluate(([f, pts]) => {
  const FieldFrame = window.rowpilot.app.map.frame.constructor;
  const fr = new FieldFrame(f.lat0_deg, f.lon0_deg, f.x0_m, f.y0_m);
  return pts.map(([x, y]) => fr.toWgs84(x, y));
}, [frame, points]);
/** The canvas colour at page point p, averaged over a 7 px square. */
const colourAt = ([px, py]) => page.evaluate(([px, py]) => {
  const canvas = window.rowpilot.app.map.canvas, c = canvas.getBoundingClientRect();
  const d = canvas.getContext("2d").getImageData(Math.round(px - c.x) - 3, Math.round(py - c.y) - 3, 7, 7).data;
  const sum = [0, 0, 0];
  for (let i = 0; i < d.length; i += 4) for (let k = 0; k < 3; k++) sum[k] += d[i + k];
  return sum.map((v) => v / (d.length / 4));
}, [px, py]);
const centroid = (ring) => [ring.reduce((s, p) => s + p[0], 0) / ring.length, ring.reduce((s, p) => s + p[1], 0) / ring.length];
const circle = ([cx, cy], r, n, phase = 0) => Array.from({ length: n }, (_, k) => [cx + r * Math.cos(phase + (2 * Math.PI * k) / n), cy + r * Math.sin(phase + (2 * Math.PI * k) / n)]);
const redraw = () => page.evaluate(() => new Promise((r) => { window.rowpilot.app.map.changed(); requestAnimationFrame(() => requestAnimationFrame(r)); }));
/** Every pass's cell and transit as the map draws them, against the plan's. */
const assertDrawnPlan = (drawn, plan, what) => {
  assert.equal(drawn.passes.length, plan.length, `${what}: the map draws every pass`);
  drawn.passes.forEach((p, k) => {
    assert.equal(p.cell, plan[k].cell, `${what}: pass ${k + 1} is drawn in its cell`);
    assert.deepEqual(p.transit, plan[k].transit, `${what}: pass ${k + 1}'s transit is drawn`);
  });
};

before(async () => {
  mkdirSync(SHOTS, { recursive: true });
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-no-go-"));
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN, "--fields", join(REPO, "fields"),
    "--surveys", join(dir, "surveys"), "--viewer-port", "0"]));
  const form = new FormData();
  form.append("files", new Blob([KML]), "vijverkavel.kml");
  form.append("headland_width_m", "12");
  const up = await fetch(`${base}/api/fields`, { method: "POST", body: form, headers: auth });
  const created = await up.text();
  assert.equal(up.status, 201, created);
  v1 = await getJson(`/api/fields/${JSON.parse(created).id}`);
  assert.equal(v1.summary.cells, 1);
  assert.deepEqual(v1.edit.no_go, []);
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  page.on("request", (r) => { if (/\/api\/fields\/\d+\/preview$/.test(r.url())) previewsSent++; });
  page.on("response", async (r) => {
    if (!/\/api\/fields\/\d+\/preview$/.test(r.url())) return;
    previews.push({ body: r.request().postDataJSON(), status: r.status(), answer: await r.json().catch(() => null) });
  });
  await openConsole(page, base, TOKEN);
  await page.waitForFunction(() => window.rowpilot.app.field != null);
  await page.selectOption("#field", { label: "Vijverkavel" });
  await page.waitForFunction((id) => window.rowpilot.app.field?.id === id, v1.id);
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("draw a no-go zone of 7 clicks in the middle: the preview works the field in cells, with transits, and the console shows its numbers", async () => {
  await page.click("#field-edit");
  await page.waitForSelector("#editor:not([hidden])");
  assert.equal(await page.textContent("#edit-cells"), "1");
  assert.equal(await page.textContent("#edit-passes"), String(v1.summary.passes));
  assert.equal(await page.locator("#handles .zone-vertex").count(), 0);
  const middle = centroid(v1.frame.main);

  // Escape drops a zone being drawn: nothing joins the edit, nothing is previewed.
  const sent0 = previewsSent;
  await page.click("#edit-zone-draw");
  assert.equal(await page.textContent("#edit-zone-draw"), "close zone");
  for (const p of await toPage(circle(middle, 6, 3))) await page.mouse.click(...p);
  assert.equal((await editor()).drawing.length, 3);
  await page.keyboard.press("Escape");
  let e = await editor();
  assert.deepEqual([e.drawing, e.zones], [null, []], "Escape cancels the zone being drawn");
  assert.equal(await page.textContent("#edit-zone-draw"), "draw no-go zone");
  await sleep(300);
  assert.equal(previewsSent, sent0, "a cancelled zone is not previewed");

  // Seven clicks around the middle, and one on the first point to close the zone.
  await page.click("#edit-zone-draw");
  const screen = await toPage(circle(middle, ZONE_RADIUS_M, ZONE_POINTS, 0.3));
  for (const [k, p] of screen.entries()) {
    await page.mouse.click(...p);
    assert.equal((await editor()).drawing.length, k + 1, `click ${k + 1} adds a point`);
  }
  clicked = await toField(screen);
  await shot("field-no-go-drawing");
  await page.mouse.click(...screen[0]);
  e = await editor();
  assert.equal(e.drawing, null, "a click on the first point closes the zone");
  assert.equal(e.zones.length, 1);
  assert.equal(e.zone, 0, "the new zone is selected");
  assert.ok(same(e.zones[0], clicked, 0.05), `the zone's points are the clicked ones: ${JSON.stringify(e.zones[0])}`);
  assert.equal(await page.locator("#handles .zone-vertex").count(), ZONE_POINTS, "each point has a handle");
  await settled();

  // The preview as the server answered it (intercepted): the zone, cells and transits.
  const { body, status, answer } = await lastPreview();
  assert.equal(status, 200);
  assert.ok(same(body.no_go[0], e.zones[0]) && body.no_go.length === 1, "the preview sends the zone");
  assert.ok(same(body.outline, v1.edit.outline), "and the boundary as it was");
  assert.equal(answer.frame.no_go.length, 1);
  assert.ok(answer.summary.cells > 1, `the field is worked in ${answer.summary.cells} cells`);
  const transits = answer.pass_plan.filter((p) => p.transit.length >= 2);
  assert.ok(transits.length >= 1, "passes lead to the next cell by a transit through the headland");
  assert.deepEqual([answer.summary.transits, answer.summary.no_go_zones], [transits.length, 1], "the summary counts them");
  assert.ok(answer.frame.headlands.length > 2, "a headland lies around the zone");
  assert.equal(new Set(answer.pass_plan.map((p) => p.cell)).size, answer.summary.cells);
  // The server answers the same body the same, whoever sends it.
  const api = await postJson(`/api/fields/${v1.id}/preview`, body);
  assert.equal(api.status, 200);
  assert.deepEqual([api.body.summary.cells, api.body.summary.passes], [answer.summary.cells, answer.summary.passes]);

  // What the console shows is that answer.
  assert.equal(await page.textContent("#edit-cells"), String(answer.summary.cells));
  assert.equal(await page.textContent("#edit-cells-unit"), "cells");
  assert.equal(await page.textContent("#edit-passes"), String(answer.summary.passes));
  assert.equal(await page.textContent("#edit-area"), answer.summary.main_area_m2.toFixed(0));
  const drawn = await page.evaluate(() => window.rowpilot.app.map.field);
  assert.deepEqual(drawn.noGo, answer.frame.no_go, "the map draws the previewed zone");
  assert.equal(drawn.cells, answer.summary.cells);
  assertDrawnPlan(drawn, answer.pass_plan, "the preview");
  // The zone is filled in the no-go red (between the centre's label and the edge).
  await redraw();
  const [r, g, b] = await colourAt((await toPage([[middle[0], middle[1] + ZONE_RADIUS_M / 2]]))[0]);
  assert.ok(r - g > 60 && r - b > 60, `the zone is drawn red: rgb(${r.toFixed(0)}, ${g.toFixed(0)}, ${b.toFixed(0)})`);
  await shot("field-no-go-preview");
});

test("save: the new version has the zone as clicked, within 0.5 m, and shows it with its cells", async () => {
  await page.click("#edit-save");
  await page.waitForFunction(() => /saved/.test(document.getElementById("message").textContent));
  const m = (await page.textContent("#message")).match(/^field Vijverkavel \(v2\) saved \(id (\d+), (\d+) passes, version 2\); Vijverkavel is kept$/);
  assert.ok(m, await page.textContent("#message"));
  v2 = await getJson(`/api/fields/${m[1]}`);
  assert.equal(v2.edit.no_go.length, 1, "one no-go zone is stored");
  assert.equal(v2.frame.no_go.length, 1);
  assert.equal(Number(m[2]), v2.summary.passes);
  assert.ok(v2.summary.cells > 1);
  // In a frame of its own: compared in WGS84, each vertex against its click.
  const [want, got] = [await toWgs84(v1.frame, clicked), await toWgs84(v2.frame, v2.edit.no_go[0])];
  assert.equal(got.length, ZONE_POINTS);
  got.forEach(([lat, lon], i) => {
    const d = Math.hypot((lat - want[i][0]) * M_PER_DEG_LAT, (lon - want[i][1]) * M_PER_DEG_LON);
    assert.ok(d < 0.5, `zone point ${i + 1} is ${d.toFixed(3)} m from its click`);
  });
  // The stored field, shown in the mission panel: its zone, its cells, its transits.
  assert.equal(await page.$eval("#field", (s) => s.selectedOptions[0].textContent), "Vijverkavel (v2)");
  const summary = await page.textContent("#field-summary");
  assert.ok(summary.startsWith(`${v2.summary.passes} passes in ${v2.summary.cells} cells · `), summary);
  assert.match(summary, / · 1 no-go zone · version 2$/);
  await page.waitForFunction(() => /passes/.test(document.getElementById("preview").textContent));
  const drawn = await page.evaluate(() => window.rowpilot.app.map.field);
  assert.deepEqual(drawn.noGo, v2.frame.no_go);
  assert.equal(drawn.cells, v2.summary.cells);
  assertDrawnPlan(drawn, v2.pass_plan, "the stored field (its first-turn passes)");
  await shot("field-no-go-saved");
});

test("edit again: the stored zone is editable and a touch drags its point; zones closed by a double-click or Enter are deleted; deleting the stored one brings one cell back", async () => {
  await page.click("#field-edit");
  await page.waitForSelector("#editor:not([hidden])");
  assert.equal(await page.locator("#handles .zone-vertex").count(), ZONE_POINTS, "the stored zone's points have handles");
  assert.equal(await page.textContent("#edit-cells"), String(v2.summary.cells));
  let e = await editor();
  assert.deepEqual(e.zones, v2.edit.no_go);
  // Each handle sits where the map's transform puts its point.
  const at = await toPage(v2.edit.no_go[0]);
  for (let i = 0; i < ZONE_POINTS; i++) {
    const h = await page.locator(`#handles .zone-vertex[data-zone="0"][data-i="${i}"]`).boundingBox();
    assert.ok(Math.hypot(h.x + h.width / 2 - at[i][0], h.y + h.height / 2 - at[i][1]) < 1.5, `zone point ${i + 1}'s handle`);
  }

  // A touch drags point 1 two metres east.
  const scale = await page.evaluate(() => window.rowpilot.app.map.view.scale);
  const cdp = await page.context().newCDPSession(page);
  const touch = (type, [x, y]) => cdp.send("Input.dispatchTouchEvent", { type, touchPoints: type === "touchEnd" ? [] : [{ x, y, id: 1 }] });
  const tap = async (p) => { await touch("touchStart", p); await touch("touchEnd", p); await sleep(60); };
  const p0 = e.zones[0][0];
  await touch("touchStart", at[0]);
  for (let k = 1; k <= 4; k++) { await touch("touchMove", [at[0][0] + (k * 2 * scale) / 4, at[0][1]]); await sleep(30); }
  await touch("touchEnd", at[0]);
  await settled();
  e = await editor();
  assert.ok(Math.abs(e.zones[0][0][0] - p0[0] - 2) < 2 / scale && Math.abs(e.zones[0][0][1] - p0[1]) < 2 / scale, `dragged to ${e.zones[0][0]}`);
  assert.ok(same((await lastPreview()).body.no_go[0], e.zones[0]), "the moved point is previewed");

  // A second zone by touch taps, closed with a double-click (its two clicks add the last point).
  const xs = v2.frame.main.map((p) => p[0]), ys = v2.frame.main.map((p) => p[1]);
  const taps = await toPage(circle([Math.min(...xs) + 10, Math.max(...ys) - 10], 3, 6));
  await page.click("#edit-zone-draw");
  for (const p of taps.slice(0, 5)) await tap(p);
  assert.equal((await editor()).drawing.length, 5, "touch taps add points");
  await page.mouse.dblclick(...taps[5]);
  e = await editor();
  assert.equal(e.drawing, null, "a double-click closes the zone");
  assert.equal(e.zones.length, 2);
  assert.equal(e.zones[1].length, 6, "the double-click's two clicks add one point");
  assert.equal(e.zone, 1, "the new zone is selected");
  let two = await answered();
  assert.equal(two.body.no_go.length, 2, "every zone goes with the preview");
  // Near a corner its headland may cut the main field apart: either way the console shows the server's word.
  if (two.status === 200) assert.equal(await page.textContent("#edit-cells"), String(two.answer.summary.cells));
  else assert.equal(await page.textContent("#edit-error"), two.answer.detail, "the server's reason is shown");
  await shot("field-no-go-two");
  // Delete removes the selected zone.
  await page.keyboard.press("Delete");
  assert.equal((await editor()).zones.length, 1);
  await settled();

  // A third, closed with Enter; selected by a click inside it and removed with "delete zone".
  await page.click("#edit-zone-draw");
  for (const p of await toPage(circle([Math.max(...xs) - 10, Math.min(...ys) + 10], 3, 4))) await page.mouse.click(...p);
  await page.keyboard.press("Enter");
  e = await editor();
  assert.deepEqual([e.drawing, e.zones.length, e.zones[1].length], [null, 2, 4], "Enter closes the zone");
  two = await answered();
  assert.equal(two.body.no_go.length, 2);
  const inside = async (k) => {
    const z = (await editor()).zones[k];
    await page.mouse.click(...(await toPage([centroid(z)]))[0]);
    assert.equal((await editor()).zone, k, `a click inside zone ${k + 1} selects it`);
  };
  await page.mouse.click(...(await toPage([[Math.min(...xs) + 3, Math.min(...ys) + 30]]))[0]);
  assert.equal((await editor()).zone, null, "a click outside the zones selects none");
  assert.ok(await page.isDisabled("#edit-zone-delete"));
  await inside(1);
  assert.ok(await page.isEnabled("#edit-zone-delete"));
  await page.click("#edit-zone-delete");
  assert.equal((await editor()).zones.length, 1);
  await settled();

  // The stored zone goes too: one cell again.
  await inside(0);
  await page.click("#edit-zone-delete");
  e = await editor();
  assert.deepEqual(e.zones, []);
  assert.equal(await page.locator("#handles .zone-vertex").count(), 0);
  assert.ok(await page.isDisabled("#edit-zone-delete"));
  await settled();
  const { body, answer } = await lastPreview();
  assert.deepEqual(body.no_go, [], "the preview sends no zone (not null: that would keep the stored one)");
  assert.equal(answer.summary.cells, 1, "one cell again");
  assert.ok(answer.pass_plan.every((p) => p.transit.length === 0), "and no transit");
  assert.deepEqual(answer.frame.no_go, []);
  const api = await postJson(`/api/fields/${v2.id}/preview`, body);
  assert.equal(api.body.summary.cells, 1);
  assert.equal(await page.textContent("#edit-cells"), "1");
  assert.equal(await page.textContent("#edit-cells-unit"), "cell");
  assert.equal(await page.textContent("#edit-passes"), String(answer.summary.passes));
  const drawn = await page.evaluate(() => window.rowpilot.app.map.field);
  assert.deepEqual([drawn.noGo, drawn.cells], [[], 1]);
  await shot("field-no-go-deleted");

  // Cancel: nothing stored, the stored zone shown again.
  const fields = (await getJson("/api/fields")).length;
  await page.click("#edit-cancel");
  await page.waitForSelector("#editor", { state: "hidden" });
  await page.waitForFunction((z) => JSON.stringify(window.rowpilot.app.map.field?.noGo) === JSON.stringify(z), v2.frame.no_go);
  assert.equal((await getJson("/api/fields")).length, fields, "nothing stored");
});

test("a run on the field with the zone replays with the zone, the cells and the transits drawn", async () => {
  assert.equal(await page.$eval("#field", (s) => s.selectedOptions[0].textContent), "Vijverkavel (v2)");
  await page.fill("#speed", "1.0");
  await page.click("#start");
  await page.waitForFunction(() => /^run \d+, pass 1/.test(document.getElementById("run").textContent));
  const live = await page.evaluate(() => window.rowpilot.app.map.field);
  assert.deepEqual(live.noGo, v2.frame.no_go, "the live map draws the zone");
  assertDrawnPlan(live, v2.pass_plan, "the live field");
  await sleep(1500);
  await page.click("#stop");
  await page.waitForFunction(() => document.getElementById("run").textContent === "no run");
  const runs = await getJson("/api/runs");
  const id = runs[runs.length - 1].id;
  await page.click("nav.tabs button[data-tab=replay]");
  await page.waitForSelector(`#runs button[data-open='${id}']`);
  await page.waitForFunction(async (id) => (await (await fetch(`/api/runs/${id}`)).json()).stats !== null, id);
  await page.click(`#runs button[data-open='${id}']`);
  await page.waitForFunction((id) => window.rowpilot.replay.run?.id === id, id);
  await page.waitForSelector("#replay-body:not([hidden])");
  const replayed = await page.evaluate(() => window.rowpilot.app.map.field);
  assert.deepEqual(replayed.noGo, v2.frame.no_go, "the replay draws the zone");
  assert.equal(replayed.cells, v2.summary.cells);
  assertDrawnPlan(replayed, v2.pass_plan, "the replay");
  await redraw();
  const [r, g, b] = await colourAt((await toPage([[centroid(v2.frame.no_go[0])[0], centroid(v2.frame.no_go[0])[1] + ZONE_RADIUS_M / 2]]))[0]);
  assert.ok(r - g > 60 && r - b > 60, `the zone is drawn red in the replay: rgb(${r.toFixed(0)}, ${g.toFixed(0)}, ${b.toFixed(0)})`);
  await shot("field-no-go-replay");
  await page.click("#replay-close");
});
