"""Bad arguments to land/campaign/report are one-line errors with exit code 2."""

from pathlib import Path

import pytest

from companion.cli import build_parser, main


def _run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        return int(exc.code)


@pytest.mark.parametrize("argv, needle", [
    (["land", "--start", "1,2,3"], "X,Y,ALT,YAW"),
    (["land", "--start", "0,0,0.2,0"], "altitude"),
    (["land", "--fc", "udpin://127.0.0.1:14540", "--lockstep"], "built-in vehicle"),
    (["campaign", "--trials", "0"], "--trials"),
    (["campaign", "--workers", "x"], "--workers"),
    (["report", "/nonexistent/dir"], "trials.csv"),
    (["land", "--view", "localhost"], "--view wants HOST:PORT"),
    (["campaign", "--view", "host:70000"], "--view wants HOST:PORT"),
    (["land", "--pace", "2", "--realtime"], "--pace paces the lockstep clock"),
    (["land", "--pace", "0"], "within 0.05..100"),
])
def test_bad_arguments_are_one_line_errors(argv: list[str], needle: str, capsys) -> None:
    assert _run(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


def test_unwritable_out_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert _run(["campaign", "--trials", "1", "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert "cannot write" in err and len(err.strip().splitlines()) == 1


def test_existing_out_is_never_overwritten(tmp_path: Path, capsys) -> None:
    (tmp_path / "trials.csv").write_text("something precious\n")
    assert _run(["campaign", "--trials", "1", "--out", str(tmp_path)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (tmp_path / "trials.csv").read_text() == "something precious\n"


@pytest.mark.parametrize("start", ["-0.9,2.1,7,30", "-1,-2,6,0", "-.5,1,5,-90"])
def test_a_start_with_a_negative_first_number_is_a_value_not_an_option(start: str) -> None:
    assert build_parser().parse_args(["land", "--start", start]).start == start


def test_a_rig_that_cannot_start_exits_2_with_one_line(capsys) -> None:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # a port nobody sends to
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert _run(["land", "--fc", f"udpin://127.0.0.1:{port}", "--i-understand-this-flies",
                 "--quiet"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # no landing result: nothing flew
    assert "no PX4 or ArduPilot HEARTBEAT" in captured.err
    assert len(captured.err.strip().splitlines()) == 1 and "connect()" not in captured.err
