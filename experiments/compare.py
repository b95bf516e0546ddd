"""Learned policies beside the rule-based baseline, on equal terms (issue 11 items 5-6).

For each of ``TendonHand/FingerGrasp-v0``, ``HandGrasp-v0`` and ``BlindGrasp-v0`` one list of conditions
(object or FingerGrasp condition, seed) runs under every policy row: the rule-based controller (the paper's
algorithm: Python golden model, and the C firmware in the loop), each shipped learned policy of that env
(:func:`policies.learned.available`; an expected one that is not shipped is listed as such) and a random
policy as the floor (:mod:`experiments._compare_trials`). Metrics per row (success, fracture rate,
recognition accuracy where the policy gives estimates, time to success, peak tension) with percentile
bootstrap 95 % intervals (:mod:`experiments._compare_report`), and the learned estimator's per-condition
comparison read from the committed ``policies/models/estimator/evaluation.json``.

Sizes (trials per policy row; random and learned policies run to the env's time limit): see
:data:`FULL` and :data:`QUICK`. ``--quick`` runs two conditions per env with episodes capped at
:data:`QUICK_CAP_S` (what the tests use; the rule-based hand grasps do not finish inside the cap).

    python -m experiments.compare [--quick] [--out DIR] [--envs finger,hand,blind] [--workers K]
                                  [--backend process|ray] [--address ADDR] [--trials N] [--seed BASE]

Output ``DIR/compare/``: ``report.md`` (the tables), ``summary.json`` (every trial, the metrics and
intervals, the sizes, the estimator evaluation), ``bars_<env>.png`` (bar plots with interval whiskers).
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ._backend import BACKENDS, run_trials
from ._compare_report import (ENV_TITLES, bar_plot, bootstrap_note, estimator_lines, read_estimator_evaluation,
                              row_metrics, table_lines)
from ._compare_stats import LEVEL, RESAMPLES, SEED
from ._compare_trials import ENVS, LEARNED_PREFIX, RANDOM, CompareSpec, run_compare_trial

NAME = "compare"
ENV_ORDER = ("finger", "hand", "blind")
# the learned policy each env is expected to ship (issue 11 item 3); others found by env id are added
EXPECTED_LEARNED = {"finger": "ppo-fingergrasp", "hand": "ppo-handgrasp", "blind": "ppo-blindgrasp"}
RULE_ROWS = {"rule_python": "rule-based (Python)", "rule_firmware": "rule-based (firmware SIL)"}
CONDITION_SEED = 11  # the FingerGrasp placements' generator: default_rng((CONDITION_SEED, BASE))
# The full run, sized for <= ~15 min on 2 workers (module docstring of the report; README of the issue):
# FingerGrasp: 4 stiffnesses x 2 fragilities x 4 placements; HandGrasp: two geometries x two stiffnesses of
# the blind-grasp set and the fragile ketchup bottle (15 N per-contact damage threshold; the paper cup, tried
# first, is never grasped by the baseline: 0/3, no READY in 12 s), 3 seeds each (leave-one-out recognition
# needs >= 2 other grasps of an object); BlindGrasp: the 50 mm cylinder rigid and soft3, the rigid 65 mm
# sphere, 3 seeds each: 224 trials, 1763 s of simulated time (random and learned rows run to the time limit
# but for early terminations), i.e. 14.7 min at 1 simulated s per worker-second on 2 workers. Measured with
# every row (main 0248cbc): 5.5 min at load average ~1 (2.75 simulated s per worker-second), 8.4 min at load
# 3-4; the rule-based and random rows alone took 13.1 min at load 6-10 (0.5-0.8 s/s in the hand envs).
FULL: Dict[str, Dict[str, Any]] = {
    "finger": {"trials": 32},
    "hand": {"objects": ("cylinder_d50_rigid", "cylinder_d50_soft3", "sphere_d65_rigid", "sphere_d65_soft6",
                         "ketchup_bottle"), "trials": 3},
    "blind": {"objects": ("cylinder_d50_rigid", "cylinder_d50_soft3", "sphere_d65_rigid"), "trials": 3},
}
QUICK: Dict[str, Dict[str, Any]] = {
    "finger": {"trials": 2},
    "hand": {"objects": ("cylinder_d50_rigid", "sphere_d65_soft6"), "trials": 1},
    "blind": {"objects": ("cylinder_d50_rigid", "sphere_d65_rigid"), "trials": 1},
}
QUICK_CAP_S = {"finger": 1.0, "hand": 1.5, "blind": 1.5}  # s of simulated time per quick episode
RECOGNITION_NOTE = {
    "finger": "Recognition here: the rigidity evaluation's rigid/soft verdict against the material (no verdict "
              "counts as wrong; n/a when no trial reached one). Time to success ends with the 0.5 s hold in the "
              "band; peak tension is the true one.",
    "hand": "Recognition: geometry and stiffness both right, two-stage k-NN (k = 3) fitted on the row's other "
            "grasps (leave-one-out); a grasp without a feature counts as wrong. Time to success ends with the "
            "2 s hold; peak tension is the calibrated 1 kHz sensor's, any channel.",
}
RECOGNITION_NOTE["blind"] = RECOGNITION_NOTE["hand"]
ENV_LIMIT_S = {"finger": 4.0, "hand": 12.0, "blind": 45.0}  # the envs' own max_seconds (for the report)


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog=f"python -m experiments.{NAME}", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two conditions per env, episodes capped (the tests)")
    ap.add_argument("--out", type=Path, default=Path("out"), help="output root (default ./out)")
    ap.add_argument("--envs", default=",".join(ENV_ORDER), help="comma-separated subset of finger,hand,blind")
    ap.add_argument("--workers", type=int, default=2, help="trials at once (default 2; 1 runs in-process)")
    ap.add_argument("--backend", default="process", choices=BACKENDS)
    ap.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    ap.add_argument("--trials", type=int, default=None,
                    help="FingerGrasp conditions / hand-env seeds per object (default: FULL's, QUICK's)")
    ap.add_argument("--seed", type=int, default=0, help="base seed BASE of every condition (default 0)")
    a = ap.parse_args(argv)
    envs = [e.strip() for e in a.envs.split(",") if e.strip()]
    bad = [e for e in envs if e not in ENVS]
    if bad or not envs:
        ap.error(f"--envs: unknown {bad}; choose from {list(ENV_ORDER)}")
    a.envs = [e for e in ENV_ORDER if e in envs]
    if a.trials is not None and a.trials < 1:
        ap.error("--trials must be >= 1")
    return a


# ------------------------------------------------------------------------------------------ conditions
def finger_conditions(n: int, base: int) -> List[Dict[str, Any]]:
    """``n`` FingerGrasp conditions: stiffness cycling through the four materials, fragility alternating
    every four, placement uniform in [0, 1] from a seeded generator (3 decimals); seed ``base + i``."""
    from envs.finger_grasp import STIFFNESSES
    rng = np.random.default_rng((CONDITION_SEED, int(base)))
    out = []
    for i in range(n):
        s, fragile = STIFFNESSES[i % len(STIFFNESSES)], bool((i // len(STIFFNESSES)) % 2)
        p = round(float(rng.uniform()), 3)
        out.append({"object": f"{s}-{'fragile' if fragile else 'sturdy'}-p{p:.3f}", "seed": base + i,
                    "stiffness": s, "fragile": fragile, "placement": p})
    return out


def conditions(env: str, size: Dict[str, Any], trials: int, base: int) -> List[Dict[str, Any]]:
    """The env's condition list (identical for every policy row)."""
    if env == "finger":
        return finger_conditions(trials, base)
    return [{"object": o, "seed": base + i} for o in size["objects"] for i in range(trials)]


# ------------------------------------------------------------------------------------------ policy rows
def learned_rows(env: str) -> Dict[str, Dict[str, Any]]:
    """The env's learned rows: every shipped policy trained on its id, and the expected one as "not shipped"
    when it is missing (or "load failed: ..." when it does not load). Never raises."""
    rows: Dict[str, Dict[str, Any]] = {}
    try:
        from policies import learned
        names = list(learned.available())
    except Exception as err:  # policies.learned not there (yet) or broken: every learned row not shipped
        names, learned = [], None
        reason = f"{type(err).__name__}: {err}"
    else:
        reason = None
    for n in names:
        try:
            p = learned.load(n)
        except Exception as err:
            if n == EXPECTED_LEARNED[env]:
                rows[n] = {"status": f"load failed: {type(err).__name__}", "error": str(err)}
            continue
        if p.env_id == ENVS[env]:
            kw = {k: v if isinstance(v, (str, int, float, bool, list, tuple, dict, type(None))) else repr(v)
                  for k, v in dict(p.env_kwargs or {}).items()}
            rows[n] = {"status": "ok", "policy": LEARNED_PREFIX + n, "algo": p.algo, "trained_env_kwargs": kw}
    if EXPECTED_LEARNED[env] not in rows:
        rows[EXPECTED_LEARNED[env]] = {"status": "not shipped", **({"error": reason} if reason else {})}
    return rows


def policy_rows(env: str) -> Dict[str, Dict[str, Any]]:
    """The env's rows in table order: rule-based Python, firmware, the learned ones, random."""
    rows: Dict[str, Dict[str, Any]] = {}
    rule_ok = env != "finger" or importlib.util.find_spec("policies.finger_grasp") is not None
    for key, title in RULE_ROWS.items():
        rows[title] = {"status": "ok", "policy": key} if rule_ok else {"status": "not available"}
    rows.update(learned_rows(env))
    rows["random"] = {"status": "ok", "policy": RANDOM}
    return rows


def make_specs(env: str, conds: Sequence[Dict[str, Any]], policy: str, cap: Optional[float]) -> List[CompareSpec]:
    return [CompareSpec(env, policy, c["object"], c["seed"], c.get("stiffness"), c.get("fragile"),
                        c.get("placement"), cap) for c in conds]


# ------------------------------------------------------------------------------------------------ main
def main(argv: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    a = parse_args(argv)
    from ._common import out_dir, write_summary
    sizes = QUICK if a.quick else FULL
    t0 = time.time()
    plan: Dict[str, Dict[str, Any]] = {}
    specs: List[CompareSpec] = []
    for env in a.envs:
        trials = a.trials or sizes[env]["trials"]
        conds = conditions(env, sizes[env], trials, a.seed)
        cap = QUICK_CAP_S[env] if a.quick else None
        rows = policy_rows(env)
        for row in rows.values():
            if row["status"] == "ok":
                row["specs"] = make_specs(env, conds, row["policy"], cap)
                specs += row["specs"]
        plan[env] = {"conds": conds, "rows": rows, "cap": cap, "trials": trials}
    # longest episodes first, so that the pool's last trials are short ones
    order = sorted(range(len(specs)), key=lambda i: -ENV_LIMIT_S[specs[i].env])
    results = run_trials([specs[i] for i in order], backend=a.backend, workers=a.workers, address=a.address,
                         desc=NAME, fn=run_compare_trial)
    by_key = {specs[i].key(): r.summary for i, r in zip(order, results)}
    summary: Dict[str, Any] = {
        "quick": a.quick, "seed": a.seed, "workers": a.workers, "backend": a.backend,
        "bootstrap": {"method": "percentile", "resamples": RESAMPLES, "level": LEVEL, "seed": SEED},
        "sizes": {}, "envs": {}}
    lines = [f"# Learned policies beside the rule-based baseline{' (quick)' if a.quick else ''}", "",
             bootstrap_note(), ""]
    d = out_dir(a.out, NAME)
    for env in a.envs:
        p = plan[env]
        size = {"trials_per_policy": len(p["conds"]),
                "episode_limit_s": p["cap"] if p["cap"] is not None else ENV_LIMIT_S[env]}
        if env == "finger":
            size["conditions"] = "4 stiffnesses x 2 fragilities, random placement"
        else:
            size.update(objects=list(sizes[env]["objects"]), trials_per_object=p["trials"])
        summary["sizes"][env] = size
        env_rows: Dict[str, Any] = {}
        for name, row in p["rows"].items():
            out = {k: v for k, v in row.items() if k != "specs"}
            if row["status"] == "ok":
                trials = [by_key[s.key()] for s in row["specs"]]
                recognises = row["policy"] in RULE_ROWS
                out.update(n=len(trials), metrics=row_metrics(trials, recognises), trials=trials,
                           conditions=[[t["object"], t["seed"]] for t in trials],
                           simulated_s=sum(t["episode_s"] for t in trials),
                           worker_wall_s=sum(t["wall_s"] for t in trials))
            env_rows[name] = out
        es = {"env_id": ENVS[env], "conditions": [[c["object"], c["seed"]] for c in p["conds"]], "rows": env_rows}
        summary["envs"][env] = es
        bar_plot(env, es, d / f"bars_{env}.png")
        lines += [f"## {ENV_TITLES[env]}", "",
                  f"{size['trials_per_policy']} trials per policy (the same conditions and seeds in every row), "
                  f"episodes up to {size['episode_limit_s']:g} s of simulated time"
                  + (f"; objects {', '.join(size['objects'])}, {p['trials']} seeds each." if env != "finger"
                     else f"; {size['conditions']}."), ""]
        lines += table_lines(es) + ["", RECOGNITION_NOTE[env], "", f"![bars](bars_{env}.png)", ""]
    evaluation = read_estimator_evaluation()
    summary["estimator"] = evaluation
    lines += estimator_lines(evaluation)
    summary["wall_s"] = time.time() - t0
    sim = sum(r.get("simulated_s", 0.0) for es in summary["envs"].values() for r in es["rows"].values())
    work = sum(r.get("worker_wall_s", 0.0) for es in summary["envs"].values() for r in es["rows"].values())
    summary["simulated_s"], summary["worker_wall_s"] = sim, work
    lines.append(f"Wall time {summary['wall_s'] / 60:.1f} min on {a.workers} worker(s), backend {a.backend}: "
                 f"{sim:.0f} s simulated in {work:.0f} worker-seconds ({sim / max(work, 1e-9):.2f} simulated s per "
                 f"worker-second).")
    (d / "report.md").write_text("\n".join(lines) + "\n")
    write_summary(d, summary)
    print("\n".join(lines))
    return summary


if __name__ == "__main__":
    main()
