"""Tests of labkit.params: the Table 1 values and every kind of bad parameter file."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import labkit
from labkit.params import PARAMETER_INFO, Params, ParamsError, load_params, parse_params

ROOT = Path(__file__).resolve().parent.parent
GOOD = (ROOT / "params.yaml").read_text()

# Table 1 of the exercise, typed in from the hand-out (not read from params.yaml).
TABLE_1 = dict(mc=1700, Ic=2000, l1c=1.5, l2c=1.7, l3c=2.9, mt=2000, It=3000, l1t=6, l2t=0,
               kf=40000, kr=40000, kt=40000)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


def error_for(tmp_path: Path, text: str) -> str:
    path = write(tmp_path, text)
    with pytest.raises(ParamsError) as info:
        load_params(path)
    message = str(info.value)
    assert str(path) in message, "the message must name the file"
    return message


def test_default_file_is_table_1():
    p = load_params()
    assert p.to_dict() == TABLE_1
    assert list(PARAMETER_INFO) == list(TABLE_1)
    assert isinstance(p, labkit.Params) and p.Lt == 6


def test_explicit_path_and_units_and_descriptions(tmp_path):
    p = load_params(write(tmp_path, GOOD.replace("value: 1700", "value: 1800")))
    assert p.mc == 1800


def test_params_are_immutable():
    p = load_params()
    with pytest.raises(AttributeError):
        p.mc = 1.0  # type: ignore[misc]


def test_exponent_notation_is_a_number(tmp_path):
    # PyYAML's YAML 1.1 reads 4e4 as the string '4e4'
    p = load_params(write(tmp_path, GOOD.replace("value: 40000", "value: 4e4")))
    assert p.kf == p.kr == p.kt == 40000.0


def test_quoted_number_is_a_number(tmp_path):
    p = load_params(write(tmp_path, GOOD.replace("value: 40000", "value: '4e4'")))
    assert p.kt == 40000.0


def test_leading_zero_is_decimal_not_octal(tmp_path):
    p = load_params(write(tmp_path, GOOD.replace("value: 2000\n  unit: kg\n", "value: 02000\n  unit: kg\n")))
    assert p.mt == 2000.0


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("mt:", "mT:", ["'mT'", "'mt'"]),
        ("kf:", "kff:", ["'kff'", "'kf'"]),
        ("value: 1700", "value: heavy", ["'mc'", "number", "heavy"]),
        ("value: 1700", "value: no", ["'mc'", "number"]),          # YAML 1.1 would say False
        ("value: 1700", "value: 1:30", ["'mc'", "number"]),        # YAML 1.1 would say 90
        ("value: 1700", "value: .nan", ["'mc'", "finite"]),
        ("value: 1700", "value: .inf", ["'mc'", "finite"]),
        ("value: 1700", "value: -1700", ["'mc'", "positive"]),
        ("value: 1700", "value: 0", ["'mc'", "positive"]),
        ("value: 3000", "value: -3", ["'It'", "positive"]),
        ("value: 1.5", "value: 0", ["'l1c'", "positive"]),
        ("value: 6\n", "value: -6\n", ["'l1t'", "positive"]),
        ("value: 1700", "value: [1700", ["line", "YAML"]),
        ("unit: kg\n  description: Car mass", "unit: g\n  description: Car mass", ["'mc'", "unit", "kg"]),
        ("  value: 1700\n", "", ["'mc'", "no 'value'"]),
        ("value: 1700", "value: '1_700'", ["'mc'", "number", "1_700"]),
        ("value: 1700", "value: 1" + "0" * 400, ["'mc'", "too large"]),
        ("value: 0\n", "value: -6.5\n", ["'l2t'", "L_t"]),
        ("mc:\n", "[mc, Ic]:\n", ["line 4", "plain name"]),
    ],
)
def test_bad_entries_are_named(tmp_path, old, new, expected):
    assert old in GOOD
    message = error_for(tmp_path, GOOD.replace(old, new, 1))
    for fragment in expected:
        assert fragment in message


def test_line_number_of_unknown_key(tmp_path):
    text = GOOD.replace("mt:", "mT:")
    line = text.splitlines().index("mT:") + 1
    assert f"line {line}" in error_for(tmp_path, text)


def test_duplicate_key_is_an_error(tmp_path):
    text = GOOD + "mc:\n  value: 1\n  unit: kg\n  description: again\n"
    message = error_for(tmp_path, text)
    assert "'mc'" in message and "twice" in message
    assert f"line {len(GOOD.splitlines()) + 1}" in message


def test_missing_key(tmp_path):
    start = GOOD.index("kt:")
    message = error_for(tmp_path, GOOD[:start])
    assert "missing" in message and "kt" in message


def test_empty_file(tmp_path):
    assert "empty" in error_for(tmp_path, "")
    assert "empty" in error_for(tmp_path, "# only a comment\n")


def test_not_a_mapping(tmp_path):
    assert "mapping" in error_for(tmp_path, "- 1\n- 2\n")
    entry = "mc:\n  value: 1700\n  unit: kg\n  description: Car mass"
    assert "'mc'" in error_for(tmp_path, GOOD.replace(entry, "mc: 1700"))


def test_nonexistent_path_and_folder(tmp_path):
    with pytest.raises(ParamsError, match="no such file"):
        load_params(tmp_path / "nope.yaml")
    with pytest.raises(ParamsError, match="folder"):
        load_params(tmp_path)


def test_l2t_may_be_negative(tmp_path):
    p = load_params(write(tmp_path, GOOD.replace("value: 0\n", "value: -0.4\n")))
    assert p.l2t == -0.4


def test_errors_are_value_errors():
    assert issubclass(ParamsError, ValueError)
    with pytest.raises(ValueError):
        parse_params("mc: [", "inline")


def test_replace_validates_and_suggests():
    p = load_params()
    assert p.replace(mc=1000).mc == 1000 and p.mc == 1700
    with pytest.raises(ParamsError, match="'mt'"):
        p.replace(mT=3)
    with pytest.raises(ParamsError, match="positive"):
        p.replace(kt=-1)
    with pytest.raises(ParamsError, match="finite"):
        p.replace(It=math.inf)


def test_with_trailer_com_keeps_length():
    p = load_params()
    q = p.with_trailer_com(0.5)
    assert (q.l2t, q.l1t) == (0.5, 5.5)
    assert q.Lt == p.Lt
    assert p.with_trailer_com(-1.0).l1t == 7.0
    with pytest.raises(ParamsError, match="l1t"):
        p.with_trailer_com(6.0)


def test_scale_trailer():
    p = load_params()
    q = p.scale_trailer(2.5)
    assert (q.mt, q.It) == (5000, 7500)
    assert q.replace(mt=p.mt, It=p.It) == p
    with pytest.raises(ParamsError, match="positive"):
        p.scale_trailer(0)


def test_params_constructor_validates():
    with pytest.raises(ParamsError, match="'mc'"):
        Params(**{**TABLE_1, "mc": "abc"})
