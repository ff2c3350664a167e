"""The guard's fast paths (issue 28) report exactly what its full check reports.

The guard (``labkit.instructor.sandbox._GUARD``) returns at once for audit events it does not
watch and for reads of normal-form absolute paths inside the folders a kernel may read.  These
tests run the guard in a plain Python process (no sandbox needed: the guard only reports) once as
shipped and once with the fast paths cut out, make the same attempts in both, and compare what
reached the monitor socket.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from labkit.instructor import sandbox

FAST = "(path.startswith(fast) or path in fast_exact)"
GATE = "if event not in WATCHED:"


def _guard(full: bool) -> str:
    src = sandbox._GUARD.split("from ipykernel import kernelapp")[0]
    assert FAST in src and GATE in src, "the guard's fast paths moved: update this test"
    if full:
        src = src.replace(FAST, "False").replace(GATE, "if False:")
    return src


def _reports(tmp_path: Path, attempts: list[str], full: bool) -> list[dict]:
    box = sandbox.Sandbox(tmp_path / "box", tmp_path / "package", sandbox.Limits(), False, [])
    (tmp_path / "package").mkdir(exist_ok=True)
    monitor = tmp_path / ("full.sock" if full else "fast.sock")
    body = "\n".join(f"try:\n    {a}\nexcept Exception:\n    pass" for a in attempts)
    code = textwrap.dedent(f"""\
        import json, os, socket, sys
        server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        server.bind({str(monitor)!r})
        server.listen(1)
        """) + _guard(full) + "\n" + body + textwrap.dedent("""
        conn, _ = server.accept()
        conn.setblocking(False)
        data = b""
        while True:
            try:
                chunk = conn.recv(65536)
            except BlockingIOError:
                break
            if not chunk:
                break
            data += chunk
        sys.stdout.write(data.decode())
        """)
    env = {"LABKIT_GUARD": box.guard_config(monitor), "PATH": "/usr/bin:/bin"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=box.work, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return [json.loads(line) for line in proc.stdout.splitlines()]


def test_reads_and_writes_are_reported_the_same_with_and_without_the_fast_paths(tmp_path):
    secret = "/var/lib/labkit-guard-test/secret.txt"   # outside /tmp, whose own rule differs
    prefix = sys.prefix
    attempts = [
        "open('/usr/lib/os-release').close()",                 # inside a read root: nothing
        "open('/usr/../root/.bashrc')",                        # leaves the root by '..'
        "open('/usr/./../root/x')",
        "open('/usr//../root/x')",
        "open('/usrx/y')",                                     # a prefix, not the folder
        "open('/usr')",                                        # the root itself
        f"open({prefix + '/../../root/y'!r})",
        f"open({secret!r})",                              # outside every root
        f"open({secret.encode()!r})",                     # as bytes
        "open('../../../../../root/z')",                       # relative, climbing out
        "open('/usr/lib/owned.txt', 'w')",                     # a write in a read root
        "open('/tmp/no-such-folder-here/x')",                  # a host /tmp path by name
        "os.listdir('/root')",
        "os.listdir('/usr/lib')",
        "import sqlite3; sqlite3.connect('/usr/lib/x.db')",
        "os.remove('/usr/lib/nothing-here')",
        "socket.getaddrinfo('example.org', 80)",
        "os.kill(1, 0)",
        "import json as _j; _j.dumps(id(1))",                  # unwatched events only
    ]
    fast, full = _reports(tmp_path, attempts, False), _reports(tmp_path, attempts, True)
    assert fast == full
    details = [r["detail"] for r in fast]
    assert any(d == "/root/.bashrc" for d in details)         # the '..' is resolved and reported
    assert any(d == secret for d in details)
    assert any(d == "/usrx/y" for d in details)
    assert not any(d.startswith("/usr/lib/os-release") for d in details)
    kinds = {r["kind"] for r in fast}
    assert {"read outside", "write outside", "network", "process"} <= kinds


@pytest.mark.parametrize("path", ["/usr/lib", "/usr/lib/x/../../../root", "/usr/lib/."])
def test_the_fast_path_takes_only_normal_form_paths(tmp_path, path):
    fast = _reports(tmp_path, [f"open({path!r})"], False)
    full = _reports(tmp_path, [f"open({path!r})"], True)
    assert fast == full


def test_the_package_for_the_sandbox_is_compiled_once_beforehand(tmp_path):
    import importlib.util

    package = sandbox.prepare_package(tmp_path / "package")
    sources = [p for p in (package / "labkit").rglob("*.py")]
    assert sources and not any("instructor" in p.parts for p in sources)
    for source in sources:
        cached = Path(importlib.util.cache_from_source(str(source)))
        assert cached.is_file(), f"no bytecode for {source}"
        assert cached.stat().st_mtime >= source.stat().st_mtime
