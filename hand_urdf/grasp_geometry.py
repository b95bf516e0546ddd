"""Where the hand goes to grasp an object standing on the table: the grasp pose of the palm from the object's
centre and extent (issue 9's HandGrasp placement, shared by the task, which starts an episode there, and by
the blind sweep-and-grasp host, which computes it from the located object; numpy only, no pybullet).

Palm frame: origin at the wrist, x toward the fingers, y toward the thumb side, z dorsal (hand_urdf.frames).
"""

from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np


def _rot_columns(x: Sequence[float], y: Sequence[float], z: Sequence[float]) -> np.ndarray:
    return np.column_stack([np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)])


def _quat(r: np.ndarray) -> Tuple[float, float, float, float]:
    """Rotation matrix -> quaternion (x, y, z, w)."""
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        return ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (r[j, i] + r[i, j]) / s
    q[k] = (r[k, i] + r[i, k]) / s
    q[3] = (r[k, j] - r[j, k]) / s
    return tuple(q)  # type: ignore[return-value]


# Where the object's axis sits along the palm for a power grasp, from the opposed thumb's joint-space search
# (tests/test_thumb_opposition.py, search_power_grasp): the best-margin grasps put a 50 mm cylinder at palm
# x = 140 mm, a 70 mm one at 145 mm, spheres of 50 / 80 mm at 135 / 150 mm, all 8 mm off the palmar face,
# with the fingers touching near MCP 16-35 deg and the thumb opposing at CMC 65-95 deg.
POWER_X = 0.140  # m, palm-frame x of a 50 mm object's axis
POWER_X_PER_DIAMETER = 0.25  # m/m: farther out for larger objects (145 mm at 70 mm diameter)


def power_grasp_x(size: Sequence[float]) -> float:
    """Palm-frame x [m] of the object's centre in the grasp pose, from its extent across the approach."""
    width = float(min(size[0], size[1])) if size[2] >= 0.07 else float(size[2])
    return POWER_X + POWER_X_PER_DIAMETER * (width - 0.05)


def grasp_pose(centre: Sequence[float], size: Sequence[float], palm_x: float, palm_half_thickness: float,
               approach_gap: float) -> Tuple[np.ndarray, Tuple[float, float, float, float], str]:
    """World palm-frame pose (origin at the wrist, x toward the fingers, z dorsal) from which the hand
    grasps an object whose AABB centre is ``centre`` and extent ``size`` (3,) [m].

    The object sits at palm-frame ``(palm_x, 0, -(palm_half_thickness + r + approach_gap))`` where r is
    the object's half extent along the approach. Returns (position (3,), quaternion xyzw, kind).
    """
    cx, cy, cz = (float(v) for v in centre)
    sx, sy, sz = (float(v) for v in size)
    if sz >= 0.07:
        kind = "sideways"
        # approach along +x (from the arm), palmar -z_p = +x, thumb side (+y_p) up, fingers toward -y
        z_p = np.array([-1.0, 0.0, 0.0])
        y_p = np.array([0.0, 0.0, 1.0])
        r = sx / 2.0
        height = max(cz, 0.045)
        target = np.array([cx, cy, height])
    else:
        kind = "top"
        # from above: palmar side down, fingers along -y, thumb side away from the arm (+x); the mirror
        # pose (fingers +y, thumb toward the arm) is out of the arm's IK reach from REST_POSE (36 mm, 13 deg)
        z_p = np.array([0.0, 0.0, 1.0])
        y_p = np.array([1.0, 0.0, 0.0])
        r = sz / 2.0
        target = np.array([cx, cy, cz])
    x_p = np.cross(y_p, z_p)
    rot = _rot_columns(x_p, y_p, z_p)
    offset = np.array([palm_x, 0.0, -(palm_half_thickness + r + approach_gap)])
    position = target - rot @ offset
    return position, _quat(rot), kind
