"""The result of a dating fit: an arviz DataTree, ``summary.json`` and minimal figures.

:func:`build_result` turns the sampler's output (:class:`granular_dating.sampling.FitRun`) into a
:class:`Result`:

* ``posterior``: the sampled parameters (``impact_time``, ``delta``, ``tau_c0``, and
  ``initial_temperature`` when sampled) and the derived ``age``, ``tau_0``, ``A_alpha25`` (when
  ``T0`` is known), ``number_density`` and ``grain_diameter`` (when ``n`` is given); each
  variable's ``attrs`` carry ``unit`` (astropy string) and ``label``.  A single-mode fit keeps
  the ensemble's walkers as chains; a multimodal fit stores the *mixture* of the modes (each mode
  contributing in proportion to its probability; ``sample_stats.mode`` says which) and each
  mode's own chains in the groups ``mode_0``, ``mode_1``, ...
* ``sample_stats``: ``lp`` (log posterior in sampling variables) and ``mode``;
* ``observed_data`` (``a2``, ``temperature``) and ``constant_data`` (their errors), over the
  dimension ``epoch`` with coordinate ``time``;
* ``posterior_predictive``: replicated ``a2`` and ``temperature`` (model plus noise) for up to
  ``MAX_PREDICTIVE`` posterior draws (a subset of the ``draw`` coordinate when there are more).

``summary.json`` follows docs/formats.md: ``{"scene", "model", "parameters": {NAME: {"unit",
"median", "q05", "q95", "r_hat", "ess_bulk", "prior_dominated", "width_ratio"}}, "modes",
...}``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import derived
from .diskio import HDF5_OVERHEAD_BYTES, RESULTS_FIXED_BYTES, clear_os_error, ensure_free
from .parameters import LABELS, LOG_SCALED
from .validation import InputError

if TYPE_CHECKING:
    from .fitrun import FitRun
    from .observations import Observations

log = logging.getLogger(__name__)

#: At most this many posterior draws get a posterior-predictive replicate.
MAX_PREDICTIVE: int = 4000

#: A parameter whose posterior 90 % interval is wider than this fraction of its prior's 90 %
#: interval (in log for positive quantities) is reported as prior-dominated.
PRIOR_DOMINATED_RATIO: float = 0.5

#: Quantities of summary.json, in order (docs/formats.md), then the extras.
SUMMARY_PARAMETERS: tuple[str, ...] = (
    "impact_time", "delta", "tau_c0", "initial_temperature", "A_alpha25", "grain_diameter",
    "age", "tau_0", "number_density",
)

#: Quantities summarised on a log scale (positive) for the prior-dominance test.
_POSITIVE = LOG_SCALED


# --------------------------------------------------------------------------------------
# Quantities from sampling variables
# --------------------------------------------------------------------------------------


def quantities(space: Any, theta: np.ndarray, *, last_epoch: float, time_unit: Any,
               temperature_unit: Any, number_density: np.ndarray | float | None
               ) -> dict[str, np.ndarray]:
    """Sampled and derived quantities of sampling-variable draws ``theta (..., d)``.

    Times are in ``time_unit``, temperatures in ``temperature_unit``, ``A_alpha25`` in
    (s/m)^(1/5), ``grain_diameter`` in m, ``number_density`` in m^-3.
    """
    import astropy.units as u

    par = space.to_physical(theta)
    out = dict(par)
    out["age"] = derived.age(par["impact_time"], last_epoch)
    out["tau_0"] = derived.tau_0(par["tau_c0"], par["delta"])
    if "initial_temperature" in par:
        t0_si = par["initial_temperature"] * float(u.Unit(temperature_unit).to(u.m**2 / u.s**2))
        out["A_alpha25"] = derived.a_alpha25(par["delta"], t0_si)
        if number_density is not None:
            n = np.broadcast_to(np.asarray(number_density, dtype=float), par["delta"].shape)
            tau_s = par["tau_c0"] * float(u.Unit(time_unit).to(u.s))
            out["number_density"] = np.array(n, dtype=float)
            out["grain_diameter"] = _grain_diameter(tau_s, t0_si, n)
    elif number_density is not None:
        out["number_density"] = np.array(
            np.broadcast_to(np.asarray(number_density, dtype=float), par["delta"].shape))
    return out


def _grain_diameter(tau_s: np.ndarray, t0_si: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The inverse map of :func:`granular_dating.scene.grain_diameter_from_tau`, NaN where no
    gas grain fits (prior draws can be anywhere)."""
    from .scene import grain_diameter_from_tau

    return np.asarray(grain_diameter_from_tau(tau_s, t0_si, n, invalid="nan"), dtype=float)


def units_of(time_unit: Any, temperature_unit: Any) -> dict[str, str]:
    """Unit strings (astropy-parseable) of every quantity."""
    import astropy.units as u

    tu = u.Unit(time_unit).to_string()
    Tu = u.Unit(temperature_unit).to_string()
    return {
        "impact_time": tu, "age": tu, "tau_c0": tu, "tau_0": tu, "delta": "",
        "initial_temperature": Tu, "A_alpha25": derived.A_ALPHA25_UNIT,
        "grain_diameter": "m", "number_density": "1 / m3",
    }


# --------------------------------------------------------------------------------------
# The Result
# --------------------------------------------------------------------------------------


class Result:
    """The posterior of a dating fit.

    Attributes
    ----------
    data : xarray.DataTree
        The arviz DataTree (groups described in the module docstring).
    """

    def __init__(self, data: Any, summary: dict[str, Any]) -> None:
        self.data = data
        self._summary = summary

    def summary(self) -> dict[str, Any]:
        """The dict written as ``summary.json`` (a copy)."""
        return json.loads(json.dumps(self._summary))

    @property
    def posterior(self) -> Any:
        """The posterior group (xarray Dataset)."""
        return self.data["posterior"].to_dataset()

    def draws(self, name: str) -> np.ndarray:
        """All posterior draws of a quantity, flattened (its unit: ``summary()``)."""
        return np.asarray(self.data["posterior"][name].values, dtype=float).ravel()

    def save(self, out_dir: str | os.PathLike[str], *, force: bool = False,
             figures: bool = True) -> Path:
        """Write ``posterior.nc``, the figures and ``summary.json`` into ``out_dir``.

        Each file is written to a temporary file and moved into place (``os.replace``), in
        that order: ``summary.json``, which says a result is complete, comes last, so a
        failure (full disk, Ctrl-C) leaves either the old pair of files or a new
        ``posterior.nc`` next to the old (or no) summary, never a new summary without its
        posterior.  Existing results are not overwritten unless ``force``.

        Raises
        ------
        InputError
            If results exist and not ``force``.
        OSError
            One line naming the file (``[Errno 28] No space left on device (writing
            .../posterior.nc)``); no temporary file is left behind.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for name in ("posterior.nc", "summary.json"):
            if (out / name).exists() and not force:
                raise InputError(f"{out / name} exists; use force=True (--force) to overwrite")
        ensure_free(out, self._bytes_estimate(figures), f"the results {out / 'posterior.nc'}")
        _atomic_write(out / "posterior.nc",
                      lambda p: self.data.to_netcdf(p, engine="h5netcdf"))
        if figures:
            write_figures(self, out)
        _atomic_write(out / "summary.json",
                      lambda p: Path(p).write_text(json.dumps(self._summary, indent=2) + "\n"))
        return out

    def _bytes_estimate(self, figures: bool) -> int:
        """Bytes :meth:`save` writes, about (arrays + 25 % + HDF5 and figure margins)."""
        arrays = sum(int(v.nbytes) for node in self.data.subtree
                     for v in node.dataset.variables.values())
        return (int(1.25 * arrays) + HDF5_OVERHEAD_BYTES
                + (RESULTS_FIXED_BYTES if figures else 64 * 1024))

    @classmethod
    def load(cls, out_dir: str | os.PathLike[str]) -> Result:
        """Read a saved result back."""
        import xarray as xr

        out = Path(out_dir)
        data = xr.open_datatree(out / "posterior.nc", engine="h5netcdf").load()
        summary = json.loads((out / "summary.json").read_text())
        return cls(data, summary)

    def __repr__(self) -> str:
        s = self._summary
        p = s["parameters"]["impact_time"]
        return (f"Result(model={s['model']!r}, impact_time median {p['median']:.6g} "
                f"[{p['q05']:.6g}, {p['q95']:.6g}] {p['unit']}, modes={len(s['modes'])}, "
                f"converged={s['convergence']['converged']})")


def _atomic_write(path: Path, writer: Any) -> None:
    """``writer(tmp)`` to a temporary file next to ``path``, then ``os.replace`` it there.

    An ``OSError`` becomes one line naming ``path`` (h5py's messages are long and name the
    temporary file); the temporary file is removed on any failure.
    """
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise clear_os_error(err, path, "writing") from None
    os.close(fd)
    try:
        writer(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as err:
        raise clear_os_error(err, path, "writing") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


# --------------------------------------------------------------------------------------
# Building it
# --------------------------------------------------------------------------------------


def _mixture(chains: list[np.ndarray], lps: list[np.ndarray], weights: np.ndarray,
             rng: np.random.Generator, n_chains: int = 4
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draws of the mixture of modes: (n_chains, draws, d), lp and mode label."""
    flats = [c.reshape(-1, c.shape[-1]) for c in chains]
    flps = [lp.reshape(-1) for lp in lps]
    sizes = np.array([f.shape[0] for f in flats], dtype=float)
    pos = weights > 0
    total = int(np.floor(np.min(sizes[pos] / weights[pos])))
    take = np.minimum(np.round(weights * total).astype(int), sizes.astype(int))
    th, lp, lab = [], [], []
    for k, (f, fl) in enumerate(zip(flats, flps, strict=True)):
        idx = rng.choice(f.shape[0], size=take[k], replace=False)
        th.append(f[idx])
        lp.append(fl[idx])
        lab.append(np.full(take[k], k))
    th = np.concatenate(th)
    lp = np.concatenate(lp)
    lab = np.concatenate(lab)
    perm = rng.permutation(th.shape[0])
    m = (th.shape[0] // n_chains) * n_chains
    perm = perm[:m]
    shape = (n_chains, m // n_chains)
    return th[perm].reshape(*shape, -1), lp[perm].reshape(shape), lab[perm].reshape(shape)


def _rhat_ess(x: np.ndarray) -> tuple[float, float]:
    import arviz_stats

    x = np.asarray(x, dtype=float)
    if x.shape[1] < 4 or not np.all(np.isfinite(x)):
        return math.nan, math.nan
    if np.ptp(x) == 0:
        return math.nan, math.nan
    r = float(arviz_stats.rhat(x, chain_axis=0, draw_axis=1))
    e = float(arviz_stats.ess(x, chain_axis=0, draw_axis=1))
    return r, e


def _width(x: np.ndarray, positive: bool) -> float:
    x = np.asarray(x, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if positive:
        x = np.log(x[x > 0])
    if x.size < 2:
        return math.nan
    lo, hi = np.quantile(x, [0.05, 0.95])
    return float(hi - lo)


def _clean(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.floating):
        return _clean(float(x))
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def build_result(run: FitRun, priors: dict[str, Any], obs: Observations, *,
                 number_density: float | None,
                 scene: str = "") -> Result:
    """Assemble the :class:`Result` of a :class:`granular_dating.sampling.FitRun`."""
    import arviz_base

    import granular_dating

    space = run.logpost.space
    data = run.logpost.data
    rng = run.post_rng if run.post_rng is not None else np.random.default_rng(run.seed)
    last = float(data.time[-1])
    units = units_of(obs.time_unit, obs.temperature_unit)

    def nd_draws(shape: tuple[int, ...]) -> np.ndarray | float | None:
        if "number_density" in priors:
            return priors["number_density"].sample(rng, shape)
        return number_density

    # per-mode quantities (for diagnostics and the mode groups)
    per_mode = []
    for ch in run.chains:
        per_mode.append(quantities(space, ch, last_epoch=last, time_unit=obs.time_unit,
                                   temperature_unit=obs.temperature_unit,
                                   number_density=nd_draws(ch.shape[:2])))
    if len(run.chains) == 1:
        theta, lp = run.chains[0], run.log_prob[0]
        label = np.zeros(lp.shape, dtype=int)
        q = per_mode[0]
    else:
        theta, lp, label = _mixture(run.chains, run.log_prob, run.weights, rng)
        q = quantities(space, theta, last_epoch=last, time_unit=obs.time_unit,
                       temperature_unit=obs.temperature_unit,
                       number_density=nd_draws(theta.shape[:2]))

    # prior widths (prior draws pushed through the same maps)
    prior_theta = space.sample_prior(rng, 20000)
    prior_q = quantities(space, prior_theta, last_epoch=last, time_unit=obs.time_unit,
                         temperature_unit=obs.temperature_unit,
                         number_density=nd_draws((20000,)))

    # summary parameters
    params: dict[str, Any] = {}
    for n in SUMMARY_PARAMETERS:
        entry: dict[str, Any] = {"unit": units[n], "label": LABELS[n]}
        if n not in q:
            entry.update({"median": None, "q05": None, "q95": None, "r_hat": None,
                          "ess_bulk": None, "prior_dominated": None, "width_ratio": None,
                          "note": _missing_note(n, space, number_density is not None)})
            if n not in ("number_density", "tau_0"):
                params[n] = entry
            continue
        x = np.asarray(q[n], dtype=float).ravel()
        x = x[np.isfinite(x)]
        if x.size == 0:
            med = q05 = q95 = math.nan
        else:
            q05, med, q95 = (float(v) for v in np.quantile(x, [0.05, 0.5, 0.95]))
        rh, es = [], []
        for pm in per_mode:
            r, e = _rhat_ess(pm[n])
            rh.append(r)
            es.append(e)
        prior_width = _width(prior_q[n], n in _POSITIVE) if n in prior_q else math.nan
        ratio = (_width(q[n], n in _POSITIVE) / prior_width
                 if math.isfinite(prior_width) and prior_width > 0 else math.nan)
        entry.update({
            "median": med, "q05": q05, "q95": q95,
            "r_hat": float(np.nanmax(rh)) if np.any(np.isfinite(rh)) else math.nan,
            "ess_bulk": float(np.nanmin(es)) if np.any(np.isfinite(es)) else math.nan,
            "prior_dominated": bool(ratio > PRIOR_DOMINATED_RATIO) if math.isfinite(ratio)
            else None,
            "width_ratio": ratio,
        })
        if n == "number_density" and "number_density" not in priors:
            entry["note"] = "fixed input (no number_density_err given)"
        params[n] = entry

    # modes
    ji = space.index("impact_time")
    modes_out = []
    sampled = {k: i for i, k in enumerate(run.sampled_index)}
    for k, m in enumerate(run.modes):
        d: dict[str, Any] = {
            "impact_time_low": float(m.impact_range[0]),
            "impact_time_high": float(m.impact_range[1]),
            "impact_time_best": float(m.theta[ji]),
            "log_post_best": m.log_post,
            "log_evidence_laplace": m.log_laplace,
            "sampled": bool(m.sampled),
        }
        if k in sampled:
            i = sampled[k]
            ti = per_mode[i]["impact_time"].ravel()
            ag = per_mode[i]["age"].ravel()
            dg = run.diagnostics[i]
            d.update({
                "probability": float(run.weights[i]),
                "probability_err": float(run.weight_errors[i]),
                "log_evidence": float(run.log_evidence[i]),
                "impact_time_median": float(np.median(ti)),
                "impact_time_q05": float(np.quantile(ti, 0.05)),
                "impact_time_q95": float(np.quantile(ti, 0.95)),
                "age_median": float(np.median(ag)),
                "age_q05": float(np.quantile(ag, 0.05)),
                "age_q95": float(np.quantile(ag, 0.95)),
                "delta_median": float(np.median(per_mode[i]["delta"])),
                "converged": bool(dg.converged),
                "diagnostics": dg.to_json(),
                "acceptance_fraction": float(np.mean(run.acceptance[i])),
            })
        else:
            d.update({"probability": 0.0, "probability_err": None,
                      "note": "Laplace weight below min_mode_weight: not sampled"})
        modes_out.append(d)
    significant = sum(1 for m in modes_out if (m.get("probability") or 0) >= 0.01)
    converged = all(dg.converged for dg in run.diagnostics)
    summary = {
        "scene": scene,
        "model": run.model,
        "model_info": run.model_info,
        "parameters": params,
        "modes": modes_out,
        "multimodal": significant > 1,
        "convergence": {
            "converged": converged,
            "warnings": list(run.warnings),
            "criteria": {
                "n_tau": run.settings.n_tau, "tau_rtol": run.settings.tau_rtol,
                "rhat_max": run.settings.rhat_max, "ess_min": run.settings.ess_min,
                "max_steps": run.settings.max_steps,
            },
        },
        "seed": int(run.seed),
        "n_draws": int(lp.size),
        "n_epochs": int(data.time.size),
        "time_unit": units["impact_time"],
        "temperature_unit": units["initial_temperature"],
        "last_epoch": last,
        "sampled_parameters": list(space.names),
        "priors": {k: p.to_dict() for k, p in priors.items()},
        "version": granular_dating.__version__,
    }
    summary = _clean(summary)

    # the DataTree
    attrs_of = {n: {"unit": units[n], "label": LABELS[n]} for n in q}
    posterior = {n: np.asarray(v, dtype=float) for n, v in q.items()}
    epoch = np.arange(data.time.size)
    coords = {"epoch": epoch}
    dims = {"a2": ["epoch"], "temperature": ["epoch"], "a2_err": ["epoch"],
            "temperature_err": ["epoch"], "time": ["epoch"]}
    pp = _posterior_predictive(run, theta, rng)
    tree_dict: dict[str, dict[str, Any]] = {
        "posterior": posterior,
        "sample_stats": {"lp": lp, "mode": label},
        "observed_data": {"a2": data.a2, "temperature": data.temperature, "time": data.time},
        "constant_data": {"a2_err": data.a2_err, "temperature_err": data.temperature_err,
                          "time": data.time},
    }
    dt = arviz_base.from_dict(tree_dict, coords=coords, dims=dims)
    for n, a in attrs_of.items():
        dt["posterior"][n].attrs.update(a)
    for g in ("observed_data", "constant_data"):
        for v in list(dt[g].data_vars):
            unit = units["impact_time"] if v == "time" else (
                units["initial_temperature"] if v.startswith("temperature") else "")
            dt[g][v].attrs["unit"] = unit
    dt["sample_stats"]["lp"].attrs.update({"unit": "", "label": "log posterior (sampling "
                                           "variables)"})
    dt["sample_stats"]["mode"].attrs.update({"unit": "", "label": "mode index"})
    _attach_predictive(dt, pp, units)
    if len(run.chains) > 1:
        import xarray as xr

        for i, pm in enumerate(per_mode):
            ds = xr.Dataset({n: (("chain", "draw"), np.asarray(v, dtype=float))
                             for n, v in pm.items()})
            for n in ds.data_vars:
                ds[n].attrs.update(attrs_of.get(n, {"unit": units.get(n, "")}))
            ds.attrs["mode"] = int(run.sampled_index[i])
            dt[f"mode_{run.sampled_index[i]}"] = xr.DataTree(ds)
    dt.attrs.update({
        "model": run.model,
        "scene": scene,
        "seed": int(run.seed),
        "time_unit": units["impact_time"],
        "temperature_unit": units["initial_temperature"],
        "model_options": json.dumps(run.logpost.model_options),
        "summary_json": json.dumps(summary),
        "granular_dating_version": granular_dating.__version__,
    })
    return Result(dt, summary)


def _missing_note(n: str, space: Any, has_n: bool) -> str:
    if n in ("initial_temperature", "A_alpha25"):
        return ("not available: no temperatures measured and no initial_temperature prior "
                "given (A_alpha25 = delta / T0^(1/10) needs T0)")
    if n == "grain_diameter":
        if not has_n:
            return "not available: needs the number density ([cloud] number_density)"
        return "not available: needs T0 (temperatures or an initial_temperature prior)"
    if n == "number_density":
        return "not given"
    return "not available"


def _posterior_predictive(run: Any, theta: np.ndarray, rng: np.random.Generator
                          ) -> dict[str, Any]:
    """Replicated data (model + noise) for up to MAX_PREDICTIVE draws."""
    lpo = run.logpost
    d = lpo.data
    nc, nd = theta.shape[:2]
    step = max(1, math.ceil(nc * nd / MAX_PREDICTIVE))
    draw_idx = np.arange(0, nd, step)
    th = theta[:, draw_idx].reshape(-1, theta.shape[-1])
    par = lpo.space.to_physical(th)
    a2m, tm = lpo.predict(par)
    n = d.time.size
    ma, mt = d.has_a2, d.has_temperature
    ea = rng.standard_normal(a2m.shape)
    et = rng.standard_normal(tm.shape)
    a2r = a2m + ea * np.where(ma, d.a2_err, np.nan)
    tr = tm + et * np.where(mt, d.temperature_err, np.nan)
    if d.cov is not None:
        both = ma & mt
        for j in np.flatnonzero(both):
            L = np.linalg.cholesky(d.cov[j])
            a2r[:, j] = a2m[:, j] + L[0, 0] * ea[:, j]
            tr[:, j] = tm[:, j] + L[1, 0] * ea[:, j] + L[1, 1] * et[:, j]
    a2r[:, ~ma] = np.nan
    tr[:, ~mt] = np.nan
    shape = (nc, draw_idx.size, n)
    return {"a2": a2r.reshape(shape), "temperature": tr.reshape(shape),
            "a2_model": a2m.reshape(shape), "temperature_model": tm.reshape(shape),
            "draw": draw_idx}


def _attach_predictive(dt: Any, pp: dict[str, Any], units: dict[str, str]) -> None:
    import xarray as xr

    coords = {"chain": dt["posterior"]["chain"].values, "draw": pp["draw"],
              "epoch": np.arange(pp["a2"].shape[-1])}
    ds = xr.Dataset(
        {
            "a2": (("chain", "draw", "epoch"), pp["a2"]),
            "temperature": (("chain", "draw", "epoch"), pp["temperature"]),
        },
        coords=coords,
    )
    ds["a2"].attrs.update({"unit": "", "label": "replicated a2 (model + noise)"})
    ds["temperature"].attrs.update({"unit": units["initial_temperature"],
                                    "label": "replicated temperature (model + noise)"})
    dt["posterior_predictive"] = xr.DataTree(ds)


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------


def write_figures(result: Result, out_dir: str | os.PathLike[str], *, n_curves: int = 300,
                  seed: int = 0, truths: dict[str, float] | None = None) -> list[Path]:
    """Every figure of the result (:func:`granular_dating.plots.write_all`) into ``out_dir``."""
    from .plots import write_all

    return write_all(result, out_dir, truths=truths, n_curves=n_curves, seed=seed)


__all__ = ["Result", "build_result", "write_figures", "quantities", "units_of",
           "MAX_PREDICTIVE", "PRIOR_DOMINATED_RATIO", "SUMMARY_PARAMETERS"]
