"""Test objects: the bench's 50 mm cylinder (Fig. 9c), rigid (PA12) or soft (TPU gyroid), fixed or free.

**Soft contact** (chosen by measurement, see ``experiments.soft_model_choice``): a soft object keeps its
rigid PyBullet collision shape for the world (table, other bodies), but PyBullet's collision response
between the object and the bodies that press it (the finger, the hand) is switched off
(``setCollisionFilterPair``) and replaced, every tick, by a *local penalty contact*: for each pressing
link, ``getClosestPoints`` gives the indentation ``d`` (minus the signed distance), the normal and the
point; the normal force is the material's force-indentation law ``F(d)`` (:class:`SoftLaw`: linear,
stiffening, or collapsing with a plateau and densification like a sparse gyroid under a concentrated
load) plus damping, the tangential force an elasto-plastic Coulomb friction (a stick spring whose
anchor slides at mu*F_n), both applied with ``applyExternalForce`` to the link and, equal and opposite,
to the object at the same point. On a free body (``mass > 0``) the object is pushed in 3-D; on the bench
(``mass = 0``, the fixture) the reaction goes to the fixture.

The two models measured and rejected before it: PyBullet's per-body ``contactStiffness`` (indented only
0.25-0.34 of F/k, tunnelled at 20 N on 500 N/m) and a lumped shell on two prismatic joints (exact and
stable, but global, linear and tied to the finger's plane).

Fixture placement: the cylinder centre is computed from the finger's kinematics so that contact happens
at the paper's measured angles (adaptive: MCP 44.2 deg then PIP 54.8 deg; distal-only: the pad touches
at MCP 57.6 deg with the PIP still at its initial angle). The thumb IP (one joint) only has the distal-only
grasp: :func:`thumb_cylinder_centre` places the cylinder on its pad at the middle of the IP's RoM.
"""

from __future__ import annotations

import bisect
import functools
import json
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np
import pybullet as pb

from hand_urdf.params import DEG, FingerParams, FingertipPad, ThumbParams

from .bullet_sim import BulletSim

CYLINDER_DIAMETER = 50.0e-3  # paper Section IV-C
CYLINDER_LENGTH = 40.0e-3


@dataclass(frozen=True)
class SoftLaw:
    """Normal force against local indentation ``d`` [m] >= 0 (loading branch):

    ``F(d) = min(k0*d, f_plateau + k_plateau*d) + k_dense*max(0, d - d_dense)**2``

    * linear: only ``k0``;
    * stiffening (denser infill): ``d_dense = 0`` and ``k_dense > 0`` (F = k0 d + k2 d^2);
    * collapse (3 % gyroid under a concentrated load): the lattice rises with ``k0`` until its cells
      buckle at ``f_plateau``, creeps along the plateau (``k_plateau``), then densifies from ``d_dense``.
    """

    k0: float  # N/m
    f_plateau: float = math.inf  # N
    k_plateau: float = 0.0  # N/m
    d_dense: float = math.inf  # m
    k_dense: float = 0.0  # N/m^2

    def __post_init__(self) -> None:
        if not (self.k0 > 0 and self.f_plateau > 0 and self.k_plateau >= 0 and self.d_dense >= 0
                and self.k_dense >= 0):
            raise ValueError(f"invalid soft law {self}")

    def force(self, d: float) -> float:
        if d <= 0.0:
            return 0.0
        f = min(self.k0 * d, self.f_plateau + self.k_plateau * d)
        if d > self.d_dense:
            f += self.k_dense * (d - self.d_dense) ** 2
        return f

    def tangent(self, d: float) -> float:
        """dF/dd [N/m] (the local stiffness the explicit 1 kHz step has to carry)."""
        if d <= 0.0:
            return 0.0
        k = self.k0 if self.k0 * d <= self.f_plateau + self.k_plateau * d else self.k_plateau
        if d > self.d_dense:
            k += 2.0 * self.k_dense * (d - self.d_dense)
        return k


@dataclass(frozen=True)
class Material:
    """A test-object material: ``law`` None = rigid (PyBullet's own contact), else the soft contact's
    normal law, its damping [N*s/m], Coulomb friction and stick stiffness [N/m]."""

    name: str
    law: Optional[SoftLaw]
    damping: float = 0.0
    friction: float = 0.8
    stick_stiffness: float = 2000.0
    stick_damping: float = 0.5

    @property
    def stiffness(self) -> Optional[float]:
        """Initial stiffness of the law [N/m] (None for a rigid material)."""
        return None if self.law is None else self.law.k0

    @property
    def soft(self) -> bool:
        return self.law is not None


# Soft laws: the defaults below (Gibson-Ashby scaling, E ~ density^2 for bending-dominated lattices, sets
# 12/6/3 % infill ~ 16:4:1) are replaced by the fit to Table III (``python -m
# experiments.fit_soft_materials`` writes ``soft_materials.json`` beside this file).
SOFT_MATERIALS_FILE = Path(__file__).resolve().parent / "soft_materials.json"
_DEFAULT_SOFT = {
    "soft12": Material("soft12", SoftLaw(2900.0), damping=0.3, friction=0.9),
    "soft6": Material("soft6", SoftLaw(1000.0), damping=0.3, friction=0.9),
    "soft3": Material("soft3", SoftLaw(650.0), damping=0.3, friction=0.9),
}


def law_from_params(params: Dict[str, float]) -> SoftLaw:
    """A :class:`SoftLaw` from its JSON form (``inf`` written as null)."""
    return SoftLaw(**{k: (math.inf if v is None else float(v)) for k, v in params.items()})


def law_params(law: SoftLaw) -> Dict[str, Optional[float]]:
    return {f.name: (None if math.isinf(getattr(law, f.name)) else getattr(law, f.name)) for f in fields(law)}


def _load_soft_materials() -> Dict[str, Material]:
    out = dict(_DEFAULT_SOFT)
    if SOFT_MATERIALS_FILE.is_file():
        data = json.loads(SOFT_MATERIALS_FILE.read_text())
        for name, entry in data.get("materials", {}).items():
            if name in out:
                out[name] = replace(out[name], law=law_from_params(entry["law"]))
    return out


MATERIALS: Dict[str, Material] = {"rigid": Material("rigid", None, friction=0.8), **_load_soft_materials()}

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


def thumb_contact_angle(thumb: ThumbParams) -> float:
    """IP angle [rad, absolute] at which the thumb's bench cylinder touches: the middle of the IP's RoM
    [initial angle, ip_rom] (43.5 deg for Table I's 10-77 deg). The thumb's free profile sweeps that whole
    range, so contact there leaves it room both ways (the paper gives no thumb contact angle)."""
    return 0.5 * (thumb.initial_angle + thumb.ip_rom)


def thumb_cylinder_centre(thumb: ThumbParams, pad: FingertipPad, contact_angle: Optional[float] = None,
                          radius: float = CYLINDER_DIAMETER / 2.0) -> Tuple[float, float]:
    """Cylinder centre (u, v) [m] in the thumb's flexion plane (IP axis at the origin, u along the
    metacarpal, v palmar; world x = u, z = -v) for the thumb's distal-only grasp.

    The cylinder is tangent to the pad's face (v = thickness/2 + pad thickness in the distal phalanx's
    frame) at the fingers' distal-only contact fraction of the distal length, with the IP at
    ``contact_angle`` [rad] (default :func:`thumb_contact_angle`). Before that angle the pad face is tilted
    away from the cylinder, so the first touch is on the pad at that angle, not at the tip.
    """
    q = thumb_contact_angle(thumb) if contact_angle is None else float(contact_angle)
    if not thumb.initial_angle < q < thumb.ip_rom:
        raise ValueError(f"contact_angle must lie inside the thumb IP's RoM ({thumb.initial_angle:.4f}, "
                         f"{thumb.ip_rom:.4f}) rad, got {q}")
    face = thumb.thickness / 2.0 + pad.thickness
    u = DISTAL_ONLY_CONTACT_FRACTION * thumb.distal_length
    if not thumb.distal_length * pad.start_fraction < u < thumb.distal_length:
        raise ValueError("the contact point must lie on the pad")
    cu, cv = _rot(q) @ np.array([u, face + radius])
    return float(cu), float(cv)


def _interp2(x: float, xp: Sequence[float], fa: Sequence[float], fb: Sequence[float]) -> Tuple[float, float]:
    """(``_interp(x, xp, fa)``, ``_interp(x, xp, fb)``) with one search of ``xp``: the pad's two tables share
    their abscissa (the series contact's force and the object's share of the approach)."""
    if x >= xp[-1]:
        return fa[-1], fb[-1]
    if x < xp[0]:
        return fa[0], fb[0]
    j = bisect.bisect_right(xp, x) - 1
    if xp[j] == x:
        return fa[j], fb[j]
    dx, h = x - xp[j], xp[j + 1] - xp[j]
    return (fa[j + 1] - fa[j]) / h * dx + fa[j], (fb[j + 1] - fb[j]) / h * dx + fb[j]


def _interp(x: float, xp: Sequence[float], fp: Sequence[float]) -> float:
    """``np.interp(x, xp, fp)`` for a scalar ``x``, a strictly increasing ``xp`` and finite tables, bit for bit
    (numpy's compiled formula: ``fp[j]`` on a knot, else ``slope * (x - xp[j]) + fp[j]``; clamped at the
    ends) at a fraction of its per-call cost (the soft contact's hot path)."""
    if x >= xp[-1]:
        return fp[-1]
    if x < xp[0]:
        return fp[0]
    j = bisect.bisect_right(xp, x) - 1
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return slope * (x - xp[j]) + fp[j]


@dataclass
class ContactState:
    """One penalty contact (a pressing link on the object) after this tick's update."""

    indentation: float  # m
    normal_force: float  # N (>= 0)
    tangential_force: np.ndarray  # N, on the pressing link
    normal: np.ndarray  # unit, from the object toward the pressing link
    point: np.ndarray  # world, where both forces act
    sliding: bool


class SoftContact:
    """Local penalty contact between one soft object body and the bodies that press it (see module doc).

    Call :meth:`update` once per tick after the physics step (it reads the state and advances the stick
    springs) and :meth:`apply` before the next step (it writes the forces; it updates first if the state
    was not read since the last apply).
    """

    def __init__(self, sim: BulletSim, body: int, mat: Material, margin: float = 1.0e-4,
                 damping_ramp: float = 2.0e-4) -> None:
        if mat.law is None:
            raise ValueError("SoftContact needs a soft material")
        self.sim = sim
        self.body = body
        self.material = mat
        self.margin = margin
        self.damping_ramp = damping_ramp  # indentation over which the damping fades in (no force jump)
        self.touchers: List[int] = []
        c = sim.client
        self._dynamic = c.getDynamicsInfo(body, -1)[0] > 0.0
        self._stick: Dict[Tuple[int, int], Tuple[float, float, float]] = {}  # stick-spring stretch [m]
        # per contact after this tick's update, as plain floats: (indentation [m], normal force [N], tangential
        # force (3,) [N], normal (3,), point (3,) [m], sliding); :attr:`contacts` builds the ContactState objects
        # from it only when read (three numpy arrays per contact per tick cost more than the contact's algebra)
        self._state: Dict[Tuple[int, int], tuple] = {}
        self._contacts: Optional[Dict[Tuple[int, int], ContactState]] = {}
        # pad links: (body, pad link) -> (parent link, series table: total approach -> (force, object share))
        # (the tables also as lists for _interp, the hot path's np.interp)
        self._pads: Dict[Tuple[int, int], Tuple[int, np.ndarray, np.ndarray, np.ndarray, list, list, list]] = {}
        # per contact: the force on the pressing link (3,) [N], its point (3,) [m] and the link that takes it
        # (the pad's parent for a pad link), as floats for apply()
        self._wrenches: Dict[Tuple[int, int], Tuple[Tuple[float, float, float], Tuple[float, float, float], int]] = {}
        self._closest: Optional[functools.partial] = None  # getClosestPoints bound to this object and margin
        self._fresh = False

    def add_toucher(self, body: int, pad_stiffness: Optional[float] = None) -> None:
        """Replace PyBullet's collision response between ``body`` (every link) and the object by this
        contact.

        With ``pad_stiffness`` [N/m], links named ``*_pad`` (a fingertip pad on a prismatic joint) are
        treated as the compliant layer they model: the pad's compliance is put in series with the
        object's law and the force goes to the pad's parent phalanx, so the 4 g pad link never carries
        the object's stiffness explicitly (its reduced mass would make the 1 kHz step unstable above
        ~2 N/mm of combined stiffness; in series the contact stays below the pad's own 5 N/mm).
        """
        c = self.sim.client
        for la in range(-1, c.getNumJoints(body)):
            for lb in range(-1, c.getNumJoints(self.body)):
                c.setCollisionFilterPair(body, self.body, la, lb, 0)
            if pad_stiffness is not None and la >= 0:
                info = c.getJointInfo(body, la)
                if info[12].decode().endswith("_pad"):
                    d_obj = np.concatenate([np.linspace(0.0, 2e-3, 201), np.linspace(2e-3, 40e-3, 761)[1:]])
                    force = np.array([self.material.law.force(x) for x in d_obj])
                    total = d_obj + force / pad_stiffness
                    self._pads[(body, la)] = (info[16], total, force, d_obj, total.tolist(), force.tolist(),
                                              d_obj.tolist())
        self.touchers.append(body)

    def reset(self) -> None:
        self._stick.clear()
        self._state.clear()
        self._contacts = {}
        self._wrenches.clear()
        self._fresh = False

    @property
    def contacts(self) -> Dict[Tuple[int, int], ContactState]:
        """This tick's contacts by (pressing body, link), in the order :meth:`update` found them (built on
        first read after each update; the hot path's own readers use the float form)."""
        if self._contacts is None:
            self._contacts = {key: ContactState(d, fn, np.array(ft), np.array(n), np.array(p), sliding)
                              for key, (d, fn, ft, n, p, sliding) in self._state.items()}
        return self._contacts

    def _link_motion(self, body: int, links: Iterable[int]) -> Dict[int, tuple]:
        """(position (3,) [m], linear (3,) [m/s], angular velocity (3,) [rad/s]) of each link of ``body``
        (-1: the base), world frame; the links in one ``getLinkStates`` call."""
        cid = self.sim.client._client
        links = sorted(set(links))
        out: Dict[int, tuple] = {}
        if links and links[0] == -1:
            lin, ang = pb.getBaseVelocity(body, physicsClientId=cid)
            out[-1] = (pb.getBasePositionAndOrientation(body, physicsClientId=cid)[0], lin, ang)
            links = links[1:]
        if links:
            for link, st in zip(links, pb.getLinkStates(body, links, computeLinkVelocity=1, physicsClientId=cid)):
                out[link] = (st[0], st[6], st[7])
        return out

    @staticmethod
    def _point_velocity(motion: tuple, point: Sequence[float]) -> Tuple[float, float, float]:
        """World velocity [m/s] of ``point`` (3,) [m] fixed to a link in ``motion`` (:meth:`_link_motion`):
        v + w x r, with np.cross's products and differences in its order."""
        pos, lin, ang = motion
        rx, ry, rz = point[0] - pos[0], point[1] - pos[1], point[2] - pos[2]
        return (lin[0] + (ang[1] * rz - ang[2] * ry), lin[1] + (ang[2] * rx - ang[0] * rz),
                lin[2] + (ang[0] * ry - ang[1] * rx))

    def update(self) -> None:
        """Hot path (every contact, every tick): the 3-vector algebra in Python floats, with numpy's operations
        and order (elementwise; dot products and norms summed left to right, no fused multiply-add: what
        numpy computes on 3-vectors), bit-identical to the numpy form and ~5x faster (numpy costs ~1 us per
        call on a 3-vector; np.cross ~30 us)."""
        c = self.sim.client
        mat, law = self.material, self.material.law
        dt = self.sim.dt
        k_stick, c_stick, mu, damping = mat.stick_stiffness, mat.stick_damping, mat.friction, mat.damping
        seen, wrenches = {}, {}
        closest = self._closest
        if closest is None or closest.keywords["distance"] != self.margin:  # built once (margin is public)
            closest = self._closest = functools.partial(pb.getClosestPoints, bodyB=self.body, distance=self.margin,
                                                        physicsClientId=c._client)  # no BulletClient wrapper
        ramp_length, pads, stick = self.damping_ramp, self._pads, self._stick
        for toucher in self.touchers:
            deepest: Dict[int, tuple] = {}
            for cp in closest(bodyA=toucher):
                if cp[3] not in deepest or cp[8] < deepest[cp[3]][8]:
                    deepest[cp[3]] = cp
            hits = [(link, cp) for link, cp in deepest.items() if -cp[8] > 0.0]  # indented
            if not hits:
                continue
            motion = self._link_motion(toucher, [link for link, _ in hits])
            if self._dynamic:
                obj_motion = self._link_motion(self.body, [cp[4] for _, cp in hits])
            for link, cp in hits:
                d = -cp[8]
                nx, ny, nz = cp[7]  # pybullet's tuple of Python floats
                a, b = cp[5], cp[6]
                p = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]))
                # v + w x r of the point on the link (and minus the object's, when it moves), inlined
                # _point_velocity: np.cross's products and differences in its order
                pos, lin, ang = motion[link]
                rx, ry, rz = p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]
                vx, vy, vz = (lin[0] + (ang[1] * rz - ang[2] * ry), lin[1] + (ang[2] * rx - ang[0] * rz),
                              lin[2] + (ang[0] * ry - ang[1] * rx))
                if self._dynamic:
                    ox, oy, oz = self._point_velocity(obj_motion[cp[4]], p)
                    vx, vy, vz = vx - ox, vy - oy, vz - oz
                vn = vx * nx + vy * ny + vz * nz
                ramp = d / ramp_length
                if not ramp < 1.0:  # min(1.0, ramp), NaN included
                    ramp = 1.0
                key = (toucher, link)
                pad = pads.get(key)
                if pad is None:
                    f_el, share = law.force(d), d
                else:  # pad and object in series: the object takes its share of the approach
                    f_el, share = _interp2(d, pad[4], pad[5], pad[6])
                fn = f_el - damping * vn * ramp
                if not fn > 0.0:  # max(0.0, fn): 0.0 for a negative, -0.0 or NaN value
                    fn = 0.0
                vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
                sx, sy, sz = stick.get(key, (0.0, 0.0, 0.0))
                sn = sx * nx + sy * ny + sz * nz
                sx, sy, sz = sx - sn * nx + vtx * dt, sy - sn * ny + vty * dt, sz - sn * nz + vtz * dt
                fx, fy, fz = -k_stick * sx - c_stick * vtx, -k_stick * sy - c_stick * vty, -k_stick * sz - c_stick * vtz
                limit = mu * fn
                mag = math.sqrt(fx * fx + fy * fy + fz * fz)
                sliding = mag > limit
                if sliding:
                    if mag > 0.0:
                        r = limit / mag
                        fx, fy, fz = fx * r, fy * r, fz * r
                    sx, sy, sz = -fx / k_stick, -fy / k_stick, -fz / k_stick
                stick[key] = (sx, sy, sz)
                seen[key] = (share, fn, (fx, fy, fz), (nx, ny, nz), p, sliding)
                # the force on the pressing link, its point, and the link it goes to (a pad's parent phalanx)
                wrenches[key] = ((fn * nx + fx, fn * ny + fy, fn * nz + fz), p, link if pad is None else pad[0])
        for key in list(self._stick):
            if key not in seen:
                del self._stick[key]
        self._state = seen
        self._contacts = None  # rebuilt from _state if read
        self._wrenches = wrenches
        self._fresh = True

    def apply(self) -> None:
        if not self._fresh:
            self.update()
        cid = self.sim.client._client
        for (toucher, _), (f, point, target) in self._wrenches.items():  # normal_force * normal + tangential
            pb.applyExternalForce(toucher, target, f, point, pb.WORLD_FRAME, physicsClientId=cid)
            if self._dynamic:
                pb.applyExternalForce(self.body, -1, (-f[0], -f[1], -f[2]), point, pb.WORLD_FRAME,
                                      physicsClientId=cid)
        self._fresh = False

    def normal_forces(self, body: int, links: Iterable[int]) -> float:
        """Sum of this tick's normal forces [N] between ``body``'s ``links`` and the object (the contacts'
        order, as ``sum`` over :attr:`contacts` gives it)."""
        if not self._state:
            return 0  # sum() of no contact: the int 0, as it always was
        links = set(links)
        return sum(st[1] for (b, l), st in self._state.items() if b == body and l in links)

    def normal_force_pair(self, body: int, first: Iterable[int], second: Iterable[int]) -> Tuple[float, float]:
        """(:meth:`normal_forces` over ``first``, over ``second``) [N] in one call: the bench reads proximal
        and distal every tick, mostly with no contact at all (then both are ``sum()`` of nothing, 0)."""
        if not self._state:
            return 0, 0
        a, b = set(first), set(second)
        fa: List[float] = []
        fb: List[float] = []
        for (bb, link), st in self._state.items():  # one pass; each sum over its contacts in their order
            if bb == body:
                if link in a:
                    fa.append(st[1])
                if link in b:
                    fb.append(st[1])
        return sum(fa), sum(fb)

    @property
    def max_indentation(self) -> float:
        """Largest local indentation [m] of this tick's contacts (0 without contact)."""
        return max((st[0] for st in self._state.values()), default=0.0)


class SoftObject:
    """A body (rigid collision shape for the world) with a material: rigid = PyBullet's contact; soft =
    a :class:`SoftContact` against the registered pressing bodies (``touchers``)."""

    def __init__(self, sim: BulletSim, body: int, mat: Material, touchers: Sequence[int] = (),
                 pad_stiffness: Optional[float] = None) -> None:
        self.sim = sim
        self.body = body
        self.material = mat
        sim.client.changeDynamics(body, -1, lateralFriction=mat.friction)
        self.contact = SoftContact(sim, body, mat) if mat.soft else None
        for t in touchers:
            self.add_toucher(t, pad_stiffness)

    def add_toucher(self, body: int, pad_stiffness: Optional[float] = None) -> None:
        """Register a body that presses the object (a finger, a hand); see :meth:`SoftContact.add_toucher`."""
        if self.contact is not None:
            self.contact.add_toucher(body, pad_stiffness)

    @property
    def contact_link(self) -> int:
        return -1

    def reset(self) -> None:
        if self.contact is not None:
            self.contact.reset()

    def sense(self) -> None:
        """After the physics step: read the contact state (indentation, forces) of this tick."""
        if self.contact is not None:
            self.contact.update()

    def actuate(self) -> None:
        """Before the physics step: apply the soft contact's forces (no-op for a rigid object)."""
        if self.contact is not None:
            self.contact.apply()

    def contact_forces(self, finger_body: int, proximal_link: int, distal_links: Sequence[int]) -> Tuple[float, float]:
        """(proximal, distal) normal contact force sums [N] between a finger and this object."""
        if self.contact is not None:
            return self.contact.normal_force_pair(finger_body, (proximal_link,), distal_links)
        prox = dist = 0.0
        # pybullet's function with the client's id: the client wrapper builds a partial per call (~4 us of a
        # ~13 us read, FingerBench's every tick)
        for cp in pb.getContactPoints(bodyA=finger_body, bodyB=self.body, physicsClientId=self.sim.client._client):
            if cp[3] == proximal_link:
                prox += cp[9]
            elif cp[3] in distal_links:
                dist += cp[9]
        return prox, dist

    @property
    def deformation(self) -> float:
        """Largest local indentation [m]: the object's ground-truth deformation (0 for a rigid one)."""
        return self.contact.max_indentation if self.contact is not None else 0.0


def _cylinder_shapes(sim: BulletSim, radius: float, length: float, mat: Material, axis_quat):
    c = sim.client
    shape = c.createCollisionShape(pb.GEOM_CYLINDER, radius=radius, height=length,
                                   collisionFrameOrientation=axis_quat)
    colour = [0.2, 0.45, 0.8, 1.0] if not mat.soft else [0.3, 0.75, 0.4, 1.0]
    visual = c.createVisualShape(pb.GEOM_CYLINDER, radius=radius, length=length, rgbaColor=colour,
                                 visualFrameOrientation=axis_quat)
    return shape, visual


class CylinderObject(SoftObject):
    """The bench cylinder, axis along the joint axes (y of the finger frame), held by the fixture (a fixed
    base). ``frame``: the finger frame's orientation in the world (quaternion xyzw; the bench is oriented in
    the world, gravity stays -z)."""

    def __init__(self, sim: BulletSim, centre_uv: Tuple[float, float], mat: Material,
                 radius: float = CYLINDER_DIAMETER / 2.0, touchers: Sequence[int] = (),
                 pad_stiffness: Optional[float] = None, frame: Sequence[float] = (0.0, 0.0, 0.0, 1.0)) -> None:
        c = sim.client
        self.radius = radius
        # finger frame: x = u, z = -v; rotated into the world with the bench
        local = np.array([centre_uv[0], 0.0, -centre_uv[1]])
        rot = np.asarray(c.getMatrixFromQuaternion(list(frame))).reshape(3, 3)
        self.position = tuple(float(v) for v in rot @ local)
        along_y = c.getQuaternionFromEuler((math.pi / 2.0, 0.0, 0.0))
        shape, visual = _cylinder_shapes(sim, radius, CYLINDER_LENGTH, mat, along_y)
        body = c.createMultiBody(0.0, shape, visual, basePosition=self.position, baseOrientation=list(frame))
        super().__init__(sim, body, mat, touchers, pad_stiffness)


def free_cylinder(sim: BulletSim, position: Sequence[float], mat: Material, mass: float = 0.03,
                  radius: float = CYLINDER_DIAMETER / 2.0, length: float = CYLINDER_LENGTH,
                  axis: str = "z", touchers: Sequence[int] = (),
                  pad_stiffness: Optional[float] = None) -> SoftObject:
    """A free-standing cylinder (e.g. upright on a table, ``axis="z"``): it rests on and slides over the
    world's bodies through PyBullet's contact, and the registered touchers press it through the soft
    contact."""
    c = sim.client
    quat = {"z": (0.0, 0.0, 0.0, 1.0), "y": c.getQuaternionFromEuler((math.pi / 2.0, 0.0, 0.0)),
            "x": c.getQuaternionFromEuler((0.0, math.pi / 2.0, 0.0))}[axis]
    shape, visual = _cylinder_shapes(sim, radius, length, mat, quat)
    body = c.createMultiBody(mass, shape, visual, basePosition=list(position))
    return SoftObject(sim, body, mat, touchers, pad_stiffness)
