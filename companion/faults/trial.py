"""The faults of one trial, as the rig and the session meet them.

:class:`TrialFaults` holds the injectors of the profiles asked for and gives the session one
hook per place where a real rig breaks: the serial line (wrapped once, at the rig), the frame
on its way to the DUT, the rangefinder reading, the altitude answer and the DUT's reply on the
serial line, and the built-in vehicle's wind. A trial without faults passes everything through.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from companion.dut_link import ByteLink, DutReply
from companion.faults.injectors import (DelayLine, FaultCounts, FrameDrops, NoisyLink,
                                        RangefinderFaults, VideoDelay)
from companion.faults.profiles import PROFILES
from companion.faults.relay import LossyRelay
from sitl.pose import Pose

if TYPE_CHECKING:
    from sitl.vehicle.params import VehicleParams

WIND_M_S = 3.0
GUST_SIGMA_M_S = 0.7   # per axis: with the steady 3 m/s, gusts reach about 5 m/s
SERIAL_LATENCY_S = (0.02, 0.08)


class TrialFaults:
    """The injectors of ``profiles`` (names from profiles.py), seeded by the trial's ``seed``:
    each profile draws from a stream of its own, so adding one profile does not change what
    another does."""

    def __init__(self, profiles: tuple[str, ...] = (), seed: int = 0) -> None:
        self.profiles = profiles
        self.counts = FaultCounts()

        def rng(name: str) -> np.random.Generator:
            return np.random.default_rng([seed, 2, list(PROFILES).index(name)])

        on = set(profiles)
        self._noise_seed = ((seed, 2, list(PROFILES).index("serial-noise"))
                            if "serial-noise" in on else None)
        self._latency_rng = rng("serial-latency") if "serial-latency" in on else None
        self._replies: DelayLine[DutReply] | None = None
        self._altitudes: DelayLine[float] | None = None
        if self._latency_rng is not None:
            self._replies = DelayLine(self._latency_rng, *SERIAL_LATENCY_S, self.counts)
            self._altitudes = DelayLine(self._latency_rng, *SERIAL_LATENCY_S, self.counts)
        self._altitude_given: float | None = None
        self._frames = (FrameDrops(rng("frame-drops"), self.counts)
                        if "frame-drops" in on else None)
        self._video = VideoDelay(self.counts) if "video-latency" in on else None
        self._range = (RangefinderFaults(rng("rangefinder"), self.counts)
                       if "rangefinder" in on else None)
        self._wind_rng = rng("wind")
        self._wind_on = "wind" in on
        self._relay_rng = rng("mavlink-loss") if "mavlink-loss" in on else None
        self._reset_below_m = (float(rng("dut-reset").uniform(1.5, 4.0))
                               if "dut-reset" in on else None)

    @property
    def label(self) -> str:
        """The profiles as the trials.csv column has them ("" for none)."""
        return "+".join(self.profiles)

    # -- the rig --------------------------------------------------------------------------

    def vehicle_params(self, params: "VehicleParams",
                       wind_m_s: float | None = None) -> "VehicleParams":
        """The built-in vehicle's parameters with this trial's wind: ``wind_m_s`` steady (the
        `wind` profile's 3 m/s when None and that profile is on) from a random bearing, with
        gusts in proportion (0.7 m/s per axis at 3 m/s)."""
        speed = WIND_M_S if wind_m_s is None and self._wind_on else wind_m_s
        if not speed:
            return params
        bearing = self._wind_rng.uniform(0.0, 2.0 * math.pi)
        return replace(params, wind_ned_mps=(speed * math.cos(bearing),
                                             speed * math.sin(bearing), 0.0),
                       gust_sigma_mps=GUST_SIGMA_M_S * speed / WIND_M_S)

    def serial(self, link: ByteLink, now: Callable[[], float]) -> ByteLink:
        """The DUT's byte link as this trial's serial line carries it."""
        if self._noise_seed is None:
            return link
        return NoisyLink(link, self._noise_seed, now, self.counts)

    @property
    def wants_relay(self) -> bool:
        return self._relay_rng is not None

    def mavlink_relay(self, companion_port: int, now: Callable[[], float],
                      autopilot_port: int = 0) -> LossyRelay | None:
        """The lossy relay to put between the autopilot and the client listening on
        ``companion_port`` (None: no `mavlink-loss`); the autopilot must send to its
        ``autopilot_port``."""
        if self._relay_rng is None:
            return None
        return LossyRelay(companion_port, self._relay_rng, self.counts, now,
                          autopilot_port=autopilot_port)

    # -- the session, every cycle ---------------------------------------------------------

    def dut_reset_due(self, altitude_m: float) -> bool:
        """Whether the DUT restarts now: once, the first time the vehicle is this low."""
        if self._reset_below_m is None or altitude_m >= self._reset_below_m:
            return False
        self._reset_below_m = None
        self.counts.dut_resets += 1
        return True

    def drop_frame(self) -> bool:
        """Whether this cycle's frame never reaches the DUT."""
        return self._frames is not None and self._frames.drop()

    @property
    def video_delay_s(self) -> float:
        """How old a frame is when it reaches the DUT (what a capture card's buffer adds)."""
        return 0.0 if self._video is None else self._video.delay_s

    def camera_pose(self, pose: Pose, now: float) -> Pose:
        """The pose the frame that reaches the DUT now was taken at."""
        return pose if self._video is None else self._video.pose(pose, now)

    def range_reading(self, value: float | None, now: float) -> float | None:
        return value if self._range is None else self._range.reading(value, now)

    def altitude_answer(self, altitude_m: float, now: float) -> float:
        """The altitude that reaches the DUT now, of those the companion answered with."""
        if self._altitudes is None:
            return altitude_m
        self._altitudes.put(altitude_m, now)
        for value in self._altitudes.take(now):
            self._altitude_given = value
        return altitude_m if self._altitude_given is None else self._altitude_given

    def reply(self, reply: DutReply | None, now: float) -> DutReply | None:
        """The DUT reply that reaches the companion now: the newest one due, or a land among
        them (a hand-over is never superseded)."""
        if self._replies is None:
            return reply
        if reply is not None:
            self._replies.put(reply, now)
        due = self._replies.take(now)
        return next((r for r in due if r.land), due[-1] if due else None)
