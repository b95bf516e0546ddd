"""Firmware hardening (issue 12 item 4): uint32 ticks that wrap, config validation at init, the libc-free
gate on the core's objects, and the libFuzzer harness, in the C core and its Python golden model alike."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from firmware_port.fsm import FirmwareFingerStateMachine, FirmwareHandCoordinator
from firmware_port.trace_io import Trace, est_vector, parse_driver_output, replay, write_binary
from policies.coordinator import HAND_THRESHOLDS, HandCoordinator, HandEvent, load_grasp_trace, replay_grasp
from policies.reference_tables import build_tables, channel_tables
from policies.state_machine import TICK_MOD, Command, Event, FingerStateMachine, State, Thresholds

HERE = Path(__file__).resolve().parent
FW = HERE.parents[0] / "firmware_port"
GOLDEN = HERE / "golden"
IMPLS = pytest.mark.parametrize("impl", [FingerStateMachine, FirmwareFingerStateMachine], ids=["python", "firmware"])


@functools.lru_cache(maxsize=None)
def tables():
    return build_tables()


def _shifted(tr: Trace, first_tick: int) -> Trace:
    """The same trace with its tick numbers moved to start at first_tick, modulo 2**32."""
    return Trace(tr.codes, tr.counts, (tr.ticks + first_tick) % TICK_MOD, tr.commands, tr.pause, tr.calibration,
                 tr.metres_per_count, tr.thresholds, tr.preload, tr.name)


def _bits(r) -> np.ndarray:
    return np.array([est_vector(e) for e in r.est]).astype(np.float32).view(np.int32)


# ----------------------------------------------------------------------------- ticks
@IMPLS
@pytest.mark.parametrize("wrap_at", ["int32_max", "uint32_max"])
def test_a_tick_wrap_in_the_middle_of_a_grasp_changes_nothing_but_the_tick_numbers(impl, wrap_at):
    """The tick origin is arbitrary: a grasp whose ticks cross 2**31 (where a signed counter overflows) or
    2**32 - 1 -> 0 (where the uint32 counter wraps) gives the same duties, states and estimates (bits) and
    the same events at the same ticks mod 2**32 as from tick 0; no FAULT_TICK_GAP."""
    tr = Trace.load(GOLDEN / "table3_adaptive_rigid.npz")
    base = replay(tr, impl, tables())
    first = (2**31 if wrap_at == "int32_max" else TICK_MOD) - tr.codes.size // 2  # the wrap mid-grasp
    moved = replay(_shifted(tr, first), impl, tables())
    assert [e for _, e in base.events if e == Event.RIGID] == [Event.RIGID]  # it does load a rigid object
    assert moved.events == [((t + first) % TICK_MOD, e) for t, e in base.events]
    assert moved.state == base.state and np.array_equal(np.array(moved.duty).view(np.int32),
                                                        np.array(base.duty).view(np.int32))
    assert np.array_equal(_bits(moved), _bits(base))


@IMPLS
def test_after_the_last_tick_only_tick_zero_is_continuous(impl):
    """2**32 - 1 -> 0 is the next tick; 2**32 - 1 -> 1 (one missed) and a repeated tick are gaps."""
    for nxt, fault in ((0, None), (1, Event.FAULT_TICK_GAP), (TICK_MOD - 1, Event.FAULT_TICK_GAP)):
        sm = impl(tables(), 0.066, -1.0, 4.5e-6, Thresholds())
        sm.step(200, 0, TICK_MOD - 2, Command.START)
        o = sm.step(200, 5, TICK_MOD - 1)
        assert o.state == State.FREE_FLEXION
        o = sm.step(200, 10, nxt)
        if fault is None:
            assert o.state == State.FREE_FLEXION and o.duty == 1.0 and o.events == []
        else:
            assert o.state == State.FAULT and o.duty == 0.0 and o.events == [(nxt, fault)]


@IMPLS
def test_the_first_sample_and_the_one_after_stop_need_no_previous_tick(impl):
    """No sentinel: the first sample may carry any tick (0, 2**31, 2**32 - 1) without a gap fault, and STOP
    keeps its tick as the continuity reference (the next tick after it is checked)."""
    for t0 in (0, 2**31 - 1, 2**31, TICK_MOD - 1):
        sm = impl(tables(), 0.066, -1.0, 4.5e-6, Thresholds())
        o = sm.step(200, 0, t0, Command.START)
        assert o.state == State.FREE_FLEXION and o.events == [(t0, Event.STARTED)]
        o = sm.step(200, 0, t0 + 1, Command.STOP)
        assert o.state == State.IDLE
        o = sm.step(200, 0, t0 + 3)
        assert o.state == State.FAULT and o.events == [((t0 + 3) % TICK_MOD, Event.FAULT_TICK_GAP)]


def test_the_hand_grasp_layer_across_the_wrap_matches_the_golden_model_bit_for_bit():
    """A recorded power grasp (HandGrasp-v0) with the wrap in its middle: C and Python agree on every
    output, and both equal the run from tick 0 with the tick numbers moved (the phase timeouts count
    modularly)."""
    path = GOLDEN / "hand" / "power_rigid.npz"
    tr = load_grasp_trace(path)
    with np.load(path) as z:
        cal = list(zip(z["cal_slope"].tolist(), z["cal_intercept"].tolist()))
        mpc, orientation = float(z["metres_per_count"]), str(z["orientation"])
    args = (channel_tables(orientation=orientation), cal, mpc, HAND_THRESHOLDS)
    # ticks 3100-3899 of the recording: idle, GRASP_POWER at 3160, OPPOSED, ALL_CONTACT at 3487, READY at
    # 3813; the wrap falls at 3480, inside CLOSE (whose timeout then counts across it)
    seg = {k: tr[k][3100:3900] for k in ("codes", "counts", "cmc_counts", "command")}
    t0 = np.arange(800, dtype=np.int64)
    first = TICK_MOD - 380
    ticks = (t0 + first) % TICK_MOD
    base = replay_grasp(HandCoordinator(*args), *seg.values(), t0)
    py = replay_grasp(HandCoordinator(*args), *seg.values(), ticks)
    c = replay_grasp(FirmwareHandCoordinator(*args), *seg.values(), ticks)
    assert [HandEvent(e) for _, e, _ in base.hand_events] == [
        HandEvent.GRASP_STARTED, HandEvent.OPPOSED, HandEvent.ALL_CONTACT, HandEvent.READY]
    assert py.hand_events == c.hand_events == [((t + first) % TICK_MOD, e, a) for t, e, a in base.hand_events]
    assert py.finger_events == c.finger_events == [(ch, (t + first) % TICK_MOD, e) for ch, t, e in base.finger_events]
    for name in ("phase", "lift", "states", "pause", "commands"):
        assert np.array_equal(getattr(py, name), getattr(c, name)), name
        assert np.array_equal(getattr(py, name), getattr(base, name)), name
    assert np.array_equal(py.duty.view(np.int32), c.duty.view(np.int32))
    assert np.array_equal(py.estimates.view(np.int32), c.estimates.view(np.int32))
    assert np.array_equal(py.estimates.view(np.int32), base.estimates.view(np.int32))
