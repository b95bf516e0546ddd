"""``experiments.bench``'s HandGrasp section (issue 9 item 9): HandGrasp's bare stepping, the Python plant and
the compiled bank side by side, with the per-tick breakdown, and the engine settings' cost and accuracy.

**HandGrasp** (``TendonHand/HandGrasp-v0``, the hand on the arm, the table plane and one library object: the
rigid and the soft12 50 mm cylinder; the scripted grasp of :func:`grasp_action`: the CMC opposing, the hand
descending 0.15 m onto the grasp pose, every PSF channel at full duty, then lifting at 50 mm/s; control at 50 Hz). Per repeat, interleaved: ``env.step`` with the compiled bank,
with the Python plant, then each again with the per-tick calls of ``TendonHandEnv.step`` wrapped by timers
on their instances (the real code path): IK (``Arm.set_ee_target``, every 10 ticks), the object's soft
contact (``task.before_tick``), the bank (``Hand.actuate`` / ``Hand.sense``: the tendon layer),
``stepSimulation`` (the bare stepping *in situ*: the same motion and contacts), the task's after-tick (object
sense, fragility, pose read), and the rest of ``env.step`` (action check, observation, reward, info, and the
timers' own cost). Min and median over the repeats; real-time factor = 1 ms / the min per tick; the layer
ratio = (step + bank) / step. Times are this thread's CPU time (``time.thread_time``). Goals (issue 9):
>= 10x real time with all six channels, the arm and contacts; tendon layer <= 1.15x bare stepping; bare
stepping <= 87 us per tick.

**Engine settings** (HandGrasp): each candidate setting applied to the built scene, over seeds with
placement jitter: its in-situ step cost and its accuracy effect against the default run of the same seed
(digit forces at the end of closing and at the end, joint angles, lift, joint-limit excess), with a pure
reordering of the contacts as the yardstick of the grasp's own sensitivity.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Dict, List, Sequence, Tuple

import numpy as np
import pybullet as pb

# ------------------------------------------------------------------------------------------ HandGrasp
# Issue 9 item 9: HandGrasp's bare stepping, the Python plant and the compiled bank, side by side.

HAND_OBJECTS = ("cylinder_d50_rigid", "cylinder_d50_soft12")
HAND_GOALS = {"real_time_factor_min": 10.0, "layer_vs_bare_max": 1.15, "bare_us_per_tick_max": 87.0}
# the per-tick calls of TendonHandEnv.step that the breakdown times (owner attribute, method, label)
PARTS = (("arm", "set_ee_target", "ik"), ("task", "before_tick", "object_apply"),
         ("hand", "actuate", "bank_actuate"), ("sim", "step", "step"), ("hand", "sense", "bank_sense"),
         ("task", "after_tick", "task_after"))
# The scripted grasp (times from reset, s). HandGrasp starts 0.15 m above the grasp pose (envs.tasks.hand_grasp
# DESCENT: the thumb opposes in free space, then the open hand slides down over the object): the CMC opposes at
# full duty throughout, the hand descends at the ee speed (HAND_EE_SPEED: 0.15 m in 0.6 s), the fingers close
# at full duty from CLOSE_START_S and the arm lifts at 50 mm/s from LIFT_START_S. On the 50 mm soft12 cylinder the
# first contact is at 1.54 s and the cylinder is 72 mm up at 4 s (seed 0). Before issue 12 the action closed the
# hand at the start pose, 0.15 m above the object: every digit force was 0 (the grasp closed on air).
HAND_EE_SPEED = 0.25  # m/s: the arm's collaborative TCP limit (BlindGrasp's default)
DESCENT_S = (0.8, 1.4)  # s: descending between these times
CLOSE_START_S = 1.5
LIFT_START_S = 2.5
CLOSE_S = LIFT_START_S - CLOSE_START_S  # s of closing before the lift


def grasp_action(step: int, control_hz: int) -> np.ndarray:
    """The bench's scripted HandGrasp action at control step ``step`` (12,) (the timeline above), for
    ``ee_speed = HAND_EE_SPEED``."""
    t = step / control_hz
    a = np.zeros(12, dtype=np.float32)
    a[5] = 1.0  # CMC opposing
    if DESCENT_S[0] <= t < DESCENT_S[1]:
        a[8] = -1.0  # down at the ee speed
    if t >= CLOSE_START_S:
        a[:5] = 1.0
    if t >= LIFT_START_S:
        a[8] = 0.05 / HAND_EE_SPEED  # up at 50 mm/s
    return a


class _Timed:
    """A callable that adds its wrapped call's wall time [s] to ``spent``."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn, self.spent, self.calls = fn, 0.0, 0
        self._clock = time.thread_time  # CPU time: the machine is shared (module docstring)

    def __call__(self, *args: Any, **kw: Any) -> Any:
        t0 = self._clock()
        out = self.fn(*args, **kw)
        self.spent += self._clock() - t0
        self.calls += 1
        return out


def timer_cost(calls: int = 20000) -> Dict[str, float]:
    """The breakdown's own cost [us per wrapped call]: ``inside`` (counted in the part it wraps: the clock
    read and the call of a no-op) and ``total`` (what the wrapper adds to env.step)."""
    t = _Timed(lambda: None)
    t0 = time.thread_time()
    for _ in range(calls):
        t()
    total = time.thread_time() - t0
    return {"inside": t.spent / calls * 1e6, "total": total / calls * 1e6}


def _hand_env(obj: str, backend: str, control_hz: int):
    from envs.hand_grasp import HandGraspEnv  # the arm's URDF is only needed by this section

    return HandGraspEnv(objects=obj, jitter=0.0, bank_backend=backend, control_hz=control_hz,
                        ee_speed=HAND_EE_SPEED)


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
    step, clock = env.step, time.thread_time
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
    per_tick = _hand_env(obj, "c", 1000)  # control_hz=1000: the rule-based state machine's and firmware's rate
    wall: Dict[str, List[float]] = {f"env_{b}": [] for b in envs_}
    wall["env_c_control_1000hz"] = []
    parts: Dict[str, Dict[str, List[float]]] = {b: {label: [] for *_, label in PARTS} | {"env_rest": []}
                                                for b in envs_}
    timed_wall: Dict[str, List[float]] = {b: [] for b in envs_}
    states = {}
    for _ in range(repeats):
        for b, env in envs_.items():
            w, _ = _run(env, ticks, timed=False)
            wall[f"env_{b}"].append(w / ticks * 1e6)
        w, _ = _run(per_tick, ticks, timed=False)
        wall["env_c_control_1000hz"].append(w / ticks * 1e6)
        for b, env in envs_.items():
            w, p = _run(env, ticks, timed=True)
            timed_wall[b].append(w / ticks * 1e6)
            for label, s in p.items():
                parts[b][label].append(s / ticks * 1e6)
            parts[b]["env_rest"].append((w - sum(p.values())) / ticks * 1e6)
            states[b] = _grasp_state(env)
    for env in (*envs_.values(), per_tick):
        env.close()
    us = {k: _stats(v) for k, v in wall.items()}
    breakdown = {b: {k: _stats(v) for k, v in p.items()} for b, p in parts.items()}
    for b in envs_:
        us[f"bare_in_situ_{b}"] = breakdown[b]["step"]
        layer = [s + a + n for s, a, n in zip(parts[b]["step"], parts[b]["bank_actuate"], parts[b]["bank_sense"])]
        us[f"layer_{b}"] = _stats(layer)
    ratio = {b: us[f"layer_{b}"]["median"] / us[f"bare_in_situ_{b}"]["median"] for b in envs_}
    ratio.update({f"env_{b}": us[f"env_{b}"]["median"] / us[f"bare_in_situ_{b}"]["median"] for b in envs_})
    ratio["env_c_control_1000hz"] = us["env_c_control_1000hz"]["median"] / us["bare_in_situ_c"]["median"]
    return {"object": obj, "us_per_tick": us, "real_time_factor": {k: 1000.0 / v["min"] for k, v in us.items()},
            "breakdown_us_per_tick": breakdown, "timed_loop_us_per_tick": {b: _stats(v) for b, v in timed_wall.items()},
            "layer_vs_bare": ratio, "grasp_state": states["c"], "timer_us_per_call": timer_cost(),
            "plants_agree": bool(np.array_equal(states["c"]["q_rad"], states["python"]["q_rad"]))}


def hand_grasp_report(h: Dict[str, Any]) -> List[str]:
    """Markdown lines of the HandGrasp section."""
    lines = ["# HandGrasp speed (issue 9 item 9)", "",
             f"{h['ticks']} ticks x {h['repeats']} repeats, interleaved, one core; control at {h['control_hz']} Hz; "
             f"the scripted grasp (the CMC opposing, descent {DESCENT_S[0]}-{DESCENT_S[1]} s, all five PSF channels at full "
             f"duty from {CLOSE_START_S} s, lifting at 50 mm/s from {LIFT_START_S} s). "
             "Times are us per 1 ms tick (min / median over the repeats); the real-time factor is from the min.",
             ""]
    for r in h["objects"]:
        u, f, o = r["us_per_tick"], r["real_time_factor"], r["layer_vs_bare"]
        lines += [f"## {r['object']}", "", "| loop | us/tick min | median | real-time factor | vs bare |",
                  "|---|---|---|---|---|"]
        for key, label, ref in (("env_c", "env.step, compiled bank", "env_c"),
                                ("env_python", "env.step, Python plant", "env_python"),
                                ("env_c_control_1000hz", "env.step at control_hz=1000, compiled", "env_c_control_1000hz"),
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
        g, tc = r["grasp_state"], r["timer_us_per_call"]
        lines += ["", f"The timers cost {tc['inside']:.2f} us per wrapped call inside the part they time and "
                      f"{tc['total']:.2f} us in all (6 wrapped calls per tick, IK every 10th: env_rest carries the rest)."]
        lines += ["", f"End state: digit forces {np.round(g['digit_forces_N'], 2).tolist()} N, lift "
                      f"{g['lift_m'] * 1e3:.1f} mm; plants bit-identical: {r['plants_agree']}.", ""]
    lines += [f"Goals: >= {HAND_GOALS['real_time_factor_min']:g}x real time (env, compiled), tendon layer <= "
              f"{HAND_GOALS['layer_vs_bare_max']:g}x bare stepping, bare stepping <= "
              f"{HAND_GOALS['bare_us_per_tick_max']:g} us/tick.", ""]
    return lines


# --------------------------------------------------------------------------- HandGrasp engine settings
# Each setting's cost (in-situ stepSimulation and env.step per tick) and accuracy effect on the grasp,
# applied to the built scene after reset. The grasp is sensitive to the order of contacts: a pure
# reordering (``reorder``: Bullet's overlapping pairs unsorted; same physics) moves the end state by as
# much as a real change, so each setting's change is read against that spread, over several seeds.


def _each_collider(env) -> List[Tuple[int, int]]:
    c = env.sim.client
    return [(b, l) for b in (env.arm.body, env.task.obj.body, env.task.table)
            for l in range(-1, c.getNumJoints(b))]


def _processing_threshold_zero(env) -> None:
    # only touching manifold points become solver rows (Bullet's default processes every point in the
    # manifold, up to the 2 cm breaking threshold, as speculative contacts)
    c = env.sim.client
    for b, l in _each_collider(env):
        c.changeDynamics(b, l, contactProcessingThreshold=0.0)


def _table_box(env) -> None:
    # a 1.2 x 1.2 x 0.05 m box with its top at z = 0 in place of the infinite plane, whose AABB overlaps
    # every link of the arm and hand (one narrow-phase pair each per tick)
    c, task = env.sim.client, env.task
    friction = c.getDynamicsInfo(task.table, -1)[1]
    c.removeBody(task.table)
    box = c.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.6, 0.6, 0.025])
    task.table = c.createMultiBody(0.0, box, basePosition=[0.5, 0.0, -0.025])
    c.changeDynamics(task.table, -1, lateralFriction=friction)


def _object_away(env) -> None:
    # the floor: the same hand, arm and table without the object's contact rows (the object parked 5 m
    # away as a static body; the fingers close on nothing)
    c, body = env.sim.client, env.task.obj.body
    c.changeDynamics(body, -1, mass=0.0)
    c.resetBasePositionAndOrientation(body, [5.0, 5.0, 5.0], [0.0, 0.0, 0.0, 1.0])


SETTINGS: Dict[str, Tuple[str, Callable[[Any], None]]] = {
    "default": ("as built", lambda env: None),
    "reorder": ("deterministicOverlappingPairs 0 (same physics, another contact order: the spread)",
                lambda env: env.sim.client.setPhysicsEngineParameter(deterministicOverlappingPairs=0)),
    "processing_threshold_0": ("contactProcessingThreshold 0 on every collider", _processing_threshold_zero),
    "table_box": ("the table as a 50 mm box instead of a plane", _table_box),
    "iterations_15": ("15 solver iterations instead of 20",
                      lambda env: env.sim.client.setPhysicsEngineParameter(numSolverIterations=15)),
    "residual_1e-3": ("solverResidualThreshold 1e-3 instead of 1e-4",
                      lambda env: env.sim.client.setPhysicsEngineParameter(solverResidualThreshold=1e-3)),
    "no_object": ("floor, not a setting: the object parked away, no object contacts (accuracy columns n/a)",
                  _object_away),
}


def _limit_excess(env) -> float:
    """Largest excursion [rad] of a PSF joint past its URDF limits (extension stop or RoM) right now."""
    bank = env.hand.bank
    worst = 0.0
    for i, lims in enumerate(bank.limits):
        for j, (lo, hi) in enumerate(lims):
            worst = max(worst, lo - bank.q[i, j], bank.q[i, j] - hi)
    return worst


def _settings_run(env, setting: str, seed: int, ticks: int) -> Dict[str, Any]:
    env.reset(seed=seed)
    SETTINGS[setting][1](env)
    timer = _Timed(env.sim.step)
    env.sim.step = timer
    n, close = ticks // env.ticks_per_step, int(LIFT_START_S * env.control_hz)
    excess, closed = 0.0, None
    t0 = time.thread_time()
    for k in range(n):
        env.step(grasp_action(k, env.control_hz))
        excess = max(excess, _limit_excess(env))
        if k + 1 == min(close, n):  # end of closing (or of a shorter run)
            closed = env.task.digit_forces()
    wall = time.thread_time() - t0
    return {"step_us": timer.spent / ticks * 1e6, "env_us": wall / ticks * 1e6, "closed_forces": closed,
            "end": _grasp_state(env), "limit_excess_rad": excess}


def measure_settings(obj: str, seeds: Sequence[int], ticks: int) -> Dict[str, Any]:
    """Per setting: median in-situ step and env.step cost [us/tick] over the seeds, and against the default
    run of the same seed: mean |change| of the digit forces at the end of closing and at the end [N], of
    the PSF joint angles at the end [deg], of the lift [mm]; the worst joint-limit excess [deg]."""
    from envs.hand_grasp import HandGraspEnv

    env = HandGraspEnv(objects=obj, jitter=0.005, control_hz=50, ee_speed=HAND_EE_SPEED)
    runs: Dict[str, List[Dict[str, Any]]] = {s: [] for s in SETTINGS}
    for seed in seeds:
        for s in SETTINGS:  # interleaved
            runs[s].append(_settings_run(env, s, seed, ticks))
    env.close()
    out: Dict[str, Any] = {}
    for s, rs in runs.items():
        base = runs["default"]
        d_closed = [float(np.mean(np.abs(r["closed_forces"] - b["closed_forces"]))) for r, b in zip(rs, base)]
        d_end = [float(np.mean(np.abs(r["end"]["digit_forces_N"] - b["end"]["digit_forces_N"]))) for r, b in zip(rs, base)]
        d_q = [float(np.degrees(np.mean(np.abs(r["end"]["q_rad"] - b["end"]["q_rad"])))) for r, b in zip(rs, base)]
        d_lift = [abs(r["end"]["lift_m"] - b["end"]["lift_m"]) * 1e3 for r, b in zip(rs, base)]
        out[s] = {"description": SETTINGS[s][0],
                  "step_us_per_tick": float(np.median([r["step_us"] for r in rs])),
                  "env_us_per_tick": float(np.median([r["env_us"] for r in rs])),
                  "closed_force_change_N": float(np.mean(d_closed)), "end_force_change_N": float(np.mean(d_end)),
                  "end_angle_change_deg": float(np.mean(d_q)), "lift_change_mm": float(np.mean(d_lift)),
                  "mean_closed_force_N": float(np.mean([np.sum(r["closed_forces"]) for r in rs])),
                  "mean_lift_mm": float(np.mean([r["end"]["lift_m"] for r in rs]) * 1e3),
                  "limit_excess_deg": float(np.degrees(max(r["limit_excess_rad"] for r in rs)))}
    base = out["default"]
    for s in out.values():
        s["step_vs_default"] = s["step_us_per_tick"] / base["step_us_per_tick"]
        s["env_vs_default"] = s["env_us_per_tick"] / base["env_us_per_tick"]
    return {"object": obj, "seeds": list(seeds), "ticks": ticks, "settings": out}


def settings_report(rows: Sequence[Dict[str, Any]]) -> List[str]:
    lines = ["## Engine settings: cost and accuracy", "",
             "Each setting applied after reset; seeds with 5 mm placement jitter; changes are against the default "
             "run of the same seed (mean |change|); `reorder` is the spread of a pure reordering of the same "
             "physics, the yardstick for the others.", ""]
    for r in rows:
        lines += [f"### {r['object']} ({len(r['seeds'])} seeds x {r['ticks']} ticks)", "",
                  "| setting | step us/tick | vs default | env us/tick | dF closed N | dF end N | dq end deg | "
                  "d lift mm | sum F closed N | lift mm | limit excess deg |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for name, s in r["settings"].items():
            lines.append(f"| {name} | {s['step_us_per_tick']:.1f} | {s['step_vs_default']:.3f} | {s['env_us_per_tick']:.1f} | "
                         f"{s['closed_force_change_N']:.2f} | {s['end_force_change_N']:.2f} | "
                         f"{s['end_angle_change_deg']:.2f} | {s['lift_change_mm']:.2f} | {s['mean_closed_force_N']:.1f} | "
                         f"{s['mean_lift_mm']:.1f} | {s['limit_excess_deg']:.2f} |")
        lines.append("")
    lines += ["Settings: " + "; ".join(f"`{k}`: {v[0]}" for k, v in SETTINGS.items()) + ".", ""]
    return lines
