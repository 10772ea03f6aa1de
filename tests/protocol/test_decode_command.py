"""`hil-landing decode` on hand-made captures, as a real process and in-process via main()."""

import io
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from companion.cli import main
from protocol.capture import decode_capture
from protocol.serial_link import SerialLink

PC_CAPTURE = (
    b"\x00\x00Am09Ac87C128S026"  # noise, then altitude 9.87 m and the sizes at that altitude
    b"garbage\r\n"  # noise without frame letters
    b"Am0C096S019"  # an altitude frame cut short by the next frame letter
    b"T1x1"  # a broken trigger
    b"T111T111T000"
    b"Ac5"  # cut off by the end of the capture
)
PC_OUTPUT = """\
{"type": "altitude_m", "value": 9}
{"type": "altitude_cm", "value": 87}
{"type": "ring_size", "value": 128}
{"type": "square_size", "value": 26}
{"type": "ring_size", "value": 96}
{"type": "square_size", "value": 19}
{"type": "trigger", "on": true}
{"type": "trigger", "on": true}
{"type": "trigger", "on": false}
{"type": "summary", "messages": 9, "skipped_bytes": 21, "malformed": 3}
"""

DUT_CAPTURE = (
    b"\xff\xfeboot v1.0\r\n"  # power-up noise: a line without any "c:" start
    b"t:1\na:\nf:\n"
    b"v:3.456,7.892,1.936\n"  # the paper's example
    b"y:-12.5\n"
    b"v:1.0,nan,0\n"  # not a finite number
    b"y:" + b"9" * 70 + b"\n"  # longer than 64 bytes
    b"#&v:0.000,0.000,0.500\r\n"  # noise before the message on its line, CRLF
    b"l:\n"
    b"v:0.1,0.2"  # cut off by the end of the capture
)
DUT_OUTPUT = """\
{"type": "trigger_ack", "on": true}
{"type": "need_altitude"}
{"type": "need_figures"}
{"type": "velocity", "vx": 3.456, "vy": 7.892, "vz": 1.936}
{"type": "yaw_rate", "value": -12.5}
{"type": "velocity", "vx": 0.0, "vy": 0.0, "vz": 0.5}
{"type": "land"}
{"type": "summary", "messages": 7, "skipped_bytes": 109, "malformed": 3}
"""

CASES = [("pc", PC_CAPTURE, PC_OUTPUT), ("dut", DUT_CAPTURE, DUT_OUTPUT)]
# The console script next to this interpreter (the project's venv), else the one on PATH.
SCRIPT = shutil.which("hil-landing", path=str(Path(sys.executable).parent)) or "hil-landing"


@pytest.mark.parametrize(("direction", "capture", "output"), CASES)
def test_console_script_on_a_capture_file(tmp_path, direction, capture, output) -> None:
    path = tmp_path / f"{direction}.bin"
    path.write_bytes(capture)
    result = subprocess.run([SCRIPT, "decode", "--from", direction, str(path)],
                            capture_output=True, text=True, check=False)
    assert (result.returncode, result.stdout, result.stderr) == (0, output, "")


@pytest.mark.parametrize(("direction", "capture", "output"), CASES)
def test_main_on_a_capture_file(tmp_path, capsys, direction, capture, output) -> None:
    path = tmp_path / f"{direction}.bin"
    path.write_bytes(capture)
    assert main(["decode", "--from", direction, str(path)]) == 0
    assert capsys.readouterr().out == output


@pytest.mark.parametrize(("direction", "capture", "output"), CASES)
def test_main_on_stdin(monkeypatch, capsys, direction, capture, output) -> None:
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(capture)))
    assert main(["decode", "--from", direction, "-"]) == 0
    assert capsys.readouterr().out == output


@pytest.mark.parametrize(("direction", "capture", "output"), CASES)
def test_stdin_pipe_written_in_pieces(direction, capture, output) -> None:
    # Pieces of 5 bytes with pauses split frames and lines across the process's reads.
    process = subprocess.Popen([sys.executable, "-m", "companion.cli", "decode", "--from",
                                direction, "-"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=False)
    for start in range(0, len(capture), 5):
        process.stdin.write(capture[start : start + 5])
        process.stdin.flush()
        time.sleep(0.002)
    stdout, stderr = process.communicate(timeout=30)
    assert (process.returncode, stdout.decode(), stderr) == (0, output, b"")


@pytest.mark.parametrize("chunk_bytes", [1, 2, 3, 5, 7, 64])
@pytest.mark.parametrize(("direction", "capture", "output"), CASES)
def test_records_do_not_depend_on_read_size(direction, capture, output, chunk_bytes) -> None:
    records = decode_capture(io.BytesIO(capture), direction, chunk_bytes=chunk_bytes)
    assert "".join(json.dumps(record) + "\n" for record in records) == output


@pytest.mark.parametrize("direction", ["pc", "dut"])
def test_noise_or_nothing_is_still_a_readable_capture(tmp_path, capsys, direction) -> None:
    empty, noise = tmp_path / "empty", tmp_path / "noise"
    empty.write_bytes(b"")
    noise.write_bytes(bytes(range(256)).replace(b"\n", b""))
    assert main(["decode", "--from", direction, str(empty)]) == 0
    assert capsys.readouterr().out == (
        '{"type": "summary", "messages": 0, "skipped_bytes": 0, "malformed": 0}\n'
    )
    assert main(["decode", "--from", direction, str(noise)]) == 0
    summary = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert summary["type"] == "summary" and summary["messages"] == 0
    assert summary["skipped_bytes"] == 255


@pytest.mark.parametrize("what", ["missing", "directory"])
def test_unreadable_file_is_one_line_and_exit_2(tmp_path, what) -> None:
    path = tmp_path / "capture.bin" if what == "missing" else tmp_path
    result = subprocess.run([SCRIPT, "decode", "--from", "pc", str(path)],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.startswith(f"hil-landing decode: cannot read {path}: ")
    assert result.stderr.count("\n") == 1


def test_unreadable_file_via_main(tmp_path, capsys) -> None:
    assert main(["decode", "--from", "dut", str(tmp_path / "nope")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    missing = tmp_path / "nope"
    assert captured.err == f"hil-landing decode: cannot read {missing}: No such file or directory\n"


def test_direction_is_required_and_checked(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["decode", "--from", "fpga", "-"])
    assert exit_.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
    with pytest.raises(ValueError, match="direction must be one of pc, dut"):
        list(decode_capture(io.BytesIO(b""), "fpga"))  # type: ignore[arg-type]


def test_pty_pair_command_until_interrupted() -> None:
    process = subprocess.Popen([SCRIPT, "pty-pair"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        fields = dict(item.split("=", 1) for item in process.stdout.readline().split())
        with SerialLink.open(fields["pc"]) as pc, SerialLink.open(fields["dut"]) as dut:
            pc.write(b"Am09Ac87")
            assert dut.read(5.0) == b"Am09Ac87"
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=10) == 130
        assert process.stderr.read() == "hil-landing: interrupted\n"
    finally:
        process.kill()
        process.wait()
