"""What differs between PX4 and ArduCopter on the wire: modes, frames, takeoff, streams.

Mode names are the autopilots' own (PX4 "AUTO.LOITER", ArduCopter "GUIDED"); a mode is encoded
into DO_SET_MODE's params and decoded from HEARTBEAT's custom_mode here and nowhere else.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

from pymavlink.dialects.v20 import common as mavlink

from companion.fc.telemetry import Telemetry

_PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
             7: "STABILIZED", 8: "RATTITUDE"}
_PX4_AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
                 8: "FOLLOW_TARGET", 9: "PRECLAND"}
_PX4_AUTO = 4

_COPTER_MODES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
                 6: "RTL", 7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP",
                 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB",
                 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
                 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE"}


class Personality(ABC):
    name: str
    offboard_mode: str   # where SET_POSITION_TARGET_LOCAL_NED is obeyed
    hold_mode: str
    land_mode: str
    body_velocity_frame: int
    needs_stream_requests: bool  # ArduPilot sends only HEARTBEAT until asked
    # OPTICAL_FLOW_RAD is fused as it comes (PX4: EKF2_OF_CTRL 1 by default; ArduPilot only
    # with FLOW_TYPE 5)
    fuses_optical_flow: bool
    hold_by_position_target: bool  # hold = offboard mode + a position target at the current pose
    # a velocity setpoint moves a position target flown on the position estimate (ArduCopter's
    # GUIDED), not one flown on the velocity estimate (PX4's offboard): companion/fc/bias.py
    flies_velocity_on_position: bool
    arm_mode: str | None  # mode to be in before arming (ArduPilot takes off from GUIDED)

    @abstractmethod
    def mode_name(self, custom_mode: int) -> str: ...

    @abstractmethod
    def mode_params(self, mode: str) -> tuple[float, float]:
        """DO_SET_MODE param2 and param3 for ``mode``; ValueError for an unknown name."""

    @abstractmethod
    def takeoff_params(self, telemetry: Telemetry, altitude_m: float) -> tuple[float, ...] | None:
        """NAV_TAKEOFF's seven params for a climb to ``altitude_m`` above home.

        None when the telemetry they need has not arrived yet.
        """


class Px4(Personality):
    name = "px4"
    offboard_mode = "OFFBOARD"
    hold_mode = "AUTO.LOITER"
    land_mode = "AUTO.LAND"
    body_velocity_frame = mavlink.MAV_FRAME_BODY_NED
    needs_stream_requests = False
    fuses_optical_flow = True
    hold_by_position_target = False
    flies_velocity_on_position = False
    arm_mode = None

    def mode_name(self, custom_mode: int) -> str:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        name = _PX4_MAIN.get(main, f"MAIN{main}")
        if main == _PX4_AUTO:
            return f"AUTO.{_PX4_AUTO_SUB.get(sub, f'SUB{sub}')}"
        return name

    def mode_params(self, mode: str) -> tuple[float, float]:
        main_name, _, sub_name = mode.partition(".")
        mains = {v: k for k, v in _PX4_MAIN.items()}
        subs = {v: k for k, v in _PX4_AUTO_SUB.items()}
        if main_name not in mains or (main_name == "AUTO") != bool(sub_name) or (
                sub_name and sub_name not in subs):
            raise ValueError(f"unknown PX4 mode {mode!r}")
        return float(mains[main_name]), float(subs.get(sub_name, 0))

    def takeoff_params(self, telemetry: Telemetry, altitude_m: float) -> tuple[float, ...] | None:
        # param7 is AMSL: home's AMSL altitude is the current AMSL minus the height above home.
        # NaN yaw / latitude / longitude: keep the current heading and position.
        if telemetry.altitude_amsl_m is None or telemetry.relative_altitude_m is None:
            return None
        amsl = telemetry.altitude_amsl_m - telemetry.relative_altitude_m + altitude_m
        return (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, amsl)


class ArduCopter(Personality):
    name = "ardupilot"
    offboard_mode = "GUIDED"
    hold_mode = "GUIDED"
    land_mode = "LAND"
    body_velocity_frame = mavlink.MAV_FRAME_BODY_OFFSET_NED
    needs_stream_requests = True
    fuses_optical_flow = False
    hold_by_position_target = True
    flies_velocity_on_position = True
    arm_mode = "GUIDED"

    def mode_name(self, custom_mode: int) -> str:
        return _COPTER_MODES.get(custom_mode, f"MODE{custom_mode}")

    def mode_params(self, mode: str) -> tuple[float, float]:
        numbers = {v: k for k, v in _COPTER_MODES.items()}
        if mode not in numbers:
            raise ValueError(f"unknown ArduCopter mode {mode!r}")
        return float(numbers[mode]), 0.0

    def takeoff_params(self, telemetry: Telemetry, altitude_m: float) -> tuple[float, ...] | None:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, altitude_m)  # GUIDED takeoff: metres above home


def personality_for(autopilot: int) -> Personality | None:
    """The personality of a HEARTBEAT's MAV_AUTOPILOT value, None if we do not fly it."""
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return Px4()
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ArduCopter()
    return None
