"""Per-student variants on the instructor's side: the course's seed, the students' table, integrity.

A course gives each student their own parameter set (:mod:`labkit.variants`) when it has a
*seed*: ``python -m labkit course COURSE --variants SEED`` stores it in
``COURSE/labkit_variants.json`` and ``python -m labkit release DIR --variants SEED`` writes it
into the release (``labkit/data/course_variants.json``); both must get the same seed.  Grading
reads it from the course folder (:func:`course_seed`), runs each submission's kernels with that
seed and the submission's own student id, and judges every answer on the variant of that id.

* :func:`student_table` / :func:`write_table` — the instructor's CSV: each student's variant,
  its parameters, the expected critical speeds (Tasks 6a–6c) and the LQR gains of notebook 05's
  suggested weights (Task 7), from ``labkit/instructor/variants_expected.json`` (computed from
  the reference model when the pool was made; never in the release), and which students share
  a variant (the pool is finite: in a class of 200, some pairs do);
* :func:`declaration_events` — a notebook whose hand-ins declare another variant than its
  folder's student has (an id typed or passed in the notebook, a changed environment): one
  integrity item per notebook; the score is still that of the folder's variant.
"""

from __future__ import annotations

import csv
import functools
import io
import json
from pathlib import Path
from typing import Any

from labkit import variants as V
from labkit._validate import absent, at_most, read_json_file, read_text_file
from labkit.params import PARAMETER_INFO

from . import InstructorError

__all__ = ["COURSE_VARIANTS", "course_seed", "write_course_seed", "write_release_seed",
           "expected", "student_table", "write_table", "declaration_events", "variants_command",
           "TABLE_FIELDS", "MAX_IDS"]

#: in the course folder: the seed of a course with variants
COURSE_VARIANTS = "labkit_variants.json"
EXPECTED_FILE = Path(__file__).resolve().parent / "variants_expected.json"
_STATES = ("vyc", "Ozc", "dGamma", "Gamma")
TABLE_FIELDS = (["student", "folder", "variant", *PARAMETER_INFO, "load_l2t",
                 "v_crit_6a", "kind_6a", "v_crit_6b", "kind_6b", "v_crit_6c", "kind_6c"]
                + [f"L_delta_{s}" for s in _STATES] + [f"L_M_{s}" for s in _STATES] + ["same_variant_as"])
#: most students one ``variants`` table holds.  A class list, not a registry: the table's
#: ``same_variant_as`` column names, in each row, every other student of that variant, so the
#: table grows with the square of the count (100 000 ids: about 200 MB of CSV, minutes of work
#: and printing); 10 000 ids take about a second and a few MB.
MAX_IDS = 10_000
_MAX_SEED_FILE_BYTES = 64 * 2 ** 10


def course_seed(root: Path) -> str | None:
    """The variant seed of the course folder ``root``, or None for a course without variants."""
    path = Path(root) / COURSE_VARIANTS
    if absent(path):   # only nothing at all there means a course without variants
        return None
    advice = ("make it again with python -m labkit course COURSE --variants SEED --force, or "
              "delete it for a course without variants")
    # a regular file of bounded size: a FIFO there must not hang grade or variants --course
    doc = read_json_file(path, what="the course's variant file", advice=advice,
                         error=InstructorError, max_bytes=_MAX_SEED_FILE_BYTES)
    try:
        if not isinstance(doc, dict):
            raise ValueError(f"a JSON {type(doc).__name__}, not an object")
        if doc.get("format") != V.COURSE_FORMAT:
            raise ValueError(f"format {doc.get('format')!r}")
        if "seed" not in doc:
            raise ValueError("no seed")
        return V.check_seed(doc["seed"], str(path))
    except ValueError as exc:
        raise InstructorError(f"{path} is not a labkit variant file ({exc}); {advice}") from None


def _document(seed: str) -> str:
    return json.dumps({"format": V.COURSE_FORMAT, "seed": seed}, indent=1) + "\n"


def write_course_seed(root: Path, seed: str, *, force: bool = False, log=None) -> None:
    """Store ``seed`` in the course folder; a different seed already there only with ``force``."""
    try:
        seed = V.check_seed(seed, "--variants")
    except ValueError as exc:
        raise InstructorError(str(exc)) from None
    path = Path(root) / COURSE_VARIANTS
    old = course_seed(root) if path.exists() else None
    if old == seed:
        return
    if old is not None and not force:
        raise InstructorError(f"{path} holds another variant seed ({old!r}); a new seed gives every "
                              "student other parameters: pass --force to change it")
    path.write_text(_document(seed), encoding="utf-8")
    if log is not None:
        log(f"variants: the course gives each student their own parameters (seed {seed!r}, "
            f"{path.name}); make the release with the same seed: python -m labkit release DIR "
            f"--variants {seed}")


def write_release_seed(package: Path, seed: str) -> Path:
    """Write ``seed`` into a copied package folder (``labkit/data/course_variants.json``)."""
    try:
        seed = V.check_seed(seed, "--variants")
    except ValueError as exc:
        raise InstructorError(str(exc)) from None
    path = Path(package) / "data" / V.COURSE_FILE.name
    path.write_text(_document(seed), encoding="utf-8")
    return path


@functools.cache
def _expected() -> dict:
    doc = read_json_file(EXPECTED_FILE, what="the variants' expected answers",
                         advice="regenerate them with python -m tests.make_variants",
                         error=InstructorError)
    return doc["variants"]


def expected(number: int) -> dict:
    """The expected answers of variant ``number`` (critical speeds and kinds, gains)."""
    try:
        return _expected()[str(int(number))]
    except KeyError:
        raise InstructorError(f"{EXPECTED_FILE} has no variant {number}: it does not belong to "
                              f"this pool ({V.POOL_FILE}); regenerate both with "
                              "python -m tests.make_variants") from None


def student_table(students: list[tuple[str, str]], seed: str | None) -> list[dict]:
    """One row per (student id, folder name): variant, parameters, expected answers.

    An id the rule of :func:`labkit.variants.student_id` refuses is an InstructorError naming
    its folder."""
    rows, by_number, chosen_of = [], {}, {}
    for sid, folder in students:
        try:
            number = V.number_for(sid, seed) if seed else 0
            sid = V.student_id(sid)
        except ValueError as exc:
            raise InstructorError(f"{folder}: {exc}") from None
        if number not in chosen_of:    # one Variant per number: a class of thousands stays fast
            chosen_of[number] = V.variant(number)
        chosen = chosen_of[number]
        by_number.setdefault(chosen.number, []).append(sid)
        answers = expected(chosen.number)
        row = {"student": sid, "folder": folder, "variant": chosen.number,
               **{k: f"{v:g}" for k, v in chosen.params.to_dict().items()},
               "load_l2t": f"{chosen.load_l2t:g}"}
        for task, key in (("6a", "crit_0"), ("6b", "crit_load"), ("6c", "crit_heavy")):
            crit = answers[key]
            row[f"v_crit_{task}"] = "" if crit is None else f"{crit[0]:.4f}"
            row[f"kind_{task}"] = "" if crit is None else crit[1]
        for gain in ("L_delta", "L_M"):
            for state, value in zip(_STATES, answers[gain], strict=True):
                row[f"{gain}_{state}"] = f"{value:.6g}"
        rows.append(row)
    for row in rows:
        others = [s for s in by_number[row["variant"]] if s != row["student"]]
        row["same_variant_as"] = " ".join(others) if seed else ""
    return rows


def table_text(rows: list[dict]) -> str:
    """The student table as CSV text."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=TABLE_FIELDS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def write_table(path: Path, rows: list[dict]) -> Path:
    """The student table as a CSV file."""
    Path(path).write_text(table_text(rows), encoding="utf-8")
    return Path(path)


def variants_command(seed: str | None, course: str | None, ids: list[str], id_file: str | None,
                     output: str | None) -> str:
    """``python -m labkit variants``: the table for the given ids; the CSV text, or a note.

    Every id (an argument, a line of ``--ids FILE``, a folder of ``COURSE/submitted``) goes
    through the rule of :func:`labkit.variants.student_id` and its refusals, with an error naming
    where it came from; ids that the rule makes one student (``Ann`` and ``ANN``) are one row,
    the first spelling's.  ``--ids FILE`` must be a regular text file (a FIFO or a device is
    refused unread), one id a line, blank lines skipped.  At most :data:`MAX_IDS` students,
    refused before any work beyond that.
    """
    if course is not None:
        root = Path(course).expanduser().resolve()
        seed = course_seed(root)
        if seed is None:
            raise InstructorError(f"{root} has no {COURSE_VARIANTS}: it is not a course with "
                                  "variants (python -m labkit course COURSE --variants SEED)")
    try:
        seed = V.check_seed(seed, "--seed")
    except ValueError as exc:
        raise InstructorError(str(exc)) from None
    given: list[tuple[str, str]] = [(s, f"variants: student id argument {k}")
                                    for k, s in enumerate(ids, 1)]
    if id_file is not None:
        text = read_text_file(id_file, what="file of student ids (one a line)",
                              max_bytes=MAX_IDS * (4 * V.MAX_ID + 2), error=InstructorError)
        given += [(line, f"variants --ids {id_file} line {n}")
                  for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    names = {}
    if not given and course is not None:
        from .submissions import folders

        submitted = root / "submitted"
        found = sorted(p.name for p in submitted.iterdir() if p.is_dir()) if submitted.is_dir() else []
        given = [(name, str(submitted / name)) for name in found]
        try:
            state = read_json_file(root / "labkit_grading.json", what="the grading state",
                                   advice="", error=InstructorError)
            names = folders(state)
        except (InstructorError, AttributeError, TypeError):
            names = {}   # the folder names are shown for convenience only
    if not given:
        raise InstructorError("no student ids: give them as arguments or with --ids FILE")
    at_most(len(given), MAX_IDS, f"variants: {len(given)} student ids",
            "the table is for one class (its same_variant_as column grows with the square of "
            "the count); split the ids into several --ids files", error=InstructorError)
    students, seen = [], set()
    for raw, where in given:
        try:
            sid = V.student_id(raw, where)
            key = V._key(raw, where)
        except ValueError as exc:
            raise InstructorError(str(exc)) from None
        if key not in seen:
            seen.add(key)
            students.append((sid, names.get(raw, raw)))
    rows = student_table(students, seed)
    if output is None:
        return table_text(rows)
    write_table(Path(output), rows)
    return f"{len(rows)} students written to {output}\n"


def declaration_events(runs: dict, student: str, chosen) -> list:
    """Integrity events: notebooks whose hand-ins declare another variant than ``chosen``.

    ``runs``: notebook name -> :class:`labkit.instructor.driver.NotebookRun`; ``chosen`` the
    variant of the folder's student ``student``, on which the notebook is graded.
    """
    from .records import Event

    out = []
    for name, run in runs.items():
        for gid, payload in run.hand_ins.items():
            found = _declared(payload)
            if found == (_key_or_none(student), chosen.number):
                continue
            out.append(Event(name, gid, "variant", f"{_describe(found, payload)}, not on the "
                             f"variant of its folder's student {student!r} (variant "
                             f"{chosen.number}); graded on {student!r}'s variant"))
            break  # one item per notebook: its first check cell that declares another
    return out


def _declared(payload: Any) -> tuple[str | None, int | None] | None:
    """(student key, number) a hand-in declares, or None when it declares nothing readable."""
    info = payload.get("variant") if isinstance(payload, dict) else None
    if not isinstance(info, dict):
        return None
    who, number = info.get("student"), info.get("number")
    if who is not None and not (isinstance(who, str) and 0 < len(who) <= 255):
        return None
    if isinstance(number, bool) or not isinstance(number, int) or not 0 <= number <= V.pool_size():
        return None
    return (_key_or_none(who) if who else None), number


def _key_or_none(student: Any) -> str | None:
    """The comparison key of ``student`` (:func:`labkit.variants.student_id`), None if refused."""
    try:
        return V._key(student)
    except ValueError:
        return None


def _describe(found, payload) -> str:
    if found is None:
        return "the notebook's hand-ins do not say which parameters it worked on"
    who, number = found
    if number == 0:
        return "the notebook worked on Table 1 (no student id in its kernel)"
    raw = payload["variant"]["student"]
    return f"the notebook worked on the parameters of student {str(raw)[:60]!r} (variant {number})"
