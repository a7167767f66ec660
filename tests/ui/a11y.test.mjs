// The automated accessibility check (axe-core): no serious or critical violation on any screen
// of the console — the mission, survey, import and replay tabs, the 3D view's pane, the phone's
// sheet — at the phone, tablet and desktop sizes, in the day and the night theme. The check
// includes WCAG's AAA contrast rule (7:1, 4.5:1 for large text), which the day theme is made
// for; the night theme is held to it too.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, SIZES, sleep, serve, launchChromium, axeViolations } from "./lib.mjs";

const TOKEN = "a11y-token";
let server, browser, base;

const api = (path, init = {}) => fetch(base + path, { ...init, headers: { Authorization: `Bearer ${TOKEN}`, "Content-Type": "application/json" } });

before(async () => {
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-a11y-"));
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN, "--fields", join(REPO, "fields"),
    "--surveys", join(dir, "surveys"), "--viewer-port", "0"]));
  // Something on every screen: a stored run to replay and a survey to show.
  const field = (await (await api("/api/fields")).json())[0];
  const run = await (await api("/api/runs", { method: "POST", body: JSON.stringify({ field_id: field.id }) })).json();
  await sleep(1500);
  await api(`/api/runs/${run.id}/stop`, { method: "POST" });
  assert.equal((await api("/api/surveys", { method: "POST", body: JSON.stringify({ name: "edge" }) })).status, 201);
  browser = await launchChromium();
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

for (const [size, options] of Object.entries(SIZES)) {
  for (const theme of ["day", "night"]) {
    test(`no serious or critical accessibility violation on any screen: ${size}, ${theme} theme`, async () => {
      const context = await browser.newContext(options);
      await context.addInitScript((t) => localStorage.setItem("rowpilot-theme", t), theme);
      const page = await context.newPage();
      try {
        await page.goto(`${base}/#token=${TOKEN}`);
        await page.waitForFunction(() => document.getElementById("conn").textContent === "connected");
        await page.waitForFunction(() => document.querySelectorAll("#behaviours tbody tr").length === 12);
        assert.equal(await page.evaluate(() => document.documentElement.dataset.theme), theme);
        const found = {};
        const check = async (screen) => { found[screen] = await axeViolations(page); };
        const tab = async (name) => {
          if (size === "phone" && !(await page.evaluate(() => document.body.classList.contains("sheet-open")))) await page.click("#sheet-handle");
          await page.click(`nav.tabs button[data-tab=${name}]`);
        };
        await check("map");
        await tab("mission");
        await page.waitForFunction(() => /route:/.test(document.getElementById("route-line").textContent));
        await check("mission");
        await tab("survey");
        await page.selectOption("#survey-select", "edge");
        await page.waitForSelector("#survey-body:not([hidden])");
        await check("survey");
        await tab("import");
        await check("import");
        await tab("replay");
        await page.click("#runs tbody button[data-open]");
        await page.waitForSelector("#replay-body:not([hidden])");
        await page.waitForFunction(() => document.getElementById("replay-stats").textContent.length > 0);
        await check("replay");
        await page.click("#replay-close");
        if (size === "phone") await page.click("#sheet-handle"); // the sheet folded: the map and its controls
        await page.click("#view-3d");
        await page.waitForSelector("#viewer-off:not([hidden])");
        await check("3D view");
        await page.click("#view-map");
        if (size !== "desktop") { // the legend and the layer list, folded by default here
          await page.click("#legend summary");
          await check("legend");
          await page.click("#layers summary");
          await check("layers");
        }
        const bad = Object.entries(found).flatMap(([screen, v]) => v.map((line) => `${screen}: ${line}`));
        assert.deepEqual(bad, [], `${bad.length} violations:\n${bad.join("\n")}`);
      } finally {
        await context.close();
      }
    });
  }
}
