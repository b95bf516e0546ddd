"""Train a learned policy on one of our envs with stable-baselines3 (issue 11 item 2).

    python -m experiments.train --algo {ppo,sac,recurrent_ppo} --env TendonHand/FingerGrasp-v0
        [--timesteps N] [--seed S | --seeds S1 S2 ...] [--n-envs K] [--backend process|ray] [--workers W]
        [--quick] [--out runs] [--env-kwargs JSON] [--eval-freq N] [--eval-episodes N] [--vec-env subproc|dummy]
    python -m experiments.train --export runs/FingerGrasp-v0/ppo_0 --name ppo-fingergrasp [--which final|best]

Hyperparameters come from ``hyperparams/<algo>.yml`` (RL-Zoo format, keyed by env id; :mod:`experiments._train_config`),
the same files ``python -m rl_zoo3.train --gym-packages envs --conf-file hyperparams/ppo.yml`` reads (RL-Zoo calls
the recurrent PPO ``ppo_lstm``). A run uses ``make_vec_env`` (``SubprocVecEnv`` for more than one env, the
module-prefixed id ``envs:TendonHand/...`` so that spawned workers register our envs), ``VecNormalize`` where the
YAML says ``normalize`` (over ``VecCheckNan``: a non-finite reward or observation stops the run at once, naming
the step), an ``EvalCallback`` on a separate env (deterministic actions; ``is_success`` recorded),
a ``CheckpointCallback``, TensorBoard logs and SB3's progress bar. The seed goes to the model (``seed=``, torch and
the action noise) and to the envs' first reset (worker ``i`` resets with ``seed + i``; the eval env with
``seed + 10000``). Torch runs at one thread per process.

A run lands in ``<out>/<env>/<algo>_<seed>/`` (``<env>`` is the id without its namespace, e.g.
``FingerGrasp-v0``): ``config.json`` (the YAML entry, overrides, seed, budget: timesteps and wall time),
``model.zip``, ``vecnormalize.pkl`` and ``normalization.npz`` (when normalised), ``evaluations.npz``,
``curve.png``, ``best/`` (the best evaluation's model and statistics), ``checkpoints/``, ``monitor/``, ``tb/``.
Several ``--seeds`` fan out on the experiments' backend (:mod:`experiments._backend`: a process pool, or Ray
tasks with ``--backend ray``), one run per seed. ``--export`` copies a run's small files to
``policies/models/<name>/``, where :func:`policies.learned.load` finds them.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from experiments._train_config import ALGOS, TrainConfig, load_config
from experiments._train_export import export_run, plot_curve, save_normalization
from policies.learned import algo_class  # noqa: F401  (experiments.train.algo_class, as before)

EVAL_SEED_OFFSET = 10_000
# envs whose info carries is_success at the episode's end (the Monitor records it; the benches have none)
SUCCESS_KEY = "is_success"
NO_SUCCESS_PREFIX = "TendonHand/FingerBench"


@dataclass(frozen=True)
class TrainSpec:
    """One training run (plain data: it crosses process and Ray boundaries).

    ``timesteps``/``n_envs`` ``None`` take the YAML's; ``env_kwargs`` is a JSON object (merged over the
    YAML's ``env_kwargs``); ``eval_freq`` in total env steps (``None``: a tenth of the run);
    ``checkpoint_freq`` likewise (``None``: a quarter of the run); ``vec_env``: ``subproc`` (one process per
    env, when ``n_envs`` > 1) or ``dummy`` (all envs in this process: one core, whatever ``n_envs``).
    """

    algo: str
    env_id: str
    seed: int = 0
    timesteps: Optional[int] = None
    n_envs: Optional[int] = None
    quick: bool = False
    out: str = "runs"
    conf_file: Optional[str] = None
    env_kwargs: str = "{}"
    eval_freq: Optional[int] = None
    eval_episodes: int = 10
    checkpoint_freq: Optional[int] = None
    progress_bar: bool = True
    vec_env: str = "subproc"

    def key(self) -> str:
        """A file-name-safe unique key (the backend's error messages name it)."""
        return f"{env_name(self.env_id)}_{self.algo}_{self.seed}"

    def run_dir(self) -> Path:
        """``<out>/<env>/<algo>_<seed>``."""
        return Path(self.out) / env_name(self.env_id) / f"{self.algo}_{self.seed}"


def env_name(env_id: str) -> str:
    """The id without module prefix and namespace: ``envs:TendonHand/FingerGrasp-v0`` -> ``FingerGrasp-v0``."""
    return env_id.split(":")[-1].split("/")[-1]


def registered_id(env_id: str) -> str:
    """The id without a module prefix (the YAML key): ``envs:TendonHand/X-v0`` -> ``TendonHand/X-v0``."""
    return env_id.split(":")[-1]


def spawnable_id(env_id: str) -> str:
    """The module-prefixed id that a fresh (spawned) process can make: ``envs:TendonHand/...``."""
    return env_id if ":" in env_id else f"envs:{env_id}"


def _make_envs(cfg: TrainConfig, n_envs: int, seed: int, monitor_dir: Optional[Path], vec_env: str = "subproc") -> Any:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    keywords = () if cfg.env_id.startswith(NO_SUCCESS_PREFIX) else (SUCCESS_KEY,)
    if vec_env not in ("subproc", "dummy"):
        raise ValueError(f"vec_env must be 'subproc' or 'dummy', got {vec_env!r}")
    subproc = n_envs > 1 and vec_env == "subproc"
    vec_cls = SubprocVecEnv if subproc else DummyVecEnv
    # forkserver: the workers start from a clean interpreter (no copy of this process's torch threads)
    vec_kwargs = {"start_method": "forkserver"} if subproc else None
    return make_vec_env(spawnable_id(cfg.env_id), n_envs=n_envs, seed=seed, env_kwargs=cfg.env_kwargs,
                        monitor_dir=str(monitor_dir) if monitor_dir else None, vec_env_cls=vec_cls,
                        vec_env_kwargs=vec_kwargs, monitor_kwargs={"info_keywords": keywords})


def _versions() -> Dict[str, str]:
    import gymnasium
    import sb3_contrib
    import stable_baselines3
    import torch
    return {"stable_baselines3": stable_baselines3.__version__, "sb3_contrib": sb3_contrib.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__}


def _cpu_seconds() -> float:
    """CPU time [s] of this process and its finished children (SubprocVecEnv workers count once closed): on a
    shared machine the budget that wall time hides."""
    import resource
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _eval_summary(run_dir: Path) -> Dict[str, Any]:
    import numpy as np
    path = run_dir / "evaluations.npz"
    if not path.exists():
        return {}
    d = np.load(path)
    mean = d["results"].mean(axis=1)
    out: Dict[str, Any] = {"eval_timesteps": d["timesteps"].tolist(), "eval_mean_return": mean.tolist(),
                           "final_eval_return": float(mean[-1]), "best_eval_return": float(mean.max())}
    if "successes" in d and d["successes"].size:
        s = d["successes"].mean(axis=1)
        out.update(eval_success=s.tolist(), final_eval_success=float(s[-1]))
    return out


def train(spec: TrainSpec) -> Dict[str, Any]:
    """Run one training run (see module docstring) and return its summary (also in ``config.json``)."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecCheckNan, VecNormalize

    torch.set_num_threads(1)  # one core per run: the machine is shared, and these nets are small
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # inherited by the env workers
    env_id = registered_id(spec.env_id)
    cfg = load_config(spec.algo, env_id, Path(spec.conf_file) if spec.conf_file else None, quick=spec.quick,
                      n_envs=spec.n_envs, n_timesteps=spec.timesteps, env_kwargs=json.loads(spec.env_kwargs))
    run_dir = spec.run_dir()
    (run_dir / "monitor").mkdir(parents=True, exist_ok=True)
    # a NaN/inf reward or observation stops the run at its step, naming it (VecNormalize would otherwise carry
    # it into the return statistics and the policy's weights: a BlindGrasp run died that way, issue 11)
    env = VecCheckNan(_make_envs(cfg, cfg.n_envs, spec.seed, run_dir / "monitor", spec.vec_env), raise_exception=True)
    # wrapped the same way (EvalCallback's statistics sync walks both wrapper stacks in step)
    eval_env = VecCheckNan(_make_envs(cfg, 1, spec.seed + EVAL_SEED_OFFSET, None), raise_exception=True)
    if cfg.normalize:
        env = VecNormalize(env, **cfg.normalize_kwargs)
        # the eval env uses the training statistics (EvalCallback syncs them) and reports raw returns
        eval_kwargs = {k: v for k, v in cfg.normalize_kwargs.items() if k not in ("norm_reward", "training")}
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False, **eval_kwargs)

    class SaveStatsOnBest(BaseCallback):
        """Beside the EvalCallback's best model: the normalisation statistics of that moment."""

        def _on_step(self) -> bool:
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                vn.save(str(run_dir / "best" / "vecnormalize.pkl"))
                save_normalization(vn, run_dir / "best" / "normalization.npz")
            return True

    steps = cfg.n_timesteps
    # quick: two evaluations (the benches' episodes are 5000 steps long)
    eval_freq = spec.eval_freq or max(steps // (2 if spec.quick else 10), 1)
    ckpt_freq = spec.checkpoint_freq or max(steps // 4, 1)
    callbacks = CallbackList([
        CheckpointCallback(save_freq=max(ckpt_freq // cfg.n_envs, 1), save_path=str(run_dir / "checkpoints"),
                           name_prefix="model", save_vecnormalize=True),
        EvalCallback(eval_env, n_eval_episodes=spec.eval_episodes, eval_freq=max(eval_freq // cfg.n_envs, 1),
                     log_path=str(run_dir), best_model_save_path=str(run_dir / "best"), deterministic=True,
                     callback_on_new_best=SaveStatsOnBest(), verbose=0),
    ])
    model = algo_class(spec.algo)(env=env, seed=spec.seed, tensorboard_log=str(run_dir / "tb"), device="cpu",
                                  verbose=0, **cfg.model_kwargs)
    t0, cpu0 = time.time(), _cpu_seconds()
    model.learn(total_timesteps=steps, callback=callbacks, progress_bar=spec.progress_bar, tb_log_name=spec.algo)
    wall = time.time() - t0
    model.save(str(run_dir / "model.zip"))
    if cfg.normalize:
        env.save(str(run_dir / "vecnormalize.pkl"))
        save_normalization(env, run_dir / "normalization.npz")
    env.close()
    eval_env.close()
    cpu = _cpu_seconds() - cpu0  # after close: the SubprocVecEnv workers' CPU time counts too (evaluation included)
    config = {
        "algo": spec.algo, "env_id": env_id, "env_kwargs": cfg.env_kwargs, "seed": spec.seed,
        "n_envs": cfg.n_envs, "n_timesteps": steps, "timesteps_done": int(model.num_timesteps),
        "wall_time_s": round(wall, 1), "cpu_time_s": round(cpu, 1),
        "fps": round(model.num_timesteps / max(wall, 1e-9), 1),
        "normalize": cfg.normalize, "normalize_kwargs": cfg.normalize_kwargs, "hyperparams": cfg.raw,
        "quick": spec.quick, "eval_episodes": spec.eval_episodes, "eval_freq": eval_freq,
        "spec": asdict(spec), "versions": _versions(),
    }
    config.update(_eval_summary(run_dir))
    (run_dir / "config.json").write_text(json.dumps(config, indent=2, default=str) + "\n")
    plot_curve(run_dir, f"{spec.algo} on {env_id}, seed {spec.seed}: {steps} steps, {wall / 60:.1f} min")
    return {"run_dir": str(run_dir), **{k: config[k] for k in ("algo", "env_id", "seed", "timesteps_done",
                                                               "wall_time_s", "fps")},
            **{k: config[k] for k in ("final_eval_return", "final_eval_success") if k in config}}


def train_trial(spec: TrainSpec) -> Any:
    """:func:`train` as a backend trial function (``experiments._backend.run_trials``'s result type)."""
    from experiments._blind_trial import TrialResult
    return TrialResult(train(spec), {})


def train_seeds(specs: Sequence[TrainSpec], backend: str = "process", workers: int = 1,
                address: Optional[str] = None) -> List[Dict[str, Any]]:
    """Run several specs (e.g. one per seed) on the experiments' backend; their summaries in spec order."""
    from experiments._backend import run_trials
    results = run_trials(list(specs), backend=backend, workers=workers, address=address, desc="train",
                         fn=train_trial)
    return [r.summary for r in results]


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m experiments.train", description=__doc__.split("\n\n")[0])
    ap.add_argument("--algo", choices=ALGOS)
    ap.add_argument("--env", help="env id, e.g. TendonHand/FingerGrasp-v0")
    ap.add_argument("--timesteps", type=int, default=None, help="total env steps (default: the YAML's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="several seeds, one run each")
    ap.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: the YAML's)")
    ap.add_argument("--backend", choices=("process", "ray"), default="process")
    ap.add_argument("--workers", type=int, default=1, help="runs at once with --seeds")
    ap.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    ap.add_argument("--quick", action="store_true", help="a few thousand steps (what the tests use)")
    ap.add_argument("--out", default="runs")
    ap.add_argument("--conf-file", default=None, help="default: hyperparams/<algo>.yml")
    ap.add_argument("--env-kwargs", default="{}", help="JSON object merged over the YAML's env_kwargs")
    ap.add_argument("--eval-freq", type=int, default=None, help="env steps between evaluations")
    ap.add_argument("--eval-episodes", type=int, default=None, help="episodes per evaluation (default 10, quick 1)")
    ap.add_argument("--checkpoint-freq", type=int, default=None)
    ap.add_argument("--vec-env", choices=("subproc", "dummy"), default="subproc",
                    help="subproc: one process per env (default); dummy: all envs in one process (one core)")
    ap.add_argument("--no-progress-bar", action="store_true")
    ap.add_argument("--export", default=None, help="a run folder to export to policies/models/<--name>")
    ap.add_argument("--name", default=None)
    ap.add_argument("--which", choices=("final", "best"), default="final")
    return ap


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = _parser()
    a = ap.parse_args(argv)
    if a.export:
        if not a.name:
            ap.error("--export needs --name")
        print(export_run(Path(a.export), a.name, a.which))
        return
    if not a.algo or not a.env:
        ap.error("--algo and --env are required (or --export RUN --name NAME)")
    json.loads(a.env_kwargs)  # fail here, not in a worker
    # absolute paths: a Ray worker (or a cluster node) need not share this process's working directory
    conf = str(Path(a.conf_file).resolve()) if a.conf_file else None
    episodes = a.eval_episodes if a.eval_episodes is not None else (1 if a.quick else 10)
    seeds = a.seeds if a.seeds else [a.seed]
    specs = [TrainSpec(algo=a.algo, env_id=a.env, seed=s, timesteps=a.timesteps, n_envs=a.n_envs, quick=a.quick,
                       out=str(Path(a.out).resolve()), conf_file=conf, env_kwargs=a.env_kwargs, eval_freq=a.eval_freq,
                       eval_episodes=episodes, checkpoint_freq=a.checkpoint_freq, vec_env=a.vec_env,
                       progress_bar=not a.no_progress_bar and len(seeds) == 1) for s in seeds]
    if len(specs) == 1 and a.backend == "process":
        summaries = [train(specs[0])]
    else:
        summaries = train_seeds(specs, backend=a.backend, workers=a.workers, address=a.address)
    for s in summaries:
        print(json.dumps(s))


if __name__ == "__main__":
    main()
