"""Every way a trial can end, produced end to end through the session on the built-in vehicle:
each leaves the vehicle landed and disarmed, with the reason in the result."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from companion.campaign.starts import StartPose
from companion.result import CRASH, GEOFENCE, OFF_PAD, PAD_LOST, TIMEOUT
from companion.rig import RigConfig
from companion.safety import SafetyConfig
from companion.session import SessionConfig, fly_trial
from sitl.vehicle.commander import Result

pytestmark = pytest.mark.slow

START = StartPose(1.5, -1.0, 6.0, 40.0)


def fly(start: StartPose = START, **session):
    rigs = []
    result = fly_trial(RigConfig(), start, seed=8, session=SessionConfig(**session),
                       on_rig=rigs.append)
    return result, rigs[0].vehicle


def assert_ended_safely(result, vehicle, reason: str) -> None:
    assert result.outcome == "failure" and result.reason == reason, result.reason
    assert vehicle.landed and not vehicle.armed
    assert result.ended_on_ground is True
    assert result.end_distance_m is not None and math.isfinite(result.end_distance_m)


def test_geofence_breach_holds_and_lands():
    result, vehicle = fly(safety=SafetyConfig(geofence_radius_m=1.0))   # the start is 1.8 m out
    assert_ended_safely(result, vehicle, GEOFENCE)
    assert result.end_distance_m < 2.5        # landed where it was, not flown anywhere


def test_overall_timeout_holds_and_lands():
    result, vehicle = fly(safety=SafetyConfig(timeout_s=4.0))
    assert_ended_safely(result, vehicle, TIMEOUT)
    assert 4.0 <= result.sim_s


def test_pad_never_seen_ends_as_pad_lost():
    # 9 m east of the pad at 5 m, facing north: the pad is far outside the view
    result, vehicle = fly(StartPose(0.0, 9.0, 5.0, 0.0), pad_lost_s=1.0)
    assert_ended_safely(result, vehicle, PAD_LOST)


def test_touchdown_too_fast_is_a_crash():
    result, vehicle = fly(crash_speed_m_s=0.1)   # the landing's own 0.7 m/s is too fast now
    assert result.outcome == "failure" and result.reason == CRASH
    assert vehicle.landed and not vehicle.armed and result.ended_on_ground is True
    assert result.error_x_m is not None           # where it came down is still measured


def _after_the_handover(rig, act) -> None:
    """Call ``act`` once, at the first blind command after the DUT said `l:` (it stopped
    running after it had run)."""
    send = rig.fc.send_velocity_body
    state = {"ran": False, "done": False}

    def send_and_act(forward_m_s, right_m_s, down_m_s, yaw_rate_rad_s=0.0):
        state["ran"] = state["ran"] or rig.dut.running
        if state["ran"] and not rig.dut.running and not state["done"]:
            state["done"] = True
            act()
        return send(forward_m_s, right_m_s, down_m_s, yaw_rate_rad_s)

    rig.fc.send_velocity_body = send_and_act


def test_a_touchdown_outside_the_ring_is_off_the_pad_not_a_success():
    """A squall in the blind last metre (after `l:`) blows the vehicle off the pad: it lands and
    disarms, but a landing beside the pad is not a landing on it."""
    rigs = []

    def squall_after_handover(rig) -> None:
        rigs.append(rig)
        _after_the_handover(rig, lambda: setattr(rig.vehicle, "params", replace(
            rig.vehicle.params, wind_ned_mps=(0.0, 10.0, 0.0))))

    result = fly_trial(RigConfig(), START, seed=8, session=SessionConfig(),
                       on_rig=squall_after_handover)
    assert_ended_safely(result, rigs[0].vehicle, OFF_PAD)
    assert result.handover_error is not None and abs(result.handover_error[1]) < 0.1
    assert math.hypot(result.error_x_m, result.error_y_m) > 0.86  # the ring's outer radius


def _blown_in_the_last_metre(session: SessionConfig):
    """A steady 4 m/s crosswind from the hand-over on: (result, how far it moved after `l:`)."""
    def crosswind_after_handover(rig) -> None:
        _after_the_handover(rig, lambda: setattr(rig.vehicle, "params", replace(
            rig.vehicle.params, wind_ned_mps=(0.0, 4.0, 0.0))))

    result = fly_trial(RigConfig(), START, seed=8, session=session,
                       on_rig=crosswind_after_handover)
    assert result.outcome == "success" and result.handover_error is not None
    return result, math.hypot(result.error_x_m - result.handover_error[0],
                              result.error_y_m - result.handover_error[1])


def test_the_last_metre_steers_back_to_where_the_hand_over_was():
    """Blind below H_L, the companion still holds the hand-over's place by the camera's
    ground flow: a crosswind that sets in there carries the vehicle off less far (the PX4
    personality's velocity loop makes 63 % of a command in 0.9 s, so within the last metre's
    second it can take back only part of the push)."""
    held, held_m = _blown_in_the_last_metre(SessionConfig())
    drifted, drifted_m = _blown_in_the_last_metre(SessionConfig(blind_hold_gain=0.0,
                                                                   blind_hold_damping=0.0))
    assert held.handover_error == drifted.handover_error  # the same landing until `l:`
    assert drifted_m > 0.3 and held_m < 0.8 * drifted_m


def test_refused_hold_falls_back_to_the_fail_safe_which_lands():
    """The autopilot refuses the abort's hold: the fail-safe's land brings it down."""
    rigs = []

    def refusing_hold(rig) -> None:
        rigs.append(rig)
        set_mode = rig.vehicle.commander.set_mode

        def refuse(now_s, name):
            # once the landing runs (before it, fly_to's own hold is needed to get there)
            if name == "AUTO.LOITER" and rig.dut.running:
                return Result.DENIED
            return set_mode(now_s, name)

        rig.vehicle.commander.set_mode = refuse

    result = fly_trial(RigConfig(), START, seed=8,
                       session=SessionConfig(safety=SafetyConfig(timeout_s=4.0)),
                       on_rig=refusing_hold)
    vehicle = rigs[0].vehicle
    assert result.reason == TIMEOUT and result.ended_on_ground is True
    assert vehicle.landed and not vehicle.armed
