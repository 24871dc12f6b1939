"""The declarative variable table: range checks and declaration errors."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fmus._runtime import Variable
from fmus._runtime.units import UNITS, base_unit_attributes


def positive(**kw) -> Variable:
    return Variable("length", "parameter", "mm", "a length", 1.0, min=0.0, min_open=True, **kw)


@given(st.floats(min_value=1e-300, max_value=1e300))
def test_open_lower_bound_accepts_every_positive_finite_value(value):
    assert positive().check(value) is None


@given(st.floats(max_value=0.0, allow_infinity=False, allow_nan=False))
def test_open_lower_bound_rejects_zero_and_negatives(value):
    assert "outside the allowed range (0, inf) mm" in positive().check(value)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_values_are_rejected_with_their_reason(value):
    assert positive().check(value) == "not a finite number"


def test_closed_bounds_include_their_ends_and_exclude_beyond():
    var = Variable("x0", "parameter", "1", "fraction", 0.0, min=0.0, max=1.0)
    assert var.check(0.0) is None and var.check(1.0) is None
    assert var.check(1.0 + 1e-12) == "outside the allowed range [0, 1] 1"


def test_integer_variable_rejects_fractions():
    var = Variable("n", "parameter", "1", "count", 1, type="Integer", min=1)
    assert var.check(2) is None
    assert var.check(1.5) == "not an integer"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"unit": "furlong"}, "no definition"),
        ({"description": ""}, "needs a description"),
        ({"start": None}, "need a start value"),
        ({"start": -1.0}, "fails its own range"),
        ({"causality": "local"}, "causality"),
    ],
)
def test_bad_declarations_fail_at_import_time(kwargs, message):
    args = {
        "name": "v",
        "causality": "parameter",
        "unit": "mm",
        "description": "d",
        "start": 1.0,
        "min": 0.0,
    } | kwargs
    with pytest.raises(ValueError, match=message):
        Variable(**args)


def test_every_unit_has_a_base_unit_definition():
    for name in UNITS:
        attrs = base_unit_attributes(name)
        assert all(
            k in {"kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset"} for k in attrs
        ), name
    assert base_unit_attributes("degC") == {"K": "1", "offset": "273.15"}
    assert base_unit_attributes("mA") == {"A": "1", "factor": "0.001"}
