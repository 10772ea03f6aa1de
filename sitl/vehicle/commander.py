"""Flight modes, arming, land detection and failsafes (PX4's commander + navigator, in small).

No MAVLink here: the endpoint turns messages into calls (``arm``, ``set_mode``, ``takeoff``,
``land``, ``set_target``) and results into COMMAND_ACKs. Each physics step ``update`` returns the
controller's :class:`~sitl.vehicle.control.Setpoint`, or None for motors off.

Behaviours shared by both personalities: HOLD (brake, then hold the position where the vehicle
stopped), TAKEOFF (climb straight up at MPC_TKO_SPEED), LAND (brake, hold x/y, descend at the
land speed), TRACK (follow offboard / GUIDED targets), IDLE (disarmed). All but TRACK are
acceleration-limited (MPC_ACC_HOR, MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX).

Timing of PX4's offboard loss, measured from the last setpoint: after COM_OF_LOSS_T (1 s) the
vehicle brakes and holds (HEARTBEAT still OFFBOARD; a returning stream resumes tracking); after
a further ``offboard_loss_action_delay_s`` (1 s, so ~2 s in total as observed on PX4 v1.16) the
mode becomes POSCTL, hovering; after ``offboard_loss_land_after_s`` (5 s) more without any
new mode command it lands (AUTO.LAND) and disarms on the ground.
ArduPilot GUIDED: a velocity target is flown for GUID_TIMEOUT (3 s) after the last one, then the
vehicle stops and holds in GUIDED. Unlike PX4's offboard velocity control, ArduCopter's also
holds the horizontal path the velocity targets trace (GUID_OPTIONS bit 4 unset, its default):
the position target moves with the commanded velocity and the position loop pulls the vehicle
back onto it, so a vehicle that lagged catches up (docs/fidelity.md).
"""

from __future__ import annotations

import collections
import enum
import logging
import math

from sitl.vehicle.control import Setpoint
from sitl.vehicle.params import VehicleParams
from sitl.vehicle.personality import Personality
from sitl.vehicle.setpoints import Target

logger = logging.getLogger(__name__)

_BRAKED_SPEED_MPS = 0.3   # below this a braking vehicle locks its hold position ...
_BRAKING_MARGIN_S = 0.5   # ... or once braking should be over: a biased velocity estimate
                          # (PX4 SIH's) may never read that low
_TAKEOFF_DONE_M = 0.1     # takeoff ends this close below the target altitude
GUIDED_NO_POSITION_HOLD = 16  # GUID_OPTIONS bit 4: "Do not stabilize PositionXY"
_GUIDED_PATH_LEASH_M = 2.0    # the path stays this close to the vehicle (a blocked vehicle must
                              # not build up a long catch-up run)


class Result(enum.Enum):
    ACCEPTED = "accepted"
    DENIED = "denied"
    TEMPORARILY_REJECTED = "temporarily_rejected"
    FAILED = "failed"
    UNSUPPORTED = "unsupported"


class Behaviour(enum.Enum):
    IDLE = "idle"
    HOLD = "hold"
    TAKEOFF = "takeoff"
    LAND = "land"
    TRACK = "track"


class LandedState(enum.IntEnum):
    """MAV_LANDED_STATE values."""

    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class Commander:
    def __init__(self, params: VehicleParams, personality: Personality) -> None:
        self.params = params
        self.personality = personality
        self._px4 = personality.name == "px4"
        self._reject = Result.TEMPORARILY_REJECTED if self._px4 else Result.FAILED
        self.reset()

    def reset(self) -> None:
        """Boot state: disarmed on the ground in the personality's boot mode."""
        self.armed = False
        self.mode = self.personality.boot_mode
        self.behaviour = Behaviour.IDLE
        self.landed = True
        self.target: Target | None = None
        self._delayed: collections.deque[Target] = collections.deque()  # not yet in effect
        self._selected_mode = self.mode  # PX4 shows it again after landing and disarming
        self._last_setpoint_s = -math.inf
        self._loss_braking = False
        self._failsafe_hold_since: float | None = None
        self._hold: list[float] | None = None
        self._braked_by_s: float | None = None
        self._guided_path: list[float] | None = None  # ArduCopter's velocity path (x, y)
        self._shaped: list[float] | None = None  # and its shaped velocity (vx, vy, ax, ay)
        self._takeoff_down_m = 0.0
        self._takeoff_xy: tuple[float, float] | None = None
        self._takeoff_yaw: float | None = None
        self._ground_s = 0.0
        self._airborne_since_arm = False
        self._armed_at_s = 0.0
        self._landed_at_s: float | None = None
        self.ever_airborne = False

    # ------------------------------------------------------------------ queries
    def ready_to_arm(self, now_s: float) -> bool:
        ready = (self.params.arm_ready_after_s if self._px4
                 else self.params.ardupilot_arm_ready_after_s)
        return now_s >= ready

    def position_valid(self, now_s: float) -> bool:
        """ArduPilot has no local position until its EKF origin is set."""
        return self._px4 or now_s >= self.params.ardupilot_ekf_origin_after_s

    def stream_ok(self, now_s: float) -> bool:
        return now_s - self._last_setpoint_s <= self.params.offboard_stream_max_age_s

    @property
    def landed_state(self) -> LandedState:
        if self.landed:
            return LandedState.ON_GROUND
        if self.behaviour is Behaviour.TAKEOFF:
            return LandedState.TAKEOFF
        if self.behaviour is Behaviour.LAND:
            return LandedState.LANDING
        return LandedState.IN_AIR

    # ------------------------------------------------------------------ commands
    def arm(self, now_s: float, force: bool = False) -> Result:
        if self.armed:
            return Result.ACCEPTED
        if not force:
            if not self.ready_to_arm(now_s):
                logger.info("arming refused: pre-arm checks not passed yet (t=%.1f s)", now_s)
                return self._reject
            if self.mode == self.personality.land_mode:
                return self._reject
            if self._px4 and self.mode == "OFFBOARD" and not self.stream_ok(now_s):
                logger.info("arming refused: OFFBOARD selected but no setpoint stream")
                return self._reject
        self.armed = True
        self._armed_at_s = now_s
        self._airborne_since_arm = False
        self._landed_at_s = None
        self._enter_mode_behaviour()
        logger.info("armed in %s", self.mode)
        return Result.ACCEPTED

    def disarm(self, now_s: float, force: bool = False) -> Result:
        if not self.armed:
            return Result.ACCEPTED
        if not (self.landed or force):
            return self._reject
        self._disarm("commanded")
        return Result.ACCEPTED

    def set_mode(self, now_s: float, name: str | None) -> Result:
        if name is None or name not in self.personality.modes:
            return Result.DENIED
        if not self.position_valid(now_s) and name in ("GUIDED", "LOITER"):
            return Result.FAILED
        self._failsafe_hold_since = None
        if self._px4 and name == "OFFBOARD" and self.armed and not self.stream_ok(now_s):
            # PX4 ACKs this but does not switch (DESIGN): callers must watch HEARTBEAT.
            logger.info("OFFBOARD requested without a setpoint stream: staying in %s", self.mode)
            return Result.ACCEPTED
        if name == self.personality.takeoff_mode:
            if not self.armed:
                return self._reject
            return self.takeoff(now_s, None, None)
        if name == self.personality.land_mode:
            return self.land(now_s)  # not "selected": PX4 reverts from auto modes on disarm
        self.mode = name
        self._selected_mode = name
        self._enter_mode_behaviour()
        return Result.ACCEPTED

    def takeoff(self, now_s: float, altitude_m: float | None, yaw_rad: float | None) -> Result:
        """Climb to ``altitude_m`` above home (None: MIS_TAKEOFF_ALT) over the current spot."""
        if not self.armed:
            return Result.DENIED if self._px4 else Result.FAILED
        if not self._px4 and (self.mode != self.personality.track_mode or not self.landed):
            return Result.FAILED
        if altitude_m is None:
            altitude_m = self.params.takeoff_altitude_m
        if not math.isfinite(altitude_m) or altitude_m <= 0:
            logger.warning("takeoff refused: target altitude %.2f m above home", altitude_m)
            return Result.DENIED if self._px4 else Result.FAILED
        self._takeoff_down_m = -altitude_m
        self._takeoff_xy = None  # taken from the first update (the vehicle's position)
        self._takeoff_yaw = yaw_rad
        self.behaviour = Behaviour.TAKEOFF
        if self.personality.takeoff_mode is not None:
            self.mode = self.personality.takeoff_mode
        return Result.ACCEPTED

    def land(self, now_s: float) -> Result:
        self.mode = self.personality.land_mode
        self._failsafe_hold_since = None
        if self.armed:
            self._start_hold(Behaviour.LAND)
        return Result.ACCEPTED

    def set_target(self, target: Target) -> None:
        """A new offboard / GUIDED setpoint (already in the world frame); it takes effect
        ``setpoint_delay_s`` after it was received."""
        self._last_setpoint_s = target.received_s  # the stream is alive from its arrival on
        if self.params.setpoint_delay_s > 0:
            self._delayed.append(target)
            return
        self._apply_target(target)

    def _activate_delayed(self, now_s: float) -> None:
        delay = self.params.setpoint_delay_s
        while self._delayed and now_s - self._delayed[0].received_s >= delay:
            self._apply_target(self._delayed.popleft())

    def _apply_target(self, target: Target) -> None:
        self.target = target
        if not self.armed or self.mode != self.personality.track_mode:
            return
        if self._px4:
            self._loss_braking = False
            self.behaviour = Behaviour.TRACK
        elif not self.landed and self.behaviour is not Behaviour.TAKEOFF:
            self.behaviour = Behaviour.TRACK  # ArduCopter needs a takeoff before GUIDED moves

    # ------------------------------------------------------------------ per step
    def update(self, now_s: float, dt: float, pos: list[float], vel: list[float], yaw: float,
               on_ground: bool, range_m: float | None = None) -> Setpoint | None:
        """``range_m``: the downward rangefinder's latest valid reading (PX4 lands slower
        below MPC_LAND_ALT3 when it has one)."""
        self._activate_delayed(now_s)
        self._update_landed(now_s, dt, on_ground)
        if not self.armed:
            return None
        self._check_failsafes(now_s)
        b = self.behaviour
        if b is Behaviour.TRACK:
            return self._track_setpoint(self.target, pos, vel, dt)
        if b is Behaviour.TAKEOFF:
            return self._takeoff_setpoint(pos)
        speed = math.hypot(vel[0], vel[1])  # horizontal: a landing descends meanwhile
        if self._hold is None and self._braked_by_s is None:
            self._braked_by_s = now_s + speed / self.params.acc_hor_max_mps2 + _BRAKING_MARGIN_S
        if self._hold is None and (speed < _BRAKED_SPEED_MPS or self.landed
                                   or now_s >= self._braked_by_s):
            self._hold = [pos[0], pos[1], pos[2]]
        hold = self._hold
        if b is Behaviour.LAND:
            down = self._land_speed(-pos[2], range_m)
            if hold is None:
                return self._auto(vel=(0.0, 0.0, down))
            return self._auto(pos=(hold[0], hold[1], None), vel=(None, None, down))
        if hold is None:
            return self._auto(vel=(0.0, 0.0, 0.0))
        return self._auto(pos=(hold[0], hold[1], hold[2]))

    # ------------------------------------------------------------------ internals
    def _track_setpoint(self, target: Target, pos: list[float], vel_now: list[float],
                        dt: float) -> Setpoint:
        """The controller's setpoint for a target; ArduCopter shapes horizontal velocity targets
        and holds the path they trace (see the module's doc)."""
        vel, track_pos, acc_ff, path_gain = target.vel, target.pos, (0.0, 0.0), None
        vx, vy = vel[0], vel[1]
        if (self._px4 or vx is None or vy is None or track_pos[0] is not None
                or track_pos[1] is not None):
            self._guided_path = self._shaped = None
        else:
            shaped, acc_ff = self._shape_velocity((vx, vy), vel_now, dt)
            vel = (shaped[0], shaped[1], vel[2])
            if int(self.params.ardupilot_guided_options) & GUIDED_NO_POSITION_HOLD:
                self._guided_path = None
            else:
                track_pos = self._follow_path(shaped, pos, dt) + (track_pos[2],)
                path_gain = self.params.ardupilot_path_gain
        return Setpoint(pos=track_pos, vel=vel, yaw=target.yaw, yaw_rate=target.yaw_rate,
                        acc_ff=acc_ff, xy_pos_gain=path_gain,
                        yaw_slew_rad_s=self.params.yaw_rate_max_rad_s)

    def _shape_velocity(self, commanded: tuple[float, float], vel_now: list[float], dt: float
                        ) -> tuple[tuple[float, float], tuple[float, float]]:
        """ArduCopter's shape_vel_accel: the acceleration toward the commanded velocity is
        jerk_max / accel_max per m/s of difference, at most accel_max, reached at jerk_max.
        The shaped velocity and its acceleration (fed forward)."""
        par = self.params
        accel_max, jerk_max = par.ardupilot_guided_accel_mps2, par.ardupilot_jerk_mps3
        if self._shaped is None:
            self._shaped = [vel_now[0], vel_now[1], 0.0, 0.0]  # from the vehicle's motion
        shaped = self._shaped
        kpa = jerk_max / accel_max
        step = jerk_max * dt
        for i in range(2):
            want = min(max(kpa * (commanded[i] - shaped[i]), -accel_max), accel_max)
            shaped[2 + i] += min(max(want - shaped[2 + i], -step), step)
            shaped[i] += shaped[2 + i] * dt
        return (shaped[0], shaped[1]), (shaped[2], shaped[3])

    def _follow_path(self, velocity: tuple[float, float], pos: list[float],
                     dt: float) -> tuple[float, float]:
        """The path the shaped velocity traces from where the vehicle was when it began."""
        if self._guided_path is None:
            self._guided_path = [pos[0], pos[1]]
        path = self._guided_path
        path[0] += velocity[0] * dt
        path[1] += velocity[1] * dt
        off_x, off_y = path[0] - pos[0], path[1] - pos[1]
        off = math.hypot(off_x, off_y)
        if off > _GUIDED_PATH_LEASH_M:
            path[0] = pos[0] + off_x * _GUIDED_PATH_LEASH_M / off
            path[1] = pos[1] + off_y * _GUIDED_PATH_LEASH_M / off
        return path[0], path[1]

    def _enter_mode_behaviour(self) -> None:
        if not self.armed:
            self.behaviour = Behaviour.IDLE
        elif self.mode == self.personality.track_mode and self._px4 and self.target is not None:
            self._loss_braking = False
            self.behaviour = Behaviour.TRACK
        else:
            self._start_hold(Behaviour.HOLD)

    def _start_hold(self, behaviour: Behaviour) -> None:
        self.behaviour = behaviour
        self._hold = None
        self._guided_path = self._shaped = None
        self._braked_by_s = None  # set at the first step of the hold

    def _takeoff_setpoint(self, pos: list[float]) -> Setpoint:
        if self._takeoff_xy is None:
            self._takeoff_xy = (pos[0], pos[1])
        if pos[2] <= self._takeoff_down_m + _TAKEOFF_DONE_M:
            self.mode = self.personality.hold_mode
            self._start_hold(Behaviour.HOLD)
            self._hold = [self._takeoff_xy[0], self._takeoff_xy[1], self._takeoff_down_m]
            logger.info("takeoff complete at %.2f m: %s", -self._takeoff_down_m, self.mode)
        return self._auto(pos=(self._takeoff_xy[0], self._takeoff_xy[1], self._takeoff_down_m),
                          yaw=self._takeoff_yaw, up_max=self.params.takeoff_speed_mps,
                          yaw_slew_rad_s=self.params.yaw_rate_auto_max_rad_s)

    def _auto(self, **fields) -> Setpoint:
        """A setpoint of an auto behaviour: acceleration-limited, unlike offboard's."""
        par = self.params
        return Setpoint(acc_hor_max=par.acc_hor_max_mps2, acc_up_max=par.acc_up_max_mps2,
                        acc_down_max=par.acc_down_max_mps2, **fields)

    def _land_speed(self, altitude_m: float, range_m: float | None) -> float:
        par = self.params
        if not self._px4:
            fast = altitude_m > par.ardupilot_land_alt_low_m
            return par.ardupilot_descent_max_mps if fast else par.ardupilot_land_speed_mps
        if range_m is not None and range_m <= par.land_alt3_m:
            return par.land_crawl_speed_mps
        if altitude_m >= par.land_alt1_m:
            return par.z_vel_max_down_mps
        if altitude_m <= par.land_alt2_m:
            return par.land_speed_mps
        frac = (altitude_m - par.land_alt2_m) / (par.land_alt1_m - par.land_alt2_m)
        return par.land_speed_mps + frac * (par.z_vel_max_down_mps - par.land_speed_mps)

    def _check_failsafes(self, now_s: float) -> None:
        par = self.params
        if self.behaviour is Behaviour.TRACK or self._loss_braking:
            age = now_s - (self.target.received_s if self.target else -math.inf)
            if self._px4:
                if not self._loss_braking and age > par.offboard_loss_timeout_s:
                    logger.warning("offboard setpoints lost for %.1f s: holding", age)
                    self._loss_braking = True
                    self._start_hold(Behaviour.HOLD)
                elif self._loss_braking and age > (par.offboard_loss_timeout_s
                                                   + par.offboard_loss_action_delay_s):
                    logger.warning("offboard loss failsafe: switching to POSCTL")
                    self._loss_braking = False
                    self.mode = "POSCTL"
                    self._failsafe_hold_since = now_s
            elif self.target is not None and self.target.velocity_only \
                    and age > par.ardupilot_guided_timeout_s:
                logger.info("GUIDED velocity timeout: stopping")
                self._start_hold(Behaviour.HOLD)
        if (self._failsafe_hold_since is not None
                and now_s - self._failsafe_hold_since > par.offboard_loss_land_after_s):
            logger.warning("no command since the offboard loss failsafe: landing")
            self.land(now_s)

    def _update_landed(self, now_s: float, dt: float, on_ground: bool) -> None:
        par = self.params
        if not on_ground:
            self._ground_s = 0.0
            self.landed = False
            if self.armed:
                self._airborne_since_arm = True
                self.ever_airborne = True
            return
        self._ground_s += dt
        was_landed = self.landed
        self.landed = (not self.armed or not self._airborne_since_arm
                       or self._ground_s >= par.land_detect_time_s)
        if not self.armed:
            return
        if self.landed and not was_landed:
            self._landed_at_s = now_s
            logger.info("touchdown detected")
            if self.behaviour is not Behaviour.TRACK:
                self._start_hold(Behaviour.LAND if self.behaviour is Behaviour.LAND
                                 else Behaviour.HOLD)
        if self._airborne_since_arm:
            if self.landed and now_s - self._landed_at_s >= par.disarm_after_land_s:
                self._disarm("landed")
        elif now_s - self._armed_at_s >= par.disarm_preflight_s:
            self._disarm("no takeoff after arming")

    def _disarm(self, why: str) -> None:
        self.armed = False
        self.behaviour = Behaviour.IDLE
        self._loss_braking = False
        self._failsafe_hold_since = None
        if self._px4:
            self.mode = self._selected_mode
        logger.info("disarmed (%s), mode %s", why, self.mode)
