// The operator console in a real browser (Debian's chromium, driven by playwright-core) against
// a real `rowpilot serve` on free loopback ports, with its 3D view. The tests run in order and
// build on each other: survey → import → run → replay. Screenshots go to test-artifacts/ui/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync } from "node:fs";
import { createServer as createHttpServer } from "node:http";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, sleep, freePort, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-test-token";
const SHOTS = join(REPO, "test-artifacts", "ui");
let server, browser, page, base;

// The example field's surveyed positions (fields/wageningen-2008), as an operator would drive
// to them: P1–P8 the headland and main-field corners, A–D the two rows.
const POINTS = {
  P1: [51.987345224, 5.6609235337], P2: [51.9873150969, 5.6610834441], P3: [51.9874999113, 5.6609999986],
  P4: [51.9874696974, 5.6611603088], P5: [51.9878867333, 5.6611918287], P6: [51.987856559, 5.6613515081],
  P7: [51.988041352, 5.6612681191], P8: [51.9880111833, 5.6614279828],
  A: [51.9875120276, 5.6610363306], B: [51.9878642691, 5.6612106802], C: [51.9875079086, 5.6610570833], D: [51.9878604887, 5.6612318258],
};

const api = async (path, init = {}) => {
  const r = await fetch(base + path, { ...init, headers: { Authorization: `Bearer ${TOKEN}`, "Content-Type": "application/json", ...(init.headers ?? {}) } });
  return r.headers.get("content-type")?.includes("json") ? r.json() : r;
};
const frame = () => page.evaluate(() => window.rowpilot.app.frame);
const shot = (name) => page.screenshot({ path: join(SHOTS, `${name}.png`) });

before(async () => {
  mkdirSync(SHOTS, { recursive: true });
  const viewerPort = await freePort();
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-"));
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN, "--fields", join(REPO, "fields"),
    "--surveys", join(dir, "surveys"), "--viewer-port", String(viewerPort)]));
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  page.on("dialog", (d) => void d.accept());
  await openConsole(page, base, TOKEN);
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("the console shows the field, the lamps and Table 1 live", async () => {
  await page.waitForFunction(() => document.querySelectorAll("#behaviours tbody tr").length === 12);
  assert.equal(await page.textContent("#field option"), "wageningen-2008");
  assert.equal(await page.textContent("#mode"), "manual");
  assert.equal(await page.locator("#lamps span").count(), 5);
  assert.equal(await page.locator("#lamps span.on[data-lamp=manual]").count(), 1);
  // The cursor readout in field and WGS84 coordinates (once the field's frame has come).
  await page.waitForFunction(() => window.rowpilot.app.map.frame != null);
  await page.mouse.move(500, 450);
  assert.match(await page.textContent("#cursor"), /field x -?\d+\.\d\d m, y -?\d+\.\d\d m · WGS84 51\.98\d+°, 5\.66\d+°/);
  await shot("console");
});

test("an optional tile layer loads the web-mercator tiles under the field", async () => {
  // A local XYZ tile server (there is no internet here): one green pixel per tile.
  const png = Buffer.from("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg==", "base64");
  const requested = [];
  const tiles = createHttpServer((req, res) => {
    requested.push(req.url);
    res.writeHead(200, { "Content-Type": "image/png", "Access-Control-Allow-Origin": "*" });
    res.end(png);
  });
  await new Promise((r) => tiles.listen(0, "127.0.0.1", r));
  try {
    await page.click("#fit");
    await page.fill("#tiles", `http://127.0.0.1:${tiles.address().port}/{z}/{x}/{y}.png`);
    await page.dispatchEvent("#tiles", "change");
    // Wait until the requests for the view have all come in (the count stops growing).
    for (let i = 0, last = -1; i < 50 && (requested.length < 2 || requested.length !== last); i++) {
      last = requested.length;
      await sleep(300);
    }
    assert.ok(requested.length >= 2, `tiles requested: ${requested.length}`);
    const [z, x, y] = requested[0].match(/^\/(\d+)\/(\d+)\/(\d+)\.png$/).slice(1).map(Number);
    // The field (51.9877° N, 5.6612° E) is tens of metres long: zoom 17–20, and the tiles
    // requested are those around it.
    assert.ok(z >= 17 && z <= 20, `zoom ${z}`);
    const n = 2 ** z, lat = (51.9877 * Math.PI) / 180;
    const fx = ((5.6612 + 180) / 360) * n, fy = ((1 - Math.log(Math.tan(lat) + 1 / Math.cos(lat)) / Math.PI) / 2) * n;
    const all = requested.map((u) => u.match(/^\/(\d+)\/(\d+)\/(\d+)\.png$/).slice(1).map(Number)).filter((t) => t[0] === z);
    assert.ok(all.some(([, tx, ty]) => tx === Math.floor(fx) && ty === Math.floor(fy)), `the field's tile ${Math.floor(fx)}/${Math.floor(fy)} among ${JSON.stringify(all)}`);
    assert.ok(Math.abs(x - fx) < 4 && Math.abs(y - fy) < 4);
  } finally {
    await page.fill("#tiles", "");
    await page.dispatchEvent("#tiles", "change");
    tiles.close();
  }
});

test("survey wizard: drive, capture P1–P8 and A–D, fix a wrong point, save the field", async () => {
  await page.click("nav.tabs button[data-tab=survey]");
  await page.fill("#survey-name", "ui-survey");
  await page.fill("#survey-width", "1.5");
  await page.selectOption("#survey-turn", "right");
  await page.click("#survey-new button[type=submit]");
  await page.waitForFunction(() => document.getElementById("target").textContent.includes("P1"));
  assert.equal(await page.locator("#diagram g.target[data-label=P1]").count(), 1);

  // Manual driving: the keyboard, then the on-screen joystick, both move the robot.
  const p0 = (await frame()).true_pose;
  await page.keyboard.down("ArrowUp"); await sleep(1500); await page.keyboard.up("ArrowUp");
  await sleep(300);
  const p1 = (await frame()).true_pose;
  const keyed = Math.hypot(p1.x - p0.x, p1.y - p0.y);
  assert.ok(keyed > 0.3, `the arrow key drove the robot ${keyed.toFixed(2)} m`);
  const pad = await page.locator("#joypad").boundingBox();
  await page.selectOption("#steering", "parallel");
  await page.mouse.move(pad.x + pad.width / 2, pad.y + pad.height / 2);
  await page.mouse.down();
  await page.mouse.move(pad.x + pad.width / 2, pad.y + 4, { steps: 4 });
  await sleep(1500);
  await page.mouse.up();
  await sleep(300);
  const p2 = (await frame()).true_pose;
  const sticked = Math.hypot(p2.x - p1.x, p2.y - p1.y);
  assert.ok(sticked > 0.3, `the joystick drove the robot ${sticked.toFixed(2)} m`);
  await sleep(600);
  assert.ok(Math.abs((await frame()).speed_mps) < 0.05, "the robot stops when the stick is let go");

  await page.click("details.sim summary");
  await page.fill("#samples", "5");
  const placeAt = async ([lat, lon]) => {
    await page.fill("#place-lat", String(lat));
    await page.fill("#place-lon", String(lon));
    await page.click("#place");
    await page.waitForFunction(([la, lo]) => {
      const p = window.rowpilot.app.frame?.pose;
      return p && Math.abs(p.lat - la) < 5e-5 && Math.abs(p.lon - lo) < 5e-5;
    }, [lat, lon]);
    await sleep(200);
  };
  const capture = async (label) => {
    assert.equal(await page.textContent("#capture"), (await page.locator(`#points tr[data-label=${label}]`).count()) ? `capture ${label} again` : `capture ${label}`);
    await page.click("#capture");
    await page.waitForFunction((l) => document.getElementById("capturing").textContent.startsWith(`${l}: rtk_fixed, 5 samples`), label);
  };
  // P3 first at a wrong place (2 m off), to fix it later.
  for (const label of Object.keys(POINTS)) {
    const [lat, lon] = POINTS[label];
    await placeAt(label === "P3" ? [lat + 2e-5, lon] : [lat, lon]);
    await capture(label);
  }
  await page.waitForFunction(() => document.getElementById("survey-missing").textContent === "complete");
  await shot("survey-wrong-point");
  // Fix P3: choose it, drive there, capture it again.
  await page.click("#points button[data-redo=P3]");
  assert.equal(await page.textContent("#capture"), "capture P3 again");
  await placeAt(POINTS.P3);
  await capture("P3");
  const survey = await api("/api/surveys/ui-survey");
  for (const [label, [lat, lon]] of Object.entries(POINTS)) {
    const p = survey.points[label];
    const err = Math.hypot((p.lat - lat) * 111_200, (p.lon - lon) * 68_500);
    assert.ok(err < 0.05, `${label} captured ${(err * 100).toFixed(1)} cm from where the robot was`);
    assert.equal(p.fix, "rtk_fixed");
    assert.equal(p.samples, 5);
  }
  // The polygons formed on the map from the captured points.
  assert.equal(await page.evaluate(() => Object.keys(window.rowpilot.app.map.survey.points).length), 12);
  await shot("survey-complete");

  await page.click("#survey-save");
  await page.waitForFunction(() => /field ui-survey saved \(id \d+, 6 passes\)/.test(document.getElementById("message").textContent));
  const fields = await api("/api/fields");
  assert.ok(fields.some((f) => f.name === "ui-survey"), "the surveyed field is stored");
  await page.waitForFunction(() => [...document.querySelectorAll("#field option")].some((o) => o.textContent === "ui-survey"));
});

test("field import by drag and drop shows the server's validation message next to the file", async () => {
  await page.click("nav.tabs button[data-tab=import]");
  const drop = async (name, text) => {
    const dt = await page.evaluateHandle(([n, t]) => {
      const d = new DataTransfer();
      d.items.add(new File([t], n, { type: "application/octet-stream" }));
      return d;
    }, [name, text]);
    await page.dispatchEvent("#dropzone", "drop", { dataTransfer: dt });
  };
  await drop("broken.geojson", '{"type": "FeatureCollection", "features": [');
  await page.waitForSelector("#import-log li.bad");
  const bad = await page.textContent("#import-log li.bad");
  assert.match(bad, /broken\.geojson/);
  assert.match(bad, /broken\.geojson.*(JSON|line)/s, "the server's message names the file and the problem");
  // A field by a name already stored is refused (409), and imported under another name.
  const detail = (await api("/api/fields/1")).geojson;
  await drop("same.geojson", JSON.stringify(detail));
  await page.waitForFunction(() => document.querySelector("#import-log li")?.textContent.includes("exists already"));
  assert.match(await page.textContent("#import-log li"), /same\.geojson a field named 'wageningen-2008' exists already \(id 1\)/);
  await page.fill("#import-name", "imported");
  await drop("same.geojson", JSON.stringify(detail));
  await page.waitForSelector("#import-log li.ok");
  assert.match(await page.textContent("#import-log li.ok"), /same\.geojson imported as field imported \(id \d+, 6 passes\)/);
  await page.fill("#import-name", "");
  await shot("import");
});

test("a run from the console: first turn drawn before the start, the robot moves, the e-stop button stops it", async () => {
  await page.click("nav.tabs button[data-tab=mission]");
  await page.selectOption("#field", { label: "wageningen-2008" });
  await page.selectOption("#turn", "right");
  await page.waitForFunction(() => document.getElementById("preview").textContent.startsWith("first turn: right, 6 passes"));
  const preview = await page.evaluate(() => window.rowpilot.app.map.preview);
  // The turn the robot will drive (the auto generator's choice: the spin turn, which alone fits
  // beside the edge pass), as the server plans it.
  const id = await page.$eval("#field", (s) => s.value);
  const planned = await (await fetch(`${base}/api/fields/${id}/first-turn?first_turn=right`)).json();
  assert.ok(planned.turn.path.length >= 4);
  assert.deepEqual(preview.path, planned.turn.path, "the drawn first turn is the server's");
  assert.deepEqual(Object.keys(preview.points).sort(), ["a", "b", "c", "d", "e", "f"]);
  await shot("mission-before-start");
  await page.selectOption("#turn", "left");
  await page.waitForFunction(() => document.getElementById("preview").className === "warn");
  await page.selectOption("#turn", "right");
  await page.waitForFunction(() => document.getElementById("preview").className === "");

  await page.fill("#speed", "1.0");
  await page.click("#start");
  await page.waitForFunction(() => document.getElementById("run").textContent.startsWith("run 1, pass 1"));
  await page.waitForFunction(() => document.getElementById("mode").textContent === "autonomous");
  assert.match(await page.textContent("#behaviours tbody tr.active"), /FollowPath/);
  // It stands before the field's edge while the hoe goes down (4 s), then drives.
  const standing = await page.evaluate(() => ({ ...window.rowpilot.app.map.robot }));
  await page.waitForFunction(() => (window.rowpilot.app.frame.hitch?.height_m ?? 1) < 0.07, null, { timeout: 10000 });
  const lowered = await page.evaluate(() => ({ ...window.rowpilot.app.map.robot }));
  assert.ok(Math.hypot(lowered.x - standing.x, lowered.y - standing.y) < 0.1, "it stood while the hoe went down");
  await page.waitForFunction(() => window.rowpilot.app.frame.speed_mps > 0.9, null, { timeout: 10000 });
  // The robot moves on the map (its drawn position, in the map's frame).
  const a = await page.evaluate(() => ({ ...window.rowpilot.app.map.robot }));
  await sleep(2500);
  const b = await page.evaluate(() => ({ ...window.rowpilot.app.map.robot }));
  const moved = Math.hypot(b.x - a.x, b.y - a.y);
  assert.ok(moved > 1.0, `the robot moved ${moved.toFixed(2)} m on the map in 2.5 s at 1 m/s`);
  assert.ok(await page.evaluate(() => window.rowpilot.app.map.track.length) > 5, "its track is drawn");
  // The error plots scroll with the run and hold errors of a few centimetres.
  await page.waitForFunction(() => window.rowpilot.series.t.length >= 10);
  const lateral = await page.evaluate(() => window.rowpilot.series.lat);
  assert.ok(lateral.every((e) => Math.abs(e) < 0.1), "lateral errors of a few cm on the first pass");
  await sleep(3000);
  await shot("mission-running");

  await page.click("#estop");
  await page.waitForFunction(() => document.getElementById("estop").dataset.active === "true");
  await page.waitForFunction(() => Math.abs(window.rowpilot.app.frame.speed_mps) < 0.005, null, { timeout: 5000 });
  const state = await (await fetch(`${base}/api/state`)).json();
  assert.equal(state.speed_setpoint_mps, 0);
  assert.ok(Math.abs(state.speed_mps) < 0.005, `telemetry speed ${state.speed_mps}`);
  const estop = await (await fetch(`${base}/api/estop`)).json();
  assert.match(estop.sources.console, /emergency stop pressed over HTTP at 127\.0\.0\.1/);
  await page.waitForSelector("#lamps span.on[data-lamp=emergency]");
  await page.waitForSelector("#run-state:not([hidden])");
  assert.match(await page.textContent("#run-state"), /^Paused: emergency stop \(console\).*Reset the emergency stop, then resume/);
  await shot("mission-estop");
  // Space stops it too (it already is): the state stays engaged; then a deliberate reset.
  await page.keyboard.press("Space");
  await page.click("#reset");
  await page.waitForFunction(() => document.getElementById("estop").dataset.active === "false");
  // A reset allows a restart and does not restart: the run stays paused until resumed.
  await sleep(1500);
  const still = await page.evaluate(() => window.rowpilot.app.frame);
  assert.equal(still.run_status, "paused");
  assert.equal(still.speed_setpoint_mps, 0);
  assert.match(await page.textContent("#run-state"), /Resume when it is safe\./);
  assert.ok(await page.evaluate(() => document.getElementById("resume").classList.contains("due")));
  await page.click("#resume");
  await page.waitForFunction(() => window.rowpilot.app.frame.run_status === "running" && window.rowpilot.app.frame.speed_setpoint_mps > 0);
  assert.ok(await page.evaluate(() => document.getElementById("run-state").hidden));
  await page.click("#stop");
  await page.waitForFunction(() => document.getElementById("run").textContent === "no run");
  // A run stopped with passes left may be taken up where its work stopped.
  await page.waitForSelector("#interrupted:not([hidden])");
  assert.match(await page.textContent("#interrupted-text"), /^Run 1 stopped by the operator\.$/);
  assert.equal(await page.textContent("#resume-interrupted"), "resume run 1");
});

test("a stored run replays with the scrubber, its statistics and exports; the 3D view follows", async () => {
  await page.click("nav.tabs button[data-tab=replay]");
  await page.waitForSelector("#runs button[data-open='1']");
  await page.waitForFunction(async () => (await (await fetch("/api/runs/1")).json()).stats !== null);
  await page.click("#runs button[data-open='1']");
  await page.waitForSelector("#replay-body:not([hidden])");
  assert.match(await page.textContent("#replay-title"), /run 1: stopped/);
  // The statistics are drawn when the run's detail has come: wait for them, not for the body.
  await page.waitForFunction(() => document.getElementById("replay-stats").textContent !== "");
  assert.match(await page.textContent("#replay-stats"), /of 6 passes completed/);
  const [t0, t1] = await page.evaluate(() => [Number(document.getElementById("scrub").min), Number(document.getElementById("scrub").max)]);
  assert.ok(t1 - t0 > 5, `the run lasted ${t1 - t0} s`);
  const tm = (t0 + t1) / 2;
  await page.locator("#scrub").fill(String(tm));
  await page.waitForFunction((t) => Math.abs(window.rowpilot.replay.t - t) < 0.2, tm);
  // The map's robot is at the stored sample at the cursor.
  await page.waitForFunction(() => window.rowpilot.replay.detail !== null);
  const at = await page.evaluate(() => {
    const r = window.rowpilot.replay, s = r.sampleAt(r.t), m = window.rowpilot.app.map.robot;
    return { dx: m.x - s.x, dy: m.y - s.y };
  });
  assert.ok(Math.hypot(at.dx, at.dy) < 1e-9);
  const rows = await page.$$eval("#replay-behaviours tbody tr", (trs) => trs.map((tr) => tr.textContent));
  assert.equal(rows.length, 12);
  assert.ok(rows.some((r) => /^FollowPath ◀10$/.test(r)), `FollowPath released and transmitting: ${rows.join(" | ")}`);
  await shot("replay");
  // Play advances the cursor.
  await page.locator("#scrub").fill(String(t0));
  await page.click("#play");
  await sleep(1000);
  await page.click("#play");
  const played = await page.evaluate(() => window.rowpilot.replay.t);
  assert.ok(played > t0 + 2, `5× replay moved ${(played - t0).toFixed(1)} s in 1 s`);
  for (const fmt of ["geojson", "csv", "mcap"]) {
    const href = await page.getAttribute(`#export-${fmt}`, "href");
    const r = await fetch(base + href);
    assert.equal(r.status, 200, `${fmt} export`);
    assert.ok((await r.arrayBuffer()).byteLength > 100);
  }
  // The 3D view: one click away, embedded, and showing the replayed run.
  await page.click("#view-3d");
  await page.waitForFunction(() => document.getElementById("viewer").src.startsWith("http"));
  const viewer = await api("/api/viewer");
  assert.equal(viewer.enabled, true);
  assert.equal(viewer.replay_run_id, 1);
  await sleep(2000);
  await shot("replay-3d");
  await page.click("#view-map");
});

test("a row-mapping run draws the mapped rows live, and its replay the row map", async () => {
  await page.click("nav.tabs button[data-tab=mission]");
  await page.selectOption("#field", { label: "wageningen-2008" });
  await page.selectOption("#mission", "map-rows");
  await page.fill("#speed", "1.0");
  await page.click("#start");
  await page.waitForFunction(() => /^run 2, pass 1/.test(document.getElementById("run").textContent));
  // FollowRow maps the rows while FollowPath drives (Table 1: released, suppressed).
  await page.waitForFunction(() => window.rowpilot.app.map.mappedPoints.length > 60, null, { timeout: 30000 });
  const follow = await page.$$eval("#behaviours tbody tr", (trs) => trs.map((tr) => tr.textContent).find((t) => t.startsWith("FollowRow")));
  assert.equal(follow, "FollowRow11");
  await sleep(4000);
  await shot("mapping-live");
  await page.click("#stop");
  await page.waitForFunction(() => document.getElementById("run").textContent === "no run");
  await page.click("nav.tabs button[data-tab=replay]");
  await page.waitForSelector("#runs button[data-open='2']");
  await page.waitForFunction(async () => (await (await fetch("/api/runs/2")).json()).stats !== null);
  await page.click("#runs button[data-open='2']");
  await page.waitForFunction(() => window.rowpilot.replay.run?.id === 2 && window.rowpilot.app.map.mappedRows.length === 1);
  const line = await page.evaluate(() => window.rowpilot.app.map.mappedRows[0]);
  assert.ok(line.length > 20, `the row map has ${line.length} vertices`);
  const steps = line.slice(1).map((p, i) => Math.hypot(p[0] - line[i][0], p[1] - line[i][1]));
  assert.ok(steps.every((d) => Math.abs(d - 0.1) < 0.02), "a vertex every 10 cm");
  await page.locator("#scrub").fill(await page.evaluate(() => document.getElementById("scrub").max));
  await sleep(300);
  await shot("mapping-replay");
  await page.click("#replay-close");
});
