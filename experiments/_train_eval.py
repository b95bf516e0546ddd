"""A learned FingerGrasp policy against the rule-based baseline on identical conditions and seeds (issue 11
item 6's target: match or beat the baseline's success with no more fractures).

The conditions are ``experiments.compare``'s (:func:`experiments.compare.finger_conditions`: the four
stiffnesses in turn, fragile every other four, a seeded placement in [0, 1], seed ``base + i``), on randomised
units, the env's default task (band 12-18 N, 0.5 s hold, 4 s limit), the middle finger. The learned policy runs
on its own observation options (control rate, history), the baseline as the 1 kHz device controller.

    python -m experiments._train_eval --policy rule --n 96 --out runs/eval/rule.json
    python -m experiments._train_eval --policy ppo-fingergrasp --n 96 --out runs/eval/ppo.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

ENV_ID = "TendonHand/FingerGrasp-v0"
FINGER = "middle"
# options that define the task and the object: every policy gets the condition's, never its training ones
TASK_KEYS = ("finger", "stiffness", "fragile", "placement", "randomise", "band", "hold_seconds", "max_seconds")


def episode(policy: str, cond: Dict[str, Any]) -> Dict[str, Any]:
    """One FingerGrasp episode of ``policy`` (``"rule"``, ``"rule_firmware"`` or a learned policy's name or
    folder) on one condition; returns success, fracture, success time [s], peak true tension [N]."""
    import gymnasium as gym
    import torch

    import envs  # noqa: F401  (registers the ids)
    torch.set_num_threads(1)
    task = dict(finger=FINGER, stiffness=cond["stiffness"], fragile=cond["fragile"], placement=cond["placement"],
                randomise=True)
    if policy.startswith("rule"):
        from policies.finger_grasp import RuleBasedFingerGrasp
        factory = None
        if policy == "rule_firmware":
            from firmware_port.fsm import FirmwareFingerStateMachine
            factory = FirmwareFingerStateMachine
        ctrl = RuleBasedFingerGrasp(finger=FINGER, machine_factory=factory)
        env = gym.make(ENV_ID, device_controller=ctrl, **task)
        act = ctrl.host_action
    else:
        from policies.learned import load
        pi = load(policy)
        env = gym.make(ENV_ID, **{**{k: v for k, v in pi.env_kwargs.items() if k not in TASK_KEYS}, **task})
        pi.reset()
        act = pi.predict
    obs, info = env.reset(seed=cond["seed"])
    ret, done = 0.0, False
    while not done:
        obs, r, term, trunc, info = env.step(act(obs))
        ret += float(r)
        done = term or trunc
    env.close()
    return {**cond, "success": bool(info["is_success"]), "fracture": bool(info["fracture"]),
            "success_time": info["success_time"], "peak_tension": float(info["peak_tension"]), "return": ret}


def summarise(rows: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Success and fracture rates overall and per stiffness / fragility; mean success time [s]."""
    def rates(sub: List[Dict[str, Any]]) -> Dict[str, Any]:
        times = [r["success_time"] for r in sub if r["success"]]
        return {"n": len(sub), "success": float(np.mean([r["success"] for r in sub])),
                "fracture": float(np.mean([r["fracture"] for r in sub])),
                "mean_success_time": float(np.mean(times)) if times else None,
                "mean_peak_tension": float(np.mean([r["peak_tension"] for r in sub]))}
    out = {"all": rates(rows)}
    for key in ("stiffness", "fragile"):
        for v in sorted({r[key] for r in rows}, key=str):
            out[f"{key}={v}"] = rates([r for r in rows if r[key] == v])
    return out


def evaluate(policy: str, n: int, base: int = 0) -> Dict[str, Any]:
    """``policy`` on the first ``n`` compare conditions from seed ``base``: per-episode rows and summary."""
    from experiments.compare import finger_conditions
    rows = [episode(policy, c) for c in finger_conditions(n, base)]
    return {"policy": policy, "n": n, "base": base, "summary": summarise(rows), "episodes": rows}


def main(argv: Optional[List[str]] = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments._train_eval", description=__doc__.splitlines()[0])
    ap.add_argument("--policy", required=True, help="rule, rule_firmware, or a learned policy's name / folder")
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--base", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    result = evaluate(a.policy, a.n, a.base)
    print(json.dumps(result["summary"], indent=1))
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(result, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
