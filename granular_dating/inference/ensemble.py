"""emcee's ensemble sampler with the log probability of a vectorised function taken whole.

``emcee.EnsembleSampler.compute_log_prob`` (3.1.6) converts the array a vectorised
log-probability function returns into floats one walker at a time in Python (looking for
blobs first), ~25 us per call of 16 walkers, a tenth of a whole step of a fit with the
table model.  :class:`EnsembleSampler` takes the array as it is when the function is
vectorised (the fit's :class:`granular_dating.inference.likelihood.LogPosterior`), with emcee's
checks and error messages; a function that is not vectorised goes to emcee's own method, and blobs
are refused.
"""

from __future__ import annotations

import emcee
import numpy as np


class EnsembleSampler(emcee.EnsembleSampler):
    """``emcee.EnsembleSampler`` whose vectorised log probability is used as one array.

    Same chains as emcee's for the same seed (``tests/test_moves.py``).
    """

    def compute_log_prob(self, coords):
        """``(log_prob, blobs)`` of the walkers ``coords`` (W, d); ``blobs`` is None."""
        if not self.vectorize or self.params_are_named:
            return super().compute_log_prob(coords)
        p = np.asarray(coords)
        if np.any(np.isinf(p)):
            raise ValueError("At least one parameter value was infinite")
        if np.any(np.isnan(p)):
            raise ValueError("At least one parameter value was NaN")
        log_prob = np.asarray(self.log_prob_fn(p))
        if log_prob.shape != (p.shape[0],) or log_prob.dtype.kind not in "fiu":
            raise ValueError(f"the vectorised log probability must return one float per "
                             f"walker (shape ({p.shape[0]},)), got {log_prob.shape} "
                             f"{log_prob.dtype} (blobs are not supported)")
        log_prob = log_prob.astype(float, copy=False)
        if np.any(np.isnan(log_prob)):
            raise ValueError("Probability function returned NaN")
        return log_prob, None


__all__ = ["EnsembleSampler"]
