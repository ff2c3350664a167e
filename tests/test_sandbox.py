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
