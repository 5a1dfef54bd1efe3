"""The README's Library example runs as written, from any folder (not only the repository's root)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_the_library_example_runs_verbatim_outside_the_repository(tmp_path):
    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("\n## Library\n"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "Config.from_ini(" in code and "compile_population(" in code  # the example it was written for
    script = tmp_path / "example.py"
    script.write_text(code)
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path,
                       timeout=300, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 0, p.stderr
