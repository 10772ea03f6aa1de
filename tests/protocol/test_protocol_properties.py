"""Hypothesis properties of the encoders and decoders.

Round trips; any split of a stream decodes the same; arbitrary bytes never raise and never yield
an out-of-spec message; valid messages embedded in noise are all recovered, and the only other
messages are those the noise forms by itself (checked by decoding each noise segment alone).
"""

from fractions import Fraction
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.decoding import FRAME_LETTERS, MAX_LINE_BYTES, DutLineDecoder, PcFrameDecoder
from protocol.encoding import encode, encode_altitude
from protocol.messages import (
    MAX_ABS_SETPOINT,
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

# The machine is shared and loaded: judge correctness, not the time one example takes.
no_deadline = settings(deadline=None)

PC_TYPES = (AltitudeMetres, AltitudeCentimetres, RingSize, SquareSize, Trigger)
DUT_TYPES = (VelocitySetpoint, YawRateSetpoint, Land, NeedAltitude, NeedFigures, TriggerAck)

pc_messages = st.one_of(
    st.builds(AltitudeMetres, st.integers(0, 99)),
    st.builds(AltitudeCentimetres, st.integers(0, 99)),
    st.builds(RingSize, st.integers(0, 999)),
    st.builds(SquareSize, st.integers(0, 999)),
    st.builds(Trigger, st.booleans()),
)
# Values with at most 3 decimals survive the wire format exactly.
milli = st.integers(-999_999, 999_999).map(lambda k: k / 1000)
any_setpoint = st.floats(-MAX_ABS_SETPOINT, MAX_ABS_SETPOINT, allow_nan=False)


def dut_messages(number: st.SearchStrategy[float]) -> st.SearchStrategy:
    return st.one_of(
        st.builds(VelocitySetpoint, number, number, number),
        st.builds(YawRateSetpoint, number),
        st.just(Land()), st.just(NeedAltitude()), st.just(NeedFigures()),
        st.builds(TriggerAck, st.booleans()),
    )


def decode_all(decoder_type, data: bytes, cuts: list[int] | None = None):
    """(messages, counters after finish) of ``data`` fed in pieces cut at ``cuts``."""
    decoder = decoder_type()
    bounds = sorted({0, len(data), *(c % (len(data) + 1) for c in cuts or [])})
    messages = []
    for start, end in zip(bounds, bounds[1:]):
        messages += decoder.feed(data[start:end])
    decoder.finish()
    return messages, (decoder.messages, decoder.skipped_bytes, decoder.malformed)


def quantised(message):
    """What the 3-decimal wire format keeps of a DUT message."""
    if isinstance(message, VelocitySetpoint):
        return VelocitySetpoint(*(round(v, 3) for v in
                                  (message.vx_m_s, message.vy_m_s, message.vz_m_s)))
    if isinstance(message, YawRateSetpoint):
        return YawRateSetpoint(round(message.yaw_rate_deg_s, 3))
    return message


# --- round trips -------------------------------------------------------------------------------


@no_deadline
@given(st.lists(pc_messages))
def test_pc_round_trip(messages) -> None:
    stream = b"".join(encode(m) for m in messages)
    assert decode_all(PcFrameDecoder, stream) == (messages, (len(messages), 0, 0))


@no_deadline
@given(st.lists(dut_messages(milli)))
def test_dut_round_trip_of_3_decimal_values(messages) -> None:
    stream = b"".join(encode(m) for m in messages)
    assert decode_all(DutLineDecoder, stream) == (messages, (len(messages), 0, 0))


@no_deadline
@given(dut_messages(any_setpoint))
def test_dut_round_trip_keeps_3_decimals(message) -> None:
    wire = encode(message)
    (decoded,), counters = decode_all(DutLineDecoder, wire)
    assert decoded == quantised(message) and counters == (1, 0, 0)
    assert encode(decoded) == wire


@no_deadline
@given(st.floats(0.0, 99.99))
def test_altitude_rounds_to_nearest_cm_with_carry(altitude_m) -> None:
    (metres, centimetres), _ = decode_all(PcFrameDecoder, encode_altitude(altitude_m))
    exact_cm = Fraction(altitude_m) * 100
    assert metres.value * 100 + centimetres.value == math.floor(exact_cm + Fraction(1, 2))
    assert abs(metres.value * 100 + centimetres.value - exact_cm) <= Fraction(1, 2)


@no_deadline
@given(st.integers(-10_000, 10_000))
def test_integer_fields_accept_exactly_their_range(value) -> None:
    for make, high in ((AltitudeMetres, 99), (RingSize, 999)):
        try:
            make(value)
            accepted = True
        except ValueError as error:
            assert f"0..{high}" in str(error)
            accepted = False
        assert accepted == (0 <= value <= high)


# Noise rich in near-frames and message starts, which plain random bytes would rarely hold.
PC_NEAR_FRAMES = [b"A", b"Am", b"Ac9", b"C", b"S1", b"T11", b"T0"]
DUT_NEAR_MESSAGES = [b"v:", b"y:1", b"t:", b"a:", b"l:", b"\r"]
pc_noise = st.lists(
    st.one_of(st.binary(max_size=6), st.sampled_from(PC_NEAR_FRAMES)), max_size=3
).map(b"".join)
dut_line_noise = st.lists(
    st.one_of(st.binary(max_size=6), st.sampled_from(DUT_NEAR_MESSAGES)), max_size=3
).map(b"".join)

# --- chunking, arbitrary input -------------------------------------------------------------------

# Streams mixing valid encodings with arbitrary bytes, so cuts land inside frames and lines.
pc_streams = st.lists(st.one_of(pc_messages.map(encode), pc_noise)).map(b"".join)
dut_streams = st.lists(
    st.one_of(dut_messages(any_setpoint).map(encode), dut_line_noise,
              st.sampled_from([b"\n", b"\r\n", b"v:", b"y:", b"t:", b"1" * 70]))
).map(b"".join)


@no_deadline
@given(pc_streams, st.lists(st.integers(0, 10_000)))
def test_pc_any_split_decodes_the_same(stream, cuts) -> None:
    assert decode_all(PcFrameDecoder, stream, cuts) == decode_all(PcFrameDecoder, stream)


@no_deadline
@given(dut_streams, st.lists(st.integers(0, 10_000)))
def test_dut_any_split_decodes_the_same(stream, cuts) -> None:
    assert decode_all(DutLineDecoder, stream, cuts) == decode_all(DutLineDecoder, stream)


@no_deadline
@given(st.binary(max_size=2_000))
def test_pc_arbitrary_bytes_give_only_in_spec_frames(data) -> None:
    messages, (count, skipped, _) = decode_all(PcFrameDecoder, data)
    assert count == len(messages)
    assert skipped + 4 * count == len(data)  # every byte is a frame's or skipped
    for message in messages:
        assert isinstance(message, PC_TYPES)
        assert type(message)(*(getattr(message, f) for f in message.__slots__)) == message
        assert encode(message) in data


@no_deadline
@given(st.one_of(st.binary(max_size=2_000), dut_streams))
def test_dut_arbitrary_bytes_give_only_in_spec_messages(data) -> None:
    messages, (count, skipped, malformed) = decode_all(DutLineDecoder, data)
    assert count == len(messages)
    assert skipped + 3 * count <= len(data)  # the shortest message is 3 bytes
    assert malformed <= data.count(b"\n") + 1
    for message in messages:
        assert isinstance(message, DUT_TYPES)
        assert type(message)(*(getattr(message, f) for f in message.__slots__)) == message


# --- messages embedded in noise ------------------------------------------------------------------


@no_deadline
@given(st.lists(st.tuples(pc_noise, pc_messages)), pc_noise)
def test_pc_frames_in_any_noise_are_all_recovered(pieces, tail) -> None:
    # Decoding the whole is decoding each noise segment alone with the frames in between: every
    # frame is recovered and extra messages are only those the noise forms by itself.
    stream = b"".join(noise + encode(frame) for noise, frame in pieces) + tail
    expected, totals = [], [0, 0, 0]
    for noise, frame in [*pieces, (tail, None)]:
        alone, counters = decode_all(PcFrameDecoder, noise)
        expected += alone + ([frame] if frame is not None else [])
        totals = [t + c for t, c in zip(totals, counters)]
    totals[0] += len(pieces)
    assert decode_all(PcFrameDecoder, stream) == (expected, tuple(totals))


safe_pc_noise = st.binary(max_size=16).map(lambda b: bytes(x for x in b if x not in FRAME_LETTERS))


@no_deadline
@given(st.lists(st.tuples(safe_pc_noise, pc_messages)), safe_pc_noise)
def test_pc_noise_without_frame_letters_is_only_skipped(pieces, tail) -> None:
    stream = b"".join(noise + encode(frame) for noise, frame in pieces) + tail
    noise_bytes = sum(len(noise) for noise, _ in pieces) + len(tail)
    frames = [frame for _, frame in pieces]
    assert decode_all(PcFrameDecoder, stream) == (frames, (len(frames), noise_bytes, 0))


# DUT noise: any bytes, but the part a message shares its line with stays short enough for the
# 64-byte limit (that noise is dropped from the message's line, not a message of its own).
dut_noise = st.lists(dut_line_noise, max_size=4).map(b"\n".join)


def without_last_line(noise: bytes) -> bytes:
    return noise[: noise.rfind(b"\n") + 1]


@no_deadline
@given(st.lists(st.tuples(dut_noise, dut_messages(milli))), dut_noise)
def test_dut_messages_in_any_noise_are_all_recovered(pieces, tail) -> None:
    assert len(b"v:-999.999,-999.999,-999.999") + 18 < MAX_LINE_BYTES
    stream = b"".join(noise + encode(message) for noise, message in pieces) + tail
    expected = []
    for noise, message in pieces:
        expected += decode_all(DutLineDecoder, without_last_line(noise))[0] + [message]
    expected += decode_all(DutLineDecoder, tail)[0]
    assert decode_all(DutLineDecoder, stream)[0] == expected


safe_dut_noise = st.binary(max_size=20).map(lambda b: b.replace(b":", b""))


@no_deadline
@given(st.lists(st.tuples(safe_dut_noise, dut_messages(milli))), safe_dut_noise)
def test_dut_noise_without_colons_is_only_skipped(pieces, tail) -> None:
    stream = b"".join(noise + encode(message) for noise, message in pieces) + tail
    messages, (count, skipped, malformed) = decode_all(DutLineDecoder, stream)
    assert messages == [message for _, message in pieces]
    assert malformed == 0
    assert skipped == sum(len(noise) for noise, _ in pieces) + len(tail)
