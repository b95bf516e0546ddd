"""``experiments.bench``'s firmware section (issue 12 item 7): x86-64 instructions per 1 kHz tick of the C core
for one finger (``psf_finger_step``) and for the whole hand (``psf_hand_step``: five channels, the coordinator
and the CMC loop), at a stated phase: LOADING and HOLD (paper Fig. 7b; Section III-C).

Method: :mod:`experiments.firmware_cost`'s (the host -O2 build of the core, driven by the trace driver under
``valgrind --tool=callgrind`` counting only inside the step function; counts are repeatable where timings are
not). The trace is the recorded Table III adaptive grasp of the rigid cylinder (``tests/golden``); the phases'
ticks come from replaying it through the Python state machine (bit-identical to the C core,
``tests/test_firmware_parity.py``). A phase's cost is a difference of two prefixes of the same trace: the
instructions of the first ``b`` ticks minus those of the first ``a`` ticks, over ``b - a``, where [a, b) lies
inside the phase (in hand mode the driver staggers channel c by 7c ticks, so the window starts 28 ticks later,
and the C core's own states at both ends of the window are recorded: the window starts one tick after the
phase's first (the transition tick is not counted) and, where a channel (the thumb IP, on its own tables)
enters the phase later, moves on 8 ticks at a time, at most 4 times, until every channel is in it).
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Tuple

import numpy as np

from firmware_port.trace_io import Trace, replay
from policies.reference_tables import build_tables
from policies.state_machine import FingerStateMachine, State

from .firmware_cost import GOLDEN, _make, callgrind_per_tick

TRACE = "table3_adaptive_rigid"
PHASES = (State.FREE_FLEXION, State.LOADING, State.HOLD)
HAND_STAGGER = 7 * 4  # ticks: the driver's shift of the last channel (firmware_port.trace_io.write_binary)


def _prefix(trace: Trace, n: int, tag: str) -> Trace:
    return Trace(trace.codes[:n], trace.counts[:n], trace.ticks[:n], trace.commands[:n], trace.pause[:n],
                 trace.calibration, trace.metres_per_count, trace.thresholds, trace.preload, f"{trace.name}_{tag}_{n}")


def phase_windows(trace: Trace) -> Dict[str, Tuple[int, int]]:
    """Each phase of :data:`PHASES`: its [first, end) ticks in the trace's Python replay."""
    states = np.array([int(s) for s in replay(trace, FingerStateMachine, build_tables(), every_tick=False).state])
    out = {}
    for ph in PHASES:
        idx = np.flatnonzero(states == int(ph))
        if idx.size == 0 or idx[-1] - idx[0] + 1 != idx.size:
            raise RuntimeError(f"{trace.name}: phase {ph.name} is not one run of ticks")
        out[ph.name] = (int(idx[0]), int(idx[-1]) + 1)
    return out


def _build_driver(work: Path) -> Path:
    # another session may be mid-edit on the C core: one retry after a pause before giving up
    try:
        _make("host", work)
    except RuntimeError:
        time.sleep(20.0)
        _make("host", work)
    return work / "host" / "psf_trace"


def measure_firmware() -> Dict[str, Any]:
    """Instructions per tick in each phase for one finger and the whole hand (module docstring), plus the
    whole trace's average for each."""
    if shutil.which("valgrind") is None:
        raise RuntimeError("valgrind is missing (scripts/test.sh installs it)")
    trace = Trace.load(GOLDEN / f"{TRACE}.npz")
    windows = phase_windows(trace)
    out: Dict[str, Any] = {"trace": TRACE, "ticks": int(trace.codes.size),
                           "phase_ticks": {k: list(v) for k, v in windows.items()}}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        driver = _build_driver(work)
        cache: Dict[Tuple[bool, int], Dict[str, Any]] = {}

        def run(hand: bool, n: int) -> Dict[str, Any]:
            if (hand, n) not in cache:
                tag = "hand" if hand else "finger"
                cache[(hand, n)] = callgrind_per_tick(driver, _prefix(trace, n, tag), work, hand=hand) if n > 0 \
                    else {"instructions": 0, "final_states": []}
            return cache[(hand, n)]

        for hand, label in ((False, "one_finger"), (True, "five_fingers")):
            rows: Dict[str, Any] = {}
            for name, (a, b) in windows.items():
                a = a + 1 + (HAND_STAGGER if hand else 0)
                lo, hi = run(hand, a), run(hand, b)
                for _ in range(4):  # at most 32 ticks on (a core that never enters the phase is reported, not searched)
                    if all(State(s).name == name for s in lo["final_states"]) or a + 8 >= b - 16:
                        break
                    a += 8
                    lo = run(hand, a)
                states = [State(s).name for s in lo["final_states"]] + [State(s).name for s in hi["final_states"]]
                rows[name] = {"window": [a, b], "instructions_per_tick": (hi["instructions"] - lo["instructions"]) / (b - a),
                              "states_at_window_start": [State(s).name for s in lo["final_states"]],
                              "states_at_window_end": [State(s).name for s in hi["final_states"]],
                              "all_channels_in_phase": bool(states) and all(s == name for s in states)}
            whole = run(hand, trace.codes.size)
            rows["whole_trace"] = {"instructions_per_tick": whole["instructions"] / trace.codes.size}
            out[label] = rows
    return out


def report(r: Dict[str, Any]) -> List[str]:
    lines = ["# Firmware instructions per tick (callgrind, x86-64 host -O2)", "",
             f"Trace {r['trace']} ({r['ticks']} ticks); phases from the Python replay {r['phase_ticks']}; windows "
             "measured: " + ", ".join(f"{ph} {r['one_finger'][ph]['window']} / {r['five_fingers'][ph]['window']}"
                                      for ph in r['phase_ticks']) + " (one finger / hand).", "",
             "| phase | one finger (psf_finger_step) | five fingers (psf_hand_step) | all channels in phase |",
             "|---|---|---|---|"]
    for ph in [p.name for p in PHASES] + ["whole_trace"]:
        one, five = r["one_finger"][ph], r["five_fingers"][ph]
        flag = "" if ph == "whole_trace" else f"{one['all_channels_in_phase']} / {five['all_channels_in_phase']}"
        lines.append(f"| {ph} | {one['instructions_per_tick']:.0f} | {five['instructions_per_tick']:.0f} | {flag} |")
    lines += ["", "Goal (experiments.firmware_cost): <= 5000 instructions per tick for the whole hand.", ""]
    return lines
