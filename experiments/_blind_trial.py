"""One blind-grasp trial: the contract between the blind-grasp experiment (its backends, store and report)
and the envs and controllers it runs (issue 10 items 4-5).

:func:`run_trial` takes a :class:`TrialSpec` (plain data: it crosses process and Ray boundaries) and returns a
:class:`TrialResult`: a JSON-ready ``summary`` dict and a dict of numpy ``arrays``. A trial is a pure function
of its spec: same spec, same result, in any process (the backends' parity test relies on it).

Two scenes (``spec.scene``):

* ``blind`` (the main job): ``TendonHand/BlindGrasp-v0`` with the rule-based sweep-and-grasp policy: the
  object stands somewhere in the search area; the hand sweeps, locates it by a disturbance, approaches and
  grasps (:mod:`policies.sweep_grasp`);
* ``placed``: ``TendonHand/HandGrasp-v0`` with the rule-based hand grasp from the pre-grasp pose above the
  object (no search): recognition from grasps whose placement is known, the ablation of the search.

``summary`` keys (units in the names; ``None`` where a quantity does not exist for the trial):

=====================  ==========================================================================
object, category,      library entry name, its geometry category (e.g. ``cylinder_d50``) and stiffness
material               law (``rigid``, ``soft12``, ``soft6``, ``soft3``): the recognition labels
seed, split, scene,    the spec's fields
firmware
success                lifted 5 cm and held 2 s without fracture or drop (the task's ``is_success``)
found                  the object was located (blind: a disturbance; placed: always True)
grasped                the device reached READY (every loaded finger holding)
fracture, dropped      the task's flags
found_s                time from the start to the locating disturbance [s] (placed: 0.0)
grasp_s                time from the start to READY [s]
episode_s              simulated duration of the episode [s]
contact_side           ``palmar`` / ``dorsal`` (blind), ``None`` (placed)
object_xy_m            the object's true (x, y) at the start [m] (ground truth)
located_xy_m           where the policy located it (blind), ``None`` (placed)
features               the recognition feature (policies.recognition.FEATURES, 10 floats) or ``None``
q_est_deg, q_true_deg  the nine estimated joint angles and the true ones 0.2 s after READY [deg]
hand_events            the device's hand events as ``[tick, name]``
knocked_over,          (blind only) the task's flag, the ground-truth first contact [s], the
first_touch_s,         host's stages ``[step, name]`` and the device's disturbance reports
stages, disturbances   ``[channel, tick, event]`` (policies.sweep_grasp.SweepRecord)
=====================  ==========================================================================

``arrays``: ``tension_N`` (T, 5) and ``excursion_m`` (T, 5) float32, the calibrated 1 kHz readings of the
whole episode; ``tcp_m`` (S, 3) float32, the TCP (palm face centre) at every control step (the env's
``info["ee_pose"]``, for the figures); ``frames`` (F, H, W, 3) uint8 from the task's fixed camera at ``spec.video_fps``, only with
``spec.record_video``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Dict, List, Optional

import numpy as np

SCENES = ("blind", "placed")
POSTURE_DELAY_S = 0.2  # true angles read this long after READY (experiments.posture's convention)


@dataclass(frozen=True)
class TrialSpec:
    """One trial. ``seed`` seeds the env's reset (object position and yaw, the unit's randomisation, sensor
    noise); ``split`` is ``train`` (cross-validated) or ``held_out`` (positions never used in training)."""

    object: str
    seed: int
    split: str = "train"
    scene: str = "blind"
    firmware: bool = False
    record_video: bool = False
    video_fps: int = 25

    def key(self) -> str:
        """A file-name-safe unique key of the trial (the store's file stem)."""
        fw = "_fw" if self.firmware else ""
        return f"{self.scene}_{self.split}_{self.object}_s{self.seed}{fw}"

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)


@dataclass
class TrialResult:
    summary: Dict[str, Any]
    arrays: Dict[str, np.ndarray]


def _angles_deg(estimates) -> np.ndarray:
    """The nine estimated angles [deg] in policies.recognition.ANGLES order (NaN where not estimated)."""
    out = []
    for i in range(4):
        out += [float(estimates[i].q1), float(estimates[i].q2)]
    out.append(float(estimates[4].q1))
    return np.degrees(np.asarray(out, dtype=float))


def _true_deg(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return np.degrees(np.concatenate([q[:4, :2].reshape(-1), [q[4, 0]]]))


def features_of(estimates) -> Optional[List[float]]:
    """The recognition feature of a grasp's final estimates, or None when an angle is missing (a finger
    that never touched) or no channel has a relative stiffness."""
    from policies.recognition import feature_vector
    angles = _angles_deg(estimates)
    k = np.asarray([float(e.k_rel) for e in estimates], dtype=float) / 1000.0  # N/m -> N/mm
    if not np.all(np.isfinite(angles)) or not np.any(np.isfinite(k)):
        return None
    return feature_vector(angles, k).tolist()


@dataclass
class Episode:
    """What :func:`run_episode` collected: the last info, the 1 kHz readings, the TCP path, the frames, the
    READY tick (``None`` if never) and the true angles ``POSTURE_DELAY_S`` after it."""

    info: Dict[str, Any]
    start_xy: np.ndarray
    tension: List[np.ndarray]
    excursion: List[np.ndarray]
    tcp: List[np.ndarray]
    frames: List[np.ndarray]
    ready_tick: Optional[int]
    q_true: Optional[np.ndarray]

    def arrays(self) -> Dict[str, np.ndarray]:
        out = {"tension_N": np.concatenate(self.tension).astype(np.float32),
               "excursion_m": np.concatenate(self.excursion).astype(np.float32),
               "tcp_m": np.asarray(self.tcp, dtype=np.float32)}
        if self.frames:
            out["frames"] = np.asarray(self.frames, dtype=np.uint8)
        return out


def run_episode(env, controller, spec: TrialSpec, stop=lambda: False, limit: Optional[int] = None) -> Episode:
    """One episode of a core env driven by ``controller`` (its device half is the env's device controller; its
    host half ``act(obs, dt)``; its ``record.hand_events`` (tick, name, arg)): until the env terminates or
    truncates, ``stop()`` is true, or ``limit`` steps; frames at ``spec.video_fps`` with ``spec.record_video``."""
    obs, info = env.reset(seed=spec.seed)
    ep = Episode(info, np.asarray(info["object_position"], dtype=float)[:2], [], [], [], [], None, None)
    dt = 1.0 / env.control_hz
    every = max(1, int(round(env.control_hz / spec.video_fps)))
    if spec.record_video:
        ep.frames.append(env.render())
    steps = 0
    while True:
        obs, _, term, trunc, info = env.step(controller.act(obs, dt))
        steps += 1
        ep.tension.append(obs["tension"])
        ep.excursion.append(obs["excursion"])
        ep.tcp.append(np.asarray(info["ee_pose"][0], dtype=float))
        if spec.record_video and steps % every == 0:
            ep.frames.append(env.render())
        if ep.ready_tick is None:
            ep.ready_tick = next((t for t, e, _ in controller.record.hand_events if e == "READY"), None)
        if ep.ready_tick is not None and ep.q_true is None and info["tick"] >= ep.ready_tick + POSTURE_DELAY_S * 1000:
            ep.q_true = _true_deg(info["q"])
        if term or trunc or stop() or (limit is not None and steps >= limit):
            break
    ep.info = info
    return ep


def common_summary(spec: TrialSpec, ep: Episode, estimates, hand_events) -> Dict[str, Any]:
    """The summary keys both scenes fill the same way (module docstring)."""
    info = ep.info
    return {**spec.to_dict(), "category": info["category"], "material": info["material"],
            "success": bool(info["is_success"]), "grasped": ep.ready_tick is not None,
            "fracture": bool(info["fracture"]), "dropped": bool(info["dropped"]),
            "grasp_s": None if ep.ready_tick is None else ep.ready_tick / 1000.0, "episode_s": float(info["time"]),
            "object_xy_m": ep.start_xy.tolist(),
            "features": features_of(estimates) if ep.ready_tick is not None else None,
            "q_est_deg": _angles_deg(estimates).tolist(),
            "q_true_deg": None if ep.q_true is None else ep.q_true.tolist(),
            "hand_events": [[int(t), e] for t, e, _ in hand_events]}


def _placed(spec: TrialSpec) -> TrialResult:
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids in a worker)
    from experiments._controllers import RuleBasedHandGrasp
    from policies.coordinator import HAND_THRESHOLDS
    ctrl = RuleBasedHandGrasp(firmware=spec.firmware, thresholds=HAND_THRESHOLDS)
    env = gym.make("TendonHand/HandGrasp-v0", objects=spec.object, randomise=True, device_controller=ctrl,
                   render_mode="rgb_array" if spec.record_video else None).unwrapped
    try:
        ep = run_episode(env, ctrl, spec)
    finally:
        env.close()
    summary = common_summary(spec, ep, ctrl.estimates(), ctrl.record.hand_events)
    summary.update({"found": True, "found_s": 0.0, "contact_side": None, "located_xy_m": None})
    return TrialResult(summary, ep.arrays())


def run_trial(spec: TrialSpec) -> TrialResult:
    """Run one trial (see the module docstring for what comes back)."""
    if spec.scene not in SCENES:
        raise ValueError(f"scene must be one of {SCENES}, got {spec.scene!r}")
    if spec.split not in ("train", "held_out"):
        raise ValueError(f"split must be 'train' or 'held_out', got {spec.split!r}")
    if spec.scene == "placed":
        return _placed(spec)
    from experiments._blind_episode import blind_trial
    return blind_trial(spec)
