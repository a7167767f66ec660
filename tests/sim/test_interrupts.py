"""Every kind of interruption headless (``rowpilot simulate --interrupt T:KIND``): the run is
interrupted mid-pass, the operator (or the fix) ends it as a user would, and the run completes
with the hoe working on from where it stopped and nothing missed at the join."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rowpilot.field.io import load_field
from rowpilot.headless.interrupts import DOWN_S, Interrupt, parse_interrupt
from rowpilot.headless.report import build_report
from rowpilot.headless.simulation import SimConfig, Simulation

EXAMPLE = Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008"


@pytest.fixture(scope="module")
def example():
    return load_field(EXAMPLE)


@pytest.mark.parametrize("kind", ["estop", "rtk-float", "rtk-loss", "link", "crash"])
def test_each_interruption_mid_pass_is_resumed_where_it_stopped(example, kind):
    cfg = SimConfig(seed=0, passes=2, speed_mps=0.5, interrupts=(Interrupt(40.0, kind),))
    result = Simulation(example, cfg).run()
    assert result.mission_complete and result.emergency == {}
    (i,) = result.interruptions
    assert i["kind"] == kind and i["t_s"] == pytest.approx(40.0, abs=0.1)
    # Resumed once it was over (the operator's reset, or RTK fixed again).
    assert DOWN_S <= i["resumed_t_s"] - i["t_s"] <= DOWN_S + 0.5
    assert i["join_m"] < 0.10, i
    cov = build_report(result)["coverage"]
    assert cov["true"]["fraction"] >= 0.98 and cov["true"]["gaps"]["features"] == []
    # The record (GNSS-measured) at most a sliver just over 5 cm where the measured poses
    # either side of the join disagree.
    assert sum(g["properties"]["area_m2"] for g in cov["gaps"]["features"]) < 0.05


def test_a_kill_loses_the_unflushed_half_second_and_the_run_goes_on_from_the_last_sample(
    example,
):
    cfg = SimConfig(seed=0, passes=2, speed_mps=0.5, interrupts=(Interrupt(40.0, "crash"),))
    result = Simulation(example, cfg).run()
    t = result.samples.t
    # No sample from the last half second before the kill, nor while the process was down.
    assert not any(39.55 < v < 40.0 + DOWN_S for v in t)
    assert t == sorted(t)


def test_interrupts_are_parsed_and_refused_by_name():
    assert parse_interrupt("60:estop") == Interrupt(60.0, "estop")
    with pytest.raises(ValueError, match="give T:KIND"):
        parse_interrupt("60")
    with pytest.raises(ValueError, match="KIND is one of estop, rtk-float, rtk-loss, link, crash"):
        parse_interrupt("60:boom")
    with pytest.raises(ValueError, match="positive number of seconds"):
        parse_interrupt("-3:estop")


def test_the_cli_reports_each_interruption_its_join_and_the_coverage(tmp_path):
    report = tmp_path / "r.json"
    args = ["--passes", "2", "--speed", "0.5", "--interrupt", "30:estop", "--interrupt", "60:crash"]
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "rowpilot",
            "simulate",
            str(EXAMPLE),
            *args,
            "--report",
            str(report),
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert "interrupted (estop) at t=30.0 s, resumed at t=38.0 s, the hoe worked on" in res.stdout
    assert "interrupted (crash) at t=60.0 s, resumed at t=68.0 s" in res.stdout
    r = json.loads(report.read_text())
    assert [i["kind"] for i in r["interruptions"]] == ["estop", "crash"]
    assert r["mission_complete"] and r["coverage"]["true"]["fraction"] >= 0.98
    bad = subprocess.run(
        [sys.executable, "-m", "rowpilot", "simulate", str(EXAMPLE), "--interrupt", "x:estop"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 1
    assert bad.stderr.strip() == "error: --interrupt 'x:estop': 'x' is not a time in seconds"
