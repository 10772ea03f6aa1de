"""The autopilot parameters a client may read and set over MAVLink (PARAM_* protocol).

Only the flight-behaviour limits a companion or MAVSDK touches (e.g. MAVSDK's
``set_takeoff_altitude`` writes MIS_TAKEOFF_ALT), each mapped onto a :class:`VehicleParams`
field with the autopilot's own unit. Airframe figures are not settable at runtime.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from sitl.vehicle.params import VehicleParams


@dataclass(frozen=True)
class ParamSpec:
    name: str
    field: str
    scale: float = 1.0  # autopilot unit -> VehicleParams unit

    def read(self, params: VehicleParams) -> float:
        return getattr(params, self.field) / self.scale


_DEG = math.pi / 180.0

PX4_PARAMS = (
    ParamSpec("COM_DISARM_LAND", "disarm_after_land_s"),
    ParamSpec("COM_DISARM_PRFLT", "disarm_preflight_s"),
    ParamSpec("COM_OF_LOSS_T", "offboard_loss_timeout_s"),
    ParamSpec("MC_YAWRATE_MAX", "yaw_rate_max_rad_s", _DEG),
    ParamSpec("MPC_ACC_DOWN_MAX", "acc_down_max_mps2"),
    ParamSpec("MPC_ACC_HOR", "acc_hor_max_mps2"),
    ParamSpec("MPC_ACC_UP_MAX", "acc_up_max_mps2"),
    ParamSpec("MIS_TAKEOFF_ALT", "takeoff_altitude_m"),
    ParamSpec("MPC_LAND_ALT1", "land_alt1_m"),
    ParamSpec("MPC_LAND_ALT2", "land_alt2_m"),
    ParamSpec("MPC_LAND_SPEED", "land_speed_mps"),
    ParamSpec("MPC_TILTMAX_AIR", "tilt_max_rad", _DEG),
    ParamSpec("MPC_TKO_SPEED", "takeoff_speed_mps"),
    ParamSpec("MPC_XY_VEL_MAX", "xy_vel_max_mps"),
    ParamSpec("MPC_YAWRAUTO_MAX", "yaw_rate_auto_max_rad_s", _DEG),
    ParamSpec("MPC_Z_VEL_MAX_DN", "z_vel_max_down_mps"),
    ParamSpec("MPC_Z_VEL_MAX_UP", "z_vel_max_up_mps"),
)
ARDUPILOT_PARAMS = (
    ParamSpec("GUID_OPTIONS", "ardupilot_guided_options"),
    ParamSpec("GUID_TIMEOUT", "ardupilot_guided_timeout_s"),
    ParamSpec("LAND_ALT_LOW", "ardupilot_land_alt_low_m", 0.01),   # cm
    ParamSpec("LAND_SPEED", "ardupilot_land_speed_mps", 0.01),     # cm/s
    ParamSpec("WPNAV_SPEED_DN", "ardupilot_descent_max_mps", 0.01),  # cm/s
)


class ParamTable:
    """Name/index lookup over one personality's parameters."""

    def __init__(self, specs: tuple[ParamSpec, ...]) -> None:
        self.specs = specs
        self._by_name = {s.name: s for s in specs}

    def __len__(self) -> int:
        return len(self.specs)

    def find(self, name: str, index: int) -> tuple[int, ParamSpec] | None:
        """By name, or by index when the name is empty (PARAM_REQUEST_READ semantics)."""
        if name:
            spec = self._by_name.get(name)
            return None if spec is None else (self.specs.index(spec), spec)
        if 0 <= index < len(self.specs):
            return index, self.specs[index]
        return None

    @staticmethod
    def with_value(params: VehicleParams, spec: ParamSpec, value: float) -> VehicleParams:
        """``params`` with one parameter changed; ValueError if the new set is invalid."""
        return replace(params, **{spec.field: value * spec.scale})
