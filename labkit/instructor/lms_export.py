"""Grades back to the LMS, and who is missing, unknown or late (``grade --roster``, ``--duedate``).

After grading, from nbgrader's gradebook (the scores, each submission's ``timestamp.txt`` time,
its due date with the student's extension, nbgrader's own late penalty) and the roster
(:mod:`~labkit.instructor.roster`), written next to ``grades.csv``:

* ``grades_canvas.csv`` — Canvas's gradebook import layout: ``Student, ID, SIS User ID, SIS Login
  ID, Section``, then the assignment's column (the roster's own column for it when it has one,
  such as ``car_trailer (12345)``, else ``car_trailer``, which Canvas adds as a new assignment),
  with the ``Points Possible`` row under the header;
* ``grades_moodle.csv`` — for Moodle's CSV grade import: ``First name, Last name, ID number,
  Username, Email address`` and the assignment's column; on import, identify users by the email
  address (``useremail``), the ID number (``useridnumber``) or the username (``username``);
* ``grading_roster.csv`` — one row per roster student and per submission not on the roster:
  the ids, name, whether they handed in, the time and due date, how late, the penalty, the score.

The score sent is nbgrader's: the gradebook's total less its late penalty (``score`` of
``grades.csv``).  A roster student who handed in nothing gets 0, as in nbgrader's own export; one
whose score means nothing (a course set-up problem) or who could not be recorded gets an empty
cell, so no wrong number reaches the LMS, and the report lists them.  Submissions whose folder is
on no roster row are left out of both files and listed.  Every name and id is written with CSV
quoting (nbgrader's ``grades.csv`` does not quote, so a name with a comma breaks it).
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as dt
import io
import re
from pathlib import Path

from .nbgrader_course import ASSIGNMENT
from .report_record import number_text
from .roster import CANVAS, Member, Roster

__all__ = ["Standing", "RosterReport", "standings", "write_lms_files", "CANVAS_FILE", "MOODLE_FILE",
           "ROSTER_TABLE", "late_text"]

CANVAS_FILE = "grades_canvas.csv"
MOODLE_FILE = "grades_moodle.csv"
ROSTER_TABLE = "grading_roster.csv"
_CANVAS_IDS = ("Student", "ID", "SIS User ID", "SIS Login ID", "Section")
_MOODLE_IDS = ("First name", "Last name", "ID number", "Username", "Email address")


@dataclasses.dataclass(frozen=True)
class Standing:
    """One student of the roster, or one submission that is on no roster row.

    ``timestamp`` and ``due`` are naive UTC, as nbgrader keeps them; ``score`` is None when no
    trustworthy score exists (a set-up problem, not recorded).
    """

    sid: str
    member: Member | None
    submitted: bool
    timestamp: dt.datetime | None = None
    due: dt.datetime | None = None
    seconds_late: float = 0.0
    penalty: float = 0.0
    raw: float | None = None
    score: float | None = None
    why_blank: str = ""

    @property
    def late(self) -> bool:
        return self.seconds_late > 0


@dataclasses.dataclass(frozen=True)
class RosterReport:
    """What the report says about the roster and the due date."""

    roster: Roster | None
    duedate: dt.datetime | None           # aware, as given
    standings: tuple[Standing, ...]
    max_score: float | None
    penalty_method: str = "none"

    @property
    def missing(self) -> list[Standing]:
        return [s for s in self.standings if s.member is not None and not s.submitted]

    @property
    def unknown(self) -> list[Standing]:
        return [s for s in self.standings if s.member is None]

    @property
    def late(self) -> list[Standing]:
        return [s for s in self.standings if s.late]

    @property
    def no_time(self) -> list[Standing]:
        """Submissions without a time while a due date is set (not judged late or on time)."""
        return [s for s in self.standings if s.submitted and s.timestamp is None and s.due is not None]

    @property
    def blank(self) -> list[Standing]:
        return [s for s in self.standings if s.member is not None and s.score is None]

    def lines(self) -> list[str]:
        """The report's and the command's sentences, one item each."""
        out = []
        if self.roster is not None:
            on = len([s for s in self.standings if s.member is not None])
            out.append(f"roster {self.roster.path.name} ({self.roster.layout}): {on} student(s), "
                       f"{on - len(self.missing)} handed in")
            out += [f"handed in nothing (on the roster, no submission; 0 points): "
                    f"{_who(s)}" for s in self.missing]
            out += [f"not on the roster (graded, left out of the LMS files): {s.sid}"
                    for s in self.unknown]
            out += [f"no score sent to the LMS for {_who(s)}: {s.why_blank}" for s in self.blank
                    if s.submitted]
        if self.duedate is None and self.roster is not None and any(
                m.extension is not None for m in self.roster.members):
            out.append("the roster's Extension column is not used: the course has no due date "
                       "(give --duedate)")
        if self.duedate is not None:
            out.append(f"due {self.duedate.isoformat()} (nbgrader's late penalty: "
                       f"{self.penalty_method!r})")
        out += [f"LATE: {_who(s)} handed in {late_text(s.seconds_late)} after {_utc_text(s.due)}"
                + (f", penalty {number_text(s.penalty)} point(s)" if s.penalty else ", no penalty")
                for s in self.late]
        out += [f"submission time unknown (no timestamp.txt): {_who(s)}" for s in self.no_time]
        return out


def _who(s: Standing) -> str:
    if s.member is None:
        return s.sid
    return f"{s.member.name} ({s.sid})" if s.member.name != s.sid else s.sid


def _utc_text(when: dt.datetime | None) -> str:
    return "" if when is None else when.strftime("%Y-%m-%d %H:%M:%S UTC")


def late_text(seconds: float) -> str:
    """``2 d 3 h``, ``5 h 12 min``, ``40 s`` …"""
    s = int(round(seconds))
    days, rest = divmod(s, 86400)
    hours, rest = divmod(rest, 3600)
    minutes, secs = divmod(rest, 60)
    parts = [(days, "d"), (hours, "h"), (minutes, "min")]
    shown = [f"{v} {u}" for v, u in parts if v][:2]
    return " ".join(shown) if shown else f"{secs} s"


def standings(root: Path, roster: Roster | None, students: list[str], duedate: dt.datetime | None,
              meaningless: set[str]) -> RosterReport:
    """Every roster student and every submission, from the gradebook.

    ``meaningless``: students whose score means nothing (a set-up problem, not recorded).
    """
    from nbgrader.api import Gradebook, MissingEntry

    matched, unknown, missing = (roster.match(students) if roster is not None
                                 else ({}, list(students), []))
    out, top = [], None
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gb:
        try:
            top = gb.find_assignment(ASSIGNMENT).max_score
        except MissingEntry:
            top = None
        for sid in students:
            member = matched.get(sid)
            try:
                sub = gb.find_submission(ASSIGNMENT, sid)
            except MissingEntry:
                out.append(Standing(sid, member, True, why_blank="it was not recorded in the gradebook"))
                continue
            penalty = float(sub.late_submission_penalty or 0.0)
            raw = float(sub.score or 0.0)
            blank = ("its score means nothing (a course set-up problem; see the report)"
                     if sid in meaningless else "")
            out.append(Standing(sid, member, True, sub.timestamp, sub.duedate, sub.total_seconds_late,
                                penalty, raw, None if blank else max(0.0, raw - penalty), blank))
    for member in missing:
        due = None if duedate is None else member.deadline(duedate)
        out.append(Standing(member.sid, member, False, None, _naive(due), 0.0, 0.0, None, 0.0))
    if roster is not None:   # roster order, then the submissions on no row
        order = {id(m): i for i, m in enumerate(roster.members)}
        out.sort(key=lambda s: (0, order[id(s.member)], "") if s.member else (1, 0, s.sid))
    return RosterReport(roster, duedate, tuple(out), top, _penalty_method(root))


def _naive(when: dt.datetime | None) -> dt.datetime | None:
    return None if when is None else when.astimezone(dt.UTC).replace(tzinfo=None)


def _penalty_method(root: Path) -> str:
    """``c.LateSubmissionPlugin.penalty_method`` of the course's nbgrader_config.py (or 'none')."""
    from .gradebook import _config

    try:
        config = _config(root)
        if "AssignLatePenalties" in config and "plugin_class" in config.AssignLatePenalties:
            return f"plugin {config.AssignLatePenalties.plugin_class}"
        return str(config.LateSubmissionPlugin.penalty_method) \
            if "LateSubmissionPlugin" in config and "penalty_method" in config.LateSubmissionPlugin \
            else "none"
    except Exception:  # noqa: BLE001 - only for the report's wording
        return "unknown"


def _assignment_column(roster: Roster | None) -> str:
    """The roster's own column for the assignment (``car_trailer (12345)``, ``Assignment:
    car_trailer (Real)``), else the assignment's name."""
    if roster is not None:
        for column in roster.columns:
            name = re.sub(r"\s*\((?:\d+|Real)\)\s*$", "", column)
            name = re.sub(r"^\s*Assignment:\s*", "", name, flags=re.IGNORECASE)
            if name.strip().casefold() == ASSIGNMENT.casefold():
                return column
    return ASSIGNMENT


def _canvas_row(s: Standing, layout: str) -> dict:
    m = s.member
    if layout == CANVAS:
        return {k: _get(m, k) for k in _CANVAS_IDS}
    # a Moodle roster: its ids in Canvas's SIS columns (Canvas matches on one of them)
    return {"Student": ", ".join(p for p in (m.last, m.first) if p), "ID": "",
            "SIS User ID": _get(m, "ID number"), "SIS Login ID": _get(m, "Username") or m.email,
            "Section": ""}


def _moodle_row(s: Standing, layout: str) -> dict:
    m = s.member
    if layout != CANVAS:
        return {k: _get(m, k) for k in _MOODLE_IDS}
    return {"First name": m.first, "Last name": m.last, "ID number": _get(m, "SIS User ID"),
            "Username": _get(m, "SIS Login ID"), "Email address": m.email}


def _get(m: Member, column: str) -> str:
    return next((v for k, v in m.cells.items() if " ".join(k.split()).casefold() == column.casefold()), "")


def write_lms_files(root: Path, report: RosterReport, write) -> list[Path]:
    """``grades_canvas.csv`` and ``grades_moodle.csv`` (with a roster) and ``grading_roster.csv``
    (with a roster or a due date), each written with ``write(path, text)``; the paths written."""
    written = []
    if report.roster is not None:
        column = _assignment_column(report.roster)
        on = [s for s in report.standings if s.member is not None]

        def score(s):
            return "" if s.score is None else number_text(round(s.score, 6))
        points = "" if report.max_score is None else number_text(report.max_score)
        canvas = [{**dict.fromkeys(_CANVAS_IDS, ""), "Student": "    Points Possible", column: points}]
        canvas += [{**_canvas_row(s, report.roster.layout), column: score(s)} for s in on]
        written.append(_csv(root / CANVAS_FILE, canvas, [*_CANVAS_IDS, column], write))
        moodle = [{**_moodle_row(s, report.roster.layout), column: score(s)} for s in on]
        written.append(_csv(root / MOODLE_FILE, moodle, [*_MOODLE_IDS, column], write))
    if report.roster is not None or report.duedate is not None:
        rows = [{"student": s.sid, "name": s.member.name if s.member else "",
                 "email": s.member.email if s.member else "",
                 "lms_user_id": s.member.lms_user_id if s.member else "",
                 "on_roster": "yes" if s.member else ("no" if report.roster is not None else ""),
                 "handed_in": "yes" if s.submitted else "no", "timestamp": _utc_text(s.timestamp),
                 "due": _utc_text(s.due), "seconds_late": f"{s.seconds_late:g}",
                 "late_penalty": number_text(s.penalty),
                 "raw_score": "" if s.raw is None else number_text(s.raw),
                 "score": "" if s.score is None else number_text(round(s.score, 6)), "note": s.why_blank}
                for s in report.standings]
        written.append(_csv(root / ROSTER_TABLE, rows, list(rows[0]) if rows else ["student"], write))
    return written


def _csv(path: Path, rows: list[dict], fields: list[str], write) -> Path:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\r\n", extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    write(path, buf.getvalue())
    return path


def roster_markdown(report: RosterReport) -> list[str]:
    """The report's section (Markdown lines)."""
    return ["## Roster and due date", ""] + [f"- {line}" for line in report.lines()] + [""]


def roster_html(report: RosterReport) -> str:
    import html

    items = "".join(f"<li>{html.escape(line)}</li>" for line in report.lines())
    return f"<h2>Roster and due date</h2><ul>{items}</ul>"
