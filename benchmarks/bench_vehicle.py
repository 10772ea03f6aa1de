"""Benchmark: simulated seconds per wall second of the built-in vehicle, in lockstep.

Flies a scripted PX4 flight (arm, takeoff, offboard body-velocity with yaw rate, land) driven
in-process through the commander, once without a MAVLink link and once with the endpoint
sending telemetry to a loopback UDP listener (PX4 rates and the lighter lockstep set).
Run: python benchmarks/bench_vehicle.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import socket
import time

from sitl.vehicle import SimulatedVehicle
from sitl.vehicle.streams import LOCKSTEP_STREAM_RATES_HZ
from sitl.vehicle.setpoints import FRAME_BODY_NED, resolve_target


def fly(vehicle: SimulatedVehicle, seconds: float, tick_s: float = 0.01) -> float:
    """Wall seconds to fly ``seconds`` of simulated time."""
    c = vehicle.commander
    start = time.perf_counter()
    vehicle.advance(4.5)
    c.arm(vehicle.time_s)
    c.takeoff(vehicle.time_s, 5.0, None)
    while vehicle.time_s < seconds:
        if vehicle.mode != "AUTO.TAKEOFF" and vehicle.time_s < seconds - 15:
            target = resolve_target(FRAME_BODY_NED, 0b010111111000, (0, 0, 0), (1.0, 0.5, 0.0),
                                    0.0, 0.3, vehicle.estimated_position_ned,
                                    vehicle.attitude_euler[2], vehicle.time_s)
            c.set_target(target)
            if vehicle.mode != "OFFBOARD":
                c.set_mode(vehicle.time_s, "OFFBOARD")
        elif vehicle.time_s >= seconds - 15 and vehicle.mode == "OFFBOARD":
            c.land(vehicle.time_s)
        vehicle.advance(tick_s)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run")
    args = parser.parse_args()
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 16)  # overflow is fine: it drops
    url = f"udpout:127.0.0.1:{sink.getsockname()[1]}"
    runs = [("vehicle alone (no MAVLink)", dict(mavlink_url=None)),
            ("with endpoint, PX4 rates", dict(mavlink_url=url)),
            ("with endpoint, lockstep rates", dict(mavlink_url=url,
                                                    stream_rates_hz=LOCKSTEP_STREAM_RATES_HZ))]
    print(f"{args.seconds:.0f} s simulated per run, physics 200 Hz, lockstep tick 10 ms")
    for label, kwargs in runs:
        with SimulatedVehicle(seed=1, **kwargs) as vehicle:
            wall = fly(vehicle, args.seconds)
            steps = vehicle.time_s * vehicle.params.physics_rate_hz
            sent = vehicle.mavlink_stats.get("sent", 0)
            print(f"{label:32s} {vehicle.time_s / wall:7.1f}x real time "
                  f"({wall / steps * 1e6:5.1f} us/step, {sent} messages sent)")
    sink.close()


if __name__ == "__main__":
    main()
