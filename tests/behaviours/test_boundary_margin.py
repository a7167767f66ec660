"""The boundary margin (paper §5: "enlarge slightly the field area polygon" where no fence or
ditch bounds the field): StopOutsideField lets the robot reach that far beyond the field."""

from __future__ import annotations

import dataclasses

import pytest

from rowpilot.field import FieldError, build_field
from rowpilot.field.synthetic import EDGE_ROWS, FieldLayout, make_field
from rowpilot.geometry.polygon import point_in_ring
from rowpilot.navigator import _rings
from rowpilot.planning.mission import Mission


def _field(margin: float | None):
    defn = make_field(FieldLayout())
    return build_field(defn.with_settings(boundary_margin_m=margin))


def test_the_rings_stop_outside_field_tests_grow_by_the_margin():
    plain = _rings(Mission.for_run(_field(None)))[1]
    grown = _rings(Mission.for_run(_field(0.3)))[1]
    assert len(plain) == len(grown) == 1
    from shapely.geometry import Polygon

    a, b = Polygon(plain[0]), Polygon(grown[0])
    assert b.contains(a)
    # Grown by 0.3 m all round (mitred): the area gains about the perimeter × 0.3 m.
    assert b.area - a.area == pytest.approx(a.length * 0.3, rel=0.02)
    corner = max(plain[0], key=lambda p: p[0] + p[1])
    out = (corner[0] + 0.2, corner[1] + 0.2)
    assert not point_in_ring(*out, plain[0]) and point_in_ring(*out, grown[0])


@pytest.mark.parametrize("bad", [-0.1, 2.5, float("nan")])
def test_a_margin_out_of_range_is_refused_by_name(bad):
    with pytest.raises(FieldError) as err:
        _field(bad)
    assert "boundary_margin_m must be from 0 to 2 m, got" in str(err.value)


def test_the_margin_rides_in_every_format():
    from rowpilot.field.geojson import parse_geojson, to_geojson
    from rowpilot.field.io import parse_file
    from rowpilot.field.isoxml import to_isoxml
    from rowpilot.field.kml import to_kml
    from rowpilot.field.textdir import definition_from_texts, folder_files

    defn = _field(0.3).definition
    assert parse_geojson(to_geojson(defn), "f.geojson").settings.boundary_margin_m == 0.3
    assert parse_file(to_kml(defn).encode(), "f.kml", "kml").settings.boundary_margin_m == 0.3
    iso = parse_file(to_isoxml(defn).encode(), "f.xml", "isoxml")
    assert iso.settings.boundary_margin_m == 0.3
    folder = definition_from_texts(folder_files(defn), "f")
    assert folder.settings.boundary_margin_m == 0.3
    assert "boundary_margin_m = 0.3\n" in folder_files(defn)["field.toml"]
    assert (
        "boundary_margin_m"
        not in folder_files(
            dataclasses.replace(
                defn, settings=dataclasses.replace(defn.settings, boundary_margin_m=None)
            )
        )["field.toml"]
    )


def test_a_field_surveyed_as_the_paper_did_drives_its_edge_pass_with_a_margin():
    # Issue 13's field: 24 m × 50 m, rows at 37°, headland boundaries skewed 8°, southern
    # hemisphere, the first row the middle of the first three-row bed (0.75 m from the edge):
    # the 1.75 m robot sticks out 12.5 cm on the first pass.
    from rowpilot.headless.report import build_report
    from rowpilot.headless.simulation import SimConfig, Simulation

    layout = EDGE_ROWS
    defn = make_field(layout)
    plain = build_field(defn)
    stopped = build_report(Simulation(plain, SimConfig(seed=1, passes=1)).run())
    assert stopped["stopped_outside_field"]
    assert stopped["stop_outside_field_events"][0]["t"] < 1.0
    margin = build_field(defn.with_settings(boundary_margin_m=0.3))
    report = build_report(Simulation(margin, SimConfig(seed=1, passes=1)).run())
    assert not report["stopped_outside_field"], report["stop_outside_field_events"]
    assert report["passes_completed"] == 1
