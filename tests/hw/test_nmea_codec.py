"""NMEA 0183 with real bytes: the encoder's sentences, the reader's counts and epochs."""

from __future__ import annotations

import math
from dataclasses import replace
from datetime import date

import pynmea2
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rowpilot.hw.nmea import (
    GGA_INDICATOR,
    SENTENCE_TYPES,
    NmeaEpoch,
    NmeaReader,
    checksum,
    encode_epoch,
    encode_gga,
    fix_quality_from_gga,
    sentence,
    summarize_nmea,
    to_bytes,
)
from rowpilot.sensors.fix import FixQuality

DAY = date(2008, 1, 14)
EPOCH = NmeaEpoch(
    time_s=10 * 3600.0 + 0.1,
    date=DAY,
    quality=FixQuality.RTK_FIXED,
    lat_deg=51.987654321,
    lon_deg=5.661234567,
    height_m=47.25,
    satellites=12,
    hdop=0.8,
    heading_deg=16.99,
    roll_deg=1.5,
    pitch_deg=-2.25,
    speed_mps=0.3,
    course_deg=17.5,
    sigma_lat_m=0.015,
    sigma_lon_m=0.012,
    sigma_height_m=0.03,
    heading_sigma_deg=0.3,
    diff_age_s=1.0,
    station_id=23,
)
# Published examples: a textbook GGA and Septentrio's HRP (its reference guide's example).
TEXTBOOK_GGA = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
SEPTENTRIO_HRP = "$PSSN,HRP,142657.80,061222,152.236,,-0.708,0.084,,0.181,21,2,2.400,E*23"
GSV = "$GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00*74"


def epochs_of(*eps: NmeaEpoch, types=SENTENCE_TYPES) -> bytes:
    return b"".join(to_bytes(encode_epoch(e, types=types)) for e in eps)


def read_all(data: bytes, reader: NmeaReader | None = None) -> tuple[NmeaReader, list[NmeaEpoch]]:
    r = reader or NmeaReader()
    out = r.feed(data)
    out += r.flush()
    return r, out


def at(k: int, **kw) -> NmeaEpoch:
    """EPOCH k tenths of a second later."""
    return replace(EPOCH, time_s=EPOCH.time_s + 0.1 * k, **kw)


def test_every_sentence_has_a_checksum_pynmea2_accepts():
    for s in encode_epoch(EPOCH):
        body, _, cs = s[1:].partition("*")
        assert int(cs, 16) == checksum(body)
        pynmea2.parse(s, check=True)  # raises on a bad checksum


def test_published_sentences_are_read():
    r, eps = read_all(f"{TEXTBOOK_GGA}\r\n{SEPTENTRIO_HRP}\r\n".encode())
    assert (r.stats.valid, r.stats.bad_checksum, r.stats.unparsed) == (2, 0, 0)
    gga, hrp = eps
    assert gga.quality is FixQuality.GPS and gga.satellites == 8
    assert gga.lat_deg == pytest.approx(48 + 7.038 / 60) and gga.lon_deg == pytest.approx(
        11 + 31 / 60
    )
    assert gga.height_m == pytest.approx(545.4 + 46.9)
    assert hrp.heading_deg == pytest.approx(152.236)
    assert math.isnan(hrp.roll_deg)  # two antennas: no roll
    assert hrp.pitch_deg == pytest.approx(0.708)  # HRP's nose-up −0.708 is Rowpilot's nose-down
    assert hrp.date == date(2022, 12, 6) and hrp.heading_sigma_deg == pytest.approx(0.084)


@pytest.mark.parametrize("kind", SENTENCE_TYPES)
def test_round_trip_of_each_sentence_type(kind):
    # VTG and HDT carry no time: they need a timed sentence (GGA) to make an epoch.
    types = (kind,) if kind in ("GGA", "RMC", "GST", "HRP") else ("GGA", kind)
    _, eps = read_all(epochs_of(EPOCH, types=types))
    (e,) = eps
    assert e.time_s == pytest.approx(EPOCH.time_s) and e.sentences == tuple(
        t for t in SENTENCE_TYPES if t in types
    )
    if kind == "GGA":
        assert e.quality is FixQuality.RTK_FIXED and e.satellites == 12 and e.hdop == 0.8
        assert e.lat_deg == pytest.approx(EPOCH.lat_deg, abs=1e-9)
        assert e.lon_deg == pytest.approx(EPOCH.lon_deg, abs=1e-9)
        assert e.height_m == pytest.approx(47.25) and e.diff_age_s == 1.0 and e.station_id == 23
    elif kind == "RMC":
        assert e.quality is FixQuality.RTK_FIXED and e.date == DAY  # FAA mode R
        assert e.lat_deg == pytest.approx(EPOCH.lat_deg, abs=1e-9)
        assert e.speed_mps == pytest.approx(0.3, abs=1e-3) and e.course_deg == 17.5
    elif kind == "VTG":
        assert e.speed_mps == pytest.approx(0.3, abs=1e-3) and e.course_deg == 17.5
    elif kind == "GST":
        assert (e.sigma_lat_m, e.sigma_lon_m, e.sigma_height_m) == (0.015, 0.012, 0.03)
    elif kind == "HDT":
        assert e.heading_deg == pytest.approx(16.99)
    else:
        assert e.heading_deg == pytest.approx(16.99) and e.heading_sigma_deg == 0.3
        assert e.roll_deg == pytest.approx(1.5) and e.pitch_deg == pytest.approx(-2.25)
        assert e.date == DAY


@settings(max_examples=200, deadline=None)
@given(
    lat=st.floats(-89.999, 89.999),
    lon=st.floats(-179.999, 179.999),
    heading=st.floats(0.0, 359.999),
    t=st.floats(0.0, 86399.9),
)
def test_position_heading_and_time_survive_the_round_trip(lat, lon, heading, t):
    e = replace(EPOCH, lat_deg=lat, lon_deg=lon, heading_deg=heading, time_s=t)
    _, (back,) = read_all(epochs_of(e))
    assert abs(back.lat_deg - lat) * 111_320 < 2e-4  # 1e-7 minute: 0.2 mm
    assert abs(back.lon_deg - lon) * 111_320 < 2e-4
    assert abs((back.heading_deg - heading + 180) % 360 - 180) <= 5e-4
    assert abs(back.time_s - t) <= 0.005 + 1e-9  # hhmmss.ss


@pytest.mark.parametrize(
    "indicator, quality",
    [
        (0, FixQuality.NONE),
        (1, FixQuality.GPS),
        (2, FixQuality.DGPS),
        (3, FixQuality.GPS),
        (4, FixQuality.RTK_FIXED),
        (5, FixQuality.RTK_FLOAT),
        (6, FixQuality.NONE),
        (7, FixQuality.NONE),
        (8, FixQuality.NONE),
        (9, FixQuality.DGPS),
    ],
)
def test_gga_quality_indicator_maps_to_the_core_quality(indicator, quality):
    assert fix_quality_from_gga(indicator) is quality
    line = sentence(f"GPGGA,100000.00,5159.0000,N,00539.0000,E,{indicator},10,0.8,2.0,M,0.0,M,,")
    _, (e,) = read_all((line + "\r\n").encode())
    assert e.quality is quality and e.has_position == (quality is not FixQuality.NONE)


def test_the_encoder_writes_4_5_2_1_0():
    assert GGA_INDICATOR == {
        FixQuality.RTK_FIXED: 4,
        FixQuality.RTK_FLOAT: 5,
        FixQuality.DGPS: 2,
        FixQuality.GPS: 1,
        FixQuality.NONE: 0,
    }
    for q, i in GGA_INDICATOR.items():
        assert encode_gga(replace(EPOCH, quality=q)).split(",")[6] == str(i)


def test_no_fix_writes_empty_fields_and_reads_back_as_none():
    lost = replace(EPOCH, quality=FixQuality.NONE, heading_deg=math.nan)
    lines = encode_epoch(lost)
    assert lines[0].startswith("$GPGGA,100000.10,,,,,0,00,")
    assert lines[4].startswith("$GPHDT,,T*")
    _, (e,) = read_all(to_bytes(lines))
    assert e.quality is FixQuality.NONE and not e.has_position and not e.has_heading


def corrupted_log() -> tuple[bytes, dict[str, int]]:
    """Ten good epochs (60 sentences) with damage between and in them, and what to expect."""
    good = [encode_epoch(at(k)) for k in range(10)]
    lines: list[bytes] = []
    expect = {"valid": 0, "bad_checksum": 0}
    for k, ep in enumerate(good):
        for i, s in enumerate(ep):
            if k == 3 and i == 0:  # a flipped digit: the checksum no longer matches
                lines.append(s.replace("5159", "5158").encode())
                expect["bad_checksum"] += 1
            elif k == 5 and i == 1:  # a wrong checksum digit
                lines.append((s[:-1] + ("0" if s[-1] != "0" else "1")).encode())
                expect["bad_checksum"] += 1
            elif k == 6 and i == 2:  # truncated mid-sentence: no checksum to verify
                lines.append(s[:20].encode())
            else:
                lines.append(s.encode())
                expect["valid"] += 1
    lines.insert(7, b"hello receiver")  # garbage
    lines.insert(20, bytes(range(256)) * 3)  # a binary blob (has CR, LF, '$' and '*' in it)
    lines.insert(30, GSV.encode())  # a valid sentence of a type not read
    lines.insert(40, b"$GPGGA,100001")  # truncated
    lines.insert(45, b"\x00\xff\xfe$$$***")
    return b"\r\n".join(lines) + b"\r\n", expect


def test_a_corrupted_log_is_counted_and_skipped_never_raising():
    data, expect = corrupted_log()
    r, eps = read_all(data)
    s = r.stats
    assert s.valid == expect["valid"] == 57
    assert s.bad_checksum == expect["bad_checksum"] == 2
    assert s.sentences == s.valid + s.bad_checksum + s.unparsed
    assert s.unparsed >= 6 and s.other_types["GPGSV"] == 1
    assert len(eps) == 10  # every epoch still comes out, from what survived
    assert [e.sentences for e in eps][3] == ("RMC", "VTG", "GST", "HDT", "HRP")
    assert all(e.lat_deg == pytest.approx(EPOCH.lat_deg, abs=1e-9) for e in eps)
    # Streaming: byte by byte gives the same counts and epochs.
    r2 = NmeaReader()
    eps2 = [e for i in range(len(data)) for e in r2.feed(data[i : i + 1])] + r2.flush()
    assert r2.stats == s and [e.time_s for e in eps2] == [e.time_s for e in eps]


def test_glued_sentences_and_leading_garbage_are_told_apart():
    a, b = encode_epoch(EPOCH, types=("GGA", "RMC"))
    r, eps = read_all(f"xx{a}{b}\r\n$GPGGA,10000{b}\r\n".encode())
    assert (r.stats.valid, r.stats.unparsed, r.stats.sentences) == (3, 2, 5)
    assert len(eps) == 1


def test_an_endless_line_is_dropped_and_the_reader_resynchronises():
    r = NmeaReader(max_line_bytes=200)
    r.feed(b"A" * 1000)
    r.feed(b"B" * 1000)
    out = r.feed(epochs_of(at(0), at(1)))
    out += r.flush()
    assert r.stats.unparsed == 1 and r.stats.valid == 12 and len(out) == 2


def test_an_epoch_is_emitted_as_soon_as_it_is_complete():
    r = NmeaReader()
    assert r.feed(epochs_of(at(0)), 0.03) == []  # the first epoch teaches what an epoch holds
    lines = encode_epoch(at(1))
    assert [e.time_s for e in r.feed(to_bytes(lines[:1]), 0.13)] == [at(0).time_s]
    assert r.feed(to_bytes(lines[1:-1]), 0.13) == []
    (e,) = r.feed(to_bytes(lines[-1:]), 0.135)  # the last one: out at once
    assert e.time_s == at(1).time_s and e.received_s == 0.135


def test_untimed_sentences_before_their_epoch_join_it():
    order = ("HDT", "VTG", "GGA", "RMC")
    data = epochs_of(at(0, heading_deg=10.0), at(1, heading_deg=11.0), types=order)
    _, eps = read_all(data)
    assert [e.heading_deg for e in eps] == [10.0, 11.0]
    assert all(e.sentences == ("GGA", "RMC", "VTG", "HDT") for e in eps)


def test_midnight_moves_the_date_on():
    before = replace(EPOCH, time_s=86399.9)
    after = replace(EPOCH, time_s=0.0, date=None)  # a GGA-only epoch: no date of its own
    data = epochs_of(before) + epochs_of(after, types=("GGA",))
    _, (e1, e2) = read_all(data)
    assert (e1.date, e1.day) == (DAY, 0)
    assert (e2.date, e2.day) == (date(2008, 1, 15), 1)
    assert e2.iso_time == "2008-01-15T00:00:00.000Z"


def test_staleness_after_half_a_second_without_a_fix():
    r = NmeaReader()
    r.feed(epochs_of(at(0), at(1)), 10.0)
    r.flush()
    assert r.quality(10.4) is FixQuality.RTK_FIXED and not r.is_stale(10.5)
    assert r.is_stale(10.501) and r.quality(10.501) is FixQuality.NONE
    # Epochs without a fix do not refresh it.
    r.feed(epochs_of(at(2, quality=FixQuality.NONE), at(3, quality=FixQuality.NONE)), 10.6)
    assert r.is_stale(10.6) and r.quality(10.6) is FixQuality.NONE
    assert NmeaReader().is_stale(0.0)  # nothing yet


def test_summary_carries_a_later_date_back_to_the_first_epoch():
    data = epochs_of(at(0, date=None), types=("GGA",)) + epochs_of(at(1), at(25))
    s = summarize_nmea([data[:50], data[50:]])
    assert s.to_json() == {
        "sentences": 13,
        "valid": 13,
        "bad_checksum": 0,
        "unparsed": 0,
        "fixes": 3,
        "rtk_fixed": 3,
        "rtk_float": 0,
        "first_time": "2008-01-14T10:00:00.100Z",
        "last_time": "2008-01-14T10:00:02.600Z",
    }
    no_date = summarize_nmea([epochs_of(at(0), types=("GGA",))])
    assert no_date.first_time == "10:00:00.100"
    assert summarize_nmea([b""]).first_time is None
