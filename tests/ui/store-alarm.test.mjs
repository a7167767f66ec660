// A run store that cannot write is an alarm on the console, not a log line: a real `rowpilot
// serve` with its run store on a 16 MB filesystem of its own (a tmpfs this test mounts, as root),
// a run in progress, the filesystem filled to the last byte. The console shows the store pill and
// why the run is paused; once space returns the alarm goes, and the run drives again only when
// the operator resumes it. Real browser (Debian's chromium through playwright-core).
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { spawnSync } from "node:child_process";
import { mkdirSync, mkdtempSync, openSync, writeSync, closeSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-store-token";
const auth = { Authorization: `Bearer ${TOKEN}` };
let server, browser, page, base, disk, mounted = false, skip = "";

/** Write zeros until the filesystem is full. */
function fill(path) {
  const fd = openSync(path, "w");
  const chunk = Buffer.alloc(65536);
  try { for (;;) writeSync(fd, chunk); } catch { /* ENOSPC: full */ } finally { closeSync(fd); }
}

before(async () => {
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-store-"));
  disk = join(dir, "disk");
  mkdirSync(disk);
  const m = spawnSync("mount", ["-t", "tmpfs", "-o", "size=16m", "tmpfs", disk]);
  if (m.status !== 0) { skip = `cannot mount a tmpfs here: ${String(m.stderr).trim()}`; return; }
  mounted = true;
  ({ server, base } = await serve(["--db", join(disk, "r.sqlite"), "--token", TOKEN,
    "--fields", join(REPO, "fields"), "--surveys", join(dir, "surveys"), "--viewer-port", "0"]));
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  await openConsole(page, base, TOKEN);
});

after(async () => {
  await browser?.close();
  if (server) { server.kill("SIGTERM"); await new Promise((r) => server.once("exit", r)); }
  if (mounted) spawnSync("umount", ["-l", disk]);
});

test("a full disk shows on the console, pauses the run with its reason, and clears when space returns", async (t) => {
  if (skip) { t.skip(skip); return; }
  const r = await fetch(`${base}/api/runs`, { method: "POST", headers: { ...auth, "Content-Type": "application/json" }, body: JSON.stringify({ field_id: 1 }) });
  const started = await r.json();
  assert.equal(r.status, 201, JSON.stringify(started));
  const { id } = started;
  assert.ok(await page.evaluate(() => document.getElementById("store").hidden), "no alarm while the store writes");
  await page.waitForFunction(() => (window.rowpilot.app.frame?.speed_mps ?? 0) > 0.2);
  fill(join(disk, "filler"));
  await page.waitForSelector("#store:not([hidden])", { timeout: 10000 });
  await page.waitForSelector("#run-state:not([hidden])");
  const why = await page.textContent("#run-state");
  assert.match(why, /^Paused: the run store cannot write: r\.sqlite: cannot write: database or disk is full/);
  assert.match(await page.getAttribute("#store", "title"), /database or disk is full/);
  await page.waitForFunction(() => Math.abs(window.rowpilot.app.frame.speed_mps) < 0.01);
  // Space returns: the alarm goes, the run stays paused until the operator resumes it.
  rmSync(join(disk, "filler"));
  await page.waitForSelector("#store[hidden]", { state: "attached", timeout: 15000 });
  assert.match(await page.textContent("#run-state"), /^Paused: the run store cannot write.*Resume when it is safe\./);
  assert.equal((await (await fetch(`${base}/api/health`)).json()).status, "ok");
  await page.click("#resume");
  await page.waitForFunction(() => window.rowpilot.app.frame.run_status === "running" && window.rowpilot.app.frame.speed_mps > 0.05);
  await page.click("#stop");
  await page.waitForFunction(() => document.getElementById("run").textContent === "no run");
  const run = await (await fetch(`${base}/api/runs/${id}`)).json();
  assert.equal(run.status, "stopped");
});
