"""Telemetry stream rates per personality, and the validation of a caller's overrides."""

from __future__ import annotations

import math
from collections.abc import Mapping

from sitl.vehicle.errors import VehicleConfigError

# Ground truth of the simulated body, off until a client asks (SET_MESSAGE_INTERVAL), as on
# the real SITLs: PX4's HIL_STATE_QUATERNION, ArduPilot's SIM_STATE.
PX4_GROUND_TRUTH = "HIL_STATE_QUATERNION"
ARDUPILOT_GROUND_TRUTH = "SIM_STATE"

# PX4 v1.16 SITL, offboard link (DESIGN), in Hz.
PX4_STREAM_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 5.0, "EXTENDED_SYS_STATE": 5.0, "ATTITUDE": 100.0,
    "ATTITUDE_QUATERNION": 50.0, "GLOBAL_POSITION_INT": 50.0, "LOCAL_POSITION_NED": 30.0,
    "DISTANCE_SENSOR": 10.0, "ALTITUDE": 10.0, "HOME_POSITION": 0.5, PX4_GROUND_TRUTH: 0.0,
}
# The rate SET_MESSAGE_INTERVAL's "default" (interval 0) gives a stream that is off at boot.
DEFAULT_REQUESTED_RATES_HZ: dict[str, float] = {
    **PX4_STREAM_RATES_HZ, PX4_GROUND_TRUTH: 20.0, ARDUPILOT_GROUND_TRUTH: 20.0}
# A lighter set for long lockstep campaigns; SET_MESSAGE_INTERVAL still changes any of them.
LOCKSTEP_STREAM_RATES_HZ: dict[str, float] = {
    **PX4_STREAM_RATES_HZ, "ATTITUDE": 50.0, "ATTITUDE_QUATERNION": 10.0,
    "GLOBAL_POSITION_INT": 10.0, "SYS_STATUS": 1.0,
}
# ArduCopter sends only HEARTBEAT until a client asks for streams.
ARDUPILOT_STREAM_RATES_HZ: dict[str, float] = {
    name: 0.0 for name in PX4_STREAM_RATES_HZ if name != PX4_GROUND_TRUTH} | {
    "HEARTBEAT": 1.0, ARDUPILOT_GROUND_TRUTH: 0.0}


def stream_rates(personality: str, overrides: Mapping[str, float] | None) -> dict[str, float]:
    """The boot-time rate of every stream: the personality's defaults with ``overrides``."""
    rates = dict(PX4_STREAM_RATES_HZ if personality == "px4" else ARDUPILOT_STREAM_RATES_HZ)
    for name, hz in (overrides or {}).items():
        if name not in rates:
            raise VehicleConfigError(f"unknown telemetry stream {name!r}; streams: {sorted(rates)}")
        if not (isinstance(hz, (int, float)) and math.isfinite(hz) and hz >= 0):
            raise VehicleConfigError(f"stream rate of {name} must be >= 0 Hz, got {hz!r}")
        rates[name] = float(hz)
    return rates
