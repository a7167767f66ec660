// The survey wizard deletes surveys, a broken one (a file an older server wrote with Infinity)
// too, after a confirm dialog; names reach the page as text, never as HTML. A real browser
// (Debian's chromium, playwright-core) against a real `rowpilot serve` on a free loopback port,
// serving the built console (npm run build).
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync, readFileSync, writeFileSync, existsSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-delete-token";
const EVIL = `<img src=x onerror="window.__pwned=1">`;
let server, browser, page, base, surveys;
/** What the next confirm dialog answers, and the dialogs seen. */
let answer = true;
const dialogs = [];

const auth = { Authorization: `Bearer ${TOKEN}` };
const listed = async () => (await (await fetch(`${base}/api/surveys`)).json());
const message = () => page.textContent("#message");

before(async () => {
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-delete-"));
  surveys = join(dir, "surveys");
  mkdirSync(surveys);
  writeFileSync(join(surveys, "good.json"), JSON.stringify({ name: "good", created: "", settings: {}, points: {} }));
  // What an older server wrote for POST /api/surveys {"working_width_m": Infinity}.
  writeFileSync(join(surveys, "old-inf.json"), '{"name": "old-inf", "settings": {"working_width_m": Infinity}, "points": {}}\n');
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN,
    "--fields", join(REPO, "fields"), "--surveys", surveys, "--viewer-port", "0"]));
  // A field whose name is HTML: the console must show it as text.
  const form = new FormData();
  form.append("files", new Blob([readFileSync(join(REPO, "fields/wageningen-2008/field.toml"))]), "field.toml");
  for (const f of ["field.txt", "headland1.txt", "headland2.txt", "path.txt"]) {
    form.append("files", new Blob([readFileSync(join(REPO, "fields/wageningen-2008", f))]), f);
  }
  form.append("name", EVIL);
  const up = await fetch(`${base}/api/fields`, { method: "POST", body: form, headers: auth });
  assert.equal(up.status, 201, await up.text());

  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  page.on("dialog", (d) => { dialogs.push(d.message()); void (answer ? d.accept() : d.dismiss()); });
  await openConsole(page, base, TOKEN);
  await page.click("nav.tabs button[data-tab=survey]");
  await page.waitForFunction(() => document.querySelectorAll("#survey-select option").length === 3);
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("a broken survey is listed as broken and says why when chosen", async () => {
  const option = page.locator("#survey-select option.broken");
  assert.equal(await option.textContent(), "old-inf (broken)");
  assert.match(await option.getAttribute("title"), /Infinity is not JSON/);
  assert.equal(await page.isDisabled("#survey-delete"), true, "nothing chosen, nothing to delete");
  await page.selectOption("#survey-select", "old-inf");
  await page.waitForFunction(() => /cannot be read/.test(document.getElementById("message").textContent));
  assert.match(await message(), /^survey old-inf cannot be read \(old-inf\.json: .*Infinity is not JSON.*\): delete it$/);
  assert.equal(await page.isHidden("#survey-body"), true);
  assert.equal(await page.isEnabled("#survey-delete"), true);
});

test("delete asks first: dismissed, the survey stays; confirmed, it is gone", async () => {
  answer = false;
  const seen = dialogs.length;
  await page.click("#survey-delete");
  for (let i = 0; dialogs.length === seen && i < 100; i++) await new Promise((r) => setTimeout(r, 50));
  assert.equal(dialogs.at(-1), "Delete survey old-inf? Its captured points are lost.");
  assert.ok((await listed()).some((s) => s.name === "old-inf"), "dismissed: nothing deleted");
  answer = true;
  await page.click("#survey-delete");
  await page.waitForFunction(() => document.getElementById("message").textContent === "survey old-inf deleted");
  assert.deepEqual(await listed(), [{ name: "good", broken: null }]);
  assert.equal(existsSync(join(surveys, "old-inf.json")), false);
  assert.deepEqual(await page.$$eval("#survey-select option", (os) => os.map((o) => o.value)), ["", "good"]);
  assert.equal(await page.isDisabled("#survey-delete"), true);
});

test("a readable survey is deleted the same way", async () => {
  await page.selectOption("#survey-select", "good");
  await page.waitForFunction(() => !document.getElementById("survey-body").hidden);
  await page.click("#survey-delete");
  await page.waitForFunction(() => document.getElementById("message").textContent === "survey good deleted");
  assert.deepEqual(await listed(), []);
  assert.equal(await page.isHidden("#survey-body"), true);
});

test("a field named with HTML is shown as text, never run", async () => {
  await page.click("nav.tabs button[data-tab=mission]");
  await page.evaluate(() => window.rowpilot.app.loadFields());
  const names = await page.$$eval("#field option", (os) => os.map((o) => o.textContent));
  assert.ok(names.includes(EVIL), JSON.stringify(names));
  assert.equal(await page.locator("#field img").count(), 0);
  assert.equal(await page.evaluate(() => window.__pwned), undefined);
});
