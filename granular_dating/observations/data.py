"""What was measured: the :class:`Observations` container and its CSV file.

An :class:`Observations` holds, per epoch of the observer's clock, the measured Sonine
coefficient ``a2`` and/or the granular temperature ``T`` (per unit grain mass) with their
one-sigma errors; ``NaN`` marks "not measured at this epoch".  It is read from a CSV file
(:func:`read_csv`, format in ``docs/formats.md``) or made from raw velocity samples
(:mod:`granular_dating.observations.samples`).
"""

from __future__ import annotations

import csv
import io
import logging
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import astropy.units as u
import numpy as np

from ..base.textfile import read_text
from ..base.validation import InputError, as_unit, check_choice, to_plain
from .velocities import (  # the synthetic samples and the estimator's exact error, re-exported
    SAMPLE_KINDS,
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
        check_measured(arrays, where, lambda bad: f"; epoch {int(np.flatnonzero(bad)[0])} "
                       "has only one of them")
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


def check_measured(arrays: dict[str, np.ndarray], where: str,
                   locate: Any = None) -> None:
    """Refuse a value without its error (or the reverse), an error ``<= 0`` where its value is
    measured, and a temperature ``<= 0``; ``NaN`` is "not measured".  ``locate(bad)`` (a
    boolean mask of the unpaired entries) ends the message of an unpaired one."""
    for value, err in (("a2", "a2_err"), ("temperature", "temperature_err")):
        v, e = arrays[value], arrays[err]
        bad = np.isnan(v) != np.isnan(e)
        if np.any(bad):
            raise InputError(f"{where}{value} and {err} must be measured together"
                             + ("" if locate is None else locate(bad)))
        if np.any(e[~np.isnan(e)] <= 0):
            raise InputError(f"{where}{err} must be > 0 where {value} is measured")
    if np.any(arrays["temperature"][~np.isnan(arrays["temperature"])] <= 0):
        raise InputError(f"{where}temperature must be > 0 where measured")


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
                        "granular_dating.observations.classes.read_class_csv)")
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


__all__ = [
    "Observations",
    "read_csv",
    "write_csv",
    "CSV_COLUMNS",
    "MIN_SAMPLES",
    "FEW_SAMPLES",
    "MAX_EPOCHS",
    "MAX_SAMPLES_PER_EPOCH",
    "MAX_CSV_BYTES",
]
