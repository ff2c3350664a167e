"""nbgrader as the gradebook: sanitise, record trusted scores, feedback and export, in-process.

nbgrader stays the gradebook, the feedback and the export; only execution and verdicts move
out of the student's kernel.  :func:`sanitise` gives the notebooks exactly as ``nbgrader
autograde`` would execute them (outputs cleared, locked and check cells restored from the
gradebook exactly as released — the check cells have no hidden part —, deleted check cells added
back, of a copied cell only the released one graded).  After the sandboxed run,
:meth:`Course.record` runs nbgrader's own ``autograde`` with two preprocessors replaced:

* :class:`ReplaySandboxRun` instead of ``Execute``: the notebook as it ran in the sandbox (its
  sources must equal the sanitised ones), with the grader's verdict added to each check cell;
* :class:`SaveTrustedGrades` instead of ``SaveAutoGrades``: each check cell's score is the
  verdict's (full points or none), never what the cell's outputs suggest.

Both find the finished job in nbgrader's own ``resources`` (under :data:`JOB`), put there by the
``Autograde`` that :meth:`Course.record` starts for that one student. Everything runs in this one
process, one student at a time, so the SQLite gradebook has one writer. :class:`HideTestCode` is
the feedback preprocessor that shows an error in a check cell as its message only;
:class:`CapFeedback` keeps one student's feedback page from taking minutes (a notebook's page shows
at most :data:`FEEDBACK_TEXT` characters of cell text; the autograded copy keeps everything).
"""

from __future__ import annotations

import functools
import html
import logging
from pathlib import Path
from typing import Any, NamedTuple

import nbformat
from nbconvert.preprocessors import Preprocessor
from nbgrader.api import Gradebook
from nbgrader.preprocessors import NbGraderPreprocessor, SaveAutoGrades
from traitlets import Bool, Unicode

from . import InstructorError
from .nbgrader_course import ASSIGNMENT

__all__ = ["Course", "HideTestCode", "CapFeedback", "ReplaySandboxRun", "SaveTrustedGrades",
           "sanitise", "VERDICT_CLASS", "FEEDBACK_TEXT", "is_check_cell", "Copies", "copied_cells",
           "JOB", "JobHandle", "job_of"]

#: CSS class of the grader's verdict in a check cell (feedback and autograded notebooks)
VERDICT_CLASS = "labkit-verdict"

#: characters of cell text (sources and outputs together) one notebook's feedback page shows: the
#: rest is cut with a note.  A page of the lab is ~0.3 MB of text; nbconvert's markdown renderer
#: takes about half a second per MB, so a notebook at the 20 MB size limit cost ~10 s of the
#: grading process (where every other student waits) before this cap
FEEDBACK_TEXT = 2_000_000

#: the key of nbgrader's ``resources`` that holds the finished job (:class:`JobHandle`) that
#: ReplaySandboxRun and SaveTrustedGrades read
JOB = "labkit_job"


class JobHandle:
    """One student's finished job (a ``worker.Job``) as it rides in nbgrader's ``resources``.

    nbconvert deep-copies the resources before its preprocessors run; the handle is passed on as it
    is (the job, with every notebook that ran, is read, never changed, by the preprocessors).
    """

    def __init__(self, student: str, job: Any):
        self.student = student
        self.job = job

    def __deepcopy__(self, memo) -> JobHandle:
        return self


def job_of(resources: dict, student: str) -> Any:
    """The finished job of ``student`` in nbgrader's ``resources``; InstructorError if not there."""
    handle = resources.get(JOB)
    if not isinstance(handle, JobHandle) or handle.student != student:
        raise InstructorError(f"nbgrader's resources hold no finished sandbox run of {student!r}: "
                              "labkit's ReplaySandboxRun and SaveTrustedGrades work only inside "
                              "labkit's grader (python -m labkit.instructor grade COURSE), never "
                              "in a plain nbgrader autograde")
    return handle.job


def is_check_cell(cell) -> bool:
    """An autograded cell: nbgrader ``grade`` without ``solution``, a code cell."""
    meta = cell.metadata.get("nbgrader", {})
    return cell.cell_type == "code" and bool(meta.get("grade")) and not meta.get("solution")


class HideTestCode(Preprocessor):
    """Feedback preprocessor: an error in a grade cell shows as ``Name: message`` only.

    IPython's traceback of a failed grade cell quotes the lines around the failure (the check
    cell's code and labkit's own, several screens of it); the checks' own message
    (``CheckFailed``) is the evalue and says all the student needs.
    """

    enabled = Bool(True).tag(config=True)  # nbconvert runs a preprocessor only when enabled

    def preprocess_cell(self, cell, resources, index):
        meta = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "code" and meta.get("grade") and not meta.get("solution"):
            for out in cell.get("outputs", []):
                if out.get("output_type") == "error":
                    out["traceback"] = [f"{out.get('ename', 'Error')}: {out.get('evalue', '')}"]
        return cell, resources


class CapFeedback(Preprocessor):
    """Feedback preprocessor: a notebook's page shows at most :data:`FEEDBACK_TEXT` characters.

    Cells are taken in order; once the budget is spent, a cell's source is cut and its outputs
    are dropped, each with a note saying how much is not shown.  Never cut: the source of
    locked cells (the course's own, restored from the gradebook) and the grader's verdict (the
    last output of every check cell).  Only the feedback page changes: the autograded notebook
    and the student's submitted file keep everything.
    """

    enabled = Bool(True).tag(config=True)

    def preprocess(self, nb, resources):
        left = FEEDBACK_TEXT
        for cell in nb.cells:
            source = cell.get("source", "")
            if not cell.metadata.get("nbgrader", {}).get("locked"):
                if len(source) > left:
                    cut = len(source) - left
                    cell.source = source[:left] + _not_shown(cell.cell_type, cut, "characters of this cell")
                left = max(0, left - len(source))
            if cell.cell_type != "code":
                continue
            outputs = list(cell.get("outputs", []))
            verdict = [outputs.pop()] if is_check_cell(cell) and outputs else []
            kept, dropped = [], 0
            for out in outputs:
                size = _text_size(out)
                if size <= left:
                    kept.append(out)
                    left -= size
                else:
                    dropped += size
            if dropped:
                kept.append(nbformat.v4.new_output("stream", name="stdout", text=_not_shown(
                    "output", dropped, "characters of this cell's output")))
            cell.outputs = kept + verdict
        return nb, resources


def _not_shown(kind: str, count: int, what: str) -> str:
    """The note in place of ``count`` characters cut from a feedback page: markdown, a code
    comment, or (``kind`` "output") an output's text."""
    note = (f"[{count} {what} are not shown: a feedback page shows at most {FEEDBACK_TEXT} "
            "characters of a notebook; the grader keeps the whole notebook]")
    return {"markdown": f"\n\n*{note}*", "output": note + "\n"}.get(kind, f"\n# {note}")


def _text_size(value) -> int:
    """Characters in the strings of an output (its text, data and traceback)."""
    if isinstance(value, str):
        return len(value)
    if isinstance(value, dict):
        return sum(_text_size(v) for v in value.values())
    if isinstance(value, list):
        return sum(_text_size(v) for v in value)
    return 0


class ReplaySandboxRun(NbGraderPreprocessor):
    """``Execute`` replaced: the outputs of the sandboxed run, and the verdict per check cell.

    In a notebook handed in as released (:func:`~labkit.instructor.class_summary.untouched`), a
    failed check's verdict says "not attempted" rather than the check's message (which would
    blame, say, a file an earlier notebook did not save).
    """

    release = Unicode("", help="the assignment's release folder (to tell an untouched notebook)").tag(
        config=True)

    def preprocess(self, nb, resources):
        info = resources["nbgrader"]
        job = job_of(resources, info["student"])
        ran = job.runs.get(f"{info['notebook']}.ipynb")
        if ran is None:
            raise InstructorError(f"{info['notebook']}.ipynb was not run in the sandbox")
        executed = ran.notebook
        blank = _untouched(self.release, info["notebook"], nb)
        if [c.source for c in nb.cells] != [c.source for c in executed.cells]:
            raise InstructorError(f"{info['notebook']}.ipynb: the notebook nbgrader sanitised "
                                  "differs from the one that ran in the sandbox")
        for cell, done in zip(nb.cells, executed.cells, strict=True):
            if cell.cell_type == "code":
                cell.outputs = [o for o in done.get("outputs", []) if not _hand_in_output(o)]
                cell.execution_count = done.get("execution_count")
                if is_check_cell(cell):
                    cell.outputs.append(_verdict_output(cell, job.verdicts.get(
                        cell.metadata["nbgrader"]["grade_id"]), blank))
        return nb, resources


class SaveTrustedGrades(SaveAutoGrades):
    """``SaveAutoGrades`` replaced for check cells: the score is the grader's verdict."""

    def preprocess(self, nb, resources):
        self.seen = set()
        nb, resources = super().preprocess(nb, resources)
        self._zero_missing()
        return nb, resources

    def _add_score(self, cell, resources):
        if not is_check_cell(cell):
            return super()._add_score(cell, resources)
        gid = cell.metadata["nbgrader"]["grade_id"]
        self.seen.add(gid)
        grade = self.gradebook.find_grade(gid, self.notebook_id, self.assignment_id, self.student_id)
        verdict = job_of(resources, self.student_id).verdicts.get(gid)
        grade.auto_score = float(grade.max_score) if verdict is not None and verdict.passed else 0.0
        grade.needs_manual_grade = grade.manual_score is not None
        self.gradebook.db.commit()

    def _zero_missing(self):
        """A check cell absent from the notebook earns nothing (nbgrader would leave it open)."""
        with Gradebook(self.db_url) as gb:
            sub = gb.find_submission_notebook(self.notebook_id, self.assignment_id, self.student_id)
            for grade in sub.grades:
                if grade.cell.cell_type == "code" and grade.name not in self.seen \
                        and grade.auto_score is None:
                    grade.auto_score = 0.0
                    grade.needs_manual_grade = False
            gb.db.commit()


def _hand_in_output(out) -> bool:
    from labkit.handin import MIME

    return isinstance(out.get("data"), dict) and MIME in out["data"]


def _untouched(release: str, notebook: str, nb) -> bool:
    """True when ``nb`` is the released ``notebook`` with no answer cell changed."""
    from .class_summary import untouched

    path = Path(release) / f"{notebook}.ipynb" if release else None
    if path is None or not path.is_file():
        return False
    try:
        return untouched(nbformat.read(path, as_version=4), nb)
    except Exception:  # noqa: BLE001 - an unreadable release: the checks' own messages
        return False


NOT_ATTEMPTED_TEXT = ("not attempted: this notebook was handed in as it was released (no answer "
                      "cell changed), so there was nothing to check")


def _verdict_output(cell, verdict, blank: bool = False) -> nbformat.NotebookNode:
    points = float(cell.metadata["nbgrader"].get("points", 0))
    if verdict is None:
        passed, message = False, "no verdict (the cell did not hand in an answer)"
    else:
        passed, message = verdict.passed, verdict.message
    if blank and not passed:
        message = NOT_ATTEMPTED_TEXT
    got = points if passed else 0.0
    mark = "\N{CHECK MARK}" if passed else "\N{BALLOT X}"
    colour = "#1a7f37" if passed else "#b3261e"
    head = f"Grader's verdict: {mark} {got:g} / {points:g} point{'s' if points != 1 else ''}"
    text = f"{head}\n{message}"
    body = html.escape(message).replace("\n", "<br>")
    return nbformat.v4.new_output("display_data", data={
        "text/plain": text,
        "text/html": (f"<div class='{VERDICT_CLASS}' style='border:2px solid {colour};padding:0.4em "
                      f"0.8em;margin:0.3em 0'><b style='color:{colour}'>{html.escape(head)}</b>"
                      "<br><small>computed by the grader outside the notebook's kernel; only this "
                      f"counts</small><br>{body}</div>")})


class DropUnknownGradeCells(NbGraderPreprocessor):
    """Sanitising: nbgrader metadata naming a cell the release does not have is removed.

    Such a cell earns nothing either way (the report lists it under integrity); nbgrader 0.9.6's
    own ``OverwriteCells`` would strip its grade id and then fail on the cell when putting back
    deleted check cells, stopping the whole submission.
    """

    def preprocess(self, nb, resources):
        info = resources["nbgrader"]
        with Gradebook(info["db_url"]) as gb:
            known = {c.name for c in gb.find_notebook(info["notebook"], info["assignment"]).source_cells}
        for cell in nb.cells:
            meta = cell.metadata.get("nbgrader")
            if isinstance(meta, dict) and meta.get("grade_id") not in known:
                del cell.metadata["nbgrader"]
        return nb, resources


class Copies(NamedTuple):
    """The cells of a notebook that carry one grade id: which is graded, which are not."""

    kept: int                   # index of the cell graded
    others: tuple[int, ...]     # indices of the copies that count as ordinary cells
    released: bool              # True: ``kept`` has the released cell's id; False: the last copy


def copied_cells(released, nb) -> dict[str, Copies]:
    """Grade ids that more than one cell of ``nb`` carries (a cell copied in JupyterLab keeps
    its nbgrader metadata): grade id -> :class:`Copies`.

    The copy graded is the released cell itself, found by its cell id (nbformat 4.5: JupyterLab
    gives a pasted or duplicated cell a new id); when no copy has that id (a notebook saved
    without ids, or ``released`` None), the last copy, which is the one nbgrader's own
    ``DeduplicateIds`` keeps.
    """
    places: dict[str, list[int]] = {}
    for i, cell in enumerate(nb.cells):
        meta = cell.get("metadata", {}).get("nbgrader")
        gid = meta.get("grade_id") if isinstance(meta, dict) else None
        if isinstance(gid, str):
            places.setdefault(gid, []).append(i)
    ids = {}
    for cell in released.cells if released is not None else ():
        meta = cell.get("metadata", {}).get("nbgrader")
        if isinstance(meta, dict) and isinstance(meta.get("grade_id"), str) and cell.get("id"):
            ids[meta["grade_id"]] = cell["id"]
    out = {}
    for gid, where in places.items():
        if len(where) < 2:
            continue
        same = [i for i in where if gid in ids and nb.cells[i].get("id") == ids[gid]]
        kept = same[0] if len(same) == 1 else where[-1]
        out[gid] = Copies(kept, tuple(i for i in where if i != kept), len(same) == 1)
    return out


class KeepReleasedCopy(NbGraderPreprocessor):
    """Sanitising: of several cells with one grade id (a copied cell), only one stays graded.

    The one kept is chosen by :func:`copied_cells` (the released cell, by its id); the others
    lose their nbgrader metadata and run as ordinary cells, earning and costing nothing (the
    report notes the copy).  nbgrader 0.9.6's ``DeduplicateIds`` would keep the last copy and
    leave the others with empty metadata, on which ``OverwriteCells`` then fails
    (``KeyError: 'grade_id'``), costing the whole notebook.
    """

    release = Unicode("", help="the assignment's release folder (its notebooks' cell ids)").tag(
        config=True)

    def preprocess(self, nb, resources):
        released = None
        path = Path(self.release) / f"{resources['nbgrader']['notebook']}.ipynb" if self.release else None
        if path is not None and path.is_file():
            try:
                released = nbformat.read(path, as_version=4)
            except Exception:  # noqa: BLE001 - without the release, the last copy is kept
                released = None
        from .driver import COPY_MARK

        for cell in nb.cells:   # the mark is the grader's to set, never the student's
            cell.metadata.pop(COPY_MARK, None)
        for gid, copies in copied_cells(released, nb).items():
            for i in copies.others:
                del nb.cells[i].metadata["nbgrader"]
                nb.cells[i].metadata[COPY_MARK] = gid  # its hand-in is the copy's, already noted
        return nb, resources


def _sanitisers() -> list:
    """nbgrader's autograde sanitising preprocessors, with :class:`DropUnknownGradeCells` and
    :class:`KeepReleasedCopy` first."""
    from nbgrader.converters import Autograde

    return [DropUnknownGradeCells, KeepReleasedCopy,
            *Autograde.class_traits()["sanitize_preprocessors"].default()]


def sanitise(root: Path, student: str, name: str, nb) -> Any:
    """``nb`` as the grader's nbgrader autograde executes it (the same sanitising, in order)."""
    config = _config(root)
    resources = {"nbgrader": {"notebook": Path(name).stem, "assignment": ASSIGNMENT,
                              "student": student, "db_url": f"sqlite:///{root / 'gradebook.db'}"}}
    for cls in _sanitisers():
        nb, resources = cls(config=config).preprocess(nb, resources)
    return nb


def _config(root: Path):
    from traitlets.config import Config
    from traitlets.config.loader import PyFileConfigLoader

    config = PyFileConfigLoader("nbgrader_config.py", path=str(root)).load_config()
    extra = Config()
    extra.OverwriteCells.add_missing_cells = True  # a deleted check cell is put back and judged
    extra.KeepReleasedCopy.release = str(root / "release" / ASSIGNMENT)  # which copy is the cell
    extra.ReplaySandboxRun.release = str(root / "release" / ASSIGNMENT)  # an untouched notebook
    config.merge(extra)
    return config


@functools.cache
def _trusted_autograde() -> type:
    """nbgrader's ``Autograde`` that puts :attr:`job` (a :class:`JobHandle`) into the resources of
    every notebook it converts, under :data:`JOB`."""
    from nbgrader.converters import Autograde

    class TrustedAutograde(Autograde):
        job: JobHandle | None = None

        def init_single_notebook_resources(self, notebook_filename: str) -> dict[str, Any]:
            resources = super().init_single_notebook_resources(notebook_filename)
            resources[JOB] = self.job
            return resources

    return TrustedAutograde


class Course:
    """nbgrader's API on one course folder, in this process (the gradebook's only writer)."""

    def __init__(self, root: Path, max_bytes: int | None = None):
        from nbgrader.apps import NbGraderAPI
        from nbgrader.converters import Autograde
        from nbgrader.coursedir import CourseDirectory
        from nbgrader.preprocessors import Execute, SaveAutoGrades
        from traitlets.config import Config

        from .submissions import MAX_NOTEBOOK_BYTES

        self.root = root
        self.max_bytes = MAX_NOTEBOOK_BYTES if max_bytes is None else max_bytes
        #: student -> [[notebook, why, kind]]: autograde failures their own notebook caused
        self.own: dict[str, list] = {}
        config = _config(root)
        replay, save = ReplaySandboxRun, SaveTrustedGrades
        extra = Config()
        # nbgrader's own list, with execution and scoring replaced (nothing else changes)
        swap = {Execute: replay, SaveAutoGrades: save}
        default = list(Autograde.class_traits()["autograde_preprocessors"].default())
        if Execute not in default or SaveAutoGrades not in default:
            raise InstructorError("this nbgrader's autograde does not use Execute and SaveAutoGrades; "
                                  "labkit's trusted grading does not know how to hook into it")
        extra.Autograde.autograde_preprocessors = [swap.get(p, p) for p in default]
        extra.Autograde.sanitize_preprocessors = _sanitisers()
        # ClearHiddenTests finds nothing in labkit's notebooks (make_course refuses hidden parts);
        # it stays as nbgrader's own feedback list has it
        extra.GenerateFeedback.preprocessors = [
            "nbgrader.preprocessors.GetGrades", "nbconvert.preprocessors.CSSHTMLHeaderPreprocessor",
            "nbgrader.preprocessors.ClearHiddenTests", "labkit.instructor.gradebook.HideTestCode",
            "labkit.instructor.gradebook.CapFeedback",
            "labkit.instructor.offline_math.OfflineMath"]   # formulas as MathML: reads offline
        config.merge(extra)
        coursedir = CourseDirectory(config=config)
        coursedir.root = str(root)
        self.api = NbGraderAPI(coursedir=coursedir, config=config)
        self.api.log.setLevel(logging.WARNING)

    def record(self, student: str, job) -> list[str]:
        """Autograde ``student`` from the finished ``job`` and make the feedback; [] or errors.

        An autograde failure that the student's own notebook causes (one over the size limit,
        one that is not a valid notebook, one nbgrader runs out of memory or recursion on) is
        the student's: it is noted in :attr:`own` and [] returned (the score stands).
        """
        result = self._autograde(student, job)
        if not result.get("success"):
            own = self._students_own(student, result)
            if own:
                self.own[student] = own
                return []
            return ["nbgrader's autograde failed: " + _last_line(result)]
        result = self.api.generate_feedback(ASSIGNMENT, student, force=True)
        if not result.get("success"):
            return ["nbgrader's generate_feedback failed: " + _last_line(result)]
        from .offline_math import drop_mathjax

        drop_mathjax(self.root / "feedback" / student / ASSIGNMENT)   # nothing from a CDN
        return []

    def _autograde(self, student: str, job) -> dict:
        """nbgrader's ``autograde`` of ``student`` (forced, the student created if new), as
        ``NbGraderAPI.autograde`` runs it, with ``job`` handed to the preprocessors in resources."""
        from nbgrader.utils import capture_log, temp_attrs

        with temp_attrs(self.api.coursedir, assignment_id=ASSIGNMENT, student_id=student):
            app = _trusted_autograde()(coursedir=self.api.coursedir, parent=self.api)
            app.job = JobHandle(student, job)
            app.force = True
            app.create_student = True
            return capture_log(app)

    def _students_own(self, student: str, result: dict) -> list:
        """[[notebook, why, kind]] when the student's own notebook explains an autograde failure."""
        from .submissions import TOO_LARGE, too_large_reason

        text = f"{result.get('error') or ''}\n{result.get('log') or ''}"
        if any(t in text.lower() for t in ("no space left", "disk quota", "disk is full")):
            return []   # the disk, not the notebook
        out = []
        for path in sorted((self.root / "submitted" / student / ASSIGNMENT).glob("*.ipynb")):
            size = path.stat().st_size
            if size > self.max_bytes:
                out.append([path.name, too_large_reason(path.name, size, self.max_bytes), TOO_LARGE])
                continue
            try:
                nbformat.validate(nbformat.read(path, as_version=4))
            except Exception as exc:  # noqa: BLE001 - nbformat raises several kinds
                out.append([path.name, f"{path.name} is not a valid notebook ({type(exc).__name__}: "
                            f"{str(exc)[:200]}); nbgrader's autograde failed on it: "
                            f"{_last_line(result)}", "notebook nbgrader cannot grade"])
        if not out and any(t in text for t in _OWN_FAILURES):
            name = next((p.name for p in (self.root / "submitted" / student / ASSIGNMENT).glob("*.ipynb")
                         if p.stem in text), "?")
            out.append([name, f"nbgrader's autograde failed on the student's notebook: "
                        f"{_last_line(result)}", "notebook nbgrader cannot grade"])
        return out

    def record_empty(self, student: str) -> None:
        """A student who handed in no notebook: a submission with every score 0."""
        with Gradebook(f"sqlite:///{self.root / 'gradebook.db'}") as gb:
            gb.update_or_create_student(student)
            sub = gb.update_or_create_submission(ASSIGNMENT, student)
            for nb in sub.notebooks:
                for grade in nb.grades:
                    grade.auto_score, grade.needs_manual_grade = 0.0, False
            gb.db.commit()


#: exceptions of nbgrader's autograde that a notebook's own content causes (its size or form)
_OWN_FAILURES = ("MemoryError", "RecursionError", "NotJSONError", "JSONDecodeError",
                 "ValidationError", "Notebook JSON is invalid")


#: what nbgrader's log says when the disk or a quota is full (the line then given as the reason)
_DISK_FULL = ("no space left on device", "disk quota exceeded", "database or disk is full")


def _last_line(result: dict) -> str:
    """The reason of a failed nbgrader call: a line saying the disk is full if there is one, else
    the last line of its error (nbgrader's own last line only says "see the traceback")."""
    for text in (result.get("error"), result.get("log")):
        for line in (text or "").splitlines():
            if any(t in line.lower() for t in _DISK_FULL):
                return line.strip()[:300]
    text = (result.get("error") or result.get("log") or "no message").strip().splitlines()
    return text[-1][:300] if text else "no message"


# -- the roster and the due date (issue 27): written here, in the grading process, like the scores

def _utc(when):
    """An aware datetime as the naive UTC nbgrader's gradebook keeps."""
    import datetime as dt

    return None if when is None else when.astimezone(dt.UTC).replace(tzinfo=None)


def fill_students(root: Path, people: dict) -> None:
    """nbgrader's students table: student id -> dict of ``first_name``, ``last_name``, ``email``
    and ``lms_user_id`` (a value None or "" leaves what the table has)."""
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gb:
        for sid, info in people.items():
            gb.update_or_create_student(sid, **{k: v for k, v in info.items() if v})


def set_deadlines(root: Path, duedate, deadlines: dict) -> None:
    """The assignment's due date (aware datetime or None) and, per student being graded, the
    extension nbgrader adds to it (student id -> the student's own aware due date).

    nbgrader's ``AssignLatePenalties`` (in autograde) then compares the submission's
    ``timestamp.txt`` with ``duedate + extension`` and applies the course's
    ``LateSubmissionPlugin`` (``c.LateSubmissionPlugin.penalty_method`` in nbgrader_config.py).
    """
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gb:
        gb.update_or_create_assignment(ASSIGNMENT, duedate=_utc(duedate))
        for sid, own in deadlines.items():
            gb.update_or_create_student(sid)
            extension = None
            if own is not None and duedate is not None and own != duedate:
                extension = _utc(own) - _utc(duedate)
            # the timestamp is read again by autograde from timestamp.txt (None: none handed in)
            gb.update_or_create_submission(ASSIGNMENT, sid, extension=extension, timestamp=None)
