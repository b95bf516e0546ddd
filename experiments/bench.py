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
from typing import Any, Callable, Dict, List, Sequence, Tuple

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


# ------------------------------------------------------------------------------------------ HandGrasp
# Issue 9 item 9: HandGrasp's bare stepping, the Python plant and the compiled bank, side by side.

HAND_OBJECTS = ("cylinder_d50_rigid", "cylinder_d50_soft12")
HAND_GOALS = {"real_time_factor_min": 10.0, "layer_vs_bare_max": 1.15, "bare_us_per_tick_max": 87.0}
# the per-tick calls of TendonHandEnv.step that the breakdown times (owner attribute, method, label)
PARTS = (("arm", "set_ee_target", "ik"), ("task", "before_tick", "object_apply"),
         ("hand", "actuate", "bank_actuate"), ("sim", "step", "step"), ("hand", "sense", "bank_sense"),
         ("task", "after_tick", "task_after"))
CLOSE_S = 1.5  # s of closing before the lift (the 50 mm cylinder is wrapped by ~0.8 s)


def grasp_action(step: int, control_hz: int) -> np.ndarray:
    """The bench's HandGrasp action at control step ``step`` (12,): every PSF channel and the CMC at
    full duty (closing, opposing); the arm still for ``CLOSE_S``, then lifting at 0.5 * ee_speed."""
    a = np.zeros(12, dtype=np.float32)
    a[:6] = 1.0
    if step / control_hz >= CLOSE_S:
        a[8] = 0.5
    return a


class _Timed:
    """A callable that adds its wrapped call's wall time [s] to ``spent``."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn, self.spent, self.calls = fn, 0.0, 0
        self._clock = time.perf_counter

    def __call__(self, *args: Any, **kw: Any) -> Any:
        t0 = self._clock()
        out = self.fn(*args, **kw)
        self.spent += self._clock() - t0
        self.calls += 1
        return out


def _hand_env(obj: str, backend: str, control_hz: int):
    from envs.hand_grasp import HandGraspEnv  # the arm's URDF is only needed by this section

    return HandGraspEnv(objects=obj, jitter=0.0, bank_backend=backend, control_hz=control_hz)


def _run(env, ticks: int, timed: bool) -> Tuple[float, Dict[str, float]]:
    """Reset (seed 0) and run ``ticks`` of the bench action through ``env.step``; returns (wall time of the
    steps [s], the per-part times [s] when ``timed``: each call in :data:`PARTS` wrapped on its instance)."""
    env.reset(seed=0)
    timers: Dict[str, _Timed] = {}
    if timed:
        for owner, method, label in PARTS:
            obj = getattr(env, owner)
            timers[label] = _Timed(getattr(obj, method))
            setattr(obj, method, timers[label])
    n = ticks // env.ticks_per_step
    actions = [grasp_action(k, env.control_hz) for k in range(n)]
    step, clock = env.step, time.perf_counter
    t0 = clock()
    for a in actions:
        step(a)
    wall = clock() - t0
    return wall, {k: t.spent for k, t in timers.items()}


def _grasp_state(env) -> Dict[str, Any]:
    """What a setting must not change (accuracy reference): digit contact forces [N] (5,), PSF joint angles
    [rad] (5, 2), true tendon tensions [N] (5,), the object's lift [m]."""
    info = env._info()  # noqa: SLF001 (the bench reads ground truth, as the task's evaluate does)
    return {"digit_forces_N": env.task.digit_forces(), "q_rad": info["q"], "tension_N": info["tension_true"],
            "lift_m": info["lift"]}


def _stats(xs: Sequence[float]) -> Dict[str, float]:
    return {"min": float(np.min(xs)), "median": float(np.median(xs))}


def measure_hand_grasp(obj: str, ticks: int, repeats: int, control_hz: int = 50) -> Dict[str, Any]:
    """One object's HandGrasp timings: per repeat, interleaved, the env loop with the compiled bank and
    with the Python plant, then each again with the per-tick parts timed (module docstring). Times in us
    per 1 ms tick; the bare stepping is the time inside ``stepSimulation`` of the timed loop (the same
    motion and contacts as the env's)."""
    envs_ = {b: _hand_env(obj, b, control_hz) for b in ("c", "python")}
    wall: Dict[str, List[float]] = {f"env_{b}": [] for b in envs_}
    parts: Dict[str, Dict[str, List[float]]] = {b: {label: [] for *_, label in PARTS} | {"env_rest": []}
                                                for b in envs_}
    timed_wall: Dict[str, List[float]] = {b: [] for b in envs_}
    states = {}
    for _ in range(repeats):
        for b, env in envs_.items():
            w, _ = _run(env, ticks, timed=False)
            wall[f"env_{b}"].append(w / ticks * 1e6)
        for b, env in envs_.items():
            w, p = _run(env, ticks, timed=True)
            timed_wall[b].append(w / ticks * 1e6)
            for label, s in p.items():
                parts[b][label].append(s / ticks * 1e6)
            parts[b]["env_rest"].append((w - sum(p.values())) / ticks * 1e6)
            states[b] = _grasp_state(env)
    for env in envs_.values():
        env.close()
    us = {k: _stats(v) for k, v in wall.items()}
    breakdown = {b: {k: _stats(v) for k, v in p.items()} for b, p in parts.items()}
    for b in envs_:
        us[f"bare_in_situ_{b}"] = breakdown[b]["step"]
        layer = [s + a + n for s, a, n in zip(parts[b]["step"], parts[b]["bank_actuate"], parts[b]["bank_sense"])]
        us[f"layer_{b}"] = _stats(layer)
    ratio = {b: us[f"layer_{b}"]["median"] / us[f"bare_in_situ_{b}"]["median"] for b in envs_}
    ratio.update({f"env_{b}": us[f"env_{b}"]["median"] / us[f"bare_in_situ_{b}"]["median"] for b in envs_})
    return {"object": obj, "us_per_tick": us, "real_time_factor": {k: 1000.0 / v["min"] for k, v in us.items()},
            "breakdown_us_per_tick": breakdown, "timed_loop_us_per_tick": {b: _stats(v) for b, v in timed_wall.items()},
            "layer_vs_bare": ratio, "grasp_state": states["c"],
            "plants_agree": bool(np.array_equal(states["c"]["q_rad"], states["python"]["q_rad"]))}


def hand_grasp_report(h: Dict[str, Any]) -> List[str]:
    """Markdown lines of the HandGrasp section."""
    lines = ["# HandGrasp speed (issue 9 item 9)", "",
             f"{h['ticks']} ticks x {h['repeats']} repeats, interleaved, one core; control at {h['control_hz']} Hz; "
             f"all five PSF channels and the CMC at full duty, the arm still for {CLOSE_S} s then lifting. "
             "Times are us per 1 ms tick (min / median over the repeats); the real-time factor is from the min.",
             ""]
    for r in h["objects"]:
        u, f, o = r["us_per_tick"], r["real_time_factor"], r["layer_vs_bare"]
        lines += [f"## {r['object']}", "", "| loop | us/tick min | median | real-time factor | vs bare |",
                  "|---|---|---|---|---|"]
        for key, label, ref in (("env_c", "env.step, compiled bank", "env_c"),
                                ("env_python", "env.step, Python plant", "env_python"),
                                ("layer_c", "tendon layer + step, compiled", "c"),
                                ("layer_python", "tendon layer + step, Python", "python"),
                                ("bare_in_situ_c", "bare stepSimulation (in situ)", None)):
            ratio = f"{o[ref]:.2f}x" if ref else "1.00x"
            lines.append(f"| {label} | {u[key]['min']:.1f} | {u[key]['median']:.1f} | {f[key]:.2f}x | {ratio} |")
        lines += ["", "Per-tick breakdown (median us; `env_rest`: env.step outside the timed calls: action check, "
                  "observation, reward, info):", "", "| part | compiled | Python |", "|---|---|---|"]
        for k in r["breakdown_us_per_tick"]["c"]:
            lines.append(f"| {k} | {r['breakdown_us_per_tick']['c'][k]['median']:.1f} | "
                         f"{r['breakdown_us_per_tick']['python'][k]['median']:.1f} |")
        g = r["grasp_state"]
        lines += ["", f"End state: digit forces {np.round(g['digit_forces_N'], 2).tolist()} N, lift "
                      f"{g['lift_m'] * 1e3:.1f} mm; plants bit-identical: {r['plants_agree']}.", ""]
    lines += [f"Goals: >= {HAND_GOALS['real_time_factor_min']:g}x real time (env, compiled), tendon layer <= "
              f"{HAND_GOALS['layer_vs_bare_max']:g}x bare stepping, bare stepping <= "
              f"{HAND_GOALS['bare_us_per_tick_max']:g} us/tick.", ""]
    return lines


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
    h_ticks, h_repeats = (600, 2) if args.quick else (3000, 5)
    summary["hand_grasp"] = {"ticks": h_ticks, "repeats": h_repeats, "control_hz": 50,
                             "objects": [measure_hand_grasp(o, h_ticks, h_repeats) for o in HAND_OBJECTS],
                             "goals": HAND_GOALS}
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
    lines += [""] + hand_grasp_report(summary["hand_grasp"])
    (directory / "report.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return summary


if __name__ == "__main__":
    main()
