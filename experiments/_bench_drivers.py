"""The bench's scenes: each env made with ``gym.make`` (its registered wrappers included) and driven by a scripted,
open-loop action sequence (no device controller, no policy: the figures are the env's own cost; the rule-based
controllers' state machines would add the policy's per-tick cost to ``env.step``, 27 % of HandGrasp's step in the
profile), with the bench's options (a soft object, so that the soft contact's path is exercised where it is
pressed):

* ``FingerBench``: ``TendonHand/FingerBenchAdaptive-v1`` (rigid 50 mm cylinder, adaptive placement), full duty
  closing and opening every 2 s so contacts come and go; one 1 ms step per tick (control 1000 Hz);
* ``FingerGrasp``: ``TendonHand/FingerGrasp-v0`` with the soft12 cylinder, not fragile, full duty (free flexion,
  contact at ~0.35 s, then loading into the soft cylinder); control 50 Hz;
* ``HandGrasp``: ``TendonHand/HandGrasp-v0`` with the soft12 50 mm cylinder and ``ee_speed`` 0.25 m/s, the
  scripted grasp of :func:`experiments._bench_hand.grasp_action` (the CMC opposing, the 0.15 m descent onto the
  grasp pose, every PSF channel at full duty from 1.5 s: first contact at 1.54 s; lifting at 50 mm/s from
  2.5 s); control 50 Hz;
* ``BlindGrasp``: ``TendonHand/BlindGrasp-v0`` (its default object set, random placement by seed), the sweep:
  the open hand (fingertips 20 mm above the table) moving along the lane (+y) at 0.1 m/s; control 50 Hz.

Each driver's step counter restarts at every reset (``Driver.begin``).
"""

from __future__ import annotations

from typing import Any, Callable, Dict

import gymnasium as gym
import numpy as np

from ._bench_hand import HAND_EE_SPEED, grasp_action
from ._soak_drivers import Driver

SCENES: Dict[str, Dict[str, Any]] = {
    "FingerBench": {"id": "TendonHand/FingerBenchAdaptive-v1", "kwargs": {}},
    "FingerGrasp": {"id": "TendonHand/FingerGrasp-v0", "kwargs": {"stiffness": "soft12", "fragile": False}},
    "HandGrasp": {"id": "TendonHand/HandGrasp-v0", "kwargs": {"objects": "cylinder_d50_soft12", "ee_speed": HAND_EE_SPEED}},
    "BlindGrasp": {"id": "TendonHand/BlindGrasp-v0", "kwargs": {}},
}


def _bench_duty(k: int) -> np.ndarray:
    # closes and opens the finger every 2 s (k: 1 ms steps) so contacts come and go during the run
    return np.array([1.0 if (k // 2000) % 2 == 0 else -1.0], dtype=np.float32)


def _sweep(k: int) -> np.ndarray:
    a = np.zeros(12, dtype=np.float32)
    a[7] = 0.4  # ee_vy x ee_speed (0.25 m/s): 0.1 m/s along the lane
    return a


def _scripted(env: gym.Env, action: Callable[[int], np.ndarray]) -> Driver:
    """A driver whose ``act`` returns ``action(k)`` at the k-th step since the last reset."""
    count = {"k": 0}

    def begin(obs) -> None:
        count["k"] = 0

    def act(obs) -> np.ndarray:
        a = action(count["k"])
        count["k"] += 1
        return a

    return Driver(env, act, begin)


def make_scene(name: str) -> Driver:
    """The scene ``name`` of :data:`SCENES` with its scripted driver (module docstring)."""
    import envs  # noqa: F401  (registers the ids)

    if name not in SCENES:
        raise ValueError(f"scene must be one of {sorted(SCENES)}, got {name!r}")
    env = gym.make(SCENES[name]["id"], **SCENES[name]["kwargs"])
    if name == "FingerBench":
        return _scripted(env, _bench_duty)
    if name == "FingerGrasp":
        full = np.ones(1, dtype=np.float32)
        return _scripted(env, lambda k: full)
    if name == "HandGrasp":
        hz = env.unwrapped.control_hz
        return _scripted(env, lambda k: grasp_action(k, hz))
    return _scripted(env, _sweep)


def soft_object(u) -> Any:
    """The scene's test object (a :class:`envs.objects.SoftObject`) on an unwrapped env."""
    obj = getattr(u, "object", None)
    return obj if obj is not None else u.task.obj


def layer_parts(u) -> Dict[str, Any]:
    """The instances whose calls the layer/bare split times: ``layer`` = the tendon layer (FingerBench and
    FingerGrasp: the PSF channel's ``actuate``/``sense``; the hand envs: ``Hand.actuate``/``Hand.sense``, the five
    channels and the CMC), ``step`` = the scene's ``BulletSim.step`` (``stepSimulation``)."""
    owner = u.hand if hasattr(u, "arm") else u.module
    return {"layer": owner, "sim": u.sim}
