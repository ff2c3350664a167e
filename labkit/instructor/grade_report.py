"""The class report of ``python -m labkit grade``: the trusted records and the gradebook to tables.

Everything here is read from what the grader itself wrote — the gradebook (scores), the
released notebooks (tasks and points) and ``COURSE/labkit_grading/<student>.json`` (what the
sandbox driver saw: each notebook's status, the verdict on every check cell, the integrity
events) — never from the outputs of the student's kernel, which the student's code controls.
Written next to ``grades.csv``:

* ``grading_tasks.csv`` — per graded cell: points, students graded, how many earned how many
  points, mean and median, and how many could not be graded;
* ``grading_failures.csv`` — the most common verdict messages per task;
* ``grading_not_graded.csv`` — each student/notebook where something stopped the run, with the
  reason and whether the score stands (``valid``: the student's own timeout, crash or missing
  notebook) or means nothing (a course set-up problem), and each folder under ``--submissions DIR``
  that was not imported (``not imported``: a hidden folder, one without notebooks, ...);
* ``grading_integrity.csv`` — what the sandbox refused or noticed, per student, notebook and cell,
  locked cells a student really changed, and links or odd files in a submission folder that the
  import refused (:class:`~labkit.instructor.submissions.Refused`, with the path a link holds);
* ``grading_copies.csv`` — per answer cell, students whose answers are the same or nearly so
  (:mod:`~labkit.instructor.copies`: the similarity and what was compared); each is also listed
  under integrity;
* ``grading_students.csv`` — each student's folder, total and status;
* with ``--roster`` or ``--duedate``: a "Roster and due date" section (who is on the roster
  without a submission, who handed in without being on it, who was late and by how much) and
  ``grading_roster.csv``, ``grades_canvas.csv``, ``grades_moodle.csv``
  (:mod:`~labkit.instructor.lms_export`);
* ``grading_scores.png`` — the per-task score distribution;
* ``grading_totals.png`` and ``grading_totals.csv`` — the class at a glance
  (:mod:`~labkit.instructor.class_summary`): the histogram of totals, mean, median, the share at
  or above the pass mark (``grade --pass-mark``), who handed in nothing;
* ``grading_report.md`` and ``grading_report.html`` — all of it on one page.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import re
from collections import defaultdict
from pathlib import Path

import nbformat

from .class_summary import class_summary, plot_totals, summary_rows, untouched
from .copies import course_copies
from .nbgrader_course import ASSIGNMENT
from .records import ReportKind, RunStatus
from .report_page import html_page, markdown_page, student_rows
from .report_record import (
    MISSING,
    NOT_ATTEMPTED,
    NOT_IMPORTED_CELL,
    ClassReport,
    Integrity,
    Problem,
    Task,
)
from .submissions import MAX_NOTEBOOK_BYTES, TOO_LARGE, Refused

__all__ = ["ClassReport", "Problem", "Integrity", "Task", "build_report", "record_problems",
           "released_notebooks", "tasks_of", "write_report", "locked_cell_changes", "copy_integrity",
           "copy_rows"]

TOP_FAILURES = 5  # messages listed per task
_SETUP_PREFIX = "labkit setup problem"
_LABEL = re.compile(r"#\s*Check of (.+?)\s*\(\d+(?:\.\d+)? points?\)")


def released_notebooks(release: Path) -> list[Path]:
    """The released notebooks of the assignment, in name order (the order nbgrader grades)."""
    found = sorted(Path(release).glob("*.ipynb"))
    if not found:
        raise FileNotFoundError(f"no notebooks in {release}")
    return found


def tasks_of(release: Path) -> list[Task]:
    """Every autograded cell with points in the released notebooks, in notebook order."""
    tasks = []
    for path in released_notebooks(release):
        for cell in nbformat.read(path, as_version=4).cells:
            meta = cell.metadata.get("nbgrader", {})
            if cell.cell_type == "code" and meta.get("grade") and not meta.get("solution") \
                    and float(meta.get("points", 0)) > 0:
                found = _LABEL.search(cell.source)
                tasks.append(Task(path.name, meta["grade_id"], found.group(1) if found else meta["grade_id"],
                                  float(meta["points"])))
    return tasks


def build_report(root: Path, students: list[str], records: dict, folders: dict | None = None,
                 refused: list[Refused] | tuple = (), max_bytes: int = MAX_NOTEBOOK_BYTES,
                 pass_mark: float | None = None) -> ClassReport:
    """The class report from the gradebook and the driver's records (student -> record or None).

    ``refused``: what the import from ``--submissions`` did not import; links and odd files are
    listed under integrity, a notebook over the size limit as the student's problem (a valid
    score), the rest as not imported.  A submitted notebook over ``max_bytes`` is not parsed.
    A notebook handed in as released is listed as not attempted (its failed checks say so), and
    the class summary (``pass_mark`` in points, None: half the points) names the students whose
    every notebook is missing or not attempted.
    """
    release = root / "release" / ASSIGNMENT
    tasks = tasks_of(release)
    names = [p.name for p in released_notebooks(release)]
    released = {n: nbformat.read(release / n, as_version=4) for n in names}
    scores, totals = _gradebook(root, students)
    problems, changed, integrity, unsandboxed, bounds = [], [], [], [], []
    failures: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    by_id = {t.grade_id: t for t in tasks}
    for student in students:
        record = records.get(student) or {}
        if record.get("sandboxed") is False:
            unsandboxed.append(student)
        if record.get("bounds") and record["bounds"] not in bounds:
            bounds.append(record["bounds"])
        problems += record_problems(student, names, record)
        problems += [Problem(student, r.notebook, TOO_LARGE, r.reason) for r in refused
                     if r.kind == TOO_LARGE and r.student == student and r.notebook]
        large = {p.notebook for p in problems if p.student == student and p.kind == TOO_LARGE}
        integrity += [Integrity(student, e["notebook"], e["cell"], e["kind"], e["detail"])
                      for e in record.get("events", [])]
        for name in names:
            submitted = root / "submitted" / student / ASSIGNMENT / name
            if name in large:
                continue   # listed above; never parsed
            if not submitted.is_file():
                problems.append(Problem(student, name, MISSING, f"{name} is not in the submission"))
                continue
            size = submitted.stat().st_size
            if size > max_bytes:
                from .submissions import too_large_reason

                problems.append(Problem(student, name, TOO_LARGE, too_large_reason(name, size, max_bytes)))
                continue
            try:
                sub_nb = nbformat.read(submitted, as_version=4)
            except Exception as exc:  # nbformat raises several kinds for a damaged file
                problems.append(Problem(student, name, "unreadable notebook",
                                        f"{name} is not a readable notebook ({type(exc).__name__})"))
                continue
            if untouched(released[name], sub_nb):
                problems.append(Problem(student, name, NOT_ATTEMPTED,
                                        f"{name} was handed in as released (no answer cell changed)"))
            for gid, what in locked_cell_changes(released[name], sub_nb):
                changed.append((student, name, gid, what))
                integrity.append(Integrity(student, name, gid, ReportKind.LOCKED_CELL, what))
            integrity += [Integrity(student, name, gid, ReportKind.METADATA, what)
                          for gid, what in _claimed_cells(released[name], sub_nb)]
            integrity += [Integrity(student, name, gid, ReportKind.COPIED_CELL, what)
                          for gid, what in copied_cell_notes(released[name], sub_nb)]
        blank = {p.notebook for p in problems if p.student == student and p.kind == NOT_ATTEMPTED}
        for gid, verdict in record.get("verdicts", {}).items():
            task = by_id.get(gid)
            if task and (scores[student].get(gid) or 0) < task.points and not verdict.get("passed"):
                lines = ([NOT_ATTEMPTED] if task.notebook in blank
                         else _check_lines(verdict.get("message", "")))
                for msg in lines or ["failed without a message"]:
                    failures[gid][_clean(msg)].append(student)
    folders = dict(folders or {})
    for r in refused:
        if r.integrity:
            integrity.append(Integrity(r.student or r.folder, r.path, NOT_IMPORTED_CELL, r.kind, r.reason))
        if r.student and r.folder:
            folders.setdefault(r.student, r.folder)
    copies = tuple(course_copies(root, list(students), names, ASSIGNMENT))
    integrity += copy_integrity(copies, folders)
    problems = _dedupe(problems)
    empty = [s for s in students
             if all(any(p.student == s and p.notebook == n and p.kind in (MISSING, NOT_ATTEMPTED)
                        for p in problems) for n in names)]
    # the gradebook's totals (read above through nbgrader's API) and its points per submission
    graded_totals = {s: float(t) for s, (t, _) in totals.items() if t is not None}
    top = next((float(m) for _, m in totals.values() if m is not None), sum(t.points for t in tasks))
    summary = class_summary(graded_totals, top, pass_mark, empty, students)
    ordered = {gid: sorted(((m, s) for m, s in msgs.items()), key=lambda kv: (-len(kv[1]), kv[0]))
               for gid, msgs in failures.items()}
    return ClassReport(tuple(tasks), tuple(students), scores, totals, tuple(problems), ordered,
                       tuple(changed), tuple(integrity), folders, tuple(unsandboxed),
                       tuple(r for r in refused if not r.integrity
                             and not (r.kind == TOO_LARGE and r.student in students and r.notebook)),
                       copies, tuple(bounds), summary=summary)


def copy_integrity(copies, folders: dict) -> list[Integrity]:
    """One integrity entry per student of each group of possible copies."""
    out = []
    for c in copies:
        for student in c.students:
            others = ", ".join(s + (f" ({folders[s]})" if folders.get(s, s) != s else "")
                               for s in c.students if s != student)
            note = f"; {c.note()}" if c.note() else ""
            out.append(Integrity(student, c.notebook, c.cell, ReportKind.POSSIBLE_COPY,
                                 f"{c.task}: the answer is {c.similarity:.0%} alike {others}'s "
                                 f"({c.compared}, {c.tokens} tokens){note}"))
    return out


def record_problems(student: str, names: list[str], record: dict) -> list[Problem]:
    """What stopped each notebook, from the driver's record (see :class:`Problem`)."""
    out = []
    for name, why, *kind in record.get("unprepared", []):
        if kind:   # the notebook's own size or form (see grade._inputs, gradebook.Course.record)
            out.append(Problem(student, name, kind[0], why))
            continue
        out.append(Problem(student, name, "unpreparable notebook",
                           f"nbgrader could not prepare {name} for grading ({why}); it earns 0"))
    for error in record.get("errors", []):
        out.append(Problem(student, names[0] if names else "?", "grader failed",
                           f"{error} (a fault of the grader or nbgrader, not of the student)", False))
    for name, nb in record.get("notebooks", {}).items():
        cells = nb.get("cells", [])

        def where(i, cells=cells):
            return cells[i] if i is not None and 0 <= i < len(cells) else "a cell"

        status, cell = nb.get("status"), nb.get("cell")
        if status == RunStatus.KERNEL_DID_NOT_START:
            out.append(Problem(student, name, RunStatus.KERNEL_DID_NOT_START,
                               f"the sandbox's kernel did not start ({nb.get('detail', '')}); a fault "
                               "of the course set-up", False))
        elif status == RunStatus.KERNEL_DIED:
            out.append(Problem(student, name, RunStatus.KERNEL_DIED,
                               f"the kernel died in {where(cell)} (the notebook's code ended Python or "
                               "used more than the memory limit); the cells after it did not run"))
        elif status == RunStatus.TIMEOUT:
            out.append(Problem(student, name, RunStatus.TIMEOUT,
                               f"{where(cell)} ran past the cell time limit and did not stop when "
                               "interrupted; the kernel was ended and the cells after it did not run"))
        elif status in (RunStatus.NOTEBOOK_LIMIT, RunStatus.SUBMISSION_LIMIT):
            what = "notebook's" if status == RunStatus.NOTEBOOK_LIMIT else "submission's"
            out.append(Problem(student, name, status,
                               f"the {what} time limit was used up before {where(cell)}"))
        elif status == RunStatus.DISK_LIMIT:
            out.append(Problem(student, name, RunStatus.DISK_LIMIT,
                               f"{nb.get('detail', '')} (in {where(cell)})"))
        elif status in (RunStatus.MEMORY_LIMIT, RunStatus.PROCESS_LIMIT):
            out.append(Problem(student, name, status,
                               f"{nb.get('detail', '')} (in {where(cell)}); the cells after it did not "
                               "run"))
        for i in nb.get("timeouts", []):
            out.append(Problem(student, name, "cell timeout",
                               f"{where(i)} was stopped by the cell time limit; the notebook went on"))
        for i, _gid, ename, evalue in nb.get("errors", []):
            if ename == "LabSetupError" or evalue.startswith(_SETUP_PREFIX):
                out.append(Problem(student, name, "labkit setup problem",
                                   f"{where(i)}: {_clean(evalue)} (labkit says the course set-up is at "
                                   "fault)", False))
            elif ename in ("SystemExit", "KeyboardInterrupt"):
                out.append(Problem(student, name, ename,
                                   f"{where(i)} raised {ename} itself (not a time limit); the kernel "
                                   "went on"))
    from .answers import TOO_BIG
    from .worker import BUDGET_SPENT, JUDGE_SECONDS

    own: dict[tuple[str, str], list[str]] = {}   # (notebook, kind) -> "gid: message", in order
    for gid, verdict in record.get("verdicts", {}).items():
        nb = next((n for n, v in record.get("notebooks", {}).items()
                   if any(gid in c for c in v.get("cells", []))), "?")
        message = verdict.get("message", "")
        if verdict.get("grader_error"):
            out.append(Problem(student, nb, "grader failed", f"{gid}: {_clean(message)}", False))
        elif message.startswith(BUDGET_SPENT) or f"could not be judged within {JUDGE_SECONDS} s" \
                in message:
            # the student's own answers took the time: the score stands
            own.setdefault((nb, "judging time"), []).append(f"{gid}: {_clean(message)}")
        elif TOO_BIG in message:
            own.setdefault((nb, "answer too large"), []).append(f"{gid}: {_clean(message)}")
    # one line per notebook and kind (the report keeps one), naming every cell
    out += [Problem(student, nb, kind, "; ".join(lines)) for (nb, kind), lines in own.items()]
    return out


def _claimed_cells(released, submitted) -> list[tuple[str, str]]:
    """Cells of the submission that claim a grade id the release does not have."""
    known = {c.metadata.get("nbgrader", {}).get("grade_id") for c in released.cells}
    out = []
    for cell in submitted.cells:
        meta = cell.metadata.get("nbgrader", {})
        gid = meta.get("grade_id")
        if gid and gid not in known:
            out.append((str(gid)[:60], "a cell claims nbgrader metadata the release does not have "
                                       "(it earns nothing)"))
    return out


def copied_cell_notes(released, submitted) -> list[tuple[str, str]]:
    """Cells of the submission that carry the same grade id (a copied cell): (grade_id, what).

    Grading keeps one of them (:func:`labkit.instructor.gradebook.copied_cells`, the released
    cell itself where its cell id shows which) and runs the others as ordinary cells: a note,
    not a penalty.
    """
    from .gradebook import copied_cells

    out = []
    for gid, copies in copied_cells(released, submitted).items():
        n = len(copies.others)
        which = "the released cell" if copies.released else "the last copy"
        out.append((gid[:60], f"{n + 1} cells carry this grade id (cell {copies.kept + 1} and a "
                              f"copy at cell{'s' if n > 1 else ''} "
                              f"{', '.join(str(i + 1) for i in copies.others)}); {which} was "
                              f"graded as released, the other{'s' if n > 1 else ''} ran as "
                              "ordinary cells and change nothing"))
    return out


def locked_cell_changes(released, submitted) -> list[tuple[str, str]]:
    """Locked cells the student really changed: (grade_id, what) for each.

    nbgrader compares checksums and warns for a changed locked cell; for a cell with hidden tests
    it warns even for an untouched release (jupyter/nbgrader#1961: the gradebook's checksum is
    taken before they are removed), which labkit's check cells no longer have.  Comparing the
    cell's source and grading metadata with the released cell says what changed.  Of a copied
    cell, the copy that is graded (:func:`copied_cell_notes`) is compared.
    """
    from .gradebook import copied_cells

    dropped = {i for c in copied_cells(released, submitted).values() for i in c.others}
    cells = {c.metadata.get("nbgrader", {}).get("grade_id"): c
             for i, c in enumerate(submitted.cells) if i not in dropped}
    keys = ("grade", "solution", "locked", "points")
    out = []
    for cell in released.cells:
        meta = cell.metadata.get("nbgrader", {})
        if not (meta.get("locked") or (meta.get("grade") and not meta.get("solution"))):
            continue
        mine = cells.get(meta.get("grade_id"))
        if mine is None:
            out.append((meta["grade_id"], "deleted (or its nbgrader metadata removed)"))
        elif mine.source.strip() != cell.source.strip():
            out.append((meta["grade_id"], "its code was edited"))
        elif any(mine.metadata.get("nbgrader", {}).get(k) != meta.get(k) for k in keys):
            out.append((meta["grade_id"], "its grading metadata was edited"))
    return out


def _gradebook(root: Path, students: list[str]) -> tuple[dict, dict]:
    from nbgrader.api import Gradebook, MissingEntry

    scores, totals = {}, {}
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gb:
        for student in students:
            try:
                sub = gb.find_submission(ASSIGNMENT, student)
            except MissingEntry:
                scores[student], totals[student] = {}, (None, None)
                continue
            scores[student] = {g.name: g.score for nb in sub.notebooks for g in nb.grades}
            totals[student] = (sub.score, sub.max_score)
    return scores, totals


def _check_lines(text: str) -> list[str]:
    """A check's message as its headline (without the task) and one line per detail.

    The first-level hint that checking again points closer (:data:`labkit.checks.findings.AGAIN`)
    is the same for everyone, so it is no failure message of its own.
    """
    from labkit.checks.findings import AGAIN

    first, *rest = text.strip().splitlines() or [""]
    first = first.lstrip("\N{BALLOT X}\N{CHECK MARK} ").strip()
    if re.match(r"Task [^:]*: ", first):
        first = first.split(": ", 1)[1]
    details = [ln.strip()[2:] for ln in rest if ln.strip().startswith("- ")]
    return [m for m in [first.replace(AGAIN, "").strip(), *details] if m and AGAIN not in m]


def _clean(text: str) -> str:
    text = str(text)
    text = re.sub(r"\x1b\[[0-9;]*m", "", text)
    text = " ".join(text.split())
    return text if len(text) <= 240 else text[:239] + "\N{HORIZONTAL ELLIPSIS}"


def _dedupe(problems: list[Problem]) -> list[Problem]:
    seen, out = set(), []
    for p in problems:
        key = (p.student, p.notebook, p.kind)
        if key not in seen:
            seen.add(key)
            out.append(p)
    return out


# -- writing ----------------------------------------------------------------------------------

def write_report(root: Path, report: ClassReport) -> dict[str, Path]:
    """Write the CSV tables, the figure and the Markdown/HTML page; return name -> path."""
    rows = report.task_rows()
    paths = {n: root / f"grading_{n}" for n in
             ("tasks.csv", "failures.csv", "not_graded.csv", "integrity.csv", "copies.csv", "students.csv",
              "scores.png", "totals.png", "totals.csv", "report.md", "report.html")}
    _csv(paths["tasks.csv"], rows, list(rows[0]) if rows else ["task"])
    fails = [{"task": t.label, "cell": t.grade_id, "rank": r + 1, "students": len(s),
              "message": m, "who": " ".join(s)}
             for t in report.tasks
             for r, (m, s) in enumerate(report.failures.get(t.grade_id, [])[:TOP_FAILURES])]
    _csv(paths["failures.csv"], fails, ["task", "cell", "rank", "students", "message", "who"])
    _csv(paths["not_graded.csv"], [{**dataclasses.asdict(p), "folder": report.folder(p.student),
                                    "valid": "score valid" if p.valid else "score meaningless"}
                                   for p in report.problems]
         + [{"student": r.student, "folder": r.folder, "notebook": r.path, "kind": r.kind,
             "valid": "not imported", "reason": r.reason} for r in report.not_imported],
         ["student", "folder", "notebook", "kind", "valid", "reason"])
    _csv(paths["integrity.csv"], [{**dataclasses.asdict(i), "folder": report.folder(i.student)}
                                  for i in report.integrity],
         ["student", "folder", "notebook", "cell", "kind", "detail"])
    _csv(paths["copies.csv"], copy_rows(report),
         ["task", "notebook", "cell", "students", "folders", "similarity", "compared", "tokens", "note"])
    _csv(paths["students.csv"], student_rows(report),
         ["student", "folder", "score", "max_score", "status", "integrity"])
    plot_scores(report, rows).savefig(paths["scores.png"], dpi=100, metadata={"Software": None})
    if report.summary is not None:
        _csv(paths["totals.csv"], summary_rows(report.summary), ["what", "value"])
        plot_totals(report.summary).savefig(paths["totals.png"], dpi=100, metadata={"Software": None})
    paths["report.md"].write_text(markdown_page(report, rows, fails), encoding="utf-8")
    paths["report.html"].write_text(html_page(report, rows, fails), encoding="utf-8")
    return paths


def copy_rows(report: ClassReport) -> list[dict]:
    """One row per group of possible copies: students (ids and folder names) and similarity."""
    return [{"task": c.task, "notebook": c.notebook, "cell": c.cell, "students": " ".join(c.students),
             "folders": " ".join(report.folder(s) for s in c.students), "similarity": f"{c.similarity:.2f}",
             "compared": c.compared, "tokens": c.tokens, "note": c.note()} for c in report.copies]


def plot_scores(report: ClassReport, rows: list[dict]):
    """Per task, how many students got full, partial, zero points or could not be graded."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(8, 1.4 + 0.42 * max(len(rows), 1)), layout="constrained")
    ax = fig.add_subplot()
    labels = [f"{r['task']} ({r['points']} pt)" for r in rows][::-1]
    left = [0] * len(rows)
    for key, colour, name in (("full", "#2e7d32", "full points"), ("partial", "#f9a825", "partial"),
                              ("zero", "#c62828", "0 points"), ("not_graded", "#9e9e9e", "not graded")):
        values = [r[key] for r in rows][::-1]
        bars = ax.barh(labels, values, left=left, color=colour, label=name)
        ax.bar_label(bars, labels=[str(v) if v else "" for v in values], label_type="center",
                     color="white", fontsize=8)
        left = [a + b for a, b in zip(left, values, strict=True)]
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("students")
    ax.set_xlim(0, max(len(report.students), 1))
    ax.set_title(f"Scores per task ({len(report.students)} submissions)")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.06), ncols=4, frameon=False, fontsize=8)
    return fig


def _csv(path: Path, rows: list[dict], fields: list[str]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    path.write_text(buf.getvalue(), encoding="utf-8")
