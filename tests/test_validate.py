"""labkit._validate: every helper names the argument, shows the value and says what is accepted."""

from __future__ import annotations

import os
from fractions import Fraction

import numpy as np
import pytest

from labkit import _validate as V


class Custom(ValueError):
    """A module's own error type: the helpers raise it when asked to."""


@pytest.mark.parametrize("value, expected", [
    (3, 3.0), (2.5, 2.5), (np.float32(1.5), 1.5), (np.array(4.0), 4.0), (Fraction(1, 4), 0.25),
    (2 + 0j, 2.0), (np.int64(7), 7.0),
])
def test_real_takes_every_spelling_of_one_number(value, expected):
    assert V.real(value, "x") == expected and isinstance(V.real(value, "x"), float)


@pytest.mark.parametrize("value, words", [
    (None, "x must be a real number, got None"),
    (True, "got True (True/False is not a number"),
    ("3", "got '3'"), (1 + 2j, "x must be real, got the complex number"),
    (np.array([1.0, 2.0]), "one value"), ([3.0], "got list [3.0]"),
    (float("nan"), "x must be finite, got nan"), (np.inf, "finite"), (10**400, "too large"),
    (object(), "x must be a real number"),
])
def test_real_refuses_what_is_not_one_finite_number(value, words):
    with pytest.raises(Custom) as info:
        V.real(value, "x", error=Custom)
    assert words in str(info.value)


def test_positive_in_range_and_road_speed_say_the_range():
    with pytest.raises(ValueError, match=r"dt must be positive \(s\), got 0"):
        V.positive(0.0, "dt", unit="s")
    with pytest.raises(ValueError, match="h must be at least 1e-08 and at most 0.1, got 0.5"):
        V.in_range(0.5, "h", 1e-8, 0.1)
    with pytest.raises(ValueError, match="band must be above 0 and below 1, got 1"):
        V.in_range(1.0, "band", 0.0, 1.0, low_open=True, high_open=True)
    assert V.in_range(0.1, "h", 1e-8, 0.1) == 0.1
    lo, hi = V.SPEED_RANGE
    assert V.road_speed(lo, "vx") == lo and V.road_speed(hi, "vx") == hi
    for bad in (0.0, lo / 2, hi * 1.01, -30.0):
        with pytest.raises(ValueError) as info:
            V.road_speed(bad, "v_max")
        text = str(info.value)
        assert text.startswith("v_max must be") and f"{lo:g} to {hi:g} m/s" in text and f"{bad:g}" in text


def test_real_array_checks_shape_size_and_finiteness():
    np.testing.assert_array_equal(V.real_array([1, 2], "a", shape=(2,)), [1.0, 2.0])
    # numbers numpy keeps as objects (a Fraction, an int beyond int64) are numbers still
    np.testing.assert_array_equal(V.real_array([Fraction(1, 4), 2**70], "a"), [0.25, 2.0**70])
    assert V.real_array(3.0, "a", ndim=1).shape == (1,)
    assert V.real_array(np.ones((2, 4)), "Q", shape=(None, 4)).shape == (2, 4)
    cases = [
        (dict(value=[1, 2, 3], shape=(4,)), "Q must have shape (4,), got shape (3,)"),
        (dict(value=np.ones((2, 3)), ndim=1), "Q must be a 1-D array, got shape (2, 3)"),
        (dict(value=[1.0, np.nan]), "Q must be finite: Q[1] is nan"),
        (dict(value=[], min_size=1), "Q must hold at least 1 value, got 0"),
        (dict(value=np.ones(5), max_size=4), "Q holds 5 values; at most 4 are allowed"),
        (dict(value="big"), "Q must be an array of numbers, got 'big'"),
        (dict(value=[[1, 2], [3]]), "Q must be an array of numbers"),
        (dict(value=[1j, 1]), "Q must be real"),
        (dict(value=[True, False]), "Q must be an array of numbers"),
        (dict(value=[0.5, 10**400]), "Q must be finite, got a number too large for a float"),
        (dict(value=[1.0, None]), "Q must be an array of numbers"),
        (dict(value=[1 + 1e-3j, 2]), "largest |imaginary part| 0.001"),
        # a numpy complex among Python objects keeps its imaginary part (not dropped by astype)
        (dict(value=[np.complex64(1 + 1j), 10**30]), "Q must be real, got complex entries"),
    ]
    for kwargs, words in cases:
        value = kwargs.pop("value")
        with pytest.raises(Custom) as info:
            V.real_array(value, "Q", error=Custom, **kwargs)
        assert words in str(info.value), (value, str(info.value))


def test_speeds_sorted_unique_and_bounded():
    np.testing.assert_array_equal(V.speeds([50, 1, 30, 1], "s", order="sort", unique=True),
                                  [1, 30, 50])
    np.testing.assert_array_equal(V.speeds([50, 1, 30], "s"), [50, 1, 30])      # as given
    np.testing.assert_array_equal(V.speeds([3, 1, 3], "s", unique=True), [3, 1])  # first kept
    assert V.speeds(20.0, "s").tolist() == [20.0]
    with pytest.raises(ValueError, match=r"s must increase.*s\[1\] = 5 is followed by 5"):
        V.speeds([1, 5, 5], "s", order="increasing")
    with pytest.raises(ValueError, match=r"s\[1\] is 0"):
        V.speeds([1, 0], "s")
    with pytest.raises(ValueError, match=r"s\[0\] is nan"):
        V.speeds([np.nan], "s")
    with pytest.raises(ValueError, match="at least 2 different speeds.*got 1"):
        V.speeds([10, 10], "s", order="sort", unique=True, min_size=2)
    with pytest.raises(ValueError, match="at least 1 speed .*got 0"):
        V.speeds([], "s")


def test_interval_choice_and_names():
    assert V.interval((-1, 2), "r") == (-1.0, 2.0)
    with pytest.raises(ValueError, match=r"r must be a pair \(low, high\) with low < high \(m\), "
                                         r"got \(1, -1\)"):
        V.interval((1, -1), "r", unit="m")
    with pytest.raises(ValueError, match=r"r\[1\] must be finite"):
        V.interval((1, np.nan), "r")
    with pytest.raises(ValueError, match="r must be a pair"):
        V.interval(3.0, "r")
    assert V.choice("l2t", "name", ["l2t", "trailer_scale"]) == "l2t"
    with pytest.raises(ValueError, match="did you mean 'trailer_scale'"):
        V.choice("trailer_scal", "name", ["l2t", "trailer_scale"])
    with pytest.raises(ValueError, match=r"did you mean 'DeltaM'\? \(names are case-sensitive\)"):
        V.choice("deltam", "actuator", ["delta_t", "DeltaM"])
    assert V.names("mt", "names", ["mt", "It"]) == ("mt",)          # text is one name
    assert V.names(["It", "mt"], "names", ["mt", "It"]) == ("It", "mt")
    for bad, words in (([], "at least one name"), (["foo"], "names[0] must be one of mt, It, got 'foo'"),
                       (["mt", "mt"], "'mt' more than once"), (3, "a list of names")):
        with pytest.raises(ValueError) as info:
            V.names(bad, "names", ["mt", "It"])
        assert words in str(info.value)


def test_instance_and_at_most():
    with pytest.raises(TypeError, match="model must be a LinearModel, got NoneType None"):
        V.instance(None, "model", int, "a LinearModel")
    assert V.instance(3, "n", int, "a count") == 3
    V.at_most(10, 10, "ten things", "use fewer")
    with pytest.raises(Custom, match="11 things: that is more than the 10 allowed; use fewer"):
        V.at_most(11, 10, "11 things", "use fewer", error=Custom)


def test_describe_never_grows_with_the_input():
    assert V.describe(np.zeros(1000)) == "an array of shape (1000,)"
    assert V.describe(list(range(1000))) == "a list of 1000 items"
    assert len(V.describe("x" * 10_000)) == 60


def test_read_text_file_reads_a_regular_file_and_refuses_the_rest(tmp_path):
    good = tmp_path / "a.yaml"
    good.write_text("mc: 1\n", encoding="utf-8")
    assert V.read_text_file(good, what="parameter file", max_bytes=100, error=Custom) == "mc: 1\n"
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * 101)
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("é".encode("latin-1"))
    link = tmp_path / "zero.yaml"
    link.symlink_to("/dev/zero")
    cases = [(fifo, "is a FIFO (named pipe), not a regular file"),
             (link, "is a character device, not a regular file"),
             (tmp_path, "is a folder, not a parameter file"),
             (tmp_path / "missing.yaml", "missing.yaml: no such file"),
             (big, "101 bytes is far too large for a parameter file (at most 100 bytes)"),
             (latin, "cannot be read as UTF-8 text"),
             (str(tmp_path / "a\0b"), "cannot be read")]
    for path, words in cases:
        with pytest.raises(Custom) as info:
            V.read_text_file(path, what="parameter file", max_bytes=100, error=Custom)
        assert words in str(info.value), (path, str(info.value))
    with pytest.raises(Custom, match="must be a file name"):
        V.read_text_file(3, what="parameter file", max_bytes=100, error=Custom)


def test_a_file_that_reports_no_size_is_still_read_bounded():
    # /proc files report size 0 and can be longer than the limit: at most max_bytes + 1 are read
    with pytest.raises(Custom, match="more than 10 bytes is far too large"):
        V.read_text_file("/proc/self/status", what="parameter file", max_bytes=10, error=Custom)


def test_read_json_file_names_the_file_the_cause_and_the_remedy(tmp_path):
    good = tmp_path / "good.json"
    good.write_text('{"format": 1}', encoding="utf-8")
    assert V.read_json_file(good, what="the pool", advice="remake it", error=Custom) == {"format": 1}
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": ', encoding="utf-8")
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'{"name": "\xe9"}')
    for path in (broken, latin, tmp_path / "missing.json"):
        with pytest.raises(Custom) as info:
            V.read_json_file(path, what="the pool", advice="remake it", error=Custom)
        text = str(info.value)
        assert text.startswith(f"the pool {path} cannot be read (") and text.endswith("; remake it")


# -- issue 24: one costs rule for every grid, sweep and batch -----------------------------------


def _over_limit_calls():
    """One call per limit, each just above it (the costs rule in labkit._validate's docstring)."""
    import labkit
    from labkit import lqr, performance, riccati, studies
    from labkit.widgets import LQRTuner, TrailerExplorer
    from tests import reference

    model, params = reference.model(), labkit.load_params()
    d = lqr.design(model, params, 30.0, "delta_t", [1, 1, 1, 1])
    run = labkit.simulate(params, 25.0, 20.0)
    return {
        "damping_map": lambda: labkit.damping_map(model, params, np.linspace(1, 60, 1001), "l2t",
                                                  np.linspace(-1, 2, 1000)),
        "stability_sweep": lambda: labkit.stability_sweep(model, params, np.linspace(1, 50, 1_000_001)),
        "stability_boundaries": lambda: studies.stability_boundaries(model, params, "l2t",
                                                                     np.linspace(0, 1, 1001)),
        "scheduled": lambda: lqr.closed_loop_sweep(model, params, np.linspace(1, 50, 1001), d,
                                                   scheduled=True),
        "lqr_batch": lambda: riccati.lqr_batch(np.zeros((100_001, 4, 4)), np.zeros((100_001, 4, 1)),
                                               np.eye(4), 1.0),
        "robustness_loops": lambda: performance.robustness_map(model, params, {"a": d, "b": None},
                                                               "l2t", np.zeros(501), [10.0, 20.0]),
        "robustness_points": lambda: performance.robustness_map(model, params, {"a": d}, "l2t",
                                                                np.zeros(1000), np.linspace(1, 50, 1001)),
        "simulate_steps": lambda: labkit.simulate(params, 25.0, 2e4 + 1, dt=1.0),
        "simulate_points": lambda: labkit.simulate(params, 25.0, 10.0, dt=1e-6),
        "animation": lambda: labkit.plots.animate_top_view(run, fps=60, speedup=1),
        "explorer_speeds": lambda: TrailerExplorer(model, params, speeds=np.linspace(1, 80, 5001)),
        "tuner_run": lambda: LQRTuner(model, params, "delta_t", t_end=60.5),
    }


LIMITED = ("animation", "damping_map", "explorer_speeds", "lqr_batch", "robustness_loops",
           "robustness_points", "scheduled", "simulate_points", "simulate_steps",
           "stability_boundaries", "stability_sweep", "tuner_run")


@pytest.fixture(scope="module")
def over_limit():
    calls = _over_limit_calls()
    assert sorted(calls) == sorted(LIMITED)
    return calls


@pytest.mark.parametrize("which", LIMITED)
def test_every_cost_limit_is_refused_in_one_wording_naming_its_constant(over_limit, which):
    """What was asked, '…: that is more than the N allowed (labkit.….MAX_…); remedy', and the
    constant named holds N: a reader can find and read the limit."""
    import importlib
    import re

    with pytest.raises(ValueError) as info:
        over_limit[which]()
    text = str(info.value)
    found = re.search(r"\S: that is more than the (\d+) allowed \((labkit(?:\.\w+)+)\); \S", text)
    assert found, text
    module, _, constant = found.group(2).rpartition(".")
    assert constant.startswith("MAX_")
    assert getattr(importlib.import_module(module), constant) == int(found.group(1))
