"""``grade --roster`` and ``--duedate``: the LMS class list in, grades for the LMS out, late work.

Fast tests read rosters (Canvas and Moodle layouts, refusals naming file, line and column) and
check the LMS files' layout from a made-up standing.  The slow test grades a small class in the
sandbox end to end: a Canvas roster with one student who handed in nothing, one submission that
is on no roster row, one late student (nbgrader's ``zero`` late penalty) and one whose extension
makes a late time on time.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import sqlite3
import subprocess
import sys

import nbformat
import pytest

from labkit.instructor import InstructorError
from labkit.instructor.lms_export import RosterReport, Standing, write_lms_files
from labkit.instructor.roster import read_roster, submission_time

CANVAS = """\
Student,ID,SIS User ID,SIS Login ID,Section,car_trailer (4711),Extension
    Points Possible,,,,,100,
"Doe, Jane",101,S-1,jdoe,Sec A,,2 days
"Smith, Al",102,S-2,asmith,Sec A,,
"Student, Test",999,,,Sec A,,
"Missing, Mo",103,S-3,mmissing,Sec B,,
"""


def _write(tmp_path, text, name="roster.csv", encoding="utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


def _refused(tmp_path, text, *words, **kw):
    with pytest.raises(InstructorError) as err:
        read_roster(_write(tmp_path, text, **kw))
    message = str(err.value)
    for word in words:
        assert word in message, message
    return message


def test_a_canvas_export_is_read_with_its_header_rows_and_test_student_skipped(tmp_path):
    roster = read_roster(_write(tmp_path, "\ufeff" + CANVAS))   # Excel's byte-order mark
    assert roster.layout == "Canvas"
    assert [m.sid for m in roster.members] == ["jdoe", "asmith", "mmissing"]
    jane = roster.members[0]
    assert (jane.first, jane.last, jane.lms_user_id, jane.line) == ("Jane", "Doe", "101", 3)
    assert jane.extension == dt.timedelta(days=2)
    due = dt.datetime(2026, 12, 1, 23, 59, tzinfo=dt.UTC)
    assert jane.deadline(due) == due + dt.timedelta(days=2)
    assert roster.members[1].deadline(due) == due
    # folders match any id of the row, whatever the case or Unicode form
    matched, unknown, missing = roster.match(["JDoe", "S-2", "zoe"])
    assert {k: v.sid for k, v in matched.items()} == {"JDoe": "jdoe", "S-2": "asmith"}
    assert unknown == ["zoe"] and [m.sid for m in missing] == ["mmissing"]


def test_a_moodle_export_with_semicolons_is_read(tmp_path):
    text = ("First name;Last name;ID number;Institution;Department;Email address;Extension\n"
            "Zoë;Åberg;4711;U;Phys;zoe@uni.example;2026-12-05T12:00+01:00\n"
            "Bo;Li;;U;Phys;bo@uni.example;\n")
    roster = read_roster(_write(tmp_path, text))
    assert roster.layout == "Moodle"
    zoe, bo = roster.members
    assert zoe.sid == "4711" and bo.sid == "bo@uni.example" and zoe.email == "zoe@uni.example"
    assert zoe.extension == dt.datetime(2026, 12, 5, 11, 0, tzinfo=dt.UTC)
    assert roster.match(["zoe@uni.example"])[0]["zoe@uni.example"] is zoe


@pytest.mark.parametrize("text, words", [
    ("Student,SIS Login ID,Section\n\"Doe, Jane\",jdoe,A\n", ["line 1", "no column 'ID'", "Student, ID"]),
    ("Name,Mail\nJane,j@x\n", ["not a roster layout", "Name, Mail", "Canvas", "Moodle"]),
    (CANVAS + "\"Doe, Janet\",104,S-4,JDOE,Sec A,,\n",
     ["line 7", "column 'SIS Login ID'", "'JDOE'", "line 3"]),
    (CANVAS.replace(",jdoe,", ",,").replace("101", "").replace("S-1", ""),
     ["line 3", "has no id", "'SIS Login ID'"]),
    (CANVAS.replace("2 days", "2"), ["line 3", "column 'Extension'", "'2'", "hours or days"]),
    (CANVAS.replace("jdoe", "a\\tb\x01"), ["line 3", "column 'SIS Login ID'", "control character"]),
    ("Student,ID,ID\nx,1,2\n", ["the column 'ID' appears twice"]),
    ("Student,ID\n\"Doe, Jane\",101,extra\n", ["line 2", "3 fields", "2 columns", "double quotes"]),
])
def test_a_bad_roster_is_refused_with_file_line_and_column(tmp_path, text, words):
    message = _refused(tmp_path, text, *words)
    assert "roster.csv" in message


def test_a_roster_that_is_not_utf8_or_not_a_file_is_refused(tmp_path):
    _refused(tmp_path, CANVAS.replace("Doe", "Döe"), "UTF-8", "CSV", encoding="latin-1")
    import os

    os.mkfifo(tmp_path / "fifo.csv")
    with pytest.raises(InstructorError, match="FIFO"):
        read_roster(tmp_path / "fifo.csv")
    with pytest.raises(InstructorError, match="no such file"):
        read_roster(tmp_path / "nothing.csv")


def test_submission_times_are_read_as_nbgrader_does_and_bad_ones_refused():
    assert submission_time("2026-12-01 23:00:00.000000 UTC", "t") == dt.datetime(2026, 12, 1, 23)
    assert submission_time("2026-12-02T00:30:00+01:00\n", "t") == dt.datetime(2026, 12, 1, 23, 30)
    assert submission_time("  \n", "t") is None
    with pytest.raises(InstructorError, match="t: 'yesterday' is not a time"):
        submission_time("yesterday", "t")


def _parse(path):
    return list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))


def test_the_lms_files_have_the_import_layouts_and_blank_a_meaningless_score(tmp_path):
    roster = read_roster(_write(tmp_path, CANVAS))
    jane, al, mo = roster.members
    report = RosterReport(roster, None, (
        Standing("jdoe", jane, True, raw=7.5, score=7.5),
        Standing("asmith", al, True, raw=3.0, score=None, why_blank="a set-up problem"),
        Standing("mmissing", mo, False, score=0.0),
        Standing("zstranger", None, True, raw=1.0, score=1.0)), 12.0)
    written = write_lms_files(tmp_path, report, lambda p, t: p.write_text(t, encoding="utf-8"))
    assert sorted(p.name for p in written) == ["grades_canvas.csv", "grades_moodle.csv",
                                               "grading_roster.csv"]
    canvas = _parse(tmp_path / "grades_canvas.csv")
    assert canvas[0] == ["Student", "ID", "SIS User ID", "SIS Login ID", "Section", "car_trailer (4711)"]
    assert canvas[1][0].strip() == "Points Possible" and canvas[1][5] == "12"
    assert {r[1]: r[5] for r in canvas[2:]} == {"101": "7.5", "102": "", "103": "0"}
    assert canvas[2][0] == "Doe, Jane"   # quoted, so the comma stays in the name
    moodle = _parse(tmp_path / "grades_moodle.csv")
    assert moodle[0][:5] == ["First name", "Last name", "ID number", "Username", "Email address"]
    assert {r[3]: r[5] for r in moodle[1:]} == {"jdoe": "7.5", "asmith": "", "mmissing": "0"}
    table = {r["student"]: r for r in csv.DictReader(open(tmp_path / "grading_roster.csv"))}
    assert table["zstranger"]["on_roster"] == "no" and table["mmissing"]["handed_in"] == "no"
    lines = "\n".join(report.lines())
    assert "handed in nothing" in lines and "Mo Missing (mmissing)" in lines
    assert "not on the roster" in lines and "zstranger" in lines
    assert "no score sent to the LMS for Al Smith (asmith): a set-up problem" in lines


# -- end to end, in the sandbox (slow) --------------------------------------------------------

@pytest.mark.slow   # three one-notebook submissions in the sandbox: a minute or two
def test_a_class_with_a_canvas_roster_is_graded_into_lms_files(tmp_path):
    import shutil

    from labkit.instructor.grade_report import tasks_of
    from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course, run_nbgrader
    from tests import grading_class

    if shutil.which("bwrap") is None:
        pytest.skip("bubblewrap (bwrap) is not installed")
    course = make_course(tmp_path / "course")
    with open(course / "nbgrader_config.py", "a", encoding="utf-8") as fh:
        fh.write("c.LateSubmissionPlugin.penalty_method = 'zero'\n")   # nbgrader's own setting
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    release, source = course / "release" / ASSIGNMENT, course / "source" / ASSIGNMENT
    first = grading_class.NB["01"]
    solved = grading_class._solved(source / first)
    nb = nbformat.read(release / first, as_version=4)
    for cell in nb.cells:
        gid = cell.metadata.get("nbgrader", {}).get("grade_id")
        if cell.cell_type == "code" and cell.metadata.get("nbgrader", {}).get("solution"):
            cell.source = solved[gid]
    full = sum(t.points for t in tasks_of(release) if t.notebook == first)
    assert full > 0
    lms = tmp_path / "lms"
    # jdoe: a day after the due date, inside her two days' extension; ASmith (the roster says
    # asmith): an hour late; zstranger: on no roster row, the untouched release
    times = {"jdoe": "2026-12-02 23:00:00 UTC", "ASmith": "2026-12-01T23:59:00Z", "zstranger": None}
    for folder, when in times.items():
        (lms / folder).mkdir(parents=True)
        nbformat.write(nb if folder != "zstranger" else nbformat.read(release / first, as_version=4),
                       lms / folder / first)
        if when:
            (lms / folder / "timestamp.txt").write_text(when + "\n")
    roster = _write(tmp_path, CANVAS)
    cmd = [sys.executable, "-m", "labkit", "grade", str(course), "--submissions", str(lms),
           "--roster", str(roster), "--duedate", "2026-12-01T23:59:00+01:00", "--jobs", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]

    # the LMS files hold each roster student's total: Jane's full marks (on time with her
    # extension), Al's zeroed by nbgrader's late penalty, Mo's 0 for nothing handed in
    canvas = _parse(course / "grades_canvas.csv")
    assert canvas[0][:5] == ["Student", "ID", "SIS User ID", "SIS Login ID", "Section"]
    column = canvas[0].index("car_trailer (4711)")
    assert canvas[1][0].strip() == "Points Possible"
    assert {r[1]: float(r[column]) for r in canvas[2:]} == {"101": full, "102": 0.0, "103": 0.0}
    moodle = _parse(course / "grades_moodle.csv")
    user = moodle[0].index("Username")
    assert {r[user]: float(r[-1]) for r in moodle[1:]} == {"jdoe": full, "asmith": 0.0, "mmissing": 0.0}
    # the penalty is nbgrader's: the raw score stands in its export, less the late penalty
    exported = {r["student_id"]: r for r in csv.DictReader(open(course / "grades.csv"))}
    assert float(exported["ASmith"]["raw_score"]) == full
    assert float(exported["ASmith"]["late_submission_penalty"]) == full
    assert float(exported["jdoe"]["late_submission_penalty"]) == 0.0
    assert exported["jdoe"]["first_name"] == "Jane" and exported["jdoe"]["last_name"] == "Doe"
    db = sqlite3.connect(course / "gradebook.db")
    students = {r[0]: r[1:] for r in db.execute("select id, first_name, last_name, lms_user_id from student")}
    assert students["mmissing"] == ("Mo", "Missing", "103") and students["ASmith"][2] == "102"
    # the missing, unknown and late students are in the report and the command's output
    report = (course / "grading_report.md").read_text(encoding="utf-8")
    for text in (report, proc.stdout):
        assert "handed in nothing (on the roster, no submission; 0 points): Mo Missing (mmissing)" in text
        assert "not on the roster (graded, left out of the LMS files): zstranger" in text
        assert "LATE: Al Smith (ASmith) handed in 1 h after 2026-12-01 22:59:00 UTC" in text
        assert not any("jdoe" in ln for ln in text.splitlines() if "LATE" in ln)


def test_the_import_brings_timestamp_txt_and_refuses_one_it_cannot_use(tmp_path):
    from labkit.instructor.nbgrader_course import ASSIGNMENT
    from labkit.instructor.submissions import import_submissions, refused

    lms, course = tmp_path / "lms", tmp_path / "course"
    for folder, stamp in {"ann": "2026-12-01 10:00:00 UTC\n", "bo": "soon\n", "cy": None,
                          "di": "x" * 2000}.items():
        (lms / folder / "work").mkdir(parents=True)
        (lms / folder / "work" / "01-a.ipynb").write_text("{1}")
        if stamp is not None:   # ann's next to the notebooks, the others' in the student's folder
            where = lms / folder / ("work" if folder == "ann" else "")
            (where / "timestamp.txt").write_text(stamp)
    (lms / "ev").mkdir()
    (lms / "ev" / "01-a.ipynb").write_text("{1}")
    (lms / "ev" / "timestamp.txt").symlink_to(lms / "ann" / "work" / "timestamp.txt")
    state = {"graded": {}, "imported": {}}
    import_submissions(lms, course, ["01-a.ipynb"], state)
    sub = course / "submitted"
    assert (sub / "ann" / ASSIGNMENT / "timestamp.txt").read_text() == "2026-12-01 10:00:00 UTC\n"
    assert not any((sub / s / ASSIGNMENT / "timestamp.txt").exists() for s in ("bo", "cy", "di", "ev"))
    kinds = {r.student: (r.kind, r.reason) for r in refused(state)}
    assert kinds["bo"][0] == "submission time refused" and "'soon' is not a time" in kinds["bo"][1]
    assert kinds["di"][0] == "submission time refused" and "2000 bytes" in kinds["di"][1]
    assert kinds["ev"][0] == "symbolic link"
    # a timestamp the student no longer hands in: labkit's own copy goes with it
    (lms / "ann" / "work" / "timestamp.txt").unlink()
    import_submissions(lms, course, ["01-a.ipynb"], state)
    assert not (sub / "ann" / ASSIGNMENT / "timestamp.txt").exists()


def test_a_bad_timestamp_in_the_course_is_refused_before_grading(tmp_path):
    from labkit.instructor import course_checks
    from labkit.instructor.nbgrader_course import ASSIGNMENT

    folder = tmp_path / "submitted" / "ann" / ASSIGNMENT
    folder.mkdir(parents=True)
    course_checks.timestamps(tmp_path, ["ann"])   # none: nothing to refuse
    (folder / "timestamp.txt").write_text("2026-13-45 99:00\n")
    with pytest.raises(InstructorError, match=r"ann/car_trailer/timestamp.txt.*not a time"):
        course_checks.timestamps(tmp_path, ["ann"])


def test_the_grade_command_refuses_a_bad_roster_or_due_date_before_running_anything(tmp_path, capsys):
    from labkit.__main__ import main
    from labkit.instructor.nbgrader_course import make_course

    course = make_course(tmp_path / "course")
    before = sorted(p.name for p in course.iterdir())
    bad = _write(tmp_path, CANVAS.replace("asmith", "JDOE"))
    assert main(["grade", str(course), "--roster", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("labkit grade: --roster ") and "line 4, column 'SIS Login ID'" in err
    assert "Traceback" not in err
    assert main(["grade", str(course), "--duedate", "tomorrow"]) == 1
    assert "--duedate: 'tomorrow' is not an ISO date and time" in capsys.readouterr().err
    assert sorted(p.name for p in course.iterdir()) == before   # no release, no gradebook, no copy
