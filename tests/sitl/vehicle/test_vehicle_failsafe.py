"""Conformance (c) and PX4's offboard rules: setpoints stop, the vehicle holds, then lands."""

from __future__ import annotations

from pymavlink import mavutil

from conftest import NAN, horizontal_speed

M = mavutil.mavlink


def _airborne_in_offboard(px4, forward: float = 3.0) -> None:
    v = px4.vehicle
    px4.run(4.0)
    assert px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    px4.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, v.params.home_alt_amsl_m + 5.0)
    px4.run_until(lambda: v.mode == "AUTO.LOITER", 10.0)
    px4.stream_velocity(0.3, forward, 0.0, 0.0, 0.0)
    px4.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)
    px4.stream_velocity(3.0, forward, 0.0, 0.0, 0.0)
    # PX4 SIH reaches about 75 % of a velocity step within 4 s (its drag; docs/fidelity.md)
    assert v.mode == "OFFBOARD" and horizontal_speed(v) > 0.6 * forward


def test_setpoints_stop_vehicle_brakes_holds_then_lands_and_disarms(px4):
    v = px4.vehicle
    par = v.params
    _airborne_in_offboard(px4)
    t_last = v.time_s
    px4.run(par.offboard_loss_timeout_s - 0.1)
    assert v.mode == "OFFBOARD" and horizontal_speed(v) > 1.8  # still flying the last setpoint
    px4.run(0.2 + par.offboard_loss_action_delay_s - 0.2)
    assert horizontal_speed(v) < 2.0  # loss detected: braking
    t_posctl = px4.run_until(lambda: v.mode == "POSCTL", 1.0)
    assert abs(t_posctl - t_last - (par.offboard_loss_timeout_s
                                    + par.offboard_loss_action_delay_s)) < 0.1
    px4.run(2.0)
    north_held = v.pose.north_m
    px4.run(2.0)
    assert abs(v.pose.north_m - north_held) < 1.0 and horizontal_speed(v) < 0.5  # no fly-away
    assert v.pose.altitude_m > 4.5
    t_land = px4.run_until(lambda: v.mode == "AUTO.LAND", par.offboard_loss_land_after_s)
    assert abs(t_land - t_posctl - par.offboard_loss_land_after_s) < 0.1
    px4.run_until(lambda: not v.armed, 15.0)
    assert v.pose.altitude_m < 0.01 and v.touchdown_speed_mps < 1.0


def test_a_returning_stream_within_the_loss_timeout_resumes_tracking(px4):
    v = px4.vehicle
    _airborne_in_offboard(px4, forward=2.0)
    px4.run(v.params.offboard_loss_timeout_s + 0.3)  # lost: braking, still OFFBOARD
    assert v.mode == "OFFBOARD"
    px4.stream_velocity(2.0, 2.0, 0.0, 0.0, 0.0)
    # braking on would have stopped it within these 2 s (PX4 SIH's stop: 37 % in about 1 s)
    assert v.mode == "OFFBOARD" and horizontal_speed(v) > 1.2


def test_offboard_without_stream_is_acked_but_not_entered_when_airborne(px4):
    v = px4.vehicle
    px4.run(4.0)
    px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    px4.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)  # NaN: MIS_TAKEOFF_ALT
    px4.run_until(lambda: v.mode == "AUTO.LOITER", 10.0)
    assert abs(v.pose.altitude_m - v.params.takeoff_altitude_m) < 0.2
    assert px4.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6) \
        == M.MAV_RESULT_ACCEPTED
    px4.run(1.0)
    assert v.mode == "AUTO.LOITER"  # DESIGN: the ACK does not prove the switch


def test_offboard_selected_disarmed_then_arm_is_temporarily_rejected(px4):
    v = px4.vehicle
    px4.run(4.5)
    assert px4.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6) \
        == M.MAV_RESULT_ACCEPTED
    assert v.mode == "OFFBOARD"
    assert px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_TEMPORARILY_REJECTED
    px4.stream_velocity(0.3, 0.0, 0.0, -1.0, 0.0)  # with a stream it arms and climbs
    assert px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    px4.stream_velocity(2.0, 0.0, 0.0, -1.0, 0.0)
    assert v.pose.altitude_m > 1.0


def test_disarm_in_air_is_refused_unless_forced(px4):
    v = px4.vehicle
    _airborne_in_offboard(px4, forward=0.0)
    assert px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert v.armed
    assert px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == M.MAV_RESULT_ACCEPTED
    assert not v.armed


def test_armed_but_never_taking_off_disarms_after_com_disarm_prflt(px4):
    v = px4.vehicle
    px4.run(4.0)
    px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    armed_at = v.time_s
    px4.run_until(lambda: not v.armed, 15.0)
    assert abs(v.time_s - armed_at - v.params.disarm_preflight_s) < 0.2
    assert v.pose.altitude_m == 0.0


def test_ardupilot_guided_velocity_coasts_guid_timeout_then_stops(ardupilot):
    ap, v = ardupilot, ardupilot.vehicle
    ap.run(6.0)
    ap.command(M.MAV_CMD_DO_SET_MODE, 1, 4)
    ap.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ap.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 4.0)
    ap.run_until(lambda: v.pose.altitude_m > 3.9, 10.0)
    ap.stream_velocity(3.0, 2.0, 0.0, 0.0, 0.0, frame=M.MAV_FRAME_BODY_OFFSET_NED, rate_hz=5)
    ap.run(v.params.ardupilot_guided_timeout_s - 0.3)
    assert horizontal_speed(v) > 1.5  # coasting on the last velocity, as ArduCopter does
    ap.run(2.5)
    assert horizontal_speed(v) < 0.5 and v.mode == "GUIDED" and v.armed
