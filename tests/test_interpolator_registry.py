"""Tests of the interpolator registry and of the parameters' validation."""

from __future__ import annotations

import dataclasses
import json
import warnings
from typing import Literal

import numpy as np
import pytest

from fdmm import interpolators
from fdmm.interpolators.errors import ParameterError
from fdmm.interpolators.parameters import InterpolatorParameters
from interpolator_cases import SCHEMES


def test_builtins_registered():
    assert SCHEMES[:6] == ["mic", "sph-gaussian", "sph-quadratic", "sph-cubic", "sph-quintic", "mls"]
    for name in SCHEMES:
        cls = interpolators.get(name)
        assert cls.name == name and cls.description


def test_unknown_name_lists_valid_ones():
    with pytest.raises(interpolators.UnknownInterpolatorError) as info:
        interpolators.get("sph-septic")
    assert isinstance(info.value, KeyError) and isinstance(info.value, ValueError)
    msg = str(info.value)
    assert "'sph-septic'" in msg
    for name in SCHEMES:
        assert name in msg


def test_create_rejects_unknown_and_bad_parameters():
    with pytest.raises(ParameterError) as info:
        interpolators.create("sph-cubic", {"h_factr": 0.7})
    msg = str(info.value)
    assert "'h_factr'" in msg and "allowed: empty, h_factor, h_factor_markers" in msg
    with pytest.raises(ParameterError, match="'h_factor' must be a number"):
        interpolators.create("sph-cubic", {"h_factor": "big"})
    with pytest.raises(ParameterError, match="must be positive"):
        interpolators.create("sph-cubic", {"h_factor": 0})
    with pytest.raises(ParameterError, match="'4-cell', '1-cell'"):
        interpolators.create("mic", {"stencil": "9-cell"})
    with pytest.raises(ParameterError, match="'error', 'nearest'"):
        interpolators.create("mls", {"empty": "zero"})
    s = interpolators.create("sph-cubic", {"h_factor": 1})  # TOML integers are accepted for floats
    assert s.params.h_factor == 1.0 and isinstance(s.params.h_factor, float)
    assert interpolators.create("mic", None).params.stencil == "4-cell"


def test_describe_is_json_ready():
    entries = interpolators.describe()
    assert [e["name"] for e in entries] == SCHEMES
    for e in entries:
        cls = interpolators.get(e["name"])
        assert e["description"] == cls.description
        assert e["parameters"] == cls.Parameters.defaults()
        assert set(e["parameter_info"]) == set(e["parameters"])
        assert e["parameters"]["empty"] == "error"
    json.dumps(entries)
    mic = next(e for e in entries if e["name"] == "mic")
    assert mic["parameter_info"]["stencil"]["choices"] == ["4-cell", "1-cell"]


def test_duplicate_name_warns_and_keeps_the_first():
    original = interpolators.get("mic")

    class Impostor(original):
        name = "mic"

    with pytest.warns(interpolators.InterpolatorPluginWarning, match="registered twice"):
        interpolators.register(Impostor)
    assert interpolators.get("mic") is original
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        interpolators.register(original)  # the same class again: silent


def test_from_config_and_overrides():
    cls = interpolators.get("mls")
    a = cls.from_config({"max_condition": 1e6, "h_factor": 0.75})
    assert a.params.max_condition == 1e6 and a.params.h_factor == 0.75
    b = cls(a.params, empty="nearest")
    assert b.params.empty == "nearest" and b.params.h_factor == 0.75
    with pytest.raises(ParameterError, match="unknown parameter 'bogus'"):
        cls(a.params, bogus=1)
    assert "MLS(" in repr(a)


def test_parameter_problems_lists_every_problem_with_hints():
    problems = interpolators.parameter_problems(
        "sph-cubic", {"h_factr": 0.7, "h_factor_markers": "big", "boundary": "mirror"})
    keys = [k for k, _ in problems]
    assert keys == ["h_factr", "h_factor_markers", "boundary"]
    messages = dict(problems)
    assert "did you mean 'h_factor'?" in messages["h_factr"]
    assert "'h_factor_markers' must be a number, got 'big'" in messages["h_factor_markers"]
    assert "'symmetric', 'truncated'; got 'mirror'" in messages["boundary"]
    assert interpolators.parameter_problems("sph-cubic", {"h_factor": 0}) == [
        ("h_factor", "interpolator 'sph-cubic': parameter 'h_factor' must be positive, got 0.0")]
    assert interpolators.parameter_problems("sph-cubic", {"h_factor": 0.7}) == []
    [(key, message)] = interpolators.parameter_problems("sph-cubik")
    assert key == "name" and "did you mean 'sph-cubic'?" in message


@pytest.mark.parametrize("value, message", [
    (True, "must be a number"), ("1", "must be a number"), (float("nan"), "must be finite"),
    (np.bool_(True), "must be a number")])
def test_float_parameters_are_strict(value, message):
    with pytest.raises(ParameterError, match=f"'h_factor' {message}") as info:
        interpolators.create("sph-cubic", {"h_factor": value})
    assert info.value.key == "h_factor"


def test_numpy_scalars_are_accepted_as_python_scalars():
    s = interpolators.create("sph-cubic", {"h_factor": np.float32(0.5), "h_factor_markers": np.int64(1)})
    assert type(s.params.h_factor) is float and type(s.params.h_factor_markers) is float


def test_plugin_parameters_as_a_plain_frozen_dataclass_are_validated():
    @dataclasses.dataclass(frozen=True)
    class PluginParameters(InterpolatorParameters):
        steps: int = 3
        smooth: bool = False
        mode: Literal["a", "b"] = "a"
        limit: float | None = None

    p = PluginParameters.from_mapping({"steps": np.int64(4), "smooth": np.bool_(True), "limit": 2})
    assert (p.steps, p.smooth, p.limit) == (4, True, 2.0) and type(p.steps) is int
    with pytest.raises(ParameterError) as info:
        PluginParameters(steps=1.5, smooth=1, mode="c")
    msg = str(info.value)
    assert "'steps' must be an integer" in msg and "'smooth' must be true or false" in msg
    assert "'mode' must be one of 'a', 'b'; got 'c'" in msg
    assert PluginParameters.info()["mode"]["choices"] == ["a", "b"]
    assert PluginParameters.info()["steps"] == {"default": 3, "type": "int", "choices": None, "doc": ""}

