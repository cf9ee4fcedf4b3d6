"""Direct simulation of the homogeneous Boltzmann equation: the ground truth of the models.

* :mod:`granular_dating.simulation.monodisperse` - a gas of identical grains, fixed volume or
  homologously expanding, any restitution law (:func:`simulate`, :func:`combine`).

Nothing is compiled at import: the kernels compile (or load from numba's cache) on first use.
"""

from __future__ import annotations

from granular_dating.simulation.monodisperse import (
    DSMCResult,
    combine,
    impact_parameter,
    maxwellian_sample,
    moments_from_power_sums,
    simulate,
)

__all__ = ["DSMCResult", "combine", "impact_parameter", "maxwellian_sample",
           "moments_from_power_sums", "simulate"]
