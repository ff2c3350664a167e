"""A class's submissions into the course folder: LMS downloads, zip files, student ids.

Accepted with ``--submissions DIR``: one folder per student holding the notebooks directly
(``DIR/<student>/*.ipynb``, an LMS download) or in ``DIR/<student>/car_trailer/``, or a zip file
of such a folder.  The notebooks are copied into ``COURSE/submitted/<id>/car_trailer``; the
students' files are only read; a file in ``submitted/`` that an earlier import did not write is
never overwritten.  A zip is unpacked into a temporary folder first, refusing members that
would land outside it, links, and more than :data:`MAX_ZIP_BYTES` or :data:`MAX_ZIP_FILES`.

Student ids: the folder name by the one rule of :func:`labkit.variants.student_id` (Unicode
normalised to NFC, so a folder macOS wrote decomposed gets the id of the name typed; every run
of characters other than letters (any alphabet), digits and ``_.@-`` replaced by ``_``:
``"Zoë Åberg"`` → ``"Zoë_Åberg"``); a folder name the rule refuses (no letter or digit, over
255 characters, a control character) is an error naming the folder, and two folders that are one
student under the rule (which ignores case) are refused.  The folder name is kept next to the id
(:func:`folders`), and every table of the report shows both.
"""

from __future__ import annotations

import hashlib
import shutil
import stat
import tempfile
import zipfile
import zlib
from contextlib import contextmanager
from pathlib import Path, PurePosixPath

from . import InstructorError
from .nbgrader_course import ASSIGNMENT

__all__ = ["import_submissions", "student_id", "folders", "MAX_ZIP_BYTES", "MAX_ZIP_FILES"]

MAX_ZIP_BYTES = 2 * 2 ** 30    # unpacked size of a class download
MAX_ZIP_FILES = 20_000


def student_id(folder_name: str) -> str:
    """The nbgrader id made from a submission folder's name (see the module docstring): the one
    rule, :func:`labkit.variants.student_id`, which the student side uses to find a variant.
    An InstructorError naming the folder for a name the rule refuses."""
    from ..variants import student_id as rule

    return rule(folder_name, f"--submissions: the folder {folder_name[:60]!r}",
                advice="rename the folder to the student's id", error=InstructorError)


def folders(state: dict) -> dict[str, str]:
    """Student id -> the submission folder's own name (the id itself when none was imported)."""
    return {sid: info.get("folder", sid) for sid, info in state.get("folders", {}).items()}


def import_submissions(source: str | Path, root: Path, names: list[str], state: dict) -> dict:
    """Copy a class's notebooks into ``root/submitted/<id>/car_trailer``.

    Returns student id -> list of notes (a file taken under another name, a notebook not
    found, a folder without any notebook).

    Raises
    ------
    InstructorError
        For a missing source, a zip that cannot be unpacked safely, two folders that become the
        same id, or a file in ``submitted/`` that labkit did not write and would overwrite.
    """
    src = Path(source).expanduser().resolve()
    if src.is_file():
        if not _zip_like(src):
            raise InstructorError(f"--submissions {source}: {src} is a file but not a zip file; give "
                                  "the folder that holds one sub-folder per student, or a zip file of it")
        with _unpacked(src) as folder:
            return _import_folder(folder, root, names, state, shown=str(src))
    if not src.is_dir():
        there = "is neither a folder nor a file" if src.exists() else "no such folder (or zip file)"
        raise InstructorError(f"--submissions {source}: {there}")
    if src == (root / "submitted").resolve():
        return {}
    return _import_folder(src, root, names, state, shown=str(src))


def _import_folder(src: Path, root: Path, names: list[str], state: dict, shown: str) -> dict:
    found = sorted(p for p in src.iterdir() if p.is_dir() and not p.name.startswith((".", "__MACOSX")))
    if len(found) == 1 and not _notebooks(found[0]) and any(p.is_dir() for p in found[0].iterdir()):
        found = sorted(p for p in found[0].iterdir() if p.is_dir() and not p.name.startswith("."))
    if not found:
        raise InstructorError(f"--submissions {shown} holds no student folders (one per student)")
    from ..variants import _fold

    ids: dict[str, Path] = {}
    keys: dict[str, str] = {}
    for folder in found:
        sid = student_id(folder.name)
        if _fold(sid) in keys:   # the same student: ids are compared without regard to case
            other = ids[keys[_fold(sid)]]
            raise InstructorError(f"--submissions: {other.name!r} and {folder.name!r} both "
                                  f"become student id {sid!r} (ids are compared without regard "
                                  "to case); rename one of the folders")
        ids[sid] = folder
        keys[_fold(sid)] = sid
    written = state.setdefault("imported", {})
    known = state.setdefault("folders", {})
    notes: dict[str, list[str]] = {}
    for sid, folder in ids.items():
        known[sid] = {"folder": folder.name}
        files = _notebooks(folder)
        dest = root / "submitted" / sid / ASSIGNMENT
        dest.mkdir(parents=True, exist_ok=True)
        mine = written.setdefault(sid, {})
        notes[sid] = [] if files else [f"the folder {folder.name!r} holds no notebook"]
        for name in names:
            match, note = _match(name, files)
            if note and files:
                notes[sid].append(note)
            target = dest / name
            if match is None:
                if target.exists() and mine.get(name) == _sha(target):
                    target.unlink()  # our own copy of a notebook the student has since withdrawn
                    mine.pop(name, None)
                continue
            data = match.read_bytes()
            if target.exists():
                current = _sha(target)
                if current == hashlib.sha256(data).hexdigest():
                    mine.setdefault(name, current)
                    continue
                if mine.get(name) != current:
                    raise InstructorError(
                        f"{target} differs from {match} and was not copied there by labkit grade; "
                        "it is not overwritten: move one of them away")
            target.write_bytes(data)
            mine[name] = hashlib.sha256(data).hexdigest()
    return notes


def _notebooks(folder: Path) -> list[Path]:
    inner = folder / ASSIGNMENT if (folder / ASSIGNMENT).is_dir() else folder
    return sorted(p for p in inner.glob("*.ipynb") if p.is_file())


def _match(name: str, files: list[Path]) -> tuple[Path | None, str]:
    """The submitted file for the released notebook ``name``, and a note when not exact."""
    exact = [p for p in files if p.name == name]
    if exact:
        return exact[0], ""
    stem = Path(name).stem.lower()
    near = [p for p in files if stem in p.stem.lower()]
    if len(near) == 1:
        return near[0], f"{near[0].name} taken as {name}"
    if near:
        return None, f"{name}: several files could be it ({', '.join(p.name for p in near)}); none taken"
    return None, f"{name} not in the submission"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@contextmanager
def _unpacked(archive: Path):
    """Unpack ``archive`` into a temporary folder, refusing anything unsafe (see the module)."""
    with tempfile.TemporaryDirectory(prefix="labkit-submissions-") as tmp:
        out = Path(tmp)
        try:
            with zipfile.ZipFile(archive) as zf:
                members = zf.infolist()
                if len(members) > MAX_ZIP_FILES:
                    raise InstructorError(f"{archive}: {len(members)} files, more than a class "
                                          f"download holds (at most {MAX_ZIP_FILES})")
                total = sum(m.file_size for m in members)
                if total > MAX_ZIP_BYTES:
                    raise InstructorError(f"{archive} unpacks to {total / 2 ** 20:.0f} MB, more than "
                                          f"{MAX_ZIP_BYTES // 2 ** 20} MB")
                for member in members:
                    target = _safe_target(out, member, archive)
                    if target is None:
                        continue
                    if member.is_dir():
                        target.mkdir(parents=True, exist_ok=True)
                        continue
                    target.parent.mkdir(parents=True, exist_ok=True)
                    with zf.open(member) as fin, open(target, "wb") as fout:
                        shutil.copyfileobj(fin, fout, 2 ** 20)
                    if target.stat().st_size > member.file_size:
                        raise InstructorError(f"{archive}: {member.filename} unpacks to more than "
                                              "its stated size")
        except InstructorError:
            raise   # a refusal above, already worded
        except (zipfile.BadZipFile, RuntimeError, NotImplementedError, EOFError, ValueError,
                zlib.error) as exc:  # what a damaged, truncated or encrypted archive raises
            raise InstructorError(_not_readable(archive, exc)) from None
        except OSError as exc:  # reading the archive, or writing the temporary folder (disk full)
            raise InstructorError(f"--submissions {archive} cannot be unpacked into a temporary "
                                  f"folder: {exc.strerror or exc} ({exc.filename or archive})") from None
        yield out


def _zip_like(path: Path) -> bool:
    """A zip file, or a file meant to be one (named .zip or starting as a zip does), maybe damaged."""
    if path.suffix.lower() == ".zip" or zipfile.is_zipfile(path):
        return True
    try:
        with open(path, "rb") as fh:
            return fh.read(2) == b"PK"
    except OSError:
        return False


def _not_readable(archive: Path, exc: Exception) -> str:
    return (f"--submissions {archive}: not a readable zip file ({type(exc).__name__}: {exc}); it may be "
            "damaged or incomplete: download it again, or unpack it yourself and pass the folder")


def _safe_target(out: Path, member: zipfile.ZipInfo, archive: Path) -> Path | None:
    name = member.filename.replace("\\", "/")
    parts = PurePosixPath(name).parts
    if name.startswith("/") or ".." in parts or (parts and ":" in parts[0]):
        raise InstructorError(f"{archive}: the member {member.filename!r} would be written outside "
                              "the folder it is unpacked into; refusing the whole file")
    mode = member.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise InstructorError(f"{archive}: the member {member.filename!r} is a symbolic link; "
                              "refusing the whole file")
    if not parts:
        return None
    return out.joinpath(*parts)
