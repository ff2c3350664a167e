"""labkit installed as a package (not from the checkout) finds Table 1 and grades right.

The project's ``params.yaml`` is the one file people edit; ``labkit/data/params.yaml`` is a
symbolic link to it, which an sdist and a wheel carry as a plain copy.  The slow test builds an
sdist from a copy of the project, a wheel from that sdist (what ``pip install`` of an sdist
does), installs the wheel into a fresh virtual environment outside the project and autogrades
the instructor's notebooks there with nbgrader: they must score full marks.

Cost (2 busy cores): building the sdist and the wheel about 10 s (pip's build isolation takes
setuptools from the local wheel folder / pip cache, no network), the environment 2 s, nbgrader
generate_assignment + autograde of one submission about 40-70 s.  The fresh environment gets
labkit from the wheel only; its dependencies (sympy, scipy, nbgrader, ...) are borrowed from the
test's own environment through a ``.pth`` line, which adds that site-packages folder to
``sys.path`` without running its ``.pth`` files, so the project's editable labkit is not on the
path (checked: ``labkit.__file__`` lies in the fresh environment).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import tomllib
import zipfile
from pathlib import Path

import pytest

from labkit.instructor import source_notebooks
from labkit.instructor.nbgrader_course import ASSIGNMENT, run_nbgrader

ROOT = Path(__file__).resolve().parent.parent
PACKAGED = "labkit/data/params.yaml"
CELL_TIMEOUT = 60  # s; the slowest honest cell takes a few seconds on a busy machine


def test_the_packaged_table_1_is_the_project_file():
    """One file to edit: labkit/data/params.yaml links to params.yaml, and is package data."""
    link = ROOT / PACKAGED
    assert link.is_symlink() and link.resolve() == (ROOT / "params.yaml").resolve()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "data/params.yaml" in data["labkit"]


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600, **kw)
    assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    """An sdist built from a copy of the project, and a wheel built from that sdist."""
    out = tmp_path_factory.mktemp("dist")
    copy = out / "project"
    copy.mkdir()
    for name in ("pyproject.toml", "README.md", "params.yaml"):
        shutil.copy2(ROOT / name, copy / name)
    shutil.copytree(ROOT / "labkit", copy / "labkit", symlinks=True,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    _run([sys.executable, "-c", "from setuptools import build_meta as b; b.build_sdist('../sdist')"],
         cwd=copy, env=env)
    (sdist,) = (out / "sdist").glob("labkit-*.tar.gz")
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", out / "wheel", sdist],
         cwd=out, env=env)
    (wheel,) = (out / "wheel").glob("labkit-*.whl")
    return {"sdist": sdist, "wheel": wheel}


@pytest.mark.slow
def test_sdist_and_wheel_carry_table_1(built):
    table = (ROOT / "params.yaml").read_bytes()
    with tarfile.open(built["sdist"]) as tar:
        member = next(m for m in tar.getmembers() if m.name.endswith(PACKAGED))
        assert member.isfile()  # a copy, not a link that would point outside the package
        assert tar.extractfile(member).read() == table
    with zipfile.ZipFile(built["wheel"]) as whl:
        assert whl.read(PACKAGED) == table


@pytest.fixture(scope="module")
def fresh_env(built, tmp_path_factory) -> Path:
    """A virtual environment outside the project with labkit installed from the wheel."""
    venv = tmp_path_factory.mktemp("fresh") / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    python = venv / "bin" / "python"
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
                .stdout.strip())
    # the dependencies from this environment (its .pth files, the editable labkit among them,
    # are not processed when a folder is added by a .pth line)
    (site / "borrowed-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps",
          "--no-index", built["wheel"]])
    # nbgrader runs alembic by name: one that uses the fresh environment's Python
    alembic = venv / "bin" / "alembic"
    alembic.write_text(f"#!{python}\nimport sys\nfrom alembic.config import main\nsys.exit(main())\n")
    alembic.chmod(0o755)
    return venv


def _fresh(venv: Path, cwd: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = os.pathsep.join([str(venv / "bin"), env.get("PATH", "")])
    # the borrowed packages' data files (nbconvert's HTML templates, which nbgrader's feedback
    # extends) sit under this environment's share/jupyter, not the fresh one's: a real install
    # puts them into its own prefix, which Jupyter searches by itself
    env["JUPYTER_PATH"] = os.pathsep.join([str(Path(sys.prefix) / "share" / "jupyter"),
                                           env.get("JUPYTER_PATH", "")]).rstrip(os.pathsep)
    return {"cwd": cwd, "env": env}


@pytest.mark.slow
def test_installed_labkit_reads_its_packaged_table_1(fresh_env, tmp_path):
    proc = _run([fresh_env / "bin" / "python", "-c",
                 "import labkit; p = labkit.load_params(); print(labkit.__file__); print(p.source);"
                 " print(p.to_dict())"], **_fresh(fresh_env, tmp_path))
    where, source, values = proc.stdout.strip().splitlines()
    assert Path(where).is_relative_to(fresh_env) and not Path(where).is_relative_to(ROOT)
    assert source.endswith(PACKAGED) and Path(source).is_relative_to(fresh_env)
    assert values == str(dict(mc=1700.0, Ic=2000.0, l1c=1.5, l2c=1.7, l3c=2.9, mt=2000.0,
                              It=3000.0, l1t=6.0, l2t=0.0, kf=40000.0, kr=40000.0, kt=40000.0))
    # the kernels nbgrader starts there run the fresh environment's Python, not this one
    proc = _run([fresh_env / "bin" / "python", "-c",
                 "from jupyter_client.manager import KernelManager; "
                 "print(KernelManager(kernel_name='python3').format_kernel_cmd()[0])"],
                **_fresh(fresh_env, tmp_path))
    assert proc.stdout.strip() == str(fresh_env / "bin" / "python")


@pytest.mark.slow
def test_instructor_solution_gets_full_marks_with_labkit_installed_from_the_wheel(fresh_env, tmp_path):
    course = tmp_path / "course"
    _run([sys.executable, "-m", "labkit", "course", course, "--timeout", CELL_TIMEOUT], cwd=tmp_path)
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    submitted = course / "submitted" / "instructor" / ASSIGNMENT
    submitted.mkdir(parents=True)
    for nb in source_notebooks():
        shutil.copy2(course / "source" / ASSIGNMENT / nb.name, submitted / nb.name)
    fresh = _fresh(fresh_env, course)
    _run([fresh_env / "bin" / "python", "-m", "nbgrader", "autograde", ASSIGNMENT, "--force"], **fresh)

    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        sub = gb.find_submission(ASSIGNMENT, "instructor")
        cells = {g.name: g.score for nb in sub.notebooks for g in nb.grades}
        score, max_score = sub.score, sub.max_score
    assert max_score == _full_marks() > 0
    assert score == max_score, cells


def _full_marks() -> float:
    """The points of every graded cell of the source notebooks (their nbgrader metadata)."""
    import nbformat

    return sum(c.metadata.get("nbgrader", {}).get("points", 0) for nb in source_notebooks()
               for c in nbformat.read(nb, as_version=4).cells
               if c.metadata.get("nbgrader", {}).get("grade"))


@pytest.mark.slow
def test_sandboxed_grading_from_the_wheel_hides_the_installed_instructor_tools(fresh_env, tmp_path):
    """``python -m labkit grade`` run by the wheel's labkit: the sandbox must hide the copy of
    labkit (with labkit/instructor) that the wheel put into the environment's site-packages."""
    import nbformat

    course = tmp_path / "course"
    _run([sys.executable, "-m", "labkit", "course", course, "--timeout", CELL_TIMEOUT], cwd=tmp_path)
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    lms = tmp_path / "lms" / "snoop"
    lms.mkdir(parents=True)
    probe = ("import glob, importlib.util, sys\n"
             "print('instructor tools:', importlib.util.find_spec('labkit.instructor'))\n"
             "found = [p for d in sys.path for p in glob.glob(d + '/labkit/instructor/*.json')]\n"
             "print('instructor files:', found)\n"
             "car = None\n")
    for nb_path in sorted((course / "release" / ASSIGNMENT).glob("*.ipynb")):
        nb = nbformat.read(nb_path, as_version=4)
        for cell in nb.cells:
            if cell.metadata.get("nbgrader", {}).get("grade_id") == "task1-answer":
                cell.source = probe
        nbformat.write(nb, lms / nb_path.name)
    proc = _run([fresh_env / "bin" / "python", "-m", "labkit", "grade", course, "--submissions",
                 lms.parent, "--jobs", "1"], **_fresh(fresh_env, tmp_path))
    assert "1 submission(s) graded" in proc.stdout
    graded = nbformat.read(course / "autograded" / "snoop" / ASSIGNMENT / "01-derivation.ipynb", as_version=4)
    text = "".join(o.get("text", "") for c in graded.cells for o in c.get("outputs", []))
    assert "instructor tools: None" in text and "instructor files: []" in text
    import json

    salt = json.loads((ROOT / "labkit" / "instructor" / "fingerprints.json").read_text())["salt"]
    feedback = "".join(p.read_text() for p in (course / "feedback").rglob("*.html"))
    assert salt not in feedback
