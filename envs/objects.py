"""Test objects of the finger bench (Fig. 9c): the 50 mm cylinder, rigid (PA12) or soft (TPU gyroid).

Soft-object model (chosen by measurement, see ``experiments/soft_model_choice``): a *lumped compliant
object*, i.e. a rigid static core carrying a rigid cylindrical shell on two prismatic joints in the
finger's flexion plane, held by an isotropic linear spring-damper. PyBullet's per-body
``contactStiffness`` was the other candidate; pressed with a static 2-20 N load it indented only
0.25-0.34 of F/k (3-4x stiffer than set, the factor varying with load) and let a 20 N load tunnel
through at 500 N/m, so it cannot give the known force-deflection law the estimator is evaluated against. The shell law is exact (F = k * s),
stable at 1 kHz, and its deflection is the ground-truth deformation reported in ``info``.

Fixture placement: the cylinder centre is computed from the finger's kinematics so that contact happens
at the paper's measured angles (adaptive: MCP 44.2 deg then PIP 54.8 deg; distal-only: the pad touches
at MCP 57.6 deg with the PIP still at its initial angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Tuple

import numpy as np
import pybullet as pb

from hand_urdf.params import DEG, FingerParams, FingertipPad

from .bullet_sim import BulletSim

CYLINDER_DIAMETER = 50.0e-3  # paper Section IV-C
CYLINDER_LENGTH = 40.0e-3


@dataclass(frozen=True)
class Material:
    """A test-object material: shell stiffness [N/m] (None = rigid) and damping [N*s/m]."""

    name: str
    stiffness: float | None
    damping: float = 0.0
    friction: float = 0.8
    travel: float = 15.0e-3  # deformation at which the shell bottoms on the core


# Soft stiffnesses follow Gibson-Ashby scaling (E ~ density^2 for bending-dominated lattices, so
# 12/6/3 % infill ~ 16:4:1), then set by measurement so that the loading slopes match Table III.
MATERIALS: Dict[str, Material] = {
    "rigid": Material("rigid", None, friction=0.8),
    "soft12": Material("soft12", 2900.0, damping=6.0, friction=0.9),
    "soft6": Material("soft6", 1000.0, damping=4.0, friction=0.9),
    "soft3": Material("soft3", 650.0, damping=3.0, friction=0.9),
}

GRASPS = ("adaptive", "distal_only")
# Contact angles (absolute, deg) the fixture is placed for: Table III "actual" angles, rigid object.
CONTACT_ANGLES_DEG = {"adaptive": (44.2, 54.8), "distal_only": (57.6, 15.0)}
# Where along the distal phalanx the distal-only grasp touches (fraction of its length from the PIP).
DISTAL_ONLY_CONTACT_FRACTION = 0.8


def material(name: str) -> Material:
    try:
        return MATERIALS[name]
    except KeyError:
        raise ValueError(f"stiffness must be one of {sorted(MATERIALS)}, got {name!r}") from None


def _rot(q: float) -> np.ndarray:
    return np.array([[math.cos(q), -math.sin(q)], [math.sin(q), math.cos(q)]])


def cylinder_centre(finger: FingerParams, pad: FingertipPad, grasp: str,
                    radius: float = CYLINDER_DIAMETER / 2.0) -> Tuple[float, float]:
    """Cylinder centre (u, v) [m] in the finger's flexion plane (u forward, v palmar) for a grasp.

    adaptive: tangent to the proximal phalanx's palmar face at MCP 44.2 deg and to the pad at
    (44.2, 54.8) deg. distal_only: tangent to the pad at 80 % of the distal length at (57.6, 15) deg.
    """
    if grasp not in GRASPS:
        raise ValueError(f"grasp must be one of {GRASPS}, got {grasp!r}")
    q1, q2 = (a * DEG for a in CONTACT_ANGLES_DEG[grasp])
    half = finger.thickness / 2.0
    r1, r12 = _rot(q1), _rot(q1 + q2)
    pip = r1 @ np.array([finger.proximal_length, 0.0])
    n2 = r12 @ np.array([0.0, 1.0])
    if grasp == "adaptive":
        n1 = r1 @ np.array([0.0, 1.0])
        a = np.vstack([n1, n2])
        b = np.array([half + radius, n2 @ pip + half + pad.thickness + radius])
        return tuple(np.linalg.solve(a, b))  # type: ignore[return-value]
    point = pip + r12 @ np.array([DISTAL_ONLY_CONTACT_FRACTION * finger.distal_length, half + pad.thickness])
    return tuple(point + radius * n2)  # type: ignore[return-value]


class CylinderObject:
    """The bench cylinder, axis along the joint axes (y), fixed to the fixture."""

    def __init__(self, sim: BulletSim, centre_uv: Tuple[float, float], mat: Material,
                 gravity: Tuple[float, float, float], radius: float = CYLINDER_DIAMETER / 2.0) -> None:
        self.sim = sim
        self.material = mat
        self.radius = radius
        c = sim.client
        # finger frame: x = u, z = -v
        self.position = (centre_uv[0], 0.0, -centre_uv[1])
        along_y = c.getQuaternionFromEuler((math.pi / 2.0, 0.0, 0.0))
        # the cylinder's axis is turned onto y in the shape frame, so joint axes stay in the finger frame
        shape = c.createCollisionShape(pb.GEOM_CYLINDER, radius=radius, height=CYLINDER_LENGTH,
                                       collisionFrameOrientation=along_y)
        colour = [0.2, 0.45, 0.8, 1.0] if mat.stiffness is None else [0.3, 0.75, 0.4, 1.0]
        visual = c.createVisualShape(pb.GEOM_CYLINDER, radius=radius, length=CYLINDER_LENGTH, rgbaColor=colour,
                                     visualFrameOrientation=along_y)
        self.joints: list[int] = []
        if mat.stiffness is None:
            self.body = c.createMultiBody(0.0, shape, visual, basePosition=self.position)
            c.changeDynamics(self.body, -1, lateralFriction=mat.friction)
            self._shell_link = -1
        else:
            slider_mass, shell_mass = 1.0e-3, 30.0e-3
            self.body = c.createMultiBody(
                0.0, -1, -1, basePosition=self.position,
                linkMasses=[slider_mass, shell_mass], linkCollisionShapeIndices=[-1, shape],
                linkVisualShapeIndices=[-1, visual], linkPositions=[[0, 0, 0], [0, 0, 0]],
                linkOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]], linkInertialFramePositions=[[0, 0, 0], [0, 0, 0]],
                linkInertialFrameOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]], linkParentIndices=[0, 1],
                linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC], linkJointAxis=[[1, 0, 0], [0, 0, 1]])
            self.joints = [0, 1]
            sim.free_joints(self.body, self.joints)
            for j in self.joints:
                c.changeDynamics(self.body, j, jointLowerLimit=-mat.travel, jointUpperLimit=mat.travel)
            c.changeDynamics(self.body, 1, lateralFriction=mat.friction)
            self._shell_link = 1
            # the fixture holds the shell against gravity: the spring's rest position is its zero
            self._gravity_hold = (-(slider_mass + shell_mass) * gravity[0], -shell_mass * gravity[2])
        self.deflection = (0.0, 0.0)
        self.deflection_rate = (0.0, 0.0)

    @property
    def contact_link(self) -> int:
        return self._shell_link

    def reset(self) -> None:
        for j in self.joints:
            self.sim.client.resetJointState(self.body, j, 0.0, 0.0)
        self.deflection = (0.0, 0.0)
        self.deflection_rate = (0.0, 0.0)

    def sense(self) -> None:
        if not self.joints:
            return
        states = self.sim.client.getJointStates(self.body, self.joints)
        self.deflection = (states[0][0], states[1][0])
        self.deflection_rate = (states[0][1], states[1][1])

    def actuate(self) -> None:
        """Shell spring-damper forces for this tick (no-op for a rigid object)."""
        if not self.joints:
            return
        k, d = self.material.stiffness, self.material.damping
        forces = [-k * s - d * v + g for s, v, g in zip(self.deflection, self.deflection_rate, self._gravity_hold)]
        self.sim.client.setJointMotorControlArray(self.body, self.joints, pb.TORQUE_CONTROL, forces=forces)

    @property
    def deformation(self) -> float:
        """Shell displacement magnitude [m]: the object's ground-truth deformation."""
        return math.hypot(*self.deflection)
