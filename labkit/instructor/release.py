"""The student release: ``python -m labkit release DIR [--force]``.

nbgrader's own ``generate_assignment`` turns the source notebooks into student notebooks
(solutions replaced by stubs, hidden tests removed, outputs cleared, checksums for grading);
this module runs it in a temporary course folder and adds what students need to run them::

    DIR/
      notebooks/        the student notebooks
      labkit/           the package, without labkit/instructor
      params.yaml       Table 1
      environment.md    how to set up Python (and constraints.txt, the tested versions)
      pyproject.toml    so that ``pip install -e .`` works in DIR
      README.md         a short guide for students
      .labkit-release   marks DIR as a release (so --force knows what it may replace)

Never included: ``tests/`` (the reference answers), saved model or equation files, notebook
outputs.  The nonlinear simulation ships (the notebooks run it, as the course's MATLAB hand-out
shipped its nonlinear model), but without its comments and docstrings: ``labkit/_simcore.py``
(the equations of motion) is written back from its syntax tree with no comment or docstring left
but a one-line module docstring, and ``labkit/simulation.py`` keeps the docstrings of its public
functions (what ``help()`` shows) but gets a short module docstring and no comments.  The code is
the same statement for statement, so it simulates exactly as the source does.

An existing non-empty DIR is only replaced with ``force=True``, and only if it is a previous
release; nothing outside DIR is touched.
"""

from __future__ import annotations

import ast
import json
import shutil
import tempfile
import tomllib
from pathlib import Path

from . import InstructorError, project_root, source_notebooks
from .nbgrader_course import ASSIGNMENT, make_course, run_nbgrader

__all__ = ["make_release", "MARKER"]

MARKER = ".labkit-release"

#: modules written without comments, with a new module docstring; True: keep the docstrings of
#: functions and classes
_STRIPPED: dict[str, tuple[str, bool]] = {
    "_simcore.py": ("Simulation core of labkit.simulate (private numeric kernel).", False),
    "simulation.py": (
        "Nonlinear simulation of the car–trailer system, and of the linear model for comparison.\n\n"
        "State ``y = [vx, vy, Ozc, dGamma, Gamma, X, Y, psi_c]``; inputs ``delta_f``, ``delta_t``,\n"
        "``DeltaM``, ``Fx``, each a constant or a function of ``t`` or of ``(t, y)``; see\n"
        ":func:`simulate` and :func:`simulate_linear`.\n",
        True),
}

_README = """\
# Car–trailer lab: student notebooks

These notebooks go with the computer exercise *Stability and control of a car–trailer
system*.  Work through them in order; each one starts with its goals and what it builds on.

1. Set up Python as described in `environment.md`, then, in this folder, run
   `pip install -c constraints.txt -e .` so that the notebooks find the `labkit` package.
2. Start JupyterLab in this folder (`jupyter lab`) and open `notebooks/01-derivation.ipynb`.
3. Write your answers where a cell says `# YOUR CODE HERE` (delete the line
   `raise NotImplementedError()`) and explain your reasoning where it says
   `YOUR ANSWER HERE`.  The cell after each answer checks it: a green box means right, a red
   message says which equation or term to look at again.
4. The last cell of notebook 01 saves your equations for notebook 02, and the last cell of
   notebook 02 saves your model for the notebooks after it, so run each one to the end before
   opening the next.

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
labkit = ["data/*.json"]
"""


def make_release(dest: str | Path, *, force: bool = False) -> Path:
    """Write the student release into ``dest`` and return its path.

    Parameters
    ----------
    dest : path
        Target folder; created if missing.
    force : bool
        Replace ``dest`` if it holds a previous release.

    Raises
    ------
    InstructorError
        If ``dest`` is not empty and ``force`` is not set, if it is not empty and not a previous
        release (even with ``force``), if it overlaps the project itself, or if nbgrader fails.
    """
    root = project_root()
    dest = Path(dest).expanduser().resolve()
    _check_target(dest, root, force)
    dest.parent.mkdir(parents=True, exist_ok=True)
    build = Path(tempfile.mkdtemp(prefix=f".{dest.name}-building-", dir=dest.parent))
    try:
        _build(build, root)
        if dest.exists():
            shutil.rmtree(dest)  # checked above: empty or a previous release
        build.rename(dest)
    except BaseException:
        shutil.rmtree(build, ignore_errors=True)
        raise
    return dest


def _check_target(dest: Path, root: Path, force: bool) -> None:
    if dest == root or root.is_relative_to(dest):
        raise InstructorError(f"{dest} contains the project itself; choose a separate folder")
    for inner in ("labkit", "notebooks", "tests", ".git"):
        if dest.is_relative_to(root / inner):
            raise InstructorError(f"{dest} is inside the project's {inner}/; choose another folder")
    if dest.exists() and not dest.is_dir():
        raise InstructorError(f"{dest} exists and is not a folder")
    if dest.exists() and any(dest.iterdir()):
        if not (dest / MARKER).is_file():
            raise InstructorError(f"{dest} is not empty and is not a labkit release; refusing to "
                                  "write into it (choose an empty or new folder)")
        if not force:
            raise InstructorError(f"{dest} already holds a release; pass --force to replace it")


def _build(out: Path, root: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="labkit-course-") as course:
        make_course(course)
        run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
        released = Path(course) / "release" / ASSIGNMENT
        (out / "notebooks").mkdir()
        for nb in source_notebooks(root):
            shutil.copy2(released / nb.name, out / "notebooks" / nb.name)
    shutil.copytree(root / "labkit", out / "labkit",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "instructor"))
    for name, (docstring, keep) in _STRIPPED.items():
        path = out / "labkit" / name
        path.write_text(strip_source(path.read_text(encoding="utf-8"), docstring,
                                     keep_docstrings=keep), encoding="utf-8")
    shutil.copy2(root / "params.yaml", out / "params.yaml")
    env = root / "environment.md"
    if not env.is_file():
        raise InstructorError(f"{env} is missing; the release needs it to tell students how to "
                              "set up Python")
    shutil.copy2(env, out / "environment.md")
    if (root / "constraints.txt").is_file():  # environment.md installs with -c constraints.txt
        shutil.copy2(root / "constraints.txt", out / "constraints.txt")
    (out / "pyproject.toml").write_text(_pyproject(root), encoding="utf-8")
    (out / "README.md").write_text(_README, encoding="utf-8")
    (out / MARKER).write_text("labkit student release\n", encoding="utf-8")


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
