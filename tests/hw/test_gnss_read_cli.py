"""`rowpilot gnss read` as users run it: the installed entry point on a written log."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from datetime import date
from pathlib import Path

from rowpilot.hw.nmea import NmeaEpoch, encode_epoch
from rowpilot.sensors.fix import FixQuality

ROWPILOT = Path(sys.executable).with_name("rowpilot")
KEYS = {
    "sentences",
    "valid",
    "bad_checksum",
    "unparsed",
    "fixes",
    "rtk_fixed",
    "rtk_float",
    "first_time",
    "last_time",
}


def run(*args: str) -> subprocess.CompletedProcess[str]:
    exe = [str(ROWPILOT)] if ROWPILOT.exists() else [sys.executable, "-m", "rowpilot"]
    return subprocess.run([*exe, *args], capture_output=True, text=True, timeout=60)


def write_log(path: Path) -> Path:
    """Ten epochs (RTK fixed, two float, one without a fix) with a bad checksum, a truncated
    line, garbage, a binary blob and a GSV."""
    base = NmeaEpoch(
        time_s=36000.1,
        date=date(2008, 1, 14),
        quality=FixQuality.RTK_FIXED,
        lat_deg=51.98765,
        lon_deg=5.66123,
        height_m=2.0,
        satellites=10,
        hdop=0.8,
        heading_deg=17.0,
    )
    quality = [FixQuality.RTK_FIXED] * 10
    quality[4] = quality[5] = FixQuality.RTK_FLOAT
    quality[8] = FixQuality.NONE
    lines: list[bytes] = []
    for k, q in enumerate(quality):
        e = replace(base, time_s=base.time_s + 0.1 * k, quality=q)
        lines += [s.encode() for s in encode_epoch(e)]
    lines[13] = lines[13].replace(b",A,", b",V,")  # RMC status flipped: checksum broken
    lines[20] = lines[20][:12]  # a VTG truncated: "$GPVTG,,T,,M"
    lines.insert(30, b"not nmea at all")
    lines.insert(31, bytes(range(10, 13)) + b"\x80\x81$\xff")  # a little binary (a CR in it)
    lines.insert(40, b"$GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00*74")
    path.write_bytes(b"\r\n".join(lines) + b"\r\n")
    return path


def test_gnss_read_json_is_one_object_with_the_counts(tmp_path):
    log = write_log(tmp_path / "run.nmea")
    res = run("gnss", "read", str(log), "--json")
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("\n") == 1  # exactly one JSON object
    s = json.loads(res.stdout)
    assert set(s) == KEYS
    assert s == {
        "sentences": 64,
        "valid": 58,
        "bad_checksum": 1,
        # the truncated VTG, the garbage, the blob's two pieces (its LF ends a line; then
        # "\x80\x81" before its "$" and "$\xff"), the GSV
        "unparsed": 5,
        "fixes": 9,
        "rtk_fixed": 7,
        "rtk_float": 2,
        "first_time": "2008-01-14T10:00:00.100Z",
        "last_time": "2008-01-14T10:00:01.000Z",
    }
    assert s["sentences"] == s["valid"] + s["bad_checksum"] + s["unparsed"]


def test_gnss_read_prints_a_summary(tmp_path):
    log = write_log(tmp_path / "run.nmea")
    res = run("gnss", "read", str(log))
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert f"file: {log}\n" in out
    assert "sentences: 64 (valid 58, bad checksum 1, unparsed 5)\n" in out
    assert "valid by type: GGA 10, RMC 9, VTG 9, GST 10, HDT 10, HRP 10\n" in out
    assert "types not read: GPGSV 1\n" in out
    assert "fixes: 9 (RTK fixed 7, RTK float 2)\n" in out
    assert "time: 2008-01-14T10:00:00.100Z to 2008-01-14T10:00:01.000Z\n" in out


def test_an_empty_log_has_no_times(tmp_path):
    log = tmp_path / "empty.nmea"
    log.write_bytes(b"")
    s = json.loads(run("gnss", "read", str(log), "--json").stdout)
    assert s["sentences"] == 0 and s["first_time"] is None and s["last_time"] is None


def test_an_unreadable_log_is_one_error_line_and_exit_2(tmp_path):
    missing = tmp_path / "missing.nmea"
    res = run("gnss", "read", str(missing), "--json")
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr == f"error: {missing}: No such file or directory\n"
    res = run("gnss", "read", str(tmp_path))
    assert res.returncode == 2 and res.stderr == f"error: {tmp_path}: Is a directory\n"
