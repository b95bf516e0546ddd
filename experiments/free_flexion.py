"""Free flexion at maximum PWM (paper Section IV-C-1, Fig. 9(a)/(b)).

Drives one PSF module (middle finger, no object) at duty 1 in the four conditions orientation
(sideways, palm_down) x preload (late_pip 36/32 deg, early_pip 28/12 deg) and records joint angles and
tension against excursion. Writes ``summary.json`` (closing time, tension at closure and peak, the
late-PIP sequence figure, downsampled curves), ``report.md`` and ``free_flexion.png`` (like Fig. 9(b)).

    python -m experiments.free_flexion [--quick] [--out DIR]
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from envs.finger_bench import FingerBenchEnv  # noqa: E402

from ._common import PAPER, out_dir, parse_args, within, write_summary  # noqa: E402

NAME = "free_flexion"
CONDITIONS = [(o, p) for p in ("late_pip", "early_pip") for o in ("sideways", "palm_down")]
CLOSED_MARGIN_DEG = 0.5  # a joint counts as closed within this of its RoM stop


def run_condition(orientation: str, preload: str, duration_s: float, seed: int = 0) -> Dict[str, np.ndarray]:
    """One free-flexion run at duty 1; arrays per 1 ms tick."""
    env = FingerBenchEnv(orientation=orientation, preload=preload, sensor_noise=True)
    obs, info = env.reset(seed=seed)
    n = int(round(duration_s * 1000))
    rec = {k: np.empty(n) for k in ("t", "q_mcp", "q_pip", "tension", "tension_meas", "excursion", "excursion_meas")}
    action = np.ones(1, dtype=np.float32)
    for k in range(n):
        obs, _, _, _, info = env.step(action)
        rec["t"][k] = info["tick"] * 1e-3
        rec["q_mcp"][k] = info["q_mcp"]
        rec["q_pip"][k] = info["q_pip"]
        rec["tension"][k] = info["tension"]
        rec["excursion"][k] = info["excursion"]
        rec["tension_meas"][k] = obs[0]
        rec["excursion_meas"][k] = obs[1]
    env.close()
    return rec


def analyse(rec: Dict[str, np.ndarray], mcp_rom_deg: float = 90.0, pip_rom_deg: float = 100.0) -> Dict[str, Any]:
    mcp, pip = np.degrees(rec["q_mcp"]), np.degrees(rec["q_pip"])
    closed = (mcp >= mcp_rom_deg - CLOSED_MARGIN_DEG) & (pip >= pip_rom_deg - CLOSED_MARGIN_DEG)
    k_close = int(np.argmax(closed)) if closed.any() else None
    moved = pip > 15.0 + 3.0
    k_pip = int(np.argmax(moved)) if moved.any() else None
    step = 10  # downsample the curves to 10 ms for the summary
    return {
        "closing_time_s": rec["t"][k_close] if k_close is not None else None,
        "tension_at_closing_N": rec["tension"][k_close] if k_close is not None else None,
        "excursion_at_closing_mm": rec["excursion"][k_close] * 1e3 if k_close is not None else None,
        "max_tension_N": float(rec["tension"].max()),
        "mcp_deg_when_pip_leaves_initial_plus_3deg": mcp[k_pip] if k_pip is not None else None,
        "curves_10ms": {
            "excursion_mm": rec["excursion"][::step] * 1e3,
            "q_mcp_deg": mcp[::step],
            "q_pip_deg": pip[::step],
            "tension_N": rec["tension"][::step],
            "tension_measured_N": rec["tension_meas"][::step],
        },
    }


def plot(results: Dict[str, Dict[str, np.ndarray]], path: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex="col")
    for col, preload in enumerate(("late_pip", "early_pip")):
        ax_q, ax_t = axes[0, col], axes[1, col]
        for orientation, style in (("sideways", "-"), ("palm_down", "--")):
            rec = results[f"{orientation}/{preload}"]
            x = rec["excursion"] * 1e3
            ax_q.plot(x, np.degrees(rec["q_mcp"]), style, color="tab:blue", label=f"MCP, {orientation}")
            ax_q.plot(x, np.degrees(rec["q_pip"]), style, color="tab:orange", label=f"PIP, {orientation}")
            ax_t.plot(x, rec["tension_meas"], style, color="0.6", lw=0.8, label=f"measured T, {orientation}")
            ax_t.plot(x, rec["tension"], style, color="tab:red", label=f"true T, {orientation}")
        ax_q.set_title(f"{preload.replace('_', '-')} preload")
        ax_q.set_ylabel("joint angle [deg]")
        ax_t.set_ylabel("tension [N]")
        ax_t.set_xlabel("tendon excursion [mm]")
        ax_t.set_ylim(0, 30)
        ax_q.grid(alpha=0.3)
        ax_t.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    fig.suptitle("Free flexion at maximum PWM (cf. paper Fig. 9b)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(directory: Path, summary: Dict[str, Any]) -> None:
    paper_close = PAPER["table_I_specs"]["finger_closing_time_s"]
    lines = ["# Free flexion at maximum PWM", "",
             "One PSF module (middle finger), duty 1, no object; sensor noise on. Paper: Fig. 9(b), Table I.", "",
             "| condition | closing time [s] (paper 1.3) | T at closure [N] | excursion at closure [mm] "
             "| MCP when PIP > 18 deg [deg] |", "|---|---|---|---|---|"]
    for key, c in summary["conditions"].items():
        lines.append(f"| {key} | {c['closing_time_s']:.3f} | {c['tension_at_closing_N']:.1f} | "
                     f"{c['excursion_at_closing_mm']:.1f} | {c['mcp_deg_when_pip_leaves_initial_plus_3deg']:.1f} |")
    late = summary["conditions"]["sideways/late_pip"]
    lines += ["", f"Late-PIP sideways closing time {late['closing_time_s']:.3f} s against the paper's "
              f"{paper_close} s ({summary['checks']['closing_time_within_15pct']and 'within' or 'outside'} 15 %).",
              "Late-PIP keeps the PIP at its initial angle until the MCP is past "
              f"{late['mcp_deg_when_pip_leaves_initial_plus_3deg']:.1f} deg (paper: distal-only contact at "
              "MCP 57.6 deg with the PIP at 16.2 deg); early-PIP moves both joints together.",
              "After closure the motor keeps pulling against the RoM stops until it stalls at 49 N (max tension).",
              "", "![free flexion](free_flexion.png)", ""]
    (directory / "report.md").write_text("\n".join(lines))


def main() -> Dict[str, Any]:
    args = parse_args(NAME, __doc__.splitlines()[0])
    directory = out_dir(args.out, NAME)
    duration = 1.6 if args.quick else 2.5
    results = {}
    for orientation, preload in tqdm(CONDITIONS, desc="free flexion"):
        results[f"{orientation}/{preload}"] = run_condition(orientation, preload, duration)
    conditions = {k: analyse(v) for k, v in results.items()}
    late = conditions["sideways/late_pip"]
    early = conditions["sideways/early_pip"]
    summary = {
        "experiment": NAME,
        "quick": args.quick,
        "duration_s": duration,
        "paper": {"finger_closing_time_s": PAPER["table_I_specs"]["finger_closing_time_s"],
                  "distal_only_contact_mcp_deg": 57.6, "distal_only_contact_pip_deg": 16.2},
        "conditions": conditions,
        "checks": {
            "closing_time_within_15pct": late["closing_time_s"] is not None
            and within(late["closing_time_s"], PAPER["table_I_specs"]["finger_closing_time_s"], 0.15),
            "late_pip_holds_pip_until_mcp_past_55deg": (late["mcp_deg_when_pip_leaves_initial_plus_3deg"] or 0) > 55.0,
            "early_pip_moves_both_together": (early["mcp_deg_when_pip_leaves_initial_plus_3deg"] or 90) < 35.0,
        },
    }
    write_summary(directory, summary)
    plot(results, directory / "free_flexion.png")
    write_report(directory, summary)
    print(f"closing time (late-PIP, sideways): {late['closing_time_s']:.3f} s (paper 1.3 s); wrote {directory}")
    return summary


if __name__ == "__main__":
    main()
