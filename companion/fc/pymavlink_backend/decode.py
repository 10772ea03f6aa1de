"""Turns pymavlink messages from the autopilot into :class:`~companion.fc.telemetry.Telemetry`."""

from __future__ import annotations

import dataclasses

from pymavlink.dialects.v20 import common as mavlink

from companion.fc.ground_truth import ground_truth_from
from companion.fc.pymavlink_backend.personality import Personality
from companion.fc.telemetry import (LandedState, Telemetry, distance_reading_m,
                                    euler_from_quaternion)
from sitl.pose import Pose

_PREARM_BIT = mavlink.MAV_SYS_STATUS_PREARM_CHECK
_DOWNWARD = mavlink.MAV_SENSOR_ROTATION_PITCH_270


class TelemetryDecoder:
    """Keeps the latest telemetry; ``update`` takes one message already known to be the target's."""

    def __init__(self, personality: Personality) -> None:
        self._personality = personality
        self._position: tuple[float, float, float] | None = None
        self._attitude: tuple[float, float, float] | None = None
        self.telemetry = Telemetry()
        self._handlers = {
            "HEARTBEAT": self._heartbeat,
            "LOCAL_POSITION_NED": self._local_position,
            "ATTITUDE": self._attitude_euler,
            "ATTITUDE_QUATERNION": self._attitude_quaternion,
            "DISTANCE_SENSOR": self._distance,
            "EXTENDED_SYS_STATE": self._extended_sys_state,
            "GLOBAL_POSITION_INT": self._global_position,
            "SYS_STATUS": self._sys_status,
            "STATUSTEXT": self._status_text,
            "HIL_STATE_QUATERNION": self._ground_truth,
            "SIM_STATE": self._ground_truth,
        }

    def update(self, msg: mavlink.MAVLink_message, now_s: float) -> bool:
        """Fold ``msg`` in; True if it carried telemetry this decoder keeps."""
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return False
        changes = handler(msg, now_s)
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None:
            changes["boot_time_s"] = boot_ms / 1000.0
        self.telemetry = dataclasses.replace(self.telemetry, **changes)
        return True

    def _heartbeat(self, msg, now_s: float) -> dict:
        return {"armed": bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
                "mode": self._personality.mode_name(msg.custom_mode),
                "heartbeat_time_s": now_s}

    def _local_position(self, msg, now_s: float) -> dict:
        self._position = (msg.x, msg.y, msg.z)
        return {"pose": self._pose(), "position_time_s": now_s,
                "velocity_ned_m_s": (msg.vx, msg.vy, msg.vz)}

    def _attitude_euler(self, msg, now_s: float) -> dict:
        self._attitude = (msg.roll, msg.pitch, msg.yaw)
        return {"pose": self._pose(), "attitude_time_s": now_s}

    def _attitude_quaternion(self, msg, now_s: float) -> dict:
        self._attitude = euler_from_quaternion(msg.q1, msg.q2, msg.q3, msg.q4)
        return {"pose": self._pose(), "attitude_time_s": now_s}

    def _distance(self, msg, now_s: float) -> dict:
        if msg.orientation != _DOWNWARD:
            return {}
        return {"distance_m": distance_reading_m(msg.current_distance, msg.min_distance,
                                                 msg.max_distance),
                "distance_time_s": now_s}

    def _extended_sys_state(self, msg, now_s: float) -> dict:
        try:
            state = LandedState(msg.landed_state)
        except ValueError:
            state = LandedState.UNDEFINED
        return {"landed_state": state, "landed_state_time_s": now_s}

    def _global_position(self, msg, now_s: float) -> dict:
        return {"altitude_amsl_m": msg.alt / 1000.0, "relative_altitude_m": msg.relative_alt / 1000.0,
                "global_position_time_s": now_s}

    def _sys_status(self, msg, now_s: float) -> dict:
        if not msg.onboard_control_sensors_present & _PREARM_BIT:
            return {"prearm_ok": None}
        return {"prearm_ok": bool(msg.onboard_control_sensors_health & _PREARM_BIT)}

    def _ground_truth(self, msg, now_s: float) -> dict:
        truth = ground_truth_from(msg.get_type(), msg.to_dict(), now_s)
        return {} if truth is None else {"ground_truth": truth}

    def _status_text(self, msg, now_s: float) -> dict:
        text = msg.text.rstrip("\x00").strip()
        return {"status_text": text, "status_text_time_s": now_s} if text else {}

    def _pose(self) -> Pose | None:
        if self._position is None or self._attitude is None:
            return None
        roll, pitch, yaw = self._attitude
        return Pose(*self._position, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw)
