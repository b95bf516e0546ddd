"""Fig. 11: grasp posture reconstruction of irregular objects from tendon proprioception (Section V-A).

The hand on ``TendonHand/HandGrasp-v0`` (randomised hand, sensor noise, placement jitter) closes a power
grasp on three YCB-sized irregular objects of the library (``objects="irregular"``: power drill, wine
glass, plastic pear) with :class:`experiments._controllers.RuleBasedHandGrasp`. Each channel's state
machine maps its contact excursions to joint angles (eqs. (10)-(11): the MCP angle from the free-flexion
table at the proximal contact, the PIP angle from the MCP-locked table at the distal contact, or both from
the free profile for a distal-only contact); the thumb IP's one angle from its own table. These nine
estimated angles (MCP and PIP of the four fingers, thumb IP) are compared with the true joint angles
(``info["q"]``) once the grasp is formed (the coordinator's READY, then ``SETTLE_S``): per-joint absolute
error, its mean per trial, and the mean over trials per object (the paper's figure: 3.0 deg for the drill
and the glass, adaptive grasps, 2.1 deg for the pear, distal-only).

One PNG per object: a planar stick drawing of each digit in its flexion plane, true (solid) and
estimated (dashed), for the first trial.

    python -m experiments.posture [--quick] [--out DIR]
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import matplotlib

matplotlib.use("Agg")
import gymnasium as gym  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

import envs  # noqa: E402,F401  (registers the env ids)
from hand_urdf.channels import PSF_CHANNELS  # noqa: E402
from hand_urdf.params import DEFAULT_HAND  # noqa: E402
from policies.coordinator import HAND_THRESHOLDS, Phase  # noqa: E402

from ._common import PAPER, out_dir, parse_args, write_summary  # noqa: E402
from ._controllers import RuleBasedHandGrasp  # noqa: E402

NAME = "posture"
OBJECTS = ("power_drill", "wine_glass", "plastic_pear")
PAPER_KEY = {"power_drill": "drill", "wine_glass": "wine_glass", "plastic_pear": "pear"}
FINGERS = PSF_CHANNELS[:4]  # index, middle, ring, little
JOINTS = tuple(f"{f}_{j}" for f in FINGERS for j in ("mcp", "pip")) + ("thumb_ip",)
SETTLE_S = 0.2  # s after READY before the true posture is read (the loaded grasp at rest)
MAX_S = 10.0  # s: a grasp that has not reached READY by then failed
TRIALS_FULL = 10
QUICK_OBJECTS = ("plastic_pear",)


def joint_ranges() -> np.ndarray:
    """(9, 2) [rad]: each estimated joint's range (the hand's joint limits: from the initial angle held by
    the extension stop to Table I's range of motion)."""
    rows = []
    for f in FINGERS:
        p = DEFAULT_HAND.finger(f)
        rows += [(p.initial_angle, p.mcp_rom), (p.initial_angle, p.pip_rom)]
    t = DEFAULT_HAND.thumb
    rows.append((t.initial_angle, t.ip_rom))
    return np.array(rows, dtype=float)


def estimated_angles(estimates: list) -> np.ndarray:
    """(9,) [rad]: MCP, PIP of the four fingers and the thumb IP from the channels' estimates (NaN where a
    channel made no contact estimate)."""
    out = []
    for i in range(len(FINGERS)):
        out += [float(estimates[i].q1), float(estimates[i].q2)]
    out.append(float(estimates[PSF_CHANNELS.index("thumb_ip")].q1))
    return np.array(out)


def true_angles(q: np.ndarray) -> np.ndarray:
    """(9,) [rad] from ``info["q"]`` (5, 2): the same joints as :func:`estimated_angles`."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[:4].reshape(-1), [q[4, 0]]])


def run_trial(job: Tuple[str, int]) -> Dict[str, Any]:
    """One grasp of ``object`` under ``seed``: the nine true and estimated angles once it is formed."""
    name, seed = job
    ctrl = RuleBasedHandGrasp(grasp="power", thresholds=HAND_THRESHOLDS)
    env = gym.make("TendonHand/HandGrasp-v0", objects=name, device_controller=ctrl, randomise=True).unwrapped
    try:
        obs, info = env.reset(seed=seed)
        dt = 1.0 / env.control_hz
        ready_at: Optional[float] = None
        while True:
            obs, _, term, trunc, info = env.step(ctrl.act(obs, dt))
            if ready_at is None and ctrl.phase in (Phase.READY, Phase.HOLDING):
                ready_at = info["time"]
            if term or trunc or info["time"] >= MAX_S or (ready_at is not None and info["time"] >= ready_at + SETTLE_S):
                break
        est = estimated_angles(ctrl.estimates())
        grasp_types = [int(e.grasp) for e in ctrl.estimates()]
    finally:
        env.close()
    true = true_angles(info["q"])
    err = np.degrees(np.abs(est - true))
    return {"object": name, "seed": seed, "formed": ready_at is not None, "ready_time_s": ready_at,
            "estimated_deg": np.degrees(est), "true_deg": np.degrees(true), "abs_error_deg": err,
            "mean_error_deg": float(np.mean(err)) if np.all(np.isfinite(err)) else None,
            "contact_type": {PSF_CHANNELS[i]: {0: None, 1: "adaptive", 2: "distal-only"}[g]
                             for i, g in enumerate(grasp_types)},
            "hand_events": [(t, e) for t, e, _ in ctrl.record.hand_events],
            "digit_forces_N": info["digit_forces"], "grasp_pose": info["grasp_pose"]}


def _chain(base: Tuple[float, float], lengths: Tuple[float, ...], angles: Tuple[float, ...]) -> np.ndarray:
    """Planar joint positions of a chain flexing toward -y from +x: (len+1, 2) [m]."""
    pts = [np.array(base, dtype=float)]
    a = 0.0
    for length, q in zip(lengths, angles):
        a += q
        pts.append(pts[-1] + length * np.array([math.cos(a), -math.sin(a)]))
    return np.array(pts)


def plot_posture(row: Dict[str, Any], path: Path) -> None:
    """Stick drawing of each digit in its flexion plane: true solid, estimated dashed (cf. Fig. 11)."""
    est, true = np.radians(row["estimated_deg"]), np.radians(row["true_deg"])
    fig, axes = plt.subplots(1, 5, figsize=(15, 3.6))
    t = DEFAULT_HAND.thumb
    for k, ax in enumerate(axes):
        if k < 4:
            p = DEFAULT_HAND.finger(FINGERS[k])
            lengths = (p.proximal_length, p.distal_length)
            pairs = [(true[2 * k:2 * k + 2], "k", "-", "true"), (est[2 * k:2 * k + 2], "tab:red", "--", "estimated")]
            title = (f"{FINGERS[k]}: MCP err {row['abs_error_deg'][2 * k]:.1f} deg, "
                     f"PIP {row['abs_error_deg'][2 * k + 1]:.1f} deg")
        else:
            # thumb: the metacarpal as the fixed base link, the distal phalanx at the IP angle
            lengths = (t.metacarpal_length, t.distal_length)
            pairs = [((0.0, true[8]), "k", "-", "true"), ((0.0, est[8]), "tab:red", "--", "estimated")]
            title = f"thumb: IP err {row['abs_error_deg'][8]:.1f} deg"
        for angles, colour, ls, label in pairs:
            if not np.all(np.isfinite(angles)):
                continue
            pts = _chain((0.0, 0.0), lengths, tuple(angles))
            ax.plot(1e3 * pts[:, 0], 1e3 * pts[:, 1], color=colour, ls=ls, marker="o", lw=2, label=label)
        ax.set_title(title, fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlim(-80, 110)
        ax.set_ylim(-110, 20)
        ax.grid(alpha=0.3)
        ax.set_xlabel("x [mm]")
    axes[0].set_ylabel("y [mm] (flexion down)")
    axes[0].legend(fontsize=8)
    mean = row["mean_error_deg"]
    fig.suptitle(f"{row['object']} (seed {row['seed']}): true vs estimated posture, mean per-joint error "
                 f"{'n/a' if mean is None else f'{mean:.2f} deg'} (paper {PAPER['posture_reconstruction_mean_joint_error_deg'][PAPER_KEY[row['object']]]} deg)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summarise(rows: List[Dict[str, Any]], objects, quick: bool) -> Dict[str, Any]:
    paper = PAPER["posture_reconstruction_mean_joint_error_deg"]
    per: Dict[str, Any] = {}
    for n in objects:
        rs = [r for r in rows if r["object"] == n]
        ok = [r for r in rs if r["formed"] and r["mean_error_deg"] is not None]
        errs = np.array([r["abs_error_deg"] for r in ok]) if ok else np.zeros((0, len(JOINTS)))
        types: Dict[str, int] = {}
        for r in ok:
            for v in r["contact_type"].values():
                types[str(v)] = types.get(str(v), 0) + 1
        per[n] = {"trials": len(rs), "grasps_formed": len(ok),
                  "mean_per_joint_error_deg": float(errs.mean()) if ok else None,
                  "paper_mean_per_joint_error_deg": paper[PAPER_KEY[n]],
                  "per_joint_mean_error_deg": dict(zip(JOINTS, errs.mean(axis=0))) if ok else None,
                  "worst_joint_error_deg": float(errs.max()) if ok else None,
                  "contact_types": types, "paper_contact_type": PAPER["posture_grasp_types"][PAPER_KEY[n]]}
    s = {"experiment": NAME, "quick": quick, "objects": list(objects), "joints": list(JOINTS),
         "settle_s": SETTLE_S, "per_object": per,
         "targets": {n: f"<= {paper[PAPER_KEY[n]]} deg" for n in objects}}
    s["checks"] = {f"{n}_no_worse_than_paper": per[n]["mean_per_joint_error_deg"] is not None
                   and per[n]["mean_per_joint_error_deg"] <= paper[PAPER_KEY[n]] for n in objects}
    s["checks"]["every_grasp_formed"] = all(per[n]["grasps_formed"] == per[n]["trials"] for n in objects)
    s["trials"] = rows
    return s


def report(s: Dict[str, Any]) -> str:
    lines = ["# Grasp posture reconstruction (Fig. 11)", "",
             "Nine estimated joint angles (MCP/PIP of the four fingers from eqs. (10)-(11), thumb IP) against the true "
             f"ones {SETTLE_S} s after the grasp is formed; randomised hand and placement.", "",
             "| object | trials formed | mean per-joint error [deg] | paper [deg] | worst joint [deg] | contact types "
             "(ours) | paper |", "|---|---|---|---|---|---|---|"]
    for n in s["objects"]:
        p = s["per_object"][n]
        m = p["mean_per_joint_error_deg"]
        w = p["worst_joint_error_deg"]
        lines.append(f"| {n} | {p['grasps_formed']} / {p['trials']} | {'n/a' if m is None else f'{m:.2f}'} | "
                     f"{p['paper_mean_per_joint_error_deg']} | {'n/a' if w is None else f'{w:.1f}'} | "
                     f"{', '.join(f'{k} {v}' for k, v in p['contact_types'].items())} | {p['paper_contact_type']} |")
    lines += ["", "Per-joint mean error [deg]:", "", "| object | " + " | ".join(JOINTS) + " |",
              "|---|" + "---|" * len(JOINTS)]
    for n in s["objects"]:
        pj = s["per_object"][n]["per_joint_mean_error_deg"]
        lines.append(f"| {n} | " + " | ".join("n/a" if pj is None else f"{pj[j]:.1f}" for j in JOINTS) + " |")
    lines += [""] + [f"![{n}](posture_{n}.png)" for n in s["objects"]] + [""]
    return "\n".join(lines)


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "grasp posture reconstruction of irregular objects")
    directory = out_dir(args.out, NAME)
    objects = QUICK_OBJECTS if args.quick else OBJECTS
    trials = 1 if args.quick else TRIALS_FULL
    jobs = [(n, 100 * k + i) for k in range(trials) for i, n in enumerate(objects)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = list(tqdm(pool.map(run_trial, jobs), total=len(jobs), desc="trials"))
    s = summarise(rows, objects, args.quick)
    write_summary(directory, s)
    for n in objects:
        plot_posture(next(r for r in rows if r["object"] == n), directory / f"posture_{n}.png")
    text = report(s)
    (directory / "report.md").write_text(text)
    print(text)
    return s


if __name__ == "__main__":
    main()
