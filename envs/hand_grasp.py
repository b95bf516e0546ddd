"""``TendonHand/HandGrasp-v0``: the hand on the RB5-850 arm grasps, lifts and holds a library object
(issue 9 item 7). The core env (:class:`envs.core.TendonHandEnv`) with the
:class:`~envs.tasks.hand_grasp.HandGraspTask`."""

from __future__ import annotations

from typing import Any, Optional, Sequence

from hand_urdf.params import DEFAULT_HAND, HandParams

from .core import DeviceController, TendonHandEnv
from .tasks.hand_grasp import HandGraspTask


class HandGraspEnv(TendonHandEnv):
    """Grasp, lift 5 cm and hold 2 s a library object, from proprioception only.

    Spaces: :class:`envs.core.TendonHandEnv` (observation ``Dict`` of the 1 kHz tension and excursion
    samples of the step (n, 5), the thumb CMC encoder and the arm's joint angles; action ``Box(12,)``:
    five PSF duties, the CMC duty, end-effector linear and angular velocity). Scene, reward, success,
    termination and ``info``: :mod:`envs.tasks.hand_grasp`.

    **Options**: ``objects`` (a set name ``blind_grasp`` (default), ``irregular``, ``fragile``, ``all``,
    one entry name or a list of them), ``jitter`` (placement noise [m], default 5 mm), ``approach_gap``
    [m], and the core env's ``control_hz`` (a divisor of 1000, default 50), ``device_controller``,
    ``observation`` (calibrated, raw), ``preload``, ``sensor_noise``, ``randomise``, ``routing_friction``,
    ``hand``, ``bank_backend`` (c, python), ``ee_speed``, ``ee_angular_speed``, ``render_mode``, ``faults``
    (off by default: injected faults, :mod:`envs.faults`; the core env's **Faults**).

    **Version history**

    * v0 (issue 9): initial release.
    """

    def __init__(self, objects: str | Sequence[str] = "blind_grasp", jitter: float = 0.005,
                 approach_gap: float = 0.008, control_hz: int = 50,
                 device_controller: Optional[DeviceController] = None, observation: str = "calibrated",
                 preload: str = "late_pip", sensor_noise: bool = True, randomise: bool = False,
                 routing_friction: float = 0.0, hand: HandParams = DEFAULT_HAND, bank_backend: str = "c",
                 ee_speed: float = 0.1, ee_angular_speed: float = 0.5, render_mode: Optional[str] = None,
                 faults: Any = ()) -> None:
        super().__init__(HandGraspTask(objects, jitter, approach_gap), control_hz=control_hz,
                         device_controller=device_controller, observation=observation, preload=preload,
                         sensor_noise=sensor_noise, randomise=randomise, routing_friction=routing_friction,
                         hand=hand, bank_backend=bank_backend, ee_speed=ee_speed,
                         ee_angular_speed=ee_angular_speed, render_mode=render_mode, faults=faults)

    def push_object(self, force, duration: float, offset=(0.0, 0.0, 0.0)) -> None:
        """Push the object with ``force`` (3,) [N, world frame] at its centre of mass + ``offset`` (3,) [m]
        for ``duration`` [s] from the next tick on (disturbance studies such as the paper's hammer impacts,
        Fig. 13; a controller never calls this)."""
        if self.hand is None:
            raise RuntimeError("call reset() before push_object()")
        ticks = int(round(float(duration) / self.sim.dt))
        self.task.push_object(force, max(1, ticks), offset)
