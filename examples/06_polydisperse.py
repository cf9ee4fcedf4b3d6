"""Example 6: a polydisperse cloud - the temperature ratios of the size classes as a clock.

Scene -> data -> fit -> plots:

1. the scene: a cloud of three size classes of one material, R = 1, 2, 4 m with numbers
   ~ R^-2.5 (the log bins of a power law dN/dR ~ R^-3.5, docs/mixtures.md), delta_00 = 0.15,
   all classes at one temperature T_k at the impact (the small grains at T0/m_0 =
   1e-4 m2/s2 per unit mass), tau_c(0) = 0.05 d, impact 0.4 d before the first epoch;
2. the data: the direct simulation of the mixture (``granular_dating.simulation.simulate_mixture``,
   2 000 000 grains, exact contact law) observed at 12 epochs over 3 d: each class's velocity
   dispersion squared T_k/m_k to 1 % and its a2_k to 0.005 (plus the simulation's own
   sampling error);
3. the fits, side by side:
   * "T_k and a2_k": the polydisperse fit of all classes (impact time, delta, tau_c0, T0 and
     the size index q);
   * "a2_k alone": the same without the temperatures;
   * "class 0, monodisperse": the package's fit of identical grains to the smallest class
     alone (its T and a2), which ignores the big grains that heat it;
4. the plots: the temperature ratios T_k/T_0 of the data with the fit's model, and the
   impact-time posteriors of the three fits (ratios.png, impact.png).

Run: ``python examples/06_polydisperse.py`` (a few minutes; the first run also builds the
mixture table of the fit, a few seconds, cached; writes into examples/out/06_polydisperse/)
or ``--quick``.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _common import sampler, setup  # noqa: E402

import granular_dating as gd  # noqa: E402
from granular_dating.cloud.sizes import power_law_fractions  # noqa: E402
from granular_dating.inference.priors import LogUniform, Uniform  # noqa: E402
from granular_dating.kinetics import evolve_mixture  # noqa: E402
from granular_dating.observations.classes import ClassObservations  # noqa: E402
from granular_dating.simulation import simulate_mixture  # noqa: E402

quick, out, numbers = setup("06_polydisperse", __doc__)
rng = np.random.default_rng(6)

# 1. the scene --------------------------------------------------------------------------
R = np.array([1.0, 2.0, 4.0])  # m
Q, DELTA, TAU_C0, T0, IMPACT = 3.5, 0.15, 0.05, 1e-4, -0.4  # -, -, d, m2/s2, d
x = power_law_fractions(R, Q)
times = np.linspace(0.0, 3.0, 12)  # d

# 2. the data ---------------------------------------------------------------------------
sim = simulate_mixture(2_000_000, (times - IMPACT) / TAU_C0, radii=R, fractions=x,
                       delta=DELTA, seed=6, progress=False)
per_mass = T0 / R[:, None] ** 3  # T_k/m_k at the impact
T = sim.u * per_mass
t_err = np.hypot(0.01 * T, sim.u_err * per_mass)
a2_err = np.hypot(0.005, sim.a2_err)
T_obs = T * (1 + 0.01 * rng.standard_normal(T.shape))
a2_obs = sim.a2 + 0.005 * rng.standard_normal(T.shape)
nan = np.full(T.shape, np.nan)
both = ClassObservations(times, R, a2_obs, a2_err, T_obs, t_err, "d", "m2 / s2", "m",
                         source="mixture DSMC")
a2_only = ClassObservations(times, R, a2_obs, a2_err, nan, nan, "d", "m2 / s2", "m",
                            source="mixture DSMC, a2 only")
class0 = both.of_class(0)

# 3. the fits ---------------------------------------------------------------------------
priors = {"impact_time": Uniform(-3.0, 0.0, unit="d", name="impact_time"),
          "delta": LogUniform(0.03, 0.3, unit="", name="delta"),
          "tau_c0": LogUniform(0.005, 0.5, unit="d", name="tau_c0"),
          "initial_temperature": LogUniform(1e-5, 1e-3, unit="m2 / s2",
                                            name="initial_temperature"),
          "size_index": Uniform(2.5, 4.5, unit="", name="size_index")}
mono_priors = {k: v for k, v in priors.items() if k != "size_index"}
no_t = {k: v for k, v in priors.items() if k != "initial_temperature"}
runs = {"T_k and a2_k": (both, priors), "a2_k alone": (a2_only, no_t),
        "class 0, monodisperse": (class0, mono_priors)}
fits = {label: gd.fit(obs, pri, seed=7, sampler=sampler(quick), scene=f"Example 6: {label}")
        for label, (obs, pri) in runs.items()}

print(f"truth: impact time {IMPACT} d, delta_00 = {DELTA}, tau_c0 = {TAU_C0} d, q = {Q}\n")
print(f"{'fit':24s} impact time [d]: median [5 %, 95 %]   width   delta_00 median   truth in 90 %")
for key, (label, res) in zip(("both", "a2", "mono"), fits.items(), strict=True):
    p = res.summary()["parameters"]
    ti, de = p["impact_time"], p["delta"]
    covered = bool(ti["q05"] <= IMPACT <= ti["q95"])
    print(f"{label:24s} {numbers(f'{key}_median', ti['median'], '{:.3f}'):>8s} "
          f"[{numbers(f'{key}_q05', ti['q05'], '{:.3f}')}, "
          f"{numbers(f'{key}_q95', ti['q95'], '{:.3f}')}]"
          f"   {numbers(f'{key}_width', ti['q95'] - ti['q05'], '{:.3f}'):>6s}"
          f"   {numbers(f'{key}_delta', de['median'], '{:.3f}'):>8s}"
          f"   {numbers(f'{key}_covered', 'yes' if covered else 'no', '{}')}")
qs = fits["T_k and a2_k"].summary()["parameters"]["size_index"]
print(f"\nsize index q of the polydisperse fit: {numbers('q_median', qs['median'], '{:.2f}')} "
      f"[{numbers('q_q05', qs['q05'], '{:.2f}')}, {numbers('q_q95', qs['q95'], '{:.2f}')}] "
      f"(truth {Q})")
ratio = sim.u[2] / sim.u[0]
print(f"temperature ratio T_2/T_0 of the data: {numbers('ratio_first', ratio[0], '{:.3f}')} "
      f"at the first epoch, up to {numbers('ratio_max', ratio.max(), '{:.3f}')}; a2 of the "
      f"small grains {numbers('a2_small', float(np.median(sim.a2[0])), '{:.4f}')} (median)")
converged = [bool(r.summary()["convergence"]["converged"]) for r in fits.values()]
print(f"converged: {converged}; fits that did not converge: "
      f"{numbers('n_unconverged', len(converged) - sum(converged), '{:.0f}')}")

# 4. the plots --------------------------------------------------------------------------
res = fits["T_k and a2_k"]
med = {k: float(np.median(res.draws(k))) for k in ("impact_time", "tau_c0", "delta",
                                                    "size_index")}
grid = np.linspace(0.0, 3.0, 200)
ev = evolve_mixture((grid - med["impact_time"]) / med["tau_c0"], med["delta"], R,
                    power_law_fractions(R, med["size_index"]))  # the posterior median model
fig, ax = plt.subplots(figsize=(6, 3.6))
for k in (1, 2):
    ax.plot(grid, ev.u[k] / ev.u[0], color=f"C{k}", label=f"fit, R = {R[k]:g} m")
    m_ratio = (R[k] / R[0]) ** 3  # T_k/T_0 = (T_k/m_k)/(T_0/m_0) * m_k/m_0
    r_obs = T_obs[k] / T_obs[0] * m_ratio
    r_err = r_obs * np.hypot(t_err[k] / T_obs[k], t_err[0] / T_obs[0])
    ax.errorbar(times, r_obs, r_err, fmt="o", ms=3, color=f"C{k}")
ax.axhline(1.0, color="0.6", lw=0.8)
ax.set_xlabel("time [d] (impact at -0.4 d)")
ax.set_ylabel("T_k / T_0 (R = 1 m)")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(out / "ratios.png", dpi=120)
numbers.figure(out / "ratios.png", "ratios")

fig, axes = plt.subplots(1, 3, figsize=(10, 3), sharex=True)
for ax, (label, res) in zip(axes, fits.items(), strict=True):
    ax.hist(res.draws("impact_time"), bins=np.linspace(-3, 0, 121), density=True, alpha=0.8)
    ax.axvline(IMPACT, color="C3", ls="--", label="truth")
    ax.set_title(label, fontsize=9)
    ax.set_xlabel("impact time [d]")
    ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(out / "impact.png", dpi=120)
numbers.figure(out / "impact.png", "impact")
numbers.save()
print(f"figures in {out}")
