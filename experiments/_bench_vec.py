"""``experiments.bench``'s ``SubprocVecEnv`` section (issue 12 item 7): env steps/s with 1 and 2 worker
processes on this 2-core machine, and the ratio.

SB3's ``make_vec_env`` with ``SubprocVecEnv(start_method="spawn")`` and the module-prefixed id
(``envs:TendonHand/...``: a spawned worker imports ``envs`` first, which registers the ids); random actions
(``action_space.sample`` of the vector env, seeded); the vector env's auto-reset on episode end, as training
sees it. Timed in **wall** time (the workers are other processes), after a warm-up of a few steps; steps/s
counts every worker's env steps. The load average and the busiest other processes are recorded before and
after (the machine is shared: a second worker competes with whatever else runs on the two cores).
"""

from __future__ import annotations

import time
from typing import Any, Dict, List

import numpy as np

from ._bench_run import machine_load, stats


def measure_workers(env_id: str, n_envs: int, steps: int, repeats: int, seed: int = 0) -> Dict[str, Any]:
    """``repeats`` timings of ``steps`` vector steps with ``n_envs`` spawned workers: env steps/s (min,
    median) in wall time."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env(env_id, n_envs=n_envs, seed=seed, vec_env_cls=SubprocVecEnv,
                       vec_env_kwargs={"start_method": "spawn"})
    try:
        vec.action_space.seed(seed)
        vec.reset()
        actions = [np.stack([vec.action_space.sample() for _ in range(n_envs)]) for _ in range(steps)]
        for a in actions[:5]:  # warm-up: the workers' first steps
            vec.step(a)
        rates: List[float] = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for a in actions:
                vec.step(a)
            rates.append(steps * n_envs / (time.perf_counter() - t0))
    finally:
        vec.close()
    return {"n_envs": n_envs, "steps": steps, "env_steps_per_s": stats(rates)}


def measure_scaling(env_id: str, steps: int, repeats: int) -> Dict[str, Any]:
    """1 against 2 spawned workers on ``env_id`` (module docstring): each one's env steps/s and the ratio of
    the medians (2 workers / 1: 2.0 would be perfect scaling on the two cores)."""
    before = machine_load()
    one = measure_workers(env_id, 1, steps, repeats)
    two = measure_workers(env_id, 2, steps, repeats)
    after = machine_load()
    return {"env_id": env_id, "start_method": "spawn", "one_worker": one, "two_workers": two,
            "speedup_2_over_1": two["env_steps_per_s"]["median"] / one["env_steps_per_s"]["median"],
            "speedup_2_over_1_min": two["env_steps_per_s"]["min"] / one["env_steps_per_s"]["min"],
            "load_before": before, "load_after": after}


def report(rows: List[Dict[str, Any]]) -> List[str]:
    lines = ["# SubprocVecEnv scaling (2 cores, spawn, wall time)", "",
             "| env | 1 worker steps/s (min / median) | 2 workers | 2 / 1 (median) | load before -> after |",
             "|---|---|---|---|---|"]
    for r in rows:
        o, t = r["one_worker"]["env_steps_per_s"], r["two_workers"]["env_steps_per_s"]
        lines.append(f"| {r['env_id']} | {o['min']:.0f} / {o['median']:.0f} | {t['min']:.0f} / {t['median']:.0f} | "
                     f"{r['speedup_2_over_1']:.2f}x | {r['load_before']['load_average'][0]} -> "
                     f"{r['load_after']['load_average'][0]} |")
    if rows:
        lines += ["", "Busiest other processes before: " + ", ".join(rows[0]["load_before"]["busiest"]), ""]
    return lines
