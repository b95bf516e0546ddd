"""``TendonHand/FingerGrasp-v0`` (issue 11 item 1) and its rule-based baseline: the Gymnasium / SB3 API, seeded
determinism, the baseline's grasp on every channel (Python and firmware in the loop), fragility against the
paper's 40 N load, the options, the two control rates, the observation and the reward terms."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.finger_grasp import DEFAULT_BAND, STIFFNESSES, FingerGraspEnv, FingerTickReading, RewardWeights
from envs.grasp_forces import TENSIONS, force_bounds, load_table, load_to_40
from policies.finger_grasp import RuleBasedFingerGrasp
from policies.state_machine import State

DIGITS = ("index", "middle", "ring", "little", "thumb")


def run(env: FingerGraspEnv, seed: int, policy=None, record=False):
    """One episode: ``policy(obs) -> action`` (default the baseline's zeros host action); returns the last info
    and, with ``record``, the reset's (obs, 0, info) then the per-step (obs, reward, info) list."""
    obs, info = env.reset(seed=seed)
    steps = [(obs, 0.0, info)] if record else []
    while True:
        action = np.zeros(1, np.float32) if policy is None else policy(obs)
        obs, reward, term, trunc, info = env.step(action)
        if record:
            steps.append((obs, reward, info))
        if term or trunc:
            return info, steps


@pytest.fixture(scope="module")
def baselines():
    """One Python baseline controller per channel (the tables are built once)."""
    return {d: RuleBasedFingerGrasp(finger=d) for d in DIGITS}


def test_registered_and_checkers_pass():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    assert "TendonHand/FingerGrasp-v0" in envs.ENV_IDS
    env = gym.make("TendonHand/FingerGrasp-v0")
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(FingerGraspEnv(), warn=True)
    assert env.unwrapped.metadata["render_fps"] == 50
    assert FingerGraspEnv(control_hz=100).metadata["render_fps"] == 100


def test_seeded_episodes_are_identical():
    def rollout():
        env = FingerGraspEnv(finger="ring")
        rng = np.random.default_rng(3)
        env.action_space.seed(3)
        out = []
        obs, info = env.reset(seed=11)
        out.append((obs.copy(), 0.0, info["stiffness"], info["placement"], info["break_force"]))
        for _ in range(25):
            obs, r, term, trunc, info = env.step(rng.uniform(-0.2, 1.0, 1).astype(np.float32))
            out.append((obs.copy(), r, info["tension_true"], info["contact_force"], info["tick"]))
            if term or trunc:
                break
        env.close()
        return out

    a, b = rollout(), rollout()
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:] == y[1:]


@pytest.mark.parametrize("digit", DIGITS)
def test_baseline_succeeds_on_rigid_object(digit, baselines):
    """Every channel builds at a random placement and the paper's machine reaches and holds the band."""
    ctrl = baselines[digit]
    env = FingerGraspEnv(finger=digit, device_controller=ctrl, stiffness="rigid", fragile=False)
    info, _ = run(env, seed=5)
    lo, hi = DEFAULT_BAND
    assert info["is_success"] and not info["fracture"], info
    assert ctrl.state == State.HOLD  # stopped at the target inside the band, the gearbox holding
    assert lo <= info["tension_true"] <= hi
    # the hold lasted hold_seconds after the target: success at or after contact + loading + 0.5 s
    assert info["success_time"] >= env.hold_seconds
    est = ctrl.estimates()
    assert est.grasp in (1, 2) and math.isfinite(float(est.q1))
    env.close()


@pytest.mark.parametrize("digit", DIGITS)
def test_random_placements_are_real_grasps(digit):
    """A drawn contact position is a grasp: the finger touches the softest cylinder and loads it to 40 N."""
    env = FingerGraspEnv(finger=digit, control_hz=100, stiffness="soft3", fragile=False, band=(38.0, 39.0),
                         hold_seconds=1.0, max_seconds=3.0)
    env.reset(seed=21)
    touched_at = None
    for _ in range(300):
        _, _, term, trunc, info = env.step(np.ones(1, np.float32))
        if touched_at is None and info["contact_force"] > 0.0:
            touched_at = info["tension_true"]
        if info["tension_true"] >= 40.0 or term or trunc:
            break
    assert 0.0 < env.placement < 1.0 or digit == "thumb"
    assert touched_at is not None and touched_at < DEFAULT_BAND[0]  # contact before the band
    assert info["tension_true"] >= 40.0 and info["contact_force"] > 0.0 and not trunc
    env.close()


def test_firmware_in_the_loop_matches_python():
    from firmware_port.fsm import FirmwareFingerStateMachine, extension_is_current

    if not extension_is_current():
        pytest.skip("the C extension is stale: rebuild it (pip install -e .)")

    class Recorder:
        def __init__(self, inner):
            self.inner, self.duties = inner, []

        def reset(self, calibration):
            self.inner.reset(calibration)

        def __call__(self, reading):
            assert isinstance(reading, FingerTickReading) and reading.action.shape == (1,)
            d = self.inner(reading)
            self.duties.append(d)
            return d

    results = []
    for factory in (None, FirmwareFingerStateMachine):
        rec = Recorder(RuleBasedFingerGrasp(finger="index", machine_factory=factory))
        env = FingerGraspEnv(finger="index", device_controller=rec, stiffness="soft6", fragile=True)
        info, _ = run(env, seed=2)
        results.append((rec.duties, info["success_time"], info["peak_tension"], info["fracture"],
                        rec.inner.state))
        env.close()
    py, fw = results
    assert len(py[0]) > 500 and py[0] == fw[0]  # duty for duty, every tick
    assert py[1:] == fw[1:]


def test_force_table_is_the_physics():
    """The committed contact-force table holds what a full-duty loading gives (a unit it was measured on)."""
    t, f = load_to_40("middle", "soft6", 0.5, 0.0, seed=3)
    peak = np.maximum.accumulate(f)
    row = next(r for r in load_table()["middle/soft6"] if r["placement"] == 0.5)
    for x, lo, hi in zip(TENSIONS, row["min"], row["max"]):
        assert lo - 1e-3 <= peak[np.flatnonzero(t >= x)[0]] <= hi + 1e-3, x
    assert row["max"][TENSIONS.index(18.0)] < row["min"][-1]  # feasible: the band's force is below 40 N's


@pytest.mark.parametrize("stiffness,placement", [("rigid", 0.0), ("soft3", 1.0)])
def test_fragile_breaks_at_40N_and_survives_the_band(stiffness, placement, baselines):
    """Full duty to Table III's 40 N breaks a fragile object; the baseline's hold in the band does not."""
    env = FingerGraspEnv(finger="middle", control_hz=1000, stiffness=stiffness, fragile=True, placement=placement,
                         max_seconds=4.0)
    env.reset(seed=7)
    f_hold, f_40 = force_bounds("middle", stiffness, placement, DEFAULT_BAND[1])
    assert f_hold < env.break_force < f_40
    info = None
    for _ in range(4000):
        _, reward, term, trunc, info = env.step(np.ones(1, np.float32))
        if term or trunc or info["tension_true"] >= 40.0:
            break
    assert info["fracture"] and term and not info["is_success"]
    assert info["peak_tension"] < 40.0  # it broke on the way to the paper's load
    assert info["peak_contact_force"] > info["break_force"]
    assert info["reward_terms"]["terminal"] == -env.weights.fracture

    ctrl = baselines["middle"]
    env = FingerGraspEnv(finger="middle", device_controller=ctrl, stiffness=stiffness, fragile=True,
                         placement=placement)
    info, _ = run(env, seed=7)
    assert info["is_success"] and not info["fracture"]
    assert info["peak_contact_force"] < info["break_force"]


def test_options_accepted_and_rejected():
    for d in DIGITS:
        FingerGraspEnv(finger=d)
    for s in STIFFNESSES + (None,):
        FingerGraspEnv(stiffness=s)
    for kw in (dict(fragile=True), dict(fragile=False), dict(fragile=None), dict(placement=0.0),
               dict(placement=1), dict(placement=0.3), dict(history=0), dict(history=8),
               dict(observation="raw"), dict(observation="calibrated"), dict(sensor_noise=False),
               dict(randomise=False), dict(routing_friction=0.2), dict(backend="python"), dict(control_hz=1000),
               dict(control_hz=20), dict(render_mode="rgb_array"), dict(band=(8.0, 12.0)), dict(band=(20.0, 28.0), fragile=False), dict(hold_seconds=0.2),
               dict(max_seconds=2.0), dict(finger="thumb", placement=1.0), dict(reward=RewardWeights(time=0.5)),
               dict(device_controller=lambda r: 0.0)):
        FingerGraspEnv(**kw)
    bad = [(dict(finger="pinky"), ValueError), (dict(finger=3), TypeError), (dict(control_hz=30), ValueError),
           (dict(control_hz=50.0), TypeError), (dict(stiffness="soft9"), ValueError), (dict(stiffness=1), TypeError),
           (dict(fragile="yes"), TypeError), (dict(fragile=1), TypeError), (dict(placement=1.5), ValueError),
           (dict(placement=-0.1), ValueError), (dict(placement=math.nan), ValueError),
           (dict(placement="0.5"), TypeError), (dict(finger="thumb", placement=0.5), ValueError),
           (dict(history=-1), ValueError), (dict(history=2.0), TypeError), (dict(observation="pixels"), ValueError),
           (dict(sensor_noise=1), TypeError), (dict(randomise="False"), TypeError),
           (dict(routing_friction=1.0), ValueError), (dict(backend="cuda"), ValueError),
           (dict(render_mode="human"), ValueError), (dict(band=(18.0, 12.0)), ValueError),
           (dict(band=(10.0, 45.0)), ValueError), (dict(band=12.0), TypeError), (dict(band=(0.0, 5.0)), ValueError),
           (dict(band=(20.0, 28.0)), ValueError), (dict(band=(20.0, 28.0), fragile=True), ValueError),
           (dict(hold_seconds=0.0), ValueError), (dict(max_seconds=0.4), ValueError),
           (dict(hand="default"), TypeError), (dict(reward={"time": 1.0}), TypeError),
           (dict(device_controller=3), TypeError)]
    for kw, err in bad:
        with pytest.raises(err):
            FingerGraspEnv(**kw)
    env = FingerGraspEnv()
    with pytest.raises(ValueError, match="no options"):
        env.reset(seed=0, options={"stiffness": "rigid"})
    env.reset(seed=0)
    for action, match in (([0.1, 0.2], "shape"), (np.array([np.nan], np.float32), "element 0"),
                          (np.array([[0.5]]), "shape"), (None, "None"), (np.array([np.inf]), "element 0")):
        with pytest.raises(ValueError, match=match):
            env.step(action)


def test_control_rates_give_the_same_device_loop(baselines):
    """The device controller runs every tick at any control rate: 1000 Hz and 50 Hz give the same episode."""
    out = []
    for hz in (1000, 50):
        env = FingerGraspEnv(finger="little", control_hz=hz, device_controller=baselines["little"])
        info, steps = run(env, seed=9, record=True)
        assert env.observation_space.shape == (2 * 1000 // hz + 2 * 4 + 1,)
        out.append((info["success_time"], info["peak_tension"], info["tick"], info["stiffness"], len(steps)))
        env.close()
    assert out[0][:4] == out[1][:4] and out[0][0] is not None
    ticks = out[0][2]
    assert out[0][4] == 1 + ticks and out[1][4] == 1 + math.ceil(ticks / 20)  # reset + one step per 1 / 20 ticks


@pytest.mark.parametrize("observation", ["calibrated", "raw"])
def test_observation_layout_and_space(observation):
    env = FingerGraspEnv(finger="middle", observation=observation, history=3, stiffness="soft12")
    obs, info = env.reset(seed=4)
    n, h = 20, 3
    assert obs.shape == (2 * n + 2 * h + 1,) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    rng = np.random.default_rng(0)
    prev = obs
    for i in range(60):
        action = np.array([1.0 if i < 40 else rng.uniform(-1, 1)], np.float32)
        obs, _, term, trunc, info = env.step(action)
        assert env.observation_space.contains(obs), i
        # history: the previous steps' last samples shift in, oldest first; the previous action is last
        np.testing.assert_array_equal(obs[2 * n + h - 1], prev[n - 1])
        np.testing.assert_array_equal(obs[2 * n + 2 * h - 1], prev[2 * n - 1])
        np.testing.assert_array_equal(obs[2 * n:2 * n + h - 1], prev[2 * n + 1:2 * n + h])
        assert obs[-1] == action[0]
        prev = obs
        if term or trunc:
            break
    code = env._code  # the last tick's ADC code
    cal = env.module.calibration
    expect = code if observation == "raw" else np.float32(cal.slope * code + cal.intercept)
    assert obs[n - 1] == pytest.approx(expect, rel=1e-6)
    # the true tension is what the calibrated reading estimates (the randomised unit's load-cell fit)
    if observation == "calibrated":
        assert obs[n - 1] == pytest.approx(info["tension_true"], abs=0.5)


def test_reward_terms_as_documented(baselines):
    """time = -ticks/1000, progress telescopes to (d_0 - d_end)/lo, in band = in-band ticks / hold ticks,
    +success; the terms sum to the reward."""
    env = FingerGraspEnv(finger="middle", device_controller=baselines["middle"], stiffness="soft12", fragile=False)
    info, steps = run(env, seed=1, record=True)
    lo, hi = env.band
    assert info["is_success"]
    total = {"time": 0.0, "progress": 0.0, "in_band": 0.0, "terminal": 0.0}
    t0 = steps[0][2]["tension_true"]  # at rest: the springs' preload through the routing, below the band
    assert 0.0 <= t0 < lo
    steps = steps[1:]
    for _, reward, inf in steps:
        terms = inf["reward_terms"]
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        for k in total:
            total[k] += terms[k]
    assert total["time"] == pytest.approx(-info["tick"] / 1000.0)
    assert total["progress"] == pytest.approx((lo - t0) / lo)  # from rest (d = lo - T_0) into the band (d = 0)
    assert steps[-1][2]["reward_terms"]["terminal"] == env.weights.success
    assert total["terminal"] == env.weights.success
    # the last hold_seconds were in the band, earlier in-band ticks only add (a re-entry restarts the hold)
    assert total["in_band"] >= env.weights.in_band - 1e-9
    for (_, _, before), (_, _, after) in zip(steps, steps[1:]):
        if before["in_band"] and after["in_band"]:
            assert after["reward_terms"]["progress"] == 0.0  # inside the band the distance stays 0


def test_random_draws_cover_the_documented_ranges():
    """stiffness uniform over the four materials, fragile with probability 0.5, placement uniform in [0, 1] (the
    thumb: 1.0, its offset within +-2 mm); a fixed option leaves the other draws of a seed unchanged."""
    from envs.finger_grasp import THUMB_JITTER

    env = FingerGraspEnv()
    fixed = FingerGraspEnv(stiffness="soft6")
    draws = []
    for seed in range(24):
        _, info = env.reset(seed=seed)
        draws.append((info["stiffness"], info["fragile"], info["placement"]))
        _, info_fixed = fixed.reset(seed=seed)
        assert info_fixed["stiffness"] == "soft6" and info_fixed["placement"] == info["placement"]
        assert info_fixed["fragile"] == info["fragile"]
        assert (info["break_force"] is None) == (not info["fragile"])
    assert {d[0] for d in draws} == set(STIFFNESSES)
    assert 6 <= sum(d[1] for d in draws) <= 18
    placements = [d[2] for d in draws]
    assert 0.0 <= min(placements) < 0.25 and 0.75 < max(placements) <= 1.0
    thumb = FingerGraspEnv(finger="thumb")
    offsets = []
    for seed in range(6):
        _, info = thumb.reset(seed=seed)
        assert info["placement"] == 1.0
        offsets.append(thumb.thumb_offset)
    assert max(abs(o) for o in offsets) <= THUMB_JITTER and len(set(offsets)) == 6


def test_truncation_at_max_seconds_without_history():
    """Holding the duty at 0 never reaches the band: truncated (not terminated) at max_seconds, then a fresh
    reset works; history=0 leaves the step's samples and the previous action."""
    env = FingerGraspEnv(history=0, max_seconds=1.0, control_hz=25)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2 * 40 + 1,)
    for i in range(1, 100):
        obs, reward, term, trunc, info = env.step(np.zeros(1, np.float32))
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    assert trunc and not term and i == 25 and info["time"] == pytest.approx(1.0)
    assert info["truncation_reason"].startswith("time limit") and not info["is_success"]
    assert reward == pytest.approx(-env.weights.time * 0.04)  # no progress at rest: the time term only
    env.reset(seed=1)


@pytest.mark.parametrize("stiffness", ["rigid", "soft3"])
def test_a_50Hz_host_policy_can_succeed(stiffness, baselines):
    """The task is feasible at 50 Hz with a held duty (what RL gets): full duty until the step's last calibrated
    tension passes 13 N, then 0, holds in the band. Full duty is the fastest way into the band, so this policy
    and the baseline enter it on the same tick and succeed at the same time."""
    env = FingerGraspEnv(stiffness=stiffness, fragile=True)
    n = env.ticks_per_step
    info, _ = run(env, seed=3, policy=lambda obs: np.array([1.0 if obs[n - 1] < 13.0 else 0.0], np.float32))
    assert info["is_success"] and not info["fracture"]
    assert info["peak_tension"] < DEFAULT_BAND[1]
    base, _ = run(FingerGraspEnv(stiffness=stiffness, fragile=True, device_controller=baselines["middle"]), seed=3)
    assert base["is_success"] and base["success_time"] == info["success_time"]
