"""The firmware's grasp layer against its golden model on hand traces recorded from HandGrasp-v0
(tests/golden/hand/make_hand_golden.py): identical hand and finger events at identical ticks, phases, lift
flags, per-finger commands, float32 duties (bits) and estimates (bits)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from firmware_port.fsm import FirmwareHandCoordinator
from policies.coordinator import HAND_THRESHOLDS, HandCoordinator, HandEvent, load_grasp_trace, replay_grasp
from policies.reference_tables import channel_tables

GOLDEN = Path(__file__).resolve().parent / "golden" / "hand"
TRACES = sorted(GOLDEN.glob("*.npz"))
_LIFTED = (HandEvent.GRASP_STARTED, HandEvent.OPPOSED, HandEvent.ALL_CONTACT, HandEvent.READY,
           HandEvent.LIFT_CONFIRMED)
EXPECTED = {"power_rigid": _LIFTED, "power_soft": _LIFTED,
            "tripod_sphere": (HandEvent.GRASP_STARTED, HandEvent.OPPOSED, HandEvent.ABORTED, HandEvent.RELEASED)}


@functools.lru_cache(maxsize=None)
def tables(orientation: str):
    return channel_tables(orientation=orientation)


def _device_config(path: Path):
    """The recorded unit's calibration (eq. (3) per channel, metres per count) and the hand orientation of
    its reference tables, stored with its trace."""
    with np.load(path) as z:
        return (list(zip(z["cal_slope"].tolist(), z["cal_intercept"].tolist())), float(z["metres_per_count"]),
                str(z["orientation"]))


def test_the_hand_traces_exist():
    assert sorted(p.stem for p in TRACES) == sorted(EXPECTED), "run tests/golden/hand/make_hand_golden.py"


@pytest.mark.parametrize("path", TRACES, ids=[p.stem for p in TRACES])
def test_firmware_grasp_layer_matches_the_golden_model_on_a_recorded_hand_trace(path):
    tr = load_grasp_trace(path)
    cal, mpc, orientation = _device_config(path)
    args = (tables(orientation), cal, mpc, HAND_THRESHOLDS)
    py = replay_grasp(HandCoordinator(*args), tr["codes"], tr["counts"], tr["cmc_counts"], tr["command"], tr["ticks"])
    c = replay_grasp(FirmwareHandCoordinator(*args), tr["codes"], tr["counts"], tr["cmc_counts"], tr["command"],
                     tr["ticks"])
    # what each recorded episode went through (make_hand_golden.py): the power grasps opposed, closed,
    # loaded and lifted; the tripod on the 50 mm sphere loses a channel and aborts (the abort path)
    events = [HandEvent(e) for _, e, _ in py.hand_events]
    expected = EXPECTED[path.stem]
    assert [e for e in events if e in expected] == list(expected), events
    assert py.hand_events == c.hand_events
    assert py.finger_events == c.finger_events
    for name in ("phase", "lift", "states", "pause", "commands", "est_ticks"):
        assert np.array_equal(getattr(py, name), getattr(c, name)), name
    assert np.array_equal(py.duty.view(np.int32), c.duty.view(np.int32))
    assert np.array_equal(py.cmc_duty.view(np.int32), c.cmc_duty.view(np.int32))
    assert np.array_equal(py.estimates.view(np.int32), c.estimates.view(np.int32))
