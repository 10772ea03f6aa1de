import math

import pytest

from companion.safety import (SafetyConfig, Setpoint, SetpointWatchdog, WatchdogState, ZERO,
                              clamp, geofence_violation)
from sitl.pose import Pose

CONFIG = SafetyConfig(max_horizontal_speed_m_s=2.0, max_vertical_speed_m_s=1.0,
                      max_yaw_rate_deg_s=30.0, watchdog_s=0.5, watchdog_abort_s=2.0)


def test_clamp_keeps_direction_and_limits_each_axis() -> None:
    out = clamp(Setpoint(3.0, 4.0, -5.0, 90.0), CONFIG)
    assert math.hypot(out.forward_m_s, out.right_m_s) == pytest.approx(2.0)
    assert out.forward_m_s / out.right_m_s == pytest.approx(0.75)
    assert (out.down_m_s, out.yaw_rate_deg_s) == (-1.0, 30.0)
    small = Setpoint(0.1, -0.2, 0.3, -4.0)
    assert clamp(small, CONFIG) == small


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_setpoints_are_rejected(bad: float) -> None:
    assert clamp(Setpoint(0.0, bad, 0.0, 0.0), CONFIG) is None


def test_watchdog_fails_closed_then_aborts_and_counts_trips() -> None:
    dog = SetpointWatchdog(CONFIG, start_s=0.0)
    go = Setpoint(1.0, 0.0, 0.5, 10.0)
    dog.accept(go, 1.0)
    assert dog.output(1.4) == (go, WatchdogState.LIVE)
    assert dog.output(1.6) == (ZERO, WatchdogState.STALE)      # never replays the old setpoint
    assert dog.output(2.9) == (ZERO, WatchdogState.STALE)
    assert dog.output(3.1) == (ZERO, WatchdogState.ABORT)
    assert dog.trips == 1
    dog.accept(go, 4.0)
    assert dog.output(4.1)[1] is WatchdogState.LIVE
    dog.output(5.0)
    assert dog.trips == 2


def test_geofence() -> None:
    assert geofence_violation(Pose(3.0, 4.0, -5.0), CONFIG) is None
    assert "from the pad" in geofence_violation(Pose(12.0, 9.1, -5.0), CONFIG)
    assert "altitude" in geofence_violation(Pose(0.0, 0.0, -25.0), CONFIG)


def test_bad_config_is_refused() -> None:
    with pytest.raises(ValueError, match="watchdog_s"):
        SafetyConfig(watchdog_s=0)
