"""l_pip^-1 as a 5th-order polynomial (paper Section III-B, used by eq. (11)).

The PIP tendon length l_pip(theta) of eq. (5) has no closed-form inverse; the paper fits a fifth-order
polynomial theta = P(l) so that the estimator (and the firmware) can invert it in a few multiply-adds.
Here theta = q2 - q_init [rad] and l [m]; the fit is least squares on a dense grid over the whole RoM,
with l scaled to millimetres inside the polynomial for conditioning.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hand_urdf.params import DEFAULT_HAND, FingerParams
from hand_urdf.tendon import l_pip

ORDER = 5


@dataclass(frozen=True)
class PipInverse:
    """theta = sum c_k (l / 1 mm)^k, coefficients lowest order first; theta [rad], l [m]."""

    coefficients: tuple
    l_max: float  # l_pip at the end of the RoM [m]
    max_error: float  # largest |theta_fit - theta| over the RoM [rad]

    @classmethod
    def fit(cls, finger: FingerParams = DEFAULT_HAND.finger("middle"), order: int = ORDER,
            samples: int = 2001) -> "PipInverse":
        q = np.linspace(finger.initial_angle, finger.pip_rom, samples)
        theta = q - finger.initial_angle
        length = l_pip(q, finger)
        coeffs = np.polynomial.polynomial.polyfit(length * 1e3, theta, order)
        err = np.polynomial.polynomial.polyval(length * 1e3, coeffs) - theta
        return cls(tuple(float(c) for c in coeffs), float(length[-1]), float(np.max(np.abs(err))))

    def __call__(self, length_m):
        """theta [rad] for a PIP tendon length displacement [m] (clipped to [0, l_max])."""
        u = np.clip(np.asarray(length_m, dtype=float), 0.0, self.l_max) * 1e3
        return np.polynomial.polynomial.polyval(u, self.coefficients)
