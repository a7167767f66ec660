// The committed REST schema and its generated TypeScript (frontend/openapi.json and
// frontend/src/api/schema.d.ts) must match what the backend produces now: regenerate both into a
// temporary directory, exactly as `npm run gen:api` does, and compare.
import { test } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { existsSync, mkdtempSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";

const REPO = new URL("../..", import.meta.url).pathname;
const ROWPILOT = join(REPO, ".venv/bin/rowpilot");
const OPENAPI_TS = join(REPO, "node_modules/openapi-typescript/bin/cli.js");
const HINT = "the generated API files are stale: run `npm run gen:api` and commit the result";

function firstDifference(a, b) {
  const la = a.split("\n"), lb = b.split("\n");
  for (let i = 0; i < Math.max(la.length, lb.length); i++) {
    if (la[i] !== lb[i]) {
      return `first difference at line ${i + 1}:\n  committed: ${la[i] ?? "<end of file>"}\n  generated: ${lb[i] ?? "<end of file>"}`;
    }
  }
  return "";
}

test("frontend/openapi.json and src/api/schema.d.ts are up to date with the backend", () => {
  assert.ok(existsSync(ROWPILOT), `${ROWPILOT} is missing: run \`make install\` first`);
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-api-"));
  try {
    const json = join(dir, "openapi.json"), dts = join(dir, "schema.d.ts");
    execFileSync(ROWPILOT, ["openapi", "--out", json], { cwd: REPO, stdio: "pipe" });
    execFileSync(process.execPath, [OPENAPI_TS, json, "-o", dts], { cwd: REPO, stdio: "pipe" });
    for (const [committed, generated] of [
      ["frontend/openapi.json", json],
      ["frontend/src/api/schema.d.ts", dts],
    ]) {
      const path = join(REPO, committed);
      assert.ok(existsSync(path), `${committed} is missing: ${HINT}`);
      const want = readFileSync(generated, "utf8"), got = readFileSync(path, "utf8");
      assert.ok(got === want, `${committed} differs from the regenerated one; ${HINT}\n${firstDifference(got, want)}`);
    }
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
