"""A learned tension-profile estimator: joint angles and stiffness class from one channel's profile.

The paper's rule-based estimator (Section III-C) reads the joint angles at the distal contact from the
free-flexion reference and eqs. (10)-(11) (:class:`policies.state_machine.FingerStateMachine`), and the
object's rigidity from the global/local loading slope. Its future work is "learning-based methods to process
the tension profile": this module is one, sized for the device.

**Input** (sensor readings only, what the Teensy has): the channel's ADC codes through the unit's own
calibration, eq. (3) ``T = slope * code + intercept`` [N], and its encoder counts times metres per count
[m], from the start of the grasp to the end of loading; and which channel it is (the firmware knows).

**Profile** (:func:`resample_profile`): the excursion at which the (smoothed, running-maximum) tension first
reaches each level of a fixed tension grid :data:`TENSION_LEVELS` (1.5 to 40 N, geometric), i.e. the
tension-excursion profile x(T) resampled on a fixed grid.

**Features** (:func:`profile_features`, :data:`N_FEATURES` = 44): the excursion at the first level [mm], the
excursion offsets between successive levels [mm] (the profile's compliance, where the contacts and the
object's stiffness show), the fraction of the grid reached (a loading halted early, as the soft halt does,
leaves the last levels at the final excursion); the rule-based estimator's own output on the same stream
(q1, q2 [deg] of eqs. (10)-(11), whether it has them, its grasp type: a function of the readings, which the
device computes anyway); the channel's one-hot code.

**Model**: a learned correction to eqs. (10)-(11). Standardised features -> one tanh hidden layer -> the
residual (q1, q2) [deg], added to the rule-based (q1, q2) (0 where it has none); the same quantities as
``Estimates.q1``/``q2``: MCP and PIP absolute angles at the distal contact (the thumb: its IP in q1, its
constant initial angle in q2). A multinomial logistic classifier on the same features -> stiffness class
(:data:`CLASSES`). Why a residual: fitted to the angles directly, the network matched the residual one on
held-out units but extrapolated badly to a held-out placement or stiffness (experiments.learned_estimator's
docstring has the figures); anchored on the physics, it falls back toward eqs. (10)-(11) where it knows
least; and it makes no correction for a rule-based grasp type (adaptive, distal-only, none) absent from its
training data (``grasp_gate``). Inference is numpy float32 only (no pybullet, no scikit-learn, no pickle): the weights are an
``.npz`` of float32 arrays and a ``model.json`` of names and sizes, so that a firmware port is a few
matrix-vector products (:meth:`ProfileEstimator.cost`).

**When**: the profile runs to the end of loading (the target or the soft halt), so the learned angles are
available then, not at the distal contact as eqs. (10)-(11)'s are; they still estimate the angles at the
first tick of distal contact (Table III's "actual").

**Firmware port** (the shipped model, F = 44, H = 24): 1489 float32 weights = 5956 B of flash; one estimate
per channel per grasp: 1372 multiply-adds, 24 tanh, 4 exp (a few us on the Teensy 4.1's 600 MHz Cortex-M7
FPU; one channel per tick keeps it near the 5,000-instruction-per-tick goal of ``experiments.firmware_cost``).
RAM: per channel the 32-level x(T) profile and the 8-sample smoothing ring while loading (as encoder counts
and ADC codes, uint16: 80 B; as float32: 160 B), x 5 channels 400-800 B, plus 296 B of shared scratch
(features, hidden layer, outputs). The Cortex-M7 build stands at 8140 B of its 8192 B RAM goal
(docs/design_notes.md), so the port would exceed that goal by ~0.6-0.9 KB (not the Teensy's 1 MB of RAM).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

F32 = np.float32
CHANNELS: Tuple[str, ...] = ("index", "middle", "ring", "little", "thumb")
CLASSES: Tuple[str, ...] = ("rigid", "soft12", "soft6", "soft3")
# N: from just above the stops' break-away (the finger leaves its stop at ~1.9 N) to the paper's 40 N target;
# geometric so that the low tensions of free flexion and contact get as many levels as the loading
TENSION_LEVELS = np.geomspace(1.5, 40.0, 32).astype(F32)
SMOOTH = 8  # samples of the causal moving mean before the running maximum (ADC noise ~ 1 code)
N_PROFILE = TENSION_LEVELS.size + 1  # x(T_0), 31 offsets, fraction reached
RB_COLS = (N_PROFILE, N_PROFILE + 1)  # where the rule-based (q1, q2) [deg] sit in the features
N_RULE_BASED = 6  # q1, q2 [deg], has-estimate flag, grasp one-hot (none, adaptive, distal-only)
GRASP_COLS = slice(N_PROFILE + 3, N_PROFILE + 6)  # the rule-based grasp type's one-hot
N_FEATURES = N_PROFILE + N_RULE_BASED + len(CHANNELS)
DEFAULT_DIR = Path(__file__).resolve().parent / "models" / "estimator"


def calibrated(codes: np.ndarray, counts: np.ndarray, slope: float, intercept: float,
               metres_per_count: float) -> Tuple[np.ndarray, np.ndarray]:
    """Tension [N] and excursion [m] (float32, shape (n,)) from raw codes and counts, as the device computes
    them: eq. (3) with the unit's calibration, counts times the encoder's metres per count."""
    t = F32(slope) * np.asarray(codes, dtype=F32) + F32(intercept)
    x = np.asarray(counts, dtype=F32) * F32(metres_per_count)
    return t.astype(F32), x.astype(F32)


def resample_profile(tension: np.ndarray, excursion: np.ndarray,
                     levels: np.ndarray = TENSION_LEVELS) -> Tuple[np.ndarray, float]:
    """The excursion [m] at which the tension first reaches each level [N] (float32, shape (len(levels),)),
    and the fraction of the levels reached.

    The tension is smoothed by a causal moving mean of :data:`SMOOTH` samples (ADC noise) and made monotone
    by its running maximum, so each level has one first crossing, interpolated linearly between the two
    samples around it. Levels never reached take the last excursion (the loading stopped there).
    """
    t = np.asarray(tension, dtype=F32)
    x = np.asarray(excursion, dtype=F32)
    if t.shape != x.shape or t.ndim != 1 or t.size == 0:
        raise ValueError(f"tension and excursion must be 1-D arrays of one length, got {t.shape} and {x.shape}")
    c = np.cumsum(t, dtype=F32)
    sm = c.copy()
    sm[SMOOTH:] = c[SMOOTH:] - c[:-SMOOTH]
    sm /= np.minimum(np.arange(1, t.size + 1, dtype=F32), F32(SMOOTH))
    env = np.maximum.accumulate(sm)
    out = np.empty(len(levels), dtype=F32)
    reached = 0
    for k, lv in enumerate(np.asarray(levels, dtype=F32)):
        i = int(np.searchsorted(env, lv, side="left"))  # first sample with env >= level
        if i >= env.size:
            out[k] = x[-1]
            continue
        reached += 1
        if i == 0 or env[i] == env[i - 1]:
            out[k] = x[i]
        else:
            w = (lv - env[i - 1]) / (env[i] - env[i - 1])
            out[k] = x[i - 1] + w * (x[i] - x[i - 1])
    return out, reached / len(levels)


@dataclass(frozen=True)
class RuleBased:
    """The rule-based estimator's output on the stream (``policies.state_machine.Estimates``' q1, q2 [rad],
    NaN when unknown, and ``grasp``: 0 unknown, 1 adaptive, 2 distal-only)."""

    q1: float
    q2: float
    grasp: int

    @classmethod
    def of(cls, est) -> "RuleBased":
        """From an ``Estimates`` (or anything with ``q1``, ``q2``, ``grasp``)."""
        return cls(float(est.q1), float(est.q2), int(est.grasp))


def profile_features(tension: np.ndarray, excursion: np.ndarray, channel: str, rule_based: RuleBased) -> np.ndarray:
    """Feature vector (float32, shape (:data:`N_FEATURES`,)) of one channel's calibrated readings.

    ``tension`` [N] and ``excursion`` [m]: shape (n,) per 1 ms tick; ``channel``: one of :data:`CHANNELS`;
    ``rule_based``: the state machine's estimate on that stream. [x(T_0) mm, x(T_k) - x(T_{k-1}) mm for
    k = 1..31, fraction of the grid reached, rule-based q1, q2 deg (0 if none), has-estimate, grasp one-hot
    (3), channel one-hot (5)].
    """
    if channel not in CHANNELS:
        raise ValueError(f"channel must be one of {CHANNELS}, got {channel!r}")
    xs, frac = resample_profile(tension, excursion)
    mm = xs * F32(1000.0)
    q = np.degrees(np.array([rule_based.q1, rule_based.q2], dtype=np.float64))
    has = bool(np.isfinite(q).all())
    rb = np.zeros(N_RULE_BASED, dtype=F32)
    if has:
        rb[0:2] = q
    rb[2] = float(has)
    rb[3 + min(max(int(rule_based.grasp), 0), 2)] = 1.0
    onehot = np.zeros(len(CHANNELS), dtype=F32)
    onehot[CHANNELS.index(channel)] = 1.0
    return np.concatenate([mm[:1], np.diff(mm), np.array([frac], dtype=F32), rb, onehot]).astype(F32)


def replay_rule_based(codes: np.ndarray, counts: np.ndarray, slope: float, intercept: float,
                      metres_per_count: float, channel: str, tables=None) -> RuleBased:
    """The rule-based estimate of a recorded stream: a fresh :class:`~policies.state_machine.FingerStateMachine`
    (Table III's loading thresholds: to 40 N, no soft halt) run over it tick by tick, as the device ran it.
    ``tables``: the channel's :class:`~policies.reference_tables.FingerTables` (default: built for it)."""
    from .reference_tables import build_tables
    from .state_machine import Command, FingerStateMachine, State, Thresholds

    if tables is None:
        tables = build_tables("thumb_ip" if channel == "thumb" else channel)
    sm = FingerStateMachine(tables, slope, intercept, metres_per_count,
                            Thresholds(halt_on_soft=False, target_tension=40.0))
    codes, counts = np.asarray(codes), np.asarray(counts)
    sm.step(int(codes[0]), int(counts[0]), 0, Command.START)
    for tick in range(1, codes.size):
        if sm.step(int(codes[tick]), int(counts[tick]), tick).state in (State.HOLD, State.HALTED_SOFT,
                                                                         State.HALTED_UNSTABLE, State.FAULT):
            break
    return RuleBased.of(sm.est)


def features_from_readings(codes: np.ndarray, counts: np.ndarray, slope: float, intercept: float,
                           metres_per_count: float, channel: str, rule_based: Optional[RuleBased] = None,
                           tables=None) -> np.ndarray:
    """:func:`profile_features` straight from raw ADC codes and encoder counts (shape (n,) each); without
    ``rule_based`` the state machine is replayed over the stream (:func:`replay_rule_based`)."""
    if rule_based is None:
        rule_based = replay_rule_based(codes, counts, slope, intercept, metres_per_count, channel, tables)
    t, x = calibrated(codes, counts, slope, intercept, metres_per_count)
    return profile_features(t, x, channel, rule_based)


@dataclass
class LearnedEstimate:
    """One estimate: angles absolute [rad] (as ``policies.state_machine.Estimates``), the stiffness class and
    its probabilities (shape (len(CLASSES),))."""

    q1: float
    q2: float
    stiffness: str
    probabilities: np.ndarray

    @property
    def rigid(self) -> int:
        """1 rigid, 0 soft (the rule-based ``Estimates.rigid`` convention)."""
        return int(self.stiffness == "rigid")


class ProfileEstimator:
    """Standardise -> tanh layer -> (q1, q2) [deg]; standardise -> softmax -> stiffness class. float32.

    Arrays (shapes with F = :data:`N_FEATURES`, H hidden units, C = len(CLASSES)): ``mean``, ``scale`` (F,);
    ``w1`` (F, H), ``b1`` (H,), ``w2`` (H, 2), ``b2`` (2,) (the angle head, degrees); ``wc`` (F, C),
    ``bc`` (C,) (the class head, on the standardised features); ``grasp_gate`` (3,): 1 for the rule-based grasp
    types (none, adaptive, distal-only) seen in training, else 0 (no correction where there was no data).
    """

    ARRAYS = ("mean", "scale", "zmin", "zmax", "w1", "b1", "w2", "b2", "wc", "bc", "grasp_gate")
    # the angle head predicts the residual to the rule-based (q1, q2) in the features (RB_COLS)

    def __init__(self, mean, scale, zmin, zmax, w1, b1, w2, b2, wc, bc, grasp_gate=(1.0, 1.0, 1.0),
                 meta: Optional[Dict] = None) -> None:
        self.mean, self.scale = np.asarray(mean, F32), np.asarray(scale, F32)
        self.zmin, self.zmax = np.asarray(zmin, F32), np.asarray(zmax, F32)
        self.w1, self.b1 = np.asarray(w1, F32), np.asarray(b1, F32)
        self.w2, self.b2 = np.asarray(w2, F32), np.asarray(b2, F32)
        self.wc, self.bc = np.asarray(wc, F32), np.asarray(bc, F32)
        self.grasp_gate = np.asarray(grasp_gate, F32).reshape(3)
        self.meta = dict(meta or {})
        f, h = self.w1.shape
        if (self.mean.shape, self.scale.shape, self.zmin.shape, self.zmax.shape, self.b1.shape, self.w2.shape, self.b2.shape, self.wc.shape,
                self.bc.shape) != ((f,), (f,), (f,), (f,), (h,), (h, 2), (2,), (f, len(CLASSES)), (len(CLASSES),)):
            raise ValueError("inconsistent estimator array shapes")
        if f != N_FEATURES:
            raise ValueError(f"the model takes {f} features, this module makes {N_FEATURES}")

    # ------------------------------------------------------------------ inference (float32 only)
    def _standardise(self, feats: np.ndarray) -> np.ndarray:
        # clipped to the training range: a profile unlike any seen (a placement or an object outside the data)
        # saturates there instead of driving the tanh layer where it was never fitted
        return np.clip((np.asarray(feats, dtype=F32) - self.mean) / self.scale, self.zmin, self.zmax)

    def predict_angles_deg(self, feats: np.ndarray) -> np.ndarray:
        """(q1, q2) [deg], float32, shape (..., 2), from features of shape (..., F): the rule-based angles in
        the features (0 where it has none) plus the network's residual."""
        f = np.asarray(feats, dtype=F32)
        z = self._standardise(f)
        # no correction for a grasp type (the rule-based's own verdict) the model never saw in training
        gate = f[..., GRASP_COLS] @ self.grasp_gate
        res = np.tanh(z @ self.w1 + self.b1) @ self.w2 + self.b2
        return (f[..., list(RB_COLS)] + gate[..., None] * res).astype(F32)

    @staticmethod
    def base_deg(feats: np.ndarray) -> np.ndarray:
        """The rule-based (q1, q2) [deg] the residual is added to (shape (..., 2))."""
        return np.asarray(feats, dtype=F32)[..., list(RB_COLS)]

    def predict_proba(self, feats: np.ndarray) -> np.ndarray:
        """Stiffness-class probabilities, float32, shape (..., C)."""
        s = self._standardise(feats) @ self.wc + self.bc
        s = s - s.max(axis=-1, keepdims=True)
        e = np.exp(s)
        return (e / e.sum(axis=-1, keepdims=True)).astype(F32)

    def estimate(self, feats: np.ndarray) -> LearnedEstimate:
        """One channel's estimate from its feature vector (shape (F,))."""
        q = self.predict_angles_deg(feats)
        p = self.predict_proba(feats)
        return LearnedEstimate(float(np.radians(q[0])), float(np.radians(q[1])), CLASSES[int(np.argmax(p))], p)

    def estimate_readings(self, codes: np.ndarray, counts: np.ndarray, slope: float, intercept: float,
                          metres_per_count: float, channel: str, rule_based: Optional[RuleBased] = None,
                          tables=None) -> LearnedEstimate:
        """One channel's estimate from its raw stream (ADC codes, encoder counts, shape (n,)) and calibration
        (and the state machine's estimate on it, replayed when not given)."""
        return self.estimate(features_from_readings(codes, counts, slope, intercept, metres_per_count, channel,
                                                    rule_based, tables))

    # ------------------------------------------------------------------ what a firmware port costs
    def cost(self) -> Dict[str, int]:
        """Weights, flash and RAM bytes (float32) and multiply-adds of one estimate (features excluded: the
        resampling is one pass over the stream with a 32-level pointer, done while loading)."""
        f, h = self.w1.shape
        c = self.wc.shape[1]
        weights = sum(getattr(self, a).size for a in self.ARRAYS)
        macs = f * h + h * 2 + f * c + 2 * f + 4  # two layers, the class head, the standardisation, the gated residual
        return {"weights": int(weights), "flash_bytes": int(4 * weights),
                "ram_bytes": int(4 * (f + h + 2 + c)), "multiply_adds": int(macs), "tanh": int(h),
                "exp": int(c)}

    # ------------------------------------------------------------------ storage (npz + JSON, no pickle)
    def save(self, directory: Path) -> None:
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        np.savez(d / "weights.npz", **{a: getattr(self, a) for a in self.ARRAYS})
        meta = dict(self.meta, channels=list(CHANNELS), classes=list(CLASSES), n_features=N_FEATURES,
                    hidden=int(self.w1.shape[1]), tension_levels=[float(v) for v in TENSION_LEVELS],
                    smooth=SMOOTH, cost=self.cost())
        (d / "model.json").write_text(json.dumps(meta, indent=2) + "\n")


def load(path: Optional[Path] = None) -> ProfileEstimator:
    """The estimator stored in ``path`` (default: the shipped ``policies/models/estimator/``)."""
    d = Path(path) if path is not None else DEFAULT_DIR
    meta = json.loads((d / "model.json").read_text())
    if tuple(meta["channels"]) != CHANNELS or tuple(meta["classes"]) != CLASSES:
        raise ValueError(f"{d}: channels/classes differ from this module's")
    if not np.allclose(meta["tension_levels"], TENSION_LEVELS) or meta["smooth"] != SMOOTH:
        raise ValueError(f"{d}: the model was trained on another profile grid")
    with np.load(d / "weights.npz", allow_pickle=False) as z:
        arrays = {a: z[a] for a in ProfileEstimator.ARRAYS}
    return ProfileEstimator(**arrays, meta=meta)


def from_sklearn(scaler, z_range, regressor, classifier, y_mean: Sequence[float] = (0.0, 0.0),
                 y_scale: Sequence[float] = (1.0, 1.0), grasp_gate: Sequence[float] = (1.0, 1.0, 1.0),
                 meta: Optional[Dict] = None) -> ProfileEstimator:
    """Convert fitted scikit-learn parts to the float32 estimator (imports nothing from sklearn).

    ``scaler``: a ``StandardScaler`` of the features; ``z_range``: (zmin, zmax) of the standardised training
    features; ``regressor``: an ``MLPRegressor`` with one tanh hidden
    layer fitted on standardised angles ``(q_deg - y_mean) / y_scale`` (folded back into the output layer
    here); ``classifier``: a multinomial ``LogisticRegression`` on the standardised features whose
    ``classes_`` are indices into :data:`CLASSES`; ``grasp_gate``: the grasp types seen in training. A class the classifier never saw (a held-out stiffness) gets
    zero weights and a -30 bias: it is never predicted, as it could not be.
    """
    (w1, w2), (b1, b2) = regressor.coefs_, regressor.intercepts_
    ym, ys = np.asarray(y_mean, dtype=float), np.asarray(y_scale, dtype=float)
    w2, b2 = w2 * ys, b2 * ys + ym
    wc = np.zeros((w1.shape[0], len(CLASSES)))
    bc = np.full(len(CLASSES), -30.0)
    seen = [int(c) for c in classifier.classes_]
    coef, icpt = classifier.coef_, classifier.intercept_
    if len(seen) == 2:  # sklearn's binary case: one row for the second class
        coef, icpt = np.vstack([-coef / 2.0, coef / 2.0]), np.array([-icpt[0] / 2.0, icpt[0] / 2.0])
    for row, c in enumerate(seen):
        wc[:, c], bc[c] = coef[row], icpt[row]
    scale = np.where(scaler.scale_ > 0, scaler.scale_, 1.0)
    return ProfileEstimator(scaler.mean_, scale, z_range[0], z_range[1], w1, b1, w2, b2, wc, bc, grasp_gate, meta)
