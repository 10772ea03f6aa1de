"""What a trial tells the live view: plain, picklable values (they cross to the campaign's
main process through a queue)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Protocol

BEGIN, PHASE, SAMPLE, FRAME, END = "begin", "phase", "sample", "frame", "end"


@dataclass(frozen=True, slots=True)
class PadView:
    """The pad as the top-down track draws it: centre (north, east, m), heading, sizes."""

    north_m: float
    east_m: float
    yaw_rad: float
    ring_outer_radius_m: float
    sheet_side_m: float


@dataclass(frozen=True, slots=True)
class LiveSample:
    """One control cycle as the page shows it. Times from the DUT's trigger; the pose is the
    one the world is rendered from (true where the simulator tells it); errors in the pad's
    frame (x along its heading, y to its right)."""

    t_s: float
    stage: str             # the DUT's: align, descend, landed (zynq/controller.py)
    north_m: float
    east_m: float
    altitude_m: float
    altitude_sent_m: float
    error_x_m: float
    error_y_m: float
    error_heading_deg: float
    forward_m_s: float     # the setpoint sent (after the safety layer and the watchdog)
    right_m_s: float
    down_m_s: float
    yaw_rate_deg_s: float
    mode: str | None
    armed: bool | None
    watchdog: str          # live, stale, abort
    watchdog_trips: int
    bad_messages: int
    telemetry_age_ms: float | None  # of the pose the frame was rendered from (external SITLs)
    frame_to_setpoint_ms: float | None

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class ViewMessage:
    """``kind`` BEGIN (payload: a PadView), PHASE (a text), SAMPLE (a LiveSample), FRAME (JPEG
    bytes) or END (the outcome), from the trial called ``trial``."""

    trial: str
    kind: str
    payload: object


class ViewSink(Protocol):
    def publish(self, message: ViewMessage) -> None:
        """Take one message; must not block for long (the trial's feed thread calls it)."""
        ...

    def watched(self) -> bool:
        """Whether a page is looking: frames cost the detector and a JPEG, samples nothing."""
        ...
