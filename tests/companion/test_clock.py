import pytest

from companion.clock import LockstepClock, Ticker, WallClock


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


def _cycle_starts(clock: LockstepClock, period_s: float, work_s: float, cycles: int) -> list[float]:
    """When each of ``cycles`` cycles began, each doing ``work_s`` of work on ``clock``."""
    ticker, starts = Ticker(clock, period_s), []
    for _ in range(cycles):
        starts.append(clock.now())
        clock.sleep(work_s)
        ticker.wait()
    return starts


def test_a_ticker_keeps_the_period_whatever_the_work_takes() -> None:
    clock = LockstepClock(lambda dt: None, tick_s=0.01)
    starts = _cycle_starts(clock, 0.04, 0.03, 6)
    assert starts == pytest.approx([0.0, 0.04, 0.08, 0.12, 0.16, 0.20])


def test_a_cycle_that_overran_starts_the_next_at_once_without_a_burst() -> None:
    clock = LockstepClock(lambda dt: None, tick_s=0.01)
    starts = _cycle_starts(clock, 0.04, 0.07, 4)
    gaps = [b - a for a, b in zip(starts, starts[1:])]
    # the work's own 0.07 s and the lockstep clock's least step: never the missed ticks at once
    assert gaps == pytest.approx([0.08, 0.08, 0.08])


def test_a_ticker_with_no_work_sleeps_whole_periods() -> None:
    stepped: list[float] = []
    clock = LockstepClock(stepped.append, tick_s=0.01)
    _cycle_starts(clock, 0.04, 0.0, 3)
    assert len(stepped) == 12  # the same ticks as sleeping 0.04 s each cycle


def test_a_ticker_on_the_wall_clock_keeps_the_period() -> None:
    import time

    clock = WallClock()
    ticker, starts = Ticker(clock, 0.05), []
    for _ in range(5):
        starts.append(clock.now())
        time.sleep(0.03)
        ticker.wait()
    # five cycles of 0.03 s of work: 0.25 s with the ticker, 0.4 s sleeping a period after each
    assert clock.now() - starts[0] < 0.35


def test_a_ticker_needs_a_positive_period() -> None:
    with pytest.raises(ValueError, match="period"):
        Ticker(WallClock(), 0.0)
