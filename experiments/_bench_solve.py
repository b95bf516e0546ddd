"""``experiments.bench``'s profile-solve section (issue 12 item 7).

"Profile solve" is the quasi-static reference profile of :mod:`policies.finger_model` (paper Section III-A,
eqs. (4)-(12)): the tendon excursion stepped over [0, x_max] in 0.05 mm steps, each step an SLSQP minimisation
of the finger's potential energy warm-started from the last; the state machine's reference tables
(:mod:`policies.reference_tables`) are built from it. :func:`policies.finger_model.timed_solve` is the
measurement the target (<= 2 s per uncached profile, issue 1; ``experiments.free_flexion`` reports it once)
refers to. Measured here, uncached, over repeats: the middle finger's free-flexion profile (0..40 mm, the
default range; late-PIP preload, sideways), the thumb IP's (0..32 mm), and the PIP inverse of Section III-B
(:class:`policies.pip_inverse.PipInverse`): its minimax fit (once per finger) and one evaluation (what the
estimator calls per tick). Thread CPU time of a single-threaded computation (scipy; the machine is shared,
and wall time counts other processes' slices: on this 2-core machine at load ~5 the wall time of the finger's
solve was twice its CPU time), with the wall time beside it; min and median.
"""

from __future__ import annotations

import time
from typing import Any, Dict, List

import numpy as np

from ._bench_run import stats

SOLVE_TARGET_S = 2.0  # per uncached profile (experiments.free_flexion: "target <= 2 s")


def measure_solve(repeats: int, x_max: float = 40.0e-3, thumb_x_max: float = 32.0e-3,
                  calls: int = 20000) -> Dict[str, Any]:
    """Seconds per uncached profile solve (finger, thumb) and per PIP-inverse fit, us per PIP-inverse call,
    each min and median over ``repeats``; ``x_max`` [m] shortens the excursion range (``--quick``)."""
    from hand_urdf.params import DEFAULT_HAND
    from policies.finger_model import reference_profile, thumb_reference_profile
    from policies.pip_inverse import PipInverse

    finger_s: List[float] = []
    finger_wall_s: List[float] = []
    thumb_s: List[float] = []
    fit_s: List[float] = []
    call_us: List[float] = []
    rows = 0
    for _ in range(repeats):
        t0, w0 = time.thread_time(), time.perf_counter()
        prof = reference_profile(preload="late_pip", orientation="sideways", x_max=x_max, use_cache=False)
        finger_s.append(time.thread_time() - t0)
        finger_wall_s.append(time.perf_counter() - w0)
        rows = int(prof.x.size)
        t0 = time.thread_time()
        thumb_reference_profile(orientation="sideways", x_max=thumb_x_max, use_cache=False)
        thumb_s.append(time.thread_time() - t0)
        t0 = time.thread_time()
        inv = PipInverse.fit(DEFAULT_HAND.finger("middle"))
        fit_s.append(time.thread_time() - t0)
        lengths = np.linspace(0.0, inv.l_max, calls).tolist()
        t0 = time.thread_time()
        for x in lengths:
            inv(x)
        call_us.append((time.thread_time() - t0) / calls * 1e6)
    return {"finger_profile_s": stats(finger_s), "finger_profile_wall_s": stats(finger_wall_s), "finger_profile_rows": rows, "finger_x_max_mm": x_max * 1e3,
            "thumb_profile_s": stats(thumb_s), "thumb_x_max_mm": thumb_x_max * 1e3,
            "pip_inverse_fit_s": stats(fit_s), "pip_inverse_call_us": stats(call_us),
            "target_s": SOLVE_TARGET_S, "within_target": bool(np.median(finger_s) <= SOLVE_TARGET_S),
            "repeats": repeats}


def report(r: Dict[str, Any]) -> List[str]:
    f, t, fit, call = r["finger_profile_s"], r["thumb_profile_s"], r["pip_inverse_fit_s"], r["pip_inverse_call_us"]
    w = r["finger_profile_wall_s"]
    return ["# Profile solve (policies.finger_model, uncached; thread CPU time)", "",
            "| what | min | median | target |", "|---|---|---|---|",
            f"| middle finger profile, 0..{r['finger_x_max_mm']:.0f} mm ({r['finger_profile_rows']} SLSQP steps) | "
            f"{f['min']:.3f} s | {f['median']:.3f} s | <= {r['target_s']:g} s |",
            f"| the same, wall time | {w['min']:.3f} s | {w['median']:.3f} s | |",
            f"| thumb IP profile, 0..{r['thumb_x_max_mm']:.0f} mm | {t['min']:.3f} s | {t['median']:.3f} s | |",
            f"| PIP inverse minimax fit | {fit['min']:.3f} s | {fit['median']:.3f} s | |",
            f"| PIP inverse, one evaluation | {call['min']:.1f} us | {call['median']:.1f} us | |", ""]
