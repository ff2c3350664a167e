"""Tests of labkit.checks.stability (Task 6a)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit import LinearModel, stability_sweep
from labkit import symbols as S
from labkit.checks import CheckFailed, check_critical_speed_estimate
from labkit.checks.stability import COURSE_SPEEDS, READING_MARGIN
from labkit.stability import critical_speed

from . import reference as R


@pytest.fixture(scope="module")
def v_crit(model, params) -> float:
    return critical_speed(model, params).vx


@pytest.fixture(scope="module")
def bracket(model, params) -> tuple[float, float]:
    """The speeds of the plot's last dot with every ζ ≥ 0 and its first with a ζ < 0."""
    sweep = stability_sweep(model, params, COURSE_SPEEDS)
    first = int(np.argmax(sweep.min_damping < 0))
    return float(COURSE_SPEEDS[first - 1]), float(COURSE_SPEEDS[first])


def test_the_exact_critical_speed_lies_in_the_plot_bracket(bracket, v_crit):
    assert bracket[0] < v_crit <= bracket[1]


def test_estimates_read_off_the_plot_pass(model, params, bracket, v_crit):
    low, high = bracket
    for v in (v_crit, low, high, low - 0.9 * READING_MARGIN, high + 0.9 * READING_MARGIN,
              round(v_crit), np.float64(v_crit), int(round(v_crit))):
        result = check_critical_speed_estimate(v, model, params)
        assert result.passed, (v, result.message)
        assert result.require() is result


@pytest.mark.parametrize("delta", [-5.0, -1.2 * READING_MARGIN - 0.5, 1.2 * READING_MARGIN + 0.5, 5.0])
def test_estimates_off_do_not_say_which_side(model, params, bracket, delta):
    low, high = bracket
    v = (low if delta < 0 else high) + delta
    result = check_critical_speed_estimate(v, model, params)
    text = str(result)
    assert not result.passed and "not what the plot shows" in text
    for word in ("too low", "too high", "higher", "lower", "above", "below that speed"):
        assert word not in text, word
    # the message must not give the answer away
    assert f"{low:.1f}" not in text and f"{high:.1f}" not in text
    with pytest.raises(CheckFailed):
        result.require()
    # too low and too high read the same, apart from the speed itself
    mirror = (high if delta < 0 else low) - delta
    other = str(check_critical_speed_estimate(mirror, model, params))
    assert text.replace(f"{v:g}", "V") == other.replace(f"{mirror:g}", "V")


def test_km_per_hour_is_recognised(model, params, v_crit):
    result = check_critical_speed_estimate(3.6 * v_crit, model, params)
    assert not result.passed and "units" in result.message and "m/s" in result.message


@pytest.mark.parametrize(("value", "fragment"), [
    (None, "no answer"), ("fast", "text"), ("32", "text"), (b"32", "text"), (True, "True or False"),
    (np.array([31.0, 32.0]), "of values"), ([32.0], "of values"),
    (32 + 0j, "real number"), (-3.0, "positive"), (float("nan"), "positive"), (float("inf"), "positive"),
])
def test_only_numbers_are_accepted(model, params, value, fragment):
    result = check_critical_speed_estimate(value, model, params)
    assert not result.passed and fragment in result.message, result.message


def test_a_model_stable_at_all_speeds(model, params):
    # a trailer without mass and tire: the car alone is understeering and never unstable
    light = params.replace(mt=1e-6, It=1e-6, kt=1e-6)
    result = check_critical_speed_estimate(30.0, model, light)
    assert not result.passed and "no damping ratio drops below zero" in result.message


def test_a_model_unstable_at_every_speed_points_to_the_equations(params):
    # the trailer tire force with the wrong sign: a real eigenvalue is positive at every speed
    unstable = LinearModel.from_equations([e.xreplace({S.kt: -S.kt}) for e in R.equations()])
    assert critical_speed(unstable, params).vx == 0.0
    for estimate in (0.5, READING_MARGIN, 30.0):  # near 0 m/s too: there is nothing to read off
        result = check_critical_speed_estimate(estimate, unstable, params)
        assert not result.passed, estimate
        assert "unstable at every speed" in result.message and "notebook 01" in result.message
        assert "notebook 02" not in result.message


def test_a_model_that_fails_task_4_is_named_even_when_the_reading_is_right(params):
    """With the factor 2 missing the plot has its own crossing; reading it is right, the model not."""
    wrong = LinearModel.from_equations([e.xreplace({S.kf: S.kf / 2, S.kr: S.kr / 2, S.kt: S.kt / 2})
                                        for e in R.equations()])
    v_wrong = critical_speed(wrong, params).vx
    result = check_critical_speed_estimate(v_wrong, wrong, params)
    assert result.passed  # the reading of the plot is right ...
    assert "does not pass the Task 4 check" in str(result)  # ... and the model is named as wrong
    right = check_critical_speed_estimate(critical_speed(R.model(), params).vx, R.model(), params)
    assert "Task 4" not in str(right)


def test_a_near_miss_and_a_far_miss_read_differently_and_both_state_the_margin(model, params,
                                                                                bracket):
    """2 m/s off is a misreading of the right place; 10 m/s off is another place: different words,
    the same stated margin, and still neither says which side."""
    from labkit.checks.stability import NEAR_MISS

    low, high = bracket
    near = str(check_critical_speed_estimate(high + READING_MARGIN + 1.0, model, params))
    far = str(check_critical_speed_estimate(high + 10.0, model, params))
    assert READING_MARGIN + 1.0 <= NEAR_MISS < 10.0
    assert "close, but more than 1 m/s" in near and "far from" not in near
    assert "far from the first damping ratio below zero" in far and "close" not in far
    for text in (near, far):
        assert "within 1 m/s" in text  # the margin is stated
        assert f"{low:.1f}" not in text and f"{high:.1f}" not in text
    ok = check_critical_speed_estimate(high, model, params)
    assert ok.passed and "within 1 m/s" in ok.message
