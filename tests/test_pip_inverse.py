"""l_pip^-1 as a 5th-order polynomial (``policies.pip_inverse``, paper Section III-B, eq. (11))."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from hand_urdf.params import DEFAULT_HAND, FINGERS
from hand_urdf.tendon import l_pip
from policies.pip_inverse import ORDER, PipInverse

MIDDLE = DEFAULT_HAND.finger("middle")


@functools.lru_cache(maxsize=None)
def fitted(name="middle", order=ORDER):
    return PipInverse.fit(DEFAULT_HAND.finger(name), order=order)


def test_fit_is_fifth_order():
    assert ORDER == 5
    assert len(fitted().coefficients) == 6


@pytest.mark.parametrize("name", sorted(FINGERS))
def test_fit_error_is_below_0_2deg(name):
    inv = fitted(name)
    assert 0.0 < inv.max_error < np.radians(0.2)
    f = DEFAULT_HAND.finger(name)
    assert inv.l_max == pytest.approx(float(l_pip(f.pip_rom, f)), rel=1e-12)


@pytest.mark.parametrize("name", sorted(FINGERS))
def test_inverse_recovers_pip_angle_over_the_rom(name):
    f = DEFAULT_HAND.finger(name)
    inv = fitted(name)
    q2 = np.linspace(f.initial_angle, f.pip_rom, 50001)  # denser than the fit's 2001 samples
    err = np.abs(inv(l_pip(q2, f)) - (q2 - f.initial_angle))
    assert err.max() <= inv.max_error + 1e-12


def test_inverse_is_monotone_increasing_over_the_length_range():
    inv = fitted()
    length = np.linspace(0.0, inv.l_max, 20001)
    assert np.all(np.diff(inv(length)) > 0.0)


def test_inverse_clips_its_input_to_the_length_range():
    inv = fitted()
    assert inv(-1e-3) == inv(0.0)
    assert inv(inv.l_max + 5e-3) == inv(inv.l_max)
    np.testing.assert_array_equal(inv(np.array([-1.0, 0.0, inv.l_max, 1.0])),
                                  [inv(0.0), inv(0.0), inv(inv.l_max), inv(inv.l_max)])
    # the clipped ends are the RoM ends, within the fit error
    assert abs(inv(inv.l_max) - (MIDDLE.pip_rom - MIDDLE.initial_angle)) <= inv.max_error + 1e-12
    assert abs(inv(0.0)) <= inv.max_error + 1e-12


def test_third_order_fits_worse_than_fifth():
    assert len(fitted(order=3).coefficients) == 4
    assert fitted(order=3).max_error > fitted().max_error
