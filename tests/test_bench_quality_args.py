"""The quality benchmark refuses bad option combinations by name before it trains or writes anything."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from prosky.train.neat_trainer import PUBLISHED_INI

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("extra, message", [
    (("--restart-after", "0"), "--restart-after: must be an integer >= 1 (got 0)"),
    (("--restart-after", "5", "--engine", "neat-python"), "--restart-after: for prosky's engines only"),
    (("--restart-after", "3", "--config", "ELITIST"), "--restart-after: the config's species_elitism = 2"),
    (("--config", "MISSING"), "--config: "),
    (("--disable-prob", "0.5", "--engine", "neat-python"), "--disable-prob: neat-python breeds"),
    (("--pop-size", "0"), "--pop-size: [NEAT] pop_size"),
])
def test_bad_options_exit_2_naming_the_option_before_any_row(tmp_path, extra, message):
    elitist = tmp_path / "elitist.ini"
    elitist.write_text(PUBLISHED_INI.read_text().replace(
        "[DefaultStagnation]\n", "[DefaultStagnation]\nspecies_elitism = 2\n"))
    assert "species_elitism = 2" in elitist.read_text()
    names = {"ELITIST": str(elitist), "MISSING": str(tmp_path / "missing.ini")}
    out = tmp_path / "rows" / "quality.json"
    p = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_quality.py"), "--seeds", "1",
                        "--generations", "1", "--rmin", "0", "--no-compile", "--out", str(out),
                        *(names.get(a, a) for a in extra)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert message in p.stderr, p.stderr
    assert "| r |" not in p.stdout and not out.parent.exists()
