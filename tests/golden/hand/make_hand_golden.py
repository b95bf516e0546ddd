"""Regenerate the hand traces of tests/test_hand_parity.py (tests/golden/hand/*.npz, kept apart from the
finger traces of tests/test_firmware_parity.py): HandGrasp-v0 episodes driven by the rule-based
grasp (the Python grasp layer on the device, the host lifting), stored as the raw per-tick stream the
device saw (ADC codes, SEA encoder counts, CMC encoder count, the host's hand command):

    .venv/bin/python tests/golden/hand/make_hand_golden.py

A rigid cylinder (power grasp, lifted and held), a soft one (power grasp, soft halts) and a sphere on its
support (tripod pinch). The parity test replays each trace through the Python golden model and the C
firmware and asserts identical events, ticks, phases, commands, duties and estimates; a regeneration
(e.g. after a change of the hand's parameters) needs no other update.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

import gymnasium as gym  # noqa: E402

import envs  # noqa: E402,F401
from experiments._controllers import RuleBasedHandGrasp, run_episode  # noqa: E402
from policies.coordinator import HAND_THRESHOLDS  # noqa: E402

CASES = (("power_rigid", "cylinder_d50_rigid", "power"),
         ("power_soft", "sphere_d80_soft12", "power"),
         ("tripod_sphere", "sphere_d50_rigid", "tripod"))
MAX_STEPS = 350  # 7 s at 50 Hz: opposition, closing, loading, lift and part of the hold


def record(obj: str, grasp: str, seed: int = 0):
    ctrl = RuleBasedHandGrasp(grasp=grasp, thresholds=HAND_THRESHOLDS)
    env = gym.make("TendonHand/HandGrasp-v0", objects=obj, randomise=True, device_controller=ctrl).unwrapped
    out = run_episode(env, ctrl, seed=seed, max_steps=MAX_STEPS)
    out["calibration"] = env.calibration
    out["orientation"] = ctrl.orientation  # the reference tables' hand orientation
    env.close()
    return out


def main() -> None:
    for name, obj, grasp in CASES:
        out = record(obj, grasp)
        tr = out["record"].trace()
        cal = out["calibration"]
        tr.update(cal_slope=np.asarray(cal.tension_slope), cal_intercept=np.asarray(cal.tension_intercept),
                  metres_per_count=np.asarray(cal.metres_per_count), orientation=np.asarray(out["orientation"]))
        np.savez_compressed(HERE / f"{name}.npz", **tr)
        events = [e for _, e, _ in out["record"].hand_events]
        print(f"{name}: {tr['codes'].shape[0]} ticks, hand events {events}, success {out['info']['is_success']}")


if __name__ == "__main__":
    main()
