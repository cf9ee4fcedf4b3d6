"""Settings of the sampler of a dating fit: the scene's ``[sampler]`` table, validated.

:class:`SamplerSettings` is read by the mode finder (:mod:`granular_dating.inference.modes`), the
convergence rule (:mod:`granular_dating.inference.convergence`) and the sampler
(:mod:`granular_dating.inference.sampling`, which re-exports it); limits in ``docs/limits.md``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from ..base.validation import InputError, check_scalar

#: Most walkers per ensemble (docs/limits.md).
MAX_WALKERS: int = 10**4

#: Largest ``max_steps`` (and ``check_every``).
MAX_STEPS: int = 10**7

#: Largest chain, ``nwalkers * max_steps`` (a 3.2 GB checkpoint per mode for 4 parameters).
MAX_CHAIN: int = 10**8

#: Largest ``max_draws``, ``n_prior_draws`` and ``evidence_draws``.
MAX_DRAWS: int = 10**6

#: Largest ``n_starts`` (optimisations of the multi-start).
MAX_STARTS: int = 10**4


#: Time variables of the ensembles: ``[sampler] variables`` -> (power-law origin, log age);
#: ``"auto"`` chooses per mode (:func:`granular_dating.inference.sampling.sampling_space`).
TIME_VARIABLES: dict[str, tuple[bool, bool] | None] = {
    "auto": None, "auto_plain": None, "log_origin": (True, True), "log_age": (False, True),
    "origin": (True, False), "impact": (False, False), "ridge": (False, False),
}


#: Largest ``pilot_weight``: the verdict's weight
#: (:data:`granular_dating.inference.convergence.VERDICT_WEIGHT`, equal by test), so that a
#: mode the pilot stops cannot decide the verdict.
MAX_PILOT_WEIGHT: float = 0.01

#: Temperature variables of the ensembles (``[sampler] temperature_variable``).
TEMPERATURE_VARIABLES: tuple[str, ...] = ("first_epoch", "initial")


@dataclass(frozen=True)
class SamplerSettings:
    """Settings of the sampler (the scene's ``[sampler]`` table; all optional).

    Attributes
    ----------
    nwalkers : int
        Walkers per ensemble (one ensemble per mode); >= 2 * ndim + 2.
    max_steps : int
        Step cap per ensemble; reaching it without convergence gives a warning.
    check_every : int
        Convergence is checked every ``check_every`` steps (and the checkpoint is always current).
    n_tau : float
        Required chain length in autocorrelation times (50).
    tau_rtol : float
        Required relative stability of the autocorrelation time between checks (1 %).
    rhat_max : float
        Required rank-normalised split R-hat (1.01).
    ess_min : float
        Required bulk effective sample size per parameter (1000).
    n_prior_draws : int
        Prior draws evaluated to seed the multi-start.
    n_starts : int
        Optimisations of the multi-start.
    valley_depth : float
        Depth (nats) of the profile-posterior valley in impact time that separates two modes.
    min_mode_weight : float
        Modes whose Laplace weight and peak density, both relative to the best mode's, are
        below this are reported but not sampled.
    evidence_draws : int
        Importance-sampling draws per mode for its evidence (multimodal fits only).
    pilot_steps : int
        Several sampled modes: every ensemble first runs this many steps (the pilot).
    pilot_weight : float
        A mode whose weight from its pilot draws, plus two of its errors, is below this
        (at most, and by default, the verdict's 1 %: such a mode cannot decide it) is not
        sampled further (0: every mode runs to convergence); ``docs/dating.md``.
    max_draws : int
        At most this many posterior draws are stored (the chains are thinned to fit).
    variables : str
        Time variable of the ensembles: ``"auto"`` (default: per mode, the power-law origin
        ``t_i - tau_0`` or the impact time, or their log age,
        :func:`granular_dating.inference.sampling.sampling_space`), ``"log_origin"``, ``"log_age"``,
        ``"origin"`` or ``"impact"`` (see
        :class:`granular_dating.inference.likelihood.ParameterSpace`).
    temperature_variable : str
        Temperature variable of the ensembles when ``T0`` is sampled, temperatures are
        measured and the model is a table: ``"first_epoch"`` (default), ``ln T(t_1)``, the
        model temperature at the first epoch
        (:class:`granular_dating.inference.sampling.EnsemblePosterior`), or ``"initial"``,
        ``ln T0``.
    progress : bool
        Show a tqdm progress bar.
    """

    nwalkers: int = 32
    max_steps: int = 20000
    check_every: int = 100
    n_tau: float = 50.0
    tau_rtol: float = 0.01
    rhat_max: float = 1.01
    ess_min: float = 1000.0
    n_prior_draws: int = 2000
    n_starts: int = 16
    valley_depth: float = 2.0
    min_mode_weight: float = 1e-4
    evidence_draws: int = 4000
    pilot_steps: int = 1000
    pilot_weight: float = MAX_PILOT_WEIGHT
    max_draws: int = 20000
    variables: str = "auto"
    temperature_variable: str = "first_epoch"
    progress: bool = True

    @classmethod
    def from_dict(cls, values: dict[str, Any] | None, *, where: str = "[sampler]"
                  ) -> SamplerSettings:
        """Settings from a dict (unknown keys and bad values raise :class:`InputError`).

        The key ``seed`` is accepted and ignored here (it is an argument of :func:`fit`).
        """
        values = dict(values or {})
        values.pop("seed", None)
        known = {f.name: f for f in fields(cls)}
        out: dict[str, Any] = {}
        for key, value in values.items():
            if key not in known:
                raise InputError(f"{where}: unknown sampler setting {key!r} (known: seed, "
                                 f"{', '.join(known)})")
            out[key] = value
        return cls(**out).validated(where)

    def validated(self, where: str = "sampler") -> SamplerSettings:
        """Check every value (ranges in ``docs/limits.md``); return self."""
        ints = {"nwalkers": (4, MAX_WALKERS), "max_steps": (1, MAX_STEPS),
                "check_every": (1, MAX_STEPS), "n_prior_draws": (1, MAX_DRAWS),
                "n_starts": (1, MAX_STARTS), "evidence_draws": (10, MAX_DRAWS),
                "pilot_steps": (0, MAX_STEPS),
                "max_draws": (10, MAX_DRAWS)}
        for name, (low, high) in ints.items():
            v = getattr(self, name)
            if (isinstance(v, bool) or not isinstance(v, (int, np.integer))
                    or not low <= v <= high):
                raise InputError(f"{where}: {name} must be an integer in [{low}, {high}], "
                                 f"got {v!r}")
        if int(self.max_draws) < int(self.nwalkers):
            raise InputError(f"{where}: max_draws must be at least nwalkers ({self.nwalkers}) "
                             f"(one step of every walker), got {self.max_draws}")
        if int(self.nwalkers) * int(self.max_steps) > MAX_CHAIN:
            raise InputError(f"{where}: nwalkers * max_steps must be <= {MAX_CHAIN} "
                             f"(MAX_CHAIN), got {self.nwalkers} * {self.max_steps}")
        check_scalar(f"{where}: n_tau", self.n_tau, low=1.0)
        check_scalar(f"{where}: tau_rtol", self.tau_rtol, low=0.0, low_inclusive=False)
        check_scalar(f"{where}: rhat_max", self.rhat_max, low=1.0, low_inclusive=False)
        check_scalar(f"{where}: ess_min", self.ess_min, low=0.0)
        check_scalar(f"{where}: valley_depth", self.valley_depth, low=0.0, low_inclusive=False)
        check_scalar(f"{where}: min_mode_weight", self.min_mode_weight, low=0.0, high=1.0)
        check_scalar(f"{where}: pilot_weight", self.pilot_weight, low=0.0,
                     high=MAX_PILOT_WEIGHT)
        if self.variables not in TIME_VARIABLES:
            raise InputError(f"{where}: variables must be one of {', '.join(TIME_VARIABLES)}, "
                             f"got {self.variables!r}")
        if self.temperature_variable not in TEMPERATURE_VARIABLES:
            raise InputError(f"{where}: temperature_variable must be one of "
                             f"{', '.join(TEMPERATURE_VARIABLES)}, got "
                             f"{self.temperature_variable!r}")
        if not isinstance(self.progress, bool):
            raise InputError(f"{where}: progress must be true or false, got {self.progress!r}")
        return self

    def fingerprint_dict(self) -> dict[str, Any]:
        """Settings a resumed fit must share with the original.

        Everything but ``progress`` and ``max_steps``: the chain does not depend on the step
        cap (it is checked at multiples of ``check_every`` only), so a fit stopped by the cap
        can be resumed with a larger one.
        """
        d = asdict(self)
        d.pop("progress")
        d.pop("max_steps")
        return d


__all__ = ["SamplerSettings", "TIME_VARIABLES", "TEMPERATURE_VARIABLES", "MAX_PILOT_WEIGHT",
           "MAX_WALKERS", "MAX_STEPS", "MAX_CHAIN", "MAX_DRAWS", "MAX_STARTS"]
