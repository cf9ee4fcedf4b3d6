"""Input checks shared by the whole package.

Every user-facing function checks its arguments here, so that bad input gives a
:class:`InputError` (a ``ValueError``) naming the parameter and its valid range, never a
silent NaN or a traceback from deep inside scipy.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class InputError(ValueError):
    """Bad user input.  The message names the parameter and the valid range."""


def check_scalar(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
) -> float:
    """Return ``value`` as a finite float inside the given range, or raise :class:`InputError`.

    Parameters
    ----------
    name : str
        Parameter name, used in the message.
    value : Any
        The value to check (anything ``float()`` accepts; arrays of size 1 too).
    low, high : float, optional
        Bounds of the valid range.
    low_inclusive, high_inclusive : bool
        Whether the bounds belong to the range.
    """
    rng = describe_range(low, high, low_inclusive, high_inclusive)
    try:
        if isinstance(value, bool):
            raise TypeError
        x = float(np.asarray(value, dtype=float).reshape(()))
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a real number in {rng}, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{name} must be a finite number in {rng}, got {x}")
    bad_low = low is not None and (x < low or (not low_inclusive and x == low))
    bad_high = high is not None and (x > high or (not high_inclusive and x == high))
    if bad_low or bad_high:
        raise InputError(f"{name} must be in {rng}, got {x:g}")
    return x


def check_array(
    name: str,
    values: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
) -> np.ndarray:
    """Return ``values`` as a finite float array inside the range, or raise :class:`InputError`."""
    rng = describe_range(low, high, low_inclusive, high_inclusive)
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be real numbers in {rng}, got {values!r}") from None
    if arr.size and not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite numbers in {rng}; found NaN or infinity")
    if arr.size:
        if low is not None:
            bad = arr < low if low_inclusive else arr <= low
            if np.any(bad):
                raise InputError(f"{name} must be in {rng}, got {arr[bad].flat[0]:g}")
        if high is not None:
            bad = arr > high if high_inclusive else arr >= high
            if np.any(bad):
                raise InputError(f"{name} must be in {rng}, got {arr[bad].flat[0]:g}")
    return arr


def describe_range(
    low: float | None, high: float | None, low_inclusive: bool = True, high_inclusive: bool = True
) -> str:
    """Interval notation for messages, e.g. ``(0, 1]``."""
    left = ("[" if low_inclusive else "(") if low is not None else "("
    right = ("]" if high_inclusive else ")") if high is not None else ")"
    lo = f"{low:g}" if low is not None else "-inf"
    hi = f"{high:g}" if high is not None else "inf"
    return f"{left}{lo}, {hi}{right}"


def number_to_float(value: int | float, where: str) -> float:
    """``float(value)`` for a number read from a file; a too-large integer is an InputError."""
    try:
        return float(value)
    except OverflowError:  # a TOML integer beyond the float range
        raise InputError(f"{where}: {str(value)[:20]}... is too large for a float (must "
                         "be finite, |x| < 1.8e308)") from None


def check_choice(name: str, value: Any, choices: list[str] | tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise :class:`InputError`."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
    return value


def as_quantity(
    name: str, value: Any, unit: str, *, positive: bool = True, allow_inf: bool = False
):
    """Convert ``value`` (Quantity or a string astropy parses) to ``unit``, or raise.

    Parameters
    ----------
    name : str
        Parameter name for the message.
    value : Quantity or str
        E.g. ``9 * u.GPa`` or ``"9 GPa"``.  Bare numbers are refused (units are required).
    unit : str
        Target unit, e.g. ``"Pa"``.
    positive : bool
        Require every value > 0 (else >= 0).

    Returns
    -------
    Quantity
        In ``unit``.
    """
    from astropy import units as u

    if isinstance(value, str):
        try:
            value = u.Quantity(value)
        except (TypeError, ValueError):
            raise InputError(f"{name}: cannot parse {value!r} as a quantity in {unit}") from None
    if not isinstance(value, u.Quantity):
        raise InputError(f"{name} must be an astropy Quantity in units of {unit}, got {value!r}")
    try:
        q = value.to(u.Unit(unit))
    except u.UnitConversionError:
        raise InputError(
            f"{name} must have units of {unit} (or compatible), got {value.unit}"
        ) from None
    v = np.asarray(q.value, dtype=float)
    if np.any(np.isnan(v)) or (not allow_inf and not np.all(np.isfinite(v))):
        raise InputError(f"{name} must be a finite quantity in {unit}, got {q}")
    if positive and np.any(v <= 0):
        raise InputError(f"{name} must be > 0 {unit}, got {q}")
    if not positive and np.any(v < 0):
        raise InputError(f"{name} must be >= 0 {unit}, got {q}")
    return q


__all__ = ["InputError", "as_quantity", "number_to_float", "check_scalar", "check_array",
           "check_choice", "describe_range"]
