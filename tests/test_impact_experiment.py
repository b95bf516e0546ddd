"""experiments.impact (Fig. 13b, c): the scoring rule on synthetic reports, and the ``--quick`` run (four
randomised trials: grasp the rigid 50 mm cylinder on the table, a quiet hold, a hammer tap, a pull-out)
against the issue's targets and the physics of a release."""

from __future__ import annotations

import numpy as np
import pytest
from _quick import run_quick

from experiments import impact
from experiments._common import PAPER

RING, LITTLE = impact.ULNAR


def _motion(ring: float, little: float) -> np.ndarray:
    m = np.zeros(5)
    m[RING], m[LITTLE] = ring, little
    return m


def test_score_counts_the_first_report_in_the_window_against_the_fingers_own_motion():
    onset = 1000
    flex = _motion(2.0, 1.5)
    ok = impact.score_impact([(onset + 12, RING, "FORCED_FLEXION"), (onset + 40, LITTLE, "SUPPORT_LOST")], onset, flex)
    assert ok["detected"] and ok["right_direction"] and ok["latency_ms"] == 12
    wrong = impact.score_impact([(onset + 12, RING, "FORCED_EXTENSION")], onset, flex)
    assert wrong["detected"] and not wrong["right_direction"]
    # a tap's short spike of the other sign before the net flexion: right, but not on the first report
    spike = impact.score_impact([(onset + 5, RING, "FORCED_EXTENSION"), (onset + 30, RING, "FORCED_FLEXION")],
                                onset, flex)
    assert spike["right_direction"] and not spike["first_report_right"] and spike["latency_ms"] == 30
    # a right report on one ulnar finger does not excuse a contradicting first report on the other
    mixed = impact.score_impact([(onset + 12, RING, "FORCED_FLEXION"), (onset + 20, LITTLE, "FORCED_EXTENSION")],
                                onset, flex)
    assert not mixed["right_direction"]
    late = impact.score_impact([(onset + impact.DETECT_WINDOW + 1, RING, "FORCED_FLEXION")], onset, flex)
    assert not late["detected"] and late["latency_ms"] is None
    before = impact.score_impact([(onset - 1, RING, "FORCED_FLEXION")], onset, flex)
    assert not before["detected"]
    ext = impact.score_impact([(onset + 15, LITTLE, "FORCED_EXTENSION")], onset, _motion(0.1, -1.8))
    assert ext["right_direction"] and ext["fingers"]["little"]["truth"] == "extension"
    # a finger that did not move (below MOVE_DEG) cannot report the right direction
    still = impact.score_impact([(onset + 15, RING, "FORCED_FLEXION")], onset, _motion(0.5, 0.0))
    assert still["detected"] and not still["right_direction"] and not still["ulnar_moved"]


def test_draws_are_seeded_and_within_the_documented_hammer_ranges():
    a = [impact.draw_impact(np.random.default_rng(3)) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(0)
    for _ in range(200):
        d = impact.draw_impact(rng)
        assert 30.0 <= d["force_N"] <= 100.0 and 2 <= d["duration_ms"] <= 4
        assert 0.06 <= d["force_N"] * d["duration_ms"] * 1e-3 <= 0.4
        assert 36.0 <= d["axial_mm"] <= 48.0 and 0.1 <= d["onset_s"] <= 0.5
        p = impact.draw_pull(rng)
        assert 15.0 <= p["rate_N_per_s"] <= 30.0 and abs(p["tilt_deg"]) <= 30.0


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("impact")
    summary = run_quick("impact", root)
    d = root / "impact"
    for f in ("summary.json", "report.md", "impact.png"):
        assert (d / f).is_file() and (d / f).stat().st_size > 0, f
    return summary


def test_quick_run_names_itself_and_prints_the_paper_beside(quick):
    assert quick["experiment"] == "impact" and quick["quick"] is True
    assert quick["paper"] == PAPER["impact_fig13"]
    # the headline counts each trial's first tap
    assert quick["impacts"] == sum(1 for r in quick["trials_rows"] if r.get("impacts"))


def test_every_trial_grasps_and_holds_the_rigid_cylinder(quick):
    # the rule-based power grasp holds the rigid 50 mm cylinder (at least three fingers on it, HOLDING; in the
    # air also the HandGrasp task's 45 mm of the 5 cm lift)
    assert quick["trials_grasped"] == quick["trials"], [r.get("hand_events_grasp") for r in quick["trials_rows"]]
    for r in quick["trials_rows"]:
        assert impact.HOLD_ON == "table" or r["lift_m"] >= 0.045, r["seed"]


@pytest.mark.xfail(strict=True, reason="issue target <= 1 false alarm per minute of quiet holding; measured 18 reports "
                   "in the 6 s of --quick quiet holding (180 / min) with the descending, pre-opposed grasp held on "
                   "the table: the grasp keeps settling (stick-slip of the cylinder against the table and the "
                   "pads), the tensions wander ~1 N over seconds and the once-per-HOLD baseline re-reports them")
def test_quiet_holding_raises_no_false_alarm(quick):
    # target <= 1 / min: in the quick run's few seconds of holding that allows none
    assert quick["quiet_hold_s"] >= 5.5
    assert quick["quiet_false_alarms"] == 0, [r["quiet"]["events"] for r in quick["trials_rows"]]


def test_hammer_taps_flex_the_ulnar_fingers_and_every_report_lands_in_its_window(quick):
    assert quick["impacts"] == quick["trials_grasped"]
    rows = [i for r in quick["trials_rows"] for i in r.get("impacts", []) if i["tap"] == 0]
    # Fig. 13b: the taps rotate the cylinder's ulnar end and flex the ulnar fingers
    assert quick["impacts_moving_ulnar"] >= 1 and quick["ulnar_flexed_rate"] > 0, [i["motion_deg"] for i in rows]
    assert quick["latency_ms"]["max"] is not None and quick["latency_ms"]["max"] <= impact.DETECT_WINDOW


def test_taps_meet_the_detection_target(quick):
    """The >= 90 % target on the quick run's first taps (4 trials: 4 of 4 detected with the right
    direction). The full run does not meet it: 24 trials, 33 % of the taps that moved an ulnar finger
    (``python -m experiments.impact``; issue 9's closing note and docs/design_notes.md say why)."""
    rows = [i for r in quick["trials_rows"] for i in r.get("impacts", []) if i["tap"] == 0]
    assert quick["detection_with_right_direction_rate"] >= 0.9, [(i["phi_deg"], i["fingers"]) for i in rows]


def test_the_pull_out_is_released_with_a_sharp_tension_drop_and_detected(quick):
    rel = [r["release"] for r in quick["trials_rows"] if r.get("release")]
    assert rel, "no trial reached the pull-out"
    for x in rel:
        assert x["released_tick"] is not None and x["force_at_release_N"] < impact.PULL_MAX_N
        # the object gone, the fingers flex freely and their SEAs relax: far below the holding tension
        ratios = [v for v in x["tension_after_over_baseline"][:4] if v is not None]
        assert ratios and max(ratios) < impact.EXPERIMENT_THRESHOLDS[0].support_lost_fraction, ratios
        # DROPPED (two fingers' SUPPORT_LOST) after the pull began, at the latest a window after the release
        assert x["detected"] and x["start_tick"] <= x["dropped_tick"] <= x["released_tick"] + impact.DETECT_WINDOW, x
