"""``experiments.bench``'s hot-path section (issue 12 item 7): where ``env.step`` spends its time, and the
before/after of what was fixed, measured in one run.

* **Profile**: py-spy (:mod:`experiments._bench_spy`; pyinstrument, sampling every 0.2 ms, where py-spy is
  missing) over the scripted FingerGrasp and HandGrasp scenes (:mod:`experiments._bench_drivers`), only
  ``env.step``: the inclusive share of the step of each named part (the soft contact's update, apply and force
  readers; the tendon layer; ``stepSimulation``; the task's readers) and the functions with the most self time.
  pyinstrument's per-call hook inflates small functions (it gave the two-line force readers 19 % of
  FingerGrasp's step, where they cost 5 us of ~80); py-spy samples from outside the process.
* **Before/after**: the soft contact's hot path as it was (:mod:`experiments._bench_legacy`, swapped in after
  every reset) against the current :class:`envs.objects.SoftContact`, per repeat alternating which runs
  first, the same seeds; reported as the ratio legacy / current of thread CPU time per tick (min and median
  over the repeats) and whether every observation of both runs is bit for bit the same (a digest of all of
  them).
"""

from __future__ import annotations

from typing import Any, Dict, List, Sequence, Tuple

from ._bench_drivers import make_scene, soft_object
from ._bench_legacy import use_legacy
from ._bench_run import run_ticks, stats

# profile parts: label -> (function name, file name suffix); inclusive time of every frame that matches
NAMED_PARTS: Dict[str, Tuple[str, str]] = {
    "soft_contact_update": ("update", "objects.py"),
    "soft_contact_apply": ("apply", "objects.py"),
    "soft_contact_readers": ("contact_forces", "objects.py"),
    "task_before_tick": ("before_tick", "hand_grasp.py"),
    "task_after_tick": ("after_tick", "hand_grasp.py"),
    "step_simulation": ("step", "bullet_sim.py"),
    "tendon_layer_actuate": ("actuate", "tendon_bank.py"),
    "tendon_layer_sense": ("sense", "tendon_bank.py"),
    "hand_actuate": ("actuate", "hand.py"),
    "hand_sense": ("sense", "hand.py"),
    "ik": ("set_ee_target", "arm.py"),
    "action_check": ("check_action", "options.py"),
    "bench_divergence": ("_divergence", "finger_bench.py"),
    "bench_info": ("_grasp_info", "finger_grasp.py"),
    "core_observation": ("_observation", "core.py"),
    "core_divergence": ("_divergence", "core.py"),
    "task_evaluate": ("evaluate", "hand_grasp.py"),
}


def _walk(frame, visit) -> None:
    visit(frame)
    for ch in frame.children:
        _walk(ch, visit)


def _outermost(frame, name: str, suffix: str) -> float:
    """Inclusive time [s] of the outermost frames matching (name, file suffix) under ``frame``."""
    if frame.function == name and (frame.file_path or "").endswith(suffix):
        return frame.time
    return sum(_outermost(ch, name, suffix) for ch in frame.children)


def profile_scene(name: str, ticks: int, seed: int = 0) -> Dict[str, Any]:
    """pyinstrument profile of ``ticks`` ticks of ``env.step`` in scene ``name``: the step's total [s], each
    named part's share [%] and the 8 functions with the most self time [% of the step]."""
    from pyinstrument import Profiler

    driver = make_scene(name)
    driver.env.reset(seed=seed)
    prof = Profiler(interval=0.0002)
    u = driver.env.unwrapped
    step = driver.env.step

    def profiled(a):
        prof.start()
        try:
            return step(a)
        finally:
            prof.stop()

    driver.env.step = profiled  # type: ignore[method-assign]  (only the step calls are sampled)
    res = run_ticks(driver, ticks, seed)
    driver.env.close()
    root = prof.last_session.root_frame() if prof.last_session is not None else None
    if root is None:
        return {"scene": name, "ticks": res.ticks, "step_s": 0.0, "parts_percent": {}, "top_self_percent": []}
    total = root.time
    parts = {k: 100.0 * _outermost(root, fn, suf) / total for k, (fn, suf) in NAMED_PARTS.items()}
    parts = {k: v for k, v in parts.items() if v > 0.0}
    selfs: Dict[str, float] = {}

    def visit(f) -> None:
        if f.is_synthetic:  # pyinstrument's "[self]" leaves repeat their parent's self time
            return
        key = f"{f.function} ({(f.file_path or '?').split('/')[-1]})"
        selfs[key] = selfs.get(key, 0.0) + f.total_self_time

    _walk(root, visit)
    top = sorted(selfs.items(), key=lambda kv: -kv[1])[:8]
    del u
    return {"scene": name, "ticks": res.ticks, "step_s": float(total),
            "parts_percent": parts, "top_self_percent": [[k, 100.0 * v / total] for k, v in top]}


def compare_soft_contact(name: str, ticks: int, repeats: int, seed: int = 0) -> Dict[str, Any]:
    """Legacy against current soft contact in scene ``name`` (module docstring): us per tick of each, the
    per-repeat ratio legacy / current (min, median), the bit-identity of the observations, and the ticks with a
    pressing contact in each run (counted on the wrench table both versions fill: the comparison covered
    contact)."""
    cur, old = make_scene(name), make_scene(name)
    us: Dict[str, List[float]] = {"current": [], "legacy": []}
    touching: Dict[str, List[int]] = {"current": [], "legacy": []}
    ratios, same = [], True

    def hook(which: str, count: Dict[str, int]):
        def install(u) -> None:
            obj = soft_object(u)
            if which == "legacy":
                use_legacy(obj)
            sense = obj.sense

            def counting() -> None:
                sense()
                if obj.contact is not None and obj.contact._wrenches:  # noqa: SLF001 (a dict test, ~50 ns)
                    count["ticks"] += 1

            obj.sense = counting
        return install

    for r in range(repeats):
        order: Sequence[str] = ("current", "legacy") if r % 2 == 0 else ("legacy", "current")
        got = {}
        for which in order:
            count = {"ticks": 0}
            got[which] = run_ticks(cur if which == "current" else old, ticks, seed, after_reset=hook(which, count))
            us[which].append(got[which].step_s / got[which].ticks * 1e6)
            touching[which].append(count["ticks"])
        ratios.append(got["legacy"].step_s / got["current"].step_s)
        same = same and got["legacy"].digest == got["current"].digest and got["legacy"].ticks == got["current"].ticks
    swapped = soft_object(old.env.unwrapped).contact.__class__.__name__ == "LegacySoftContact"
    cur.env.close()
    old.env.close()
    return {"scene": name, "ticks": ticks, "repeats": repeats, "soft_object": swapped,
            "us_per_tick": {k: stats(v) for k, v in us.items()}, "legacy_over_current": stats(ratios),
            "bit_identical": bool(same), "contact_ticks": {k: v[0] for k, v in touching.items()},
            "contact_ticks_same_every_repeat": all(len(set(v)) == 1 for v in touching.values())}


def arm_joint_read_us(calls: int = 2000) -> float:
    """One ``Arm.joint_angles()`` [us] on HandGrasp's scene (``TendonHandEnv.step`` reads it twice per step:
    in the divergence check and in the observation)."""
    import time

    driver = make_scene("HandGrasp")
    driver.env.reset(seed=0)
    arm = driver.env.unwrapped.arm
    t0 = time.thread_time()
    for _ in range(calls):
        arm.joint_angles()
    us = (time.thread_time() - t0) / calls * 1e6
    driver.env.close()
    return us


def profile(name: str, ticks: int) -> Dict[str, Any]:
    """The scene's profile with py-spy (:mod:`experiments._bench_spy`: sampling from outside, unbiased for
    small functions) where it is installed, else with pyinstrument (:func:`profile_scene`)."""
    from ._bench_spy import py_spy, spy_scene

    if py_spy() is not None:
        return spy_scene(name, ticks, NAMED_PARTS)
    return {**profile_scene(name, ticks), "profiler": "pyinstrument 0.2 ms"}
