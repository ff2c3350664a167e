"""labkit.checks: right answers in any correct form pass, and each kind of mistake is named.

Student answers are built here the way a student would build them: from the reference's
building blocks (``tests/reference.py``), assembled by :func:`assemble` below, which is written
independently of ``reference.equations()`` and can eliminate the hitch force in two ways.  A
mistake is put into a building block before assembling, so the checks must recognise it after
the student's own algebra, not in one fixed form.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp

from labkit import checks, load_params
from labkit import symbols as S
from labkit.checks import CheckFailed, CheckResult, equation_terms, findings, linear_system

from . import reference as R

FLIP = {S.Gamma: -S.Gamma, S.dGamma: -S.dGamma, S.dGamma_dot: -S.dGamma_dot,
        S.Gamma_dot: -S.Gamma_dot}
# the course's published test-point derivative (course-facts.md), not computed by labkit
DX_CORRECT_COURSE = [-72.5829, -396.7133, 396.6950, 1.0000]


@pytest.fixture(autouse=True)
def first_time():
    """Every test sees each mistake for the first time (messages at level 1)."""
    findings.forget()


def said(mistake: str) -> str:
    """What a Task 4 message says about a recognised mistake the first time it is made."""
    return equation_terms._MISTAKES[mistake].text()


def assemble(car=None, trailer=None, Ozt=None, vyt_dot=None, slips=None, tire=2, eliminate="lateral"):
    """Task 4 the student's way: eliminate the hitch force from one trailer balance."""
    car = R.car if car is None else car
    trailer = R.trailer if trailer is None else trailer
    Ozt = R.Ozt if Ozt is None else Ozt
    vyt_dot = R.vyt_dot if vyt_dot is None else vyt_dot
    slips = [R.alpha_f, R.alpha_r, R.alpha_t] if slips is None else slips
    kin = {S.Ozt: Ozt, S.Ozt_dot: S.Ozc_dot + S.dGamma_dot, S.vyt_dot: vyt_dot}
    lateral, yaw = (e.subs(kin) for e in trailer)
    use, other = (lateral, yaw) if eliminate == "lateral" else (yaw, lateral)
    Fyht = sp.solve(use, S.Fyht)[0]
    tires = {S.Fyf: tire * S.kf * S.alpha_f, S.Fyr: tire * S.kr * S.alpha_r,
             S.Fyt: tire * S.kt * S.alpha_t}
    angles = dict(zip((S.alpha_f, S.alpha_r, S.alpha_t), slips, strict=True))
    f = [e.subs({S.Fyhc: -Fyht, S.Fyht: Fyht}).subs(tires).subs(angles)
         for e in (car[0], car[1], other)]
    return [sp.expand(e) for e in f] + [S.dGamma - S.Gamma_dot]


def failed(result: CheckResult, *words: str) -> str:
    """Assert a failed check whose full text mentions every word; return the text."""
    assert isinstance(result, CheckResult)
    text = str(result)
    assert not result.passed, text
    for w in words:
        assert w in text, f"{w!r} not in:\n{text}"
    return text


def fine_part(text: str) -> str:
    """The list of equations a Task 4 message calls fine: '(f_3 and f_4 are fine)'."""
    found = re.search(r"\(([^()]*) (?:is|are) fine\)", text.split("\n")[0])
    return found.group(1) if found else ""


# ---------------------------------------------------------------------------------------------
# Task 1 and Task 2


@pytest.mark.parametrize("answer", [
    R.car,
    [R.car[1], R.car[0]],                                       # reordered
    [-3 * R.car[0], R.car[1] / S.Ic],                           # scaled, also by a parameter
    [R.car[0] + S.l1c * R.car[1], R.car[1]],                    # combined
    [sp.Eq(S.mc * (S.vyc_dot + S.vx * S.Ozc), S.Fyf + S.Fyr + S.Fyhc), 0.5 * R.car[1]],
    tuple(R.car),
])
def test_car_equations_accepts_every_correct_form(answer):
    result = checks.check_car_equations(answer)
    assert result.passed, str(result)


def test_car_equations_missing_rotation_term_names_the_equation_and_where_the_term_comes_from():
    text = failed(checks.check_car_equations([R.car[0] - S.mc * S.vx * S.Ozc, R.car[1]]),
                  "equation 1", "lateral", "a missing term", "frame turns", "equation 2 is right")
    assert "yaw moment balance): " not in text and "v_x Ω_zc" not in text
    assert "Ozc" not in text  # the student did not write that term: its variable is not named


def test_car_equations_missing_speed_factor_is_a_units_slip():
    """m_c Ω_zc without v_x: the term is there, its units are not those of an acceleration."""
    text = failed(checks.check_car_equations([R.car[0] - S.mc * S.vx * S.Ozc + S.mc * S.Ozc,
                                              R.car[1]]),
                  "equation 1 is not right yet (a units slip)", "units", "the term in Ozc")
    assert "frame turns" not in text and "vx Ozc" not in text


def test_car_equations_wrong_hitch_moment_sign():
    wrong = [R.car[0], R.car[1] - 2 * S.l3c * S.Fyhc]
    first = failed(checks.check_car_equations(wrong), "equation 2", "yaw moment balance", "sign slip")
    assert "Fyhc" not in first  # a sign slip is not located to its term the first time
    again = failed(checks.check_car_equations(wrong), "sign slip", "Fyhc", "lever arm")  # the same again
    assert "l3c" not in again and "behind" not in again  # where and what kind, not which arm (issue 26)


def test_car_equations_swapped_lever_arms_flag_both_axle_forces():
    swapped = R.car[1].subs({S.l1c: S.l2c, S.l2c: S.l1c}, simultaneous=True)
    failed(checks.check_car_equations([R.car[0], swapped]), "equation 2", "Fyf, Fyr")


def test_car_equations_mistake_in_combined_equations_is_still_found():
    wrong = R.car[0] - S.mc * S.vx * S.Ozc
    failed(checks.check_car_equations([wrong + R.car[1], R.car[1]]), "mix", "a missing term",
           "frame turns")


@pytest.mark.parametrize("answer, words", [
    (None, ["no answer yet"]),
    ([R.car[0]], ["two equations", "got 1"]),
    (R.car[0], ["list of two"]),
    ("mc*vyc_dot", ["list of two"]),
    ([R.car[0], R.car[1] + S.kf * S.alpha_f], ["kf", "Task 4"]),
    ([R.car[0] + S.Fyht, R.car[1]], ["Fyht", "only through Fyhc"]),
    ([R.car[0] + sp.Symbol("Fyf"), R.car[1]], ["Fyf", "labkit.symbols"]),
    ([R.car[0] + sp.Symbol("Fyff"), R.car[1]], ["unknown name `Fyff`; did you mean `Fyf`?"]),
    ([R.car[0] + S.Ozc**2, R.car[1]], ["not linear"]),
    ([R.car[0] + 7, R.car[1]], ["a term without"]),
    ([S.mc * S.vyc_dot == 0, R.car[1]], ["truth value"]),
    ([R.car[0], R.car[0]], ["neither equation contains Ozc_dot"]),
])
def test_car_equations_bad_input_gives_a_message(answer, words):
    failed(checks.check_car_equations(answer), *words)


def test_trailer_equations():
    assert checks.check_trailer_equations(R.trailer).passed
    assert checks.check_trailer_equations([5 * R.trailer[1], R.trailer[0] - R.trailer[1]]).passed
    failed(checks.check_trailer_equations([R.trailer[0], R.trailer[1] - 2 * S.l2t * S.Fyt]),
           "equation 2", "sign slip")
    arm = failed(checks.check_trailer_equations([R.trailer[0], R.trailer[1] + 3 * S.l2t * S.Fyt]),
                 "equation 2", "Fyt", "lever arm", "do not fit")
    assert "l2t" not in arm and "behind" not in arm  # the pointer does not name the arm (issue 26)
    failed(checks.check_trailer_equations([R.trailer[0] - S.mt * S.vx * S.Ozt, R.trailer[1]]),
           "equation 1", "frame turns", "a missing term")
    failed(checks.check_trailer_equations([R.trailer[0] + S.Fyhc, R.trailer[1]]), "Fyht")


# ---------------------------------------------------------------------------------------------
# Task 3


def test_trailer_yaw_rate():
    assert checks.check_trailer_yaw_rate(R.Ozt).passed
    assert checks.check_trailer_yaw_rate(sp.Eq(S.dGamma + S.Ozc, 0).lhs).passed
    failed(checks.check_trailer_yaw_rate(S.Ozc - S.dGamma), "sign convention", "ψ_t − ψ_c")
    failed(checks.check_trailer_yaw_rate(S.Ozc + 2 * S.dGamma), "dGamma")
    failed(checks.check_trailer_yaw_rate(None), "no answer yet")
    failed(checks.check_trailer_yaw_rate(S.Ozt), "Ozt", "express it")


def test_trailer_acceleration():
    assert checks.check_trailer_acceleration(R.vyt_dot).passed
    text = failed(checks.check_trailer_acceleration(R.vyt_dot + S.vx * S.dGamma),
                  "a missing term", "trailer's axes")
    assert "dGamma" not in text and "the term in" not in text
    failed(checks.check_trailer_acceleration(R.vyt_dot.xreplace(FLIP)), "sign convention")
    failed(checks.check_trailer_acceleration(R.vyt_dot + S.l3c * S.Ozc_dot), "Ozc_dot")


def test_trailer_acceleration_frame_term_says_what_is_wrong_with_it():
    """A missing, a flipped and a wrong frame-change term get their own messages."""
    frame_term = R.vyt_dot - R.vyt_dot.subs(S.dGamma, 0)  # the reference's term in dGamma
    missing = failed(checks.check_trailer_acceleration(R.vyt_dot - frame_term),
                     "a missing term", "trailer's axes", "Γ = 0")
    assert "dGamma" not in missing
    flipped = failed(checks.check_trailer_acceleration(R.vyt_dot - 2 * frame_term), "sign slip")
    assert "dGamma" not in flipped  # a sign slip is located to its term only on a repeat
    again = failed(checks.check_trailer_acceleration(R.vyt_dot - 2 * frame_term),
                   "sign slip", "dGamma", "Γ > 0")
    other = failed(checks.check_trailer_acceleration(R.vyt_dot + frame_term), "dGamma", "do not fit")
    assert len({missing, flipped, again, other}) == 4
    for text in (missing, flipped, again, other):
        assert "hint" not in text  # notebook 01 has no "hint about the two frames"
        assert sp.sstr(frame_term) not in text and sp.sstr(-frame_term) not in text


def test_slip_angles():
    right = [R.alpha_f, R.alpha_r, R.alpha_t]
    assert checks.check_slip_angles(right).passed
    assert checks.check_slip_angles([sp.together(a) for a in right]).passed
    failed(checks.check_slip_angles([-R.alpha_f, R.alpha_r, R.alpha_t]),
           "α_f", "sign slip", "α_r, α_t are right")
    failed(checks.check_slip_angles([R.alpha_f, R.alpha_r, R.alpha_t - S.Gamma]), "α_t",
           "a missing term", "turned by the hitch angle")
    # −Γ in α_t (the reference has +Γ... or the other way): a sign problem, called so
    gamma_term = R.alpha_t - R.alpha_t.subs(S.Gamma, 0)
    text = failed(checks.check_slip_angles([R.alpha_f, R.alpha_r, R.alpha_t - 2 * gamma_term]),
                  "α_t", "sign slip")
    assert "gives a term" not in text and "Gamma" not in text
    failed(checks.check_slip_angles([R.alpha_f, R.alpha_r, R.alpha_t.xreplace(FLIP)]),
           "α_t", "sign convention")
    failed(checks.check_slip_angles([R.alpha_f, R.alpha_r, sp.atan(R.alpha_t)]),
           "not linear", "arctan")
    failed(checks.check_slip_angles(right[:2]), "expected 3")
    failed(checks.check_slip_angles([R.alpha_f, R.alpha_r, R.alpha_t + S.Fyt]), "no forces")


# ---------------------------------------------------------------------------------------------
# Task 4


def test_student_assembly_matches_reference():
    """The test's own assembly agrees with the reference (otherwise the tests below prove nothing)."""
    params = load_params()
    from labkit import LinearModel

    A1, B1 = LinearModel.from_equations(assemble()).state_space(params, 17.0)
    A2, B2 = R.model().state_space(params, 17.0)
    np.testing.assert_allclose(A1, A2, rtol=1e-12, atol=1e-12)  # same algebra, rounding only
    np.testing.assert_allclose(B1, B2, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("f", [
    R.equations(),
    assemble(),
    assemble(eliminate="yaw"),                                  # hitch force from the yaw balance
    [e * 3 for e in reversed(R.equations())],                   # reordered and scaled
    [R.equations()[0] + S.vx * R.equations()[2], *R.equations()[1:]],   # combined, speed factor
    [sp.Eq(e, 0) for e in R.equations()],
    [sp.nsimplify(e) * 1.0 for e in R.equations()],             # floats
    sp.Matrix(R.equations()),
], ids=["reference", "assembled", "eliminated-by-yaw", "reordered-scaled", "combined", "Eq",
        "floats", "Matrix"])
def test_linear_system_accepts_every_correct_formulation(f):
    result = checks.check_linear_system(f)
    assert result.passed, str(result)


MISTAKE_CASES = {
    "car_vx_omega": dict(car=[R.car[0] - S.mc * S.vx * S.Ozc, R.car[1]]),
    "trailer_vx_omega": dict(trailer=[R.trailer[0] - S.mt * S.vx * S.Ozt, R.trailer[1]]),
    "car_hitch_moment_missing": dict(car=[R.car[0], R.car[1] - S.l3c * S.Fyhc]),
    "car_hitch_moment_sign": dict(car=[R.car[0], R.car[1] - 2 * S.l3c * S.Fyhc]),
    "trailer_hitch_moment_sign": dict(trailer=[R.trailer[0], R.trailer[1] + 2 * S.l1t * S.Fyht]),
    "hitch_force_sign": dict(car=[e.subs(S.Fyhc, -S.Fyhc) for e in R.car]),
    "car_lever_swap_moment": dict(car=[R.car[0], R.car[1].subs({S.l1c: S.l2c, S.l2c: S.l1c},
                                                               simultaneous=True)]),
    "trailer_frame_term": dict(vyt_dot=R.vyt_dot + S.vx * S.dGamma),
    "trailer_slip_gamma": dict(slips=[R.alpha_f, R.alpha_r, R.alpha_t - S.Gamma]),
    "delta_t_sign": dict(slips=[R.alpha_f, R.alpha_r, R.alpha_t.subs(S.delta_t, -S.delta_t)]),
    "deltaM_sign": dict(car=[R.car[0], R.car[1] + 2 * S.DeltaM]),
    "factor2_all": dict(tire=1),
    "l2t_sign": dict(trailer=[R.trailer[0], R.trailer[1].subs(S.l2t, -S.l2t)],
                     slips=[R.alpha_f, R.alpha_r, R.alpha_t.subs(S.l2t, -S.l2t)]),
    "l1c_l2c_swap": dict(car=[R.car[0], R.car[1].subs({S.l1c: S.l2c, S.l2c: S.l1c}, simultaneous=True)],
                         slips=[R.alpha_f.subs(S.l1c, S.l2c), R.alpha_r.subs(S.l2c, S.l1c), R.alpha_t]),
}


@pytest.mark.parametrize("eliminate", ["lateral", "yaw"])
@pytest.mark.parametrize("mistake", sorted(MISTAKE_CASES))
def test_linear_system_names_the_mistake(mistake, eliminate):
    f = assemble(**MISTAKE_CASES[mistake], eliminate=eliminate)
    text = failed(checks.check_linear_system(f), said(mistake))
    assert "f_4" in fine_part(text)  # the kinematic equation is never blamed


@pytest.mark.parametrize("factor, key", [({S.kf: S.kf / 2}, "factor2_front"),
                                         ({S.kr: S.kr / 2}, "factor2_rear"),
                                         ({S.kt: S.kt / 2}, "factor2_trailer")])
def test_linear_system_missing_factor_two_on_one_axle(factor, key):
    f = [e.xreplace(factor) for e in R.equations()]
    failed(checks.check_linear_system(f), said(key))


def test_linear_system_flipped_hitch_angle_convention():
    f = [e.xreplace(FLIP) for e in assemble()]
    text = failed(checks.check_linear_system(f), said("gamma_flip"))
    assert "f_4" in fine_part(text)  # 0 = Γ̇ − dΓ/dt reads the same either way
    # only one equation written with the other convention: that one is named
    mixed = [e.xreplace(FLIP) if i == 2 else e for i, e in enumerate(R.equations())]
    failed(checks.check_linear_system(mixed), "f_3 does not hold", said("gamma_flip"))


def test_linear_system_points_at_the_wrong_term():
    f = R.equations()
    text = failed(checks.check_linear_system([f[0], f[1] + 3 * S.kt * S.Gamma, f[2], f[3]]),
                  "f_2 does not hold", "Gamma", "f_1, f_3 and f_4 are fine")
    assert "Ozc" not in text.split("f_2:")[1]
    text = failed(checks.check_linear_system([f[0], f[1], f[2], S.Ozc - S.Gamma_dot]), "f_4",
                  "its term in Ozc", "a term is not there at all")
    assert "dGamma" not in text.split("f_4:")[1]  # the term the student did not write is not named
    # a wrong derivative coefficient is found even though the check pivots on derivatives
    failed(checks.check_linear_system([f[0] + S.mt * S.dGamma_dot, *f[1:]]), "f_1", "dGamma_dot")


def test_linear_system_does_not_print_the_answer():
    text = str(checks.check_linear_system(assemble(tire=1)))
    for expr in R.equations():
        for term in sp.Add.make_args(expr):
            assert sp.sstr(term) not in text


@pytest.mark.parametrize("f, words", [
    (None, ["no answer yet"]),
    (R.equations()[:3], ["four equations", "got 3"]),
    ([*R.equations(), S.Ozc], ["four equations", "got 5"]),
    ("f1, f2", ["list of four"]),
    (42, ["list of four"]),
    ([R.equations()[0] * S.Gamma, *R.equations()[1:]], ["f_1", "not linear"]),
    ([R.equations()[0] + S.Fyhc, *R.equations()[1:]], ["Fyhc", "hitch force", "eliminate"]),
    ([R.equations()[0] + S.Fyt, *R.equations()[1:]], ["Fyt", "tire model"]),
    ([R.equations()[0] + S.alpha_t, *R.equations()[1:]], ["alpha_t", "Task 3c"]),
    ([R.equations()[0] + sp.Symbol("vyc"), *R.equations()[1:]], ["vyc", "labkit.symbols"]),
    ([R.equations()[0] + sp.Symbol("Ozcc") * S.Ozc, *R.equations()[1:]], ["Ozcc", "did you mean"]),
    ([R.equations()[0], R.equations()[0], *R.equations()[2:]], ["M is singular"]),
    ([R.equations()[0] + 1, *R.equations()[1:]], ["a term without"]),
    ([R.equations()[0] / 0, *R.equations()[1:]], ["infinite"]),
    ([sp.Function("g")(S.Ozc), *R.equations()[1:]], ["undefined function"]),
    ([None, *R.equations()[1:]], ["f_1 is None"]),
])
def test_linear_system_bad_input_gives_a_message_not_a_traceback(f, words):
    failed(checks.check_linear_system(f), "Task 4", *words)


TABLE1_SINGULAR = {  # (the student's f from the reference's, words the message must hold)
    "times-l2t": (lambda f: [f[0], f[1], S.l2t * f[2], f[3]],
                  ["f_3 vanishes when l2t = 0", "Table 1", "multiplied by l2t"]),
    "times-l2t-expanded": (lambda f: [sp.expand(S.l2t * f[0]), *f[1:]],
                           ["f_1 vanishes when l2t = 0", "multiplied by l2t"]),
    "over-l2t": (lambda f: [f[0], f[1], f[2] / S.l2t, f[3]], ["f_3 divides by l2t", "Table 1"]),
    # l2t f_3 + f_1 is a true equation, but it is f_1 again at l2t = 0
    "combined": (lambda f: [f[0], f[1], S.l2t * f[2] + f[0], f[3]],
                 ["M is singular at the Table 1 values", "l2t = 0"]),
}


@pytest.mark.parametrize("permissive", [False, True], ids=["from_equations-refuses", "permissive"])
@pytest.mark.parametrize("case", sorted(TABLE1_SINGULAR))
def test_linear_system_singular_at_table1_fails_with_its_own_message(case, permissive, monkeypatch,
                                                                     tmp_path):
    """No fingerprint point has l2t = 0, but Table 1 does: M must be regular there.

    The message is the check's own whether or not LinearModel.from_equations refuses the model
    (``permissive``: a from_equations without its own l2t = 0 test).
    """
    import labkit.linear_model as lm
    from labkit import saved_work

    if permissive:
        monkeypatch.setattr(lm, "_check_zero_l2t", lambda *args: None, raising=False)
    make, words = TABLE1_SINGULAR[case]
    text = failed(checks.check_linear_system(make(R.equations())), "Task 4", *words)
    assert "could not be analysed" not in text
    with pytest.raises(CheckFailed, match="nothing saved"):  # nor is it saved for notebook 02
        saved_work.save_equations(make(R.equations()), tmp_path)
    assert not list(tmp_path.iterdir())


def test_linear_system_turns_a_model_error_into_a_failed_check(monkeypatch):
    from labkit import LinearModel, ModelError

    def refuse(cls, f):
        raise ModelError("refused for a reason of its own")

    monkeypatch.setattr(LinearModel, "from_equations", classmethod(refuse))
    failed(checks.check_linear_system(R.equations()), "Task 4", "refused for a reason of its own")
    # the Table 1 test runs first and gives the task's own message
    singular = TABLE1_SINGULAR["times-l2t"][0](R.equations())
    failed(checks.check_linear_system(singular), "f_3 vanishes when l2t = 0")


# ---------------------------------------------------------------------------------------------
# Task 5


def test_test_point_data_is_the_course_vector():
    tp = checks.test_point()
    assert tp.vx == 1.0
    np.testing.assert_array_equal(tp.x, [1, 2, 1, 4])
    np.testing.assert_array_equal(tp.u, [0.1, 0.2, 1000])
    np.testing.assert_array_equal(tp.dx_correct, DX_CORRECT_COURSE)  # stored rounded to 4 decimals


def _dx(f):
    """dx, A and B of equations f at the test point, as a student computes them."""
    from labkit import LinearModel

    tp = checks.test_point()
    A, B = LinearModel.from_equations(f).state_space(load_params(), tp.vx)
    return A @ tp.x + B @ tp.u, A, B


def test_test_point_passes_for_reference_and_names_wrong_components():
    dx, A, B = _dx(R.equations())
    assert checks.check_test_point(dx, A, B).passed
    assert checks.check_test_point(dx, A, B, R.equations()).passed
    assert checks.check_test_point(dx[:, None], A, B).passed  # column vector
    f = assemble(tire=1)
    text = failed(checks.check_test_point(*_dx(f), f), said("factor2_all"))
    assert "x4" not in text.split("derivative of")[1].split("\n")[0]
    dx1, A1, B1 = _dx(f)
    failed(checks.check_test_point(dx1, A1, B1), "x1 = vyc", "x2 = Ozc")
    failed(checks.check_test_point(None, A, B), "no answer yet")
    failed(checks.check_test_point([1, 2], A, B), "shape")
    failed(checks.check_test_point(dx), "pass your A and B")


def test_test_point_numbers_given_by_the_notebook_do_not_pass():
    """Pasting dx_correct (rounded, or exact) is not computing A x + B u from one's own model."""
    tp = checks.test_point()
    dx, A, B = _dx(R.equations())
    _, A1, B1 = _dx(assemble(tire=1))  # a wrong model
    for pasted in (tp.dx_correct, DX_CORRECT_COURSE, list(tp.dx_correct)):
        failed(checks.check_test_point(pasted, A1, B1), "not computed from your own model",
               "A x + B u")
        failed(checks.check_test_point(pasted, A, B), "not computed from your own model")
    # the exact value of a right model, with A and B of a wrong one: A and B are not its own
    failed(checks.check_test_point(dx, A1, B1), "not computed from your own model")
    _, A2, B2 = _dx(assemble(tire=1))
    failed(checks.check_test_point(A2 @ tp.x + B2 @ tp.u, A2, B2, R.equations()),
           "A and B", "not what your equations give")


def test_test_point_cannot_see_l2t_mistakes_but_the_strict_check_can():
    """Table 1 has l2t = 0, which is why the strict check evaluates elsewhere."""
    f = assemble(**MISTAKE_CASES["l2t_sign"])
    assert checks.check_test_point(*_dx(f)).passed
    failed(checks.check_linear_system(f), said("l2t_sign"))


def _degrees(v, which):
    """``v`` with the entries ``which`` turned from rad into degrees (a student's units slip)."""
    v = np.array(v, float)
    v[which] = np.rad2deg(v[which])
    return v


# dx computed from one's own A and B, with a slip: (how, words the message must hold)
DX_SLIPS = {
    "forgot B u": (lambda A, B, x, u: A @ x, ["dx: a missing term", "A x alone"]),
    "forgot A x": (lambda A, B, x, u: B @ u, ["dx: a missing term", "B u alone"]),
    "inputs in degrees": (lambda A, B, x, u: A @ x + B @ _degrees(u, [0, 1]),
                          ["dx: a units slip", "degrees and radians"]),
    "states in degrees": (lambda A, B, x, u: A @ _degrees(x, [1, 2, 3]) + B @ u,
                          ["dx: a units slip", "degrees and radians"]),
    "inputs in the wrong order": (lambda A, B, x, u: A @ x + B @ u[::-1],
                                  ["dx: the entries in the wrong order", "the inputs"]),
    "states in the wrong order": (lambda A, B, x, u: A @ x[[1, 0, 2, 3]] + B @ u,
                                  ["dx: the entries in the wrong order", "the states"]),
    "x A": (lambda A, B, x, u: x @ A + B @ u, ["dx: the factors in the wrong order"]),
    "minus B u": (lambda A, B, x, u: A @ x - B @ u, ["dx: a sign slip"]),
    # one input, or state, left out of the product (issue 26: the ΔM column); which one is not said
    "one input left out": (lambda A, B, x, u: A @ x + B[:, :2] @ u[:2],
                           ["dx: a missing term", "one of the three inputs left out of B u"]),
    "the first input left out": (lambda A, B, x, u: A @ x + B[:, 1:] @ u[1:],
                                 ["dx: a missing term", "one of the three inputs"]),
    "one input kept": (lambda A, B, x, u: A @ x + B[:, :1] @ u[:1],
                       ["dx: a missing term", "two of the three inputs left out of B u"]),
    "one state left out": (lambda A, B, x, u: A[:, 1:] @ x[1:] + B @ u,
                           ["dx: a missing term", "one of the four states left out of A x"]),
}


@pytest.mark.parametrize("slip", sorted(DX_SLIPS))
def test_test_point_slips_with_ones_own_A_and_B_are_named_not_called_copied(slip):
    """A dx computed from the student's own A and B, but wrongly, is told what kind of slip it
    is, never "not computed from your own model ... copied from dx_correct"."""
    how, words = DX_SLIPS[slip]
    tp = checks.test_point()
    for f in (R.equations(), assemble(tire=1)):  # a right and a wrong model: the same slip
        _, A, B = _dx(f)
        text = failed(checks.check_test_point(how(A, B, tp.x, tp.u), A, B, f), *words)
        assert "copied" not in text and "not computed from your own model" not in text, text
        assert "dx_correct" not in text, text


def test_test_point_calls_numbers_typed_in_only_when_they_match_dx_correct():
    tp = checks.test_point()
    _, A, B = _dx(R.equations())
    typed_in = (tp.dx_correct, np.round(tp.dx_correct, 2), np.round(tp.dx_correct, 1),
                np.trunc(tp.dx_correct * 100) / 100)
    for typed in typed_in:
        failed(checks.check_test_point(typed, A, B), "dx: typed in or copied", "match dx_correct")
    # within a per cent of dx_correct, but not dx_correct as anybody types it: no such claim
    # (issue 26: an input left out moved the entries by 0.05 to 0.55 and was called copied)
    for near in (tp.dx_correct + [0.05, 0.38, -0.55, 0.0], tp.dx_correct + [0.0, 0.0, 0.0, 0.008],
                 [1.0, 2.0, 3.0, 4.0]):
        other = failed(checks.check_test_point(near, A, B), "dx: not what its definition gives",
                       "not A x + B u of the A and B you passed")
        assert "copied" not in other and "typed" not in other and "match" not in other, other


def test_test_point_an_input_left_out_in_a_variant_is_that_slip_not_a_copy():
    """Issue 26's walk: variant 375, dx = A @ x + B[:, :2] @ u[:2] was called "typed in or
    copied ... these numbers match dx_correct"; both halves were false."""
    from labkit import variants

    v = variants.variant(375)
    tp = checks.test_point(v)
    A, B = R.model().state_space(v.params, tp.vx)
    dx = A @ tp.x + B[:, :2] @ tp.u[:2]
    assert not np.allclose(dx, tp.dx_correct, rtol=0, atol=0.05)  # it really differs
    for _ in (1, 2):  # and so on a repeat
        text = failed(checks.check_test_point(dx, A, B, variant=v), "dx: a missing term",
                      "one of the three inputs left out of B u")
        assert "copied" not in text and "match dx_correct" not in text, text
        # which input is left out is not said: all three are listed as the order of u
        assert "u = [δf, δt, ΔM]" in text and "ΔM is" not in text and "the column of ΔM" not in text


def test_test_point_of_equations_that_fail_task_4_passes_with_the_wrong_model_note():
    """The l2t slip is invisible at Table 1 (l2t = 0), so dx agrees; the note says the model is wrong."""
    f = assemble(**MISTAKE_CASES["l2t_sign"])
    result = checks.check_test_point(*_dx(f), f)
    assert result.passed and "does not pass the Task 4 check" in result.details[-1], result
    right = checks.check_test_point(*_dx(R.equations()), R.equations())
    assert right.passed and not right.details


def test_test_point_note_does_not_count_as_a_second_try_of_task_4():
    """The internal Task 4 verdict behind the note leaves the student's levels alone."""
    f = assemble(tire=1)
    text = str(checks.check_test_point(*_dx(f), f))
    assert findings.AGAIN in text  # the Task 4 verdict quoted at its first level


def test_checking_again_at_the_first_level_is_announced_and_the_second_level_keeps_the_factor_hidden():
    """A repeated missing factor 2 points closer (to the task's tire model) but never counts tires."""
    f = assemble(tire=1)
    first, second = str(checks.check_linear_system(f)), str(checks.check_linear_system(f))
    assert findings.AGAIN in first and findings.AGAIN not in second
    assert "compare each of your axle forces" in second and second != first
    for text in (first, second):
        for word in ("count", "tires an axle carries", "two", " 2 "):
            assert word not in text, (word, text)


def test_missing_division_by_the_speed_is_a_units_slip_not_a_lever_arm():
    for wrong in ([S.delta_f - (S.vyc + S.l1c * S.Ozc), R.alpha_r, R.alpha_t],
                  [R.alpha_f * S.vx, R.alpha_r, R.alpha_t],
                  [R.alpha_f, R.alpha_r * S.vx, R.alpha_t]):
        text = failed(checks.check_slip_angles(wrong), "(a units slip)", "a units slip",
                      "is an angle, in rad")
        for word in ("lever", "ahead of the CoM", "behind the CoM", "do not fit"):
            assert word not in text, (word, text)


def test_an_answer_of_zero_names_none_of_the_terms_of_the_answer():
    for answer in (0, sp.S.Zero):
        text = failed(checks.check_trailer_yaw_rate(answer), "a missing term",
                      "none of the terms it is made of", "definition of the hitch angle")
        for name in ("Ozc", "dGamma", "Ω_zc", "Γ̇", "the term in", "heading"):
            assert name not in text, (name, text)
    text = failed(checks.check_slip_angles([R.alpha_f, R.alpha_r, 0]), "α_t", "none of the terms")
    assert "Gamma" not in text and "delta_t" not in text


def test_the_catalogue_of_mistakes_is_private():
    assert not hasattr(checks, "MISTAKES") and "MISTAKES" not in dir(checks)
    assert "MISTAKES" not in checks.__all__ and "MISTAKES" not in linear_system.__all__
    assert "MISTAKES" not in equation_terms.__all__


def test_test_point_table():
    table = checks.test_point_table(DX_CORRECT_COURSE)
    assert "-396.7133" in table and table.count("\n") == 4
    assert "-" in checks.test_point_table(None).splitlines()[1]
    # large values (a badly wrong model) keep the columns aligned: every line equally long
    wide = checks.test_point_table([-1.23456789e9, 2.0, 3.0, 4.0])
    assert len({len(line) for line in wide.splitlines()}) == 1, wide


def test_state_matrices():
    from labkit import LinearModel

    M, D, C = LinearModel.from_equations(R.equations()).matrices(load_params(), 1.0)
    A, B = np.linalg.solve(M, D), np.linalg.solve(M, C)
    assert checks.check_state_matrices(A, B, M, D, C).passed
    failed(checks.check_state_matrices(D @ np.linalg.inv(M), B, M, D, C), "A", "wrong order")
    failed(checks.check_state_matrices(A, C, M, D, C), "B", "a missing factor")
    failed(checks.check_state_matrices(A, M @ C, M, D, C), "B", "wrong way round")
    failed(checks.check_state_matrices(A.T, B, M, D, C), "A", "M A differs from D")
    failed(checks.check_state_matrices(None, None, M, D, C), "no answer yet")
    failed(checks.check_state_matrices(A[:3], B, M, D, C), "shape")
    failed(checks.check_state_matrices(A, B, np.zeros((4, 4)), D, C), "singular")


@pytest.mark.parametrize("args", [
    (0, 0, np.eye(4), 0, 0), (np.zeros((4, 4)), np.zeros((4, 3)), np.eye(4), np.zeros((4, 4)),
                              np.zeros((4, 3))),
])
def test_state_matrices_refuse_degenerate_inputs(args):
    failed(checks.check_state_matrices(*args), "Task 5a")


# ---------------------------------------------------------------------------------------------
# the result object


def test_result_text_html_and_require():
    ok = CheckResult("Task 0", True, "fine")
    bad = CheckResult("Task 0", False, "f_1 <off>", ("detail & more",))
    assert str(ok) == repr(ok) == "✓ Task 0: fine"
    assert repr(bad) == "✗ Task 0: f_1 <off>\n  - detail & more"
    assert "&lt;off&gt;" in bad._repr_html_() and "&amp;" in bad._repr_html_()
    assert ok.require() is ok and bool(ok) and not bool(bad)
    with pytest.raises(AssertionError) as info:
        bad.require()
    assert isinstance(info.value, CheckFailed) and info.value.result is bad
    lines = info.value._render_traceback_()
    assert "CheckFailed" in lines[0] and "f_1 <off>" in lines[0] and "detail & more" in lines[1]
    assert not any("Traceback" in line for line in lines)


@pytest.mark.parametrize("check, nargs", [
    (checks.check_car_equations, 1), (checks.check_trailer_equations, 1),
    (checks.check_trailer_yaw_rate, 1), (checks.check_trailer_acceleration, 1),
    (checks.check_slip_angles, 1), (checks.check_linear_system, 1), (checks.check_test_point, 3),
    (checks.check_state_matrices, 5),
])
@pytest.mark.parametrize("junk", [None, 0, 1.5, "text", [], [None, None], {"a": 1}, [[1, 2]],
                                  sp.Matrix([[1, 2], [3, 4]]), object(), [sp.zoo, sp.nan]])
def test_every_check_returns_a_result_for_junk(check, nargs, junk):
    result = check(*[junk] * nargs)
    assert isinstance(result, CheckResult) and not result.passed
    assert "Traceback" not in str(result)


def test_an_internal_error_becomes_a_failed_result(monkeypatch):
    from labkit.checks import derivation, linear_system

    def boom(*args, **kwargs):
        raise RuntimeError("internal")

    monkeypatch.setattr(linear_system, "rows_at_points", boom)
    monkeypatch.setattr(derivation, "_balance_rows", boom)
    failed(checks.check_linear_system(R.equations()), "could not be analysed", "RuntimeError")
    failed(checks.check_car_equations(R.car), "could not be analysed", "Task 1")
