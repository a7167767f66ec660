// The route check before the start (issue 13, item 1): on a field surveyed as the paper did (the
// first row 0.75 m from the field edge) the 1.75 m wide robot sticks out on the outer passes and
// turns. The console draws the robot's swept contour along the whole route, the misfits red and
// marked, says so next to Start and keeps Start disabled; a boundary margin of 0.3 m makes the
// route fit; "Start anyway" starts it over the misfits with allow_misfit. A real browser (Debian's
// chromium) against a real `rowpilot serve` on a free loopback port, serving the built console
// (npm run build). Screenshots go to test-artifacts/ui/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-route-fit-token";
const SHOTS = join(REPO, "test-artifacts", "ui");
let server, browser, page, base, fieldId;
const auth = { Authorization: `Bearer ${TOKEN}` };
const getJson = async (path) => (await fetch(base + path)).json();
/** Every POST /api/runs body the console sent. */
const starts = [];

/**
 * A field folder as a survey gives it (field.txt, headland1.txt, headland2.txt, path.txt,
 * field.toml; points as in the paper's Fig. 2): a main field `width` × `length` m with
 * `headland` m headlands at its ends, rows at `bearing`° from north, the first surveyed row
 * `offset` m from the field's first long side and the second one working width further.
 */
function writeSurveyedField(dir, { name, lat, lon, bearing, width, length, headland, offset, workingWidth, inset = 2 }) {
  const h = ((90 - bearing) * Math.PI) / 180, u = [Math.cos(h), Math.sin(h)], n = [Math.sin(h), -Math.cos(h)];
  const mLat = 111_320, mLon = 111_320 * Math.cos((lat * Math.PI) / 180);
  const at = (s, t) => [lat + (s * u[1] + t * n[1]) / mLat, lon + (s * u[0] + t * n[0]) / mLon];
  const P = {
    P1: at(-headland, 0), P2: at(-headland, width), P3: at(0, 0), P4: at(0, width),
    P5: at(length, 0), P6: at(length, width), P7: at(length + headland, 0), P8: at(length + headland, width),
    A: at(inset, offset), B: at(length - inset, offset), C: at(inset, offset + workingWidth), D: at(length - inset, offset + workingWidth),
  };
  const file = (title, labels) => `# ${name}: ${title} (lat lon, WGS84)\n` +
    labels.map((l) => `${P[l][0].toFixed(10)} ${P[l][1].toFixed(10)}  # ${l}`).join("\n") + "\n";
  const folder = join(dir, name);
  mkdirSync(folder, { recursive: true });
  writeFileSync(join(folder, "field.txt"), file("main field area", ["P3", "P4", "P6", "P5"]));
  writeFileSync(join(folder, "headland1.txt"), file("headland 1", ["P1", "P2", "P4", "P3"]));
  writeFileSync(join(folder, "headland2.txt"), file("headland 2", ["P5", "P6", "P8", "P7"]));
  writeFileSync(join(folder, "path.txt"), file("surveyed rows", ["A", "B", "C", "D"]));
  writeFileSync(join(folder, "field.toml"),
    `name = "${name}"\nrow_spacing_m = 0.5\nworking_width_m = ${workingWidth}\nspeed_mps = 0.3\nfirst_turn = "right"\n`);
}

const shot = (name) => page.screenshot({ path: join(SHOTS, `${name}.png`) });
/** What the map's route layer drew last (the canvas's data-route-* attributes). */
const drawn = () => page.$eval("#map", (c) => ({ fit: Number(c.dataset.routeFit), misfit: Number(c.dataset.routeMisfit), markers: Number(c.dataset.routeMarkers) }));
const redraw = () => page.evaluate(() => new Promise((r) => { window.rowpilot.app.map.changed(); requestAnimationFrame(() => requestAnimationFrame(r)); }));
/** The canvas colour at field-frame point p (the map's transform), averaged over a 5 px square. */
const colourAt = (p) => page.evaluate(([x, y]) => {
  const map = window.rowpilot.app.map, [sx, sy] = map.toScreen(x, y);
  const d = map.canvas.getContext("2d").getImageData(Math.round(sx) - 2, Math.round(sy) - 2, 5, 5).data;
  const sum = [0, 0, 0];
  for (let i = 0; i < d.length; i += 4) for (let k = 0; k < 3; k++) sum[k] += d[i + k];
  return sum.map((v) => v / (d.length / 4));
}, p);
const centroid = (ring) => [ring.reduce((s, q) => s + q[0], 0) / ring.length, ring.reduce((s, q) => s + q[1], 0) / ring.length];
const routeLine = () => page.textContent("#route-line");
const waitLine = (re) => page.waitForFunction((src) => new RegExp(src).test(document.getElementById("route-line").textContent), re.source);

before(async () => {
  mkdirSync(SHOTS, { recursive: true });
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-route-"));
  // 8 passes on a 12 m × 40 m main field with 18 m headlands, the outer ones 0.75 m from the edge.
  writeSurveyedField(join(dir, "fields"), { name: "randkavel", lat: 51.98, lon: 5.66, bearing: 17, width: 12, length: 40,
    headland: 18, offset: 0.75, workingWidth: 1.5 });
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN,
    "--fields", join(dir, "fields"), "--field", "randkavel", "--surveys", join(dir, "surveys"), "--viewer-port", "0"]));
  fieldId = (await getJson("/api/fields"))[0].id;
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  page.on("request", (r) => { if (r.method() === "POST" && new URL(r.url()).pathname === "/api/runs") starts.push(r.postDataJSON()); });
  await openConsole(page, base, TOKEN);
  await page.waitForFunction(() => window.rowpilot.app.field != null);
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("the route that does not fit is drawn red where it leaves the field, named next to Start, and Start is disabled", async () => {
  await waitLine(/^route: does not fit: /);
  const check = await getJson(`/api/fields/${fieldId}/route?speed_mps=0.3`);
  assert.equal(check.fits, false);
  const misfits = check.stretches.filter((s) => !s.fits);
  assert.equal(misfits[0].label, "pass 1", "the first pass, 0.75 m from the edge, does not fit");
  assert.equal(await routeLine(), check.line, "the panel shows the server's route line");
  assert.match(await routeLine(), /^route: does not fit: pass 1 sticks out 0\.\d\d m at \(/);
  assert.equal(await page.getAttribute("#route-line", "class"), "route-line bad");
  const ink = (await page.$eval("#route-line", (e) => getComputedStyle(e).color)).match(/\d+/g).map(Number);
  assert.ok(ink[0] > 120 && ink[1] < 60 && ink[2] < 60, `the line is red: rgb(${ink.join(", ")})`);
  // Every misfit listed with its shortfall (the widened contour's), in driving order.
  const listed = await page.$$eval("#route-misfits li", (lis) => lis.map((li) => li.textContent));
  assert.deepEqual(listed, misfits.map((s) => `${s.label}: ${(-s.clearance_m).toFixed(2)} m out`));
  assert.match(listed[0], /^pass 1: 0\.\d\d m out$/);
  // The map: every stretch's swept outline, the misfits red, a marker at each misfit's worst point.
  await redraw();
  assert.deepEqual(await drawn(), { fit: check.stretches.length - misfits.length, misfit: misfits.length, markers: misfits.length });
  assert.ok(misfits.length >= 2 && check.stretches.length === 2 * check.pass_count - 1, `${misfits.length} misfits of ${check.stretches.length} stretches`);
  // Inside pass 1's outline, half way from its middle to where it sticks out: red.
  const pass1 = misfits[0], mid = centroid(pass1.outline);
  const inside = [(mid[0] + pass1.at[0]) / 2, (mid[1] + pass1.at[1]) / 2];
  const pass4 = check.stretches.find((s) => s.label === "pass 4");
  assert.ok(pass4.fits);
  await page.evaluate(([x, y]) => { const m = window.rowpilot.app.map; m.follow = false; m.view.cx = x; m.view.cy = y; m.view.scale = 40; }, inside);
  await redraw();
  const [r, g, b] = await colourAt(inside);
  assert.ok(r - g > 50 && r - b > 50, `pass 1's swept contour is drawn red: rgb(${r.toFixed(0)}, ${g.toFixed(0)}, ${b.toFixed(0)})`);
  const [r4, g4] = await colourAt(centroid(pass4.outline).map((v, k) => v + 0.3 * (k === 0 ? 1 : 0)));
  assert.ok(g4 >= r4, `pass 4's, which fits, is not: rgb(${r4.toFixed(0)}, ${g4.toFixed(0)}, …)`);
  // The layer toggles with the map's "route contour" box.
  await page.uncheck("#show-route");
  await redraw();
  assert.deepEqual(await drawn(), { fit: 0, misfit: 0, markers: 0 });
  await page.check("#show-route");
  await redraw();
  assert.equal((await drawn()).misfit, misfits.length);
  // Start waits for a route that fits, or for the operator to override.
  assert.ok(await page.isDisabled("#start"), "Start is disabled over a route that does not fit");
  assert.ok(await page.isVisible("#route-override-box"));
  assert.equal(await page.isChecked("#route-override"), false);
  await page.click("#fit");
  await redraw();
  await shot("route-misfit");

  // A panel that has not caught up (Start forced on): the server refuses the route, and the
  // console shows its words where it shows other start errors.
  await page.evaluate(() => { document.getElementById("start").disabled = false; });
  await page.click("#start");
  await page.waitForFunction(() => /^route does not fit: pass 1 sticks out/.test(document.getElementById("message").textContent));
  assert.equal(starts.at(-1).allow_misfit, false);
  assert.deepEqual(await getJson("/api/runs"), [], "no run was started");
  // The panel checks the route again (which disables Start), and the refusal stays shown.
  await page.waitForFunction(() => document.getElementById("start").disabled, null, { timeout: 5000 });
  assert.match(await page.textContent("#message"), /^route does not fit: pass 1 sticks out/);
});

test("a boundary margin of 0.3 m makes the route fit and enables Start", async () => {
  await page.fill("#margin", "0.3");
  await waitLine(/^route: fits, smallest clearance 0\.\d\d m at /);
  const check = await getJson(`/api/fields/${fieldId}/route?speed_mps=0.3&boundary_margin_m=0.3`);
  assert.equal(check.fits, true);
  assert.equal(await routeLine(), check.line);
  assert.equal(await page.getAttribute("#route-line", "class"), "route-line good");
  assert.ok(await page.isHidden("#route-misfits"), "no misfits listed");
  assert.ok(await page.isHidden("#route-override-box"), "nothing to override");
  assert.ok(await page.isEnabled("#start"));
  assert.equal(await page.textContent("#message"), "", "the refusal of the route before is gone");
  await redraw();
  assert.deepEqual(await drawn(), { fit: check.stretches.length, misfit: 0, markers: 0 });
  await shot("route-fits");
});

test("\"Start anyway\" starts the run over the misfit route with allow_misfit; after it the route is checked again", async () => {
  await page.fill("#margin", "");
  await waitLine(/^route: does not fit: pass 1 /);
  assert.ok(await page.isDisabled("#start"));
  await page.check("#route-override");
  assert.ok(await page.isEnabled("#start"), "ticking Start anyway enables Start");
  await page.click("#start");
  await page.waitForFunction(() => /^run \d+ started$/.test(document.getElementById("message").textContent));
  const body = starts.at(-1);
  assert.equal(body.allow_misfit, true, "the POST carries allow_misfit");
  assert.equal(body.field_id, fieldId);
  assert.equal("boundary_margin_m" in body, false, "the field's margin (0)");
  const [run] = await getJson("/api/runs");
  const detail = await getJson(`/api/runs/${run.id}`);
  assert.equal(detail.settings.allow_misfit, true);
  assert.match(detail.settings.route_misfit, /^pass 1 sticks out/);
  // While the run is on, no route is drawn before a start.
  await page.waitForFunction(() => document.getElementById("route-line").textContent === "");
  await redraw();
  assert.deepEqual(await drawn(), { fit: 0, misfit: 0, markers: 0 });
  if ((await getJson(`/api/runs/${run.id}`)).status !== "stopped") {
    await fetch(`${base}/api/runs/${run.id}/stop`, { method: "POST", headers: auth });
  }
  await page.waitForFunction(() => window.rowpilot.app.frame?.run_id == null);
  // The run over: the route is checked again, and the override asked for again.
  await waitLine(/^route: does not fit: pass 1 /);
  assert.equal(await page.isChecked("#route-override"), false);
  assert.ok(await page.isDisabled("#start"));
});
