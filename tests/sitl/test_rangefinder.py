"""The rangefinder: geometry along the tilted mount axis, limits, seeded noise and faults."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sitl.pose import Pose
from sitl.rangefinder import Rangefinder, RangefinderParams


def test_level_reads_mount_height() -> None:
    sensor = Rangefinder(RangefinderParams.ideal())
    assert sensor.measure(Pose.from_cli(3, -2, 5.0, 77)) == pytest.approx(4.9)


@given(alt=st.floats(1.0, 30.0), roll=st.floats(-60, 60), pitch=st.floats(-60, 60),
       yaw=st.floats(0, 360))
def test_tilted_axis_reads_slant_range(alt: float, roll: float, pitch: float, yaw: float) -> None:
    # Independent geometry: the mount point's height over the ground divided by the cosine of
    # the angle between the body's down axis and the vertical, cos(roll) * cos(pitch).
    params = RangefinderParams.ideal(mount_forward_m=0.0, mount_down_m=0.0, max_m=1000.0)
    reading = Rangefinder(params).measure(Pose.from_cli(0, 0, alt, yaw, roll, pitch))
    expected = alt / (math.cos(math.radians(roll)) * math.cos(math.radians(pitch)))
    assert reading == pytest.approx(expected, rel=1e-9)


def test_mount_offset_moves_with_pitch() -> None:
    # Nose up by p: the mount 0.5 m ahead rises by 0.5 sin p, 0.1 m below drops by 0.1 cos p.
    p = math.radians(10)
    reading = Rangefinder(RangefinderParams.ideal()).measure(Pose.from_cli(0, 0, 5, 0,
                                                                           pitch_deg=10))
    height = 5 + 0.5 * math.sin(p) - 0.1 * math.cos(p)
    assert reading == pytest.approx(height / math.cos(p))


def test_limits_and_pointing_away_give_none() -> None:
    sensor = Rangefinder(RangefinderParams.ideal(min_m=0.3, max_m=10.0))
    assert sensor.measure(Pose.from_cli(0, 0, 12, 0)) is None
    assert sensor.measure(Pose.from_cli(0, 0, 0.3, 0)) is None
    assert sensor.measure(Pose.from_cli(0, 0, 5, 0, roll_deg=95)) is None
    # Rolled 80 degrees the slant range (28 m) is beyond the limit; at 40 degrees it is not.
    assert sensor.measure(Pose.from_cli(0, 0, 5, 0, roll_deg=80)) is None
    r = math.radians(40)
    assert sensor.measure(Pose.from_cli(0, 0, 5, 0, roll_deg=40)) == pytest.approx(
        (5 - 0.1 * math.cos(r)) / math.cos(r))
    with pytest.raises(ValueError):
        RangefinderParams(min_m=5, max_m=1)
    with pytest.raises(ValueError):
        RangefinderParams(dropout_prob=1.5)


def test_noise_outliers_and_dropouts_have_the_configured_rates() -> None:
    params = RangefinderParams(noise_std_m=0.05, noise_rel=0.0, outlier_prob=0.02,
                               dropout_prob=0.1)
    sensor = Rangefinder(params, seed=42)
    pose = Pose.from_cli(0, 0, 8.1, 0)
    readings = [sensor.measure(pose) for _ in range(20000)]
    valid = np.array([r for r in readings if r is not None])
    dropouts = 1 - len(valid) / len(readings)
    assert dropouts == pytest.approx(0.1, abs=0.01)
    outliers = np.abs(valid - 8.0) > 0.5
    assert outliers.mean() == pytest.approx(0.02, abs=0.006)
    good = valid[~outliers]
    assert good.mean() == pytest.approx(8.0, abs=0.003)
    assert good.std() == pytest.approx(0.05, rel=0.05)


def test_same_seed_replays_and_other_seed_differs() -> None:
    poses = [Pose.from_cli(0, 0, 2 + 0.1 * i, 0, 3.0, -2.0) for i in range(200)]

    def run(seed: int | np.random.Generator) -> list[float | None]:
        sensor = Rangefinder(RangefinderParams(dropout_prob=0.1), seed=seed)
        return [sensor.measure(p) for p in poses]

    first = run(7)
    assert run(7) == first
    assert run(np.random.default_rng(7)) == first
    assert run(8) != first
    assert None in first
