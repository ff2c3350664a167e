"""No answer on the page (issue 26): nothing a notebook prints shows a task's answer before that
task's own check has passed.

The answers are the ones the solution cells compute (``tests.solutions``, Table 1): the critical
speed of Task 6a, 6b and 6c to 0.1 m/s and its kind word next to it, and for Task 7b weights on
the scale of the solution's (within a factor 3).  Two views of the same rule:

* the committed, executed source notebooks 03–05, in which every check passes: the text outputs
  of the cells *above* each task's check cell hold none of that task's answers;
* notebooks 04 and 05 executed as a student meets them, answer cells left at their stubs (no
  check passes, the run goes on past the failing checks): no text output anywhere holds an answer
  of that notebook's tasks, so the cells below a check show the answer only once it has passed
  (``checks.shown_after``).  This run takes a few minutes (``slow``).

Only text is searched (stream and ``text/plain`` outputs, which include printed tables); a figure
is a PNG, and an animation is only shown once its task has passed.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import nbformat
import pytest

import labkit
from tests import reference, solutions

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"
#: notebook -> {grade id of a check cell: task}
TASKS = {"03-stability.ipynb": {"task6a-estimate-check": "6a"},
         "04-trailer-load.ipynb": {"task6b-check": "6b", "task6c-check": "6c"},
         "05-lqr.ipynb": {"task7-trailer-check": "7a", "task7-torque-check": "7b"}}
#: how near a printed number may come to an answer weight before it counts as the answer's scale
WEIGHT_FACTOR = 3.0
#: how many characters after a speed the kind word may follow to count as "next to" it
KIND_WINDOW = 60
_NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def _answers() -> dict[str, dict]:
    """task -> {"speed": v, "kind": word} or {"weights": [...]}, as the solution cells compute."""
    a = solutions.answers()
    crit_0 = labkit.critical_speed(a["task6a-estimate-check"]["model"], labkit.load_params())
    return {
        "6a": {"speed": crit_0.vx, "kind": crit_0.kind},
        "6b": {"speed": a["task6b-check"]["v_crit_05"], "kind": a["task6b-check"]["kind_05"]},
        "6c": {"speed": a["task6c-check"]["v_crit_heavy"], "kind": a["task6c-check"]["kind_heavy"]},
        # Task 7a accepts nearly every weight (the notebook says why): no printed scale betrays it
        "7b": {"weights": [w for w in a["task7-torque-check"]["Q_M"] if w > 0]},
    }


ANSWERS = _answers()


def _texts(cell) -> list[str]:
    out = []
    for o in cell.get("outputs", []):
        if o.get("output_type") == "stream":
            out.append(o.get("text", ""))
        elif "data" in o and "text/plain" in o["data"]:
            out.append(o["data"]["text/plain"])
    return out


def leaks(text: str, task: str) -> list[str]:
    """The places in ``text`` that give the answer of ``task`` away (empty: none)."""
    answer = ANSWERS[task]
    found = []
    for m in _NUMBER.finditer(text):
        try:
            x = float(m.group())
        except ValueError:
            continue
        near = text[m.start():m.end() + KIND_WINDOW]
        if "speed" in answer:
            v = answer["speed"]
            # to 0.1 m/s as printed (rounded or cut), in m/s; or the same speed in km/h to 1 km/h
            if abs(x - v) < 0.1 or abs(x - 3.6 * v) < 1.0 and "km/h" in near[:len(m.group()) + 6]:
                found.append(f"{m.group()} (the speed of Task {task}, {v:.2f} m/s)")
            elif abs(x - v) < 1.0 and re.search(rf"\b{answer['kind']}\b", near):
                found.append(f"{m.group()} … {answer['kind']} (the speed and kind of Task {task})")
        if "weights" in answer and any(1 / WEIGHT_FACTOR <= x / w <= WEIGHT_FACTOR
                                       for w in answer["weights"]):
            found.append(f"{m.group()} (on the scale of the weights of Task {task})")
    return found


def test_the_rule_finds_the_answers_it_is_meant_to_find():
    """The search itself can fail: each answer, written as the notebooks print it, is found."""
    b, c = ANSWERS["6b"], ANSWERS["6c"]
    assert leaks(f"l2t = 0.5 m: {b['speed']:.2f} m/s (133.8 km/h), {b['kind']}", "6b")
    assert leaks(f"critical_speed {c['speed']:8.4f} m/s ({c['kind']})", "6c")
    assert leaks(f"divergent at {c['speed']:.1f} m/s", "6c")
    assert leaks(f"start at {b['speed'] - 0.04:.1f} m/s", "6b")
    assert leaks("Q / R = [1.00e+08 8.21e+08 8.21e+08 3.28e+09]", "7b")
    assert leaks("q1=1e+06, q2=1e+07", "7b")
    # and what is not an answer is not found: another speed, the kind alone, small numbers
    assert not leaks(f"{b['speed'] + 3:.1f} m/s and {b['kind']}", "6c")
    assert not leaks("0.40 Hz, 12 sign changes, 7.4°, 3.18 kN·m, 1835 N·m·s/rad", "7b")
    assert not leaks(str(labkit.critical_speed(reference.model(), labkit.load_params())), "6b")


def _above_checks(nb, grades: dict[str, str]):
    """(task, cell index, text) for each text output above each task's check cell."""
    index = {c.metadata.get("nbgrader", {}).get("grade_id"): i for i, c in enumerate(nb.cells)}
    for grade, task in grades.items():
        assert grade in index, f"no check cell {grade}"
        if task not in ANSWERS:
            continue  # Task 7a: see test_task7a_says_why_its_starting_point_is_enough
        for i, cell in enumerate(nb.cells[:index[grade]]):
            if cell.cell_type == "code":
                for text in _texts(cell):
                    yield task, i, text


@pytest.mark.parametrize("name", sorted(TASKS))
def test_the_executed_notebooks_show_no_answer_above_its_check(name):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    found = [f"{name} cell {i + 1}: {leak}" for task, i, text in _above_checks(nb, TASKS[name])
             for leak in leaks(text, task)]
    assert not found, "\n".join(found)


def test_task7a_says_why_its_starting_point_is_enough():
    """Task 7a's suggested start, Q = I, already passes its check (for Table 1 and every variant
    of the pool, measured when this was written): the task says so and why, instead of leaving
    the starting point as an answer nobody told the student about.  If the check ever asks for
    more, this fails and the sentence must change with it."""
    from labkit import checks, lqr

    params = labkit.load_params()
    gain = lqr.design(reference.model(), params, 30.0, "delta_t", [1, 1, 1, 1]).L
    assert checks.check_lqr_gain(gain, [1, 1, 1, 1], reference.model(), params, "delta_t").passed
    nb = nbformat.read(NOTEBOOKS / "05-lqr.ipynb", as_version=4)
    (task,) = [c.source for c in nb.cells if c.cell_type == "markdown" and "### Task 7a" in c.source]
    prose = " ".join(task.split())
    assert "$Q = I$ already clears it" in prose and "Task 7b" in prose, prose


def unanswered(nb):
    """The notebook as a student meets it: every solution region removed (the stubs stay), the
    hidden tests removed, outputs cleared."""
    cut = re.compile(r"^[ \t]*### BEGIN (SOLUTION|HIDDEN TESTS)\n.*?^[ \t]*### END \1\n?",
                     re.S | re.M)
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.source = cut.sub("", cell.source)
            cell.outputs, cell.execution_count = [], None
    return nb


def test_unanswered_removes_the_solutions_and_keeps_the_stubs():
    nb = unanswered(nbformat.read(NOTEBOOKS / "04-trailer-load.ipynb", as_version=4))
    answer = [c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == "task6b-answer"]
    assert answer and "v_crit_05 = None" in answer[0].source
    assert "SOLUTION" not in answer[0].source and "critical_speed" not in answer[0].source


def run_unanswered(name: str, folder: Path):
    """Execute ``name`` unanswered in ``folder`` (with the reference model saved by "notebook 02"),
    going on past errors, as Run All continued below a failing check would."""
    from nbclient import NotebookClient

    from labkit import saved_work
    from labkit.instructor import execute

    saved_work.save_student_model(reference.model(), folder)
    nb = unanswered(nbformat.read(NOTEBOOKS / name, as_version=4))
    client = NotebookClient(nb, timeout=300, startup_timeout=120, kernel_name="python3",
                            allow_errors=True, resources={"metadata": {"path": str(folder)}})
    with execute._table1():  # the kernel imports this tree's labkit, wherever it runs
        client.execute(env={**os.environ, "PYTHONPATH": str(ROOT)})
    return nb


@pytest.mark.slow
@pytest.mark.parametrize("name", ["04-trailer-load.ipynb", "05-lqr.ipynb"])
def test_no_answer_anywhere_before_its_check_has_passed(name, tmp_path):
    nb = run_unanswered(name, tmp_path)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert errors, "the unanswered checks must fail (else nothing was tested)"
    # the cells that hold an answer back ran without an error and said so
    holding = [c for c in nb.cells if c.cell_type == "code" and "checks.shown_after" in c.source]
    assert holding
    for cell in holding:
        assert not [o for o in cell.outputs if o.get("output_type") == "error"], cell.source
        assert any("has passed its check" in t for t in _texts(cell)), cell.source
    found = [f"{name} cell {i + 1}: {leak}"
             for i, cell in enumerate(nb.cells) if cell.cell_type == "code"
             for text in _texts(cell) for task in TASKS[name].values() if task in ANSWERS
             for leak in leaks(text, task)]
    assert not found, "\n".join(found)
    shutil.rmtree(tmp_path, ignore_errors=True)


# ---------------------------------------------------------------------------------------------
# the switch the notebooks use: checks.shown_after / checks.passed_in_notebook


def test_an_answer_is_shown_only_after_its_check_cell_passed():
    from labkit import checks
    from labkit.checks.control import _TITLES
    from labkit.checks.result import CheckResult, forget_checks

    forget_checks()
    title = "Task 6b (critical speed with the load moved forward)"
    hidden = checks.shown_after("Task 6b", "37.16 m/s, divergent")
    assert "37.16" not in hidden and "Task 6b" in hidden and "check" in hidden
    CheckResult(title, True, "right").require()
    assert checks.shown_after("Task 6b", "37.16 m/s, divergent") == "37.16 m/s, divergent"
    assert not checks.passed_in_notebook("Task 6c")  # another task's check is not this one's
    with pytest.raises(checks.CheckFailed):  # the answer changed and its check run again
        CheckResult(title, False, "wrong").require()
    assert "37.16" not in checks.shown_after("Task 6b", "37.16 m/s, divergent")
    # the two checks of Task 7 share their number: 7a's pass does not show 7b's answer
    CheckResult(_TITLES["delta_t"], True, "right").require()
    assert checks.passed_in_notebook("Task 7a") and not checks.passed_in_notebook("Task 7b")
    CheckResult(_TITLES["DeltaM"], True, "right").require()
    assert checks.passed_in_notebook("Task 7b")
    assert checks.shown_after(None, "no task's answer") == "no task's answer"
    # a check result that is only looked at (not a check cell's require) shows nothing
    forget_checks()
    CheckResult(title, True, "right")
    assert not checks.passed_in_notebook("Task 6b")
    with pytest.raises(ValueError, match="written like 'Task 6b'"):
        checks.passed_in_notebook("6b")
    forget_checks()
