"""Run an experiment's ``--quick`` mode in a subprocess, as a user would, and read its summary."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_quick(name: str, root: Path) -> dict:
    """``python -m experiments.<name> --quick --out root`` (its own profile cache, the Agg backend); asserts it
    exits 0 and returns ``root/<name>/summary.json``."""
    env = dict(os.environ, TENDONHAND_CACHE=str(root / "profile_cache"), MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-m", f"experiments.{name}", "--quick", "--out", str(root)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((Path(root) / name / "summary.json").read_text())
