// Replay of a one-hour run in the console: how long it takes to open, what the server takes for
// the decimated overview and a full-rate window, and what one scrub step costs in the browser.
//
// Run: make bench  (or node bench/bench_replay.mjs; needs the built console, `make console`).
// Writes a fresh run store in a temp dir with bench/make_long_run.py (the example field and one
// completed run of 3600 s at 10 Hz, 36 000 samples, through the store's own API), starts a real
// `rowpilot serve` on a free loopback port and Debian's chromium (playwright-core), and prints
// figures. Asserts nothing: it exits non-zero only when something fails.
// Environment: CHROMIUM (default /usr/bin/chromium); CONSOLE (a built console directory to
// serve instead of frontend/dist).
import { spawn, spawnSync } from "node:child_process";
import { existsSync, mkdtempSync, rmSync } from "node:fs";
import { createServer } from "node:net";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { chromium } from "playwright-core";

const REPO = new URL("..", import.meta.url).pathname;
const TOKEN = "bench";
const OPENS = 5; // times the run is opened (the first is cold)
const FETCHES = 20; // repetitions of each server request
const SCRUBS = 300; // seek() calls across the hour
const RAF_SCRUBS = 300; // seek() calls, one per animation frame
const FILLS = 30; // scrubber positions set the way a user does
const RESTS = 8; // cursor rests, for the full-rate window's arrival

let server, browser, tmp, serverErr = "";

const freePort = () => new Promise((resolve, reject) => {
  const s = createServer().once("error", reject).listen(0, "127.0.0.1", () => {
    const p = s.address().port; s.close(() => resolve(p));
  });
});
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const pct = (values, q) => { const s = [...values].sort((a, b) => a - b); return s[Math.min(s.length - 1, Math.floor(q * s.length))]; };
const mean = (v) => v.reduce((a, b) => a + b, 0) / v.length;

async function waitUp(url) {
  for (let i = 0; i < 300; i++) {
    if (server.exitCode !== null) throw new Error(`rowpilot serve exited with ${server.exitCode}:\n${serverErr}`);
    try { if ((await fetch(url)).ok) return; } catch { /* not yet */ }
    await sleep(100);
  }
  throw new Error(`server did not come up at ${url}:\n${serverErr}`);
}

async function cleanup() {
  try { await browser?.close(); } catch { /* already gone */ }
  browser = undefined;
  if (server && server.exitCode === null) {
    server.kill("SIGTERM");
    const exited = new Promise((r) => server.once("exit", r));
    if (!(await Promise.race([exited.then(() => true), sleep(5000).then(() => false)]))) server.kill("SIGKILL");
  }
  server = undefined;
  if (tmp) rmSync(tmp, { recursive: true, force: true });
  tmp = undefined;
}
for (const sig of ["SIGINT", "SIGTERM"]) process.once(sig, () => { void cleanup().then(() => process.exit(130)); });

const rows = [];
const row = (what, values, unit = "ms", note = "") => rows.push({ what, values, unit, note });
const fmt = (v) => (v >= 100 ? v.toFixed(0) : v >= 10 ? v.toFixed(1) : v.toFixed(2));

function printTable(header) {
  console.log(header);
  const w = Math.max(...rows.map((r) => r.what.length));
  console.log(`${"".padEnd(w)}  ${"p50".padStart(8)} ${"p95".padStart(8)} ${"max".padStart(8)}  ${"n".padStart(4)}`);
  for (const r of rows) {
    const v = r.values;
    console.log(`${r.what.padEnd(w)}  ${fmt(pct(v, 0.5)).padStart(8)} ${fmt(pct(v, 0.95)).padStart(8)} ${fmt(Math.max(...v)).padStart(8)}  ${String(v.length).padStart(4)} ${r.unit}${r.note ? `  ${r.note}` : ""}`);
  }
}

async function main() {
  const consoleDir = process.env.CONSOLE ?? join(REPO, "frontend", "dist");
  if (!existsSync(join(consoleDir, "index.html"))) throw new Error(`no built console in ${consoleDir}: run \`make console\` first`);
  tmp = mkdtempSync(join(tmpdir(), "rowpilot-bench-replay-"));
  const db = join(tmp, "replay.sqlite");

  // 1. The store: the example field and one completed one-hour run, as the server writes it.
  const g0 = performance.now();
  const made = spawnSync(join(REPO, ".venv/bin/python"), [join(REPO, "bench/make_long_run.py"), db], { encoding: "utf8" });
  if (made.status !== 0) throw new Error(`make_long_run.py failed (${made.status ?? made.signal}):\n${made.stderr}${made.error ?? ""}`);
  const info = JSON.parse(made.stdout.trim().split("\n").pop());
  const genS = (performance.now() - g0) / 1000;
  const id = info.run_id;

  // 2. The server and the browser.
  const port = await freePort();
  const args = ["serve", "--db", db, "--port", String(port), "--viewer-port", "0", "--token", TOKEN,
    "--fields", join(REPO, "fields"), "--surveys", join(tmp, "surveys")];
  if (process.env.CONSOLE) args.push("--console", consoleDir);
  server = spawn(join(REPO, ".venv/bin/rowpilot"), args, { cwd: REPO, stdio: ["ignore", "ignore", "pipe"] });
  server.stderr.on("data", (d) => { serverErr = (serverErr + d).slice(-20000); });
  const base = `http://127.0.0.1:${port}`;
  await waitUp(`${base}/api/health`);
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync"],
  });
  const page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  const pageErrors = [];
  page.on("pageerror", (e) => pageErrors.push(String(e)));
  page.on("dialog", (d) => void d.accept());
  await page.goto(base + "/");
  await page.fill("#token", TOKEN);
  await page.dispatchEvent("#token", "change");
  await page.waitForFunction(() => document.getElementById("conn").textContent === "connected");
  await page.click("nav.tabs button[data-tab=replay]");
  const openButton = `#runs button[data-open='${id}']`;
  await page.waitForSelector(openButton);

  // (a) Open the run: click until the body is shown with the overview loaded (in the page: the
  // click event to the mutation that shows the body, which fires once open() has also drawn
  // the first cursor; and to the next animation frame), and the same from node's side.
  const openReady = [], openFrame = [], openWall = [];
  for (let i = 0; i < OPENS; i++) {
    if (i > 0) {
      await page.click("#replay-close");
      await page.waitForSelector("#replay-body", { state: "hidden" });
      await sleep(200);
    }
    await page.evaluate((sel) => {
      const w = window, body = document.getElementById("replay-body");
      w.__bench = { click: null, ready: null, frame: null };
      document.querySelector(sel).addEventListener("click", () => { w.__bench.click = performance.now(); }, { capture: true, once: true });
      const obs = new MutationObserver(() => {
        if (body.hidden || !(w.rowpilot.replay.overview.length > 0)) return;
        obs.disconnect();
        w.__bench.ready = performance.now();
        requestAnimationFrame(() => { w.__bench.frame = performance.now(); });
      });
      obs.observe(body, { attributes: true, attributeFilter: ["hidden"] });
    }, openButton);
    const t0 = performance.now();
    await page.click(openButton);
    await page.waitForFunction(() => !document.getElementById("replay-body").hidden && window.rowpilot.replay.overview.length > 0);
    openWall.push(performance.now() - t0);
    const b = await page.waitForFunction(() => window.__bench.frame !== null && window.__bench).then((h) => h.jsonValue());
    openReady.push(b.ready - b.click);
    openFrame.push(b.frame - b.click);
  }
  const shown = await page.evaluate(() => ({ n: window.rowpilot.replay.overview.length, title: document.getElementById("replay-title").textContent }));
  row("(a) open: click → body shown, overview in", openReady, "ms", `first (cold) ${fmt(openReady[0])} ms; ${shown.n} overview samples`);
  row("(a) open: click → next animation frame", openFrame);
  row("(a) open: node click → condition seen", openWall, "ms", "includes playwright round trips");

  // (b) The server: the decimated overview, a 40 s full-rate window, the events, the run.
  const auth = { headers: { Authorization: `Bearer ${TOKEN}` } };
  const timed = async (path) => {
    const t0 = performance.now();
    const r = await fetch(base + path, auth);
    if (!r.ok) throw new Error(`GET ${path}: ${r.status} ${await r.text()}`);
    const buf = await r.arrayBuffer();
    const ms = performance.now() - t0;
    return { ms, bytes: buf.byteLength, n: JSON.parse(Buffer.from(buf).toString("utf8")).length };
  };
  const measure = async (label, pathOf) => {
    await timed(pathOf(0)); // warm-up
    const ms = [];
    let last;
    for (let i = 0; i < FETCHES; i++) { last = await timed(pathOf(i)); ms.push(last.ms); }
    const rowsNote = last.n !== undefined ? `${last.n} rows, ` : "";
    row(label, ms, "ms", `${rowsNote}${(last.bytes / 1024).toFixed(0)} KiB`);
  };
  const t0 = info.t_first, t1 = info.t_last;
  await measure("(b) GET samples?max=2000 (whole hour)", () => `/api/runs/${id}/samples?max=2000`);
  await measure("(b) GET samples 40 s window, max=1000", (i) => {
    const c = t0 + 20 + ((t1 - t0 - 40) * ((i * 7919) % FETCHES)) / FETCHES;
    return `/api/runs/${id}/samples?from=${(c - 20).toFixed(1)}&to=${(c + 20).toFixed(1)}&max=1000`;
  });
  await measure("(b) GET events (all)", () => `/api/runs/${id}/events`);
  await measure("(b) GET run (stats, counts)", () => `/api/runs/${id}`);

  // (c) Scrubbing in the page: seek(t) and a forced map draw, then the microtasks uPlot queues
  // its two plot redraws in; the hour swept in SCRUBS steps.
  const sc = await page.evaluate(async (n) => {
    const r = window.rowpilot.replay, map = window.rowpilot.app.map;
    const a0 = r.overview[0].t, a1 = r.overview[r.overview.length - 1].t;
    const out = { seek: [], draw: [], plots: [], sync: [], total: [] };
    for (let k = 0; k < n; k++) {
      const t = a0 + ((a1 - a0) * k) / (n - 1);
      const a = performance.now();
      r.seek(t);
      const b = performance.now();
      map.draw();
      const c = performance.now();
      await Promise.resolve(); await Promise.resolve(); // uPlot commits in a microtask
      const d = performance.now();
      out.seek.push(b - a); out.draw.push(c - b); out.plots.push(d - c); out.sync.push(c - a); out.total.push(d - a);
    }
    return out;
  }, SCRUBS);
  row("(c) scrub step: seek() + map.draw()", sc.sync);
  row("(c)   of which seek()", sc.seek);
  row("(c)   of which map.draw()", sc.draw);
  row("(c)   + uPlot redraws (microtasks)", sc.plots);
  row("(c) scrub step, all of it", sc.total);

  // (c2) The same, one seek per animation frame, so style, layout and paint count too: the
  // interval between frames (16.7 ms is 60 Hz).
  await sleep(300);
  const raf = await page.evaluate((n) => new Promise((resolve) => {
    const r = window.rowpilot.replay;
    const a0 = r.overview[0].t, a1 = r.overview[r.overview.length - 1].t;
    const gaps = [], work = [];
    let k = 0, last = null;
    const step = (now) => {
      if (last !== null) gaps.push(now - last);
      last = now;
      if (k >= n) { resolve({ gaps, work }); return; }
      const a = performance.now();
      r.seek(a0 + ((a1 - a0) * k++) / (n - 1));
      work.push(performance.now() - a);
      requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  }), RAF_SCRUBS);
  const idle = await page.evaluate(() => new Promise((resolve) => {
    const gaps = []; let last = null, k = 0;
    const step = (now) => { if (last !== null) gaps.push(now - last); last = now; if (++k > 120) resolve(gaps); else requestAnimationFrame(step); };
    requestAnimationFrame(step);
  }));
  row("(c2) frame interval, a seek every frame", raf.gaps, "ms", `${raf.gaps.filter((g) => g > 1.5 * pct(idle, 0.5)).length} of ${raf.gaps.length} frames late (> 1.5× the idle p50 ${fmt(pct(idle, 0.5))} ms; idle: ${idle.filter((g) => g > 1.5 * pct(idle, 0.5)).length} of ${idle.length})`);

  // (d) The scrubber as a user drives it: fill() sets the range input and fires input/change.
  const fillMs = [];
  for (let i = 0; i < FILLS; i++) {
    const t = t0 + Math.round(((t1 - t0) * (i + 0.5)) / FILLS * 10) / 10;
    const value = t.toFixed(1);
    const a = performance.now();
    await page.locator("#scrub").fill(value);
    fillMs.push(performance.now() - a);
    const at = await page.evaluate(() => window.rowpilot.replay.t);
    if (Math.abs(at - t) > 0.11) throw new Error(`scrubber set to ${value}, replay cursor at ${at}`);
  }
  row("(d) scrubber fill() step, wall", fillMs, "ms", "includes the playwright round trip");

  // (e) The cursor rests: seek(t) until the full-rate window around it is in (150 ms debounce
  // plus the request).
  const rest = [];
  for (let i = 0; i < RESTS; i++) {
    const t = t0 + 60 + ((t1 - t0 - 120) * ((i * 3 + 1) % RESTS)) / RESTS;
    rest.push(await page.evaluate((tt) => new Promise((resolve, reject) => {
      const r = window.rowpilot.replay, a = performance.now();
      r.seek(tt);
      const poll = () => {
        const d = r.detail;
        if (d && d.from <= tt && tt <= d.to && d.samples.length) { resolve(performance.now() - a); return; }
        if (performance.now() - a > 10000) { reject(new Error(`no full-rate window around ${tt} after 10 s`)); return; }
        setTimeout(poll, 2);
      };
      poll();
    }), t));
  }
  const detailN = await page.evaluate(() => window.rowpilot.replay.detail?.samples.length ?? 0);
  row("(e) cursor rests → full-rate window in", rest, "ms", `${detailN} samples; includes the 150 ms debounce`);

  if (pageErrors.length) throw new Error(`errors in the page:\n${pageErrors.join("\n")}`);
  printTable(`replay of a one-hour run: ${info.samples} samples (${(t1 - t0 + 0.1).toFixed(0)} s at 10 Hz), ${info.events} events, ` +
    `${info.passes} passes, ${info.turns} turns; store written in ${genS.toFixed(1)} s; "${shown.title}"`);
}

let code = 0;
try {
  await main();
} catch (e) {
  console.error(`bench_replay: ${e?.stack ?? e}`);
  code = 1;
} finally {
  await cleanup();
}
process.exit(code);
