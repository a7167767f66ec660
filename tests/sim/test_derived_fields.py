"""Fields derived from a boundary alone, as farm software exports them, driven whole in the
simulator: a register parcel (end headlands), a Google Earth trapezoid turning right first (end
headlands, a leaning side), an ISOXML hexagon (headland ring) — no StopOutsideField, every pass,
the straight-pass figures."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from rowpilot.field import build_field
from rowpilot.field.derive import DeriveOptions
from rowpilot.field.io import parse_file
from rowpilot.geometry import FieldFrame
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation
from rowpilot.planning.route import turn_room

FRAME = FieldFrame(-34.61, -58.95)  # a farm west of Buenos Aires: the southern hemisphere


def _lonlat(xy):
    pts = [FRAME.point_to_wgs84(x, y) for x, y in xy]
    return [[round(p.lon, 9), round(p.lat, 9)] for p in [*pts, pts[0]]]


def register_parcel(xy) -> bytes:
    """A parcel as a public register's GeoJSON download has it: one Feature, its attributes."""
    return json.dumps(
        {
            "type": "Feature",
            "properties": {"partida": "04-123456", "superficie_ha": 0.14},
            "geometry": {"type": "Polygon", "coordinates": [_lonlat(xy)]},
        }
    ).encode()


def google_earth(xy, name: str) -> bytes:
    coords = " ".join(f"{lon:.9f},{lat:.9f},0" for lon, lat in _lonlat(xy))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2">
<Document><name>Lotes.kml</name>
 <Placemark><name>{name}</name><Polygon><tessellate>1</tessellate><outerBoundaryIs><LinearRing>
  <coordinates>{coords}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>
</Document></kml>
""".encode()


def isoxml_boundary(xy, name: str) -> bytes:
    """A task file as a terminal exports a field it recorded: the boundary (PLN A=1) only."""
    pnts = "".join(f'<PNT A="2" C="{lat:.9f}" D="{lon:.9f}"/>' for lon, lat in _lonlat(xy)[:-1])
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ISO11783_TaskData VersionMajor="4" VersionMinor="3" ManagementSoftwareManufacturer="Terminal"
 ManagementSoftwareVersion="2.1" DataTransferOrigin="2">
 <PFD A="PFD1" C="{name}" D="2400"><PLN A="1" B="Grenze"><LSG A="1">{pnts}</LSG></PLN></PFD>
</ISO11783_TaskData>
""".encode()


CASES = {
    "register parcel, end headlands": (
        register_parcel([(0, 0), (24, 0), (24, 60), (0, 60)]),
        "parcela.geojson",
        "geojson",
        DeriveOptions(12.0, 0.0, turn_room),
        {},
        "end headlands",
    ),
    "Google Earth trapezoid, first turn right": (
        google_earth([(0, 0), (30, 0), (26, 70), (3, 75)], "Lote 7"),
        "lotes.kml",
        "kml",
        DeriveOptions(12.0, None, turn_room),
        {"first_turn": "right"},
        "end headlands",
    ),
    "terminal hexagon, headland ring": (
        isoxml_boundary([(10, 0), (30, 0), (40, 30), (30, 60), (10, 60), (0, 30)], "Hex"),
        "TASKDATA.XML",
        "isoxml",
        DeriveOptions(12.0, 90.0, turn_room),
        {},
        "headland ring",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_derived_field_is_driven_whole(case):
    data, name, fmt, opts, settings, layout = CASES[case]
    defn = parse_file(data, name, fmt, derive=opts)
    assert defn.derived is not None and defn.derived.layout == layout
    field = build_field(replace(defn, name=defn.name or "lote"))
    result = Simulation(field, SimConfig(seed=4, **settings)).run()
    report = build_report(result)
    assert not report["stopped_outside_field"], report["stop_outside_field_events"]
    assert report["emergency"] == {}
    assert report["passes_completed"] == report["pass_count"] >= 10
    for p in report["passes"]:
        assert p["lateral_error_cm"]["std"] <= 2.0, p
        assert p["true_lateral_error_cm"]["std"] <= 2.5, p


def test_a_field_with_a_pond_is_driven_whole_in_cells():
    import math

    from rowpilot.field.errors import Where
    from rowpilot.field.model import FieldDefinition, Ring
    from rowpilot.planning import plan_passes

    def ring(xy) -> Ring:
        return Ring(tuple(FRAME.point_to_wgs84(x, y) for x, y in xy), Where("vijver.geojson"))

    pond = [
        (32 + 4 * math.cos(a / 12 * math.pi), 45 + 4 * math.sin(a / 12 * math.pi))
        for a in range(24)
    ]
    defn = FieldDefinition(
        "met vijver", ring([(0, 0), (64, 0), (64, 90), (0, 90)]), (), (), no_go=(ring(pond),)
    )
    from rowpilot.field.derive import derive_field

    field = build_field(derive_field(defn, DeriveOptions(12.0, 0.0, turn_room)))
    plan = plan_passes(field)
    assert len(plan.cells) == 4 and len(plan.transits) == 2
    result = Simulation(field, SimConfig(seed=1)).run()
    report = build_report(result)
    assert not report["stopped_outside_field"], report["stop_outside_field_events"]
    assert report["emergency"] == {}
    assert report["passes_completed"] == report["pass_count"] == len(plan.passes)
    for p in report["passes"]:
        assert p["lateral_error_cm"]["std"] <= 2.0, p
        assert p["true_lateral_error_cm"]["std"] <= 2.5, p
    transits = [
        e for e in result.events if e.kind.value == "headland_path" and "transit" in e.reason
    ]
    assert len(transits) == 2


def test_a_boundary_with_an_ab_curve_gets_curved_passes_and_is_driven_whole():
    import math

    from rowpilot.field.derive import derive_field
    from rowpilot.field.errors import Where
    from rowpilot.field.model import FieldDefinition, Ring, Row
    from rowpilot.planning import plan_passes

    # A 60 m × 70 m field whose guidance line is an AB curve: an arc of radius 80 m.
    arc = [(15 + 80 - 80 * math.cos(t / 100), 5 + 80 * math.sin(t / 100)) for t in range(80)]
    geo = [FRAME.point_to_wgs84(x, y) for x, y in arc]
    curve = Row(geo[0], geo[-1], Where("bocht.kml"), tuple(geo[1:-1]))
    outline = Ring(
        tuple(FRAME.point_to_wgs84(x, y) for x, y in [(0, 0), (60, 0), (60, 70), (0, 70)]),
        Where("bocht.kml"),
    )
    defn = derive_field(
        FieldDefinition("bocht", outline, (), (curve,)), DeriveOptions(12.0, None, turn_room)
    )
    assert defn.derived is not None and defn.derived.direction_from == "guidance line"
    field = build_field(defn)
    plan = plan_passes(field)
    assert len(plan.passes) == 16 and all(p.curved for p in plan.passes)
    report = build_report(Simulation(field, SimConfig(seed=2)).run())
    assert not report["stopped_outside_field"], report["stop_outside_field_events"]
    assert report["passes_completed"] == report["pass_count"] == 16
    for p in report["passes"]:
        assert p["lateral_error_cm"]["std"] <= 2.0, p
