"""Run a submission's notebooks, each in a fresh sandboxed kernel, driven from outside.

Only the *kernel* runs sandboxed (:mod:`labkit.instructor.sandbox`).  The notebook runner
(nbclient) stays in the grader's process, so what it observes — which cell ran, how long,
whether the kernel died or ignored the time limit, which outputs came back — is observed by
code the student never touched.  The driver enforces a per-cell, a per-notebook and a
per-submission time limit, caps the output it keeps, and watches the disk use of the working
folder; a notebook that stops early never stops the notebooks after it.

Hand-ins: an output of MIME type :data:`labkit.handin.MIME` from a check cell is the cell's
hand-in; the driver takes it out of the notebook and keeps it for the verdict, keyed by the
check cell's grade id from the sanitised notebook's metadata (not by what the payload claims).
What the driver can verify from outside the kernel is when an output arrives and how many:
nbclient passes on only the outputs of the request that executes the cell, so a hand-in counts
only if it came while that check cell ran, and only if it is the only one then.  A second
hand-in in the same run of a check cell (from a ``pre_run_cell``/``post_run_cell`` hook, a
thread, a display hook, or code that read the cell's source beforehand) cannot be told from the
released one, so none of them counts: the grade id goes to :attr:`NotebookRun.repeated`, the
check scores 0 and the report lists it under integrity — honest code hands in exactly once.  A
hand-in from any other cell is listed under integrity and ignored.  Code in the kernel can
still replace the one hand-in with its own; that gains nothing, because a verdict takes from a
hand-in only the answers, which the student could set anyway (:mod:`.verdicts`).
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from .records import GUARD_KINDS, STOPPED, Event, EventKind, RunStatus, run_status
from .sandbox import Limits, Sandbox, Watcher, bounds, hidden_paths, kernel_cpu, kill, leftover_processes

__all__ = ["Event", "NotebookRun", "SubmissionRun", "run_submission", "EventKind", "RunStatus"]

#: metadata key that :class:`~labkit.instructor.gradebook.KeepReleasedCopy` sets on the copies of
#: a check cell it demotes to ordinary cells (value: the grade id copied); their hand-ins are the
#: copy's, which the report already notes as "copied cell", so they are not listed again
COPY_MARK = "labkit_copy_of"

_PER_KIND = 50             # integrity events kept per notebook and kind (the rest are counted)
_GUARD_KINDS = GUARD_KINDS   # what the guard reports (records.GUARD_KINDS)
_GRACE = 5.0               # s the kernel gets to stop after an interrupt before it is ended


@dataclasses.dataclass
class NotebookRun:
    """One notebook as it ran in the sandbox.

    ``status`` (a :class:`~labkit.instructor.records.RunStatus`; a string assigned is turned
    into one, ValueError naming one the grader does not know):
    ``"completed"``, ``"timeout"`` (a cell ran past the cell limit and the kernel did
    not stop when interrupted), ``"kernel died"``, ``"notebook limit"``, ``"submission limit"``,
    ``"disk limit"``, ``"memory limit"`` or ``"process limit"`` (the driver stopped the whole
    sandbox) or ``"kernel did not start"``; ``cell`` the index of the cell where it stopped (None
    when completed, or when the sandbox was stopped after the last cell).  ``events`` keeps at
    most :data:`_PER_KIND` events of each kind; ``dropped`` counts the others per kind (and one
    event per such kind says how many).  ``timeouts`` lists the cells stopped by the cell limit whose
    kernel did stop (the notebook then went on).  ``hand_ins``: grade id -> payload, for each
    check cell that handed in exactly once while it ran; ``repeated``: the check cells that
    handed in more than once (none of their hand-ins counts).
    """

    name: str
    notebook: Any
    status: RunStatus = RunStatus.COMPLETED
    cell: int | None = None
    seconds: float = 0.0
    timeouts: list[int] = dataclasses.field(default_factory=list)
    hand_ins: dict[str, Any] = dataclasses.field(default_factory=dict)
    repeated: set[str] = dataclasses.field(default_factory=set)
    events: list[Event] = dataclasses.field(default_factory=list)
    detail: str = ""
    cpu: float = 0.0
    dropped: dict[str, int] = dataclasses.field(default_factory=dict)
    #: the watcher's figures: looks, CPU [s] they took, peak memory [bytes] and processes seen
    watch: dict[str, float] = dataclasses.field(default_factory=dict)
    _kept: dict[str, int] = dataclasses.field(default_factory=dict, repr=False)

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, run_status(value) if name == "status" else value)

    def note(self, cell: str, kind: str, detail: str) -> None:
        """Add an integrity event, at most :data:`_PER_KIND` of a kind (the rest are counted)."""
        if self._kept.get(kind, 0) < _PER_KIND:
            self._kept[kind] = self._kept.get(kind, 0) + 1
            self.events.append(Event(self.name, cell, kind, detail))
        else:
            self.dropped[kind] = self.dropped.get(kind, 0) + 1

    def count_dropped(self) -> None:
        """One event per kind that had more than :data:`_PER_KIND`, with the count."""
        for kind, n in sorted(self.dropped.items()):
            self.events.append(Event(self.name, "(whole notebook)", kind,
                                     f"{n} more {str(kind)!r} event(s) not listed (at most {_PER_KIND} "
                                     "of a kind are listed per notebook)"))


@dataclasses.dataclass
class SubmissionRun:
    """All notebooks of one submission, in order, whether they ran sandboxed, and how the
    sandbox as a whole was bounded (``bounded_by``, in words; empty without a sandbox)."""

    notebooks: dict[str, NotebookRun]
    sandboxed: bool
    seconds: float = 0.0
    bounded_by: str = ""


# -- running ----------------------------------------------------------------------------------------

def run_submission(notebooks: list[tuple[str, Any]], package: Path, limits: Limits | None = None, *,
                   sandboxed: bool = True, scratch: Path | None = None,
                   hide: list[Path] = (), env: dict[str, str] | None = None) -> SubmissionRun:
    """Execute ``notebooks`` (name, sanitised nbformat notebook) in order, each in a fresh kernel.

    A notebook that stops early (time limit, a dead kernel) does not stop the ones after it: they
    depend only on the files the earlier notebooks saved, which are still there.  ``env`` is
    added to the kernels' environment (the student id and variant seed of a course with
    variants).
    """
    limits = Limits() if limits is None else limits
    own = scratch is None
    scratch = Path(tempfile.mkdtemp(prefix="lkg-")) if own else scratch
    try:
        box = Sandbox(scratch, package, limits, sandboxed, hidden_paths(hide) if sandboxed else [], env)
        return asyncio.run(_run_all(box, notebooks))
    finally:
        if own:
            shutil.rmtree(scratch, ignore_errors=True)


async def _run_all(box: Sandbox, notebooks: list[tuple[str, Any]]) -> SubmissionRun:
    start = time.monotonic()
    deadline = start + box.limits.submission
    runs: dict[str, NotebookRun] = {}
    for name, nb in notebooks:
        runs[name] = await _run_notebook(box, name, nb, deadline)
    return SubmissionRun(runs, box.sandboxed, time.monotonic() - start,
                         bounds(box.limits) if box.sandboxed else "")


class _Monitor:
    """The driver's end of the guard's socket: events stamped with the cell running then."""

    def __init__(self, run: NotebookRun):
        self.run, self.cell = run, "start-up"
        self.server = None

    async def start(self, path: Path) -> None:
        path.unlink(missing_ok=True)
        self.server = await asyncio.start_unix_server(self._client, path=str(path))

    async def _client(self, reader, writer) -> None:
        try:
            while True:  # read to the end (a flood is counted, not left to block the kernel)
                try:
                    line = await reader.readline()
                except ValueError:  # a line longer than the reader's limit
                    self.add("monitor", "the sandbox monitor received a line far too long; it stopped "
                                        "reading this connection")
                    break
                if not line:
                    break
                try:
                    item = json.loads(line)
                    if self.cell == "start-up" and item["kind"] == "process":
                        continue  # the kernel's own start (platform probes), before any cell
                    kind = item["kind"] if item["kind"] in _GUARD_KINDS else "monitor"
                    self.add(kind, f"{item['event']}: {item['detail']}"[:400])
                except (ValueError, KeyError, TypeError):
                    self.add("monitor", "the sandbox monitor received something it could not read")
        except asyncio.CancelledError:
            # the run is over while a kernel still holds its end open (a slow shutdown): end
            # quietly, or asyncio prints a traceback of the cancelled task on the grader's terminal
            pass
        finally:
            writer.close()

    def add(self, kind: str, detail: str) -> None:
        self.run.note(self.cell, kind, detail)

    def close(self) -> None:
        if self.server is not None:
            self.server.close()


async def _run_notebook(box: Sandbox, name: str, nb: Any, deadline: float) -> NotebookRun:
    from jupyter_client.kernelspec import KernelSpec
    from jupyter_client.manager import AsyncKernelManager

    run = NotebookRun(name, nb)
    start = time.monotonic()
    if deadline - start <= 0:
        run.status, run.detail = "submission limit", "the submission's time limit was used up before"
        return run
    stop_at = min(deadline, start + box.limits.notebook)
    monitor = _Monitor(run)
    sock = box.run / "monitor.sock"
    await monitor.start(sock)
    km = AsyncKernelManager(transport="ipc", ip=str(box.run / "kernel"),
                            connection_file=str(box.run / "kernel.json"))
    km._kernel_spec = KernelSpec(argv=box.kernel_argv(sock), display_name="labkit sandbox",
                                 language="python", interrupt_mode="message",
                                 env={} if box.sandboxed else box.env(sock))
    client = _client_class()(nb, km=km, run=run, limits=box.limits, timeout=box.limits.cell,
                     startup_timeout=90, allow_errors=True, interrupt_on_timeout=True,
                     error_on_timeout={"ename": "CellTimeoutError", "evalue": "",
                                       "traceback": ["CellTimeoutError: the cell ran longer than "
                                                     f"{box.limits.cell} s and was interrupted"]},
                     iopub_timeout=10, raise_on_iopub_timeout=False, record_timing=False,
                     shutdown_kernel="graceful", resources={"metadata": {"path": str(box.work)}})
    watchdog = watcher = None
    try:
        log = box.run / "kernel.log"
        try:
            with open(log, "wb") as out:  # the kernel's own stdout/stderr: never the grader's terminal
                await client.async_start_new_kernel(cwd=str(box.work), env=_launch_env(box, sock),
                                                    stdout=out, stderr=out)
            await client.async_start_new_kernel_client()
        except Exception as exc:  # noqa: BLE001 - any failure to start is the set-up's
            run.status, run.detail = "kernel did not start", f"{type(exc).__name__}: {str(exc)[:300]}"
            tail = _tail(log)
            if tail:
                run.detail += f"; the kernel said: {tail}"
            return run
        watchdog = asyncio.ensure_future(_watch_disk(box, client, run))
        if box.sandboxed:
            def stopped(kind: str, detail: str) -> None:  # the watcher's thread, before the kill
                if run.status not in STOPPED:
                    run.status, run.detail = kind, detail
                monitor.add(kind, detail)
            watcher = Watcher(km.provisioner.process.pid, box.limits, stopped).start()
        await _execute_cells(client, run, monitor, stop_at, deadline)
        run.cpu = kernel_cpu(km, box.sandboxed)
        for proc in leftover_processes(km, box.sandboxed):
            monitor.cell = "end of notebook"
            monitor.add("left behind", proc)
    finally:
        if watchdog is not None:
            watchdog.cancel()
        if watcher is not None:
            watcher.close()
            run.watch = {"looks": watcher.looks, "cpu": watcher.cpu, "peak_memory": watcher.peak_memory,
                         "peak_processes": watcher.peak_processes}
        try:
            await client._async_cleanup_kernel()
        except Exception:  # noqa: BLE001 - killing a sandbox that is already gone
            pass
        await kill(km)
        monitor.close()
        sock.unlink(missing_ok=True)
        run.count_dropped()
        run.seconds = time.monotonic() - start
    return run


def _tail(path: Path, size: int = 600) -> str:
    try:
        with open(path, "rb") as fh:
            fh.seek(max(0, path.stat().st_size - size))
            return " ".join(fh.read().decode(errors="replace").split())
    except OSError:
        return ""


def _launch_env(box: Sandbox, sock: Path) -> dict[str, str]:
    """The environment the kernel's launcher gets (bwrap clears it again inside the sandbox)."""
    if box.sandboxed:
        return {"PATH": os.environ.get("PATH", "/usr/bin:/bin")}
    return box.env(sock)


async def _execute_cells(client, run: NotebookRun, monitor: _Monitor, stop_at: float,
                         deadline: float) -> None:
    import nbformat
    from nbclient.exceptions import DeadKernelError

    count = 0
    for index, cell in enumerate(run.notebook.cells):
        if cell.cell_type != "code" or not cell.source.strip():
            continue
        left = min(stop_at, deadline) - time.monotonic()
        if left <= 1:
            run.status = "submission limit" if deadline <= stop_at else "notebook limit"
            run.cell = index
            return
        client.timeout = max(1, int(min(client.limits.cell, left)))
        monitor.cell = _cell_name(cell, index)
        client.current = (index, cell)
        client.timed_out = False
        count += 1
        try:
            await client.async_execute_cell(cell, index, execution_count=count)
        except DeadKernelError:
            run.status = run.status if run.status in STOPPED else "kernel died"
            run.cell = index
            return
        if run.status in STOPPED:
            run.cell = index
            return
        if client.timed_out:
            stopped = await client.responsive(_GRACE)
            cell.outputs.append(nbformat.v4.new_output(
                "error", ename="CellTimeoutError", evalue="",
                traceback=[f"CellTimeoutError: the cell ran longer than its limit of {client.timeout} s "
                           + ("and was interrupted" if stopped else
                              "and did not stop when interrupted; the kernel was ended")]))
            if stopped:
                run.timeouts.append(index)
                continue
            run.status, run.cell = "timeout", index
            return


def _cell_name(cell, index: int) -> str:
    gid = cell.metadata.get("nbgrader", {}).get("grade_id")
    return f"cell {index + 1}" + (f" ({gid})" if gid else "")


async def _watch_disk(box: Sandbox, client, run: NotebookRun) -> None:
    while True:
        await asyncio.sleep(1.0)
        used = _disk_use([box.work, box.home, box.run], box.limits.disk)
        if used > box.limits.disk:
            run.status = "disk limit"
            run.detail = f"the notebook wrote more than {box.limits.disk // 2 ** 20} MB"
            await kill(client.km)
            return


def _disk_use(folders: list[Path], cap: int, max_entries: int = 50_000) -> int:
    total, seen, stack = 0, 0, list(folders)
    while stack and total <= cap:
        try:
            with os.scandir(stack.pop()) as entries:
                for entry in entries:
                    seen += 1
                    if seen > max_entries:
                        return cap + 1  # a folder of more files than any notebook writes
                    if entry.is_dir(follow_symlinks=False):
                        stack.append(entry.path)
                    elif entry.is_file(follow_symlinks=False):
                        total += entry.stat(follow_symlinks=False).st_size
        except OSError:
            continue
    return total


@functools.cache
def _client_class():
    from nbclient import NotebookClient

    from labkit.handin import MIME

    class _Client(NotebookClient):
        """nbclient with a capped output, hand-ins taken out, and a check after a timeout."""

        def __init__(self, nb, *, run: NotebookRun, limits: Limits, **kw):
            super().__init__(nb, **kw)
            self.run, self.limits = run, limits
            self.kept = 0
            self.dropped = False
            self.current = (None, None)
            self.timed_out = False

        def output(self, outs, msg, display_id, cell_index):
            content = msg.get("content", {})
            data = content.get("data") if isinstance(content, dict) else None
            if isinstance(data, dict) and MIME in data:
                self._hand_in(data[MIME], cell_index)
                return None
            size = _size(content)
            if self.kept + size > self.limits.output:
                if not self.dropped:
                    self.dropped = True
                    self.run.note(f"cell {cell_index + 1}", "output",
                                  f"more than {self.limits.output // 2 ** 20} MB of output; the rest "
                                  "was not kept")
                return None
            self.kept += size
            return super().output(outs, msg, display_id, cell_index)

        def _hand_in(self, payload, cell_index):
            index, cell = self.current
            gid = cell.metadata.get("nbgrader", {}).get("grade_id") if cell is not None else None
            meta = cell.metadata.get("nbgrader", {}) if cell is not None else {}
            where = f"cell {cell_index + 1}"
            if not (meta.get("grade") and not meta.get("solution")) or index != cell_index:
                copy = cell is not None and index == cell_index and COPY_MARK in cell.metadata
                if not copy:  # a copied check cell runs as an ordinary cell: noted as a copy
                    self.run.note(where, "hand-in", "answer data shown by a cell that is not a check cell")
                return
            if gid in self.run.hand_ins or gid in self.run.repeated:
                # which one the released code made cannot be told from outside: none counts
                self.run.hand_ins.pop(gid, None)
                self.run.repeated.add(gid)
                self.run.note(f"{where} ({gid})", "hand-in",
                              "the check cell handed in more than once while it ran (code besides "
                              "the check handed in too); none counts and the check scores 0")
                return
            claimed = payload.get("grade_id") if isinstance(payload, dict) else None
            if claimed != gid:
                self.run.note(f"{where} ({gid})", "hand-in",
                              f"the hand-in claims to be for {str(claimed)[:40]!r}")
            self.run.hand_ins[gid] = payload

        async def _async_handle_timeout(self, timeout, cell=None):
            self.timed_out = True
            return await super()._async_handle_timeout(timeout, cell)

        async def responsive(self, grace: float) -> bool:
            """After an interrupt: does the kernel take a new request within ``grace`` s?"""
            try:
                msg_id = self.kc.execute("", silent=True, store_history=False)
                end = time.monotonic() + grace
                while (left := end - time.monotonic()) > 0:
                    msg = await self.kc.shell_channel.get_msg(timeout=left)
                    if msg["parent_header"].get("msg_id") == msg_id:
                        return True
            except Exception:  # noqa: BLE001 - Empty (no answer) or a dead kernel
                return False
            return False

    return _Client


def _size(content: Any) -> int:
    if not isinstance(content, dict):
        return 0
    total = len(str(content.get("text", ""))) + sum(len(str(t)) for t in content.get("traceback", []))
    data = content.get("data")
    if isinstance(data, dict):
        total += sum(len(v) if isinstance(v, str) else len(json.dumps(v, default=str)) for v in data.values())
    return total
