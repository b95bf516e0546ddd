"""Forward kinematics of ``hand.urdf`` in the palm frame, pure numpy (no pybullet).

The chains of the paper's Fig. 3: each 2nd-5th finger an MCP and a PIP flexion joint (Fig. 3a, Table I
ranges 15-90 and 15-100 deg), the thumb a CMC rotation for opposition and an IP flexion joint (Fig. 3b,
Table I: IP 10-77 deg); the thumb's mount is ours (``PalmParams.thumb_*``, issue 9 item 2).

Palm frame (the URDF's ``palm`` link frame): origin at the wrist, x toward the fingers, y radial (the index
at +y), z dorsal, so the palm faces -z. Every digit is a chain of box phalanges with joint axes +y of their
link frames; a positive angle flexes toward the link's -z (the planar convention of :mod:`hand_urdf.params`:
u = x, v = -z). The thumb's CMC joint sits at ``PalmParams.thumb_base`` with the metacarpal frame at CMC 0
given by ``PalmParams.thumb_mount_rpy_deg`` and turns about ``PalmParams.thumb_cmc_axis`` (palm frame).

The URDF builder reads the thumb mount from :func:`thumb_mount`, and the finger MCP origins from the same
formula as :func:`finger_mcp_origin`, so this FK and the generated file agree by construction; a test checks
it against PyBullet's link frames (``tests/test_thumb_opposition.py``).

Every angle argument may be a scalar or an array of shape (N,); frames come back as rotation matrices of
shape (N, 3, 3) and positions of shape (N, 3) [m]. Joint angles are absolute (PyBullet's q, rad).
"""

from __future__ import annotations

import math
from typing import Dict, Sequence, Tuple

import numpy as np

from .params import DEFAULT_HAND, HandParams

Frame = Tuple[np.ndarray, np.ndarray]  # (R (N, 3, 3), p (N, 3)) of a link frame in the palm frame
DIGITS = ("index", "middle", "ring", "little", "thumb")


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw [rad] as a rotation matrix (3, 3): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_rpy(R: np.ndarray) -> Tuple[float, float, float]:
    """Inverse of :func:`rpy_matrix` (pitch in (-pi/2, pi/2)) [rad]."""
    pitch = math.asin(-max(-1.0, min(1.0, float(R[2, 0]))))
    roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
    yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    return roll, pitch, yaw


def axis_rotation(axis: Sequence[float], q: np.ndarray) -> np.ndarray:
    """Rotations by angles q (N,) [rad] about a unit axis (3,) (Rodrigues), shape (N, 3, 3)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    q = np.atleast_1d(np.asarray(q, dtype=float))
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    return np.eye(3)[None] + s * K[None] + (1.0 - c) * (K @ K)[None]


def _y_rotation(q: np.ndarray) -> np.ndarray:
    return axis_rotation((0.0, 1.0, 0.0), q)


def _child(parent: Frame, xyz: Sequence[float], R_local: np.ndarray) -> Frame:
    """Child link frame: parent * translate(xyz) * R_local (N, 3, 3)."""
    R, p = parent
    return R @ R_local, p + R @ np.asarray(xyz, dtype=float)


def finger_mcp_origin(index: int, hand: HandParams = DEFAULT_HAND) -> np.ndarray:
    """MCP axis origin (3,) [m] of finger ``index`` (0 = index ... 3 = little) in the palm frame: the
    fingers at ``finger_pitch`` spacing about the palm's mid-line, the index on the radial (+y) side."""
    p = hand.palm
    n = len(hand.fingers)
    y = (index - (n - 1) / 2.0) * p.finger_pitch
    return np.array([p.mcp_x[index], -y, 0.0])


def thumb_mount(hand: HandParams = DEFAULT_HAND) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CMC joint: origin (3,) [m], metacarpal frame at CMC 0 R0 (3, 3) and the CMC axis (3,) in that
    frame (the URDF ``<axis>``, which is written in the joint frame), all from :class:`PalmParams`."""
    p = hand.palm
    R0 = rpy_matrix([math.radians(a) for a in p.thumb_mount_rpy_deg])
    axis = np.asarray(p.thumb_cmc_axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    return np.asarray(p.thumb_base, dtype=float), R0, R0.T @ axis


def _pad_offset(length: float, thickness: float, hand: HandParams) -> Tuple[float, float, float]:
    """Pad joint origin (3,) [m] in the distal frame: the URDF builder's ``_add_digit`` placement."""
    pad = hand.pad
    pad_len = length * (1.0 - pad.start_fraction)
    return (length - pad_len / 2.0, 0.0, -thickness / 2.0 - pad.thickness / 2.0)


def _base(n: int) -> Frame:
    return np.repeat(np.eye(3)[None], n, axis=0), np.zeros((n, 3))


def _broadcast(*angles: np.ndarray) -> Tuple[np.ndarray, ...]:
    return tuple(np.atleast_1d(a).astype(float) for a in np.broadcast_arrays(*angles))


def finger_frames(index: int, mcp: np.ndarray, pip: np.ndarray,
                  hand: HandParams = DEFAULT_HAND) -> Dict[str, Frame]:
    """Link frames of finger ``index`` at absolute MCP/PIP angles (N,) [rad]: ``proximal``, ``distal``,
    ``pad`` (pad at rest, prismatic joint at 0)."""
    f = hand.fingers[index]
    mcp, pip = _broadcast(mcp, pip)
    prox = _child(_base(len(mcp)), finger_mcp_origin(index, hand), _y_rotation(mcp))
    dist = _child(prox, (f.proximal_length, 0.0, 0.0), _y_rotation(pip))
    pad = _child(dist, _pad_offset(f.distal_length, f.thickness, hand), np.eye(3)[None])
    return {"proximal": prox, "distal": dist, "pad": pad}


def thumb_frames(cmc: np.ndarray, ip: np.ndarray, hand: HandParams = DEFAULT_HAND) -> Dict[str, Frame]:
    """Link frames of the thumb at CMC rotation and absolute IP angle (N,) [rad]: ``metacarpal``,
    ``distal``, ``pad``."""
    t, p = hand.thumb, hand.palm
    cmc, ip = _broadcast(cmc, ip)
    origin, R0, axis = thumb_mount(hand)
    meta = _child(_base(len(cmc)), origin, R0[None] @ axis_rotation(axis, cmc))
    dist = _child(meta, (p.thumb_metacarpal_length, 0.0, 0.0), _y_rotation(ip))
    pad = _child(dist, _pad_offset(t.distal_length, t.thickness, hand), np.eye(3)[None])
    return {"metacarpal": meta, "distal": dist, "pad": pad}


def pad_contact(pad: Frame, hand: HandParams = DEFAULT_HAND) -> Tuple[np.ndarray, np.ndarray]:
    """Centre of a pad's outer (palmar) face (N, 3) [m] and its outward unit normal (N, 3): the pad link's
    -z, half the pad thickness from the link origin."""
    R, p = pad
    n = -R[:, :, 2]
    return p + n * (hand.pad.thickness / 2.0), n


def digit_pads(q: Dict[str, Tuple[np.ndarray, np.ndarray]],
               hand: HandParams = DEFAULT_HAND) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    """Pad face centre and outward normal (each (N, 3), palm frame) of every digit named in ``q``.

    ``q`` maps a digit (``index`` ... ``little``: (MCP, PIP); ``thumb``: (CMC, IP)) to its two angles [rad].
    """
    out = {}
    for name, (a, b) in q.items():
        if name == "thumb":
            frames = thumb_frames(a, b, hand)
        else:
            frames = finger_frames([f.name for f in hand.fingers].index(name), a, b, hand)
        out[name] = pad_contact(frames["pad"], hand)
    return out


def link_boxes(hand: HandParams = DEFAULT_HAND) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    """Collision box of every hand.urdf link: full size (3,) [m] and centre (3,) in its link frame.

    Keys are the URDF link names (``palm``, ``<finger>_proximal`` ..., ``thumb_metacarpal``,
    ``thumb_distal``, ``thumb_pad``), matching ``urdf_builder.hand_urdf``.
    """
    p, t, pad = hand.palm, hand.thumb, hand.pad
    palm_len = p.length - 0.012
    boxes = {"palm": (np.array([palm_len, p.width, p.thickness]), np.array([palm_len / 2.0, 0.0, 0.0]))}
    for f in hand.fingers:
        for lname, length in (("proximal", f.proximal_length), ("distal", f.distal_length)):
            boxes[f"{f.name}_{lname}"] = (np.array([length, f.width, f.thickness]), np.array([length / 2, 0, 0]))
        boxes[f"{f.name}_pad"] = (np.array([f.distal_length * (1 - pad.start_fraction), f.width, pad.thickness]),
                                  np.zeros(3))
    ml = p.thumb_metacarpal_length
    boxes["thumb_metacarpal"] = (np.array([ml, t.width, t.thickness]), np.array([ml / 2.0, 0.0, 0.0]))
    boxes["thumb_distal"] = (np.array([t.distal_length, t.width, t.thickness]), np.array([t.distal_length / 2, 0, 0]))
    boxes["thumb_pad"] = (np.array([t.distal_length * (1 - pad.start_fraction), t.width, pad.thickness]),
                          np.zeros(3))
    return boxes


def hand_link_frames(q: Dict[str, Tuple[np.ndarray, np.ndarray]],
                     hand: HandParams = DEFAULT_HAND) -> Dict[str, Frame]:
    """Frames of the links of the digits named in ``q`` (see :func:`digit_pads`), keyed by URDF link name,
    plus ``palm`` (identity)."""
    n = max(len(np.atleast_1d(a)) for a, _ in q.values()) if q else 1
    out: Dict[str, Frame] = {"palm": _base(n)}
    for name, (a, b) in q.items():
        if name == "thumb":
            frames = thumb_frames(a, b, hand)
        else:
            frames = finger_frames([f.name for f in hand.fingers].index(name), a, b, hand)
        out.update({f"{name}_{k}": v for k, v in frames.items()})
    return out
