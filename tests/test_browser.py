"""The notebooks in a real browser: JupyterLab + headless Debian chromium, driven by Playwright.

For the instructor source (a temporary copy of ``notebooks/``: JupyterLab autosaves, and the
committed notebooks must never be rewritten) and for a freshly generated student release (whose
kernels import the release's own ``labkit`` through ``PYTHONPATH``), one JupyterLab server per
tree opens every notebook in order, clears it, runs *Restart Kernel and Run All Cells* from the
Run menu and waits until the kernel is idle.  Then the tests look at what the page holds:

* no error output and nothing on stderr; in the student release only nbgrader's
  ``NotImplementedError`` at the first unanswered exercise, and no cell after it ran;
* every figure the committed notebook has is rendered (an ``<img>`` that loaded), the animation
  player is there with its frame and buttons, widgets render (no "Error displaying widget");
* every labkit panel found (``.labkit-panel``: notebooks 04 and 05) reacts to each of its sliders
  moved with the keyboard: a new figure, no error, and a readout that is what labkit itself
  computes for the slider values the kernel received.

The whole run happens in one module-scoped fixture that only observes (and saves screenshots to
``test-artifacts/browser/``); the tests judge the observations.  Server and browser are stopped
in the fixture's teardown whatever happens, and every wait draws on one time budget
(:data:`BUDGET_S`).  The time from a slider's keydown to its new figure on screen is printed
(a benchmark, not an assertion; the aim is ≤ 150 ms).

Notebook 01 and 02 write the files the later notebooks start from.  In the student release the
untouched notebooks stop at their first exercise, so the two files are written beforehand from
the reference solution (as a student who finished 01 and 02 would have them).
"""

from __future__ import annotations

import contextlib
import copy
import functools
import hashlib
import io
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
import pytest

import labkit
from labkit import saved_work

from . import labdriver as lab
from . import reference

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb"))
ARTIFACTS = ROOT / "test-artifacts" / "browser"
#: time budget of the whole browser run [s]: both trees, the release, start-up and teardown.
#: Every wait takes what is left of it, so a hanging page fails the run instead of blocking CI.
BUDGET_S = 420.0
#: what the whole run should take on an otherwise idle 2-core machine [s] (printed, not asserted:
#: on a machine shared with other jobs everything is slower, and the budget above is the bound)
TARGET_S = 180.0
#: notebooks that only read the hand-off files run this many at a time per tree: the two trees
#: already run side by side, so on 2 cores one at a time (more would only add page loads)
SIDE_BY_SIDE = min(3, max(1, (os.cpu_count() or 1) - 1))
TREES = ("instructor", "student")
WIDGET_MIME = "application/vnd.jupyter.widget-view+json"
#: the aim for slider keydown → new figure on screen [ms] (printed, not asserted)
AIM_MS = 150.0

browser = pytest.mark.browser


# ---------------------------------------------------------------------------------------------
# what the committed notebooks lead us to expect


@functools.cache
def _model() -> labkit.LinearModel:
    """The reference model, built once (its first critical speed compiles a polynomial)."""
    return reference.model()


@functools.cache
def _committed(path: Path):
    """The committed notebook (read once: reading and validating a notebook full of figures
    takes a while)."""
    return nbformat.read(path, as_version=4)


def _first_answer(nb) -> int | None:
    return next((i for i, c in enumerate(nb.cells) if c.cell_type == "code"
                 and c.metadata.get("nbgrader", {}).get("solution")), None)


def _figure_cells(nb) -> dict[int, int]:
    """Cell index → number of PNG figures the committed notebook shows there."""
    out = {}
    for i, c in enumerate(nb.cells):
        if c.cell_type == "code":
            n = sum("image/png" in o.get("data", {}) and WIDGET_MIME not in o.get("data", {})
                    for o in c.outputs)
            if n:
                out[i] = n
    return out


def _player_cells(nb) -> list[int]:
    """Cells whose committed output is matplotlib's JavaScript animation player."""
    return [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and any(
        'class="animation"' in o.get("data", {}).get("text/html", "") for o in c.outputs)]


def _widget_cells(nb) -> list[int]:
    return [i for i, c in enumerate(nb.cells) if c.cell_type == "code"
            and any(WIDGET_MIME in o.get("data", {}) for o in c.outputs)]


# ---------------------------------------------------------------------------------------------
# what the core computes for a panel's slider values (one entry per panel class)


def _trailer_explorer_readout(values: dict[str, float], readout: str) -> str | None:
    """The critical speed of Table 1 with the trailer's CoM at ``l2t`` and its mass scaled."""
    params = labkit.load_params().with_trailer_com(values["l2t"]).scale_trailer(values["trailer_scale"])
    crit = labkit.critical_speed(_model(), params)
    expected = "stable up to 100 m/s" if crit is None else str(crit)
    return None if readout == expected else f"readout {readout!r}, the core: {expected!r}"


def _trailer_explorer_figure(values: dict[str, float], readout: str) -> bytes:
    """The figure a TrailerExplorer built afresh here draws for these slider values."""
    from labkit.widgets import TrailerExplorer

    return _fresh_png(TrailerExplorer(_model(), labkit.load_params()), values)


_LQR_COLUMN = {"delta_t": 1, "DeltaM": 2}  # inputs [delta_f, delta_t, DeltaM]


def _lqr_actuator(readout: str) -> str:
    found = re.match(r"\s*(delta_t|DeltaM) = -\[", readout)
    assert found, f"no gains in the readout {readout!r}"
    return found.group(1)


def _lqr_tuner_readout(values: dict[str, float], readout: str) -> str | None:
    """The gains shown are python-control's LQR gains for the sliders' Q, R and speed (computed
    here from the reference model, not through labkit.lqr)."""
    import control
    import numpy as np

    actuator = _lqr_actuator(readout)
    A, B = _model().state_space(labkit.load_params(), values["vx"])
    Q = np.diag([values[f"q{k}"] for k in range(1, 5)])
    K, _, _ = control.lqr(A, B[:, [_LQR_COLUMN[actuator]]], Q, np.array([[values["R"]]]),
                          method="scipy")
    shown = [float(g.split()[0]) for g in re.search(r"-\[(.*?)\]", readout).group(1).split(", ")]
    # the readout shows 4 significant digits: a relative rounding error of at most 5e-4
    ok = len(shown) == 4 and np.allclose(shown, np.ravel(K), rtol=5.001e-4, atol=0)
    return None if ok else f"gains shown {shown}, python-control: {np.ravel(K).tolist()}"


def _lqr_tuner_figure(values: dict[str, float], readout: str) -> bytes:
    """The figure an LQRTuner for the same actuator built afresh here draws for these values."""
    from labkit.widgets import LQRTuner

    panel = LQRTuner(_model(), labkit.load_params(), _lqr_actuator(readout))
    return _fresh_png(panel, values)


def _fresh_png(panel, values: dict[str, float]) -> bytes:
    for key, value in values.items():
        panel.sliders[key].value = value
    assert panel.errors == [] and panel.values == values, (panel.errors, panel.values)
    return panel.png()


#: panel class → check of the readout shown against the core, for the kernel's slider values
EXPECTED_READOUT = {
    "labkit-trailer-explorer": _trailer_explorer_readout,
    "labkit-lqr-tuner": _lqr_tuner_readout,
}
#: built from scratch in this process: the page's figure after a move must be the same picture
#: (an update in place that leaves a stale artist behind shows up as a difference)
EXPECTED_FIGURE = {
    "labkit-trailer-explorer": _trailer_explorer_figure,
    "labkit-lqr-tuner": _lqr_tuner_figure,
}


def _pixels(png: bytes):
    import numpy as np
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"))


def _panel_kind(classes: list[str]) -> str:
    kinds = [c for c in classes if c != "labkit-panel"]
    return kinds[0] if kinds else "labkit-panel"


# ---------------------------------------------------------------------------------------------
# the run (observations only)


@dataclass
class Move:
    notebook: str
    panel: int
    kind: str
    key: str
    ms: float | None = None
    before: dict = field(default_factory=dict)   # page state of the panel before the key press
    after: dict = field(default_factory=dict)    # ... and after
    kernel_before: dict | None = None            # the kernel's panel (exact values) before
    kernel_after: dict | None = None
    png_after: bytes = b""                       # the figure the page shows after the move
    updating: bool | None = None                 # "updating…" shown while the update was pending
    problem: str | None = None


@dataclass
class NotebookRun:
    name: str
    seconds: float | None = None
    cells: list[dict] = field(default_factory=list)
    labkit_file: str = ""
    panels: list[dict] = field(default_factory=list)
    moves: list[Move] = field(default_factory=list)
    clicks: list[dict] = field(default_factory=list)  # a real click on each player's ▶
    problem: str | None = None
    phases: dict[str, float] = field(default_factory=dict)  # seconds spent in each step


class _Clock:
    """Records the seconds since the previous call under a name."""

    def __init__(self, into: dict[str, float]):
        self.into, self.last = into, time.perf_counter()

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        self.into[name] = round(now - self.last, 2)
        self.last = now


@dataclass
class TreeRun:
    tree: str
    root: Path
    notebooks: dict[str, NotebookRun] = field(default_factory=dict)
    seconds: float = 0.0
    problem: str | None = None
    leftover: list[str] = field(default_factory=list)  # kernels of its server alive after stop


def _sha(paths) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def _student_tree(release_dir: Path) -> None:
    """Hand-off files of a student who finished notebooks 01 and 02 (the reference answers)."""
    folder = release_dir / "notebooks"
    saved_work.save_equations(reference.equations(), folder)
    saved_work.save_student_model(labkit.LinearModel.from_equations(reference.equations()), folder)


def _matching_kernel_panel(page_panel: dict, kernel_panels: list[dict]) -> dict | None:
    """The kernel's panel that the page shows: same classes, every slider readout agreeing."""
    for k in kernel_panels:
        if k["classes"] != page_panel["classes"] or set(k["sliders"]) != set(page_panel["sliders"]):
            continue
        if all(_agrees(page_panel["sliders"][key]["text"], value) for key, value in k["sliders"].items()):
            return k
    return None


def _agrees(text: str, value: float) -> bool:
    """A slider's displayed readout is ``value`` to the digits shown."""
    text = text.strip().replace("\u2212", "-")  # d3-format writes a real minus sign
    try:
        shown = float(text)
    except ValueError:
        return False
    mantissa = text.lower().split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    scale = 10 ** int(text.lower().split("e")[1]) if "e" in text.lower() else 1.0
    return abs(shown - value) <= 0.5 * 10 ** -decimals * scale * (1 + 1e-9) + 1e-12


def _exercise_panels(page, nb_run: NotebookRun, shots: Path, deadline: lab.Deadline) -> None:
    panels = lab.panel_states(page)
    nb_run.panels = panels
    stem = nb_run.name.removesuffix(".ipynb")
    for panel in panels:
        index, kind = panel["index"], _panel_kind(panel["classes"])
        locator = page.locator(".labkit-panel").nth(index)
        locator.screenshot(path=str(shots / f"{stem}-panel{index}-{kind}-before.png"))
        for key, slider in panel["sliders"].items():
            move = Move(nb_run.name, index, kind, key)
            nb_run.moves.append(move)
            try:
                move.before = lab.panel_states(page)[index]
                move.kernel_before = _matching_kernel_panel(move.before, lab.kernel_panel_states(page))
                at_max = slider["now"] is not None and slider["max"] is not None \
                    and slider["now"] >= slider["max"]
                move.ms = lab.move_slider(page, index, key, deadline,
                                          "ArrowLeft" if at_max else "ArrowRight")
                move.updating = lab.showed_updating(page)
                move.after = lab.panel_states(page)[index]
                move.png_after = lab.figure_png(page, index)
                move.kernel_after = _matching_kernel_panel(move.after, lab.kernel_panel_states(page))
                locator.screenshot(path=str(shots / f"{stem}-panel{index}-{kind}-after-{key}.png"))
            except Exception as exc:  # recorded; judged by the tests
                move.problem = f"{type(exc).__name__}: {exc}" + _diagnosis(page, index, key, move)
                with contextlib.suppress(Exception):
                    page.screenshot(path=str(shots / f"{stem}-panel{index}-{key}-FAILED.png"))
                break  # a panel that did not answer one slider is not moved further (time)


# the frame a player shows: its slider's value and its picture (matplotlib's player sets both)
_JS_PLAYER_FRAME = """(index) => {
    const a = [...document.querySelectorAll('.animation')][index];
    return {slider: Number(a.querySelector('input[type=range]').value),
            src: (a.querySelector('img') || {}).src || ''};
}"""


def _click_players(page, deadline: lab.Deadline) -> list[dict]:
    """Click each animation player's ▶ with a real mouse event, as a person would: scroll it
    into view and wait until it stays put inside the window (JupyterLab may still lay out the
    cells above it), press and release the mouse at the centre of the button's box (no
    JavaScript call), and see whether the frame advances within 3 s; then pause it again."""
    out = []
    players = page.locator(".animation")
    height = page.viewport_size["height"]
    for k in range(players.count()):
        play = players.nth(k).locator("button[title=Play]")
        record: dict = {"player": k}
        try:
            box = None
            for _ in range(20):
                play.scroll_into_view_if_needed(timeout=deadline.ms(10))
                first = play.bounding_box()
                page.wait_for_timeout(250)
                box = play.bounding_box()
                if box == first and box["y"] >= 0 and box["y"] + box["height"] <= height:
                    break
            record["box"] = box
            before = page.evaluate(_JS_PLAYER_FRAME, k)
            # what a person's pointer would hit there: the button (or its icon), nothing on top
            record["hit"] = page.evaluate(
                "([x, y]) => { const e = document.elementFromPoint(x, y); "
                "return e && !!e.closest('button[title=Play]'); }",
                [box["x"] + box["width"] / 2, box["y"] + box["height"] / 2])
            page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
            end = time.monotonic() + min(3.0, deadline.ms(3) / 1000)
            after = before
            while time.monotonic() < end:
                page.wait_for_timeout(100)
                after = page.evaluate(_JS_PLAYER_FRAME, k)
                if after != before:
                    break
            record.update(before=before["slider"], after=after["slider"],
                          advanced=after["slider"] != before["slider"] and after["src"] != before["src"])
            players.nth(k).locator("button[title=Pause]").click(timeout=deadline.ms(5))
        except Exception as exc:  # recorded; the test says what happened
            record["problem"] = f"{type(exc).__name__}: {exc}"
        out.append(record)
    return out


def _diagnosis(page, index: int, key: str, move: Move) -> str:
    """Say what the kernel has after a move the page did not show: did the value arrive?"""
    try:
        now = lab.panel_states(page)[index]
        kernel = _matching_kernel_panel(now, lab.kernel_panel_states(page))
    except Exception as exc:
        return f" (no diagnosis: {type(exc).__name__}: {exc})"
    if kernel is None or move.kernel_before is None:
        return " (the page's sliders match no panel in the kernel)"
    was, got = move.kernel_before["sliders"][key], kernel["sliders"][key]
    if got == was:
        return f" (the kernel's {key} is still {was:g}: the key press never reached it)"
    same = kernel["figure_sha256"] == move.kernel_before["figure_sha256"] and \
        kernel["readout"] == move.kernel_before["readout"]
    return (f" (the kernel received {key} = {got:g}, was {was:g}, but its panel "
            + ("neither redrew nor changed its readout: the update never ran there"
               if same else "did update: the page never showed it") + ")")


def _run_tree(tree: TreeRun, chromium: str, deadline: lab.Deadline, env: dict, shots: Path,
              prepare=None) -> None:
    """One tree in its own thread: its own Playwright and chromium (Playwright's sync API is
    per thread), one JupyterLab server; every notebook in order.  Never raises: what went wrong
    is recorded in ``tree.problem`` or the notebook's ``problem``."""
    from playwright.sync_api import sync_playwright

    start = time.perf_counter()
    work = tree.root.parent / f"{tree.tree}-server"
    server = None
    try:
        if prepare is not None:
            prepare()
        server = lab.LabServer(tree.root, work, env=env)
        with sync_playwright() as pw:
            browser_ = lab.launch_chromium(pw, chromium)
            try:
                server.start(timeout=min(60, deadline.ms(60) / 1000))
                context = browser_.new_context(viewport={"width": 1400, "height": 1000})
                context.set_default_timeout(deadline.ms(30))
                _run_notebooks(tree, server, context, deadline, shots)
            finally:
                with contextlib.suppress(Exception):
                    browser_.close()
    except Exception as exc:
        log = server.log() if server is not None else ""
        tree.problem = f"{type(exc).__name__}: {exc}\nserver log:\n{log}"
    finally:
        if server is not None:
            server.stop()
            tree.leftover = [str(pid) for pid in server.kernel_pids() if lab._alive(pid)]
        tree.seconds = time.perf_counter() - start


def _writes_files(path: Path) -> bool:
    """Does the notebook save a file that later notebooks read (``saved_work.save_...``)?"""
    return any("saved_work.save_" in c.source for c in _committed(path).cells if c.cell_type == "code")


def _run_notebooks(tree: TreeRun, server: lab.LabServer, context, deadline: lab.Deadline,
                   shots: Path) -> None:
    """Notebooks up to the last one that saves a file (01, 02) run in order in one page; the
    later ones only read those files and run :data:`SIDE_BY_SIDE` at a time, each in a page of
    its own.  Panels are moved only once those kernels are idle."""
    last_writer = max((k for k, p in enumerate(NOTEBOOKS) if _writes_files(p)), default=-1)
    in_order, side_by_side = NOTEBOOKS[:last_writer + 1], NOTEBOOKS[last_writer + 1:]
    runs = {p.name: NotebookRun(p.name) for p in NOTEBOOKS}
    tree.notebooks.update(runs)
    clocks = {name: _Clock(run.phases) for name, run in runs.items()}

    def attempt(run: NotebookRun, page, step):
        if run.problem is None:
            try:
                step()
            except Exception as exc:
                run.problem = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}"
                with contextlib.suppress(Exception):
                    page.screenshot(path=str(shots / f"{run.name[:-6]}-FAILED.png"))

    def run_all(run: NotebookRun, page, path: Path, started: list[float]):
        def step():
            lab.wait_ready(page, f"notebooks/{path.name}", deadline)
            clocks[run.name]("open")
            started.append(lab.start_restart_and_run_all(page, deadline))
        attempt(run, page, step)

    def finish(run: NotebookRun, page, path: Path, started: list[float]):
        def step():
            lab.wait_run_done(page, deadline)
            run.seconds = time.perf_counter() - started[0]
            clocks[run.name]("run all")
            page.bring_to_front()
            run.cells = lab.cells(page, deadline)
            run.labkit_file = lab.kernel_exec(
                page, "import labkit as _lk; print(_lk.__file__); del _lk").strip()
            clocks[run.name]("inspect")
            lab.screenshot_notebook(page, shots / f"{path.stem}.jpg")
            clocks[run.name]("screenshot")
            _exercise_panels(page, run, shots, deadline)
            clocks[run.name]("panels")
            run.clicks = _click_players(page, deadline)
            clocks[run.name]("players")
        attempt(run, page, step)
        with contextlib.suppress(Exception):
            lab.close_notebook(page)

    page, loaded = context.new_page(), []

    def in_one_page(path: Path):
        run, started = runs[path.name], []
        clocks[path.name] = _Clock(run.phases)
        lab.load_notebook(page, server, f"notebooks/{path.name}", deadline, first=not loaded)
        loaded.append(path)
        run_all(run, page, path, started)
        finish(run, page, path, started)

    for path in in_order:
        in_one_page(path)
    if SIDE_BY_SIDE <= 1:
        for path in side_by_side:
            in_one_page(path)
        return
    for k in range(0, len(side_by_side), SIDE_BY_SIDE):
        group = side_by_side[k:k + SIDE_BY_SIDE]
        pages = {}
        for path in group:  # JupyterLab loads in each page at once
            pages[path.name] = (context.new_page(), [])
            clocks[path.name] = _Clock(runs[path.name].phases)
            lab.load_notebook(pages[path.name][0], server, f"notebooks/{path.name}", deadline,
                              workspace=path.stem)
        for path in group:
            run_all(runs[path.name], pages[path.name][0], path, pages[path.name][1])
        for path in group:
            finish(runs[path.name], pages[path.name][0], path, pages[path.name][1])
            pages[path.name][0].close()


@pytest.fixture(scope="module")
def lab_runs(tmp_path_factory) -> dict:
    """Both trees run in the browser; returns the observations and the timings."""
    chromium = lab.find_chromium()
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        lab.missing(lab.INSTALL_PLAYWRIGHT)
    t0 = time.perf_counter()
    deadline = lab.Deadline(BUDGET_S)
    base = tmp_path_factory.mktemp("browser")
    shutil.rmtree(ARTIFACTS, ignore_errors=True)
    runs: dict = {"trees": {}, "committed_before": _sha(NOTEBOOKS)}
    for tree in TREES:
        (ARTIFACTS / tree).mkdir(parents=True, exist_ok=True)
    # the release is generated (nbgrader, ~10 s) while the instructor tree runs
    release_dir = base / "student"
    release = subprocess.Popen([sys.executable, "-m", "labkit", "release", str(release_dir)],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        instructor = base / "instructor"
        (instructor / "notebooks").mkdir(parents=True)
        for path in NOTEBOOKS:  # without their stored outputs: what the page shows is this run's
            nb = copy.deepcopy(_committed(path))
            for cell in nb.cells:
                if cell.cell_type == "code":
                    cell.outputs, cell.execution_count = [], None
            nbformat.write(nb, instructor / "notebooks" / path.name)

        def prepare_student():
            out, _ = release.communicate(timeout=deadline.ms(120) / 1000)
            if release.returncode != 0:
                raise RuntimeError(f"python -m labkit release failed:\n{out}")
            _student_tree(release_dir)

        # the two trees run side by side, each with its own server and browser
        jobs = {"instructor": (TreeRun("instructor", instructor), {}, None),
                "student": (TreeRun("student", release_dir),
                            {"PYTHONPATH": str(release_dir)},  # kernels import the release's labkit
                            prepare_student)}
        threads = []
        for name, (run, env, prepare) in jobs.items():
            runs["trees"][name] = run
            thread = threading.Thread(target=_run_tree, name=f"browser-{name}", daemon=True,
                                      args=(run, chromium, deadline, env, ARTIFACTS / name, prepare))
            thread.start()
            threads.append(thread)
        for thread, run in zip(threads, runs["trees"].values(), strict=True):
            thread.join(timeout=BUDGET_S + 60)  # every wait inside is bounded by the deadline
            if thread.is_alive():
                run.problem = f"{thread.name} still running after {BUDGET_S + 60:.0f} s"
    finally:
        if release.poll() is None:
            release.kill()
            release.wait()
    runs["leftover"] = {pid: cmd for pid, cmd in lab.live_descendants(os.getpid()).items()
                        if re.search(r"chrom|jupyter|ipykernel|playwright|node", cmd)}
    runs["committed_after"] = _sha(NOTEBOOKS)
    runs["seconds"] = time.perf_counter() - t0
    _write_timings(runs)
    return runs


def _write_timings(runs: dict) -> None:
    data = {"total_s": runs["seconds"], "trees": {}}
    for name, tree in runs["trees"].items():
        data["trees"][name] = {
            "seconds": tree.seconds,
            "run_all_s": {n: r.seconds for n, r in tree.notebooks.items()},
            "phases_s": {n: r.phases for n, r in tree.notebooks.items()},
            "slider_to_figure_ms": [{"notebook": m.notebook, "panel": m.kind, "slider": m.key,
                                     "ms": m.ms} for r in tree.notebooks.values() for m in r.moves],
        }
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / "timings.json").write_text(json.dumps(data, indent=2))


def _tree(lab_runs, name) -> TreeRun:
    tree = lab_runs["trees"][name]
    assert tree.problem is None, tree.problem
    return tree


def _notebook(lab_runs, tree_name, nb_name) -> NotebookRun:
    run = _tree(lab_runs, tree_name).notebooks[nb_name]
    assert run.problem is None, run.problem
    return run


def _shown(lab_runs, tree: str, name: str):
    """The browser's run of notebook ``name`` in ``tree``, its committed source, and the index
    of the first cell past what the run shows (the untouched release stops at its first answer)."""
    run = _notebook(lab_runs, tree, name)
    committed = _committed(ROOT / "notebooks" / name)
    first = _first_answer(committed)
    return run, committed, len(committed.cells) if tree == "instructor" or first is None else first


_CASES = [pytest.param(t, p.name, id=f"{t}-{p.stem}") for t in TREES for p in NOTEBOOKS]


# ---------------------------------------------------------------------------------------------
# the tests


@browser
@pytest.mark.parametrize(("tree", "name"), _CASES)
def test_run_all_shows_no_error(lab_runs, tree, name):
    run = _notebook(lab_runs, tree, name)
    committed = _committed(ROOT / "notebooks" / name)
    code = [c for c in run.cells if c["type"] == "code"]
    assert len(run.cells) == len(committed.cells)
    errors = [(c["index"], o["ename"], o["evalue"]) for c in code for o in c["outputs"]
              if o["type"] == "error"]
    stderr = [(c["index"], o["text"]) for c in code for o in c["outputs"]
              if o["type"] == "stream" and o["name"] == "stderr"]
    assert stderr == []
    first = _first_answer(committed)
    if tree == "instructor" or first is None:
        assert errors == []
        assert all(c["count"] is not None for c in code), "a cell did not run"
    else:
        # the untouched release stops at its first exercise (nbgrader's stub) and nowhere else
        assert [(i, e) for i, e, _ in errors] == [(first, "NotImplementedError")], errors
        ran = [c["index"] for c in code if c["count"] is not None]
        assert ran and max(ran) == first
        assert all(c["count"] is not None for c in code if c["index"] <= first)


@browser
@pytest.mark.parametrize(("tree", "name"), _CASES)
def test_every_figure_and_widget_renders(lab_runs, tree, name):
    run, committed, last = _shown(lab_runs, tree, name)
    by_index = {c["index"]: c for c in run.cells}
    figures = {i: n for i, n in _figure_cells(committed).items() if i < last}
    players = [i for i in _player_cells(committed) if i < last]
    widgets = [i for i in _widget_cells(committed) if i < last]
    if tree == "instructor":
        assert figures or widgets or name.startswith("02"), "nothing to look at: wrong notebook?"
    for i, n in figures.items():
        shown = by_index[i]["images"]
        assert len(shown) >= n and all(im["ok"] for im in shown), (i, shown)
    for i in players:
        player = by_index[i]["player"]
        assert player is not None, f"cell {i}: no animation player"
        assert player["frame"] and player["slider"] and player["buttons"] >= 5, \
            (i, {k: v for k, v in player.items() if k != "bodies"})
        # both bodies in every frame: each frame has car- and trailer-coloured pixels, at least
        # a tenth of what the first (true-scale) frame has (the view zooms out by at most ~2)
        bodies = player["bodies"]
        assert bodies and all(b is not None for b in bodies), f"cell {i}: frames not decoded"
        car0, trailer0 = bodies[0]
        lost = [k for k, (car, trailer) in enumerate(bodies) if car < 0.1 * car0 or trailer < 0.1 * trailer0]
        assert car0 > 1000 and trailer0 > 1000 and not lost, f"cell {i}: a body leaves frames {lost}"
    for i in widgets:
        assert by_index[i]["widgets"] > 0 and by_index[i]["widgetErrors"] == 0, (i, by_index[i])
    if widgets:  # the notebooks' widgets are labkit panels
        assert run.panels, "a widget notebook without a labkit panel in the page"
        assert all(p["figureOk"] and p["error"] == "" for p in run.panels), run.panels
        for p in run.panels:  # crisp: shown at the size it was rendered at, pixel for pixel
            assert abs(p["shownWidth"] - p["naturalWidth"]) <= 1, \
                (p["classes"], p["shownWidth"], p["naturalWidth"])


@browser
@pytest.mark.parametrize(("tree", "name"), _CASES)
def test_a_real_click_on_play_starts_each_animation(lab_runs, tree, name):
    """A mouse click (not a JavaScript call) at the centre of each player's ▶ advances its frame."""
    run, committed, last = _shown(lab_runs, tree, name)
    players = [i for i in _player_cells(committed) if i < last]
    assert len(run.clicks) == len(players), (players, run.clicks)
    for click in run.clicks:
        assert "problem" not in click, click
        assert click["hit"], f"player {click['player']}: something lies over its ▶ {click}"
        assert click["advanced"], f"player {click['player']}: a click on ▶ did not start it {click}"


@browser
@pytest.mark.parametrize("tree", TREES)
def test_kernels_import_the_trees_own_labkit(lab_runs, tree):
    root = _tree(lab_runs, tree).root
    expected = ROOT if tree == "instructor" else root
    for run in lab_runs["trees"][tree].notebooks.values():
        assert run.problem is None, run.problem
        assert Path(run.labkit_file).resolve().is_relative_to(expected.resolve()), run.labkit_file


@browser
@pytest.mark.parametrize("tree", TREES)
def test_panel_sliders_update_readout_and_figure(lab_runs, tree):
    runs = _tree(lab_runs, tree).notebooks.values()
    moves = [m for r in runs for m in r.moves]
    for run in runs:
        assert run.problem is None, run.problem
        for panel in run.panels:
            assert panel["sliders"], f"{run.name}: a panel without labkit-slider-* sliders"
    for m in moves:
        where = f"{m.notebook} {m.kind} slider {m.key}"
        assert m.problem is None, f"{where}: {m.problem}"
        assert m.after["src"] != m.before["src"] and m.after["figureOk"], f"{where}: no new figure"
        assert m.after["error"] == "", f"{where}: {m.after['error']}"
        assert m.updating, f"{where}: no 'updating…' state while the update was pending"
        assert "updating…" not in m.after["status"], f"{where}: still 'updating…' after the update"
        assert m.kernel_before and m.kernel_after, f"{where}: page and kernel disagree on the sliders"
        assert m.kernel_after["sliders"][m.key] != m.kernel_before["sliders"][m.key], \
            f"{where}: the key press did not move the slider"
        assert m.kernel_after["readout"] is not None
        expected = EXPECTED_READOUT.get(m.kind)
        assert expected is not None, f"no expected readout for panel {m.kind}: add it to EXPECTED_READOUT"
        readout = m.after["readout"].strip()
        assert expected(m.kernel_after["sliders"], readout) is None, \
            f"{where}: {expected(m.kernel_after['sliders'], readout)}"
        # the page shows the kernel's current figure, and that is the core's picture for the values
        assert hashlib.sha256(m.png_after).hexdigest() == m.kernel_after["figure_sha256"], where
        figure = EXPECTED_FIGURE.get(m.kind)
        assert figure is not None, f"no expected figure for panel {m.kind}: add it to EXPECTED_FIGURE"
        shown, drawn = _pixels(m.png_after), _pixels(figure(m.kernel_after["sliders"], readout))
        assert shown.shape == drawn.shape, where
        differ = (shown != drawn).any(axis=-1).mean()
        assert differ == 0.0, f"{where}: {differ:.2%} of the pixels differ from a fresh panel's figure"
    if tree == "instructor":
        found = {m.kind for m in moves}
        wanted = {"labkit-trailer-explorer": "04", "labkit-lqr-tuner": "05"}
        for kind, prefix in wanted.items():
            if any(p.name.startswith(prefix) for p in NOTEBOOKS):
                assert kind in found, f"notebook {prefix} is there, its {kind} panel was not moved"


@browser
def test_slider_to_figure_latency(lab_runs, record_property):
    """Printed: keydown → new figure on screen for every slider of every panel (aim ≤ 150 ms)."""
    rows = [(tree, m) for tree in TREES for r in _tree(lab_runs, tree).notebooks.values()
            for m in r.moves]
    lines = [f"browser run: {lab_runs['seconds']:.1f} s in all (target {TARGET_S:.0f} s on an idle "
             f"machine, bound {BUDGET_S:.0f} s; {os.cpu_count()} cores, load "
             f"{os.getloadavg()[0]:.1f} at the end; {SIDE_BY_SIDE} notebook(s) at a time per tree)"]
    for tree in TREES:
        t = lab_runs["trees"][tree]
        steps = ", ".join(f"{n[:2]} {r.seconds:.1f} s" for n, r in t.notebooks.items()
                          if r.seconds is not None)
        lines.append(f"  {tree}: {t.seconds:.1f} s (server up to down); restart + run all: {steps}")
    for tree, m in rows:
        if m.ms is not None:
            flag = "" if m.ms <= AIM_MS else f"  (above the {AIM_MS:.0f} ms aim)"
            lines.append(f"  {tree} {m.notebook[:2]} {m.kind} {m.key}: {m.ms:.0f} ms{flag}")
        else:
            lines.append(f"  {tree} {m.notebook[:2]} {m.kind} {m.key}: no new figure ({m.problem})")
    for tree in TREES:   # the figure the aim is about: the median over a panel's sliders
        for kind in sorted({m.kind for t, m in rows if t == tree}):
            ms = [m.ms for t, m in rows if t == tree and m.kind == kind and m.ms is not None]
            if ms:
                lines.append(f"  {tree} {kind}: median {statistics.median(ms):.0f} ms over {len(ms)} "
                             f"sliders, slowest {max(ms):.0f} ms (aim: median <= {AIM_MS:.0f} ms at load "
                             f"<= 3; load {os.getloadavg()[0]:.1f} now)")
    # shown in the terminal summary of the run (conftest.py), also from an xdist worker
    record_property("printed", "\n".join(lines))
    # a move that failed is reported by the panel test; every other one was timed
    assert all(m.ms is not None and m.ms > 0 for _, m in rows if m.problem is None)


@browser
def test_no_process_left_behind(lab_runs):
    assert lab_runs["leftover"] == {}
    for tree in TREES:
        assert lab_runs["trees"][tree].leftover == []


@browser
def test_committed_notebooks_untouched_and_screenshots_saved(lab_runs):
    assert lab_runs["committed_after"] == lab_runs["committed_before"]
    for tree in TREES:
        for path in NOTEBOOKS:
            shot = ARTIFACTS / tree / f"{path.stem}.jpg"
            assert shot.is_file() and shot.stat().st_size > 10_000, shot
        for run in lab_runs["trees"][tree].notebooks.values():
            for panel in run.panels:
                stem = f"{run.name[:-6]}-panel{panel['index']}-{_panel_kind(panel['classes'])}"
                assert (ARTIFACTS / tree / f"{stem}-before.png").is_file()
            for m in run.moves:  # a move that failed is reported by the panel test
                if m.problem is None:
                    stem = f"{run.name[:-6]}-panel{m.panel}-{m.kind}"
                    assert (ARTIFACTS / tree / f"{stem}-after-{m.key}.png").is_file()
    assert (ARTIFACTS / "timings.json").is_file()


# ---------------------------------------------------------------------------------------------
# without a browser: skip locally, fail under CI (no browser needed for these)


def test_missing_chromium_skips_with_the_install_command():
    with pytest.raises(pytest.skip.Exception, match="apt-get install chromium"):
        lab.find_chromium(env={}, which=lambda name: None)
    with pytest.raises(pytest.skip.Exception):
        lab.find_chromium(env={"CI": "false"}, which=lambda name: None)


def test_missing_chromium_fails_under_ci():
    with pytest.raises(pytest.fail.Exception, match="CI=true"):
        lab.find_chromium(env={"CI": "true"}, which=lambda name: None)


def test_chromium_found_on_path():
    assert lab.find_chromium(env={"CI": "true"}, which={"chromium": "/usr/bin/chromium"}.get) \
        == "/usr/bin/chromium"


def test_agrees_reads_slider_readouts_to_the_digits_shown():
    assert _agrees("1.09", 2 ** 0.125) and _agrees("\u22120.45", -0.45)
    assert not _agrees("1.09", 1.1) and not _agrees("", 1.0) and not _agrees("1.0e+6", 1.2e6)
    assert _agrees("1.0e+6", 1.04e6) and _agrees("25.0", 25.04) and not _agrees("25.0", 25.06)
