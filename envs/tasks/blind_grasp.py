"""``TendonHand/BlindGrasp-v0``'s task: find an object somewhere in a search area of the table without vision,
grasp it, lift it 5 cm and hold it 2 s, without fracture (issue 10 item 1; the paper's blind grasping with
object recognition, Section V-D, Fig. 14).

**Scene** (world frame, gravity -z): the arm's base at the origin, a table plane at z = 0, one object of the
library (default: the 17-object ``blind_grasp`` set: spheres on their support bases, soft objects on a
high-friction base) with its centre uniformly at random in the search area
(:class:`hand_urdf.grasp_geometry.SearchArea`, default x 0.43-0.57 m, y -0.07-0.07 m) and, with
``random_yaw``, a random yaw (the library's round objects look the same at every yaw; their bases and meshes do
not). The hand starts at the **sweep start**: fingers pointing down, palmar face toward +y, thumb side away
from the arm, the lowest fingertip 20 mm above the table, at the start of the first lane
(:func:`hand_urdf.grasp_geometry.sweep_lanes`, :func:`~hand_urdf.grasp_geometry.sweep_y_range`), thumb
unopposed. Nothing tells the policy where the object is.

**Reward** per step (ground truth, evaluation-side only): the HandGrasp terms (:mod:`envs.tasks.hand_grasp`:
``+0.1 n_touching / 5``, ``+1.0 clip(lift / 0.05)`` while two digits touch, ``-0.01 mean(duty^2)``, terminal
``+10`` success / ``-10`` fracture / ``-5`` drop) plus a search term ``+0.05 exp(-d / 0.05)``, d [m] the
horizontal distance from the TCP (palm face centre) to the object's axis, so that an agent is drawn toward the
object before it ever touches it; ``-5`` and termination when the object is knocked over.

**Success** as HandGrasp: the object's centre >= 45 mm above its start for 2 s continuously, no fracture.
**Termination**: success, fracture, a drop, or the object knocked over (tilted more than 45 deg from its
start). **Truncation**: ``max_seconds`` (45 s) by the registered step limit.

**info** adds to HandGrasp's: ``first_touch_time`` [s] (the first contact between the hand and the object,
ground truth; ``None`` before), ``knocked_over``, ``object_tilt`` [deg], ``search_area`` (centre (2,), half
extents (2,)) and ``grasp_pose`` = ``"blind"``.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from hand_urdf.grasp_geometry import SWEEP_ROTATION, SearchArea, _quat, sweep_height, sweep_lanes, sweep_y_range

from .hand_grasp import HandGraspTask

KNOCKED_DEG = 45.0  # tilt from the start beyond which the object is knocked over
SEARCH_SCALE = 0.05  # m: length scale of the search reward
# the fixed camera of render(): the search area from the front-left, the arm at the left edge
CAMERA = {"target": (0.5, 0.0, 0.06), "distance": 0.85, "yaw": 60.0, "pitch": -32.0}


class BlindGraspTask(HandGraspTask):
    """The BlindGrasp task (see the module docstring). ``objects``: as HandGrasp's; ``area``: the search area;
    ``random_yaw``: a random object yaw."""

    name = "BlindGrasp"
    max_seconds = 45.0
    camera = CAMERA

    def __init__(self, objects: str | Sequence[str] = "blind_grasp", area: SearchArea = SearchArea(),
                 random_yaw: bool = True) -> None:
        if not isinstance(area, SearchArea):
            raise TypeError(f"area must be a hand_urdf.grasp_geometry.SearchArea, got {type(area).__name__}")
        if not isinstance(random_yaw, bool):
            raise TypeError(f"random_yaw must be a bool (one of [True, False]), got {random_yaw!r}")
        super().__init__(objects, jitter=0.0, approach_gap=0.008, object_xy=area.centre)
        self.area = area
        self.random_yaw = random_yaw

    def _placement(self, rng: np.random.Generator, entry: Dict[str, Any]) -> Tuple[Tuple[float, float], float]:
        cx, cy = self.area.centre
        hx, hy = self.area.half
        xy = (cx + float(rng.uniform(-hx, hx)), cy + float(rng.uniform(-hy, hy)))
        yaw = float(rng.uniform(-math.pi, math.pi)) if self.random_yaw else 0.0
        return xy, yaw

    def _arm_start(self, env) -> Tuple[np.ndarray, Tuple[float, float, float, float]]:
        hand = env.hand.params
        x, _ = sweep_lanes(self.area)[0]
        y, _ = sweep_y_range(self.area, hand)
        palm = np.array([x, y, sweep_height(SWEEP_ROTATION, hand)])
        self.grasp_kind = "blind"
        self.grasp_tcp = None
        return palm + SWEEP_ROTATION @ env.arm.tcp_offset, _quat(SWEEP_ROTATION)

    def _bookkeeping(self, env) -> None:
        super()._bookkeeping(env)
        c = env.sim.client
        self._start_up = np.asarray(c.getMatrixFromQuaternion(c.getBasePositionAndOrientation(self.obj.body)[1]),
                                    dtype=float).reshape(3, 3)[:, 2]
        self.first_touch_tick: Optional[int] = None
        self.knocked = False
        self.tilt_deg = 0.0

    def after_tick(self) -> None:
        super().after_tick()
        if self.first_touch_tick is None and self._touching():
            self.first_touch_tick = self.env.tick  # the env counts the tick before its task's after_tick

    def _touching(self) -> bool:
        """Any contact between the hand-arm body and the object (soft objects: their penalty contacts)."""
        obj, body = self.obj, self.env.arm.body
        if obj.contact is not None:
            return any(b == body and cs.normal_force > 0.0 for (b, _), cs in obj.contact.contacts.items())
        return bool(self._contact_points(bodyA=body, bodyB=obj.body))

    def evaluate(self, env, action: np.ndarray) -> Tuple[float, bool, Dict[str, Any]]:
        reward, terminated, extra = super().evaluate(env, action)
        c = env.sim.client
        pos, orn = self._base_pose(self.obj.body)
        up = np.asarray(c.getMatrixFromQuaternion(orn), dtype=float).reshape(3, 3)[:, 2]
        self.tilt_deg = math.degrees(math.acos(max(-1.0, min(1.0, float(up @ self._start_up)))))
        tcp, _ = env.arm.ee_pose()
        d = math.hypot(tcp[0] - pos[0], tcp[1] - pos[1])
        reward += 0.05 * math.exp(-d / SEARCH_SCALE)
        if not terminated and self.tilt_deg > KNOCKED_DEG and self.lift < 0.02:
            self.knocked = True
            reward -= 5.0
            terminated = True
        return reward, terminated, extra

    def info(self) -> Dict[str, Any]:
        out = super().info()
        dt = self.env.sim.dt
        out.update({"first_touch_time": None if self.first_touch_tick is None else self.first_touch_tick * dt,
                    "knocked_over": self.knocked, "object_tilt": self.tilt_deg,
                    "search_area": (np.asarray(self.area.centre), np.asarray(self.area.half))})
        return out
