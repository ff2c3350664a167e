"""Tests of labkit.checks.control: the Task 7 check of an LQR gain."""

from __future__ import annotations

import control
import numpy as np
import pytest

from labkit import checks, lqr
from labkit.checks import findings
from labkit.checks.control import DESIGN_SPEED, SPEED_RANGE


@pytest.fixture(autouse=True)
def first_time():
    findings.forget()   # every test sees first-level messages


GOOD = {"delta_t": [1, 10, 10, 100], "DeltaM": [1e6, 1e7, 1e7, 1e8]}
COLUMN = {"delta_t": 1, "DeltaM": 2}


def _gain(model, params, actuator, Q, vx=DESIGN_SPEED, R=1.0, column=None):
    """What a student computes: control.lqr on their own A and B (as the course's MATLAB lqr)."""
    A, B = model.state_space(params, vx)
    col = COLUMN[actuator] if column is None else column
    K, _, _ = control.lqr(A, B[:, [col]], np.diag(Q), R)
    return K


@pytest.mark.parametrize("actuator", ["delta_t", "DeltaM"])
def test_a_stabilising_lqr_gain_passes(model, params, actuator):
    Q = GOOD[actuator]
    result = checks.check_lqr_gain(_gain(model, params, actuator, Q), Q, model, params, actuator)
    assert result.passed, result
    assert "stable from 1 to 50 m/s" in result.message
    # the check's verdict is the physics: the fixed gain keeps every speed of the range stable
    L = _gain(model, params, actuator, Q)
    for v in np.linspace(*SPEED_RANGE, 50):
        A, B = model.state_space(params, v)
        assert np.linalg.eigvals(A - B[:, [COLUMN[actuator]]] @ L).real.max() < 0
    # Q as a diagonal matrix and L as a flat vector are the same answer
    again = checks.check_lqr_gain(np.ravel(L), np.diag(Q), model, params, actuator)
    assert again.passed, again


def test_a_gain_too_weak_to_matter_is_explained_without_a_Q(model, params):
    Q = [1, 1, 1, 1]   # the course's R = 1 with ΔM in N·m: the controller hardly acts
    result = checks.check_lqr_gain(_gain(model, params, "DeltaM", Q), Q, model, params, "DeltaM")
    assert not result.passed
    text = result.message
    assert "unstable from 31.9 m/s" in text and "too weak" in text and "oscillation" in text
    assert "1e" not in text and "Q =" not in text   # no weights handed over


def test_a_gain_that_loses_stability_at_high_speed_names_the_speed(model, params):
    Q = [1e6, 1e6, 1e6, 1e6]
    L = _gain(model, params, "DeltaM", Q)
    result = checks.check_lqr_gain(L, Q, model, params, "DeltaM")
    crit = lqr.fixed_gain_critical_speed(model, params, lqr.design(model, params, 30.0, "DeltaM", Q), 50)
    assert not result.passed and f"unstable from {crit.vx:.1f} m/s" in result.message
    assert crit.vx > 40   # well above the open-loop critical speed: not the "too weak" message
    assert "too weak" not in result.message


@pytest.mark.parametrize("change, words", [
    (lambda L, m, p: -L, "L: a sign slip"),
    (lambda L, m, p: L.T, "L: the wrong shape (it has shape (4, 1)"),
    (lambda L, m, p: np.vstack([L, L, L]), "3 rows"),
    (lambda L, m, p: L[:, :3], "it has shape (1, 3)"),
    (lambda L, m, p: _gain(m, p, "delta_t", GOOD["delta_t"], column=0), "front steering δf (column 0 of B)"),
    (lambda L, m, p: _gain(m, p, "delta_t", GOOD["delta_t"], R=10.0),
     "the input weight R: another value than the task sets"),
    (lambda L, m, p: _gain(m, p, "delta_t", GOOD["delta_t"], vx=20.0),
     "the design speed: another value than the task sets (L is the LQR gain of your Q at about 20 m/s"),
    (lambda L, m, p: L * 1.01, "not the LQR gain of your Q = diag(1, 10, 10, 100)"),
    (lambda L, m, p: "gain", "array of numbers"),
    (lambda L, m, p: L * (1 + 1j), "complex"),
    (lambda L, m, p: L * np.nan, "not finite"),
])
def test_wrong_gains_get_the_kind_of_mistake(model, params, change, words):
    L = _gain(model, params, "delta_t", GOOD["delta_t"])
    result = checks.check_lqr_gain(change(L, model, params), GOOD["delta_t"], model, params, "delta_t")
    assert not result.passed and words in result.message, result


def test_the_other_actuators_gain_is_named(model, params):
    L = _gain(model, params, "DeltaM", GOOD["delta_t"])
    result = checks.check_lqr_gain(L, GOOD["delta_t"], model, params, "delta_t")
    assert not result.passed and "torque vectoring ΔM (column 2 of B)" in result.message


@pytest.mark.parametrize("Q, words", [
    (None, "no answer yet: set Q"),
    ([1, 2, 3], "four diagonal weights"),
    (np.ones((4, 4)), "entries off the diagonal"),
    ([1, -1, 1, 1], "Q: a sign slip"),
    ("weights", "must be numbers"),
])
def test_bad_Q_is_explained(model, params, Q, words):
    L = _gain(model, params, "delta_t", GOOD["delta_t"])
    result = checks.check_lqr_gain(L, Q, model, params, "delta_t")
    assert not result.passed and words in result.message, result


def test_missing_answers_and_bad_arguments_never_raise(model, params):
    assert "no answer yet: set L" in checks.check_lqr_gain(None, [1, 1, 1, 1], model, params,
                                                           "delta_t").message
    assert "set Q and L" in checks.check_lqr_gain(None, None, model, params, "delta_t").message
    assert "unknown actuator" in checks.check_lqr_gain([1, 1, 1, 1], [1] * 4, model, params,
                                                       "delta_f").message
    assert not checks.check_lqr_gain([1, 1, 1, 1], [1] * 4, model, params, ["x"]).passed
    broken = checks.check_lqr_gain([1, 1, 1, 1], [1] * 4, "not a model", params, "delta_t")
    assert not broken.passed and "could not be analysed" in broken.message


def test_a_pasted_gain_does_not_pass_for_another_model(model, params):
    """The check recomputes from the model it is given: another model's gain fails."""
    from labkit import LinearModel
    from labkit import symbols as S
    from tests import reference

    f = reference.equations()
    # a different physics (not just a recombination of the equations): a spurious Γ moment on the car
    wrong = LinearModel.from_equations([f[0], f[1] + S.kr * S.Gamma, f[2], f[3]])
    Q = GOOD["delta_t"]
    assert checks.check_lqr_gain(_gain(model, params, "delta_t", Q), Q, model, params, "delta_t").passed
    assert not checks.check_lqr_gain(_gain(model, params, "delta_t", Q), Q, wrong, params, "delta_t").passed


def _gain_texts(L):
    """A gain as a message handing it over would print it."""
    return [f"{v:.4g}" for v in np.ravel(L)] + [f"{v:.3g}" for v in np.ravel(L)]


@pytest.mark.parametrize("actuator, Q, change", [
    ("delta_t", GOOD["delta_t"], lambda L: -L),
    ("delta_t", GOOD["delta_t"], lambda L: 1.5 * L),
    ("delta_t", [1, -1, 1, 1], lambda L: L),
    ("DeltaM", [1, 1, 1, 1], lambda L: L),
    ("DeltaM", [1e6] * 4, lambda L: L),
])
def test_no_message_hands_over_a_gain_or_weights(model, params, actuator, Q, change):
    """Neither level of a message prints the right gain, a corrected sign or a weight to use."""
    Q_ok = np.abs(Q)
    right = _gain(model, params, actuator, GOOD[actuator])
    L = change(_gain(model, params, actuator, Q_ok))
    for _ in (1, 2):
        text = str(checks.check_lqr_gain(L, Q, model, params, actuator))
        assert "✗" in text
        leaked = [t for t in _gain_texts(right) + ["1e+0", "1e6", "1e7", "1e8", "should be",
                                                   "must be positive", "use Q", "try Q"]
                  if t in text]
        assert not leaked, f"{leaked}:\n{text}"


@pytest.mark.parametrize("actuator, Q", [("delta_t", GOOD["delta_t"]),
                                         ("DeltaM", [1e-6, 1e-5, 1e-5, 1e-4])])
@pytest.mark.parametrize("R", [1e-6, 0.5, 3e3])
def test_a_gain_designed_with_another_R_is_named_as_the_input_weight(model, params, actuator, Q, R):
    """R = 1e-6 instead of R = 1 is the input weight, not "not computed from your own model":
    the search finds any R, not only decades (0.5, 3e3)."""
    L = _gain(model, params, actuator, Q, R=R)
    result = checks.check_lqr_gain(L, Q, model, params, actuator)
    assert not result.passed
    assert result.message.startswith("the input weight R: another value than the task sets"), result
    assert f"R = {R:.3g}" in result.message  # the student's own R, so they recognise it
    assert "not computed from your own model" not in str(result)


def _wrong(change):
    from labkit import LinearModel
    from labkit import symbols as S
    from tests import reference

    return LinearModel.from_equations([e.xreplace(change(S)) for e in reference.equations()])


def test_a_gain_of_a_model_that_fails_task_4_carries_the_wrong_model_note(params):
    """As 6b/6c: a gain that is right for a wrong model passes, with the note; so does a failure."""
    halved = _wrong(lambda S: {S.kf: S.kf / 2, S.kr: S.kr / 2, S.kt: S.kt / 2})  # factor 2 missing
    Q = GOOD["delta_t"]
    result = checks.check_lqr_gain(_gain(halved, params, "delta_t", Q), Q, halved, params, "delta_t")
    assert result.passed
    assert any("does not pass the Task 4 check" in d for d in result.details), result
    wrong_gain = checks.check_lqr_gain(1.5 * _gain(halved, params, "delta_t", Q), Q, halved, params,
                                       "delta_t")
    assert not wrong_gain.passed and "Task 4 check" in str(wrong_gain)


def test_right_model_gets_no_wrong_model_note(model, params):
    for actuator in ("delta_t", "DeltaM"):
        Q = GOOD[actuator]
        result = checks.check_lqr_gain(_gain(model, params, actuator, Q), Q, model, params, actuator)
        assert result.passed and not result.details, result


def test_unstable_below_the_range_on_a_wrong_model_points_at_the_model(params):
    """The trailer tire force with the wrong sign: unstable at every speed, control or not.  The
    message must not send the student to the highest speeds or the weights."""
    unstable = _wrong(lambda S: {S.kt: -S.kt})
    Q = GOOD["delta_t"]
    result = checks.check_lqr_gain(_gain(unstable, params, "delta_t", Q), Q, unstable, params,
                                   "delta_t")
    text = str(result)
    assert not result.passed
    assert "unstable already at the slowest speeds, below 1 m/s" in result.message
    assert "without control too" in result.message and "model is the likelier cause" in text
    assert "highest speeds" not in text and "weights decide" not in text
    assert "does not pass the Task 4 check" in result.details[-1]


def test_a_fixed_gain_losing_stability_inside_the_range_names_where_to_look(model, params):
    Q = [1e6, 1e6, 1e6, 1e6]
    L = _gain(model, params, "DeltaM", Q)
    result = checks.check_lqr_gain(L, Q, model, params, "DeltaM")
    crit = lqr.fixed_gain_critical_speed(model, params, lqr.design(model, params, 30.0, "DeltaM", Q), 50)
    assert f"around {crit.vx:.0f} m/s" in result.message
    assert "highest speeds" not in result.message and not result.details
