"""The velocity-estimate error the client takes out of every setpoint (companion/fc/bias.py)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink
from vehicle_flight import fly_for

from companion.fc.bias import LIMIT_M_S, VelocityBiasObserver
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


def test_the_fidelity_recorder_can_leave_it_out(scripted) -> None:
    fc, peer = scripted(compensate_velocity_bias=False)
    assert _streamed_with_a_biased_autopilot(fc, peer) == pytest.approx((1.0, 0.0), abs=1e-6)
