"""labkit.instructor.verdicts: the hidden tests' logic, run by trusted code on handed-in data.

Every verdict is compared with the check called directly in this process on the same answers
(:mod:`tests.solutions`), so the data path (encode, JSON, decode, files as text) changes nothing.
"""

from __future__ import annotations

import json
import warnings

import pytest
import sympy as sp

import labkit
from labkit import symbols as S
from labkit.checks import _exact, findings
from labkit.instructor.verdicts import JUDGES, judge, judge_payload
from tests import reference, solutions

POINTS = dict.fromkeys(JUDGES, 1.0)


@pytest.fixture(scope="module")
def right():
    return solutions.answers()


def _verdict(gid, given, folder):
    return judge_payload(json.dumps(solutions.hand_in_of(gid, given, folder)))


def test_every_check_cell_has_a_judge_and_the_solution_passes_each(right, tmp_path):
    import nbformat

    from labkit.instructor import source_notebooks

    cells = {c.metadata["nbgrader"]["grade_id"] for nb in source_notebooks()
             for c in nbformat.read(nb, as_version=4).cells
             if c.metadata.get("nbgrader", {}).get("grade") and c.cell_type == "code"}
    assert cells == set(JUDGES)
    for gid, given in right.items():
        verdict = _verdict(gid, given, tmp_path)
        assert verdict.passed and not verdict.grader_error, (gid, verdict.message)
    assert solutions.expected_points(right, POINTS) == dict.fromkeys(JUDGES, 1.0)


def test_a_wrong_answer_gets_the_checks_own_message(right, tmp_path):
    wrong_car = [reference.car[0], reference.car[1].subs(S.l3c, -S.l3c)]
    verdict = _verdict("task1-check", {"car": wrong_car}, tmp_path)
    assert not verdict.passed and verdict.message.startswith("\N{BALLOT X} Task 1")
    expected = solutions.expected_points({"task1-check": {"car": wrong_car}}, POINTS)
    assert expected == {"task1-check": 0.0}


def test_a_wrong_task_4_carries_forward_without_a_warning_costing_points(tmp_path):
    car = [reference.car[0], reference.car[1].subs(S.l3c, -S.l3c)]
    f = solutions.derive(car, reference.trailer)
    given = solutions.answers(f)
    expected = solutions.expected_points(given, POINTS)
    assert expected["task4-check"] == 0 and expected["task7-trailer-check"] == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning inside a verdict would be an error here
        got = {gid: float(_verdict(gid, a, tmp_path).passed) for gid, a in given.items()}
    assert got == expected


def test_task_7_is_judged_on_table_1_whatever_the_hand_in_says(right, tmp_path):
    assert all("params" not in JUDGES[g].answers for g in ("task7-trailer-check", "task7-torque-check"))
    payload = solutions.hand_in_of("task7-trailer-check", right["task7-trailer-check"], tmp_path)
    from labkit.handin import encode

    payload["answers"]["params"] = encode(labkit.load_params().scale_trailer(3.0))  # ignored
    assert judge_payload(payload).passed


def test_answers_tuned_to_the_shipped_points_fail_at_the_instructors(tmp_path):
    roots = [sp.Rational(1700), *[sp.Rational(p["mc"]) for p in _exact.fingerprints()["points"]]]
    tuned = S.Ozc + S.dGamma + sp.Mul(*[(S.mc - r) for r in roots]) * S.vyc
    from labkit import checks

    assert checks.check_trailer_yaw_rate(tuned).passed  # the visible check is fooled
    assert not _verdict("task3a-check", {"Ozt_expr": tuned}, tmp_path).passed


def test_nothing_handed_in_missing_names_and_unreadable_answers_say_so(right, tmp_path):
    assert "no answer was handed in" in judge("task1-check", None).message
    assert "handed in no car" in judge("task1-check", {}).message
    from labkit.instructor.answers import Unreadable

    v = judge("task1-check", {"car": Unreadable("a socket")})
    assert not v.passed and "could not read `car` (a socket)" in v.message
    unknown = judge("task99-check", {})
    assert not unknown.passed and unknown.grader_error
    assert "could not be read" in judge_payload("{not json").message


def test_a_missing_or_damaged_model_file_is_the_students_not_the_graders(right, tmp_path):
    payload = solutions.hand_in_of("task6b-check", right["task6b-check"], tmp_path)
    payload["answers"]["model"] = {"file": {"name": "car_trailer_model.json", "missing": "no such file"}}
    v = judge_payload(payload)
    assert not v.passed and not v.grader_error and "run the notebooks in order" in v.message
    payload["answers"]["model"] = {"file": {"name": "car_trailer_model.json", "text": '{"format": 1}'}}
    v = judge_payload(payload)
    assert not v.passed and not v.grader_error and "not a labkit model file" in v.message


def test_judging_leaves_the_kernels_visible_checks_as_they_were(tmp_path):
    from labkit import checks

    before_file = _exact._FILE
    wrong = S.Ozc - S.dGamma
    checks.check_trailer_yaw_rate(wrong)  # the student's first attempt, remembered for level 2
    memory = findings._seen.copy()
    judge("task3a-check", {"Ozt_expr": wrong})
    assert _exact._FILE == before_file and findings._seen == memory


def test_answers_are_judged_at_the_variant_given_never_at_another(tmp_path):
    from labkit import variants

    seed = "verdict-test"
    ann, bob = variants.for_student("ann", seed), variants.for_student("bob", seed)
    assert ann.number != bob.number
    own = solutions.answers(variant=ann)
    numeric = ("task5a-check", "task5b-check", "task6b-check", "task6c-check",
               "task7-trailer-check", "task7-torque-check")
    for gid in numeric + ("task1-check", "task6a-estimate-check"):
        payload = json.dumps(solutions.hand_in_of(gid, own[gid], tmp_path))
        assert judge_payload(payload, ann).passed, gid
        if gid in numeric:  # ann's numbers judged as bob's, or as Table 1's, fail
            assert not judge_payload(payload, bob).passed, gid
            assert not judge_payload(payload).passed, gid
    assert solutions.expected_points(own, POINTS, ann) == dict.fromkeys(JUDGES, 1.0)


def test_task_6a_is_judged_on_the_course_plot_whatever_speeds_the_kernel_hands_in(right, tmp_path):
    """`speeds = np.array([1.0, 50.0]); v_estimate = 3.0` used to pass: the bracket was the
    handed-in plot's.  The plot's speeds are the course's sweep, computed by the grader."""
    assert "speeds" not in JUDGES["task6a-estimate-check"].answers
    gid, given = "task6a-estimate-check", right["task6a-estimate-check"]
    honest = given["v_estimate"]
    forged = ([1.0, 50.0], [honest - 20.0, honest + 20.0], [3.0, 3.5], "text, not speeds")
    for v in (3.0, honest, honest + 5.0):
        deserved = solutions.expected_points({gid: {**given, "v_estimate": v}}, POINTS)[gid]
        plain = solutions.hand_in_of(gid, {**given, "v_estimate": v}, tmp_path)
        del plain["answers"]["speeds"]  # a hand-in without speeds: judged the same
        reference_verdict = judge_payload(plain)
        assert reference_verdict.passed == bool(deserved) and not reference_verdict.grader_error
        for speeds in forged:
            payload = solutions.hand_in_of(gid, {**given, "v_estimate": v, "speeds": speeds}, tmp_path)
            assert judge_payload(payload) == reference_verdict, (v, speeds)
    assert not judge_payload(solutions.hand_in_of(gid, {**given, "v_estimate": 3.0,
                                                        "speeds": [1.0, 50.0]}, tmp_path)).passed


def test_speeds_other_than_the_course_plot_are_noted_and_the_course_plot_is_not(right, tmp_path):
    """The two-point `speeds` trick gained nothing but was listed nowhere: now a hand-in's
    `speeds` that are not the course's plot is a note (what was handed in, what was used)."""
    import numpy as np

    from labkit.checks.stability import COURSE_SPEEDS
    from labkit.instructor.answers import decode_payload
    from labkit.instructor.verdicts import CONTEXT, context_notes

    gid, given = "task6a-estimate-check", right["task6a-estimate-check"]
    assert set(CONTEXT[gid]) == {"speeds"}

    def notes(speeds):
        payload = solutions.hand_in_of(gid, {**given, "speeds": speeds}, tmp_path)
        return context_notes(*decode_payload(payload))

    assert notes(np.linspace(1, 50, 100)) == [] and notes(COURSE_SPEEDS.tolist()) == []
    two = notes([1.0, 50.0])
    assert len(two) == 1 and "2 value(s) from 1 to 50" in two[0] and "100 values from 1 to 50" in two[0]
    assert len(notes(np.linspace(1, 50, 101))) == 1 and len(notes(np.linspace(1, 49, 100))) == 1
    assert "a str" in notes("text, not speeds")[0]
    assert "a list" in notes([sp.Integer(1), sp.Symbol("x")])[0]   # never evaluated, only named
    plain = solutions.hand_in_of(gid, given, tmp_path)
    del plain["answers"]["speeds"]
    assert context_notes(*decode_payload(plain)) == []          # nothing declared: nothing noted
    assert context_notes("task1-check", {"speeds": [1.0]}) == []  # only the cell's own context
