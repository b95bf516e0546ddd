"""The hand on the RB5-850 as one multibody (rb5_850_hand.urdf) and the ``envs.arm.Arm`` robot: joints and
limits of both source URDFs, FK against ``hand_urdf.arm``, the mount, IK reach, speed limits, the fingers
on their stops while the arm moves, R_hand and gravity in the palm, contact exclusion."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as pb
import pytest

from hand_urdf import DEFAULT_HAND, URDF_DIR, generated_files, hand_urdf
from hand_urdf.arm import (ARM_HAND_URDF_NAME, ARM_URDF_NAME, DEFAULT_ARM, DEFAULT_MOUNT, arm_hand_urdf, flange_pose,
                           palm_pose)
from hand_urdf.params import LATE_PIP
from envs.arm import (ANGULAR_SPEED, LINEAR_SPEED, MOUNT_PAIRS, NO_CONTACT_LINKS, REST_POSE, Arm,
                      configure_physics, matrix_to_quat, quat_to_matrix, rotation_angle)
from envs.bullet_sim import BulletSim
from envs.object_library import table_plane

DEG = math.pi / 180.0
JOINT_SPEED = 3.14  # rad/s, rbpodo_description/robots/rb5_850e/joint.yaml
DOWN = np.eye(3)                                                  # palmar side (-z_P) toward the table
# palm facing -y, fingers +x, thumb (+y_P) up; thumb down, the thumb reaches the table below 10 cm
SIDE = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _joints_of(text: str) -> dict:
    root = ET.fromstring(text)
    out = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        out[j.get("name")] = (j.get("type"), None if lim is None else
                              tuple(float(lim.get(k)) for k in ("lower", "upper", "effort", "velocity")))
    return out


@pytest.fixture()
def sim():
    s = BulletSim(solver_iterations=20)
    configure_physics(s)
    table_plane(s)
    yield s
    s.close()


def _free_hand(sim: BulletSim, arm: Arm):
    """Hand joints as the Hand robot leaves them: tendon joints torque-controlled, pushed onto their
    extension stops by the springs' LATE_PIP preload (k_joint * preload angle, Table I / Section IV-C);
    CMC held by its worm (position), pads on their springs' rest (held at 0). Returns the tendon joints
    {name: index} and ``hold()``, which re-sends the torques (Bullet applies a TORQUE_CONTROL torque for
    one step; the Hand robot writes them every tick)."""
    c = sim.client
    k = DEFAULT_HAND.springs.joint_stiffness
    torques = {}
    for f in DEFAULT_HAND.fingers:
        torques[f"{f.name}_mcp"] = -k * LATE_PIP.mcp
        torques[f"{f.name}_pip"] = -k * LATE_PIP.pip
    torques["thumb_ip"] = -k * DEFAULT_HAND.thumb.ip_preload_deg * DEG
    idx = [arm.joints[n] for n in torques]
    for j in idx:  # on the extension stop (the URDF's zero is outside the joint's range)
        c.resetJointState(arm.body, j, c.getJointInfo(arm.body, j)[8], 0.0)
    sim.free_joints(arm.body, idx)
    forces = list(torques.values())

    def hold() -> None:
        c.setJointMotorControlArray(arm.body, idx, pb.TORQUE_CONTROL, forces=forces)

    hold()
    cmc = arm.joints["thumb_cmc"]
    c.setJointMotorControl2(arm.body, cmc, pb.POSITION_CONTROL, targetPosition=DEFAULT_HAND.thumb.cmc_range[0],
                            force=5.0)
    pads = [arm.joints[f"{f.name}_pad"] for f in DEFAULT_HAND.fingers] + [arm.joints["thumb_pad"]]
    c.setJointMotorControlArray(arm.body, pads, pb.POSITION_CONTROL, targetPositions=[0.0] * len(pads),
                                forces=[10.0] * len(pads))
    return {n: arm.joints[n] for n in torques}, hold


def _drive(sim: BulletSim, arm: Arm, position, rotation, seconds: float, per_tick=()) -> None:
    """``set_ee_target`` once per control period for ``seconds``; ``per_tick`` callables after each step."""
    ticks = int(round(arm.control_dt / sim.dt))
    for _ in range(int(round(seconds / arm.control_dt))):
        arm.set_ee_target(position, matrix_to_quat(rotation))
        for _ in range(ticks):
            sim.step()
            for f in per_tick:
                f()


# ------------------------------------------------------------------------------------------ the URDF


def test_merged_urdf_is_generated_from_the_arm_and_hand_texts():
    files = generated_files()
    assert files[ARM_HAND_URDF_NAME] == arm_hand_urdf(hand_urdf())
    assert (URDF_DIR / ARM_HAND_URDF_NAME).read_text(encoding="utf-8") == files[ARM_HAND_URDF_NAME]
    merged = files[ARM_HAND_URDF_NAME]
    # every element of the hand's text is in the merged file verbatim (spliced, not re-typed)
    lines = files["hand.urdf"].splitlines()
    body = lines[next(i for i, line in enumerate(lines) if line.strip().startswith("<link")):-1]
    assert body[-1] == "</robot>" or body[-1].strip() == "</link>"
    assert "\n".join(line for line in body if line != "</robot>") in merged


def test_merged_body_has_every_arm_and_hand_joint_with_their_limits(sim):
    arm = Arm(sim)
    expected = {**_joints_of(generated_files()[ARM_URDF_NAME]), **_joints_of(generated_files()["hand.urdf"])}
    c = sim.client
    kinds = {"revolute": pb.JOINT_REVOLUTE, "prismatic": pb.JOINT_PRISMATIC, "fixed": pb.JOINT_FIXED}
    got = {}
    for i in range(c.getNumJoints(arm.body)):
        info = c.getJointInfo(arm.body, i)
        got[info[1].decode()] = (info[2], (info[8], info[9], info[10], info[11]))
    assert set(expected) | {"adapter_joint", "wrist_mount"} == set(got)
    for name, (kind, lim) in expected.items():
        assert got[name][0] == kinds[kind], name
        if lim is not None:
            np.testing.assert_allclose(got[name][1], lim, rtol=0, atol=1e-6, err_msg=name)
    assert got["adapter_joint"][0] == got["wrist_mount"][0] == pb.JOINT_FIXED
    assert arm.arm_joint_names == ("base", "shoulder", "elbow", "wrist1", "wrist2", "wrist3")
    # arm joints: joint.yaml's +-3.14 rad, 3.14 rad/s; efforts of hand_urdf/arm.py
    for j, name in zip(DEFAULT_ARM.joints, arm.arm_joint_names):
        assert got[name][1] == pytest.approx((-3.14, 3.14, j.effort, JOINT_SPEED))
    # mass: the arm's links, the adapter and the hand's 0.513 kg (Table I)
    # (a fixed base reports mass 0: link0's 4 kg is left out)
    total = sum(c.getDynamicsInfo(arm.body, i)[0] for i in range(c.getNumJoints(arm.body)))
    assert total == pytest.approx(DEFAULT_ARM.total_mass - DEFAULT_ARM.links[0].mass + DEFAULT_MOUNT.mass
                                  + DEFAULT_HAND.palm.hand_mass, abs=1e-6)


CONFIGS = [REST_POSE, (0, 0, 0, 0, 0, 0), (0.3, -0.5, 1.1, -0.7, 0.4, 1.2), (-2.0, 1.2, -1.9, 2.5, -1.3, -0.6),
           (3.0, -3.0, 2.9, -2.8, 3.1, -3.1)]


@pytest.mark.parametrize("q", CONFIGS)
def test_fk_of_the_merged_flange_and_palm_agree_with_hand_urdf_arm(sim, q):
    base = np.array([0.1, -0.2, 0.05])
    arm = Arm(sim, base_position=base)
    arm.reset(q)
    c = sim.client
    flange = c.getLinkState(arm.body, arm.links["flange"], computeForwardKinematics=1)
    p, r = flange_pose(q)
    np.testing.assert_allclose(flange[4], base + p, atol=1e-6)
    np.testing.assert_allclose(quat_to_matrix(flange[5]), r, atol=1e-6)
    p_palm, r_palm = palm_pose(q)
    pos, rot = arm.palm_pose()
    np.testing.assert_allclose(pos, base + p_palm, atol=1e-6)
    np.testing.assert_allclose(rot, r_palm, atol=1e-6)
    # the mount: fingers (x_P) along the tool axis -y_F, palmar side (-z_P) toward +z_F, the wrist 15 mm
    # beyond the flange on the tool axis
    np.testing.assert_allclose(rot[:, 0], -r[:, 1], atol=1e-6)
    np.testing.assert_allclose(-rot[:, 2], r[:, 2], atol=1e-6)
    np.testing.assert_allclose(pos - flange[4], -DEFAULT_MOUNT.length * r[:, 1], atol=1e-6)


# ------------------------------------------------------------------------------------------ readouts


@pytest.mark.parametrize("rotation, g_palm", [(DOWN, (0.0, 0.0, -9.81)), (SIDE, (0.0, -9.81, 0.0))])
def test_hand_rotation_is_the_palm_link_frame_and_feeds_gravity(sim, rotation, g_palm):
    arm = Arm(sim)
    arm.ik_reset([0.5, 0.0, 0.25], matrix_to_quat(rotation))
    link = sim.client.getLinkState(arm.body, arm.palm_link, computeForwardKinematics=1)
    # (atol: Bullet's quaternion is unit to ~1e-7)
    np.testing.assert_allclose(arm.hand_rotation(), np.reshape(sim.client.getMatrixFromQuaternion(link[5]), (3, 3)),
                               atol=1e-6)
    assert rotation_angle(arm.hand_rotation().T @ rotation) < 0.5 * DEG
    # palm down: gravity toward the palmar side (-z_P); sideways, thumb up: along -y_P
    np.testing.assert_allclose(arm.gravity_in_palm(), g_palm, atol=9.81 * math.sin(0.5 * DEG))
    pos, quat = arm.ee_pose()
    np.testing.assert_allclose(pos, np.asarray(link[4]) + arm.hand_rotation() @ arm.tcp_offset, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(quat), arm.hand_rotation(), atol=1e-12)


def test_tcp_is_the_centre_of_the_palmar_face(sim):
    arm = Arm(sim)
    p = DEFAULT_HAND.palm
    # the palm box of hand.urdf: from the wrist to 12 mm short of the palm length, p.thickness thick
    assert arm.tcp_offset == pytest.approx(((p.length - 0.012) / 2.0, 0.0, -p.thickness / 2.0), abs=1e-9)


# ------------------------------------------------------------------------------------------------ IK

TARGETS = [(x, y, h, name, rot) for (x, y) in ((0.5, 0.0), (0.4, -0.25), (0.45, 0.2)) for h in (0.10, 0.25, 0.40)
           for name, rot in (("down", DOWN), ("side", SIDE))]


@pytest.mark.parametrize("x, y, h, name, rotation", TARGETS)
def test_ik_reset_reaches_workspace_poses(sim, x, y, h, name, rotation):
    """Hand 10-40 cm above the table, palm down and palm sideways: the 1 mm / 0.5 deg of ik_reset."""
    arm = Arm(sim)
    err = arm.ik_reset([x, y, h], matrix_to_quat(rotation))
    assert err[0] < 1e-3 and err[1] < 0.5 * DEG
    assert np.all(np.abs(arm.joint_angles()) <= 3.14)


@pytest.mark.parametrize("start, goal", [
    ((0.5, 0.0, 0.25, DOWN), (0.4, -0.25, 0.10, SIDE)),
    ((0.45, 0.2, 0.40, SIDE), (0.5, 0.0, 0.10, DOWN)),
    ((0.4, -0.25, 0.40, DOWN), (0.45, 0.2, 0.10, DOWN)),
])
def test_cartesian_targets_are_reached_within_speed_limits(sim, start, goal):
    """A far target through set_ee_target at 50 Hz: reached within 2 mm / 1 deg after settling; on the way
    no arm joint faster than 3.14 rad/s and the TCP no faster than the Cartesian limit (0.25 m/s, 1 rad/s)."""
    arm = Arm(sim, control_dt=0.02)
    _, hold = _free_hand(sim, arm)
    arm.ik_reset(start[:3], matrix_to_quat(start[3]))
    goal_p, goal_r = np.asarray(goal[:3]), goal[3]
    state = {"p": arm.ee_pose()[0], "r": arm.hand_rotation(), "v": 0.0, "w": 0.0, "qd": 0.0}

    def record():
        p, r = arm.ee_pose()[0], arm.hand_rotation()
        state["v"] = max(state["v"], float(np.linalg.norm(p - state["p"])) / sim.dt)
        state["w"] = max(state["w"], rotation_angle(r @ state["r"].T) / sim.dt)
        state["qd"] = max(state["qd"], float(np.max(np.abs(arm.joint_velocities()))))
        state["p"], state["r"] = p, r

    dist = float(np.linalg.norm(goal_p - state["p"]))
    ang = rotation_angle(goal_r @ state["r"].T)
    travel = max(dist / LINEAR_SPEED, ang / ANGULAR_SPEED)
    _drive(sim, arm, goal_p, goal_r, travel + 1.0, (hold, record))
    err = arm.pose_error(goal_p, matrix_to_quat(goal_r))
    assert err[0] < 2e-3 and err[1] < 1.0 * DEG, err
    assert state["qd"] <= JOINT_SPEED
    assert state["v"] <= LINEAR_SPEED
    assert state["w"] <= ANGULAR_SPEED


def test_joint_speed_limit_binds_when_the_cartesian_limit_does_not(sim):
    """With Cartesian limits far above what the joints allow (5 m/s, 20 rad/s, 100 m/s^2), the joint servo's
    scaling alone keeps every arm joint at or below 3.14 rad/s, and the far target is still reached."""
    arm = Arm(sim, control_dt=0.02, linear_speed=5.0, angular_speed=20.0, linear_acceleration=100.0,
              angular_acceleration=1000.0)
    _, hold = _free_hand(sim, arm)
    arm.ik_reset([0.5, 0.0, 0.25], matrix_to_quat(DOWN))
    peak = {"qd": 0.0}

    def record():
        peak["qd"] = max(peak["qd"], float(np.max(np.abs(arm.joint_velocities()))))

    _drive(sim, arm, [0.45, 0.2, 0.40], SIDE, 2.0, (hold, record))
    assert 0.9 * JOINT_SPEED < peak["qd"] <= JOINT_SPEED
    err = arm.pose_error([0.45, 0.2, 0.40], matrix_to_quat(SIDE))
    assert err[0] < 2e-3 and err[1] < 1.0 * DEG, err


def test_move_ee_is_relative_to_the_current_pose(sim):
    arm = Arm(sim, control_dt=0.02)
    arm.ik_reset([0.5, 0.0, 0.25], matrix_to_quat(DOWN))
    p0, _ = arm.ee_pose()
    # 4 mm and 1 deg per 20 ms step: a goal moving at 0.2 m/s and 0.87 rad/s, inside the limits
    for _ in range(10):
        arm.move_ee([0.004, 0.0, 0.0], [0.0, 0.0, 1.0 * DEG])
        for _ in range(20):
            sim.step()
    for _ in range(25):
        arm.move_ee([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        for _ in range(20):
            sim.step()
    p1, q1 = arm.ee_pose()
    assert p1 - p0 == pytest.approx([0.04, 0.0, 0.0], abs=2e-3)
    yaw = math.atan2(quat_to_matrix(q1)[1, 0], quat_to_matrix(q1)[0, 0])
    assert yaw == pytest.approx(10.0 * DEG, abs=1.0 * DEG)


# ------------------------------------------------------------------------------------- the hand's load


def test_fingers_stay_on_their_stops_while_the_arm_moves(sim):
    """The hand's tendon joints pushed on their extension stops by the springs' preload, the arm swinging
    the hand from palm down to palm sideways and back at its speed limits under the hand's own gravity
    and inertia (20 solver iterations): transients below 0.5 deg, back on the stops (< 0.05 deg) at rest."""
    arm = Arm(sim, control_dt=0.02)
    joints, hold = _free_hand(sim, arm)
    arm.ik_reset([0.5, 0.0, 0.25], matrix_to_quat(DOWN))
    c = sim.client
    idx = list(joints.values())
    lower = np.array([c.getJointInfo(arm.body, j)[8] for j in idx])
    for _ in range(200):  # settle on the stops
        hold()
        sim.step()
    worst = {"dev": 0.0}

    def record():
        q = np.array([s[0] for s in c.getJointStates(arm.body, idx)])
        worst["dev"] = max(worst["dev"], float(np.max(np.abs(q - lower))))

    _drive(sim, arm, [0.4, -0.25, 0.40], SIDE, 3.0, (hold, record))
    _drive(sim, arm, [0.45, 0.2, 0.10], DOWN, 3.0, (hold, record))
    # while the hand turns, a joint that lifts off its stop by a hair loses Bullet's limit row for a tick and
    # the preload alone accelerates the light distal (~4000 rad/s^2): measured jolts 0.41 deg *into* the
    # stop (index PIP, -7.1 rad/s for one tick, every 40 ms at 0.9 rad/s of palm rotation; the same at
    # 10/20/50 iterations, residual 1e-4/1e-7, without the table), back within ~10 ms
    assert worst["dev"] < 0.5 * DEG, math.degrees(worst["dev"])
    # no drift: once the arm has stopped, every joint is back on its stop
    q = np.array([s[0] for s in c.getJointStates(arm.body, idx)])
    assert np.max(np.abs(q - lower)) < 0.05 * DEG, np.degrees(q - lower)


# ------------------------------------------------------------------------------------------ contacts


def test_only_the_wrist_links_touch_other_bodies(sim):
    arm = Arm(sim)
    c = sim.client
    names = {v: k for k, v in arm.links.items()}
    arm.reset(REST_POSE)
    # a box through the forearm (link3) and link5 at the same time
    box = c.createMultiBody(0.0, c.createCollisionShape(pb.GEOM_BOX, halfExtents=[1.0, 1.0, 1.0]),
                            basePosition=[0.0, 0.0, 0.0])
    c.performCollisionDetection()
    touching = {names[cp[3]] for cp in c.getContactPoints(arm.body, box)}
    assert touching and touching.isdisjoint(NO_CONTACT_LINKS)
    assert {"link4", "link5", "link6"} & touching
    c.removeBody(box)
    # no self-contacts in the default load, nor with self-collision on (MOUNT_PAIRS disabled)
    for self_collision in (False, True):
        a = Arm(sim, self_collision=self_collision)
        a.reset(REST_POSE)
        c.performCollisionDetection()
        assert c.getContactPoints(a.body, a.body) == ()
    assert all(a in arm.links and b in arm.links for a, b in MOUNT_PAIRS)
