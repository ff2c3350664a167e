"""labkit.handin: answers turned into bounded data, and read back exactly by the grader's parser."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

import labkit
from labkit import symbols as S
from labkit.handin import MIME, SANDBOX_VARIABLE, encode, hand_in
from labkit.instructor.answers import FileText, Unreadable, decode, decode_payload


def _round_trip(value):
    return decode(json.loads(json.dumps(encode(value))))  # through JSON text, as it travels


@pytest.mark.parametrize("value", [
    None, True, False, 3, -7, 10 ** 40, 2.5, -0.0, 1e-300, "delta_t", (1, 2.0), [1, [2, [3]]],
    {"a": 1, 2: "b"}, 1 + 2j,
    S.vyc * 2 + S.Ozc / 3, [S.vx ** -1, sp.Rational(1, 3) * S.kf], sp.Eq(S.vyc, 3),
    sp.Matrix([[1, S.vx], [S.kf, 0]]), sp.atan(S.vyc / S.vx), sp.Float(0.1), sp.pi * S.vx,
    sp.Symbol("my_own_name"), sp.Symbol("x", positive=True), sp.sqrt(S.kf) + sp.exp(-S.vx),
])
def test_answers_come_back_equal(value):
    back = _round_trip(value)
    assert back == value and type(back) is type(value)


def test_arrays_keep_shape_kind_and_values():
    for value in (np.eye(4), np.arange(6).reshape(2, 3), np.array([[1 + 2j]]), np.array(True),
                  np.array([np.nan, np.inf, -np.inf]), np.zeros((1, 4)), np.float64(3.5)):
        back = _round_trip(value)
        assert np.shape(back) == np.shape(value)
        np.testing.assert_array_equal(back, value)
    assert isinstance(_round_trip(np.array(2.0)), np.ndarray)  # a 0-d array stays an array


def test_a_parameter_set_comes_back_as_validated_params():
    params = labkit.load_params().with_trailer_com(0.5)
    back = _round_trip(params)
    assert isinstance(back, labkit.Params) and back == params


def test_what_cannot_travel_is_handed_in_as_unreadable_with_its_type():
    back = _round_trip(object())
    assert isinstance(back, Unreadable) and "object" in back.why
    assert isinstance(_round_trip(np.array(["a", "b"])), Unreadable)
    big = _round_trip(list(range(200_000)))  # over the item budget
    assert isinstance(big, Unreadable) and "more than" in big.why
    deep = []
    for _ in range(100):
        deep = [deep]
    assert isinstance(_round_trip(deep), Unreadable)


def test_saved_files_travel_as_text(tmp_path, monkeypatch):
    from labkit.handin import saved_model

    monkeypatch.chdir(tmp_path)
    missing = _round_trip(saved_model())
    assert isinstance(missing, FileText) and missing.text is None and "no such file" in missing.why
    (tmp_path / missing.name).write_text('{"format": "x"}')
    assert _round_trip(saved_model()).text == '{"format": "x"}'
    # saved="model" hands in the same file under the same name, last, as model=saved_model()
    shown = []
    monkeypatch.setenv(SANDBOX_VARIABLE, "1")
    monkeypatch.setattr("IPython.display.display", lambda obj, raw: shown.append(obj[MIME]))
    hand_in("task6a-estimate-check", v_estimate=20.0, model=saved_model())
    hand_in("task6a-estimate-check", v_estimate=20.0, saved="model")
    assert shown[0] == shown[1] and list(shown[1]["answers"]) == ["v_estimate", "model"]
    with pytest.raises(ValueError, match="saved must be 'equations' or 'model', got 'modle'"):
        hand_in("task6a-estimate-check", v_estimate=20.0, saved="modle")


def test_in_the_sandbox_hand_in_only_shows_the_data(monkeypatch):
    shown = []
    monkeypatch.setenv(SANDBOX_VARIABLE, "1")
    monkeypatch.setattr("IPython.display.display", lambda obj, raw: shown.append(obj))
    hand_in("task1-check", car=[S.vyc, None])
    (bundle,) = shown
    grade_id, answers = decode_payload(bundle[MIME])
    assert grade_id == "task1-check" and answers == {"car": [S.vyc, None]}


def test_outside_the_sandbox_hand_in_judges_with_the_instructor_verdict(monkeypatch):
    monkeypatch.delenv(SANDBOX_VARIABLE, raising=False)
    from tests import reference

    hand_in("task3a-check", Ozt_expr=reference.Ozt)  # right: no error
    with pytest.raises(AssertionError, match="Task 3a"):
        hand_in("task3a-check", Ozt_expr=S.Ozc - S.dGamma)


def test_a_hand_in_declares_the_variant_its_kernel_works_on(monkeypatch, capsys, tmp_path):
    from labkit import variants

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(variants, "_session", None)
    monkeypatch.setenv(SANDBOX_VARIABLE, "1")
    monkeypatch.delenv(variants.SEED_VARIABLE, raising=False)
    shown = []
    monkeypatch.setattr("IPython.display.display", lambda data, raw=False: shown.append(data))
    hand_in("task1-check", car=None)
    assert shown[-1][MIME]["variant"] == {"student": None, "number": 0}  # no variants: Table 1
    monkeypatch.setenv(variants.SEED_VARIABLE, "a course")
    labkit.my_variant("Ann Lee")
    hand_in("task1-check", car=None)
    number = variants.number_for("ann_lee", "a course")
    assert shown[-1][MIME]["variant"] == {"student": "Ann_Lee", "number": number}
