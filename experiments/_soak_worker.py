"""One env's soak, run in its own worker process so that its resident memory is its own (issue 12 item 6).

:func:`soak_env` drives the env with random actions and with its rule-based controller
(:mod:`experiments._soak_drivers`), alternating episodes (the mode with fewer ticks goes next) until each mode
has run ``ticks`` physics ticks, resetting at every episode end. After every env step it checks

* ``nan``: every observation element, the reward and every numeric value of ``info`` (the true state) finite;
* ``space``: the observation inside ``observation_space``;
* ``tendon_speed`` / ``arm_speed``: no joint rate above :mod:`experiments._soak_bounds`' bounds, at every
  physics tick of the step (:class:`TickPeaks`: the hand envs step 20 ticks per env step, and a one-tick
  spike at an end stop shows in none of the step's other ticks);
* ``box``: every body's base inside the scene box;
* ``sim_failure``: no step truncated by a simulator failure (the env then clips its observation, so the NaN
  check alone would not see it).

RSS (``VmRSS`` of ``/proc/self/status``) is sampled through the run; ``growth`` is the end's over the
sample at the end of warm-up (``WARMUP`` of the ticks). :func:`cycle_env` then makes, resets and closes the
env ``cycles`` times and counts the PyBullet connections left open (``pybullet.getConnectionInfo`` over every
client id PyBullet can hand out) and the RSS growth over the cycles after their own warm-up.
"""

from __future__ import annotations

import gc
import math
import numbers
import time
from typing import Any, Callable, Dict, List, Optional

import numpy as np
import pybullet as pb

from ._soak_bounds import inside_box, soak_bounds
from ._soak_drivers import MODES, is_hand_env, make_driver, short_name, ticks_per_step, truth

WARMUP = 0.1  # fraction of the run (ticks or cycles) before the RSS reference sample
MAX_CLIENTS = 1024  # PyBullet's MAX_PHYSICS_CLIENTS (pybullet.c): every id it can hand out
RSS_SAMPLES = 50  # samples per run
EXAMPLES = 5  # violations kept verbatim per kind
KINDS = ("nan", "space", "tendon_speed", "arm_speed", "box", "sim_failure")
Progress = Optional[Callable[[str, int], None]]  # (env short name, ticks done since the last call)


def rss_kib() -> int:
    """This process's resident set size [KiB] (``VmRSS``)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def open_connections() -> int:
    """How many PyBullet physics clients this process has connected now."""
    return sum(pb.getConnectionInfo(physicsClientId=i)["isConnected"] for i in range(MAX_CLIENTS))


def _finite(x: Any) -> bool:
    """Whether every number in ``x`` (a number, an array, or a dict / tuple / list of them) is finite."""
    if isinstance(x, (bool, np.bool_)) or x is None or isinstance(x, str):
        return True
    if isinstance(x, numbers.Number):
        return math.isfinite(x)
    if isinstance(x, np.ndarray):
        return x.dtype.kind not in "fc" or bool(np.isfinite(x).all())
    if isinstance(x, dict):
        return all(_finite(v) for v in x.values())
    if isinstance(x, (tuple, list)):
        return all(_finite(v) for v in x)
    return True


class TickPeaks:
    """The largest joint rates of every physics tick of a hand env's step (tendon joints (k,) and arm joints
    (6,), |rad/s|), read after each tick's sense through the task's ``after_tick`` hook (the env calls it
    once per tick after the bank has read the joints: ``bank.qd`` is that tick's). :meth:`take` returns the
    maxima since the last call and starts over."""

    def __init__(self, env) -> None:
        u = env.unwrapped
        self._u = u
        self._tendon = np.zeros(0)
        self._arm = np.zeros(0)
        task = u.task
        inner = task.after_tick

        def after_tick() -> None:
            inner()
            qd = np.abs(u.hand.bank.qd[:, :2]).ravel()
            arm = np.abs(u.arm.joint_velocities())
            self._tendon = qd if self._tendon.size == 0 else np.maximum(self._tendon, qd)
            self._arm = arm if self._arm.size == 0 else np.maximum(self._arm, arm)

        task.after_tick = after_tick  # the task object persists over resets (the env rebuilds its scene)

    def take(self):
        """(tendon-joint rates (k,), arm-joint rates (6,)): the per-joint maxima since the last call [rad/s],
        or None before the first tick."""
        if self._tendon.size == 0:
            return None
        out = (self._tendon, self._arm)
        self._tendon, self._arm = np.zeros(0), np.zeros(0)
        return out


class _Tally:
    """Violation counts per kind and the first few messages of each."""

    def __init__(self) -> None:
        self.counts = {k: 0 for k in KINDS}
        self.examples: Dict[str, List[str]] = {k: [] for k in KINDS}
        self.peak = {"tendon_speed": 0.0, "arm_speed": 0.0}  # largest |rate| seen [rad/s]

    def add(self, kind: str, message: str) -> None:
        self.counts[kind] += 1
        if len(self.examples[kind]) < EXAMPLES:
            self.examples[kind].append(message)


def _check_step(env, obs, reward, info, bounds, tally: _Tally, where: str,
                peaks: Optional[TickPeaks] = None) -> None:
    """The checks after one env step (module docstring); ``peaks``: the step's per-tick joint-rate maxima
    (hand envs), else the rates of the step's last tick."""
    if not (_finite(obs) and _finite(reward) and _finite(info)):
        bad = [k for k, v in info.items() if not _finite(v)]
        tally.add("nan", f"{where}: non-finite observation/reward/info (info keys {bad})")
    if not env.observation_space.contains(obs):
        tally.add("space", f"{where}: observation outside its space")
    reason = info.get("truncation_reason", "")
    if reason.startswith("simulation diverged"):
        tally.add("sim_failure", f"{where}: {reason}")
    qd, arm, pos = truth(env)
    per_tick = peaks.take() if peaks is not None else None
    if per_tick is not None:
        qd, arm = per_tick
    peak = float(np.max(np.abs(qd))) if qd.size else 0.0
    tally.peak["tendon_speed"] = max(tally.peak["tendon_speed"], peak)
    if not peak <= bounds.tendon_speed:
        tally.add("tendon_speed", f"{where}: tendon joint rate {peak:.2f} rad/s > {bounds.tendon_speed:.2f}")
    if bounds.arm_speed is not None:
        ratio = np.abs(arm) / np.asarray(bounds.arm_speed)
        tally.peak["arm_speed"] = max(tally.peak["arm_speed"], float(np.max(np.abs(arm))))
        if not bool((ratio <= 1.0).all()):
            tally.add("arm_speed", f"{where}: arm joint rates {np.round(arm, 3).tolist()} rad/s above the bound")
    for i, p in enumerate(pos):
        if not inside_box(p, bounds.box):
            tally.add("box", f"{where}: body {i} at {np.round(p, 3).tolist()} m outside the scene box")


def soak_env(env_id: str, ticks: int, seed: int = 0, progress: Progress = None,
             checkpoint: Optional[Callable[[Dict[str, Any]], None]] = None) -> Dict[str, Any]:
    """Soak ``env_id`` for ``ticks`` physics ticks per mode (random and rule-based); see the module docstring.

    Returns a JSON-able dict: ``ticks`` / ``episodes`` / ``steps`` per mode, ``wall_s``, ``violations``
    (counts per kind), ``examples``, ``peak_rates`` [rad/s], ``bounds``, ``rss_kib`` (start, warm-up, end,
    max), ``rss_growth`` (end over warm-up - 1), ``rss_samples`` ((ticks, KiB) pairs). ``checkpoint`` gets the
    same dict so far (``partial`` True) at every RSS sample, so that an interrupted soak leaves its figures."""
    name = short_name(env_id)
    bounds = soak_bounds(is_hand_env(env_id))
    drivers = {m: make_driver(env_id, m, seed + k) for k, m in enumerate(MODES)}
    peaks = {m: TickPeaks(d.env) if is_hand_env(env_id) else None for m, d in drivers.items()}
    done = {m: 0 for m in MODES}
    episodes = {m: 0 for m in MODES}
    steps = {m: 0 for m in MODES}
    tally = _Tally()
    rss_start = rss_kib()
    every = max(1, 2 * ticks // RSS_SAMPLES)
    samples: List[List[int]] = []
    warm_rss: Optional[int] = None
    next_sample, reported = 0, 0
    t0 = time.perf_counter()
    while min(done.values()) < ticks:
        mode = min(MODES, key=lambda m: done[m])
        d = drivers[mode]
        obs, info = d.env.reset(seed=seed + 1000 * episodes[mode] + (0 if mode == "random" else 1))
        d.begin(obs)
        if peaks[mode] is not None:
            peaks[mode].take()  # the reset's ticks (none in a step) are not the first step's
        _check_step(d.env, obs, 0.0, info, bounds, tally, f"{mode} ep {episodes[mode]} reset")
        per = ticks_per_step(d.env)
        while True:
            obs, reward, term, trunc, info = d.env.step(d.act(obs))
            d.observe(obs)
            done[mode] += per
            steps[mode] += 1
            _check_step(d.env, obs, reward, info, bounds, tally, f"{mode} ep {episodes[mode]} tick {info['tick']}",
                        peaks[mode])
            total = done["random"] + done["rule"]
            if total >= next_sample:
                samples.append([total, rss_kib()])
                if warm_rss is None and total >= WARMUP * 2 * ticks:
                    warm_rss = samples[-1][1]
                next_sample += every
                if checkpoint is not None:
                    checkpoint(_result(env_id, done, episodes, steps, time.perf_counter() - t0, tally, bounds,
                                       rss_start, warm_rss, samples[-1][1], samples, partial=True))
            if progress is not None and total - reported >= 10_000:
                progress(name, total - reported)
                reported = total
            if term or trunc or done[mode] >= ticks:
                break
        episodes[mode] += 1
    wall = time.perf_counter() - t0
    gc.collect()
    rss_end = rss_kib()  # with the envs still open: what a long run holds
    samples.append([done["random"] + done["rule"], rss_end])
    for d in drivers.values():
        d.env.close()
    total = done["random"] + done["rule"]
    if progress is not None and total > reported:
        progress(name, total - reported)
    return _result(env_id, done, episodes, steps, wall, tally, bounds, rss_start, warm_rss, rss_end, samples)


def _result(env_id: str, done, episodes, steps, wall: float, tally: _Tally, bounds, rss_start: int,
            warm_rss: Optional[int], rss_end: int, samples: List[List[int]], partial: bool = False) -> Dict[str, Any]:
    """:func:`soak_env`'s JSON-able result (``partial``: a checkpoint of a run still going)."""
    warm_rss = warm_rss if warm_rss is not None else samples[0][1]
    total = sum(done.values())
    return {"env": env_id, "partial": partial, "ticks": dict(done), "episodes": dict(episodes), "steps": dict(steps),
            "wall_s": wall, "ticks_per_s": total / max(wall, 1e-9), "violations": dict(tally.counts),
            "examples": {k: list(v) for k, v in tally.examples.items()}, "peak_rates": dict(tally.peak),
            "bounds": {"tendon_speed": bounds.tendon_speed, "r_min": bounds.r_min,
                       "arm_speed": bounds.arm_speed, "box": bounds.box},
            "rss_kib": {"start": rss_start, "warmup": warm_rss, "end": rss_end,
                        "max": max(s[1] for s in samples)},
            "rss_growth": rss_end / warm_rss - 1.0, "rss_samples": [list(x) for x in samples]}


def cycle_env(env_id: str, cycles: int, seed: int = 0) -> Dict[str, Any]:
    """Make (``gym.make``), reset and close ``env_id`` ``cycles`` times: the PyBullet connections open before
    and after, and the RSS [KiB] after warm-up (``WARMUP`` of the cycles) and at the end."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids in a worker)

    gc.collect()
    before = open_connections()
    warm_at = max(1, int(WARMUP * cycles))
    warm_rss: Optional[int] = None
    t0 = time.perf_counter()
    for i in range(cycles):
        env = gym.make(env_id)
        env.reset(seed=seed + i)
        env.close()
        if i + 1 == warm_at:
            gc.collect()
            warm_rss = rss_kib()
    wall = time.perf_counter() - t0
    del env
    gc.collect()
    after = open_connections()
    end = rss_kib()
    warm_rss = warm_rss if warm_rss is not None else end
    return {"env": env_id, "cycles": cycles, "wall_s": wall, "connections_before": before,
            "connections_after": after, "open_connections": after - before,
            "rss_kib": {"warmup": warm_rss, "end": end}, "rss_growth": end / warm_rss - 1.0}
