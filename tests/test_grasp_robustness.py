"""The power grasp's placement (hand_urdf.grasp_geometry) and the rule-based grasp on the objects it fixed.

* geometry (numpy, no simulation): the placement is a function of the object's width only; the descending
  ring of palm, rest fingers and opposed thumb (hand_urdf.kinematics link boxes, projected along the descent)
  lands 3.4 mm deep on a 70 mm cylinder at the old placement (8 mm gap, x 145 mm: the little finger's pad on
  its top edge) and 1.1 mm at the new one (wider prisms still overlap the thumb's pad: the 80 mm spheres and
  the 90/60 cone are narrower at its height);
  :class:`experiments.hand_grasp.MisplacedGraspTask` moves the grasp pose by exactly the placement error;
* the rule-based grasp (``TendonHand/HandGrasp-v0``, randomised unit, one trial each) lifts 5 cm and holds
  2 s without fracture the objects the old placement lost: the rigid 70 mm cylinder (knocked over by the
  little finger in the descent) and the 80 mm spheres (squeezed out of the ring).
"""

from __future__ import annotations

import math
from typing import Dict, Tuple

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from experiments._controllers import RuleBasedHandGrasp, run_episode
from experiments.hand_grasp import MisplacedGraspTask
from hand_urdf import kinematics as kin
from hand_urdf.grasp_geometry import (POWER_CLEARANCE_FROM, grasp_pose, power_grasp_clearance, power_grasp_x,
                                      side_grasp_pose)
from hand_urdf.params import DEFAULT_HAND
from policies.coordinator import CMC_COUNTS_PER_DEG, HAND_THRESHOLDS, GraspConfig

PHT = DEFAULT_HAND.palm.thickness / 2.0
GAP = 0.008  # m, HandGrasp's default approach gap


def _cross(a, b) -> float:
    """z of the cross product of two 2-D vectors."""
    return float(a[0] * b[1] - a[1] * b[0])


def _hull(p: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2-D points (n, 2) (Andrew's monotone chain)."""
    pts = sorted(map(tuple, p))

    def half(seq):
        out = []
        for q in seq:
            while len(out) >= 2 and _cross(np.subtract(out[-1], out[-2]), np.subtract(q, out[-2])) <= 0:
                out.pop()
            out.append(q)
        return out[:-1]
    return np.array(half(pts) + half(pts[::-1]))


def _distance(point: np.ndarray, poly: np.ndarray) -> float:
    """Signed distance [m] from a point (2,) to a convex polygon (n, 2): negative inside."""
    d = []
    inside = True
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        ab, ap = b - a, point - a
        t = np.clip(np.dot(ap, ab) / np.dot(ab, ab), 0.0, 1.0)
        d.append(np.linalg.norm(ap - t * ab))
        inside &= _cross(ab, ap) >= 0
    return -min(d) if inside else min(d)


def ring_clearance(width: float, palm_x: float, gap: float, cmc_deg: float = 95.0) -> Tuple[float, str]:
    """Smallest distance [m] between an upright cylinder of diameter ``width`` (taller than the finger
    stack) and the hand's links as the sideways hand descends onto it: every link's box at the rest pose
    (fingers MCP = PIP = 15 deg, thumb CMC ``cmc_deg``, IP 10 deg) projected onto the palm's x-z plane (the
    descent runs along palm y), against the cylinder's cross-section at palm ``(palm_x, -(PHT + r + gap))``.
    Returns (clearance, the nearest link)."""
    q: Dict[str, tuple] = {f.name: (math.radians(15.0), math.radians(15.0)) for f in DEFAULT_HAND.fingers}
    q["thumb"] = (math.radians(cmc_deg), math.radians(10.0))
    frames, boxes = kin.hand_link_frames(q), kin.link_boxes()
    r = width / 2.0
    centre = np.array([palm_x, -(PHT + r + gap)])
    best = (math.inf, "")
    for name, (R, p) in frames.items():
        if name == "palm":
            continue
        size, c = boxes[name]
        corners = np.array([[sx, sy, sz] for sx in (-.5, .5) for sy in (-.5, .5) for sz in (-.5, .5)]) * size + c
        w = (R[0] @ corners.T).T + p[0]
        d = _distance(centre, _hull(w[:, [0, 2]])) - r
        best = min(best, (d, name))
    return best


# ---------------------------------------------------------------------------------------------- geometry
def test_placement_depends_on_the_width_only_and_stays_near_the_proximal_phalanges():
    for w in (0.05, 0.065, 0.07, 0.08, 0.09):
        x = power_grasp_x((w, w, 0.1))
        assert x == power_grasp_x((w, w + 0.02, 0.2))  # the narrower horizontal extent, any height
        assert 0.140 <= x <= 0.145  # 25-30 mm beyond the middle finger's MCP (palm x 115 mm)
    # the 80 mm spheres were squeezed out of the ring at issue 9's 147.5 mm (0/6 lifted), held at 137.5-141.5
    assert power_grasp_x((0.08, 0.08, 0.089)) <= 0.1415
    assert power_grasp_clearance(POWER_CLEARANCE_FROM) == 0.0 == power_grasp_clearance(0.04)
    assert 0.0 < power_grasp_clearance(0.07) < power_grasp_clearance(0.09)


def test_descending_ring_lands_shallower_on_the_70mm_cylinder_than_at_the_old_placement():
    w = 0.07
    old, link = ring_clearance(w, 0.145, GAP)
    assert old < -0.002 and link == "little_pad", (old, link)  # the old placement lands on its top edge
    new, link = ring_clearance(w, power_grasp_x((w, w, 0.1)), GAP + power_grasp_clearance(w))
    assert new > old + 0.002, (new, link)


def test_grasp_pose_puts_the_front_surface_at_the_gap_plus_clearance():
    w = 0.08
    centre, size = np.array([0.5, 0.0, 0.0445]), np.array([w, w, 0.089])
    pos, orn, kind = grasp_pose(centre, size, power_grasp_x(size), PHT, GAP)
    assert kind == "sideways"
    front = centre[0] - w / 2.0
    # the palm's palmar face looks along +x (sideways pose): palm origin x + half thickness + gap + clearance
    assert math.isclose(front - pos[0], PHT + GAP + power_grasp_clearance(w), abs_tol=1e-12)
    assert math.isclose(pos[1] - centre[1], power_grasp_x(size), abs_tol=1e-12)  # fingers along -y
    # the blind host's side grasp places the object the same way, turned to the +y approach
    side = side_grasp_pose((0.5, 0.0), -w / 2.0, w, 0.05, PHT, GAP)
    assert math.isclose(-w / 2.0 - side[1], PHT + GAP + power_grasp_clearance(w), abs_tol=1e-12)
    assert math.isclose(0.5 - side[0], power_grasp_x(size), abs_tol=1e-12)
    # a short object is grasped from the top with the plain gap
    pos, _, kind = grasp_pose(centre, np.array([0.05, 0.05, 0.059]), power_grasp_x((0.05, 0.05, 0.059)), PHT, GAP)
    assert kind == "top" and math.isclose(pos[2] - centre[2], PHT + GAP + 0.059 / 2.0, abs_tol=1e-12)


def test_misplaced_task_moves_the_grasp_pose_by_the_placement_error():
    def tcp(**err) -> np.ndarray:
        env = gym.make("TendonHand/HandGrasp-v0", objects="cylinder_d70_rigid", bank_backend="python").unwrapped
        env.task = MisplacedGraspTask("cylinder_d70_rigid", env.task.jitter, env.task.approach_gap, **err)
        env.reset(seed=0)
        out = env.task.grasp_tcp.copy()
        env.close()
        return out

    base = tcp()
    # dx: the believed front surface nearer the arm -> the hand stops dx short; dy: the object farther toward
    # the fingertips (world -y) -> the hand is dy farther +y than it should be
    assert np.allclose(tcp(dx=0.006) - base, [-0.006, 0.0, 0.0], atol=1e-9)
    assert np.allclose(tcp(dy=0.015) - base, [0.0, 0.015, 0.0], atol=1e-9)
    # dw: same front surface; the placement of a wider object: farther out along the fingers, wider gap
    d = tcp(dw=0.01) - base
    assert np.allclose(d, [-(power_grasp_clearance(0.08) - power_grasp_clearance(0.07)),
                           power_grasp_x((0.08, 0.08, 0.1)) - power_grasp_x((0.07, 0.07, 0.1)), 0.0], atol=1e-9)


# ---------------------------------------------------------------------------------------- the grasp itself
def test_power_opposition_target_is_the_thumbs_95_deg():
    # the placement above was measured with this target (the CMC counts the C twin also defaults to)
    assert GraspConfig().power.cmc_target == int(round(95 * CMC_COUNTS_PER_DEG))


# (object, seed): units the old placement lost (experiments.hand_grasp --trials 3 seeds): the rigid 70 mm
# cylinder knocked over in the descent, the 80 mm spheres squeezed out of the ring (rigid: dropped in the
# hold; soft3: three fingers UNSTABLE, ABORTED). (The rigid 90/60 cone's unit 0 is dropped by both.)
LOST = [("cylinder_d70_rigid", 1), ("sphere_d80_rigid", 0), ("sphere_d80_soft3", 0)]


@pytest.mark.parametrize("obj,seed", LOST)
def test_rule_based_grasp_lifts_and_holds_the_objects_the_old_placement_lost(obj, seed):
    ctrl = RuleBasedHandGrasp(grasp="power", thresholds=HAND_THRESHOLDS)
    env = gym.make("TendonHand/HandGrasp-v0", objects=obj, randomise=True, device_controller=ctrl).unwrapped
    out = run_episode(env, ctrl, seed=seed)
    env.close()
    info = out["info"]
    events = [e for _, e, _ in out["record"].hand_events]
    assert info["is_success"] and not info["fracture"] and not info["dropped"], (events, info["lift"])
    assert info["lift"] >= 0.045  # the task's LIFT_OK, held 2 s
    # the grasp layer's sequence in order (a finger may be lost on the way: the soft3 sphere loses two)
    main = ("GRASP_STARTED", "OPPOSED", "ALL_CONTACT", "READY", "LIFT_CONFIRMED")
    assert [e for e in events if e in main] == list(main), events
