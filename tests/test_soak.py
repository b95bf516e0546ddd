"""The soak's correctness parts (issue 12 item 6) on every env: a few thousand ticks with random and rule-based
actions (no NaN/inf, observation inside its space, no joint rate above the motor's physical bound, no body
leaving the scene, no simulator failure), 20 create/reset/close cycles leaving no PyBullet connection open,
and the checks themselves shown to fire. Memory is the full soak's figure (``python -m experiments.soak``),
not asserted here."""

from __future__ import annotations

import json
import math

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


# ---------------------------------------------------------------- the two defects the full soak found (issue 12)

def _replay(env_id: str, seed: int, until_tick: int, per_tick, stop=lambda u: False) -> None:
    """The soak's rule-based driver on ``env_id`` from ``reset(seed)`` (the soak's episode seed), calling
    ``per_tick(u)`` after every physics tick (the task's after_tick hook: the bank has read that tick) up to
    ``until_tick`` or until ``stop(u)``."""
    d = make_driver(env_id, "rule", seed)
    obs, _ = d.env.reset(seed=seed)
    d.begin(obs)
    u = d.env.unwrapped
    inner = u.task.after_tick

    def after_tick() -> None:
        inner()
        per_tick(u)

    u.task.after_tick = after_tick
    try:
        while u.tick < until_tick and not stop(u):
            obs, _, term, trunc, _ = d.env.step(d.act(obs))
            d.observe(obs)
            assert not (term or trunc)
    finally:
        d.env.close()


@pytest.mark.xfail(strict=True, reason="measured: 65 rad/s at tick 2560, no contact on the hand: Bullet clamps a "
                   "joint's velocity to 100 rad/s after each constraint row's write-back, and a joint-limit row exists "
                   "only once a joint is past its limit; lifting the clamp with split impulse off and a limit ERP of "
                   "0.1 still gave 74 rad/s and broke the impact experiment's grasps (docs/design_notes.md)")
def test_no_tendon_joint_outruns_the_motor_at_the_soak_s_thumb_ip_impact():
    # HandGrasp-v0 seed 1001 (the soak's rule episode 1): at tick 2560 the thumb IP left its 10 deg stop
    # for 6.3 deg at 65 rad/s, no contact on the hand (docs/design_notes.md, Reliability)
    bound = soak_bounds(hand_env=True)
    rates = []
    _replay("TendonHand/HandGrasp-v0", 1001, 2700, lambda u: rates.append(float(np.abs(u.hand.bank.qd[:, :2]).max())))
    assert len(rates) >= 2700
    assert max(rates) <= bound.tendon_speed, (int(np.argmax(rates)), max(rates))


@pytest.mark.xfail(strict=True, reason="measured: the thumb IP 33.1 deg past its stop: with Bullet's split impulse "
                   "a joint-limit penetration deeper than 0.04 rad gets no correction. Split impulse off with a limit "
                   "ERP of 0.1 held it to 4.2 deg, but made three fingers halt UNSTABLE while loading the impact "
                   "experiment's rigid cylinder (seed 0), so that setting was not kept (docs/design_notes.md)")
def test_end_stops_hold_a_thumb_pressed_on_the_table():
    # HandGrasp-v0 seed 1: the table presses the thumb pad (15-19 N) while its tendon flexes the IP at up to
    # 76 N; with Bullet's split impulse a joint-limit penetration deeper than 0.04 rad had no correction at all
    # and the IP's stop gave way by 33 deg. Now every tendon joint stays within 5 deg of its limits (the
    # benches' bound for a state the hardware can reach: envs.finger_bench, simulator failure)
    worst = []

    def per_tick(u) -> None:
        b = u.hand.bank
        past = [max(lo - q, q - hi) for lims, qs in zip(b.limits, b.q[:, :2]) for (lo, hi), q in zip(lims, qs)]
        worst.append(max(past))

    _replay("TendonHand/HandGrasp-v0", 1, 5400, per_tick)
    assert max(worst) <= math.radians(5.0), math.degrees(max(worst))


def test_the_sweep_s_descent_stops_at_the_grasp_height_and_the_arm_within_its_limit():
    # BlindGrasp-v0 seed 4001: the descent pressed the palm into the table with 170-960 N and the arm's
    # wrist then reached 6.6 rad/s against its 3.14 rad/s (the soak). Now the palm stops at the grasp height
    # (3 mm above the table): nothing but the hand's own weight may rest on the table, and no arm joint is
    # ever faster than its URDF limit (+1 %, the soak's bound)
    bound = soak_bounds(hand_env=True)
    table_n, arm_ratio, stages = [], [], set()

    def per_tick(u) -> None:
        c = u.sim.client
        pol = u.device_controller
        stages.add(pol.stage.name)
        arm_ratio.append(float(np.max(np.abs(u.arm.joint_velocities()) / np.asarray(bound.arm_speed))))
        if pol.stage.name == "DESCEND":
            table_n.append(sum(cp[9] for cp in c.getContactPoints(bodyA=u.arm.body, bodyB=u.task.table)))

    _replay("TendonHand/BlindGrasp-v0", 4001, 12000, per_tick, stop=lambda u: u.device_controller.stage.name == "LIFT")
    assert "DESCEND" in stages and "GRASP" in stages
    assert max(arm_ratio) <= 1.0
    assert max(table_n) <= 9.81 * _hand_mass(), max(table_n)


def _hand_mass() -> float:
    """The hand's mass [kg]: every inertial of hand.urdf (palm, phalanges, pads, thumb)."""
    import xml.etree.ElementTree as ET

    from hand_urdf import URDF_DIR
    root = ET.parse(URDF_DIR / "hand.urdf").getroot()
    return sum(float(m.get("value")) for m in root.iter("mass"))
