"""labkit.instructor.driver: time, memory, disk and output limits, and hand-ins taken from check cells.

The set-up these tests share with the other sandbox tests is in tests/sandboxing.py (the
bubblewrap skip, tiny notebooks) and in conftest.py (the ``package`` fixture).
"""

from __future__ import annotations

import nbformat

from labkit.handin import MIME
from labkit.instructor.driver import run_submission
from labkit.instructor.sandbox import Limits
from tests.sandboxing import needs_bwrap
from tests.sandboxing import notebook as _nb
from tests.sandboxing import output_text as _text

pytestmark = needs_bwrap


def test_time_limits_stop_cells_and_a_stuck_kernel_without_stopping_later_notebooks(package):
    loop = _nb("import time\nwhile True: time.sleep(0.05)", "print('went on')",
               "import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nwhile True: pass",
               "print('never')")
    after = _nb("print('next notebook')")
    run = run_submission([("a.ipynb", loop), ("b.ipynb", after)], package, Limits(cell=3))
    a, b = run.notebooks["a.ipynb"], run.notebooks["b.ipynb"]
    assert a.timeouts == [0] and "went on" in _text(a.notebook.cells[1])
    assert (a.status, a.cell) == ("timeout", 2) and a.notebook.cells[3].outputs == []
    assert "CellTimeoutError" in _text(a.notebook.cells[2])
    assert b.status == "completed" and "next notebook" in _text(b.notebook.cells[0])


def test_a_dead_kernel_and_the_memory_limit(package):
    nb = _nb("x = bytearray(3 * 2**30)", "print('alive')", "import os; os._exit(3)", "print('never')")
    run = run_submission([("a.ipynb", nb), ("b.ipynb", _nb("print('next')"))], package,
                         Limits(memory=2 * 2 ** 30)).notebooks
    a = run["a.ipynb"]
    assert "MemoryError" in _text(a.notebook.cells[0]) and "alive" in _text(a.notebook.cells[1])
    assert (a.status, a.cell) == ("kernel died", 2)
    assert run["b.ipynb"].status == "completed"


def test_disk_and_output_are_bounded(package):
    disk = _nb("import time\nfor i in range(40):\n    open(f'f{i}', 'wb').write(bytes(10 * 2**20))\n"
               "    time.sleep(0.05)")
    noisy = _nb("print('x' * (4 * 2**20))", "print('after')")
    run = run_submission([("a.ipynb", disk), ("b.ipynb", noisy)], package,
                         Limits(disk=100 * 2 ** 20, output=2 ** 20)).notebooks
    assert run["a.ipynb"].status == "disk limit"
    b = run["b.ipynb"]
    assert len(nbformat.writes(b.notebook)) < 2 * 2 ** 20 and "after" in _text(b.notebook.cells[1])
    assert any(e.kind == "output" for e in b.events)


def test_hand_ins_are_taken_only_from_check_cells(package):
    shown = f"display({{{MIME!r}: {{'grade_id': 't-check', 'answers': {{}}}}}}, raw=True)"
    nb = _nb(shown, "x = 2", "from labkit.handin import hand_in\nhand_in('t-check', x=x)\n" + shown,
             check=2)
    run = run_submission([("a.ipynb", nb)], package).notebooks["a.ipynb"]
    # each hand-in declares the variant its kernel worked on (none chosen here: Table 1)
    assert run.hand_ins == {"t-check": {"grade_id": "t-check", "answers": {"x": {"int": "2"}},
                                        "variant": {"student": None, "number": 0}}}
    assert not any(MIME in o.get("data", {}) for c in run.notebook.cells for o in c.outputs)
    assert [e.kind for e in run.events] == ["hand-in", "hand-in"]  # the stray one and the second


def test_a_monitor_connection_still_open_when_the_run_ends_closes_quietly(tmp_path, caplog):
    """A kernel slow to shut down still holds its end of the monitor socket when the driver's
    event loop ends; asyncio then cancels the connection's task, which must not log a traceback
    on the grader's terminal."""
    import asyncio
    import logging

    from labkit.instructor.driver import NotebookRun, _Monitor

    async def main():
        monitor = _Monitor(NotebookRun("a.ipynb", nbformat.v4.new_notebook()))
        await monitor.start(tmp_path / "monitor.sock")
        _, writer = await asyncio.open_unix_connection(str(tmp_path / "monitor.sock"))
        writer.write(b'{"kind": "network", "event": "socket.connect", "detail": "x"}\n')
        await writer.drain()
        await asyncio.sleep(0.2)
        monitor.close()
        return monitor.run.events

    with caplog.at_level(logging.DEBUG, logger="asyncio"):
        events = asyncio.run(main())
    assert [e.kind for e in events] == ["network"]   # the connection did work
    assert [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR] == []
