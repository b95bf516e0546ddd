"""Python face of the C core (``firmware_port._psf``), interchangeable with the golden models:
:class:`FirmwareFingerStateMachine` for :class:`policies.state_machine.FingerStateMachine` and
:class:`FirmwareHandCoordinator` for :class:`policies.coordinator.HandCoordinator`.

The tables the C code looks up are the ``FingerTables`` passed in (copied into C arrays), so a parity
test compares the two implementations on identical data; the compiled-in header tables
(``psf_tables_default``, ``psf_tables_channel``) are checked against ``build_tables(channel)`` separately.
"""

from __future__ import annotations

from dataclasses import fields
from typing import List, Optional, Sequence, Tuple

import numpy as np

from policies.coordinator import (N, GraspConfig, GraspOutput, GraspType, GraspTypeConfig, HandCommand, HandEvent,
                                  HandOutput, Phase, per_channel_tables, per_channel_thresholds)
from policies.reference_tables import FingerTables, UniformTable
from policies.state_machine import Command, Estimates, Event, State, Thresholds, TickOutput

from ._build_ffi import source_hash
from ._psf import ffi, lib

F32 = np.float32
TABLE_NAMES = ("t_free", "q1_free", "q2_free", "t_locked", "x_locked")
EST_FIELDS = tuple(f.name for f in fields(Estimates))
INT_EST = ("grasp", "rigid")
TICK_MASK = (1 << 32) - 1  # the C ticks are uint32_t: a Python tick enters modulo 2^32, as the golden model's


# psf_cfg_t: the init-time verdicts of the C core (psf_fw.h), code -> name
CFG_NAMES = {int(getattr(lib, n)): n for n in dir(lib) if n.startswith("PSF_CFG_")}


def check_rc(rc: int, what: str) -> None:
    """ValueError naming the psf_cfg_t rule the C core refused (rc != PSF_CFG_OK)."""
    if rc != lib.PSF_CFG_OK:
        raise ValueError(f"the firmware refuses {what}: {CFG_NAMES.get(int(rc), 'unknown code')} ({int(rc)}), "
                         "see psf_fw.h psf_cfg_t")


def extension_is_current() -> bool:
    """True when the compiled extension was built from the C sources as they are now."""
    return ffi.string(lib.psf_source_hash()).decode() == source_hash()


def c_thresholds(th: Thresholds):
    """A psf_thresholds_t with the dataclass's values (floats rounded to float32 as the golden model does)."""
    c = ffi.new("psf_thresholds_t *")
    for f in fields(Thresholds):
        v = getattr(th, f.name)
        if isinstance(v, bool):
            setattr(c, f.name, v)
        elif isinstance(v, int):
            setattr(c, f.name, v)
        else:
            setattr(c, f.name, float(F32(v)))
    return c


class CTables:
    """psf_tables_t built from FingerTables; owns the C arrays (keep it alive as long as the finger)."""

    def __init__(self, tables: FingerTables) -> None:
        self.ptr = ffi.new("psf_tables_t *")
        self._keep = []
        for name in TABLE_NAMES:
            t: UniformTable = getattr(tables, name)
            vals = np.ascontiguousarray(t.values, dtype=np.float32)
            arr = ffi.new("float[]", vals.size)
            ffi.memmove(arr, vals.tobytes(), vals.nbytes)
            self._keep.append(arr)
            ct = getattr(self.ptr, name)
            ct.x0, ct.dx, ct.n, ct.v = float(F32(t.x0)), float(F32(t.dx)), int(vals.size), arr
        if len(tables.pip_inverse) != lib.PSF_PIP_ORDER + 1:
            raise ValueError("the C port holds a 5th-order PIP inverse")
        for k, cf in enumerate(tables.pip_inverse):
            self.ptr.pip_inverse[k] = float(F32(cf))
        self.ptr.pip_inverse_l_max = float(F32(tables.pip_inverse_l_max))
        self.ptr.k_t = float(F32(tables.k_t))
        self.ptr.initial_angle = float(F32(tables.initial_angle))


def estimates_from_c(c) -> Estimates:
    e = Estimates()
    for name in EST_FIELDS:
        v = getattr(c, name)
        setattr(e, name, int(v) if name in INT_EST else F32(v))
    return e


def _events(o) -> List[Tuple[int, Event]]:
    return [(int(o.events[k].tick), Event(int(o.events[k].event))) for k in range(o.n_events)]


class FirmwareFingerStateMachine:
    """The C ``psf_finger_step`` behind :class:`FingerStateMachine`'s interface."""

    def __init__(self, tables: FingerTables, calibration_slope: float, calibration_intercept: float,
                 metres_per_count: float, thresholds: Thresholds = Thresholds(), dtype=np.float32) -> None:
        if np.dtype(dtype) != np.float32:
            raise ValueError("the firmware computes in float32 only")
        self.th = thresholds
        self._tab = CTables(tables)
        self._th = c_thresholds(thresholds)
        self._f = ffi.new("psf_finger_t *")
        self._out = ffi.new("psf_tick_out_t *")
        rc = lib.psf_finger_init(self._f, self._tab.ptr, self._th, float(F32(calibration_slope)),
                                 float(F32(calibration_intercept)), float(F32(metres_per_count)))
        check_rc(rc, "this finger's config")

    def reset(self) -> None:
        lib.psf_finger_reset(self._f)

    def set_preload(self, tension: float) -> None:
        lib.psf_finger_set_preload(self._f, float(F32(tension)))

    @property
    def state(self) -> State:
        return State(int(self._f.state))

    @property
    def est(self) -> Estimates:
        return estimates_from_c(self._f.est)

    def step(self, code: int, counts: int, tick: int, command: Command = Command.NONE,
             pause: bool = False) -> TickOutput:
        lib.psf_finger_step(self._f, int(code), int(counts), int(tick) & TICK_MASK, int(command), bool(pause),
                            self._out)
        o = self._out
        return TickOutput(F32(o.duty), State(int(o.state)), _events(o))


class FirmwareHandCoordinator:
    """The C ``psf_hand_step`` behind :class:`policies.coordinator.HandCoordinator`'s interface."""

    def __init__(self, tables: FingerTables | Sequence[FingerTables], calibrations: Sequence[Tuple[float, float]],
                 metres_per_count: float, thresholds: Thresholds | Sequence[Thresholds] = Thresholds(),
                 cmc_gain: float = 0.01, cmc_max_duty: float = 1.0, grasp: GraspConfig = GraspConfig()) -> None:
        tabs = per_channel_tables(tables, calibrations)
        ths = per_channel_thresholds(thresholds)
        self._tabs = [CTables(t) for t in tabs]
        self._ths = [c_thresholds(t) for t in ths]
        self._th = self._ths[0]
        self._cfg = ffi.new("psf_hand_config_t *")
        for i in range(N):
            self._cfg.tab[i] = self._tabs[i].ptr
            self._cfg.cal_slope[i] = float(F32(calibrations[i][0]))
            self._cfg.cal_intercept[i] = float(F32(calibrations[i][1]))
        self._cfg.th = self._th
        self._cfg.metres_per_count = float(F32(metres_per_count))
        self._cfg.cmc_gain = float(F32(cmc_gain))
        self._cfg.cmc_max_duty = float(F32(cmc_max_duty))
        self._h = ffi.new("psf_hand_t *")
        self._in = ffi.new("psf_hand_in_t *")
        self._out = ffi.new("psf_hand_out_t *")
        check_rc(lib.psf_hand_init(self._h, self._cfg), "this hand's config")
        for i in range(1, N):
            check_rc(lib.psf_hand_set_thresholds(self._h, i, self._ths[i]), f"channel {i}'s thresholds")
        self._gcfg = c_grasp_config(grasp)
        check_rc(lib.psf_hand_set_grasp_config(self._h, self._gcfg), "this grasp config")
        self._gin = ffi.new("psf_grasp_in_t *")
        self._gout = ffi.new("psf_grasp_out_t *")

    @property
    def first(self) -> int:
        return int(self._h.first)

    @property
    def phase(self) -> Phase:
        return Phase(int(self._h.grasp.phase))

    @property
    def grasp(self) -> GraspType:
        return GraspType(int(self._h.grasp.type))

    @property
    def lift(self) -> bool:
        return self.phase in (Phase.READY, Phase.HOLDING)

    def estimates_all(self) -> List[Estimates]:
        return [self.estimates(i) for i in range(N)]

    def states(self) -> List[State]:
        return [State(int(self._h.finger[i].state)) for i in range(N)]

    def estimates(self, i: int) -> Estimates:
        return estimates_from_c(self._h.finger[i].est)

    def step(self, codes: Sequence[int], counts: Sequence[int], tick: int,
             commands: Optional[Sequence[Command]] = None, cmc_counts: int = 0, cmc_target: int = 0,
             cmc_enable: bool = False) -> HandOutput:
        inp = self._in
        inp.tick = int(tick) & TICK_MASK
        for i in range(N):
            inp.code[i] = int(codes[i])
            inp.counts[i] = int(counts[i])
            inp.command[i] = int(commands[i]) if commands is not None else 0
        inp.cmc_counts, inp.cmc_target, inp.cmc_enable = int(cmc_counts), int(cmc_target), bool(cmc_enable)
        lib.psf_hand_step(self._h, inp, self._out)
        return _hand_output(self._out)

    def grasp_step(self, codes: Sequence[int], counts: Sequence[int], tick: int, cmc_counts: int,
                   command: HandCommand = HandCommand.NONE) -> GraspOutput:
        """The C ``psf_hand_grasp_step`` behind :meth:`policies.coordinator.HandCoordinator.grasp_step`."""
        inp = self._gin
        inp.tick = int(tick) & TICK_MASK
        for i in range(N):
            inp.code[i] = int(codes[i])
            inp.counts[i] = int(counts[i])
        inp.cmc_counts, inp.command = int(cmc_counts), int(command)
        lib.psf_hand_grasp_step(self._h, inp, self._gout)
        o = self._gout
        return GraspOutput(_hand_output(o.hand), [Command(int(o.command[i])) for i in range(N)], Phase(int(o.phase)),
                           GraspType(int(o.type)), bool(o.lift), int(o.cmc_target), bool(o.cmc_enable),
                           [(int(o.events[k].tick), HandEvent(int(o.events[k].event)), int(o.events[k].arg))
                            for k in range(o.n_events)])


def _hand_output(o) -> HandOutput:
    outs = [TickOutput(F32(o.finger[i].duty), State(int(o.finger[i].state)), _events(o.finger[i])) for i in range(N)]
    return HandOutput(outs, [bool(o.pause[i]) for i in range(N)], F32(o.cmc_duty),
                      [(i, t, e) for i, oo in enumerate(outs) for t, e in oo.events])


def c_grasp_config(g: GraspConfig):
    """A psf_grasp_config_t with the dataclass's values (channel tuples as bit masks)."""
    c = ffi.new("psf_grasp_config_t *")
    for k, t in enumerate((g.power, g.tripod)):
        c.type[k].cmc_target, c.type[k].channels = int(t.cmc_target), t.mask
        c.type[k].min_channels = int(t.min_channels)
    for name in ("cmc_open_target", "cmc_tolerance", "cmc_dwell", "oppose_timeout", "close_timeout", "load_timeout",
                 "release_timeout", "drop_count"):
        setattr(c, name, int(getattr(g, name)))
    c.stop_on_fault = bool(g.stop_on_fault)
    return c


def grasp_config_from_c(c) -> GraspConfig:
    """The GraspConfig a psf_grasp_config_t holds (to compare the C defaults with the Python ones)."""
    types = [GraspTypeConfig(int(c.type[k].cmc_target), tuple(i for i in range(N) if (c.type[k].channels >> i) & 1),
                             int(c.type[k].min_channels)) for k in range(2)]
    return GraspConfig(types[0], types[1], *(int(getattr(c, n)) for n in (
        "cmc_open_target", "cmc_tolerance", "cmc_dwell", "oppose_timeout", "close_timeout", "load_timeout",
        "release_timeout", "drop_count")), stop_on_fault=bool(c.stop_on_fault))
