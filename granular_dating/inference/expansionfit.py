"""The fit of an expanding cloud: its forward model, its ``expansion_time`` prior, and what
the expansion means for the dating of a fitted scene (``docs/dating.md``, *Expanding
clouds*; the physics is :mod:`granular_dating.cloud.freezeout`, ``docs/theory.md`` eqs.
(E1)-(E15))."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from astropy import units as u

from ..base.validation import InputError
from ..kinetics.expansion import FIT_MODELS, FROZEN_COLLISIONS, dilution

#: Keys of a prior's scene-file entry that hold values of the parameter.
_PRIOR_VALUE_KEYS: tuple[str, ...] = ("low", "high", "mu", "sigma")


def check_expansion_prior_spec(spec: Any, where: str = "[priors] expansion_time") -> None:
    """Refuse a scene-file prior of ``expansion_time`` whose values have no unit.

    Every other prior takes a bare number in the parameter's unit; a bare expansion time is
    too easily read in the wrong unit (seconds of a radius/speed against the observations'
    days), so ``low``, ``high``, ``mu`` and ``sigma`` must be times with units
    (``"30 s"``).  The support is checked by :func:`check_expansion_prior`.
    """
    if not isinstance(spec, Mapping):
        return  # from_spec refuses it with its own message
    for key in _PRIOR_VALUE_KEYS:
        if key in spec and not isinstance(spec[key], (str, u.Quantity)):
            raise InputError(f"{where}.{key}: needs a time with its unit (e.g. \"30 s\"), got "
                             f"{spec[key]!r}")


def check_expansion_prior(prior: Any, where: str = "prior expansion_time") -> None:
    """Refuse a prior of ``expansion_time`` that is not on times ``> 0``.

    Raises
    ------
    InputError
        Its unit is not a time (e.g. dimensionless: a prior given without units), or its
        support reaches ``t_e <= 0`` (a normal prior, a uniform or truncated normal with
        ``low <= 0``): the expansion time of a cloud is positive.
    """
    unit = getattr(prior, "unit", None)
    if unit is None or not u.Unit(unit).is_equivalent(u.s):
        raise InputError(f"{where}: needs a time unit (e.g. loguniform low = \"10 s\", high = "
                         f"\"1 h\"), got unit {unit!s}" if unit is not None else
                         f"{where}: must be a prior with a time unit, got {prior!r}")
    lo = float(prior.support[0])
    if not lo > 0:
        raise InputError(f"{where}: the expansion time must be > 0, but the prior's support "
                         f"starts at {lo:g} {unit} (use loguniform, or uniform/truncnormal with "
                         "low > 0)")


def fit_model(model: str, model_options: dict[str, Any] | None,
              expansion_time: u.Quantity | None, obs: Any) -> tuple[str, dict[str, Any]]:
    """The forward model of a fit of an expanding cloud and its options.

    ``"auto"`` becomes ``"boltzmann"`` (the package's dating model, validated with expansion
    in ``docs/validation.md``); ``model_options["expansion_time"]`` is ``t_e`` in the
    observations' time unit, which the likelihood divides by each walker's ``tau_c0``.
    ``expansion_time=None``: ``t_e`` is sampled (a prior), the options are left as they are.

    Raises
    ------
    InputError
        A model that cannot describe an expanding cloud in a fit.
    """
    name = "boltzmann" if model == "auto" else model
    if name not in FIT_MODELS:
        raise InputError(f"model {model!r} cannot fit an expanding cloud ([cloud] expansion "
                         f"or [priors] expansion_time); use one of {', '.join(FIT_MODELS)} "
                         "or auto")
    opts = dict(model_options or {})
    if expansion_time is not None:
        opts["expansion_time"] = float(expansion_time.to_value(u.Unit(obs.time_unit)))
    return name, opts


def _posterior_summary(x: np.ndarray, unit: str) -> dict[str, Any]:
    q05, q50, q95 = (float(v) for v in np.quantile(x, [0.05, 0.5, 0.95]))
    return {"median": q50, "q05": q05, "q95": q95, "unit": unit}


#: A fit warns that its cloud is frozen when at least this posterior probability has fewer
#: than ``threshold`` collisions per grain left after the first epoch, and that it may be
#: frozen from :data:`MAYBE_FROZEN_PROBABILITY` on (``docs/dating.md``).
FROZEN_PROBABILITY: float = 0.5
MAYBE_FROZEN_PROBABILITY: float = 0.1


def fit_report(run: Any, obs: Any, expansion_time: u.Quantity | None,
               threshold: float = FROZEN_COLLISIONS) -> tuple[dict[str, Any], list[str]]:
    """What the expansion of a fitted scene means for its dating, and its warning.

    From the posterior draws of ``tau_c0``, ``impact_time`` and, when it is sampled
    (``expansion_time=None``), ``expansion_time`` (units of the observations), with
    ``s_e = t_e/tau_c0`` and ``s1`` the first epoch's age over ``tau_c0``, in the elastic
    limit (upper bounds: dissipation only lowers the counts and brings the freeze-out
    forward): the total collisions per grain ``s_e/3`` (E12), those left after the first
    epoch ``(s_e/3)(s_e/(s1 + s_e))^3`` and the freeze-out time after the impact
    ``tau_c0 (s_e^(4/3) - s_e)`` (E13).

    Returns
    -------
    (dict, list of str)
        ``{"expansion_time", "collisions_per_grain", "collisions_left_after_first_epoch",
        "freeze_out_time", "frozen_fraction", "threshold", "note"}`` (posterior medians and
        5-95 % quantiles; ``expansion_time`` is ``{"value", "unit": "s"}`` when fixed, its
        posterior in the observations' time unit with ``"sampled": true`` when sampled) and
        a warning when the probability ``frozen_fraction`` that fewer than ``threshold``
        collisions per grain are left after the first epoch is at least
        :data:`FROZEN_PROBABILITY` (the cloud is frozen), or at least
        :data:`MAYBE_FROZEN_PROBABILITY` (it may be), else none.
    """
    space = run.logpost.space
    data = run.logpost.data
    theta = np.concatenate([np.asarray(ch).reshape(-1, np.shape(ch)[-1]) for ch in run.chains])
    q = space.to_physical(theta)  # impact_time and tau_c0 in the observations' time unit
    tu = str(obs.time_unit)
    if expansion_time is None:
        t_e = np.asarray(q["expansion_time"], dtype=float).ravel()
        te_info = dict(_posterior_summary(t_e, tu), sampled=True)
        te_text = (f"t_e = {te_info['median']:.4g} {tu} [{te_info['q05']:.4g}, "
                   f"{te_info['q95']:.4g}] (posterior median, 90 %)")
    else:
        t_e = float(expansion_time.to_value(u.Unit(obs.time_unit)))
        te_info = {"value": float(expansion_time.to_value(u.s)), "unit": "s"}
        te_text = f"t_e = {expansion_time.to(u.s):.4g}"
    tau = np.asarray(q["tau_c0"], dtype=float).ravel()
    s1 = np.maximum(float(np.min(data.time)) - np.asarray(q["impact_time"], dtype=float).ravel(),
                    0.0)
    s_e = t_e / tau
    left = (s_e / 3.0) * dilution(s1 / tau, s_e)
    freeze = tau * np.maximum(s_e ** (4.0 / 3.0) - s_e, 0.0)
    med = float(np.median(left))
    frac = float(np.mean(left < threshold))
    info = {
        "expansion_time": te_info,
        "collisions_per_grain": _posterior_summary(s_e / 3.0, ""),
        "collisions_left_after_first_epoch": _posterior_summary(left, ""),
        "freeze_out_time": _posterior_summary(freeze, tu),
        "frozen_fraction": frac,
        "threshold": threshold,
        "note": "elastic-limit upper bounds from the posterior tau_c0 and impact_time"
                + (" and expansion_time" if expansion_time is None else "")
                + f"; the likelihood's model '{run.model}' includes the expansion",
    }
    if frac >= MAYBE_FROZEN_PROBABILITY:
        verdict = ("a2 is frozen by then and cannot date the impact: the impact time comes "
                   "from T and the priors" if frac >= FROZEN_PROBABILITY else
                   "a2 may be frozen by then: in that part of the posterior the impact time "
                   "comes from T and the priors, not from a2")
        return info, [
            f"the scene's cloud expands ({te_text}): posterior median "
            f"{med:.3g} collisions per grain left after the first epoch ({100 * frac:.0f} % "
            f"of draws below {threshold:g}); {verdict} (what remains is a lower "
            "bound, the age at the first epoch exceeding the latest datable age, and with "
            "positions the kinematic age r/v - t_e)"]
    return info, []


__all__ = [
    "FROZEN_PROBABILITY",
    "MAYBE_FROZEN_PROBABILITY",
    "check_expansion_prior",
    "check_expansion_prior_spec",
    "fit_model",
    "fit_report",
]
