"""The controller interface of the experiments and the rule-based hand grasp (DESIGN.md "The hand on the
arm": every controller drives the public env API, never env internals).

A hand controller is two halves, as on the real hand:

* the **device** half runs every 1 ms tick on the raw readings (the Teensy): passed to the env as its
  ``device_controller`` (:class:`envs.core.DeviceController`): ``reset(calibration)`` and
  ``__call__(reading) -> (duties (5,), cmc_duty)``;
* the **host** half acts at the env's control rate on the observation and on what the device reports
  (its phase and lift flag, as a serial link would carry them): ``act(obs) -> action (12,)``.

:class:`RuleBasedHandGrasp` is the paper's sequence (Section V): the grasp layer of
:class:`policies.coordinator.HandCoordinator` (thumb opposition, contact-pause, loading with rigidity
evaluation, halting on soft objects, lift) on the device, or its C twin
(:class:`firmware_port.fsm.FirmwareHandCoordinator`, software in the loop) with ``firmware=True``; the host
lifts the arm when the device raises ``lift``, confirms ``LIFTED`` once it has lifted ``lift_height``,
and holds.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from envs.core import ACTION_LINEAR, ACTION_SIZE, TickReading
from envs.tasks.hand_grasp import DESCENT
from policies.coordinator import (CMC_COUNTS_PER_DEG, GraspConfig, GraspType, HandCommand, HandCoordinator, HandEvent,
                                  Phase, thumb_opposed)
from hand_urdf.arm import palm_pose
from policies.reference_tables import cached_channel_tables
from policies.state_machine import Thresholds

GRASPS = {"power": HandCommand.GRASP_POWER, "tripod": HandCommand.GRASP_TRIPOD}
GRASP_TYPES = {"power": GraspType.POWER, "tripod": GraspType.TRIPOD}
SETTLE_STEPS = 10  # host steps waited after the descent before the grasp command (0.2 s at 50 Hz)
def grasp_config(cmc_deg: Optional[Dict[str, float]] = None) -> GraspConfig:
    """The coordinator's grasp config with the opposition targets of ``cmc_deg`` (grasp type name ->
    degrees, e.g. ``{"power": 90.0}``) as counts of the CMC encoder; everything else its defaults."""
    g = GraspConfig()
    if not cmc_deg:
        return g
    return replace(g, **{k: replace(g.of(GRASP_TYPES[k]), cmc_target=int(round(v * CMC_COUNTS_PER_DEG)))
                         for k, v in cmc_deg.items()})


def hand_orientation(arm_joints: np.ndarray) -> str:
    """The named orientation (``hand_urdf.frames.ORIENTATIONS``) nearest the hand's pose, from the arm's
    joint angles through the merged body's forward kinematics (R_hand): ``sideways`` when gravity lies
    mostly along the finger joints' axes (palm y), else ``palm_down``."""
    _, rot = palm_pose(np.asarray(arm_joints, dtype=float))
    g = rot.T @ np.array([0.0, 0.0, -1.0])  # gravity direction in the palm (= finger) frame
    return "sideways" if abs(g[1]) >= abs(g[2]) else "palm_down"


@dataclass
class GraspRecord:
    """What the device reported over an episode (for the experiments' logs)."""

    hand_events: List[Tuple[int, str, int]] = field(default_factory=list)  # (tick, HandEvent name, arg)
    finger_events: List[Tuple[int, int, str]] = field(default_factory=list)  # (channel, tick, Event name)
    phases: List[int] = field(default_factory=list)  # per tick
    estimates: Optional[list] = None  # per channel Estimates at the end
    # the raw stream the device saw, per tick (a hand trace: policies.coordinator.load_grasp_trace's keys)
    ticks: List[int] = field(default_factory=list)
    codes: List[np.ndarray] = field(default_factory=list)
    counts: List[np.ndarray] = field(default_factory=list)
    cmc_counts: List[int] = field(default_factory=list)
    command: List[int] = field(default_factory=list)

    def trace(self) -> Dict[str, np.ndarray]:
        """The recorded stream as arrays (``np.savez`` it to get a replayable hand trace)."""
        return {"ticks": np.asarray(self.ticks, dtype=np.int64), "codes": np.asarray(self.codes, dtype=np.int64),
                "counts": np.asarray(self.counts, dtype=np.int64),
                "cmc_counts": np.asarray(self.cmc_counts, dtype=np.int64),
                "command": np.asarray(self.command, dtype=np.int64)}


class RuleBasedHandGrasp:
    """Device: the grasp layer each tick; host: lift on ``lift``, confirm, hold.

    ``grasp``: ``power`` (five fingers) or ``tripod``; ``firmware``: run the C twin instead of the Python
    golden model; ``thresholds`` / ``grasp_config``: the coordinator's; ``lift_height`` [m] and
    ``lift_speed`` [m/s] of the host's lift; ``ee_speed`` must be the env's (the action's scale).
    """

    def __init__(self, grasp: str = "power", firmware: bool = False, thresholds: Thresholds = Thresholds(),
                 grasp_config: GraspConfig = GraspConfig(), lift_height: float = 0.05, lift_speed: float = 0.05,
                 ee_speed: float = 0.1, record: bool = True, descent: float = DESCENT,
                 descent_speed: float = 0.1, observation: str = "calibrated") -> None:
        if grasp not in GRASPS:
            raise ValueError(f"grasp must be one of {list(GRASPS)}, got {grasp!r}")
        if not 0.0 < lift_speed <= ee_speed:
            raise ValueError(f"lift_speed must be in (0, ee_speed = {ee_speed}] m/s, got {lift_speed}")
        self.grasp = grasp
        self.firmware = firmware
        self.thresholds = thresholds
        self.grasp_config = grasp_config
        self.lift_height = float(lift_height)
        self.lift_speed = float(lift_speed)
        self.ee_speed = float(ee_speed)
        self.record_on = record
        self.descent = float(descent)
        if observation not in ("calibrated", "raw"):
            raise ValueError(f"observation must be the env's, 'calibrated' or 'raw', got {observation!r}")
        self.observation = observation
        self.descent_speed = float(descent_speed)
        if not 0.0 < self.descent_speed <= ee_speed:
            raise ValueError(f"descent_speed must be in (0, ee_speed = {ee_speed}] m/s, got {descent_speed}")
        self.coordinator: Any = None
        self.orientation = "sideways"

    # ------------------------------------------------------------------ device half
    def reset(self, calibration) -> None:
        # the coordinator is configured on the first tick, once the host has told the device how the hand
        # is held (its reference tables are computed for that gravity direction: R_hand of eq. (5))
        self.calibration = calibration
        self.coordinator = None
        self._command = HandCommand.NONE  # the host sends the grasp command once the hand is in place
        self._sent = False
        self.descended = 0.0
        self._settle = 0
        self._opposed = False
        self.opposing = True
        self.lift = False
        self.phase = Phase.IDLE
        self.lifted = 0.0  # host: how far it has raised the arm [m]
        self._confirmed = False
        self.record = GraspRecord()

    def _configure(self) -> None:
        cal = self.calibration
        args = (cached_channel_tables(self.orientation), list(cal.pairs), cal.metres_per_count, self.thresholds)
        if self.firmware:
            from firmware_port.fsm import FirmwareHandCoordinator
            self.coordinator = FirmwareHandCoordinator(*args, grasp=self.grasp_config)
        else:
            self.coordinator = HandCoordinator(*args, grasp=self.grasp_config)

    def __call__(self, r: TickReading) -> Tuple[np.ndarray, float]:
        if self.coordinator is None:
            self._configure()
        cmd = self._command
        if not self._sent and cmd == HandCommand.NONE:
            # pre-opposition while the host brings the hand into place: the per-finger layer's CMC loop to the
            # grasp type's target, fingers untouched (the grasp layer then finds the thumb opposed)
            target = self.grasp_config.of(GRASP_TYPES[self.grasp]).cmc_target
            hand = self.coordinator.step(r.codes, r.counts, r.tick, None, r.cmc_counts, target,
                                         self.opposing)
            self._record(r, cmd, int(Phase.IDLE), [], hand.events)
            return np.array([float(f.duty) for f in hand.fingers]), float(hand.cmc_duty)
        self._sent = True
        out = self.coordinator.grasp_step(r.codes, r.counts, r.tick, r.cmc_counts, cmd)
        self._command = HandCommand.NONE
        self.lift = out.lift
        self.phase = out.phase
        self._record(r, cmd, int(out.phase), out.hand_events, out.hand.events)
        duties = np.array([float(f.duty) for f in out.hand.fingers])
        return duties, float(out.hand.cmc_duty)

    def _record(self, r: TickReading, cmd, phase: int, hand_events, finger_events) -> None:
        if self.record_on:
            rec = self.record
            rec.hand_events.extend((t, HandEvent(e).name, a) for t, e, a in hand_events)
            rec.finger_events.extend((i, t, e.name) for i, t, e in finger_events)
            rec.phases.append(phase)
            rec.ticks.append(r.tick)
            rec.codes.append(r.codes)  # the tick's own copies (envs.core.TickReading)
            rec.counts.append(r.counts)
            rec.cmc_counts.append(int(r.cmc_counts))
            rec.command.append(int(cmd))

    @property
    def grasp_sent(self) -> bool:
        """The host's grasp command has reached the device (after the pre-opposition and the descent)."""
        return self._sent

    # ------------------------------------------------------------------ host half
    def act(self, obs: Dict[str, np.ndarray], control_dt: float) -> np.ndarray:
        """The host's action for the next step (the device sets the duties; only the arm moves here)."""
        a = np.zeros(ACTION_SIZE, dtype=np.float32)
        if self.coordinator is None:  # before the device's first tick: tell it how the hand is held
            self.orientation = hand_orientation(obs["arm_joints"])
            self._to_descend = self.descent if self.orientation == "sideways" else 0.0
        if not self._sent:
            if self._to_descend > 0.0 and not self._opposed:
                # first the thumb opposes in free space (the encoder at the target), then the hand descends
                self._opposed = thumb_opposed(obs["thumb_rotation"][0], self.calibration, self.observation,
                                              self.grasp_config, GRASP_TYPES[self.grasp])
                return a
            if self.descended < self._to_descend - 1e-9:
                # bring the hand down onto the grasp pose while the thumb opposes
                v = min(self.descent_speed, (self._to_descend - self.descended) / control_dt)
                a[ACTION_LINEAR.start + 2] = -v / self.ee_speed
                self.descended += v * control_dt
            else:
                self._settle += 1
                if self._settle > SETTLE_STEPS:  # the arm's trapezoidal profile has caught up
                    self._command = GRASPS[self.grasp]
            return a
        if self.lift and self.lifted < self.lift_height:
            v = min(self.lift_speed, (self.lift_height - self.lifted) / control_dt)
            a[ACTION_LINEAR.start + 2] = v / self.ee_speed
            self.lifted += v * control_dt
        elif self.lift and not self._confirmed and self.phase == Phase.READY:
            self._command = HandCommand.LIFTED
            self._confirmed = True
        return a

    def estimates(self) -> list:
        return self.coordinator.estimates_all()


def run_episode(env, controller: RuleBasedHandGrasp, seed: int, max_steps: Optional[int] = None,
                keep_obs: bool = False) -> Dict[str, Any]:
    """One episode of ``env`` (a core env whose ``device_controller`` is ``controller``): returns the last
    info, the device's record, the final estimates and, with ``keep_obs``, the stacked observations."""
    if env.device_controller is not controller:
        raise ValueError("the env's device_controller must be the controller")
    obs, info = env.reset(seed=seed)
    dt = 1.0 / env.control_hz
    steps, total = 0, 0.0
    tensions: List[np.ndarray] = []
    infos: List[Dict[str, Any]] = []
    while True:
        obs, r, term, trunc, info = env.step(controller.act(obs, dt))
        total += r
        steps += 1
        if keep_obs:
            tensions.append(obs["tension"].copy())
            infos.append({k: info[k] for k in ("tick", "q", "lift", "digit_forces", "cmc_angle")})
        if term or trunc or (max_steps is not None and steps >= max_steps):
            break
    out = {"info": info, "return": total, "steps": steps, "record": controller.record,
           "estimates": controller.estimates(), "terminated": term, "truncated": trunc}
    if keep_obs:
        out["tension"] = np.concatenate(tensions, axis=0)
        out["infos"] = infos
    return out
