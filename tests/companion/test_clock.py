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


def test_a_paced_lockstep_clock_keeps_to_the_wall_clock_from_when_pacing_began() -> None:
    import time

    stepped: list[float] = []
    clock = LockstepClock(stepped.append, tick_s=0.01)
    started = time.monotonic()
    clock.sleep(5.0)  # unpaced: as fast as the steps go
    assert time.monotonic() - started < 1.0
    clock.pace(2.0)
    started = time.monotonic()
    clock.sleep(0.6)  # 0.6 s simulated at twice the wall clock: 0.3 s of wall time
    assert time.monotonic() - started >= 0.29
    assert len(stepped) == 560 and clock.now() == pytest.approx(5.6)  # the same ticks


def test_a_pace_must_be_positive() -> None:
    with pytest.raises(ValueError, match="pace"):
        LockstepClock(lambda dt: None).pace(0.0)
