"""Possible copies: students whose answer cells are the same, or nearly, listed per task.

The answer cells are the cells nbgrader marks ``solution: true`` (code answers and written
answers).  Each student's answer is compared with every classmate's answer to the same cell by
winnowed fingerprints (Schleimer, Wilkerson and Aiken, "Winnowing: local algorithms for document
fingerprinting", SIGMOD 2003 — the method of MOSS):

1. **Normalised tokens.** A code cell is split by Python's :mod:`tokenize` (never executed);
   comments, blank lines, indentation and line breaks inside brackets are dropped, so other
   comments or spacing change nothing.  Each answer is kept twice: with every name as written
   (*names kept*), and with the student's own names replaced by one placeholder (*own names
   abstracted*) — keywords, builtins, attribute names and every name the released notebook
   uses (the course's symbols such as ``Fyf`` or ``vx``, the answer variables, ``np``) stay,
   because an answer cannot rename those.  A written (Markdown) answer is compared by its
   lower-case words.
2. **The handed-out text removed.** Every logical line that appears in the released notebook's
   code — the stubs (``car = None``, ``raise NotImplementedError()``) and the given code — is
   removed before fingerprinting; a written answer loses the stub's lines (``YOUR ANSWER
   HERE``).  An untouched stub leaves nothing and is not compared.
3. **Fingerprints.** Hashes of every run of :data:`K` tokens, winnowed with a window of
   :data:`WINDOW`: any passage of ``K + WINDOW - 1`` or more tokens two answers share is found.
   The similarity of two answers is the Jaccard index of their fingerprint sets (shared / all).
4. **The rule.** A pair is flagged when its names-kept similarity is at least
   :data:`NAMES_KEPT`, or, failing that, its own-names-abstracted similarity is at least
   :data:`NAMES_ABSTRACTED` (stricter: abstracting makes unrelated answers look more alike).
   The names-kept result is the stronger evidence and is the one reported when both hold.
   Flagged pairs are joined into groups; a group's similarity is its weakest flagged pair.
5. **Short answers are not flagged.** An answer with fewer than :data:`MIN_TOKENS` significant
   tokens (words, for a written answer) after the stub is removed is not compared: a one- or
   two-line answer such as ``A = np.linalg.solve(M1, D1)`` has one natural form, and honest
   students write it token for token alike, so sameness proves nothing.  Answers of this
   course that clear the limit (Task 1's two balances, Task 4's substitutions, the LQR design,
   the written explanations) leave room for choices of one's own.

The model solution is **not** removed: a copied classmate's answer is usually a right one, and
ignoring what matches the model would hide exactly those copies.  A group whose answers are as
alike the model solution is marked so (correct answers may agree honestly; weaker evidence).

Nothing here changes a score; the class report lists each group under integrity
(``grading_copies.csv`` and the report's "Possible copies").
"""

from __future__ import annotations

import builtins
import dataclasses
import hashlib
import io
import json
import keyword
import os
import re
import stat
import tokenize
from collections import defaultdict
from pathlib import Path

__all__ = ["Copy", "Answer", "find_copies", "compare", "code_tokens", "text_tokens", "fingerprints",
           "similarity", "read_notebook_json", "K", "WINDOW", "MIN_TOKENS", "NAMES_KEPT",
           "NAMES_ABSTRACTED", "MAX_NOTEBOOK_BYTES", "MAX_CELL_CHARS"]

K = 5                      # tokens per fingerprinted run (the noise threshold)
WINDOW = 4                 # winnowing window: shared runs of K + WINDOW - 1 = 8 tokens always found
MIN_TOKENS = 30            # shorter answers (after the stub is removed) are not compared
NAMES_KEPT = 0.8           # Jaccard similarity that flags a pair, names as written
NAMES_ABSTRACTED = 0.9     # ... with the student's own names abstracted
MAX_NOTEBOOK_BYTES = 32 * 1024 * 1024   # a larger submitted notebook is not read for comparison
MAX_CELL_CHARS = 20_000    # only the first this many characters of an answer are compared

_KEPT = "code, names kept"
_ABSTRACTED = "code, own names abstracted"
_TEXT = "written answer, words"
_SKIP = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
         tokenize.ENCODING, tokenize.ENDMARKER}
_BUILTINS = frozenset(dir(builtins))
_WORD = re.compile(r"\w+")
_FALLBACK = re.compile(r"\w+|[^\w\s]")


@dataclasses.dataclass(frozen=True)
class Copy:
    """Students whose answers to one answer cell are the same or nearly so.

    Attributes
    ----------
    task : str
        The task the cell answers (``Task 1``; a written answer: ``written answer after Task 1``).
    notebook, cell : str
        The notebook and the answer cell's nbgrader grade id.
    students : tuple of str
        Two or more student ids, sorted.
    similarity : float
        The weakest flagged pair's Jaccard similarity of fingerprints, 0 to 1.
    compared : str
        What was compared: ``code, names kept``, ``code, own names abstracted`` (renamed
        variables) or ``written answer, words``.
    tokens : int
        The shortest answer of the group, in significant tokens (words).
    model : bool
        True when the answers are as alike the model solution: weaker evidence.
    """

    task: str
    notebook: str
    cell: str
    students: tuple[str, ...]
    similarity: float
    compared: str
    tokens: int
    model: bool = False

    def note(self) -> str:
        return ("the model solution is as alike: correct answers may agree honestly" if self.model
                else "")


@dataclasses.dataclass(frozen=True)
class Answer:
    """One student's answer to one cell, normalised and fingerprinted."""

    student: str
    tokens: int
    kept: frozenset
    abstracted: frozenset
    text: bool = False


# -- tokens -----------------------------------------------------------------------------------

def code_tokens(source: str, course_names: frozenset | set = frozenset()) -> list[tuple[tuple, tuple]]:
    """The logical lines of ``source`` as (names-kept tokens, own-names-abstracted tokens).

    Never executes anything.  Code :mod:`tokenize` cannot read (an unclosed bracket, IPython
    magics with ``!``) is split by a plain pattern after ``#`` comments are cut.
    """
    try:
        return _tokenized(source, course_names)
    except (tokenize.TokenError, SyntaxError, ValueError):
        lines = []
        for line in source.splitlines():
            parts = _FALLBACK.findall(line.split("#", 1)[0])
            if parts:
                lines.append((tuple(parts), tuple(_abstract(p, prev, course_names)
                                                  for prev, p in zip([""] + parts, parts, strict=False))))
        return lines


def _tokenized(source: str, course_names) -> list[tuple[tuple, tuple]]:
    lines, kept, abstracted, prev = [], [], [], ""
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.NEWLINE or tok.type == tokenize.ENDMARKER:
            if kept:
                lines.append((tuple(kept), tuple(abstracted)))
            kept, abstracted = [], []
            continue
        if tok.type in _SKIP:
            continue
        text = tok.string
        if tok.type == tokenize.STRING:
            text = text.replace("'", '"')
        kept.append(text)
        abstracted.append(_abstract(text, prev, course_names) if tok.type == tokenize.NAME else text)
        prev = text
    if kept:
        lines.append((tuple(kept), tuple(abstracted)))
    return lines


def _abstract(name: str, prev: str, course_names) -> str:
    if not name.isidentifier():
        return name
    if prev == "." or keyword.iskeyword(name) or name in _BUILTINS or name in course_names:
        return name
    return "V"


def text_tokens(source: str) -> list[tuple[str, ...]]:
    """The lines of a written answer as lower-case words (punctuation and markup dropped)."""
    out = []
    for line in source.splitlines():
        words = tuple(w.lower() for w in _WORD.findall(line))
        if words:
            out.append(words)
    return out


# -- fingerprints -----------------------------------------------------------------------------

def fingerprints(tokens: list[str] | tuple[str, ...], k: int = K, window: int = WINDOW) -> frozenset:
    """Winnowed fingerprints of a token sequence (robust winnowing: rightmost minimum per window)."""
    if not tokens:
        return frozenset()
    grams = [tuple(tokens[i:i + k]) for i in range(max(1, len(tokens) - k + 1))]
    hashes = [int.from_bytes(hashlib.blake2b("\x1f".join(g).encode("utf-8", "replace"),
                                             digest_size=8).digest(), "big") for g in grams]
    if len(hashes) <= window:
        return frozenset([min(hashes)]) if window > 1 else frozenset(hashes)
    chosen, last = set(), -1
    for start in range(len(hashes) - window + 1):
        win = hashes[start:start + window]
        low = min(win)
        pos = start + max(i for i, h in enumerate(win) if h == low)
        if pos != last:
            chosen.add(hashes[pos])
            last = pos
    return frozenset(chosen)


def similarity(a: frozenset, b: frozenset) -> float:
    """Jaccard index of two fingerprint sets (0 when either is empty)."""
    if not a or not b:
        return 0.0
    return len(a & b) / len(a | b)


def answer(student: str, source: str, stub: str, course_names: frozenset, boilerplate: set,
           text: bool = False) -> Answer | None:
    """A student's answer with the handed-out text removed, or None when nothing of theirs is left."""
    source = source[:MAX_CELL_CHARS]
    if text:
        stub_lines = set(text_tokens(stub))
        words = [w for line in text_tokens(source) if line not in stub_lines for w in line]
        if not words:
            return None
        prints = fingerprints(words)
        return Answer(student, len(words), prints, prints, True)
    lines = [(k, a) for k, a in code_tokens(source, course_names) if k not in boilerplate]
    kept = [t for k, _ in lines for t in k]
    if not kept:
        return None
    abstracted = [t for _, a in lines for t in a]
    return Answer(student, len(kept), fingerprints(kept), fingerprints(abstracted))


def compare(a: Answer, b: Answer) -> tuple[float, str] | None:
    """(similarity, what was compared) when the pair is flagged, else None."""
    if a.text:
        s = similarity(a.kept, b.kept)
        return (s, _TEXT) if s >= NAMES_KEPT else None
    kept = similarity(a.kept, b.kept)
    if kept >= NAMES_KEPT:
        return kept, _KEPT
    abstracted = similarity(a.abstracted, b.abstracted)
    if abstracted >= NAMES_ABSTRACTED:
        return abstracted, _ABSTRACTED
    return None


# -- notebooks --------------------------------------------------------------------------------

def read_notebook_json(path: Path, limit: int = MAX_NOTEBOOK_BYTES) -> dict | None:
    """A submitted notebook's JSON, or None: never follows a link, never reads past ``limit`` bytes."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_size > limit:
            return None
        with os.fdopen(fd, "rb") as f:
            fd = -1
            data = f.read(limit + 1)
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > limit:
        return None
    try:
        nb = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        return None
    return nb if isinstance(nb, dict) and isinstance(nb.get("cells"), list) else None


def _source(cell) -> str:
    src = cell.get("source", "") if isinstance(cell, dict) else ""
    if isinstance(src, list):
        src = "".join(s for s in src if isinstance(s, str))
    return src if isinstance(src, str) else ""


def _meta(cell) -> dict:
    meta = cell.get("metadata") if isinstance(cell, dict) else None
    grading = meta.get("nbgrader") if isinstance(meta, dict) else None
    return grading if isinstance(grading, dict) else {}


_LABEL = re.compile(r"#\s*Check of (.+?)\s*\(\d+(?:\.\d+)? points?\)")


def answer_cells(released: dict) -> list[tuple[str, str, str, str]]:
    """(grade id, cell type, stub text, task label) of each answer cell of a released notebook.

    A code answer belongs to the next check cell's task; a written answer is named after the
    task checked before it (``written answer after Task 1``).
    """
    cells = released.get("cells", [])
    labels = []
    for cell in cells:
        found = _LABEL.search(_source(cell)) if cell.get("cell_type") == "code" else None
        meta = _meta(cell)
        labels.append(found.group(1) if found and meta.get("grade") and not meta.get("solution") else None)
    out = []
    for i, cell in enumerate(cells):
        meta = _meta(cell)
        gid = meta.get("grade_id")
        if not (meta.get("solution") and isinstance(gid, str)):
            continue
        kind = cell.get("cell_type")
        if kind == "code":
            label = next((lab for lab in labels[i + 1:] if lab), None)
        else:
            label = next((lab for lab in reversed(labels[:i]) if lab), None)
            label = f"written answer after {label}" if label else None
        out.append((gid, kind, _source(cell), label or gid))
    return out


def _first_cells(nb: dict) -> dict:
    """grade id -> (cell type, source) of a notebook's first cell with that id."""
    out = {}
    for cell in nb.get("cells", []):
        gid = _meta(cell).get("grade_id")
        if isinstance(gid, str) and gid not in out:
            out[gid] = (cell.get("cell_type"), _source(cell))
    return out


def _course_names(released: dict) -> tuple[frozenset, set]:
    """The names the released notebook's code uses, and its logical lines (the handed-out text)."""
    names, lines = set(), set()
    for cell in released.get("cells", []):
        if cell.get("cell_type") != "code":
            continue
        for kept, _ in code_tokens(_source(cell)):
            lines.add(kept)
            names.update(t for t in kept if t.isidentifier())
    return frozenset(names), lines


def find_copies(released: dict[str, dict], submitted: dict[str, dict[str, dict | None]],
                model: dict[str, dict] | None = None) -> list[Copy]:
    """Groups of students with the same or nearly the same answer, per answer cell.

    Parameters
    ----------
    released : dict
        Notebook name -> the released notebook's JSON (the stubs everyone got).
    submitted : dict
        Student -> notebook name -> the submitted notebook's JSON (None: missing or unreadable).
    model : dict, optional
        Notebook name -> the source notebook's JSON (the model solution), to mark groups whose
        answers are as alike the model.
    """
    out = []
    for name, rel in released.items():
        course_names, boilerplate = _course_names(rel)
        mine = {s: _first_cells(nbs[name]) for s, nbs in submitted.items() if nbs.get(name)}
        solutions = _first_cells(model[name]) if model and model.get(name) else {}
        for gid, kind, stub, label in answer_cells(rel):
            text = kind != "code"
            answers = []
            for student in sorted(mine):
                cell = mine[student].get(gid)
                if cell is None or (cell[0] == "code") == text:
                    continue
                got = answer(student, cell[1], stub, course_names, boilerplate, text)
                if got is not None and got.tokens >= MIN_TOKENS:
                    answers.append(got)
            sol = solutions.get(gid)
            reference = answer("", sol[1], stub, course_names, boilerplate, text) if sol else None
            out += _groups(answers, name, gid, label, reference)
    return out


def _groups(answers: list[Answer], notebook: str, gid: str, label: str,
            reference: Answer | None) -> list[Copy]:
    index = defaultdict(set)
    for i, a in enumerate(answers):
        for h in a.kept | a.abstracted:
            index[h].add(i)
    pairs = {}
    for i, a in enumerate(answers):
        candidates = set().union(*(index[h] for h in a.kept | a.abstracted)) if a.kept else set()
        for j in sorted(c for c in candidates if c > i):
            found = compare(a, answers[j])
            if found:
                pairs[i, j] = found
    parent = list(range(len(answers)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    for i, j in pairs:
        parent[root(i)] = root(j)
    members = defaultdict(list)
    for i in range(len(answers)):
        members[root(i)].append(i)
    out = []
    for group in members.values():
        if len(group) < 2:
            continue
        edges = [pairs[p] for p in pairs if p[0] in group]
        weakest = min(edges, key=lambda e: (e[0], e[1] == _KEPT))  # on a tie: the weaker evidence
        model = reference is not None and all(compare(answers[i], reference) for i in group)
        out.append(Copy(label, notebook, gid, tuple(sorted(answers[i].student for i in group)),
                        round(weakest[0], 3), weakest[1], min(answers[i].tokens for i in group), model))
    return sorted(out, key=lambda c: c.students)


def course_copies(root: Path, students: list[str], names: list[str], assignment: str) -> list[Copy]:
    """:func:`find_copies` for a course folder: ``release/``, ``submitted/`` and ``source/``."""
    released = {n: read_notebook_json(root / "release" / assignment / n) or {"cells": []} for n in names}
    model = {n: read_notebook_json(root / "source" / assignment / n) for n in names}
    submitted = {s: {n: read_notebook_json(root / "submitted" / s / assignment / n) for n in names}
                 for s in students}
    return find_copies(released, submitted, model)
