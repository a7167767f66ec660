// Field import of farm exports in the console (issue 12, item 4): a boundary alone, as Google
// Earth saves a drawn polygon, is refused until the operator gives a headland width (the input
// the server asked for is marked and focused, and the same file goes again without being chosen
// again); a GeoJSON of several parcels is drawn on the map to pick one, by a click on the map or
// from the list. A real browser (Debian's chromium, playwright-core) against a real
// `rowpilot serve` on a free loopback port, serving the built console (npm run build).
// Screenshots go to test-artifacts/ui/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { REPO, serve, launchChromium, openConsole } from "./lib.mjs";

const TOKEN = "ui-field-import-token";
const SHOTS = join(REPO, "test-artifacts", "ui");
let server, browser, page, base;

// Local metres around 52.52° N 5.70° E to WGS84 (a sphere is close enough to draw parcels).
const LAT0 = 52.52, LON0 = 5.70, M_PER_DEG_LAT = 111_320, M_PER_DEG_LON = 111_320 * Math.cos((LAT0 * Math.PI) / 180);
const wgs84 = ([x, y]) => [LON0 + x / M_PER_DEG_LON, LAT0 + y / M_PER_DEG_LAT];
const rect = (x, y, w, h) => [[x, y], [x + w, y], [x + w, y + h], [x, y + h]];

// A 30 m × 80 m parcel drawn in Google Earth and saved as KML: one Placemark with one Polygon,
// coordinates as lon,lat,alt on indented lines, the ring closed, nothing about headlands or rows.
const KML_RING = [...rect(0, 0, 30, 80), [0, 0]].map(wgs84);
const KML = `<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2" xmlns:kml="http://www.opengis.net/kml/2.2" xmlns:atom="http://www.w3.org/2005/Atom">
<Document>
	<name>noordkavel.kml</name>
	<Style id="s_ylw-pushpin"><LineStyle><color>ff00ffff</color><width>2</width></LineStyle><PolyStyle><color>4d00ff00</color></PolyStyle></Style>
	<Placemark>
		<name>Noordkavel</name>
		<styleUrl>#s_ylw-pushpin</styleUrl>
		<Polygon>
			<tessellate>1</tessellate>
			<outerBoundaryIs>
				<LinearRing>
					<coordinates>
						${KML_RING.map(([lon, lat]) => `${lon.toFixed(9)},${lat.toFixed(9)},0`).join(" ")}
					</coordinates>
				</LinearRing>
			</outerBoundaryIs>
		</Polygon>
	</Placemark>
</Document>
</kml>
`;

// Three parcels of a farm register, 300 m east of it: polygons with a name, no roles.
const PARCELS = [["Wei achter", rect(300, 0, 30, 80)], ["Akker midden", rect(350, 0, 40, 90)], ["Zuidstuk", rect(300, -120, 60, 70)]];
const GEOJSON = JSON.stringify({
  type: "FeatureCollection",
  features: PARCELS.map(([name, ring]) => ({
    type: "Feature", properties: { name }, geometry: { type: "Polygon", coordinates: [[...ring, ring[0]].map(wgs84)] },
  })),
});

const auth = { Authorization: `Bearer ${TOKEN}` };
const getJson = async (path) => (await fetch(base + path)).json();
const shot = (name) => page.screenshot({ path: join(SHOTS, `${name}.png`) });
const choose = (name, text, mimeType) => page.setInputFiles("#import-files", { name, mimeType, buffer: Buffer.from(text) });
/** The parcel's interior point k of the way from its centre to its first corner, on the page's screen. */
const screenOf = ([x, y]) => page.evaluate(([lon, lat]) => {
  const map = window.rowpilot.app.map, [fx, fy] = map.frame.toLocal(lat, lon);
  return map.toScreen(fx, fy);
}, wgs84([x, y]));
const inside = (ring, k) => {
  const cx = ring.reduce((s, p) => s + p[0], 0) / ring.length, cy = ring.reduce((s, p) => s + p[1], 0) / ring.length;
  return [cx + k * (ring[0][0] - cx), cy + k * (ring[0][1] - cy)];
};

before(async () => {
  mkdirSync(SHOTS, { recursive: true });
  const dir = mkdtempSync(join(tmpdir(), "rowpilot-ui-import-"));
  ({ server, base } = await serve(["--db", join(dir, "r.sqlite"), "--token", TOKEN, "--fields", join(REPO, "fields"),
    "--surveys", join(dir, "surveys"), "--viewer-port", "0"]));
  browser = await launchChromium();
  page = await browser.newPage({ viewport: { width: 1440, height: 900 } });
  await openConsole(page, base, TOKEN);
  await page.waitForFunction(() => window.rowpilot.app.field != null);
  await page.click("nav.tabs button[data-tab=import]");
});

after(async () => {
  await browser?.close();
  server?.kill("SIGTERM");
});

test("a boundary alone asks for a headland width; filled in, the same file imports with headlands derived", async () => {
  await choose("noordkavel.kml", KML, "application/vnd.google-earth.kml+xml");
  await page.waitForSelector("#import-log li.bad");
  assert.equal(await page.textContent("#import-log li.bad .result"),
    "noordkavel.kml: 1 polygon, no headlands, no rows: give the form field headland_width_m (and row_bearing_deg, or a guidance line) to derive them");
  // The input the server asked for is marked and has the cursor; the file waits to go again.
  assert.equal(await page.evaluate(() => document.activeElement?.id), "import-headland");
  assert.equal(await page.getAttribute("#import-headland", "aria-invalid"), "true");
  assert.ok(await page.locator("#import-headland.needed").isVisible());
  assert.ok(await page.isVisible("#import-again"));
  assert.equal(await page.textContent("#import-pending"), "noordkavel.kml");
  await shot("field-import-missing-headlands");

  // Too shallow for the robot's turns: the server's reason, and the input still asked for.
  await page.fill("#import-headland", "5");
  await page.press("#import-headland", "Enter");
  await page.waitForFunction(() => /too shallow/.test(document.querySelector("#import-log li .result").textContent));
  assert.match(await page.textContent("#import-log li .result"), /a headland of 5 m is too shallow for the robot's turns.*give a headland width of 10 m or more$/);
  assert.equal(await page.evaluate(() => document.activeElement?.id), "import-headland");
  assert.equal(await page.getAttribute("#import-headland", "aria-invalid"), "true");

  await page.fill("#import-headland", "12");
  await page.click("#import-again");
  await page.waitForSelector("#import-log li.ok");
  const text = await page.textContent("#import-log li.ok .result");
  const m = text.match(/^imported as field Noordkavel \(id (\d+), (\d+) passes\) · end headlands 12 m, rows by the longest edge \((\d+\.\d)°\)$/);
  assert.ok(m, text);
  assert.equal(await page.locator("#import-log li").count(), 1, "one line per file, however often it went");
  const detail = await getJson(`/api/fields/${m[1]}`);
  assert.equal(Number(m[2]), detail.summary.passes, "the pass count shown is the server's");
  assert.ok(detail.summary.passes >= 10, `a 30 m wide field at 1.5 m has ${detail.summary.passes} passes`);
  assert.deepEqual([detail.summary.headlands.layout, detail.summary.headlands.headland_width_m], ["end headlands", 12]);
  assert.equal(m[3], ((Math.round(detail.summary.headlands.row_bearing_deg * 10) / 10) % 360).toFixed(1), "the bearing to 0.1° in [0, 360)");
  assert.equal(detail.version, 1);
  assert.equal(await page.getAttribute("#import-headland", "aria-invalid"), "false");
  assert.ok(await page.isHidden("#import-again"));
  // Listed and selected, with the same pass count in the mission panel.
  assert.equal(await page.$eval("#field", (s) => s.selectedOptions[0].textContent), "Noordkavel");
  assert.ok((await page.textContent("#field-summary")).startsWith(`${detail.summary.passes} passes · `));
  await shot("field-import-derived");
});

test("a file of several parcels draws them on the map; a click on one imports that one", async () => {
  // What the server answers for the file: the choices the console has to offer.
  const form = new FormData();
  form.append("files", new Blob([GEOJSON]), "parcels.geojson");
  const refused = await fetch(`${base}/api/fields`, { method: "POST", body: form, headers: auth });
  assert.equal(refused.status, 422);
  const { choices } = await refused.json();
  assert.equal(choices.length, 3);

  await choose("parcels.geojson", GEOJSON, "application/geo+json");
  await page.waitForSelector("#candidates:not([hidden])");
  assert.equal(await page.textContent("#import-log li.ask .result"), "3 fields in the file: pick one on the map or in the list");
  assert.deepEqual(await page.$$eval("#candidate-list button", (bs) => bs.map((b) => b.textContent)),
    choices.map((c) => `${c.index} · ${c.name} · ${c.area_ha.toFixed(2)} ha`));
  assert.deepEqual(choices.map((c) => c.name), PARCELS.map(([name]) => name));
  await page.waitForFunction(() => window.rowpilot.app.map.candidates.length === 3);
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  // The view is fitted to them: every corner on the canvas, and each parcel filled where it lies.
  const size = await page.$eval("#map", (c) => [c.width, c.height]);
  for (const [name, ring] of PARCELS) {
    for (const corner of ring) {
      const [sx, sy] = await screenOf(corner);
      assert.ok(sx > 0 && sx < size[0] && sy > 0 && sy < size[1], `${name}'s corner ${corner} at ${sx.toFixed(0)}, ${sy.toFixed(0)} is on the map`);
    }
    const [sx, sy] = await screenOf(inside(ring, 0.5));
    const [r, g, b] = await page.$eval("#map", (c, [x, y]) => [...c.getContext("2d").getImageData(Math.round(x), Math.round(y), 1, 1).data], [sx, sy]);
    assert.ok(r - b > 40, `${name} is drawn in the candidates' orange at ${sx.toFixed(0)}, ${sy.toFixed(0)}: rgb(${r}, ${g}, ${b})`);
  }
  await shot("field-import-candidates");

  // A click inside "Akker midden" on the map picks it; the candidates leave at once.
  const box = await page.locator("#map").boundingBox();
  const [sx, sy] = await screenOf(inside(PARCELS[1][1], 0.3));
  await page.mouse.click(box.x + sx, box.y + sy);
  assert.ok(await page.isHidden("#candidates"));
  assert.equal(await page.evaluate(() => window.rowpilot.app.map.candidates.length), 0);
  await page.waitForSelector("#import-log li.ok:first-child");
  assert.equal(await page.textContent("#import-log li:first-child .files"), "parcels.geojson · field 2 (Akker midden)");
  const text = await page.textContent("#import-log li:first-child .result");
  const m = text.match(/^imported as field Akker midden \(id (\d+), (\d+) passes\) · end headlands 12 m/);
  assert.ok(m, text);
  const detail = await getJson(`/api/fields/${m[1]}`);
  assert.equal(Number(m[2]), detail.summary.passes);
  // It is the parcel clicked: its frame's origin is that parcel's south-west corner.
  const [lon, lat] = wgs84(PARCELS[1][1][0]);
  const o = detail.frame.origin;
  assert.ok(Math.hypot((o.lon - lon) * M_PER_DEG_LON, (o.lat - lat) * M_PER_DEG_LAT) < 0.5, JSON.stringify(o));
  assert.equal(await page.$eval("#field", (s) => s.selectedOptions[0].textContent), "Akker midden");
  await shot("field-import-picked");
});

test("cancel takes the parcels off the map; from the list, the keyboard picks one", async () => {
  await choose("parcels.geojson", GEOJSON, "application/geo+json");
  await page.waitForSelector("#candidates:not([hidden])");
  assert.equal(await page.evaluate(() => document.activeElement?.dataset.index), "1", "the list has the focus");
  await page.click("#candidates-cancel");
  assert.ok(await page.isHidden("#candidates"));
  assert.equal(await page.evaluate(() => window.rowpilot.app.map.candidates.length), 0);
  assert.equal(await page.textContent("#import-log li:first-child .result"), "3 fields in the file: none picked, nothing imported");

  await choose("parcels.geojson", GEOJSON, "application/geo+json");
  await page.waitForSelector("#candidates:not([hidden])");
  await page.keyboard.press("Tab");
  await page.keyboard.press("Tab");
  assert.equal(await page.evaluate(() => document.activeElement?.textContent), "3 · Zuidstuk · 0.42 ha");
  assert.equal(await page.evaluate(() => window.rowpilot.app.map.candidates.find((c) => c.hot)?.label), "3 · Zuidstuk · 0.42 ha",
    "the focused one is marked on the map");
  await page.keyboard.press("Enter");
  await page.waitForSelector("#import-log li.ok:first-child");
  assert.match(await page.textContent("#import-log li:first-child .result"), /^imported as field Zuidstuk \(id \d+, \d+ passes\)/);
  const names = (await getJson("/api/fields")).map((f) => f.name);
  assert.deepEqual(names, ["wageningen-2008", "Noordkavel", "Akker midden", "Zuidstuk"]);
});
