"""The velocity-estimate error the client takes out of every setpoint (companion/fc/bias.py)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from vehicle_flight import fly_for

from companion.fc.bias import (GROUND_HOLD_S, LIMIT_M_S, GroundVelocity,
                               VelocityBiasObserver)
from companion.fc.telemetry import Telemetry
from sitl.pose import Pose


def _telemetry(t: float, position: tuple[float, float, float],
               velocity: tuple[float, float, float], yaw: float = 0.0) -> Telemetry:
    return Telemetry(pose=Pose(*position, yaw_rad=yaw), position_time_s=t, attitude_time_s=t,
                     velocity_ned_m_s=velocity)


def _observe(observer: VelocityBiasObserver, true_velocity, error, seconds: float,
             dt: float = 1 / 30) -> None:
    """An estimator whose position follows the truth and whose velocity is off by ``error``."""
    for i in range(round(seconds / dt)):
        t = i * dt
        position = tuple(v * t for v in true_velocity)
        observer.update(_telemetry(t, position, tuple(v + e for v, e in zip(true_velocity, error))))


def test_a_velocity_estimate_off_from_the_position_is_found() -> None:
    observer = VelocityBiasObserver()
    _observe(observer, (0.5, -0.2, 0.1), (0.3, -0.2, 0.15), seconds=3.0)
    assert observer.bias_ned == pytest.approx((0.3, -0.2, 0.15), abs=0.01)


def test_a_consistent_estimate_reads_no_error() -> None:
    observer = VelocityBiasObserver()
    _observe(observer, (1.0, 0.5, -0.3), (0.0, 0.0, 0.0), seconds=3.0)
    assert observer.bias_ned == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def test_the_correction_is_bounded_and_turned_into_the_body_frame() -> None:
    observer = VelocityBiasObserver()
    _observe(observer, (0.0, 0.0, 0.0), (2.0, 0.0, 0.0), seconds=5.0)  # a GNSS jump, say
    assert observer.bias_ned[0] == pytest.approx(LIMIT_M_S)
    forward, right, down = observer.body(math.pi / 2)  # facing east: north is to the left
    assert (forward, right, down) == pytest.approx((0.0, -LIMIT_M_S, 0.0), abs=1e-9)


def test_a_gap_in_the_positions_is_not_read_as_a_velocity() -> None:
    observer = VelocityBiasObserver()
    observer.update(_telemetry(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    observer.update(_telemetry(2.0, (3.0, 0.0, 0.0), (0.0, 0.0, 0.0)))  # 2 s later, 3 m on
    assert observer.bias_ned == (0.0, 0.0, 0.0)


def _hover_on(observer: VelocityBiasObserver, position_rate, velocity_estimate,
              seconds: float = 5.0, dt: float = 1 / 30) -> None:
    """Truly still, the camera measuring no motion every 0.2 s, on an estimate whose position
    moves at ``position_rate`` and whose velocity reads ``velocity_estimate`` (NED)."""
    last_camera = 0.0
    for i in range(round(seconds / dt)):
        t = i * dt
        observer.update(_telemetry(t, tuple(v * t for v in position_rate), velocity_estimate))
        if t - last_camera >= 0.2:
            observer.update_ground_velocity(GroundVelocity(last_camera, t, 0.0, 0.0))
            last_camera = t


def test_an_autopilot_flying_on_its_position_is_not_corrected_for_its_velocity_s_offset() -> None:
    # ArduCopter SITL's velocity estimate is off its own position's rate (companion/fc/bias.py):
    # the vehicle follows its position estimate, which here is right, so nothing is added;
    # PX4, which flies its velocity estimate, gets the offset added.
    offset = (-0.016, 0.014, 0.01)
    for flown_on_position, correction in ((False, offset), (True, (0.0, 0.0, 0.0))):
        observer = VelocityBiasObserver()
        observer.flown_on_position = flown_on_position
        _hover_on(observer, (0.0, 0.0, 0.0), offset)
        assert observer.bias_ned == pytest.approx(offset, abs=0.003)  # the estimate's error
        assert observer.correction_ned() == pytest.approx(correction, abs=0.003)
        forward, right, _ = observer.body(math.pi / 2)  # facing east
        assert (forward, right) == pytest.approx((correction[1], -correction[0]), abs=0.003)


def test_an_autopilot_flying_on_its_position_is_corrected_for_that_position_s_drift() -> None:
    # position and velocity estimates agree, on 0.05 m/s north the camera does not see: the
    # vehicle flies that drift either way, so either way it is taken out
    for flown_on_position in (False, True):
        observer = VelocityBiasObserver()
        observer.flown_on_position = flown_on_position
        _hover_on(observer, (0.05, 0.0, 0.0), (0.05, 0.0, 0.0))
        assert observer.correction_ned()[:2] == pytest.approx((0.05, 0.0), abs=0.003)


def _hover_with_a_wandering_position(observer: VelocityBiasObserver, error, seconds: float,
                                     camera: bool, t0: float = 0.0, dt: float = 1 / 30
                                     ) -> list[tuple[float, float]]:
    """Hovering (truly still) on an estimate whose velocity is off by ``error`` (north, east)
    and whose position wanders 0.15 m at 0.5 rad/s, as PX4 SIH's at H_L; with ``camera``, a
    ground velocity (the truth: zero) every 0.2 s. Returns the observer's (north, east) error."""
    errors, last_camera = [], t0
    for i in range(round(seconds / dt)):
        t = t0 + i * dt
        wander = 0.15 * math.sin(0.5 * t)
        observer.update(_telemetry(t, (wander, -wander, 0.0), (error[0], error[1], 0.0)))
        if camera and t - last_camera >= 0.2:
            observer.update_ground_velocity(GroundVelocity(last_camera, t, 0.0, 0.0))
            last_camera = t
        errors.append((observer.bias_ned[0] - error[0], observer.bias_ned[1] - error[1]))
    return errors


def test_the_camera_s_ground_velocity_takes_over_from_a_wandering_position() -> None:
    def worst(camera: bool) -> float:
        settled = _hover_with_a_wandering_position(VelocityBiasObserver(), (0.3, -0.2), 20.0,
                                                   camera)[90:]
        return max(max(abs(n), abs(e)) for n, e in settled)

    # the position's wander reads as 0.075 m/s of velocity error; the camera sees none
    assert worst(camera=False) > 0.06
    assert worst(camera=True) < 0.01


def test_the_camera_s_measurements_follow_a_swing_of_the_error_within_half_a_second() -> None:
    """PX4 SIH's velocity error swings by up to 0.8 m/s in two seconds: what the observer lags
    behind it, the vehicle drifts by (the autopilot adds its own 0.4-0.55 s)."""
    observer = VelocityBiasObserver()
    _hover_with_a_wandering_position(observer, (0.0, 0.0), 3.0, camera=True)
    errors = _hover_with_a_wandering_position(observer, (0.4, -0.4), 0.45, camera=True, t0=3.0)
    north, east = errors[-1]  # observer minus the new error, after two measurements
    assert abs(north) < 0.06 and abs(east) < 0.06


def test_measurements_that_share_frames_count_only_what_is_new() -> None:
    """The camera answers every frame over the last 0.2 s: five answers in 0.2 s carry about
    what one does, not five times it (nor the same answer twice)."""
    def followed(every_s: float) -> float:
        observer = VelocityBiasObserver()
        for i in range(12):  # 0.4 s of estimates 0.4 m/s off a vehicle truly still
            observer.update(_telemetry(i / 30, (0.0, 0.0, -5.0), (0.4, 0.0, 0.0)))
        t = 0.2
        while t <= 0.4 + 1e-9:
            observer.update_ground_velocity(GroundVelocity(t - 0.2, t, 0.0, 0.0))
            observer.update_ground_velocity(GroundVelocity(t - 0.2, t, 0.0, 0.0))  # repeated
            t += every_s
        return observer.bias_ned[0] / 0.4

    once, overlapping = followed(0.2), followed(0.04)
    assert 0.6 < once < 0.9 and 0.7 < overlapping < 0.95  # fast gain: about 0.1 s
    assert abs(overlapping - once) < 0.2


def test_a_consistent_estimate_passes_on_little_of_the_camera_s_noise() -> None:
    """ArduCopter's estimate is consistent: following each noisy measurement closely would only
    make a vehicle that answers all of a correction jiggle."""
    rng = np.random.default_rng(3)
    observer, read = VelocityBiasObserver(), []
    for i in range(600):  # 120 s, a measurement every 0.2 s off by 0.04 m/s rms per axis
        t = 0.2 * i
        for k in range(6):
            observer.update(_telemetry(t + k / 30, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0)))
        observer.update_ground_velocity(GroundVelocity(t - 0.2, t, *rng.normal(0.0, 0.04, 2)))
        read.append(observer.bias_ned[:2])
    rms = float(np.sqrt(np.mean(np.square(read[50:]))))
    assert rms < 0.021  # 0.028 if each measurement counted for two thirds


def test_a_camera_measurement_holds_for_a_while_then_the_position_takes_over_again() -> None:
    observer = VelocityBiasObserver()
    _hover_with_a_wandering_position(observer, (0.3, -0.2), 5.0, camera=True)
    held = observer.bias_ned
    # the camera stops (the blind last metre): its estimate stands, unmoved by the wander ...
    _hover_with_a_wandering_position(observer, (0.3, -0.2), GROUND_HOLD_S - 0.5, camera=False,
                                     t0=5.0)
    assert observer.bias_ned[:2] == held[:2]
    # ... and after GROUND_HOLD_S the position's reading moves it again
    errors = _hover_with_a_wandering_position(observer, (0.3, -0.2), 3.0, camera=False,
                                              t0=5.0 + GROUND_HOLD_S)
    assert observer.bias_ned[:2] != held[:2] and max(abs(n) for n, _ in errors) > 0.01


def _streamed_with_a_biased_autopilot(fc, peer) -> tuple[float, float]:
    """The autopilot reports 0.3 m/s east while its position stands still (its velocity is
    off); what north/east velocity does the client stream for 1 m/s forward, facing north?"""
    for i in range(60):
        peer.mav.local_position_ned_send(i * 33, 1.0, 2.0, -5.0, 0.0, 0.3, 0.0)
        peer.mav.attitude_send(i * 33, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        fly_for(fc, 1 / 30)
    fc.start_offboard()
    fc.send_velocity_body(1.0, 0.0, 0.0, 0.0)
    fly_for(fc, 0.1)
    sent = [m for _, m in peer.messages("SET_POSITION_TARGET_LOCAL_NED")][-1]
    return sent.vx, sent.vy


def test_the_client_adds_it_to_what_it_streams(scripted) -> None:
    assert _streamed_with_a_biased_autopilot(*scripted()) == pytest.approx((1.0, 0.3), abs=0.02)


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_ardupilot_which_flies_on_its_position_gets_nothing_added(scripted, backend) -> None:
    fc, peer = scripted(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode=4,
                        backend=backend)
    assert _streamed_with_a_biased_autopilot(fc, peer) == pytest.approx((1.0, 0.0), abs=0.02)


def test_the_fidelity_recorder_can_leave_it_out(scripted) -> None:
    fc, peer = scripted(compensate_velocity_bias=False)
    assert _streamed_with_a_biased_autopilot(fc, peer) == pytest.approx((1.0, 0.0), abs=1e-6)


def _share_a_ground_velocity(fc, peer) -> list:
    """Facing east at 2 m, the camera measures 0.2 m/s north and 0.1 m/s east over 0.2 s."""
    for i in range(30):
        peer.mav.local_position_ned_send(i * 33, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0)
        peer.mav.attitude_send(i * 33, 0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0)  # pymavlink's
        peer.mav.attitude_quaternion_send(i * 33, math.cos(math.pi / 4), 0.0, 0.0,
                                          math.sin(math.pi / 4), 0.0, 0.0, 0.0)  # MAVSDK's
        fly_for(fc, 1 / 30)
    fc.observe_ground_velocity(GroundVelocity(0.8, 1.0, 0.2, 0.1, height_m=2.0, quality=0.9))
    for _ in range(20):  # MAVSDK sends from its own thread: give it wall time too
        fly_for(fc, 0.1)
        time.sleep(0.01)
    return [m for _, m in peer.messages("OPTICAL_FLOW_RAD") if m.quality > 0]


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_px4_is_told_the_camera_s_ground_velocity_as_optical_flow(scripted, backend) -> None:
    fc, peer = scripted(backend=backend)
    # before arming, the sensor announces itself (PX4 takes new sensors only while disarmed)
    fly_for(fc, 1.5)
    assert [m.quality for _, m in peer.messages("OPTICAL_FLOW_RAD")][:1] == [0]
    flow, = _share_a_ground_velocity(fc, peer)
    # facing east: 0.1 m/s forward, 0.2 m/s to the left; PX4 reads forward = h * flow_y / dt
    # and right = -h * flow_x / dt
    assert flow.integration_time_us == 200_000 and flow.quality == round(0.9 * 255)
    assert flow.time_usec == 1_000_000  # when the camera's span ended
    assert flow.integrated_y == pytest.approx(0.1 * 0.2 / 2.0, abs=1e-6)
    assert flow.integrated_x == pytest.approx(0.2 * 0.2 / 2.0, abs=1e-6)
    assert (flow.integrated_xgyro, flow.integrated_ygyro, flow.integrated_zgyro) == (0, 0, 0)


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_once_armed_the_sensor_is_no_longer_announced(scripted, backend) -> None:
    fc, peer = scripted(backend=backend)
    peer.armed = True
    peer.send_heartbeat()
    fly_for(fc, 1.0)  # the armed HEARTBEAT has been read by now
    t0 = peer.t
    fly_for(fc, 2.5)
    assert [t for t, _ in peer.messages("OPTICAL_FLOW_RAD") if t > t0] == []


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_ardupilot_is_not_told_it(scripted, backend) -> None:
    fc, peer = scripted(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode=5,
                        backend=backend)
    assert _share_a_ground_velocity(fc, peer) == []
    assert peer.messages("OPTICAL_FLOW_RAD") == []


def _drift_holding_still_with_the_camera(fc, vehicle) -> float:
    """Told to hold still in GUIDED for 10 s, the camera measuring the true motion every 0.2 s
    (as companion/ground_flow.py does): how far the built-in ArduCopter truly moved."""
    fc.connect(timeout_s=10)
    fc.wait_ready(timeout_s=90)
    fc.arm()
    fc.takeoff(3.0)
    fc.start_offboard()
    fly_for(fc, 2.0, (0.0, 0.0, 0.0, 0.0))
    start = vehicle.pose.position_ned[:2].copy()
    then, before = fc.clock.now(), start.copy()
    for _ in range(50):
        fly_for(fc, 0.2, (0.0, 0.0, 0.0, 0.0))
        now, here = fc.clock.now(), vehicle.pose.position_ned[:2].copy()
        north, east = (here - before) / (now - then)
        fc.observe_ground_velocity(GroundVelocity(then, now, north, east, height_m=3.0))
        then, before = now, here
    return float(np.linalg.norm(vehicle.pose.position_ned[:2] - start))


def test_the_built_in_ardupilot_holds_still_with_its_velocity_estimate_s_offset(make_pair) -> None:
    # its velocity estimate carries real ArduCopter's offset (sitl/vehicle/params.py): adding
    # it to the setpoints moved the vehicle 0.18 m in these 10 s (0.03 m without)
    assert _drift_holding_still_with_the_camera(*make_pair("ardupilot")) < 0.08
