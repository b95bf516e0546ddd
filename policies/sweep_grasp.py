"""The rule-based blind sweep-and-grasp (paper Section V-D, Fig. 14; issue 10 item 2): the baseline of
``TendonHand/BlindGrasp-v0``.

Sequence, as in the paper:

1. **Preload**: every PSF channel flexes until its tendon holds the preload tension (2.5 N, the state
   machine's PRELOAD; the paper flexes for 50 ms) and then holds, so that a push in either direction shows:
   forced extension raises the tension, forced flexion lowers it (Fig. 13a; the state machine's disturbance
   detection in HOLD).
2. **Sweeps**: palmar, dorsal, palmar lanes across the search area (:func:`hand_urdf.grasp_geometry.sweep_lanes`)
   with the fingers pointing down, 20 mm above the table, from the far side toward the arm; dorsal lanes tilt
   the fingers 25 deg toward the sweep; every lane re-arms the channels (a fresh hold baseline in its pose).
3. **Localisation** by the first disturbance, then a second touch: the hand backs off 20 mm, centres its
   finger row on the reporting finger and touches again at 0.03 m/s; the fingers that report the second
   touch say where the object is across the sweep (their mean x: the fingers sit 21 mm apart), the hand's
   position where that touch began (plus the fingers' palmar reach) where its surface is.
4. **Approach**: the hand backs off, rises, turns its fingers from down to along +x and comes down over the
   object from above (the pre-grasp pose of HandGrasp, turned to face +y,
   :func:`hand_urdf.grasp_geometry.side_grasp_pose`); after a dorsal contact it first goes round to the
   object's other side ("from behind") and sweeps palmar onto it again. The descent waits for the arm to be
   at rest and then drives the *commanded* palm position onto the grasp pose (``SweepAndGrasp._descend``
   says why: the target the env integrates leads the measured pose). A descent the arm's encoders show
   stalled (the hand landed on the object) is retried from above with the pose moved (``retry_offsets``);
   one stalled within 3 mm of the grasp height ends there (landed), its command brought back to the
   measured pose so that the arm does not press on.
5. **Grasp**: the coordinator's grasp layer (thumb opposition, contact-pause, loading with rigidity
   evaluation, halting on soft objects), then the lift and the hold (as
   :class:`experiments._controllers.RuleBasedHandGrasp` does from a known pose).

Measured on the 17-object set: see docs/design_notes.md ("Blind sweep-and-grasp") for the localisation errors
and the success rate, and why they fall short of the issue's targets.

Two halves, as on the real hand: the **device** half (``reset(calibration)``, ``__call__(reading) ->
(duties (5,), cmc_duty)``) runs every 1 ms tick on the raw readings; the **host** half (``act(obs,
control_dt) -> action (12,)``) runs at the control rate on the observation and on what the device reports
(its events, phase and lift flag: what the serial link carries). The host knows the hand's pose from the
arm's encoders (``obs["arm_joints"]``, forward kinematics :func:`hand_urdf.arm.palm_pose`) and nothing about the
object. The device's coordinator is :class:`policies.coordinator.HandCoordinator` or any object with its
interface (``coordinator_factory``: the C firmware for software in the loop).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from hand_urdf.arm import palm_pose
from hand_urdf.channels import PSF_CHANNELS
from hand_urdf.grasp_geometry import (DORSAL_TILT, SIDE_GRASP_ROTATION, SWEEP_ROTATION, SWEEP_TIP_HEIGHT,
                                      SearchArea, side_grasp_pose, sweep_height, sweep_leads, sweep_lanes,
                                      sweep_rotation, sweep_y_range)
from hand_urdf.kinematics import finger_mcp_origin
from hand_urdf.params import DEFAULT_HAND, HandParams

from .coordinator import GraspConfig, GraspType, HandCommand, HandCoordinator, HandEvent, Phase, thumb_opposed
from .reference_tables import cached_channel_tables
from .state_machine import Command, Event, Thresholds

# the env's action layout (envs.core; a test checks they agree): 5 duties, CMC duty, EE linear, EE angular
ACTION_SIZE = 12
LINEAR = slice(6, 9)
ANGULAR = slice(9, 12)
N = len(PSF_CHANNELS)
DISTURBANCES = (Event.FORCED_EXTENSION, Event.FORCED_FLEXION, Event.SUPPORT_LOST)
GIVE_UP = ("ABORTED", "OPPOSE_TIMEOUT", "CLOSE_TIMEOUT", "LOAD_TIMEOUT")  # the grasp layer's failures
# ms from the last channel's PRELOADED until every channel has its hold baseline (the state machine takes it
# hold_settle = 50 ticks after entering HOLD), with margin for the control step
BASELINE_WAIT_MS = 80.0


class Stage(enum.IntEnum):
    """The host's stage."""

    PRELOAD = 0  # the device preloads; the arm waits
    SWEEP = 1  # moving along a lane, watching
    STOPPING = 2  # a disturbance: the arm stops, the object comes to rest
    AROUND = 3  # after a dorsal contact: to the object's other side, re-preload
    RESWEEP = 4  # the short palmar sweep onto it
    PROBE = 11  # back off, centre on the first touch, touch again slowly: where the object is
    APPROACH = 5  # back off, rise, turn, over the object
    DESCEND = 6  # down onto the grasp pose (the thumb opposed)
    GRASP = 7  # the grasp layer runs; waiting for the lift flag
    LIFT = 8
    HOLD = 9
    DONE = 10  # nothing found, or the grasp failed: the host has stopped


@dataclass(frozen=True)
class SweepConfig:
    """The sweep-and-grasp's constants (SI: m, m/s, s)."""

    area: SearchArea = SearchArea()
    lanes: int = 3
    sweep_speed: float = 0.08  # m/s along a lane
    travel_speed: float = 0.25  # m/s between poses (the arm's collaborative limit, BlindGrasp's ee_speed)
    turn_speed: float = 1.0  # rad/s (the arm's limit)
    dorsal_tilt: float = DORSAL_TILT  # rad: fingers tilted toward a dorsal sweep (grasp_geometry.sweep_rotation)
    # m: where the located surface is, from the palm origin along the sweep where the slow second touch began:
    # the preloaded fingers' palmar side (their curl and pad, a few degrees more flexed than at rest) plus the
    # deflection the 0.6 N threshold takes; measured on the centred second touch (20 touches of the 50-90 mm
    # cylinders, cones and spheres: the true surface 3 mm beyond the 46 mm the rest geometry gives, sd 4.8 mm)
    palmar_reach: float = 0.049
    settle_steps: int = 5  # control steps the arm gets to stop after a disturbance
    back_off: float = 0.03  # m backed off the surface before rising
    clear_height: float = 0.14  # m: fingertips this high clear every object of the library
    approach_gap: float = 0.008  # m between the palmar face and the object at the grasp pose
    grasp_height: float = 0.047  # m: palm mid-plane height of the grasp (objects 59-100 mm tall)
    width_guess: float = 0.065  # m: the object's width for the placement (the library's 50-90 mm)
    descent: float = 0.15  # m above the grasp pose where the thumb opposes (HandGrasp's DESCENT)
    descent_speed: float = 0.1
    grasp_settle_steps: int = 10  # after the descent, before the grasp command
    grasp_timeout: float = 6.0  # s from the grasp command to the lift flag
    # a descent the arm's encoders show stalled (the ring of palm, fingers and thumb has landed on the object:
    # the fingers cannot feel it, their joint axes are vertical) is retried from above with the grasp pose
    # moved by these offsets (world x, y [m]; -y: farther from the object), then given up
    retry_offsets: Tuple[Tuple[float, float], ...] = ((0.0, -0.006), (0.008, -0.003), (-0.008, -0.003))
    stall_steps: int = 10  # control steps over which the descent must make progress
    stall_progress: float = 1.0e-3  # m it must descend over them
    # before the descent the arm must be at rest (its commanded pose is then where it is): the palm moves less
    # than this per control step for ``rest_steps`` steps
    rest_motion: float = 2.0e-4
    rest_steps: int = 3
    lift_height: float = 0.05
    lift_speed: float = 0.05
    hold_time: float = 2.5  # s held after the lift before the host stops (the task's success takes 2 s)
    resweep_length: float = 0.08  # m of palmar re-sweep beyond the object's expected surface
    probe_back: float = 0.02  # m backed off before the probing touch
    probe_speed: float = 0.03  # m/s: slow, so the touch barely pushes the object (its surface is read there)
    probe_length: float = 0.04  # m of probing travel (from backed off to beyond the surface)
    tolerance: float = 1.0e-3  # m: the last pose of a move is reached
    angle_tolerance: float = math.radians(1.0)
    via_tolerance: float = 5.0e-3  # m: a pose on the way is passed
    via_angle_tolerance: float = math.radians(3.0)


@dataclass
class Located:
    """Where the sweep found the object."""

    side: str  # "palmar" / "dorsal"
    fingers: Tuple[int, ...]  # channels that reported the disturbance
    tick: int  # the first disturbance
    x: float = math.nan  # m: the object's axis across the sweep (mean of the fingers' x)
    surface_y: float = math.nan  # m: the surface the hand stopped on
    probed: bool = False  # the slow second touch has located the surface
    touch_y: float = math.nan  # m: palm-origin y where the probe's touch began


@dataclass
class SweepRecord:
    """What happened, for the experiments' logs."""

    stages: List[Tuple[int, str]] = field(default_factory=list)  # (host step, stage name)
    disturbances: List[Tuple[int, int, str]] = field(default_factory=list)  # (channel, tick, Event name)
    hand_events: List[Tuple[int, str, int]] = field(default_factory=list)  # (tick, HandEvent name, arg)
    located: List[Located] = field(default_factory=list)
    retries: int = 0  # stalled descents retried


def _rotvec(r: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] of a rotation matrix."""
    c = max(-1.0, min(1.0, (float(np.trace(r)) - 1.0) / 2.0))
    angle = math.acos(c)
    if angle < 1e-9:
        return np.zeros(3)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if math.pi - angle < 1e-6:  # 180 deg: the axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(r) + 1.0) / 2.0, 0.0))
        return angle * axis
    return angle * w / (2.0 * math.sin(angle))


class SweepAndGrasp:
    """The rule-based blind sweep-and-grasp (module docstring). ``config``: :class:`SweepConfig`;
    ``thresholds``: the device's per-channel thresholds (the sweep watches with them; e.g.
    :data:`policies.coordinator.HAND_THRESHOLDS`); ``grasp_config``: the grasp layer's; ``ee_speed`` /
    ``ee_angular_speed``: the env's action scales; ``coordinator_factory``: builds the device's coordinator
    from (tables, calibration pairs, metres per count, thresholds, grasp config)."""

    def __init__(self, config: SweepConfig = SweepConfig(), thresholds: Thresholds | Sequence[Thresholds] = Thresholds(),
                 grasp_config: GraspConfig = GraspConfig(), ee_speed: float = 0.25, ee_angular_speed: float = 1.0,
                 hand: HandParams = DEFAULT_HAND, coordinator_factory: Optional[Callable[..., Any]] = None,
                 observation: str = "calibrated") -> None:
        if not isinstance(config, SweepConfig):
            raise TypeError(f"config must be a SweepConfig, got {type(config).__name__}")
        if observation not in ("calibrated", "raw"):
            raise ValueError(f"observation must be the env's, 'calibrated' or 'raw', got {observation!r}")
        for name, v in (("sweep_speed", config.sweep_speed), ("travel_speed", config.travel_speed),
                        ("descent_speed", config.descent_speed), ("lift_speed", config.lift_speed)):
            if not 0.0 < v <= ee_speed:
                raise ValueError(f"{name} must be in (0, ee_speed = {ee_speed}] m/s, got {v}")
        if not 0.0 < config.turn_speed <= ee_angular_speed:
            raise ValueError(f"turn_speed must be in (0, ee_angular_speed = {ee_angular_speed}] rad/s")
        self.config = config
        self.thresholds = thresholds
        self.grasp_config = grasp_config
        self.ee_speed, self.ee_angular_speed = float(ee_speed), float(ee_angular_speed)
        self.hand = hand
        self.factory = coordinator_factory or HandCoordinator
        self.observation = observation
        self.lanes = sweep_lanes(config.area, config.lanes)
        self.y_range = sweep_y_range(config.area, hand)
        self._rot = {d: sweep_rotation(d, config.dorsal_tilt) for d in (1, -1)}
        self._z = {d: sweep_height(self._rot[d], hand) for d in (1, -1)}
        self.z_sweep = self._z[1]
        # dorsal: the tilted fingers' backs lead; the object's +y surface is about there when the hand stops
        self._dorsal_reach = sweep_leads(self._rot[-1], hand)[1]
        # palm-origin z at which the fingertips are clear_height above the table
        self._z_clear = config.clear_height + (self.z_sweep - SWEEP_TIP_HEIGHT)
        # each finger's offset across the sweep (palm y_p) and the thumb's (its CMC base: the IP's own reach)
        self._finger_yp = [float(finger_mcp_origin(i, hand)[1]) for i in range(4)] + [float(hand.palm.thumb_base[1])]
        self.coordinator: Any = None

    # ================================================================== device half (1 kHz)
    def reset(self, calibration) -> None:
        self.calibration = calibration
        self.coordinator = self.factory(cached_channel_tables("sideways"), list(calibration.pairs), calibration.metres_per_count,
                                        self.thresholds, grasp=self.grasp_config)
        self._finger_cmds: List[Command] = [Command.PRELOAD]  # the host's per-finger commands, one per tick
        self._hand_cmd = HandCommand.NONE
        self._grasping = False
        self.preloaded = [False] * N
        self.lift = False
        self.phase = Phase.IDLE
        self.events: List[Tuple[int, int, Event]] = []  # (channel, tick, event): the device's reports
        self.record = SweepRecord()
        # host
        self.stage = Stage.PRELOAD
        self.step_count = 0
        self.lane = 0
        self.found: Optional[Located] = None
        self._wait = 0
        self._goals: List[Tuple[np.ndarray, np.ndarray, float]] = []
        self.lifted = 0.0
        self._confirmed = False
        self._opposing = False
        self._stage_entered = 0
        self.tick = 0
        self._armed = False
        self._armed_lane = False
        self._watch_from = 0
        self._rearming = False
        self._probe_end = 0.0
        self._heights: List[float] = []
        self._grasp_pose = np.zeros(3)
        self._command: Optional[np.ndarray] = None  # the palm position the host has commanded (DESCEND)
        self._rest: Tuple[Optional[np.ndarray], int] = (None, 0)

    def __call__(self, r) -> Tuple[np.ndarray, float]:
        c = self.coordinator
        self.tick = r.tick
        if not self._grasping:
            cmd = self._finger_cmds.pop(0) if self._finger_cmds else None
            target = self.grasp_config.of(GraspType.POWER).cmc_target
            out = c.step(r.codes, r.counts, r.tick, None if cmd is None else [cmd] * N, r.cmc_counts, target,
                         self._opposing)
            for i, t, e in out.events:
                self.events.append((i, t, e))
                if e == Event.PRELOADED:
                    self.preloaded[i] = True
                elif e in DISTURBANCES:
                    self.record.disturbances.append((i, t, e.name))
            return np.array([float(f.duty) for f in out.fingers]), float(out.cmc_duty)
        out = c.grasp_step(r.codes, r.counts, r.tick, r.cmc_counts, self._hand_cmd)
        self._hand_cmd = HandCommand.NONE
        self.lift = out.lift
        self.phase = out.phase
        self.record.hand_events.extend((t, HandEvent(e).name, a) for t, e, a in out.hand_events)
        return np.array([float(f.duty) for f in out.hand.fingers]), float(out.hand.cmc_duty)

    def estimates(self) -> list:
        return self.coordinator.estimates_all()

    # ================================================================== host half (control rate)
    @property
    def finished(self) -> bool:
        """The host has stopped (nothing found, or the grasp gave up): nothing more will happen."""
        return self.stage == Stage.DONE

    def _enter(self, stage: Stage) -> None:
        self.stage = stage
        self._stage_entered = self.step_count
        self.record.stages.append((self.step_count, stage.name))

    def _pose(self, obs) -> Tuple[np.ndarray, np.ndarray]:
        return palm_pose(np.asarray(obs["arm_joints"], dtype=float))

    def _drive(self, obs, goal_p: np.ndarray, goal_r: np.ndarray, speed: float, dt: float,
               via: bool = False) -> Tuple[np.ndarray, bool]:
        """Action moving the palm origin toward ``goal_p`` (3,) and the hand toward ``goal_r`` (3, 3) at up to
        ``speed`` [m/s] and turn_speed; and whether the pose is reached (within the tolerances)."""
        p, r = self._pose(obs)
        a = np.zeros(ACTION_SIZE, dtype=np.float32)
        err = goal_p - p
        dist = float(np.linalg.norm(err))
        rv = _rotvec(goal_r @ r.T)
        ang = float(np.linalg.norm(rv))
        cfg = self.config
        if dist > 0:
            v = min(speed, dist / dt * 0.5)  # no overshoot within a step; the arm's profile smooths the rest
            a[LINEAR] = (err / dist * v / self.ee_speed).astype(np.float32)
        if ang > 0:
            w = min(cfg.turn_speed, ang / dt * 0.5)
            a[ANGULAR] = (rv / ang * w / self.ee_angular_speed).astype(np.float32)
            # the env turns the hand about its TCP: keep the palm origin on its way meanwhile
        if via:
            return a, dist < cfg.via_tolerance and ang < cfg.via_angle_tolerance
        return a, dist < cfg.tolerance and ang < cfg.angle_tolerance

    def _follow(self, obs, dt: float) -> Tuple[np.ndarray, bool]:
        """Drive along the queued goals; True once the last is reached."""
        while self._goals:
            p, r, v = self._goals[0]
            a, done = self._drive(obs, p, r, v, dt, via=len(self._goals) > 1)
            if not done:
                return a, False
            self._goals.pop(0)
        return np.zeros(ACTION_SIZE, dtype=np.float32), True

    def _new_disturbance(self, since_tick: int) -> List[Tuple[int, int, Event]]:
        return [(i, t, e) for i, t, e in self.events if e in DISTURBANCES and t >= since_tick]

    def _lane_goals(self, k: int) -> None:
        x, direction = self.lanes[k]
        lo, hi = self.y_range
        start, end = (lo, hi) if direction > 0 else (hi, lo)
        cfg = self.config
        rot, z = self._rot[direction], self._z[direction]
        self._goals = [(np.array([x, start, z]), rot, cfg.travel_speed), (np.array([x, end, z]), rot, cfg.sweep_speed)]

    def act(self, obs: Dict[str, np.ndarray], control_dt: float) -> np.ndarray:
        """The host's action for the next step (the device sets the duties; the host moves the arm)."""
        self.step_count += 1
        cfg = self.config
        s = self.stage
        zero = np.zeros(ACTION_SIZE, dtype=np.float32)
        if s == Stage.PRELOAD:
            if self._baselines_taken(control_dt):
                self._lane_goals(self.lane)
                self._armed_lane = True  # preloaded in this lane's pose
                self._enter(Stage.SWEEP)
            return zero
        if s in (Stage.SWEEP, Stage.RESWEEP):
            if len(self._goals) == 1 and not self._armed:  # watching only while moving along the lane
                # a fresh hold baseline in the lane's pose (gravity on the fingers changes with the tilt)
                if not self._armed_lane and not self._rearm(control_dt):
                    return zero
                self._armed = True
                self._watch_from = self.tick
            hits = self._new_disturbance(self._watch_from) if self._armed else []
            if hits:
                self._located(obs, hits, s)
                self._enter(Stage.STOPPING)
                return zero
            a, done = self._follow(obs, control_dt)
            if done:
                if s == Stage.RESWEEP or self.lane + 1 >= len(self.lanes):
                    self._enter(Stage.DONE)  # nothing found
                    return zero
                self.lane += 1
                self._armed = False
                self._armed_lane = False
                self._lane_goals(self.lane)
            return a
        if s == Stage.STOPPING:
            self._wait += 1
            if self._wait < cfg.settle_steps:
                return zero
            self._wait = 0
            p, r = self._pose(obs)
            f = self.found
            if f.side == "palmar" and not f.probed:
                f.surface_y = float(p[1] + cfg.palmar_reach)
                # the probe: back off, centre the finger row (between middle and ring) on where the first touch
                # was, and touch again slowly. The first touch is often an edge finger grazing an object centred
                # beyond it (lanes overlap by 7 mm, objects are 50-90 mm wide); centred, the touching fingers
                # flank the axis. And the object is at rest now: a slow touch barely moves it, so the hand's
                # position where the touch begins says where its surface is.
                back = np.array([p[0], p[1] - cfg.probe_back, p[2]])
                centred = np.array([f.x, p[1] - cfg.probe_back, p[2]])
                self._goals = [(back, r, cfg.travel_speed), (centred, r, cfg.travel_speed)]
                self._probe_end = p[1] + cfg.probe_length - cfg.probe_back
                self._armed = False
                self._enter(Stage.PROBE)
            elif f.side == "palmar":
                f.surface_y = float((p[1] if math.isnan(f.touch_y) else f.touch_y) + cfg.palmar_reach)
                self._plan_approach(p)
                self._finger_cmds = [Command.OPEN]
                self._enter(Stage.APPROACH)
            else:
                f.surface_y = float(p[1] - self._dorsal_reach)  # the object's +y side
                self._plan_around(p)
                self._enter(Stage.AROUND)
            return zero
        if s == Stage.PROBE:
            f = self.found
            if not self._armed:
                a, done = self._follow(obs, control_dt)
                if not done:
                    return a
                if not self._rearm(control_dt):
                    return zero
                p, r = self._pose(obs)
                self._goals = [(np.array([p[0], self._probe_end, p[2]]), r, cfg.probe_speed)]
                self._armed = True
                self._watch_from = self.tick
                return zero
            hits = self._new_disturbance(self._watch_from)
            if hits:
                first = min(t for _, t, _ in hits)
                p, r = self._pose(obs)
                fingers = sorted({i for i, t, _ in hits if t <= first + 30 and i < 4})
                if fingers:
                    f.x = float(np.mean([p[0] + r[0, 1] * self._finger_yp[i] for i in fingers]))
                    f.fingers = tuple(fingers)
                # where the hand was when the touch began (the event carries the tick its persistence began)
                f.touch_y = float(p[1] - cfg.probe_speed * (self.tick - first) / 1000.0)
                f.probed = True
                self._armed = False
                self._enter(Stage.STOPPING)
                return zero
            a, done = self._follow(obs, control_dt)
            if done:  # it did not touch again (pushed away?): go on with the first estimate
                f.probed = True
                self._armed = False
                self._enter(Stage.STOPPING)
            return a
        if s == Stage.AROUND:
            a, done = self._follow(obs, control_dt)
            if done:
                if self._rearm(control_dt):
                    p, _ = self._pose(obs)
                    end = self.found.surface_y + cfg.resweep_length
                    self._goals = [(np.array([p[0], end, self.z_sweep]), SWEEP_ROTATION, cfg.sweep_speed)]
                    self._armed = True
                    self._watch_from = self.tick
                    self._enter(Stage.RESWEEP)
                return zero
            return a
        if s == Stage.APPROACH:
            a, done = self._follow(obs, control_dt)
            if len(self._goals) <= 1:
                self._opposing = True  # over the object: oppose the thumb in free space
            if done:
                if thumb_opposed(obs["thumb_rotation"][0], self.calibration, self.observation, self.grasp_config,
                                 GraspType.POWER):
                    self._heights = []
                    self._command = None
                    self._rest = (None, 0)
                    self._enter(Stage.DESCEND)
                return zero
            return a
        if s == Stage.DESCEND:
            a, done = self._descend(obs, control_dt)
            if a is None:  # waiting for the arm to come to rest
                return zero
            p, _ = self._pose(obs)
            self._heights.append(float(p[2]))
            goal_z = self._grasp_pose[2]
            stalled = (not done and len(self._heights) > cfg.stall_steps
                       and self._heights[-cfg.stall_steps - 1] - p[2] < cfg.stall_progress)
            if stalled and p[2] > goal_z + 3e-3:
                self._retry_descent(p)
                return zero
            if stalled:
                # landed within 3 mm of the grasp height (the table or the object's top took the hand): the
                # descent is over where the hand is; the command comes back to the measured pose, so the arm
                # stops pressing (the arm's encoders are how the host senses it)
                a = self._command_to(p, control_dt, self.ee_speed)
                self._command = p.copy()
                done = True
            if done:
                self._wait += 1
                if self._wait > cfg.grasp_settle_steps:
                    self._wait = 0
                    self._grasping = True
                    self._hand_cmd = HandCommand.GRASP_POWER
                    self._enter(Stage.GRASP)
                return zero
            return a
        if s == Stage.GRASP:
            if self.lift:
                self._enter(Stage.LIFT)
            elif (self.step_count - self._stage_entered) * control_dt > cfg.grasp_timeout or any(
                    e in GIVE_UP for _, e, _ in self.record.hand_events):
                self._enter(Stage.DONE)  # the grasp layer aborted or timed out: released, nothing more to do
            return zero
        if s == Stage.LIFT:
            a = zero.copy()
            if self.lifted < cfg.lift_height:
                v = min(cfg.lift_speed, (cfg.lift_height - self.lifted) / control_dt)
                a[LINEAR.start + 2] = v / self.ee_speed
                self.lifted += v * control_dt
            elif not self._confirmed and self.phase == Phase.READY:
                self._hand_cmd = HandCommand.LIFTED
                self._confirmed = True
                self._enter(Stage.HOLD)
            return a
        if s == Stage.HOLD and (self.step_count - self._stage_entered) * control_dt > cfg.hold_time:
            self._enter(Stage.DONE)
        return zero

    def _rearm(self, control_dt: float) -> bool:
        """STOP then PRELOAD every channel and wait until each holds again and has taken its hold baseline;
        True once done (call every step while the hand stands still)."""
        if not self._rearming:
            self._rearming = True
            self.preloaded = [False] * N
            self._finger_cmds = [Command.STOP, Command.PRELOAD]
            self._wait = 0
            return False
        if self._baselines_taken(control_dt):
            self._rearming = False
            return True
        return False

    def _baselines_taken(self, control_dt: float) -> bool:
        """Call every step while waiting: True once every channel has reported PRELOADED and
        :data:`BASELINE_WAIT_MS` has passed since (each then holds with its baseline taken)."""
        if not all(self.preloaded):
            return False
        self._wait += 1
        if self._wait * control_dt * 1000.0 > BASELINE_WAIT_MS:
            self._wait = 0
            return True
        return False

    def _located(self, obs, hits, stage: Stage) -> None:
        first = min(t for _, t, _ in hits)
        fingers = tuple(sorted({i for i, t, _ in hits if t <= first + 30}))
        direction = 1 if stage == Stage.RESWEEP else self.lanes[self.lane][1]
        p, r = self._pose(obs)
        # each finger's x in the world: the palm origin plus its lateral offset along the palm's y axis
        xs = [float(p[0] + r[0, 1] * self._finger_yp[i]) for i in fingers]
        self.found = Located("palmar" if direction > 0 else "dorsal", fingers, first, x=float(np.mean(xs)))
        self.record.located.append(self.found)

    def _plan_approach(self, p: np.ndarray) -> None:
        """Back off, rise, turn the fingers to +x, go over the object's grasp pose (``descent`` above it)."""
        cfg, f = self.config, self.found
        back = np.array([p[0], p[1] - cfg.back_off, p[2]])
        high = np.array([p[0], p[1] - cfg.back_off, self._z_clear])
        grasp = side_grasp_pose((f.x, 0.0), f.surface_y, cfg.width_guess, cfg.grasp_height,
                                self.hand.palm.thickness / 2.0, cfg.approach_gap)
        self._grasp_pose = grasp
        over = grasp + np.array([0.0, 0.0, cfg.descent])
        self._goals = [(back, SWEEP_ROTATION, cfg.travel_speed), (high, SWEEP_ROTATION, cfg.travel_speed),
                       (high, SIDE_GRASP_ROTATION, cfg.travel_speed), (over, SIDE_GRASP_ROTATION, cfg.travel_speed)]

    def _command_to(self, goal: np.ndarray, dt: float, speed: float) -> np.ndarray:
        """Action (12,) moving the commanded palm position (``self._command``) toward ``goal`` (3,) [m] by at
        most ``speed`` [m/s] x ``dt`` this step, and the command moved by what the env will integrate."""
        a = np.zeros(ACTION_SIZE, dtype=np.float32)
        d = goal - self._command
        n = float(np.linalg.norm(d))
        if n > 0.0:
            step = d if n <= speed * dt else d * (speed * dt / n)
            a[LINEAR] = (step / dt / self.ee_speed).astype(np.float32)
            # the env integrates the float32 action times ee_speed over the control period
            self._command = self._command + a[LINEAR].astype(np.float64) * self.ee_speed * dt
        return a

    def _descend(self, obs, dt: float) -> Tuple[Optional[np.ndarray], bool]:
        """The descent onto the grasp pose: (action or None while the arm comes to rest, reached).

        The env integrates the host's velocity commands into the arm's target, which the measured pose lags (up
        to ~30 mm at 0.25 m/s: the arm's acceleration limit). Driving the *measured* pose onto a goal leaves
        the target beyond it, and the arm goes on there: after the approach it overshot by up to 26 mm, and a
        descent planned 0.15 m below that pose pressed the palm into the table with 170-960 N (the soak, seed
        4001). So the descent waits until the arm is at rest (the target is then where the arm is), then
        drives the *commanded* position onto the grasp pose (:attr:`_grasp_pose`, absolute) at
        ``descent_speed``: the target never passes the grasp pose and the arm stops there. The rotation is
        steered on the measured pose as before (it is already at the grasp rotation after the approach)."""
        cfg = self.config
        p, r = self._pose(obs)
        if self._command is None:
            last, n = self._rest
            n = n + 1 if last is not None and float(np.linalg.norm(p - last)) < cfg.rest_motion else 0
            self._rest = (p, n)
            if n < cfg.rest_steps:
                return None, False
            self._command = p.copy()
        a, _ = self._drive(obs, p, SIDE_GRASP_ROTATION, cfg.descent_speed, dt)
        a[LINEAR] = self._command_to(self._grasp_pose, dt, cfg.descent_speed)[LINEAR]
        err = float(np.linalg.norm(self._grasp_pose - p))
        ang = float(np.linalg.norm(_rotvec(SIDE_GRASP_ROTATION @ r.T)))
        return a, err < cfg.tolerance and ang < cfg.angle_tolerance

    def _retry_descent(self, p: np.ndarray) -> None:
        """The descent stalled: rise back over the grasp pose moved by the next retry offset (or give up)."""
        cfg = self.config
        if self.record.retries >= len(cfg.retry_offsets):
            self._enter(Stage.DONE)
            return
        dx, dy = cfg.retry_offsets[self.record.retries]
        self.record.retries += 1
        over = self._grasp_pose + np.array([dx, dy, cfg.descent])
        self._grasp_pose = self._grasp_pose + np.array([dx, dy, 0.0])
        self._goals = [(np.array([p[0], p[1] - 0.005, over[2]]), SIDE_GRASP_ROTATION, cfg.travel_speed),
                       (over, SIDE_GRASP_ROTATION, cfg.travel_speed)]
        self._enter(Stage.APPROACH)

    def _plan_around(self, p: np.ndarray) -> None:
        """After a dorsal contact: rise, go past the object's far (-y) side, centred on it across the sweep,
        come down to the sweep height (the re-sweep then runs palmar onto it)."""
        cfg, f = self.config, self.found
        y0 = f.surface_y - 2.0 * cfg.area.max_radius - cfg.palmar_reach - 0.01
        self._goals = [(np.array([p[0], p[1], self._z_clear]), self._rot[-1], cfg.travel_speed),
                       (np.array([f.x, y0, self._z_clear]), SWEEP_ROTATION, cfg.travel_speed),
                       (np.array([f.x, y0, self.z_sweep]), SWEEP_ROTATION, cfg.travel_speed)]
