"""labkit.instructor.answers: a hand-in is data; nothing in it is run, and no size goes unchecked."""

from __future__ import annotations

import json
import time

import pytest
import sympy as sp

from labkit.instructor.answers import (
    MAX_DEGREE,
    MAX_PAYLOAD_BYTES,
    MAX_TERMS,
    TOO_BIG,
    Unreadable,
    decode,
    decode_payload,
    expansion_size,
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


# -- issue 25, bounds: expressions built to be slow are refused before sympy sees them --

_a, _b, _c, _x = sp.symbols("a b c x")
_SUM = sp.Add(*sp.symbols("p0:13"))


def _size(expr):
    import ast

    return expansion_size(ast.parse(sp.srepr(expr), mode="eval").body)


@pytest.mark.parametrize("bomb", [
    sp.Pow(_a + _b, 640, evaluate=False),                                   # the (…)**640
    sp.Pow(sp.Pow(_a + _b, 30, evaluate=False), 20, evaluate=False),        # a tower of powers
    sp.Mul(*[sp.Pow(_a + _b + _c, 60, evaluate=False) for _ in range(3)], evaluate=False),
    sp.sin(sp.Pow(_a + _x, 600, evaluate=False)),                           # inside a function
    sp.Pow(_x, 10 ** 5, evaluate=False),                                    # a huge integer exponent
    sp.Pow(_SUM, 4, evaluate=False) * _x,                                   # 2380 terms, degree 5
    sp.Add(*sp.symbols("q0:2000")),                                         # a flat sum of 2000 terms
    [sp.Pow(_a + _b + _c, 20, evaluate=False)] * 3,                         # spread over a list
])
def test_an_expression_whose_expansion_would_be_huge_is_refused_before_sympy_builds_it(bomb):
    text = sp.srepr(bomb)
    start = time.process_time()
    back = parse_srepr(text)
    assert isinstance(back, Unreadable) and back.why.startswith(TOO_BIG), back
    assert time.process_time() - start < 1


def test_very_deep_expressions_are_refused():
    deep = _x
    for _ in range(80):
        deep = sp.sin(deep)
    back = parse_srepr(sp.srepr(deep))
    assert isinstance(back, Unreadable) and TOO_BIG in back.why


@pytest.mark.parametrize("expr", [
    (_a + _b) ** 3, (_a + _b + _c) ** 4 * _x, (_a + 2 * _b) * (_c - _x) ** 2 + _a ** 5,
    sp.Pow(_a + _b, -2) * (_c + _x), sp.sqrt(_a + _b) * (_a + _c) ** 2, sp.Pow(_SUM, 2),
])
def test_the_size_estimate_bounds_what_sympy_expands_to(expr):
    terms, degree = _size(expr)
    expanded = sp.expand(expr)
    assert terms >= len(sp.Add.make_args(expanded))
    polynomial = sp.Poly(expanded.subs(sp.sqrt(_a + _b), sp.Symbol("s")).as_numer_denom()[0])
    assert degree >= polynomial.total_degree()
    assert terms <= 4 * len(sp.Add.make_args(expanded)) + 4   # an estimate, not a wild guess


def test_every_honest_answer_is_well_inside_the_bounds(tmp_path):
    """The solution's answers, at Table 1 and at other variants: at most a tenth of each bound."""
    import ast

    from labkit import variants
    from tests import solutions

    for variant in (variants.variant(0), variants.for_student("bounds-test", "seed-b")):
        for gid, given in solutions.answers(variant=variant).items():
            payload = solutions.hand_in_of(gid, given, tmp_path)
            for text in _sympy_texts(payload["answers"]):
                terms, degree = expansion_size(ast.parse(text, mode="eval").body)
                assert terms <= MAX_TERMS / 10 and degree <= MAX_DEGREE / 4, (gid, terms, degree)
                assert not isinstance(parse_srepr(text), Unreadable), gid


def _sympy_texts(tree):
    if isinstance(tree, dict):
        for key, value in tree.items():
            if key == "sympy":
                yield value
            else:
                yield from _sympy_texts(value)
    elif isinstance(tree, list):
        for value in tree:
            yield from _sympy_texts(value)


def test_a_refused_bomb_is_named_by_its_answer_in_the_verdict():
    from labkit.handin import encode
    from labkit.instructor.verdicts import judge_payload

    bomb = sp.Pow(sp.Symbol("\\Omega_{z,c}") + sp.Symbol("\\Gamma"), 640, evaluate=False)
    payload = {"grade_id": "task3a-check", "answers": {"Ozt_expr": encode(bomb)}}
    start = time.process_time()
    verdict = judge_payload(json.dumps(payload))
    assert time.process_time() - start < 2
    assert not verdict.passed and not verdict.grader_error
    assert "`Ozt_expr`" in verdict.message and TOO_BIG in verdict.message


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
