"""Tests of labkit.checks.stability (Task 6a)."""

from __future__ import annotations

import pytest

from labkit import LinearModel
from labkit import symbols as S
from labkit.checks import CheckFailed, check_critical_speed_estimate
from labkit.checks.stability import ESTIMATE_TOLERANCE
from labkit.stability import critical_speed

from . import reference as R


@pytest.fixture(scope="module")
def v_crit(model, params) -> float:
    return critical_speed(model, params).vx


def test_estimates_near_the_critical_speed_pass(model, params, v_crit):
    for delta in (0.0, 0.9 * ESTIMATE_TOLERANCE, -0.9 * ESTIMATE_TOLERANCE):
        result = check_critical_speed_estimate(v_crit + delta, model, params)
        assert result.passed, result.message
        assert result.require() is result


@pytest.mark.parametrize(("delta", "word"), [(-5.0, "too low"), (5.0, "too high")])
def test_estimates_off_say_which_side(model, params, v_crit, delta, word):
    result = check_critical_speed_estimate(v_crit + delta, model, params)
    assert not result.passed and word in result.message
    # the message must not give the answer away
    assert f"{v_crit:.1f}" not in str(result) and f"{v_crit:.0f} " not in result.message
    with pytest.raises(CheckFailed):
        result.require()


def test_km_per_hour_is_recognised(model, params, v_crit):
    result = check_critical_speed_estimate(3.6 * v_crit, model, params)
    assert not result.passed and "km/h" in result.message


@pytest.mark.parametrize(("value", "fragment"), [(None, "no answer"), ("fast", "number"),
                                                 (-3.0, "positive"), (float("nan"), "positive")])
def test_bad_answers(model, params, value, fragment):
    result = check_critical_speed_estimate(value, model, params)
    assert not result.passed and fragment in result.message


def test_a_model_stable_at_all_speeds(model, params):
    # a trailer without mass and tire: the car alone is understeering and never unstable
    light = params.replace(mt=1e-6, It=1e-6, kt=1e-6)
    result = check_critical_speed_estimate(30.0, model, light)
    assert not result.passed and "stable up to" in result.message


def test_a_model_unstable_at_every_speed(params):
    # the trailer tire force with the wrong sign: a real eigenvalue is positive at every speed
    unstable = LinearModel.from_equations([e.xreplace({S.kt: -S.kt}) for e in R.equations()])
    assert critical_speed(unstable, params).vx == 0.0
    for estimate in (0.5, ESTIMATE_TOLERANCE, 30.0):  # near 0 m/s too: there is nothing to read off
        result = check_critical_speed_estimate(estimate, unstable, params)
        assert not result.passed, estimate
        assert "unstable at every speed" in result.message and "notebook 02" in result.message
