"""The bench's scenes: each env made with ``gym.make`` (its registered wrappers included) and driven by its
rule-based controller, as :func:`experiments._soak_drivers.make_driver` drives it, with the bench's options
(the object, so that the soft contact's path is exercised where the env has one):

* ``FingerBench``: ``TendonHand/FingerBenchAdaptive-v1`` (rigid 50 mm cylinder, adaptive placement), the
  paper's per-finger state machine on the raw readings, one 1 ms step per tick (control 1000 Hz);
* ``FingerGrasp``: ``TendonHand/FingerGrasp-v0`` with the soft12 cylinder, not fragile, the rule-based device
  controller (:class:`policies.finger_grasp.RuleBasedFingerGrasp`), control 50 Hz;
* ``HandGrasp``: ``TendonHand/HandGrasp-v0`` with the soft12 50 mm cylinder, the rule-based hand grasp
  (:class:`experiments._controllers.RuleBasedHandGrasp`: device and host halves), control 50 Hz;
* ``BlindGrasp``: ``TendonHand/BlindGrasp-v0`` (its default object set, random placement by seed), the
  sweep-and-grasp policy (:func:`experiments._blind_episode.make_policy`), control 50 Hz.
"""

from __future__ import annotations

from typing import Any, Dict

import gymnasium as gym
import numpy as np

from ._soak_drivers import Driver, _bench_rule

SCENES: Dict[str, Dict[str, Any]] = {
    "FingerBench": {"id": "TendonHand/FingerBenchAdaptive-v1", "kwargs": {}},
    "FingerGrasp": {"id": "TendonHand/FingerGrasp-v0", "kwargs": {"stiffness": "soft12", "fragile": False}},
    "HandGrasp": {"id": "TendonHand/HandGrasp-v0", "kwargs": {"objects": "cylinder_d50_soft12"}},
    "BlindGrasp": {"id": "TendonHand/BlindGrasp-v0", "kwargs": {}},
}


def make_scene(name: str) -> Driver:
    """The scene ``name`` of :data:`SCENES` with its rule-based driver (module docstring)."""
    import envs  # noqa: F401  (registers the ids)

    spec = SCENES[name]
    env_id, kw = spec["id"], dict(spec["kwargs"])
    if name == "FingerBench":
        return _bench_rule(env_id)
    if name == "FingerGrasp":
        from policies.finger_grasp import RuleBasedFingerGrasp

        env = gym.make(env_id, device_controller=RuleBasedFingerGrasp(finger="middle"), **kw)
        zero = np.zeros(1, dtype=np.float32)
        return Driver(env, lambda obs: zero)
    if name == "HandGrasp":
        from ._controllers import RuleBasedHandGrasp

        ctrl = RuleBasedHandGrasp(record=False)
        env = gym.make(env_id, device_controller=ctrl, **kw)
        dt = 1.0 / env.unwrapped.control_hz
        return Driver(env, lambda obs: ctrl.act(obs, dt))
    if name == "BlindGrasp":
        from ._blind_episode import make_policy

        policy = make_policy()
        env = gym.make(env_id, device_controller=policy, **kw)
        dt = 1.0 / env.unwrapped.control_hz
        return Driver(env, lambda obs: policy.act(obs, dt))
    raise ValueError(f"scene must be one of {sorted(SCENES)}, got {name!r}")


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
