"""Benchmark of the flight-controller client against the built-in vehicle (a script, not a test).

    python benchmarks/bench_fc_client.py [--seconds 20]

Prints, for the PX4 personality in lockstep over real loopback UDP: the wall-clock cost of
``send_velocity_body`` (setpoint -> MAVLink bytes on the socket, the companion's part of the
issue's setpoint_to_mavlink latency), of ``poll()`` after 20 ms of PX4-rate telemetry, the
client's CPU share of one core at those rates, and how fast whole flights run in lockstep.
Figures vary with machine load; run it on an idle machine for clean numbers.
"""

from __future__ import annotations

import argparse
import math
import os
import time

from companion.clock import LockstepClock
from companion.fc import FlightController, open_flight_controller
from sitl.vehicle.vehicle import SimulatedVehicle

TICK_S = 0.01


def open_pair(autopilot: str) -> tuple[FlightController, SimulatedVehicle]:
    vehicles: list[SimulatedVehicle] = []
    clock = LockstepClock(lambda dt: vehicles[0].advance(dt), tick_s=TICK_S)
    fc = open_flight_controller("udpin://127.0.0.1:0", clock)
    vehicles.append(SimulatedVehicle(autopilot=autopilot, seed=1,
                                     mavlink_url=f"udpout:127.0.0.1:{fc.local_port}").open())
    return fc, vehicles[0]


def percentile_us(samples: list[float], fraction: float) -> float:
    return sorted(samples)[int(fraction * (len(samples) - 1))] * 1e6


def bench_offboard_loop(seconds: float) -> None:
    fc, vehicle = open_pair("px4")
    try:
        fc.connect()
        fc.wait_ready(30)
        fc.arm()
        fc.takeoff(3.0)
        fc.start_offboard()
        send_s, poll_s = [], []
        end = fc.clock.now() + seconds
        while fc.clock.now() < end:  # a DUT at 50 Hz: one setpoint per 20 ms
            t = time.perf_counter()
            fc.send_velocity_body(0.1, 0.0, 0.0, 0.05)
            send_s.append(time.perf_counter() - t)
            fc.clock.sleep(0.02)
            t = time.perf_counter()
            fc.poll()
            poll_s.append(time.perf_counter() - t)
        print(f"send_velocity_body: median {percentile_us(send_s, 0.5):.0f} us, "
              f"p99 {percentile_us(send_s, 0.99):.0f} us (n={len(send_s)})")
        print(f"poll() after 20 ms of PX4-rate telemetry: median {percentile_us(poll_s, 0.5):.0f} "
              f"us, p99 {percentile_us(poll_s, 0.99):.0f} us")
        print(f"client CPU at PX4 rates: {sum(poll_s) / seconds * 100:.1f} % of one core")
    finally:
        fc.close()
        vehicle.close()


def bench_whole_flight(autopilot: str) -> None:
    fc, vehicle = open_pair(autopilot)
    try:
        start = time.perf_counter()
        fc.connect()
        fc.wait_ready(90, need_rangefinder=True)
        fc.arm()
        fc.takeoff(3.0)
        fc.fly_to(2.0, -1.0, 4.0, math.radians(60))
        fc.start_offboard()
        fc.send_velocity_body(0.5, 0.2, 0.1, 0.2)
        fc.hold()
        fc.land()
        fc.wait_landed()
        wall = time.perf_counter() - start
        print(f"{autopilot} flight (boot to disarm): {fc.clock.now():.1f} s simulated in "
              f"{wall:.2f} s wall, x{fc.clock.now() / wall:.0f} real time")
    finally:
        fc.close()
        vehicle.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated offboard seconds")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    bench_offboard_loop(args.seconds)
    for autopilot in ("px4", "ardupilot"):
        bench_whole_flight(autopilot)


if __name__ == "__main__":
    main()
