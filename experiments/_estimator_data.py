"""Data for the learned tension-profile estimator: closed-loop FingerBench grasps, one record per channel.

Each record holds what the device saw (ADC codes, encoder counts, the unit's calibration and metres per
count), the rule-based estimator's output on that same stream (:class:`policies.state_machine.FingerStateMachine`
driving the motor, as in Table III: loading to 40 N, the soft halt off) and, for evaluation only, the true
joint angles at the first tick of distal contact (the instant the rule-based eqs. (10)-(11) estimate;
``experiments.contact_table``'s "actual" angles).

Conditions: every finger and the thumb IP (``build_tables("thumb_ip")``), adaptive and distal-only
placements (the thumb: distal-only), rigid / soft12 / soft6 / soft3, ADC noise, randomised units. The unit
is the episode seed: :class:`envs.finger_bench.FingerBenchEnv` draws the unit's parameters first from the
seeded generator, so one seed is one physical unit (springs, SEA, sensor, pad, motor) across every finger,
placement and object, and a unit held out of training is a seed never seen there.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from policies.reference_tables import build_tables
from policies.state_machine import Thresholds

from ._harness import run_episode

FINGERS = ("index", "middle", "ring", "little")
THUMB = "thumb"
STIFFNESSES = ("rigid", "soft12", "soft6", "soft3")
PLACEMENTS = ("adaptive", "distal_only")
LOADING = Thresholds(halt_on_soft=False, target_tension=40.0)  # Table III's loading (contact_table)
MAX_TICKS = 4000

Job = Tuple[str, str, str, int]  # (finger, placement, stiffness, unit seed)


def jobs(units: Sequence[int], fingers: Sequence[str] = FINGERS + (THUMB,)) -> List[Job]:
    """Every (finger, placement, stiffness, unit) the bench can make (the thumb: distal-only)."""
    out: List[Job] = []
    for f in fingers:
        for p in (("distal_only",) if f == THUMB else PLACEMENTS):
            for s in STIFFNESSES:
                out += [(f, p, s, int(u)) for u in units]
    return out


_TABLES: Dict[str, Any] = {}


def tables_of(finger: str):
    """The channel's reference tables, solved once per process."""
    name = "thumb_ip" if finger == THUMB else finger
    if name not in _TABLES:
        _TABLES[name] = build_tables(name)
    return _TABLES[name]


def bench_record(job: Job) -> Dict[str, Any]:
    """One closed-loop Table III grasp on FingerBench; what the device saw, the rule-based estimate, the truth."""
    finger, placement, stiffness, unit = job
    tables = tables_of(finger)
    ep = run_episode({"finger": finger, "obj": placement, "stiffness": stiffness, "randomise": True,
                      "sensor_noise": True}, tables, LOADING, seed=unit, max_ticks=MAX_TICKS)
    i_dc = ep.first_truth_tick("contact_distal")
    est = ep.estimates
    nan = float("nan")
    return {
        "source": "bench", "finger": finger, "placement": placement, "stiffness": stiffness, "unit": unit,
        "codes": ep.codes.astype(np.int32), "counts": ep.counts.astype(np.int32),
        "slope": float(ep.calibration[0]), "intercept": float(ep.calibration[1]), "mpc": float(ep.metres_per_count),
        "final_state": ep.final_state,
        "rb_q1": float(est.q1), "rb_q2": float(est.q2), "rb_rigid": int(est.rigid), "rb_grasp": int(est.grasp),
        "true_q1": float(ep.truth["q_mcp"][i_dc]) if i_dc is not None else nan,
        "true_q2": float(ep.truth["q_pip"][i_dc]) if i_dc is not None else nan,
        "true_q1_final": float(ep.truth["q_mcp"][-1]) if ep.codes.size else nan,
        "true_q2_final": float(ep.truth["q_pip"][-1]) if ep.codes.size else nan,
        "distal_contact_tick": -1 if i_dc is None else i_dc + 1,
    }


HAND = "hand"  # the placement of the hand env's records: wherever the grasp put the object on the digit
HAND_OBJECTS_SET = "blind_grasp"  # the library's primitives, each with its material in its name
HandJob = Tuple[str, str, int]  # (object, grasp type, seed)
HAND_UNIT_BASE = 1000  # the hand's units are other units than the bench's: their ids start here
STOP_EVENTS = ("SOFT", "TARGET_REACHED", "UNSTABLE", "HOLD")


def hand_jobs(seeds: Sequence[int], grasps: Sequence[str] = ("power",)) -> List[HandJob]:
    """Every library primitive (:data:`HAND_OBJECTS_SET`) x grasp type x seed."""
    from envs.object_library import default_library
    names = default_library().names(HAND_OBJECTS_SET)
    return [(n, g, int(s)) for n in names for g in grasps for s in seeds]


def hand_records(job: HandJob) -> List[Dict[str, Any]]:
    """One rule-based grasp on ``TendonHand/HandGrasp-v0`` (randomised unit, ADC noise); a record per PSF
    channel whose rule-based estimator found a distal contact.

    The stream of a channel runs from the grasp command (its STARTED event) to the end of its loading (its
    SOFT halt, target or instability), as the device saw it. The hand's ``info`` has no per-phalanx contact,
    so the truth is the true (q1, q2) at the tick the channel's DISTAL_CONTACT was reported for (the contact
    sample), interpolated linearly between the 50 Hz steps' ``info["q"]``.
    """
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids in a worker)
    from experiments._controllers import RuleBasedHandGrasp, run_episode as run_hand
    from hand_urdf.channels import PSF_CHANNELS
    from policies.coordinator import HAND_THRESHOLDS

    obj, grasp, seed = job
    ctrl = RuleBasedHandGrasp(grasp=grasp, thresholds=HAND_THRESHOLDS)
    env = gym.make("TendonHand/HandGrasp-v0", objects=obj, randomise=True, device_controller=ctrl).unwrapped
    out = run_hand(env, ctrl, seed=seed, keep_obs=True)
    env.close()
    rec = out["record"]
    ticks = np.asarray(rec.ticks)
    codes, counts = np.asarray(rec.codes), np.asarray(rec.counts)
    info_ticks = np.array([i["tick"] for i in out["infos"]], dtype=float)
    info_q = np.stack([i["q"] for i in out["infos"]])  # (steps, 5, 2)
    cal = ctrl.calibration
    stiffness = obj.rsplit("_", 1)[-1]
    records = []
    for ch, name in enumerate(PSF_CHANNELS):
        ev = [(t, e) for c, t, e in rec.finger_events if c == ch]
        start = next((t for t, e in ev if e == "STARTED"), None)
        dc = next((t for t, e in ev if e == "DISTAL_CONTACT"), None)
        if start is None or dc is None:
            continue
        stop = next((t for t, e in ev if e in STOP_EVENTS and t > dc), int(ticks[-1]))
        sel = (ticks >= start) & (ticks <= stop)
        est = out["estimates"][ch]
        q_dc = [float(np.interp(dc, info_ticks, info_q[:, ch, j])) for j in (0, 1)]
        records.append({
            "source": "hand", "finger": THUMB if name == "thumb_ip" else name, "placement": HAND,
            "stiffness": stiffness, "unit": HAND_UNIT_BASE + seed, "codes": codes[sel, ch].astype(np.int32),
            "counts": counts[sel, ch].astype(np.int32), "slope": float(cal.tension_slope[ch]),
            "intercept": float(cal.tension_intercept[ch]), "mpc": float(cal.metres_per_count),
            "final_state": f"{obj}/{grasp}", "rb_q1": float(est.q1), "rb_q2": float(est.q2),
            "rb_rigid": int(est.rigid), "rb_grasp": int(est.grasp), "true_q1": q_dc[0], "true_q2": q_dc[1],
            "true_q1_final": float(info_q[-1, ch, 0]), "true_q2_final": float(info_q[-1, ch, 1]),
            "distal_contact_tick": int(dc)})
    return records


def _any_record(job) -> List[Dict[str, Any]]:
    return hand_records(job) if len(job) == 3 else [bench_record(job)]


def generate(job_list: Sequence, workers: int = 2, progress: bool = True) -> List[Dict[str, Any]]:
    """Run bench jobs (:data:`Job`) and hand jobs (:data:`HandJob`) on at most ``workers`` processes (the
    machine's two cores); records in job order (a hand job gives one per channel)."""
    if workers <= 1:
        return [r for j in job_list for r in _any_record(j)]
    with ProcessPoolExecutor(max_workers=min(2, workers)) as pool:
        it = pool.map(_any_record, job_list, chunksize=2)
        if progress:
            from tqdm import tqdm
            it = tqdm(it, total=len(job_list), desc="estimator data")
        return [r for rs in it for r in rs]


def degrees(x: float) -> float:
    return math.degrees(x) if np.isfinite(x) else float("nan")


STREAMS = ("codes", "counts")
TEXT = ("source", "finger", "placement", "stiffness", "final_state")


def save(path, records: Sequence[Dict[str, Any]]) -> None:
    """Records to one ``.npz`` (no pickle): the streams concatenated with offsets, scalar fields as columns."""
    lengths = np.array([r["codes"].size for r in records], dtype=np.int64)
    cols: Dict[str, np.ndarray] = {"offsets": np.concatenate([[0], np.cumsum(lengths)])}
    for k in STREAMS:
        cols[k] = np.concatenate([r[k] for r in records]).astype(np.int32)
    for k in records[0]:
        if k in STREAMS:
            continue
        cols[k] = np.array([r[k] for r in records], dtype=str if k in TEXT else None)
    np.savez_compressed(path, **cols)


def load(path) -> List[Dict[str, Any]]:
    """The records :func:`save` wrote."""
    with np.load(path, allow_pickle=False) as z:
        off = z["offsets"]
        keys = [k for k in z.files if k not in STREAMS + ("offsets",)]
        cols = {k: z[k] for k in keys}
        streams = {k: z[k] for k in STREAMS}
    out = []
    for i in range(off.size - 1):
        r: Dict[str, Any] = {k: streams[k][off[i]:off[i + 1]] for k in STREAMS}
        for k in keys:
            v = cols[k][i]
            r[k] = str(v) if k in TEXT else v.item()
        out.append(r)
    return out
