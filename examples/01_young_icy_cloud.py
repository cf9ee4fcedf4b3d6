"""Example 1: date a young icy debris cloud from raw grain velocities (small delta, one age).

Scene -> data -> fit -> plots:

1. the scene: debris of an impact among icy ring particles (packaged scene ``icy_impact``,
   docs/scenes.md): water-ice boulders of radius 0.5 m, 1e-4 per m^3, 1-D velocity
   dispersion 5 mm/s, so delta = 0.055 (small: one age), tau_c(0) = 3.3 d;
2. the data: the impact happens 4 days before the cloud is found; every 3 days for 45 days
   an observer measures the 3-D velocities of N grains (drawn from phi(1 + a2 S2) with the
   a2(t) and T(t) of the most accurate installed forward model) and estimates T and a2 with
   their covariance from the samples (granular_dating.observations.from_samples);
3. the fit: impact time, delta, tau_c(0), T0, then A alpha^(2/5) and, with the measured
   number density, the grain diameter;
4. the plots: a2(t) traced back to the impact, T(t), the impact-time posterior, the corner
   plot with the injected values.

Run: ``python examples/01_young_icy_cloud.py`` (a few minutes; writes into
examples/out/01_young_icy_cloud/) or ``--quick`` (seconds, not converged).
"""

from __future__ import annotations

import astropy.units as u
import numpy as np
from _common import sampler, setup

import granular_dating as gd
from granular_dating.apps import demo
from granular_dating.cloud.scene import preset_cloud
from granular_dating.inference.priors import LogUniform, Uniform
from granular_dating.observations import from_samples, sample_velocities
from granular_dating.outputs import plots

quick, out, numbers = setup("01_young_icy_cloud", __doc__)
rng = np.random.default_rng(11)

# 1. the scene --------------------------------------------------------------------------
cloud = preset_cloud("icy_impact")
model, options = demo.demo_model()  # the fast table of the most accurate installed model
print(f"cloud: delta = {cloud.delta:.4f}, tau_c(0) = {cloud.tau_c0.to(u.d):.3f}, "
      f"tau_0 = {cloud.tau_0.to(u.d):.1f}, T0 = {cloud.initial_temperature:.3g}")

# 2. the data: raw velocities of N grains per epoch ----------------------------------------
impact = -4.0 * u.d                     # on the observer's clock (zero = discovery)
epochs = np.arange(0.0, 46.0, 3.0) * u.d
n_grains = 20_000 if quick else 400_000
a2_true, T_true = cloud.predict(epochs - impact, model=model, **options)
samples = [sample_velocities(n_grains, float(a), T=float(T.to_value(u.mm**2 / u.s**2)),
                             kind="3d", rng=rng)
           for a, T in zip(a2_true, T_true, strict=True)]   # velocities in mm/s
obs = from_samples(epochs, samples, kind="3d", time_unit="d", velocity_unit="mm / s",
                   source=f"{n_grains} grains per epoch")
print(obs)

# 3. the fit ----------------------------------------------------------------------------
priors = {
    "impact_time": Uniform(-300.0, 0.0, unit="d", name="impact_time"),
    "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
    "tau_c0": LogUniform(0.05, 100.0, unit="d", name="tau_c0"),
    "initial_temperature": LogUniform(1.0, 1e4, unit="mm2 / s2",
                                                name="initial_temperature"),
}
result = gd.fit(obs, priors, model=model, model_options=options, seed=1,
                sampler=sampler(quick), number_density=cloud.number_density,
                number_density_err=0.1 * cloud.number_density,  # measured to 10 %
                scene="Example 1: young icy debris cloud")
result.save(out, force=True, figures=False)

truth = {"impact_time": impact.to_value(u.d), "delta": cloud.delta,
         "tau_c0": cloud.tau_c0.to_value(u.d),
         "initial_temperature": cloud.initial_temperature.to_value(u.mm**2 / u.s**2),
         "A_alpha25": cloud.A_alpha25.to_value(u.s**0.2 / u.m**0.2),
         "grain_diameter": cloud.grain_diameter.to_value(u.m)}
s = result.summary()
print(f"\n{'':20s} {'median':>10s} {'5 %':>10s} {'95 %':>10s} {'truth':>10s}")
outside = []
for name, value in truth.items():
    p = s["parameters"][name]
    inside = p["q05"] <= value <= p["q95"]
    outside += [] if inside else [name]
    fmt = {"impact_time": "{:.3g}", "initial_temperature": "{:.1f}"}.get(name, "{:.4g}")
    med, lo, hi = (numbers(f"{name}_{q}", p[q], fmt) for q in ("median", "q05", "q95"))
    print(f"{name:20s} {med:>10s} {lo:>10s} {hi:>10s} {numbers(f'{name}_truth', value, fmt):>10s}"
          f" {p['unit']}  "
          f"{'ok' if inside else 'OUTSIDE'}")
print("outside their 90 % intervals: "
      + numbers("outside", ", ".join(f"`{n}`" for n in outside) or "none", "{}"))
draws = {k: result.draws(k) for k in ("impact_time", "delta", "tau_c0")}
corr = np.corrcoef([draws["impact_time"], draws["delta"], draws["tau_c0"]])
print("correlation of delta with tau_c(0) and with the impact time: "
      f"{numbers('corr_delta_tau', corr[1, 2], '{:.2f}')}, "
      f"{numbers('corr_delta_impact', corr[1, 0], '{:.2f}')}")
modes = sorted((m for m in s["modes"] if m.get("probability")), key=lambda m: -m["probability"])
minor = [f"probability {m['probability']:.1g} at {m['impact_time_median']:.0f} d"
         for m in modes[1:]]
print(f"modes: {numbers('n_modes', len(modes), '{:.0f}')} "
      f"(others than the main one: {numbers('minor_modes', '; '.join(minor) or 'none', '{}')}),"
      f" converged: {numbers('converged', bool(s['convergence']['converged']), '{}')}")

# 4. the plots --------------------------------------------------------------------------
written = plots.write_all(result, out, truths=truth)
for name in ("a2_fit", "temperature_fit", "corner"):
    numbers.figure(out / f"{name}.png", name)
numbers.save()
print(f"figures: {', '.join(p.name for p in written)} in {out}")
