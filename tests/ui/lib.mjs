// What the browser tests share: a free loopback port, a `rowpilot serve` of the repository's
// .venv waited for until it answers, Debian's chromium with the flags this machine needs, and
// a console page logged in with the operator token.
import { spawn } from "node:child_process";
import { createServer } from "node:net";
import { join } from "node:path";
import { chromium } from "playwright-core";

export const REPO = new URL("../..", import.meta.url).pathname;

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

export const freePort = () => new Promise((resolve) => {
  const s = createServer().listen(0, "127.0.0.1", () => { const p = s.address().port; s.close(() => resolve(p)); });
});

/** `rowpilot serve ARGS` on a free port, once it answers; `{ server, base }`. */
export async function serve(args) {
  const port = await freePort();
  const server = spawn(join(REPO, ".venv/bin/rowpilot"), ["serve", "--port", String(port), ...args], { stdio: "ignore" });
  const base = `http://127.0.0.1:${port}`;
  for (let i = 0; i < 300; i++) {
    try { if ((await fetch(`${base}/api/health`)).ok) return { server, base }; } catch { /* not yet */ }
    await sleep(100);
  }
  server.kill("SIGTERM");
  throw new Error(`server did not come up at ${base}`);
}

/** `rowpilot serve ARGS` as an operator starts it, its stdout read: `{ server, base, link, out }`
 * with the first `console: URL` line's URL (the log-in link, the token in its fragment). */
export async function serveWithLink(args) {
  const port = await freePort();
  const server = spawn(join(REPO, ".venv/bin/rowpilot"), ["serve", "--port", String(port), ...args], { stdio: ["ignore", "pipe", "ignore"] });
  let out = "";
  server.stdout.on("data", (d) => { out += d; });
  const base = `http://127.0.0.1:${port}`;
  for (let i = 0; i < 300; i++) {
    const link = /^console: (\S+)$/m.exec(out)?.[1];
    try { if (link && (await fetch(`${base}/api/health`)).ok) return { server, base, link, out: () => out }; } catch { /* not yet */ }
    await sleep(100);
  }
  server.kill("SIGTERM");
  throw new Error(`server did not come up at ${base} with a console: line; it printed:\n${out}`);
}

/** Debian's chromium, headless, as root on this machine. */
export function launchChromium() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync"],
  });
}

/** Open the console at `base` and log it in with `token`. */
export async function openConsole(page, base, token) {
  await page.goto(base + "/");
  await page.fill("#token", token);
  await page.dispatchEvent("#token", "change");
  await page.waitForFunction(() => document.getElementById("conn").textContent === "connected");
}

/** The sizes the console is laid out for (style.css, layout.ts): a phone in portrait and a
 * tablet in landscape, both touch screens, and a desktop; and a phone in landscape. */
export const SIZES = {
  phone: { viewport: { width: 390, height: 844 }, hasTouch: true, isMobile: true, deviceScaleFactor: 3 },
  tablet: { viewport: { width: 1024, height: 700 }, hasTouch: true, isMobile: false, deviceScaleFactor: 2 },
  /** A phone turned to landscape: the tablet's layout, the header in one line. */
  landscape: { viewport: { width: 844, height: 390 }, hasTouch: true, isMobile: true, deviceScaleFactor: 3 },
  desktop: { viewport: { width: 1440, height: 900 }, hasTouch: false, isMobile: false, deviceScaleFactor: 1 },
};

const AXE = join(REPO, "node_modules", "axe-core", "axe.min.js");

/** axe-core's findings on the page as it stands (WCAG 2.2 A/AA, best practice, and the AAA
 * contrast rule, 7:1): the violations of impact serious or critical, each as one line. */
export async function axeViolations(page) {
  if (!(await page.evaluate(() => "axe" in window))) await page.addScriptTag({ path: AXE });
  const result = await page.evaluate(() => window.axe.run(document, {
    runOnly: { type: "tag", values: ["wcag2a", "wcag2aa", "wcag21a", "wcag21aa", "wcag22aa", "best-practice", "wcag2aaa"] },
    resultTypes: ["violations"],
  }));
  return result.violations
    .filter((v) => v.impact === "serious" || v.impact === "critical")
    .flatMap((v) => v.nodes.map((n) => `${v.id} (${v.impact}): ${n.target.join(" ")} — ${n.failureSummary?.split("\n").slice(1, 2).join(" ").trim()}`));
}
