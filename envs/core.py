"""The core env: a robot (the hand on the arm) and a task joined into one Gymnasium env, with the device's
1 kHz loop inside and a policy's control rate outside (DESIGN.md "The hand on the arm"; panda-gym's
robot/task split with our physics).

**Two rates.** The plant and the device run at 1 kHz (``hand.dt``). A policy acts at ``control_hz``
(a divisor of 1000; default 50 Hz): one ``step`` runs ``1000 / control_hz`` ticks and returns the sensor
samples of every one of them. Inside a step the tick-level command is either

* the action, held for every tick of the step (``device_controller=None``), or
* what a **device controller** returns each tick: a callable the caller passes in (the env never imports
  ``policies``) that sees the raw readings of the tick and the host's action of the step, as the Teensy's
  1 kHz loop sees its sensors and the host's commands (:class:`DeviceController`).

Holding a duty for 20 ticks makes the device's pauses and soft-object halts fire up to 20 ms late (~0.5 mm
of tendon, ~2 N on a rigid object), which is why the device controller exists. ``control_hz=1000`` steps
once per tick, so the rule-based state machine and the firmware run exactly as on the device.

**The arm** moves by Cartesian end-effector velocity commands at the control rate; the env integrates
them into an end-effector target and solves the arm's IK at ``arm_hz`` (100 Hz, or the control rate if
slower), with the arm's joint speed limits (:class:`envs.arm.Arm`).

Everything else (scene, objects, reward, success, termination, ground truth) is the task's
(:class:`Task`, e.g. :class:`envs.tasks.hand_grasp.HandGraspTask`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Dict, Optional, Protocol, Sequence, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hand_urdf.channels import PSF_CHANNELS
from hand_urdf.params import DEFAULT_HAND, PRELOADS, HandParams, preload as preload_by_name

from .actuator import SeaCalibration
from .arm import Arm, configure_physics, matrix_to_quat, quat_to_matrix, rotvec_to_matrix
from .bullet_sim import BulletSim, OwnsBulletSim
from .faults import check_faults, make_injector
from .hand import N_PSF, DeviceCalibration, Hand
from .options import check_action, check_flag, check_hand, check_name, check_render_mode, check_reset_options
from .psf_module import check_routing_friction

TICK_HZ = 1000
ARM_HZ = 100  # IK solves per second (at most: the control rate if that is slower)
# action layout: 5 duties, CMC duty, EE linear velocity (3), EE angular velocity (3)
ACTION_DUTIES = slice(0, N_PSF)
ACTION_CMC = N_PSF
ACTION_LINEAR = slice(N_PSF + 1, N_PSF + 4)
ACTION_ANGULAR = slice(N_PSF + 4, N_PSF + 7)
ACTION_SIZE = N_PSF + 7
ACTION_NAMES = ("duty_index", "duty_middle", "duty_ring", "duty_little", "duty_thumb_ip", "duty_thumb_cmc",
                "ee_vx", "ee_vy", "ee_vz", "ee_wx", "ee_wy", "ee_wz")


@dataclass
class TickReading:
    """What the device reads in one tick, plus the host's command (the action of the running step). The
    arrays are this tick's own copies: a controller may keep them."""

    tick: int
    codes: np.ndarray  # (5,) int: ADC codes, PSF channel order (hand_urdf.channels.PSF_CHANNELS)
    counts: np.ndarray  # (5,) int: SEA encoder counts
    cmc_counts: int  # thumb CMC encoder count
    action: np.ndarray  # (12,) float32: the step's action (host command)


class DeviceController(Protocol):
    """A per-tick controller on the device's raw readings: returns (duties (5,), cmc_duty).

    ``reset(calibration)`` (optional) is called by the env's ``reset`` with the unit's
    :class:`~envs.hand.DeviceCalibration`.
    """

    def __call__(self, reading: TickReading) -> Tuple[Sequence[float], float]: ...


class Task(Protocol):
    """A task: builds its scene beside the robot, and judges each step."""

    name: str
    max_seconds: float

    def build(self, env: "TendonHandEnv", rng: np.random.Generator) -> None: ...
    def before_tick(self) -> None: ...
    def after_tick(self) -> None: ...
    def evaluate(self, env: "TendonHandEnv", action: np.ndarray) -> Tuple[float, bool, Dict[str, Any]]: ...
    def info(self) -> Dict[str, Any]: ...


def check_control_hz(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"control_hz must be an int dividing {TICK_HZ}, got {value!r}")
    hz = int(value)
    if hz <= 0 or TICK_HZ % hz:
        raise ValueError(f"control_hz must divide {TICK_HZ} (1, 2, 4, 5, ..., 500, 1000), got {value!r}")
    return hz


class TendonHandEnv(OwnsBulletSim, gym.Env):
    """The hand on the RB5-850 arm with a task. See the module docstring and the task's docstring for
    the spaces, reward and termination (``envs.tasks``).

    **Observation** ``Dict`` (n = ticks per step = 1000 / control_hz; channel order index, middle, ring,
    little, thumb IP):

    ==============  ==========  =====================================  =========================
    key             shape       element                                unit (calibrated / raw)
    ==============  ==========  =====================================  =========================
    tension         (n, 5)      tendon tension of each tick, eq. (3)   N / ADC code
    excursion       (n, 5)      tendon excursion of each tick          m / encoder count
    thumb_rotation  (1,)        thumb CMC encoder at the last tick     rad / count
    arm_joints      (6,)        arm joint angles (its encoders)        rad / rad
    ==============  ==========  =====================================  =========================

    **Action** ``Box(12,) float32``, every element in [-1, 1] (the envs' one rule, :mod:`envs.options`:
    values outside are clipped; a wrong shape or dtype (strings, objects, bools), ``None``, NaN or inf raises
    ``ValueError`` naming the element or the expected shape):

    =====  ===================  ================================================
    index  element              scale
    =====  ===================  ================================================
    0-4    PSF motor duties     duty (+ flexes), index, middle, ring, little, thumb IP
    5      thumb CMC duty       x cmc_speed (1.2 rad/s), + opposes
    6-8    EE linear velocity   x ``ee_speed`` (default 0.1 m/s), world frame
    9-11   EE angular velocity  x ``ee_angular_speed`` (default 0.5 rad/s), world frame
    =====  ===================  ================================================

    With a ``device_controller`` the duties applied each tick are the controller's; the action still
    moves the arm and is passed to the controller as the host's command.

    **Simulator failure**: a non-finite hand, arm or object state (the task's ``divergence()``), a tension
    above twice the SEA's block limit, or a non-finite reward truncates the step (``truncated=True``,
    ``info["truncation_reason"]`` naming it; a non-finite reward is returned as 0, the observation clipped to
    its space); ``step`` then raises ``RuntimeError`` until ``reset``.

    **Inputs, copies, processes**: every option is checked at construction (``TypeError`` / ``ValueError``
    naming it and what it accepts; flags are bools only); ``reset`` takes no options (any key is a
    ``ValueError``); ``hand`` may be a :class:`HandParams` or its dict form (what ``EnvSpec.to_json`` writes,
    :func:`envs.options.check_hand`), so a spec round-trips through JSON. ``render_fps`` is ``control_hz``
    (one frame per step); ``render_mode="human"`` opens PyBullet's GUI and needs an X display (without
    ``DISPLAY`` the constructor raises ``ValueError`` naming it). ``copy``/``deepcopy``/``pickle`` raise
    ``TypeError`` (a PyBullet client cannot be duplicated: make a second env with
    ``gym.make(env.spec.id, **env.spec.kwargs)``). In a fresh or spawned process (``AsyncVectorEnv`` with
    ``context="spawn"``, SB3's ``SubprocVecEnv`` with ``start_method="spawn"``) use the module-prefixed id
    ``"envs:TendonHand/HandGrasp-v0"`` (or ``BlindGrasp-v0``): Gymnasium imports ``envs`` first, which
    registers the ids.

    **Faults** (``faults``, off by default; :mod:`envs.faults`): a :class:`~envs.faults.Fault` or a sequence of
    them on PSF channels (index 0-4 or name index, middle, ring, little, thumb_ip): ADC stuck or saturated,
    encoder glitch or jump, tendon slack or snap, motor stall, sensor dropout, tick overrun. The device
    controller (:class:`TickReading`, whose ``tick`` is then the device's counter), the observation and
    ``info["adc_code"]``/``["encoder_count"]`` see the faulted readings; the plant faults act in the physics.
    ``info["faults"]`` lists the active faults and ``info["device_tick"]`` the device's tick counter.
    """

    # render_fps is the control rate (one frame per step): the class value is the default's, the instance's its own
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(self, task: Task, control_hz: int = 50, device_controller: Optional[DeviceController] = None,
                 observation: str = "calibrated", preload: str = "late_pip", sensor_noise: bool = True,
                 randomise: bool = False, routing_friction: float = 0.0, hand: HandParams = DEFAULT_HAND,
                 bank_backend: str = "c", ee_speed: float = 0.1, ee_angular_speed: float = 0.5,
                 render_mode: Optional[str] = None, faults: Any = ()) -> None:
        hand = check_hand(hand)  # a HandParams, or its dict form (EnvSpec.from_json)
        self.faults = check_faults(faults, PSF_CHANNELS)
        self._faults = None  # the episode's FaultInjector (envs.faults), None without faults
        self.device_tick = 0
        self.task = task
        self.control_hz = check_control_hz(control_hz)
        self.ticks_per_step = TICK_HZ // self.control_hz
        if device_controller is not None and not callable(device_controller):
            raise TypeError(f"device_controller must be callable, got {device_controller!r}")
        self.device_controller = device_controller
        self.observation_mode = check_name("observation", observation, ("calibrated", "raw"))
        self.preload_name = check_name("preload", preload, sorted(PRELOADS))
        self.sensor_noise = check_flag("sensor_noise", sensor_noise)
        self.randomise = check_flag("randomise", randomise)
        self.routing_friction = check_routing_friction(routing_friction)
        self.bank_backend = check_name("bank_backend", bank_backend, ("c", "python"))
        for name, v in (("ee_speed", ee_speed), ("ee_angular_speed", ee_angular_speed)):
            if isinstance(v, bool) or not isinstance(v, numbers.Real):  # "0.1" or True: a type error
                raise TypeError(f"{name} must be a real number (positive, finite), got {v!r}")
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        self.ee_speed, self.ee_angular_speed = float(ee_speed), float(ee_angular_speed)
        self.render_mode = check_render_mode(render_mode)
        self.metadata = dict(self.metadata, render_fps=self.control_hz)
        self.nominal_hand = hand
        n = self.ticks_per_step
        cal = SeaCalibration.nominal(hand.sea, hand.sensor)
        t_lo, t_hi = cal.tension(0), cal.tension(hand.sensor.adc_max_code)
        x_lo, x_hi = hand.motor.excursion_range
        span = t_hi - t_lo
        cmc_lo, cmc_hi = hand.thumb.cmc_range
        if self.observation_mode == "calibrated":
            tens = (t_lo - 0.1 * span, t_hi + 0.1 * span)
            exc = (x_lo - 1e-4, x_hi + 1e-4)
            rot = (cmc_lo - 0.01, cmc_hi + 0.01)
        else:
            per = hand.motor.excursion_per_count
            tens = (0.0, float(hand.sensor.adc_max_code))
            exc = (math.floor(x_lo / per) - 1.0, math.floor(x_hi / per) + 1.0)
            cpr = hand.motor.encoder_cpr * hand.thumb.cmc_worm_ratio / (2.0 * math.pi)
            rot = (-1.0, math.ceil((cmc_hi - cmc_lo) * cpr) + 1.0)
        self.observation_space = spaces.Dict({
            "tension": spaces.Box(tens[0], tens[1], shape=(n, N_PSF), dtype=np.float32),
            "excursion": spaces.Box(exc[0], exc[1], shape=(n, N_PSF), dtype=np.float32),
            "thumb_rotation": spaces.Box(rot[0], rot[1], shape=(1,), dtype=np.float32),
            "arm_joints": spaces.Box(-math.pi - 0.01, math.pi + 0.01, shape=(6,), dtype=np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACTION_SIZE,), dtype=np.float32)
        self.sim: Optional[BulletSim] = None
        self.hand: Optional[Hand] = None
        self.arm: Optional[Arm] = None
        self.tick = 0
        self.failure: Optional[str] = None
        self._ik_every = TICK_HZ // min(ARM_HZ, self.control_hz)  # ticks between IK solves
        self._codes = np.zeros((n, N_PSF), dtype=np.int64)
        self._counts = np.zeros((n, N_PSF), dtype=np.int64)

    # ------------------------------------------------------------------ scene
    @property
    def calibration(self) -> DeviceCalibration:
        """The unit's device calibration (what the firmware is configured with)."""
        if self.hand is None:
            raise RuntimeError("call reset() first")
        return self.hand.calibration

    def _build(self, rng: np.random.Generator) -> None:
        if self.sim is not None:
            self.sim.close()
        self.sim = BulletSim(dt=self.nominal_hand.dt, gui=self.render_mode == "human")
        configure_physics(self.sim)
        self.arm = Arm(self.sim, control_dt=self._ik_every * self.nominal_hand.dt)
        self.hand = Hand(self.sim, self.arm.body, self.nominal_hand, preload_by_name(self.preload_name), rng,
                         sensor_noise=self.sensor_noise, randomise=self.randomise,
                         routing_friction=self.routing_friction, backend=self.bank_backend, skew=True)
        self._faults = make_injector(self.faults, self.hand.params)
        self.task.build(self, rng)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        check_reset_options(options)  # none: an unknown key is an error, not silently ignored
        super().reset(seed=seed)
        self._build(self.np_random)
        self.tick = 0
        self.device_tick = 0
        self.failure = None
        if self._faults is not None:  # the rest reading as the device sees it (a fault may start at 0 s)
            self._faults.readings(0, self.hand.codes, self.hand.counts, self.hand.bank.excursion)
        if self.device_controller is not None and hasattr(self.device_controller, "reset"):
            self.device_controller.reset(self.hand.calibration)
        self._codes[:] = self.hand.codes
        self._counts[:] = self.hand.counts
        # the end-effector target the velocity commands integrate (the arm servoes toward it)
        p, q = self.arm.ee_pose()
        self._target_p, self._target_r = p.copy(), quat_to_matrix(q)
        return self._observation(), self._info()

    def check_action(self, action: Any) -> np.ndarray:
        """The action as float32 (12,) clipped to [-1, 1]; ``ValueError`` naming the problem otherwise."""
        return check_action(action, (ACTION_SIZE,), ACTION_NAMES).astype(np.float32)  # envs.options' one rule

    def step(self, action):
        if self.hand is None:
            raise RuntimeError("call reset() before step()")
        if self.failure is not None:
            raise RuntimeError(f"the episode was truncated by a simulator failure ({self.failure}); call reset()")
        a = self.check_action(action)
        hand, arm, sim, task = self.hand, self.arm, self.sim, self.task
        ctrl = self.device_controller
        faults = self._faults
        duties = a[ACTION_DUTIES].astype(np.float64)
        cmc_duty = float(a[ACTION_CMC])
        lin = a[ACTION_LINEAR].astype(np.float64) * self.ee_speed
        ang = a[ACTION_ANGULAR].astype(np.float64) * self.ee_angular_speed
        dt = sim.dt
        for k in range(self.ticks_per_step):
            if self.tick % self._ik_every == 0:
                period = dt * self._ik_every
                self._target_p = self._target_p + lin * period
                self._target_r = rotvec_to_matrix(ang * period) @ self._target_r
                arm.set_ee_target(self._target_p, matrix_to_quat(self._target_r))
            if ctrl is not None:
                d, cmc_duty = ctrl(TickReading(self.device_tick, hand.codes.copy(), hand.counts.copy(), hand.cmc_counts,
                                               a))
                duties = np.asarray(d, dtype=np.float64)
            task.before_tick()
            if faults is None:
                hand.actuate(duties, cmc_duty)
            else:  # the plant faults rewrite the motors' state around their step (envs.faults)
                faults.before_actuate(self.tick + 1, hand.bank)
                hand.actuate(duties, cmc_duty)
                faults.after_actuate(self.tick + 1, hand.bank)
            sim.step()
            self.tick += 1
            codes, counts, _ = hand.sense()
            if faults is None:
                self.device_tick = self.tick
            else:  # in place: hand.codes / hand.counts are these buffers, the device's view from here on
                self.device_tick = faults.readings(self.tick, codes, counts, hand.bank.excursion)
            task.after_tick()
            self._codes[k] = codes
            self._counts[k] = counts
        arm_q = self.arm.joint_angles()  # read once per step: the divergence check and the observation share it
        obs = self._observation(arm_q)
        reason = self._divergence(arm_q)
        reward, terminated, extra = task.evaluate(self, a)
        if not math.isfinite(reward):
            # never hand a learner a non-finite reward (VecNormalize would carry it into the weights): it
            # truncates as a simulator failure, the checks above naming the body where they caught it
            if reason is None:
                reason = f"simulation diverged at tick {self.tick}: non-finite reward ({reward})"
            reward = 0.0
        info = self._info()
        info.update(extra)
        if reason is not None:
            self.failure = reason
            info["truncation_reason"] = reason
            obs = {k: np.clip(np.nan_to_num(v), self.observation_space[k].low, self.observation_space[k].high)
                   for k, v in obs.items()}
            return obs, float(reward), False, True, info
        truncated = (not terminated) and self.tick * sim.dt >= task.max_seconds - 1e-9
        if truncated:
            info["truncation_reason"] = f"time limit ({task.max_seconds:g} s)"
        return obs, float(reward), bool(terminated), truncated, info

    def _divergence(self, arm_q: Optional[np.ndarray] = None) -> Optional[str]:
        """The simulator-failure reason, or None; ``arm_q``: this tick's arm joint angles (6,) [rad] if already
        read (else read here)."""
        b = self.hand.bank
        # the arrays' own methods: np.all / np.max dispatch through Python wrappers (~5 us each; every tick at 1 kHz)
        if not (np.isfinite(b.q).all() and np.isfinite(b.tension).all()):
            return f"simulation diverged at tick {self.tick}: non-finite hand state"
        if float(b.tension.max()) > 2.0 * self.hand.params.sea.max_tension:
            return f"simulation diverged at tick {self.tick}: tension {float(b.tension.max()):.1f} N"
        # once per step: the arm's and the task's bodies (a BlindGrasp-v0 training run met a NaN reward)
        if not np.isfinite(self.arm.joint_angles() if arm_q is None else arm_q).all():
            return f"simulation diverged at tick {self.tick}: non-finite arm joint angles"
        task_check = getattr(self.task, "divergence", None)
        return task_check() if task_check is not None else None

    def _observation(self, arm_q: Optional[np.ndarray] = None) -> Dict[str, np.ndarray]:
        """The observation dict (class docstring); ``arm_q``: the arm joint angles (6,) [rad] if already read."""
        cal = self.hand.calibration
        if self.observation_mode == "raw":
            tension = self._codes.astype(np.float32)
            exc = self._counts.astype(np.float32)
            rot = np.array([self.hand.cmc_counts], dtype=np.float32)
        else:
            tension = cal.tension(self._codes).astype(np.float32)
            exc = cal.excursion(self._counts).astype(np.float32)
            rot = np.array([cal.cmc_angle(self.hand.cmc_counts) + cal.cmc_range[0]], dtype=np.float32)
        return {"tension": tension, "excursion": exc, "thumb_rotation": rot,
                "arm_joints": (self.arm.joint_angles() if arm_q is None else arm_q).astype(np.float32)}

    def _info(self) -> Dict[str, Any]:
        b = self.hand.bank
        info = {"tick": self.tick, "time": self.tick * self.sim.dt,
                "q": b.q[:, :2].copy(), "tension_true": b.tension.copy(), "excursion_true": b.excursion.copy(),
                "adc_code": self.hand.codes.copy(), "encoder_count": self.hand.counts.copy(),
                "cmc_angle": self.hand.cmc_angle_true, "ee_pose": self.arm.ee_pose()}
        if self._faults is not None:
            info["device_tick"] = self.device_tick
            info["faults"] = self._faults.active(self.tick)
        info.update(self.task.info())
        return info

    def render(self):
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        camera = getattr(self.task, "camera", None)  # a task's fixed camera, else one that follows the hand
        if camera is not None:
            return self.sim.render(**camera)
        pos, _ = self.arm.ee_pose()
        return self.sim.render(target=tuple(pos), distance=0.6, yaw=45.0, pitch=-25.0)

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None
            self.hand = None
            self.arm = None
