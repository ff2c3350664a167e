"""``python -m labkit release DIR``: what students get, and what they must not get.

Builds one release with the real command (nbgrader generate_assignment inside; about 10 s) and
runs its notebooks with the release's own labkit (about 15 s).

The nonlinear simulation ships, as the course's MATLAB hand-out shipped its nonlinear model, but
``labkit/_simcore.py`` without comments or docstrings (and ``labkit/simulation.py`` without its
comments and its module docstring), so the release holds no readable description of the
kinematics; it must still import and simulate exactly as the source does.  Accepted risk: a
student who reverse-engineers the shipped nonlinear model can linearise it; the release holds no
solution text and no reference derivation.
"""

from __future__ import annotations

import ast
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tokenize
import tomllib
from pathlib import Path

import nbformat
import numpy as np
import pytest
import sympy as sp
from nbclient import NotebookClient

from labkit.checks._exact import CODE_NAME
from labkit.saved_work import MODEL_FILE

from . import reference as R

ROOT = Path(__file__).resolve().parent.parent
SOURCES = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb"))
BEGIN, END = "### BEGIN SOLUTION", "### END SOLUTION"
HIDDEN_BEGIN, HIDDEN_END = "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS"
EXPECTED_ERRORS = {"NotImplementedError", "CheckFailed"}
pytestmark = pytest.mark.slow   # a release with nbgrader and six notebook runs: over a minute


def labkit_cli(*args: str, cwd: Path = ROOT, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "labkit", *args], cwd=cwd, capture_output=True,
                          text=True, env=env, timeout=600)


@pytest.fixture(scope="module")
def release(tmp_path_factory) -> Path:
    dest = tmp_path_factory.mktemp("release") / "student"
    proc = labkit_cli("release", str(dest))
    assert proc.returncode == 0, proc.stderr
    return dest


def _files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file())


def _text_of_release(release: Path) -> dict[Path, str]:
    out = {}
    for path in _files(release):
        try:
            out[path] = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            out[path] = ""
    return out


def _region_lines(source: str, begin: str, end: str) -> list[str]:
    lines, inside = [], False
    for line in source.splitlines():
        if begin in line:
            inside = True
        elif end in line:
            inside = False
        elif inside:
            lines.append(line.strip())
    return lines


def _secret_lines() -> list[str]:
    """Every solution line and model-answer line of the source notebooks (and hidden-test line,
    should one ever be added: the course command refuses them).

    Lines that the source also shows outside those regions (a line like ``trailer = [`` that the
    task text uses too) are not secrets and are left out.
    """
    secret, public = [], []
    for path in SOURCES:
        for cell in nbformat.read(path, as_version=4).cells:
            grader = cell.metadata.get("nbgrader", {})
            if cell.cell_type == "markdown" and grader.get("solution"):
                secret += [line.strip() for line in cell.source.splitlines()]
                continue
            hidden = _region_lines(cell.source, BEGIN, END) + \
                _region_lines(cell.source, HIDDEN_BEGIN, HIDDEN_END)
            secret += hidden
            public += [line for line in cell.source.splitlines() if line.strip() not in hidden]
    shown = "\n".join(public)
    return [s for s in secret if len(s) >= 8 and s not in shown]


def _squeeze(text: str) -> str:
    return re.sub(r"[\s{}]", "", text)


def _reference_texts() -> list[str]:
    """The reference answers written out, with LaTeX names and with the code names."""
    # Not a secret: f_4 = dGamma - Gamma_dot, which the exercise itself gives.
    exprs = [*R.car, *R.trailer, R.Ozt, R.vyt_dot, R.alpha_f, R.alpha_r, R.alpha_t, *R.equations()[:3]]
    texts = []
    for e in exprs:
        code = e.xreplace({s: sp.Symbol(CODE_NAME[s]) for s in e.free_symbols})
        texts += [str(e), sp.sstr(code)]
        texts += [sp.sstr(t) for t in sp.Add.make_args(sp.expand(code)) if len(sp.sstr(t)) >= 10]
    return texts


# ---------------------------------------------------------------------------------------------
# contents


def test_release_layout(release):
    names = {p.relative_to(release).as_posix() for p in _files(release)}
    for required in ("notebooks/01-derivation.ipynb", "notebooks/02-linear-check.ipynb",
                     "notebooks/04-trailer-load.ipynb", "labkit/widgets/__init__.py", "labkit/studies.py",
                     "params.yaml", "environment.md", "README.md", "pyproject.toml",
                     "notebooks/05-lqr.ipynb", "labkit/lqr.py", "labkit/widgets/lqr_tuner.py",
                     "labkit/__init__.py", "labkit/checks/__init__.py",
                     "labkit/data/fingerprints.json", "labkit/plots/schematics.py",
                     "labkit/data/params.yaml"):
        assert required in names
    assert not any(n.startswith(("tests/", "labkit/instructor")) for n in names)
    assert not any("__pycache__" in n or n.endswith((".pyc", ".db")) for n in names)
    assert sorted(n for n in names if n.endswith(".json")) == ["labkit/data/fingerprints.json",
                                                               "labkit/data/variants.json"]
    # the README installs as environment.md does, with the tested versions
    assert "constraints.txt" in names
    assert "pip install -c constraints.txt -e ." in (release / "README.md").read_text()
    assert not list(release.rglob("reference.py"))
    package = {p.relative_to(ROOT / "labkit").as_posix() for p in (ROOT / "labkit").rglob("*.py")
               if "instructor" not in p.parts}
    assert {n.removeprefix("labkit/") for n in names if n.startswith("labkit/") and n.endswith(".py")} \
        == package


def test_release_pyproject_installs_labkit_without_instructor_extras(release):
    project = tomllib.loads((release / "pyproject.toml").read_text())["project"]
    assert project["name"] == "labkit"
    assert not any("nbgrader" in d for d in project["dependencies"])
    assert "optional-dependencies" not in project


def test_no_solution_text_anywhere_in_the_release(release):
    texts = _text_of_release(release)
    secrets = _secret_lines()
    assert len(secrets) > 40  # the scan looks for something real
    for needle in secrets + [BEGIN, END, HIDDEN_BEGIN, "regrade("]:
        hits = [p.relative_to(release) for p, t in texts.items() if needle in t]
        assert not hits, f"{needle!r} found in {hits}"
    # the reference answers in any spacing and with or without LaTeX braces
    squeezed = {p: _squeeze(t) for p, t in texts.items()}
    for needle in _reference_texts():
        hits = [p.relative_to(release) for p, t in squeezed.items() if _squeeze(needle) in t]
        assert not hits, f"{needle!r} found in {hits}"


def test_release_notebooks_have_stubs_and_no_outputs(release):
    for source in SOURCES:
        student = nbformat.read(release / "notebooks" / source.name, as_version=4)
        original = nbformat.read(source, as_version=4)
        assert len(student.cells) == len(original.cells)
        for mine, orig in zip(student.cells, original.cells, strict=True):
            grader = orig.metadata.get("nbgrader", {})
            if mine.cell_type == "code":
                assert mine.outputs == [] and mine.execution_count is None
            if grader.get("solution"):
                stub = "raise NotImplementedError()" if mine.cell_type == "code" else "YOUR ANSWER HERE"
                assert stub in mine.source
            if grader.get("grade") and mine.cell_type == "code":
                assert mine.metadata["nbgrader"]["grade_id"] == grader["grade_id"]
                # no hidden part: the check cell is released as it is, its hand-in line included
                assert mine.source == orig.source and "checks." in mine.source
                assert f'labkit.handin.hand_in("{grader["grade_id"]}",' in mine.source


def test_fingerprints_in_release_are_numbers_only(release):
    data = json.loads((release / "labkit/data/fingerprints.json").read_text())
    leaves = []

    def walk(node):
        if isinstance(node, dict):
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
        else:
            leaves.append(node)

    walk(data)
    for leaf in leaves:
        assert not isinstance(leaf, str) or leaf == "labkit-fingerprints" or \
            re.fullmatch(r"-?\d+(/\d+)?|[0-9a-f]{16}", leaf), leaf


def _comments(source: str) -> list[str]:
    return [t.string for t in tokenize.generate_tokens(io.StringIO(source).readline)
            if t.type == tokenize.COMMENT]


def _strings(tree: ast.AST) -> list[str]:
    """Every string-only statement (docstrings, strings after assignments) in a module."""
    bodies = [node.body for node in ast.walk(tree) if isinstance(getattr(node, "body", None), list)]
    return [stmt.value.value for body in bodies for stmt in body
            if isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
            and isinstance(stmt.value.value, str)]


def test_simulation_core_ships_without_comments_or_docstrings(release):
    source = (ROOT / "labkit" / "_simcore.py").read_text(encoding="utf-8")
    assert _comments(source) and len(_strings(ast.parse(source))) > 3  # there is something to strip
    shipped = (release / "labkit" / "_simcore.py").read_text(encoding="utf-8")
    assert _comments(shipped) == []
    tree = ast.parse(shipped)
    docstring = ast.get_docstring(tree)
    assert docstring and "\n" not in docstring and "simulation core" in docstring.lower()
    assert _strings(tree) == [docstring]
    # simulation.py: no comments, a short module docstring, the public docstrings kept for help()
    shipped = (release / "labkit" / "simulation.py").read_text(encoding="utf-8")
    assert _comments(shipped) == []
    tree = ast.parse(shipped)
    module_doc = ast.get_docstring(tree)
    assert "Kane" not in module_doc and "partial velocit" not in module_doc
    simulate = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "simulate")
    assert "Parameters" in ast.get_docstring(simulate)
    for name in ("_simcore.py", "simulation.py"):
        text = (release / "labkit" / name).read_text(encoding="utf-8").lower()
        for phrase in ("trailer yaw rate", "axle velocity", "partial velocit", "kane"):
            assert phrase not in text, (name, phrase)


_SIMULATE = """
import sys
import numpy as np
import labkit
p = labkit.load_params()
runs = [
    labkit.simulate(p, 30.0, 8.0, delta_f=labkit.course_sine_steer),
    labkit.simulate(p, 25.0, 5.0, delta_f=labkit.step_steer(2.0, ramp=0.5), tire="saturating",
                    mu=0.8, feedback=[[0.1, 0.5, -2.0, 3.0]], feedback_inputs="delta_t",
                    limits={"delta_t": 0.05}),
    labkit.simulate(p, 45.0, 10.0, Gamma0=0.2, DeltaM=lambda t, y: -100 * y[2]),
]
rhs = labkit.nonlinear_rhs(p, [20, 0.3, 0.1, -0.2, 0.4, 0, 0, 0.5], [0.01, -0.02, 300, 50])
np.savez(sys.argv[1], rhs=rhs, status=[r.status for r in runs],
         **{f"run{k}": np.column_stack([r.t, r.y, r.inputs]) for k, r in enumerate(runs)})
print(labkit.simulation.__file__)
"""


def test_stripped_simulation_imports_and_simulates_exactly_like_the_source(release, tmp_path):
    results = {}
    for name, tree in (("release", release), ("source", ROOT)):
        env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
        out = tmp_path / f"{name}.npz"
        proc = subprocess.run([sys.executable, "-c", _SIMULATE, str(out)], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        assert Path(proc.stdout.strip()).resolve().is_relative_to(tree.resolve()), proc.stdout
        results[name] = dict(np.load(out))
    release_run, source_run = results["release"], results["source"]
    assert sorted(release_run) == sorted(source_run)
    for key, value in source_run.items():
        np.testing.assert_array_equal(release_run[key], value, err_msg=key)  # same code: bit for bit


# ---------------------------------------------------------------------------------------------
# the command


def test_release_refuses_to_overwrite_without_force(release):
    before = (release / "notebooks" / "01-derivation.ipynb").stat().st_mtime_ns
    proc = labkit_cli("release", str(release))
    assert proc.returncode == 1 and "--force" in proc.stderr
    assert (release / "notebooks" / "01-derivation.ipynb").stat().st_mtime_ns == before


def test_release_force_replaces_a_previous_release(tmp_path):
    dest = tmp_path / "rel"
    assert labkit_cli("release", str(dest)).returncode == 0
    (dest / "labkit" / "__pycache__").mkdir(exist_ok=True)
    (dest / "labkit" / "__pycache__" / "stale.cpython-311.pyc").write_bytes(b"python wrote this")
    proc = labkit_cli("release", str(dest), "--force")
    assert proc.returncode == 0, proc.stderr
    assert not (dest / "labkit" / "__pycache__" / "stale.cpython-311.pyc").exists()
    assert (dest / "notebooks" / "01-derivation.ipynb").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name != "rel"]  # no leftover build folder
    # a student's own file in it: --force refuses, names it, and changes nothing
    (dest / "notebooks" / "stale.txt").write_text("my notes")
    proc = labkit_cli("release", str(dest), "--force")
    assert proc.returncode == 1 and "notebooks/stale.txt" in proc.stderr
    assert (dest / "notebooks" / "stale.txt").read_text() == "my notes"


def test_release_never_writes_into_a_folder_that_is_not_a_release(tmp_path):
    (tmp_path / "thesis.tex").write_text("precious")
    proc = labkit_cli("release", str(tmp_path), "--force")
    assert proc.returncode == 1 and "not a labkit release" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis.tex"]
    proc = labkit_cli("release", str(ROOT / "notebooks" / "student"))
    assert proc.returncode == 1 and "inside the project" in proc.stderr
    assert not (ROOT / "notebooks" / "student").exists()
    proc = labkit_cli("release", str(ROOT.parent), "--force")
    assert proc.returncode == 1 and "contains the project" in proc.stderr


def test_instructor_commands_are_not_in_the_release(release, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(release)}
    proc = labkit_cli("release", str(tmp_path / "x"), cwd=release, env=env)
    assert proc.returncode == 2 and "not part of the student release" in proc.stderr
    assert not (tmp_path / "x").exists()


# ---------------------------------------------------------------------------------------------
# the student notebooks run with the release's own labkit


def _run(path: Path, release: Path, env: dict | None = None, *, to_first_answer: bool = False):
    """Run a release notebook with the release's labkit (all cells, errors and all; or only up
    to its first answer cell, for a test that looks no further), with ``env`` added to this
    process's environment."""
    nb = nbformat.read(path, as_version=4)
    if to_first_answer:
        nb.cells = nb.cells[:_first_answer(nb) + 1]
    nb.cells.append(nbformat.v4.new_code_cell("import labkit; print(labkit.__file__)"))
    client = NotebookClient(nb, timeout=120, startup_timeout=120, kernel_name="python3",
                            allow_errors=True, resources={"metadata": {"path": str(path.parent)}})
    client.execute(env={**os.environ, "PYTHONPATH": str(release), **(env or {})})
    if not to_first_answer:   # a cut notebook is not written over the whole one
        nbformat.write(nb, path)
    errors = [(i, o["ename"]) for i, c in enumerate(nb.cells) if c.cell_type == "code"
              for o in c.outputs if o["output_type"] == "error"]
    used = nb.cells[-1].outputs[0]["text"].strip()
    assert Path(used).resolve().is_relative_to(release.resolve()), used
    return nb, errors


def _first_answer(nb) -> int:
    return next(i for i, c in enumerate(nb.cells) if c.metadata.get("nbgrader", {}).get("solution")
                and c.cell_type == "code")


def _fill(student: Path, source: Path, out: Path) -> None:
    """Write ``out``: the release notebook ``student`` with the answers of ``source`` typed in."""
    def answer_cells(nb):
        return [c for c in nb.cells
                if c.cell_type == "code" and c.metadata.get("nbgrader", {}).get("solution")]

    answers = {c.metadata["nbgrader"]["grade_id"]: c.source
               for c in answer_cells(nbformat.read(source, as_version=4))}
    filled = nbformat.read(student, as_version=4)
    for cell in answer_cells(filled):
        cell.source = answers[cell.metadata["nbgrader"]["grade_id"]]
    nbformat.write(filled, out)


@pytest.fixture(scope="module")
def student_runs(release, tmp_path_factory):
    """Run a copy of the release (the other tests look at the untouched one)."""
    copy = tmp_path_factory.mktemp("run") / "student"
    shutil.copytree(release, copy)
    release = copy
    notebooks = release / "notebooks"
    runs = {"01-untouched": _run(notebooks / "01-derivation.ipynb", release)}
    # notebook 01 with the instructor's answers typed into the student's cells
    _fill(notebooks / "01-derivation.ipynb", SOURCES[0], notebooks / "01-filled.ipynb")
    runs["01-filled"] = _run(notebooks / "01-filled.ipynb", release)
    runs["02-untouched"] = _run(notebooks / "02-linear-check.ipynb", release)
    # notebook 04 starts from a saved model; an untouched 02 saves none, so plant the reference's
    R.model().save(notebooks / MODEL_FILE)
    runs["04-untouched"] = _run(notebooks / "04-trailer-load.ipynb", release)
    # notebook 05 starts from the same saved model
    runs["05-untouched"] = _run(notebooks / "05-lqr.ipynb", release, to_first_answer=True)
    _fill(notebooks / "05-lqr.ipynb", next(p for p in SOURCES if p.name.startswith("05-")),
          notebooks / "05-filled.ipynb")
    runs["05-filled"] = _run(notebooks / "05-filled.ipynb", release)
    return runs


@pytest.mark.parametrize("name", ["01-untouched", "02-untouched", "04-untouched"])
def test_untouched_student_notebooks_run_up_to_the_first_answer(student_runs, name):
    nb, errors = student_runs[name]
    assert errors, "an untouched notebook must stop at its stubs"
    assert errors[0][0] == _first_answer(nb)  # everything before the first answer cell runs
    assert {e for _, e in errors} <= EXPECTED_ERRORS, errors


def test_figures_render_in_the_release(student_runs):
    nb, _ = student_runs["01-untouched"]
    figures = [c for c in nb.cells if c.cell_type == "code" and "schematic()" in c.source]
    assert len(figures) == 3
    assert all(any("image/png" in o.get("data", {}) for o in c.outputs) for c in figures)


def test_the_widget_panel_shows_and_has_a_static_picture_in_the_release(student_runs):
    nb, _ = student_runs["04-untouched"]
    (cell,) = [c for c in nb.cells if c.cell_type == "code" and "TrailerExplorer(model" in c.source]
    (shown,) = [o for o in cell.outputs if o.output_type == "execute_result"]
    assert {"application/vnd.jupyter.widget-view+json", "image/png"} <= set(shown["data"])
    assert shown["data"]["text/plain"].startswith("TrailerExplorer(l2t=0, trailer_scale=1, vx=25)")


def test_answered_student_notebook_passes_its_checks(student_runs):
    nb, errors = student_runs["01-filled"]
    assert errors == []
    texts = [o.get("data", {}).get("text/plain", "") for c in nb.cells for o in c.get("outputs", [])]
    assert sum(t.startswith("✓ Task") for t in texts) == 6


# ---------------------------------------------------------------------------------------------
# --force replaces only what the release wrote; a failed release leaves the old one


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in _files(folder)}


def test_release_records_its_files_and_checksums(release):
    import hashlib

    from labkit.instructor.release import MARKER

    doc = json.loads((release / MARKER).read_text())
    files = {p.relative_to(release).as_posix(): p for p in _files(release)
             if p.name != MARKER}
    assert doc["format"] == "labkit-release" and sorted(doc["files"]) == sorted(files)
    for name, path in files.items():
        assert doc["files"][name] == hashlib.sha256(path.read_bytes()).hexdigest(), name
    # Table 1 inside the package too, the same as the top-level file
    assert (release / "labkit/data/params.yaml").read_bytes() == (release / "params.yaml").read_bytes()
    assert not (release / "labkit/data/params.yaml").is_symlink()


def test_release_folder_has_the_users_usual_permissions(release):
    import stat

    mask = os.umask(0o022)
    os.umask(mask)
    assert stat.S_IMODE(release.stat().st_mode) == 0o777 & ~mask  # not mkdtemp's 0700


@pytest.fixture
def previous(release, tmp_path) -> Path:
    dest = tmp_path / "student"
    shutil.copytree(release, dest)
    return dest


def test_force_refuses_to_destroy_what_the_release_did_not_write(previous):
    from labkit.instructor import InstructorError
    from labkit.instructor.release import make_release

    (previous / "my-notes.md").write_text("thoughts")
    (previous / ".git").mkdir()
    (previous / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (previous / "notebooks" / "scratch").mkdir()
    edited = previous / "notebooks" / "01-derivation.ipynb"
    edited.write_text(edited.read_text().replace("YOUR ANSWER HERE", "my answer", 1))
    before = _snapshot(previous)
    with pytest.raises(InstructorError) as info:
        make_release(previous, force=True)
    message = str(info.value)
    for name in ("my-notes.md", ".git/HEAD", "notebooks/scratch/", "notebooks/01-derivation.ipynb"):
        assert name in message, name
    assert "changed since" in message and "not written by that release" in message
    assert _snapshot(previous) == before
    assert sorted(p.name for p in previous.parent.iterdir()) == ["student"]


def test_force_refuses_a_marker_without_a_file_list(previous):
    from labkit.instructor import InstructorError
    from labkit.instructor.release import MARKER, make_release

    (previous / MARKER).write_text("labkit student release\n")  # an older release, or a copy
    before = _snapshot(previous)
    with pytest.raises(InstructorError, match="without the list of files"):
        make_release(previous, force=True)
    assert _snapshot(previous) == before


@pytest.mark.parametrize("failure", ["oserror", "nbgrader"])
def test_a_release_that_cannot_finish_leaves_the_old_one_whole(previous, monkeypatch, failure):
    import errno

    from labkit.instructor import InstructorError
    from labkit.instructor import release as R

    def failing_build(out, root):
        (out / "notebooks").mkdir()
        (out / "notebooks" / "half.ipynb").write_text("{}")
        if failure == "oserror":
            raise PermissionError(errno.EACCES, "Permission denied", str(out / "labkit"))
        raise InstructorError("nbgrader generate_assignment failed (exit 1)")

    monkeypatch.setattr(R, "_build", failing_build)
    before = _snapshot(previous)
    with pytest.raises(InstructorError, match="Permission denied|nbgrader") as info:
        R.make_release(previous, force=True)
    if failure == "oserror":
        assert "nothing in" in str(info.value) and "was changed" in str(info.value)
    assert _snapshot(previous) == before
    assert sorted(p.name for p in previous.parent.iterdir()) == ["student"]  # no half build left


def test_release_under_a_read_only_parent_is_a_clear_error(tmp_path):
    # /sys refuses new entries even to root (EPERM), so this holds however the tests are run
    proc = labkit_cli("release", "/sys/labkit-student-release")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "cannot write the release" in proc.stderr and "/sys" in proc.stderr


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_release_into_a_read_only_folder_is_a_clear_error(tmp_path):
    parent = tmp_path / "locked"
    parent.mkdir()
    parent.chmod(0o555)
    try:
        proc = labkit_cli("release", str(parent / "student"))
    finally:
        parent.chmod(0o755)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "cannot write the release" in proc.stderr


def test_untouched_lqr_notebook_stops_at_its_first_answer(student_runs):
    nb, errors = student_runs["05-untouched"]
    assert errors and errors[0][0] == _first_answer(nb)  # the set-up cells before it run
    assert errors[0][1] == "NotImplementedError"


def test_answered_lqr_notebook_runs_with_the_release_and_passes_its_checks(student_runs):
    nb, errors = student_runs["05-filled"]
    assert errors == []
    texts = [o.get("data", {}).get("text/plain", "") for c in nb.cells for o in c.get("outputs", [])]
    assert sum(t.startswith("✓ Task 7") for t in texts) == 2
    widget = [c for c in nb.cells if c.cell_type == "code" and "LQRTuner(" in c.source]
    assert widget and any("image/png" in o.get("data", {}) for o in widget[0].outputs)


# ---------------------------------------------------------------------------------------------
# a release with per-student variants


def test_a_release_with_variants_gives_each_student_their_own_parameters(tmp_path):
    from labkit import variants
    from labkit.saved_work import EQUATIONS_FILE

    dest = tmp_path / "student"
    proc = labkit_cli("release", str(dest), "--variants", "ht2025")
    assert proc.returncode == 0, proc.stderr
    assert "every student their own variant" in proc.stdout
    doc = json.loads((dest / "labkit" / "data" / "course_variants.json").read_text(encoding="utf-8"))
    assert doc == {"format": "labkit-course-variants", "seed": "ht2025"}
    assert "## Your own parameters" in (dest / "README.md").read_text(encoding="utf-8")
    assert not list(dest.rglob("*expected*"))
    env = {k: v for k, v in os.environ.items() if k not in ("JUPYTERHUB_USER", "LABKIT_STUDENT")}
    env["PYTHONPATH"] = str(dest)
    none = subprocess.run([sys.executable, "-c", "import labkit; labkit.my_variant(ask=False)"],
                          cwd=dest / "notebooks", env=env, capture_output=True, text=True, timeout=120)
    assert none.stdout.startswith("No student id given: these notebooks use Table 1"), none.stderr
    R.model().save(dest / "notebooks" / EQUATIONS_FILE)  # notebook 02 starts from 01's equations
    nb, errors = _run(dest / "notebooks" / "02-linear-check.ipynb", dest, {"JUPYTERHUB_USER": "Ann Lee"})
    assert errors and {e for _, e in errors} <= EXPECTED_ERRORS  # it stops at the first stub
    (shown,) = [c for c in nb.cells if c.get("id") == "variant"]
    text = shown.outputs[0]["data"]["text/plain"]
    number = variants.number_for("ann lee", "ht2025")
    assert text.startswith(f"Parameters of student Ann_Lee: variant {number} of 500")
    mc = variants.variant(number).params.mc
    assert any(line.split()[:4] == ["mc", "kg", "1700", f"{mc:g}"] for line in text.splitlines())


# -- issue 26: the release's own environment.md, for students ---------------------------------------


def test_student_environment_names_what_the_code_reads():
    """The students' set-up page names the variable and the file the code really reads the id
    from, and each way of running the notebooks; none of the instructors' material."""
    from labkit import variants
    from labkit.instructor.release import STUDENT_ENVIRONMENT as text

    assert f"`{variants.STUDENT_VARIABLE}`" in text and "LABKIT_STUDENT=" in text
    assert f"notebooks/{variants.STUDENT_FILE}" in text
    for way in ("JupyterLab", "JupyterHub", "VS Code", "papermill", "nbclient", "nbconvert"):
        assert way in text, way
    for instructor_only in ("nbgrader", "bubblewrap", "bwrap", "pytest", ".ci/", "labkit grade",
                            "labkit release", "labkit variants", "well under a minute"):
        assert instructor_only not in text, instructor_only


def test_release_has_the_student_environment_not_the_instructors(release):
    from labkit.instructor.release import STUDENT_ENVIRONMENT

    shipped = (release / "environment.md").read_text(encoding="utf-8")
    assert shipped == STUDENT_ENVIRONMENT
    sources = (ROOT / "environment.md").read_text(encoding="utf-8")
    assert "nbgrader" in sources and shipped != sources  # the instructors' page stays in the sources
