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

from ..base.validation import InputError, check_array, check_choice, check_scalar
from .validity import validity as _measured_validity

#: Largest time (units of tau_c(0)) any model accepts.
T_MAX: float = 1e15
#: Smallest and largest delta the models accept (documented limits; the physics is
#: validated on a narrower range, see ``docs/validation.md``).
DELTA_MIN: float = 1e-12
DELTA_MAX: float = 0.5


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
    #: Whether the solver has a vectorised ``solve_batch(t[W, N], delta[W], **options)``.
    batched: bool = False
    #: The model whose physics this one has, for its measured validity ("" = itself):
    #: ``"table"`` that of its default base, ``"auto"`` that of the most accurate model.
    physics: str = ""
    #: Whether a certified ``"table"`` can be built on this model (:data:`TABLE_BASES`).
    table_base: bool = False
    #: Whether the solver takes any restitution law (``restitution=``, :data:`LAW_MODELS`).
    accepts_law: bool = False
    #: Rank among the reference models of ``"auto"``, 0 the most accurate (``None``: never
    #: a reference; :data:`granular_dating.kinetics.auto.REFERENCES`).
    reference_rank: int | None = None
    #: Relative cost per call on 50 times, the table 1 (``benchmarks/bench_models.py``;
    #: ``None``: not a candidate of ``"auto"``).
    cost: float | None = None

    @property
    def validity(self):
        """The measured accuracy against direct simulation (:mod:`.validity`, shipped in
        ``granular_dating/data/validity.json``, docs/validation.md)."""
        return _measured_validity(self.physics or self.name)

    @property
    def valid_delta(self) -> tuple[float, float]:
        """Range of delta where the model's physics was measured to be within the direct
        simulation's error: ``(0, delta_max_within_error)`` (all models tend to the exact
        linear theory as delta -> 0); ``(0, 0)`` if it was never within."""
        return (0.0, float(self.validity.delta_max_within_error))

    @property
    def error_note(self) -> str:
        """One line on the measured error of the model against direct simulation."""
        v = self.validity
        if not v.by_delta:
            return v.note
        e_a2, e_u = v.error(min(v.by_delta), max(v.by_delta))
        return (f"{v.note}; largest deviation |da2| {e_a2:.2g}, |du/u| {e_u:.2g} for delta "
                f"<= {max(v.by_delta):g}, docs/validation.md")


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
            table_base=True,
            cost=20.0,
        ),
        ModelSpec(
            "sonine2",
            "granular_dating.kinetics.sonine2:solve",
            "the second-order Sonine theory of [BP01], coefficients corrected",
            options=("rtol",),
            # beyond 0.3 the truncated theory leaves the regime of a distribution
            # (a2 reaches 1.08 at delta = 0.5); [BP01] studies delta <= 0.2
            delta_range=(DELTA_MIN, 0.3),
            table_base=True,
            reference_rank=3,
            cost=500.0,
        ),
        ModelSpec(
            "closure",
            "granular_dating.kinetics.closure:solve",
            "a2 closure with collision moments not expanded in delta' (quadrature)",
            options=("rtol", "restitution"),
            table_base=True,
            accepts_law=True,
            reference_rank=2,
            cost=500.0,
        ),
        ModelSpec(
            "closure3",
            "granular_dating.kinetics.closure3:solve",
            "a2 + a3 closure with untruncated collision moments",
            options=("rtol", "restitution"),
            table_base=True,
            accepts_law=True,
            reference_rank=1,
            cost=1500.0,
        ),
        ModelSpec(
            "boltzmann",
            "granular_dating.kinetics.boltzmann:solve",
            "model measured against direct simulation of the Boltzmann equation",
            options=("rtol",),
            delta_range=(DELTA_MIN, 0.3),  # the simulations end at 0.3
            table_base=True,
            reference_rank=0,
            cost=500.0,
        ),
        ModelSpec(
            "table",
            "granular_dating.kinetics.table:solve",
            "fast interpolation of a precomputed model over (delta, ln t)",
            options=("base", "law"),
            batched=True,
            physics="sonine2",
            cost=1.0,
        ),
        ModelSpec(
            "auto",
            "granular_dating.kinetics.auto:solve",
            "the cheapest model within a requested error (options tolerance=, delta_max=)",
            options=("tolerance", "delta_max", "rtol"),
            physics="boltzmann",
        ),
    )
}

#: Models a ``"table"`` can be built from (``kinetics.table.BASES``): ``ModelSpec.table_base``.
TABLE_BASES: tuple[str, ...] = tuple(n for n, spec in MODELS.items() if spec.table_base)
#: Models that take any restitution law (``restitution=`` a callable of ``x``), most
#: accurate first: ``ModelSpec.accepts_law``.
LAW_MODELS: tuple[str, ...] = tuple(sorted(
    (n for n, spec in MODELS.items() if spec.accepts_law),
    key=lambda n: (MODELS[n].reference_rank is None, MODELS[n].reference_rank or 0)))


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
    method : str
        ``"table"`` (interpolated in the model's certified table) or ``"direct"`` (solved).
    """

    t: np.ndarray
    u: np.ndarray
    a2: np.ndarray
    model: str
    delta: float
    options: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    expansion_time: float | None = None
    _collisions: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: ``"table"`` when interpolated in the model's certified table, else ``"direct"``.
    method: str = "direct"

    @property
    def collisions(self) -> np.ndarray:
        """Cumulative collisions per grain at each ``t`` (same shape as ``t``)."""
        if self._collisions is None:
            object.__setattr__(self, "_collisions", _expansion().fixed_volume_collisions(self))
        return self._collisions


#: Models a table can serve: ``evolve`` (and a fit) with one of these names and no options
#: uses its certified table unless ``accelerate=False`` (``docs/performance.md``).
ACCELERATED: tuple[str, ...] = TABLE_BASES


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

    The model is evaluated as named (a fit has already chosen ``"table"`` or the direct
    solve, :func:`granular_dating.kinetics.auto.resolve`): no acceleration here.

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
    option it does not take, or a ``"table"`` base that is not one of :data:`TABLE_BASES`.

    ``accelerate`` (a fit's and a scene's ``[model]`` option, :func:`evolve`'s argument) is
    accepted for every model, ``expansion_time`` (an expanding cloud, in units of the fit's
    time) for the models of :data:`granular_dating.kinetics.expansion.EXPANDING_MODELS`."""
    spec = MODELS[check_choice("model", model, tuple(MODELS))]
    # "accelerate" is the fit's choice of method for any model, not a solver option
    extra = {"accelerate"}
    if "expansion_time" in options and model in _expansion().EXPANDING_MODELS:
        extra.add("expansion_time")
    unknown = sorted(set(options) - set(spec.options) - extra)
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
        # a measured law's shape (physics.laws) states how far its moments are computed
        dp_max = getattr(options.get("restitution"), "delta_prime_max", None)
        if dp_max is not None and "restitution" in spec.options:
            hi = max(hi, float(dp_max) / 2.0**0.1)
        delta_f = check_scalar("delta", delta, low=lo, high=hi)
    return spec, delta_f, check_array("t", t, low=0.0, high=T_MAX)


_F8 = np.dtype(float)


def _evolution(t: np.ndarray, u: np.ndarray, a2: np.ndarray, model: str, delta: float,
               method: str) -> Evolution:
    """An :class:`Evolution` without the frozen dataclass's per-field ``__setattr__`` (the
    fast path: ~0.2 us instead of ~2 us); equal to ``Evolution(t, u, a2, model, delta,
    method=method)``."""
    ev = _NEW(Evolution)
    _SETATTR(ev, "__dict__", {"t": t, "u": u, "a2": a2, "model": model, "delta": delta,
                              "options": {}, "expansion_time": None, "_collisions": None,
                              "method": method})
    return ev


_NEW = object.__new__
_SETATTR = object.__setattr__


def _table_base(model: str, options: dict[str, Any], accelerate: bool) -> str | None:
    """The base of the table that serves ``evolve(model, **options)``, or ``None``."""
    if model == "table":
        base = options.get("base", "sonine2")
        return base if set(options) <= {"base"} and base in ACCELERATED else None
    if accelerate and not options and model in ACCELERATED:
        return model
    return None


def law_arguments(law: Any, initial_temperature: Any, model: str, delta: Any,
                  options: dict[str, Any]) -> tuple[float | None, dict[str, Any], bool]:
    """``(delta, options, constant)`` that make ``model`` solve the gas of a restitution law.

    For a one-scale law ``delta = delta_eff = (sqrt(T0)/v_c)^(1/5)`` and
    ``restitution = law.restitution()`` (``docs/theory.md``, "Restitution laws"); the
    viscoelastic law gives its ``delta`` and keeps every model; a constant law is Haff's gas
    (``"haff"`` with ``epsilon``, or a closure with the constant coefficient).
    """
    from ..physics.laws import (  # deferred: physics.laws, 3.4 s
        LAW_DELTA_PRIME_MAX,
        Constant,
        Viscoelastic,
        is_law,
    )

    if not is_law(law):
        raise InputError(f"law must be a restitution law of granular_dating.physics.laws, "
                         f"got {type(law).__name__}")
    if delta is not None:
        raise InputError("give either delta or law= (with initial_temperature=), not both")
    if "restitution" in options or "epsilon" in options:
        raise InputError("law= sets the restitution; do not give restitution= or epsilon=")
    if isinstance(law, Constant):
        if model == "haff":
            return None, {**options, "epsilon": law.value}, True
        if model in LAW_MODELS:
            return 1.0, {**options, "restitution": law.restitution()}, True
        raise InputError(f"a constant restitution law needs model 'haff' or one of "
                         f"{', '.join(LAW_MODELS)}, got {model!r}")
    if initial_temperature is None:
        raise InputError(f"law= of kind {law.kind!r} needs initial_temperature= (m2/s2)")
    d = law.delta(initial_temperature)
    if isinstance(law, Viscoelastic):
        return d, dict(options), False
    if model not in LAW_MODELS:
        raise InputError(f"model {model!r} knows only the viscoelastic law; a {law.kind} law "
                         f"needs one of {', '.join(LAW_MODELS)}")
    d_max = LAW_DELTA_PRIME_MAX / 2.0**0.1
    if d > d_max:
        raise InputError(f"theta0 = {law.theta0(initial_temperature):.4g} of the {law.kind} "
                         f"law is above {2.0**0.5 * d_max**5:.4g}, the largest theta0 "
                         f"(delta_eff <= {d_max:.4g}) for which its collision moments are "
                         "computed")
    return d, {**options, "restitution": law.restitution()}, False


def evolve(t: Any, delta: float | None = None, model: str = "sonine2",
           expansion_time: float | None = None, accelerate: bool = True,
           *, law: Any = None, initial_temperature: Any = None,
           **options: Any) -> Evolution:
    """Solve a forward model at the times ``t``.

    Parameters
    ----------
    t : array_like
        Times since the impact in units of ``tau_c(0)`` (>= 0, at most ``T_MAX``; any order,
        repeats allowed; a scalar gives 0-d arrays).
    delta : float
        Dissipation parameter ``delta = A alpha^(2/5) T0^(1/10)``, dimensionless, > 0
        (ignored by ``"haff"``, which may be given ``None``).  Not given with ``law=``.
    law : restitution law, optional
        A law of :mod:`granular_dating.physics.laws`; then ``initial_temperature`` (m2/s2,
        a Quantity or a float in m2/s2) gives ``delta = law.delta(T0)`` and the model solves
        that law's gas (:func:`law_arguments`: ``"closure"``/``"closure3"`` for any law,
        every model for the viscoelastic law, ``"haff"`` too for a constant one).  The
        returned ``Evolution.delta`` is ``delta_eff`` (NaN for a constant law).
    initial_temperature : Quantity or float, optional
        ``T0`` for ``law=``.
    model : str
        One of :func:`available_models`.
    expansion_time : float, optional
        Expansion time ``t_e`` of a homologously expanding cloud in units of ``tau_c(0)``
        (> 0, a plain number); ``None`` (default): fixed volume.  Only the models of
        :data:`granular_dating.kinetics.expansion.EXPANDING_MODELS` accept it.
    accelerate : bool
        For a fixed volume, a model a table can serve (:data:`ACCELERATED`), given without
        options, is interpolated in its certified table (``kinetics.table``: stated error at
        most 1e-6 in ``a2`` and in ``u/u_model - 1``) where the table covers ``(delta, t)``,
        and solved directly elsewhere.  ``False``, or any option (e.g. ``rtol=``), solves it
        directly.
    **options
        Model options: ``rtol=`` (ODE models), ``epsilon=`` (``"haff"``, in (0, 1]), ...

    Returns
    -------
    Evolution
        With ``.t``, ``.u`` (= T/T0), ``.a2`` and ``.collisions`` of the same shape as ``t``,
        and ``.method`` (``"table"`` or ``"direct"``).

    Raises
    ------
    InputError
        A ``ValueError`` naming the bad parameter and its valid range.
    """
    if law is not None:
        delta, options, constant = law_arguments(law, initial_temperature, model, delta,
                                                 options)
        ev = evolve(t, delta, model, expansion_time, accelerate, **options)
        if constant and delta is not None:
            object.__setattr__(ev, "delta", float("nan"))
        return ev
    if initial_temperature is not None:
        raise InputError("initial_temperature= is used only with law=")
    if expansion_time is not None:
        return _expansion().evolve_expanding(t, delta, model, expansion_time, **options)
    base = (model if accelerate and not options and model in ACCELERATED
            else _table_base(model, options, accelerate))
    if (base is not None and type(t) is np.ndarray and t.ndim == 1 and t.dtype == _F8
            and isinstance(delta, float)):
        # fast path of one curve: these checks and the compiled loop's own check of t
        fast = _FAST.get(base)
        if fast is None:
            table = _module(MODELS["table"])  # (imported by name: table imports this module)
            fast = _FAST[base] = (table.DELTA_MIN, table.delta_max(base), table.curve)
        if fast[0] <= delta <= fast[1]:
            out = fast[2](t, delta, base)
            if out is not None:
                return _evolution(t, out[0], out[1], model, delta, "table")
    spec, delta_f, t_arr = check_inputs(t, delta, model, options)
    if base is not None:
        table = _module(MODELS["table"])
        u, a2 = table.solve_batch(t_arr.reshape(1, -1), np.array([delta_f]), base=base)
        inside = (table.DELTA_MIN <= delta_f and t_arr.size
                  and float(np.max(t_arr)) <= table.T_MAX_TABLE)
        return Evolution(t=t_arr, u=u.reshape(t_arr.shape), a2=a2.reshape(t_arr.shape),
                         model=model, delta=delta_f, options=dict(options),
                         method="table" if inside else "direct")
    if spec.batched:  # vectorised models take the times in any order, repeats included
        u, a2 = _module(spec).solve_batch(t_arr.reshape(1, -1), np.array([delta_f]), **options)
        return Evolution(t=t_arr, u=u.reshape(t_arr.shape), a2=a2.reshape(t_arr.shape),
                         model=model, delta=delta_f, options=dict(options))
    uniq, inverse = np.unique(t_arr.ravel(), return_inverse=True)
    u, a2 = get_solver(model)(uniq, delta_f, **options)
    u = np.asarray(u, dtype=float)[inverse].reshape(t_arr.shape)
    a2 = np.asarray(a2, dtype=float)[inverse].reshape(t_arr.shape)
    return Evolution(t=t_arr, u=u, a2=a2, model=model, delta=delta_f, options=dict(options))


def evolve_mixture(t: Any, delta: float | None, radii: Any, fractions: Any,
                   model: str = "closure3", law: Any = None, **options: Any):
    """Free cooling of a mixture of grain sizes: ``T_k(t)/T0``, ``a2_k(t)`` per class.

    See :func:`granular_dating.kinetics.mixture.evolve_mixture` (loaded on first use: its
    kernel is compiled with numba): ``t`` in units of the mixture's mean collision time at
    ``t = 0``, ``delta`` of class 0 with itself at ``T0``, ``radii`` relative to class 0,
    number ``fractions``, ``model`` ``"closure3"`` (Sonine ``a2_k``, ``a3_k``), ``"closure"``
    (``a2_k``) or ``"maxwell"``.

    Returns
    -------
    MixtureEvolution
        ``.t``, ``.u`` (K, n) = ``T_k/T0``, ``.a2`` (K, n), ``.collisions`` (n,).
    """
    mixture = importlib.import_module(f"{__name__}.mixture")
    return mixture.evolve_mixture(t, delta, radii, fractions, model, law, **options)


#: Per base, on first use: the table's delta range and ``table.curve`` (the fast path).
_FAST: dict[str, tuple[float, float, Any]] = {}


__all__ = [
    "ACCELERATED",
    "check_inputs",
    "check_model_options",
    "evolve",
    "evolve_batch",
    "evolve_mixture",
    "law_arguments",
    "LAW_MODELS",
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
