"""The figures of the thesis (chapters 2–3) and a few more, with matplotlib (PNG).

:func:`make_figures` returns matplotlib Figure objects by file name, so that what was drawn can be
inspected; :func:`save_figures` writes them.  Kinematic figures draw every leg on one axes, the
legs of module 1 (1–4) solid and the others (5–8) dashed, as the thesis does; the legs and their
modules are those of the results columns (:func:`octopod.columns.layout_of`).
"""

from __future__ import annotations

from pathlib import Path

import contextlib
import copy
import functools
import gc
import math
import multiprocessing as mp
import os
import struct
import sys
import time
import zlib
from concurrent.futures import ProcessPoolExecutor

import matplotlib
import numpy as np
from matplotlib.backend_bases import GraphicsContextBase
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg, get_hinting_flag
from matplotlib.figure import Figure
from matplotlib.font_manager import fontManager, get_font
from matplotlib.lines import Line2D
from matplotlib.path import Path as MplPath
from matplotlib.transforms import TransformedPath
try:                        # matplotlib 3.11's FreeType wrapper (the glyph renderer's)
    from matplotlib.ft2font import FT2Font, RenderMode
except ImportError:         # older: the figures are drawn the plain way (FAST_FIGURES)
    FT2Font = RenderMode = None

from .columns import layout_of
from .errors import SIGNALS, raise_lost_interrupt
from .kinematics import ANGLES
from .results import cycle_window  # noqa: F401  (the zoomed figures' window; no matplotlib)

__all__ = ["make_figures", "save_figures", "write_figures", "paint_figures", "start_figures",
           "paint_painters", "FigureJob", "figure_names", "KINEMATIC_UNITS",
           "cycle_window", "CYCLE_SUFFIX"]

#: file-name ending of the zoomed version of a time-series figure (one gait cycle, full rate)
CYCLE_SUFFIX = "_cycle.png"


def _fast_figures_available() -> bool:
    """Whether :func:`paint_figures` may draw the fast way (:class:`_TextRenderer`,
    :class:`_FigurePool`): they use matplotlib internals (FT2Font's glyph layout and rendering,
    the Agg renderer's font preparation, the axis' tick updates), which matplotlib may change in
    any release, so only on the minor release they were written and tested for (3.11) and only
    if every one of them is there.  Elsewhere the figures are drawn by :func:`make_figures` and
    ``savefig``: the same pictures (the tests compare the pixels), about twice the time."""
    from matplotlib.axis import Axis
    version = tuple(int(v) for v in matplotlib.__version__.split(".")[:2] if v.isdigit())
    return (version == (3, 11) and RenderMode is not None
            and all(hasattr(FT2Font, a) for a in ("_layout", "_set_transform", "_render_glyph"))
            and all(hasattr(RendererAgg, a) for a in ("_prepare_font", "_update_methods"))
            and all(hasattr(Axis, a) for a in ("_update_ticks", "_get_ticklabel_bboxes"))
            and hasattr(fontManager, "_find_fonts_by_props"))


#: :func:`paint_figures` draws the fast way (:func:`_fast_figures_available`)
FAST_FIGURES = _fast_figures_available()

KINEMATIC_UNITS = {"": ("angle", "θ{k}", "rad"), "_d": ("rate", "dθ{k}/dt", "rad/s"),
                   "_dd": ("acceleration", "d²θ{k}/dt²", "rad/s²")}


#: number words of the gait figure's title ("six of eight feet"); digits above twelve
_WORDS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
          "eleven", "twelve")


def _word(k: int) -> str:
    return _WORDS[k] if 0 <= k < len(_WORDS) else str(k)


def _legs(data):
    """The leg numbers 1..n_legs of the results columns."""
    return range(1, _layout(data)[0] + 1)


def _layout(data):
    """:func:`octopod.columns.layout_of` of the columns ``data``, kept by their names (the
    figures of a run ask it of the same columns some 160 times, 0.3 ms each)."""
    return _layout_of_names(tuple(data))


@functools.lru_cache(maxsize=8)
def _layout_of_names(names):
    return layout_of(names)


def _legs_axes(ax, t, series, ylabel, title, module_of_leg):
    n = range(len(series))
    _plot_lines(ax, t, series, ["-" if module_of_leg[i] == 0 else "--" for i in n],
                [f"leg {i + 1}" for i in n], 1.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    _grid(ax)
    _legend(ax, fontsize="small", loc="center left", bbox_to_anchor=(1.01, 0.5))


def _plot_lines(ax, x, ys, styles, labels, linewidth):
    """``ax.plot(x, y, linestyle=style, linewidth=linewidth, label=label)`` for each ``y`` of
    ``ys`` and its style and label; while :func:`paint_figures` draws into a kept figure, with
    the lines of the previous figure drawn into these axes where they are the same
    (:meth:`_FigurePool.plot_lines`)."""
    lines = _POOL.plot_lines(ax, x, ys, styles, labels, linewidth) if _POOL is not None else None
    if lines is None:
        lines = [ax.plot(x, y, linestyle=style, linewidth=linewidth, label=label)[0]
                 for y, style, label in zip(ys, styles, labels)]
    return lines


#: the grid of the time-series figures: ``ax.grid(True, **_GRID)``
_GRID = {"alpha": 0.3}


def _grid(ax):
    """``ax.grid(True, alpha=0.3)``, unless both axes' major ticks have that grid already (a
    kept figure's, :class:`_FigurePool`): matplotlib applies it to every tick of both axes
    again, the same values (issue 12: ≈ 3 ms per figure)."""
    want = {"gridOn": True, **{f"grid_{k}": v for k, v in _GRID.items()}}
    if _POOL is None or any(axis._major_tick_kw.get(k, not v) != v
                            for axis in (ax.xaxis, ax.yaxis) for k, v in want.items()):
        ax.grid(True, **_GRID)


def _legend(ax, **kw):
    """``ax.legend(**kw)``; while :func:`paint_figures` draws into a kept figure, the legend
    of the lines there now is made when the figure is drawn, or pasted
    (:meth:`_FigurePool.draw`)."""
    if _POOL is None or not _POOL.defer_legend(ax, kw):
        ax.legend(**kw)


def _fig(size=(10, 4.8), reuse=True):
    fig, (ax,) = _new_figure(size, dict(left=0.08, right=0.86, bottom=0.11, top=0.92),
                             reuse=reuse)
    return fig, ax


#: the figures kept for reuse while :func:`paint_figures` draws (None: every figure is new)
_POOL = None


def _new_figure(size, adjust, nrows=1, sharex=False, reuse=True):
    """A Figure of ``nrows`` axes laid out by ``adjust`` (``subplots_adjust``) and its axes:
    a new one, or, while :func:`paint_figures` draws, the one of the same layout kept from the
    previous figure, emptied (:meth:`_FigurePool.get`)."""
    if _POOL is not None and reuse:
        return _POOL.get(size, adjust, nrows, sharex)
    fig = Figure(figsize=size)
    fig.subplots_adjust(**adjust)
    axes = fig.subplots(nrows, 1, sharex=sharex, squeeze=False)[:, 0]
    return fig, list(axes)


def _legs_figure(t, data, column, ylabel, title):
    """One axes with column ``leg{i}_<column>`` of every leg."""
    fig, ax = _fig()
    _legs_axes(ax, t, [data[f"leg{i}_{column}"] for i in _legs(data)], ylabel, title,
               _layout(data)[1])
    return fig


def figure_names(data: dict, modes=("", "_static"), cycle=False):
    """The file names of the figures a run draws; with ``cycle`` also the zoomed version
    ``<name>_cycle.png`` of every time-series figure."""
    names = [f"{k}{s}.png" for k in ANGLES for s in KINEMATIC_UNITS]
    for suffix in modes:
        if f"leg1_tau2{suffix}" in data:
            name = "dynamic" if suffix == "" else "static"
            names += [f"tau{k}_{name}.png" for k in (2, 6, 19)] + [f"grf_{name}.png"]
    names += ["gait.png"]
    if cycle:
        names += [n[:-4] + CYCLE_SUFFIX for n in names]
    return names + ["path.png"] + feasibility_figure_names(data, modes)


def _zoom(figs, window, title):
    """The figures of one window's data, renamed ``*_cycle.png``, x-range the window."""
    out = {}
    for name, fig in figs.items():
        for ax in fig.axes:
            ax.set_xlim(*window)
        top = fig.axes[0]
        _fit_title(top, f"{top.get_title()}\none gait cycle, t = {window[0]:.3f}–"
                   f"{window[1]:.3f} s (full rate)", matplotlib.rcParams["font.size"])
        # room for the two-line title (≈ 0.55 in)
        fig.subplots_adjust(top=min(fig.subplotpars.top, 1 - 0.55 / fig.get_figheight()))
        out[name[:-4] + CYCLE_SUFFIX] = fig
    return out


def make_figures(data: dict, gait=None, modes=("", "_static"), only=None, title=None,
                 cycle=None, window=None) -> dict:
    """Figures (matplotlib Figure objects) by file name from the (decimated) results columns;
    ``only``: a subset of :func:`figure_names`.  ``title`` (e.g. "scenario, solver min-norm") is
    appended to every title.  ``cycle``: the full-rate columns of a time ``window`` (t0, t1)
    (default: the span of ``cycle["t"]``), from which the zoomed ``*_cycle.png`` versions of
    the time-series figures are drawn."""
    t = data["t"]
    want = set(figure_names(data, modes, cycle=cycle is not None) if only is None else only)
    figs = {}
    zoomed = [n for n in want if n.endswith(CYCLE_SUFFIX)]
    if zoomed and cycle is not None:
        window = window or (float(cycle["t"][0]), float(cycle["t"][-1]))
        base = [n[:-len(CYCLE_SUFFIX)] + ".png" for n in zoomed]
        figs.update(_zoom(make_figures(cycle, None, modes, only=base, title=title), window,
                          title))
    want -= set(zoomed)
    figs.update(_plain(t, data, gait, modes, want))
    if title:
        for fig in figs.values():
            for ax in fig.axes[:1]:
                head, *rest = ax.get_title().split("\n", 1)
                if title not in head:
                    _fit_title(ax, "\n".join([f"{head} — {title}", *rest]),
                               ax.title.get_fontsize())
    return figs


#: characters of a 12-point title that fit across a 10-inch figure (measured: the 95 of the
#: stability margins' title with the default scenario's name span 680 of 800 pixels)
TITLE_CHARS = 100


def title_size(text, fig, fontsize):
    """The size (points) for a title ``text`` of ``fig``: ``fontsize`` (points or a name such as
    "large"), smaller where its longest line would not fit across the figure (a long scenario
    name: a smaller title rather than one cut at the edges)."""
    from matplotlib.font_manager import FontProperties
    points = FontProperties(size=fontsize).get_size_in_points()
    fit = TITLE_CHARS * fig.get_figwidth() / 10.0 * 12.0 / points
    longest = max(len(line) for line in text.split("\n"))
    return points * min(1.0, fit / longest)


def _fit_title(ax, text, fontsize):
    """``ax``'s title ``text`` at :func:`title_size`."""
    ax.set_title(text, fontsize=title_size(text, ax.figure, fontsize))


def _plain(t, data, gait, modes, want):
    figs = {}
    for k in ANGLES:
        num = k[1:]
        for suffix, (what, sym, unit) in KINEMATIC_UNITS.items():
            if f"{k}{suffix}.png" not in want:
                continue
            figs[f"{k}{suffix}.png"] = _legs_figure(
                t, data, f"{k}{suffix}", f"{sym.format(k=num)} [{unit}]",
                f"θ{num}: joint {what} of the eight legs")
    for suffix in modes:
        if f"leg1_tau2{suffix}" not in data:
            continue
        name = "dynamic" if suffix == "" else "static"
        for k in (2, 6, 19):
            if f"tau{k}_{name}.png" not in want:
                continue
            figs[f"tau{k}_{name}.png"] = _legs_figure(
                t, data, f"tau{k}{suffix}", f"τ{k} [N·m]",
                f"τ{k}: actuator torque, {name} analysis")
        if f"grf_{name}.png" not in want:
            continue
        fig, axes = _new_figure((10, 8), dict(left=0.08, right=0.86, bottom=0.07, top=0.95,
                                              hspace=0.35), nrows=3, sharex=True)
        for ax, c in zip(axes, "xyz"):
            _legs_axes(ax, t, [data[f"leg{i}_grf_{c}{suffix}"] for i in _legs(data)],
                       f"F{c} [N]", f"ground force on the feet, {c}, {name} analysis",
                       _layout(data)[1])
            ax.axhline(0.0, color="k", linewidth=0.8, zorder=0)      # the zero line
        figs[f"grf_{name}.png"] = fig
    if "gait.png" in want:
        figs["gait.png"] = _gait_figure(t, data)
    if "path.png" in want:
        figs["path.png"] = _path_figure(t, data, gait)
    figs.update(feasibility_figures(data, modes, want))
    return figs


def _gait_figure(t, data):
    fig, ax = _fig((10, 4), reuse=False)        # its y-axis is inverted: always a new one
    n_legs, module = _layout(data)
    for i in range(n_legs):
        c = data[f"leg{i + 1}_contact"].astype(bool)
        edges = np.flatnonzero(np.diff(np.r_[0, c.astype(int), 0]))
        bars = [(t[a], t[min(b, len(t) - 1)] - t[a]) for a, b in zip(edges[::2], edges[1::2])]
        ax.broken_barh(bars, (i + 0.6, 0.8), color=f"C{module[i]}")
    ax.set_yticks(range(1, n_legs + 1), [f"leg {i}" for i in range(1, n_legs + 1)])
    ax.invert_yaxis()
    ax.set_xlabel("t [s]")
    ax.set_ylabel("leg (bar: foot on the ground)")
    # feet down per sample: six of eight with the default gait
    down = sum(data[f"leg{i + 1}_contact"].astype(int) for i in range(n_legs))
    feet = f"{down.min()}" if down.min() == down.max() else f"{down.min()}-{down.max()}"
    ax.set_title(f"gait diagram: {feet} of {_word(n_legs)} feet on the ground")
    return fig


def _path_figure(t, data, gait):
    fig = Figure(figsize=(10, 7))
    fig.subplots_adjust(left=0.08, right=0.97, bottom=0.07, top=0.95, hspace=0.3)
    top, side = fig.subplots(2, 1)
    for j, style in ((1, "-"), (2, "--")):
        top.plot(data[f"m{j}_x"], data[f"m{j}_y"], style, label=f"module {j} centre of mass")
        side.plot(data[f"m{j}_x"], data[f"m{j}_z"], style, label=f"module {j} centre of mass")
    if gait is not None:
        F = np.concatenate(gait.footholds)
        top.plot(F[:, 0], F[:, 1], ".", color="k", markersize=3, label="footholds")
        side.plot(F[:, 0], F[:, 2], ".", color="k", markersize=3, label="footholds")
    for k in np.linspace(0, len(t) - 1, 6).round().astype(int):
        top.plot([data["m1_x"][k], data["m2_x"][k]], [data["m1_y"][k], data["m2_y"][k]], "-",
                 color="0.5", linewidth=4, alpha=0.5)
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("path seen from above (grey: the two modules at six instants)")
    top.axis("equal")
    top.legend(fontsize="small")
    side.set_xlabel("x [m]")
    side.set_ylabel("z [m]")
    side.set_title("path seen from the side")
    side.legend(fontsize="small")
    return fig


def feasibility_figure_names(data: dict, modes=("", "_static")):
    """The feasibility figures (issue 15) of the columns present."""
    names = []
    for suffix in modes:
        if f"leg1_friction_use{suffix}" in data:
            names.append(f"friction_use_{'dynamic' if suffix == '' else 'static'}.png")
    if any(f"mu_required{s}" in data for s in modes):
        names.append("mu_required.png")
    if "stability_margin" in data:
        names.append("stability_margins.png")
    return names


def feasibility_figures(data: dict, modes, want) -> dict:
    """Friction use per stance foot with the slip line 1, the needed μ with the scenario's μ,
    and the stability margins with the zero line (``octopod.feasibility``)."""
    t = data["t"]
    figs = {}
    for suffix in modes:
        name = f"friction_use_{'dynamic' if suffix == '' else 'static'}.png"
        if name not in want or f"leg1_friction_use{suffix}" not in data:
            continue
        fig, ax = _fig()
        _legs_axes(ax, t, [data[f"leg{i}_friction_use{suffix}"] for i in _legs(data)],
                   "|f_t| / (μ f_n)", f"friction use of the stance feet "
                   f"({'dynamic' if suffix == '' else 'static'}; > 1 slips, < 0 pulls)",
                   _layout(data)[1])
        ax.axhline(1.0, color="r", linewidth=1.2, label="slip (1)")
        figs[name] = fig
    if "mu_required.png" in want:
        fig, ax = _fig()
        for suffix, style in (("", "-"), ("_static", "--")):
            if f"mu_required{suffix}" in data and suffix in modes:
                ax.plot(t, data[f"mu_required{suffix}"], style, linewidth=1.0,
                        label="dynamic" if suffix == "" else "static")
        if "mu" in data:
            ax.axhline(float(np.asarray(data["mu"]).ravel()[0]), color="r", linewidth=1.2,
                       label="scenario's μ")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("μ needed")
        ax.set_title("smallest friction coefficient that allows the motion")
        _grid(ax)
        _legend(ax, fontsize="small", loc="center left", bbox_to_anchor=(1.01, 0.5))
        figs["mu_required.png"] = fig
    if "stability_margins.png" in want and "stability_margin" in data:
        fig, ax = _fig()
        for key, label in (("stability_margin", "robot"),
                           ("m1_stability_margin", "module 1"),
                           ("m2_stability_margin", "module 2"),
                           ("zmp_margin", "ZMP")):
            if key in data:
                ax.plot(t, data[key], linewidth=1.0, label=label)
        ax.axhline(0.0, color="k", linewidth=1.0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("margin [m]")
        ax.set_title("stability margins (static; ZMP: dynamic), > 0 inside the support polygon")
        _grid(ax)
        _legend(ax, fontsize="small", loc="center left", bbox_to_anchor=(1.01, 0.5))
        figs["stability_margins.png"] = fig
    return figs


def save_figures(figs: dict, folder: Path, dpi=80):
    folder = Path(folder)
    folder.mkdir(exist_ok=True)             # created when figures are written (issue 11)
    # Agg draws long, dense paths faster in pieces (measured: -17 % per figure); zlib level 1
    # takes a third of the default's time for 7 % larger files
    with matplotlib.rc_context({"agg.path.chunksize": 1000}):
        for name, fig in figs.items():
            fig.savefig(folder / name, dpi=dpi, pil_kwargs={"compress_level": 1})
    return sorted(figs)


class _FigurePool:
    """One matplotlib Figure (with its Agg canvas) per layout, emptied and drawn again for the
    next figure of that layout: the axes, their ticks and tick labels are made once instead of
    once per figure (issue 12).  The content is drawn anew by the same code as for a new Figure
    (:func:`make_figures`), the legs' lines into the Line2D objects of the previous figure of
    the layout (:meth:`plot_lines`); a test compares the pixels."""

    def __init__(self):
        self.figures = {}
        self.legends = {}               # (figure, axes, legend's look) -> its pixels
        self.pending = {}               # axes -> (handles, labels, legend() keywords)
        self.axes_drawn = {}            # id(axis) -> {its state: the renderer's calls}
        self.played = 0                 # axes drawn by playing their calls back
        self.made = {}                  # axes -> (its lines of plot_lines, their rc values)
        self.spare = {}                 # axes -> the same, taken out for the figure being made
        self.lines_reused = 0           # lines drawn again (plot_lines) instead of made

    def get(self, size, adjust, nrows, sharex):
        key = (tuple(size), tuple(sorted(adjust.items())), nrows, sharex)
        if key not in self.figures:
            fig = Figure(figsize=size)
            _Canvas(fig)
            fig.subplots_adjust(**adjust)
            self.figures[key] = fig, list(fig.subplots(nrows, 1, sharex=sharex,
                                                       squeeze=False)[:, 0])
            for ax in self.figures[key][1]:
                for axis in (ax.xaxis, ax.yaxis):
                    axis.draw = functools.partial(self.draw_axis, axis)
                self.spare[ax] = ((), None)     # no lines to draw again yet
            return self.figures[key]
        fig, axes = self.figures[key]
        fig.subplots_adjust(**adjust)
        for ax in axes:
            # the previous figure's lines of plot_lines out of the axes (not Artist.remove: each
            # keeps its axes, figure, transform and clip path), to be drawn again by plot_lines
            made = self.spare[ax] = self.made.pop(ax, ((), None))
            ids = {id(line) for line in made[0]}
            ax._children[:] = [a for a in ax._children if id(a) not in ids]
            for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images]:
                artist.remove()
            if ax.get_legend() is not None:
                ax.get_legend().remove()
            self.pending.pop(ax, None)
            ax.set_title("")
            ax.set_xlabel("")
            ax.set_ylabel("")
            ax.relim()                  # no data: the limits follow the next figure's lines
            ax.set_autoscale_on(True)   # after a zoomed figure's set_xlim
            ax.set_prop_cycle(None)     # the lines' colours from C0 again
        return fig, axes

    def plot_lines(self, ax, x, ys, styles, labels, linewidth):
        """:func:`_plot_lines` in the axes ``ax`` of a kept figure (None elsewhere): the lines
        the previous figure drew there by it, given the data, style, width, label and colour
        ``ax.plot`` would give new ones (the next of the property cycle, advanced as it does),
        the data limits updated as ``ax.add_line`` does (:func:`_update_data_limits`) — the
        Line2D made, its clip path and transform set once instead of once per figure (issue 12:
        ``ax.plot`` was 0.35 of the 77 figures' 1.86 s, profiled).  Where a reused line might
        look other than a new one, new lines: data not plain float64 arrays, axes with units, a
        property cycle of more than colours, other rc parameters than when the lines were made;
        more lines than the previous figure's: the others new, by ``ax.plot``.  Every line then
        drawn is kept for the next figure (:meth:`get`)."""
        if ax not in self.spare:
            return None
        spare, rc = self.spare.pop(ax)
        now = _line_rc()
        cycle = ax._get_lines._prop_cycle
        plain = [x, *ys]
        if rc != now or not all(type(v) is np.ndarray and v.ndim == 1 and v.dtype == np.float64
                                and len(v) == len(x) > 0 for v in plain) \
                or ax.name != "rectilinear" or ax.xaxis.get_converter() is not None \
                or ax.yaxis.get_converter() is not None \
                or any(set(item) != {"color"} for item in cycle._cycler_items) \
                or any(line.axes is not ax for line in spare):
            spare = ()
        lines = list(spare[:len(ys)])
        for line, y, style, label in zip(lines, ys, styles, labels):
            # as Line2D.__init__ (the width, then the style), then add_line
            line.set_data(x, y)
            line.set_linewidth(linewidth)
            line.set_linestyle(style)
            line.set_color(cycle.getdefaults({"linestyle": style, "linewidth": linewidth,
                                              "label": label})["color"])
            line.set_label(label)
            ax._children.append(line)
            line._remove_method = ax._children.remove
            line._set_in_autoscale(True)
        if lines:
            _update_data_limits(ax, x, ys[:len(lines)], lines)
            ax.stale = True
            ax._request_autoscale_view("x")
            ax._request_autoscale_view("y")
            self.lines_reused += len(lines)
        lines += [ax.plot(x, y, linestyle=style, linewidth=linewidth, label=label)[0]
                  for y, style, label in zip(ys[len(lines):], styles[len(lines):],
                                             labels[len(lines):])]
        self.made[ax] = (lines, now)
        return lines

    def draw_axis(self, axis, renderer):
        """Draw ``axis`` (its ticks, tick labels, grid lines, label): as matplotlib does the
        first time the axis is in a state (its limits, its axes' place, its label, its ticks'
        settings), the renderer's calls recorded; played back when it is in that state again —
        the time axis is the same in most figures.  An axis whose drawing called anything but
        lines, markers and plain text is not kept."""
        key = (axis.axis_name, tuple(axis.get_view_interval()), tuple(axis.axes.bbox.bounds),
               renderer.dpi, axis.get_visible(), axis.label.get_text(), axis.label.get_visible(),
               hash(axis.label.get_fontproperties()), axis.get_label_position(),
               repr(sorted(axis._major_tick_kw.items())),
               repr(sorted(axis._minor_tick_kw.items())))
        kept = self.axes_drawn.setdefault(id(axis), {})
        calls = kept.get(key)
        if calls is not None:
            for method, args in calls:
                getattr(renderer, method)(*args)
            axis.stale = False
            self.played += 1
            kept["played"] = True
            return
        # an axis whose states do not come back (the value axes): no longer recorded once it has
        # RECORDED states none of which was played back (a time axis has two: the run's span
        # and the zoomed cycle's)
        recorder = _Recorder(renderer) if kept.get("played") or len(kept) < RECORDED else None
        # matplotlib updates the ticks and measures their labels twice per draw (again to place
        # the axis label): the second time is the first's result, nothing moved in between
        try:
            with _ticks_once([axis]):
                type(axis).draw(axis, renderer)
        finally:
            calls, complete = recorder.stop() if recorder else (None, False)
        if complete:
            kept[key] = calls

    def defer_legend(self, ax, kw):
        """Note the legend ``ax.legend(**kw)`` would make now (its handles and labels), to be
        made or pasted when the figure is drawn; False if ``ax`` is not in a kept figure or a
        handle is not a line."""
        if not any(ax in axes for _, axes in self.figures.values()):
            return False
        handles, labels = ax.get_legend_handles_labels()
        if not all(isinstance(h, Line2D) for h in handles):
            return False
        self.pending[ax] = (handles, labels, dict(kw))
        return True

    @staticmethod
    def _legend_key(fig, ax, handles, labels, kw):
        # everything a legend's pixels follow from: its lines' look, labels, keywords (the
        # rc parameters are paint_figures' own, the same in every call), the figure, the
        # axes' place
        look = tuple((type(h).__name__, str(h.get_alpha()),
                      *(str(getattr(h, f"get_{p}")())
                        for p in ("color", "linestyle", "linewidth", "marker", "markersize",
                                  "drawstyle", "markerfacecolor", "markeredgecolor")))
                     for h in handles)
        return (id(fig), id(ax), fig.dpi, tuple(fig.bbox.size), look, tuple(labels),
                repr(sorted(kw.items())), tuple(ax.get_position().bounds))

    def draw(self, fig):
        """Draw ``fig`` on its canvas; in a kept figure, a legend drawn before in the same place
        and looking the same (labels, line styles, font, position) is pasted from the pixels
        kept then instead of being made, laid out and drawn again — only legends outside every
        axes, whose pixels nothing else touches."""
        canvas = fig.canvas
        pasted, new = [], []
        for ax in fig.axes:
            if ax not in self.pending:
                continue
            handles, labels, kw = self.pending.pop(ax)
            key = self._legend_key(fig, ax, handles, labels, kw)
            if key in self.legends:
                pasted.append(self.legends[key])
            else:
                new.append((ax.legend(handles, labels, **kw), key))
        canvas.draw()
        for region in pasted:
            canvas.restore_region(region)
        renderer = canvas.get_renderer()
        for leg, key in new:
            box = leg.get_window_extent(renderer).padded(2)
            inside = fig.bbox.x0 <= box.x0 and box.x1 <= fig.bbox.x1 and \
                fig.bbox.y0 <= box.y0 and box.y1 <= fig.bbox.y1
            if inside and not any(box.overlaps(a.bbox) for a in fig.axes):
                self.legends[key] = canvas.copy_from_bbox(box)


def _update_data_limits(ax, x, ys, lines):
    """``ax.dataLim`` as ``ax.add_line`` of ``lines`` (``Axes._update_line_limits``: their data
    ``x``, ``ys``, plain float arrays, in data coordinates) leaves it: each line's finite points'
    least and greatest x and y and least positive x and y (``Bbox.update_from_path``), folded
    into the limits there (none after ``relim``) — computed from the data for all the lines at
    once, not from each line's path.  Where a -0.0 is among the points (or a zero among the
    limits folded into), matplotlib's own for each line: which of 0.0 and -0.0 is the least of a
    line depends on the order of comparison."""
    X, Y = np.asarray(x), np.asarray(ys)
    valid = np.isfinite(Y) & np.isfinite(X)
    xs, yv = np.broadcast_to(X, Y.shape)[valid], Y[valid]
    box, ignore = ax.dataLim, ax.ignore_existing_data_limits
    if np.signbit(xs[xs == 0]).any() or np.signbit(yv[yv == 0]).any() \
            or not ignore and (box._points == 0).any():
        for line in lines:
            ax._update_line_limits(line)
        return
    if ignore:
        points = np.array([[np.inf, np.inf], [-np.inf, -np.inf]])
        minpos = np.array([np.inf, np.inf])
    else:
        points, minpos = box._points.copy(), box._minpos.copy()
    for k, v in ((0, xs), (1, yv)):
        points[0, k] = min(points[0, k], v.min(initial=np.inf))
        points[1, k] = max(points[1, k], v.max(initial=-np.inf))
        minpos[k] = min(minpos[k], v[v > 0].min(initial=np.inf))
    if np.any(points != box._points) or np.any(minpos != box._minpos):
        box.invalidate()
        box._points[:] = points
        box._minpos[:] = minpos
    ax.ignore_existing_data_limits = False


#: the rc parameters a Line2D takes its look from when made (:meth:`_FigurePool.plot_lines`)
_LINE_RC_KEYS = tuple(k for k in matplotlib.rcParams if k.startswith(("lines.", "markers.",
                                                                      "path.")))


def _line_rc():
    return tuple(matplotlib.rcParams[k] for k in _LINE_RC_KEYS)


#: states of an axis recorded before one is played back (:meth:`_FigurePool.draw_axis`); the
#: value axes', which do not come back, are recorded for nothing (issue 12: recording costs)
RECORDED = 4


def _copy_path(path):
    """``copy.deepcopy(path)``, without the generic deep copy of each attribute where they are
    those of a plain :class:`~matplotlib.path.Path` (arrays copied, numbers kept; issue 12: the
    generic deep copies were most of the time of recording an axis)."""
    if type(path) is not MplPath or not all(
            type(v) in (np.ndarray, int, float, bool, type(None)) for v in vars(path).values()):
        return copy.deepcopy(path)
    p = MplPath.__new__(MplPath)
    vars(p).update({k: v.copy() if type(v) is np.ndarray else v for k, v in vars(path).items()})
    p._readonly = False
    return p


class _Recorder:
    """The drawing calls made on a :class:`_TextRenderer` until :meth:`stop`, with copies of
    their graphics context, paths and transforms, to be made again (:meth:`_FigurePool.draw_axis`):
    lines, markers and plain text; any other drawing call makes the record incomplete."""

    KEPT = ("draw_path", "draw_markers", "draw_text")
    OTHERS = ("draw_image", "draw_path_collection", "draw_quad_mesh", "draw_gouraud_triangles",
              "draw_tex", "draw_mathtext")

    def __init__(self, renderer):
        self.renderer, self.calls, self.complete = renderer, [], True
        for name in self.KEPT + self.OTHERS:
            setattr(renderer, name, functools.partial(self._call, name,
                                                      getattr(renderer, name)))

    @staticmethod
    def _gc(gc):
        kept = GraphicsContextBase()
        kept.copy_properties(gc)
        if kept._cliprect is not None:
            kept._cliprect = kept._cliprect.frozen()
        if kept._clippath is not None:
            path, affine = kept._clippath.get_transformed_path_and_affine()
            kept._clippath = TransformedPath(_copy_path(path), affine.frozen())
        return kept

    def _call(self, name, method, *args, **kw):
        if name == "draw_path" and not kw:
            gc, path, transform, *face = args
            self.calls.append(("draw_path", (self._gc(gc), _copy_path(path),
                                             transform.frozen(), *copy.deepcopy(face))))
        elif name == "draw_markers" and not kw:
            gc, marker, marker_trans, path, trans, *face = args
            self.calls.append(("draw_markers", (self._gc(gc), _copy_path(marker),
                                                marker_trans.frozen(), _copy_path(path),
                                                trans.frozen(), *copy.deepcopy(face))))
        elif name == "draw_text" and not args[6:7] and not kw.get("ismath"):
            gc, x, y, s, prop, angle, *_ = args
            mtext = kw.get("mtext")
            self.calls.append(("draw_plain_text", (
                self._gc(gc), x, y, s, prop.copy(), angle,
                mtext.get_fontfeatures() if mtext is not None else None,
                mtext.get_language() if mtext is not None else None)))
        else:
            self.complete = False
        return method(*args, **kw)

    def stop(self):
        for name in self.KEPT + self.OTHERS:
            delattr(self.renderer, name)
        self.renderer._update_methods()         # RendererAgg's own methods per instance
        return self.calls, self.complete


#: what :class:`_TextRenderer` keeps between figures (one drawing process): the glyphs of a
#: string laid out, by (string, font, dpi, features, language), and each glyph's bitmap, by
#: (font, size, dpi, glyph, transform, position within its pixel) with its offset from that pixel
_LAYOUTS, _GLYPHS = {}, {}
#: font height metrics (``_TextRenderer._get_font_height_metrics``) by (font, dpi)
_METRICS = {}
#: a string's width, height and descent (``get_text_width_height_descent``) by (string, font,
#: dpi, hinting): matplotlib keeps them per renderer, one per kept figure here
_EXTENTS = {}
# they hold fonts, which read their files through a descriptor a forked process shares with its
# parent: a child starts with none, as matplotlib's font cache does
os.register_at_fork(after_in_child=lambda: (_LAYOUTS.clear(), _GLYPHS.clear(),
                                             _METRICS.clear(), _EXTENTS.clear()))


class _TextRenderer(RendererAgg):
    """Matplotlib's Agg renderer, text drawn from kept glyph bitmaps (issue 12).

    ``RendererAgg.draw_text`` lays a string out with FreeType and renders each glyph at its
    position in 1/64 pixel; here the layout of a string and the bitmap of a glyph at a position
    within its pixel are made once and kept (:data:`_LAYOUTS`, :data:`_GLYPHS`), the bitmap moved
    by whole pixels: a glyph translated by whole pixels rasterizes to the same bitmap, moved.
    The pixels are blended by the same ``draw_text_image`` as matplotlib's; the tests compare
    every figure's pixels with those of :func:`make_figures`."""

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if ismath:
            return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
        self.draw_plain_text(gc, x, y, s, prop, angle,
                             mtext.get_fontfeatures() if mtext is not None else None,
                             mtext.get_language() if mtext is not None else None)

    def draw_plain_text(self, gc, x, y, s, prop, angle, features, language):
        """``draw_text`` of a string without mathtext, its font features and language given."""
        flags = get_hinting_flag()
        size = prop.get_size_in_points()
        key = (s, prop, self.dpi, flags, features, language)
        items = _LAYOUTS.get(key)
        if items is None:
            font = self._prepare_font(prop)
            items = [(i.ft_object, i.glyph_index, i.x, i.y) for i in
                     font._layout(s, flags=flags, features=features, language=language)]
            _LAYOUTS[(s, prop.copy(), *key[2:])] = items   # a copy: a Text's may change
        cos, sin = math.cos(math.radians(angle)), math.sin(math.radians(angle))
        matrix = (0x10000 * np.array([[cos, -sin], [sin, cos]])).round().astype(int)
        mkey = tuple(matrix.ravel())
        mode = RenderMode.NORMAL if gc.get_antialiased() else RenderMode.MONO
        height = self.height
        for font, glyph, dx, dy in items:
            ox = round(0x40 * (x + dx * cos - dy * sin))
            oy = round(0x40 * (height - y + dx * sin + dy * cos))
            gkey = (font, size, self.dpi, glyph, flags, mkey, ox & 63, oy & 63, mode)
            kept = _GLYPHS.get(gkey)
            if kept is None:
                font.set_size(size, self.dpi)
                font._set_transform(matrix, [ox & 63, oy & 63])
                bitmap = font._render_glyph(glyph, flags, mode)
                buffer = bitmap.buffer
                if mode is RenderMode.MONO:
                    buffer *= 0xff
                kept = _GLYPHS[gkey] = (buffer, bitmap.left, bitmap.top)
            buffer, left, top = kept
            # draw_text_image's y is downwards and the bitmap's bottom side
            self._renderer.draw_text_image(buffer, left + (ox >> 6),
                                           int(height) - (top + (oy >> 6)) + buffer.shape[0],
                                           0, gc)

    def get_text_width_height_descent(self, s, prop, ismath):
        """Matplotlib's, kept for plain text by string, font, dpi and hinting
        (:data:`_EXTENTS`): the same FreeType layout as in any other renderer."""
        if ismath:
            return super().get_text_width_height_descent(s, prop, ismath)
        key = (s, prop, self.dpi, get_hinting_flag())
        extent = _EXTENTS.get(key)
        if extent is None:
            extent = super().get_text_width_height_descent(s, prop, ismath)
            _EXTENTS[(s, prop.copy(), *key[2:])] = extent      # a copy: a Text's may change
        return extent

    def _get_font_height_metrics(self, prop):
        """The font's ascent, descent and line gap at this dpi, as ``Text._get_layout``
        computes them without this method (the same expressions), kept per font and size."""
        key = (prop, self.dpi)
        if key not in _METRICS:
            font = get_font(fontManager._find_fonts_by_props(prop))
            metrics = (None, None, None)
            for table_name, linegap_key, ascent_key, descent_key in (
                    ('OS/2', 'sTypoLineGap', 'sTypoAscender', 'sTypoDescender'),
                    ('hhea', 'lineGap', 'ascent', 'descent')):
                table = font.get_sfnt_table(table_name)
                if table is None:
                    continue
                fontsize = prop.get_size_in_points()
                units_per_em = font.get_sfnt_table('head')['unitsPerEm']
                scale = 1 / units_per_em * fontsize * self.dpi / 72
                metrics = (table[ascent_key] * scale, -table[descent_key] * scale,
                           table[linegap_key] * scale)
                break
            _METRICS[(prop.copy(), self.dpi)] = metrics
        return _METRICS[key]


class _Canvas(FigureCanvasAgg):
    """An Agg canvas drawing with :class:`_TextRenderer`."""

    def get_renderer(self):
        w, h = self.get_width_height(physical=True)
        key = w, h, self.figure.dpi
        if self._lastKey != key:
            self.renderer = _TextRenderer(w, h, self.figure.dpi)
            self._lastKey = key
        return self.renderer


def _deflate(data: bytes) -> bytes:
    """zlib-format deflate of ``data`` at level 1: by ISA-L (``isal``, 5.6× zlib's level 1 here:
    0.88 against 4.94 ms per figure, 4 % larger; issue 12) where its wheel is installed
    (x86-64, ARM64: pyproject.toml), else by zlib — the same bytes once inflated."""
    try:
        from isal import isal_zlib
    except ImportError:
        return zlib.compress(data, 1)
    return isal_zlib.compress(data, 1)


def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + \
        struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))


def _opaque(rgba):
    """Whether every pixel of ``rgba`` (height × width × 4 bytes) has alpha 255: the least of
    the pixels read as little-endian 32-bit words, alpha their high byte, at least 0xff000000
    (issue 12: 0.04 against 0.2 ms per figure for the least of the alpha bytes, which it is
    where the words cannot be read so: a big-endian machine, a buffer not contiguous)."""
    if sys.byteorder != "little" or not rgba.flags.c_contiguous or rgba.dtype != np.uint8:
        return rgba[..., 3].min() == 255
    return rgba.view(np.uint32).min() >= 0xff000000


def _write_png(canvas, path, dpi):
    """The canvas's pixels as PNG with the metadata and resolution ``savefig`` writes, in RGB
    when every pixel is opaque (a quarter less to compress), the rows unfiltered and deflated
    at level 1 (:func:`_deflate`).  Not Pillow's writer: it tries every PNG filter on every row,
    half of its time (measured 13 ms per figure against 6, for the same file size), and has no
    option to choose one."""
    rgba = np.asarray(canvas.buffer_rgba())
    h, w = rgba.shape[:2]
    opaque = _opaque(rgba)
    rows = np.empty((h, 1 + w * (3 if opaque else 4)), np.uint8)
    rows[:, 0] = 0                                              # filter byte 0: none
    if opaque:
        # plane by plane: a copy of the three bytes of every four at once is 4× slower
        # (2.1 against 0.5 ms per figure)
        out = rows[:, 1:].reshape(h, w, 3)
        for c in range(3):
            out[..., c] = rgba[..., c]
    else:
        rows[:, 1:] = rgba.reshape(h, -1)
    ppm = int(dpi / 0.0254 + 0.5)                               # pixels per metre, as Pillow
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    Path(path).write_bytes(b"".join([
        b"\x89PNG\r\n\x1a\n",
        _png_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2 if opaque else 6, 0, 0, 0)),
        _png_chunk(b"tEXt", b"Software\0" + software.encode("latin-1")),
        _png_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)),
        _png_chunk(b"IDAT", _deflate(rows)),
        _png_chunk(b"IEND", b"")]))


def _paint(fig, path, dpi, draw):
    """``fig`` drawn the fast way, by ``draw(fig)`` on a :class:`_Canvas` at ``dpi``, and
    written by :func:`_write_png` (:func:`paint_figures`, :func:`paint_painters`)."""
    if not isinstance(fig.canvas, _Canvas):
        _Canvas(fig)
    fig.set_dpi(dpi)
    draw(fig)
    _write_png(fig.canvas, path, dpi)


def _draw_ticks_once(fig):
    """``fig`` drawn on its canvas, each axis' ticks made once (:func:`_ticks_once_per_draw`)."""
    with _ticks_once_per_draw(fig):
        fig.canvas.draw()


def paint_figures(data: dict, gait, modes, folder: Path, names, dpi=80, cycle=None, window=None,
                  title=None, _pool=None):
    """Draw and save the figures ``names`` one after the other, reusing one Figure per layout
    (:class:`_FigurePool`; ``_pool``: one kept from an earlier call, same ``dpi``): the same
    pictures as ``save_figures(make_figures(...))``, faster (``benchmarks/figures.py``).
    Returns the file names."""
    global _POOL
    folder = Path(folder)
    folder.mkdir(exist_ok=True)
    rc = {"agg.path.chunksize": 1000,
          # titles at their place above the axes without the automatic search for x-axis
          # decorations above it (none here): a tight bounding box less per figure
          "axes.titley": 1.0}
    # with another matplotlib than the fast way's (:func:`_fast_figures_available`), the plain
    # way: a new Figure each, saved by savefig
    pool = (_pool or _FigurePool()) if FAST_FIGURES else None
    kept, written = _POOL, []
    try:
        _POOL = pool
        with matplotlib.rc_context(rc):
            for name in names:
                (fig,) = make_figures(data, gait, modes, only=[name], cycle=cycle,
                                      window=window, title=title).values()
                if pool is None:
                    written += save_figures({name: fig}, folder, dpi)
                    continue
                _paint(fig, folder / name, dpi, pool.draw)
                written.append(name)
    finally:
        _POOL = kept
    return sorted(written)


@contextlib.contextmanager
def _ticks_once_per_draw(fig):
    """While ``fig`` is drawn: each axis' ticks updated and their labels measured once.
    Matplotlib does both several times per draw and axis (for the axis itself, again to place
    its label beside those of the axes sharing it, again for the title's place): the same
    result each time, nothing moves within a draw (issue 12: the torque–speed figures' four
    shared axes and two log-scale colorbars; the pixels are compared in the tests).  Only for
    figures whose axes keep their place within a draw: a figure with a layout engine (which
    moves the axes between those updates) is drawn the plain way, nothing kept."""
    if fig.get_layout_engine() is not None:
        yield
        return
    with _ticks_once([a for ax in fig.axes for a in (ax.xaxis, ax.yaxis)]):
        yield


@contextlib.contextmanager
def _ticks_once(axes):
    """While in it: each of ``axes`` (matplotlib Axis objects) updates its ticks once and
    measures a set of tick labels once with a renderer, the later calls given the first's
    result (:func:`_ticks_once_per_draw`, :meth:`_FigurePool.draw_axis`)."""
    done = {}

    def once(key, make):
        if key not in done:
            done[key] = make()
        return done[key]
    for axis in axes:
        cls = type(axis)
        axis._update_ticks = functools.partial(
            lambda axis, cls: once((id(axis),), lambda: cls._update_ticks(axis)), axis, cls)
        axis._get_ticklabel_bboxes = functools.partial(
            lambda axis, cls, ticks, r: once(
                (id(axis), tuple(map(id, ticks)), id(r)),
                lambda: cls._get_ticklabel_bboxes(axis, ticks, r)), axis, cls)
    try:
        yield
    finally:
        for axis in axes:
            del axis._update_ticks, axis._get_ticklabel_bboxes


def paint_painters(painters: dict, folder: Path, names=None, dpi=80):
    """Draw and save figures made by functions of their own (a collector's: the torque–speed
    figures, ``ActuatorRequirements.figure_painters``): ``painters`` {file name: painter},
    ``painter(into=fig)`` returns a Figure, drawn into ``fig`` — the Figure the last painter of
    the same function (``functools.partial``'s ``func``) returned in this call, or None — where
    it can (its axes, their ticks and colorbars kept).  The fast way as :func:`paint_figures`
    (:class:`_TextRenderer`, :func:`_write_png`, titles placed without the search for
    decorations above them, each axis' ticks made once per draw: :func:`_ticks_once_per_draw`);
    the same pixels as each figure made new and saved by :func:`save_figures` (tests).  Another
    matplotlib (:data:`FAST_FIGURES` false): :func:`save_figures`.  ``names``: a subset, in its
    order (default: every painter's).  Returns the file names written, sorted."""
    folder = Path(folder)
    folder.mkdir(exist_ok=True)
    rc = {"agg.path.chunksize": 1000}
    if FAST_FIGURES:
        rc["axes.titley"] = 1.0
    last, written = {}, []
    with matplotlib.rc_context(rc):
        for name in painters if names is None else names:
            painter = painters[name]
            kind = getattr(painter, "func", painter)
            fig = last[kind] = painter(into=last.get(kind))
            if not FAST_FIGURES:
                written += save_figures({name: fig}, folder, dpi)
                continue
            _paint(fig, folder / name, dpi, _draw_ticks_once)
            written.append(name)
    return sorted(written)


_JOB = None
#: the figures a drawing process keeps between its batches (:func:`_draw`)
_PROCESS_POOL = None


def _forget_process_pool():
    global _PROCESS_POOL
    _PROCESS_POOL = None


os.register_at_fork(after_in_child=_forget_process_pool)


def _draw(names):
    global _PROCESS_POOL
    data, gait, modes, folder, kw, painters = _JOB
    t0 = time.time()
    if names and names[0] in painters:             # a batch of the painters' figures
        return paint_painters(painters, folder, names), t0, time.time()
    _PROCESS_POOL = _PROCESS_POOL or _FigurePool()
    return paint_figures(data, gait, modes, folder, names, **kw, _pool=_PROCESS_POOL), t0, \
        time.time()


def _drawing_process(parent):
    """The start of a drawing process (:func:`start_figures`): it leaves signals to the main
    process and ends with it (``pipeline._worker_signals``, issue 9), and its garbage collector
    leaves alone the objects it was forked with (``gc.freeze``), which it does not free: a
    collection of the oldest generation no longer goes through the main process's objects, nor
    copies the memory pages of those it touches (issue 12: measured 2.06 against 1.89 CPU seconds
    for the 77 figures in two processes, the collector's time 0.13 against 0.02 s)."""
    from .pipeline import _worker_signals
    gc.freeze()
    _worker_signals(parent)


#: figures drawn in a batch by one process (:func:`start_figures`): small batches even out the
#: processes' work, each keeping its figures (:data:`_PROCESS_POOL`) from batch to batch
BATCH = 2


def _costly_first(names):
    """``names``, the figures that take longest first (new Figures: path and gait; the three
    axes of the ground forces), so that the last batches are short ones."""
    first = [n for n in names if n.startswith(("path", "gait", "grf_"))]
    return first + [n for n in names if n not in first]


class FigureJob:
    """Figures being drawn and saved by background processes (:func:`start_figures`), while
    the caller goes on (the report, the summary)."""

    def __init__(self, pool, futures, t0, names=()):
        self.pool, self.futures, self.t0 = pool, futures, t0
        #: the file names being drawn (sorted)
        self.names = sorted(names)

    def wait(self):
        """The file names written and the wall seconds from the start to the last figure
        saved; an error of a drawing process is raised here."""
        from .pipeline import _end_pool
        try:
            done = [f.result() for f in self.futures]
        except BaseException:
            _end_pool(self.pool)
            raise
        self.pool.shutdown(wait=True)
        end = max([t1 for _, _, t1 in done], default=self.t0)
        return sorted(n for part, _, _ in done for n in part), end - self.t0

    def cancel(self):
        """End the drawing processes now (the run failed or was interrupted)."""
        from .pipeline import _end_pool
        _end_pool(self.pool)


def start_figures(data: dict, gait, modes, folder: Path, jobs=2, cycle=None, window=None,
                  title=None, painters=None) -> FigureJob:
    """Start drawing every figure in ``jobs`` forked processes (each reusing its figures,
    :func:`paint_figures`, in batches of :data:`BATCH`) and return at once;
    :meth:`FigureJob.wait` for them.
    ``cycle``, ``window``, ``title``: as :func:`make_figures`.  ``painters``: more figures
    {file name: painter}, as :func:`paint_painters` (the collectors' torque–speed figures, their
    histograms complete: issue 12), drawn first, all in one batch (one process: one Figure for
    them, drawn into again)."""
    global _JOB
    t0 = time.time()
    painters = dict(painters or {})
    names = figure_names(data, modes, cycle=cycle is not None)
    jobs = max(1, min(jobs, len(names) + len(painters)))
    Path(folder).mkdir(exist_ok=True)
    _JOB = (data, gait, modes, folder, {"cycle": cycle, "window": window, "title": title},
            painters)
    from .pipeline import _end_pool
    pool = ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork"),
                               initializer=_drawing_process, initargs=(os.getpid(),))
    try:
        # the processes are all forked at the first submit, with _JOB set; each takes the
        # next batch when done with one
        order = _costly_first(names)
        batches = ([list(painters)] if painters else []) + \
            [order[i:i + BATCH] for i in range(0, len(order), BATCH)]
        seen = len(SIGNALS)
        futures = [pool.submit(_draw, batch) for batch in batches]  # (the first one forks)
        raise_lost_interrupt(seen)              # a Ctrl-C during the fork, not lost
    except BaseException:
        _end_pool(pool)
        raise
    finally:
        _JOB = None
    return FigureJob(pool, futures, t0, names + list(painters))


def write_figures(data: dict, gait, modes, folder: Path, jobs=2, cycle=None, window=None,
                  title=None):
    """Draw and save every figure, split over ``jobs`` processes (one: in this process).
    Returns the file names.  ``cycle``, ``window``, ``title``: as :func:`make_figures`."""
    kw = {"cycle": cycle, "window": window, "title": title}
    if jobs <= 1:
        return paint_figures(data, gait, modes, folder,
                             figure_names(data, modes, cycle=cycle is not None), **kw)
    return start_figures(data, gait, modes, folder, jobs, **kw).wait()[0]
