"""The evolve() front door: shapes, ordering, errors."""

import numpy as np
import pytest

from granular_dating import evolve
from granular_dating.base.validation import InputError
from granular_dating.kinetics import evolve_batch


def test_unsorted_repeated_and_shaped_times():
    t = np.array([[100.0, 1.0], [1.0, 0.0]])
    ev = evolve(t, 0.05, "sonine2")
    assert ev.u.shape == (2, 2) and ev.a2.shape == (2, 2)
    assert ev.a2[0, 1] == ev.a2[1, 0]
    ref = evolve([0.0, 1.0, 100.0], 0.05, "sonine2")
    assert ev.a2[0, 0] == ref.a2[2] and ev.u[1, 1] == 1.0
    np.testing.assert_array_equal(ev.t, t)


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        (dict(t=[1.0], delta=0.0), "delta must be in [1e-12, 0.3]"),
        (dict(t=[1.0], delta=-0.1), "delta must be in [1e-12, 0.3]"),
        (dict(t=[1.0], delta=float("nan")), "delta must be a finite number"),
        (dict(t=[1.0], delta=0.6), "delta must be in [1e-12, 0.3]"),
        (dict(t=[1.0], delta=0.6, model="linear"), "delta must be in [1e-12, 0.5]"),
        (dict(t=[-1.0], delta=0.1), "t must be in [0, 1e+15]"),
        (dict(t=[np.nan], delta=0.1), "t must be finite"),
        (dict(t=[1.0], delta=0.1, model="nope"), "model must be one of"),
        (dict(t=[1.0], delta=0.1, model="haff"), "needs epsilon"),
        (dict(t=[1.0], delta=0.1, model="haff", epsilon=0.0), "epsilon must be in (0, 1]"),
        (dict(t=[1.0], delta=0.1, model="haff", epsilon=1.2), "epsilon must be in (0, 1]"),
        (dict(t=[1.0], delta=0.1, model="linear", rtol=1e-6), "takes no option 'rtol'"),
        (dict(t=[1.0], delta=0.1, model="sonine2", rtol=0.5), "rtol must be in"),
    ],
)
def test_bad_input_names_parameter_and_range(kwargs, fragment):
    with pytest.raises(InputError) as err:
        evolve(**kwargs)
    assert fragment in str(err.value)
    assert isinstance(err.value, ValueError)


def test_batch_loops_for_ode_models():
    t = np.array([[1.0, 10.0], [10.0, 1.0]])
    u, a2 = evolve_batch(t, np.array([0.1, 0.2]), "sonine2")
    assert a2[0, 1] == evolve([10.0], 0.1, accelerate=False).a2[0]
    assert a2[1, 1] == pytest.approx(evolve([1.0], 0.2, accelerate=False).a2[0],
                                     rel=1e-6)  # other span
    with pytest.raises(InputError):
        evolve_batch(t, np.array([0.1]), "sonine2")
