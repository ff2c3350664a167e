"""labkit.instructor.explore: exploring the notebooks in JupyterLab never touches the sources.

The mechanism: ``python -m labkit explore`` copies the notebooks into ``explore/`` (git-ignored)
and starts JupyterLab there; whatever a session saves lands in the copies.  The safety net for
someone who opens ``notebooks/`` anyway is the stamp of ``labkit execute``, held by
``tests/test_notebooks.py`` and ``tests/test_instructor.py``.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from labkit.instructor import InstructorError, source_notebooks
from labkit.instructor.execute import STAMP_KEY, output_stamp
from labkit.instructor.explore import EXPLORE_DIR, make_copies

ROOT = Path(__file__).resolve().parent.parent


def _digests(paths) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def _explore_a_session(path: Path) -> None:
    """What a JupyterLab session saves into a notebook: cells run again, a slider moved."""
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    code[0].execution_count = 99
    code[0].outputs = [nbformat.v4.new_output("stream", name="stdout", text="explored\n")]
    nb.metadata["widgets"] = {"application/vnd.jupyter.widget-state+json": {"state": {}}}
    nbformat.write(nb, path)


def test_a_session_in_the_copies_leaves_the_sources_as_committed(tmp_path):
    sources = source_notebooks()
    before = _digests(sources)
    copies = make_copies(tmp_path / "explore", log=lambda line: None)
    assert _digests(sorted(copies.glob("*.ipynb"))) == before  # the copies are the sources
    for path in sorted(copies.glob("*.ipynb")):
        _explore_a_session(path)
    assert _digests(sources) == before
    # what the session saved is exactly what the stamp check would have refused in notebooks/
    explored = nbformat.read(copies / sources[-1].name, as_version=4)
    assert explored.metadata.get(STAMP_KEY, {}).get("outputs") != output_stamp(explored)


def test_the_default_folder_of_the_copies_is_ignored_by_git():
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout (the .gitignore rule is what is tested)")
    probe = f"{EXPLORE_DIR}/01-derivation.ipynb"
    done = subprocess.run(["git", "check-ignore", "-q", probe], cwd=ROOT, timeout=60)
    assert done.returncode == 0, f"{probe} is not ignored by git; add {EXPLORE_DIR}/ to .gitignore"


def test_an_explorers_copy_is_kept_and_fresh_moves_it_aside(tmp_path):
    lines: list[str] = []
    copies = make_copies(tmp_path / "x", log=lines.append)
    first = copies / source_notebooks()[0].name
    first.write_text(first.read_text(encoding="utf-8").replace("Goals", "My goals"), encoding="utf-8")
    (copies / "car_trailer_model.json").write_text("{}")  # written by the explored notebook 02
    mine = first.read_bytes()
    make_copies(copies, log=lines.append)
    assert first.read_bytes() == mine and any("kept" in line and first.name in line for line in lines)
    make_copies(copies, fresh=True, log=lines.append)
    (previous,) = copies.glob("previous-*")
    assert (previous / first.name).read_bytes() == mine  # nothing the explorer wrote is lost
    assert (previous / "car_trailer_model.json").exists()
    assert first.read_bytes() == source_notebooks()[0].read_bytes()


def test_the_copies_are_never_made_in_the_source_folder(tmp_path):
    with pytest.raises(InstructorError, match="source folder"):
        make_copies(source_notebooks()[0].parent)
    (tmp_path / "file").write_text("")
    with pytest.raises(InstructorError, match="is a file"):
        make_copies(tmp_path / "file")


def test_the_command_starts_jupyterlab_on_the_copies(tmp_path):
    """``explore -- --help``: the real command line, up to JupyterLab answering (and exiting)."""
    done = subprocess.run([sys.executable, "-m", "labkit", "explore", "--dir", str(tmp_path / "c"),
                           "--", "--help"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert f"JupyterLab on the copies in {tmp_path / 'c'}" in done.stdout
    assert "jupyter lab" in done.stdout.lower() or "JupyterLab" in done.stdout
    assert sorted(p.name for p in (tmp_path / "c").glob("*.ipynb")) == [p.name for p in source_notebooks()]
