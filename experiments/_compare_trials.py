"""One trial of the comparison (issue 11 item 5): a policy on one env, one object, one seed, through the env's
public API only (DESIGN.md "The hand on the arm").

A trial is a pure function of its :class:`CompareSpec` (plain data: it crosses process and Ray boundaries),
so every policy row of an env runs the *same* list of specs apart from the ``policy`` field: identical
objects, seeds and unit randomisation (``randomise=True``, the env's reset seeded with ``seed``).

Policies (``spec.policy``):

* ``rule_python`` / ``rule_firmware``: the paper's rule-based controller, its Python golden model or the C
  firmware in the loop (SIL): FingerGrasp :class:`policies.finger_grasp.RuleBasedFingerGrasp` (the per-finger
  state machine as the device controller), HandGrasp :class:`experiments._controllers.RuleBasedHandGrasp`
  (run by :func:`experiments._controllers.run_episode`), BlindGrasp the sweep-and-grasp
  (:func:`experiments._blind_episode.blind_trial`);
* ``random``: uniform actions in the action box from a generator seeded with ``(RANDOM_SEED, spec.seed)``,
  the floor;
* ``learned:<name>``: a shipped policy (:func:`policies.learned.load`) on its own env options (control rate,
  observation, history) with the trial's object and randomisation laid over them.

The returned summary (``TrialResult.summary``; ``arrays`` is empty) holds:

==================  ======================================================================================
key                 meaning
==================  ======================================================================================
env, policy,        the spec's fields
object, seed
success, fracture   the task's ``is_success`` / ``fracture`` at the end of the episode
success_s           time from reset to the success [s]: FingerGrasp ``info["success_time"]`` (the end of the
                    hold), the hand envs the time the task declared success (the end of the 2 s hold);
                    ``None`` without a success
peak_tension_N      FingerGrasp: the env's true ``peak_tension``; hand envs: the largest calibrated 1 kHz
                    sensor tension of any channel over the episode (the observation's, eq. (3))
episode_s           simulated duration [s]
wall_s              wall time of the trial [s] (for sizing runs; depends on the machine's load)
category, material  the object's geometry category and stiffness law (recognition labels; FingerGrasp: the
                    cylinder and the env's ``stiffness``)
features            the rule-based grasp's recognition feature (:data:`policies.recognition.FEATURES`), or
                    ``None`` (no READY, a finger without an estimate, or a policy without estimates)
rigid_verdict       FingerGrasp rule-based only: the rigidity evaluation's verdict at the end (1 rigid,
                    0 soft, -1 none reached; ``Estimates.rigid``)
==================  ======================================================================================
"""

from __future__ import annotations

import functools
import time
from dataclasses import asdict, dataclass
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from experiments._blind_trial import TrialResult

ENVS = {"finger": "TendonHand/FingerGrasp-v0", "hand": "TendonHand/HandGrasp-v0",
        "blind": "TendonHand/BlindGrasp-v0"}
RULE_POLICIES = ("rule_python", "rule_firmware")
RANDOM = "random"
LEARNED_PREFIX = "learned:"
FINGER = "middle"  # the FingerGrasp channel of every row (the env's default)
# env options that define the task or the controller, not how a policy sees and acts: the compare's own
TASK_KEYS = ("device_controller", "finger", "band", "hold_seconds", "max_seconds", "reward", "stiffness",
             "fragile", "placement", "objects", "jitter", "approach_gap", "area", "randomise")
RANDOM_SEED = 20261211  # the random policy's generator: default_rng((RANDOM_SEED, spec.seed))


@dataclass(frozen=True)
class CompareSpec:
    """One trial. ``object``: a library entry (hand envs) or the FingerGrasp condition's label;
    ``stiffness`` / ``fragile`` / ``placement``: the FingerGrasp condition (None for the hand envs);
    ``max_seconds``: a cap on the simulated episode [s] below the env's own limit (``--quick``), or None."""

    env: str
    policy: str
    object: str
    seed: int
    stiffness: Optional[str] = None
    fragile: Optional[bool] = None
    placement: Optional[float] = None
    max_seconds: Optional[float] = None

    def key(self) -> str:
        """A unique, file-name-safe key (the backend names a failing trial by it)."""
        return f"{self.env}_{self.policy.replace(':', '-')}_{self.object}_s{self.seed}"

    def condition(self) -> Tuple[str, int]:
        """What must be identical across the policy rows of an env: (object, seed)."""
        return self.object, self.seed

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)


# ---------------------------------------------------------------------------------------------- policies
def _random_act(space, seed: int) -> Callable[[Any], np.ndarray]:
    """Uniform actions in the action box ``space`` from a generator seeded with (RANDOM_SEED, seed)."""
    rng = np.random.default_rng((RANDOM_SEED, int(seed)))
    lo, hi = space.low.astype(np.float64), space.high.astype(np.float64)
    return lambda obs: rng.uniform(lo, hi).astype(np.float32)


@functools.lru_cache(maxsize=None)
def _learned(name: str):
    """The loaded policy, once per worker process (its trials reuse it; ``reset()`` starts each episode)."""
    import torch
    torch.set_num_threads(1)  # the policy's forward pass: one thread per worker on a shared machine
    from policies.learned import load
    return load(name)


def _env_kwargs(spec: CompareSpec, base: Dict[str, Any]) -> Dict[str, Any]:
    """``base`` (a learned policy's own env options, or {}) with the trial's object, randomisation and task
    laid over it: every row of an env sees the same objects, randomised units and task constants (band,
    hold, time limit, finger, object placement at the envs' defaults); a learned policy keeps only how it
    observes and acts (control rate, observation, history)."""
    kw = {k: v for k, v in base.items() if k not in TASK_KEYS}
    kw["randomise"] = True
    if spec.env == "finger":
        kw.update(finger=FINGER, stiffness=spec.stiffness, fragile=spec.fragile, placement=spec.placement)
    else:
        kw["objects"] = spec.object
    return kw


def _limit(env, spec: CompareSpec) -> Optional[int]:
    """The step cap of ``spec.max_seconds`` at the env's control rate (None: the env's own limit)."""
    return None if spec.max_seconds is None else max(1, int(round(spec.max_seconds * env.control_hz)))


# ---------------------------------------------------------------------------------------------- episodes
def _peak_sensor(env, obs: Dict[str, np.ndarray]) -> float:
    """The largest calibrated tension [N] among the 1 kHz samples of a hand env's step (raw codes through the
    unit's calibration, eq. (3), when the observation is raw)."""
    t = obs["tension"]
    if env.observation_mode == "raw":
        t = env.calibration.tension(np.asarray(t, dtype=np.int64))
    return float(np.max(t))


def _host_episode(env, act: Callable[[Any], np.ndarray], spec: CompareSpec) -> Dict[str, Any]:
    """One episode with a host-only policy (random or learned): until termination, truncation or the cap."""
    obs, info = env.reset(seed=spec.seed)
    limit = _limit(env, spec)
    hand = spec.env != "finger"
    peak, steps = 0.0, 0
    while True:
        obs, _, term, trunc, info = env.step(act(obs))
        steps += 1
        if hand:
            peak = max(peak, _peak_sensor(env, obs))
        if term or trunc or (limit is not None and steps >= limit):
            break
    # FingerGrasp's peak is the env's own (true) one, read by _summary
    return _summary(spec, info, peak, None)


def _success_s(spec: CompareSpec, info: Dict[str, Any]) -> Optional[float]:
    if not info["is_success"]:
        return None
    if spec.env == "finger":
        return float(info["success_time"])
    return float(info["time"])  # the hand tasks terminate on the step that completes the hold


def _summary(spec: CompareSpec, info: Dict[str, Any], peak: float, features) -> Dict[str, Any]:
    if spec.env == "finger":
        peak = float(info["peak_tension"])
        category, material = f"cylinder_d50_{'fragile' if info['fragile'] else 'sturdy'}", str(info["stiffness"])
    else:
        category, material = str(info["category"]), str(info["material"])
    return {**spec.to_dict(), "success": bool(info["is_success"]), "fracture": bool(info["fracture"]),
            "success_s": _success_s(spec, info), "peak_tension_N": float(peak), "episode_s": float(info["time"]),
            "category": category, "material": material, "features": features}


def _finger_rule(spec: CompareSpec) -> Dict[str, Any]:
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids in a worker)
    from policies.finger_grasp import RuleBasedFingerGrasp
    factory = None
    if spec.policy == "rule_firmware":
        from firmware_port.fsm import FirmwareFingerStateMachine
        factory = FirmwareFingerStateMachine
    from envs.finger_grasp import DEFAULT_BAND  # the env's band (the compare keeps the default task)
    ctrl = RuleBasedFingerGrasp(finger=FINGER, band=DEFAULT_BAND, machine_factory=factory)
    env = gym.make(ENVS["finger"], device_controller=ctrl, **_env_kwargs(spec, {})).unwrapped
    try:
        obs, info = env.reset(seed=spec.seed)
        limit, steps = _limit(env, spec), 0
        while True:
            obs, _, term, trunc, info = env.step(ctrl.host_action(obs))
            steps += 1
            if term or trunc or (limit is not None and steps >= limit):
                break
    finally:
        env.close()
    out = _summary(spec, info, float(info["peak_tension"]), None)
    est = ctrl.estimates()
    # the rigidity evaluation's verdict (Section III-C): 1 rigid, 0 soft, -1 none reached
    out["rigid_verdict"] = -1 if est is None else int(est.rigid)
    return out


def _hand_rule(spec: CompareSpec) -> Dict[str, Any]:
    import gymnasium as gym

    import envs  # noqa: F401
    from experiments._blind_trial import features_of
    from experiments._controllers import RuleBasedHandGrasp, run_episode
    from policies.coordinator import HAND_THRESHOLDS
    # as experiments.hand_grasp's trial: the power grasp with the hand-level thresholds
    ctrl = RuleBasedHandGrasp(firmware=spec.policy == "rule_firmware", thresholds=HAND_THRESHOLDS)
    env = gym.make(ENVS["hand"], device_controller=ctrl, **_env_kwargs(spec, {})).unwrapped
    try:
        limit = _limit(env, spec)
        out = run_episode(env, ctrl, seed=spec.seed, max_steps=limit, keep_obs=True)
    finally:
        env.close()
    ready = any(e == "READY" for _, e, _ in out["record"].hand_events)
    features = features_of(out["estimates"]) if ready else None
    return _summary(spec, out["info"], float(np.max(out["tension"])), features)


def _blind_rule(spec: CompareSpec) -> Dict[str, Any]:
    from experiments._blind_episode import blind_trial
    from experiments._blind_trial import TrialSpec
    res = blind_trial(TrialSpec(spec.object, spec.seed, firmware=spec.policy == "rule_firmware"),
                      max_seconds=spec.max_seconds)
    s = res.summary
    success = bool(s["success"])
    return {**spec.to_dict(), "success": success, "fracture": bool(s["fracture"]),
            "success_s": float(s["episode_s"]) if success else None,
            "peak_tension_N": float(np.max(res.arrays["tension_N"])), "episode_s": float(s["episode_s"]),
            "category": s["category"], "material": s["material"], "features": s["features"]}


def _host(spec: CompareSpec) -> Dict[str, Any]:
    import gymnasium as gym

    import envs  # noqa: F401
    learned = None
    base: Dict[str, Any] = {}
    if spec.policy.startswith(LEARNED_PREFIX):
        learned = _learned(spec.policy[len(LEARNED_PREFIX):])
        if learned.env_id != ENVS[spec.env]:
            raise ValueError(f"{spec.policy} was trained on {learned.env_id}, not {ENVS[spec.env]}")
        base = dict(learned.env_kwargs or {})
    env = gym.make(ENVS[spec.env], **_env_kwargs(spec, base)).unwrapped
    try:
        if learned is None:
            act = _random_act(env.action_space, spec.seed)
        else:
            learned.reset()
            act = lambda obs: np.asarray(learned.predict(obs, deterministic=True), dtype=np.float32).reshape(
                env.action_space.shape)
        return _host_episode(env, act, spec)
    finally:
        env.close()


def run_compare_trial(spec: CompareSpec) -> TrialResult:
    """Run one comparison trial (module docstring); module-level so that the backends pickle it by name."""
    if spec.env not in ENVS:
        raise ValueError(f"env must be one of {sorted(ENVS)}, got {spec.env!r}")
    t0 = time.perf_counter()
    if spec.policy in RULE_POLICIES:
        fn = {"finger": _finger_rule, "hand": _hand_rule, "blind": _blind_rule}[spec.env]
        summary = fn(spec)
    elif spec.policy == RANDOM or spec.policy.startswith(LEARNED_PREFIX):
        summary = _host(spec)
    else:
        raise ValueError(f"unknown policy {spec.policy!r}")
    summary["wall_s"] = time.perf_counter() - t0  # for sizing the run (not a result: it depends on the load)
    return TrialResult(summary, {})
