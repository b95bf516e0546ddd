"""The rule-based hand grasp on ``TendonHand/HandGrasp-v0`` over the object library: success (lifted 5 cm and
held 2 s, no fracture, no drop), the hand events and timing per object (paper Section V; the baseline the
learned policies are compared with).

Each trial: a randomised unit (``randomise=True``), the object placed with the task's jitter, the grasp
layer of :class:`policies.coordinator.HandCoordinator` on the device (or the C firmware with
``--firmware``) and the host lifting when the device raises ``lift``
(:class:`experiments._controllers.RuleBasedHandGrasp`).

    python -m experiments.hand_grasp [--quick] [--out DIR] [--trials N] [--grasp power|tripod] [--firmware]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, List

import numpy as np
from tqdm import tqdm

NAME = "hand_grasp"
QUICK_OBJECTS = ("cylinder_d50_rigid", "sphere_d80_soft12", "cone_d90_60_soft6")


def trial(args) -> Dict[str, Any]:
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids in the worker)
    from experiments._controllers import RuleBasedHandGrasp, run_episode
    from policies.coordinator import HAND_THRESHOLDS
    from experiments._controllers import grasp_config
    obj, seed, grasp, firmware, cmc_deg = args
    g = grasp_config(None if cmc_deg is None else {grasp: cmc_deg})  # this grasp type's opposition target [deg]
    ctrl = RuleBasedHandGrasp(grasp=grasp, firmware=firmware, thresholds=HAND_THRESHOLDS, grasp_config=g)
    env = gym.make("TendonHand/HandGrasp-v0", objects=obj, randomise=True, device_controller=ctrl).unwrapped
    out = run_episode(env, ctrl, seed=seed)
    env.close()
    info = out["info"]
    ev = out["record"].hand_events
    first = {}
    for t, e, _ in ev:
        first.setdefault(e, t)
    return {"object": obj, "seed": seed, "success": bool(info["is_success"]), "fracture": bool(info["fracture"]),
            "dropped": bool(info["dropped"]), "lift": float(info["lift"]), "hand_events": [e for _, e, _ in ev],
            "ready_s": first.get("READY", -1) / 1000.0 if "READY" in first else None,
            "digit_forces": np.asarray(info["digit_forces"]).tolist()}


def main() -> None:
    ap = argparse.ArgumentParser(prog=f"python -m experiments.{NAME}", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="three objects, one trial each (what the tests use)")
    ap.add_argument("--out", type=Path, default=Path("out"))
    ap.add_argument("--trials", type=int, default=3, help="trials per object (full mode)")
    ap.add_argument("--objects", default="blind_grasp", help="library set or 'all' (full mode)")
    ap.add_argument("--grasp", default="power", choices=("power", "tripod"))
    ap.add_argument("--firmware", action="store_true", help="the C firmware in the loop (SIL)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cmc-deg", type=float, default=None,
                    help="the grasp type's thumb opposition target [deg] (default: the coordinator's)")
    a = ap.parse_args()
    from envs.object_library import default_library

    from ._common import out_dir, write_summary
    lib = default_library()
    objects = list(QUICK_OBJECTS) if a.quick else (lib.names() if a.objects == "all" else lib.names(a.objects))
    trials = 1 if a.quick else a.trials
    jobs = [(o, s, a.grasp, a.firmware, a.cmc_deg) for o in objects for s in range(trials)]
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        rows: List[Dict[str, Any]] = list(tqdm(pool.map(trial, jobs), total=len(jobs), desc=NAME))
    per: Dict[str, Dict[str, Any]] = {}
    for o in objects:
        rs = [r for r in rows if r["object"] == o]
        per[o] = {"trials": len(rs), "success_rate": float(np.mean([r["success"] for r in rs])),
                  "fractures": int(sum(r["fracture"] for r in rs)), "drops": int(sum(r["dropped"] for r in rs)),
                  "mean_lift_mm": float(np.mean([r["lift"] for r in rs]) * 1e3)}
    summary = {"grasp": a.grasp, "firmware": a.firmware, "cmc_deg": a.cmc_deg, "quick": a.quick, "trials_per_object": trials,
               "success_rate": float(np.mean([r["success"] for r in rows])), "per_object": per, "trials": rows}
    d = out_dir(a.out, NAME)
    write_summary(d, summary)
    lines = [f"# HandGrasp-v0, rule-based {a.grasp} grasp{' (firmware SIL)' if a.firmware else ''}", "",
             f"Success rate {summary['success_rate']:.0%} over {len(rows)} trials ({trials} per object).", "",
             "| object | success | fractures | drops | mean lift [mm] |", "|---|---|---|---|---|"]
    lines += [f"| {o} | {p['success_rate']:.0%} | {p['fractures']} | {p['drops']} | {p['mean_lift_mm']:.1f} |"
              for o, p in per.items()]
    (d / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
