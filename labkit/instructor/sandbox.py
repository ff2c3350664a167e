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
kernel process runs under resource limits its children inherit (address space, file size, core
dumps; processes where the grader is not root).  The sandbox as a whole is bounded from outside
by the driver's :class:`Watcher`: the memory all its processes hold together and their number;
at either limit the whole sandbox is stopped.  ``/dev`` is read-only with a small ``/dev/shm``
and, where bwrap can, the sandbox cannot make user namespaces of its own (both are memory, files
in tmpfs, that no process's RSS shows).

Integrity: before the kernel starts, a small guard in the kernel process (:data:`_GUARD`)
installs a Python audit hook that reports, over a socket to the driver, each attempt to read or
write outside the sandbox's own folders, to use the network, and to start or signal processes.
The sandbox refuses the attempt either way (there is nothing outside to read, nothing writable,
no network); the reports only say what was tried.  They come from inside the student's process,
so a determined student can silence them after the first one — what cannot be silenced is the
refusal itself.  The hook returns at once for the events it does not watch and for reads of
paths in normal form inside the folders a kernel may read (most of an import's events), so it
costs an import almost nothing; every other attempt takes the full check.  Processes still
alive when a notebook ends are found from ``/proc`` by the driver (:func:`leftover_processes`),
then killed with the sandbox.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from . import InstructorError

__all__ = ["Limits", "Sandbox", "SandboxUnavailable", "probe", "prepare_package", "hidden_paths",
           "leftover_processes", "kernel_cpu", "kill", "Watcher", "bounds", "WATCH_PERIOD", "HOME", "WORK",
           "PACKAGE"]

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
        Address space of each process in the sandbox [bytes] (RLIMIT_AS: the first line; a
        process that asks for more gets MemoryError).
    sandbox_memory : int
        Memory all the sandbox's processes may hold together [bytes]: their anonymous and shared
        resident memory (RssAnon + RssShmem, checked by PSS), watched by the driver
        (:class:`Watcher`); beyond it the whole sandbox is stopped.
    disk : int
        Bytes the working folder and HOME may hold together.
    output : int
        Bytes of cell output kept per notebook (the rest is dropped, with a note).
    processes : int
        Processes the sandbox may hold at once, the kernel included: watched by the driver for the
        sandbox as a whole (beyond it the sandbox is stopped), and also RLIMIT_NPROC where the
        grader is not root.
    judge : float
        Seconds of the grader's own CPU time that the verdicts on one submission's answers may
        take together (:func:`labkit.instructor.worker.judge_all`; ``grade --judge-seconds``):
        the cells left when it is spent score 0.  Not the sandbox's: the grader's process.
    """

    cell: int = 60
    notebook: int = 600
    submission: int = 1800
    memory: int = 4 * 2 ** 30
    sandbox_memory: int = 4 * 2 ** 30
    disk: int = 2 ** 30
    output: int = 20 * 2 ** 20
    processes: int = 256
    judge: float = 120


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
    reads, writes, sent = tuple(cfg["read"]), tuple(cfg["write"]), {}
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
        # capped per kind, so a flood of one kind never silences another; the driver keeps
        # fewer still and counts the rest
        if sock is None or sent.get(kind, 0) >= 1000:
            return
        sent[kind] = sent.get(kind, 0) + 1
        try:
            sock.sendall((json.dumps({"kind": kind, "event": event,
                                      "detail": str(detail)[:300]}) + "\n").encode())
        except Exception:
            pass
    # the fast path of a read: an absolute path already in normal form (no "." or ".." part, no
    # "//") that lies in a folder that may be read and is not the private /tmp is one the full
    # check below lets through without a report; anything else takes the full check
    fast = tuple(r + "/" for r in reads if r != "/tmp" and not inside(r, ("/tmp",))) + \
        tuple(r + "/" for r in bound)
    fast_exact = frozenset(r for r in reads if r != "/tmp")
    def access(event, path, write):
        if not write and type(path) is str and path[:1] == "/" and "/." not in path and \
                "//" not in path and (path.startswith(fast) or path in fast_exact):
            return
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
    WATCHED = frozenset({"open", "sqlite3.connect", "os.rename", "os.replace", "os.kill", *READS,
                         *WRITES, *COPIES, *NET, *PROC})
    def hook(event, args):
        if event not in WATCHED:  # most events (builtins.id, object.__getattr__, ...): nothing to see
            return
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
    ``labkit/instructor`` (the verdicts' data, instructor fingerprints) and with the simulation
    core stripped of comments.

    The package is compiled to bytecode here, once per class (``__pycache__`` beside each
    module, for the Python that runs the kernels): the sandbox binds it read-only and its kernels
    never write bytecode, so without this every kernel would compile labkit from source again.
    """
    import compileall

    from .release import write_package

    dest.mkdir(parents=True, exist_ok=True)
    write_package(dest, Path(__file__).resolve().parent.parent)
    if not compileall.compile_dir(dest / "labkit", quiet=1, workers=1):
        raise InstructorError(f"the sandbox's copy of labkit in {dest} could not be compiled to "
                              "bytecode (a syntax error in the package?); fix the package and grade again")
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
        args = ["bwrap", "--unshare-all", *_no_nested_userns(), "--die-with-parent", "--new-session",
                "--cap-drop", "ALL", "--clearenv"]
        for key, value in self.env(monitor).items():
            args += ["--setenv", key, value]
        args += _system_binds()
        # the private /tmp first: a Python environment that lives under /tmp (a CI runner's
        # throw-away venv) is bound on top of it, not covered by it
        # /dev is a tmpfs of half the host's memory: read-only, with a small /dev/shm of its own
        # (memory in files there is in no process's RSS, so the watcher cannot see it)
        args += ["--proc", "/proc", "--dev", "/dev", "--size", str(64 * 2 ** 20), "--tmpfs", "/dev/shm",
                 "--remount-ro", "/dev", "--size", str(256 * 2 ** 20), "--tmpfs", "/tmp"]
        for root in _python_roots():
            args += ["--ro-bind", root, root]
        args += ["--bind", str(self.home), HOME, "--bind", str(self.work), WORK,
                 "--ro-bind", str(self.package), PACKAGE, "--bind", str(self.run), str(self.run)]
        for path in self.hidden:  # a labkit with instructor tools inside a bound folder
            args += ["--tmpfs", str(path)]
        args += ["--chdir", WORK, "--"]
        return args + python


@functools.cache
def _no_nested_userns() -> tuple[str, ...]:
    """bwrap's options that keep the sandbox from making user namespaces of its own, where
    this machine's bwrap can (a nested user namespace could mount a tmpfs of any size, memory
    no process's RSS shows); none where it cannot (a setuid bwrap without user namespaces)."""
    opts = ("--unshare-user", "--disable-userns")
    try:
        ok = subprocess.run(["bwrap", *opts, "--ro-bind", "/", "/", "true"], capture_output=True,
                            timeout=30).returncode == 0
    except (OSError, subprocess.SubprocessError):
        ok = False
    return opts if ok else ()


# -- the whole sandbox bounded: the driver's watcher ---------------------------------------------

#: s between two looks at the sandbox's processes.  A process can fault in memory at roughly
#: 2–5 GB/s per core, so the sandbox can overshoot the limit by about that rate times this
#: period before it is stopped (a few hundred MB); one look costs about 0.3–1 ms for a sandbox of
#: a few processes (it walks the sandbox's own process tree, not the host's), so 0.1 s costs the
#: driver well under 1 % of a core.
WATCH_PERIOD = 0.1


def bounds(limits: Limits) -> str:
    """How the sandbox as a whole is bounded, in words (the report and the summary show it)."""
    return (f"the driver's watcher: all the sandbox's processes together at most "
            f"{limits.sandbox_memory / 2 ** 20:.0f} MB of memory (resident anonymous and shared, "
            f"RssAnon + RssShmem checked by PSS, with memfd files and System V shared memory) and "
            f"{limits.processes} processes, looked at every "
            f"{WATCH_PERIOD:g} s; each process at most {limits.memory / 2 ** 20:.0f} MB of address "
            "space (RLIMIT_AS)")


class Watcher:
    """Watches one sandbox from outside and stops it when its processes together hold more
    memory than ``limits.sandbox_memory`` or number more than ``limits.processes``.

    The sandbox's processes are the descendants of bwrap's init (PID 1 of the sandbox's PID
    namespace), found from the ``children`` list of every thread of every member: a process a
    thread started, one orphaned (re-parented to that init) and one in a nested namespace are
    all found, and a look costs what the sandbox holds, not what the host runs.  Memory is the
    sum of RssAnon + RssShmem from ``/proc/<pid>/status``: what the processes' own allocations
    hold in RAM (file-backed pages are the shared, reclaimable library and page cache and are not
    counted; address space overstates by GBs of reservations and is what RLIMIT_AS bounds per
    process).  Pages shared after a fork count in each process; so before stopping the sandbox
    the sum is checked again with PSS (``smaps_rollup``: Pss_Anon + Pss_Shmem), which shares
    them out.  Memory that is in no process's RSS is added: memfd files the processes hold open,
    and System V shared memory no process has attached (read in the sandbox's own IPC
    namespace, which the watcher's thread joins); a memfd that is also mapped counts twice.
    Files in the sandbox's tmpfs folders are bounded by their sizes instead (``/tmp``,
    ``/dev/shm``).  Stopping kills the namespace's init: the kernel then kills every process in
    it.

    ``on_stop(kind, detail)`` is called (from the watcher's thread) just before the kill, with
    kind ``"memory limit"`` or ``"process limit"``.
    """

    def __init__(self, bwrap_pid: int, limits: Limits, on_stop, period: float = WATCH_PERIOD):
        self.bwrap, self.limits, self.on_stop, self.period = bwrap_pid, limits, on_stop, period
        self.init: int | None = None
        self.pidfd: int | None = None
        self.stopped: str | None = None
        self.looks, self.peak_memory, self.peak_processes = 0, 0, 0
        self.cpu = 0.0  # s of CPU the looks took (the watcher's own cost)
        self.ipc: bool | None = None  # whether the watcher's thread is in the sandbox's IPC namespace
        self._quit = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="labkit-sandbox-watcher", daemon=True)

    def start(self) -> Watcher:
        self._thread.start()
        return self

    def close(self) -> None:
        self._quit.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=5)
        if self.pidfd is not None:
            os.close(self.pidfd)
            self.pidfd = None

    def _loop(self) -> None:
        while not self._quit.wait(self.period):
            before = time.thread_time()
            try:
                if self.look():
                    return
            except (OSError, ValueError):  # a process vanished mid-look: look again next time
                continue
            finally:
                self.cpu += time.thread_time() - before

    def _find_init(self) -> bool:
        if self.init is None:
            inits = _children(self.bwrap)
            if not inits:
                return False
            self.init = inits[0]
            try:
                self.pidfd = os.pidfd_open(self.init)
            except (AttributeError, OSError):
                self.pidfd = None
        return True

    def look(self) -> bool:
        """One look; True when the sandbox was stopped (or is gone)."""
        if not self._find_init():
            return False
        members = _tree(self.init)
        if not members:
            return True  # the sandbox has ended
        self.looks += 1
        count = len(members)
        self.peak_processes = max(self.peak_processes, count)
        if count > self.limits.processes:
            self.stop("process limit", f"the sandbox held {count} processes at once (limit "
                                       f"{self.limits.processes}); the whole sandbox was stopped")
            return True
        used = {pid: _resident(pid) for pid in members}
        # memory in no process's RSS: memfd files (by their fds) and System V segments nobody
        # has attached (read in the sandbox's IPC namespace)
        unmapped = _memfd_bytes(members) + self._sysv_unattached()
        total = sum(used.values()) + unmapped
        if total > self.limits.sandbox_memory:
            shared_out = {pid: _proportional(pid) for pid in members}
            if all(v is not None for v in shared_out.values()):
                used, total = shared_out, sum(shared_out.values()) + unmapped
        self.peak_memory = max(self.peak_memory, total)
        if total > self.limits.sandbox_memory:
            top = max([*used.values(), unmapped])
            self.stop("memory limit", f"the sandbox's {count} processes held {total / 2 ** 20:.0f} MB "
                                      f"of memory together (limit {self.limits.sandbox_memory / 2 ** 20:.0f}"
                                      f" MB; the largest {top / 2 ** 20:.0f} MB); the whole sandbox was "
                                      "stopped")
            return True
        return False

    def _sysv_unattached(self) -> int:
        """Bytes of the sandbox's System V shared memory that no process has attached (attached
        segments are in the RSS of each process attaching them).  The watcher's own thread joins
        the sandbox's IPC namespace once, to read its /proc/sysvipc/shm; 0 where it cannot."""
        if self.ipc is None:
            self.ipc = False
            try:
                import ctypes

                fd = os.open(f"/proc/{self.init}/ns/ipc", os.O_RDONLY)
                try:
                    self.ipc = ctypes.CDLL(None, use_errno=True).setns(fd, 0x08000000) == 0  # CLONE_NEWIPC
                finally:
                    os.close(fd)
            except (OSError, AttributeError):
                self.ipc = False
        if not self.ipc:
            return 0
        total = 0
        with open("/proc/sysvipc/shm", "rb") as fh:
            for line in fh.read().splitlines()[1:]:
                fields = line.split()
                if len(fields) >= 15 and fields[6] == b"0":   # nattch 0: in nobody's RSS
                    total += int(fields[14])
        return total

    def stop(self, kind: str, detail: str) -> None:
        self.stopped = kind
        try:
            self.on_stop(kind, detail)
        finally:
            self.kill()

    def kill(self) -> None:
        """SIGKILL the sandbox's init: every process of its PID namespace dies with it."""
        if self.init is None:
            return
        try:
            if self.pidfd is not None:
                signal.pidfd_send_signal(self.pidfd, signal.SIGKILL)
            elif _parent(self.init) == self.bwrap:  # not a pid reused since
                os.kill(self.init, signal.SIGKILL)
        except (OSError, AttributeError):
            pass


def _tree(root: int) -> list[int]:
    """``root`` and every descendant, through the children of each of their threads."""
    out, stack, seen = [], [root], set()
    while stack:
        pid = stack.pop()
        if pid in seen:
            continue
        try:
            tasks = os.listdir(f"/proc/{pid}/task")
        except OSError:
            continue  # gone
        seen.add(pid)
        out.append(pid)
        for tid in tasks:
            try:
                with open(f"/proc/{pid}/task/{tid}/children", "rb") as fh:
                    stack += [int(x) for x in fh.read().split()]
            except (OSError, ValueError):
                continue
    return out


def _resident(pid: int) -> int:
    """RssAnon + RssShmem of ``pid`` [bytes] (0 when it is gone)."""
    try:
        with open(f"/proc/{pid}/status", "rb") as fh:
            text = fh.read()
    except OSError:
        return 0
    total = 0
    for line in text.splitlines():
        if line.startswith((b"RssAnon:", b"RssShmem:")):
            total += int(line.split()[1]) * 1024
    return total


def _memfd_bytes(pids: list[int]) -> int:
    """Bytes held by the memfd files the processes have open (each file once)."""
    seen, total = set(), 0
    for pid in pids:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                if not os.readlink(f"/proc/{pid}/fd/{fd}").startswith("/memfd:"):
                    continue
                st = os.stat(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if (st.st_dev, st.st_ino) not in seen:
                seen.add((st.st_dev, st.st_ino))
                total += st.st_blocks * 512
    return total


def _proportional(pid: int) -> int | None:
    """Pss_Anon + Pss_Shmem of ``pid`` [bytes]; None where the kernel does not give them."""
    try:
        with open(f"/proc/{pid}/smaps_rollup", "rb") as fh:
            text = fh.read()
    except FileNotFoundError:
        return None
    except OSError:
        return 0
    found, total = False, 0
    for line in text.splitlines():
        if line.startswith((b"Pss_Anon:", b"Pss_Shmem:")):
            found, total = True, total + int(line.split()[1]) * 1024
    return total if found or not text else None


def _parent(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/stat").read_bytes().rsplit(b")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def _seed_home(home: Path) -> None:
    """Give the private HOME matplotlib's font cache (else the submission's first kernel builds
    it again, about 0.5 s of CPU)."""
    try:
        target = home / ".config" / "matplotlib"
        target.mkdir(parents=True, exist_ok=True)
        for f in _font_caches():
            shutil.copy2(f, target / f.name)
    except OSError:
        pass


@functools.cache
def _font_caches() -> tuple[Path, ...]:
    """The grader's matplotlib font cache files, built once here when there are none yet (a
    fresh account), so that no sandbox has to build its own."""
    try:
        import matplotlib

        cache = Path(matplotlib.get_cachedir())
        found = tuple(cache.glob("fontlist-*.json"))
        if not found:
            import matplotlib.font_manager  # noqa: F401 - builds and writes the cache

            found = tuple(cache.glob("fontlist-*.json"))
        return found
    except (ImportError, OSError):
        return ()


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
