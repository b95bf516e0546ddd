"""Each experiment runs in ``--quick`` mode, writes its files, and records the paper targets it checks.

Every experiment runs once per worker, in a subprocess, into a temporary output folder (and a temporary
profile cache); the tests then read its ``summary.json``.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the bench has its own module (tests/test_bench.py), which runs its --quick once and checks its files and keys
EXPERIMENTS = ("free_flexion", "soft_model_choice", "sea_cyclic", "sea_damping", "routing_search")
PNG = {"free_flexion": "free_flexion.png", "sea_cyclic": "sea_cyclic.png", "sea_damping": "sea_damping.png"}


@pytest.fixture(scope="module")
def out_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("experiments")


@functools.lru_cache(maxsize=None)
def run_quick(name: str, root: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, TENDONHAND_CACHE=str(root / "profile_cache"), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", f"experiments.{name}", "--quick", "--out", str(root)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)


def summary(name: str, root: Path) -> dict:
    proc = run_quick(name, root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((root / name / "summary.json").read_text())


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_runs_in_quick_mode_and_writes_its_files(name, out_root):
    proc = run_quick(name, out_root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    d = out_root / name
    for f in ("summary.json", "report.md", *([PNG[name]] if name in PNG else [])):
        assert (d / f).is_file() and (d / f).stat().st_size > 0, f
    s = json.loads((d / "summary.json").read_text())
    assert s["experiment"] == name and s["quick"] is True


@pytest.mark.parametrize("check", ["closing_time_within_5pct", "late_pip_holds_pip_until_mcp_past_55deg",
                                   "early_pip_moves_both_together", "late_pip_angles_rms_within_2deg",
                                   "late_pip_tension_rms_within_0_5N"])
def test_free_flexion_meets_paper_target(check, out_root):
    s = summary("free_flexion", out_root)
    assert s["checks"][check] is True, {k: (v["closing_time_s"], v["mcp_deg_when_pip_leaves_initial_plus_3deg"])
                                         for k, v in s["conditions"].items()}


def test_free_flexion_records_closing_time_near_1_3s(out_root):
    s = summary("free_flexion", out_root)
    t = s["conditions"]["sideways/late_pip"]["closing_time_s"]
    assert abs(t - 1.3) <= 0.05 * 1.3  # issue 8: 1.3 s +- 5 %
    assert s["pip_inverse"]["order"] == 5 and s["pip_inverse"]["max_error_deg"] < 0.2


def test_soft_model_choice_picks_the_local_penalty_contact(out_root):
    """The record of the choice: PyBullet's contact stiffness misses its law (and tunnels), the lumped shell
    is exact but global and tied to the finger's plane, the penalty contact gives its law back within 5 %."""
    s = summary("soft_model_choice", out_root)
    assert s["chosen"] == "penalty_contact"
    assert s["worst_factor_off_law"]["penalty_contact"] < 1.05
    assert s["tunnelled"]["penalty_contact"] is False
    assert s["worst_factor_off_law"]["lumped_shell"] < 1.1
    worst = s["worst_factor_off_law"]["contact_stiffness"]  # None in JSON when a press tunnelled (inf)
    assert s["tunnelled"]["contact_stiffness"] or worst > 2.0


def test_sea_cyclic_quick_errors_within_paper_bounds(out_root):
    s = summary("sea_cyclic", out_root)
    assert s["cycles"] == 2000
    assert s["first_two_cycles_peak_error_N"] < 0.9
    assert s["max_mean_error_N"] < 1.0


def test_sea_damping_default_lags_at_most_1N_and_rings_inside_the_blanking(out_root):
    """Issue 8: the reading lags the cable by <= 1 N while loading at full speed, and the break-away ring-down
    never reaches R_prox after the detector's blanking; the sweep shows the trade-off both ways."""
    s = summary("sea_damping", out_root)
    assert s["default_meets_lag_target"] and s["default_no_false_contact_after_blanking"]
    rows = {r["block_damping_Ns_per_m"]: r for r in s["rows"]}
    c = s["default_block_damping"]
    assert rows[0.0]["max_overshoot_after_breakaway_N"] > rows[c]["max_overshoot_after_breakaway_N"]
    assert rows[100.0]["max_lag_while_loading_N"] > s["lag_target_N"] >= rows[c]["max_lag_while_loading_N"]


def test_routing_fidelity_summary_carries_every_finger_beside_the_paper(out_root):
    s = summary("routing_search", out_root)
    assert s["targets"]["closing_time_s"] == 1.3 and s["targets"]["breakaway_max_N"] == 2.0
    assert set(s["fingers"]) == {"index", "middle", "ring", "little"}
    for f in s["fingers"].values():
        sim = f["simulated"]
        assert abs(sim["closing_time_s"] / 1.3 - 1.0) <= 0.05
        assert sim["breakaway_quasi_static_N"] <= 2.0
        assert 2.0 <= f["quasi_static"]["ratio_contact"] <= 3.0
