"""The comparison's statistics: the percentile bootstrap confidence interval of a mean (issue 11 item 5).

Percentile bootstrap (Efron): draw ``resamples`` samples of size n with replacement from the n observed
values, take each resample's mean, and report the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of
those means as the interval. A rate (success, fracture, recognition) is the mean of 0/1 values, so the same
function serves every metric. The resampling generator is seeded (``numpy.random.default_rng(seed)``): the
same values give the same interval on every run.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

RESAMPLES = 2000  # bootstrap resamples of every interval in the comparison
LEVEL = 0.95  # two-sided coverage of the intervals
SEED = 0  # seed of the resampling generator


def bootstrap_ci(values: Sequence[float], resamples: int = RESAMPLES, level: float = LEVEL,
                 seed: int = SEED) -> Optional[Tuple[float, float]]:
    """Percentile bootstrap interval of the mean of ``values``.

    Args:
        values: the n observations (1-D; a rate's are 0/1). ``None`` entries are not allowed here: the
            caller decides what a missing value means.
        resamples: B, the number of resamples (>= 1).
        level: the interval's coverage in (0, 1), e.g. 0.95.
        seed: seed of the resampling generator.

    Returns:
        ``(lo, hi)`` in the values' unit, or ``None`` for no values (n = 0).
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level!r}")
    if isinstance(resamples, bool) or int(resamples) != resamples or resamples < 1:
        raise ValueError(f"resamples must be an integer >= 1, got {resamples!r}")
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.size == 0:
        return None
    if not np.all(np.isfinite(v)):
        raise ValueError("values must be finite")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, v.size, size=(int(resamples), v.size))  # (B, n) indices drawn with replacement
    means = v[idx].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def estimate(values: Sequence[Optional[float]], resamples: int = RESAMPLES, level: float = LEVEL,
             seed: int = SEED) -> Dict[str, Any]:
    """``{"mean", "ci": [lo, hi], "n"}`` of the values that are not ``None`` (mean and interval ``None`` when
    there are none: the metric does not apply or never happened, e.g. time to success without a success)."""
    v = [float(x) for x in values if x is not None]
    ci = bootstrap_ci(v, resamples, level, seed)
    return {"mean": float(np.mean(v)) if v else None, "ci": None if ci is None else [ci[0], ci[1]], "n": len(v)}
