"""Conformance (a): a raw pymavlink client flies both personalities, vehicle in lockstep."""

from __future__ import annotations

import math

from pymavlink import mavutil

from conftest import NAN, horizontal_speed

M = mavutil.mavlink
PX4_MAIN = {3: "POSCTL", 4: "AUTO", 6: "OFFBOARD"}


def px4_mode(hb) -> tuple[int, int]:
    return (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF


def test_px4_boot_telemetry_rates_and_sim_time_stamps(px4):
    got = px4.run(2.0)
    counts: dict[str, int] = {}
    for m in got:
        if m.get_srcComponent() == 1:  # the autopilot; PX4's gimbal component beats too
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    gimbal = [m for m in got if m.get_srcComponent() == M.MAV_COMP_ID_GIMBAL]
    assert gimbal and all(m.get_type() == "HEARTBEAT" and m.autopilot == M.MAV_AUTOPILOT_INVALID
                          for m in gimbal)
    # DESIGN's PX4 rates over 2 s (+-1 for the window edges).
    for name, hz in {"ATTITUDE": 100, "ATTITUDE_QUATERNION": 50, "GLOBAL_POSITION_INT": 50,
                     "LOCAL_POSITION_NED": 30, "DISTANCE_SENSOR": 10, "ALTITUDE": 10,
                     "SYS_STATUS": 5, "EXTENDED_SYS_STATE": 5, "HEARTBEAT": 1}.items():
        assert abs(counts.get(name, 0) - 2 * hz) <= 2, (name, counts.get(name))
    hb = [m for m in got if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1][-1]
    assert hb.autopilot == M.MAV_AUTOPILOT_PX4 and hb.type == M.MAV_TYPE_QUADROTOR
    assert px4_mode(hb) == (3, 0)  # POSCTL
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    att = [m for m in got if m.get_type() == "ATTITUDE"][-1]
    assert abs(att.time_boot_ms / 1000.0 - px4.vehicle.time_s) < 0.02  # simulated, not wall
    assert got[0].get_msgbuf()[0] == 0xFD  # MAVLink 2
    ds = [m for m in got if m.get_type() == "DISTANCE_SENSOR"][-1]
    assert ds.orientation == 25 and ds.current_distance == 0  # PX4 reads 0 before takeoff


def test_px4_arm_takeoff_offboard_body_velocity_yaw_rate_land_disarm(px4):
    v = px4.vehicle
    assert px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_TEMPORARILY_REJECTED
    px4.run(4.0)  # PX4 SITL is ready to arm about 4 s after boot
    assert px4.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, NAN) == M.MAV_RESULT_DENIED
    assert px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert px4.heartbeat().base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    # param7 is AMSL on PX4: home 488 m + 4 m.
    amsl = v.params.home_alt_amsl_m + 4.0
    assert px4.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, amsl) == M.MAV_RESULT_ACCEPTED
    assert px4_mode(px4.heartbeat()) == (4, 2)  # AUTO.TAKEOFF
    px4.run_until(lambda: v.mode == "AUTO.LOITER", 10.0)
    assert abs(v.pose.altitude_m - 4.0) < 0.2
    assert px4_mode(px4.heartbeat()) == (4, 3)

    # Offboard: stream first (PX4 needs > 2 Hz before the switch), then switch.
    px4.stream_velocity(0.5, 0.0, 0.0, 0.0, 0.0)
    px4.send_body_velocity(0.0, 0.0, 0.0, 0.0)
    assert px4.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6) \
        == M.MAV_RESULT_ACCEPTED
    assert px4_mode(px4.heartbeat()) == (6, 0)
    yaw0 = v.pose.yaw_rad
    px4.stream_velocity(4.0, 2.0, 0.0, 0.0, math.radians(30))
    # Yaw rate 30 deg/s for ~4 s: about 120 deg turned (clockwise = positive).
    turned = math.degrees((v.pose.yaw_rad - yaw0) % (2 * math.pi))
    assert 95 < turned < 130
    # Body-frame velocity is rotated by the current yaw: the ground track follows the heading,
    # behind it by what turns during PX4 SIH's velocity lag (about 0.9 s at 30 deg/s).
    vn, ve, vd = v.velocity_ned
    track = math.atan2(ve, vn)
    assert abs(math.remainder(track - v.pose.yaw_rad, 2 * math.pi)) < math.radians(35)
    assert 1.2 < horizontal_speed(v) < 2.5 and abs(vd) < 0.3
    lpn = [m for m in px4.received if m.get_type() == "LOCAL_POSITION_NED"][-1]
    assert math.hypot(lpn.vx, lpn.vy) > 1.2

    assert px4.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    assert px4_mode(px4.heartbeat()) == (4, 6)  # AUTO.LAND
    t_land = px4.run_until(lambda: v.landed, 15.0)
    assert not v.armed or px4.run_until(lambda: not v.armed, 3.0) - t_land <= 2.1
    hb = px4.heartbeat()
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert px4_mode(hb) == (6, 0)  # PX4 shows the last selected mode again after disarming
    ess = [m for m in px4.received if m.get_type() == "EXTENDED_SYS_STATE"][-1]
    assert ess.landed_state == M.MAV_LANDED_STATE_ON_GROUND
    ds = [m for m in px4.received if m.get_type() == "DISTANCE_SENSOR"][-1]
    assert ds.current_distance >= 65524  # PX4's wrapped reading after touchdown
    # ... and the gimbal-manager commands PX4 sends to component 0 at touchdown.
    gimbal = [(m.command, m.target_component) for m in px4.received
              if m.get_type() == "COMMAND_LONG"]
    assert gimbal == [(M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0),
                      (M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0)]


def test_px4_land_descends_at_mpc_land_speed(px4):
    v = px4.vehicle
    px4.run(4.0)
    px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    px4.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, v.params.home_alt_amsl_m + 4.0)
    px4.run_until(lambda: v.mode == "AUTO.LOITER", 10.0)
    got = px4.run(1.0)
    # The downward rangefinder (mounted 0.1 m below the centre of mass) sees the ground.
    readings = [m for m in got if m.get_type() == "DISTANCE_SENSOR"]
    assert len(readings) == 10 and readings[-1].max_distance == 10000
    expected_cm = (v.pose.altitude_m - v.rangefinder_params.mount_down_m) * 100
    valid = [m.current_distance for m in readings if m.current_distance < 65000]
    assert len(valid) >= 8 and all(abs(d - expected_cm) < 20 for d in valid)
    px4.command(M.MAV_CMD_NAV_LAND)
    px4.run(1.5)
    speeds = []
    for _ in range(10):
        px4.run(0.1)
        speeds.append(v.velocity_ned[2])
    # Above MPC_LAND_ALT3 at about MPC_LAND_SPEED: 0.57-0.68 m/s on PX4 SIH (docs/fidelity.md)
    assert abs(sum(speeds) / len(speeds) - v.params.land_speed_mps) < 0.15
    px4.run_until(lambda: 0.2 < v.pose.altitude_m < 0.8, 10.0)
    # Below it, with a rangefinder, at the crawl speed MPC_LAND_CRWL
    assert abs(v.velocity_ned[2] - v.params.land_crawl_speed_mps) < 0.1


def test_px4_command_int_takeoff_and_request_message(px4):
    v = px4.vehicle
    px4.run(4.0)
    assert px4.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, use_int=True) == M.MAV_RESULT_ACCEPTED
    assert px4.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0,
                       v.params.home_alt_amsl_m + 3.0, use_int=True) == M.MAV_RESULT_ACCEPTED
    px4.run_until(lambda: v.mode == "AUTO.LOITER", 10.0)
    assert abs(v.pose.altitude_m - 3.0) < 0.2
    before = len(px4.received)
    assert px4.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) \
        == M.MAV_RESULT_ACCEPTED
    versions = [m for m in px4.received[before:] if m.get_type() == "AUTOPILOT_VERSION"]
    assert versions and versions[0].capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert versions[0].flight_sw_version >> 24 == 1  # PX4 v1.x
    assert px4.command(M.MAV_CMD_REQUEST_MESSAGE, 12345) == M.MAV_RESULT_UNSUPPORTED
    assert px4.command(M.MAV_CMD_DO_SET_SERVO, 1, 1500) == M.MAV_RESULT_UNSUPPORTED


def test_set_message_interval_changes_a_stream_in_simulated_time(px4):
    def count(name: str, seconds: float) -> int:
        return sum(1 for m in px4.run(seconds) if m.get_type() == name)

    assert px4.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       200_000) == M.MAV_RESULT_ACCEPTED
    assert abs(count("LOCAL_POSITION_NED", 2.0) - 10) <= 1
    assert px4.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1) \
        == M.MAV_RESULT_ACCEPTED
    assert count("ATTITUDE", 1.0) == 0
    assert px4.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0) \
        == M.MAV_RESULT_ACCEPTED  # 0 = back to the default (100 Hz)
    assert abs(count("ATTITUDE", 1.0) - 100) <= 2
    px4.mav.mav.command_long_send(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                  M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 0, 0, 0, 0, 0, 0)
    replies = [m for m in px4.run(0.05) if m.get_type() == "MESSAGE_INTERVAL"]
    assert replies and replies[0].interval_us == 200_000
    # An absurd interval (found by the fuzz test) is kept, and reported as the int32 maximum.
    assert px4.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ALTITUDE, 3e38) \
        == M.MAV_RESULT_ACCEPTED
    assert px4.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ALTITUDE) \
        == M.MAV_RESULT_ACCEPTED
    replies = [m for m in px4.received[-20:] if m.get_type() == "MESSAGE_INTERVAL"]
    assert replies[-1].interval_us == 2**31 - 1


def test_malformed_unknown_and_foreign_traffic_is_counted_not_fatal(px4):
    v = px4.vehicle
    sock = px4.mav.port
    peer = v.mavlink_local_address
    sock.sendto(b"\xfd\x09garbage-not-mavlink" * 3, peer)
    sock.sendto(bytes(range(256)), peer)
    # A well-framed MAVLink 2 packet with an unknown message id (crc cannot be checked).
    sock.sendto(bytes([0xFD, 2, 0, 0, 0, 255, 190, 0x39, 0x30, 0x00, 1, 2, 0xAA, 0xBB]), peer)
    # A command for another system, and one with NaN everywhere.
    px4.mav.mav.command_long_send(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    px4.mav.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, *([NAN] * 7))
    px4.mav.mav.system_time_send(0, 0)  # a real message the vehicle does not act on
    got = px4.run(0.2)
    stats = v.mavlink_stats
    assert stats["malformed"] >= 1 and stats["unknown"] >= 1
    assert stats["not_for_us"] == 1 and stats["ignored"] >= 1
    acks = [m for m in got if m.get_type() == "COMMAND_ACK"]
    assert [a.result for a in acks] == [M.MAV_RESULT_DENIED]
    assert not v.armed
    assert any(m.get_type() == "ATTITUDE" for m in px4.run(0.1))  # still alive


def test_parameters_read_list_set_and_refuse_bad_values(px4):
    px4.mav.mav.param_request_list_send(1, 1)
    listed = {m.param_id: m for m in px4.run(0.05) if m.get_type() == "PARAM_VALUE"}
    assert "MIS_TAKEOFF_ALT" in listed and len(listed) == listed["MIS_TAKEOFF_ALT"].param_count
    assert abs(listed["MPC_TILTMAX_AIR"].param_value - 45.0) < 1e-4  # degrees, as PX4
    px4.mav.mav.param_set_send(1, 1, b"MPC_LAND_SPEED", 0.4, M.MAV_PARAM_TYPE_REAL32)
    echo = [m for m in px4.run(0.05) if m.get_type() == "PARAM_VALUE"]
    assert echo[0].param_id == "MPC_LAND_SPEED" and abs(echo[0].param_value - 0.4) < 1e-6
    assert abs(px4.vehicle.params.land_speed_mps - 0.4) < 1e-6  # in force, float32 on the wire
    px4.mav.mav.param_set_send(1, 1, b"MPC_LAND_SPEED", -1.0, M.MAV_PARAM_TYPE_REAL32)
    echo = [m for m in px4.run(0.05) if m.get_type() == "PARAM_VALUE"]
    assert abs(echo[0].param_value - 0.4) < 1e-6  # refused: the old value comes back
    px4.mav.mav.param_request_read_send(1, 1, b"", 0)
    by_index = [m for m in px4.run(0.05) if m.get_type() == "PARAM_VALUE"]
    assert by_index and by_index[0].param_index == 0
    px4.mav.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    assert not [m for m in px4.run(0.05) if m.get_type() == "PARAM_VALUE"]


def test_ping_and_timesync_are_answered_with_simulated_time(px4):
    px4.run(1.0)
    px4.mav.mav.timesync_send(0, 123456789)
    replies = [m for m in px4.run(0.05) if m.get_type() == "TIMESYNC"]
    assert replies and replies[0].ts1 == 123456789
    assert abs(replies[0].tc1 / 1e9 - px4.vehicle.time_s) < 0.1
    px4.mav.mav.ping_send(42, 7, 0, 0)
    pongs = [m for m in px4.run(0.05) if m.get_type() == "PING"]
    assert pongs and (pongs[0].time_usec, pongs[0].seq, pongs[0].target_system) == (42, 7, 255)


def test_ardupilot_streams_only_after_request_then_guided_flight(ardupilot):
    ap, v = ardupilot, ardupilot.vehicle
    got = ap.run(1.5)
    assert {m.get_type() for m in got} == {"HEARTBEAT"}
    hb = got[-1]
    assert hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == 0  # STABILIZE
    ap.mav.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_EXTRA1, 10, 1)
    assert ap.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_DISTANCE_SENSOR,
                      100_000) == M.MAV_RESULT_ACCEPTED
    assert ap.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                      100_000) == M.MAV_RESULT_ACCEPTED
    got = ap.run(1.0)
    kinds = {m.get_type() for m in got}
    assert {"ATTITUDE", "DISTANCE_SENSOR"} <= kinds
    assert "LOCAL_POSITION_NED" not in kinds  # no EKF origin yet (3 s in this fixture)
    ap.run(1.0)
    assert any(m.get_type() == "LOCAL_POSITION_NED" for m in ap.run(0.5))

    assert ap.command(M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_ACCEPTED  # GUIDED
    assert ap.heartbeat().custom_mode == 4
    assert ap.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED  # pre-arm
    ap.run_until(lambda: v.commander.ready_to_arm(v.time_s), 10.0)
    assert ap.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    # ArduCopter: param7 is the altitude relative to home.
    assert ap.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == M.MAV_RESULT_ACCEPTED
    ap.run_until(lambda: v.pose.altitude_m > 2.9, 10.0)
    ap.run(1.0)
    assert v.mode == "GUIDED" and abs(v.pose.altitude_m - 3.0) < 0.2

    yaw0 = v.pose.yaw_rad
    ap.stream_velocity(3.0, 1.5, 0.0, 0.0, math.radians(20),
                       frame=M.MAV_FRAME_BODY_OFFSET_NED, rate_hz=10.0)
    assert 40 < math.degrees((v.pose.yaw_rad - yaw0) % (2 * math.pi)) < 70
    track = math.atan2(v.velocity_ned[1], v.velocity_ned[0])
    assert abs(math.remainder(track - v.pose.yaw_rad, 2 * math.pi)) < math.radians(25)
    assert horizontal_speed(v) > 1.2

    assert ap.command(M.MAV_CMD_DO_SET_MODE, 1, 9) == M.MAV_RESULT_ACCEPTED  # LAND
    assert ap.heartbeat().custom_mode == 9
    ap.run(2.5)
    assert abs(v.velocity_ned[2] - v.params.ardupilot_land_speed_mps) < 0.08
    ap.run_until(lambda: not v.armed, 15.0)
    hb = ap.heartbeat()
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == 9


def test_ardupilot_set_mode_message_and_refusals(ardupilot):
    ap, v = ardupilot, ardupilot.vehicle
    ap.mav.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)  # LOITER, before EKF
    acks = [m for m in ap.run(0.1) if m.get_type() == "COMMAND_ACK"]
    assert acks[0].command == M.MAVLINK_MSG_ID_SET_MODE and acks[0].result == M.MAV_RESULT_FAILED
    ap.run(3.0)
    ap.mav.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)
    acks = [m for m in ap.run(0.1) if m.get_type() == "COMMAND_ACK"]
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and v.mode == "LOITER"
    assert ap.command(M.MAV_CMD_DO_SET_MODE, 1, 6) == M.MAV_RESULT_DENIED  # RTL: not here
    ap.run(3.0)
    ap.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    # Takeoff is a GUIDED-mode command on ArduCopter.
    assert ap.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == M.MAV_RESULT_FAILED
