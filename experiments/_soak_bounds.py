"""The soak's physical bounds (issue 12 item 6): how fast a tendon joint or an arm joint can turn, and the box
the scene's bodies must stay in. Each bound is derived from the hand's parameters, not fitted to a run.

**Tendon joints.** Flexion is driven only by the tendon, reeled in by the 380:1 gearmotor at most at its
no-load speed ``v0`` (Table I: 28.9 mm/s, +3 % with unit variation); extension is driven by the springs, but
the non-backdrivable gearbox pays the tendon out at most at ``v0`` too. With the tendon taut the joint rates
obey eq. (9)'s differential ``dl/dt = r1(q1) q1' + r2(q2) q2'``, so one joint alone turns at most at
``v0 / r_min``, with ``r_min`` the smallest moment arm ``dl/dq`` of the digit over its range of motion
(:mod:`hand_urdf.tendon`). The underactuated pair can exceed that (one joint runs back while the other runs
on: the PIP snap after a proximal contact) and a contact makes a short bounce, so the bound is
``TENDON_MARGIN x v0 / r_min``: a joint turning faster than that is not something the motor can do.

**Arm joints.** The arm servo limits every joint to 99 % of its URDF velocity (``envs.arm.JOINT_MARGIN``);
Bullet's velocity constraint lands up to 0.07 % above its target (``envs.arm``): the bound is the URDF limit
x ``ARM_MARGIN``.

**Scene box.** A bench's bodies live within a few centimetres of the fixture (finger ~0.1 m long, the 50 mm
cylinder beside it): box +-0.5 m. The RB5-850 reaches 0.85 m, the hand adds ~0.2 m: every body of the hand
envs stays within |x|, |y| <= 1.5 m, -0.1 <= z <= 2.0 m (the table plane at z = 0; an object that falls
through it or is flung away has left the scene).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from hand_urdf.params import DEFAULT_HAND, HandParams
from hand_urdf.tendon import mcp_moment_arm, pip_moment_arm, thumb_ip_moment_arm

TENDON_MARGIN = 3.0  # x the single-joint speed v0 / r_min (underactuated snap, contact bounce)
MOTOR_VARIATION = 1.03  # randomised units: no_load_speed x (1 +- 0.03) (envs.finger_bench.randomised_hand)
ARM_MARGIN = 1.01  # x the URDF velocity limit (the servo holds 99 %; Bullet lands <= 0.07 % above)
BENCH_BOX = ((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))  # m, the bench envs' world frame
HAND_BOX = ((-1.5, -1.5, -0.1), (1.5, 1.5, 2.0))  # m, the hand envs' world frame (arm base at the origin)


@dataclass(frozen=True)
class SoakBounds:
    """What a soak step must stay within.

    ``tendon_speed`` [rad/s]: the largest |q'| of a tendon joint (MCP, PIP, thumb IP); ``r_min`` [m/rad]
    the moment arm it comes from; ``arm_speed`` (6,) [rad/s] or None for the bench envs; ``box`` ((3,), (3,))
    [m] the scene box's lower and upper corners.
    """

    tendon_speed: float
    r_min: float
    arm_speed: Tuple[float, ...] | None
    box: Tuple[Tuple[float, float, float], Tuple[float, float, float]]


def smallest_moment_arm(hand: HandParams = DEFAULT_HAND, samples: int = 721) -> float:
    """The smallest tendon moment arm dl/dq [m/rad] of any digit's tendon joint over its range of motion
    (MCP and PIP of the four fingers, the thumb IP), sampled at ``samples`` angles per joint."""
    arms = []
    for f in hand.fingers:
        arms.append(np.min(np.abs(mcp_moment_arm(np.linspace(f.initial_angle, f.mcp_rom, samples), f))))
        arms.append(np.min(np.abs(pip_moment_arm(np.linspace(f.initial_angle, f.pip_rom, samples), f))))
    t = hand.thumb
    arms.append(np.min(np.abs(thumb_ip_moment_arm(np.linspace(t.initial_angle, t.ip_rom, samples), t))))
    return float(min(arms))


def soak_bounds(hand_env: bool, hand: HandParams = DEFAULT_HAND) -> SoakBounds:
    """The bounds of a bench env (``hand_env`` False) or of a hand-on-the-arm env (True)."""
    r_min = smallest_moment_arm(hand)
    v0 = hand.motor.no_load_speed * MOTOR_VARIATION
    arm_speed = None
    if hand_env:
        from hand_urdf.arm import DEFAULT_ARM  # the arm's joints (URDF velocity limits)
        arm_speed = tuple(float(j.velocity) * ARM_MARGIN for j in DEFAULT_ARM.joints)
    return SoakBounds(TENDON_MARGIN * v0 / r_min, r_min, arm_speed, HAND_BOX if hand_env else BENCH_BOX)


def inside_box(position, box) -> bool:
    """Whether ``position`` (3,) [m] is finite and inside ``box`` (corners (3,), (3,))."""
    lo, hi = box
    return all(math.isfinite(p) and l <= p <= h for p, l, h in zip(position, lo, hi))
