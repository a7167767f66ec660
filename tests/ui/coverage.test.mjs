// The worked area in a real browser against a real `rowpilot serve`: live, the header's figure
// and the map's coverage layer grow as the hoe works; stopped half-way, the field's coverage
// shows what is left with no strip marked missed ahead of the robot; in replay, the run's
// worked area, its figures and its farm-software exports. Screenshots go to test-artifacts/ui/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, sleep, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-coverage-token";
const SHOTS = join(REPO, "test-artifacts", "ui");
let server, browser, page, base;
const shot = (name) => page.screenshot({ path: join(SHOTS, `${name}.png`) });
const worked = () => page.evaluate(() => Number(/worked ([\d.]+) %/.exec(document.getElementById("worked").textContent)?.[1] ?? NaN));

before(async () => {
  mkdirSync(SHOTS, { recursive: true });
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-cov-"));
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN, "--fields", join(REPO, "fields"),
    "--surveys", join(dir, "surveys"), "--viewer-port", "0"]));
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  page.on("dialog", (d) => void d.accept());
  await openConsole(page, base, TOKEN);
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("the worked area grows live on the map and in the header, and replays with its exports", async () => {
  await page.selectOption("#field", { label: "wageningen-2008" });
  await page.waitForFunction(() => document.getElementById("field-coverage").textContent === "field not worked yet");
  await page.selectOption("#turn", "right");
  await page.fill("#speed", "1.0");
  await page.waitForFunction(() => document.getElementById("route-line").className.includes("good"));
  await page.click("#start");
  await page.waitForFunction(() => /^run 1, pass 1/.test(document.getElementById("run").textContent));
  // The hoe goes down at the field edge and works: the header's figure and the layer grow.
  await page.waitForFunction(() => !document.getElementById("worked").hidden && /worked [1-9]/.test(document.getElementById("worked").textContent), null, { timeout: 30000 });
  const first = await worked();
  await page.waitForFunction(() => Number(document.getElementById("map").dataset.coverageWorked) >= 1);
  await sleep(7000);
  const later = await worked();
  assert.ok(later > first + 1, `worked ${first} % then ${later} % 7 s later at 1 m/s`);
  const live = await page.evaluate(() => window.rowpilot.app.map.coverage);
  assert.ok(live.worked.length >= 1 && live.worked[0][0].length >= 4, "the worked polygon is drawn in the map's frame");
  // Nothing ahead of the robot is marked missed: at most the strip behind the pass's start
  // where the hoe was still going down (the run begins with it raised).
  const start = await page.evaluate(() => window.rowpilot.app.map.field.passes[0].start);
  const far = Math.max(0, ...live.gaps.flat(2).map(([x, y]) => Math.hypot(x - start[0], y - start[1])));
  assert.ok(live.gaps.length <= 1 && far < 6, `gaps drawn live: ${live.gaps.length}, up to ${far.toFixed(1)} m from the start`);
  await shot("coverage-live");
  await page.click("#stop");
  await page.waitForFunction(() => document.getElementById("run").textContent === "no run");
  // The field over its runs: what the stopped run worked, and nothing missed ahead of it.
  await page.waitForFunction(() => /^field worked [\d.]+ % over 1 run · [01] missed strips?/.test(document.getElementById("field-coverage").textContent), null, { timeout: 10000 });
  const field = await (await fetch(`${base}/api/fields/${await page.$eval("#field", (s) => s.value)}/coverage`)).json();
  assert.deepEqual(field.run_ids, [1]);
  assert.ok(field.fraction > 0.02 && field.fraction < 0.2, `field fraction ${field.fraction}`);
  await shot("coverage-field");
  // "Finish this field": the six passes are left (the first not worked to 98 %).
  await page.waitForSelector("#finish:not([hidden])");
  assert.equal(await page.textContent("#finish"), "finish this field (6 passes left)");

  await page.click("nav.tabs button[data-tab=replay]");
  await page.waitForSelector("#runs button[data-open='1']");
  await page.click("#runs button[data-open='1']");
  await page.waitForFunction(() => /^worked [\d.]+ % of the planned passes/.test(document.getElementById("replay-coverage").textContent));
  const line = await page.textContent("#replay-coverage");
  assert.match(line, /by the simulator's truth [\d.]+ %/);
  const run = await (await fetch(`${base}/api/runs/1/coverage`)).json();
  assert.ok(line.startsWith(`worked ${(100 * run.fraction).toFixed(1)} %`), line);
  assert.ok(await page.evaluate(() => Number(document.getElementById("map").dataset.coverageWorked)) >= 1);
  for (const [id, type] of [["export-worked-geojson", "application/json"], ["export-worked-shp", "application/zip"], ["export-isoxml", "application/zip"]]) {
    const r = await fetch(base + await page.getAttribute(`#${id}`, "href"));
    assert.equal(r.status, 200, id);
    assert.equal(r.headers.get("content-type"), type, id);
    assert.ok((await r.arrayBuffer()).byteLength > 100, id);
  }
  // The layer can be hidden.
  await page.uncheck("#show-coverage");
  await page.waitForFunction(() => document.getElementById("map").dataset.coverageWorked === "0");
  await page.check("#show-coverage");
  await shot("coverage-replay");
});
