"""``grade COURSE --roster FILE`` and ``--duedate``: the class list of the LMS and the deadline.

A roster is the CSV an LMS exports as its class list, read in one of two layouts:

* **Canvas** (Grades > Export): the columns ``Student`` (``"Last, First"``), ``ID`` (Canvas's
  user id), ``SIS User ID``, ``SIS Login ID`` and ``Section``, then one column per assignment.
  ``Student`` and ``ID`` are required.  The second header row Canvas may add (``Points Possible``,
  also ``Manual Posting``) and Canvas's own test student (``Student, Test``) are skipped.
* **Moodle** (Grades > Export > Plain text file, or the participants list): ``First name``,
  ``Last name``, ``Email address`` (all three required), and ``ID number`` and ``Username``
  when present.

Either may have two more columns that the instructor adds: ``Folder`` (the name of the student's
submission folder, when it is none of the ids) and ``Extension`` (that student's extension: a
length with its unit, ``2 days``, ``36h``, ``1d 12h``, ``90 min``, or a due date of their own in
ISO form with its zone, ``2026-12-08T23:59+01:00``).  The file is read as UTF-8 (a byte-order
mark is allowed: Excel's "CSV UTF-8" writes one); the separator is the header line's most
frequent of ``,``, ``;`` and tab.

A submission folder belongs to the roster row one of whose ids (``Folder``; Canvas: ``SIS Login
ID``, ``SIS User ID``, ``ID``; Moodle: ``Username``, ``ID number``, ``Email address``) is the
folder's student id under the project's one id rule (:func:`labkit.variants.student_id`, compared
by :func:`labkit.variants.student_key`, so case and Unicode form do not matter).  A roster row
without a submission is entered in nbgrader's gradebook under its first id in that order.

Everything wrong with a roster is refused by :func:`read_roster` before anything is graded, with
the file, the line and the column: a file that cannot be read (not UTF-8, too large, a FIFO), a
layout that is neither, a required column missing, a row without an id, an id the id rule
refuses, one id on two rows, an extension that is not a length or a due date.

The roster given is kept in the course folder as :data:`ROSTER_FILE` (labkit's own copy), so later
runs without ``--roster`` use it too; ``--roster`` again replaces it.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as dt
import io
import re
from pathlib import Path

from .._validate import absent, read_text_file
from ..variants import student_id, student_key
from . import InstructorError

__all__ = ["Member", "Roster", "read_roster", "parse_duedate", "parse_extension", "ROSTER_FILE",
           "submission_time", "keep_copy", "TIMESTAMP",
           "MAX_ROSTER_BYTES", "CANVAS", "MOODLE"]

#: labkit's copy of the roster in the course folder (used by later runs without --roster)
ROSTER_FILE = "labkit_roster.csv"
#: a class list of some thousand students is far below this
MAX_ROSTER_BYTES = 16 * 2 ** 20
MAX_ROWS = 100_000
CANVAS, MOODLE = "Canvas", "Moodle"

#: per layout: the columns required, and the id columns in the order a row's own id is chosen
_REQUIRED = {CANVAS: ("Student", "ID"), MOODLE: ("First name", "Last name", "Email address")}
_IDS = {CANVAS: ("Folder", "SIS Login ID", "SIS User ID", "ID"),
        MOODLE: ("Folder", "Username", "ID number", "Email address")}
_CANVAS_SKIP = ("points possible", "manual posting", "muted")
_CANVAS_TEST_STUDENT = "student, test"
_EXTENSION = "Extension"
_LAYOUTS = ("a Canvas gradebook export (columns Student, ID, SIS User ID, SIS Login ID, Section) "
            "or a Moodle grade export / participants list (columns First name, Last name, Email "
            "address, and ID number or Username)")


@dataclasses.dataclass(frozen=True)
class Member:
    """One student of the roster.

    Attributes
    ----------
    line : int
        The line of the file the row ends on (the header is line 1).
    first, last, email, lms_user_id : str
        For nbgrader's students table (Canvas: ``lms_user_id`` is the ``ID`` column, the name is
        ``Student`` split at its comma; Moodle: no LMS user id).
    ids : dict
        Id column -> the student id made from its value (empty columns left out).
    sid : str
        The row's own id (the first of :data:`_IDS` that is set): a student without a submission
        is entered in the gradebook under it.
    extension : timedelta or datetime or None
        From the ``Extension`` column: a length, or a due date of the student's own (aware).
    cells : dict
        The row as it is in the file (column -> text), for the LMS files.
    """

    line: int
    first: str
    last: str
    email: str
    lms_user_id: str
    ids: dict
    sid: str
    extension: dt.timedelta | dt.datetime | None
    cells: dict

    @property
    def name(self) -> str:
        return " ".join(p for p in (self.first, self.last) if p) or self.sid

    def keys(self) -> set[str]:
        return {student_key(v) for v in self.ids.values()}

    def deadline(self, duedate: dt.datetime | None) -> dt.datetime | None:
        """This student's due date: the course's plus the extension, or the student's own."""
        if isinstance(self.extension, dt.datetime):
            return self.extension
        if duedate is None:
            return None
        return duedate + self.extension if self.extension else duedate


@dataclasses.dataclass(frozen=True)
class Roster:
    """A roster read by :func:`read_roster`: its layout, columns and students (file order)."""

    path: Path
    layout: str            # CANVAS or MOODLE
    columns: tuple[str, ...]
    members: tuple[Member, ...]

    def column(self, name: str) -> str | None:
        """The file's own spelling of the column ``name`` (case and spaces ignored), or None."""
        return _find(self.columns, name)

    def match(self, folders: list[str]) -> tuple[dict[str, Member], list[str], list[Member]]:
        """(submission id -> its member, ids on no row, members without a submission)."""
        by_key = {k: m for m in self.members for k in m.keys()}
        matched, unknown = {}, []
        for sid in folders:
            member = by_key.get(student_key(sid))
            if member is None:
                unknown.append(sid)
            else:
                matched[sid] = member
        taken = {id(m) for m in matched.values()}
        return matched, unknown, [m for m in self.members if id(m) not in taken]


def read_roster(path: str | Path, where: str = "--roster") -> Roster:
    """The roster in ``path`` (see the module docstring); InstructorError naming the file, the
    line and the column for anything wrong with it."""
    shown = f"{where} {path}"
    try:
        text = read_text_file(path, what="roster (a CSV file)", max_bytes=MAX_ROSTER_BYTES,
                              error=InstructorError)
    except InstructorError as exc:
        raise InstructorError(f"{where}: {exc}; export the class list from the LMS as CSV "
                              "(UTF-8) and give that file") from None
    text = text.removeprefix("\ufeff")
    if not text.strip():
        raise InstructorError(f"{shown}: the file is empty; expected {_LAYOUTS}")
    first_line = text.splitlines()[0]
    delimiter = max(",;\t", key=first_line.count)
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter, strict=True)
    try:
        header = [h.strip() for h in next(reader)]
        rows = []
        for row in reader:
            if len(rows) >= MAX_ROWS:
                raise InstructorError(f"{shown}: more than {MAX_ROWS} rows; is it the class list?")
            rows.append((reader.line_num, row))
    except csv.Error as exc:
        raise InstructorError(f"{shown}, line {reader.line_num}: not readable as CSV ({exc}); "
                              "save the class list again as CSV from the LMS or the spreadsheet") from None
    layout = _layout(header, shown)
    for name in _REQUIRED[layout]:
        if _find(header, name) is None:
            raise InstructorError(
                f"{shown}, line 1 (the header): no column {name!r}; a {layout} roster needs "
                f"{', '.join(_REQUIRED[layout])} (the header has: "
                f"{', '.join(h for h in header if h)[:300]}); export the class list again, or "
                "name the column so")
    seen: set[str] = set()
    for name in header:
        if name and " ".join(name.split()).casefold() in seen:
            raise InstructorError(f"{shown}, line 1 (the header): the column {name!r} appears twice; "
                                  "keep one of them")
        seen.add(" ".join(name.split()).casefold())
    members, owners = [], {}
    for line, row in rows:
        if not any(c.strip() for c in row):
            continue   # an empty line
        if len(row) > len(header):
            raise InstructorError(f"{shown}, line {line}: {len(row)} fields, but the header has "
                                  f"{len(header)} columns; a name with the separator "
                                  f"{delimiter!r} in it must be in double quotes")
        cells = {h: (row[i].strip() if i < len(row) else "") for i, h in enumerate(header) if h}
        member = _member(layout, header, cells, line, shown)
        if member is None:
            continue
        for column, sid in member.ids.items():
            key = student_key(sid)
            if key in owners and owners[key][0] is not member:
                other, col = owners[key]
                raise InstructorError(
                    f"{shown}, line {line}, column {column!r}: the id {sid!r} is also line "
                    f"{other.line}'s ({col!r}); every student is on the roster once, under ids of "
                    "their own: remove the duplicate row")
            owners[key] = (member, column)
        members.append(member)
    if not members:
        raise InstructorError(f"{shown}: no student rows below the header; export the class list "
                              "with its students")
    return Roster(Path(path), layout, tuple(h for h in header if h), tuple(members))


def _find(columns, name: str) -> str | None:
    want = " ".join(name.split()).casefold()
    return next((c for c in columns if " ".join(c.split()).casefold() == want), None)


def _layout(header: list[str], shown: str) -> str:
    if _find(header, "Student") is not None and (
            _find(header, "ID") is not None or _find(header, "SIS Login ID") is not None):
        return CANVAS
    if any(_find(header, n) is not None for n in ("First name", "Last name", "Email address")):
        return MOODLE
    got = ", ".join(h for h in header if h)[:300] or "nothing"
    raise InstructorError(f"{shown}, line 1 (the header): not a roster layout labkit knows (the "
                          f"header has: {got}); give {_LAYOUTS}")


def _member(layout: str, header: list[str], cells: dict, line: int, shown: str) -> Member | None:
    def cell(name: str) -> str:
        col = _find(header, name)
        return cells.get(col, "") if col else ""

    if layout == CANVAS:
        student = cell("Student")
        if student.casefold() in _CANVAS_SKIP or student.casefold() == _CANVAS_TEST_STUDENT:
            return None   # Canvas's second header row, its own test student
        last, _, first = (s.strip() for s in student.partition(","))
        email, lms = "", cell("ID")
    else:
        first, last, email, lms = cell("First name"), cell("Last name"), cell("Email address"), ""
    ids = {}
    for name in _IDS[layout]:
        col = _find(header, name)
        if col is None or not cells.get(col):
            continue
        ids[col] = student_id(cells[col], f"{shown}, line {line}, column {col!r}",
                              advice="correct the id in the roster", error=InstructorError)
    if not ids:
        needed = " or ".join(repr(c) for c in _IDS[layout] if _find(header, c))
        shown_row = ", ".join(v for v in cells.values() if v)[:120]
        raise InstructorError(f"{shown}, line {line}: the row ({shown_row}) has no id; fill in {needed}")
    sid = next(iter(ids.values()))
    ext_col = _find(header, _EXTENSION)
    extension = None
    if ext_col and cells.get(ext_col):
        extension = parse_extension(cells[ext_col], f"{shown}, line {line}, column {ext_col!r}")
    return Member(line, first, last, email, lms, ids, sid, extension, cells)


_UNITS = {"d": 86400, "day": 86400, "days": 86400, "h": 3600, "hr": 3600, "hrs": 3600, "hour": 3600,
          "hours": 3600, "m": 60, "min": 60, "mins": 60, "minute": 60, "minutes": 60, "w": 604800,
          "week": 604800, "weeks": 604800}
_PART = re.compile(r"\s*(\d+(?:\.\d+)?)\s*([a-zA-Z]+)\s*,?")


def parse_extension(text: str, where: str) -> dt.timedelta | dt.datetime:
    """An extension: a length (``2 days``, ``36h``, ``1d 12h``, ``90 min``) or an own due date
    (ISO, with its zone); InstructorError naming ``where`` otherwise."""
    value = text.strip()
    if re.match(r"\d{4}-\d\d-\d\d", value):
        return parse_duedate(value, where)
    pos, seconds = 0, 0.0
    while pos < len(value):
        found = _PART.match(value, pos)
        if not found or found.group(2).lower() not in _UNITS:
            raise InstructorError(
                f"{where}: {value[:60]!r} is not an extension; give a length with its unit (2 days, "
                "36h, 1d 12h, 90 min) or the student's own due date with its zone "
                "(2026-12-08T23:59+01:00); a number alone is refused (hours or days?)")
        seconds += float(found.group(1)) * _UNITS[found.group(2).lower()]
        pos = found.end()
    if seconds > 366 * 86400:
        raise InstructorError(f"{where}: an extension of {value!r} is more than a year; is it a "
                              "typing error?")
    return dt.timedelta(seconds=seconds)


def parse_duedate(text: str, where: str = "--duedate") -> dt.datetime:
    """An ISO date and time with its zone (``2026-12-01T23:59:00+01:00``, ``...Z``), aware."""
    value = str(text).strip()
    try:
        when = dt.datetime.fromisoformat(value)
    except ValueError:
        raise InstructorError(f"{where}: {value[:60]!r} is not an ISO date and time; write it as "
                              "2026-12-01T23:59:00+01:00 (or with Z for UTC)") from None
    if when.tzinfo is None or when.utcoffset() is None:
        raise InstructorError(f"{where}: {value!r} has no time zone, so it would mean another "
                              "moment on every machine; add it, as in 2026-12-01T23:59:00+01:00 "
                              "(or Z for UTC)")
    return when


#: nbgrader's file of the submission time, in the submission folder (``nbgrader submit`` and
#: ``collect`` write it; for an LMS download, put it next to the student's notebooks)
TIMESTAMP = "timestamp.txt"
MAX_TIMESTAMP_BYTES = 1024


def submission_time(text: str, where: str) -> dt.datetime | None:
    """The time in a ``timestamp.txt`` as nbgrader reads it (naive UTC; a time without a zone is
    UTC, nbgrader's rule), None for an empty file; InstructorError naming ``where`` otherwise."""
    from nbgrader.utils import parse_utc

    value = text.strip()
    if not value:
        return None
    if len(value.splitlines()) > 1:
        raise InstructorError(f"{where}: a submission time is one line, got {len(value.splitlines())} "
                              "lines; write one time, as nbgrader does: 2026-12-01 23:59:00.000000 UTC")
    try:
        return parse_utc(value)
    except (ValueError, OverflowError, TypeError, LookupError) as exc:
        raise InstructorError(f"{where}: {value[:60]!r} is not a time nbgrader can read ({exc}); "
                              "write it as 2026-12-01 23:59:00 UTC or 2026-12-01T23:59:00+01:00") from None


def keep_copy(roster_path: Path, root: Path, write) -> Path:
    """Keep the roster as the course's :data:`ROSTER_FILE` (written with ``write(path, text)``)."""
    target = root / ROSTER_FILE
    source = Path(roster_path).expanduser().resolve()
    if not absent(target) and target.resolve() == source:
        return target
    text = read_text_file(source, what="roster (a CSV file)", max_bytes=MAX_ROSTER_BYTES,
                          error=InstructorError)
    write(target, text)
    return target
