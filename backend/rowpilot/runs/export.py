"""Exports of a stored run: GeoJSON for maps and GIS (the run, and its mapped crop rows), CSV for
spreadsheets, MCAP for Foxglove.

Each export reads the run back through :class:`~rowpilot.runs.store.RunStore` — the same rows
the console replays — and returns plain data (a dict, text or bytes); the API decides how to
send it.
"""

from __future__ import annotations

import bisect
import csv
import io
import json
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from rowpilot.runs.codecs import BOOL_SAMPLE_COLUMNS, SAMPLE_COLUMNS, to_json
from rowpilot.runs.schema import NotFoundError
from rowpilot.runs.store import RunStore
from rowpilot.vision.rowmap import fuse_row, near_wgs84

_TEXT_SAMPLE_COLUMNS = frozenset({"gps_quality", "behaviour", "mode"})
_INT_SAMPLE_COLUMNS = frozenset({"pass_index", "behaviours", "passes_done", "turn_leg"})

CSV_COLUMNS: tuple[str, ...] = ("run_id", *SAMPLE_COLUMNS)
"""The CSV header: the columns of the ``samples`` table."""


def _run(store: RunStore, run_id: int) -> dict[str, Any]:
    run = store.get_run(run_id)
    if run is None:
        raise NotFoundError(f"no run {run_id}")
    return run


def _run_properties(run: dict[str, Any]) -> dict[str, Any]:
    return {
        "run_id": run["id"],
        "field_id": run["field_id"],
        "field_name": run["field_name"],
        "status": run["status"],
        "started_at": run["started_at"],
        "ended_at": run["ended_at"],
        "outcome": run["outcome"],
        "settings": run["settings"],
        "stats": run["stats"],
        "sample_count": run["sample_count"],
        "event_count": run["event_count"],
        "t_first": run["t_first"],
        "t_last": run["t_last"],
    }


def _has_position(row: dict[str, Any]) -> bool:
    return row.get("lat") is not None and row.get("lon") is not None


# --- GeoJSON -------------------------------------------------------------------------------


def run_geojson(store: RunStore, run_id: int, max_points: int | None = None) -> dict[str, Any]:
    """A run as a GeoJSON FeatureCollection (RFC 7946, positions ``[lon, lat]``).

    Features, each with ``properties.feature`` naming it:

    * ``track``: a LineString of the samples that have a position, in time order, with the
      run's id, field, status, times, settings, outcome and stats, and ``t``: the time of each
      vertex. Fewer than two positions give a null geometry (a LineString needs two).
    * ``event``: a Point per event, where the robot was at the event's time (its last position
      at or before it, else its first), with ``t``, ``kind``, ``reason``, ``behaviour``,
      ``data``. Events before any position has null geometry.
    * ``mapped_rows``: a MultiPoint of the crop-row positions mapped, if any, with ``t``.

    Args:
        store: the store.
        run_id: the run.
        max_points: decimate the track to at most this many samples (see
            :meth:`RunStore.samples`); None for every sample.

    Raises:
        NotFoundError: no such run.
    """
    run = _run(store, run_id)
    track = [s for s in store.samples(run_id, max_points=max_points) if _has_position(s)]
    times = [s["t"] for s in track]
    coordinates = [[s["lon"], s["lat"]] for s in track]
    features: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "geometry": (
                {"type": "LineString", "coordinates": coordinates}
                if len(coordinates) >= 2
                else None
            ),
            "properties": {"feature": "track", **_run_properties(run), "t": times},
        }
    ]
    for event in store.events(run_id):
        i = bisect.bisect_right(times, event["t"]) - 1
        where = coordinates[max(i, 0)] if coordinates else None
        features.append(
            {
                "type": "Feature",
                "geometry": None if where is None else {"type": "Point", "coordinates": where},
                "properties": {"feature": "event", "run_id": run_id, **event},
            }
        )
    rows = [r for r in store.mapped_rows(run_id) if _has_position(r)]
    if rows:
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "MultiPoint",
                    "coordinates": [[r["lon"], r["lat"]] for r in rows],
                },
                "properties": {
                    "feature": "mapped_rows",
                    "run_id": run_id,
                    "t": [r["t"] for r in rows],
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def mapped_row_lines(store: RunStore, run_id: int) -> list[dict[str, Any]]:
    """A run's mapped crop-row positions grouped into rows: one per pass, the pass being the
    one driven when the position's image was taken (from the samples), ordered along the row.

    Returns:
        See :func:`group_mapped_rows`.

    Raises:
        NotFoundError: no such run.
    """
    _run(store, run_id)
    rows = store.mapped_rows(run_id)
    if not rows:
        return []
    samples = [s for s in store.samples(run_id) if s["pass_index"] is not None]
    times = [s["t"] for s in samples]
    passes = []
    for r in rows:
        i = bisect.bisect_right(times, r["t"]) - 1
        passes.append(samples[max(i, 0)]["pass_index"] if samples else None)
    return group_mapped_rows(rows, passes)


def group_mapped_rows(rows: list[dict[str, Any]], passes: list[int | None]) -> list[dict[str, Any]]:
    """Mapped positions (dicts with ``t``, ``x``, ``y``, ``lat``, ``lon``) grouped by the pass
    (0-based) each was mapped on, each group ordered along its row (its principal direction,
    the way it was driven).

    Returns:
        Dicts with ``pass`` (1-based, or None) and the lists ``t``, ``x``, ``y``, ``lat``,
        ``lon`` in row order, by pass.
    """
    groups: dict[int | None, list[dict[str, Any]]] = {}
    for r, k in zip(rows, passes, strict=True):
        groups.setdefault(k, []).append(r)
    out = []
    for k, members in sorted(groups.items(), key=lambda g: (g[0] is None, g[0] or 0)):
        xy = np.array([[m["x"], m["y"]] for m in members], dtype=float)
        if len(members) > 1 and np.isfinite(xy).all():
            centred = xy - xy.mean(axis=0)
            axis = np.linalg.svd(centred, full_matrices=False)[2][0]
            along = centred @ axis
            t = np.array([m["t"] for m in members], dtype=float)
            if float(np.dot(along, t - t.mean())) < 0.0:  # point it the way it was driven
                along = -along
            members = [members[j] for j in np.argsort(along, kind="stable")]
        out.append(
            {
                "pass": None if k is None else k + 1,
                **{c: [m[c] for m in members] for c in ("t", "x", "y", "lat", "lon")},
            }
        )
    return out


def mapped_rows_collection(
    lines: list[dict[str, Any]], run_id: int | None = None
) -> dict[str, Any]:
    """Mapped crop rows (:func:`group_mapped_rows`) as a GeoJSON FeatureCollection (RFC 7946,
    ``[lon, lat]``). Per pass, in this order:

    * ``mapped_row``: the row map, a LineString of the pass's positions fused
      (:func:`rowpilot.vision.rowmap.fuse_row`, vertices every 10 cm), with ``run_id``,
      ``pass``, ``points`` (positions fused), ``fused`` (true) and per vertex the field-frame
      ``x``, ``y``. With too few positions to fuse, the positions themselves in row order
      (``fused`` false; a Point for a single position).
    * ``mapped_row_points``: the positions as mapped (FollowRow's c1 and c2), a MultiPoint with
      per position ``t``, ``x``, ``y``.

    Positions without WGS 84 coordinates are left out.
    """
    features = []
    for row in lines:
        keep = [
            i
            for i, (lat, lon) in enumerate(zip(row["lat"], row["lon"], strict=True))
            if lat is not None and lon is not None
        ]
        if not keep:
            continue
        x = np.array([row["x"][i] for i in keep], dtype=float)
        y = np.array([row["y"][i] for i in keep], dtype=float)
        lat = np.array([row["lat"][i] for i in keep], dtype=float)
        lon = np.array([row["lon"][i] for i in keep], dtype=float)
        t = np.array([row["t"][i] for i in keep], dtype=float)
        fused = fuse_row(x, y, t) if np.isfinite(x).all() and np.isfinite(y).all() else None
        props: dict[str, Any] = {"feature": "mapped_row", "run_id": run_id, "pass": row["pass"]}
        if fused is not None and len(fused) >= 2:
            flat, flon = near_wgs84(fused[:, 0], fused[:, 1], x, y, lat, lon)
            geometry: dict[str, Any] = {
                "type": "LineString",
                "coordinates": [[float(a), float(b)] for a, b in zip(flon, flat, strict=True)],
            }
            props |= {
                "points": len(keep),
                "fused": True,
                "x": [round(float(v), 4) for v in fused[:, 0]],
                "y": [round(float(v), 4) for v in fused[:, 1]],
            }
        else:
            coords = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
            geometry = (
                {"type": "LineString", "coordinates": coords}
                if len(coords) >= 2
                else {"type": "Point", "coordinates": coords[0]}
            )
            props |= {"points": len(keep), "fused": False, "x": x.tolist(), "y": y.tolist()}
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "MultiPoint",
                    "coordinates": [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)],
                },
                "properties": {
                    "feature": "mapped_row_points",
                    "run_id": run_id,
                    "pass": row["pass"],
                    "points": len(keep),
                    "t": t.tolist(),
                    "x": x.tolist(),
                    "y": y.tolist(),
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def mapped_rows_geojson(store: RunStore, run_id: int) -> dict[str, Any]:
    """A run's mapped crop rows as GeoJSON (:func:`mapped_rows_collection`); no mapped rows:
    no features.

    Raises:
        NotFoundError: no such run.
    """
    return mapped_rows_collection(mapped_row_lines(store, run_id), run_id)


# --- CSV -----------------------------------------------------------------------------------


def _csv_cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, bool):
        return int(value)
    return value  # floats as repr: they read back exactly


def run_csv(store: RunStore, run_id: int) -> str:
    """Every sample of a run as CSV: a header of :data:`CSV_COLUMNS`, then one line per sample
    in time order; NULL as an empty cell, flags as 0/1.

    Raises:
        NotFoundError: no such run.
    """
    _run(store, run_id)
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(CSV_COLUMNS)
    for s in store.samples(run_id):
        writer.writerow([run_id, *(_csv_cell(s[c]) for c in SAMPLE_COLUMNS)])
    return out.getvalue()


# --- MCAP ----------------------------------------------------------------------------------


def _sample_json_type(column: str) -> Any:
    if column == "t":
        return "number"
    if column in BOOL_SAMPLE_COLUMNS:
        return ["boolean", "null"]
    if column in _TEXT_SAMPLE_COLUMNS:
        return ["string", "null"]
    if column in _INT_SAMPLE_COLUMNS:
        return ["integer", "null"]
    return ["number", "null"]


def telemetry_schema() -> dict[str, Any]:
    """JSON Schema of a ``/telemetry`` message: one sample."""
    return {
        "title": "rowpilot.Telemetry",
        "description": "One control-loop sample of a run (SI units, radians, WGS 84 degrees).",
        "type": "object",
        "properties": {c: {"type": _sample_json_type(c)} for c in SAMPLE_COLUMNS},
        "required": ["t"],
    }


EVENT_SCHEMA: dict[str, Any] = {
    "title": "rowpilot.Event",
    "description": "A release, suppression, stop, e-stop or mission step, with its reason.",
    "type": "object",
    "properties": {
        "t": {"type": "number"},
        "kind": {"type": "string"},
        "behaviour": {"type": ["string", "null"]},
        "reason": {"type": "string"},
        "data": {"type": "object"},
    },
    "required": ["t", "kind", "reason"],
}
"""JSON Schema of an ``/events`` message."""

MAPPED_ROW_SCHEMA: dict[str, Any] = {
    "title": "rowpilot.MappedRow",
    "description": "A crop-row position mapped during the run (field frame m, WGS 84 degrees).",
    "type": "object",
    "properties": {
        c: {"type": "number" if c == "t" else ["number", "null"]}
        for c in ("t", "x", "y", "lat", "lon")
    },
    "required": ["t"],
}
"""JSON Schema of a ``/mapped_rows`` message."""

LOCATION_FIX_SCHEMA: dict[str, Any] = {
    "title": "foxglove.LocationFix",
    "description": "A navigation satellite fix (Foxglove's schema, shown by its Map panel).",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
        },
        "frame_id": {"type": "string"},
        "latitude": {"type": "number"},
        "longitude": {"type": "number"},
        "altitude": {"type": "number"},
        "position_covariance": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 9,
            "maxItems": 9,
        },
        "position_covariance_type": {"type": "integer"},
    },
}
"""JSON Schema of a ``/location`` message (``foxglove.LocationFix``)."""


def _ns(t_s: float) -> int:
    """MCAP time (ns, unsigned) of a time in seconds."""
    return max(0, round(t_s * 1e9))


def _location_fix(sample: dict[str, Any]) -> dict[str, Any]:
    ns = _ns(sample["t"])
    return {
        "timestamp": {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000},
        "frame_id": "",
        "latitude": sample["lat"],
        "longitude": sample["lon"],
        "altitude": 0.0,
        "position_covariance": [0.0] * 9,
        "position_covariance_type": 0,
    }


def run_mcap(store: RunStore, run_id: int) -> bytes:
    """A run as an MCAP file of JSON channels, in log-time order (opens in Foxglove).

    Channels: ``/telemetry`` (every sample), ``/events`` (every event), ``/location``
    (``foxglove.LocationFix`` for each sample with a position, for the Map panel) and
    ``/mapped_rows``; each with a JSON Schema. ``log_time`` and ``publish_time`` are the row's
    ``t`` in ns. A ``run`` metadata record holds the run's properties as JSON text.

    Raises:
        NotFoundError: no such run.
    """
    run = _run(store, run_id)
    samples = store.samples(run_id)
    events = store.events(run_id)
    rows = store.mapped_rows(run_id)

    buffer = io.BytesIO()
    # LZ4, not the default zstd: lz4 ships with mcap, zstandard is optional; Foxglove reads both.
    writer = Writer(buffer, compression=CompressionType.LZ4)
    writer.start(profile="", library="rowpilot")

    def channel(topic: str, schema: dict[str, Any]) -> int:
        schema_id = writer.register_schema(
            name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode()
        )
        return writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)

    telemetry = channel("/telemetry", telemetry_schema())
    event_channel = channel("/events", EVENT_SCHEMA)
    location = channel("/location", LOCATION_FIX_SCHEMA)
    mapped = channel("/mapped_rows", MAPPED_ROW_SCHEMA)

    messages: list[tuple[float, int, int, dict[str, Any]]] = []  # (t, order, channel, message)
    for s in samples:
        messages.append((s["t"], len(messages), telemetry, s))
        if _has_position(s):
            messages.append((s["t"], len(messages), location, _location_fix(s)))
    messages.extend((e["t"], len(messages) + i, event_channel, e) for i, e in enumerate(events))
    messages.extend((r["t"], len(messages) + i, mapped, r) for i, r in enumerate(rows))
    messages.sort(key=lambda m: (m[0], m[1]))

    sequence: dict[int, int] = {}
    for t, _, channel_id, message in messages:
        seq = sequence.get(channel_id, 0)
        sequence[channel_id] = seq + 1
        ns = _ns(t)
        writer.add_message(
            channel_id=channel_id,
            log_time=ns,
            publish_time=ns,
            sequence=seq,
            data=to_json(message).encode(),
        )
    writer.add_metadata(
        name="run",
        data={k: json.dumps(v) for k, v in _run_properties(run).items()},
    )
    writer.finish()
    return buffer.getvalue()
