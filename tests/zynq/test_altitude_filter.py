"""The altitude filter: outliers, dropouts, a real step, and a descent it must follow."""

from __future__ import annotations

import numpy as np
import pytest

from zynq.altitude_filter import AltitudeFilter, AltitudeFilterConfig

RATE_HZ = 20.0


def feed(filt: AltitudeFilter, readings, t0: float = 0.0):
    """Feed readings at RATE_HZ; returns the estimates."""
    return [filt.update(r, t0 + i / RATE_HZ) for i, r in enumerate(readings)]


def test_first_valid_reading_initialises_and_out_of_range_is_dropped():
    filt = AltitudeFilter()
    assert filt.update(None, 0.0) is None
    assert filt.update(0.0, 0.05) is None          # PX4 reads 0 before takeoff
    assert filt.update(655.35, 0.10) is None       # wrapped reading
    assert filt.update(float("nan"), 0.15) is None
    est = filt.update(7.5, 0.2)
    assert est is not None and est.measured and est.altitude_m == pytest.approx(7.5)
    assert filt.rejected_count == 3


@pytest.mark.parametrize("spike", [0.0, 0.5, 1.2, 3.0, 655.35, 40.0])
def test_single_spike_of_any_size_does_not_move_the_estimate(spike):
    rng = np.random.default_rng(1)
    truth = 2.3
    readings = list(truth + rng.normal(0, 0.01, 40))
    readings[25] = spike
    estimates = feed(AltitudeFilter(), readings)
    altitudes = [e.altitude_m for e in estimates if e is not None]
    assert len(altitudes) == 40
    assert max(abs(a - truth) for a in altitudes) < 0.05


def test_two_consecutive_gross_outliers_are_gated_out():
    readings = [5.0] * 20 + [0.3, 0.3] + [5.0] * 10
    estimates = feed(AltitudeFilter(), readings)
    assert min(e.altitude_m for e in estimates) > 4.9


def test_dropout_coasts_then_becomes_unknown_then_recovers():
    cfg = AltitudeFilterConfig(max_coast_s=0.5)
    filt = AltitudeFilter(cfg)
    feed(filt, [4.0] * 10)                                   # t = 0 .. 0.45
    coast = filt.update(None, 0.45 + 0.3)
    assert coast is not None and not coast.measured
    assert coast.altitude_m == pytest.approx(4.0, abs=0.05)
    assert filt.update(None, 0.45 + 0.6) is None             # longer than max_coast_s
    back = filt.update(3.0, 2.0)                             # 1.5 s later the vehicle moved: accept
    assert back is not None and back.measured and back.altitude_m == pytest.approx(3.5, abs=0.6)


def test_real_step_is_followed_after_a_few_readings():
    cfg = AltitudeFilterConfig()
    readings = [8.0] * 20 + [6.0] * 10                       # flew over a 2 m box
    estimates = feed(AltitudeFilter(cfg), readings)
    after = [e.altitude_m for e in estimates[20:]]
    # The first readings of the step are held back (they could be outliers), then it is taken.
    assert after[0] == pytest.approx(8.0, abs=0.01)
    settle = next(i for i, a in enumerate(after) if abs(a - 6.0) < 0.05)
    assert 1 <= settle <= cfg.step_confirm + 2
    assert after[-1] == pytest.approx(6.0, abs=0.01)


def test_wrong_first_reading_is_corrected_by_the_step_rule():
    readings = [1.5] + [8.0] * 10
    estimates = feed(AltitudeFilter(), readings)
    assert estimates[-1].altitude_m == pytest.approx(8.0, abs=0.01)


def test_follows_a_steady_descent_with_small_lag_and_estimates_the_rate():
    rng = np.random.default_rng(7)
    t = np.arange(0, 6, 1 / RATE_HZ)
    truth = 8.0 - 1.2 * t
    estimates = feed(AltitudeFilter(), truth + rng.normal(0, 0.02, t.size))
    late = estimates[-20:]
    assert all(abs(e.altitude_m - h) < 0.12 for e, h in zip(late, truth[-20:]))
    assert np.mean([e.climb_rate_m_s for e in late]) == pytest.approx(-1.2, abs=0.15)


def test_a_steady_descent_is_not_read_a_reading_late():
    """The median of a ramp's last three readings is the middle one; carried to now at the
    estimated rate it is not: at 25 Hz and 0.4 m/s a reading late is 1.6 cm high."""
    rng = np.random.default_rng(3)
    t = np.arange(0, 8, 1 / 25)
    truth = 4.0 - 0.4 * t
    filt = AltitudeFilter()
    estimates = [filt.update(z, ti) for z, ti in zip(truth + rng.normal(0, 0.005, t.size), t)]
    late = np.array([e.altitude_m for e in estimates[-100:]]) - truth[-100:]
    assert abs(late.mean()) < 0.004


def test_reset_forgets_everything():
    filt = AltitudeFilter()
    feed(filt, [5.0] * 5)
    filt.reset()
    assert filt.update(None, 1.0) is None
    assert filt.update(2.0, 1.1).altitude_m == pytest.approx(2.0)


@pytest.mark.parametrize("kwargs", [
    {"min_valid_m": 5.0, "max_valid_m": 1.0}, {"gate_m": 0.0}, {"step_confirm": 0},
    {"alpha": 0.0}, {"beta": 1.0}, {"max_coast_s": -1.0},
])
def test_bad_config_is_a_value_error(kwargs):
    with pytest.raises(ValueError):
        AltitudeFilterConfig(**kwargs)
