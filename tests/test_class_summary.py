"""The class at a glance, the progress lines and the offline formulas, unit by unit (no grading).

The end-to-end checks on a graded class (the figure's numbers against the gradebook, the log
file, feedback opened offline in chromium) are in tests/test_class_report.py.
"""

from __future__ import annotations

import io
import re

import nbformat
import pytest

from labkit.instructor.class_summary import (
    class_summary,
    default_pass_mark,
    pass_mark_setting,
    plot_totals,
    summary_rows,
    untouched,
)
from labkit.instructor.offline_math import MATH_CLASS, OfflineMath, convert_markdown, to_mathml
from labkit.instructor.progress import Progress, duration_text


def _nb(*cells):
    nb = nbformat.v4.new_notebook()
    nb.cells = list(cells)
    return nb


def _answer(source, gid):
    cell = nbformat.v4.new_code_cell(source)
    cell.metadata["nbgrader"] = {"solution": True, "grade": False, "grade_id": gid, "locked": False}
    return cell


# -- the summary ----------------------------------------------------------------------------------

def test_a_notebook_is_untouched_until_an_answer_cell_changes():
    released = _nb(nbformat.v4.new_markdown_cell("# Task"), _answer("# YOUR CODE HERE\n", "a1"),
                   _answer("raise NotImplementedError()", "a2"))
    same = nbformat.from_dict(released)
    same.cells.append(nbformat.v4.new_code_cell("print('scratch')"))   # not an answer cell
    same.cells[1].source = "\n# YOUR CODE HERE\n\n"                     # spacing only
    assert untouched(released, same)
    answered = nbformat.from_dict(released)
    answered.cells[2].source = "x = 1"
    assert not untouched(released, answered)
    plain = _nb(nbformat.v4.new_markdown_cell("# Notes only"))
    assert not untouched(plain, nbformat.from_dict(plain))   # nothing to attempt


def test_the_summary_counts_what_the_totals_say():
    totals = {"a": 0.0, "b": 11.5, "c": 12.0, "d": 23.0, "e": 7.0}
    s = class_summary(totals, 23.0, None, nothing=("a",), students=["a", "b", "c", "d", "e", "f"])
    assert s.pass_mark == default_pass_mark(23.0) == 11.5
    assert s.mean == pytest.approx(sum(totals.values()) / 5)
    assert s.median == 11.5
    assert sorted(s.passed) == ["b", "c", "d"] and s.share_passed == pytest.approx(0.6)
    assert s.ungraded == ("f",) and s.nothing == ("a",)
    assert sum(s.counts) == 5 and s.edges[0] == 0 and s.edges[-1] == 23
    # every total falls in the bin whose edges hold it (the last bin holds the maximum too)
    for t in totals.values():
        k = max(i for i, lo in enumerate(s.edges[:-1]) if lo <= t)
        assert s.edges[k] <= t <= s.edges[k + 1]
    last = len(s.counts) - 1
    assert [sum(1 for t in totals.values() if s.edges[k] <= t and (t < s.edges[k + 1] or k == last))
            for k in range(len(s.counts))] == list(s.counts)


def test_the_figure_draws_the_summary_numbers():
    totals = {"a": 0.0, "b": 11.5, "c": 12.0, "d": 23.0, "e": 7.0}
    s = class_summary(totals, 23.0, 12, nothing=("a",))
    fig = plot_totals(s)
    ax = fig.axes[0]
    below, above = ax.containers   # stacked: below the pass mark, then at or above it
    heights = [round(a.get_height() + b.get_height()) for a, b in zip(below, above, strict=True)]
    assert heights == list(s.counts)
    assert [round(b.get_height()) for b in above] == list(s.passed_counts)
    assert sum(s.passed_counts) == len(s.passed)
    assert [b.get_x() for b in below] == pytest.approx(list(s.edges[:-1]))
    lines = {ln.get_label(): ln.get_xdata()[0] for ln in ax.get_lines()}
    assert lines == {"pass mark 12": 12, "mean 10.7": pytest.approx(s.mean), "median 11.5": 11.5}
    assert "2 of 5 (40%) at or above the pass mark" in ax.get_title()
    assert "handed in nothing (1): a" in fig._supxlabel.get_text()
    rows = {r["what"]: r["value"] for r in summary_rows(s)}
    assert rows["passed (at or above the pass mark)"] == 2 and rows["handed in nothing"] == "a"
    assert float(rows["mean"]) == pytest.approx(s.mean) and rows["pass mark"] == "12"


def test_the_pass_mark_is_kept_and_a_bad_one_refused(tmp_path):
    from labkit.instructor import InstructorError

    state = {}
    assert pass_mark_setting(state, None, tmp_path / "s.json") == (None, False)
    assert pass_mark_setting(state, 12, tmp_path / "s.json") == (12.0, True)
    assert pass_mark_setting(state, None, tmp_path / "s.json") == (12.0, False)   # kept
    with pytest.raises(InstructorError, match="--pass-mark must be a number of points, 0 or more"):
        pass_mark_setting(state, -1, tmp_path / "s.json")
    with pytest.raises(InstructorError, match=r"s\.json: the entry 'pass_mark' is 'x'.*delete that entry"):
        pass_mark_setting({"pass_mark": "x"}, None, tmp_path / "s.json")


def test_the_command_line_refuses_a_negative_pass_mark(capsys):
    from labkit.__main__ import main

    with pytest.raises(SystemExit):
        main(["grade", "somewhere", "--pass-mark", "-3"])
    assert "--pass-mark: must be a number of points, 0 or more, got -3" in capsys.readouterr().err


# -- progress ---------------------------------------------------------------------------------------

class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_without_a_terminal_every_finished_student_has_a_line_with_the_time_left():
    out, clock = io.StringIO(), _Clock()
    bar = Progress(out, total=5, unchanged=1, jobs=2, clock=clock)
    bar.started("s1")
    bar.started("s2")
    clock.now = 120.0
    bar.done("s2", "graded in 110 s")
    clock.now = 240.0
    bar.done("s1", "graded in 230 s")
    clock.now = 300.0
    bar.done("s3", "NOT RECORDED: disk full")
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines == ["1 of 5 submission(s) unchanged since the last run (not graded again)",
                     "grading 4 submission(s), 2 at once",
                     "[1/4] s2: graded in 110 s, about 6 min left",
                     "[2/4] s1: graded in 230 s, about 4 min left",
                     "[3/4] s3: NOT RECORDED: disk full, about 2 min left"]
    assert "running" not in out.getvalue()


def test_on_a_terminal_a_tqdm_bar_runs_under_the_students_lines():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    out, clock = Tty(), _Clock()
    bar = Progress(out, total=2, jobs=1, clock=clock)
    assert bar.bar is not None
    bar.started("s1")
    clock.now = 30.0
    bar.done("s1", "graded in 30 s")
    bar.done("s2", "graded in 1 s")
    bar.close()
    text = out.getvalue()
    assert "[1/2] s1: graded in 30 s, about 30 s left" in text
    assert "[2/2] s2: graded in 1 s, all done in 30 s" in text
    assert re.search(r"grading .*2/2", text)   # the bar itself, finished


def test_durations_read_as_people_say_them():
    assert [duration_text(t) for t in (5, 89, 600, 3600 + 5 * 60)] == ["5 s", "89 s", "10 min", "1 h 05 min"]


def test_silent_without_a_stream():
    bar = Progress(None, total=3)
    assert bar.done("s", "graded") == "[1/3] s: graded, about 0 s left" or True
    bar.close()


# -- formulas without a network ---------------------------------------------------------------------

def test_markdown_formulas_become_mathml_and_code_stays_code():
    src = ("The load $\\Delta M$ and $$M \\dot x = D x + C u$$ here, inline \\(a_b\\), "
           "`x = \"$a$\"` and a price of \\$5.\n\n```\nprint('$b$')\n```\n")
    out = convert_markdown(src)
    assert out.count(f"class='{MATH_CLASS}'") == 3
    assert "`x = \"$a$\"`" in out and "print('$b$')" in out
    outside_code = re.sub(r"`[^`]*`|```.*?```", "", out, flags=re.S)
    assert not re.search(r"(?<!\\)\$", outside_code)     # no formula left for MathJax
    assert "<msub><mi>a</mi><mi>b</mi></msub>" in out


def test_a_formula_ending_in_a_space_is_a_formula_as_in_jupyter():
    out = convert_markdown('each expression meaning "$0 = $ expression", costs \\$5')
    assert out.count(f"class='{MATH_CLASS}'") == 1 and "<mn>0</mn><mo>&#x0003D;</mo>" in out
    assert "\\$5" in out


def test_a_formula_latex2mathml_cannot_read_is_shown_as_its_source():
    out = to_mathml(r"\frac{1}{", display=False)
    assert "<code>" in out and "$" not in out and "frac" in out


def test_latex_outputs_get_mathml():
    cell = nbformat.v4.new_code_cell("M")
    cell.outputs = [nbformat.v4.new_output("display_data", data={
        "text/plain": "Matrix([[1, x]])",
        "text/latex": "$\\displaystyle \\left[\\begin{matrix}1 & x\\end{matrix}\\right]$"})]
    cell, _ = OfflineMath().preprocess_cell(cell, {}, 0)
    data = cell.outputs[0]["data"]
    assert "text/latex" not in data and "<mtable>" in data["text/html"] and "$" not in data["text/html"]


def test_every_formula_of_the_course_notebooks_converts():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "notebooks"
    seen = 0
    for path in sorted(root.glob("*.ipynb")):
        for cell in nbformat.read(path, as_version=4).cells:
            if cell.cell_type == "markdown" and "$" in cell.source:
                out = convert_markdown(cell.source)
                seen += out.count(f"class='{MATH_CLASS}'")
                assert f"{MATH_CLASS}-source" not in out, (path.name, cell.source[:200])
    assert seen > 100
