"""Example 2: a silicate collision cloud seen briefly while a2 < 0 - two ages, and the tie-breakers.

Scene -> data -> fit -> plots:

1. the scene: boulders released by a collision of small asteroids (packaged scene
   ``asteroid_collision``, docs/scenes.md): basalt, radius 1 m, 1e-6 per m^3, dispersion
   0.3 m/s, so delta = 0.068 and tau_c(0) = 1.36 d.  The material and the measured size,
   density and dispersion give delta and tau_c(0) to 2 % (their priors here);
2. the data: the impact is 5.7 d (4.2 tau_c(0)) before the first epoch.  a2 falls to a
   minimum (-0.017 near 12 tau_c(0)) and relaxes back slowly, so its value at the first
   epoch (-0.0153) is reached twice: 4 tau_c(0) after the impact and again about
   140 tau_c(0) after it (docs/theory.md, "The age of a gas").  At each epoch the 3-D
   velocities of N grains give a2 and T with the errors of the moment estimators for N
   grains (observations.sonine_covariance: 1e-3 in a2 and 0.12 % in T for N = 4.5e5).
   Four campaigns:
   A. a2 alone, 6 epochs in 0.7 d: the slope is not measured -> two ages;
   B. the same epochs with the temperature: the cooling rate breaks the tie;
   C. a2 alone over a longer window, 17 epochs in 8 d: the fall of a2 breaks the tie;
   D. campaign B dated with the paper's own model ("sonine2", table): how far it misdates;
3. the fits, 4. the plots: the age posterior of every campaign on one log axis (ages.png)
   and the a2 figure of campaign A (A/a2_fit.png).

Run: ``python examples/02_silicate_two_ages.py`` (several minutes; writes into
examples/out/02_silicate_two_ages/) or ``--quick``.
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
from granular_dating.inference.priors import LogUniform, Normal, Uniform  # noqa: E402
from granular_dating.observations import Observations, sonine_covariance  # noqa: E402
from granular_dating.outputs import plots

quick, out, numbers = setup("02_silicate_two_ages", __doc__)
rng = np.random.default_rng(2)

# 1. the scene --------------------------------------------------------------------------
cloud = preset_cloud("asteroid_collision")
model, options = demo.demo_model()          # the truth: the most accurate installed model
delta, tc = cloud.delta, cloud.tau_c0.to_value(u.d)
T0 = cloud.initial_temperature.to_value(u.m**2 / u.s**2)
impact = -4.2 * tc                          # days on the observer's clock
priors = {"impact_time": Uniform(-1000.0, 0.0, unit="d", name="impact_time"),
          "delta": Normal(delta, 0.02 * delta, unit="", name="delta"),
          "tau_c0": Normal(tc, 0.02 * tc, unit="d", name="tau_c0")}
with_t = dict(priors, initial_temperature=LogUniform(1e-3, 10.0, unit="m2 / s2",
                                                      name="initial_temperature"))


# 2. the data ---------------------------------------------------------------------------
N_GRAINS = 450_000                          # grain velocities measured per epoch


def campaign(times: np.ndarray, temperature: bool) -> Observations:
    """a2 (and T) with the errors that N_GRAINS measured 3-D velocities give to both."""
    a2, T = cloud.predict((times - impact) * u.d, model=model, **options)
    a2, T = a2.value, T.to_value(u.m**2 / u.s**2)
    err = np.sqrt(np.diagonal(sonine_covariance(a2, T, N_GRAINS, "3d"), axis1=1, axis2=2))
    noise = rng.standard_normal((2, times.size))
    nan = np.full(times.size, np.nan)
    return Observations(
        time=times, a2=a2 + err[:, 0] * noise[0], a2_err=err[:, 0],
        temperature=T + err[:, 1] * noise[1] if temperature else nan,
        temperature_err=err[:, 1] if temperature else nan,
        time_unit="d", temperature_unit="m2 / s2")


short, long_ = np.linspace(0.0, 0.7, 6), np.linspace(0.0, 8.0, 17)
obs_a, obs_b, obs_c = campaign(short, False), campaign(short, True), campaign(long_, False)
print(f"errors: a2 {numbers('a2_err', np.median(obs_b.a2_err), '{:.2g}')}, T "
      f"{numbers('T_err_percent', 100 * np.median(obs_b.temperature_err / obs_b.temperature),
                 '{:.2f}')} % ({N_GRAINS:.2g} grains per epoch)")

# 3. the fits ---------------------------------------------------------------------------
fits = {}
for key, obs, pri, (m, opt) in (
        ("A: a2, 0.7 d", obs_a, priors, (model, options)),
        ("B: a2 + T, 0.7 d", obs_b, with_t, (model, options)),
        ("C: a2, 8 d", obs_c, priors, (model, options)),
        ("D: as B, paper's model", obs_b, with_t, ("table", {"base": "sonine2"}))):
    fits[key] = gd.fit(obs, pri, model=m, model_options=opt, seed=3, sampler=sampler(quick),
                       scene=f"Example 2, campaign {key}")
print(f"true impact time {numbers('impact_truth', impact, '{:.2f}')} d, "
      f"{-impact / tc:.1f} tau_c(0) before the first epoch")
early = {}  # posterior probability of the early branch: impact less than 30 d before 0
for key, res in fits.items():
    s, c = res.summary(), key[0]
    early[key] = float(np.mean(res.draws("impact_time") > -30.0))
    p = s["parameters"]["impact_time"]
    modes = [mo for mo in s["modes"] if mo.get("probability")]
    print(f"\n{key}: model {s['model']}, converged "
          f"{numbers(f'{c}_converged', bool(s['convergence']['converged']), '{}')}, "
          f"{numbers(f'{c}_n_modes', len(modes), '{:.0f}')} mode(s), impact time "
          f"{numbers(f'{c}_median', p['median'], '{:.3g}')} d "
          f"[{numbers(f'{c}_q05', p['q05'], '{:.3g}')}, "
          f"{numbers(f'{c}_q95', p['q95'], '{:.3g}')}], "
          f"P(impact within 30 d of the first epoch) = "
          f"{numbers(f'{c}_p_early', early[key], '{:.3f}')}")
    for mo in modes:
        print(f"  mode p = {mo['probability']:.3f}: impact {mo['impact_time_median']:8.3f} d "
              f"[{mo['impact_time_q05']:.3f}, {mo['impact_time_q95']:.3f}]")
p_b, p_d = (fits[k].summary()["parameters"]["impact_time"] for k in
            ("B: a2 + T, 0.7 d", "D: as B, paper's model"))
sd_b = float(np.std(fits["B: a2 + T, 0.7 d"].draws("impact_time")))
age_ratio = (short[-1] - p_d["median"]) / (short[-1] - impact)
print(f"\nthe paper's model dates the impact "
      f"{numbers('D_offset', impact - p_d['median'], '{:.0f}')} d too early "
      f"({p_d['median']:.3f} d instead of {impact:.3f} d): "
      f"{numbers('D_offset_sd', (impact - p_d['median']) / sd_b, '{:.0f}')} posterior "
      f"standard deviations of campaign B ({sd_b:.2f} d), an age "
      f"{numbers('D_age_ratio', age_ratio, '{:.1f}')} times the true one")

# 4. the plots --------------------------------------------------------------------------
fig, axes = plt.subplots(len(fits), 1, figsize=(7.5, 7.5), sharex=True)
edges = np.geomspace(0.5, 2000.0, 160)
for ax, (key, res) in zip(axes, fits.items(), strict=True):
    age = res.summary()["last_epoch"] - res.draws("impact_time")
    ax.hist(age, bins=edges, density=True, color="C0", alpha=0.7)
    ax.axvline(res.summary()["last_epoch"] - impact, color="C3", ls="--", label="truth")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylabel("density [1/d]", fontsize=8)
    ax.set_title(f"campaign {key}: P(early branch, impact < 30 d before) = {early[key]:.2f}",
                 fontsize=9)
    ax.legend(fontsize=7)
axes[-1].set_xlabel("age at the last epoch (time since the impact) [d]")
fig.suptitle("Silicate collision cloud: one a2 level, two ages", fontsize=10)
fig.tight_layout()
fig.savefig(out / "ages.png", dpi=120)
plots.write_all(fits["A: a2, 0.7 d"], out / "A")
numbers.figure(out / "ages.png", "ages")
numbers.figure(out / "A" / "a2_fit.png", "a2_fit")
numbers.save()
print(f"figures in {out}")
