"""The graded GNSS policy (``gnss_policy``): RTK fixed works, a degraded fix holds the robot (or
slows it, or drives on as the paper did), back to work only after RTK has been fixed for a set
time; a flickering fix gives one event pair, not one per flicker — on its own and in the
simulator driving the example field, whose first pass runs at the field's edge."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowpilot.field.errors import FieldError, Where
from rowpilot.field.io import load_field
from rowpilot.field.model import FieldSettings
from rowpilot.field.validate import check_settings
from rowpilot.gnss_policy import GnssGate, GnssPolicy, check_policy, policy_from
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation
from rowpilot.sensors.fix import FixQuality
from rowpilot.sensors.gnss_sim import Dropout, default_gnss

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"
FIXED, FLOAT = FixQuality.RTK_FIXED, FixQuality.RTK_FLOAT


def _flicker(t: float) -> FixQuality:
    """RTK fixed, then float for half of every second from 10 s to 70 s."""
    return FLOAT if 10.0 <= t < 70.0 and (t - 10.0) % 1.0 < 0.5 else FIXED


def test_a_fix_flickering_at_1_hz_for_a_minute_gives_one_event_pair():
    gate = GnssGate(GnssPolicy("hold", fixed_for_s=3.0))
    limits = {}
    for k in range(1000):  # 100 s at 10 Hz
        t = round(0.1 * k, 1)
        limits[t] = gate.step(t, _flicker(t), True)
    events = gate.take_events()
    assert [(e.t_s, e.data["gnss"]) for e in events] == [(10.0, "degraded"), (72.5, "working")]
    assert events[0].reason == "GNSS rtk_float: holding until RTK fixed for 3 s"
    # Held from the first float reading until RTK has been fixed 3 s on end (69.5 to 72.5).
    assert all(limits[t] == 0.0 for t in limits if 10.0 <= t < 72.5)
    assert all(limits[t] is None for t in limits if t < 10.0 or t >= 72.5)


@pytest.mark.parametrize(("mode", "limit"), [("hold", 0.0), ("slow", 0.1), ("drive", None)])
def test_each_mode_limits_the_speed_while_degraded(mode, limit):
    gate = GnssGate(GnssPolicy(mode, slow_mps=0.1, fixed_for_s=2.0))
    assert gate.step(0.0, FIXED, True) is None
    assert gate.step(0.1, FixQuality.DGPS, True) == limit
    assert gate.step(0.2, FIXED, True) == limit  # not for long enough yet
    assert gate.step(2.1, FIXED, True) == limit
    assert gate.step(2.2, FIXED, True) is None  # fixed 2.0 s on end
    # Without a position the gate holds too (StopOnEmergency stops the robot after 1 s).
    assert gate.step(2.3, FIXED, False) == limit


def test_the_policy_is_a_field_setting_checked_by_name():
    assert policy_from(None, None, None) == GnssPolicy("hold", 0.1, 3.0)
    assert policy_from("slow", 0.2, 5.0) == GnssPolicy("slow", 0.2, 5.0)
    assert check_policy("crawl", None, None) == (
        "gnss_degraded must be one of hold, slow, drive, not 'crawl'"
    )
    assert "gnss_fixed_s must be above 0" in str(check_policy(None, None, -1.0))
    with pytest.raises(FieldError, match="gnss_slow_mps must be above 0 and at most 2"):
        check_settings(FieldSettings(gnss_slow_mps=3.0), Where("field.toml", 5))


def test_the_example_field_held_through_a_minute_of_flickering_fix_is_worked_whole():
    field = load_field(EXAMPLE)
    drops = tuple(Dropout(40.0 + k, 40.5 + k, FLOAT) for k in range(60))
    result = Simulation(field, SimConfig(seed=2, gnss=default_gnss(dropouts=drops), passes=1)).run()
    turns = [e for e in result.events if e.data and "gnss" in e.data]
    # One pair: held at the first float reading, back once fixed 3 s after the last (99.5 s).
    assert [e.data["gnss"] for e in turns] == ["degraded", "working"]
    assert turns[0].t_s == pytest.approx(40.0, abs=0.2) and turns[1].t_s == pytest.approx(
        102.5, abs=0.2
    )
    assert result.mission_complete and result.emergency == {} and not result.stopped_outside_field
    s = result.samples
    held = [v for t, v in zip(s.t, s.speed, strict=True) if 41.0 < t < 102.3]
    assert max(abs(v) for v in held) < 0.01, "it stood while the fix flickered"
    # It stood with the hoe down and went on from where it stood: the pass has no gap.
    cov = build_report(result)["coverage"]
    assert cov["fraction"] >= 0.99 and cov["true"]["fraction"] >= 0.99
    assert cov["gaps"]["features"] == [] and cov["true"]["gaps"]["features"] == []


def test_driving_on_as_the_paper_did_is_stopped_after_5_s_of_float():
    field = load_field(EXAMPLE)
    gnss = default_gnss(dropouts=(Dropout(40.0, 50.0, FLOAT),))
    cfg = SimConfig(seed=2, gnss=gnss, passes=1, gnss_policy=GnssPolicy("drive"))
    result = Simulation(field, cfg).run()
    assert "gnss" in result.emergency or result.stopped_outside_field
    held = SimConfig(seed=2, gnss=gnss, passes=1)  # the default: hold, no emergency
    result = Simulation(field, held).run()
    assert result.mission_complete and result.emergency == {}
