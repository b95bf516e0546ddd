"""Hand orientation and gravity in the finger frame (the R_hand of paper eq. (5)).

Finger frame: x along the finger, z dorsal (the palm faces -z), joint axes +y. The planar (u, v) frame of
:mod:`hand_urdf.tendon` is u = x, v = -z.
"""

from __future__ import annotations

from typing import Sequence, Tuple, Union

import numpy as np

from .params import GRAVITY

ORIENTATIONS = ("sideways", "palm_down")
Orientation = Union[str, Sequence[float]]


def gravity_in_finger_frame(orientation: Orientation, g: float = GRAVITY) -> Tuple[float, float, float]:
    """World gravity (0, 0, -g) expressed in the finger frame [m/s^2].

    ``palm_down``: palm faces the floor, gravity pulls toward the palm (-z) and assists flexion.
    ``sideways``: palm faces sideways, gravity lies along the joint axes and exerts no joint torque.
    Any other hand orientation: a unit quaternion (x, y, z, w) of the finger frame in the world
    (R_hand); gravity in the finger frame is R_hand^T (0, 0, -g).
    """
    if isinstance(orientation, str):
        if orientation == "palm_down":
            return (0.0, 0.0, -g)
        if orientation == "sideways":
            return (0.0, -g, 0.0)
        raise ValueError(f"orientation must be one of {ORIENTATIONS} or a quaternion (x, y, z, w), "
                         f"got {orientation!r}")
    q = np.asarray(orientation, dtype=float).reshape(-1)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 1e-6:
        raise ValueError(f"orientation quaternion must be 4 finite numbers of unit norm, got {orientation!r}")
    x, y, z, w = q
    # third row of R_hand = R_hand^T applied to world z
    row_z = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
    return tuple(float(v) for v in -g * row_z)  # type: ignore[return-value]


def planar_gravity(gravity: Sequence[float]) -> Tuple[float, float]:
    """(g_u, g_v) components of a finger-frame gravity vector in the flexion plane."""
    return float(gravity[0]), -float(gravity[2])
