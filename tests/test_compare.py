"""experiments.compare: the bootstrap intervals, the leave-one-out recognition, and ``--quick`` end to end
(every policy row in the table, identical conditions and seeds in every row, the firmware row bit-identical
to the Python one)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments._compare_recognition import leave_one_out
from experiments._compare_stats import bootstrap_ci, estimate

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------------------------------- bootstrap
def test_bootstrap_interval_of_a_normal_sample_covers_its_mean_with_the_textbook_width():
    rng = np.random.default_rng(1)
    x = rng.normal(5.0, 2.0, size=400)
    lo, hi = bootstrap_ci(x)
    assert lo < 5.0 < hi
    # the mean's 95 % interval is +-1.96 sigma / sqrt(n) = +-0.196 for sigma = 2, n = 400
    assert (hi - lo) / 2 == pytest.approx(1.96 * 2.0 / np.sqrt(400), rel=0.15)


def test_bootstrap_interval_of_a_rate_covers_the_true_rate_about_95_percent_of_the_time():
    rng = np.random.default_rng(2)
    p, n, reps = 0.3, 60, 300
    covered = 0
    for r in range(reps):
        lo, hi = bootstrap_ci(rng.random(n) < p, resamples=1000, seed=r)
        covered += lo <= p <= hi
    # the percentile interval is a little narrow at n = 60 (its known under-coverage); 95 % +- 3 binomial sd
    assert 0.90 <= covered / reps <= 0.99


def test_bootstrap_degenerate_samples_and_reproducibility():
    assert bootstrap_ci([1.0] * 20) == (1.0, 1.0)  # all successes
    assert bootstrap_ci([0.0] * 7) == (0.0, 0.0)  # no fracture
    assert bootstrap_ci([]) is None
    x = np.arange(10.0)
    assert bootstrap_ci(x, seed=3) == bootstrap_ci(x, seed=3)
    e = estimate([None, 2.0, 4.0, None])  # time to success: only the successful trials count
    assert e["n"] == 2 and e["mean"] == 3.0 and 2.0 <= e["ci"][0] <= e["ci"][1] <= 4.0
    assert estimate([None, None]) == {"mean": None, "ci": None, "n": 0}
    with pytest.raises(ValueError):
        bootstrap_ci([1.0, float("nan")])


def test_leave_one_out_recognises_separated_objects_and_counts_a_missing_feature_as_a_failure():
    rng = np.random.default_rng(0)
    rows = []
    # two geometries (angles 20 deg vs 60 deg), two stiffnesses in each (k_rel 1 vs 5 N/mm), 3 grasps each
    for geo, a in (("cyl", 20.0), ("sph", 60.0)):
        for mat, k in (("rigid", 5.0), ("soft3", 1.0)):
            for _ in range(3):
                f = np.r_[a + rng.normal(0, 0.5, 9), k + rng.normal(0, 0.05)]
                rows.append({"features": f.tolist(), "category": geo, "material": mat})
    rows.append({"features": None, "category": "cyl", "material": "rigid"})
    loo = leave_one_out(rows)
    assert loo["object"] == [True] * 12 + [False]
    assert loo["geometry"] == [True] * 12 + [False]
    assert leave_one_out(rows[:3] + [rows[-1]]) is None  # 3 grasps with a feature: nothing to fit on 2


# ------------------------------------------------------------------------------------------ end to end
@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    root = tmp_path_factory.mktemp("compare")
    env = dict(os.environ, TENDONHAND_CACHE=str(root / "profile_cache"), MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-m", "experiments.compare", "--quick", "--workers", "1",
                           "--out", str(root)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    d = root / "compare"
    return json.loads((d / "summary.json").read_text()), (d / "report.md").read_text(), d


def test_quick_compare_tables_every_policy_row_of_every_env(quick):
    s, report, d = quick
    from experiments.compare import EXPECTED_LEARNED, RULE_ROWS
    assert set(s["envs"]) == {"finger", "hand", "blind"}
    for env, es in s["envs"].items():
        names = list(es["rows"])
        assert names[:2] == list(RULE_ROWS.values()) and names[-1] == "random"
        assert EXPECTED_LEARNED[env] in names  # shipped and run, or listed as not shipped
        for name, row in es["rows"].items():
            assert f"| {name} | " in report
            if row["status"] == "ok":
                assert row["n"] == 2 and row["metrics"]["success"]["n"] == 2
                # a rate and its interval lie in [0, 1]
                m = row["metrics"]["fracture"]
                assert 0.0 <= m["ci"][0] <= m["mean"] <= m["ci"][1] <= 1.0
        assert (d / f"bars_{env}.png").stat().st_size > 0
    assert s["bootstrap"] == {"method": "percentile", "resamples": 2000, "level": 0.95, "seed": 0}
    assert "Learned estimator vs rule-based" in report


def test_quick_compare_runs_identical_conditions_and_seeds_in_every_row(quick):
    s, _, _ = quick
    for env, es in s["envs"].items():
        assert len(es["conditions"]) == 2
        ran = [row for row in es["rows"].values() if row["status"] == "ok"]
        assert len(ran) >= 3  # rule-based Python, firmware, random at least
        for row in ran:
            assert row["conditions"] == es["conditions"], (env, row.get("policy"))
            assert [t["seed"] for t in row["trials"]] == [c[1] for c in es["conditions"]]
            # the episodes are capped at the quick length (simulated seconds)
            assert all(t["episode_s"] <= s["sizes"][env]["episode_limit_s"] + 1e-9 for t in row["trials"])


def test_quick_compare_firmware_in_the_loop_is_bit_identical_to_the_python_baseline(quick):
    s, _, _ = quick
    keys = ("success", "fracture", "success_s", "peak_tension_N", "episode_s", "features", "rigid_verdict")
    for env, es in s["envs"].items():
        py, fw = es["rows"]["rule-based (Python)"], es["rows"]["rule-based (firmware SIL)"]
        assert [{k: t.get(k) for k in keys} for t in py["trials"]] == [{k: t.get(k) for k in keys}
                                                                         for t in fw["trials"]], env


def test_estimator_section_lists_every_held_out_condition_rule_based_beside_learned(tmp_path):
    from experiments._compare_report import estimator_lines
    soft = {"pip_mae_rule_based": 7.6, "pip_mae_learned": 4.2, "mcp_mae_rule_based": 3.0, "mcp_mae_learned": 2.5}
    rigid = {"pip_mae_rule_based": 2.0, "pip_mae_learned": 1.9, "mcp_mae_rule_based": 1.5, "mcp_mae_learned": 1.4}
    ev = {"families": {"stiffness": {"verdict": {"soft": soft, "rigid": rigid, "soft_pip_reduction": 1 - 4.2 / 7.6,
                                                 "rigid_not_worse": True, "meets_target": True}}},
          "folds": [{"family": "stiffness", "held_out": h, "n_test": 10,
                     "overall": {**soft, "rigid_vs_soft_accuracy_rule_based": 0.8,
                                 "rigid_vs_soft_accuracy_learned": None, "class_accuracy_learned": None}}
                    for h in ("rigid", "soft12", "soft6", "soft3")]}
    lines = estimator_lines(ev, tmp_path / "a" / "b" / "c" / "evaluation.json")
    text = "\n".join(lines)
    assert "| stiffness | 7.6 / 4.2 | 3 / 2.5 | 2 / 1.9 | 1.5 / 1.4 | 45% | True | True |" in text
    for h in ("rigid", "soft12", "soft6", "soft3"):
        assert f"| stiffness | {h} | 10 | 7.6 / 4.2 | 3 / 2.5 | 80% / n/a | n/a |" in text
    assert "not shipped" in "\n".join(estimator_lines(None, tmp_path / "a" / "b" / "c" / "evaluation.json"))
