"""Closed-loop landings without MAVLink: controller + real camera geometry + a lagging vehicle.

The vehicle here is deliberately small: a first-order lag from the commanded body velocity and
yaw rate (time constants 0.3-0.5 s, like a tuned multirotor velocity loop), the setpoint applied
one frame late (the DUT's reply latency), and the body tilted by its acceleration (roll/pitch =
atan(a/g)) so the body-fixed camera's view shifts as a real multirotor's does. What the DUT sees
comes from ``sitl.camera.Camera`` (its ground truth, or the rendered frame through the
detector once ``zynq.ps`` provides one), with seeded pixel and heading noise; the rangefinder
reads along the camera axis with seeded noise, outliers and dropouts, quantised to centimetres
as the ``Am``/``Ac`` frames carry it.

After ``land`` the autopilot's land is taken as ideal: the horizontal setpoint goes to zero (the
lag lets the residual velocity die out) and the vehicle sinks at PX4's 0.7 m/s. The final error
is the centre of mass's offset from the pad's centre and the heading error at touchdown.

``benchmarks/tune_controller.py`` flies the paper's start distribution through :func:`fly`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from sitl.pose import Pose, rotation_from_euler, wrap_angle
from zynq.controller import ControlCommand, ControllerConfig, LandingController
from zynq.measurement import PadMeasurement

G_M_S2 = 9.81
LAND_SPEED_M_S = 0.7            # PX4 MPC_LAND_SPEED
FRAME_DT_S = 1.0 / 20.0         # DUT cycle in these tests (the firmware runs per frame)

Measure = Callable[[Pose], PadMeasurement | None]


@dataclass
class LagVehicle:
    """Body velocity and yaw rate follow the command with first-order lags; tilt follows accel."""

    north_m: float
    east_m: float
    altitude_m: float
    yaw_rad: float
    tau_xy_s: float = 0.5
    # Of a horizontal command, the share the vehicle makes: PX4 SIH makes about half of a
    # small correction (docs/fidelity.md, the corrections experiment), ArduCopter all of it.
    gain_xy: float = 1.0
    tau_z_s: float = 0.4
    tau_yaw_s: float = 0.3
    drift: "Drift | None" = None        # velocity the autopilot gets wrong
    v_ned: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    yaw_rate_rad_s: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0

    def pose(self) -> Pose:
        return Pose(self.north_m, self.east_m, -self.altitude_m, self.roll_rad, self.pitch_rad,
                    self.yaw_rad)

    def step(self, cmd: ControlCommand, dt: float) -> None:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        # Body setpoints are rotated by yaw only, as PX4 does in MAV_FRAME_BODY_NED.
        dn, de = self.drift.step(dt) if self.drift is not None else (0.0, 0.0)
        vx, vy = self.gain_xy * cmd.vx_m_s, self.gain_xy * cmd.vy_m_s
        want = np.array([c * vx - s * vy + dn, s * vx + c * vy + de, cmd.vz_m_s])
        gains = np.array([1 - math.exp(-dt / self.tau_xy_s)] * 2
                         + [1 - math.exp(-dt / self.tau_z_s)])
        v_old = self.v_ned.copy()
        self.v_ned = v_old + gains * (want - v_old)
        accel = (self.v_ned - v_old) / dt
        a_fwd, a_right = c * accel[0] + s * accel[1], -s * accel[0] + c * accel[1]
        self.pitch_rad, self.roll_rad = -math.atan2(a_fwd, G_M_S2), math.atan2(a_right, G_M_S2)
        self.yaw_rate_rad_s += (1 - math.exp(-dt / self.tau_yaw_s)) * (
            math.radians(cmd.yaw_rate_deg_s) - self.yaw_rate_rad_s)
        self.north_m += self.v_ned[0] * dt
        self.east_m += self.v_ned[1] * dt
        self.altitude_m = max(0.0, self.altitude_m - self.v_ned[2] * dt)
        self.yaw_rad = wrap_angle(self.yaw_rad + self.yaw_rate_rad_s * dt)


class Drift:
    """The autopilot's velocity error: a seeded Gauss-Markov process per axis, as the built-in
    vehicle's estimator drift (sigma 0.1 m/s, time constant 5 s by default)."""

    def __init__(self, rng: np.random.Generator, sigma_m_s: float = 0.1,
                 time_constant_s: float = 5.0) -> None:
        self._rng, self._sigma, self._tau = rng, sigma_m_s, time_constant_s
        self.value = rng.normal(0.0, sigma_m_s, 2)

    def step(self, dt: float) -> tuple[float, float]:
        a = math.exp(-dt / self._tau)
        self.value = a * self.value + self._sigma * math.sqrt(1 - a * a) * self._rng.normal(0, 1, 2)
        return float(self.value[0]), float(self.value[1])


@dataclass(frozen=True)
class Sensors:
    """Seeded noise on what the DUT gets."""

    pixel_sigma: float = 0.5
    heading_sigma_rad: float = math.radians(0.3)
    altitude_sigma_m: float = 0.02
    altitude_outlier_p: float = 0.02     # a reading of 0 m or 655.35 m
    altitude_dropout_p: float = 0.02     # no reading this cycle
    miss_p: float = 0.02                 # the detector misses the pad in a frame


def rangefinder_m(pose: Pose, mount_body_m: np.ndarray) -> float:
    """Distance along the camera axis (body down) from the mount to the ground plane."""
    r = rotation_from_euler(pose.roll_rad, pose.pitch_rad, pose.yaw_rad)
    mount_down = pose.down_m + (r @ mount_body_m)[2]
    return -mount_down / r[2, 2]


@dataclass(frozen=True)
class Flight:
    landed: bool
    time_s: float              # trigger to touchdown (land at 0.7 m/s from the handover)
    error_north_m: float
    error_east_m: float
    error_heading_rad: float
    handover_altitude_m: float
    handover_speed_m_s: float
    stage: str
    descent_start_s: float | None   # when the dwell ended (None: never)

    @property
    def error_m(self) -> float:
        return math.hypot(self.error_north_m, self.error_east_m)


def fly(start: Pose, measure: Measure, rng: np.random.Generator,
        config: ControllerConfig = ControllerConfig(), sensors: Sensors = Sensors(),
        drift_sigma_m_s: float = 0.0, tau_xy_s: float = 0.5, gain_xy: float = 1.0,
        t_max_s: float = 60.0,
        drift_after_land: bool = False,
        dt: float = FRAME_DT_S) -> Flight:
    """One landing from ``start`` (pad at the origin heading north)."""
    ctrl = LandingController(config)
    vehicle = LagVehicle(start.north_m, start.east_m, start.altitude_m, start.yaw_rad, tau_xy_s,
                         gain_xy,
                         drift=Drift(rng, drift_sigma_m_s) if drift_sigma_m_s > 0 else None)
    mount = np.array([config.camera_forward_m, 0.0, config.camera_down_m])
    pending = ControlCommand(0.0, 0.0, 0.0, 0.0, False)
    t = 0.0
    descent_start: float | None = None
    while t < t_max_s:
        pose = vehicle.pose()
        seen = measure(pose) if rng.random() >= sensors.miss_p else None
        if seen is not None:
            heading = seen.theta_rad + rng.normal(0, sensors.heading_sigma_rad)
            seen = PadMeasurement(seen.x_px + rng.normal(0, sensors.pixel_sigma),
                                  seen.y_px + rng.normal(0, sensors.pixel_sigma),
                                  wrap_angle(heading))
        altitude: float | None = round(
            rangefinder_m(pose, mount) + rng.normal(0, sensors.altitude_sigma_m), 2)
        u = rng.random()
        if u < sensors.altitude_outlier_p:
            altitude = float(rng.choice([0.0, 655.35]))
        elif u < sensors.altitude_outlier_p + sensors.altitude_dropout_p:
            altitude = None
        cmd = ctrl.update(seen, altitude, t)
        if descent_start is None and ctrl.stage != "align":
            descent_start = t
        vehicle.step(pending, dt)          # the previous reply is what flies now
        pending = cmd
        t += dt
        if cmd.land:
            return _touchdown(vehicle, t, dt, ctrl.stage, descent_start, drift_after_land)
    return Flight(False, t, vehicle.north_m, vehicle.east_m, wrap_angle(vehicle.yaw_rad),
                  vehicle.altitude_m, float(np.linalg.norm(vehicle.v_ned[:2])), ctrl.stage,
                  descent_start)


def _touchdown(vehicle: LagVehicle, t: float, dt: float, stage: str,
               descent_start: float | None, drift: bool) -> Flight:
    """The autopilot's land from the handover: zero horizontal setpoint, 0.7 m/s down; ideal
    (vertical) unless ``drift``, when it holds position on its drifting estimate as PX4 does."""
    handover_alt = vehicle.altitude_m
    handover_speed = float(np.linalg.norm(vehicle.v_ned[:2]))
    if not drift:
        vehicle.drift = None
    land = ControlCommand(0.0, 0.0, LAND_SPEED_M_S, 0.0, False)
    t_give_up = t + 30.0
    while vehicle.altitude_m > 0.0 and t < t_give_up:
        vehicle.step(land, dt)
        t += dt
    return Flight(True, t, vehicle.north_m, vehicle.east_m, wrap_angle(vehicle.yaw_rad),
                  handover_alt, handover_speed, stage, descent_start)


# -- the tests -----------------------------------------------------------------------------------

# (north m, east m, altitude m, yaw deg): corners and middle of the paper's start distribution
# (x within +/- alt/3, y within +/- alt/2, yaw anywhere).
STARTS = [
    (10.0 / 3, -5.0, 10.0, 180.0),
    (-5.0 / 3, 2.5, 5.0, 270.0),
    (0.0, 0.0, 7.5, 90.0),
    (2.0, 3.0, 6.0, 359.0),
    (-3.0, -4.5, 9.0, 45.0),
]


@pytest.fixture(scope="module")
def camera():
    from sitl.camera import Camera, CameraParams
    from sitl.world import World, WorldParams
    return Camera(CameraParams(), World(WorldParams(), seed=3))


def ground_truth(camera) -> Measure:
    """The camera's ground truth wherever the detector reports the pad: its centre in view (the
    full pad), or, lower down, its square fully in view (the square-only mode; the centre may
    then lie below the image)."""
    from sitl.camera import CameraPose, project_points
    world, params = camera.world, camera.params
    marker = world.params.marker
    half, ahead = marker.square_side_m / 2, marker.part_offset_m
    corner_n, corner_e = world.pad_to_world(np.array([ahead + half, ahead + half, ahead - half,
                                                      ahead - half]),
                                            np.array([-half, half, half, -half]))
    pad = world.pad_points_world_m()
    points = np.vstack([pad["centre"], pad["square"], pad["rectangle"],
                        np.column_stack([corner_n, corner_e, np.zeros(4)])])
    w, h = params.width_px, params.height_px
    cx, cy = params.center_px

    def measure(pose: Pose) -> PadMeasurement | None:
        seen = camera.ground_truth(pose)
        if seen is not None:
            return seen.to_measurement()
        uv, depth = project_points(params, CameraPose.of(params, pose), points)
        corners = uv[3:]
        margin = 3.0
        if (np.any(depth <= 0) or corners[:, 0].min() < margin or corners[:, 1].min() < margin
                or corners[:, 0].max() > w - 1 - margin or corners[:, 1].max() > h - 1 - margin):
            return None
        dx, dy = uv[1] - uv[2]
        return PadMeasurement(float(uv[0, 0] - cx), float(uv[0, 1] - cy),
                              wrap_angle(math.atan2(dx, -dy)))
    return measure


def detector(camera) -> Measure:
    """The rendered frame through the DUT's detector, with the sizes the companion would send."""
    from sitl.marker import expected_sizes_px
    from zynq.ps import MarkerDetector
    det = MarkerDetector()
    mount = camera.params.mount_body_m

    def measure(pose: Pose) -> PadMeasurement | None:
        ring_px, square_px = expected_sizes_px(rangefinder_m(pose, mount))
        return det.measure(camera.render_gray(pose), ring_px, square_px)
    return measure


@pytest.mark.parametrize("index", range(len(STARTS)))
def test_lands_on_the_pad_from_across_the_start_distribution(index, camera):
    start = Pose.from_cli(*STARTS[index])
    flight = fly(start, ground_truth(camera), np.random.default_rng(100 + index))
    assert flight.landed, flight
    assert flight.error_m < 0.05, flight
    assert abs(flight.error_heading_rad) < 0.035, flight
    assert flight.time_s < 30.0, flight
    # Handed over in the land zone, where the detector still sees the whole square (the harness
    # reports the centre of mass's altitude; the camera is 0.1 m lower).
    cfg = ControllerConfig()
    camera_h = flight.handover_altitude_m - cfg.camera_down_m
    assert 0.66 < camera_h <= cfg.land_altitude_m + cfg.land_zone_m, flight
    assert flight.handover_speed_m_s < 0.1, flight


def test_lands_with_a_vehicle_that_makes_half_of_each_command(camera):
    # PX4 SIH answers the small corrections of a landing with about half of each, late
    # (docs/fidelity.md): the loop gain is half, and the same controller must still land.
    flights = [fly(Pose.from_cli(*start), ground_truth(camera), np.random.default_rng(100 + i),
                   gain_xy=0.55, tau_xy_s=0.7) for i, start in enumerate(STARTS)]
    assert all(f.landed for f in flights), flights
    assert max(f.error_m for f in flights) < 0.08, flights
    assert max(f.time_s for f in flights) < 30.0, flights
    assert max(f.handover_speed_m_s for f in flights) < 0.1, flights


def test_lands_despite_the_autopilots_velocity_drift(camera):
    flights = [fly(Pose.from_cli(*start), ground_truth(camera), np.random.default_rng(200 + i),
                   drift_sigma_m_s=0.1) for i, start in enumerate(STARTS)]
    assert all(f.landed for f in flights), flights
    rmse = math.sqrt(np.mean([f.error_m ** 2 for f in flights]))
    assert rmse < 0.1, flights            # radial; drift keeps moving it during the dwell
    assert max(abs(f.error_heading_rad) for f in flights) < 0.035, flights
    assert max(f.time_s for f in flights) < 45.0, flights


@pytest.mark.slow
@pytest.mark.parametrize("index", [0, 1])
def test_lands_with_rendered_frames_and_the_real_detector(index, camera):
    start = Pose.from_cli(*STARTS[index])
    flight = fly(start, detector(camera), np.random.default_rng(300 + index),
                 sensors=Sensors(pixel_sigma=0.0, heading_sigma_rad=0.0, miss_p=0.0))
    assert flight.landed, flight
    assert flight.error_m < 0.05, flight
    assert abs(flight.error_heading_rad) < 0.035, flight
    assert flight.time_s < 30.0, flight
