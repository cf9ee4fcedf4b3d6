"""DSMC of the restitution-law objects (``dsmc.simulate(law=, initial_temperature=)``) and the
shipped domain of the closures per law family (``granular_dating.kinetics.law_validity``).

Independent truths: the initial slope ``da2/dt(0)`` and cooling rate ``du/dt(0)`` of a
Maxwellian by one-dimensional quadrature of the collision integral (split at the power law's
kink; derivation in ``tests/test_dsmc.py``), the ``epsilon=`` path for a constant law, exact
floating-point scaling for equal ``theta0``, the elastic expansion's exact cooling, and the
closure3 model at small dissipation.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from astropy import units as u
from scipy.integrate import quad

from granular_dating.base.validation import InputError
from granular_dating.kinetics import closure3, evolve, law_validity
from granular_dating.physics import laws
from granular_dating.simulation import monodisperse as dsmc

RATE_C = math.sqrt(math.pi) / 4.0
M2S2 = u.m**2 / u.s**2


def _t0_for(law, theta0: float):
    """``T0`` (m2/s2) of ``law`` at ``theta0 = sqrt(2 T0) / v_c``."""
    return ((theta0 * law.scale) ** 2 / 2.0).to(M2S2)


def initial_rates(eps_of_s, breaks=()) -> tuple[float, float]:
    """Exact ``(du/dt(0), da2/dt(0))`` per tau_c(0) of a Maxwellian at T0 = 1 for ``eps(g_n)``.

    ``s = g_n`` (flux weight ``s pdf(s)``, ``pdf = exp(-s^2/4)/sqrt(4 pi)``), ``D(s) = (1 -
    eps^2) s^2``: ``d<v^2>/dt = -C E[s D]``, ``d<v^4>/dt = 2 C E[s (-D (7/2 + s^2/4) +
    D^2/8)]``, ``u = <v^2>/3``, ``da2/dt = (d<v^4>/dt - 10 d<v^2>/dt)/15`` (tests/test_dsmc.py).
    """

    def pdf(s):
        return math.exp(-s * s / 4.0) / math.sqrt(4.0 * math.pi)

    def dd(s):
        return (1.0 - eps_of_s(s) ** 2) * s * s

    def integral(f):
        edges = [0.0, *sorted(b for b in breaks if b > 0), np.inf]
        return sum(quad(f, a, b, limit=200)[0] for a, b in zip(edges, edges[1:], strict=False))

    d2 = -RATE_C * integral(lambda s: s * dd(s) * pdf(s))
    d4 = 2 * RATE_C * integral(
        lambda s: s * (-dd(s) * (3.5 + s * s / 4.0) + dd(s) ** 2 / 8.0) * pdf(s))
    return d2 / 3.0, (d4 - 10.0 * d2) / 15.0


def _measured_rates(n, n_runs, seed, **kw):
    """Initial slopes of u and a2 from per-run quadratic fits on 0 <= t <= 0.6."""
    t = np.linspace(0.0, 0.6, 13)
    r = dsmc.simulate(n, t, seed=seed, n_runs=n_runs, progress=False, **kw)
    design = np.stack([t[1:], t[1:] ** 2], axis=1)
    out = []
    for runs in (r.runs_u, r.runs_a2):
        d = runs - runs[:, :1]
        slopes = np.linalg.lstsq(design, d[:, 1:].T, rcond=None)[0][0]
        out.append((slopes.mean(), slopes.std(ddof=1) / math.sqrt(n_runs)))
    return out


def test_initial_rates_quadrature_reduces_to_haff():
    # closed forms for constant eps: du/dt(0) = -(1 - eps^2)/3 (Haff), da2/dt(0) = k(2k-1)/15
    k = 1 - 0.7**2
    du, da2 = initial_rates(lambda s: 0.7)
    assert du == pytest.approx(-k / 3, rel=1e-9)
    assert da2 == pytest.approx(k * (2 * k - 1) / 15, rel=1e-9)


@pytest.mark.parametrize("theta0", [2.0, 30.0])
def test_power_law_initial_rates_match_quadrature(theta0):
    """The simulated gas of the Bridges law, across its kink: du/dt(0) and da2/dt(0)."""
    law = laws.bridges1984_frost()
    k = theta0 / math.sqrt(2.0)  # z = s theta0 / sqrt(2)
    du, da2 = initial_rates(lambda s: float(law.shape(np.array([s * k]))[0]), breaks=(1 / k,))
    (u_got, u_err), (a2_got, a2_err) = _measured_rates(
        50_000, 24, 5, law=law, initial_temperature=_t0_for(law, theta0))
    assert abs(u_got - du) < 4 * u_err, (u_got, u_err, du)
    assert abs(a2_got - da2) < 4 * a2_err, (a2_got, a2_err, da2)
    assert a2_err < 0.01  # the test has power
    # and eps_T of the domain module is that cooling rate: du/dt(0) = -(1 - eps_T^2)/3
    assert -(1 - law_validity.thermal_eps(law, theta0) ** 2) / 3 == pytest.approx(du, rel=1e-6)


def test_power_law_against_closure3_at_small_dissipation():
    """theta0 = 1 (eps_T ~ 0.88): the simulated u and a2 against closure3 within 5 sigma."""
    law = laws.bridges1984_frost()
    t0 = _t0_for(law, 1.0)
    t = np.array([0.5, 2.0, 5.0, 10.0, 20.0])
    r = dsmc.simulate(20_000, t, law=law, initial_temperature=t0, seed=17, n_runs=6)
    u_m, a2_m, _ = closure3.solve_full(t, law.delta(t0), restitution=law.restitution())
    assert r.theta0 == pytest.approx(1.0, rel=1e-12)
    assert np.all(np.abs(r.u - u_m) <= 5 * r.u_err + 2e-4 * u_m), (r.u, u_m)
    assert np.all(np.abs(r.a2 - a2_m) <= 5 * r.a2_err + 1e-3), (r.a2, a2_m)
    assert u_m[-1] < 0.97  # the gas did cool: the comparison is not the elastic one


def test_constant_law_is_the_epsilon_path_bit_for_bit():
    t = [0.5, 3.0, 30.0]
    a = dsmc.simulate(5000, t, epsilon=0.83, seed=4, n_runs=2)
    b = dsmc.simulate(5000, t, law=laws.durda2011_granite(), seed=4, n_runs=2)
    c = dsmc.simulate(5000, t, law=laws.Constant(0.83), seed=4, n_runs=2,
                      initial_temperature=2.0 * u.m / u.s)
    for r in (b, c):
        assert np.array_equal(r.runs_u, a.runs_u) and np.array_equal(r.runs_a2, a.runs_a2)
        assert np.array_equal(r.runs_collisions, a.runs_collisions)
        assert r.epsilon == 0.83 and r.restitution == "constant" and r.law["kind"] == "constant"


def test_same_theta0_same_moments():
    """Two (T0, v_c) pairs with one theta0 (exact in binary) give the same numbers; the
    temperature as a speed dispersion is the same T0."""
    t = [0.3, 3.0, 30.0]
    runs = []
    for t0, vc in ((1.0 * M2S2, 0.5), (4.0 * M2S2, 1.0), (0.25e4 * u.cm**2 / u.s**2, 0.25),
                   (2.0 * u.m / u.s, 1.0)):
        law = laws.PowerLaw(0.234, vc * u.m / u.s)
        r = dsmc.simulate(4000, t, law=law, initial_temperature=t0, seed=9)
        runs.append(r)
        assert r.theta0 == pytest.approx(2.0**1.5, rel=1e-12)
    for r in runs[1:]:
        assert np.array_equal(r.runs_u, runs[0].runs_u)
        assert np.array_equal(r.runs_a2, runs[0].runs_a2)
    assert runs[0].u[-1] < 0.9  # dissipative at this theta0


def test_viscoelastic_law_equals_the_delta_path():
    """Viscoelastic(A) at T0 is the delta = A alpha^(2/5) T0^(1/10) gas (same numbers when
    the deltas agree bit for bit: T0 = 1 m2/s2)."""
    law = laws.Viscoelastic(0.2 * (u.s / u.m) ** 0.2)
    a = dsmc.simulate(4000, [1.0, 10.0], law=law, initial_temperature=1.0 * M2S2, seed=2)
    b = dsmc.simulate(4000, [1.0, 10.0], delta=0.2, seed=2)
    assert a.delta == 0.2
    assert np.array_equal(a.runs_a2, b.runs_a2) and np.array_equal(a.runs_u, b.runs_u)


def test_law_table_accuracy_and_trim():
    """The kernel's table of a law: exactly 1 below the power law's kink, the smooth part
    within the linear-interpolation bound h^2 p (p + 2) / 32, the bin of the kink within
    J h / 8 (module docstring of dsmc)."""
    p = 0.234
    law = laws.PowerLaw(p, 1.0 * u.m / u.s)
    delta = law.delta(50.0 * M2S2)
    table, i_lo, shift = dsmc._eps_table(law.restitution(), delta, 40.0, trim=True)
    assert table.size < 40_000  # trimmed: starts at the kink, not at X_FLOOR
    z_kink_g = 1.0 / delta**5  # g_n of the kink
    rng = np.random.default_rng(0)
    g = np.exp(rng.uniform(math.log(1e-3 * z_kink_g), math.log(39.0), 200_000))
    x = delta * g**0.2
    got = dsmc.eps_interpolated(table, i_lo, shift, delta, x)
    true = law.shape(g * delta**5)
    err = np.abs(got - true)
    below = g < z_kink_g * (1 - 2e-3)
    above = g > z_kink_g * (1 + 2e-3)
    assert np.all(got[below] == 1.0)
    h = 2.0**-10
    assert err[above].max() < h**2 * p * (p + 2) / 32 * 1.01
    assert err.max() <= p * 2.0**-10 / 8 * 1.001


def test_expansion_with_a_law_elastic_limit():
    """theta0 = 0.05: the power law is elastic for every collision, so with expansion
    u = D^(2/3) exactly and s_e/3 collisions per grain (E12)."""
    law = laws.bridges1984_frost()
    s_e = 10.0
    t = np.array([1.0, 10.0, 1e5])
    r = dsmc.simulate(4000, t, law=law, initial_temperature=_t0_for(law, 0.05), seed=3,
                      expansion_time=s_e)
    d = (s_e / (t + s_e)) ** 3
    np.testing.assert_allclose(r.u, d ** (2 / 3), rtol=1e-10)
    assert abs(r.collisions_per_particle[-1] - s_e / 3) < 0.05 * s_e / 3


def test_expansion_with_a_law_against_closure3():
    """theta0 = 1 with expansion: u, a2 and the collision count against the expanding
    closure3 of the same law (u within 5 sigma + 1e-3, closure3's own u error at this theta0
    in fixed volume being ~6e-4, docs/validation.md)."""
    law = laws.bridges1984_frost()
    t0 = _t0_for(law, 1.0)
    t = np.array([0.5, 2.0, 8.0, 50.0, 1e4])
    r = dsmc.simulate(20_000, t, law=law, initial_temperature=t0, seed=7, expansion_time=10.0,
                      n_runs=4)
    e = evolve(t, model="closure3", law=law, initial_temperature=t0, expansion_time=10.0)
    assert np.all(np.abs(r.u - e.u) <= 5 * r.u_err + 1e-3 * e.u), (r.u, e.u)
    assert np.all(np.abs(r.a2 - e.a2) <= 5 * r.a2_err + 1e-3), (r.a2, e.a2)
    pairs = e.collisions * 20_000 / 2 * 4
    assert np.all(np.abs(r.collisions_per_particle - e.collisions) < 5 * e.collisions
                  / np.sqrt(pairs))
    assert e.u[-1] < 0.5 and r.collisions_per_particle[-1] < 10.0 / 3  # cooled, frozen out


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        (dict(law=laws.bridges1984_frost()), "initial_temperature"),
        (dict(law=laws.bridges1984_frost(), initial_temperature=1e-6), "initial_temperature"),
        (dict(law=laws.bridges1984_frost(), initial_temperature=1.0 * u.m), "initial_temperature"),
        (dict(law=laws.bridges1984_frost(), initial_temperature=-1 * M2S2), "initial_temperature"),
        (dict(law=laws.bridges1984_frost(), initial_temperature=[1, 2] * M2S2),
         "initial_temperature"),
        (dict(law=laws.bridges1984_frost(), initial_temperature=1e30 * M2S2), "delta_eff"),
        (dict(law=laws.bridges1984_frost(), delta=0.1, initial_temperature=1 * M2S2), "not both"),
        (dict(law=laws.Constant(0.8), epsilon=0.8), "not both"),
        (dict(law=laws.bridges1984_frost(), initial_temperature=1 * M2S2, restitution="fast"),
         "restitution"),
        (dict(delta=0.1, initial_temperature=1 * M2S2), "initial_temperature"),
        (dict(law="power", initial_temperature=1 * M2S2), "law"),
        (dict(law=laws.PowerLaw, initial_temperature=1 * M2S2), "law"),
    ],
)
def test_law_refusals(kw, word):
    with pytest.raises(InputError, match=word):
        dsmc.simulate(1000, [1.0], **kw)


def test_law_table_refusals_and_underflow():
    """A law with eps > 1, or one that still varies below X_FLOOR, is refused; eps = 0 (an
    exponential law's underflow far above its scale) is a valid perfectly inelastic
    collision."""

    class Shaped:
        kind = "power"

        def __init__(self, f):
            self.f = f

        def shape(self, z):
            return self.f(np.asarray(z, dtype=float) ** 0.2)

        def restitution(self):
            return self.f

        def delta(self, t0):
            return 1.0

        def theta0(self, t0):
            return math.sqrt(2.0)

        def record(self):
            return {"kind": "power"}

    for f, word in ((lambda x: np.full(np.shape(x), 1.2), r"\[0, 1\]"),
                    (lambda x: 1 - 0.1 * np.asarray(x) ** 0.01, "varies below")):
        with pytest.raises(InputError, match=word):
            dsmc.simulate(100, [1.0], law=Shaped(f), initial_temperature=1 * M2S2)
    law = laws.Exponential(0.9, 1 * u.cm / u.s)
    r = dsmc.simulate(2000, [1.0, 100.0], law=law, initial_temperature=1e6 * M2S2, seed=1)
    assert r.theta0 > 1e5 and np.all(np.isfinite(r.a2)) and r.u[-1] < 0.01


# ----------------------------------------------------------------------------- domain
def _data() -> dict:
    data = law_validity.load()
    if not data:
        pytest.fail("granular_dating/data/law_validity.json is not shipped")
    return data


def test_shipped_domain_is_enforced_per_family():
    """Inside the measured domain no warning; at the first simulated point outside, one."""
    data = _data()
    made = {"power": laws.bridges1984_frost(), "power_0.5": laws.PowerLaw(0.5, 1 * u.m / u.s),
            "exponential": laws.Exponential(0.9, 3 * u.cm / u.s)}
    for family, law in made.items():
        for model in law_validity.LAW_MODELS:
            d = data["families"][family]["domain"][model]
            if d["max_within"] is not None:
                assert law_validity.check_law_domain(law, d["max_within"], model) is None
                assert law_validity.check_law_domain(law, 0.5 * d["max_within"], model) is None
            if d["first_outside"] is not None:
                msg = law_validity.check_law_domain(law, d["first_outside"], model)
                assert isinstance(msg, str) and model in msg and "theta0" in msg
    const = data["families"]["constant"]["domain"]["closure3"]
    if const["first_outside"] is not None:
        msg = law_validity.check_law_domain(laws.Constant(const["first_outside"]), None)
        assert msg is not None and "eps" in msg
    assert law_validity.check_law_domain(laws.Constant(0.95), None) is None


def test_unsimulated_shape_judged_by_eps_T():
    data = _data()
    g = data["eps_T_domain"]["closure3"]
    law = laws.PowerLaw(0.3, 1 * u.m / u.s)  # an exponent that was not simulated
    thetas = np.geomspace(0.1, 1000.0, 60)
    e = np.array([law_validity.path_eps(law, th) for th in thetas])
    inside = thetas[e >= g["eps_T_min_within"]]
    outside = thetas[e < g["eps_T_min_within"]]
    assert inside.size and outside.size
    assert law_validity.check_law_domain(law, inside[-1]) is None
    msg = law_validity.check_law_domain(law, outside[0])
    assert msg is not None and "eps_T" in msg and "not simulated" in msg


def test_check_law_domain_refusals():
    law = laws.bridges1984_frost()
    for bad in (0.0, -1.0, float("nan"), "x", None):
        with pytest.raises(InputError, match="theta0"):
            law_validity.check_law_domain(law, bad)
    with pytest.raises(InputError, match="model"):
        law_validity.check_law_domain(law, 1.0, "sonine2")
    with pytest.raises(InputError, match="law"):
        law_validity.check_law_domain("power", 1.0)
    with pytest.raises(InputError, match="delta"):  # beyond the collision-moment tables
        law_validity.check_law_domain(law, 1e9)


def test_validation_page_quotes_the_data_file():
    """docs/validation.md's law section is the one the script renders from the shipped file."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("validation_laws",
                                                  root / "scripts" / "validation_laws.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    data = _data()
    text = mod.section(data, data["simulation"]["n_particles"], data["simulation"]["n_runs"])
    assert text in (root / "docs" / "validation.md").read_text()
    assert json.loads(json.dumps(data)) == data  # plain JSON


def test_shipped_domains_follow_from_the_shipped_cases():
    """The domain ends in the data file are what domain_summary makes of its own cases (no
    hand edit of a limit), and each limit is a simulated grid point."""
    data = _data()
    cases = {f: {k: v for k, v in e.items() if k != "domain"}
             for f, e in data["families"].items()}
    again = law_validity.domain_summary(cases)
    assert again["families"] == data["families"]
    assert again["eps_T_domain"] == data["eps_T_domain"]
    for entry in data["families"].values():
        grid = [r["x"] for r in entry["cases"]]
        for d in entry["domain"].values():
            assert d["max_within"] is None or d["max_within"] in grid


def test_within_error_criterion():
    """compare_to_simulation: the model equal to the simulation is within; one record 5 sigma
    off, or every record 1.5 sigma off (mean z^2 = 2.25), is not."""
    from granular_dating.kinetics.validity import compare_to_simulation

    n = 30
    sim = {"u": np.full(n, 0.5), "u_err": np.full(n, 1e-3), "a2": np.full(n, -0.02),
           "a2_err": np.full(n, 1e-3)}
    assert compare_to_simulation(sim["u"], sim["a2"], sim)["within_error"]
    spike = sim["a2"].copy()
    spike[7] += 5e-3
    r = compare_to_simulation(sim["u"], spike, sim)
    assert not r["within_error"] and r["max_z_a2"] == pytest.approx(5.0, rel=1e-3)
    r = compare_to_simulation(sim["u"], sim["a2"] + 1.5e-3, sim)
    assert not r["within_error"] and r["mean_z2_a2"] == pytest.approx(2.25, rel=1e-3)
    r = compare_to_simulation(sim["u"], sim["a2"] + 1.0e-3, sim)
    assert r["within_error"]


def test_thermal_eps_limits():
    """eps_T of a constant law is its eps; a power law is elastic at theta0 -> 0 and tends to
    its thermal value; a viscoelastic law has eps_T from the delta it maps to."""
    assert law_validity.thermal_eps(laws.Constant(0.7), 1.0) == 0.7
    p = laws.PowerLaw(0.234, 1 * u.m / u.s)
    assert law_validity.thermal_eps(p, 1e-3) == 1.0
    e = [law_validity.thermal_eps(p, th) for th in (1.0, 10.0, 100.0)]
    assert e[0] > e[1] > e[2] > 0
    # far above the kink eps_T^2 = <g^3 z^-2p>/<g^3>: closed form with Gamma functions
    th, q = 1e4, 0.234
    k = th / math.sqrt(2.0)
    expected = math.sqrt(k ** (-2 * q) * 2 ** (-2 * q) * math.gamma(2 - q) / math.gamma(2))
    assert law_validity.thermal_eps(p, th) == pytest.approx(expected, rel=1e-5)


@pytest.mark.slow
def test_validation_laws_script_quick(tmp_path):
    """The script end to end with tiny runs, into its own directory only (no shipped file)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    before = (root / "granular_dating" / "data" / "law_validity.json").read_bytes()
    proc = subprocess.run([sys.executable, str(root / "scripts" / "validation_laws.py"), "all",
                           "--quick", "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=900, cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["simulation"] == {"n_particles": 2000, "n_runs": 3}
    assert set(data["families"]) == set(_data()["families"])
    assert set(data["eps_T_domain"]) == set(law_validity.LAW_MODELS)
    assert all(e["cases"] for e in data["families"].values())
    assert (tmp_path / "validation_laws.png").stat().st_size > 0
    assert (root / "granular_dating" / "data" / "law_validity.json").read_bytes() == before
