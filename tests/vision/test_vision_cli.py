"""``rowpilot vision detect`` and ``vision render`` as users run them: the installed entry
point, real image files, JSON lines, one error line per unreadable file."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from .conftest import EXAMPLE

ROWPILOT = Path(sys.executable).with_name("rowpilot")
KEYS = {"file", "rows_found", "offset_m", "heading_rad", "ms", "confidence"}


def run(*args: str) -> subprocess.CompletedProcess[str]:
    exe = [str(ROWPILOT)] if ROWPILOT.exists() else [sys.executable, "-m", "rowpilot"]
    return subprocess.run([*exe, *args], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("frames")
    res = run("vision", "render", str(EXAMPLE), "--out", str(out), "--count", "6", "--seed", "3")
    assert res.returncode == 0, res.stderr
    assert (
        res.stdout.strip()
        == f"wrote 6 images and truth.csv to {out} (field wageningen-2008, seed 3)"
    )
    return out


def _truth(folder: Path) -> dict[str, dict[str, str]]:
    with (folder / "truth.csv").open() as fh:
        return {row["file"]: row for row in csv.DictReader(fh)}


def test_render_then_detect_json_matches_the_truth(rendered):
    truth = _truth(rendered)
    assert list(truth) == [f"frame_{k:04d}.png" for k in range(6)]
    files = sorted(str(p) for p in rendered.glob("*.png"))
    res = run("vision", "detect", *files, "--json")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert len(lines) == 6
    for line, name in zip(lines, files, strict=True):
        rec = json.loads(line)
        assert set(rec) == KEYS and rec["file"] == name
        assert rec["rows_found"] is True and 0.0 < rec["confidence"] <= 1.0 and rec["ms"] > 0
        t = truth[Path(name).name]
        assert rec["offset_m"] == pytest.approx(float(t["offset_m"]), abs=0.03)
        assert rec["heading_rad"] == pytest.approx(float(t["heading_rad"]), abs=0.015)


def test_readable_lines_and_bad_files(rendered, tmp_path):
    good = rendered / "frame_0002.png"
    jpeg = tmp_path / "frame.jpg"
    cv2.imwrite(str(jpeg), cv2.imread(str(good)), [cv2.IMWRITE_JPEG_QUALITY, 90])
    bare = tmp_path / "bare.png"
    cv2.imwrite(str(bare), np.full((494, 659, 3), (62, 90, 121), dtype=np.uint8))
    missing = tmp_path / "missing.png"
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((64, 64, 3), dtype=np.uint8))  # square: another camera
    res = run(
        "vision", "detect", str(good), str(missing), str(jpeg), str(text), str(bare), str(small)
    )
    assert res.returncode == 1
    out = res.stdout.splitlines()
    assert len(out) == 3
    assert out[0].startswith(f"{good}: rows, offset ") and "rad, confidence" in out[0]
    assert out[1].startswith(f"{jpeg}: rows, offset ")
    assert out[2].startswith(f"{bare}: no rows (confidence 0.00), ")
    assert res.stderr.splitlines() == [
        f"error: {missing}: No such file or directory",
        f"error: {text}: not an image file OpenCV can read",
        f"error: {small}: the image is 64×64 px, the camera's are 659×494, of another aspect: "
        "not the same view resized (see --camera)",
    ]
    res = run("vision", "detect", str(bare), "--json")
    rec = json.loads(res.stdout)
    assert rec["rows_found"] is False and rec["offset_m"] is None and rec["heading_rad"] is None


def test_camera_file(rendered, tmp_path):
    frame = str(rendered / "frame_0000.png")
    cam = tmp_path / "camera.toml"
    cam.write_text("width_px = 659\nheight_px = 494\ntilt_deg = 37.0\n")
    res = run("vision", "detect", frame, "--camera", str(cam), "--json")
    assert res.returncode == 0 and json.loads(res.stdout)["rows_found"] is True
    cam.write_text("tilt_deg = 37.0\nlens = 'wide'\n")
    res = run("vision", "detect", frame, "--camera", str(cam))
    assert res.returncode == 1 and res.stdout == ""
    assert res.stderr.strip().splitlines() == [
        f"error: {cam}:2: unknown key 'lens' (known: width_px, height_px, fx_px, fy_px, cx_px, cy_px, height_m, tilt_deg, x_m, y_m, roll_deg)"
    ]


def test_an_image_of_another_size_is_the_same_camera_resized(rendered, tmp_path):
    """A 1.5× image and a half-size one of the same view: the intrinsics scaled, the same rows
    (within the resampling's millimetres)."""
    frame = rendered / "frame_0002.png"
    image = cv2.imread(str(frame))
    big, half = tmp_path / "big.png", tmp_path / "half.png"
    cv2.imwrite(str(big), cv2.resize(image, (988, 741), interpolation=cv2.INTER_CUBIC))
    cv2.imwrite(str(half), cv2.resize(image, (330, 247), interpolation=cv2.INTER_AREA))
    res = run("vision", "detect", str(frame), str(big), str(half), "--json")
    assert res.returncode == 0, res.stderr
    recs = [json.loads(line) for line in res.stdout.splitlines()]
    assert all(r["rows_found"] for r in recs)
    for r in recs[1:]:
        assert abs(r["offset_m"] - recs[0]["offset_m"]) < 0.01, recs
        assert abs(r["heading_rad"] - recs[0]["heading_rad"]) < 0.01, recs
