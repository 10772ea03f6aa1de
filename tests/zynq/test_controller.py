"""The landing controller's laws, clamps, windows, stages and signs, one update at a time."""

from __future__ import annotations

import dataclasses
import math

import pytest

from zynq.controller import ControlCommand, ControllerConfig, LandingController, pad_error
from zynq.measurement import PadMeasurement

DT = 0.05
# No rate limit, no integrals: the P laws as they are.
RAW = ControllerConfig(max_accel_m_s2=1e9, ki_ratio=0.0, vertical_anchor_gain=0.0)
HL = RAW.land_altitude_m
ZONE_TOP = HL + RAW.land_zone_m           # `land` is allowed from here down
ABOVE, BELOW = ZONE_TOP + 0.05, HL - 0.05


def centred(altitude_m: float, cfg: ControllerConfig = RAW, x_px: float = 0.0,
            theta_rad: float = 0.0, dy_px: float = 0.0) -> PadMeasurement:
    """What a vehicle whose centre of mass is over the pad sees (the pad below the image centre)."""
    return PadMeasurement(x_px, cfg.camera_forward_m * cfg.focal_px / altitude_m + dy_px, theta_rad)


def k1(h: float, cfg: ControllerConfig = RAW) -> float:
    """The documented gain schedule: K1 = min(k1_xy, k1_height_m_s / camera height)."""
    return min(cfg.k1_xy, cfg.k1_height_m_s / h)


def window(h: float, cfg: ControllerConfig = RAW) -> float:
    return max(cfg.align_window_m, cfg.align_window_per_m * h)


def once(cfg: ControllerConfig, measurement, altitude) -> ControlCommand:
    """The command of a fresh controller after one step (the very first update has no dt)."""
    ctrl = LandingController(cfg)
    ctrl.update(measurement, altitude, 0.0)
    return ctrl.update(measurement, altitude, DT)


def run(ctrl: LandingController, measurement, altitude, seconds: float, t0: float = 0.0):
    """Feed the same inputs for ``seconds``; returns (last command, next time)."""
    steps = round(seconds / DT)
    cmd = None
    for i in range(steps):
        cmd = ctrl.update(measurement, altitude, t0 + i * DT)
    return cmd, t0 + steps * DT


# -- geometry and signs -------------------------------------------------------------------------

def test_centred_vehicle_sees_the_pad_below_the_image_centre_and_commands_nothing():
    cmd = once(RAW, centred(6.0), 6.0)
    assert centred(6.0).y_px > 0
    assert cmd.vx_m_s == pytest.approx(0.0, abs=1e-12)
    assert cmd.vy_m_s == pytest.approx(0.0, abs=1e-12)
    assert cmd.yaw_rate_deg_s == pytest.approx(0.0, abs=1e-12)


def test_pad_at_the_image_centre_is_half_a_metre_ahead():
    err = pad_error(PadMeasurement(0.0, 0.0, 0.0), 5.0, RAW)
    assert err.forward_m == pytest.approx(0.5) and err.right_m == pytest.approx(0.0)
    cmd = once(RAW, PadMeasurement(0.0, 0.0, 0.0), 5.0)
    assert cmd.vx_m_s == pytest.approx(k1(5.0) * 0.5)


@pytest.mark.parametrize("altitude", [3.0, 8.0])
def test_image_error_becomes_metres_with_altitude_and_focal_length(altitude):
    err = pad_error(PadMeasurement(128.0, -64.0, 0.0), altitude, RAW)
    assert err.right_m == pytest.approx(128.0 * altitude / 640.0)
    assert err.forward_m == pytest.approx(0.5 + 64.0 * altitude / 640.0)


def test_body_altitude_reference_subtracts_the_camera_drop():
    cfg = dataclasses.replace(RAW, altitude_reference="body")
    cmd_body = once(cfg, PadMeasurement(200.0, 0.0, 0.0), 4.1)
    cmd_cam = once(RAW, PadMeasurement(200.0, 0.0, 0.0), 4.0)
    assert cmd_body.vy_m_s == pytest.approx(cmd_cam.vy_m_s)


def test_sign_conventions():
    h = 6.0
    right = once(RAW, centred(h, x_px=50.0), h)
    assert right.vy_m_s > 0 and right.vx_m_s == pytest.approx(0.0, abs=1e-9)
    ahead = once(RAW, centred(h, dy_px=-50.0), h)
    assert ahead.vx_m_s > 0 and ahead.vy_m_s == pytest.approx(0.0, abs=1e-9)
    behind = once(RAW, centred(h, dy_px=50.0), h)
    assert behind.vx_m_s < 0
    cw = once(RAW, centred(h, theta_rad=0.2), h)
    assert cw.yaw_rate_deg_s == pytest.approx(math.degrees(RAW.k3_yaw * 0.2))
    ccw = once(RAW, centred(h, theta_rad=-0.2), h)
    assert ccw.yaw_rate_deg_s < 0


def test_p_law_is_proportional():
    h = 5.0
    one = once(RAW, centred(h, x_px=40.0), h).vy_m_s
    two = once(RAW, centred(h, x_px=80.0), h).vy_m_s
    assert two == pytest.approx(2 * one) and one == pytest.approx(k1(h) * 40 * h / 640)


def test_gain_falls_with_height_so_the_speed_follows_the_angle_not_the_metres():
    # Same angular error (same pixels) high up and low down: the same speed once K1 ~ 1/h.
    high = once(RAW, centred(10.0, x_px=40.0), 10.0).vy_m_s
    mid = once(RAW, centred(5.0, x_px=40.0), 5.0).vy_m_s
    assert high == pytest.approx(mid) == pytest.approx(RAW.k1_height_m_s * 40 / 640)
    low = once(RAW, centred(1.0, x_px=40.0), 1.0).vy_m_s
    assert low == pytest.approx(RAW.k1_xy * 40 * 1.0 / 640) and low < mid


# -- clamps and rate limit ----------------------------------------------------------------------

def test_outputs_are_clamped():
    cfg = dataclasses.replace(RAW, max_xy_m_s=1.5, max_yaw_rate_deg_s=30.0)
    cmd = once(cfg, PadMeasurement(600.0, -340.0, 3.0), 10.0)
    assert math.hypot(cmd.vx_m_s, cmd.vy_m_s) == pytest.approx(1.5)
    assert cmd.vy_m_s > 0 and cmd.vx_m_s > 0          # direction kept
    assert once(cfg, PadMeasurement(60.0, -34.0, 3.0), 10.0).yaw_rate_deg_s == pytest.approx(30.0)
    assert once(cfg, PadMeasurement(0, 0, -3.0), 10.0).yaw_rate_deg_s == -30.0


def test_a_pad_at_the_view_edge_is_approached_before_it_is_turned_to():
    top_edge = PadMeasurement(0.0, -340.0, 1.0)    # ahead, 0.94 of the half-height out
    inner = PadMeasurement(0.0, -200.0, 1.0)       # 0.56: turning is safe
    approach = once(RAW, top_edge, 8.0)
    assert approach.yaw_rate_deg_s == 0.0 and approach.vx_m_s > 0.3
    assert once(RAW, inner, 8.0).yaw_rate_deg_s == pytest.approx(RAW.max_yaw_rate_deg_s)  # 1.5 rad/s, clamped
    # lost again right after: it keeps going toward where the pad was, for lost_timeout_s
    ctrl = LandingController(RAW)
    seen, t = run(ctrl, top_edge, 8.0, 0.2)
    lost, t = run(ctrl, None, 8.0, 0.5, t)
    assert lost.vx_m_s == pytest.approx(seen.vx_m_s) and not lost.land
    stopped, _ = run(ctrl, None, 8.0, RAW.lost_timeout_s, t)
    assert stopped.vx_m_s == pytest.approx(0.0, abs=1e-9)
    # lost from the middle of the view: the P part stops at once, as before
    ctrl = LandingController(RAW)
    _, t = run(ctrl, inner, 8.0, 0.2)
    assert ctrl.update(None, 8.0, t).vx_m_s == pytest.approx(0.0, abs=1e-9)


def test_velocity_command_changes_no_faster_than_max_accel():
    cfg = ControllerConfig(max_accel_m_s2=1.0, ki_ratio=0.0, k1_height_m_s=5.0)
    ctrl = LandingController(cfg)
    far = PadMeasurement(380.0, 0.0, 0.0)  # 5.9 m off, not yet at the view's edge
    speeds = [math.hypot(c.vx_m_s, c.vy_m_s)
              for c in (ctrl.update(far, 10.0, i * DT) for i in range(60))]
    assert speeds[0] == 0.0
    assert max(b - a for a, b in zip(speeds, speeds[1:])) <= 1.0 * DT + 1e-9
    assert speeds[-1] == pytest.approx(cfg.max_xy_m_s)
    # Losing the pad brings the command back to zero at the same gentle rate.
    lost = [ctrl.update(None, 10.0, 3.0 + i * DT) for i in range(60)]
    assert math.hypot(lost[0].vx_m_s, lost[0].vy_m_s) == pytest.approx(cfg.max_xy_m_s - DT)
    assert lost[-1].vx_m_s == 0.0 and lost[-1].vy_m_s == 0.0


# -- dwell, stages, descent, land ---------------------------------------------------------------

def test_descent_starts_only_after_the_dwell_inside_the_window():
    ctrl = LandingController(RAW)
    cmd, t = run(ctrl, centred(6.0), 6.0, RAW.dwell_s - 2 * DT)
    assert ctrl.stage == "align" and cmd.vz_m_s == 0.0
    cmd, t = run(ctrl, centred(6.0), 6.0, 4 * DT, t)
    assert ctrl.stage == "descend"
    cmd, t = run(ctrl, centred(6.0), 6.0, DT, t)
    assert cmd.vz_m_s > 0


@pytest.mark.parametrize("off", [
    {"x_px": 1.25 * window(6.0) * RAW.focal_px / 6.0},  # a quarter beyond the window at 6 m
    {"theta_rad": 0.08},        # heading not converged: the paper's weakness
])
def test_no_descent_while_outside_the_window(off):
    ctrl = LandingController(RAW)
    cmd, _ = run(ctrl, centred(6.0, **off), 6.0, 5.0)
    assert ctrl.stage == "align" and cmd.vz_m_s == 0.0


def test_leaving_the_window_restarts_the_dwell():
    ctrl = LandingController(RAW)
    _, t = run(ctrl, centred(6.0), 6.0, RAW.dwell_s - 2 * DT)
    _, t = run(ctrl, centred(6.0, theta_rad=0.1), 6.0, DT, t)
    _, t = run(ctrl, centred(6.0), 6.0, RAW.dwell_s - 2 * DT, t)
    assert ctrl.stage == "align"
    run(ctrl, centred(6.0), 6.0, 4 * DT, t)
    assert ctrl.stage == "descend"


def descending(cfg: ControllerConfig = RAW,
               altitude: float = 6.0) -> tuple[LandingController, float]:
    ctrl = LandingController(cfg)
    _, t = run(ctrl, centred(altitude, cfg), altitude, cfg.dwell_s + 2 * DT)
    assert ctrl.stage == "descend"
    return ctrl, t


def test_descent_law_is_faster_high_up_and_gentle_at_h_l():
    speeds = {}
    half_zone = HL + RAW.land_zone_m / 2
    for h in (half_zone, HL + 0.4, HL + 1.0, HL + 2.0, 9.0):
        ctrl, t = descending(altitude=h)
        speeds[h] = ctrl.update(centred(h), h, t).vz_m_s
    assert speeds[HL + 0.4] == pytest.approx(RAW.k2_z * 0.4 + RAW.descent_min_m_s)
    # Through the land zone it slows down towards the floor (no overshoot below H_L).
    assert speeds[half_zone] == pytest.approx(
        0.5 * (RAW.k2_z * RAW.land_zone_m / 2 + RAW.descent_min_m_s))
    assert speeds[half_zone] < speeds[HL + 0.4] < speeds[HL + 1.0] < speeds[HL + 2.0] \
        <= speeds[9.0]
    assert speeds[9.0] == RAW.descent_max_m_s


def test_descent_slows_and_stops_as_the_error_grows_but_keeps_correcting():
    ctrl, t = descending()
    window_px = window(6.0) * RAW.focal_px / 6.0
    vz = [ctrl.update(centred(6.0, x_px=k * window_px), 6.0, t + i * DT).vz_m_s
          for i, k in enumerate((0.5, 2.0, 3.5))]
    assert vz[0] > vz[1] > vz[2] == 0.0
    assert ctrl.update(centred(6.0, x_px=3.5 * window_px), 6.0, t + 1).vy_m_s > 0
    assert ctrl.update(centred(6.0, theta_rad=0.2), 6.0, t + 2).vz_m_s == 0.0


def descend_to(ctrl: LandingController, t: float, start: float, end: float, **off):
    """Centred readings while the altitude goes from ``start`` to ``end`` at 1 m/s."""
    steps = max(1, round(abs(start - end) / DT))
    cmd = None
    for i in range(1, steps + 1):
        h = start + (end - start) * i / steps
        cmd = ctrl.update(centred(h, **off), h, t + i * DT)
    return cmd, t + (steps + 1) * DT


def test_land_at_h_l_when_centred_and_latched_until_reset():
    ctrl, t = descending()
    cmd, t = descend_to(ctrl, t, 6.0, ABOVE)
    assert not cmd.land and cmd.vz_m_s > 0
    cmd, t = descend_to(ctrl, t, ABOVE, BELOW)
    assert not cmd.land                              # at rest for land_dwell_s first
    cmd, t = run(ctrl, centred(BELOW), BELOW, RAW.land_dwell_s + 0.6, t)
    assert cmd == ControlCommand(0.0, 0.0, 0.0, 0.0, True) and ctrl.stage == "landed"
    assert ctrl.altitude.altitude_m <= ZONE_TOP
    assert ctrl.update(None, None, t + DT).land
    ctrl.reset()
    assert ctrl.stage == "align" and not ctrl.update(centred(BELOW), BELOW, t + 2 * DT).land


def test_land_in_the_zone_above_h_l_without_braking_first():
    """Below ZONE_TOP a centred vehicle at rest hands over while still descending: braking at
    H_L first would overshoot it to where the square leaves the view."""
    ctrl, t = descending()
    cmd, t = descend_to(ctrl, t, 6.0, ZONE_TOP + 0.01)
    assert not cmd.land
    h = ZONE_TOP - 0.02
    cmd = ctrl.update(centred(h), h, t)
    assert not cmd.land and cmd.vz_m_s > 0
    landed = None
    for i in range(1, 20):
        h -= 0.3 * DT                                  # sinking at 0.3 m/s
        cmd = ctrl.update(centred(h), h, t + i * DT)
        if cmd.land:
            landed = h
            break
        assert cmd.vz_m_s > 0                          # no braking on the way
    assert landed is not None and landed > HL          # landed before reaching the floor


def test_at_h_l_but_off_centre_hovers_and_corrects_instead_of_landing():
    ctrl, t = descending()
    _, t = descend_to(ctrl, t, 6.0, BELOW, theta_rad=0.1)
    window_px = RAW.land_window_m * RAW.focal_px / BELOW
    cmd = ctrl.update(centred(BELOW, x_px=2 * window_px), BELOW, t)
    # Holds H_L: climbs back the few centimetres the descent overshot, corrects sideways.
    assert not cmd.land and -0.1 < cmd.vz_m_s < 0.0 and cmd.vy_m_s > 0
    cmd = ctrl.update(centred(BELOW, theta_rad=2 * RAW.land_window_rad), BELOW, t + DT)
    assert not cmd.land and cmd.yaw_rate_deg_s > 0


def test_no_land_while_the_pad_still_moves_in_the_image():
    ctrl, t = descending()
    _, t = descend_to(ctrl, t, 6.0, ABOVE)
    # Drifting through the land window at 0.2 m/s: inside it, but not at rest.
    for i in range(10):
        x_px = (-0.04 + 0.01 * i) * RAW.focal_px / BELOW
        cmd = ctrl.update(centred(BELOW, x_px=x_px), BELOW, t + i * DT)
        assert not cmd.land
    cmd, _ = run(ctrl, centred(BELOW), BELOW, 1.0, t + 10 * DT)
    assert cmd.land


def _drift_at_h_l(cfg: ControllerConfig, start_m: float, speed_m_s: float) -> float | None:
    """Hover at H_L while the pad drifts sideways from ``start_m`` at ``speed_m_s`` (slower
    than the land speed limit) until it leaves the land window; where `land` came, or None."""
    ctrl, t = descending(cfg)
    _, t = descend_to(ctrl, t, 6.0, BELOW, x_px=start_m * cfg.focal_px / BELOW)
    x = start_m
    while abs(x) <= cfg.land_window_m:
        if ctrl.update(centred(BELOW, cfg, x_px=x * cfg.focal_px / BELOW), BELOW, t).land:
            return x
        x, t = x + speed_m_s * DT, t + DT
    return None


def test_no_land_while_drifting_out_of_the_window_but_land_drifting_in():
    """Slow enough to count as at rest and inside the window for longer than the dwell, but
    drifting out: where it will be ``land_lead_s`` later is outside, so no hand-over there."""
    fixed = dataclasses.replace(RAW, land_window_relax_s=1e9)  # the window does not widen
    assert fixed.land_lead_s > 0
    assert _drift_at_h_l(fixed, 0.0, 0.045) is None
    assert _drift_at_h_l(dataclasses.replace(fixed, land_lead_s=0.0), 0.0, 0.045) is not None
    landed = _drift_at_h_l(fixed, -0.05, 0.045)       # drifting in, through the centre
    assert landed is not None and landed < 0.05 - 0.045 * fixed.land_lead_s


def test_the_land_window_widens_while_hovering_at_h_l():
    ctrl, t = descending()
    _, t = descend_to(ctrl, t, 6.0, BELOW)
    off = centred(BELOW, x_px=0.08 * RAW.focal_px / BELOW)      # 8 cm off, held there by drift
    cmd, t = run(ctrl, off, BELOW, 1.0, t)
    assert not cmd.land
    # After (0.08 / 0.05 - 1) * relax_s the window has grown to 8 cm: land.
    cmd, _ = run(ctrl, off, BELOW, 0.6 * RAW.land_window_relax_s + RAW.land_dwell_s, t)
    assert cmd.land


@pytest.mark.parametrize("bad", [0.0, 0.5, 1.0, 655.35, None, float("nan")])
def test_a_single_bad_altitude_reading_or_dropout_does_not_trip_h_l(bad):
    ctrl, t = descending(altitude=4.0)
    for i in range(10):
        ctrl.update(centred(4.0), 4.0, t + i * DT)
    cmd = ctrl.update(centred(4.0), bad, t + 10 * DT)
    assert not cmd.land and ctrl.stage == "descend"
    cmd = ctrl.update(centred(4.0), 4.0, t + 11 * DT)
    assert not cmd.land and cmd.vz_m_s > 0


def test_a_long_altitude_dropout_holds_without_landing():
    ctrl, t = descending(altitude=ABOVE)
    _, t = descend_to(ctrl, t, 6.0, ABOVE)
    cmd, t = run(ctrl, centred(ABOVE), None, 3.0, t)
    assert cmd.vz_m_s == 0.0 and cmd.vx_m_s == 0.0 and not cmd.land
    assert ctrl.altitude is None


# -- pad lost ------------------------------------------------------------------------------------

def test_pad_lost_holds_then_abandons_descent_and_climbs_to_the_ceiling():
    cfg = dataclasses.replace(RAW, lost_climb_ceiling_m=6.5)
    ctrl, t = descending(cfg)
    cmd, t = run(ctrl, None, 6.0, cfg.lost_timeout_s - 2 * DT, t)
    assert cmd == ControlCommand(0.0, 0.0, 0.0, 0.0, False) and ctrl.stage == "descend"
    cmd, t = run(ctrl, None, 6.0, 4 * DT, t)
    assert ctrl.stage == "align" and cmd.vz_m_s == pytest.approx(-cfg.lost_climb_m_s)
    assert (cmd.vx_m_s, cmd.vy_m_s, cmd.yaw_rate_deg_s) == (0.0, 0.0, 0.0)
    cmd, _ = run(ctrl, None, 6.6, 1.0, t)           # above the ceiling: hold about there
    assert abs(cmd.vz_m_s) < 0.05


@pytest.mark.parametrize("bias_m_s", [0.2, -0.2])
def test_a_vertical_velocity_bias_does_not_carry_the_vehicle_off_its_floor(bias_m_s):
    """PX4 SIH's vertical velocity estimate is off by 0.2 m/s for seconds: a vehicle told to
    hold its floor sank (or rose) by bias / K2 = 0.4 m, and below H_L the pad's centre leaves
    the view. The anchor to the commanded height path holds it within a few centimetres."""
    def settle(cfg: ControllerConfig) -> float:
        ctrl, t = descending(cfg, altitude=1.5)
        h, v = 1.5, 0.0
        for i in range(int(30 / DT)):                  # the pad 0.15 m behind: no land
            cmd = ctrl.update(centred(h, cfg, dy_px=0.15 * cfg.focal_px / h), h, t + i * DT)
            v += (cmd.vz_m_s + bias_m_s - v) * DT / 0.3  # the autopilot's lag, and its bias
            h -= v * DT
        assert ctrl.stage == "descend"
        return h

    floor = HL + RAW.descent_floor_per_m * (0.15 - RAW.land_window_m)
    anchored = settle(dataclasses.replace(RAW, vertical_anchor_gain=ControllerConfig().vertical_anchor_gain))
    assert anchored == pytest.approx(floor, abs=0.03)
    assert abs(settle(RAW) - floor) > 0.1             # without it: far off (bias / K2 below)


def test_align_holds_its_altitude_with_the_rangefinder():
    """The autopilot's own altitude hold under v_z = 0 is not enough: PX4 SIH's vertical
    velocity estimate is off by 0.2 m/s, so the DUT holds the altitude it started aligning at."""
    ctrl = LandingController(RAW)
    far = centred(6.0, x_px=200.0)                    # far off the pad: aligning, not descending
    ctrl.update(far, 6.0, 0.0)
    for i in range(1, 60):                            # the vehicle climbs 0.5 m ...
        cmd = ctrl.update(far, 6.0 + 0.5 * i / 59, i * DT)
    assert ctrl.stage == "align"
    assert cmd.vz_m_s == pytest.approx(RAW.altitude_hold_gain * 0.5, abs=0.05)  # ... back down


def test_non_finite_measurement_counts_as_pad_lost():
    cmd = LandingController(RAW).update(PadMeasurement(float("nan"), 0.0, 0.0), 5.0, 0.0)
    assert cmd == ControlCommand(0.0, 0.0, 0.0, 0.0, False)


# -- heading near +/- pi, integral, time --------------------------------------------------------

def test_heading_noise_across_pi_does_not_reverse_the_turn():
    ctrl = LandingController(RAW)
    rates = [ctrl.update(centred(6.0, theta_rad=th), 6.0, i * DT).yaw_rate_deg_s
             for i, th in enumerate((3.10, -3.12, 3.13, -3.10))]
    assert all(r > 0 for r in rates)
    # Once clearly on the other side, the short way is taken again.
    assert ctrl.update(centred(6.0, theta_rad=-2.0), 6.0, 1.0).yaw_rate_deg_s < 0


def test_integral_builds_up_only_near_the_pad_and_is_bounded():
    cfg = ControllerConfig(max_accel_m_s2=1e9, ki_ratio=0.25)
    near = centred(5.0, cfg, x_px=20.0)               # 0.16 m right
    ctrl = LandingController(cfg)
    ctrl.update(near, 5.0, 0.0)
    first = ctrl.update(near, 5.0, DT).vy_m_s
    later, _ = run(ctrl, near, 5.0, 3.0, 2 * DT)
    assert later.vy_m_s > first
    much_later, _ = run(ctrl, near, 5.0, 60.0, 5.0)
    gain = k1(5.0, cfg)
    p_part = gain * near.x_px * 5.0 / cfg.focal_px
    assert first == pytest.approx(p_part + cfg.ki_ratio * gain * p_part * DT)
    assert much_later.vy_m_s == pytest.approx(p_part + cfg.integral_limit_m_s)
    far = LandingController(cfg)
    run(far, centred(5.0, cfg, x_px=300.0), 5.0, 3.0)   # 2.4 m off: no windup
    assert far.update(near, 5.0, 3.0).vy_m_s == pytest.approx(first)


def test_time_going_back_is_tolerated_and_non_finite_time_rejected():
    ctrl = LandingController()
    ctrl.update(centred(5.0), 5.0, 10.0)
    cmd = ctrl.update(centred(5.0, x_px=100.0), 5.0, 9.0)
    assert cmd.vy_m_s == 0.0                          # dt counted as 0: no jump
    with pytest.raises(ValueError, match="t_s"):
        ctrl.update(None, 5.0, float("nan"))


@pytest.mark.parametrize("kwargs", [
    {"k1_xy": 0.0}, {"k1_height_m_s": -1.0}, {"land_max_speed_m_s": 0.0}, {"focal_px": -1.0},
    {"dwell_s": -0.1}, {"altitude_reference": "sea"},
    {"descent_min_m_s": 2.0, "descent_max_m_s": 1.0}, {"descent_stop_factor": 1.0},
    {"land_altitude_m": float("nan")},
])
def test_bad_config_is_a_value_error(kwargs):
    with pytest.raises(ValueError):
        ControllerConfig(**kwargs)


def test_pad_lost_just_above_h_l_while_centred_lands_instead_of_climbing():
    ctrl, t = descending()
    _, t = descend_to(ctrl, t, 6.0, HL + 0.2)
    cmd, t = run(ctrl, None, HL + 0.2, RAW.lost_land_s - DT, t)
    assert not cmd.land
    cmd, _ = run(ctrl, None, HL + 0.2, 3 * DT, t)
    assert cmd.land and ctrl.stage == "landed"


@pytest.mark.parametrize("case", ["off_centre", "too_high"])
def test_pad_lost_off_centre_or_high_up_does_not_land(case):
    ctrl, t = descending()
    h = HL + 0.2 if case == "off_centre" else HL + RAW.lost_land_margin_m + 1.0
    x_px = 3 * RAW.land_window_m * RAW.focal_px / h if case == "off_centre" else 0.0
    _, t = descend_to(ctrl, t, 6.0, h, x_px=x_px)
    cmd, _ = run(ctrl, None, h, RAW.lost_timeout_s + 0.5, t)
    assert not cmd.land and cmd.vz_m_s < 0          # climbing to look for it


def test_descent_floor_rises_with_the_offset_so_the_pad_stays_in_view():
    """The camera looks down 0.5 m ahead of the centre of mass and the view is short (16:9) fore
    and aft: a pad behind needs the most height to stay in view, one to the side 0.56 of it,
    one ahead none."""
    h = HL + 0.25

    def down_speed(**off) -> float:
        ctrl, t = descending()
        _, t = descend_to(ctrl, t, 6.0, h)
        cmd, _ = run(ctrl, centred(h, **off), h, 0.5, t)
        return cmd.vz_m_s

    px = 0.25 * RAW.focal_px / h
    assert down_speed(dy_px=px) < 0      # 0.25 m behind: floor HL + 1.8 * 0.2 = HL + 0.36 > h
    assert down_speed(x_px=px) > 0       # to the side: floor HL + 1.8 * 0.09 = HL + 0.16 < h
    assert down_speed(x_px=2 * px) < 0   # 0.5 m to the side: HL + 1.8 * 0.23 > h
    assert down_speed(dy_px=-px) > 0     # ahead: on down (slower, as any error slows it)
    assert down_speed() > down_speed(dy_px=-px)


def test_pad_lost_keeps_the_drift_compensation_the_integral_learnt():
    # A constant 5 cm offset to the right (as a drifting autopilot holds it) builds the integral.
    cfg = ControllerConfig(max_accel_m_s2=1e9, ki_ratio=0.25)
    ctrl = LandingController(cfg)
    off = centred(3.0, cfg, x_px=0.05 * cfg.focal_px / 3.0)
    seen, t = run(ctrl, off, 3.0, 3.0)
    integral_vy = seen.vy_m_s - k1(3.0, cfg) * 0.05
    assert integral_vy > 0.01
    lost, _ = run(ctrl, None, 3.0, 0.5, t)
    assert lost.vy_m_s == pytest.approx(integral_vy) and lost.yaw_rate_deg_s == 0.0


def test_pad_lost_low_climbs_at_once_and_steers_back_to_where_it_was_seen():
    """Near H_L the pad slips out past the view's edge: the vehicle widens the view at once and
    goes on toward the pad's last place (the P part, decaying as if the vehicle covered the
    distance); a pad lost high up is held for lost_timeout_s first (test above)."""
    h = 1.5
    ctrl, t = descending()
    _, t = descend_to(ctrl, t, 6.0, h)
    off = 0.2                                          # last seen 0.2 m to the right
    # (descend_to stops dead from 1 m/s: the filtered altitude takes a few readings to settle)
    seen, t = run(ctrl, centred(h, x_px=off * RAW.focal_px / h), h, 8 * DT, t)
    assert seen.vy_m_s == pytest.approx(k1(h) * off, rel=0.05)
    lost = [ctrl.update(None, h, t + i * DT) for i in range(round(RAW.lost_timeout_s / DT) - 1)]
    assert all(cmd.vz_m_s == pytest.approx(-RAW.lost_climb_m_s) for cmd in lost)
    assert lost[0].vy_m_s == pytest.approx(seen.vy_m_s, rel=0.1)
    assert all(a.vy_m_s > b.vy_m_s > 0 for a, b in zip(lost, lost[1:]))
    steered = sum(cmd.vy_m_s for cmd in lost) * DT   # the distance it was told to cover
    assert 0.7 * off < steered < off
    assert ctrl.stage == "descend" and all(cmd.yaw_rate_deg_s == 0.0 for cmd in lost)
    found, _ = run(ctrl, centred(h + 0.3), h + 0.3, DT, t + len(lost) * DT)
    assert ctrl.stage == "descend" and found.vz_m_s > 0   # seen again in time: on down
