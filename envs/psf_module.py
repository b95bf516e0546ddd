"""The PSF module in PyBullet: one digit body driven through its tendon by an MPC-SEA.

The single-digit reference of the plant: the envs run their channels on :class:`envs.tendon_bank.TendonBank`
(one joint read and one torque write per tick for all channels of a body, compiled by default), which
``tests/test_tendon_bank.py`` holds bit-identical to this class, one channel on every bench module and five
on ``hand.urdf``.

Two kinds of PSF channel share this class (the hand's five channels, ``policies.reference_tables.CHANNELS``):

* a finger (:class:`~hand_urdf.params.FingerParams`): two tendon joints ``{prefix}_mcp``, ``{prefix}_pip``
  and the pad ``{prefix}_pad``; tendon l(q1, q2) of eqs. (5)-(9);
* the thumb IP (:class:`~hand_urdf.params.ThumbParams`): one tendon joint ``{prefix}_ip`` and the pad
  ``{prefix}_pad``; tendon l_ip(q) (:func:`~hand_urdf.tendon.l_thumb_ip`, the cable arriving from its own
  SEA over an idler); the spring preload is the thumb's own (``ThumbParams.ip_preload_deg``).

Whatever the kind, the module's state has the same three slots, ``q = [q1, q2, pad]`` (and ``qd``,
``moment_arms = (dl/dq1, dl/dq2)``, ``torques``), so that everything downstream (the env's info, its
divergence check, the state machine's tables) reads one layout. For the thumb q1 is the IP angle and q2 the
constant initial angle with zero arm, velocity and torque: the same convention as the thumb's reference
profile and tables (``q2`` there is the initial angle on every row). PyBullet only ever sees the joints the
body has, so the thumb costs one joint less per tick.

Per 1 kHz tick (``sense`` then ``actuate``):

1. one ``getJointStates`` call reads the tendon joints and the pad;
2. the tendon layer computes l(q) and the moment arms (eqs. (5)-(9), or the thumb's l_ip); the SEA's sliding block
   (:class:`~envs.actuator.SlidingBlock`: springs k_sea in parallel with the block's viscous friction, in
   series with the cable k_c) advances one tick implicitly to the stretch x - l, giving the cable tension T
   and the block displacement that the potentiometer reads (encoder count, ADC code);
3. the controller picks a duty; joint torques ``tau_j = T * dl/dq_j - k_j (q_pre,j + q_j - q_init)
   - c_j qdot_j`` and the pad's spring force are written in one ``setJointMotorControlArray`` call; routing
   friction, when on, is a Coulomb friction solved by PyBullet's constraint solver (each joint's velocity
   motor with target 0 and a force bound ``mu * T * |dl/dq_j|``); the motor integrates the excursion;
   PyBullet steps.

The torsional springs are the two extension springs per joint of Table I with the preload angles of the
chosen preload (energy eq. (4)). Gravity comes from the engine. Every force the finger sees explicitly is
a spring whose ``omega * dt`` stays well below the symplectic-Euler bound of 2 (the cable, the pad); the
dampers and friction that would be stiff velocity feedback at 1 kHz are implicit (``docs/design_notes.md``,
"Numerical robustness").
"""

from __future__ import annotations

import math
import numbers
from typing import Tuple

import numpy as np
import pybullet as pb

from hand_urdf.params import FingerParams, HandParams, SpringPreload, ThumbParams, phalanx_masses
from hand_urdf.tendon import TendonPath

from .actuator import Encoder, GearMotor, SeaCalibration, SeriesElasticActuator, SlidingBlock, TensionSensor
from .bullet_sim import BulletSim


_STOP_BAND = 0.5 * math.pi / 180.0  # rad
_ON_STOP = 1.0e-4  # rad: a joint this close to a limit rests on it (PyBullet holds it within ~1e-6 rad)


def check_routing_friction(value: object) -> float:
    """``routing_friction`` as a float, or a clear error: a real, finite number in [0, 1) (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"routing_friction must be a real number in [0, 1), got {value!r}")
    mu = float(value)
    if not (math.isfinite(mu) and 0.0 <= mu < 1.0):
        raise ValueError(f"routing_friction must be a finite number in [0, 1), got {value!r}")
    return mu


def digit_constants(digit: FingerParams | ThumbParams, hand: HandParams, preload: SpringPreload | None
                    ) -> Tuple[Tuple[float, float], Tuple[float, float], Tuple[float, float]]:
    """Per-joint constants of a digit's (q1, q2) slots: (spring zero [rad], viscous damping [N*m*s/rad],
    point-mass inertia about the joint [kg*m^2]).

    The spring zero is ``q_init - preload`` (eq. (4)): a finger's from its :class:`SpringPreload`, the
    thumb's from ``ThumbParams.ip_preload_deg`` (slot 2 is a placeholder there: the thumb has no second
    joint, its torque stays 0). The inertia (MCP: both phalanges, PIP: the distal one with its pad; the
    thumb IP: distal phalanx and pad as ThumbEnergy and the URDF builder place them) sets the stop band's
    damping. Shared by :class:`PsfModule` and :class:`envs.tendon_bank.TendonBank`.
    """
    q0 = digit.initial_angle
    if isinstance(digit, ThumbParams):
        pad = hand.pad
        pad_len = digit.distal_length * (1.0 - pad.start_fraction)
        pad_u, pad_v = digit.distal_length - pad_len / 2.0, digit.thickness / 2.0 + pad.thickness / 2.0
        inertia = (digit.distal_mass * (digit.distal_length / 2.0) ** 2 + pad.mass * (pad_u ** 2 + pad_v ** 2), 0.0)
        return (q0 - digit.ip_preload_deg * math.pi / 180.0, q0), (digit.ip_damping, 0.0), inertia
    inert = [0.0, 0.0]
    for link, mass, (cu, cv) in phalanx_masses(digit, hand.pad):
        if link == 1:
            inert[1] += mass * (cu * cu + cv * cv)
            pu = digit.proximal_length + cu
            inert[0] += mass * (pu * pu + cv * cv)
        else:
            inert[0] += mass * (cu * cu + cv * cv)
    return (q0 - preload.mcp, q0 - preload.pip), (digit.mcp_damping, digit.pip_damping), (inert[0], inert[1])


class PsfModule:
    """Tendon, SEA, motor and sensors of one digit (a finger or the thumb IP) whose body is already loaded
    in ``sim``.

    ``digit`` is a :class:`FingerParams` (joints ``{prefix}_mcp``, ``{prefix}_pip``, ``{prefix}_pad``,
    links ``{prefix}_proximal``, ``{prefix}_distal``, ``{prefix}_pad``; URDF convention of
    :mod:`hand_urdf.urdf_builder`) with a :class:`SpringPreload`, or a :class:`ThumbParams` (joints
    ``{prefix}_ip``, ``{prefix}_pad``, links ``{prefix}_distal``, ``{prefix}_pad``; ``preload`` must be None:
    the thumb has one spring preload, ``ThumbParams.ip_preload_deg``). The thumb has no proximal phalanx:
    ``proximal_link`` is None. ``routing_friction`` is a Coulomb coefficient in [0, 1): each tendon joint
    loses up to ``mu * T * |dl/dq|`` of tendon torque against its motion, and a joint at rest holds until
    the net torque exceeds that bound (0 = the paper's frictionless model).
    """

    def __init__(self, sim: BulletSim, body: int, prefix: str, digit: FingerParams | ThumbParams,
                 hand: HandParams, preload: SpringPreload | None, calibration: SeaCalibration,
                 rng: np.random.Generator | None, sensor_noise: bool = True, routing_friction: float = 0.0) -> None:
        routing_friction = check_routing_friction(routing_friction)
        if not isinstance(sensor_noise, bool):
            raise TypeError(f"sensor_noise must be a bool, got {sensor_noise!r}")
        self.is_thumb = isinstance(digit, ThumbParams)
        if not self.is_thumb and not isinstance(digit, FingerParams):
            raise TypeError(f"digit must be a FingerParams or a ThumbParams, got {type(digit).__name__}")
        if self.is_thumb and preload is not None:
            raise ValueError("the thumb IP has one spring preload (ThumbParams.ip_preload_deg): pass preload=None")
        if not self.is_thumb and not isinstance(preload, SpringPreload):
            raise TypeError(f"a finger needs a SpringPreload, got {preload!r}")
        self.sim = sim
        self.body = body
        self.finger = digit  # FingerParams or ThumbParams (the name predates the thumb)
        self._path = TendonPath(digit)  # l(q) and the moment arms with the routing's constants bound once
        self.hand = hand
        self.preload = preload
        self.calibration = calibration
        self.routing_friction = routing_friction
        idx = sim.joint_indices(body)
        links = sim.link_indices(body)
        self._spring_zero, self._damping, inertia = digit_constants(digit, hand, preload)
        if self.is_thumb:
            self.joints = [idx[f"{prefix}_ip"], idx[f"{prefix}_pad"]]
            self._tendon_joints = self.joints[:1]
            self.proximal_link: int | None = None
        else:
            self.joints = [idx[f"{prefix}_mcp"], idx[f"{prefix}_pip"], idx[f"{prefix}_pad"]]
            self._tendon_joints = self.joints[:2]
            self.proximal_link = links[f"{prefix}_proximal"]
        q0 = digit.initial_angle
        self._n = len(self._tendon_joints)  # tendon joints the body has: 2 (finger) or 1 (thumb IP)
        self._slots = range(self._n)
        # the joint limits as the engine has them (URDF): extension stop and RoM [rad]
        self._limits = tuple(tuple(sim.client.getJointInfo(body, j)[8:10]) for j in self._tendon_joints)
        self._zero_velocities = [0.0] * self._n
        self.distal_links = (links[f"{prefix}_distal"], links[f"{prefix}_pad"])
        sim.free_joints(body, self.joints)
        self.motor = GearMotor(hand.motor, sim.dt)
        self.encoder = Encoder(hand.motor)
        self.sea = SeriesElasticActuator(hand.sea)
        self.block = SlidingBlock(hand.sea, sim.dt)
        self._block_due = False  # a tick has passed since the block last advanced
        self.sensor = TensionSensor(hand.sensor, rng, noise=sensor_noise)
        self._k = hand.springs.joint_stiffness
        # a quarter of the explicit-stability bound I/dt, with I the point-mass inertia about each joint
        self._stop_damping = tuple(0.25 * inert / sim.dt for inert in inertia)
        self.tension = 0.0  # cable tension [N] (elastic + block friction): what the joints and motor feel
        self.elastic_tension = 0.0  # spring part [N]: what moves the block and so the potentiometer
        self.q = [q0, q0, 0.0]  # [q1, q2, pad]: rad, rad, m (thumb: [IP, initial angle, pad])
        self.qd = [0.0, 0.0, 0.0]
        self.tendon_length = 0.0
        self.moment_arms = (0.0, 0.0)
        self.torques = (0.0, 0.0)

    def reset(self) -> None:
        c = self.sim.client
        q0 = self.finger.initial_angle
        for j, q in zip(self.joints, (q0,) * self._n + (0.0,)):
            c.resetJointState(self.body, j, q, 0.0)
        self.motor.reset()
        self.block.reset()
        self._block_due = False
        self.sense()

    def sense(self) -> Tuple[int, int]:
        """Read the joints once and update tendon state; returns (ADC code, encoder count)."""
        states = self.sim.client.getJointStates(self.body, self.joints)
        if self.is_thumb:
            # one tendon joint: slot 2 stays the initial angle at rest (the tables' q2 convention)
            (q, qd), (p, pd) = states[0][:2], states[1][:2]
            self.q = [q, self.q[1], p]
            self.qd = [qd, 0.0, pd]
            length, m1, _ = self._path(q, 0.0)
            self.moment_arms = (m1, 0.0)
        else:
            self.q = [s[0] for s in states]
            self.qd = [s[1] for s in states]
            length, m1, m2 = self._path(self.q[0], self.q[1])
            self.moment_arms = (m1, m2)
        self.tendon_length = length
        block = self.block
        if self._block_due:
            # once per tick, whatever the number of sense() calls: the block is a state
            block.step(self.motor.excursion - length)
            self._block_due = False
        self.tension = block.tension
        self.elastic_tension = block.elastic_tension
        disp = block.block_displacement
        if disp != disp:  # NaN from a diverged state: read the block at rest, the env truncates on the state
            disp = 0.0
        return self.sensor.code(disp), self.encoder.counts(self.motor.excursion)

    def joint_torques(self) -> Tuple[float, float]:
        """Tendon minus spring, damping and friction torques [N*m] at the last sensed state (q1, q2 slots;
        the thumb's q2 slot is 0)."""
        t = self.tension
        out = [0.0, 0.0]
        stop = self.finger.initial_angle
        for i in self._slots:
            tau = t * self.moment_arms[i] - self._k * (self.q[i] - self._spring_zero[i]) - self._damping[i] * self.qd[i]
            if tau < 0.0 and self.q[i] < stop + _STOP_BAND:
                # on the extension stop the stop reacts the spring preload: fade the torque pushing into
                # it out over the last 0.5 deg (PyBullet's soft joint limit alone lets the preload sink the
                # joint ~0.7 deg past the stop; cutting the torque off at the stop makes it chatter)
                above = self.q[i] - stop
                tau *= max(0.0, above) / _STOP_BAND
                if above > 0.0:
                    # ... and damp the joint inside that band, or it keeps bouncing on PyBullet's limit
                    # (below the stop the limit constraint alone acts: damping there fights it and chatters)
                    tau -= self._stop_damping[i] * self.qd[i]
            out[i] = tau
        return out[0], out[1]

    def pad_force(self) -> float:
        """Silicone pad: spring + damper along its compression axis [N]."""
        pad = self.hand.pad
        return -pad.stiffness * self.q[2] - pad.damping * self.qd[2]

    def friction_bounds(self) -> Tuple[float, ...]:
        """Largest routing-friction torque [N*m] each tendon joint can take this tick (Coulomb,
        mu * T * |dl/dq|): one per joint the body has (2 for a finger, 1 for the thumb).

        Zero for a joint pressed onto one of its stops (within 0.5 deg, net torque into it): the stop holds it
        still, and a friction constraint beside the limit constraint makes the solver's split between them
        arbitrary (on both upper limits the PIP was kicked 0.95 deg past its RoM every ~60 ticks).
        """
        f = self.routing_friction * self.tension
        out = [f * abs(self.moment_arms[i]) for i in self._slots]
        for i in self._slots:
            tau, q = self.torques[i], self.q[i]
            lo, hi = self._limits[i]
            if (tau > 0.0 and q > hi - _ON_STOP) or (tau < 0.0 and q < lo + _ON_STOP):
                out[i] = 0.0
        return tuple(out)

    def actuate(self, duty: float) -> None:
        """Write joint torques for this tick and advance the motor (call before ``sim.step``)."""
        self.torques = self.joint_torques()
        c = self.sim.client
        if self.routing_friction:
            # Coulomb friction as a velocity constraint with a force bound: the solver applies exactly what
            # stops the joint, up to the bound, so friction can never exceed and reverse the net torque
            # within a tick (the former mu*T*arm*tanh(qd/0.05) was a velocity feedback of gain
            # mu*T*arm/0.05, ~27 x the explicit bound I/dt at 20 N, and chattered into divergence)
            c.setJointMotorControlArray(self.body, self._tendon_joints, pb.VELOCITY_CONTROL,
                                        targetVelocities=self._zero_velocities, forces=list(self.friction_bounds()))
        if self.is_thumb:
            forces = [self.torques[0], self.pad_force()]
        else:
            forces = [self.torques[0], self.torques[1], self.pad_force()]
        c.setJointMotorControlArray(self.body, self.joints, pb.TORQUE_CONTROL, forces=forces)
        self.motor.step(duty, self.tension)
        self._block_due = True

    def measured_tension(self, code: int) -> float:
        """Device tension [N] from an ADC code via the eq. (3) calibration."""
        return self.calibration.tension(code)

    def measured_excursion(self, counts: int) -> float:
        """Device excursion [m] from encoder counts."""
        return self.encoder.excursion(counts)
