"""Forward models of an expanding cloud, and the number of collisions per grain.

A cloud thrown out by an impact expands homologously: bulk velocity ``H(t) r`` with
``H = 1/(t + t_e)``, density ``n/n0 = D(t) = (t_e/(t + t_e))^3`` (``docs/theory.md``, section
*Expanding clouds and collisional freeze-out*, eqs. (E1)-(E15)).  In units of ``tau_c(0)``
(``s = t/tau_c(0)``, ``s_e = t_e/tau_c(0)``):

* the drag on the peculiar velocities cools the gas, ``d ln u/ds = -2/(s + s_e)``, and does
  not change ``a2`` or ``a3`` (E5);
* every collision rate is multiplied by ``D(s)`` (E6-E8), and the restitution sees the
  running ``delta' = delta (2u)^(1/10)`` with the full ``u`` (E9);
* ``N(s)``, the cumulative collisions per grain, is ``int u^(1/2) rho(a2, a3) D ds`` with the
  exact collision-frequency factor :func:`collision_factor` (E10, E11).

The state integrated is ``(ln u_c, a2[, a3], N)`` with ``u = D^(2/3) u_c`` (the drag is
exact, the ODE carries the collisional part only) in ``tau = ln(1 + s)``, as the fixed-volume
closures do; after freeze-out the right-hand side vanishes like ``D^(4/3)`` and the
integration is trivial up to ``s = 1e15``.

Models that can expand: ``"closure"``, ``"closure3"``, ``"boltzmann"`` (the ``closure3``
base with its measured corrections of ``a2`` and ``u``, whose transient ramps are taken in
collisions, ``N``, instead of ``s``; the two agree in a fixed volume while ``u ~ 1``) and
``"haff"`` (constant restitution, closed form E15).  The others refuse ``expansion_time`` with an
:class:`~granular_dating.base.validation.InputError`.

Speed: one expanding ``closure3`` curve takes 10-25 ms (41 times up to 1e6 ``tau_c(0)``);
:func:`solve_batch` solves many clouds, each with its own ``delta``, ``s_e`` and times, in one
banded ODE run (measured on the shared 2-core machine: 0.27 s for 32 rows, against 1.1 s for
32 single solves at the same accuracy); :func:`forward_expanding` is the likelihood's forward
model of an expanding cloud (each walker has its own ``s_e = t_e/tau_c0``): the ODE for a
fixed ``t_e``, and for a sampled ``t_e`` the certified table over ``(delta, s_e, t)`` of
:mod:`granular_dating.kinetics.expansion_table` (microseconds per walker).

For a fixed volume, :func:`fixed_volume_collisions` integrates (E11) with ``D = 1`` over a
dense solution of any model (composite Simpson in ``ln(1 + s)``).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
from scipy.integrate import cumulative_simpson, solve_ivp

from ..base.validation import InputError, check_scalar
from ..physics.constants import b0, r0
from ..physics.moments import moment_poly
from . import T_MAX, Evolution, check_inputs, check_model_options, evolve
from .boltzmann import correct, correction
from .closure import check_options, moment_table
from .closure3 import nu
from .haff import a2_van_noije_ernst, inverse_haff_time

logger = logging.getLogger("granular_dating.kinetics.expansion")

#: Models that accept ``expansion_time=``.
EXPANDING_MODELS: tuple[str, ...] = ("closure", "closure3", "boltzmann", "haff")

#: Below this many collisions per grain still to come after the first epoch a cloud is
#: *frozen*: its ``a2`` no longer changes and cannot date the impact (docs/theory.md).
FROZEN_COLLISIONS: float = 1.0

#: Coefficients of rho(a2, a3) (E10): 1 + c_2 a2 + c_3 a3 + c_22 a2^2 + c_23 a2 a3 + c_33 a3^2.
RHO_COEFFICIENTS: dict[str, float] = {
    "a2": -1.0 / 16.0,
    "a3": -1.0 / 64.0,
    "a2a2": -15.0 / 1024.0,
    "a2a3": -35.0 / 2048.0,
    "a3a3": -105.0 / 16384.0,
}

#: Grid step in ln(1 + s) of the fixed-volume collision quadrature.
_QUAD_STEP: float = 1.0 / 32.0


def check_expansion_time(value: Any) -> float | None:
    """``expansion_time`` in units of ``tau_c(0)``: ``None`` or a finite float > 0.

    Raises
    ------
    InputError
        For a Quantity (the forward models are dimensionless; give a time in units to
        :class:`~granular_dating.cloud.scene.Cloud`), a non-number, NaN, infinity or ``<= 0``.
    """
    if value is None:
        return None
    if hasattr(value, "unit"):
        raise InputError(
            "expansion_time must be a plain number in units of tau_c(0), in (0, inf); got a "
            f"Quantity {value!s} (give times in units to Cloud(expansion_time=...))"
        )
    return check_scalar("expansion_time", value, low=0.0, low_inclusive=False)


def collision_factor(a2: Any, a3: Any = 0.0) -> Any:
    """``rho(a2, a3)``: collision frequency of ``f~`` over that of the Maxwellian (E10).

    Exact for ``f~ = phi (1 + a2 S2 + a3 S3)`` (polynomial-Gaussian integrals of ``|c12|``).
    """
    a2 = np.asarray(a2, dtype=float)
    a3 = np.asarray(a3, dtype=float)
    c = RHO_COEFFICIENTS
    return 1.0 + a2 * (c["a2"] + c["a2a2"] * a2 + c["a2a3"] * a3) + a3 * (c["a3"] + c["a3a3"] * a3)


def dilution(s: Any, s_e: float | None) -> Any:
    """``n(s)/n0 = (s_e/(s + s_e))^3`` (E2); 1 for a fixed volume (``s_e=None``)."""
    s = np.asarray(s, dtype=float)
    if s_e is None:
        return np.ones_like(s)
    return (s_e / (s + s_e)) ** 3


def elastic_total_collisions(s_e: float) -> float:
    """Collisions per grain of an elastic expanding cloud over all time: ``s_e/3`` (E12)."""
    return check_scalar("expansion_time", s_e, low=0.0, low_inclusive=False) / 3.0


def elastic_collisions_left(s: Any, s_e: float) -> Any:
    """Collisions per grain still to come after ``s`` in the elastic limit, ``(s_e/3) D(s)``."""
    return elastic_total_collisions(s_e) * dilution(s, s_e)


def elastic_freeze_out(s_e: float) -> float:
    """Time (units of tau_c(0)) when the elastic collision rate falls to ``H`` (E13)."""
    s_e = check_scalar("expansion_time", s_e, low=0.0, low_inclusive=False)
    return max(s_e ** (4.0 / 3.0) - s_e, 0.0)


# --------------------------------------------------------------------------- rates
def _collisional_rates(model: str, delta: float, restitution: Any):
    """``(n_state, rates, a_scale)``: per-``tau_c(0)`` collisional rates at density ``n0``.

    ``rates(u, a) -> (d ln u, d a, rho)`` for the Sonine coefficients ``a`` (``(a2,)`` or
    ``(a2, a3)``); the same equations as the fixed-volume solvers (``closure.solve``,
    ``closure3.solve_full``), which ``tests/test_expansion.py`` checks by the limit
    ``s_e -> infinity``.
    """
    dp0, _ = check_options(delta, 1e-8, restitution)
    if model == "closure":
        table = moment_table(restitution, (2, 4))

        def rates(u: float, a: np.ndarray):
            (a2,) = a
            c = table(dp0 * u**0.1)
            m2 = c[0, 0, 0] + a2 * (c[0, 1, 0] + a2 * c[0, 2, 0])
            m4 = c[1, 0, 0] + a2 * (c[1, 1, 0] + a2 * c[1, 2, 0])
            g = r0 * math.sqrt(u)
            return -0.5 * g * m2, (g * (m2 * (1.0 + a2) - m4 / 5.0),), collision_factor(a2)

        n_a = 1
        cheb = table.cheb
    else:
        table = moment_table(restitution, (2, 4, 6))
        n04, n24, n34 = (float(nu(k, 4)) for k in (0, 2, 3))
        n06, n26, n36 = (float(nu(k, 6)) for k in (0, 2, 3))

        def rates(u: float, a: np.ndarray):
            a2, a3 = a
            c = table(dp0 * u**0.1)
            m2, m4, m6 = (moment_poly(c[0], a2, a3), moment_poly(c[1], a2, a3),
                          moment_poly(c[2], a2, a3))
            g = b0 * math.sqrt(u)
            c4 = n04 + a2 * n24 + a3 * n34
            c6 = n06 + a2 * n26 + a3 * n36
            da2 = g * ((4.0 / 3.0) * m2 * c4 - m4) / n24
            da3 = (g * (2.0 * m2 * c6 - m6) - n26 * da2) / n36
            return -(2.0 / 3.0) * g * m2, (da2, da3), collision_factor(a2, a3)

        n_a = 2
        cheb = table.cheb
    a_scale = 0.3 if cheb is None else 0.5 * dp0
    return n_a, rates, a_scale


def solve_closure(
    t: np.ndarray,
    delta: float,
    s_e: float | None,
    *,
    model: str = "closure3",
    rtol: float = 1e-8,
    restitution: Any = "exact",
) -> dict[str, np.ndarray]:
    """Solve an expanding closure at sorted distinct times ``t >= 0`` (units of tau_c(0)).

    ``s_e=None`` is a fixed volume (``D = 1``, no drag): the fixed-volume closure with the
    collision count (E11) integrated alongside.

    Returns
    -------
    dict
        ``u``, ``a2``, ``a3`` (zeros for ``"closure"``), ``collisions`` (per grain).
    """
    t = np.asarray(t, dtype=float)
    _, rtol = check_options(delta, rtol, restitution)
    n_a, rates, a_scale = _collisional_rates(model, delta, restitution)

    def rhs(tau: float, y: np.ndarray) -> list[float]:
        s = math.expm1(tau)
        d = 1.0 if s_e is None else (s_e / (s + s_e)) ** 3
        d23 = 1.0 if s_e is None else (s_e / (s + s_e)) ** 2
        u = math.exp(y[0]) * d23
        dlnu, da, rho = rates(u, y[1:1 + n_a])
        k = (1.0 + s) * d  # ds/dtau times the dilution
        return [k * dlnu] + [k * x for x in da] + [k * math.sqrt(u) * float(rho)]

    tau = np.log1p(t)
    n_t = t.size
    y_out = np.zeros((n_a + 2, n_t))
    pos = tau > 0
    if np.any(pos):
        atol_a = rtol * 1e-3 * a_scale
        atol = [rtol * 1e-3] + [atol_a] * n_a + [rtol * 1e-3]
        sol = solve_ivp(rhs, (0.0, float(tau[-1])), np.zeros(n_a + 2), method="LSODA",
                        t_eval=tau[pos], rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(
                f"expanding {model} ODE failed at delta={delta:g}, s_e={s_e}: {sol.message}")
        y_out[:, pos] = sol.y
    u = np.exp(y_out[0]) * dilution(t, s_e) ** (2.0 / 3.0)
    a3 = y_out[2] if n_a == 2 else np.zeros(n_t)
    return {"u": u, "a2": y_out[1], "a3": a3, "collisions": y_out[-1]}


def solve_batch(t: np.ndarray, delta: np.ndarray, s_e: np.ndarray, *, rtol: float = 1e-9,
                restitution: Any = "exact") -> dict[str, np.ndarray]:
    """The expanding ``closure3`` for many clouds at once, each with its own ``delta`` and
    ``s_e``, at its own times (the shape a likelihood needs: one row per walker).

    One LSODA run of ``W`` interleaved blocks ``(ln u_c, a2, a3, N)`` (banded Jacobian,
    bandwidth 3, cost linear in ``W``), dense output read at every row's times.  LSODA's error
    norm is an RMS over all components, hence the tighter default ``rtol``;
    ``tests/test_expansion.py`` checks the rows against :func:`solve_closure`.

    Parameters
    ----------
    t : ndarray, shape (W, N)
        Times ``>= 0`` in units of ``tau_c(0)`` (any order).
    delta, s_e : ndarray, shape (W,)
        Dissipation parameters in ``(0, 0.5]`` and expansion times ``> 0`` (units of
        ``tau_c(0)``); not checked (the caller guarantees them).

    Returns
    -------
    dict
        ``u``, ``a2``, ``a3``, ``collisions``, each of shape ``(W, N)``.
    """
    t = np.atleast_2d(np.asarray(t, dtype=float))
    delta = np.asarray(delta, dtype=float).reshape(-1)
    s_e = np.asarray(s_e, dtype=float).reshape(-1)
    w = delta.size
    dp0 = delta * 2.0**0.1
    table = moment_table(restitution, (2, 4, 6))
    n04, n24, n34 = (float(nu(k, 4)) for k in (0, 2, 3))
    n06, n26, n36 = (float(nu(k, 6)) for k in (0, 2, 3))
    a_scale = 0.3 * np.ones(w) if table.cheb is None else 0.5 * dp0

    def rhs(tau: float, y: np.ndarray) -> np.ndarray:
        y = y.reshape(w, 4)
        s = math.expm1(tau)
        lam = s_e / (s + s_e)
        u = np.exp(y[:, 0]) * lam * lam
        a2, a3 = y[:, 1], y[:, 2]
        c = np.moveaxis(table.many(dp0 * u**0.1), 0, -1)  # (3, 3, 3, W)
        m2, m4, m6 = (moment_poly(c[k], a2, a3) for k in range(3))
        g = b0 * np.sqrt(u)
        c4 = n04 + a2 * n24 + a3 * n34
        c6 = n06 + a2 * n26 + a3 * n36
        da2 = g * ((4.0 / 3.0) * m2 * c4 - m4) / n24
        da3 = (g * (2.0 * m2 * c6 - m6) - n26 * da2) / n36
        k = (1.0 + s) * lam**3
        rho = collision_factor(a2, a3)
        return (k[:, None] * np.stack([-(2.0 / 3.0) * g * m2, da2, da3, np.sqrt(u) * rho],
                                      axis=1)).ravel()

    tau = np.log1p(t)
    tau_max = float(np.max(tau)) if tau.size else 0.0
    y = np.zeros((w, 4) + t.shape[1:])
    if tau_max > 0:
        atol = np.stack([np.full(w, rtol * 1e-3), rtol * 1e-3 * a_scale, rtol * 1e-3 * a_scale,
                         np.full(w, rtol * 1e-3)], axis=1).ravel()
        sol = solve_ivp(rhs, (0.0, tau_max), np.zeros(4 * w), method="LSODA", rtol=rtol,
                        atol=atol, lband=3, uband=3, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"expanding closure3 batch ODE failed: {sol.message}")
        for i in range(w):
            pos = tau[i] > 0
            if np.any(pos):
                y[i][:, pos] = sol.sol(tau[i][pos]).reshape(w, 4, -1)[i]
    lam = s_e[:, None] / (t + s_e[:, None])
    return {"u": np.exp(y[:, 0]) * lam**2, "a2": y[:, 1], "a3": y[:, 2],
            "collisions": y[:, 3]}


#: Models a fit of an expanding cloud can use (:func:`forward_expanding`).
FIT_MODELS: tuple[str, ...] = ("closure3", "boltzmann")


def forward_expanding(tau: np.ndarray, delta: np.ndarray, s_e: np.ndarray, model: str,
                      options: dict[str, Any] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` of many expanding clouds at once, the likelihood's forward model.

    Parameters
    ----------
    tau : ndarray, shape (W, N)
        Times since the impact in units of each row's ``tau_c(0)``, >= 0.
    delta, s_e : ndarray, shape (W,)
        Dissipation parameters and expansion times (units of ``tau_c(0)``).
    model : str
        One of :data:`FIT_MODELS` (``"boltzmann"``: its correction on the ``closure3``
        base, ramped in collisions).
    options : dict, optional
        ``rtol``, ``restitution`` (``closure3``); other keys are ignored (the table of a
        sampled ``t_e`` is :func:`granular_dating.kinetics.expansion_table.solve_batch`).

    Raises
    ------
    InputError
        Another model, or an ODE failure (the likelihood then refuses the rows one by one).
    """
    if model not in FIT_MODELS:
        raise InputError(f"a fit of an expanding cloud needs model in {FIT_MODELS}, got "
                         f"{model!r}")
    opts = {k: v for k, v in (options or {}).items() if k in ("rtol", "restitution")}
    try:
        if model == "boltzmann":
            corr = correction()
            out = solve_batch(tau, delta, s_e, restitution=corr.restitution,
                              **{k: v for k, v in opts.items() if k == "rtol"})
            return correct(out["collisions"], out["u"], out["a2"],
                           np.asarray(delta, dtype=float)[:, None], corr)
        out = solve_batch(tau, delta, s_e, **opts)
    except RuntimeError as exc:
        raise InputError(f"expanding forward model failed: {exc}") from None
    return out["u"], out["a2"]


def solve_haff(t: np.ndarray, epsilon: float, s_e: float | None) -> dict[str, np.ndarray]:
    """Haff's law in an expanding cloud, closed form (E15); ``s_e=None``: fixed volume."""
    t = np.asarray(t, dtype=float)
    gamma = inverse_haff_time(epsilon)
    a2 = a2_van_noije_ernst(epsilon)
    rho = float(collision_factor(a2))
    if s_e is None:
        arg = gamma * t  # fixed volume: exp(gamma N/rho) = 1 + gamma s
        u = (1.0 + arg) ** -2.0
    else:
        d = dilution(t, s_e)
        arg = (gamma * s_e / 3.0) * -np.expm1(3.0 * np.log1p(-t / (t + s_e)))  # 1 - D, exact
        u = d ** (2.0 / 3.0) / (1.0 + arg) ** 2
    collisions = (rho / gamma) * np.log1p(arg) if gamma > 0 else rho * (
        t if s_e is None else (s_e / 3.0) * (1.0 - dilution(t, s_e)))
    return {"u": u, "a2": np.full_like(t, a2), "a3": np.zeros_like(t), "collisions": collisions}


# --------------------------------------------------------------------------- entry points
def evolve_expanding(t: Any, delta: float | None, model: str, expansion_time: Any,
                     **options: Any) -> Evolution:
    """:func:`granular_dating.kinetics.evolve` for an expanding cloud (``expansion_time``
    in units of ``tau_c(0)``); see the module docstring."""
    s_e = check_expansion_time(expansion_time)
    check_model_options(model, options)
    if model not in EXPANDING_MODELS:
        raise InputError(
            f"model {model!r} cannot describe an expanding cloud (expansion_time=); "
            f"models that can: {', '.join(EXPANDING_MODELS)}")
    _, delta_f, t_arr = check_inputs(t, delta, model, options)
    uniq, inverse = np.unique(t_arr.ravel(), return_inverse=True)
    if model == "haff":
        out = solve_haff(uniq, options["epsilon"], s_e)
    elif model == "boltzmann":
        corr = correction()
        out = solve_closure(uniq, delta_f, s_e, model=corr.base, restitution=corr.restitution,
                            **options)
        out["u"], out["a2"] = correct(out["collisions"], out["u"], out["a2"], delta_f, corr)
    else:
        out = solve_closure(uniq, delta_f, s_e, model=model, **options)

    def back(x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float)[inverse].reshape(t_arr.shape)

    return Evolution(t=t_arr, u=back(out["u"]), a2=back(out["a2"]), model=model,
                     delta=delta_f, options=dict(options), expansion_time=s_e,
                     _collisions=back(out["collisions"]))


def fixed_volume_collisions(evo: Evolution) -> np.ndarray:
    """Cumulative collisions per grain of a fixed-volume solution at its times (E11, D = 1).

    ``"haff"`` is closed form (E15); the closures (and ``"boltzmann"``, through its base)
    integrate (E11) in their own ODE (:func:`solve_closure` with ``s_e=None``).  For the
    other models the model is solved again on a grid of step ``1/32`` in ``ln(1 + s)``
    joined with the requested times, and ``e^tau u^(1/2) rho(a2)`` is integrated by the
    composite Simpson rule (``rho`` with ``a3 = 0``; these models carry no ``a3``).
    """

    t = np.asarray(evo.t, dtype=float)
    uniq, inverse = np.unique(t.ravel(), return_inverse=True)
    if evo.model == "haff":
        n_uniq = solve_haff(uniq, evo.options["epsilon"], None)["collisions"]
        return n_uniq[inverse].reshape(t.shape)
    if evo.model in ("closure", "closure3", "boltzmann"):
        opts = dict(evo.options)
        base = evo.model
        if base == "boltzmann":
            base, opts["restitution"] = correction().base, correction().restitution
        n_uniq = solve_closure(uniq, evo.delta, None, model=base, **opts)["collisions"]
        return n_uniq[inverse].reshape(t.shape)
    return quadrature_collisions(evo)


def quadrature_collisions(evo: Evolution) -> np.ndarray:
    """(E11) with ``D = 1`` by Simpson's rule over a dense solve of ``evo``'s model."""
    t = np.asarray(evo.t, dtype=float)
    uniq, inverse = np.unique(t.ravel(), return_inverse=True)
    tau_req = np.log1p(uniq)
    tau_max = float(tau_req[-1]) if uniq.size else 0.0
    n_grid = max(int(math.ceil(tau_max / _QUAD_STEP)), 2)
    tau = np.union1d(np.linspace(0.0, tau_max, n_grid + 1), tau_req)
    s = np.expm1(tau)
    dense = evolve(s, None if np.isnan(evo.delta) else evo.delta, model=evo.model,
                   **evo.options)
    f = np.exp(tau) * np.sqrt(dense.u) * collision_factor(dense.a2)
    cum = np.concatenate([[0.0], cumulative_simpson(f, x=tau)]) if tau.size > 2 else np.concatenate(
        [[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(tau))])
    n_uniq = cum[np.searchsorted(tau, tau_req)]
    return n_uniq[inverse].reshape(t.shape)


def collisions_left(t1: Any, s_e: float | None, delta: float | None = None,
                    model: str = "closure3", **options: Any) -> float:
    """Collisions per grain still to come after the age ``t1`` (units of tau_c(0)).

    ``inf`` for a fixed volume (``s_e=None``).  With ``delta=None`` the elastic limit
    ``(s_e/3) D(t1)`` (E12) is returned, an upper bound up to the factor ``rho`` (at most
    0.3 % above it for ``delta <= 0.3``); otherwise the model's own count, ``N(inf) - N(t1)``
    with ``N(inf)`` taken at ``s = 1e15``.
    """
    t1 = check_scalar("t1", t1, low=0.0)
    if s_e is None:
        return math.inf
    s_e = check_expansion_time(s_e)
    if delta is None and model != "haff":
        return float(elastic_collisions_left(t1, s_e))
    evo = evolve(np.array([t1, T_MAX]), delta, model=model, expansion_time=s_e, **options)
    return float(max(evo.collisions[1] - evo.collisions[0], 0.0))


def is_frozen(t1: Any, s_e: float | None, threshold: float = FROZEN_COLLISIONS,
              **kwargs: Any) -> bool:
    """Whether fewer than ``threshold`` collisions per grain are left after ``t1``."""
    return collisions_left(t1, s_e, **kwargs) < threshold


__all__ = [
    "EXPANDING_MODELS",
    "FIT_MODELS",
    "forward_expanding",
    "FROZEN_COLLISIONS",
    "RHO_COEFFICIENTS",
    "check_expansion_time",
    "collision_factor",
    "collisions_left",
    "dilution",
    "elastic_collisions_left",
    "elastic_freeze_out",
    "elastic_total_collisions",
    "evolve_expanding",
    "fixed_volume_collisions",
    "is_frozen",
    "solve_batch",
    "solve_closure",
    "solve_haff",
]
