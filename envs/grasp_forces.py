"""The contact-force / tendon-tension relation of the FingerGrasp bench, measured, and the fragile objects'
break force drawn from it (``TendonHand/FingerGrasp-v0``, issue 11).

**What is measured** (:func:`measure`, ``python -m envs.grasp_forces`` rewrites :data:`TABLE_FILE`): for every
channel (index, middle, ring, little, thumb IP), material (rigid, soft12, soft6, soft3) and contact position
(placement 0, 0.25, 0.5, 0.75, 1 for a finger; the thumb's offset -2, 0, +2 mm along its pad), eight
randomised units (:data:`SEEDS`) are loaded at full duty, each tick, from rest to 40 N of true tension (Table
III's load). Per tick the largest contact patch's normal force ``F`` (the larger of the proximal-phalanx and
the distal phalanx + pad normal-force sums, what :class:`~envs.finger_grasp.FingerGraspEnv` judges fracture
on) is recorded with the tension ``T``; the table holds, at each tension of :data:`TENSIONS`, the running
peak of ``F`` up to the first tick at that tension (a transient peak breaks an object as well as a steady
force), the largest and the smallest over the units.

**What it shows** (the committed table): the patch force per N of tension is set by the lever of the contact
(the tendon's moment arm against the contact's): on the middle finger at 40 N (weakest unit) 0.24-0.27 N/N at
the adaptive placement (the proximal phalanx's patch), 0.14-0.16 N/N distal-only (the pad's patch); the
material changes it by up to ~16 %. The 40 N force is 2.1-3.2 times the peak force up to 18 N (the default
band's upper edge) everywhere except the rigid cylinder at the adaptive placement (1.25-1.34): there a
full-speed touch of the proximal phalanx on PyBullet's rigid contact peaks at 7.5-7.8 N before the loading
begins (the impact, not the holding), and the break force must stay above that peak too.

**The break force** (:func:`break_force`): ``F_hold + u (F_40 - F_hold)`` with ``u`` drawn in
``fraction`` (default (0.35, 0.75)); ``F_hold`` is the largest force of any unit at the band's upper edge
and ``F_40`` the smallest at 40 N, both over the two table placements around the episode's (linear in
tension between table points, the extreme of the neighbours across placements: the conservative side each).
So holding anywhere in the band does not break the object, and loading it to 40 N does.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np

TABLE_FILE = Path(__file__).resolve().parent / "grasp_forces.json"
TENSIONS = (6.0, 10.0, 14.0, 18.0, 22.0, 26.0, 30.0, 34.0, 40.0)  # N: the table's tension grid
FINGER_PLACEMENTS = (0.0, 0.25, 0.5, 0.75, 1.0)
THUMB_OFFSETS = (-1.0, 0.0, 1.0)  # x the env's THUMB_JITTER (2 mm)
STIFFNESSES = ("rigid", "soft12", "soft6", "soft3")
DIGITS = ("index", "middle", "ring", "little", "thumb")
PAPER_LOAD = 40.0  # N
# randomised units per entry: with 3 the baseline's closest approach to a drawn break force was 0.36 N over
# 30 rigid adaptive episodes (the rigid adaptive touch varies most between units: which phalanx lands first)
SEEDS = tuple(range(8))


@lru_cache(maxsize=1)
def load_table() -> Dict[str, List[dict]]:
    """The committed table: ``"finger/stiffness"`` -> rows ``{"placement", "max", "min"}`` (forces [N] at
    :data:`TENSIONS`)."""
    data = json.loads(TABLE_FILE.read_text())
    if tuple(data["tensions"]) != TENSIONS:
        raise ValueError(f"{TABLE_FILE.name} was measured on another tension grid; rerun python -m envs.grasp_forces")
    return data["table"]


def _neighbours(rows: List[dict], placement: float, thumb: bool) -> List[dict]:
    if thumb:
        return rows  # every offset: the thumb's placement is drawn inside their span
    grid = [r["placement"] for r in rows]
    j = int(np.searchsorted(grid, placement, side="right"))
    return [rows[max(j - 1, 0)], rows[min(j, len(rows) - 1)]]


def force_bounds(finger: str, stiffness: str, placement: float, hold_tension: float) -> Tuple[float, float]:
    """(largest contact force [N] up to ``hold_tension`` [N], smallest at 40 N) for a channel, material and
    placement in [0, 1] (the thumb: any)."""
    rows = _neighbours(load_table()[f"{finger}/{stiffness}"], placement, finger == "thumb")
    f_hold = max(float(np.interp(hold_tension, TENSIONS, r["max"])) for r in rows)
    f_40 = min(r["min"][-1] for r in rows)
    return f_hold, float(f_40)


def break_force(finger: str, stiffness: str, placement: float, hold_tension: float, u: float) -> float:
    """The fragile object's break force [N] for a uniform draw ``u`` in [0, 1] of the fraction (module doc)."""
    f_hold, f_40 = force_bounds(finger, stiffness, placement, hold_tension)
    if not f_40 > f_hold:
        raise ValueError(f"{finger}/{stiffness} at placement {placement}: the contact force at {hold_tension} N "
                         f"({f_hold:.2f} N) is not below the one at 40 N ({f_40:.2f} N): no feasible break force")
    return f_hold + u * (f_40 - f_hold)


def check_hold_tension(finger: str, hold_tension: float) -> None:
    """``ValueError`` unless a break force exists for every material and placement of ``finger`` with the band's
    upper edge at ``hold_tension`` [N] (the largest force up to it below the smallest at 40 N). Measured limit:
    ~22 N (the rigid cylinder at the adaptive placement: the weakest unit's 40 N force, 9.5 N, is below the
    strongest unit's force at 24 N)."""
    for key, rows in load_table().items():
        if key.split("/")[0] != finger:
            continue
        for r in rows:
            f_hold, f_40 = float(np.interp(hold_tension, TENSIONS, r["max"])), r["min"][-1]
            if not f_40 > f_hold:
                raise ValueError(f"band's upper edge {hold_tension} N is too high for a fragile object that 40 N "
                                 f"breaks: {key} at placement {r['placement']} reaches {f_hold:.2f} N of contact "
                                 f"force there, {f_40:.2f} N at 40 N")


def load_to_40(finger: str, stiffness: str, placement: float, offset: float, seed: int) -> Tuple[np.ndarray, np.ndarray]:
    """Full duty from rest to 40 N true tension: per-tick (tension [N], largest patch force [N]) arrays."""
    from .finger_grasp import FingerGraspEnv  # the env uses this module's lookup: import it only to measure

    env = FingerGraspEnv(finger=finger, control_hz=1000, stiffness=stiffness, fragile=False,
                         placement=None if finger == "thumb" else placement, max_seconds=6.0,
                         band=(38.0, 39.0), hold_seconds=5.0)
    env.thumb_offset_override = offset
    env.reset(seed=seed)
    tension, force = [], []
    one = np.ones(1, dtype=np.float32)
    while True:
        _, _, term, trunc, info = env.step(one)
        tension.append(info["tension_true"])
        force.append(info["contact_force"])
        if info["tension_true"] >= PAPER_LOAD or term or trunc:
            break
    env.close()
    return np.asarray(tension), np.asarray(force)


def measure(seeds: Sequence[int] = SEEDS) -> Dict[str, List[dict]]:
    """The table (module doc): ~5 min on one core."""
    from .finger_grasp import THUMB_JITTER

    table: Dict[str, List[dict]] = {}
    for finger in DIGITS:
        for stiffness in STIFFNESSES:
            thumb = finger == "thumb"
            rows = []
            for g in (THUMB_OFFSETS if thumb else FINGER_PLACEMENTS):
                per_unit = []
                for seed in seeds:
                    t, f = load_to_40(finger, stiffness, 1.0 if thumb else g, g * THUMB_JITTER if thumb else 0.0, seed)
                    if t[-1] < PAPER_LOAD:
                        raise RuntimeError(f"{finger}/{stiffness} placement {g} seed {seed} never reached 40 N")
                    peak = np.maximum.accumulate(f)
                    per_unit.append([float(peak[np.flatnonzero(t >= x)[0]]) for x in TENSIONS])
                a = np.asarray(per_unit)
                rows.append({"placement": g, "max": a.max(0).round(3).tolist(), "min": a.min(0).round(3).tolist()})
            table[f"{finger}/{stiffness}"] = rows
    return table


if __name__ == "__main__":
    TABLE_FILE.write_text(json.dumps({"tensions": list(TENSIONS), "seeds": list(SEEDS), "table": measure()},
                                     indent=0) + "\n")
    print(f"wrote {TABLE_FILE}")
