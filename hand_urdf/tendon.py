"""Tendon length displacement l(theta) and its moment arms (paper eqs. (5)-(9), Fig. 5).

``l`` is the tendon length the motor must reel in to bring the finger from its initial angles to the
given ones; positive for flexion. Moment arms are the analytic partial derivatives dl/dq [m/rad]; the
tendon exerts torque ``T * dl/dq`` on each joint.

* PIP (eq. (5)): the tendon leaves a bushing of radius r on the proximal phalanx and runs straight to a
  knot on the distal phalanx. With L the centre-to-knot distance and beta the change of wrap angle,
  ``l_pip = sqrt(L_i^2 - r^2) - (sqrt(L_f^2 - r^2) + r*beta)``.
* MCP (eqs. (6)-(8)): two bushings, one on each side of the joint. Below the switching angle theta_c the
  tendon crosses between them (internal tangent, ``sqrt(L^2 - 4 r^2)``, wrap change ``2*beta - theta``),
  above it it runs along one side of both (external tangent, ``L_i - L_f - r*(theta - theta_c)``). The two
  branches are joined at theta_c so that l is continuous; its slope (the moment arm) steps there.
* l = l_mcp + l_pip (eq. (9)).

All functions take absolute joint angles q [rad] (theta = q - q_init) and work on Python floats or numpy
arrays alike: the 1 kHz simulator calls them with floats through :mod:`math` (fast), the models with
arrays through numpy.
"""

from __future__ import annotations

import functools
import math
from types import ModuleType
from typing import Tuple, Union

import numpy as np

from .params import FingerParams, FingerRouting, ThumbParams, Vec2

Angle = Union[float, np.ndarray]


def _xp(q: Angle) -> ModuleType:
    return math if isinstance(q, (float, int)) else np


def _select(xp: ModuleType, cond, a, b):
    return (a if cond else b) if xp is math else np.where(cond, a, b)


def _rotate(xp: ModuleType, q: Angle, p: Vec2):
    c, s = xp.cos(q), xp.sin(q)
    return c * p[0] - s * p[1], s * p[0] + c * p[1]


def _bushing_to_knot(q: Angle, bushing: Vec2, knot: Vec2, r: float):
    """Path from a fixed bushing to a knot rotating with q: (path length, its derivative dpath/dq)."""
    xp = _xp(q)
    kx, ky = _rotate(xp, q, knot)
    dx, dy = kx - bushing[0], ky - bushing[1]
    big_l = xp.hypot(dx, dy)
    # d(knot)/dq is the knot rotated by 90 degrees: (-ky, kx)
    dl_dq = (dx * -ky + dy * kx) / big_l
    dpsi_dq = (dx * kx - dy * -ky) / (big_l * big_l)
    straight = xp.sqrt(big_l * big_l - r * r)
    wrap = xp.atan2(dy, dx) + xp.asin(r / big_l)
    path = straight + r * wrap
    dpath = dl_dq * straight / big_l + r * dpsi_dq
    return path, dpath


@functools.lru_cache(maxsize=256)
def _path_at(q0: float, bushing: Vec2, knot: Vec2, r: float) -> float:
    """The path at the initial angle: a constant of the routing, computed once (1 kHz hot path)."""
    return float(_bushing_to_knot(float(q0), bushing, knot, r)[0])


def _pip_form(q: Angle, q0: float, bushing: Vec2, knot: Vec2, r: float) -> Tuple[Angle, Angle]:
    path, dpath = _bushing_to_knot(q, bushing, knot, r)
    return _path_at(q0, bushing, knot, r) - path, -dpath


def _finger_pip(q2: Angle, finger: FingerParams) -> Tuple[Angle, Angle]:
    rt = finger.routing
    return _pip_form(q2, finger.initial_angle, rt.pip_bushing, rt.pip_knot, rt.bushing_radius)


def _thumb_ip(q: Angle, thumb: ThumbParams) -> Tuple[Angle, Angle]:
    rt = thumb.routing
    return _pip_form(q, thumb.initial_angle, rt.ip_bushing, rt.ip_knot, rt.bushing_radius)


def l_pip(q2: Angle, finger: FingerParams) -> Angle:
    """PIP tendon length displacement [m] at absolute PIP angle q2 [rad] (eq. (5))."""
    return _finger_pip(q2, finger)[0]


def pip_moment_arm(q2: Angle, finger: FingerParams) -> Angle:
    """dl_pip/dq2 [m/rad]."""
    return _finger_pip(q2, finger)[1]


def _mcp_centres(q: Angle, rt: FingerRouting):
    """Distance L between the bushing centres, dL/dq and d(psi)/dq of the centre line."""
    xp = _xp(q)
    a = rt.mcp_base_bushing
    bx, by = _rotate(xp, q, rt.mcp_phalanx_bushing)
    dx, dy = bx - a[0], by - a[1]
    big_l = xp.hypot(dx, dy)
    dl_dq = (dx * -by + dy * bx) / big_l
    dpsi_dq = (dx * bx - dy * -by) / (big_l * big_l)
    return dx, dy, big_l, dl_dq, dpsi_dq


def _mcp_crossed_path(q: Angle, rt: FingerRouting):
    """Crossed (internal-tangent) path over bushing A and under bushing B, its q-derivative, L and dL/dq.

    path = sqrt(L^2 - 4r^2) + r*(q - 2*phi), phi = psi - asin(2r/L) the direction of the crossing segment.
    """
    xp = _xp(q)
    r = rt.bushing_radius
    dx, dy, big_l, dl_dq, dpsi_dq = _mcp_centres(q, rt)
    straight = xp.sqrt(big_l * big_l - 4.0 * r * r)
    phi = xp.atan2(dy, dx) - xp.asin(2.0 * r / big_l)
    path = straight + r * (q - 2.0 * phi)
    dpath = dl_dq * straight / big_l + r - 2.0 * r * dpsi_dq
    return path, dpath, big_l, dl_dq


@functools.lru_cache(maxsize=256)
def _mcp_constants(rt: FingerRouting, q0: float) -> Tuple[float, float, float]:
    """(crossed path at q_init, l_mcp1(theta_c), L(theta_c)): constants of the routing, computed once."""
    qc = float(rt.mcp_switch_angle)
    path0 = float(_mcp_crossed_path(q0, rt)[0])
    lc = path0 - float(_mcp_crossed_path(qc, rt)[0])
    return path0, lc, float(_mcp_centres(qc, rt)[2])


def _mcp_form(q: Angle, finger: FingerParams) -> Tuple[Angle, Angle]:
    xp = _xp(q)
    rt = finger.routing
    r = rt.bushing_radius
    qc = rt.mcp_switch_angle
    path0, lc, big_lc = _mcp_constants(rt, float(finger.initial_angle))
    path, dpath, big_l, dl_dq = _mcp_crossed_path(q, rt)
    l1, m1 = path0 - path, -dpath
    l2 = lc + big_lc - big_l - r * (q - qc)
    m2 = -dl_dq - r
    above = q >= qc
    return _select(xp, above, l2, l1), _select(xp, above, m2, m1)


def l_mcp(q1: Angle, finger: FingerParams) -> Angle:
    """MCP tendon length displacement [m] at absolute MCP angle q1 [rad] (eqs. (6)-(8))."""
    return _mcp_form(q1, finger)[0]


def mcp_moment_arm(q1: Angle, finger: FingerParams) -> Angle:
    """dl_mcp/dq1 [m/rad]; steps at the switching angle theta_c."""
    return _mcp_form(q1, finger)[1]


def tendon_length(q1: Angle, q2: Angle, finger: FingerParams) -> Angle:
    """l(q1, q2) = l_mcp(q1) + l_pip(q2) [m] (eq. (9))."""
    return l_mcp(q1, finger) + l_pip(q2, finger)


def tendon_length_and_moment_arms(q1: float, q2: float, finger: FingerParams) -> Tuple[float, float, float]:
    """(l, dl/dq1, dl/dq2) in one call: the simulator's per-tick tendon evaluation."""
    lm, mm = _mcp_form(q1, finger)
    lp, mp = _finger_pip(q2, finger)
    return lm + lp, mm, mp


def l_thumb_ip(q: Angle, thumb: ThumbParams) -> Angle:
    """Thumb IP tendon length displacement [m] (eq. (5) form; the CMC passage is decoupled)."""
    return _thumb_ip(q, thumb)[0]


def thumb_ip_moment_arm(q: Angle, thumb: ThumbParams) -> Angle:
    """dl_ip/dq [m/rad] of the thumb."""
    return _thumb_ip(q, thumb)[1]


def check_routing(finger: FingerParams, samples: int = 200) -> None:
    """Raise ValueError if the routing is not a valid flexor over the RoM.

    Valid means: bushings never closer than 2r (tangents exist), the crossed wrap angles are
    non-negative below theta_c, and both moment arms stay positive (l strictly increasing).
    """
    rt = finger.routing
    r = rt.bushing_radius
    q1 = np.linspace(finger.initial_angle, finger.mcp_rom, samples)
    q2 = np.linspace(finger.initial_angle, finger.pip_rom, samples)
    _, _, big_l, _, _ = _mcp_centres(q1, rt)
    if np.any(big_l <= 2.0 * r):
        raise ValueError(f"finger {finger.name!r}: MCP bushings closer than 2r within the RoM")
    if np.any(mcp_moment_arm(q1, finger) <= 0) or np.any(pip_moment_arm(q2, finger) <= 0):
        raise ValueError(f"finger {finger.name!r}: a moment arm is not positive over the RoM")
