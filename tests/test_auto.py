"""The "auto" model: the cheapest model within tolerance of the most accurate one."""

import json

import numpy as np
import pytest

from granular_dating import evolve
from granular_dating.base.validation import InputError
from granular_dating.kinetics import auto, table


def test_reference_is_the_most_accurate_installed_model():
    assert auto.reference_model() == "boltzmann"


def test_cheapest_within_tolerance_is_the_table_of_the_reference():
    c = auto.choose((1e-3, 0.2), 1e4, tolerance_a2=1e-4)
    assert (c.model, c.options) == ("table", {"base": "boltzmann"})
    info = table.info("boltzmann")
    # the bound is the table's deviation plus the reference's measured physics error
    assert c.error_a2 == pytest.approx(info.max_abs_a2_error + c.physics_a2)
    assert c.deviation_within_tolerance and c.reference == "boltzmann"
    json.dumps(c.to_dict())  # JSON-ready for summary.json


def test_below_the_table_error_the_reference_itself_is_solved():
    c = auto.choose((1e-3, 0.2), 1e4, tolerance_a2=1e-15)
    assert c.model == "boltzmann" and c.options == {}
    labels = [row[0] for row in c.considered]
    assert labels[0] == "table[boltzmann]"  # the cheapest was tried first


def test_linear_is_chosen_only_when_tolerable():
    # a huge tolerance: the table (cost 1) still wins over linear (cost 20)
    c = auto.choose((1e-4, 1e-3), 1e3, tolerance_a2=1.0)
    assert c.model == "table"


def test_auto_through_evolve_equals_the_chosen_model():
    t = np.array([0.0, 1.0, 30.0, 1e5])
    a = evolve(t, 0.08, "auto")
    b = evolve(t, 0.08, "table", base="boltzmann")
    np.testing.assert_array_equal(a.a2, b.a2)


@pytest.mark.parametrize("bad", [(0.0, 0.1), (0.2, 0.1), (0.1, 0.9), (float("nan"), 0.1)])
def test_bad_delta_ranges_are_named(bad):
    with pytest.raises(InputError, match="delta_range"):
        auto.choose(bad)


def test_bad_tolerance_is_named():
    with pytest.raises(InputError, match="tolerance_a2"):
        auto.choose((0.01, 0.1), tolerance_a2=0.0)


def test_a_delta_range_below_the_table_grid_has_the_deviation_measured_there():
    # below table.DELTA_MIN the table solves with its base model itself: the deviation
    # auto reports must be the one measured between the two there (zero), not the table's
    lo, hi = 0.2 * table.DELTA_MIN, 0.5 * table.DELTA_MIN
    c = auto.choose((lo, hi), 1e3, tolerance_a2=1e-15, tolerance_u=1e-15)
    label, dev_a2, dev_u, _ = c.considered[0]
    assert label == "table[boltzmann]" and c.model == "table"
    t = np.concatenate([[0.0], np.geomspace(1e-2, 1e3, 20)])
    measured_a2 = measured_u = 0.0
    for d in (lo, hi):
        tab, ref = evolve(t, d, "table", base="boltzmann"), evolve(t, d, "boltzmann")
        measured_a2 = max(measured_a2, float(np.max(np.abs(tab.a2 - ref.a2))))
        measured_u = max(measured_u, float(np.max(np.abs(tab.u / ref.u - 1))))
    assert dev_a2 == pytest.approx(measured_a2, abs=1e-15)
    assert dev_u == pytest.approx(measured_u, abs=1e-15)
