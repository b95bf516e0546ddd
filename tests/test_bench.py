"""``experiments.bench``'s HandGrasp section (issue 9 item 9) in ``--quick`` mode: every loop's timings,
the per-tick breakdown, the real-time factors and the layer/bare ratios are present, finite and positive
(no timing thresholds: timings are noisy, the benchmark reports them against the goals)."""

from __future__ import annotations

import math

import pytest
from _quick import run_quick

LOOPS = ("env_c", "env_python", "env_c_control_1000hz", "layer_c", "layer_python", "bare_in_situ_c", "bare_in_situ_python")
PARTS = ("ik", "object_apply", "bank_actuate", "step", "bank_sense", "task_after", "env_rest")


@pytest.fixture(scope="module")
def hand_grasp(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("bench")
    summary = run_quick("bench", out)
    assert "HandGrasp" in (out / "bench" / "report.md").read_text()
    return summary["hand_grasp"]


def _positive(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


def test_every_object_reports_every_loop_min_and_median(hand_grasp):
    assert hand_grasp["goals"] == {"real_time_factor_min": 10.0, "layer_vs_bare_max": 1.15,
                                   "bare_us_per_tick_max": 87.0}
    assert [r["object"] for r in hand_grasp["objects"]] == ["cylinder_d50_rigid", "cylinder_d50_soft12"]
    for r in hand_grasp["objects"]:
        for loop in LOOPS:
            u = r["us_per_tick"][loop]
            assert _positive(u["min"]) and _positive(u["median"]) and u["min"] <= u["median"], (loop, u)
            assert _positive(r["real_time_factor"][loop])
            # the real-time factor is 1 ms over the fastest repeat's time per tick
            assert math.isclose(r["real_time_factor"][loop], 1000.0 / u["min"], rel_tol=1e-4)


def test_breakdown_and_ratios(hand_grasp):
    for r in hand_grasp["objects"]:
        for backend in ("c", "python"):
            parts = r["breakdown_us_per_tick"][backend]
            assert set(parts) == set(PARTS)
            # env_rest (action check, observation, reward, info) is time outside the timed calls
            assert all(_positive(parts[p]["median"]) for p in PARTS), parts
            # the layer is the step plus the bank's two calls, so it is never below the bare stepping
            assert r["layer_vs_bare"][backend] > 1.0
            assert r["layer_vs_bare"][f"env_{backend}"] > 1.0
        # the compiled bank and the Python plant are the same plant (tests/test_tendon_bank.py): same end state
        assert r["plants_agree"] is True
        assert len(r["grasp_state"]["digit_forces_N"]) == 5 and len(r["grasp_state"]["q_rad"]) == 5
        tc = r["timer_us_per_call"]
        assert _positive(tc["inside"]) and tc["total"] >= tc["inside"]


SETTING_FIELDS = ("step_us_per_tick", "env_us_per_tick", "step_vs_default", "env_vs_default", "closed_force_change_N",
                  "end_force_change_N", "end_angle_change_deg", "lift_change_mm", "limit_excess_deg")


def test_engine_settings_carry_cost_and_accuracy_against_the_default(hand_grasp):
    rows = hand_grasp["engine_settings"]
    assert [r["object"] for r in rows] == ["cylinder_d50_rigid", "cylinder_d50_soft12"]
    for r in rows:
        s = r["settings"]
        assert {"default", "reorder", "processing_threshold_0", "table_box"} <= set(s)
        for name, row in s.items():
            assert all(isinstance(row[f], (int, float)) and math.isfinite(row[f]) for f in SETTING_FIELDS), (name, row)
            assert _positive(row["step_us_per_tick"]) and _positive(row["env_us_per_tick"])
            assert min(row[f] for f in SETTING_FIELDS) >= 0.0
        # the default is its own reference: no change, ratio 1
        d = s["default"]
        assert d["step_vs_default"] == 1.0 and d["closed_force_change_N"] == 0.0 and d["end_angle_change_deg"] == 0.0
