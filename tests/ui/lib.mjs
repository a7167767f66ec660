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
