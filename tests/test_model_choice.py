"""The forward model of a fit: a named model through its certified table, and why.

Independent truths: the tables' stated errors (``kinetics.table``), the measured validity
shipped in ``granular_dating/data/validity.json`` and the data's own error bars.
"""

import json
import logging
import math

import numpy as np
import pytest

from granular_dating.apps import demo
from granular_dating.base.validation import InputError
from granular_dating.inference.priors import LogUniform
from granular_dating.inference.sampling import build_logpost
from granular_dating.kinetics import MODELS, table
from granular_dating.kinetics.validity import validity


@pytest.fixture(scope="module")
def campaign():
    obs, _ = demo.campaign(demo.SEED, times=np.linspace(0.0, demo.WINDOW, 12), base="sonine2")
    return obs


def _build(obs, model, options=None, tolerance=None, delta=(1e-3, 0.3)):
    priors = {"delta": LogUniform(*delta)}
    logpost, info, *_ = build_logpost(obs, priors, model=model, model_options=options,
                                      tolerance=tolerance)
    json.dumps(info)  # JSON-ready for summary.json
    return logpost, info


def test_a_named_model_runs_through_its_certified_table(campaign, caplog):
    with caplog.at_level(logging.INFO, logger="granular_dating"):
        logpost, info = _build(campaign, "sonine2")
    assert (logpost.model, logpost.model_options) == ("table", {"base": "sonine2"})
    stated = table.info("sonine2").max_abs_a2_error
    assert (info["model"], info["method"], info["label"]) == ("sonine2", "table",
                                                                "table[sonine2]")
    assert info["numerical_error_a2"] == stated <= info["tolerance_a2"]
    # tolerance: a fifth of the smallest a2 error of the data
    assert info["tolerance_a2"] == pytest.approx(0.2 * np.min(campaign.a2_err))
    assert info["smallest_a2_error"] == pytest.approx(np.min(campaign.a2_err))
    chosen = [c for c in info["candidates"] if c["chosen"]]
    assert [c["label"] for c in chosen] == ["table[sonine2]"] and len(info["candidates"]) == 2
    assert "certified table" in info["reason"] and "within_tolerance" not in info
    assert "forward model: table[sonine2]" in caplog.text  # what -v shows


@pytest.mark.parametrize("options, tolerance, fragment", [
    ({"accelerate": False}, None, "accelerate = false"),
    ({"rtol": 1e-9}, None, "model options"),
    (None, 1e-12, "more than the fit's tolerance"),
])
def test_otherwise_the_named_model_is_solved_and_the_reason_given(campaign, options,
                                                                  tolerance, fragment):
    logpost, info = _build(campaign, "sonine2", options, tolerance)
    assert logpost.model == "sonine2" and "accelerate" not in logpost.model_options
    assert info["method"] == "direct" and fragment in info["reason"]
    assert info["numerical_error_a2"] == 0.0


def test_accelerate_must_be_a_boolean(campaign):
    with pytest.raises(InputError, match="accelerate"):
        _build(campaign, "sonine2", {"accelerate": "no"})


def test_physics_error_next_to_the_data_errors_warns_when_it_matters(campaign):
    _, info = _build(campaign, "sonine2")
    # sonine2 against the Boltzmann equation over delta <= 0.3: the shipped measurement
    measured = validity("sonine2").error(1e-3, 0.3)
    assert info["physics_error_a2"] == pytest.approx(measured[0])
    assert info["physics_error_a2"] > info["smallest_a2_error"] / 3
    (warning,) = info["warnings"]
    assert "sonine2" in warning and "a third of the smallest data error" in warning
    # the dating model over a narrow, measured range with data errors 100x the physics error
    obs = campaign
    big = type(obs)(time=obs.time, a2=obs.a2, a2_err=np.full(obs.time.size, 1.0),
                    temperature=obs.temperature, temperature_err=0.5 * obs.temperature,
                    time_unit=obs.time_unit, temperature_unit=obs.temperature_unit)
    _, info = _build(big, "boltzmann", delta=(0.02, 0.1))
    assert info["warnings"] == [] and info["physics_error_a2"] < 1.0 / 3


def test_auto_records_its_candidates_with_clear_names(campaign):
    _, info = _build(campaign, "auto")
    assert info["requested"] == "auto" and info["reference"] == "boltzmann"
    assert info["label"] == "table[boltzmann]" and info["method"] == "table"
    assert "within_tolerance" not in info and info["numerical_error_within_tolerance"]
    labels = [c["label"] for c in info["candidates"]]
    assert labels[0] == "table[boltzmann]" and [c["chosen"] for c in info["candidates"]][0]
    assert all(math.isfinite(c["relative_cost"]) for c in info["candidates"])


def test_valid_delta_comes_from_the_shipped_measurements():
    for name in ("sonine2", "linear", "closure", "closure3", "boltzmann"):
        spec = MODELS[name]
        assert spec.valid_delta == (0.0, validity(name).delta_max_within_error)
        assert "not yet measured" not in spec.error_note and "DSMC" in spec.error_note
    assert MODELS["auto"].valid_delta == MODELS["boltzmann"].valid_delta
    assert MODELS["table"].valid_delta == MODELS["sonine2"].valid_delta


def test_cloud_warns_only_outside_the_measured_range():
    import warnings

    from granular_dating.cloud.scene import ValidityWarning, preset_cloud

    cloud = preset_cloud("icy_impact")  # delta = 0.0546
    with warnings.catch_warnings():
        warnings.simplefilter("error", ValidityWarning)
        assert cloud.check_model("boltzmann") is None
    with pytest.warns(ValidityWarning, match="DSMC"):
        msg = cloud.check_model("sonine2")  # within error only up to delta = 0.01
    assert "not yet measured" not in msg


def test_a_scene_opts_out_with_accelerate_false(tmp_path):
    from granular_dating.apps.bench import named_scene
    from granular_dating.scenefile import load_scene

    path = named_scene(tmp_path)
    sc = load_scene(path)
    assert sc.model == "sonine2"
    logpost, info, *_ = build_logpost(sc.observations, sc.priors, model=sc.model,
                                      model_options=sc.model_options)
    assert info["method"] == "table" and logpost.model == "table"
    path.write_text(path.read_text().replace('name = "sonine2"',
                                             'name = "sonine2"\naccelerate = false'))
    sc = load_scene(path)
    assert sc.model_options == {"accelerate": False}
    logpost, info, *_ = build_logpost(sc.observations, sc.priors, model=sc.model,
                                      model_options=sc.model_options)
    assert (logpost.model, info["method"]) == ("sonine2", "direct")
    assert "accelerate = false" in info["reason"]
