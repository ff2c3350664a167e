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

Student ids: one rule for every source (the grader's submission folders, ``LABKIT_STUDENT``,
``JUPYTERHUB_USER``, the argument, the prompt, the saved file, ``python -m labkit variants``),
see :func:`student_id`.  Unicode is normalised to NFC first, so a folder name macOS wrote
decomposed (``"Zoe\u0308 Åberg"``) is the same id as the name typed (``"Zoë Åberg"``), and ids
are compared without regard to case: ``"Zoë Åberg"``, ``"zoë_åberg"`` and ``"ZOË ÅBERG"`` get one
variant, and so do ``"İlker"`` and ``"ilker"``.  An id that is empty, has no letter or digit, is
longer than 255 characters (refused, never cut), spans more than one line or holds a control
character is refused with an error naming where it came from.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import stat
import unicodedata
from pathlib import Path
from typing import Any

import numpy as np

from ._validate import _regular, absent, describe, read_json_file, read_text_file
from .errors import LabSetupError
from .params import PARAMETER_INFO, Params, ParamsError, load_params

__all__ = ["Variant", "my_variant", "current", "variant", "for_student", "number_for",
           "course_seed", "pool_size", "load_l2t_for", "number_of", "student_id", "student_key", "check_seed",
           "POOL_FILE", "COURSE_FILE", "STUDENT_FILE", "STUDENT_VARIABLE", "SEED_VARIABLE",
           "HUB_VARIABLE", "LOAD_L2T", "MAX_ID"]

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
#: characters of a student id (a folder name's limit on common file systems); longer is refused
MAX_ID = 255
_MAX_ID = MAX_ID
#: bytes of the saved id file: one id of MAX_ID characters in UTF-8 (4 bytes each at most)
#: and a line end
_MAX_ID_FILE_BYTES = 4 * MAX_ID + 2
#: bytes of the release's seed file and of the pool (86 kB for 500 variants)
_MAX_COURSE_FILE_BYTES = 64 * 2 ** 10
_MAX_POOL_BYTES = 16 * 2 ** 20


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

    Raises
    ------
    ValueError
        For an id given here, typed at the prompt or read from :data:`STUDENT_FILE` that the
        rule of :func:`student_id` refuses, or a saved id file that is not a small regular text
        file of one line; the message names where the id came from.
    LabSetupError
        For such an id in ``LABKIT_STUDENT`` or ``JUPYTERHUB_USER`` (the set-up's), or a release
        seed file or pool that cannot be used.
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
    """The pool number (1 … :func:`pool_size`) of ``student`` under ``seed``: a hash, never 0.

    The hash is of the id's comparison key (:func:`student_id`, then case folded), so every
    spelling of one id that the rule makes the same gets the same number; a ValueError for an
    id the rule refuses."""
    seed = check_seed(seed)
    key = _key(student)
    digest = hashlib.sha256(f"labkit-variant\n{seed}\n{key}".encode()).digest()
    return 1 + int.from_bytes(digest[:8], "big") % pool_size()


def variant(number: int) -> Variant:
    """Variant ``number`` of the pool; 0 is Table 1 (``params.yaml``)."""
    pool = _pool()
    if isinstance(number, bool) or not isinstance(number, (int, np.integer)):
        raise TypeError(f"variant: number must be a whole number, got {type(number).__name__} "
                        f"{number!r:.40}")
    number = int(number)
    if number == 0:
        table1 = pool["table1"]
        return Variant(0, load_params(), float(table1["load_l2t"]),
                       _readonly(table1["dx_correct"]))
    if not 1 <= number <= len(pool["variants"]):
        raise ValueError(f"variant: number must be from 0 to {len(pool['variants'])}, got {number}")
    n, values, load, dx = pool["variants"][number - 1]
    try:
        params = Params(**dict(zip(pool["names"], map(float, values), strict=True)),
                        source=f"variant {n} of {POOL_FILE.name}")
    except ParamsError as exc:
        raise _damaged(f"variant {n}'s parameters are not usable ({exc})") from None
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
    if absent(COURSE_FILE):   # only nothing at all there means a course without variants
        return None
    advice = "make the release again with python -m labkit release DIR --variants SEED"
    doc = read_json_file(COURSE_FILE, what="the course variant file", error=LabSetupError,
                         advice=advice, max_bytes=_MAX_COURSE_FILE_BYTES)
    try:
        if not isinstance(doc, dict):
            raise ValueError(f"it holds a JSON {type(doc).__name__}, not an object")
        if doc.get("format") != COURSE_FORMAT:
            raise ValueError(f"format is {doc.get('format')!r}, not {COURSE_FORMAT!r}")
        if "seed" not in doc:
            raise ValueError("it has no seed")
        return check_seed(doc["seed"], str(COURSE_FILE))
    except ValueError as exc:
        raise LabSetupError(f"{COURSE_FILE} is not a usable course variant file ({exc}); "
                            f"{advice}") from None


def check_seed(seed: Any, where: str = "seed") -> str:
    """``seed`` if it is usable (text of 1 to 200 printable characters); ValueError naming it."""
    if not isinstance(seed, str):
        raise ValueError(f"{where}: a variant seed must be text, got {type(seed).__name__}")
    text = seed.strip()
    if not 1 <= len(text) <= _MAX_SEED or not text.isprintable():
        raise ValueError(f"{where}: a variant seed must be 1 to {_MAX_SEED} printable characters, "
                         f"got {seed[:40]!r}{'...' if len(seed) > 40 else ''}")
    return text


def student_id(name: str, where: str = "student id", *, advice: str = "",
               error: type[Exception] = ValueError) -> str:
    """The student id of ``name``: the one rule for every source of an id.

    1. Unicode is normalised to NFC (``"Zoe\u0308"``, as macOS writes folder names, becomes
       ``"Zoë"``) and white space at both ends goes.
    2. Refused, with ``error`` naming ``where`` (the folder, variable, file or argument the id
       came from) and ``advice``: an empty id, more than :data:`MAX_ID` (255) characters (never
       cut: a cut id could be another student's), more than one line, a control character, and
       an id without any letter or digit.
    3. Every run of characters other than letters (any alphabet), digits and ``_.@-`` becomes
       ``_`` (``"Zoë Åberg"`` → ``"Zoë_Åberg"``); combining marks that remain after a letter or
       digit (those NFC cannot compose, such as Devanagari vowel signs) stay with it; leading and
       trailing ``_`` and ``.`` go.

    Ids are compared (and hashed into a variant) by their key: the id case folded
    (``str.casefold``) and normalised to NFC again.  ``İ`` (capital I with dot above, U+0130)
    is folded to ``i`` like ``I`` is (plain casefold would give ``i`` followed by a combining
    dot, U+0307, which would not match ``i``), so ``"İlker"``, ``"ILKER"`` and ``"ilker"`` are one
    id; the dotless ``ı`` stays a letter of its own.
    """
    return _rule(name, where, error, advice)[1]


_KEPT = frozenset("_.@-")


def _rule(name: Any, where: str, error: type[Exception], advice: str = "") -> tuple[str, str]:
    """(the text as given, NFC and stripped; its student id), or ``error`` naming ``where``."""
    tail = f"; {advice}" if advice else ""
    if not isinstance(name, str):
        raise error(f"{where}: a student id must be text, got {type(name).__name__} "
                    f"{describe(name, 40)}{tail}")
    text = unicodedata.normalize("NFC", name).strip()
    if not text:
        raise error(f"{where}: the student id is empty{tail}")
    if len(text) > MAX_ID:
        raise error(f"{where}: a student id has at most {MAX_ID} characters, got {len(text)} "
                    f"({describe(text, 40)}); it is refused, not cut{tail}")
    if any(ch in text for ch in "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"):
        raise error(f"{where}: the student id {describe(text, 40)} is more than one line; a "
                    f"student id is one line{tail}")
    bad = next((ch for ch in text if unicodedata.category(ch) == "Cc"), None)
    if bad is not None:
        raise error(f"{where}: the student id {describe(text, 40)} holds the control character "
                    f"U+{ord(bad):04X}{tail}")
    out, gap, after_letter = [], False, False
    for ch in text:
        if ch.isalnum() or ch in _KEPT:
            out.append(ch)
            gap, after_letter = False, ch.isalnum()
        elif after_letter and unicodedata.category(ch).startswith("M"):
            out.append(ch)         # a mark NFC left standing: part of the letter before it
        else:
            if not gap:
                out.append("_")
            gap, after_letter = True, False
    sid = "".join(out).strip("_.")
    if not any(ch.isalnum() for ch in sid):
        raise error(f"{where}: the student id {describe(text, 40)} has no letter or digit{tail}")
    return text, sid


def student_key(sid: str) -> str:
    """The comparison key of a student id made by :func:`student_id`: two ids are one student
    when their keys are equal (case folded, ``İ`` read as ``I``, NFC again)."""
    return unicodedata.normalize("NFC", sid.replace("\u0130", "I").casefold())


# -- private ------------------------------------------------------------------------------------

def _key(student: str, where: str = "student id") -> str:
    return student_key(student_id(student, where))


_ADVICE = "give the id you submit under (letters, digits and _.@-), on one line"
_FILE_ADVICE = ("write your student id on the file's one line, or delete the file to be asked "
                "again")


def _resolve(student: str | None, *, ask: bool) -> str | None:
    """The student id from the argument, the grader, the saved file, the hub, or the student.

    Each source goes through :func:`_rule`; the first source that is set is used, and one that
    is set but refused is an error naming it (never skipped for the next)."""
    if student is not None:
        text, _ = _rule(student, "my_variant(student)", ValueError, _ADVICE)
        _save(text)
        return text
    grader = os.environ.get(STUDENT_VARIABLE, "")
    if grader.strip():
        return _rule(grader, STUDENT_VARIABLE, LabSetupError,
                     "the grader sets it to the submission folder's id")[0]
    saved = _saved()
    if saved is not None:
        return saved
    hub = os.environ.get(HUB_VARIABLE, "")
    if hub.strip():
        return _rule(hub, HUB_VARIABLE, LabSetupError,
                     "set your id with labkit.my_variant(\"your-id\") instead, and tell the "
                     "course staff")[0]
    if not ask:
        return None
    try:
        typed = input("Your student id (the one you submit under): ")
    except Exception:  # noqa: BLE001 - no way to ask (a batch run: StdinNotImplementedError, EOF)
        return None
    if not typed.strip():
        return None        # nothing typed: no id (Table 1, and the headline says so)
    text, _ = _rule(typed, "the student id typed", ValueError,
                    _ADVICE + "; run the cell again")
    _save(text)
    return text


def _student_path() -> Path:
    return Path.cwd() / STUDENT_FILE


def _saved() -> str | None:
    """The id saved in :data:`STUDENT_FILE`; None when there is no such file.

    Read bounded (a FIFO, a device or a folder there is refused without reading; so is a file
    of more than one id's size) and checked by the rule, naming the file."""
    path = _student_path()
    if absent(path):
        return None
    raw = read_text_file(path, what="student id file", max_bytes=_MAX_ID_FILE_BYTES,
                         error=ValueError)
    return _rule(raw, str(path), ValueError, _FILE_ADVICE)[0]


def _save(student: str) -> None:
    """Keep ``student`` in :data:`STUDENT_FILE` for the other notebooks (if it is not there yet).

    Something other than a regular file there (a FIFO, a device, a folder) is refused, never
    opened: writing to a FIFO would wait for a reader for ever."""
    path = _student_path()
    try:
        info = os.stat(path)
    except FileNotFoundError:
        info = None
    except OSError:
        return
    if info is not None:
        _regular(path, info.st_mode, "student id file", ValueError)
        if stat.S_ISREG(info.st_mode) and info.st_size <= _MAX_ID_FILE_BYTES:
            try:
                if path.read_text(encoding="utf-8") == student:
                    return
            except (OSError, UnicodeDecodeError):
                pass
    try:
        path.write_text(student, encoding="utf-8")
    except OSError:
        pass  # a read-only folder: the id then has to be given again in the next notebook


def _readonly(values: Any) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.flags.writeable = False
    return arr


def _damaged(problem: str) -> LabSetupError:
    return LabSetupError(f"the variant pool {POOL_FILE} is damaged: {problem}; reinstall labkit "
                         "with its package data (the pool is made by python -m tests.make_variants)")


@functools.cache
def _pool() -> dict:
    doc = read_json_file(POOL_FILE, what="the variant pool", error=LabSetupError,
                         advice="reinstall labkit with its package data",
                         max_bytes=_MAX_POOL_BYTES)
    if not isinstance(doc, dict) or doc.get("format") != POOL_FORMAT \
            or doc.get("names") != list(PARAMETER_INFO):
        raise LabSetupError(f"{POOL_FILE} is not a labkit variant pool (regenerate it with "
                            "python -m tests.make_variants)")
    _check_pool(doc)
    return doc


def _check_pool(doc: dict) -> None:
    """Every part :func:`variant` and :func:`number_for` use, checked once: a LabSetupError
    naming the pool file and the part, never an IndexError or ZeroDivisionError later."""
    table1 = doc.get("table1")
    if not isinstance(table1, dict):
        raise _damaged("it has no table1 entry (Table 1's load position and dx_correct)")
    _numbers_in(table1.get("load_l2t"), None, "table1's load_l2t")
    _numbers_in(table1.get("dx_correct"), 4, "table1's dx_correct")
    rows = doc.get("variants")
    if not isinstance(rows, list):
        raise _damaged(f"its variants are a {type(rows).__name__}, not a list of rows")
    if not rows:
        raise _damaged("it holds no variants (zero rows)")
    width = len(PARAMETER_INFO)
    for k, row in enumerate(rows):
        where = f"variants row {k + 1}"
        if not isinstance(row, list) or len(row) != 4:
            got = f"{len(row)} items" if isinstance(row, list) else type(row).__name__
            raise _damaged(f"{where} must be [number, {width} parameters, load_l2t, dx_correct], "
                           f"got {got}")
        n, values, load, dx = row
        if isinstance(n, bool) or n != k + 1:
            raise _damaged(f"{where} has the number {describe(n, 20)}, not {k + 1}")
        _numbers_in(values, width, f"{where}'s parameters")
        _numbers_in(load, None, f"{where}'s load_l2t")
        _numbers_in(dx, 4, f"{where}'s dx_correct")


def _numbers_in(value: Any, size: int | None, where: str) -> None:
    """``value`` is one finite number (size None) or a list of ``size`` of them."""
    items = [value] if size is None else value
    if size is not None and (not isinstance(value, list) or len(value) != size):
        got = f"{len(value)} values" if isinstance(value, list) else describe(value, 30)
        raise _damaged(f"{where} must be a list of {size} numbers, got {got}")
    for item in items:
        if isinstance(item, bool) or not isinstance(item, (int, float)) or not np.isfinite(item):
            raise _damaged(f"{where} must be finite numbers, got {describe(item, 30)}")


@functools.cache
def _numbers() -> dict[tuple[float, ...], int]:
    return {tuple(map(float, values)): int(n) for n, values, _, _ in _pool()["variants"]}
