"""The arm the hand rides on: Rainbow Robotics' RB5-850 (the paper's arm) as a primitive-shape URDF.

Pure numpy/stdlib; imports no pybullet (DESIGN.md). This module is the arm's description and the
merge of arm and hand into one multibody (:func:`arm_hand_urdf`, file ``rb5_850_hand.urdf``): the hand's
palm fixed to the flange through a short wrist adapter (:class:`HandMount`, transform documented there).

Sources (Rainbow Robotics' public ``RainbowRobotics/rbpodo_ros2`` repository, ``rbpodo_description``,
snapshot c1f1cf7cbab7719823bd4e911274ce7babbbbfcc; the rb5_850e files date from its initial commit):

* ``robots/rb5_850e/joint.yaml``: the six joints ``base, shoulder, elbow, wrist1, wrist2, wrist3``,
  link0 -> link1 -> ... -> link6, every joint ``rpy: 0 0 0`` and

  ====== ===================== ======= ============== ==========
  joint  origin xyz [m]        axis    lower/upper    velocity
  ====== ===================== ======= ============== ==========
  base   0 0 0.1692            0 0 1   -3.14 / 3.14   3.14 rad/s
  shoulder 0 0 0               0 1 0   -3.14 / 3.14   3.14 rad/s
  elbow  0 0 0.425             0 1 0   -3.14 / 3.14   3.14 rad/s
  wrist1 0 0 0.392             0 1 0   -3.14 / 3.14   3.14 rad/s
  wrist2 0 -0.1107 0.1107      0 0 1   -3.14 / 3.14   3.14 rad/s
  wrist3 0 0 0                 0 1 0   -3.14 / 3.14   3.14 rad/s
  ====== ===================== ======= ============== ==========

  Its ``effort: 10`` on every joint is a placeholder (the xacro's ros2_control block sets every
  torque constant to 1), so it is *not* used: see :data:`EFFORT_SOURCE`.
* ``robots/rb5_850e.urdf.xacro``: ``tcp_xyz="0 -0.0967 0" tcp_rpy="0 0 0"`` on link6, a fixed joint
  to the ``tcp`` link: the flange where the hand mounts. The tool axis is the flange frame's -y.
* ``robots/rb5_850e/link.yaml`` (it does exist in that snapshot): mass, centre of mass and full
  inertia tensor of link1..link6 from the manufacturer's CAD; used verbatim here. link0 (the base
  housing) has ``has_inertial="false"`` in ``rb_6dof.xacro``, so its mass is ours (:data:`BASE_MASS_SOURCE`).

The visual and collision shapes are primitive cylinders (sizes are ours, chosen to cover the CAD
meshes' rough envelope; they are not from the repository). Joint zero is the arm pointing straight up.

Reach: the nameplate "850" is 0.85 m. The shoulder-axis-to-wrist1-axis distance (0.425 + 0.392 =
0.817 m) is within 4 % of it; the flange's farthest distance from the shoulder axis, wrist offsets
included, is 0.817 + hypot(0.1107, 0.0967) = 0.964 m (see ``tests/test_arm.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, List, Sequence, Tuple

import numpy as np

ARM_URDF_NAME = "rb5_850.urdf"

SOURCE = ("github.com/RainbowRobotics/rbpodo_ros2 @ c1f1cf7cbab7719823bd4e911274ce7babbbbfcc, "
          "rbpodo_description/robots/rb5_850e/{joint,link}.yaml and rb5_850e.urdf.xacro")
EFFORT_SOURCE = ("plausible, not published by the manufacturer per joint (joint.yaml's effort: 10 is a "
                 "placeholder): 150 N m for base/shoulder/elbow, 28 N m for the three wrists, the class of a "
                 "5 kg-payload, 850 mm cobot; covers the static shoulder torque of the stretched arm with its "
                 "5 kg rated payload (tests/test_arm.py)")
BASE_MASS_SOURCE = ("plausible, ours: link0 has no inertial in rb_6dof.xacro; 4.0 kg, a solid cylinder of "
                    "the base housing's envelope; irrelevant with a fixed base")
FLANGE_MASS_SOURCE = ("ours: a 1 g marker link, so Bullet does not default a missing inertial to 1 kg; "
                      "the real flange plate is part of link6's CAD mass")


@dataclass(frozen=True)
class ArmJoint:
    name: str
    parent: str
    child: str
    xyz: Tuple[float, float, float]          # joint origin in the parent link's frame [m] (rpy 0 0 0)
    axis: Tuple[float, float, float]
    lower: float                              # [rad]
    upper: float                              # [rad]
    velocity: float                           # [rad/s]
    effort: float                             # [N m], see EFFORT_SOURCE


@dataclass(frozen=True)
class ArmLink:
    name: str
    mass: float                               # [kg]
    com: Tuple[float, float, float]           # [m] in the link frame
    inertia: Tuple[float, float, float, float, float, float]   # ixx, iyy, izz, ixy, ixz, iyz [kg m^2] about com
    # primitive cylinder for visual and collision: radius, length, centre, rpy (its axis is the local z)
    radius: float
    length: float
    centre: Tuple[float, float, float]
    rpy: Tuple[float, float, float]
    source: str


def _cylinder_inertia(mass: float, radius: float, length: float) -> Tuple[float, float, float, float, float, float]:
    i_perp = mass * (3.0 * radius * radius + length * length) / 12.0
    return (i_perp, i_perp, 0.5 * mass * radius * radius, 0.0, 0.0, 0.0)


_LINK_YAML = "link.yaml (manufacturer's CAD)"
_ALONG_Y = (math.pi / 2.0, 0.0, 0.0)          # a cylinder's local z turned onto the link's -y/+y axis


def _default_links() -> Tuple[ArmLink, ...]:
    base_r, base_l = 0.075, 0.14
    return (
        ArmLink("link0", 4.0, (0.0, 0.0, base_l / 2.0), _cylinder_inertia(4.0, base_r, base_l),
                base_r, base_l, (0.0, 0.0, base_l / 2.0), (0.0, 0.0, 0.0), BASE_MASS_SOURCE),
        ArmLink("link1", 4.147, (0.000057, -0.005795, -0.034516),
                (0.008787118, 0.008888636, 0.007845924, -0.000008564, -0.000008047, 0.000893025),
                0.06, 0.06, (0.0, 0.0, -0.0292), (0.0, 0.0, 0.0), _LINK_YAML),
        ArmLink("link2", 9.633, (-0.000037, -0.121603, 0.212933),
                (0.392214367, 0.388914548, 0.021949397, -0.000014684, -0.000057210, 0.000255706),
                0.055, 0.425, (0.0, -0.1216, 0.2125), (0.0, 0.0, 0.0), _LINK_YAML),
        ArmLink("link3", 3.915, (0.000021, -0.015845, 0.202568),
                (0.112039835, 0.111790094, 0.007569107, -0.000001006, 0.000014848, 0.002092668),
                0.045, 0.392, (0.0, -0.0158, 0.196), (0.0, 0.0, 0.0), _LINK_YAML),
        ArmLink("link4", 1.452, (0.000057, -0.106332, 0.025881),
                (0.001629031, 0.001558024, 0.001224887, 0.000000399, 0.000000237, 0.000127282),
                0.045, 0.1107, (0.0, -0.05535, 0.0), _ALONG_Y, _LINK_YAML),
        ArmLink("link5", 1.454, (-0.000028, -0.025911, -0.004363),
                (0.001631445, 0.001226962, 0.001560416, 0.000001764, 0.000000220, 0.000127473),
                0.045, 0.1107, (0.0, 0.0, -0.05535), (0.0, 0.0, 0.0), _LINK_YAML),
        ArmLink("link6", 0.243, (-0.000002, -0.079964, -0.000494),
                (0.000147823, 0.000243703, 0.000142339, 0.000000246, 0.000000643, -0.000000554),
                0.04, 0.0867, (0.0, -0.04335, 0.0), _ALONG_Y, _LINK_YAML),
        ArmLink("flange", 0.001, (0.0, 0.005, 0.0), _cylinder_inertia(0.001, 0.0315, 0.01),
                0.0315, 0.01, (0.0, 0.005, 0.0), _ALONG_Y, FLANGE_MASS_SOURCE),
    )


_PI = 3.14   # joint.yaml's limits and velocities, as written there (not math.pi)


def _default_joints() -> Tuple[ArmJoint, ...]:
    rows = (("base", (0.0, 0.0, 0.1692), (0.0, 0.0, 1.0), 150.0),
            ("shoulder", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 150.0),
            ("elbow", (0.0, 0.0, 0.425), (0.0, 1.0, 0.0), 150.0),
            ("wrist1", (0.0, 0.0, 0.392), (0.0, 1.0, 0.0), 28.0),
            ("wrist2", (0.0, -0.1107, 0.1107), (0.0, 0.0, 1.0), 28.0),
            ("wrist3", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 28.0))
    return tuple(ArmJoint(name, f"link{i}", f"link{i + 1}", xyz, axis, -_PI, _PI, 3.14, effort)
                 for i, (name, xyz, axis, effort) in enumerate(rows))


@dataclass(frozen=True)
class ArmParams:
    """RB5-850 kinematics and inertials (module docstring: sources of every number)."""

    joints: Tuple[ArmJoint, ...] = field(default_factory=_default_joints)
    links: Tuple[ArmLink, ...] = field(default_factory=_default_links)
    flange_xyz: Tuple[float, float, float] = (0.0, -0.0967, 0.0)   # link6 -> flange (xacro tcp_xyz)
    flange_rpy: Tuple[float, float, float] = (0.0, 0.0, 0.0)       # xacro tcp_rpy
    rated_payload: float = 5.0                                     # [kg], the "5" of RB5
    source: str = SOURCE

    @property
    def total_mass(self) -> float:
        return float(sum(link.mass for link in self.links))

    @property
    def joint_names(self) -> Tuple[str, ...]:
        return tuple(j.name for j in self.joints)


DEFAULT_ARM = ArmParams()


def _rot(axis: Sequence[float], q: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(q) * k + (1.0 - math.cos(q)) * (k @ k)


def flange_pose(q: Sequence[float], arm: ArmParams = DEFAULT_ARM) -> Tuple[np.ndarray, np.ndarray]:
    """Forward kinematics: the flange's position [m] and rotation matrix in the base (link0) frame."""
    p, r = np.zeros(3), np.eye(3)
    for joint, angle in zip(arm.joints, q, strict=True):
        p = p + r @ np.asarray(joint.xyz)
        r = r @ _rot(joint.axis, float(angle))
    return p + r @ np.asarray(arm.flange_xyz), r


# ---------------------------------------------------------------------------------------------------- URDF


def _f(x: float) -> str:
    """Deterministic float text (9 significant digits, no negative zero)."""
    s = format(float(x), ".9g")
    return "0" if s in ("-0", "0") else s


def _v(values: Iterable[float]) -> str:
    return " ".join(_f(v) for v in values)


def arm_urdf(arm: ArmParams = DEFAULT_ARM) -> str:
    """The RB5-850 URDF text: links link0..link6 and ``flange``, revolute joints named as in joint.yaml."""
    lines: List[str] = [
        '<?xml version="1.0"?>',
        "<!-- generated by `python -m hand_urdf` from hand_urdf/arm.py: do not edit -->",
        f"<!-- Rainbow Robotics RB5-850, primitive shapes; kinematics and link1-6 inertials from {arm.source} -->",
        '<robot name="rb5_850">',
        '  <material name="arm"><color rgba="0.85 0.86 0.88 1"/></material>',
        '  <material name="joint"><color rgba="0.25 0.45 0.75 1"/></material>',
    ]
    for link in arm.links:
        ixx, iyy, izz, ixy, ixz, iyz = link.inertia
        shape = (f'<origin xyz="{_v(link.centre)}" rpy="{_v(link.rpy)}"/>'
                 f'<geometry><cylinder radius="{_f(link.radius)}" length="{_f(link.length)}"/></geometry>')
        material = "joint" if link.name == "flange" else "arm"
        lines += [
            f'  <link name="{link.name}">',
            "    <inertial>",
            f'      <origin xyz="{_v(link.com)}" rpy="0 0 0"/>',
            f'      <mass value="{_f(link.mass)}"/>',
            f'      <inertia ixx="{_f(ixx)}" ixy="{_f(ixy)}" ixz="{_f(ixz)}" iyy="{_f(iyy)}" iyz="{_f(iyz)}" '
            f'izz="{_f(izz)}"/>',
            "    </inertial>",
            f'    <visual>{shape}<material name="{material}"/></visual>',
            f"    <collision>{shape}</collision>",
            "  </link>",
        ]
    for j in arm.joints:
        lines += [
            f'  <joint name="{j.name}" type="revolute">',
            f'    <parent link="{j.parent}"/><child link="{j.child}"/>',
            f'    <origin xyz="{_v(j.xyz)}" rpy="0 0 0"/>',
            f'    <axis xyz="{_v(j.axis)}"/>',
            f'    <limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" effort="{_f(j.effort)}" '
            f'velocity="{_f(j.velocity)}"/>',
            '    <dynamics damping="0" friction="0"/>',
            "  </joint>",
        ]
    lines += [
        '  <joint name="flange_joint" type="fixed">',
        f'    <parent link="{arm.joints[-1].child}"/><child link="flange"/>',
        f'    <origin xyz="{_v(arm.flange_xyz)}" rpy="{_v(arm.flange_rpy)}"/>',
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ the hand on the arm

ARM_HAND_URDF_NAME = "rb5_850_hand.urdf"

ADAPTER_SOURCE = ("ours, plausible: an aluminium (2700 kg/m^3) disc of the 63 mm diameter of an ISO 9409-1 "
                  "50 mm-bolt-circle tool flange, 15 mm thick: 0.126 kg")


@dataclass(frozen=True)
class HandMount:
    """The wrist adapter between the flange and the hand's palm, and the mount transform.

    Frames: the flange frame F (``flange`` link; the tool axis is F's -y), the adapter frame A (link
    ``wrist_adapter``, coincident with F), the palm frame P (``palm``: x toward the fingers, z dorsal,
    origin at the wrist). The adapter is a cylinder along -y_F from the flange face to the wrist; the
    palm's origin sits on the tool axis at ``length`` beyond the flange:

        p_P = (0, -length, 0) in F,   R_FP = Rz(-90 deg) Rx(180 deg) = [[0, -1, 0], [-1, 0, 0], [0, 0, -1]]

    i.e. x_P = -y_F (fingers along the tool axis), y_P = -x_F, z_P = -z_F: the palmar side (-z_P)
    faces the flange's +z axis. Why this of the four turns about the tool axis: with it the palm-down
    and palm-sideways grasp poses in front of the arm have every joint well inside joint.yaml's
    +-3.14 rad (measured: wrist1 0.9 rad, wrist3 0 / +-pi/2, max |q| 2.2-2.4 rad with the elbow up); with
    the palmar side toward -z_F the same poses need wrist1 at -2.9 to -3.1 rad, at its limit.
    """

    length: float = 0.015     # [m] flange face to the wrist (palm origin), along -y_F
    radius: float = 0.0315    # [m] ISO 9409-1-50 flange disc (63 mm)
    mass: float = 0.126       # [kg] pi r^2 L * 2700 kg/m^3, see ADAPTER_SOURCE
    rpy: Tuple[float, float, float] = (math.pi, 0.0, -math.pi / 2.0)   # R_FP as URDF roll-pitch-yaw
    source: str = ADAPTER_SOURCE

    @property
    def xyz(self) -> Tuple[float, float, float]:
        """Palm origin in the flange frame [m]."""
        return (0.0, -self.length, 0.0)

    @property
    def rotation(self) -> np.ndarray:
        """R_FP (3, 3): palm axes (columns) in the flange frame."""
        roll, pitch, yaw = self.rpy
        return _rot((0, 0, 1), yaw) @ _rot((0, 1, 0), pitch) @ _rot((1, 0, 0), roll)


DEFAULT_MOUNT = HandMount()


def palm_pose(q: Sequence[float], arm: ArmParams = DEFAULT_ARM,
              mount: HandMount = DEFAULT_MOUNT) -> Tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of the merged body: the palm frame's origin [m] and rotation (3, 3) in the base
    frame, for arm joint angles ``q`` (6,) [rad]."""
    p, r = flange_pose(q, arm)
    return p + r @ np.asarray(mount.xyz), r @ mount.rotation


def _robot_body(text: str) -> Tuple[List[str], List[str]]:
    """Split a generated URDF text into (material lines, every other element line) between <robot> and
    </robot>; the header and the comments are dropped."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("<robot"))
    end = max(i for i, line in enumerate(lines) if line.strip() == "</robot>")
    body = [line for line in lines[start + 1:end] if not line.strip().startswith("<!--")]
    materials = [line for line in body if line.strip().startswith("<material")]
    return materials, [line for line in body if not line.strip().startswith("<material")]


def arm_hand_urdf(hand_text: str, arm: ArmParams = DEFAULT_ARM, mount: HandMount = DEFAULT_MOUNT) -> str:
    """One multibody: the RB5-850 of :func:`arm_urdf` with the hand of ``hand_text`` (the text of
    ``urdf_builder.hand_urdf()``, spliced in unchanged, so a change of the hand's parameters reaches this
    file on regeneration) fixed to its flange through the wrist adapter of ``mount``.

    Links and joints keep their names: link0..link6, ``flange`` and base..wrist3 from the arm, ``palm``,
    ``index_mcp`` ... ``thumb_ip``, ``*_pad`` from the hand; new: link ``wrist_adapter`` and the fixed
    joints ``adapter_joint`` (flange -> wrist_adapter) and ``wrist_mount`` (wrist_adapter -> palm).
    """
    arm_materials, arm_body = _robot_body(arm_urdf(arm))
    hand_materials, hand_body = _robot_body(hand_text)
    arm_names = {line.split('"')[1] for line in arm_materials}
    clash = [line for line in hand_materials if line.split('"')[1] in arm_names]
    if clash:
        raise ValueError(f"hand and arm URDFs both define materials {clash}")
    ixx, iyy, izz, *_ = _cylinder_inertia(mount.mass, mount.radius, mount.length)
    # the cylinder's local z turned onto the link's y: its ixx/izz swap places about the link frame
    shape = (f'<origin xyz="0 {_f(-mount.length / 2.0)} 0" rpy="{_v(_ALONG_Y)}"/>'
             f'<geometry><cylinder radius="{_f(mount.radius)}" length="{_f(mount.length)}"/></geometry>')
    adapter = [
        '  <link name="wrist_adapter">',
        "    <inertial>",
        f'      <origin xyz="0 {_f(-mount.length / 2.0)} 0" rpy="0 0 0"/>',
        f'      <mass value="{_f(mount.mass)}"/>',
        f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(izz)}" iyz="0" izz="{_f(iyy)}"/>',
        "    </inertial>",
        f'    <visual>{shape}<material name="joint"/></visual>',
        f"    <collision>{shape}</collision>",
        "  </link>",
        '  <joint name="adapter_joint" type="fixed">',
        '    <parent link="flange"/><child link="wrist_adapter"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        "  </joint>",
        '  <joint name="wrist_mount" type="fixed">',
        '    <parent link="wrist_adapter"/><child link="palm"/>',
        f'    <origin xyz="{_v(mount.xyz)}" rpy="{_v(mount.rpy)}"/>',
        "  </joint>",
    ]
    lines = [
        '<?xml version="1.0"?>',
        "<!-- generated by `python -m hand_urdf` from hand_urdf/arm.py (arm_hand_urdf) and "
        "hand_urdf/params.py: do not edit -->",
        f"<!-- RB5-850 (kinematics and link1-6 inertials from {arm.source}) with the tendon-driven hand on "
        f"its flange; wrist adapter: {mount.source} -->",
        '<robot name="rb5_850_hand">',
        *arm_materials, *hand_materials, *arm_body, *adapter, *hand_body,
        "</robot>",
        "",
    ]
    return "\n".join(lines)
