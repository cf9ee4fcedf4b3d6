"""What a dating fit computed before it becomes a :class:`~granular_dating.outputs.results.Result`.

:class:`FitRun` is the hand-over between the sampler
(:func:`granular_dating.inference.sampling.run_fit` fills it) and the result converter
(:func:`granular_dating.outputs.results.build_result` reads it), so that neither imports the other
for it. """

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .convergence import Diagnostics, fit_converged
from .likelihood import LogPosterior
from .modes import Mode
from .settings import SamplerSettings


@dataclass
class FitRun:
    """Everything :func:`fit` computed, before it is turned into a :class:`Result`.

    Attributes
    ----------
    logpost : LogPosterior
        The unrestricted posterior.
    modes : list of Mode
        All modes found.
    chains : list of ndarray
        Post-burn-in chains ``(W, draws, d)`` of the sampled modes (thinned).
    log_prob : list of ndarray
        Matching log posterior values ``(W, draws)``.
    diagnostics : list of Diagnostics
        Per sampled mode.
    weights : ndarray
        Probability of each sampled mode.
    weight_errors : ndarray
        Their standard errors.
    log_evidence : ndarray
        ``ln Z`` of each sampled mode (NaN for a single mode: not needed).
    acceptance : list of ndarray
        Acceptance fraction per walker.

    ``repaired_walkers`` (walkers re-seeded during burn-in) and ``converged`` sum up the
    diagnostics.
    """

    logpost: LogPosterior
    modes: list[Mode]
    chains: list[np.ndarray]
    log_prob: list[np.ndarray]
    diagnostics: list[Diagnostics]
    weights: np.ndarray
    weight_errors: np.ndarray
    log_evidence: np.ndarray
    acceptance: list[np.ndarray]
    seed: int
    settings: SamplerSettings
    model: str
    model_info: dict[str, Any]
    warnings: list[str]
    sampled_index: list[int] = field(default_factory=list)
    post_rng: np.random.Generator | None = None

    @property
    def repaired_walkers(self) -> int:
        """Walkers re-seeded during burn-in, summed over the sampled modes."""
        return int(sum(d.repaired for d in self.diagnostics))

    @property
    def converged(self) -> bool:
        """The verdict: every sampled mode of probability >= 1 % converged
        (:func:`granular_dating.inference.convergence.fit_converged`)."""
        return fit_converged(self.diagnostics, self.weights)


__all__ = ["FitRun"]
