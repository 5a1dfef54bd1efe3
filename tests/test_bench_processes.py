"""benchmarks/bench_processes.py runs its worker to the end (a worker that failed on a missing import went
unnoticed: the script hid the worker's error behind a CalledProcessError)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_the_smallest_run_of_bench_processes_ends_with_its_table():
    env = dict(os.environ, PROSKY_EPISODE_CACHE="0", PYTHONPATH=str(REPO))
    p = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_processes.py"), "--processes", "1",
                        "--rounds", "1", "--generations", "1", "--pop", "4"],
                       capture_output=True, text=True, cwd=REPO, env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "every run gave the same fitnesses" in p.stdout and "| 1 | " in p.stdout, p.stdout
