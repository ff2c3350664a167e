"""labkit.instructor.verdicts: the hidden tests' logic, run by trusted code on handed-in data.

Every verdict is compared with the check called directly in this process on the same answers
(:mod:`tests.solutions`), so the data path (encode, JSON, decode, files as text) changes nothing.
"""

from __future__ import annotations

import dataclasses
import json
import warnings

import pytest
import sympy as sp

import labkit
from labkit import symbols as S
from labkit.checks import _exact, context
from labkit.instructor import verdicts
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

    before = context.current()
    wrong = S.Ozc - S.dGamma
    checks.check_trailer_yaw_rate(wrong)  # the student's first attempt, remembered for level 2
    memory = before.memory.copy()
    judge("task3a-check", {"Ozt_expr": wrong})
    after = context.current()
    assert after is before and after.fingerprints is None and after.memory == memory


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


# -- issue 25, bounds: the verdicts on one submission share a CPU budget --

def _check_notebook(gids):
    import nbformat

    nb = nbformat.v4.new_notebook()
    for gid in gids:
        cell = nbformat.v4.new_code_cell("check()")
        cell.metadata["nbgrader"] = {"grade": True, "solution": False, "locked": True,
                                     "grade_id": gid, "points": 1, "schema_version": 3}
        nb.cells.append(cell)
    return nb


def _burn(seconds):
    import time

    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_once_the_judging_budget_is_spent_the_cells_left_score_0_saying_so(monkeypatch):
    from types import SimpleNamespace

    from labkit.instructor import verdicts, worker
    from labkit.instructor.grade_report import record_problems

    gids = ["task1-check", "task2-check", "task3a-check", "task3b-check"]
    calls = []

    def slow_judge(gid, answers, variant=None):   # each verdict takes 0.4 s of CPU
        calls.append(gid)
        _burn(0.4)
        return verdicts.Verdict(gid, True, "fine")

    monkeypatch.setattr(verdicts, "judge", slow_judge)
    run = SimpleNamespace(hand_ins={}, repeated=set())
    got = worker.judge_all([("01.ipynb", _check_notebook(gids))], {"01.ipynb": run}, None, 1.0)
    assert [got[g].passed for g in gids] == [True, True, False, False]
    assert calls == gids[:3]    # the fourth was never judged
    assert "ran out while judging this answer" in got["task3a-check"].message
    assert "used up by earlier answers" in got["task3b-check"].message
    assert all(got[g].message.startswith(worker.BUDGET_SPENT) and "1 s" in got[g].message
               for g in gids[2:])
    # the report lists them as the student's own doing: the score stands
    record = {"notebooks": {"01.ipynb": {"cells": [f"cell {i + 1} ({g})" for i, g in enumerate(gids)]}},
              "verdicts": {g: dataclasses.asdict(v) for g, v in got.items()}}
    problems = record_problems("ann", ["01.ipynb"], record)
    assert [(p.kind, p.valid, p.notebook) for p in problems] == [("judging time", True, "01.ipynb")]
    assert "task3a-check: not judged" in problems[0].reason and "task3b-check: not judged" in \
        problems[0].reason


def test_a_verdicts_own_time_limit_is_not_swallowed_by_the_checks_guard(monkeypatch):
    """A slow answer inside a check used to end as "could not be analysed (_JudgeTimeout)"."""
    from types import SimpleNamespace

    from labkit import checks
    from labkit.checks.result import never_raises
    from labkit.instructor import worker

    def slow_check(car):
        _burn(30)
    monkeypatch.setattr(worker, "JUDGE_SECONDS", 0.3)
    monkeypatch.setattr(checks, "check_car_equations", never_raises("Task 1")(slow_check))
    run = SimpleNamespace(hand_ins={"task1-check": {"grade_id": "task1-check",
                                                    "answers": {"car": {"list": []}}}},
                          repeated=set())
    import time

    start = time.process_time()
    got = worker.judge_all([("01.ipynb", _check_notebook(["task1-check"]))], {"01.ipynb": run},
                           None, 100.0)
    assert time.process_time() - start < 5
    verdict = got["task1-check"]
    assert not verdict.passed and "could not be judged within 0.3 s" in verdict.message


def test_judge_seconds_is_checked_and_kept_for_later_runs(tmp_path):
    from labkit.instructor import InstructorError, grade

    state = {"graded": {}}
    (tmp_path / "labkit_grading.json").write_text("{}")
    assert grade._judge_budget(tmp_path, state, None) is None
    assert grade._judge_budget(tmp_path, state, 30) == 30.0
    assert grade._judge_budget(tmp_path, state, None) == 30.0      # kept
    for bad in (0, -5, True, "30", 10 ** 9):
        with pytest.raises(InstructorError, match="--judge-seconds must be"):
            grade._judge_budget(tmp_path, state, bad)
    with pytest.raises(InstructorError, match="'judge_seconds'.*delete that entry"):
        grade._judge_budget(tmp_path, {"judge_seconds": "lots"}, None)


# -- issue 25, bounds: one student's feedback page is bounded --

def test_a_feedback_page_shows_a_bounded_part_of_a_huge_notebook_and_every_verdict():
    import time

    import nbformat
    from nbconvert import HTMLExporter

    from labkit.instructor.gradebook import FEEDBACK_TEXT, CapFeedback, _verdict_output

    nb = _check_notebook(["task1-check", "task2-check"])
    nb.cells.insert(0, nbformat.v4.new_markdown_cell("m" * (6 * FEEDBACK_TEXT)))
    answer = nbformat.v4.new_code_cell("print(...)")
    answer.outputs = [nbformat.v4.new_output("stream", name="stdout", text="o" * 2 ** 20)
                      for _ in range(4)]
    nb.cells.insert(1, answer)
    for cell in nb.cells[2:]:
        cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text="h" * 2 ** 20),
                        _verdict_output(cell, verdicts.Verdict("x", True, "fine"))]
    locked_source = nb.cells[2].source
    capped, _ = CapFeedback().preprocess(nbformat.from_dict(nb), {})
    text = sum(len(c.source) + sum(len(str(o)) for o in c.get("outputs", [])) for c in capped.cells)
    assert text < FEEDBACK_TEXT + 20_000
    assert capped.cells[0].source.startswith("m" * 1000) and "are not shown" in capped.cells[0].source
    assert "of this cell's output are not shown" in capped.cells[1].outputs[-1].text
    for cell in capped.cells[2:]:   # the locked check cells: source whole, the verdict kept last
        assert cell.source == locked_source
        assert "Grader's verdict" in cell.outputs[-1].data["text/plain"]
    start = time.process_time()
    HTMLExporter().from_notebook_node(capped)
    assert time.process_time() - start < 10
    assert len(nb.cells[0].source) == 6 * FEEDBACK_TEXT   # the notebook given is not changed
