"""``experiments.bench``'s per-env section (issue 12 item 7): physics steps/s and real-time factor, the tendon
layer as a ratio to bare stepping of the same scene, and env steps/s at the default control rate, for
FingerBench, FingerGrasp, HandGrasp and BlindGrasp (the scripted scenes of :mod:`experiments._bench_drivers`).

Per repeat, two loops over the same ticks from the same seed (their order alternating between repeats):

* **plain**: ``env.step`` as a user calls it (through ``gym.make``'s wrappers), nothing wrapped: physics
  steps/s = ticks / thread CPU time inside ``env.step``; real-time factor = (steps/s) / 1000 (one tick is
  1 ms of simulated time); env steps/s = env steps / that time, at the env's default ``control_hz``
  (FingerBench 1000: one tick per step; the others 50: 20 ticks per step);
* **split**: the same loop with the tendon layer's calls (the PSF channel's or the hand's ``actuate`` and
  ``sense``) and ``BulletSim.step`` wrapped by per-call timers on their instances (the real code path): each
  tick's layer time and bare-stepping time are taken in the same tick of the same loop, so the layer ratio
  ``(layer + step) / step`` compares the same scene, motion and contacts and the machine's noise falls on both
  alike. The ratio is formed per repeat; min and median over the repeats are reported.

The per-call timer cost (:func:`experiments._bench_run.timer_cost`) is reported beside: about half of it is
counted inside each part it wraps (two layer calls per tick, one step).
"""

from __future__ import annotations

from typing import Any, Dict, List

from ._bench_drivers import SCENES, layer_parts, make_scene
from ._bench_run import LoopResult, Timed, run_ticks, stats

PARTS = ("layer", "step")


def _install(u, acc: Dict[str, float]) -> None:
    """Timers on the tendon layer's two calls and on the scene's ``BulletSim.step`` (instance attributes, so
    the env's own code calls them)."""
    p = layer_parts(u)
    owner, sim = p["layer"], p["sim"]
    owner.actuate = Timed(owner.actuate, acc, "layer")
    owner.sense = Timed(owner.sense, acc, "layer")
    sim.step = Timed(sim.step, acc, "step")


def measure_scene(name: str, ticks: int, repeats: int, seed: int = 0) -> Dict[str, Any]:
    """One scene's figures (module docstring): physics steps/s, real-time factor, env steps/s (min and
    median over the repeats: the min of a rate is its slowest repeat), the per-repeat layer ratios and the
    per-tick parts [us] of the split loop."""
    driver = make_scene(name)
    u = driver.env.unwrapped
    control_hz = int(getattr(u, "control_hz", 1000))
    plain: List[LoopResult] = []
    split: List[LoopResult] = []
    run_ticks(driver, min(ticks, 100), seed, install=_install, parts=PARTS)  # warm-up (first calls, caches): not counted
    for r in range(repeats):
        for which in (("plain", "split") if r % 2 == 0 else ("split", "plain")):
            if which == "plain":
                plain.append(run_ticks(driver, ticks, seed))
            else:
                split.append(run_ticks(driver, ticks, seed, install=_install, parts=PARTS))
    episodes = plain[0].episodes
    driver.env.close()
    phys = [x.ticks / x.step_s for x in plain]
    env_steps = [x.steps / x.step_s for x in plain]
    layer_us = [x.parts["layer"] / x.ticks * 1e6 for x in split]
    step_us = [x.parts["step"] / x.ticks * 1e6 for x in split]
    split_us = [x.step_s / x.ticks * 1e6 for x in split]
    ratio = [(x.parts["layer"] + x.parts["step"]) / x.parts["step"] for x in split]
    env_vs_bare = [p.step_s / p.ticks / (s.parts["step"] / s.ticks) for p, s in zip(plain, split)]
    return {"scene": name, "env_id": SCENES[name]["id"], "options": SCENES[name]["kwargs"], "ticks": plain[0].ticks,
            "repeats": repeats, "episodes_per_repeat": episodes, "control_hz": control_hz,
            "ticks_per_step": 1000 // control_hz,
            "physics_steps_per_s": stats(phys), "real_time_factor": stats([x / 1000.0 for x in phys]),
            "env_steps_per_s": stats(env_steps),
            "bare_steps_per_s": stats([1e6 / x for x in step_us]),
            "bare_real_time_factor": stats([1e3 / x for x in step_us]),
            "us_per_tick": {"env": stats([1e6 / x for x in phys]), "split_loop": stats(split_us),
                            "layer": stats(layer_us), "step": stats(step_us)},
            "layer_vs_bare": stats(ratio), "env_vs_bare": stats(env_vs_bare),
            "same_trajectory_in_both_loops": all(p.digest == s.digest for p, s in zip(plain, split))}


def report(rows: List[Dict[str, Any]], timer: Dict[str, float]) -> List[str]:
    """Markdown lines of the per-env section."""
    lines = ["# Physics, tendon layer and env steps (issue 12 item 7)", "",
             "Scripted scenes (experiments._bench_drivers: no controller, the env's own cost); per repeat a plain loop and a split loop (layer and "
             "stepSimulation timed per call in the same ticks), alternating; thread CPU time; min / median over "
             "the repeats (a rate's min is its slowest repeat).", "",
             "| scene | ticks x repeats | physics steps/s | real-time factor | env steps/s (control Hz) | "
             "bare steps/s | layer / bare | env / bare |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p, f, e, b = r["physics_steps_per_s"], r["real_time_factor"], r["env_steps_per_s"], r["bare_steps_per_s"]
        lr, eb = r["layer_vs_bare"], r["env_vs_bare"]
        lines.append(f"| {r['scene']} | {r['ticks']} x {r['repeats']} | {p['min']:.0f} / {p['median']:.0f} | "
                     f"{f['min']:.2f}x / {f['median']:.2f}x | {e['min']:.1f} / {e['median']:.1f} ({r['control_hz']}) | "
                     f"{b['min']:.0f} / {b['median']:.0f} | {lr['min']:.3f} / {lr['median']:.3f} | "
                     f"{eb['min']:.2f} / {eb['median']:.2f} |")
    lines += ["", f"Timer cost: {timer['inside']:.2f} us per wrapped call inside the part, {timer['total']:.2f} us "
                  "in all (3 wrapped calls per tick).", ""]
    return lines
