"""A tiny class graded end to end (``--no-sandbox``, trusted release notebooks): the class summary
against nbgrader's gradebook, "not attempted", the progress lines and the log file, and a
feedback page opened in chromium with the network blocked.

Three students: ``full01`` hands in notebook 01 answered with the model solution, ``blank01``
hands in notebook 01 as released, ``nothing`` hands in an empty folder.
"""

from __future__ import annotations

import csv
import statistics
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from labkit.instructor.nbgrader_course import ASSIGNMENT

from . import grading_class

pytestmark = pytest.mark.slow
NB01 = grading_class.NB["01"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from labkit.instructor.nbgrader_course import make_course, run_nbgrader

    tmp = tmp_path_factory.mktemp("tiny-class")
    course = make_course(tmp / "course")
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    release = course / "release" / ASSIGNMENT / NB01
    solved = grading_class._solved(course / "source" / ASSIGNMENT / NB01)
    lms = tmp / "lms"
    answered = nbformat.read(release, as_version=4)
    for cell in answered.cells:
        meta = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "code" and meta.get("solution"):
            cell.source = solved[meta["grade_id"]]
    (lms / "full01").mkdir(parents=True)
    nbformat.write(answered, lms / "full01" / NB01)
    (lms / "blank01").mkdir()
    (lms / "blank01" / NB01).write_bytes(release.read_bytes())
    (course / "submitted" / "nothing" / ASSIGNMENT).mkdir(parents=True)   # an empty hand-in
    cmd = [sys.executable, "-m", "labkit", "grade", str(course), "--submissions", str(lms),
           "--no-sandbox", "--jobs", "2", "--pass-mark", "1"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=1500)
    assert run.returncode == 0, run.stderr[-3000:]
    return {"course": course, "stdout": run.stdout, "stderr": run.stderr}


def _gradebook_totals(course: Path) -> tuple[dict, float]:
    """Each student's total summed from the gradebook's grade rows (nbgrader's API), and the points."""
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        top = sum(c.max_score for nb in gb.find_assignment(ASSIGNMENT).notebooks for c in nb.grade_cells)
        totals = {sub.student.id: sum(g.score for nb in sub.notebooks for g in nb.grades)
                  for sub in gb.find_assignment(ASSIGNMENT).submissions}
    return totals, top


def _table(course: Path) -> dict:
    with open(course / "grading_totals.csv", encoding="utf-8") as fh:
        return {r["what"]: r["value"] for r in csv.DictReader(fh)}


def test_the_totals_table_and_figure_hold_the_gradebooks_numbers(tiny):
    from labkit.instructor.class_summary import class_summary, plot_totals

    course = tiny["course"]
    totals, top = _gradebook_totals(course)
    assert sorted(totals) == ["blank01", "full01", "nothing"]
    assert totals["full01"] > 0 and totals["blank01"] == totals["nothing"] == 0
    table = _table(course)
    assert float(table["points"]) == top
    assert int(table["students graded"]) == 3
    assert float(table["mean"]) == pytest.approx(statistics.fmean(totals.values()))
    assert float(table["median"]) == pytest.approx(statistics.median(totals.values()))
    assert float(table["pass mark"]) == 1
    assert int(table["passed (at or above the pass mark)"]) == sum(t >= 1 for t in totals.values()) == 1
    assert float(table["share passed"]) == pytest.approx(1 / 3, abs=1e-4)
    bins = {k: int(v) for k, v in table.items() if k.startswith("totals >=")}
    assert sum(bins.values()) == 3
    for label, n in bins.items():   # each bin's count, recounted from the gradebook's totals
        lo, hi = (float(x.split()[-1]) for x in label.split(" and "))
        inside = [t for t in totals.values() if lo <= t and (t <= hi if "<=" in label else t < hi)]
        assert len(inside) == n, (label, totals)
    assert (course / "grading_totals.png").stat().st_size > 10_000
    # the figure is drawn from these numbers: the same bars, and the lines at mean/median/pass mark
    fig = plot_totals(class_summary(totals, top, 1.0, ("blank01", "nothing")))
    below, above = fig.axes[0].containers
    assert [round(a.get_height() + b.get_height()) for a, b in zip(below, above, strict=True)] == \
        list(bins.values())
    assert sum(round(b.get_height()) for b in above) == 1   # full01, at or above the mark of 1
    report = (course / "grading_report.md").read_text(encoding="utf-8")
    assert f"mean {statistics.fmean(totals.values()):.2f}" in report
    assert "1 of 3 (33%) at or above the pass mark of 1 points" in report
    assert "![class totals](grading_totals.png)" in report


def test_an_untouched_notebook_is_not_attempted_and_such_students_handed_in_nothing(tiny):
    course = tiny["course"]
    table = _table(course)
    assert table["handed in nothing"].split() == ["blank01", "nothing"]
    report = (course / "grading_report.md").read_text(encoding="utf-8")
    assert "- **blank01**, 01-derivation.ipynb" in report
    assert "run the notebooks in order" not in report
    assert "Handed in nothing (every notebook missing or not attempted): blank01, nothing." in report
    from labkit.instructor.gradebook import NOT_ATTEMPTED_TEXT

    blank = (course / "feedback" / "blank01" / ASSIGNMENT / NB01.replace(".ipynb", ".html")).read_text()
    full = (course / "feedback" / "full01" / ASSIGNMENT / NB01.replace(".ipynb", ".html")).read_text()
    assert NOT_ATTEMPTED_TEXT in blank and NOT_ATTEMPTED_TEXT not in full
    assert "not attempted (handed in as released, 1 notebook(s)):\n  blank01: 01-derivation.ipynb" \
        in tiny["stdout"]


def test_a_line_per_finished_student_and_nbgraders_warnings_in_the_log(tiny):
    course, err = tiny["course"], tiny["stderr"]
    done = [ln for ln in err.splitlines() if ln.startswith("[")]
    assert len(done) == 3, err
    assert {ln.split("]")[0] for ln in done} == {"[1/3", "[2/3", "[3/3"}
    assert done[-1].endswith("left") is False and "all done in" in done[-1]
    assert "grading 3 submission(s), 2 at once" in err
    assert "SAWarning" not in err and "Traceback" not in err
    log = (course / "labkit_grading.log").read_text(encoding="utf-8")
    assert "SAWarning" in log
    assert f"log:      {course / 'labkit_grading.log'}" in tiny["stdout"]


def test_the_feedback_has_no_cdn_script_and_its_formulas_are_mathml(tiny):
    page = (tiny["course"] / "feedback" / "full01" / ASSIGNMENT / NB01.replace(".ipynb", ".html")).read_text()
    assert "cdnjs" not in page and "MathJax.Hub" not in page
    assert page.count("<math ") > 50


@pytest.mark.browser
def test_feedback_opened_offline_in_chromium_shows_rendered_math(tiny):
    """No request leaves the machine, and the page's formulas are laid out as MathML (no raw $)."""
    from playwright.sync_api import sync_playwright

    from .labdriver import find_chromium, launch_chromium

    page_path = tiny["course"] / "feedback" / "full01" / ASSIGNMENT / NB01.replace(".ipynb", ".html")
    blocked = []

    def route(r):
        if r.request.url.startswith("file:"):
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    with sync_playwright() as pw:
        browser = launch_chromium(pw, find_chromium())
        try:
            page = browser.new_page()
            page.route("**/*", route)
            page.goto(page_path.as_uri(), wait_until="load", timeout=60_000)
            shown = page.evaluate("""() => {
                const maths = [...document.querySelectorAll('.text_cell_render math')];
                const laid = maths.filter(m => m.getBoundingClientRect().width > 0).length;
                const text = [...document.querySelectorAll('.text_cell_render')]
                    .map(e => e.innerText).join('\\n');
                const mathml = typeof MathMLElement !== 'undefined' && maths.length > 0
                    && maths[0] instanceof MathMLElement;
                return {maths: maths.length, laid, text, mathml};
            }""")
        finally:
            browser.close()
    assert blocked == []
    assert shown["maths"] > 50 and shown["laid"] == shown["maths"] and shown["mathml"]
    assert "$" not in shown["text"], [ln for ln in shown["text"].splitlines() if "$" in ln][:5]
    assert "\\dot" not in shown["text"] and "\\Delta" not in shown["text"]
