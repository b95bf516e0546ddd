"""Speed of the 1 kHz FingerBench loop: tendon/SEA layer against bare ``stepSimulation``.

Three loops over the same scene (one PSF module facing the rigid cylinder for an adaptive grasp), timed
in one process, one after the other, on one core:

* ``env``: the full Gymnasium ``env.step`` (sensing, tendon layer, torques, step, observation, info);
* ``layer``: the PSF layer alone (sense + actuate + stepSimulation), no Gymnasium wrapping;
* ``bare``: ``stepSimulation`` alone. Measured two ways: *in situ* (the time spent inside
  ``stepSimulation`` during the layer loop, i.e. the physics of the same moving, contacting scene) and on
  the *static* scene (no torques: the finger rests and Bullet's work per step is much smaller).

Reports physics steps/s, the real-time factor (steps/s / 1000) and the overhead ratios against the in-situ
bare stepping (the honest one: same motion, same contacts). Goals (foundation issue): >= 20x real time; layer overhead <= 2.5x bare stepping. A
benchmark, not a timed test: ratios are measured within one run so that machine noise largely cancels.

    python -m experiments.bench [--quick] [--out DIR]
"""

from __future__ import annotations

import platform
import time
from typing import Any, Callable, Dict

import numpy as np

from envs.finger_bench import FingerBenchEnv

from ._common import out_dir, parse_args, write_summary

NAME = "bench"


def _duty(k: int) -> float:
    # closes and opens the finger every 2 s so contacts come and go during the run
    return 1.0 if (k // 2000) % 2 == 0 else -1.0


def _time(fn: Callable[[int], None], steps: int, repeats: int) -> float:
    """Best-of-``repeats`` steps/s."""
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        dt = time.perf_counter() - t0
        best = max(best, steps / dt)
    return best


def measure(steps: int, repeats: int) -> Dict[str, Any]:
    env = FingerBenchEnv(obj="adaptive", stiffness="rigid")
    env.reset(seed=0)
    actions = [np.array([_duty(k)], dtype=np.float32) for k in range(steps)]

    def env_loop(n: int) -> None:
        env.reset(seed=0)
        for k in range(n):
            env.step(actions[k])

    def layer_loop(n: int) -> None:
        env.reset(seed=0)
        module, sim = env.module, env.sim
        for k in range(n):
            module.actuate(_duty(k))
            sim.step()
            module.sense()

    in_situ = {"step_s": 0.0, "steps": 0}

    def layer_loop_timing_steps(n: int) -> None:
        # the layer loop again, timing stepSimulation itself: the physics cost of the moving scene
        env.reset(seed=0)
        module, sim, clock = env.module, env.sim, time.perf_counter
        spent = 0.0
        for k in range(n):
            module.actuate(_duty(k))
            t0 = clock()
            sim.step()
            spent += clock() - t0
            module.sense()
        in_situ["step_s"], in_situ["steps"] = spent, n

    def bare_loop(n: int) -> None:
        env.reset(seed=0)
        step = env.sim.client.stepSimulation
        for _ in range(n):
            step()

    rates = {"env": _time(env_loop, steps, repeats), "layer": _time(layer_loop, steps, repeats),
             "bare_static": _time(bare_loop, steps, repeats)}
    layer_loop_timing_steps(steps)
    rates["bare_in_situ"] = in_situ["steps"] / in_situ["step_s"]
    env.close()
    return {
        "steps_per_s": rates,
        "real_time_factor": {k: v / 1000.0 for k, v in rates.items()},
        "overhead_vs_bare": {"env": rates["bare_in_situ"] / rates["env"],
                             "layer": rates["bare_in_situ"] / rates["layer"],
                             "layer_vs_static_scene": rates["bare_static"] / rates["layer"]},
    }


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "FingerBench physics steps/s with and without the tendon/SEA layer")
    directory = out_dir(args.out, NAME)
    steps, repeats = (2000, 1) if args.quick else (20000, 3)
    result = measure(steps, repeats)
    goals = {"real_time_factor_min": 20.0, "layer_overhead_max": 2.5}
    summary = {
        "experiment": NAME, "quick": args.quick, "steps": steps, "repeats": repeats,
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine()},
        **result, "goals": goals,
        "checks": {"env_at_least_20x_real_time": result["real_time_factor"]["env"] >= goals["real_time_factor_min"],
                   "layer_overhead_at_most_2_5x": result["overhead_vs_bare"]["layer"] <= goals["layer_overhead_max"]},
    }
    write_summary(directory, summary)
    r, o, f = result["steps_per_s"], result["overhead_vs_bare"], result["real_time_factor"]
    lines = ["# FingerBench speed", "",
             f"{steps} steps x best of {repeats}, one core, adaptive-grasp scene with the rigid cylinder.", "",
             "| loop | steps/s | real-time factor | overhead vs bare |", "|---|---|---|---|",
             f"| env.step | {r['env']:.0f} | {f['env']:.1f}x | {o['env']:.2f}x |",
             f"| PSF layer + stepSimulation | {r['layer']:.0f} | {f['layer']:.1f}x | {o['layer']:.2f}x |",
             f"| bare stepSimulation, in situ | {r['bare_in_situ']:.0f} | {f['bare_in_situ']:.1f}x | 1.00x |",
             f"| bare stepSimulation, static scene | {r['bare_static']:.0f} | {f['bare_static']:.1f}x | "
             f"(layer {o['layer_vs_static_scene']:.2f}x) |", "",
             "Goals: >= 20x real time, layer overhead <= 2.5x bare stepping.", ""]
    (directory / "report.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return summary


if __name__ == "__main__":
    main()
