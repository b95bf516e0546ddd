"""The ``blind`` scene of :mod:`experiments._blind_trial`: one episode of ``TendonHand/BlindGrasp-v0`` driven
by the rule-based sweep-and-grasp (:class:`policies.sweep_grasp.SweepAndGrasp`), the Python coordinator or the
C firmware in the loop (``spec.firmware``), through the env's public API only."""

from __future__ import annotations

from typing import Any, Dict, Optional

from experiments._blind_trial import TrialResult, TrialSpec, common_summary, run_episode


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
    limit = None if max_seconds is None else int(round(max_seconds * env.control_hz))
    try:
        ep = run_episode(env, policy, spec, stop=lambda: policy.finished, limit=limit)
    finally:
        env.close()
    info, rec = ep.info, policy.record
    found = rec.located[-1] if rec.located else None
    first = rec.located[0] if rec.located else None
    summary = common_summary(spec, ep, policy.estimates(), rec.hand_events)
    summary.update({"found": found is not None, "knocked_over": bool(info["knocked_over"]),
                    "found_s": None if first is None else first.tick / 1000.0,
                    "first_touch_s": info["first_touch_time"],
                    "contact_side": None if first is None else first.side,
                    "located_xy_m": None if found is None else [found.x,
                                                                 found.surface_y + policy.config.width_guess / 2.0],
                    "stages": [[int(k), n] for k, n in rec.stages],
                    "disturbances": [[int(i), int(t), e] for i, t, e in rec.disturbances]})
    return TrialResult(summary, ep.arrays())
