"""Per-finger grasp-state estimator and state machine: the golden model of the firmware (Section III-B/C).

From one finger's ADC code and encoder count per 1 ms tick it detects proximal and distal contact,
estimates both joint angles at contact (eqs. (10)-(11)), the relative object stiffness (global loading
slope), decides rigid vs soft, halts on soft objects and on instability, and detects disturbances while
holding. It sees only what the device sees.

State diagram (names and numbers shared with the C port)::

    IDLE --start--> FREE_FLEXION --RMSE>R_prox--> CONTACT_CHECK --75 ms--+--slope<S_load--> DISTAL_SEARCH
                                                                         |                      | RMSE>R_dist
                                                                         +--slope>=S_load--> LOADING <---+
    LOADING --local slope>S_rigid: rigid, continue--> ... --T>=T_target--> HOLD
    LOADING --no rigid slope within dT_eval--> HALTED_SOFT (halt_on_soft) | continue to T_target
    LOADING --local slope<S_instab--> HALTED_UNSTABLE;  DISTAL_SEARCH --T>=T_target--> HOLD (no distal estimate)
    IDLE --preload(T)--> PRELOAD --T>=T_pre--> HOLD           (disturbance detection in HOLD/HALTED_SOFT)
    any --pause--> PAUSED --resume--> (previous state);   any --bad input--> FAULT (motor off)
    any --open--> RELEASE --x<=0--> IDLE

Contact detection (Section III-C): residuals r = T - T_ref(x) over a 50-sample window, offset-corrected
by the window's first residual; RMSE > R_prox marks contact at the window midpoint (tick - 25). The
contact type is the global slope (T - T_c)/(x - x_c) 75 ms after the crossing: < S_load proximal,
>= S_load distal. After a proximal contact the distal search compares with the MCP-locked reference
(:mod:`policies.reference_tables`) with threshold R_dist.

Golden-model rules (so the C port matches tick for tick): float32 arithmetic throughout (numpy float32
scalars, explicit operation order, sums accumulated sequentially), fixed-size ring buffers allocated
once, an integer tick counter modulo 2**32 (the firmware's ``uint32_t``: every duration is the modular
difference ``(tick - since) % 2**32``, a wrap 2**32 - 1 -> 0 is the next tick, any other difference than 1
from the previous sample is FAULT_TICK_GAP; a "have previous sample" flag, not a negative sentinel, says
whether there is a previous sample), inputs are raw ADC codes and encoder counts plus the calibration, outputs
are a duty, events with their tick, and the estimates.

The thumb IP runs the same machine on its own tables (:mod:`policies.reference_tables`, ``thumb_ip``), data
only, no branch: its one joint angle is q1 (``q1_free``), q2 reads the constant initial angle. Its contact is
always on the distal phalanx, which blocks the IP, so the slope after the crossing is the tendon's through
the object (the lever pad/IP arm ~3 makes even soft objects stiff at the tendon) and the contact is typed
DISTAL: q1 = q1_free(x_dc), q2 = initial. An object soft enough to type PROXIMAL: q1 = q1_free(x_pc) (the
angle at contact), and the distal search runs against the thumb's locked reference, the blocked-IP line
T = k_t X, from which a soft object's tension falls away at (k_t - slope) per metre, so DISTAL_CONTACT fires
within about a window (or the search ends at the target tension); q2 = q2_free(x_pc) + P(d) stays the
initial angle because the thumb's P is zero; loading, rigid/soft and the halts follow as for a finger.

Thresholds: R_prox 0.4 N, R_dist 1.0 N, S_load 2 N/mm are the paper's. Ours (documented in
:class:`Thresholds`): S_rigid, S_instab, the evaluation span, the disturbance thresholds and the faults.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from .reference_tables import FingerTables

F32 = np.float32
RING = 128  # ring-buffer length [samples]: covers the 50-sample RMSE and 80-sample slope windows
TICK_MOD = 1 << 32  # the firmware's tick counter is a uint32_t: ticks and their differences are taken mod 2**32


class State(enum.IntEnum):
    IDLE = 0
    FREE_FLEXION = 1
    CONTACT_CHECK = 2
    DISTAL_SEARCH = 3
    LOADING = 4
    HOLD = 5
    HALTED_SOFT = 6
    HALTED_UNSTABLE = 7
    PAUSED = 8
    FAULT = 9
    PRELOAD = 10
    RELEASE = 11


class Event(enum.IntEnum):
    STARTED = 1
    CONTACT_CROSSING = 2  # RMSE passed R_prox (tick of the crossing)
    PROXIMAL_CONTACT = 3  # tick = the contact sample (window midpoint)
    DISTAL_CONTACT = 4
    RIGID = 5
    SOFT = 6
    UNSTABLE = 7
    TARGET_REACHED = 8
    PRELOADED = 9
    FORCED_EXTENSION = 10  # tension rose while holding
    FORCED_FLEXION = 11  # tension fell while holding
    SUPPORT_LOST = 12  # tension fell to near zero: object released / support lost
    PAUSED = 13
    RESUMED = 14
    FAULT_ADC_RANGE = 15
    FAULT_ENCODER_JUMP = 16
    FAULT_TICK_GAP = 17
    RELEASED = 18
    # issue 12: the supervision of the motor-driving phases (Thresholds says how each is derived)
    FAULT_MOTOR_STALL = 19  # |duty| >= stall_duty and the encoder still for stall_ticks ticks
    FAULT_TENDON_SLACK = 20  # the excursion grew by slack_excursion without slack_tension (slack or snapped)
    FAULT_ADC_STUCK = 21  # the code identical while the encoder moved stuck_counts
    FAULT_SENSOR_DROPOUT = 22  # the ADC read returned the HAL's failure value (adc_fail_code)
    FAULT_TIMEOUT = 23  # a motor-driving phase ran past its timeout


# the states that drive the motor: the supervision rules (stall, slack, stuck ADC, timeouts) watch them
DRIVING = (State.FREE_FLEXION, State.CONTACT_CHECK, State.DISTAL_SEARCH, State.LOADING, State.PRELOAD, State.RELEASE)


class Command(enum.IntEnum):
    NONE = 0
    START = 1  # grasp: flex, detect, load
    PRELOAD = 2  # flex until the preload tension, then hold
    OPEN = 3  # pay the tendon out back to zero excursion
    STOP = 4  # motor off, back to IDLE


@dataclass(frozen=True)
class Thresholds:
    """Estimator thresholds and control constants (SI: N, m, N/m, ticks)."""

    window: int = 50  # RMSE window [samples] (paper)
    type_delay: int = 75  # contact-type decision delay [ticks] (paper: 75 ms)
    r_prox: float = 0.4  # N (paper)
    r_dist: float = 1.0  # N (paper)
    s_load: float = 2000.0  # N/m = 2 N/mm (paper)
    # ours: on FingerBench (the re-fitted finger, 8 randomised Table III runs per condition) the largest
    # 80-sample local slope is 4.44-4.62 N/mm on the rigid adaptive cylinder, 4.11-4.29 N/mm on the 12 %
    # infill one, and 4.22 N/mm for the thumb IP on its rigid cylinder (its pad loads more per N of
    # tension). One threshold for every channel must read the rigid thumb rigid, so S_rigid stays below
    # 4.22; a finger-only 4.37 would also read adaptive soft12 soft (per-channel thresholds: the hand issue)
    s_rigid: float = 4150.0  # N/m
    # ours: during loading the slope never falls below ~1.5 N/mm unless the object slips or the finger
    # buckles (tip ejection), when it collapses toward the free-flexion slope (~0.5 N/mm)
    s_instab: float = 800.0  # N/m
    slope_window: int = 80  # local-slope span [samples]: long enough that ADC noise stays below 2 %
    slope_min_dx: float = 40.0e-6  # m: below this span of excursion the local slope is not evaluated
    rigid_eval_tension: float = 20.0  # N above the distal contact by which a rigid slope must have shown
    target_tension: float = 40.0  # N: loading target (paper's Table III test loads to 40 N)
    halt_on_soft: bool = True  # the paper's algorithm; Table III's test loads soft objects to 40 N too
    # m: no contact search before the finger has left its stops and the break-away transient (which
    # peaks at ~0.45 N RMSE near 2.7 mm of excursion) has passed
    blank_excursion: float = 4.0e-3
    duty_close: float = 1.0  # motor duty while flexing and loading
    duty_preload: float = 0.3
    duty_open: float = -1.0
    hold_settle: int = 50  # ticks after entering HOLD before the baseline is taken
    dist_extension: float = 0.6  # N above the hold baseline: forced extension
    dist_flexion: float = 0.6  # N below the baseline: forced flexion
    support_lost_fraction: float = 0.25  # tension below this fraction of the baseline: support lost
    dist_persist: int = 10  # ticks a disturbance must persist
    adc_min_valid: int = 1  # codes 0 and >= adc_max_valid mean a broken wire / shorted wiper
    adc_max_valid: int = 2046
    max_counts_per_tick: int = 40  # ~9 mm/s above no-load speed: an encoder jump beyond this is a fault
    # ---- supervision of the motor-driving phases (issue 12; ours). Derived from MotorParams (no-load speed
    # v0 = 28.9 mm/s, stall tension 49 N, 10 ms time constant, 4.547 um of tendon per count) and the nominal
    # eq. (3) (0.0659 N per code); "measured": FingerBench closed loop, middle finger and thumb, free, distal-only
    # and adaptive, rigid and soft3, sensor noise on and off (8 + 6 runs, START -> ... -> OPEN -> PRELOAD).
    adc_fail_code: int = -1  # what the HAL's ADC read returns when it fails (psf_hal.h): FAULT_SENSOR_DROPOUT
    # stall (FREE_FLEXION .. LOADING, PRELOAD): the previous tick's |duty| >= stall_duty and no count for
    # stall_ticks ticks. The slowest legitimate motion under drive: loading at full duty near 40 N,
    # v0 (1 - 40/49) = 5.3 mm/s = 1.2 counts/tick, PRELOAD's 0.3 duty near 2.5 N, 7.2 mm/s = 1.6 counts/tick;
    # from rest the first count comes within 4 ticks (the 10 ms lag). Measured: at most 2 ticks without a count,
    # except a free finger's closure on its own RoM, where the motor does stall (the "drives forever")
    stall_duty: float = 0.1  # 3x the 3 % dead band
    # 40: ten times the 4-tick lag to the first count from rest and 20x the longest measured gap, so the fault
    # comes 40-41 ticks after the spool stops (issue 12: within 50)
    stall_ticks: int = 40
    # slack (flexing phases): the excursion grows by more than slack_excursion since the tension last read
    # >= slack_tension. A slack tendon reads 0 N (+-0.03 N of ADC noise); 0.3 N, 4.5 codes, keeps a tension that
    # merely dips (tests/test_coordinator.py's random streams scale it by 0.1 while flexing) from reading slack.
    # From rest the tendon takes < 0.25 mm before 1 N (free reference; measured 49-57 counts); a tendon gone
    # slack at full duty: the SEA's block relaxes (c_b / k_sea = 7.7 ms) below 0.3 N in 7.7 ln(T / 0.3 N)
    # ticks, then 0.7 mm at <= 28.9 mm/s is >= 24 ticks (~42 ticks from 2.5 N, ~51 from 10 N)
    slack_tension: float = 0.3  # N
    slack_excursion: float = 0.7e-3  # m: 2.8x the take-up from rest to 1 N
    # stuck ADC (flexing phases, tension >= slack_tension, excursion >= blank_excursion): the code identical while
    # the encoder moved more than stuck_counts. On the flattest part of the free reference past the blank
    # (0.14 N/mm) one code spans 0.47 mm = 103 counts (the break-away plateau before the blank, measured
    # noise-free in PRELOAD: 66 ticks, 104 counts): 2x, <= 41 ticks at full duty. In
    # LOADING a frozen code is a collapsed slope: the instability rule halts first (within slope_window samples,
    # motor off, HALTED_UNSTABLE); a slope that collapses to 0.3 N/mm (a slip) spans 48 counts per code
    stuck_counts: int = 210
    # phase timeouts [ticks the phase has driven the motor, pauses excluded]; CONTACT_CHECK ends at type_delay.
    # FREE_FLEXION, DISTAL_SEARCH: the free reference's travel to 30 mm (13.6 N; beyond it the joints reach
    # their limits and the motor stalls) at >= v0 (1 - 13.6/49) = 20.9 mm/s: <= 1.44 s (measured closure 1.3 s): x2
    timeout_flexion: int = 3000
    # LOADING: the spool's whole range (45 mm) at the speed under the 40 N target (5.3 mm/s): 8.5 s
    timeout_loading: int = 8500
    # PRELOAD: to 2.5 N along the free reference (4.05 mm) at 7.2 mm/s: 0.56 s (measured 0.56-0.63 s): x3.5
    timeout_preload: int = 2000
    # RELEASE: the spool's whole range (45 mm) paid out at v0: 1.56 s + the lag: x1.25
    timeout_release: int = 2000


@dataclass
class Estimates:
    """What the estimator reports (SI; angles absolute [rad]). NaN until known."""

    x_pc: np.float32 = F32(np.nan)
    t_pc: np.float32 = F32(np.nan)
    x_dc: np.float32 = F32(np.nan)
    t_dc: np.float32 = F32(np.nan)
    q1: np.float32 = F32(np.nan)
    q2: np.float32 = F32(np.nan)
    k_rel: np.float32 = F32(np.nan)  # global slope from distal contact [N/m]
    max_local_slope: np.float32 = F32(np.nan)
    grasp: int = 0  # 0 unknown, 1 adaptive (proximal then distal), 2 distal-only
    rigid: int = -1  # -1 unknown, 1 rigid, 0 soft
    hold_baseline: np.float32 = F32(np.nan)
    rmse: np.float32 = F32(0.0)
    local_slope: np.float32 = F32(np.nan)
    global_slope: np.float32 = F32(np.nan)


@dataclass
class TickOutput:
    duty: np.float32
    state: State
    events: List[Tuple[int, Event]] = field(default_factory=list)


# ---------------------------------------------------------------------- configuration checks
# The firmware's init-time rules (psf_fw.h psf_cfg_t; psf_tables_check, psf_thresholds_check, psf_finger_check),
# on the float32 values the firmware holds: a config the C core refuses raises ValueError here, naming the field.
ADC_MAX_CODE = 2047  # ADS1015 single-ended codes 0..2047 (hand_urdf SensorParams.adc_max_code, PSF_ADC_MAX_CODE)
RING_R = 64  # the firmware's residual ring (PSF_RING_R): the longest RMSE window it holds
STALL_TICKS_MAX = 255  # the firmware's stall counter is a byte (PSF_STALL_TICKS_MAX)
STUCK_COUNTS_MAX = 32766  # its stuck-code sum an int16 that saturates at 32767 (PSF_STUCK_COUNTS_MAX)
DIST_PERSIST_MAX = (1 << 30) - 1  # the firmware's disturbance counter saturates at 2**30 (PSF_DIST_PERSIST_MAX)
TABLE_NAMES = ("t_free", "q1_free", "q2_free", "t_locked", "x_locked")
# thresholds that must be finite and > 0 [N, N/m, m]
POSITIVE_THRESHOLDS = ("r_prox", "r_dist", "s_load", "s_rigid", "s_instab", "slope_min_dx", "rigid_eval_tension",
                       "target_tension", "dist_extension", "dist_flexion")


def _f32(name: str, value) -> float:
    """value as the float32 the firmware stores (a non-number is an error naming the field)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    with np.errstate(over="ignore"):
        return float(F32(value))


def _int(name: str, value, lo: int, hi: int) -> None:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not lo <= int(value) <= hi:
        raise ValueError(f"{name} must be in [{lo}, {hi}], got {value}")


def _finite_positive(name: str, value) -> None:
    v = _f32(name, value)
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0 (as float32), got {value!r}")


def check_tables(tables: FingerTables) -> None:
    """psf_tables_check: every table has >= 1 entry, a finite x0 and a finite dx > 0, finite entries that
    never decrease (tension, excursion and the joint angles rise along the profile); the PIP inverse, its
    length range (>= 0), k_t (> 0) and the initial angle finite."""
    for name in TABLE_NAMES:
        t = getattr(tables, name)
        v = np.asarray(t.values, dtype=np.float32)
        if v.ndim != 1 or v.size < 1:
            raise ValueError(f"{name} must hold at least one entry, got shape {v.shape}")
        if not np.isfinite(_f32(f"{name}.x0", t.x0)):
            raise ValueError(f"{name}.x0 must be finite, got {t.x0!r}")
        _finite_positive(f"{name}.dx", t.dx)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} has a non-finite entry at {int(np.argmin(np.isfinite(v)))}")
        if np.any(v[1:] < v[:-1]):
            raise ValueError(f"{name} decreases at entry {int(np.argmax(v[1:] < v[:-1])) + 1}")
    if not all(np.isfinite(_f32("pip_inverse", c)) for c in tables.pip_inverse):
        raise ValueError("pip_inverse must have finite coefficients")
    l_max = _f32("pip_inverse_l_max", tables.pip_inverse_l_max)
    if not (np.isfinite(l_max) and l_max >= 0.0):
        raise ValueError(f"pip_inverse_l_max must be finite and >= 0, got {tables.pip_inverse_l_max!r}")
    _finite_positive("k_t", tables.k_t)
    if not np.isfinite(_f32("initial_angle", tables.initial_angle)):
        raise ValueError(f"initial_angle must be finite, got {tables.initial_angle!r}")


def check_thresholds(th: Thresholds) -> None:
    """psf_thresholds_check: the windows fit the firmware's rings, delays >= 0, dist_persist in
    [1, DIST_PERSIST_MAX], the detection thresholds finite and > 0 (blank_excursion >= 0), S_instab < S_rigid,
    support_lost_fraction in (0, 1), 0 < duty_preload <= duty_close <= 1 and -1 <= duty_open < 0, the ADC
    limits inside the ADC's codes with min < max, max_counts_per_tick >= 1; the supervision (adc_fail_code outside
    the valid codes, 0 < stall_duty <= 1, slack_tension and slack_excursion finite and > 0, stall_ticks in
    [1, STALL_TICKS_MAX], stuck_counts in [1, STUCK_COUNTS_MAX], the four timeouts in [1, DIST_PERSIST_MAX])."""
    _int("window", th.window, 2, RING_R)
    _int("slope_window", th.slope_window, 1, RING - 1)
    _int("type_delay", th.type_delay, 0, 2**31 - 1)
    _int("hold_settle", th.hold_settle, 0, 2**31 - 1)
    _int("dist_persist", th.dist_persist, 1, DIST_PERSIST_MAX)
    for name in POSITIVE_THRESHOLDS:
        _finite_positive(name, getattr(th, name))
    blank = _f32("blank_excursion", th.blank_excursion)
    if not (np.isfinite(blank) and blank >= 0.0):
        raise ValueError(f"blank_excursion must be finite and >= 0, got {th.blank_excursion!r}")
    if not isinstance(th.halt_on_soft, (bool, np.bool_)):
        raise ValueError(f"halt_on_soft must be True or False, got {th.halt_on_soft!r}")
    if not _f32("s_instab", th.s_instab) < _f32("s_rigid", th.s_rigid):
        raise ValueError(f"s_instab ({th.s_instab}) must be below s_rigid ({th.s_rigid}): a slope would be both")
    frac = _f32("support_lost_fraction", th.support_lost_fraction)
    if not 0.0 < frac < 1.0:
        raise ValueError(f"support_lost_fraction must be in (0, 1), got {th.support_lost_fraction!r}")
    close, pre, opn = (_f32(n, getattr(th, n)) for n in ("duty_close", "duty_preload", "duty_open"))
    if not 0.0 < pre <= close <= 1.0:
        raise ValueError(f"duty_preload and duty_close must satisfy 0 < duty_preload <= duty_close <= 1, got "
                         f"{th.duty_preload!r}, {th.duty_close!r}")
    if not -1.0 <= opn < 0.0:
        raise ValueError(f"duty_open must be in [-1, 0), got {th.duty_open!r}")
    _int("adc_min_valid", th.adc_min_valid, 0, ADC_MAX_CODE)
    _int("adc_max_valid", th.adc_max_valid, 0, ADC_MAX_CODE)
    if th.adc_min_valid >= th.adc_max_valid:
        raise ValueError(f"adc_min_valid ({th.adc_min_valid}) must be below adc_max_valid ({th.adc_max_valid})")
    _int("max_counts_per_tick", th.max_counts_per_tick, 1, 2**31 - 1)
    # the driving phases' supervision (PSF_CFG_SUPERVISION): a failed read must not be a valid code; the
    # firmware's counters saturate at 2**30, above every accepted limit
    _int("adc_fail_code", th.adc_fail_code, -2**31, 2**31 - 1)
    if th.adc_min_valid <= th.adc_fail_code <= th.adc_max_valid:
        raise ValueError(f"adc_fail_code ({th.adc_fail_code}) must lie outside the valid codes "
                         f"[{th.adc_min_valid}, {th.adc_max_valid}]: a good reading would read as a dropout")
    if not 0.0 < _f32("stall_duty", th.stall_duty) <= 1.0:
        raise ValueError(f"stall_duty must be in (0, 1], got {th.stall_duty!r}")
    _finite_positive("slack_tension", th.slack_tension)
    _finite_positive("slack_excursion", th.slack_excursion)
    # the firmware keeps the stall counter in a byte and the stuck sum in an int16 (RAM: 8 KB for the hand)
    _int("stall_ticks", th.stall_ticks, 1, STALL_TICKS_MAX)
    _int("stuck_counts", th.stuck_counts, 1, STUCK_COUNTS_MAX)
    for name in ("timeout_flexion", "timeout_loading", "timeout_preload", "timeout_release"):
        _int(name, getattr(th, name), 1, DIST_PERSIST_MAX)


def check_calibration(calibration_slope: float, calibration_intercept: float, metres_per_count: float) -> None:
    """psf_finger_check's calibration rules: eq. (3)'s slope finite and > 0 (tension rises with the code),
    its intercept finite, metres per encoder count finite and > 0."""
    _finite_positive("calibration_slope", calibration_slope)
    if not np.isfinite(_f32("calibration_intercept", calibration_intercept)):
        raise ValueError(f"calibration_intercept must be finite, got {calibration_intercept!r}")
    _finite_positive("metres_per_count", metres_per_count)


class FingerStateMachine:
    """One PSF channel. ``step(code, counts, tick, command, pause)`` once per 1 ms tick."""

    def __init__(self, tables: FingerTables, calibration_slope: float, calibration_intercept: float,
                 metres_per_count: float, thresholds: Thresholds = Thresholds(), dtype=np.float32) -> None:
        # float32 is the golden model (the firmware's arithmetic); float64 exists to measure what the
        # single precision changes (tests compare the two on the golden traces)
        check_tables(tables)  # the firmware's init-time rules: what psf_finger_init refuses raises here
        check_thresholds(thresholds)
        check_calibration(calibration_slope, calibration_intercept, metres_per_count)
        self.F = np.dtype(dtype).type
        self.tab = tables.astype(self.F) if self.F is not np.float32 else tables
        self.th = thresholds
        self.cal_a = self.F(calibration_slope)
        self.cal_b = self.F(calibration_intercept)
        self.mpc = self.F(metres_per_count)
        th = thresholds
        self._r_prox2 = self.F(th.r_prox) * self.F(th.r_prox)
        self._r_dist2 = self.F(th.r_dist) * self.F(th.r_dist)
        self._inv_window = self.F(1.0) / self.F(th.window)
        # ring buffers, allocated once
        self.buf_t = np.zeros(RING, dtype=self.F)
        self.buf_x = np.zeros(RING, dtype=self.F)
        self.buf_r = np.zeros(RING, dtype=self.F)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        self.state = State.IDLE
        self.resume_state = State.IDLE
        self.est = self._fresh_estimates()
        self.n = 0  # samples written to the ring since the phase began
        self.head = -1
        self.have_last = False  # a previous sample exists: last_tick/last_counts are the continuity reference
        self.last_tick = 0
        self.last_counts = 0
        self.phase_tick = 0  # tick the current phase began
        self.crossing_tick = 0
        self.contact_tick = 0
        self.x_lock0 = self.F(0.0)
        self.preload_target = self.F(2.5)
        # supervision of the driving phases (_supervise)
        self.last_code = 0  # the previous sample's code (valid with have_last)
        self.last_duty = self.F(0.0)  # the duty the motor got on the previous tick
        self.still = 0  # consecutive driven ticks without a count
        self.same_moved = 0  # counts moved while the code stayed identical (flexing, taut)
        self.x_taut = self.F(0.0)  # excursion at the last sample with tension >= slack_tension
        # (the ticks a driving phase has run are n: the ring's pushes, one per tick it runs, in FREE_FLEXION,
        # DISTAL_SEARCH and LOADING; _supervise counts PRELOAD's and RELEASE's; a pause stops both)
        self.dist_count = 0
        self.dist_sign = 0
        self.rigid_seen = False
        self.t = self.F(0.0)
        self.x = self.F(0.0)
        self.buf_t[:] = 0
        self.buf_x[:] = 0
        self.buf_r[:] = 0

    def _fresh_estimates(self) -> "Estimates":
        est = Estimates()
        for name in ("x_pc", "t_pc", "x_dc", "t_dc", "q1", "q2", "k_rel", "max_local_slope", "hold_baseline",
                     "rmse", "local_slope", "global_slope"):
            setattr(est, name, self.F(getattr(est, name)))
        return est

    def _push(self, t: np.float32, x: np.float32, r: np.float32) -> None:
        self.head = (self.head + 1) % RING
        self.buf_t[self.head] = t
        self.buf_x[self.head] = x
        self.buf_r[self.head] = r
        self.n += 1

    def _ago(self, k: int) -> int:
        """Ring index of the sample k ticks before the newest."""
        return (self.head - k) % RING

    def _rmse2(self) -> np.float32:
        """Mean square of the window's residuals after removing the window's first residual."""
        w = self.th.window
        first = self.buf_r[self._ago(w - 1)]
        acc = self.F(0.0)
        for k in range(w - 1, -1, -1):  # oldest to newest, sequential float32 sum
            d = self.buf_r[self._ago(k)] - first
            acc = acc + d * d
        return acc * self._inv_window

    def _local_slope(self) -> Optional[np.float32]:
        w = self.th.slope_window
        if self.n <= w:
            return None
        i0 = self._ago(w)
        dx = self.x - self.buf_x[i0]
        if dx < self.F(self.th.slope_min_dx):
            return None
        return (self.t - self.buf_t[i0]) / dx

    # ------------------------------------------------------------------ tick
    def step(self, code: int, counts: int, tick: int, command: Command = Command.NONE,
             pause: bool = False) -> TickOutput:
        ev: List[Tuple[int, Event]] = []
        th = self.th
        tick = int(tick) % TICK_MOD  # the firmware's uint32_t
        # ---- input validation (any state): faults switch the motor off
        fault = None
        # this sample against the previous one, for the supervision of the driving phases (_supervise)
        dcount = counts - self.last_counts if self.have_last else 0
        same_code = self.have_last and code == self.last_code
        self.last_code = code
        if code == th.adc_fail_code:  # the HAL's failed read (sensor dropout): not a code at all
            fault = Event.FAULT_SENSOR_DROPOUT
        elif code < th.adc_min_valid or code > th.adc_max_valid:
            fault = Event.FAULT_ADC_RANGE
        elif self.have_last and (tick - self.last_tick) % TICK_MOD != 1:  # 2**32 - 1 -> 0 is no gap
            fault = Event.FAULT_TICK_GAP
        elif self.have_last and abs(counts - self.last_counts) > th.max_counts_per_tick:
            fault = Event.FAULT_ENCODER_JUMP
        self.have_last = True
        self.last_tick = tick
        self.last_counts = counts
        if fault is not None and self.state != State.FAULT:
            self.state = State.FAULT
            ev.append((tick, fault))
        if self.state == State.FAULT:
            self.last_duty = self.F(0.0)
            if command == Command.STOP:
                self._stop(tick, counts)
            return TickOutput(self.F(0.0), self.state, ev)

        t = self.cal_a * self.F(code) + self.cal_b
        x = self.F(counts) * self.mpc
        self.t, self.x = t, x

        # ---- commands and pause
        if command == Command.STOP:
            self._stop(tick, counts)
            return TickOutput(self.F(0.0), self.state, ev)
        if command == Command.OPEN:
            if self.state != State.RELEASE:
                self.n = 0  # RELEASE's timeout counts from here
            self.state = State.RELEASE
        elif command == Command.START and self.state in (State.IDLE, State.HOLD, State.HALTED_SOFT,
                                                          State.HALTED_UNSTABLE):
            self.est = self._fresh_estimates()
            self.rigid_seen = False
            self._enter(State.FREE_FLEXION, tick)
            ev.append((tick, Event.STARTED))
        elif command == Command.PRELOAD and self.state == State.IDLE:
            self._enter(State.PRELOAD, tick)
        if pause and self.state not in (State.PAUSED, State.IDLE, State.RELEASE):
            self.resume_state = self.state
            self.state = State.PAUSED
            ev.append((tick, Event.PAUSED))
        elif not pause and self.state == State.PAUSED:
            self.state = self.resume_state
            ev.append((tick, Event.RESUMED))

        fault = self._supervise(t, x, dcount, same_code)
        if fault is not None:  # the driving phase's rules (issue 12): motor off at once
            self.state = State.FAULT
            self.last_duty = self.F(0.0)
            ev.append((tick, fault))
            return TickOutput(self.F(0.0), self.state, ev)

        s = self.state
        duty = self.F(0.0)
        if s == State.FREE_FLEXION:
            duty = self._free_flexion(t, x, tick, ev)
        elif s == State.CONTACT_CHECK:
            duty = self._contact_check(t, x, tick, ev)
        elif s == State.DISTAL_SEARCH:
            duty = self._distal_search(t, x, tick, ev)
        elif s == State.LOADING:
            duty = self._loading(t, x, tick, ev)
        elif s in (State.HOLD, State.HALTED_SOFT):
            self._watch_disturbance(t, tick, ev)
        elif s == State.PRELOAD:
            if t >= self.preload_target:
                self._enter(State.HOLD, tick)
                ev.append((tick, Event.PRELOADED))
            else:
                duty = self.F(th.duty_preload)
        elif s == State.RELEASE:
            if x <= self.F(0.0):
                self._enter(State.IDLE, tick)
                ev.append((tick, Event.RELEASED))
            else:
                duty = self.F(th.duty_open)
        # PAUSED, IDLE, HALTED_UNSTABLE: motor off (the gearbox holds the spool)
        self.last_duty = duty
        return TickOutput(duty, self.state, ev)

    def _supervise(self, t: np.float32, x: np.float32, dcount: int, same_code: bool) -> Optional[Event]:
        """The fault rules of the motor-driving phases (Thresholds: stall, slack, stuck ADC, timeouts), in
        this order, on the state after the commands and the pause; None while none fires. ``dcount``: counts
        since the previous sample; ``same_code``: its code was this one."""
        th = self.th
        s = self.state
        if s not in DRIVING:
            self.still = 0
            self.same_moved = 0
            return None
        flexing = s != State.RELEASE
        # the motor got a duty on the previous tick and the spool did not turn. RELEASE has no stall rule: the
        # grasp layer's release_timeout owns a spool that will not pay out (the coordinator's jammed-spool rule)
        if flexing and abs(self.last_duty) >= self.F(th.stall_duty) and dcount == 0:
            self.still += 1
        else:
            self.still = 0
        if self.still >= th.stall_ticks:
            return Event.FAULT_MOTOR_STALL
        if flexing:
            taut = t >= self.F(th.slack_tension)
            if taut:
                self.x_taut = x
            elif x - self.x_taut > self.F(th.slack_excursion):
                return Event.FAULT_TENDON_SLACK
            # past the blank excursion only, as the contact search: before it the finger leaves its stops at
            # the break-away tension, a plateau (tests/test_firmware_build.py drives a constant code to 2.2 mm)
            if same_code and taut and self.last_duty >= self.F(th.stall_duty) and x >= self.F(th.blank_excursion):
                self.same_moved += abs(dcount)
            else:
                self.same_moved = 0
            if self.same_moved > th.stuck_counts:
                return Event.FAULT_ADC_STUCK
        limit = {State.FREE_FLEXION: th.timeout_flexion, State.DISTAL_SEARCH: th.timeout_flexion,
                 State.LOADING: th.timeout_loading, State.PRELOAD: th.timeout_preload,
                 State.RELEASE: th.timeout_release}.get(s)
        if limit is not None and self.n >= limit:  # n: ticks the phase ran before this one
            return Event.FAULT_TIMEOUT
        if s in (State.PRELOAD, State.RELEASE):
            self.n += 1  # no ring pushes in these phases: their ticks are counted here
        return None

    def _stop(self, tick: int, counts: int) -> None:
        """STOP: back to IDLE with fresh buffers, keeping this tick as the input-continuity reference."""
        self.reset()
        self.have_last = True
        self.last_tick, self.last_counts = tick, counts

    def set_preload(self, tension: float) -> None:
        """Target tension [N] of the PRELOAD command (e.g. 2.5 N before a blind sweep)."""
        self.preload_target = self.F(tension)

    def _enter(self, state: State, tick: int) -> None:
        self.state = state
        self.phase_tick = tick
        if state == State.PRELOAD:
            self.n = 0  # its timeout's tick count (_supervise)
        if state in (State.FREE_FLEXION, State.PRELOAD):
            self.x_taut = self.x  # a flexing run starts: the slack rule measures from here
        if state in (State.FREE_FLEXION, State.DISTAL_SEARCH, State.LOADING):
            self.n = 0
        if state in (State.HOLD, State.HALTED_SOFT):
            # both states watch for disturbances: each starts with a fresh baseline and counter
            self.dist_count = 0
            self.dist_sign = 0
            self.est.hold_baseline = self.F(np.nan)

    # ------------------------------------------------------------------ phases
    def _free_flexion(self, t, x, tick, ev) -> np.float32:
        th = self.th
        r = t - self.tab.t_free(x)
        self._push(t, x, r)
        if x >= self.F(th.blank_excursion) and self.n >= th.window:
            m2 = self._rmse2()
            self.est.rmse = self.F(np.sqrt(m2))
            if m2 > self._r_prox2:
                self.crossing_tick = tick
                mid = self._ago(th.window // 2)
                self.est.x_pc = self.buf_x[mid]
                self.est.t_pc = self.buf_t[mid]
                self.contact_tick = (tick - th.window // 2) % TICK_MOD
                ev.append((tick, Event.CONTACT_CROSSING))
                self._enter(State.CONTACT_CHECK, tick)
        return self.F(th.duty_close)

    def _contact_check(self, t, x, tick, ev) -> np.float32:
        th = self.th
        if (tick - self.crossing_tick) % TICK_MOD < th.type_delay:
            return self.F(th.duty_close)
        dx = x - self.est.x_pc
        slope = (t - self.est.t_pc) / dx if dx > self.F(0.0) else self.F(np.inf)
        self.est.global_slope = slope
        if slope < self.F(th.s_load):
            ev.append((self.contact_tick, Event.PROXIMAL_CONTACT))
            # (thumb IP: a very soft object; q1 = the IP angle at contact, the locked table is the blocked IP)
            self.est.grasp = 1
            self.est.q1 = self.tab.q1_free(self.est.x_pc)
            self.x_lock0 = self.tab.x_locked(self.est.t_pc)
            self._enter(State.DISTAL_SEARCH, tick)
        else:
            ev.append((self.contact_tick, Event.DISTAL_CONTACT))
            self.est.grasp = 2
            # distal-only: the contact sample is the distal contact; angles from the free reference
            self.est.x_dc, self.est.t_dc = self.est.x_pc, self.est.t_pc
            self.est.x_pc, self.est.t_pc = self.F(np.nan), self.F(np.nan)
            self.est.q1 = self.tab.q1_free(self.est.x_dc)
            self.est.q2 = self.tab.q2_free(self.est.x_dc)
            self._start_loading(tick)
        return self.F(th.duty_close)

    def _distal_search(self, t, x, tick, ev) -> np.float32:
        th = self.th
        r = t - self.tab.t_locked(self.x_lock0 + (x - self.est.x_pc))
        self._push(t, x, r)
        if self.n >= th.window:
            m2 = self._rmse2()
            self.est.rmse = self.F(np.sqrt(m2))
            if m2 > self._r_dist2:
                mid = self._ago(th.window // 2)
                self.est.x_dc = self.buf_x[mid]
                self.est.t_dc = self.buf_t[mid]
                ev.append(((tick - th.window // 2) % TICK_MOD, Event.DISTAL_CONTACT))
                # eq. (10): excursion that went into PIP motion; eq. (11): the PIP angle
                d_pip = (self.est.x_dc - self.est.x_pc) - (self.est.t_dc - self.est.t_pc) / self.tab.k_t
                self.est.q2 = self.tab.q2_free(self.est.x_pc) + self._pip_inverse(d_pip)
                self._start_loading(tick)
                return self.F(th.duty_close)
        if t >= self.F(th.target_tension):
            # a soft object can bend the profile too gently for R_dist: never squeeze past the target
            ev.append((tick, Event.TARGET_REACHED))
            self._enter(State.HOLD, tick)
            return self.F(0.0)
        return self.F(th.duty_close)

    def _pip_inverse(self, length: np.float32) -> np.float32:
        u = min(max(length, self.F(0.0)), self.tab.pip_inverse_l_max) * self.F(1000.0)
        acc = self.F(0.0)
        for c in reversed(self.tab.pip_inverse):  # Horner, highest order first
            acc = acc * u + c
        return acc

    def _start_loading(self, tick: int) -> None:
        self._enter(State.LOADING, tick)
        self.est.max_local_slope = self.F(-np.inf)

    def _loading(self, t, x, tick, ev) -> np.float32:
        th = self.th
        self._push(t, x, self.F(0.0))
        dx = x - self.est.x_dc
        if dx > self.F(0.0):
            self.est.global_slope = (t - self.est.t_dc) / dx
            self.est.k_rel = self.est.global_slope
        slope = self._local_slope()
        if slope is not None:
            self.est.local_slope = slope
            if slope > self.est.max_local_slope:
                self.est.max_local_slope = slope
            if slope > self.F(th.s_rigid) and not self.rigid_seen:
                self.rigid_seen = True
                self.est.rigid = 1
                ev.append((tick, Event.RIGID))
            if slope < self.F(th.s_instab):
                ev.append((tick, Event.UNSTABLE))
                self._enter(State.HALTED_UNSTABLE, tick)
                return self.F(0.0)
        if not self.rigid_seen and self.est.rigid != 0 and t - self.est.t_dc >= self.F(th.rigid_eval_tension):
            self.est.rigid = 0
            ev.append((tick, Event.SOFT))
            if th.halt_on_soft:
                self._enter(State.HALTED_SOFT, tick)
                return self.F(0.0)
        if t >= self.F(th.target_tension):
            ev.append((tick, Event.TARGET_REACHED))
            self._enter(State.HOLD, tick)
            return self.F(0.0)
        return self.F(th.duty_close)

    def _watch_disturbance(self, t, tick, ev) -> None:
        th = self.th
        if (tick - self.phase_tick) % TICK_MOD < th.hold_settle:
            return
        if np.isnan(self.est.hold_baseline):
            self.est.hold_baseline = t
            return
        base = self.est.hold_baseline
        sign = 0
        if t < base * self.F(th.support_lost_fraction):
            sign = -2
        elif t > base + self.F(th.dist_extension):
            sign = 1
        elif t < base - self.F(th.dist_flexion):
            sign = -1
        if sign != 0 and sign == self.dist_sign:
            self.dist_count += 1
        else:
            self.dist_count = 1 if sign != 0 else 0
            self.dist_sign = sign
        if sign != 0 and self.dist_count == th.dist_persist:
            kind = {1: Event.FORCED_EXTENSION, -1: Event.FORCED_FLEXION, -2: Event.SUPPORT_LOST}[sign]
            ev.append(((tick - th.dist_persist + 1) % TICK_MOD, kind))
