"""The result of a dating fit: an arviz DataTree, ``summary.json`` and minimal figures.

:func:`build_result` turns the sampler's output (:class:`granular_dating.inference.fitrun.FitRun`)
into a :class:`Result` through :class:`ResultConverter` (one method per DataTree group, one for the
summary):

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

``summary.json`` (``docs/dating.md``): ``{"scene", "model", "model_info", "parameters": {NAME:
{"unit", "median", "q05", "q95", "r_hat", "ess_bulk", "prior_dominated", "width_ratio",
"prior_edge"}}, "modes", "multimodal", "convergence", "goodness_of_fit", "material", "cloud",
"warnings", ...}``; ``warnings`` gathers every warning of the fit
(:meth:`ResultConverter.warnings`).
"""

from __future__ import annotations

import json
import logging
import math
import os
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import astropy.units as u
import numpy as np

from .. import __version__
from ..base.cache import atomic_write_path, json_float
from ..base.diskio import (
    HDF5_OVERHEAD_BYTES,
    POSTERIOR_FILE,
    RESULTS_FIXED_BYTES,
    SUMMARY_FILE,
    clear_os_error,
    ensure_free,
)
from ..base.validation import InputError
from ..cloud.scene import grain_diameter_from_tau
from ..inference import derived, fitcheck
from ..inference.convergence import fit_converged, summary_block
from ..inference.dating import dating_verdict
from ..inference.parameters import LABELS, LOG_SCALED, units_of
from ..physics.timescales import tau_0
from . import options
from .plots import write_all

if TYPE_CHECKING:
    from ..inference.fitrun import FitRun
    from ..observations import Observations
    from ..scenefile import SceneConfig

log = logging.getLogger(__name__)

#: At most this many posterior draws get a posterior-predictive replicate.
MAX_PREDICTIVE: int = 4000

#: A parameter whose posterior 90 % interval is wider than this fraction of its prior's 90 %
#: interval (in log for positive quantities) is reported as prior-dominated.
PRIOR_DOMINATED_RATIO: float = 0.5

#: Quantities of summary.json, in order (docs/dating.md), then the extras.
SUMMARY_PARAMETERS: tuple[str, ...] = (
    "impact_time", "delta", "tau_c0", "initial_temperature", "A_alpha25", "law_scale",
    "grain_diameter", "age", "tau_0", "number_density", "expansion_time", "grain_radius",
    "dissipative_constant", "size_index",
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
    par = space.to_physical(theta)
    out = dict(par)
    out["age"] = derived.age(par["impact_time"], last_epoch)
    out["tau_0"] = tau_0(np.asarray(par["tau_c0"], float), np.asarray(par["delta"], float))
    law = getattr(space, "law", None)
    if "initial_temperature" in par:
        t0_si = par["initial_temperature"] * float(u.Unit(temperature_unit).to(u.m**2 / u.s**2))
        if law is None:  # the viscoelastic gas: delta = A alpha^(2/5) T0^(1/10)
            out["A_alpha25"] = derived.a_alpha25(par["delta"], t0_si)
        elif law.fixed is None:  # a law's sampled scale: delta = (sqrt(T0) / v_c)^(1/5)
            out["law_scale"] = law.v_c(par["delta"], par["initial_temperature"])
        known = getattr(space, "known", None)  # the grains' radius given: n and A from it
        derive = getattr(space, "derived_quantities", None)  # a polydisperse cloud's n
        if derive is not None:
            out.update(derive(par))
        elif known is not None:
            out.update(known.quantities(par))
        elif number_density is not None:
            n = np.broadcast_to(np.asarray(number_density, dtype=float), par["delta"].shape)
            tau_s = par["tau_c0"] * float(u.Unit(time_unit).to(u.s))
            out["number_density"] = np.array(n, dtype=float)
            out["grain_diameter"] = _grain_diameter(tau_s, t0_si, n)
    elif number_density is not None:
        out["number_density"] = np.array(
            np.broadcast_to(np.asarray(number_density, dtype=float), par["delta"].shape))
    return out


def _grain_diameter(tau_s: np.ndarray, t0_si: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The inverse map of :func:`granular_dating.cloud.scene.grain_diameter_from_tau`, NaN where no
    gas grain fits (prior draws can be anywhere)."""
    return np.asarray(grain_diameter_from_tau(tau_s, t0_si, n, invalid="nan"), dtype=float)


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

    def annotate(self, **entries: Any) -> None:
        """Add top-level entries to the summary (and to its copy in the DataTree's attrs),
        e.g. how the sampler settings were chosen; existing entries are not replaced.

        Raises
        ------
        InputError
            If an entry of that name exists.
        """
        clash = sorted(set(entries) & set(self._summary))
        if clash:
            raise InputError(f"summary already has {', '.join(map(repr, clash))}")
        self._summary.update(json.loads(json.dumps(_clean(entries))))
        self.data.attrs["summary_json"] = json.dumps(self._summary)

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
        for name in (POSTERIOR_FILE, SUMMARY_FILE):
            if (out / name).exists() and not force:
                raise InputError(f"{out / name} exists; use force=True (--force) to overwrite")
        ensure_free(out, self._bytes_estimate(figures), f"the results {out / POSTERIOR_FILE}")
        _atomic_write(out / POSTERIOR_FILE,
                      lambda p: self.data.to_netcdf(p, engine="h5netcdf"))
        if figures:
            write_figures(self, out)
        _atomic_write(out / SUMMARY_FILE,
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
        import xarray as xr  # deferred: xarray, 2.8 s, only when a result is built

        out = Path(out_dir)
        data = xr.open_datatree(out / POSTERIOR_FILE, engine="h5netcdf").load()
        summary = json.loads((out / SUMMARY_FILE).read_text())
        return cls(data, summary)

    def __repr__(self) -> str:
        """The model, the impact time, the modes, the convergence verdict, the dating
        verdict (when the summary has one) and the number of warnings."""
        s = self._summary
        p = s["parameters"]["impact_time"]
        dating = (s.get("dating") or {}).get("verdict")
        return (f"Result(model={s['model']!r}, impact_time median {p['median']:.6g} "
                f"[{p['q05']:.6g}, {p['q95']:.6g}] {p['unit']}, modes={len(s['modes'])}, "
                f"converged={s['convergence']['converged']}"
                + (f", dating={dating!r}" if dating is not None else "")
                + f", warnings={len(s.get('warnings') or [])})")


def _atomic_write(path: Path, writer: Any) -> None:
    """``writer(tmp)`` to a temporary file next to ``path``, then into place
    (:func:`granular_dating.base.cache.atomic_write_path`: fsync, umask, ``os.replace``).

    An ``OSError`` becomes one line naming ``path`` (h5py's messages are long and name the
    temporary file); the temporary file is removed on any failure.
    """
    try:
        atomic_write_path(path, writer)
    except OSError as err:
        raise clear_os_error(err, path, "writing") from None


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
    import arviz_stats  # deferred: arviz_stats, 8.1 s, only when a result is built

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
        return json_float(x)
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


class ResultConverter:
    """Turns a :class:`granular_dating.inference.fitrun.FitRun` into a :class:`Result`.

    One method per group of the DataTree (:meth:`posterior`, :meth:`sample_stats`,
    :meth:`observed_data`, :meth:`constant_data`, :meth:`posterior_predictive`,
    :meth:`mode_groups`) and one for the summary (:meth:`summary`, from
    :meth:`parameters`, :meth:`modes`, :meth:`goodness_of_fit` and :meth:`warnings`), as
    ``arviz_base``'s emcee converter does.  The random draws (number densities, the
    mixture of modes, the prior's widths, the replicated data) are taken in a fixed order
    from the run's post-processing generator, so the same run gives the same result bit
    for bit.

    Parameters
    ----------
    run : FitRun
        The sampler's output.
    priors : dict
        The priors of the fit (``name -> Prior``, in the observations' units).
    obs : Observations
        The data.
    number_density : float or None
        The fixed number density (m-3) when it is not sampled.
    scene : str
        The scene's name.
    scene_config : SceneConfig, optional
        The scene file, for what it says beyond the fit's inputs: the material, the
        ``[cloud]`` values and their validity warnings
        (:meth:`granular_dating.scenefile.SceneConfig.record`).
    """

    def __init__(self, run: FitRun, priors: dict[str, Any], obs: Observations, *,
                 number_density: float | None, scene: str = "",
                 scene_config: SceneConfig | None = None) -> None:
        self.run = run
        self.priors = priors
        self.obs = obs
        self.number_density = number_density
        self.scene = scene
        self.scene_record = scene_config.record() if scene_config is not None else {}
        self.material = getattr(scene_config, "grain_material", None)
        self.space = run.logpost.space
        self.data = run.logpost.data
        self.rng = run.post_rng if run.post_rng is not None else np.random.default_rng(run.seed)
        self.last = float(self.data.time[-1])
        self.units = units_of(obs.time_unit, obs.temperature_unit)
        # the draws, in the order their random numbers are taken
        self.per_mode = [self._quantities(ch) for ch in run.chains]
        if len(run.chains) == 1:
            self.theta, self.lp = run.chains[0], run.log_prob[0]
            self.label = np.zeros(self.lp.shape, dtype=int)
            self.q = self.per_mode[0]
        else:
            self.theta, self.lp, self.label = _mixture(run.chains, run.log_prob, run.weights,
                                                       self.rng)
            self.q = self._quantities(self.theta)
        self.prior_q = self._quantities(self.space.sample_prior(self.rng, 20000))
        self._summary: dict[str, Any] | None = None
        self._predictive: dict[str, Any] | None = None

    # -- draws -------------------------------------------------------------------------
    def _quantities(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        return quantities(self.space, theta, last_epoch=self.last,
                          time_unit=self.obs.time_unit,
                          temperature_unit=self.obs.temperature_unit,
                          number_density=self._nd_draws(theta.shape[:-1]))

    def _nd_draws(self, shape: tuple[int, ...]) -> np.ndarray | float | None:
        if "number_density" in self.priors:
            return self.priors["number_density"].sample(self.rng, shape)
        return self.number_density

    def _attrs(self, name: str) -> dict[str, str]:
        return {"unit": self.units[name], "label": LABELS[name]}

    # -- DataTree groups ---------------------------------------------------------------
    def posterior(self) -> dict[str, np.ndarray]:
        """The sampled and derived quantities, ``(chain, draw)`` each."""
        return {n: np.asarray(v, dtype=float) for n, v in self.q.items()}

    def sample_stats(self) -> dict[str, np.ndarray]:
        """``lp`` (log posterior in the sampling variables) and ``mode`` (mode index)."""
        return {"lp": self.lp, "mode": self.label}

    def observed_data(self) -> dict[str, np.ndarray]:
        """The measured ``a2`` and ``temperature`` (NaN: not measured) and the epochs."""
        d = self.data
        return {"a2": d.a2, "temperature": d.temperature, "time": d.time}

    def constant_data(self) -> dict[str, np.ndarray]:
        """The errors of the measurements and the epochs."""
        d = self.data
        return {"a2_err": d.a2_err, "temperature_err": d.temperature_err, "time": d.time}

    def posterior_predictive(self) -> Any:
        """Replicated data (model + noise) for up to :data:`MAX_PREDICTIVE` draws
        (xarray Dataset over ``chain``, ``draw`` (a subset), ``epoch``)."""
        import xarray as xr  # deferred: xarray, 2.8 s, only when a result is built

        pp = self._replicates()
        coords = {"chain": np.arange(self.theta.shape[0]), "draw": pp["draw"],
                  "epoch": np.arange(pp["a2"].shape[-1])}
        ds = xr.Dataset({"a2": (("chain", "draw", "epoch"), pp["a2"]),
                         "temperature": (("chain", "draw", "epoch"), pp["temperature"])},
                        coords=coords)
        ds["a2"].attrs.update({"unit": "", "label": "replicated a2 (model + noise)"})
        ds["temperature"].attrs.update({"unit": self.units["initial_temperature"],
                                        "label": "replicated temperature (model + noise)"})
        return ds

    def _replicates(self) -> dict[str, Any]:
        if self._predictive is None:
            self._predictive = _posterior_predictive(self.run, self.theta, self.rng)
        return self._predictive

    def mode_groups(self) -> dict[str, Any]:
        """``mode_k``: each sampled mode's own chains, for a multimodal fit (else empty)."""
        import xarray as xr  # deferred: xarray, 2.8 s, only when a result is built

        if len(self.run.chains) < 2:
            return {}
        out = {}
        for i, pm in enumerate(self.per_mode):
            ds = xr.Dataset({n: (("chain", "draw"), np.asarray(v, dtype=float))
                             for n, v in pm.items()})
            for n in ds.data_vars:
                ds[n].attrs.update(self._attrs(n) if n in LABELS
                                   else {"unit": self.units.get(n, "")})
            k = int(self.run.sampled_index[i])
            ds.attrs["mode"] = k
            out[f"mode_{k}"] = xr.DataTree(ds)
        return out

    def to_datatree(self) -> Any:
        """The arviz DataTree of every group, with ``unit``/``label`` attrs and the summary
        in the root attrs."""
        import arviz_base  # deferred: arviz_base, 2.9 s, only when a result is built
        import xarray as xr  # deferred: xarray, 2.8 s, only when a result is built

        run, units = self.run, self.units
        summary = self.summary()
        dims = {"a2": ["epoch"], "temperature": ["epoch"], "a2_err": ["epoch"],
                "temperature_err": ["epoch"], "time": ["epoch"]}
        tree = {"posterior": self.posterior(), "sample_stats": self.sample_stats(),
                "observed_data": self.observed_data(), "constant_data": self.constant_data()}
        dt = arviz_base.from_dict(tree, coords={"epoch": np.arange(self.data.time.size)},
                                  dims=dims)
        for n in self.q:
            dt["posterior"][n].attrs.update(self._attrs(n))
        for g in ("observed_data", "constant_data"):
            for v in list(dt[g].data_vars):
                dt[g][v].attrs["unit"] = units["impact_time"] if v == "time" else (
                    units["initial_temperature"] if v.startswith("temperature") else "")
        dt["sample_stats"]["lp"].attrs.update(
            {"unit": "", "label": "log posterior (sampling variables)"})
        dt["sample_stats"]["mode"].attrs.update({"unit": "", "label": "mode index"})
        dt["posterior_predictive"] = xr.DataTree(self.posterior_predictive())
        for name, node in self.mode_groups().items():
            dt[name] = node
        dt.attrs.update({
            "model": run.model,
            "scene": self.scene,
            "seed": int(run.seed),
            "time_unit": units["impact_time"],
            "temperature_unit": units["initial_temperature"],
            "model_options": options.encode(run.logpost.model_options),
            "summary_json": json.dumps(summary),
            "granular_dating_version": __version__,
        })
        return dt

    # -- the summary -------------------------------------------------------------------
    def parameters(self) -> dict[str, Any]:
        """summary.json ``parameters``: quantiles, R-hat, ESS, prior dominance, prior edge."""
        q, prior_q, units = self.q, self.prior_q, self.units
        edges = self._edges
        params: dict[str, Any] = {}
        for n in SUMMARY_PARAMETERS:
            entry: dict[str, Any] = {"unit": units[n], "label": LABELS[n]}
            if n not in q:
                entry.update({"median": None, "q05": None, "q95": None, "r_hat": None,
                              "ess_bulk": None, "prior_dominated": None, "width_ratio": None,
                              "note": _missing_note(n, self.space,
                                                    self.number_density is not None
                                                    or "number_density" in self.priors)})
                if n not in ("number_density", "tau_0", "expansion_time", "grain_radius",
                             "dissipative_constant", "size_index") and self._reported(n):
                    params[n] = entry
                continue
            x = np.asarray(q[n], dtype=float).ravel()
            finite = x[np.isfinite(x)]
            if finite.size == 0:
                med = q05 = q95 = math.nan
            else:
                q05, med, q95 = (float(v) for v in np.quantile(finite, [0.05, 0.5, 0.95]))
            rh, es = [], []
            for pm in self.per_mode:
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
            if n in self.space.names:
                entry["prior_edge"] = edges[n]["side"] if n in edges else None
            if n in _DELTA_QUANTITIES and self._constant_law:
                entry["note"] = ("a constant restitution law: the model does not depend on "
                                 "delta (these draws are its prior's)")
            if n == "number_density" and "number_density" not in self.priors:
                entry["note"] = "fixed input (no number_density_err given)"
            if n == "grain_diameter" and finite.size < x.size:
                entry["undefined_fraction"] = 1 - finite.size / x.size
                entry["note"] = _no_gas_note(finite.size == 0)
            params[n] = entry
        return params

    def _reported(self, n: str) -> bool:
        """Whether a quantity that has no draws still gets its entry (with a note): the
        scale of the restitution law (``A_alpha25`` for the viscoelastic gas,
        ``law_scale`` for a law whose scale is sampled)."""
        law = getattr(self.space, "law", None)
        if n == "A_alpha25":
            return law is None
        if n == "law_scale":
            return law is not None and law.fixed is None
        return True

    def modes(self) -> list[dict[str, Any]]:
        """summary.json ``modes``: every mode found, sampled or not."""
        run, per_mode = self.run, self.per_mode
        ji = self.space.index("impact_time")
        sampled = {k: i for i, k in enumerate(run.sampled_index)}
        out = []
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
                if dg.note:  # e.g. a mode sampled by the pilot only (docs/dating.md)
                    d["note"] = dg.note
            else:
                d.update({"probability": 0.0, "probability_err": None,
                          "note": "Laplace weight below min_mode_weight: not sampled"})
            out.append(d)
        return out

    @cached_property
    def _gof(self) -> dict[str, Any]:
        return fitcheck.goodness_of_fit(self.run.logpost, self._candidates())

    def goodness_of_fit(self) -> dict[str, Any]:
        """summary.json ``goodness_of_fit``
        (:func:`granular_dating.inference.fitcheck.goodness_of_fit`), from the best draws and the
        mode optima."""
        return self._gof

    def _candidates(self) -> np.ndarray:
        """The posterior draws of highest likelihood and the optima of the sampled modes."""
        run, space = self.run, self.space
        flats = [c.reshape(-1, c.shape[-1]) for c in run.chains]
        lps = [lp.reshape(-1) for lp in run.log_prob]
        theta = np.concatenate(flats)
        loglike = np.concatenate(lps) - space.log_prior(theta)
        loglike = np.where(np.isfinite(loglike), loglike, -np.inf)
        best = np.argsort(-loglike, kind="stable")[:fitcheck.N_CANDIDATES]
        optima = [m.theta for m in run.modes if m.sampled]
        return np.concatenate([theta[best], np.atleast_2d(optima)]) if optima else theta[best]

    @property
    def _constant_law(self) -> bool:
        """Whether the fit's restitution law is a constant one (no scale: the model does not
        depend on ``delta``)."""
        return ((self.run.model_info or {}).get("law") or {}).get("scale") == "none"

    @cached_property
    def _edges(self) -> dict[str, dict[str, float]]:
        edges = fitcheck.prior_edges(self.run.logpost, self.q)
        if self._constant_law:
            edges.pop("delta", None)  # the model does not depend on delta
        return edges

    def warnings(self) -> list[str]:
        """Every warning of the fit, in one list: convergence (the sampler's), model choice,
        the scene file's validity checks, misfit, prior edges, validity of the posterior and
        the grain size; each once."""
        run, units = self.run, self.units
        out = list(run.warnings)
        info = run.model_info or {}
        checked, model_msgs = self._posterior_model_error
        out += [w for w in info.get("warnings", []) or []  # judged again on the posterior
                if checked is None or not fitcheck.is_model_error_warning(w, info)]
        out += model_msgs
        out += list(self.scene_record.get("warnings", []))
        gof = self.goodness_of_fit()
        msg = fitcheck.misfit_warning(gof, units["impact_time"])
        if msg:
            out.append(msg)
        for name, edge in self._edges.items():
            out.append(fitcheck.prior_edge_warning(name, edge, units[name]))
        # a law of its own (not the viscoelastic or a constant one): its domain is checked
        # by the fit against the law's measurement (model_info warnings)
        law_fit = bool((info.get("law") or {}).get("domain"))
        out += fitcheck.validity_warnings(  # the physics, not the method (a table's base)
            "" if law_fit else (info.get("model") or run.model), self.q,
            material=None if law_fit else self.material,
            temperature_si=self._t0_si(), coldest_si=self._coldest_si())
        gd = self.q.get("grain_diameter")
        if gd is not None:
            bad = float(np.mean(~np.isfinite(np.asarray(gd, dtype=float))))
            if bad == 1:
                out.append(f"grain size: {_no_gas_note(True)}")
            elif bad > 0:
                out.append(f"grain size: {100 * bad:.3g} % of the draws have no grain "
                           f"diameter: {_no_gas_note(False)}")
        return list(dict.fromkeys(out))

    def _t0_si(self) -> float | None:
        t0 = self.q.get("initial_temperature")
        if t0 is None:
            return None
        f = float(u.Unit(self.obs.temperature_unit).to(u.m**2 / u.s**2))
        return float(np.median(t0)) * f

    def _coldest_si(self) -> float | None:
        d = self.data
        if not np.any(d.has_temperature):
            return None
        f = float(u.Unit(self.obs.temperature_unit).to(u.m**2 / u.s**2))
        return float(np.min(d.temperature[d.has_temperature])) * f

    @cached_property
    def _posterior_model_error(self) -> tuple[dict[str, Any] | None, list[str]]:
        info = self.run.model_info or {}
        if (info.get("law") or {}).get("domain"):  # a law of its own: the viscoelastic
            return None, []  # validity does not apply (the fit checks the law's domain)
        return fitcheck.posterior_model_error(info, self.q.get("delta", np.zeros(0)))

    def model_info(self) -> dict[str, Any]:
        """The model's choice (``run.model_info``) and, under ``"posterior_check"``, its
        physics error over the delta range the posterior holds
        (:func:`granular_dating.inference.fitcheck.posterior_model_error`)."""
        info = dict(self.run.model_info or {})
        checked, _ = self._posterior_model_error
        if checked is not None:
            info["posterior_check"] = checked
        return info

    def dating(self) -> dict[str, Any]:
        """Whether the data dated the impact
        (:func:`granular_dating.inference.dating.dating_verdict`)."""
        d = self.data
        return dating_verdict(self.theta.reshape(-1, self.theta.shape[-1]),
                              np.asarray(self.q["impact_time"]).ravel(), self.space,
                              float(d.time[0]), time_unit=self.units["impact_time"],
                              has_temperature=bool(np.any(d.has_temperature)),
                              converged=fit_converged(self.run.diagnostics, self.run.weights))

    def summary(self) -> dict[str, Any]:
        """The dict written as ``summary.json`` (design in the module docstring)."""
        if self._summary is not None:
            return self._summary
        run, space, units = self.run, self.space, self.units
        modes_out = self.modes()
        significant = sum(1 for m in modes_out if (m.get("probability") or 0) >= 0.01)
        summary = {
            "scene": self.scene,
            "model": run.model,
            "model_info": self.model_info(),
            "parameters": self.parameters(),
            "modes": modes_out,
            "multimodal": significant > 1,
            "convergence": summary_block(run.diagnostics, run.settings, run.warnings,
                                         run.weights),
            "dating": self.dating(),
            "seed": int(run.seed),
            "n_draws": int(self.lp.size),
            "n_epochs": int(self.data.time.size),
            "time_unit": units["impact_time"],
            "temperature_unit": units["initial_temperature"],
            "last_epoch": self.last,
            "sampled_parameters": list(space.names),
            "priors": {k: p.to_dict() for k, p in self.priors.items()},
            "version": __version__,
            "goodness_of_fit": self.goodness_of_fit(),
            "material": self.scene_record.get("material"),
            "law": (run.model_info or {}).get("law"),
            "cloud": self.scene_record.get("cloud"),
            "warnings": self.warnings(),
        }
        if (run.model_info or {}).get("grain") is not None:  # what was given, what inferred
            summary["grain"] = run.model_info["grain"]
        self._summary = _clean(summary)
        return self._summary

    def to_result(self) -> Result:
        """The :class:`Result`: the summary first, then the DataTree (which holds it)."""
        summary = self.summary()
        return Result(self.to_datatree(), summary)


def _no_gas_note(everywhere: bool) -> str:
    """Why draws have no grain diameter (at every draw, or at some)."""
    why = ("no gas of grains fits tau_c0, T0 and the number density (the packing fraction "
           "would be >= 0.49: tau_c0 is too short for this n and T0)")
    if everywhere:
        return f"not available at any draw: {why}"
    return f"{why} at these draws; the quantiles are over the other draws"


def build_result(run: FitRun, priors: dict[str, Any], obs: Observations, *,
                 number_density: float | None, scene: str = "",
                 scene_config: SceneConfig | None = None) -> Result:
    """Assemble the :class:`Result` of a :class:`granular_dating.inference.fitrun.FitRun`
    (:class:`ResultConverter`; ``scene_config``: the scene file, if the fit came from one)."""
    return ResultConverter(run, priors, obs, number_density=number_density, scene=scene,
                           scene_config=scene_config).to_result()


#: Quantities of ``delta`` alone (or with ``T0``), which a constant law's model ignores.
_DELTA_QUANTITIES: frozenset[str] = frozenset({"delta", "A_alpha25", "tau_0"})


def _missing_note(n: str, space: Any, has_n: bool) -> str:
    if n == "grain_diameter" and hasattr(space, "derived_quantities"):
        return ("not a parameter of a polydisperse fit: the grain sizes are the observed "
                "classes' (model_info polydisperse); the number density is derived instead")
    if n in ("initial_temperature", "A_alpha25"):
        return ("not available: no temperatures measured and no initial_temperature prior "
                "given (A_alpha25 = delta / T0^(1/10) needs T0)")
    if n == "law_scale":
        return ("not available: no temperatures measured and no initial_temperature prior "
                "given (v_c = sqrt(T0) / delta^5 needs T0)")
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


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------


def write_figures(result: Result, out_dir: str | os.PathLike[str], *, n_curves: int = 300,
                  seed: int = 0, truths: dict[str, float] | None = None) -> list[Path]:
    """Every figure of the result (:func:`granular_dating.outputs.plots.write_all`) into
    ``out_dir``."""
    return write_all(result, out_dir, truths=truths, n_curves=n_curves, seed=seed)


__all__ = ["Result", "ResultConverter", "build_result", "write_figures", "quantities", "units_of",
           "MAX_PREDICTIVE", "PRIOR_DOMINATED_RATIO", "SUMMARY_PARAMETERS"]
