"""The student release: ``python -m labkit release DIR [--force]``.

nbgrader's own ``generate_assignment`` turns the source notebooks into student notebooks
(solutions replaced by stubs, outputs cleared, checksums for grading); the check cells have no
hidden part, so each is released exactly as it stands in the source, its hand-in line included
(:mod:`labkit.instructor.nbgrader_course`).  This module runs it in a temporary course folder and
adds what students need to run them::

    DIR/
      notebooks/        the student notebooks
      labkit/           the package, without labkit/instructor
      params.yaml       Table 1
      environment.md    how to set up Python (and constraints.txt, the tested versions)
      pyproject.toml    so that ``pip install -e .`` works in DIR
      README.md         a short guide for students
      .labkit-release   marks DIR as a release and lists the files it wrote, with checksums
                        (so --force replaces only those, and only if unchanged)

With ``variants=SEED`` (``--variants SEED``) the release gives each student their own parameter
set: ``labkit/data/course_variants.json`` holds the seed, and the notebooks ask once for the
student's id (:mod:`labkit.variants`).  The course folder that grades it needs the same seed
(``python -m labkit course COURSE --variants SEED``).

Never included: ``tests/`` (the reference answers), saved model or equation files, notebook
outputs, the variants' expected answers (they live in ``labkit/instructor``). The nonlinear
simulation ships (the notebooks run it, as the course's MATLAB hand-out shipped its nonlinear
model), but without its comments and docstrings: ``labkit/_simcore.py`` (the equations of
motion) is written back from its syntax tree with no comment or docstring left but a one-line
module docstring, and ``labkit/simulation.py`` keeps the docstrings of its public functions
(what ``help()`` shows) but gets a short module docstring and no comments. The code is the same
statement for statement, so it simulates exactly as the source does.

An existing non-empty DIR is only replaced with ``force=True``, only if it is a previous
release, and only if it holds nothing but the files that release wrote, unchanged (anything else
is listed and the command refuses).  The new release is built next to DIR and swapped in at the
end, so a failed build leaves the old one whole; nothing outside DIR is touched.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import shutil
import tempfile
import tomllib
from pathlib import Path

from . import InstructorError, project_root, source_notebooks
from .nbgrader_course import ASSIGNMENT, make_course, run_nbgrader

__all__ = ["make_release", "MARKER"]

MARKER = ".labkit-release"
_MARKER_FORMAT = "labkit-release"

#: modules written without comments, with a new module docstring; True: keep the docstrings of
#: functions and classes
_STRIPPED: dict[str, tuple[str, bool]] = {
    "_simcore.py": ("Simulation core of labkit.simulate (private numeric kernel).", False),
    "simulation.py": (
        "Nonlinear simulation of the car–trailer system, and of the linear model for comparison.\n\n"
        "State ``y = [vx, vyc, Ozc, dGamma, Gamma, X, Y, psi_c]``; inputs ``delta_f``, ``delta_t``,\n"
        "``DeltaM``, ``Fx``, each a constant or a function of ``t`` or of ``(t, y)``; see\n"
        ":func:`simulate` and :func:`simulate_linear`.\n",
        True),
}

#: the release's environment.md: for students only (the sources' environment.md is for
#: instructors and developers and is not copied)
STUDENT_ENVIRONMENT = """\
# Setting up and running the notebooks

You need **Python 3.11 or newer**. Everything installs from PyPI; nothing is compiled.

## JupyterLab on your own computer (recommended)

In this folder:

```bash
python3 -m venv .venv
.venv/bin/pip install -c constraints.txt -e .
.venv/bin/jupyter lab notebooks
```

On Windows the programs are in `.venv\\Scripts\\` instead of `.venv/bin/`. With conda:
`conda create -n labkit python=3.11 pip`, `conda activate labkit`, then the same `pip install`
line (install everything with pip, so the widget packages keep matching versions). Start
JupyterLab again later with `.venv/bin/jupyter lab notebooks`; as root (some containers) add
`--allow-root`.

## A JupyterHub of your course

Open the release's `notebooks/` folder on the hub and pick the kernel your course says (it has
labkit installed). Your id is taken from the hub's user name, so nothing is asked.

## VS Code

Install the Python and Jupyter extensions, create the environment as above, open a notebook and
choose `.venv` as its kernel (*Select Kernel*, top right). The sliders work there too.

## Your student id

In a course where everyone gets their own variant of the parameters, the first notebook you run
asks once for your student id (the one you submit under) and keeps it in
`notebooks/car_trailer_student.txt`; later notebooks read it from there. Where nothing can be
typed into a prompt (papermill, nbclient, `jupyter nbconvert --execute`, some editors), give the
id in the environment variable `LABKIT_STUDENT` instead:

```bash
LABKIT_STUDENT="your id" .venv/bin/jupyter nbconvert --to notebook --execute notebooks/03-stability.ipynb
LABKIT_STUDENT="your id" papermill notebooks/03-stability.ipynb out.ipynb
```

(on Windows: `set LABKIT_STUDENT=your id` first). The id you give there is the one the
notebooks' checks use, so give the id you submit under.

## Running notebooks

Run each notebook from the top (*Run → Run All Cells*), 01 to 05 in order: 01 and 02 save
what the later ones read. A notebook takes from a few seconds to a minute or two, depending on
the computer (the animations and the parameter maps take longest).

## When the sliders do not show

If you see text like `interactive(children=...` or "Error displaying widget": install into the
environment that runs JupyterLab (`pip install -c constraints.txt ipywidgets jupyterlab_widgets`),
restart JupyterLab itself (not only the kernel), reload the page and run the notebook again. A
notebook shown as "not trusted" runs its figures' controls (the animation's buttons) only after
*File → Trust Notebook* or a fresh run.
"""

_README = """\
# Car–trailer lab: student notebooks

These notebooks go with the computer exercise *Stability and control of a car–trailer
system*.  Work through them in order, 01 to 05; each one starts with its goals and what it
builds on.  This folder is your own copy: your answers are saved in the notebooks, and the
notebooks are what you hand in.

## Getting started

With Python 3.11 or newer, in this folder (see `environment.md` for conda, a JupyterHub or
Windows):

```bash
python3 -m venv .venv && .venv/bin/pip install -c constraints.txt -e . && .venv/bin/jupyter lab notebooks
```

This installs the `labkit` package and JupyterLab at the versions the lab is tested with, and
opens JupyterLab on the notebooks; start with `01-derivation.ipynb`.  Later, start JupyterLab
again with `.venv/bin/jupyter lab notebooks`.  As root (in some containers) add `--allow-root`.

## Working through the notebooks

1. Write your answers where a cell says `# YOUR CODE HERE` (delete the line
   `raise NotImplementedError()`) and explain your reasoning where it says `YOUR ANSWER HERE`.
2. The cell after each answer checks it.  A green box means right.  A red message says where
   the mistake is and what kind it is (a sign, a lever arm, units, a missing term, ...), never
   the answer itself.  For a slip that one edit would fix, such as a sign, it first names only
   the equation: run the check again on the same answer and it points closer, to the term.
3. The last cell of notebook 01 saves your equations for notebook 02, and the last cell of
   notebook 02 saves your model for the notebooks after it, so run each one to the end before
   opening the next (*Run → Run All Cells*).  If you change an answer, run that notebook and
   the later ones again.
4. If the figures or sliders look stuck, *Kernel → Restart Kernel and Run All Cells* starts
   the notebook afresh; your answers stay.

`params.yaml` holds the parameters of Table 1; `labkit/` is the Python package the notebooks use.

## The handout's MATLAB files

The exercise text names MATLAB files that this release does not have; each has a counterpart:

- `getLinearSystem.m`: notebook 01 (Task 4) and notebook 02,
  `labkit.LinearModel.from_equations(f)`, `model.matrices(params, vx)`,
  `model.state_space(params, vx)`
- `testLinearSystem.m`: notebook 02 (Task 5b), `labkit.checks.test_point()`,
  `labkit.checks.check_test_point(dx, A, B, f)`
- `dampingRatio.m`: notebook 03, `labkit.stability_sweep(model, params, speeds)`,
  `labkit.plots.plot_damping(sweep)`, `labkit.critical_speed(model, params)`
- `simulation.m` and the nonlinear model function: notebook 03 (the controlled runs in the
  later notebooks), `labkit.simulate(params, v0, t_end, delta_f=labkit.course_sine_steer)`,
  `labkit.plots.plot_time_series(runs)`
- `params.mat`: `params.yaml`, read with `labkit.load_params()`
"""

_README_VARIANTS = """
## Your own parameters

In this course every student works on their own variant of Table 1: the masses, lengths and
tire stiffnesses differ a little from student to student, and so do the critical speeds and
gains you will find.  The first notebook that needs the parameters (notebook 02) asks once for
your student id — the one you submit under (on JupyterHub your user name is taken without
asking) — and keeps it in `notebooks/car_trailer_student.txt` for the other notebooks.  Notebook
02 shows your values next to Table 1; every check in every notebook uses them, and so does the
grading.  Without an id the notebooks run on Table 1 and say so: then your answers are checked
against Table 1 here but graded against your own variant.  A typo in your id? Delete
`notebooks/car_trailer_student.txt` and run notebook 02 again.
"""

_PYPROJECT = """\
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = {name}
version = {version}
description = {description}
requires-python = {python}
dependencies = [
{dependencies}
]

[tool.setuptools.packages.find]
include = ["labkit*"]

[tool.setuptools.package-data]
labkit = ["data/*.json", "data/params.yaml"]
"""


def make_release(dest: str | Path, *, force: bool = False, log=None, variants: str | None = None) -> Path:
    """Write the student release into ``dest`` and return its path.

    The release is built in a new folder next to ``dest`` and only then swapped in, so a build
    that fails (nbgrader, a file that cannot be written) leaves an earlier release in ``dest``
    whole.  The marker file records every file the release wrote, with its checksum: ``force``
    replaces only those, unchanged.

    Parameters
    ----------
    dest : path
        Target folder; created if missing (with the permissions of the user's umask).
    force : bool
        Replace ``dest`` if it holds a previous release and nothing else.
    log : callable, optional
        Called with a sentence about anything left to clean up by hand.
    variants : str, optional
        The course's variant seed: each student works on their own parameter set (the same seed
        must go to ``python -m labkit course COURSE --variants SEED``).  None: Table 1 for all.

    Raises
    ------
    InstructorError
        If ``dest`` is not empty and ``force`` is not set; if it is not empty and not a previous
        release (even with ``force``); if it holds files the previous release did not write, or
        that were changed since (all listed: they would be lost); if it overlaps the project
        itself; if a folder cannot be written; or if nbgrader fails.
    """
    root = project_root()
    dest = Path(dest).expanduser().resolve()
    if variants is not None:
        from labkit.variants import check_seed

        try:
            variants = check_seed(variants, "--variants")
        except ValueError as exc:
            raise InstructorError(str(exc)) from None
    _check_target(dest, root, force)
    build = None
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        build = Path(tempfile.mkdtemp(prefix=f".{dest.name}-building-", dir=dest.parent))
        _build(build, root)
        if variants is not None:
            from .course_variants import write_release_seed

            write_release_seed(build / "labkit", variants)
            (build / "README.md").write_text(_README + _README_VARIANTS, encoding="utf-8")
        _write_marker(build)
        os.chmod(build, 0o777 & ~_umask())  # mkdtemp makes it 0700: use the usual permissions
        _swap(build, dest, log)
    except OSError as exc:
        where = exc.filename or dest
        raise InstructorError(f"cannot write the release into {dest}: {exc.strerror or exc} "
                              f"({where}); nothing in {dest} was changed") from None
    finally:
        if build is not None and build.exists():
            shutil.rmtree(build, ignore_errors=True)
    return dest


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _swap(build: Path, dest: Path, log) -> None:
    """Put ``build`` in place of ``dest``; if that fails, ``dest`` is left as it was."""
    if not dest.exists():
        build.rename(dest)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{dest.name}-previous-", dir=dest.parent))
    old.rmdir()
    dest.rename(old)
    try:
        build.rename(dest)
    except OSError:
        old.rename(dest)
        raise
    try:
        shutil.rmtree(old)
    except OSError as exc:
        if log is not None:
            log(f"the new release is in {dest}; the previous one, moved to {old}, could not be "
                f"deleted ({exc.strerror or exc}): delete it yourself")


def _write_marker(out: Path) -> None:
    files = {p.relative_to(out).as_posix(): _sha256(p) for p in sorted(out.rglob("*"))
             if p.is_file() or p.is_symlink()}
    doc = {"format": _MARKER_FORMAT, "version": 1, "files": files}
    (out / MARKER).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def _sha256(path: Path) -> str:
    if path.is_symlink():
        return "symlink:" + os.readlink(path)
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _recorded_files(dest: Path) -> dict[str, str]:
    try:
        doc = json.loads((dest / MARKER).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        doc = None
    if not isinstance(doc, dict) or doc.get("format") != _MARKER_FORMAT or \
            not isinstance(doc.get("files"), dict):
        raise InstructorError(
            f"{dest} holds a release marker ({MARKER}) without the list of files that release "
            "wrote (an older labkit, or a copied marker), so --force cannot tell your own files "
            "from the release's; move what you want to keep and delete the folder yourself, or "
            "release into a new folder")
    return doc["files"]


def _disposable(rel: str) -> bool:
    """Files Python writes by itself when the release is used (bytecode caches)."""
    return "__pycache__" in rel.split("/") or rel.endswith(".pyc")


def _not_from_release(dest: Path) -> tuple[list[str], list[str]]:
    """(files the previous release did not write, files it wrote that were changed since)."""
    recorded = _recorded_files(dest)
    extra, changed = [], []
    for path in sorted(dest.rglob("*")):
        rel = path.relative_to(dest).as_posix()
        if rel == MARKER or _disposable(rel):
            continue
        if path.is_dir() and not path.is_symlink():
            if not any(r.startswith(rel + "/") for r in recorded) and not any(path.iterdir()):
                extra.append(rel + "/")  # an empty folder someone made
            continue
        if rel not in recorded:
            extra.append(rel)
        elif _sha256(path) != recorded[rel]:
            changed.append(rel)
    return extra, changed


def _listing(names: list[str], limit: int = 15) -> str:
    shown = "\n".join(f"    {n}" for n in names[:limit])
    more = f"\n    ... and {len(names) - limit} more" if len(names) > limit else ""
    return shown + more


def _check_target(dest: Path, root: Path, force: bool) -> None:
    if dest == root or root.is_relative_to(dest):
        raise InstructorError(f"{dest} contains the project itself; choose a separate folder")
    for inner in ("labkit", "notebooks", "tests", ".git"):
        if dest.is_relative_to(root / inner):
            raise InstructorError(f"{dest} is inside the project's {inner}/; choose another folder")
    if dest.exists() and not dest.is_dir():
        raise InstructorError(f"{dest} exists and is not a folder")
    try:
        occupied = dest.exists() and any(dest.iterdir())
    except OSError as exc:
        raise InstructorError(f"{dest} cannot be read ({exc.strerror or exc})") from None
    if occupied:
        if not (dest / MARKER).is_file():
            raise InstructorError(f"{dest} is not empty and is not a labkit release; refusing to "
                                  "write into it (choose an empty or new folder)")
        if not force:
            raise InstructorError(f"{dest} already holds a release; pass --force to replace it")
        extra, changed = _not_from_release(dest)
        if extra or changed:
            parts = []
            if changed:
                parts.append(f"changed since that release was written:\n{_listing(changed)}")
            if extra:
                parts.append(f"not written by that release:\n{_listing(extra)}")
            raise InstructorError(
                f"{dest} holds a previous release, but also files that --force would destroy; "
                "nothing was changed. Files " + "\nFiles ".join(parts) +
                "\nMove them out of the folder (or release into a new folder) and try again")


def _build(out: Path, root: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="labkit-course-") as course:
        make_course(course)
        run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
        released = Path(course) / "release" / ASSIGNMENT
        (out / "notebooks").mkdir()
        for nb in source_notebooks(root):
            shutil.copy2(released / nb.name, out / "notebooks" / nb.name)
    write_package(out, root / "labkit")
    # the students' own set-up page; the sources' environment.md is the instructors' and
    # developers' (nbgrader, the sandbox, the tests) and stays there
    (out / "environment.md").write_text(STUDENT_ENVIRONMENT, encoding="utf-8")
    if (root / "constraints.txt").is_file():  # environment.md installs with -c constraints.txt
        shutil.copy2(root / "constraints.txt", out / "constraints.txt")
    (out / "pyproject.toml").write_text(_pyproject(root), encoding="utf-8")
    (out / "README.md").write_text(_README, encoding="utf-8")


def write_package(out: Path, package: Path) -> None:
    """Write the release's ``labkit/`` (from the package folder ``package``) and ``params.yaml``.

    Everything of the package but ``labkit/instructor`` and bytecode, with the simulation core
    stripped of comments (:data:`_STRIPPED`); ``params.yaml`` is the package's own Table 1.  The
    grader's sandbox runs submissions on exactly this package.
    """
    shutil.copytree(package, out / "labkit", symlinks=False,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "instructor"))
    for name, (docstring, keep) in _STRIPPED.items():
        path = out / "labkit" / name
        path.write_text(strip_source(path.read_text(encoding="utf-8"), docstring,
                                     keep_docstrings=keep), encoding="utf-8")
    shutil.copy2(package / "data" / "params.yaml", out / "params.yaml")


def strip_source(source: str, docstring: str, *, keep_docstrings: bool = False) -> str:
    """``source`` without comments and docstrings, with ``docstring`` as the module docstring.

    Parses the module, removes every string-only statement (docstrings of the module, its classes
    and functions, and strings after assignments) and writes the tree back with
    :func:`ast.unparse`, which drops comments.  With ``keep_docstrings`` only the module
    docstring and comments go.  The result is checked to parse back to the same tree.
    """
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if not isinstance(body, list) or (keep_docstrings and node is not tree):
            continue
        body[:] = [stmt for stmt in body if not _is_string(stmt)] or [ast.Pass()]
    tree.body.insert(0, ast.Expr(ast.Constant(docstring)))
    text = ast.unparse(tree) + "\n"
    if ast.dump(ast.parse(text)) != ast.dump(tree):
        raise InstructorError("stripping comments would change the code; release not written")
    return text


def _is_string(stmt: ast.stmt) -> bool:
    return isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant) and \
        isinstance(stmt.value.value, str)


def _pyproject(root: Path) -> str:
    project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    deps = ",\n".join(f"    {json.dumps(d)}" for d in project["dependencies"])
    return _PYPROJECT.format(
        name=json.dumps(project["name"]), version=json.dumps(project["version"]),
        description=json.dumps(project.get("description", "")),
        python=json.dumps(project.get("requires-python", ">=3.11")), dependencies=deps,
    )
