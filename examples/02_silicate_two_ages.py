"""Example 2: a silicate collision cloud seen briefly while a2 < 0 - two ages, and the tie-breakers.

Scene -> data -> fit -> plots:

1. the scene: boulders released by a collision of small asteroids (packaged scene
   ``asteroid_collision``, docs/scenes.md): basalt, radius 1 m, 1e-6 per m^3, dispersion
   0.3 m/s, so delta = 0.068 and tau_c(0) = 1.36 d.  The material and the measured size,
   density and dispersion give delta and tau_c(0) to 2 % (their priors here);
2. the data: the impact is 5.7 d (4.2 tau_c(0)) before the first epoch.  a2 falls to a
   minimum (-0.017 near 12 tau_c(0)) and relaxes back slowly, so its value at the first
   epoch (-0.0153) is reached twice: 4 tau_c(0) after the impact and again about
   140 tau_c(0) after it (docs/theory.md, "The age of a gas").  Four campaigns:
   A. a2 alone, 6 epochs in 0.7 d: the slope is not measured -> two ages;
   B. the same epochs with the temperature (1 %): the cooling rate breaks the tie;
   C. a2 alone over a longer window, 17 epochs in 8 d: the fall of a2 breaks the tie;
   D. campaign B dated with the paper's own model ("sonine2", table): how far it misdates;
3. the fits, 4. the plots: the age posterior of every campaign on one log axis
   (docs/figures/example_2_ages.png) and the a2 figure of campaign A.

Run: ``python examples/02_silicate_two_ages.py`` (several minutes) or ``--quick``.
"""

from __future__ import annotations

import shutil

import astropy.units as u
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _common import sampler, setup  # noqa: E402

import granular_dating as gd  # noqa: E402
from granular_dating import demo, plots  # noqa: E402
from granular_dating.observations import Observations  # noqa: E402
from granular_dating.priors import LogUniform, Normal, Uniform  # noqa: E402
from granular_dating.scene import preset_cloud  # noqa: E402

quick, out, figs = setup("02_silicate_two_ages", __doc__)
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
def campaign(times: np.ndarray, temperature: bool) -> Observations:
    a2, T = cloud.predict((times - impact) * u.d, model=model, **options)
    a2, T = a2.value, T.to_value(u.m**2 / u.s**2)
    nan = np.full(times.size, np.nan)
    return Observations(
        time=times, a2=a2 + 1e-3 * rng.standard_normal(times.size),
        a2_err=np.full(times.size, 1e-3),
        temperature=T * (1 + 0.01 * rng.standard_normal(times.size)) if temperature else nan,
        temperature_err=0.01 * T if temperature else nan,
        time_unit="d", temperature_unit="m2 / s2")


short, long_ = np.linspace(0.0, 0.7, 6), np.linspace(0.0, 8.0, 17)
obs_a, obs_b, obs_c = campaign(short, False), campaign(short, True), campaign(long_, False)

# 3. the fits ---------------------------------------------------------------------------
fits = {}
for key, obs, pri, (m, opt) in (
        ("A: a2, 0.7 d", obs_a, priors, (model, options)),
        ("B: a2 + T, 0.7 d", obs_b, with_t, (model, options)),
        ("C: a2, 8 d", obs_c, priors, (model, options)),
        ("D: as B, paper's model", obs_b, with_t, ("table", {"base": "sonine2"}))):
    fits[key] = gd.fit(obs, pri, model=m, model_options=opt, seed=3, sampler=sampler(quick),
                       scene=f"Example 2, campaign {key}")
true_age = short[-1] - impact
print(f"true impact time {impact:.3f} d; true age at 0.7 d: {true_age:.3f} d")
early = {}  # posterior probability of the early branch: impact less than 30 d before 0
for key, res in fits.items():
    s = res.summary()
    early[key] = float(np.mean(res.draws("impact_time") > -30.0))
    print(f"\n{key}: model {s['model']}, converged {s['convergence']['converged']}, "
          f"P(impact within 30 d of the first epoch) = {early[key]:.3f}")
    for mo in s["modes"]:
        if mo.get("probability"):
            print(f"  p = {mo['probability']:.3f}: impact {mo['impact_time_median']:8.3f} d "
                  f"[{mo['impact_time_q05']:.3f}, {mo['impact_time_q95']:.3f}]")
p_b, p_d = (fits[k].summary()["parameters"]["impact_time"] for k in
            ("B: a2 + T, 0.7 d", "D: as B, paper's model"))
sd = 0.5 * (p_b["q95"] - p_b["q05"]) / 1.645
print(f"\nthe paper's model dates the impact at {p_d['median']:.3f} d instead of "
      f"{p_b['median']:.3f} d (truth {impact:.3f} d): {p_d['median'] - impact:+.3f} d, "
      f"{(p_d['median'] - impact) / sd:+.1f} standard deviations of campaign B")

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
if figs != out:
    shutil.copy(out / "ages.png", figs / "example_2_ages.png")
    shutil.copy(out / "A" / "a2_fit.png", figs / "example_2_a2_fit.png")
print(f"figures in {out}")
