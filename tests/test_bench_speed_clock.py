"""The speed bar's benchmark: its whole-run clock must start before dynamo is imported."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

PROBE = """
import sys
sys.path.insert(0, sys.argv[1])
import bench_neat_vs_neatpython as bench
folder, files = bench._cache_files()
assert folder and files >= 0, (folder, files)
loaded = sorted(m for m in sys.modules if m.startswith(("torch._dynamo", "torch._inductor")))
print("loaded:", loaded)
"""


def test_reading_the_inductor_cache_imports_neither_dynamo_nor_inductor(tmp_path):
    # What full_run does before its clock starts (on a first run, dynamo not yet imported) must leave
    # dynamo and inductor to be imported, and paid for, inside the timed run.
    env = {"TORCHINDUCTOR_CACHE_DIR": str(tmp_path / "cache"), "PATH": "/usr/bin:/bin"}
    p = subprocess.run([sys.executable, "-c", PROBE, str(REPO / "benchmarks")], capture_output=True,
                       text=True, cwd=REPO, env={**env, "PYTHONPATH": str(REPO)}, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "loaded: []", p.stdout
