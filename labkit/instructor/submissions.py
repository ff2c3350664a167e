"""A class's submissions into the course folder: LMS downloads, zip files, student ids.

Accepted with ``--submissions DIR``: one folder per student, directly in ``DIR``, holding the
notebooks in one folder at any depth (``DIR/<student>/*.ipynb``, an LMS download,
``DIR/<student>/car_trailer/*.ipynb`` or ``DIR/<student>/attempt1/*.ipynb``): the student is
always the folder directly in ``DIR``.  A zip file of such a folder is unpacked into a
temporary folder first, refusing members that would land outside it, links, and more than
:data:`MAX_ZIP_BYTES` or :data:`MAX_ZIP_FILES`.  When ``DIR`` (or the zip) holds exactly one
folder, with no notebook of its own and two or more folders in it, that folder is read as the
download's own top folder and its folders are the students'.

A notebook larger than :data:`MAX_NOTEBOOK_BYTES` (or the course's own limit, ``grade
--max-notebook-mb MB``) is not imported, and its content is never read: in a folder its size is
taken from the open descriptor (``fstat``) before a byte is read; in a zip from the member's
stated size, and the member is not unpacked (a sparse file of that stated size stands in for
it, so the folder route refuses it by the same rule).  Such a notebook is the student's own
doing: the report lists it as "notebook too large" with a valid score (the notebook earns 0),
like nbgrader's ``CourseDirectory.max_file_size``, which leaves larger files out.

The notebooks are copied into ``COURSE/submitted/<id>/car_trailer``; a file in ``submitted/``
that an earlier import did not write is never overwritten.  The students' files are only read,
and never through a link: nothing outside ``DIR`` is opened because of a name inside it.
Every folder and file is looked at without following links (``lstat``, directories opened with
``O_NOFOLLOW`` relative to their parent), and a notebook is read from a descriptor opened with
``O_NOFOLLOW | O_NONBLOCK`` that ``fstat`` must show to be the same regular file, with one name,
that the scan saw.  What is not imported is a :class:`Refused` record (:func:`refused`), which
the class report lists:

* under integrity (the student's own doing; never followed, never read): a student folder or
  any entry in it that is a symbolic link (the report shows the path it holds), a notebook that
  is a hard link (two names for one file: a classmate's or the course's own notebook; the other
  names found in ``DIR`` are shown), a notebook that is not a regular file (a FIFO, a device, a
  socket);
* under "not imported": a hidden folder (``DIR/.jane``), macOS's ``__MACOSX``, a folder holding no
  notebook (it may be no student's: a fake student in the gradebook is worse than a listed
  folder), a notebook directly in ``DIR``, and a student folder whose notebooks sit in two or more
  folders (``jane/attempt1`` and ``jane/attempt2``).  That student is refused rather than graded on
  the newest attempt: file times say when a file was unpacked or copied, not when the student
  wrote it, and a student can set them, so "newest" would silently grade whichever copy the
  download happened to touch last; the report names every folder, and the instructor keeps one.

Student ids: the folder name by the one rule of :func:`labkit.variants.student_id` (Unicode
normalised to NFC, so a folder macOS wrote decomposed gets the id of the name typed; every run
of characters other than letters (any alphabet), digits and ``_.@-`` replaced by ``_``:
``"Zoë Åberg"`` → ``"Zoë_Åberg"``); a folder name the rule refuses (no letter or digit, over
255 characters, a control character) is an error naming the folder, and two folders that are one
student under the rule (which ignores case) are refused.  The folder name is kept next to the id
(:func:`folders`), and every table of the report shows both.
"""

from __future__ import annotations

import dataclasses
import errno
import hashlib
import os
import shutil
import stat
import tempfile
import zipfile
import zlib
from contextlib import contextmanager
from pathlib import Path, PurePosixPath

from ..variants import student_key
from . import ASSIGNMENT, InstructorError

__all__ = ["import_submissions", "student_id", "folders", "refused", "Refused", "MAX_ZIP_BYTES",
           "MAX_ZIP_FILES", "MAX_DEPTH", "MAX_NOTEBOOK_BYTES", "TOO_LARGE", "too_large_reason"]

MAX_ZIP_BYTES = 2 * 2 ** 30    # unpacked size of a class download
MAX_ZIP_FILES = 20_000         # also: entries looked at in one student's folder
MAX_DEPTH = 16                 # folders within a student's folder
#: the largest notebook graded (bytes).  The largest executed notebook of the course,
#: 03-stability.ipynb with its figures, is 2.3 MB; a student who adds plots and runs cells
#: again stays far below 20 MB (about 9 times that), while a notebook of hundreds of MB (a
#: 300 MB output, a 60 MB markdown cell) would take the trusted grading process gigabytes of
#: memory and minutes for that one student.  A course can set its own (``grade
#: --max-notebook-mb MB``).
MAX_NOTEBOOK_BYTES = 20 * 2 ** 20
#: the :class:`Refused` kind (and the report's problem kind) of a notebook over the limit
TOO_LARGE = "notebook too large"

_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | _CLOEXEC
_FILE_FLAGS = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | _CLOEXEC
_NOT_STUDENTS = ("__MACOSX",)
#: nbgrader's submission time, imported next to the notebooks when it is in the student's folder
TIMESTAMP = "timestamp.txt"
#: kinds of :class:`Refused` that the report lists under integrity
INTEGRITY_KINDS = ("symbolic link", "hard link", "not a regular file", "changed while read")


@dataclasses.dataclass(frozen=True)
class Refused:
    """A folder or file under ``--submissions DIR`` that was not imported, and why.

    Attributes
    ----------
    path : str
        Where, relative to ``DIR`` (``".jane"``, ``"bo"``, ``"ann/attempt1/01-a.ipynb"``).
    student : str
        The id of the student folder it is in (``""`` for a folder that is nobody's).
    folder : str
        That student folder's own name (``""`` when none).
    kind : str
        What it is: ``"symbolic link"``, ``"hard link"``, ``"not a regular file"``, ``"hidden
        folder"``, ``"no notebook"``, ``"notebooks in several folders"``, ...
    reason : str
        The sentence the report shows, with the remedy.
    target : str
        For a symbolic link: the path it holds (never followed, never read).
    notebook : str
        For a notebook too large: the released notebook it was handed in as.
    """

    path: str
    student: str
    folder: str
    kind: str
    reason: str
    target: str = ""
    notebook: str = ""

    @property
    def integrity(self) -> bool:
        """True when the report lists it under integrity (a link or a file that is not regular)."""
        return self.kind in INTEGRITY_KINDS


def student_id(folder_name: str) -> str:
    """The nbgrader id made from a submission folder's name (see the module docstring): the one
    rule, :func:`labkit.variants.student_id`, which the student side uses to find a variant.
    An InstructorError naming the folder for a name the rule refuses."""
    from ..variants import student_id as rule

    return rule(folder_name, f"--submissions: the folder {folder_name[:60]!r}",
                advice="rename the folder to the student's id", error=InstructorError)


def folders(state: dict) -> dict[str, str]:
    """Student id -> the submission folder's own name (the id itself when none was imported)."""
    return {sid: info.get("folder", sid) for sid, info in state.get("folders", {}).items()}


def refused(state: dict) -> list[Refused]:
    """What the last import from ``--submissions`` did not import (see :class:`Refused`)."""
    names = {f.name for f in dataclasses.fields(Refused)}
    return [Refused(**{k: str(v) for k, v in entry.items()}) for entry in state.get("refused", [])
            if isinstance(entry, dict) and set(entry) <= names and {"path", "kind", "reason"} <= set(entry)
            and {"student", "folder"} <= set(entry)]


def too_large_reason(shown: str, size: int, limit: int) -> str:
    """The report's sentence for a notebook of ``size`` bytes over ``limit``."""
    return (f"{shown} is {size / 2 ** 20:.1f} MB, more than the {limit / 2 ** 20:g} MB a notebook may "
            "be; it is not read or graded (it earns 0): hand in the notebook without its largest "
            "outputs (Edit > Clear Outputs of All Cells, then run it once), or the instructor raises "
            "the limit with grade --max-notebook-mb")


def import_submissions(source: str | Path, root: Path, names: list[str], state: dict,
                       max_bytes: int = MAX_NOTEBOOK_BYTES) -> dict:
    """Copy a class's notebooks into ``root/submitted/<id>/car_trailer``.

    A notebook larger than ``max_bytes`` is not read or copied (a :class:`Refused` of kind
    :data:`TOO_LARGE`).

    Returns student id -> list of notes (a file taken under another name, a notebook not
    found).  What was not imported, and why, is kept in ``state["refused"]`` (read it with
    :func:`refused`; the class report lists it).

    Raises
    ------
    InstructorError
        For a missing source, a zip that cannot be unpacked safely, two folders that become the
        same id, or a file in ``submitted/`` that labkit did not write and would overwrite.
    """
    src = Path(source).expanduser().resolve()
    if src.is_file():
        if not _zip_like(src):
            raise InstructorError(f"--submissions {source}: {src} is a file but not a zip file; give "
                                  "the folder that holds one sub-folder per student, or a zip file of it")
        with _unpacked(src, max_bytes) as folder:
            return _import_folder(folder, root, names, state, shown=str(src), max_bytes=max_bytes)
    if not src.is_dir():
        there = "is neither a folder nor a file" if src.exists() else "no such folder (or zip file)"
        raise InstructorError(f"--submissions {source}: {there}")
    if src == (root / "submitted").resolve():
        state["refused"] = []
        return {}
    return _import_folder(src, root, names, state, shown=str(src), max_bytes=max_bytes)


@dataclasses.dataclass
class _File:
    parts: tuple[str, ...]      # relative to DIR
    dev: int
    ino: int
    nlink: int

    @property
    def path(self) -> PurePosixPath:
        return PurePosixPath(*self.parts)


@dataclasses.dataclass
class _Student:
    name: str                   # the folder's own name
    sid: str
    parts: tuple[str, ...]      # the folder, relative to DIR
    files: list = dataclasses.field(default_factory=list)       # _File of every regular *.ipynb
    refused: list = dataclasses.field(default_factory=list)     # Refused: links, odd files
    others: list = dataclasses.field(default_factory=list)      # a few other file names (for a note)
    stamps: list = dataclasses.field(default_factory=list)      # _File of every timestamp.txt
    seen: int = 0
    stop: str = ""              # why the folder was not read to the end


def _rel(parts) -> str:
    return "/".join(parts)


def _shown_target(target: str) -> str:
    return repr(target if len(target) <= 300 else target[:299] + "\N{HORIZONTAL ELLIPSIS}")


def _link(parts, target: str, student: str, folder: str, what: str) -> Refused:
    return Refused(_rel(parts), student, folder, "symbolic link",
                   f"{what} {_rel(parts)} is a symbolic link to {_shown_target(target)}; links in "
                   "a submission are never followed (one may point to a classmate's folder or to "
                   "the course's own files), so it is not imported: replace the link by the file "
                   "or folder itself", target)


def _odd(parts, mode: int, student: str, folder: str) -> Refused:
    what = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a file")
    return Refused(_rel(parts), student, folder, "not a regular file",
                   f"{_rel(parts)} is {what}, not a regular file; it is not read: hand in the "
                   "notebook file itself")


def _listing(fd: int) -> list[tuple[str, os.stat_result]]:
    """Names and ``lstat`` of a folder open as ``fd`` (no link followed), in name order."""
    with os.scandir(fd) as it:
        return sorted(((e.name, e.stat(follow_symlinks=False)) for e in it), key=lambda x: x[0])


def _notebook_name(name: str) -> bool:
    return name.endswith(".ipynb") and not name.startswith(".")


def _skipped(name: str) -> bool:
    return name.startswith(".") or name in _NOT_STUDENTS


def _walk(fd: int, parts: tuple[str, ...], student: _Student, depth: int = 0) -> None:
    """Every entry under the folder open as ``fd``; links are listed, never followed."""
    for name, st in _listing(fd):
        here = parts + (name,)
        student.seen += 1
        if student.seen > MAX_ZIP_FILES:
            student.stop = f"holds more than {MAX_ZIP_FILES} files and folders"
            return
        if stat.S_ISLNK(st.st_mode):
            try:
                target = os.readlink(name, dir_fd=fd)
            except OSError as exc:
                target = f"(unreadable: {exc.strerror})"
            student.refused.append(_link(here, target, student.sid, student.name, "the entry"))
        elif stat.S_ISDIR(st.st_mode):
            if _skipped(name):
                continue  # .ipynb_checkpoints, .git, macOS's metadata
            if depth + 1 > MAX_DEPTH:
                student.stop = f"has folders more than {MAX_DEPTH} levels deep"
                return
            try:
                sub = os.open(name, _DIR_FLAGS, dir_fd=fd)
            except OSError as exc:
                student.refused.append(_changed(here, student, exc))
                continue
            try:
                _walk(sub, here, student, depth + 1)
            finally:
                os.close(sub)
            if student.stop:
                return
        elif _notebook_name(name):
            if stat.S_ISREG(st.st_mode):
                student.files.append(_File(here, st.st_dev, st.st_ino, st.st_nlink))
            else:
                student.refused.append(_odd(here, st.st_mode, student.sid, student.name))
        elif name == TIMESTAMP and stat.S_ISREG(st.st_mode):
            student.stamps.append(_File(here, st.st_dev, st.st_ino, st.st_nlink))
        elif len(student.others) < 5 and not name.startswith("."):
            student.others.append(_rel(here[len(student.parts):]))


def _changed(parts, student: _Student, exc: OSError | str) -> Refused:
    why = exc if isinstance(exc, str) else (exc.strerror or str(exc))
    if isinstance(exc, OSError) and exc.errno not in (errno.ELOOP, errno.ENOTDIR, errno.ENOENT):
        return Refused(_rel(parts), student.sid, student.name, "unreadable",
                       f"{_rel(parts)} cannot be read ({why}); not imported: check its permissions")
    return Refused(_rel(parts), student.sid, student.name, "changed while read",
                   f"{_rel(parts)} changed while the submissions were read ({why}); it is not "
                   "imported: grade again once the folder no longer changes")


def _scan(base: int, refusals: list[Refused]) -> list[_Student]:
    """The student folders in the class folder open as ``base`` (see the module docstring)."""
    prefix: tuple[str, ...] = ()
    fd = base
    opened = []
    try:
        while True:
            dirs, notebooks_here = [], False
            for name, st in _listing(fd):
                here = prefix + (name,)
                if stat.S_ISLNK(st.st_mode):
                    try:
                        target = os.readlink(name, dir_fd=fd)
                    except OSError as exc:
                        target = f"(unreadable: {exc.strerror})"
                    refusals.append(_link(here, target, _id_or_blank(name), name, "the student folder"
                                          if not _notebook_name(name) else "the notebook"))
                elif stat.S_ISDIR(st.st_mode):
                    if name in _NOT_STUDENTS:
                        refusals.append(Refused(_rel(here), "", name, "macOS metadata",
                                                f"{_rel(here)} holds macOS's archive metadata, no "
                                                "student's work; not read"))
                    elif name.startswith("."):
                        refusals.append(Refused(_rel(here), "", name, "hidden folder",
                                                f"{_rel(here)} is a hidden folder (its name starts with "
                                                "'.'); not read: rename it if it is a student's"))
                    else:
                        dirs.append(name)
                elif not stat.S_ISREG(st.st_mode):
                    refusals.append(_odd(here, st.st_mode, _id_or_blank(name), name))
                elif _notebook_name(name):
                    notebooks_here = True
                    refusals.append(Refused(_rel(here), "", "", "notebook outside a student folder",
                                            f"{_rel(here)} is in no student's folder; not imported: "
                                            "put each student's notebooks in a folder of their own"))
            if prefix or len(dirs) != 1 or notebooks_here:
                break
            try:
                inner = os.open(dirs[0], _DIR_FLAGS, dir_fd=fd)
            except OSError:
                break  # read as a student's folder, which reports why it cannot be read
            opened.append(inner)
            inside = _listing(inner)
            subdirs = [n for n, st in inside if stat.S_ISDIR(st.st_mode) and not _skipped(n)]
            if len(subdirs) < 2 or any(_notebook_name(n) for n, _ in inside):
                break
            refusals.append(Refused(dirs[0], "", dirs[0], "top folder of the download",
                                    f"{dirs[0]} was read as the download's own top folder: its "
                                    f"{len(subdirs)} folders are the students' (one student's folder "
                                    "with several attempts in it would look the same: then it is the "
                                    "only student and its attempts are not students)"))
            prefix, fd = (dirs[0],), inner
        students = []
        for name in dirs:
            sid = _id_or_blank(name)
            student = _Student(name, sid, prefix + (name,))
            try:
                sub = os.open(name, _DIR_FLAGS, dir_fd=fd)
            except OSError as exc:
                refusals.append(_changed(student.parts, student, exc))
                continue
            try:
                _walk(sub, student.parts, student)
            finally:
                os.close(sub)
            students.append(student)
        return students
    finally:
        for inner in opened:
            os.close(inner)


def _id_or_blank(name: str) -> str:
    try:
        return student_id(name)
    except Exception:  # noqa: BLE001 - an id rule that refuses the name: no student's
        return ""


def _decide(student: _Student, inodes: dict) -> tuple[list[_File] | None, list[Refused]]:
    """The notebooks to import from ``student`` (None: none), and what is refused in it."""
    out = list(student.refused)
    folder = _rel(student.parts)
    if student.stop:
        out.append(Refused(folder, student.sid, student.name, "too large to read",
                           f"{folder} {student.stop}; not imported: hand in the notebooks only"))
        return None, out
    if not student.sid:
        out.append(Refused(folder, "", student.name, "unusable name",
                           f"{folder}: no student id can be made from this folder name; not "
                           "imported: rename the folder"))
        return None, out
    files = []
    for f in student.files:
        if f.nlink > 1:
            others = [p for p in inodes[(f.dev, f.ino)] if p != _rel(f.parts)]
            seen = (f"the same file as {', '.join(others)}" if others
                    else "its other names are outside the folder")
            out.append(Refused(_rel(f.parts), student.sid, student.name, "hard link",
                               f"{_rel(f.parts)} is a hard link ({f.nlink} names for one file; "
                               f"{seen}); one file under several names may be a classmate's or the "
                               "course's own notebook, so it is not imported: hand in a copy of "
                               "one's own"))
        else:
            files.append(f)
    places = sorted({f.parts[:-1] for f in files})
    if not places:
        found = f" (it holds {', '.join(student.others)})" if student.others else ""
        also = " that could be imported" if student.files or student.refused else ""
        out.append(Refused(folder, student.sid, student.name, "no notebook",
                           f"{folder} holds no notebook{also}{found}; not imported, so not graded: "
                           "a student who handed in nothing gets no row in grades.csv"))
        return None, out
    if len(places) > 1:
        where = ", ".join(_rel(p) + "/" for p in places)
        out.append(Refused(folder, student.sid, student.name, "notebooks in several folders",
                           f"{folder} holds notebooks in {len(places)} folders ({where}); which one "
                           "counts is not guessed (file times tell when a file was copied, not when "
                           "it was written): keep one of them and grade again"))
        return None, out
    return files, out


def _import_folder(src: Path, root: Path, names: list[str], state: dict, shown: str,
                   max_bytes: int = MAX_NOTEBOOK_BYTES) -> dict:
    try:
        base = os.open(src, os.O_RDONLY | os.O_DIRECTORY | _CLOEXEC)
    except OSError as exc:
        raise InstructorError(f"--submissions {shown} cannot be read ({exc.strerror}); check its "
                              "permissions") from None
    try:
        return _import_open(base, root, names, state, shown, max_bytes)
    finally:
        os.close(base)


def _import_open(base: int, root: Path, names: list[str], state: dict, shown: str,
                 max_bytes: int = MAX_NOTEBOOK_BYTES) -> dict:
    refusals: list[Refused] = []
    students = _scan(base, refusals)
    if not students and not any(r.student for r in refusals):
        unread = "".join(f"; not read: {r.path} ({r.kind})" for r in refusals[:4])
        raise InstructorError(f"--submissions {shown} holds no student folders (one per student)"
                              f"{unread}")
    inodes: dict[tuple[int, int], list[str]] = {}
    for student in students:
        for f in student.files:
            inodes.setdefault((f.dev, f.ino), []).append(_rel(f.parts))
    chosen: dict[str, tuple[_Student, list[_File]]] = {}
    keys: dict[str, str] = {}
    withdrawn = [r.student for r in refusals if r.student]  # a student folder that is a link, ...
    for student in students:
        files, out = _decide(student, inodes)
        refusals += out
        if files is None:
            if student.sid:
                withdrawn.append(student.sid)
            continue
        key = student_key(student.sid)       # ids are compared without regard to case
        if key in keys:
            raise InstructorError(f"--submissions: {chosen[keys[key]][0].name!r} and {student.name!r} "
                                  f"both become student id {student.sid!r} (ids are compared without "
                                  "regard to case); rename one of the folders")
        keys[key] = student.sid
        chosen[student.sid] = (student, files)
    if not chosen:
        listed = "; ".join(r.reason for r in refusals[:4]) + ("; ..." if len(refusals) > 4 else "")
        raise InstructorError(f"--submissions {shown}: no student folder could be imported ({listed})")
    written = state.setdefault("imported", {})
    known = state.setdefault("folders", {})
    notes: dict[str, list[str]] = {}
    for sid in withdrawn:
        if sid not in chosen and written.get(sid):
            _withdraw(root / "submitted" / sid / ASSIGNMENT, written[sid], [*names, TIMESTAMP])
    for sid, (student, files) in chosen.items():
        known[sid] = {"folder": student.name}
        dest = root / "submitted" / sid / ASSIGNMENT
        dest.mkdir(parents=True, exist_ok=True)
        mine = written.setdefault(sid, {})
        notes[sid] = []
        by_path = {f.path: f for f in files}
        for name in names:
            match, note = _match(name, list(by_path))
            if note:
                notes[sid].append(note)
            data = None
            if match is not None:
                try:
                    data = _read(base, by_path[match], max_bytes)
                except _TooLarge as exc:
                    where = _rel(by_path[match].parts)
                    refusals.append(Refused(where, sid, student.name, TOO_LARGE,
                                            too_large_reason(where, exc.size, max_bytes),
                                            notebook=name))
                except _Unsafe as exc:
                    refusals.append(_changed(by_path[match].parts, student, str(exc)))
            if data is None:
                _withdraw(dest, mine, [name])
                continue
            _place(dest, name, data, mine, f"{shown}/{_rel(by_path[match].parts)}")
        _import_stamp(base, student, files, dest, mine, refusals, shown)
    state["refused"] = [dataclasses.asdict(r) for r in refusals]
    return notes


def _import_stamp(base: int, student: _Student, files: list[_File], dest: Path, mine: dict,
                  refusals: list[Refused], shown: str) -> None:
    """The submission's ``timestamp.txt`` (nbgrader's submission time), from the notebooks' folder
    or else the student's own folder, into ``dest``; without one, an earlier copy is removed.

    A time that cannot be read is refused (listed, not copied), so the submission counts as
    having no time; the file is read like the notebooks (no link followed, at most 1 kB)."""
    from .roster import MAX_TIMESTAMP_BYTES, submission_time

    folder = files[0].parts[:-1]
    stamp = next((f for f in student.stamps if f.parts[:-1] == folder), None) or \
        next((f for f in student.stamps if f.parts[:-1] == student.parts), None)
    data = None
    if stamp is not None:
        where = _rel(stamp.parts)
        try:
            if stamp.nlink > 1:
                raise _Unsafe(f"it is a hard link ({stamp.nlink} names for one file)")
            data = _read(base, stamp, MAX_TIMESTAMP_BYTES)
            submission_time(data.decode("utf-8"), where)
        except _TooLarge as exc:
            refusals.append(Refused(where, student.sid, student.name, "submission time refused",
                                    f"{where} is {exc.size} bytes, more than a submission time "
                                    f"({MAX_TIMESTAMP_BYTES} bytes at most); not used, the submission "
                                    "has no time"))
            data = None
        except (_Unsafe, UnicodeDecodeError, InstructorError) as exc:
            refusals.append(Refused(where, student.sid, student.name, "submission time refused",
                                    f"{where} was not used, the submission has no time: {exc}"))
            data = None
    if data is None:
        _withdraw(dest, mine, [TIMESTAMP])
        return
    _place(dest, TIMESTAMP, data, mine, f"{shown}/{_rel(stamp.parts)}")


def _place(dest: Path, name: str, data: bytes, mine: dict, source: str) -> None:
    """Write ``data`` to ``dest/name`` and record its digest in ``mine`` (the files labkit grade
    copied there).  A file already there with the same bytes is kept; one with other bytes is
    overwritten only when labkit grade wrote it, otherwise it is the instructor's: refused."""
    target = dest / name
    digest = hashlib.sha256(data).hexdigest()
    if target.exists():
        current = _sha(target)
        if current == digest:
            mine.setdefault(name, current)
            return
        if mine.get(name) != current:
            raise InstructorError(f"{target} differs from {source} and was not copied there by "
                                  "labkit grade; it is not overwritten: move one of them away")
    target.write_bytes(data)
    mine[name] = digest


def _withdraw(dest: Path, mine: dict, names: list[str]) -> None:
    """Remove our own unchanged copies of ``names`` (notebooks the student no longer hands in)."""
    for name in names:
        target = dest / name
        if target.is_file() and not target.is_symlink() and mine.get(name) == _sha(target):
            target.unlink()
            mine.pop(name, None)


class _Unsafe(Exception):
    """A notebook that is not, when opened, the regular one-name file the scan saw."""


class _TooLarge(Exception):
    """A notebook over the size limit (``size``: bytes seen, at least the limit + 1)."""

    def __init__(self, size: int):
        super().__init__(size)
        self.size = size


def _read(base: int, f: _File, max_bytes: int = MAX_NOTEBOOK_BYTES) -> bytes:
    """The bytes of ``f``, opened under the class folder ``base`` one name at a time, no link
    followed; the open file must be the regular file with one name that the scan saw.

    :class:`_TooLarge` before anything is read when the file is over ``max_bytes`` (and when it
    grows past it while read)."""
    fds = []
    try:
        cur = base
        for part in f.parts[:-1]:
            cur = os.open(part, _DIR_FLAGS, dir_fd=cur)
            fds.append(cur)
        fd = os.open(f.parts[-1], _FILE_FLAGS, dir_fd=cur)
        fds.append(fd)
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise _Unsafe("it is no longer a regular file")
        if st.st_nlink != 1:
            raise _Unsafe(f"it now has {st.st_nlink} names (a hard link)")
        if (st.st_dev, st.st_ino) != (f.dev, f.ino):
            raise _Unsafe("it was replaced by another file")
        if st.st_size > max_bytes:
            raise _TooLarge(st.st_size)
        chunks, total = [], 0
        while chunk := os.read(fd, min(2 ** 20, max_bytes + 1 - total) or 1):
            chunks.append(chunk)
            total += len(chunk)
            if total > max_bytes:
                raise _TooLarge(max(total, st.st_size))
        return b"".join(chunks)
    except OSError as exc:
        raise _Unsafe(f"it cannot be opened as a regular file: {exc.strerror or exc}") from None
    finally:
        for fd in reversed(fds):
            os.close(fd)


def _match(name: str, files: list[PurePosixPath]) -> tuple[PurePosixPath | None, str]:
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
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


@contextmanager
def _unpacked(archive: Path, max_bytes: int = MAX_NOTEBOOK_BYTES):
    """Unpack ``archive`` into a temporary folder, refusing anything unsafe (see the module).

    A notebook member stated to be over ``max_bytes`` is not unpacked: a sparse file of its
    stated size stands in for it (no byte of it is read), which the import refuses as too large.
    """
    with tempfile.TemporaryDirectory(prefix="labkit-submissions-") as tmp:
        out = Path(tmp)
        try:
            with zipfile.ZipFile(archive) as zf:
                members = zf.infolist()
                if len(members) > MAX_ZIP_FILES:
                    raise InstructorError(f"{archive}: {len(members)} files, more than a class "
                                          f"download holds (at most {MAX_ZIP_FILES})")
                total = sum(m.file_size for m in members)
                if total > MAX_ZIP_BYTES:
                    raise InstructorError(f"{archive} unpacks to {total / 2 ** 20:.0f} MB, more than "
                                          f"{MAX_ZIP_BYTES // 2 ** 20} MB")
                for member in members:
                    target = _safe_target(out, member, archive)
                    if target is None:
                        continue
                    if member.is_dir():
                        target.mkdir(parents=True, exist_ok=True)
                        continue
                    target.parent.mkdir(parents=True, exist_ok=True)
                    if member.file_size > max_bytes and _notebook_name(target.name):
                        with open(target, "wb") as fout:
                            fout.truncate(member.file_size)  # sparse: takes no space, holds nothing
                        continue
                    with zf.open(member) as fin, open(target, "wb") as fout:
                        shutil.copyfileobj(fin, fout, 2 ** 20)
                    if target.stat().st_size > member.file_size:
                        raise InstructorError(f"{archive}: {member.filename} unpacks to more than "
                                              "its stated size")
        except InstructorError:
            raise   # a refusal above, already worded
        except (zipfile.BadZipFile, RuntimeError, NotImplementedError, EOFError, ValueError,
                zlib.error) as exc:  # what a damaged, truncated or encrypted archive raises
            raise InstructorError(_not_readable(archive, exc)) from None
        except OSError as exc:  # reading the archive, or writing the temporary folder (disk full)
            raise InstructorError(f"--submissions {archive} cannot be unpacked into a temporary "
                                  f"folder: {exc.strerror or exc} ({exc.filename or archive})") from None
        yield out


def _zip_like(path: Path) -> bool:
    """A zip file, or a file meant to be one (named .zip or starting as a zip does), maybe damaged."""
    if path.suffix.lower() == ".zip" or zipfile.is_zipfile(path):
        return True
    try:
        with open(path, "rb") as fh:
            return fh.read(2) == b"PK"
    except OSError:
        return False


def _not_readable(archive: Path, exc: Exception) -> str:
    return (f"--submissions {archive}: not a readable zip file ({type(exc).__name__}: {exc}); it may be "
            "damaged or incomplete: download it again, or unpack it yourself and pass the folder")


def _safe_target(out: Path, member: zipfile.ZipInfo, archive: Path) -> Path | None:
    name = member.filename.replace("\\", "/")
    parts = PurePosixPath(name).parts
    if name.startswith("/") or ".." in parts or (parts and ":" in parts[0]):
        raise InstructorError(f"{archive}: the member {member.filename!r} would be written outside "
                              "the folder it is unpacked into; refusing the whole file")
    mode = member.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise InstructorError(f"{archive}: the member {member.filename!r} is a symbolic link; "
                              "refusing the whole file")
    if not parts:
        return None
    return out.joinpath(*parts)
