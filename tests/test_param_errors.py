"""Constructing the parameter models with bad input raises ParameterError, never pydantic's
ValidationError (the documented error, which the CLI turns into exit code 2)."""

from __future__ import annotations

import pydantic
import pytest

import spinewalk as sw


@pytest.mark.parametrize("build, expected", [
    (lambda: sw.Spine(kapa=0.5), "unknown parameter 'kapa' for Spine; did you mean 'kappa'?"),
    (lambda: sw.Walker(phii=0.1), "unknown parameter 'phii' for Walker; did you mean 'phi'?"),
    (lambda: sw.Run(t_ned=3), "unknown parameter 't_ned' for Run; did you mean 't_end'?"),
    (lambda: sw.make_config(alpah=140), "unknown parameter 'alpah'; did you mean 'alpha'?"),
])
def test_a_misspelt_name_is_a_parameter_error_with_the_closest_name(build, expected):
    """A misspelt field names itself, the model and the known field it is closest to."""
    with pytest.raises(sw.ParameterError) as info:
        build()
    assert str(info.value) == expected


@pytest.mark.parametrize("build, words", [
    (lambda: sw.Walker(m=-1), ["invalid 'm' = -1", "(0, inf)"]),
    (lambda: sw.Spine(kappa=1.5), ["invalid 'kappa' = 1.5", "(0, 1)"]),
    (lambda: sw.Run(t_end="long"), ["invalid 't_end'", "(0, 1e+07]"]),
    (lambda: sw.Run(rtol=float("nan")), ["invalid 'rtol'"]),
    (lambda: sw.Walker(l_c=3.0), ["l_c must lie on the rod"]),
    (lambda: sw.Config(walker=3), ["invalid 'walker'"]),
])
def test_a_bad_value_is_a_parameter_error_naming_the_field(build, words):
    """Out-of-range, NaN, wrongly typed and cross-field errors say which field and why."""
    with pytest.raises(sw.ParameterError) as info:
        build()
    assert not isinstance(info.value, pydantic.ValidationError)
    for w in words:
        assert w in str(info.value)


def test_a_name_with_no_close_match_lists_the_known_ones():
    """With nothing close to suggest, the message lists the model's fields."""
    with pytest.raises(sw.ParameterError, match="known: alpha, kappa, a, k, c, cable"):
        sw.Spine(zzzz=1)


def test_good_values_still_build():
    """The wrapper changes errors only: valid models build with the given values."""
    assert sw.Spine(kappa=0.5).kappa == 0.5
    assert sw.Config(spine=sw.Spine(k=200)).spine.k == 200
