"""The documentation: every code block of every page runs as written, or is checked another way,
with the reason stated.

The pages are ``README.md``, every ``docs/*.md`` and ``benchmarks/README.md`` (:data:`PAGES`).
Their blocks are read with mistune (nbconvert's Markdown parser, so in every environment the
project's install makes): fenced blocks with their language, and indented blocks.  A block or a
page added later is picked up without touching this file:

* **python** blocks of one page all run, in page order, in one fresh interpreter (a later block
  uses what an earlier one defined, as a reader's session does), from an empty temporary folder
  outside the project (so nothing of the project's folder is importable but the installed
  package), with matplotlib's Agg backend.  A line ending in ``# → text`` must print that text.
* **shell** blocks (``bash``, ``sh``, ``shell``, ``console`` or no language) are split into
  simple commands (comments dropped, ``&&`` and lines split).  Each command is matched against
  :data:`RULES`, in order; the first match says how it is checked: run as written in the
  temporary copy (``HOME`` a temporary folder too, so ``~/grading`` is a scratch folder), or
  checked another way by a function whose docstring gives the reason (a server that never
  returns, a download of a hundred packages, the test suite itself).  A command no rule matches
  fails the test, naming the block and the command: give it a rule, with its reason.

Blocks under the README's heading "Students: in a release", and the blocks of the release's own
``README.md`` (``labkit.instructor.release._README``), run in a student release made by
``python -m labkit release`` (they are written for one); all other shell blocks in a copy of the
sources (they say "in the project folder").  In both, ``.venv`` is a link to the environment
running this test, which the quick start's own install made (``.ci/run`` runs that install for
real, on a clean clone).  Every link from one page to another file of the project must lead to a
file that exists, and to a heading of it when it names one.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import mistune
import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: every page of the documentation, README first
PAGES = [README, *sorted((ROOT / "docs").glob("*.md")), ROOT / "benchmarks" / "README.md"]
API_PAGE = ROOT / "docs" / "api.md"
README_LINES = 150  # the README is a start: what labkit is, the two commands, the starts, links
SHELL_LANGUAGES = {"", "bash", "sh", "shell", "console"}
RELEASE_SECTION = "Students: in a release"
QUICK_SECTION = "The two commands"
ARROW = re.compile(r"#\s*→\s*(.+?)\s*$")
TIMEOUT = 600  # s for one command; the slowest (a release, the test collection) takes about 30 s
# the project as a clean clone has it (what a reader runs the README in)
_LEFT_OUT = shutil.ignore_patterns(".venv", ".git", "explore", "test-artifacts", "__pycache__",
                                   "*.pyc", ".pytest_cache", ".ruff_cache", "*.egg-info",
                                   "car_trailer_*.json")


@dataclasses.dataclass(frozen=True)
class Block:
    """One code block of a page."""

    number: int        # 1-based, in page order
    language: str
    code: str
    section: str       # the nearest heading above it
    readme: str = "README"  # which page: "README", "docs/api.md", ..., or "release"

    @property
    def id(self) -> str:
        slug = re.sub(r"[^a-z0-9]+", "-", self.section.lower()).strip("-")
        page = re.sub(r"[^A-Za-z0-9]+", "-", self.readme).strip("-")
        return f"{page}-{self.number}-{self.language or 'plain'}-{slug}"

    @property
    def in_release(self) -> bool:
        return self.readme == "release" or (self.readme == "README" and self.section == RELEASE_SECTION)


def readme_blocks(text: str, readme: str = "README") -> list[Block]:
    """Every code block of ``text`` with its language and section."""
    tokens = mistune.create_markdown(renderer="ast")(text)
    blocks, section = [], ""
    for token in tokens:
        if token["type"] == "heading":
            section = "".join(child.get("raw", "") for child in token.get("children", []))
        elif token["type"] == "block_code":
            info = (token.get("attrs") or {}).get("info") or ""
            blocks.append(Block(len(blocks) + 1, info.split()[0].lower() if info else "",
                                token["raw"], section, readme))
    return blocks


def _release_readme() -> str:
    from labkit.instructor.release import _README

    return _README


def _page_name(page: Path) -> str:
    return "README" if page == README else page.relative_to(ROOT).as_posix()


BLOCKS = [b for page in PAGES for b in readme_blocks(page.read_text(encoding="utf-8"), _page_name(page))]
PYTHON = [b for b in BLOCKS if b.language == "python"]
SHELL = [b for b in BLOCKS if b.language in SHELL_LANGUAGES]
RELEASE_BLOCKS = readme_blocks(_release_readme(), "release")
RELEASE_SHELL = [b for b in RELEASE_BLOCKS if b.language in SHELL_LANGUAGES]


def test_every_block_is_python_or_shell():
    """A block in another language would be checked by nothing: say here how to check it."""
    other = [b.id for b in BLOCKS + RELEASE_BLOCKS if b not in PYTHON + SHELL + RELEASE_SHELL]
    assert not other, f"README blocks in a language this test does not run: {other}"
    assert PYTHON and SHELL and RELEASE_SHELL


# ---------------------------------------------------------------------------------------------
# where the blocks run


def _linked_copy(src: Path, dest: Path) -> Path:
    shutil.copytree(src, dest, symlinks=True, ignore=_LEFT_OUT)
    (dest / ".venv").symlink_to(sys.prefix, target_is_directory=True)
    return dest


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    """A copy of the sources, with ``.venv`` the environment of this test."""
    return _linked_copy(ROOT, tmp_path_factory.mktemp("readme") / "project")


@pytest.fixture(scope="module")
def release(tmp_path_factory) -> Path:
    """A student release (what the student quick start is written for), with ``.venv`` linked."""
    from labkit.instructor.release import make_release

    out = make_release(tmp_path_factory.mktemp("readme-release") / "release")
    (out / ".venv").symlink_to(sys.prefix, target_is_directory=True)
    return out


def _environment(home: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MPLBACKEND", "VIRTUAL_ENV")}
    env.update(HOME=str(home), MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")
    return env


# ---------------------------------------------------------------------------------------------
# python blocks


PYTHON_PAGES = sorted({b.readme for b in PYTHON})


@pytest.mark.parametrize("page", PYTHON_PAGES)
def test_the_python_blocks_run_as_written_from_any_folder_and_print_what_they_say(page, tmp_path):
    blocks = [b for b in PYTHON if b.readme == page]
    script = "\n\n".join(b.code for b in blocks)
    probe = "\nimport labkit as _l, pathlib as _p; print('labkit from', _p.Path(_l.__file__).parent)\n"
    folder = tmp_path / "anywhere"
    folder.mkdir()
    done = subprocess.run([sys.executable, "-"], input=script + probe, capture_output=True, text=True,
                          timeout=TIMEOUT, cwd=folder, env=_environment(tmp_path))
    assert done.returncode == 0, f"{page}: {done.stderr[-4000:]}"
    assert f"labkit from {ROOT / 'labkit'}" in done.stdout  # the installed package, nothing else
    promised = [m.group(1) for b in blocks for line in b.code.splitlines() if (m := ARROW.search(line))]
    out = iter(done.stdout.splitlines())
    for text in promised:  # in order, each on a line of its own
        assert any(text == line.strip() for line in out), f"{page}: {text!r} not printed:\n{done.stdout}"


def test_the_pages_keep_their_promised_outputs():
    """At least the critical speed's ``# → text`` is left, so the run above proves numbers."""
    assert any(ARROW.search(line) for b in PYTHON for line in b.code.splitlines())


def test_the_readme_is_a_start_and_every_link_leads_somewhere():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_LINES, f"README.md has {len(lines)} lines (at most {README_LINES})"
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue  # a web address
            path, _, anchor = target.partition("#")
            file = (page.parent / path).resolve() if path else page
            assert file.exists(), f"{_page_name(page)}: the link {target!r} leads to no file"
            if anchor and file.suffix == ".md":
                headings = [_anchor(h) for h in re.findall(r"^#+ (.+)$", file.read_text(encoding="utf-8"),
                                                            flags=re.MULTILINE)]
                assert anchor in headings, f"{_page_name(page)}: {target!r}: no such heading in {path}"


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


# ---------------------------------------------------------------------------------------------
# shell blocks: rules


@dataclasses.dataclass
class Shell:
    """The state of a block's commands: the folder, ``PATH``, the environment."""

    cwd: Path
    env: dict[str, str]
    folder: Path  # the project copy or the release the block is written for

    def run(self, argv: list[str], what: str) -> subprocess.CompletedProcess:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=TIMEOUT, cwd=self.cwd,
                              env=self.env)
        assert done.returncode == 0, f"{what}: {argv}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
        return done

    def program(self, name: str) -> str:
        """A program as the shell finds it: a path relative to the folder, or on PATH."""
        if "/" in name:
            path = (self.cwd / name)
            assert path.exists(), f"{name} does not exist in {self.cwd}"
            return str(path)
        found = shutil.which(name, path=self.env["PATH"])
        assert found, f"{name} is not on PATH"
        return found


def run_as_written(shell: Shell, argv: list[str]) -> None:
    """Cheap and confined to the temporary folders: run it."""
    shell.run([shell.program(argv[0]), *argv[1:]], "run as written")


def change_folder(shell: Shell, argv: list[str]) -> None:
    """``cd``: a shell builtin; the folder must exist (made by the commands before it)."""
    target = Path(argv[1] if len(argv) > 1 else shell.env["HOME"])
    target = target if target.is_absolute() else shell.cwd / target
    assert target.is_dir(), f"cd {argv[1:]}: no such folder (the commands before it make it?)"
    shell.cwd = target


def activate(shell: Shell, argv: list[str]) -> None:
    """``source .venv/bin/activate``: a shell builtin; its effect is the environment's bin first on
    PATH (the test's own environment, which ``.venv`` links to)."""
    script = shell.cwd / argv[1]
    assert script.is_file(), f"{argv[1]} does not exist in {shell.cwd}"
    shell.env["PATH"] = f"{script.parent}{os.pathsep}{shell.env['PATH']}"
    shell.env["VIRTUAL_ENV"] = str(script.parent.parent)


def make_venv(shell: Shell, argv: list[str]) -> None:
    """``python3 -m venv .venv``: not run, because ``.venv`` is the linked environment this very
    command made and the install filled (``.ci/run`` runs both on a clean clone).  Checked: the
    command works and its Python is the version the README requires."""
    python = shell.program(argv[0])
    shell.run([python, "-m", "venv", "--help"], "venv")
    version = shell.run([python, "-c", "import sys; print(*sys.version_info[:2])"], "version")
    assert tuple(map(int, version.stdout.split())) >= (3, 11), version.stdout


def pip_install(shell: Shell, argv: list[str]) -> None:
    """``pip install -c constraints.txt -e TARGET``: not run, since it downloads about a hundred
    packages (``.ci/run`` runs it on a clean clone).  Checked: the files it names exist; every
    extra it names is declared; every requirement it installs is pinned in the constraints and
    installed here at that version (the environment of this test is what it made); a student
    release's install brings no instructor tools."""
    args = argv[argv.index("install") + 1:]
    assert "-c" in args and "-e" in args, f"not the README's install form: {argv}"
    constraints = shell.cwd / args[args.index("-c") + 1]
    target = args[args.index("-e") + 1]
    path, _, extras = target.partition("[")
    extras = [e for e in extras.rstrip("]").split(",") if e]
    project = tomllib.loads((shell.cwd / path / "pyproject.toml").read_text())["project"]
    declared = project.get("optional-dependencies", {})
    assert set(extras) <= set(declared), f"extras {set(extras) - set(declared)} are not declared"
    pins = {}
    for line in constraints.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            req = Requirement(line)
            pins[req.name.lower().replace("_", "-")] = req
    wanted = [Requirement(r) for r in project["dependencies"] + [r for e in extras for r in declared[e]]]
    for req in wanted:
        name = req.name.lower().replace("_", "-")
        assert name in pins, f"{req.name} is not pinned in {constraints.name}"
        assert pins[name].specifier.contains(metadata.version(req.name)), \
            f"{req.name} {metadata.version(req.name)} here, {pins[name]} in {constraints.name}"
    if (shell.folder / ".labkit-release").exists():
        assert "nbgrader" not in {r.name for r in wanted}, "the student install brings nbgrader"


def jupyter_lab(shell: Shell, argv: list[str]) -> None:
    """``jupyter lab DIR``: not run, because it starts a server that does not return
    (``tests/test_browser.py`` starts one for real).  Checked: JupyterLab answers ``--help`` and
    DIR holds the notebooks."""
    shell.run([shell.program(argv[0]), "lab", "--help"], "jupyter lab")
    folders = [a for a in argv[2:] if not a.startswith("-")]
    for folder in folders:
        assert sorted((shell.cwd / folder).glob("[0-9][0-9]-*.ipynb")), f"no notebooks in {folder}"


def labkit_explore(shell: Shell, argv: list[str]) -> None:
    """``python -m labkit explore``: run as written up to JupyterLab, which gets ``--help`` instead
    of starting a server that does not return; the copies are made, in the temporary folder."""
    extra = ["--help"] if "--" in argv else ["--", "--help"]
    done = shell.run([shell.program(argv[0]), *argv[1:], *extra], "labkit explore")
    assert "JupyterLab on the copies" in done.stdout
    assert sorted((shell.folder / "explore").glob("[0-9][0-9]-*.ipynb")), "no copies made"


def pytest_run(shell: Shell, argv: list[str]) -> None:
    """``python -m pytest ...``: the test suite itself (running it from inside itself would
    recurse; ``.ci/run`` runs it).  Checked: with the same arguments it collects tests."""
    done = shell.run([shell.program(argv[0]), *argv[1:], "--collect-only", "-q", "-p",
                      "no:cacheprovider"], "pytest --collect-only")
    assert re.search(r"\d+ tests? collected", done.stdout), done.stdout[-1000:]


def takes_minutes(shell: Shell, argv: list[str]) -> None:
    """``nbgrader …`` and ``labkit grade``: grading takes minutes per submission and needs
    submissions (``tests/test_grade.py`` grades a whole class end to end).
    Checked: the command and its subcommand answer ``--help``."""
    words = [argv[0]]
    rest = argv[1:]
    if rest[:2] == ["-m", "labkit"]:
        words, rest = [*words, "-m", "labkit"], rest[2:]
    shell.run([shell.program(words[0]), *words[1:], rest[0], "--help"], "--help")


def stores_outputs(shell: Shell, argv: list[str]) -> None:
    """``python -m labkit execute``: it runs all five notebooks from fresh kernels (a minute and
    more) and rewrites their outputs; ``tests/test_notebooks.py`` and nbval hold the committed
    outputs to what it stores.  Checked: the command answers ``--help``."""
    shell.run([shell.program(argv[0]), *argv[1:3], "execute", "--help"], "--help")


#: (pattern on the command as written, how it is checked); the first match wins
RULES: list[tuple[str, Callable[[Shell, list[str]], None]]] = [
    (r"^cd\b", change_folder),
    (r"^(source|\.) \S*activate$", activate),
    (r"^python3? -m venv \S+$", make_venv),
    (r"^\S*pip install\b", pip_install),
    (r"^\S*jupyter lab\b", jupyter_lab),
    (r"^\S*python3? -m labkit explore\b", labkit_explore),
    (r"^\S*python3? -m labkit (release|course|variants)\b", run_as_written),
    (r"^\S*python3? -m labkit grade\b", takes_minutes),
    (r"^\S*python3? -m labkit execute$", stores_outputs),
    (r"^nbgrader \w+", takes_minutes),
    (r"^\S*python3? -m pytest\b", pytest_run),
    (r"^\S*ruff check\b", run_as_written),
]


def commands(code: str) -> list[list[str]]:
    """The simple commands of a shell block, as word lists: comments dropped, lines and ``&&``
    or ``;`` split (the README's blocks use no pipes or redirections; a test below says so)."""
    out: list[list[str]] = []
    for line in code.replace("\\\n", " ").splitlines():
        lexer = shlex.shlex(line, posix=True, punctuation_chars=True)
        lexer.whitespace_split = True
        current: list[str] = []
        for word in lexer:
            if word in ("&&", ";"):
                out.append(current)
                current = []
            else:
                assert not set(word) <= set("|&<>()"), f"{line!r}: {word!r} is not handled here"
                current.append(word)
        if current:
            out.append(current)
    return [c for c in out if c]


def _tilde(word: str, home: str) -> str:
    return home + word[1:] if word == "~" or word.startswith("~/") else word


# slow: the blocks make a release, a course and grade in a copy of the project (one to ten minutes
# each on a busy machine); the quick run (-m "not slow") leaves them to the full run
@pytest.mark.slow
@pytest.mark.parametrize("block", SHELL + RELEASE_SHELL, ids=[b.id for b in SHELL + RELEASE_SHELL])
def test_the_shell_blocks_run_or_are_checked(block, request, tmp_path):
    folder = request.getfixturevalue("release" if block.in_release else "project")
    home = tmp_path / "home"
    home.mkdir()
    shell = Shell(cwd=folder, env=_environment(home), folder=folder)
    # a fresh shell has the system's python3 but not the project's tools on PATH
    venv_bin = str(Path(sys.prefix) / "bin")
    shell.env["PATH"] = os.pathsep.join(p for p in shell.env["PATH"].split(os.pathsep)
                                        if Path(p) != Path(venv_bin))
    found = commands(block.code)
    assert found, f"README block {block.id} holds no command"
    for words in found:
        command = shlex.join(words)
        rule = next((check for pattern, check in RULES if re.search(pattern, command)), None)
        assert rule is not None, (f"README block {block.id}: no rule says how to check {command!r}; "
                                  "add one to RULES in tests/test_readme.py, with its reason")
        rule(shell, [_tilde(w, shell.env["HOME"]) for w in words])


def test_every_rule_says_why_it_does_not_run_a_command_as_written():
    for _, check in RULES:
        assert check.__doc__ and len(check.__doc__.split()) > 5, check.__name__


def test_ci_runs_exactly_the_quick_starts_install_and_test_command():
    """The two-command set-up of a fresh machine is what .ci/run does (without JupyterLab)."""
    quick = next(b for b in SHELL if b.readme == "README" and b.section == QUICK_SECTION)
    steps = [shlex.join(c) for c in commands(quick.code)]
    ci = [shlex.join(c) for c in commands("\n".join(
        line for line in (ROOT / ".ci" / "run").read_text().splitlines()
        if line.startswith((".venv/bin/", "python3 -m venv"))))]
    starts_lab = [c for c in steps if "jupyter lab" in c or "labkit explore" in c]
    assert starts_lab and ci == [c for c in steps if c not in starts_lab], (ci, steps)


def test_the_student_start_installs_no_instructor_extra_and_opens_the_release():
    student = [b for b in SHELL if b.readme == "README" and b.section == RELEASE_SECTION]
    assert len(student) == 1
    for text in (student[0].code, *(b.code for b in RELEASE_SHELL)):
        assert "pip install -c constraints.txt -e ." in text and "[" not in text  # no extras
        assert "jupyter lab notebooks" in text
    prose = " ".join(README.read_text(encoding="utf-8").split())
    assert "students work in a *release*" in prose and "Students never work in this repository" in prose


def test_the_api_table_lists_every_public_module_and_its_all():
    """The API page has one row per public module (``tests/make_api_table.py``
    says which) with that module's ``__all__``, in order: a name added to or dropped from an
    ``__all__`` without the README fails here, naming the module."""
    from tests.make_api_table import rows

    text = API_PAGE.read_text(encoding="utf-8")
    assert "\n## API: what each module exports\n" in text, "docs/api.md has no API section"
    section = text.split("\n## API: what each module exports\n", 1)[1].split("\n#", 1)[0]
    listed = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`labkit"):
            listed[cells[0].strip("`")] = re.findall(r"`([^`]+)`", cells[2])
    for name, _, names in rows():
        assert name in listed, f"docs/api.md API table: no row for {name}"
        assert listed.pop(name) == names, (f"docs/api.md API table: the row of {name} is not its __all__ "
                                           "(python -m tests.make_api_table prints the table)")
    assert listed == {}, f"docs/api.md API table: rows for modules that are not public: {sorted(listed)}"
