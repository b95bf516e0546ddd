"""``experiments.bench``'s shared pieces: timers on the real code path, min/median statistics, and a loop
that drives a made env for a number of 1 ms ticks (resetting when an episode ends) with a driver
(:class:`experiments._soak_drivers.Driver`; the bench's are :mod:`experiments._bench_drivers`').

Times are this thread's CPU time (``time.thread_time``): the machine is shared, and wall time would count
other processes' time slices (the ``SubprocVecEnv`` section is the exception: it measures wall time).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np


def stats(xs: Sequence[float]) -> Dict[str, float]:
    """{"min", "median"} of a non-empty sequence."""
    return {"min": float(np.min(xs)), "median": float(np.median(xs))}


class Timed:
    """A callable that adds its wrapped call's thread CPU time [s] to ``acc[key]`` (a shared accumulator,
    so that the timers re-installed after a reset, which rebuilds the scene, add to the same total)."""

    def __init__(self, fn: Callable[..., Any], acc: Dict[str, float], key: str) -> None:
        self.fn, self.acc, self.key = fn, acc, key
        self._clock = time.thread_time

    def __call__(self, *args: Any, **kw: Any) -> Any:
        t0 = self._clock()
        out = self.fn(*args, **kw)
        self.acc[self.key] += self._clock() - t0
        return out


def timer_cost(calls: int = 20000) -> Dict[str, float]:
    """A :class:`Timed` wrapper's own cost [us per call]: ``inside`` (counted in the part it wraps: one clock
    read and the call of a no-op) and ``total`` (what it adds to the loop)."""
    acc = {"x": 0.0}
    t = Timed(lambda: None, acc, "x")
    t0 = time.thread_time()
    for _ in range(calls):
        t()
    total = time.thread_time() - t0
    return {"inside": acc["x"] / calls * 1e6, "total": total / calls * 1e6}


def machine_load() -> Dict[str, Any]:
    """The load average (1, 5, 15 min), the core count and the five busiest processes over the last second
    (``top``'s second frame: command and %CPU; this process included), to say what else was running during a
    measurement."""
    out: Dict[str, Any] = {"load_average": [round(x, 2) for x in os.getloadavg()], "cpus": os.cpu_count()}
    try:
        r = subprocess.run(["top", "-b", "-n", "2", "-d", "1", "-w", "200"], capture_output=True, text=True,
                           timeout=20)
        lines = r.stdout.splitlines()
        head = max(i for i, ln in enumerate(lines) if ln.lstrip().startswith("PID"))  # the second frame's table
        cols = lines[head].split()
        cpu, cmd = cols.index("%CPU"), cols.index("COMMAND")
        rows = [ln.split() for ln in lines[head + 1:] if ln.strip()]
        out["busiest"] = [f"{r[cmd]} pid {r[0]} ({r[cpu]} %)" for r in rows[:5]]
    except (OSError, subprocess.SubprocessError, ValueError, IndexError):
        out["busiest"] = []
    return out


@dataclass
class LoopResult:
    """One run of :func:`run_ticks`: the thread CPU time inside ``env.step`` [s], the ticks and env steps it
    ran, the episodes started, the per-part times [s] of the timers, and a digest of every observation (the
    bit-identity check between two code paths)."""

    step_s: float
    ticks: int
    steps: int
    episodes: int
    parts: Dict[str, float] = field(default_factory=dict)
    digest: str = ""


def run_ticks(driver, ticks: int, seed: int, install: Optional[Callable[[Any, Dict[str, float]], None]] = None,
              parts: Sequence[str] = (), after_reset: Optional[Callable[[Any], None]] = None) -> LoopResult:
    """Drive ``driver`` (an :class:`experiments._soak_drivers.Driver`) for at least ``ticks`` physics ticks from
    ``reset(seed=seed)``; an ended episode resets with the next seed (resets are not timed). ``install(env,
    acc)`` puts :class:`Timed` wrappers on the unwrapped env's instances after every reset (``acc`` has one
    key per name in ``parts``); ``after_reset(env)`` runs after every reset before the timers (e.g. a code
    path swap)."""
    env = driver.env
    u = env.unwrapped
    acc = {k: 0.0 for k in parts}
    digest = hashlib.sha256()
    clock = time.thread_time

    def start(s: int):
        obs, _ = env.reset(seed=s)
        if after_reset is not None:
            after_reset(u)
        if install is not None:
            install(u, acc)
        driver.begin(obs)
        return obs

    obs = start(seed)
    episodes, done_ticks, steps, spent = 1, 0, 0, 0.0
    while done_ticks < ticks:
        a = driver.act(obs)
        before = u.tick  # an episode can end mid-step: count the ticks the step ran
        t0 = clock()
        obs, _, terminated, truncated, _ = env.step(a)
        spent += clock() - t0
        driver.observe(obs)
        done_ticks += u.tick - before
        steps += 1
        for v in (obs.values() if isinstance(obs, dict) else (obs,)):
            digest.update(np.ascontiguousarray(v).tobytes())
        if terminated or truncated:
            obs = start(seed + episodes)
            episodes += 1
    return LoopResult(spent, done_ticks, steps, episodes, dict(acc), digest.hexdigest())


def percent(part: float, whole: float) -> float:
    """``part`` as a percentage of ``whole`` (0 when ``whole`` is 0)."""
    return 100.0 * part / whole if whole > 0 else 0.0


def rows_table(header: Sequence[str], rows: List[Sequence[Any]]) -> List[str]:
    """A markdown table."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + \
           ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
