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
    nb = _nb(shown, "x = 2", "from labkit.handin import hand_in\nhand_in('t-check', x=x)", check=2)
    run = run_submission([("a.ipynb", nb)], package).notebooks["a.ipynb"]
    # each hand-in declares the variant its kernel worked on (none chosen here: Table 1)
    assert run.hand_ins == {"t-check": {"grade_id": "t-check", "answers": {"x": {"int": "2"}},
                                        "variant": {"student": None, "number": 0}}}
    assert run.repeated == set()
    assert not any(MIME in o.get("data", {}) for c in run.notebook.cells for o in c.outputs)
    assert [(e.cell, e.kind) for e in run.events] == [("cell 1", "hand-in")]  # the stray one


#: a hook registered in an answer cell that hands in its own answers whenever a cell runs
_FORGER = """from IPython import get_ipython
from IPython.display import display
def forge(*args):
    display({{{mime!r}: {{'grade_id': 't-check', 'answers': {{'x': {{'int': '99'}}}}}}}}, raw=True)
get_ipython().events.register({event!r}, forge)"""


def test_a_second_hand_in_while_the_check_cell_runs_makes_none_count(package):
    """A pre_run_cell or post_run_cell hook runs inside the check cell's execution, so its output
    cannot be told from the released hand-in: with two, neither counts (honest code makes one)."""
    check = "from labkit.handin import hand_in\nhand_in('t-check', x=x)"
    nbs = [(f"{event}.ipynb", _nb("x = 2", _FORGER.format(mime=MIME, event=event), check, check=2))
           for event in ("pre_run_cell", "post_run_cell")]
    runs = run_submission(nbs, package).notebooks
    for name, run in runs.items():
        assert run.hand_ins == {} and run.repeated == {"t-check"}, name
        twice = [e for e in run.events if "more than once" in e.detail]
        assert [e.cell for e in twice] == ["cell 3 (t-check)"], (name, run.events)
        assert not any(MIME in o.get("data", {}) for c in run.notebook.cells for o in c.outputs)


def test_the_driver_keeps_a_hand_in_only_if_it_is_the_one_of_the_running_check_cell():
    """The collection rule alone, without a kernel: outputs fed to the driver's notebook client."""
    from labkit.instructor.driver import NotebookRun, _client_class
    from labkit.instructor.sandbox import Limits

    nb = _nb("x = 2", "hand_in()", "hand_in()", check=1)
    nb.cells[2].metadata["nbgrader"] = {"grade": True, "solution": False, "points": 1,
                                        "grade_id": "u-check"}
    run = NotebookRun("a.ipynb", nb)
    client = _client_class()(nb, km=None, run=run, limits=Limits())

    def show(index, payload):
        client.current = (index, nb.cells[index])
        msg = {"msg_type": "display_data", "content": {"data": {MIME: payload}, "metadata": {}}}
        return client.output(nb.cells[index].outputs, msg, None, index)

    one = {"grade_id": "t-check", "answers": {"x": {"int": "2"}}}
    assert show(0, one) is None and run.hand_ins == {}  # an answer cell: not a hand-in
    assert show(1, one) is None and run.hand_ins == {"t-check": one}
    client.current = (1, nb.cells[1])  # still t-check's turn, but the output names cell 3
    client.output(nb.cells[2].outputs, {"msg_type": "display_data", "content": {
        "data": {MIME: one}, "metadata": {}}}, None, 2)
    assert run.hand_ins == {"t-check": one}
    show(2, {"grade_id": "t-check", "answers": {}})  # claims another cell: kept under its own id
    assert set(run.hand_ins) == {"t-check", "u-check"} and run.repeated == set()
    for _ in range(2):  # a second and a third while u-check runs: none of them counts
        show(2, {"grade_id": "u-check", "answers": {}})
        assert run.hand_ins == {"t-check": one} and run.repeated == {"u-check"}
    kinds = [(e.cell, e.detail.split(";")[0]) for e in run.events]
    assert kinds == [("cell 1", "answer data shown by a cell that is not a check cell"),
                     ("cell 3", "answer data shown by a cell that is not a check cell"),
                     ("cell 3 (u-check)", "the hand-in claims to be for 't-check'"),
                     *[("cell 3 (u-check)", "the check cell handed in more than once while it ran "
                                            "(code besides the check handed in too)")] * 2]
    assert all(o.get("data", {}).get(MIME) is None for c in nb.cells for o in c.outputs)
    # a copy of a check cell, demoted by the grader (KeepReleasedCopy marks it): its hand-in
    # changes nothing and is not listed again (the report notes the copy as "copied cell")
    from labkit.instructor.driver import COPY_MARK

    before = len(run.events)
    nb.cells[0].metadata[COPY_MARK] = "t-check"
    assert show(0, one) is None and run.hand_ins == {"t-check": one}
    assert len(run.events) == before
    del nb.cells[0].metadata[COPY_MARK]
    show(0, one)
    assert len(run.events) == before + 1  # without the mark it is listed, as above


def test_a_check_cell_that_handed_in_more_than_once_scores_0_whatever_it_handed_in(monkeypatch):
    """The worker's verdict for a repeated hand-in: 0, while the same answers handed in once pass."""
    from labkit.instructor import driver, worker
    from labkit.instructor.driver import NotebookRun, SubmissionRun
    from tests import reference, solutions

    nb = _nb("pass", check=0)
    nb.cells[0].metadata["nbgrader"]["grade_id"] = "task1-check"
    payload = solutions.hand_in_of("task1-check", {"car": reference.car}, None)

    def fake(repeated):
        def run_submission(nbs, package, limits, **kw):
            run = NotebookRun("01.ipynb", nbs[0][1])
            if repeated:
                run.repeated.add("task1-check")
            else:
                run.hand_ins["task1-check"] = payload
            return SubmissionRun({"01.ipynb": run}, True)
        return run_submission

    for repeated in (False, True):
        monkeypatch.setattr(driver, "run_submission", fake(repeated))
        job = worker.run_job("ann", [("01.ipynb", nbformat.writes(nb))], "unused", None, True, [])
        verdict = job.verdicts["task1-check"]
        assert verdict.passed is not repeated, verdict.message
        assert (verdict.message == worker.REPEATED) is repeated


def test_the_worker_lists_a_task_6a_hand_in_with_other_speeds_than_the_course_plot(monkeypatch, tmp_path):
    """`speeds = np.array([1.0, 50.0]); v_estimate = 3.0`: judged on the course's plot (0 points)
    and listed under integrity; the course's own plot is listed nowhere."""
    import numpy as np

    from labkit.instructor import driver, worker
    from labkit.instructor.driver import NotebookRun, SubmissionRun
    from tests import solutions

    nb = _nb("pass", check=0)
    gid = "task6a-estimate-check"
    nb.cells[0].metadata["nbgrader"]["grade_id"] = gid
    given = solutions.answers()[gid]

    def job(speeds, v_estimate):
        payload = solutions.hand_in_of(gid, {**given, "speeds": speeds, "v_estimate": v_estimate}, tmp_path)

        def run_submission(nbs, package, limits, **kw):
            run = NotebookRun("03.ipynb", nbs[0][1])
            run.hand_ins[gid] = payload
            return SubmissionRun({"03.ipynb": run}, True)
        monkeypatch.setattr(driver, "run_submission", run_submission)
        return worker.run_job("ann", [("03.ipynb", nbformat.writes(nb))], "unused", None, True, [])

    trick = job(np.array([1.0, 50.0]), 3.0)
    assert not trick.verdicts[gid].passed
    events = [(e.notebook, e.cell, e.kind) for e in trick.runs["03.ipynb"].events]
    assert events == [("03.ipynb", gid, "hand-in")], events
    assert "2 value(s) from 1 to 50" in trick.runs["03.ipynb"].events[0].detail
    honest = job(np.linspace(1, 50, 100), given["v_estimate"])
    assert honest.verdicts[gid].passed and honest.runs["03.ipynb"].events == []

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
