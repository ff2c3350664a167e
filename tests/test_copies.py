"""Possible copies (issue 25 item 2): same or nearly the same answers are listed per task.

Small synthetic notebooks, no sandbox and no graded class: the comparison itself
(:func:`labkit.instructor.copies.find_copies`) and the class report built from a course folder
with a stubbed gradebook (as ``tests/test_grade.py`` tests the report).
"""

from __future__ import annotations

import csv

import nbformat

from labkit.instructor import copies
from labkit.instructor.copies import MIN_TOKENS, code_tokens, find_copies, fingerprints
from labkit.instructor.nbgrader_course import ASSIGNMENT

NAME = "04-x.ipynb"
STUB = ("f = None  # your answer: [f1, f2, f3, f4]\n# YOUR CODE HERE\nraise NotImplementedError()")
WRITTEN_STUB = "YOUR ANSWER HERE"
GIVEN = ("import sympy as sp\ncar = [Fyf + Fyr - mc * vyc_dot, Ic * Ozc_dot - l1c * Fyf]\n"
         "trailer = [Fyt - mt * vyt_dot]")

MODEL = """\
tires = {Fyf: 2 * kf * alpha_f, Fyr: 2 * kr * alpha_r, Fyt: 2 * kt * alpha_t}
slips = dict(zip([alpha_f, alpha_r, alpha_t], slip_angles))
kinematics = {Ozt: Ozt_expr, Ozt_dot: Ozc_dot + dGamma_dot, vyt_dot: vyt_dot_expr}
f = [sp.expand(e.subs(tires).subs(slips).subs(kinematics)) for e in car + trailer]
"""
# ann's answer, as bo handed it in: other comments, spacing and line breaks, the stub line kept
SAME = """\
f = None  # your answer: [f1, f2, f3, f4]
# linear tyres, see the lecture
tires = {Fyf: 2*kf*alpha_f,   Fyr: 2*kr*alpha_r,
         Fyt: 2*kt*alpha_t}   # three axles

slips = dict(zip([alpha_f, alpha_r, alpha_t], slip_angles))  # slip angle symbols -> expressions
kinematics = {Ozt: Ozt_expr, Ozt_dot: Ozc_dot + dGamma_dot, vyt_dot: vyt_dot_expr}
f = [sp.expand(e.subs(tires).subs(slips).subs(kinematics))
     for e in car + trailer]   # done
"""
# ann's answer with every name of the student's own changed
RENAMED = """\
tyre_force = {Fyf: 2 * kf * alpha_f, Fyr: 2 * kr * alpha_r, Fyt: 2 * kt * alpha_t}
alpha_map = dict(zip([alpha_f, alpha_r, alpha_t], slip_angles))
kin = {Ozt: Ozt_expr, Ozt_dot: Ozc_dot + dGamma_dot, vyt_dot: vyt_dot_expr}
f = [sp.expand(eq.subs(tyre_force).subs(alpha_map).subs(kin)) for eq in car + trailer]
"""
# the same task solved by someone else: the same course symbols, another way
HONEST = """\
forces = {Fyf: 2 * kf * alpha_f, Fyr: 2 * kr * alpha_r, Fyt: 2 * kt * alpha_t}
f = []
for eq in car + trailer:
    eq = eq.subs(forces)
    for alpha, expr in zip([alpha_f, alpha_r, alpha_t], slip_angles):
        eq = eq.subs(alpha, expr)
    eq = eq.subs({Ozt: Ozt_expr, Ozt_dot: Ozc_dot + dGamma_dot, vyt_dot: vyt_dot_expr})
    f.append(sp.simplify(eq))
"""
HONEST_2 = """\
def linear(e):
    e = e.subs(Fyf, 2 * kf * alpha_f).subs(Fyr, 2 * kr * alpha_r).subs(Fyt, 2 * kt * alpha_t)
    e = e.subs(alpha_f, slip_angles[0]).subs(alpha_r, slip_angles[1]).subs(alpha_t, slip_angles[2])
    return sp.expand(e.subs(vyt_dot, vyt_dot_expr).subs(Ozt_dot, Ozc_dot + dGamma_dot).subs(Ozt, Ozt_expr))
f = list(map(linear, car + trailer))
"""
SHORT = "f = [sp.expand(e) for e in car + trailer]"
WRITTEN = ("The trailer's lateral balance gives the hitch force directly. Substituting it into the "
           "car's two balances and the trailer's yaw balance leaves three equations without hitch "
           "forces, and the tire laws with the slip angles make them linear in the states.")
WRITTEN_COPY = ("The trailer's *lateral balance* gives the hitch force directly.\n\nSubstituting it into "
                "the car's two balances and the trailer's yaw balance leaves three equations without "
                "hitch forces, and the tire laws with the slip angles make them linear in the states!")
WRITTEN_OWN = ("I eliminated F_yht using the trailer equation first, then replaced every tire force by "
               "cornering stiffness times slip and the slip angles by their kinematic expressions, so "
               "only states, inputs and parameters are left in four equations.")


def _cell(kind, source, **nbgrader):
    cell = nbformat.v4.new_code_cell(source) if kind == "code" else nbformat.v4.new_markdown_cell(source)
    if nbgrader:
        cell.metadata["nbgrader"] = {"schema_version": 3, "locked": False, "task": False, **nbgrader}
    return cell


def _notebook(answer=STUB, written=WRITTEN_STUB):
    nb = nbformat.v4.new_notebook()
    nb.cells = [_cell("code", GIVEN),
                _cell("code", answer, grade=False, solution=True, grade_id="task4-answer"),
                _cell("code", "# Check of Task 4 (3 points)\ncheck_f(f)", grade=True, solution=False,
                      locked=True, points=3, grade_id="task4-check"),
                _cell("markdown", written, grade=True, solution=True, points=0, grade_id="task4-reasoning")]
    return nb


def _json(nb):
    return nbformat.from_dict(nb) if isinstance(nb, dict) else nb


def _find(answers: dict, written: dict | None = None, model: bool = True):
    """find_copies on one released notebook; answers: student -> code answer."""
    written = written or {}
    submitted = {s: {NAME: _notebook(a, written.get(s, WRITTEN_STUB))} for s, a in answers.items()}
    return find_copies({NAME: _notebook()}, submitted,
                       {NAME: _notebook(MODEL, WRITTEN)} if model else None)


def _groups(found, cell="task4-answer"):
    return {c.students: c for c in found if c.cell == cell}


def test_the_same_answer_with_other_comments_and_spacing_is_flagged_alike():
    found = _groups(_find({"ann": MODEL, "bo": SAME, "dee": HONEST}))
    assert list(found) == [("ann", "bo")]
    copy = found["ann", "bo"]
    assert copy.similarity >= 0.99 and copy.compared == "code, names kept"
    assert copy.task == "Task 4" and copy.notebook == NAME and copy.tokens >= MIN_TOKENS


def test_renamed_variables_are_flagged_by_the_abstracted_comparison():
    found = _groups(_find({"ann": MODEL, "cy": RENAMED, "dee": HONEST}, model=False))
    assert list(found) == [("ann", "cy")]
    assert found["ann", "cy"].compared == "code, own names abstracted"
    assert found["ann", "cy"].similarity >= 0.9
    assert not found["ann", "cy"].model  # no model solution given: nothing to compare with


def test_honest_different_answers_are_not_flagged():
    found = _find({"ann": MODEL, "dee": HONEST, "eli": HONEST_2})
    assert _groups(found) == {}


def test_untouched_stubs_and_short_answers_are_not_flagged():
    untouched = STUB.replace("# your answer", "#  your answer")  # re-saved, spacing changed
    found = _find({"eve": STUB, "fay": untouched, "gus": SHORT, "hal": SHORT + "  # mine"})
    assert _groups(found) == {}
    assert len([t for line in code_tokens(SHORT) for t in line[0]]) < MIN_TOKENS  # why gus is not


def test_three_students_with_one_answer_are_one_group_and_marked_as_the_model():
    found = _groups(_find({"ann": MODEL, "bo": SAME, "cy": RENAMED, "dee": HONEST}))
    assert list(found) == [("ann", "bo", "cy")]
    group = found["ann", "bo", "cy"]
    assert group.compared == "code, own names abstracted"  # the weakest pair: cy against the others
    assert group.model and "model solution" in group.note()


def test_written_answers_are_compared_by_their_words():
    found = _groups(_find({"ann": HONEST, "bo": HONEST_2, "cy": STUB},
                          {"ann": WRITTEN, "bo": WRITTEN_COPY, "cy": WRITTEN_OWN}), "task4-reasoning")
    assert list(found) == [("ann", "bo")]
    assert found["ann", "bo"].similarity >= 0.99 and found["ann", "bo"].compared == "written answer, words"
    assert found["ann", "bo"].task == "written answer after Task 4"


def test_fingerprints_find_a_shared_passage_and_ignore_the_rest():
    base = [f"t{i}" for i in range(40)]
    other = [f"u{i}" for i in range(40)]
    shared = fingerprints(base) & fingerprints(other[:20] + base[10:10 + copies.K + copies.WINDOW - 1])
    assert shared  # a run of K + WINDOW - 1 tokens is always found
    assert not fingerprints(base) & fingerprints(other)


def test_a_notebook_that_is_a_link_too_large_or_not_json_is_not_read(tmp_path):
    good = tmp_path / "a.ipynb"
    nbformat.write(_notebook(MODEL), good)
    assert copies.read_notebook_json(good)["cells"]
    link = tmp_path / "b.ipynb"
    link.symlink_to(good)
    assert copies.read_notebook_json(link) is None
    assert copies.read_notebook_json(good, limit=100) is None
    (tmp_path / "c.ipynb").write_text("{not json")
    assert copies.read_notebook_json(tmp_path / "c.ipynb") is None


def test_the_class_report_lists_possible_copies_per_task(tmp_path, monkeypatch):
    """The report from a course folder (release, source, submitted) and no graded class."""
    from labkit.instructor import grade_report
    from labkit.instructor.grade_report import build_report, write_report

    root = tmp_path / "course"
    for where, nb in (("release", _notebook()), ("source", _notebook(MODEL, WRITTEN))):
        (root / where / ASSIGNMENT).mkdir(parents=True)
        nbformat.write(nb, root / where / ASSIGNMENT / NAME)
    answers = {"ann": MODEL, "bo": SAME, "dee": HONEST, "eve": STUB}
    for student, answer in answers.items():
        (root / "submitted" / student / ASSIGNMENT).mkdir(parents=True)
        nbformat.write(_notebook(answer), root / "submitted" / student / ASSIGNMENT / NAME)
    students = sorted(answers)
    monkeypatch.setattr(grade_report, "_gradebook", lambda root, students: (
        {s: {} for s in students}, {s: (None, None) for s in students}))
    report = build_report(root, students, {}, {"bo": "Bo Smith_123_assignsubmission_file"})
    assert [(c.task, c.students) for c in report.copies] == [("Task 4", ("ann", "bo"))]
    flagged = [(i.student, i.cell) for i in report.integrity if i.kind == "possible copy"]
    assert flagged == [("ann", "task4-answer"), ("bo", "task4-answer")]
    ann = next(i for i in report.integrity if i.student == "ann")
    assert "bo (Bo Smith_123_assignsubmission_file)" in ann.detail and "100%" in ann.detail
    paths = write_report(root, report)
    with open(paths["copies.csv"], encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [(r["task"], r["students"], r["folders"], float(r["similarity"])) for r in rows] == [
        ("Task 4", "ann bo", "ann Bo Smith_123_assignsubmission_file", 1.0)]
    page = paths["report.md"].read_text(encoding="utf-8")
    assert "## Possible copies" in page
    assert "**ann**, **bo** (Bo Smith_123_assignsubmission_file): 100% alike" in page
    assert "Possible copies" in paths["report.html"].read_text(encoding="utf-8")
    students_csv = {r["student"]: r["integrity"] for r in csv.DictReader(open(paths["students.csv"]))}
    assert students_csv["ann"] == "possible copy: 1" and students_csv["dee"] == ""


def test_the_command_summary_names_each_group(tmp_path):
    from labkit.instructor.grade import GradeRun, summary
    from labkit.instructor.grade_report import ClassReport

    group = copies.Copy("Task 4", NAME, "task4-answer", ("ann", "bo"), 0.93, "code, own names abstracted", 80)
    report = ClassReport((), ("ann", "bo"), {}, {}, (), {}, (), copies=(group,))
    text = summary(GradeRun(tmp_path, False, ("ann", "bo"), (), {}, {}, report))
    assert "possible copies: 1 group(s)" in text
    assert "Task 4: ann, bo (93% alike, code, own names abstracted)" in text
    assert "possible copies" not in summary(GradeRun(tmp_path, False, (), (), {}, {},
                                                     ClassReport((), (), {}, {}, (), {}, ())))
