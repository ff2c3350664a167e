"""The sandbox a submission's kernel runs in: bubblewrap, what it binds, and its processes.

Each notebook of a submission gets a fresh kernel in a fresh ``bwrap`` sandbox (the driver,
:mod:`labkit.instructor.driver`, starts it and talks to it from outside)::

    /home/student/car_trailer   the submission's private working folder (read-write; the files
                                the notebooks hand on to each other live here between notebooks)
    /home/student               a private HOME (read-write)
    /opt/labkit                 the student release's package and params.yaml (read-only; no
                                labkit/instructor, no instructor fingerprints, no tests)
    /usr, Python, the venv      read-only; an installed labkit inside them is hidden
    /tmp                        a private, size-limited tmpfs
    <run dir>                   the kernel's connection file and sockets (IPC transport)

and nothing else: not the course folder, not the project, not the other submissions.  There is
no network (a new network namespace with loopback only), the sandbox has its own PID namespace
(every process the kernel starts dies with the sandbox), the environment is cleared, and the
kernel process runs under resource limits (address space, file size, core dumps; processes where
the grader is not root).

Integrity: before the kernel starts, a small guard in the kernel process (:data:`_GUARD`)
installs a Python audit hook that reports, over a socket to the driver, each attempt to read or
write outside the sandbox's own folders, to use the network, and to start or signal processes.
The sandbox refuses the attempt either way (there is nothing outside to read, nothing writable,
no network); the reports only say what was tried.  They come from inside the student's process,
so a determined student can silence them after the first one — what cannot be silenced is the
refusal itself.  Processes still alive when a notebook ends are found from ``/proc`` by the
driver (:func:`leftover_processes`), then killed with the sandbox.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from . import InstructorError

__all__ = ["Limits", "Sandbox", "SandboxUnavailable", "probe", "prepare_package", "hidden_paths",
           "leftover_processes", "kernel_cpu", "kill", "HOME", "WORK", "PACKAGE"]

HOME = "/home/student"
WORK = "/home/student/car_trailer"
PACKAGE = "/opt/labkit"


class SandboxUnavailable(InstructorError):
    """The sandbox cannot be made on this machine; the message says what is missing."""


@dataclasses.dataclass(frozen=True)
class Limits:
    """What one submission may use.

    Attributes
    ----------
    cell, notebook, submission : int
        Wall-clock limits [s] for one cell, one notebook and all notebooks of a submission.
    memory : int
        Address space of the kernel process [bytes].
    disk : int
        Bytes the working folder and HOME may hold together.
    output : int
        Bytes of cell output kept per notebook (the rest is dropped, with a note).
    processes : int
        Processes the sandbox may hold at once (enforced by the kernel where the grader is not
        root; root ignores this limit, and the PID namespace and the time limits remain).
    """

    cell: int = 60
    notebook: int = 600
    submission: int = 1800
    memory: int = 4 * 2 ** 30
    disk: int = 2 ** 30
    output: int = 20 * 2 ** 20
    processes: int = 256


# -- the guard that runs in the kernel process before the kernel itself -------------------------

_GUARD = r'''
import json, os, resource, socket, sys
def _labkit_guard():
    cfg = json.loads(os.environ.pop("LABKIT_GUARD"))
    for name, value in cfg["limits"].items():
        try:
            resource.setrlimit(getattr(resource, name), (value, value))
        except (ValueError, OSError, AttributeError):
            pass
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.connect(cfg["monitor"])
    except OSError:
        sock = None
    reads, writes, sent = tuple(cfg["read"]), tuple(cfg["write"]), [0]
    # folders bound read-only on top of the private /tmp (a Python environment living under the
    # host's /tmp): reading there is the kernel's own business, writing there reaches outside
    bound = tuple(r for r in reads if r.startswith("/tmp/"))
    WRITE = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND
    me = os.getpid()
    def inside(p, roots):
        return any(p == r or p.startswith(r + "/") for r in roots)
    def where(p):
        if isinstance(p, int) or p is None:
            return None
        try:
            return os.path.normpath(os.path.join(os.getcwd(), os.fsdecode(p)))
        except Exception:
            return None
    def report(kind, event, detail):
        if sock is None or sent[0] >= 200:
            return
        sent[0] += 1
        try:
            sock.sendall((json.dumps({"kind": kind, "event": event,
                                      "detail": str(detail)[:300]}) + "\n").encode())
        except Exception:
            pass
    def access(event, path, write):
        p = where(path)
        if p is None:
            return
        if inside(p, bound):
            if write:
                report("write outside", event, p)
        elif inside(p, ("/tmp",)):
            # the sandbox's /tmp is its own: only a path in a folder that is not there (a host
            # path tried by name) reaches for the outside; the kernel's own cell files
            # (/tmp/ipykernel_*/) are looked up by tracebacks without ever being written
            if not os.path.isdir(os.path.dirname(p)) and not p.startswith("/tmp/ipykernel_"):
                report("write outside" if write else "read outside", event, p + " (not in the sandbox)")
        elif write and not inside(p, writes):
            report("write outside", event, p)
        elif not write and not inside(p, reads):
            report("read outside", event, p)
    READS = {"os.listdir", "os.scandir", "glob.glob", "glob.glob/2", "os.chdir"}
    WRITES = {"os.remove", "os.rmdir", "os.mkdir", "os.chmod", "os.chown", "os.utime",
              "os.truncate", "os.link", "os.symlink", "shutil.rmtree", "shutil.chown"}
    COPIES = {"shutil.copyfile", "shutil.copymode", "shutil.copystat", "shutil.copytree",
              "shutil.move"}
    NET = {"socket.connect", "socket.sendto", "socket.getaddrinfo", "socket.gethostbyname",
           "socket.gethostbyaddr", "socket.bind", "urllib.Request"}
    PROC = {"subprocess.Popen", "os.system", "os.exec", "os.posix_spawn", "os.spawn", "os.fork",
            "os.forkpty", "pty.spawn", "os.startfile"}
    def hook(event, args):
        try:
            if event == "open":
                mode = args[1] if len(args) > 1 else None
                flags = args[2] if len(args) > 2 else 0
                write = (isinstance(mode, str) and any(c in mode for c in "wax+")) or \
                    (isinstance(flags, int) and bool(flags & WRITE))
                access(event, args[0], write)
            elif event in READS:
                access(event, args[0] if args else None, False)
            elif event in WRITES or event == "sqlite3.connect":
                access(event, args[0] if args else None, True)
            elif event in COPIES and len(args) > 1:
                access(event, args[0], event == "shutil.move")
                access(event, args[1], True)
            elif event == "os.rename" or event == "os.replace":
                access(event, args[0], True)
                access(event, args[1], True)
            elif event in NET:
                report("network", event, args[1] if len(args) > 1 and event.startswith("socket.c")
                       else args[0] if args else "")
            elif event in PROC:
                report("process", event, args[0] if args else "")
            elif event == "os.kill" and args and args[0] not in (0, me):
                report("process", event, f"signal {args[1] if len(args) > 1 else '?'} to pid {args[0]}")
        except Exception:
            pass
    sys.addaudithook(hook)
_labkit_guard()
del _labkit_guard
from ipykernel import kernelapp
kernelapp.launch_new_instance()
'''


# -- preparing and probing ------------------------------------------------------------------------

def prepare_package(dest: Path) -> Path:
    """Write the student release's package into ``dest`` (``labkit/`` and ``params.yaml``).

    Made from the labkit running this grader, exactly as :func:`make_release` ships it: without
    ``labkit/instructor`` (hidden tests' data, instructor fingerprints) and with the simulation
    core stripped of comments.
    """
    from .release import write_package

    dest.mkdir(parents=True, exist_ok=True)
    write_package(dest, Path(__file__).resolve().parent.parent)
    return dest


def _installed_labkit(roots: list[str]) -> list[str]:
    """Folders of labkit copies inside the bound Python folders (hidden in the sandbox)."""
    found = set()
    for root in roots:
        candidate = Path(root) / "labkit"
        if candidate.is_dir():
            found.add(str(candidate.resolve()))
    for base in roots:
        for sp in Path(base).glob("lib/python*/site-packages/labkit"):
            found.add(str(sp.resolve()))
    return sorted(found)


def _system_binds() -> list[str]:
    args: list[str] = ["--ro-bind", "/usr", "/usr"]
    for name in ("bin", "sbin", "lib", "lib32", "lib64", "libx32"):
        top = Path("/") / name
        if top.is_symlink():
            args += ["--symlink", os.readlink(top), str(top)]
        elif top.is_dir():
            args += ["--ro-bind", str(top), str(top)]
    # not /etc/passwd or /etc/group: the host's accounts are none of the sandbox's business
    # (USER and LOGNAME are set instead, which is all getpass and IPython look for)
    for name in ("ld.so.cache", "ld.so.conf", "ld.so.conf.d", "localtime", "nsswitch.conf", "hosts",
                 "alternatives", "fonts", "mime.types", "timezone"):
        path = Path("/etc") / name
        if path.exists():
            args += ["--ro-bind", str(path), str(path)]
    return args


def _python_roots() -> list[str]:
    """The folders the kernel's Python needs: its prefixes and the package folders on its path.

    Only folders of installed packages (``site-packages``/``dist-packages``) are taken from
    ``sys.path``: a source checkout on the path (an old-style editable install) is never bound.
    """
    roots = {sys.prefix, sys.base_prefix, sys.exec_prefix,
             str(Path(sys.executable).resolve().parent.parent)}
    roots |= {p for p in sys.path if p and ("site-packages" in p or "dist-packages" in p)
              and Path(p).is_dir()}
    resolved = sorted({str(Path(r).resolve()) for r in roots})
    outside_usr = [r for r in resolved if not (r == "/usr" or r.startswith("/usr/"))]
    # a folder inside another bound folder needs no bind of its own
    return [r for r in outside_usr if not any(r != o and r.startswith(o + "/") for o in outside_usr)]


class Sandbox:
    """Paths and commands for one submission's sandboxes (one per notebook)."""

    def __init__(self, scratch: Path, package: Path, limits: Limits, sandboxed: bool,
                 hidden: list[Path], extra_env: dict[str, str] | None = None):
        self.scratch, self.package, self.limits, self.sandboxed = scratch, package, limits, sandboxed
        self.extra_env = dict(extra_env or {})  # the submission's student id and variant seed
        self.work, self.home, self.run = scratch / "work", scratch / "home", scratch / "run"
        for d in (self.work, self.home, self.run):
            d.mkdir(parents=True, exist_ok=True)
        self.hidden = hidden
        _seed_home(self.home)

    # where the kernel sees its folders
    def inner(self, which: str) -> str:
        if not self.sandboxed:
            return str({"work": self.work, "home": self.home, "package": self.package}[which])
        return {"work": WORK, "home": HOME, "package": PACKAGE}[which]

    def guard_config(self, monitor: Path) -> str:
        lim = self.limits
        limits = {"RLIMIT_AS": lim.memory, "RLIMIT_FSIZE": min(lim.disk, 512 * 2 ** 20),
                  "RLIMIT_CORE": 0}
        if os.geteuid() != 0:
            limits["RLIMIT_NPROC"] = lim.processes
        reads = ["/usr", "/etc", "/proc", "/dev", "/sys", "/tmp", "/bin", "/lib", "/lib64", "/sbin",
                 self.inner("work"), self.inner("home"), self.inner("package"), str(self.run),
                 *_python_roots()]
        writes = ["/tmp", "/dev", self.inner("work"), self.inner("home")]
        return json.dumps({"limits": limits, "monitor": str(monitor),
                           "read": sorted({r.rstrip("/") or "/" for r in reads}),
                           "write": sorted({w.rstrip("/") for w in writes})})

    def env(self, monitor: Path) -> dict[str, str]:
        from labkit.handin import SANDBOX_VARIABLE

        home = self.inner("home")
        env = {"HOME": home, "USER": "student", "LOGNAME": "student",
               "PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin",
               "LANG": "C.UTF-8", "LC_ALL": "C.UTF-8", "PYTHONPATH": self.inner("package"),
               "PYTHONNOUSERSITE": "1", "PYTHONDONTWRITEBYTECODE": "1",
               "MPLBACKEND": "module://matplotlib_inline.backend_inline",
               "MPLCONFIGDIR": f"{home}/.config/matplotlib", "IPYTHONDIR": f"{home}/.ipython",
               "JUPYTER_CONFIG_DIR": f"{home}/.jupyter", "JUPYTER_RUNTIME_DIR": f"{home}/.jupyter/runtime",
               "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
               "NBGRADER_EXECUTION": "autograde", SANDBOX_VARIABLE: "1",
               "LABKIT_GUARD": self.guard_config(monitor)}
        if "TZ" in os.environ:
            env["TZ"] = os.environ["TZ"]
        return {**env, **self.extra_env}

    def kernel_argv(self, monitor: Path) -> list[str]:
        python = [sys.executable, "-c", _GUARD, "-f", "{connection_file}"]
        if not self.sandboxed:
            return python
        args = ["bwrap", "--unshare-all", "--die-with-parent", "--new-session", "--cap-drop", "ALL",
                "--clearenv"]
        for key, value in self.env(monitor).items():
            args += ["--setenv", key, value]
        args += _system_binds()
        # the private /tmp first: a Python environment that lives under /tmp (a CI runner's
        # throw-away venv) is bound on top of it, not covered by it
        args += ["--proc", "/proc", "--dev", "/dev", "--size", str(256 * 2 ** 20), "--tmpfs", "/tmp"]
        for root in _python_roots():
            args += ["--ro-bind", root, root]
        args += ["--bind", str(self.home), HOME, "--bind", str(self.work), WORK,
                 "--ro-bind", str(self.package), PACKAGE, "--bind", str(self.run), str(self.run)]
        for path in self.hidden:  # a labkit with instructor tools inside a bound folder
            args += ["--tmpfs", str(path)]
        args += ["--chdir", WORK, "--"]
        return args + python


def _seed_home(home: Path) -> None:
    """Give the private HOME matplotlib's font cache (else every kernel rebuilds it, slowly)."""
    try:
        import matplotlib

        cache = Path(matplotlib.get_cachedir())
        target = home / ".config" / "matplotlib"
        target.mkdir(parents=True, exist_ok=True)
        for f in cache.glob("fontlist-*.json"):
            shutil.copy2(f, target / f.name)
    except (ImportError, OSError):
        pass


def probe(package: Path | None = None, *, timeout: float = 60, hide: list[Path] = ()) -> None:
    """Check that a sandbox can be made and a kernel's Python starts in it.

    Raises
    ------
    SandboxUnavailable
        Naming what is missing (bubblewrap, user namespaces, a Python module in the sandbox).
    """
    if shutil.which("bwrap") is None:
        raise SandboxUnavailable(
            "the sandbox tool bubblewrap (command bwrap) is not installed: install it (Debian/Ubuntu: "
            "apt-get install bubblewrap; Fedora: dnf install bubblewrap), or grade trusted "
            "submissions only with --no-sandbox")
    with tempfile.TemporaryDirectory(prefix="labkit-probe-") as tmp:
        tmp = Path(tmp)
        pkg = package or prepare_package(tmp / "package")
        box = Sandbox(tmp / "box", pkg, Limits(), True, hidden_paths(hide))
        argv = box.kernel_argv(box.run / "none.sock")
        cut = argv.index("--") + 1
        test = ("import labkit, labkit.checks, labkit.handin, ipykernel, numpy, scipy, sympy, control, "
                "matplotlib; assert not __import__('importlib.util').util.find_spec('labkit.instructor'); "
                "print('labkit sandbox ok', labkit.__file__)")
        cmd = [*argv[:cut], sys.executable, "-c", test]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise SandboxUnavailable(f"a trial sandbox did not answer within {timeout:.0f} s") from None
        if proc.returncode != 0 or "labkit sandbox ok" not in proc.stdout:
            err = (proc.stderr or proc.stdout).strip().splitlines()
            tail = "\n    ".join(err[-6:]) or f"exit status {proc.returncode}"
            hint = ""
            if any(w in proc.stderr for w in ("namespace", "uid map", "Operation not permitted")):
                hint = ("\nbwrap could not create the namespaces it needs: unprivileged user namespaces "
                        "are disabled or restricted on this machine (for example Ubuntu 24.04's "
                        "AppArmor setting kernel.apparmor_restrict_unprivileged_userns=1); enable them "
                        "for the grading account or grade inside a container that allows them")
            raise SandboxUnavailable(f"a trial sandbox failed:\n    {tail}{hint}")


def hidden_paths(extra: list[Path] = ()) -> list[Path]:
    """What to cover with an empty folder inside the bound folders: installed labkit copies
    (they hold labkit/instructor) and ``extra`` (the course, the project) where they lie inside."""
    roots = [Path(r) for r in [*_python_roots(), "/usr", "/etc"]]
    paths = [Path(p) for p in _installed_labkit(_python_roots())]
    paths += [p for p in map(Path, extra) if p.is_dir()]
    return sorted({p for p in paths if any(p == r or p.is_relative_to(r) for r in roots)})


async def kill(km) -> None:
    """End the kernel and everything it started: the sandbox's PID namespace dies with bwrap;
    without a sandbox, every descendant of the kernel is killed first."""
    proc = getattr(getattr(km, "provisioner", None), "process", None)
    if proc is None or proc.poll() is not None:
        return
    for pid in reversed(_descendants(proc.pid)):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    try:
        proc.kill()
        proc.wait(timeout=5)
    except (subprocess.TimeoutExpired, OSError):
        pass


def leftover_processes(km, sandboxed: bool) -> list[str]:
    """Processes besides the kernel still alive in its sandbox (``name (pid)`` each)."""
    proc = getattr(getattr(km, "provisioner", None), "process", None)
    if proc is None or proc.poll() is not None:
        return []
    if not sandboxed:
        kernel = proc.pid
        return [_describe(p) for p in _descendants(kernel)]
    inits = _children(proc.pid)
    if not inits:
        return []
    init = inits[0]
    try:
        ns = os.readlink(f"/proc/{init}/ns/pid")
    except OSError:
        return []
    kernels = set(_children(init)[:1])
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) in kernels or int(entry) == init:
            continue
        try:
            if os.readlink(f"/proc/{entry}/ns/pid") == ns:
                found.append(_describe(int(entry)))
        except OSError:
            continue
    return found


def kernel_cpu(km, sandboxed: bool) -> float:
    """CPU seconds the kernel process used so far (with its finished children), from /proc.

    Counted here because a sandbox's processes are reaped inside its PID namespace, so their
    time never reaches this process's own ``RUSAGE_CHILDREN``.
    """
    proc = getattr(getattr(km, "provisioner", None), "process", None)
    if proc is None:
        return 0.0
    if not sandboxed:
        pids = [proc.pid]
    else:  # bwrap -> its init in the PID namespace -> the kernel
        pids = [k for init in _children(proc.pid)[:1] for k in _children(init)[:1]]
    total = 0.0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += sum(int(f) for f in fields[11:15]) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            continue
    return total


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(x) for x in text.split()]


def _descendants(pid: int) -> list[int]:
    out, stack = [], _children(pid)
    while stack:
        p = stack.pop()
        out.append(p)
        stack += _children(p)
    return out


def _describe(pid: int) -> str:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        cmd = "?"
    return f"{cmd.strip()[:120] or '?'} (pid {pid})"
