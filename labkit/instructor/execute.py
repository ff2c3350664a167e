"""Run the source notebooks in order, each in a fresh kernel, and store their outputs.

``python -m labkit execute`` is how the committed notebooks get their outputs: never by hand.
Each notebook runs from a new kernel in ``notebooks/`` (so files written by one notebook are there
for the next), with a time limit per cell; the first error stops everything and the notebook
that failed is left as it was on disk.  Before a full run the files that notebooks hand on to
each other are deleted, so a stale one cannot hide a failure.

Each notebook it writes carries a stamp of its outputs (:func:`output_stamp`, in the notebook
metadata under ``labkit``).  A notebook saved afterwards with other outputs — JupyterLab autosaves
the outputs and widget state of a session — no longer matches its stamp, and
``tests/test_notebooks.py`` says so, naming the notebook, before nbval compares any output.
Exploring belongs in a copy (``python -m labkit explore``).

The outputs are always those of Table 1: a variant seed in the environment
(``LABKIT_VARIANTS_SEED``) is not passed on.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path

from . import InstructorError, check_timeout, source_notebooks

__all__ = ["execute_notebooks", "execute_notebook", "output_stamp", "STAMP_KEY"]

#: notebook metadata key of the stamp
STAMP_KEY = "labkit"

# a notebook cell here takes well under a second; a minute means something hangs
DEFAULT_TIMEOUT = 120


def execute_notebook(path: str | Path, *, timeout: int = DEFAULT_TIMEOUT, write: bool = True,
                     cell_times: list | None = None):
    """Execute one notebook from a fresh kernel in its own folder; return it (``nbformat``).

    ``cell_times``, if given a list, receives ``(label, seconds)`` pairs: ``"kernel start"`` (from
    the call until the first cell is sent) and then one ``"cell N"`` (1-based among all cells) per
    code cell, from sending it to its reply.

    Raises
    ------
    InstructorError
        Naming the notebook, the cell and the error, if a cell fails or times out.
    """
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError, CellTimeoutError, DeadKernelError

    timeout = check_timeout(timeout)
    path = Path(path).resolve()
    nb = _read_notebook(path)
    running: list[int] = []   # the index of the cell sent to the kernel last
    sent = [time.perf_counter()]  # when the call started, then when each cell was sent

    def started(cell, cell_index, **_):
        running.append(cell_index)
        if cell_times is not None:
            if len(sent) == 1:
                cell_times.append(("kernel start", time.perf_counter() - sent[0]))
            sent.append(time.perf_counter())

    def finished(cell, cell_index, **_):
        if cell_times is not None:
            cell_times.append((f"cell {cell_index + 1}", time.perf_counter() - sent[-1]))

    client = NotebookClient(
        nb, timeout=timeout, startup_timeout=120, kernel_name="python3", allow_errors=False,
        record_timing=False, resources={"metadata": {"path": str(path.parent)}},
        on_cell_execute=started, on_cell_executed=finished,
    )
    try:
        with _table1():
            client.execute()
    except CellExecutionError as exc:
        cell = _failed_cell(nb)
        raise InstructorError(f"{path.name}, cell {cell}: {exc.ename}: {exc.evalue}") from None
    except CellTimeoutError:
        where = f"cell {running[-1] + 1}" if running else "a cell"
        raise InstructorError(
            f"{path.name}, {where}: still running after the limit of {timeout} s per cell (stopped; "
            "the file is left as it was). If it only needs longer, give a larger limit, e.g. "
            f"`python -m labkit execute --timeout {4 * timeout} {path}`") from None
    except DeadKernelError:
        where = f"cell {running[-1] + 1}" if running else "before its first cell"
        raise InstructorError(
            f"{path.name}, {where}: the kernel died (it crashed or was killed, most often because "
            f"it ran out of memory); not a time limit (that is {timeout} s per cell). The file is "
            "left as it was: run that cell in JupyterLab to see what it does, free memory, and "
            "execute the notebook again") from None
    if write:
        nb.metadata[STAMP_KEY] = {"outputs": output_stamp(nb)}
        nbformat.write(nb, path)
    return nb


def output_stamp(nb) -> str:
    """A hash of what running a notebook stores: each code cell's execution count and outputs, and
    the notebook's widget state.

    Sources and markdown are left out (a text edit needs no new run).  The notebook is taken as
    it reads back from disk, so the stamp of an unchanged file is the stamp its writer computed.
    """
    import nbformat

    nb = nbformat.reads(nbformat.writes(nb), as_version=4)
    stored = [[c.get("execution_count"), c.get("outputs", [])] for c in nb.cells
              if c.cell_type == "code"]
    stored.append(nb.metadata.get("widgets"))
    text = json.dumps(stored, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def execute_notebooks(paths: Sequence[str | Path] | None = None, *, timeout: int = DEFAULT_TIMEOUT,
                      log=print) -> list[tuple[Path, float]]:
    """Execute notebooks in order (default: all ``notebooks/NN-*.ipynb``), writing them in place.

    Returns
    -------
    list of (path, seconds)
    """
    from ..saved_work import EQUATIONS_FILE, MODEL_FILE

    timeout = check_timeout(timeout)
    everything = paths is None
    paths = source_notebooks() if everything else [Path(p) for p in paths]
    for path in paths:  # every argument checked before anything runs or is deleted
        _check_path(path)
    if everything:
        for name in (EQUATIONS_FILE, MODEL_FILE):
            (paths[0].parent / name).unlink(missing_ok=True)
    times = []
    for path in paths:
        start = time.perf_counter()
        execute_notebook(path, timeout=timeout)
        times.append((Path(path), time.perf_counter() - start))
        log(f"executed {Path(path).name} in {times[-1][1]:.1f} s")
    return times


@contextlib.contextmanager
def _table1():
    """The committed outputs are Table 1's: a variant seed in the caller's environment is ignored."""
    from ..variants import SEED_VARIABLE

    seed = os.environ.pop(SEED_VARIABLE, None)
    try:
        yield
    finally:
        if seed is not None:
            os.environ[SEED_VARIABLE] = seed


def _check_path(path: Path) -> None:
    if not path.exists():
        raise InstructorError(f"{path}: no such notebook")
    if path.is_dir():
        raise InstructorError(f"{path}: is a folder; give notebook files (*.ipynb)")
    if path.suffix != ".ipynb":
        raise InstructorError(f"{path}: not a notebook (a Jupyter notebook file ends in .ipynb)")


def _read_notebook(path: Path):
    import nbformat

    _check_path(path)
    try:
        return nbformat.read(path, as_version=4)
    except (OSError, UnicodeDecodeError) as exc:
        raise InstructorError(f"{path}: cannot be read ({exc})") from None
    except Exception as exc:  # nbformat's NotJSONError, ValidationError, ...
        raise InstructorError(f"{path}: not a valid Jupyter notebook ({type(exc).__name__}: "
                              f"{str(exc)[:200]})") from None


def _failed_cell(nb) -> str:
    """Number of the first code cell with an error output (1-based among all cells)."""
    for i, cell in enumerate(nb.cells, start=1):
        if any(o.get("output_type") == "error" for o in cell.get("outputs", [])):
            return str(i)
    return "?"
