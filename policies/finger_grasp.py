"""The rule-based baseline of ``TendonHand/FingerGrasp-v0``: the paper's per-finger state machine (Section
III-B/C; :class:`policies.state_machine.FingerStateMachine`, or the C firmware through ``machine_factory``) as a
1 kHz device controller, with its loading target inside the task's holding band.

It sees what the device sees: each tick's raw ADC code and encoder count, and the unit's eq. (3) calibration
(given by the env's ``reset``). It flexes at full duty, detects contact from the residual to the reference
profile (R_prox, R_dist), estimates the joint angles (eqs. (10)-(11)), loads toward ``target_tension`` and
stops the motor there (HOLD; the gearbox holds the spool), or halts earlier on a soft object (the paper's
soft halt, HALTED_SOFT, when no rigid slope showed within ``rigid_eval_tension`` of the distal contact) or on
instability. This module imports neither ``envs`` nor pybullet.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from typing import Any, Callable, Optional, Tuple

import numpy as np

from hand_urdf.params import DEFAULT_HAND

from .reference_tables import FingerTables, build_tables
from .state_machine import Command, Estimates, FingerStateMachine, State, Thresholds

THUMB = "thumb"  # the env's name of the thumb IP channel (build_tables calls it "thumb_ip")
MachineFactory = Callable[..., Any]  # (tables, slope, intercept, metres_per_count, thresholds) -> machine


@lru_cache(maxsize=None)
def default_tables(finger: str) -> FingerTables:
    """The channel's reference tables (default preload, sideways bench), built once per process (~2 s each):
    the machines only read them."""
    return build_tables("thumb_ip" if finger == THUMB else finger)


class RuleBasedFingerGrasp:
    """A per-tick device controller for ``FingerGraspEnv(device_controller=...)``.

    ``band`` (lo, hi) [N]: the task's holding band; the loading target is ``target`` (default the band's
    centre), which must lie inside it. ``metres_per_count`` [m/count]: the SEA encoder's resolution (the
    hand's ``motor.excursion_per_count``; the device knows it). ``machine_factory``: the state machine class
    (default the Python golden model; ``firmware_port.fsm.FirmwareFingerStateMachine`` runs the C firmware,
    software in the loop, bit-identical). ``thresholds``: the paper's and ours
    (:class:`~policies.state_machine.Thresholds`), with ``target_tension`` replaced by ``target``.

    Call protocol (the env's): ``reset(calibration)`` at every episode start (an object with ``.slope``
    [N/code] and ``.intercept`` [N], eq. (3)), then ``__call__(reading) -> duty`` once per 1 ms tick with
    ``reading.tick``, ``reading.code``, ``reading.count``. The first tick after a reset sends START.
    """

    def __init__(self, finger: str = "middle", band: Tuple[float, float] = (12.0, 18.0),
                 target: Optional[float] = None, machine_factory: Optional[MachineFactory] = None,
                 thresholds: Thresholds = Thresholds(), metres_per_count: Optional[float] = None,
                 tables: Optional[FingerTables] = None) -> None:
        lo, hi = (float(b) for b in band)
        if not 0.0 < lo < hi:
            raise ValueError(f"band must be (lo, hi) with 0 < lo < hi [N], got {band!r}")
        target = 0.5 * (lo + hi) if target is None else float(target)
        if not lo <= target <= hi:
            raise ValueError(f"target {target} N must lie inside the band {band!r}")
        self.finger = finger
        self.band = (lo, hi)
        self.target = target
        self.thresholds = dataclasses.replace(thresholds, target_tension=target)
        self.tables = tables if tables is not None else default_tables(finger)
        if metres_per_count is None:  # the nominal encoder: exact for every unit (the env does not randomise it)
            metres_per_count = DEFAULT_HAND.motor.excursion_per_count
        self.metres_per_count = float(metres_per_count)
        self.machine_factory: MachineFactory = machine_factory if machine_factory is not None else FingerStateMachine
        self.machine = None
        self._started = False

    def reset(self, calibration: Any) -> None:
        """A fresh machine on the unit's eq. (3) calibration (``.slope``, ``.intercept``)."""
        self.machine = self.machine_factory(self.tables, calibration.slope, calibration.intercept,
                                            self.metres_per_count, self.thresholds)
        self._started = False

    def __call__(self, reading: Any) -> float:
        if self.machine is None:
            raise RuntimeError("reset(calibration) must be called before the first tick")
        command = Command.NONE if self._started else Command.START
        self._started = True
        out = self.machine.step(int(reading.code), int(reading.count), int(reading.tick), command)
        return float(out.duty)

    def host_action(self, obs: Any = None) -> np.ndarray:
        """The host's action for each env step: zeros (the device controller drives every tick)."""
        return np.zeros(1, dtype=np.float32)

    @property
    def state(self) -> State:
        """The machine's state (IDLE before the first tick)."""
        return State.IDLE if self.machine is None else State(self.machine.state)

    def estimates(self) -> Optional[Estimates]:
        """The estimator's report (contact, angles, stiffness), None before the first reset."""
        return None if self.machine is None else self.machine.est
