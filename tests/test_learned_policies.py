"""The shipped learned policies (issue 11 item 3): each loads by name and runs one episode of its env, sees
observations only, and carries its training budget; policies.learned imports neither envs nor pybullet."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import envs  # noqa: F401  (registers the ids)
from policies import learned

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
EXPECTED = {"ppo-fingergrasp": "TendonHand/FingerGrasp-v0", "ppo-handgrasp": "TendonHand/HandGrasp-v0",
            "ppo-blindgrasp": "TendonHand/BlindGrasp-v0"}
# steps of one test episode: FingerGrasp's whole episode (4 s at 50 Hz is 200 steps); the hand envs run
# at ~50-130 steps/s per core, so their episode is capped (12 s / 45 s would be 600 / 2250 steps)
HAND_CAP = 25


def test_expected_policies_are_shipped():
    names = learned.available()
    for name, env_id in EXPECTED.items():
        assert name in names
        config = json.loads((learned.MODELS_DIR / name / "config.json").read_text())
        assert config["env_id"] == env_id and config["algo"] == name.split("-")[0]
        # the budget is written down: timesteps, wall time, seed
        assert config["timesteps_done"] >= config["n_timesteps"] > 0
        assert config["wall_time_s"] > 0 and isinstance(config["seed"], int)
        for f in ("model.zip", "config.json", "curve.png"):
            assert (learned.MODELS_DIR / name / f).is_file()
    assert "estimator" not in names  # the learned estimator's folder is not a policy


@pytest.mark.parametrize("name", learned.available())
def test_shipped_policy_runs_one_episode(name: str):
    pi = learned.load(name)
    assert pi.name == name and pi.env_id in envs.ENV_IDS
    env = gym.make(pi.env_id, **pi.env_kwargs)
    assert env.observation_space == pi.observation_space and env.action_space == pi.action_space
    cap = None if pi.env_id == "TendonHand/FingerGrasp-v0" else HAND_CAP
    obs, info = env.reset(seed=0)
    pi.reset()
    steps, done = 0, False
    while not done and (cap is None or steps < cap):
        action = pi.predict(obs)
        assert action.dtype == np.float32 and action.shape == env.action_space.shape
        assert np.all(action >= env.action_space.low) and np.all(action <= env.action_space.high)
        obs, reward, term, trunc, info = env.step(action)
        assert np.isfinite(reward)
        steps += 1
        done = term or trunc
    assert "is_success" in info and "fracture" in info
    if cap is None:
        assert done  # FingerGrasp ends: success, fracture or its 4 s limit
    env.close()


def test_learned_imports_no_envs_nor_pybullet():
    code = ("import sys, policies.learned as l; [l.load(n) for n in l.available()]; "
            "bad = [m for m in ('envs', 'pybullet') if m in sys.modules]; assert not bad, bad")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_ppo_fingergrasp_meets_the_baseline_on_compare_conditions():
    """Issue 11 item 6's target on a slice of experiments.compare's conditions (conditions 4-7: every
    stiffness, fragile, seeded placements): the shipped policy succeeds wherever the rule-based baseline does
    (on all of them), without a fracture. The full measurement (96 conditions) is the model's evaluation.json."""
    from experiments._train_eval import episode
    from experiments.compare import finger_conditions
    for cond in finger_conditions(8, 0)[4:]:
        assert cond["fragile"]
        rule = episode("rule", cond)
        ppo = episode("ppo-fingergrasp", cond)
        assert rule["success"] and not rule["fracture"], cond
        assert ppo["success"] and not ppo["fracture"], cond
        # it never overshoots the band (measured over the 96 conditions: peak <= 16.5 N, the baseline's 16.3 N)
        assert ppo["peak_tension"] < 18.0


def test_ppo_fingergrasp_evaluation_is_recorded():
    ev = json.loads((learned.MODELS_DIR / "ppo-fingergrasp" / "evaluation.json").read_text())
    rule, ppo = ev["rule"]["all"], ev["learned"]["all"]
    assert ev["n"] == rule["n"] == ppo["n"] >= 32
    assert ppo["success"] >= rule["success"] and ppo["fracture"] <= rule["fracture"]
