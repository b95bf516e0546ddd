"""Error sources of the MPC-SEA tension reading, for the cyclic-loading study (paper Section IV-A, Fig. 8).

The paper names transmission friction, spring nonlinearity and misalignment between sliding block and
potentiometer as the error sources, growing over 50,000 load cycles. Each is modelled here with a
documented magnitude, as a function of the true tendon tension, the direction of loading and the cycle
number, and evaluated vectorised without PyBullet so that the full cycle count runs in seconds:

* **transmission friction**: Coulomb friction of the sliding block on its guide pins, ``F_f`` on the
  block (= F_f/2 of tendon tension), opposing the block's motion; grows linearly with wear.
* **spring nonlinearity**: the compression springs stiffen progressively,
  ``F = k dx (1 + e (dx / x_sb,max))``; with cycles they relax (lose stiffness uniformly) and the
  coils take a set at high compression, which lowers ``e`` (so wear errors grow at high tension).
* **potentiometer misalignment**: the plunger tilts in its guide clearance as the block moves, so the
  wiper position deviates from the block position by ``a * sin(pi * dx / x_sb,max)`` (an
  assembly-dependent bow), and the bow grows as the guide wears.
* **ADC noise**: the ADS1015's 0.5 LSB rms (``TensionSensorParams``), plus quantisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hand_urdf.params import SeaParams, TensionSensorParams


@dataclass(frozen=True)
class SeaErrorModel:
    """Magnitudes of the SEA's error sources (documented choices, not fitted to the paper's curve)."""

    block_friction: float = 0.8  # N on the sliding block (0.4 N of tension): oilless bushings on steel pins
    friction_growth: float = 1.0  # friction doubles over `wear_cycles` (bushing wear)
    spring_nonlinearity: float = 0.03  # +3 % stiffness at full travel (progressive compression springs)
    spring_relaxation: float = 0.01  # -1 % stiffness after `wear_cycles` (relaxation of the springs)
    nonlinearity_drift: float = 0.05  # e falls by 0.05 over `wear_cycles` (set at high compression)
    pot_bow: float = 20.0e-6  # m: 20 um wiper-position bow at mid travel from plunger tilt
    bow_growth: float = 1.0  # the bow doubles over `wear_cycles` (guide clearance wear)
    wear_cycles: float = 50000.0

    def scaled(self, **which: bool) -> "SeaErrorModel":
        """A copy with only the named sources kept (others zeroed): for the ablation table."""
        keep = {"friction": ("block_friction", "friction_growth"),
                "nonlinearity": ("spring_nonlinearity", "spring_relaxation", "nonlinearity_drift"),
                "misalignment": ("pot_bow", "bow_growth")}
        values = {}
        for source, fields in keep.items():
            if not which.get(source, False):
                for f in fields:
                    values[f] = 0.0
        from dataclasses import replace
        return replace(self, **values)


def wiper_position(tension: np.ndarray, loading: np.ndarray, cycle: np.ndarray, sea: SeaParams,
                   sensor: TensionSensorParams, errors: SeaErrorModel) -> np.ndarray:
    """Potentiometer wiper position [m] on its track for true tendon tension(s) [N].

    ``loading`` is +1 while the tension rises and -1 while it falls; ``cycle`` the load-cycle index.
    """
    wear = np.asarray(cycle, dtype=float) / errors.wear_cycles
    friction_block = errors.block_friction * (1.0 + errors.friction_growth * wear)
    # block force balance: springs carry 2T minus the friction that opposes the block's motion
    spring_force = np.clip(2.0 * np.asarray(tension) - np.asarray(loading) * friction_block, 0.0, None)
    k4 = 4.0 * sea.k_sea * (1.0 - errors.spring_relaxation * wear)
    xm = sea.sliding_block_travel
    e = errors.spring_nonlinearity - errors.nonlinearity_drift * wear
    # solve F = k4 dx (1 + e dx / xm) for dx (the positive root; e -> 0 is the linear spring)
    e_safe = np.where(np.abs(e) < 1e-9, 1e-9, e)
    dx = (-1.0 + np.sqrt(1.0 + 4.0 * e_safe * spring_force / (k4 * xm))) * xm / (2.0 * e_safe)
    bow = errors.pot_bow * (1.0 + errors.bow_growth * wear) * np.sin(np.pi * np.clip(dx / xm, 0.0, 1.0))
    return sensor.block_zero_position + dx + bow


def adc_codes(position: np.ndarray, sensor: TensionSensorParams, rng: np.random.Generator | None) -> np.ndarray:
    """ADS1015 codes for wiper positions (quantised, noisy, clipped to 0..2047)."""
    ideal = np.asarray(position) * sensor.v_ref / (sensor.pot_length * sensor.adc_lsb)
    if rng is not None and sensor.adc_noise_lsb > 0:
        ideal = ideal + rng.standard_normal(ideal.shape) * sensor.adc_noise_lsb
    return np.clip(np.floor(ideal + 0.5), 0, sensor.adc_max_code).astype(np.int32)
