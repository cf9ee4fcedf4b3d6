"""Property-based tests of the forward models over their whole declared domain.

The suite runs a small hypothesis profile; ``scripts/fuzz.py`` runs >= 10^4 cases.
"""

import math
import os
import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granular_dating import evolve
from granular_dating.base.validation import InputError
from granular_dating.kinetics import T_MAX

FAST_MODELS = ["linear", "table", "haff"]
#: scripts/fuzz.py raises this to run >= 10^4 cases in all.
SCALE = int(os.environ.get("GD_FUZZ_SCALE", "1"))

anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10, max_value=10),
    st.none(),
    st.text(max_size=3),
)
times = st.lists(
    st.floats(min_value=0.0, max_value=T_MAX, allow_nan=False), min_size=1, max_size=12
)
deltas = st.floats(min_value=1e-12, max_value=0.5, exclude_min=False)


def _check(ev):
    assert ev.u.shape == ev.a2.shape == ev.t.shape
    assert np.all(np.isfinite(ev.u)) and np.all(np.isfinite(ev.a2))
    assert np.all((ev.u > 0) & (ev.u <= 1.0 + 1e-12))
    assert np.all(np.abs(ev.a2) < 1.0)


@settings(max_examples=60 * SCALE, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(t=times, delta=st.floats(min_value=1e-12, max_value=0.3),
       model=st.sampled_from(["linear", "table"]))
def test_fast_models_finite_on_domain(t, delta, model):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check(evolve(t, delta, model))


@settings(max_examples=15 * SCALE, deadline=None)
@given(t=times, delta=st.floats(min_value=1e-12, max_value=0.3))
def test_sonine2_finite_on_domain(t, delta):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check(evolve(t, delta, "sonine2"))


@settings(max_examples=40 * SCALE, deadline=None)
@given(t=times, eps=st.floats(min_value=1e-6, max_value=1.0))
def test_haff_finite_on_domain(t, eps):
    _check(evolve(t, None, "haff", epsilon=eps))


@settings(max_examples=100 * SCALE, deadline=None)
@given(t=st.one_of(times, anything), delta=anything, model=st.sampled_from(FAST_MODELS),
       eps=anything)
def test_any_input_gives_result_or_named_error(t, delta, model, eps):
    opts = {"epsilon": eps} if model == "haff" else {}
    try:
        ev = evolve(t, delta, model, **opts)
    except InputError as err:
        msg = str(err)
        assert any(name in msg for name in ("t ", "t must", "delta", "epsilon", "model"))
        return
    _check(ev)
    if model != "haff":
        hi = 0.3 if model == "table" else 0.5
        assert isinstance(delta, (int, float)) and 1e-12 <= delta <= hi and math.isfinite(delta)
