"""experiments.blind_grasp --quick end to end (issue 10 item 4): trials -> store -> recognition -> summary,
report, figures, video; --resume runs only the missing trials; an interrupted run leaves no summary.

One module-scoped ``--quick`` run is shared by the checks (the file stays ~2 min on 2 cores).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import List

import cv2
import numpy as np
import pytest

from experiments import blind_grasp
from experiments._blind_trial import TrialSpec
from policies.recognition import FEATURES, load

SCENE = "blind"  # the main job's scene
QUICK_SPECS = len(blind_grasp.QUICK_OBJECTS) * (blind_grasp.QUICK_TRIALS + blind_grasp.QUICK_HELD_OUT)
FIGURES = ("confusion_geometry.png", "confusion_stiffness.png", "posture.png", "tension_traces.png",
           "sweep_paths.png")


def _argv(out: Path, *extra: str) -> List[str]:
    return ["--quick", "--scene", SCENE, "--out", str(out), *extra]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """(output folder, summary, the specs on_result saw) of one --quick run."""
    out = tmp_path_factory.mktemp("blind_quick")
    seen: List[TrialSpec] = []
    summary = blind_grasp.main(_argv(out), on_result=lambda spec, result: seen.append(spec))
    return out / blind_grasp.NAME, summary, seen


def test_quick_run_writes_a_summary_with_every_listed_field(quick):
    d, s, seen = quick
    assert len(seen) == QUICK_SPECS  # every trial ran once, none twice
    on_disk = json.loads((d / "summary.json").read_text())
    assert on_disk["config"]["objects"] == list(blind_grasp.QUICK_OBJECTS)
    assert on_disk["config"]["scene"] == SCENE and on_disk["config"]["folds"] == blind_grasp.QUICK_FOLDS
    assert on_disk["trials"] == {"train": 12, "held_out": 4, "ran_this_run": 16, "from_store": 0}
    bg = on_disk["blind_grasp"]
    for k in ("success_rate", "found_rate", "grasped_rate", "held_out_success_rate"):
        assert isinstance(bg[k]["count"], int) and isinstance(bg[k]["of"], int)
    assert bg["success_rate"]["target"] == 0.95 and isinstance(bg["success_rate"]["meets_target"], bool)
    assert isinstance(bg["fractures"], int) and isinstance(bg["drops"], int)
    for k in ("found", "grasp"):
        t = on_disk["timing_s"][k]
        assert t["n"] == bg["success_rate"]["count"]
        if t["n"]:
            assert t["min"] <= t["median"] <= t["max"]
    cv = on_disk["recognition"]["cv"]
    assert cv["geometry_accuracy"]["paper"] == 0.953 and cv["geometry_accuracy"]["target"] == 0.953
    assert cv["geometry_accuracy"]["goal"] == 0.98
    assert cv["n"] + cv["left_out"] == 12
    assert set(cv["stiffness"]) == {"cylinder_d50", "sphere_d65"}
    assert cv["stiffness"]["cylinder_d50"]["paper"] == 0.8  # the paper's ~80 % on cylinders
    assert set(on_disk["per_object"]) == set(blind_grasp.QUICK_OBJECTS)
    assert isinstance(on_disk["wall_s"], float) and on_disk["wall_s"] > 0
    assert isinstance(on_disk["no_feature_trials"], list)
    assert on_disk["recognition"]["recognition_failures"]["count"] == len(on_disk["no_feature_trials"])


def test_every_listed_file_exists_and_is_not_empty(quick):
    d, s, _ = quick
    for name in (*FIGURES, "report.md", "summary.json", blind_grasp.VIDEO_FILE, blind_grasp.RECOGNIZER_FILE):
        assert name in s["files"], name
    for name in s["files"]:
        assert (d / name).stat().st_size > 0, name
    report = (d / "report.md").read_text()
    for name in FIGURES:
        assert f"]({name})" in report  # embedded
    stored = sorted((d / "trials").glob("*.json"))
    assert len(stored) == QUICK_SPECS and all((d / "trials" / (p.stem + ".npz")).stat().st_size > 0 for p in stored)


def test_success_rate_is_successes_over_training_trials(quick):
    d, s, _ = quick
    rows = [json.loads(p.read_text())["summary"] for p in (d / "trials").glob("*.json")]
    train = [r for r in rows if r["split"] == "train"]
    assert len(train) == 12
    rate = s["blind_grasp"]["success_rate"]
    assert rate["count"] == sum(r["success"] for r in train) and rate["of"] == len(train)
    assert rate["measured"] == pytest.approx(rate["count"] / rate["of"])
    assert rate["meets_target"] == (rate["measured"] >= 0.95)
    for obj, p in s["per_object"].items():
        mine = [r for r in train if r["object"] == obj]
        assert p["success"] == sum(r["success"] for r in mine) and p["trials"] == len(mine)


def test_cv_accuracies_are_the_confusion_diagonals(quick):
    _, s, _ = quick
    cv = s["recognition"]["cv"]
    m = np.asarray(cv["geometry_confusion"])
    assert m.sum() == cv["n"]
    assert 0.0 <= cv["geometry_accuracy"]["measured"] <= 1.0
    assert cv["geometry_accuracy"]["measured"] == pytest.approx(np.trace(m) / m.sum())
    for geo, st in cv["stiffness"].items():
        ms = np.asarray(st["confusion"])
        assert ms.sum() == st["n"]
        # the second stage runs on the grasps whose geometry was recognised right: the geometry's diagonal
        assert st["n"] == m[cv["geometry_labels"].index(geo), cv["geometry_labels"].index(geo)]
        if st["n"]:
            assert 0.0 <= st["measured"] <= 1.0
            assert st["measured"] == pytest.approx(np.trace(ms) / ms.sum())


def test_held_out_check_uses_the_saved_recognizer_on_unseen_positions(quick):
    d, s, _ = quick
    ho = s["recognition"]["held_out"]
    rec = load(d / blind_grasp.RECOGNIZER_FILE)  # the saved file reloads (format, version, features)
    rows = {(r["object"], r["seed"]): r for r in
            (json.loads(p.read_text())["summary"] for p in (d / "trials").glob("*held_out*.json"))}
    assert ho["n"] == len(rows) == 4
    for p in ho["predictions"]:
        r = rows[(p["object"], p["seed"])]
        assert len(r["features"]) == len(FEATURES)
        g, st = rec.predict(np.asarray(r["features"]))
        assert (g[0], st[0]) == (p["geometry"], p["stiffness"])
        assert p["geometry_ok"] == (g[0] == r["category"])
    assert ho["geometry_accuracy"]["count"] == sum(p["geometry_ok"] for p in ho["predictions"])
    # held-out seeds draw positions training never used: none coincides with a training position
    assert ho["min_distance_to_training_m"] > 0.0
    assert all(r["seed"] >= blind_grasp.HELD_OUT_SEED for r in rows.values())


def test_video_opens_with_frames_of_the_camera_size(quick):
    d, s, _ = quick
    v = s["video"]
    cap = cv2.VideoCapture(str(d / blind_grasp.VIDEO_FILE))
    assert cap.isOpened()
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f.shape)
    cap.release()
    assert len(frames) > 10 and len(frames) == v["frames"]
    assert set(frames) == {(v["height"], v["width"], 3)}
    # the first held-out trial that succeeded with a feature (else the first held-out one) is filmed
    held = [json.loads((d / "trials" / f"{k}.json").read_text())["summary"] for k in
            (f"{SCENE}_held_out_{o}_s{blind_grasp.HELD_OUT_SEED}" for o in blind_grasp.QUICK_OBJECTS)]
    good = [r for r in held if r["success"] and r["features"] is not None] or held
    assert v["trial"] == f"{SCENE}_held_out_{good[0]['object']}_s{good[0]['seed']}"
    assert v["truth"] == {"geometry": good[0]["category"], "stiffness": good[0]["material"]}
    assert v["success"] == good[0]["success"]  # the re-run episode is the stored one (same spec, same result)


def test_resume_runs_only_the_deleted_trial(quick, tmp_path):
    d, s, _ = quick
    out = tmp_path / "resume"
    shutil.copytree(d / "trials", out / blind_grasp.NAME / "trials")
    victim = sorted((out / blind_grasp.NAME / "trials").glob("*_train_*.json"))[1]
    victim.unlink()
    ran: List[str] = []
    r = blind_grasp.main(_argv(out, "--resume", "--no-video"), on_result=lambda spec, res: ran.append(spec.key()))
    assert ran == [victim.stem]
    assert r["trials"]["ran_this_run"] == 1 and r["trials"]["from_store"] == QUICK_SPECS - 1
    # a trial is a pure function of its spec: the re-run one gives the same figures
    assert r["blind_grasp"] == s["blind_grasp"]
    assert r["recognition"]["cv"]["geometry_confusion"] == s["recognition"]["cv"]["geometry_confusion"]
    assert r["video"] is None and (out / blind_grasp.NAME / "summary.json").exists()


class _Stop(RuntimeError):
    pass


def test_interrupted_run_leaves_no_summary_and_keeps_the_finished_trial(tmp_path):
    done: List[str] = []

    def stop_after_first(spec: TrialSpec, result) -> None:
        done.append(spec.key())
        raise _Stop("interrupted after the first trial")

    with pytest.raises(_Stop):
        blind_grasp.main(_argv(tmp_path), on_result=stop_after_first)
    d = tmp_path / blind_grasp.NAME
    assert not (d / "summary.json").exists()
    assert [p.stem for p in (d / "trials").glob("*.json")] == done  # exactly the one finished trial
    assert (d / "trials" / f"{done[0]}.npz").stat().st_size > 0
