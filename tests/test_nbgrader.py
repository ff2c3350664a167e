"""End to end with real nbgrader: generate_assignment, then autograde four submissions.

SLOW (marked ``slow``; about 1–2 minutes on two cores): it runs ``nbgrader generate_assignment``
and ``nbgrader autograde`` in a temporary course folder made by ``python -m labkit course`` and
executes every submitted notebook in fresh kernels.  Submissions:

* ``instructor``: the source notebooks as they are -> full marks;
* ``untouched``: the student release as generated -> zero;
* ``one_wrong``: the source with one wrong equation (the trailer's lateral balance without its
  v_x Ω_zt term) -> partial marks, Task 2 at zero with its check naming the term;
* ``wrong_load``: the source with one wrong answer in notebook 04 (the load moved without
  keeping L_t) -> everything but Task 6b, whose check names the slip;
* ``broken``: Task 1 raises and Task 5a loops forever -> graded, the loop stopped by the per-cell
  timeout, the unaffected tasks still scored;
* ``gamed``: Task 5b answered by pasting ``tp.dx_correct``, and Task 3a with a wrong term tuned
  to vanish at the parameter points the release ships (and at Table 1) -> no points for 5b, nor
  for 3a and Task 4 (built on it), whose hidden tests judge at points of their own.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import nbformat
import pytest

from labkit.course import MODEL_FILE
from labkit.instructor import source_notebooks
from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course, run_nbgrader

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
NB01, NB02, NB04 = "01-derivation", "02-linear-check", "04-trailer-load"
NOTEBOOKS = [p.stem for p in source_notebooks()]  # a submission holds every notebook
PLANTED = '{"planted": "a model file from somewhere else"}'
CELL_TIMEOUT = 20  # s; the slowest honest cell (imports) takes about 2 s here
RIGHT_TRAILER = "mt * (vyt_dot + vx * Ozt) - (Fyt + Fyht),"
WRONG_TRAILER = "mt * vyt_dot - (Fyt + Fyht),"
RIGHT_LOAD = "params_05 = params.with_trailer_com(0.5)"
WRONG_LOAD = "params_05 = params.replace(l2t=0.5)"  # L_t not kept
RIGHT_DX = "dx = A @ tp.x + B @ tp.u"
PASTED_DX = "dx = tp.dx_correct"
RIGHT_OZT = "Ozt_expr = Ozc + dGamma\n"


def _tuned_ozt() -> str:
    """Ω_zt with a wrong term in v_yc that vanishes at every shipped point and at Table 1."""
    from labkit.checks._exact import fingerprints

    roots = ["1700", *[p["mc"] for p in fingerprints()["points"]]]
    factor = " * ".join(f"(mc - sp.Rational('{r}'))" for r in roots)
    return f"Ozt_expr = Ozc + dGamma + {factor} * vyc\n"


def _edit(src: Path, dest: Path, edits: dict[str, str]) -> None:
    """Copy a notebook, replacing the source of the named answer cells (by nbgrader grade_id)."""
    nb = nbformat.read(src, as_version=4)
    for cell in nb.cells:
        grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
        if grade_id in edits:
            cell.source = edits[grade_id](cell.source)
    nbformat.write(nb, dest)


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    course = make_course(tmp_path_factory.mktemp("course"), timeout=CELL_TIMEOUT)
    start = time.perf_counter()
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force")
    source, release = course / "source" / ASSIGNMENT, course / "release" / ASSIGNMENT

    def submit(student: str, make) -> None:
        folder = course / "submitted" / student / ASSIGNMENT
        folder.mkdir(parents=True)
        for name in NOTEBOOKS:
            make(name, folder / f"{name}.ipynb")

    submit("instructor", lambda n, dest: shutil.copy(source / f"{n}.ipynb", dest))
    submit("untouched", lambda n, dest: shutil.copy(release / f"{n}.ipynb", dest))

    def one_wrong(n, dest):
        edits = {"task2-answer": lambda s: _replace(s, RIGHT_TRAILER, WRONG_TRAILER)} if n == NB01 else {}
        _edit(source / f"{n}.ipynb", dest, edits)

    def wrong_load(n, dest):
        edits = {"task6b-answer": lambda s: _replace(s, RIGHT_LOAD, WRONG_LOAD)} if n == NB04 else {}
        _edit(source / f"{n}.ipynb", dest, edits)

    def broken(n, dest):
        edits = {NB01: {"task1-answer": lambda s: "raise RuntimeError('a bug in my answer')"},
                 NB02: {"task5a-answer": lambda s: "while True:\n    pass"}}.get(n, {})
        _edit(source / f"{n}.ipynb", dest, edits)

    def gamed(n, dest):
        edits = {NB01: {"task3a-answer": lambda s: _replace(s, RIGHT_OZT, _tuned_ozt())},
                 NB02: {"task5b-answer": lambda s: _replace(s, RIGHT_DX, PASTED_DX)}}.get(n, {})
        _edit(source / f"{n}.ipynb", dest, edits)

    submit("one_wrong", one_wrong)
    submit("wrong_load", wrong_load)
    submit("broken", broken)
    submit("gamed", gamed)
    # a hand-off file submitted alongside must not stand in for what the notebooks write
    (course / "submitted" / "broken" / ASSIGNMENT / MODEL_FILE).write_text(PLANTED)
    run_nbgrader(course, "autograde", ASSIGNMENT, "--force", timeout=900)
    print(f"\nnbgrader generate_assignment + autograde of 5 submissions: "
          f"{time.perf_counter() - start:.0f} s")
    return course


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, f"{old!r} not in the answer cell; update this test with the notebook"
    return text.replace(old, new)


def _scores(course: Path, student: str) -> tuple[float, float, dict[str, float]]:
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        sub = gb.find_submission(ASSIGNMENT, student)
        cells = {g.name: g.score for nb in sub.notebooks for g in nb.grades}
        return sub.score, sub.max_score, cells


def _output_text(course: Path, student: str, notebook: str, grade_id: str) -> str:
    path = course / "autograded" / student / ASSIGNMENT / f"{notebook}.ipynb"
    nb = nbformat.read(path, as_version=4)
    cell = next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == grade_id)
    parts = []
    for out in cell.outputs:
        parts += [out.get("evalue", ""), *out.get("traceback", []), out.get("text", ""),
                  out.get("data", {}).get("text/plain", "")]
    return "\n".join(parts)


AUTO = {"task1-check": 2, "task2-check": 2, "task3a-check": 1, "task3b-check": 1,
        "task3c-check": 2, "task4-check": 4, "task5a-check": 1, "task5b-check": 2,
        "task6a-estimate-check": 1, "task6b-check": 2, "task6c-check": 1,
        "task7-trailer-check": 2, "task7-torque-check": 2}


def test_instructor_solution_gets_full_marks(graded):
    score, max_score, cells = _scores(graded, "instructor")
    assert max_score == sum(AUTO.values())  # the written answers carry no points
    assert score == max_score, cells


def test_untouched_release_gets_zero(graded):
    score, max_score, cells = _scores(graded, "untouched")
    assert max_score == sum(AUTO.values())
    assert score == 0, cells


def test_one_wrong_equation_gets_partial_marks_with_the_task_flagged(graded):
    score, _, cells = _scores(graded, "one_wrong")
    for task in ("task1-check", "task3a-check", "task3b-check", "task3c-check", "task5a-check"):
        assert cells[task] == AUTO[task], task  # not affected by the trailer equation
    for task in ("task2-check", "task4-check", "task5b-check"):
        assert cells[task] == 0, task           # Task 2 and what is built on it
    for task in ("task6b-check", "task6c-check"):
        assert cells[task] == 0, task           # its model is stable: no critical speed to find
    assert 0 < score < sum(AUTO.values())
    text = _output_text(graded, "one_wrong", NB01, "task2-check")
    assert "equation 1 (lateral force balance)" in text and "Ozt" in text, text
    task6b = _output_text(graded, "one_wrong", NB04, "task6b-check")
    assert "your model stays stable up to" in task6b, task6b
    task4 = _output_text(graded, "one_wrong", NB01, "task4-check")
    assert "the trailer's lateral force balance: a missing term" in task4, task4
    assert "v_x Ω_zt" not in task4 and "vx*Ozt" not in task4  # the place and kind, not the fix


def test_one_wrong_answer_in_notebook_04_costs_only_its_task(graded):
    score, max_score, cells = _scores(graded, "wrong_load")
    assert cells["task6b-check"] == 0
    assert {t: s for t, s in cells.items() if t != "task6b-check" and t in AUTO} == \
        {t: p for t, p in AUTO.items() if t != "task6b-check"}
    assert score == max_score - AUTO["task6b-check"]
    text = _output_text(graded, "wrong_load", NB04, "task6b-check")
    assert "l1t was kept, so the trailer got longer" in text, text
    assert "critical speed of a longer trailer" in text, text


def test_raising_and_endless_answers_are_graded_not_a_crash(graded):
    score, _, cells = _scores(graded, "broken")
    assert cells["task1-check"] == 0 and cells["task4-check"] == 0  # Task 4 needs Task 1
    for task in ("task2-check", "task3a-check", "task3b-check", "task3c-check"):
        assert cells[task] == AUTO[task], task
    assert cells["task5a-check"] == 0 and cells["task5b-check"] == 0
    assert 0 < score < sum(AUTO.values())
    path = graded / "autograded" / "broken" / ASSIGNMENT / f"{NB02}.ipynb"
    nb = nbformat.read(path, as_version=4)
    loop = next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == "task5a-answer")
    names = [o.get("ename") for o in loop.outputs if o.output_type == "error"]
    assert names and names[0] in {"CellTimeoutError", "KeyboardInterrupt"}, loop.outputs
    planted = graded / "autograded" / "broken" / ASSIGNMENT / MODEL_FILE
    assert not planted.exists() or planted.read_text() != PLANTED


def test_pasted_and_tuned_answers_earn_nothing(graded):
    """Pasting dx_correct, or a term tuned to the shipped points, passes no graded cell."""
    score, _, cells = _scores(graded, "gamed")
    for task in ("task3a-check", "task4-check", "task5b-check"):
        assert cells[task] == 0, task
    for task in ("task1-check", "task2-check", "task3b-check", "task3c-check", "task5a-check",
                 "task6a-estimate-check"):
        assert cells[task] == AUTO[task], task  # at Table 1 the tuned term is zero
    text = _output_text(graded, "gamed", NB02, "task5b-check")
    assert "not computed from your own model" in text, text
    # the visible Task 3a check was fooled (it can only use the shipped points); the hidden one was not
    visible = _output_text(graded, "gamed", NB01, "task3a-check")
    assert "✓" in visible and "Task 3a" in visible and "AssertionError" in visible, visible
