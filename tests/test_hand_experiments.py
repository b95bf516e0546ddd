"""The hand-level experiments ``safe_grasp`` (Fig. 12) and ``posture`` (Fig. 11) in ``--quick`` mode.

Each runs once, in a subprocess, into a temporary output folder; the tests read its ``summary.json`` and
check what the physics and the spec give: the rigidity evaluation halts on a soft object before the force
that would damage it while the naive 40 N squeeze loads the same object (same seed, same world) harder;
the estimated posture lies within the hand's joint ranges and its error is what the estimates and the
true angles give.
"""

from __future__ import annotations

import functools
from pathlib import Path

import _quick
import numpy as np
import pytest

from experiments.posture import JOINTS, joint_ranges
from experiments.safe_grasp import CONTROLLERS, QUICK_OBJECTS, SOFT_SAFE_OBJECT
from policies.state_machine import Thresholds



@pytest.fixture(scope="module")
def out_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("hand_experiments")


@functools.lru_cache(maxsize=None)
def run_quick(name: str, root: Path) -> dict:
    return _quick.run_quick(name, root)


# ---------------------------------------------------------------------- safe_grasp
def _trial(s: dict, name: str, controller: str) -> dict:
    rows = [r for r in s["trials"] if r["object"] == name and r["controller"] == controller]
    assert len(rows) == 1
    return rows[0]


def test_safe_grasp_quick_writes_its_files_and_fields(out_root):
    s = run_quick("safe_grasp", out_root)
    d = out_root / "safe_grasp"
    for f in ("summary.json", "report.md", "safe_grasp.png"):
        assert (d / f).is_file() and (d / f).stat().st_size > 0, f
    assert s["experiment"] == "safe_grasp" and s["quick"] is True
    assert s["objects"] == list(QUICK_OBJECTS)
    assert s["paper"]["fractures"] == 0 and s["paper"]["objects_lifted"] == 6
    for name in QUICK_OBJECTS:
        for c in CONTROLLERS:
            st = s["per_object"][name][c]
            assert st["trials"] == 1
            assert 0.0 <= st["fracture_rate"] <= 1.0 and 0.0 <= st["lift_success_rate"] <= 1.0
    for key in ("rigidity_no_fracture", "rigidity_lift_at_least_95pct", "naive_fractures_most_objects"):
        assert isinstance(s["checks"][key], bool)


def test_the_two_controllers_are_the_same_run_until_the_rigidity_evaluation_halts(out_root):
    """Same seed, same world, hand and noise, thresholds equal but for halt_on_soft: a trial in which no
    finger read the object soft is the same run under both controllers (same peak force, same outcome);
    once a finger halts on a soft object the naive controller can only load it further."""
    s = run_quick("safe_grasp", out_root)
    for name in QUICK_OBJECTS:
        rig, naive = _trial(s, name, "rigidity"), _trial(s, name, "naive")
        assert rig["seed"] == naive["seed"]
        if any(v == "soft" for v in rig["rigidity_reading"].values()):
            assert naive["peak_contact_force_N"] >= rig["peak_contact_force_N"], (name, naive, rig)
        else:
            assert naive["peak_contact_force_N"] == rig["peak_contact_force_N"], (name, naive, rig)
            assert naive["outcome"] == rig["outcome"] and naive["hand_events"] == rig["hand_events"]


GRASP_FAILS = ("measured with the descending, pre-opposed power grasp (issue 9): the top-grasped tofu (tripod) "
               "fractures under both controllers alike (peak 4.10 N against its 3.0 N threshold, the same trial): "
               "the thumb and the index/middle pads meet the table and the block before any finger reads it soft, "
               "so the naive controller cannot load it harder; the sideways ketchup bottle reads soft on 4 of 5 "
               "channels and is lifted intact (13.7 N) while the naive 40 N squeeze fractures it (16.4 N)")


@pytest.mark.xfail(strict=True, reason=GRASP_FAILS)
def test_naive_squeeze_loads_harder_than_rigidity_evaluation_on_the_same_object_and_seed(out_root):
    """A finger that reads the object soft halts within rigid_eval_tension (20 N) of tendon tension above
    its distal contact, short of the 40 N target the naive controller drives it to."""
    s = run_quick("safe_grasp", out_root)
    th = Thresholds()
    for name in QUICK_OBJECTS:
        rig, naive = _trial(s, name, "rigidity"), _trial(s, name, "naive")
        soft = [ch for ch, v in rig["rigidity_reading"].items() if v == "soft"]
        assert soft, (name, rig["rigidity_reading"], rig["hand_events"])
        assert naive["peak_contact_force_N"] > rig["peak_contact_force_N"], (name, naive, rig)
        for ch in soft:
            i = list(rig["rigidity_reading"]).index(ch)
            assert rig["peak_tension_N"][i] < th.target_tension, (name, ch, rig["peak_tension_N"])


def test_rigidity_evaluation_does_not_fracture_a_soft_object_whose_threshold_is_above_the_halting_force(out_root):
    s = run_quick("safe_grasp", out_root)
    rig = _trial(s, SOFT_SAFE_OBJECT, "rigidity")
    assert any(v == "soft" for v in rig["rigidity_reading"].values()), rig["rigidity_reading"]
    assert rig["fracture"] is False
    assert rig["damage_ratio"] < 1.0


# ---------------------------------------------------------------------- posture
def test_posture_quick_writes_its_files_and_fields(out_root):
    s = run_quick("posture", out_root)
    d = out_root / "posture"
    assert s["experiment"] == "posture" and s["quick"] is True
    for f in ("summary.json", "report.md", *[f"posture_{n}.png" for n in s["objects"]]):
        assert (d / f).is_file() and (d / f).stat().st_size > 0, f
    assert s["joints"] == list(JOINTS) and len(JOINTS) == 9
    for n in s["objects"]:
        p = s["per_object"][n]
        assert p["paper_mean_per_joint_error_deg"] in (3.0, 2.1)
        assert p["grasps_formed"] == p["trials"] >= 1


def test_posture_estimates_are_finite_within_the_joint_ranges_and_the_error_is_theirs(out_root):
    s = run_quick("posture", out_root)
    lo, hi = np.degrees(joint_ranges()).T
    # deg: the tables' float32 sampling at the range ends (only the estimates: the true joints are held by
    # PyBullet's limit rows, which a stalled tendon pushes a few degrees past)
    tol = 0.5
    for r in s["trials"]:
        est, true, err = (np.array(r[k], dtype=float) for k in ("estimated_deg", "true_deg", "abs_error_deg"))
        assert est.shape == true.shape == err.shape == (9,)
        assert np.all(np.isfinite(est)) and np.all(np.isfinite(err)), r
        assert np.all(est >= lo - tol) and np.all(est <= hi + tol), (est, lo, hi)
        np.testing.assert_allclose(err, np.abs(est - true), atol=1e-4)
        assert r["mean_error_deg"] == pytest.approx(float(err.mean()), abs=1e-4)


@pytest.mark.xfail(strict=True, reason="measured with the descending, pre-opposed power grasp: plastic pear, quick "
                   "(seed 0), mean per-joint error 5.4 deg against the paper's 2.1 (worst joint 18.4 deg: the "
                   "thumb IP, loaded by the worm; the full run gives 5.2 deg over 10 trials)")
def test_posture_error_is_no_worse_than_the_paper(out_root):
    s = run_quick("posture", out_root)
    for n in s["objects"]:
        p = s["per_object"][n]
        assert p["mean_per_joint_error_deg"] <= p["paper_mean_per_joint_error_deg"], p
