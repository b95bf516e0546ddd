"""Tendon routing l(q) and moment arms (paper eqs. (5)-(9)) against independent hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hand_urdf import (DEFAULT_HAND, DEG, FINGERS, check_routing, l_mcp, l_pip, l_thumb_ip, mcp_moment_arm,
                       pip_moment_arm, tendon_length, tendon_length_and_moment_arms, thumb_ip_moment_arm)

MIDDLE = FINGERS["middle"]
THUMB = DEFAULT_HAND.thumb


# ----------------------------------------------------------------------------- independent reference
def _rot(q, p):
    return (math.cos(q) * p[0] - math.sin(q) * p[1], math.sin(q) * p[0] + math.cos(q) * p[1])


def ref_bushing_knot_path(q, bushing, knot, r):
    """Eq. (5) path: straight tangent from the bushing to the knot plus the wrapped arc."""
    kx, ky = _rot(q, knot)
    big_l = math.hypot(kx - bushing[0], ky - bushing[1])
    alpha = math.atan2(ky - bushing[1], kx - bushing[0]) + math.asin(r / big_l)
    return math.sqrt(big_l ** 2 - r ** 2) + r * alpha


def ref_l_pip(q, finger):
    rt = finger.routing
    q0 = finger.initial_angle
    return (ref_bushing_knot_path(q0, rt.pip_bushing, rt.pip_knot, rt.bushing_radius)
            - ref_bushing_knot_path(q, rt.pip_bushing, rt.pip_knot, rt.bushing_radius))


def ref_l_pip_paper_form(q, finger):
    """The literal eq. (5): sqrt(Li^2 - r^2) - (sqrt(Lf^2 - r^2) + r*beta)."""
    rt = finger.routing
    r, b, k0 = rt.bushing_radius, rt.pip_bushing, rt.pip_knot

    def geom(qq):
        kx, ky = _rot(qq, k0)
        big_l = math.hypot(kx - b[0], ky - b[1])
        return big_l, math.atan2(ky - b[1], kx - b[0]) + math.asin(r / big_l)

    li, ai = geom(finger.initial_angle)
    lf, af = geom(q)
    return math.sqrt(li ** 2 - r ** 2) - (math.sqrt(lf ** 2 - r ** 2) + r * (af - ai))


def ref_mcp_geom(q, finger):
    rt = finger.routing
    a = rt.mcp_base_bushing
    bx, by = _rot(q, rt.mcp_phalanx_bushing)
    big_l = math.hypot(bx - a[0], by - a[1])
    psi = math.atan2(by - a[1], bx - a[0])
    phi = psi - math.asin(2.0 * rt.bushing_radius / big_l)
    return big_l, phi


def ref_l_mcp1(q, finger):
    r = finger.routing.bushing_radius
    q0 = finger.initial_angle
    li, phi_i = ref_mcp_geom(q0, finger)
    lf, phi = ref_mcp_geom(q, finger)
    beta = phi - phi_i
    theta = q - q0
    return math.sqrt(li ** 2 - 4 * r ** 2) - math.sqrt(lf ** 2 - 4 * r ** 2) + r * (2 * beta - theta)


def ref_l_mcp(q, finger):
    r = finger.routing.bushing_radius
    qc = finger.routing.mcp_switch_angle
    if q < qc:
        return ref_l_mcp1(q, finger)
    lc, _ = ref_mcp_geom(qc, finger)
    lq, _ = ref_mcp_geom(q, finger)
    return ref_l_mcp1(qc, finger) + lc - lq - r * (q - qc)


def ref_l_thumb(q, thumb):
    rt = thumb.routing
    return (ref_bushing_knot_path(thumb.initial_angle, rt.ip_bushing, rt.ip_knot, rt.bushing_radius)
            - ref_bushing_knot_path(q, rt.ip_bushing, rt.ip_knot, rt.bushing_radius))


# ----------------------------------------------------------------------------- lengths
@pytest.mark.parametrize("finger", list(FINGERS.values()), ids=list(FINGERS))
@pytest.mark.parametrize("q_deg", [15, 30, 49, 51, 59, 61, 70, 90])
def test_l_mcp_matches_hand_computed_eqs_6_to_8(finger, q_deg):
    q = q_deg * DEG
    assert l_mcp(q, finger) == pytest.approx(ref_l_mcp(q, finger), abs=1e-12)


@pytest.mark.parametrize("finger", list(FINGERS.values()), ids=list(FINGERS))
@pytest.mark.parametrize("q_deg", [15, 40, 70, 100])
def test_l_pip_matches_hand_computed_eq_5(finger, q_deg):
    q = q_deg * DEG
    assert l_pip(q, finger) == pytest.approx(ref_l_pip(q, finger), abs=1e-12)
    assert l_pip(q, finger) == pytest.approx(ref_l_pip_paper_form(q, finger), abs=1e-12)


@pytest.mark.parametrize("q_deg", [10, 30, 55, 77])
def test_l_thumb_ip_matches_hand_computed_eq_5(q_deg):
    q = q_deg * DEG
    assert l_thumb_ip(q, THUMB) == pytest.approx(ref_l_thumb(q, THUMB), abs=1e-12)


@pytest.mark.parametrize("q1_deg,q2_deg", [(15, 15), (30, 40), (49, 70), (51, 100), (90, 100), (70, 15)])
def test_tendon_length_is_sum_of_hand_computed_joint_terms(q1_deg, q2_deg):
    q1, q2 = q1_deg * DEG, q2_deg * DEG
    ref = ref_l_mcp(q1, MIDDLE) + ref_l_pip(q2, MIDDLE)
    assert tendon_length(q1, q2, MIDDLE) == pytest.approx(ref, abs=1e-12)


def test_tendon_length_zero_at_initial_angles():
    for f in FINGERS.values():
        assert tendon_length(f.initial_angle, f.initial_angle, f) == pytest.approx(0.0, abs=1e-15)
    assert l_thumb_ip(THUMB.initial_angle, THUMB) == pytest.approx(0.0, abs=1e-15)


def test_full_flexion_tendon_length_fits_the_closing_time():
    """The full stroke l(90, 100 deg) (25.3 mm for this routing) must be reelable within the paper's 1.3 s
    closing time at the 28.9 mm/s no-load speed (37.6 mm), leaving room for the SEA stretch."""
    l_full = tendon_length(90 * DEG, 100 * DEG, MIDDLE)
    ref = ref_l_mcp(90 * DEG, MIDDLE) + ref_l_pip(100 * DEG, MIDDLE)
    assert abs(l_full - ref) < 1e-12
    assert abs(ref - 25.33e-3) < 0.01e-3  # this routing's full-stroke value
    assert l_full < 1.3 * 28.9e-3 - 5e-3  # 5 mm of SEA stretch at the ~23 N closing tension


# ----------------------------------------------------------------------------- moment arms
QC = MIDDLE.routing.mcp_switch_angle
H = 1e-6  # central-difference step [rad], well inside the 1e-4 rad exclusion around theta_c


def _central(fn, q):
    return (fn(q + H) - fn(q - H)) / (2 * H)


@settings(max_examples=200, deadline=None)
@given(q=st.floats(min_value=15 * DEG, max_value=90 * DEG), name=st.sampled_from(sorted(FINGERS)))
def test_mcp_moment_arm_matches_central_difference(q, name):
    finger = FINGERS[name]
    assume(abs(q - finger.routing.mcp_switch_angle) > 1e-4)
    fd = _central(lambda x: l_mcp(x, finger), q)
    assert mcp_moment_arm(q, finger) == pytest.approx(fd, rel=1e-6)


@settings(max_examples=200, deadline=None)
@given(q=st.floats(min_value=15 * DEG, max_value=100 * DEG), name=st.sampled_from(sorted(FINGERS)))
def test_pip_moment_arm_matches_central_difference(q, name):
    finger = FINGERS[name]
    fd = _central(lambda x: l_pip(x, finger), q)
    assert pip_moment_arm(q, finger) == pytest.approx(fd, rel=1e-6)


@settings(max_examples=100, deadline=None)
@given(q=st.floats(min_value=10 * DEG, max_value=77 * DEG))
def test_thumb_ip_moment_arm_matches_central_difference(q):
    fd = _central(lambda x: l_thumb_ip(x, THUMB), q)
    assert thumb_ip_moment_arm(q, THUMB) == pytest.approx(fd, rel=1e-6)


@settings(max_examples=100, deadline=None)
@given(q=st.floats(min_value=15 * DEG, max_value=90 * DEG))
def test_mcp_moment_arm_matches_hand_computed_difference(q):
    """The analytic arm also agrees with the derivative of the *independent* reference formula."""
    assume(abs(q - QC) > 1e-4)
    fd = _central(lambda x: ref_l_mcp(x, MIDDLE), q)
    assert mcp_moment_arm(q, MIDDLE) == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize("finger", list(FINGERS.values()), ids=list(FINGERS))
def test_l_mcp_and_moment_arm_continuous_at_switch_angle(finger):
    """theta_c is placed where the crossed and one-sided routings have equal moment arms (params), so the
    tendon hands over between the branches without a torque step."""
    qc = finger.routing.mcp_switch_angle
    eps = 1e-9
    assert abs(l_mcp(qc + eps, finger) - l_mcp(qc - eps, finger)) < 1e-8
    assert abs(mcp_moment_arm(qc + eps, finger) - mcp_moment_arm(qc - eps, finger)) < 1e-6
    # the two branches really differ away from theta_c (the switch is not a no-op)
    far = qc + 10 * DEG
    h = 1e-6
    crossed_arm = (ref_l_mcp1(far + h, finger) - ref_l_mcp1(far - h, finger)) / (2 * h)
    assert abs(mcp_moment_arm(far, finger) - crossed_arm) > 1e-4


@pytest.mark.parametrize("finger", list(FINGERS.values()), ids=list(FINGERS))
def test_tendon_length_strictly_increasing_with_positive_moment_arms(finger):
    q1 = np.linspace(15 * DEG, 90 * DEG, 2001)
    q2 = np.linspace(15 * DEG, 100 * DEG, 2001)
    assert np.all(np.diff(l_mcp(q1, finger)) > 0)
    assert np.all(np.diff(l_pip(q2, finger)) > 0)
    assert np.all(mcp_moment_arm(q1, finger) > 0)
    assert np.all(pip_moment_arm(q2, finger) > 0)
    check_routing(finger)  # raises ValueError when invalid


def test_thumb_ip_length_strictly_increasing_with_positive_moment_arm():
    q = np.linspace(10 * DEG, 77 * DEG, 2001)
    assert np.all(np.diff(l_thumb_ip(q, THUMB)) > 0)
    assert np.all(thumb_ip_moment_arm(q, THUMB) > 0)


def test_check_routing_rejects_an_extensor_routing():
    """A routing whose PIP knot sits on the dorsal side makes l decrease: check_routing must say so."""
    import dataclasses
    bad_rt = dataclasses.replace(MIDDLE.routing, pip_bushing=(-10.8e-3, -3.6e-3), pip_knot=(10.8e-3, -3.6e-3))
    bad = dataclasses.replace(MIDDLE, routing=bad_rt)
    assert np.any(pip_moment_arm(np.linspace(15 * DEG, 100 * DEG, 50), bad) <= 0)
    with pytest.raises(ValueError):
        check_routing(bad)


# ----------------------------------------------------------------------------- API consistency
@settings(max_examples=100, deadline=None)
@given(q1=st.floats(min_value=15 * DEG, max_value=90 * DEG), q2=st.floats(min_value=15 * DEG, max_value=100 * DEG))
def test_tendon_length_and_moment_arms_equals_separate_calls(q1, q2):
    l, m1, m2 = tendon_length_and_moment_arms(q1, q2, MIDDLE)
    assert l == pytest.approx(tendon_length(q1, q2, MIDDLE), abs=1e-15)
    assert m1 == pytest.approx(mcp_moment_arm(q1, MIDDLE), abs=1e-15)
    assert m2 == pytest.approx(pip_moment_arm(q2, MIDDLE), abs=1e-15)


def test_numpy_array_input_matches_loop_over_floats():
    q1 = np.linspace(15 * DEG, 90 * DEG, 37)
    q1 = np.append(q1, [QC, QC - 1e-6, QC + 1e-6])
    q2 = np.linspace(15 * DEG, 100 * DEG, q1.size)
    qt = np.linspace(10 * DEG, 77 * DEG, q1.size)
    cases = [
        (l_mcp(q1, MIDDLE), [l_mcp(float(x), MIDDLE) for x in q1]),
        (mcp_moment_arm(q1, MIDDLE), [mcp_moment_arm(float(x), MIDDLE) for x in q1]),
        (l_pip(q2, MIDDLE), [l_pip(float(x), MIDDLE) for x in q2]),
        (pip_moment_arm(q2, MIDDLE), [pip_moment_arm(float(x), MIDDLE) for x in q2]),
        (tendon_length(q1, q2, MIDDLE), [tendon_length(float(a), float(b), MIDDLE) for a, b in zip(q1, q2)]),
        (l_thumb_ip(qt, THUMB), [l_thumb_ip(float(x), THUMB) for x in qt]),
        (thumb_ip_moment_arm(qt, THUMB), [thumb_ip_moment_arm(float(x), THUMB) for x in qt]),
    ]
    for arr, loop in cases:
        assert isinstance(arr, np.ndarray) and arr.shape == q1.shape
        np.testing.assert_allclose(arr, np.array(loop), rtol=0, atol=1e-15)
