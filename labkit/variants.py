"""Per-student parameter variants: every student their own Table 1, from a vetted pool.

A course may give each student their own parameter set.  The sets come from a pool generated
once from the instructor's reference model (``python -m tests.make_variants``) and shipped as
``labkit/data/variants.json``; each was checked when the pool was made: an oscillatory critical
speed of 20–45 m/s with the load over the axle (Task 6a), a divergent one with the load moved
forward to the variant's own ``load_l2t`` (Task 6b), a lower one again for a heavier trailer
(Task 6c), and both LQR designs of notebook 05's suggested weights stabilising 1–50 m/s (Task 7).
The pool holds each variant's parameters, its Task 6b load position and its Task 5b
``dx_correct`` — nothing a student could not compute, and no expected answer (the expected
critical speeds and gains stay with the instructor, ``labkit/instructor/variants_expected.json``).

Variant 0 is Table 1 itself (``params.yaml``), the course's default.  A student's variant is
chosen deterministically from the course's *seed* and the student id (:func:`number_for`); it is
never 0.  Where the seed comes from: the environment variable ``LABKIT_VARIANTS_SEED`` (the
grader's sandbox sets it; an instructor may set it to see a student's notebooks), else
``labkit/data/course_variants.json``, which ``python -m labkit release DIR --variants SEED``
writes into the student release.  Without a seed (the project checkout, a release made without
``--variants``) everyone works on Table 1, exactly as before variants existed.

In the notebooks, :func:`my_variant` picks the session's variant once per kernel; the student id
is, in this order: the argument, ``LABKIT_STUDENT`` (set by the grader for each submission),
the id typed earlier (saved in :data:`STUDENT_FILE` in the notebooks' folder), JupyterHub's
user name (``JUPYTERHUB_USER``), or asked for with ``input()`` and saved.  The checks of Task 5b
take the session's variant (:func:`current`); those of Tasks 6b and 6c find the load position
from the parameters they are given (:func:`load_l2t_for`).  The grader never relies on the
session: it judges every submission on the variant of its folder's student id.

Student ids are compared as the grader makes them from submission folders (:func:`student_id`)
and without regard to case: ``"Zoë Åberg"``, ``"zoë_åberg"`` and ``"ZOË ÅBERG"`` get one variant.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ._validate import read_json_file
from .errors import LabSetupError
from .params import PARAMETER_INFO, Params, load_params

__all__ = ["Variant", "my_variant", "current", "variant", "for_student", "number_for",
           "course_seed", "pool_size", "load_l2t_for", "number_of", "student_id", "check_seed",
           "POOL_FILE", "COURSE_FILE", "STUDENT_FILE", "STUDENT_VARIABLE", "SEED_VARIABLE",
           "HUB_VARIABLE", "LOAD_L2T"]

_DATA = Path(__file__).resolve().parent / "data"
#: the vetted pool (variants 1 … N): parameters, Task 6b load position, Task 5b dx_correct
POOL_FILE = _DATA / "variants.json"
#: the course's seed, in a release made with ``--variants SEED`` (absent: Table 1 for everyone)
COURSE_FILE = _DATA / "course_variants.json"
#: where the id a student typed is kept, in the notebooks' folder
STUDENT_FILE = "car_trailer_student.txt"
STUDENT_VARIABLE = "LABKIT_STUDENT"
SEED_VARIABLE = "LABKIT_VARIANTS_SEED"
HUB_VARIABLE = "JUPYTERHUB_USER"
#: Task 6b's load position for Table 1 [m] (CoM ahead of the trailer axle, L_t kept)
LOAD_L2T = 0.5

POOL_FORMAT = "labkit-variants"
COURSE_FORMAT = "labkit-course-variants"
_MAX_SEED = 200          # characters of a seed
_MAX_ID = 255            # characters of a student id (a folder name's limit)


@dataclasses.dataclass(frozen=True, eq=False)
class Variant:
    """One student's parameter set.

    Attributes
    ----------
    number : int
        0 for Table 1, else the variant's number in the pool (1 … :func:`pool_size`).
    params : Params
        The twelve parameters (``l2t = 0``: the load over the axle, as in Table 1).
    load_l2t : float
        Task 6b's load position [m]: the CoM that far ahead of the trailer axle, L_t kept.
    dx_correct : ndarray, shape (4,)
        Task 5b's expected derivative at the course's test point, for these parameters.
    student : str or None
        The student id it was chosen for (None: no id, or a course without variants).
    seeded : bool
        True when the course gives each student a variant (it has a seed).
    """

    number: int
    params: Params
    load_l2t: float
    dx_correct: np.ndarray
    student: str | None = None
    seeded: bool = False

    def headline(self) -> str:
        """One sentence: whose parameters these are."""
        if not self.seeded:
            return "Parameters: Table 1, the same for everyone (this course has no per-student variants)"
        if self.student is None:
            return ("No student id given: these notebooks use Table 1, not your own parameters. "
                    "Run this cell again and give the id you submit under when asked, or write it "
                    "into the cell, labkit.my_variant(\"your-id\"), and run the notebook again "
                    "(the id is kept for the other notebooks)")
        return (f"Parameters of student {self.student}: variant {self.number} of {pool_size()} "
                "(your own values in the table next to Table 1; every check uses them)")

    def rows(self) -> list[tuple[str, str, float, float, str]]:
        """(name, unit, Table 1, this variant, description) for each parameter."""
        table1 = load_params()
        return [(name, unit, getattr(table1, name), getattr(self.params, name), text)
                for name, (unit, text) in PARAMETER_INFO.items()]

    def table(self) -> str:
        """The parameters as a text table, this variant's next to Table 1 when it differs."""
        own = self.number != 0
        head = f"{'':5}{'unit':8}{'Table 1':>10}" + (f"{'yours':>10}" if own else "") + "   "
        lines = [self.headline(), head + "description"]
        for name, unit, t1, mine, text in self.rows():
            lines.append(f"{name:5}{unit:8}{t1:>10g}" + (f"{mine:>10g}" if own else "") + f"   {text}")
        load = f"l2t = {self.load_l2t:g} m" + (f" (Table 1: {LOAD_L2T:g} m)" if own else "")
        lines.append(f"Task 6b moves the trailer's load forward to {load}, L_t kept")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()

    def __repr__(self) -> str:
        return self.table()

    def _repr_html_(self) -> str:
        import html

        own = self.number != 0
        cells = "".join(
            f"<tr><td><code>{n}</code></td><td>{html.escape(u)}</td><td>{t1:g}</td>"
            + (f"<td><b>{mine:g}</b></td>" if own else "") + f"<td>{html.escape(d)}</td></tr>"
            for n, u, t1, mine, d in self.rows())
        head = "<th>parameter</th><th>unit</th><th>Table 1</th>" + ("<th>yours</th>" if own else "") \
            + "<th>description</th>"
        load = f"<i>l</i><sub>2,t</sub> = {self.load_l2t:g} m" + \
            (f" (Table 1: {LOAD_L2T:g} m)" if own else "")
        return (f"<div class='labkit-variant'><p><b>{html.escape(self.headline())}</b></p>"
                f"<table><tr>{head}</tr>{cells}</table><p>Task 6b moves the trailer's load forward "
                f"to {load}, L<sub>t</sub> kept.</p></div>")


# -- choosing -----------------------------------------------------------------------------------

_session: Variant | None = None


def my_variant(student: str | None = None, *, ask: bool = True) -> Variant:
    """The parameters this notebook works on, chosen once per kernel (see the module docstring).

    In a course without variants: Table 1, whatever the id.  Otherwise the variant of the student
    id (the argument, ``LABKIT_STUDENT``, the saved id, ``JUPYTERHUB_USER``, or asked for when
    ``ask`` and none is known); without an id, Table 1, with a sentence saying so.  Prints one
    line in a course with variants.  The checks of this kernel use the variant chosen here.

    Parameters
    ----------
    student : str, optional
        Your student id (as you submit under); saved for the other notebooks.
    ask : bool
        Ask with ``input()`` when no id is known (only in a course with variants).
    """
    global _session
    if student is not None and not isinstance(student, str):
        raise TypeError(f"my_variant: student must be your student id as text, got "
                        f"{type(student).__name__}")
    seed = course_seed()
    if seed is None:
        _session = variant(0)
        return _session
    sid = _resolve(student, ask=ask)
    _session = for_student(sid, seed) if sid else dataclasses.replace(variant(0), seeded=True)
    print(_session.headline())
    return _session


def current() -> Variant:
    """The session's variant: the one :func:`my_variant` chose, else the default (never asks)."""
    if _session is not None:
        return _session
    seed = course_seed()
    if seed is None:
        return variant(0)
    sid = _resolve(None, ask=False)
    return for_student(sid, seed) if sid else dataclasses.replace(variant(0), seeded=True)


def for_student(student: str, seed: str) -> Variant:
    """The variant of ``student`` in the course with ``seed``."""
    return dataclasses.replace(variant(number_for(student, seed)), student=student_id(student),
                               seeded=True)


def number_for(student: str, seed: str) -> int:
    """The pool number (1 … :func:`pool_size`) of ``student`` under ``seed``: a hash, never 0."""
    seed = check_seed(seed)
    key = _key(student)
    digest = hashlib.sha256(f"labkit-variant\n{seed}\n{key}".encode()).digest()
    return 1 + int.from_bytes(digest[:8], "big") % pool_size()


def variant(number: int) -> Variant:
    """Variant ``number`` of the pool; 0 is Table 1 (``params.yaml``)."""
    pool = _pool()
    if isinstance(number, bool) or not isinstance(number, (int, np.integer)):
        raise TypeError(f"variant: number must be a whole number, got {type(number).__name__}")
    number = int(number)
    if number == 0:
        table1 = pool["table1"]
        return Variant(0, load_params(), float(table1["load_l2t"]),
                       _readonly(table1["dx_correct"]))
    if not 1 <= number <= len(pool["variants"]):
        raise ValueError(f"variant: number must be from 0 to {len(pool['variants'])}, got {number}")
    n, values, load, dx = pool["variants"][number - 1]
    params = Params(**dict(zip(pool["names"], map(float, values), strict=True)),
                    source=f"variant {n} of {POOL_FILE.name}")
    return Variant(number, params, float(load), _readonly(dx))


def pool_size() -> int:
    """How many variants the pool holds besides Table 1."""
    return len(_pool()["variants"])


def load_l2t_for(params: Params) -> float:
    """Task 6b's load position [m] for ``params``: that of the pool variant they are, else Table 1's."""
    number = number_of(params)
    return LOAD_L2T if number is None else float(_pool()["variants"][number - 1][2])


def number_of(params: Params) -> int | None:
    """The pool number of the variant whose parameters ``params`` are exactly, else None."""
    return _numbers().get(tuple(float(getattr(params, name)) for name in PARAMETER_INFO))


def course_seed() -> str | None:
    """The course's variant seed (``LABKIT_VARIANTS_SEED``, else the release's file), or None."""
    env = os.environ.get(SEED_VARIABLE, "").strip()
    if env:
        return check_seed(env, SEED_VARIABLE)
    if not COURSE_FILE.is_file():
        return None
    try:
        doc = json.loads(COURSE_FILE.read_text(encoding="utf-8"))
        if doc.get("format") != COURSE_FORMAT:
            raise ValueError(f"format is {doc.get('format')!r}, not {COURSE_FORMAT!r}")
        return check_seed(doc["seed"], str(COURSE_FILE))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise LabSetupError(f"{COURSE_FILE} is not a usable course variant file ({exc}); "
                            "make the release again with python -m labkit release") from None


def check_seed(seed: Any, where: str = "seed") -> str:
    """``seed`` if it is usable (text of 1 to 200 printable characters); ValueError naming it."""
    if not isinstance(seed, str):
        raise ValueError(f"{where}: a variant seed must be text, got {type(seed).__name__}")
    text = seed.strip()
    if not 1 <= len(text) <= _MAX_SEED or not text.isprintable():
        raise ValueError(f"{where}: a variant seed must be 1 to {_MAX_SEED} printable characters, "
                         f"got {seed[:40]!r}{'...' if len(seed) > 40 else ''}")
    return text


def student_id(name: str) -> str:
    """The student id the grader makes from a submission folder's ``name``.

    Every run of characters other than letters (any alphabet), digits and ``_.@-`` becomes
    ``_`` (``"Zoë Åberg"`` → ``"Zoë_Åberg"``); leading and trailing ``_`` and ``.`` go.
    """
    out, gap = [], False
    for ch in name:
        if ch.isalnum() or ch in "_.@-":
            out.append(ch)
            gap = False
        elif not gap:
            out.append("_")
            gap = True
    return "".join(out).strip("_.") or "student"


# -- private ------------------------------------------------------------------------------------

def _key(student: str) -> str:
    if not isinstance(student, str) or not student.strip():
        raise ValueError(f"a student id must be non-empty text, got {student!r}")
    if len(student) > _MAX_ID:
        raise ValueError(f"a student id has at most {_MAX_ID} characters, got {len(student)}")
    return student_id(student).casefold()


def _resolve(student: str | None, *, ask: bool) -> str | None:
    """The student id from the argument, the grader, the saved file, the hub, or the student."""
    if student is not None and student.strip():
        _key(student)  # a usable id, or a ValueError saying why
        _save(student.strip())
        return student.strip()
    for value in (os.environ.get(STUDENT_VARIABLE), _saved(), os.environ.get(HUB_VARIABLE)):
        if value and value.strip():
            return value.strip()
    if not ask:
        return None
    try:
        typed = input("Your student id (the one you submit under): ")
    except Exception:  # noqa: BLE001 - no way to ask (a batch run: StdinNotImplementedError, EOF)
        return None
    typed = typed.strip()[:_MAX_ID]
    if typed:
        _save(typed)
    return typed or None


def _saved() -> str | None:
    try:
        return (Path.cwd() / STUDENT_FILE).read_text(encoding="utf-8")[:_MAX_ID]
    except (OSError, UnicodeDecodeError):
        return None


def _save(student: str) -> None:
    try:
        path = Path.cwd() / STUDENT_FILE
        if _saved() != student:
            path.write_text(student, encoding="utf-8")
    except OSError:
        pass  # a read-only folder: the id then has to be given again in the next notebook


def _readonly(values: Any) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.flags.writeable = False
    return arr


@functools.cache
def _pool() -> dict:
    doc = read_json_file(POOL_FILE, what="the variant pool", error=LabSetupError,
                         advice="reinstall labkit with its package data")
    if not isinstance(doc, dict) or doc.get("format") != POOL_FORMAT \
            or list(doc.get("names", [])) != list(PARAMETER_INFO):
        raise LabSetupError(f"{POOL_FILE} is not a labkit variant pool (regenerate it with "
                            "python -m tests.make_variants)")
    return doc


@functools.cache
def _numbers() -> dict[tuple[float, ...], int]:
    return {tuple(map(float, values)): int(n) for n, values, _, _ in _pool()["variants"]}
