"""The soak's correctness parts (issue 12 item 6) on every env: a few thousand ticks with random and rule-based
actions (no NaN/inf, observation inside its space, no joint rate above the motor's physical bound, no body
leaving the scene, no simulator failure), 20 create/reset/close cycles leaving no PyBullet connection open,
and the checks themselves shown to fire. Memory is the full soak's figure (``python -m experiments.soak``),
not asserted here."""

from __future__ import annotations

import json

import numpy as np
import pytest

import envs
from experiments import soak
from experiments._soak_bounds import MOTOR_VARIATION, TENDON_MARGIN, inside_box, smallest_moment_arm, soak_bounds
from experiments._soak_drivers import make_driver
from experiments._soak_worker import KINDS, _check_step, _Tally, cycle_env, open_connections, soak_env
from hand_urdf.params import DEFAULT_HAND


def test_bounds_come_from_the_motor_and_the_routing():
    r = smallest_moment_arm()
    # eq. (9)'s moment arms are a few mm (the bushings' 1.57 mm radius plus the cable's offset)
    assert DEFAULT_HAND.fingers[0].routing.bushing_radius < r < 0.02
    b = soak_bounds(hand_env=True)
    v0 = DEFAULT_HAND.motor.no_load_speed  # Table I: 28.9 mm/s
    assert b.tendon_speed == pytest.approx(TENDON_MARGIN * MOTOR_VARIATION * v0 / r)
    assert b.arm_speed is not None and all(s == pytest.approx(3.14 * 1.01) for s in b.arm_speed)
    assert soak_bounds(hand_env=False).arm_speed is None
    assert inside_box((0.0, 0.0, 0.5), b.box) and not inside_box((0.0, 0.0, -0.5), b.box)
    assert not inside_box((float("nan"), 0.0, 0.5), b.box)


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_quick_soak_is_clean(env_id):
    r = soak_env(env_id, soak.QUICK_TICKS, seed=3)
    assert r["ticks"]["random"] >= soak.QUICK_TICKS and r["ticks"]["rule"] >= soak.QUICK_TICKS
    assert r["violations"] == {k: 0 for k in KINDS}, r["examples"]
    # the rule-based controllers move the fingers: the rate check saw motion, well under the bound
    assert 0.5 < r["peak_rates"]["tendon_speed"] < r["bounds"]["tendon_speed"]
    c = cycle_env(env_id, soak.QUICK_CYCLES)
    assert c["connections_before"] == 0 and c["open_connections"] == 0 and c["connections_after"] == 0


def test_connection_counter_sees_an_open_client():
    from envs.bullet_sim import BulletSim

    before = open_connections()
    sim = BulletSim()
    assert open_connections() == before + 1
    sim.close()
    assert open_connections() == before


def test_checks_fire_on_nan_space_and_box():
    d = make_driver("TendonHand/FingerBenchAdaptive-v1", "random", seed=0)
    env = d.env
    obs, info = env.reset(seed=0)
    bounds = soak_bounds(hand_env=False)
    tally = _Tally()
    _check_step(env, obs, 0.0, info, bounds, tally, "clean")
    assert sum(tally.counts.values()) == 0
    _check_step(env, obs, float("nan"), info, bounds, tally, "nan reward")
    assert tally.counts["nan"] == 1
    _check_step(env, np.array([1e6, 0.0], dtype=np.float32), 0.0, info, bounds, tally, "out of space")
    assert tally.counts["space"] == 1
    u = env.unwrapped
    u.sim.client.resetBasePositionAndOrientation(u.object.body, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    _check_step(env, obs, 0.0, info, bounds, tally, "flung")
    assert tally.counts["box"] == 1
    env.close()


def test_cli_quick_writes_summary_and_report(tmp_path):
    summary = soak.main(["--quick", "--envs", "TendonHand/FingerGrasp-v0", "--out", str(tmp_path),
                         "--steps", "400", "--cycles", "3", "--workers", "1"])
    r = summary["envs"]["TendonHand/FingerGrasp-v0"]
    assert r["verdict"] == {"correct": True}  # no memory verdict in --quick
    assert r["cycles"]["cycles"] == 3 and r["ticks"]["rule"] >= 400
    assert json.loads((tmp_path / "summary.json").read_text())["quick"] is True
    assert "FingerGrasp-v0" in (tmp_path / "report.md").read_text()
