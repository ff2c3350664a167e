"""Bad inputs and faults, each with what labkit must do: refuse clearly or answer right.

Shared by ``tests/test_reliability.py`` (one test per case) and ``benchmarks/probe_reliability.py``
(reruns the list and prints the classification).  A case is a call on an :class:`Env` (the
reference model, Table 1, a folder holding a FIFO and a saved equations file) and an expectation:

* :class:`Refusal` — an exception of the given type whose message holds every given word (the
  argument's name, its value, the accepted range);
* :class:`Verdict` — a failed :class:`labkit.checks.CheckResult` whose text holds the words;
* :class:`Answer` — a value that a predicate, computed independently, finds right.

:func:`evaluate` classifies what happened: ``clear`` (the expected refusal or verdict),
``handled`` (the right answer), ``unclear`` (another error, a raw numpy warning, a message
without the words), ``silently wrong`` (an answer where a refusal was due, or a wrong answer),
``lost work`` (a file the user wrote was changed); :func:`run` adds ``hang`` (no outcome within
the time limit, the call is run in a forked process and killed).
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import shutil
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import brentq

import labkit
from labkit import checks, lqr, performance, saved_work, studies
from labkit.linear_model import ModelFileError
from labkit.params import ParamsError

from . import reference as R

GOOD = ("clear", "handled")
VERDICTS = ("clear", "handled", "unclear", "silently wrong", "hang", "lost work")


@dataclasses.dataclass(frozen=True)
class Refusal:
    error: type[BaseException]
    words: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Verdict:
    words: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Answer:
    right: Callable[[Any, Env], bool]
    what: str


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    was: str                      # how the probe classified it before labkit handled it
    call: Callable[[Env], Any]
    expect: Refusal | Verdict | Answer
    keeps: Callable[[Env], bool] | None = None   # True while the user's files are intact


@dataclasses.dataclass
class Env:
    model: labkit.LinearModel
    params: labkit.Params
    folder: Path
    crit: labkit.CriticalSpeed
    design_t: lqr.LQRDesign
    design_M: lqr.LQRDesign
    equations_text: str


def make_env(folder: Path) -> Env:
    """The model, Table 1, designs, and a folder with FIFOs and a saved equations file."""
    model, params = R.model(), labkit.load_params()
    folder = Path(folder)
    (folder / "fifos").mkdir(exist_ok=True)
    for name in ("fifo.yaml", saved_work.MODEL_FILE, saved_work.EQUATIONS_FILE,
                 *_ID_FIFOS):
        path = folder / "fifos" / name
        if not path.exists():
            os.mkfifo(path)
    (folder / "saved").mkdir(exist_ok=True)
    saved_work.save_equations(R.equations(), folder / "saved")
    text = (folder / "saved" / saved_work.EQUATIONS_FILE).read_text()
    crit = labkit.critical_speed(model, params)
    return Env(model, params, folder, crit,
               lqr.design(model, params, 30.0, "delta_t", [1.0, 1.0, 1.0, 1.0]),
               lqr.design(model, params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8]), text)


# ---------------------------------------------------------------------------------------------
# independent answers


def _closed_loop_crossing(env: Env, d: lqr.LQRDesign, lo: float, hi: float) -> float:
    """Speed where the fixed-gain closed loop's largest real part crosses zero, by bisection."""
    def worst(v: float) -> float:
        A = lqr.closed_loop_matrix(env.model, env.params, v, d.L, d.inputs)
        return float(np.linalg.eigvals(A).real.max())
    return brentq(worst, lo, hi, xtol=1e-10)


def _boundaries_right(b, env: Env) -> bool:
    # both methods are exact to ~1e-11 m/s; 1e-6 m/s leaves room for their different round-off
    c0 = labkit.critical_speed(env.model, env.params)
    c5 = labkit.critical_speed(env.model, env.params.with_trailer_com(0.5))
    return (c0.kind == "oscillatory" and abs(b.oscillatory[0] - c0.vx) < 1e-6
            and c5.kind == "divergent" and abs(b.divergent[1] - c5.vx) < 1e-6)


def _sweep_right(s, env: Env) -> bool:
    ref = _closed_loop_crossing(env, env.design_M, 100.0, 150.0)
    # the closed loop with ΔM gains in N·m has entries up to ~1e5 and its largest real part
    # crosses zero at only ~3e-3 1/s per m/s, so roundoff in the eigenvalues moves the crossing
    # by up to 2e-6 m/s from one BLAS kernel to another (measured: Haswell, SkylakeX, Prescott);
    # 1e-5 m/s is still four decades below the 0.01 m/s any result is printed to
    return s.critical is not None and abs(s.critical.vx - ref) < 1e-5   # bisection to 1e-10


def _stabilising(d, env: Env) -> bool:
    return isinstance(d, lqr.LQRDesign) and bool(np.all(d.eigenvalues.real < 0))


def _passes(result, env: Env) -> bool:
    return isinstance(result, checks.CheckResult) and result.passed


def _sorted_panel(panel, env: Env) -> bool:
    vx = panel.sliders["vx"]
    return (vx.min, vx.max) == (1.0, 80.0) and list(panel.sweep.speeds) == [1, 10, 30, 50, 80]


def _one_name(s, env: Env) -> bool:
    alone = studies.critical_speed_sensitivities(env.model, env.params, names=["mt"])
    return s.names == ("mt",) and s.elasticity.tolist() == alone.elasticity.tolist()


def _equations_kept(env: Env) -> bool:
    return (env.folder / "saved" / saved_work.EQUATIONS_FILE).read_text() == env.equations_text


# ---------------------------------------------------------------------------------------------
# the cases


def _tuner(**kw):
    def call(env: Env):
        from labkit.widgets import LQRTuner

        return LQRTuner(env.model, env.params, "delta_t", **kw)
    return call


def _explorer(**kw):
    def call(env: Env):
        from labkit.widgets import TrailerExplorer

        return TrailerExplorer(env.model, env.params, **kw)
    return call


def _fifo(name: str) -> Callable[[Env], Path]:
    return lambda env: env.folder / "fifos" / name


# -- issue 24, ids and files --
# The id cases run in a course with variants (a seed in the environment), in a folder of their
# own (the saved id file is looked for in the current folder); everything they change (the
# environment, the folder, labkit.variants' files and caches) is put back afterwards, so a case
# run in this process leaves nothing behind.

from labkit import variants as V  # noqa: E402
from labkit.errors import LabSetupError  # noqa: E402
from labkit.instructor import InstructorError  # noqa: E402
from labkit.instructor import course_variants as CV  # noqa: E402

_ID_SEED = "issue-24-ids"
#: FIFOs made by make_env in its fifos folder: a saved id file, the course's and the release's
#: seed files, a file of ids for `variants --ids`
_ID_FIFOS = (V.STUDENT_FILE, CV.COURSE_VARIANTS, V.COURSE_FILE.name, "ids.txt")


def _case_dir(env: Env, name: str) -> Path:
    folder = env.folder / "ids" / name
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@contextlib.contextmanager
def _id_session(cwd: Path, **variables: str):
    """A course with variants, no id in the environment but ``variables``, ``cwd`` as folder."""
    names = (V.SEED_VARIABLE, V.STUDENT_VARIABLE, V.HUB_VARIABLE)
    before = {n: os.environ.get(n) for n in names}
    here, session = os.getcwd(), V._session
    os.environ[V.SEED_VARIABLE] = _ID_SEED
    for n in names[1:]:
        os.environ.pop(n, None)
    os.environ.update(variables)
    os.chdir(cwd)
    try:
        yield
    finally:
        os.chdir(here)
        V._session = session
        for n, value in before.items():
            if value is None:
                os.environ.pop(n, None)
            else:
                os.environ[n] = value


def _my_variant(folder: Callable[[Env], Path], *, typed: str | None = None, student=None,
                **variables: str) -> Callable[[Env], Any]:
    """``labkit.my_variant(student)`` in ``folder`` (``typed``: what the prompt gets)."""
    def call(env: Env):
        import builtins

        where = folder(env)
        ask = builtins.input
        if typed is not None:
            builtins.input = lambda prompt="": typed
        try:
            with _id_session(where, **variables):
                return V.my_variant(student, ask=typed is not None)
        finally:
            builtins.input = ask
    return call


def _student_file(name: str, content: bytes | None = None, link: str | None = None):
    """A folder of its own whose saved id file holds ``content`` or is a link to ``link``."""
    def folder(env: Env) -> Path:
        where = _case_dir(env, name)
        path = where / V.STUDENT_FILE
        if link is not None and not path.is_symlink():
            path.symlink_to(link)
        elif content is not None:
            path.write_bytes(content)
        return where
    return folder


@contextlib.contextmanager
def _patched(**files: Path):
    """labkit.variants with POOL_FILE / COURSE_FILE replaced (caches cleared before and after)."""
    before = {k: getattr(V, k) for k in files}
    for k, path in files.items():
        setattr(V, k, path)
    V._pool.cache_clear()
    V._numbers.cache_clear()
    seed = os.environ.pop(V.SEED_VARIABLE, None)
    try:
        yield
    finally:
        for k, path in before.items():
            setattr(V, k, path)
        V._pool.cache_clear()
        V._numbers.cache_clear()
        if seed is not None:
            os.environ[V.SEED_VARIABLE] = seed


def _release_seed(make: Callable[[Path], None]) -> Callable[[Env], Any]:
    """``variants.course_seed()`` with the release's seed file made by ``make(path)``."""
    def call(env: Env):
        path = _case_dir(env, f"release-{make.__name__}") / V.COURSE_FILE.name
        if not path.exists() and not path.is_symlink():
            make(path)
        with _patched(COURSE_FILE=path):
            return V.course_seed()
    return call


def _release_seed_at(path: Path):
    with _patched(COURSE_FILE=path):
        return V.course_seed()


def _seed_folder(path: Path) -> None:
    path.mkdir()


def _seed_dev_zero(path: Path) -> None:
    path.symlink_to("/dev/zero")


def _seed_dangling(path: Path) -> None:
    path.symlink_to(path.parent / "nowhere.json")


def _pool_with(change: Callable[[dict], None], name: str) -> Callable[[Env], Any]:
    """``variants.variant(1)`` on a copy of the pool damaged by ``change``."""
    def call(env: Env):
        import json

        doc = json.loads(V.POOL_FILE.read_text(encoding="utf-8"))
        change(doc)
        path = _case_dir(env, f"pool-{name}") / "variants.json"
        path.write_text(json.dumps(doc), encoding="utf-8")
        with _patched(POOL_FILE=path):
            return V.variant(1)
    return call


def _pool_rows_dict(doc: dict) -> None:
    doc["variants"] = {"1": doc["variants"][0]}


def _pool_no_rows(doc: dict) -> None:
    doc["variants"] = []


def _pool_short_row(doc: dict) -> None:
    doc["variants"][0] = doc["variants"][0][:3]


def _pool_renumbered(doc: dict) -> None:
    doc["variants"][0][0] = 7


def _pool_nan(doc: dict) -> None:
    doc["variants"][0][1][0] = float("nan")


def _ids_command(ids=(), id_file: Callable[[Env], Path] | None = None, seed: str | None = _ID_SEED,
                 course: Callable[[Env], Path] | None = None) -> Callable[[Env], Any]:
    """``variants_command`` as ``python -m labkit variants`` calls it."""
    def call(env: Env):
        ids_now = ids(env) if callable(ids) else list(ids)
        return CV.variants_command(seed if course is None else None,
                                   None if course is None else str(course(env)), ids_now,
                                   None if id_file is None else str(id_file(env)), None)
    return call


def _ids_file(name: str, text: str) -> Callable[[Env], Path]:
    def path(env: Env) -> Path:
        out = _case_dir(env, "id-files") / name
        out.write_text(text, encoding="utf-8")
        return out
    return path


def _rows(text: str) -> list[dict]:
    import csv
    import io

    return list(csv.DictReader(io.StringIO(text)))


def _one_row_for_three_spellings(text, env: Env) -> bool:
    rows = _rows(text)
    return [r["student"] for r in rows] == ["Ann"] and \
        rows[0]["variant"] == str(V.number_for("ann", _ID_SEED)) and rows[0]["same_variant_as"] == ""


def _every_id_a_row(text, env: Env) -> bool:
    rows = _rows(text)
    return len(rows) == 10_000 and rows[4321]["student"] == "s4321" and \
        rows[4321]["variant"] == str(V.number_for("s4321", _ID_SEED))


def _import_decomposed(env: Env):
    """A class download with the folder name as macOS writes it (decomposed ë)."""
    from labkit.instructor.submissions import import_submissions

    where = _case_dir(env, "decomposed")
    src = where / "download" / "Zoe\u0308 Åberg"
    src.mkdir(parents=True, exist_ok=True)
    (src / "02-linearisation.ipynb").write_text("{}", encoding="utf-8")
    notes = import_submissions(where / "download", where / "course", ["02-linearisation.ipynb"], {})
    (sid,) = notes
    return sid, V.number_for(sid, _ID_SEED)


def _same_as_typed(got, env: Env) -> bool:
    sid, number = got
    typed = "Zo\u00eb \u00c5berg"   # composed, as typed or given by JupyterHub
    return sid == V.student_id(typed) == "Zo\u00eb_\u00c5berg" and \
        number == V.number_for(typed, _ID_SEED) and (env.folder / "ids" / "decomposed" / "course" /
                                                     "submitted" / sid).is_dir()


def _dotted_capital(env: Env):
    return [V.number_for(s, _ID_SEED) for s in ("\u0130lker", "ilker", "ILKER", "I\u0307lker")]


def _grade_students_with(name: str) -> Callable[[Env], Any]:
    """The students ``grade`` finds in a course whose submitted/ holds ``name`` (made by hand)."""
    def call(env: Env):
        from labkit.instructor.grade import _students

        root = _case_dir(env, f"grade-{len(name)}")
        for folder in ("ann", name):
            (root / "submitted" / folder).mkdir(parents=True, exist_ok=True)
        return _students(root)
    return call


def _import_case_twins(env: Env):
    from labkit.instructor.submissions import import_submissions

    where = _case_dir(env, "case-twins")
    for name in ("Ann", "ann"):
        (where / "download" / name).mkdir(parents=True, exist_ok=True)
        (where / "download" / name / "02-linearisation.ipynb").write_text("{}", encoding="utf-8")
    return import_submissions(where / "download", where / "course", ["02-linearisation.ipynb"], {})
# -- issue 24, instructor side --
# Each case makes a fresh copy of a tiny course built once (per reliability folder) by labkit's
# own make_course; every expected refusal comes before nbgrader or a sandbox runs anything.



class CliRefusal(Exception):
    """What ``python -m labkit ...`` printed on stderr when it exited with an error."""


def _cli(*args: str) -> int:
    import contextlib
    import io

    from labkit.__main__ import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(list(args))
    if code:
        raise CliRefusal(err.getvalue())
    return code


def _course(env: Env, generated: bool = False) -> Path:
    """A fresh copy of a course made by ``make_course``: ``generated`` adds what a graded course
    holds (the release, the grading state, and a gradebook with an empty submission of 'ann')."""
    import shutil
    import tempfile

    courses = env.folder / "courses"
    base = courses / ("generated" if generated else "plain")
    if not base.is_dir():
        _make_base(base, generated)
    copy = Path(tempfile.mkdtemp(prefix="case-", dir=courses)) / "course"
    shutil.copytree(base, copy, symlinks=True)
    return copy


def _make_base(base: Path, generated: bool) -> None:
    import shutil

    from labkit.instructor import grade
    from labkit.instructor.gradebook import Course
    from labkit.instructor.nbgrader_course import ASSIGNMENT, make_course

    tmp = base.with_name(f".{base.name}-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    make_course(tmp)
    if generated:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # nbgrader's SAWarnings are not the case's outcome
            grade._ensure_release(tmp, grade._read_state(tmp))   # generate_assignment, ~8 s
            (tmp / "submitted" / "ann" / ASSIGNMENT).mkdir(parents=True)
            Course(tmp).record_empty("ann")
    tmp.rename(base)


def _grade(prepare, *, course_generated: bool = True, **kw) -> Callable[[Env], Any]:
    """A call that grades a course copy after ``prepare(env, root)`` (which may return a
    submissions path, or a context manager to grade inside)."""
    def call(env: Env):
        import contextlib

        from labkit.instructor.grade import grade_course

        root = _course(env, course_generated)
        got = prepare(env, root)
        submissions = got if isinstance(got, Path) else None
        with got if isinstance(got, contextlib.AbstractContextManager) else contextlib.nullcontext():
            return grade_course(root, submissions, progress=None, **kw)
    return call


class _Unwritable:
    """``path`` cannot be written, even by root: ``chattr +i`` as root, read-only modes otherwise."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        import subprocess

        if os.geteuid() == 0:
            subprocess.run(["chattr", "+i", str(self.path)], check=True)
        else:
            self.mode = self.path.stat().st_mode
            self.path.chmod(self.mode & ~0o222)
        return self

    def __exit__(self, *exc):
        import subprocess

        if os.geteuid() == 0:
            subprocess.run(["chattr", "-i", str(self.path)], check=False)
        else:
            self.path.chmod(self.mode)


def _scribbled_gradebook(env: Env, root: Path) -> None:
    with open(root / "gradebook.db", "r+b") as fh:   # pages after the header overwritten
        fh.seek(2 * 4096)
        fh.write(b"\xa5" * (6 * 4096))


def _gradebook_folder(env: Env, root: Path) -> None:
    (root / "gradebook.db").unlink()
    (root / "gradebook.db").mkdir()


def _other_sqlite(env: Env, root: Path) -> None:
    import sqlite3

    (root / "gradebook.db").unlink()
    with sqlite3.connect(root / "gradebook.db") as db:
        db.execute("CREATE TABLE marks (student TEXT, score REAL)")


def _first_check(root: Path) -> tuple[Path, str]:
    """The first source notebook that has a check cell, and that cell's grade id."""
    import json

    for path in sorted((root / "source" / "car_trailer").glob("*.ipynb")):
        for cell in json.loads(path.read_text(encoding="utf-8"))["cells"]:
            meta = cell.get("metadata", {}).get("nbgrader", {})
            if meta.get("grade") and not meta.get("solution") and cell["cell_type"] == "code":
                return path, meta["grade_id"]
    raise AssertionError("no check cell in the course")


def _older_labkit(env: Env, root: Path) -> None:
    """The course as an earlier labkit made it: one check cell under another id, copied unchanged."""
    import hashlib
    import json

    path, gid = _first_check(root)
    doc = json.loads(path.read_text(encoding="utf-8"))
    for cell in doc["cells"]:
        if cell.get("metadata", {}).get("nbgrader", {}).get("grade_id") == gid:
            cell["metadata"]["nbgrader"]["grade_id"] = gid + "-old"
    path.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    marker = path.parent / ".labkit-course"
    copied = json.loads(marker.read_text(encoding="utf-8"))
    copied["files"][path.name] = hashlib.sha256(path.read_bytes()).hexdigest()
    marker.write_text(json.dumps(copied), encoding="utf-8")


def _gradebook_of_older_labkit(env: Env, root: Path) -> None:
    """Submissions graded on an older labkit's notebooks, then `course --force` put this labkit's in."""
    import json
    import sqlite3

    _, gid = _first_check(root)
    with sqlite3.connect(root / "gradebook.db") as db:
        for table in ("base_cell", "source_cell"):
            db.execute(f"UPDATE {table} SET name = ? WHERE name = ?", (gid + "-old", gid))
    state = json.loads((root / "labkit_grading.json").read_text(encoding="utf-8"))
    state["source"] = "the older labkit's notebooks"
    (root / "labkit_grading.json").write_text(json.dumps(state), encoding="utf-8")


def _missing_notebook(env: Env, root: Path) -> None:
    sorted((root / "source" / "car_trailer").glob("*.ipynb"))[-1].unlink()


def _state_entry(key: str, sid: str, value) -> Callable[[Env, Path], Any]:
    def prepare(env: Env, root: Path):
        import json

        path = root / "labkit_grading.json"
        state = json.loads(path.read_text(encoding="utf-8"))
        state.setdefault(key, {})[sid] = value
        path.write_text(json.dumps(state), encoding="utf-8")
        if key == "imported":   # read only when a class is imported
            lms = root.parent / "lms" / sid
            lms.mkdir(parents=True)
            first = sorted((root / "release" / "car_trailer").glob("*.ipynb"))[0]
            (lms / first.name).write_bytes(first.read_bytes())
            return lms.parent
    return prepare


def _state_folder(env: Env, root: Path) -> None:
    (root / "labkit_grading.json").unlink()
    (root / "labkit_grading.json").mkdir()


def _damaged_zip(env: Env, root: Path) -> Path:
    import zipfile

    path = root.parent / "class.zip"
    first = sorted((root / "release" / "car_trailer").glob("*.ipynb"))[0]
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(first, f"lab1/ann/{first.name}")
        zf.write(first, f"lab1/bo/{first.name}")
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])   # a download cut off halfway
    return path


def _text_file(env: Env, root: Path) -> Path:
    path = root.parent / "notes.txt"
    path.write_text("the class's submissions are in lab1/\n", encoding="utf-8")
    return path


def _execute(name: str, source: str, timeout: int) -> Callable[[Env], Any]:
    def call(env: Env):
        import tempfile

        import nbformat

        from labkit.instructor.execute import execute_notebook

        nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1"),
                                             nbformat.v4.new_code_cell(source),
                                             nbformat.v4.new_code_cell("y = 2")])
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                     "language": "python"}
        path = Path(tempfile.mkdtemp(dir=env.folder)) / name
        nbformat.write(nb, path)
        return execute_notebook(path, timeout=timeout)
    return call


def _course_again(env: Env):
    root = _course(env)
    return _cli("course", str(root))


def _grade_a_file(env: Env):
    import tempfile

    path = Path(tempfile.mkdtemp(dir=env.folder)) / "README.md"
    path.write_text("# my notes\n", encoding="utf-8")
    return _cli("grade", str(path))


UNWRITABLE = ("cannot write", "chmod -R u+w", "Nothing was run")
GRADEBOOK = ("gradebook.db", "cannot be read as nbgrader's gradebook", "mv ", "graded again")
# -- issue 24, costs and public API --


def _batch(Q: Any = None, R: Any = None, *, A: Any = None, B: Any = None) -> Callable[[Env], Any]:
    """``riccati.lqr_batch`` on five speeds of the model (δt), Q = I and R = [[1]] (the shapes it
    documented before it took design's forms too), with one argument replaced."""
    def call(env: Env):
        from labkit import riccati

        a, b = env.model.state_space(env.params, np.linspace(5.0, 45.0, 5))
        return riccati.lqr_batch(a if A is None else A(a), b[..., [1]] if B is None else B(b),
                                 np.eye(4) if Q is None else Q, np.eye(1) if R is None else R)
    return call


def _nan_at(a: np.ndarray) -> np.ndarray:
    a = a.copy()
    a[2, 1, 3] = np.nan
    return a


def _batch_right(batch, env: Env) -> bool:
    """A diagonal Q given as four numbers and R as a number: the gains equal control.lqr's
    (1e-8 relative: the batch's stated agreement), and the closed loops are stable."""
    import control

    a, b = env.model.state_space(env.params, np.linspace(5.0, 45.0, 5))
    b = b[..., [1]]
    K = np.array([control.lqr(a[k], b[k], np.diag([1.0, 2.0, 3.0, 4.0]), np.eye(1) * 0.5,
                              method="scipy")[0] for k in range(5)])
    return bool(batch.accepted.all() and np.all(
        np.linalg.norm(batch.L - K, axis=(1, 2)) <= 1e-8 * np.linalg.norm(K, axis=(1, 2))))


def _runs(env: Env, t_end: float = 5.0, **kw) -> list[labkit.SimulationResult]:
    return [labkit.simulate(env.params, 25.0, t_end, delta_f=labkit.course_sine_steer, **kw)]


def _held_right(report, env: Env) -> bool:
    """An asymmetric pair of limits: the time at a bound, summed here from the run itself."""
    run = _runs(env, feedback=env.design_t, limits={"delta_t": (-0.004, 0.01)})[0]
    held = (run.delta_t >= 0.01 * (1 - 1e-9)) | (run.delta_t <= -0.004 * (1 - 1e-9))
    want = float(np.sum(np.diff(run.t)[held[:-1]]))
    return want > 0 and abs(report.at_limit[0] - want) <= 1e-12 * max(1.0, want)


def _settling_at_end_right(table, env: Env) -> bool:
    """t_from at the run's very end is inside its span: settled at once or never."""
    return bool(np.all((table.settling == 0) | np.isinf(table.settling)))


# -- issue 24, layouts --
# A class folder as an LMS download or unzip leaves it; the import alone (no course, no sandbox).

NB = "02-linearisation.ipynb"


def _layout(name: str, files: tuple[str, ...]) -> Callable[[Env], Any]:
    """import_submissions of a fresh class folder holding ``files`` (paths under DIR); returns
    (notes, refused, the ids that have a copy in submitted/)."""
    def call(env: Env):
        from labkit.instructor.submissions import import_submissions, refused

        where = _case_dir(env, f"layout-{name}")
        shutil.rmtree(where, ignore_errors=True)
        for rel in files:
            (where / "download" / rel).parent.mkdir(parents=True, exist_ok=True)
            (where / "download" / rel).write_text("{}", encoding="utf-8")
        state: dict = {}
        notes = import_submissions(where / "download", where / "course", [NB], state)
        copied = sorted(p.parent.parent.name for p in (where / "course" / "submitted").glob(f"*/*/{NB}"))
        return notes, refused(state), copied
    return call


def _imported_as(ids: list[str], listed: dict[str, str]) -> Callable[[Any, Env], bool]:
    """The import made exactly ``ids`` and listed each path of ``listed`` with that kind."""
    def right(value, env: Env) -> bool:
        notes, refusals, copied = value
        kinds = {r.path: r.kind for r in refusals}
        return sorted(notes) == sorted(ids) and copied == sorted(ids) and \
            all(kinds.get(path) == kind for path, kind in listed.items())
    return right


# -- issue 24, probe findings --
# Families a systematic probe (bad values for each argument of each public function) found
# unclear or silently wrong; one representative of each, with a few more of the same family.


def _swept(env: Env) -> Any:
    return labkit.stability_sweep(env.model, env.params, [10.0, 20.0])


def _short_run(env: Env) -> Any:
    return labkit.simulate(env.params, 20.0, 0.5)


# -- issue 27, class summary --
def _state_top(key: str, value) -> Callable[[Env, Path], Any]:
    """A top-level entry of the grading state changed by hand."""
    def prepare(env: Env, root: Path):
        import json

        path = root / "labkit_grading.json"
        state = json.loads(path.read_text(encoding="utf-8"))
        state[key] = value
        path.write_text(json.dumps(state), encoding="utf-8")
    return prepare


def _nothing(env: Env, root: Path) -> None:
    return None


SW, HANG, UNCLEAR, EXTRA = "silently wrong", "hang", "unclear", "(added)"
E6a = checks.check_critical_speed_estimate


# -- issue 27, roster and due dates --
_CANVAS_HEAD = "Student,ID,SIS User ID,SIS Login ID,Section,Extension\n"


def _roster(text: str, name: str = "roster.csv") -> Callable[[Env], Any]:
    """read_roster on a file of ``text`` in the case's folder (written in the forked child)."""
    def call(env: Env) -> Any:
        from labkit.instructor.roster import read_roster

        folder = env.folder / "rosters"
        folder.mkdir(exist_ok=True)
        (folder / name).write_text(text, encoding="utf-8")
        return read_roster(folder / name)
    return call


def _roster_fifo(env: Env) -> Any:
    from labkit.instructor.roster import read_roster

    folder = env.folder / "rosters"
    folder.mkdir(exist_ok=True)
    if not (folder / "fifo.csv").exists():
        os.mkfifo(folder / "fifo.csv")
    return read_roster(folder / "fifo.csv")


# -- issue 26, tire range --
def _release_unlimited(env: Env, **kw: Any) -> Any:
    """A 15° hitch release under a strong trailer-steering gain, no steering limit."""
    v = env.crit.vx + 3.0
    design = lqr.design(env.model, env.params, v, "delta_t", [1, 100, 100, 1e4])
    return labkit.simulate(env.params, v, 2.0, feedback=design, Gamma0=np.radians(15.0), **kw)


def _stopped_outside_tire_range(run: Any, env: Env) -> bool:
    return (run.status == "tire_range" and run.t_stop < 0.1
            and "outside the tire model's range" in run.message and "trailer axle" in run.message)
# -- issue 25, bounds --
def _judged(gid: str, answers: dict):
    """The grader's verdict on ``answers`` handed in by the check cell ``gid`` (as data)."""
    from labkit.handin import encode
    from labkit.instructor.verdicts import judge_payload

    return judge_payload({"grade_id": gid, "answers": {k: encode(v) for k, v in answers.items()}})


def _refused_as_too_large(name: str):
    """The verdict fails, names the answer ``name`` and says it would expand far too much."""
    def right(verdict, env) -> bool:
        return (not verdict.passed and not verdict.grader_error and f"`{name}`" in verdict.message
                and "far too large once expanded" in verdict.message)
    return right


def _bomb_product_of_powers() -> list:
    import sympy

    S = R.S
    return [sympy.Mul(*[(S.mc + S.vyc + S.Ozc) ** 60] * 10, evaluate=False), R.car[1]]


def _bomb_sum_of_parameters() -> list:
    S = R.S
    P = [S.mc, S.Ic, S.l1c, S.l2c, S.l3c, S.kf, S.kr, S.mt, S.It, S.l1t, S.l2t, S.kt, S.vx]
    f = list(R.equations())
    return [f[0] + sum(P) ** 4 * S.vyc, *f[1:]]


# -- issue 28, grading on a Dask cluster --
def _scheduler_unreachable(env: Env) -> Any:
    from labkit.instructor.cluster import Cluster

    return Cluster("tcp://127.0.0.1:9", timeout=1)   # port 9 (discard): nothing listens


def _scheduler_with_jobs(env: Env) -> Any:
    from labkit.instructor.grade import grade_course

    return grade_course(env.folder / "no-course", scheduler="tcp://127.0.0.1:9", jobs=2, progress=None)


def _worker_without_sandbox(env: Env) -> Any:
    """A one-worker LocalCluster (in this forked process) whose bwrap is missing."""
    from distributed import LocalCluster

    from labkit.instructor import sandbox
    from labkit.instructor.cluster import Cluster

    def probe(*args, **kwargs):
        raise sandbox.SandboxUnavailable("the sandbox tool bubblewrap (command bwrap) is not installed")

    sandbox.probe = probe   # in the forked child only
    package = sandbox.prepare_package(env.folder / "cluster-package")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                      dashboard_address=":0", host="127.0.0.1") as local:
        cluster = Cluster(local.scheduler_address, timeout=30)
        try:
            return cluster.check(package, True)
        finally:
            cluster.close()


CASES: list[Case] = [
    # -- silently wrong -----------------------------------------------------------------------
    Case("6a_speeds_high_to_low", SW, lambda e: E6a(e.crit.vx, e.model, e.params,
                                                     speeds=np.linspace(50, 1, 100)),
         Answer(_passes, "the exact critical speed passes")),
    Case("6a_speeds_one_point", SW, lambda e: E6a(e.crit.vx, e.model, e.params, speeds=[e.crit.vx]),
         Verdict(("could not be analysed", "speeds", "at least 2"))),
    Case("6a_speeds_empty", SW, lambda e: E6a(e.crit.vx, e.model, e.params, speeds=[]),
         Verdict(("could not be analysed", "speeds", "got 0"))),
    Case("6a_speeds_stop_below_the_crossing", SW,
         lambda e: E6a(e.crit.vx, e.model, e.params, speeds=np.linspace(1, 20, 50)),
         Verdict(("stop at 20 m/s", "higher speeds"))),
    Case("boundaries_v_max_2e5", SW,
         lambda e: studies.stability_boundaries(e.model, e.params, "l2t", [0.0, 0.5], v_max=2e5),
         Refusal(ValueError, ("v_max", "200000", "10000"))),
    Case("boundaries_v_max_1e4", EXTRA,
         lambda e: studies.stability_boundaries(e.model, e.params, "l2t", [0.0, 0.5], v_max=1e4),
         Answer(_boundaries_right, "31.89 m/s oscillatory and 37.16 m/s divergent")),
    Case("closed_loop_sweep_to_1e6", SW,
         lambda e: lqr.closed_loop_sweep(e.model, e.params, np.linspace(1, 1e6, 200), e.design_M),
         Refusal(lqr.LQRError, ("speeds[2]", "10051.2", "10000"))),
    Case("closed_loop_sweep_to_1e4", EXTRA,
         lambda e: lqr.closed_loop_sweep(e.model, e.params, np.linspace(1, 1e4, 200), e.design_M),
         Answer(_sweep_right, "the closed-loop critical speed near 125.9 m/s")),
    Case("design_unweighted_mode_on_the_axis", SW,
         lambda e: lqr.design(e.model, e.params, e.crit.vx, "delta_t", [0, 0, 0, 0]),
         Refusal(lqr.LQRError, ("does not stabilise", "imaginary axis", "Q does not weight"))),
    Case("design_delta_t_Q_1e22_unstable", EXTRA,
         lambda e: lqr.design(e.model, e.params, 30.0, "delta_t", [1e22] * 4),
         Refusal(lqr.LQRError, ("not accurate", "Q and R are", "apart"))),
    Case("design_DeltaM_Q_1e30_unstable", EXTRA,
         lambda e: lqr.design(e.model, e.params, 30.0, "DeltaM", [1e30] * 4),
         Refusal(lqr.LQRError, ("Q and R are", "apart"))),
    Case("explorer_unsorted_speeds", SW, _explorer(speeds=[50, 1, 30, 10, 80]),
         Answer(_sorted_panel, "sweep and slider over 1-80 m/s, sorted")),
    # -- hangs --------------------------------------------------------------------------------
    Case("load_params_dev_zero", HANG, lambda e: labkit.load_params("/dev/zero"),
         Refusal(ParamsError, ("/dev/zero", "character device", "regular file"))),
    Case("load_params_fifo", HANG, lambda e: labkit.load_params(_fifo("fifo.yaml")(e)),
         Refusal(ParamsError, ("fifo.yaml", "FIFO", "regular file"))),
    Case("load_params_proc_file", EXTRA, lambda e: labkit.load_params("/proc/self/status"),
         Refusal(ParamsError, ("/proc/self/status",))),
    Case("model_load_fifo", HANG, lambda e: labkit.LinearModel.load(_fifo(saved_work.MODEL_FILE)(e)),
         Refusal(ModelFileError, (saved_work.MODEL_FILE, "FIFO"))),
    Case("load_student_model_fifo", HANG,
         lambda e: saved_work.load_student_model(e.folder / "fifos"),
         Refusal(saved_work.StudentModelFileError, (saved_work.MODEL_FILE, "FIFO", "notebook 02"))),
    Case("load_equations_fifo", HANG, lambda e: saved_work.load_equations(e.folder / "fifos"),
         Refusal(saved_work.StudentModelFileError, (saved_work.EQUATIONS_FILE, "FIFO", "notebook 01"))),
    Case("simulate_1e5_s", HANG,
         lambda e: labkit.simulate(e.params, 25, 1e5, dt=10, delta_f=labkit.course_sine_steer),
         Refusal(ValueError, ("t_end = 100000 s", "max_step", "integrator steps", "shorten t_end"))),
    Case("simulate_1e5_s_large_max_step", EXTRA,
         lambda e: labkit.simulate(e.params, 25, 1e5, dt=10, max_step=100.0),
         Refusal(ValueError, ("t_end = 100000 s", "integrator steps"))),
    Case("scheduled_sweep_10000_speeds", HANG,
         lambda e: lqr.closed_loop_sweep(e.model, e.params, np.linspace(1, 50, 10_000),
                                         e.design_t, scheduled=True),
         Refusal(lqr.LQRError, ("scheduled", "10000 speeds", "1000 allowed"))),
    Case("damping_map_4e6_points", EXTRA,
         lambda e: labkit.damping_map(e.model, e.params, np.linspace(1, 60, 2000), "l2t",
                                      np.linspace(-1, 2, 2000)),
         Refusal(ValueError, ("2000 values", "2000 speeds", "allowed"))),
    Case("boundaries_5000_values", EXTRA,
         lambda e: studies.stability_boundaries(e.model, e.params, "l2t", np.linspace(-1, 2, 5000)),
         Refusal(ValueError, ("values", "5000", "1000 allowed"))),
    # -- unclear ------------------------------------------------------------------------------
    Case("tuner_Q_three_weights", UNCLEAR, _tuner(Q=[1, 1, 1]),
         Refusal(ValueError, ("Q", "shape (4,)", "(3,)"))),
    Case("tuner_speeds_empty", UNCLEAR, _tuner(speeds=[]), Refusal(ValueError, ("speeds", "got 0"))),
    Case("explorer_speeds_empty", UNCLEAR, _explorer(speeds=[]),
         Refusal(ValueError, ("speeds", "got 0"))),
    Case("explorer_l2t_range_reversed", UNCLEAR, _explorer(l2t_range=(1, -1)),
         Refusal(ValueError, ("l2t_range", "low < high", "(1, -1)"))),
    Case("explorer_vx_nan", UNCLEAR, _explorer(vx=float("nan")), Refusal(ValueError, ("vx", "nan"))),
    Case("sensitivities_rel_step_0", UNCLEAR,
         lambda e: studies.critical_speed_sensitivities(e.model, e.params, rel_step=0),
         Refusal(ValueError, ("rel_step", "1e-08", "0.1", "got 0"))),
    Case("sensitivities_unknown_name", UNCLEAR,
         lambda e: studies.critical_speed_sensitivities(e.model, e.params, names=["foo"]),
         Refusal(ValueError, ("names[0]", "'foo'", "mt"))),
    Case("sensitivities_one_name_as_text", UNCLEAR,
         lambda e: studies.critical_speed_sensitivities(e.model, e.params, names="mt"),
         Answer(_one_name, "the elasticity of mt alone")),
    Case("robustness_speeds_empty", UNCLEAR,
         lambda e: performance.robustness_map(e.model, e.params, {"δt": e.design_t}, "l2t",
                                              [0.0, 0.5], []),
         Refusal(ValueError, ("speeds", "got 0"))),
    Case("robustness_designs_list", UNCLEAR,
         lambda e: performance.robustness_map(e.model, e.params, [None], "l2t", [0.0], [1, 50]),
         Refusal(TypeError, ("designs", "mapping", "list"))),
    Case("response_table_array", UNCLEAR,
         lambda e: performance.response_table([np.zeros((10, 4))], ["a"]),
         Refusal(TypeError, ("runs[0]", "SimulationResult", "ndarray"))),
    Case("check_lqr_gain_no_arguments", UNCLEAR, lambda e: checks.check_lqr_gain(),
         Verdict(("could not be analysed", "wrong arguments", "check_lqr_gain(L, Q, model"))),
    Case("check_load_moved_params_none", UNCLEAR,
         lambda e: checks.check_load_moved(e.params.with_trailer_com(0.5), 37.16, "divergent",
                                           e.model, None),
         Verdict(("could not be analysed", "params must be", "NoneType"))),
    Case("check_6a_0d_array", UNCLEAR, lambda e: E6a(np.array(e.crit.vx), e.model, e.params),
         Answer(_passes, "a one-number array is a number")),
    Case("check_load_moved_0d_array", UNCLEAR,
         lambda e: checks.check_load_moved(
             e.params.with_trailer_com(0.5),
             np.array(labkit.critical_speed(e.model, e.params.with_trailer_com(0.5), 200).vx),
             "divergent", e.model, e.params),
         Answer(_passes, "a one-number array is a number")),
    Case("design_vx_1e-3", UNCLEAR, lambda e: lqr.design(e.model, e.params, 1e-3, "delta_t", [1] * 4),
         Answer(_stabilising, "a stabilising design (the slow mode is stable, not unreachable)")),
    Case("design_vx_1e-4", EXTRA, lambda e: lqr.design(e.model, e.params, 1e-4, "delta_t", [1] * 4),
         Refusal(lqr.LQRError, ("vx", "0.001", "0.0001"))),
    Case("design_Q_1e300", UNCLEAR, lambda e: lqr.design(e.model, e.params, 30.0, "delta_t", [1e300] * 4),
         Refusal(lqr.LQRError, ("Q and R are 1.0e+300 apart", "bring them closer"))),
    Case("design_R_1e-300", UNCLEAR,
         lambda e: lqr.design(e.model, e.params, 30.0, "DeltaM", [1e6] * 4, 1e-300),
         Refusal(lqr.LQRError, ("Q and R are", "apart"))),
    Case("bryson_x_max_1e-200", UNCLEAR, lambda e: lqr.bryson([1e-200, 1, 1, 1], 1.0),
         Refusal(lqr.LQRError, ("x_max[0] (vyc)", "1e-200", "too small", "1e-154"))),
    Case("bryson_u_max_1e-200", EXTRA, lambda e: lqr.bryson([1, 1, 1, 1], 1e-200),
         Refusal(lqr.LQRError, ("u_max[0]", "too small"))),
    # -- the same road-speed bound everywhere; nothing the user wrote is lost -----------------
    Case("critical_speed_v_max_2e5", EXTRA, lambda e: labkit.critical_speed(e.model, e.params, 2e5),
         Refusal(ValueError, ("v_max", "10000"))),
    Case("stability_sweep_speed_1e5", EXTRA,
         lambda e: labkit.stability_sweep(e.model, e.params, [10.0, 1e5]),
         Refusal(ValueError, ("speeds[1]", "100000", "10000"))),
    Case("design_vx_2e5", EXTRA, lambda e: lqr.design(e.model, e.params, 2e5, "delta_t", [1] * 4),
         Refusal(lqr.LQRError, ("vx", "200000", "10000"))),
    Case("simulate_v0_2e4", EXTRA, lambda e: labkit.simulate(e.params, 2e4, 1.0),
         Refusal(ValueError, ("v0", "20000", "10000"))),
    Case("check_lqr_gain_bad_vx", EXTRA,
         lambda e: checks.check_lqr_gain(e.design_t.L, [1] * 4, e.model, e.params, "delta_t", vx=-1),
         Verdict(("could not be analysed", "vx", "got -1"))),
    Case("save_equations_refused_keeps_the_file", EXTRA,
         lambda e: saved_work.save_equations(None, e.folder / "saved"),
         Refusal(checks.CheckFailed, ("nothing saved",)), keeps=_equations_kept),
    # -- issue 24, ids and files --
    Case("id_folder_decomposed_is_the_typed_name", SW, _import_decomposed,
         Answer(_same_as_typed, "the id and variant of the composed name Zoë_Åberg")),
    Case("id_dotted_capital_I_same_variant", SW, _dotted_capital,
         Answer(lambda ns, e: len(set(ns)) == 1, "İlker, ilker, ILKER and I+dot: one variant")),
    Case("id_student_file_two_lines", SW,
         _my_variant(_student_file("two-lines", b"ann\nbob\n")),
         Refusal(ValueError, (V.STUDENT_FILE, "more than one line", "delete the file"))),
    Case("id_student_file_1_MB", SW, _my_variant(_student_file("one-mb", b"a" * 2 ** 20)),
         Refusal(ValueError, (V.STUDENT_FILE, "1048576 bytes", "too large"))),
    Case("id_typed_300_characters", SW, _my_variant(_student_file("typed-long"), typed="a" * 300),
         Refusal(ValueError, ("typed", "at most 255", "got 300", "not cut"))),
    Case("id_variants_empty_argument", SW, _ids_command([""]),
         Refusal(InstructorError, ("argument 1", "empty"))),
    Case("id_release_seed_file_fifo", SW,
         lambda e: _release_seed_at(e.folder / "fifos" / V.COURSE_FILE.name),
         Refusal(LabSetupError, (V.COURSE_FILE.name, "FIFO", "release"))),
    Case("id_release_seed_file_folder", SW, _release_seed(_seed_folder),
         Refusal(LabSetupError, (V.COURSE_FILE.name, "is a folder"))),
    Case("id_release_seed_file_dev_zero", SW, _release_seed(_seed_dev_zero),
         Refusal(LabSetupError, (V.COURSE_FILE.name, "character device"))),
    Case("id_student_file_fifo", HANG, _my_variant(lambda e: e.folder / "fifos"),
         Refusal(ValueError, (V.STUDENT_FILE, "FIFO", "regular file"))),
    Case("id_student_file_dev_zero", HANG,
         _my_variant(_student_file("dev-zero", link="/dev/zero")),
         Refusal(ValueError, (V.STUDENT_FILE, "character device"))),
    Case("id_course_seed_file_fifo", HANG, lambda e: CV.course_seed(e.folder / "fifos"),
         Refusal(InstructorError, (CV.COURSE_VARIANTS, "FIFO"))),
    Case("id_variants_course_seed_file_fifo", HANG, _ids_command(course=lambda e: e.folder / "fifos"),
         Refusal(InstructorError, (CV.COURSE_VARIANTS, "FIFO"))),
    Case("id_variants_ids_fifo", HANG, _ids_command(id_file=lambda e: e.folder / "fifos" / "ids.txt"),
         Refusal(InstructorError, ("ids.txt", "FIFO"))),
    Case("id_variants_ids_dev_zero", HANG, _ids_command(id_file=lambda e: Path("/dev/zero")),
         Refusal(InstructorError, ("/dev/zero", "character device"))),
    Case("id_variants_100000_ids", HANG, _ids_command(lambda e: [f"s{k}" for k in range(100_000)]),
         Refusal(InstructorError, ("100000 student ids", "10000 allowed", "--ids"))),
    Case("id_hub_user_300_characters", UNCLEAR,
         _my_variant(_student_file("hub-long"), JUPYTERHUB_USER="h" * 300),
         Refusal(LabSetupError, ("JUPYTERHUB_USER", "at most 255", "not cut"))),
    Case("id_pool_rows_not_a_list", UNCLEAR, _pool_with(_pool_rows_dict, "dict"),
         Refusal(LabSetupError, ("variants.json", "damaged", "not a list"))),
    Case("id_pool_zero_rows", UNCLEAR, _pool_with(_pool_no_rows, "empty"),
         Refusal(LabSetupError, ("variants.json", "zero rows"))),
    Case("id_pool_row_too_short", UNCLEAR, _pool_with(_pool_short_row, "short"),
         Refusal(LabSetupError, ("variants.json", "row 1", "got 3 items"))),
    Case("id_pool_row_renumbered", EXTRA, _pool_with(_pool_renumbered, "renumbered"),
         Refusal(LabSetupError, ("variants.json", "row 1", "number 7"))),
    Case("id_pool_nan_parameter", EXTRA, _pool_with(_pool_nan, "nan"),
         Refusal(LabSetupError, ("variants.json", "row 1's parameters", "finite"))),
    Case("id_release_seed_file_dangling_link", EXTRA, _release_seed(_seed_dangling),
         Refusal(LabSetupError, (V.COURSE_FILE.name, "no such file"))),
    Case("id_grader_variable_only_separators", EXTRA,
         _my_variant(_student_file("grader-bad"), LABKIT_STUDENT="_-_"),
         Refusal(LabSetupError, ("LABKIT_STUDENT", "no letter or digit"))),
    Case("id_argument_with_a_tab", EXTRA, _my_variant(_student_file("tab"), student="ann\tbob"),
         Refusal(ValueError, ("my_variant(student)", "U+0009"))),
    Case("id_argument_empty", EXTRA, _my_variant(_student_file("empty-arg"), student="  "),
         Refusal(ValueError, ("my_variant(student)", "empty"))),
    Case("id_student_file_empty", EXTRA, _my_variant(_student_file("empty-file", b"\n")),
         Refusal(ValueError, (V.STUDENT_FILE, "empty", "delete the file"))),
    Case("id_variants_ids_file_line_3", EXTRA,
         _ids_command(id_file=_ids_file("line3.txt", "ann\nbo\n!!!\n")),
         Refusal(InstructorError, ("line3.txt line 3", "no letter or digit"))),
    Case("id_variants_three_spellings_one_row", EXTRA, _ids_command(["Ann", "ANN", "ann"]),
         Answer(_one_row_for_three_spellings, "one row, Ann, sharing with nobody")),
    Case("id_variants_10000_ids", EXTRA, _ids_command(lambda e: [f"s{k}" for k in range(10_000)]),
         Answer(_every_id_a_row, "10000 rows, each with its own variant")),
    Case("id_devanagari_keeps_its_vowel_sign", EXTRA,
         lambda e: V.student_id("\u0905\u0928\u093f\u0932"),
         Answer(lambda sid, e: sid == "\u0905\u0928\u093f\u0932", "अनिल kept whole (was अन_ल)")),
    Case("id_submissions_folders_differ_in_case", EXTRA, _import_case_twins,
         Refusal(InstructorError, ("'Ann'", "'ann'", "without regard to case", "rename"))),
    Case("id_grade_submitted_folder_without_letters", EXTRA, _grade_students_with("___"),
         Refusal(InstructorError, ("submitted/___", "no letter or digit", "rename the folder"))),
    # -- issue 24, instructor side --
    Case("grade_gradebook_damaged", UNCLEAR, _grade(_scribbled_gradebook),
         Refusal(InstructorError, (*GRADEBOOK, "damaged"))),
    Case("grade_gradebook_damaged_regrade", UNCLEAR, _grade(_scribbled_gradebook, regrade=True),
         Refusal(InstructorError, GRADEBOOK)),
    Case("grade_gradebook_is_a_folder", EXTRA, _grade(_gradebook_folder),
         Refusal(InstructorError, (*GRADEBOOK, "is a folder"))),
    Case("grade_gradebook_other_sqlite", EXTRA, _grade(_other_sqlite),
         Refusal(InstructorError, (*GRADEBOOK, "not nbgrader's gradebook", "no table assignment"))),
    Case("grade_course_folder_read_only", UNCLEAR,
         _grade(lambda e, root: _Unwritable(root), course_generated=False),
         Refusal(InstructorError, (*UNWRITABLE, "into"))),
    Case("grade_records_folder_read_only", EXTRA,
         _grade(lambda e, root: (root / "labkit_grading").mkdir() or _Unwritable(root / "labkit_grading")),
         Refusal(InstructorError, (*UNWRITABLE, "labkit_grading"))),
    Case("grade_gradebook_file_read_only", EXTRA,
         _grade(lambda e, root: _Unwritable(root / "gradebook.db")),
         Refusal(InstructorError, (*UNWRITABLE, "gradebook.db"))),
    Case("grade_course_of_an_older_labkit", UNCLEAR, _grade(_older_labkit, course_generated=False),
         Refusal(InstructorError, ("other notebooks than this labkit's", "only in the course",
                                   "-old", "as an earlier labkit copied it", "--force"))),
    Case("grade_course_missing_a_notebook", EXTRA, _grade(_missing_notebook, course_generated=False),
         Refusal(InstructorError, ("other notebooks", "05-lqr.ipynb is missing", "--force"))),
    Case("grade_gradebook_of_an_older_labkit", UNCLEAR, _grade(_gradebook_of_older_labkit),
         Refusal(InstructorError, ("gradebook.db", "cannot add or remove graded cells", "-old",
                                   "new course folder", "Nothing was run"))),
    Case("grade_state_graded_entry_text", UNCLEAR, _grade(_state_entry("graded", "ann", "done")),
         Refusal(InstructorError, ("labkit_grading.json", "graded['ann']", "'done'",
                                   "Delete that entry", "graded again"))),
    Case("grade_state_folders_entry_text", EXTRA, _grade(_state_entry("folders", "ann", "Ann Lee")),
         Refusal(InstructorError, ("labkit_grading.json", "folders['ann']", "Delete that entry"))),
    Case("grade_state_imported_entry_list", EXTRA, _grade(_state_entry("imported", "ann", ["x"])),
         Refusal(InstructorError, ("labkit_grading.json", "imported['ann']", "Delete that entry",
                                   "remove that folder"))),
    Case("grade_state_is_a_folder", EXTRA, _grade(_state_folder),
         Refusal(InstructorError, ("labkit_grading.json", "not a file", "move it away"))),
    Case("grade_submissions_damaged_zip", UNCLEAR, _grade(_damaged_zip),
         Refusal(InstructorError, ("class.zip", "not a readable zip file", "download it again"))),
    Case("grade_submissions_a_text_file", EXTRA, _grade(_text_file),
         Refusal(InstructorError, ("notes.txt", "not a zip file", "one sub-folder per student"))),
    Case("execute_kernel_died", UNCLEAR,
         _execute("dies.ipynb", "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)", 60),
         Refusal(InstructorError, ("dies.ipynb", "cell 2", "the kernel died", "memory",
                                   "not a time limit"))),
    Case("execute_cell_over_its_limit", EXTRA, _execute("slow.ipynb", "import time\ntime.sleep(60)", 1),
         Refusal(InstructorError, ("slow.ipynb", "cell 2", "limit of 1 s per cell", "--timeout"))),
    Case("course_again_without_force", UNCLEAR, _course_again,
         Refusal(CliRefusal, ("already a course", "python -m labkit course", "--force",
                              "already this labkit's notebooks", "keeps the gradebook"))),
    Case("grade_a_file", UNCLEAR, _grade_a_file,
         Refusal(CliRefusal, ("README.md is a file, not a course folder", "python -m labkit course DIR"))),
    # -- issue 24, costs and public API --
    Case("lqr_batch_R_negative", SW, _batch(R=np.array([[-1.0]])),
         Refusal(lqr.LQRError, ("R must be positive", "got -1"))),
    Case("lqr_batch_Q_negative_definite", SW, _batch(Q=-np.eye(4)),
         Refusal(lqr.LQRError, ("Q[0, 0]", "negative", "zero or positive"))),
    Case("lqr_batch_Q_indefinite", EXTRA,
         _batch(Q=np.array([[1.0, 2, 0, 0], [2, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])),
         Refusal(lqr.LQRError, ("Q must be positive semi-definite", "smallest eigenvalue"))),
    Case("lqr_batch_Q_not_symmetric", SW, _batch(Q=np.eye(4) + np.triu(np.ones((4, 4)), 1)),
         Refusal(lqr.LQRError, ("Q must be symmetric", "Q[0, 1]", "Q[1, 0]"))),
    Case("lqr_batch_A_nan", UNCLEAR, _batch(A=_nan_at),
         Refusal(lqr.LQRError, ("A must be finite", "A[2, 1, 3]", "nan"))),
    Case("lqr_batch_A_one_matrix", UNCLEAR, _batch(A=lambda a: a[0]),
         Refusal(lqr.LQRError, ("A must be", "(n, 4, 4)", "got shape (4, 4)"))),
    Case("lqr_batch_B_other_count", UNCLEAR, _batch(B=lambda b: b[:3, :, [1]]),
         Refusal(lqr.LQRError, ("B must be", "n = 5", "got shape (3, 4, 1)"))),
    Case("lqr_batch_A_text", UNCLEAR, _batch(A=lambda a: "A"),
         Refusal(lqr.LQRError, ("A must be", "4 × 4", "'A'"))),
    Case("lqr_batch_R_text", EXTRA, _batch(R="1"), Refusal(lqr.LQRError, ("R must be", "'1'"))),
    Case("lqr_batch_R_matrix_for_one_input", EXTRA, _batch(R=np.eye(2)),
         Refusal(lqr.LQRError, ("R must be a number for 1 input", "(2, 2)"))),
    Case("lqr_batch_diagonal_Q_and_number_R", EXTRA, _batch(Q=[1.0, 2.0, 3.0, 4.0], R=0.5),
         Answer(_batch_right, "control.lqr's gains at every speed")),
    Case("lqr_batch_200000_problems", EXTRA,
         _batch(A=lambda a: np.zeros((200_000, 4, 4)), B=lambda b: np.zeros((200_000, 4, 1))),
         Refusal(lqr.LQRError, ("lqr_batch", "200000 problems", "100000 allowed",
                                "labkit.riccati.MAX_BATCH"))),
    Case("robustness_map_3000_by_3000", HANG,
         lambda e: performance.robustness_map(e.model, e.params, {"δt": e.design_t}, "l2t",
                                              np.linspace(-0.5, 0.5, 3000), np.linspace(1, 50, 3000)),
         Refusal(ValueError, ("robustness_map", "3000 values", "1000 allowed",
                              "labkit.performance.MAX_CLOSED_LOOPS", "use fewer"))),
    Case("robustness_map_eigenvalue_problems", EXTRA,
         lambda e: performance.robustness_map(e.model, e.params, {"δt": e.design_t, "none": None},
                                              "l2t", np.linspace(-0.5, 0.5, 400),
                                              np.linspace(1, 50, 5000)),
         Refusal(ValueError, ("robustness_map", "5000 speeds", "4000000 eigenvalue problems",
                              "labkit.stability.MAX_MAP_POINTS"))),
    Case("damping_map_names_its_limit", EXTRA,
         lambda e: labkit.damping_map(e.model, e.params, np.linspace(1, 60, 2000), "l2t",
                                      np.linspace(-1, 2, 2000)),
         Refusal(ValueError, ("damping_map:", "1000000 allowed", "labkit.stability.MAX_MAP_POINTS",
                              "use fewer"))),
    Case("stability_sweep_2e6_speeds", EXTRA,
         lambda e: labkit.stability_sweep(e.model, e.params, np.linspace(1, 50, 2_000_000)),
         Refusal(ValueError, ("speeds holds 2000000 speeds", "1000000 allowed",
                              "labkit._validate.MAX_SPEEDS"))),
    Case("response_table_t_from_after_the_run", SW,
         lambda e: performance.response_table(_runs(e), ["open"], t_from=100),
         Refusal(ValueError, ("t_from = 100 s", "runs[0]", "0 s to 5 s"))),
    Case("response_table_t_from_negative", EXTRA,
         lambda e: performance.response_table(_runs(e), ["open"], t_from=-1),
         Refusal(ValueError, ("t_from = -1 s", "runs[0]"))),
    Case("response_table_t_from_at_the_end", EXTRA,
         lambda e: performance.response_table(_runs(e), ["open"], t_from=5.0),
         Answer(_settling_at_end_right, "settled at once or never")),
    Case("effort_report_t_after_after_the_run", EXTRA,
         lambda e: performance.effort_report(_runs(e), ["open"], t_after=100),
         Refusal(ValueError, ("t_after = 100 s", "runs[0]", "0 s to 5 s"))),
    Case("effort_report_limits_negative_number", SW,
         lambda e: performance.effort_report(_runs(e), ["open"], limits=[-5]),
         Refusal(TypeError, ("limits[0]", "None", "dict", "-5"))),
    Case("effort_report_limit_negative_bound", EXTRA,
         lambda e: performance.effort_report(_runs(e, feedback=e.design_t), ["δt"],
                                             limits=[{"delta_t": -5}]),
         Refusal(ValueError, ("limits[0]['delta_t']", "positive", "-5"))),
    Case("effort_report_limit_unknown_input", EXTRA,
         lambda e: performance.effort_report(_runs(e), ["open"], limits=[{"deltat": 0.1}]),
         Refusal(ValueError, ("limits[0]", "'deltat'", "did you mean 'delta_t'"))),
    Case("effort_report_limit_pair", EXTRA,
         lambda e: performance.effort_report(
             _runs(e, feedback=e.design_t, limits={"delta_t": (-0.004, 0.01)}), ["δt"],
             limits=[{"delta_t": (-0.004, 0.01)}]),
         Answer(_held_right, "the time at either bound")),
    Case("tuner_dpi_0", SW, _tuner(dpi=0), Refusal(ValueError, ("LQRTuner: dpi", "20", "got 0"))),
    Case("explorer_dpi_negative", SW, _explorer(dpi=-5),
         Refusal(ValueError, ("TrailerExplorer: dpi", "400", "got -5"))),
    Case("explorer_dpi_nan", UNCLEAR, _explorer(dpi=float("nan")),
         Refusal(ValueError, ("TrailerExplorer: dpi", "finite", "nan"))),
    Case("explorer_delay_negative", EXTRA, _explorer(delay=-1),
         Refusal(ValueError, ("TrailerExplorer: delay", "at least 0", "got -1"))),
    Case("explorer_render_dpi_too_high", EXTRA, _explorer(dpi=400, pixel_ratio=4),
         Refusal(ValueError, ("1600 dots per inch", "800 allowed",
                              "labkit.widgets.panel.MAX_RENDER_DPI"))),
    Case("explorer_100000_speeds", EXTRA, _explorer(speeds=np.linspace(1, 80, 100_000)),
         Refusal(ValueError, ("speeds holds 100000 speeds", "5000 allowed",
                              "labkit.widgets.panel.MAX_PANEL_SPEEDS"))),
    Case("tuner_limit_negative", SW, _tuner(limits={"delta_t": -1}),
         Refusal(ValueError, ("limits['delta_t']", "positive", "got -1"))),
    Case("tuner_limits_not_a_dict", EXTRA, _tuner(limits=[0.1]),
         Refusal(TypeError, ("limits", "dict", "list"))),
    Case("tuner_t_end_1e4", EXTRA, _tuner(t_end=1e4),
         Refusal(ValueError, ("t_end = 10000 s", "every slider move", "60 allowed"))),
    Case("tuner_rtol_1e-15", EXTRA, _tuner(rtol=1e-15), Refusal(ValueError, ("rtol", "1e-10", "1e-15"))),
    Case("animation_fps_1000", EXTRA,
         lambda e: labkit.plots.animate_top_view(_runs(e, t_end=20.0)[0], fps=1000),
         Refusal(ValueError, ("animate_top_view", "2001 frames", "1000 allowed", "lower fps"))),
    # -- issue 24, layouts --
    Case("layout_notebooks_one_folder_deeper", SW,
         _layout("deep", (f"jane/attempt1/{NB}", f"bo/{NB}")),
         Answer(_imported_as(["bo", "jane"], {}), "students jane and bo (not attempt1)")),
    Case("layout_hidden_folder_is_named", SW,
         _layout("hidden", (f".jane/{NB}", f"bo/{NB}")),
         Answer(_imported_as(["bo"], {".jane": "hidden folder"}), "bo imported, .jane listed as hidden")),
    Case("layout_macos_metadata_is_named", EXTRA,
         _layout("macosx", (f"__MACOSX/bo/._{NB}", f"bo/{NB}")),
         Answer(_imported_as(["bo"], {"__MACOSX": "macOS metadata"}), "bo imported, __MACOSX listed")),
    Case("layout_folder_without_notebook_is_named", EXTRA,
         _layout("empty", ("ann/notes.txt", f"bo/{NB}")),
         Answer(_imported_as(["bo"], {"ann": "no notebook"}), "bo imported, ann listed: no notebook")),
    Case("layout_two_attempts_are_refused_by_name", EXTRA,
         _layout("attempts", (f"jane/attempt1/{NB}", f"jane/attempt2/{NB}", f"bo/{NB}")),
         Answer(_imported_as(["bo"], {"jane": "notebooks in several folders"}),
                "bo imported, jane listed with both folders")),
    Case("layout_notebook_loose_in_dir_is_named", EXTRA,
         _layout("loose", (NB, f"bo/{NB}")),
         Answer(_imported_as(["bo"], {NB: "notebook outside a student folder"}),
                "the loose notebook listed")),
    # -- issue 24, probe findings --
    Case("plot_damping_ax_text", UNCLEAR, lambda e: labkit.plots.plot_damping(_swept(e), ax="ax"),
         Refusal(TypeError, ("plot_damping: ax must be a matplotlib Axes", "str"))),
    Case("car_schematic_ax_number", UNCLEAR, lambda e: labkit.plots.car_schematic(5),
         Refusal(TypeError, ("car_schematic: ax must be a matplotlib Axes", "int"))),
    Case("plot_time_series_axes_dict", UNCLEAR,
         lambda e: labkit.plots.plot_time_series(_short_run(e), axes={}),
         Refusal(TypeError, ("plot_time_series: axes", "array of Axes", "dict"))),
    Case("plot_locus_sweep_none", UNCLEAR, lambda e: labkit.plots.plot_locus(None),
         Refusal(TypeError, ("plot_locus: sweep must be a StabilitySweep", "NoneType"))),
    Case("plot_damping_critical_text", UNCLEAR,
         lambda e: labkit.plots.plot_damping(_swept(e), "x"),
         Refusal(TypeError, ("plot_damping: critical must be a CriticalSpeed", "str"))),
    Case("plot_top_view_result_list", UNCLEAR, lambda e: labkit.plots.plot_top_view([1, 2]),
         Refusal(TypeError, ("plot_top_view: result must be a SimulationResult", "list"))),
    Case("plot_top_view_every_text", UNCLEAR,
         lambda e: labkit.plots.plot_top_view(_short_run(e), every="1"),
         Refusal(ValueError, ("plot_top_view: every", "'1'"))),
    Case("plot_time_series_results_none", UNCLEAR, lambda e: labkit.plots.plot_time_series(None),
         Refusal(TypeError, ("results must be a SimulationResult", "NoneType"))),
    Case("plot_min_damping_labels_number", UNCLEAR,
         lambda e: labkit.plots.plot_min_damping([_swept(e)], 5),
         Refusal(TypeError, ("plot_min_damping: labels must be a list of str", "int"))),
    Case("plot_sensitivities_none", UNCLEAR, lambda e: labkit.plots.plot_sensitivities(None, ["a"]),
         Refusal(TypeError, ("plot_sensitivities: sensitivities must be a list of Sensitivities",))),
    Case("animate_fps_true", SW, lambda e: labkit.plots.animate_top_view(_short_run(e), fps=True),
         Refusal(ValueError, ("animate_top_view: fps", "True/False is not a number"))),
    Case("damping_ratio_text", UNCLEAR, lambda e: labkit.damping_ratio(["a", "b"]),
         Refusal(TypeError, ("damping_ratio: eigenvalues must be an array of (complex) numbers",))),
    Case("damping_ratio_right", EXTRA, lambda e: labkit.damping_ratio(np.array([-1 + 2j, -3.0, 0j])),
         Answer(lambda z, e: np.allclose(z, [1 / np.sqrt(5), 1.0, 0.0]), "-Re λ / |λ|, 0 at 0")),
    Case("track_modes_none", UNCLEAR, lambda e: labkit.track_modes(None),
         Refusal(TypeError, ("track_modes: eigenvalues", "None"))),
    Case("steady_state_cornering_params_dict", UNCLEAR,
         lambda e: studies.steady_state_cornering({"mc": 1}),
         Refusal(TypeError, ("params must be a labkit.Params", "dict"))),
    Case("divergence_boundary_model_none", UNCLEAR, lambda e: studies.divergence_boundary(None),
         Refusal(TypeError, ("model must be a labkit.LinearModel", "NoneType"))),
    Case("lane_change_vx_1e300", UNCLEAR, lambda e: labkit.lane_change(1e300)(2.0),
         Refusal(ValueError, ("lane_change: vx", "road speed", "1e+300"))),
    Case("lane_change_duration_1e300", UNCLEAR, lambda e: labkit.lane_change(20.0, 3.5, 1e300)(2.0),
         Refusal(ValueError, ("lane_change: duration", "at most 3600", "1e+300"))),
    Case("simulate_rtol_1e300", SW, lambda e: labkit.simulate(e.params, 20.0, 0.5, rtol=1e300),
         Refusal(ValueError, ("simulate: rtol", "at most 0.1", "1e+300"))),
    Case("simulate_linear_rtol_1", EXTRA,
         lambda e: labkit.simulate_linear(e.model, e.params, 20.0, 0.5, rtol=1.0),
         Refusal(ValueError, ("simulate_linear: rtol", "at most 0.1", "got 1"))),
    Case("robustness_map_trailer_scale_negative", UNCLEAR,
         lambda e: performance.robustness_map(e.model, e.params, {"d": e.design_t}, "trailer_scale",
                                              [-10.0, 1.0], [10.0, 20.0]),
         Refusal(ValueError, ("robustness_map: values[0] = -10", "trailer_scale must be positive"))),
    Case("robustness_map_trailer_scale_1e300", UNCLEAR,
         lambda e: performance.robustness_map(e.model, e.params, {"d": e.design_t}, "trailer_scale",
                                              [1.0, 1e300], [10.0, 20.0]),
         Refusal(ValueError, ("robustness_map: values[1] = 1e+300", "at most 1000",
                              "labkit.performance.MAX_TRAILER_SCALE"))),
    Case("parse_params_nul", UNCLEAR,
         lambda e: labkit.params.parse_params("mc: 1\x00", "probe.yaml"),
         Refusal(ParamsError, ("probe.yaml", "not valid YAML", "#x0000"))),
    Case("load_equations_folder_number", UNCLEAR, lambda e: saved_work.load_equations(5),
         Refusal(TypeError, ("folder must be a folder name", "int 5"))),
    Case("variant_float_shows_value", UNCLEAR, lambda e: V.variant(2.5),
         Refusal(TypeError, ("variant: number must be a whole number", "2.5"))),
    # -- issue 27, roster and due dates --
    Case("roster_canvas_without_id_column", EXTRA,
         _roster("Student,SIS Login ID,Section\n\"Doe, Jane\",jdoe,A\n"),
         Refusal(InstructorError, ("roster.csv", "line 1", "no column 'ID'", "Student, ID"))),
    Case("roster_one_id_on_two_rows", EXTRA,
         _roster(_CANVAS_HEAD + "\"Doe, Jane\",1,,jdoe,A,\n\"Doe, J\",2,,JDoe,A,\n"),
         Refusal(InstructorError, ("roster.csv, line 3", "column 'SIS Login ID'", "'JDoe'", "line 2"))),
    Case("roster_extension_without_unit", EXTRA,
         _roster(_CANVAS_HEAD + "\"Doe, Jane\",1,,jdoe,A,3\n"),
         Refusal(InstructorError, ("line 2", "column 'Extension'", "'3'", "hours or days"))),
    Case("roster_fifo", EXTRA, _roster_fifo, Refusal(InstructorError, ("--roster", "fifo.csv", "FIFO"))),
    Case("roster_unknown_layout", EXTRA, _roster("Name,Mail\nJane,j@x\n"),
         Refusal(InstructorError, ("roster.csv, line 1", "not a roster layout", "Canvas", "Moodle"))),
    Case("duedate_without_zone", EXTRA,
         lambda e: __import__("labkit.instructor.roster", fromlist=["x"]).parse_duedate("2026-12-01T23:59"),
         Refusal(InstructorError, ("--duedate", "'2026-12-01T23:59'", "no time zone", "+01:00"))),
    Case("timestamp_not_a_time", EXTRA,
         lambda e: __import__("labkit.instructor.roster", fromlist=["x"]).submission_time(
             "last friday-ish", "jdoe/timestamp.txt"),
         Refusal(InstructorError, ("jdoe/timestamp.txt", "'last friday-ish'", "not a time"))),
    # -- issue 26, tire range --
    Case("simulate_steering_beyond_tire_range", SW, lambda e: _release_unlimited(e),
         Answer(_stopped_outside_tire_range, "stops at once: the trailer axle's slip passes 90°")),
    Case("simulate_saturating_tire_no_range_stop", EXTRA,
         lambda e: _release_unlimited(e, tire="saturating"),
         Answer(lambda run, e: run.status != "tire_range", "the bounded tire has no range stop")),
    # -- issue 25, bounds --
    Case("bomb_power_640_task3a", HANG,
         lambda e: _judged("task3a-check", {"Ozt_expr": (R.S.Ozc + R.S.dGamma + R.S.vyc) ** 640}),
         Answer(_refused_as_too_large("Ozt_expr"), "refused by name before sympy expands it")),
    Case("bomb_product_of_powers_task1", HANG,
         lambda e: _judged("task1-check", {"car": _bomb_product_of_powers()}),
         Answer(_refused_as_too_large("car"), "refused by name before sympy expands it")),
    Case("bomb_sum_of_13_parameters_to_the_4th_task4", HANG,
         lambda e: _judged("task4-check", {"f": _bomb_sum_of_parameters()}),
         Answer(_refused_as_too_large("f"), "refused by name before sympy expands it")),
    Case("honest_task4_within_the_bounds", EXTRA,
         lambda e: _judged("task4-check", {"f": list(R.equations())}),
         Answer(lambda v, e: v.passed, "the reference equations still pass")),
    # -- issue 27, class summary --
    Case("grade_pass_mark_above_the_points", EXTRA, _grade(_nothing, pass_mark=1000),
         Refusal(InstructorError, ("--pass-mark 1000", "above the assignment's", "points",
                                   "default: half the points"))),
    Case("grade_pass_mark_negative", EXTRA, _grade(_nothing, pass_mark=-2),
         Refusal(InstructorError, ("--pass-mark must be a number of points, 0 or more", "-2"))),
    Case("grade_state_pass_mark_text", EXTRA, _grade(_state_top("pass_mark", "half")),
         Refusal(InstructorError, ("labkit_grading.json", "'pass_mark'", "'half'", "delete that entry",
                                   "--pass-mark POINTS"))),
    # -- issue 28, grading on a Dask cluster --
    Case("grade_scheduler_unreachable", UNCLEAR, _scheduler_unreachable,
         Refusal(InstructorError, ("--scheduler tcp://127.0.0.1:9", "no Dask scheduler answered within 1 s",
                                   "firewall", "tcp://HOST:8786"))),
    Case("grade_scheduler_with_jobs", EXTRA, _scheduler_with_jobs,
         Refusal(InstructorError, ("--scheduler and --jobs 2 cannot go together", "drop --jobs"))),
    Case("grade_scheduler_worker_without_sandbox", UNCLEAR, _worker_without_sandbox,
         Refusal(InstructorError, ("1 of 1 worker(s) cannot grade", "nothing was sent", "tcp://127.0.0.1:",
                                   "cannot run a sandbox", "bubblewrap", "every worker needs bubblewrap"))),
]


# ---------------------------------------------------------------------------------------------
# the contract of every check: wrong arity, None, wrong types give a failed result, never raise


def contract_cases() -> list[Case]:
    """For every ``check_*`` of ``labkit.checks.__all__``: no arguments, one too many, an unknown
    keyword, and None or an object in place of each argument (the others right or None)."""
    import inspect

    out = []
    for name in sorted(n for n in checks.__all__ if n.startswith("check_")):
        check = getattr(checks, name)
        parameters = inspect.signature(check).parameters
        # the arguments a call can give by position (keyword-only ones, such as variant, keep
        # their defaults)
        arguments = [a for a, p in parameters.items() if p.kind in (p.POSITIONAL_ONLY,
                                                                     p.POSITIONAL_OR_KEYWORD)]
        out += [
            Case(f"{name}()", "contract", lambda e, c=check: c(),
                 Verdict(("could not be analysed", "wrong arguments", name))),
            Case(f"{name}(one too many)", "contract",
                 lambda e, c=check, a=arguments: c(*_good(e, a), 1, 2, 3),
                 Verdict(("could not be analysed", "wrong arguments"))),
            Case(f"{name}(bogus=1)", "contract",
                 lambda e, c=check, a=arguments: c(*_good(e, a), bogus=1),
                 Verdict(("could not be analysed", "bogus"))),
        ]
        for k, arg in enumerate(arguments):
            for bad, label in ((None, "None"), (object(), "object()"), ("text", "'text'")):
                if bad is None and parameters[arg].default is None:
                    continue   # None is that argument's default: a right value
                words = (arg,) if arg in ("model", "params", "speeds", "vx", "actuator") else ()
                out.append(Case(f"{name}({arg}={label})", "contract",
                                lambda e, c=check, a=arguments, k=k, b=bad: c(*_replaced(e, a, k, b)),
                                Verdict(words)))
    return out


def _good(env: Env, arguments: list[str]) -> list[Any]:
    """Right values for the set-up arguments (model, params ...), a wrong-but-valid answer else."""
    known = {"model": env.model, "params": env.params, "actuator": "delta_t", "vx": 30.0,
             "speeds": None, "Q": [1.0, 1.0, 1.0, 1.0]}
    return [known.get(a, 1.0) for a in arguments]


def _replaced(env: Env, arguments: list[str], k: int, bad: Any) -> list[Any]:
    values = _good(env, arguments)
    values[k] = bad
    return values


# ---------------------------------------------------------------------------------------------
# classification


def evaluate(case: Case, env: Env) -> tuple[str, str]:
    """``(verdict, detail)`` for one case, run here."""
    expect = case.expect
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            value = case.call(env)
        except Exception as exc:  # noqa: BLE001 - what went wrong is the finding
            text = f"{type(exc).__name__}: {exc}"
            ok = isinstance(expect, Refusal) and isinstance(exc, expect.error) and \
                all(w in str(exc) for w in expect.words)
            verdict = "clear" if ok else "unclear"
        else:
            text = _summary(value)
            if isinstance(expect, Refusal):
                verdict = "silently wrong"      # an answer where a refusal was due
            elif isinstance(expect, Verdict):
                if not isinstance(value, checks.CheckResult):
                    verdict = "unclear"
                elif value.passed:
                    verdict = "silently wrong"
                else:
                    raw = any(f"{e}:" in str(value) for e in ("TypeError", "AttributeError",
                                                              "IndexError", "KeyError"))
                    ok = all(w in str(value) for w in expect.words) and not raw
                    verdict = "clear" if ok else "unclear"
            else:
                verdict = "handled" if expect.right(value, env) else "silently wrong"
    noisy = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    if noisy and verdict in GOOD:
        verdict, text = "unclear", f"a raw warning: {noisy[0]}; {text}"
    if case.keeps is not None and not case.keeps(env):
        verdict = "lost work"
    return verdict, text


def run(case: Case, env: Env, timeout: float = 60.0) -> tuple[str, str, float]:
    """``(verdict, detail, seconds)``, the case run in a forked process killed after ``timeout``."""
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    start = time.perf_counter()
    child = ctx.Process(target=_child, args=(case, env, send), daemon=True)
    child.start()
    send.close()
    got = receive.poll(timeout)
    seconds = time.perf_counter() - start
    if got:
        try:
            verdict, text = receive.recv()
        except EOFError:
            verdict, text = "unclear", "the process died without an answer"
    else:
        verdict, text = "hang", f"no outcome within {timeout:g} s (killed)"
    if child.is_alive():
        child.kill()
    child.join()
    receive.close()
    return verdict, text, seconds


def _child(case: Case, env: Env, send) -> None:
    try:
        send.send(evaluate(case, env))
    finally:
        send.close()
        os._exit(0)   # no atexit handlers of the parent (pytest) in the child


def _summary(value: Any) -> str:
    text = repr(value) if not hasattr(value, "widget") else type(value).__name__
    return text if len(text) <= 300 else text[:297] + "..."
