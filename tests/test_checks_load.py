"""labkit.checks.load: Tasks 6b and 6c — right answers pass, each recognised slip is named by place
and kind, no message gives the right value, nothing raises."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from labkit import LinearModel, checks
from labkit import symbols as S
from labkit.checks import findings

from . import reference as R


@pytest.fixture(autouse=True)
def first_time():
    findings.forget()


@pytest.fixture(scope="module")
def answers(model, params):
    moved = params.with_trailer_com(0.5)
    heavy = moved.scale_trailer(2.0)
    c6b, c6c = (labkit.critical_speed(model, p) for p in (moved, heavy))
    return {"6b": (moved, c6b), "6c": (heavy, c6c)}


def _secret_free(result, crit):
    text = str(result)
    for digits in (1, 2, 3):
        assert f"{crit.vx:.{digits}f}" not in text, text
        assert f"{crit.kmh:.{digits}f}" not in text, text


def test_right_answers_pass_from_the_students_own_model(model, params, answers):
    (moved, c6b), (heavy, c6c) = answers["6b"], answers["6c"]
    assert (c6b.kind, c6c.kind) == ("divergent", "divergent")
    assert checks.check_load_moved(moved, c6b.vx, c6b.kind, model, params).passed
    assert checks.check_heavier_trailer(heavy, c6c.vx, c6c.kind, model, params).passed
    # read off a plot: within the tolerance; other spellings of the kind
    assert checks.check_load_moved(moved, c6b.vx + 0.9, " Divergence", model, params).passed
    assert checks.check_load_moved(moved, int(round(c6b.vx)), np.str_("diverging"), model,
                                   params).passed
    assert not checks.check_load_moved(moved, c6b.vx + 1.2, c6b.kind, model, params).passed


FOLLOWS = "right for the parameters you built, so {} from this slip alone"


@pytest.mark.parametrize("make, speed_of, kind_of, expected", [
    # the load not moved at all, and the speed and kind of those parameters: one slip, named once
    (lambda p: p, lambda p: p, lambda p: p,
     ["params_05: not what its definition gives (the trailer's CoM has not been moved; v_crit_05 "
      "and kind_05 are " + FOLLOWS.format("they follow")]),
    # l2t set without keeping L_t (the kind is the task's: nothing to say about it)
    (lambda p: p.replace(l2t=0.5), lambda p: p.replace(l2t=0.5), lambda p: p.with_trailer_com(0.5),
     ["params_05: not what its definition gives (l2t is right but l1t was kept, so the trailer got "
      "longer; moving the load keeps L_t = l1t + l2t (Params.with_trailer_com); v_crit_05 is "
      + FOLLOWS.format("it follows")]),
    # moved backwards
    (lambda p: p.with_trailer_com(-0.5), lambda p: p.with_trailer_com(-0.5),
     lambda p: p.with_trailer_com(0.5),
     ["params_05: a sign slip (the CoM was moved towards the back; l2t is positive when the CoM "
      "is ahead of the axle; v_crit_05 is " + FOLLOWS.format("it follows")]),
    # the right parameters, a speed of a slip's: the speed is the one mistake, named as that slip
    (lambda p: p.with_trailer_com(0.5), lambda p: p.replace(l2t=0.5),
     lambda p: p.with_trailer_com(0.5),
     ["v_crit_05: not what its definition gives (this is the critical speed of a longer trailer"]),
    # a longer trailer, its speed, and a kind that is neither the task's nor that of the longer
    # trailer: the speed follows from the parameters, the kind is a mistake of its own
    (lambda p: p.replace(l2t=0.5), lambda p: p.replace(l2t=0.5), lambda p: p,
     ["params_05: not what its definition gives (l2t is right but l1t was kept",
      "kind_05: not what its definition gives (the kind does not match the eigenvalue"]),
])
def test_task6b_slips_are_named(model, params, make, speed_of, kind_of, expected, answers):
    crit_speed = labkit.critical_speed(model, speed_of(params))
    crit_kind = labkit.critical_speed(model, kind_of(params))
    result = checks.check_load_moved(make(params), crit_speed.vx, crit_kind.kind, model, params)
    assert not result.passed
    lines = list(result.details) or [result.message]
    assert len(lines) == len(expected)
    for line, start in zip(lines, expected, strict=True):
        assert line.startswith(start), line
    for name in ("v_crit_05", "kind_05"):  # each answer named once: as a slip, or as following
        assert sum(name in line for line in lines) <= 1, lines
    _secret_free(result, answers["6b"][1])


def test_task6b_units_type_and_missing_answers(model, params, answers):
    moved, crit = answers["6b"]
    kmh = checks.check_load_moved(moved, crit.kmh, crit.kind, model, params)
    assert kmh.message == "v_crit_05: a units slip (it looks like km/h; the speed is asked in m/s)"
    empty = checks.check_load_moved(None, None, None, model, params)
    assert empty.details == ("params_05: no answer yet", "v_crit_05: no answer yet",
                             "kind_05: no answer yet")
    odd = checks.check_load_moved(moved.to_dict(), "37", 1, model, params)
    assert [d.split(":")[1].split(" (")[0].strip() for d in odd.details] == \
        ["the wrong kind of answer"] * 3
    assert "it is text ('37')" in odd.details[1]
    arr = checks.check_load_moved(moved, np.array([crit.vx]), crit, model, params)
    assert "the wrong shape" in arr.details[0] and "it is a CriticalSpeed" not in arr.details[0]
    assert "write the kind as text" in arr.details[1]
    assert "it is a CriticalSpeed result" in checks.check_load_moved(
        moved, crit, crit.kind, model, params).message
    word = checks.check_load_moved(moved, crit.vx, "wobbly", model, params)
    assert word.message.startswith("kind_05: a name that is not in the notation table (unknown "
                                   "kind `wobbly`")
    for result in (kmh, odd, arr, word):
        _secret_free(result, crit)


def test_task6c_slips_are_named(model, params, answers):
    heavy, crit = answers["6c"]
    moved = params.with_trailer_com(0.5)
    mass_only = moved.replace(mt=2 * moved.mt)
    r = checks.check_heavier_trailer(mass_only, crit.vx, crit.kind, model, params)
    assert r.message == "params_heavy: a missing term (the yaw inertia It was not scaled with the mass)"
    r = checks.check_heavier_trailer(heavy, labkit.critical_speed(model, moved).vx, crit.kind,
                                     model, params)
    assert "this is the critical speed of 6b, before the trailer's mass was changed" in r.message
    lighter = moved.scale_trailer(0.5)
    r = checks.check_heavier_trailer(lighter, labkit.critical_speed(model, lighter).vx, crit.kind,
                                     model, params)
    assert r.message.startswith("params_heavy: off by a constant factor (the trailer got "
                                "lighter: the factor multiplies mt and It; v_crit_heavy is right")
    assert not r.details
    # the right parameters, the speed of the lighter trailer: that speed is the mistake
    r = checks.check_heavier_trailer(heavy, labkit.critical_speed(model, lighter).vx, crit.kind,
                                     model, params)
    assert r.message.startswith("v_crit_heavy: off by a constant factor (this is the critical "
                                "speed of a lighter trailer")
    other = heavy.replace(kf=1.1 * heavy.kf, kr=0.9 * heavy.kr)
    r = checks.check_heavier_trailer(other, crit.vx, crit.kind, model, params)
    assert r.message == ("params_heavy: not what its definition gives (kf, kr differ from what "
                         "the task asks (start from params, Table 1))")
    for result in (r,):
        _secret_free(result, crit)


@pytest.mark.parametrize("number", [None, 375])
def test_task6c_the_load_of_6b_forgotten_is_one_slip_named_once(model, params, number):
    """Issue 26's walk (variant 375; Table 1 alike): ``params.scale_trailer(2)`` without the load
    of 6b, with the speed and the kind of those parameters.  The parameters are the mistake; the
    speed and the kind follow from it and are said to, not called mistakes of their own."""
    from labkit import variants

    base = params if number is None else variants.variant(number).params
    load = variants.load_l2t_for(base)
    right = labkit.critical_speed(model, base.with_trailer_com(load).scale_trailer(2.0))
    forgot = base.scale_trailer(2)
    own = labkit.critical_speed(model, forgot)
    assert own.kind != right.kind and abs(own.vx - right.vx) > 1.0  # the case of the issue
    for _ in (1, 2):
        r = checks.check_heavier_trailer(forgot, own.vx, own.kind, model, base)
        assert not r.passed and not r.details, str(r)  # one finding, no second or third line
        assert r.message.startswith("params_heavy: not what its definition gives (the trailer's "
                                    "CoM is over its axle; keep the load of 6b"), r.message
        assert "v_crit_heavy and kind_heavy are " + FOLLOWS.format("they follow") in r.message
        assert "does not match the eigenvalue" not in r.message
        _secret_free(r, right)
        assert right.kind not in str(r) and own.kind not in str(r), str(r)  # no kind word either
    # the task's kind with the speed of those parameters: only the speed follows from them
    r = checks.check_heavier_trailer(forgot, own.vx, right.kind, model, base)
    assert not r.passed and not r.details and "kind_heavy" not in r.message, str(r)
    assert "v_crit_heavy is " + FOLLOWS.format("it follows") in r.message


def test_judged_against_the_students_own_model(params):
    wrong = LinearModel.from_equations([e.xreplace({S.kr: S.kr / 2}) for e in R.equations()])
    moved = params.with_trailer_com(0.5)
    own = labkit.critical_speed(wrong, moved)
    reference = labkit.critical_speed(R.model(), moved)
    assert abs(own.vx - reference.vx) > 1.0  # the wrong model has another critical speed
    assert not checks.check_load_moved(moved, reference.vx, reference.kind, wrong, params).passed
    result = checks.check_load_moved(moved, own.vx, own.kind, wrong, params)
    assert result.passed  # consistent with their own model ...
    assert any("does not pass the Task 4 check" in d for d in result.details)  # ... with a note


def test_never_raises(params, answers):
    moved, crit = answers["6b"]
    assert "got str" in checks.check_load_moved(moved, crit.vx, crit.kind, "model", params).message
    weird = checks.check_load_moved(object(), object(), object(), R.model(), object())
    assert not weird.passed and weird.task.startswith("Task 6b")
