import math

import numpy as np
import pytest
from hypothesis import given, strategies as st
from pymavlink.dialects.v20 import common as mavlink

from companion.fc.pymavlink_backend.decode import TelemetryDecoder
from companion.fc.pymavlink_backend.personality import ArduCopter, Px4
from companion.fc.telemetry import LandedState, distance_reading_m, euler_from_quaternion
from sitl.pose import rotation_from_euler

_SENDER = mavlink.MAVLink(None, 1, 1)
_PARSER = mavlink.MAVLink(None, 245, 191)


def wire(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    """The message as the client receives it: packed by one MAVLink 2 codec, parsed by another."""
    (parsed,) = _PARSER.parse_buffer(msg.pack(_SENDER))
    return parsed


def heartbeat(custom_mode: int, armed: bool, autopilot: int = mavlink.MAV_AUTOPILOT_PX4):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return wire(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, autopilot, base, custom_mode, mavlink.MAV_STATE_ACTIVE, 3))


def distance(cm: int, orientation: int = mavlink.MAV_SENSOR_ROTATION_PITCH_270):
    return wire(mavlink.MAVLink_distance_sensor_message(
        1000, 10, 10000, cm, mavlink.MAV_DISTANCE_SENSOR_LASER, 0, orientation, 0))


@given(st.integers(0, 65535), st.integers(0, 500), st.integers(0, 20000))
def test_distance_validity(current: int, low: int, high: int) -> None:
    reading = distance_reading_m(current, low, high)
    valid = 0 < current < 65524 and current >= low and (high == 0 or current <= high)
    assert (reading is not None) == valid
    if valid:
        assert reading == pytest.approx(current / 100)


@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-math.pi + 1e-6, math.pi))
def test_quaternion_to_zyx_euler(roll: float, pitch: float, yaw: float) -> None:
    # quaternion of R = Rz Ry Rx, built independently from the rotation matrix
    r = rotation_from_euler(roll, pitch, yaw)
    w = math.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    if w < 1e-3:  # too close to a half turn for this simple extraction
        return
    x, y, z = (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (
        r[1, 0] - r[0, 1]) / (4 * w)
    got = euler_from_quaternion(w, x, y, z)
    assert np.allclose(rotation_from_euler(*got), r, atol=1e-6)


def test_decoder_builds_pose_velocity_and_times_from_real_messages() -> None:
    decoder = TelemetryDecoder(Px4())
    assert decoder.update(wire(mavlink.MAVLink_local_position_ned_message(
        1500, 1.0, -2.0, -5.0, 0.5, 0.25, -0.1)), now_s=1.0)
    assert decoder.telemetry.pose is None  # no attitude yet
    decoder.update(wire(mavlink.MAVLink_attitude_message(1510, 0.1, -0.05, 2.0, 0, 0, 0)), 1.1)
    tel = decoder.telemetry
    assert (tel.pose.north_m, tel.pose.east_m, tel.pose.altitude_m) == pytest.approx((1, -2, 5))
    assert (tel.pose.roll_rad, tel.pose.pitch_rad, tel.pose.yaw_rad) == pytest.approx(
        (0.1, -0.05, 2.0))
    assert tel.velocity_ned_m_s == pytest.approx((0.5, 0.25, -0.1))
    assert (tel.position_time_s, tel.attitude_time_s, tel.pose_time_s) == (1.0, 1.1, 1.0)
    assert tel.boot_time_s == pytest.approx(1.51)

    half_turn = math.radians(-135) / 2  # ATTITUDE_QUATERNION overrides: yaw -135 deg
    decoder.update(wire(mavlink.MAVLink_attitude_quaternion_message(
        1520, math.cos(half_turn), 0, 0, math.sin(half_turn), 0, 0, 0)), 1.2)
    assert decoder.telemetry.pose.yaw_rad == pytest.approx(math.radians(-135))
    assert decoder.telemetry.attitude_time_s == 1.2


def test_decoder_modes_arming_landed_state_and_global_position() -> None:
    px4 = TelemetryDecoder(Px4())
    px4.update(heartbeat((4 << 16) | (3 << 24), armed=True), 2.0)
    assert (px4.telemetry.mode, px4.telemetry.armed, px4.telemetry.heartbeat_time_s) == (
        "AUTO.LOITER", True, 2.0)
    px4.update(heartbeat(6 << 16, armed=False), 3.0)
    assert (px4.telemetry.mode, px4.telemetry.armed) == ("OFFBOARD", False)
    px4.update(wire(mavlink.MAVLink_extended_sys_state_message(0, LandedState.IN_AIR)), 3.5)
    assert px4.telemetry.landed_state is LandedState.IN_AIR
    px4.update(wire(mavlink.MAVLink_global_position_int_message(
        100, 473977420, 85455940, 493_250, 5_100, 0, 0, 0, 0)), 4.0)
    assert (px4.telemetry.altitude_amsl_m, px4.telemetry.relative_altitude_m) == pytest.approx(
        (493.25, 5.1))

    copter = TelemetryDecoder(ArduCopter())
    copter.update(heartbeat(9, armed=True, autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA), 1.0)
    assert copter.telemetry.mode == "LAND"


def test_decoder_invalid_and_foreign_distance_readings() -> None:
    decoder = TelemetryDecoder(Px4())
    for cm, expected in ((0, None), (65535, None), (65524, None), (734, 7.34), (5, None)):
        decoder.update(distance(cm), 5.0)
        assert decoder.telemetry.distance_m == expected
        assert decoder.telemetry.distance_time_s == 5.0
    decoder.update(distance(300, orientation=mavlink.MAV_SENSOR_ROTATION_NONE), 6.0)
    assert decoder.telemetry.distance_time_s == 5.0  # a forward-looking sensor is not ours


def test_decoder_prearm_health_bit() -> None:
    decoder = TelemetryDecoder(ArduCopter())
    bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK

    def sys_status(present: int, health: int):
        return wire(mavlink.MAVLink_sys_status_message(present, present, health, 0, 12000, -1,
                                                       -1, 0, 0, 0, 0, 0, 0))

    decoder.update(sys_status(0, 0), 1.0)
    assert decoder.telemetry.prearm_ok is None
    decoder.update(sys_status(bit, 0), 1.0)
    assert decoder.telemetry.prearm_ok is False
    decoder.update(sys_status(bit, bit), 1.0)
    assert decoder.telemetry.prearm_ok is True


def test_px4_and_copter_mode_tables_round_trip() -> None:
    px4 = Px4()
    for mode in ("POSCTL", "OFFBOARD", "AUTO.TAKEOFF", "AUTO.LOITER", "AUTO.LAND"):
        main, sub = px4.mode_params(mode)
        assert px4.mode_name((int(main) << 16) | (int(sub) << 24)) == mode
    copter = ArduCopter()
    for mode, number in (("GUIDED", 4), ("LOITER", 5), ("LAND", 9)):
        assert copter.mode_params(mode) == (number, 0)
        assert copter.mode_name(number) == mode
    with pytest.raises(ValueError, match="unknown PX4 mode"):
        px4.mode_params("AUTO")
    with pytest.raises(ValueError, match="unknown ArduCopter mode"):
        copter.mode_params("OFFBOARD")
