"""The true position from a SITL, without the centimetre steps of its degE7 encoding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.world_pose import PositionSmoother

STEP_M = 0.0111  # 1e-7 degree of latitude


def _quantized(x: float) -> float:
    return round(x / STEP_M) * STEP_M


def test_a_slow_drift_is_smooth_and_true_despite_the_encoding() -> None:
    smoother, dt, speed = PositionSmoother(), 0.05, 0.02   # 20 Hz, 2 cm/s north
    rng = np.random.default_rng(1)
    raw, smooth, truth = [], [], []
    for k in range(400):
        t = k * dt + rng.uniform(0, 0.005)  # arrival jitter
        north = 0.3 + speed * t
        raw.append(_quantized(north))
        smooth.append(smoother.update(t, (raw[-1], 0.0, -1.0), (speed, 0.0, 0.0))[0])
        truth.append(north)
    settled = slice(40, None)
    steps_raw = np.abs(np.diff(raw))[settled]
    steps = np.abs(np.diff(smooth))[settled]
    assert steps_raw.max() == pytest.approx(STEP_M, rel=0.01)   # the encoding jumps ...
    assert steps.max() < 0.25 * STEP_M                          # ... the smoothed pose does not
    assert np.abs(np.array(smooth) - truth)[settled].max() < 0.5 * STEP_M + 1e-3


def test_the_same_sample_twice_changes_nothing_and_a_jump_restarts() -> None:
    smoother = PositionSmoother()
    first = smoother.update(1.0, (1.0, 2.0, -3.0), (0.0, 0.0, 0.0))
    assert first == (1.0, 2.0, -3.0)
    assert smoother.update(1.0, (1.0, 2.0, -3.0), (0.0, 0.0, 0.0)) == first
    # 1 m in 50 ms at rest is not motion: a new simulation (or a reset) - take it as it is
    assert smoother.update(1.05, (2.0, 2.0, -3.0), (0.0, 0.0, 0.0)) == (2.0, 2.0, -3.0)
    # a long gap: no prediction over it
    assert smoother.update(5.0, (0.0, 0.0, -1.0), (1.0, 0.0, 0.0)) == (0.0, 0.0, -1.0)


def test_a_fast_move_is_followed_without_lag() -> None:
    smoother, dt = PositionSmoother(), 0.05
    for k in range(100):
        t = k * dt
        north = 2.0 * t  # 2 m/s
        got = smoother.update(t, (_quantized(north), 0.0, 0.0), (2.0, 0.0, 0.0))
    assert math.isclose(got[0], north, abs_tol=STEP_M)


def test_a_wrong_velocity_cannot_pull_it_more_than_a_step_from_the_reading() -> None:
    smoother = PositionSmoother()
    for k in range(200):  # standing still, but the message says 0.5 m/s north
        got = smoother.update(k * 0.05, (1.0, 2.0, -3.0), (0.5, 0.0, 0.0))
    assert abs(got[0] - 1.0) <= 0.0121 and got[1:] == (2.0, -3.0)
