"""FingerBench's cheaper ``env.step`` (issue 12 item 7) gives what the general code gives: the action fast
paths (``envs.options.check_action``'s and ``envs.finger_bench._duty``) against ``check_action``'s general
path, and the step's cached reads (channel rows, eq. (3) inlined, the rigid contact sum with pybullet's own
function) against the :class:`~envs.tendon_bank.ChannelView` properties and
:meth:`~envs.objects.CylinderObject.contact_forces` they replace, at every tick of a closing-opening run."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.finger_bench import _duty
from envs.options import check_action

IN_RANGE = [np.array([v], dtype=dt) for dt in (np.float32, np.float64)
            for v in (0.0, -0.0, 1.0, -1.0, 0.3, -0.7, 1e-30)]
OTHERS = [np.array([1.5], np.float32), np.array([-2.0]), np.array([np.nan]), np.array([np.inf], np.float32),
          np.array([0.25], np.float16), np.array([1], np.int64), [0.5], (0.2,), 0.5, None, np.array([True]),
          np.array(["a"]), np.array([[0.5]]), np.array([0.5, 0.5]), np.array([])]


def _outcome(f, action):
    """(dtype, shape, bytes) of the result, or the error's (type, message)."""
    try:
        r = f(action)
    except (ValueError, TypeError) as err:
        return type(err).__name__, str(err)
    return (r.dtype.str, r.shape, r.tobytes()) if isinstance(r, np.ndarray) else (type(r).__name__, repr(r))


@pytest.mark.parametrize("action", IN_RANGE + OTHERS, ids=repr)
def test_check_action_fast_path_is_the_general_path(action) -> None:
    """An ndarray takes the fast path; the same values as a list (or an object array) take the general one:
    identical float64 bytes (-0.0 kept, in-range values unclipped), or the identical error."""
    shape = np.shape(action) if isinstance(action, np.ndarray) and np.ndim(action) == 1 else (1,)
    names = tuple(f"e{i}" for i in range(int(np.prod(shape))))
    fast = _outcome(lambda a: check_action(a, shape, names), action)
    general = _outcome(lambda a: check_action(np.asarray(a, dtype=object).tolist()
                                              if isinstance(a, np.ndarray) and a.dtype.kind == "f" else a, shape, names),
                       action)
    assert fast == general


@pytest.mark.parametrize("action", IN_RANGE + OTHERS, ids=repr)
def test_duty_is_check_action(action) -> None:
    """FingerBench's duty read: the float (bit for bit, sign of zero included) or the error check_action gives."""
    ref = _outcome(lambda a: float(check_action(a, (1,), ("motor duty",))[0]), action)
    got = _outcome(_duty, action)
    assert got == ref
    if got[0] == "float":
        assert math.copysign(1.0, float(got[1])) == math.copysign(1.0, float(ref[1]))


@pytest.mark.parametrize("kwargs", [{}, {"finger": "thumb", "obj": "distal_only"}], ids=["adaptive", "thumb"])
def test_step_reads_are_the_channel_view(kwargs) -> None:
    """Every tick of a closing (full duty, into contact on the rigid cylinder) then opening run: the info's
    state and the observation are the ChannelView's properties and eq. (3)/the encoder of its calibration; the
    contact forces are CylinderObject.contact_forces' (same points, same order: equal floats)."""
    env_id = "TendonHand/FingerBenchAdaptive-v1" if not kwargs else "TendonHand/FingerBench-v1"
    env = gym.make(env_id, **kwargs)
    env.reset(seed=2)
    u = env.unwrapped
    m = u.module
    touched = 0
    for k in range(900):
        obs, _, _, _, info = env.step(np.array([1.0 if k < 700 else -1.0], dtype=np.float32))
        q = m.q
        assert (info["q_mcp"], info["q_pip"], info["pad_compression"]) == (q[0], q[1], q[2])
        assert (info["tension"], info["tension_spring"], info["excursion"], info["tendon_length"]) == \
            (m.tension, m.elastic_tension, m.motor.excursion, m.tendon_length)
        assert type(info["adc_code"]) is int and type(info["encoder_count"]) is int
        expected = np.array([m.measured_tension(info["adc_code"]), m.measured_excursion(info["encoder_count"])],
                            dtype=np.float32)
        assert obs.tobytes() == expected.tobytes()
        prox, dist = u.object.contact_forces(u.finger_body, u._proximal_link, m.distal_links)
        assert (info["force_proximal"], info["force_distal"]) == (prox, dist)
        touched += info["contact_distal"]
    env.close()
    assert touched > 0  # the run reached the cylinder: the contact sum was compared on real contacts
