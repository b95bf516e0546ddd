"""SEA cyclic-loading study (``envs.sea_errors``, ``experiments.sea_cyclic``; paper Section IV-A, Fig. 8).

Sensor level, numpy only: calibration of eq. (3) by least squares, each error source alone, wear.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from envs.actuator import SeaCalibration
from envs.sea_errors import SeaErrorModel, wiper_position
from experiments.sea_cyclic import LOAD_CELL_NOISE, PEAK_TENSION, run_cycles
from hand_urdf.params import DEFAULT_HAND

SEA, SENSOR = DEFAULT_HAND.sea, DEFAULT_HAND.sensor
ZEROED = SeaErrorModel(block_friction=0, friction_growth=0, spring_nonlinearity=0, spring_relaxation=0,
                       nonlinearity_drift=0, pot_bow=0, bow_growth=0)
QUIET_HAND = dataclasses.replace(DEFAULT_HAND, sensor=dataclasses.replace(SENSOR, adc_noise_lsb=0.0))
NOMINAL = SeaCalibration.nominal(SEA, SENSOR)
CYCLES = 300


@functools.lru_cache(maxsize=None)
def cycles(errors: SeaErrorModel, quiet: bool = False, total: int = CYCLES):
    # same seed everywhere: the noise draws are identical, so differences come from the error model alone
    return run_cycles(total, QUIET_HAND if quiet else DEFAULT_HAND, errors, seed=0, progress=False)


# ----------------------------------------------------------------------------- calibration
def test_error_free_sensor_calibrates_to_nominal_eq3():
    """Only quantisation (0.066 N/code) and the 0.02 N load cell remain: the fit is eq. (3)."""
    res = cycles(ZEROED, quiet=True)
    cal = res["calibration"]
    assert cal.slope == pytest.approx(NOMINAL.slope, rel=0.005)
    assert cal.intercept == pytest.approx(NOMINAL.intercept, abs=0.05)
    # rounding to a code is uniform within +-1/2 code: mean |error| ~ slope/4 (~0.017 N) plus the load
    # cell's 0.8*0.02 N; bound by half a code step plus the load-cell noise
    assert NOMINAL.slope == pytest.approx(0.0659, rel=1e-3)
    assert res["mean_error"].max() < 0.06
    assert res["mean_error"].max() < NOMINAL.slope / 2 + LOAD_CELL_NOISE


def test_calibration_fit_recovers_an_exact_line():
    codes = np.arange(150, 1900, 7, dtype=float)
    tensions = 0.0712 * codes - 10.4
    cal = SeaCalibration.fit(codes, tensions)
    assert cal.slope == pytest.approx(0.0712, rel=1e-12)
    assert cal.intercept == pytest.approx(-10.4, abs=1e-9)
    assert cal.code(cal.tension(1234.0)) == pytest.approx(1234.0, rel=1e-12)


def test_nominal_calibration_is_eq3():
    # T = 2 k (L_p V / V_ref - x_0): slope 2 k L_p LSB / V_ref, intercept -2 k x_0
    assert NOMINAL.slope == pytest.approx(2 * 5440.0 * 10e-3 * (4.096 / 2048) / 3.3, rel=1e-12)
    assert NOMINAL.intercept == pytest.approx(-2 * 5440.0 * 1e-3, rel=1e-12)


# ----------------------------------------------------------------------------- error sources
@pytest.mark.parametrize("source", ["friction", "nonlinearity", "misalignment"])
def test_each_error_source_alone_increases_the_error(source):
    base = cycles(ZEROED)["mean_error"].mean()
    alone = cycles(SeaErrorModel().scaled(**{source: True}))["mean_error"].mean()
    assert alone > base


def test_scaled_keeps_only_the_named_source():
    m = SeaErrorModel().scaled(friction=True)
    assert m.block_friction == SeaErrorModel().block_friction and m.friction_growth == 1.0
    assert (m.spring_nonlinearity, m.spring_relaxation, m.nonlinearity_drift, m.pot_bow, m.bow_growth) == (0,) * 5


def test_wear_makes_the_error_grow():
    res = cycles(SeaErrorModel(wear_cycles=5000.0), total=5000)
    first, last = res["mean_error"][:100].mean(), res["mean_error"][-100:].mean()
    assert last > first
    # and the paper's bounds hold over the (accelerated) test: mean < 1 N per cycle
    assert res["mean_error"].max() < 1.0


# ----------------------------------------------------------------------------- wiper position
def test_wiper_position_increases_with_tension_on_loading():
    e = SeaErrorModel()
    t = np.linspace(0.0, PEAK_TENSION, 2001)
    w = wiper_position(t, np.ones_like(t), np.zeros_like(t), SEA, SENSOR, e)
    assert np.all(np.diff(w) >= 0.0)
    # strictly once the springs carry more than the block friction (2 T > F_f)
    moving = t[1:] > e.block_friction / 2.0 + 1e-9
    assert np.all(np.diff(w)[moving] > 0.0)
    # below that the block has not left zero
    assert np.all(w[t <= e.block_friction / 2.0] == SENSOR.block_zero_position)


def test_error_free_wiper_follows_the_sliding_block():
    t = np.linspace(0.0, PEAK_TENSION, 501)
    for direction, cycle in ((1.0, 0.0), (-1.0, 0.0), (1.0, 40000.0)):
        w = wiper_position(t, np.full_like(t, direction), np.full_like(t, cycle), SEA, SENSOR, ZEROED)
        np.testing.assert_allclose(w, SENSOR.block_zero_position + t / (2 * SEA.k_sea), rtol=0, atol=1e-9)


def test_friction_makes_unloading_read_high():
    """Hysteresis: on the way down friction holds the block deeper (higher reading) than on the way up."""
    e = SeaErrorModel().scaled(friction=True)
    t = np.linspace(5.0, 40.0, 50)
    up = wiper_position(t, np.ones_like(t), np.zeros_like(t), SEA, SENSOR, e)
    down = wiper_position(t, -np.ones_like(t), np.zeros_like(t), SEA, SENSOR, e)
    # the spring force differs by 2 F_f between the directions: 2 * 0.8 N / (4 k_sea) = 74 nm of block travel.
    # rtol 1e-4: with e = 0 the code's quadratic root (regularised e = 1e-9) loses ~1e-5 to cancellation,
    # picometres against the 6.2 um of track per ADC code
    np.testing.assert_allclose(down - up, 2 * e.block_friction / (4 * SEA.k_sea), rtol=1e-4)
