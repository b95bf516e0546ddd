"""The ``Arm`` robot: the RB5-850 with the hand on its flange, one merged multibody, moved by Cartesian
end-effector targets through inverse kinematics at the control rate (DESIGN.md "The hand on the arm").

The body is ``hand_urdf/urdf/rb5_850_hand.urdf`` (:func:`hand_urdf.arm.arm_hand_urdf`): arm joints
base..wrist3, the wrist adapter, then the hand with its own joint names, so the :class:`~envs.hand.Hand`
robot drives the same body id (``Arm.body``). This class owns the six arm joints only.

**End effector (TCP)**: a point fixed in the palm frame P (x toward the fingers, z dorsal), by default the
centre of the palm's palmar face (the palm box's centre moved half its thickness to -z_P); its orientation is
the palm frame's. ``ee_pose()`` and the targets of ``set_ee_target`` / ``ik_reset`` are this point and
the palm frame's quaternion (xyzw), both in the world.

**Control** (one call of ``set_ee_target`` or ``move_ee`` per control step of period ``control_dt``):

1. Cartesian limits of a collaborative arm: from the *measured* TCP pose, the commanded pose moves
   toward the target along the straight line (and the rotation along its geodesic, in step, so both
   arrive together) with a trapezoidal speed profile: at most 0.25 m/s (the reduced speed of ISO
   10218-1 for collaborative operation; the RB5's nameplate TCP speed is 1 m/s) and 1.0 rad/s, at most
   1 m/s^2 and 4 rad/s^2 more than the last step's speed, and braking to rest at the target (all ours
   but the 0.25 m/s). Starting from the measured pose means a lagging arm never catches up faster than
   the limits. The steps aim at 97 % (linear) and 90 % (angular) of the limits so that the per-tick
   speed stays below them (:data:`CARTESIAN_MARGIN`).
2. ``calculateInverseKinematics`` on the palm link (the TCP target moved back to the palm origin),
   damped least squares with jointDamping 0.01 (0.1 needs ~20 iterations for a 5 mm step, 0.01 three
   to five), up to ``ik_iterations`` = 10 iterations from the body's current state, clipped to the joint
   limits. Bullet's null-space variant (joint limits + rest pose) is used only for the first round of
   ``ik_reset``, to pick the branch of :data:`REST_POSE`: it stops millimetres short of the target.
3. Joint servo: every arm joint is sent ``v = (q_ik - q) / control_dt``, scaled down as a vector so that
   no joint exceeds 99 % of 3.14 rad/s (joint.yaml's velocity), in Bullet's POSITION_CONTROL with
   positionGain 0, velocityGain 1, the joint's effort (``hand_urdf.arm``: 150 / 28 N m) as the force
   bound and 3.14 rad/s as Bullet's ``maxVelocity`` clamp. A zero position gain makes the motor a
   velocity constraint that holds ``v`` for the whole control period, so the joint lands on ``q_ik`` at
   its end; a nonzero gain would add ``kp (q_ik - q) / dt`` on top and overshoot the speed limits (the
   position loop is the ``1 / control_dt`` feedback above, closed at the control rate).

**Collisions**: link0..link3 (base, shoulder, upper arm, forearm) take part in no contact (group 0,
mask 0): above a table, with the hand 10-40 cm over it, they cannot reach it or the objects. The wrist
links (link4, link5, link6), the flange and the wrist adapter do collide with other bodies. Pairs of the
same body never collide unless ``self_collision=True``; then the pairs that touch or overlap at the
mount are disabled (:data:`MOUNT_PAIRS`).

Physics settings for the arm and hand (:func:`configure_physics`): 20 solver iterations and
``solverResidualThreshold`` 1e-4 (10 iterations let the finger joints pass their limits, earlier
measurements in issue 9).

Hot path: pybullet's module functions are bound once with ``physicsClientId`` (BulletClient's
``__getattr__`` builds a wrapper per call).
"""

from __future__ import annotations

import functools
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import pybullet as pb

from hand_urdf import URDF_DIR
from hand_urdf.arm import ARM_HAND_URDF_NAME, DEFAULT_ARM, ArmParams

from .bullet_sim import BulletSim

ARM_HAND_URDF = URDF_DIR / ARM_HAND_URDF_NAME

LINEAR_SPEED = 0.25     # [m/s] ISO 10218-1 reduced speed for collaborative operation
ANGULAR_SPEED = 1.0     # [rad/s] ours, see the module docstring
# [m/s^2], [rad/s^2] ours: the TCP speed ramps up and brakes (trapezoidal profile, ~0.25 s to full speed).
# Without them the speed steps from 0 to 0.25 m/s in one 1 ms tick (250 m/s^2 on the hand): measured, the
# finger joints then leave their extension stops by up to 0.75 deg (0.41 deg with the profile, the limit-row
# jolt described in tests/test_arm_robot.py).
LINEAR_ACCELERATION = 1.0
ANGULAR_ACCELERATION = 4.0
# how far move_ee's goal may run ahead of the measured pose [m], [rad]
GOAL_LEAD = 0.05
GOAL_LEAD_ANGLE = 0.25
# The controller's steps aim below the limits: within one control period the joints move on a straight
# line in joint space, whose image in Cartesian space is not travelled at constant speed (measured: the
# per-tick TCP speed peaks up to 1.1 % above the period's mean at 0.25 m/s, the angular speed up to 7.5 %
# at 1 rad/s), and Bullet's velocity constraint lands up to 0.07 % above its target (3.1421 rad/s for 3.14).
CARTESIAN_MARGIN = 0.97
ANGULAR_MARGIN = 0.90
JOINT_MARGIN = 0.99
SOLVER_ITERATIONS = 20
SOLVER_RESIDUAL = 1e-4

# links that never take part in a contact: far from the table and the objects in every task pose
NO_CONTACT_LINKS = ("link0", "link1", "link2", "link3")
# pairs inside the merged body that touch where the hand meets the flange (measured: the only link pairs
# across arm, adapter and palm within 2 mm of each other, at REST_POSE, at zero and at a palm-sideways pose)
MOUNT_PAIRS = (("wrist_adapter", "palm"), ("flange", "wrist_adapter"), ("link6", "flange"))

# elbow up, the hand palm down with the fingers along +x, its TCP ~(0.5, 0, 0.25) m from the base (the
# rounded IK solution there): the arm's start and the IK's rest pose, so episode starts pick this branch
REST_POSE = (0.3, 0.0, 2.2, 0.9, -1.2, 0.0)


def configure_physics(sim: BulletSim, solver_iterations: int = SOLVER_ITERATIONS,
                      residual: float = SOLVER_RESIDUAL) -> None:
    """Solver settings measured for the hand on the arm (module docstring)."""
    sim.client.setPhysicsEngineParameter(numSolverIterations=solver_iterations, solverResidualThreshold=residual)


# ------------------------------------------------------------------------------------------ rotations


def quat_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (3, 3) (Shepperd's method)."""
    t = np.trace(r)
    if t > 0.0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = np.array([(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s])
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-300))
        q = np.empty(4)
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        q[3] = (r[k, j] - r[j, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def rotvec_to_matrix(v: Sequence[float]) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation vector [rad] (axis * angle), Rodrigues' formula."""
    v = np.asarray(v, dtype=float)
    a = float(np.linalg.norm(v))
    if a < 1e-12:
        return np.eye(3)
    k = v / a
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(a) * kx + (1.0 - math.cos(a)) * (kx @ kx)


def matrix_to_rotvec(r: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] of a rotation matrix, angle in [0, pi]."""
    x, y, z, w = matrix_to_quat(r)
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.zeros(3)
    return np.array([x, y, z]) * (2.0 * math.atan2(s, w) / s)


def rotation_angle(r: np.ndarray) -> float:
    """Angle [rad] of a rotation matrix, in [0, pi] (from the quaternion's atan2: acos of the trace loses
    ~1e-4 rad near zero to rounding)."""
    x, y, z, w = matrix_to_quat(r)
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w)


# ----------------------------------------------------------------------------------------------- robot


class Arm:
    """The RB5-850 with the hand, one multibody in ``sim`` (fixed base at ``base_position``).

    ``control_dt`` [s] is the period between ``set_ee_target`` / ``move_ee`` calls (the env's control
    period; 1e-3 for a call every tick). ``tcp_offset`` (3,) [m] is the TCP in the palm frame (default:
    the centre of the palmar face).
    """

    def __init__(self, sim: BulletSim, base_position: Sequence[float] = (0.0, 0.0, 0.0),
                 base_orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0), control_dt: float = 0.02,
                 linear_speed: float = LINEAR_SPEED, angular_speed: float = ANGULAR_SPEED,
                 linear_acceleration: float = LINEAR_ACCELERATION,
                 angular_acceleration: float = ANGULAR_ACCELERATION,
                 tcp_offset: Optional[Sequence[float]] = None, ik_iterations: int = 10,
                 ik_residual: float = 1e-6, ik_damping: float = 0.01,
                 self_collision: bool = False, arm: ArmParams = DEFAULT_ARM) -> None:
        self.sim = sim
        self.params = arm
        self.control_dt = float(control_dt)
        self.linear_speed = float(linear_speed)
        self.angular_speed = float(angular_speed)
        self.linear_acceleration = float(linear_acceleration)
        self.angular_acceleration = float(angular_acceleration)
        self._speed = (0.0, 0.0)   # the TCP speeds commanded in the last control step [m/s], [rad/s]
        self.ik_iterations = int(ik_iterations)
        self.ik_residual = float(ik_residual)
        self.ik_damping = float(ik_damping)
        cid = sim.client._client
        self.client_id = cid
        # implicit cylinders: without the flag PyBullet turns the URDF's primitive cylinders (the arm links)
        # into convex-hull meshes, which cost AABB and narrow-phase time (HandGrasp runs bit-identical)
        flags = pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER
        if self_collision:
            flags |= pb.URDF_USE_SELF_COLLISION | pb.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
        self.body = pb.loadURDF(str(ARM_HAND_URDF), basePosition=list(base_position),
                                baseOrientation=list(base_orientation), useFixedBase=True, flags=flags,
                                physicsClientId=cid)
        b = self.body
        # bound once: the hot path makes no wrapper lookups
        self._get_joint_states = functools.partial(pb.getJointStates, b, physicsClientId=cid)
        self._get_link_state = functools.partial(pb.getLinkState, b, physicsClientId=cid)
        self._reset_joint = functools.partial(pb.resetJointState, b, physicsClientId=cid)
        self._motor = functools.partial(pb.setJointMotorControlMultiDofArray, b, physicsClientId=cid)
        self._ik = functools.partial(pb.calculateInverseKinematics, b, physicsClientId=cid)

        self.joints: Dict[str, int] = {}
        self.links: Dict[str, int] = {pb.getBodyInfo(b, physicsClientId=cid)[0].decode(): -1}
        movable: List[int] = []
        lower: List[float] = []
        upper: List[float] = []
        for i in range(pb.getNumJoints(b, physicsClientId=cid)):
            info = pb.getJointInfo(b, i, physicsClientId=cid)
            self.joints[info[1].decode()] = i
            self.links[info[12].decode()] = i
            if info[2] != pb.JOINT_FIXED:
                movable.append(i)
                lower.append(info[8])
                upper.append(info[9])
        self.arm_joint_names: Tuple[str, ...] = arm.joint_names
        self.arm_joints: List[int] = [self.joints[n] for n in self.arm_joint_names]
        self.palm_link: int = self.links["palm"]
        # calculateInverseKinematics works on every DOF of the body (arm and hand): its arrays are in DOF
        # order, the movable joints by index
        self._dof = movable
        self._arm_dof = [movable.index(j) for j in self.arm_joints]
        self._lower = lower
        self._upper = upper
        self._ranges = [u - l for l, u in zip(lower, upper)]
        self._damping = [self.ik_damping] * len(movable)
        self._arm_lower = np.array([lower[i] for i in self._arm_dof])
        self._arm_upper = np.array([upper[i] for i in self._arm_dof])
        self.velocity_limit = np.array([j.velocity for j in arm.joints])      # [rad/s]
        self.effort_limit = np.array([j.effort for j in arm.joints])          # [N m]
        self._forces = [[float(f)] for f in self.effort_limit]
        self._maxvel = [[float(v)] for v in self.velocity_limit]
        self._zero_gains = [0.0] * 6
        self._one_gains = [1.0] * 6
        self.tcp_offset = np.asarray(tcp_offset if tcp_offset is not None else self._palm_face_centre(),
                                     dtype=float)
        self._set_contacts(self_collision)
        self._q_ik = np.asarray(REST_POSE, dtype=float)
        self.reset(REST_POSE)

    # ------------------------------------------------------------------------------------------- set-up

    def _palm_face_centre(self) -> np.ndarray:
        """Centre of the palm box's palmar face (-z_P) in the palm frame [m], read from the body."""
        cid = self.client_id
        shape = pb.getCollisionShapeData(self.body, self.palm_link, physicsClientId=cid)[0]
        if shape[2] != pb.GEOM_BOX:
            raise ValueError("the palm's collision shape is not a box")
        # the collision frame is given relative to the link's inertial frame
        inertial_pos = np.asarray(pb.getDynamicsInfo(self.body, self.palm_link, physicsClientId=cid)[3])
        inertial_orn = pb.getDynamicsInfo(self.body, self.palm_link, physicsClientId=cid)[4]
        centre = inertial_pos + quat_to_matrix(inertial_orn) @ np.asarray(shape[5])
        return centre + np.array([0.0, 0.0, -shape[3][2] / 2.0])

    def _set_contacts(self, self_collision: bool) -> None:
        cid = self.client_id
        for name in NO_CONTACT_LINKS:
            pb.setCollisionFilterGroupMask(self.body, self.links[name], 0, 0, physicsClientId=cid)
        if self_collision:
            for a, b in MOUNT_PAIRS:
                pb.setCollisionFilterPair(self.body, self.body, self.links[a], self.links[b], 0,
                                          physicsClientId=cid)

    # -------------------------------------------------------------------------------------------- state

    def reset(self, q: Sequence[float]) -> None:
        """Put the arm at joint angles ``q`` (6,) [rad] at rest, holding there."""
        q = np.asarray(q, dtype=float)
        for j, angle in zip(self.arm_joints, q, strict=True):
            self._reset_joint(j, float(angle), 0.0)
        self._q_ik = q.copy()
        self._speed = (0.0, 0.0)
        p, quat = self.ee_pose()
        self._goal = (p, quat_to_matrix(quat))   # move_ee's goal: where the arm is
        self._servo(np.zeros(6))

    def joint_angles(self) -> np.ndarray:
        """Arm joint angles (6,) [rad]."""
        return np.array([s[0] for s in self._get_joint_states(self.arm_joints)])

    def joint_velocities(self) -> np.ndarray:
        """Arm joint velocities (6,) [rad/s]."""
        return np.array([s[1] for s in self._get_joint_states(self.arm_joints)])

    def palm_pose(self) -> Tuple[np.ndarray, np.ndarray]:
        """Palm frame origin (3,) [m] and rotation R_hand (3, 3) in the world."""
        s = self._get_link_state(self.palm_link, computeForwardKinematics=1)
        return np.asarray(s[4]), quat_to_matrix(s[5])

    def ee_pose(self) -> Tuple[np.ndarray, np.ndarray]:
        """TCP position (3,) [m] and the palm frame's orientation quaternion (4,) xyzw, in the world."""
        s = self._get_link_state(self.palm_link, computeForwardKinematics=1)
        return np.asarray(s[4]) + quat_to_matrix(s[5]) @ self.tcp_offset, np.asarray(s[5])

    def hand_rotation(self) -> np.ndarray:
        """R_hand (3, 3): the palm frame's axes (columns) in the world."""
        return quat_to_matrix(self._get_link_state(self.palm_link, computeForwardKinematics=1)[5])

    def gravity_in_palm(self) -> np.ndarray:
        """The world's gravity (3,) [m/s^2] in the palm frame, R_hand^T g (what loads the finger model)."""
        return self.hand_rotation().T @ np.asarray(self.sim.gravity, dtype=float)

    # --------------------------------------------------------------------------------------------- IK

    def _palm_target(self, position: Sequence[float], rotation: np.ndarray) -> np.ndarray:
        return np.asarray(position, dtype=float) - rotation @ self.tcp_offset

    def solve_ik(self, position: Sequence[float], orientation: Sequence[float],
                 null_space: bool = False) -> np.ndarray:
        """Arm joint angles (6,) [rad] that put the TCP at ``position`` (3,) [m] with the palm frame at
        ``orientation`` (xyzw), world frame, by ``calculateInverseKinematics`` on the palm link started
        from the body's current state, clipped to the joint limits.

        ``null_space=True`` passes the joint limits and :data:`REST_POSE` (the hand's DOFs rest where they
        are: the palm does not depend on them) to Bullet's null-space solver, which picks the branch
        nearest the rest pose but stops short of the target (measured 3.8 mm after 30 IK + reset rounds,
        the rest pose pulling): ``ik_reset`` uses it for its first round only; the plain damped least
        squares converges to 1e-8 m.
        """
        rot = quat_to_matrix(orientation)
        target = self._palm_target(position, rot).tolist()
        kw = {}
        if null_space:
            rest = [s[0] for s in self._get_joint_states(self._dof)]
            for k, i in enumerate(self._arm_dof):
                rest[i] = REST_POSE[k]
            kw = dict(lowerLimits=self._lower, upperLimits=self._upper, jointRanges=self._ranges, restPoses=rest)
        # no currentPositions: with it Bullet's iterations do not converge (measured 70 mm off)
        sol = self._ik(self.palm_link, target, list(orientation), maxNumIterations=self.ik_iterations,
                       residualThreshold=self.ik_residual, jointDamping=self._damping, **kw)
        q = np.array([sol[i] for i in self._arm_dof])
        return np.clip(q, self._arm_lower, self._arm_upper)

    def pose_error(self, position: Sequence[float], orientation: Sequence[float]) -> Tuple[float, float]:
        """TCP position error [m] and orientation error [rad] of the current state against a pose."""
        p, q = self.ee_pose()
        d = quat_to_matrix(q).T @ quat_to_matrix(orientation)
        return float(np.linalg.norm(p - np.asarray(position))), rotation_angle(d)

    def ik_reset(self, position: Sequence[float], orientation: Sequence[float], tol_position: float = 1e-3,
                 tol_angle: float = math.radians(0.5), rounds: int = 50,
                 from_rest: bool = True) -> Tuple[float, float]:
        """Reset the arm (resetJointState) to an IK solution of the TCP pose, iterating IK + reset until
        the error is below ``tol_position`` [m] and ``tol_angle`` [rad]; returns the final errors.
        ``from_rest``: start from :data:`REST_POSE` (the same branch whatever the previous episode did).
        Raises ``ValueError`` when the pose is not reached (out of the workspace)."""
        err = (math.inf, math.inf)
        if from_rest:
            self.reset(REST_POSE)
        for k in range(rounds):
            self.reset(self.solve_ik(position, orientation, null_space=k == 0))
            err = self.pose_error(position, orientation)
            if err[0] < tol_position and err[1] < tol_angle:
                return err
        raise ValueError(f"ik_reset: pose not reached after {rounds} rounds "
                         f"({err[0] * 1e3:.2f} mm, {math.degrees(err[1]):.2f} deg)")

    # ---------------------------------------------------------------------------------------- control

    def _servo(self, velocity: np.ndarray) -> None:
        """Joint velocity servo (6,) [rad/s] through POSITION_CONTROL (module docstring, step 3)."""
        self._motor(self.arm_joints, pb.POSITION_CONTROL,
                    targetPositions=[[float(v)] for v in self._q_ik],
                    targetVelocities=[[float(v)] for v in velocity], forces=self._forces,
                    positionGains=self._zero_gains, velocityGains=self._one_gains, maxVelocities=self._maxvel)

    def set_ee_target(self, position: Sequence[float], orientation: Sequence[float]) -> None:
        """Move the TCP toward ``position`` (3,) [m] with the palm at ``orientation`` (xyzw), world frame,
        for one control period, within the Cartesian and joint speed limits (module docstring)."""
        p, q = self.ee_pose()
        r_now = quat_to_matrix(q)
        r_goal = quat_to_matrix(orientation)
        self._goal = (np.asarray(position, dtype=float).copy(), r_goal)
        dp = self._goal[0] - p
        rv = matrix_to_rotvec(r_goal @ r_now.T)            # world-frame rotation still to go
        dist, ang = float(np.linalg.norm(dp)), float(np.linalg.norm(rv))
        t = self.control_dt
        # trapezoidal profile: at most the speed limit, at most one step of acceleration above the last
        # step's speed, and no faster than what brakes to rest at the target
        v = min(CARTESIAN_MARGIN * self.linear_speed, self._speed[0] + self.linear_acceleration * t,
                math.sqrt(2.0 * self.linear_acceleration * dist))
        w = min(ANGULAR_MARGIN * self.angular_speed, self._speed[1] + self.angular_acceleration * t,
                math.sqrt(2.0 * self.angular_acceleration * ang))
        s = 1.0
        if dist > v * t:
            s = v * t / dist
        if ang > w * t:
            s = min(s, w * t / ang)
        self._speed = (s * dist / t, s * ang / t)
        p_cmd = p + s * dp
        r_cmd = rotvec_to_matrix(s * rv) @ r_now
        self._q_ik = self.solve_ik(p_cmd, matrix_to_quat(r_cmd))
        v = (self._q_ik - self.joint_angles()) / self.control_dt
        peak = float(np.max(np.abs(v) / (JOINT_MARGIN * self.velocity_limit)))
        if peak > 1.0:
            v /= peak
        self._servo(v)

    def move_ee(self, delta_position: Sequence[float], delta_rotvec: Sequence[float]) -> None:
        """Shift the goal by ``delta_position`` (3,) [m] and ``delta_rotvec`` (3,) [rad] (axis * angle),
        both in the world frame, then ``set_ee_target`` it. The goal is the last target (the TCP pose
        after ``reset`` / ``ik_reset``), so a stream of small deltas is a goal moving at delta / control_dt
        that the arm follows with its profile (relative to the *measured* pose, each delta would be a
        target to brake at: never up to speed). The goal stays within :data:`GOAL_LEAD` [m] and
        :data:`GOAL_LEAD_ANGLE` [rad] of the measured pose, so deltas beyond what the arm can follow do not
        pile up."""
        p, q = self.ee_pose()
        r_now = quat_to_matrix(q)
        goal_p = self._goal[0] + np.asarray(delta_position, dtype=float)
        lead = goal_p - p
        d = float(np.linalg.norm(lead))
        if d > GOAL_LEAD:
            goal_p = p + lead * (GOAL_LEAD / d)
        goal_r = rotvec_to_matrix(delta_rotvec) @ self._goal[1]
        rv = matrix_to_rotvec(goal_r @ r_now.T)
        a = float(np.linalg.norm(rv))
        if a > GOAL_LEAD_ANGLE:
            goal_r = rotvec_to_matrix(rv * (GOAL_LEAD_ANGLE / a)) @ r_now
        self.set_ee_target(goal_p, matrix_to_quat(goal_r))
