"""The simulated world: PyBullet scenes, actuator and sensor models, Gymnasium envs.

Importing this package registers the envs under the ``TendonHand`` namespace:

* ``TendonHand/FingerBench-v1``: one PSF module, free flexion (no object);
* ``TendonHand/FingerBenchAdaptive-v1``: the 50 mm cylinder placed for an adaptive grasp;
* ``TendonHand/FingerBenchDistalOnly-v1``: the cylinder placed for a distal-only grasp;
* ``TendonHand/HandGrasp-v0``: the whole hand on the RB5-850 arm grasps, lifts and holds a library object
  (:class:`~envs.hand_grasp.HandGraspEnv`; the core env of robot + task is :mod:`envs.core`);
* ``TendonHand/BlindGrasp-v0``: the hand on the arm finds an object in a search area by sweeping, without
  vision, then grasps, lifts and holds it (:class:`~envs.blind_grasp.BlindGraspEnv`);
* ``TendonHand/FingerGrasp-v0``: one PSF channel grasps a fixture-held cylinder of random stiffness,
  fragility and contact position to a holding tension band (:class:`~envs.finger_grasp.FingerGraspEnv`).

All take the :class:`~envs.finger_bench.FingerBenchEnv` keyword options (``stiffness``, ``preload``,
``orientation``, ...). ``envs`` never imports ``policies``.
"""

from gymnasium.envs.registration import register

from .finger_bench import FingerBenchEnv

ENV_IDS = []
for _suffix, _obj in (("", None), ("Adaptive", "adaptive"), ("DistalOnly", "distal_only")):
    _id = f"TendonHand/FingerBench{_suffix}-v1"
    register(id=_id, entry_point="envs.finger_bench:FingerBenchEnv", kwargs={"obj": _obj},
             max_episode_steps=5000)
    ENV_IDS.append(_id)

# the hand on the arm: steps run 1000 / control_hz ticks; the task truncates at its own max_seconds
register(id="TendonHand/HandGrasp-v0", entry_point="envs.hand_grasp:HandGraspEnv")
ENV_IDS.append("TendonHand/HandGrasp-v0")
register(id="TendonHand/BlindGrasp-v0", entry_point="envs.blind_grasp:BlindGraspEnv")
ENV_IDS.append("TendonHand/BlindGrasp-v0")
# one PSF channel grasps a fixture-held cylinder to a holding band (issue 11); truncates at its max_seconds
register(id="TendonHand/FingerGrasp-v0", entry_point="envs.finger_grasp:FingerGraspEnv")
ENV_IDS.append("TendonHand/FingerGrasp-v0")

__all__ = ["ENV_IDS", "FingerBenchEnv"]
