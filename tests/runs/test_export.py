"""Exports of a stored run read back: GeoJSON, CSV and MCAP carry every sample."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import pytest
from mcap.reader import make_reader

from rowpilot.runs.export import CSV_COLUMNS, run_csv, run_geojson, run_mcap
from rowpilot.runs.store import SAMPLE_COLUMNS, NotFoundError, RunStore, RunWriter


def _sample(i: int) -> dict[str, object]:
    t = 1_700_000_000.0 + 0.1 * i  # epoch seconds
    positioned = i % 7 != 3  # some samples without a fix
    return {
        "t": t,
        "x": 0.05 * i,
        "y": 0.1 / (i + 1),
        "heading": 0.001 * i,
        "lat": 52.0 + 1e-7 * i if positioned else None,
        "lon": 5.0 + 2e-7 * i if positioned else None,
        "speed_mps": 0.5,
        "speed_setpoint_mps": 0.5,
        "lateral_error_m": None if i % 5 == 0 else 0.003 * (i % 4),
        "heading_error_rad": -0.01,
        "gps_quality": "rtk_fixed" if positioned else "none",
        "behaviour": "FollowPath",
        "pass_index": i // 100,
        "act_in_mid_field": i % 2 == 0,
        "rows_in_view": True,
        "mode": "autonomous",
        "estop": False,
        # v2; some samples from before v2 (NULL)
        "behaviours": None if i < 10 else 0b0110_1001,
        "wheel_fl_rad": None if i < 10 else 0.001 * i,
        "wheel_fr_rad": None if i < 10 else 0.002 * i,
        "wheel_rl_rad": None if i < 10 else -0.001 * i,
        "wheel_rr_rad": None if i < 10 else -0.002 * i,
    }


N = 450


@pytest.fixture
def stored(tmp_path: Path):
    db = tmp_path / "runs.sqlite"
    store = RunStore(db)
    field_id = store.add_field("north", '{"type": "FeatureCollection", "features": []}')
    run_id = store.create_run(field_id, {"speed_mps": 0.5}, 1_700_000_000.0)
    with RunWriter(db) as writer:
        for i in range(N):
            writer.add_sample(run_id, _sample(i))
        writer.add_event(run_id, {"t": 1_699_999_999.0, "kind": "mode", "reason": "before"})
        writer.add_event(
            run_id,
            {
                "t": 1_700_000_010.05,
                "kind": "suppressed",
                "reason": "act_in_mid_field",
                "behaviour": "FollowPath",
                "data": {"contour": [[1.0, 2.0]]},
            },
        )
        writer.add_mapped_row(run_id, 1_700_000_001.0, 1.0, 0.75, 52.00001, 5.00001)
        writer.add_mapped_row(run_id, 1_700_000_002.0, 2.0, 0.75)
    store.set_status(run_id, "completed", stats={"rms_m": 0.011}, ended_at=1_700_000_045.0)
    yield store, run_id
    store.close()


def test_geojson_track_is_the_samples_in_lon_lat(stored: tuple[RunStore, int]) -> None:
    store, run_id = stored
    collection = run_geojson(store, run_id)
    json.dumps(collection, allow_nan=False)  # strict JSON
    assert collection["type"] == "FeatureCollection"
    track, before, suppressed, rows = collection["features"]

    samples = [s for s in store.samples(run_id) if s["lat"] is not None]
    assert track["geometry"]["type"] == "LineString"
    assert track["geometry"]["coordinates"] == [[s["lon"], s["lat"]] for s in samples]
    props = track["properties"]
    assert props["feature"] == "track"
    assert props["t"] == [s["t"] for s in samples]
    assert props["run_id"] == run_id
    assert props["settings"] == {"speed_mps": 0.5}
    assert props["stats"] == {"rms_m": 0.011}
    assert props["status"] == "completed"
    assert props["field_name"] == "north"
    assert props["sample_count"] == N

    # An event sits where the robot was: its last position at or before the event.
    at = [s for s in samples if s["t"] <= 1_700_000_010.05][-1]
    assert suppressed["geometry"] == {"type": "Point", "coordinates": [at["lon"], at["lat"]]}
    assert suppressed["properties"]["kind"] == "suppressed"
    assert suppressed["properties"]["data"] == {"contour": [[1.0, 2.0]]}
    first = samples[0]
    assert before["geometry"]["coordinates"] == [first["lon"], first["lat"]]

    assert rows["geometry"] == {"type": "MultiPoint", "coordinates": [[5.00001, 52.00001]]}

    thin = run_geojson(store, run_id, max_points=50)["features"][0]["geometry"]["coordinates"]
    assert 2 <= len(thin) <= 50


def test_geojson_of_a_run_without_positions(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "r.sqlite")
    run_id = store.create_run(None, {}, 0.0)
    (track,) = run_geojson(store, run_id)["features"]
    assert track["geometry"] is None
    with pytest.raises(NotFoundError):
        run_geojson(store, run_id + 1)


def test_csv_has_a_header_and_every_sample(stored: tuple[RunStore, int]) -> None:
    store, run_id = stored
    text = run_csv(store, run_id)
    header, *lines = list(csv.reader(io.StringIO(text)))
    assert tuple(header) == CSV_COLUMNS == ("run_id", *SAMPLE_COLUMNS)
    assert len(lines) == N
    for line, i in zip(lines, range(N), strict=True):
        row = dict(zip(header, line, strict=True))
        expected = _sample(i)
        assert row["run_id"] == str(run_id)
        assert float(row["t"]) == expected["t"], "floats round-trip exactly"
        assert row["act_in_mid_field"] == ("1" if expected["act_in_mid_field"] else "0")
        assert row["lat"] == ("" if expected["lat"] is None else repr(expected["lat"]))
        assert row["behaviour"] == "FollowPath"
        assert row["behaviours"] == ("" if i < 10 else str(0b0110_1001))
        assert row["wheel_rr_rad"] == ("" if i < 10 else repr(-0.002 * i))
    with pytest.raises(NotFoundError):
        run_csv(store, 999)


def test_mcap_reads_back_with_every_sample_and_event(stored: tuple[RunStore, int]) -> None:
    store, run_id = stored
    data = run_mcap(store, run_id)
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary is not None
    topics = {c.topic: c for c in summary.channels.values()}
    assert set(topics) == {"/telemetry", "/events", "/location", "/mapped_rows"}
    for channel in topics.values():
        assert channel.message_encoding == "json"
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == "jsonschema"
        json.loads(schema.data)
    assert summary.schemas[topics["/location"].schema_id].name == "foxglove.LocationFix"
    telemetry_schema = json.loads(summary.schemas[topics["/telemetry"].schema_id].data)
    props = telemetry_schema["properties"]
    assert props["behaviours"]["type"] == ["integer", "null"]
    assert props["wheel_fl_rad"]["type"] == ["number", "null"]

    samples = store.samples(run_id)
    telemetry = list(reader.iter_messages(topics=["/telemetry"]))
    assert len(telemetry) == len(samples) == N
    for (_, _, message), s in zip(telemetry, samples, strict=True):
        assert json.loads(message.data) == s
        assert message.log_time == round(s["t"] * 1e9)
    events = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/events"])]
    assert events == store.events(run_id)
    located = list(reader.iter_messages(topics=["/location"]))
    assert len(located) == sum(s["lat"] is not None for s in samples)
    assert len(list(reader.iter_messages(topics=["/mapped_rows"]))) == 2

    file_order = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert file_order == sorted(file_order), "written in log-time order"
    (metadata,) = reader.iter_metadata()
    assert metadata.name == "run"
    assert json.loads(metadata.metadata["run_id"]) == run_id
    assert json.loads(metadata.metadata["settings"]) == {"speed_mps": 0.5}
    with pytest.raises(NotFoundError):
        run_mcap(store, 999)


def test_mapped_rows_geojson_is_one_line_per_pass_ordered_along_the_row(tmp_path: Path) -> None:
    from rowpilot.runs.export import mapped_rows_geojson

    db = tmp_path / "runs.sqlite"
    store = RunStore(db)
    run_id = store.create_run(None, {"mission": "map-rows"}, 0.0)
    assert mapped_rows_geojson(store, run_id) == {"type": "FeatureCollection", "features": []}
    with RunWriter(db) as writer:
        for i in range(20):  # pass 0 until t = 10, pass 1 after
            writer.add_sample(run_id, {"t": float(i), "pass_index": 0 if i < 10 else 1})
        # c1 (far) and c2 (near) of each image interleave: far ahead, then near behind
        for i in range(8):
            t = 1.0 + i
            writer.add_mapped_row(run_id, t, 2.5 + 0.3 * i, 0.0, 52.0, 5.0 + 1e-6 * (2.5 + 0.3 * i))
            writer.add_mapped_row(run_id, t, 0.3 * i, 0.01, 52.0, 5.0 + 1e-6 * 0.3 * i)
        # pass 1 runs back towards x = 0
        for i in range(3):
            writer.add_mapped_row(run_id, 12.0 + i, 5.0 - 0.3 * i, 1.5, 52.00001, 5.0)
        writer.add_mapped_row(run_id, 16.0, 4.0, 1.5)  # no WGS 84: left out
    collection = mapped_rows_geojson(store, run_id)
    json.dumps(collection, allow_nan=False)
    line1, points1, line2, points2 = collection["features"]
    assert [f["properties"]["feature"] for f in collection["features"]] == [
        "mapped_row",
        "mapped_row_points",
    ] * 2
    # Pass 1: the row map, its 16 positions fused into vertices every 10 cm along x: at
    # y = 0.01 where the near positions lie (x < 2.2), at 0 where the far ones do (x > 2.4).
    assert line1["properties"]["pass"] == 1 and line1["properties"]["points"] == 16
    assert line1["properties"]["fused"] is True and line1["geometry"]["type"] == "LineString"
    xs, ys = line1["properties"]["x"], line1["properties"]["y"]
    assert xs == sorted(xs) and xs[0] == pytest.approx(0.0, abs=1e-6) and len(xs) >= 40
    assert all(-1e-3 <= y <= 0.011 for y in ys)
    assert ys[0] == pytest.approx(0.01, abs=1e-3) and ys[-1] == pytest.approx(0.0, abs=1e-3)
    # WGS 84 of a vertex from the nearest position: 10 cm east at 52° N is 1.46e-6° of lon.
    lon0, lat0 = line1["geometry"]["coordinates"][0]
    lon1, _ = line1["geometry"]["coordinates"][1]
    assert (lon0, lat0) == pytest.approx((5.0, 52.0), abs=1e-9)
    assert lon1 - lon0 == pytest.approx(
        0.1 / (6_394_209 * math.cos(math.radians(52.0))) * 180 / math.pi, rel=0.02
    )
    # The positions themselves, ordered along the row, not in the order they were mapped.
    assert points1["geometry"]["type"] == "MultiPoint" and points1["properties"]["points"] == 16
    assert points1["properties"]["x"] == sorted(points1["properties"]["x"])
    assert points1["geometry"]["coordinates"][0] == [5.0, 52.0]
    # Pass 2 has three positions: too few to fuse, so the line is the positions, as driven.
    assert line2["properties"]["pass"] == 2 and line2["properties"]["fused"] is False
    assert line2["properties"]["x"] == [5.0, 4.7, 4.4]  # the way it was driven
    assert points2["properties"]["x"] == [5.0, 4.7, 4.4]
    with pytest.raises(NotFoundError):
        mapped_rows_geojson(store, run_id + 1)
    store.close()
