"""The flight-controller client on MAVSDK (4.x, in-process asyncio API), PX4 and ArduCopter.

MAVSDK runs on one asyncio loop in a background thread (:class:`LoopThread`); every ABC method
submits coroutines to it and waits for them, each wait bounded. While a MAVSDK call is in
flight the caller keeps stepping the :class:`~companion.clock.Clock`, so in lockstep the
built-in vehicle keeps running (faster than real time, which MAVSDK, whose own timeouts run on
the wall clock, sees like a SITL speed factor, capped by ``max_speed_factor``).

Setpoints fail closed. MAVSDK's offboard plugin re-sends the last setpoint by itself at 20 Hz
(wall clock) for as long as offboard is active, whether or not anybody renews it. So the
client (a) renews the current target itself on the injected clock from ``poll()``, replacing a
velocity target nobody renewed for ``setpoint_timeout_s`` by zero velocity, (b) runs a watchdog
on the loop thread that hands MAVSDK that zero even if the caller's thread stalls, (c) holds
with ``Offboard.stop`` on PX4 (which also ends MAVSDK's re-sending) and with a position target
at the current pose on ArduCopter (a re-sent place, never a velocity), and (d) zeroes the
setpoint before ``land()``, so a re-sent setpoint is never a moving one. See
docs/mavsdk_backend.md.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import logging
import math
import threading
import time
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from mavsdk.asyncio import Autopilot, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
from mavsdk.asyncio.plugins.mavlink_direct import (MavlinkDirectAsync, MavlinkDirectError,
                                                   MavlinkMessage)
from mavsdk.asyncio.plugins.offboard import (OffboardAsync, OffboardError, PositionNedYaw,
                                             VelocityNedYaw,
                                             VelocityBodyYawspeed)
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from companion.clock import Clock
from companion.fc import optical_flow
from companion.fc.base import GROUND_TRUTH_RATE_HZ, TRACE, FlightController
from companion.fc.errors import (FlightControllerConnectionError, FlightControllerError,
                                 FlightControllerTimeout, ModeChangeError, NotConnectedError)
from companion.fc.ground_truth import GROUND_TRUTH_MESSAGES
from companion.fc.mavsdk_backend.feed import TelemetryFeed
from companion.fc.mavsdk_backend.results import command_error, mode_error
from companion.fc.mavsdk_backend.runner import LoopThread
from companion.fc.pymavlink_backend.client import _require_finite
from companion.fc.pymavlink_backend.personality import ArduCopter, Personality, Px4
from companion.fc.pymavlink_backend.stream import Arrival, PositionTarget, VelocityTarget
from companion.fc.telemetry import LandedState, Telemetry
from sitl.pose import wrap_angle

logger = logging.getLogger(__name__)

T = TypeVar("T")
Target = VelocityTarget | PositionTarget

# Mode names and hold strategy per autopilot, shared with the pymavlink backend.
PERSONALITIES: dict[Autopilot, type[Personality]] = {Autopilot.PX4: Px4,
                                                     Autopilot.ARDUPILOT: ArduCopter}
# ArduPilot streams only HEARTBEAT until asked (rates follow PX4's onboard link)
ARDUPILOT_RATES_HZ = {"position_velocity_ned": 30.0, "attitude_quaternion": 50.0,
                      "position": 10.0, "distance_sensor": 10.0, "landed_state": 5.0,
                      "health": 2.0}
_TAKEOFF_DONE_M_S = 0.1   # vertical speed below which the autopilot's own takeoff has ended
_TAKEOFF_MIN_M = 1.0
_WATCHDOG_PERIOD_S = 0.1  # wall clock: how soon a stalled caller's setpoint is zeroed
_PACE_SLACK_S = 0.5       # behind real time by more than this: start pacing afresh
_ZERO = VelocityTarget(0.0, 0.0, 0.0, 0.0, 0.0)
_ANNOUNCE_PERIOD_S = 1.0  # the camera's flow sensor, announced while disarmed (optical_flow.py)
MAV_CMD_SET_MESSAGE_INTERVAL = 511


class MavsdkFlightController(FlightController):
    """PX4 or ArduCopter through MAVSDK (see docs/mavsdk_backend.md for the options)."""

    def __init__(self, runner: LoopThread, mavsdk: Mavsdk, clock: Clock, *, name: str,
                 local_port: int | None,
                 setpoint_rate_hz: float = 20.0,
                 setpoint_timeout_s: float = 1.0,
                 offboard_warmup_s: float = 1.0,
                 call_timeout_s: float = 10.0,
                 mode_timeout_s: float = 4.0,
                 poll_interval_s: float = 0.02,
                 fresh_s: float = 1.0,
                 position_tolerance_m: float = 0.3,
                 yaw_tolerance_rad: float = 0.05,
                 settle_s: float = 1.0,
                 altitude_tolerance_m: float = 0.3,
                 max_speed_factor: float = 10.0,
                 fail_safe_action: str = "hold",
                 compensate_velocity_bias: bool = True) -> None:
        super().__init__(clock, poll_interval_s)
        _require_finite(True, setpoint_rate_hz=setpoint_rate_hz,
                        setpoint_timeout_s=setpoint_timeout_s, offboard_warmup_s=offboard_warmup_s,
                        call_timeout_s=call_timeout_s, mode_timeout_s=mode_timeout_s,
                        fresh_s=fresh_s, position_tolerance_m=position_tolerance_m,
                        yaw_tolerance_rad=yaw_tolerance_rad,
                        settle_s=settle_s,
                        altitude_tolerance_m=altitude_tolerance_m,
                        max_speed_factor=max_speed_factor)
        if fail_safe_action not in ("hold", "land"):
            raise ValueError(f"fail_safe_action must be 'hold' or 'land', got {fail_safe_action!r}")
        self._runner = runner
        self._mavsdk = mavsdk
        self._name = name
        self._local_port = local_port
        self._period_s = 1.0 / setpoint_rate_hz
        self._setpoint_timeout_s = setpoint_timeout_s
        self._warmup_s = offboard_warmup_s
        self._call_timeout_s = call_timeout_s
        self._mode_timeout_s = mode_timeout_s
        self._fresh_s = fresh_s
        self._position_tolerance_m = position_tolerance_m
        self._yaw_tolerance_rad = yaw_tolerance_rad
        self._settle_s = settle_s
        self._altitude_tolerance_m = altitude_tolerance_m
        self._max_speed = max_speed_factor
        self._fail_safe_action = fail_safe_action

        self._compensate = compensate_velocity_bias
        self._personality: Personality | None = None
        self._feed: TelemetryFeed | None = None
        self._action: ActionAsync | None = None
        self._offboard: OffboardAsync | None = None
        self._direct: MavlinkDirectAsync | None = None
        self._system_id = 1
        self._following_ground_truth = False
        self._tasks: list[asyncio.Task] = []
        # The target streamed to the autopilot, shared with the loop thread's watchdog.
        self._target_lock = threading.Lock()
        self._target: Target | None = None
        self._last_sent_s = -math.inf
        self._last_announced_s = -math.inf
        self._stale_reported = False
        self._pace_origin: tuple[float, float] | None = None  # (wall, clock) pacing reference
        self._closed = False

    # ---- state ---------------------------------------------------------------------------

    @property
    def autopilot(self) -> str:
        return self._need_connected().name

    @property
    def telemetry(self) -> Telemetry:
        return self._feed.telemetry if self._feed is not None else Telemetry()

    @property
    def local_port(self) -> int | None:
        return self._local_port

    def _need_connected(self) -> Personality:
        if self._closed:
            raise NotConnectedError(f"the link to {self._name} is closed")
        if self._personality is None:
            raise NotConnectedError(f"not connected to {self._name}: call connect() first")
        return self._personality

    # ---- waiting on MAVSDK -----------------------------------------------------------------

    def _await(self, coro: Coroutine[Any, Any, T], what: str,
               clock_timeout_s: float | None = None) -> T:
        """Run ``coro`` on the loop; step the clock until it is done (wall-bounded)."""
        future = self._runner.submit(coro)
        wall_deadline = time.monotonic() + self._call_timeout_s
        clock_deadline = None if clock_timeout_s is None else self.clock.now() + clock_timeout_s
        while not future.done():
            if time.monotonic() >= wall_deadline or (
                    clock_deadline is not None and self.clock.now() >= clock_deadline):
                future.cancel()
                limit = (f"{clock_timeout_s:g} s" if clock_deadline is not None
                         and self.clock.now() >= clock_deadline
                         else f"{self._call_timeout_s:g} s of wall time")
                raise FlightControllerTimeout(f"{what}: MAVSDK did not finish within {limit}")
            self.clock.sleep(self.poll_interval_s)  # in lockstep the vehicle runs meanwhile
            self._service()
            self._pace(future)
        return future.result()

    def _pace(self, future: concurrent.futures.Future | None = None) -> None:
        """Keep a lockstep clock within ``max_speed_factor`` x real time (no-op on wall time)."""
        wall, now = time.monotonic(), self.clock.now()
        if self._pace_origin is None:
            self._pace_origin = (wall, now)
            return
        wall0, now0 = self._pace_origin
        ahead = (now - now0) / self._max_speed - (wall - wall0)
        if ahead > 0:
            if future is not None:
                concurrent.futures.wait([future], timeout=ahead)
            else:
                time.sleep(ahead)
        elif ahead < -_PACE_SLACK_S or now < now0:
            self._pace_origin = (wall, now)

    def poll(self) -> None:
        if self._closed:
            raise NotConnectedError(f"the link to {self._name} is closed")
        self._service()
        self._pace()

    # ---- setpoints -------------------------------------------------------------------------

    def _effective(self, target: Target, now: float) -> Target:
        """The target to send: a moving velocity nobody renewed in time becomes zero."""
        if (isinstance(target, VelocityTarget) and target.moving
                and now - target.given_s > self._setpoint_timeout_s):
            if not self._stale_reported:
                logger.warning("no new velocity setpoint for %.2f s: streaming zero velocity",
                               now - target.given_s)
                self._stale_reported = True
            return _ZERO
        return target

    def _setpoint_coro(self, target: Target) -> Coroutine[Any, Any, Any]:
        """The MAVSDK call for ``target``, with the autopilot's velocity-estimate error added
        (companion/fc/bias.py): to a velocity, or as a position's velocity feed-forward."""
        pose = self.telemetry.pose
        active = self._compensate and pose is not None
        if isinstance(target, VelocityTarget):
            cf, cr, cd = self._bias.body(pose.yaw_rad) if active else (0.0, 0.0, 0.0)
            return self._offboard.set_velocity_body(VelocityBodyYawspeed(
                target.forward_m_s + cf, target.right_m_s + cr, target.down_m_s + cd,
                math.degrees(target.yaw_rate_rad_s)))
        yaw_deg = math.degrees(target.yaw_rad)
        vn, ve, vd = self._bias.correction_ned() if active else (0.0, 0.0, 0.0)
        return self._offboard.set_position_velocity_ned(
            PositionNedYaw(target.north_m, target.east_m, target.down_m, yaw_deg),
            VelocityNedYaw(vn, ve, vd, yaw_deg))

    def _send(self, now: float, wait: bool) -> None:
        with self._target_lock:
            target = self._target
            if target is None:
                return
            coro = self._setpoint_coro(self._effective(target, now))
        self._last_sent_s = now
        logger.log(TRACE, "setpoint %s", target)
        future = self._runner.submit(coro)
        if wait:
            try:
                future.result(timeout=self._call_timeout_s)
            except OffboardError as exc:
                raise FlightControllerError(f"MAVSDK refused the setpoint: {exc}") from exc
            except concurrent.futures.TimeoutError as exc:
                raise FlightControllerTimeout(
                    f"MAVSDK took over {self._call_timeout_s:g} s to take a setpoint") from exc
        else:
            future.add_done_callback(_log_failed_send)

    def _set_target(self, target: Target) -> None:
        """Stream ``target`` from now on (handed to MAVSDK at once)."""
        with self._target_lock:
            self._target = target
            self._stale_reported = False
        self._send(self.clock.now(), wait=True)

    def _service(self) -> None:
        self._bias.update(self.telemetry)
        now = self.clock.now()
        if self._target is not None and now - self._last_sent_s >= self._period_s:
            self._send(now, wait=False)
        if (self._fuses_optical_flow and self.telemetry.armed is False
                and now - self._last_announced_s >= _ANNOUNCE_PERIOD_S):
            self._last_announced_s = now
            self._send_optical_flow(optical_flow.announcement(now))

    @property
    def _fuses_optical_flow(self) -> bool:
        return self._personality is not None and self._personality.fuses_optical_flow

    def _send_optical_flow(self, fields: dict[str, float | int]) -> None:
        """Through MAVSDK's MavlinkDirect plugin (MAVSDK has no flow call of its own), without
        waiting for it (a failure is logged)."""
        message = MavlinkMessage(message_name="OPTICAL_FLOW_RAD", fields_json=json.dumps(fields))
        self._runner.submit(self._direct.send_message(message)).add_done_callback(
            _log_failed_send)

    async def _watchdog(self) -> None:
        """On the loop thread: once nobody renews the velocity target, hand MAVSDK a zero (what
        it re-sends by itself from then on), even while the caller's thread is stuck."""
        while True:
            await asyncio.sleep(_WATCHDOG_PERIOD_S)
            with self._target_lock:
                target = self._target
                if not (isinstance(target, VelocityTarget)
                        and self.clock.now() - target.given_s > self._setpoint_timeout_s):
                    continue
                coro = self._setpoint_coro(_ZERO)
            try:
                await coro
            except OffboardError as exc:
                logger.error("watchdog could not zero the setpoint: %s", exc)

    # ---- connection ------------------------------------------------------------------------

    def connect(self, timeout_s: float = 10.0) -> None:
        if self._closed:
            raise NotConnectedError(f"the link to {self._name} is closed")
        if self._personality is not None:
            return
        try:
            system = self._await(self._mavsdk.first_autopilot(timeout_s=-1.0), "connect",
                                 clock_timeout_s=timeout_s)
        except FlightControllerTimeout as exc:
            raise FlightControllerTimeout(
                f"no autopilot HEARTBEAT on {self._name} within {timeout_s:g} s") from exc
        if system is None:
            raise FlightControllerConnectionError(f"MAVSDK closed the link to {self._name}")
        autopilot = self._await(system.autopilot_type(), "autopilot type")
        if autopilot not in PERSONALITIES:
            raise FlightControllerConnectionError(
                f"the MAVSDK backend flies PX4 and ArduPilot; {self._name} is {autopilot.name} "
                "(use --fc-backend pymavlink to try the generic MAVLink client)")
        personality = PERSONALITIES[autopilot]()
        self._feed = TelemetryFeed(self.clock, personality.name)
        try:
            telemetry = self._await(self._attach(system), "subscribe to telemetry")
        except BaseException:
            self._feed = None
            raise
        if personality.needs_stream_requests:
            self._request_streams(telemetry)
        self._personality = personality
        self._bias.flown_on_position = personality.flies_velocity_on_position
        logger.info("connected to %s on %s through MAVSDK", personality.name, self._name)

    def _request_streams(self, telemetry: TelemetryAsync) -> None:
        for stream, hz in ARDUPILOT_RATES_HZ.items():
            try:
                self._await(getattr(telemetry, f"set_rate_{stream}")(hz), f"set_rate_{stream}")
            except Exception as exc:  # noqa: BLE001 - a missing stream shows in wait_ready
                # MAVSDK's health rate covers several messages: UNSUPPORTED for one is normal
                logger.info("stream %s at %g Hz not (fully) set up: %s", stream, hz, exc)

    async def _attach(self, system: Any) -> TelemetryAsync:
        telemetry = TelemetryAsync(system)
        self._action = ActionAsync(system)
        self._offboard = OffboardAsync(system)
        self._direct = MavlinkDirectAsync(system)
        self._system_id = await system.get_system_id()
        # asyncio keeps only weak references to tasks: hold them, or they vanish mid-flight
        self._tasks = [*self._feed.start(telemetry), asyncio.get_running_loop().create_task(
            self._watchdog(), name="mavsdk-setpoint-watchdog")]
        return telemetry

    def request_ground_truth(self, rate_hz: float = GROUND_TRUTH_RATE_HZ) -> None:
        _require_finite(True, rate_hz=rate_hz)
        name, message_id = GROUND_TRUTH_MESSAGES[self._need_connected().name]
        # MAVSDK has no telemetry call for it: its MavlinkDirect plugin subscribes to the
        # message by name and sends the SET_MESSAGE_INTERVAL.
        request = MavlinkMessage(message_name="COMMAND_LONG", fields_json=json.dumps({
            "target_system": self._system_id, "target_component": 1,
            "command": MAV_CMD_SET_MESSAGE_INTERVAL, "confirmation": 0,
            "param1": message_id, "param2": 1e6 / rate_hz, "param3": 0, "param4": 0,
            "param5": 0, "param6": 0, "param7": 0}))
        try:
            ack = self._await(self._follow_and_request(name, request), f"ground truth ({name})")
        except (FlightControllerError, MavlinkDirectError) as exc:
            logger.info("no ground truth (%s) from %s: %s", name, self._name, exc)
            return
        result = json.loads(ack.fields_json or "{}").get("result")
        if result != 0:
            logger.info("no ground truth (%s) from %s: SET_MESSAGE_INTERVAL result %s", name,
                        self._name, result)

    async def _follow_and_request(self, name: str, request: MavlinkMessage) -> MavlinkMessage:
        if not self._following_ground_truth:
            self._following_ground_truth = True
            self._tasks.append(asyncio.get_running_loop().create_task(
                self._feed.follow_ground_truth(self._direct, name), name="mavsdk-ground-truth"))
        return await self._direct.send_command(request)

    def wait_ready(self, timeout_s: float = 60.0, *, need_rangefinder: bool = False) -> None:
        personality = self._need_connected()

        def missing() -> list[str]:
            tel, now = self.telemetry, self.clock.now()

            def stale(t: float | None) -> bool:
                return t is None or now - t > self._fresh_s

            items = []
            if stale(tel.position_time_s):
                items.append("a position estimate (position_velocity_ned)")
            if stale(tel.attitude_time_s):
                items.append("attitude (attitude_quaternion)")
            if tel.armed is None:
                items.append("the arming state (HEARTBEAT)")
            if tel.prearm_ok is not True:
                items.append("passing pre-arm checks (health.is_armable)")
            if need_rangefinder and stale(tel.distance_time_s):
                items.append("downward rangefinder messages (distance_sensor)")
            return items

        self._wait_until(lambda: not missing(), timeout_s, lambda: (
            f"{personality.name} not ready after {timeout_s:g} s: still waiting for "
            + ", ".join(missing())))

    # ---- commands --------------------------------------------------------------------------

    def _action_call(self, command: str, coro: Coroutine[Any, Any, Any]) -> None:
        try:
            self._await(coro, command)
        except ActionError as exc:
            raise command_error(command, exc) from exc

    def _confirm(self, done: Callable[[], bool], what: str) -> None:
        self._wait_until(done, self._mode_timeout_s, lambda: (
            f"{what} was accepted but telemetry did not show it within {self._mode_timeout_s:g} s "
            f"(mode {self.telemetry.mode}, {'armed' if self.telemetry.armed else 'disarmed'})"))

    def _confirm_mode(self, mode: str) -> None:
        try:
            self._wait_until(lambda: self.telemetry.mode == mode, self._mode_timeout_s, str)
        except FlightControllerTimeout as exc:
            raise ModeChangeError(
                mode, self.telemetry.mode, "ACCEPTED",
                f"the mode did not appear in HEARTBEAT within {self._mode_timeout_s:g} s") from exc
        logger.info("mode %s", mode)

    # MAVSDK reports PX4's TEMPORARILY_REJECTED as COMMAND_DENIED.
    _temporary_arm_refusals = frozenset({"COMMAND_DENIED", "TEMPORARILY_REJECTED"})

    def _arm_once(self) -> None:
        self._need_connected()
        self._action_call("COMPONENT_ARM_DISARM", self._action.arm())
        self._confirm(lambda: self.telemetry.armed is True, "arming")
        logger.info("armed")

    def disarm(self) -> None:
        self._need_connected()
        if self.telemetry.armed is False:
            return
        self._action_call("COMPONENT_ARM_DISARM", self._action.disarm())
        self._confirm(lambda: self.telemetry.armed is False, "disarming")
        logger.info("disarmed")

    def takeoff(self, altitude_m: float, timeout_s: float = 30.0) -> None:
        self._need_connected()
        _require_finite(True, altitude_m=altitude_m)
        if not self.telemetry.armed:
            raise FlightControllerError("takeoff needs an armed vehicle: call arm() first")
        deadline = self.clock.now() + timeout_s
        goal = altitude_m - self._altitude_tolerance_m
        self._action_call("NAV_TAKEOFF", self._action.takeoff())

        def climbed() -> bool:
            # The autopilot climbs to its own takeoff altitude (PX4 MIS_TAKEOFF_ALT 2.5 m,
            # MAVSDK's 2 m for ArduPilot) and stops there.
            tel = self.telemetry
            vz = tel.velocity_ned_m_s[2] if tel.velocity_ned_m_s else math.inf
            return self._altitude() >= goal or (
                tel.landed_state == LandedState.IN_AIR and self._altitude() > _TAKEOFF_MIN_M
                and abs(vz) < _TAKEOFF_DONE_M_S)

        self._wait_until(climbed, timeout_s, lambda: (
            f"takeoff to {altitude_m:g} m: at {self._altitude():.2f} m after {timeout_s:g} s "
            f"(mode {self.telemetry.mode})"))
        if self._altitude() < goal:  # the rest of the climb: offboard, straight up
            pose = self.telemetry.pose
            self._fly_position(PositionTarget(pose.north_m, pose.east_m, -altitude_m, pose.yaw_rad),
                               max(0.0, deadline - self.clock.now()),
                               lambda: abs(self._altitude() - altitude_m)
                               <= self._altitude_tolerance_m,
                               f"takeoff to {altitude_m:g} m")
            self.hold()
        logger.info("took off to %.2f m", self._altitude())

    def _enter_offboard(self, target: Target) -> None:
        """Start streaming ``target``; switch to OFFBOARD (GUIDED) after the warm-up (confirmed)."""
        offboard_mode = self._need_connected().offboard_mode
        self._set_target(target)
        if self.telemetry.mode == offboard_mode:
            return
        start = self.clock.now()
        # PX4 accepts OFFBOARD only after it has seen the stream for a while
        self._wait_until(lambda: self.clock.now() - start >= self._warmup_s, self._warmup_s + 1.0,
                         str)
        try:
            try:
                self._await(self._offboard.start(), "start offboard")
            except OffboardError as exc:
                raise mode_error(offboard_mode, self.telemetry.mode, exc) from exc
            self._confirm_mode(offboard_mode)
        except FlightControllerError:
            self._stop_offboard_quietly()
            raise

    def _fly_position(self, target: PositionTarget, timeout_s: float,
                      arrived: Callable[[], bool], what: str) -> None:
        self._enter_offboard(target)
        self._wait_until(arrived, timeout_s, lambda: f"{what}: {self._position_error(target)}")

    def _position_error(self, target: PositionTarget) -> str:
        distance, yaw_error, speed = target.errors(self.telemetry)
        return (f"still {distance:.2f} m and {yaw_error:.3f} rad away, moving {speed:.2f} m/s "
                f"(mode {self.telemetry.mode})")

    def fly_to(self, north_m: float, east_m: float, altitude_m: float, yaw_rad: float,
               timeout_s: float = 30.0) -> None:
        _require_finite(north_m=north_m, east_m=east_m, yaw_rad=yaw_rad)
        _require_finite(True, altitude_m=altitude_m)
        target = PositionTarget(north_m, east_m, -altitude_m, wrap_angle(yaw_rad))

        arrival = Arrival(target, self._position_tolerance_m, self._yaw_tolerance_rad,
                          self._settle_s)

        def arrived() -> bool:
            return arrival(self.telemetry, self.clock.now())

        self._fly_position(target, timeout_s, arrived,
                           f"fly_to ({north_m:g}, {east_m:g}, {altitude_m:g} m, yaw "
                           f"{yaw_rad:.3f} rad) after {timeout_s:g} s")
        logger.info("reached (%.2f, %.2f, %.2f m, yaw %.3f)", north_m, east_m, altitude_m, yaw_rad)
        self.hold()

    def start_offboard(self) -> None:
        self._enter_offboard(VelocityTarget(0.0, 0.0, 0.0, 0.0, self.clock.now()))

    def send_velocity_body(self, forward_m_s: float, right_m_s: float, down_m_s: float,
                           yaw_rate_rad_s: float) -> None:
        _require_finite(forward_m_s=forward_m_s, right_m_s=right_m_s, down_m_s=down_m_s,
                        yaw_rate_rad_s=yaw_rate_rad_s)
        if not isinstance(self._target, VelocityTarget):
            raise FlightControllerError("send_velocity_body() needs start_offboard() first")
        self._set_target(VelocityTarget(forward_m_s, right_m_s, down_m_s, yaw_rate_rad_s,
                                        self.clock.now()))

    def _stop_offboard_quietly(self) -> None:
        """Our stream off and MAVSDK's re-sending stopped (best effort, for error paths)."""
        with self._target_lock:
            self._target = None
        try:
            self._await(self._offboard.stop(), "stop offboard")
        except (OffboardError, FlightControllerError) as exc:
            logger.warning("could not stop offboard: %s", exc)

    def hold(self) -> None:
        personality = self._need_connected()
        if personality.hold_by_position_target:
            # ArduCopter: MAVSDK's Hold (LOITER/BRAKE) takes its cue from RC sticks, and the
            # built-in vehicle refuses it; GUIDED with a position target at the current pose
            # holds without RC. What MAVSDK re-sends is then that place, never a velocity.
            pose = self.telemetry.pose
            if pose is None:
                raise FlightControllerError("hold needs a position estimate, none received yet")
            self._enter_offboard(PositionTarget(pose.north_m, pose.east_m, pose.down_m,
                                                pose.yaw_rad))
            return
        if self._target is not None or self.telemetry.mode == personality.offboard_mode:
            # Offboard.stop: MAVSDK stops re-sending the setpoint, then asks for Hold
            with self._target_lock:
                self._target = None
            try:
                self._await(self._offboard.stop(), "stop offboard")
            except OffboardError as exc:
                raise mode_error(personality.hold_mode, self.telemetry.mode, exc) from exc
        else:
            try:
                self._await(self._action.hold(), "hold")
            except ActionError as exc:
                raise mode_error(personality.hold_mode, self.telemetry.mode, exc) from exc
        self._confirm_mode(personality.hold_mode)

    def land(self) -> None:
        land_mode = self._need_connected().land_mode
        if isinstance(self._target, VelocityTarget):
            # Offboard.stop would switch to Hold; instead make what MAVSDK keeps re-sending (it
            # does for seconds after LAND) a zero, which the autopilot ignores outside offboard.
            self._set_target(VelocityTarget(0.0, 0.0, 0.0, 0.0, self.clock.now()))
        try:
            self._await(self._action.land(), "land")
        except ActionError as exc:
            raise mode_error(land_mode, self.telemetry.mode, exc) from exc
        self._confirm_mode(land_mode)
        with self._target_lock:
            self._target = None

    def _fail_safe_applies(self) -> bool:
        return not self._closed and self._personality is not None

    def _zero_velocity_setpoint(self) -> None:
        if isinstance(self._target, VelocityTarget):
            self._set_target(VelocityTarget(0.0, 0.0, 0.0, 0.0, self.clock.now()))

    def _stop_setpoints(self) -> None:
        if self._target is not None:
            self._stop_offboard_quietly()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        with self._target_lock:
            self._target = None
        self._runner.close()  # cancels the subscriptions and the watchdog first
        self._mavsdk.destroy()


def _log_failed_send(future: concurrent.futures.Future) -> None:
    if not future.cancelled() and future.exception() is not None:
        logger.warning("a message handed to MAVSDK failed: %s", future.exception())
