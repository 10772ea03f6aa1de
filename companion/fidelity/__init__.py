"""How closely the built-in vehicle flies like the real autopilots, measured.

``hil-landing fidelity record`` flies the experiments of :mod:`.experiments` on a SITL (or any
autopilot) and writes a JSON recording; ``hil-landing fidelity compare`` replays them on the
built-in vehicle's personality and compares figure by figure (:mod:`.metrics`). The project's
own recordings of PX4 v1.16 and ArduCopter SITL live in tests/data/fidelity/ and CI checks the
built-in vehicle against them (docs/fidelity.md).
"""

from __future__ import annotations

import gzip
import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from companion.clock import LockstepClock
from companion.fc import open_flight_controller
from companion.fidelity.experiments import EXPERIMENTS, Recorder
from companion.fidelity.metrics import Comparison, compare, figures, group_figures

if TYPE_CHECKING:
    from sitl.vehicle.params import VehicleParams

# The experiments measure the autopilot itself, without the client's velocity-bias correction.
RAW = {"compensate_velocity_bias": False}
# The built-in estimator that stands in for each SITL's (sitl.vehicle.params.ESTIMATORS).
STAND_IN_ESTIMATOR = {"px4": "px4-sih", "ardupilot": "default"}

__all__ = ["RAW", "STAND_IN_ESTIMATOR", "Comparison", "Recorder", "compare", "figures",
           "group_figures", "load_recording", "replay_on_builtin"]


def load_recording(path: Path) -> dict:
    """A file written by ``fidelity record`` (plain, or gzipped as in tests/data/fidelity/)."""
    try:
        with (gzip.open(path, "rt") if path.suffix == ".gz" else path.open()) as stream:
            recording = json.load(stream)
    except (OSError, EOFError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    if not isinstance(recording, dict) or recording.get("autopilot") not in STAND_IN_ESTIMATOR:
        raise ValueError(f"{path} is not a fidelity recording")
    return recording


def replay_on_builtin(autopilot: str, seed: int = 1,
                      progress: Callable[[str], None] | None = None,
                      params: "VehicleParams | None" = None,
                      only: tuple[str, ...] = EXPERIMENTS) -> dict:
    """The experiments flown on the built-in vehicle's ``autopilot`` personality, in lockstep
    (``params``: the vehicle's, default its personality's own with the estimator that stands
    in for that SITL's; ``only``: these experiments)."""
    from sitl.vehicle.params import VehicleParams
    from sitl.vehicle.vehicle import SimulatedVehicle

    if params is None:
        params = VehicleParams.for_autopilot(autopilot, STAND_IN_ESTIMATOR[autopilot])

    holder: list[SimulatedVehicle] = []
    clock = LockstepClock(lambda dt: holder[0].advance(dt), 0.01)
    with open_flight_controller("udpin://127.0.0.1:0", clock, **RAW) as fc:
        with SimulatedVehicle(params, autopilot=autopilot,
                              mavlink_url=f"udpout:127.0.0.1:{fc.local_port}",
                              seed=seed) as vehicle:
            holder.append(vehicle)
            fc.connect()
            return Recorder(fc, progress).record(only)
