"""``python -m labkit grade COURSE``: a class's submissions to trusted grades, feedback and a report.

Student code is untrusted.  Each new or changed submission is executed in a bubblewrap sandbox
(:mod:`labkit.instructor.sandbox`) that holds only that student's notebooks and the student
release's package; each check cell, as released, hands the answers out as data; a trusted
process that never ran the student's code reads them back (:mod:`~labkit.instructor.answers`)
and judges them (:mod:`~labkit.instructor.verdicts`); the scores go into nbgrader's gradebook
through nbgrader's own autograde, from this one process (:mod:`~labkit.instructor.gradebook`).
Nothing the student's code does can change a score: patching labkit, numpy or the checks inside
the kernel changes what the kernel shows, and the sandbox has nothing else to write to.

Pipeline, per run:

0. the course folder is checked before anything runs (:mod:`~labkit.instructor.course_checks`:
   writable, a readable gradebook, this labkit's notebooks, a well-formed state);
1. ``generate_assignment`` when the release is missing or was made from other sources;
2. ``--submissions DIR`` (or a zip of it) copied into ``COURSE/submitted``
   (:mod:`~labkit.instructor.submissions`);
3. for each submission whose files (or the course) changed since it was last graded: sanitise
   its notebooks as nbgrader would, then run and judge them in a worker process (``--jobs N``
   at once, default: the number of cores);
4. as each worker finishes: nbgrader's autograde records the trusted scores and
   ``generate_feedback`` writes the feedback, then the state file records the student as done —
   so a run killed halfway leaves every student either fully recorded or to be graded again.
   A student whose recording or feedback fails (a full disk, nbgrader failing) is not marked
   done: the run goes on with the others, names the cause (a full disk as such), ends with exit
   status 1 from the command, and the next plain run grades that student again;
5. ``nbgrader export`` (``grades.csv``) and the class report (:mod:`~labkit.instructor.grade_report`);
   with a roster (``--roster``, :mod:`~labkit.instructor.roster`) or a due date (``--duedate``)
   also ``grades_canvas.csv``, ``grades_moodle.csv`` and ``grading_roster.csv``
   (:mod:`~labkit.instructor.lms_export`).  The roster is read (and refused, naming file, line
   and column) in step 0; its names, emails and LMS ids go into nbgrader's students table, and
   the due date with each student's extension into nbgrader's gradebook before step 3, so
   nbgrader's own late penalty applies to the time in each submission's ``timestamp.txt``.

A course with per-student variants (``COURSE/labkit_variants.json``, made by ``python -m labkit
course COURSE --variants SEED``) runs each submission's kernels on its folder's student id and
judges every answer on that student's variant (:mod:`~labkit.instructor.course_variants`); a
notebook declaring another variant is listed under integrity, and ``grading_variants.csv``
lists each student's variant with its expected answers.

A notebook over the size limit (:data:`~labkit.instructor.submissions.MAX_NOTEBOOK_BYTES`, or
``--max-notebook-mb``, kept in the state for later runs) is never parsed: not imported, not run,
listed in the report as the student's own doing (a valid score, 0 for that notebook).

``COURSE/labkit_grading.json`` is the state (hashes of each submission and of the course set-up);
it and the per-student records are written whole or not at all (a temporary file in the same
folder, flushed to disk, then renamed over the old one), so a full disk never truncates them;
``COURSE/labkit_grading/<student>.json`` keeps what the driver saw for each student (the
notebooks' statuses, the verdicts, the integrity events), which the report is made from.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import errno
import hashlib
import json
import multiprocessing
import os
import stat
import sys
import tempfile
from pathlib import Path
from typing import TextIO

from .._validate import read_json_file
from . import InstructorError
from . import course_checks as checks
from .course_variants import course_seed, student_table, write_table
from .nbgrader_course import ASSIGNMENT, run_nbgrader
from .sandbox import Limits
from .submissions import MAX_NOTEBOOK_BYTES, TOO_LARGE, folders, import_submissions, refused, too_large_reason
from .worker import Job, run_job

__all__ = ["GradeRun", "grade_course", "summary", "submission_hash", "course_limits",
           "STATE_FILE", "RECORDS", "disk_full", "os_error_text"]

STATE_FILE = "labkit_grading.json"
RECORDS = "labkit_grading"          # one JSON file per student: what the driver saw


@dataclasses.dataclass(frozen=True)
class GradeRun:
    """What one :func:`grade_course` call did.

    Attributes
    ----------
    course : Path
        The course folder.
    generated : bool
        True when ``generate_assignment`` ran.
    graded, unchanged : tuple of str
        Students graded in this run, and students whose submission and course did not change.
    failed : dict
        Student -> why recording or feedback failed (a course-side problem, a full disk): these
        students are not marked graded, and the next run grades them again.
    imported : dict
        Student -> notes on the import from ``--submissions``.
    report : object
        The :class:`labkit.instructor.grade_report.ClassReport` written.
    seconds, cpu : dict
        Student -> wall time and CPU time [s] of running and judging the submission.
    sandboxed : bool
        False when run with ``--no-sandbox``.
    jobs : int
        Submissions graded at once.
    """

    course: Path
    generated: bool
    graded: tuple[str, ...]
    unchanged: tuple[str, ...]
    failed: dict
    imported: dict
    report: object
    seconds: dict = dataclasses.field(default_factory=dict)
    cpu: dict = dataclasses.field(default_factory=dict)
    sandboxed: bool = True
    jobs: int = 1
    max_notebook_bytes: int = MAX_NOTEBOOK_BYTES
    lms_files: tuple = ()       # grades_canvas.csv, grades_moodle.csv, grading_roster.csv written
    scheduler: str | None = None   # the Dask scheduler the submissions were run on (None: here)


def grade_course(course: str | Path, submissions: str | Path | None = None, *,
                 progress: TextIO | None = sys.stderr, regrade: bool = False, jobs: int | None = None,
                 sandbox: bool = True, limits: Limits | None = None,
                 max_notebook_mb: float | None = None, roster: str | Path | None = None,
                 duedate: str | None = None, judge_seconds: float | None = None,
                 pass_mark: float | None = None, scheduler: str | None = None,
                 scheduler_timeout: float | None = None) -> GradeRun:
    """Grade every new or changed submission of a course folder and write the class report.

    Parameters
    ----------
    course : path
        A course folder made by :func:`labkit.instructor.nbgrader_course.make_course`.
    submissions : path, optional
        A folder with one sub-folder per student, or a zip file of one; copied into
        ``COURSE/submitted`` first.
    progress : text stream or None
        Where the progress lines go (None: silent).
    regrade : bool
        Grade every student again, changed or not (always done when the course has no
        gradebook yet, for example after a damaged one was moved away).
    jobs : int, optional
        Submissions run at once (default: the number of cores).
    sandbox : bool
        False runs the submissions without a sandbox, for trusted code only (the report says so).
    limits : Limits, optional
        Time, memory, disk and output limits (default: the course's cell limit, see
        :func:`course_limits`).
    max_notebook_mb : float, optional
        The largest notebook graded, in MB (2**20 bytes); kept in the grading state, so later
        runs use it too (default: the last one given, else
        :data:`~labkit.instructor.submissions.MAX_NOTEBOOK_BYTES`).  A larger notebook is not
        read, run or graded, and the report lists it as the student's own doing.
    roster : path, optional
        The class list as Canvas or Moodle export it (:mod:`~labkit.instructor.roster`); kept in
        the course (``labkit_roster.csv``) for later runs.  Names, emails and LMS ids go into
        nbgrader's students table; ``grades_canvas.csv`` and ``grades_moodle.csv`` are written
        (:mod:`~labkit.instructor.lms_export`), and the report lists who is on the roster without
        a submission and who handed in without being on it.
    duedate : str, optional
        The due date, ISO with its zone (``2026-12-01T23:59:00+01:00``), or ``"none"`` to remove
        it; kept for later runs.  Set as nbgrader's assignment due date (per-student extensions
        from the roster's ``Extension`` column), so nbgrader's late penalty applies; each
        submission's time is its ``timestamp.txt``.
    judge_seconds : float, optional
        Seconds of the grader's own CPU time the verdicts on one submission may take together
        (the grader's logic, run outside the sandbox); kept in the grading state like
        ``max_notebook_mb`` (default: the last one given, else
        :data:`~labkit.instructor.worker.JUDGE_BUDGET_SECONDS`).  The check cells left when it
        is spent score 0, each with a message saying so; the score stands (the student's own
        answers caused it).  It overrides ``limits.judge``.
    pass_mark : float, optional
        Points at or above which the class summary counts a total as passed; kept in the grading
        state like ``max_notebook_mb`` (default: the last one given, else half the points).
    scheduler : str, optional
        A Dask scheduler's address (``tcp://HOST:8786``) or scheduler file: each submission's
        sandbox run and judging goes to that cluster's workers (:mod:`~labkit.instructor.cluster`),
        after every worker's sandbox, labkit and libraries were checked; everything is still
        recorded and written here, with the same resume rules.  Not with ``jobs`` above 1 (the
        workers' threads say how many run at once).
    scheduler_timeout : float, optional
        Seconds to wait for the scheduler and its first worker (default
        :data:`~labkit.instructor.cluster.CONNECT_SECONDS`).

    Raises
    ------
    InstructorError
        Before anything runs (:mod:`~labkit.instructor.course_checks`): for a folder that is not
        a course, a course folder that cannot be written, a gradebook that cannot be read, a
        course made from other notebooks than this labkit's, a gradebook whose submissions
        belong to other notebooks, or a grading state that is damaged; later, for a sandbox
        that cannot be made (:class:`labkit.instructor.sandbox.SandboxUnavailable`, naming
        what is missing).
    """
    if scheduler is not None and jobs is not None and jobs != 1:
        raise InstructorError(f"--scheduler and --jobs {jobs} cannot go together: with --scheduler "
                              "the cluster's workers run the submissions (as many at once as they "
                              "have threads); drop --jobs, or drop --scheduler to grade on this "
                              "machine")
    jobs = _jobs(jobs)
    root = _check_course(course)
    # everything that can be seen before nbgrader or a sandbox runs is refused here
    checks.writable(root)
    state = _read_state(root)
    if not checks.gradebook(root):
        regrade = True  # a new gradebook holds no score yet: every student is graded into it
    checks.same_notebooks(root)
    max_bytes = _notebook_limit(root, state, max_notebook_mb)
    class_list = checks.roster(root, roster)
    due, due_changed = _duedate(root, state, duedate)
    budget = _judge_budget(root, state, judge_seconds)
    from .class_summary import check_pass_mark, pass_mark_setting
    from .grade_report import build_report, released_notebooks, write_report  # nbgrader: seconds
    from .grading_log import nbgrader_to_log

    pass_points, changed = pass_mark_setting(state, pass_mark, root / STATE_FILE)
    with nbgrader_to_log(root):   # nbgrader's and SQLAlchemy's warnings: the course's log file
        generated = _ensure_release(root, state)
        check_pass_mark(root, pass_points)
    if changed:
        _write_state(root, state)
    names = [p.name for p in released_notebooks(root / "release" / ASSIGNMENT)]
    imported = {}
    if submissions is not None:
        imported = import_submissions(submissions, root, names, state, max_bytes)
        _write_state(root, state)
    students = _students(root)
    checks.timestamps(root, students)
    if roster is not None:
        from .roster import keep_copy

        keep_copy(Path(roster), root, lambda path, text: _write_atomic(path, text))
    matched = class_list.match(students)[0] if class_list is not None else {}
    deadlines = {s: (matched[s].deadline(due) if s in matched and due is not None else due)
                 for s in students}   # extensions only count with a due date
    limits = limits or course_limits(root)
    if budget is not None:
        limits = dataclasses.replace(limits, judge=budget)
    seed = course_seed(root)
    fingerprint = _course_fingerprint(root, sandbox, limits, max_bytes)
    todo, unchanged = [], []
    for student in students:
        # a due date (the student's own, with the extension) is part of what was graded: nbgrader
        # applies the late penalty at autograde (without one, the hashes of earlier runs stand)
        own = deadlines[student]
        mark = fingerprint if own is None else f"{fingerprint}|due {own.isoformat()}"
        digest = submission_hash(root / "submitted" / student / ASSIGNMENT, mark)
        entry = state["graded"].get(student, {})
        done = entry.get("hash") == digest and (root / RECORDS / f"{student}.json").is_file()
        (unchanged if done and not regrade else todo).append((student, digest))
    cluster = None
    if scheduler is not None and todo:   # before anything is written: an unreachable one stops here
        from .cluster import CONNECT_SECONDS, Cluster

        cluster = Cluster(scheduler, CONNECT_SECONDS if scheduler_timeout is None else scheduler_timeout)
        jobs = cluster.threads
    try:
        graded, failed, seconds, cpu = _grade_todo(
            root, state, students, unchanged, todo, class_list, matched, due, due_changed, deadlines,
            names, max_bytes, limits, sandbox, seed, progress, jobs, cluster)
    finally:
        if cluster is not None:
            cluster.close()
    try:
        run_nbgrader(root, "export")
        records = {s: _read_record(root, s) for s in students}
        with nbgrader_to_log(root):
            report = build_report(root, students, records, folders(state), refused(state), max_bytes,
                                  pass_points)
        lms_files = ()
        if class_list is not None or due is not None:
            from .lms_export import standings, write_lms_files

            meaningless = {p.student for p in report.problems if not p.valid} | set(failed)
            standing = standings(root, class_list, students, due, meaningless)
            report = dataclasses.replace(report, roster=standing)
            lms_files = tuple(write_lms_files(root, standing, _write_atomic))
        else:
            (root / "grading_roster.csv").unlink(missing_ok=True)   # a due date removed
        write_report(root, report)
        table = root / "grading_variants.csv"
        if seed is not None:
            names = folders(state)
            write_table(table, student_table([(s, names.get(s, s)) for s in students], seed))
        else:
            table.unlink(missing_ok=True)  # a course that no longer has variants
    except (OSError, InstructorError) as exc:
        text = os_error_text(exc) if isinstance(exc, OSError) else str(exc)
        if disk_full(root, text):
            text = _full_disk(root, text)
        left = (f"; not recorded, to be graded by the next run: {', '.join(sorted(failed))}"
                if failed else "")
        raise InstructorError(f"the grades and the class report could not be written: {text}{left}"
                              f" ({len(graded)} submission(s) were graded and recorded)") from None
    return GradeRun(root, generated, tuple(graded), tuple(s for s, _ in unchanged), failed, imported,
                    report, seconds, cpu, sandbox, jobs, max_bytes, lms_files, scheduler)


def _grade_todo(root, state, students, unchanged, todo, class_list, matched, due, due_changed,
                deadlines, names, max_bytes, limits, sandbox, seed, progress, jobs, cluster):
    """Steps 3 and 4 for the students in ``todo``: run, judge, record (``cluster``: on Dask)."""
    from .gradebook import Course, fill_students, set_deadlines
    from .grading_log import nbgrader_to_log
    from .progress import Progress

    with nbgrader_to_log(root):
        if class_list is not None:   # nbgrader's students table: names, emails, LMS ids
            _, _, missing = class_list.match(students)
            people = {sid: m for sid, m in matched.items()} | {m.sid: m for m in missing}
            fill_students(root, {sid: {"first_name": m.first, "last_name": m.last, "email": m.email,
                                       "lms_user_id": m.lms_user_id} for sid, m in people.items()})
        if due is not None or due_changed:
            set_deadlines(root, due, {s: deadlines[s] for s, _ in todo})
    bar = Progress(progress, len(students), len(unchanged), jobs)
    graded, failed, seconds, cpu = [], {}, {}, {}
    if todo:
        # a student being graded is not done until recorded again: a run that stops (or fails
        # to record) before that leaves the student to be graded, even under --regrade
        if any(state["graded"].pop(s, None) is not None for s, _ in todo):
            _write_state(root, state)
        with tempfile.TemporaryDirectory(prefix="labkit-grade-") as tmp:
            package = _package(Path(tmp), root, sandbox and cluster is None)
            if cluster is not None:   # every worker checked, the package sent, before any task
                cluster.check(package, sandbox)
            recorder = Course(root, max_bytes)
            unprepared: dict[str, list] = {}
            inputs = {s: _inputs(root, s, names, unprepared, max_bytes) for s, _ in todo}
            digests = dict(todo)
            work = [(s, nbs) for s, nbs in inputs.items() if nbs]
            for student in [s for s, nbs in inputs.items() if not nbs]:
                errors = _recorded(root, student, lambda s=student: recorder.record_empty(s) or [])
                if _finish(root, state, student, digests[student], None, errors,
                           unprepared.get(student, [])):
                    graded.append(student)
                    bar.done(student, "no notebook handed in (0 points)")
                else:
                    failed[student] = errors
                    bar.done(student, "NOT RECORDED: " + errors[0])
            runs = (_run_jobs(work, package, limits, sandbox, jobs, root, bar, seed) if cluster is None
                    else cluster.run(work, limits, sandbox, [str(root)], bar, seed))
            for job in runs:
                if not isinstance(job, Job):   # a cluster task that failed: not the student's doing
                    errors = [job.reason]
                    _finish(root, state, job.student, digests[job.student], None, errors,
                            unprepared.get(job.student, []))
                    failed[job.student] = errors
                    bar.done(job.student, "NOT RECORDED: " + errors[0])
                    continue
                errors = _recorded(root, job.student, lambda j=job: recorder.record(j.student, j))
                seconds[job.student], cpu[job.student] = job.wall, job.cpu
                # an autograde failure the student's own notebook caused: noted, the score stands
                own = recorder.own.pop(job.student, [])
                if _finish(root, state, job.student, digests[job.student], job, errors,
                           unprepared.get(job.student, []) + own):
                    graded.append(job.student)
                    bar.done(job.student, f"graded in {job.wall:.0f} s ({job.cpu:.0f} s CPU)")
                else:
                    failed[job.student] = errors
                    bar.done(job.student, "NOT RECORDED: " + errors[0])
    bar.close()
    return graded, failed, seconds, cpu


#: what nbgrader, SQLite and Python say when a disk or a quota is full
_FULL_TEXTS = ("no space left on device", "disk quota exceeded", "database or disk is full",
               f"[errno {errno.ENOSPC}]", f"[errno {errno.EDQUOT}]")


def disk_full(root: Path, text: str | BaseException) -> bool:
    """True when ``text`` (an error or its message) says a disk or quota is full, or when the
    disk holding ``root`` has almost nothing left (under 1 MB)."""
    if isinstance(text, OSError) and text.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    if any(t in str(text).lower() for t in _FULL_TEXTS):
        return True
    try:
        st = os.statvfs(root)
    except OSError:
        return False
    return st.f_bavail * st.f_frsize < 2 ** 20


def _full_disk(root: Path, why: str) -> str:
    try:
        st = os.statvfs(root)
        free = f"{st.f_bavail * st.f_frsize / 2 ** 20:.1f} MB free"
    except OSError:
        free = "free space unknown"
    return (f"the disk holding {root} is full ({free}; {why}): free space on it (or raise the "
            "quota) and run the same command again")


def os_error_text(exc: OSError) -> str:
    """An OSError as one line: its message and the file it names."""
    where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
    return f"{exc.strerror or exc}{where}"


def _recorded(root: Path, student: str, record) -> list[str]:
    """Run ``record()`` (nbgrader's autograde and feedback for ``student``); [] or why it failed,
    a full disk named as such."""
    from .grading_log import nbgrader_to_log

    try:
        with nbgrader_to_log(root):   # nbgrader's and SQLAlchemy's warnings: the course's log file
            errors = list(record())
    except OSError as exc:
        errors = [os_error_text(exc)]
        if disk_full(root, exc):
            return [_full_disk(root, errors[0]) + f"; {student} stays to be graded"]
        return errors
    if errors and disk_full(root, " ".join(errors)):
        return [_full_disk(root, errors[0]) + f"; {student} stays to be graded"]
    return errors


def _notebook_limit(root: Path, state: dict, mb: float | None) -> int:
    """The notebook size limit in bytes: ``mb`` (kept in the state), else the state's, else the
    default."""
    if mb is not None:
        if isinstance(mb, bool) or not isinstance(mb, (int, float)) or not 0 < mb <= 2048:
            raise InstructorError(f"--max-notebook-mb must be a number of MB above 0 and at most "
                                  f"2048, got {mb!r}")
        if state.get("max_notebook_mb") != mb:
            state["max_notebook_mb"] = mb
            _write_state(root, state)
    mb = state.get("max_notebook_mb")
    if mb is None:
        return MAX_NOTEBOOK_BYTES
    if isinstance(mb, bool) or not isinstance(mb, (int, float)) or not 0 < mb <= 2048:
        raise InstructorError(f"the grading state {root / STATE_FILE}: the entry 'max_notebook_mb' is "
                              f"{mb!r}, not a number of MB above 0 and at most 2048 (changed by hand or "
                              "damaged); delete that entry to use the default, or give "
                              "--max-notebook-mb MB")
    return int(mb * 2 ** 20)


def _duedate(root: Path, state: dict, given: str | None):
    """(the due date, aware, or None; True when ``given`` changed it): ``given`` (``"none"``
    removes it) is kept in the state, else the state's."""
    from .roster import parse_duedate

    changed = False
    if given is not None:
        text = str(given).strip()
        if text.lower() == "none":
            changed = state.pop("duedate", None) is not None
        else:
            value = parse_duedate(text).isoformat()
            changed = state.get("duedate") != value
            state["duedate"] = value
        if changed:
            _write_state(root, state)
    kept = state.get("duedate")
    return (None if kept is None else parse_duedate(kept, f"the grading state {root / STATE_FILE}")), changed


def _judge_budget(root: Path, state: dict, seconds: float | None) -> float | None:
    """The judging budget per submission [s of CPU]: ``seconds`` (kept in the state), else the
    state's, else None (the limits' own, by default JUDGE_BUDGET_SECONDS)."""
    if seconds is not None:
        if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or \
                not 1 <= seconds <= 86400:
            raise InstructorError(f"--judge-seconds must be a number of seconds from 1 to 86400, "
                                  f"got {seconds!r}")
        if state.get("judge_seconds") != seconds:
            state["judge_seconds"] = seconds
            _write_state(root, state)
    seconds = state.get("judge_seconds")
    if seconds is None:
        return None
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not 1 <= seconds <= 86400:
        raise InstructorError(f"the grading state {root / STATE_FILE}: the entry 'judge_seconds' is "
                              f"{seconds!r}, not a number of seconds from 1 to 86400 (changed by hand "
                              "or damaged); delete that entry to use the default, or give "
                              "--judge-seconds S")
    return float(seconds)


def _jobs(jobs: int | None) -> int:
    if jobs is None:
        cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else range(os.cpu_count() or 1)
        return max(1, len(cores))
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 256:
        raise InstructorError(f"--jobs must be a whole number from 1 to 256, got {jobs!r}")
    return jobs


def course_limits(root: Path) -> Limits:
    """The sandbox limits for a course: its cell time limit (``Execute.timeout``) and defaults."""
    from traitlets.config.loader import PyFileConfigLoader

    try:
        config = PyFileConfigLoader("nbgrader_config.py", path=str(root)).load_config()
        cell = int(config.Execute.timeout) if "timeout" in config.Execute else 60
    except Exception:  # noqa: BLE001 - a config we cannot read: the defaults
        cell = 60
    cell = max(1, cell)
    return Limits(cell=cell, notebook=max(10 * cell, 300), submission=max(30 * cell, 1200))


def _package(tmp: Path, root: Path, sandbox: bool) -> Path:
    """The student release's package for the sandbox; the sandbox is probed before anything runs."""
    from . import project_root
    from .sandbox import prepare_package, probe

    package = prepare_package(tmp / "package")
    if sandbox:
        hide = [root]
        try:
            hide.append(project_root())
        except InstructorError:
            pass
        probe(package, hide=hide)
    return package


def _inputs(root: Path, student: str, names: list[str], unprepared: dict,
            max_bytes: int = MAX_NOTEBOOK_BYTES) -> list[tuple[str, str]]:
    """The student's notebooks, sanitised as nbgrader would, as JSON text (name order).

    A notebook nbgrader cannot sanitise is left out (graded 0) and noted in ``unprepared``; one
    over ``max_bytes`` is not even parsed (noted there as too large).
    """
    import nbformat

    from .gradebook import sanitise

    out = []
    for name in names:
        path = root / "submitted" / student / ASSIGNMENT / name
        if not path.is_file():
            continue
        size = path.stat().st_size
        if size > max_bytes:
            unprepared.setdefault(student, []).append(
                [name, too_large_reason(name, size, max_bytes), TOO_LARGE])
            continue
        try:
            nb = nbformat.read(path, as_version=4)
        except Exception:  # noqa: BLE001 - nbformat raises several kinds for a damaged file
            continue  # reported as an unreadable notebook; nbgrader skips it too
        try:
            out.append((name, nbformat.writes(sanitise(root, student, name, nb))))
        except Exception as exc:  # noqa: BLE001 - one odd notebook never stops the class
            unprepared.setdefault(student, []).append(
                [name, f"{type(exc).__name__}: {str(exc)[:200]}"])
    return out


def _run_jobs(work, package: Path, limits: Limits, sandbox: bool, jobs: int, root: Path, bar,
              seed: str | None = None):
    """Run the submissions in ``jobs`` worker processes; yield each :class:`Job` as it finishes
    (``bar``: :class:`~labkit.instructor.progress.Progress`, told who runs)."""
    hide = [str(root)]
    if jobs == 1 or len(work) == 1:
        for student, nbs in work:
            bar.started(student)
            yield run_job(student, nbs, str(package), limits, sandbox, hide, seed)
        return
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = {pool.submit(run_job, s, nbs, str(package), limits, sandbox, hide, seed): s
                   for s, nbs in work}
        waiting = [s for s, _ in work]   # the pool starts them in this order
        for student in waiting[:jobs]:
            bar.started(student)
        del waiting[:jobs]
        for future in concurrent.futures.as_completed(futures):
            if waiting:
                bar.started(waiting.pop(0))
            yield future.result()


def _finish(root: Path, state: dict, student: str, digest: str, job: Job | None,
            errors: list[str], unprepared: list) -> bool:
    """Write what the driver saw for ``student``, then mark the student as graded (in that order).

    Not marked when ``errors`` says the recording failed: the student stays to be graded.  When a
    write fails, its reason is added to ``errors`` and False returned (the student stays to be
    graded as well).
    """
    record = _record(student, job, errors)
    record["unprepared"] = unprepared
    try:
        folder = root / RECORDS
        folder.mkdir(exist_ok=True)
        _write_atomic(folder / f"{student}.json", json.dumps(record, indent=1, sort_keys=True))
        if errors:
            return False
        state["graded"][student] = {"hash": digest, "failed": []}
        _write_state(root, state)
    except OSError as exc:
        state["graded"].pop(student, None)
        why = os_error_text(exc)
        if not errors:
            errors.append((_full_disk(root, why) if disk_full(root, exc) else
                           f"its record could not be written: {why}") + f"; {student} stays to be graded")
        return False
    return True


def _record(student: str, job: Job | None, errors: list[str]) -> dict:
    if job is None:
        return {"student": student, "sandboxed": None, "notebooks": {}, "verdicts": {}, "events": [],
                "errors": errors, "cpu": 0.0, "wall": 0.0}
    notebooks, events = {}, []
    for name, run in job.runs.items():
        exits = []
        for i, cell in enumerate(run.notebook.cells):
            for out in cell.get("outputs", []) if cell.cell_type == "code" else []:
                timed_out = i in run.timeouts or (run.status == "timeout" and i == run.cell)
                if out.get("output_type") == "error" and not timed_out:
                    exits.append([i, cell.metadata.get("nbgrader", {}).get("grade_id"),
                                  str(out.get("ename", ""))[:60], str(out.get("evalue", ""))[:300]])
        notebooks[name] = {"status": run.status, "cell": run.cell, "timeouts": run.timeouts,
                           "seconds": round(run.seconds, 2), "cpu": round(run.cpu, 2),
                           "detail": run.detail, "errors": exits,
                           "cells": [_cell_label(c, i) for i, c in enumerate(run.notebook.cells)]}
        events += [dataclasses.asdict(e) for e in run.events]
    verdicts = {g: dataclasses.asdict(v) for g, v in job.verdicts.items()}
    return {"student": student, "sandboxed": job.sandboxed, "notebooks": notebooks, "verdicts": verdicts,
            "events": events, "errors": errors, "cpu": round(job.cpu, 2), "wall": round(job.wall, 2),
            "bounds": job.bounded_by, **({} if job.variant is None else {"variant": job.variant})}


def _cell_label(cell, index: int) -> str:
    gid = cell.metadata.get("nbgrader", {}).get("grade_id")
    return f"cell {index + 1}" + (f" ({gid})" if gid else "")


def _read_record(root: Path, student: str) -> dict | None:
    path = root / RECORDS / f"{student}.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def summary(run: GradeRun) -> str:
    """What the command prints: who was graded, what could not be, where the results are."""
    report = run.report
    lines = [f"{len(run.graded)} submission(s) graded, {len(run.unchanged)} unchanged since the "
             f"last run (not graded again){'; release generated' if run.generated else ''}"]
    if not run.sandboxed:
        lines.append("WITHOUT A SANDBOX (--no-sandbox): the submissions' code could read and change "
                     "anything this account can; use this for trusted code only")
    if run.scheduler is not None and run.graded:
        lines.append(f"run on the Dask cluster at {run.scheduler} ({run.jobs} at once); recorded here")
    for student, notes in sorted(run.imported.items()):
        lines += [f"  {student}: {n}" for n in notes]
    if report.not_imported:
        lines.append("not imported from --submissions (see the report):")
        lines += [f"  {r.path} ({r.kind}): {r.reason}" for r in report.not_imported]
    if run.failed:
        lines.append(f"NOT RECORDED ({len(run.failed)} student(s); they stay to be graded, and the "
                     "next run grades them again):")
        lines += [f"  {s}: {'; '.join(e)}" for s, e in sorted(run.failed.items())]
    from .grade_report import NOT_ATTEMPTED
    from .grading_log import LOG_FILE
    from .report_page import summary_lines

    setup = [p for p in report.problems if not p.valid]
    own = [p for p in report.problems if p.valid and p.kind != NOT_ATTEMPTED]
    blank = [p for p in report.problems if p.kind == NOT_ATTEMPTED]
    bad = sorted({p.student for p in setup})
    lines.append(f"course set-up problems ({len(bad)} student(s); these scores mean nothing, fix the "
                 "set-up and grade again):" if bad else "no course set-up problem")
    lines += [f"  {p.student}, {p.notebook} ({p.kind}): {p.reason}" for p in setup]
    if own:
        lines.append("stopped by the student's own code (scores valid):")
        lines += [f"  {p.student}, {p.notebook} ({p.kind}): {p.reason}" for p in own]
    if blank:
        lines.append(f"not attempted (handed in as released, {len(blank)} notebook(s)):")
        lines += [f"  {s}: {', '.join(p.notebook for p in blank if p.student == s)}"
                  for s in sorted({p.student for p in blank})]
    lines += [f"sandbox bounded by {b}" for b in report.bounds]
    flagged = sorted({i.student for i in report.integrity})
    if flagged:
        lines.append(f"integrity: {len(report.integrity)} item(s) for {', '.join(flagged)} "
                     "(see the report)")
    if report.copies:
        lines.append(f"possible copies: {len(report.copies)} group(s) of students with the same or nearly "
                     "the same answer (grading_copies.csv)")
        lines += [f"  {c.task}: {', '.join(c.students)} ({c.similarity:.0%} alike, {c.compared})"
                  for c in report.copies]
    if getattr(report, "roster", None) is not None:
        lines += report.roster.lines()
    root = run.course
    lines += [f"class: {t}" for t in summary_lines(report)]
    if (root / "grading_variants.csv").is_file():
        lines.append(f"variants: {root / 'grading_variants.csv'} (each student's parameters and "
                     "expected answers)")
    lines += [f"grades:   {root / 'grades.csv'}",
              f"report:   {root / 'grading_report.html'} (and .md; tables grading_*.csv, "
              "figures grading_scores.png and grading_totals.png)",
              f"feedback: {root / 'feedback'}/<student>/{ASSIGNMENT}/*.html",
              f"log:      {root / LOG_FILE} (nbgrader's own warnings)"]
    names = {p.name for p in run.lms_files}
    if "grades_canvas.csv" in names:
        lines.append(f"LMS:      {root / 'grades_canvas.csv'} (Canvas: Grades > Import), "
                     f"{root / 'grades_moodle.csv'} (Moodle: Import > CSV file, identify users by "
                     "email, ID number or username)")
    if "grading_roster.csv" in names:
        lines.append(f"roster:   {root / 'grading_roster.csv'} (who handed in, when, how late, the score)")
    return "\n".join(lines)


def _check_course(course: str | Path) -> Path:
    return checks.course_folder(course)


def _ensure_release(root: Path, state: dict) -> bool:
    """Run ``generate_assignment`` unless the release was generated from the current source."""
    source, release = root / "source" / ASSIGNMENT, root / "release" / ASSIGNMENT
    digest = hashlib.sha256()
    for nb in sorted(source.glob("*.ipynb")):
        digest.update(nb.name.encode() + hashlib.sha256(nb.read_bytes()).digest())
    stale = (not (root / "gradebook.db").is_file() or state.get("source") != digest.hexdigest()
             or any(not (release / nb.name).is_file() for nb in source.glob("*.ipynb")))
    if stale:
        if (root / "gradebook.db").is_file():
            checks.gradebook_cells(root)  # nbgrader would refuse after minutes, without a remedy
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
    from ..variants import student_id

    for student in found:   # the id rule's refusals before any sandbox runs
        student_id(student, str(folder / student), error=InstructorError,
                   advice="rename the folder to the student's id")
    for student in found:
        (folder / student / ASSIGNMENT).mkdir(exist_ok=True)  # nbgrader's layout; empty is graded 0
    return found


def submission_hash(folder: Path, fingerprint: str) -> str:
    """SHA-256 of the submitted files (names and contents) and the course fingerprint."""
    digest = hashlib.sha256(fingerprint.encode())
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode() + b"\0")
        with open(path, "rb") as fh:   # read in blocks: a notebook may be large
            digest.update(hashlib.file_digest(fh, "sha256").digest())
    return digest.hexdigest()


def _course_fingerprint(root: Path, sandbox: bool, limits: Limits,
                        max_bytes: int = MAX_NOTEBOOK_BYTES) -> str:
    """A hash of what grading depends on besides the submission: a change regrades everyone."""
    settings = [sandbox, dataclasses.asdict(limits)]
    if max_bytes != MAX_NOTEBOOK_BYTES:
        settings.append(max_bytes)   # (the default leaves the fingerprints of earlier runs as they were)
    digest = hashlib.sha256(json.dumps(settings).encode())
    package = Path(__file__).resolve().parent.parent
    from .course_variants import COURSE_VARIANTS

    variants = [root / COURSE_VARIANTS] if (root / COURSE_VARIANTS).is_file() else []
    files = [root / "nbgrader_config.py", *variants, *sorted((root / "release" / ASSIGNMENT).glob("*.ipynb")),
             *sorted(p for p in package.rglob("*") if p.is_file() and p.suffix in {".py", ".json"}
                     and p.name != "__main__.py")]
    for path in files:
        digest.update(path.name.encode() + hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def _read_state(root: Path) -> dict:
    path = root / STATE_FILE
    if not path.is_file():
        if path.exists() or path.is_symlink():
            raise InstructorError(f"the grading state {path} is not a file (a folder, a link to "
                                  "nothing or a special file); move it away to grade everyone again")
        return {"graded": {}, "imported": {}, "folders": {}}
    state = read_json_file(path, what="the grading state", error=InstructorError,
                           advice="delete it to grade everyone again")
    return checks.grading_state(path, state)


def _write_state(root: Path, state: dict) -> None:
    _write_atomic(root / STATE_FILE, json.dumps(state, indent=1, sort_keys=True))


def _write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` by ``text`` whole or not at all: a temporary file in the same folder,
    flushed to the disk, renamed over ``path``; on any failure (a full disk) ``path`` keeps its
    old content and the temporary file is removed."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        try:
            os.fchmod(fd, stat.S_IMODE(os.stat(path).st_mode))   # the mode the file had
        except OSError:
            os.fchmod(fd, 0o644)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(dfd)   # the rename itself on the disk
    except OSError:
        pass
    finally:
        os.close(dfd)
