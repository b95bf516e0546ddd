"""The tendon bank: N PSF channels (fingers and the thumb IP) of one PyBullet body per 1 kHz tick.

The physics is :class:`envs.psf_module.PsfModule`'s, channel for channel (paper eqs. (1)-(9)): tendon
length l(q) and moment arms dl/dq of eqs. (5)-(9) (:class:`hand_urdf.tendon.TendonPath`, the thumb's l_ip),
the SEA's sliding block integrated implicitly to the stretch x - l (:class:`~envs.actuator.SlidingBlock`),
the gearmotor's speed-torque line (:class:`~envs.actuator.GearMotor`), the encoder and the potentiometer +
ADS1015 code of eq. (1) (:class:`~envs.actuator.TensionSensor`), joint torques
``tau_j = T dl/dq_j - k_j (q_j - q_zero,j) - c_j qdot_j`` with the extension-stop band, the pad's spring
and damper, and routing friction as a force-bounded velocity constraint (``mu T |dl/dq_j|``). What the
bank changes is the I/O: per tick ONE ``getJointStates`` for every channel joint (and ``extra_joints``,
e.g. the thumb CMC, read in the same call), ONE ``setJointMotorControlArray`` (TORQUE_CONTROL) for every
channel joint, and, with routing friction on, ONE VELOCITY_CONTROL call for every tendon joint. The
bound pybullet functions are cached with the client's id (no ``BulletClient.__getattr__`` wrapper per
call).

Two backends compute the same per-tick plant math:

* ``backend="python"``: the readable reference model, one :class:`_RefChannel` per channel built from the
  same actuator classes as :class:`PsfModule` (so a one-channel bank is PsfModule, bit for bit);
* ``backend="c"`` (default): the compiled twin ``envs._bank._tendon_bank`` (cffi, ``envs/_bank/
  tendon_bank.c``) on preallocated buffers, bit-identical to the reference on the same inputs and seed
  (``tests/test_tendon_bank.py``: long random and scripted runs on every channel, friction on/off, skew
  on/off). Python's ``math.hypot`` (CPython 3.11's compensated ``vector_norm``) is ported step for step;
  the other functions are libm's, which ``math`` calls too.

**Sensor timing (skew).** The device samples the five potentiometers with two multiplexed ADS1015s
(:mod:`hand_urdf.channels`: a channel in conversion slot k is sampled ``s_k = k / 3300`` s after the tick
starts, :attr:`Channel.sample_skew` 0, 0.303, 0.606 ms). Model: the conversion of channel k runs during
the tick, so the code the controller gets after the step that ends at tick t+1 is the potentiometer
sampled at ``t + s_k``: the block displacement linearly interpolated between tick t and tick t+1,
``d = d_t + (s_k / dt) (d_{t+1} - d_t)``. A slot-0 channel is one tick old (the control law of tick t+1
runs on conversions started at tick t). After :meth:`TendonBank.reset` both ends are the rest state. With
``sample_skew=None`` the reading is the current block displacement (zero latency, PsfModule's behaviour).
The encoder is a counter, read at the tick. ADC noise: each channel draws its own blocks of 4096 standard
normals from ``rng`` when its block runs out, channels in bank order (the same draws as N PsfModules
sharing ``rng``, constructed in bank order).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np
import pybullet as pb

from hand_urdf.channels import CHANNELS_BY_NAME, FINGER, PSF_CHANNELS, THUMB_IP
from hand_urdf.params import FingerParams, HandParams, SpringPreload, ThumbParams
from hand_urdf.tendon import TendonPath

from .actuator import Encoder, GearMotor, SeaCalibration, SlidingBlock, TensionSensor
from .bullet_sim import BulletSim
from .psf_module import _ON_STOP, _STOP_BAND, check_routing_friction, digit_constants

KINDS = (FINGER, THUMB_IP)
BACKENDS = ("c", "python")
NOISE_BLOCK = TensionSensor._BLOCK  # standard normals drawn per refill (as TensionSensor)


@dataclass(frozen=True)
class BankChannel:
    """One PSF channel of a bank.

    ``joints``: joint names in the body, the tendon joints proximal first then the pad (a finger:
    ``(mcp, pip, pad)``; the thumb IP: ``(ip, pad)``). ``preload``: a finger's :class:`SpringPreload`, None
    for the thumb IP (its one preload is ``ThumbParams.ip_preload_deg``). ``sample_skew`` [s]: when in the
    tick the potentiometer is sampled (module docstring), None for a zero-latency reading.
    """

    name: str
    kind: str  # "finger" or "thumb_ip"
    params: FingerParams | ThumbParams
    preload: SpringPreload | None
    calibration: SeaCalibration
    joints: Tuple[str, ...]
    sample_skew: Optional[float] = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"BankChannel.name must be a non-empty str, got {self.name!r}")
        if self.kind not in KINDS:
            raise ValueError(f"channel {self.name!r}: kind must be one of {list(KINDS)}, got {self.kind!r}")
        if self.kind == FINGER:
            if not isinstance(self.params, FingerParams):
                raise TypeError(f"channel {self.name!r}: a finger needs FingerParams, got "
                                f"{type(self.params).__name__}")
            if not isinstance(self.preload, SpringPreload):
                raise TypeError(f"channel {self.name!r}: a finger needs a SpringPreload, got {self.preload!r}")
        else:
            if not isinstance(self.params, ThumbParams):
                raise TypeError(f"channel {self.name!r}: the thumb IP needs ThumbParams, got "
                                f"{type(self.params).__name__}")
            if self.preload is not None:
                raise ValueError(f"channel {self.name!r}: the thumb IP has one spring preload "
                                 "(ThumbParams.ip_preload_deg): preload must be None")
        if not isinstance(self.calibration, SeaCalibration):
            raise TypeError(f"channel {self.name!r}: calibration must be a SeaCalibration, got "
                            f"{type(self.calibration).__name__}")
        n = 3 if self.kind == FINGER else 2
        if (not isinstance(self.joints, tuple) or len(self.joints) != n
                or not all(isinstance(j, str) for j in self.joints)):
            raise ValueError(f"channel {self.name!r}: joints must be a tuple of {n} joint names (tendon joints, "
                             f"then the pad), got {self.joints!r}")
        if len(set(self.joints)) != n:
            raise ValueError(f"channel {self.name!r}: joint names repeat: {self.joints!r}")
        s = self.sample_skew
        if s is not None and (isinstance(s, bool) or not isinstance(s, numbers.Real) or not math.isfinite(s)
                              or s < 0.0):
            raise ValueError(f"channel {self.name!r}: sample_skew must be None or a finite time >= 0 s, got {s!r}")

    @property
    def n_tendon(self) -> int:
        """Tendon joints: 2 (finger) or 1 (thumb IP)."""
        return 2 if self.kind == FINGER else 1


class _RefChannel:
    """The reference per-tick math of one channel (Python floats): PsfModule's, fed by the bank's I/O."""

    def __init__(self, ch: BankChannel, hand: HandParams, dt: float, rng: np.random.Generator | None,
                 sensor_noise: bool, mu: float, limits: Sequence[Tuple[float, float]]) -> None:
        digit = ch.params
        self.is_thumb = ch.kind == THUMB_IP
        self.path = TendonPath(digit)
        self.q0 = digit.initial_angle
        self.spring_zero, self.damping, inertia = digit_constants(digit, hand, ch.preload)
        self.stop_damping = tuple(0.25 * inert / dt for inert in inertia)
        self.k = hand.springs.joint_stiffness
        self.pad = hand.pad
        self.mu = mu
        self.limits = tuple(limits)
        self.slots = range(ch.n_tendon)
        self.motor = GearMotor(hand.motor, dt)
        self.encoder = Encoder(hand.motor)
        self.block = SlidingBlock(hand.sea, dt)
        self.sensor = TensionSensor(hand.sensor, rng, noise=sensor_noise)
        self.frac = None if ch.sample_skew is None else ch.sample_skew / dt
        self.reset()

    def reset(self) -> None:
        self.motor.reset()
        self.block.reset()
        self.block_due = False
        self.prev_disp = self.block.block_displacement
        self.q = [self.q0, self.q0, 0.0]
        self.qd = [0.0, 0.0, 0.0]
        self.tension = self.elastic_tension = self.tendon_length = 0.0
        self.moment_arms = (0.0, 0.0)
        self.torques = (0.0, 0.0)

    def sense(self, states: Sequence[tuple], at: int) -> Tuple[int, int]:
        if self.is_thumb:
            (q, qd), (p, pd) = states[at][:2], states[at + 1][:2]
            self.q = [q, self.q0, p]
            self.qd = [qd, 0.0, pd]
            length, m1, _ = self.path(q, 0.0)
            self.moment_arms = (m1, 0.0)
        else:
            self.q = [states[at][0], states[at + 1][0], states[at + 2][0]]
            self.qd = [states[at][1], states[at + 1][1], states[at + 2][1]]
            length, m1, m2 = self.path(self.q[0], self.q[1])
            self.moment_arms = (m1, m2)
        self.tendon_length = length
        block = self.block
        if self.block_due:
            self.prev_disp = block.block_displacement  # the potentiometer at the tick start (skew)
            block.step(self.motor.excursion - length)
            self.block_due = False
        self.tension = block.tension
        self.elastic_tension = block.elastic_tension
        disp = block.block_displacement
        if self.frac is not None:
            disp = self.prev_disp + self.frac * (disp - self.prev_disp)
        if disp != disp:  # NaN from a diverged state: read the block at rest, the env truncates on the state
            disp = 0.0
        return self.sensor.code(disp), self.encoder.counts(self.motor.excursion)

    def joint_torques(self) -> Tuple[float, float]:
        t = self.tension
        out = [0.0, 0.0]
        stop = self.q0
        for i in self.slots:
            tau = t * self.moment_arms[i] - self.k * (self.q[i] - self.spring_zero[i]) - self.damping[i] * self.qd[i]
            if tau < 0.0 and self.q[i] < stop + _STOP_BAND:
                # the extension stop's fade and band damping (PsfModule.joint_torques says why)
                above = self.q[i] - stop
                tau *= max(0.0, above) / _STOP_BAND
                if above > 0.0:
                    tau -= self.stop_damping[i] * self.qd[i]
            out[i] = tau
        return out[0], out[1]

    def pad_force(self) -> float:
        pad = self.pad
        return -pad.stiffness * self.q[2] - pad.damping * self.qd[2]

    def friction_bounds(self) -> List[float]:
        f = self.mu * self.tension
        out = [f * abs(self.moment_arms[i]) for i in self.slots]
        for i in self.slots:
            tau, q = self.torques[i], self.q[i]
            lo, hi = self.limits[i]
            if (tau > 0.0 and q > hi - _ON_STOP) or (tau < 0.0 and q < lo + _ON_STOP):
                out[i] = 0.0  # on a stop: the limit holds it (PsfModule.friction_bounds says why)
        return out

    def actuate(self, duty: float, forces: List[float], bounds: List[float]) -> None:
        """Torques and friction bounds appended to ``forces`` / ``bounds``, then the motor's step."""
        self.torques = self.joint_torques()
        if self.mu:
            bounds.extend(self.friction_bounds())
        forces.extend(self.torques[:len(self.slots)])
        forces.append(self.pad_force())
        self.motor.step(duty, self.tension)
        self.block_due = True


class TendonBank:
    """N PSF channels of one body, stepped with one joint read and one torque write per tick.

    Per tick: :meth:`actuate` (torques of the last sensed state, motor step) -> ``sim.step()`` ->
    :meth:`sense` (joint read, tendon path, block step, sensor codes). Ground truth arrays, updated by
    :meth:`sense` (``excursion`` also by :meth:`actuate`, ``torques`` by :meth:`actuate`), in channel order:

    ==================  ======  ====================================================================
    attribute           shape   meaning
    ==================  ======  ====================================================================
    q                   (N, 3)  [q1, q2, pad]: rad, rad, m (thumb IP: [IP, its initial angle, pad])
    qd                  (N, 3)  their rates
    tension             (N,)    cable tension T [N] (elastic + block friction)
    elastic_tension     (N,)    the springs' part [N] (what moves the block and the potentiometer)
    excursion           (N,)    spool excursion x [m]
    tendon_length       (N,)    l(q) [m]
    block_displacement  (N,)    sliding-block displacement [m] now (the potentiometer's input at the tick)
    moment_arms         (N, 2)  dl/dq1, dl/dq2 [m/rad] (the thumb's second is 0)
    torques             (N, 2)  joint torques written at the last actuate [N*m]
    extra_q, extra_qd   (E,)    states of ``extra_joints`` read in the same getJointStates call
    ==================  ======  ====================================================================

    The arrays are the bank's own buffers, overwritten in place each tick: copy what you keep (the
    same holds for the ``(codes, counts)`` arrays :meth:`sense` returns).
    """

    def __init__(self, sim: BulletSim, body: int, channels: Sequence[BankChannel], hand: HandParams,
                 rng: np.random.Generator | None, sensor_noise: bool = True, routing_friction: float = 0.0,
                 extra_joints: Sequence[int] = (), backend: str = "c") -> None:
        if not isinstance(sim, BulletSim):
            raise TypeError(f"sim must be a BulletSim, got {type(sim).__name__}")
        if isinstance(body, bool) or not isinstance(body, numbers.Integral):
            raise TypeError(f"body must be a PyBullet body id (int), got {body!r}")
        if not isinstance(hand, HandParams):
            raise TypeError(f"hand must be a HandParams, got {type(hand).__name__}")
        channels = tuple(channels)
        if not channels or not all(isinstance(c, BankChannel) for c in channels):
            raise TypeError("channels must be a non-empty sequence of BankChannel")
        if len({c.name for c in channels}) != len(channels):
            raise ValueError(f"channel names repeat: {[c.name for c in channels]}")
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator or None, got {type(rng).__name__}")
        if not isinstance(sensor_noise, (bool, np.bool_)):
            raise TypeError(f"sensor_noise must be a bool, got {sensor_noise!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
        mu = check_routing_friction(routing_friction)
        dt = sim.dt
        for c in channels:
            if c.sample_skew is not None and c.sample_skew > dt:
                raise ValueError(f"channel {c.name!r}: sample_skew {c.sample_skew} s is beyond the tick ({dt} s)")
        self.sim, self.body, self.hand, self.channels = sim, int(body), hand, channels
        self.n = len(channels)
        self.backend = backend
        self.routing_friction = mu
        self.sensor_noise = bool(sensor_noise)
        self.calibrations = tuple(c.calibration for c in channels)
        client = sim.client
        self._cid = client._client  # the id the cached pybullet functions take (no wrapper per call)
        idx = sim.joint_indices(self.body)
        joints: List[List[int]] = []
        for c in channels:
            missing = [j for j in c.joints if j not in idx]
            if missing:
                raise ValueError(f"channel {c.name!r}: body {body} has no joint {missing}")
            joints.append([idx[j] for j in c.joints])
        flat = [j for js in joints for j in js]
        if len(set(flat)) != len(flat):
            raise ValueError("two channels share a joint")
        extra = []
        for j in extra_joints:
            if isinstance(j, bool) or not isinstance(j, numbers.Integral) or not 0 <= j < len(idx):
                raise ValueError(f"extra_joints must be joint indices of body {body}, got {j!r}")
            if j in flat or j in extra:
                raise ValueError(f"extra joint {j} is a channel joint or repeats")
            extra.append(int(j))
        self.joints: Tuple[Tuple[int, ...], ...] = tuple(tuple(js) for js in joints)  # per channel
        self.channel_joints = flat  # every channel joint, channel order (tendon joints then pad)
        self.tendon_joints = [j for c, js in zip(channels, joints) for j in js[:c.n_tendon]]
        self.extra_joints = extra
        self._read_joints = flat + extra
        self._n_flat = len(flat)
        # the engine's joint limits (URDF) of each tendon joint: extension stop and RoM [rad]
        self.limits = tuple(tuple(tuple(client.getJointInfo(self.body, j)[8:10]) for j in js[:c.n_tendon])
                            for c, js in zip(channels, joints))
        sim.free_joints(self.body, flat)
        self._get_states = pb.getJointStates
        self._set_array = pb.setJointMotorControlArray
        self._zero_velocities = [0.0] * len(self.tendon_joints)
        self.encoder = Encoder(hand.motor)
        n = self.n
        self.q = np.zeros((n, 3))
        self.qd = np.zeros((n, 3))
        self.tension = np.zeros(n)
        self.elastic_tension = np.zeros(n)
        self.excursion = np.zeros(n)
        self.tendon_length = np.zeros(n)
        self.block_displacement = np.zeros(n)
        self.moment_arms = np.zeros((n, 2))
        self.torques = np.zeros((n, 2))
        self.codes = np.zeros(n, dtype=np.int64)
        self.counts = np.zeros(n, dtype=np.int64)
        self.extra_q = np.zeros(len(extra))
        self.extra_qd = np.zeros(len(extra))
        self._slopes = np.array([c.slope for c in self.calibrations])
        self._intercepts = np.array([c.intercept for c in self.calibrations])
        rng_used = rng if self.sensor_noise else None
        if backend == "python":
            self._ref = [_RefChannel(c, hand, dt, rng_used, self.sensor_noise, mu, lim)
                         for c, lim in zip(channels, self.limits)]
            self._offsets = np.cumsum([0] + [len(js) for js in joints])[:-1].tolist()
        else:
            try:
                from ._bank.cbank import CBank  # the compiled twin, only when asked for
            except ImportError as err:
                raise ImportError("the compiled tendon bank (envs._bank._tendon_bank) is not built: run "
                                  "`python -m pip install --no-deps --no-build-isolation -e .`, or pass "
                                  "backend='python'") from err
            self._c = CBank(self, rng_used)
        for i, c in enumerate(channels):  # at rest until the first sense
            self.q[i, :2] = c.params.initial_angle

    @classmethod
    def for_hand(cls, sim: BulletSim, body: int, hand: HandParams, preload: SpringPreload,
                 calibrations: Sequence[SeaCalibration], rng: np.random.Generator | None, sensor_noise: bool = True,
                 routing_friction: float = 0.0, extra_joints: Sequence[int] = (), backend: str = "c",
                 skew: bool = True) -> "TendonBank":
        """The five PSF channels of ``hand.urdf`` in :data:`hand_urdf.channels.PSF_CHANNELS` order (joints
        from :data:`~hand_urdf.channels.CHANNEL_TABLE`, plus each pad), one calibration each; ``skew``:
        the ADS1015 sampling skews of the channel table, else zero latency."""
        calibrations = tuple(calibrations)
        if len(calibrations) != len(PSF_CHANNELS):
            raise ValueError(f"one calibration per PSF channel {list(PSF_CHANNELS)} needed, got {len(calibrations)}")
        chans = []
        for name, cal in zip(PSF_CHANNELS, calibrations):
            t = CHANNELS_BY_NAME[name]
            chans.append(BankChannel(name, t.kind, t.params(hand), preload if t.kind == FINGER else None, cal,
                                     t.joints + (t.pad_joint,), t.sample_skew if skew else None))
        return cls(sim, body, chans, hand, rng, sensor_noise=sensor_noise, routing_friction=routing_friction,
                   extra_joints=extra_joints, backend=backend)

    # ------------------------------------------------------------------ the tick
    def reset(self) -> None:
        """Channel joints to their initial angles (pads to 0) at rest, motors and blocks to zero; then
        :meth:`sense`. ``extra_joints`` are only read, never reset here."""
        reset = pb.resetJointState
        for c, js in zip(self.channels, self.joints):
            q0 = c.params.initial_angle
            for j, q in zip(js, (q0,) * c.n_tendon + (0.0,)):
                reset(self.body, j, q, 0.0, physicsClientId=self._cid)
        if self.backend == "python":
            for r in self._ref:
                r.reset()
        else:
            self._c.reset()
        self.sense()

    def sense(self) -> Tuple[np.ndarray, np.ndarray]:
        """Read every joint once, update the tendon state; returns (ADC codes, encoder counts), int64 (N,)
        (the bank's buffers: copy to keep)."""
        states = self._get_states(self.body, self._read_joints, physicsClientId=self._cid)
        if self.backend == "c":
            self._c.sense(states)
        else:
            for i, (r, at) in enumerate(zip(self._ref, self._offsets)):
                code, count = r.sense(states, at)
                self.codes[i], self.counts[i] = code, count
                self.q[i] = r.q
                self.qd[i] = r.qd
                self.tension[i], self.elastic_tension[i] = r.tension, r.elastic_tension
                self.excursion[i], self.tendon_length[i] = r.motor.excursion, r.tendon_length
                self.block_displacement[i] = r.block.block_displacement
                self.moment_arms[i] = r.moment_arms
        if self.extra_joints:
            for k, s in enumerate(states[self._n_flat:]):
                self.extra_q[k], self.extra_qd[k] = s[0], s[1]
        return self.codes, self.counts

    def actuate(self, duties: Sequence[float]) -> None:
        """Write this tick's torques (and friction bounds) and advance the motors (before ``sim.step``).

        ``duties``: one PWM duty in [-1, 1] per channel; a bad one raises ``ValueError`` before anything
        changes."""
        if self.backend == "c":
            forces, bounds = self._c.actuate(duties)
        else:
            if len(duties) != self.n:
                raise ValueError(f"actuate needs {self.n} duties, got {len(duties)}")
            duties = [float(d) for d in duties]
            for i, d in enumerate(duties):
                if not -1.0 <= d <= 1.0:
                    raise ValueError(f"motor duty of channel {self.channels[i].name!r} must be in [-1, 1], got {d}")
            forces, bounds = [], []
            for i, (r, d) in enumerate(zip(self._ref, duties)):
                r.actuate(d, forces, bounds)
                self.torques[i] = r.torques
                self.excursion[i] = r.motor.excursion
        if self.routing_friction:
            # Coulomb friction as a velocity constraint with a force bound (PsfModule.actuate says why)
            self._set_array(self.body, self.tendon_joints, pb.VELOCITY_CONTROL, targetVelocities=self._zero_velocities,
                            forces=bounds, physicsClientId=self._cid)
        self._set_array(self.body, self.channel_joints, pb.TORQUE_CONTROL, forces=forces, physicsClientId=self._cid)

    # ------------------------------------------------------------------ the device's readings
    def measured_tension(self, codes: Sequence[int] | np.ndarray) -> np.ndarray:
        """Device tensions [N] (N,) from ADC codes via each channel's eq. (3) calibration."""
        return np.asarray(codes) * self._slopes + self._intercepts

    def measured_excursion(self, counts: Sequence[int] | np.ndarray) -> np.ndarray:
        """Device excursions [m] (N,) from encoder counts."""
        return np.asarray(counts) * self.encoder.metres_per_count


class _MotorView:
    __slots__ = ("_bank", "_i")

    def __init__(self, bank: TendonBank, i: int) -> None:
        self._bank, self._i = bank, i

    @property
    def excursion(self) -> float:
        """Spool excursion [m]."""
        return float(self._bank.excursion[self._i])


class ChannelView:
    """One channel of a bank with :class:`~envs.psf_module.PsfModule`'s attributes (Python floats and
    lists): what single-digit callers (``FingerBenchEnv.module``) read. ``actuate``/``sense``/``reset``
    drive the whole bank (meant for a one-channel bank)."""

    def __init__(self, bank: TendonBank, i: int) -> None:
        self.bank, self.index = bank, i
        ch = bank.channels[i]
        self.channel = ch
        self.name = ch.name
        self.is_thumb = ch.kind == THUMB_IP
        self.finger = ch.params
        self.preload = ch.preload
        self.calibration = ch.calibration
        self.hand = bank.hand
        self.sim, self.body = bank.sim, bank.body
        self.routing_friction = bank.routing_friction
        self.joints = list(bank.joints[i])
        self._tendon_joints = self.joints[:ch.n_tendon]
        self._limits = bank.limits[i]
        # PyBullet's link i is joint i's child: the proximal phalanx (fingers), the distal phalanx and pad
        self.proximal_link: int | None = None if self.is_thumb else self.joints[0]
        self.distal_links = (self.joints[-2], self.joints[-1])
        self.motor = _MotorView(bank, i)
        self.encoder = bank.encoder
        self._duties = [0.0] * bank.n

    q = property(lambda self: self.bank.q[self.index].tolist(), doc="[q1, q2, pad] (rad, rad, m)")
    qd = property(lambda self: self.bank.qd[self.index].tolist(), doc="rates of q")
    tension = property(lambda self: float(self.bank.tension[self.index]), doc="cable tension [N]")
    elastic_tension = property(lambda self: float(self.bank.elastic_tension[self.index]), doc="spring part [N]")
    tendon_length = property(lambda self: float(self.bank.tendon_length[self.index]), doc="l(q) [m]")
    moment_arms = property(lambda self: tuple(self.bank.moment_arms[self.index].tolist()), doc="dl/dq [m/rad]")
    torques = property(lambda self: tuple(self.bank.torques[self.index].tolist()), doc="joint torques [N*m]")

    def reset(self) -> None:
        self.bank.reset()

    def sense(self) -> Tuple[int, int]:
        """(ADC code, encoder count) of this channel after reading the bank."""
        codes, counts = self.bank.sense()
        return int(codes[self.index]), int(counts[self.index])

    def actuate(self, duty: float) -> None:
        """This channel's duty (the others' stay at their last value, 0 at first) for the bank's tick."""
        self._duties[self.index] = float(duty)
        self.bank.actuate(self._duties)

    def measured_tension(self, code: int) -> float:
        return self.calibration.tension(code)

    def measured_excursion(self, counts: int) -> float:
        return self.encoder.excursion(counts)
