"""labkit.checks.findings: the one rule for check messages, and that every task keeps it.

The rule (see the module's docstring): a failure names a place and a kind, never the fix; a slip
one mechanical edit repairs (sign, factor, convention, an extra term) is located to its term only
when the same mistake is checked again.  Notebook 01 promises that a check "never shows the
answer": every recognised mistake of every task below is checked twice (first and second level)
and neither message may contain the corrected term in code names or as printed, nor the
corrected sign, factor or value spelled out.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from labkit import LinearModel, checks, critical_speed, load_params, stability_sweep
from labkit import symbols as S
from labkit.checks import findings
from labkit.checks._exact import CODE_NAME, code_text
from labkit.checks.findings import KINDS, MECHANICAL, Finding, failed, passed
from labkit.checks.stability import COURSE_SPEEDS

from . import reference as R
from .test_checks import FLIP, MISTAKE_CASES, assemble

ROOT = Path(__file__).resolve().parent.parent
# a quantity's other spellings count as written (Gamma_dot for dGamma)
S_ALIAS = {alias: name for name, aliases in S.SPELLINGS.items() for alias in aliases}


@pytest.fixture(autouse=True)
def first_time():
    findings.forget()


# ---------------------------------------------------------------------------------------------
# the rule itself


def test_a_finding_needs_a_known_kind():
    with pytest.raises(ValueError, match="unknown kind"):
        Finding("f_1", "wrongness")
    assert MECHANICAL <= set(KINDS)


def test_a_mechanical_slip_is_located_to_its_term_only_on_a_repeat():
    f = Finding("α_t", "sign", term="the term in Gamma", why="see the conventions", hint="more")
    assert f.text(1) == "α_t: a sign slip (see the conventions)"
    assert f.text(2) == "α_t: a sign slip — the term in Gamma (see the conventions; more)"
    missing = Finding("equation 1", "missing", term="the term in Ozc", hint="later")
    assert "the term in Ozc" in missing.text(1) and "later" not in missing.text(1)


def test_the_second_level_needs_the_identical_finding_and_never_changes_the_verdict():
    f = Finding("α_t", "sign", term="the term in Gamma")
    first, second = failed("Task X", [f]), failed("Task X", [f])
    assert "Gamma" not in str(first) and "Gamma" in str(second)
    assert first.passed == second.passed is False
    other = failed("Task Y", [f])  # another task: the first time again
    assert "Gamma" not in str(other)
    findings.forget()
    assert "Gamma" not in str(failed("Task X", [f]))
    assert passed("Task X", "fine").passed


def test_the_verdict_starts_from_the_first_level(tmp_path):
    """The grader's verdict remembers nothing of the findings the visible checks made."""
    from labkit.instructor.verdicts import judge

    wrong = R.Ozt.subs(S.dGamma, -S.dGamma)
    checks.check_trailer_yaw_rate(wrong)
    verdict = judge("task3a-check", {"Ozt_expr": wrong})
    assert not verdict.passed and "the terms in the hitch angle" not in verdict.message  # level 1


def test_unknown_names_get_a_suggestion_not_a_diagnosis():
    text = str(checks.check_trailer_yaw_rate(S.Ozc + sp.Symbol("Omega_zc") + S.dGamma))
    assert "unknown name `Omega_zc`; did you mean `Ozc`?" in text
    for check, answer in [
        (checks.check_car_equations, [R.car[0] + sp.Symbol("Fyff"), R.car[1]]),
        (checks.check_trailer_acceleration, R.vyt_dot + sp.Symbol("vx_dot")),
        (checks.check_slip_angles, [R.alpha_f, R.alpha_r, R.alpha_t + sp.Symbol("gama")]),
        (checks.check_linear_system, [R.equations()[0] + sp.Symbol("Ozcc") * S.Ozc,
                                      *R.equations()[1:]]),
    ]:
        text = str(check(answer))
        assert "unknown name `" in text and ("did you mean `" in text or "notation table" in text), text
        assert "sign" not in text and "term" not in text.split("unknown name")[1], text


# ---------------------------------------------------------------------------------------------
# one notation everywhere


@pytest.mark.parametrize("check, answer", [
    (checks.check_trailer_yaw_rate, R.Ozt),
    (checks.check_trailer_acceleration, R.vyt_dot),
    (checks.check_slip_angles, [R.alpha_f, R.alpha_r, R.alpha_t]),
    (checks.check_linear_system, R.equations()),
], ids=["3a", "3b", "3c", "4"])
def test_gamma_dot_is_accepted_for_the_hitch_angle_rate_in_every_task(check, answer):
    """Γ̇ may be written dGamma or Gamma_dot (the notation table lists both)."""
    swap = {S.dGamma: S.Gamma_dot}
    spelled = [e.xreplace(swap) for e in answer] if isinstance(answer, list) else answer.xreplace(swap)
    if check is checks.check_linear_system:  # f_4 links the two names; elsewhere Gamma_dot is Γ̇
        spelled = [*spelled[:3], answer[3]]
    result = check(spelled)
    assert result.passed, str(result)
    wrong = (S.Ozc - S.Gamma_dot) if check is checks.check_trailer_yaw_rate else None
    if wrong is not None:
        assert "sign convention" in str(check(wrong))  # a physics slip, found as such
        assert "no term" not in str(check(S.Ozc - S.vx * S.Gamma_dot))


def test_the_notation_table_lists_the_accepted_spellings():
    from labkit.notation import notation_table

    table = notation_table()
    assert "also accepted: Gamma_dot" in repr(table) and "Gamma_dot" in table._repr_markdown_()


# ---------------------------------------------------------------------------------------------
# every task: no message hands over the fix


def _terms(*exprs) -> list[str]:
    """Every term of the reference expressions that is more than a bare symbol, in code names,
    with both signs: what a message handing over the fix would have to write."""
    out = set()
    for e in exprs:
        for term in sp.Add.make_args(sp.expand(e)):
            coeff, rest = term.as_coeff_Mul()
            if len(term.free_symbols) > 1 or abs(coeff) != 1:
                out |= {code_text(term), code_text(-term), code_text(rest)}
    return sorted(out)


PRINTED = {  # the same terms as a message would print them
    "task1": ["v_x Ω_zc", "vx Ozc", "l3c Fyhc"],
    "task2": ["v_x Ω_zt", "vx Ozt", "l2t Fyt"],
    "task3": ["Ozc + dGamma", "Ω_zc + Γ̇", "v_x Γ̇", "vx dGamma", "l1t Γ̈", "v_x Γ",
              "other way round", "opposite sign", "has the wrong sign"],
    "task4": ["factor 2", "2 k", "2k", "2·k", "two tires", "v_x Ω_z", "lacks", "wrong sign"],
    "task5": ["M⁻¹", "solve(M", "inv(M", "M^-1", "equals C", "equals D"],
}


def _mistakes():
    """(task, check, wrong answer) for every mistake the checks recognise or locate."""
    car, trailer = R.car, R.trailer
    swap = {S.l1c: S.l2c, S.l2c: S.l1c}
    frame = R.vyt_dot - R.vyt_dot.subs(S.dGamma, 0)
    gamma_t = R.alpha_t - R.alpha_t.subs(S.Gamma, 0)
    yield "task1", checks.check_car_equations, [car[0] - S.mc * S.vx * S.Ozc, car[1]]
    yield "task1", checks.check_car_equations, [car[0], car[1] - 2 * S.l3c * S.Fyhc]
    yield "task1", checks.check_car_equations, [car[0], car[1].subs(swap, simultaneous=True)]
    yield "task1", checks.check_car_equations, [car[0], car[1] + S.Ic * S.Ozc]
    yield "task2", checks.check_trailer_equations, [trailer[0] - S.mt * S.vx * S.Ozt, trailer[1]]
    yield "task2", checks.check_trailer_equations, [trailer[0], trailer[1].subs(S.l2t, -S.l2t)]
    yield "task3", checks.check_trailer_yaw_rate, R.Ozt.xreplace(FLIP)
    yield "task3", checks.check_trailer_yaw_rate, S.Ozc + 2 * S.dGamma
    yield "task3", checks.check_trailer_yaw_rate, S.Ozc
    yield "task3", checks.check_trailer_acceleration, R.vyt_dot - frame
    yield "task3", checks.check_trailer_acceleration, R.vyt_dot - 2 * frame
    yield "task3", checks.check_trailer_acceleration, R.vyt_dot + frame
    yield "task3", checks.check_trailer_acceleration, R.vyt_dot.xreplace(FLIP)
    yield "task3", checks.check_slip_angles, [-R.alpha_f, R.alpha_r, R.alpha_t]
    yield "task3", checks.check_slip_angles, [R.alpha_f, R.alpha_r, R.alpha_t - 2 * gamma_t]
    yield "task3", checks.check_slip_angles, [R.alpha_f, R.alpha_r, R.alpha_t.xreplace(FLIP)]
    for case in MISTAKE_CASES.values():
        yield "task4", checks.check_linear_system, assemble(**case)
    for k in (S.kf, S.kr, S.kt):
        yield "task4", checks.check_linear_system, [e.xreplace({k: k / 2}) for e in R.equations()]
    yield "task4", checks.check_linear_system, [e.xreplace(FLIP) for e in assemble()]


REFERENCE = {"task1": R.car, "task2": R.trailer,
             "task3": [R.Ozt, R.vyt_dot, R.alpha_f, R.alpha_r, R.alpha_t], "task4": R.equations()}
MISTAKES = list(_mistakes())


@pytest.mark.parametrize("task, check, answer", MISTAKES,
                         ids=[f"{t}-{i}" for i, (t, _, _) in enumerate(MISTAKES)])
def test_no_message_hands_over_the_fix(task, check, answer):
    forbidden = _terms(*REFERENCE[task]) + PRINTED[task]
    for level in (1, 2):  # the first message and the one for the same mistake made again
        result = check(answer)
        assert not result.passed
        text = str(result)
        leaked = [f for f in forbidden if f in text]
        assert not leaked, f"level {level} gives away {leaked}:\n{text}"


def test_task5_messages_do_not_hand_over_the_fix():
    M, D, C = LinearModel.from_equations(R.equations()).matrices(load_params(), 1.0)
    A, B = np.linalg.solve(M, D), np.linalg.solve(M, C)
    tp = checks.test_point()
    _, A1, B1 = _state_space(assemble(tire=1))
    cases = [lambda: checks.check_state_matrices(D @ np.linalg.inv(M), B, M, D, C),
             lambda: checks.check_state_matrices(A, C, M, D, C),
             lambda: checks.check_state_matrices(A, M @ C, M, D, C),
             lambda: checks.check_test_point(tp.dx_correct, A1, B1),
             lambda: checks.check_test_point(A1 @ tp.x + B1 @ tp.u, A1, B1, assemble(tire=1))]
    for case in cases:
        for _ in (1, 2):
            text = str(case())
            leaked = [f for f in PRINTED["task5"] + PRINTED["task4"] if f in text]
            assert not leaked, f"{leaked}:\n{text}"
            # nor a number of dx_correct the student has not computed
            assert not any(f"{v:.4f}" in text for v in tp.dx_correct[:3]), text


@pytest.mark.parametrize("flipped", ["A", "B"])
def test_task5a_a_sign_flip_is_a_sign_slip_located_on_the_second_level(flipped):
    """Issue 26: ``A = -M⁻¹D`` got the vague "not what its definition gives (M A differs from D)".
    It is a sign slip; at first located to the matrix only, then to the matrix as a whole, and
    no message gives the corrected matrix or sign."""
    M, D, C = LinearModel.from_equations(R.equations()).matrices(load_params(), 1.0)
    A, B = np.linalg.solve(M, D), np.linalg.solve(M, C)
    answer = (-A, B) if flipped == "A" else (A, -B)
    first, second = (checks.check_state_matrices(*answer, M, D, C) for _ in (1, 2))
    assert not first.passed and not second.passed  # the level never changes the verdict
    assert first.message == f"{flipped}: a sign slip", str(first)
    assert first.details == (findings.AGAIN,)
    assert "as a whole" not in str(first) and "differs" not in str(first)
    assert second.message.startswith(f"{flipped}: a sign slip \N{EM DASH} {flipped} as a whole")
    assert findings.AGAIN not in str(second)
    for text in (str(first), str(second)):
        for fix in ("M⁻¹", "M^-1", "inv(", "solve(", "opposite", "flip", "minus", "positive",
                    "negative", "-1 *", "times -1"):
            assert fix not in text, (fix, text)
        assert not any(f"{v:.3f}" in text for v in (A if flipped == "A" else B).ravel() if v)
    # the verdict asked with a fresh memory is the first level, and fails the same
    findings.forget()
    assert str(checks.check_state_matrices(*answer, M, D, C)) == str(first)


def _state_space(f):
    tp = checks.test_point()
    A, B = LinearModel.from_equations(f).state_space(load_params(), tp.vx)
    return A @ tp.x + B @ tp.u, A, B


def test_task6a_messages_do_not_hand_over_the_answer():
    params = load_params()
    sweep = stability_sweep(R.model(), params, COURSE_SPEEDS)
    first = int(np.argmax(sweep.min_damping < 0))
    low, high = COURSE_SPEEDS[first - 1], COURSE_SPEEDS[first]
    for v in (low - 6, high + 6, 3.6 * high):
        for _ in (1, 2):
            text = str(checks.check_critical_speed_estimate(v, R.model(), params))
            assert f"{low:.1f}" not in text and f"{high:.1f}" not in text
            assert f"{round(high)} m/s" not in text and "too " not in text


def test_task6a_a_near_miss_gives_no_distance_to_the_answer():
    """Issue 26: "20 m/s is less than 5 m/s from it" bounded the answer to a window around the
    reading; a near miss now says what kind of miss it is (the right place, misread), no distance."""
    from labkit.checks.stability import NEAR_MISS

    params = load_params()
    sweep = stability_sweep(R.model(), params, COURSE_SPEEDS)
    high = COURSE_SPEEDS[int(np.argmax(sweep.min_damping < 0))]
    for v in (high + 2.5, high - 6.0, high + 12.0):
        for _ in (1, 2):
            text = str(checks.check_critical_speed_estimate(v, R.model(), params))
            assert "less than" not in text and "more than 5" not in text, text
            assert f"{NEAR_MISS:g} m/s" not in text and f"{v:g} m/s" not in text, text


_LENGTHS = ("l1c", "l2c", "l3c", "l1t", "l2t", "l_{1", "l_{2", "l_{3", "behind", "ahead")


def _lever_arm_slips():
    """One length put in place of another in every term whose pointer is about a lever arm."""
    car, trailer = R.car, R.trailer
    yield checks.check_car_equations, [car[0], car[1].subs(S.l3c, S.l2c)]
    yield checks.check_car_equations, [car[0], car[1].subs(S.l1c, S.l3c)]
    yield checks.check_car_equations, [car[0], car[1].subs(S.l2c, S.l1c)]
    yield checks.check_trailer_equations, [trailer[0], trailer[1].subs(S.l2t, S.l1t)]
    yield checks.check_trailer_equations, [trailer[0], trailer[1].subs(S.l1t, S.l2t)]
    yield checks.check_trailer_acceleration, R.vyt_dot.subs(S.l1t, S.l2t)
    yield checks.check_slip_angles, [R.alpha_f.subs(S.l1c, S.l2c), R.alpha_r, R.alpha_t]
    yield checks.check_slip_angles, [R.alpha_f, R.alpha_r.subs(S.l2c, S.l1c), R.alpha_t]


@pytest.mark.parametrize("check, answer", list(_lever_arm_slips()),
                         ids=[f"lever-arm-{i}" for i in range(len(list(_lever_arm_slips())))])
def test_lever_arm_pointers_say_where_not_which_length(check, answer):
    """Issue 26: "the hitch is l3c behind the CoM" all but named the arm.  A lever-arm pointer
    says whose moment (or which axle's motion) and what kind of slip, on both levels, and names
    no length of Table 1 and no side of the CoM."""
    for _ in (1, 2):
        result = check(answer)
        assert not result.passed
        text = str(result)
        assert "lever arm" in text, text  # the kind is said ...
        leaked = [w for w in _LENGTHS if w in text]
        assert not leaked, f"{leaked}:\n{text}"  # ... but not which length or which side


def test_the_notebook_promise_is_made_where_these_checks_are_used():
    """Notebook 01 promises that a check never shows the answer; the tests above hold it to that."""
    nb = json.loads((ROOT / "notebooks" / "01-derivation.ipynb").read_text(encoding="utf-8"))
    text = " ".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "markdown")
    prose = " ".join(text.split())
    assert "never shows the answer" in prose
    # and it promises what the checks do: the kind of mistake, and a closer pointer on a repeat
    assert "what kind of mistake it is" in prose and "check the same answer again" in prose
    assert "names the equation and the term" not in prose
    tested = {check.__name__ for _, check, _ in MISTAKES} | {"check_state_matrices",
                                                             "check_test_point",
                                                             "check_critical_speed_estimate",
                                                             # tests/test_checks_control.py
                                                             "check_lqr_gain",
                                                             # tests/test_checks_load.py
                                                             "check_load_moved",
                                                             "check_heavier_trailer"}
    assert tested == set(name for name in checks.__all__ if name.startswith("check_"))


# ---------------------------------------------------------------------------------------------
# every task: the headline says the kind, the first level announces the second, no unwritten term


def _all_failures():
    """(id, check, answer) for the recognised mistakes of Tasks 1–4 and answers of Tasks 5–7."""
    for i, (task, check, answer) in enumerate(MISTAKES):
        yield f"{task}-{i}", check, (answer,)
    yield "task3-zero", checks.check_trailer_yaw_rate, (0,)
    yield "task3-units", checks.check_slip_angles, ([R.alpha_f * S.vx, R.alpha_r, R.alpha_t],)
    yield "task1-units", checks.check_car_equations, ([R.car[0] - S.mc * (S.vx - 1) * S.Ozc,
                                                       R.car[1]],)
    params = load_params()
    M, D, C = LinearModel.from_equations(R.equations()).matrices(params, 1.0)
    A, B = np.linalg.solve(M, D), np.linalg.solve(M, C)
    tp = checks.test_point()
    yield "task5a-order", checks.check_state_matrices, (D @ np.linalg.inv(M), B, M, D, C)
    yield "task5a-both", checks.check_state_matrices, (A.T, C, M, D, C)
    yield "task5a-sign", checks.check_state_matrices, (-A, B, M, D, C)
    yield "task5b-missing", checks.check_test_point, (A @ tp.x, A, B)
    yield "task5b-copied", checks.check_test_point, (tp.dx_correct, A, B)
    yield "task5b-sign", checks.check_test_point, (A @ tp.x - B @ tp.u, A, B)
    yield "task5b-input-left-out", checks.check_test_point, (A @ tp.x + B[:, :2] @ tp.u[:2], A, B)
    sweep = stability_sweep(R.model(), params, COURSE_SPEEDS)
    high = COURSE_SPEEDS[int(np.argmax(sweep.min_damping < 0))]
    for off in (2.5, 10.0):
        yield f"task6a-{off}", checks.check_critical_speed_estimate, (high + off, R.model(), params)
    yield "task6b", checks.check_load_moved, (params, 1.0, "snaking", R.model(), params)
    over_axle = params.scale_trailer(2)  # issue 26: the load of 6b forgotten in 6c
    c = critical_speed(R.model(), over_axle)
    yield "task6c-load-forgotten", checks.check_heavier_trailer, (over_axle, c.vx, c.kind,
                                                                  R.model(), params)
    import control

    Ac, Bc = R.model().state_space(params, 30.0)
    Q = [1, 10, 10, 100]
    L = control.lqr(Ac, Bc[:, [1]], np.diag(Q), 1e-6)[0]
    yield "task7-R", checks.check_lqr_gain, (L, Q, R.model(), params, "delta_t")
    yield "task7-sign", checks.check_lqr_gain, (-control.lqr(Ac, Bc[:, [1]], np.diag(Q), 1.0)[0], Q,
                                                R.model(), params, "delta_t")


FAILURES = list(_all_failures())
# what a headline may say instead of a finding's kind: the verdicts that are no finding
OTHER_KINDS = ("does not stabilise", "differs from dx_correct")


@pytest.mark.parametrize("check, args", [f[1:] for f in FAILURES], ids=[f[0] for f in FAILURES])
def test_every_headline_says_what_kind_of_problem_it_is(check, args):
    result = check(*args)
    assert not result.passed
    kinds = [text for text in KINDS.values() if text in result.message]
    assert kinds or any(k in result.message for k in OTHER_KINDS), str(result)


@pytest.mark.parametrize("check, args", [f[1:] for f in FAILURES], ids=[f[0] for f in FAILURES])
def test_the_first_level_says_when_checking_again_points_closer(check, args):
    """The line is there exactly when the second message says more; never a false promise."""
    first, second = str(check(*args)), str(check(*args))
    promised = findings.AGAIN in first
    assert findings.AGAIN not in second
    assert promised == (first.replace(f"\n  - {findings.AGAIN}", "") != second), (first, second)


_NAMED = re.compile(r"(?:the|its) terms? in ((?:[A-Za-z_]+(?:, )?)+)")


WRITTEN_CASES = MISTAKES + [("task3", checks.check_trailer_yaw_rate, 0),
                            ("task3", checks.check_slip_angles, [R.alpha_f, R.alpha_r, 0])]


@pytest.mark.parametrize("task, check, answer", WRITTEN_CASES,
                         ids=[f"{t}-{i}" for i, (t, _, _) in enumerate(WRITTEN_CASES)])
def test_no_message_names_a_term_the_student_did_not_write(task, check, answer):
    """Every variable a message names as "the term in X" is in the student's own answer."""
    items = answer if isinstance(answer, list) else [answer]
    written = {CODE_NAME[sym] for e in items for sym in sp.sympify(e).free_symbols
               if sym in CODE_NAME}
    written |= {S_ALIAS.get(name, name) for name in written}
    for _ in (1, 2):
        text = str(check(answer))
        for group in _NAMED.findall(text):
            # code names only: "the terms in the hitch angle" is prose, not a variable
            names = {n.strip() for n in group.split(",")} & set(CODE_NAME.values())
            assert names <= written, f"{sorted(names - written)} not written by the student:\n{text}"
