"""Direct simulation of the homogeneous Boltzmann equation: the ground truth of the models.

* :mod:`granular_dating.simulation.monodisperse` - a gas of identical grains, fixed volume or
  homologously expanding, any restitution law (:func:`simulate`, :func:`combine`).
* :mod:`granular_dating.simulation.mixture` - a mixture of K grain sizes of one material,
  partial temperatures and Sonine coefficients per class (:func:`simulate_mixture`,
  :func:`combine_mixtures`).

Nothing is compiled at import: the kernels compile (or load from numba's cache) on first use.
"""

from __future__ import annotations

from granular_dating.simulation.mixture import (
    MixtureResult,
    combine_mixtures,
    pair_x_scale,
    simulate_mixture,
)
from granular_dating.simulation.monodisperse import (
    DSMCResult,
    combine,
    impact_parameter,
    maxwellian_sample,
    moments_from_power_sums,
    simulate,
)

__all__ = ["DSMCResult", "MixtureResult", "combine", "combine_mixtures", "impact_parameter",
           "maxwellian_sample", "moments_from_power_sums", "pair_x_scale", "simulate",
           "simulate_mixture"]
