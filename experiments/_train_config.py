"""Hyperparameters of ``experiments.train``: RL-Zoo-format YAML (``hyperparams/<algo>.yml``, keyed by env id)
read the way ``rl_zoo3.train`` reads it, so that both trainers train our ids with the same settings.

The keys and their meaning are RL-Zoo's (``rl_zoo3.exp_manager.ExperimentManager._preprocess_hyperparams``):
``n_envs``, ``n_timesteps``, ``policy``, ``normalize`` (a bool, or a string such as
``"dict(norm_obs=True, norm_reward=False)"`` evaluated as Python), ``policy_kwargs`` (a string evaluated as
Python, ``nn`` and ``th`` in scope), ``env_kwargs`` (a dict passed to ``gym.make``), schedules written
``lin_<initial value>`` (linear from the value to 0 over training) for ``learning_rate``, ``clip_range``,
``clip_range_vf``; every other key is a constructor argument of the algorithm. ``frame_stack`` and the
wrapper/callback keys are refused here (our envs stack their own history: the FingerGrasp ``history``
option); a YAML that uses them still trains under ``rl_zoo3.train``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional

import yaml

HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"
ALGOS = ("ppo", "sac", "recurrent_ppo")
SCHEDULED = ("learning_rate", "clip_range", "clip_range_vf")
# RL-Zoo keys this trainer does not implement (they would be silently ignored otherwise)
UNSUPPORTED = ("frame_stack", "env_wrapper", "vec_env_wrapper", "callback", "monitor_kwargs",
               "replay_buffer_class", "replay_buffer_kwargs")
# --quick: a few thousand steps, with rollouts / warm-up short enough that the run still updates the networks
QUICK_TIMESTEPS = 2048
QUICK_CAPS = {"n_steps": 256, "batch_size": 64, "learning_starts": 100, "buffer_size": 10_000}


class LinearSchedule:
    """``lin_<x>``: ``x * progress_remaining`` (progress_remaining goes 1 -> 0 over training), as RL-Zoo's
    ``SimpleLinearSchedule``; a module-level class so that a saved model unpickles without RL-Zoo."""

    def __init__(self, initial_value: float) -> None:
        self.initial_value = float(initial_value)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial_value

    def __repr__(self) -> str:
        return f"LinearSchedule({self.initial_value})"


@dataclass
class TrainConfig:
    """One env id's hyperparameters, preprocessed.

    Attributes:
        env_id: the Gymnasium id (``TendonHand/...``).
        algo: ``ppo``, ``sac`` or ``recurrent_ppo``.
        n_envs: parallel envs (``SubprocVecEnv`` when > 1).
        n_timesteps: total env steps of training.
        normalize: whether to wrap the envs in ``VecNormalize``; ``normalize_kwargs`` its arguments.
        env_kwargs: keyword arguments of ``gym.make``.
        model_kwargs: the algorithm's constructor arguments (``policy`` included; schedules built).
        raw: the YAML entry as written (what ``config.json`` stores).
    """

    env_id: str
    algo: str
    n_envs: int
    n_timesteps: int
    normalize: bool
    normalize_kwargs: Dict[str, Any]
    env_kwargs: Dict[str, Any]
    model_kwargs: Dict[str, Any]
    raw: Dict[str, Any] = field(default_factory=dict)


def conf_file(algo: str) -> Path:
    """The default YAML of ``algo``: ``hyperparams/<algo>.yml``."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    return HYPERPARAMS_DIR / f"{algo}.yml"


def read_entry(algo: str, env_id: str, path: Optional[Path] = None) -> Dict[str, Any]:
    """The YAML entry of ``env_id`` in ``path`` (default :func:`conf_file`), or its ``default`` entry.

    Raises:
        KeyError: neither ``env_id`` nor ``default`` is in the file (the message lists the ids it has).
    """
    path = Path(path) if path is not None else conf_file(algo)
    table = yaml.safe_load(path.read_text()) or {}
    if env_id in table:
        return copy.deepcopy(table[env_id])
    if "default" in table:
        return copy.deepcopy(table["default"])
    raise KeyError(f"no hyperparameters for {env_id!r} in {path} (it has {sorted(table)})")


def _evaluate(text: str) -> Any:
    """A YAML string that RL-Zoo evaluates as Python (``policy_kwargs``, ``normalize``)."""
    import torch as th
    from torch import nn
    return eval(text, {"nn": nn, "th": th, "dict": dict})  # noqa: S307 (our own config file, as RL-Zoo does)


def preprocess(algo: str, env_id: str, entry: Dict[str, Any], quick: bool = False,
               n_envs: Optional[int] = None, n_timesteps: Optional[int] = None,
               env_kwargs: Optional[Dict[str, Any]] = None) -> TrainConfig:
    """Turn a YAML entry into a :class:`TrainConfig` (RL-Zoo's preprocessing; command-line overrides win).

    Args:
        quick: cap the timesteps at :data:`QUICK_TIMESTEPS` and the rollout/warm-up sizes at
            :data:`QUICK_CAPS` (a test run that still updates the networks).
        n_envs, n_timesteps: override the YAML's.
        env_kwargs: merged over the YAML's ``env_kwargs``.

    Raises:
        ValueError: an RL-Zoo key this trainer does not implement (:data:`UNSUPPORTED`).
    """
    raw = copy.deepcopy(entry)
    hp = copy.deepcopy(entry)
    bad = [k for k in UNSUPPORTED if k in hp]
    if bad:
        raise ValueError(f"{env_id}: keys {bad} are not supported by experiments.train (use the env's own "
                         f"options, e.g. FingerGrasp's history, instead of frame_stack)")
    envs = int(n_envs if n_envs is not None else hp.pop("n_envs", 1))
    hp.pop("n_envs", None)
    steps = int(n_timesteps if n_timesteps is not None else hp.pop("n_timesteps"))
    hp.pop("n_timesteps", None)
    norm = hp.pop("normalize", False)
    norm_kwargs: Dict[str, Any] = {}
    if isinstance(norm, str):
        norm_kwargs, norm = dict(_evaluate(norm)), True
    elif isinstance(norm, dict):
        norm_kwargs, norm = dict(norm), True
    if norm and "gamma" in hp:
        norm_kwargs["gamma"] = hp["gamma"]  # RL-Zoo: the return normaliser discounts as the algorithm does
    kw = dict(hp.pop("env_kwargs", None) or {})
    kw.update(env_kwargs or {})
    if isinstance(hp.get("policy_kwargs"), str):
        hp["policy_kwargs"] = _evaluate(hp["policy_kwargs"])
    if isinstance(hp.get("train_freq"), list):
        hp["train_freq"] = tuple(hp["train_freq"])
    if quick:
        steps = min(steps, QUICK_TIMESTEPS)
        for key, cap in QUICK_CAPS.items():
            if key in hp:
                hp[key] = min(int(hp[key]), cap)
        if "n_steps" in hp and "batch_size" in hp:
            hp["batch_size"] = min(hp["batch_size"], hp["n_steps"] * envs)
    for key in SCHEDULED:
        value = hp.get(key)
        if isinstance(value, str):
            kind, initial = value.split("_")
            if kind != "lin":
                raise ValueError(f"{env_id}: schedule {value!r} for {key}: only lin_<x> is supported")
            hp[key] = LinearSchedule(float(initial))
    return TrainConfig(env_id=env_id, algo=algo, n_envs=envs, n_timesteps=steps, normalize=bool(norm),
                       normalize_kwargs=norm_kwargs, env_kwargs=kw, model_kwargs=hp, raw=raw)


def load_config(algo: str, env_id: str, path: Optional[Path] = None, **overrides: Any) -> TrainConfig:
    """:func:`read_entry` then :func:`preprocess` (``overrides``: its keyword arguments)."""
    return preprocess(algo, env_id, read_entry(algo, env_id, path), **overrides)
