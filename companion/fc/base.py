"""The flight-controller interface the landing session codes against, whatever the backend.

Backends (pymavlink now, MAVSDK later) implement the abstract methods; the bounded waiting loop
lives here once. Every wait runs on the :class:`~companion.clock.Clock`: ``poll()`` then
``clock.sleep(tick)`` until a predicate holds or the deadline passes, so in lockstep a wait
advances the simulation and with real hardware it paces on the wall clock.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from types import TracebackType

from companion.clock import Clock
from companion.fc import optical_flow
from companion.fc.bias import GroundVelocity, VelocityBiasObserver
from companion.fc.errors import CommandRejected, FlightControllerTimeout
from companion.fc.telemetry import LandedState, Telemetry

logger = logging.getLogger(__name__)

TRACE = 5  # log level of per-message traffic, below DEBUG
# PX4 refuses to arm with TEMPORARILY_REJECTED for its first seconds after boot, even once its
# pre-arm bit is set (docs/real_autopilots.md): arm() retries that refusal this often ...
ARM_RETRY_S = 0.5
ARM_TIMEOUT_S = 20.0  # ... for this long by default
GROUND_TRUTH_RATE_HZ = 50.0  # asked of a SITL; PX4 and ArduPilot may send it less often


class FlightController(ABC):
    """One autopilot (PX4 or ArduPilot) behind one link.

    Call ``poll()`` regularly (every few tens of milliseconds) between the other calls: it
    drains telemetry and keeps the setpoint stream and the companion's HEARTBEAT going. Used as
    a context manager, an exception inside the block triggers ``fail_safe()`` before ``close()``.
    """

    def __init__(self, clock: Clock, poll_interval_s: float) -> None:
        if not poll_interval_s > 0:
            raise ValueError(f"poll_interval_s must be > 0, got {poll_interval_s}")
        self.clock = clock
        self.poll_interval_s = poll_interval_s
        # the autopilot's velocity-estimate error, added to setpoints (companion/fc/bias.py)
        self._bias = VelocityBiasObserver()

    @property
    @abstractmethod
    def autopilot(self) -> str:
        """``"px4"`` or ``"ardupilot"``, from the first HEARTBEAT (NotConnectedError before)."""

    @property
    @abstractmethod
    def telemetry(self) -> Telemetry:
        """The latest telemetry, with the clock time each part was received."""

    @property
    @abstractmethod
    def local_port(self) -> int | None:
        """The local UDP port of a udpin:// or udpout:// link, None for TCP and serial."""

    def observe_ground_velocity(self, measured: GroundVelocity) -> None:
        """The vehicle's true velocity, as the companion's camera measured it: the velocity-bias
        correction takes it over the autopilot's position estimate (companion/fc/bias.py)."""
        self._bias.update_ground_velocity(measured)
        self._share_ground_velocity(measured)

    def true_velocity_ned(self) -> tuple[float, float] | None:
        """The horizontal velocity (north, east, m/s) the vehicle really has, as well as the
        companion knows it: the autopilot's estimate less the error measured in it
        (companion/fc/bias.py); None before any velocity telemetry."""
        velocity = self.telemetry.velocity_ned_m_s
        if velocity is None:
            return None
        north_error, east_error, _ = self._bias.bias_ned
        return velocity[0] - north_error, velocity[1] - east_error

    def _share_ground_velocity(self, measured: GroundVelocity) -> None:
        """Pass the camera's measurement on, as OPTICAL_FLOW_RAD, to an autopilot that fuses it
        (PX4; ArduPilot only when set up for a MAVLink flow sensor, FLOW_TYPE 5, which the
        companion does not do): companion/fc/optical_flow.py."""
        pose = self.telemetry.pose
        if pose is None or not self._fuses_optical_flow:
            return
        fields = optical_flow.flow_fields(measured, pose.yaw_rad)
        if fields is not None:
            self._send_optical_flow(fields)

    @property
    def _fuses_optical_flow(self) -> bool:
        """Whether the connected autopilot fuses the companion's OPTICAL_FLOW_RAD."""
        return False

    def _send_optical_flow(self, fields: dict[str, float | int]) -> None:
        """Send OPTICAL_FLOW_RAD with ``fields`` (a backend whose autopilot fuses it)."""

    def record_mavlink(self, sink: Callable[[bytes], None] | None) -> bool:
        """Show every MAVLink packet sent and received to ``sink`` (None: stop); False when
        this backend cannot (MAVSDK's server owns its link)."""
        return False

    @abstractmethod
    def connect(self, timeout_s: float = 10.0) -> None:
        """Wait for an autopilot's HEARTBEAT, detect its flavour, request telemetry streams."""

    @abstractmethod
    def poll(self) -> None:
        """Handle everything received so far without blocking; send what is due."""

    @abstractmethod
    def wait_ready(self, timeout_s: float = 60.0, *, need_rangefinder: bool = False) -> None:
        """Wait for a position estimate, attitude, pre-arm checks (and rangefinder messages)."""

    def arm(self, timeout_s: float = ARM_TIMEOUT_S) -> None:
        """Arm (in the mode the autopilot arms in). A refusal the autopilot calls temporary
        (still initialising) is retried every ``ARM_RETRY_S`` until ``timeout_s`` has passed;
        then, or at any other refusal, CommandRejected names the result and what the
        autopilot last said (STATUSTEXT)."""
        if not timeout_s >= 0:
            raise ValueError(f"timeout_s must be >= 0, got {timeout_s}")
        self.autopilot  # noqa: B018 - NotConnectedError before connect()
        if self.telemetry.armed:
            return
        deadline = self.clock.now() + timeout_s
        tries = 0
        while True:
            tries += 1
            try:
                self._arm_once()
                return
            except CommandRejected as exc:
                temporary = exc.result in self._temporary_arm_refusals
                if not temporary or self.clock.now() + ARM_RETRY_S > deadline:
                    raise self._explained(exc, tries) from exc
                logger.info("arming refused (%s), retrying in %g s", exc.result, ARM_RETRY_S)
            end = self.clock.now() + ARM_RETRY_S
            while self.clock.now() < end:
                self.poll()
                self.clock.sleep(self.poll_interval_s)

    def _explained(self, exc: CommandRejected, tries: int) -> CommandRejected:
        """``exc`` with the number of tries and the autopilot's last STATUSTEXT added."""
        text = exc.text + (f"; {tries} tries" if tries > 1 else "") + self._last_said()
        return CommandRejected(exc.command, exc.command_id, exc.result, exc.result_code, text)

    def _last_said(self, since_s: float = -math.inf) -> str:
        """"; the autopilot last said: '...'" if a STATUSTEXT came at ``since_s`` or later, else
        "": what a refusal or a wait that timed out is explained by (PX4: "Preflight Fail: No
        valid data from Baro 0" when SIH's sensors stopped in a take-off)."""
        tel = self.telemetry
        if tel.status_text is None or (tel.status_text_time_s or -math.inf) < since_s:
            return ""
        return f"; the autopilot last said: {tel.status_text!r}"

    # Refusals of COMPONENT_ARM_DISARM worth retrying (the backend's result names).
    _temporary_arm_refusals: frozenset[str] = frozenset({"TEMPORARILY_REJECTED"})

    @abstractmethod
    def _arm_once(self) -> None:
        """One arming request (after switching to the arm mode where one is needed), confirmed
        from telemetry; CommandRejected when refused."""

    @abstractmethod
    def disarm(self) -> None: ...

    @abstractmethod
    def request_ground_truth(self, rate_hz: float = GROUND_TRUTH_RATE_HZ) -> None:
        """Ask a SITL for the simulated body's true state (``telemetry.ground_truth``:
        HIL_STATE_QUATERNION from PX4, SIM_STATE from ArduPilot). A flight controller that has
        none refuses or stays silent; that is not an error."""

    @abstractmethod
    def takeoff(self, altitude_m: float, timeout_s: float = 30.0) -> None:
        """Climb to ``altitude_m`` above the take-off point (the vehicle must be armed)."""

    @abstractmethod
    def fly_to(self, north_m: float, east_m: float, altitude_m: float, yaw_rad: float,
               timeout_s: float = 30.0) -> None:
        """Fly to a local NED position (altitude up) and yaw, then hold there."""

    @abstractmethod
    def start_offboard(self) -> None:
        """Stream zero-velocity setpoints, then switch to the offboard mode (HEARTBEAT-confirmed)."""

    @abstractmethod
    def send_velocity_body(self, forward_m_s: float, right_m_s: float, down_m_s: float,
                           yaw_rate_rad_s: float) -> None:
        """Body-frame (FRD, yaw-relative) velocity and yaw rate (clockwise positive)."""

    @abstractmethod
    def hold(self) -> None: ...

    @abstractmethod
    def land(self) -> None: ...

    def wait_landed(self, timeout_s: float = 60.0) -> None:
        """Wait for touchdown and disarm (FlightControllerTimeout says where the vehicle is)."""
        self.autopilot  # noqa: B018 - NotConnectedError before connect()

        def landed() -> bool:
            tel = self.telemetry
            return tel.armed is False and tel.landed_state in (LandedState.ON_GROUND,
                                                               LandedState.UNDEFINED)

        self._wait_until(landed, timeout_s, lambda: (
            f"not landed after {timeout_s:g} s: altitude {self._altitude():.2f} m, "
            f"{'armed' if self.telemetry.armed else 'disarmed'}, mode {self.telemetry.mode}, "
            f"landed state {self.telemetry.landed_state.name}"))
        logger.info("landed and disarmed")

    def _altitude(self) -> float:
        """Altitude from telemetry, -inf before any position arrived."""
        pose = self.telemetry.pose
        return -math.inf if pose is None else pose.altitude_m

    def stop_setpoint_stream(self) -> None:
        """Stop sending setpoints at all and leave the mode as it is, so the autopilot's own
        setpoint-loss failsafe takes over (companion/fidelity measures it). Not for landings:
        ``hold()`` is the safe stop."""
        self.autopilot  # noqa: B018 - NotConnectedError before connect()
        self._stop_setpoints()

    def fail_safe(self) -> None:
        """Best effort, never raises: zero the velocity, then hold (or land, per the backend's
        ``fail_safe_action``); on the ground just stop the setpoints."""
        if not self._fail_safe_applies():
            return
        try:
            self._zero_velocity_setpoint()
            tel = self.telemetry
            if not tel.armed or tel.landed_state == LandedState.ON_GROUND:
                self._stop_setpoints()
                return
            if self._fail_safe_action == "hold":
                try:
                    self.hold()
                    logger.warning("fail-safe: holding")
                    return
                except Exception as exc:  # the land attempt below is the fallback
                    logger.warning("fail-safe: hold failed (%s), landing", exc)
            self.land()
            logger.warning("fail-safe: landing")
        except Exception as exc:  # best effort by contract: report, never raise
            logger.error("fail-safe could not command the vehicle: %s", exc)

    # Hooks of fail_safe(): what each backend means by them.
    _fail_safe_action: str = "hold"

    @abstractmethod
    def _fail_safe_applies(self) -> bool:
        """False when there is nothing to make safe (closed, never connected)."""

    @abstractmethod
    def _zero_velocity_setpoint(self) -> None:
        """If a velocity setpoint is being streamed, stream zero instead."""

    @abstractmethod
    def _stop_setpoints(self) -> None:
        """Stop streaming setpoints (on the ground)."""

    @abstractmethod
    def close(self) -> None: ...

    def __enter__(self) -> "FlightController":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is not None:
            self.fail_safe()
        self.close()

    def _wait_until(self, done: Callable[[], bool], timeout_s: float,
                    describe: Callable[[], str]) -> None:
        """Poll until ``done()``; past the deadline raise FlightControllerTimeout(describe())."""
        if not timeout_s >= 0:
            raise ValueError(f"timeout_s must be >= 0, got {timeout_s}")
        started = self.clock.now()
        deadline = started + timeout_s
        while True:
            self.poll()
            if done():
                return
            if self.clock.now() >= deadline:
                raise FlightControllerTimeout(describe() + self._last_said(started))
            self.clock.sleep(self.poll_interval_s)
