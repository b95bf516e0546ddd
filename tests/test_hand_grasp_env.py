"""TendonHand/HandGrasp-v0 on the core env: spaces, checkers, determinism, control rates, the device
controller, sensor skew, option validation, and the task's success/fracture bookkeeping."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.core import ACTION_SIZE, TICK_HZ, TendonHandEnv, TickReading
from envs.hand_grasp import HandGraspEnv
from hand_urdf.channels import PSF_CHANNELS

BACKEND = "python"  # the reference plant; the compiled bank's parity is tests/test_tendon_bank.py's


def make(**kw) -> HandGraspEnv:
    kw.setdefault("objects", "cylinder_d50_rigid")
    kw.setdefault("bank_backend", BACKEND)
    return gym.make("TendonHand/HandGrasp-v0", **kw).unwrapped


def test_observation_holds_every_tick_of_the_step_at_each_control_rate():
    for hz in (50, 100, 1000):
        env = make(control_hz=hz)
        obs, _ = env.reset(seed=0)
        n = TICK_HZ // hz
        assert obs["tension"].shape == (n, len(PSF_CHANNELS)) == obs["excursion"].shape
        a = np.zeros(ACTION_SIZE, np.float32)
        a[:5] = 1.0
        obs, *_, info = env.step(a)
        assert info["tick"] == n
        assert env.observation_space.contains(obs)
        # the excursion samples of one step grow tick by tick under full duty (once the motor is moving)
        x = obs["excursion"][:, 0]
        assert np.all(np.diff(x) >= 0.0)
        env.close()


def test_render_fps_is_the_control_rate():
    assert make(control_hz=100).metadata["render_fps"] == 100
    assert make().metadata["render_fps"] == 50


@pytest.mark.parametrize("bad", [0, 3, 7, 2000, 50.0, True, "50"])
def test_control_hz_must_divide_the_tick_rate(bad):
    with pytest.raises((TypeError, ValueError), match="control_hz"):
        make(control_hz=bad)


@pytest.mark.parametrize("kw,match", [
    ({"sensor_noise": "False"}, "sensor_noise"), ({"randomise": 1}, "randomise"),
    ({"observation": "cooked"}, "observation"), ({"bank_backend": "gpu"}, "bank_backend"),
    ({"objects": "teapot"}, "objects"), ({"objects": []}, "objects"), ({"jitter": -0.1}, "jitter"),
    ({"ee_speed": 0.0}, "ee_speed"), ({"routing_friction": 1.0}, "routing_friction"),
    ({"preload": "tight"}, "preload"), ({"device_controller": 3}, "device_controller"),
])
def test_bad_options_fail_at_construction_naming_the_option(kw, match):
    with pytest.raises((TypeError, ValueError), match=match):
        make(**kw)


def test_actions_of_the_wrong_shape_or_non_finite_raise():
    env = make()
    env.reset(seed=0)
    for bad in (None, np.zeros(2), np.zeros((1, ACTION_SIZE)), [0.5] * (ACTION_SIZE - 1)):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    a = np.zeros(ACTION_SIZE)
    a[7] = np.nan
    with pytest.raises(ValueError, match="ee_vy"):
        env.step(a)
    with pytest.raises(ValueError, match="options"):
        env.reset(seed=0, options={"objects": "tofu"})


def test_same_seed_same_episode_bit_for_bit():
    def run():
        env = make(objects="blind_grasp", randomise=True)
        obs, info = env.reset(seed=3)
        out = [obs["tension"].copy()]
        a = np.zeros(ACTION_SIZE, np.float32)
        a[:6] = 0.7
        for _ in range(5):
            obs, r, *_ = env.step(a)
            out.append(obs["tension"].copy())
            out.append(np.array([r]))
        env.close()
        return info["object"], np.concatenate([o.ravel() for o in out])
    (n1, a1), (n2, a2) = run(), run()
    assert n1 == n2
    assert np.array_equal(a1, a2)


def test_device_controller_runs_every_tick_on_raw_readings_and_sets_the_duties():
    seen = []

    class Flex:
        def reset(self, calibration):
            self.cal = calibration

        def __call__(self, r: TickReading):
            seen.append((r.tick, r.codes.copy(), r.counts.copy()))
            return [1.0, 0.0, 0.0, 0.0, 0.0], 0.0

    ctrl = Flex()
    env = make(device_controller=ctrl)
    env.reset(seed=0)
    obs, *_ = env.step(np.zeros(ACTION_SIZE, np.float32))  # the action's duties are ignored
    assert [t for t, *_ in seen] == list(range(20))
    assert ctrl.cal is env.calibration
    cal = env.calibration
    # only the index reels in, as the controller asked; the others hold their spool
    assert seen[-1][2][0] > 0 and all(c == 0 for c in seen[-1][2][1:])
    # the controller saw the readings before each tick; the observation ends one tick later
    assert obs["excursion"][-1, 0] >= np.float32(seen[-1][2][0] * cal.metres_per_count)
    assert np.array_equal(obs["excursion"][:-1, 0], (np.array([s[2][0] for s in seen[1:]]) *
                                                     cal.metres_per_count).astype(np.float32))


def test_cmc_duty_turns_the_thumb_at_its_worm_drive_speed_and_the_encoder_follows():
    env = make(control_hz=50)
    obs, _ = env.reset(seed=0)
    a = np.zeros(ACTION_SIZE, np.float32)
    a[5] = 1.0
    for _ in range(15):  # 0.3 s: 20 deg, before the opposing thumb meets the object (~22 deg)
        obs, *_, info = env.step(a)
    speed = env.hand.params.thumb.cmc_speed
    # 0.3 s at full speed after the 10 ms motor lag: 1.2 rad/s * (0.3 - 0.01) s
    assert obs["thumb_rotation"][0] == pytest.approx(speed * 0.29, abs=0.01)
    assert info["cmc_angle"] == pytest.approx(float(obs["thumb_rotation"][0]), abs=0.01)


def test_arm_follows_the_commanded_end_effector_velocity():
    env = make(control_hz=50, ee_speed=0.1)
    env.reset(seed=0)
    p0 = env.arm.ee_pose()[0]
    a = np.zeros(ACTION_SIZE, np.float32)
    a[8] = 1.0  # +z at 0.1 m/s
    for _ in range(25):
        *_, info = env.step(a)
    p1 = info["ee_pose"][0]
    assert p1[2] - p0[2] == pytest.approx(0.05, abs=0.004)
    assert np.hypot(*(p1[:2] - p0[:2])) < 0.003


def test_the_hand_samples_its_channels_on_the_adc_schedule():
    """Two ADS1015s at 3300 samples/s: slots 0, 1, 2 on ADC 0 and 0, 1 on ADC 1 (hand_urdf.channels)."""
    env = make(control_hz=1000, sensor_noise=False)
    env.reset(seed=0)
    bank = env.hand.bank
    skews = [c.sample_skew for c in bank.channels]
    assert skews == pytest.approx([0.0, 1 / 3300, 2 / 3300, 0.0, 1 / 3300])


def test_gymnasium_and_sb3_checkers_pass():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check
    env = make()
    check_env(env, skip_render_check=True)
    sb3_check(make(), warn=True)


@pytest.mark.parametrize("kw", [
    {"routing_friction": 0.3}, {"preload": "early_pip"}, {"observation": "raw"}, {"control_hz": 1},
    {"control_hz": 20, "render_mode": "rgb_array"}, {"bank_backend": "python", "routing_friction": 0.3},
    {"bank_backend": "c", "randomise": True}, {"sensor_noise": False}, {"objects": "irregular"},
    {"objects": "fragile"}, {"objects": ["tofu", "sphere_d65_rigid"]},
], ids=lambda kw: "-".join(f"{k}={v}" for k, v in kw.items()))
def test_every_option_value_steps_inside_the_spaces_without_a_simulator_failure(kw):
    env = make(**{"objects": "cylinder_d50_rigid", **kw})
    obs, _ = env.reset(seed=2)
    a = np.zeros(ACTION_SIZE, np.float32)
    a[:6] = 0.8
    for k in range(2):
        obs, _, terminated, truncated, info = env.step(a)
        assert env.observation_space.contains(obs)
        assert not truncated, info.get("truncation_reason")
        assert info["tick"] == (k + 1) * (TICK_HZ // env.control_hz)
        if terminated:  # only for one of the task's reasons (a squeezed fragile object may fracture)
            assert info["fracture"] or info["dropped"] or info["is_success"], info
            break
    if kw.get("render_mode") == "rgb_array":
        assert env.render().shape == (360, 480, 3)
    env.close()


def test_every_library_object_starts_standing_with_the_hand_at_its_start_pose():
    """The arm reaches every object's start pose (ik_reset raises otherwise) and the object stands where it
    was built: no contact has moved it before the first step."""
    from envs.object_library import default_library
    for name in default_library().names():
        env = make(objects=name)
        _, info = env.reset(seed=0)
        assert abs(info["lift"]) < 1e-3, (name, info["lift"])
        assert not info["digits_touching"].any(), name
        env.close()


@pytest.mark.parametrize("env_id", ["TendonHand/HandGrasp-v0", "TendonHand/BlindGrasp-v0"])
def test_a_body_gone_to_nan_truncates_with_a_reason_and_never_returns_a_nan_reward(env_id):
    # a BlindGrasp-v0 PPO run met a NaN reward (issue 11): a diverged PyBullet body must end the episode as a
    # simulator failure, with finite reward and observation, and the env then refuses to step
    env = gym.make(env_id).unwrapped
    try:
        env.reset(seed=0)
        c = env.sim.client
        nan = float("nan")
        c.resetBasePositionAndOrientation(env.task.obj.body, [nan, nan, nan], [0.0, 0.0, 0.0, 1.0])
        obs, reward, terminated, truncated, info = env.step(np.zeros(ACTION_SIZE, dtype=np.float32))
        assert truncated and not terminated
        assert "non-finite" in info["truncation_reason"]
        assert math.isfinite(reward)
        assert all(np.isfinite(v).all() for v in obs.values())
        with pytest.raises(RuntimeError, match="simulator failure"):
            env.step(np.zeros(ACTION_SIZE, dtype=np.float32))
    finally:
        env.close()
