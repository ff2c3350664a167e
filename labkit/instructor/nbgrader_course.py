"""An nbgrader course folder with the source notebooks as one assignment.

The notebooks in ``notebooks/`` are nbgrader source notebooks as they are (solution markers,
cell metadata), so the course folder only needs a configuration and a copy of them under
``source/<assignment>/``.  Students' work is graded there with ``python -m labkit grade COURSE``
(each submission in a sandbox); nbgrader's own ``nbgrader autograde car_trailer`` runs students'
code with the instructor's rights and is for one's own notebooks only.

The check cells have no hidden part: each is released exactly as it stands in the source, and its
first statement hands the answers to the grader (:func:`labkit.handin.hand_in`), whose verdicts live
outside the notebooks (:mod:`labkit.instructor.verdicts`).  The gradebook therefore restores a
check cell at grading exactly as the student received it, and nothing of the instructor's runs in
the student's kernel, where the student's code could read it and print it into the feedback.
:func:`make_course` refuses source notebooks that hold a hidden-test region
(:func:`hidden_test_cells`).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from ..saved_work import EQUATIONS_FILE, MODEL_FILE
from . import ASSIGNMENT, InstructorError, check_timeout, outside_project, source_notebooks

__all__ = ["ASSIGNMENT", "COURSE_ID", "make_course", "run_nbgrader", "hidden_test_cells",
           "HIDDEN_MARKERS"]

COURSE_ID = "labkit"
#: nbgrader's default delimiters of a hidden-test region (``ClearHiddenTests``)
HIDDEN_MARKERS = ("BEGIN HIDDEN TESTS", "END HIDDEN TESTS")

_CONFIG = '''\
# nbgrader configuration for the labkit car-trailer course (written by python -m labkit course)
c = get_config()  # noqa: F821 - provided by nbgrader
c.CourseDirectory.course_id = {course_id!r}
# autograding: seconds a single cell may run before it is interrupted (an endless loop is then
# graded as a failed cell instead of hanging the grader), and for the kernel to start
c.Execute.timeout = {timeout}
c.Execute.startup_timeout = 120
c.Execute.interrupt_on_timeout = True
# a large output (an animation of a few MB) can take longer than nbclient's default 4 s to
# arrive on a busy machine; waiting for it is not a failure of the student's cell
c.Execute.iopub_timeout = 60
# a cell stopped by the limit may still be sending output when it is interrupted; nbgrader's
# default then gives up on the whole submission (exit 1, nothing graded): grade the rest instead
c.Execute.raise_on_iopub_timeout = False
# the files the notebooks hand on to each other are written by the student's own notebooks while
# autograding; a copy submitted alongside (maybe from someone else) is never used
c.CourseDirectory.ignore = [".ipynb_checkpoints", "*.pyc", "__pycache__", "feedback", ".labkit-course",
                            {handoff}]
'''


def make_course(root: str | Path, *, timeout: int = 60, force: bool = False, log=None,
                variants: str | None = None) -> Path:
    """Write ``nbgrader_config.py`` and ``source/<ASSIGNMENT>/`` (the notebooks) into ``root``.

    Parameters
    ----------
    root : path
        The course folder (created if missing); never the project folder or inside it.
    timeout : int
        Per-cell time limit for autograding [s], positive.
    force : bool
        Replace the notebooks of an earlier ``source/<ASSIGNMENT>`` (only those labkit copied
        there, unchanged: anything else is listed and nothing is touched), and an
        ``nbgrader_config.py`` that differs from the one labkit writes (the old one is kept as
        ``nbgrader_config.py.bak``).
    log : callable, optional
        Called with a sentence for each thing replaced (the command line prints them).
    variants : str, optional
        A seed: the course gives each student their own parameter variant
        (:mod:`labkit.instructor.course_variants`; the release must get the same seed).  None
        leaves the course as it is (with or without variants); a different seed than the one
        stored needs ``force``.

    Returns
    -------
    Path
        The course folder.

    Raises
    ------
    InstructorError
        For a timeout that is not positive, a ``root`` that is a file or lies in the project,
        source notebooks that hold a hidden-test region (:func:`hidden_test_cells`), an
        existing assignment source or a different ``nbgrader_config.py`` without ``force`` (the
        message lists what differs), or a folder that cannot be written.
    """
    timeout = check_timeout(timeout, "the autograding timeout")
    if variants is not None:
        from labkit.variants import check_seed

        try:
            check_seed(variants, "--variants")
        except ValueError as exc:
            raise InstructorError(str(exc)) from None
    root = Path(root).expanduser().resolve()
    outside_project(root, "course")
    notebooks = source_notebooks()  # before anything is written: no half-made course folder
    _refuse_hidden_tests(notebooks)
    if root.exists() and not root.is_dir():
        raise InstructorError(f"{root} exists and is not a folder; give a folder for the course")
    config = root / "nbgrader_config.py"
    text = _CONFIG.format(course_id=COURSE_ID, timeout=timeout,
                          handoff=", ".join(repr(f) for f in (EQUATIONS_FILE, MODEL_FILE)))
    old = _read(config)
    if old is not None and old != text and not force:
        raise InstructorError(
            f"{config} exists and differs from the configuration labkit writes:\n{_diff(old, text)}\n"
            "Move it away, or pass --force to replace it (the old one is kept as "
            "nbgrader_config.py.bak)")
    source = root / "source" / ASSIGNMENT
    if source.exists() and (not source.is_dir() or any(source.iterdir())):
        if not force:
            raise InstructorError(_exists_message(root, source, notebooks))
        _check_replaceable(source)
    if variants is not None and root.is_dir():  # before anything is written
        from .course_variants import course_seed

        stored = course_seed(root)
        if stored is not None and stored != variants.strip() and not force:
            raise InstructorError(f"{root} already gives its students variants of another seed "
                                  f"({stored!r}); a new seed gives every student other parameters: "
                                  "pass --force to change it")
    created = [] if root.exists() else [root]
    try:
        if source.is_dir():
            for path in sorted(source.iterdir()):
                path.unlink()  # only files labkit wrote, unchanged (checked above)
            _say(log, f"replaced the notebooks in {source}")
        source.mkdir(parents=True, exist_ok=True)
        written = {}
        for nb in notebooks:
            shutil.copy2(nb, source / nb.name)
            written[nb.name] = _sha(source / nb.name)
        (source / _MARKER).write_text(json.dumps({"format": "labkit-course", "files": written},
                                                 indent=1) + "\n", encoding="utf-8")
        if old is not None and old != text:
            backup = config.with_name(config.name + ".bak")
            shutil.copy2(config, backup)
            _say(log, f"replaced {config} (the old one is kept as {backup.name}); it changed:\n"
                      f"{_diff(old, text)}")
        if old != text:
            config.write_text(text, encoding="utf-8")
        if variants is not None:
            from .course_variants import write_course_seed

            write_course_seed(root, variants, force=force, log=log)
    except OSError as exc:
        for path in created:  # a folder this call made is removed again: nothing half-made is left
            shutil.rmtree(path, ignore_errors=True)
        raise InstructorError(f"cannot write the course folder {root}: "
                              f"{exc.strerror or exc} ({exc.filename or root})") from None
    return root


def hidden_test_cells(path: Path) -> list[str]:
    """The cells of the notebook ``path`` that hold a hidden-test marker: grade id (or "cell N").

    Any cell counts, not only check cells: nbgrader strips such a region from every cell it
    releases and the gradebook puts it back into the cells it restores, so its text would run in
    the student's kernel at grading.
    """
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        cells = doc["cells"] if isinstance(doc, dict) else []
    except (OSError, ValueError, KeyError) as exc:
        raise InstructorError(f"{path} is not a readable notebook ({type(exc).__name__}: {exc}); "
                              "restore it from the repository (git checkout -- notebooks)") from None
    found = []
    for i, cell in enumerate(cells if isinstance(cells, list) else []):
        if not isinstance(cell, dict):
            continue
        source = cell.get("source", "")
        source = "".join(source) if isinstance(source, list) else str(source)
        if any(marker in source for marker in HIDDEN_MARKERS):
            meta = cell.get("metadata", {}).get("nbgrader", {})
            gid = meta.get("grade_id") if isinstance(meta, dict) else None
            found.append(str(gid) if gid else f"cell {i + 1}")
    return found


def _refuse_hidden_tests(notebooks: list[Path]) -> None:
    problems = [f"{nb.name}: {', '.join(cells)}" for nb in notebooks if (cells := hidden_test_cells(nb))]
    if problems:
        raise InstructorError(
            "these source notebooks hold a hidden-test region (### BEGIN HIDDEN TESTS ... ### END "
            "HIDDEN TESTS):\n  " + "\n  ".join(problems) + "\nlabkit releases every check cell "
            "whole: the cell hands its answers in with labkit.handin.hand_in(...) and the grader "
            "judges them outside the notebook (labkit/instructor/verdicts.py). A hidden part would be "
            "restored into the student's notebook at grading and run in the student's kernel, where "
            "the student's code can read it and print it into the feedback. Remove the two marker "
            "lines (keep the hand_in line between them) and put any extra test into the cell's "
            "verdict instead. Nothing was written.")


#: written into source/<ASSIGNMENT>/ with the name and checksum of each notebook labkit copied
_MARKER = ".labkit-course"


def _exists_message(root: Path, source: Path, notebooks: list[Path]) -> str:
    """Why ``course`` stops on an existing course, and what ``--force`` would replace and keep."""
    try:
        same = sorted(p.name for p in source.glob("*.ipynb")) == [nb.name for nb in notebooks] and \
            all(_sha(source / nb.name) == _sha(nb) for nb in notebooks)
    except OSError:
        same = False
    now = ("they are already this labkit's notebooks, so nothing needs replacing" if same
           else "they differ from this labkit's notebooks")
    return (f"{root} is already a course: {source} holds its notebooks ({now}). To replace them "
            f"with this labkit's, run `python -m labkit course {root} --force` (force=True from "
            "Python): it replaces only the notebooks labkit copied there, unchanged (anything else "
            "is listed and nothing is touched), and an nbgrader_config.py that differs from "
            "labkit's (the old one is kept as nbgrader_config.py.bak); it keeps the gradebook, the "
            "submissions, the feedback and the grading state")


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _check_replaceable(source: Path) -> None:
    """``--force`` replaces only notebooks labkit copied there, unchanged; anything else is listed."""
    try:
        doc = json.loads((source / _MARKER).read_text(encoding="utf-8"))
        written = doc["files"] if doc.get("format") == "labkit-course" else {}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        written = {}
    if not isinstance(written, dict):
        written = {}
    extra, changed = [], []
    for path in sorted(source.iterdir()):
        if path.name == _MARKER:
            continue
        if path.is_dir() or path.name not in written:
            extra.append(path.name + ("/" if path.is_dir() else ""))
        elif _sha(path) != written[path.name]:
            changed.append(path.name)
    if extra or changed:
        parts = []
        if changed:
            parts.append("changed since labkit copied them: " + ", ".join(changed))
        if extra:
            parts.append("not written by labkit: " + ", ".join(extra))
        raise InstructorError(
            f"{source} holds files that --force would destroy; nothing was changed. Files "
            + "; files ".join(parts) + ". Move them out (keep your own notes outside "
            f"source/{ASSIGNMENT}: nbgrader makes every notebook there part of the assignment) "
            "and try again")


def _read(path: Path) -> str | None:
    if not path.exists():
        return None
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InstructorError(f"{path} exists and cannot be read ({exc}); move it away") from None


def _diff(old: str, new: str) -> str:
    lines = difflib.unified_diff(old.splitlines(), new.splitlines(), "existing", "labkit's", n=0,
                                 lineterm="")
    return "\n".join(f"    {line}" for line in list(lines)[2:] if not line.startswith("@@"))


def _say(log, text: str) -> None:
    if log is not None:
        log(text)


def run_nbgrader(root: str | Path, *args: str, timeout: float | None = None) -> subprocess.CompletedProcess:
    """Run ``nbgrader ARGS`` in the course folder with this Python; raise with its log on failure."""
    cmd = [sys.executable, "-m", "nbgrader", *args]
    # nbgrader calls helper programs (alembic) by name: find them next to this Python, as in an
    # activated virtual environment
    env = {**os.environ, "PATH": os.pathsep.join([str(Path(sys.executable).parent),
                                                  os.environ.get("PATH", "")])}
    proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=timeout, env=env)
    if proc.returncode != 0:
        raise InstructorError(f"nbgrader {' '.join(args)} failed (exit {proc.returncode}):\n"
                              f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc
