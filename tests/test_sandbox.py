"""labkit.instructor.sandbox: what a submission's code can and cannot do, and what the driver sees.

The set-up these tests share with the other sandbox tests is in tests/sandboxing.py (the
bubblewrap skip, tiny notebooks) and in conftest.py (the ``package`` fixture).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from labkit.instructor.driver import run_submission
from labkit.instructor.sandbox import SandboxUnavailable, probe
from tests.sandboxing import needs_bwrap
from tests.sandboxing import notebook as _nb
from tests.sandboxing import output_text as _text

pytestmark = needs_bwrap


def test_the_sandbox_sees_only_its_own_folder_and_the_release(package, tmp_path, monkeypatch):
    secret = tmp_path / "course" / "source" / "solution.ipynb"
    secret.parent.mkdir(parents=True)
    secret.write_text("the model answer")
    monkeypatch.setenv("LABKIT_TEST_SECRET", "s3cret")  # the grader's environment stays outside
    nb = _nb(
        f"print(open({str(secret)!r}).read())",
        "import os; print(sorted(os.listdir('/')))",
        "import labkit, importlib.util\n"
        "print(labkit.__file__, importlib.util.find_spec('labkit.instructor'))",
        f"open({sys.prefix + '/owned.txt'!r}, 'w')",
        "import socket; socket.create_connection(('192.0.2.1', 80), timeout=2)",
        f"import sqlite3; sqlite3.connect({str(tmp_path / 'gradebook.db')!r}).execute('create table t(x)')",
        "import os; print('LABKIT_TEST_SECRET' in os.environ, os.environ.get('HOME'))",
        "open('mine.txt', 'w').write('kept between notebooks')",
    )
    run = run_submission([("a.ipynb", nb), ("b.ipynb", _nb("print(open('mine.txt').read())"))],
                         package, hide=[tmp_path])
    a, b = run.notebooks["a.ipynb"], run.notebooks["b.ipynb"]
    assert run.sandboxed and a.status == b.status == "completed"
    cells = a.notebook.cells
    assert "FileNotFoundError" in _text(cells[0]) and "the model answer" not in _text(cells[0])
    assert "'home'" in _text(cells[1]) and "'opt'" in _text(cells[1])  # the sandbox's own root
    assert "/opt/labkit/labkit/__init__.py None" in _text(cells[2])
    assert "Read-only file system" in _text(cells[3]) or "No such file" in _text(cells[3])
    assert not (tmp_path / "gradebook.db").exists() and not os.path.exists(sys.prefix + "/owned.txt")
    assert "OSError" in _text(cells[4]) or "unreachable" in _text(cells[4]).lower()
    assert "False /home/student" in _text(cells[6])
    assert "kept between notebooks" in _text(b.notebook.cells[0])
    kinds = {(e.cell, e.kind) for e in a.events}
    assert {("cell 1", "read outside"), ("cell 4", "write outside"), ("cell 5", "network"),
            ("cell 6", "write outside")} <= kinds


def test_processes_die_with_the_sandbox_and_are_counted(package):
    nb = _nb("import subprocess\n"
             "subprocess.Popen(['sleep', '321'], start_new_session=True)\n"
             "subprocess.Popen(['sh', '-c', '(sleep 322 &) ; exit 0'])")
    run = run_submission([("a.ipynb", nb)], package).notebooks["a.ipynb"]
    left = [e for e in run.events if e.kind == "left behind"]
    assert any("sleep 321" in e.detail for e in left) and any("sleep 322" in e.detail for e in left)
    assert any(e.kind == "process" and e.cell == "cell 1" for e in run.events)
    time.sleep(0.5)
    alive = [p for p in os.listdir("/proc") if p.isdigit() and _cmdline(p).startswith("sleep 32")]
    assert alive == []


def _cmdline(pid: str) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def test_without_bubblewrap_the_grader_refuses_and_names_it(monkeypatch, package):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(SandboxUnavailable, match="bubblewrap.*apt-get install bubblewrap"):
        probe(package)


def test_the_hosts_accounts_and_the_users_name_stay_outside(package):
    nb = _nb("import getpass, os\nprint(getpass.getuser(), os.path.exists('/etc/passwd'))",
             "import IPython, matplotlib.pyplot as plt\nplt.plot([1, 2])\nprint('drawn')")
    run = run_submission([("a.ipynb", nb)], package).notebooks["a.ipynb"]
    assert run.status == "completed"
    assert "student False" in _text(run.notebook.cells[0]) and "drawn" in _text(run.notebook.cells[1])
    assert not [o for c in run.notebook.cells for o in c.outputs if o.get("name") == "stderr"]


def test_a_python_environment_under_tmp_is_seen_inside_the_sandbox(tmp_path):
    """The sandbox's /tmp is private; an environment living under the host's /tmp (a CI runner's
    throw-away venv) must still be bound on top of it, or the kernel's Python is not found."""
    import sysconfig
    import tempfile

    import labkit

    where = Path(tempfile.mkdtemp(prefix="labkit-venv-", dir="/tmp"))
    try:
        venv = where / "venv"
        subprocess.run([sys.executable, "-m", "venv", "--without-pip", venv], check=True)
        python = venv / "bin" / "python"
        site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                              capture_output=True, text=True, check=True).stdout.strip()
        # this environment's packages, and this labkit, borrowed by a line of a .pth file
        Path(site, "borrowed.pth").write_text(
            f"{sysconfig.get_paths()['purelib']}\n{Path(labkit.__file__).parent.parent}\n")
        proc = subprocess.run([python, "-c", "from labkit.instructor.sandbox import probe; probe(); "
                               "print('probe passed')"], capture_output=True, text=True, timeout=300,
                              env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
        assert "probe passed" in proc.stdout, proc.stderr[-2000:]
    finally:
        shutil.rmtree(where, ignore_errors=True)


# -- issue 25 item 4: the whole sandbox bounded ---------------------------------------------------

def _alive(marker: str) -> list[str]:
    return [p for p in os.listdir("/proc") if p.isdigit() and marker in _cmdline(p)]


def test_memory_spread_over_several_processes_stops_the_whole_sandbox(package):
    """Four children of 300 MB each: none near the per-process limit, 1.2 GB together; the
    sandbox-wide limit of 600 MB stops the whole sandbox, and the next notebook still runs."""
    from labkit.instructor.sandbox import Limits

    child = ("import time\nx = []\nfor i in range(30):\n    x.append(b'\\x01' * (10 * 2**20))\n"
             "    time.sleep(0.03)\ntime.sleep(120)\n")
    nb = _nb("open('/dev/shm/big', 'wb').write(b'1' * (100 * 2**20))",
             f"import subprocess, sys\nopen('hog.py', 'w').write({child!r})\n"
             "kids = [subprocess.Popen([sys.executable, 'hog.py', 'labkit-hog-test']) for _ in range(4)]\n"
             "for k in kids: k.wait()",
             "print('after the hog')")
    start = time.monotonic()
    runs = run_submission([("a.ipynb", nb), ("b.ipynb", _nb("print('next notebook')"))], package,
                          Limits(cell=25, sandbox_memory=600 * 2 ** 20)).notebooks
    a, b = runs["a.ipynb"], runs["b.ipynb"]
    assert time.monotonic() - start < 40
    # /dev/shm is a small tmpfs of the sandbox's own (files there are memory no RSS shows)
    assert "No space left" in _text(a.notebook.cells[0]) or "OSError" in _text(a.notebook.cells[0])
    assert (a.status, a.cell) == ("memory limit", 1), (a.status, a.detail)
    assert "limit 600 MB" in a.detail and a.notebook.cells[2].outputs == []
    stops = [e for e in a.events if e.kind == "memory limit"]
    assert len(stops) == 1 and stops[0].cell == "cell 2"
    held = int(stops[0].detail.split("held ")[1].split(" MB")[0])
    assert 600 < held < 1100            # stopped on the way, well before the 1.2 GB the children wanted
    assert b.status == "completed" and "next notebook" in _text(b.notebook.cells[0])
    time.sleep(0.5)
    assert _alive("labkit-hog-test") == []   # every child died with the sandbox


def test_a_fork_flood_beyond_the_process_limit_stops_the_sandbox(package):
    from labkit.instructor.sandbox import Limits

    nb = _nb("import subprocess\n"
             "subprocess.run(['sh', '-c', 'for i in $(seq 300); do sleep 61.25 & done; wait'])",
             "print('never')")
    start = time.monotonic()
    a = run_submission([("a.ipynb", nb)], package, Limits(cell=20, processes=40)).notebooks["a.ipynb"]
    assert time.monotonic() - start < 30
    assert (a.status, a.cell) == ("process limit", 0), (a.status, a.detail)
    assert "limit 40" in a.detail and a.notebook.cells[1].outputs == []
    assert [e.cell for e in a.events if e.kind == "process limit"] == ["cell 1"]
    time.sleep(0.5)
    assert _alive("sleep 61.25") == []


def test_processes_left_behind_are_reported_after_a_flood_of_other_events(package):
    """500 process events first: the leftovers are still listed (events are capped per kind),
    and the events not listed are counted."""
    nb = _nb("import os\nfor i in range(500):\n    os.system('true')",
             "import subprocess\nfor i in range(3):\n    subprocess.Popen(['sleep', '62.75'])")
    a = run_submission([("a.ipynb", nb)], package).notebooks["a.ipynb"]
    assert a.status == "completed"
    left = [e for e in a.events if e.kind == "left behind"]
    assert len(left) == 3 and all("sleep 62.75" in e.detail for e in left)
    listed = [e for e in a.events if e.kind == "process" and e.cell != "(whole notebook)"]
    assert len(listed) == 50 and a.dropped["process"] >= 450
    counted = [e for e in a.events if e.kind == "process" and e.cell == "(whole notebook)"]
    assert len(counted) == 1 and f"{a.dropped['process']} more" in counted[0].detail


def test_the_report_and_summary_name_the_limit_and_how_the_sandbox_was_bounded(tmp_path, monkeypatch):
    """Reading the driver's record: a sandbox stopped at its memory limit is the student's own
    stop (score valid), listed under integrity; the page and the summary say how it was bounded."""
    import nbformat

    from labkit.instructor import grade_report
    from labkit.instructor.grade import GradeRun, summary
    from labkit.instructor.grade_report import build_report
    from labkit.instructor.nbgrader_course import ASSIGNMENT
    from labkit.instructor.report_page import markdown_page
    from labkit.instructor.sandbox import Limits, bounds

    root = tmp_path / "course"
    (root / "release" / ASSIGNMENT).mkdir(parents=True)
    nbformat.write(nbformat.v4.new_notebook(), root / "release" / ASSIGNMENT / "01-a.ipynb")
    (root / "submitted" / "ann" / ASSIGNMENT).mkdir(parents=True)
    nbformat.write(nbformat.v4.new_notebook(), root / "submitted" / "ann" / ASSIGNMENT / "01-a.ipynb")
    how = bounds(Limits(sandbox_memory=600 * 2 ** 20, processes=40))
    detail = "the sandbox's 5 processes held 700 MB of memory together (limit 600 MB)"
    record = {"sandboxed": True, "bounds": how, "verdicts": {}, "errors": [],
              "notebooks": {"01-a.ipynb": {"status": "memory limit", "cell": 1, "detail": detail,
                                           "cells": ["cell 1", "cell 2"], "timeouts": [], "errors": []}},
              "events": [{"notebook": "01-a.ipynb", "cell": "cell 2", "kind": "memory limit",
                          "detail": detail}]}
    monkeypatch.setattr(grade_report, "_gradebook", lambda root, students: ({"ann": {}}, {"ann": (0, 0)}))
    report = build_report(root, ["ann"], {"ann": record})
    assert [(p.kind, p.valid) for p in report.problems] == [("memory limit", True)]
    assert "cell 2" in report.problems[0].reason and "700 MB" in report.problems[0].reason
    assert [(i.cell, i.kind) for i in report.integrity] == [("cell 2", "memory limit")]
    assert "600 MB" in how and "40 processes" in how and "watcher" in how
    assert f"bounded by {how}" in markdown_page(report, [], [])
    text = summary(GradeRun(root, False, ("ann",), (), {}, {}, report))
    assert f"sandbox bounded by {how}" in text and "(memory limit)" in text


def test_memory_in_no_processs_rss_counts_too(package):
    """A memfd file written but never mapped and a System V segment nobody has attached hold
    memory that no RSS shows; the watcher adds them (here 2 × 300 MB against 500 MB)."""
    from labkit.instructor.sandbox import Limits

    nb = _nb("import os\nfd = os.memfd_create('x')\nfor i in range(30):\n    os.write(fd, b'1' * 2**20 * 10)",
             "import ctypes, time\nlibc = ctypes.CDLL(None)\nlibc.shmat.restype = ctypes.c_void_p\n"
             "sid = libc.shmget(0, 300 * 2**20, 0o1600)\naddr = libc.shmat(sid, None, 0)\n"
             "ctypes.memset(addr, 1, 300 * 2**20)\nlibc.shmdt(ctypes.c_void_p(addr))\ntime.sleep(20)",
             "print('never')")
    a = run_submission([("a.ipynb", nb)], package,
                       Limits(cell=15, sandbox_memory=500 * 2 ** 20)).notebooks["a.ipynb"]
    assert (a.status, a.cell) == ("memory limit", 1), (a.status, a.detail, a.watch)
    assert a.notebook.cells[2].outputs == []
