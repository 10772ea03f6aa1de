"""The named fault profiles of ``--faults``: what each one breaks, and by how much.

A profile is a name and its parameters; :mod:`companion.faults.injectors` does the breaking.
Every injector draws from the trial's own seed, so a fault campaign is as reproducible as a
clean one and ``--workers`` does not change a row.
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.errors import HilLandingError


class FaultSpecError(HilLandingError, ValueError):
    """``--faults`` names a profile that does not exist, or one the rig cannot inject."""


@dataclass(frozen=True, slots=True)
class FaultProfile:
    name: str
    summary: str          # one line for `hil-landing faults`
    parameters: str       # the figures, as the issue and docs/faults.md state them
    builtin_only: bool = False  # needs the built-in vehicle in this process


PROFILES: dict[str, FaultProfile] = {p.name: p for p in (
    FaultProfile("serial-noise", "corrupted bytes and bursts of garbage on the DUT serial line, "
                 "both directions", "each byte corrupted with p = 1e-3; a burst of 5-20 random "
                 "bytes about every 10 s"),
    FaultProfile("serial-latency", "every line on the DUT serial line arrives late, in order",
                 "20-80 ms per line (uniform)"),
    FaultProfile("frame-drops", "video frames that never reach the DUT",
                 "10 % of frames, in bursts of 1-5"),
    FaultProfile("video-latency", "frames reach the DUT late (a capture card's buffer)",
                 "100 ms"),
    FaultProfile("rangefinder", "outliers, invalid readings and a dropout of the altitude the "
                 "DUT is given", "5 % outliers (uniform 0.1-40 m), 2 % invalid (0 m), one "
                 "1 s dropout during the descent"),
    FaultProfile("mavlink-loss", "MAVLink packets lost and jittered on the real link to the "
                 "autopilot, both directions (a UDP relay)", "10 % of packets lost each way, "
                 "0-50 ms of jitter; UDP links (built-in vehicle, PX4 SITL, --fc udpin://...)"),
    FaultProfile("dut-reset", "the DUT restarts once during the descent (the in-process twin "
                 "power-cycled; with a board, a manual step)", "once, when the vehicle first "
                 "comes below a random 1.5-4 m"),
    FaultProfile("companion-crash", "the companion is killed (SIGKILL) during the descent; the "
                 "autopilot's own failsafe must bring the vehicle down", "once, when the vehicle "
                 "first comes below a random 2-4 m; needs the vehicle in its own process "
                 "(--sitl-process, --px4, --ardupilot); alone"),
    FaultProfile("wind", "steady wind from a random direction, with gusts",
                 "3 m/s steady, gusts up to about 5 m/s (sigma 0.7 m/s per axis, 2 s)",
                 builtin_only=True),
)}

# Names that stand for several profiles at once.
COMBINATIONS: dict[str, tuple[str, ...]] = {
    "mild": ("serial-noise", "serial-latency", "frame-drops", "rangefinder", "mavlink-loss"),
}


def parse_faults(text: str) -> tuple[str, ...]:
    """``"mild,wind"`` -> the profile names, combinations expanded, each once, in the order
    of :data:`PROFILES`. Empty text: no faults."""
    names: set[str] = set()
    for word in (w.strip() for w in text.split(",")):
        if not word:
            continue
        if word in COMBINATIONS:
            names.update(COMBINATIONS[word])
        elif word in PROFILES:
            names.add(word)
        else:
            valid = ", ".join([*PROFILES, *COMBINATIONS])
            raise FaultSpecError(f"unknown fault profile {word!r}; valid: {valid}")
    return tuple(name for name in PROFILES if name in names)


def describe() -> str:
    """The table `hil-landing faults` prints."""
    width = max(map(len, [*PROFILES, *COMBINATIONS]))
    lines = []
    for p in PROFILES.values():
        where = " (built-in vehicle only)" if p.builtin_only else ""
        lines.append(f"{p.name:<{width}}  {p.summary}{where}\n{'':<{width}}  {p.parameters}")
    for name, parts in COMBINATIONS.items():
        lines.append(f"{name:<{width}}  all of: {', '.join(parts)}")
    return "\n".join(lines)
