"""The hand coordinator's grasp layer (policies.coordinator.HandCoordinator.grasp_step) and its C twin
(firmware_port psf_hand_grasp_step): every phase transition on scripted hand streams, both grasp types,
the thumb, timeouts, faults, drops and release, then bit-for-bit parity on those streams, on random ones
and on a recorded trace read back from npz (the format the lead's HandGrasp recordings use).

The scripted streams come from a small closed-loop synthetic hand (:class:`ToyHand`): each channel's
spool turns at ``duty * speed`` encoder counts per tick, its tension is the channel's own free reference
(the table the state machine compares with) plus a linear object spring beyond a contact excursion, and
the CMC turns at ``duty * 1.38`` counts per tick (the worm's 1.2 rad/s at 1151.6 counts/rad). The
expected tick of each hand transition follows from the rules in the coordinator's docstring applied to
the CMC trace and to the fingers' own reports (e.g. ALL_CONTACT on the tick the last grasp channel
reports its contact, READY on the tick the last one enters HOLD or HALTED_SOFT).
"""

from __future__ import annotations

import dataclasses
import functools
import re
import shutil
import subprocess
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import pytest

from firmware_port.fsm import FirmwareHandCoordinator, c_grasp_config, grasp_config_from_c
from firmware_port._psf import ffi, lib
from policies.coordinator import (CMC_COUNTS_PER_DEG, HAND_THRESHOLDS, N, THUMB_IP, GraspConfig, GraspLog, GraspType,
                                  GraspTypeConfig, HandCommand, HandCoordinator, HandEvent, Phase,
                                  load_grasp_trace, replay_grasp)
from policies.reference_tables import channel_tables
from policies.state_machine import Command, Event, State, Thresholds

CAL = (0.066, -1.0)  # N per ADC code, N
MPC = 4.5e-6  # m of tendon per SEA encoder count
SPEED = 5.5  # counts/tick at full duty: 24.75 mm/s, a free finger's ~33 mm in 1.3 s (Table I)
LOADED_SPEED = 1.5  # counts/tick at full duty against an object: 6.75 mm/s
CMC_SPEED = 1.2 * 12 * 603 / (2 * np.pi) / 1000.0  # counts/tick at full duty (1.2 rad/s)
IMPLS = ["python", "firmware"]


@functools.lru_cache(maxsize=None)
def tabs():
    return tuple(channel_tables())


def make(impl: str, grasp: GraspConfig = GraspConfig(), th: Thresholds | Sequence[Thresholds] = Thresholds()):
    cls = HandCoordinator if impl == "python" else FirmwareHandCoordinator
    return cls(list(tabs()), [CAL] * N, MPC, th, cmc_gain=0.01, grasp=grasp)


@dataclasses.dataclass
class Obj:
    """An object spring on one channel: tension k (x - x_c) beyond the contact excursion x_c, up to x_slip
    (beyond it the object slips: the tension stops rising)."""

    x_c: float  # m
    k: float  # N/m
    x_slip: float = np.inf


class ToyHand:
    """Closed-loop synthetic hand (see the module docstring); ``sense()`` then ``act()`` once per tick."""

    def __init__(self, objects: Sequence[Optional[Obj]], cmc0: int = 0) -> None:
        self.objects = list(objects)
        self.pos = np.zeros(N)  # spool position [counts, float]
        self.cmc = float(cmc0)
        self.floor = np.zeros(N)  # the spool cannot open below this [counts]
        self.dropped = False
        self.bad_code: Dict[Tuple[int, int], int] = {}  # (tick, channel) -> forced ADC code
        self.tick = 0

    def tension(self, i: int, x: float) -> float:
        t = tabs()[i].t_free
        tf = float(np.interp(x, float(t.x0) + np.arange(t.values.size) * float(t.dx), t.values))
        o = self.objects[i]
        if o is None or self.dropped or x <= o.x_c:
            return tf
        return tf + o.k * (min(x, o.x_slip) - o.x_c)

    def sense(self) -> Tuple[np.ndarray, np.ndarray, int]:
        counts = np.floor(self.pos).astype(np.int64)
        codes = np.array([int(np.clip(np.round((self.tension(i, counts[i] * MPC) - CAL[1]) / CAL[0]), 1, 2046))
                          for i in range(N)])
        for (k, i), c in self.bad_code.items():
            if k == self.tick:
                codes[i] = c
        return codes, counts, int(np.floor(self.cmc + 0.5))

    def loaded(self, i: int) -> bool:
        o = self.objects[i]
        return o is not None and not self.dropped and self.pos[i] * MPC > o.x_c

    def act(self, duties: Sequence[float], cmc_duty: float) -> None:
        # against an object the motor runs near stall (LOADED_SPEED): the loading takes the ~1 s it takes on
        # the bench, so the rigidity evaluation sees its 80-sample slopes before the 20 N budget is spent
        speed = np.array([LOADED_SPEED if self.loaded(i) else SPEED for i in range(N)])
        self.pos = np.maximum(self.pos + np.asarray(duties, dtype=np.float64) * speed, self.floor)
        self.cmc = min(max(self.cmc + float(cmc_duty) * CMC_SPEED, 0.0), 100 * CMC_COUNTS_PER_DEG)
        self.tick += 1


Host = Callable[[int, object], HandCommand]  # (tick, last output or None) -> command


@dataclasses.dataclass
class Run:
    """One closed-loop run: the inputs (a replayable trace) and what the coordinator gave each tick."""

    codes: np.ndarray
    counts: np.ndarray
    cmc: np.ndarray
    command: np.ndarray
    outs: list

    def hand_events(self) -> List[Tuple[int, HandEvent, int]]:
        return [e for o in self.outs for e in o.hand_events]

    def tick_of(self, event: HandEvent, arg: Optional[int] = None) -> Optional[int]:
        return next((t for t, e, a in self.hand_events() if e == event and (arg is None or a == arg)), None)

    def finger_report_tick(self, channel: int, events: Sequence[Event], after: int = 0) -> Optional[int]:
        """The tick whose output carries the channel's first such event (the report, not its dated tick)."""
        return next((k for k, o in enumerate(self.outs) if k >= after and any(
            c == channel and e in events for c, _, e in o.hand.events)), None)

    def state_entry_tick(self, channel: int, states: Sequence[State], after: int = 0) -> Optional[int]:
        return next((k for k, o in enumerate(self.outs) if k >= after and o.hand.fingers[channel].state in states),
                    None)

    def phases(self) -> np.ndarray:
        return np.array([int(o.phase) for o in self.outs])


def run(hand, plant: ToyHand, ticks: int, host: Host) -> Run:
    codes, counts, cmc, command, outs = [], [], [], [], []
    last = None
    for k in range(ticks):
        c, n, m = plant.sense()
        cmd = host(k, last)
        last = hand.grasp_step(c, n, k, m, cmd)
        plant.act([f.duty for f in last.hand.fingers], last.hand.cmc_duty)
        codes.append(c), counts.append(n), cmc.append(m), command.append(int(cmd)), outs.append(last)
    return Run(np.array(codes), np.array(counts), np.array(cmc), np.array(command), outs)


def script(cmds: Dict[int, HandCommand], lift_after: Optional[int] = None, drop: Optional[Tuple[ToyHand, int]] = None,
           release_after: Optional[int] = None) -> Host:
    """A host: the commands at fixed ticks; LIFTED ``lift_after`` ticks after the tick whose output raised
    ``lift`` (RELEASE ``release_after`` ticks after it); optionally the object dropped (``plant.dropped``)
    a given number of ticks after the tick HOLDING began."""
    state = {"lift_tick": None, "hold_tick": None}

    def host(k: int, last) -> HandCommand:
        if last is not None:  # the output of tick k - 1
            if last.lift and state["lift_tick"] is None:
                state["lift_tick"] = k - 1
            if last.phase == Phase.HOLDING and state["hold_tick"] is None:
                state["hold_tick"] = k - 1
        if drop is not None and state["hold_tick"] is not None and k == state["hold_tick"] + drop[1]:
            drop[0].dropped = True
        if state["lift_tick"] is not None:
            if lift_after is not None and k == state["lift_tick"] + lift_after:
                return HandCommand.LIFTED
            if release_after is not None and k == state["lift_tick"] + release_after:
                return HandCommand.RELEASE
        return cmds.get(k, HandCommand.NONE)
    return host


RIGID, SOFT = 5000.0, 3000.0  # N/m: local slopes above S_rigid 4.15 N/mm, and between S_load 2 and S_rigid
POWER_RIGID = [Obj(10e-3, RIGID), Obj(9e-3, RIGID), Obj(11e-3, RIGID), Obj(12e-3, RIGID), Obj(7e-3, RIGID)]


# ----------------------------------------------------------------------------- configuration
def test_default_grasp_config_is_the_c_default_and_its_targets_are_the_stated_angles():
    c = ffi.new("psf_grasp_config_t *")
    lib.psf_grasp_config_default(c)
    g = GraspConfig()
    assert grasp_config_from_c(c) == g
    assert CMC_COUNTS_PER_DEG == pytest.approx(12 * 603 / 360)  # 12 CPR encoder, 603:1 worm (paper II-B)
    assert g.power.cmc_target == round(95 * CMC_COUNTS_PER_DEG)
    assert g.tripod.cmc_target == round(60 * CMC_COUNTS_PER_DEG)
    assert g.power.channels == tuple(range(N)) and g.tripod.channels == (0, 1, THUMB_IP) and THUMB_IP == 4
    assert g.tripod.mask == 0b10011


@pytest.mark.parametrize("bad", [dict(power=GraspTypeConfig(1000, (0, 1), 2)),  # no thumb
                                 dict(tripod=GraspTypeConfig(1000, (0, 4), 3)),  # min above the channels
                                 dict(cmc_dwell=0), dict(close_timeout=0), dict(cmc_tolerance=-1)])
def test_invalid_grasp_configs_are_refused_by_both(bad):
    with pytest.raises(ValueError):
        GraspConfig(**bad)
    good = GraspConfig()
    c = c_grasp_config(good)
    h = make("firmware")
    for k, v in bad.items():  # the same values written straight into the C struct
        if isinstance(v, GraspTypeConfig):
            t = c.type[0 if k == "power" else 1]
            t.cmc_target, t.channels, t.min_channels = v.cmc_target, v.mask, v.min_channels
        else:
            setattr(c, k, v)
    assert lib.psf_hand_set_grasp_config(h._h, c) == {  # psf_cfg_t: one code per rule
        "power": lib.PSF_CFG_GRASP_CHANNELS, "tripod": lib.PSF_CFG_GRASP_MIN_CHANNELS, "cmc_dwell": lib.PSF_CFG_GRASP_DWELL,
        "close_timeout": lib.PSF_CFG_GRASP_TIMEOUT, "cmc_tolerance": lib.PSF_CFG_GRASP_TOLERANCE}[next(iter(bad))]
    assert grasp_config_from_c(h._h.grasp.cfg) == good  # left as it was


# ----------------------------------------------------------------------------- OPPOSE
@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize("grasp", [GraspType.POWER, GraspType.TRIPOD])
def test_oppose_ends_dwell_ticks_after_the_cmc_enters_its_tolerance_and_starts_only_the_grasps_channels(impl, grasp):
    g = GraspConfig()
    hand = make(impl, g)
    target = g.of(grasp).cmc_target
    rate, t0 = 7, 30  # scripted CMC: 7 counts/tick from tick 30, stopping at the target
    cmc = np.minimum(np.maximum(np.arange(600) - t0, 0) * rate, target)
    enters = int(np.argmax(np.abs(cmc - target) <= g.cmc_tolerance))
    codes, counts = np.full(N, 100), np.zeros(N, dtype=np.int64)
    cmd = HandCommand.GRASP_POWER if grasp == GraspType.POWER else HandCommand.GRASP_TRIPOD
    outs = [hand.grasp_step(codes, counts, k, int(cmc[k]), cmd if k == 5 else HandCommand.NONE) for k in range(600)]
    ev = [(t, e, a) for o in outs for t, e, a in o.hand_events]
    assert ev[0] == (5, HandEvent.GRASP_STARTED, int(grasp))
    done = enters + g.cmc_dwell - 1
    assert ev[1] == (done, HandEvent.OPPOSED, -1)
    assert all(o.phase == Phase.OPPOSE for o in outs[5:done]) and outs[done].phase == Phase.CLOSE
    chans = g.of(grasp).channels
    assert outs[done].commands == [Command.START if i in chans else Command.STOP for i in range(N)]
    assert {c for c, t, e in outs[done].hand.events if e == Event.STARTED and t == done} == set(chans)
    # CMC position loop during OPPOSE: clip(gain (target - counts), -1, 1) in float32; off in IDLE
    for k in (6, 100, enters):
        want = np.float32(np.clip(np.float32(0.01) * (np.float32(target) - np.float32(cmc[k])), -1, 1))
        assert outs[k].hand.cmc_duty == want and outs[k].cmc_target == target and outs[k].cmc_enable
    assert outs[0].hand.cmc_duty == 0.0 and not outs[0].cmc_enable
    assert not any(o.lift for o in outs)


@pytest.mark.parametrize("impl", IMPLS)
def test_oppose_times_out_on_a_stalled_cmc_and_releases(impl):
    g = GraspConfig(oppose_timeout=400)
    hand = make(impl, g)
    codes, counts = np.full(N, 100), np.zeros(N, dtype=np.int64)
    outs = [hand.grasp_step(codes, counts, k, 3, HandCommand.GRASP_TRIPOD if k == 10 else HandCommand.NONE)
            for k in range(500)]
    ev = [(t, e) for o in outs for t, e, _ in o.hand_events]
    # fingers at zero excursion: OPEN sends them RELEASE -> IDLE within the tick, the CMC (3 counts) is open
    assert ev == [(10, HandEvent.GRASP_STARTED), (410, HandEvent.OPPOSE_TIMEOUT), (410, HandEvent.RELEASED)]
    assert outs[410].commands == [Command.OPEN] * N and outs[410].phase == Phase.IDLE
    assert all(f.state == State.IDLE for o in outs for f in o.hand.fingers)  # no finger ever started


# ----------------------------------------------------------------------------- full sequences
@pytest.mark.parametrize("impl", IMPLS)
def test_power_grasp_on_a_rigid_object_opposes_closes_loads_lifts_holds_detects_the_drop_and_releases(impl):
    plant = ToyHand(POWER_RIGID)
    hand = make(impl)
    r = run(hand, plant, 5500, script({20: HandCommand.GRASP_POWER}, lift_after=100, drop=(plant, 300)))
    g = GraspConfig()
    # OPPOSE: the CMC's first tick within tolerance, then the dwell
    within = [k for k in range(20, len(r.cmc)) if abs(r.cmc[k] - g.power.cmc_target) <= g.cmc_tolerance]
    opposed = r.tick_of(HandEvent.OPPOSED)
    assert opposed == within[0] + g.cmc_dwell - 1 and within[:g.cmc_dwell] == list(range(within[0], opposed + 1))
    # CLOSE: the contact-pause (the first finger to report waits), ALL_CONTACT with the last report
    reports = [r.finger_report_tick(i, (Event.PROXIMAL_CONTACT, Event.DISTAL_CONTACT), opposed) for i in range(N)]
    assert all(t is not None for t in reports)
    first = int(np.argmin(reports))
    assert r.tick_of(HandEvent.ALL_CONTACT) == max(reports)
    assert all(r.outs[k].hand.pause[first] for k in range(reports[first] + 1, max(reports) + 1))
    # LOAD: every finger reads rigid and loads to the target; READY when the last enters HOLD
    assert all(r.finger_report_tick(i, (Event.RIGID,)) is not None for i in range(N))
    holds = [r.state_entry_tick(i, (State.HOLD,), opposed) for i in range(N)]
    ready = r.tick_of(HandEvent.READY)
    assert ready == max(holds) and r.outs[ready].lift and not r.outs[ready - 1].lift
    assert r.outs[ready].cmc_target == g.power.cmc_target
    # the host lifts, confirms: HOLDING; the object drops: DROPPED on the second SUPPORT_LOST report
    assert r.tick_of(HandEvent.LIFT_CONFIRMED) == ready + 100
    lost = sorted(t for t in (r.finger_report_tick(i, (Event.SUPPORT_LOST,), ready + 100) for i in range(N))
                  if t is not None)
    assert len(lost) >= 2
    dropped = r.tick_of(HandEvent.DROPPED)
    assert dropped == lost[1]
    # RELEASE: OPEN to all on the next tick, CMC back to 0; IDLE when every finger is IDLE and the CMC open
    assert r.outs[dropped].phase == Phase.RELEASE and r.outs[dropped + 1].commands == [Command.OPEN] * N
    released = r.tick_of(HandEvent.RELEASED)
    last_idle = max(r.state_entry_tick(i, (State.IDLE,), dropped + 1) for i in range(N))
    cmc_open = next(k for k in range(dropped, len(r.cmc)) if abs(r.cmc[k]) <= g.cmc_tolerance)
    assert released == max(last_idle, cmc_open)
    assert r.outs[released].phase == Phase.IDLE and r.outs[released].grasp == GraspType.NONE
    assert [e for _, e, _ in r.hand_events()] == [
        HandEvent.GRASP_STARTED, HandEvent.OPPOSED, HandEvent.ALL_CONTACT, HandEvent.READY, HandEvent.LIFT_CONFIRMED,
        HandEvent.DROPPED, HandEvent.RELEASED]
    ph = r.phases()
    assert [p for k, p in enumerate(ph) if k == 0 or ph[k - 1] != p] == [
        Phase.IDLE, Phase.OPPOSE, Phase.CLOSE, Phase.LOAD, Phase.READY,
                                       Phase.HOLDING, Phase.RELEASE, Phase.IDLE]


@pytest.mark.parametrize("impl", IMPLS)
def test_tripod_on_a_soft_object_halts_the_fingers_soft_holds_the_thumb_and_leaves_the_others_open(impl):
    objs = [Obj(10e-3, SOFT), Obj(9e-3, SOFT), Obj(10e-3, RIGID), Obj(10e-3, RIGID), Obj(7e-3, RIGID)]
    plant = ToyHand(objs)  # ring and little would touch something, but they are not in the tripod
    hand = make(impl)
    r = run(hand, plant, 4500, script({0: HandCommand.GRASP_TRIPOD}, release_after=400))
    opposed = r.tick_of(HandEvent.OPPOSED)
    assert r.outs[opposed].commands == [Command.START, Command.START, Command.STOP, Command.STOP, Command.START]
    ready = r.tick_of(HandEvent.READY)
    for i in (2, 3):
        assert all(o.hand.fingers[i].state == State.IDLE and o.hand.fingers[i].duty == 0.0 for o in r.outs[:ready])
    for i in (0, 1):
        assert r.finger_report_tick(i, (Event.SOFT,)) is not None and r.finger_report_tick(i, (Event.RIGID,)) is None
    assert r.finger_report_tick(THUMB_IP, (Event.RIGID,)) is not None
    ends = [r.state_entry_tick(0, (State.HALTED_SOFT,)), r.state_entry_tick(1, (State.HALTED_SOFT,)),
            r.state_entry_tick(THUMB_IP, (State.HOLD,))]
    assert ready == max(ends)
    assert all(o.phase == Phase.READY and o.lift for o in r.outs[ready:ready + 400])  # waits for the host
    assert r.outs[ready].cmc_target == GraspConfig().tripod.cmc_target
    assert r.outs[ready + 400].phase == Phase.RELEASE and r.outs[ready + 400].commands == [Command.OPEN] * N
    assert r.tick_of(HandEvent.RELEASED) > ready + 400


@pytest.mark.parametrize("impl", IMPLS)
def test_release_ends_when_the_fingers_are_open_and_the_cmc_is_back(impl):
    plant = ToyHand(POWER_RIGID)
    hand = make(impl)
    r = run(hand, plant, 5500, script({0: HandCommand.GRASP_POWER}, release_after=10))
    rel = r.tick_of(HandEvent.READY) + 10
    assert r.outs[rel - 1].phase == Phase.READY and r.outs[rel].phase == Phase.RELEASE
    released = r.tick_of(HandEvent.RELEASED)
    fingers_open = max(r.finger_report_tick(i, (Event.RELEASED,), rel) for i in range(N))
    cmc_open = next(k for k in range(rel, len(r.cmc)) if abs(r.cmc[k]) <= GraspConfig().cmc_tolerance)
    assert released == max(fingers_open, cmc_open)
    assert all(o.hand.cmc_duty <= 0 for o in r.outs[rel:released + 1])  # the loop turns the thumb back
    assert not r.outs[released + 1].cmc_enable and r.outs[released + 1].hand.cmc_duty == 0.0


# ----------------------------------------------------------------------------- faults
@pytest.mark.parametrize("impl", IMPLS)
def test_tripod_goes_on_without_a_faulted_index_and_power_aborts_when_the_thumb_faults(impl):
    # tripod, min 2: the index's potentiometer reads 0 during CLOSE; middle + thumb finish the grasp
    base = run(make(impl), ToyHand(POWER_RIGID), 1500, script({0: HandCommand.GRASP_TRIPOD}))
    k = base.tick_of(HandEvent.OPPOSED) + 100
    plant = ToyHand(POWER_RIGID)
    plant.bad_code[(k, 0)] = 0
    r = run(make(impl), plant, 4000, script({0: HandCommand.GRASP_TRIPOD}))
    assert r.outs[k].phase == Phase.CLOSE
    assert r.tick_of(HandEvent.CHANNEL_LOST, 0) == k and r.outs[k].hand.fingers[0].state == State.FAULT
    assert r.tick_of(HandEvent.ABORTED) is None
    ready = r.tick_of(HandEvent.READY)
    assert ready == max(r.state_entry_tick(i, (State.HOLD,)) for i in (1, THUMB_IP))
    # power: the thumb faults in LOAD: nothing opposes the fingers: abort, OPEN on the next tick
    plant = ToyHand(POWER_RIGID)
    hand = make(impl)
    r = run(hand, plant, 2500, script({0: HandCommand.GRASP_POWER}))
    load = r.tick_of(HandEvent.ALL_CONTACT)
    assert load is not None
    plant2 = ToyHand(POWER_RIGID)
    plant2.bad_code[(load + 5, THUMB_IP)] = 2047
    r = run(make(impl), plant2, 5000, script({0: HandCommand.GRASP_POWER}))
    assert [(t, e, a) for t, e, a in r.hand_events() if t == load + 5] == [
        (load + 5, HandEvent.CHANNEL_LOST, THUMB_IP), (load + 5, HandEvent.ABORTED, -1)]
    assert r.outs[load + 5].phase == Phase.RELEASE and r.outs[load + 6].commands == [Command.OPEN] * N
    assert r.outs[load + 6].hand.fingers[THUMB_IP].state == State.FAULT  # OPEN leaves a FAULT in FAULT
    released = r.tick_of(HandEvent.RELEASED)
    assert released is not None and r.outs[released].hand.fingers[THUMB_IP].state == State.FAULT


@pytest.mark.parametrize("impl", IMPLS)
def test_power_goes_on_with_three_channels_and_aborts_below(impl):
    base = run(make(impl), ToyHand(POWER_RIGID), 1500, script({0: HandCommand.GRASP_POWER}))
    k = base.tick_of(HandEvent.OPPOSED) + 100
    plant = ToyHand(POWER_RIGID)
    plant.bad_code.update({(k, 2): 0, (k, 3): 0})  # ring and little: 3 channels remain, min 3
    r = run(make(impl), plant, 3500, script({0: HandCommand.GRASP_POWER}))
    assert r.tick_of(HandEvent.CHANNEL_LOST, 2) == r.tick_of(HandEvent.CHANNEL_LOST, 3) == k
    assert r.tick_of(HandEvent.ABORTED) is None
    assert r.tick_of(HandEvent.READY) == max(r.state_entry_tick(i, (State.HOLD,)) for i in (0, 1, THUMB_IP))
    plant = ToyHand(POWER_RIGID)
    plant.bad_code.update({(k, 2): 0, (k, 3): 0, (k + 1, 1): 0})
    r = run(make(impl), plant, k + 10, script({0: HandCommand.GRASP_POWER}))
    assert r.tick_of(HandEvent.ABORTED) == r.tick_of(HandEvent.CHANNEL_LOST, 1) == k + 1


@pytest.mark.parametrize("impl", IMPLS)
def test_a_finger_that_halts_unstable_is_lost_and_a_fault_after_the_lift_opens_nothing(impl):
    # the middle finger's object slips 3 mm past its contact: the local slope collapses -> HALTED_UNSTABLE
    objs = list(POWER_RIGID)
    objs[1] = Obj(9e-3, RIGID, x_slip=12e-3)
    plant = ToyHand(objs)
    r = run(make(impl), plant, 3500, script({0: HandCommand.GRASP_POWER}, lift_after=50))
    unstable = r.state_entry_tick(1, (State.HALTED_UNSTABLE,))
    assert unstable is not None and r.tick_of(HandEvent.CHANNEL_LOST, 1) == unstable
    ready = r.tick_of(HandEvent.READY)
    assert ready == max(r.state_entry_tick(i, (State.HOLD,)) for i in (0, 2, 3, 4))
    # after the lift a fault is reported and the grasp holds on
    plant = ToyHand(POWER_RIGID)
    hand = make(impl)
    first = run(hand, ToyHand(POWER_RIGID), 3500, script({0: HandCommand.GRASP_POWER}, lift_after=50))
    held = first.tick_of(HandEvent.LIFT_CONFIRMED)
    plant.bad_code.update({(held + 10, k): 0 for k in range(4)})  # four channels fault while HOLDING
    r = run(make(impl), plant, held + 200, script({0: HandCommand.GRASP_POWER}, lift_after=50))
    assert [e for t, e, _ in r.hand_events() if t == held + 10] == [HandEvent.CHANNEL_LOST] * 4
    assert all(o.phase == Phase.HOLDING for o in r.outs[held:])


# ----------------------------------------------------------------------------- timeouts
@pytest.mark.parametrize("impl", IMPLS)
def test_close_times_out_when_a_channel_never_touches(impl):
    objs = list(POWER_RIGID)
    objs[3] = None  # nothing under the little finger: it flexes freely on its reference
    g = GraspConfig(close_timeout=1200)
    r = run(make(impl, g), ToyHand(objs), 3000, script({0: HandCommand.GRASP_POWER}))
    opposed = r.tick_of(HandEvent.OPPOSED)
    assert r.tick_of(HandEvent.CLOSE_TIMEOUT) == opposed + 1200 and r.tick_of(HandEvent.ALL_CONTACT) is None
    assert r.outs[opposed + 1201].commands == [Command.OPEN] * N


@pytest.mark.parametrize("impl", IMPLS)
def test_load_times_out_and_release_times_out_on_a_stuck_spool(impl):
    g = GraspConfig(load_timeout=100, release_timeout=500)
    plant = ToyHand(POWER_RIGID)
    base = script({0: HandCommand.GRASP_POWER})

    def host(k, last):
        if last is not None and last.phase == Phase.LOAD and plant.floor[2] == 0.0:
            plant.floor[2] = plant.pos[2]  # the ring finger's spool jams: it will not pay out any more
        return base(k, last)
    r = run(make(impl, g), plant, 3500, host)
    load = r.tick_of(HandEvent.ALL_CONTACT)
    # rigid loading to 40 N takes ~300 ticks at 5 N/mm: the 100-tick budget runs out first
    assert r.tick_of(HandEvent.LOAD_TIMEOUT) == load + 100 and r.tick_of(HandEvent.READY) is None
    assert r.outs[load + 100].phase == Phase.RELEASE and r.outs[load + 101].commands == [Command.OPEN] * N
    timeout = r.tick_of(HandEvent.RELEASE_TIMEOUT)
    assert timeout == load + 100 + 500 and r.outs[timeout].phase == Phase.IDLE
    assert r.outs[timeout - 1].hand.fingers[2].state == State.RELEASE  # still driving open against the jam
    assert r.outs[timeout + 1].commands == [Command.STOP] * N
    assert all(f.state == State.IDLE and f.duty == 0.0 for f in r.outs[timeout + 1].hand.fingers)
    assert r.tick_of(HandEvent.RELEASED) is None


# ----------------------------------------------------------------------------- commands
@pytest.mark.parametrize("impl", IMPLS)
def test_commands_out_of_phase_are_rejected_and_stop_switches_everything_off_at_once(impl):
    plant = ToyHand(POWER_RIGID)
    r = run(make(impl), plant, 1300, script({3: HandCommand.LIFTED, 10: HandCommand.GRASP_TRIPOD,
                                              11: HandCommand.GRASP_POWER, 1200: HandCommand.STOP}))
    ev = r.hand_events()
    assert ev[0] == (3, HandEvent.REJECTED, int(HandCommand.LIFTED))
    assert ev[1] == (10, HandEvent.GRASP_STARTED, int(GraspType.TRIPOD))
    assert ev[2] == (11, HandEvent.REJECTED, int(HandCommand.GRASP_POWER))
    assert (1200, HandEvent.STOPPED, -1) in ev
    o = r.outs[1200]
    assert o.phase == Phase.IDLE and o.commands == [Command.STOP] * N and not o.cmc_enable
    assert all(f.state == State.IDLE and f.duty == 0.0 for f in o.hand.fingers) and o.hand.cmc_duty == 0.0


# ----------------------------------------------------------------------------- per-channel thresholds
@pytest.mark.parametrize("impl", IMPLS)
def test_each_channel_reads_rigid_or_soft_on_its_own_thresholds(impl):
    # index on a 3.6 N/mm spring: its 80-sample slopes reach 4.40 N/mm with one S_rigid of 4.15 (rigid), stay
    # at <= 4.16 before the 20 N budget with the fingers' 4.37 (soft); the thumb's steep reference keeps
    # its slopes at ~7.7 N/mm: rigid unless its own S_rigid is raised above them
    objs = [Obj(10e-3, 3600.0), Obj(9e-3, RIGID), None, None, Obj(7e-3, RIGID)]
    kinds = {}
    thumb_high = tuple(dataclasses.replace(t, s_rigid=9000.0) if i == THUMB_IP else t
                       for i, t in enumerate(HAND_THRESHOLDS))
    for name, th in (("one", Thresholds()), ("hand", HAND_THRESHOLDS), ("thumb_high", thumb_high)):
        r = run(make(impl, th=th), ToyHand(objs), 3500, script({0: HandCommand.GRASP_TRIPOD}))
        kinds[name] = {i: e for o in r.outs for i, _, e in o.hand.events if e in (Event.RIGID, Event.SOFT)}
        assert r.tick_of(HandEvent.READY) is not None
    assert kinds["one"] == {0: Event.RIGID, 1: Event.RIGID, THUMB_IP: Event.RIGID}
    assert kinds["hand"] == {0: Event.SOFT, 1: Event.RIGID, THUMB_IP: Event.RIGID}
    assert kinds["thumb_high"] == {0: Event.SOFT, 1: Event.RIGID, THUMB_IP: Event.SOFT}
    assert [t.s_rigid for t in HAND_THRESHOLDS] == [4370.0] * 4 + [4150.0]


def test_per_channel_thresholds_that_do_not_fit_the_buffers_are_refused_by_the_c_port():
    th = list(HAND_THRESHOLDS)
    th[3] = Thresholds(window=65)
    with pytest.raises(ValueError):
        make("firmware", th=tuple(th))
    assert lib.psf_hand_set_thresholds(make("firmware")._h, 5, ffi.new("psf_thresholds_t *")) == -1


# ----------------------------------------------------------------------------- parity
def assert_same(a: GraspLog, b: GraspLog) -> None:
    assert a.hand_events == b.hand_events
    assert a.finger_events == b.finger_events
    for name in ("phase", "lift", "states", "pause", "commands", "est_ticks"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.duty.view(np.int32), b.duty.view(np.int32))  # float32 bits
    assert np.array_equal(a.cmc_duty.view(np.int32), b.cmc_duty.view(np.int32))
    assert np.array_equal(a.estimates.view(np.int32), b.estimates.view(np.int32))


def scripted_runs():
    """The scripted scenarios above as replayable traces (recorded from the Python coordinator)."""
    out = {}
    plant = ToyHand(POWER_RIGID)
    out["power_rigid_drop"] = run(make("python"), plant, 5500,
                                  script({20: HandCommand.GRASP_POWER}, lift_after=100, drop=(plant, 300)))
    objs = [Obj(10e-3, SOFT), Obj(9e-3, SOFT), Obj(10e-3, RIGID), Obj(10e-3, RIGID), Obj(7e-3, SOFT)]
    out["tripod_soft_release"] = run(make("python"), ToyHand(objs), 4000,
                                     script({0: HandCommand.GRASP_TRIPOD, 2800: HandCommand.RELEASE}))
    objs = list(POWER_RIGID)
    objs[1] = Obj(9e-3, RIGID, x_slip=12e-3)
    plant = ToyHand(objs)
    plant.bad_code[(1500, 3)] = 0
    out["power_unstable_fault"] = run(make("python"), plant, 3500, script({0: HandCommand.GRASP_POWER}, lift_after=50))
    plant = ToyHand(POWER_RIGID)
    plant.bad_code[(1000, THUMB_IP)] = 2047
    out["power_thumb_abort"] = run(make("python"), plant, 3000, script({0: HandCommand.GRASP_POWER}))
    return out


@functools.lru_cache(maxsize=None)
def scripted_traces():
    return {k: (r.codes, r.counts, r.cmc, r.command) for k, r in scripted_runs().items()}


@pytest.mark.parametrize("name", ["power_rigid_drop", "tripod_soft_release", "power_unstable_fault",
                                  "power_thumb_abort"])
def test_scripted_hand_streams_give_the_same_bits_on_both(name):
    codes, counts, cmc, command = scripted_traces()[name]
    py = replay_grasp(make("python"), codes, counts, cmc, command)
    fw = replay_grasp(make("firmware"), codes, counts, cmc, command)
    assert_same(py, fw)
    assert len(py.hand_events) >= 4


def test_a_recorded_trace_in_npz_replays_through_the_same_function(tmp_path):
    codes, counts, cmc, command = scripted_traces()["power_rigid_drop"]
    path = tmp_path / "hand_trace.npz"
    np.savez(path, codes=codes.astype(np.int32), counts=counts.astype(np.int32), cmc_counts=cmc.astype(np.int32),
             command=command.astype(np.int8))
    tr = load_grasp_trace(path)
    assert np.array_equal(tr["ticks"], np.arange(codes.shape[0]))
    py = replay_grasp(make("python"), tr["codes"], tr["counts"], tr["cmc_counts"], tr["command"], tr["ticks"])
    fw = replay_grasp(make("firmware"), tr["codes"], tr["counts"], tr["cmc_counts"], tr["command"], tr["ticks"])
    assert_same(py, fw)
    # the replay is the closed-loop run it was recorded from
    ref = scripted_runs()["power_rigid_drop"]
    assert py.hand_events == [(t, int(e), a) for t, e, a in ref.hand_events()]


def random_stream(rng: np.random.Generator, n: int) -> Tuple[np.ndarray, ...]:
    """Open-loop noise: each channel on its own free reference with random object springs, speed changes,
    tension steps (drops), odd codes, encoder jumps; a CMC random walk that passes the targets; random
    host commands (every kind, in and out of phase)."""
    codes = np.zeros((n, N), dtype=np.int64)
    counts = np.zeros((n, N), dtype=np.int64)
    for i in range(N):
        t = tabs()[i].t_free
        speed = np.repeat(rng.choice([5.5, 5.5, 2.0, 0.0, -5.5], size=n // 200 + 1), 200)[:n]
        c = np.floor(np.maximum(np.cumsum(speed + rng.normal(0, 0.4, n)), -50)).astype(np.int64)
        x = c * MPC
        tt = np.interp(x, float(t.x0) + np.arange(t.values.size) * float(t.dx), t.values)
        for _ in range(rng.integers(0, 3)):
            tt = tt + rng.choice([1500.0, 3000.0, 5000.0]) * np.maximum(0.0, x - rng.uniform(5e-3, 14e-3))
        tt = tt * np.repeat(rng.choice([1.0, 1.0, 1.0, 0.1], size=n // 300 + 1), 300)[:n]
        k = np.clip(np.round((tt - CAL[1]) / CAL[0] + rng.normal(0, rng.uniform(0.2, 2.0), n)), 1, 2046)
        for _ in range(rng.integers(0, 2)):
            k[rng.integers(0, n)] = rng.choice([0, 2047])
        if rng.random() < 0.2:
            c[rng.integers(0, n):] += int(rng.choice([60, -60]))
        codes[:, i], counts[:, i] = k, c
    cmc = np.zeros(n, dtype=np.int64)  # toward a goal (open, a target, anywhere) at 8 counts/tick, with jitter
    pos = 0
    for k in range(n):
        if k % 300 == 0:
            goal = int(rng.choice([0, 0, GraspConfig().tripod.cmc_target, GraspConfig().power.cmc_target, 100,
                                   int(rng.integers(0, 2010))]))
        pos += int(np.clip(goal - pos, -8, 8)) + int(rng.integers(-1, 2))
        cmc[k] = pos
    command = np.zeros(n, dtype=np.int64)
    for k in rng.integers(0, n, size=rng.integers(3, 12)):
        command[k] = int(rng.choice(list(HandCommand)))
    command[0] = int(rng.choice([HandCommand.GRASP_POWER, HandCommand.GRASP_TRIPOD]))
    return codes, counts, cmc, command


RANDOM_CONFIGS = [GraspConfig(), GraspConfig(cmc_tolerance=200, cmc_dwell=1, oppose_timeout=300, close_timeout=400,
                                             load_timeout=300, release_timeout=200, drop_count=1),
                  GraspConfig(power=GraspTypeConfig(100, (1, 2, 4), 1), tripod=GraspTypeConfig(50, (4,), 1),
                              cmc_tolerance=400, cmc_dwell=5, close_timeout=900, drop_count=5)]


@pytest.mark.parametrize("seed", range(12))
def test_random_hand_streams_give_the_same_bits_on_both(seed):
    rng = np.random.default_rng(seed)
    codes, counts, cmc, command = random_stream(rng, int(rng.integers(1500, 3000)))
    g = RANDOM_CONFIGS[seed % 3]
    th = [Thresholds(), Thresholds(window=2, type_delay=1, slope_window=1, hold_settle=0, dist_persist=1),
          HAND_THRESHOLDS,
          tuple(Thresholds(r_prox=0.2 + 0.1 * i, s_rigid=3000.0 + 500 * i) for i in range(N))][seed % 4]
    py = replay_grasp(make("python", g, th), codes, counts, cmc, command)
    fw = replay_grasp(make("firmware", g, th), codes, counts, cmc, command)
    assert_same(py, fw)


def test_random_streams_reach_most_hand_events_so_the_parity_test_is_not_vacuous():
    seen = set()
    for seed in range(12):
        rng = np.random.default_rng(seed)
        codes, counts, cmc, command = random_stream(rng, int(rng.integers(1500, 3000)))
        g = RANDOM_CONFIGS[seed % 3]
        th = [Thresholds(), Thresholds(window=2, type_delay=1, slope_window=1, hold_settle=0, dist_persist=1)][seed % 2]
        seen |= {e for _, e, _ in replay_grasp(make("python", g, th), codes, counts, cmc, command).hand_events}
    assert {HandEvent.GRASP_STARTED, HandEvent.OPPOSED, HandEvent.ALL_CONTACT, HandEvent.CHANNEL_LOST,
            HandEvent.ABORTED, HandEvent.REJECTED, HandEvent.STOPPED, HandEvent.RELEASED} <= seen, seen


# ----------------------------------------------------------------------------- sanitizers
FW = Path(__file__).resolve().parents[1] / "firmware_port"
# a closed-loop random hand on the C core alone: spools and CMC follow the duties, contacts past a per-channel
# excursion, rare broken-wire codes, random hand commands; short timeouts so that every phase comes round
GRASP_DRIVER = r"""#include <stdio.h>
#include <stdlib.h>
#include "psf_fw.h"
static uint32_t s = 12345u;
static uint32_t rnd(void) { s = s * 1664525u + 1013904223u; return s >> 8; }
int main(void)
{
    static psf_hand_t h;
    static psf_grasp_out_t out;
    static const psf_thresholds_t TH = PSF_THRESHOLDS_DEFAULTS;
    psf_hand_config_t cfg;
    psf_grasp_in_t in;
    psf_grasp_config_t g;
    int32_t i, k, r, pos[5] = {0}, cmc = 0;
    unsigned long evs = 0, phases[7] = {0};
    for (i = 0; i < 5; ++i) {
        cfg.tab[i] = psf_tables_channel(i);
        cfg.cal_slope[i] = 0.066f;
        cfg.cal_intercept[i] = -1.0f;
    }
    cfg.th = &TH; cfg.metres_per_count = 4.5e-6f; cfg.cmc_gain = 0.01f; cfg.cmc_max_duty = 1.0f;
    if (psf_hand_init(&h, &cfg) != 0) return 1;
    psf_grasp_config_default(&g);
    g.oppose_timeout = 300; g.close_timeout = 500; g.load_timeout = 400; g.release_timeout = 300;
    g.cmc_tolerance = 300; g.cmc_dwell = 3;
    if (psf_hand_set_grasp_config(&h, &g) != 0) return 2;
    for (r = 0; r < 40; ++r) {
        for (k = 0; k < 5000; ++k) {
            in.tick = (uint32_t)(r * 5000 + k);
            for (i = 0; i < 5; ++i) {
                pos[i] += (int32_t)(out.hand.finger[i].duty * 5.0f) + (int32_t)(rnd() % 3u) - 1;
                in.counts[i] = pos[i];
                int32_t over = pos[i] - 2000 - 300 * i; /* contact 9-12 mm on, 0.066 N/code per count */
                in.code[i] = (rnd() % 20000u == 0u) ? 0 : (int32_t)(50u + (over > 0 ? (uint32_t)over : 0u) + rnd() % 3u);
            }
            cmc += (int32_t)(out.hand.cmc_duty * 8.0f) + (int32_t)(rnd() % 3u) - 1;
            in.cmc_counts = cmc;
            in.command = (rnd() % 1500u == 0u) ? (psf_hand_command_t)(rnd() % 6u) : PSF_HCMD_NONE;
            psf_hand_grasp_step(&h, &in, &out);
            evs += out.n_events;
            phases[out.phase]++;
            if (out.n_events > 9u) { printf("too many events %u\n", out.n_events); return 3; }
        }
    }
    printf("events %lu phases", evs);
    for (i = 0; i < 7; ++i) printf(" %lu", phases[i]);
    printf("\n");
    return 0;
}
"""


def _make_flags(*names: str) -> List[str]:
    text = (FW / "Makefile").read_text()
    flags: List[str] = []
    for n in names:
        flags += re.search(rf"^{n} := (.*)$", text, re.M).group(1).split()
    return flags


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize("tool", ["asan", "valgrind"])
def test_the_grasp_layer_runs_clean_under_the_sanitizers_and_valgrind_through_every_phase(tool, tmp_path):
    if tool == "valgrind" and shutil.which("valgrind") is None:
        pytest.skip("valgrind is missing")
    (tmp_path / "grasp_main.c").write_text(GRASP_DRIVER)
    flags = _make_flags("WARN", "FP") + ["-Iinclude", "-g"]
    flags += (["-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
              if tool == "asan" else ["-O2"])
    exe = tmp_path / "grasp"
    srcs = [f"src/{n}.c" for n in ("psf_finger", "psf_hand", "psf_tables")] + [str(tmp_path / "grasp_main.c")]
    subprocess.run(["gcc", *flags, *srcs, "-o", str(exe), "-lm"], cwd=FW, check=True, capture_output=True, timeout=300)
    cmd = [str(exe)] if tool == "asan" else ["valgrind", "-q", "--error-exitcode=9", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    phases = [int(v) for v in re.search(r"phases((?: \d+){7})", r.stdout).group(1).split()]
    assert all(v > 0 for v in phases), phases  # ticks spent in each of the seven phases
