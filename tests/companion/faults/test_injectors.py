"""Each fault injector on its own: rates, order, timing, and the trial's seed deciding it all."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.dut_link import InProcessTwin
from companion.faults import FaultSpecError, TrialFaults, parse_faults
from companion.faults.injectors import (DelayLine, FaultCounts, FrameDrops, NoisyLink,
                                        RangefinderFaults, VideoDelay)
from sitl.pose import Pose
from zynq.firmware import default_firmware
from zynq.video import FrameMode


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t


def twin_line() -> InProcessTwin:
    """The real in-process twin's byte link (what the rig wraps)."""
    return InProcessTwin(default_firmware(FrameMode.EVERY))


def test_serial_noise_corrupts_bytes_at_its_rate_and_always_changes_them():
    counts, clock = FaultCounts(), Clock()
    link = NoisyLink(twin_line(), (1,), clock.now, counts, burst_every_s=math.inf)
    data = bytes(range(256)) * 4000                     # 1 024 000 bytes
    out = link._corrupt(data, toward_dut=True)
    changed = sum(a != b for a, b in zip(out, data))
    assert len(out) == len(data) and changed == counts.serial_bytes_corrupted
    assert 0.0009 < changed / len(data) < 0.0011       # p = 1e-3, +/- 3 sigma


def test_serial_noise_bursts_5_to_20_bytes_about_every_ten_seconds():
    counts, clock = FaultCounts(), Clock()
    link = NoisyLink(twin_line(), (2,), clock.now, counts, byte_p=0.0)
    grown = []
    for second in range(1000):
        clock.t = float(second)
        grown.append(len(link._corrupt(b"x" * 10, toward_dut=second % 2 == 0)) - 10)
    bursts = [g for g in grown if g]
    assert len(bursts) == counts.serial_bursts and 70 <= len(bursts) <= 130
    assert min(bursts) >= 5 and max(bursts) <= 20


def test_serial_noise_is_not_shifted_by_an_extra_chunk():
    """A resend that one run makes and another does not (the link's recovery waits on the
    wall clock) leaves every other chunk's corruption as it was."""
    def corruptions(extra: bool) -> list[bytes]:
        clock = Clock()
        link = NoisyLink(twin_line(), (5,), clock.now, FaultCounts(), byte_p=0.05,
                         burst_every_s=math.inf)
        out = []
        for step in range(200):
            clock.t = step * 0.04
            if extra and step == 50:
                link._corrupt(b"Am03Ac12", toward_dut=True)
            out.append(link._corrupt(b"Am03Ac12C0100S0040", toward_dut=True))
        return out

    plain, resent = corruptions(False), corruptions(True)
    assert plain == resent and len(set(plain)) > 10


def test_serial_noise_reaches_the_twin_and_the_link_recovers():
    """Garbage in both directions: the twin's decoder and the PC's drop it and go on."""
    from companion.dut_link import DutLink

    counts, clock = FaultCounts(), Clock()
    twin = twin_line()
    noisy = NoisyLink(twin, (2,), clock.now, counts, byte_p=0.02,
                      burst_every_s=0.5)
    link = DutLink(noisy, twin, timeout_s=0.5, retry_s=0.05)
    for attempt in range(5):                # T111 itself may be garbled: the link retries
        clock.t += 1.0
        try:
            link.start(timeout_s=2.0)
            break
        except Exception:  # noqa: BLE001 - a garbled ack is one of the outcomes under test
            continue
    assert link.running and counts.serial_bytes_corrupted > 0


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 0.05), min_size=1, max_size=60), st.integers(0, 2**32 - 1))
def test_serial_latency_keeps_the_order_and_delays_each_line_20_to_80_ms(gaps, seed):
    line: DelayLine[int] = DelayLine(np.random.default_rng(seed), 0.02, 0.08, FaultCounts())
    t, put_at, out = 0.0, [], []
    for i, gap in enumerate(gaps):
        t += gap
        line.put(i, t)
        put_at.append(t)
        out += [(v, t) for v in line.take(t)]
    out += [(v, t + 1.0) for v in line.take(t + 1.0)]
    assert [v for v, _ in out] == list(range(len(gaps)))       # all, in order
    for value, taken in out:
        assert taken >= put_at[value] + 0.02 - 1e-12           # never early
    # and never later than needed for order: the first one leaves within 80 ms of its put
    first = DelayLine(np.random.default_rng(seed), 0.02, 0.08, FaultCounts())
    first.put("x", 0.0)
    assert first.take(0.0801) == ["x"]


def test_frame_drops_lose_a_tenth_of_the_frames_in_bursts_of_at_most_five():
    counts = FaultCounts()
    drops = FrameDrops(np.random.default_rng(3), counts)
    pattern = [drops.drop() for _ in range(50_000)]
    assert 0.09 < sum(pattern) / len(pattern) < 0.11
    assert counts.frames_dropped == sum(pattern)
    runs = _runs(pattern)
    assert max(runs) == 5 and 2.5 < np.mean(runs) < 3.5      # bursts of 1-5, mean 3


def test_video_latency_shows_the_pose_of_100_ms_ago():
    delay = VideoDelay(FaultCounts(), delay_s=0.1)
    seen = [delay.pose(Pose(north_m=0.01 * i), i * 0.04).north_m for i in range(20)]
    assert seen[0] == seen[1] == seen[2] == 0.0          # nothing older yet
    for i in range(3, 20):
        # the newest frame at least 0.1 s old: 3 frames of 40 ms back
        assert seen[i] == pytest.approx(0.01 * (i - 3))


def test_rangefinder_faults_rates_and_one_dropout_on_the_way_down():
    counts = FaultCounts()
    faults = RangefinderFaults(np.random.default_rng(4), counts)
    readings = []
    for i in range(20_000):
        t = i * 0.04
        altitude = max(0.5, 8.0 - 0.05 * t)                 # descending from 8 m
        readings.append((t, altitude, faults.reading(altitude, t)))
    n = len(readings) - counts.range_dropout_readings
    assert 0.04 < counts.range_outliers / n < 0.06
    assert 0.015 < counts.range_invalid / n < 0.025
    assert all(0.1 <= r <= 40.0 for _, a, r in readings if r not in (0.0, a))
    # the dropout: 1 s of 40 ms readings, once, somewhere between 4.5 and 1.5 m
    assert counts.range_dropout_readings == 25
    invalid_run = max((run for run in _runs([r == 0.0 for _, _, r in readings])), default=0)
    assert invalid_run >= 25
    start = next(i for i, (_, _, r) in enumerate(readings)
                 if all(readings[j][2] == 0.0 for j in range(i, i + 25)))
    assert 1.5 <= readings[start][1] <= 4.5


def _runs(flags: list[bool]) -> list[int]:
    runs, run = [], 0
    for flag in flags + [False]:
        if flag:
            run += 1
        elif run:
            runs.append(run)
            run = 0
    return runs


def test_profiles_parse_expand_and_reject_unknown_names():
    assert parse_faults("") == ()
    assert parse_faults("wind, frame-drops,wind") == ("frame-drops", "wind")
    assert parse_faults("mild") == ("serial-noise", "serial-latency", "frame-drops",
                                    "rangefinder", "mavlink-loss")
    with pytest.raises(FaultSpecError, match=r"unknown fault profile 'gusts'; valid: .*wind"):
        parse_faults("mild,gusts")


def test_a_profile_draws_the_same_faults_whatever_else_is_injected():
    """Seeded per profile: adding one profile does not change what another does."""
    def frame_pattern(profiles):
        faults = TrialFaults(profiles, seed=7)
        return [faults.drop_frame() for _ in range(500)]

    alone = frame_pattern(("frame-drops",))
    assert alone == frame_pattern(("frame-drops", "rangefinder", "serial-latency"))
    assert alone != [TrialFaults(("frame-drops",), seed=8).drop_frame() for _ in range(500)]


def test_no_faults_passes_everything_through():
    faults = TrialFaults()
    pose = Pose(north_m=1.0)
    assert faults.camera_pose(pose, 0.0) is pose and not faults.drop_frame()
    assert faults.range_reading(3.2, 0.0) == 3.2 and faults.altitude_answer(3.2, 0.0) == 3.2
    assert faults.reply(None, 0.0) is None and faults.label == ""
    assert all(v == 0 for v in faults.counts.as_dict().values())


def test_wind_is_seeded_three_metres_per_second_with_gusts():
    from sitl.vehicle.params import VehicleParams

    params = TrialFaults(("wind",), seed=3).vehicle_params(VehicleParams())
    assert math.hypot(*params.wind_ned_mps[:2]) == pytest.approx(3.0)
    assert params.gust_sigma_mps > 0
    again = TrialFaults(("wind",), seed=3).vehicle_params(VehicleParams())
    assert again.wind_ned_mps == params.wind_ned_mps


def test_rig_refuses_faults_it_cannot_inject():
    from companion.rig import RigConfig

    with pytest.raises(ValueError, match="built-in vehicle"):
        RigConfig(fc="udpin://127.0.0.1:14540", i_understand_this_flies=True, faults="wind")
    with pytest.raises(ValueError, match="serial-noise"):
        RigConfig(dut="twin-pty", faults="serial-noise")
    with pytest.raises(ValueError, match="dut-reset"):
        RigConfig(dut="/dev/ttyUSB1", faults="dut-reset")
    with pytest.raises(ValueError, match="TCP link"):
        RigConfig(launch="ardupilot", launch_path="arducopter", faults="mavlink-loss")
    with pytest.raises(FaultSpecError):
        RigConfig(faults="bogus")


def test_mavlink_relay_loses_a_tenth_each_way_and_delays_the_rest_at_most_50_ms():
    import socket

    from companion.faults.relay import LossyRelay

    clock, counts = Clock(), FaultCounts()
    companion = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    autopilot = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for sock in (companion, autopilot):
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.0)
    relay = LossyRelay(companion.getsockname()[1], np.random.default_rng(9), counts, clock.now)
    try:
        sent_at: dict[bytes, float] = {}
        arrived: dict[bytes, float] = {}
        replies = 0
        for i in range(2000):
            clock.t = i * 0.01
            packet = f"up {i}".encode()
            autopilot.sendto(packet, ("127.0.0.1", relay.autopilot_port))
            sent_at[packet] = clock.t
            relay.pump()
            for sock, up in ((companion, True), (autopilot, False)):
                while True:
                    try:
                        data, sender = sock.recvfrom(100)
                    except BlockingIOError:
                        break
                    if up:
                        arrived[data] = clock.t
                        companion.sendto(b"down " + data, sender)  # answer the relay
                    else:
                        replies += 1
        lost_up = 1 - len(arrived) / len(sent_at)
        assert 0.08 < lost_up < 0.12
        assert all(0.0 <= arrived[p] - sent_at[p] <= 0.05 + 0.01 for p in arrived)
        assert 0.75 < replies / len(arrived) < 0.95          # the way back loses a tenth too
        total = counts.mavlink_packets_lost + counts.mavlink_packets_relayed
        assert 0.08 < counts.mavlink_packets_lost / total < 0.12
    finally:
        relay.close()
        companion.close()
        autopilot.close()
