"""`hil-landing` subcommands of the built-in vehicle (`sitl.vehicle`)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this package's subcommands (each sets ``handler`` to a function of the namespace)."""
    p = subparsers.add_parser(
        "sitl", help="run the built-in simulated vehicle as a MAVLink endpoint",
        description="Run the built-in simulated multirotor standalone, in real time (times a "
        "speed factor), speaking MAVLink 2 like PX4 SITL (or ArduCopter) until Ctrl-C.")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                   help="MAVLink personality (default px4)")
    p.add_argument("--speed-factor", type=float, default=1.0, metavar="N",
                   help="simulated seconds per wall second, like PX4_SIM_SPEED_FACTOR (default 1)")
    p.add_argument("--mavlink", default="udpout:127.0.0.1:14540", metavar="URL",
                   help="udpout:HOST:PORT (send there, as PX4's offboard link), "
                   "udpin:HOST:PORT (listen) or tcpin:HOST:PORT (serve one TCP client, as "
                   "ArduPilot SITL's tcp:5760; the clock waits for it) "
                   "(default udpout:127.0.0.1:14540)")
    p.add_argument("--gcs", action="append", default=[], metavar="URL",
                   help="also serve a ground station on URL, e.g. udpout:127.0.0.1:14550 for "
                   "QGroundControl, as PX4's second link (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="seed of wind gusts, estimator drift and rangefinder noise")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S wall-clock seconds (default: run until Ctrl-C)")
    p.set_defaults(handler=run_sitl)


def run_sitl(args: argparse.Namespace) -> int:
    import signal
    import threading

    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration must be > 0, got {args.duration}")
    if not args.speed_factor > 0:
        raise ValueError(f"--speed-factor must be > 0, got {args.speed_factor}")
    stop = threading.Event()
    on_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set()) if on_main_thread else None
    if args.duration is not None:
        timer = threading.Timer(args.duration, stop.set)
        timer.daemon = True
        timer.start()
    try:
        return _run(args, stop)
    finally:
        if on_main_thread:
            signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace, stop) -> int:
    from sitl.vehicle import SimulatedVehicle

    with SimulatedVehicle(autopilot=args.autopilot, mavlink_url=args.mavlink,
                          seed=args.seed, extra_mavlink_urls=args.gcs) as vehicle:
        host, port = vehicle.mavlink_local_address
        gcs = "".join(f", ground station {url}" for url in args.gcs)
        print(f"hil-landing sitl: {args.autopilot} vehicle, MAVLink 2 {args.mavlink} "
              f"(local {host}:{port}){gcs}, speed x{args.speed_factor:g}; Ctrl-C to stop",
              flush=True)
        try:
            vehicle.run_realtime(args.speed_factor, stop)
        except KeyboardInterrupt:
            pass
        stats = vehicle.mavlink_stats
        print(f"hil-landing sitl: stopped at t={vehicle.time_s:.1f} s simulated, mode "
              f"{vehicle.mode}, {'armed' if vehicle.armed else 'disarmed'}, "
              f"{stats.get('sent', 0)} messages sent, {stats.get('received', 0)} received, "
              f"{stats.get('malformed', 0) + stats.get('unknown', 0)} malformed/unknown",
              flush=True)
    return 0
