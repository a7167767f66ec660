// The operator console in a real browser (Debian's chromium, driven by playwright-core) against
// a real `rowpilot serve` on a free loopback port.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { mkdtempSync } from "node:fs";
import { createServer } from "node:net";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { chromium } from "playwright-core";

const TOKEN = "ui-test-token";
const REPO = new URL("../..", import.meta.url).pathname;
let server, browser, base;

const freePort = () => new Promise((resolve) => {
  const s = createServer().listen(0, "127.0.0.1", () => { const p = s.address().port; s.close(() => resolve(p)); });
});

async function waitUp(url) {
  for (let i = 0; i < 200; i++) {
    try { if ((await fetch(url)).ok) return; } catch { /* not yet */ }
    await new Promise((r) => setTimeout(r, 100));
  }
  throw new Error(`server did not come up at ${url}`);
}

before(async () => {
  const port = await freePort();
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-"));
  server = spawn(join(REPO, ".venv/bin/rowpilot"), ["serve", "--port", String(port), "--db", join(dir, "r.sqlite"),
    "--token", TOKEN, "--fields", join(REPO, "fields"), "--surveys", join(dir, "surveys"), "--viewer-port", "0"],
    { stdio: "ignore" });
  base = `http://127.0.0.1:${port}`;
  await waitUp(`${base}/api/health`);
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync"],
  });
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("console connects, shows the field and the behaviours, and its e-stop stops the robot", async () => {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  await page.goto(base + "/");
  await page.fill("#token", TOKEN);
  await page.dispatchEvent("#token", "change");
  await page.waitForFunction(() => document.getElementById("conn").textContent === "connected");
  await page.waitForFunction(() => document.querySelectorAll("#behaviours tbody tr").length === 12);
  assert.equal(await page.textContent("#field option"), "wageningen-2008");
  assert.equal(await page.textContent("#mode"), "manual");

  await page.click("#start");
  await page.waitForFunction(() => document.getElementById("run").textContent.startsWith("run 1, pass 1"));
  await page.waitForFunction(() => document.getElementById("mode").textContent === "autonomous");
  const followPath = await page.textContent("#behaviours tbody");
  assert.match(followPath, /FollowPath/);

  // The error plots scroll with the run (a few seconds of samples by now).
  await page.waitForFunction(() => window.rowpilot.series.t.length >= 10);
  assert.equal(await page.locator(".uplot").count(), 2);
  const lateral = await page.evaluate(() => window.rowpilot.series.lat);
  assert.ok(lateral.every((e) => Math.abs(e) < 0.1), "lateral errors of a few cm on the first pass");

  await page.keyboard.press("Space");
  await page.waitForFunction(() => document.getElementById("estop").dataset.active === "true");
  const state = await (await fetch(`${base}/api/estop`)).json();
  assert.equal(state.estop, true);
  assert.match(state.sources.console, /emergency stop from the console/);
  const frame = await (await fetch(`${base}/api/state`)).json();
  assert.equal(frame.speed_setpoint_mps, 0);
  await page.screenshot({ path: join(tmpdir(), "rowpilot-console.png") });
});
