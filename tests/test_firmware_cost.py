"""experiments.firmware_cost in --quick mode: instruction count per tick and memory against the goals."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("valgrind") is None or shutil.which("arm-none-eabi-gcc") is None,
                    reason="valgrind / arm-none-eabi-gcc missing (scripts/test.sh installs them)")
def test_firmware_cost_quick_meets_the_instruction_and_ram_goals(tmp_path):
    env = dict(os.environ, TENDONHAND_CACHE=str(tmp_path / "cache"), MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-m", "experiments.firmware_cost", "--quick", "--out", str(tmp_path)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "firmware_cost" / "summary.json").read_text())
    assert (tmp_path / "firmware_cost" / "report.md").exists()
    runs = {x["trace"]: x for x in s["instruction_runs"]}
    # the steady workload really is the heavy phase: all five fingers still in FREE_FLEXION
    assert runs["steady_free_flexion"]["final_states"] == [1, 1, 1, 1, 1]
    assert 500 < s["instructions_per_tick_worst_workload"] <= 5000
    assert 0 < s["target"]["ram_bytes"] <= 8 * 1024
    assert s["target"]["flash_bytes"] > s["target"]["ram_bytes"]
    assert s["checks"] == {"instructions_per_tick_within_goal": True, "ram_within_goal": True}
