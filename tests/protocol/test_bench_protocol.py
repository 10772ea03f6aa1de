"""The decoder benchmark still runs (tiny sizes; the figures themselves are not judged here)."""

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_protocol.py"


def test_benchmark_runs_and_reports_both_directions() -> None:
    result = subprocess.run(
        [sys.executable, str(BENCH), "--messages", "300", "--repeats", "1", "--seed", "7"],
        capture_output=True, text=True, check=False, timeout=120,
    )
    assert result.returncode == 0, result.stderr
    rows = [line.split() for line in result.stdout.splitlines()]
    rates = {(row[0], row[3]): float(row[4].replace(",", "")) for row in rows
             if len(row) == 7 and row[1] == "->"}
    assert set(rates) == {(d, c) for d in ("pc", "dut") for c in ("1", "64", "4096")}
    assert all(rate > 0 for rate in rates.values())
