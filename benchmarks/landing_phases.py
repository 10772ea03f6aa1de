"""Where a recorded landing's time goes: phase by phase, from its frames and serial capture.

    python benchmarks/landing_phases.py CAMPAIGN/recordings/trial_*

For each recording (`land --record`, `campaign --record`; docs/recording.md) it prints, from the
trigger on: how far the vehicle truly was from the start at the trigger (frames.csv holds the
true pose), the search and alignment until the descent began, the descent to H_L, the wait at
H_L until the DUT said `l:` (serial.cap), and the blind last metre to contact (result.json's
time). Then the means. The start is read from trials.csv beside recordings/ when there is one.
docs/real_autopilots.md, "Where a PX4 landing's time goes", is its output.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
from dataclasses import dataclass
from pathlib import Path

from protocol.timed_capture import decode_timed_capture

AT_H_L_M = 1.15  # camera height: H_L (0.9 m) plus the controller's land zone (0.25 m)
DESCENDING_M = 0.3  # the descent has begun once the camera is this far below its start height


@dataclass(frozen=True)
class Phases:
    start_miss_m: float | None  # true distance from the start at the trigger
    align_s: float              # trigger -> descent begun (includes any search)
    descent_s: float            # -> the camera at H_L
    wait_s: float               # -> `l:`
    blind_s: float              # -> contact
    total_s: float


def _median_of_five(values: list[float], i: int) -> float:
    """From frame ``i`` on: one rangefinder outlier does not count, a missing reading neither."""
    readings = [v for v in values[i:i + 5] if not math.isnan(v)]
    return statistics.median(readings) if readings else math.nan


def phases(folder: Path, start: tuple[float, float, float] | None = None) -> Phases:
    with open(folder / "frames.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{folder}: no frames")
    t = [float(r["t_s"]) for r in rows]
    height = [float(r["altitude_sent_m"]) if r["altitude_sent_m"] else math.nan for r in rows]
    with open(folder / "serial.cap", "rb") as f:
        land_s = next((r["t_s"] for r in decode_timed_capture(f, "dut") if r["type"] == "land"),
                      None)
    result = json.loads((folder / "result.json").read_text())
    if land_s is None or result.get("time_s") is None:
        raise ValueError(f"{folder}: no hand-over (outcome {result.get('outcome')})")
    first = _median_of_five(height, 0)
    descending = next(i for i in range(len(rows))
                      if _median_of_five(height, i) < first - DESCENDING_M)
    at_h_l = next(i for i in range(len(rows)) if _median_of_five(height, i) <= AT_H_L_M)
    miss = None
    if start is not None:
        r = rows[0]
        miss = math.dist((float(r["north_m"]), float(r["east_m"]), -float(r["down_m"])), start)
    trigger = t[0]
    return Phases(miss, t[descending] - trigger, t[at_h_l] - t[descending],
                  land_s - t[at_h_l], result["time_s"] - (land_s - trigger), result["time_s"])


def _starts(recordings: list[Path]) -> dict[str, tuple[float, float, float]]:
    table = recordings[0].parent.parent / "trials.csv"
    if not table.exists():
        return {}
    with open(table, newline="") as f:
        return {f"trial_{int(r['trial']):04d}": (float(r["start_x_m"]), float(r["start_y_m"]),
                                                  float(r["start_alt_m"]))
                for r in csv.DictReader(f)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("recordings", nargs="+", type=Path)
    args = parser.parse_args()
    starts = _starts(args.recordings)
    print("recording        start miss   align  descent  wait at H_L  blind  total (s)")
    done: list[Phases] = []
    for folder in args.recordings:
        try:
            p = phases(folder, starts.get(folder.name))
        except (ValueError, StopIteration, OSError) as exc:
            print(f"{folder.name:16s} skipped: {exc}")
            continue
        done.append(p)
        miss = "" if p.start_miss_m is None else f"{p.start_miss_m:.2f} m"
        print(f"{folder.name:16s} {miss:>10s} {p.align_s:7.1f} {p.descent_s:8.1f} "
              f"{p.wait_s:12.1f} {p.blind_s:6.1f} {p.total_s:6.1f}")
    if done:
        misses = [p.start_miss_m for p in done if p.start_miss_m is not None]
        miss = f"{statistics.mean(misses):.2f} m" if misses else ""
        print(f"{'mean of ' + str(len(done)):16s} {miss:>10s} "
              f"{statistics.mean(p.align_s for p in done):7.1f} "
              f"{statistics.mean(p.descent_s for p in done):8.1f} "
              f"{statistics.mean(p.wait_s for p in done):12.1f} "
              f"{statistics.mean(p.blind_s for p in done):6.1f} "
              f"{statistics.mean(p.total_s for p in done):6.1f}")


if __name__ == "__main__":
    main()
