"""Drive JupyterLab in headless chromium: the server, the browser and notebook actions.

Used by ``tests/test_browser.py``.  The server runs from this interpreter's environment on
127.0.0.1 (a free port, a random token) with its own runtime, settings and workspace folders, so
neither the developer's JupyterLab settings nor a leftover kernel file is involved.  The browser
is Debian's ``chromium`` driven by Playwright's Python package (no browser download).
"""

from __future__ import annotations

import base64
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Mapping
from pathlib import Path

import pytest

#: chromium must not reach for the (closed) network: updates, sync, QUIC probes, first-run pages
CHROMIUM_FLAGS = ["--no-sandbox", "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--disable-quic", "--no-first-run", "--disable-gpu"]

INSTALL_CHROMIUM = ("Debian's chromium is not installed (the browser test uses it, never a download): "
                    "install it with `sudo apt-get install chromium` (`.ci/run` does this on CI)")
INSTALL_PLAYWRIGHT = ("Playwright is not installed: install the browser extra with "
                      "`.venv/bin/pip install -c constraints.txt -e \".[dev,instructor,browser]\"`")

#: JupyterLab user settings for the test server: no news or update pop-ups over the notebook, and
#: every cell kept in the page (no windowing), so outputs far down a notebook can be inspected.
LAB_SETTINGS = {
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings":
        {"fetchNews": "false", "checkForUpdates": False},
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": {"windowingMode": "none"},
}


def missing(message: str, env: Mapping[str, str] = os.environ) -> None:
    """A tool the browser test needs is missing: a skip locally, a failure under ``CI=true``."""
    if env.get("CI", "").lower() == "true":
        pytest.fail(f"{message} (CI=true: a missing browser fails the run instead of skipping it)",
                    pytrace=False)
    pytest.skip(message)


def find_chromium(env: Mapping[str, str] = os.environ,
                  which: Callable[[str], str | None] = shutil.which) -> str:
    """The path of Debian's chromium (or skip / fail as :func:`missing` says)."""
    path = which("chromium")
    if path is None:
        missing(INSTALL_CHROMIUM, env)
    return path


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Deadline:
    """A time budget shared by every wait of a run, so the whole run is bounded."""

    def __init__(self, seconds: float):
        self.end = time.monotonic() + seconds

    def ms(self, cap_s: float) -> float:
        """Milliseconds to wait at most: ``cap_s`` or what is left of the budget (at least 1 s)."""
        return 1000 * max(1.0, min(cap_s, self.end - time.monotonic()))


class LabServer:
    """``jupyter lab`` serving ``root`` on loopback; :meth:`stop` always leaves no process behind.

    Parameters
    ----------
    root : Path
        The folder the server serves (a temporary copy, never the committed notebooks).
    work : Path
        A private folder for the server's runtime files, settings, workspaces and log.
    env : mapping, optional
        Extra environment variables for the server and so for its kernels (e.g. ``PYTHONPATH``).
    """

    def __init__(self, root: Path, work: Path, env: Mapping[str, str] | None = None):
        self.root, self.work = Path(root), Path(work)
        self.port, self.token = free_port(), secrets.token_hex(16)
        self.url = f"http://127.0.0.1:{self.port}"
        self.runtime = self.work / "runtime"
        self.log_path = self.work / "server.log"
        self.extra_env = dict(env or {})
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 60.0) -> LabServer:
        settings = self.work / "settings"
        for name, values in LAB_SETTINGS.items():
            path = settings / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(values))
        env = {k: v for k, v in os.environ.items() if not k.startswith(("JUPYTER", "MPLBACKEND"))}
        env |= {"JUPYTER_RUNTIME_DIR": str(self.runtime), "JUPYTERLAB_SETTINGS_DIR": str(settings),
                "JUPYTERLAB_WORKSPACES_DIR": str(self.work / "workspaces"),
                "JUPYTER_CONFIG_DIR": str(self.work / "config"), "PYTHONDONTWRITEBYTECODE": "1",
                **self.extra_env}
        cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1",
               f"--port={self.port}", "--port-retries=0", f"--IdentityProvider.token={self.token}",
               f"--ServerApp.root_dir={self.root}", "--LabApp.expose_app_in_browser=True",
               "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
        if os.geteuid() == 0:
            cmd.append("--allow-root")  # JupyterLab exits as root without it (containers, CI)
        self.work.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "w") as log:
            # its own process group, so stop() can end the server and whatever it started
            self.proc = subprocess.Popen(cmd, env=env, cwd=self.root, stdout=log,
                                         stderr=subprocess.STDOUT, start_new_session=True)
        end = time.monotonic() + timeout
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"jupyter lab exited with {self.proc.returncode}:\n{self.log()}")
            try:
                with urllib.request.urlopen(self.api("status"), timeout=2):
                    return self
            except OSError:
                if time.monotonic() > end:
                    raise RuntimeError(f"jupyter lab did not answer within {timeout:.0f} s:\n"
                                       f"{self.log()}") from None
                time.sleep(0.2)

    def api(self, path: str) -> str:
        return f"{self.url}/api/{path}?token={self.token}"

    def lab_url(self, path: str) -> str:
        return f"{self.url}/lab/tree/{path}?token={self.token}"

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")[-4000:] if self.log_path.exists() else ""

    def kernel_pids(self) -> list[int]:
        """Processes started with a connection file in this server's runtime folder (its kernels)."""
        pids = []
        for entry in Path("/proc").glob("[0-9]*"):
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if str(self.runtime) in cmdline and int(entry.name) != os.getpid():
                pids.append(int(entry.name))
        return pids

    def stop(self) -> None:
        """Stop the server (it shuts its kernels down), then kill whatever is left."""
        if self.proc is None:
            return
        kernels = self.kernel_pids()  # kernels run in process groups of their own
        if self.proc.poll() is None:
            _signal_group(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                _signal_group(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)
        _signal_group(self.proc.pid, signal.SIGKILL)  # anything else left in the server's group
        end = time.monotonic() + 10
        for pid in kernels:
            while _alive(pid) and time.monotonic() < end:
                time.sleep(0.1)
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        self.proc = None


def live_descendants(pid: int) -> dict[int, str]:
    """Processes (not zombies) descended from ``pid``, with their command lines."""
    parent, cmdline = {}, {}
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            if stat[0] == "Z":
                continue
            parent[int(entry.name)] = int(stat[1])
            cmdline[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(
                errors="replace")
        except (OSError, IndexError, ValueError):
            continue
    found, frontier = {}, {pid}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier and p not in found}
        found.update({p: cmdline[p] for p in frontier})
    return found


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        pass


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def launch_chromium(playwright, executable: str):
    """Headless Debian chromium with the network-quiet flags."""
    return playwright.chromium.launch(executable_path=executable, args=CHROMIUM_FLAGS, headless=True,
                                      timeout=60_000)


# ---------------------------------------------------------------------------------------------
# notebook actions (JavaScript run in the page; the app is exposed as window.jupyterapp)

_CURRENT = "window.jupyterapp && window.jupyterapp.shell.currentWidget"

JS_KERNEL_IDLE = f"""() => {{
    const w = {_CURRENT};
    const k = w && w.sessionContext && w.sessionContext.session && w.sessionContext.session.kernel;
    return !!(k && k.status === 'idle' && k.connectionStatus === 'connected');
}}"""

# done: kernel idle, the first code cell has run, and no cell is waiting or running ([*])
JS_RUN_DONE = f"""() => {{
    const w = {_CURRENT};
    const k = w.sessionContext.session && w.sessionContext.session.kernel;
    if (!k || k.status !== 'idle') return false;
    const code = w.content.widgets.filter(c => c.model.type === 'code');
    if (code.length && code[0].model.executionCount === null) return false;
    return ![...w.node.querySelectorAll('.jp-InputPrompt')].some(p => p.textContent.includes('*'));
}}"""

# The animation's frames (matplotlib's player keeps them as Image objects in anim<id>.frames):
# per frame, how many pixels have the car's and the trailer's fill colour (labkit's top view:
# tab:blue and tab:orange at alpha 0.75 over the road's 0.97 grey), so a test can see that both
# bodies are in every frame.  Frames not yet decoded are counted as null.
_CAR_FILL, _TRAILER_FILL = (85, 151, 197), (253, 157, 72)
JS_BODIES = f"""(img) => {{
    const a = img && window['anim' + img.id.replace('_anim_img', '')];
    if (!a || !a.frames) return null;
    const canvas = document.createElement('canvas');
    const g = canvas.getContext('2d', {{willReadFrequently: true}});
    const near = (d, i, c) => Math.abs(d[i] - c[0]) <= 6 && Math.abs(d[i + 1] - c[1]) <= 6
                              && Math.abs(d[i + 2] - c[2]) <= 6;
    return a.frames.map(f => {{
        if (!f.complete || !f.naturalWidth) return null;
        canvas.width = f.naturalWidth; canvas.height = f.naturalHeight;
        g.drawImage(f, 0, 0);
        const d = g.getImageData(0, 0, canvas.width, canvas.height).data;
        let car = 0, trailer = 0;
        for (let i = 0; i < d.length; i += 4) {{
            if (near(d, i, {list(_CAR_FILL)})) car++;
            else if (near(d, i, {list(_TRAILER_FILL)})) trailer++;
        }}
        return [car, trailer];
    }});
}}"""

# what each cell holds and shows after the run
JS_CELLS = f"""() => {{
    const w = {_CURRENT};
    return w.content.widgets.map((c, i) => {{
        if (c.model.type !== 'code') return {{index: i, type: c.model.type}};
        const node = c.node;
        const imgs = [...node.querySelectorAll('.jp-OutputArea-output img')];
        return {{
            index: i, type: 'code', count: c.model.executionCount,
            outputs: c.model.outputs.toJSON().map(o => ({{
                type: o.output_type, name: o.name || null, ename: o.ename || null,
                evalue: o.evalue || null, mimes: Object.keys(o.data || {{}}),
                text: o.output_type === 'stream' ? String(o.text).slice(0, 2000) : null}})),
            images: imgs.map(im => ({{ok: im.complete && im.naturalWidth > 0,
                                      width: im.naturalWidth, height: im.naturalHeight}})),
            player: node.querySelector('.animation') ? {{
                buttons: node.querySelectorAll('.animation button').length,
                slider: !!node.querySelector('.animation input[type=range]'),
                frame: [...node.querySelectorAll('.animation img')].some(
                    im => im.complete && im.naturalWidth > 0),
                bodies: ({JS_BODIES})(node.querySelector('.animation img'))}} : null,
            widgets: node.querySelectorAll('.jp-OutputArea-output .jupyter-widgets').length,
            widgetErrors: [...node.querySelectorAll('.jp-OutputArea-output')].filter(
                o => /Error displaying widget|Loading widget/.test(o.textContent)).length,
        }};
    }});
}}"""

JS_IMAGES_LOADED = f"""() => {{
    const w = {_CURRENT};
    return [...w.node.querySelectorAll('.jp-OutputArea-output img')].every(
        im => im.complete && im.naturalWidth > 0) &&
        ![...w.node.querySelectorAll('.jp-OutputArea-output')].some(
            o => o.textContent.includes('Loading widget'));
}}"""

JS_KERNEL_EXEC = f"""async (code) => {{
    const k = {_CURRENT}.sessionContext.session.kernel;
    const future = k.requestExecute({{code, silent: false, store_history: false}});
    let out = '';
    future.onIOPub = msg => {{
        if (msg.header.msg_type === 'stream') out += msg.content.text;
        if (msg.header.msg_type === 'error') out += msg.content.ename + ': ' + msg.content.evalue;
    }};
    await future.done;
    return out;
}}"""

JS_CLOSE = f"""async () => {{
    const w = {_CURRENT};
    await w.sessionContext.shutdown();
    w.dispose();
}}"""

JS_HEIGHT = f"""() => {{
    const w = {_CURRENT};
    const inner = w.node.querySelector('.jp-WindowedPanel-inner') || w.content.node;
    return inner.scrollHeight;
}}"""

JS_TO_TOP = f"""() => {{
    const w = {_CURRENT};
    window.jupyterapp.shell.collapseLeft();
    for (const el of w.node.querySelectorAll('.jp-WindowedPanel-outer')) el.scrollTop = 0;
    w.content.node.scrollTop = 0;
}}"""


def load_notebook(page, server: LabServer, path: str, deadline: Deadline, first: bool = True,
                  workspace: str = "test") -> None:
    """Start opening ``path`` (relative to the server's root); :func:`wait_ready` waits for it.

    ``first``: load JupyterLab in the page, in a workspace of its own (pages side by side must
    not restore each other's tabs); otherwise open the notebook in the page's JupyterLab.
    """
    if first:
        page.goto(f"{server.url}/lab/workspaces/{workspace}/tree/{path}?token={server.token}",
                  timeout=deadline.ms(60))
    else:
        page.evaluate("(path) => window.jupyterapp.commands.execute('docmanager:open', {path})", path)


def wait_ready(page, path: str, deadline: Deadline) -> None:
    """Wait until ``path`` is the current notebook and its kernel is idle (a cold start of the
    first kernel can take long: the generous timeout is for that)."""
    page.wait_for_function(f"() => {{ const w = {_CURRENT}; return w && w.context "
                           f"&& w.context.path === {json.dumps(path)}; }}", timeout=deadline.ms(60))
    page.wait_for_function(JS_KERNEL_IDLE, timeout=deadline.ms(90), polling=100)


def start_restart_and_run_all(page, deadline: Deadline) -> float:
    """Clear the outputs, then Run → Restart Kernel and Run All Cells (as a person would).

    Returns the time of the dialog's confirmation (``time.perf_counter``).
    """
    page.evaluate("() => window.jupyterapp.commands.execute('notebook:clear-all-cell-outputs')")
    page.locator(".lm-MenuBar-itemLabel", has_text="Run").click(timeout=deadline.ms(20))
    page.locator("li.lm-Menu-item[data-command='runmenu:restart-and-run-all']").click(
        timeout=deadline.ms(20))
    page.locator(".jp-Dialog button.jp-mod-accept").click(timeout=deadline.ms(20))
    return time.perf_counter()


def wait_run_done(page, deadline: Deadline, timeout_s: float = 150) -> None:
    """Wait until the kernel is idle with no cell left to run."""
    page.wait_for_function(JS_RUN_DONE, timeout=deadline.ms(timeout_s), polling=200)


def cells(page, deadline: Deadline) -> list[dict]:
    """What every cell holds and shows (after the images have loaded)."""
    try:
        page.wait_for_function(JS_IMAGES_LOADED, timeout=deadline.ms(15), polling=100)
    except Exception:
        pass  # reported per cell by the caller's assertions
    return page.evaluate(JS_CELLS)


def kernel_exec(page, code: str) -> str:
    """Run ``code`` in the open notebook's kernel (not in a cell) and return what it printed."""
    return page.evaluate(JS_KERNEL_EXEC, code)


def screenshot_notebook(page, path: Path, width: int = 1400, height: int = 1000) -> None:
    """A screenshot of the whole notebook: the window is made as tall as the notebook for it."""
    full = min(int(page.evaluate(JS_HEIGHT)) + 200, 16000)  # chromium's texture limit
    page.set_viewport_size({"width": width, "height": max(height, full)})
    page.wait_for_timeout(300)  # JupyterLab lays the taller window out
    page.evaluate(JS_TO_TOP)
    page.wait_for_timeout(200)
    # JPEG: encoding a 1400 × 10000 px page as PNG costs chromium seconds of CPU per notebook
    page.screenshot(path=str(path), type="jpeg", quality=80)
    page.set_viewport_size({"width": width, "height": height})
    page.wait_for_timeout(200)


def close_notebook(page) -> None:
    """Shut the open notebook's kernel down and close its tab (its copy is not saved)."""
    page.evaluate(JS_CLOSE)


# ---------------------------------------------------------------------------------------------
# labkit panels (root class labkit-panel; sliders labkit-slider-<key>; labkit-readout,
# labkit-figure, labkit-error)

_PANELS = f"[...{_CURRENT}.node.querySelectorAll('.labkit-panel')]"
_FIGURE = "(p) => p.querySelector('img.labkit-figure') || p.querySelector('.labkit-figure img')"

JS_PANEL_STATES = f"""() => {_PANELS}.map((p, index) => {{
    const figure = ({_FIGURE})(p);
    const sliders = {{}};
    for (const s of p.querySelectorAll('[class*="labkit-slider-"]')) {{
        const key = [...s.classList].find(c => c.startsWith('labkit-slider-')).slice(14);
        const handle = s.querySelector('.noUi-handle');
        sliders[key] = {{
            text: (s.querySelector('.widget-readout') || {{}}).textContent || '',
            now: handle ? Number(handle.getAttribute('aria-valuenow')) : null,
            max: handle ? Number(handle.getAttribute('aria-valuemax')) : null}};
    }}
    return {{
        index, classes: [...p.classList].filter(c => c.startsWith('labkit-')).sort(), sliders,
        readout: (p.querySelector('.labkit-readout') || {{}}).textContent || null,
        error: (p.querySelector('.labkit-error') || {{}}).textContent || '',
        status: (p.querySelector('.labkit-status') || {{}}).textContent || '',
        src: figure ? figure.src : null,
        figureOk: !!(figure && figure.complete && figure.naturalWidth > 0),
        // the picture's size on screen in device pixels, and its own size
        shownWidth: figure ? figure.getBoundingClientRect().width * window.devicePixelRatio : null,
        naturalWidth: figure ? figure.naturalWidth : null}};
}})"""

# Arm a measurement: keydown (capture, page-wide) → the panel's figure gets a new src, is decoded
# and the next frame is painted.  Both times are on the page's performance clock.
JS_ARM = f"""(index) => {{
    const p = {_PANELS}[index];
    const figureOf = {_FIGURE};
    const m = window.__labkitMove = {{start: null, end: null, src0: figureOf(p).src, updating: false}};
    document.addEventListener('keydown', e => {{ if (m.start === null) m.start = e.timeStamp; }},
                              {{capture: true, once: true}});
    const observer = new MutationObserver(() => {{
        if (p.classList.contains('labkit-updating')) m.updating = true;  // the "updating…" state
        const f = figureOf(p);
        if (!f || f.src === m.src0 || m.seen) return;
        m.seen = true;
        observer.disconnect();
        f.decode().catch(() => null).then(() => requestAnimationFrame(() => {{
            m.end = performance.now(); }}));
    }});
    observer.observe(p, {{subtree: true, childList: true, attributes: true,
                         attributeFilter: ['src', 'class']}});
}}"""

JS_MOVED = ("() => window.__labkitMove && window.__labkitMove.end !== null "
            "&& window.__labkitMove.start !== null")
JS_MOVE_MS = "() => window.__labkitMove.end - window.__labkitMove.start"
JS_MOVE_UPDATING = "() => window.__labkitMove.updating"

# Run in the kernel: every labkit panel's exact slider values and readout, as JSON.
PY_PANEL_STATES = r'''
def _labkit_panel_states():
    import hashlib
    import json
    from ipywidgets.widgets.widget import _instances
    def walk(w):
        yield w
        for child in getattr(w, "children", ()):
            yield from walk(child)
    out = []
    for w in list(_instances.values()):
        classes = list(getattr(w, "_dom_classes", ()))
        if "labkit-panel" not in classes:
            continue
        sliders, readout, figure = {}, None, None
        for d in walk(w):
            for c in getattr(d, "_dom_classes", ()):
                if c.startswith("labkit-slider-"):
                    sliders[c[len("labkit-slider-"):]] = float(d.value)
                if c == "labkit-readout":
                    readout = d.value
                if c == "labkit-figure":
                    figure = hashlib.sha256(bytes(d.value)).hexdigest()
        out.append({"classes": sorted(c for c in classes if c.startswith("labkit-")),
                    "sliders": sliders, "readout": readout, "figure_sha256": figure})
    print(json.dumps(out))
_labkit_panel_states()
del _labkit_panel_states
'''


JS_FIGURE_BYTES = f"""async (index) => {{
    const f = ({_FIGURE})({_PANELS}[index]);
    const bytes = new Uint8Array(await (await fetch(f.src)).arrayBuffer());
    let text = '';
    for (let i = 0; i < bytes.length; i += 0x8000)
        text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    return btoa(text);
}}"""


def figure_png(page, index: int) -> bytes:
    """The image file the page shows as panel ``index``'s figure."""
    return base64.b64decode(page.evaluate(JS_FIGURE_BYTES, index))


def panel_states(page) -> list[dict]:
    """What the page shows of every labkit panel in the open notebook."""
    return page.evaluate(JS_PANEL_STATES)


def kernel_panel_states(page) -> list[dict]:
    """Every labkit panel the kernel holds: exact slider values and readout."""
    return json.loads(kernel_exec(page, PY_PANEL_STATES))


def showed_updating(page) -> bool:
    """Did the panel of the last :func:`move_slider` show its "updating…" state before its new
    figure (the class ``labkit-updating`` on the panel while the update was pending)?"""
    return bool(page.evaluate(JS_MOVE_UPDATING))


def move_slider(page, index: int, key: str, deadline: Deadline, direction: str = "ArrowRight") -> float:
    """Press an arrow key on the noUiSlider handle of slider ``key`` of panel ``index``.

    Returns the milliseconds from the keydown event to the panel's new figure on screen (decoded
    and painted), then waits until the kernel is idle again.
    """
    page.evaluate(JS_ARM, index)
    handle = page.locator(".labkit-panel").nth(index).locator(f".labkit-slider-{key} .noUi-handle")
    handle.press(direction, timeout=deadline.ms(10))
    page.wait_for_function(JS_MOVED, timeout=deadline.ms(20), polling="raf")
    elapsed = page.evaluate(JS_MOVE_MS)
    page.wait_for_function(JS_KERNEL_IDLE, timeout=deadline.ms(20), polling=50)
    page.wait_for_timeout(100)  # the idle message is the last of the update: let it paint
    return elapsed
