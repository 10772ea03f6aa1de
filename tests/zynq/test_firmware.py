"""The firmware state machine: trigger and ack, a:/f: per frame, v:/y: or l:, T000, noise."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from protocol.decoding import DutLineDecoder
from protocol.messages import (
    Land,
    NeedAltitude,
    NeedFigures,
    TriggerAck,
    VelocitySetpoint,
    YawRateSetpoint,
)
from zynq.controller import ControllerConfig, LandingController
from zynq.firmware import Firmware, FirmwareState
from zynq.measurement import PadMeasurement
from zynq.video import FrameMode, VideoFrame


class MarkDetector:
    """Reads the pad's offset off the frame itself (pixel (0,0) = x_px, (0,1) = y_px).

    A stand-in for the PL+PS pipeline, which is tested on its own: here only the wiring matters
    (which frame, which C/S values reach the detector).
    """

    def __init__(self) -> None:
        self.calls: list[tuple[int, int, int]] = []

    def measure(self, frame: np.ndarray, ring_px: int, square_px: int) -> PadMeasurement | None:
        self.calls.append((int(frame[0, 2]), ring_px, square_px))
        if frame[0, 3] == 0:
            return None
        return PadMeasurement(float(frame[0, 0]), float(frame[0, 1]), 0.0)


@dataclass
class Command:
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float
    yaw_rate_deg_s: float
    land: bool


@dataclass
class EchoController:
    """Echoes its inputs into the command so the test can see them; lands below 1 m."""

    resets: int = 0
    calls: list[tuple[PadMeasurement | None, float | None, float]] = field(default_factory=list)

    def reset(self) -> None:
        self.resets += 1

    def update(self, measurement, altitude_m, t_s) -> Command:
        self.calls.append((measurement, altitude_m, t_s))
        x = measurement.x_px / 100 if measurement else 0.0
        return Command(x, altitude_m, t_s, -1.5, altitude_m < 1.0)


def frame(frame_id: int, t_s: float, x_px: int = 10, y_px: int = 20, seen: bool = True
          ) -> VideoFrame:
    image = np.zeros((8, 8), dtype=np.uint8)
    image[0, :4] = (x_px, y_px, frame_id % 256, int(seen))
    return VideoFrame(frame_id, t_s, image)


def lines(data: bytes) -> list:
    decoder = DutLineDecoder()
    messages = decoder.feed(data)
    assert decoder.skipped_bytes == 0 and decoder.malformed == 0, data
    return messages


def make(mode: FrameMode = FrameMode.EVERY) -> tuple[Firmware, MarkDetector, EchoController]:
    detector, controller = MarkDetector(), EchoController()
    return Firmware(detector, controller, mode), detector, controller


def run_cycle(fw: Firmware, altitude: bytes = b"Am05Ac25", figures: bytes = b"C209S042"
              ) -> list:
    """Answer one cycle already started (a: sent): returns the messages after the answers."""
    assert lines(fw.on_serial(altitude)) == [NeedFigures()]
    return lines(fw.on_serial(figures))


def test_trigger_is_acknowledged_and_resets_the_controller_once() -> None:
    fw, _, controller = make()
    assert fw.state is FirmwareState.IDLE
    assert lines(fw.on_serial(b"T111")) == [TriggerAck(True)]
    assert fw.state is FirmwareState.WAIT_FRAME and controller.resets == 1
    # The PC retries T111 until it reads t:1: each is acked, none restarts the landing.
    assert lines(fw.on_serial(b"T111T111")) == [TriggerAck(True)] * 2
    assert controller.resets == 1
    assert lines(fw.on_serial(b"T000")) == [TriggerAck(False)]
    assert fw.state is FirmwareState.IDLE
    assert lines(fw.on_serial(b"T000")) == [TriggerAck(False)]


def test_each_frame_asks_altitude_then_figures_then_sends_velocity_and_yaw() -> None:
    fw, detector, controller = make()
    fw.on_serial(b"T111")
    assert lines(fw.on_frame(frame(3, 12.5, x_px=50))) == [NeedAltitude()]
    assert fw.state is FirmwareState.WAIT_ALTITUDE
    assert lines(fw.on_serial(b"Am05")) == []           # half an altitude is not an answer
    assert lines(fw.on_serial(b"Ac25")) == [NeedFigures()]
    assert fw.state is FirmwareState.WAIT_FIGURES
    assert lines(fw.on_serial(b"C209")) == []
    replies = lines(fw.on_serial(b"S042"))
    assert replies == [VelocitySetpoint(0.5, 5.25, 12.5), YawRateSetpoint(-1.5)]
    assert detector.calls == [(3, 209, 42)]
    assert controller.calls == [(PadMeasurement(50.0, 20.0, 0.0), 5.25, 12.5)]
    assert fw.state is FirmwareState.WAIT_FRAME
    assert fw.stats.frames_processed == 1


def test_no_pad_still_answers_with_the_controllers_command() -> None:
    fw, _, controller = make()
    fw.on_serial(b"T111")
    fw.on_frame(frame(0, 0.0, seen=False))
    assert run_cycle(fw)[0] == VelocitySetpoint(0.0, 5.25, 0.0)
    assert controller.calls[0][0] is None


def test_land_is_sent_once_then_the_firmware_is_idle() -> None:
    fw, _, controller = make()
    fw.on_serial(b"T111")
    fw.on_frame(frame(0, 1.0))
    assert run_cycle(fw, altitude=b"Am00Ac80") == [Land()]
    assert fw.state is FirmwareState.IDLE and fw.stats.landings == 1
    assert fw.on_frame(frame(1, 1.1)) == b""             # ignored until the next T111
    assert fw.stats.frames_dropped == 1 and len(controller.calls) == 1
    assert lines(fw.on_serial(b"T111")) == [TriggerAck(True)]
    assert controller.resets == 2


def test_lockstep_processes_every_frame_once_in_order() -> None:
    """Frames that come during a cycle queue up; each reply pair belongs to the next frame."""
    fw, detector, controller = make(FrameMode.EVERY)
    fw.on_serial(b"T111")
    assert lines(fw.on_frame(frame(0, 0.0))) == [NeedAltitude()]
    assert fw.on_frame(frame(1, 0.1)) == b"" and fw.on_frame(frame(2, 0.2)) == b""
    for expected_t in (0.0, 0.1):
        replies = run_cycle(fw)
        assert replies[:2] == [VelocitySetpoint(0.1, 5.25, expected_t), YawRateSetpoint(-1.5)]
        assert replies[2:] == [NeedAltitude()]            # the next queued frame starts at once
    assert run_cycle(fw)[2:] == []
    assert [c[0] for c in detector.calls] == [0, 1, 2]
    assert [c[2] for c in controller.calls] == [0.0, 0.1, 0.2]
    assert fw.stats.frames_dropped == 0


def test_real_time_keeps_only_the_newest_waiting_frame() -> None:
    fw, detector, _ = make(FrameMode.LATEST)
    fw.on_serial(b"T111")
    fw.on_frame(frame(0, 0.0))
    for i in range(1, 5):
        fw.on_frame(frame(i, i * 0.1))
    assert run_cycle(fw)[2:] == [NeedAltitude()]
    run_cycle(fw)
    assert [c[0] for c in detector.calls] == [0, 4]
    assert fw.stats.frames_dropped == 3


def test_stop_mid_cycle_drops_the_cycle_and_late_answers_are_ignored() -> None:
    fw, detector, _ = make()
    fw.on_serial(b"T111")
    fw.on_frame(frame(0, 0.0))
    fw.on_frame(frame(1, 0.1))
    assert lines(fw.on_serial(b"Am05Ac25T000")) == [NeedFigures(), TriggerAck(False)]
    assert lines(fw.on_serial(b"C209S042")) == []
    assert detector.calls == [] and fw.stats.frames_dropped == 2
    assert fw.stats.unsolicited == 2


def test_answers_must_come_after_the_request() -> None:
    """An altitude sent before the frame is kept but does not answer that frame's a:."""
    fw, _, controller = make()
    fw.on_serial(b"Am09Ac87T111")
    assert fw.stats.unsolicited == 2
    assert lines(fw.on_frame(frame(0, 0.0))) == [NeedAltitude()]
    assert lines(fw.on_serial(b"C100S020")) == []       # figures before f: do not count either
    assert lines(fw.on_serial(b"Ac50")) == []            # still waiting for Am
    assert lines(fw.on_serial(b"Am07")) == [NeedFigures()]
    run_cycle_replies = lines(fw.on_serial(b"S030C150"))
    assert run_cycle_replies[0] == VelocitySetpoint(0.1, 7.5, 0.0)


def test_noise_on_the_line_is_skipped_and_counted() -> None:
    fw, detector, _ = make()
    out = fw.on_serial(b"\x00\xffxxT111zz")
    assert lines(out) == [TriggerAck(True)]
    fw.on_frame(frame(0, 0.0))
    # Garbage between and inside the answers; a broken frame (Am0 cut by C) is malformed.
    out = fw.on_serial(b"\r\nAm0#Am05..Ac25")
    assert lines(out) == [NeedFigures()]
    assert lines(fw.on_serial(b"C2C209~~S042"))[0] == VelocitySetpoint(0.1, 5.25, 0.0)
    assert detector.calls == [(0, 209, 42)]
    assert fw.decoder.malformed == 2
    noise = [b"\x00\xffxx", b"zz", b"\r\n", b"Am0#", b"..", b"C2", b"~~"]
    assert fw.decoder.skipped_bytes == sum(map(len, noise))


@pytest.mark.parametrize("chunk", [1, 3, 7])
def test_any_split_of_the_pc_stream_gives_the_same_replies(chunk: int) -> None:
    stream = b"noiseT111" + b"Am05Ac25" + b"C209S042"
    whole, _, _ = make()
    whole.on_serial(stream[:9])
    expected = whole.on_frame(frame(0, 0.0)) + whole.on_serial(stream[9:])
    split, _, _ = make()
    split.on_serial(stream[:9])
    out = split.on_frame(frame(0, 0.0))
    for i in range(9, len(stream), chunk):
        out += split.on_serial(stream[i:i + chunk])
    assert out == expected and out.endswith(b"y:-1.500\n")


def test_with_the_real_controller_setpoints_follow_the_pad() -> None:
    """The firmware drives the real LandingController with the frame's time and the altitude."""
    config = ControllerConfig()
    # A vehicle centred over the pad sees it below the image centre (camera 0.5 m ahead).
    centred_y = round(config.camera_forward_m * config.focal_px / 5.25)

    def last_reply(x_px: int) -> list:
        fw = Firmware(MarkDetector(), LandingController(config), FrameMode.EVERY)
        fw.on_serial(b"T111")
        for i in range(20):
            fw.on_frame(frame(i, i * 0.05, x_px=x_px, y_px=centred_y))
            replies = run_cycle(fw)
        return replies

    centred, offset = last_reply(0), last_reply(120)
    assert isinstance(centred[0], VelocitySetpoint) and isinstance(offset[0], VelocitySetpoint)
    assert abs(centred[0].vx_m_s) < 0.05 and abs(centred[0].vy_m_s) < 0.05
    assert offset[0].vy_m_s > 0.1           # pad to the right -> fly right


def test_trigger_resets_a_stateful_detector_and_tolerates_one_without_reset() -> None:
    from zynq.ps import MarkerDetector
    detector = MarkerDetector()
    detector._prior_theta = 0.5          # a heading left over from the previous landing
    fw = Firmware(detector, EchoController(), FrameMode.EVERY)
    fw.on_serial(b"T111")
    assert detector.prior_heading_rad is None
    detector._prior_theta = 0.2          # learnt during this landing ...
    fw.on_serial(b"T111")                # ... and kept through the PC's T111 retries
    assert detector.prior_heading_rad == 0.2
    fw, _, _ = make()                    # MarkDetector has no reset(): nothing to call
    assert lines(fw.on_serial(b"T111")) == [TriggerAck(True)]
