// Resume after a killed server, in a real browser: a run is started over the API, the server is
// killed with SIGKILL mid-pass and started again on the same store; the console's mission panel
// says the run was interrupted, one click resumes it, the robot holds while the hoe goes down
// and works on from where it stopped; the run completes with no strip missed over 5 cm.
// Screenshots go to test-artifacts/ui/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, sleep, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-resume-token";
const SHOTS = join(REPO, "test-artifacts", "ui");
let server, browser, page, base, dir;
const shot = (name) => page.screenshot({ path: join(SHOTS, `${name}.png`) });
const args = () => ["--db", join(dir, "r.sqlite"), "--token", TOKEN, "--fields", join(REPO, "fields"),
  "--surveys", join(dir, "surveys"), "--viewer-port", "0"];
const auth = { Authorization: `Bearer ${TOKEN}`, "Content-Type": "application/json" };

before(async () => {
  mkdirSync(SHOTS, { recursive: true });
  dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-resume-"));
  ({ server, base } = await serve(args()));
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  page.on("dialog", (d) => void d.accept());
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("a run killed with the server resumes with one click where it stopped", async () => {
  const fields = await (await fetch(`${base}/api/fields`)).json();
  const field = fields.find((f) => f.name === "wageningen-2008");
  const r = await fetch(`${base}/api/runs`, { method: "POST", headers: auth,
    body: JSON.stringify({ field_id: field.id, passes: 1, speed_mps: 1.0, first_turn: "right" }) });
  const created = await r.text();
  assert.equal(r.status, 201, created);
  const { id } = JSON.parse(created);
  for (let i = 0; i < 200; i++) { // heartbeats while it drives, until some 15 m are worked
    await fetch(`${base}/api/heartbeat`, { method: "POST", headers: auth });
    if (((await (await fetch(`${base}/api/state`)).json()).t ?? 0) > 20) break;
    await sleep(200);
  }
  server.kill("SIGKILL");
  await new Promise((done) => server.once("exit", done));
  ({ server, base } = await serve(args()));
  const stored = await (await fetch(`${base}/api/runs/${id}`)).json();
  assert.equal(stored.status, "interrupted");

  await openConsole(page, base, TOKEN);
  await page.selectOption("#field", { label: "wageningen-2008" });
  await page.waitForSelector("#interrupted:not([hidden])");
  assert.match(await page.textContent("#interrupted-text"), new RegExp(`^Run ${id} interrupted: the server stopped before the run ended\\.$`));
  await shot("resume-interrupted");
  await page.click("#resume-interrupted");
  await page.waitForFunction((id) => new RegExp(`^run ${id}, pass 1`).test(document.getElementById("run").textContent), id);
  await page.waitForFunction(() => document.getElementById("mode").textContent === "autonomous");
  assert.ok(await page.evaluate(() => document.getElementById("interrupted").hidden));
  // It holds where it stopped while the hoe goes down, then works on.
  await page.waitForFunction(() => window.rowpilot.app.map.robot != null && window.rowpilot.app.frame.pose != null);
  const held = await page.evaluate(() => ({ ...window.rowpilot.app.map.robot }));
  const stopped = (await (await fetch(`${base}/api/runs/${id}/samples?from=0&to=${stored.t_last}`)).json()).at(-1);
  assert.ok(Math.hypot(held.x - stopped.x, held.y - stopped.y) < 0.1, "put back where it stopped");
  await page.waitForFunction(() => (window.rowpilot.app.frame.hitch?.height_m ?? 1) < 0.07, null, { timeout: 10000 });
  const down = await page.evaluate(() => ({ ...window.rowpilot.app.map.robot }));
  assert.ok(Math.hypot(down.x - held.x, down.y - held.y) < 0.1, `it stood while the hoe went down: ${JSON.stringify([held, down])}`);
  await page.waitForFunction(() => window.rowpilot.app.frame.speed_mps > 0.5, null, { timeout: 10000 });
  await sleep(4000);
  await shot("resume-working");
  await page.waitForFunction(() => document.getElementById("run").textContent === "no run", null, { timeout: 90000 });
  // The run's end reaches the store behind its last samples (the one writer): wait for it.
  await page.waitForFunction(async (id) => (await (await fetch(`/api/runs/${id}`)).json()).status === "completed", id, { timeout: 10000 });
  const cov = await (await fetch(`${base}/api/runs/${id}/coverage`)).json();
  assert.ok(cov.fraction >= 0.98, `worked ${cov.fraction}`);
  assert.deepEqual(cov.gaps.features, [], "no strip missed over 5 cm");
  assert.deepEqual(cov.true.gaps.features, []);
  await page.waitForFunction(() => /^field worked [\d.]+ % over 1 run · 0 missed strips/.test(document.getElementById("field-coverage").textContent), null, { timeout: 10000 });
  await shot("resume-completed");
});
