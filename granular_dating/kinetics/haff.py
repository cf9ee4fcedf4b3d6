"""Constant restitution ("haff"): Haff's law with the van Noije-Ernst ``a2``.

A gas of grains with a constant restitution coefficient ``epsilon`` is taken to be in its
homogeneous cooling state: the scaled velocity distribution never changes, so ``a2`` is
the constant of van Noije & Ernst, Granular Matter 1, 57 (1998) ([BP01] eq. (11), with
the sign of ``41 eps`` corrected, docs/theory.md item 5; in 3-D)::

    a2 = 16 (1 - eps)(1 - 2 eps^2) / (81 - 17 eps + 30 eps^2 (1 - eps)),

and the temperature follows Haff's law ``u = (1 + t/tau_H)^-2`` with
``1/tau_H = (1 - eps^2)(1 + 3 a2/16) / 6`` per ``tau_c(0)`` (from du/dt = -(2/3) B u mu2 with
the constant-eps ``mu2 = sqrt(2 pi)(1 - eps^2)(1 + 3 a2/16)``).  Such a gas has no age: shifting
the impact time is the same as changing ``T0``.  ``delta`` is ignored.
"""

from __future__ import annotations

import numpy as np

from ..base.validation import check_scalar


def a2_van_noije_ernst(epsilon: float) -> float:
    """Steady ``a2`` of a 3-D gas with constant restitution ``epsilon`` in (0, 1]."""
    e = check_scalar("epsilon", epsilon, low=0.0, high=1.0, low_inclusive=False)
    return 16 * (1 - e) * (1 - 2 * e * e) / (81 - 17 * e + 30 * e * e * (1 - e))


def inverse_haff_time(epsilon: float) -> float:
    """``tau_c(0)/tau_H = (1 - eps^2)(1 + 3 a2/16)/6``: cooling rate per collision time."""
    e = check_scalar("epsilon", epsilon, low=0.0, high=1.0, low_inclusive=False)
    return (1 - e * e) * (1 + 3 * a2_van_noije_ernst(e) / 16) / 6


def solve(t: np.ndarray, delta: float, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
    """Haff's law at times ``t`` (units of tau_c(0)); returns ``(u, a2)``.

    Parameters
    ----------
    t : ndarray
        Times >= 0 in units of tau_c(0).
    delta : float
        Ignored (constant restitution has no velocity scale).
    epsilon : float
        Constant restitution coefficient in (0, 1].
    """
    rate = inverse_haff_time(epsilon)
    t = np.asarray(t, dtype=float)
    u = (1.0 + t * rate) ** -2.0
    a2 = np.full_like(t, a2_van_noije_ernst(epsilon))
    return u, a2


__all__ = ["solve", "a2_van_noije_ernst", "inverse_haff_time"]
