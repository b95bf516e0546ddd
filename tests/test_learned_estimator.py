"""The learned tension-profile estimator (issue 11 item 4): sensor-only features, the float32 shipped model,
leave-one-condition-out splits, the experiment's --quick run, and the shipped evaluation against the target."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from policies import learned_estimator as le
from _quick import run_quick

torch = pytest.importorskip("torch")
torch.set_num_threads(1)


@pytest.fixture(scope="module")
def bench_record():
    """One closed-loop Table III grasp (middle finger, adaptive, soft6, unit 0): what the device saw."""
    from experiments._estimator_data import bench_record as run

    return run(("middle", "adaptive", "soft6", 0))


def test_features_depend_only_on_sensor_readings(bench_record):
    """The same readings and calibration with different hidden state (truth, object, placement, unit) give
    identical features; the rule-based inputs replayed from the readings alone equal the closed loop's; a
    change of the readings changes the features."""
    from experiments.learned_estimator import features_and_targets

    r = bench_record
    hidden = dict(r, true_q1=0.3, true_q2=1.2, stiffness="rigid", placement="distal_only", unit=77,
                  true_q1_final=0.0, true_q2_final=0.0, distal_contact_tick=5)
    xa, ya, ca = features_and_targets([r])
    xb, yb, cb = features_and_targets([hidden])
    np.testing.assert_array_equal(xa, xb)
    assert not np.allclose(ya, yb) and ca[0] != cb[0]  # the hidden state did change
    # the features from the raw stream alone (the state machine replayed on it) are the same
    replayed = le.features_from_readings(r["codes"], r["counts"], r["slope"], r["intercept"], r["mpc"], "middle")
    np.testing.assert_array_equal(replayed, xa[0])
    moved = dict(r, codes=r["codes"] + 3)  # 3 codes (~0.07 N) more everywhere: the profile moves
    assert not np.array_equal(features_and_targets([moved])[0], xa)
    assert xa.dtype == np.float32 and xa.shape == (1, le.N_FEATURES)


def test_resample_profile_reads_the_first_crossing():
    """On a noiseless linear profile T = 2 + 1000 x the excursion at each level is (T - 2) / 1000 (the
    moving mean delays by (SMOOTH-1)/2 samples: 3.5 samples of 10 um here)."""
    x = np.arange(0, 0.05, 1e-5, dtype=np.float32)
    t = (2.0 + 1000.0 * x).astype(np.float32)
    xs, frac = le.resample_profile(t, x, np.array([5.0, 20.0, 40.0], dtype=np.float32))
    delay = (le.SMOOTH - 1) / 2.0 * 1e-5
    np.testing.assert_allclose(xs, np.array([0.003, 0.018, 0.038]) + delay, atol=2e-6)
    assert frac == 1.0
    xs, frac = le.resample_profile(t[:1000], x[:1000], np.array([5.0, 20.0], dtype=np.float32))
    assert frac == 0.5 and xs[1] == x[999]  # a level not reached reads the last excursion


def test_shipped_model_loads_and_predicts_float32(bench_record):
    model = le.load()
    r = bench_record
    codes, counts, slope, intercept, mpc = r["codes"], r["counts"], r["slope"], r["intercept"], r["mpc"]
    feats = le.features_from_readings(codes, counts, slope, intercept, mpc, "middle")
    q = model.predict_angles_deg(feats)
    p = model.predict_proba(feats)
    assert q.dtype == np.float32 and p.dtype == np.float32 and q.shape == (2,) and p.shape == (len(le.CLASSES),)
    assert math.isclose(float(p.sum()), 1.0, rel_tol=1e-5)
    est = model.estimate_readings(codes, counts, slope, intercept, mpc, "middle")
    assert est.stiffness in le.CLASSES and np.isfinite([est.q1, est.q2]).all()
    for a in model.ARRAYS:
        assert getattr(model, a).dtype == np.float32
    with np.load(le.DEFAULT_DIR / "weights.npz", allow_pickle=False) as z:  # no pickle needed
        assert set(z.files) == set(model.ARRAYS)
    cost = model.cost()
    from experiments.firmware_cost import GOAL_INSTR

    # one channel's estimate per tick: its operations alone (a lower bound on its instructions, ~3 per
    # multiply-add with the loads) stay under the firmware's per-tick instruction goal; 4 bytes per weight
    assert cost["multiply_adds"] + cost["tanh"] + cost["exp"] < GOAL_INSTR
    assert cost["flash_bytes"] == 4 * cost["weights"]


def test_loco_split_never_trains_on_the_held_out_condition():
    from experiments.learned_estimator import check_fold, fold_plan

    recs = [{"stiffness": s, "placement": p, "finger": f, "unit": u}
            for s in ("rigid", "soft12", "soft6", "soft3") for p in ("adaptive", "distal_only", "hand")
            for f in ("middle", "thumb") for u in range(5)]
    folds = fold_plan(recs)
    families = {f["family"] for f in folds}
    assert families == {"stiffness", "placement", "finger", "unit"}
    for fold in folds:
        check_fold(recs, fold)
        held = set(fold["held_out"])
        assert all(recs[i][fold["key"]] not in held for i in fold["train"])
        assert all(recs[i][fold["key"]] in held for i in fold["test"])
        assert not set(fold["train"]) & set(fold["test"])
    bad = dict(folds[0], train=folds[0]["train"] + folds[0]["test"][:1])
    with pytest.raises(AssertionError):
        check_fold(recs, bad)


def test_quick_runs_end_to_end(tmp_path):
    s = run_quick("learned_estimator", tmp_path)
    ev = s["evaluation"]
    assert {f["family"] for f in ev["folds"]} >= {"stiffness", "placement", "unit"}
    for fold in ev["folds"]:
        assert fold["n_train"] > 0 and fold["n_test"] > 0
    assert (tmp_path / "learned_estimator" / "comparison.png").stat().st_size > 0
    le.load(tmp_path / "learned_estimator" / "model")  # the quick model reloads


EVALUATION = le.DEFAULT_DIR / "evaluation.json"


def _verdicts():
    return json.loads(EVALUATION.read_text())["families"]


def _family(name: str):
    fam = _verdicts()[name]
    return fam["verdict"], fam


def _check_item_4(family: str) -> None:
    """Held out ``family``'s conditions: the learned PIP error on soft objects is >= 30 % below the rule-based
    one (eqs. (10)-(11)) on the same held-out episodes, and the rigid MCP and PIP errors are no larger."""
    v, fam = _family(family)
    soft, rigid = v["soft"], v["rigid"]
    assert soft["n_pip"] > 0 and rigid["n_pip"] > 0
    assert soft["pip_mae_learned"] <= (1.0 - 0.30) * soft["pip_mae_rule_based"]
    assert rigid["pip_mae_learned"] <= rigid["pip_mae_rule_based"]
    assert rigid["mcp_mae_learned"] <= rigid["mcp_mae_rule_based"]
    assert v["meets_target"]
    if family != "stiffness":  # a held-out stiffness class cannot be named by a model that never saw it
        o = fam["overall"]
        assert o["rigid_vs_soft_accuracy_learned"] >= o["rigid_vs_soft_accuracy_rule_based"]


@pytest.mark.parametrize("family", ["unit", "finger"])
def test_shipped_evaluation_meets_item_4(family):
    """A randomised unit (bench units and hand seeds, four groups) or a finger never seen in training."""
    _check_item_4(family)


@pytest.mark.xfail(strict=True, reason=(
    "held-out stiffness: soft PIP 7.36 -> 1.79 deg (-76 %) and rigid MCP 2.54 -> 1.18, but rigid PIP 0.89 -> 1.43 "
    "deg (rule-based -> learned, evaluation.json families.stiffness): with rigid held out the correction is "
    "extrapolated from soft objects, and on the hand's rigid grasps (rule-based PIP error 0.14 deg: the PIP "
    "still on its stop) it adds ~1 deg"))
def test_shipped_evaluation_meets_item_4_on_a_held_out_stiffness():
    _check_item_4("stiffness")


@pytest.mark.xfail(strict=True, reason=(
    "held-out placement: soft PIP 7.36 -> 8.68 deg (+18 %), rigid PIP 0.89 -> 2.27 (evaluation.json "
    "families.placement): held-out adaptive equals the rule-based (12.48 | 12.48, the grasp gate: too few "
    "adaptive profiles left in training), held-out distal-only 0.00 -> 3.88 (the hand's distal grasps open "
    "the gate and their correction does not transfer to the bench), held-out hand 3.80 -> 3.99"))
def test_shipped_evaluation_meets_item_4_on_a_held_out_placement():
    _check_item_4("placement")
