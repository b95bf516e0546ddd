"""experiments.hand_grasp --quick: the rule-based grasp lifts and holds library objects on HandGrasp-v0."""

from __future__ import annotations

from pathlib import Path

from _quick import run_quick


def test_rule_based_power_grasp_lifts_and_holds_the_quick_objects(tmp_path: Path):
    s = run_quick("hand_grasp", tmp_path)
    assert set(s["per_object"]) == {"cylinder_d50_rigid", "sphere_d80_soft12", "cone_d90_60_soft6"}
    for row in s["trials"]:
        # the grasp layer's sequence, in order, then the 2 s hold: the task's success (5 cm, no drop)
        seq = [e for e in row["hand_events"] if e in ("GRASP_STARTED", "OPPOSED", "ALL_CONTACT", "READY",
                                                      "LIFT_CONFIRMED")]
        assert seq == ["GRASP_STARTED", "OPPOSED", "ALL_CONTACT", "READY", "LIFT_CONFIRMED"], row
        assert row["success"] and not row["fracture"] and not row["dropped"], row
        assert row["lift"] >= 0.045
    assert (tmp_path / "hand_grasp" / "report.md").exists()
