"""Strict, documented inputs; copies, specs, rendering and spawned workers of every registered env (issue 12
items 1 and 2; the rules are :mod:`envs.options` and :mod:`envs.bullet_sim`).

Each env is built once per module (a HandGrasp reset is ~0.1 s) and reset where a test steps it.
"""

from __future__ import annotations

import copy
import dataclasses
import gc
import json
import pickle

import gymnasium as gym
import numpy as np
import pytest

import envs
from envs.bullet_sim import COPY_MESSAGE
from envs.options import check_hand
from hand_urdf.params import DEFAULT_HAND

FINGER_IDS = [i for i in envs.ENV_IDS if "FingerBench" in i]
# (id, control rate [Hz] of its default step): a FingerBench step is one 1 ms tick
CONTROL_HZ = {**{i: 1000 for i in FINGER_IDS}, "TendonHand/HandGrasp-v0": 50, "TendonHand/BlindGrasp-v0": 50,
              "TendonHand/FingerGrasp-v0": 50}


def _make(env_id: str, **kwargs) -> gym.Env:
    return gym.make(env_id, disable_env_checker=True, **kwargs)


@pytest.fixture(scope="module", params=envs.ENV_IDS)
def env(request):
    e = _make(request.param)
    e.reset(seed=0)
    yield e
    e.close()


def test_every_registered_id_is_covered():
    assert set(CONTROL_HZ) == set(envs.ENV_IDS)


# ---------------------------------------------------------------------------------------------- actions
def _bad_actions(n: int):
    return [
        (np.zeros(n + 1), rf"shape \({n},\)"),  # (2,) for a Box(1,): never silently the first element
        (np.zeros((1, n)), rf"shape \({n},\)"),
        (0.5, rf"shape \({n},\)"),  # a scalar is not shape (n,)
        (None, "None"),
        (np.array([]), rf"shape \({n},\)"),
        (np.array(["0.5"] * n), "real numbers"),  # strings: not converted, refused
        (np.array([object()] * n, dtype=object), "real numbers"),
        (np.ones(n, dtype=bool), "real numbers"),
        (np.r_[np.zeros(n - 1), np.nan], f"element {n - 1}"),
        (np.r_[np.inf, np.zeros(n - 1)], "element 0"),
    ]


def test_bad_actions_raise_value_error_naming_the_problem(env):
    n = env.action_space.shape[0]
    for action, pattern in _bad_actions(n):
        with pytest.raises(ValueError, match=pattern):
            env.step(action)
    env.step(np.zeros(n, dtype=np.float32))  # the env is untouched by the refused actions


def test_out_of_range_actions_are_clipped_in_every_env(env):
    """One rule: values outside [-1, 1] act as the bound (same trajectory, bit for bit)."""
    n = env.action_space.shape[0]
    out = []
    for scale in (1.0, 7.5):
        env.reset(seed=3)
        a = scale * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
        out.append([env.step(a)[0] for _ in range(3)])
    for o1, o2 in zip(*out):
        for k in (o1 if isinstance(o1, dict) else {"": o1}):
            x1, x2 = (o1[k], o2[k]) if k else (o1, o2)
            np.testing.assert_array_equal(x1, x2)


# ---------------------------------------------------------------------------------------------- options
BAD_OPTIONS = [
    (dict(sensor_noise="False"), TypeError, r"sensor_noise must be a bool, one of \[True, False\]"),
    (dict(sensor_noise=-1), TypeError, r"sensor_noise must be a bool, one of \[True, False\]"),
    (dict(randomise="False"), TypeError, r"randomise must be a bool, one of \[True, False\]"),
    (dict(randomise=1), TypeError, r"randomise must be a bool, one of \[True, False\]"),
    (dict(routing_friction=-0.1), ValueError, r"routing_friction .*\[0, 1\)"),
    (dict(routing_friction=1.0), ValueError, r"routing_friction .*\[0, 1\)"),
    (dict(routing_friction="0.1"), TypeError, r"routing_friction .*\[0, 1\)"),
    (dict(routing_friction=float("nan")), ValueError, r"routing_friction .*\[0, 1\)"),
    (dict(observation="cal"), ValueError, r"observation must be one of \['calibrated', 'raw'\]"),
    (dict(render_mode="video"), ValueError, r"render_mode must be one of \['rgb_array', 'human'\]"),
    (dict(hand=3), TypeError, "hand must be a HandParams"),
    (dict(hand={"not_a_field": 1}), ValueError, "not_a_field"),
]


@pytest.mark.filterwarnings("ignore:.*render_mode='video'")  # gymnasium's own warning before ours raises
@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_bad_options_refused_at_construction(env_id):
    for kwargs, exc, pattern in BAD_OPTIONS:
        with pytest.raises(exc, match=pattern):
            _make(env_id, **kwargs)


def test_unknown_reset_options_are_an_error(env):
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['seed_offset'\]"):
        env.reset(seed=0, options={"seed_offset": 1})
    env.reset(seed=0, options={})  # an empty dict is no option


# ---------------------------------------------------------------------------------------------- copies
def _pickle_round_trip(obj):
    return pickle.loads(pickle.dumps(obj))


def test_copy_deepcopy_and_pickle_refused_and_the_original_steps_on(env):
    n = env.action_space.shape[0]
    # (copy.copy of a gymnasium wrapper copies the wrapper only, sharing the one env: not a second world)
    for target, dups in ((env, (copy.deepcopy, _pickle_round_trip)),
                         (env.unwrapped, (copy.deepcopy, copy.copy, _pickle_round_trip))):
        for dup in dups:
            with pytest.raises(TypeError, match="make a second, independent env"):
                dup(target)
    gc.collect()
    client = env.unwrapped.sim.client
    assert client.getConnectionInfo()["isConnected"] == 1
    env.step(np.zeros(n, dtype=np.float32))  # the original still steps its own world


def test_copy_message_names_the_way_to_a_second_env():
    assert "gym.make(env.spec.id, **env.spec.kwargs)" in COPY_MESSAGE and "envs:TendonHand/" in COPY_MESSAGE


def test_a_second_env_from_the_spec_has_its_own_client(env):
    other = gym.make(env.spec.id, **env.spec.kwargs)
    other.reset(seed=0)
    assert other.unwrapped.sim.client._client != env.unwrapped.sim.client._client
    other.close()
    del other
    gc.collect()
    env.step(np.zeros(env.action_space.shape[0], dtype=np.float32))


# ---------------------------------------------------------------------------------------------- specs
def test_hand_dict_form_round_trips():
    plain = json.loads(json.dumps(dataclasses.asdict(DEFAULT_HAND)))
    assert check_hand(plain) == DEFAULT_HAND
    changed = dataclasses.replace(DEFAULT_HAND, sea=dataclasses.replace(DEFAULT_HAND.sea, k_sea=5000.0))
    assert check_hand(json.loads(json.dumps(dataclasses.asdict(changed)))) == changed


@pytest.mark.parametrize("env_id", ["TendonHand/FingerBenchAdaptive-v1", "TendonHand/FingerGrasp-v0"])
def test_spec_with_hand_round_trips_through_json_bit_for_bit(env_id):
    hand = dataclasses.replace(DEFAULT_HAND, pad=dataclasses.replace(DEFAULT_HAND.pad,
                                                                     stiffness=0.9 * DEFAULT_HAND.pad.stiffness))
    env = _make(env_id, hand=hand)
    spec = gym.envs.registration.EnvSpec.from_json(env.spec.to_json())
    assert spec.kwargs["hand"] == json.loads(json.dumps(dataclasses.asdict(hand)))  # what JSON can carry
    remade = gym.make(spec)
    assert remade.unwrapped.nominal_hand == hand
    runs = []
    for e in (env, remade):
        obs, _ = e.reset(seed=5)
        runs.append([obs] + [e.step(np.ones(1, dtype=np.float32))[0] for _ in range(40)])
        e.close()
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


# ---------------------------------------------------------------------------------------------- rendering
def test_render_fps_is_the_control_rate(env):
    assert env.unwrapped.metadata["render_fps"] == CONTROL_HZ[env.spec.id]


def test_human_render_without_display_names_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    for env_id in envs.ENV_IDS:
        with pytest.raises(ValueError, match="DISPLAY"):
            _make(env_id, render_mode="human")


# ---------------------------------------------------------------------------------------------- spawned workers
def _first_obs_of_two_seeds(env_id: str) -> list:
    out = []
    for seed in (0, 1):
        e = _make(env_id)
        o, _ = e.reset(seed=seed)
        out.append(o)
        for _ in range(3):
            o = e.step(np.ones(1, dtype=np.float32))[0]
        out.append(o)
        e.close()
    return out


def test_async_vector_env_spawn_with_prefixed_id():
    env_id = "envs:TendonHand/FingerBench-v1"
    vec = gym.vector.AsyncVectorEnv([lambda: gym.make(env_id)] * 2, context="spawn")
    try:
        obs, _ = vec.reset(seed=[0, 1])
        for _ in range(3):
            last = vec.step(np.ones((2, 1), dtype=np.float32))[0]
    finally:
        vec.close()
    ref = _first_obs_of_two_seeds("TendonHand/FingerBench-v1")  # the same env, in this process
    np.testing.assert_array_equal(obs, np.stack([ref[0], ref[2]]))
    np.testing.assert_array_equal(last, np.stack([ref[1], ref[3]]))


def test_sb3_subproc_vec_env_spawn_with_prefixed_id():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv
    vec = make_vec_env("envs:TendonHand/FingerGrasp-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                       vec_env_kwargs={"start_method": "spawn"})
    try:
        obs = vec.reset()
        assert obs.shape == (2,) + vec.observation_space.shape
        for _ in range(3):
            obs, reward, done, info = vec.step(np.ones((2, 1), dtype=np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
        assert [i["tick"] for i in info] == [60, 60]  # 3 steps of 20 ticks at 50 Hz, in each worker
    finally:
        vec.close()


ENV_SPECIFIC_BAD_OPTIONS = {
    "TendonHand/FingerBench-v1": [(dict(finger=3), TypeError, "finger must be a str"),
                                  (dict(orientation=[0, 0, 0, 2]), ValueError, "unit norm"),
                                  (dict(backend="fast"), ValueError, r"backend must be one of \['c', 'python'\]")],
    "TendonHand/HandGrasp-v0": [(dict(ee_speed="0.1"), TypeError, "ee_speed must be a real number"),
                                (dict(ee_speed=-0.1), ValueError, "ee_speed must be a positive"),
                                (dict(control_hz=50.0), TypeError, "control_hz must be an int dividing 1000"),
                                (dict(control_hz=3), ValueError, "control_hz must divide 1000"),
                                (dict(device_controller=3), TypeError, "device_controller must be callable")],
    "TendonHand/BlindGrasp-v0": [(dict(random_yaw="False"), TypeError, "random_yaw must be a bool")],
    "TendonHand/FingerGrasp-v0": [(dict(fragile=1), TypeError, r"fragile must be a bool, one of \[True, False\]"),
                                  (dict(placement=1.5), ValueError, r"placement must lie in \[0, 1\]"),
                                  (dict(history=1.5), TypeError, "history must be an int")],
}


@pytest.mark.parametrize("env_id", sorted(ENV_SPECIFIC_BAD_OPTIONS))
def test_env_specific_bad_options_refused_at_construction(env_id):
    for kwargs, exc, pattern in ENV_SPECIFIC_BAD_OPTIONS[env_id]:
        with pytest.raises(exc, match=pattern):
            _make(env_id, **kwargs)


@pytest.mark.parametrize("env_id,kw,exc,match", [
    ("TendonHand/HandGrasp-v0", {"objects": 5}, TypeError, "objects must be 'all', a set"),
    ("TendonHand/HandGrasp-v0", {"objects": []}, ValueError, "must not be empty"),
    ("TendonHand/HandGrasp-v0", {"objects": ["no_such_object"]}, ValueError, "unknown object"),
    ("TendonHand/BlindGrasp-v0", {"random_yaw": "False"}, TypeError, r"one of \[True, False\]"),
])
def test_task_options_fail_at_construction_naming_what_they_accept(env_id, kw, exc, match):
    with pytest.raises(exc, match=match):
        gym.make(env_id, **kw)
