"""The client's MAVLink behaviour on the wire, against a scripted autopilot (see conftest)."""

import math
import os
import select
import socket

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.clock import LockstepClock
from companion.fc import (CommandRejected, CommandTimeout, FlightControllerError,
                          FlightControllerTimeout, ModeChangeError, NotConnectedError,
                          open_flight_controller)

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def test_connect_detects_the_autopilot_and_ignores_other_heartbeats(scripted) -> None:
    fc, peer = scripted(connect=False)
    peer.heartbeats = False
    gcs = mavlink.MAVLink(peer, 255, 190)  # a ground station on the same link comes first
    gcs.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    camera = mavlink.MAVLink(peer, 1, mavlink.MAV_COMP_ID_CAMERA)  # PX4's own camera component
    camera.heartbeat_send(mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0)
    fc.clock.sleep(0.02)
    fc.poll()
    with pytest.raises(NotConnectedError, match="call connect"):
        fc.arm()
    with pytest.raises(NotConnectedError):
        fc.autopilot  # noqa: B018 -- neither of those is the autopilot
    with pytest.raises(FlightControllerTimeout, match=(
            r"heard only system 1 component 100 \(PX4\), system 255 component 190 \(INVALID\)")):
        fc.connect(timeout_s=0.2)
    peer.heartbeats = True
    fc.connect(timeout_s=3.0)
    assert fc.autopilot == "px4" and fc.telemetry.mode == "AUTO.LOITER"
    assert fc.telemetry.armed is False

    copter, _ = scripted(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode=4)
    assert copter.autopilot == "ardupilot" and copter.telemetry.mode == "GUIDED"


def test_ardupilot_gets_its_streams_requested(scripted) -> None:
    _, peer = scripted(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode=0)
    asked = {int(m.param1): m.param2 for _, m in peer.messages("COMMAND_LONG")
             if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL}
    assert asked[mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR] == pytest.approx(1e5)
    assert asked[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == pytest.approx(1e6 / 30)
    _, px4_peer = scripted()
    assert not px4_peer.messages("COMMAND_LONG")  # PX4 streams from boot


def test_connection_timeout_names_the_url_and_what_was_heard() -> None:
    clock = LockstepClock(lambda dt: None, tick_s=0.05)
    with open_flight_controller("udpin://127.0.0.1:0", clock) as fc:
        with pytest.raises(FlightControllerTimeout) as info:
            fc.connect(timeout_s=1.0)
        message = str(info.value)
        assert isinstance(info.value, TimeoutError)
        assert f"udpin://127.0.0.1:{fc.local_port}" in message and "nothing received" in message
        assert clock.now() == pytest.approx(1.0, abs=0.1)


def test_rejected_command_carries_command_and_result_names(scripted) -> None:
    fc, peer = scripted()
    peer.results[ARM] = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    with pytest.raises(CommandRejected) as info:
        fc.arm()
    error = info.value
    assert (error.command, error.result, error.command_id) == (
        "COMPONENT_ARM_DISARM", "TEMPORARILY_REJECTED", ARM)
    assert "COMPONENT_ARM_DISARM refused" in str(error) and "TEMPORARILY_REJECTED" in str(error)
    assert fc.telemetry.armed is False


def test_ack_matching_ignores_foreign_acks_and_commands(scripted) -> None:
    fc, peer = scripted()

    def noise(msg) -> None:
        peer.mav.command_ack_send(ARM, mavlink.MAV_RESULT_DENIED, 0, 0, 42, 1)  # another GCS's
        peer.mav.command_ack_send(mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_RESULT_FAILED, 0, 0, 0, 0)
        # PX4's gimbal commands at landing, addressed to component 0
        peer.mav.command_long_send(1, 0, 1000, 0, 0, 0, 0, 0, 0, 0, 0)
        peer.mav.command_ack_send(ARM, mavlink.MAV_RESULT_IN_PROGRESS, 50, 0, 245, 191)

    peer.before_ack = noise
    fc.arm()
    assert fc.telemetry.armed is True


def test_no_ack_retries_with_rising_confirmation_then_times_out(scripted) -> None:
    fc, peer = scripted(ack_timeout_s=0.5, command_retries=2)
    peer.results[ARM] = None
    with pytest.raises(CommandTimeout, match="COMPONENT_ARM_DISARM: no COMMAND_ACK after 3"):
        fc.arm()
    sent = [m.confirmation for _, m in peer.messages("COMMAND_LONG") if m.command == ARM]
    assert sent == [0, 1, 2]


def test_mode_change_accepted_but_not_shown_raises_with_both_modes(scripted) -> None:
    fc, peer = scripted(mode_timeout_s=2.5)
    peer.armed = True
    peer.switch_modes = False  # PX4 airborne without a stream: ACCEPTED, mode stays
    with pytest.raises(ModeChangeError) as info:
        fc.start_offboard()
    error = info.value
    assert (error.requested_mode, error.observed_mode, error.result) == (
        "OFFBOARD", "AUTO.LOITER", "ACCEPTED")
    with pytest.raises(FlightControllerError, match="start_offboard"):
        fc.send_velocity_body(1, 0, 0, 0)  # the failed start left no stream behind


def test_a_mode_change_whose_acks_are_all_lost_succeeds_on_the_heartbeat(scripted) -> None:
    """A lossy radio: the autopilot switched, every ACK was lost; HEARTBEAT is the proof."""
    fc, peer = scripted(ack_timeout_s=0.3)
    peer.lost_acks.add(mavlink.MAV_CMD_DO_SET_MODE)
    fc.land()
    assert fc.telemetry.mode == "AUTO.LAND"
    sent = [m for _, m in peer.messages("COMMAND_LONG")
            if m.command == mavlink.MAV_CMD_DO_SET_MODE]
    assert 1 <= len(sent) < 5                  # no more retries once HEARTBEAT showed it
    peer.switch_modes = False                                        # now nothing happens
    with pytest.raises(ModeChangeError) as info:
        fc.hold()
    assert info.value.result == "NO_ACK"


def test_refused_mode_change_carries_the_result(scripted) -> None:
    fc, peer = scripted(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode=0)
    peer.results[mavlink.MAV_CMD_DO_SET_MODE] = mavlink.MAV_RESULT_DENIED
    with pytest.raises(ModeChangeError) as info:
        fc.land()
    assert (info.value.requested_mode, info.value.observed_mode, info.value.result) == (
        "LAND", "STABILIZE", "DENIED")


@pytest.mark.parametrize("autopilot, mode, frame", [
    (mavlink.MAV_AUTOPILOT_PX4, (3 << 16), mavlink.MAV_FRAME_BODY_NED),
    (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 5, mavlink.MAV_FRAME_BODY_OFFSET_NED),
])
def test_offboard_streams_before_the_switch_and_fails_closed(scripted, autopilot, mode,
                                                             frame) -> None:
    fc, peer = scripted(autopilot=autopilot, custom_mode=mode, setpoint_timeout_s=0.5)
    peer.armed = True
    peer.received.clear()
    fc.start_offboard()
    setpoints = peer.messages("SET_POSITION_TARGET_LOCAL_NED")
    (switch_t, switch), = [(t, m) for t, m in peer.messages("COMMAND_LONG")
                           if m.command == mavlink.MAV_CMD_DO_SET_MODE]
    before = [t for t, _ in setpoints if t < switch_t]
    assert before[-1] - before[0] >= 0.9 and len(before) / (before[-1] - before[0]) > 2
    assert switch.param1 == mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert fc.telemetry.mode == ("OFFBOARD" if autopilot == mavlink.MAV_AUTOPILOT_PX4 else "GUIDED")

    peer.received.clear()
    fc.send_velocity_body(1.5, -0.5, 0.25, 0.3)
    t0 = fc.clock.now()
    while fc.clock.now() - t0 < 1.0:  # the session's loop: poll between DUT updates
        fc.clock.sleep(0.01)
        fc.poll()
    stream = [m for _, m in peer.messages("SET_POSITION_TARGET_LOCAL_NED")]
    assert {m.coordinate_frame for m in stream} == {frame}
    assert all(m.type_mask & mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
               and not m.type_mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
               and m.type_mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE for m in stream)
    assert 18 <= len(stream) <= 23  # 20 Hz steady
    fresh = [(m.vx, m.vy, m.vz, m.yaw_rate) for m in stream[:8]]
    assert all(v == pytest.approx((1.5, -0.5, 0.25, 0.3)) for v in fresh)
    assert (stream[-1].vx, stream[-1].vy, stream[-1].vz, stream[-1].yaw_rate) == (0, 0, 0, 0)


def test_companion_heartbeat_and_bad_arguments(scripted) -> None:
    fc, peer = scripted()
    t0 = fc.clock.now()
    while fc.clock.now() - t0 < 3.0:
        fc.clock.sleep(0.05)
        fc.poll()
    beats = [m for _, m in peer.messages("HEARTBEAT")]
    assert 2 <= len(beats) <= 5 and beats[0].type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    with pytest.raises(ValueError, match="altitude_m"):
        fc.takeoff(-1.0)
    with pytest.raises(ValueError, match="yaw_rad"):
        fc.fly_to(0, 0, 5, math.nan)
    with pytest.raises(FlightControllerError, match="arm"):
        fc.takeoff(3.0)  # disarmed
    with pytest.raises(ValueError, match="fail_safe_action"):
        open_flight_controller("udpin://127.0.0.1:0", fc.clock, fail_safe_action="explode")
    with pytest.raises(ValueError, match="unknown flight-controller backend"):
        open_flight_controller("udpin://127.0.0.1:0", fc.clock, backend="mavros")
    fc.close()
    with pytest.raises(NotConnectedError, match="closed"):
        fc.poll()
    fc.fail_safe()  # never raises, even closed


def _heartbeat_bytes(autopilot: int, custom_mode: int) -> bytes:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, autopilot, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        custom_mode, mavlink.MAV_STATE_STANDBY, 3).pack(mavlink.MAVLink(None, 1, 1))


def _companion_heartbeats(data: bytes) -> list:
    parsed = mavlink.MAVLink(None, 1, 1).parse_buffer(data) or []
    return [m for m in parsed if m.get_type() == "HEARTBEAT"]


def test_whole_client_over_tcp() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(5.0)
    port = server.getsockname()[1]
    clock = LockstepClock(lambda dt: None, tick_s=0.01)
    with server, open_flight_controller(f"tcp://127.0.0.1:{port}", clock) as fc:
        peer, _ = server.accept()
        with peer:
            peer.settimeout(5.0)
            peer.sendall(_heartbeat_bytes(mavlink.MAV_AUTOPILOT_PX4, 6 << 16))
            fc.connect(timeout_s=2.0)
            assert (fc.autopilot, fc.telemetry.mode, fc.local_port) == ("px4", "OFFBOARD", None)
            (beat,) = _companion_heartbeats(peer.recv(4096))
            assert beat.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER


def test_whole_client_over_a_serial_pty() -> None:
    master, slave = os.openpty()
    clock = LockstepClock(lambda dt: None, tick_s=0.01)
    try:
        with open_flight_controller(f"serial://{os.ttyname(slave)}:921600", clock,
                                    stream_rates_hz={}) as fc:
            os.write(master, b"\x00noise" + _heartbeat_bytes(
                mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 5))
            fc.connect(timeout_s=2.0)
            assert (fc.autopilot, fc.telemetry.mode) == ("ardupilot", "LOITER")
            ready, _, _ = select.select([master], [], [], 5.0)
            assert ready and _companion_heartbeats(os.read(master, 4096))
    finally:
        os.close(master)
        os.close(slave)


def test_garbage_on_the_link_never_crashes_and_never_invents_a_heartbeat(scripted) -> None:
    fc, peer = scripted(connect=False)
    peer.heartbeats = False
    rng = np.random.default_rng(20261214)
    magic = bytes([0xFD, 0xFE])
    for _ in range(300):  # random bytes, some starting like MAVLink 2 / 1 frames
        blob = rng.integers(0, 256, size=int(rng.integers(1, 300)), dtype=np.uint8).tobytes()
        if rng.random() < 0.5:
            blob = magic[int(rng.integers(0, 2))].to_bytes(1, "little") + blob
        peer.write(blob)
        fc.clock.sleep(0.01)
        fc.poll()
    with pytest.raises(NotConnectedError):
        fc.autopilot  # noqa: B018 -- nothing decodable was a HEARTBEAT
    peer.heartbeats = True
    peer.write(bytes(rng.integers(0, 256, size=40, dtype=np.uint8)))  # garbage right before
    fc.connect(timeout_s=3.0)
    assert fc.autopilot == "px4"


def test_an_arming_refusal_names_what_the_autopilot_last_said(scripted) -> None:
    fc, peer = scripted()
    peer.results[ARM] = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    peer.mav.statustext_send(mavlink.MAV_SEVERITY_CRITICAL, b"Arming denied: ekf2 not ready")
    with pytest.raises(CommandRejected, match="ekf2 not ready") as refused:
        fc.arm(timeout_s=1.2)
    assert refused.value.result == "TEMPORARILY_REJECTED"
    attempts = [m for _, m in peer.messages("COMMAND_LONG") if m.command == ARM]
    assert 2 <= len(attempts) <= 4  # every 0.5 s for 1.2 s, then the refusal stands


def test_a_final_arming_refusal_is_not_retried(scripted) -> None:
    fc, peer = scripted()
    peer.results[ARM] = mavlink.MAV_RESULT_DENIED
    with pytest.raises(CommandRejected, match="DENIED"):
        fc.arm(timeout_s=5.0)
    assert len([m for _, m in peer.messages("COMMAND_LONG") if m.command == ARM]) == 1


def test_a_wait_that_times_out_names_what_the_autopilot_said_meanwhile(scripted) -> None:
    fc, peer = scripted()
    peer.armed = True
    peer.send_heartbeat()
    peer.mav.statustext_send(mavlink.MAV_SEVERITY_INFO, b"Takeoff detected")
    for _ in range(20):  # read before the wait: not part of what went wrong in it
        fc.poll()
        fc.clock.sleep(0.01)
    assert fc.telemetry.status_text == "Takeoff detected"
    with pytest.raises(FlightControllerTimeout) as quiet:
        fc.wait_landed(timeout_s=0.3)
    assert "last said" not in str(quiet.value)
    peer.mav.statustext_send(mavlink.MAV_SEVERITY_CRITICAL,
                             b"Preflight Fail: No valid data from Baro 0")
    with pytest.raises(FlightControllerTimeout,
                       match="not landed after 0.3 s.*last said: 'Preflight Fail: No valid data"):
        fc.wait_landed(timeout_s=0.3)


def test_land_streams_zero_velocity_while_the_mode_change_is_confirmed(scripted) -> None:
    """The blind last metre's 1 m/s down went on while PX4's 1 Hz HEARTBEAT confirmed LAND."""
    fc, peer = scripted(setpoint_timeout_s=1.0)
    peer.armed = True
    fc.start_offboard()
    fc.send_velocity_body(0.2, 0.0, 1.0, 0.0)
    fc.poll()
    peer.received.clear()
    fc.land()
    assert fc.telemetry.mode == "AUTO.LAND"
    kinds = [m.get_type() for _, m in peer.received]
    after_switch = [m for _, m in peer.received[kinds.index("COMMAND_LONG"):]
                    if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert len(after_switch) >= 3
    assert all((m.vx, m.vy, m.vz) == (0, 0, 0) for m in after_switch)


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_a_fly_to_that_times_out_says_where_it_is_and_in_which_mode(scripted, backend) -> None:
    fc, peer = scripted(backend=backend)
    peer.armed = True
    for i in range(30):  # standing 5 m north of the target, still
        peer.mav.local_position_ned_send(i * 33, 5.0, 0.0, -1.0, 0.0, 0.0, 0.0)
        peer.mav.attitude_send(i * 33, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        peer.mav.attitude_quaternion_send(i * 33, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        fc.poll()
        fc.clock.sleep(1 / 30)
    with pytest.raises(FlightControllerTimeout,
                       match=r"still 5\.00 m and 0\.000 rad away, moving 0\.00 m/s.*\(mode OFFBOARD\)"):
        fc.fly_to(0.0, 0.0, 1.0, 0.0, timeout_s=0.5)
