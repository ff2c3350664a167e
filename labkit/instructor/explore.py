"""Explore the notebooks in JupyterLab without touching the committed sources.

``python -m labkit explore`` copies the source notebooks into ``explore/`` (a git-ignored folder
of the project) and starts JupyterLab there.  JupyterLab autosaves what a session leaves in a
notebook — outputs of cells run in any order, moved sliders, widget state — and in
``notebooks/`` that would be compared by nbval and show up in ``git diff``; in a copy it is
nobody's business.  The copies find ``params.yaml`` and the package as the sources do, and the
files notebooks hand on to each other (``car_trailer_*.json``) are written next to the copies.

A copy that is already there is kept (it holds the explorer's own work); ``fresh=True`` first
moves the old copies into ``explore/previous-<date>-<time>/``, so nothing is overwritten.
Editing the sources themselves is a different job: open ``notebooks/``, edit, and store fresh
outputs with ``python -m labkit execute`` (the stamp it writes,
:func:`labkit.instructor.execute.output_stamp`, lets the tests tell a notebook saved afterwards
from one it wrote).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from . import InstructorError, project_root, source_notebooks

__all__ = ["EXPLORE_DIR", "make_copies", "explore"]

#: the folder of the copies, inside the project (listed in .gitignore)
EXPLORE_DIR = "explore"


def make_copies(dest: str | Path | None = None, *, fresh: bool = False,
                log: Callable[[str], None] = print) -> Path:
    """Copy every source notebook that has no copy in ``dest`` yet; return ``dest``.

    Parameters
    ----------
    dest : path, optional
        Folder of the copies (default ``<project>/explore``); created if missing.  Must not be the
        source folder ``notebooks/``.
    fresh : bool
        Move the existing copies (and the hand-off files next to them) into
        ``dest/previous-<date>-<time>/`` first, then copy every notebook anew.
    log : callable
        Called with one line per notebook kept or moved.
    """
    root = project_root()
    sources = source_notebooks(root)
    dest = (root / EXPLORE_DIR if dest is None else Path(dest)).resolve()
    if dest == sources[0].parent.resolve():
        raise InstructorError(f"{dest} is the source folder itself; explore in a copy")
    if dest.exists() and not dest.is_dir():
        raise InstructorError(f"{dest} is a file, not a folder for the copies")
    dest.mkdir(parents=True, exist_ok=True)
    if fresh:
        _move_old(dest, [p.name for p in sources], log)
    for src in sources:
        target = dest / src.name
        if target.exists():
            log(f"kept {target} (your copy; --fresh starts again from the sources, keeping this "
                "one in a previous-* folder)")
        else:
            shutil.copy2(src, target)
    return dest


def explore(dest: str | Path | None = None, *, fresh: bool = False, lab: bool = True,
            lab_args: Sequence[str] = (), log: Callable[[str], None] = print) -> int:
    """Make the copies (:func:`make_copies`) and start JupyterLab on them; return its exit status.

    ``lab_args`` are passed on to ``jupyter lab``; as root ``--allow-root`` is added (JupyterLab
    refuses to start as root without it).  With ``lab=False`` only the copies are made.
    """
    folder = make_copies(dest, fresh=fresh, log=log)
    if not lab:
        log(f"copies in {folder}; start JupyterLab there with: {sys.executable} -m jupyter lab "
            f"{folder}")
        return 0
    args = list(lab_args)
    if hasattr(os, "geteuid") and os.geteuid() == 0 and "--allow-root" not in args:
        args.append("--allow-root")
    log(f"JupyterLab on the copies in {folder} (the sources in notebooks/ stay as committed)")
    return subprocess.call([sys.executable, "-m", "jupyter", "lab", str(folder), *args])


def _move_old(dest: Path, names: Sequence[str], log: Callable[[str], None]) -> None:
    """Move the copies and their hand-off files into a new ``previous-*`` folder."""
    from ..saved_work import EQUATIONS_FILE, MODEL_FILE

    old = [dest / n for n in (*names, EQUATIONS_FILE, MODEL_FILE) if (dest / n).exists()]
    if not old:
        return
    stamp = time.strftime("%Y%m%d-%H%M%S")
    keep = dest / f"previous-{stamp}"
    n = 1
    while keep.exists():  # two --fresh runs within one second
        n += 1
        keep = dest / f"previous-{stamp}-{n}"
    keep.mkdir()
    for path in old:
        path.rename(keep / path.name)
    log(f"moved your earlier copies to {keep}")
