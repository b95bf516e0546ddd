"""Fault injection (issue 12 item 3): each injected fault (envs.faults) drives the finger state machine, the
Python golden model and the C firmware in lockstep, to FAULT with the motor off within the fault's stated bound
and with the fault's own event, on FingerBench for every finger and the thumb; a faulted finger stops the hand's
grasp (GraspConfig.stop_on_fault) on HandGrasp; the phase timeouts fire at their limits; the option is checked.

Bounds (policies.state_machine.Thresholds derives each): a bad reading (saturated ADC, dropout, encoder glitch or
jump, tick overrun) faults on the tick it is read; a slack or snapped tendon within 50 ticks at full duty from
free-flexion tension (the block's 7.7 ms relaxation below 0.3 N, then 0.7 mm at <= 28.9 mm/s); a stuck ADC within
50 (<= 41 derived: 210 counts at >= 5.1 counts/tick); a stalled motor within stall_ticks + 1 = 41.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Dict, List, Tuple

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.faults import ADC_FAIL_CODE, KINDS, Fault, check_faults
from firmware_port.fsm import FirmwareFingerStateMachine, FirmwareHandCoordinator
from policies.coordinator import HAND_THRESHOLDS, GraspConfig, HandCommand, HandCoordinator, HandEvent, Phase
from policies.reference_tables import CHANNELS, cached_channel_tables
from policies.state_machine import DRIVING, Command, Event, FingerStateMachine, State, Thresholds

TH = Thresholds()
ONSET_S = 0.25  # s: the free flexion is past the blank excursion (~7 mm) at ~2.5 N of tension
ONSET = int(round(ONSET_S * 1000))
FINGERS = ("index", "middle", "ring", "little", "thumb")
# kind -> (the event that names it, the bound [ticks after the onset reading])
EXPECT: Dict[str, Tuple[Event, int]] = {
    "adc_stuck": (Event.FAULT_ADC_STUCK, 50),
    "adc_saturated": (Event.FAULT_ADC_RANGE, 0),
    "encoder_glitch": (Event.FAULT_ENCODER_JUMP, 0),
    "encoder_jump": (Event.FAULT_ENCODER_JUMP, 0),
    "tendon_slack": (Event.FAULT_TENDON_SLACK, 50),
    "tendon_snap": (Event.FAULT_TENDON_SLACK, 50),  # from the device, a snapped tendon is slack for good
    "motor_stall": (Event.FAULT_MOTOR_STALL, TH.stall_ticks + 1),
    "sensor_dropout": (Event.FAULT_SENSOR_DROPOUT, 0),
    "tick_overrun": (Event.FAULT_TICK_GAP, 0),
}


def test_every_fault_s_bound_is_within_issue_12_s_50_ticks():
    assert all(bound <= 50 for _, bound in EXPECT.values()), EXPECT


@functools.lru_cache(maxsize=None)
def tables():
    return dict(zip(CHANNELS, cached_channel_tables("sideways")))  # shared with the other tests of the process


def same(py, fw) -> None:
    """The C firmware's tick output is the golden model's, bit for bit."""
    assert (fw.state, fw.events) == (py.state, py.events)
    assert np.float32(fw.duty).tobytes() == np.float32(py.duty).tobytes()


def bench_run(finger: str, kind: str, ticks: int) -> List[tuple]:
    """A FingerBench episode driven by the Python machine (START at tick 0) with the C machine in lockstep on
    the same readings; the fault at ONSET_S. Per tick: (state, duty, events, info of the reading)."""
    env = gym.make("TendonHand/FingerBench-v1", finger=finger, observation="raw",
                   faults=(Fault(kind, finger, ONSET_S),)).unwrapped
    try:
        _, info = env.reset(seed=11)
        cal, mpc = env.module.calibration, env.hand.motor.excursion_per_count
        tab = tables()["thumb_ip" if finger == "thumb" else finger]
        py = FingerStateMachine(tab, cal.slope, cal.intercept, mpc, TH)
        fw = FirmwareFingerStateMachine(tab, cal.slope, cal.intercept, mpc, TH)
        rec = []
        for k in range(ticks):
            cmd = Command.START if k == 0 else Command.NONE
            reading = (int(info["adc_code"]), int(info["encoder_count"]), int(info["device_tick"]), cmd)
            o, c = py.step(*reading), fw.step(*reading)
            same(o, c)
            rec.append((o.state, float(o.duty), o.events, info))
            _, _, _, truncated, info = env.step(np.array([o.duty], dtype=np.float32))
            assert not truncated, info.get("truncation_reason")
        return rec
    finally:
        env.close()


@pytest.mark.parametrize("finger", FINGERS)
@pytest.mark.parametrize("kind", KINDS)
def test_each_fault_drives_python_and_c_to_fault_with_the_motor_off_within_its_bound(kind, finger):
    event, bound = EXPECT[kind]
    rec = bench_run(finger, kind, ONSET + bound + 4)
    states = [r[0] for r in rec]
    # healthy until the onset: no fault, the motor driving (a flexing phase at full duty)
    assert State.FAULT not in states[:ONSET]
    assert states[ONSET - 1] in DRIVING and rec[ONSET - 1][1] == TH.duty_close
    assert rec[ONSET - 1][3]["faults"] == [] and rec[ONSET][3]["faults"][0]["kind"] == kind
    hit = states.index(State.FAULT)
    assert ONSET <= hit <= ONSET + bound, (kind, finger, hit - ONSET)
    # the injected fault is the cause: its own event, dated the tick it fired
    assert rec[hit][2] == [(rec[hit][3]["device_tick"], event)]
    assert all(s == State.FAULT and d == 0.0 for s, d, _, _ in rec[hit:])  # the motor off and it stays off
    info0, info = rec[ONSET][3], rec[hit][3]
    # the fault acted where the real one does
    if kind == "adc_saturated":
        assert info0["adc_code"] == 2047
    elif kind == "sensor_dropout":
        assert info0["adc_code"] == ADC_FAIL_CODE
    elif kind in ("encoder_glitch", "encoder_jump"):
        assert info0["encoder_count"] - rec[ONSET - 1][3]["encoder_count"] >= 1000
    elif kind == "tick_overrun":
        assert info0["device_tick"] == ONSET + 2 and rec[ONSET - 1][3]["device_tick"] == ONSET - 1
    elif kind == "adc_stuck":
        assert {r[3]["adc_code"] for r in rec[ONSET:hit + 1]} == {rec[ONSET - 1][3]["adc_code"]}
        assert info["tension"] > 1.0  # the tendon is fine: only the reading froze
    elif kind in ("tendon_slack", "tendon_snap"):
        # in the physics: the cable carries nothing, the spool reels in free and the encoder counts it
        assert rec[ONSET - 1][3]["tension"] > 1.0 and all(r[3]["tension"] == 0.0 for r in rec[ONSET:hit + 1])
        assert info["encoder_count"] - info0["encoder_count"] > 100
    elif kind == "motor_stall":
        assert len({r[3]["encoder_count"] for r in rec[ONSET:hit + 1]}) == 1
        assert len({r[3]["excursion"] for r in rec[ONSET:hit + 1]}) == 1  # the spool does not turn


def test_a_snapped_tendon_stays_without_tension_and_the_finger_springs_back():
    rec = bench_run("middle", "tendon_snap", ONSET + 200)
    q = [r[3]["q_mcp"] for r in rec]
    assert all(r[3]["tension"] == 0.0 for r in rec[ONSET:])
    assert q[-1] < q[ONSET] - 0.05  # the preload springs open the finger (rad) once nothing pulls it


# ----------------------------------------------------------------------------- phase timeouts
def machines(th: Thresholds = TH):
    tab = tables()["middle"]
    return [cls(tab, 0.066, -1.0, 4.5e-6, th) for cls in (FingerStateMachine, FirmwareFingerStateMachine)]


def drive_both(pair, stream):
    """Feed (code, counts, command) per tick to both machines; returns the Python outputs."""
    outs = []
    for k, (code, counts, cmd) in enumerate(stream):
        o, c = (m.step(code, counts, k, cmd) for m in pair)
        same(o, c)
        outs.append(o)
    return outs


@pytest.mark.parametrize("phase", ["free_flexion", "preload", "release"])
def test_every_driving_phase_times_out_at_its_limit(phase):
    # a reading that never ends the phase, the encoder moving one count per tick (no stall), the code changing
    # every tick (not stuck), the tension above the slack level
    th = Thresholds(timeout_flexion=600, timeout_preload=500, timeout_release=400)
    limit = {"free_flexion": th.timeout_flexion, "preload": th.timeout_preload, "release": th.timeout_release}[phase]
    n = limit + 10
    if phase == "release":  # pay out from far: x never reaches 0 (a drifted zero)
        stream = [(40 + k % 2, 10000 - k, Command.OPEN if k == 0 else Command.NONE) for k in range(n)]
    elif phase == "preload":  # the tension stays below the 2.5 N target (a low reading)
        stream = [(40 + k % 2, k, Command.PRELOAD if k == 0 else Command.NONE) for k in range(n)]
    else:  # free flexion that never meets anything, below the blank (no contact search), a live code
        stream = [(40 + k % 2, k % 400, Command.START if k == 0 else Command.NONE) for k in range(n)]
        stream = [(c, k // 2, cmd) for k, (c, _, cmd) in enumerate(stream)]
    outs = drive_both(machines(th), stream)
    hit = next(k for k, o in enumerate(outs) if o.state == State.FAULT)
    assert hit == limit and outs[hit].events == [(hit, Event.FAULT_TIMEOUT)] and outs[hit].duty == 0.0
    assert all(o.state != State.FAULT for o in outs[:hit])


def test_a_pause_stops_the_phase_clock():
    th = Thresholds(timeout_flexion=300)
    pair = machines(th)
    outs = []
    for k in range(720):
        cmd = Command.START if k == 0 else Command.NONE
        pause = 100 <= k < 500  # 400 ticks paused: more than the whole timeout
        o, c = (m.step(40 + k % 2, k // 2, k, cmd, pause) for m in pair)
        same(o, c)
        outs.append(o)
    hit = next(k for k, o in enumerate(outs) if o.state == State.FAULT)
    assert hit == 300 + 400  # 300 driven ticks, the pause not counted
    assert outs[hit].events == [(hit, Event.FAULT_TIMEOUT)]


# ----------------------------------------------------------------------------- the hand stops the grasp
class LockstepHand:
    """A HandGrasp device controller: the Python grasp layer drives (tripod grasp), the C one runs in lockstep on
    the same readings; both with stop_on_fault."""

    def __init__(self) -> None:
        self.log: List[tuple] = []

    def reset(self, calibration) -> None:
        g = GraspConfig(stop_on_fault=True)
        args = (list(tables().values()), calibration.pairs, calibration.metres_per_count, HAND_THRESHOLDS)
        self.py, self.fw = HandCoordinator(*args, grasp=g), FirmwareHandCoordinator(*args, grasp=g)
        self.log = []

    def __call__(self, r):
        cmd = HandCommand.GRASP_TRIPOD if not self.log else HandCommand.NONE
        o = self.py.grasp_step(r.codes, r.counts, r.tick, r.cmc_counts, cmd)
        c = self.fw.grasp_step(r.codes, r.counts, r.tick, r.cmc_counts, cmd)
        assert (c.phase, c.hand_events, c.commands) == (o.phase, o.hand_events, o.commands)
        for a, b in zip(o.hand.fingers, c.hand.fingers):
            same(a, b)
        assert np.float32(c.hand.cmc_duty).tobytes() == np.float32(o.hand.cmc_duty).tobytes()
        self.log.append((r.tick, o))
        return [float(f.duty) for f in o.hand.fingers], float(o.hand.cmc_duty)


@pytest.mark.parametrize("kind,channel,start_s,seconds", [
    ("sensor_dropout", "thumb_ip", 0.2, 0.3),  # during opposition: the fingers idle, the CMC turning
    ("tendon_snap", "index", 1.15, 1.3),  # the index closing (tripod: CLOSE from ~0.9 s)
])
def test_a_faulted_finger_stops_the_hand_grasp_in_python_and_c(kind, channel, start_s, seconds):
    ctrl = LockstepHand()
    env = gym.make("TendonHand/HandGrasp-v0", objects="cylinder_d70_rigid", device_controller=ctrl,
                   faults=(Fault(kind, channel, start_s),)).unwrapped
    try:
        env.reset(seed=3)
        for _ in range(int(round(seconds * env.control_hz))):
            env.step(np.zeros(12, dtype=np.float32))
    finally:
        env.close()
    i = CHANNELS.index(channel)
    ticks = [t for t, _ in ctrl.log]
    outs = [o for _, o in ctrl.log]
    onset = int(round(start_s * 1000))
    fault_k = next(k for k, o in enumerate(outs) if o.hand.fingers[i].state == State.FAULT)
    event, bound = EXPECT[kind]
    assert onset <= ticks[fault_k] <= onset + bound
    assert outs[fault_k].hand.fingers[i].events == [(ticks[fault_k], event)]
    assert State.FAULT not in [f.state for o in outs[:fault_k] for f in o.hand.fingers]
    # the same tick: FAULT_STOP naming the channel, every motor off, then STOP to the others, FAULT until STOP
    assert (ticks[fault_k], HandEvent.FAULT_STOP, i) in outs[fault_k].hand_events
    for o in outs[fault_k:]:
        assert o.phase == Phase.FAULT and all(f.duty == 0.0 for f in o.hand.fingers) and o.hand.cmc_duty == 0.0
        assert not o.cmc_enable or o is outs[fault_k]
    assert outs[fault_k + 1].commands == [Command.NONE if k == i else Command.STOP for k in range(5)]
    assert all(f.state == (State.FAULT if k == i else State.IDLE) for k, f in enumerate(outs[fault_k + 1].hand.fingers))
    if kind == "tendon_snap":
        assert outs[fault_k].phase == Phase.FAULT and outs[fault_k - 1].phase == Phase.CLOSE


def test_the_grasp_layer_in_fault_rejects_release_and_leaves_on_stop():
    pair = [cls(list(tables().values()), [(0.066, -1.0)] * 5, 4.5e-6, grasp=GraspConfig(stop_on_fault=True))
            for cls in (HandCoordinator, FirmwareHandCoordinator)]
    codes, counts = [200] * 5, [0] * 5
    script = {0: HandCommand.GRASP_POWER, 10: HandCommand.RELEASE, 12: HandCommand.STOP}
    for k in range(14):
        c = list(codes)
        if k == 5:
            c[2] = ADC_FAIL_CODE  # the ring finger's ADC read fails during opposition
        o, f = (h.grasp_step(c, counts, k, 0, script.get(k, HandCommand.NONE)) for h in pair)
        assert (o.phase, o.hand_events) == (f.phase, f.hand_events)
        if k == 5:
            assert o.phase == Phase.FAULT and (5, HandEvent.FAULT_STOP, 2) in o.hand_events
        if k == 10:
            assert o.phase == Phase.FAULT and o.hand_events == [(10, HandEvent.REJECTED, int(HandCommand.RELEASE))]
        if k == 12:
            assert o.phase == Phase.IDLE and o.hand_events == [(12, HandEvent.STOPPED, -1)]
    assert GraspConfig().stop_on_fault is False  # off by default: issue 9's go-on-without-the-channel rule
    # the env's dropout reading is the HAL's failure value, which the firmware's default reads as a dropout
    hal = (Path(__file__).resolve().parents[1] / "firmware_port" / "include" / "psf_hal.h").read_text()
    assert f"#define PSF_HAL_ADC_FAIL ({ADC_FAIL_CODE})" in hal and TH.adc_fail_code == ADC_FAIL_CODE


# ----------------------------------------------------------------------------- the option
def test_fault_options_are_checked_at_construction():
    chans = ("index", "middle", "ring", "little", "thumb_ip")
    assert check_faults(None, chans) == () and check_faults((), chans) == ()
    f = check_faults([{"kind": "encoder_jump", "channel": "ring", "start_s": 0.5, "value": -300}], chans)
    assert f == (Fault("encoder_jump", 2, 0.5, -300),)
    assert check_faults(Fault("tendon_slack", 4), chans)[0].value == 10.0e-3
    for bad, err in (([Fault("motor_stall", 5)], ValueError), ([Fault("motor_stall", "wrist")], ValueError),
                     ("motor_stall", TypeError), ([3], TypeError)):
        with pytest.raises(err):
            check_faults(bad, chans)
    for kw, err in ((dict(kind="melt"), ValueError), (dict(kind="adc_stuck", start_s=-1.0), ValueError),
                    (dict(kind="adc_stuck", start_s="1"), TypeError), (dict(kind="adc_stuck", value=3), ValueError),
                    (dict(kind="adc_saturated", value=1000), ValueError), (dict(kind="encoder_jump", value=0), ValueError),
                    (dict(kind="encoder_jump", value=1.5), TypeError), (dict(kind="tendon_slack", value=0.011), ValueError),
                    (dict(kind="tick_overrun", value=0), ValueError), (dict(kind="adc_stuck", channel=True), TypeError)):
        with pytest.raises(err):
            Fault(**kw)
    with pytest.raises(ValueError):
        gym.make("TendonHand/FingerBench-v1", faults=[Fault("adc_stuck", 1)])
    env = gym.make("TendonHand/FingerBench-v1")  # off by default: no fault keys, the readings untouched
    _, info = env.reset(seed=0)
    assert "faults" not in info and env.unwrapped._faults is None
    env.close()
