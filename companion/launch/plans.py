"""Launch plans: the command line, environment and link of each SITL the companion can start.

Pure functions (they only look whether the files exist): the tests assert on the exact command
lines PX4 and ArduPilot would be run with; the built-in vehicle's plan runs for real.
See docs/real_autopilots.md for the facts behind each line.
"""

from __future__ import annotations

import math
import socket
import sys
import tempfile
from pathlib import Path

from companion.launch.errors import LaunchError
from companion.launch.process import LaunchPlan

PX4_API_PORT = 14540        # PX4's offboard/API link sends to 14540 + instance
ARDUPILOT_TCP_PORT = 5760   # ArduPilot SITL's SERIAL0: 5760 + 10 * instance
PX4_SIH_AIRFRAME = "10040"  # ROMFS airframe 10040_sihsim_quadx
PX4_SAVED_STATE = ("parameters.bson", "parameters_backup.bson", "dataman")  # per instance
# ArduPilot's SITL home: any fixed place works, the pad sits at the EKF origin (docs).
ARDUPILOT_HOME = "47.397742,8.545594,488,0"

# A downward rangefinder in ArduPilot SITL; MIN/MAX are metres from 4.6 on (cm before).
ARDUPILOT_RANGEFINDER_PARAMS = {
    "RNGFND1_TYPE": 100,    # SITL rangefinder
    "RNGFND1_ORIENT": 25,   # pointing down
    "RNGFND1_MIN": 0.2,
    "RNGFND1_MAX": 40.0,
}


def _check_speed(speed_factor: float) -> None:
    if not (math.isfinite(speed_factor) and 0.1 <= speed_factor <= 100.0):
        raise ValueError(f"speed factor must be within 0.1..100, got {speed_factor}")


def px4_plan(checkout: str | Path, instance: int = 0, speed_factor: float = 1.0) -> LaunchPlan:
    """PX4 SITL with the SIH quadrotor, headless (no Gazebo), from a built checkout."""
    _check_speed(speed_factor)
    build = Path(checkout).expanduser().resolve() / "build" / "px4_sitl_default"
    binary = build / "bin" / "px4"
    if not binary.is_file():
        raise LaunchError(f"no PX4 SITL build at {binary}: run `make px4_sitl_default` in the "
                          f"PX4-Autopilot checkout first")
    workdir = build / "rootfs" / str(instance)
    # PX4 saves its parameters in the instance's folder, the accelerometer offsets its
    # in-flight calibration learnt among them (CAL_ACC0_XOFF ..., SENS_IMU_AUTOCAL): every
    # trial would start from what the one before left (0.07 m/s^2 after a few hundred here).
    # Each boot starts from the airframe's defaults instead, as ArduPilot's --wipe does.
    return LaunchPlan(
        name=f"PX4 SITL (SIH) instance {instance}",
        command=(str(binary), "-d", "-i", str(instance), "-w", str(workdir),
                 str(build / "etc")),
        fc_url=f"udpin://127.0.0.1:{PX4_API_PORT + instance}",
        env={"PX4_SYS_AUTOSTART": PX4_SIH_AIRFRAME, "PX4_SIM_MODEL": "sihsim_quadx",
             "PX4_SIM_SPEED_FACTOR": f"{speed_factor:g}", "HEADLESS": "1"},
        cwd=str(workdir),
        stale=tuple(str(workdir / name) for name in PX4_SAVED_STATE))


def ardupilot_param_text() -> str:
    return "".join(f"{name} {value:g}\n" for name, value in ARDUPILOT_RANGEFINDER_PARAMS.items())


def ardupilot_plan(binary: str | Path, instance: int = 0, speed_factor: float = 1.0,
                   workdir: str | Path | None = None) -> LaunchPlan:
    """ArduCopter SITL (quad, + frame) with a downward rangefinder, over TCP 5760 + 10 * instance.

    The copter defaults of the checkout (``Tools/autotest/default_params/copter.parm``, found
    from a ``build/sitl/bin/arducopter`` binary) come first when present, our rangefinder
    parameters last; ``--wipe`` makes every (re)start load them afresh.
    """
    _check_speed(speed_factor)
    path = Path(binary).expanduser().resolve()
    if not path.is_file():
        raise LaunchError(f"no ArduCopter SITL binary at {path}: build it with `./waf "
                          "configure --board sitl && ./waf copter` (build/sitl/bin/arducopter)")
    folder = Path(workdir) if workdir else (Path(tempfile.gettempdir()) / "hil-landing-launch"
                                            / f"ardupilot-{instance}")
    params = folder / "hil-landing-rangefinder.parm"
    defaults = [str(params)]
    copter = path.parents[3] / "Tools" / "autotest" / "default_params" / "copter.parm" \
        if len(path.parents) > 3 else None
    if copter is not None and copter.is_file():
        defaults.insert(0, str(copter))
    return LaunchPlan(
        name=f"ArduCopter SITL instance {instance}",
        command=(str(path), "--model", "+", "--speedup", f"{speed_factor:g}",
                 "--defaults", ",".join(defaults), "-I", str(instance), "--wipe",
                 "--home", ARDUPILOT_HOME),
        fc_url=f"tcp://127.0.0.1:{ARDUPILOT_TCP_PORT + 10 * instance}",
        cwd=str(folder),
        files={str(params): ardupilot_param_text()})


def builtin_plan(autopilot: str = "px4", speed_factor: float = 1.0, seed: int = 0,
                 port: int | None = None) -> LaunchPlan:
    """The built-in vehicle in its own process (``hil-landing sitl``), linked as the real one:
    PX4 personality sends UDP to the companion's port, ArduPilot serves TCP."""
    _check_speed(speed_factor)
    if autopilot not in ("px4", "ardupilot"):
        raise ValueError(f"autopilot must be px4 or ardupilot, got {autopilot!r}")
    tcp = autopilot == "ardupilot"
    port = port or free_port(tcp)
    mavlink = f"tcpin:127.0.0.1:{port}" if tcp else f"udpout:127.0.0.1:{port}"
    return LaunchPlan(
        name=f"built-in vehicle ({autopilot}) process",
        command=(sys.executable, "-m", "companion.cli", "sitl", "--autopilot", autopilot,
                 "--mavlink", mavlink, "--speed-factor", f"{speed_factor:g}",
                 "--seed", str(seed)),
        fc_url=f"tcp://127.0.0.1:{port}" if tcp else f"udpin://127.0.0.1:{port}")


def free_port(tcp: bool) -> int:
    """A port the kernel says is free on 127.0.0.1 now (for the built-in vehicle's link)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM if tcp else socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
