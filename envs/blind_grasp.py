"""``TendonHand/BlindGrasp-v0``: the hand on the RB5-850 arm finds an object in a search area of the table by
sweeping, without vision, then grasps, lifts and holds it (issue 10 item 1; paper Section V-D, Fig. 14). The
core env (:class:`envs.core.TendonHandEnv`) with the :class:`~envs.tasks.blind_grasp.BlindGraspTask`."""

from __future__ import annotations

from typing import Any, Optional, Sequence

from hand_urdf.grasp_geometry import SearchArea
from hand_urdf.params import DEFAULT_HAND, HandParams

from .core import DeviceController, TendonHandEnv
from .tasks.blind_grasp import BlindGraspTask


class BlindGraspEnv(TendonHandEnv):
    """Find, grasp, lift 5 cm and hold 2 s a library object placed at random in a search area, from
    proprioception only.

    Spaces: :class:`envs.core.TendonHandEnv` (observation ``Dict`` of the 1 kHz tension and excursion samples
    of the step (n, 5), the thumb CMC encoder and the arm's joint angles; no object pose; action ``Box(12,)``:
    five PSF duties, the CMC duty, end-effector linear and angular velocity). Scene, start pose, reward,
    success, termination and ``info``: :mod:`envs.tasks.blind_grasp`. ``info["object"]``, ``["category"]``,
    ``["material"]`` and ``["object_position"]`` are the ground truth, for evaluation only.

    **Options**: ``objects`` (a set name ``blind_grasp`` (default), ``irregular``, ``fragile``, ``all``, one
    entry name or a list of them), ``area`` (a :class:`hand_urdf.grasp_geometry.SearchArea`), ``random_yaw``,
    and the core env's ``control_hz`` (a divisor of 1000, default 50), ``device_controller``, ``observation``
    (calibrated, raw), ``preload``, ``sensor_noise``, ``randomise``, ``routing_friction``, ``hand``,
    ``bank_backend`` (c, python), ``ee_speed`` (default 0.25 m/s, the arm's collaborative TCP speed limit),
    ``ee_angular_speed`` (default 1 rad/s, its limit), ``render_mode`` (``rgb_array``: a fixed camera on the
    search area), ``faults`` (off by default: injected faults, :mod:`envs.faults`; the core env's **Faults**).

    **Version history**

    * v0 (issue 10): initial release.
    """

    def __init__(self, objects: str | Sequence[str] = "blind_grasp", area: SearchArea = SearchArea(),
                 random_yaw: bool = True, control_hz: int = 50, device_controller: Optional[DeviceController] = None,
                 observation: str = "calibrated", preload: str = "late_pip", sensor_noise: bool = True,
                 randomise: bool = False, routing_friction: float = 0.0, hand: HandParams = DEFAULT_HAND,
                 bank_backend: str = "c", ee_speed: float = 0.25, ee_angular_speed: float = 1.0,
                 render_mode: Optional[str] = None,
                 faults: Any = ()) -> None:
        super().__init__(BlindGraspTask(objects, area, random_yaw), control_hz=control_hz,
                         device_controller=device_controller, observation=observation, preload=preload,
                         sensor_noise=sensor_noise, randomise=randomise, routing_friction=routing_friction,
                         hand=hand, bank_backend=bank_backend, ee_speed=ee_speed,
                         ee_angular_speed=ee_angular_speed, render_mode=render_mode, faults=faults)
