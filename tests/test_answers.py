"""labkit.instructor.answers: a hand-in is data; nothing in it is run, and no size goes unchecked."""

from __future__ import annotations

import json
import time

import pytest
import sympy as sp

from labkit.instructor.answers import (
    MAX_PAYLOAD_BYTES,
    Unreadable,
    decode,
    decode_payload,
    parse_srepr,
)


@pytest.mark.parametrize("text", [
    "__import__('os').system('touch /tmp/owned')",
    "Symbol('x').__class__",
    "(lambda: 1)()",
    "eval('1')",
    "Function('f')(Symbol('t'))",
    "Symbol('x', real=print)",
    "Symbol(*['x'])",
    "Integer(" + "9" * 200 + ")",
    "Pow(Integer(10), Integer(1000000000))",
    "Pow(Integer(2), Rational(1, 1000000))",
    "Float('1e999')",
    "Add(" * 400 + "Integer(1)" + ")" * 400,
    "MutableDenseMatrix(Symbol('x'))",
    "Symbol('x') + 1",
    "",
])
def test_hostile_or_damaged_expressions_are_unreadable_and_run_nothing(text, tmp_path):
    start = time.perf_counter()
    back = parse_srepr(text)
    assert isinstance(back, Unreadable), back
    assert time.perf_counter() - start < 2  # bounded before sympy does anything expensive
    assert not (tmp_path / "owned").exists()


def test_a_power_of_a_sum_with_a_moderate_exponent_is_read_without_expanding():
    text = sp.srepr(sp.Pow(sp.Symbol("a") + sp.Symbol("b"), 12))
    assert parse_srepr(text) == (sp.Symbol("a") + sp.Symbol("b")) ** 12


@pytest.mark.parametrize("tree", [
    {"int": "1e5"}, {"int": "0x10"}, {"int": "9" * 61}, {"float": True}, {"float": "1.5"},
    {"array": {"kind": "f", "shape": [3], "data": [1.0]}},
    {"array": {"kind": "f", "shape": [10 ** 9, 10 ** 9], "data": []}},
    {"array": {"kind": "O", "shape": [1], "data": [1]}},
    {"array": {"kind": "i", "shape": [1], "data": [2 ** 70]}},
    {"params": {"mc": 1.0}}, {"dict": [[{"list": []}, {"int": "1"}]]},
    {"list": [{"int": "1"}], "tuple": []}, {"exec": "print(1)"}, "not a tagged value", None,
])
def test_damaged_values_become_unreadable(tree):
    assert isinstance(decode(tree), Unreadable)


def test_a_parameter_set_labkit_refuses_is_unreadable_not_an_exception():
    import labkit

    values = dict(labkit.load_params().to_dict(), mc=-5.0)
    back = decode({"params": values})
    assert isinstance(back, Unreadable) and "refuses" in back.why


def test_payload_that_is_too_large_or_not_a_hand_in_is_refused_with_a_reason():
    with pytest.raises(ValueError, match="larger than"):
        decode_payload("x" * (MAX_PAYLOAD_BYTES + 1))
    with pytest.raises(ValueError, match="not JSON"):
        decode_payload("{")
    with pytest.raises(ValueError, match="not a hand-in"):
        decode_payload({"answers": {}})
    gid, answers = decode_payload(json.dumps({"grade_id": "t", "answers": {"x": {"int": "2"}, "y": 7}}))
    assert gid == "t" and answers["x"] == 2 and isinstance(answers["y"], Unreadable)
