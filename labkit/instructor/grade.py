"""``python -m labkit grade COURSE [--submissions DIR]``: a class's submissions to grades and a report.

One command runs nbgrader's own ``generate_assignment`` (when the release is missing or was made
from other source notebooks), ``autograde`` (one student at a time, only for new or changed submissions),
``generate_feedback`` and ``export`` in a course folder made by ``python -m labkit course``, and
then writes, next to nbgrader's ``grades.csv``, what the instructor wants to see after a lab
session (see :mod:`labkit.instructor.grade_report`).

Accepted submission layouts
---------------------------
* nbgrader's own, inside the course: ``COURSE/submitted/<student>/car_trailer/*.ipynb`` (what
  ``nbgrader collect`` or formgrader's exchange produces); used as it is.
* ``--submissions DIR`` with one folder per student: ``DIR/<student>/*.ipynb`` (an LMS download)
  or ``DIR/<student>/car_trailer/*.ipynb``.  The notebooks are copied into ``COURSE/submitted``;
  a file that is not named exactly like a released notebook is taken when exactly one file name
  contains the released name (``jane_01-derivation.ipynb``).  Only notebooks are copied: the files
  the notebooks hand on to each other are written again while autograding.

The student's files are only ever read.  A copy in ``COURSE/submitted`` that this command did not
write is never overwritten.  The state file ``COURSE/labkit_grading.json`` records a hash of each
student's submitted files (together with the release, the course configuration and the labkit
package), so a second run autogrades nobody whose submission is unchanged.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import sys
import time
from pathlib import Path
from typing import TextIO

from nbconvert.preprocessors import Preprocessor
from traitlets import Bool

from . import InstructorError
from .nbgrader_course import ASSIGNMENT, run_nbgrader

__all__ = ["GradeRun", "HideTestCode", "grade_course", "import_submissions", "submission_hash", "summary"]

STATE_FILE = "labkit_grading.json"
LOG_FOLDER = "labkit_grading_logs"  # nbgrader's log of each student whose autograding failed
_STUDENT_ID = re.compile(r"[^A-Za-z0-9_.@-]+")
# generate_feedback's own preprocessors, plus nbgrader's ClearHiddenTests (nbgrader shows the
# hidden tests in feedback by default) and HideTestCode (tracebacks quote the cell's code)
_FEEDBACK_PREPROCESSORS = json.dumps([
    "nbgrader.preprocessors.GetGrades", "nbconvert.preprocessors.CSSHTMLHeaderPreprocessor",
    "nbgrader.preprocessors.ClearHiddenTests", "labkit.instructor.grade.HideTestCode"])


class HideTestCode(Preprocessor):
    """Feedback preprocessor: an error in a grade cell shows as ``Name: message`` only.

    IPython's traceback of a failed grade cell quotes the lines around the failure, which are the
    hidden tests; the checks' own message (``CheckFailed``, ``AssertionError``) is the evalue.
    """

    enabled = Bool(True).tag(config=True)  # nbconvert runs a preprocessor only when enabled

    def preprocess_cell(self, cell, resources, index):
        meta = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "code" and meta.get("grade") and not meta.get("solution"):
            for out in cell.get("outputs", []):
                if out.get("output_type") == "error":
                    out["traceback"] = [f"{out.get('ename', 'Error')}: {out.get('evalue', '')}"]
        return cell, resources


@dataclasses.dataclass(frozen=True)
class GradeRun:
    """What one ``grade_course`` call did.

    Attributes
    ----------
    course : Path
        The course folder.
    generated : bool
        True when ``generate_assignment`` ran (the release was missing or made from other source notebooks).
    graded, unchanged : tuple of str
        Students autograded in this run, and students skipped because their submission (and the
        release) did not change since they were last graded.
    failed : dict
        Student -> nbgrader's error lines, for students whose autograde run failed.
    imported : dict
        Student -> notes on the import from ``--submissions`` (renamed or missing files).
    report : object
        The :class:`labkit.instructor.grade_report.ClassReport` written.
    seconds : dict
        Student -> wall time of autograding plus feedback in this run [s].
    """

    course: Path
    generated: bool
    graded: tuple[str, ...]
    unchanged: tuple[str, ...]
    failed: dict
    imported: dict
    report: object
    seconds: dict = dataclasses.field(default_factory=dict)


def grade_course(course: str | Path, submissions: str | Path | None = None, *,
                 progress: TextIO | None = sys.stderr, regrade: bool = False) -> GradeRun:
    """Autograde every new or changed submission of a course folder and write the class report.

    Parameters
    ----------
    course : path
        A course folder made by :func:`labkit.instructor.nbgrader_course.make_course`.
    submissions : path, optional
        A folder with one sub-folder per student (see the module docstring); copied into
        ``COURSE/submitted`` first.
    progress : text stream or None
        Where the progress line goes (None: silent).
    regrade : bool
        Autograde every student again, changed or not.

    Returns
    -------
    GradeRun
    """
    from .grade_report import build_report, released_notebooks, write_report

    root = _check_course(course)
    state = _read_state(root)
    generated = _ensure_release(root, state)
    release = root / "release" / ASSIGNMENT
    names = [p.name for p in released_notebooks(release)]
    imported = {}
    if submissions is not None:
        imported = import_submissions(submissions, root, names, state)
        _write_state(root, state)
    students = _students(root)
    fingerprint = _course_fingerprint(root)
    graded, unchanged, failed, seconds = [], [], {}, {}
    bar = _Progress(progress, len(students))
    for i, student in enumerate(students):
        digest = submission_hash(root / "submitted" / student / ASSIGNMENT, fingerprint)
        entry = state["graded"].get(student, {})
        done = (root / "autograded" / student / ASSIGNMENT).is_dir() or entry.get("failed")
        if not regrade and entry.get("hash") == digest and done:
            unchanged.append(student)
            bar.step(i + 1, student, "unchanged")
            continue
        start = time.perf_counter()
        bar.step(i, student, "autograding")
        errors = _autograde(root, student)
        if errors:
            failed[student] = errors
        if (root / "autograded" / student / ASSIGNMENT).is_dir():
            try:
                run_nbgrader(root, "generate_feedback", ASSIGNMENT, "--force", "--student", student,
                             f"--GenerateFeedback.preprocessors={_FEEDBACK_PREPROCESSORS}")
            except InstructorError as exc:
                errors = [*errors, "generate_feedback failed: " + str(exc).splitlines()[-1][:300]]
                failed[student] = errors
        state["graded"][student] = {"hash": digest, "failed": errors}
        _write_state(root, state)  # an interrupted run keeps the students already graded
        graded.append(student)
        seconds[student] = time.perf_counter() - start
        bar.step(i + 1, student, f"graded in {seconds[student]:.0f} s")
    bar.close()
    run_nbgrader(root, "export")
    failed_all = {s: e["failed"] for s, e in state["graded"].items() if e.get("failed") and s in students}
    report = build_report(root, students, failed_all)
    write_report(root, report)
    return GradeRun(root, generated, tuple(graded), tuple(unchanged), failed, imported, report, seconds)


def summary(run: GradeRun) -> str:
    """What the command prints: who was graded, who could not be, where the results are."""
    report = run.report
    lines = [f"{len(run.graded)} submission(s) autograded, {len(run.unchanged)} unchanged since the "
             f"last run (not graded again){'; release generated' if run.generated else ''}"]
    for student, notes in sorted(run.imported.items()):
        lines += [f"  {student}: {n}" for n in notes]
    bad = sorted({p.student for p in report.problems})
    lines.append(f"could not be graded ({len(bad)} student(s); their scores in grades.csv are not "
                 "grades):" if bad else "every submission was graded")
    lines += [f"  {p.student}, {p.notebook} ({p.kind}): {p.reason}" for p in report.problems]
    if report.changed:
        lines.append("locked cells a student really changed (nbgrader graded the released version):")
        lines += [f"  {s}, {n}, {g}: {w}" for s, n, g, w in report.changed]
    else:
        lines.append("no locked cell was changed: nbgrader's \"Attribute 'checksum' ... has changed!\" "
                     "warnings for the check cells are false alarms (jupyter/nbgrader#1961)")
    root = run.course
    lines += [f"grades:   {root / 'grades.csv'}",
              f"report:   {root / 'grading_report.html'} (and .md; tables grading_*.csv, "
              "figure grading_scores.png)",
              f"feedback: {root / 'feedback'}/<student>/{ASSIGNMENT}/*.html"]
    return "\n".join(lines)


def _check_course(course: str | Path) -> Path:
    root = Path(course).expanduser().resolve()
    if not root.is_dir():
        raise InstructorError(f"course folder {root} does not exist; make it with "
                              f"`python -m labkit course {course}`")
    missing = [n for n in ("nbgrader_config.py", f"source/{ASSIGNMENT}") if not (root / n).exists()]
    if missing:
        raise InstructorError(f"{root} is not a course folder made by `python -m labkit course` "
                              f"(missing {', '.join(missing)})")
    if not list((root / "source" / ASSIGNMENT).glob("*.ipynb")):
        raise InstructorError(f"{root / 'source' / ASSIGNMENT} holds no notebooks")
    return root


def _ensure_release(root: Path, state: dict) -> bool:
    """Run ``generate_assignment`` unless the release was generated from the current source."""
    source, release = root / "source" / ASSIGNMENT, root / "release" / ASSIGNMENT
    digest = hashlib.sha256()
    for nb in sorted(source.glob("*.ipynb")):
        digest.update(nb.name.encode() + hashlib.sha256(nb.read_bytes()).digest())
    stale = (not (root / "gradebook.db").is_file() or state.get("source") != digest.hexdigest()
             or any(not (release / nb.name).is_file() for nb in source.glob("*.ipynb")))
    if stale:
        run_nbgrader(root, "generate_assignment", ASSIGNMENT, "--force")
        state["source"] = digest.hexdigest()
        _write_state(root, state)
    return stale


def _students(root: Path) -> list[str]:
    folder = root / "submitted"
    found = sorted(p.name for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")) \
        if folder.is_dir() else []
    if not found:
        raise InstructorError(f"no submissions in {folder}: put each student's notebooks in "
                              f"submitted/<student>/{ASSIGNMENT}/, or pass --submissions DIR")
    for student in found:
        if not (folder / student / ASSIGNMENT).is_dir():
            raise InstructorError(f"{folder / student} has no {ASSIGNMENT}/ folder; nbgrader expects "
                                  f"submitted/<student>/{ASSIGNMENT}/*.ipynb")
    return found


def submission_hash(folder: Path, fingerprint: str) -> str:
    """SHA-256 of the submitted files (names and contents) and the course fingerprint."""
    digest = hashlib.sha256(fingerprint.encode())
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def _course_fingerprint(root: Path) -> str:
    """A hash of what grading depends on besides the submission: a change regrades everyone."""
    digest = hashlib.sha256()
    package = Path(__file__).resolve().parent.parent
    files = [root / "nbgrader_config.py", *sorted((root / "release" / ASSIGNMENT).glob("*.ipynb")),
             *sorted(p for p in package.rglob("*") if p.is_file() and p.suffix in {".py", ".json"}
                     and "instructor" not in p.relative_to(package).parts
                     and p.name != "__main__.py")]
    for path in files:
        digest.update(path.name.encode() + hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def _autograde(root: Path, student: str) -> list[str]:
    """Autograde one student; return nbgrader's error lines ([] when it succeeded)."""
    logs = root / LOG_FOLDER
    logs.mkdir(exist_ok=True)
    log = logs / f"{student}.log"
    log.unlink(missing_ok=True)  # nbgrader appends; keep only this run's log
    try:
        run_nbgrader(root, "autograde", ASSIGNMENT, "--force", "--student", student,
                     f"--NbGrader.logfile={log}")
    except InstructorError as exc:
        lines = log.read_text(encoding="utf-8", errors="replace").splitlines() if log.is_file() \
            else str(exc).splitlines()
        # the notebook nbgrader was running when it failed, then its error lines
        running = [ln.strip() for ln in lines if "Autograding " in ln][-1:]
        errors = [ln.strip() for ln in lines if re.search(r"Error\b|ERROR|Removing failed", ln)]
        marks = [i for i, ln in enumerate(lines) if "preview of the cell contents" in ln]
        cell = [f"cell: {ln.strip()}" for ln in lines[marks[-1] + 2:marks[-1] + 3]] if marks else []
        return running + (errors[-10:] or lines[-5:]) + cell + [f"nbgrader's log: {log}"]
    log.unlink(missing_ok=True)
    return []


def import_submissions(source: str | Path, root: Path, names: list[str], state: dict) -> dict:
    """Copy ``DIR/<student>/[car_trailer/]*.ipynb`` into ``root/submitted/<student>/car_trailer``.

    Returns student -> list of notes (a file taken under another name, a notebook not found).
    The student's files are only read; a file in ``submitted/`` that an earlier import did not
    write is never overwritten.
    """
    src = Path(source).expanduser().resolve()
    if not src.is_dir():
        raise InstructorError(f"--submissions {source}: no such folder")
    if src == (root / "submitted").resolve():
        return {}
    folders = sorted(p for p in src.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not folders:
        raise InstructorError(f"--submissions {src} holds no student folders (one per student)")
    ids: dict[str, Path] = {}
    for folder in folders:
        student = _STUDENT_ID.sub("_", folder.name).strip("_") or "student"
        if student in ids:
            raise InstructorError(f"--submissions: {ids[student].name!r} and {folder.name!r} both "
                                  f"become student id {student!r}; rename one of the folders")
        ids[student] = folder
    written = state.setdefault("imported", {})
    notes: dict[str, list[str]] = {}
    for student, folder in ids.items():
        inner = folder / ASSIGNMENT if (folder / ASSIGNMENT).is_dir() else folder
        files = sorted(p for p in inner.glob("*.ipynb") if p.is_file())
        dest = root / "submitted" / student / ASSIGNMENT
        dest.mkdir(parents=True, exist_ok=True)
        mine = written.setdefault(student, {})
        notes[student] = []
        for name in names:
            found, note = _match(name, files)
            if note:
                notes[student].append(note)
            target = dest / name
            if found is None:
                if target.exists() and mine.get(name) == _sha(target):
                    target.unlink()  # our own copy of a notebook the student has since withdrawn
                    mine.pop(name, None)
                continue
            data = found.read_bytes()
            if target.exists():
                current = _sha(target)
                if current == hashlib.sha256(data).hexdigest():
                    mine.setdefault(name, current)
                    continue
                if mine.get(name) != current:
                    raise InstructorError(
                        f"{target} differs from {found} and was not copied there by labkit grade; "
                        "it is not overwritten: move one of them away")
            target.write_bytes(data)
            mine[name] = hashlib.sha256(data).hexdigest()
    return notes


def _match(name: str, files: list[Path]) -> tuple[Path | None, str]:
    """The submitted file for the released notebook ``name``, and a note when not exact."""
    exact = [p for p in files if p.name == name]
    if exact:
        return exact[0], ""
    stem = Path(name).stem.lower()
    near = [p for p in files if stem in p.stem.lower()]
    if len(near) == 1:
        return near[0], f"{near[0].name} taken as {name}"
    if near:
        return None, f"{name}: several files could be it ({', '.join(p.name for p in near)}); none taken"
    return None, f"{name} not in the submission"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _read_state(root: Path) -> dict:
    path = root / STATE_FILE
    if not path.is_file():
        return {"graded": {}, "imported": {}}
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InstructorError(f"{path} is not readable ({exc}); delete it to grade everyone again") from exc
    if not isinstance(state, dict) or not isinstance(state.get("graded", {}), dict):
        raise InstructorError(f"{path} is not a labkit grading state; delete it to grade everyone again")
    state.setdefault("graded", {})
    state.setdefault("imported", {})
    return state


def _write_state(root: Path, state: dict) -> None:
    tmp = root / (STATE_FILE + ".tmp")
    tmp.write_text(json.dumps(state, indent=1, sort_keys=True), encoding="utf-8")
    tmp.replace(root / STATE_FILE)


class _Progress:
    """A one-line text progress bar over students (a line per step when not a terminal)."""

    def __init__(self, stream: TextIO | None, total: int, width: int = 24):
        self.stream, self.total, self.width = stream, max(total, 1), width
        self.tty = bool(stream and getattr(stream, "isatty", lambda: False)())

    def step(self, done: int, student: str, what: str) -> None:
        if self.stream is None:
            return
        filled = round(self.width * done / self.total)
        line = f"grading [{'#' * filled}{'.' * (self.width - filled)}] {done}/{self.total} {student}: {what}"
        if self.tty:
            self.stream.write("\r\x1b[2K" + line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()

