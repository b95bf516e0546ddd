"""Proprioceptive object recognition (paper Section V-D, Fig. 15): geometry from the grasp posture, then
stiffness within each geometry from the averaged relative stiffness.

Feature (:data:`FEATURES`, 10 values per grasp): the nine estimated joint angles [deg] (MCP and PIP of the
index, middle, ring and little fingers at contact, eqs. (10)-(11), and the thumb IP) and the relative
stiffness k_rel averaged over the five PSF channels [N/mm] (the global loading slope from the distal contact,
eq. (13)). Two stages, as in the paper:

1. **geometry**: a k-NN classifier (scikit-learn ``KNeighborsClassifier``, k = 3, Euclidean) on the nine
   angles;
2. **stiffness**: within the predicted geometry, a k-NN (k = 3, or the class's sample count if smaller) on
   the averaged k_rel.

A fitted :class:`ObjectRecognizer` is saved with its feature definition and format version
(:meth:`ObjectRecognizer.save`) and loading checks both (:func:`load`): a missing, corrupt or other-version
file raises :class:`RecognitionFileError` naming the problem. :func:`cross_validate` gives the paper's 5-fold
accuracies and confusion matrices. Pure numpy + scikit-learn (no pybullet, no envs).
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Sequence, Tuple

import numpy as np
from sklearn.model_selection import StratifiedKFold
from sklearn.neighbors import KNeighborsClassifier

FORMAT = "tendonhand-recognition"
VERSION = 1
ANGLES = ("index_mcp", "index_pip", "middle_mcp", "middle_pip", "ring_mcp", "ring_pip", "little_mcp", "little_pip",
          "thumb_ip")
FEATURES = ANGLES + ("mean_k_rel",)
UNITS = {**{a: "deg" for a in ANGLES}, "mean_k_rel": "N/mm"}
K = 3  # paper: k = 3, Euclidean


class RecognitionFileError(ValueError):
    """A recognizer file that is missing, corrupt, or of another format or version."""


def feature_vector(angles_deg: Sequence[float], k_rel_n_per_mm: Sequence[float]) -> np.ndarray:
    """The 10-element feature (:data:`FEATURES`) from nine joint angles [deg] and the five channels' k_rel
    [N/mm] (NaN entries, a channel without a distal contact, are left out of the mean)."""
    a = np.asarray(angles_deg, dtype=float).reshape(-1)
    k = np.asarray(k_rel_n_per_mm, dtype=float).reshape(-1)
    if a.shape != (len(ANGLES),):
        raise ValueError(f"need {len(ANGLES)} joint angles {list(ANGLES)}, got shape {a.shape}")
    if k.shape != (5,):
        raise ValueError(f"need the five channels' k_rel, got shape {k.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"joint angles must be finite, got {a.tolist()}")
    finite = k[np.isfinite(k)]
    if finite.size == 0:
        raise ValueError("no channel has a relative stiffness (all k_rel NaN)")
    return np.concatenate([a, [float(finite.mean())]])


def _check_xy(x: np.ndarray, *labels: Sequence[str]) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(FEATURES):
        raise ValueError(f"features must have shape (n, {len(FEATURES)}) ({', '.join(FEATURES)}), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("features must be finite")
    for lab in labels:
        if len(lab) != len(x):
            raise ValueError(f"{len(lab)} labels for {len(x)} feature rows")
    return x


@dataclass
class ObjectRecognizer:
    """Geometry k-NN on the nine angles, then a stiffness k-NN per geometry on the averaged k_rel."""

    k: int = K

    def fit(self, x: np.ndarray, geometry: Sequence[str], stiffness: Sequence[str]) -> "ObjectRecognizer":
        """``x`` (n, 10) features, ``geometry`` and ``stiffness`` (n,) labels."""
        x = _check_xy(x, geometry, stiffness)
        if len(x) < self.k:
            raise ValueError(f"need at least k = {self.k} training grasps, got {len(x)}")
        self._x, self._g, self._s = x.copy(), np.asarray(geometry, dtype=str), np.asarray(stiffness, dtype=str)
        self.geometry_ = KNeighborsClassifier(n_neighbors=self.k, metric="euclidean").fit(x[:, :len(ANGLES)], self._g)
        self.stiffness_: Dict[str, KNeighborsClassifier] = {}
        for g in np.unique(self._g):
            m = self._g == g
            k = min(self.k, int(m.sum()))
            self.stiffness_[str(g)] = KNeighborsClassifier(n_neighbors=k, metric="euclidean").fit(
                x[m][:, len(ANGLES):], self._s[m])
        return self

    def predict(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(geometry (n,), stiffness (n,)) for features ``x`` (n, 10) (or one (10,) row)."""
        if not hasattr(self, "geometry_"):
            raise RuntimeError("fit() or load() the recognizer first")
        x = _check_xy(np.atleast_2d(x))
        g = self.geometry_.predict(x[:, :len(ANGLES)])
        s = np.array([self.stiffness_[str(gi)].predict(xi[None, len(ANGLES):])[0] for gi, xi in zip(g, x)])
        return g, s

    # ------------------------------------------------------------------ file
    def save(self, path: Path | str) -> Path:
        """Write the training set with the feature definition and the format version (a zip of a JSON
        header and an npz); refitting on load gives the same classifier."""
        if not hasattr(self, "geometry_"):
            raise RuntimeError("fit() the recognizer before saving it")
        path = Path(path)
        header = {"format": FORMAT, "version": VERSION, "features": list(FEATURES), "units": UNITS, "k": self.k}
        buf = io.BytesIO()
        np.savez(buf, x=self._x, geometry=self._g, stiffness=self._s)
        tmp = path.with_suffix(path.suffix + ".tmp")
        with zipfile.ZipFile(tmp, "w") as z:
            z.writestr("header.json", json.dumps(header, indent=2))
            z.writestr("data.npz", buf.getvalue())
        tmp.replace(path)  # no half-written file on an interruption
        return path


def load(path: Path | str) -> ObjectRecognizer:
    """A saved recognizer; :class:`RecognitionFileError` when the file is missing, corrupt, of another format
    or version, or has another feature definition."""
    path = Path(path)
    if not path.is_file():
        raise RecognitionFileError(f"no recognizer file at {path} (train one with experiments.blind_grasp)")
    try:
        with zipfile.ZipFile(path) as z:
            header = json.loads(z.read("header.json"))
            with np.load(io.BytesIO(z.read("data.npz"))) as d:
                x, g, s = d["x"], d["geometry"], d["stiffness"]
    except (zipfile.BadZipFile, KeyError, ValueError, OSError) as e:
        raise RecognitionFileError(f"{path} is not a readable recognizer file ({type(e).__name__}: {e})") from None
    if header.get("format") != FORMAT:
        raise RecognitionFileError(f"{path} is a {header.get('format')!r} file, not {FORMAT!r}")
    if header.get("version") != VERSION:
        raise RecognitionFileError(f"{path} has format version {header.get('version')!r}; this code reads "
                                   f"version {VERSION}: retrain")
    if header.get("features") != list(FEATURES):
        raise RecognitionFileError(f"{path} was trained on features {header.get('features')}, this code uses "
                                   f"{list(FEATURES)}: retrain")
    return ObjectRecognizer(k=int(header.get("k", K))).fit(x, g, s)


def _confusion(true: np.ndarray, pred: np.ndarray, labels: Sequence[str]) -> np.ndarray:
    idx = {l: i for i, l in enumerate(labels)}
    m = np.zeros((len(labels), len(labels)), dtype=int)
    for t, p in zip(true, pred):
        m[idx[t], idx[p]] += 1
    return m


def cross_validate(x: np.ndarray, geometry: Sequence[str], stiffness: Sequence[str], folds: int = 5,
                   seed: int = 0) -> Dict[str, object]:
    """Stratified ``folds``-fold cross-validation (paper: 5-fold, Fig. 15): geometry accuracy and confusion
    matrix, and per geometry the stiffness accuracy and confusion matrix of the grasps whose geometry was
    recognised right (the second stage runs on the predicted geometry).

    The folds are stratified by object (geometry and stiffness together), so that every training fold holds
    each object's grasps in proportion: stratified by geometry alone, a fold can hold a single grasp of one
    stiffness, which the k = 3 vote of the second stage always outvotes (measured with 3 grasps per object:
    the 50 mm spheres' stiffness 0.33 by geometry folds, 1.0 by object folds, their k_rel 4.17-4.32 against
    3.57-3.72 N/mm). An object with fewer grasps than folds is spread as far as it goes (scikit-learn's
    warning about it is silenced: the caller chooses the folds)."""
    import warnings
    x = _check_xy(x, geometry, stiffness)
    g, s = np.asarray(geometry, dtype=str), np.asarray(stiffness, dtype=str)
    pred_g = np.empty(len(x), dtype=object)
    pred_s = np.empty(len(x), dtype=object)
    strata = np.char.add(np.char.add(g, "|"), s)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The least populated class", category=UserWarning)
        splits = list(StratifiedKFold(folds, shuffle=True, random_state=seed).split(x, strata))
    for train, test in splits:
        r = ObjectRecognizer().fit(x[train], g[train], s[train])
        pg, ps = r.predict(x[test])
        pred_g[test], pred_s[test] = pg, ps
    geoms = sorted(set(g))
    out: Dict[str, object] = {"geometry_accuracy": float(np.mean(pred_g == g)), "geometry_labels": geoms,
                              "geometry_confusion": _confusion(g, pred_g, geoms).tolist(), "stiffness": {}}
    for geo in geoms:
        m = (g == geo) & (pred_g == g)
        labels = sorted(set(s[g == geo]))
        out["stiffness"][geo] = {"n": int(m.sum()), "labels": labels,
                                 "accuracy": float(np.mean(pred_s[m] == s[m])) if m.any() else None,
                                 "confusion": _confusion(s[m], pred_s[m], labels).tolist()}
    return out
