"""A 2 x 2 sweep end to end: the same rows on the local pool, on a Dask LocalCluster, on a
scheduler and worker started as separate processes, and after a Dask worker is killed in the
middle of a trial; an interrupted sweep resumed."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from companion.campaign.engines import DaskEngine, LocalEngine
from companion.campaign.records import read_rows
from companion.campaign.runner import CampaignConfig, CampaignError
from companion.campaign.sweep import CELLS_DIR, parse_spec, run_sweep

pytestmark = pytest.mark.slow

# Low starts keep the trials short; the grid is the issue's.
SPEC = parse_spec("""
seed = 1
trials = 1
[fixed]
"start.altitude_min_m" = 5
"start.altitude_max_m" = 5.5
[grid]
"controller.k1_xy" = [1.2, 1.8]
"controller.dwell_s" = [0.5, 1.0]
""")
BASE = CampaignConfig(workers=2)


class Interrupt(Exception):
    pass


def _rows(out: Path) -> list[dict]:
    """trials.csv without the wall time (the one column that depends on the machine)."""
    with (out / "trials.csv").open(newline="") as handle:
        return sorted(({k: v for k, v in row.items() if k != "wall_s"}
                       for row in csv.DictReader(handle)),
                      key=lambda r: (int(r["cell"]), int(r["trial"])))


@pytest.fixture(scope="module")
def local(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "local"
    run_sweep(out, SPEC, BASE, LocalEngine(2))
    return out


def test_a_sweep_writes_its_tables_and_figure(local: Path) -> None:
    rows = _rows(local)
    assert len(rows) == 4
    assert [(r["controller.k1_xy"], r["controller.dwell_s"]) for r in rows] == [
        ("1.2", "0.5"), ("1.2", "1"), ("1.8", "0.5"), ("1.8", "1")]
    assert all(r["outcome"] == "success" for r in rows)
    table = pq.read_table(local / "trials.parquet")
    assert table.num_rows == 4 and table.column("controller.k1_xy").to_pylist() == [1.2, 1.2, 1.8, 1.8]
    with (local / "cells.csv").open(newline="") as handle:
        cells = list(csv.DictReader(handle))
    assert [c["success"] for c in cells] == ["1"] * 4
    summary = json.loads((local / "summary.json").read_text())
    assert summary["trials"] == 4 and summary["parameters"] == list(SPEC.parameters)
    assert (local / "sweep.png").stat().st_size > 10_000
    for index in range(4):  # each cell an ordinary campaign folder
        assert (local / CELLS_DIR / f"cell_{index:03d}" / "report.md").exists()


def test_a_dask_localcluster_gives_the_same_rows(local: Path, tmp_path: Path) -> None:
    run_sweep(tmp_path / "dask", SPEC, BASE, DaskEngine(2))
    assert _rows(tmp_path / "dask") == _rows(local)


def test_a_separately_started_scheduler_and_worker_give_the_same_rows(
        local: Path, tmp_path: Path) -> None:
    dask = shutil.which("dask", path=os.path.dirname(sys.executable))
    assert dask, "the dask command comes with distributed"
    address_file = tmp_path / "scheduler.json"
    scheduler = subprocess.Popen([dask, "scheduler", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", str(address_file)],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not address_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(address_file.read_text())["address"]
        worker = subprocess.Popen([dask, "worker", address, "--nworkers", "2", "--nthreads", "1",
                                   "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        run_sweep(tmp_path / "remote", SPEC, BASE, DaskEngine(2, scheduler=address))
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.send_signal(signal.SIGINT)
                process.wait(timeout=30)
    assert _rows(tmp_path / "remote") == _rows(local)


def test_a_worker_killed_in_the_middle_of_a_trial_costs_no_row_and_doubles_none(
        local: Path, tmp_path: Path) -> None:
    from distributed import LocalCluster

    killed: list[int] = []

    def kill_a_busy_worker(client) -> None:
        def watch() -> None:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                busy = [w for w, keys in client.processing().items() if keys]
                if busy:
                    time.sleep(1.5)  # well into the trial
                    pids = client.run(os.getpid, workers=busy[:1])
                    pid = next(iter(pids.values()))
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    return
                time.sleep(0.1)

        threading.Thread(target=watch, daemon=True).start()

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        run_sweep(tmp_path / "killed", SPEC, BASE,
                  DaskEngine(2, scheduler=cluster.scheduler_address, on_client=kill_a_busy_worker))
    assert len(killed) == 1
    assert _rows(tmp_path / "killed") == _rows(local)


def test_an_interrupted_sweep_resumes_without_flying_a_finished_trial_again(
        local: Path, tmp_path: Path) -> None:
    out = tmp_path / "cut"
    seen: list = []

    def stop_after_two(row) -> None:
        seen.append(row)
        if len(seen) == 2:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_sweep(out, SPEC, replace(BASE, workers=1), LocalEngine(1), on_trial=stop_after_two)
    kept = {p.parent.name: read_rows(p.parent) for p in (out / CELLS_DIR).glob("*/trials.csv")}
    assert sum(len(rows) for rows in kept.values()) == 2
    with pytest.raises(CampaignError, match="--resume"):
        run_sweep(out, SPEC, BASE, LocalEngine(1))
    flown: list = []
    run_sweep(out, SPEC, BASE, LocalEngine(1), resume=True, on_trial=flown.append)
    assert len(flown) == 2  # only the two that had not finished
    for cell, rows in kept.items():  # the finished rows are as they were
        assert read_rows(out / CELLS_DIR / cell)[:len(rows)] == rows
    assert _rows(out) == _rows(local)
    other = parse_spec(SPEC.text.replace("trials = 1", "trials = 2"))
    with pytest.raises(CampaignError, match="another spec"):
        run_sweep(out, other, BASE, LocalEngine(1), resume=True)
