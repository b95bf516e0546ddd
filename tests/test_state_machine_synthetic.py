"""The per-finger grasp-state machine (``policies.state_machine``) on synthetic sensor streams.

The streams are what the device would read from a finger that behaves exactly like the model: a tension
profile T(x) [N] sampled at an excursion advancing 0.025 mm per 1 ms tick (25 mm/s, the loaded motor
speed), turned into raw inputs with the nominal calibration of eq. (3):
``code = round((T - intercept) / slope)`` and ``counts = floor(x / metres_per_count)``. No pybullet,
except in the float32/float64 comparison on recorded FingerBench episodes.

Paper behaviour (Section III-C): 50-sample sliding-window RMSE against the reference, offset-corrected by
the window's first residual; contact at the window midpoint (tick - 25) when RMSE > R_prox; 75 ms after
the crossing the global slope decides proximal (< S_load) or distal; after a proximal contact the distal
search runs against the MCP-locked reference with R_dist; angles from eqs. (10)-(11).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from scipy.optimize import brentq

from envs.actuator import SeaCalibration
from hand_urdf.params import DEFAULT_HAND
from hand_urdf.tendon import l_pip
from policies.finger_model import CACHE_ENV
from policies.pip_inverse import PipInverse
from policies.reference_tables import FingerTables, build_tables
from policies.state_machine import RING, STALL_TICKS_MAX, Command, Event, FingerStateMachine, State, Thresholds

CAL = SeaCalibration.nominal(DEFAULT_HAND.sea, DEFAULT_HAND.sensor)
MPC = DEFAULT_HAND.motor.excursion_per_count
FINGER = DEFAULT_HAND.finger("middle")
Q_INIT = FINGER.initial_angle
DX = 0.025e-3  # m of excursion per tick (25 mm/s)
HALF = Thresholds().window // 2  # 25: the contact sample is the window midpoint
DEG = math.pi / 180.0
TERMINAL = (State.HOLD, State.HALTED_SOFT, State.HALTED_UNSTABLE, State.FAULT)


@pytest.fixture(scope="session", autouse=True)
def profile_cache(tmp_path_factory):
    """Reference profiles of this module go to a temporary cache, never ~/.cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv(CACHE_ENV, str(tmp_path_factory.mktemp("sm_profile_cache")))
    yield
    mp.undo()


@functools.lru_cache(maxsize=None)
def tables() -> FingerTables:
    return build_tables()


# ----------------------------------------------------------------------------- float64 references
def _grid(table) -> Tuple[np.ndarray, np.ndarray]:
    v = table.values.astype(float)
    return float(table.x0) + float(table.dx) * np.arange(v.size), v


def t_ref(x: float) -> float:
    return float(np.interp(x, *_grid(tables().t_free)))


def q1_ref(x: float) -> float:
    return float(np.interp(x, *_grid(tables().q1_free)))


def q2_ref(x: float) -> float:
    return float(np.interp(x, *_grid(tables().q2_free)))


def t_lock(big_x: float) -> float:
    return float(np.interp(big_x, *_grid(tables().t_locked)))


def x_lock(t: float) -> float:
    return float(np.interp(t, *_grid(tables().x_locked)))


def k_t() -> float:
    return float(tables().k_t)


def code_of(t: float) -> int:
    return int(round((t - CAL.intercept) / CAL.slope))


def counts_of(x: float) -> int:
    return math.floor(x / MPC)


def tension_of_code(code: int) -> float:
    return CAL.slope * code + CAL.intercept


def pip_angle_for_length(d_pip: float) -> float:
    """Absolute PIP angle q with l_pip(q) - l_pip(q_init) = d_pip (independent of the polynomial)."""
    if d_pip <= 0.0:
        return Q_INIT
    return brentq(lambda q: float(l_pip(q, FINGER) - l_pip(Q_INIT, FINGER)) - d_pip, Q_INIT, FINGER.pip_rom,
                  xtol=1e-12)


# ----------------------------------------------------------------------------- streams
@dataclasses.dataclass
class Stream:
    codes: List[int]
    counts: List[int]
    x: List[float]  # true excursion [m]
    t: List[float]  # true tension [N]

    def x_meas(self, tick: int) -> float:
        return self.counts[tick] * MPC


def make_stream(tension: Callable[[float], float], n: int, noise_lsb: float = 0.0, seed: int = 0) -> Stream:
    rng = np.random.default_rng(seed)
    xs = [k * DX for k in range(n)]
    ts = [tension(x) for x in xs]
    if noise_lsb > 0.0:
        noise = rng.standard_normal(n) * noise_lsb
        codes = [int(round((t - CAL.intercept) / CAL.slope + e)) for t, e in zip(ts, noise)]
    else:
        codes = [code_of(t) for t in ts]
    return Stream(codes, [counts_of(x) for x in xs], xs, ts)


@dataclasses.dataclass
class Run:
    sm: FingerStateMachine
    events: List[Tuple[int, Event]]
    states: List[State]
    duties: List[float]

    def ticks(self, event: Event) -> List[int]:
        return [t for t, e in self.events if e == event]

    def kinds(self) -> List[Event]:
        return [e for _, e in self.events]


def machine(thresholds: Thresholds = Thresholds(), dtype=np.float32) -> FingerStateMachine:
    return FingerStateMachine(tables(), CAL.slope, CAL.intercept, MPC, thresholds, dtype=dtype)


def drive(stream: Stream, thresholds: Thresholds = Thresholds(), dtype=np.float32, stop_at_terminal: bool = True,
          command: Command = Command.START) -> Run:
    sm = machine(thresholds, dtype)
    run = Run(sm, [], [], [])
    for k in range(len(stream.codes)):
        out = sm.step(stream.codes[k], stream.counts[k], k, command if k == 0 else Command.NONE)
        run.events += out.events
        run.states.append(out.state)
        run.duties.append(float(out.duty))
        if stop_at_terminal and out.state in TERMINAL:
            break
    return run


def free_tension(x: float) -> float:
    return t_ref(x)


def distal_tension(x_c: float, slope: Optional[float] = None) -> Callable[[float], float]:
    """Free flexion up to x_c, then a distal contact: T rises at ``slope`` (rigid: k_t, the SEA alone)."""
    s = k_t() if slope is None else slope
    t_c = t_ref(x_c)
    return lambda x: t_ref(x) if x < x_c else t_c + s * (x - x_c)


def adaptive_tension(x_pc: float, x_dc: float) -> Callable[[float], float]:
    """Free flexion to x_pc, MCP-locked (PIP + SEA) to x_dc, then rigid loading at k_t."""
    x0 = x_lock(t_ref(x_pc))
    t_dc = t_lock(x0 + x_dc - x_pc)

    def f(x: float) -> float:
        if x < x_pc:
            return t_ref(x)
        if x < x_dc:
            return t_lock(x0 + x - x_pc)
        return t_dc + k_t() * (x - x_dc)
    return f


def tick_of(x: float) -> int:
    return int(round(x / DX))


FREE_TICKS = int(round(26.0e-3 / DX))  # the whole free reference (the finger closes at ~28 mm)
DISTAL_X = (6.0e-3, 9.0e-3, 12.0e-3)
# proximal contacts before the PIP breaks away from its stop (~10.5 mm, 13.9 N) on the late-PIP finger,
# late enough that the SEA-only stretch up to the break-away does not lift the global slope past S_load
ADAPTIVE_X = ((8.0e-3, 12.0e-3), (9.0e-3, 13.0e-3), (9.5e-3, 14.0e-3))


@functools.lru_cache(maxsize=None)
def distal_run(x_c: float, dtype=np.float32) -> Tuple[Stream, Run]:
    s = make_stream(distal_tension(x_c), 3000)
    return s, drive(s, dtype=dtype)


@functools.lru_cache(maxsize=None)
def adaptive_run(x_pc: float, x_dc: float, dtype=np.float32) -> Tuple[Stream, Run]:
    s = make_stream(adaptive_tension(x_pc, x_dc), 4000)
    return s, drive(s, dtype=dtype)


# ----------------------------------------------------------------------------- free flexion
@pytest.mark.parametrize("noise_lsb", [0.0, 0.5], ids=["exact", "noise_0.5LSB"])
def test_free_flexion_following_the_reference_never_reports_contact(noise_lsb):
    s = make_stream(free_tension, FREE_TICKS + 1, noise_lsb=noise_lsb, seed=7)
    assert s.x[-1] >= 26.0e-3 - 1e-12
    run = drive(s, stop_at_terminal=False)
    assert run.kinds() == [Event.STARTED]
    assert all(st_ == State.FREE_FLEXION for st_ in run.states)
    assert all(d == 1.0 for d in run.duties)
    # the RMSE seen is the ADC quantisation (+ noise) only: far below R_prox
    assert float(run.sm.est.rmse) < 0.5 * Thresholds().r_prox


# ----------------------------------------------------------------------------- distal contact
@pytest.mark.parametrize("x_c", DISTAL_X, ids=lambda v: f"{v * 1e3:.0f}mm")
def test_rigid_distal_contact_is_detected_at_the_window_midpoint(x_c):
    s, run = distal_run(x_c)
    kinds = run.kinds()
    assert kinds[:3] == [Event.STARTED, Event.CONTACT_CROSSING, Event.DISTAL_CONTACT]
    assert Event.PROXIMAL_CONTACT not in kinds
    (crossing,), (contact,) = run.ticks(Event.CONTACT_CROSSING), run.ticks(Event.DISTAL_CONTACT)
    assert contact == crossing - HALF
    assert abs(contact - tick_of(x_c)) <= HALF
    est = run.sm.est
    assert est.grasp == 2
    assert math.isnan(est.x_pc) and math.isnan(est.t_pc)
    # the contact sample is the stream's sample at the reported tick
    assert float(est.x_dc) == pytest.approx(s.x_meas(contact), rel=1e-6)
    assert float(est.t_dc) == pytest.approx(tension_of_code(s.codes[contact]), abs=1e-5)


@pytest.mark.parametrize("x_c", DISTAL_X, ids=lambda v: f"{v * 1e3:.0f}mm")
def test_distal_only_angles_are_the_free_reference_at_the_contact_sample(x_c):
    s, run = distal_run(x_c)
    est = run.sm.est
    (contact,) = run.ticks(Event.DISTAL_CONTACT)
    assert math.degrees(float(est.q1)) == pytest.approx(math.degrees(q1_ref(float(est.x_dc))), abs=0.05)
    assert math.degrees(float(est.q2)) == pytest.approx(math.degrees(q2_ref(float(est.x_dc))), abs=0.05)
    # and within the angles the +-25-tick contact assignment can give around the true contact (+0.5 deg)
    k = tick_of(x_c)
    for est_q, ref in ((est.q1, q1_ref), (est.q2, q2_ref)):
        lo, hi = ref(s.x[k - HALF]), ref(s.x[k + HALF])
        assert lo - 0.5 * DEG <= float(est_q) <= hi + 0.5 * DEG


@pytest.mark.parametrize("x_c", DISTAL_X, ids=lambda v: f"{v * 1e3:.0f}mm")
def test_rigid_loading_is_rigid_and_holds_at_the_target_tension(x_c):
    s, run = distal_run(x_c)
    kinds = run.kinds()
    assert kinds[3:] == [Event.RIGID, Event.TARGET_REACHED]
    assert run.states[-1] == State.HOLD and run.duties[-1] == 0.0
    (target,) = run.ticks(Event.TARGET_REACHED)
    th = Thresholds()
    assert tension_of_code(s.codes[target]) >= th.target_tension - 1e-4
    assert tension_of_code(s.codes[target - 1]) < th.target_tension
    # up to the target the motor flexes at full duty
    assert all(d == th.duty_close for d in run.duties[:-1])
    est = run.sm.est
    assert est.rigid == 1
    # the local slope of a rigid contact is the SEA (+ cable) stiffness k_t
    assert float(est.max_local_slope) == pytest.approx(k_t(), rel=0.02)
    # the global slope from the contact sample, which sits up to 25 ticks before the true contact
    x_end, t_end = s.x_meas(target), tension_of_code(s.codes[target])
    assert float(est.k_rel) == pytest.approx((t_end - float(est.t_dc)) / (x_end - float(est.x_dc)), rel=1e-4)
    assert 0.9 * k_t() <= float(est.k_rel) <= k_t()


# ----------------------------------------------------------------------------- proximal, then distal
def _adaptive_id(v):
    return f"pc{v[0] * 1e3:g}-dc{v[1] * 1e3:g}mm"


@pytest.mark.parametrize("xs", ADAPTIVE_X, ids=_adaptive_id)
def test_proximal_then_distal_contact_ticks(xs):
    x_pc, x_dc = xs
    s, run = adaptive_run(x_pc, x_dc)
    assert run.kinds() == [Event.STARTED, Event.CONTACT_CROSSING, Event.PROXIMAL_CONTACT, Event.DISTAL_CONTACT,
                           Event.RIGID, Event.TARGET_REACHED]
    (prox,), (dist,) = run.ticks(Event.PROXIMAL_CONTACT), run.ticks(Event.DISTAL_CONTACT)
    assert abs(prox - tick_of(x_pc)) <= HALF
    assert abs(dist - tick_of(x_dc)) <= HALF
    est = run.sm.est
    assert est.grasp == 1
    assert float(est.x_pc) == pytest.approx(s.x_meas(prox), rel=1e-6)
    assert float(est.x_dc) == pytest.approx(s.x_meas(dist), rel=1e-6)
    assert float(est.t_pc) == pytest.approx(tension_of_code(s.codes[prox]), abs=1e-5)
    assert float(est.t_dc) == pytest.approx(tension_of_code(s.codes[dist]), abs=1e-5)
    assert run.states[-1] == State.HOLD


@pytest.mark.parametrize("xs", ADAPTIVE_X, ids=_adaptive_id)
def test_adaptive_angles_follow_eqs_10_and_11_at_the_contact_samples(xs):
    """q1 = q1_ref(x_pc); q2 = q2_ref(x_pc) + l_pip^-1(x_dc - x_pc - (T_dc - T_pc)/k_t), l_pip^-1 by brentq:
    the machine's quintic l_pip^-1 may differ by its stated fit error (plus float32 slack)."""
    s, run = adaptive_run(*xs)
    fit_deg = math.degrees(PipInverse.fit(DEFAULT_HAND.finger("middle")).max_error)
    e = run.sm.est
    x_pc, t_pc, x_dc, t_dc = (float(v) for v in (e.x_pc, e.t_pc, e.x_dc, e.t_dc))
    assert math.degrees(float(e.q1)) == pytest.approx(math.degrees(q1_ref(x_pc)), abs=0.05)
    d_pip = (x_dc - x_pc) - (t_dc - t_pc) / k_t()
    q2 = q2_ref(x_pc) + (pip_angle_for_length(d_pip) - Q_INIT)
    assert math.degrees(float(e.q2)) == pytest.approx(math.degrees(q2), abs=fit_deg + 0.01)


@pytest.mark.parametrize("xs", ADAPTIVE_X, ids=_adaptive_id)
def test_adaptive_angles_lie_within_the_contact_assignment_span(xs):
    """Against the true contacts: the +-25-tick assignment of both contacts bounds the estimate (+0.5 deg)."""
    x_pc, x_dc = xs
    s, run = adaptive_run(x_pc, x_dc)
    e = run.sm.est
    kp, kd = tick_of(x_pc), tick_of(x_dc)
    assert q1_ref(s.x[kp - HALF]) - 0.5 * DEG <= float(e.q1) <= q1_ref(s.x[kp + HALF]) + 0.5 * DEG
    corners = []
    for i in (kp - HALF, kp, kp + HALF):
        for j in (kd - HALF, kd, kd + HALF):
            d = (s.x[j] - s.x[i]) - (s.t[j] - s.t[i]) / k_t()
            corners.append(pip_angle_for_length(d))
    assert min(corners) - 0.5 * DEG <= float(e.q2) <= max(corners) + 0.5 * DEG


def _truth_angles(kind: str, xs) -> Tuple[float, float, float, float]:
    if kind == "distal":
        _, run = distal_run(xs)
        return float(run.sm.est.q1), float(run.sm.est.q2), q1_ref(xs), q2_ref(xs)
    x_pc, x_dc = xs
    _, run = adaptive_run(x_pc, x_dc)
    t_pc, t_dc = t_ref(x_pc), t_lock(x_lock(t_ref(x_pc)) + x_dc - x_pc)
    q2 = pip_angle_for_length((x_dc - x_pc) - (t_dc - t_pc) / k_t())
    return float(run.sm.est.q1), float(run.sm.est.q2), q1_ref(x_pc), q2


@pytest.mark.xfail(strict=True, reason=(
    "the window-midpoint assignment puts a sharp contact 6-12 ticks (0.15-0.3 mm) before the true one, "
    "which moves q1 by -0.7..-1.5 deg and q2 (adaptive) by +0.8..+1.8 deg from the true contact angles "
    "(measured: distal 6/9/12 mm q1 -1.50/-1.30/-0.96 deg, q2(12 mm) -1.32 deg; adaptive "
    "8/12, 9/13, 9.5/14 mm q1 -1.33/-1.17/-0.70 deg, q2 +1.81/+1.71/+0.77 deg)"))
@pytest.mark.parametrize("case", [("distal", x) for x in DISTAL_X] + [("adaptive", x) for x in ADAPTIVE_X],
                         ids=lambda c: f"{c[0]}-{c[1]}")
def test_contact_angles_within_half_a_degree_of_the_true_contact(case):
    q1, q2, q1_true, q2_true = _truth_angles(*case)
    assert abs(q1 - q1_true) <= 0.5 * DEG and abs(q2 - q2_true) <= 0.5 * DEG


# ----------------------------------------------------------------------------- soft and unstable loading
SOFT_SLOPE = 2500.0  # N/m: between S_load (2 N/mm) and S_rigid (4 N/mm)
SOFT_X = 9.0e-3


def soft_stream() -> Stream:
    return make_stream(distal_tension(SOFT_X, SOFT_SLOPE), 2500)


def test_soft_object_halts_once_the_tension_rose_rigid_eval_above_contact():
    s = soft_stream()
    run = drive(s)
    th = Thresholds()
    assert run.kinds() == [Event.STARTED, Event.CONTACT_CROSSING, Event.DISTAL_CONTACT, Event.SOFT]
    (soft,) = run.ticks(Event.SOFT)
    est = run.sm.est
    assert est.rigid == 0 and est.grasp == 2
    assert tension_of_code(s.codes[soft]) - float(est.t_dc) >= th.rigid_eval_tension - 1e-4
    assert tension_of_code(s.codes[soft - 1]) - float(est.t_dc) < th.rigid_eval_tension
    assert run.states[-1] == State.HALTED_SOFT and run.duties[-1] == 0.0
    assert float(est.max_local_slope) == pytest.approx(SOFT_SLOPE, rel=0.02)
    assert float(est.k_rel) == pytest.approx(SOFT_SLOPE, rel=0.05)


def test_soft_object_without_halt_on_soft_loads_to_the_target():
    s = soft_stream()
    th = Thresholds(halt_on_soft=False)
    run = drive(s, th)
    assert run.kinds() == [Event.STARTED, Event.CONTACT_CROSSING, Event.DISTAL_CONTACT, Event.SOFT,
                           Event.TARGET_REACHED]
    (soft,), (target,) = run.ticks(Event.SOFT), run.ticks(Event.TARGET_REACHED)
    assert all(d == th.duty_close for d in run.duties[soft:target])
    assert tension_of_code(s.codes[target]) >= th.target_tension - 1e-4
    assert run.states[-1] == State.HOLD and run.sm.est.rigid == 0


def test_slope_collapse_after_contact_halts_unstable():
    x_c, x_slip = 6.0e-3, 11.0e-3  # the slip comes once the rigid local slope has shown
    rigid = distal_tension(x_c)
    t_slip = rigid(x_slip)
    collapse = 300.0  # N/m, below S_instab (0.8 N/mm)
    s = make_stream(lambda x: rigid(x) if x < x_slip else t_slip + collapse * (x - x_slip), 2500)
    run = drive(s)
    assert run.kinds() == [Event.STARTED, Event.CONTACT_CROSSING, Event.DISTAL_CONTACT, Event.RIGID, Event.UNSTABLE]
    (unstable,) = run.ticks(Event.UNSTABLE)
    th = Thresholds()
    # the 80-sample local slope falls below S_instab only once the window is (almost) all past the slip
    w = th.slope_window
    assert tick_of(x_slip) < unstable <= tick_of(x_slip) + w + 1
    assert float(run.sm.est.local_slope) < th.s_instab
    assert run.states[-1] == State.HALTED_UNSTABLE and run.duties[-1] == 0.0


# ----------------------------------------------------------------------------- R_prox at its bound
def step_stream(amp_codes: int, x_hold: float = 5.0e-3, n_after: int = 150) -> Stream:
    """Free flexion to x_hold, then the excursion stops (constant residual: RMSE exactly 0) and the code
    steps up by ``amp_codes`` LSB for good. While the window's first sample is before the step, the
    offset-corrected RMSE with h step samples is a * sqrt(h / 50), a = amp_codes * slope: it peaks at
    a * sqrt(49 / 50) and drops to 0 once the first sample is on the step."""
    k_hold = tick_of(x_hold)
    base = make_stream(free_tension, k_hold + 1)
    c0, n0 = base.codes[-1], base.counts[-1]
    codes = list(base.codes) + [c0] * 60 + [c0 + amp_codes] * n_after  # 60: a full window of baseline
    counts = list(base.counts) + [n0] * (len(codes) - len(base.counts))
    xs = base.x + [base.x[-1]] * (len(codes) - len(base.x))
    return Stream(codes, counts, xs, [tension_of_code(c) for c in codes])


STEP_START = tick_of(5.0e-3) + 1 + 60  # first tick on the step
# step_stream stops the spool while the duty stays full (an idealised wall: the excursion is held constant so that
# the residual's RMSE is known exactly). A spool that does not turn under full duty is a stall, which the
# supervision faults after stall_ticks (40); the longest window the firmware allows keeps it out of the 210-tick
# streams, so these tests see the R_prox detector alone
STILL_SPOOL = Thresholds(stall_ticks=STALL_TICKS_MAX)


def step_rmse(amp_codes: int, h: int = Thresholds().window - 1) -> float:
    return amp_codes * CAL.slope * math.sqrt(h / Thresholds().window)


def window_rmse(s: Stream, w: int = Thresholds().window) -> np.ndarray:
    """Offset-corrected sliding-window RMSE of the stream (float64, independent of the machine)."""
    r = np.array([tension_of_code(c) for c in s.codes]) - np.array([t_ref(n * MPC) for n in s.counts])
    out = np.zeros(len(r))
    for k in range(w - 1, len(r)):
        d = r[k - w + 1:k + 1] - r[k - w + 1]
        out[k] = math.sqrt(float(np.mean(d * d)))
    return out


# 7 LSB (0.4616 N): peak RMSE 0.4569 N > 0.4 N; 6 LSB (0.3956 N): peak 0.3917 N < 0.4 N
ABOVE, BELOW = 7, 6


@pytest.mark.parametrize("amp", [ABOVE, BELOW])
def test_step_rmse_is_known_exactly(amp):
    rm = window_rmse(step_stream(amp))
    assert float(rm[STEP_START:].max()) == pytest.approx(step_rmse(amp), rel=1e-9)
    assert step_rmse(BELOW) < Thresholds().r_prox < step_rmse(ABOVE)


@pytest.mark.parametrize("amp,fires", [(ABOVE, True), (BELOW, False)], ids=["rmse_0.457N", "rmse_0.392N"])
def test_contact_triggers_only_when_rmse_exceeds_r_prox(amp, fires):
    run = drive(step_stream(amp), STILL_SPOOL, stop_at_terminal=False)
    crossings = run.ticks(Event.CONTACT_CROSSING)
    assert bool(crossings) is fires
    if fires:
        # a * sqrt(h / 50) > 0.4 N first for h = 38 step samples in the window
        h = math.ceil(Thresholds().window * (Thresholds().r_prox / (amp * CAL.slope)) ** 2)
        assert crossings == [STEP_START + h - 1]
        assert float(run.sm.est.rmse) == pytest.approx(step_rmse(amp, h), rel=1e-4)
        assert float(run.sm.est.rmse) > Thresholds().r_prox


@pytest.mark.parametrize("factor,fires", [(1.0 - 1e-4, True), (1.0 + 1e-4, False)], ids=["r_below", "r_above"])
def test_rmse_comparison_is_strict_at_a_custom_r_prox(factor, fires):
    """R_prox set 0.01 % either side of a 5-LSB step's peak RMSE: only the lower threshold is exceeded."""
    th = Thresholds(r_prox=step_rmse(5) * factor, stall_ticks=STALL_TICKS_MAX)  # STILL_SPOOL's window
    run = drive(step_stream(5), th, stop_at_terminal=False)
    assert run.ticks(Event.CONTACT_CROSSING) == ([STEP_START + th.window - 2] if fires else [])


def test_no_contact_search_before_the_blank_excursion():
    """A large step before the blank excursion (the finger leaving its stops) is ignored."""
    blank = Thresholds().blank_excursion
    s = step_stream(20, x_hold=blank - 1.0e-3)
    run = drive(s, STILL_SPOOL, stop_at_terminal=False)
    assert Event.CONTACT_CROSSING not in run.kinds()
    s = step_stream(20, x_hold=blank + 0.5e-3)
    assert Event.CONTACT_CROSSING in drive(s, STILL_SPOOL, stop_at_terminal=False).kinds()


# ----------------------------------------------------------------------------- commands
class Driver:
    """Step a machine tick by tick with explicit inputs."""

    def __init__(self, thresholds: Thresholds = Thresholds()) -> None:
        self.sm = machine(thresholds)
        self.tick = -1
        self.events: List[Tuple[int, Event]] = []
        self.out = None

    def step(self, code: int, counts: int, command: Command = Command.NONE, pause: bool = False):
        self.tick += 1
        self.out = self.sm.step(code, counts, self.tick, command, pause)
        self.events += self.out.events
        return self.out

    def kinds(self) -> List[Event]:
        return [e for _, e in self.events]


def preloaded(preload: float = 2.5) -> Tuple[Driver, int, int]:
    """Preload a free finger (SEA-only stretch from x = 0) and hold 100 ticks: (driver, hold code, counts)."""
    d = Driver()
    d.sm.set_preload(preload)
    k = 0
    out = d.step(code_of(0.0), 0, Command.PRELOAD)
    assert out.state == State.PRELOAD and float(out.duty) == pytest.approx(Thresholds().duty_preload)
    while out.state == State.PRELOAD:
        k += 1
        x = k * DX
        code = code_of(k_t() * x)
        out = d.step(code, counts_of(x))
        if out.state == State.PRELOAD:
            assert tension_of_code(code) < preload
            assert float(out.duty) == pytest.approx(Thresholds().duty_preload)
        assert k < 200
    assert out.state == State.HOLD and float(out.duty) == 0.0
    assert tension_of_code(code) >= preload - 1e-5
    assert d.events[-1] == (d.tick, Event.PRELOADED)
    hold_code, hold_counts = code, counts_of(k * DX)
    for _ in range(100):
        out = d.step(hold_code, hold_counts)
        assert out.state == State.HOLD and float(out.duty) == 0.0
    assert float(d.sm.est.hold_baseline) == pytest.approx(tension_of_code(hold_code), abs=1e-5)
    return d, hold_code, hold_counts


def test_preload_drives_until_the_preload_tension_then_holds():
    d, _, _ = preloaded(2.5)
    assert d.kinds() == [Event.PRELOADED]


def disturbance_events(offsets: Sequence[int], absolute: Optional[int] = None) -> Tuple[List[Tuple[int, Event]], int]:
    """Hold, then feed hold_code + offsets[i] (or ``absolute`` codes) from the onset tick; back to the hold."""
    d, c, n = preloaded(2.5)
    onset = d.tick + 1
    before = len(d.events)
    for off in offsets:
        d.step(c + off if absolute is None else absolute, n)
    for _ in range(50):
        d.step(c, n)
    return d.events[before:], onset


ABOVE_06 = 10  # LSB: 0.659 N > dist_extension / dist_flexion (0.6 N)
BELOW_06 = 9  # LSB: 0.593 N


def test_sustained_tension_rise_is_forced_extension_at_its_onset():
    ev, onset = disturbance_events([ABOVE_06] * 40)
    assert ev == [(onset, Event.FORCED_EXTENSION)]


def test_sustained_tension_fall_is_forced_flexion_at_its_onset():
    ev, onset = disturbance_events([-ABOVE_06] * 40)
    assert ev == [(onset, Event.FORCED_FLEXION)]


def test_tension_fall_below_a_quarter_of_the_baseline_is_support_lost():
    ev, onset = disturbance_events([0] * 40, absolute=code_of(0.2))  # 0.2 N < 25 % of 2.5 N
    assert ev == [(onset, Event.SUPPORT_LOST)]


@pytest.mark.parametrize("offsets", [[ABOVE_06 * 3] * 5, [-ABOVE_06 * 3] * 5, [ABOVE_06] * 9,
                                     [BELOW_06] * 60, [-BELOW_06] * 60],
                         ids=["blip_up_5", "blip_down_5", "rise_9_ticks", "rise_0.59N", "fall_0.59N"])
def test_short_or_small_tension_changes_are_not_disturbances(offsets):
    ev, _ = disturbance_events(offsets)
    assert ev == []


def _disturbance_in_halted_soft(stale_hold_disturbance: bool) -> List[Tuple[int, Event]]:
    """Preload and hold (optionally pushed: a forced extension still on at START), grasp a soft object to
    HALTED_SOFT, and push again from the first tick the halted finger watches."""
    d, c, n = preloaded(2.5)
    if stale_hold_disturbance:
        for _ in range(30):
            d.step(c + ABOVE_06, n)
        assert d.events[-1][1] == Event.FORCED_EXTENSION
    s = soft_stream()
    k = next(i for i in range(len(s.counts)) if s.counts[i] >= n)
    out = d.step(s.codes[k], s.counts[k], Command.START)
    while out.state != State.HALTED_SOFT:
        k += 1
        out = d.step(s.codes[k], s.counts[k])
    for _ in range(Thresholds().hold_settle):  # the last of these takes the baseline
        d.step(s.codes[k], s.counts[k])
    before = len(d.events)
    for _ in range(40):
        d.step(s.codes[k] + ABOVE_06, s.counts[k])
    return d.events[before:]


def test_forced_extension_is_detected_while_halted_on_a_soft_object():
    ev = _disturbance_in_halted_soft(False)
    assert [e for _, e in ev] == [Event.FORCED_EXTENSION]


def test_forced_extension_in_halted_soft_does_not_depend_on_an_earlier_hold():
    """Regression: entering HALTED_SOFT starts a fresh disturbance counter, as HOLD does."""
    ev = _disturbance_in_halted_soft(True)
    assert [e for _, e in ev] == [Event.FORCED_EXTENSION]


def test_open_pays_out_to_zero_excursion_then_idles():
    d, c, n = preloaded(2.5)
    out = d.step(c, n, Command.OPEN)
    assert out.state == State.RELEASE and float(out.duty) == Thresholds().duty_open
    counts = n
    while counts > 0:
        counts = max(counts - 5, 0)
        out = d.step(code_of(0.0), counts)
        if counts > 0:
            assert out.state == State.RELEASE and float(out.duty) == -1.0
    assert out.state == State.IDLE and float(out.duty) == 0.0
    assert d.events[-1] == (d.tick, Event.RELEASED)


@pytest.mark.parametrize("phase", ["free_flexion", "hold"])
def test_pause_stops_the_motor_and_resume_returns_to_the_previous_state(phase):
    if phase == "hold":
        d, c, n = preloaded(2.5)
        state, duty = State.HOLD, 0.0
    else:
        d = Driver()
        d.step(code_of(0.0), 0, Command.START)
        for k in range(1, 150):
            d.step(code_of(t_ref(k * DX)), counts_of(k * DX))
        c, n = code_of(t_ref(149 * DX)), counts_of(149 * DX)
        state, duty = State.FREE_FLEXION, 1.0
    assert d.out.state == state
    out = d.step(c, n, pause=True)
    assert out.state == State.PAUSED and float(out.duty) == 0.0 and out.events == [(d.tick, Event.PAUSED)]
    for _ in range(30):
        out = d.step(c, n, pause=True)
        assert out.state == State.PAUSED and float(out.duty) == 0.0 and out.events == []
    out = d.step(c, n, pause=False)
    assert out.state == state and float(out.duty) == duty and out.events == [(d.tick, Event.RESUMED)]


def test_stop_switches_the_motor_off_and_idles():
    d = Driver()
    d.step(code_of(0.0), 0, Command.START)
    for k in range(1, 50):
        assert float(d.step(code_of(t_ref(k * DX)), counts_of(k * DX)).duty) == 1.0
    out = d.step(code_of(t_ref(50 * DX)), counts_of(50 * DX), Command.STOP)
    assert out.state == State.IDLE and float(out.duty) == 0.0
    for _ in range(10):
        out = d.step(code_of(t_ref(50 * DX)), counts_of(50 * DX))
        assert out.state == State.IDLE and float(out.duty) == 0.0


# ----------------------------------------------------------------------------- faults
def flexing(ticks: int = 120) -> Driver:
    d = Driver()
    d.step(code_of(0.0), 0, Command.START)
    for k in range(1, ticks):
        d.step(code_of(t_ref(k * DX)), counts_of(k * DX))
    assert d.out.state == State.FREE_FLEXION
    return d


@pytest.mark.parametrize("bad_code", [0, 2047, -3, 5000])
def test_adc_code_outside_the_valid_range_faults_until_stop(bad_code):
    d = flexing()
    k = d.tick
    out = d.step(bad_code, counts_of((k + 1) * DX))
    assert out.state == State.FAULT and float(out.duty) == 0.0
    assert out.events == [(d.tick, Event.FAULT_ADC_RANGE)]
    for j in range(k + 2, k + 102):  # valid input again: still FAULT, motor off, no new events
        out = d.step(code_of(t_ref(j * DX)), counts_of(j * DX))
        assert out.state == State.FAULT and float(out.duty) == 0.0 and out.events == []
    out = d.step(code_of(t_ref(k * DX)), counts_of((k + 102) * DX), Command.STOP)
    assert out.state == State.IDLE and float(out.duty) == 0.0
    out = d.step(code_of(0.0), counts_of((k + 102) * DX), Command.START)
    assert out.state == State.FREE_FLEXION and out.events == [(d.tick, Event.STARTED)]


@pytest.mark.parametrize("edge_code", [1, 2046])
def test_adc_codes_at_the_valid_range_edges_are_accepted(edge_code):
    d = flexing()
    out = d.step(edge_code, counts_of((d.tick + 1) * DX))
    assert out.state != State.FAULT and Event.FAULT_ADC_RANGE not in [e for _, e in out.events]


@pytest.mark.parametrize("jump,faults", [(41, True), (-41, True), (40, False), (-40, False)])
def test_encoder_jump_beyond_40_counts_per_tick_faults(jump, faults):
    d = flexing()
    counts = d.sm.last_counts + jump
    out = d.step(code_of(t_ref(counts * MPC)), counts)
    if faults:
        assert out.state == State.FAULT and float(out.duty) == 0.0
        assert out.events == [(d.tick, Event.FAULT_ENCODER_JUMP)]
    else:
        assert out.state != State.FAULT and out.events == []


@pytest.mark.parametrize("gap", [2, 0, -5])
def test_tick_not_following_the_last_faults(gap):
    d = flexing()
    d.tick += gap - 1
    k = d.tick + 1
    out = d.step(code_of(t_ref(k * DX)), d.sm.last_counts)
    assert out.state == State.FAULT and float(out.duty) == 0.0
    assert out.events == [(d.tick, Event.FAULT_TICK_GAP)]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(-5000, 5000),
                          st.one_of(st.integers(-50, 50), st.integers(-2 ** 31, 2 ** 31)),
                          st.sampled_from([1, 1, 1, 1, 1, 1, 0, 2, -7, 1000]),
                          st.sampled_from(list(Command) + [Command.NONE] * 6),
                          st.booleans()),
                min_size=1, max_size=150),
       st.integers(-10, 10 ** 6))
def test_garbage_inputs_never_raise_and_keep_the_duty_in_range(steps, tick0):
    sm = machine()
    tick, counts = tick0, 0
    for code, dc, dt, command, pause in steps:
        counts = counts + dc if abs(dc) <= 50 else dc
        tick += dt
        out = sm.step(code, counts, tick, command, pause)
        duty = float(out.duty)
        assert -1.0 <= duty <= 1.0
        assert out.state == sm.state
        if out.state == State.FAULT:
            assert duty == 0.0


# the lowest code that reads above the supervision's slack level: below it, a reeling spool is a slack tendon
TAUT_CODE = code_of(Thresholds().slack_tension) + 1


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(TAUT_CODE, 2046), st.integers(1, 40), st.booleans()), min_size=1, max_size=400))
def test_plausible_random_streams_never_raise_and_keep_the_duty_in_range(steps):
    """Valid codes, a monotone encoder and pauses: reaches the deeper states without a fault. Plausible as the
    supervision (issue 12) defines it: the tendon taut (a code above the slack level), the spool turning (at
    least one count a tick: a still spool under drive is a stall) and a live ADC (the code moves every tick: one
    code held while the spool turns is a stuck ADC)."""
    sm = machine()
    counts = 0
    last = None
    sm.step(code_of(0.0), 0, 0, Command.START)
    for k, (code, dc, pause) in enumerate(steps, start=1):
        if code == last:
            code = code + 1 if code < 2046 else code - 1
        last = code
        counts += dc
        out = sm.step(code, counts, k, Command.NONE, pause)
        assert out.state != State.FAULT
        assert -1.0 <= float(out.duty) <= 1.0


# ----------------------------------------------------------------------------- float32 vs float64
ESTIMATE_FIELDS = ("x_pc", "t_pc", "x_dc", "t_dc", "q1", "q2", "k_rel", "max_local_slope", "hold_baseline",
                   "rmse", "local_slope", "global_slope")


def assert_same_estimates(a, b, rtol=1e-5):
    for name in ESTIMATE_FIELDS:
        va, vb = float(getattr(a, name)), float(getattr(b, name))
        if math.isnan(va) or math.isnan(vb) or math.isinf(va) or math.isinf(vb):
            assert (math.isnan(va) and math.isnan(vb)) or va == vb, name
        elif name == "rmse":
            # a window RMSE of near-equal residuals cancels in float32: compare it against the ADC's
            # resolution (0.066 N per code), not relatively
            assert vb == pytest.approx(va, rel=rtol, abs=1e-5), name
        else:
            assert vb == pytest.approx(va, rel=rtol, abs=0.0), name
    assert a.grasp == b.grasp and a.rigid == b.rigid


def synthetic_streams():
    return ([("free", make_stream(free_tension, FREE_TICKS, noise_lsb=0.5, seed=3), Thresholds()),
             ("soft", soft_stream(), Thresholds(halt_on_soft=False))]
            + [(f"distal{x * 1e3:g}", make_stream(distal_tension(x), 3000), Thresholds()) for x in DISTAL_X]
            + [(f"adaptive{a * 1e3:g}", make_stream(adaptive_tension(a, b), 4000), Thresholds())
               for a, b in ADAPTIVE_X])


@pytest.mark.parametrize("index", range(8))
def test_float64_machine_matches_float32_on_synthetic_streams(index):
    name, s, th = synthetic_streams()[index]
    r32, r64 = drive(s, th, np.float32), drive(s, th, np.float64)
    assert r32.events == r64.events
    assert r32.states == r64.states
    assert_same_estimates(r32.sm.est, r64.sm.est)
    assert isinstance(r64.sm.est.q1, np.float64) and isinstance(r32.sm.est.q1, np.float32)


BENCH_CASES = (("adaptive", "rigid", 0), ("distal_only", "soft6", 1), ("adaptive", "soft3", 2))


@functools.lru_cache(maxsize=None)
def bench_episode(grasp: str, stiffness: str, seed: int):
    from experiments._harness import run_episode
    from experiments.contact_table import TABLE_III_THRESHOLDS
    return run_episode({"obj": grasp, "stiffness": stiffness, "randomise": True, "sensor_noise": True},
                       tables(), TABLE_III_THRESHOLDS, seed=seed)


def replay_dtype(ep, thresholds, dtype):
    sm = FingerStateMachine(tables(), ep.calibration[0], ep.calibration[1], ep.metres_per_count, thresholds,
                            dtype=dtype)
    events = [(t, e.name) for t, e in sm.step(int(ep.codes[0]), int(ep.counts[0]), 0, Command.START).events]
    for tick in range(1, ep.codes.size):
        out = sm.step(int(ep.codes[tick]), int(ep.counts[tick]), tick)
        events += [(t, e.name) for t, e in out.events]
        if out.state in TERMINAL:
            break
    return sm, events


@pytest.mark.parametrize("case", BENCH_CASES, ids=lambda c: f"{c[0]}-{c[1]}-seed{c[2]}")
def test_float64_machine_matches_float32_on_finger_bench_episodes(case):
    from experiments.contact_table import TABLE_III_THRESHOLDS
    grasp, _, _ = case
    ep = bench_episode(*case)
    sm32, ev32 = replay_dtype(ep, TABLE_III_THRESHOLDS, np.float32)
    sm64, ev64 = replay_dtype(ep, TABLE_III_THRESHOLDS, np.float64)
    # the episode ran at constant full duty up to its terminal state: the open-loop replay is the closed loop
    # (the closed loop saw one more tick, tick 0, before the stream starts)
    names = [e for _, e in ev32]
    assert ("PROXIMAL_CONTACT" in names) is (grasp == "adaptive")
    assert "DISTAL_CONTACT" in names and ep.final_state == "HOLD"
    assert ev32 == ev64
    assert_same_estimates(sm32.est, sm64.est)


# ----------------------------------------------------------------------------- golden-model hygiene
def test_ring_buffers_are_fixed_float32_arrays_that_keep_their_identity():
    s = make_stream(adaptive_tension(*ADAPTIVE_X[0]), 1000)
    sm = machine()
    bufs = (sm.buf_t, sm.buf_x, sm.buf_r)
    ids = tuple(id(b) for b in bufs)
    for k in range(1000):
        command = Command.START if k == 0 else (Command.STOP if k == 600 else Command.NONE)
        if k == 601:
            command = Command.START
        sm.step(s.codes[k], s.counts[k], k, command)
        cur = (sm.buf_t, sm.buf_x, sm.buf_r)
        assert tuple(id(b) for b in cur) == ids
    for b in bufs:
        assert isinstance(b, np.ndarray) and b.dtype == np.float32 and b.shape == (RING,)
    assert RING >= max(Thresholds().window, Thresholds().slope_window + 1)


def test_every_estimate_and_duty_is_float32_in_the_default_machine():
    s, run = adaptive_run(*ADAPTIVE_X[0])
    est = run.sm.est
    assert run.states[-1] == State.HOLD
    for name in ESTIMATE_FIELDS:
        v = getattr(est, name)
        assert type(v) is np.float32, (name, type(v))
        if name != "hold_baseline":  # NaN until the hold settles
            assert np.isfinite(v), name
    assert isinstance(est.grasp, int) and isinstance(est.rigid, int)
    sm = machine()
    for k in range(400):
        out = sm.step(s.codes[k], s.counts[k], k, Command.START if k == 0 else Command.NONE)
        assert type(out.duty) is np.float32
