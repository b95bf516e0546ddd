"""Learned policies shipped with the project, loadable by name (issue 11 item 3).

A model folder ``policies/models/<name>/`` holds what ``python -m experiments.train --export`` writes:
``model.zip`` (the SB3 / sb3-contrib model), ``config.json`` (algorithm, env id, env options, hyperparameters,
seed and training budget), ``normalization.npz`` (the ``VecNormalize`` observation statistics, when training
normalised its observations) and ``curve.png`` (the learning curve).

A :class:`LearnedPolicy` sees observations only, like every other policy in :mod:`policies`: it normalises
each observation with the stored statistics as SB3's ``VecNormalize.normalize_obs`` does,
``clip((obs - mean) / sqrt(var + eps), -clip_obs, clip_obs)``, without a VecEnv, and returns the model's
action. A recurrent policy (RecurrentPPO) keeps its LSTM state between calls; :meth:`LearnedPolicy.reset` at
every episode start clears it. This module imports neither ``envs`` nor pybullet.

    from policies import learned
    learned.available()                      # ['ppo-blindgrasp', 'ppo-fingergrasp', 'ppo-handgrasp']
    pi = learned.load("ppo-fingergrasp")
    env = gym.make(pi.env_id, **pi.env_kwargs)
    obs, _ = env.reset(seed=0); pi.reset()
    action = pi.predict(obs)                 # float32, env.action_space's shape

Torch's thread count is the caller's choice (``torch.set_num_threads(1)`` is fastest for these small nets).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

MODELS_DIR = Path(__file__).resolve().parent / "models"
REQUIRED = ("model.zip", "config.json")
BOX_KEY = "obs"  # normalization.npz's key of a Box observation's statistics
# the training-only schedules are not unpickled (they may name the trainer's classes): constants instead
_CUSTOM_OBJECTS = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0,
                   "clip_range_vf": lambda _: 0.0}

Observation = Union[np.ndarray, Dict[str, np.ndarray]]


class ModelDirError(RuntimeError):
    """A model folder that cannot be loaded: a file missing or unreadable (the message names it)."""


ALGOS = ("ppo", "sac", "recurrent_ppo")


def algo_class(algo: str) -> Any:
    """The SB3 / sb3-contrib class of ``algo`` (one of :data:`ALGOS`), imported on first use;
    ``ValueError`` for another name. The trainer (``experiments.train``) uses it too."""
    if algo == "ppo":
        from stable_baselines3 import PPO
        return PPO
    if algo == "sac":
        from stable_baselines3 import SAC
        return SAC
    if algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO
        return RecurrentPPO
    raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")


def available(models_dir: Path = MODELS_DIR) -> List[str]:
    """Names of the shipped policies: the folders of ``models_dir`` holding ``model.zip`` and ``config.json``
    (sorted; the estimator's folder, which has no ``model.zip``, is not a policy)."""
    if not Path(models_dir).is_dir():
        return []
    return sorted(d.name for d in Path(models_dir).iterdir()
                  if d.is_dir() and all((d / f).is_file() for f in REQUIRED))


class LearnedPolicy:
    """A trained SB3 policy acting on raw env observations (see module docstring).

    Attributes:
        name: the model's name (``config.json``'s ``name``, set by the export, else the folder's name).
        algo: ``ppo``, ``sac`` or ``recurrent_ppo``.
        env_id: the Gymnasium id it was trained on (``TendonHand/...``).
        env_kwargs: the env options it was trained with (``gym.make(env_id, **env_kwargs)``).
        config: the whole ``config.json`` (hyperparameters, seed, budget, evaluation).
        observation_space, action_space: the model's spaces.
        recurrent: whether the policy keeps a state between steps.
    """

    def __init__(self, name: str, directory: Path, model: Any, config: Dict[str, Any],
                 normalization: Optional[Dict[str, Any]]) -> None:
        self.name = name
        self.directory = Path(directory)
        self.model = model
        self.config = config
        self.algo: str = config["algo"]
        self.env_id: str = config["env_id"]
        self.env_kwargs: Dict[str, Any] = dict(config.get("env_kwargs") or {})
        self.observation_space = model.observation_space
        self.action_space = model.action_space
        self.recurrent = self.algo == "recurrent_ppo"
        self._norm = normalization
        self._state: Any = None
        self._episode_start = True

    def __repr__(self) -> str:
        return f"LearnedPolicy({self.name!r}, algo={self.algo!r}, env_id={self.env_id!r})"

    def reset(self) -> None:
        """Start a new episode: clear the recurrent state (a no-op for feed-forward policies)."""
        self._state = None
        self._episode_start = True

    def normalize(self, obs: Observation) -> Observation:
        """The model's input for an env observation: shape checked against the model's space, normalised
        with the stored statistics (float64, as VecNormalize gives it; float32 unchanged without them)."""
        from gymnasium import spaces
        space = self.observation_space
        if isinstance(space, spaces.Dict):
            if not isinstance(obs, dict) or set(obs) != set(space.spaces):
                raise ValueError(f"{self.name} expects a dict observation with keys {sorted(space.spaces)}")
            out = {k: self._check(k, obs[k], space.spaces[k].shape) for k in space.spaces}
            return {k: self._scale(k, v) for k, v in out.items()}
        return self._scale(BOX_KEY, self._check(BOX_KEY, obs, space.shape))

    def _check(self, key: str, value: Any, shape: tuple) -> np.ndarray:
        a = np.asarray(value, dtype=np.float32)
        if a.shape != tuple(shape):
            raise ValueError(f"{self.name}: observation {key!r} has shape {a.shape}, the model expects {shape} "
                             f"(trained on {self.env_id} with {self.env_kwargs})")
        return a

    def _scale(self, key: str, a: np.ndarray) -> np.ndarray:
        n = self._norm
        if n is None or key not in n["mean"]:
            return a
        # in float64 as VecNormalize computes it (the statistics are float64), so the actions are identical
        z = (a - n["mean"][key]) / np.sqrt(n["var"][key] + n["epsilon"])
        return np.clip(z, -n["clip_obs"], n["clip_obs"])

    def predict(self, obs: Observation, deterministic: bool = True) -> np.ndarray:
        """The action for one env observation: float32, the shape of ``action_space``, within its bounds
        (SB3 clips a Gaussian policy's action to the Box). A recurrent policy advances its state."""
        x = self.normalize(obs)
        if self.recurrent:
            action, self._state = self.model.predict(x, state=self._state,
                                                     episode_start=np.array([self._episode_start]),
                                                     deterministic=deterministic)
            self._episode_start = False
        else:
            action, _ = self.model.predict(x, deterministic=deterministic)
        return np.asarray(action, dtype=np.float32).reshape(self.action_space.shape)


def _read_normalization(path: Path) -> Optional[Dict[str, Any]]:
    if not path.exists():
        return None
    try:
        with np.load(path) as d:
            if "norm_obs" in d and not bool(d["norm_obs"]):
                return None
            mean = {k.split("/", 1)[1]: np.asarray(d[k], dtype=np.float64) for k in d.files if k.startswith("mean/")}
            var = {k.split("/", 1)[1]: np.asarray(d[k], dtype=np.float64) for k in d.files if k.startswith("var/")}
            if set(mean) != set(var) or not mean:
                raise ModelDirError(f"{path}: mean/ and var/ statistics do not match ({sorted(mean)} vs {sorted(var)})")
            return {"mean": mean, "var": var, "epsilon": float(d["epsilon"]), "clip_obs": float(d["clip_obs"])}
    except (OSError, KeyError, ValueError) as err:
        raise ModelDirError(f"{path} is not a readable normalization file: {err}") from err


def load(name: Union[str, Path], models_dir: Path = MODELS_DIR) -> LearnedPolicy:
    """Load a policy by name (one of :func:`available`) or from a folder path (e.g. a run of
    ``experiments.train``).

    Raises:
        ValueError: ``name`` is neither a shipped policy nor a folder (the message lists :func:`available`).
        ModelDirError: the folder lacks ``model.zip`` or ``config.json``, or one of its files is unreadable.
    """
    path = Path(name)
    directory = Path(models_dir) / str(name)
    if not directory.is_dir():
        if path.is_dir():
            directory = path
        else:
            raise ValueError(f"unknown learned policy {str(name)!r}: available are {available(models_dir)} "
                             f"(or pass a model folder's path)")
    missing = [f for f in REQUIRED if not (directory / f).is_file()]
    if missing:
        raise ModelDirError(f"{directory} is not a model folder: {missing} missing "
                            f"(export a run with python -m experiments.train --export RUN --name NAME)")
    try:
        config = json.loads((directory / "config.json").read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ModelDirError(f"{directory / 'config.json'} is not readable JSON: {err}") from err
    for key in ("algo", "env_id"):
        if key not in config:
            raise ModelDirError(f"{directory / 'config.json'} has no {key!r}")
    try:
        cls = algo_class(config["algo"])
    except ValueError:
        raise ModelDirError(f"config.json names algo {config['algo']!r}; known: {', '.join(ALGOS)}") from None
    try:
        model = cls.load(str(directory / "model.zip"), device="cpu", custom_objects=_CUSTOM_OBJECTS)
    except Exception as err:  # a truncated zip, a wrong algorithm, an incompatible version: say which file
        raise ModelDirError(f"{directory / 'model.zip'} does not load as a {cls.__name__} model: "
                            f"{type(err).__name__}: {err}") from err
    normalization = _read_normalization(directory / "normalization.npz")
    return LearnedPolicy(str(config.get("name") or directory.name), directory, model, config, normalization)
