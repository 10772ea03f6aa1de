"""`hil-landing` subcommands of the `zynq` package: ``vectors``, ``detect``, ``bench``.

``bench`` takes a target (``bench detector``); other packages add theirs with
:func:`add_bench_target` from their own ``register``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

_BENCH_TARGETS = "bench_targets"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this package's subcommands (each sets ``handler`` to a function of the namespace)."""
    vectors = subparsers.add_parser(
        "vectors", help="write every stage of the bit-exact PL model for HDL test benches",
        description="Run the reference PL model on an image (1280x720 or any multiple of the "
        "block size) and write each stage as .raw and .hex files, objects.csv and "
        "manifest.json (format: docs/detector.md).")
    vectors.add_argument("frame", metavar="FRAME.png", help="input image (colour or grey)")
    vectors.add_argument("--out", required=True, metavar="DIR", help="output directory")
    vectors.set_defaults(handler=_vectors)

    detect = subparsers.add_parser(
        "detect", help="find the landing pad in one image and print it as JSON",
        description="Print one JSON object: found, x_px, y_px (pad centre minus image centre, "
        "x right, y down), theta_rad (rectangle -> square, clockwise from image up) and more.")
    detect.add_argument("image", metavar="IMAGE", help="input image (colour or grey)")
    detect.add_argument("--altitude", type=float, required=True, metavar="H",
                        help="altitude above the pad in metres (gives the expected C/S sizes)")
    detect.add_argument("--ring-px", type=int, metavar="C",
                        help="expected ring size in pixels (default: from --altitude)")
    detect.add_argument("--square-px", type=int, metavar="S",
                        help="expected square size in pixels (default: from --altitude)")
    detect.add_argument("--overlay", metavar="OUT.png", help="also draw the detector's view")
    detect.add_argument("--reference", action="store_true",
                        help="use the bit-exact reference PL model instead of the fast path")
    detect.set_defaults(handler=_detect)

    detector = add_bench_target(subparsers, "detector",
                                help="frames/s at 1280x720 of the fast path (1 thread and "
                                "OpenCV's default), the reference model and OpenCV's ArUco "
                                "detector, on the same rendered frames (docs/detector.md)")
    detector.add_argument("--json", action="store_true", help="print one JSON object")
    detector.add_argument("--seconds", type=float, default=2.0,
                          help="time per fast/ArUco figure, measured in 10 equal windows: "
                          "*_fps is the median window, *_best_fps the best (default 2)")
    detector.set_defaults(handler=_bench_detector)


def add_bench_target(subparsers: argparse._SubParsersAction, name: str,
                     help: str) -> argparse.ArgumentParser:
    """The parser of ``hil-landing bench NAME`` (creating ``bench`` on first use); set its
    ``handler`` with ``set_defaults``."""
    bench = subparsers.choices.get("bench")
    if bench is None:
        bench = subparsers.add_parser("bench", help="speed benchmarks (bench TARGET --help)")
        bench.set_defaults(handler=lambda args: _missing_target(bench))
        setattr(bench, _BENCH_TARGETS, bench.add_subparsers(dest="target", metavar="TARGET"))
    return getattr(bench, _BENCH_TARGETS).add_parser(name, help=help, description=help)


def _missing_target(bench: argparse.ArgumentParser) -> int:
    bench.print_usage(sys.stderr)
    raise ValueError("choose a benchmark target, e.g. `bench detector`")


def _read_image(path: str) -> Any:
    import os

    import cv2

    if not os.path.isfile(path):  # before OpenCV, which would add a warning line of its own
        raise ValueError(f"cannot read image {path!r}: no such file")
    frame = cv2.imread(path, cv2.IMREAD_COLOR)
    if frame is None:
        raise ValueError(f"cannot read image {path!r}")
    return frame


def _vectors(args: argparse.Namespace) -> int:
    from zynq.pl.vectors import write_vectors

    stages = write_vectors(_read_image(args.frame), args.out)
    print(f"{len(stages.table)} objects; stages written to {args.out}")
    return 0


def _detect(args: argparse.Namespace) -> int:
    from sitl.image_file import check_writable_image, write_image
    from sitl.marker import expected_sizes_px
    from zynq.pl import ReferencePipeline
    from zynq.ps import MarkerDetector
    from zynq.ps.overlay import draw_overlay

    if not (math.isfinite(args.altitude) and args.altitude > 0):
        raise ValueError(f"--altitude must be a positive number of metres, got {args.altitude}")
    if args.overlay:
        check_writable_image(args.overlay)
    ring_px, square_px = expected_sizes_px(args.altitude)
    ring_px = args.ring_px if args.ring_px is not None else ring_px
    square_px = args.square_px if args.square_px is not None else square_px
    frame = _read_image(args.image)
    detector = MarkerDetector(ReferencePipeline() if args.reference else None)
    detection = detector.detect(frame, ring_px, square_px)
    print(json.dumps(detection_json(detection, args.altitude)))
    if args.overlay:
        write_image(args.overlay, draw_overlay(frame, detection, args.altitude))
    return 0


def detection_json(detection: Any, altitude_m: float) -> dict[str, Any]:
    """The ``detect`` command's JSON object for one :class:`zynq.ps.Detection`."""
    match = detection.match
    out: dict[str, Any] = {
        "found": match is not None, "x_px": None, "y_px": None, "theta_rad": None,
        "theta_deg": None, "altitude_m": altitude_m, "ring_px": detection.ring_px,
        "square_px": detection.square_px, "objects": len(detection.pl.table),
        "ring_seen": None, "square": None, "rectangle": None, "ring": None,
    }
    if match is None:
        return out
    out.update(x_px=round(match.x_px, 3), y_px=round(match.y_px, 3),
               theta_rad=round(match.theta_rad, 6),
               theta_deg=round(math.degrees(match.theta_rad), 4),
               ring_seen=match.ring is not None)
    for key, obj in (("square", match.square), ("rectangle", match.rectangle),
                     ("ring", match.ring)):
        if obj is not None:
            out[key] = {"cx": round(obj.cx, 3), "cy": round(obj.cy, 3), "area": obj.area,
                        "bbox": [obj.x_min, obj.y_min, obj.x_max, obj.y_max]}
    return out


def _bench_detector(args: argparse.Namespace) -> int:
    from zynq.ps.bench import bench_detector

    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise ValueError(f"--seconds must be positive, got {args.seconds}")
    figures = bench_detector(seconds=args.seconds)
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>24}: {value}")
    return 0
