"""The command lines and environments PX4 and ArduPilot SITL would be started with (neither is
installed here: these are asserted, the built-in vehicle's plan is run in test_launcher.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from companion.launch import LaunchError, ardupilot_plan, make_launcher, px4_plan
from companion.launch.process import Launcher


def _px4_checkout(tmp_path: Path) -> Path:
    binary = tmp_path / "PX4-Autopilot" / "build" / "px4_sitl_default" / "bin" / "px4"
    binary.parent.mkdir(parents=True)
    binary.write_text("")
    return tmp_path / "PX4-Autopilot"


def _arducopter(tmp_path: Path, with_defaults: bool) -> Path:
    root = tmp_path / "ardupilot"
    binary = root / "build" / "sitl" / "bin" / "arducopter"
    binary.parent.mkdir(parents=True)
    binary.write_text("")
    if with_defaults:
        parm = root / "Tools" / "autotest" / "default_params" / "copter.parm"
        parm.parent.mkdir(parents=True)
        parm.write_text("FRAME_CLASS 1\n")
    return binary


def test_px4_sih_headless_on_the_instances_api_port(tmp_path: Path) -> None:
    checkout = _px4_checkout(tmp_path)
    build = checkout / "build" / "px4_sitl_default"
    plan = px4_plan(checkout, instance=2, speed_factor=4)
    assert plan.command == (str(build / "bin" / "px4"), "-d", "-i", "2",
                            "-w", str(build / "rootfs" / "2"), str(build / "etc"))
    assert plan.env == {"PX4_SYS_AUTOSTART": "10040", "PX4_SIM_MODEL": "sihsim_quadx",
                        "PX4_SIM_SPEED_FACTOR": "4", "HEADLESS": "1"}
    assert plan.cwd == str(build / "rootfs" / "2")
    assert plan.fc_url == "udpin://127.0.0.1:14542"   # PX4 sends to 14540 + instance


def test_px4_without_a_build_says_how_to_build(tmp_path: Path) -> None:
    with pytest.raises(LaunchError, match="make px4_sitl_default"):
        px4_plan(tmp_path)


@pytest.mark.parametrize("with_defaults", [True, False])
def test_ardupilot_quad_with_a_downward_rangefinder(tmp_path: Path, with_defaults: bool) -> None:
    binary = _arducopter(tmp_path, with_defaults)
    work = tmp_path / "work"
    plan = ardupilot_plan(binary, instance=1, speed_factor=3, workdir=work)
    ours = str(work / "hil-landing-rangefinder.parm")
    copter = str(binary.parents[3] / "Tools" / "autotest" / "default_params" / "copter.parm")
    defaults = f"{copter},{ours}" if with_defaults else ours
    assert plan.command == (str(binary), "--model", "+", "--speedup", "3",
                            "--defaults", defaults, "-I", "1", "--wipe",
                            "--home", "47.397742,8.545594,488,0")
    assert plan.fc_url == "tcp://127.0.0.1:5770"     # 5760 + 10 * instance
    params = dict(line.split() for line in plan.files[ours].splitlines())
    assert params == {"RNGFND1_TYPE": "100", "RNGFND1_ORIENT": "25",
                      "RNGFND1_MIN": "0.2", "RNGFND1_MAX": "40"}   # metres in 4.8


def test_the_parameter_file_is_written_when_the_launcher_starts(tmp_path: Path) -> None:
    binary = _arducopter(tmp_path, False)   # an empty file: exec fails after the file is written
    plan = ardupilot_plan(binary, workdir=tmp_path / "work")
    with pytest.raises(LaunchError, match="cannot start ArduCopter"):
        Launcher(plan).start()
    (path, text), = plan.files.items()
    assert Path(path).read_text() == text


@pytest.mark.parametrize("factor", [0.0, -1.0, float("nan"), 1000.0])
def test_bad_speed_factors_are_refused(tmp_path: Path, factor: float) -> None:
    with pytest.raises(ValueError, match="speed factor"):
        px4_plan(_px4_checkout(tmp_path), speed_factor=factor)


def test_launchers_side_by_side_get_distinct_instances_and_ports(tmp_path: Path) -> None:
    checkout = _px4_checkout(tmp_path)
    first = make_launcher("px4", checkout)
    second = make_launcher("px4", checkout)
    try:
        assert first.instance.number != second.instance.number
        assert first.fc_url != second.fc_url
        released = first.instance.number
        first.close()
        third = make_launcher("px4", checkout)
        assert third.instance.number == released   # given back on close
        third.close()
    finally:
        second.close()


def test_unknown_kind_and_missing_path_are_value_errors() -> None:
    with pytest.raises(ValueError, match="unknown SITL kind"):
        make_launcher("gazebo")
    with pytest.raises(ValueError, match="needs a path"):
        make_launcher("px4")


# Stand-ins for the real binaries: they check what the launcher gives them (arguments,
# environment, working directory, parameter file) the way PX4 and ArduPilot would need it, then
# become the built-in vehicle on the port the real one would use. A high instance number keeps
# clear of a real SITL on the default ports.
_FAKE_PX4 = '''#!{python}
import os, sys
args = sys.argv[1:]
assert os.environ["PX4_SIM_MODEL"] == "sihsim_quadx" and os.environ["PX4_SYS_AUTOSTART"] == "10040"
assert args[0] == "-d" and os.path.isdir(args[-1])
assert os.path.realpath(os.getcwd()) == os.path.realpath(args[args.index("-w") + 1])
n = int(args[args.index("-i") + 1])
os.execv(sys.executable, [sys.executable, "-m", "companion.cli", "sitl", "--mavlink",
         f"udpout:127.0.0.1:{{14540 + n}}", "--speed-factor", os.environ["PX4_SIM_SPEED_FACTOR"]])
'''
_FAKE_ARDUCOPTER = '''#!{python}
import os, sys
args = sys.argv[1:]
defaults = args[args.index("--defaults") + 1].split(",")
assert "RNGFND1_TYPE 100" in open(defaults[-1]).read()
n = int(args[args.index("-I") + 1])
os.execv(sys.executable, [sys.executable, "-m", "companion.cli", "sitl", "--autopilot",
         "ardupilot", "--mavlink", f"tcpin:127.0.0.1:{{5760 + 10 * n}}",
         "--speed-factor", args[args.index("--speedup") + 1]])
'''


def _make_executable(path: Path, text: str) -> None:
    path.write_text(text.format(python=sys.executable))
    path.chmod(0o755)


def test_a_px4_stand_in_comes_up_on_the_instances_port(tmp_path: Path) -> None:
    checkout = _px4_checkout(tmp_path)
    (checkout / "build" / "px4_sitl_default" / "etc").mkdir()
    _make_executable(checkout / "build" / "px4_sitl_default" / "bin" / "px4", _FAKE_PX4)
    with Launcher(px4_plan(checkout, instance=37, speed_factor=2), boot_timeout_s=30) as sitl:
        assert sitl.fc_url == "udpin://127.0.0.1:14577"
        assert sitl.stop() == 0


def test_each_px4_boot_starts_from_the_airframes_defaults_not_the_last_runs_parameters(
        tmp_path: Path) -> None:
    """PX4 saves learnt accelerometer offsets among its parameters when it disarms: left in
    place, every trial would start from what the trial before it learnt."""
    checkout = _px4_checkout(tmp_path)
    (checkout / "build" / "px4_sitl_default" / "etc").mkdir()
    _make_executable(checkout / "build" / "px4_sitl_default" / "bin" / "px4", _FAKE_PX4)
    workdir = checkout / "build" / "px4_sitl_default" / "rootfs" / "38"
    workdir.mkdir(parents=True)
    for name in ("parameters.bson", "parameters_backup.bson", "dataman"):
        (workdir / name).write_bytes(b"CAL_ACC0_XOFF -0.07")
    (workdir / "log").mkdir()  # its flight logs stay
    with Launcher(px4_plan(checkout, instance=38), boot_timeout_s=30) as sitl:
        assert sorted(p.name for p in workdir.iterdir()) == ["log"]
        assert sitl.stop() == 0


def test_an_arducopter_stand_in_comes_up_on_the_instances_port(tmp_path: Path) -> None:
    binary = _arducopter(tmp_path, with_defaults=True)
    _make_executable(binary, _FAKE_ARDUCOPTER)
    with Launcher(ardupilot_plan(binary, instance=37, workdir=tmp_path / "w"),
                  boot_timeout_s=30) as sitl:
        assert sitl.fc_url == "tcp://127.0.0.1:6130"
        assert sitl.stop() == 0
