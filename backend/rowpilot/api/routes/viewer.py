"""The 3D view: where it is served, and its replay mode (a stored run's field and track, and a
translucent robot at the sample nearest a time, moved as the console scrubs).

Replay needs no operator token: it changes only what the 3D view shows, never the robot, and
reads what ``GET /api/runs...`` already lets anyone read.
"""

from __future__ import annotations

import time

import numpy as np
from fastapi import APIRouter, HTTPException
from pydantic import BaseModel
from pydantic import Field as PydField

from rowpilot.api.deps import MAX_ID, Strict, Sys
from rowpilot.api.errors import errors
from rowpilot.api.system import System
from rowpilot.api.viewer import ReplayRun, Viewer3D
from rowpilot.field import FieldError
from rowpilot.geometry import Pose
from rowpilot.runs import export
from rowpilot.runs.store import ACTIVE_STATUSES, WHEEL_ANGLE_COLUMNS
from rowpilot.vision.rowmap import fuse_row

router = APIRouter(prefix="/api/viewer", tags=["viewer"])

#: The replayed track is decimated to at most this many samples.
REPLAY_TRACK_POINTS = 2000


class ViewerInfo(BaseModel):
    """Whether the 3D view runs and on which port (the console builds the URL from its own
    hostname)."""

    enabled: bool
    port: int | None
    replay_run_id: int | None = PydField(description="the run being replayed, or null")


class ReplayRequest(Strict):
    """The run and the time to show in the 3D view."""

    run_id: int = PydField(ge=1, le=MAX_ID)
    t: float = PydField(allow_inf_nan=False, description="a time on the run's clock (s)")


class ReplayShown(BaseModel):
    """What the 3D view now shows: the sample nearest the time asked for."""

    run_id: int
    field_id: int | None = PydField(description="null if the run's field was deleted")
    t: float = PydField(description="the sample's time (s)")
    x: float
    y: float
    heading: float
    wheel_angles_rad: list[float | None] = PydField(
        description="measured wheel angles: front left, front right, rear left, rear right "
        "(null where not stored)"
    )
    track_points: int = PydField(description="positions in the drawn track")


def _viewer(system: System) -> Viewer3D:
    if system.viewer is None:
        raise HTTPException(409, detail="the 3D view is off (start the server with a viewer port)")
    return system.viewer


def _load(system: System, run_id: int) -> ReplayRun:
    """A run's field and decimated track, read from the store."""
    row = system.store.get_run(run_id)
    if row is None:
        raise HTTPException(404, detail=f"no run {run_id}")
    field_id = row["field_id"]
    field = None
    if field_id is not None:
        try:
            field = system.field(field_id)
        except FieldError:
            field = None  # the track is drawn all the same
    samples = system.store.samples(run_id, max_points=REPLAY_TRACK_POINTS)
    xy = [(s["x"], s["y"]) for s in samples if s["x"] is not None and s["y"] is not None]
    return ReplayRun(
        run_id=run_id,
        field_id=field_id,
        field=field,
        track=np.asarray(xy, dtype=float).reshape(-1, 2),
        complete=row["status"] not in ACTIVE_STATUSES,
        loaded_at=time.monotonic(),
        mapped_rows=_row_map(system, run_id),
    )


def _row_map(system: System, run_id: int) -> tuple[np.ndarray, ...]:
    """The run's row map (each pass's mapped positions fused), field frame; none without."""
    lines = export.mapped_row_lines(system.store, run_id)
    out = []
    for line in lines:
        x = np.array([np.nan if v is None else v for v in line["x"]], dtype=float)
        y = np.array([np.nan if v is None else v for v in line["y"]], dtype=float)
        fused = fuse_row(x, y, np.array(line["t"], dtype=float))
        if len(fused) >= 2:
            out.append(fused)
    return tuple(out)


@router.get("")
def viewer_info(system: Sys) -> ViewerInfo:
    """Whether the 3D view is on and its port."""
    v = system.viewer
    if v is None:
        return ViewerInfo(enabled=False, port=None, replay_run_id=None)
    replay = v.replay
    return ViewerInfo(
        enabled=True, port=v.port, replay_run_id=replay.run_id if replay is not None else None
    )


@router.put(
    "/replay",
    responses=errors(400, 404, (409, "the 3D view is off, or the run has no positions"), 413),
)
def show_replay(body: ReplayRequest, system: Sys) -> ReplayShown:
    """Show a stored run in the 3D view: its field, its driven track and a translucent robot
    at the sample nearest ``t``, with its stored wheel angles. Cheap to repeat (the track is
    read once per run), so a console may send it while scrubbing."""
    viewer = _viewer(system)
    run = viewer.cached_replay(body.run_id)
    if run is None:
        run = _load(system, body.run_id)
        viewer.cache_replay(run)
    sample = system.store.sample_near(body.run_id, body.t)
    if sample is None:
        raise HTTPException(409, detail=f"run {body.run_id} has no samples with a position")
    pose = Pose(sample["x"], sample["y"], sample["heading"])
    wheels = [sample[c] for c in WHEEL_ANGLE_COLUMNS]
    viewer.show_replay(run, pose, wheels)
    return ReplayShown(
        run_id=body.run_id,
        field_id=run.field_id,
        t=sample["t"],
        x=pose.x,
        y=pose.y,
        heading=pose.heading,
        wheel_angles_rad=wheels,
        track_points=len(run.track),
    )


@router.delete("/replay", status_code=204, responses=errors((409, "the 3D view is off")))
def hide_replay(system: Sys) -> None:
    """Hide the replay robot and track (the live field is shown again)."""
    _viewer(system).hide_replay()
