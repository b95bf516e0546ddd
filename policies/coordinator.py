"""Hand coordinator: the golden model of the firmware's ``psf_hand_step`` and ``psf_hand_grasp_step``.

Five PSF channels (index, middle, ring, little, thumb IP), each a :class:`FingerStateMachine`, plus the
thumb CMC rotation (a saturated proportional position loop on its encoder). Two layers:

**Per-finger layer** (``step``, unchanged from the contact-pause coordinator). While a grasp runs, the
first finger to report a contact (PROXIMAL_CONTACT or DISTAL_CONTACT) is paused until every active
finger has reported a contact; then it resumes, so the first finger does not push the object away
from the others before they arrive. Rule, exactly as the C port (``firmware_port/src/psf_hand.c``):

* a finger becomes *active* when it reports STARTED, and stops being active (and forgets its contact)
  when its state is FAULT, IDLE or RELEASE after a tick;
* the first active finger that reports a contact becomes *first* (ties within one tick: the lowest
  channel); its ``pause`` input is true from the next tick on (a contact is an output of the same step
  that takes the pause input) until every active finger has reported a contact or the first finger
  leaves the grasp; then it is released for the rest of the grasp;
* when no finger is active any more the grasp is over and the coordinator forgets ``first``.

float32 like the finger model; the CMC duty is ``clip(gain * (f32(target) - f32(counts)), -max, max)``.

**Grasp layer** (``grasp_step``: the paper's hand-level sequence; DESIGN.md "Policies": thumb opposition,
contact-pause, loading, lift). Section III-C: the object is constrained by the thumb's opposition before
the fingers close (a finger that touches before opposition pushes the object), the first finger to touch
pauses until all have touched (Fig. 7a), and each finger's rigidity evaluation halts it on a soft object;
Section V: deformables grasped with all five fingers or a tripod pinch (Fig. 12), then lifted. The layer
issues the per-finger commands and the CMC target itself and calls ``step``; the host sends one
:class:`HandCommand` per tick and drives the arm. Phases::

    IDLE --GRASP_POWER/GRASP_TRIPOD--> OPPOSE --|cmc - target| <= tol for dwell ticks--> CLOSE
    CLOSE (START to the grasp's channels, STOP to the others; contact-pause) --every one touched--> LOAD
    LOAD (each finger's own rigidity evaluation, Section III-C: a local slope above S_rigid -> RIGID, on to
         the target tension -> HOLD; none -> SOFT -> HALTED_SOFT) --every one in HOLD/HALTED_SOFT--> READY
    READY --LIFTED (host: the arm has lifted)--> HOLDING --SUPPORT_LOST on drop_count channels--> DROPPED
    RELEASE (OPEN to all five, CMC to its open target) --all IDLE/FAULT, CMC within tol--> IDLE
    any --STOP--> IDLE (STOP to all, CMC off);  any but FAULT --RELEASE--> RELEASE
    any but IDLE --a finger in FAULT, stop_on_fault (issue 12)--> FAULT (all motors off) --STOP--> IDLE

Rules (same order of evaluation in C, one tick):

0. (Read with 4.) ``GraspConfig.stop_on_fault`` (issue 12): in any phase but IDLE and FAULT, a finger whose state
   is FAULT after its step stops the grasp before rule 4's other checks: FAULT_STOP (arg = the lowest such channel),
   every finger duty and the CMC duty of this tick set to 0, STOP to every other finger on the next tick, phase
   FAULT (CMC loop off; RELEASE, GRASP_* and LIFTED rejected) until the host's STOP. Off by default (issue 9's
   rule below: a faulted channel is lost and the grasp goes on).
1. The host command. STOP: IDLE at once. RELEASE: RELEASE (a no-op in RELEASE, rejected in FAULT). GRASP_*: only in IDLE.
   LIFTED: only in READY. Any other command in a phase is ignored and reported REJECTED (arg = command).
2. OPPOSE, on this tick's CMC counts: the dwell counter counts consecutive ticks with
   ``|cmc_counts - cmc_target| <= cmc_tolerance``; when it reaches ``cmc_dwell`` the hand enters CLOSE and
   the START/STOP commands go out on this same tick; otherwise after ``oppose_timeout`` ticks in OPPOSE:
   OPPOSE_TIMEOUT and RELEASE.
3. The fingers step (``step``) with the commands of this tick (those of 1-2, else those a transition of
   the previous tick left pending: OPEN after an abort, a timeout or a drop, STOP after a release timeout).
4. From the fingers' outputs: in CLOSE, LOAD, READY and HOLDING a grasp channel whose state is FAULT or
   HALTED_UNSTABLE is *lost* (CHANNEL_LOST, arg = channel, once). Fault rule: before the lift (CLOSE,
   LOAD, READY) the grasp aborts (ABORTED, then RELEASE) when the thumb IP is lost (nothing opposes the
   fingers) or fewer than the grasp type's ``min_channels`` remain; otherwise it goes on with the others.
   After the lift (HOLDING) nothing is opened on a fault (the object is in the air; the worm drive and
   the gearboxes hold the spools): the host sees CHANNEL_LOST and decides. Then, in CLOSE: a contact
   event of a grasp channel marks it *touched*; every channel touched or lost: LOAD (ALL_CONTACT), else
   after ``close_timeout`` ticks in CLOSE: CLOSE_TIMEOUT and RELEASE. In LOAD (also on the tick CLOSE
   ended): every remaining channel in HOLD or HALTED_SOFT: READY, else after ``load_timeout``:
   LOAD_TIMEOUT and RELEASE. In HOLDING: SUPPORT_LOST of a remaining channel marks it; when
   ``max(1, min(drop_count, remaining))`` are marked: DROPPED and RELEASE (the object is gone: the hand
   opens so that the host can retry). In RELEASE: every channel IDLE or FAULT and the CMC within
   tolerance of its open target: RELEASED and IDLE; else after ``release_timeout``: RELEASE_TIMEOUT,
   STOP to all on the next tick, IDLE.

The ``lift`` output is true in READY and HOLDING. The CMC position loop runs in every phase but IDLE
(target: the grasp type's opposition target; in RELEASE the open target). A channel left FAULT after a
grasp stays FAULT (the machine leaves FAULT only on STOP): the host sends STOP to clear it. Each channel
may run on its own :class:`Thresholds` (:data:`HAND_THRESHOLDS`: the fingers' S_rigid above the thumb's).
"""

from __future__ import annotations

import copy
import enum
from dataclasses import dataclass, field, fields
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from hand_urdf.params import DEFAULT_HAND

from .reference_tables import CHANNELS, FingerTables, channel_tables
from .state_machine import TICK_MOD, Command, Estimates, Event, FingerStateMachine, State, Thresholds, TickOutput

F32 = np.float32
N = len(CHANNELS)  # CHANNELS: index, middle, ring, little, thumb_ip (policies.reference_tables)
THUMB_IP = CHANNELS.index("thumb_ip")  # the opposing digit of both grasp types
CONTACTS = (Event.PROXIMAL_CONTACT, Event.DISTAL_CONTACT)
LEAVES = (State.FAULT, State.IDLE, State.RELEASE)
LOST_STATES = (State.FAULT, State.HALTED_UNSTABLE)
LOADED_STATES = (State.HOLD, State.HALTED_SOFT)
EST_FIELDS = tuple(f.name for f in fields(Estimates))


class Phase(enum.IntEnum):
    """Hand-level state of the grasp layer (``psf_phase_t``)."""

    IDLE = 0
    OPPOSE = 1
    CLOSE = 2
    LOAD = 3
    READY = 4
    HOLDING = 5
    RELEASE = 6
    FAULT = 7  # a finger faulted with stop_on_fault: every motor off, the CMC loop off, until the host's STOP


class GraspType(enum.IntEnum):
    NONE = 0
    POWER = 1  # five-finger: all five PSF channels
    TRIPOD = 2  # tripod pinch: index, middle, thumb IP


class HandCommand(enum.IntEnum):
    """What the host sends the grasp layer once per tick (``psf_hand_command_t``)."""

    NONE = 0
    GRASP_POWER = 1
    GRASP_TRIPOD = 2
    LIFTED = 3  # the host confirms that the arm has lifted
    RELEASE = 4
    STOP = 5


class HandEvent(enum.IntEnum):
    """Hand events (``psf_hand_event_t``), reported as (tick, event, arg); arg -1 unless stated."""

    GRASP_STARTED = 1  # OPPOSE entered; arg = GraspType
    OPPOSED = 2  # CMC at its target for the dwell: CLOSE entered, START sent
    ALL_CONTACT = 3  # every remaining grasp channel touched: LOAD
    READY = 4  # every remaining grasp channel in HOLD or HALTED_SOFT: lift raised
    LIFT_CONFIRMED = 5  # LIFTED in READY: HOLDING
    DROPPED = 6  # SUPPORT_LOST on drop_count channels while HOLDING: RELEASE
    RELEASED = 7  # RELEASE done: IDLE
    STOPPED = 8  # STOP command: IDLE
    CHANNEL_LOST = 9  # arg = channel (FAULT or HALTED_UNSTABLE)
    ABORTED = 10  # thumb lost or too few channels left before the lift: RELEASE
    OPPOSE_TIMEOUT = 11
    CLOSE_TIMEOUT = 12
    LOAD_TIMEOUT = 13
    RELEASE_TIMEOUT = 14
    REJECTED = 15  # arg = the HandCommand that is not valid in this phase (ignored)
    FAULT_STOP = 16  # stop_on_fault: a finger is in FAULT: all motors off, FAULT entered; arg = that channel


MAX_HAND_EVENTS = 16  # per tick (at most 9 reachable: a command, OPPOSED, 5 x CHANNEL_LOST, ABORTED, ...)


def per_channel_tables(tables: FingerTables | Sequence[FingerTables] | None,
                       calibrations: Sequence[Tuple[float, float]]) -> List[FingerTables]:
    """One table set per PSF channel, checked against the calibrations.

    ``None``: each channel's own tables (:func:`policies.reference_tables.channel_tables`: the fingers'
    dimensions differ and the thumb IP is one joint), what the firmware's ``PSF_TABLES_BY_CHANNEL``
    holds; a sequence: one set per channel in :data:`CHANNELS` order; a single set: it serves every
    channel (synthetic streams, the parity tests on one set).
    """
    if tables is None:
        tables = channel_tables()
    tabs = list(tables) if isinstance(tables, (list, tuple)) else [tables] * N
    if len(tabs) != N or len(calibrations) != N:
        raise ValueError(f"the hand has {N} PSF channels")
    return tabs


def per_channel_thresholds(thresholds: Thresholds | Sequence[Thresholds]) -> List[Thresholds]:
    """One :class:`Thresholds` per PSF channel: a single set serves every channel."""
    ths = list(thresholds) if isinstance(thresholds, (list, tuple)) else [thresholds] * N
    if len(ths) != N:
        raise ValueError(f"the hand has {N} PSF channels")
    return ths


# Per-channel thresholds (issue 9 item 6). One S_rigid for every channel must read the rigid thumb rigid
# (its largest local slope on its rigid cylinder is 4.22 N/mm), which keeps it at 4.15 N/mm
# (state_machine.Thresholds); on its own channel a finger can take 4.37 N/mm, in the gap of the
# re-fitted finger's measured slopes (FingerBench, 8 randomised Table III runs per condition: adaptive
# rigid 4.44-4.62, adaptive soft12 4.11-4.29 N/mm), so the 12 % infill object reads soft. Measured on
# the middle finger; index, ring and little are the same design with other lengths.
FINGER_S_RIGID = 4370.0  # N/m
HAND_THRESHOLDS: Tuple[Thresholds, ...] = tuple(
    Thresholds(s_rigid=FINGER_S_RIGID) if c != "thumb_ip" else Thresholds() for c in CHANNELS)


def check_cmc(cmc_gain: float, cmc_max_duty: float) -> None:
    """psf_hand_init's CMC rule (PSF_CFG_CMC): the loop gain [duty/count] finite and > 0, the saturation a
    duty in (0, 1] (as the float32 the firmware holds)."""
    with np.errstate(over="ignore"):
        gain, sat = float(F32(cmc_gain)), float(F32(cmc_max_duty))
    if not (np.isfinite(gain) and gain > 0.0):
        raise ValueError(f"cmc_gain must be finite and > 0 [duty per count], got {cmc_gain!r}")
    if not 0.0 < sat <= 1.0:
        raise ValueError(f"cmc_max_duty must be in (0, 1], got {cmc_max_duty!r}")


# CMC encoder: the 12 CPR motor encoder through the 603:1 worm (paper Section II-B) = 20.1 counts/deg
CMC_COUNTS_PER_DEG = DEFAULT_HAND.motor.encoder_cpr * DEFAULT_HAND.thumb.cmc_worm_ratio / 360.0


def thumb_opposed(thumb_rotation: float, calibration: Any, observation: str, grasp: GraspConfig,
                  grasp_type: GraspType) -> bool:
    """Whether the host's observation of the thumb CMC encoder (``obs["thumb_rotation"][0]``: rad in the
    ``calibrated`` observation, counts in the ``raw`` one) is within the grasp config's tolerance of the grasp
    type's opposition target; ``calibration``: the unit's device calibration (``cmc_range`` [rad],
    ``cmc_counts_per_rad``)."""
    value = float(thumb_rotation)
    counts = (value - calibration.cmc_range[0]) * calibration.cmc_counts_per_rad if observation == "calibrated" \
        else value
    return abs(counts - grasp.of(grasp_type).cmc_target) <= grasp.cmc_tolerance


@dataclass(frozen=True)
class GraspTypeConfig:
    """One grasp type: its thumb CMC opposition target [encoder counts], its channels and the fewest
    channels it goes on with after losing some (before the lift)."""

    cmc_target: int
    channels: Tuple[int, ...]
    min_channels: int

    @property
    def mask(self) -> int:
        """Bit i set: channel i takes part (the C config's ``channels``)."""
        return sum(1 << i for i in set(self.channels))


@dataclass(frozen=True)
class GraspConfig:
    """Grasp-layer constants (counts, ticks); ``psf_grasp_config_default`` holds the same defaults.

    Ours: the opposition targets are 95 deg (power: the thumb opposing the four fingers around the object)
    and 60 deg (tripod: the pad toward the index and middle pads) of the 0-100 deg CMC range, as counts of
    its encoder, from the opposed thumb's kinematics (hand_urdf.kinematics, tests/test_thumb_opposition.py):
    at HandGrasp's power placement the thumb's pad reaches 50-70 mm cylinders at CMC 90-100 deg (IP 14-35
    deg), while at 70 deg it clears only objects under 60 mm (measured on the rule-based grasp over the
    blind-grasp set, one trial per object: 14/17 lifted at 95 deg against 13/17 at 70 deg); pad-to-pad
    pinches with the index at 51.7 deg and the middle at 65.8 deg. Tolerance 20 counts = 1 deg. Timeouts: OPPOSE 3000 ticks (the full 100 deg at the worm's
    1.2 rad/s takes 1.45 s), CLOSE 3000 (a free finger closes in 1.3 s, Table I; the first finger waits
    for the last), LOAD 5000 (a soft object gives 20 N in ~20 mm of tendon before it reads soft),
    RELEASE 3000 (opening from full closure and the CMC's way back run in parallel, ~1.5 s).
    """

    power: GraspTypeConfig = GraspTypeConfig(int(round(95 * CMC_COUNTS_PER_DEG)), (0, 1, 2, 3, 4), 3)
    tripod: GraspTypeConfig = GraspTypeConfig(int(round(60 * CMC_COUNTS_PER_DEG)), (0, 1, 4), 2)
    cmc_open_target: int = 0
    cmc_tolerance: int = 20
    cmc_dwell: int = 20
    oppose_timeout: int = 3000
    close_timeout: int = 3000
    load_timeout: int = 5000
    release_timeout: int = 3000
    drop_count: int = 2  # channels whose support must be lost: one alone is that finger's slip
    # issue 12: any finger in FAULT stops the grasp (FAULT_STOP: every duty of that tick and the CMC's to 0,
    # STOP to the other fingers on the next tick, phase FAULT until the host's STOP). False keeps issue 9's rule
    # (a faulted channel is lost; the grasp goes on with the others, tests/test_coordinator.py)
    stop_on_fault: bool = False

    def __post_init__(self) -> None:
        # psf_grasp_config_check's rules, in its order (one psf_cfg_t code each)
        for name, t in (("power", self.power), ("tripod", self.tripod)):
            if not t.channels or any(not 0 <= c < N for c in t.channels) or THUMB_IP not in t.channels:
                raise ValueError(f"{name}.channels must be PSF channels 0..{N - 1} and include the thumb IP "
                                 f"({THUMB_IP}), got {t.channels}")
            if not 1 <= t.min_channels <= len(set(t.channels)):
                raise ValueError(f"{name}.min_channels must be in [1, number of the grasp's channels], "
                                 f"got {t.min_channels}")
        if self.cmc_tolerance < 0:
            raise ValueError(f"cmc_tolerance must be >= 0, got {self.cmc_tolerance}")
        if self.cmc_dwell < 1:
            raise ValueError(f"cmc_dwell must be >= 1, got {self.cmc_dwell}")
        for name in ("oppose_timeout", "close_timeout", "load_timeout", "release_timeout"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1 [ticks], got {getattr(self, name)}")
        if self.drop_count < 1:
            raise ValueError(f"drop_count must be >= 1, got {self.drop_count}")
        if not isinstance(self.stop_on_fault, (bool, np.bool_)):
            raise ValueError(f"stop_on_fault must be True or False, got {self.stop_on_fault!r}")

    def of(self, grasp: GraspType) -> GraspTypeConfig:
        return self.power if grasp == GraspType.POWER else self.tripod


@dataclass
class HandOutput:
    fingers: List[TickOutput]
    pause: List[bool]  # the pause input each finger got this tick
    cmc_duty: np.float32 = F32(0.0)
    events: List[Tuple[int, int, Event]] = field(default_factory=list)  # (channel, tick, event)


@dataclass
class GraspOutput:
    """One tick of the grasp layer."""

    hand: HandOutput  # the per-finger layer's output (duties, states, pauses, CMC duty, finger events)
    commands: List[Command]  # the per-finger commands issued this tick
    phase: Phase  # after the tick
    grasp: GraspType
    lift: bool  # READY or HOLDING: the host lifts (then confirms with LIFTED)
    cmc_target: int  # counts the CMC loop drove to this tick
    cmc_enable: bool
    hand_events: List[Tuple[int, HandEvent, int]] = field(default_factory=list)  # (tick, event, arg)


class HandCoordinator:
    """``step(codes, counts, tick, commands, cmc_counts, cmc_target, cmc_enable)`` once per 1 ms tick (the
    host commands each finger), or ``grasp_step(codes, counts, tick, cmc_counts, command)`` (the grasp
    layer commands them); use one or the other for a run."""

    def __init__(self, tables: FingerTables | Sequence[FingerTables] | None,
                 calibrations: Sequence[Tuple[float, float]], metres_per_count: float,
                 thresholds: Thresholds | Sequence[Thresholds] = Thresholds(),
                 cmc_gain: float = 0.01, cmc_max_duty: float = 1.0, grasp: GraspConfig = GraspConfig()) -> None:
        """``tables``: see :func:`per_channel_tables`; ``calibrations``: (slope [N/code], intercept [N]) per
        channel; ``thresholds``: one set for all channels or one per channel (e.g. :data:`HAND_THRESHOLDS`);
        ``cmc_gain``: CMC duty per count of position error; ``grasp``: the grasp layer's constants."""
        tabs = per_channel_tables(tables, calibrations)
        ths = per_channel_thresholds(thresholds)
        self.fingers = [FingerStateMachine(tabs[i], calibrations[i][0], calibrations[i][1], metres_per_count,
                                           ths[i]) for i in range(N)]
        check_cmc(cmc_gain, cmc_max_duty)  # as psf_hand_init: the channels' configs first, then the CMC loop's
        self.cmc_gain = F32(cmc_gain)
        self.cmc_max_duty = F32(cmc_max_duty)
        self.active = [False] * N
        self.contacted = [False] * N
        self.first = -1
        self.released = False
        self.grasp_cfg = grasp
        self.phase = Phase.IDLE
        self.grasp = GraspType.NONE
        self.phase_tick = 0
        self.dwell = 0
        self.lost = [False] * N
        self.touched = [False] * N
        self.support_lost = [False] * N
        self.pending = [Command.NONE] * N

    # ------------------------------------------------------------------ per-finger layer
    def pause_for(self, i: int) -> bool:
        return self.first >= 0 and not self.released and i == self.first

    def step(self, codes: Sequence[int], counts: Sequence[int], tick: int,
             commands: Optional[Sequence[Command]] = None, cmc_counts: int = 0, cmc_target: int = 0,
             cmc_enable: bool = False) -> HandOutput:
        commands = [Command.NONE] * N if commands is None else commands
        pause = [self.pause_for(i) for i in range(N)]
        outs = [self.fingers[i].step(int(codes[i]), int(counts[i]), tick, Command(commands[i]), pause[i])
                for i in range(N)]
        self._update(outs)
        duty = F32(0.0)
        if cmc_enable:
            d = self.cmc_gain * (F32(int(cmc_target)) - F32(int(cmc_counts)))
            duty = min(max(d, -self.cmc_max_duty), self.cmc_max_duty)
        return HandOutput(outs, pause, duty, [(i, t, e) for i, o in enumerate(outs) for t, e in o.events])

    def _update(self, outs: List[TickOutput]) -> None:
        for i, o in enumerate(outs):
            for _, e in o.events:
                if e == Event.STARTED:
                    self.active[i] = True
                    self.contacted[i] = False
                elif e in CONTACTS and self.active[i]:
                    self.contacted[i] = True
                    if self.first < 0:
                        self.first = i
            if o.state in LEAVES:
                self.active[i] = False
                self.contacted[i] = False
        if not any(self.active):
            self.first = -1
            self.released = False
        elif self.first >= 0 and not self.released and (
                not self.active[self.first] or all(c for a, c in zip(self.active, self.contacted) if a)):
            self.released = True

    def estimates_all(self) -> List[Estimates]:
        """A copy of every channel's estimates (channel order)."""
        return [copy.copy(f.est) for f in self.fingers]

    # ------------------------------------------------------------------ grasp layer
    @property
    def lift(self) -> bool:
        return self.phase in (Phase.READY, Phase.HOLDING)

    def _enter(self, phase: Phase, tick: int) -> None:
        self.phase = phase
        self.phase_tick = tick
        if phase == Phase.IDLE:
            self.grasp = GraspType.NONE

    def _begin_release(self, tick: int) -> List[Command]:
        self._enter(Phase.RELEASE, tick)
        return [Command.OPEN] * N

    def _elapsed(self, tick: int) -> int:
        """Ticks since the phase began, modulo 2**32 (the C ``(uint32_t)(tick - phase_tick)``)."""
        return (tick - self.phase_tick) % TICK_MOD

    def _channels(self) -> Tuple[int, ...]:
        return tuple(sorted(set(self.grasp_cfg.of(self.grasp).channels)))

    def grasp_step(self, codes: Sequence[int], counts: Sequence[int], tick: int, cmc_counts: int,
                   command: HandCommand = HandCommand.NONE) -> GraspOutput:
        """One 1 ms tick of the grasp layer: raw ADC codes (5,), SEA encoder counts (5,), the CMC encoder
        count and the host's command; the rules of the module docstring, in their order."""
        g = self.grasp_cfg
        tick = int(tick) % TICK_MOD  # the firmware's uint32_t (phase durations are modular differences)
        ev: List[Tuple[int, HandEvent, int]] = []
        cmds = self.pending
        self.pending = [Command.NONE] * N
        command = HandCommand(command)
        # 1. the host's command
        if command == HandCommand.STOP:
            self._enter(Phase.IDLE, tick)
            cmds = [Command.STOP] * N
            ev.append((tick, HandEvent.STOPPED, -1))
        elif command == HandCommand.RELEASE:
            if self.phase == Phase.FAULT:  # a faulted hand moves nothing before the host's STOP
                ev.append((tick, HandEvent.REJECTED, int(command)))
            elif self.phase != Phase.RELEASE:
                cmds = self._begin_release(tick)
        elif command in (HandCommand.GRASP_POWER, HandCommand.GRASP_TRIPOD):
            if self.phase == Phase.IDLE:
                self.grasp = GraspType.POWER if command == HandCommand.GRASP_POWER else GraspType.TRIPOD
                self._enter(Phase.OPPOSE, tick)
                self.dwell = 0
                self.lost = [False] * N
                self.touched = [False] * N
                self.support_lost = [False] * N
                ev.append((tick, HandEvent.GRASP_STARTED, int(self.grasp)))
            else:
                ev.append((tick, HandEvent.REJECTED, int(command)))
        elif command == HandCommand.LIFTED:
            if self.phase == Phase.READY:
                self._enter(Phase.HOLDING, tick)
                self.support_lost = [False] * N
                ev.append((tick, HandEvent.LIFT_CONFIRMED, -1))
            else:
                ev.append((tick, HandEvent.REJECTED, int(command)))
        # 2. thumb opposition, on this tick's CMC encoder
        if self.phase == Phase.OPPOSE:
            tc = g.of(self.grasp)
            self.dwell = self.dwell + 1 if abs(int(cmc_counts) - tc.cmc_target) <= g.cmc_tolerance else 0
            if self.dwell >= g.cmc_dwell:
                self._enter(Phase.CLOSE, tick)
                chans = self._channels()
                cmds = [Command.START if i in chans else Command.STOP for i in range(N)]
                ev.append((tick, HandEvent.OPPOSED, -1))
            elif self._elapsed(tick) >= g.oppose_timeout:
                ev.append((tick, HandEvent.OPPOSE_TIMEOUT, -1))
                cmds = self._begin_release(tick)
        # 3. the fingers and the CMC loop
        if self.phase in (Phase.IDLE, Phase.FAULT):
            target, enable = g.cmc_open_target, False
        elif self.phase == Phase.RELEASE:
            target, enable = g.cmc_open_target, True
        else:
            target, enable = g.of(self.grasp).cmc_target, True
        out = self.step(codes, counts, tick, cmds, cmc_counts, target, enable)
        # 4. the fingers' outputs
        self._after_fingers(out, tick, int(cmc_counts), ev)
        return GraspOutput(out, list(cmds), self.phase, self.grasp, self.lift, target, enable, ev)

    def _after_fingers(self, out: HandOutput, tick: int, cmc_counts: int,
                       ev: List[Tuple[int, HandEvent, int]]) -> None:
        g = self.grasp_cfg
        states = [o.state for o in out.fingers]
        if g.stop_on_fault and self.phase not in (Phase.IDLE, Phase.FAULT) and State.FAULT in states:
            # issue 12: a faulted finger stops the grasp: this tick's duties and the CMC's are 0, the others get
            # STOP (a faulted one stays FAULT, so that the host sees which and why until its STOP)
            ev.append((tick, HandEvent.FAULT_STOP, states.index(State.FAULT)))
            for o in out.fingers:
                o.duty = F32(0.0)
            out.cmc_duty = F32(0.0)
            self.pending = [Command.NONE if s == State.FAULT else Command.STOP for s in states]
            self._enter(Phase.FAULT, tick)
            return
        if self.phase in (Phase.CLOSE, Phase.LOAD, Phase.READY, Phase.HOLDING):
            chans = self._channels()
            for i in chans:
                if not self.lost[i] and states[i] in LOST_STATES:
                    self.lost[i] = True
                    ev.append((tick, HandEvent.CHANNEL_LOST, i))
            remaining = sum(1 for i in chans if not self.lost[i])
            if self.phase != Phase.HOLDING and (self.lost[THUMB_IP] or remaining < g.of(self.grasp).min_channels):
                ev.append((tick, HandEvent.ABORTED, -1))
                self.pending = self._begin_release(tick)
                return
            if self.phase == Phase.CLOSE:
                for i in chans:
                    if any(e in CONTACTS for _, e in out.fingers[i].events):
                        self.touched[i] = True
                if all(self.touched[i] or self.lost[i] for i in chans):
                    self._enter(Phase.LOAD, tick)
                    ev.append((tick, HandEvent.ALL_CONTACT, -1))
                elif self._elapsed(tick) >= g.close_timeout:
                    ev.append((tick, HandEvent.CLOSE_TIMEOUT, -1))
                    self.pending = self._begin_release(tick)
                    return
            if self.phase == Phase.LOAD:
                if all(self.lost[i] or states[i] in LOADED_STATES for i in chans):
                    self._enter(Phase.READY, tick)
                    ev.append((tick, HandEvent.READY, -1))
                elif self._elapsed(tick) >= g.load_timeout:
                    ev.append((tick, HandEvent.LOAD_TIMEOUT, -1))
                    self.pending = self._begin_release(tick)
            elif self.phase == Phase.HOLDING:
                for i in chans:
                    if not self.lost[i] and any(e == Event.SUPPORT_LOST for _, e in out.fingers[i].events):
                        self.support_lost[i] = True
                if sum(self.support_lost[i] for i in chans) >= max(1, min(g.drop_count, remaining)):
                    ev.append((tick, HandEvent.DROPPED, -1))
                    self.pending = self._begin_release(tick)
        elif self.phase == Phase.RELEASE:
            if all(s in (State.IDLE, State.FAULT) for s in states) and \
                    abs(cmc_counts - g.cmc_open_target) <= g.cmc_tolerance:
                self._enter(Phase.IDLE, tick)
                ev.append((tick, HandEvent.RELEASED, -1))
            elif self._elapsed(tick) >= g.release_timeout:
                ev.append((tick, HandEvent.RELEASE_TIMEOUT, -1))
                self.pending = [Command.STOP] * N
                self._enter(Phase.IDLE, tick)


# ---------------------------------------------------------------------- recorded hand streams
@dataclass
class GraspLog:
    """What a grasp-layer run gave, per tick (T ticks): the comparison record of the parity tests."""

    hand_events: List[Tuple[int, int, int]]  # (tick, HandEvent, arg), in order
    finger_events: List[Tuple[int, int, int]]  # (channel, tick, Event), in order
    phase: np.ndarray  # (T,) int
    lift: np.ndarray  # (T,) bool
    states: np.ndarray  # (T, 5) int
    pause: np.ndarray  # (T, 5) bool
    commands: np.ndarray  # (T, 5) int: the per-finger commands the layer issued
    duty: np.ndarray  # (T, 5) float32
    cmc_duty: np.ndarray  # (T,) float32
    est_ticks: np.ndarray  # (K,) the ticks at which the estimates were taken: those with a finger event, and the last
    estimates: np.ndarray  # (K, 5, len(Estimates fields)) float32, after those ticks


def load_grasp_trace(path) -> Dict[str, np.ndarray]:
    """A recorded hand trace (npz): ``codes`` (T, 5), ``counts`` (T, 5), ``cmc_counts`` (T,), ``command``
    (T,) HandCommand values, optional ``ticks`` (T,) (default 0..T-1)."""
    with np.load(path) as z:
        d = {k: np.asarray(z[k]) for k in ("codes", "counts", "cmc_counts", "command")}
        d["ticks"] = np.asarray(z["ticks"]) if "ticks" in z.files else np.arange(d["codes"].shape[0])
    return d


def replay_grasp(hand: Any, codes: np.ndarray, counts: np.ndarray, cmc_counts: np.ndarray, command: np.ndarray,
                 ticks: Optional[np.ndarray] = None) -> GraspLog:
    """Replay a hand stream (codes and counts (T, 5), cmc_counts and command (T,)) through ``hand``'s
    ``grasp_step``: a :class:`HandCoordinator` or the firmware's ``FirmwareHandCoordinator``."""
    T = int(codes.shape[0])
    ticks = np.arange(T) if ticks is None else ticks
    hev: List[Tuple[int, int, int]] = []
    fev: List[Tuple[int, int, int]] = []
    phase = np.zeros(T, dtype=np.int64)
    lift = np.zeros(T, dtype=bool)
    states = np.zeros((T, N), dtype=np.int64)
    pause = np.zeros((T, N), dtype=bool)
    cmds = np.zeros((T, N), dtype=np.int64)
    duty = np.zeros((T, N), dtype=np.float32)
    cmc_duty = np.zeros(T, dtype=np.float32)
    est_ticks: List[int] = []
    est: List[np.ndarray] = []
    for k in range(T):
        o = hand.grasp_step(codes[k], counts[k], int(ticks[k]), int(cmc_counts[k]), HandCommand(int(command[k])))
        hev.extend((int(t), int(e), int(a)) for t, e, a in o.hand_events)
        fev.extend((int(c), int(t), int(e)) for c, t, e in o.hand.events)
        phase[k], lift[k] = int(o.phase), o.lift
        states[k] = [int(f.state) for f in o.hand.fingers]
        pause[k] = o.hand.pause
        cmds[k] = [int(c) for c in o.commands]
        duty[k] = [f.duty for f in o.hand.fingers]
        cmc_duty[k] = o.hand.cmc_duty
        if o.hand.events or k == T - 1:
            est_ticks.append(int(ticks[k]))
            est.append(np.array([[getattr(e, f) for f in EST_FIELDS] for e in hand.estimates_all()], dtype=np.float32))
    return GraspLog(hev, fev, phase, lift, states, pause, cmds, duty, cmc_duty, np.array(est_ticks, dtype=np.int64),
                    np.array(est, dtype=np.float32).reshape(len(est), N, len(EST_FIELDS)))
