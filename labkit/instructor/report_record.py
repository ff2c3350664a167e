"""The class report as data: its tasks, problems, integrity entries and the report itself.

:func:`labkit.instructor.grade_report.build_report` fills a :class:`ClassReport`;
:mod:`labkit.instructor.report_page` and :mod:`labkit.instructor.lms_export` read it.  Kept apart
from both so that neither imports the other (no import cycle); :func:`number_text`, how a number
reads in every table, is here for the same reason.
"""

from __future__ import annotations

import dataclasses
import statistics
from collections import Counter
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .class_summary import ClassSummary
    from .copies import Copy
    from .submissions import Refused

__all__ = ["Task", "Problem", "Integrity", "ClassReport", "NOT_ATTEMPTED", "MISSING",
           "NOT_IMPORTED_CELL", "number_text"]

NOT_ATTEMPTED = "not attempted"   # a notebook handed in as released (no answer cell changed)
MISSING = "missing notebook"


def number_text(x) -> str:
    """A number as the tables show it (``2``, ``1.5``); anything else as its text."""
    return f"{x:g}" if isinstance(x, (int, float)) else str(x)


@dataclasses.dataclass(frozen=True)
class Task:
    """One autograded cell with points: ``label`` from its ``# Check of …`` comment."""

    notebook: str
    grade_id: str
    label: str
    points: float


@dataclasses.dataclass(frozen=True)
class Problem:
    """Something that stopped a student's notebook, and whether the score still stands.

    ``valid`` True: the student's own doing (a timeout, a crash, a missing notebook), graded as
    it is.  False: a fault of the course set-up (the kernel could not start, labkit or the grader
    failed), so the score means nothing until the set-up is fixed and the class graded again.
    """

    student: str
    notebook: str
    kind: str
    reason: str
    valid: bool = True


#: the cell column of an integrity entry for a file or folder that was not imported (a link):
#: no cell of it was read
NOT_IMPORTED_CELL = "(not imported)"


@dataclasses.dataclass(frozen=True)
class Integrity:
    """One thing the sandbox refused or the grader noticed in a submission."""

    student: str
    notebook: str
    cell: str
    kind: str     # an EventKind of the run (records), a ReportKind, or a refused folder's kind
    detail: str


@dataclasses.dataclass(frozen=True)
class ClassReport:
    """The class picture: tasks, scores, problems, failure messages, integrity."""

    tasks: tuple[Task, ...]
    students: tuple[str, ...]
    scores: dict        # student -> {grade_id: score or None}
    totals: dict        # student -> (score, max_score) from the gradebook
    problems: tuple[Problem, ...]
    failures: dict      # grade_id -> [(message, [students])], most common first
    changed: tuple[tuple[str, str, str, str], ...]  # (student, notebook, grade_id, what)
    integrity: tuple[Integrity, ...] = ()
    folders: dict = dataclasses.field(default_factory=dict)   # student -> submission folder name
    unsandboxed: tuple[str, ...] = ()                        # students graded with --no-sandbox
    not_imported: tuple[Refused, ...] = ()                   # folders under DIR not imported, why
    copies: tuple[Copy, ...] = ()                            # possible copies, per answer cell
    bounds: tuple[str, ...] = ()    # how the sandboxes as a whole were bounded (sandbox.bounds)
    roster: object = None   # lms_export.RosterReport: roster, due date, missing/unknown/late students
    summary: ClassSummary | None = None   # the class at a glance (class_summary)

    def not_graded(self, student: str, notebook: str) -> bool:
        """True when a set-up problem makes this notebook's scores meaningless."""
        return any(p.student == student and p.notebook == notebook and not p.valid
                   for p in self.problems)

    def folder(self, student: str) -> str:
        return self.folders.get(student, student)

    def task_rows(self) -> list[dict]:
        """One dict per task: the per-task table."""
        rows = []
        for t in self.tasks:
            got = [self.scores[s].get(t.grade_id) for s in self.students
                   if not self.not_graded(s, t.notebook)]
            got = [g if g is not None else 0.0 for g in got]
            dist = Counter(got)
            rows.append({
                "task": t.label, "notebook": t.notebook, "cell": t.grade_id, "points": number_text(t.points),
                "graded": len(got), "full": sum(g >= t.points for g in got),
                "partial": sum(0 < g < t.points for g in got), "zero": sum(g == 0 for g in got),
                "not_graded": len(self.students) - len(got),
                "mean": f"{statistics.fmean(got):.2f}" if got else "",
                "median": number_text(statistics.median(got)) if got else "",
                "distribution": ", ".join(f"{number_text(v)} pt: {n}" for v, n in sorted(dist.items())),
            })
        return rows
