"""Decoder throughput of the compact serial protocol, in messages per second, per direction.

Run: python benchmarks/bench_protocol.py [--messages N] [--repeats R] [--seed S]

Each direction decodes a seeded synthetic stream: PC -> DUT is the reference client's cycle
(altitude, sizes, an occasional trigger); DUT -> PC is velocity and yaw-rate lines with an
occasional request or ack. 1-3 noise bytes precede 20 % of the messages (the share of noise in
the stream is printed). Streams are fed in chunks
of the sizes shown (64 bytes is a typical serial read). The best of the repeats is printed, with
the line rate at 57600 baud (5760 bytes/s) for comparison. Figures vary with machine load.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from protocol.decoding import DutLineDecoder, PcFrameDecoder
from protocol.encoding import encode, split_altitude
from protocol.messages import (
    NeedAltitude,
    NeedFigures,
    RingSize,
    SquareSize,
    Trigger,
    TriggerAck,
    VelocitySetpoint,
    YawRateSetpoint,
)

LINE_BYTES_PER_S = 57600 / 10  # 8N1: 10 bits per byte
NOISY_MESSAGES = 0.2
REQUESTS = (NeedAltitude(), NeedFigures(), TriggerAck(True))


def with_noise(
    frames: list[bytes], rng: np.random.Generator, alphabet: bytes
) -> tuple[bytes, int]:
    """Frames joined, with random bytes of ``alphabet`` before some; (stream, noise bytes)."""
    pieces, noise_bytes = [], 0
    for frame in frames:
        if rng.random() < NOISY_MESSAGES:
            size = int(rng.integers(1, 4))
            pieces.append(bytes(rng.choice(list(alphabet), size=size).tolist()))
            noise_bytes += size
        pieces.append(frame)
    return b"".join(pieces), noise_bytes


def pc_stream(count: int, rng: np.random.Generator) -> tuple[bytes, int]:
    frames: list[bytes] = []
    while len(frames) < count:
        altitude = float(rng.uniform(0.5, 10.0))
        ring = min(999, round(1096.67 / altitude))
        frames += [encode(message) for message in split_altitude(altitude)]
        frames += [encode(RingSize(ring)), encode(SquareSize(ring // 5))]
        if rng.random() < 0.1:
            frames.append(encode(Trigger(bool(rng.random() < 0.5))))
    # Noise without frame letters, so every frame is decoded and the count is exact.
    return with_noise(frames[:count], rng, b"xyz\r\n\x00\xff0123456789")


def dut_stream(count: int, rng: np.random.Generator) -> tuple[bytes, int]:
    lines: list[bytes] = []
    for _ in range(count):
        pick = rng.random()
        if pick < 0.45:
            lines.append(encode(VelocitySetpoint(*rng.uniform(-5, 5, size=3).tolist())))
        elif pick < 0.9:
            lines.append(encode(YawRateSetpoint(float(rng.uniform(-90, 90)))))
        else:
            lines.append(encode(REQUESTS[int(rng.integers(len(REQUESTS)))]))
    # Noise without newlines or colons, so it only prefixes lines and every message survives.
    return with_noise(lines, rng, b"#@ \x00\xff\r0123456789")


def best_rate(make: Callable[[], PcFrameDecoder | DutLineDecoder], stream: bytes, chunk: int,
              expected: int, repeats: int) -> float:
    pieces = [stream[i : i + chunk] for i in range(0, len(stream), chunk)]
    best = float("inf")
    for _ in range(repeats):
        decoder = make()
        start = time.perf_counter()
        for piece in pieces:
            decoder.feed(piece)
        elapsed = time.perf_counter() - start
        if decoder.messages != expected:
            raise RuntimeError(f"decoded {decoder.messages} messages, expected {expected}")
        best = min(best, elapsed)
    return expected / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    cases = [
        ("pc -> dut", PcFrameDecoder, pc_stream(args.messages, rng)),
        ("dut -> pc", DutLineDecoder, dut_stream(args.messages, rng)),
    ]
    print(f"{'direction':<10} {'chunk B':>8} {'messages/s':>12} {'MB/s':>7} {'x 57600 baud':>13}")
    for name, make, (stream, noise_bytes) in cases:
        bytes_per_message = len(stream) / args.messages
        line_rate = LINE_BYTES_PER_S / bytes_per_message
        for chunk in (1, 64, 4096):
            rate = best_rate(make, stream, chunk, args.messages, args.repeats)
            print(f"{name:<10} {chunk:>8} {rate:>12,.0f} {rate * bytes_per_message / 1e6:>7.2f} "
                  f"{rate / line_rate:>12,.0f}x")
        print(f"{name:<10} noise {noise_bytes / len(stream):.1%} of {len(stream):,} bytes")
    print(f"({args.messages:,} messages per stream, best of {args.repeats}, seed {args.seed})")


if __name__ == "__main__":
    main()
