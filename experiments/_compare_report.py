"""The comparison's analysis: per-row metrics with bootstrap intervals, the markdown table, the bar plots and
the estimator comparison read from helper E's committed evaluation (issue 11 item 5).

Metrics of one policy row of one env (its trial summaries, :mod:`experiments._compare_trials`), each a mean
with its percentile-bootstrap 95 % interval (:func:`experiments._compare_stats.estimate`):

* ``success``: share of trials with the task's success;
* ``fracture``: share of trials that broke the object;
* ``recognition``: hand envs: share of the row's grasps recognised (geometry and stiffness) by
  leave-one-out over the row's own grasps (:mod:`experiments._compare_recognition`); FingerGrasp: share of
  trials whose rigidity evaluation (the state machine's rigid/soft verdict, Section III-C: the local slope
  against S_rigid within ``rigid_eval_tension`` of the distal contact) names the material right (rigid vs
  soft), ``None`` when no trial reached a verdict (the loading stops at the band's 15 N target first:
  measured: no verdict in the first 8 conditions; the counts are kept as ``rigidity_verdicts``); ``None`` (n/a) for a
  policy that gives no estimates (random, learned);
* ``success_s``: time to success [s], over the successful trials only (``None`` without one);
* ``peak_tension_N``: the episode's peak tendon tension [N] over all trials (FingerGrasp: true; hand
  envs: the calibrated sensor's, 1 kHz).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ._compare_recognition import leave_one_out  # noqa: E402
from ._compare_stats import LEVEL, RESAMPLES, SEED, estimate  # noqa: E402

# (key, column title, unit of the value; "rate" values are shown in %)
METRICS = (("success", "success", "rate"), ("fracture", "fracture", "rate"),
           ("recognition", "recognition", "rate"), ("success_s", "time to success [s]", "s"),
           ("peak_tension_N", "peak tension [N]", "N"))
ENV_TITLES = {"finger": "FingerGrasp-v0", "hand": "HandGrasp-v0", "blind": "BlindGrasp-v0"}
ESTIMATOR_EVALUATION = Path(__file__).resolve().parent.parent / "policies" / "models" / "estimator" / "evaluation.json"


def rigidity_correct(trials: Sequence[Dict[str, Any]]) -> List[bool]:
    """FingerGrasp: whether each trial's rigidity verdict (``rigid_verdict``: 1 rigid, 0 soft, -1 none)
    names its material right (rigid vs any soft law); no verdict counts as wrong."""
    return [t["rigid_verdict"] == (1 if t["material"] == "rigid" else 0) for t in trials]


def row_metrics(trials: Sequence[Dict[str, Any]], recognises: bool) -> Dict[str, Any]:
    """The metrics (module docstring) of one row's trial summaries; ``recognises``: the policy gives
    estimates (the rule-based rows)."""
    out: Dict[str, Any] = {
        "success": estimate([float(t["success"]) for t in trials]),
        "fracture": estimate([float(t["fracture"]) for t in trials]),
        "success_s": estimate([t["success_s"] for t in trials]),
        "peak_tension_N": estimate([t["peak_tension_N"] for t in trials]),
    }
    if recognises and trials and "rigid_verdict" in trials[0]:  # FingerGrasp: the rigidity evaluation
        v = [t["rigid_verdict"] for t in trials]
        out["rigidity_verdicts"] = {"rigid": v.count(1), "soft": v.count(0), "none": v.count(-1)}
        out["rigidity_accuracy"] = estimate([float(c) for c in rigidity_correct(trials)])
        # a verdict needs the loading to go on rigid_eval_tension (20 N) past the distal contact or a rigid
        # slope to show before; a holding target below that ends the loading first: then nothing to score
        out["recognition"] = out["rigidity_accuracy"] if v.count(-1) < len(v) else None
        if out["recognition"] is None:
            out["recognition_note"] = (f"no rigid/soft verdict in {len(v)}/{len(v)} trials: the loading stops at "
                                       "the band's target before the rigidity evaluation ends")
        return out
    loo = leave_one_out(trials) if recognises else None
    out["recognition"] = estimate([float(v) for v in loo["object"]]) if loo else None
    out["geometry_recognition"] = estimate([float(v) for v in loo["geometry"]]) if loo else None
    if recognises and loo is None:
        out["recognition_note"] = "fewer than 4 grasps with a feature: no leave-one-out recognizer"
    return out


def _cell(m: Optional[Dict[str, Any]], unit: str) -> str:
    if m is None or m["mean"] is None:
        return "n/a"
    if unit == "rate":
        return f"{m['mean']:.0%} [{m['ci'][0]:.0%}, {m['ci'][1]:.0%}]"
    d = 3 if unit == "s" else 2  # times to success differ by ms between rows
    return f"{m['mean']:.{d}f} [{m['ci'][0]:.{d}f}, {m['ci'][1]:.{d}f}] (n={m['n']})"


def table_lines(env_summary: Dict[str, Any]) -> List[str]:
    """The markdown table of one env: one line per policy row (a learned policy not shipped says so)."""
    head = "| policy | trials | " + " | ".join(t for _, t, _ in METRICS) + " |"
    lines = [head, "|---" * (len(METRICS) + 2) + "|"]
    for name, row in env_summary["rows"].items():
        if row["status"] != "ok":
            lines.append(f"| {name} | 0 | " + " | ".join([row["status"]] * len(METRICS)) + " |")
            continue
        m = row["metrics"]
        lines.append(f"| {name} | {row['n']} | " + " | ".join(_cell(m.get(k), u) for k, _, u in METRICS) + " |")
    notes = [f"- {name}: {row['metrics']['recognition_note']}" for name, row in env_summary["rows"].items()
             if row["status"] == "ok" and row["metrics"].get("recognition_note")]
    return lines + ([""] + notes if notes else [])


def bar_plot(env: str, env_summary: Dict[str, Any], path: Path) -> Path:
    """One panel per metric, one bar per policy row (its mean), whiskers the bootstrap 95 % interval; rows
    where the metric does not apply (or that did not run) get no bar and an "n/a" label."""
    rows = list(env_summary["rows"].items())
    names = [n for n, _ in rows]
    fig, axes = plt.subplots(1, len(METRICS), figsize=(3.2 * len(METRICS), 3.6), squeeze=False)
    for ax, (key, title, unit) in zip(axes[0], METRICS):
        for i, (_, row) in enumerate(rows):
            m = row.get("metrics", {}).get(key) if row["status"] == "ok" else None
            if m is None or m["mean"] is None:
                label = "n/a" if row["status"] == "ok" else row["status"].split(":")[0]
                ax.text(i, 0.0, label, ha="center", va="bottom", fontsize=7, color="0.4", rotation=90)
                continue
            scale = 100.0 if unit == "rate" else 1.0
            mean, (lo, hi) = m["mean"] * scale, (c * scale for c in m["ci"])
            ax.bar(i, mean, color=f"C{i}", width=0.7)
            ax.errorbar(i, mean, yerr=[[mean - lo], [hi - mean]], color="k", capsize=4, lw=1)
            ax.text(i, hi, f" {mean:.3g}", ha="center", va="bottom", fontsize=7)  # a 0 % bar is visible too
        ax.set_title(title + (" [%]" if unit == "rate" else ""), fontsize=9)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=35, ha="right", fontsize=7)
        if unit == "rate":
            ax.set_ylim(0, 115)  # room for the value above a 100 % whisker
        else:
            ax.set_ylim(bottom=0)
            ax.margins(y=0.15)
    fig.suptitle(f"{ENV_TITLES[env]}: mean and bootstrap 95 % interval ({RESAMPLES} resamples)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------------- learned estimator
def read_estimator_evaluation(path: Path = ESTIMATOR_EVALUATION) -> Optional[Dict[str, Any]]:
    """Helper E's committed per-condition evaluation (rule-based vs learned), or None if not shipped."""
    path = Path(path)
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def _fmt(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, (int, float)):
        return f"{v:.3g}"
    return str(v)


def _flatten(d: Any, prefix: str = "") -> Dict[str, Any]:
    """Leaves of a nested dict as ``a.b.c -> value`` (lists of numbers kept as one leaf)."""
    if not isinstance(d, dict):
        return {prefix: d}
    out: Dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def _mae(e: Dict[str, Any], joint: str) -> str:
    a, b = e.get(f"{joint}_mae_rule_based"), e.get(f"{joint}_mae_learned")
    return "n/a" if a is None and b is None else f"{_fmt(a)} / {_fmt(b)}"


def _pct(v: Any) -> str:
    return "n/a" if v is None else f"{v:.0%}"


def estimator_lines(evaluation: Optional[Dict[str, Any]], path: Path = ESTIMATOR_EVALUATION) -> List[str]:
    """The estimator section of the report, from ``experiments.learned_estimator``'s evaluation (its
    ``families`` verdicts and its ``folds``, one per held-out condition: mean abs errors [deg] of the
    rule-based (eqs. (10)-(11)) and the learned estimator on the same held-out episodes, and their
    stiffness-class accuracies); a file of another shape is listed leaf by leaf."""
    rel = path.relative_to(path.parents[3]) if len(path.parents) > 3 else path
    lines = ["## Learned estimator vs rule-based (per held-out condition)", ""]
    if evaluation is None:
        return lines + [f"not shipped: no `{rel}` in this checkout", ""]
    lines += [f"Read from the committed `{rel}` (helper E's leave-one-condition-out evaluation; mean abs "
              "error [deg] at the first distal contact, rule-based / learned, on the same held-out episodes).", ""]
    fams, folds = evaluation.get("families"), evaluation.get("folds")
    if not isinstance(fams, dict) or not isinstance(folds, list):
        lines += ["| key | value |", "|---|---|"]
        return lines + [f"| {k} | {_fmt(v)} |" for k, v in _flatten(evaluation).items()] + [""]
    lines += ["| held-out family | soft PIP | soft MCP | rigid PIP | rigid MCP | soft PIP reduction | "
              "rigid not worse | target met |", "|---|---|---|---|---|---|---|---|"]
    for f, fe in fams.items():
        v = fe.get("verdict", {})
        soft, rigid = v.get("soft", {}), v.get("rigid", {})
        lines.append(f"| {f} | {_mae(soft, 'pip')} | {_mae(soft, 'mcp')} | {_mae(rigid, 'pip')} | "
                     f"{_mae(rigid, 'mcp')} | {_pct(v.get('soft_pip_reduction'))} | {v.get('rigid_not_worse')} | "
                     f"{v.get('meets_target')} |")
    lines += ["", "| family | held out | n test | PIP | MCP | rigid/soft accuracy | learned 4-class accuracy |",
              "|---|---|---|---|---|---|---|"]
    for fold in folds:
        o = fold.get("overall", {})
        acc = f"{_pct(o.get('rigid_vs_soft_accuracy_rule_based'))} / {_pct(o.get('rigid_vs_soft_accuracy_learned'))}"
        held = fold.get("held_out")
        held = ", ".join(str(h) for h in held) if isinstance(held, (list, tuple)) else held
        lines.append(f"| {fold.get('family')} | {held} | {fold.get('n_test')} | {_mae(o, 'pip')} | "
                     f"{_mae(o, 'mcp')} | {acc} | {_pct(o.get('class_accuracy_learned'))} |")
    return lines + ["", "(Cells: rule-based / learned. A held-out stiffness has no learned class accuracy: the "
                        "model never saw the class.)", ""]


def bootstrap_note() -> str:
    return (f"Intervals: percentile bootstrap of the mean, {RESAMPLES} resamples, level {LEVEL:.0%}, "
            f"generator seed {SEED} (experiments/_compare_stats.py).")
