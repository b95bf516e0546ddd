"""The ``Hand`` robot: the five PSF channels of the hand (a :class:`~envs.tendon_bank.TendonBank`) and the
thumb CMC's worm drive with its encoder (paper Section II-B; DESIGN.md "The hand on the arm").

Per 1 kHz tick the hand costs one ``getJointStates`` (every tendon joint, pad and the CMC) and one
``setJointMotorControlArray`` (TORQUE_CONTROL of the tendon joints and pads); the CMC's position loop
(the worm) is written only when its commanded angle changes.

**Thumb CMC** (:class:`WormDrive`): a 603:1 worm gear on a micro gearmotor with a 12 CPR encoder (the
SEAs' motor family, :class:`~hand_urdf.params.MotorParams`). The worm is not back-drivable, so the output
is where the motor has turned it: the drive integrates its own angle (duty -> speed through the motor's
10 ms time constant and 3 % dead band, clipped to the joint's range) and PyBullet holds the joint there
through a stiff position constraint whose force bound is the joint's effort (5 N m, the worm's holding
torque class). The encoder counts motor revolutions: ``12 * 603 / (2 pi)`` = 1151.6 counts per rad of
CMC rotation (0.05 deg per count).

**Calibration the device holds** (:class:`DeviceCalibration`): eq. (3) slope and intercept per PSF channel
(nominal, or fitted on a simulated load cell for a randomised unit, as the paper calibrates), metres of
tendon per encoder count, CMC counts per radian. A policy gets this object, never the unit's true
parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
import pybullet as pb

from hand_urdf.channels import CHANNEL_TABLE, PSF_CHANNELS, THUMB_CMC
from hand_urdf.params import HandParams, MotorParams, SpringPreload, ThumbParams

from .actuator import SeaCalibration
from .bullet_sim import BulletSim
from .finger_bench import calibrate_on_load_cell, randomised_hand
from .tendon_bank import TendonBank

N_PSF = len(PSF_CHANNELS)  # 5 tendon channels
CMC_JOINT = next(c.joints[0] for c in CHANNEL_TABLE if c.kind == THUMB_CMC)


@dataclass(frozen=True)
class DeviceCalibration:
    """What the device knows about its own unit (the firmware's configuration)."""

    tension_slope: Tuple[float, ...]  # N per ADC code, per PSF channel (eq. (3))
    tension_intercept: Tuple[float, ...]  # N, per PSF channel
    metres_per_count: float  # tendon excursion per SEA encoder count [m]
    cmc_counts_per_rad: float  # thumb CMC encoder counts per radian of rotation
    cmc_range: Tuple[float, float]  # CMC joint range [rad]

    def __post_init__(self) -> None:
        # eq. (3)'s constants as arrays once: tension() runs every control step (every tick at 1 kHz)
        object.__setattr__(self, "_slope", np.asarray(self.tension_slope, dtype=np.float64))
        object.__setattr__(self, "_intercept", np.asarray(self.tension_intercept, dtype=np.float64))

    @property
    def pairs(self) -> Tuple[Tuple[float, float], ...]:
        """(slope, intercept) per PSF channel, the coordinator's ``calibrations`` argument."""
        return tuple(zip(self.tension_slope, self.tension_intercept))

    def tension(self, codes: np.ndarray) -> np.ndarray:
        """Eq. (3) per channel [N] for codes of shape (..., 5)."""
        return np.asarray(codes, dtype=np.float64) * self._slope + self._intercept

    def excursion(self, counts: np.ndarray) -> np.ndarray:
        return np.asarray(counts, dtype=np.float64) * self.metres_per_count

    def cmc_angle(self, counts: float) -> float:
        return float(counts) / self.cmc_counts_per_rad

    def cmc_counts(self, angle: float) -> int:
        return int(math.floor(angle * self.cmc_counts_per_rad + 0.5))


class WormDrive:
    """Thumb CMC rotation: non-back-drivable worm gear, position held where the motor turned it."""

    def __init__(self, thumb: ThumbParams, motor: MotorParams, dt: float) -> None:
        self.lo, self.hi = thumb.cmc_range
        self.max_speed = thumb.cmc_speed  # rad/s at full duty
        self.deadband = motor.deadband_duty
        self.blend = 1.0 - math.exp(-dt / motor.time_constant)
        self.dt = dt
        self.counts_per_rad = motor.encoder_cpr * thumb.cmc_worm_ratio / (2.0 * math.pi)
        self.angle = self.lo
        self.speed = 0.0

    def reset(self, angle: Optional[float] = None) -> None:
        self.angle = self.lo if angle is None else min(max(float(angle), self.lo), self.hi)
        self.speed = 0.0

    def step(self, duty: float) -> float:
        """Advance one tick at ``duty`` in [-1, 1]; returns the new angle [rad]."""
        target = 0.0 if abs(duty) < self.deadband else self.max_speed * duty
        self.speed += self.blend * (target - self.speed)
        a = self.angle + self.speed * self.dt
        if a <= self.lo or a >= self.hi:  # the joint's stops: the motor stalls there
            a = min(max(a, self.lo), self.hi)
            self.speed = 0.0
        self.angle = a
        return a

    def counts(self) -> int:
        """Encoder reading (integer counts from the open stop)."""
        return int(math.floor((self.angle - self.lo) * self.counts_per_rad + 0.5))


class Hand:
    """The hand robot on an already loaded body (``hand.urdf`` or the arm+hand multibody).

    ``sense()`` after each physics step returns the device's readings of the tick: ADC codes (5,),
    SEA encoder counts (5,) and the CMC encoder count; ``actuate(duties, cmc_duty)`` before each step.
    """

    def __init__(self, sim: BulletSim, body: int, hand: HandParams, preload: SpringPreload,
                 rng: np.random.Generator, sensor_noise: bool = True, randomise: bool = False,
                 routing_friction: float = 0.0, backend: str = "c", skew: bool = True) -> None:
        self.nominal = hand
        unit = randomised_hand(hand, rng) if randomise else hand
        self.params = unit
        cals = [calibrate_on_load_cell(unit, rng) if randomise else SeaCalibration.nominal(unit.sea, unit.sensor)
                for _ in range(N_PSF)]
        self.sim = sim
        self.body = body
        joints = sim.joint_indices(body)
        if CMC_JOINT not in joints:
            raise ValueError(f"body {body} has no {CMC_JOINT!r} joint: not a hand")
        self.cmc_joint = joints[CMC_JOINT]
        self.bank = TendonBank.for_hand(sim, body, unit, preload, cals, rng if sensor_noise else None,
                                        sensor_noise=sensor_noise, routing_friction=routing_friction,
                                        extra_joints=(self.cmc_joint,), backend=backend, skew=skew)
        self.cmc = WormDrive(unit.thumb, unit.motor, sim.dt)
        self.calibration = DeviceCalibration(
            tension_slope=tuple(c.slope for c in cals), tension_intercept=tuple(c.intercept for c in cals),
            metres_per_count=unit.motor.excursion_per_count, cmc_counts_per_rad=self.cmc.counts_per_rad,
            cmc_range=tuple(unit.thumb.cmc_range))
        info = sim.client.getJointInfo(body, self.cmc_joint)
        self._cmc_force = float(info[10]) if info[10] > 0 else 5.0
        self._set_motor = sim.client.setJointMotorControl2
        self._cid = sim.client._client
        self._cmc_written = math.nan
        self.codes = np.zeros(N_PSF, dtype=np.int64)
        self.counts = np.zeros(N_PSF, dtype=np.int64)
        self.cmc_counts = 0

    def reset(self, cmc_angle: Optional[float] = None) -> None:
        self.cmc.reset(cmc_angle)
        self.sim.client.resetJointState(self.body, self.cmc_joint, self.cmc.angle, 0.0)
        self._cmc_written = math.nan
        self._hold_cmc()
        self.bank.reset()
        self.codes, self.counts = self.bank.sense()
        self.cmc_counts = self.cmc.counts()

    def _hold_cmc(self) -> None:
        a = self.cmc.angle
        if a != self._cmc_written:
            self._set_motor(self.body, self.cmc_joint, pb.POSITION_CONTROL, targetPosition=a, targetVelocity=0.0,
                            force=self._cmc_force, positionGain=1.0, velocityGain=1.0, physicsClientId=self._cid)
            self._cmc_written = a

    def actuate(self, duties: Sequence[float], cmc_duty: float) -> None:
        """Before the step: tendon torques for the five channels, motors advance, CMC moves."""
        self.bank.actuate(duties)
        self.cmc.step(cmc_duty)
        self._hold_cmc()

    def sense(self) -> Tuple[np.ndarray, np.ndarray, int]:
        """After the step: (codes (5,), counts (5,), cmc_counts)."""
        self.codes, self.counts = self.bank.sense()
        self.cmc_counts = self.cmc.counts()
        return self.codes, self.counts, self.cmc_counts

    @property
    def cmc_angle_true(self) -> float:
        """The CMC joint's angle in the engine [rad] (ground truth; read in the bank's one call)."""
        return float(self.bank.extra_q[0])
