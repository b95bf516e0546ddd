"""Fault injection for the envs (issue 12 item 3): what breaks on a real hand, acting where it acts.

Off by default (``faults=()`` on FingerBench, FingerGrasp, HandGrasp and BlindGrasp). A fault is a
:class:`Fault` (``kind``, ``channel``, ``start_s``, ``value``); from its onset tick ``k0 = round(start_s /
dt)`` on (every reading dated ``tick >= k0``, every physics step that ends at ``tick >= k0``) it acts either
on **what the device sees** (ADC codes, encoder counts, the tick counter) or on **the plant** (the tendon
and the motor in the physics), as the real failure would:

==============  =======  ===================================================================================
kind            acts on  what happens (``value``: its default)
==============  =======  ===================================================================================
adc_stuck       device   the channel's ADC code freezes at the last code read before the onset
adc_saturated   device   the code sits on a rail: ``value`` 2047 (default, ``adc_max_code``: a wiper shorted
                         to V_ref) or 0 (to ground)
encoder_glitch  device   one reading (the onset tick's) is off by ``value`` counts (default 1000), then
                         the counter reads true again
encoder_jump    device   the counter is off by ``value`` counts (default 1000) from the onset on (a lost
                         zero / a missed index): a permanent offset
tendon_slack    plant    the tendon gains ``value`` m of length (default 10 mm, at most 10 mm: a knot
                         slips): the SEA's stretch ``x - l`` drops by it, so the tension drops, the finger
                         springs back and the spool reels in without load until the slack is taken up; the
                         encoder still counts the spool. (A slip shorter than the tendon's current
                         flexion excursion is mostly taken up by the finger springing back: at 6 mm of
                         flexion a 5 mm slip re-tensions within ~33 ticks.)
tendon_snap     plant    the tendon breaks: it carries no tension at all from the onset on (the plant's
                         stretch is kept below zero, so the SEA's block relaxes to rest, the joints get no
                         tendon torque and the finger springs back); the spool runs free and the encoder
                         counts it
motor_stall     plant    the motor stops turning whatever the duty (a jammed gearbox or a burnt winding):
                         the spool holds its onset excursion (the gearbox is not back-drivable)
sensor_dropout  device   the ADC read fails every tick and returns the HAL's failure value
                         :data:`ADC_FAIL_CODE` (-1, outside the ADS1015's 0..2047: an I2C NACK or timeout;
                         ``psf_hal_read_adc`` documents it)
tick_overrun    device   the device misses ``value`` ticks (default 2) at the onset: the tick counter it
                         sees jumps by ``value + 1`` (later ticks follow on from there)
==============  =======  ===================================================================================

``channel`` is a PSF channel: an index or a name of the env's channels (FingerBench and FingerGrasp have one,
0 or the finger's name; HandGrasp and BlindGrasp five: index, middle, ring, little, thumb_ip); a
``tick_overrun`` is the device's and ignores it (give 0). With faults configured, ``info["faults"]`` lists the
faults active at the step's last tick (dicts: kind, channel (index), start_s, value) and ``info["device_tick"]``
is the tick counter the device sees (without faults neither key is there and nothing in the step changes). The
observation keeps the device's value: a dropout's -1 is one code below a raw observation space's low bound.

What the firmware makes of each (policies.state_machine, the C core alike; bounds from the onset reading, at
full duty in a flexing phase): saturated ADC -> FAULT_ADC_RANGE, dropout -> FAULT_SENSOR_DROPOUT, glitch or
jump (beyond max_counts_per_tick) -> FAULT_ENCODER_JUMP, overrun -> FAULT_TICK_GAP, all on the tick read;
slack and snap -> FAULT_TENDON_SLACK within 50 ticks (from free-flexion tension); stuck ADC -> FAULT_ADC_STUCK
within 50 (past the blank excursion); stall -> FAULT_MOTOR_STALL within 41 (Thresholds.stall_ticks + 1).

The plant faults change the tendon bank's motor state between ticks (:func:`_motor_state`: the same two
attributes, ``excursion`` [m] and ``speed`` [m/s], on either backend), so the physics (tension, joint torques,
the object's load) follows; the encoder reading is then the spool's excursion (the plant's plus the slack)
through :class:`~envs.actuator.Encoder`'s ``floor(x / m_per_count)``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .options import dataclass_from_dict

ADC_FAIL_CODE = -1  # the HAL's failure value of an ADC read (firmware_port/include/psf_hal.h)
PLANT_KINDS = ("tendon_slack", "tendon_snap", "motor_stall")
DEVICE_KINDS = ("adc_stuck", "adc_saturated", "encoder_glitch", "encoder_jump", "sensor_dropout", "tick_overrun")
KINDS = DEVICE_KINDS[:4] + PLANT_KINDS + DEVICE_KINDS[4:]
DEFAULT_VALUE: Dict[str, Union[int, float]] = {"adc_saturated": 2047, "encoder_glitch": 1000, "encoder_jump": 1000,
                                               "tendon_slack": 10.0e-3, "tick_overrun": 2}
MAX_SLACK = 0.01  # m: a tendon_slack fault's largest value (the spool range's 10 mm below zero)
MAX_COUNTS = 10 ** 6  # |value| of an encoder fault: 4.5 m of tendon, far beyond any spool
SNAP_GAP = 1.0e-3  # m: a snapped tendon's stretch is kept this far below zero (> one tick of joint motion)


@dataclass(frozen=True)
class Fault:
    """One injected fault (module docstring's table). ``channel``: PSF channel index or name; ``start_s``:
    onset [s] after ``reset``; ``value``: the kind's magnitude (None: its default, :data:`DEFAULT_VALUE`;
    kinds without one take None only)."""

    kind: str
    channel: Union[int, str] = 0
    start_s: float = 0.0
    value: Optional[float] = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str):
            raise TypeError(f"Fault.kind must be a str, one of {list(KINDS)}, got {self.kind!r}")
        if self.kind not in KINDS:
            raise ValueError(f"Fault.kind must be one of {list(KINDS)}, got {self.kind!r}")
        c = self.channel
        if isinstance(c, bool) or not isinstance(c, (numbers.Integral, str)):
            raise TypeError(f"Fault.channel must be a channel index (int) or name (str), got {c!r}")
        s = self.start_s
        if isinstance(s, bool) or not isinstance(s, numbers.Real):
            raise TypeError(f"Fault.start_s must be a real number of seconds, got {s!r}")
        if not (math.isfinite(s) and s >= 0.0):
            raise ValueError(f"Fault.start_s must be a finite time >= 0 s, got {s!r}")
        object.__setattr__(self, "start_s", float(s))
        object.__setattr__(self, "value", _check_value(self.kind, self.value))

    def as_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)


def _check_value(kind: str, v: object) -> Optional[Union[int, float]]:
    """The kind's magnitude, type- and range-checked (None: the default)."""
    if kind not in DEFAULT_VALUE:
        if v is not None:
            raise ValueError(f"a {kind} fault takes no value (value=None), got {v!r}")
        return None
    if v is None:
        return DEFAULT_VALUE[kind]
    if kind == "tendon_slack":
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise TypeError(f"a tendon_slack fault's value is metres of slack (a real number), got {v!r}")
        # at most 10 mm: the plant's excursion (the spool's minus the slack) must stay inside the motor's range
        # (MotorParams.excursion_range starts at -10 mm), where the motor model would clamp it
        if not (math.isfinite(v) and 0.0 < v <= MAX_SLACK):
            raise ValueError(f"a tendon_slack fault's value must be in (0, {MAX_SLACK}] m, got {v!r}")
        return float(v)
    # integer kinds: a float with an integral value is accepted (JSON writes ints as ints, but be lenient)
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not float(v).is_integer():
        raise TypeError(f"a {kind} fault's value must be an integer, got {v!r}")
    i = int(v)
    if kind == "adc_saturated" and i not in (0, 2047):
        raise ValueError(f"an adc_saturated fault's value is the rail it sits on: one of [0, 2047], got {v!r}")
    if kind in ("encoder_glitch", "encoder_jump") and not (i != 0 and abs(i) <= MAX_COUNTS):
        raise ValueError(f"a {kind} fault's value must be a nonzero count in [-{MAX_COUNTS}, {MAX_COUNTS}], "
                         f"got {v!r}")
    if kind == "tick_overrun" and not 1 <= i <= 1000:
        raise ValueError(f"a tick_overrun fault's value is the ticks missed, in [1, 1000], got {v!r}")
    return i


def check_faults(value: object, channels: Sequence[str]) -> Tuple[Fault, ...]:
    """The ``faults`` option: None or () (no fault), a :class:`Fault`, its dict form (``EnvSpec.to_json``), or a
    sequence of them; each channel resolved to its index in ``channels``. ``TypeError`` / ``ValueError``
    naming the fault and what it accepts."""
    if value is None:
        return ()
    if isinstance(value, (Fault, Mapping)):
        value = (value,)
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise TypeError(f"faults must be a Fault, its dict form or a sequence of them, got {value!r}")
    out = []
    for k, f in enumerate(value):
        if isinstance(f, Mapping):
            f = dataclass_from_dict(Fault, dict(f), f"faults[{k}]")
        if not isinstance(f, Fault):
            raise TypeError(f"faults[{k}] must be a Fault or its dict form, got {f!r}")
        c = f.channel
        if isinstance(c, str):
            if c not in channels:
                raise ValueError(f"faults[{k}].channel must be one of {list(channels)} or an index in "
                                 f"[0, {len(channels) - 1}], got {c!r}")
            c = list(channels).index(c)
        elif not 0 <= int(c) < len(channels):
            raise ValueError(f"faults[{k}].channel must be an index in [0, {len(channels) - 1}] or one of "
                             f"{list(channels)}, got {c!r}")
        out.append(dataclasses.replace(f, channel=int(c)))
    return tuple(out)


def _motor_state(bank: Any, i: int) -> Any:
    """Channel i's motor state in the tendon bank: an object with ``excursion`` [m] and ``speed`` [m/s]
    (the compiled backend's ``tb_channel`` struct, or the reference backend's :class:`GearMotor`)."""
    return bank._c._ch[i] if bank.backend == "c" else bank._ref[i].motor


class FaultInjector:
    """The faults of one env, applied tick by tick. Per tick: :meth:`before_actuate` and :meth:`after_actuate`
    around the bank's ``actuate`` (``tick`` = the tick the coming physics step ends at), then, after the
    bank's ``sense``, :meth:`readings` (the tick's readings, changed in place) which returns the device's
    tick counter."""

    def __init__(self, faults: Sequence[Fault], dt: float, metres_per_count: float,
                 excursion_range: Tuple[float, float]) -> None:
        self.faults = tuple(faults)
        self.onset = tuple(int(round(f.start_s / dt)) for f in self.faults)
        self.mpc = float(metres_per_count)
        self.x_lo, self.x_hi = (float(v) for v in excursion_range)
        self.reset()

    def reset(self) -> None:
        """Forget every fault's state (``reset`` of the env: the episode starts healthy until the onsets)."""
        self.started = [False] * len(self.faults)
        self.hold: Dict[int, float] = {}  # stalled channel -> the excursion its spool holds [m]
        self.slack: Dict[int, float] = {}  # channel -> spool excursion minus the plant's [m] (slack, snap)
        self.frozen: Dict[int, int] = {}  # adc_stuck channel -> its frozen code
        self.last_codes: Optional[np.ndarray] = None
        self.tick_offset = 0

    def active(self, tick: int) -> List[Dict[str, Any]]:
        """The faults active at ``tick`` (``info["faults"]``)."""
        return [f.as_dict() for f, k0 in zip(self.faults, self.onset)
                if tick >= k0 and not (f.kind == "encoder_glitch" and tick != k0)]

    # ------------------------------------------------------------------ plant
    def before_actuate(self, tick: int, bank: Any) -> None:
        """Before the motors step toward ``tick``: a stall's onset takes the spool's excursion it holds."""
        for f, k0 in zip(self.faults, self.onset):
            if f.kind == "motor_stall" and tick >= k0 and f.channel not in self.hold:
                self.hold[f.channel] = float(_motor_state(bank, f.channel).excursion)

    def after_actuate(self, tick: int, bank: Any) -> None:
        """After the motors stepped toward ``tick``: the plant faults rewrite the motor state the coming
        physics step and the bank's next sense use."""
        for j, (f, k0) in enumerate(zip(self.faults, self.onset)):
            if tick < k0 or f.kind not in PLANT_KINDS:
                continue
            i = f.channel
            m = _motor_state(bank, i)
            if f.kind == "motor_stall":
                m.excursion, m.speed = self.hold[i], 0.0  # whatever the duty, the spool does not turn
            elif f.kind == "tendon_slack" and not self.started[j]:
                self.slack[i] = self.slack.get(i, 0.0) + float(f.value)
                m.excursion = float(m.excursion) - float(f.value)  # the tendon is longer: less stretch
            elif f.kind == "tendon_snap":
                off = self.slack.get(i, 0.0)
                spool = float(m.excursion) + off
                # no stretch, ever: the plant's excursion stays SNAP_GAP below the tendon's length
                plant = min(float(m.excursion), float(bank.tendon_length[i]) - SNAP_GAP)
                self.slack[i] = spool - plant
                m.excursion = plant
            self.started[j] = True
            off = self.slack.get(i, 0.0)
            if off and float(m.excursion) + off >= self.x_hi:  # the spool's own end of travel
                m.excursion, m.speed = self.x_hi - off, 0.0
            bank.excursion[i] = float(m.excursion)

    # ------------------------------------------------------------------ device
    def readings(self, tick: int, codes: np.ndarray, counts: np.ndarray, excursion: np.ndarray) -> int:
        """This tick's readings as the device sees them (``codes``/``counts`` (N,) int, changed in place;
        ``excursion`` (N,) the plant's excursions [m]); returns the device's tick counter."""
        for i, off in self.slack.items():  # the encoder counts the spool, slack or not
            counts[i] = math.floor((float(excursion[i]) + off) / self.mpc)
        for j, (f, k0) in enumerate(zip(self.faults, self.onset)):
            if tick < k0:
                continue
            i, kind = f.channel, f.kind
            if kind == "adc_stuck":
                if i not in self.frozen:
                    prev = self.last_codes[i] if self.last_codes is not None else codes[i]
                    self.frozen[i] = int(prev)
                codes[i] = self.frozen[i]
            elif kind == "adc_saturated":
                codes[i] = f.value
            elif kind == "sensor_dropout":
                codes[i] = ADC_FAIL_CODE
            elif kind == "encoder_jump":
                counts[i] += f.value
            elif kind == "encoder_glitch" and tick == k0:
                counts[i] += f.value
            elif kind == "tick_overrun" and not self.started[j]:
                self.tick_offset += f.value
            self.started[j] = True
        self.last_codes = codes.copy()
        return tick + self.tick_offset


def make_injector(faults: Tuple[Fault, ...], hand: Any) -> Optional[FaultInjector]:
    """The env's injector for its checked ``faults`` (None when there are none: the hot path stays as it was)."""
    if not faults:
        return None
    return FaultInjector(faults, hand.dt, hand.motor.excursion_per_count, hand.motor.excursion_range)
