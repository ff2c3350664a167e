"""What ``python -m labkit grade`` checks of a course folder before it runs anything.

Each check raises :class:`~labkit.instructor.InstructorError` naming the file or folder, what is
wrong with it and what to do, before nbgrader or a sandbox has spent any time on the class:

* :func:`course_folder` — the argument is an existing course folder made by ``labkit course``;
* :func:`writable` — every folder and file that grading writes can be written;
* :func:`gradebook` — ``gradebook.db`` is an SQLite file with nbgrader's tables that reads whole;
* :func:`same_notebooks` — the course's source notebooks are the ones this labkit judges;
* :func:`gradebook_cells` — nbgrader can regenerate the release into the existing gradebook
  (it refuses to add or remove cells of a notebook that already has submissions);
* :func:`grading_state` — every entry of ``labkit_grading.json`` has the shape labkit writes;
* :func:`roster` — the ``--roster`` file (or the course's kept copy) is a class list labkit reads
  (:mod:`~labkit.instructor.roster`: the file, line and column of anything wrong);
* :func:`timestamps` — every submission's ``timestamp.txt`` holds a time nbgrader can read.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sqlite3
import stat
import tempfile
from pathlib import Path

from . import InstructorError, source_notebooks
from .nbgrader_course import ASSIGNMENT

__all__ = ["course_folder", "writable", "gradebook", "same_notebooks", "gradebook_cells",
           "grading_state", "roster", "timestamps", "GRADEBOOK"]

GRADEBOOK = "gradebook.db"

#: the folders grading writes into (created when missing); their sub-folders per student too
_WRITTEN = ("release", "submitted", "autograded", "feedback", "labkit_grading")
#: files in the course folder that grading replaces or updates
_FILES = (GRADEBOOK, "labkit_grading.json", "grades.csv", "grading_report.html", "grading_report.md",
          "grading_scores.png", "grading_variants.csv", "grades_canvas.csv", "grades_moodle.csv",
          "grading_roster.csv", "labkit_roster.csv", "grading_totals.png", "grading_totals.csv",
          "labkit_grading.log")
#: tables of nbgrader's gradebook that grading reads and writes
_TABLES = ("assignment", "notebook", "student", "submitted_assignment", "submitted_notebook",
           "base_cell", "grade_cells", "solution_cells", "source_cell", "grade")
_MARKER = ".labkit-course"   # nbgrader_course._MARKER: the notebooks labkit copied, with checksums


def course_folder(course: str | Path) -> Path:
    """The resolved course folder; refused when missing, not a folder or not made by labkit."""
    root = Path(course).expanduser().resolve()
    make = "`python -m labkit course DIR` (DIR a new folder), then `python -m labkit grade DIR`"
    if not root.exists():
        raise InstructorError(f"course folder {root} does not exist; make it with "
                              f"`python -m labkit course {course}`")
    if not root.is_dir():
        what = "a file" if root.is_file() else "not a folder"
        raise InstructorError(f"{course} is {what}, not a course folder ({root}); a course folder is "
                              f"made by {make}")
    missing = [n for n in ("nbgrader_config.py", f"source/{ASSIGNMENT}") if not (root / n).exists()]
    if missing:
        raise InstructorError(f"{root} is not a course folder made by `python -m labkit course` "
                              f"(missing {', '.join(missing)}); make one with {make}")
    if not list((root / "source" / ASSIGNMENT).glob("*.ipynb")):
        raise InstructorError(f"{root / 'source' / ASSIGNMENT} holds no notebooks; put them back "
                              f"with `python -m labkit course {root} --force`")
    return root


def writable(root: Path) -> None:
    """Every folder grading writes into accepts a new file, and every file it replaces is writable.

    Folders are tried by making and removing an empty file (this sees read-only mounts, ACLs
    and immutable flags alike); files by ``os.access``.
    """
    folders = [root]
    for name in _WRITTEN:
        top = root / name
        if not top.is_dir():
            continue
        folders.append(top)
        for student in _subfolders(top):
            folders.append(student)
            folders += _subfolders(student)
    for folder in folders:
        problem = _cannot_create_in(folder)
        if problem:
            raise InstructorError(_unwritable(root, folder, problem))
    for name in _FILES:
        path = root / name
        if path.is_file() and not os.access(path, os.W_OK):
            raise InstructorError(_unwritable(root, path, "no permission to write it"))


def _subfolders(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.iterdir() if p.is_dir() and not p.is_symlink())
    except OSError:
        return []   # _cannot_create_in names it


def _cannot_create_in(folder: Path) -> str:
    try:
        fd, name = tempfile.mkstemp(prefix=".labkit-write-test-", dir=folder)
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(name)
    return ""


def _unwritable(root: Path, where: Path, problem: str) -> str:
    return (f"cannot write {'into ' if where.is_dir() else ''}{where} ({problem}): `grade` writes the "
            f"gradebook, the feedback, the grading state and the report into the course folder "
            f"{root}. Make it writable (for example `chmod -R u+w {root}`, or remove an immutable "
            "flag with `chattr -R -i`), or copy the course folder to a place you can write and grade "
            "that copy. Nothing was run.")


def gradebook(root: Path) -> bool:
    """True when ``gradebook.db`` exists and reads as nbgrader's gradebook; False when missing.

    A damaged file, a folder, or an SQLite file without nbgrader's tables is refused.
    """
    path = root / GRADEBOOK
    try:
        mode = path.lstat().st_mode
    except FileNotFoundError:
        return False
    except OSError as exc:
        _damaged(root, path, exc.strerror or str(exc))
    if stat.S_ISDIR(mode):
        _damaged(root, path, "it is a folder, not a file")
    if stat.S_ISLNK(mode) and not path.exists():
        _damaged(root, path, "it is a symbolic link to nothing")
    if not path.is_file():
        _damaged(root, path, "it is not a regular file")
    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=rw", uri=True, timeout=30)) as db:
            check = db.execute("PRAGMA quick_check").fetchall()
            if check != [("ok",)]:
                _damaged(root, path, "SQLite finds it damaged: "
                         + "; ".join(str(r[0]) for r in check[:3]))
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    except sqlite3.Error as exc:
        _damaged(root, path, f"SQLite cannot read it: {exc}")
    missing = [t for t in _TABLES if t not in tables]
    if missing:
        _damaged(root, path, f"it is not nbgrader's gradebook (no table {', '.join(missing)})")
    return True


def _damaged(root: Path, path: Path, problem: str):
    raise InstructorError(
        f"{path} cannot be read as nbgrader's gradebook: {problem}. Restore it from a backup; or, "
        "if no score in it must be kept (manual grades included), move it away (for example "
        f"`mv {path} {path}.damaged`) and run `python -m labkit grade {root}` again: a new gradebook "
        "is made and every submission is graded again. Nothing was run.")


# ---------------------------------------------------------------------------------------------
# the notebooks: the course's, this labkit's and the gradebook's


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _nbgrader_cells(path: Path) -> dict[str, tuple]:
    """grade id -> (cell type, grade, solution, locked, task, the code of a check cell)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        cells = doc["cells"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InstructorError(f"{path} is not a readable notebook ({type(exc).__name__}: {exc}); "
                              f"put labkit's back with `python -m labkit course {path.parents[2]} "
                              "--force`") from None
    out = {}
    for cell in cells if isinstance(cells, list) else []:
        meta = cell.get("metadata", {}).get("nbgrader") if isinstance(cell, dict) else None
        if not isinstance(meta, dict) or "grade_id" not in meta:
            continue
        flags = tuple(bool(meta.get(k)) for k in ("grade", "solution", "locked", "task"))
        source = cell.get("source", "")
        source = "".join(source) if isinstance(source, list) else str(source)
        check = cell.get("cell_type") == "code" and flags[0] and not flags[1]
        out[str(meta["grade_id"])] = (cell.get("cell_type"), *flags, source if check else None)
    return out


def same_notebooks(root: Path) -> None:
    """The course's source notebooks have this labkit's graded cells (names, kinds, check code).

    Text, solutions and points may differ (an instructor's edits); a notebook or a graded cell
    that only one side has, or a check cell whose code differs, means the course was made from
    other notebooks — an older labkit — and this labkit's verdicts do not fit it.
    """
    source = root / "source" / ASSIGNMENT
    theirs = {p.name: p for p in sorted(source.glob("*.ipynb"))}
    try:
        ours = {p.name: p for p in source_notebooks()}
    except InstructorError:   # labkit installed from a wheel: no notebooks, only its judges
        _judged_cells(root, theirs)
        return
    copied = _copied(source)
    problems = []
    for name in sorted(set(ours) | set(theirs)):
        if name not in theirs:
            problems.append(f"{name} is missing from the course")
            continue
        if name not in ours:
            problems.append(f"{name} is not one of this labkit's notebooks")
            continue
        if _sha(ours[name]) == _sha(theirs[name]):
            continue
        mine, course = _nbgrader_cells(ours[name]), _nbgrader_cells(theirs[name])
        only_course = sorted(set(course) - set(mine))
        only_ours = sorted(set(mine) - set(course))
        changed = sorted(g for g in set(mine) & set(course) if mine[g] != course[g])
        if not (only_course or only_ours or changed):
            continue   # text, solutions or points edited: graded the same way
        parts = []
        if only_course:
            parts.append("cells only in the course: " + ", ".join(only_course))
        if only_ours:
            parts.append("cells only in this labkit's: " + ", ".join(only_ours))
        if changed:
            parts.append("cells that differ: " + ", ".join(changed))
        how = ("as an earlier labkit copied it" if copied.get(name) == _sha(theirs[name])
               else "edited since `labkit course` copied it, so --force will list it and not "
                    "replace it: move it away first")
        problems.append(f"{name} ({how}) has {'; '.join(parts)}")
    if problems:
        _other_notebooks(root, problems)


def _other_notebooks(root: Path, problems: list[str]):
    raise InstructorError(
        f"the course {root} was made from other notebooks than this labkit's "
        f"(in {root / 'source' / ASSIGNMENT}):\n  " + "\n  ".join(problems) + "\nlabkit judges "
        "every check cell with its own checks, so these submissions would be scored against the "
        f"wrong cells. Put this labkit's notebooks into the course with `python -m labkit course "
        f"{root} --force` (it replaces only the notebooks labkit copied there, and keeps the "
        "gradebook, the submissions and the feedback), or grade with the labkit version that made "
        "the course. Nothing was run.")


def _judged_cells(root: Path, theirs: dict[str, Path]) -> None:
    """Without the notebooks (an installed labkit): the course's check cells are the ones this
    labkit has a verdict for (:data:`labkit.instructor.verdicts.JUDGES`), all of them."""
    from .verdicts import JUDGES

    found: dict[str, str] = {}
    for name, path in theirs.items():
        for gid, info in _nbgrader_cells(path).items():
            if info[0] == "code" and info[1] and not info[2]:
                found[gid] = name
    unknown = sorted(f"{gid} ({name})" for gid, name in found.items() if gid not in JUDGES)
    missing = sorted(set(JUDGES) - set(found))
    problems = []
    if unknown:
        problems.append("check cells this labkit has no verdict for: " + ", ".join(unknown))
    if missing:
        problems.append("check cells of this labkit missing from the course: " + ", ".join(missing))
    if problems:
        _other_notebooks(root, problems)


def _copied(source: Path) -> dict[str, str]:
    try:
        doc = json.loads((source / _MARKER).read_text(encoding="utf-8"))
        files = doc.get("files") if isinstance(doc, dict) else None
    except (OSError, ValueError):
        return {}
    return files if isinstance(files, dict) else {}


def gradebook_cells(root: Path) -> None:
    """nbgrader can put the current source into the gradebook: a notebook that already has
    submissions keeps its graded cells (nbgrader refuses "to add or remove cells" otherwise)."""
    source = root / "source" / ASSIGNMENT
    try:
        with contextlib.closing(sqlite3.connect(f"file:{root / GRADEBOOK}?mode=ro", uri=True,
                                                timeout=30)) as db:
            rows = db.execute(
                "SELECT n.name, c.type, c.name FROM base_cell c JOIN notebook n ON c.notebook_id = n.id "
                "JOIN assignment a ON n.assignment_id = a.id WHERE a.name = ?", (ASSIGNMENT,)).fetchall()
            rows += db.execute(
                "SELECT n.name, 'SourceCell', c.name FROM source_cell c JOIN notebook n ON "
                "c.notebook_id = n.id JOIN assignment a ON n.assignment_id = a.id WHERE a.name = ?",
                (ASSIGNMENT,)).fetchall()
            submitted = dict(db.execute(
                "SELECT n.name, count(s.id) FROM notebook n JOIN assignment a ON n.assignment_id = a.id "
                "JOIN submitted_notebook s ON s.notebook_id = n.id WHERE a.name = ? GROUP BY n.name",
                (ASSIGNMENT,)).fetchall())
    except sqlite3.Error as exc:
        _damaged(root, root / GRADEBOOK, f"SQLite cannot read it: {exc}")
    stored: dict[str, dict[str, set]] = {}
    for notebook, kind, name in rows:
        stored.setdefault(notebook, {}).setdefault(kind, set()).add(name)
    problems = []
    for notebook, kinds in sorted(stored.items()):
        if not submitted.get(notebook) or not (source / f"{notebook}.ipynb").is_file():
            continue
        cells = _nbgrader_cells(source / f"{notebook}.ipynb")
        now = {"GradeCell": {g for g, c in cells.items() if c[1]},
               "SolutionCell": {g for g, c in cells.items() if c[2]},
               "TaskCell": {g for g, c in cells.items() if c[4]},
               "SourceCell": set(cells)}
        differ = sorted(set().union(*(kinds.get(k, set()) ^ now[k] for k in now)))
        if differ:
            problems.append(f"{notebook}.ipynb (submissions of {submitted[notebook]} student(s)): "
                            + ", ".join(differ))
    if problems:
        raise InstructorError(
            f"the gradebook {root / GRADEBOOK} holds submissions graded on other versions of the "
            "course's notebooks; nbgrader cannot add or remove graded cells of a notebook that has "
            "submissions, so the release cannot be made from the current source. Cells that "
            "differ:\n  " + "\n  ".join(problems) + f"\nGrade this class in a new course folder "
            "(`python -m labkit course NEW`, then `python -m labkit grade NEW --submissions ...`); "
            f"or put back the notebooks the gradebook was made from; or, if no score in it must be "
            f"kept, move {GRADEBOOK} away and grade again (every submission is graded again). "
            "Nothing was run.")


# ---------------------------------------------------------------------------------------------
# the grading state


def grading_state(path: Path, state) -> dict:
    """``state`` (as read from ``path``) with the shape labkit writes; refused entry by entry."""
    def bad(where: str, value, want: str, then: str):
        shown = repr(value)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise InstructorError(
            f"the grading state {path}: the entry {where} is {shown}, not {want} (changed by hand or "
            f"damaged). Delete that entry, or the whole file, and grade again: {then}")

    everyone = "without the file every student is graded again"
    if not isinstance(state, dict):
        bad("at the top", state, "an object of graded, imported and folders", everyone)
    for key in ("graded", "imported", "folders"):
        state.setdefault(key, {})
        if not isinstance(state[key], dict):
            bad(f"{key!r}", state[key], "an object with one entry per student", everyone)
    if "duedate" in state:
        from .roster import parse_duedate

        if not isinstance(state["duedate"], str):
            bad("'duedate'", state["duedate"], "an ISO date and time", "give --duedate again")
        parse_duedate(state["duedate"], f"the grading state {path}, entry 'duedate' (give --duedate "
                                        "again, or delete the entry)")
    if "source" in state and not isinstance(state["source"], str):
        bad("'source'", state["source"], "a checksum text", "the release is then generated again")
    for sid, entry in state["graded"].items():
        again = f"student {sid!r} is then graded again"
        if not isinstance(entry, dict):
            bad(f"graded[{sid!r}]", entry, "an object with 'hash' and 'failed'", again)
        if not isinstance(entry.get("hash"), str):
            bad(f"graded[{sid!r}]['hash']", entry.get("hash"), "a checksum text", again)
        failed = entry.get("failed", [])
        if not isinstance(failed, list) or not all(isinstance(f, str) for f in failed):
            bad(f"graded[{sid!r}]['failed']", failed, "a list of texts", again)
    for sid, entry in state["imported"].items():
        then = (f"labkit then no longer knows which files of submitted/{sid}/ it copied, and a later "
                f"--submissions import refuses to replace them: remove that folder too, and the "
                "next import copies the student's notebooks again")
        if not isinstance(entry, dict):
            bad(f"imported[{sid!r}]", entry, "an object of notebook name -> checksum", then)
        for name, digest in entry.items():
            if not isinstance(digest, str):
                bad(f"imported[{sid!r}][{name!r}]", digest, "a checksum text", then)
    for sid, entry in state["folders"].items():
        then = f"the report shows the id {sid!r} instead of the folder's name until the next import"
        if not isinstance(entry, dict) or not isinstance(entry.get("folder"), str):
            bad(f"folders[{sid!r}]", entry, "an object {'folder': the submission folder's name}", then)
    return state


# ---------------------------------------------------------------------------------------------
# the roster and the submission times


def roster(root: Path, given: str | Path | None):
    """The roster to use: ``given`` (``--roster FILE``), else the course's kept copy, else None.

    Refused before anything runs, naming the file, line and column (see
    :func:`labkit.instructor.roster.read_roster`)."""
    from .._validate import absent
    from .roster import ROSTER_FILE, read_roster

    if given is not None:
        return read_roster(Path(given).expanduser(), "--roster")
    kept = root / ROSTER_FILE
    if absent(kept):
        return None
    return read_roster(kept, f"the course's roster (from an earlier --roster; give --roster FILE "
                             f"to replace it, or delete {kept.name})")


def timestamps(root: Path, students: list[str]) -> None:
    """Every ``submitted/<student>/<assignment>/timestamp.txt`` is a time nbgrader can read (it
    would stop that student's autograde with "Invalid timestamp string" otherwise)."""
    from .._validate import absent, read_text_file
    from .roster import MAX_TIMESTAMP_BYTES, TIMESTAMP, submission_time

    for student in students:
        path = root / "submitted" / student / ASSIGNMENT / TIMESTAMP
        if absent(path):
            continue
        text = read_text_file(path, what="submission time (timestamp.txt)",
                              max_bytes=MAX_TIMESTAMP_BYTES, error=InstructorError)
        submission_time(text, f"{path} (correct the time, or delete the file: the submission then "
                              "has no time)")
