"""Per-tick cost of the tendon layer on ``hand.urdf`` alone (fixed base, no objects): bare
``stepSimulation`` against the five PSF channels run by five :class:`~envs.psf_module.PsfModule` (one read
and one write each), by the Python reference bank and by the compiled bank.

Each variant runs the same duty script (close at full duty, then hold at 0.3: the fingers move, reach
their stops and load) on its own world; the variants are interleaved repeat by repeat so that machine load
hits them alike, and min and median over the repeats are reported. ``bare`` steps the same world with the
channel joints' default motors off (as the layers have them) and no torques; ``layer`` is a loop's time
minus the ``stepSimulation`` time measured inside the same loop (the physics of that moving scene);
``io_only`` makes the compiled bank's pybullet calls alone (one joint read, one write of zero torques): the
floor any Python-driven layer pays.

    python -m envs._bank.timing [--ticks 1500] [--repeats 7] (bank_c is hand.urdf with the CMC read as an
    extra joint, as envs.hand.Hand has it)
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Callable, Dict, List

import numpy as np
import pybullet as pb

from hand_urdf import DEFAULT_HAND
from hand_urdf.channels import CHANNELS_BY_NAME, PSF_CHANNELS
from hand_urdf.params import preload as preload_by_name
from hand_urdf.urdf_builder import URDF_DIR

from ..actuator import SeaCalibration
from ..bullet_sim import BulletSim
from ..psf_module import PsfModule
from ..tendon_bank import TendonBank


def _duty(k: int) -> float:
    return 1.0 if k < 1300 else 0.3


def _world():
    sim = BulletSim(dt=DEFAULT_HAND.dt)
    return sim, sim.load_urdf(URDF_DIR / "hand.urdf")


def _run(variant: str, ticks: int) -> Dict[str, float]:
    """One timed run: (total s, stepSimulation s) per tick of ``variant``."""
    hand = DEFAULT_HAND
    cal = SeaCalibration.nominal(hand.sea, hand.sensor)
    late = preload_by_name("late_pip")
    sim, body = _world()
    step = sim.client.stepSimulation
    clock = time.perf_counter
    duties = [[_duty(k)] * 5 for k in range(ticks)]
    stepping = 0.0
    if variant == "bare":
        # the same world with the channel joints' default motors off, as every layer has them, no torques
        idx = sim.joint_indices(body)
        sim.free_joints(body, [idx[j] for n in PSF_CHANNELS for j in CHANNELS_BY_NAME[n].joints
                               + (CHANNELS_BY_NAME[n].pad_joint,)])
        t0 = clock()
        for _ in range(ticks):
            step()
        total = clock() - t0
        stepping = total
    elif variant == "io_only":
        # the bank's pybullet calls alone (one joint read, one torque write of zeros): the I/O floor
        idx = sim.joint_indices(body)
        joints = [idx[j] for n in PSF_CHANNELS for j in CHANNELS_BY_NAME[n].joints + (CHANNELS_BY_NAME[n].pad_joint,)]
        sim.free_joints(body, joints)
        read = joints + [idx["thumb_cmc"]]
        get, put, cid, zeros = pb.getJointStates, pb.setJointMotorControlArray, sim.client._client, [0.0] * len(joints)
        t0 = clock()
        for _ in range(ticks):
            put(body, joints, pb.TORQUE_CONTROL, forces=zeros, physicsClientId=cid)
            s0 = clock()
            step()
            stepping += clock() - s0
            get(body, read, physicsClientId=cid)
        total = clock() - t0
    elif variant == "psf_modules":
        rng = np.random.default_rng(0)
        mods = [PsfModule(sim, body, n.split("_")[0], CHANNELS_BY_NAME[n].params(hand), hand,
                          None if n == "thumb_ip" else late, cal, rng) for n in PSF_CHANNELS]
        for m in mods:
            m.reset()
        t0 = clock()
        for d in duties:
            for m, di in zip(mods, d):
                m.actuate(di)
            s0 = clock()
            step()
            stepping += clock() - s0
            for m in mods:
                m.sense()
        total = clock() - t0
    else:
        bank = TendonBank.for_hand(sim, body, hand, late, [cal] * 5, np.random.default_rng(0),
                                   extra_joints=[sim.joint_indices(body)["thumb_cmc"]],
                                   backend="python" if variant == "bank_python" else "c")
        bank.reset()
        actuate, sense = bank.actuate, bank.sense
        t0 = clock()
        for d in duties:
            actuate(d)
            s0 = clock()
            step()
            stepping += clock() - s0
            sense()
        total = clock() - t0
    sim.close()
    return {"total": total / ticks, "step": stepping / ticks}


def measure(ticks: int = 1500, repeats: int = 7) -> Dict[str, Dict[str, float]]:
    """min and median [us per tick] of total, in-situ stepping and the layer (total - stepping)."""
    variants = ("bare", "io_only", "psf_modules", "bank_python", "bank_c")
    rows: Dict[str, List[Dict[str, float]]] = {v: [] for v in variants}
    for _ in range(repeats):
        for v in variants:
            rows[v].append(_run(v, ticks))
    out: Dict[str, Dict[str, float]] = {}
    for v, rs in rows.items():
        layer = [r["total"] - r["step"] for r in rs]
        stat: Callable[[List[float]], float]
        out[v] = {}
        for name, stat in (("min", min), ("median", statistics.median)):
            out[v][f"total_us_{name}"] = 1e6 * stat([r["total"] for r in rs])
            out[v][f"step_us_{name}"] = 1e6 * stat([r["step"] for r in rs])
            out[v][f"layer_us_{name}"] = 1e6 * stat(layer)
    bare = out["bare"]["total_us_min"]
    for v in variants:
        out[v]["ratio_vs_bare_min"] = out[v]["total_us_min"] / bare
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    print(json.dumps(measure(a.ticks, a.repeats), indent=2))


if __name__ == "__main__":
    main()
