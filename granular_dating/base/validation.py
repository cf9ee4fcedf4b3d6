"""Input checks shared by the whole package.

Every user-facing function checks its arguments here, so that bad input gives a
:class:`InputError` (a ``ValueError``) naming the parameter and its valid range, never a
silent NaN or a traceback from deep inside scipy.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np


class InputError(ValueError):
    """Bad user input.  The message names the parameter and the valid range."""


class FitWarning(UserWarning):
    """A warning about a fit's result (``granular_dating.FitWarning``): not converged, a
    misfit, a parameter at its prior's edge, a model used outside its validity, a model
    error that may bias the posterior, a cloud frozen by its expansion, ...

    :func:`granular_dating.fit` emits each warning of ``Result.summary()["warnings"]`` once
    as a ``FitWarning`` when the fit ends; filter them the usual way, e.g.
    ``warnings.simplefilter("ignore", granular_dating.FitWarning)``.
    """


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


def _units() -> Any:
    """``astropy.units``, imported on first use: it costs ~0.3 s, and the kinetics and the
    sampler, which import this module, need no units."""
    from astropy import units as u  # deferred: astropy.units, 0.7 s; kinetics need none

    return u


#: What a unit measures, in words a scientist reads (astropy's ``physical_type`` of
#: ``m2 / s2`` is "dose of ionizing radiation/specific energy").  Checked in order.
_KINDS: tuple[tuple[str, str], ...] = (
    ("s", "time"),
    ("m", "length"),
    ("m / s", "velocity"),
    ("m2 / s2", "temperature per unit mass, i.e. velocity squared"),
    ("m-3", "number density"),
)


def unit_kind(unit: Any) -> str:
    """What ``unit`` measures, in words (``"time"``, ``"velocity"``, ...)."""
    u = _units()
    unit = u.Unit(unit)
    for ref, words in _KINDS:
        if unit.is_equivalent(u.Unit(ref)):
            return words
    return str(unit.physical_type)


def _hint(unit: Any, target: Any) -> str:
    """A sentence for the common mix-up of a velocity dispersion and a temperature."""
    u = _units()
    if u.Unit(target).is_equivalent(u.m**2 / u.s**2) and u.Unit(unit).is_equivalent(u.m / u.s):
        return ("; a velocity is not a temperature: T = <v^2>/3 per unit mass, so a 1-D "
                "velocity dispersion sigma gives T = sigma^2 (T_err = 2 sigma sigma_err)")
    return ""


def conversion_error(name: str, unit: Any, target: Any) -> InputError:
    """The one message for a value whose unit does not convert to ``target``."""
    return InputError(f"{name}: unit {unit} does not convert to {target} (need a unit of "
                      f"{unit_kind(target)}){_hint(unit, target)}")


#: Common spellings of units that astropy does not parse, and the unit meant (suggested in
#: the error message: ``'days' is not a unit astropy understands (did you mean 'd'?)``).
UNIT_SPELLINGS: dict[str, str] = {
    "days": "d", "hrs": "h", "hours": "h", "secs": "s", "sec": "s", "seconds": "s",
    "yrs": "yr", "years": "yr", "mins": "min", "minutes": "min", "weeks": "wk",
}


def unit_hint(text: str) -> str:
    """``" (did you mean 'd'?)"`` for a unit string (or quantity string) with a common
    spelling astropy does not parse (:data:`UNIT_SPELLINGS`), else ``""``."""
    fixed = re.sub(r"[A-Za-z]+", lambda m: UNIT_SPELLINGS.get(m.group(0).lower(), m.group(0)),
                   text)
    return f" (did you mean {fixed.strip()!r}?)" if fixed != text else ""


def as_unit(name: str, value: Any, physical: Any) -> Any:
    """``value`` (a unit string or astropy unit) as a unit that converts to ``physical``.

    This and :func:`as_quantity` are the package's one parser of units and quantities;
    their errors read ``NAME: 'x' is not a unit astropy understands`` and ``NAME: unit U
    does not convert to P (need a unit of KIND)``.

    Parameters
    ----------
    name : str
        Where the value comes from, for the message (e.g. ``"scene.toml: [observations]
        time_unit"``).
    value : str or astropy.units.UnitBase
        The unit.
    physical : str, astropy.units.UnitBase or None
        A unit of the wanted kind (e.g. ``"s"``); None accepts any unit.
    """
    u = _units()
    if not isinstance(value, str | u.UnitBase):
        raise InputError(f"{name}: must be a unit string like \"{physical or 'm'}\", got "
                         f"{value!r}")
    try:
        unit = u.Unit(value)
    except (ValueError, TypeError):
        raise InputError(f"{name}: {value!r} is not a unit astropy understands"
                         f"{unit_hint(value)}") from None
    if physical is None:
        return unit
    physical = u.Unit(physical)
    if not unit.is_equivalent(physical):
        raise conversion_error(name, unit, physical)
    return unit


def as_quantity(
    name: str, value: Any, unit: Any, *, positive: bool | None = True,
    allow_inf: bool = False, bare: bool = False, scalar: bool = False, convert: bool = True,
) -> Any:
    """Convert ``value`` (Quantity or a string astropy parses) to ``unit``, or raise.

    Parameters
    ----------
    name : str
        Where the value comes from, for the message.
    value : Quantity, str or number
        E.g. ``9 * u.GPa`` or ``"9 GPa"``.  Bare numbers are refused (units are required)
        unless ``bare``, when they are taken in ``unit`` (the scene files' rule).
    unit : str or astropy.units.UnitBase
        Target unit, e.g. ``"Pa"``.
    positive : bool or None
        ``True``: every value > 0; ``False``: >= 0; ``None``: any sign.
    allow_inf : bool
        Accept infinite values (never NaN).
    bare : bool
        Accept plain numbers, in ``unit``.
    scalar : bool
        Require a single value.
    convert : bool
        ``False``: keep the value's own unit (parse and check only; ``unit`` then only
        names the expected unit in messages).

    Returns
    -------
    Quantity
        In ``unit`` (in its own unit when not ``convert``).
    """
    u = _units()
    target = u.Unit(unit)
    raw = value
    example = f"\"1.5 {target}\"" if str(target) else "\"1.5\""
    if isinstance(value, bool):
        raise InputError(f"{name}: must be {'a number or ' if bare else ''}a quantity string "
                         f"like {example}, got {value!r}")
    if isinstance(value, str):
        try:
            value = u.Quantity(value)
        except (TypeError, ValueError):
            hint = unit_hint(raw)
            raise InputError(f"{name}: {raw!r} is not a quantity astropy understands"
                             + (hint or f" (e.g. {example})")) from None
    elif bare and isinstance(value, int | float | np.integer | np.floating):
        value = u.Quantity(number_to_float(value, name), target)
    if not convert and isinstance(value, u.Quantity):
        target = value.unit
    if not isinstance(value, u.Quantity):
        raise InputError(f"{name}: must be an astropy Quantity in units of {target} (a "
                         f"{unit_kind(target)}), got {raw!r}")
    try:
        q = value.to(target)
    except u.UnitConversionError:
        raise conversion_error(name, value.unit, target) from None
    shown = repr(raw) if isinstance(raw, str) else str(q)
    if scalar and q.ndim:
        raise InputError(f"{name}: must be a single quantity, got {shown}")
    v = np.asarray(q.value, dtype=float)
    if np.any(np.isnan(v)) or (not allow_inf and not np.all(np.isfinite(v))):
        raise InputError(f"{name}: must be a finite quantity in {target}, got {shown}")
    if positive is True and np.any(v <= 0):
        raise InputError(f"{name}: must be > 0 {target}, got {shown}")
    if positive is False and np.any(v < 0):
        raise InputError(f"{name}: must be >= 0 {target}, got {shown}")
    return q


def to_plain(name: str, value: Any, unit: Any) -> np.ndarray:
    """Plain floats in ``unit`` from a Quantity (converted) or numbers (taken in ``unit``).

    NaN is kept (it marks "not measured" in observations); the caller checks the range.
    """
    u = _units()
    if isinstance(value, u.Quantity):
        try:
            return np.asarray(value.to_value(u.Unit(unit)), dtype=float)
        except u.UnitConversionError:
            raise conversion_error(name, value.unit, unit) from None
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: must be numbers (or a Quantity in {unit})") from None


def as_temperature(name: str, value: Any) -> Any:
    """A temperature per unit mass (m2/s2) from a Quantity (or string) in m2/s2, or from a
    1-D velocity dispersion ``sigma`` in velocity units (then ``T = sigma^2``)."""
    u = _units()
    if isinstance(value, str):
        value = as_quantity(name, value, "m2 / s2", positive=None, convert=False)
    if isinstance(value, u.Quantity) and value.unit.is_equivalent(u.m / u.s):
        return as_quantity(name, value, "m / s") ** 2
    return as_quantity(name, value, "m2 / s2")


__all__ = ["InputError", "FitWarning", "as_quantity", "as_unit", "as_temperature", "to_plain",
           "unit_kind", "conversion_error", "unit_hint", "UNIT_SPELLINGS",
           "number_to_float", "check_scalar", "check_array", "check_choice", "describe_range"]
