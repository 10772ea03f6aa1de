"""SimulatedVehicle: the facade over dynamics, control, commander and the MAVLink endpoint.

Frames: the true pose is in the world frame (NED, the pad's centre at the origin). The
autopilot's local frame (LOCAL_POSITION_NED, setpoints) is the world frame: its origin (the
EKF origin, geodetic ``params.home_lat_deg``/``home_lon_deg``) is the world origin, wherever the
vehicle was put down; ``home`` (default: the origin) is only where it sits after a reset, and
HOME_POSITION reports it. Its position estimate drifts (see params).

Time: ``advance(dt)`` is the lockstep hook: it drains inbound MAVLink, steps the physics at
``physics_rate_hz`` (leftover fractions carry to the next call), and sends the telemetry due
after each step. Same seed and same inbound traffic, same flight. ``run_realtime`` paces the
same loop by the wall clock (times ``speed_factor``).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from types import TracebackType

import numpy as np

from sitl.geo import GeoPoint
from sitl.pose import Pose
from sitl.vehicle.commander import Commander
from sitl.vehicle.control import Controller
from sitl.vehicle.disturbance import GaussMarkov3
from sitl.vehicle.dynamics import Multirotor, euler_from_quaternion
from sitl.vehicle.errors import VehicleConfigError, VehicleStateError
from sitl.vehicle.parameters import ARDUPILOT_PARAMS, PX4_PARAMS, ParamTable
from sitl.vehicle.params import VehicleParams
from sitl.vehicle.personality import personality_named
from sitl.rangefinder import Rangefinder, RangefinderParams
from sitl.vehicle.range_sensor import PX4_SIH_RANGEFINDER
from sitl.vehicle.streams import stream_rates
from sitl.vehicle.transport import TcpServerLink, UdpLink, open_link, parse_link_url

logger = logging.getLogger(__name__)

_IDLE_FRACTION = 0.05       # motor thrust (of max) when armed on the ground: spinning, not lifting
_CLIMB_INTENT_MPS = 0.3     # a landed vehicle leaves idle when asked to climb faster than this
_MAX_REALTIME_LAG_S = 0.5   # real-time loop: drop simulated time rather than burst to catch up
_RANGEFINDER_RATE_HZ = 10.0  # sampled on simulated time, so readings replay whoever asks


class SimulatedVehicle:
    """A multirotor that flies like PX4 (or ArduCopter) and speaks MAVLink 2 about it."""

    def __init__(self, params: VehicleParams | None = None, *, autopilot: str = "px4",
                 mavlink_url: str | None = "udpout:127.0.0.1:14540", seed: int = 0,
                 home: Pose | None = None,
                 stream_rates_hz: Mapping[str, float] | None = None,
                 rangefinder: RangefinderParams | None = None,
                 extra_mavlink_urls: Sequence[str] = ()) -> None:
        self.personality = personality_named(autopilot)
        self.params = params or VehicleParams.for_autopilot(autopilot)
        self.rangefinder_params = rangefinder or PX4_SIH_RANGEFINDER
        # The first link is the companion's (its TCP client starts the real-time clock); more
        # links, as PX4's ground-station link on 14550, carry the same telemetry and commands.
        urls = ([mavlink_url] if mavlink_url is not None else []) + list(extra_mavlink_urls)
        if mavlink_url is None and urls:
            raise VehicleConfigError("extra_mavlink_urls need a mavlink_url")
        self._link_addresses = [parse_link_url(url) for url in urls]
        self._stream_rates = stream_rates(self.personality.name, stream_rates_hz)
        self._seed = int(seed)
        self._h = 1.0 / self.params.physics_rate_hz
        self._range_every = max(1, round(self.params.physics_rate_hz / _RANGEFINDER_RATE_HZ))
        self._alpha = 1.0 - math.exp(-self._h / self.params.motor_time_constant_s)
        self._body = Multirotor(self.params)
        self._controller = Controller(self.params)
        self.commander = Commander(self.params, self.personality)
        self.param_table = ParamTable(PX4_PARAMS if self.personality.name == "px4"
                                      else ARDUPILOT_PARAMS)
        self._endpoints: list = []
        self._links: list[UdpLink | TcpServerLink] = []
        self._trial = 0
        self._steps = 0
        self._requested_s = 0.0
        self.reset(home)

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> "SimulatedVehicle":
        """Open the MAVLink links (if any). Idempotent."""
        if self._link_addresses and not self._endpoints:
            from sitl.vehicle.endpoint import MavlinkEndpoint  # pymavlink only when used

            try:
                for address in self._link_addresses:
                    link = open_link(address)
                    self._links.append(link)
                    self._endpoints.append(MavlinkEndpoint(self, link, self._stream_rates))
                    logger.info("MAVLink %s (local %s:%d), autopilot %s", address,
                                *link.local_address, self.personality.name)
            except OSError:
                self.close()
                raise
        return self

    def close(self) -> None:
        for link in self._links:
            link.close()
        self._links = []
        self._endpoints = []

    def __enter__(self) -> "SimulatedVehicle":
        return self.open()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def reset(self, home: Pose | None = None) -> None:
        """Disarmed on the ground at ``home`` (default: the world origin facing north), boot mode.

        Like PX4 SIH repositioning, not a reboot: simulated time, the MAVLink link and the
        stream rates a client set carry on (pre-arm readiness too). Each reset starts a new
        trial whose random streams depend only on (seed, trial number).
        """
        home = home or Pose()
        if not all(math.isfinite(v) for v in (home.north_m, home.east_m, home.yaw_rad)):
            raise VehicleConfigError(f"home must be finite, got {home}")
        self._home = Pose(home.north_m, home.east_m, 0.0, 0.0, 0.0, home.yaw_rad)
        rng = np.random.default_rng([self._seed, self._trial])
        self._trial += 1
        par = self.params
        self._gust = GaussMarkov3(par.gust_sigma_mps, par.gust_time_constant_s, self._h, rng)
        horizontal = par.velocity_drift_sigma_mps
        self._vel_drift = GaussMarkov3((horizontal, horizontal,
                                        par.vertical_velocity_drift_sigma_mps),
                                       par.velocity_drift_time_constant_s, self._h, rng)
        self._pos_drift = [0.0, 0.0, 0.0]
        self._rangefinder = Rangefinder(self.rangefinder_params, seed=rng)
        wander = par.position_wander_sigma_m
        self._pos_wander = GaussMarkov3((wander, wander, par.vertical_position_wander_sigma_m),
                                        par.position_wander_time_constant_s, self._h, rng)
        self._range: float | None = None
        self._body.reset(home.north_m, home.east_m, home.yaw_rad)
        self._controller.reset(home.yaw_rad)
        self.commander.reset()
        self._est_pos = [0.0, 0.0, 0.0]
        self._est_vel = [0.0, 0.0, 0.0]

    # ------------------------------------------------------------------ state
    @property
    def time_s(self) -> float:
        return self._steps * self._h

    @property
    def pose(self) -> Pose:
        """True pose in the world frame."""
        p = self._body.p
        roll, pitch, yaw = self.attitude_euler
        return Pose(p[0], p[1], p[2], roll, pitch, yaw)

    @property
    def geo_origin(self) -> GeoPoint:
        """Where the world origin (the pad's centre, the local frame's origin) is on Earth."""
        par = self.params
        return GeoPoint(par.home_lat_deg, par.home_lon_deg, par.home_alt_amsl_m)

    @property
    def home(self) -> Pose:
        """Where the vehicle was put down at the last reset (world frame)."""
        return self._home

    @property
    def velocity_ned(self) -> tuple[float, float, float]:
        v = self._body.v
        return (v[0], v[1], v[2])

    @property
    def attitude_euler(self) -> tuple[float, float, float]:
        return euler_from_quaternion(*self._body.q)

    @property
    def attitude_quaternion(self) -> tuple[float, float, float, float]:
        q = self._body.q
        return (q[0], q[1], q[2], q[3])

    @property
    def body_rates(self) -> tuple[float, float, float]:
        w = self._body.w
        return (w[0], w[1], w[2])

    @property
    def estimated_position_ned(self) -> list[float]:
        """The autopilot's position estimate (local frame = world frame), drifting."""
        return list(self._est_pos)

    @property
    def estimated_velocity_ned(self) -> list[float]:
        return list(self._est_vel)

    @property
    def armed(self) -> bool:
        return self.commander.armed

    @property
    def landed(self) -> bool:
        return self.commander.landed

    @property
    def on_ground(self) -> bool:
        return self._body.on_ground

    @property
    def mode(self) -> str:
        """Readable mode name: PX4's ("POSCTL", "AUTO.LOITER", "OFFBOARD", ...) or ArduCopter's."""
        return self.commander.mode

    @property
    def touchdown_speed_mps(self) -> float:
        """Vertical speed at the last ground contact."""
        return self._body.touchdown_speed_mps

    @property
    def mavlink_stats(self) -> dict[str, int]:
        """Inbound/outbound message counters over all links (malformed, unknown, ignored, ...)."""
        total: Counter[str] = Counter()
        for endpoint in self._endpoints:
            total.update(endpoint.stats)
        return dict(total)

    @property
    def mavlink_connected(self) -> bool:
        """True when the first link's client can hear the vehicle (UDP: always; TCP: connected)."""
        return bool(self._links) and self._links[0].connected

    @property
    def mavlink_local_address(self) -> tuple[str, int] | None:
        """The first link's local (host, port)."""
        return self._links[0].local_address if self._links else None

    def get_param(self, name: str) -> float:
        """An autopilot parameter by its PX4 (or ArduPilot) name, in the autopilot's unit."""
        found = self.param_table.find(name, -1)
        if found is None:
            raise KeyError(f"no parameter {name!r} on the {self.personality.name} personality")
        return found[1].read(self.params)

    def set_param(self, name: str, value: float) -> float:
        """Change a flight-behaviour parameter (e.g. MIS_TAKEOFF_ALT) at runtime; returns it.

        KeyError for a name this personality lacks, ValueError for a value out of range.
        """
        found = self.param_table.find(name, -1)
        if found is None:
            raise KeyError(f"no parameter {name!r} on the {self.personality.name} personality")
        self.params = ParamTable.with_value(self.params, found[1], value)
        self.commander.params = self.params
        self._controller.configure(self.params)
        return found[1].read(self.params)

    def broadcast_heartbeat(self) -> None:
        """HEARTBEAT on every link now (after an arm or mode change, as PX4 does)."""
        for endpoint in self._endpoints:
            endpoint.send_heartbeat()

    def range_m(self) -> float | None:
        """The downward rangefinder's latest reading (metres; None when invalid), 10 Hz."""
        return self._range

    # ------------------------------------------------------------------ time
    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` of simulated time pass: inbound MAVLink, physics, due telemetry."""
        if not (math.isfinite(dt_s) and dt_s >= 0):
            raise ValueError(f"dt_s must be finite and >= 0, got {dt_s}")
        if self._link_addresses and not self._endpoints:
            raise VehicleStateError("open() the vehicle before advancing it (its MAVLink link)")
        endpoints = self._endpoints
        for endpoint in endpoints:
            endpoint.poll()
            if self._steps == 0:
                endpoint.send_due()  # boot telemetry at t = 0
        self._requested_s += dt_s
        target_steps = int(self._requested_s / self._h + 1e-6)
        while self._steps < target_steps:
            self._step()
            for endpoint in endpoints:
                endpoint.send_due()

    def run_realtime(self, speed_factor: float = 1.0,
                     stop_event: threading.Event | None = None) -> None:
        """Free-run paced by the wall clock until ``stop_event`` is set (or KeyboardInterrupt).

        Meant for its own thread or process. Other threads may read the state properties
        meanwhile (each value is consistent by itself) but should command the vehicle over
        MAVLink, not through ``commander``.
        """
        if not (math.isfinite(speed_factor) and speed_factor > 0):
            raise ValueError(f"speed_factor must be > 0, got {speed_factor}")
        self.open()
        stop_event = stop_event or threading.Event()
        wall0, sim0 = time.monotonic(), self._requested_s
        next_warning = 0.0
        while not stop_event.is_set():
            if self._links and not self.mavlink_connected:
                # As ArduPilot SITL on TCP: the clock stands still until a client connects.
                wall0, sim0 = time.monotonic(), self._requested_s
                stop_event.wait(0.01)
                continue
            target = sim0 + (time.monotonic() - wall0) * speed_factor
            lag = target - self._requested_s
            if lag > _MAX_REALTIME_LAG_S:
                if time.monotonic() >= next_warning:  # at most one warning every 10 s
                    logger.warning("real-time loop %.2f s behind (speed factor too high for "
                                   "this machine?): skipping ahead", lag)
                    next_warning = time.monotonic() + 10.0
                wall0, sim0 = time.monotonic(), self._requested_s
                lag = 0.0
            if lag > 0:
                self.advance(lag)
            stop_event.wait(min(self._h / speed_factor, 0.005))

    def _vertical_error_scale(self, height_m: float) -> float:
        """How much of the vertical estimator error shows at ``height_m``: none where the
        rangefinder anchors it, all from a metre above that."""
        aided = self.params.range_aided_below_m
        if aided <= 0.0:
            return 1.0
        return min(max(height_m - aided, 0.0), 1.0)

    def _step(self) -> None:
        h = self._h
        body, par = self._body, self.params
        # Estimator: a drifting velocity error, the position error it integrates (leaking
        # away), and a wander of the position estimate of its own.
        dv = self._vel_drift.step()
        leak = 1.0 / par.position_drift_leak_s
        pd = self._pos_drift
        pd[0] += (dv[0] - pd[0] * leak) * h
        pd[1] += (dv[1] - pd[1] * leak) * h
        pd[2] += (dv[2] - pd[2] * leak) * h
        pw = self._pos_wander.step()
        p, v = body.p, body.v
        vertical = self._vertical_error_scale(-p[2])
        est_pos = [p[0] + pd[0] + pw[0], p[1] + pd[1] + pw[1],
                   p[2] + (pd[2] + pw[2]) * vertical]
        offset = par.velocity_estimate_offset_ned_mps
        est_vel = [v[0] + dv[0] + offset[0], v[1] + dv[1] + offset[1],
                   v[2] + dv[2] * vertical + offset[2]]
        self._est_pos, self._est_vel = est_pos, est_vel
        q = body.q
        yaw = math.atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]))
        t = self._steps * h
        sp = self.commander.update(t, h, est_pos, est_vel, yaw, body.on_ground, self._range)
        if sp is None:
            cmds = [0.0, 0.0, 0.0, 0.0]
            self._controller.reset(yaw)
        else:
            thrust, tx, ty, tz = self._controller.update(h, sp, est_pos, est_vel, q, body.w)
            if self.commander.landed and self._controller.climb_intent_mps < _CLIMB_INTENT_MPS:
                idle = _IDLE_FRACTION * par.max_motor_thrust_n
                cmds = [idle, idle, idle, idle]
                self._controller.reset(yaw)
            else:
                cmds = body.mix(thrust, tx, ty, tz)
        g = self._gust.step()
        w = par.wind_ned_mps
        body.step(h, cmds, [w[0] + g[0], w[1] + g[1], w[2] + g[2]], self._alpha)
        self._steps += 1
        if self._steps % self._range_every == 0:
            self._range = self._rangefinder.measure(self.pose)
