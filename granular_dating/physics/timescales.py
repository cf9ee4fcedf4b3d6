"""Time scales of the theory: the slow time ``tau_0`` (one formula for every module).

``tau_0 = 5 tau_c(0) / (16 q0 delta)`` ([BP01] eq. (28); ``docs/theory.md``, "Objects and
normalisation") is the time over which the gas cools and ``a2`` relaxes, ``1/delta`` times the
initial mean collision time ``tau_c(0)``.  It is used by the forward models (time in units of
``tau_c(0)``: ``tau_c0 = 1``), the sampler's time variable, the derived quantities of a fit
and :class:`granular_dating.cloud.scene.Cloud` (astropy Quantities).
"""

from __future__ import annotations

from .constants import q0


def tau_0[T](tau_c0: T, delta: object) -> T:
    """Slow time ``5 tau_c(0) / (16 q0 delta)``, in the unit of ``tau_c0``.

    Parameters
    ----------
    tau_c0 : float, ndarray or Quantity
        Initial mean collision time (any time unit; 1.0 for the forward models' unit).
    delta : float or ndarray
        Dissipation parameter (dimensionless, > 0).

    Returns
    -------
    float, ndarray or Quantity
        ``tau_0``, same unit and type as ``tau_c0`` (operations in this order, so every caller
        gets the same bits).
    """
    return 5.0 * tau_c0 / (16.0 * q0 * delta)


__all__ = ["tau_0"]
