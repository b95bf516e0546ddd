"""The hand's single parameter source (paper Table I plus every geometric choice the paper leaves open).

Everything that describes the hardware lives here, as frozen dataclasses in SI units (m, rad, kg, N,
N/m, N*m/rad, s). The paper's units appear only in field names that say so (``*_deg``) and in the
rationale comments. Each field the paper does not give carries a one-line rationale: these values are
*ours*, chosen so that the simulated PSF module reproduces the paper's measured behaviour (closing time
1.3 s, late-PIP sequence, contact angles of Table III, loading slopes); ``DESIGN.md`` lists the targets.

Geometry convention (used by :mod:`hand_urdf.tendon` and the URDF builder): each phalanx has a planar
frame (u, v) with u along the phalanx toward the fingertip and v toward the palmar side; a joint at
absolute angle q rotates the child frame by +q (flexion turns u toward v). In 3-D link frames u = +x,
v = -z and the joint axis is +y. Absolute joint angles q are what PyBullet reports; the paper's
theta = q - q_init (Table II "initial offsets").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Tuple

DEG = math.pi / 180.0
GRAVITY = 9.81  # m/s^2

Vec2 = Tuple[float, float]


@dataclass(frozen=True)
class SeaParams:
    """MPC-SEA spring stage (paper Section II-A, eqs. (1)-(3))."""

    # Table I: 5.44 N/mm. Four parallel springs behind a 2:1 moving pulley: the tendon sees
    # T = 2*k*dx_sb with dx_sb = (x - l)/2, i.e. T = k*(x - l) (energy eq. (4)).
    k_sea: float = 5440.0
    # x_sb,max of eq. (12): 4.6 mm of sliding-block travel = 50.0 N of tendon tension, just above the
    # 49 N stall so that the motor, not the end stop, limits the tension in normal use.
    sliding_block_travel: float = 4.6e-3
    # Stiffness once the block bottoms out (housing); 20x k_sea keeps 1 kHz stepping stable.
    end_stop_stiffness: float = 20 * 5440.0
    # Tendon compliance between the sliding block and the knot (0.9 mm PU cable over ~0.2 m, routing
    # bushings, finger structure): in series with the springs, invisible to the potentiometer. With the
    # pad it sets the rigid loading slopes of Table III (4.26 adaptive, 4.27 distal-only); the pad alone
    # cannot, because the distal-only tip force is only ~0.12 N per N of tension (see FingertipPad).
    cable_stiffness: float = 30000.0
    # Viscous friction of the sliding block in its bushings, lumped across the SEA stretch: the cable
    # carries the springs' force plus c * ds/dt while the potentiometer reads the springs only. Chosen by
    # `python -m experiments.sea_damping`: at 30 N*s/m the reading lags the cable by <= 0.87 N while loading
    # a rigid object at full speed (40 N*s/m: 1.11 N; the paper's cyclic test finds < 0.9 N), and the
    # ringing when the MCP leaves its stop stays inside the detector's blanking (RMSE after it 0.10 N,
    # R_prox 0.4 N); below ~20 N*s/m the break-away overshoot grows past 0.6 N.
    block_damping: float = 30.0  # N*s/m

    @property
    def tendon_stiffness(self) -> float:
        """Series stiffness of springs and cable seen by the tendon [N/m] (dT/d(x - l))."""
        return 1.0 / (1.0 / self.k_sea + 1.0 / self.cable_stiffness)

    @property
    def max_tension(self) -> float:
        """Tension [N] at which the sliding block reaches its travel limit."""
        return 2.0 * self.k_sea * self.sliding_block_travel


@dataclass(frozen=True)
class MotorParams:
    """380:1 micro metal gearmotor with 12 CPR magnetic encoder, on the SEA spool."""

    gear_ratio: float = 380.0  # paper Section II-A
    encoder_cpr: int = 12  # counts per motor revolution (both edges of both channels)
    # 28.9 mm/s at ~84 rpm no-load output speed of a 380:1 micro gearmotor -> 3.3 mm spool radius.
    spool_radius: float = 3.3e-3
    no_load_speed: float = 28.9e-3  # Table I, tendon speed [m/s] at full duty, no load
    stall_tension: float = 49.0  # Table I max tension [N], taken as the stall end of the speed-torque line
    # Rotor + reflected inertia: a micro gearmotor reaches speed in ~10 ms (mechanical time constant).
    time_constant: float = 0.010
    # Below this |duty| the motor does not overcome cogging/gear friction (typical 3 % PWM dead band).
    deadband_duty: float = 0.03
    # Spool end stops [m]: cable fully paid out / fully wound (the finger needs ~23 mm + SEA stretch).
    excursion_range: Tuple[float, float] = (-10.0e-3, 45.0e-3)

    @property
    def excursion_per_count(self) -> float:
        """Tendon excursion [m] per encoder count (about 4.5 um)."""
        return 2.0 * math.pi * self.spool_radius / (self.gear_ratio * self.encoder_cpr)


@dataclass(frozen=True)
class TensionSensorParams:
    """Film potentiometer on the sliding block, read by an ADS1015 (eqs. (1)-(3))."""

    pot_length: float = 10.0e-3  # L_p: a 10 mm active track covers the 4.6 mm block travel with margin
    block_zero_position: float = 1.0e-3  # x_0: plunger sits 1 mm into the track at zero tension
    v_ref: float = 3.3  # paper Section II-C
    # ADS1015 PGA +-4.096 V: the smallest range that still covers V_ref = 3.3 V (2 mV/LSB); single-ended
    # inputs use only the positive codes 0..2047.
    adc_full_scale: float = 4.096
    adc_bits: int = 12
    adc_noise_lsb: float = 0.5  # rms input-referred noise incl. wiper noise (0.3-1 LSB typical)

    @property
    def adc_lsb(self) -> float:
        """Volts per ADC code."""
        return self.adc_full_scale / 2 ** (self.adc_bits - 1)

    @property
    def adc_max_code(self) -> int:
        """Largest single-ended code (positive full scale)."""
        return 2 ** (self.adc_bits - 1) - 1


@dataclass(frozen=True)
class JointSpringParams:
    """Two torsional extension springs per joint (Table I's "finger joint stiffness").

    Table I's 0.86 N*mm/deg is read as the stiffness of the *joint* (its two springs together, 0.43 each):
    eq. (4) writes the pair as 2 * 1/2 * k, Table I names the joint. The per-spring reading (1.72 per joint)
    needs an MCP moment arm >= 25 mm for the MCP to leave its 36 deg preload at the 2.5 N preload of the
    disturbance experiment (break-away ~ k * 36 deg / r_mcp); the joint reading needs >= 12.4 mm, and
    together with the late-PIP onset at MCP ~58 deg (r_mcp / r_pip ~ 2.5) it reproduces the paper's
    figures with a moment arm that fits the hand (``docs/design_notes.md``).
    """

    stiffness_per_spring: float = 0.43e-3 / DEG  # 0.43 N*mm/deg = 0.0246 N*m/rad
    springs_per_joint: int = 2

    @property
    def joint_stiffness(self) -> float:
        """Total spring stiffness of one joint [N*m/rad] (Table I: 0.86 N*mm/deg)."""
        return self.springs_per_joint * self.stiffness_per_spring


@dataclass(frozen=True)
class SpringPreload:
    """Preload angles of the MCP and PIP springs (paper Section IV-C)."""

    name: str
    mcp_deg: float
    pip_deg: float

    @property
    def mcp(self) -> float:
        return self.mcp_deg * DEG

    @property
    def pip(self) -> float:
        return self.pip_deg * DEG


LATE_PIP = SpringPreload("late_pip", 36.0, 32.0)  # the paper's final design
EARLY_PIP = SpringPreload("early_pip", 28.0, 12.0)
PRELOADS = {p.name: p for p in (LATE_PIP, EARLY_PIP)}


@dataclass(frozen=True)
class FingerRouting:
    """Tendon routing of a 2nd-5th finger (eqs. (5)-(8), Fig. 5): a taut cable over three bushings.

    Positions are (u, v) [m] relative to the joint axis of the body they sit on (palm guide and bushing A:
    the metacarpal, MCP axis; bushing B: the proximal phalanx, MCP axis; bushing C: the proximal phalanx,
    PIP axis; knot: the distal phalanx, PIP axis). The cable wraps every bushing on the side facing the
    joint axis (:mod:`hand_urdf.tendon`); theta_c follows from the geometry (:func:`switch_angle`).
    Values from ``python -m experiments.routing_search`` (see ``docs/design_notes.md``).
    """

    bushing_radius: float = 1.57e-3  # r: ~3.1 mm OD oilless bushing on a 1.5 mm pin
    # E: the exit of the palm's cable channel from the SEA, 40 mm behind the MCP and 19 mm palmar of its
    # axis, inside the 30 mm palm (the MCP axes sit near the palm's dorsal face)
    palm_guide: Vec2 = (-39.62e-3, 18.98e-3)
    # A: on the metacarpal head's palmar side, 13.7 mm behind the MCP axis; B: on a boss under the
    # proximal phalanx's base, 6.5 mm proud of its palmar face (where a human finger has its A1 pulley).
    # They hold the cable 16-17 mm palmar of the MCP axis near extension, so the MCP leaves its 36 deg
    # preload at ~1.9 N; the cable leaves A at theta_c = 66.0 deg (then runs E-B-C)
    mcp_base_bushing: Vec2 = (-13.72e-3, 17.50e-3)
    mcp_phalanx_bushing: Vec2 = (11.99e-3, 14.53e-3)
    # C: inside the proximal phalanx, 5.0 mm before the PIP axis, 6.8 mm palmar (its face is at 8 mm)
    pip_bushing: Vec2 = (-5.01e-3, 6.78e-3)
    # K: the knot just past the PIP inside the distal phalanx: PIP moment arm 4.7-6.9 mm, ~1/2.7 of the
    # MCP's at the adaptive contact, which keeps the proximal phalanx on a grasped object up to 40 N
    pip_knot: Vec2 = (5.86e-3, 3.56e-3)


@dataclass(frozen=True)
class ThumbRouting:
    """Thumb IP routing: the cable comes from its SEA over an idler (guide point) to one bushing and a
    knot, the eq. (5) form; positions relative to the IP axis (guide and bushing on the metacarpal, knot
    on the distal phalanx). Values from ``python -m experiments.thumb_routing_search``: break-away 1.86 N
    with the 17 deg preload, moment arm 7.9-10.1 mm, closing 0.51 s (the fingers' 1.3 s would need a
    ~26 mm mean arm, 1.5x the thumb's thickness; see that script's docstring)."""

    bushing_radius: float = 1.57e-3  # the fingers' bushing (~3.1 mm OD oilless bushing on a 1.5 mm pin)
    # G: the cable leaves the idler 30 mm behind the IP axis, 3 mm palmar of the metacarpal's mid-plane,
    # so it arrives at the bushing already heading palmward (wrap >= 3.5 deg from the 10 deg stop on)
    ip_guide: Vec2 = (-30.0e-3, 5.5e-3)
    # B: on the palmar face (v = 17/2 mm) of the metacarpal head, 8 mm behind the IP axis: the largest
    # arm the thumb carries without the flexed cable bowstringing outside its palmar face (<= 10.1 mm)
    ip_bushing: Vec2 = (-8.0e-3, 8.5e-3)
    # K: 28 mm along the 38 mm distal phalanx, 2 mm inside its palmar face (under the pad): the far knot
    # keeps the arm rising with flexion (7.9 -> 10.1 mm), so the holding tension rises monotonically
    ip_knot: Vec2 = (28.0e-3, 6.5e-3)


@dataclass(frozen=True)
class FingerParams:
    """One 2nd-5th finger (PSF module): two phalanges, two joints."""

    name: str
    proximal_length: float  # MCP axis to PIP axis [m]
    distal_length: float  # PIP axis to fingertip [m]
    proximal_mass: float  # [kg]
    distal_mass: float  # [kg], without the silicone pad
    width: float = 18.0e-3  # lateral size of a phalanx (fits the 17.6 mm thick SEA pitch)
    thickness: float = 16.0e-3  # dorso-palmar size; joint axes sit at mid-thickness
    initial_angle: float = 15.0 * DEG  # Table I; held by the extension stop
    mcp_rom: float = 90.0 * DEG  # Table I, absolute upper limit
    pip_rom: float = 100.0 * DEG  # Table I
    # Oilless-bushing joint damping (small: the SEA's block damping takes the tendon-finger mode; joint
    # damping adds c*qdot/(dl/dq) of tension whenever the finger moves, which the quasi-static model omits).
    mcp_damping: float = 1.0e-3  # N*m*s/rad
    pip_damping: float = 2.0e-4
    routing: FingerRouting = field(default_factory=FingerRouting)

    @property
    def length(self) -> float:
        return self.proximal_length + self.distal_length


@dataclass(frozen=True)
class FingertipPad:
    """Silicone (KE-1300T) fingertip pad: a lumped normal compliance on the distal phalanx.

    The paper puts the rigid loading slope's shortfall from k_sea (4.26 vs 5.44 N/mm) down to this pad.
    Its tendon-side effect scales with (contact force / tension)^2: ~0.1 in the adaptive grasp but ~0.014
    in the distal-only one, so a pad soft enough to explain the distal-only shortfall alone (~270 N/m)
    would need 17 mm of compression; the remaining compliance sits in the cable (SeaParams).
    """

    thickness: float = 2.5e-3
    start_fraction: float = 0.3  # the pad covers the distal phalanx from 30 % of its length to the tip
    # 2.5 mm of Shore-40A silicone under a line contact would be stiffer still; 5 N/mm is what the
    # explicit 1 kHz spring keeps stable with margin (8 N/mm diverged: with the 9 g distal phalanx the
    # pad's reduced mass is ~3 g, omega*dt ~ 1.7).
    stiffness: float = 5000.0  # N/m
    damping: float = 1.0  # N*s/m
    travel: float = 2.2e-3  # compression before the pad bottoms on the phalanx
    mass: float = 4.0e-3
    lateral_friction: float = 1.2  # silicone on PA12/TPU
    phalanx_friction: float = 0.5  # printed phalanx surface


@dataclass(frozen=True)
class ThumbParams:
    """Thumb: CMC rotation (603:1 worm gear, position-controlled) and one IP flexion joint."""

    metacarpal_length: float = 45.0e-3
    distal_length: float = 38.0e-3
    metacarpal_mass: float = 14.0e-3
    distal_mass: float = 10.5e-3
    width: float = 19.0e-3
    thickness: float = 17.0e-3
    initial_angle: float = 10.0 * DEG  # Table I thumb IP initial angle
    ip_rom: float = 77.0 * DEG  # Table I
    # ours: break-away k_joint * 17 deg / r_ip(10 deg) = 1.86 N <= 2 N, so a thumb preloaded to the
    # fingers' 2.5 N is off its stop and senses forced flexion and extension; still > 1 N to hold it open
    ip_preload_deg: float = 17.0
    ip_damping: float = 8.0e-4
    cmc_range: Tuple[float, float] = (0.0, 100.0 * DEG)  # opposition rotation range
    cmc_worm_ratio: float = 603.0  # paper Section II-B
    cmc_speed: float = 1.2  # rad/s output speed of the worm-gear motor (ours)
    routing: ThumbRouting = field(default_factory=ThumbRouting)


# 2nd-5th fingers share one design with slightly different lengths (paper Section II-B). The middle
# finger is Table I's 98.5 mm; the others follow human proportions. Masses scale with length so that
# the middle finger weighs 28.6 g (Table I) including its pad.
def _finger(name: str, proximal: float, distal: float) -> FingerParams:
    pad = FingertipPad().mass
    total = 28.6e-3 * (proximal + distal) / 98.5e-3
    return FingerParams(
        name=name,
        proximal_length=proximal,
        distal_length=distal,
        proximal_mass=total * proximal / (proximal + distal),
        distal_mass=total * distal / (proximal + distal) - pad,
    )


INDEX = _finger("index", 50.0e-3, 44.0e-3)
MIDDLE = _finger("middle", 52.0e-3, 46.5e-3)
RING = _finger("ring", 50.5e-3, 45.0e-3)
LITTLE = _finger("little", 44.0e-3, 39.5e-3)
FINGERS = {f.name: f for f in (INDEX, MIDDLE, RING, LITTLE)}


@dataclass(frozen=True)
class PalmParams:
    """Palm housing with the six SEAs; sized so that hand length is 213.5 mm (Table I)."""

    length: float = 115.0e-3  # wrist to middle-finger MCP axis: 115 + 98.5 = 213.5 mm
    width: float = 88.0e-3
    thickness: float = 30.0e-3
    finger_pitch: float = 21.0e-3  # lateral spacing of the finger MCPs
    # MCP axis positions (x forward, y lateral, z dorsal) in the palm frame, index to little.
    mcp_x: Tuple[float, float, float, float] = (111.0e-3, 115.0e-3, 112.0e-3, 106.0e-3)
    # The thumb's mount (issue 9 item 2; read by hand_urdf.kinematics.thumb_mount and the URDF builder). The
    # paper's Fig. 3b shows a worm-driven CMC rotation at the thumb's base and one IP flexion joint, and no
    # dimensions; these four values are ours, from a search over them (scripted, not in the repository)
    # scored by what tests/test_thumb_opposition.py checks: pad-to-pad pinch with the index and middle,
    # opposed power grasps of the library's 50/70 mm cylinders and 50/65/80 mm spheres, the thumb clear of
    # palm and fingers at CMC 0. The thumb IP channel (ThumbParams) is untouched.
    # CMC joint origin: on the palm's radial side, 5 mm into its palmar half, 80 mm from the wrist (31 mm
    # behind the index MCP, 4.5 mm radial of its mid-plane): the thumb has no MCP joint, so its base sits
    # where a human thumb's metacarpal head is when opposed; 36 mm (not the 44 mm palm edge) keeps the
    # pinch reach, and 31 mm behind the MCP keeps the metacarpal clear of the index flexed to 90 deg.
    thumb_base: Tuple[float, float, float] = (80.00e-3, 36.00e-3, -9.70e-3)
    # Metacarpal frame at CMC 0 (URDF roll-pitch-yaw, deg): the thumb points forward-radially (yaw 67 deg)
    # and down out of the palm (pitch 36 deg), rolled so that its pad (-z) faces the radial side: at CMC 0
    # the thumb lies beside the index, clear of every finger over its full flexion (open thumb).
    thumb_mount_rpy_deg: Tuple[float, float, float] = (-130.85, 36.40, 67.22)
    # CMC axis (palm frame, unit): along the palm's long axis (toward the wrist, 9.9 deg radial) tilted 30.9 deg
    # palmar. Turning 0 -> 100 deg swings the thumb from beside the index under the fingers (the previous axis,
    # along the metacarpal, turned the thumb about itself and moved its tip dorsally).
    thumb_cmc_axis: Tuple[float, float, float] = (-0.8450, 0.1470, -0.5142)
    # CMC axis to IP axis in the hand (the bench module keeps ThumbParams.metacarpal_length, 45 mm): the human
    # thumb's metacarpal + proximal phalanx (~46 + 32 mm) is what this one link stands for; 62.3 mm with the
    # 38 mm distal phalanx makes a 100 mm thumb, ~47 % of the 213.5 mm hand (human ~ 0.45-0.5).
    thumb_metacarpal_length: float = 62.30e-3
    hand_mass: float = 0.513  # Table I total, the palm link takes what the digits do not


@dataclass(frozen=True)
class HandParams:
    """The whole hand: everything the simulator and the models read."""

    sea: SeaParams = field(default_factory=SeaParams)
    motor: MotorParams = field(default_factory=MotorParams)
    sensor: TensionSensorParams = field(default_factory=TensionSensorParams)
    springs: JointSpringParams = field(default_factory=JointSpringParams)
    pad: FingertipPad = field(default_factory=FingertipPad)
    fingers: Tuple[FingerParams, ...] = (INDEX, MIDDLE, RING, LITTLE)
    thumb: ThumbParams = field(default_factory=ThumbParams)
    palm: PalmParams = field(default_factory=PalmParams)
    control_rate_hz: float = 1000.0  # Teensy loop (paper Section II-C)

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate_hz

    def finger(self, name: str) -> FingerParams:
        for f in self.fingers:
            if f.name == name:
                return f
        raise ValueError(f"finger must be one of {[f.name for f in self.fingers]}, got {name!r}")


DEFAULT_HAND = HandParams()


def preload(name: str) -> SpringPreload:
    """Look up a preload by name (``late_pip`` or ``early_pip``)."""
    try:
        return PRELOADS[name]
    except KeyError:
        raise ValueError(f"preload must be one of {sorted(PRELOADS)}, got {name!r}") from None


def phalanx_masses(finger: FingerParams, pad: FingertipPad) -> Tuple[Tuple[int, float, Vec2], ...]:
    """Point masses of a finger for the gravity energy (eq. (5)): (phalanx, mass [kg], COM (u, v) [m]).

    Phalanx 0 is the proximal one (COM in its own frame at the MCP), 1 the distal one (frame at the PIP).
    The URDF builder places the same masses at the same points, so model and simulation agree.
    """
    pad_len = finger.distal_length * (1.0 - pad.start_fraction)
    return (
        (0, finger.proximal_mass, (finger.proximal_length / 2.0, 0.0)),
        (1, finger.distal_mass, (finger.distal_length / 2.0, 0.0)),
        (1, pad.mass, (finger.distal_length - pad_len / 2.0, finger.thickness / 2.0 + pad.thickness / 2.0)),
    )
