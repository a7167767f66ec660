// WGS84 <-> local metric field frame, the browser twin of backend/rowpilot/geometry/frame.py.
//
// The field frame is a transverse Mercator projection centred on the field
// (+proj=tmerc +lat_0=LAT0 +lon_0=LON0 +k=1 +x_0=0 +y_0=0 +ellps=WGS84), with its origin then
// moved to the field's minimum corner (x0_m, y0_m): x east, y north, metres.
//
// pyproj evaluates tmerc with the Poder/Engsager extended algorithm; here it is Krüger's series
// in the third flattening n to 6th order (Karney 2011, "Transverse Mercator with an accuracy of a
// few nanometers"), with the exact conformal latitude. Both truncate at n^6, so within a few
// hundred kilometres of the central meridian they agree to nanometres (tests/ui/geo.test.mjs
// checks well under a millimetre against pyproj).

/** WGS84 semi-major axis, metres. */
export const WGS84_A = 6378137;
/** WGS84 flattening. */
export const WGS84_F = 1 / 298.257223563;

const DEG = Math.PI / 180;
const N = WGS84_F / (2 - WGS84_F); // third flattening
const E2 = WGS84_F * (2 - WGS84_F);
const E = Math.sqrt(E2);
/** Rectifying radius: a meridian quadrant is A * pi / 2. */
const RECT_A = (WGS84_A / (1 + N)) * (1 + N ** 2 / 4 + N ** 4 / 64 + N ** 6 / 256);

// Krüger coefficients alpha_j (conformal -> rectifying/TM) and beta_j (the inverse), j = 1..6.
const ALPHA = [
  N / 2 - (2 / 3) * N ** 2 + (5 / 16) * N ** 3 + (41 / 180) * N ** 4 - (127 / 288) * N ** 5 +
    (7891 / 37800) * N ** 6,
  (13 / 48) * N ** 2 - (3 / 5) * N ** 3 + (557 / 1440) * N ** 4 + (281 / 630) * N ** 5 -
    (1983433 / 1935360) * N ** 6,
  (61 / 240) * N ** 3 - (103 / 140) * N ** 4 + (15061 / 26880) * N ** 5 +
    (167603 / 181440) * N ** 6,
  (49561 / 161280) * N ** 4 - (179 / 168) * N ** 5 + (6601661 / 7257600) * N ** 6,
  (34729 / 80640) * N ** 5 - (3418889 / 1995840) * N ** 6,
  (212378941 / 319334400) * N ** 6,
];
const BETA = [
  N / 2 - (2 / 3) * N ** 2 + (37 / 96) * N ** 3 - (1 / 360) * N ** 4 - (81 / 512) * N ** 5 +
    (96199 / 604800) * N ** 6,
  (1 / 48) * N ** 2 + (1 / 15) * N ** 3 - (437 / 1440) * N ** 4 + (46 / 105) * N ** 5 -
    (1118711 / 3870720) * N ** 6,
  (17 / 480) * N ** 3 - (37 / 840) * N ** 4 - (209 / 4480) * N ** 5 + (5569 / 90720) * N ** 6,
  (4397 / 161280) * N ** 4 - (11 / 504) * N ** 5 - (830251 / 7257600) * N ** 6,
  (4583 / 161280) * N ** 5 - (108847 / 3991680) * N ** 6,
  (20648693 / 638668800) * N ** 6,
];

/** Wrap a longitude (or a longitude difference) to [-180, 180). */
export function wrapLon(lonDeg: number): number {
  const r = (lonDeg + 180) % 360;
  return (r < 0 ? r + 360 : r) - 180;
}

/** tan(conformal latitude) from tan(geodetic latitude) (Karney 2011, eq. 7-9). */
function tauPrime(tau: number): number {
  const sig = Math.sinh(E * Math.atanh((E * tau) / Math.hypot(1, tau)));
  return tau * Math.hypot(1, sig) - sig * Math.hypot(1, tau);
}

/** tan(geodetic latitude) from tan(conformal latitude), by Newton's method (eq. 19-21). */
function tauFromPrime(taup: number): number {
  let tau = taup / (1 - E2); // a close first guess
  for (let i = 0; i < 8; i++) {
    const tp = tauPrime(tau);
    const dtau =
      ((taup - tp) / Math.hypot(1, tp)) *
      ((1 + (1 - E2) * tau * tau) / ((1 - E2) * Math.hypot(1, tau)));
    tau += dtau;
    if (Math.abs(dtau) <= 1e-14 * Math.max(1, Math.abs(tau))) break;
  }
  return tau;
}

/** Unscaled TM coordinates (xi, eta), in radians of the rectifying sphere, of (phi, dlambda). */
function xiEta(phi: number, lam: number): [number, number] {
  const taup = tauPrime(Math.tan(phi));
  const cl = Math.cos(lam);
  const xip = Math.atan2(taup, cl);
  const etap = Math.asinh(Math.sin(lam) / Math.hypot(taup, cl));
  let xi = xip, eta = etap;
  for (let j = 1; j <= 6; j++) {
    const a = ALPHA[j - 1];
    xi += a * Math.sin(2 * j * xip) * Math.cosh(2 * j * etap);
    eta += a * Math.cos(2 * j * xip) * Math.sinh(2 * j * etap);
  }
  return [xi, eta];
}

/** Meridian arc from the equator to latitude lat0 (degrees), metres: tmerc's northing origin. */
export function meridianArc(lat0Deg: number): number {
  return RECT_A * xiEta(lat0Deg * DEG, 0)[0];
}

/**
 * A transverse Mercator projection on WGS84 with scale 1 on the central meridian lon0 and the
 * northing origin at lat0 (not the equator), as pyproj's
 * `+proj=tmerc +lat_0=LAT0 +lon_0=LON0 +k=1 +x_0=0 +y_0=0 +ellps=WGS84`.
 */
export class TransverseMercator {
  readonly lat0_deg: number;
  readonly lon0_deg: number;
  private readonly xi0: number;

  constructor(lat0_deg: number, lon0_deg: number) {
    this.lat0_deg = lat0_deg;
    this.lon0_deg = lon0_deg;
    this.xi0 = xiEta(lat0_deg * DEG, 0)[0];
  }

  /** WGS84 degrees to projected [easting, northing] metres; longitudes wrap around lon0. */
  forward(latDeg: number, lonDeg: number): [number, number] {
    const [xi, eta] = xiEta(latDeg * DEG, wrapLon(lonDeg - this.lon0_deg) * DEG);
    return [RECT_A * eta, RECT_A * (xi - this.xi0)];
  }

  /** Projected metres to WGS84 [lat, lon] degrees, longitude wrapped to [-180, 180). */
  inverse(x: number, y: number): [number, number] {
    const xi = y / RECT_A + this.xi0;
    const eta = x / RECT_A;
    let xip = xi, etap = eta;
    for (let j = 1; j <= 6; j++) {
      const b = BETA[j - 1];
      xip -= b * Math.sin(2 * j * xi) * Math.cosh(2 * j * eta);
      etap -= b * Math.cos(2 * j * xi) * Math.sinh(2 * j * eta);
    }
    const sx = Math.sin(xip), cx = Math.cos(xip), she = Math.sinh(etap);
    const taup = sx / Math.hypot(she, cx);
    const lat = Math.atan(tauFromPrime(taup)) / DEG;
    const lam = Math.atan2(she, cx) / DEG;
    return [lat, wrapLon(this.lon0_deg + lam)];
  }
}

/** The JSON shape of a field frame. */
export interface FieldFrameLike {
  lat0_deg: number;
  lon0_deg: number;
  x0_m?: number;
  y0_m?: number;
}

/**
 * A local tangent transverse Mercator frame with its origin at the field's minimum corner
 * (rowpilot.geometry.frame.FieldFrame): x east, y north, metres.
 */
export class FieldFrame {
  /** Latitude of the projection centre. */
  readonly lat0_deg: number;
  /** Central meridian. */
  readonly lon0_deg: number;
  /** Easting of the field origin in the projection (subtracted from projected x). */
  readonly x0_m: number;
  /** Northing of the field origin in the projection. */
  readonly y0_m: number;
  private readonly tm: TransverseMercator;

  constructor(lat0_deg: number, lon0_deg: number, x0_m = 0, y0_m = 0) {
    this.lat0_deg = lat0_deg;
    this.lon0_deg = lon0_deg;
    this.x0_m = x0_m;
    this.y0_m = y0_m;
    this.tm = new TransverseMercator(lat0_deg, lon0_deg);
  }

  /** From `{lat0_deg, lon0_deg, x0_m?, y0_m?}` (e.g. a server response). */
  static from(f: FieldFrameLike): FieldFrame {
    return new FieldFrame(f.lat0_deg, f.lon0_deg, f.x0_m ?? 0, f.y0_m ?? 0);
  }

  /** The frame centred on the points with its origin at their minimum x and y (as `around`). */
  static around(points: Iterable<{ lat: number; lon: number }>): FieldFrame {
    const pts = Array.from(points);
    if (!pts.length) throw new Error("a field frame needs at least one point");
    const lat0 = pts.reduce((s, p) => s + p.lat, 0) / pts.length;
    const sin = pts.reduce((s, p) => s + Math.sin(p.lon * DEG), 0) / pts.length;
    const cos = pts.reduce((s, p) => s + Math.cos(p.lon * DEG), 0) / pts.length;
    const centred = new FieldFrame(lat0, Math.atan2(sin, cos) / DEG);
    let x0 = Infinity, y0 = Infinity;
    for (const p of pts) {
      const [x, y] = centred.toLocal(p.lat, p.lon);
      x0 = Math.min(x0, x);
      y0 = Math.min(y0, y);
    }
    return new FieldFrame(centred.lat0_deg, centred.lon0_deg, x0, y0);
  }

  /** WGS84 degrees to field-frame [x, y] metres (works across the antimeridian). */
  toLocal(latDeg: number, lonDeg: number): [number, number] {
    const [x, y] = this.tm.forward(latDeg, lonDeg);
    return [x - this.x0_m, y - this.y0_m];
  }

  /** Field-frame metres to WGS84 [lat, lon] degrees, longitude wrapped to [-180, 180). */
  toWgs84(x: number, y: number): [number, number] {
    return this.tm.inverse(x + this.x0_m, y + this.y0_m);
  }
}
