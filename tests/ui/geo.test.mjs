// frontend/src/geo.ts against pyproj: the console's field frame must put things where the
// backend's rowpilot.geometry.frame.FieldFrame does, to well under a millimetre.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { pathToFileURL } from "node:url";
import ts from "typescript";

const REPO = new URL("../..", import.meta.url).pathname;
const PYTHON = join(REPO, ".venv/bin/python");
const TOL_M = 1e-3;

// Reference values from the backend. Frames: the example field at 52°N, one at 85°S, one either
// side of the antimeridian and one centred on it; points on a grid of offsets up to 5 km.
// (The largest difference, ~8 µm at Fiji, is PROJ's: it stores lon_0=-179.99999999992 as -180.)
const REFERENCE_PY = String.raw`
import json
from rowpilot.geometry.frame import FieldFrame, GeoPoint

FIELDS = {
    "wageningen 52N": [(51.9870, 5.6620), (51.9885, 5.6655), (51.9860, 5.6680)],
    "antarctic 85S": [(-85.0010, -30.0200), (-84.9990, -29.9800), (-85.0030, -29.9900)],
    "fiji antimeridian": [(-16.7800, 179.9800), (-16.7750, -179.9850), (-16.7850, -179.9950)],
    "chukotka lon0 -179.99": [(65.1000, -179.9950), (65.1040, -179.9850), (65.0980, 179.9990)],
}
FRAMES = {name: FieldFrame.around(GeoPoint(la, lo) for la, lo in pts) for name, pts in FIELDS.items()}
FRAMES["bering lon0 180"] = FieldFrame(60.0, 180.0, -1234.5, 678.9)
FRAMES["equator"] = FieldFrame(0.0, 0.0)

OFFSETS = [-5000.0, -3750.0, -2500.0, -1250.0, -1.0, 0.0, 0.37, 1250.0, 2500.0, 3750.0, 5000.0]
out = []
for name, f in FRAMES.items():
    cx, cy = f.point_to_local(GeoPoint(f.lat0_deg, f.lon0_deg))
    xs = [cx + dx for dx in OFFSETS for dy in OFFSETS]
    ys = [cy + dy for dx in OFFSETS for dy in OFFSETS]
    lat, lon = f.to_wgs84(xs, ys)
    # Forward: the grid's geodetic points, also handed over a whole turn off, back to metres.
    flat = list(lat) * 3
    flon = list(lon) + [v + 360.0 for v in lon] + [v - 360.0 for v in lon]
    fx, fy = f.to_local(flat, flon)
    out.append({
        "name": name,
        "frame": [f.lat0_deg, f.lon0_deg, f.x0_m, f.y0_m],
        "field": FIELDS.get(name),
        "inverse": {"x": xs, "y": ys, "lat": lat.tolist(), "lon": lon.tolist()},
        "forward": {"lat": flat, "lon": flon, "x": fx.tolist(), "y": fy.tolist()},
    })
print(json.dumps(out))
`;

let dir, geo, reference;

before(async () => {
  dir = mkdtempSync(join(tmpdir(), "rowpilot-geo-"));
  const source = readFileSync(join(REPO, "frontend/src/geo.ts"), "utf8");
  const { outputText, diagnostics } = ts.transpileModule(source, {
    compilerOptions: { module: ts.ModuleKind.ESNext, target: ts.ScriptTarget.ES2022 },
    fileName: "geo.ts",
    reportDiagnostics: true,
  });
  assert.equal(diagnostics?.length ?? 0, 0, "geo.ts does not transpile");
  const file = join(dir, "geo.mjs");
  writeFileSync(file, outputText);
  geo = await import(pathToFileURL(file).href);
  reference = JSON.parse(execFileSync(PYTHON, ["-c", REFERENCE_PY], { cwd: REPO, encoding: "utf8" }));
});

after(() => dir && rmSync(dir, { recursive: true, force: true }));

/** Ground distance in metres between two nearby WGS84 points (local spherical scale). */
function metresApart(lat1, lon1, lat2, lon2) {
  const rad = Math.PI / 180, r = 6371008.8;
  const dlon = geo.wrapLon(lon1 - lon2);
  return Math.hypot((lat1 - lat2) * rad * r, dlon * rad * r * Math.cos(lat1 * rad));
}

test("FieldFrame.toLocal matches pyproj within 1 mm", () => {
  let worst = { err: 0 };
  for (const ref of reference) {
    const frame = new geo.FieldFrame(...ref.frame);
    const { lat, lon, x, y } = ref.forward;
    for (let i = 0; i < lat.length; i++) {
      const [gx, gy] = frame.toLocal(lat[i], lon[i]);
      const err = Math.hypot(gx - x[i], gy - y[i]);
      if (!(err <= worst.err)) worst = { err, name: ref.name, lat: lat[i], lon: lon[i], got: [gx, gy], want: [x[i], y[i]] };
    }
  }
  console.log(`forward: max error ${(worst.err * 1e3).toExponential(2)} mm (${worst.name})`);
  assert.ok(worst.err < TOL_M, `toLocal off by ${worst.err} m: ${JSON.stringify(worst)}`);
});

test("FieldFrame.toWgs84 matches pyproj within 1 mm", () => {
  let worst = { err: 0 };
  for (const ref of reference) {
    const frame = new geo.FieldFrame(...ref.frame);
    const { x, y, lat, lon } = ref.inverse;
    for (let i = 0; i < x.length; i++) {
      const [glat, glon] = frame.toWgs84(x[i], y[i]);
      assert.ok(glon >= -180 && glon < 180, `longitude ${glon} not wrapped to [-180, 180)`);
      const err = metresApart(glat, glon, lat[i], lon[i]);
      if (!(err <= worst.err)) worst = { err, name: ref.name, x: x[i], y: y[i], got: [glat, glon], want: [lat[i], lon[i]] };
    }
  }
  console.log(`inverse: max error ${(worst.err * 1e3).toExponential(2)} mm (${worst.name})`);
  assert.ok(worst.err < TOL_M, `toWgs84 off by ${worst.err} m: ${JSON.stringify(worst)}`);
});

test("FieldFrame.around matches the backend's frame", () => {
  for (const ref of reference) {
    if (!ref.field) continue;
    const f = geo.FieldFrame.around(ref.field.map(([lat, lon]) => ({ lat, lon })));
    const [lat0, lon0, x0, y0] = ref.frame;
    assert.ok(Math.abs(f.lat0_deg - lat0) < 1e-9, `${ref.name}: lat0 ${f.lat0_deg} != ${lat0}`);
    assert.ok(Math.abs(geo.wrapLon(f.lon0_deg - lon0)) < 1e-9, `${ref.name}: lon0 ${f.lon0_deg} != ${lon0}`);
    assert.ok(Math.abs(f.x0_m - x0) < TOL_M && Math.abs(f.y0_m - y0) < TOL_M, `${ref.name}: origin ${[f.x0_m, f.y0_m]} != ${[x0, y0]}`);
  }
});

test("wrapLon wraps to [-180, 180)", () => {
  assert.deepEqual([180, -180, 540, -540, 179.5, -190, 0, 360].map(geo.wrapLon), [-180, -180, -180, -180, 179.5, 170, 0, 0]);
});
