"""``experiments.bench`` in ``--quick`` mode (issue 12 item 7; issue 9 item 9 for HandGrasp's breakdown): every
summary key is present with sane values: rates > 0 and min <= median, real-time factor = steps/s / 1000, the
tendon layer's ratio to bare stepping >= 1 (the layer's time is added to the step's), both worker counts of the
vector env measured (no timing thresholds: timings are noisy, the benchmark reports them against the goals); the firmware's
instructions per tick within :mod:`experiments.firmware_cost`'s range; the soft contact's hot-path rewrite
bit-identical to the legacy code on the same episodes."""

from __future__ import annotations

import math

import pytest
from _quick import run_quick

LOOPS = ("env_c", "env_python", "env_c_control_1000hz", "layer_c", "layer_python", "bare_in_situ_c", "bare_in_situ_python")
PARTS = ("ik", "object_apply", "bank_actuate", "step", "bank_sense", "task_after", "env_rest")
SCENES = ("FingerBench", "FingerGrasp", "HandGrasp", "BlindGrasp")


@pytest.fixture(scope="module")
def summary(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("bench")
    s = run_quick("bench", out)
    report = (out / "bench" / "report.md").read_text()
    assert s["experiment"] == "bench" and s["quick"] is True
    for title in ("HandGrasp", "Physics, tendon layer", "Hot path", "Profile solve", "Firmware", "SubprocVecEnv"):
        assert title in report, title
    return s


@pytest.fixture(scope="module")
def hand_grasp(summary) -> dict:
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


def _rate(r) -> bool:
    return _positive(r["min"]) and _positive(r["median"]) and r["min"] <= r["median"]


def test_every_scene_reports_physics_layer_and_env_rates(summary):
    assert list(summary["envs"]) == list(SCENES)
    for name, r in summary["envs"].items():
        for key in ("physics_steps_per_s", "real_time_factor", "env_steps_per_s", "bare_steps_per_s",
                    "layer_vs_bare", "env_vs_bare"):
            assert _rate(r[key]), (name, key, r[key])
        # one tick is 1 ms of simulated time: the real-time factor is steps/s over 1000
        assert math.isclose(r["real_time_factor"]["median"], r["physics_steps_per_s"]["median"] / 1000.0, rel_tol=1e-5)
        # env steps at the default control rate: FingerBench steps once per tick, the others every 20 ticks
        assert r["control_hz"] == (1000 if name == "FingerBench" else 50)
        assert math.isclose(r["env_steps_per_s"]["median"] * r["ticks_per_step"], r["physics_steps_per_s"]["median"],
                            rel_tol=0.05)
        # the layer's time adds to the step's in the same ticks; the whole env step costs more than its physics
        assert r["layer_vs_bare"]["min"] > 1.0 and r["env_vs_bare"]["min"] > 1.0
        # timers on the real code path do not change the trajectory
        assert r["same_trajectory_in_both_loops"] is True
        assert r["ticks"] >= summary["sizes"]["scene_ticks"]


def test_checks_and_goals_are_reported(summary):
    assert summary["goals"]["FingerBench"] == {"real_time_factor_min": 20.0, "layer_vs_bare_max": 2.5}
    assert set(summary["checks"]) == {"fingerbench_real_time_20x", "fingerbench_layer_2_5x", "handgrasp_real_time_10x",
                                      "handgrasp_layer_1_15x", "handgrasp_bare_87us", "profile_solve_2s",
                                      "firmware_5000_instructions"}
    assert all(isinstance(v, bool) for v in summary["checks"].values())
    m = summary["machine"]
    assert len(m["load_at_start"]["load_average"]) == 3 and len(m["load_at_end"]["load_average"]) == 3


def test_soft_contact_rewrite_is_bit_identical_to_the_legacy_code(summary):
    rows = {c["scene"]: c for c in summary["hot_path"]["soft_contact_before_after"]}
    assert set(rows) == {"FingerGrasp", "HandGrasp"}
    for c in rows.values():
        assert c["soft_object"] is True  # both scenes press a soft12 cylinder: the soft contact ran
        assert c["bit_identical"] is True, c
        # the compared runs pressed the object (the soft contact's forces were in play) for the same ticks
        assert c["contact_ticks"]["current"] == c["contact_ticks"]["legacy"] > 0, c["contact_ticks"]
        assert _rate(c["legacy_over_current"]) and _rate(c["us_per_tick"]["current"]) and _rate(c["us_per_tick"]["legacy"])
    for p in summary["hot_path"]["profiles"]:
        assert p["profiler"].split()[0] in ("py-spy", "pyinstrument") and p["top_self_percent"]
        assert p.get("step_samples", 1) > 0 and p.get("step_s", 1.0) > 0.0
        # inclusive shares of one env.step: each within (0, 100] %, the leaves' shares summing to at most 100 %
        assert all(0.0 < v <= 100.0 + 1e-9 for v in p["parts_percent"].values())
        assert sum(v for _, v in p["top_self_percent"]) <= 100.0 + 1e-6
        assert p["parts_percent"]["step_simulation"] > 0.0
    assert [p["scene"] for p in summary["hot_path"]["profiles"]] == ["FingerGrasp"]
    assert _positive(summary["hot_path"]["arm_joint_read_us"])


def test_profile_solve(summary):
    r = summary["profile_solve"]
    assert _rate(r["finger_profile_s"]) and _rate(r["thumb_profile_s"]) and _rate(r["pip_inverse_fit_s"])
    assert _rate(r["finger_profile_wall_s"])  # CPU time is the figure; wall time (>= it, one thread) beside it
    assert _rate(r["pip_inverse_call_us"])
    # the excursion grid is 0.05 mm (policies.finger_model): 4 mm in quick mode is 81 SLSQP steps
    assert r["finger_profile_rows"] == round(r["finger_x_max_mm"] / 0.05) + 1
    assert r["target_s"] == 2.0 and isinstance(r["within_target"], bool)


def test_firmware_instructions_per_tick_by_phase(summary):
    fw = summary["firmware"]
    phases = ("FREE_FLEXION", "LOADING", "HOLD")
    for label in ("one_finger", "five_fingers"):
        for ph in phases:
            row = fw[label][ph]
            # the C core's own states at both ends of the window: every channel in the phase measured
            assert row["all_channels_in_phase"] is True, (label, ph, row)
    for ph in phases:
        one, five = fw["one_finger"][ph]["instructions_per_tick"], fw["five_fingers"][ph]["instructions_per_tick"]
        # the hand runs five channels plus the coordinator and the CMC loop: more than one channel, and within
        # experiments.firmware_cost's range for the whole hand (tests/test_firmware_cost.py: 500 < x <= 5000)
        assert 0 < one < five <= 5000, (ph, one, five)
    # free flexion computes the 50-sample RMSE against the reference every tick (paper Section III-C): the
    # heaviest of the three phases for one channel and for the hand
    for label in ("one_finger", "five_fingers"):
        r = fw[label]
        assert r["FREE_FLEXION"]["instructions_per_tick"] > max(r["LOADING"]["instructions_per_tick"],
                                                                r["HOLD"]["instructions_per_tick"])
    assert 500 < fw["five_fingers"]["whole_trace"]["instructions_per_tick"] <= 5000


def test_subproc_vec_env_scaling(summary):
    rows = summary["vec_env"]
    assert [r["env_id"] for r in rows] == ["envs:TendonHand/FingerGrasp-v0"]
    for r in rows:
        assert r["start_method"] == "spawn"
        assert _rate(r["one_worker"]["env_steps_per_s"]) and _rate(r["two_workers"]["env_steps_per_s"])
        assert r["one_worker"]["n_envs"] == 1 and r["two_workers"]["n_envs"] == 2
        assert _positive(r["speedup_2_over_1"])
        assert len(r["load_before"]["load_average"]) == 3
