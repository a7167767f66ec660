"""The ``rowpilot vision`` commands (detect, render): crop row detection in camera images."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from rowpilot.cli.field import _resolve_field
from rowpilot.cli.status import EXIT_ERROR
from rowpilot.field.io import load_field
from rowpilot.sensors.camera import CameraParams

if TYPE_CHECKING:
    import numpy as np


def _camera(args: argparse.Namespace) -> CameraParams:
    """The camera of ``--camera FILE``, else the paper's (§2.2)."""
    from rowpilot.vision.camera_config import load_camera

    return load_camera(Path(args.camera)) if args.camera else CameraParams()


def _read_image(name: str) -> np.ndarray | None:
    """A BGR image from a file, or None when it cannot be decoded (OSError if unreadable)."""
    import cv2
    import numpy as np

    data = np.frombuffer(Path(name).read_bytes(), dtype=np.uint8)
    return cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None


def _vision_detect(args: argparse.Namespace) -> int:
    from rowpilot.vision.detect import DetectorParams, RowDetector

    camera = _camera(args)
    params = DetectorParams(row_spacing_m=args.row_spacing)
    # one detector per image size: another size is the same camera resized (intrinsics scaled)
    detectors = {(camera.width_px, camera.height_px): RowDetector(camera, params)}
    status = 0
    for name in args.images:
        try:
            image = _read_image(name)
        except OSError as exc:
            print(f"error: {name}: {exc.strerror or exc}", file=sys.stderr)
            status = EXIT_ERROR
            continue
        if image is None:
            print(f"error: {name}: not an image file OpenCV can read", file=sys.stderr)
            status = EXIT_ERROR
            continue
        h, w = image.shape[:2]
        detector = detectors.get((w, h))
        if detector is None:
            try:
                detector = detectors[(w, h)] = RowDetector(camera.scaled_to(w, h), params)
            except ValueError as exc:
                print(f"error: {name}: {exc}", file=sys.stderr)
                status = EXIT_ERROR
                continue
        det = detector(image)
        if args.json:
            found = det.rows_found
            record = {
                "file": name,
                "rows_found": found,
                "offset_m": round(det.offset_m, 5) if found else None,
                "heading_rad": round(det.heading_rad, 5) if found else None,
                "ms": round(det.ms, 3),
                "confidence": round(det.confidence, 3),
            }
            print(json.dumps(record), flush=True)
        elif det.rows_found:
            side = "right" if det.offset_m >= 0 else "left"
            print(
                f"{name}: rows, offset {det.offset_m:+.3f} m (row to the {side}), heading "
                f"{det.heading_rad:+.4f} rad, confidence {det.confidence:.2f}, {det.ms:.1f} ms",
                flush=True,
            )
        else:
            print(f"{name}: no rows (confidence {det.confidence:.2f}), {det.ms:.1f} ms", flush=True)
    return status


def _vision_calibrate(args: argparse.Namespace) -> int:
    from rowpilot.vision.calibrate import CalibrationError, calibrate
    from rowpilot.vision.camera_config import camera_toml

    images = []
    for name in args.images:
        try:
            image = _read_image(name)
        except OSError as exc:
            print(f"error: {name}: {exc.strerror or exc}", file=sys.stderr)
            return EXIT_ERROR
        if image is None:
            print(f"error: {name}: not an image file OpenCV can read", file=sys.stderr)
            return EXIT_ERROR
        images.append(image)
    try:
        believed = _camera(args)
        if args.height is not None:
            if not 0.2 <= args.height <= 5.0:
                raise ValueError(f"--height {args.height:g}: the lens height must be 0.2–5 m")
            believed = replace(believed, height_m=args.height)
        cal = calibrate(images, believed, args.row_spacing, focal_unknown=args.height is not None)
    except (CalibrationError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    cam = cal.camera
    if args.json:
        print(
            json.dumps(
                {
                    "tilt_deg": cam.tilt_deg,
                    "roll_deg": cam.roll_deg,
                    "height_m": cam.height_m,
                    "fx_px": cam.fx_px,
                    "fy_px": cam.fy_px,
                    "focal_estimated": args.height is not None,
                    "width_px": cam.width_px,
                    "height_px": cam.height_px,
                    "images": cal.images,
                    "used": cal.used,
                    "spacing_m": round(cal.spacing_m, 5),
                    "asymmetry_m": round(cal.asymmetry_m, 5),
                    "sharpness": round(cal.sharpness, 4),
                }
            )
        )
    else:
        focal = f", focal {cam.fx_px:.1f} px" if args.height is not None else ""
        print(
            f"tilt {cam.tilt_deg:.2f}°, roll {cam.roll_deg:+.2f}°, height {cam.height_m:.3f} m"
            f"{focal} (from {cal.used} of {cal.images} images, "
            f"{cam.width_px}×{cam.height_px} px: rows {cal.spacing_m:.4f} m apart, "
            f"left − right {cal.asymmetry_m * 1000:+.1f} mm, "
            f"sharpness {cal.sharpness:.2f})"
        )
    if args.out:
        note = (
            f"estimated by rowpilot vision calibrate from {cal.used} images, "
            f"row spacing {args.row_spacing:g} m"
            + (f", height {args.height:g} m measured" if args.height is not None else "")
        )
        Path(args.out).write_text(camera_toml(cam, note), encoding="utf-8")
        if not args.json:
            print(f"wrote {args.out}")
    return 0


def _vision_render(args: argparse.Namespace) -> int:
    import csv

    import cv2

    from rowpilot.vision.crop import CropField, CropParams
    from rowpilot.vision.render import CameraRenderer, poses_along_first_pass

    field = load_field(_resolve_field(args.field))
    camera = _camera(args)
    crop = CropField.for_field(
        field, CropParams(row_spacing_m=field.settings.row_spacing_m), seed=args.seed
    )
    renderer = CameraRenderer(camera, crop, seed=args.seed)
    shots = poses_along_first_pass(field, camera, args.count, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "truth.csv").open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(
            ["file", "t_s", "x_m", "y_m", "pose_heading_rad", "offset_m", "heading_rad"]
        )
        for k, (t_s, pose) in enumerate(shots):
            name = f"frame_{k:04d}.png"
            if not cv2.imwrite(str(out / name), renderer.render(pose, t_s)):
                raise OSError(0, "cannot write the image", str(out / name))
            offset, heading = renderer.render_truth(pose)
            writer.writerow(
                [
                    name,
                    f"{t_s:.3f}",
                    f"{pose.x:.4f}",
                    f"{pose.y:.4f}",
                    f"{pose.heading:.6f}",
                    f"{offset:.5f}",
                    f"{heading:.6f}",
                ]
            )
    print(
        f"wrote {len(shots)} images and truth.csv to {out} (field {field.name}, seed {args.seed})"
    )
    return 0


def add_commands(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """The ``vision`` group: ``vision detect``, ``vision calibrate`` and ``vision render``."""
    vision = sub.add_parser("vision", help="crop row detection in camera images").add_subparsers(
        dest="vision_command", required=True
    )
    p = vision.add_parser("detect", help="find the crop rows in image files (εδ_img, εθ_img)")
    p.add_argument("images", nargs="+", metavar="IMAGE", help="image files from the row camera")
    p.add_argument("--camera", help="the camera's camera.toml (default: the paper's camera)")
    p.add_argument(
        "--row-spacing", type=float, default=0.5, help="distance between rows in m (default 0.5)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object per image")
    p.set_defaults(func=_vision_detect)
    p = vision.add_parser(
        "calibrate",
        help="estimate the camera's tilt, roll and height (or focal length) from images of rows",
    )
    p.add_argument("images", nargs="+", metavar="IMAGE", help="images of crop rows, one camera")
    p.add_argument("--camera", help="the camera as believed (default: the paper's camera)")
    p.add_argument(
        "--row-spacing", type=float, default=0.5, help="distance between rows in m (default 0.5)"
    )
    p.add_argument(
        "--height",
        type=float,
        metavar="M",
        help="the lens height above the ground, measured: the focal length is then estimated "
        "instead of the height (rows fix only their ratio)",
    )
    p.add_argument("--out", help="write the estimated camera.toml here")
    p.add_argument("--json", action="store_true", help="print the estimate as one JSON object")
    p.set_defaults(func=_vision_calibrate)
    p = vision.add_parser("render", help="render camera images along a field's first pass")
    p.add_argument("field", help="a field folder or file, or the name of one under fields/")
    p.add_argument("--out", required=True, help="folder for the PNG images and truth.csv")
    p.add_argument("--count", type=int, default=20, help="number of images (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the crop and the light (default 0)")
    p.add_argument("--camera", help="the camera's camera.toml (default: the paper's camera)")
    p.set_defaults(func=_vision_render)
