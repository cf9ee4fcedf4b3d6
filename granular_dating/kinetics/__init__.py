"""Forward models of the homogeneous cooling of a viscoelastic granular gas.

Time is measured in units of the initial mean collision time ``tau_c(0)``; the state is
``u = T/T0`` and the Sonine coefficient ``a2``; at the impact ``u = 1``, ``a2 = 0``.
Each model lives in its own module and exposes ``solve(t, delta, **options) -> (u, a2)``
for a sorted array of distinct times ``t >= 0``; :func:`evolve` does the checking,
sorting and broadcasting, so the models stay small.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..validation import InputError, check_array, check_choice, check_scalar

#: Largest time (units of tau_c(0)) any model accepts.
T_MAX: float = 1e15
#: Smallest and largest delta the models accept (documented limits; the physics is
#: validated on a narrower range, see ``docs/validation.md``).
DELTA_MIN: float = 1e-12
DELTA_MAX: float = 0.5
#: Models a ``"table"`` can be built from (``kinetics.table.BASES``).
TABLE_BASES: tuple[str, ...] = ("sonine2", "closure", "closure3", "boltzmann", "linear")


@dataclass(frozen=True)
class ModelSpec:
    """What the package knows about one forward model.

    Attributes
    ----------
    name : str
        The ``model=`` string of :func:`evolve`.
    target : str
        ``"module:function"`` of the solver (imported on first use).
    summary : str
        One line for ``--help`` and the docs.
    options : tuple of str
        Keyword options the solver accepts.
    delta_range : (float, float)
        Range of ``delta`` the solver accepts.  Its numerics are verified on
        ``[1e-8, 0.3]``; how far its *physics* can be trusted is a separate, measured question
        (``docs/validation.md``).
    """

    name: str
    target: str
    summary: str
    options: tuple[str, ...] = ()
    delta_range: tuple[float, float] = (DELTA_MIN, DELTA_MAX)
    needs: tuple[str, ...] = field(default=())
    #: Range of delta where the model's physics was measured to be within its error_note
    #: (docs/validation.md; updated from granular_dating/data/validity.json when present).
    valid_delta: tuple[float, float] = (0.0, 0.3)
    #: One line on the measured error of the model against direct simulation.
    error_note: str = "not yet measured against direct simulation"
    #: Whether the solver has a vectorised ``solve_batch(t[W, N], delta[W], **options)``.
    batched: bool = False



MODELS: dict[str, ModelSpec] = {
    spec.name: spec
    for spec in (
        ModelSpec(
            "haff",
            "granular_dating.kinetics.haff:solve",
            "constant restitution: Haff's law with the van Noije-Ernst a2 (needs epsilon=)",
            options=("epsilon",),
            delta_range=(0.0, np.inf),
            needs=("epsilon",),
        ),
        ModelSpec(
            "linear",
            "granular_dating.kinetics.linear:solve",
            "closed-form theory linear in delta ([BP01] eq. (30), corrected)",
            batched=True,
        ),
        ModelSpec(
            "sonine2",
            "granular_dating.kinetics.sonine2:solve",
            "the second-order Sonine theory of [BP01], coefficients corrected",
            options=("rtol",),
            # beyond 0.3 the truncated theory leaves the regime of a distribution
            # (a2 reaches 1.08 at delta = 0.5); [BP01] studies delta <= 0.2
            delta_range=(DELTA_MIN, 0.3),
        ),
        ModelSpec(
            "closure",
            "granular_dating.kinetics.closure:solve",
            "a2 closure with collision moments not expanded in delta' (quadrature)",
            options=("rtol", "restitution"),
        ),
        ModelSpec(
            "closure3",
            "granular_dating.kinetics.closure3:solve",
            "a2 + a3 closure with untruncated collision moments",
            options=("rtol", "restitution"),
        ),
        ModelSpec(
            "boltzmann",
            "granular_dating.kinetics.boltzmann:solve",
            "model measured against direct simulation of the Boltzmann equation",
            options=("rtol",),
            delta_range=(DELTA_MIN, 0.3),  # the simulations end at 0.3
        ),
        ModelSpec(
            "table",
            "granular_dating.kinetics.table:solve",
            "fast interpolation of a precomputed model over (delta, ln t)",
            options=("base",),
            batched=True,
        ),
        ModelSpec(
            "auto",
            "granular_dating.kinetics.auto:solve",
            "the cheapest model within a requested error (options tolerance=, delta_max=)",
            options=("tolerance", "delta_max", "rtol"),
        ),
    )
}


@dataclass(frozen=True)
class Evolution:
    """A solution of a forward model.

    Attributes
    ----------
    t : ndarray
        Times in units of ``tau_c(0)``, as given (same shape and order).
    u : ndarray
        ``T(t)/T0``, dimensionless.
    a2 : ndarray
        Sonine coefficient ``a2(t)``, dimensionless.
    model : str
        The model that produced it.
    delta : float
        Dissipation parameter ``A alpha^(2/5) T0^(1/10)``.
    options : dict
        The model options it was solved with.
    expansion_time : float or None
        Expansion time of the cloud in units of ``tau_c(0)``; ``None`` for a fixed volume.
    collisions : ndarray
        Cumulative collisions per grain up to ``t`` (``docs/theory.md`` eq. (E11); computed on
        first access for a fixed volume, see :mod:`granular_dating.kinetics.expansion`).
    """

    t: np.ndarray
    u: np.ndarray
    a2: np.ndarray
    model: str
    delta: float
    options: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    expansion_time: float | None = None
    _collisions: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def collisions(self) -> np.ndarray:
        """Cumulative collisions per grain at each ``t`` (same shape as ``t``)."""
        if self._collisions is None:
            object.__setattr__(self, "_collisions", _expansion().fixed_volume_collisions(self))
        return self._collisions


def available_models() -> list[str]:
    """Names accepted by ``evolve(model=...)``."""
    return list(MODELS)


def _module(spec: ModelSpec):
    return importlib.import_module(spec.target.split(":")[0])


def _expansion():
    """:mod:`granular_dating.kinetics.expansion`, loaded on first use like the model modules
    (it builds on this module: ``evolve``, ``Evolution``, the checks)."""
    return importlib.import_module(f"{__name__}.expansion")


def get_solver(model: str):
    """Import and return the ``solve`` function of a model."""
    spec = MODELS[check_choice("model", model, tuple(MODELS))]
    return getattr(_module(spec), spec.target.split(":")[1])


def evolve_batch(
    t: np.ndarray, delta: np.ndarray, model: str = "sonine2", **options: Any
) -> tuple[np.ndarray, np.ndarray]:
    """Solve a model for many deltas at once: the hot path of the likelihood.

    Parameters
    ----------
    t : ndarray, shape (W, N)
        Times since the impact in units of tau_c(0), finite and >= 0 (not checked: the caller
        guarantees it).
    delta : ndarray, shape (W,)
        Dissipation parameters, in the model's ``delta_range``.
    model : str
        Model name; models with ``batched=True`` are vectorised, the others loop.

    Returns
    -------
    (u, a2) : tuple of ndarray, shape (W, N)
    """
    spec = MODELS[check_choice("model", model, tuple(MODELS))]
    t = np.atleast_2d(np.asarray(t, dtype=float))
    delta = np.asarray(delta, dtype=float).reshape(-1)
    if t.shape[0] != delta.shape[0]:
        raise InputError(f"t has {t.shape[0]} rows but delta has {delta.shape[0]} values")
    if spec.batched:
        return _module(spec).solve_batch(t, delta, **options)
    u = np.empty_like(t)
    a2 = np.empty_like(t)
    solver = get_solver(model)
    for i in range(t.shape[0]):
        uniq, inverse = np.unique(t[i], return_inverse=True)
        ui, ai = solver(uniq, float(delta[i]), **options)
        u[i] = np.asarray(ui)[inverse]
        a2[i] = np.asarray(ai)[inverse]
    return u, a2


def check_model_options(model: str, options: dict[str, Any]) -> ModelSpec:
    """The :class:`ModelSpec` of ``model``; raise :class:`InputError` for an unknown model, an
    option it does not take, or a ``"table"`` base that is not one of :data:`TABLE_BASES`."""
    spec = MODELS[check_choice("model", model, tuple(MODELS))]
    unknown = sorted(set(options) - set(spec.options))
    if unknown:
        allowed = ", ".join(spec.options) or "none"
        raise InputError(f"model {model!r} takes no option {unknown[0]!r} (options: {allowed})")
    if model == "table" and options.get("base") is not None:
        check_choice("base", options["base"], TABLE_BASES)
    return spec


def check_inputs(t: Any, delta: float | None, model: str, options: dict[str, Any]
                 ) -> tuple[ModelSpec, float, np.ndarray]:
    """The checks of :func:`evolve`: ``(spec, delta, t)`` or :class:`InputError` for an
    unknown model or option, a missing option, ``delta`` outside the model's range, or
    times outside ``[0, T_MAX]`` (``"haff"`` ignores ``delta``: NaN when ``None``)."""
    spec = check_model_options(model, options)
    for need in spec.needs:
        if options.get(need) is None:
            raise InputError(f"model {model!r} needs {need}=")
    if model == "haff":
        delta_f = float("nan") if delta is None else check_scalar("delta", delta, low=0.0)
    else:
        lo, hi = spec.delta_range
        delta_f = check_scalar("delta", delta, low=lo, high=hi)
    return spec, delta_f, check_array("t", t, low=0.0, high=T_MAX)


def evolve(t: Any, delta: float | None, model: str = "sonine2",
           expansion_time: float | None = None, **options: Any) -> Evolution:
    """Solve a forward model at the times ``t``.

    Parameters
    ----------
    t : array_like
        Times since the impact in units of ``tau_c(0)`` (>= 0, at most ``T_MAX``; any order,
        repeats allowed; a scalar gives 0-d arrays).
    delta : float
        Dissipation parameter ``delta = A alpha^(2/5) T0^(1/10)``, dimensionless, > 0
        (ignored by ``"haff"``, which may be given ``None``).
    model : str
        One of :func:`available_models`.
    expansion_time : float, optional
        Expansion time ``t_e`` of a homologously expanding cloud in units of ``tau_c(0)``
        (> 0, a plain number); ``None`` (default): fixed volume.  Only the models of
        :data:`granular_dating.kinetics.expansion.EXPANDING_MODELS` accept it.
    **options
        Model options: ``rtol=`` (ODE models), ``epsilon=`` (``"haff"``, in (0, 1]), ...

    Returns
    -------
    Evolution
        With ``.t``, ``.u`` (= T/T0), ``.a2`` and ``.collisions`` of the same shape as ``t``.

    Raises
    ------
    InputError
        A ``ValueError`` naming the bad parameter and its valid range.
    """
    if expansion_time is not None:
        return _expansion().evolve_expanding(t, delta, model, expansion_time, **options)
    spec, delta_f, t_arr = check_inputs(t, delta, model, options)
    if spec.batched:  # vectorised models take the times in any order, repeats included
        u, a2 = _module(spec).solve_batch(t_arr.reshape(1, -1), np.array([delta_f]), **options)
        return Evolution(t=t_arr, u=u.reshape(t_arr.shape), a2=a2.reshape(t_arr.shape),
                         model=model, delta=delta_f, options=dict(options))
    uniq, inverse = np.unique(t_arr.ravel(), return_inverse=True)
    u, a2 = get_solver(model)(uniq, delta_f, **options)
    u = np.asarray(u, dtype=float)[inverse].reshape(t_arr.shape)
    a2 = np.asarray(a2, dtype=float)[inverse].reshape(t_arr.shape)
    return Evolution(t=t_arr, u=u, a2=a2, model=model, delta=delta_f, options=dict(options))


__all__ = [
    "check_inputs",
    "check_model_options",
    "evolve",
    "evolve_batch",
    "Evolution",
    "available_models",
    "MODELS",
    "ModelSpec",
    "T_MAX",
    "TABLE_BASES",
    "DELTA_MIN",
    "DELTA_MAX",
    "get_solver",
]
