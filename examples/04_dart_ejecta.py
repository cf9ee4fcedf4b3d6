"""Example 4: DART-like impact ejecta - an expanding cloud that freezes out within a minute.

Scene -> data -> fit -> plots:

1. the scene: the ejecta of the DART impact on Dimorphos.  Published numbers: a cone of
   aperture 140 +- 4 deg, speeds from tens of m/s to about 500 m/s (Dotto et al., Nature 627,
   505 (2024)); differential size indices 2.7 (1 um - 2 mm), 3.9 (2 mm - 1 cm) and 4.2
   (1 cm - 20 cm), 1.7e7 kg in 1 um - 20 cm at 3500 kg/m3 (Kim & Jewitt, ApJL (2023),
   arXiv:2309.15116).  Assumed here: speeds 20 - 500 m/s filling the cone uniformly, a local
   (peculiar) velocity dispersion of 10 m/s, the flow ballistic from t0 = 10 s after the
   impact (then t_e = t0, docs/theory.md eq. (E1)).  The size distribution enters through
   tau_c(0): the collision rate of the 2-mm grains, which carry the cross-section, with all
   the others; the package's identical grains get the number density with that rate;
2. the data: temperatures and a2 of the frozen cloud from 3 min to 1 h after the impact;
3. the fit: a scene with ``[cloud] expansion_time`` (it warns that a2 cannot date the
   impact), and one with ``t_e`` sampled over 3 - 30 s (``[priors] expansion_time``);
4. the plot: collisions per grain still to come and nu/H against time (freeze_out.png).

Run: ``python examples/04_dart_ejecta.py`` (writes to examples/out/04_dart_ejecta/), ``--quick``.
"""

from __future__ import annotations

import math
import warnings

import astropy.units as u
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _common import sampler, setup  # noqa: E402
from scipy.integrate import quad  # noqa: E402

import granular_dating as gd  # noqa: E402
from granular_dating.cloud import freezeout  # noqa: E402
from granular_dating.kinetics.expansion import elastic_collisions_left  # noqa: E402

quick, out, num = setup("04_dart_ejecta", __doc__)

# 1. the scene --------------------------------------------------------------------------
EDGES, INDICES = (1e-6, 2e-3, 1e-2, 0.2), (2.7, 3.9, 4.2)  # m; Kim & Jewitt (2023)
MASS, DENSITY, APERTURE = 1.7e7, 3500.0, 140.0              # kg, kg/m3, deg (Dotto 2024)
V_MIN, V_MAX, SIGMA, T0_REF, A_REF = 20.0, 500.0, 10.0, 10.0, 2e-3  # m/s, m/s, m/s, s, m


def segments():
    """(lo, hi, q, c): dN/da = c a^-q on [lo, hi], continuous at the breaks."""
    c = 1.0
    for k, q in enumerate(INDICES):
        yield EDGES[k], EDGES[k + 1], q, c
        if k + 1 < len(INDICES):
            c *= EDGES[k + 1] ** (INDICES[k + 1] - q)


def integral(f) -> float:
    return sum(quad(lambda a, q=q, c=c: c * a**-q * f(a), lo, hi, limit=200)[0]
               for lo, hi, q, c in segments())


scale = MASS / integral(lambda a: 4 / 3 * math.pi * a**3 * DENSITY)   # grains per unit c
cross = scale * integral(lambda a: math.pi * (A_REF + a) ** 2)        # m2, all grains
omega = 2 * math.pi * (1 - math.cos(math.radians(APERTURE / 2)))      # sr


def cloud_at(t0: float, sigma: float) -> gd.Cloud:
    volume = omega / 3 * t0**3 * (V_MAX**3 - V_MIN**3)
    rate = cross / volume * 4 * sigma / math.sqrt(math.pi)  # 1/tau_c(0) of a 2-mm grain
    n_eff = rate / (math.pi * (2 * A_REF) ** 2 * 4 * sigma / math.sqrt(math.pi))
    return gd.Cloud("basalt", A_REF * u.m, n_eff / u.m**3, sigma * u.m / u.s,
                    expansion_time=t0 * u.s)


cloud = cloud_at(T0_REF, SIGMA)  # warns: impact speeds far beyond the viscoelastic regime
tc = cloud.tau_c0.to_value(u.s)
s_e = T0_REF / tc
first = 180.0 - T0_REF  # first epoch: 3 min after the impact, in the cloud's clock
print(f"grains {scale * integral(lambda a: 1.0):.3g}, cross-section {num('cross', cross)} m2, "
      f"tau_c(0) = {num('tau_c0', tc, '{:.2g}')} s at t0 = {T0_REF:g} s, t_e/tau_c(0) = "
      f"{num('s_e', s_e)}, delta = {num('delta', cloud.delta)} (beyond the models)")
print(f"collisions per grain still to come: {num('total', cloud.collisions_per_grain)}; "
      f"freeze-out {num('freeze', T0_REF + cloud.freeze_out_time.to_value(u.s))} s after the "
      f"impact; datable only from a first epoch before "
      f"{num('latest', T0_REF + freezeout.latest_datable_age(cloud).value)} s")
verdict = freezeout.verdict(s_e, first / tc)
print(f"{num('left', verdict.collisions_left)} collisions per grain left after the first epoch "
      f"(3 min): {verdict.message}")
freeze, left = [], []
for t0 in (3.0, 10.0, 30.0):  # the two least known inputs (same warnings as above)
    for sig in (3.0, 10.0, 30.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            c = cloud_at(t0, sig)
        freeze.append(t0 + c.freeze_out_time.to_value(u.s))
        left.append(freezeout.cloud_collisions(c, (180 - t0) * u.s))
        print(f"  t0 = {t0:4g} s, sigma = {sig:4g} m/s: {c.collisions_per_grain:9.3g} "
              f"collisions, freeze-out at {freeze[-1]:6.3g} s, left after 3 min {left[-1]:.2g}")
print(f"over these: freeze-out {num('freeze_min', min(freeze), '{:.2g}')} to "
      f"{num('freeze_max', max(freeze), '{:.2g}')} s, at most "
      f"{num('left_max', max(left), '{:.2g}')} collisions per grain left after 3 min")

# 2. the data: frozen a2 (the cloud barely collided), T falling by the drag alone ---------
t_obs = np.linspace(3.0, 60.0, 12)                            # min after the impact
T = SIGMA**2 * (T0_REF / (t_obs * 60.0)) ** 2                 # m2/s2
rng = np.random.default_rng(4)
lines = ["time,a2,a2_err,temperature,temperature_err"]
for t, temp in zip(t_obs, T, strict=True):
    lines.append(f"{t:.6g},{0.003 * rng.standard_normal():.6g},0.003,"
                 f"{temp * (1 + 0.03 * rng.standard_normal()):.6g},{0.03 * temp:.6g}")
(out / "obs.csv").write_text("\n".join(lines) + "\n")

# 3. the fit: t_e fixed, then unknown and sampled over the start of the flow (3 - 30 s) ----
def scene(cloud: str, prior: str = "") -> str:
    return f"""name = "DART-like ejecta"
[cloud]
{cloud}
[observations]
file = "obs.csv"
time_unit = "min"
temperature_unit = "m2 / s2"
[priors]
impact_time = {{ dist = "uniform", low = "-3 min", high = "3 min" }}
{prior}
[model]
name = "auto"
"""

(out / "scene.toml").write_text(scene(f'expansion_time = "{T0_REF:g} s"'))
(out / "scene_te.toml").write_text(scene("", 'expansion_time = { dist = "loguniform", '
                                         'low = "3 s", high = "30 s" }'))
# quick sampler in both modes: a frozen cloud's impact time is the prior's (docs/dating.md)
summary = gd.fit(out / "scene.toml", seed=5, sampler=sampler(True, progress=False)).summary()
frozen = [w for w in summary.get("warnings", []) if "cannot date the impact" in w]
print("the fit says the cloud cannot be dated:", num("fit_frozen", "yes" if frozen else "no",
                                                      "{}"))
sampled = gd.fit(out / "scene_te.toml", seed=5, sampler=sampler(True, progress=False)).summary()
te, exp = sampled["parameters"]["expansion_time"], sampled["model_info"]["expansion"]
print(f"t_e sampled ({sampled['model_info']['label']}): posterior "
      f"{num('te_median', te['median'] * 60, '{:.3g}')} s "
      f"[{num('te_q05', te['q05'] * 60, '{:.3g}')}, {num('te_q95', te['q95'] * 60, '{:.3g}')}] "
      f"(90 %), probability that fewer than 1 collision per grain is left after 3 min: "
      f"{num('te_frozen', exp['frozen_fraction'], '{:.2f}')}")
for w in summary.get("warnings", []) + sampled.get("warnings", []):
    print("warning:", w)

# 4. the plot ---------------------------------------------------------------------------
t = np.logspace(0, 4, 200)                                    # s after the impact
s = np.maximum(t - T0_REF, 0.0) / tc
fig, ax = plt.subplots(figsize=(6, 4))
ax.loglog(t, elastic_collisions_left(s, s_e), label="collisions per grain left (elastic)")
ax.loglog(t, s_e**4 / (s + s_e) ** 3, label="nu / H")
ax.axhline(1.0, color="k", lw=0.5)
ax.axvline(180.0, color="C2", ls=":", label="first epoch (3 min)")
ax.set_xlabel("time after the impact (s)")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(out / "freeze_out.png", dpi=100)
num.save()
print(f"wrote {out}")
