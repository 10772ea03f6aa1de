"""The flight-controller client on pymavlink: commands with ACKs, confirmed modes, setpoint stream.

pymavlink is used only as the MAVLink 2 codec (common dialect, fed the bytes a
:class:`~companion.fc.transport.Transport` returns); no ``mavutil`` state. Every wait is bounded
on the injected clock and keeps polling, so telemetry, the companion's HEARTBEAT and the setpoint
stream never stall while a call waits.
"""

from __future__ import annotations

import logging
import math
import numbers
import time
from collections.abc import Callable
from typing import Mapping

from pymavlink.dialects.v20 import common as mavlink

from companion.clock import Clock
from companion.fc import optical_flow
from companion.fc.base import GROUND_TRUTH_RATE_HZ, TRACE, FlightController
from companion.fc.errors import (CommandRejected, CommandTimeout, FlightControllerError,
                                 FlightControllerTimeout, ModeChangeError, NotConnectedError)
from companion.fc.ground_truth import GROUND_TRUTH_MESSAGES
from companion.fc.pymavlink_backend.decode import TelemetryDecoder
from companion.fc.pymavlink_backend.personality import Personality, personality_for
from companion.fc.pymavlink_backend.stream import (Arrival, PositionTarget, SetpointStream,
                                                  VelocityTarget)
from companion.fc.telemetry import Telemetry
from companion.fc.transport import Transport
from sitl.pose import wrap_angle

logger = logging.getLogger(__name__)

# ArduPilot sends only HEARTBEAT until asked; these rates follow PX4's onboard link.
DEFAULT_STREAM_RATES_HZ = {"ATTITUDE": 50.0, "LOCAL_POSITION_NED": 30.0,
                           "GLOBAL_POSITION_INT": 10.0, "DISTANCE_SENSOR": 10.0,
                           "EXTENDED_SYS_STATE": 5.0, "SYS_STATUS": 2.0}

_RESULT_TEXT = {
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "valid, but the autopilot cannot do it right now",
    mavlink.MAV_RESULT_DENIED: "not allowed in the vehicle's current state",
    mavlink.MAV_RESULT_UNSUPPORTED: "the autopilot does not support this command",
    mavlink.MAV_RESULT_FAILED: "the autopilot tried and failed",
    mavlink.MAV_RESULT_COMMAND_LONG_ONLY: "the autopilot wants it as COMMAND_LONG",
    mavlink.MAV_RESULT_COMMAND_INT_ONLY: "the autopilot wants it as COMMAND_INT",
}
_TAKEOFF_SHORT_M = 1.0  # a takeoff the autopilot calls done may end this far below the goal
_IN_PROGRESS_LIMIT_S = 30.0  # an autopilot that keeps saying IN_PROGRESS does not hold us forever
_NON_AUTOPILOT_TYPES = {mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                        mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_CAMERA}


_SIGNING_EPOCH_S = 1420070400  # MAVLink 2 signing timestamps count from 2015-01-01 UTC


def setup_signing(mav: mavlink.MAVLink, key: bytes, link_id: int = 0) -> None:
    """Sign everything ``mav`` sends with ``key`` and drop what arrives unsigned or signed
    with another key (it parses as BAD_DATA): with a key, only the key holder is heard."""
    if not isinstance(key, bytes) or len(key) != 32:
        raise ValueError("a MAVLink 2 signing key is 32 bytes")
    if not 0 <= link_id <= 255:
        raise ValueError(f"signing link id must be 0..255, got {link_id}")
    mav.signing.secret_key = key
    mav.signing.link_id = link_id
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = None
    # Units of 10 us; must only grow, so start from the wall clock as MAVLink 2 asks.
    mav.signing.timestamp = int((time.time() - _SIGNING_EPOCH_S) * 1e5)


def _enum_name(enum: str, value: int, prefix: str) -> str:
    entry = mavlink.enums[enum].get(value)
    return entry.name.removeprefix(prefix) if entry else f"{value}"


def _command_name(command_id: int) -> str:
    return _enum_name("MAV_CMD", command_id, "MAV_CMD_")


def _require_finite(positive: bool = False, **values: float) -> None:
    """ValueError unless every value is a finite real number (and > 0 if ``positive``)."""
    for name, value in values.items():
        real = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if not real or not math.isfinite(value) or (positive and not value > 0):
            raise ValueError(f"{name} must be a finite number{' > 0' if positive else ''}, "
                             f"got {value!r}")


class _Outbound:
    """What the codec writes packets to: the transport, with each packet shown to ``record``
    first when a recording is on (the codec writes one whole packet per call)."""

    def __init__(self, transport: Transport) -> None:
        self._transport = transport
        self.record: Callable[[bytes], None] | None = None

    def write(self, packet: bytes) -> None:
        if self.record is not None:
            self.record(bytes(packet))
        self._transport.write(packet)


class PymavlinkFlightController(FlightController):
    """PX4 or ArduCopter over one MAVLink 2 link (see docs/flight_controller.md for options)."""

    def __init__(self, transport: Transport, clock: Clock, *, name: str,
                 source_system: int = 245,
                 source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER,
                 target_system: int | None = None,
                 target_component: int = mavlink.MAV_COMP_ID_AUTOPILOT1,
                 setpoint_rate_hz: float = 20.0,
                 setpoint_timeout_s: float = 1.0,
                 offboard_warmup_s: float = 1.0,
                 ack_timeout_s: float = 1.0,
                 command_retries: int = 4,
                 mode_timeout_s: float = 4.0,
                 poll_interval_s: float = 0.02,
                 heartbeat_interval_s: float = 1.0,
                 fresh_s: float = 1.0,
                 position_tolerance_m: float = 0.3,
                 yaw_tolerance_rad: float = 0.05,
                 settle_s: float = 1.0,
                 altitude_tolerance_m: float = 0.3,
                 stream_rates_hz: Mapping[str, float] | None = None,
                 fail_safe_action: str = "hold",
                 signing_key: bytes | None = None,
                 signing_link_id: int = 0,
                 compensate_velocity_bias: bool = True) -> None:
        super().__init__(clock, poll_interval_s)
        _require_finite(True, setpoint_rate_hz=setpoint_rate_hz,
                        setpoint_timeout_s=setpoint_timeout_s,
                        offboard_warmup_s=offboard_warmup_s, ack_timeout_s=ack_timeout_s,
                        mode_timeout_s=mode_timeout_s, heartbeat_interval_s=heartbeat_interval_s,
                        fresh_s=fresh_s, position_tolerance_m=position_tolerance_m,
                        yaw_tolerance_rad=yaw_tolerance_rad,
                        settle_s=settle_s,
                        altitude_tolerance_m=altitude_tolerance_m)
        if not isinstance(command_retries, int) or command_retries < 0:
            raise ValueError(f"command_retries must be an integer >= 0, got {command_retries!r}")
        if fail_safe_action not in ("hold", "land"):
            raise ValueError(f"fail_safe_action must be 'hold' or 'land', got {fail_safe_action!r}")
        rates = dict(DEFAULT_STREAM_RATES_HZ if stream_rates_hz is None else stream_rates_hz)
        for message, hz in rates.items():
            if not hasattr(mavlink, f"MAVLINK_MSG_ID_{message}"):
                raise ValueError(f"stream_rates_hz: unknown MAVLink message {message!r}")
            _require_finite(True, **{f"stream_rates_hz[{message}]": hz})
        self._transport = transport
        self._name = name
        self._outbound = _Outbound(transport)
        self._mav = mavlink.MAVLink(self._outbound, source_system, source_component)
        self._mav.robust_parsing = True  # corrupt bytes become BAD_DATA, never an exception
        if signing_key is not None:
            setup_signing(self._mav, signing_key, signing_link_id)
        self._wanted_system = target_system
        self._wanted_component = target_component
        self._setpoint_rate_hz = setpoint_rate_hz
        self._setpoint_timeout_s = setpoint_timeout_s
        self._warmup_s = offboard_warmup_s
        self._ack_timeout_s = ack_timeout_s
        self._retries = command_retries
        self._mode_timeout_s = mode_timeout_s
        self._heartbeat_interval_s = heartbeat_interval_s
        self._fresh_s = fresh_s
        self._position_tolerance_m = position_tolerance_m
        self._yaw_tolerance_rad = yaw_tolerance_rad
        self._settle_s = settle_s
        self._altitude_tolerance_m = altitude_tolerance_m
        self._stream_rates_hz = rates
        self._fail_safe_action = fail_safe_action

        self._personality: Personality | None = None
        self._target: tuple[int, int] | None = None
        self._decoder: TelemetryDecoder | None = None
        self._acks: dict[int, object] = {}
        self._heard: set[str] = set()  # other HEARTBEATs, for a useful connect() error
        self._stream: SetpointStream | None = None  # made when the target is known
        self._last_heartbeat_s = -math.inf
        self._closed = False
        self._compensate = compensate_velocity_bias

    # ---- state ---------------------------------------------------------------------------

    @property
    def autopilot(self) -> str:
        return self._need_personality().name

    @property
    def telemetry(self) -> Telemetry:
        return self._decoder.telemetry if self._decoder else Telemetry()

    @property
    def local_port(self) -> int | None:
        return self._transport.local_port

    def _need_personality(self) -> Personality:
        if self._closed:
            raise NotConnectedError(f"the link to {self._name} is closed")
        if self._personality is None:
            raise NotConnectedError(f"not connected to {self._name}: call connect() first")
        return self._personality

    # ---- inbound ---------------------------------------------------------------------------

    def poll(self) -> None:
        if self._closed:
            raise NotConnectedError(f"the link to {self._name} is closed")
        chunks = self._transport.read()
        now = self.clock.now()
        record = self._outbound.record
        for chunk in chunks:
            for msg in self._parser_for_chunk().parse_buffer(chunk) or ():
                if record is not None and msg.get_type() != "BAD_DATA":
                    record(msg.get_msgbuf())
                self._handle(msg, now)
        self._bias.update(self.telemetry)
        self._send_due(self.clock.now())

    def record_mavlink(self, sink: Callable[[bytes], None] | None) -> bool:
        self._outbound.record = sink
        return True

    def _parser_for_chunk(self) -> mavlink.MAVLink:
        """A datagram holds whole packets: parse each afresh, so a corrupt one cannot leave the
        parser waiting for a long bogus frame that swallows the next datagrams."""
        if not self._transport.datagrams:
            return self._mav  # a byte stream: packets may span reads
        parser = mavlink.MAVLink(None, self._mav.srcSystem, self._mav.srcComponent)
        parser.robust_parsing = True
        parser.signing = self._mav.signing  # one replay window and key for the whole link
        return parser

    def _handle(self, msg: mavlink.MAVLink_message, now: float) -> None:
        kind = msg.get_type()
        logger.log(TRACE, "recv %s from %d/%d", kind, msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN"):
            return
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._target is None:
            if kind == "HEARTBEAT":
                self._consider_heartbeat(msg, source, now)
            return
        if source[0] != self._target[0]:
            return
        if kind == "COMMAND_ACK":
            # MAVLink 2 ACKs name their addressee; 0 (or a MAVLink 1 ACK) means everyone
            if msg.target_system in (0, self._mav.srcSystem):
                self._acks[msg.command] = msg
            return
        if source[1] == self._target[1]:  # telemetry from the autopilot itself, not a gimbal
            self._decoder.update(msg, now)

    def _consider_heartbeat(self, msg, source: tuple[int, int], now: float) -> None:
        personality = personality_for(msg.autopilot)
        # the autopilot itself: PX4 also sends HEARTBEATs for its camera, gimbal, ... components
        wanted = (self._wanted_system in (None, source[0]) and source[1] == self._wanted_component
                  and msg.type not in _NON_AUTOPILOT_TYPES)
        if personality is None or not wanted:
            self._heard.add(f"system {source[0]} component {source[1]} "
                            f"({_enum_name('MAV_AUTOPILOT', msg.autopilot, 'MAV_AUTOPILOT_')})")
            return
        self._personality = personality
        self._bias.flown_on_position = personality.flies_velocity_on_position
        self._target = source
        self._decoder = TelemetryDecoder(personality)
        self._decoder.update(msg, now)
        self._stream = SetpointStream(self._mav, source, personality.body_velocity_frame,
                                      self._setpoint_rate_hz, self._setpoint_timeout_s,
                                      correction=self._velocity_correction)

    # ---- outbound --------------------------------------------------------------------------

    def _send_due(self, now: float) -> None:
        if now - self._last_heartbeat_s >= self._heartbeat_interval_s:
            self._mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                     mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
            if self._fuses_optical_flow and not self.telemetry.armed:
                # PX4 takes a new sensor on only while disarmed (companion/fc/optical_flow.py)
                self._send_optical_flow(optical_flow.announcement(now))
            self._last_heartbeat_s = now
        if self._stream is not None:
            self._stream.service(now)

    @property
    def _fuses_optical_flow(self) -> bool:
        return self._personality is not None and self._personality.fuses_optical_flow

    def _send_optical_flow(self, fields: dict[str, float | int]) -> None:
        self._mav.optical_flow_rad_send(**fields)

    def _velocity_correction(self, body: bool) -> tuple[float, float, float]:
        """Added to setpoints: the autopilot's velocity-estimate error (bias.py), in the body
        frame or NED."""
        pose = self.telemetry.pose
        if not self._compensate or pose is None:
            return (0.0, 0.0, 0.0)
        return self._bias.body(pose.yaw_rad) if body else self._bias.correction_ned()

    def _set_stream(self, target: VelocityTarget | PositionTarget | None) -> None:
        self._stream.set(target, self.clock.now())

    def _command(self, command_id: int, *params: float,
                 done: Callable[[], bool] = lambda: False) -> None:
        """COMMAND_LONG with retries (confirmation counts up) until its matching COMMAND_ACK,
        or until ``done()`` shows its effect (on a lossy link every ACK may be lost)."""
        system, component = self._target
        padded = list(params) + [0.0] * (7 - len(params))
        name = _command_name(command_id)
        started = self.clock.now()
        for attempt in range(self._retries + 1):
            self._acks.pop(command_id, None)
            self._mav.command_long_send(system, component, command_id, attempt, *padded)
            logger.debug("sent %s %s (attempt %d)", name, padded, attempt + 1)
            deadline = self.clock.now() + self._ack_timeout_s
            while self.clock.now() < deadline:
                self.clock.sleep(self.poll_interval_s)
                self.poll()
                ack = self._acks.pop(command_id, None)
                if ack is None:
                    if done():
                        logger.info("%s took effect; its COMMAND_ACK was lost", name)
                        return
                    continue
                if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                    deadline = min(self.clock.now() + self._ack_timeout_s,
                                   started + _IN_PROGRESS_LIMIT_S)
                    continue
                if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                    return
                result = _enum_name("MAV_RESULT", ack.result, "MAV_RESULT_")
                raise CommandRejected(name, command_id, result, ack.result,
                                      _RESULT_TEXT.get(ack.result, "unknown result"))
        raise CommandTimeout(name, self._retries + 1, self._ack_timeout_s)

    # ---- connection ------------------------------------------------------------------------

    def connect(self, timeout_s: float = 10.0) -> None:
        if self._closed:
            raise NotConnectedError(f"the link to {self._name} is closed")
        if self._target is not None:
            return

        def describe() -> str:
            heard = "; heard only " + ", ".join(sorted(self._heard)) if self._heard else (
                "; nothing received")
            return f"no PX4 or ArduPilot HEARTBEAT on {self._name} within {timeout_s:g} s{heard}"

        self._wait_until(lambda: self._target is not None, timeout_s, describe)
        logger.info("connected to %s on %s (system %d, component %d)", self.autopilot, self._name,
                    *self._target)
        if self._personality.needs_stream_requests:
            self._request_streams()

    def request_ground_truth(self, rate_hz: float = GROUND_TRUTH_RATE_HZ) -> None:
        _require_finite(True, rate_hz=rate_hz)
        name, message_id = GROUND_TRUTH_MESSAGES[self._need_personality().name]
        try:
            self._command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 1e6 / rate_hz)
        except (CommandRejected, CommandTimeout) as exc:
            logger.info("no ground truth (%s) from %s: %s", name, self._name, exc)

    def _request_streams(self) -> None:
        for message, hz in self._stream_rates_hz.items():
            message_id = getattr(mavlink, f"MAVLINK_MSG_ID_{message}")
            try:
                self._command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 1e6 / hz)
            except (CommandRejected, CommandTimeout) as exc:
                logger.warning("stream %s at %g Hz not set up: %s", message, hz, exc)

    def wait_ready(self, timeout_s: float = 60.0, *, need_rangefinder: bool = False) -> None:
        personality = self._need_personality()

        def missing() -> list[str]:
            tel, now = self.telemetry, self.clock.now()

            def stale(t: float | None) -> bool:
                return t is None or now - t > self._fresh_s

            items = []
            if stale(tel.position_time_s):
                items.append("a position estimate (LOCAL_POSITION_NED)")
            if stale(tel.attitude_time_s):
                items.append("attitude (ATTITUDE)")
            if personality.takeoff_params(tel, 1.0) is None:
                items.append("the AMSL altitude for takeoff (GLOBAL_POSITION_INT)")
            if tel.prearm_ok is False:
                items.append("passing pre-arm checks (SYS_STATUS)")
            if need_rangefinder and stale(tel.distance_time_s):
                items.append("downward rangefinder messages (DISTANCE_SENSOR)")
            return items

        self._wait_until(lambda: not missing(), timeout_s, lambda: (
            f"{personality.name} not ready after {timeout_s:g} s: still waiting for "
            + ", ".join(missing())))

    # ---- modes and commands ----------------------------------------------------------------

    def _set_mode(self, mode: str) -> None:
        """DO_SET_MODE, then wait until HEARTBEAT shows the mode (its ACK proves nothing)."""
        personality = self._need_personality()
        if self.telemetry.mode == mode:
            return
        main, sub = personality.mode_params(mode)
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.telemetry.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # as MAVSDK does: never implies disarm
        try:
            # HEARTBEAT, not the ACK, is the proof (the wait below): on a lossy link the mode
            # may change while every ACK is lost
            self._command(mavlink.MAV_CMD_DO_SET_MODE, base, main, sub,
                          done=lambda: self.telemetry.mode == mode)
        except CommandRejected as exc:
            raise ModeChangeError(mode, self.telemetry.mode, exc.result, exc.text) from exc
        except CommandTimeout as exc:
            raise ModeChangeError(mode, self.telemetry.mode, "NO_ACK", str(exc)) from exc
        try:
            self._wait_until(lambda: self.telemetry.mode == mode, self._mode_timeout_s, str)
        except FlightControllerTimeout as exc:
            raise ModeChangeError(
                mode, self.telemetry.mode, "ACCEPTED",
                f"the mode did not appear in HEARTBEAT within {self._mode_timeout_s:g} s") from exc
        logger.info("mode %s", mode)

    def _arm_disarm(self, arm: bool) -> None:
        self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)
        state = "armed" if arm else "disarmed"
        self._wait_until(lambda: self.telemetry.armed is arm, self._mode_timeout_s, lambda: (
            f"COMPONENT_ARM_DISARM was accepted but HEARTBEAT did not show the vehicle {state} "
            f"within {self._mode_timeout_s:g} s"))
        logger.info(state)

    def _arm_once(self) -> None:
        personality = self._need_personality()
        if personality.arm_mode is not None:
            self._set_mode(personality.arm_mode)
        self._arm_disarm(True)

    def disarm(self) -> None:
        self._need_personality()
        if self.telemetry.armed is False:
            return
        self._arm_disarm(False)

    def takeoff(self, altitude_m: float, timeout_s: float = 30.0) -> None:
        personality = self._need_personality()
        _require_finite(True, altitude_m=altitude_m)
        if not self.telemetry.armed:
            raise FlightControllerError("takeoff needs an armed vehicle: call arm() first")
        params = personality.takeoff_params(self.telemetry, altitude_m)
        if params is None:
            raise FlightControllerError(
                f"{personality.name} takeoff needs the AMSL altitude (GLOBAL_POSITION_INT), "
                "none received yet: call wait_ready() first")
        if personality.arm_mode is not None:
            self._set_mode(personality.arm_mode)
        self._command(mavlink.MAV_CMD_NAV_TAKEOFF, *params)
        goal = altitude_m - self._altitude_tolerance_m
        seen = set()

        def climbed() -> bool:
            # PX4 ends its takeoff in AUTO.LOITER once within its own acceptance of the AMSL
            # target, which its drifting altitude estimate may leave half a metre short (seen
            # on SIH); fly_to() takes it the rest of the way.
            seen.add(self.telemetry.mode)
            done_by_autopilot = ("AUTO.TAKEOFF" in seen and self.telemetry.mode == "AUTO.LOITER"
                                 and self._altitude() >= altitude_m - _TAKEOFF_SHORT_M)
            return self._altitude() >= goal or done_by_autopilot

        self._wait_until(climbed, timeout_s, lambda: (
            f"takeoff to {altitude_m:g} m: at {self._altitude():.2f} m after {timeout_s:g} s "
            f"(mode {self.telemetry.mode})"))
        logger.info("took off to %.2f m", self._altitude())

    def _enter_offboard(self, target: VelocityTarget | PositionTarget) -> None:
        """Start streaming ``target``; switch to the offboard mode after the warm-up."""
        personality = self._need_personality()
        self._set_stream(target)
        if self.telemetry.mode != personality.offboard_mode:
            start = self.clock.now()
            # PX4 accepts OFFBOARD only after it has seen the stream for a while
            self._wait_until(lambda: self.clock.now() - start >= self._warmup_s,
                             self._warmup_s + 1.0, str)
            try:
                self._set_mode(personality.offboard_mode)
            except ModeChangeError:
                self._set_stream(None)
                raise

    def fly_to(self, north_m: float, east_m: float, altitude_m: float, yaw_rad: float,
               timeout_s: float = 30.0) -> None:
        _require_finite(north_m=north_m, east_m=east_m, yaw_rad=yaw_rad)
        _require_finite(True, altitude_m=altitude_m)
        target = PositionTarget(north_m, east_m, -altitude_m, wrap_angle(yaw_rad))
        self._enter_offboard(target)

        def errors() -> tuple[float, float, float]:
            return target.errors(self.telemetry)

        arrival = Arrival(target, self._position_tolerance_m, self._yaw_tolerance_rad,
                          self._settle_s)

        def arrived() -> bool:
            return arrival(self.telemetry, self.clock.now())

        self._wait_until(arrived, timeout_s, lambda: (
            "fly_to ({:g}, {:g}, {:g} m, yaw {:.3f} rad): still {:.2f} m and {:.3f} rad away, "
            "moving {:.2f} m/s after {:g} s (mode {})").format(
                north_m, east_m, altitude_m, yaw_rad, *errors(), timeout_s, self.telemetry.mode))
        logger.info("reached (%.2f, %.2f, %.2f m, yaw %.3f)", north_m, east_m, altitude_m, yaw_rad)
        self.hold()

    def start_offboard(self) -> None:
        self._enter_offboard(VelocityTarget(0.0, 0.0, 0.0, 0.0, self.clock.now()))

    def send_velocity_body(self, forward_m_s: float, right_m_s: float, down_m_s: float,
                           yaw_rate_rad_s: float) -> None:
        _require_finite(forward_m_s=forward_m_s, right_m_s=right_m_s, down_m_s=down_m_s,
                        yaw_rate_rad_s=yaw_rate_rad_s)
        if self._stream is None or not isinstance(self._stream.target, VelocityTarget):
            raise FlightControllerError("send_velocity_body() needs start_offboard() first")
        self._set_stream(VelocityTarget(forward_m_s, right_m_s, down_m_s, yaw_rate_rad_s,
                                         self.clock.now()))

    def hold(self) -> None:
        personality = self._need_personality()
        if personality.hold_by_position_target:
            # ArduCopter LOITER takes climb rate and drift from the RC sticks; GUIDED with a
            # position target at the current pose holds without RC and never times out.
            pose = self.telemetry.pose
            if pose is None:
                raise FlightControllerError("hold needs a position estimate, none received yet")
            self._set_stream(PositionTarget(pose.north_m, pose.east_m, pose.down_m, pose.yaw_rad))
            self._set_mode(personality.hold_mode)
            return
        self._set_mode(personality.hold_mode)  # the stream runs until the switch is confirmed
        self._set_stream(None)

    def land(self) -> None:
        # Zero what is streamed while the mode change is confirmed (by a HEARTBEAT: PX4 sends
        # them at 1 Hz), as the MAVSDK backend does: the last command (the blind descent's
        # 1 m/s down) went on meanwhile, and went stale after 1 s, warning.
        self._zero_velocity_setpoint()
        try:
            self._set_mode(self._need_personality().land_mode)
        except ModeChangeError as exc:
            # Already down and disarmed: the land mode may come and go between two HEARTBEATs
            # (or their loss), and there is nothing left to land.
            if not (exc.result == "ACCEPTED" and self.telemetry.armed is False):
                raise
            logger.info("land: accepted, and the vehicle is already disarmed")
        self._set_stream(None)

    def _fail_safe_applies(self) -> bool:
        return not self._closed and self._target is not None

    def _zero_velocity_setpoint(self) -> None:
        if isinstance(self._stream.target, VelocityTarget):
            self._set_stream(VelocityTarget(0.0, 0.0, 0.0, 0.0, self.clock.now()))

    def _stop_setpoints(self) -> None:
        self._set_stream(None)

    def close(self) -> None:
        if self._closed:
            return
        if self._stream is not None:
            self._stream.set(None, self.clock.now())
        self._closed = True
        self._transport.close()
