"""The ``blind`` scene of :mod:`experiments._blind_trial`: one episode of ``TendonHand/BlindGrasp-v0`` driven
by the rule-based sweep-and-grasp (:class:`policies.sweep_grasp.SweepAndGrasp`), the Python coordinator or the
C firmware in the loop (``spec.firmware``), through the env's public API only."""

from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np

from experiments._blind_trial import POSTURE_DELAY_S, TrialResult, TrialSpec, _angles_deg, _true_deg, features_of


def make_policy(firmware: bool = False, **kwargs):
    """The sweep-and-grasp with the hand-level thresholds; ``firmware``: the C coordinator (SIL)."""
    from policies.coordinator import HAND_THRESHOLDS
    from policies.sweep_grasp import SweepAndGrasp
    factory = None
    if firmware:
        from firmware_port.fsm import FirmwareHandCoordinator
        factory = FirmwareHandCoordinator
    return SweepAndGrasp(thresholds=HAND_THRESHOLDS, coordinator_factory=factory, **kwargs)


def blind_trial(spec: TrialSpec, max_seconds: Optional[float] = None, env_kwargs: Optional[Dict[str, Any]] = None,
                policy_kwargs: Optional[Dict[str, Any]] = None) -> TrialResult:
    """Run one blind-grasp trial (see :mod:`experiments._blind_trial` for what comes back). The episode ends
    when the env terminates or truncates, when the host has stopped (nothing found, or the grasp gave up), or
    after ``max_seconds``. ``env_kwargs`` / ``policy_kwargs`` go to the env and to :class:`SweepAndGrasp`
    (a non-default search area must go to both: ``area=`` and ``config=SweepConfig(area=...)``)."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids in a worker)
    policy = make_policy(spec.firmware, **(policy_kwargs or {}))
    env = gym.make("TendonHand/BlindGrasp-v0", objects=spec.object, randomise=True, device_controller=policy,
                   render_mode="rgb_array" if spec.record_video else None, **(env_kwargs or {})).unwrapped
    try:
        obs, info = env.reset(seed=spec.seed)
        start_xy = np.asarray(info["object_position"], dtype=float)[:2]
        dt = 1.0 / env.control_hz
        every = max(1, int(round(env.control_hz / spec.video_fps)))
        tension, excursion, tcp, frames = [], [], [], []
        ready_tick, q_true, steps = None, None, 0
        limit = None if max_seconds is None else int(round(max_seconds * env.control_hz))
        if spec.record_video:
            frames.append(env.render())
        while True:
            obs, _, term, trunc, info = env.step(policy.act(obs, dt))
            steps += 1
            tension.append(obs["tension"])
            excursion.append(obs["excursion"])
            tcp.append(np.asarray(info["ee_pose"][0], dtype=float))
            if spec.record_video and steps % every == 0:
                frames.append(env.render())
            if ready_tick is None:
                ready_tick = next((t for t, e, _ in policy.record.hand_events if e == "READY"), None)
            if ready_tick is not None and q_true is None and info["tick"] >= ready_tick + POSTURE_DELAY_S * 1000:
                q_true = _true_deg(info["q"])
            if term or trunc or policy.finished or (limit is not None and steps >= limit):
                break
    finally:
        env.close()
    est = policy.estimates()
    found = policy.record.located[-1] if policy.record.located else None
    first = policy.record.located[0] if policy.record.located else None
    summary = {**spec.to_dict(), "category": info["category"], "material": info["material"],
               "success": bool(info["is_success"]), "found": found is not None, "grasped": ready_tick is not None,
               "fracture": bool(info["fracture"]), "dropped": bool(info["dropped"]),
               "knocked_over": bool(info["knocked_over"]),
               "found_s": None if first is None else first.tick / 1000.0,
               "first_touch_s": info["first_touch_time"],
               "grasp_s": None if ready_tick is None else ready_tick / 1000.0, "episode_s": float(info["time"]),
               "contact_side": None if first is None else first.side, "object_xy_m": start_xy.tolist(),
               "located_xy_m": None if found is None else [found.x, found.surface_y + policy.config.width_guess / 2.0],
               "features": features_of(est) if ready_tick is not None else None,
               "q_est_deg": _angles_deg(est).tolist(), "q_true_deg": None if q_true is None else q_true.tolist(),
               "hand_events": [[int(t), e] for t, e, _ in policy.record.hand_events],
               "stages": [[int(k), n] for k, n in policy.record.stages],
               "disturbances": [[int(i), int(t), e] for i, t, e in policy.record.disturbances]}
    arrays = {"tension_N": np.concatenate(tension).astype(np.float32),
              "excursion_m": np.concatenate(excursion).astype(np.float32),
              "tcp_m": np.asarray(tcp, dtype=np.float32)}
    if spec.record_video:
        arrays["frames"] = np.asarray(frames, dtype=np.uint8)
    return TrialResult(summary, arrays)
