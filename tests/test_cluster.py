"""``grade --scheduler``: a class graded on a Dask cluster gets what the local run gives (issue 28).

The slow test grades a small class twice, with ``--jobs 1`` here and through a
``distributed.LocalCluster`` of two worker processes, from two copies of the same course, and
compares every score and every file the run writes.  The fast ones: an unreachable scheduler,
workers that cannot grade (named by address), ``--jobs`` beside ``--scheduler``, a task that dies
(that student's failure only) and that nothing imports dask without ``--scheduler``.
"""

from __future__ import annotations

import json
import re
import shutil
import socket
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from labkit.instructor import InstructorError


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def local_cluster():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", host="127.0.0.1")
    yield cluster
    cluster.close()


class _Bar:
    """The progress bar's two calls, recorded."""

    def __init__(self):
        self.seen, self.finished = [], []

    def started(self, student):
        self.seen.append(student)

    def done(self, student, what):
        self.finished.append(student)


# -- fast ---------------------------------------------------------------------------------------

def test_an_unreachable_scheduler_is_named_with_what_to_check():
    from labkit.instructor.cluster import Cluster

    address = f"tcp://127.0.0.1:{_free_port()}"
    with pytest.raises(InstructorError) as info:
        Cluster(address, timeout=1)
    text = str(info.value)
    assert address in text and "within 1 s" in text
    assert "firewall" in text and "tcp://HOST:8786" in text


def test_an_address_that_is_no_address_is_refused_with_the_form_it_takes():
    from labkit.instructor.cluster import Cluster

    with pytest.raises(InstructorError, match=r"--scheduler gopher://x: not a Dask scheduler address.*"
                                              r"tcp://HOST:PORT"):
        Cluster("gopher://x", timeout=1)


def test_scheduler_with_jobs_is_refused_before_anything_runs(tmp_path, capsys):
    from labkit.__main__ import main
    from labkit.instructor.grade import grade_course

    with pytest.raises(InstructorError, match="--scheduler and --jobs 2 cannot go together"):
        grade_course(tmp_path / "no-course", scheduler="tcp://127.0.0.1:1", jobs=2, progress=None)
    assert main(["grade", str(tmp_path / "no-course"), "--scheduler", "tcp://127.0.0.1:1",
                 "--jobs", "3"]) == 1
    err = capsys.readouterr().err
    assert "--scheduler and --jobs 3 cannot go together" in err and "Traceback" not in err


def test_without_scheduler_nothing_imports_dask(tmp_path):
    code = ("import sys, labkit, labkit.instructor.grade, labkit.instructor.worker\n"
            "from labkit.__main__ import main\n"
            f"main(['grade', {str(tmp_path / 'no-course')!r}])\n"
            "loaded = [m for m in ('dask', 'distributed') if m in sys.modules]\n"
            "print('loaded:', loaded)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "loaded: []" in proc.stdout, proc.stdout + proc.stderr
    assert "no-course" in proc.stderr    # the command did run (and refused the missing course)


def test_workers_that_cannot_grade_are_each_named_and_nothing_is_sent(local_cluster, package):
    from labkit.instructor.cluster import Cluster

    one, two = sorted(local_cluster.scheduler_info["workers"])
    cluster = Cluster(local_cluster.scheduler_address, timeout=30)
    try:
        cluster.client.run(_break_sandbox, workers=[one])
        cluster.client.run(_other_labkit, workers=[two])
        with pytest.raises(InstructorError) as info:
            cluster.check(package, True)
        text = str(info.value)
        assert f"{one} (host " in text and "cannot run a sandbox: the sandbox tool bubblewrap" in text
        assert f"{two} (host " in text and "runs another labkit" in text
        assert "2 of 2 worker(s) cannot grade, so nothing was sent" in text
        assert cluster._future is None   # the package was not scattered: no task can be sent
    finally:
        cluster.client.run(_mend, workers=[one, two])
        cluster.close()


def test_a_task_that_dies_is_that_students_failure_only(local_cluster, package):
    """A submission whose grading process fails comes back as TaskFailed (the grade run keeps
    the student to be graded again); the others' results still come back."""
    import nbformat

    from labkit.instructor.cluster import Cluster, TaskFailed
    from labkit.instructor.sandbox import Limits
    from labkit.instructor.worker import Job

    cluster = Cluster(local_cluster.scheduler_address, timeout=30)
    try:
        cluster.check(package, False)
        empty = nbformat.writes(nbformat.v4.new_notebook())
        bar = _Bar()
        got = list(cluster.run([("s01-broken", [("01-derivation.ipynb", "{not json")]),
                                ("s02-empty", [("01-derivation.ipynb", empty)])],
                               Limits(cell=20, notebook=60, submission=120), False, [], bar))
    finally:
        cluster.close()
    by = {g.student: g for g in got}
    assert isinstance(by["s01-broken"], TaskFailed)
    assert "exit status 1" in by["s01-broken"].reason and "stays to be graded" in by["s01-broken"].reason
    assert isinstance(by["s02-empty"], Job) and by["s02-empty"].runs["01-derivation.ipynb"].status
    assert sorted(bar.seen) == ["s01-broken", "s02-empty"]


def test_a_scheduler_file_is_read_for_the_address(local_cluster, tmp_path):
    """``--scheduler`` also takes the JSON file ``dask scheduler --scheduler-file`` writes."""
    from labkit.instructor.cluster import Cluster

    path = tmp_path / "scheduler.json"
    path.write_text(json.dumps({"type": "Scheduler", "address": local_cluster.scheduler_address}))
    cluster = Cluster(str(path), timeout=30)
    try:
        assert cluster.workers == sorted(local_cluster.scheduler_info["workers"]) and cluster.threads == 2
    finally:
        cluster.close()


def _break_sandbox():
    from labkit.instructor import sandbox

    sandbox._real_probe = sandbox.probe

    def probe(*a, **k):   # what the real probe says where bwrap is not on PATH
        raise sandbox.SandboxUnavailable("the sandbox tool bubblewrap (command bwrap) is not installed")
    sandbox.probe = probe


def _other_labkit():
    from labkit.instructor import cluster

    cluster._real_digest = cluster.labkit_digest
    cluster.labkit_digest = lambda: "0" * 64


def _mend():
    from labkit.instructor import cluster, sandbox

    sandbox.probe = getattr(sandbox, "_real_probe", sandbox.probe)
    cluster.labkit_digest = getattr(cluster, "_real_digest", cluster.labkit_digest)
    cluster._PROBED.clear()


# -- slow: the same class, here and on the cluster ---------------------------------------------------

#: notebook 01 only (the cheapest entries) and two outcomes: 0 points with an edited locked cell
#: (listed under integrity), and Task 1's points after a SystemExit inside the check
STUDENTS = ("a09-locked", "a11-exit")

#: what legitimately differs between the two runs, replaced by a mark before comparing: the
#: seconds of wall and CPU time in the per-student records (two runs on a busy machine; measured:
#: nothing else differed), and the course folder's path (two copies) wherever a file names it
_TIMES = [(re.compile(r'"(seconds|cpu|wall)": [0-9.]+'), r'"\1": T'),
          # ipywidgets names each widget model by a random uuid4 (notebooks 04 and 05's panels):
          # the one output of a graded notebook that differs from run to run by design
          (re.compile(r'(model_id\\?"?: ?\\?")[0-9a-f]{32}'), r"\1MODEL")]


def _masked(text: str, course: Path) -> str:
    text = text.replace(str(course), "COURSE")
    for pattern, mark in _TIMES:
        text = pattern.sub(mark, text)
    return text


def _in_order(name: str, text: str) -> str:
    """``text`` with a table's rows sorted: nbgrader's ``grades.csv`` lists the students in the
    order the gradebook recorded them, which is the order they finished, and with two workers
    that order is chance (measured: a09-locked and a11-exit swapped places); every row must still
    be the same."""
    if not name.endswith(".csv"):
        return text
    head, *rows = text.splitlines()
    return "\n".join([head, *sorted(rows)])


def _scores(course: Path) -> dict:
    with sqlite3.connect(course / "gradebook.db") as db:
        rows = db.execute("SELECT student.id, base_cell.name, grade.auto_score, grade.manual_score "
                          "FROM grade JOIN base_cell ON grade.cell_id = base_cell.id "
                          "JOIN submitted_notebook ON grade.notebook_id = submitted_notebook.id "
                          "JOIN submitted_assignment ON submitted_notebook.assignment_id = "
                          "submitted_assignment.id JOIN student ON submitted_assignment.student_id "
                          "= student.id").fetchall()
    return {(s, c): (a, m) for s, c, a, m in rows}


def _written(course: Path) -> dict[str, bytes]:
    """Every file a grading run writes: reports, tables, feedback, records, autograded copies."""
    found = {}
    for path in sorted(course.rglob("*")):
        rel = path.relative_to(course)
        if not path.is_file() or rel.parts[0] in ("source", "release", "submitted") \
                or rel.name in ("gradebook.db", "labkit_grading.log") or rel.suffix == ".png":
            continue
        found[str(rel)] = path.read_bytes()
    return found


@pytest.mark.slow
def test_a_class_graded_on_a_local_dask_cluster_equals_the_local_run(tmp_path, local_cluster):
    from labkit.instructor.grade import grade_course
    from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course, run_nbgrader
    from tests import grading_class

    if shutil.which("bwrap") is None:
        pytest.skip("bubblewrap (bwrap) is not installed")
    here = make_course(tmp_path / "here", timeout=grading_class.CELL_TIMEOUT)
    run_nbgrader(here, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    expected = grading_class.make_class(here, tmp_path / "lms", only=STUDENTS)
    there = tmp_path / "there"
    shutil.copytree(here, there)
    local = grade_course(here, tmp_path / "lms", jobs=1, progress=None)
    remote = grade_course(there, tmp_path / "lms", scheduler=local_cluster.scheduler_address,
                          progress=None)
    assert sorted(local.graded) == sorted(remote.graded) == sorted(expected)
    assert not local.failed and not remote.failed
    assert remote.scheduler == local_cluster.scheduler_address and remote.jobs == 2
    scores = _scores(here)
    assert scores == _scores(there)
    assert {s: sum(a or 0 for (t, _), (a, _m) in scores.items() if t == s) for s in expected} == \
        {s: sum(v.values()) for s, v in expected.items()}
    mine, theirs = _written(here), _written(there)
    assert sorted(mine) == sorted(theirs)
    assert any(name.startswith("feedback/") for name in mine) and "grades.csv" in mine
    for name in mine:
        a, b = _masked(mine[name].decode(), here), _masked(theirs[name].decode(), there)
        assert _in_order(name, a) == _in_order(name, b), \
            f"{name} differs between the local run and the cluster's"
    timed = {n for n in mine if _in_order(n, mine[n].decode()) != _in_order(n, theirs[n].decode())}
    assert timed <= {f"labkit_grading/{s}.json" for s in expected}, timed   # only the timed records
    records = {p.name: json.loads(p.read_text()) for p in (there / "labkit_grading").glob("*.json")}
    assert all(r["sandboxed"] for r in records.values())   # the cluster's runs were sandboxed
    # resume: nothing changed, nothing sent (an unreachable scheduler is never even asked)
    again = grade_course(there, scheduler=f"tcp://127.0.0.1:{_free_port()}", scheduler_timeout=1,
                         progress=None)
    assert again.graded == () and sorted(again.unchanged) == sorted(expected)
