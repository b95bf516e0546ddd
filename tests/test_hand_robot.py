"""The Hand robot's thumb CMC worm drive and its device calibration (envs.hand)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.actuator import SeaCalibration
from envs.hand import DeviceCalibration, WormDrive
from hand_urdf.params import DEFAULT_HAND

T, M = DEFAULT_HAND.thumb, DEFAULT_HAND.motor


def test_worm_encoder_resolution_is_12_cpr_through_603_to_1():
    w = WormDrive(T, M, 1e-3)
    assert w.counts_per_rad == pytest.approx(12 * 603 / (2 * math.pi))  # 1151.6 counts/rad, 0.05 deg/count
    w.reset(math.radians(45.0))
    assert w.counts() == round(math.radians(45.0) * w.counts_per_rad)


def test_worm_reaches_its_speed_with_the_motor_time_constant_and_stalls_at_the_stops():
    dt = 1e-3
    w = WormDrive(T, M, dt)
    w.reset()
    for _ in range(10):  # one time constant
        w.step(1.0)
    assert w.speed == pytest.approx(T.cmc_speed * (1 - math.exp(-1.0)), rel=0.01)
    for _ in range(3000):
        w.step(1.0)
    assert w.angle == T.cmc_range[1] and w.speed == 0.0
    for _ in range(3000):
        w.step(-1.0)
    assert w.angle == T.cmc_range[0]


def test_worm_holds_inside_the_dead_band_it_is_not_back_drivable():
    w = WormDrive(T, M, 1e-3)
    w.reset(1.0)
    for _ in range(500):
        w.step(0.9 * M.deadband_duty)
    assert w.angle == 1.0


def test_device_calibration_converts_like_eq3_per_channel():
    cal = SeaCalibration.nominal(DEFAULT_HAND.sea, DEFAULT_HAND.sensor)
    dc = DeviceCalibration((cal.slope,) * 5, (cal.intercept,) * 5, M.excursion_per_count, 1151.6, T.cmc_range)
    codes = np.array([[0, 100, 500, 1000, 2047]])
    assert np.allclose(dc.tension(codes), [cal.tension(c) for c in codes[0]])
    assert dc.pairs[0] == (cal.slope, cal.intercept)
    assert dc.cmc_counts(dc.cmc_angle(1234)) == 1234
