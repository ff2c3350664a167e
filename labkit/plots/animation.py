"""An animated top view of a run: a camera that follows the car–trailer, frames drawn by blitting.

:func:`animate_top_view` returns a :class:`TopViewAnimation`; show it in a notebook with
``IPython.display.HTML(anim.to_jshtml())`` (or just by displaying it): matplotlib's JavaScript
player, with every frame stored in the notebook.

How it stays cheap: the view is drawn in coordinates relative to the camera, so the axes never
change and everything static (frame, labels, scale-bar label) is rendered once and cached; each
frame restores that picture, draws the few moving artists over it (bodies, drawbar, paths, lane
markings, scale bar) and encodes it as a PNG with Pillow, which also writes the clock text (glyph
rendering through matplotlib would cost as much as the rest of the frame).
"""

from __future__ import annotations

import base64
import hashlib
import io
import itertools

import numpy as np
import PIL.Image
import PIL.ImageDraw
import PIL.ImageFont
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from .. import _validate as V
from ..simulation import SimulationResult
from .simulation import CAR_COLOR, TRAILER_COLOR, outline_points

__all__ = ["animate_top_view", "TopViewAnimation", "MAX_FRAMES", "MAX_FRAME_PIXELS"]

#: most frames of one animation: each is rendered (about 10-20 ms) and kept as a PNG in the
#: notebook (some 20-50 kB), so 1000 frames are tens of seconds and tens of MB
MAX_FRAMES = 1000
#: most pixels of one frame (figsize × dpi squared): the default 900 × 320 is 0.3 million
MAX_FRAME_PIXELS = 4_000_000

LANE_HALF_WIDTH = 1.75  # [m], half of a 3.5 m lane
_DASH = 3.0  # [m], length of a lane-marking dash
_MIN_PERIOD = 9.0  # [m], dash + gap of a common road layout
#: the combination is kept this far inside the edges of the view [m at true scale]
_MARGIN = 1.0
#: the axes box in the figure [figure fraction]: left, right, bottom, top
_BOX = (0.01, 0.99, 0.11, 0.99)
_SCALE_BAR = 5.0  # [m]


def animate_top_view(
    result: SimulationResult,
    fps: float = 10.0,
    speedup: float = 2.0,
    window: float = 24.0,
    figsize: tuple[float, float] = (9.0, 3.2),
    dpi: float = 100.0,
) -> TopViewAnimation:
    """Animate the top view of a run at true scale, with a camera that follows the car–trailer.

    The camera follows the combination in X **and** Y: each frame is centred on the box around
    car and trailer.  The view shows ``window`` metres of road along X at true scale; when the
    combination no longer fits (a jackknife, a spin), the view zooms out just enough to keep
    both bodies inside and stays zoomed out from then on, and the corner text says so
    ("zoomed out ×1.6").  Dashed lane markings fixed to the road move past, so the forward
    motion and the sideways swing can both be seen; their spacing is at least 2.5 times the
    distance driven between two frames, so they never appear to creep backwards.  The car's and
    the trailer's paths trail behind them; a 5 m scale bar sits in the lower left corner.

    The defaults give frames 900 pixels wide (shown at that size by the player), 10 frames per
    second of animation at twice real time: 100 frames for a 20 s run.

    Parameters
    ----------
    result : SimulationResult
    fps : float
        Frames per second of the animation.
    speedup : float
        Simulated seconds per second of animation.
    window : float
        Width of the visible road section at true scale [m].
    figsize, dpi
        Figure size [inch] and resolution; frames cost roughly their pixel count.

    Returns
    -------
    TopViewAnimation
    """
    if not isinstance(result, SimulationResult):
        raise TypeError(f"animate_top_view: result must be a SimulationResult (from labkit.simulate), "
                        f"got {type(result).__name__} {V.describe(result, 40)}")
    # V.positive refuses True/False too (a bool is an int to isinstance)
    fps, speedup, window, dpi = (V.positive(value, f"animate_top_view: {name}") for name, value in
                                 (("fps", fps), ("speedup", speedup), ("window", window),
                                  ("dpi", dpi)))
    try:
        width, height = figsize
    except (TypeError, ValueError):
        raise ValueError(f"animate_top_view: figsize must be a pair (width, height) in inches, got "
                         f"{V.describe(figsize)}") from None
    width = V.positive(width, "animate_top_view: figsize[0]", unit="inch")
    height = V.positive(height, "animate_top_view: figsize[1]", unit="inch")
    # the costs rule (labkit._validate): frames and their size, counted before any is drawn
    frames = min(len(result.t), int(result.t_stop * fps / speedup) + 2)
    V.at_most(frames, MAX_FRAMES,
              f"animate_top_view: a {result.t_stop:g} s run at fps = {fps:g} and speedup = "
              f"{speedup:g} is {frames} frames (each rendered, about 10-20 ms, and kept as a PNG)",
              "lower fps or raise speedup (the defaults give 100 frames for a 20 s run)",
              limit_name="labkit.plots.animation.MAX_FRAMES")
    pixels = width * height * dpi**2
    V.at_most(pixels, MAX_FRAME_PIXELS,
              f"animate_top_view: figsize {width:g} × {height:g} inch at dpi = {dpi:g} is "
              f"{pixels:.3g} pixels a frame", "lower dpi or figsize (the default is 900 × 320 pixels)",
              limit_name="labkit.plots.animation.MAX_FRAME_PIXELS")
    return TopViewAnimation(result, fps, speedup, window, (width, height), dpi)


class TopViewAnimation:
    """The animation made by :func:`animate_top_view` (not a matplotlib ``FuncAnimation``).

    Attributes
    ----------
    result : SimulationResult
    figure : matplotlib.figure.Figure
        Drawn with Agg, never shown through pyplot (so a notebook shows no extra still picture).
    ax : Axes
        In camera coordinates [m at true scale]: its limits never change.
    frame_indices : ndarray of int
        The output indices of ``result`` shown as frames (the last one is the run's last point).
    zoom : ndarray, shape (len(result.t),)
        Zoom-out factor of the view at each output index (1: true scale).
    fps : float
    follow : str
        What the camera does, in words.
    """

    follow = ("the view follows the car–trailer in X and Y at true scale, and zooms out (and "
              "stays zoomed out) when the combination no longer fits")

    def __init__(self, result: SimulationResult, fps: float, speedup: float, window: float,
                 figsize: tuple[float, float], dpi: float) -> None:
        self.result, self.fps = result, fps
        n = len(result.t)
        frames = np.unique(np.searchsorted(result.t, np.arange(0.0, result.t_stop, speedup / fps)))
        self.frame_indices = np.append(frames[frames < n - 1], n - 1)
        self.figure = fig = Figure(figsize=figsize, dpi=dpi)
        self._canvas = FigureCanvasAgg(fig)
        ax = self.ax = fig.add_axes((_BOX[0], _BOX[2], _BOX[1] - _BOX[0], _BOX[3] - _BOX[2]))
        height = window * (_BOX[3] - _BOX[2]) * figsize[1] / ((_BOX[1] - _BOX[0]) * figsize[0])
        self._half = np.array([0.5 * window, 0.5 * height])  # true scale: equal metres per pixel
        ax.set_xlim(-self._half[0], self._half[0])
        ax.set_ylim(-self._half[1], self._half[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_facecolor("0.97")
        # every body's outline at every output index, in ground coordinates
        self._car, self._trailer, self._bar = _outlines(result)
        pts = np.concatenate([self._car, self._trailer], axis=1)
        lo, hi = pts.min(axis=1), pts.max(axis=1)
        self._centre = 0.5 * (lo + hi)
        need = (0.5 * (hi - lo) + _MARGIN) / self._half
        self.zoom = np.maximum.accumulate(np.maximum(need.max(axis=1), 1.0))
        step = float(np.max(result.vx, initial=0.0)) * speedup / fps  # road per frame [m]
        self._period = max(_MIN_PERIOD, 3.0 * np.ceil(2.5 * step / 3.0))
        moving = self._artists(ax)
        self._static = None
        self._moving = moving
        self._font = None

    # -- drawing -------------------------------------------------------------------------------
    def _artists(self, ax) -> tuple:
        nan2 = np.full((4, 2), np.nan)
        (self._lanes,) = ax.plot([], [], color="0.6", lw=2.0, solid_capstyle="butt")
        (self._car_path,) = ax.plot([], [], color=CAR_COLOR, lw=0.8)
        (self._trailer_path,) = ax.plot([], [], color=TRAILER_COLOR, lw=0.8)
        self._car_patch = ax.add_patch(Polygon(nan2, closed=True, fc=CAR_COLOR, alpha=0.75))
        self._trailer_patch = ax.add_patch(Polygon(nan2, closed=True, fc=TRAILER_COLOR, alpha=0.75))
        (self._drawbar,) = ax.plot([], [], color="0.2", lw=1.2)
        # below the axes, where they can hide nothing: the clock on the left, a scale bar (its
        # length drawn in view metres, so it shrinks when the view zooms out) on the right
        x0, y0 = 0.98 * self._half[0] - _SCALE_BAR, -1.09 * self._half[1]
        (self._scale,) = ax.plot([], [], color="k", lw=2.0, solid_capstyle="butt", clip_on=False)
        self._scale_at = np.array([x0, y0])
        ax.text(x0 - 0.01 * self._half[0], y0, f"{_SCALE_BAR:g} m", fontsize=9, ha="right",
                va="center")
        self._clock = self.figure.text(_BOX[0], 0.5 * _BOX[2], "", va="center", fontsize=10)
        moving = (self._lanes, self._car_path, self._trailer_path, self._car_patch,
                  self._trailer_patch, self._drawbar, self._scale, self._clock)
        for artist in moving:
            artist.set_animated(True)  # left out of the cached static picture
        return moving

    def _stamp_clock(self, image: PIL.Image.Image) -> None:
        """Write the clock's text into a frame with Pillow, where the Text artist would draw it.

        Rendering the text with matplotlib (layout and glyphs anew for every string) would cost
        as much as the rest of the frame; Pillow draws the same font through the same FreeType
        at a small fraction of that.
        """
        if self._font is None:
            from matplotlib import font_manager

            path = font_manager.findfont(self._clock.get_fontproperties())
            pixels = round(self._clock.get_fontsize() * self.figure.dpi / 72)  # points -> pixels
            self._font = PIL.ImageFont.truetype(path, pixels)
            width, height = self._canvas.get_width_height()
            x, y = self._clock.get_position()  # figure fraction, vertically centred
            self._clock_xy = (x * width, (1.0 - y) * height)
        PIL.ImageDraw.Draw(image).text(self._clock_xy, self._clock.get_text(), fill=(0, 0, 0),
                                       font=self._font, anchor="lm")

    def draw_frame(self, k: int) -> tuple:
        """Move the artists to output index ``k``; return them (the last one is the clock text)."""
        r, c, z = self.result, self._centre[k], self.zoom[k]

        def view(xy):
            return (np.asarray(xy) - c) / z

        self._car_patch.set_xy(view(self._car[k]))
        self._trailer_patch.set_xy(view(self._trailer[k]))
        self._drawbar.set_data(*view(self._bar[k]).T)
        self._car_path.set_data((r.X[: k + 1] - c[0]) / z, (r.Y[: k + 1] - c[1]) / z)
        self._trailer_path.set_data((r.X_t[: k + 1] - c[0]) / z, (r.Y_t[: k + 1] - c[1]) / z)
        self._lanes.set_data(*self._lane_points(c, z))
        x0, y0 = self._scale_at
        self._scale.set_data([x0, x0 + _SCALE_BAR / z], [y0, y0])
        text = (f"t = {r.t[k]:5.2f} s   Γ = {np.degrees(r.Gamma[k]):+.1f}°   v = {r.vx[k]:.1f} m/s   "
                f"Y = {r.Y[k]:+.1f} m   heading {np.degrees(r.psi_c[k]):+.1f}°")
        if z > 1.0 + 1e-9:
            text += f"   (zoomed out ×{z:.1f})"
        self._clock.set_text(text)
        return self._moving

    def _lane_points(self, c: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
        """Dashes of both lane edges inside the view, fixed to the road, in view coordinates."""
        half_x = self._half[0] * z
        p = self._period
        starts = np.arange(np.floor((c[0] - half_x) / p) * p, c[0] + half_x + p, p)
        xs = np.column_stack([starts, starts + _DASH, np.full_like(starts, np.nan)]).ravel()
        x = (np.concatenate([xs, xs]) - c[0]) / z
        y = np.repeat([-LANE_HALF_WIDTH, LANE_HALF_WIDTH], xs.size)
        y = np.where(np.isnan(x), np.nan, (y - c[1]) / z)
        return x, y

    def _render(self, k: int) -> bytes:
        """Frame ``k`` as RGBA bytes, drawn over the cached static picture."""
        canvas = self._canvas
        if self._static is None:
            canvas.draw()
            self._static = canvas.copy_from_bbox(self.figure.bbox)
        canvas.restore_region(self._static)
        for artist in self.draw_frame(k)[:-1]:  # the clock is stamped on by Pillow
            self.figure.draw_artist(artist)
        return bytes(canvas.buffer_rgba())

    # -- output --------------------------------------------------------------------------------
    def frames_png(self) -> list[bytes]:
        """Every frame as PNG bytes, in order."""
        width, height = self._canvas.get_width_height()
        out = []
        for k in self.frame_indices:
            pixels = self._render(int(k))
            image = PIL.Image.frombuffer("RGBA", (width, height), pixels, "raw", "RGBA", 0, 1)
            image = image.convert("RGB")
            self._stamp_clock(image)
            buf = io.BytesIO()
            image.save(buf, format="png", compress_level=6)  # matplotlib's own PNG level
            out.append(buf.getvalue())
        return out

    def to_jshtml(self, default_mode: str = "loop") -> str:
        """The animation as HTML: matplotlib's JavaScript player with the frames embedded."""
        from matplotlib import _animation_data as player  # the player of Animation.to_jshtml

        if default_mode not in ("loop", "once", "reflect"):
            raise ValueError(f"default_mode must be 'loop', 'once' or 'reflect', got {default_mode!r}")
        lines = [f'  frames[{n}] = "data:image/png;base64,{base64.b64encode(frame).decode("ascii")}";\n'
                 for n, frame in enumerate(self.frames_png())]
        modes = {f"{m}_checked": "checked" if m == default_mode else ""
                 for m in ("once", "loop", "reflect")}
        anim_id = _player_id(lines)
        return player.JS_INCLUDE + player.STYLE_INCLUDE + player.DISPLAY_TEMPLATE.format(
            id=anim_id, Nframes=len(lines), fill_frames="\n" + "".join(lines),
            interval=int(round(1000.0 / self.fps)), **modes) + _KEEP_CLICKS.replace("{id}", anim_id)

    def _repr_html_(self) -> str:
        return self.to_jshtml()

    def __repr__(self) -> str:
        return (f"TopViewAnimation({len(self.frame_indices)} frames of a run to "
                f"{self.result.t_stop:g} s, {self.fps:g} frames/s)")


#: JupyterLab acts on a mouse press in a cell's output (it selects the cell, takes the focus and
#: may scroll the notebook to it), so the button under the pointer can move away before the
#: mouse is released, and the press and the release then land on different elements: no click,
#: the ▶ does nothing (measured in notebook 04 in JupyterLab 4.6; calling play_animation()
#: worked).  Presses on the player stay with the player: the buttons get their clicks.
_SHOWN = itertools.count()  # players made in this process: two showings of one run differ


def _player_id(frames: list[str]) -> str:
    """The HTML id of a player of ``frames``: from its frames and how many players this process
    made before it, so that a notebook run again gives the same page (the graded copies of two
    runs compare equal) while the players on one JupyterLab page (every open notebook shares
    it) stay apart: two players of different runs differ in their frames, two of one run here in
    their count."""
    digest = hashlib.sha256("".join(frames).encode("ascii")).hexdigest()[:20]
    return f"{digest}{next(_SHOWN)}"


_KEEP_CLICKS = """
<script language="javascript">
  (function() {
    var img = document.getElementById("_anim_img{id}");
    var box = img && img.closest(".animation");
    if (!box) return;
    ["mousedown", "pointerdown"].forEach(function(type) {
      box.addEventListener(type, function(event) { event.stopPropagation(); });
    });
  })()
</script>
"""


def _outlines(result: SimulationResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Car and trailer corners (n, 4, 2) and drawbar ends (n, 2, 2) at every output index."""
    shapes = outline_points(result, np.arange(len(result.t)))
    return shapes["car"], shapes["trailer"], shapes["drawbar"]
