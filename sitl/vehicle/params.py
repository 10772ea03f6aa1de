"""Parameters of the built-in vehicle: airframe, PX4-like controller limits and gains, failsafes.

One frozen dataclass, units in the names. Limits carry the PX4 parameter they mirror (v1.16
defaults) so a reader can compare with a real vehicle; ArduPilot-only figures are marked too.
:meth:`VehicleParams.for_autopilot` gives each personality the airframe and response fitted to
recordings of the real SITL (tests/data/fidelity, docs/fidelity.md), and optionally the
estimator errors measured on PX4 SIH.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

GRAVITY_MPS2 = 9.80665
#: Estimator drift (1 sigma) of the earlier PX4-SIH stand-in; the measured one is ESTIMATORS.
PX4_SIH_DRIFT_MPS = 0.1

# Fitted to PX4 v1.16 SITL's SIH quadrotor (docs/fidelity.md): SIH's own airframe (SIH_MASS 1 kg,
# SIH_KDV linear drag 1 N per m/s, SIH_T_MAX 5 N and SIH_Q_MAX 0.1 N m per motor, SIH_KDW,
# SIH_T_TAU) under PX4's default velocity gains, which with that drag reach only about 80 % of a
# horizontal step within 4 s; 0.1 s of setpoint dead time; a faster vertical and yaw response;
# braking (jerk-limited in PX4) at an effective 1.5 m/s^2.
PX4_SIH_RESPONSE = {
    "mass_kg": 1.0, "inertia_xx_kgm2": 0.025, "inertia_yy_kgm2": 0.025,
    "inertia_zz_kgm2": 0.030, "arm_length_m": 0.283, "thrust_to_weight": 2.04,
    "motor_time_constant_s": 0.05, "yaw_moment_per_thrust_m": 0.02,
    "drag_linear_ns_per_m": 1.0, "drag_quadratic_ns2_per_m2": 0.0, "drag_over_ground": True,
    "angular_damping_nms": 0.025,
    "setpoint_delay_s": 0.1, "z_vel_gain": 5.0, "z_vel_integral": 1.5, "yaw_rate_gain": 3.0,
    "yaw_att_gain": 1.0, "acc_hor_max_mps2": 1.5, "land_crawl_speed_mps": 0.45,
}
# ArduCopter SITL's GUIDED velocity control (shaped, holding its path: sitl/vehicle/commander.py)
# fitted to the commands a real ArduCopter landing sent hovering at H_L, replayed, and to the
# steps: 0.12 s of dead time, a softer velocity loop, a pull of 2 per second back onto the path;
# its velocity error correlates for 2.5 s (docs/fidelity.md), and its velocity estimate is off
# its own position's rate by a steady -0.016 m/s north, +0.014 east at every height (six
# recorded landings of ArduCopter 46ae7859, 2026-12-24; docs/real_autopilots.md).
ARDUPILOT_SITL_RESPONSE = {"setpoint_delay_s": 0.12, "xy_vel_gain": 1.4, "ardupilot_path_gain": 2.0,
                           "velocity_drift_time_constant_s": 2.5,
                           "velocity_estimate_offset_ned_mps": (-0.016, 0.014, 0.0)}
RESPONSES = {"px4": PX4_SIH_RESPONSE, "ardupilot": ARDUPILOT_SITL_RESPONSE}
# Estimator errors: "default", a good GNSS + IMU estimate; "px4-sih", measured on PX4 v1.16 SIH
# hovering under zero velocity commands: the velocity estimate off by 0.22 m/s rms
# horizontally and 0.21 m/s vertically (correlation about 7.5 s) while the position estimate
# stays within about 0.15 m (0.3 m vertically) of the truth; below 5 m the rangefinder anchors
# the vertical estimate (its land from 1 m sank at 0.47 m/s as commanded).
ESTIMATORS = {
    "default": {},
    "px4-sih": {"velocity_drift_sigma_mps": 0.22, "vertical_velocity_drift_sigma_mps": 0.21,
                "velocity_drift_time_constant_s": 7.5, "position_drift_leak_s": 0.2,
                "position_wander_sigma_m": 0.15, "vertical_position_wander_sigma_m": 0.3,
                "position_wander_time_constant_s": 15.0, "range_aided_below_m": 5.0},
}


@dataclass(frozen=True, slots=True)
class VehicleParams:
    # --- airframe (a 450-class quadrotor, X layout) ---
    mass_kg: float = 1.5
    inertia_xx_kgm2: float = 0.029
    inertia_yy_kgm2: float = 0.029
    inertia_zz_kgm2: float = 0.055
    arm_length_m: float = 0.225
    thrust_to_weight: float = 2.0          # all four motors at full thrust / weight
    motor_time_constant_s: float = 0.03    # first-order motor (thrust) lag
    yaw_moment_per_thrust_m: float = 0.016  # reaction torque per newton of thrust
    drag_linear_ns_per_m: float = 0.15     # airframe drag, linear part, N per m/s airspeed
    drag_quadratic_ns2_per_m2: float = 0.02
    # A damping fitted to a simulator without air (PX4 SIH's KDV: 1 N per m/s on 1 kg, a free
    # fall of 10 m/s) is not a drag an airframe has: with drag_over_ground the drag_* figures
    # damp the ground velocity, as in SIH, and the wind pushes by what a 450-class airframe's
    # drag (air_drag_*, the default airframe's) gains from the airspeed over the ground speed.
    drag_over_ground: bool = False
    air_drag_linear_ns_per_m: float = 0.15
    air_drag_quadratic_ns2_per_m2: float = 0.02
    angular_damping_nms: float = 0.002

    # --- environment (seeded) ---
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)  # steady wind
    gust_sigma_mps: float = 0.0            # gust standard deviation per axis
    gust_time_constant_s: float = 2.0
    # Estimator drift: telemetry and position hold use an estimate whose horizontal velocity
    # error wanders (a seeded Gauss-Markov process), so the vehicle drifts under zero-velocity
    # commands and landings must close the loop on the camera. The default (2 cm/s, a good
    # GNSS + IMU estimate in hover) keeps the paper's "start with the pad in view" true; PX4's SIH
    # drifts about five times more (DESIGN: 0.5-1.5 m over seconds): PX4_SIH_DRIFT_MPS.
    # The position error it integrates leaks away over position_drift_leak_s.
    velocity_drift_sigma_mps: float = 0.02
    velocity_drift_time_constant_s: float = 5.0
    position_drift_leak_s: float = 30.0
    vertical_velocity_drift_sigma_mps: float = 0.0   # the same, vertically ...
    # ... except below this height, where the rangefinder anchors the vertical estimate
    # (PX4's conditional range aiding: EKF2_RNG_CTRL 1, EKF2_RNG_A_HMAX 5 m); the vertical
    # errors fade out over the metre above it. 0: never anchored.
    range_aided_below_m: float = 0.0
    # A slow wander of the position estimate on its own (a GNSS-anchored estimate: PX4 SIH's
    # follows the truth within 0.1-0.3 m while its velocity is off), per axis.
    position_wander_sigma_m: float = 0.0
    vertical_position_wander_sigma_m: float = 0.0
    position_wander_time_constant_s: float = 15.0
    # A steady offset of the velocity estimate that its position estimate does not integrate
    # (NED, m/s): an estimate whose velocity disagrees with its own position's rate.
    velocity_estimate_offset_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)

    # --- simulation ---
    physics_rate_hz: float = 200.0
    # Dead time from a received offboard/GUIDED setpoint to the controller acting on it (the
    # autopilot's scheduling and setpoint shaping; measured against the real SITLs).
    setpoint_delay_s: float = 0.0
    # PX4 personality: also send a gimbal HEARTBEAT and gimbal-manager commands at touchdown,
    # as PX4 SITL does (DESIGN), so clients learn to ignore traffic that is not theirs.
    mimic_px4_link_quirks: bool = True

    # --- PX4 multicopter position control (mc_pos_control) ---
    xy_pos_gain: float = 0.95              # MPC_XY_P
    z_pos_gain: float = 1.0                # MPC_Z_P
    xy_vel_gain: float = 1.8               # MPC_XY_VEL_P_ACC
    xy_vel_integral: float = 0.4           # MPC_XY_VEL_I_ACC
    z_vel_gain: float = 4.0                # MPC_Z_VEL_P_ACC
    z_vel_integral: float = 2.0            # MPC_Z_VEL_I_ACC
    xy_vel_max_mps: float = 12.0           # MPC_XY_VEL_MAX
    z_vel_max_up_mps: float = 3.0          # MPC_Z_VEL_MAX_UP
    z_vel_max_down_mps: float = 1.5        # MPC_Z_VEL_MAX_DN
    tilt_max_rad: float = math.radians(45.0)  # MPC_TILTMAX_AIR
    acc_hor_max_mps2: float = 3.0          # MPC_ACC_HOR (auto modes)
    acc_up_max_mps2: float = 4.0           # MPC_ACC_UP_MAX
    acc_down_max_mps2: float = 3.0         # MPC_ACC_DOWN_MAX
    thrust_min_fraction: float = 0.12      # MPC_THR_MIN
    takeoff_speed_mps: float = 1.5         # MPC_TKO_SPEED
    takeoff_altitude_m: float = 2.5        # MIS_TAKEOFF_ALT
    land_speed_mps: float = 0.7            # MPC_LAND_SPEED
    land_alt3_m: float = 1.0               # MPC_LAND_ALT3: below it (rangefinder) ...
    land_crawl_speed_mps: float = 0.3      # ... descend at MPC_LAND_CRWL
    land_alt1_m: float = 10.0              # MPC_LAND_ALT1: above it descend at MPC_Z_VEL_MAX_DN
    land_alt2_m: float = 5.0               # MPC_LAND_ALT2: below it descend at MPC_LAND_SPEED
    yaw_rate_auto_max_rad_s: float = math.radians(45.0)  # MPC_YAWRAUTO_MAX

    # --- PX4 attitude and rate control (mc_att_control, mc_rate_control) ---
    roll_pitch_att_gain: float = 6.5       # MC_ROLL_P, MC_PITCH_P
    yaw_att_gain: float = 2.8              # MC_YAW_P
    roll_pitch_rate_max_rad_s: float = math.radians(220.0)  # MC_ROLLRATE_MAX, MC_PITCHRATE_MAX
    yaw_rate_max_rad_s: float = math.radians(200.0)          # MC_YAWRATE_MAX
    roll_pitch_rate_gain: float = 18.0     # rad/s^2 per rad/s of rate error
    yaw_rate_gain: float = 8.0

    # --- commander, land detector, failsafes ---
    arm_ready_after_s: float = 4.0         # PX4 SITL: ready to arm ~4 s after boot
    offboard_stream_max_age_s: float = 0.5  # entering OFFBOARD needs setpoints at > 2 Hz
    offboard_loss_timeout_s: float = 1.0   # COM_OF_LOSS_T: loss detected, vehicle brakes and holds
    offboard_loss_action_delay_s: float = 1.0  # then POSCTL hover (DESIGN: ~2 s after the last)
    offboard_loss_land_after_s: float = 5.0    # then, no new command: AUTO.LAND (ours; inf: never)
    land_detect_time_s: float = 1.0        # ground contact this long with low thrust -> landed
    disarm_after_land_s: float = 2.0       # COM_DISARM_LAND
    disarm_preflight_s: float = 10.0       # COM_DISARM_PRFLT: armed but never took off
    home_lat_deg: float = 47.397742        # PX4 SITL default home: geodetic world origin
    home_lon_deg: float = 8.545594
    home_alt_amsl_m: float = 488.0

    # --- ArduPilot personality ---
    ardupilot_arm_ready_after_s: float = 40.0   # GPS fix + EKF (DESIGN)
    ardupilot_ekf_origin_after_s: float = 20.0  # LOCAL_POSITION_NED only after this
    ardupilot_guided_timeout_s: float = 3.0     # GUID_TIMEOUT
    ardupilot_land_speed_mps: float = 0.5       # LAND_SPEED 50 cm/s
    ardupilot_land_alt_low_m: float = 10.0      # LAND_ALT_LOW: above it descend faster
    ardupilot_descent_max_mps: float = 1.5      # WPNAV_SPEED_DN
    ardupilot_guided_accel_mps2: float = 2.5    # WPNAV_ACCEL: GUIDED's velocity shaping ...
    ardupilot_jerk_mps3: float = 5.0            # ... PSC_JERK_NE
    ardupilot_path_gain: float = 1.0            # 1/s: back onto that path (PSC_NE_POS_P)
    ardupilot_guided_options: float = 0.0       # GUID_OPTIONS (bit 4, 16: velocity targets
                                                # do not hold position)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("wind_ned_mps", "velocity_estimate_offset_ned_mps"):
                if len(value) != 3 or not all(math.isfinite(v) for v in value):
                    raise ValueError(f"{f.name} must be 3 finite numbers, got {value!r}")
                continue
            if f.name.startswith("home_") or f.name == "offboard_loss_land_after_s":
                if math.isnan(value):
                    raise ValueError(f"{f.name} must be a number, got {value}")
                continue
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{f.name} must be finite and >= 0, got {value}")
        for name in ("mass_kg", "inertia_xx_kgm2", "inertia_yy_kgm2", "inertia_zz_kgm2",
                     "arm_length_m", "motor_time_constant_s", "physics_rate_hz",
                     "gust_time_constant_s", "velocity_drift_time_constant_s",
                     "position_drift_leak_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.thrust_to_weight <= 1.0:
            raise ValueError(f"thrust_to_weight must be > 1 to hover, got {self.thrust_to_weight}")
        if not 0 < self.tilt_max_rad < math.pi / 2:
            raise ValueError(f"tilt_max_rad must be in (0, pi/2), got {self.tilt_max_rad}")

    @classmethod
    def for_autopilot(cls, autopilot: str, estimator: str = "default") -> "VehicleParams":
        """The parameters of the ``autopilot`` personality ("px4" | "ardupilot"), fitted to its
        real SITL, with the ``estimator`` preset (:data:`ESTIMATORS`)."""
        if autopilot not in RESPONSES:
            raise ValueError(f"autopilot must be one of {sorted(RESPONSES)}, got {autopilot!r}")
        if estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {sorted(ESTIMATORS)}, got {estimator!r}")
        return replace(cls(), **RESPONSES[autopilot], **ESTIMATORS[estimator])

    @property
    def max_motor_thrust_n(self) -> float:
        return self.thrust_to_weight * self.mass_kg * GRAVITY_MPS2 / 4.0
