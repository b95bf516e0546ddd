"""Sensor traces for the parity tests: the compressed golden files (tests/golden/*.npz) and the binary
format the C trace driver (host/psf_trace_main.c) reads; plus replays through either implementation.
"""

from __future__ import annotations

import json
import struct
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Callable, Dict, List, Tuple

import numpy as np

from policies.state_machine import Command, Estimates, Event, State, Thresholds

F32 = np.float32


@dataclass
class Trace:
    """One finger's raw inputs per tick (the device's view) and how to configure the state machine."""

    codes: np.ndarray  # ADC codes
    counts: np.ndarray  # encoder counts
    ticks: np.ndarray
    commands: np.ndarray  # Command per tick
    pause: np.ndarray  # pause input per tick
    calibration: Tuple[float, float]
    metres_per_count: float
    thresholds: Thresholds
    preload: float = 2.5
    name: str = ""

    def save(self, path: Path) -> None:
        np.savez_compressed(path, codes=self.codes.astype(np.int16), counts=self.counts.astype(np.int32),
                            ticks=self.ticks.astype(np.int32), commands=self.commands.astype(np.int8),
                            pause=self.pause.astype(np.uint8),
                            meta=np.array(json.dumps({"calibration": list(self.calibration),
                                                      "metres_per_count": self.metres_per_count,
                                                      "thresholds": asdict(self.thresholds),
                                                      "preload": self.preload, "name": self.name})))

    @classmethod
    def load(cls, path: Path) -> "Trace":
        with np.load(path) as z:
            meta = json.loads(str(z["meta"]))
            return cls(z["codes"].astype(np.int64), z["counts"].astype(np.int64), z["ticks"].astype(np.int64),
                       z["commands"].astype(np.int64), z["pause"].astype(bool), tuple(meta["calibration"]),
                       meta["metres_per_count"], Thresholds(**meta["thresholds"]), meta["preload"], meta["name"])


THRESHOLD_FIELDS = [f.name for f in fields(Thresholds)]


def write_binary(trace: Trace, path: Path, hand: bool = False) -> None:
    """The C driver's format; ``hand``: the same stream on all five channels (mode 1)."""
    th = trace.thresholds
    channels = 5 if hand else 1
    parts = [b"PSFT", struct.pack("<4i", 1, 1 if hand else 0, channels, trace.codes.size),
             struct.pack("<4f", *(float(F32(v)) for v in (trace.calibration[0], trace.calibration[1],
                                                          trace.metres_per_count, trace.preload)))]
    for name in THRESHOLD_FIELDS:
        v = getattr(th, name)
        parts.append(struct.pack("<i", int(v)) if isinstance(v, (bool, int)) else struct.pack("<f", float(F32(v))))
    rows = np.zeros((trace.codes.size, 1 + 4 * channels), dtype="<i4")
    rows[:, 0] = trace.ticks
    for c in range(channels):
        # hand mode: stagger the channels by a few ticks of the same stream so their phases differ
        shift = 7 * c
        idx = np.clip(np.arange(trace.codes.size) - shift, 0, trace.codes.size - 1)
        rows[:, 1 + 4 * c] = trace.codes[idx]
        rows[:, 2 + 4 * c] = trace.counts[idx]
        rows[:, 3 + 4 * c] = np.where(np.arange(trace.codes.size) == 0, trace.commands[0], trace.commands[idx])
        rows[:, 4 + 4 * c] = trace.pause[idx]
    parts.append(rows.tobytes())
    Path(path).write_bytes(b"".join(parts))


@dataclass
class Replay:
    duty: List[np.float32]
    state: List[State]
    events: List[Tuple[int, Event]]
    est: List[Estimates]  # after every tick when every_tick, else only the final one


def replay(trace: Trace, factory: Callable[..., Any], tables, every_tick: bool = True) -> Replay:
    """Run a fresh state machine (``factory`` = FingerStateMachine or FirmwareFingerStateMachine)."""
    sm = factory(tables, trace.calibration[0], trace.calibration[1], trace.metres_per_count, trace.thresholds)
    sm.set_preload(trace.preload)
    out = Replay([], [], [], [])
    for k in range(trace.codes.size):
        o = sm.step(int(trace.codes[k]), int(trace.counts[k]), int(trace.ticks[k]), Command(int(trace.commands[k])),
                    bool(trace.pause[k]))
        out.duty.append(o.duty)
        out.state.append(o.state)
        out.events += [(int(t), Event(e)) for t, e in o.events]
        if every_tick:
            out.est.append(_copy_est(sm.est))
    if not every_tick:
        out.est.append(_copy_est(sm.est))
    return out


def _copy_est(e: Estimates) -> Estimates:
    return Estimates(**{f.name: getattr(e, f.name) for f in fields(Estimates)})


def est_vector(e: Estimates) -> np.ndarray:
    return np.array([float(getattr(e, f.name)) for f in fields(Estimates)], dtype=np.float64)


def from_episode(ep, thresholds: Thresholds, command: Command = Command.START, preload: float = 2.5,
                 name: str = "") -> Trace:
    n = ep.codes.size
    commands = np.zeros(n, dtype=np.int64)
    commands[0] = int(command)
    return Trace(np.asarray(ep.codes), np.asarray(ep.counts), np.arange(n), commands, np.zeros(n, dtype=bool),
                 tuple(float(v) for v in ep.calibration), float(ep.metres_per_count), thresholds, preload, name)


def parse_driver_output(text: str) -> Dict[str, Any]:
    """Events, final states and estimates printed by the C trace driver."""
    events: Dict[int, List[Tuple[int, int]]] = {}
    states: Dict[int, int] = {}
    est: Dict[int, np.ndarray] = {}
    total = None
    for line in text.splitlines():
        p = line.split()
        if not p:
            continue
        if p[0] == "E":
            events.setdefault(int(p[1]), []).append((int(p[2]), int(p[3])))
        elif p[0] == "S":
            states[int(p[1])] = int(p[2])
        elif p[0] == "X":
            vals = [float.fromhex(v) if i not in (8, 9) else float(int(v)) for i, v in enumerate(p[2:])]
            est[int(p[1])] = np.array(vals)
        elif p[0] == "T":
            total = (int(p[1]), int(p[2]))
    return {"events": events, "states": states, "est": est, "total": total}
