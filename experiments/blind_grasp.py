"""The main job: blind sweep-and-grasp with proprioceptive object recognition (paper Section V-D, Figs. 14-15;
issue 10 items 4 and 6).

For every object of the set, ``--trials`` training trials (seeds BASE+i) and ``--held-out`` held-out trials
(seeds :data:`HELD_OUT_SEED` + BASE + i, ``split="held_out"``: the env draws the object's position from the
seed, so held-out positions are ones training never saw) run on the backend (:mod:`experiments._backend`:
a local process pool or Ray) and land in the trial store as they finish (:mod:`experiments._trial_store`).
Then the paper's two-stage k-NN (k = 3, Euclidean; geometry from the nine estimated joint angles, eqs.
(10)-(11), stiffness within the geometry from the averaged relative stiffness, eq. (13)) is
cross-validated on the training grasps, fitted on all of them, saved, and tested on the held-out grasps
(:mod:`experiments._blind_report`). One extra trial (the first held-out spec) is re-run with the camera on
and written as an MP4 with the sweep path and the recognition result drawn in (:mod:`experiments._video`).

    python -m experiments.blind_grasp [--quick] [--out DIR] [--objects SET|NAME,...] [--trials N]
        [--held-out N] [--scene blind|placed] [--backend process|ray] [--address ADDR] [--workers K]
        [--resume] [--firmware] [--no-video] [--seed BASE] [--folds K]

Output ``DIR/blind_grasp/``: ``trials/`` (the store), ``recognizer.zip`` (the fitted recognizer,
``policies.recognition.load`` reads it), ``report.md``, the PNGs of ``_blind_report.FIGURES``,
``blind_grasp.mp4`` and, written last and atomically, ``summary.json``: an interrupted run leaves the
previous summary (or none) and every finished trial in the store; ``--resume`` runs only the missing ones.
"""

from __future__ import annotations

import argparse
import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

from ._backend import BACKENDS, run_trials
from ._blind_trial import SCENES, TrialResult, TrialSpec, run_trial
from ._trial_store import TrialStore

NAME = "blind_grasp"
HELD_OUT_SEED = 100000  # held-out seeds start here (+ BASE): disjoint from the training seeds BASE + i
QUICK_OBJECTS = ("cylinder_d50_rigid", "cylinder_d50_soft3", "sphere_d65_rigid", "sphere_d65_soft6")
TRIALS, HELD_OUT, FOLDS = 10, 2, 5  # paper: 10 grasp trials per object, 5-fold CV
QUICK_TRIALS, QUICK_HELD_OUT, QUICK_FOLDS = 3, 1, 3
VIDEO_FPS, QUICK_VIDEO_FPS = 25, 10  # frames/s of the episode video (quick: fewer frames to render)
VIDEO_FILE = "blind_grasp.mp4"
RECOGNIZER_FILE = "recognizer.zip"


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog=f"python -m experiments.{NAME}", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help=f"{len(QUICK_OBJECTS)} objects (2 geometries x 2 stiffness), {QUICK_TRIALS} training + "
                         f"{QUICK_HELD_OUT} held-out trial each, {QUICK_FOLDS}-fold CV, short video (the tests)")
    ap.add_argument("--out", type=Path, default=Path("out"), help="output root (default ./out)")
    ap.add_argument("--objects", default=None, help="a library set (default blind_grasp: 17 objects) or names, "
                                                    "comma-separated")
    ap.add_argument("--trials", type=int, default=None, help=f"training trials per object (default {TRIALS})")
    ap.add_argument("--held-out", type=int, default=None, help=f"held-out trials per object (default {HELD_OUT})")
    ap.add_argument("--scene", default="blind", choices=SCENES, help="blind: sweep, locate, grasp (default); "
                                                                     "placed: grasp from the pre-grasp pose")
    ap.add_argument("--backend", default="process", choices=BACKENDS)
    ap.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    ap.add_argument("--workers", type=int, default=2, help="trials at once (default 2)")
    ap.add_argument("--resume", action="store_true", help="run only the trials not in the store yet")
    ap.add_argument("--firmware", action="store_true", help="the C firmware in the loop (SIL)")
    ap.add_argument("--no-video", action="store_true", help="skip the episode video")
    ap.add_argument("--seed", type=int, default=0, help="base seed BASE (default 0)")
    ap.add_argument("--folds", type=int, default=None, help=f"cross-validation folds (default {FOLDS}, "
                                                            f"--quick {QUICK_FOLDS})")
    a = ap.parse_args(argv)
    for k in ("trials", "held_out", "folds"):
        v = getattr(a, k)
        if v is not None and v < (2 if k == "folds" else 1 if k == "trials" else 0):
            ap.error(f"--{k.replace('_', '-')} must be >= {2 if k == 'folds' else 1 if k == 'trials' else 0}")
    return a


def resolve_objects(value: Optional[str], quick: bool) -> List[str]:
    """The object names of ``--objects`` (a library set or comma-separated names; default: the quick four
    or the ``blind_grasp`` set). ValueError naming an unknown object."""
    from envs.object_library import SETS, default_library
    lib = default_library()
    if value is None:
        return list(QUICK_OBJECTS) if quick else lib.names("blind_grasp")
    if value in SETS:
        return lib.names(value)
    names = [n.strip() for n in value.split(",") if n.strip()]
    unknown = [n for n in names if n not in lib.names()]
    if unknown or not names:
        raise ValueError(f"unknown objects {unknown} (sets: {list(SETS)}; names: {lib.names()})")
    return names


def make_specs(objects: Sequence[str], trials: int, held_out: int, scene: str, firmware: bool,
               base: int) -> List[TrialSpec]:
    """Training specs (seed base + i) then held-out specs (seed HELD_OUT_SEED + base + i), object by object."""
    specs = [TrialSpec(o, base + i, "train", scene, firmware) for o in objects for i in range(trials)]
    specs += [TrialSpec(o, HELD_OUT_SEED + base + i, "held_out", scene, firmware)
              for o in objects for i in range(held_out)]
    return specs


def video_spec(specs: Sequence[TrialSpec], summaries: Sequence[Dict[str, Any]]) -> TrialSpec:
    """The episode to film: the first held-out trial that succeeded with a feature (the whole demonstration:
    found, grasped, lifted, recognised; its stored result says which, a trial being a pure function of its
    spec), else the first held-out spec, else the first training spec."""
    held = [(s, r) for s, r in zip(specs, summaries) if s.split == "held_out"]
    good = [s for s, r in held if r["success"] and r.get("features") is not None]
    return good[0] if good else held[0][0] if held else specs[0]


def _video(d: Path, spec: TrialSpec, fps: int, fn: Callable[[TrialSpec], TrialResult], rec) -> Dict[str, Any]:
    """Re-run ``spec`` with the camera on (in this process: the frames never cross a pipe or the store),
    recognise it and write the annotated MP4; returns the summary's ``video`` block."""
    from ._video import check_video, write_episode_video
    res = fn(replace(spec, record_video=True, video_fps=fps))
    pred = None
    if rec is not None and res.summary.get("features") is not None:
        g, s = rec.predict(np.asarray(res.summary["features"], dtype=float))
        pred = {"geometry": str(g[0]), "stiffness": str(s[0])}
    info = write_episode_video(d / VIDEO_FILE, res.summary, res.arrays, pred, fps)
    frames, w, h = check_video(d / VIDEO_FILE)
    if frames == 0 or (w, h) != (info["width"], info["height"]):
        raise RuntimeError(f"{VIDEO_FILE} reads back as {frames} frames of {w}x{h}, wrote {info}")
    return {**info, "frames_read_back": frames, "trial": spec.key(), "success": res.summary["success"],
            "truth": {"geometry": res.summary["category"], "stiffness": res.summary["material"]},
            "recognised": pred}


def main(argv: Optional[Sequence[str]] = None, *, fn: Callable[[TrialSpec], TrialResult] = run_trial,
         on_result: Optional[Callable[[TrialSpec, TrialResult], None]] = None) -> Dict[str, Any]:
    """Run the experiment (``argv`` as on the command line). ``fn`` runs one trial (a module-level function:
    it is pickled to the workers) and ``on_result(spec, result)`` is called after each trial is stored (both
    hooks for the tests). Returns the summary written to ``summary.json``."""
    from . import _blind_report as report
    from ._common import out_dir, write_summary
    t0 = time.perf_counter()
    a = parse_args(argv)
    objects = resolve_objects(a.objects, a.quick)
    trials = a.trials or (QUICK_TRIALS if a.quick else TRIALS)
    held = a.held_out if a.held_out is not None else (QUICK_HELD_OUT if a.quick else HELD_OUT)
    folds = a.folds or (QUICK_FOLDS if a.quick else FOLDS)
    fps = QUICK_VIDEO_FPS if a.quick else VIDEO_FPS
    specs = make_specs(objects, trials, held, a.scene, a.firmware, a.seed)
    d = out_dir(a.out, NAME)
    store_dir = d / "trials"
    if store_dir.exists() and not a.resume:
        print(f"{NAME}: clearing the previous trial store {store_dir} (use --resume to continue from it)")
        shutil.rmtree(store_dir)
    store = TrialStore(store_dir)
    todo = store.pending(specs)
    if a.resume:
        print(f"{NAME}: {len(specs) - len(todo)} of {len(specs)} trials already in {store_dir}; running {len(todo)}")

    def stored(spec: TrialSpec, result: TrialResult) -> None:
        store.save(result)  # at once: an interrupted run keeps every finished trial
        if on_result is not None:
            on_result(spec, result)

    run_trials(todo, backend=a.backend, workers=a.workers, address=a.address, desc=NAME, on_result=stored, fn=fn)
    results = [store.load(s) for s in specs]  # one path for fresh and resumed runs: what is on disk
    train = [r.summary for r, s in zip(results, specs) if s.split == "train"]
    held_rows = [r.summary for r, s in zip(results, specs) if s.split == "held_out"]
    recog, rec = report.recognition(train, held_rows, folds, seed=a.seed)
    if rec is not None:
        rec.save(d / RECOGNIZER_FILE)
    config = {"quick": a.quick, "objects": objects, "trials": trials, "held_out": held, "scene": a.scene,
              "backend": a.backend, "address": a.address, "workers": a.workers, "firmware": a.firmware,
              "seed": a.seed, "held_out_seeds_from": HELD_OUT_SEED + a.seed, "folds": folds, "resume": a.resume,
              "video": not a.no_video, "video_fps": fps}
    video = None
    if not a.no_video:
        video = _video(d, video_spec(specs, [r.summary for r in results]), fps, fn, rec)
    report.write_figures(d, {"recognition": recog}, [(r.summary, r.arrays) for r in results])
    summary = report.summarize(train, held_rows, recog, config, time.perf_counter() - t0, len(todo))
    summary["quick"] = a.quick
    summary["video"] = video
    summary["recognizer_file"] = RECOGNIZER_FILE if rec is not None else None
    report.write_report(d, summary)
    summary["files"] = sorted(p.name for p in d.iterdir() if p.is_file() and p.name != "summary.json") + \
        ["summary.json"]
    summary["wall_s"] = time.perf_counter() - t0
    write_summary(d, summary)  # last, atomically: its presence means the run completed
    _print(summary)
    return summary


def _print(s: Dict[str, Any]) -> None:
    bg, cv = s["blind_grasp"], s["recognition"]["cv"]
    print(f"{NAME}: success {bg['success_rate']['count']}/{bg['success_rate']['of']}, found "
          f"{bg['found_rate']['count']}, fractures {bg['fractures']}, wall {s['wall_s']:.0f} s")
    if "geometry_accuracy" in cv:
        st = ", ".join(f"{g} {v['measured'] if v['measured'] is None else round(v['measured'], 3)}"
                       for g, v in cv["stiffness"].items())
        print(f"{NAME}: geometry accuracy {cv['geometry_accuracy']['measured']:.3f} ({cv['folds']}-fold CV); "
              f"stiffness {st}")


if __name__ == "__main__":
    main()
