"""Actuator and sensor models of one MPC-SEA: motor + spool, encoder, spring stage, potentiometer + ADC.

Paper Section II-A, eqs. (1)-(3). Everything here is per finger and per 1 ms tick, in SI units; sensor
outputs are integers exactly as the Teensy sees them (encoder counts, ADS1015 codes). These classes are
plain Python on floats: the 1 kHz loop calls them once per tick, so they avoid numpy scalar overhead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np

from hand_urdf.params import MotorParams, SeaParams, TensionSensorParams


class GearMotor:
    """380:1 gearmotor on the spool: PWM duty -> tendon speed along a speed-torque line.

    ``v* = v0 * (d - T / T_stall)`` while pulling (d > 0), clipped at zero because the gearbox is not
    back-drivable: tension can stall the spool but never turn it backward, so the spool holds at zero duty.
    Paying out (d < 0) runs at ``v0 * d``. Below the dead band the motor does not turn. The speed follows
    v* with the motor's mechanical time constant.
    """

    def __init__(self, params: MotorParams, dt: float) -> None:
        self.p = params
        self.dt = dt
        self._blend = 1.0 - math.exp(-dt / params.time_constant)
        self.excursion = 0.0  # x [m], tendon reeled in since reset
        self.speed = 0.0  # dx/dt [m/s]

    def reset(self, excursion: float = 0.0) -> None:
        self.excursion = excursion
        self.speed = 0.0

    def target_speed(self, duty: float, tension: float) -> float:
        p = self.p
        if duty > p.deadband_duty:
            return max(0.0, p.no_load_speed * (duty - tension / p.stall_tension))
        if duty < -p.deadband_duty:
            return p.no_load_speed * duty
        return 0.0

    def step(self, duty: float, tension: float) -> float:
        """Advance one tick; returns the new excursion [m]."""
        if not -1.0 <= duty <= 1.0:
            raise ValueError(f"motor duty must be in [-1, 1], got {duty}")
        target = self.target_speed(duty, tension)
        self.speed += (target - self.speed) * self._blend
        if duty >= 0.0 and self.speed < 0.0:  # not back-drivable
            self.speed = 0.0
        lo, hi = self.p.excursion_range
        x = self.excursion + self.speed * self.dt
        if x <= lo or x >= hi:
            x = min(max(x, lo), hi)
            self.speed = 0.0
        self.excursion = x
        return x


class Encoder:
    """12 CPR magnetic encoder on the motor shaft: integer counts of spool rotation."""

    def __init__(self, params: MotorParams) -> None:
        self.metres_per_count = params.excursion_per_count

    def counts(self, excursion: float) -> int:
        return math.floor(excursion / self.metres_per_count)

    def excursion(self, counts: int) -> float:
        """The device's excursion reading [m] for a count."""
        return counts * self.metres_per_count


class SeriesElasticActuator:
    """Spring stage: T = k_sea * (x - l) for a taut cable, 0 when slack (eqs. (2)-(4)).

    The stretch x - l is shared by the SEA springs and the cable in series, so
    T = k_t * (x - l) with 1/k_t = 1/k_sea + 1/k_cable; the sliding block moves dx_sb = T / (2 k_sea)
    (the potentiometer sees the springs only) until it reaches its travel limit x_sb,max, beyond which
    a much stiffer end stop takes the load.
    """

    def __init__(self, params: SeaParams) -> None:
        self.p = params
        self._k = params.tendon_stiffness
        self._t_stop = params.max_tension
        self._stop_stretch = self._t_stop / self._k
        self._k_beyond = 1.0 / (1.0 / params.end_stop_stiffness + 1.0 / params.cable_stiffness)

    def tension(self, stretch: float) -> float:
        """Tendon tension [N] for a stretch x - l [m]."""
        if stretch <= 0.0:
            return 0.0
        if stretch <= self._stop_stretch:
            return self._k * stretch
        return self._t_stop + self._k_beyond * (stretch - self._stop_stretch)

    def block_displacement(self, stretch: float) -> float:
        """Sliding-block displacement dx_sb [m] (what the potentiometer sees)."""
        return min(self.tension(stretch) / (2.0 * self.p.k_sea), self.p.sliding_block_travel)


@dataclass(frozen=True)
class SeaCalibration:
    """Device calibration of eq. (3): T = slope * code + intercept."""

    slope: float  # N per ADC code
    intercept: float  # N

    @classmethod
    def nominal(cls, sea: SeaParams, sensor: TensionSensorParams) -> "SeaCalibration":
        """Eq. (3) evaluated with the nominal parameters: slope 2 k L_p LSB / V_ref, intercept -2 k x_0."""
        return cls(2.0 * sea.k_sea * sensor.pot_length * sensor.adc_lsb / sensor.v_ref,
                   -2.0 * sea.k_sea * sensor.block_zero_position)

    @classmethod
    def fit(cls, codes: Sequence[float], tensions: Sequence[float]) -> "SeaCalibration":
        """Least-squares line through (code, load-cell tension) pairs, as the paper calibrates."""
        codes_a = np.asarray(codes, dtype=float)
        t_a = np.asarray(tensions, dtype=float)
        if codes_a.shape != t_a.shape or codes_a.size < 2:
            raise ValueError("calibration needs at least two (code, tension) pairs of equal length")
        if np.ptp(codes_a) == 0:
            raise ValueError("calibration codes must not all be equal")
        slope, intercept = np.polyfit(codes_a, t_a, 1)
        return cls(float(slope), float(intercept))

    def tension(self, code: float) -> float:
        return self.slope * code + self.intercept

    def code(self, tension: float) -> float:
        """Inverse of :meth:`tension` (fractional code)."""
        return (tension - self.intercept) / self.slope


class TensionSensor:
    """Film potentiometer on the sliding block read by an ADS1015: block displacement -> ADC code.

    ``V_o = V_ref * (x_0 + dx_sb) / L_p`` (eq. (1)); the ADC quantises V_o with 2 mV LSB, adds Gaussian
    noise of ``adc_noise_lsb`` rms and clips to the single-ended code range 0..2047.
    """

    _BLOCK = 4096

    def __init__(self, params: TensionSensorParams, rng: np.random.Generator | None, noise: bool = True) -> None:
        self.p = params
        self._rng = rng
        self._noise = noise and params.adc_noise_lsb > 0.0 and rng is not None
        self._buf: np.ndarray = np.zeros(0)
        self._i = 0
        self._scale = params.v_ref / (params.pot_length * params.adc_lsb)  # codes per metre of track

    def voltage(self, block_displacement: float) -> float:
        return self.p.v_ref * (self.p.block_zero_position + block_displacement) / self.p.pot_length

    def code(self, block_displacement: float) -> int:
        ideal = (self.p.block_zero_position + block_displacement) * self._scale
        if self._noise:
            if self._i >= self._buf.size:
                # draw noise in blocks: one Generator call per 4096 ticks instead of one per tick
                self._buf = self._rng.standard_normal(self._BLOCK) * self.p.adc_noise_lsb
                self._i = 0
            ideal += float(self._buf[self._i])
            self._i += 1
        c = int(math.floor(ideal + 0.5))
        return min(max(c, 0), self.p.adc_max_code)


def code_range(params: TensionSensorParams) -> Tuple[int, int]:
    """Smallest and largest ADC code the sensor can report."""
    return 0, params.adc_max_code
