"""Surveys: capture P1..P8 and A..D, fix points, refuse poor fixes, and turn into a field."""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime

import pytest

from rowpilot.field.io import load_field, save_field
from rowpilot.field.synthetic import FieldLayout, layout_geopoints
from rowpilot.planning import plan_passes
from rowpilot.survey import (
    LABELS,
    FixQuality,
    Survey,
    SurveyError,
    SurveyPoint,
    SurveyStore,
    average_samples,
)

T0 = datetime(2008, 1, 14, 10, 0, tzinfo=UTC)


def _point(lat, lon, fix=FixQuality.RTK_FIXED):
    return SurveyPoint(lat, lon, fix, 10, T0.isoformat(), 0.004)


def _complete(store: SurveyStore, name: str, layout: FieldLayout):
    survey = store.create(name, now=T0)
    for label, g in layout_geopoints(layout).items():
        survey = survey.capture(label, _point(g.lat, g.lon))
    store.save(survey)
    return survey


def test_points_are_asked_for_in_order_and_missing_ones_named(tmp_path):
    store = SurveyStore(tmp_path / "surveys")
    survey = store.create("trial", now=T0)
    assert survey.next_label() == "P1" and survey.missing() == list(LABELS)
    survey = survey.capture("P1", _point(51.98, 5.66)).capture("P3", _point(51.981, 5.66))
    assert survey.next_label() == "P2"
    with pytest.raises(
        SurveyError, match=r"incomplete: missing P2, P4, P5, P6, P7, P8, A, B, C, D"
    ):
        survey.to_definition()


def test_poor_fix_is_refused_unless_forced():
    survey = Survey("s")
    with pytest.raises(
        SurveyError, match=r"P1: GNSS fix is rtk_float, not rtk_fixed; capture refused"
    ):
        survey.capture("P1", _point(51.98, 5.66, FixQuality.RTK_FLOAT))
    forced = survey.capture("P1", _point(51.98, 5.66, FixQuality.RTK_FLOAT), force=True)
    assert forced.points["P1"].fix is FixQuality.RTK_FLOAT
    with pytest.raises(SurveyError, match="unknown survey point 'P9'"):
        survey.capture("P9", _point(51.98, 5.66))
    with pytest.raises(SurveyError, match=r"latitude 100\.0 is out of range"):
        survey.capture("P2", _point(100.0, 5.66))


def test_store_roundtrip_and_fixing_a_wrong_point(tmp_path):
    store = SurveyStore(tmp_path)
    survey = store.create("trial", now=T0).capture("A", _point(51.98, 5.66))
    store.save(survey)
    back = store.load("trial")
    assert back == survey
    store.save(back.capture("A", _point(51.9801, 5.6601)))  # re-captured
    assert store.load("trial").points["A"].lat == 51.9801
    store.save(store.load("trial").remove("A"))
    assert "A" not in store.load("trial").points
    assert store.names() == ["trial"]
    doc = json.loads((tmp_path / "trial.json").read_text())
    assert doc["name"] == "trial" and doc["points"] == {}
    with pytest.raises(SurveyError, match="already exists"):
        store.create("trial")
    with pytest.raises(SurveyError, match=r"invalid survey name '\.\./x'"):
        store.create("../x")


def test_complete_survey_becomes_the_same_field(tmp_path):
    layout = FieldLayout(lat_deg=-34.6, lon_deg=-58.4, bearing_deg=200.0, width_m=12.0)
    store = SurveyStore(tmp_path / "surveys")
    survey = _complete(store, "pampa", layout)
    save_field(survey.to_definition(), tmp_path / "fields" / "pampa")
    field = load_field(tmp_path / "fields" / "pampa")
    assert abs(field.main.area - 12.0 * 45.0) < 0.01
    assert abs(field.working_width_m - 1.5) < 1e-4  # files keep 1e-10° (11 µm)
    assert len(plan_passes(field).passes) == 8
    assert sorted(p.name for p in (tmp_path / "fields" / "pampa").iterdir()) == [
        "field.toml",
        "field.txt",
        "headland1.txt",
        "headland2.txt",
        "path.txt",
    ]


def test_averaging_samples_takes_the_mean_and_the_worst_fix():
    samples = [
        (51.98 + d * 1e-7, 5.66 - d * 1e-7, FixQuality.RTK_FIXED) for d in (-1.0, 0.0, 1.0)
    ] + [(51.98, 5.66, FixQuality.RTK_FLOAT)]
    p = average_samples(samples, T0)
    assert p.samples == 4 and p.fix is FixQuality.RTK_FLOAT
    assert abs(p.lat - 51.98) < 1e-12 and abs(p.lon - 5.66) < 1e-12
    # ±1e-7° is ±1.1 cm north and ±0.7 cm east: sigma over four samples
    expected = math.sqrt(
        2 * ((1e-7 * 111_320) ** 2 + (1e-7 * 111_320 * math.cos(math.radians(51.98))) ** 2) / 4
    )
    assert abs(p.std_m - expected) < 1e-6
    across = average_samples(
        [(10.0, 179.9999999, "rtk_fixed"), (10.0, -179.9999999, "rtk_fixed")], T0
    )
    assert abs(abs(across.lon) - 180.0) < 1e-9
