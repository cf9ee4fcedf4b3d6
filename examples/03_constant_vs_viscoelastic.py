"""Example 3: constant versus viscoelastic restitution - why a constant-eps gas has no age.

Scene -> data -> fit -> plots:

1. the scenes: two dust clumps in a debris disk (packaged scene ``debris_disk``,
   docs/scenes.md: glass grains of radius 0.5 mm, 1 per m^3, dispersion 0.3 m/s, so
   delta = 0.061 and tau_c(0) = 5.4 d).  Material V is that viscoelastic glass; material C
   is a hypothetical grain with a speed-independent restitution eps = 0.8 (Haff's gas);
2. the data: both clouds are observed every 4 d for 100 d from 5 d after the impact
   (a2 to 1e-3, T to 1 %);
3. the fits: each cloud with the viscoelastic model and with the constant-eps model
   ("haff", eps from the measured mean a2 through van Noije & Ernst's formula).  For the
   constant-eps gas the scaled velocity distribution never changes: a2 is constant and
   T(t) = T0 tau^2 / (t - t_i + tau)^2 only fixes t_i - tau and T0 tau^2, so shifting the
   impact is the same as changing T0 - the impact time is prior-dominated.  The widely
   applicable information criterion (WAIC, Watanabe 2010, JMLR 11, 3571; lower is better)
   from the pointwise likelihood of the posterior draws tells the two materials apart;
4. the plots: impact-time posteriors of the four fits (impact.png).

Run: ``python examples/03_constant_vs_viscoelastic.py`` (several minutes; writes into
examples/out/03_constant_vs_viscoelastic/) or ``--quick``.
"""

from __future__ import annotations

import astropy.units as u
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _common import sampler, setup  # noqa: E402

import granular_dating as gd  # noqa: E402
from granular_dating.apps import demo
from granular_dating.cloud.scene import preset_cloud  # noqa: E402
from granular_dating.inference.likelihood import forward_batch  # noqa: E402
from granular_dating.inference.priors import LogUniform, Uniform  # noqa: E402
from granular_dating.kinetics.haff import a2_van_noije_ernst, inverse_haff_time  # noqa: E402
from granular_dating.observations import Observations  # noqa: E402
from granular_dating.outputs import plots

quick, out, numbers = setup("03_constant_vs_viscoelastic", __doc__)
rng = np.random.default_rng(3)

# 1. the scenes -------------------------------------------------------------------------
cloud = preset_cloud("debris_disk")
visco, visco_opt = demo.demo_model()
EPS = 0.8
tc, T0 = cloud.tau_c0.to_value(u.d), cloud.initial_temperature.to_value(u.m**2 / u.s**2)
impact = -5.0
times = np.arange(0.0, 101.0, 4.0)


# 2. the data ---------------------------------------------------------------------------
def observe(model: str, options: dict) -> Observations:
    ev = gd.evolve((times - impact) / tc, cloud.delta, model=model, **options)
    return Observations(
        time=times, a2=ev.a2 + 1e-3 * rng.standard_normal(times.size),
        a2_err=np.full(times.size, 1e-3),
        temperature=T0 * ev.u * (1 + 0.01 * rng.standard_normal(times.size)),
        temperature_err=0.01 * T0 * ev.u, time_unit="d", temperature_unit="m2 / s2")


data = {"V (viscoelastic)": observe(visco, visco_opt),
        "C (constant eps)": observe("haff", {"epsilon": EPS})}
priors = {"impact_time": Uniform(-1000.0, 0.0, unit="d", name="impact_time"),
          "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
          "tau_c0": LogUniform(0.1, 1000.0, unit="d", name="tau_c0"),
          "initial_temperature": LogUniform(1e-3, 1e3, unit="m2 / s2",
                                            name="initial_temperature")}


def eps_from_a2(a2: float) -> float:
    """The eps whose van Noije-Ernst a2 is closest to ``a2``, on the branch eps < 0.866.

    a2(eps) has its minimum, -0.0155, at eps = 0.866: each a2 above it belongs to two eps,
    and with tau_c(0) free both give the same fit (the cooling rate per collision is
    absorbed in tau_c(0)); the more dissipative branch is taken.
    """
    grid = np.linspace(0.72, 0.866, 3000)
    return float(grid[np.argmin([(a2_van_noije_ernst(e) - a2) ** 2 for e in grid])])


def waic(res, obs: Observations, model: str, options: dict, n: int = 1000) -> float:
    """-2 (lppd - p_waic) from the pointwise Gaussian log likelihood of n posterior draws."""
    pick = rng.choice(res.draws("impact_time").size, size=n, replace=False)
    ti, dl, tcd, t0 = (res.draws(k)[pick] for k in
                       ("impact_time", "delta", "tau_c0", "initial_temperature"))
    uu, a2 = forward_batch((obs.time[None, :] - ti[:, None]) / tcd[:, None], dl, model, options)
    ll = np.concatenate([
        -0.5 * ((a2 - obs.a2) / obs.a2_err) ** 2 - np.log(obs.a2_err * np.sqrt(2 * np.pi)),
        -0.5 * ((uu * t0[:, None] - obs.temperature) / obs.temperature_err) ** 2
        - np.log(obs.temperature_err * np.sqrt(2 * np.pi))], axis=1)
    lppd = np.sum(np.log(np.mean(np.exp(ll - ll.max(0)), axis=0)) + ll.max(0))
    return float(-2 * (lppd - np.sum(np.var(ll, axis=0, ddof=1))))


# 3. the fits ---------------------------------------------------------------------------
fits, table = {}, []
for material, obs in data.items():
    eps = eps_from_a2(float(np.mean(obs.a2)))
    for label, model, opt in (("viscoelastic", visco, visco_opt),
                              (f"constant eps = {eps:.3f}", "haff", {"epsilon": eps})):
        res = gd.fit(obs, priors, model=model, model_options=opt, seed=4,
                     sampler=sampler(quick, max_steps=8000) if not quick else sampler(quick),
                     scene=f"Example 3: {material}, {label} model")
        fits[(material, label)] = res
        p = res.summary()["parameters"]["impact_time"]
        table.append((material, label, waic(res, obs, model, opt), p))
print(f"true impact time {impact} d (first epoch 0 d)\n")
print(f"{'cloud':18s} {'model':24s} {'WAIC':>10s}  impact time [d]: median [5 %, 95 %]")
for material, label, w, p in table:
    key = material[0] + ("_visco" if label == "viscoelastic" else "_haff")
    flag = "  prior-dominated" if p["prior_dominated"] else ""
    if label != "viscoelastic":
        label = f"constant eps = {numbers(f'{key}_eps', float(label.split('=')[1]), '{:.3f}')}"
    print(f"{material:18s} {label:24s} {numbers(f'{key}_waic', w, '{:.1f}'):>10s}  "
          f"{numbers(f'{key}_median', p['median'], '{:.3g}'):>8s} "
          f"[{numbers(f'{key}_q05', p['q05'], '{:.3g}'):>8s}, "
          f"{numbers(f'{key}_q95', p['q95'], '{:.3g}'):>7s}]{flag}")
res_c = fits[("C (constant eps)", table[3][1])]
eps_c = float(table[3][1].split("=")[1])
origin = res_c.draws("impact_time") - res_c.draws("tau_c0") / inverse_haff_time(eps_c)
q = [numbers(f"C_origin_{k}", v, "{:.1f}") for k, v in
     zip(("q05", "median", "q95"), np.quantile(origin, [0.05, 0.5, 0.95]), strict=True)]
print(f"cloud C, constant-eps fit: the data fix the Haff origin t_i - tau_H = {q[1]} d "
      f"[{q[0]}, {q[2]}]; the impact can be anywhere from there to the first epoch, "
      "where the prior on T0 places it")
for material in data:
    w = {lab: ww for mat, lab, ww, _ in table if mat == material}
    best = min(w, key=w.get)
    kind = "viscoelastic" if best == "viscoelastic" else "constant-eps"
    print(f"cloud {material}: the {numbers(f'{material[0]}_preferred', kind, '{}')} "
          f"model ({best}) is preferred by dWAIC = "
          f"{numbers(f'{material[0]}_dwaic', sorted(w.values())[1] - w[best], '{:.0f}')}")
converged = [bool(r.summary()["convergence"]["converged"]) for r in fits.values()]
print(f"converged: {converged}; fits that did not converge: "
      f"{numbers('n_unconverged', len(converged) - sum(converged), '{:.0f}')}")

# 4. the plots --------------------------------------------------------------------------
fig, axes = plt.subplots(2, 2, figsize=(9, 5.5), sharex=True)
for ax, ((material, label), res) in zip(axes.ravel(), fits.items(), strict=True):
    ax.hist(res.draws("impact_time"), bins=np.linspace(-200, 0, 101), density=True,
            color="C0" if label == "viscoelastic" else "C1", alpha=0.75)
    ax.axvline(impact, color="C3", ls="--", label="truth")
    ax.set_title(f"cloud {material}\n{label} model", fontsize=9)
    ax.set_ylabel("density [1/d]", fontsize=8)
    ax.legend(fontsize=7)
for ax in axes[-1]:
    ax.set_xlabel("impact time [d] (prior: uniform on [-1000, 0] d)")
fig.tight_layout()
fig.savefig(out / "impact.png", dpi=120)
plots.write_all(fits[("C (constant eps)", table[3][1])], out / "C_haff")
numbers.figure(out / "impact.png", "impact")
numbers.save()
print(f"figures in {out}")
