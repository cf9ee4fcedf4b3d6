"""What was measured, and how it is read from files.

An :class:`Observations` holds, per epoch of the observer's clock, the measured Sonine
coefficient ``a2`` and/or the granular temperature ``T`` (per unit grain mass) with their
one-sigma errors; ``NaN`` marks "not measured at this epoch".  It is made

* from a CSV file (:func:`read_csv`, format in ``docs/formats.md``), or
* from raw velocity samples of individual grains per epoch (:func:`from_samples`), either
  full 3-D vectors, line-of-sight components, or sky-plane (2-D) components; ``T`` and
  ``a2`` are then estimated with their covariance by :func:`estimate_moments`.

:func:`sample_velocities` draws grain velocities whose distribution is
``phi(c) (1 + a2 S2(c^2))`` (exactly for ``a2 >= 0``; see its notes for ``a2 < 0``), for
tests and synthetic observations; it and :func:`sonine_covariance` live in
:mod:`granular_dating.velocities` and are re-exported here.

Moment relations (docs/theory.md, "Objects and normalisation"; ``c = v / sqrt(2 T)``,
``<c^2> = 3/2``): for
``f = phi (1 + a2 S2)`` in 3-D, ``<c^4> = (15/4)(1 + a2)``, so
``a2 = (3/5) <v^4> / <v^2>^2 - 1``.  A single Cartesian component has ``<c_x^2> = 1/2`` and,
by isotropy (``<c^4> = 5 <c_x^4>``), ``<c_x^4> = (3/4)(1 + a2)``: its kurtosis is
``3 (1 + a2)``, i.e. ``a2`` is a third of the excess kurtosis.  Two components (the sky plane)
give ``<c_perp^4> / <c_perp^2>^2 = 2 (1 + a2)``.  All three are ``a2 = d/(d+2) m4/m2^2 - 1``
with ``d`` the number of components and ``m_k`` the central moments of ``|v|``.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import astropy.units as u
import numpy as np

from .textfile import read_text
from .validation import InputError, as_unit, check_choice, to_plain
from .velocities import (  # the synthetic samples and the estimator's exact error, re-exported
    SAMPLE_KINDS,
    _sonine_cov_exact,
    clipped_a2,
    clipped_x_moments,
    sample_velocities,
    sonine_covariance,
    speed_cdf,
)

log = logging.getLogger(__name__)

#: Columns a CSV observation file may have (``time`` is required).
CSV_COLUMNS: tuple[str, ...] = ("time", "a2", "a2_err", "temperature", "temperature_err")

#: Fewest grains per epoch :func:`estimate_moments` accepts.
MIN_SAMPLES: int = 10

#: Below this many grains per epoch the Gaussian error model of the estimate is rough (logged).
FEW_SAMPLES: int = 200

#: Most epochs of one observation set (docs/limits.md).
MAX_EPOCHS: int = 10_000

#: Most grains per epoch of raw velocity samples (docs/limits.md; 240 MB of 3-D velocities).
MAX_SAMPLES_PER_EPOCH: int = 10**7

#: Largest observations CSV file read (bytes; docs/limits.md).
MAX_CSV_BYTES: int = 64 * 2**20

# A decimal number.  Unambiguous and possessive, so that a non-number is refused in time
# linear in its length (``\d+\.?\d*`` backtracks quadratically on "111...1x").
_NUMBER = re.compile(r"[+-]?+(?:\d++(?:\.\d*+)?+|\.\d++)(?:[eE][+-]?+\d++)?+")


# --------------------------------------------------------------------------------------
# The container
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Observations:
    """Measurements of a cooling dust cloud at a set of epochs.

    Attributes
    ----------
    time : numpy.ndarray
        Epochs on the observer's clock, in ``time_unit``, strictly increasing.
    a2 : numpy.ndarray
        Sonine coefficient (dimensionless); NaN where not measured.
    a2_err : numpy.ndarray
        One-sigma error of ``a2``; NaN where not measured, > 0 where ``a2`` is measured.
    temperature : numpy.ndarray
        Granular temperature per unit grain mass ``T = <v^2>/3``, in ``temperature_unit``;
        NaN where not measured, > 0 where measured.
    temperature_err : numpy.ndarray
        One-sigma error of ``temperature`` (same unit, same NaN pattern).
    time_unit : astropy.units.UnitBase
        Unit of ``time``.
    temperature_unit : astropy.units.UnitBase
        Unit of ``temperature`` (must convert to m2 / s2).
    source : str
        Where the data came from (file path), for messages.
    cov : numpy.ndarray or None
        Optional full covariance of ``(a2, T)`` per epoch, shape ``(n, 2, 2)``, order
        ``[a2, T]`` (T in ``temperature_unit``); then ``a2_err**2 == cov[:, 0, 0]`` and
        ``temperature_err**2 == cov[:, 1, 1]``.  Only meaningful at epochs where both are
        measured; set by :func:`from_samples`.
    n_samples : numpy.ndarray or None
        Number of grains per epoch behind ``a2`` and ``T`` (integers >= 10), when they were
        estimated from raw samples without velocity errors (:func:`from_samples`); lets a
        likelihood evaluate the error model at the model's ``a2`` (:func:`sonine_covariance`).
    sample_kind : str or None
        ``"3d"``, ``"2d"`` or ``"los"``: what the raw samples were (with ``n_samples``).
    """

    time: np.ndarray
    a2: np.ndarray
    a2_err: np.ndarray
    temperature: np.ndarray
    temperature_err: np.ndarray
    time_unit: u.UnitBase
    temperature_unit: u.UnitBase
    source: str = ""
    cov: np.ndarray | None = None
    n_samples: np.ndarray | None = None
    sample_kind: str | None = None

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else ""
        tu = as_unit(f"{where}time_unit", self.time_unit, u.s)
        Tu = as_unit(f"{where}temperature_unit", self.temperature_unit, u.m**2 / u.s**2)
        object.__setattr__(self, "time_unit", tu)
        object.__setattr__(self, "temperature_unit", Tu)
        t = _float_vector(self.time, tu, "time", where)
        n = t.size
        if n == 0:
            raise InputError(f"{where}time must have at least one epoch")
        if n > MAX_EPOCHS:
            raise InputError(f"{where}time: {n} epochs; the number of epochs must be in "
                             f"[1, {MAX_EPOCHS}] (MAX_EPOCHS, docs/limits.md)")
        if not np.all(np.isfinite(t)):
            raise InputError(f"{where}time must be finite numbers")
        if n > 1 and not np.all(np.diff(t) > 0):
            raise InputError(f"{where}time must be strictly increasing (no duplicate epochs)")
        arrays = {"time": t}
        for name in ("a2", "a2_err", "temperature", "temperature_err"):
            unit = Tu if name.startswith("temperature") else u.dimensionless_unscaled
            arr = _float_vector(getattr(self, name), unit, name, where)
            if arr.size != n:
                raise InputError(f"{where}{name} must have {n} values (one per epoch), got "
                                 f"{arr.size}")
            if np.any(np.isinf(arr)):
                raise InputError(f"{where}{name} must be finite or NaN (not measured)")
            arrays[name] = arr
        for value, err in (("a2", "a2_err"), ("temperature", "temperature_err")):
            v, e = arrays[value], arrays[err]
            if np.any(np.isnan(v) != np.isnan(e)):
                i = int(np.flatnonzero(np.isnan(v) != np.isnan(e))[0])
                raise InputError(f"{where}{value} and {err} must be measured together; "
                                 f"epoch {i} has only one of them")
            if np.any(e[~np.isnan(e)] <= 0):
                raise InputError(f"{where}{err} must be > 0 where {value} is measured")
        if np.any(arrays["temperature"][~np.isnan(arrays["temperature"])] <= 0):
            raise InputError(f"{where}temperature must be > 0 where measured")
        if np.all(np.isnan(arrays["a2"])) and np.all(np.isnan(arrays["temperature"])):
            raise InputError(f"{where}no usable data: neither a2 nor temperature is measured "
                             "at any epoch")
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.cov is not None:
            c = np.array(self.cov, dtype=float)
            if c.shape != (n, 2, 2):
                raise InputError(f"{where}cov must have shape ({n}, 2, 2), got {c.shape}")
            both = ~np.isnan(arrays["a2"]) & ~np.isnan(arrays["temperature"])
            cb = c[both]
            if not np.all(np.isfinite(cb)) or not np.allclose(cb, np.swapaxes(cb, 1, 2)):
                raise InputError(f"{where}cov must be finite and symmetric where a2 and "
                                 "temperature are both measured")
            det = cb[:, 0, 0] * cb[:, 1, 1] - cb[:, 0, 1] ** 2
            if np.any(cb[:, 0, 0] <= 0) or np.any(det <= 0):
                raise InputError(f"{where}cov must be positive definite")
            if not (np.allclose(cb[:, 0, 0], arrays["a2_err"][both] ** 2, rtol=1e-9)
                    and np.allclose(cb[:, 1, 1], arrays["temperature_err"][both] ** 2,
                                    rtol=1e-9)):
                raise InputError(f"{where}cov diagonal must equal a2_err**2 and "
                                 "temperature_err**2")
            c.setflags(write=False)
            object.__setattr__(self, "cov", c)
        if (self.n_samples is None) != (self.sample_kind is None):
            raise InputError(f"{where}n_samples and sample_kind must be given together")
        if self.n_samples is not None:
            check_choice("sample_kind", self.sample_kind, tuple(SAMPLE_KINDS))
            ns = np.array(self.n_samples)
            if ns.shape != (n,) or ns.dtype.kind not in "iu" or np.any(ns < MIN_SAMPLES):
                raise InputError(f"{where}n_samples must be {n} integers >= {MIN_SAMPLES}")
            ns.setflags(write=False)
            object.__setattr__(self, "n_samples", ns)

    def __len__(self) -> int:
        return int(self.time.size)

    @property
    def n_epochs(self) -> int:
        """Number of epochs."""
        return int(self.time.size)

    @property
    def has_a2(self) -> bool:
        """Whether ``a2`` is measured at any epoch."""
        return bool(np.any(~np.isnan(self.a2)))

    @property
    def has_temperature(self) -> bool:
        """Whether the temperature is measured at any epoch."""
        return bool(np.any(~np.isnan(self.temperature)))

    def masks(self) -> tuple[np.ndarray, np.ndarray]:
        """Boolean masks ``(a2 measured, temperature measured)``, one entry per epoch."""
        return ~np.isnan(self.a2), ~np.isnan(self.temperature)

    @property
    def window(self) -> float:
        """Length of the observed window ``time[-1] - time[0]``, in ``time_unit``."""
        return float(self.time[-1] - self.time[0])

    def __repr__(self) -> str:
        ma, mt = self.masks()
        return (f"Observations({self.n_epochs} epochs, {int(ma.sum())} with a2, "
                f"{int(mt.sum())} with T, time in {self.time_unit}, "
                f"T in {self.temperature_unit}, source={self.source!r})")


def _float_vector(value: Any, unit: u.UnitBase, name: str, where: str) -> np.ndarray:
    """A new 1-D float array in ``unit`` from a Quantity or numbers."""
    arr = np.array(to_plain(f"{where}{name}", value, unit), dtype=float)
    if arr.ndim != 1:
        raise InputError(f"{where}{name} must be 1-D, got shape {arr.shape}")
    return arr


# --------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------


def read_csv(
    path: str | Path,
    *,
    time_unit: str | u.UnitBase,
    temperature_unit: str | u.UnitBase = "m2 / s2",
) -> Observations:
    """Read observations from a CSV file.

    Format (``docs/formats.md``): a header row naming the columns, ``time`` (required) then
    ``a2``, ``a2_err`` and/or ``temperature``, ``temperature_err``, in any order; lines whose
    first non-blank character is ``#`` are comments, blank lines are skipped; an empty cell
    means "not measured"; a value needs its error (> 0) in the same row.  Rows need not be
    sorted by time: they are sorted (and a note is logged); duplicate epochs are an error.
    The file must be UTF-8 (a byte-order mark is accepted).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    time_unit : str or astropy.units.UnitBase
        Unit of the ``time`` column (a unit of time).
    temperature_unit : str or astropy.units.UnitBase
        Unit of the ``temperature`` columns (converting to m2 / s2; granular temperature per
        unit grain mass).

    Returns
    -------
    Observations

    Raises
    ------
    InputError
        With a one-line message naming the file and the line and/or column at fault.
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    src = str(path)
    tu = as_unit(f"{src}: time_unit", time_unit, u.s)
    Tu = as_unit(f"{src}: temperature_unit", temperature_unit, u.m**2 / u.s**2)
    text = read_text(path, max_bytes=MAX_CSV_BYTES, src=src, what="an observations file")
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise InputError(f"{src}, line {line}: contains NUL bytes; not a text CSV file "
                         "(UTF-16? save it as UTF-8)")
    rows = _csv_rows(text, src)
    if not rows:
        raise InputError(f"{src}: no header row (the file is empty or only comments)")
    header_line, header = rows[0]
    columns = [h.strip().lower() for h in header]
    _check_header(columns, src, header_line)
    data: dict[str, list[float]] = {c: [] for c in CSV_COLUMNS}
    lines: list[int] = []
    for lineno, cells in rows[1:]:
        if len(cells) != len(columns):
            raise InputError(f"{src}, line {lineno}: {len(cells)} cells, but the header "
                             f"(line {header_line}) has {len(columns)} columns")
        values = {c: math.nan for c in CSV_COLUMNS}
        for col, cell in zip(columns, cells, strict=True):
            values[col] = _parse_cell(cell, src, lineno, col)
        _check_row(values, src, lineno)
        for c in CSV_COLUMNS:
            data[c].append(values[c])
        lines.append(lineno)
    if not lines:
        raise InputError(f"{src}: no data rows after the header (line {header_line})")
    t = np.array(data["time"])
    order = np.argsort(t, kind="stable")
    ts = t[order]
    dup = np.flatnonzero(np.diff(ts) == 0)
    if dup.size:
        i, j = order[dup[0]], order[dup[0] + 1]
        raise InputError(f"{src}, line {lines[j]}, column 'time': duplicate epoch {t[j]:g} "
                         f"(also on line {lines[i]})")
    if np.any(np.diff(t) < 0):
        log.info("%s: rows are not in time order; sorted them by time", src)
    arrays = {c: np.array(data[c])[order] for c in CSV_COLUMNS}
    if np.all(np.isnan(arrays["a2"])) and np.all(np.isnan(arrays["temperature"])):
        raise InputError(f"{src}: no usable data: no row has a2 or temperature measured")
    return Observations(
        time=arrays["time"],
        a2=arrays["a2"],
        a2_err=arrays["a2_err"],
        temperature=arrays["temperature"],
        temperature_err=arrays["temperature_err"],
        time_unit=tu,
        temperature_unit=Tu,
        source=src,
    )


def _csv_rows(text: str, src: str) -> list[tuple[int, list[str]]]:
    """Non-comment, non-blank CSV records with their 1-based line numbers."""
    rows: list[tuple[int, list[str]]] = []
    for lineno, line in enumerate(io.StringIO(text, newline=None), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        try:
            cells = next(csv.reader([line]))
        except csv.Error as err:
            raise InputError(f"{src}, line {lineno}: not valid CSV ({err})") from None
        rows.append((lineno, cells))
    return rows


def _check_header(columns: list[str], src: str, line: int) -> None:
    where = f"{src}, line {line} (header)"
    seen: set[str] = set()
    for col in columns:
        if col in seen:
            raise InputError(f"{where}: column {col!r} appears twice")
        seen.add(col)
        if col not in CSV_COLUMNS:
            hint = ""
            if len(columns) == 1 and any(d in col for d in ";\t|"):
                hint = " (the delimiter must be a comma)"
            elif col == "":
                hint = " (empty column name; trailing comma?)"
            elif col == "grain_radius":
                hint = (" (per size class: a scene with [observations] radius_unit, or "
                        "granular_dating.class_observations.read_class_csv)")
            raise InputError(f"{where}: unknown column {col!r}{hint}; known columns: "
                             f"{', '.join(CSV_COLUMNS)}")
    if "time" not in seen:
        raise InputError(f"{where}: missing column 'time' (required)")
    for value, err in (("a2", "a2_err"), ("temperature", "temperature_err")):
        if (value in seen) != (err in seen):
            have, miss = (value, err) if value in seen else (err, value)
            raise InputError(f"{where}: column {have!r} needs column {miss!r}")
    if "a2" not in seen and "temperature" not in seen:
        raise InputError(f"{where}: no data columns; need 'a2', 'a2_err' and/or "
                         "'temperature', 'temperature_err'")


def _parse_cell(cell: str, src: str, line: int, col: str) -> float:
    s = cell.strip()
    if s == "":
        if col == "time":
            raise InputError(f"{src}, line {line}, column 'time': empty; every row needs a time")
        return math.nan
    if not _NUMBER.fullmatch(s):
        low = s.lower().lstrip("+-")
        what = ("NaN/infinity is not allowed (leave the cell empty for 'not measured')"
                if low in ("nan", "inf", "infinity") else "not a number")
        raise InputError(f"{src}, line {line}, column {col!r}: {s!r}: {what}")
    x = float(s)
    if not math.isfinite(x):
        raise InputError(f"{src}, line {line}, column {col!r}: {s!r} overflows a float")
    return x


def _check_row(values: dict[str, float], src: str, line: int) -> None:
    for value, err in (("a2", "a2_err"), ("temperature", "temperature_err")):
        v, e = values[value], values[err]
        if math.isnan(v) and not math.isnan(e):
            raise InputError(f"{src}, line {line}, column {err!r}: an error without its "
                             f"value ({value!r} is empty)")
        if not math.isnan(v) and math.isnan(e):
            raise InputError(f"{src}, line {line}, column {err!r}: {value!r} = {v:g} has no "
                             "error (need a value > 0)")
        if not math.isnan(e) and e <= 0:
            raise InputError(f"{src}, line {line}, column {err!r}: must be > 0, got {e:g}")
    T = values["temperature"]
    if not math.isnan(T) and T <= 0:
        raise InputError(f"{src}, line {line}, column 'temperature': must be > 0, got {T:g}")


def write_csv(obs: Observations, path: str | Path, *, comment: str = "") -> Path:
    """Write ``obs`` in the CSV format :func:`read_csv` reads (``repr`` precision).

    Only the columns that hold data are written (``a2``/``a2_err`` if ``a2`` is measured
    anywhere, likewise the temperature).  Units are not part of the CSV (they belong in the
    scene file); they are written as a comment line.  ``obs.cov`` is not written.

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    cols = ["time"]
    if obs.has_a2:
        cols += ["a2", "a2_err"]
    if obs.has_temperature:
        cols += ["temperature", "temperature_err"]
    buf = io.StringIO()
    for line in comment.splitlines():
        buf.write(f"# {line}\n")
    buf.write(f"# time_unit = {obs.time_unit}, temperature_unit = {obs.temperature_unit}\n")
    buf.write(",".join(cols) + "\n")
    for i in range(obs.n_epochs):
        cells = []
        for c in cols:
            x = float(getattr(obs, c)[i])
            cells.append("" if math.isnan(x) else repr(x))
        buf.write(",".join(cells) + "\n")
    path.write_text(buf.getvalue(), encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------
# Raw velocity samples
# --------------------------------------------------------------------------------------


def _components(samples: Any, kind: str, where: str = "samples") -> np.ndarray:
    """``samples`` as a float array of shape ``(n, d)`` for ``kind``."""
    d = SAMPLE_KINDS[kind]
    shape = getattr(samples, "shape", None)
    if shape:  # an array already: refuse before copying it
        _check_grains(int(shape[0]), where)
    try:
        v = np.array(samples, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where} must be an array of velocities (numbers)") from None
    if v.ndim:
        _check_grains(int(v.shape[0]), where)
    if d == 1 and v.ndim == 2 and v.shape[1] == 1:
        v = v[:, 0]
    if d == 1:
        if v.ndim != 1:
            raise InputError(f"{where}: line-of-sight samples must have shape (n,), got "
                             f"{v.shape}")
        v = v[:, None]
    elif v.ndim != 2 or v.shape[1] != d:
        raise InputError(f"{where}: kind={kind!r} samples must have shape (n, {d}), got "
                         f"{v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{where} must be finite numbers (found NaN or infinity)")
    if v.shape[0] < MIN_SAMPLES:
        raise InputError(f"{where}: need at least {MIN_SAMPLES} grains per epoch, got "
                         f"{v.shape[0]}")
    return v


def _check_grains(n: int, where: str) -> None:
    """Refuse an epoch of ``n`` grains outside ``[MIN_SAMPLES, MAX_SAMPLES_PER_EPOCH]``."""
    if n > MAX_SAMPLES_PER_EPOCH:
        raise InputError(f"{where}: {n} grains; the number of grains per epoch must be in "
                         f"[{MIN_SAMPLES}, {MAX_SAMPLES_PER_EPOCH}] (MAX_SAMPLES_PER_EPOCH, "
                         "docs/limits.md)")


def _moment_estimates(m2: np.ndarray, m4: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """(a2, T) from the central moments ``m2 = <|w|^2>``, ``m4 = <|w|^4>`` of d components."""
    return d / (d + 2.0) * m4 / m2**2 - 1.0, m2 / d


class MomentEstimate(NamedTuple):
    """What :func:`estimate_moments` returns: the values in the order of their covariance.

    Attributes
    ----------
    a2 : float
        Sonine coefficient (dimensionless).
    temperature : float
        Granular temperature per unit mass, in (velocity unit)^2.
    cov : numpy.ndarray
        2x2 covariance of ``(a2, temperature)``, in that order (the order of
        :attr:`Observations.cov` and :func:`sonine_covariance`).
    """

    a2: float
    temperature: float
    cov: np.ndarray


def _error_variances(velocity_errors: Any, n: int, d: int, where: str) -> np.ndarray:
    """The velocity errors as the variances ``s^2`` of shape ``(n, d)``: one number for every
    grain and component, one per grain ``(n,)``, or one per grain and component ``(n, d)``."""
    try:
        s = np.array(velocity_errors, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}velocity_errors must be numbers (one-sigma errors per "
                         "velocity component)") from None
    if d == 1 and s.shape == (n, 1):
        s = s[:, 0]
    if s.ndim == 0:
        s = np.full((n, d), float(s))
    elif s.shape == (n,):
        s = np.repeat(s[:, None], d, axis=1)
    elif s.shape != (n, d):
        want = "(n,)" if d == 1 else f"(n,) or (n, {d})"
        raise InputError(f"{where}velocity_errors: need one number, or one per grain {want} "
                         f"with n = {n}, got shape {s.shape}")
    if not np.all(np.isfinite(s)) or np.any(s < 0):
        raise InputError(f"{where}velocity_errors must be finite and >= 0")
    return s * s


def _deconvolved_powers(w: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per grain, the unbiased estimates of ``|v|^2`` and ``|v|^4`` from a measured ``w = v +
    e`` with Gaussian errors ``e`` of variances ``s2`` (shape ``(n, d)``, per component),
    independent of ``v``.

    With ``S = sum_k s_k^2``: ``E[|w|^2 | v] = |v|^2 + S`` and ``E[|w|^4 | v] = |v|^4 +
    2 S |v|^2 + 4 sum_k s_k^2 v_k^2 + S^2 + 2 sum_k s_k^4`` (``E[e_k^2] = s_k^2``,
    ``E[e_k^4] = 3 s_k^4``, odd moments 0), hence ``|w|^2 - S`` and ``|w|^4 - 2 S |w|^2 -
    4 sum_k s_k^2 w_k^2 + S^2 + 2 sum_k s_k^4``.
    """
    S = s2.sum(axis=1)
    r2 = np.sum(w * w, axis=1)
    q4 = r2 * r2 - 2.0 * S * r2 - 4.0 * np.sum(s2 * w * w, axis=1) + S * S \
        + 2.0 * np.sum(s2 * s2, axis=1)
    return r2 - S, q4


def _error_sums(w: np.ndarray, s2: np.ndarray, D: np.ndarray, dd: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`_deconvolved_powers` subtracts, summed over the grains ``j != i`` with
    their values centred by the delete-one mean (``w_j - D_i``), for every ``i``: the
    delete-one counterpart of the estimator's power sums (exact, O(n))."""
    S = s2.sum(axis=1)
    K = S * S + 2.0 * np.sum(s2 * s2, axis=1)
    r2 = np.sum(w * w, axis=1)
    Q, SW, S_tot = float(S @ r2), S @ w, float(S.sum())
    A, B, C = np.sum(s2 * w * w, axis=0), np.sum(s2 * w, axis=0), s2.sum(axis=0)
    # sum_{j != i} S_j |w_j - D_i|^2 and sum_{j != i} sum_k s_jk^2 (w_jk - D_ik)^2
    t2 = (Q - S * r2) - 2.0 * (D @ SW - S * np.sum(D * w, axis=1)) + (S_tot - S) * dd
    t3 = np.sum((A - s2 * w * w) - 2.0 * D * (B - s2 * w) + D * D * (C - s2), axis=1)
    return S_tot - S, 2.0 * t2 + 4.0 * t3 - (float(K.sum()) - K)


def estimate_moments(
    samples: Any, kind: str = "3d", *, errors: str = "jackknife", velocity_errors: Any = None
) -> MomentEstimate:
    """Estimate ``a2`` and ``T`` of one epoch from raw grain velocities, with covariance.

    The bulk velocity (sample mean of each component) is removed first; with ``w`` the
    velocities relative to it and ``d`` components per grain,
    ``T = <|w|^2> / d`` and ``a2 = d/(d+2) <|w|^4> / <|w|^2>^2 - 1``
    (3-D: ``(3/5) <v^4>/<v^2>^2 - 1``; line of sight: a third of the excess kurtosis).
    The plug-in estimates are bias-corrected to O(1/n) by the delete-one jackknife,
    evaluated exactly in O(n) from power sums (no resampling); the corrected ``T`` equals
    the unbiased variance ``sum |w|^2 / (d (n - 1))``.

    With ``velocity_errors`` (one-sigma Gaussian errors of the measured components,
    independent of the velocities) the moments are deconvolved grain by grain before the
    jackknife: ``|w|^2 - S`` and ``|w|^4 - 2 S |w|^2 - 4 sum_k s_k^2 w_k^2 + S^2 +
    2 sum_k s_k^4`` (``S = sum_k s_k^2``; for equal errors ``s`` in all components:
    ``|w|^2 - d s^2`` and ``|w|^4 - 2(d+2) s^2 |w|^2 + d(d+2) s^4``, in 1-D
    ``w^4 - 6 s^2 w^2 + 3 s^4``) are unbiased for ``|v|^2`` and ``|v|^4`` whatever the
    errors of the other grains (docs/formats.md).  The jackknife covariance then includes
    the errors' own scatter.

    Parameters
    ----------
    samples : array_like
        Velocities of the grains of one epoch in any one unit: shape ``(n, 3)`` for
        ``kind="3d"``, ``(n, 2)`` for ``"2d"`` (two sky-plane components), ``(n,)`` for
        ``"los"`` (line-of-sight components).  ``n >= 10``.
    kind : {"3d", "2d", "los"}
        What the samples are.
    errors : {"jackknife", "sonine"}
        How the covariance is estimated.  ``"jackknife"`` (default): the delete-one
        jackknife covariance, free of assumptions about the distribution's shape.  It is
        driven by the sample's 8th moment, so the error bar of ``a2`` is correlated with
        ``a2`` itself (a low ``a2`` tends to come with a smaller error): pulls computed with
        it have a mean of about -0.1 (3-D) to -0.2 (line of sight) for 1000-4000 grains,
        decaying slowly with ``n`` (measured; ``docs/formats.md``).  ``"sonine"``: the
        delta-method covariance for grains drawn by :func:`sample_velocities` at the
        estimated ``a2`` and ``T``
        (:func:`sonine_covariance`); exact for that family but it fixes the 6th and 8th
        moments by assumption (for ``a2 < 0`` a variance of ``a2`` 1.8 times smaller than a
        Maxwellian's at ``a2 = -0.05``, 3 times at -0.1), so use it only when the shape is
        known; not with ``velocity_errors``.
    velocity_errors : float or array_like, optional
        One-sigma errors of the velocity components, in the unit of ``samples``, ``>= 0``:
        one number for every grain, one per grain (shape ``(n,)``, the same in each
        component) or one per grain and component (the shape of ``samples``).

    Returns
    -------
    MomentEstimate
        ``(a2, temperature, cov)``: ``a2`` (dimensionless), ``T`` per unit mass in
        (velocity unit)^2, and the 2x2 covariance in the order ``[a2, T]`` (the order of
        :attr:`Observations.cov`).

    Raises
    ------
    InputError
        Bad samples or errors; errors whose variance leaves no dispersion (``T <= 0``).

    Notes
    -----
    The estimator's bias and error bars are tested on samples from :func:`sample_velocities`
    (pulls over repeated draws; with injected heteroscedastic errors for the deconvolution).
    Below ~200 grains per epoch the distribution of the kurtosis estimate is visibly skewed,
    so a Gaussian likelihood built from ``cov`` is rough.
    """
    kind = check_choice("kind", kind, tuple(SAMPLE_KINDS))
    errors = check_choice("errors", errors, ("jackknife", "sonine"))
    v = _components(samples, kind)
    n, d = v.shape
    s2 = None if velocity_errors is None else _error_variances(velocity_errors, n, d, "")
    if s2 is not None and errors == "sonine":
        raise InputError("errors='sonine' does not model velocity errors; use "
                         "errors='jackknife' with velocity_errors")
    if n < FEW_SAMPLES:
        log.info("only %d grains in an epoch: the Gaussian error model of a2 is rough", n)
    # centre and scale (the estimates are scale-covariant; scaling keeps power sums O(1))
    w = v - v.mean(axis=0)
    scale = math.sqrt(float(np.mean(np.sum(w * w, axis=1))))
    if not scale > 0:
        raise InputError("samples: all velocities are equal; T and a2 are undefined")
    w = w / scale
    r2 = np.sum(w * w, axis=1)
    P2, P4 = r2.sum(), (r2 * r2).sum()
    M = w.T @ w                    # sum w w^T
    V = (r2[:, None] * w).sum(0)   # sum |w|^2 w
    # delete-one sums, exactly: the mean without grain i moves by D_i = -w_i / (n - 1), and
    # sum_{j != i} |w_j - D_i|^k expands into the power sums above minus grain i's terms
    N = n - 1
    D = -w / N
    dd = np.sum(D * D, axis=1)
    wD = np.sum(w * D, axis=1)
    s2_i = (P2 - r2) + 2 * wD + N * dd
    DMD = np.einsum("ij,jk,ik->i", D, M, D) - wD**2
    s4_i = (
        (P4 - r2 * r2)
        + N * dd * dd
        + 4 * DMD
        + 2 * dd * (P2 - r2)
        - 4 * (D @ V - r2 * wD)
        + 4 * dd * wD
    )
    if s2 is not None:  # the errors' share of every sum (deconvolution)
        s2 = s2 / scale**2
        q2, q4 = _deconvolved_powers(w, s2)
        e2_i, e4_i = _error_sums(w, s2, D, dd)
        measured = P2 / n * scale**2
        P2, P4, s2_i, s4_i = q2.sum(), q4.sum(), s2_i - e2_i, s4_i - e4_i
        if not (P2 > 0 and np.all(s2_i > 0)):
            noise = measured - P2 / n * scale**2
            raise InputError(f"velocity_errors: their variance (on average {noise:.4g} per "
                             f"grain, summed over the components) leaves no dispersion of "
                             f"the velocities <|w|^2> = {measured:.4g}: T and a2 are undefined")
    a2_full, T_full = _moment_estimates(np.array(P2 / n), np.array(P4 / n), d)
    a2_i, T_i = _moment_estimates(s2_i / N, s4_i / N, d)
    theta_i = np.stack([a2_i, T_i], axis=1)
    mean_i = theta_i.mean(axis=0)
    theta = n * np.array([a2_full, T_full]) - N * mean_i
    if errors == "jackknife":
        dev = theta_i - mean_i
        cov = (N / n) * (dev.T @ dev)
    else:
        cov = _sonine_cov_exact(float(theta[0]), float(theta[1]), n, kind)
    theta[1] *= scale**2
    cov[1, :] *= scale**2
    cov[:, 1] *= scale**2
    return MomentEstimate(float(theta[0]), float(theta[1]), cov)


def from_samples(
    times: Any,
    samples: Sequence[Any],
    *,
    kind: str = "3d",
    time_unit: str | u.UnitBase,
    velocity_unit: str | u.UnitBase,
    temperature_unit: str | u.UnitBase | None = None,
    source: str = "",
    errors: str = "jackknife",
    velocity_errors: Any = None,
) -> Observations:
    """Observations from raw velocity samples of individual grains, one array per epoch.

    Parameters
    ----------
    times : array_like or astropy.units.Quantity
        Epochs on the observer's clock (plain numbers are in ``time_unit``); any order,
        no duplicates.
    samples : sequence of array_like
        One array per epoch (same order as ``times``), shape ``(n_i, 3)``, ``(n_i, 2)`` or
        ``(n_i,)`` according to ``kind``, in ``velocity_unit`` (or Quantities).
    kind : {"3d", "2d", "los"}
        Full velocity vectors, two sky-plane components, or line-of-sight components.
    time_unit : str or astropy.units.UnitBase
        Unit of the epochs.
    velocity_unit : str or astropy.units.UnitBase
        Unit of plain-number velocities.
    temperature_unit : str or astropy.units.UnitBase, optional
        Unit of the resulting temperatures; default ``velocity_unit**2``.
    source : str
        Label for messages (e.g. the file the samples came from).
    errors : {"jackknife", "sonine"}
        Error model of :func:`estimate_moments`.
    velocity_errors : array_like or Quantity, optional
        One-sigma Gaussian errors of the measured velocity components (in
        ``velocity_unit`` or Quantities), deconvolved from the moments
        (:func:`estimate_moments`): one number per epoch (an array of shape ``(E,)``), or a
        sequence with one entry per epoch (same order as ``times``), each one number for
        the epoch's grains or an array per grain, shape ``(n_i,)`` (the same in every
        component) or the shape of the epoch's samples (per grain and component).

    Returns
    -------
    Observations
        ``a2``, ``temperature`` and errors at every epoch, with ``cov`` (order ``[a2, T]``)
        from :func:`estimate_moments`; ``n_samples`` and ``sample_kind`` are set without
        ``velocity_errors`` only (:func:`sonine_covariance` does not describe deconvolved
        estimates).
    """
    where = f"{source}: " if source else ""
    kind = check_choice("kind", kind, tuple(SAMPLE_KINDS))
    tu = as_unit(f"{where}time_unit", time_unit, u.s)
    vu = as_unit(f"{where}velocity_unit", velocity_unit, u.m / u.s)
    Tu = as_unit(f"{where}temperature_unit",
                 vu**2 if temperature_unit is None else temperature_unit, u.m**2 / u.s**2)
    t = to_plain(f"{where}times", times, tu)
    if t.ndim != 1 or t.size == 0:
        raise InputError(f"{where}times must be a non-empty 1-D array")
    if t.size > MAX_EPOCHS:
        raise InputError(f"{where}times: {t.size} epochs; the number of epochs must be in "
                         f"[1, {MAX_EPOCHS}] (MAX_EPOCHS, docs/limits.md)")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{where}times must be finite")
    if isinstance(samples, np.ndarray) and samples.dtype != object:
        raise InputError(f"{where}samples must be a list with one array per epoch")
    if len(samples) != t.size:
        raise InputError(f"{where}samples must have one array per epoch: {t.size} times but "
                         f"{len(samples)} arrays")
    order = np.argsort(t, kind="stable")
    if np.any(np.diff(t[order]) == 0):
        k = int(np.flatnonzero(np.diff(t[order]) == 0)[0])
        raise InputError(f"{where}times: duplicate epoch {t[order][k]:g}")
    n = t.size
    epoch_errors = _epoch_errors(velocity_errors, n, vu, where)
    a2 = np.empty(n)
    T = np.empty(n)
    cov = np.empty((n, 2, 2))
    counts = np.empty(n, dtype=np.int64)
    factor = (vu**2).to(Tu)
    for k, i in enumerate(order):
        vi = to_plain(f"{where}samples[{i}]", samples[i], vu)
        try:
            a2_k, T_k, c = estimate_moments(vi, kind, errors=errors,
                                            velocity_errors=epoch_errors[i])
        except InputError as err:
            raise InputError(f"{where}epoch {i} (time {t[i]:g}): {err}") from None
        a2[k], T[k] = a2_k, T_k * factor
        counts[k] = len(vi)
        c = c.copy()
        c[1, :] *= factor
        c[:, 1] *= factor
        cov[k] = c
    return Observations(
        time=t[order],
        a2=a2,
        a2_err=np.sqrt(cov[:, 0, 0]),
        temperature=T,
        temperature_err=np.sqrt(cov[:, 1, 1]),
        time_unit=tu,
        temperature_unit=Tu,
        source=source,
        cov=cov,
        n_samples=counts if velocity_errors is None else None,
        sample_kind=kind if velocity_errors is None else None,
    )


def _epoch_errors(velocity_errors: Any, n_epochs: int, vu: u.UnitBase, where: str
                  ) -> list[Any]:
    """``velocity_errors`` of :func:`from_samples` as one entry per epoch (plain numbers in
    ``vu``; ``None`` each without errors)."""
    if velocity_errors is None:
        return [None] * n_epochs
    if isinstance(velocity_errors, u.Quantity | np.ndarray) and np.ndim(velocity_errors) == 1:
        entries = list(velocity_errors)  # one number per epoch
    elif isinstance(velocity_errors, list | tuple):
        entries = list(velocity_errors)
    else:
        raise InputError(f"{where}velocity_errors must be one number per epoch (shape "
                         f"({n_epochs},)) or a list with one entry per epoch")
    if len(entries) != n_epochs:
        raise InputError(f"{where}velocity_errors must have one entry per epoch: {n_epochs} "
                         f"times but {len(entries)} entries")
    return [to_plain(f"{where}velocity_errors[{i}]", e, vu) for i, e in enumerate(entries)]


__all__ = [
    "Observations",
    "read_csv",
    "write_csv",
    "from_samples",
    "estimate_moments",
    "MomentEstimate",
    "sonine_covariance",
    "sample_velocities",
    "speed_cdf",
    "clipped_a2",
    "clipped_x_moments",
    "CSV_COLUMNS",
    "SAMPLE_KINDS",
]
