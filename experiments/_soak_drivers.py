"""The soak's drivers: one env of ``envs.ENV_IDS`` with random actions or with its rule-based controller
(issue 12 item 6), made through ``gym.make`` (the registered wrappers included) and driven through the env's
public API; the checker reads the ground truth of ``env.unwrapped``.

* FingerBench (and its object variants): random duty per 1 ms step, or the paper's per-finger state machine
  (:class:`policies.state_machine.FingerStateMachine`, Section III-B/C) on the raw readings, as
  :func:`experiments._harness.run_episode` drives it;
* FingerGrasp-v0: random action per 20 ms step, or :class:`policies.finger_grasp.RuleBasedFingerGrasp` as its
  device controller;
* HandGrasp-v0: random action, or :class:`experiments._controllers.RuleBasedHandGrasp` (device + host halves);
* BlindGrasp-v0: random action, or the sweep-and-grasp of :func:`experiments._blind_episode.make_policy`.
"""

from __future__ import annotations

from typing import Any, Callable, Tuple

import gymnasium as gym
import numpy as np

MODES = ("random", "rule")


def short_name(env_id: str) -> str:
    """``TendonHand/HandGrasp-v0`` -> ``HandGrasp-v0``."""
    return env_id.split("/")[-1]


def is_hand_env(env_id: str) -> bool:
    """Whether the env is the hand on the arm (a :class:`envs.core.TendonHandEnv`)."""
    return "HandGrasp" in env_id or "BlindGrasp" in env_id


class Driver:
    """An env and how to act in it: ``begin(obs)`` after each reset, ``act(obs) -> action`` before each env
    step, ``observe(obs)`` after it (a per-tick controller outside the env reads its tick there)."""

    def __init__(self, env: gym.Env, act: Callable[[Any], Any], begin: Callable[[Any], None] = lambda obs: None,
                 observe: Callable[[Any], None] = lambda obs: None) -> None:
        self.env = env
        self.act = act
        self.begin = begin
        self.observe = observe


def _bench_rule(env_id: str) -> Driver:
    from policies.finger_grasp import default_tables
    from policies.state_machine import Command, FingerStateMachine, Thresholds

    env = gym.make(env_id, observation="raw")
    raw = env.unwrapped
    tables = default_tables(raw.finger_name)
    state = {}

    def begin(obs) -> None:
        cal = raw.module.calibration
        sm = FingerStateMachine(tables, cal.slope, cal.intercept, raw.hand.motor.excursion_per_count, Thresholds())
        state["sm"] = sm
        state["duty"] = sm.step(int(obs[0]), int(obs[1]), 0, Command.START).duty

    def act(obs) -> np.ndarray:
        # the machine's duty for this tick came from the previous reading (the device's one-tick loop)
        return np.array([state["duty"]], dtype=np.float32)

    def observe(obs) -> None:
        state["duty"] = state["sm"].step(int(obs[0]), int(obs[1]), raw.tick).duty

    return Driver(env, act, begin, observe)


def make_driver(env_id: str, mode: str, seed: int) -> Driver:
    """The env ``env_id`` (made with ``gym.make``) driven by ``mode`` (``random`` or ``rule``)."""
    import envs  # noqa: F401  (registers the ids in a worker)

    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if mode == "random":
        env = gym.make(env_id)
        env.action_space.seed(seed)
        return Driver(env, lambda obs: env.action_space.sample())
    if "FingerBench" in env_id:
        return _bench_rule(env_id)
    if "FingerGrasp" in env_id:
        from policies.finger_grasp import RuleBasedFingerGrasp
        env = gym.make(env_id, device_controller=RuleBasedFingerGrasp(finger="middle"))
        zero = np.zeros(1, dtype=np.float32)
        return Driver(env, lambda obs: zero)
    if "HandGrasp" in env_id:
        from experiments._controllers import RuleBasedHandGrasp
        ctrl = RuleBasedHandGrasp(record=False)
        env = gym.make(env_id, device_controller=ctrl)
        dt = 1.0 / env.unwrapped.control_hz
        return Driver(env, lambda obs: ctrl.act(obs, dt))
    if "BlindGrasp" in env_id:
        from experiments._blind_episode import make_policy
        policy = make_policy()
        env = gym.make(env_id, device_controller=policy)
        dt = 1.0 / env.unwrapped.control_hz
        return Driver(env, lambda obs: policy.act(obs, dt))
    raise ValueError(f"no rule-based controller for {env_id!r}")


def ticks_per_step(env: gym.Env) -> int:
    """Physics ticks (1 ms) per env step: 1 for FingerBench, ``1000 / control_hz`` for the others."""
    return int(getattr(env.unwrapped, "ticks_per_step", 1))


def truth(env: gym.Env) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The true tendon-joint rates (k,) [rad/s], the arm's joint rates (6,) or (0,) [rad/s], and the base
    positions (m, 3) [m] of every body in the scene, read from ``env.unwrapped`` after a step."""
    u = env.unwrapped
    if hasattr(u, "arm"):
        qd = u.hand.bank.qd[:, :2].ravel()
        arm = u.arm.joint_velocities()
    else:
        qd = np.asarray(u.module.qd[:2] if not u.is_thumb else u.module.qd[:1], dtype=float)
        arm = np.zeros(0)
    c = u.sim.client
    pos = np.array([c.getBasePositionAndOrientation(c.getBodyUniqueId(i))[0] for i in range(c.getNumBodies())])
    return qd, arm, pos
