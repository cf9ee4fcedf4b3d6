"""Example 5: icy ring debris dated with the measured ice law and with its viscoelastic stand-in.

Scene -> data -> fit -> plots (two fits):

1. the scene: the debris of a gentle collision among icy ring particles - frost-covered
   water-ice grains of radius 5 cm (two of them collide with the radius of curvature 2.5 cm
   at which the ``water_ice`` preset was calibrated), 1 per m^3, a velocity dispersion of
   0.12 mm/s (below the sticking speed of smooth ice spheres of that size, as the cloud
   warns: frost is what the measurement describes).  Their restitution is the law Bridges,
   Hatzes & Lin (Nature 309, 333 (1984)) measured on frost-covered ice,
   ``eps = (v / 0.0077 cm/s)^(-0.234)``: ``sqrt(T0) = 1.56 v_c``, so the gas's effective
   dissipation parameter is ``delta_eff = 1.56^(1/5) = 1.09`` (docs/theory.md, "Restitution
   laws").  The viscoelastic stand-in is the ``water_ice`` preset's law, whose ``A`` was
   calibrated on the same measurement (0.05-2 cm/s; docs/materials.md);
2. the data: the cloud made with the measured law (``closure3``), observed every 2 d for
   30 d from 2 d after the impact, ``a2`` and ``T`` from the velocities of 1e6 grains per epoch
   (the demo's noise model);
3. the fits: once with the measured law, once with the stand-in, each with its scale as
   the material gives it (so ``T0`` follows from ``delta``); the stand-in's bias in the
   impact time and in ``T0``, and its misfit;
4. the plots: the two laws against speed (laws.png) and the data with both fits
   (fits.png).

Run: ``python examples/05_ice_ring_laws.py`` (writes to examples/out/05_ice_ring_laws/) or
``--quick``.
"""

from __future__ import annotations

import astropy.units as u
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _common import sampler, setup  # noqa: E402

import granular_dating as gd  # noqa: E402
from granular_dating.cloud.materials import get as get_material  # noqa: E402
from granular_dating.fitting import fit  # noqa: E402
from granular_dating.observations import Observations, sonine_covariance  # noqa: E402
from granular_dating.physics import laws  # noqa: E402

quick, out, num = setup("05_ice_ring_laws", __doc__)

# 1. the scene --------------------------------------------------------------------------
RADIUS, DENSITY, SIGMA = 5.0 * u.cm, 1.0 / u.m**3, 0.12 * u.mm / u.s
measured = laws.bridges1984_frost()
material = get_material("water_ice")
stand_in = laws.Viscoelastic.from_material(material, RADIUS)
cloud = gd.Cloud(material, RADIUS, DENSITY, SIGMA)
T0 = float(cloud.initial_temperature.to_value(u.mm**2 / u.s**2))   # mm2/s2
tc = float(cloud.tau_c0.to_value(u.d))
d_eff = measured.delta(cloud.initial_temperature)
eps_t = float(measured.eps(measured.theta0(cloud.initial_temperature) * measured.scale))
print(f"tau_c(0) = {num('tau_c0', tc)} d, T0 = {num('T0', T0)} mm2/s2, delta_eff = "
      f"{num('delta_eff', d_eff)} (eps at theta0 = {num('eps_theta0', eps_t, '{:.2f}')}); "
      f"the stand-in's delta = {num('delta_stand_in', stand_in.delta(cloud.initial_temperature))}")

# 2. the data ---------------------------------------------------------------------------
IMPACT = -2.0
times = np.arange(0.0, 30.1, 2.0)
ev = gd.evolve((times - IMPACT) / tc, d_eff, model="closure3",
               restitution=measured.restitution())
temp = ev.u * T0
cov = sonine_covariance(ev.a2, temp, 1e6, "3d")
noise = np.random.default_rng(5).standard_normal((2, times.size))
a2_err, t_err = np.sqrt(cov[:, 0, 0]), np.sqrt(cov[:, 1, 1])
obs = Observations(time=times, a2=ev.a2 + a2_err * noise[0], a2_err=a2_err,
                   temperature=temp + t_err * noise[1], temperature_err=t_err,
                   time_unit=u.d, temperature_unit=u.Unit("mm2 / s2"),
                   source="icy ring debris, frost-ice law (closure3)")
print(f"{times.size} epochs; T falls to {num('T_end', temp[-1] / T0, '{:.2f}')} T0, a2 reaches "
      f"{num('a2_max', np.max(np.abs(ev.a2)), '{:.3f}')}")

# 3. the fits ---------------------------------------------------------------------------
fits, spread = {}, {}
for key, law in (("law", measured), ("visco", stand_in)):
    res = fit(obs, law=law, seed=7, sampler=sampler(quick, progress=False))
    s = res.summary()
    fits[key] = res
    p, t = s["parameters"]["impact_time"], s["parameters"]["initial_temperature"]
    sd = float(np.std(res.draws("impact_time")))
    print(f"{key}: model {s['model_info']['label']}; impact time "
          f"{num(f'{key}_impact', p['median'], '{:.2f}')} d "
          f"[{num(f'{key}_impact_q05', p['q05'], '{:.2f}')}, "
          f"{num(f'{key}_impact_q95', p['q95'], '{:.2f}')}] (truth {IMPACT:g}); T0 "
          f"{num(f'{key}_T0', t['median'])} mm2/s2 [{num(f'{key}_T0_q05', t['q05'])}, "
          f"{num(f'{key}_T0_q95', t['q95'])}] (truth {T0:.3g}); misfit p = "
          f"{num(f'{key}_p', s['goodness_of_fit']['p_value'], '{:.2g}')}; converged "
          f"{num(f'{key}_converged', 'yes' if s['convergence']['converged'] else 'no', '{}')}")
    spread[key] = sd
    for w in s["warnings"]:
        print(f"  warning: {w}")
law_s, visco_s = (fits[k].summary()["parameters"] for k in ("law", "visco"))
bias = visco_s["impact_time"]["median"] - IMPACT
print(f"the stand-in dates the impact {num('bias_days', bias, '{:+.2f}')} d off, "
      f"{num('bias_sd', bias / spread['visco'], '{:+.1f}')} of its own posterior standard "
      f"deviations, an age {num('age_ratio', visco_s['age']['median'] / (times[-1] - IMPACT))} "
      f"times the true one; T0 {num('T0_ratio', visco_s['initial_temperature']['median'] / T0)} "
      f"times the true one (the measured law: impact "
      f"{num('law_bias_days', law_s['impact_time']['median'] - IMPACT, '{:+.2f}')} d, T0 ratio "
      f"{num('law_T0_ratio', law_s['initial_temperature']['median'] / T0)})")

# 4. the plots --------------------------------------------------------------------------
v = np.geomspace(1e-3, 5.0, 300) * u.cm / u.s
fig, ax = plt.subplots(figsize=(6, 4))
ax.semilogx(v.value, measured.eps(v), label="measured: Bridges et al. (1984)")
ax.semilogx(v.value, stand_in.eps(v), "--", label="viscoelastic stand-in (water_ice)")
lo, hi = (q.to_value(u.cm / u.s) for q in measured.speed_range)
ax.axvspan(lo, hi, color="0.9", label="calibrated speeds")
ax.axvline(np.sqrt(2) * SIGMA.to_value(u.cm / u.s), color="k", lw=0.8, ls=":",
           label="sqrt(2 T0) of the cloud")
ax.set_xlabel("normal impact speed (cm/s)")
ax.set_ylabel("restitution coefficient")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(out / "laws.png", dpi=100)
num.figure(out / "laws.png", "laws")

fig, axes = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
axes[0].errorbar(times, obs.a2, obs.a2_err, fmt="k.", label="data")
axes[1].errorbar(times, obs.temperature, obs.temperature_err, fmt="k.")
for key, style, label, restitution in (("law", "-", "measured law", measured.restitution()),
                                       ("visco", "--", "viscoelastic stand-in", "exact")):
    best = fits[key].summary()["goodness_of_fit"]["best_fit"]  # least chi2
    tt = np.linspace(best["impact_time"], times[-1], 300)
    curve = gd.evolve((tt - best["impact_time"]) / best["tau_c0"], best["delta"],
                      model="closure3", restitution=restitution)
    axes[0].plot(tt, curve.a2, style, label=f"{label} (best fit)")
    axes[1].plot(tt, curve.u * best["initial_temperature"], style)
axes[0].set_ylabel("a2")
axes[1].set_ylabel("T (mm2/s2)")
axes[1].set_xlabel("time (d)")
axes[0].legend(fontsize=8)
fig.tight_layout()
fig.savefig(out / "fits.png", dpi=100)
num.figure(out / "fits.png", "fits")
num.save()
print(f"wrote {out}")
