"""The class at a glance: totals from nbgrader's gradebook, their distribution, who passed, who
handed in nothing.

Compute and draw are apart: :func:`class_summary` gives a :class:`ClassSummary` (numbers only,
read from the gradebook through nbgrader's API), :func:`plot_totals` draws it as one figure
(``grading_totals.png``) that reads without the report's text, and :func:`summary_rows` gives
the same numbers as the table ``grading_totals.csv``.

"Handed in nothing" means every released notebook is missing from the student's submission or
untouched (:func:`untouched`: each answer cell as it was released).  Such a student is graded
like any other (the gradebook holds their 0 points); the summary names them.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from itertools import pairwise
from pathlib import Path

from .nbgrader_course import ASSIGNMENT

__all__ = ["ClassSummary", "class_summary", "gradebook_totals", "plot_totals", "summary_rows",
           "untouched", "default_pass_mark", "PASS_SHARE", "BINS"]

#: the default pass mark, as a share of the assignment's points
PASS_SHARE = 0.5
#: at most this many bars in the histogram of totals
BINS = 10


@dataclasses.dataclass(frozen=True)
class ClassSummary:
    """The class's totals and what they say.

    Attributes
    ----------
    totals : dict
        Student -> total points in the gradebook (students without a submission there are left
        out and listed in ``ungraded``).
    max_score : float
        The assignment's points.
    pass_mark : float
        Points at or above which a total counts as passed (``grade --pass-mark``).
    nothing : tuple of str
        Students who handed in nothing (every notebook missing or untouched).
    ungraded : tuple of str
        Students the gradebook holds no total for.
    edges : tuple of float
        The histogram's bin edges, from 0 to ``max_score``; ``counts`` the students per bin (a
        bin holds its lower edge; the last also its upper one), ``passed_counts`` of them those at
        or above the pass mark.
    """

    totals: dict
    max_score: float
    pass_mark: float
    nothing: tuple[str, ...] = ()
    ungraded: tuple[str, ...] = ()
    edges: tuple[float, ...] = ()
    counts: tuple[int, ...] = ()
    passed_counts: tuple[int, ...] = ()

    @property
    def graded(self) -> int:
        return len(self.totals)

    @property
    def mean(self) -> float | None:
        return statistics.fmean(self.totals.values()) if self.totals else None

    @property
    def median(self) -> float | None:
        return statistics.median(self.totals.values()) if self.totals else None

    @property
    def passed(self) -> tuple[str, ...]:
        return tuple(s for s, t in self.totals.items() if t >= self.pass_mark - 1e-9)

    @property
    def share_passed(self) -> float | None:
        return len(self.passed) / len(self.totals) if self.totals else None


def default_pass_mark(max_score: float) -> float:
    """The pass mark when the instructor sets none: :data:`PASS_SHARE` of the points."""
    return PASS_SHARE * max_score


def untouched(released, submitted) -> bool:
    """True when every answer cell (nbgrader ``solution``) of ``submitted`` is as in ``released``.

    Cells are matched by grade id (an answer cell deleted counts as unchanged); a release
    without answer cells has nothing to attempt, so it is never untouched.  Whitespace at either
    end of a cell does not count.
    """
    def answers(nb):
        out = {}
        for cell in nb.cells:
            meta = cell.get("metadata", {}).get("nbgrader")
            if isinstance(meta, dict) and meta.get("solution") and isinstance(meta.get("grade_id"), str):
                out.setdefault(meta["grade_id"], cell.get("source", "").strip())
        return out

    mine, given = answers(submitted), answers(released)
    if not given:
        return False
    return all(mine.get(gid, src) == src for gid, src in given.items())


def gradebook_totals(root: Path, students) -> tuple[dict, float]:
    """Student -> total points, and the assignment's points, read from ``COURSE/gradebook.db``
    with nbgrader's API (a student without a submission there is left out)."""
    from nbgrader.api import Gradebook, MissingEntry

    totals = {}
    with Gradebook(f"sqlite:///{Path(root) / 'gradebook.db'}") as gb:
        top = float(gb.find_assignment(ASSIGNMENT).max_score)
        for student in students:
            try:
                totals[student] = float(gb.find_submission(ASSIGNMENT, student).score)
            except MissingEntry:
                continue
    return totals, top


def class_summary(totals: dict, max_score: float, pass_mark: float | None = None,
                  nothing=(), students=None) -> ClassSummary:
    """The summary of ``totals`` (student -> points, from :func:`gradebook_totals`).

    ``pass_mark`` None: :func:`default_pass_mark`.  ``students``: everyone in the course (those
    without a total are listed as ungraded).
    """
    mark = default_pass_mark(max_score) if pass_mark is None else float(pass_mark)
    top = max(float(max_score), max(totals.values(), default=0.0))
    edges = _edges(top)
    counts = [0] * (len(edges) - 1)
    passed = [0] * (len(edges) - 1)
    for t in totals.values():
        i = next((k for k in range(len(counts)) if t < edges[k + 1]), len(counts) - 1)
        counts[i] += 1
        passed[i] += t >= mark - 1e-9
    ungraded = tuple(s for s in (students or ()) if s not in totals)
    return ClassSummary(dict(totals), float(max_score), mark, tuple(nothing), ungraded, tuple(edges),
                        tuple(counts), tuple(passed))


def _edges(top: float) -> list[float]:
    """Bin edges from 0 to ``top``: whole points per bin when the points are few, else
    :data:`BINS` bins of a round width."""
    if top <= 0:
        return [0.0, 1.0]
    width = max(1.0, top / BINS)
    for step in (1, 2, 2.5, 5, 10, 20, 25, 50, 100):
        if step >= width:
            width = step
            break
    n = max(1, math.ceil(top / width - 1e-9))
    return [round(i * width, 9) for i in range(n)] + [float(top)]


def summary_rows(s: ClassSummary) -> list[dict]:
    """The numbers of :func:`plot_totals` as rows of (what, value) for ``grading_totals.csv``."""
    def num(x):
        return "" if x is None else f"{x:g}"

    rows = [("students graded", s.graded), ("points", num(s.max_score)), ("mean", num(s.mean)),
            ("median", num(s.median)), ("pass mark", num(s.pass_mark)),
            ("passed (at or above the pass mark)", len(s.passed)),
            ("share passed", "" if s.share_passed is None else f"{s.share_passed:.4f}"),
            ("handed in nothing", " ".join(s.nothing)), ("no total in the gradebook", " ".join(s.ungraded))]
    last = len(s.counts) - 1
    rows += [(f"totals >= {lo:g} and {'<=' if i == last else '<'} {hi:g}", n)
             for i, ((lo, hi), n) in enumerate(zip(pairwise(s.edges), s.counts, strict=True))]
    return [{"what": w, "value": v} for w, v in rows]


def plot_totals(s: ClassSummary):
    """One figure: the histogram of totals with the mean, the median and the pass mark drawn, the
    share passed in the title and the students who handed in nothing named under it."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(8, 4.6), layout="constrained")
    ax = fig.add_subplot()
    widths = [b - a for a, b in pairwise(s.edges)]
    below = [n - p for n, p in zip(s.counts, s.passed_counts, strict=True)]
    ax.bar(s.edges[:-1], below, width=widths, align="edge", color="#c62828", edgecolor="white",
           label="students below the pass mark")
    bars = ax.bar(s.edges[:-1], s.passed_counts, bottom=below, width=widths, align="edge",
                  color="#2e7d32", edgecolor="white", label="students at or above it")
    ax.bar_label(bars, labels=[str(n) if n else "" for n in s.counts], fontsize=9)
    lines = [(s.pass_mark, "black", "-", f"pass mark {s.pass_mark:g}")]
    if s.mean is not None:
        lines += [(s.mean, "#1565c0", "--", f"mean {s.mean:.1f}"),
                  (s.median, "#6a1b9a", ":", f"median {s.median:g}")]
    for x, colour, style, label in lines:
        ax.axvline(x, color=colour, linestyle=style, linewidth=2, label=label)
    ax.set_xlim(0, max(s.edges[-1], s.pass_mark))
    ax.set_ylim(0, max(max(s.counts, default=0) * 1.2, 1))
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(f"total points (of {s.max_score:g})")
    ax.set_ylabel("students")
    share = "no student graded" if s.share_passed is None else \
        f"{len(s.passed)} of {s.graded} ({s.share_passed:.0%}) at or above the pass mark"
    ax.set_title(f"Class totals: {share}", fontsize=11)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8, frameon=False)
    if s.nothing:
        names = ", ".join(s.nothing)
        names = names if len(names) <= 110 else names[:107] + "..."
        fig.supxlabel(f"handed in nothing ({len(s.nothing)}): {names}", fontsize=9, color="#c62828")
    else:
        fig.supxlabel("every student handed in some work", fontsize=9)
    return fig


def pass_mark_setting(state: dict, value, state_file: Path) -> tuple[float | None, bool]:
    """The pass mark in points: ``value`` (``grade --pass-mark``, then kept in the grading state as
    ``pass_mark``), else the state's, else None (half the points); and whether the state changed."""
    from . import InstructorError

    def ok(x):
        return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and x >= 0

    if value is not None:
        if not ok(value):
            raise InstructorError(f"--pass-mark must be a number of points, 0 or more, got {value!r}")
        changed = state.get("pass_mark") != value
        state["pass_mark"] = value
        return float(value), changed
    kept = state.get("pass_mark")
    if kept is None:
        return None, False
    if not ok(kept):
        raise InstructorError(f"the grading state {state_file}: the entry 'pass_mark' is {kept!r}, not a "
                              "number of points, 0 or more (changed by hand or damaged); delete that "
                              "entry to use half the points, or give --pass-mark POINTS")
    return float(kept), False


def check_pass_mark(root: Path, mark: float | None) -> None:
    """Refuse a pass mark above the assignment's points (read from the gradebook)."""
    if mark is None:
        return
    from nbgrader.api import Gradebook, MissingEntry

    from . import InstructorError

    with Gradebook(f"sqlite:///{Path(root) / 'gradebook.db'}") as gb:
        try:
            top = float(gb.find_assignment(ASSIGNMENT).max_score)
        except MissingEntry:
            return
    if mark > top + 1e-9:
        raise InstructorError(f"--pass-mark {mark:g} is above the assignment's {top:g} points: give a "
                              f"mark from 0 to {top:g} (default: half the points, "
                              f"{default_pass_mark(top):g})")
