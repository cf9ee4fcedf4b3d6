"""One fact in one place: the parameter table and the slow time ``tau_0``.

Truths: the summary's quantities, the priors' parameters and the figures' log axes are the
entries of :data:`granular_dating.inference.parameters.PARAMETERS`; ``tau_0`` is written once and
equals ``5 tau_c(0) / (16 q0 delta)`` evaluated by hand, bit for bit, in every caller.
"""

from __future__ import annotations

import ast
from pathlib import Path

import astropy.units as u
import numpy as np
import pytest

import granular_dating
from granular_dating.inference import derived, likelihood, parameters, priors
from granular_dating.kinetics import linear, table
from granular_dating.outputs import plots, results
from granular_dating.physics import timescales
from granular_dating.physics.constants import q0

PACKAGE = Path(granular_dating.__file__).resolve().parent


def test_every_parameter_of_the_summary_and_the_priors_is_in_the_table():
    assert set(results.SUMMARY_PARAMETERS) <= set(parameters.PARAMETERS)
    assert priors.PARAMETERS == parameters.SAMPLED
    assert set(priors.PARAMETERS) == {n for n, p in parameters.PARAMETERS.items() if p.sampled}


def test_labels_and_log_scales_are_read_from_the_table():
    assert priors.LABELS is parameters.LABELS and results.LABELS is parameters.LABELS
    assert plots.LABELS is parameters.SYMBOLS
    assert results._POSITIVE is parameters.LOG_SCALED and plots._LOG is parameters.LOG_SCALED
    # log-scaled quantities are the positive ones: everything but the two clock readings
    assert parameters.LOG_SCALED == set(parameters.PARAMETERS) - {"impact_time", "age"}
    assert priors.from_spec("tau_c0", {"dist": "loguniform", "low": 1, "high": 2}).label == (
        parameters.PARAMETERS["tau_c0"].label)


def test_a_bad_unit_kind_is_refused():
    with pytest.raises(ValueError, match="unit_kind"):
        parameters.Parameter("x", "furlong", "x", "x", False, True, "")


def _formula_sites() -> list[str]:
    """Files whose code (not docstrings or comments) multiplies ``16 * q0``."""
    sites = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult)
                    and isinstance(node.left, ast.Constant) and node.left.value == 16
                    and isinstance(node.right, ast.Name) and node.right.id == "q0"):
                sites.append(path.resolve())
    return sites


def test_tau_0_is_written_once():
    assert _formula_sites() == [Path(timescales.__file__).resolve()]


def test_every_caller_gives_the_same_bits():
    d = np.geomspace(1e-8, 0.5, 513)
    tc = np.geomspace(1e-4, 1e4, 513)
    by_hand = 5.0 * tc / (16.0 * q0 * d)
    np.testing.assert_array_equal(timescales.tau_0(tc, d), by_hand)
    np.testing.assert_array_equal(derived.tau_0(tc, d), by_hand)
    np.testing.assert_array_equal(likelihood._tau0(tc, d), by_hand)
    np.testing.assert_array_equal(linear.tau0(d), 5.0 / (16.0 * q0 * d))
    np.testing.assert_array_equal(table._tau0(d), 5.0 / (16.0 * q0 * d))
    assert table._TAU0_COEF == 5.0 / (16.0 * q0)
    q = timescales.tau_0(2.5 * u.s, 0.05)
    assert q.unit == u.s and q.value == 5.0 * 2.5 / (16.0 * q0 * 0.05)
