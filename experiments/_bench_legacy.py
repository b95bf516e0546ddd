"""The soft contact's hot path as it was before issue 12's profile (main 272cb7b, ``envs/objects.py``), kept so
that ``experiments.bench`` measures the before/after speed in one run and checks that both give the same
trajectory bit for bit (``_bench_hotpath``).

:class:`LegacySoftContact` is :class:`envs.objects.SoftContact` with the old :meth:`update` and :meth:`apply` (a
:class:`~envs.objects.ContactState` with three numpy arrays built per contact per tick) and the old readers
(``normal_forces``, the pair of them ``SoftObject.contact_forces`` reads, and ``max_indentation`` over those
objects). Swap it in on a built env with
:func:`use_legacy` (the class of the object's contact is replaced; its state is kept).
"""

from __future__ import annotations

import functools
import math
from typing import Dict, Iterable, Tuple

import numpy as np
import pybullet as pb

from envs.objects import ContactState, SoftContact, _interp


class LegacySoftContact(SoftContact):
    """:class:`SoftContact` with main 272cb7b's update and readers (module docstring)."""

    @property
    def contacts(self) -> Dict[Tuple[int, int], ContactState]:
        return self.__dict__.setdefault("_legacy_contacts", {})

    @contacts.setter
    def contacts(self, value: Dict[Tuple[int, int], ContactState]) -> None:
        self.__dict__["_legacy_contacts"] = value

    def reset(self) -> None:
        super().reset()
        self.contacts = {}

    def update(self) -> None:
        """Main 272cb7b's update (envs/objects.py at that commit), verbatim."""
        c = self.sim.client
        mat, law = self.material, self.material.law
        dt = self.sim.dt
        k_stick, c_stick, mu, damping = mat.stick_stiffness, mat.stick_damping, mat.friction, mat.damping
        seen, wrenches = {}, {}
        closest = functools.partial(pb.getClosestPoints, bodyB=self.body, distance=self.margin,
                                    physicsClientId=c._client)  # no BulletClient wrapper per call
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
                nx, ny, nz = (float(x) for x in cp[7])
                a, b = cp[5], cp[6]
                p = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]))
                vx, vy, vz = self._point_velocity(motion[link], p)
                if self._dynamic:
                    ox, oy, oz = self._point_velocity(obj_motion[cp[4]], p)
                    vx, vy, vz = vx - ox, vy - oy, vz - oz
                vn = vx * nx + vy * ny + vz * nz
                ramp = min(1.0, d / self.damping_ramp)
                pad = self._pads.get((toucher, link))
                if pad is None:
                    f_el, share = law.force(d), d
                else:  # pad and object in series: the object takes its share of the approach
                    f_el, share = _interp(d, pad[4], pad[5]), _interp(d, pad[4], pad[6])
                fn = max(0.0, f_el - damping * vn * ramp)
                vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
                key = (toucher, link)
                sx, sy, sz = self._stick.get(key, (0.0, 0.0, 0.0))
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
                self._stick[key] = (sx, sy, sz)
                seen[key] = ContactState(share, fn, np.array((fx, fy, fz)), np.array((nx, ny, nz)), np.array(p),
                                         sliding)
                wrenches[key] = ((fn * nx + fx, fn * ny + fy, fn * nz + fz), p)
        for key in list(self._stick):
            if key not in seen:
                del self._stick[key]
        self.contacts = seen
        self._wrenches = wrenches
        self._fresh = True

    def apply(self) -> None:
        """Main 272cb7b's apply (the pad's parent looked up per contact), verbatim."""
        if not self._fresh:
            self.update()
        cid = self.sim.client._client
        for (toucher, link), (f, point) in self._wrenches.items():  # normal_force * normal + tangential_force
            pad = self._pads.get((toucher, link))
            target = link if pad is None else pad[0]
            pb.applyExternalForce(toucher, target, f, point, pb.WORLD_FRAME, physicsClientId=cid)
            if self._dynamic:
                pb.applyExternalForce(self.body, -1, (-f[0], -f[1], -f[2]), point, pb.WORLD_FRAME,
                                      physicsClientId=cid)
        self._fresh = False

    def normal_forces(self, body: int, links: Iterable[int]) -> float:
        links = set(links)
        return sum(cs.normal_force for (b, l), cs in self.contacts.items() if b == body and l in links)

    @property
    def max_indentation(self) -> float:
        return max((cs.indentation for cs in self.contacts.values()), default=0.0)

    def normal_force_pair(self, body: int, first: Iterable[int], second: Iterable[int]) -> Tuple[float, float]:
        """Main 272cb7b's SoftObject.contact_forces: two :meth:`normal_forces` calls, contacts or not."""
        return self.normal_forces(body, first), self.normal_forces(body, second)


def use_legacy(obj) -> bool:
    """Give ``obj`` (a :class:`envs.objects.SoftObject`) the legacy contact; False for a rigid object (no soft
    contact: nothing to swap)."""
    if obj.contact is None:
        return False
    obj.contact.__class__ = LegacySoftContact
    obj.contact.contacts = {}
    return True
