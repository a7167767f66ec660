"""Roll compensation on a side slope (the paper's §5): the antennas 2 m up move 2 m · sin 5° =
17.4 cm downhill; with the IMU's roll and pitch the hoe follows its path as on a flat field,
without them it runs 17 cm uphill of it, on every pass."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rowpilot.field.io import load_field
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation
from rowpilot.sensors.gnss_sim import default_gnss

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
OFFSET_CM = 200.0 * math.sin(math.radians(5.0))  # 17.43


@pytest.fixture(scope="module")
def example():
    return load_field(EXAMPLE)


def _passes(example, **kw):
    r = build_report(Simulation(example, SimConfig(passes=2, **kw)).run())
    assert r["passes_completed"] == 2 and r["emergency"] == {} and not r["stopped_outside_field"]
    return r["passes"]


def test_exact_gnss_on_a_side_slope_with_and_without_compensation(example):
    exact = default_gnss(sigma_rtk_fixed_m=0.0, heading_sigma_deg=0.0)
    comp = _passes(example, seed=1, gnss=exact, slope_deg=5.0)
    raw = _passes(example, seed=1, gnss=exact, slope_deg=5.0, roll_compensation=False)
    for p in comp:  # what is left: the IMU's 0.05° noise and 0.03° bias, at 2 m
        true = p["true_lateral_error_cm"]
        assert abs(true["mean"]) < 0.2 and true["std"] < 0.5, p
    # Uphill is left on the first pass and right on the second: the same side of the field.
    for p, sign in zip(raw, (1.0, -1.0), strict=True):
        true = p["true_lateral_error_cm"]
        assert true["mean"] == pytest.approx(sign * OFFSET_CM, abs=0.5), p
        assert abs(p["lateral_error_cm"]["mean"]) < 0.5, p  # the GPS says all is well


def test_a_side_slope_with_compensation_keeps_the_flat_field_figures(example):
    flat = _passes(example, seed=0)
    slope = _passes(example, seed=0, slope_deg=5.0)
    raw = _passes(example, seed=0, slope_deg=5.0, roll_compensation=False)
    for f, s, r, sign in zip(flat, slope, raw, (1.0, -1.0), strict=True):
        lat = s["lateral_error_cm"]
        assert lat["std"] <= 1.6 and abs(lat["mean"]) <= 0.3, s
        assert max(abs(lat["min"]), abs(lat["max"])) < 6.0, s
        # Against the truth the slope run is the flat run (the GNSS noise is the same).
        assert s["true_lateral_error_cm"]["mean"] == pytest.approx(
            f["true_lateral_error_cm"]["mean"], abs=0.3
        )
        assert s["true_lateral_error_cm"]["std"] == pytest.approx(
            f["true_lateral_error_cm"]["std"], abs=0.2
        )
        offset = r["true_lateral_error_cm"]["mean"] - f["true_lateral_error_cm"]["mean"]
        assert offset == pytest.approx(sign * OFFSET_CM, abs=1.0), r


def test_simulate_on_a_slope_from_the_command_line(tmp_path, capsys):
    from rowpilot.cli import main

    report = tmp_path / "r.json"
    args = ["simulate", str(EXAMPLE), "--passes", "1", "--slope-deg", "5", "--report", str(report)]
    assert main([*args, "--no-roll-compensation", "--gnss-nmea"]) == 0
    out = capsys.readouterr().out
    assert "5° side slope, no roll compensation, GNSS through NMEA" in out.splitlines()[0]
    import json

    r = json.loads(report.read_text())
    assert r["settings"]["slope_deg"] == 5.0 and r["settings"]["roll_compensation"] is False
    assert r["passes"][0]["true_lateral_error_cm"]["mean"] == pytest.approx(OFFSET_CM, abs=1.0)
    assert main([*args, "--gnss-timeout-s", "0"]) == 1
    assert capsys.readouterr().err.strip() == "error: the GNSS timeouts must be positive"
