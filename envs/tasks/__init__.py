"""Tasks of the core env (:mod:`envs.core`): scene, objects, reward, success, termination, ground truth.

* :class:`~envs.tasks.hand_grasp.HandGraspTask`: grasp a library object, lift it 5 cm, hold it 2 s.
"""

from .hand_grasp import HandGraspTask

__all__ = ["HandGraspTask"]
