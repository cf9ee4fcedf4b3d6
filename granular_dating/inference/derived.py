"""Quantities derived from the sampled parameters of a dating fit (plain floats, vectorised).

* ``age``: time from the impact to the last epoch, ``t_last - t_i`` (observer's time unit);
* ``tau_0 = 5 tau_c(0) / (16 q0 delta)``, the slow time of the theory, is
  :func:`granular_dating.physics.timescales.tau_0`;
* ``A_alpha25 = delta / T0^(1/10)`` with ``T0`` per unit mass in m^2/s^2, unit (s/m)^(1/5)
  (docs/theory.md, "Objects and normalisation": ``delta = A alpha^(2/5) T0^(1/10)``);
* the grain diameter comes from the inverse map of the scene module,
  :func:`granular_dating.cloud.scene.grain_diameter_from_tau` (Carnahan-Starling ``g2``, a gas
  only).
"""

from __future__ import annotations

import numpy as np

from ..physics.constants import A_ALPHA25_UNIT  # the unit of a_alpha25

#: Unit string of a restitution law's speed scale ``law_scale`` (m/s).
LAW_SCALE_UNIT: str = "m / s"

def age(impact_time: np.ndarray, last_epoch: float) -> np.ndarray:
    """Time from the impact to the last epoch (same unit as the inputs)."""
    return float(last_epoch) - np.asarray(impact_time, dtype=float)


def a_alpha25(delta: np.ndarray, t0_m2s2: np.ndarray) -> np.ndarray:
    """``A alpha^(2/5) = delta / T0^(1/10)`` in (s/m)^(1/5); ``T0`` per unit mass in m^2/s^2."""
    return np.asarray(delta, dtype=float) / np.asarray(t0_m2s2, dtype=float) ** 0.1


__all__ = [
    "age",
    "a_alpha25",
    "A_ALPHA25_UNIT",
    "LAW_SCALE_UNIT",
]
