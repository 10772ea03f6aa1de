"""`hil-landing` subcommands of the `sitl` package."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this package's subcommands (each sets ``handler`` to a function of the namespace)."""
    _register_marker(subparsers)
    _register_render(subparsers)


def _register_marker(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "marker", help="write the landing pad at true scale for printing (PNG or PDF)",
        description="Write the landing pad (white sheet, black ring, square and rectangle; "
        "heading up) at its true physical size: a PNG with its dpi recorded, or a vector PDF "
        "whose page is the sheet.")
    parser.add_argument("--out", required=True, help="output file, .png or .pdf")
    parser.add_argument("--size-m", type=float, default=None,
                        help="side of the printed sheet in metres (default: the simulated "
                        "pad's, 1.90 m); the marker scales with it")
    parser.add_argument("--dpi", type=float, default=100.0,
                        help="PNG resolution in dots per inch (default 100)")
    parser.set_defaults(handler=_marker)


def _marker(args: argparse.Namespace) -> int:
    from sitl.marker import MarkerParams, write_marker

    printed = write_marker(args.out, MarkerParams(), args.size_m, args.dpi)
    print(f"{args.out}: sheet {printed.sheet_side_m:.3f} m, ring outer diameter "
          f"{printed.ring_outer_diameter_m:.3f} m, square {printed.square_side_m:.3f} m")
    return 0


def _register_render(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "render", help="render one downward-camera frame of the simulated world",
        description="Render what the downward camera sees from one vehicle pose and print "
        "the pad's ground truth (x_px, y_px from the image centre, theta_rad).")
    parser.add_argument("--x", type=float, default=0.0, help="vehicle position north of the pad's centre, m (default 0; the camera sits 0.5 m ahead of it)")
    parser.add_argument("--y", type=float, default=0.0, help="vehicle position east of the pad's centre, m (default 0)")
    parser.add_argument("--alt", type=float, default=5.0, help="altitude above ground, m (default 5)")
    parser.add_argument("--yaw", type=float, default=0.0, help="yaw, degrees clockwise from north (default 0)")
    parser.add_argument("--roll", type=float, default=0.0, help="roll, degrees (right side down; default 0)")
    parser.add_argument("--pitch", type=float, default=0.0, help="pitch, degrees (nose up; default 0)")
    parser.add_argument("--pad-yaw", type=float, default=0.0,
                        help="the pad's heading, degrees clockwise from north")
    parser.add_argument("--seed", type=int, default=0, help="world seed (texture, clutter, noise; default 0)")
    parser.add_argument("--clean", action="store_true",
                        help="plain view: no distractors, shadows, lighting, noise or blur")
    parser.add_argument("--blur", type=float, default=None, help="Gaussian blur sigma, pixels")
    parser.add_argument("--gray", action="store_true", help="write a grey frame")
    parser.add_argument("--out", required=True, help="output image (.png, .jpg, ...)")
    parser.set_defaults(handler=_render)


def _render(args: argparse.Namespace) -> int:
    import math
    from dataclasses import replace

    from sitl.camera import Camera, CameraParams
    from sitl.image_file import write_image
    from sitl.pose import Pose
    from sitl.world import World, WorldParams

    if not (math.isfinite(args.alt) and args.alt > 0):
        raise ValueError(f"--alt must be above the ground, got {args.alt}")
    params = WorldParams.clean() if args.clean else WorldParams()
    params = params.with_pad(0.0, 0.0, math.radians(args.pad_yaw))
    if args.blur is not None:
        params = replace(params, blur_sigma_px=args.blur)
    camera = Camera(CameraParams(), World(params, seed=args.seed))
    pose = Pose.from_cli(args.x, args.y, args.alt, args.yaw, args.roll, args.pitch)
    frame = camera.render_gray(pose) if args.gray else camera.render(pose)
    write_image(args.out, frame)
    truth = camera.ground_truth(pose)
    if truth is None:
        print(f"{args.out}: pad centre not in view")
    else:
        print(f"{args.out}: pad x_px {truth.x_px:.2f} y_px {truth.y_px:.2f} theta_rad "
              f"{truth.theta_rad:.4f} fully_in_view {truth.fully_in_view}")
    return 0
