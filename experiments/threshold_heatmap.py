"""Fig. 10: joint-angle estimation error across the thresholds R_prox and R_dist (Section IV-C-2).

R_prox 0.1-0.7 N x R_dist 0.7-1.3 N with S_load fixed at 2 N/mm, for every grasp type and stiffness of
Table III; then S_load 1-3 N/mm at the paper's R_prox/R_dist (the paper: S_load in that range does not
change the results). Each condition's sensor stream is recorded once (randomised units, ADC noise,
constant full duty up to 40 N, so the stream does not depend on the thresholds) and the golden state
machine is replayed over it for every threshold set.

    python -m experiments.threshold_heatmap [--quick] [--out DIR]
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any, Dict, List, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from policies.reference_tables import build_tables  # noqa: E402

from ._common import out_dir, parse_args, write_summary  # noqa: E402
from ._harness import Episode, replay, run_episode  # noqa: E402
from .contact_table import GRASPS, STIFFNESSES, TABLE_III_THRESHOLDS  # noqa: E402

NAME = "threshold_heatmap"
R_PROX = np.round(np.arange(0.1, 0.71, 0.1), 2)
R_DIST = np.round(np.arange(0.7, 1.31, 0.1), 2)
S_LOAD = (1000.0, 1500.0, 2000.0, 2500.0, 3000.0)  # N/m


def record(args: Tuple[str, str, int]) -> Tuple[str, str, int, Episode]:
    grasp, stiffness, seed = args
    ep = run_episode({"obj": grasp, "stiffness": stiffness, "randomise": True, "sensor_noise": True},
                     build_tables(), TABLE_III_THRESHOLDS, seed=seed)
    return grasp, stiffness, seed, ep


def errors(ep: Episode, thresholds) -> Tuple[float, float, int]:
    """(MCP error, PIP error) [deg] of a replay against the truth at distal contact, and the grasp type."""
    sm = replay(ep, build_tables(), thresholds)
    i = ep.first_truth_tick("contact_distal")
    e1 = math.degrees(float(sm.est.q1) - ep.truth["q_mcp"][i]) if i is not None else math.nan
    e2 = math.degrees(float(sm.est.q2) - ep.truth["q_pip"][i]) if i is not None else math.nan
    return e1, e2, sm.est.grasp


def evaluate(args: Tuple[Episode, Any]) -> Tuple[float, float, int]:
    return errors(*args)


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "estimation error across R_prox x R_dist, and the S_load sweep")
    directory = out_dir(args.out, NAME)
    reps = 1 if args.quick else 3
    r_prox = R_PROX[::3] if args.quick else R_PROX
    r_dist = R_DIST[::3] if args.quick else R_DIST
    build_tables()
    jobs = [(g, s, seed) for g in GRASPS for s in STIFFNESSES for seed in range(reps)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        episodes = list(tqdm(pool.map(record, jobs), total=len(jobs), desc="record streams"))
        grid_jobs: List[Tuple[Episode, Any]] = []
        keys = []
        for g, s, seed, ep in episodes:
            for a, rp in enumerate(r_prox):
                for b, rd in enumerate(r_dist):
                    grid_jobs.append((ep, replace(TABLE_III_THRESHOLDS, r_prox=float(rp), r_dist=float(rd))))
                    keys.append(("grid", g, s, seed, a, b))
            for c, sl in enumerate(S_LOAD):
                grid_jobs.append((ep, replace(TABLE_III_THRESHOLDS, s_load=sl)))
                keys.append(("s_load", g, s, seed, c, 0))
        results = list(tqdm(pool.map(evaluate, grid_jobs, chunksize=8), total=len(grid_jobs), desc="replays"))
    mcp = {(g, s): np.full((len(r_prox), len(r_dist), reps), np.nan) for g in GRASPS for s in STIFFNESSES}
    pip = {k: v.copy() for k, v in mcp.items()}
    sl_err = {(g, s): np.full((len(S_LOAD), reps, 2), np.nan) for g in GRASPS for s in STIFFNESSES}
    sl_type = {(g, s): np.zeros((len(S_LOAD), reps)) for g in GRASPS for s in STIFFNESSES}
    for key, (e1, e2, grasp_type) in zip(keys, results):
        kind, g, s, seed, a, b = key
        if kind == "grid":
            mcp[(g, s)][a, b, seed], pip[(g, s)][a, b, seed] = e1, e2
        else:
            sl_err[(g, s)][a, seed] = (e1, e2)
            sl_type[(g, s)][a, seed] = float(grasp_type == (1 if g == "adaptive" else 2))
    abs_mean = {k: (np.nanmean(np.abs(mcp[k]), axis=2), np.nanmean(np.abs(pip[k]), axis=2)) for k in mcp}
    # the best / worst threshold cell by the mean |error| over every condition and both joints
    overall = np.nanmean(np.stack([m for pair in abs_mean.values() for m in pair]), axis=0)
    # a cell where some stream never produced an estimate (e.g. no distal crossing) is not a candidate
    # for "best": its mean would be over the easy streams only
    missed = sum(np.isnan(pip[k]).sum(axis=2) for k in pip)
    candidates = np.where(missed == 0, overall, np.nan)
    best = np.unravel_index(np.nanargmin(candidates), overall.shape)
    worst = np.unravel_index(np.nanargmax(overall), overall.shape)
    paper_cell = (int(np.argmin(np.abs(r_prox - 0.4))), int(np.argmin(np.abs(r_dist - 1.0))))
    s_load_summary = {}
    for (g, s), arr in sl_err.items():
        s_load_summary[f"{g}/{s}"] = {
            f"{sl / 1000:.1f}": {"mcp_err": float(np.nanmean(arr[c, :, 0])), "pip_err": float(np.nanmean(arr[c, :, 1])),
                                 "grasp_type_correct": float(sl_type[(g, s)][c].mean())}
            for c, sl in enumerate(S_LOAD)}
    spread = {k: max(abs(v[a]["pip_err"] - v["2.0"]["pip_err"]) for a in v) for k, v in s_load_summary.items()}
    summary = {
        "experiment": NAME, "quick": args.quick, "repetitions": reps,
        "r_prox_N": r_prox, "r_dist_N": r_dist,
        "mean_abs_error_deg": {f"{g}/{s}": {"mcp": abs_mean[(g, s)][0], "pip": abs_mean[(g, s)][1]}
                               for g, s in abs_mean},
        "overall_mean_abs_error_deg": overall,
        "missed_estimates_per_cell": missed,
        "best_cell": {"r_prox_N": r_prox[best[0]], "r_dist_N": r_dist[best[1]], "mean_abs_error_deg": overall[best]},
        "worst_cell": {"r_prox_N": r_prox[worst[0]], "r_dist_N": r_dist[worst[1]],
                       "mean_abs_error_deg": overall[worst]},
        "paper_cell": {"r_prox_N": r_prox[paper_cell[0]], "r_dist_N": r_dist[paper_cell[1]],
                       "mean_abs_error_deg": overall[paper_cell]},
        "s_load_sweep_N_per_mm": s_load_summary,
        "s_load_max_pip_error_change_deg": spread,
    }
    write_summary(directory, summary)
    for g in GRASPS:
        fig, axes = plt.subplots(2, 4, figsize=(15, 6.5))
        for col, s in enumerate(STIFFNESSES):
            for row, (label, m) in enumerate((("MCP", abs_mean[(g, s)][0]), ("PIP", abs_mean[(g, s)][1]))):
                ax = axes[row, col]
                im = ax.imshow(m, origin="lower", cmap="viridis", vmin=0, vmax=max(8.0, float(np.nanmax(m))))
                ax.set_xticks(range(len(r_dist)), [f"{v:.1f}" for v in r_dist])
                ax.set_yticks(range(len(r_prox)), [f"{v:.1f}" for v in r_prox])
                ax.set_xlabel("R_dist [N]")
                ax.set_ylabel("R_prox [N]")
                ax.set_title(f"{s}: |{label} error| [deg]")
                for (i, j), v in np.ndenumerate(m):
                    ax.text(j, i, f"{v:.1f}", ha="center", va="center", fontsize=6, color="w")
                fig.colorbar(im, ax=ax, fraction=0.046)
        fig.suptitle(f"Threshold sensitivity, {g.replace('_', '-')} grasp (cf. paper Fig. 10)")
        fig.tight_layout()
        fig.savefig(directory / f"heatmap_{g}.png", dpi=95)
        plt.close(fig)
    lines = ["# Threshold sensitivity (Fig. 10)", "",
             f"R_prox {r_prox.tolist()} N x R_dist {r_dist.tolist()} N, S_load 2 N/mm, {reps} randomised "
             "stream(s) per condition; mean |error| [deg] over all conditions and both joints:", "",
             f"- best cell: R_prox {summary['best_cell']['r_prox_N']} N, R_dist {summary['best_cell']['r_dist_N']} N: "
             f"{summary['best_cell']['mean_abs_error_deg']:.2f} deg",
             f"- worst cell: R_prox {summary['worst_cell']['r_prox_N']} N, R_dist {summary['worst_cell']['r_dist_N']} N: "
             f"{summary['worst_cell']['mean_abs_error_deg']:.2f} deg",
             f"- paper's cell (0.4 / 1.0 N): {summary['paper_cell']['mean_abs_error_deg']:.2f} deg",
             f"- cells where some stream gave no estimate (excluded from 'best'): {int((missed > 0).sum())}; "
             "blank in the heatmaps", "",
             "## S_load sweep (R_prox 0.4 N, R_dist 1.0 N): PIP error [deg] / grasp type correct", "",
             "| condition | " + " | ".join(f"{s / 1000:.1f} N/mm" for s in S_LOAD) + " |",
             "|---|" + "---|" * len(S_LOAD)]
    for k, v in s_load_summary.items():
        lines.append(f"| {k} | " + " | ".join(f"{c['pip_err']:.2f} / {c['grasp_type_correct']:.0%}" for c in v.values()) + " |")
    lines += ["", "![adaptive](heatmap_adaptive.png)", "", "![distal-only](heatmap_distal_only.png)", ""]
    (directory / "report.md").write_text("\n".join(lines))
    print("\n".join(lines[:8]))
    return summary


if __name__ == "__main__":
    main()
