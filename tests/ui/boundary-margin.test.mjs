// The mission panel's boundary margin (the paper's remedy where no fence or ditch bounds the
// field): it shows the field's, and a run started with one keeps it. A real browser (Debian's
// chromium) against a real `rowpilot serve` on a free loopback port.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-margin-token";
let server, browser, page, base;
const auth = { Authorization: `Bearer ${TOKEN}` };

before(async () => {
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-margin-"));
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN,
    "--fields", join(REPO, "fields"), "--surveys", join(dir, "surveys"), "--viewer-port", "0"]));
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  await openConsole(page, base, TOKEN);
  await page.waitForFunction(() => window.rowpilot.app.field != null);
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("a run started with a boundary margin of 0.5 m keeps it; without one the field's applies", async () => {
  // The example field's field.toml sets 0.3 m (nothing bounds it).
  assert.equal(await page.getAttribute("#margin", "placeholder"), "the field's: 0.3 m");
  await page.fill("#margin", "0.5");
  await page.click("#start");
  await page.waitForFunction(() => /run \d+ started/.test(document.querySelector("#message")?.textContent ?? ""));
  const runs = await (await fetch(`${base}/api/runs`)).json();
  assert.equal(runs[0].settings.boundary_margin_m, 0.5);
  await fetch(`${base}/api/runs/${runs[0].id}/stop`, { method: "POST", headers: auth });
  await page.fill("#margin", "");
  await page.waitForFunction(() => window.rowpilot.app.frame?.run_status !== "running");
  await page.click("#start");
  const second = `run ${runs[0].id + 1} started`;
  await page.waitForFunction((m) => (document.querySelector("#message")?.textContent ?? "").includes(m), second);
  const again = await (await fetch(`${base}/api/runs`)).json();
  assert.equal(again.length, runs.length + 1);
  assert.equal(again[0].settings.boundary_margin_m, 0.3);
  await fetch(`${base}/api/runs/${again[0].id}/stop`, { method: "POST", headers: auth });
});
