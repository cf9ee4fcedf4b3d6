"""The forward model's own error as a term of the likelihood (``model_error = "include"``).

A dating model is not the Boltzmann equation: its stated error (``docs/validation.md``,
:mod:`granular_dating.kinetics.validity`) is an envelope over ``(delta, t)``,

    s_a2(t) = a2_rel(delta) |a2_model(t)| + a2_abs(delta),      s_u = u_rel(delta) |T_model(t)|,

(``boltzmann`` states ``a2_rel``, ``a2_abs``, ``u_rel`` per simulated delta; a model without a
stated bound has ``a2_rel = 0`` and its largest measured deviation at each simulated delta;
linear in delta between the nodes; a table adds its own numerical error).  The likelihood
takes it as one *fully correlated* systematic per quantity (``docs/dating.md``, "The model's
error"): the truth is ``model + b_a2 s_a2(t) + b_u s_u(t)`` with ``b ~ N(0, 1)`` independent, so the
residuals ``r = model - data`` have the covariance ``C = D + S S^T`` (``D`` the data's,
``S`` the ``(n, 2)`` envelopes), of rank 2 above the data's.  Marginalised analytically
(Woodbury; Sherman-Morrison when only one quantity is measured):

    r^T C^-1 r = r^T D^-1 r - v^T M^-1 v,       ln det C = ln det D + ln det M,
    v = S^T D^-1 r,                              M = 1 + S^T D^-1 S   (2 x 2).

Everything here is plain floats and numpy; the compiled path
(:mod:`granular_dating.inference.fastlike`) accumulates the same sums per walker.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..base.validation import InputError
from ..kinetics.auto import model_error_prefix
from ..kinetics.validity import validity

#: Values of ``[model] model_error`` / ``fit(..., model_error=)``.
MODEL_ERROR_CHOICES: tuple[str, ...] = ("ignore", "include")


def check_choice(value: Any, where: str = "model_error") -> str | None:
    """``value`` as one of :data:`MODEL_ERROR_CHOICES` (None: the default, see
    :func:`with_model_error`), else an :class:`InputError`."""
    if value is None:
        return None
    if not isinstance(value, str) or value not in MODEL_ERROR_CHOICES:
        raise InputError(f"{where} must be one of {', '.join(map(repr, MODEL_ERROR_CHOICES))}, "
                         f"got {value!r}")
    return value


@dataclass(frozen=True, eq=False)  # arrays: compare record() instead
class ModelError:
    """The envelope of a model's error over ``(delta, t)``, in the likelihood's units.

    Attributes
    ----------
    model : str
        The physics model whose error it is.
    a2_rel : ndarray (K,)
        Part of the ``a2`` error proportional to ``|a2_model|``, at the nodes.
    delta_grid : ndarray (K,)
        Increasing ``delta`` nodes (dimensionless); the envelope is linear between them and
        constant beyond them.
    a2_abs : ndarray (K,)
        Absolute ``a2`` error at the nodes.
    u_rel : ndarray (K,)
        Relative error of ``u = T/T0`` at the nodes (times ``|T_model|`` in the likelihood).
    source : str
        Where the numbers come from (for ``model_info``).
    """

    model: str
    a2_rel: np.ndarray
    delta_grid: np.ndarray
    a2_abs: np.ndarray
    u_rel: np.ndarray
    source: str

    def at(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(a2_abs, u_rel, a2_rel)`` at ``delta`` (array of any shape)."""
        d = np.asarray(delta, dtype=float)
        return (np.interp(d, self.delta_grid, self.a2_abs),
                np.interp(d, self.delta_grid, self.u_rel),
                np.interp(d, self.delta_grid, self.a2_rel))

    def envelopes(self, delta: np.ndarray, a2m: np.ndarray, tm: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        """``(s_a2, s_T)`` of shape ``(W, N)`` for walkers' ``delta (W,)`` and their model
        ``a2``, ``T`` at the epochs ``(W, N)``."""
        a_abs, u_rel, a_rel = self.at(delta)
        return (a_rel[:, None] * np.abs(a2m) + a_abs[:, None], u_rel[:, None] * np.abs(tm))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``([K], delta_grid, stacked (a2_abs, u_rel, a2_rel))`` for the compiled kernel."""
        return (np.array([float(self.delta_grid.size)]),
                np.ascontiguousarray(self.delta_grid, dtype=float),
                np.ascontiguousarray(np.stack([self.a2_abs, self.u_rel, self.a2_rel]),
                                     dtype=float))

    def record(self) -> dict[str, Any]:
        """JSON-ready description (``summary.json["model_info"]["model_error"]``)."""
        return {"mode": "include", "form": "fully correlated offset per quantity, "
                "marginalised analytically (docs/dating.md)", "model": self.model,
                "a2_rel": self.a2_rel.tolist(), "delta": self.delta_grid.tolist(),
                "a2_abs": self.a2_abs.tolist(), "u_rel": self.u_rel.tolist(),
                "source": self.source}


def from_model_info(info: dict[str, Any]) -> ModelError:
    """The :class:`ModelError` of a resolved model (``model_info`` of the fit).

    The physics model's stated bound where it has one, else its largest deviation measured
    against direct simulation per simulated ``delta``; plus the numerical error of the method
    (a table's).  A model without a measurement is refused.
    """
    physics = str(info.get("model"))
    v = validity(physics)
    if not v.by_delta:
        raise InputError(f"model_error = 'include': model {physics!r} has no measured error "
                         "against the Boltzmann equation (docs/validation.md); use a "
                         "measured model (e.g. 'boltzmann') or model_error = 'ignore'")
    num_a2 = float(info.get("numerical_error_a2") or 0.0)
    num_u = float(info.get("numerical_error_u") or 0.0)
    b = v.stated_bound
    if b is not None:
        grid = np.array(b.delta, dtype=float)
        a2_rel = np.array(b.a2_rel, dtype=float)
        a2_abs = np.array(b.a2_abs, dtype=float) + num_a2
        u_rel = np.array(b.u_rel, dtype=float) + num_u
        source = f"stated bound, {b.source}"
    else:
        grid = np.array(sorted(v.by_delta), dtype=float)
        a2_rel = np.zeros(grid.size)
        a2_abs = np.array([v.by_delta[g][0] for g in grid]) + num_a2
        u_rel = np.array([v.by_delta[g][1] for g in grid]) + num_u
        source = "largest deviation measured against direct simulation per delta " \
                 "(docs/validation.md)"
    if num_a2 or num_u:
        source += f", plus the method's numerical error ({num_a2:.2g} in a2, {num_u:.2g} in u)"
    return ModelError(physics, a2_rel, grid, a2_abs, u_rel, source)


def _why_not_by_default(info: dict[str, Any], law_of_its_own: bool) -> str | None:
    """Why the default leaves the model's error out (None: it does not)."""
    if law_of_its_own:
        return ("a restitution law of its own has no envelope measured against direct "
                "simulation")
    physics = str(info.get("model"))
    v = validity(physics)
    if not v.by_delta:
        return f"model {physics!r} is not measured against direct simulation"
    if v.stated_bound is None:
        return (f"model {physics!r} states no bound of its error, only its largest deviation "
                "from a direct simulation, the simulation's noise included (docs/validation.md)"
                "; model_error = \"include\" takes that")
    return None


def with_model_error(data: Any, info: dict[str, Any], choice: str | None, *,
                     law_of_its_own: bool = False) -> tuple[Any, dict[str, Any]]:
    """``(data, record)``: the likelihood's data with the model's error when ``choice`` is
    ``"include"``, and the ``model_info["model_error"]`` record (``{"mode": "ignore"}``
    otherwise).  With ``"include"`` the pre-fit model-bias warning is dropped from
    ``info["warnings"]``.

    ``choice=None`` (the default) includes it where the model states a bound of its error
    (``"boltzmann"``; ``docs/sbc.md``: on observations made by direct simulation it
    calibrates the intervals that ignoring it leaves too narrow) and records
    ``"default": True``; elsewhere (a restitution law of its own, a model without a stated
    bound) the record says why it is left out, and the model-bias warning stays."""
    choice = check_choice(choice)
    default = choice is None
    if default:
        why = _why_not_by_default(info, law_of_its_own)
        if why is not None:
            return data, {"mode": "ignore", "default": True, "reason": why}
        choice = "include"
    if choice == "ignore":
        return data, {"mode": "ignore"}
    if law_of_its_own:
        raise InputError("model_error = 'include' is for the viscoelastic (or a constant) "
                         "restitution law, whose models are measured against direct "
                         "simulation; not with a restitution law of its own")
    me = from_model_info(info)
    # the model-bias warning is answered: the likelihood now carries the model's error
    prefix = model_error_prefix(me.model)
    info["warnings"] = [w for w in info.get("warnings", []) or [] if not w.startswith(prefix)]
    return replace(data, model_error=me), me.record() | ({"default": True} if default else {})


def correction(ra: np.ndarray, sa: np.ndarray, ia_w: np.ndarray,
               rt: np.ndarray, st: np.ndarray, it_w: np.ndarray,
               pair: tuple[np.ndarray, ...] | None) -> tuple[np.ndarray, np.ndarray]:
    """``(v^T M^-1 v, ln det M)`` per walker (module docstring).

    Parameters
    ----------
    ra, sa : ndarray (W, Na)
        Residuals and ``a2`` envelopes of the single ``a2`` values; ``ia_w`` (Na,) their
        inverse variances.
    rt, st : ndarray (W, Nt)
        The same for the single temperatures; ``it_w`` (Nt,).
    pair : tuple or None
        ``(ra_b, rt_b, sa_b, st_b, inv_cov)`` of the ``(a2, T)`` pairs with a covariance
        (``inv_cov`` of shape (Nb, 2, 2)).

    Returns
    -------
    (ndarray, ndarray)
        Subtract the first from ``r^T D^-1 r``, add the second to ``ln det D``.
    """
    va = np.einsum("ij,ij,j->i", sa, ra, ia_w)
    vu = np.einsum("ij,ij,j->i", st, rt, it_w)
    maa = np.einsum("ij,ij,j->i", sa, sa, ia_w)
    muu = np.einsum("ij,ij,j->i", st, st, it_w)
    mau = np.zeros_like(va)
    if pair is not None:
        ra_b, rt_b, sa_b, st_b, inv = pair
        p00, p01, p11 = inv[:, 0, 0], inv[:, 0, 1], inv[:, 1, 1]
        va = va + np.sum(sa_b * (p00 * ra_b + p01 * rt_b), axis=1)
        vu = vu + np.sum(st_b * (p01 * ra_b + p11 * rt_b), axis=1)
        maa = maa + np.sum(sa_b * sa_b * p00, axis=1)
        muu = muu + np.sum(st_b * st_b * p11, axis=1)
        mau = mau + np.sum(sa_b * st_b * p01, axis=1)
    m00, m11 = 1.0 + maa, 1.0 + muu
    det = m00 * m11 - mau * mau
    with np.errstate(divide="ignore", invalid="ignore"):
        quad = (m11 * va * va - 2.0 * mau * va * vu + m00 * vu * vu) / det
        logdet = np.log(det)
    return quad, logdet


__all__ = ["MODEL_ERROR_CHOICES", "ModelError", "check_choice", "correction",
           "from_model_info", "with_model_error"]
