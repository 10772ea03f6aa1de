"""`hil-landing vectors`, `detect` and `bench detector`, run in-process through the real CLI."""

from __future__ import annotations

import argparse
import csv
import json
import math

import cv2
import numpy as np
import pytest

from zynq_frames import RING, SQUARE, draw_pad

from companion.cli import main
from zynq.commands import add_bench_target, register
from zynq.pl import ReferencePipeline


@pytest.fixture
def pad_png(tmp_path):
    path = tmp_path / "pad.png"
    cv2.imwrite(str(path), draw_pad((700.0, 300.0), 30.0))
    return path


def read_hex(path, digits: int) -> np.ndarray:
    lines = path.read_text().splitlines()
    assert all(len(line) == digits for line in lines)
    return np.array([int(line, 16) for line in lines], dtype=np.int64)


def test_vectors_writes_every_stage_as_raw_hex_and_objects_csv(pad_png, tmp_path, capsys):
    out = tmp_path / "vectors"
    assert main(["vectors", str(pad_png), "--out", str(out)]) == 0
    assert "objects" in capsys.readouterr().out
    manifest = json.loads((out / "manifest.json").read_text())
    stages = ReferencePipeline().run(cv2.imread(str(pad_png)))
    names = [f["name"] for f in manifest["files"]]
    assert names[0] == "00_input" and names[-1] == "08_labels"
    binary = np.fromfile(out / "07_binary.raw", np.uint8).reshape(720, 1280)
    assert np.array_equal(binary, stages.binary)
    assert np.array_equal(read_hex(out / "07_binary.hex", 2), binary.ravel())
    grid = np.fromfile(out / "05_block_threshold.raw", np.uint8).reshape(18, 32)
    assert np.array_equal(grid, stages.block_threshold)
    labels = np.fromfile(out / "08_labels.raw", "<u4").reshape(720, 1280)
    assert np.array_equal(labels, stages.labels)
    rgb = read_hex(out / "00_input.hex", 6)
    bgr = cv2.imread(str(pad_png)).reshape(-1, 3).astype(np.int64)
    assert np.array_equal(rgb, (bgr[:, 2] << 16) | (bgr[:, 1] << 8) | bgr[:, 0])
    with open(out / "objects.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["area"]) for r in rows] == stages.table[:, 0].tolist()
    assert manifest["objects"] == len(rows) >= 3


def test_detect_prints_one_json_object_and_draws_the_overlay(pad_png, tmp_path, capsys):
    overlay = tmp_path / "overlay.png"
    assert main(["detect", str(pad_png), "--altitude", "5.5", "--ring-px", str(RING),
                 "--square-px", str(SQUARE), "--overlay", str(overlay)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["found"] is True and result["ring_seen"] is True
    assert result["x_px"] == pytest.approx(60.5, abs=0.6)
    assert result["theta_rad"] == pytest.approx(math.radians(30.0), abs=0.02)
    drawn = cv2.imread(str(overlay))
    assert drawn.shape == (720, 1280, 3)
    assert not np.array_equal(drawn, cv2.imread(str(pad_png)))


def test_detect_reports_nothing_on_an_empty_image(tmp_path, capsys):
    path = tmp_path / "empty.png"
    cv2.imwrite(str(path), np.full((720, 1280, 3), 120, np.uint8))
    assert main(["detect", str(path), "--altitude", "6", "--reference"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["found"] is False and result["x_px"] is None


def test_bad_inputs_are_one_line_errors(tmp_path, capsys):
    assert main(["detect", str(tmp_path / "missing.png"), "--altitude", "5"]) == 2
    err = capsys.readouterr().err
    assert "cannot read image" in err and "no such file" in err
    odd = tmp_path / "odd.png"
    cv2.imwrite(str(odd), np.zeros((100, 130, 3), np.uint8))
    assert main(["vectors", str(odd), "--out", str(tmp_path / "v")]) == 2
    assert "blocks" in capsys.readouterr().err
    assert main(["detect", str(odd), "--altitude", "-1"]) == 2
    assert "altitude" in capsys.readouterr().err
    assert main(["bench"]) == 2


def test_an_overlay_or_render_file_opencv_cannot_write_is_refused_before_any_work(
        pad_png, tmp_path, capsys):
    capsys.readouterr()
    assert main(["detect", str(pad_png), "--altitude", "5", "--overlay",
                 str(tmp_path / "o.xyz")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().endswith("use .png, .jpg, .bmp or .tif")
    assert len(err.strip().splitlines()) == 1
    assert main(["render", "--out", str(tmp_path / "r.xyz")]) == 2
    assert "use .png" in capsys.readouterr().err
    assert not any(tmp_path.glob("*.xyz"))


def test_bench_detector_prints_the_figures_as_json(capsys):
    assert main(["bench", "detector", "--json", "--seconds", "0.05"]) == 0
    figures = json.loads(capsys.readouterr().out)
    for key in ("fast_1thread_fps", "fast_default_fps", "reference_fps", "aruco_fps"):
        assert figures[key] > 0
    assert figures["aruco_found"] is True
    assert figures["pads_found"] == figures["frames"]
    assert figures["fast_1thread_best_fps"] >= figures["fast_1thread_fps"]


def test_other_packages_can_add_bench_targets():
    parser = argparse.ArgumentParser()
    subparsers = parser.add_subparsers(dest="command")
    register(subparsers)
    add_bench_target(subparsers, "link", help="another target").set_defaults(handler=len)
    args = parser.parse_args(["bench", "link"])
    assert args.target == "link" and args.handler is len
    assert parser.parse_args(["bench", "detector", "--json"]).json is True


def test_bench_rate_takes_every_frame_in_turn_over_all_windows():
    from zynq.ps.bench import _rate

    seen = []
    rate = _rate(seen.append, count=3, seconds=0.02, min_calls=2, windows=4)
    assert seen[0] == 0  # the warm-up call
    calls = seen[1:]
    assert len(calls) >= 8 and calls == [i % 3 for i in range(len(calls))]
    assert rate.best >= rate.median > 0 and rate.cpu > 0
