"""Where the hand goes to grasp an object standing on the table: the grasp pose of the palm from the object's
centre and extent (issue 9's HandGrasp placement, shared by the task, which starts an episode there, and by
the blind sweep-and-grasp host, which computes it from the located object; numpy only, no pybullet).

Palm frame: origin at the wrist, x toward the fingers, y toward the thumb side, z dorsal (hand_urdf.frames).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from .kinematics import finger_frames
from .params import DEFAULT_HAND, HandParams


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


# Where the object's axis sits along the palm for a power grasp, and how far off the palmar face. Issue 9 took
# both from the opposed thumb's joint-space search (tests/test_thumb_opposition.py, search_power_grasp: 50 mm at
# palm x 140 mm, 70 mm at 145, spheres 50 / 80 mm at 135 / 150, 8 mm off the palmar face): x = 140 mm + 0.25 x
# (width - 50 mm) at an 8 mm gap, 40/51 of the rule-based grasps over the blind-grasp set (experiments.hand_grasp,
# 3 randomised units per object). Two failures came from the placement:
#
# * the descending ring of palm, rest fingers (MCP = PIP = 15 deg) and opposed thumb (CMC 95 deg) lands on
#   objects wider than 50 mm: its links projected along the descent overlap a 70 mm cylinder by 3.4 mm (the
#   little finger's pad on the top edge: 162 N, the rigid one knocked over, 2/3 trials); the overlap grows
#   with the width, so wider objects sit farther off the palm (POWER_GAP_PER_DIAMETER);
# * the 80 mm spheres at 147.5 mm were squeezed out of the ring: the finger pads and the thumb touch them on
#   the palm's side of their equator and push them 22 mm palmar-ward, they slip out in the hold (0/6); at
#   137.5 mm 11/12 (gap 2-8 mm), 0/12 at 157.5. So from 65 mm on the axis comes back toward the MCPs, to
#   140 mm at 80 mm and beyond (the fingers, of fixed length, reach past a wide object's equator only
#   nearer their base), while up to 65 mm it keeps issue 9's slope (the rigid 65 mm sphere slips 5-7 mm in
#   the lift at 140-141 mm, 0/6, 3/3 at 143.75; the ketchup bottle, 60 mm, reaches 15.1 N, its fracture
#   force, at 140.5 mm, 13.0 N at 142.5).
#
# Compared on paired runs of the same 3 randomised units (the 15 sideways objects, 45 trials): issue 9's
# 36/45; a straight x slope of 0.10 with a gap slope of 0.10: 40/45; 0 / 0.075: 40/45; 0.05 / 0.075: 42/45
# (the rigid 65 mm sphere 0/3; the ketchup bottle fractured); these breakpoints with 0.075: 44/45 (the rigid
# 90/60 cone dropped once at 140 mm; 3/3 at 142 mm, but there the rigid 70 mm cylinder, at 143 mm, 2/3). The
# windows are a few mm wide: see experiments.hand_grasp --placement-error for what a misplaced pose does.
POWER_X = 0.140  # m, palm-frame x of a 50 mm object's axis
POWER_X_PER_DIAMETER = 0.25  # m/m below POWER_X_WIDTHS[0] (narrower objects nearer the MCPs)
POWER_X_WIDTHS = (0.050, 0.065, 0.080)  # m: breakpoints of the sideways placement (held beyond the last)
POWER_X_AT = (0.140, 0.14375, 0.140)  # m: palm x of the object's axis at those widths (linear between)
# short objects (< 70 mm tall) grasped from the top keep issue 9's slope on their height (the 50 mm spheres,
# 59 mm tall: 142 mm); 10 mm farther out the soft one slips 5.5 mm in the lift (0/3, rigid 2/3)
TOP_X_PER_HEIGHT = 0.25  # m/m
# m/m: extra gap per width beyond POWER_CLEARANCE_FROM (1.5 mm at 70 mm, 3 mm at 90). The rigid 70 mm
# cylinder: 1/3 at x 145 mm, gap 8 mm, 9/9 at 14-22 mm; 3/3 at x 140 mm, gap 8 and 9.5 mm. More is not free:
# the 80 mm soft3 sphere 3/3 at x 140 mm, gap 9.5 mm, 1/3 at 8 mm and 0/3 at x 143 mm, gap 11 mm (the opposed
# thumb's pad lands on it in the descent)
POWER_GAP_PER_DIAMETER = 0.075
POWER_CLEARANCE_FROM = 0.05  # m: objects up to this wide keep the plain approach gap


def power_grasp_width(size: Sequence[float]) -> float:
    """The width [m] the power placement is computed from: the object's extent across the approach for a
    sideways grasp (objects at least 70 mm tall), its height for a top grasp (``size`` (3,) [m], AABB)."""
    return float(min(size[0], size[1])) if size[2] >= 0.07 else float(size[2])


def power_grasp_x(size: Sequence[float]) -> float:
    """Palm-frame x [m] of the object's centre in the grasp pose, from its extent ``size`` (3,) [m]: from
    its width in a sideways pose (:data:`POWER_X_WIDTHS`, :data:`POWER_X_AT`), from its height in a top pose."""
    w = power_grasp_width(size)
    if size[2] < 0.07:
        return POWER_X + TOP_X_PER_HEIGHT * (w - 0.05)
    if w < POWER_X_WIDTHS[0]:
        return POWER_X + POWER_X_PER_DIAMETER * (w - POWER_X_WIDTHS[0])
    return float(np.interp(w, POWER_X_WIDTHS, POWER_X_AT))


def power_grasp_clearance(width: float) -> float:
    """Extra gap [m] between the palmar face and an object of ``width`` [m] in the sideways grasp pose, on top
    of the approach gap, so that the descending ring clears it (see POWER_GAP_PER_DIAMETER)."""
    return POWER_GAP_PER_DIAMETER * max(float(width) - POWER_CLEARANCE_FROM, 0.0)


def grasp_pose(centre: Sequence[float], size: Sequence[float], palm_x: float, palm_half_thickness: float,
               approach_gap: float, clearance: Optional[float] = None
               ) -> Tuple[np.ndarray, Tuple[float, float, float, float], str]:
    """World palm-frame pose (origin at the wrist, x toward the fingers, z dorsal) from which the hand
    grasps an object whose AABB centre is ``centre`` and extent ``size`` (3,) [m].

    The object sits at palm-frame ``(palm_x, 0, -(palm_half_thickness + r + approach_gap + clearance))``
    where r is the object's half extent along the approach and ``clearance`` [m] defaults to
    :func:`power_grasp_clearance` of its width for a sideways pose (0 for a top pose). Returns (position
    (3,), quaternion xyzw, kind).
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
        extra = power_grasp_clearance(power_grasp_width(size)) if clearance is None else float(clearance)
    else:
        kind = "top"
        # from above: palmar side down, fingers along -y, thumb side away from the arm (+x); the mirror
        # pose (fingers +y, thumb toward the arm) is out of the arm's IK reach from REST_POSE (36 mm, 13 deg)
        z_p = np.array([0.0, 0.0, 1.0])
        y_p = np.array([1.0, 0.0, 0.0])
        r = sz / 2.0
        target = np.array([cx, cy, cz])
        extra = 0.0 if clearance is None else float(clearance)
    x_p = np.cross(y_p, z_p)
    rot = _rot_columns(x_p, y_p, z_p)
    offset = np.array([palm_x, 0.0, -(palm_half_thickness + r + approach_gap + extra)])
    position = target - rot @ offset
    return position, _quat(rot), kind


# ---------------------------------------------------------------------------------------- the blind sweep
# The sweep pose (issue 10; paper Fig. 14b): palm vertical, fingers pointing down at the table, palmar face
# toward +y, thumb side toward +x (away from the arm). A palmar sweep moves the hand along +y (the object meets
# the palmar side of the fingers and extends them: tension rises), a dorsal sweep along -y (it meets their
# backs and flexes them: tension falls). The four fingers side by side along x (21 mm pitch) say where along x
# the object is; the palm stays above every object of the library (the fingers reach 205 mm below the wrist).
# (The mirror pose, palmar face toward +x, puts the RB5's wrist joints at their +-3.14 rad limits.)
SWEEP_ROTATION = _rot_columns((0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0))  # columns x_p, y_p, z_p
# The blind grasp's pose: the same palmar direction (+y), fingers along +x, thumb side up: HandGrasp's
# sideways grasp turned 90 deg about the vertical, reached from the sweep pose by turning the hand -90 deg
# about its palm normal.
SIDE_GRASP_ROTATION = _rot_columns((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0))
PALMAR = np.array([0.0, 1.0, 0.0])  # world direction the palmar face looks in both poses
SWEEP_TIP_HEIGHT = 0.020  # m: lowest fingertip above the table (clears the spheres' 12 mm support bases)


@dataclass(frozen=True)
class SearchArea:
    """The rectangle of the table in which the object's centre lies (world x, y [m]); the user's "defined
    search area" (paper Section V-D), known to the robot. ``max_radius``: the largest object radius the
    sweep plans for [m]."""

    centre: Tuple[float, float] = (0.5, 0.0)
    half: Tuple[float, float] = (0.07, 0.07)
    max_radius: float = 0.045

    def __post_init__(self) -> None:
        if not (len(self.centre) == 2 and len(self.half) == 2 and all(np.isfinite(self.centre))
                and all(h > 0 for h in self.half) and 0 < self.max_radius < 0.1):
            raise ValueError(f"bad search area: centre {self.centre}, half extents {self.half} (> 0), "
                             f"max_radius {self.max_radius} (0-0.1 m)")

    def contains(self, xy: Sequence[float]) -> bool:
        return all(abs(float(xy[i]) - self.centre[i]) <= self.half[i] + 1e-12 for i in range(2))


DORSAL_TILT = math.radians(25.0)  # the dorsal sweep's tilt (see sweep_rotation)


def sweep_rotation(direction: int, tilt: float = DORSAL_TILT) -> np.ndarray:
    """The hand's orientation on a lane: :data:`SWEEP_ROTATION` for a palmar sweep (+1); for a dorsal one (-1)
    the fingers tilted ``tilt`` [rad] toward the sweep (-y), so that their curled tips lead and meet the object
    low, where a push turns the finger about its MCP (flexion) and slides the object rather than tipping it; an
    untilted hand meets a tall object first with the backs of its proximal phalanges, next to the MCP axes,
    and pushes the object over before any finger's tension falls."""
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 (palmar) or -1 (dorsal), got {direction!r}")
    if direction > 0:
        return SWEEP_ROTATION
    c, s = math.cos(-tilt), math.sin(-tilt)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return rx @ SWEEP_ROTATION


def finger_tips(hand: HandParams = DEFAULT_HAND) -> np.ndarray:
    """The four fingertips (4, 3) in the palm frame [m] at the fingers' rest angles (Table I's initial angle at
    both joints; the preload flexes them a few degrees more), from the numpy forward kinematics."""
    tips = []
    for i, f in enumerate(hand.fingers):
        frames = finger_frames(i, np.array([f.initial_angle]), np.array([f.initial_angle]), hand)
        r, p = frames["distal"]
        tips.append(p[0] + r[0] @ np.array([f.distal_length, 0.0, 0.0]))
    return np.asarray(tips)


def sweep_lanes(area: SearchArea, lanes: int = 3) -> List[Tuple[float, int]]:
    """The sweep's lanes as (palm-origin x [m], direction along y): palmar (+1) first, then alternating (paper:
    palmar, dorsal, palmar), evenly spread over the area's x extent (the finger row spans 79 mm), from the far
    side toward the arm: the thumb hangs 36-110 mm beyond the index (+x) and 100-145 mm above the table, where
    it would meet a tall object that the fingers of its lane pass by; lanes in this order leave it over ground
    already searched."""
    if isinstance(lanes, bool) or not isinstance(lanes, int) or lanes < 1:
        raise ValueError(f"lanes must be a positive int, got {lanes!r}")
    cx, hx = area.centre[0], area.half[0]
    xs = [cx] if lanes == 1 else list(np.linspace(cx + hx, cx - hx, lanes))
    return [(float(x), 1 if k % 2 == 0 else -1) for k, x in enumerate(xs)]


def sweep_height(rotation: np.ndarray = SWEEP_ROTATION, hand: HandParams = DEFAULT_HAND,
                 tip_height: float = SWEEP_TIP_HEIGHT) -> float:
    """Palm-origin z [m] on a lane held at ``rotation``: the lowest fingertip ``tip_height`` above the table."""
    return tip_height - float(np.min((finger_tips(hand) @ np.asarray(rotation).T)[:, 2]))


def sweep_leads(rotation: np.ndarray, hand: HandParams = DEFAULT_HAND) -> Tuple[float, float]:
    """How far the hand reaches ahead of its palm origin along +y and along -y [m] at ``rotation``, below the
    palm (where objects are): the fingers' palmar side (their tips plus the pad), their dorsal side (tips plus
    half a finger) and the palm's faces."""
    tips_y = (finger_tips(hand) @ np.asarray(rotation).T)[:, 1]
    half_finger = max(f.thickness for f in hand.fingers) / 2.0
    palm = hand.palm.thickness / 2.0
    return (max(float(tips_y.max()) + hand.pad.thickness, palm),
            max(-(float(tips_y.min()) - half_finger), palm))


def sweep_y_range(area: SearchArea, hand: HandParams = DEFAULT_HAND, margin: float = 0.01) -> Tuple[float, float]:
    """Palm-origin y [m] between which the lanes run: at the low end the palmar sweep's leading side is
    ``margin`` short of the nearest possible object surface, at the high end the dorsal sweep's leading side
    is ``margin`` beyond the farthest (each lane is clear of every object at both of its ends)."""
    lead_palmar = max(sweep_leads(sweep_rotation(d), hand)[0] for d in (1, -1))
    lead_dorsal = max(sweep_leads(sweep_rotation(d), hand)[1] for d in (1, -1))
    lo = area.centre[1] - area.half[1] - area.max_radius - lead_palmar - margin
    hi = area.centre[1] + area.half[1] + area.max_radius + lead_dorsal + margin
    return lo, hi


def side_grasp_pose(axis_xy: Sequence[float], front_y: float, width: float, height: float,
                    palm_half_thickness: float, approach_gap: float) -> np.ndarray:
    """Palm-origin position (3,) [m] of the blind grasp (orientation :data:`SIDE_GRASP_ROTATION`) for an
    upright object whose axis is at ``axis_xy`` [m] and whose surface facing the hand (-y) is at ``front_y``:
    HandGrasp's placement (the object at palm x :func:`power_grasp_x`, ``approach_gap`` plus
    :func:`power_grasp_clearance` off the palmar face, the hand's mid-plane at ``height``) turned to the +y
    approach."""
    palm_x = power_grasp_x((width, width, 0.1))
    x = float(axis_xy[0]) - palm_x
    y = float(front_y) - approach_gap - power_grasp_clearance(width) - palm_half_thickness
    return np.array([x, y, float(height)])
