"""The PSF module in PyBullet: one finger body driven through its tendon by an MPC-SEA.

Per 1 kHz tick (``sense`` then ``actuate``):

1. one ``getJointStates`` call reads MCP, PIP and pad joints;
2. the tendon layer computes l(q) and the moment arms (eqs. (5)-(9)), the SEA tension
   T = k_t * (x - l) + c_b * d(x - l)/dt (tension only; k_t the springs in series with the cable, c_b the
   sliding block's viscous friction), and the sensor readings (encoder count, ADC code) from the
   elastic part k_t * (x - l) that moves the block;
3. the controller picks a duty; joint torques ``tau_j = T * dl/dq_j - k_j (q_pre,j + q_j - q_init)
   - c_j qdot_j`` (minus optional routing friction) and the pad's spring force are written in one
   ``setJointMotorControlArray`` call; the motor integrates the excursion; PyBullet steps.

The torsional springs are the two extension springs per joint of Table I with the preload angles of the
chosen preload (energy eq. (4)). Gravity comes from the engine.
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np
import pybullet as pb

from hand_urdf.params import FingerParams, HandParams, SpringPreload, phalanx_masses
from hand_urdf.tendon import tendon_length_and_moment_arms

from .actuator import Encoder, GearMotor, SeaCalibration, SeriesElasticActuator, TensionSensor
from .bullet_sim import BulletSim


_STOP_BAND = 0.5 * math.pi / 180.0  # rad


class PsfModule:
    """Tendon, SEA, motor and sensors of one finger whose body is already loaded in ``sim``.

    ``prefix`` names the joints ``{prefix}_mcp``, ``{prefix}_pip``, ``{prefix}_pad`` (URDF convention
    of :mod:`hand_urdf.urdf_builder`). ``routing_friction`` is a Coulomb coefficient: each joint loses
    ``mu * T * dl/dq`` of tendon torque against its motion (0 = the paper's frictionless model).
    """

    def __init__(self, sim: BulletSim, body: int, prefix: str, finger: FingerParams, hand: HandParams,
                 preload: SpringPreload, calibration: SeaCalibration, rng: np.random.Generator | None,
                 sensor_noise: bool = True, routing_friction: float = 0.0) -> None:
        if routing_friction < 0.0 or routing_friction >= 1.0:
            raise ValueError(f"routing_friction must be in [0, 1), got {routing_friction}")
        self.sim = sim
        self.body = body
        self.finger = finger
        self.hand = hand
        self.preload = preload
        self.calibration = calibration
        self.routing_friction = routing_friction
        idx = sim.joint_indices(body)
        self.joints = [idx[f"{prefix}_mcp"], idx[f"{prefix}_pip"], idx[f"{prefix}_pad"]]
        links = sim.link_indices(body)
        self.proximal_link = links[f"{prefix}_proximal"]
        self.distal_links = (links[f"{prefix}_distal"], links[f"{prefix}_pad"])
        sim.free_joints(body, self.joints)
        self.motor = GearMotor(hand.motor, sim.dt)
        self.encoder = Encoder(hand.motor)
        self.sea = SeriesElasticActuator(hand.sea)
        self.sensor = TensionSensor(hand.sensor, rng, noise=sensor_noise)
        self._k = hand.springs.joint_stiffness
        self._spring_zero = (finger.initial_angle - preload.mcp, finger.initial_angle - preload.pip)
        self._damping = (finger.mcp_damping, finger.pip_damping)
        # a quarter of the explicit-stability bound I/dt, with I the point-mass inertia about each joint
        inertia = [0.0, 0.0]
        for link, mass, (cu, cv) in phalanx_masses(finger, hand.pad):
            if link == 1:
                inertia[1] += mass * (cu * cu + cv * cv)
                pu = finger.proximal_length + cu
                inertia[0] += mass * (pu * pu + cv * cv)
            else:
                inertia[0] += mass * (cu * cu + cv * cv)
        self._stop_damping = tuple(0.25 * inert / sim.dt for inert in inertia)
        self._block_damping = hand.sea.block_damping
        self.tension = 0.0  # cable tension [N] (elastic + block friction): what the joints and motor feel
        self.elastic_tension = 0.0  # spring part [N]: what moves the block and so the potentiometer
        self.q = [finger.initial_angle, finger.initial_angle, 0.0]
        self.qd = [0.0, 0.0, 0.0]
        self.tendon_length = 0.0
        self.moment_arms = (0.0, 0.0)
        self.torques = (0.0, 0.0)

    def reset(self) -> None:
        c = self.sim.client
        q0 = self.finger.initial_angle
        for j, q in zip(self.joints, (q0, q0, 0.0)):
            c.resetJointState(self.body, j, q, 0.0)
        self.motor.reset()
        self.sense()

    def sense(self) -> Tuple[int, int]:
        """Read the joints once and update tendon state; returns (ADC code, encoder count)."""
        states = self.sim.client.getJointStates(self.body, self.joints)
        self.q = [s[0] for s in states]
        self.qd = [s[1] for s in states]
        length, m1, m2 = tendon_length_and_moment_arms(self.q[0], self.q[1], self.finger)
        self.tendon_length = length
        self.moment_arms = (m1, m2)
        stretch = self.motor.excursion - length
        elastic = self.sea.tension(stretch)
        if elastic > 0.0:
            rate = self.motor.speed - (m1 * self.qd[0] + m2 * self.qd[1])
            self.tension = max(0.0, elastic + self._block_damping * rate)
        else:
            self.tension = 0.0
        self.elastic_tension = elastic
        return self.sensor.code(self.sea.block_displacement(stretch)), self.encoder.counts(self.motor.excursion)

    def joint_torques(self) -> Tuple[float, float]:
        """Tendon minus spring, damping and friction torques [N*m] at the last sensed state."""
        t = self.tension
        out = []
        stop = self.finger.initial_angle
        for i in (0, 1):
            tau = t * self.moment_arms[i] - self._k * (self.q[i] - self._spring_zero[i]) - self._damping[i] * self.qd[i]
            if self.routing_friction:
                # smooth Coulomb law: full friction above ~0.05 rad/s, continuous through zero
                tau -= self.routing_friction * t * self.moment_arms[i] * math.tanh(self.qd[i] / 0.05)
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
            out.append(tau)
        return out[0], out[1]

    def pad_force(self) -> float:
        """Silicone pad: spring + damper along its compression axis [N]."""
        pad = self.hand.pad
        return -pad.stiffness * self.q[2] - pad.damping * self.qd[2]

    def actuate(self, duty: float) -> None:
        """Write joint torques for this tick and advance the motor (call before ``sim.step``)."""
        self.torques = self.joint_torques()
        self.sim.client.setJointMotorControlArray(self.body, self.joints, pb.TORQUE_CONTROL,
                                                  forces=[self.torques[0], self.torques[1], self.pad_force()])
        self.motor.step(duty, self.tension)

    def measured_tension(self, code: int) -> float:
        """Device tension [N] from an ADC code via the eq. (3) calibration."""
        return self.calibration.tension(code)

    def measured_excursion(self, counts: int) -> float:
        """Device excursion [m] from encoder counts."""
        return self.encoder.excursion(counts)
