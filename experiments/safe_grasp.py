"""Fig. 12: safe grasping of fragile deformable objects with rigidity evaluation (paper Section V-B).

The six fragile deformables of the object library (paper cup, plastic cup, ketchup bottle, cream bun,
mango pudding, tofu; ``objects="fragile"``), each grasped, lifted 5 cm and held 2 s on
``TendonHand/HandGrasp-v0`` (randomised hand, sensor noise, 5 mm placement jitter, one seed per trial)
by two controllers that differ only in their thresholds:

* ``rigidity``: the paper's algorithm, :class:`experiments._controllers.RuleBasedHandGrasp` with the
  hand's per-channel :data:`policies.coordinator.HAND_THRESHOLDS`: after distal contact each finger loads; a local
  slope above S_rigid (eq. (13)) within ``rigid_eval_tension`` (20 N of tendon tension above the distal
  contact) reads the object rigid and loading goes on to the 40 N target, otherwise the finger reads it
  soft and halts (HALTED_SOFT), and the hand lifts with what it holds;
* ``naive``: the same coordinator with ``halt_on_soft=False``: every finger squeezes on to the 40 N tendon
  tension target whatever the object's stiffness (the paper's Table III test regime).

Grasp types as in the paper: the first four objects with all five fingers (power), mango pudding and
tofu with a tripod pinch. Both controllers run the same seeds, so a trial's world, hand and noise are the
same for the two until the rigidity evaluation halts.

Fracture is the library's damage model (:class:`envs.object_library.FragilityMonitor`: a per-contact
force or indentation threshold per object, ``info["fracture"]``); lift success is the task's
(``info["is_success"]``: 5 cm lift held 2 s, no fracture, no drop). Peak contact force and indentation
are ground truth read after the episode (evaluation side only).

    python -m experiments.safe_grasp [--quick] [--out DIR]
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import matplotlib

matplotlib.use("Agg")
import gymnasium as gym  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

import envs  # noqa: E402,F401  (registers the env ids)
from envs.object_library import default_library  # noqa: E402
from hand_urdf.channels import PSF_CHANNELS  # noqa: E402
from policies.coordinator import HAND_THRESHOLDS, GraspConfig  # noqa: E402
from policies.state_machine import Thresholds  # noqa: E402

from ._common import PAPER, out_dir, parse_args, write_summary  # noqa: E402
from ._controllers import RuleBasedHandGrasp, run_episode  # noqa: E402

NAME = "safe_grasp"
OBJECTS = ("paper_cup", "plastic_cup", "ketchup_bottle", "cream_bun", "mango_pudding", "tofu")
# paper Section V-B: "The first four objects were grasped with all five fingers, while the last two
# smaller ones were grasped using a tripod pinch."
GRASP = {"paper_cup": "power", "plastic_cup": "power", "ketchup_bottle": "power", "cream_bun": "power",
         "mango_pudding": "tripod", "tofu": "tripod"}
# per channel (HAND_THRESHOLDS: the fingers' S_rigid 4.37 N/mm, the thumb IP's 4.15 N/mm)
CONTROLLERS: Dict[str, Tuple[Thresholds, ...]] = {
    "rigidity": HAND_THRESHOLDS,  # halt_on_soft=True, target 40 N: the paper's algorithm
    "naive": tuple(replace(t, halt_on_soft=False, target_tension=40.0) for t in HAND_THRESHOLDS),  # squeeze to 40 N
}
TRIALS_FULL = 20
# quick: the soft object whose damage threshold (15 N per contact) lies above the fingertip force at which
# the rigidity evaluation halts a finger (~4 N: 20 N of tendon tension above the distal contact at the
# ~0.17 N/N distal-only tip-force ratio), grasped sideways, and one top-grasped tripod object
SOFT_SAFE_OBJECT = "ketchup_bottle"
QUICK_OBJECTS = ("ketchup_bottle", "tofu")

def make_controller(controller: str, grasp: str, grasp_config: Optional[GraspConfig] = None) -> RuleBasedHandGrasp:
    """The rule-based hand grasp with the controller's thresholds (``rigidity`` or ``naive``)."""
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {list(CONTROLLERS)}, got {controller!r}")
    return RuleBasedHandGrasp(grasp=grasp, thresholds=CONTROLLERS[controller],
                              grasp_config=GraspConfig() if grasp_config is None else grasp_config)


def _outcome(info: Dict[str, Any], hand_events: Sequence[Tuple[int, str, int]]) -> str:
    """One word for how the trial ended: success, fracture, dropped, the coordinator's failure event, or
    the time limit."""
    if info["fracture"]:
        return "fracture"
    if info["is_success"]:
        return "success"
    if info["dropped"]:
        return "dropped"
    for _, name, _ in hand_events:
        if name in ("OPPOSE_TIMEOUT", "CLOSE_TIMEOUT", "LOAD_TIMEOUT", "ABORTED", "DROPPED"):
            return name.lower()
    return "time_limit"


def run_trial(job: Tuple[str, str, int]) -> Dict[str, Any]:
    """One randomised trial: (object, controller, seed) -> a row of measured figures."""
    name, controller, seed = job
    ctrl = make_controller(controller, GRASP[name])
    env = gym.make("TendonHand/HandGrasp-v0", objects=name, device_controller=ctrl, randomise=True).unwrapped
    try:
        out = run_episode(env, ctrl, seed=seed, keep_obs=True)
        truth = env.task.obj.info()  # ground truth peaks (evaluation side)
    finally:
        env.close()
    info, rec = out["info"], out["record"]
    ev = {c: [e for i, _, e in rec.finger_events if i == c] for c in range(len(PSF_CHANNELS))}
    reading = {PSF_CHANNELS[c]: ("soft" if "SOFT" in e else "rigid" if "RIGID" in e else None) for c, e in ev.items()}
    dmg = default_library()[name]["damage"]
    peak = truth["peak_contact_force"] if dmg["kind"] == "force" else truth["peak_indentation"]
    return {
        "object": name, "controller": controller, "seed": seed, "grasp": GRASP[name],
        "outcome": _outcome(info, rec.hand_events), "fracture": bool(info["fracture"]),
        "lift_success": bool(info["is_success"]), "dropped": bool(info["dropped"]),
        "fracture_time_s": truth["fracture_time"], "peak_contact_force_N": truth["peak_contact_force"],
        "peak_indentation_m": truth["peak_indentation"], "damage_kind": dmg["kind"],
        "damage_threshold": dmg["threshold"], "damage_ratio": float(peak) / float(dmg["threshold"]),
        "peak_tension_N": out["tension"].max(axis=0), "lift_m": float(info["lift"]),
        "time_s": float(info["time"]), "grasp_pose": info["grasp_pose"], "rigidity_reading": reading,
        "hand_events": [(t, e) for t, e, _ in rec.hand_events],
    }


def _stats(rows: List[Dict[str, Any]]) -> Dict[str, Any]:
    n = len(rows)
    outcomes: Dict[str, int] = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    soft = [v == "soft" for r in rows for v in r["rigidity_reading"].values() if v is not None]
    return {"trials": n, "fracture_rate": float(np.mean([r["fracture"] for r in rows])),
            "lift_success_rate": float(np.mean([r["lift_success"] for r in rows])),
            "peak_contact_force_N": {"mean": float(np.mean([r["peak_contact_force_N"] for r in rows])),
                                     "max": float(np.max([r["peak_contact_force_N"] for r in rows]))},
            "peak_indentation_mm": {"mean": 1e3 * float(np.mean([r["peak_indentation_m"] for r in rows])),
                                    "max": 1e3 * float(np.max([r["peak_indentation_m"] for r in rows]))},
            "damage_ratio_max": float(np.max([r["damage_ratio"] for r in rows])),
            "channels_read_soft_fraction": float(np.mean(soft)) if soft else None, "outcomes": outcomes}


def summarise(rows: List[Dict[str, Any]], objects: Sequence[str], quick: bool) -> Dict[str, Any]:
    lib = default_library()
    per: Dict[str, Any] = {}
    for name in objects:
        dmg = lib[name]["damage"]
        per[name] = {"grasp": GRASP[name], "damage": {"kind": dmg["kind"], "threshold": dmg["threshold"]},
                     **{c: _stats([r for r in rows if r["object"] == name and r["controller"] == c])
                        for c in CONTROLLERS}}
    rig = [r for r in rows if r["controller"] == "rigidity"]
    naive = [r for r in rows if r["controller"] == "naive"]
    naive_most = [n for n in objects if per[n]["naive"]["fracture_rate"] > 0.5]
    s = {
        "experiment": NAME, "quick": quick, "objects": list(objects),
        "controllers": {"rigidity": "RuleBasedHandGrasp, HAND_THRESHOLDS (halt_on_soft, 40 N target)",
                        "naive": "RuleBasedHandGrasp, HAND_THRESHOLDS with halt_on_soft=False, target_tension=40 N"},
        "paper": PAPER["safe_grasp"],
        "rigidity": {"fractures": int(sum(r["fracture"] for r in rig)), "trials": len(rig),
                     "fracture_rate": float(np.mean([r["fracture"] for r in rig])),
                     "lift_success_rate": float(np.mean([r["lift_success"] for r in rig]))},
        "naive": {"fractures": int(sum(r["fracture"] for r in naive)), "trials": len(naive),
                  "fracture_rate": float(np.mean([r["fracture"] for r in naive])),
                  "lift_success_rate": float(np.mean([r["lift_success"] for r in naive])),
                  "objects_fractured_in_most_trials": naive_most},
        "per_object": per,
        "targets": {"rigidity_fractures": 0, "rigidity_lift_success_min": 0.95,
                    "naive_fractures_most_objects": "more than half of the objects fractured in > 50 % of trials"},
    }
    s["checks"] = {"rigidity_no_fracture": s["rigidity"]["fractures"] == 0,
                   "rigidity_lift_at_least_95pct": s["rigidity"]["lift_success_rate"] >= 0.95,
                   "naive_fractures_most_objects": len(naive_most) > len(objects) / 2}
    s["trials"] = rows
    return s


def plot(summary: Dict[str, Any], path: Path) -> None:
    """Fracture rate and lift success per object and controller; peak load over damage threshold."""
    objects = summary["objects"]
    per = summary["per_object"]
    x = np.arange(len(objects))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colours = {"rigidity": "tab:green", "naive": "tab:red"}
    for k, (key, label) in enumerate((("fracture_rate", "fracture rate"), ("lift_success_rate", "lift success"))):
        ax = axes[k]
        for j, c in enumerate(CONTROLLERS):
            ax.bar(x + (j - 0.5) * 0.38, [per[n][c][key] for n in objects], 0.38, color=colours[c], label=c)
        ax.set_xticks(x, [n.replace("_", "\n") for n in objects], fontsize=8)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    ax = axes[2]
    for j, c in enumerate(CONTROLLERS):
        for i, n in enumerate(objects):
            v = [r["damage_ratio"] for r in summary["trials"] if r["object"] == n and r["controller"] == c]
            ax.scatter(np.full(len(v), i + (j - 0.5) * 0.3), v, s=12, color=colours[c],
                       label=c if i == 0 else None, alpha=0.7)
    ax.axhline(1.0, color="k", ls="--", lw=1, label="damage threshold")
    ax.set_xticks(x, [n.replace("_", "\n") for n in objects], fontsize=8)
    ax.set_ylabel("peak force (or indentation) / damage threshold")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("Safe grasping of fragile deformables (cf. paper Fig. 12): rigidity evaluation vs squeeze to 40 N")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(summary: Dict[str, Any]) -> str:
    per = summary["per_object"]
    lines = ["# Safe grasp of fragile deformables (Fig. 12)", "",
             f"{summary['rigidity']['trials']} trials per controller over {len(summary['objects'])} objects "
             "(randomised hand, sensor noise, 5 mm placement jitter; same seeds for both controllers). "
             "Paper: all six objects lifted without fracture (one demonstration each).", "",
             "| figure | ours | target |", "|---|---|---|",
             f"| rigidity evaluation: fractures | {summary['rigidity']['fractures']} / {summary['rigidity']['trials']} | 0 |",
             f"| rigidity evaluation: lift success | {summary['rigidity']['lift_success_rate']:.1%} | >= 95 % |",
             f"| naive (40 N): fracture rate | {summary['naive']['fracture_rate']:.1%} | most objects |",
             f"| naive: objects fractured in > 50 % of trials | {len(summary['naive']['objects_fractured_in_most_trials'])}"
             f" / {len(summary['objects'])} | > half |", "",
             "| object | grasp | damage | controller | fracture | lift | peak force [N] | peak indentation [mm] | "
             "channels read soft | outcomes |", "|---|---|---|---|---|---|---|---|---|---|"]
    for n in summary["objects"]:
        d = per[n]["damage"]
        unit = "N" if d["kind"] == "force" else "m"
        for c in CONTROLLERS:
            s = per[n][c]
            soft = s["channels_read_soft_fraction"]
            lines.append(f"| {n} | {per[n]['grasp']} | {d['kind']} {d['threshold']} {unit} | {c} | "
                         f"{s['fracture_rate']:.0%} | {s['lift_success_rate']:.0%} | "
                         f"{s['peak_contact_force_N']['mean']:.2f} (max {s['peak_contact_force_N']['max']:.2f}) | "
                         f"{s['peak_indentation_mm']['mean']:.1f} (max {s['peak_indentation_mm']['max']:.1f}) | "
                         f"{'-' if soft is None else f'{soft:.0%}'} | "
                         f"{', '.join(f'{k} {v}' for k, v in s['outcomes'].items())} |")
    lines += ["", "![safe grasp](safe_grasp.png)", ""]
    return "\n".join(lines)


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "safe grasp of fragile deformables: rigidity evaluation vs a naive 40 N squeeze")
    directory = out_dir(args.out, NAME)
    objects = QUICK_OBJECTS if args.quick else OBJECTS
    trials = 1 if args.quick else TRIALS_FULL
    jobs = [(n, c, 100 * k + i) for k in range(trials) for i, n in enumerate(objects) for c in CONTROLLERS]
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = list(tqdm(pool.map(run_trial, jobs), total=len(jobs), desc="trials"))
    summary = summarise(rows, objects, args.quick)
    write_summary(directory, summary)
    plot(summary, directory / "safe_grasp.png")
    text = report(summary)
    (directory / "report.md").write_text(text)
    print(text)
    return summary


if __name__ == "__main__":
    main()
