"""Launchers of external SITLs the companion starts itself (``--px4 PATH``, ``--ardupilot PATH``,
``--sitl-process``): one process per rig, started, waited for, reset and stopped.

    with make_launcher("px4", "~/PX4-Autopilot") as sitl:
        fc = open_flight_controller(sitl.fc_url, WallClock())

See docs/real_autopilots.md.
"""

from __future__ import annotations

from pathlib import Path

from companion.launch.errors import LaunchError, LaunchTimeout
from companion.launch.instances import InstanceLock, acquire_instance
from companion.launch.plans import ardupilot_plan, builtin_plan, px4_plan
from companion.launch.process import LaunchPlan, Launcher

KINDS = ("px4", "ardupilot", "builtin")

__all__ = ["KINDS", "InstanceLock", "LaunchError", "LaunchPlan", "LaunchTimeout", "Launcher",
           "acquire_instance", "ardupilot_plan", "builtin_plan", "make_launcher", "px4_plan"]


def make_launcher(kind: str, path: str | Path | None = None, *, autopilot: str = "px4",
                  speed_factor: float = 1.0, seed: int = 0,
                  boot_timeout_s: float = 60.0) -> Launcher:
    """A launcher (not started) on an instance number no other launcher on this machine holds.

    ``kind`` "px4" (``path``: a PX4-Autopilot checkout), "ardupilot" (``path``: the arducopter
    binary) or "builtin" (the built-in vehicle in its own process, ``autopilot`` personality).
    """
    if kind not in KINDS:
        raise ValueError(f"unknown SITL kind {kind!r}; choose from {', '.join(KINDS)}")
    if kind != "builtin" and not path:
        raise ValueError(f"the {kind} launcher needs a path")
    lock = acquire_instance(kind)
    try:
        if kind == "px4":
            plan = px4_plan(path, lock.number, speed_factor)
        elif kind == "ardupilot":
            plan = ardupilot_plan(path, lock.number, speed_factor)
        else:
            plan = builtin_plan(autopilot, speed_factor, seed)
    except BaseException:
        lock.release()
        raise
    return Launcher(plan, boot_timeout_s=boot_timeout_s, instance=lock)
