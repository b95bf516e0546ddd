"""``TendonHand/FingerGrasp-v0``: one PSF channel on the paper's finger bench (Fig. 9c) grasps a fixture-held
cylinder of random stiffness, fragility and contact position, and must reach and hold a secure tension band
(issue 11 item 1).

The plant is :class:`~envs.finger_bench.FingerBenchEnv`'s, unchanged (a one-channel
:class:`~envs.tendon_bank.TendonBank`, eqs. (1)-(9); the randomised unit calibrates eq. (3) on a simulated load
cell); this module adds the task: the contact position, the fragility, the two-rate stepping of
:mod:`envs.core` (``control_hz`` steps of ``1000 / control_hz`` ticks, the 1 kHz samples of the step in the
observation, an optional per-tick device controller), the reward and the termination. See
:class:`FingerGraspEnv` for the spaces and the measurements behind the defaults.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np
from gymnasium import spaces

from hand_urdf.params import DEFAULT_HAND, HandParams

from .actuator import SeaCalibration
from .core import TICK_HZ, check_control_hz
from .finger_bench import FingerBenchEnv
from .grasp_forces import break_force, check_hold_tension
from .objects import CylinderObject, cylinder_centre, material, thumb_cylinder_centre
from .options import check_action, check_flag, check_name, check_reset_options

STIFFNESSES = ("rigid", "soft12", "soft6", "soft3")  # the bench's materials (Table III)
OBSERVATIONS = ("calibrated", "raw")
PAPER_LOAD = 40.0  # N: Table III's loading target, the load a fragile object must not survive
DEFAULT_BAND = (12.0, 18.0)  # N: the secure holding band (class docstring)
# break force, as a fraction of the way from the band's contact force to the 40 N contact force (docstring)
BREAK_FRACTION = (0.35, 0.75)
FRAGILE_PROBABILITY = 0.5  # with fragile=None
THUMB_JITTER = 2.0e-3  # m: the thumb's random contact offset along its pad (it has one placement)


@dataclass
class FingerTickReading:
    """What the device reads in one 1 ms tick, plus the host's command of the running step."""

    tick: int  # ticks since reset: the device's tick counter (a tick_overrun fault, envs.faults, makes it jump)
    code: int  # raw ADC code of the SEA potentiometer, 0..2047
    count: int  # SEA encoder count
    action: np.ndarray  # (1,) float32: the step's host action


DeviceController = Callable[[FingerTickReading], float]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the shaped reward (class docstring, **Reward**)."""

    time: float = 1.0  # per second of episode (time penalty)
    progress: float = 1.0  # per band-lower-edge of tension distance closed toward the band
    in_band: float = 1.0  # over a full hold (spread over the in-band ticks)
    success: float = 10.0
    fracture: float = 10.0


def _check_real(name: str, value: object, lo: float = 0.0, strict: bool = True) -> float:
    """A real, finite option above ``lo`` (``strict``) or at least ``lo``: TypeError / ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (v <= lo if strict else v < lo):
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {lo}, got {value!r}")
    return v


class FingerGraspEnv(FingerBenchEnv):
    """Reach a secure holding tension and hold it, without breaking the object, as fast as possible.

    **Scene.** One PSF channel (``finger``: index, middle, ring, little or the thumb IP) on the bench
    fixture facing the 50 mm cylinder, which the fixture holds (a fixed base: one finger cannot push it
    away). Per episode (``reset``) the env draws, from its seeded generator: the unit (``randomise``:
    springs, SEA, sensor, pad, motor, and eq. (3) fitted on a simulated load cell), the material
    (``stiffness``), the fragility (``fragile``, ``break_force``) and the contact position (``placement``):
    for a finger the cylinder centre is ``(1 - p) c_adaptive + p c_distal_only`` (p in [0, 1]:
    :func:`~envs.objects.cylinder_centre`, 0 the adaptive placement of Table III, 1 the distal-only one),
    plus the bench's +-1 mm jitter with ``randomise``; the thumb has only its distal placement
    (:func:`~envs.objects.thumb_cylinder_centre`) shifted by up to +-2 mm along its pad.

    **Goal and band.** The true tendon tension must stay inside ``band`` (default 12-18 N) for
    ``hold_seconds`` (0.5 s) in a row. The band's centre, 15 N, is well below Table III's 40 N test load; its
    lower edge is well above the contact tension (3-4 N measured at touch on every channel) and the 2.5 N
    holding preload, so it is reached only by loading into the object; its upper edge stays below where
    the paper's soft halt would judge the object (the distal contact's tension + ``rigid_eval_tension``
    20 N ~ 23 N), so the rule-based machine stops at its target on rigid and soft objects alike (its
    rigidity verdict is still unknown then: ``Estimates.rigid == -1`` in 40/40 middle-finger episodes). A band
    reaching the soft halt is not offered with fragile objects: above ~22 N no break force is both held in the
    band and passed at 40 N on every unit (:func:`~envs.grasp_forces.check_hold_tension`, ``ValueError`` at
    construction unless ``fragile=False``). At full duty the tension rises ~46 N/s while loading (rigid,
    adaptive: 3.2 -> 40 N in 0.79 s), ~1 N per 20 ms step: the 6 N band leaves a 50 Hz policy room to stop
    inside it.

    **Fragility.** A fragile object fractures (latched, terminal) once its largest contact normal force
    passes ``break_force``: the larger of the proximal-phalanx and the distal (phalanx + pad) normal force
    sums (one patch each, so PyBullet's split of a rigid patch into manifold points does not matter).
    ``break_force`` is drawn per episode so that the task is feasible and 40 N is not:
    ``F_break = F_hold + u (F_40 - F_hold)``, ``u ~ U(BREAK_FRACTION)``, where ``F_hold`` is the largest
    contact force measured up to the band's upper edge and ``F_40`` the smallest at Table III's 40 N of
    tension, for this channel, material and placement (:mod:`envs.grasp_forces`: full-duty loadings of eight
    randomised units per entry; the patch force is ~0.15-0.25 N per N of tension, set by the contact's
    lever, so with the default band F_hold ~ 2.6-4.7 N and F_40 ~ 5.7-13 N; on the rigid cylinder at the
    adaptive placement F_hold is 7.5-7.8 N, the peak of the full-speed touch on the proximal phalanx).

    **Observation** ``Box(2 n + 2 h + 1,) float32``, n = ticks per step = 1000 / ``control_hz``,
    h = ``history``:

    ==================  =================================================  ===========  ======================
    index               element                                            unit         range
    ==================  =================================================  ===========  ======================
    0 .. n-1            tendon tension of each tick of the step, eq. (3)   N            [T_lo, T_hi] (below)
    n .. 2n-1           tendon excursion of each tick of the step          m            [-0.0101, 0.0451]
    2n .. 2n+h-1        tension at the last tick of each of the previous   N            [T_lo, T_hi]
                        h steps, oldest first
    2n+h .. 2n+2h-1     excursion at the last tick of each of those steps  m            [-0.0101, 0.0451]
    2n+2h               the previous step's action (0 at reset)            duty         [-1, 1]
    ==================  =================================================  ===========  ======================

    ``T_lo, T_hi``: eq. (3) of the nominal unit at codes 0 and 2047, widened by 10 % of the span (a
    randomised unit's line differs slightly). At ``reset`` the step's samples are the rest reading repeated
    and the history repeats it too. With ``observation="raw"`` the tension elements are ADC codes
    (0..2047) and the excursion elements encoder counts, as float32 (the previous action stays a duty).

    **Action** ``Box(1,) float32`` in [-1, 1]: the motor duty (+ reels the tendon in = flexes), held for
    every tick of the step; values outside are clipped, a wrong shape or dtype (strings, objects, bools), ``None``
or a NaN/inf raises ``ValueError`` (:mod:`envs.options`, the rule of every env).
    With a ``device_controller`` the duty of each tick is the controller's (``controller(reading) ->
    duty``, :class:`FingerTickReading`; its optional ``reset(calibration)`` gets the unit's
    :class:`~envs.actuator.SeaCalibration` at every ``reset``), and the action is its host command.

    **Reward** per step, from the true tension T at the step's last tick, ``d(T)`` its distance to the band
    [N] (0 inside), ``w`` = :class:`RewardWeights`:

    * time: ``-w.time * step_seconds``;
    * progress: ``w.progress * (d_prev - d) / band_lo`` (potential difference: moving toward the band from
      either side pays, overshooting costs; 0 to the band from rest sums to about ``w.progress``);
    * in band: ``w.in_band * (in-band ticks of the step) / (hold ticks)``;
    * ``+w.success`` on success, ``-w.fracture`` on fracture.

    ``info["reward_terms"]`` gives the four terms of the step.

    **Termination**: success (the true tension stays inside the band for ``hold_seconds`` without a break,
    ``info["success_time"]`` the time it completed) or fracture. **Truncation**: at ``max_seconds``, or on a
    simulator failure (``info["truncation_reason"]``, as FingerBench). A step after a terminated or
    failure-truncated step raises ``RuntimeError`` until ``reset`` (an episode that ended does not go on).

    **info** (every step and at reset): ``is_success``, ``fracture``, ``success_time`` (s or None),
    ``time`` (s), ``tick``, ``peak_tension`` (true, N), ``tension_true`` (N, last tick), ``in_band``,
    ``band`` ((lo, hi) N), ``stiffness``, ``fragile``, ``break_force`` (N or None), ``placement``,
    ``finger``, ``contact_force`` (N, largest patch at the last tick), ``peak_contact_force`` (N),
    ``hold_time`` (s in band so far), ``calibration`` ((slope, intercept) of eq. (3)).

    **Options**: ``finger`` (index, middle, ring, little, thumb), ``control_hz`` (an int dividing 1000),
    ``device_controller`` (None or a callable), ``stiffness`` (None = random, or rigid, soft12, soft6,
    soft3), ``fragile`` (None = random with probability 0.5, or a bool), ``placement`` (None = random
    uniform, or a float in [0, 1]; the thumb accepts None or 1.0, its distal placement), ``history``
    (int >= 0), ``observation`` (calibrated, raw), ``sensor_noise``, ``randomise``, ``routing_friction``,
    ``hand``, ``backend``, ``render_mode`` (FingerBench's), ``band`` ((lo, hi) N, 0 < lo < hi < 40),
    ``hold_seconds`` (> 0, default 0.5), ``max_seconds`` (> hold_seconds, default 4.0), ``reward``
    (:class:`RewardWeights`), ``faults`` (off by default; FingerBench's option, :mod:`envs.faults`: the
    device controller and the observation see the faulted readings, ``info["faults"]`` the active faults,
    ``info["device_tick"]`` the device's tick counter). Invalid options raise at construction (``TypeError`` / ``ValueError``
    naming the parameter); ``reset`` takes no options (any key is a ``ValueError``). ``hand`` may be given in its
dict form (``EnvSpec.to_json`` / ``from_json``). ``render_fps`` equals ``control_hz`` (one frame per step);
``render_mode="human"`` needs a display (FingerBench's rule). Copies and pickles raise ``TypeError``, and a
fresh or spawned process makes it by the module-prefixed id ``"envs:TendonHand/FingerGrasp-v0"``
(:class:`~envs.finger_bench.FingerBenchEnv`, **Copies and processes**).

    **Measured** (40 seeds per channel, random material, fragility and placement, 2-core machine under
    load): the rule-based baseline (:class:`policies.finger_grasp.RuleBasedFingerGrasp`) succeeds in 40/40
    on every channel with no fracture, in 1.06 s (fingers, 1.00-1.10 s) and 0.83 s (thumb); its peak
    contact force stays >= 1.7 N below the break force. A uniform random duty never succeeds (0/40, no
    fracture, mean peak tension 3.5 N); full duty never succeeds and breaks every fragile object. Speed:
    ~560 env steps/s per core at 50 Hz with a held action, ~300 with the Python state machine per tick.
    The baseline closes at full duty until its target, so it enters the band as early as any policy can:
    its time to success is the task's minimum for that episode (a 50 Hz host policy "full duty until the
    step's last tension passes 13 N, then 0" succeeds in 40/40 at the same times; middle finger and thumb).

    **Version history**: v0 (issue 11): initial release.
    """

    # render_fps is the control rate (one frame per step): the class value is the default's, the instance's its own
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(self, finger: str = "middle", control_hz: int = 50,
                 device_controller: Optional[DeviceController] = None, stiffness: Optional[str] = None,
                 fragile: Optional[bool] = None, placement: Optional[float] = None, history: int = 4,
                 observation: str = "calibrated", sensor_noise: bool = True, randomise: bool = True,
                 routing_friction: float = 0.0, hand: HandParams = DEFAULT_HAND, backend: str = "c",
                 render_mode: Optional[str] = None, band: Sequence[float] = DEFAULT_BAND,
                 hold_seconds: float = 0.5, max_seconds: float = 4.0,
                 reward: RewardWeights = RewardWeights(), faults: Any = ()) -> None:
        check_name("observation", observation, OBSERVATIONS)
        # the plant reads raw codes/counts; this env makes its own observation from them
        super().__init__(finger=finger, obj=None, stiffness="rigid", sensor_noise=sensor_noise,
                         randomise=randomise, routing_friction=routing_friction, observation="raw", hand=hand,
                         render_mode=render_mode, backend=backend, faults=faults)
        self.observation_mode = observation
        self.control_hz = check_control_hz(control_hz)
        self.ticks_per_step = TICK_HZ // self.control_hz
        self.metadata = dict(self.metadata, render_fps=self.control_hz)
        if device_controller is not None and not callable(device_controller):
            raise TypeError(f"device_controller must be callable, got {device_controller!r}")
        self.device_controller = device_controller
        if stiffness is not None:
            check_name("stiffness", stiffness, STIFFNESSES)
        self.stiffness_option = stiffness
        if fragile is not None:
            check_flag("fragile", fragile)
        self.fragile_option = None if fragile is None else bool(fragile)
        if placement is not None:
            p = _check_real("placement", placement, 0.0, strict=False)
            if p > 1.0:
                raise ValueError(f"placement must lie in [0, 1] (0 adaptive, 1 distal-only), got {placement!r}")
            if self.is_thumb and p != 1.0:
                raise ValueError(f"placement={placement!r}: the thumb has only the distal placement (None or 1.0)")
            placement = p
        self.placement_option = placement
        if isinstance(history, bool) or not isinstance(history, numbers.Integral):
            raise TypeError(f"history must be an int >= 0, got {history!r}")
        if history < 0:
            raise ValueError(f"history must be an int >= 0, got {history!r}")
        self.history = int(history)
        if isinstance(band, (str, bytes)) or not isinstance(band, Sequence) or len(band) != 2:
            raise TypeError(f"band must be a (lo, hi) pair of tensions [N], got {band!r}")
        lo, hi = (_check_real("band", b) for b in band)
        if not lo < hi < PAPER_LOAD:
            raise ValueError(f"band must satisfy 0 < lo < hi < {PAPER_LOAD} N (40 N must break a fragile "
                             f"object), got {band!r}")
        if self.fragile_option is not False:  # a fragile object must be holdable in the band and 40 N break it
            check_hold_tension(self.finger_name, hi)
        self.band = (lo, hi)
        self.hold_seconds = _check_real("hold_seconds", hold_seconds)
        self.max_seconds = _check_real("max_seconds", max_seconds)
        if self.max_seconds <= self.hold_seconds:
            raise ValueError(f"max_seconds ({max_seconds}) must exceed hold_seconds ({hold_seconds})")
        if not isinstance(reward, RewardWeights):
            raise TypeError(f"reward must be a RewardWeights, got {type(reward).__name__}")
        self.weights = reward
        self.hold_ticks = int(round(self.hold_seconds * TICK_HZ))
        self.max_ticks = int(round(self.max_seconds * TICK_HZ))
        self._build_spaces(self.nominal_hand)  # the bench's checked HandParams (hand may be its dict form)
        n = self.ticks_per_step
        self._codes = np.zeros(n, dtype=np.int64)
        self._counts = np.zeros(n, dtype=np.int64)
        self._hist_codes = np.zeros(max(self.history, 1), dtype=np.int64)
        self._hist_counts = np.zeros(max(self.history, 1), dtype=np.int64)
        self._prev_action = 0.0
        self.thumb_offset_override: Optional[float] = None  # m: pins the thumb's offset (measurement only)

    # ------------------------------------------------------------------ spaces
    def _build_spaces(self, hand: HandParams) -> None:
        n, h = self.ticks_per_step, self.history
        cal = SeaCalibration.nominal(hand.sea, hand.sensor)
        x_lo, x_hi = hand.motor.excursion_range
        if self.observation_mode == "calibrated":
            t_lo, t_hi = cal.tension(0), cal.tension(hand.sensor.adc_max_code)
            span = t_hi - t_lo
            tens = (t_lo - 0.1 * span, t_hi + 0.1 * span)
            exc = (x_lo - 1e-4, x_hi + 1e-4)
        else:
            per = hand.motor.excursion_per_count
            tens = (0.0, float(hand.sensor.adc_max_code))
            exc = (math.floor(x_lo / per) - 1.0, math.floor(x_hi / per) + 1.0)
        low = np.concatenate([np.full(n, tens[0]), np.full(n, exc[0]), np.full(h, tens[0]), np.full(h, exc[0]),
                              [-1.0]]).astype(np.float32)
        high = np.concatenate([np.full(n, tens[1]), np.full(n, exc[1]), np.full(h, tens[1]), np.full(h, exc[1]),
                               [1.0]]).astype(np.float32)
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(1,), dtype=np.float32)

    # ------------------------------------------------------------------ scene
    def _draw_episode(self, rng: np.random.Generator) -> None:
        """The episode's material, fragility, break fraction and placement, drawn before the plant. Every value
        is drawn whatever the options fix, so fixing one option leaves the others' draws of a seed unchanged
        (the same seed gives the same unit and placement for every material)."""
        i_stiffness = int(rng.integers(len(STIFFNESSES)))
        fragile = bool(rng.random() < FRAGILE_PROBABILITY)
        u_break = float(rng.uniform(*BREAK_FRACTION))
        u_place = float(rng.random())
        self.stiffness = self.stiffness_option if self.stiffness_option is not None else STIFFNESSES[i_stiffness]
        self.material = material(self.stiffness)
        self.fragile = self.fragile_option if self.fragile_option is not None else fragile
        if self.is_thumb:
            self.placement = 1.0
            self.thumb_offset = THUMB_JITTER * (2.0 * u_place - 1.0)
            if self.thumb_offset_override is not None:  # envs.grasp_forces measures at fixed offsets
                self.thumb_offset = float(self.thumb_offset_override)
        else:
            self.placement = self.placement_option if self.placement_option is not None else u_place
            self.thumb_offset = 0.0
        self.break_force = (break_force(self.finger_name, self.stiffness, self.placement, self.band[1], u_break)
                            if self.fragile else None)

    def _object_centre(self) -> Tuple[float, float]:
        hand, digit = self.hand, self.digit
        if self.is_thumb:
            # along the pad: the cylinder centre moves with the contact point, parallel to the distal phalanx
            # at the contact angle
            u, v = thumb_cylinder_centre(digit, hand.pad)
            q = 0.5 * (digit.initial_angle + digit.ip_rom)
            return u + self.thumb_offset * math.cos(q), v + self.thumb_offset * math.sin(q)
        ua, va = cylinder_centre(digit, hand.pad, "adaptive")
        ud, vd = cylinder_centre(digit, hand.pad, "distal_only")
        p = self.placement
        return (1.0 - p) * ua + p * ud, (1.0 - p) * va + p * vd

    def _build(self, rng: np.random.Generator) -> None:
        self._draw_episode(rng)
        super()._build(rng)  # the bench's plant (obj=None: no object yet)
        u, v = self._object_centre()
        if self.randomise and not self.is_thumb:
            u, v = u + float(rng.uniform(-1e-3, 1e-3)), v + float(rng.uniform(-1e-3, 1e-3))
        self.object = CylinderObject(self.sim, (u, v), self.material, touchers=(self.finger_body,),
                                     pad_stiffness=self.hand.pad.stiffness)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        check_reset_options(options)  # none: an unknown key is an error
        super(FingerBenchEnv, self).reset(seed=seed)  # gym.Env: seeds np_random
        self._build(self.np_random)
        self.object.reset()
        self.module.reset()
        self.tick = 0
        self.failure = None
        code, count = self._sense_channel()  # what the device reads (envs.faults), as FingerBench
        self._code, self._count = code, count
        self._codes[:] = code
        self._counts[:] = count
        self._hist_codes[:] = code
        self._hist_counts[:] = count
        self._prev_action = 0.0
        self.fractured = False
        self.success_tick: Optional[int] = None
        self.in_band_run = 0
        self.peak_tension = float(self.module.tension)
        self.contact_force = 0.0
        self.peak_contact_force = 0.0
        self._distance = self._band_distance(float(self.module.tension))
        self._terms = {"time": 0.0, "progress": 0.0, "in_band": 0.0, "terminal": 0.0}
        if self.device_controller is not None and hasattr(self.device_controller, "reset"):
            self.device_controller.reset(self.module.calibration)
        return self._grasp_observation(), self._grasp_info()

    def check_action(self, action: Any) -> np.ndarray:
        """The action as float32 (1,) clipped to [-1, 1]; ``ValueError`` naming the problem otherwise."""
        return check_action(action, (1,), ("motor duty",)).astype(np.float32)  # envs.options' one rule

    def step(self, action):
        if self.module is None:
            raise RuntimeError("call reset() before step()")
        if self.failure is not None:
            raise RuntimeError(f"the episode was truncated by a simulator failure ({self.failure}); call reset()")
        if self.fractured or self.success_tick is not None:
            raise RuntimeError("the episode has terminated; call reset()")
        a = self.check_action(action)
        # the previous steps' last samples shift into the history before this step's samples are taken
        if self.history:
            self._hist_codes[:-1] = self._hist_codes[1:]
            self._hist_counts[:-1] = self._hist_counts[1:]
            self._hist_codes[-1] = self._codes[-1]
            self._hist_counts[-1] = self._counts[-1]
        m, obj, sim, ctrl = self.module, self.object, self.sim, self.device_controller
        lo, hi = self.band
        duty = float(a[0])
        in_band_ticks = 0
        reason = None
        for k in range(self.ticks_per_step):
            if ctrl is not None:
                duty = float(ctrl(FingerTickReading(self.device_tick, self._code, self._count, a)))
            self._actuate_channel(duty)  # FingerBench's: the plant faults around the motor step
            obj.actuate()
            sim.step()
            self.tick += 1
            obj.sense()
            code, count = self._sense_channel()
            self._code, self._count = code, count
            self._codes[k], self._counts[k] = code, count
            t = float(m.tension)
            if t > self.peak_tension:
                self.peak_tension = t
            prox, dist = self._contacts()
            self.contact_force = max(prox, dist)
            if self.contact_force > self.peak_contact_force:
                self.peak_contact_force = self.contact_force
            reason = self._divergence()
            if reason is not None:
                break
            if self.break_force is not None and self.contact_force > self.break_force:
                self.fractured = True
                break
            if lo <= t <= hi:
                self.in_band_run += 1
                in_band_ticks += 1
                if self.in_band_run >= self.hold_ticks:
                    self.success_tick = self.tick
                    break
            else:
                self.in_band_run = 0
        if reason is None and k + 1 < self.ticks_per_step:
            # an episode that ended mid-step: the rest of the step's samples repeat its last reading
            self._codes[k + 1:] = self._codes[k]
            self._counts[k + 1:] = self._counts[k]
        self._prev_action = float(a[0])
        obs = self._grasp_observation()
        reward = self._reward(in_band_ticks, k + 1)
        info = self._grasp_info()
        if reason is not None:
            self.failure = reason
            info["truncation_reason"] = reason
            obs = np.clip(np.nan_to_num(obs), self.observation_space.low, self.observation_space.high)
            return obs, reward, False, True, info
        terminated = self.fractured or self.success_tick is not None
        truncated = (not terminated) and self.tick >= self.max_ticks
        if truncated:
            info["truncation_reason"] = f"time limit ({self.max_seconds:g} s)"
        return obs, reward, bool(terminated), bool(truncated), info

    # ------------------------------------------------------------------ task
    def _band_distance(self, t: float) -> float:
        lo, hi = self.band
        return lo - t if t < lo else (t - hi if t > hi else 0.0)

    def _reward(self, in_band_ticks: int, ticks: int) -> float:
        w = self.weights
        d = self._band_distance(float(self.module.tension))
        terms = {
            "time": -w.time * ticks / TICK_HZ,
            "progress": w.progress * (self._distance - d) / self.band[0],
            "in_band": w.in_band * in_band_ticks / self.hold_ticks,
            "terminal": (w.success if self.success_tick is not None else 0.0)
            - (w.fracture if self.fractured else 0.0),
        }
        self._distance = d
        self._terms = terms
        return float(sum(terms.values()))

    def _grasp_observation(self) -> np.ndarray:
        m, h = self.module, self.history
        if self.observation_mode == "raw":
            parts = [self._codes, self._counts, self._hist_codes[:h], self._hist_counts[:h]]
        else:
            cal, mpc = m.calibration, self.hand.motor.excursion_per_count
            parts = [cal.slope * self._codes + cal.intercept, self._counts * mpc,
                     cal.slope * self._hist_codes[:h] + cal.intercept, self._hist_counts[:h] * mpc]
        obs = np.concatenate(parts + [np.array([self._prev_action])]).astype(np.float32)
        return obs

    def _grasp_info(self) -> Dict[str, Any]:
        t = float(self.module.tension)
        cal = self.module.calibration
        return {
            "is_success": self.success_tick is not None,
            "fracture": self.fractured,
            "success_time": None if self.success_tick is None else self.success_tick / TICK_HZ,
            "time": self.tick / TICK_HZ,
            "tick": self.tick,
            "peak_tension": self.peak_tension,
            "tension_true": t,
            "in_band": self.band[0] <= t <= self.band[1],
            "band": self.band,
            "stiffness": self.stiffness,
            "fragile": self.fragile,
            "break_force": self.break_force,
            "placement": self.placement,
            "finger": self.finger_name,
            "contact_force": self.contact_force,
            "peak_contact_force": self.peak_contact_force,
            "hold_time": self.in_band_run / TICK_HZ,
            "calibration": (cal.slope, cal.intercept),
            "reward_terms": dict(self._terms),
            **({} if self._faults is None else {"device_tick": self.device_tick,
                                                "faults": self._faults.active(self.tick)}),
        }

