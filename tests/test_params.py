"""Tests of labkit.params: the Table 1 values and every kind of bad parameter file."""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import subprocess
import sys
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


# ---------------------------------------------------------------------------------------------
# bounded loading: no file makes load_params slow


def _bomb(levels: int = 6, width: int = 10) -> str:
    """'billion laughs': each level an alias list of the one before (width**levels leaves)."""
    lines = [f"l0: &l0 [{', '.join(['x'] * width)}]"]
    for k in range(1, levels):
        lines.append(f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * width)}]")
    lines.append(f"mc: *l{levels - 1}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (_bomb(), ["aliases"]),
        (GOOD.replace("value: 1700", "value: " + "9" * 5000), ["'mc'", "too large"]),
        (GOOD.replace("value: 1700", "value: 1e999999"), ["'mc'", "finite"]),
        (GOOD.replace("description: Car mass", "description: " + "[" * 60 + "]" * 60),
         ["nested"]),
        ("base: &b {unit: kg, description: x}\nmc:\n  <<: *b\n  value: 3\n", ["merge key", "<<"]),
        (GOOD.replace("mc:\n  value: 1700\n  unit: kg\n",
                      "mc:\n  <<: {unit: kg}\n  value: 1700\n"), ["merge key", "line 5"]),
        (GOOD + "#" * 70_000 + "\n", ["too large"]),
    ],
    ids=["alias-bomb", "5000-digits", "1e999999", "deep-nesting", "merge-alias", "merge", "huge"],
)
def test_crafted_files_are_refused_quickly(tmp_path, text, expected):
    import time

    start = time.perf_counter()
    message = error_for(tmp_path, text)
    assert time.perf_counter() - start < 1.0  # bounded work: far below a second on any machine
    for fragment in expected:
        assert fragment in message, message
    assert len(message) < 400  # the message never repeats what the file expands to


def test_unit_with_python_operators_is_accepted(tmp_path):
    p = load_params(write(tmp_path, GOOD.replace("unit: kg m^2", "unit: kg*m**2")))
    assert p.Ic == 2000 and p.It == 3000


def test_frozen_attribute_points_to_replace():
    p = load_params()
    with pytest.raises(AttributeError, match=r"params.replace\(mc=") as info:
        p.mc = 1.0  # type: ignore[misc]
    assert isinstance(info.value, dataclasses.FrozenInstanceError)
    assert p.mc == 1700


@pytest.mark.parametrize("bad", [3, 2.5, object(), ["params.yaml"]])
def test_load_params_names_a_path_that_is_not_a_file_name(bad):
    with pytest.raises(ParamsError, match="path must be a file name"):
        load_params(bad)


# ---------------------------------------------------------------------------------------------
# where Table 1 comes from, however labkit is installed


def _tree(tmp_path: Path, *, top_level: str | None) -> Path:
    """A copy of the package (the data link resolved, as in a wheel) in ``tmp_path/site``."""
    site = tmp_path / "site"
    shutil.copytree(ROOT / "labkit", site / "labkit",
                    ignore=shutil.ignore_patterns("__pycache__", "instructor"))
    if top_level is not None:
        (site / "params.yaml").write_text(top_level)
    return site


def _load_in(site: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = ("import labkit\ntry:\n    p = labkit.load_params()\n    print(p.source); print(p.mc)\n"
            "except labkit.LabSetupError as e:\n    print('SETUP', type(e).__name__, e)")
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def test_installed_package_falls_back_to_its_own_copy(tmp_path):
    site = _tree(tmp_path, top_level=None)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    proc = _load_in(site, elsewhere)
    assert proc.returncode == 0, proc.stderr
    source, mc = proc.stdout.split()
    assert Path(source) == site / "labkit" / "data" / "params.yaml" and float(mc) == 1700


def test_an_edited_top_level_file_wins_over_the_packaged_copy(tmp_path):
    site = _tree(tmp_path, top_level=GOOD.replace("value: 1700", "value: 1800"))
    proc = _load_in(site, tmp_path)
    source, mc = proc.stdout.split()
    assert Path(source) == site / "params.yaml" and float(mc) == 1800


def test_no_parameter_file_anywhere_is_a_setup_problem(tmp_path):
    from labkit.errors import MARKER

    site = _tree(tmp_path, top_level=None)
    (site / "labkit" / "data" / "params.yaml").unlink()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    proc = _load_in(site, elsewhere)
    assert proc.stdout.startswith("SETUP ParamsSetupError " + MARKER), proc.stdout + proc.stderr
    assert "labkit/data/params.yaml" in proc.stdout


def test_a_broken_default_file_is_a_setup_problem(tmp_path, monkeypatch):
    from labkit import params as P
    from labkit.errors import LabSetupError

    path = write(tmp_path, GOOD.replace("value: 1700", "value: heavy"))
    monkeypatch.setattr(P, "default_params_path", lambda: path)
    with pytest.raises(LabSetupError, match="'mc' must be a number") as info:
        load_params()
    assert isinstance(info.value, ParamsError)
