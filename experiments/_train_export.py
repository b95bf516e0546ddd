"""The files of a training run that a policy needs, and their export to ``policies/models/<name>/``.

* ``normalization.npz``: the ``VecNormalize`` observation statistics in plain numpy (read by
  :mod:`policies.learned` without SB3's VecEnv): ``mean/<key>``, ``var/<key>`` (``<key>`` is ``obs`` for a
  ``Box`` observation, the ``Dict`` key otherwise), ``clip_obs``, ``epsilon``; the policy's input is
  ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` (SB3's ``VecNormalize.normalize_obs``).
* ``curve.png``: the learning curve (training episode return from the Monitor logs; evaluation return and
  success rate from ``evaluations.npz``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

BOX_KEY = "obs"
EXPORTED = ("model.zip", "config.json", "normalization.npz", "curve.png")
MODELS_DIR = Path(__file__).resolve().parent.parent / "policies" / "models"


def save_normalization(vec_normalize: Any, path: Path) -> Path:
    """Write the observation statistics of a ``VecNormalize`` to ``path`` (``.npz``, see module docstring)."""
    arrays: Dict[str, np.ndarray] = {"clip_obs": np.float64(vec_normalize.clip_obs),
                                     "epsilon": np.float64(vec_normalize.epsilon),
                                     "norm_obs": np.bool_(vec_normalize.norm_obs)}
    rms = vec_normalize.obs_rms
    stats = rms.items() if isinstance(rms, dict) else [(BOX_KEY, rms)]
    for key, r in stats:
        arrays[f"mean/{key}"] = np.asarray(r.mean, dtype=np.float64)
        arrays[f"var/{key}"] = np.asarray(r.var, dtype=np.float64)
    np.savez(path, **arrays)
    return path


def _monitor_curve(run_dir: Path) -> Optional[np.ndarray]:
    """(timesteps, episode return) of every training episode in ``run_dir/monitor/*.monitor.csv``, in
    completion order (the cumulative episode lengths of all workers, sorted by wall time)."""
    rows: List[tuple] = []
    for f in sorted((run_dir / "monitor").glob("*.monitor.csv")):
        lines = f.read_text().splitlines()[2:]  # a JSON header line, then the column names
        for line in lines:
            parts = line.split(",")
            rows.append((float(parts[2]), float(parts[1]), float(parts[0])))  # t, l, r
    if not rows:
        return None
    rows.sort()
    a = np.asarray(rows)
    return np.stack([np.cumsum(a[:, 1]), a[:, 2]], axis=1)


def plot_curve(run_dir: Path, title: str, path: Optional[Path] = None) -> Path:
    """Draw ``run_dir``'s learning curve to ``path`` (default ``run_dir/curve.png``)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = path or run_dir / "curve.png"
    fig, (ax_r, ax_s) = plt.subplots(1, 2, figsize=(9, 3.4))
    train = _monitor_curve(run_dir)
    if train is not None:
        window = max(1, min(20, len(train) // 5))
        smooth = np.convolve(train[:, 1], np.ones(window) / window, mode="valid")
        ax_r.plot(train[:, 0], train[:, 1], ".", ms=2, alpha=0.3, color="C0")
        ax_r.plot(train[window - 1:, 0], smooth, color="C0", label=f"train (mean of {window})")
    ev = run_dir / "evaluations.npz"
    if ev.exists():
        d = np.load(ev)
        r = d["results"]
        ax_r.errorbar(d["timesteps"], r.mean(axis=1), yerr=r.std(axis=1), color="C1", marker="o", ms=3,
                      capsize=2, label="eval (deterministic)")
        if "successes" in d and d["successes"].size:
            ax_s.plot(d["timesteps"], d["successes"].mean(axis=1), "o-", color="C2", ms=3)
    ax_r.set_xlabel("env steps")
    ax_r.set_ylabel("episode return")
    ax_r.legend(fontsize=7)
    ax_s.set_xlabel("env steps")
    ax_s.set_ylabel("eval success rate")
    ax_s.set_ylim(-0.05, 1.05)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def export_run(run_dir: Path, name: str, which: str = "final", models_dir: Path = MODELS_DIR) -> Path:
    """Copy a run's policy to ``models_dir/name/`` (:data:`EXPORTED` files only: small, committed).

    Args:
        run_dir: a run folder of ``experiments.train`` (``runs/<env>/<algo>_<seed>``).
        which: ``"final"`` (the model at the end of training, with the final statistics) or ``"best"`` (the
            EvalCallback's best evaluation, with the statistics saved beside it at that moment).

    Returns:
        The model folder. ``config.json`` gains ``exported_from`` and ``which``.
    """
    run_dir = Path(run_dir)
    if which not in ("final", "best"):
        raise ValueError(f"which must be 'final' or 'best', got {which!r}")
    src = run_dir if which == "final" else run_dir / "best"
    model = src / ("model.zip" if which == "final" else "best_model.zip")
    if not model.exists():
        raise FileNotFoundError(f"{model} does not exist (is {run_dir} a finished run?)")
    dest = Path(models_dir) / name
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model, dest / "model.zip")
    norm = src / "normalization.npz"
    if norm.exists():
        shutil.copyfile(norm, dest / "normalization.npz")
    elif (dest / "normalization.npz").exists():
        (dest / "normalization.npz").unlink()
    config = json.loads((run_dir / "config.json").read_text())
    config.update(name=name, exported_from=str(run_dir), which=which)
    (dest / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    if (run_dir / "curve.png").exists():
        shutil.copyfile(run_dir / "curve.png", dest / "curve.png")
    return dest
