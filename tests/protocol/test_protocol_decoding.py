"""The two incremental decoders on hand-made streams: frames, noise, broken and split input."""

import pytest

from protocol.decoding import DutLineDecoder, PcFrameDecoder
from protocol.messages import (
    AltitudeCentimetres,
    AltitudeMetres,
    Land,
    NeedAltitude,
    NeedFigures,
    RingSize,
    SquareSize,
    Trigger,
    TriggerAck,
    VelocitySetpoint,
    YawRateSetpoint,
)


def counters(decoder) -> tuple[int, int, int]:
    return decoder.messages, decoder.skipped_bytes, decoder.malformed


# --- PC -> DUT ---------------------------------------------------------------------------------


def test_reference_client_sequence() -> None:
    # What the reference client sends at 9.87 m before triggering: altitude, sizes, start.
    decoder = PcFrameDecoder()
    assert decoder.feed(b"Am09Ac87C128S026T111T111") == [
        AltitudeMetres(9), AltitudeCentimetres(87), RingSize(128), SquareSize(26),
        Trigger(True), Trigger(True),
    ]
    assert counters(decoder) == (6, 0, 0)


def test_noise_between_frames_is_skipped_and_counted() -> None:
    decoder = PcFrameDecoder()
    assert decoder.feed(b"\x00\xffxyzT000--am09Am09\r\n") == [Trigger(False), AltitudeMetres(9)]
    assert counters(decoder) == (2, 5 + 6 + 2, 0)


@pytest.mark.parametrize(
    ("stream", "expected", "skipped"),
    [
        (b"Am0C128", [RingSize(128)], 3),  # cut short by the next frame letter: restart AT it
        (b"AAm09", [AltitudeMetres(9)], 1),
        (b"C12S026", [SquareSize(26)], 3),
        (b"TT111", [Trigger(True)], 1),
        (b"T11T000", [Trigger(False)], 3),
    ],
)
def test_frame_cut_short_by_next_letter_restarts_there(stream, expected, skipped) -> None:
    decoder = PcFrameDecoder()
    assert decoder.feed(stream) == expected
    assert counters(decoder) == (1, skipped, 1)


@pytest.mark.parametrize("broken", [b"C1x8", b"T101", b"T110", b"Ax09", b"AM09", b"S-12", b"Am9."])
def test_bytes_that_do_not_fit_make_a_frame_malformed(broken) -> None:
    decoder = PcFrameDecoder()
    assert decoder.feed(broken + b"Ac05") == [AltitudeCentimetres(5)]
    assert counters(decoder) == (1, 4, 1)


def test_partial_frame_waits_for_the_next_chunk() -> None:
    decoder = PcFrameDecoder()
    assert decoder.feed(b"zC1") == []
    assert counters(decoder) == (0, 1, 0)
    assert decoder.feed(b"2") == []
    assert decoder.feed(b"8S") == [RingSize(128)]
    assert decoder.feed(b"026") == [SquareSize(26)]
    assert counters(decoder) == (2, 1, 0)


def test_finish_counts_a_trailing_partial_frame() -> None:
    decoder = PcFrameDecoder()
    decoder.feed(b"Am09Ac8")
    decoder.finish()
    assert counters(decoder) == (1, 3, 1)
    decoder.finish()  # nothing pending any more
    assert counters(decoder) == (1, 3, 1)


# --- DUT -> PC ---------------------------------------------------------------------------------


def test_every_dut_message() -> None:
    decoder = DutLineDecoder()
    stream = b"v:3.456,7.892,1.936\ny:-12.5\nl:\na:\nf:\nt:1\nt:0\n"
    assert decoder.feed(stream) == [
        VelocitySetpoint(3.456, 7.892, 1.936), YawRateSetpoint(-12.5), Land(), NeedAltitude(),
        NeedFigures(), TriggerAck(True), TriggerAck(False),
    ]
    assert counters(decoder) == (7, 0, 0)


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        (b"v:1,-2,+3\n", VelocitySetpoint(1.0, -2.0, 3.0)),
        (b"v:.5,5.,1e-3\n", VelocitySetpoint(0.5, 5.0, 0.001)),
        (b"y:0\r\n", YawRateSetpoint(0.0)),  # CRLF tolerated
    ],
)
def test_number_forms(line, expected) -> None:
    decoder = DutLineDecoder()
    assert decoder.feed(line) == [expected]
    assert counters(decoder) == (1, 0, 0)


@pytest.mark.parametrize(
    "line",
    [
        b"v:1,2\n", b"v:1,2,3,4\n", b"v:nan,0,0\n", b"v:inf,0,0\n", b"v:1e999,0,0\n",
        b"v:1000,0,0\n", b"v:1,,3\n", b"v: 1,2,3\n", b"v:1_0,2,3\n", b"y:\n", b"y:-\n",
        b"y:1.2.3\n", b"l:x\n", b"a:0\n", b"t:2\n", b"t:\n", b"t:11\n", b"v:1,2:3\n",
    ],
)
def test_bad_payloads_are_malformed(line) -> None:
    decoder = DutLineDecoder()
    assert decoder.feed(line + b"l:\n") == [Land()]
    assert counters(decoder) == (1, len(line), 1)


def test_noise_before_a_message_on_its_line_is_skipped() -> None:
    decoder = DutLineDecoder()
    assert decoder.feed(b"\x00\xfe#v:9\nv:1,2,3\n") == [VelocitySetpoint(1.0, 2.0, 3.0)]
    # The first line: 3 noise bytes, then "v:9\n", a broken velocity (malformed).
    assert decoder.feed(b"la:\n") == [NeedAltitude()]  # a message starts at its line's LAST "c:"
    assert counters(decoder) == (2, 3 + 4 + 1, 1)


def test_the_last_message_start_of_a_line_wins() -> None:
    # A line broken mid-message, then the next one: only the one the newline ends is decoded.
    decoder = DutLineDecoder()
    assert decoder.feed(b"v:1.0,2l:\nt:y:-3.5\n") == [Land(), YawRateSetpoint(-3.5)]
    assert counters(decoder) == (2, 7 + 2, 0)


def test_lines_without_a_message_start_are_noise() -> None:
    decoder = DutLineDecoder()
    assert decoder.feed(b"\n\r\nhello\nx:3\nV:1,2,3\n") == []
    assert counters(decoder) == (0, 1 + 2 + 6 + 4 + 8, 0)


def test_line_limit_is_64_bytes_before_the_newline() -> None:
    longest = b"y:" + b"0" * 62  # 64 bytes before the newline: still a line
    decoder = DutLineDecoder()
    assert decoder.feed(longest + b"\n") == [YawRateSetpoint(0.0)]
    overlong = b"y:" + b"0" * 63
    assert decoder.feed(overlong + b"1" * 100 + b"\nf:\n") == [NeedFigures()]
    assert counters(decoder) == (2, len(overlong) + 100 + 1, 1)


def test_overlong_line_split_into_single_bytes_counts_once() -> None:
    decoder = DutLineDecoder()
    for byte in b"v:" + b"1" * 200 + b"\nl:\n":
        decoder.feed(bytes([byte]))
    assert counters(decoder) == (1, 203, 1)


def test_finish_drops_a_line_without_newline() -> None:
    decoder = DutLineDecoder()
    decoder.feed(b"t:1\nv:1,2")
    decoder.finish()
    assert counters(decoder) == (1, 5, 1)
    decoder.feed(b"noise")
    decoder.finish()
    assert counters(decoder) == (1, 10, 1)


@pytest.mark.parametrize("decoder_type", [PcFrameDecoder, DutLineDecoder])
def test_accepts_bytes_like_chunks(decoder_type) -> None:
    decoder = decoder_type()
    decoder.feed(bytearray(b"Am09"))
    decoder.feed(memoryview(b"t:1\n"))
    assert decoder.messages == 1
