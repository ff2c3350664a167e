"""``grade COURSE --scheduler ADDRESS``: each submission's sandbox run and judging on a Dask cluster.

The grading process on the instructor's machine keeps everything that writes: the gradebook, the
state file, the records, feedback and reports (:mod:`labkit.instructor.grade`).  Only the work of
:func:`labkit.instructor.worker.run_job` goes to the cluster (``dask.distributed``), as data: the
sanitised notebooks, the limits, the variant seed, and the student release's package as a zip
(scattered once to every worker, unpacked once per worker process into a private scratch folder).
No shared file system is assumed.

On a worker, each task runs :func:`~labkit.instructor.worker.run_job` in a fresh child process of
its own (:func:`_child_main`), exactly as a local ``--jobs`` worker process does: the verdicts'
time limits are signals, which only a main thread gets, and the child keeps a crash of one
submission's run away from the worker.  The task returns the pickled
:class:`~labkit.instructor.worker.Job`; a task that fails (the child dies, the worker is lost) is
that student's failure (:class:`TaskFailed`): not recorded, graded again by the next run.

Before any work is sent, :meth:`Cluster.check` runs on every worker (``client.run``): the worker's
labkit and the libraries the verdicts depend on must be the grading machine's own, and (unless
``--no-sandbox``) :func:`labkit.instructor.sandbox.probe` must pass there; a refusal names each
worker's address with the reason.

Nothing here imports dask until a :class:`Cluster` is made.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import os
import pickle
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from . import InstructorError

__all__ = ["Cluster", "TaskFailed", "CONNECT_SECONDS", "stack", "labkit_digest", "check_worker"]

#: seconds to wait for the scheduler to answer, and for its first worker
CONNECT_SECONDS = 30.0
#: what the verdicts and the sandbox's kernels depend on: the same versions on every worker
STACK = ("numpy", "scipy", "sympy", "control", "matplotlib", "ipykernel", "nbformat", "nbclient")
_REACH = ("check that the scheduler runs there (`dask scheduler`, or the scheduler_address of your "
          "SLURMCluster / KubeCluster / Gateway cluster), that the address and port are right "
          "(tcp://HOST:8786) and that this machine can reach it (firewall, VPN, an SSH tunnel)")


@dataclasses.dataclass(frozen=True)
class TaskFailed:
    """A submission whose task did not come back with a result (not the student's doing)."""

    student: str
    reason: str


def labkit_digest() -> str:
    """SHA-256 of this process's labkit (its .py and .json files, by relative path)."""
    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in sorted(p for p in package.rglob("*") if p.is_file() and p.suffix in {".py", ".json"}
                       and "__pycache__" not in p.parts):
        name = str(path.relative_to(package)).encode()
        digest.update(name + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def stack() -> dict[str, str]:
    """Python's version and the versions of :data:`STACK` in this process."""
    from importlib.metadata import PackageNotFoundError, version

    found = {"python": ".".join(map(str, sys.version_info[:3]))}
    for name in STACK:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = "missing"
    return found


# -- on a worker ------------------------------------------------------------------------------------

_PACKAGES: dict[str, Path] = {}     # package digest -> its unpacked folder, in this worker process
_PROBED: dict[str, str] = {}        # package digest -> "" (the sandbox works) or why it does not


def _unpacked(digest: str, data: bytes) -> Path:
    """The package zip ``data`` unpacked once per worker process, in a private scratch folder."""
    folder = _PACKAGES.get(digest)
    if folder is not None and folder.is_dir():
        return folder
    if hashlib.sha256(data).hexdigest() != digest:
        raise InstructorError("the release package reached this worker damaged (its SHA-256 differs)")
    base = Path(tempfile.mkdtemp(prefix="labkit-worker-"))   # mode 0700: this account's only
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        archive.extractall(base / "package")
    _PACKAGES[digest] = base / "package"
    import atexit
    import shutil

    atexit.register(shutil.rmtree, base, True)
    return base / "package"


def _hide() -> list[str]:
    """The worker's own labkit checkout (instructor tools), hidden inside bound folders."""
    from . import project_root

    try:
        return [str(project_root())]
    except InstructorError:
        return []


def _probe(digest: str, package: Path) -> str:
    """"" when a sandbox starts on this worker with ``package``, else why not (cached)."""
    if digest not in _PROBED:
        from .sandbox import probe

        try:
            probe(package, hide=[Path(h) for h in _hide()])
            _PROBED[digest] = ""
        except InstructorError as exc:
            _PROBED[digest] = str(exc)
    return _PROBED[digest]


def check_worker(digest: str, data: bytes, sandboxed: bool) -> dict:
    """Run on each worker (``client.run``): its labkit, its libraries, and whether a sandbox starts
    there with the release package; never raises (a problem is its ``"problem"``)."""
    import socket

    out = {"host": socket.gethostname(), "labkit": "", "labkit_at": "", "stack": {}, "problem": ""}
    try:
        out["labkit"], out["stack"] = labkit_digest(), stack()
        out["labkit_at"] = str(Path(__file__).resolve().parent.parent)
        package = _unpacked(digest, data)
        if sandboxed:
            out["problem"] = _probe(digest, package)
    except Exception as exc:  # noqa: BLE001 - reported by address, never a traceback
        out["problem"] = f"{type(exc).__name__}: {exc}"
    return out


def _task(student: str, notebooks: list, data: bytes, digest: str, limits, sandboxed: bool,
          hide: list[str], seed: str | None) -> bytes:
    """One submission on a worker: run_job in a child process; the pickled Job it returned."""
    import shutil

    try:
        from distributed import get_worker

        where = get_worker().address
    except (ImportError, ValueError):
        where = "this worker"
    package = _unpacked(digest, data)
    if sandboxed:   # a worker that joined after the check (an adaptive cluster) is checked now
        problem = _probe(digest, package)
        if problem:
            raise InstructorError(f"worker {where} cannot run a sandbox: {problem}")
    scratch = Path(tempfile.mkdtemp(prefix="labkit-task-"))
    try:
        args, result = scratch / "args.pickle", scratch / "job.pickle"
        args.write_bytes(pickle.dumps((student, notebooks, str(package), limits, sandboxed,
                                       [*hide, *_hide()], seed)))
        here = str(Path(__file__).resolve().parent.parent.parent)   # this labkit, in the child too
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [here, *filter(None, [os.environ.get("PYTHONPATH")])]))
        code = "from labkit.instructor.cluster import _child_main; _child_main()"
        allowed = limits.submission + 2 * limits.judge + 300
        proc = subprocess.Popen([sys.executable, "-c", code, str(args), str(result)], cwd=scratch,
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                start_new_session=True)
        try:
            _, err = proc.communicate(timeout=allowed)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.communicate()
            raise RuntimeError(f"on worker {where}: no result within {allowed:.0f} s (the "
                               "submission's own limits should have ended it first)") from None
        if proc.returncode != 0 or not result.is_file():
            tail = " | ".join(err.decode(errors="replace").strip().splitlines()[-4:])
            raise RuntimeError(f"on worker {where}: the grading process ended with exit status "
                               f"{proc.returncode}" + (f" ({tail})" if tail else ""))
        return result.read_bytes()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _child_main() -> None:
    """The child process of :func:`_task`: ``run_job`` in its main thread, the Job pickled."""
    from .sandbox import Limits  # noqa: F401 - the pickled limits' class
    from .worker import run_job

    args, result = Path(sys.argv[1]), Path(sys.argv[2])
    student, notebooks, package, limits, sandboxed, hide, seed = pickle.loads(args.read_bytes())
    job = run_job(student, notebooks, package, limits, sandboxed, hide, seed)
    tmp = result.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(job))
    os.replace(tmp, result)


# -- on the grading machine -----------------------------------------------------------------------

class Cluster:
    """A connection to a Dask scheduler for one grading run.

    ``address``: the scheduler's address (``tcp://HOST:8786``) or a scheduler file (the JSON that
    ``dask scheduler --scheduler-file`` writes).  Raises :class:`InstructorError` when distributed
    is not installed, the scheduler does not answer within ``timeout`` seconds, or it has no
    worker by then.
    """

    def __init__(self, address: str, timeout: float = CONNECT_SECONDS):
        try:
            from distributed import Client
        except ImportError:
            raise InstructorError(
                "--scheduler needs Dask's distributed, which is not installed here: pip install "
                "-c constraints.txt -e '.[instructor]' (the same labkit and libraries on every "
                "worker)") from None
        self.address, self.timeout = str(address), float(timeout)
        where = ({"scheduler_file": self.address} if Path(self.address).is_file()
                 else {"address": self.address})
        self.client = Client.__new__(Client)   # kept: a failed start is closed here, quietly
        try:
            try:
                self.client.__init__(**where, timeout=self.timeout, set_as_default=False)
            except BaseException:
                self._abandon()
                raise
        except (OSError, TimeoutError) as exc:
            raise InstructorError(f"--scheduler {self.address}: no Dask scheduler answered within "
                                  f"{self.timeout:g} s ({_short(exc)}): {_REACH}") from None
        except (ValueError, TypeError, KeyError) as exc:
            raise InstructorError(f"--scheduler {self.address}: not a Dask scheduler address "
                                  f"({_short(exc)}); give it as tcp://HOST:PORT (the port is 8786 "
                                  "unless the scheduler was started with another) or as the path "
                                  "of a scheduler file") from None
        try:
            self.client.wait_for_workers(1, timeout=self.timeout)
        except (TimeoutError, OSError):
            self.close()
            raise InstructorError(f"--scheduler {self.address}: the scheduler has no worker after "
                                  f"{self.timeout:g} s: start workers (`dask worker "
                                  f"{self.address}`, or scale your SLURMCluster / KubeCluster) "
                                  "and run the same command again") from None
        self._data = self._future = self._digest = None

    @property
    def threads(self) -> int:
        """Tasks the cluster's workers run at once (their threads together)."""
        return max(1, sum(self.client.nthreads().values()))

    @property
    def workers(self) -> list[str]:
        return sorted(self.client.nthreads())

    def check(self, package: Path, sandboxed: bool) -> None:
        """Ship the release package to every worker and check each one (see the module's text);
        refuse, naming every worker that cannot grade and why."""
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(p for p in package.rglob("*") if p.is_file()):
                archive.write(path, str(path.relative_to(package)))
        self._data = buffer.getvalue()
        self._digest = hashlib.sha256(self._data).hexdigest()
        try:
            found = self.client.run(check_worker, self._digest, self._data, sandboxed, on_error="return")
        except (OSError, TimeoutError) as exc:
            raise InstructorError(f"--scheduler {self.address}: the workers could not be checked "
                                  f"({_short(exc)}): {_REACH}") from None
        mine, versions = labkit_digest(), stack()
        bad = []
        for address, info in sorted(found.items()):
            if isinstance(info, BaseException):
                bad.append(f"{address}: the check itself failed ({_short(info)})")
            elif info["problem"]:
                bad.append(f"{address} (host {info['host']}) cannot run a sandbox: {info['problem']}")
            elif info["labkit"] != mine:
                bad.append(f"{address} (host {info['host']}) runs another labkit (at {info['labkit_at']}) "
                           "than this grader: its verdicts could differ; install this same labkit there")
            elif info["stack"] != versions:
                differ = ", ".join(f"{k} {info['stack'].get(k, 'missing')} (here {v})"
                                   for k, v in versions.items() if info["stack"].get(k) != v)
                bad.append(f"{address} (host {info['host']}) has other versions: {differ}; install "
                           "with the same constraints.txt there")
        if not found:
            bad.append("no worker is connected any more")
        if bad:
            raise InstructorError(
                f"--scheduler {self.address}: {len(bad)} of {len(found)} worker(s) cannot grade, so "
                "nothing was sent:\n  " + "\n  ".join(bad) + "\nfix or remove these workers (every "
                "worker needs bubblewrap, unprivileged user namespaces, and the same labkit and "
                "libraries as this machine) and run the same command again")
        self._future = self.client.scatter(self._data, broadcast=True, hash=True)

    def run(self, work, limits, sandboxed: bool, hide: list[str], bar, seed: str | None = None):
        """Send each ``(student, notebooks)`` of ``work`` as one task; yield a
        :class:`~labkit.instructor.worker.Job` or a :class:`TaskFailed` as each one ends."""
        from distributed import as_completed

        from .worker import Job

        if self._future is None:
            raise RuntimeError("Cluster.check must run before Cluster.run")
        futures = {}
        for student, nbs in work:
            future = self.client.submit(_task, student, nbs, self._future, self._digest, limits,
                                        sandboxed, hide, seed, pure=False,
                                        key=f"labkit-grade-{hashlib.sha256(student.encode()).hexdigest()[:16]}"
                                            f"-{os.urandom(4).hex()}")
            futures[future] = student
        waiting = [s for s, _ in work]
        at_once = self.threads
        for student in waiting[:at_once]:
            bar.started(student)
        del waiting[:at_once]
        for future in as_completed(list(futures), loop=self.client.loop):
            student = futures.pop(future)
            if waiting:
                bar.started(waiting.pop(0))
            try:
                job = pickle.loads(future.result())
                if not isinstance(job, Job) or job.student != student:
                    raise RuntimeError(f"the result is not this student's ({type(job).__name__})")
            except Exception as exc:  # noqa: BLE001 - one task's failure is that student's only
                yield TaskFailed(student, f"its grading task on the cluster failed ({_short(exc)}); "
                                          f"{student} stays to be graded by the next run")
            else:
                yield job
            future.release()

    def _abandon(self) -> None:
        """Close a client whose start failed, without Dask's warnings at exit."""
        try:
            self.client.close(timeout=1)
        except Exception:  # noqa: BLE001, S110 - nothing to close, or a loop that is gone
            pass
        self.client.status = "closed"

    def close(self) -> None:
        try:
            self.client.close()
        except Exception:  # noqa: BLE001, S110 - closing a lost connection
            pass


def _short(exc: BaseException) -> str:
    text = str(exc).strip().replace("\n", " ") or type(exc).__name__
    return text if len(text) <= 400 else text[:397] + "..."
