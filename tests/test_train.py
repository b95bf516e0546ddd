"""experiments.train (issue 11 item 2): RL-Zoo-format hyperparameters, a ``--quick`` run end to end, its
reload through policies.learned, the export, RL-Zoo's own trainer on our id with our YAML, several seeds on
the experiments' backend."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from experiments import _train_config as tc
from experiments.train import TrainSpec, env_name, spawnable_id, train_seeds
from experiments._train_export import export_run
from policies import learned

ROOT = Path(__file__).resolve().parents[1]
FINGER = "TendonHand/FingerGrasp-v0"
OUR_IDS = ("TendonHand/FingerGrasp-v0", "TendonHand/HandGrasp-v0", "TendonHand/BlindGrasp-v0",
           "TendonHand/FingerBench-v1", "TendonHand/FingerBenchAdaptive-v1", "TendonHand/FingerBenchDistalOnly-v1")

torch.set_num_threads(1)


def _env() -> dict:
    return dict(os.environ, MPLBACKEND="Agg", OMP_NUM_THREADS="1")


def test_every_id_has_hyperparameters_in_every_yaml():
    import envs
    for algo in tc.ALGOS:
        table = yaml.safe_load(tc.conf_file(algo).read_text())
        for env_id in OUR_IDS:
            assert env_id in envs.ENV_IDS
            entry = table[env_id]
            # RL-Zoo's required keys, and a policy class that matches the observation (Dict -> MultiInput)
            assert {"n_timesteps", "policy"} <= set(entry)
            multi = env_id in ("TendonHand/HandGrasp-v0", "TendonHand/BlindGrasp-v0")
            assert entry["policy"].startswith("MultiInput") == multi
            cfg = tc.preprocess(algo, env_id, entry)
            assert cfg.n_timesteps == int(float(entry["n_timesteps"])) and cfg.n_envs == entry.get("n_envs", 1)


def test_preprocess_reads_rl_zoo_conventions():
    entry = tc.read_entry("ppo", FINGER)
    cfg = tc.preprocess("ppo", FINGER, entry)
    # "lin_3e-4": linear from 3e-4 at the start (progress_remaining 1) to 0 at the end
    assert cfg.model_kwargs["learning_rate"](1.0) == pytest.approx(3e-4)
    assert cfg.model_kwargs["learning_rate"](0.5) == pytest.approx(1.5e-4)
    assert cfg.normalize and cfg.normalize_kwargs == {"norm_obs": True, "norm_reward": True,
                                                       "gamma": entry["gamma"]}
    assert cfg.model_kwargs["policy_kwargs"]["net_arch"] == [64, 64]
    assert "n_envs" not in cfg.model_kwargs and "n_timesteps" not in cfg.model_kwargs
    quick = tc.preprocess("ppo", FINGER, entry, quick=True, n_envs=1, env_kwargs={"finger": "index"})
    assert quick.n_timesteps == tc.QUICK_TIMESTEPS and quick.n_envs == 1
    assert quick.model_kwargs["n_steps"] == tc.QUICK_CAPS["n_steps"] and quick.env_kwargs["finger"] == "index"
    # the recurrent policy replaces FingerGrasp's stacked history by its LSTM state
    assert tc.load_config("recurrent_ppo", FINGER).env_kwargs == {"history": 0}
    with pytest.raises(ValueError, match="frame_stack"):
        tc.preprocess("ppo", FINGER, dict(entry, frame_stack=4))
    with pytest.raises(KeyError, match="no hyperparameters"):
        tc.read_entry("ppo", "TendonHand/Nope-v0")


def test_ids():
    assert env_name("envs:TendonHand/FingerGrasp-v0") == "FingerGrasp-v0"
    assert spawnable_id(FINGER) == "envs:" + FINGER and spawnable_id("envs:" + FINGER) == "envs:" + FINGER


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory) -> Path:
    """``python -m experiments.train --algo ppo --env FingerGrasp --quick`` in a subprocess, as a user runs it."""
    out = tmp_path_factory.mktemp("runs")
    proc = subprocess.run([sys.executable, "-m", "experiments.train", "--algo", "ppo", "--env", FINGER, "--quick",
                           "--n-envs", "1", "--seed", "3", "--out", str(out), "--no-progress-bar"],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out / "FingerGrasp-v0" / "ppo_3"


def test_quick_run_lands_its_files(quick_run: Path):
    for f in ("config.json", "model.zip", "vecnormalize.pkl", "normalization.npz", "evaluations.npz", "curve.png",
              "best/best_model.zip", "best/normalization.npz"):
        assert (quick_run / f).is_file(), f
    assert list((quick_run / "checkpoints").glob("model_*_steps.zip"))
    assert list((quick_run / "tb").rglob("events.out.tfevents.*"))
    config = json.loads((quick_run / "config.json").read_text())
    assert config["algo"] == "ppo" and config["env_id"] == FINGER and config["seed"] == 3
    assert config["timesteps_done"] == tc.QUICK_TIMESTEPS and config["wall_time_s"] > 0
    ev = np.load(quick_run / "evaluations.npz")
    # --quick evaluates twice (every half of the run), one episode each, and records is_success
    assert ev["timesteps"].tolist() == [tc.QUICK_TIMESTEPS // 2, tc.QUICK_TIMESTEPS]
    assert ev["results"].shape == (2, 1) and ev["successes"].shape == (2, 1)


def test_quick_run_reloads_and_acts_as_vecnormalize_does(quick_run: Path):
    """policies.learned sees raw observations and normalises them itself: its actions are SB3's own on the
    VecNormalize-normalised observation, exactly."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    import envs  # noqa: F401  (registers the ids)

    pi = learned.load(quick_run)
    assert pi.algo == "ppo" and pi.env_id == FINGER and not pi.recurrent
    env = gym.make(pi.env_id, **pi.env_kwargs)
    vn = VecNormalize.load(str(quick_run / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make(FINGER)]))
    model = PPO.load(str(quick_run / "model.zip"), device="cpu")
    obs, _ = env.reset(seed=5)
    pi.reset()
    for _ in range(20):
        action = pi.predict(obs)
        expected, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
        assert action.dtype == np.float32 and action.shape == env.action_space.shape
        assert np.array_equal(action, expected)
        assert np.all(np.abs(action) <= 1.0)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    with pytest.raises(ValueError, match="shape"):
        pi.predict(np.zeros(obs.shape[0] + 1, dtype=np.float32))


def test_export_and_load_by_name(quick_run: Path, tmp_path: Path):
    dest = export_run(quick_run, "ppo-test", models_dir=tmp_path)
    assert sorted(p.name for p in dest.iterdir()) == ["config.json", "curve.png", "model.zip", "normalization.npz"]
    assert learned.available(tmp_path) == ["ppo-test"]
    pi = learned.load("ppo-test", models_dir=tmp_path)
    assert pi.name == "ppo-test" and pi.config["exported_from"] == str(quick_run)
    # the exported files are small enough to commit
    assert sum(p.stat().st_size for p in dest.iterdir()) < 2_000_000


def test_clear_errors(quick_run: Path, tmp_path: Path):
    with pytest.raises(ValueError, match="unknown learned policy 'nope'"):
        learned.load("nope", models_dir=tmp_path)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text(json.dumps({"algo": "ppo", "env_id": FINGER}))
    with pytest.raises(learned.ModelDirError, match="model.zip"):
        learned.load("broken", models_dir=tmp_path)
    (broken / "model.zip").write_bytes(b"not a zip")
    with pytest.raises(learned.ModelDirError, match="does not load as a PPO model"):
        learned.load("broken", models_dir=tmp_path)
    assert learned.available(tmp_path) == ["broken"]  # listed (its files are there) but refused on load


def test_rl_zoo_trains_our_id_with_our_yaml(tmp_path: Path):
    """RL-Zoo's trainer, by id, with --gym-packages envs and our YAML: it uses our tuned settings."""
    proc = subprocess.run([sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", FINGER,
                           "--gym-packages", "envs", "--conf-file", "hyperparams/ppo.yml", "-n", "256",
                           "--eval-freq", "-1", "-f", str(tmp_path), "--seed", "0", "--device", "cpu",
                           "--hyperparams", "n_envs:1", "n_steps:128", "batch_size:64"],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / "ppo" / "TendonHand-FingerGrasp-v0_1"
    assert (run / "TendonHand-FingerGrasp-v0.zip").is_file()
    saved = dict(yaml.load((run / "TendonHand-FingerGrasp-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    ours = tc.read_entry("ppo", FINGER)
    for key in ("gamma", "policy_kwargs", "normalize", "gae_lambda", "learning_rate"):
        assert saved[key] == ours[key], key
    assert saved["n_steps"] == 128  # the command line's override


def test_seeds_fan_out_on_the_backend(tmp_path: Path):
    """Two seeds of a tiny SAC run through experiments._backend (in-process, workers=1): one run each, in
    spec order, with different seeds giving different weights."""
    specs = [TrainSpec(algo="sac", env_id=FINGER, seed=s, timesteps=200, n_envs=1, quick=True, out=str(tmp_path),
                       eval_freq=200, eval_episodes=1, progress_bar=False) for s in (0, 1)]
    summaries = train_seeds(specs, backend="process", workers=1)
    assert [s["seed"] for s in summaries] == [0, 1]
    a, b = (learned.load(tmp_path / "FingerGrasp-v0" / f"sac_{s}") for s in (0, 1))
    wa = a.model.policy.actor.mu.weight.detach().numpy()
    wb = b.model.policy.actor.mu.weight.detach().numpy()
    assert not np.array_equal(wa, wb)


def test_recurrent_policy_reloads_with_its_state(tmp_path: Path):
    """RecurrentPPO trains on FingerGrasp without the stacked history (its YAML's env_kwargs) and reloads
    through policies.learned, whose state follows SB3's own predict loop step for step; reset() starts over."""
    import gymnasium as gym
    from sb3_contrib import RecurrentPPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    from experiments.train import train
    import envs  # noqa: F401

    train(TrainSpec(algo="recurrent_ppo", env_id=FINGER, seed=0, timesteps=256, n_envs=1, quick=True,
                    out=str(tmp_path), eval_freq=256, eval_episodes=1, progress_bar=False))
    run = tmp_path / "FingerGrasp-v0" / "recurrent_ppo_0"
    pi = learned.load(run)
    assert pi.recurrent and pi.env_kwargs == {"history": 0}
    env = gym.make(FINGER, **pi.env_kwargs)
    assert env.observation_space.shape == (41,)  # 2 x 20 samples + the previous action, no history
    vn = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make(FINGER, history=0)]))
    model = RecurrentPPO.load(str(run / "model.zip"), device="cpu")
    obs, _ = env.reset(seed=1)
    first = obs
    pi.reset()
    state, start, actions = None, np.array([True]), []
    for _ in range(15):
        a = pi.predict(obs)
        b, state = model.predict(vn.normalize_obs(obs), state=state, episode_start=start, deterministic=True)
        start = np.array([False])
        assert np.array_equal(a, b)
        actions.append(a)
        obs, *_ = env.step(a)
    pi.reset()
    assert np.array_equal(pi.predict(first), actions[0])
    env.close()
