"""Reference tables the per-finger state machine looks up on the device (float32, uniform grids).

* ``free``: the free-flexion reference q1(x), q2(x), T(x) of the quasi-static model
  (:mod:`policies.finger_model`), against which contact shows as an RMSE deviation (Section III-C).
* ``pip_locked``: T as a function of the "locked excursion" X = l_pip(q2) + T / k_t of a finger whose MCP
  is held (by a proximal contact): the reference for the distal-contact search. With the MCP locked, the
  excursion beyond the proximal contact x_pc goes only into PIP motion and SEA stretch (the same fact
  eq. (10) uses), so T_ref(x) = T_lock(X_lock(T_pc) + x - x_pc). Gravity is left out (the paper finds it
  minimal), so the table is independent of the MCP angle at contact.
* the ``l_pip^-1`` polynomial of eq. (11) (:mod:`policies.pip_inverse`).

One table set per PSF channel (:data:`CHANNELS`): each finger from its own dimensions and routing, and the
thumb IP (``"thumb_ip"``) in the same :class:`FingerTables` structure, so that the state machine and its C
port take it as data only:

* ``t_free`` / ``q1_free``: the thumb's single-joint profile (:func:`policies.finger_model.thumb_reference_profile`),
  q1 = the IP angle; ``q2_free`` is a one-entry table of the initial angle (the lookup clamps, so it reads
  that constant at every excursion: there is no second joint).
* ``t_locked`` / ``x_locked``: the IP locked by the contact (the thumb's contact is always on its distal
  phalanx, so the only joint the contact locks is the IP): every excursion beyond the contact goes into SEA
  stretch, T_lock(X) = k_t X and X_lock(T) = T / k_t. The state machine reads them only after a contact it
  typed *proximal* (global slope < S_load 75 ms after the crossing), which the thumb gives on an object so
  soft that the IP keeps flexing into it: the distal search then compares with the blocked-IP line, whose
  residual falls at (k_t - slope) per metre, so it fires DISTAL_CONTACT within about a window (or the
  search ends at the target tension, as it does for the fingers) and loading, rigid/soft and the halts go
  on as for a finger.
* ``pip_inverse``: all zero (and ``pip_inverse_l_max`` 0). The estimator's q2 after a distal search is
  ``q2_free(x_pc) + P(d_pip)`` (eq. (11)), so a zero polynomial keeps q2 at the initial angle, which is
  what the q2 slot means for the thumb; the IP estimate is q1 = ``q1_free`` at the contact sample
  (eq. (10)-(11)'s locked-joint argument with the IP as the locked joint). Putting l_ip^-1 there would
  report the extra IP flexion into a soft object as a "PIP angle", which the thumb does not have.
  ``initial_angle`` is the IP's 10 deg.

Everything here is generated from the hand description and the model, once, and is what the firmware
port's generated header holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from typing import Dict, List

from hand_urdf.channels import PSF_CHANNELS
from hand_urdf.frames import Orientation
from hand_urdf.params import DEFAULT_HAND, HandParams, SpringPreload, preload as preload_by_name
from hand_urdf.tendon import l_pip, pip_moment_arm

from .finger_model import reference_profile, thumb_reference_profile
from .pip_inverse import ORDER, PipInverse

F32 = np.float32
# the hand's PSF channels in the coordinator's (and the firmware's) order
CHANNELS = PSF_CHANNELS  # ("index", "middle", "ring", "little", "thumb_ip"): hand_urdf.channels
THUMB = "thumb_ip"


@dataclass(frozen=True)
class UniformTable:
    """Values on x0 + i*dx, i = 0..n-1 (float32), linearly interpolated and clamped at the ends."""

    x0: np.float32
    dx: np.float32
    values: np.ndarray  # float32

    def __call__(self, x: np.float32) -> np.float32:
        """Golden-model lookup: the exact float32 operation sequence the C port mirrors."""
        f = self.values.dtype.type
        u = (f(x) - self.x0) / self.dx
        n = self.values.shape[0]
        if u <= f(0.0):
            return self.values[0]
        if u >= f(n - 1):
            return self.values[n - 1]
        i = int(u)  # truncation toward zero == floor for u > 0
        frac = u - f(i)
        a = self.values[i]
        return a + frac * (self.values[i + 1] - a)

    def astype(self, dtype) -> "UniformTable":
        f = np.dtype(dtype).type
        return UniformTable(f(self.x0), f(self.dx), self.values.astype(f))


@dataclass(frozen=True)
class FingerTables:
    """All tables of one finger/preload/orientation."""

    t_free: UniformTable  # T_ref(x) [N], x [m]
    q1_free: UniformTable  # q1_ref(x) [rad]
    q2_free: UniformTable  # q2_ref(x) [rad]
    t_locked: UniformTable  # T_lock(X) [N], X [m]
    x_locked: UniformTable  # X_lock(T) [m], T [N] (the inverse, for X_lock(T_pc))
    pip_inverse: tuple  # polynomial coefficients, theta [rad] = sum c_k (l / 1 mm)^k
    pip_inverse_l_max: np.float32  # [m]
    k_t: np.float32  # tendon stiffness [N/m] of eq. (10)
    initial_angle: np.float32  # [rad]


    def astype(self, dtype) -> "FingerTables":
        """The same tables in another float type (float64 for the precision comparison)."""
        f = np.dtype(dtype).type
        return FingerTables(self.t_free.astype(f), self.q1_free.astype(f), self.q2_free.astype(f),
                            self.t_locked.astype(f), self.x_locked.astype(f),
                            tuple(f(c) for c in self.pip_inverse), f(self.pip_inverse_l_max), f(self.k_t),
                            f(self.initial_angle))


def pip_locked_profile(finger, hand: HandParams, preload: SpringPreload, samples: int = 400):
    """(T, X) of the MCP-locked finger, no gravity: PIP balance T * dl_pip/dq2 = K (q2 - q2_0)."""
    q = np.linspace(finger.initial_angle, finger.pip_rom, samples)
    k = hand.springs.joint_stiffness
    k_t = hand.sea.tendon_stiffness
    tension = k * (q - (finger.initial_angle - preload.pip)) / pip_moment_arm(q, finger)
    x_locked = l_pip(q, finger) + tension / k_t
    # below the PIP break-away tension the finger does not move: X = T / k_t from T = 0
    t_low = np.linspace(0.0, tension[0], 50, endpoint=False)
    return np.concatenate([t_low, tension]), np.concatenate([t_low / k_t, x_locked])


def _table(x0: float, dx: float, values: np.ndarray) -> UniformTable:
    return UniformTable(F32(x0), F32(dx), np.asarray(values, dtype=np.float32))


def build_tables(finger: str = "middle", preload: SpringPreload | str = "late_pip",
                 orientation: Orientation = "sideways", hand: HandParams = DEFAULT_HAND,
                 locked_dx: float = 0.05e-3, locked_dt: float = 0.1) -> FingerTables:
    """The tables of one PSF channel: a finger name (``index`` ... ``little``) or ``thumb_ip``.

    ``preload`` is the fingers' spring preload; the thumb IP has its own (``ThumbParams.ip_preload_deg``)
    and ignores it. Grids: the free tables on the model's excursion grid, ``t_locked`` every ``locked_dx``
    [m], ``x_locked`` every ``locked_dt`` [N].
    """
    if finger == THUMB:
        return _thumb_tables(orientation, hand, locked_dx, locked_dt)
    names = [f.name for f in hand.fingers]
    if finger not in names:
        raise ValueError(f"channel must be one of {names + [THUMB]}, got {finger!r}")
    f = hand.finger(finger)
    p = preload_by_name(preload) if isinstance(preload, str) else preload
    prof = reference_profile(f, p, orientation, hand)
    t_l, x_l = pip_locked_profile(f, hand, p)
    x_grid = np.arange(0.0, x_l[-1] + locked_dx, locked_dx)
    t_grid = np.arange(0.0, t_l[-1] + locked_dt, locked_dt)
    inv = PipInverse.fit(f)
    table = _table
    return FingerTables(
        t_free=table(prof.x[0], prof.dx, prof.tension),
        q1_free=table(prof.x[0], prof.dx, prof.q1),
        q2_free=table(prof.x[0], prof.dx, prof.q2),
        t_locked=table(0.0, locked_dx, np.interp(x_grid, x_l, t_l)),
        x_locked=table(0.0, locked_dt, np.interp(t_grid, t_l, x_l)),
        pip_inverse=tuple(F32(c) for c in inv.coefficients),
        pip_inverse_l_max=F32(inv.l_max),
        k_t=F32(hand.sea.tendon_stiffness),
        initial_angle=F32(f.initial_angle),
    )


def _thumb_tables(orientation: Orientation, hand: HandParams, locked_dx: float, locked_dt: float) -> FingerTables:
    """The thumb IP's tables (module docstring): single-joint free profile, blocked-IP locked line."""
    t = hand.thumb
    prof = thumb_reference_profile(orientation, hand)
    k_t = hand.sea.tendon_stiffness
    t_max = hand.sea.max_tension  # the SEA cannot read more: the line ends with the block's travel
    x_grid = np.arange(0.0, t_max / k_t + locked_dx, locked_dx)
    t_grid = np.arange(0.0, t_max + 0.5 * locked_dt, locked_dt)  # ends on t_max
    return FingerTables(
        t_free=_table(prof.x[0], prof.dx, prof.tension),
        q1_free=_table(prof.x[0], prof.dx, prof.q1),
        # one entry: the lookup clamps, so it reads the initial angle everywhere (no flash for a constant)
        q2_free=_table(prof.x[0], prof.dx, np.array([t.initial_angle])),
        t_locked=_table(0.0, locked_dx, k_t * x_grid),
        x_locked=_table(0.0, locked_dt, t_grid / k_t),
        pip_inverse=tuple(F32(0.0) for _ in range(ORDER + 1)),
        pip_inverse_l_max=F32(0.0),
        k_t=F32(k_t),
        initial_angle=F32(t.initial_angle),
    )


def channel_tables(preload: SpringPreload | str = "late_pip", orientation: Orientation = "sideways",
                   hand: HandParams = DEFAULT_HAND) -> List[FingerTables]:
    """One table set per PSF channel, in :data:`CHANNELS` order (what the hand coordinator and the
    firmware's ``PSF_TABLES_BY_CHANNEL`` hold)."""
    return [build_tables(c, preload, orientation, hand) for c in CHANNELS]


_CHANNEL_TABLES: Dict[str, List[FingerTables]] = {}


def cached_channel_tables(orientation: str) -> List[FingerTables]:
    """:func:`channel_tables` for a named hand orientation with the default preload and hand, computed once per
    process (the rule-based hand controllers pick the set for how the hand is held at every episode's start)."""
    if orientation not in _CHANNEL_TABLES:
        _CHANNEL_TABLES[orientation] = channel_tables(orientation=orientation)
    return _CHANNEL_TABLES[orientation]
