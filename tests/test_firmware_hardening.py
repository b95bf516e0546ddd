"""Firmware hardening (issue 12 item 4): uint32 ticks that wrap, config validation at init, the libc-free
gate on the core's objects, and the libFuzzer harness, in the C core and its Python golden model alike."""

from __future__ import annotations

import functools
import re
import shutil
import subprocess
from pathlib import Path
from typing import List, Tuple

import numpy as np
import pytest

from firmware_port.fsm import FirmwareFingerStateMachine, FirmwareHandCoordinator
from firmware_port.trace_io import Trace, est_vector, parse_driver_output, replay, write_binary
from policies.coordinator import HAND_THRESHOLDS, HandCoordinator, HandEvent, load_grasp_trace, replay_grasp
from policies.reference_tables import build_tables
from policies.state_machine import TICK_MOD, Command, Event, FingerStateMachine, State, Thresholds

HERE = Path(__file__).resolve().parent
FW = HERE.parents[0] / "firmware_port"
GOLDEN = HERE / "golden"
IMPLS = pytest.mark.parametrize("impl", [FingerStateMachine, FirmwareFingerStateMachine], ids=["python", "firmware"])


@functools.lru_cache(maxsize=None)
def tables():
    return build_tables()


def _shifted(tr: Trace, first_tick: int) -> Trace:
    """The same trace with its tick numbers moved to start at first_tick, modulo 2**32."""
    return Trace(tr.codes, tr.counts, (tr.ticks + first_tick) % TICK_MOD, tr.commands, tr.pause, tr.calibration,
                 tr.metres_per_count, tr.thresholds, tr.preload, tr.name)


def _bits(r) -> np.ndarray:
    return np.array([est_vector(e) for e in r.est]).astype(np.float32).view(np.int32)


# ----------------------------------------------------------------------------- ticks
@IMPLS
@pytest.mark.parametrize("wrap_at", ["int32_max", "uint32_max"])
def test_a_tick_wrap_in_the_middle_of_a_grasp_changes_nothing_but_the_tick_numbers(impl, wrap_at):
    """The tick origin is arbitrary: a grasp whose ticks cross 2**31 (where a signed counter overflows) or
    2**32 - 1 -> 0 (where the uint32 counter wraps) gives the same duties, states and estimates (bits) and
    the same events at the same ticks mod 2**32 as from tick 0; no FAULT_TICK_GAP."""
    tr = Trace.load(GOLDEN / "table3_adaptive_rigid.npz")
    base = replay(tr, impl, tables())
    first = (2**31 if wrap_at == "int32_max" else TICK_MOD) - tr.codes.size // 2  # the wrap mid-grasp
    moved = replay(_shifted(tr, first), impl, tables())
    assert [e for _, e in base.events if e == Event.RIGID] == [Event.RIGID]  # it does load a rigid object
    assert moved.events == [((t + first) % TICK_MOD, e) for t, e in base.events]
    assert moved.state == base.state and np.array_equal(np.array(moved.duty).view(np.int32),
                                                        np.array(base.duty).view(np.int32))
    assert np.array_equal(_bits(moved), _bits(base))


@IMPLS
def test_after_the_last_tick_only_tick_zero_is_continuous(impl):
    """2**32 - 1 -> 0 is the next tick; 2**32 - 1 -> 1 (one missed) and a repeated tick are gaps."""
    for nxt, fault in ((0, None), (1, Event.FAULT_TICK_GAP), (TICK_MOD - 1, Event.FAULT_TICK_GAP)):
        sm = impl(tables(), 0.066, -1.0, 4.5e-6, Thresholds())
        sm.step(200, 0, TICK_MOD - 2, Command.START)
        o = sm.step(200, 5, TICK_MOD - 1)
        assert o.state == State.FREE_FLEXION
        o = sm.step(200, 10, nxt)
        if fault is None:
            assert o.state == State.FREE_FLEXION and o.duty == 1.0 and o.events == []
        else:
            assert o.state == State.FAULT and o.duty == 0.0 and o.events == [(nxt, fault)]


@IMPLS
def test_the_first_sample_and_the_one_after_stop_need_no_previous_tick(impl):
    """No sentinel: the first sample may carry any tick (0, 2**31, 2**32 - 1) without a gap fault, and STOP
    keeps its tick as the continuity reference (the next tick after it is checked)."""
    for t0 in (0, 2**31 - 1, 2**31, TICK_MOD - 1):
        sm = impl(tables(), 0.066, -1.0, 4.5e-6, Thresholds())
        o = sm.step(200, 0, t0, Command.START)
        assert o.state == State.FREE_FLEXION and o.events == [(t0, Event.STARTED)]
        o = sm.step(200, 0, t0 + 1, Command.STOP)
        assert o.state == State.IDLE
        o = sm.step(200, 0, t0 + 3)
        assert o.state == State.FAULT and o.events == [((t0 + 3) % TICK_MOD, Event.FAULT_TICK_GAP)]


def test_the_hand_grasp_layer_across_the_wrap_matches_the_golden_model_bit_for_bit():
    """A recorded power grasp (HandGrasp-v0) with the wrap in its middle: C and Python agree on every
    output, and both equal the run from tick 0 with the tick numbers moved (the phase timeouts count
    modularly). The middle finger's tables on every channel (they give this stream the same phases as the
    recorded unit's per-channel sets, whose profiles cost ~20 s to solve in a fresh test cache)."""
    path = GOLDEN / "hand" / "power_rigid.npz"
    tr = load_grasp_trace(path)
    with np.load(path) as z:
        cal = list(zip(z["cal_slope"].tolist(), z["cal_intercept"].tolist()))
        mpc = float(z["metres_per_count"])
    args = ([tables()] * 5, cal, mpc, HAND_THRESHOLDS)
    # ticks 3100-3899 of the recording: idle, GRASP_POWER at 3160, OPPOSED, ALL_CONTACT at 3487, READY at
    # 3813; the wrap falls at 3480, inside CLOSE (whose timeout then counts across it)
    seg = {k: tr[k][3100:3900] for k in ("codes", "counts", "cmc_counts", "command")}
    t0 = np.arange(800, dtype=np.int64)
    first = TICK_MOD - 380
    ticks = (t0 + first) % TICK_MOD
    base = replay_grasp(HandCoordinator(*args), *seg.values(), t0)
    py = replay_grasp(HandCoordinator(*args), *seg.values(), ticks)
    c = replay_grasp(FirmwareHandCoordinator(*args), *seg.values(), ticks)
    assert [HandEvent(e) for _, e, _ in base.hand_events] == [
        HandEvent.GRASP_STARTED, HandEvent.OPPOSED, HandEvent.ALL_CONTACT, HandEvent.READY]
    assert py.hand_events == c.hand_events == [((t + first) % TICK_MOD, e, a) for t, e, a in base.hand_events]
    assert py.finger_events == c.finger_events == [(ch, (t + first) % TICK_MOD, e) for ch, t, e in base.finger_events]
    for name in ("phase", "lift", "states", "pause", "commands"):
        assert np.array_equal(getattr(py, name), getattr(c, name)), name
        assert np.array_equal(getattr(py, name), getattr(base, name)), name
    assert np.array_equal(py.duty.view(np.int32), c.duty.view(np.int32))
    assert np.array_equal(py.estimates.view(np.int32), c.estimates.view(np.int32))
    assert np.array_equal(py.estimates.view(np.int32), base.estimates.view(np.int32))


# ----------------------------------------------------------------------------- config validation at init
NAN, INF = float("nan"), float("inf")
# (field, value, the psf_cfg_t rule it breaks): each case breaks one rule of psf_thresholds_check
THRESHOLD_CASES = [
    ("window", 1, "WINDOW"), ("window", 65, "WINDOW"), ("slope_window", 0, "SLOPE_WINDOW"),
    ("slope_window", 128, "SLOPE_WINDOW"), ("type_delay", -1, "DELAY"), ("hold_settle", -1, "DELAY"),
    ("dist_persist", 0, "PERSIST"), ("dist_persist", 2**30, "PERSIST"),
    ("r_prox", 0.0, "THRESHOLD"), ("r_prox", NAN, "THRESHOLD"), ("r_prox", 1e-50, "THRESHOLD"),  # 0 in float32
    ("r_dist", -1.0, "THRESHOLD"), ("s_load", NAN, "THRESHOLD"), ("s_rigid", INF, "THRESHOLD"),
    ("s_instab", 0.0, "THRESHOLD"), ("slope_min_dx", 0.0, "THRESHOLD"), ("rigid_eval_tension", -1.0, "THRESHOLD"),
    ("target_tension", NAN, "THRESHOLD"), ("target_tension", 1e39, "THRESHOLD"),  # inf in float32
    ("dist_extension", 0.0, "THRESHOLD"), ("dist_flexion", INF, "THRESHOLD"),
    ("blank_excursion", -1e-3, "THRESHOLD"), ("blank_excursion", NAN, "THRESHOLD"),
    ("s_instab", 5000.0, "SLOPE_ORDER"), ("s_instab", 4150.0, "SLOPE_ORDER"),
    ("support_lost_fraction", 0.0, "SUPPORT_FRACTION"), ("support_lost_fraction", 1.0, "SUPPORT_FRACTION"),
    ("support_lost_fraction", NAN, "SUPPORT_FRACTION"),
    ("duty_close", 1.5, "DUTY"), ("duty_close", NAN, "DUTY"), ("duty_preload", 0.0, "DUTY"),
    ("duty_preload", 1.01, "DUTY"), ("duty_open", 0.0, "DUTY"), ("duty_open", -1.5, "DUTY"), ("duty_open", 0.5, "DUTY"),
    ("adc_min_valid", -1, "ADC_LIMITS"), ("adc_max_valid", 2048, "ADC_LIMITS"), ("adc_min_valid", 2046, "ADC_LIMITS"),
    ("max_counts_per_tick", 0, "ENCODER_LIMIT"),
    # the driving phases' supervision (issue 12 item 3, helper B)
    ("adc_fail_code", 1, "SUPERVISION"), ("adc_fail_code", 2046, "SUPERVISION"), ("stall_duty", 0.0, "SUPERVISION"),
    ("stall_duty", 1.5, "SUPERVISION"), ("slack_tension", NAN, "SUPERVISION"), ("slack_excursion", 0.0, "SUPERVISION"),
    ("stall_ticks", 0, "SUPERVISION"), ("stall_ticks", 256, "SUPERVISION"), ("stuck_counts", 32767, "SUPERVISION"),
    ("timeout_flexion", 0, "SUPERVISION"), ("timeout_loading", 2**30, "SUPERVISION"),
    ("timeout_preload", 0, "SUPERVISION"), ("timeout_release", -5, "SUPERVISION"),
]
# limits that both accept
GOOD_THRESHOLDS = [dict(window=2), dict(window=64, slope_window=127), dict(type_delay=0, hold_settle=0, dist_persist=1),
                   dict(duty_preload=1.0, duty_close=1.0, duty_open=-1.0), dict(adc_min_valid=0, adc_max_valid=2047),
                   dict(blank_excursion=0.0, s_instab=4149.0), dict(dist_persist=2**30 - 1)]
CAL = (0.066, -1.0, 4.5e-6)


def _c_finger_init(th_c, tab=None, cal=CAL) -> int:
    from firmware_port.fsm import CTables, ffi, lib
    keep = CTables(tables()) if tab is None else None
    f = ffi.new("psf_finger_t *")
    return int(lib.psf_finger_init(f, keep.ptr if tab is None else tab, th_c, *(float(np.float32(v)) for v in cal)))


@pytest.mark.parametrize("name,value,rule", THRESHOLD_CASES, ids=[f"{n}={v}" for n, v, _ in THRESHOLD_CASES])
def test_every_threshold_rule_gives_the_same_verdict_in_c_and_python(name, value, rule):
    from firmware_port.fsm import c_thresholds, lib
    th = Thresholds(**{name: value})
    with pytest.raises(ValueError, match=name):
        FingerStateMachine(tables(), *CAL, th)
    c = c_thresholds(th)
    code = getattr(lib, f"PSF_CFG_{rule}")
    assert lib.psf_thresholds_check(c) == code
    assert _c_finger_init(c) == code
    with pytest.raises(ValueError, match=f"PSF_CFG_{rule}"):
        FirmwareFingerStateMachine(tables(), *CAL, th)


@pytest.mark.parametrize("kw", GOOD_THRESHOLDS, ids=lambda kw: ",".join(f"{k}={v}" for k, v in kw.items()))
def test_thresholds_at_the_limits_are_accepted_by_both(kw):
    th = Thresholds(**kw)
    FingerStateMachine(tables(), *CAL, th)
    FirmwareFingerStateMachine(tables(), *CAL, th)


def test_non_numbers_are_refused_by_the_golden_model_naming_the_field():
    for kw in (dict(window=50.0), dict(halt_on_soft="False"), dict(r_prox="0.4"), dict(adc_max_valid=True)):
        with pytest.raises(ValueError, match=next(iter(kw))):
            FingerStateMachine(tables(), *CAL, Thresholds(**kw))


CAL_CASES = [((0.0, -1.0, 4.5e-6), "calibration_slope", "CALIBRATION"),
             ((-0.066, -1.0, 4.5e-6), "calibration_slope", "CALIBRATION"),
             ((NAN, -1.0, 4.5e-6), "calibration_slope", "CALIBRATION"),
             ((INF, -1.0, 4.5e-6), "calibration_slope", "CALIBRATION"),
             ((0.066, NAN, 4.5e-6), "calibration_intercept", "CALIBRATION"),
             ((0.066, -1.0, 0.0), "metres_per_count", "METRES_PER_COUNT"),
             ((0.066, -1.0, NAN), "metres_per_count", "METRES_PER_COUNT")]


@pytest.mark.parametrize("cal,name,rule", CAL_CASES, ids=[f"{n}={c}" for c, n, _ in CAL_CASES])
def test_every_calibration_rule_gives_the_same_verdict(cal, name, rule):
    from firmware_port.fsm import c_thresholds, lib
    with pytest.raises(ValueError, match=name):
        FingerStateMachine(tables(), *cal, Thresholds())
    assert _c_finger_init(c_thresholds(Thresholds()), cal=cal) == getattr(lib, f"PSF_CFG_{rule}")
    with pytest.raises(ValueError, match=f"PSF_CFG_{rule}"):
        FirmwareFingerStateMachine(tables(), *cal, Thresholds())


def _table(name: str, **kw):
    """The middle finger's tables with one UniformTable changed (values, x0 or dx)."""
    import dataclasses
    t = getattr(tables(), name)
    return dataclasses.replace(tables(), **{name: dataclasses.replace(t, **kw)})


def _bad_tables():
    import dataclasses
    ref = tables()
    v = ref.t_free.values.copy()
    nan_v, dec_v = v.copy(), v.copy()
    nan_v[100] = np.float32(np.nan)
    dec_v[300] = dec_v[299] - np.float32(0.01)
    pip = list(ref.pip_inverse)
    pip[2] = np.float32(np.nan)
    return [
        ("empty", "t_free", _table("t_free", values=np.zeros(0, np.float32)), "TABLE_SIZE"),
        ("dx0", "q1_free.dx", _table("q1_free", dx=np.float32(0.0)), "TABLE_GRID"),
        ("dx_nan", "t_locked.dx", _table("t_locked", dx=np.float32(np.nan)), "TABLE_GRID"),
        ("x0_inf", "x_locked.x0", _table("x_locked", x0=np.float32(np.inf)), "TABLE_GRID"),
        ("nan_entry", "t_free", _table("t_free", values=nan_v), "TABLE_VALUES"),
        ("decreasing", "t_free", _table("t_free", values=dec_v), "TABLE_ORDER"),
        ("q2_decreasing", "q2_free", _table("q2_free", values=ref.q2_free.values[::-1].copy()), "TABLE_ORDER"),
        ("k_t0", "k_t", dataclasses.replace(ref, k_t=np.float32(0.0)), "TABLE_CONSTANTS"),
        ("pip_nan", "pip_inverse", dataclasses.replace(ref, pip_inverse=tuple(pip)), "TABLE_CONSTANTS"),
        ("l_max_neg", "pip_inverse_l_max", dataclasses.replace(ref, pip_inverse_l_max=np.float32(-1e-3)),
         "TABLE_CONSTANTS"),
        ("angle_nan", "initial_angle", dataclasses.replace(ref, initial_angle=np.float32(np.nan)), "TABLE_CONSTANTS"),
    ]


@pytest.mark.parametrize("case", range(11))
def test_every_table_rule_gives_the_same_verdict(case):
    from firmware_port.fsm import CTables, c_thresholds, lib
    _, name, tab, rule = _bad_tables()[case]
    with pytest.raises(ValueError, match=name.split(".")[0]):
        FingerStateMachine(tab, *CAL, Thresholds())
    ct = CTables(tab)
    assert lib.psf_tables_check(ct.ptr) == getattr(lib, f"PSF_CFG_{rule}")
    assert _c_finger_init(c_thresholds(Thresholds()), tab=ct.ptr) == getattr(lib, f"PSF_CFG_{rule}")


def test_a_table_with_no_entries_or_a_negative_count_is_refused_before_any_lookup():
    """Today's bug: n <= 0 made the lookup read v[-1]. The C struct can say n = 0 or n < 0 with values present."""
    from firmware_port.fsm import CTables, lib
    for n in (0, -1, -2**31):
        ct = CTables(tables())
        ct.ptr.x_locked.n = n
        assert lib.psf_tables_check(ct.ptr) == lib.PSF_CFG_TABLE_SIZE
    ct = CTables(tables())
    from firmware_port.fsm import ffi
    ct.ptr.t_locked.v = ffi.NULL
    assert lib.psf_tables_check(ct.ptr) == lib.PSF_CFG_TABLE_SIZE
    # a one-entry table (the thumb IP's q2 is one: a constant) is a valid table
    one = _table("q2_free", values=np.array([0.3], np.float32))
    assert lib.psf_tables_check(CTables(one).ptr) == lib.PSF_CFG_OK
    FingerStateMachine(one, *CAL, Thresholds())


def test_a_refused_config_leaves_the_running_finger_as_it_was():
    from firmware_port.fsm import CTables, c_thresholds, ffi, lib
    tab = CTables(tables())
    good = c_thresholds(Thresholds())
    f = ffi.new("psf_finger_t *")
    out = ffi.new("psf_tick_out_t *")
    assert lib.psf_finger_init(f, tab.ptr, good, 0.066, -1.0, 4.5e-6) == lib.PSF_CFG_OK
    lib.psf_finger_step(f, 200, 0, 7, lib.PSF_CMD_START, False, out)
    before = bytes(ffi.buffer(f))
    bad = c_thresholds(Thresholds(adc_min_valid=3000))
    assert lib.psf_finger_init(f, tab.ptr, bad, 0.066, -1.0, 4.5e-6) == lib.PSF_CFG_ADC_LIMITS
    assert lib.psf_finger_init(f, ffi.NULL, good, 0.066, -1.0, 4.5e-6) == lib.PSF_CFG_MISSING
    assert bytes(ffi.buffer(f)) == before and f.state == lib.PSF_FREE_FLEXION


def _hand_args():
    return ([tables()] * 5, [CAL[:2]] * 5, CAL[2])


@pytest.mark.parametrize("kw,name", [(dict(cmc_gain=0.0), "cmc_gain"), (dict(cmc_gain=NAN), "cmc_gain"),
                                     (dict(cmc_max_duty=0.0), "cmc_max_duty"), (dict(cmc_max_duty=1.5), "cmc_max_duty")])
def test_the_cmc_loop_rules_give_the_same_verdict(kw, name):
    with pytest.raises(ValueError, match=name):
        HandCoordinator(*_hand_args(), **kw)
    with pytest.raises(ValueError, match="PSF_CFG_CMC"):
        FirmwareHandCoordinator(*_hand_args(), **kw)


def test_one_channels_bad_threshold_or_calibration_refuses_the_hand_in_both():
    ths = list(HAND_THRESHOLDS)
    ths[3] = Thresholds(duty_open=0.2)
    with pytest.raises(ValueError, match="duty_open"):
        HandCoordinator([tables()] * 5, [CAL[:2]] * 5, CAL[2], tuple(ths))
    with pytest.raises(ValueError, match="channel 3.*PSF_CFG_DUTY"):
        FirmwareHandCoordinator([tables()] * 5, [CAL[:2]] * 5, CAL[2], tuple(ths))
    cals = [CAL[:2]] * 4 + [(0.066, NAN)]
    with pytest.raises(ValueError, match="calibration_intercept"):
        HandCoordinator([tables()] * 5, cals, CAL[2])
    with pytest.raises(ValueError, match="PSF_CFG_CALIBRATION"):
        FirmwareHandCoordinator([tables()] * 5, cals, CAL[2])


def test_the_grasp_config_rules_each_have_their_own_code():
    from firmware_port.fsm import c_grasp_config, lib
    from policies.coordinator import GraspConfig
    for name, rule in (("drop_count", "GRASP_DROP"), ("load_timeout", "GRASP_TIMEOUT"),
                       ("release_timeout", "GRASP_TIMEOUT"), ("oppose_timeout", "GRASP_TIMEOUT")):
        with pytest.raises(ValueError, match=name):
            GraspConfig(**{name: 0})
        c = c_grasp_config(GraspConfig())
        setattr(c, name, 0)
        assert lib.psf_grasp_config_check(c) == getattr(lib, f"PSF_CFG_{rule}")


def test_every_psf_cfg_rule_is_exercised_and_the_adc_range_is_the_sensors():
    from firmware_port.fsm import CFG_NAMES, lib
    from hand_urdf.params import DEFAULT_HAND
    from policies.state_machine import ADC_MAX_CODE
    covered = {r for _, _, r in THRESHOLD_CASES} | {r for _, _, r in CAL_CASES} | {c[3] for c in _bad_tables()}
    covered |= {"CMC", "GRASP_DROP", "GRASP_TIMEOUT", "MISSING", "OK"}
    covered |= {"GRASP_CHANNELS", "GRASP_MIN_CHANNELS", "GRASP_DWELL", "GRASP_TOLERANCE"}  # test_coordinator.py
    assert {n[len("PSF_CFG_"):] for n in CFG_NAMES.values()} == covered
    assert len(CFG_NAMES) == len(set(CFG_NAMES)) and lib.PSF_CFG_OK == 0  # distinct codes, 0 only for OK
    assert lib.PSF_ADC_MAX_CODE == ADC_MAX_CODE == DEFAULT_HAND.sensor.adc_max_code


# ----------------------------------------------------------------------------- libc-free gate (nm -u)
ARM_GCC, ARM_NM, ARM_LD = "arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-ld"
CORE_SRC = [FW / "src" / f"{n}.c" for n in ("psf_finger", "psf_hand", "psf_tables")]
M7 = ["-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"]
CLANG_M7 = ["--target=thumbv7em-none-eabihf"] + M7
NEEDS_TOOLS = pytest.mark.skipif(any(shutil.which(t) is None for t in (ARM_GCC, ARM_NM, ARM_LD, "clang")),
                                 reason="needs gcc-arm-none-eabi and clang (scripts/test.sh installs them)")


def _make_var(name: str) -> List[str]:
    """A variable of firmware_port/Makefile, expanded one level ($(WARN), $(FP))."""
    text = (FW / "Makefile").read_text()
    raw = re.search(rf"^{name} :=((?:.*\\\n)*.*)$", text, re.M).group(1).replace("\\\n", " ").split()
    out: List[str] = []
    for w in raw:
        m = re.fullmatch(r"\$\((\w+)\)", w)
        out += _make_var(m.group(1)) if m else [w]
    return out


def core_undefined(cc: List[str], flags: List[str], work: Path, srcs=CORE_SRC) -> List[str]:
    """The gate: compile the sources, link them into one relocatable object (ld -r, as `make target` does) and
    list its undefined symbols (nm -u): a freestanding core must have none."""
    work.mkdir(parents=True, exist_ok=True)
    subprocess.run([*cc, *flags, "-I", str(FW / "include"), "-c", *map(str, srcs)], cwd=work, check=True,
                   capture_output=True, text=True, timeout=120)
    objs = [str(work / (Path(s).stem + ".o")) for s in srcs]
    subprocess.run([ARM_LD, "-r", "-o", str(work / "core.o"), *objs], check=True, capture_output=True, timeout=60)
    r = subprocess.run([ARM_NM, "-u", str(work / "core.o")], check=True, capture_output=True, text=True, timeout=60)
    return [line.split()[-1] for line in r.stdout.splitlines() if line.strip()]


def _build_flags(compiler: str, opt: str, kind: str) -> Tuple[List[str], List[str]]:
    """(compiler argv, flags): 'makefile': the target build's own flags (ARM_CFLAGS at this -O; clang: the same
    warnings, -ffreestanding and FP flags); 'bare': no -ffreestanding, -fno-math-errno, -fno-builtin or
    -fno-tree-loop-distribute-patterns: the code alone must keep the core libc-free."""
    if kind == "makefile":
        flags = [f for f in _make_var("ARM_CFLAGS") if not f.startswith("-O") and f != "-fstack-usage"]
        if compiler == "clang":
            flags = [f for f in flags if f not in M7 and f != "-fno-tree-loop-distribute-patterns"]
    else:
        flags = ["-std=c99"] + ([] if compiler == "clang" else M7)
    return ([ARM_GCC] if compiler == "gcc" else ["clang"] + CLANG_M7), flags + [opt]


@NEEDS_TOOLS
@pytest.mark.parametrize("kind", ["makefile", "bare"])
@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_the_core_needs_no_symbol_from_outside_at_every_optimisation_level(compiler, kind, tmp_path):
    """Cortex-M7 objects of arm-none-eabi-gcc and clang at -O0, -O2 and -Os without any of the flags that used
    to be needed (-fno-math-errno: sqrtf; -ffreestanding / -fno-tree-loop-distribute-patterns: memset,
    __aeabi_memclr, memcpy), and with the Makefile's target flags (-Os, what the board runs): no undefined
    symbol. (Without the flags also -O1, -O3 and clang's -Oz give none; not repeated here for the time.)"""
    for opt in (("-O0", "-O2", "-Os") if kind == "bare" else ("-Os",)):
        cc, flags = _build_flags(compiler, opt, kind)
        assert core_undefined(cc, flags, tmp_path / opt) == [], (compiler, kind, opt)


@NEEDS_TOOLS
def test_the_gate_catches_a_libc_call_a_struct_copy_and_a_libm_square_root(tmp_path):
    """The gate is not vacuous: the patterns the core avoids, in a probe object, are reported."""
    probe = tmp_path / "probe.c"
    probe.write_text("#include <stddef.h>\nvoid *memset(void *, int, size_t);\nfloat sqrtf(float);\n"
                     "struct big { float a[64]; };\n"
                     "void clear(char *p, size_t n) { memset(p, 0, n); }\n"
                     "void copy(struct big *d, const struct big *s) { *d = *s; }\n"
                     "float root(float x) { return sqrtf(x); }\n"
                     "void zero(float *a) { int i; for (i = 0; i < 256; ++i) a[i] = 0.0f; }\n")
    found = set(core_undefined([ARM_GCC], M7 + ["-std=c99", "-O2"], tmp_path / "gcc", [probe]))
    assert {"memset", "memcpy", "sqrtf"} <= found, found
    found = set(core_undefined(["clang"] + CLANG_M7, ["-std=c99", "-O2"], tmp_path / "clang", [probe]))
    assert "sqrtf" in found and any(s.startswith(("memset", "__aeabi_mem")) for s in found), found
    assert any(s.startswith(("memcpy", "__aeabi_memcpy")) for s in found), found


# ----------------------------------------------------------------------------- libFuzzer harnesses
SHORT_RUNS = {"fuzz_finger": 800, "fuzz_hand": 150}  # 1.11M and 0.13M ticks (seed 1)


def _build_fuzzer(name: str, build: Path) -> Path:
    """One harness through the Makefile's rule (each test builds only its own: the ASan/UBSan build of the
    core's tables is the slow part)."""
    if shutil.which("clang") is None:
        pytest.skip("clang (with libFuzzer) is missing: scripts/test.sh installs it")
    r = subprocess.run(["make", "-s", "-C", str(FW), f"{build}/fuzz/{name}", f"BUILD={build}"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return build / "fuzz" / name


@pytest.mark.parametrize("name", sorted(SHORT_RUNS))
def test_a_short_fixed_seed_fuzz_run_is_clean_and_reaches_the_deep_states(name, tmp_path):
    """The short run of the suite (the full one: make -C firmware_port fuzz-full): ASan, UBSan and the
    invariants of fuzz_common.h hold on every tick; the closed loop reaches contact, loading and holding
    (finger), and every phase up to HOLDING (hand), so the fuzzing is not stuck at the input checks."""
    exe = _build_fuzzer(name, tmp_path / "build")
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    kind = name.split("_")[1]
    r = subprocess.run([str(exe), "-seed=1", f"-runs={SHORT_RUNS[name]}", "-max_len=8192",
                        "-len_control=0", "-rss_limit_mb=1024", str(corpus), str(FW / "fuzz" / "seeds" / kind)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-4000:]
    m = re.search(rf"{name}: (\d+) inputs, (\d+) ticks, \d+ configs refused; ticks per \w+:((?: \d+)+)", r.stderr)
    assert m, r.stderr[-2000:]
    inputs, ticks, per = int(m.group(1)), int(m.group(2)), [int(v) for v in m.group(3).split()]
    assert inputs >= SHORT_RUNS[name] and ticks >= 10 * inputs
    if kind == "finger":
        deep = (State.FREE_FLEXION, State.CONTACT_CHECK, State.DISTAL_SEARCH, State.LOADING, State.HOLD,
                State.HALTED_SOFT, State.PAUSED, State.FAULT)
    else:
        from policies.coordinator import Phase
        deep = (Phase.OPPOSE, Phase.CLOSE, Phase.LOAD, Phase.READY, Phase.HOLDING)
    assert all(per[int(s)] > 0 for s in deep), per
