from companion.clock import LockstepClock, WallClock
import pytest


def test_lockstep_sleep_advances_in_ticks() -> None:
    stepped: list[float] = []
    clock = LockstepClock(stepped.append, tick_s=0.01)
    clock.sleep(0.05)
    assert len(stepped) == 5 and clock.now() == pytest.approx(0.05)
    clock.sleep(0.0)  # a polling loop still makes progress
    assert len(stepped) == 6 and clock.now() == pytest.approx(0.06)


def test_wall_clock_rejects_bad_speed() -> None:
    with pytest.raises(ValueError, match="speed_factor"):
        WallClock(0)
