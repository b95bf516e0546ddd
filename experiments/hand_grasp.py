"""The rule-based hand grasp on ``TendonHand/HandGrasp-v0`` over the object library: success (lifted 5 cm and
held 2 s, no fracture, no drop), the hand events and timing per object (paper Section V; the baseline the
learned policies are compared with), and its robustness to a misplaced grasp pose.

Each trial: a randomised unit (``randomise=True``), the object placed with the task's jitter, the grasp
layer of :class:`policies.coordinator.HandCoordinator` on the device (or the C firmware with
``--firmware``) and the host lifting when the device raises ``lift``
(:class:`experiments._controllers.RuleBasedHandGrasp`).

``--placement-error`` runs the robustness table the blind sweep-and-grasp host needs (issue 10): the grasp
pose computed from where the host *believes* the object is (:class:`MisplacedGraspTask`) while the object
stands where the task put it: off by ``dx`` along the approach (+: farther from the arm, a wider gap), by
``dy`` along the fingers (+: toward the fingertips) and with its width estimated ``dw`` too wide (the sweep's
+-10 mm from how many fingers touched; the front surface and the axis stay where they were located).

    python -m experiments.hand_grasp [--quick] [--out DIR] [--trials N] [--grasp power|tripod] [--firmware]
                                     [--placement-error]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from envs.tasks.hand_grasp import HandGraspTask

NAME = "hand_grasp"
QUICK_OBJECTS = ("cylinder_d50_rigid", "sphere_d80_soft12", "cone_d90_60_soft6")
# the representative objects of the robustness table: the narrowest and widest cylinders, the widest cone,
# the two sideways spheres
ROBUST_OBJECTS = ("cylinder_d50_rigid", "cylinder_d70_rigid", "cone_d90_60_rigid", "sphere_d65_rigid",
                  "sphere_d80_rigid")
# (dx, dy, dw) [m], one error at a time: the gap +-6 mm, along the fingers +-15 mm, the width +-10 mm
PLACEMENT_ERRORS: Tuple[Tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0), (-0.006, 0.0, 0.0), (0.006, 0.0, 0.0), (0.0, -0.015, 0.0), (0.0, 0.015, 0.0),
    (0.0, 0.0, -0.010), (0.0, 0.0, 0.010))


class MisplacedGraspTask(HandGraspTask):
    """HandGrasp whose grasp pose comes from a wrong belief about the object: the task computes the pose
    from the box returned by :meth:`_aabb`, here the believed one, while the object and the judging (lift,
    success) stay true.

    ``dx`` [m]: the believed front surface (the side facing the arm, world -x) is ``dx`` nearer the arm than
    the true one (+: the true gap is wider); ``dy`` [m]: the believed axis is ``dy`` on the wrist side of the
    true one, i.e. the object sits ``dy`` farther toward the fingertips (the fingers point world -y in both
    grasp poses); ``dw`` [m]: the believed width across and along the approach is ``dw`` larger, from the
    same front surface and axis. Sideways poses only for ``dw`` (a top grasp is placed from the height).
    """

    def __init__(self, objects: str | Sequence[str] = "blind_grasp", jitter: float = 0.005,
                 approach_gap: float = 0.008, dx: float = 0.0, dy: float = 0.0, dw: float = 0.0) -> None:
        super().__init__(objects, jitter, approach_gap)
        self.error = (float(dx), float(dy), float(dw))

    def _aabb(self) -> Tuple[np.ndarray, np.ndarray]:
        lo, hi = super()._aabb()
        dx, dy, dw = self.error
        lo, hi = lo.copy(), hi.copy()
        cy = (lo[1] + hi[1]) / 2.0 + dy
        wx, wy = hi[0] - lo[0] + dw, hi[1] - lo[1] + dw
        lo[0] -= dx
        hi[0] = lo[0] + wx
        lo[1], hi[1] = cy - wy / 2.0, cy + wy / 2.0
        return lo, hi


def trial(args) -> Dict[str, Any]:
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids in the worker)
    from experiments._controllers import RuleBasedHandGrasp, grasp_config, run_episode
    from policies.coordinator import HAND_THRESHOLDS
    obj, seed, grasp, firmware, cmc_deg, error = args
    g = grasp_config(None if cmc_deg is None else {grasp: cmc_deg})  # this grasp type's opposition target [deg]
    ctrl = RuleBasedHandGrasp(grasp=grasp, firmware=firmware, thresholds=HAND_THRESHOLDS, grasp_config=g)
    env = gym.make("TendonHand/HandGrasp-v0", objects=obj, randomise=True, device_controller=ctrl).unwrapped
    if any(error):
        # the same env (step limit, options) with the misplaced task; the task is read at reset
        env.task = MisplacedGraspTask(obj, env.task.jitter, env.task.approach_gap, *error)
    out = run_episode(env, ctrl, seed=seed)
    env.close()
    info = out["info"]
    ev = out["record"].hand_events
    first = {}
    for t, e, _ in ev:
        first.setdefault(e, t)
    return {"object": obj, "seed": seed, "error_mm": [round(v * 1e3, 3) for v in error],
            "success": bool(info["is_success"]), "fracture": bool(info["fracture"]),
            "dropped": bool(info["dropped"]), "lift": float(info["lift"]), "hand_events": [e for _, e, _ in ev],
            "ready_s": first.get("READY", -1) / 1000.0 if "READY" in first else None,
            "digit_forces": np.asarray(info["digit_forces"]).tolist()}


def _label(error_mm: Sequence[float]) -> str:
    names = ("dx", "dy", "dw")
    parts = [f"{n} {v:+.0f} mm" for n, v in zip(names, error_mm) if v]
    return ", ".join(parts) if parts else "none"


def main() -> None:
    ap = argparse.ArgumentParser(prog=f"python -m experiments.{NAME}", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="three objects, one trial each (what the tests use)")
    ap.add_argument("--out", type=Path, default=Path("out"))
    ap.add_argument("--trials", type=int, default=3, help="trials per object (and per placement error)")
    ap.add_argument("--objects", default="blind_grasp", help="library set or 'all' (full mode)")
    ap.add_argument("--grasp", default="power", choices=("power", "tripod"))
    ap.add_argument("--firmware", action="store_true", help="the C firmware in the loop (SIL)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cmc-deg", type=float, default=None,
                    help="the grasp type's thumb opposition target [deg] (default: the coordinator's)")
    ap.add_argument("--placement-error", action="store_true",
                    help="the robustness table: the representative objects under each placement error")
    a = ap.parse_args()
    from envs.object_library import default_library

    from ._common import out_dir, write_summary
    lib = default_library()
    if a.placement_error:
        objects = list(ROBUST_OBJECTS)
        errors = list(PLACEMENT_ERRORS)
    else:
        objects = list(QUICK_OBJECTS) if a.quick else (lib.names() if a.objects == "all" else lib.names(a.objects))
        errors = [(0.0, 0.0, 0.0)]
    trials = 1 if a.quick else a.trials
    jobs = [(o, s, a.grasp, a.firmware, a.cmc_deg, e) for e in errors for o in objects for s in range(trials)]
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        rows: List[Dict[str, Any]] = list(tqdm(pool.map(trial, jobs), total=len(jobs), desc=NAME))
    per: Dict[str, Dict[str, Any]] = {}
    nominal = [r for r in rows if not any(r["error_mm"])]
    for o in objects:
        rs = [r for r in nominal if r["object"] == o]
        per[o] = {"trials": len(rs), "success_rate": float(np.mean([r["success"] for r in rs])),
                  "fractures": int(sum(r["fracture"] for r in rs)), "drops": int(sum(r["dropped"] for r in rs)),
                  "mean_lift_mm": float(np.mean([r["lift"] for r in rs]) * 1e3)}
    summary: Dict[str, Any] = {
        "grasp": a.grasp, "firmware": a.firmware, "cmc_deg": a.cmc_deg, "quick": a.quick,
        "trials_per_object": trials, "success_rate": float(np.mean([r["success"] for r in nominal])),
        "per_object": per, "trials": rows}
    lines = [f"# HandGrasp-v0, rule-based {a.grasp} grasp{' (firmware SIL)' if a.firmware else ''}", "",
             f"Success rate {summary['success_rate']:.0%} over {len(nominal)} trials ({trials} per object).", "",
             "| object | success | fractures | drops | mean lift [mm] |", "|---|---|---|---|---|"]
    lines += [f"| {o} | {p['success_rate']:.0%} | {p['fractures']} | {p['drops']} | {p['mean_lift_mm']:.1f} |"
              for o, p in per.items()]
    if a.placement_error:
        table = {_label([v * 1e3 for v in e]): {o: float(np.mean([r["success"] for r in rows if r["object"] == o
                                                                  and r["error_mm"] == [round(v * 1e3, 3) for v in e]]))
                                                for o in objects} for e in errors}
        summary["robustness"] = table
        lines += ["", f"## Success under a placement error ({trials} trials per cell)", "",
                  "| error | " + " | ".join(objects) + " | all |", "|---" * (len(objects) + 2) + "|"]
        lines += [f"| {k} | " + " | ".join(f"{v[o]:.0%}" for o in objects) + f" | {np.mean(list(v.values())):.0%} |"
                  for k, v in table.items()]
    d = out_dir(a.out, NAME)
    write_summary(d, summary)
    (d / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
