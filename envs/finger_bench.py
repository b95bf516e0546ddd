"""``TendonHand/FingerBench-v1``: one PSF module (any finger or the thumb IP) on the paper's finger test
bench (Fig. 9a/9c), its plant a one-channel :class:`~envs.tendon_bank.TendonBank`."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np
import pybullet as pb
from gymnasium import spaces

from hand_urdf.frames import gravity_in_finger_frame
from hand_urdf.params import DEFAULT_HAND, PRELOADS, FingerParams, HandParams, ThumbParams, preload as preload_by_name
from hand_urdf.urdf_builder import URDF_DIR

from .actuator import SeaCalibration, SeriesElasticActuator, TensionSensor
from .bullet_sim import BulletSim, OwnsBulletSim
from .faults import check_faults, make_injector
from .options import check_action, check_flag, check_hand, check_name, check_render_mode, check_reset_options
from .objects import GRASPS, CylinderObject, cylinder_centre, material, thumb_cylinder_centre
from .psf_module import check_routing_friction
from .tendon_bank import BACKENDS, BankChannel, ChannelView, TendonBank


_ACTION_SHAPE, _ACTION_NAMES = (1,), ("motor duty",)  # check_action's arguments, built once
_FAST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))  # the Box's and numpy/SB3 policies' action dtypes

THUMB = "thumb"  # the ``finger`` name of the thumb IP channel
# the thumb's grasps: one joint cannot make the adaptive (proximal then distal) grasp
THUMB_GRASPS = ("distal_only",)
# the fingers' preload names the thumb accepts: the default only (it means nothing for the thumb, whose one
# spring preload is ThumbParams.ip_preload_deg); any other is refused rather than silently ignored
THUMB_PRELOADS = ("late_pip",)
_NO_LINK = -2  # a link index no PyBullet body has (the base is -1): the thumb's absent proximal phalanx


def _duty(action: Any) -> float:
    """``float(check_action(action, (1,), ("motor duty",))[0])``: the duty [-1, 1] of a (1,) action, a Python
    float. A float32/float64 ndarray already in [-1, 1] is read with ``item()`` (float32 -> float is exact, the
    value astype(float64) gives); anything else (NaN, inf, out of range, another type) takes check_action's
    path, its clip and its errors."""
    if type(action) is np.ndarray and action.shape == _ACTION_SHAPE and action.dtype in _FAST_DTYPES:
        x = action.item()
        if -1.0 <= x <= 1.0:
            return x
    return float(check_action(action, _ACTION_SHAPE, _ACTION_NAMES)[0])


def calibrate_on_load_cell(hand: HandParams, rng: np.random.Generator, points: int = 200,
                           max_tension: float = 45.0) -> SeaCalibration:
    """Fit eq. (3) by least squares against a simulated load cell (0 -> 45 N), as on the real bench."""
    sea = SeriesElasticActuator(hand.sea)
    sensor = TensionSensor(hand.sensor, rng, noise=True)
    tensions = np.linspace(0.0, max_tension, points)
    codes = [sensor.code(sea.block_displacement(t / hand.sea.tendon_stiffness)) for t in tensions]
    return SeaCalibration.fit(codes, tensions)


def randomised_hand(hand: HandParams, rng: np.random.Generator) -> HandParams:
    """Unit-to-unit variation of the parts the URDF does not fix (springs, SEA, sensor, pad, motor)."""
    def scale(x: float, rel: float) -> float:
        return float(x * (1.0 + rel * rng.uniform(-1.0, 1.0)))

    return dataclasses.replace(
        hand,
        sea=dataclasses.replace(hand.sea, k_sea=scale(hand.sea.k_sea, 0.03)),
        springs=dataclasses.replace(hand.springs,
                                    stiffness_per_spring=scale(hand.springs.stiffness_per_spring, 0.05)),
        sensor=dataclasses.replace(hand.sensor, pot_length=scale(hand.sensor.pot_length, 0.02),
                                   block_zero_position=hand.sensor.block_zero_position
                                   + float(rng.uniform(-1e-4, 1e-4))),
        pad=dataclasses.replace(hand.pad, stiffness=scale(hand.pad.stiffness, 0.10)),
        motor=dataclasses.replace(hand.motor, no_load_speed=scale(hand.motor.no_load_speed, 0.03)),
    )


class FingerBenchEnv(OwnsBulletSim, gym.Env):
    """One PSF module (a finger or the thumb IP, + MPC-SEA) on a fixture, optionally facing the 50 mm test
    cylinder.

    The device's view: the observation is what the Teensy reads, never simulator state.

    **Observation** ``Box(2,) float32`` (``observation="calibrated"``, default)

    =====  ==========================================  ======  ==========================
    index  element                                     unit    range
    =====  ==========================================  ======  ==========================
    0      tendon tension, ADC code through eq. (3)    N       [T(code 0), T(code 2047)]
    1      tendon excursion, encoder counts x m/count  m       spool range [-0.010, 0.045]
    =====  ==========================================  ======  ==========================

    With ``observation="raw"`` the same two elements are the integer ADC code (0..2047) and the
    encoder count, as float32.

    **Action** ``Box(1,) float32`` in [-1, 1]: motor PWM duty (+ reels the tendon in = flexes). |duty|
    below the 3 % dead band does not move the motor; the gearbox holds the spool at zero duty. The envs' one
    action rule (:mod:`envs.options`): values outside [-1, 1] are clipped; a wrong shape (a scalar, ``(2,)``,
    an empty array), a non-real dtype (strings, objects, bools), ``None``, NaN or inf raise ``ValueError``
    naming the element or the expected shape. ``reset`` takes no options (any key is a ``ValueError``).

    **Reward** 0 (a measurement bench, not a task); **termination** never; **truncation** by the
    registered ``max_episode_steps`` (5000 ticks = 5 s), or by a simulator failure: if the state leaves what
    the hardware can reach (non-finite values, a joint more than 5 deg outside its limits, the pad outside
    [-travel, 2 travel], a tension above twice the SEA's block limit), the step returns ``truncated=True``
    with ``info["truncation_reason"]`` saying what diverged and at which tick (a simulator failure is not an
    MDP terminal state). The physics is built so that this does not happen (tests run every finger and scene
    at full duty, and the whole friction range); after such a truncation ``step`` raises ``RuntimeError``
    until ``reset``. One step is one 1 ms control tick.

    **info**: ``tick``, ``q_mcp``/``q_pip`` true absolute joint angles [rad] (the channel's q1/q2 slots,
    see below), ``tension`` true cable
    tension [N], ``tension_spring`` its elastic part (what moves the block, i.e. what the SEA measures),
    ``excursion`` true [m], ``tendon_length`` l(q) [m], ``adc_code``, ``encoder_count``,
    ``contact_proximal``/``contact_distal`` (bool), ``force_proximal``/``force_distal`` normal contact
    force sums [N], ``pad_compression`` [m], ``object_deformation`` [m]; ``truncation_reason`` (str) only
    on a step truncated by a simulator failure.

    **The thumb** (``finger="thumb"``): the thumb IP channel on its bench module (``finger_thumb.urdf``:
    metacarpal fixed, one tendon joint ``t_ip``, the pad), with :class:`~hand_urdf.params.ThumbParams`, its
    own routing (l_ip over an idler) and its own spring preload ``ThumbParams.ip_preload_deg``. The info
    keys are the fingers', read as the q1/q2 slots the controller tables use (``build_tables("thumb_ip")``):
    ``q_mcp`` is the IP angle (q1 slot), ``q_pip`` the constant initial angle (q2 slot, what the thumb's
    reference profile and tables hold there), and ``q_ip`` (the IP angle again, by its own name) is added.
    There is no proximal phalanx: ``contact_proximal`` is always False and ``force_proximal`` 0. The
    thumb's grasp is ``obj="distal_only"`` only (one joint cannot make an adaptive grasp): the cylinder
    is placed by the thumb's kinematics so that its pad touches at the middle of the IP's RoM
    (:func:`~envs.objects.thumb_cylinder_centre`, 43.5 deg). ``preload`` is a finger option: the thumb
    accepts only the default ``late_pip`` (which it does not use) and refuses ``early_pip`` with a
    ``ValueError``, rather than ignoring a choice it cannot honour; ``obj="adaptive"`` is refused the same
    way.

    **Options** (constructor): ``finger`` (index, middle, ring, little, thumb), ``orientation`` (sideways,
    palm_down, or any hand orientation as a quaternion), ``preload`` (late_pip 36/32 deg, early_pip
    28/12 deg), ``obj`` (None, adaptive, distal_only), ``stiffness`` (rigid, soft12, soft6, soft3),
    ``sensor_noise`` (ADC noise on), ``randomise`` (unit variation of springs/SEA/sensor/pad/motor, object
    placement +-1 mm; the device then calibrates eq. (3) on a simulated load cell), ``routing_friction``
    (Coulomb coefficient in [0, 1), a real finite number), ``observation`` (calibrated, raw), ``hand`` (a
    :class:`HandParams`), ``backend`` (the plant's tendon bank: ``"c"`` compiled, default, or ``"python"``,
    its reference; bit-identical), ``faults`` (off by default: a :class:`~envs.faults.Fault` or a sequence of
    them on channel 0 (or the finger's name): ADC stuck or saturated, encoder glitch or jump, tendon slack or
    snap, motor stall, sensor dropout, tick overrun, :mod:`envs.faults`; the observation and ``adc_code`` /
    ``encoder_count`` are then what the device reads, ``info["faults"]`` lists the active ones and
    ``info["device_tick"]`` is the tick counter the device sees). Invalid options raise at construction: ``TypeError`` for a wrong type (a bool
    option given ``"False"`` or ``1``, a name given a number), ``ValueError`` for a value outside the
    allowed set or range, naming the parameter and what it accepts.
    ``hand`` may also be given in its dict form (``dataclasses.asdict``, what ``EnvSpec.to_json`` writes and
    ``EnvSpec.from_json`` returns), converted back by :func:`envs.options.check_hand`, so a spec round-trips
    through JSON. :meth:`apply_fingertip_force` pushes the fingertip for disturbance studies.

    **Rendering**: ``render_fps`` is 1000 (one step = one 1 ms tick, so a recorded video plays in real time);
    ``render_mode="rgb_array"`` returns TinyRenderer frames headless, ``"human"`` opens PyBullet's GUI (one per
    process) and needs an X display: without ``DISPLAY`` the constructor raises ``ValueError`` naming it.

    **Copies and processes**: ``copy.copy``, ``copy.deepcopy`` and ``pickle`` raise ``TypeError``
    (:data:`envs.bullet_sim.COPY_MESSAGE`): a PyBullet client cannot be duplicated, so make a second env with
    ``gym.make(env.spec.id, **env.spec.kwargs)`` or the constructor. In a fresh or spawned process (e.g.
    ``AsyncVectorEnv(..., context="spawn")``, SB3's ``SubprocVecEnv`` with ``start_method="spawn"``) use the
    module-prefixed id ``"envs:TendonHand/FingerBench-v1"``: Gymnasium imports ``envs`` (which registers the
    ids) before making it, while the bare ``TendonHand/...`` id exists only where ``envs`` was imported.

    **Version history**

    * v0: initial release.
    * v1 (issue 8): robust physics. The SEA's sliding block is a state integrated implicitly (springs in
      parallel with the block friction, in series with the cable), so the block damping and the end stop no
      longer act on the finger as explicit stiff feedback (the little finger diverged at full duty with its
      MCP on the RoM); routing friction is Coulomb friction solved by the constraint solver instead of a
      ``tanh(qd/0.05)`` velocity feedback (diverged from mu = 0.4); options are validated at construction;
      a remaining simulator failure truncates instead of raising mid-episode. Issue 8 also changes, in
      ``hand_urdf``, the finger routing (a real cable path), the reading of Table I's joint stiffness
      (0.86 N mm/deg per joint), the SEA block damping (30 N s/m) and the soft contact model (a local,
      nonlinear penalty law per infill); all of them change trajectories, hence v1. The finger now leaves
      its stop at ~1.9 N, closes in ~1.32 s and keeps its proximal phalanx on a rigid cylinder to 40 N.
      Also in v1: ``finger="thumb"`` runs the thumb IP channel (one tendon joint; info adds ``q_ip``); the
      fingers' trajectories are unchanged by it. The plant runs on :class:`~envs.tendon_bank.TendonBank`
      (issue 9: one channel, no sampling skew, compiled by default; ``module`` is its
      :class:`~envs.tendon_bank.ChannelView`), bit-identical to the former ``PsfModule``, so v1 stays.
    """

    # one step is one 1 ms tick: a recorded video plays in real time at 1000 frames/s
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 1000}

    def __init__(self, finger: str = "middle", orientation: str = "sideways", preload: str = "late_pip",
                 obj: Optional[str] = None, stiffness: str = "rigid", sensor_noise: bool = True,
                 randomise: bool = False, routing_friction: float = 0.0, observation: str = "calibrated",
                 hand: HandParams = DEFAULT_HAND, render_mode: Optional[str] = None, backend: str = "c",
                 faults: Any = ()) -> None:
        # every option is checked here, once: the 1 kHz step trusts them
        hand = check_hand(hand)  # a HandParams, or its dict form (EnvSpec.from_json)
        if obj is not None:
            check_name("obj", obj, GRASPS)
        check_name("observation", observation, ("calibrated", "raw"))
        self.backend = check_name("backend", backend, BACKENDS)
        render_mode = check_render_mode(render_mode)
        self.nominal_hand = hand
        self.finger_name = check_name("finger", finger, [f.name for f in hand.fingers] + [THUMB])
        self.is_thumb = self.finger_name == THUMB
        self.faults = check_faults(faults, (self.finger_name,))  # one channel: 0 or the finger's name
        self._faults = None  # the episode's FaultInjector (envs.faults), None without faults
        self.device_tick = 0
        # the digit's parameters: FingerParams, or ThumbParams for the thumb
        self.digit: FingerParams | ThumbParams = hand.thumb if self.is_thumb else hand.finger(self.finger_name)
        self.gravity = gravity_in_finger_frame(orientation)
        self.orientation = orientation
        self.preload_name = check_name("preload", preload, sorted(PRELOADS))
        if self.is_thumb:
            if preload not in THUMB_PRELOADS:
                raise ValueError(f"preload={preload!r} is a finger option: the thumb has one spring preload "
                                 f"(ThumbParams.ip_preload_deg = {hand.thumb.ip_preload_deg} deg) and accepts only "
                                 f"the default {list(THUMB_PRELOADS)}")
            if obj is not None and obj not in THUMB_GRASPS:
                raise ValueError(f"obj={obj!r} needs two joints: with finger='thumb' obj must be None or one of "
                                 f"{list(THUMB_GRASPS)}")
        # None for the thumb (its preload is ThumbParams.ip_preload_deg)
        self.spring_preload = None if self.is_thumb else preload_by_name(preload)
        self.obj = obj
        if not isinstance(stiffness, str):
            raise TypeError(f"stiffness must be a str (a material name), got {stiffness!r}")
        self.material = material(stiffness)  # ValueError naming the materials for an unknown name
        self.sensor_noise = check_flag("sensor_noise", sensor_noise)
        self.randomise = check_flag("randomise", randomise)
        self.routing_friction = check_routing_friction(routing_friction)
        self.observation_mode = observation
        self.render_mode = render_mode
        nominal_cal = SeaCalibration.nominal(hand.sea, hand.sensor)
        lo_code, hi_code = 0, hand.sensor.adc_max_code
        x_lo, x_hi = hand.motor.excursion_range
        if observation == "calibrated":
            # randomised units calibrate to slightly different lines: widen by 10 % to contain them
            t_lo, t_hi = nominal_cal.tension(lo_code), nominal_cal.tension(hi_code)
            span = t_hi - t_lo
            low = np.array([t_lo - 0.1 * span, x_lo - 1e-4], dtype=np.float32)
            high = np.array([t_hi + 0.1 * span, x_hi + 1e-4], dtype=np.float32)
        else:
            per = hand.motor.excursion_per_count
            low = np.array([lo_code, math.floor(x_lo / per) - 1], dtype=np.float32)
            high = np.array([hi_code, math.floor(x_hi / per) + 1], dtype=np.float32)
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(1,), dtype=np.float32)
        self.sim: Optional[BulletSim] = None
        self.bank: Optional[TendonBank] = None  # the one-channel tendon bank (sample_skew None: no latency)
        self.module: Optional[ChannelView] = None  # its channel, with PsfModule's attributes
        self.object: Optional[CylinderObject] = None
        self.tick = 0
        self.failure: Optional[str] = None  # why the episode was truncated by a simulator failure

    # ------------------------------------------------------------------ scene
    def _build(self, rng: np.random.Generator) -> None:
        if self.sim is not None:
            self.sim.close()
        hand = randomised_hand(self.nominal_hand, rng) if self.randomise else self.nominal_hand
        self.hand = hand
        calibration = (calibrate_on_load_cell(hand, rng) if self.randomise
                       else SeaCalibration.nominal(hand.sea, hand.sensor))
        sim = BulletSim(dt=hand.dt, gravity=self.gravity, gui=self.render_mode == "human")
        body = sim.load_urdf(URDF_DIR / f"finger_{self.finger_name}.urdf")
        # the (possibly randomised) hand's digit; the bench modules name their joints f_* and t_*
        digit = hand.thumb if self.is_thumb else hand.finger(self.finger_name)
        self.digit = digit
        joints = ("t_ip", "t_pad") if self.is_thumb else ("f_mcp", "f_pip", "f_pad")
        channel = BankChannel(self.finger_name, "thumb_ip" if self.is_thumb else "finger", digit, self.spring_preload,
                              calibration, joints, sample_skew=None)
        self.bank = TendonBank(sim, body, [channel], hand, rng if self.sensor_noise else None,
                               sensor_noise=self.sensor_noise, routing_friction=self.routing_friction,
                               backend=self.backend)
        self.module = ChannelView(self.bank, 0)
        self._bind_hot_path(sim, calibration)
        self._faults = make_injector(self.faults, hand)
        self._proximal_link = _NO_LINK if self.module.proximal_link is None else self.module.proximal_link
        self.object = None
        if self.obj is not None:
            u, v = (thumb_cylinder_centre(digit, hand.pad) if self.is_thumb
                    else cylinder_centre(digit, hand.pad, self.obj))
            if self.randomise:
                u, v = u + float(rng.uniform(-1e-3, 1e-3)), v + float(rng.uniform(-1e-3, 1e-3))
            self.object = CylinderObject(sim, (u, v), self.material, touchers=(body,),
                                         pad_stiffness=hand.pad.stiffness)
        self.sim = sim
        self.finger_body = body
        # what the hardware cannot reach: the divergence check's bounds (generous, so only a failure trips them)
        margin = math.radians(5.0)
        q0 = digit.initial_angle
        # (q1, q2) slots: the thumb's q2 slot is its constant initial angle
        ranges = ((q0, digit.ip_rom), (q0, q0)) if self.is_thumb else ((q0, digit.mcp_rom), (q0, digit.pip_rom))
        self._joint_bounds = tuple((lo - margin, hi + margin) for lo, hi in ranges)
        self._pad_bounds = (-hand.pad.travel, 2.0 * hand.pad.travel)
        self._tension_bound = 2.0 * hand.sea.max_tension

    def _bind_hot_path(self, sim: BulletSim, calibration: SeaCalibration) -> None:
        """What :meth:`step` reads each 1 ms tick, bound once per scene (issue 12 item 7: the Python around
        the physics was ~2/3 of a step): the bank's channel-0 rows (views of its
        buffers, which it overwrites in place), the calibration's line and the encoder's scale."""
        self._q_row = self.bank.q[0]  # (3,) view: [q1, q2, pad]
        self._tension = self.bank.tension  # (1,)
        self._slope, self._intercept = calibration.slope, calibration.intercept
        self._metres_per_count = self.bank.encoder.metres_per_count
        self._raw = self.observation_mode == "raw"
        self._distal_links = self.module.distal_links

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        check_reset_options(options)  # none: an unknown key is an error, not silently ignored
        super().reset(seed=seed)
        # the scene is rebuilt from the env's generator: same seed -> same unit, noise and placement
        self._build(self.np_random)
        if self.object is not None:
            self.object.reset()
        self.module.reset()
        self.tick = 0
        self.failure = None
        return self._observation(), self._info()

    def step(self, action):
        if self.module is None:
            raise RuntimeError("call reset() before step()")
        if self.failure is not None:
            raise RuntimeError(f"the episode was truncated by a simulator failure ({self.failure}); call reset()")
        # the envs' one action rule (envs.options): shape (1,), real, finite, then clipped to [-1, 1]
        duty = _duty(action)
        self._actuate_channel(duty)
        obj = self.object
        soft = obj is not None and obj.contact is not None  # a rigid object's actuate/sense are no-ops
        if soft:
            obj.actuate()
        self.sim.step()
        self.tick += 1
        if soft:
            obj.sense()
        obs = self._observation()
        # the channel's state, read once for the divergence check and the info (same floats as ChannelView's)
        q, tension = self._q_row.tolist(), self._tension.item(0)
        reason = self._divergence(q, tension)
        info = self._info(q, tension)
        if reason is not None:
            self.failure = reason
            info["truncation_reason"] = reason
            return np.clip(np.nan_to_num(obs), self.observation_space.low, self.observation_space.high), \
                0.0, False, True, info
        return obs, 0.0, False, False, info

    def _divergence(self, q: Optional[list] = None, tension: Optional[float] = None) -> Optional[str]:
        """What left the reachable state this tick, or None (a few float comparisons per tick).

        ``q`` ([q1, q2, pad]: rad, rad, m) and ``tension`` [N]: the channel's state if the caller has read it
        (``module.q``, ``module.tension``), else read here."""
        if q is None:
            q = self._q_row.tolist()
        if tension is None:
            tension = self._tension.item(0)
        q1, q2, pad = q
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(pad) and math.isfinite(tension)):
            return f"simulation diverged at tick {self.tick}: non-finite state q={q}, tension={tension}"
        (lo1, hi1), (lo2, hi2) = self._joint_bounds
        if not (lo1 <= q1 <= hi1 and lo2 <= q2 <= hi2):
            if self.is_thumb:
                return (f"simulation diverged at tick {self.tick}: IP angle {math.degrees(q1):.2f} deg beyond "
                        f"its limits by more than 5 deg")
            return (f"simulation diverged at tick {self.tick}: joint angles MCP {math.degrees(q1):.2f} deg, "
                    f"PIP {math.degrees(q2):.2f} deg beyond their limits by more than 5 deg")
        if not self._pad_bounds[0] <= pad <= self._pad_bounds[1]:
            return (f"simulation diverged at tick {self.tick}: pad compression {pad * 1e3:.3f} mm outside "
                    f"[-travel, 2 travel] = [{self._pad_bounds[0] * 1e3:.2f}, {self._pad_bounds[1] * 1e3:.2f}] mm")
        if tension > self._tension_bound:
            return (f"simulation diverged at tick {self.tick}: tension {tension:.1f} N above twice the SEA's "
                    f"block limit ({self._tension_bound:.1f} N)")
        return None

    def _observation(self) -> np.ndarray:
        code, count = self._sense_channel()
        self._code, self._count = code, count
        if self._raw:
            return np.array([code, count], dtype=np.float32)
        # eq. (3) and the encoder's scale: SeaCalibration.tension and Encoder.excursion, inlined (same operations)
        return np.array([self._slope * code + self._intercept, count * self._metres_per_count], dtype=np.float32)

    def _contacts(self) -> Tuple[float, float]:
        if self.object is None:
            return 0.0, 0.0
        # the thumb asks for a link no body has: its proximal force is 0 by construction
        return self.object.contact_forces(self.finger_body, self._proximal_link, self._distal_links)

    def _info(self, q: Optional[list] = None, tension: Optional[float] = None) -> Dict[str, Any]:
        """The ground truth (class docstring's **info**); ``q``, ``tension`` as :meth:`_divergence`."""
        if q is None:
            q = self._q_row.tolist()
        if tension is None:
            tension = self._tension.item(0)
        bank = self.bank
        prox, dist = self._contacts()
        info = {
            "tick": self.tick,
            "q_mcp": q[0],
            "q_pip": q[1],
            "tension": tension,
            "tension_spring": bank.elastic_tension.item(0),  # Python floats, as float(a[0])
            "excursion": bank.excursion.item(0),
            "tendon_length": bank.tendon_length.item(0),
            "adc_code": self._code,
            "encoder_count": self._count,
            "contact_proximal": prox > 0.0,
            "contact_distal": dist > 0.0,
            "force_proximal": prox,
            "force_distal": dist,
            "pad_compression": q[2],
            "object_deformation": self.object.deformation if self.object is not None else 0.0,
        }
        if self.is_thumb:
            info["q_ip"] = q[0]
        if self._faults is not None:
            info["device_tick"] = self.device_tick
            info["faults"] = self._faults.active(self.tick)
        return info

    def _actuate_channel(self, duty: float) -> None:
        """The channel's duty for the coming tick, with the plant faults (envs.faults) around the motor step."""
        f = self._faults
        if f is None:
            self.module.actuate(duty)
            return
        f.before_actuate(self.tick + 1, self.bank)
        self.module.actuate(duty)
        f.after_actuate(self.tick + 1, self.bank)

    def _sense_channel(self) -> Tuple[int, int]:
        """(ADC code, encoder count) the device reads at this tick (the faults' view; sets device_tick)."""
        codes, counts = self.bank.sense()
        self.device_tick = self.tick
        if self._faults is not None:
            self.device_tick = self._faults.readings(self.tick, codes, counts, self.bank.excursion)
        return codes.item(0), counts.item(0)  # Python ints, as int(codes[0]) without the numpy scalar

    def apply_fingertip_force(self, force: float) -> None:
        """Push on the fingertip for the next step only [N], normal to the distal phalanx's palmar face.

        Positive pushes toward the back of the hand (forced extension), negative toward the palm
        (forced flexion). The point is the middle of the silicone pad. For disturbance experiments: a
        controller never calls this.
        """
        if self.module is None:
            raise RuntimeError("call reset() before apply_fingertip_force()")
        if not math.isfinite(force):
            raise ValueError(f"force must be finite, got {force}")
        f = self.digit
        point = (f.distal_length * (1.0 + self.hand.pad.start_fraction) / 2.0, 0.0, -f.thickness / 2.0)
        self.sim.client.applyExternalForce(self.finger_body, self.module.distal_links[0], [0.0, 0.0, float(force)],
                                           point, pb.LINK_FRAME)

    def render(self):
        """``rgb_array``: the bench's frame (height, width, 3) uint8; ``human``: None (the GUI draws itself)."""
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        # the camera's up is against gravity so the picture shows the bench as mounted
        up = int(np.argmax(np.abs(self.gravity)))
        return self.sim.render(target=(0.035, 0.0, -0.03), distance=0.2, yaw=0.0, pitch=-5.0 if up == 2 else 0.0,
                               up_axis=up)

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None
            self.bank = None
            self.module = None
