"""The examples keep working."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_hitting_study_example(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "hitting_study.py"), "--trials", "4",
         "--out", str(tmp_path / "p.npz")],
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "checks ok: True" in proc.stdout
    assert re.search(r"shaped: \d/4 hits", proc.stdout) and re.search(r"baseline: \d/4 hits", proc.stdout)
    assert (tmp_path / "p.npz").exists()
