"""The DUT's landing controller: the paper's two-stage P control, with its two weaknesses fixed.

Stage ``align``: hold altitude (v_z = 0) and steer the centre of mass over the pad's centre and
the heading onto the pad's, v = K1(h) * d + I, yaw rate = K3 * dtheta. K1 falls as 1/h above
about 2 m (tilt coupling, below); I is a small bounded integral against the autopilot's velocity
drift. The descent starts only after the position and heading errors have stayed inside the align
window for ``dwell_s`` (the paper switched before the heading had converged).

Stage ``descend``: keep both laws running and descend with
v_z = K2 * (h - H_L) + v_min (clamped to v_max): fast high up, arriving at H_L at a gentle
``descent_min_m_s``. The descent slows, and stops, as the errors leave the window, so the pad stays
centred while the view shrinks. Below about 1.75 m the detector sees only the square (its
square-only mode) and the descent goes on with it. From ``land_zone_m`` above H_L the command
says ``land`` once the pad is inside the (tighter) land window and at rest for ``land_dwell_s``,
even while still descending; through that zone the descent slows to a stop at H_L, where a
vehicle not yet at rest hovers; the longer it hovers the wider that window gets, so drift
cannot keep it hovering for ever.

The altitude goes through :class:`~zynq.altitude_filter.AltitudeFilter` and H_L is reached only
on a fresh accepted reading (the paper's second weakness: a single bad reading tripped it).

Geometry (DESIGN.md): the camera looks straight down from ``camera_forward_m`` ahead of and
``camera_down_m`` below the centre of mass, image top = forward, focal length ``focal_px``. A pad
seen at (x_px, y_px) from the image centre at camera height h lies, from the centre of mass, at
forward = camera_forward_m - y_px * h / f and right = x_px * h / f (body FRD). So a centred
vehicle sees the pad below the image centre, at y_px = camera_forward_m * f / h.

Pad lost: zero velocity at once (through the acceleration limit, so the view does not jerk); after
``lost_timeout_s`` the descent is abandoned (stage back to ``align``) and the vehicle climbs at
``lost_climb_m_s`` up to ``lost_climb_ceiling_m``, since a wider view is the only thing the DUT
can do to find the pad again; the companion's watchdog, geofence and overall timeout still decide
when to give up. Lost low (below ``low_loss_below_m``, where the view is small and the pad
usually slipped out past its edge), the vehicle climbs at once and steers back toward where the
pad was last seen, so the square comes back into view within a second or so and the descent
goes on. Unknown altitude (no reading for a while): zero velocity, no stage change.

Tilt: the camera is body-fixed and the DUT knows only the altitude, so an acceleration a tilts the
view by about a/g and shifts the apparent pad by about h * a / g, which feeds back into the law.
K1 = k1_height_m_s / h keeps that feedback the same fraction at every height, ``max_accel_m_s2``
bounds the command's rate of change, and the hand-over waits for the vehicle to be at rest, which
keeps the error small where it matters (see docs/controller.md).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from sitl.pose import wrap_angle
from zynq.altitude_filter import AltitudeEstimate, AltitudeFilter, AltitudeFilterConfig
from zynq.measurement import PadMeasurement

logger = logging.getLogger(__name__)

ALIGN, DESCEND, LANDED = "align", "descend", "landed"

# The view's half-height over its half-width (720 / 1280): the short way out of view is back.
_VIEW_ASPECT = 0.5625
# Beyond this |heading error| the shorter way round flips with noise: keep turning the same way.
_HEADING_FLIP_RAD = math.radians(150.0)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the landing controller needs; the defaults are tuned (docs/controller.md)."""

    # Camera model (DESIGN.md: 1280x720, 90 deg HFOV, mount 0.5 m forward, 0.1 m down).
    focal_px: float = 640.0
    camera_forward_m: float = 0.5
    camera_down_m: float = 0.1
    # "camera": the altitude is the rangefinder's, on the camera mount (DESIGN.md, the default);
    # "body": the altitude is the centre of mass's, the camera is camera_down_m lower.
    altitude_reference: Literal["camera", "body"] = "camera"
    # Gains, named as in the paper.
    k1_xy: float = 1.0              # 1/s: horizontal speed per metre of error (1.2 rang on
    # ArduCopter, which makes all of a small correction where PX4 SIH makes half), at most ...
    k1_height_m_s: float = 2.5      # ... and at most this / camera height (tilt coupling, below)
    k2_z: float = 0.5               # 1/s: descent speed per metre above H_L
    k3_yaw: float = 1.5             # 1/s: yaw rate (rad/s) per radian of heading error, while
    yaw_edge_start: float = 0.6     # the pad is within this fraction of the view's half-size
    yaw_edge_stop: float = 0.9      # of the centre, none from this on: turning a pad seen at the
    view_half_px: tuple[float, float] = (640.0, 360.0)  # edge turns it out of view (a slow
    # vehicle then never got to it: the P part stops each time the pad is lost) ...
    yaw_edge_above_m: float = 2.5   # ... above this camera height
    # Integral against velocity bias (autopilot drift): gain ki_ratio * K1^2, so the PI keeps
    # the same damping at every K1; only near the pad and the heading, bounded. Off (0) by
    # default: the companion corrects the autopilot's velocity bias itself (companion/fc/
    # bias.py), and on real PX4 the integral's phase lag left the loop at H_L nearly no margin
    # (a 6-9 s sideways swing); without it PX4 landed 1.3 s sooner (docs/controller.md).
    ki_ratio: float = 0.0
    integral_limit_m_s: float = 0.3  # bound of the integral's contribution
    integral_zone_per_m: float = 0.4  # integrate within this * camera height of the pad ...
    integral_zone_rad: float = 0.2  # ... and this close to the heading (no windup while turning)
    # Altitude hold while aligning (and while the pad is briefly lost): the autopilot's own
    # altitude hold cannot be trusted with v_z = 0 (PX4 SIH's vertical velocity estimate is off
    # by 0.2 m/s rms: it climbed 3 m in 16 s of aligning), so the rangefinder holds it.
    altitude_hold_gain: float = 0.5     # 1/s: down speed per metre above the held altitude
    altitude_hold_max_m_s: float = 0.5
    # Descent profile.
    descent_min_m_s: float = 0.3    # speed at H_L (PX4 lands at 0.7 m/s after `l:`)
    descent_max_m_s: float = 1.5
    # H_L (camera height): above where the square leaves the view (0.66 m when centred; the
    # detector's square-only mode takes over from the full pad below 1.75 m).
    land_altitude_m: float = 0.9
    # `land` is allowed from this far above H_L on, while still descending: the autopilot's land
    # does not care about the vertical speed, and braking at H_L first would overshoot it by
    # about 0.2 m (command rate limit plus the vehicle's lag), below where the square is seen.
    land_zone_m: float = 0.25
    descent_floor_per_m: float = 1.8  # do not descend below H_L + this * (error - land window)
    vertical_anchor_gain: float = 1.0   # 1/s: descending, the height is held to the path the
    vertical_anchor_leash_m: float = 0.3  # commands asked for (within this), so a vertical
    # velocity bias of the autopilot cannot carry the vehicle below H_L (PX4 SIH: 0.2 m/s)
    # Clamps.
    max_xy_m_s: float = 2.0         # horizontal speed (norm)
    max_yaw_rate_deg_s: float = 60.0
    max_accel_m_s2: float = 1.0     # rate limit of the velocity command (tilt of the view)
    # Windows.
    align_window_m: float = 0.10    # |position error| to start (and keep full speed of) descent,
    align_window_per_m: float = 0.1  # or this * camera height if larger (0.8 m at 8 m: the
    # descent's taper keeps correcting, and the gain grows as the height falls)
    align_window_rad: float = 0.05  # |heading error| likewise
    dwell_s: float = 0.5            # both inside the window for this long before descending
    descent_stop_factor: float = 3.0  # descent speed falls to 0 at this many windows of error
    land_window_m: float = 0.05     # at H_L, `land` only inside this ...
    land_window_rad: float = 0.03   # ... and this, ...
    land_max_speed_m_s: float = 0.10  # ... and while the pad moves slower than this in the image
    # (0.05 handed PX4, swinging across at H_L, over only at a swing's far end: the window's
    # edge; docs/controller.md)
    rate_filter_s: float = 0.2      # time constant of that speed estimate
    land_dwell_s: float = 0.3       # all of these for this long (tilt can mask a passing drift)
    # ... and where the pad's motion takes it this much later (the vehicle stops over about
    # that long once `land` has zeroed its commands): a swing through the window passes on
    land_lead_s: float = 0.5
    # Window and speed limit grow by 100 % every this long. PX4 SIH hovers 1.4-14.5 s at H_L
    # (its velocity loop makes only part of a small correction there): at 4 s the window was
    # twice its size before most hand-overs, x at `l:` 0.036-0.051 m (docs/controller.md)
    land_window_relax_s: float = 8.0
    land_window_relax_max: float = 2.0  # at H_L, up to this factor (PX4 SIH's drift can keep
    # a vehicle from resting within 0.05 m for a minute)
    # Pad lost.
    lost_timeout_s: float = 2.0     # hold this long, then abandon descent and climb
    lost_climb_m_s: float = 0.5
    lost_climb_ceiling_m: float = 12.0
    low_loss_below_m: float = 2.5   # lost below this camera height: climb at once, steer back
    lost_low_integral_s: float = 2.0  # ... and let the integral fade with this time constant
    lost_land_margin_m: float = 0.4  # lost this little above H_L, within 2 land windows: ...
    lost_land_s: float = 0.3        # ... land after this long instead of climbing
    max_dt_s: float = 0.5           # a longer gap between updates counts as this (safe integration)
    altitude_filter: AltitudeFilterConfig = field(default_factory=AltitudeFilterConfig)

    def __post_init__(self) -> None:
        positive = ("focal_px", "k1_xy", "k1_height_m_s", "k2_z", "k3_yaw", "descent_max_m_s",
                    "altitude_hold_gain", "altitude_hold_max_m_s",
                    "land_altitude_m", "max_xy_m_s", "max_yaw_rate_deg_s", "max_accel_m_s2",
                    "align_window_m", "align_window_rad", "land_window_m", "land_window_rad",
                    "land_max_speed_m_s", "rate_filter_s", "land_window_relax_s",
                    "land_window_relax_max", "yaw_edge_above_m", "lost_low_integral_s",
                    "lost_climb_ceiling_m", "low_loss_below_m", "max_dt_s")
        non_negative = ("camera_forward_m", "camera_down_m", "ki_ratio", "integral_limit_m_s",
                        "integral_zone_per_m", "integral_zone_rad", "descent_min_m_s",
                        "descent_floor_per_m", "align_window_per_m", "dwell_s", "land_dwell_s",
                        "land_lead_s",
                        "vertical_anchor_gain", "vertical_anchor_leash_m",
                        "land_zone_m",
                        "lost_timeout_s", "lost_climb_m_s", "lost_land_margin_m", "lost_land_s")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"ControllerConfig.{name} must be a finite number > 0, "
                                 f"got {value}")
        for name in non_negative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"ControllerConfig.{name} must be a finite number >= 0, "
                                 f"got {value}")
        if self.altitude_reference not in ("camera", "body"):
            raise ValueError(f"altitude_reference must be 'camera' or 'body', "
                             f"got {self.altitude_reference!r}")
        if self.descent_min_m_s > self.descent_max_m_s:
            raise ValueError(f"descent_min_m_s {self.descent_min_m_s} > descent_max_m_s "
                             f"{self.descent_max_m_s}")
        if not 0.0 < self.yaw_edge_start < self.yaw_edge_stop:
            raise ValueError(f"need 0 < yaw_edge_start < yaw_edge_stop, got "
                             f"{self.yaw_edge_start}, {self.yaw_edge_stop}")
        if not all(math.isfinite(v) and v > 0 for v in self.view_half_px):
            raise ValueError(f"view_half_px must be two numbers > 0, got {self.view_half_px}")
        if self.descent_stop_factor <= 1.0:
            raise ValueError(f"descent_stop_factor must be > 1, got {self.descent_stop_factor}")



def controller_config(changes: Mapping[str, object]) -> ControllerConfig:
    """The shipped ControllerConfig with ``changes`` (field name -> value) applied; a
    ValueError names an unknown field (and the known ones) or a value of the wrong type."""
    fields = {f.name: f.type for f in dataclasses.fields(ControllerConfig)}
    for name, value in changes.items():
        kind = fields.get(name)
        if kind not in _SETTABLE:
            known = ", ".join(sorted(n for n, t in fields.items() if t in _SETTABLE))
            raise ValueError(f"unknown controller setting {name!r} (known: {known})")
        if not _SETTABLE[kind](value):
            raise ValueError(f"controller setting {name!r} must be {_KIND_NAMES[kind]}, "
                             f"got {value!r}")
    return ControllerConfig(**{name: float(value) if fields[name] == "float" else value
                               for name, value in changes.items()})


# The settings a number or a word can set (not the tuples and nested configs), by field type.
_SETTABLE = {
    "float": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
    'Literal["camera", "body"]': lambda v: v in ("camera", "body"),
}
_KIND_NAMES = {"float": "a number", "int": "a whole number",
               'Literal["camera", "body"]': '"camera" or "body"'}

@dataclass(frozen=True)
class ControlCommand:
    vx_m_s: float            # body FRD forward, what `v:` carries
    vy_m_s: float            # body right
    vz_m_s: float            # body down (negative = climb)
    yaw_rate_deg_s: float    # what `y:` carries; positive = clockwise seen from above
    land: bool               # True -> the DUT sends `l:` (hand over to the autopilot's land)


@dataclass(frozen=True)
class PadError:
    """Where the pad's centre is from the centre of mass (body FRD, metres), and the heading."""

    forward_m: float
    right_m: float
    heading_rad: float       # positive: the vehicle must yaw clockwise

    @property
    def distance_m(self) -> float:
        return math.hypot(self.forward_m, self.right_m)


def pad_error(measurement: PadMeasurement, camera_height_m: float,
              config: ControllerConfig) -> PadError:
    """The image measurement in metres from the centre of mass, camera ``camera_height_m`` up."""
    scale = camera_height_m / config.focal_px
    return PadError(forward_m=config.camera_forward_m - measurement.y_px * scale,
                    right_m=measurement.x_px * scale,
                    heading_rad=wrap_angle(measurement.theta_rad))


class LandingController:
    """One landing at a time: ``reset()`` on `T111`, then ``update()`` once per processed frame."""

    def __init__(self, config: ControllerConfig = ControllerConfig()) -> None:
        self._config = config
        self._altitude = AltitudeFilter(config.altitude_filter)
        self.reset()

    @property
    def config(self) -> ControllerConfig:
        return self._config

    @property
    def stage(self) -> str:
        """``"align"``, ``"descend"`` or ``"landed"`` (latched until :meth:`reset`)."""
        return self._stage

    @property
    def last_error(self) -> PadError | None:
        """The pad error of the last update (None while the pad is lost), for logs and overlay."""
        return self._error

    @property
    def altitude(self) -> AltitudeEstimate | None:
        """The filtered altitude of the last update."""
        return self._estimate

    def reset(self) -> None:
        """Start a fresh landing (T111): stage align, filters and timers cleared, command zero."""
        self._altitude.reset()
        self._stage = ALIGN
        self._t_last: float | None = None
        self._inside_since: float | None = None
        self._at_h_l_since: float | None = None
        self._lost_since: float | None = None
        self._lost_centred = False          # the pad was nearly centred, descending, when lost
        self._integral = (0.0, 0.0)
        self._command = (0.0, 0.0, 0.0)
        self._last_heading = 0.0
        self._error: PadError | None = None
        self._error_rate = (0.0, 0.0)      # low-passed d(error)/dt, m/s, body frame
        self._estimate: AltitudeEstimate | None = None
        self._held_altitude: float | None = None  # what align holds (latched on entry)
        self._seek: tuple[float, float] | None = None  # toward a pad last seen at the edge
        self._lost_low: tuple[float, float, float] | None = None  # (K1, forward, right) then
        self._height_path: float | None = None  # the height the descent commands led to
        self._height_pull = 0.0                  # and the pull toward it, last sent

    def update(self, measurement: PadMeasurement | None, altitude_m: float | None,
               t_s: float) -> ControlCommand:
        """The command for this frame.

        ``measurement``: the pad in this frame, or None if not seen. ``altitude_m``: the altitude
        reading received since the last update, or None if none came (passing the latest reading
        every time also works). ``t_s``: the DUT's clock (simulated time in lockstep).
        """
        cfg = self._config
        dt = self._step_time(t_s)
        self._estimate = estimate = self._altitude.update(altitude_m, t_s)
        if self._stage == LANDED:
            return ControlCommand(0.0, 0.0, 0.0, 0.0, True)
        if measurement is not None and not all(map(math.isfinite, (
                measurement.x_px, measurement.y_px, measurement.theta_rad))):
            logger.warning("non-finite pad measurement %s treated as no pad", measurement)
            measurement = None
        if measurement is None:
            return self._pad_lost(estimate, t_s, dt)
        if self._lost_since is not None:
            logger.info("pad seen again after %.2f s", t_s - self._lost_since)
            self._lost_since = None
        if estimate is None:
            # The pad is there but its distance is not known: nothing safe to do but hold.
            self._inside_since = None
            return self._output((0.0, 0.0, 0.0), 0.0, dt)

        camera_h = self._camera_height(estimate)
        error = pad_error(measurement, camera_h, cfg)
        error = PadError(error.forward_m, error.right_m, self._unflip(error.heading_rad))
        self._track_rate(error, dt)
        self._error = error
        vx, vy = self._horizontal(error, camera_h, dt)
        # how near the view's edge the pad is (high up only: below, the whole pad no longer fits
        # and the square-only mode puts its centre under the image)
        edge = 0.0 if camera_h < cfg.yaw_edge_above_m else max(
            abs(measurement.x_px) / cfg.view_half_px[0],
            abs(measurement.y_px) / cfg.view_half_px[1])
        yaw_rate = math.degrees(cfg.k3_yaw * error.heading_rad) * _taper(
            edge, cfg.yaw_edge_start, cfg.yaw_edge_stop / cfg.yaw_edge_start)
        # seen near the edge: if it is lost again, keep going toward it (below)
        self._seek = (vx, vy) if edge >= cfg.yaw_edge_start else None

        window_m = max(cfg.align_window_m, cfg.align_window_per_m * camera_h)
        inside = error.distance_m <= window_m and abs(error.heading_rad) <= cfg.align_window_rad
        if self._stage == ALIGN:
            if self._dwelled(inside, t_s, cfg.dwell_s):
                logger.info("aligned for %.2f s: descending", cfg.dwell_s)
                self._stage = DESCEND
                self._inside_since = None
                self._held_altitude = None
            return self._output((vx, vy, self._hold_altitude(estimate.altitude_m)), yaw_rate, dt)

        self._held_altitude = None  # descending: a later hold starts from where it is then
        # Reaching H_L (on a fresh reading only, never on a coasted altitude) is latched: the
        # vehicle then holds about H_L, and noise around it must not restart the land dwell.
        if (self._at_h_l_since is None and estimate.measured
                and estimate.altitude_m <= cfg.land_altitude_m + cfg.land_zone_m):
            self._at_h_l_since = t_s
        relax = self._land_relax(t_s)
        rx, ry = self._error_rate
        ahead_m = math.hypot(error.forward_m + rx * cfg.land_lead_s,
                             error.right_m + ry * cfg.land_lead_s)
        at_rest = (self._at_h_l_since is not None
                   and max(error.distance_m, ahead_m) <= cfg.land_window_m * relax
                   and abs(error.heading_rad) <= cfg.land_window_rad
                   and math.hypot(*self._error_rate) <= cfg.land_max_speed_m_s * relax)
        if self._dwelled(at_rest, t_s, cfg.land_dwell_s):
            logger.info("land at %.2f m: error %.3f m, %.4f rad", estimate.altitude_m,
                        error.distance_m, error.heading_rad)
            return self._land()
        vz = self._anchored(self._descent_speed(estimate.altitude_m, error, window_m),
                            estimate.altitude_m, dt)
        return self._output((vx, vy, vz), yaw_rate, dt)

    def _anchored(self, vz: float, altitude_m: float, dt: float) -> float:
        """``vz`` plus a pull toward the height the law's commands so far led to (as sent, through
        the rate limit, without this pull): integral action against the autopilot's vertical
        velocity bias, which then cannot carry a holding vehicle off its height."""
        cfg = self._config
        if self._height_path is None:
            path = altitude_m
        else:
            path = self._height_path - (self._command[2] - self._height_pull) * dt
        path = min(max(path, altitude_m - cfg.vertical_anchor_leash_m),
                   altitude_m + cfg.vertical_anchor_leash_m)
        self._height_path = path
        self._height_pull = cfg.vertical_anchor_gain * (altitude_m - path)
        return vz + self._height_pull

    # -- the laws ---------------------------------------------------------------------------

    def _horizontal(self, error: PadError, camera_h: float, dt: float) -> tuple[float, float]:
        """P (and I, when ki_ratio > 0) on the body-frame error, K1 falling with height (see
        docs/controller.md)."""
        cfg = self._config
        k1 = self._gain(camera_h)
        ki = cfg.ki_ratio * k1 * k1
        ix, iy = self._integral
        if (error.distance_m <= cfg.integral_zone_per_m * camera_h
                and abs(error.heading_rad) <= cfg.integral_zone_rad):
            ix, iy = _clamp_norm(ix + ki * error.forward_m * dt,
                                 iy + ki * error.right_m * dt, cfg.integral_limit_m_s)
            self._integral = (ix, iy)
        return (k1 * error.forward_m + ix, k1 * error.right_m + iy)

    def _descent_speed(self, altitude_m: float, error: PadError, window_m: float) -> float:
        """Down speed: K2 * (h - floor) + v_min, clamped, scaled down as errors leave the window.

        The floor is H_L, raised while the pad is off-centre toward where the view is short: a
        pad e behind the centre of mass (the camera looks down 0.5 m ahead of it, and the view's
        half-height is 0.56 of its half-width) needs about ``descent_floor_per_m * e`` more
        height to stay in view; one e to the side about 0.56 of that. (A floor raised by the
        whole distance made PX4 SIH's sideways swing at H_L bob it up and down by 0.5 m, and
        each climb and descent upset its velocity estimate further.)
        """
        cfg = self._config
        short_side = max(-error.forward_m, _VIEW_ASPECT * abs(error.right_m))
        floor = cfg.land_altitude_m + cfg.descent_floor_per_m * max(
            0.0, short_side - cfg.land_window_m)
        above = altitude_m - floor
        if above <= 0.0:
            # At the floor: hold it (climb back gently if the descent overshot, since just
            # below H_L the pad's square leaves the view).
            return cfg.k2_z * above
        speed = min(cfg.k2_z * above + cfg.descent_min_m_s, cfg.descent_max_m_s)
        # Through the land zone the speed falls to 0 at the floor: a vehicle not yet at rest
        # arrives gently instead of overshooting to where the square leaves the view.
        if cfg.land_zone_m > 0:
            speed *= min(1.0, above / cfg.land_zone_m)
        return speed * min(_taper(error.distance_m, window_m, cfg.descent_stop_factor),
                           _taper(abs(error.heading_rad), cfg.align_window_rad,
                                  cfg.descent_stop_factor))

    def _hold_altitude(self, altitude_m: float) -> float:
        """Down speed that holds the altitude latched when the hold began."""
        cfg = self._config
        if self._held_altitude is None:
            self._held_altitude = altitude_m
        return min(max(cfg.altitude_hold_gain * (altitude_m - self._held_altitude),
                       -cfg.altitude_hold_max_m_s), cfg.altitude_hold_max_m_s)

    def _land_relax(self, t_s: float) -> float:
        """How much the land window and speed limit have widened: the longer the vehicle hovers
        at H_L the more, up to ``land_window_relax_max`` (drift can keep a vehicle just outside
        a fixed window for ever, and a slightly wider hand-over beats none)."""
        waited = 0.0 if self._at_h_l_since is None else t_s - self._at_h_l_since
        cfg = self._config
        return min(1.0 + waited / cfg.land_window_relax_s, cfg.land_window_relax_max)

    def _dwelled(self, inside: bool, t_s: float, dwell_s: float) -> bool:
        """Whether ``inside`` has held without a break for ``dwell_s``."""
        if not inside:
            self._inside_since = None
            return False
        if self._inside_since is None:
            self._inside_since = t_s
        return t_s - self._inside_since >= dwell_s

    def _track_rate(self, error: PadError, dt: float) -> None:
        """How fast the pad moves relative to the centre of mass: the handover must be at rest."""
        previous = self._error
        if previous is None or dt <= 0:
            return
        gain = dt / (self._config.rate_filter_s + dt)
        rx, ry = self._error_rate
        self._error_rate = (rx + gain * ((error.forward_m - previous.forward_m) / dt - rx),
                            ry + gain * ((error.right_m - previous.right_m) / dt - ry))

    def _pad_lost(self, estimate: AltitudeEstimate | None, t_s: float, dt: float) -> ControlCommand:
        cfg = self._config
        self._inside_since = None
        if self._lost_since is None:
            self._lost_since = t_s
            last = self._error
            self._lost_low = None
            camera_h = None if estimate is None else self._camera_height(estimate)
            if last is not None and camera_h is not None and camera_h < cfg.low_loss_below_m:
                self._lost_low = (self._gain(camera_h), last.forward_m, last.right_m)
            self._lost_centred = (self._stage == DESCEND and last is not None
                                  and last.distance_m <= 2.0 * cfg.land_window_m
                                  and abs(last.heading_rad) <= 2.0 * cfg.land_window_rad)
            logger.info("pad lost at t=%.2f s (stage %s, altitude %s, last error %s): holding",
                        t_s, self._stage,
                        "unknown" if estimate is None else f"{estimate.altitude_m:.2f} m",
                        "none" if last is None else
                        f"{last.distance_m:.3f} m {last.heading_rad:+.3f} rad")
        self._error = None
        self._error_rate = (0.0, 0.0)
        self._height_path, self._height_pull = None, 0.0
        # Lost just above H_L while nearly centred: the view is at its smallest and a little tilt
        # or drift hides the pad; landing now beats climbing away and aligning again.
        if (self._lost_centred and estimate is not None
                and estimate.altitude_m <= cfg.land_altitude_m + cfg.lost_land_margin_m
                and t_s - self._lost_since >= cfg.lost_land_s):
            logger.info("pad lost at %.2f m, just above H_L, while centred: land",
                        estimate.altitude_m)
            return self._land()
        vz = 0.0 if estimate is None else self._hold_altitude(estimate.altitude_m)
        if self._lost_low is not None and estimate is not None:
            # Lost low: a wider view at once (the detector keeps the square's heading for a
            # while, so the square alone is recognised again; holding H_L for the timeout and
            # then climbing to where the whole pad fits cost 10-30 s a time on PX4 SIH)
            vz = -cfg.lost_climb_m_s
            self._held_altitude = None
        if t_s - self._lost_since >= cfg.lost_timeout_s:
            if self._stage == DESCEND:
                logger.info("pad lost for %.1f s: descent abandoned, climbing to look for it",
                            t_s - self._lost_since)
                self._stage = ALIGN
                self._at_h_l_since = None
            if estimate is not None and estimate.altitude_m < cfg.lost_climb_ceiling_m:
                vz = -cfg.lost_climb_m_s
                self._held_altitude = None  # found again: hold where the climb got to
        # The P part stops; the integral (the autopilot's drift, as learnt near the pad) stays,
        # so a drifting vehicle does not drift away while the pad is out of sight. Lost at the
        # view's edge, where it was just seen, the vehicle keeps going toward it for a while
        # (seen for a frame or two each time, a slow vehicle never got there).
        seeking = self._seek is not None and t_s - self._lost_since < cfg.lost_timeout_s
        horizontal = self._seek if seeking else self._integral
        if self._lost_low is not None:
            # Lost low: the P part goes on toward the pad's last place as if it were still
            # seen, with the vehicle covering the distance as commanded (decays as exp(-K1 t)).
            k1, forward, right = self._lost_low
            decay = k1 * math.exp(-k1 * (t_s - self._lost_since))
            # The integral fades: near H_L it swings with the hover's oscillation, and kept
            # whole through a blind climb it carried a PX4 SIH vehicle 2.7 m away in 13 s.
            fade = math.exp(-dt / cfg.lost_low_integral_s)
            self._integral = (self._integral[0] * fade, self._integral[1] * fade)
            horizontal = (self._integral[0] + decay * forward, self._integral[1] + decay * right)
        return self._output((*horizontal, vz), 0.0, dt)

    # -- helpers ----------------------------------------------------------------------------

    def _camera_height(self, estimate: AltitudeEstimate) -> float:
        cfg = self._config
        return max(0.05, estimate.altitude_m - (
            cfg.camera_down_m if cfg.altitude_reference == "body" else 0.0))

    def _gain(self, camera_h: float) -> float:
        """K1: at most ``k1_xy``, falling as 1/h above (tilt coupling, docs/controller.md)."""
        return min(self._config.k1_xy, self._config.k1_height_m_s / camera_h)

    def _land(self) -> ControlCommand:
        self._stage = LANDED
        self._command = (0.0, 0.0, 0.0)
        return ControlCommand(0.0, 0.0, 0.0, 0.0, True)

    def _step_time(self, t_s: float) -> float:
        if not math.isfinite(t_s):
            raise ValueError(f"t_s must be finite, got {t_s}")
        if self._t_last is None:
            dt = 0.0
        elif t_s < self._t_last:
            logger.warning("time went back from %.3f to %.3f s; step counted as 0",
                           self._t_last, t_s)
            dt = 0.0
        else:
            dt = min(t_s - self._t_last, self._config.max_dt_s)
        self._t_last = t_s if self._t_last is None else max(t_s, self._t_last)
        return dt

    def _unflip(self, heading_rad: float) -> float:
        """Near +/-pi keep turning the way we were turning, so noise cannot reverse the turn."""
        if abs(heading_rad) > _HEADING_FLIP_RAD and heading_rad * self._last_heading < 0:
            heading_rad += math.copysign(2.0 * math.pi, self._last_heading)
        self._last_heading = heading_rad
        return heading_rad

    def _output(self, target: tuple[float, float, float], yaw_rate_deg_s: float,
                dt: float) -> ControlCommand:
        """Clamp the target, then limit how fast the command may change (gentle accelerations)."""
        cfg = self._config
        tx, ty = _clamp_norm(target[0], target[1], cfg.max_xy_m_s)
        tz = target[2]
        px, py, pz = self._command
        step = cfg.max_accel_m_s2 * dt
        dx, dy = _clamp_norm(tx - px, ty - py, step)
        dz = min(max(tz - pz, -step), step)
        self._command = (px + dx, py + dy, pz + dz)
        yaw = min(max(yaw_rate_deg_s, -cfg.max_yaw_rate_deg_s), cfg.max_yaw_rate_deg_s)
        return ControlCommand(self._command[0], self._command[1], self._command[2], yaw, False)


def _clamp_norm(x: float, y: float, limit: float) -> tuple[float, float]:
    norm = math.hypot(x, y)
    if norm <= limit:
        return x, y
    return x * limit / norm, y * limit / norm


def _taper(value: float, window: float, stop_factor: float) -> float:
    """1 inside ``window``, falling linearly to 0 at ``stop_factor * window``."""
    return min(1.0, max(0.0, (stop_factor * window - value) / ((stop_factor - 1.0) * window)))
