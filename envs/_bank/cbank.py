"""The Python side of the compiled tendon bank: fills ``tb_channel`` constants from the same objects the
reference uses (TendonPath's bound routing, the actuator classes, PsfModule's per-digit constants), points
the C at the bank's numpy arrays once, and per tick only copies the joint states in and the forces out.

Hot path: no numpy calls, no per-tick buffers (the cffi arrays are preallocated; pybullet's own calls need
their argument lists), and the ADC noise pre-drawn per channel in blocks of 4096 from the bank's rng in
channel order, the draws :class:`envs.actuator.TensionSensor` makes.
"""

from __future__ import annotations

from operator import itemgetter
from typing import List, Sequence, Tuple

import numpy as np

from hand_urdf.tendon import NONE, TendonPath

from .._build_bank import source_hash
from ..actuator import GearMotor, SlidingBlock, TensionSensor
from ..psf_module import _ON_STOP, _STOP_BAND, digit_constants
from ._tendon_bank import ffi, lib

BLOCK = TensionSensor._BLOCK
_first, _second = itemgetter(0), itemgetter(1)


def extension_is_current() -> bool:
    """True when the compiled extension was built from the C sources as they are now."""
    return ffi.string(lib.tb_source_hash()).decode() == source_hash()


def _fill_path(c, path: TendonPath) -> None:
    """The routing constants TendonPath binds (its slots: the MCP geometry, branch schedule, rest paths)."""
    if path._thumb:
        c.thumb = 1
    else:
        g = path._mcp
        c.thumb = 0
        c.ex, c.ey = g.guide
        c.ax, c.ay = g.base
        c.bx, c.by = g.phalanx
        c.cx, c.cy = g.pip_bushing
        c.r, c.phi_bc, c.s_bc, c.phi_ea, c.s_ea = g.radius, g.phi_bc, g.s_bc, g.phi_ea, g.s_ea
        sw, br = path._switches, path._branches
        if len(sw) > lib.TB_MAX_SWITCH:
            raise ValueError(f"the MCP routing switches {len(sw)} times, the C bank holds {lib.TB_MAX_SWITCH}")
        c.n_switch = len(sw)
        for i, q in enumerate(sw):
            c.switches[i] = q
        for i, b in enumerate(br):
            c.branches[i] = max(int(b), NONE)
        c.p0_mcp = path._p0_mcp
    pip = path._pip
    c.pip_bx, c.pip_by = pip.bushing
    c.pip_kx, c.pip_ky = pip.knot
    c.pip_r = pip.radius
    c.p0_pip = path._p0_pip


class CBank:
    """The compiled backend of one :class:`envs.tendon_bank.TendonBank` (writes into its arrays)."""

    def __init__(self, bank, rng: np.random.Generator | None) -> None:
        hand, dt, n = bank.hand, bank.sim.dt, bank.n
        self._bank = bank
        self._ch = ffi.new("tb_channel[]", n)
        offset = tendon_offset = 0
        for i, (ch, js, lim) in enumerate(zip(bank.channels, bank.joints, bank.limits)):
            c = self._ch[i]
            c.n_tendon = ch.n_tendon
            c.offset, c.tendon_offset = offset, tendon_offset
            offset += len(js)
            tendon_offset += ch.n_tendon
            _fill_path(c, TendonPath(ch.params))
            q0 = ch.params.initial_angle
            zero, damping, inertia = digit_constants(ch.params, hand, ch.preload)
            c.q0, c.band_edge, c.stop_band = q0, q0 + _STOP_BAND, _STOP_BAND
            for j in range(2):
                c.spring_zero[j], c.damping[j] = zero[j], damping[j]
                c.stop_damping[j] = 0.25 * inertia[j] / dt
            for j, (lo, hi) in enumerate(lim):
                c.lo_edge[j], c.hi_edge[j] = lo + _ON_STOP, hi - _ON_STOP
            c.k, c.pad_k, c.pad_c, c.mu = hand.springs.joint_stiffness, hand.pad.stiffness, hand.pad.damping, \
                bank.routing_friction
            motor = GearMotor(hand.motor, dt)
            p = hand.motor
            c.deadband, c.v0, c.stall, c.blend, c.dt = p.deadband_duty, p.no_load_speed, p.stall_tension, \
                motor._blend, dt
            c.x_lo, c.x_hi = p.excursion_range
            block = SlidingBlock(hand.sea, dt)
            c.rigid = 0 if np.isfinite(block._kc) else 1
            c.ks, c.kc, c.y_max, c.t_stop, c.k_es, c.c_dt = block._ks, block._kc, block._y_max, block._t_stop, \
                block._k_es, block._c_dt
            c.travel = hand.sea.sliding_block_travel
            sensor = TensionSensor(hand.sensor, None)
            c.x0, c.scale, c.max_code = hand.sensor.block_zero_position, sensor._scale, hand.sensor.adc_max_code
            c.mpc = hand.motor.excursion_per_count
            c.skew = 0 if ch.sample_skew is None else 1
            c.frac = 0.0 if ch.sample_skew is None else ch.sample_skew / dt
        self._n_read = len(bank._read_joints)
        self._n_forces = offset
        self._n_bounds = tendon_offset
        self._q_in = ffi.new("double[]", self._n_read)
        self._qd_in = ffi.new("double[]", self._n_read)
        self._duty = ffi.new("double[]", n)
        self._forces = ffi.new("double[]", self._n_forces)
        self._bounds = ffi.new("double[]", max(self._n_bounds, 1))
        self._rng = rng
        self._lsb = hand.sensor.adc_noise_lsb
        self._noisy = bool(bank.sensor_noise and self._lsb > 0.0 and rng is not None)
        self._noise = np.zeros((n, BLOCK) if self._noisy else (1, 1))
        self._ni = BLOCK  # drawn at the first sense, as TensionSensor does
        b = ffi.new("tb_bank *")
        self._keep: List[object] = []

        def ptr(ctype: str, arr: np.ndarray):
            assert arr.flags.c_contiguous and arr.flags.writeable
            p = ffi.from_buffer(ctype, arr)
            self._keep.append(p)
            return p

        b.n, b.ch = n, self._ch
        b.q_in, b.qd_in, b.duty = self._q_in, self._qd_in, self._duty
        b.noise = ptr("double[]", self._noise) if self._noisy else ffi.NULL
        b.noise_stride = BLOCK
        b.q, b.qd = ptr("double[]", bank.q), ptr("double[]", bank.qd)
        b.tension, b.elastic = ptr("double[]", bank.tension), ptr("double[]", bank.elastic_tension)
        b.excursion, b.length = ptr("double[]", bank.excursion), ptr("double[]", bank.tendon_length)
        b.disp = ptr("double[]", bank.block_displacement)
        b.arms, b.torques = ptr("double[]", bank.moment_arms), ptr("double[]", bank.torques)
        b.codes, b.counts = ptr("int64_t[]", bank.codes), ptr("int64_t[]", bank.counts)
        b.forces, b.bounds = self._forces, self._bounds
        self._b = b
        self._sense = lib.tb_sense
        self._actuate = lib.tb_actuate
        self._unpack = ffi.unpack
        lib.tb_reset(b)

    def reset(self) -> None:
        lib.tb_reset(self._b)

    def sense(self, states: Sequence[tuple]) -> None:
        q, qd, n = self._q_in, self._qd_in, self._n_read
        q[0:n] = list(map(_first, states))  # positions and velocities: the states' first two fields
        qd[0:n] = list(map(_second, states))
        if self._noisy:
            if self._ni >= BLOCK:
                rng, lsb, noise = self._rng, self._lsb, self._noise
                for i in range(len(noise)):  # channel order: each channel's TensionSensor refill
                    noise[i] = rng.standard_normal(BLOCK) * lsb
                self._ni = 0
            self._sense(self._b, self._ni)
            self._ni += 1
        else:
            self._sense(self._b, 0)

    def actuate(self, duties: Sequence[float]) -> Tuple[list, list]:
        n = self._bank.n
        if len(duties) != n:
            raise ValueError(f"actuate needs {n} duties, got {len(duties)}")
        self._duty[0:n] = duties
        bad = self._actuate(self._b)
        if bad >= 0:
            raise ValueError(f"motor duty of channel {self._bank.channels[bad].name!r} must be in [-1, 1], "
                             f"got {self._duty[bad]}")
        return self._unpack(self._forces, self._n_forces), self._unpack(self._bounds, self._n_bounds)
