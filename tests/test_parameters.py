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
from granular_dating.inference import likelihood, parameters, priors
from granular_dating.kinetics import table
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
    # log-scaled quantities are the positive ones: everything but the two clock readings and
    # the size index q of a polydisperse cloud (an exponent, of either sign in principle)
    assert parameters.LOG_SCALED == set(parameters.PARAMETERS) - {"impact_time", "age",
                                                                   "size_index"}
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


#: Module-level functions that only hand their arguments on to ``timescales.tau_0`` and may
#: only go (callers import :func:`granular_dating.physics.timescales.tau_0` itself).
PENDING_TAU0_ALIASES: set[str] = {"inference/likelihood.py:_tau0"}


def _tau0_aliases() -> set[str]:
    found = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if not isinstance(node, ast.FunctionDef) or path.name == "timescales.py":
                continue
            body = [s for s in node.body if not (isinstance(s, ast.Expr)
                                                 and isinstance(s.value, ast.Constant))]
            if (len(body) == 1 and isinstance(body[0], ast.Return)
                    and isinstance(body[0].value, ast.Call)
                    and ast.unparse(body[0].value.func).split(".")[-1] == "tau_0"):
                found.add(f"{path.relative_to(PACKAGE).as_posix()}:{node.name}")
    return found


def test_tau_0_has_no_aliases():
    assert _tau0_aliases() <= PENDING_TAU0_ALIASES


def test_every_caller_gives_the_same_bits():
    d = np.geomspace(1e-8, 0.5, 513)
    tc = np.geomspace(1e-4, 1e4, 513)
    by_hand = 5.0 * tc / (16.0 * q0 * d)
    np.testing.assert_array_equal(timescales.tau_0(tc, d), by_hand)
    np.testing.assert_array_equal(likelihood._tau0(tc, d), by_hand)
    assert table._TAU0_COEF == 5.0 / (16.0 * q0)
    q = results.quantities(_Space(), np.stack([-tc, tc, d], axis=-1), last_epoch=0.0,
                           time_unit="d", temperature_unit="m2 / s2", number_density=None)
    np.testing.assert_array_equal(q["tau_0"], by_hand)  # the summary's derived tau_0


class _Space:
    """The sampling space of a fit reduced to what ``results.quantities`` reads."""

    law = None

    def to_physical(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        return {"impact_time": theta[:, 0], "tau_c0": theta[:, 1], "delta": theta[:, 2]}
    q = timescales.tau_0(2.5 * u.s, 0.05)
    assert q.unit == u.s and q.value == 5.0 * 2.5 / (16.0 * q0 * 0.05)


def test_every_parameter_has_its_unit_from_one_table():
    """``unit_of`` gives every parameter a unit of its kind's physical type, with the scene's
    time and temperature units where the kind follows the scene."""
    import astropy.units as u

    from granular_dating.inference.parameters import PARAMETERS, unit_of, units_of

    types = {"time": "time", "temperature": u.Unit("m2 / s2").physical_type,
             "number_density": u.Unit("1 / m3").physical_type, "length": "length",
             "speed": "speed", "seconds": "time", "dimensionless": "dimensionless",
             "A_alpha25": u.Unit("s(1/5) / m(1/5)").physical_type}
    units = units_of("h", "mm2 / s2")
    assert set(units) == set(PARAMETERS)
    for name, p in PARAMETERS.items():
        assert u.Unit(units[name]).physical_type == types[p.unit_kind], name
    assert units["impact_time"] == "h" and units["initial_temperature"] == "mm2 / s2"
    assert unit_of("tau_c0") == "d" and unit_of("dissipative_constant") == "s"
