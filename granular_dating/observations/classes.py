"""Observations of a polydisperse cloud: per size class and epoch (format in docs/formats.md).

A :class:`ClassObservations` holds, for ``K`` size classes (radii ``R_k``, increasing) and
``N`` epochs of the observer's clock, the measured temperature of each class, its velocity
dispersion squared per component ``T_k/m_k = <|v - <v>_k|^2>/3`` (per unit mass, as the
monodisperse :class:`granular_dating.observations.Observations`), and its Sonine
coefficient ``a2_k``, with one-sigma errors; NaN marks "not measured".  At the impact all
classes share one ``T_k = m_k <v^2>_k/3`` (docs/mixtures.md).  It is made

* from a CSV file with a ``grain_radius`` column (:func:`read_class_csv`): the rows with the
  same time and different radii are the classes at that epoch; or
* from raw velocity samples that carry a radius per grain (:func:`from_class_samples`):
  the grains are binned into the classes (edges at the geometric midpoints of neighbouring
  class radii, the binning rule of :mod:`granular_dating.cloud.sizes`) and each class's
  moments are estimated by :func:`granular_dating.observations.estimate_moments`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import astropy.units as u
import numpy as np

from ..base.textfile import read_text
from ..base.validation import InputError, as_unit, check_choice
from ..cloud.sizes import MAX_CLASSES
from . import data as _data
from .data import (
    CSV_COLUMNS,
    Observations,
    _check_row,
    _csv_rows,
    _parse_cell,
    check_measured,
)
from .samples import estimate_moments

log = logging.getLogger(__name__)

#: Columns of a polydisperse observations CSV: those of ``observations.CSV_COLUMNS`` and
#: ``grain_radius`` (in ``[observations] radius_unit``).
CLASS_CSV_COLUMNS: tuple[str, ...] = CSV_COLUMNS + ("grain_radius",)

#: Relative tolerance within which two radii of a CSV are one class.
RADIUS_RTOL: float = 1e-9


@dataclass(frozen=True, eq=False)
class ClassObservations:
    """Measurements of the size classes of a cooling polydisperse cloud.

    Attributes
    ----------
    time : ndarray (N,)
        Epochs on the observer's clock (``time_unit``), strictly increasing.
    radius : ndarray (K,)
        Class radii (``radius_unit``), strictly increasing; class 0 is the smallest.
    a2, a2_err : ndarray (K, N)
        ``a2_k`` and its error (NaN: not measured).
    temperature, temperature_err : ndarray (K, N)
        ``T_k/m_k`` per component and its error, in ``temperature_unit`` (NaN: not
        measured).
    time_unit, temperature_unit, radius_unit : astropy unit
        Units (``temperature_unit`` converts to m2/s2, ``radius_unit`` to m).
    source : str
        Where the data came from.
    cov : ndarray (K, N, 2, 2) or None
        Covariance of ``(a2_k, T_k/m_k)`` per class and epoch (from raw samples).
    """

    time: np.ndarray
    radius: np.ndarray
    a2: np.ndarray
    a2_err: np.ndarray
    temperature: np.ndarray
    temperature_err: np.ndarray
    time_unit: Any
    temperature_unit: Any
    radius_unit: Any
    source: str = ""
    cov: np.ndarray | None = None

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else ""
        object.__setattr__(self, "time_unit", as_unit(f"{where}time_unit", self.time_unit, u.s))
        object.__setattr__(self, "temperature_unit", as_unit(
            f"{where}temperature_unit", self.temperature_unit, u.m**2 / u.s**2))
        object.__setattr__(self, "radius_unit",
                           as_unit(f"{where}radius_unit", self.radius_unit, u.m))
        t = np.array(self.time, dtype=float)
        r = np.array(self.radius, dtype=float)
        if t.ndim != 1 or not 1 <= t.size <= _data.MAX_EPOCHS or not np.all(np.isfinite(t)):
            raise InputError(f"{where}time must be 1 to {_data.MAX_EPOCHS} finite epochs")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            raise InputError(f"{where}time must be strictly increasing")
        if r.ndim != 1 or not 1 <= r.size <= MAX_CLASSES:
            raise InputError(f"{where}grain_radius: 1 to {MAX_CLASSES} size classes, got "
                             f"{r.size}")
        if not np.all(np.isfinite(r) & (r > 0)) or np.any(np.diff(r) <= 0):
            raise InputError(f"{where}grain_radius must be finite, > 0 and one per class "
                             "(strictly increasing)")
        shape = (r.size, t.size)
        arrays = {"time": t, "radius": r}
        for name in ("a2", "a2_err", "temperature", "temperature_err"):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != shape:
                raise InputError(f"{where}{name} must have shape {shape} (classes, epochs), "
                                 f"got {a.shape}")
            if np.any(np.isinf(a)):
                raise InputError(f"{where}{name} must be finite or NaN (not measured)")
            arrays[name] = a
        check_measured(arrays, where)
        empty = np.all(np.isnan(arrays["a2"]) & np.isnan(arrays["temperature"]), axis=1)
        if np.any(empty):
            k = int(np.flatnonzero(empty)[0])
            raise InputError(f"{where}size class of grain_radius {r[k]:g} has no measurement "
                             "(drop it, or measure it)")
        for name, a in arrays.items():
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.cov is not None:
            c = np.array(self.cov, dtype=float)
            if c.shape != shape + (2, 2):
                raise InputError(f"{where}cov must have shape {shape + (2, 2)}")
            c.setflags(write=False)
            object.__setattr__(self, "cov", c)

    # -- views -----------------------------------------------------------------------------
    @property
    def K(self) -> int:
        """Number of size classes."""
        return int(self.radius.size)

    @property
    def n_epochs(self) -> int:
        """Number of epochs."""
        return int(self.time.size)

    def __len__(self) -> int:
        return self.n_epochs

    @property
    def has_a2(self) -> bool:
        """Whether any ``a2_k`` is measured."""
        return bool(np.any(~np.isnan(self.a2)))

    @property
    def has_temperature(self) -> bool:
        """Whether any class temperature is measured."""
        return bool(np.any(~np.isnan(self.temperature)))

    @property
    def window(self) -> float:
        """``time[-1] - time[0]`` (``time_unit``)."""
        return float(self.time[-1] - self.time[0])

    @property
    def radius_m(self) -> np.ndarray:
        """Class radii in m."""
        return self.radius * float(u.Unit(self.radius_unit).to(u.m))

    def rows(self) -> dict[str, np.ndarray]:
        """The measurements as rows ``(epoch, class)`` with something measured, ordered by
        time then class: ``time``, ``klass`` (class index), ``a2``, ``a2_err``,
        ``temperature``, ``temperature_err`` and ``cov`` (rows, 2, 2) or None."""
        measured = ~(np.isnan(self.a2) & np.isnan(self.temperature))  # (K, N)
        ep, kl = np.nonzero(measured.T)  # epoch-major: time order, then class
        out = {"time": self.time[ep], "klass": kl.astype(np.int64), "epoch": ep.astype(np.int64)}
        for name in ("a2", "a2_err", "temperature", "temperature_err"):
            out[name] = np.asarray(getattr(self, name))[kl, ep]
        out["cov"] = None if self.cov is None else np.asarray(self.cov)[kl, ep]
        return out

    def of_class(self, k: int) -> Observations:
        """The monodisperse :class:`~granular_dating.observations.Observations` of class
        ``k`` alone (its epochs with a measurement)."""
        if not 0 <= int(k) < self.K:
            raise InputError(f"class must be in [0, {self.K - 1}], got {k!r}")
        k = int(k)
        keep = ~(np.isnan(self.a2[k]) & np.isnan(self.temperature[k]))
        cov = None
        if self.cov is not None:
            cov = np.asarray(self.cov)[k][keep]
        return Observations(self.time[keep], self.a2[k][keep], self.a2_err[k][keep],
                            self.temperature[k][keep], self.temperature_err[k][keep],
                            self.time_unit, self.temperature_unit,
                            source=f"{self.source} (class {k}, R = {self.radius[k]:g} "
                                   f"{self.radius_unit})", cov=cov)

    def __repr__(self) -> str:
        return (f"ClassObservations({self.n_epochs} epochs, {self.K} classes R = "
                f"{', '.join(f'{r:g}' for r in self.radius)} {self.radius_unit}, "
                f"source={self.source!r})")


def csv_has_radius(path: str | Path) -> bool:
    """Whether an observations CSV has a ``grain_radius`` column (its header)."""
    path = Path(path)
    text = read_text(path, max_bytes=_data.MAX_CSV_BYTES, src=str(path),
                     what="an observations file")
    rows = _csv_rows(text, str(path))
    return bool(rows) and "grain_radius" in [h.strip().lower() for h in rows[0][1]]


def read_class_csv(path: str | Path, *, time_unit: Any, radius_unit: Any,
                   temperature_unit: Any = "m2 / s2") -> ClassObservations:
    """Read per-class observations from a CSV file with a ``grain_radius`` column.

    The format of :func:`granular_dating.observations.read_csv` with the column
    ``grain_radius`` (required, in ``radius_unit``): every row is one class at one epoch;
    rows with the same time and different radii are the classes at that epoch; radii equal
    within 1e-9 relative are one class; a (time, radius) pair may appear once.  The
    ``temperature`` of a row is the class's ``T_k/m_k``, its velocity dispersion squared per
    component.

    Raises
    ------
    InputError
        One line naming the file and the line/column at fault.
    """
    path = Path(path)
    src = str(path)
    tu = as_unit(f"{src}: time_unit", time_unit, u.s)
    Tu = as_unit(f"{src}: temperature_unit", temperature_unit, u.m**2 / u.s**2)
    ru = as_unit(f"{src}: radius_unit", radius_unit, u.m)
    text = read_text(path, max_bytes=_data.MAX_CSV_BYTES, src=src, what="an observations file")
    rows = _csv_rows(text, src)
    if not rows:
        raise InputError(f"{src}: no header row (the file is empty or only comments)")
    header_line, header = rows[0]
    columns = [h.strip().lower() for h in header]
    where = f"{src}, line {header_line} (header)"
    for col in columns:
        if col not in CLASS_CSV_COLUMNS:
            raise InputError(f"{where}: unknown column {col!r}; known columns: "
                             f"{', '.join(CLASS_CSV_COLUMNS)}")
        if columns.count(col) > 1:
            raise InputError(f"{where}: column {col!r} appears twice")
    for need in ("time", "grain_radius"):
        if need not in columns:
            raise InputError(f"{where}: missing column {need!r} (required)")
    for value, err in (("a2", "a2_err"), ("temperature", "temperature_err")):
        if (value in columns) != (err in columns):
            have, miss = (value, err) if value in columns else (err, value)
            raise InputError(f"{where}: column {have!r} needs column {miss!r}")
    data: list[dict[str, float]] = []
    lines: list[int] = []
    for lineno, cells in rows[1:]:
        if len(cells) != len(columns):
            raise InputError(f"{src}, line {lineno}: {len(cells)} cells, but the header "
                             f"(line {header_line}) has {len(columns)} columns")
        values = {c: math.nan for c in CLASS_CSV_COLUMNS}
        for col, cell in zip(columns, cells, strict=True):
            if col == "grain_radius" and cell.strip() == "":
                raise InputError(f"{src}, line {lineno}, column 'grain_radius': empty; every "
                                 "row needs the radius of its class")
            values[col] = _parse_cell(cell, src, lineno, col)
        if not values["grain_radius"] > 0:
            raise InputError(f"{src}, line {lineno}, column 'grain_radius': must be > 0, got "
                             f"{values['grain_radius']:g}")
        _check_row(values, src, lineno)
        data.append(values)
        lines.append(lineno)
    if not data:
        raise InputError(f"{src}: no data rows after the header (line {header_line})")
    radii_all = np.array([d["grain_radius"] for d in data])
    classes: list[float] = []
    for r in np.sort(radii_all):
        if not classes or r > classes[-1] * (1 + RADIUS_RTOL):
            classes.append(float(r))
    if len(classes) > MAX_CLASSES:
        raise InputError(f"{src}: {len(classes)} distinct grain_radius values; at most "
                         f"{MAX_CLASSES} size classes")
    cls = np.array(classes)
    times = np.unique([d["time"] for d in data])
    shape = (cls.size, times.size)
    arr = {k: np.full(shape, np.nan) for k in ("a2", "a2_err", "temperature", "temperature_err")}
    seen: dict[tuple[int, int], int] = {}
    for d, lineno in zip(data, lines, strict=True):
        k = int(np.argmin(np.abs(np.log(cls / d["grain_radius"]))))
        j = int(np.searchsorted(times, d["time"]))
        if (k, j) in seen:
            raise InputError(f"{src}, line {lineno}: time {d['time']:g} and grain_radius "
                             f"{d['grain_radius']:g} appear twice (also on line "
                             f"{seen[(k, j)]})")
        seen[(k, j)] = lineno
        for name in arr:
            arr[name][k, j] = d[name]
    if np.all(np.isnan(arr["a2"])) and np.all(np.isnan(arr["temperature"])):
        raise InputError(f"{src}: no usable data: no row has a2 or temperature measured")
    return ClassObservations(times, cls, arr["a2"], arr["a2_err"], arr["temperature"],
                             arr["temperature_err"], tu, Tu, ru, source=src)


def write_class_csv(obs: ClassObservations, path: str | Path, *, comment: str = "") -> Path:
    """Write ``obs`` in the format :func:`read_class_csv` reads (``repr`` precision; the
    units belong in the scene file)."""
    path = Path(path)
    rows = obs.rows()
    cols = ["time", "grain_radius"]
    if obs.has_a2:
        cols += ["a2", "a2_err"]
    if obs.has_temperature:
        cols += ["temperature", "temperature_err"]
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    lines.append(",".join(cols))
    for i in range(rows["time"].size):
        vals = {"time": rows["time"][i], "grain_radius": obs.radius[rows["klass"][i]]}
        for name in ("a2", "a2_err", "temperature", "temperature_err"):
            vals[name] = rows[name][i]
        lines.append(",".join("" if math.isnan(vals[c]) else repr(float(vals[c])) for c in cols))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def class_of(radius: np.ndarray, class_radius: np.ndarray) -> np.ndarray:
    """The class index of each grain radius: edges at the geometric midpoints of the class
    radii (``class_radius`` increasing, same unit)."""
    edges = np.sqrt(class_radius[1:] * class_radius[:-1])
    return np.searchsorted(edges, radius, side="right")


def from_class_samples(times: Any, samples: Sequence[Any], radii: Sequence[Any], *,
                       class_radius: Any, kind: str = "3d", time_unit: Any,
                       velocity_unit: Any, radius_unit: Any, temperature_unit: Any = None,
                       source: str = "", velocity_errors: Any = None) -> ClassObservations:
    """Per-class observations from raw velocity samples with a radius per grain.

    Parameters
    ----------
    times : array_like
        Epochs (``time_unit``), increasing, no duplicates.
    samples : sequence of array_like
        Per epoch, the velocities of its grains, in ``velocity_unit`` (the shapes of
        :func:`granular_dating.observations.estimate_moments` for ``kind``).
    radii : sequence of array_like
        Per epoch, the radius of each grain (``radius_unit``), > 0.
    class_radius : array_like
        The size classes' radii (``radius_unit``), increasing; a grain belongs to the class
        whose bin (edges at the geometric midpoints) holds its radius.
    velocity_errors : sequence of array_like or None
        Per epoch, one-sigma errors of the velocity components (as ``estimate_moments``).

    An epoch's class with fewer than ``observations.MIN_SAMPLES`` grains is not measured
    there (logged).
    """
    kind = check_choice("kind", kind, ("3d", "2d", "los"))
    vu = as_unit("velocity_unit", velocity_unit, u.m / u.s)
    Tu = (vu**2) if temperature_unit is None else as_unit("temperature_unit",
                                                          temperature_unit, u.m**2 / u.s**2)
    t = np.asarray(times, dtype=float)
    if len(samples) != t.size or len(radii) != t.size:
        raise InputError(f"samples and radii need one entry per epoch ({t.size}), got "
                         f"{len(samples)} and {len(radii)}")
    cr = np.asarray(class_radius, dtype=float)
    if cr.ndim != 1 or cr.size < 1 or np.any(cr <= 0) or np.any(np.diff(cr) <= 0):
        raise InputError("class_radius must be increasing radii > 0")
    scale = float((vu**2).to(Tu))
    shape = (cr.size, t.size)
    a2, a2e, T, Te = (np.full(shape, np.nan) for _ in range(4))
    cov = np.full(shape + (2, 2), np.nan)
    for j in range(t.size):
        v = np.asarray(samples[j], dtype=float)
        r = np.asarray(radii[j], dtype=float)
        if r.shape != v.shape[:1]:
            raise InputError(f"epoch {j}: radii must give one radius per grain ({v.shape[0]}), "
                             f"got shape {r.shape}")
        if np.any(~np.isfinite(r) | (r <= 0)):
            raise InputError(f"epoch {j}: grain radii must be finite and > 0")
        k_of = class_of(r, cr)
        errs = None if velocity_errors is None else np.asarray(velocity_errors[j], dtype=float)
        for k in range(cr.size):
            sel = k_of == k
            if int(sel.sum()) < _data.MIN_SAMPLES:
                if sel.any():
                    log.info("epoch %d, class %d: %d grains (< %d): not measured", j, k,
                             int(sel.sum()), _data.MIN_SAMPLES)
                continue
            e = None
            if errs is not None:
                e = errs if errs.ndim == 0 else errs[sel]
            est = estimate_moments(v[sel], kind, velocity_errors=e)
            a2[k, j], T[k, j] = est.a2, est.temperature * scale
            c = np.array(est.cov, dtype=float)
            c[1, :] *= scale
            c[:, 1] *= scale
            cov[k, j] = c
            a2e[k, j], Te[k, j] = math.sqrt(c[0, 0]), math.sqrt(c[1, 1])
    return ClassObservations(t, cr, a2, a2e, T, Te, time_unit, Tu, radius_unit,
                             source=source, cov=cov)


__all__ = ["ClassObservations", "read_class_csv", "write_class_csv", "from_class_samples",
           "csv_has_radius", "class_of", "CLASS_CSV_COLUMNS"]
