"""What was measured, and how it is read: the observations layer.

* :mod:`.data`: the :class:`Observations` container (per epoch: ``a2``, ``T`` and their
  errors) and its CSV file;
* :mod:`.samples`: observations from raw velocity samples of individual grains, with the
  estimator of ``(a2, T)`` and its covariance;
* :mod:`.velocities`: synthetic grain velocities of a Sonine-corrected Maxwellian and the
  estimator's exact error;
* :mod:`.classes`: the observations of a polydisperse cloud, per size class (imported as
  ``granular_dating.observations.classes``).

The public names of the first three are importable from here.
"""

from __future__ import annotations

from .data import (
    CSV_COLUMNS,
    FEW_SAMPLES,
    MAX_CSV_BYTES,
    MAX_EPOCHS,
    MAX_SAMPLES_PER_EPOCH,
    MIN_SAMPLES,
    Observations,
    read_csv,
    write_csv,
)
from .samples import MomentEstimate, estimate_moments, from_samples
from .velocities import (
    SAMPLE_KINDS,
    clipped_a2,
    clipped_x_moments,
    sample_velocities,
    sonine_covariance,
    speed_cdf,
)

__all__ = [
    "Observations",
    "read_csv",
    "write_csv",
    "from_samples",
    "estimate_moments",
    "MomentEstimate",
    "sonine_covariance",
    "sample_velocities",
    "speed_cdf",
    "clipped_a2",
    "clipped_x_moments",
    "CSV_COLUMNS",
    "SAMPLE_KINDS",
    "MIN_SAMPLES",
    "FEW_SAMPLES",
    "MAX_EPOCHS",
    "MAX_SAMPLES_PER_EPOCH",
    "MAX_CSV_BYTES",
]
