"""The fast way of drawing the figures (issue 12: one Figure per layout reused, unchanged
legends pasted, RGB PNG; ``figures.paint_figures``, in background processes
``figures.start_figures``) against the reference (a new Figure each, ``make_figures`` +
``save_figures``): the same pixels, figure by figure."""

import multiprocessing as mp
import os
import time

import matplotlib.image as mpimg
import numpy as np
import pyarrow.csv as pacsv
import pytest

import octopod
from octopod import figures
from octopod.figures import (CYCLE_SUFFIX, figure_names, make_figures, paint_figures,
                             save_figures, start_figures)
from octopod.pipeline import make_plan
from octopod.results import PlotBuffer, WindowBuffer, cycle_window
from octopod.scenario import load_scenario, robot_for

TITLE = "straight-3m, solver min-norm"


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """The figures' inputs as a run gives them (its buffers filled chunk by chunk), and the
    reference PNGs."""
    out = tmp_path_factory.mktemp("fig") / "run"
    octopod.run(None, out=out, plots=False, report=False, jobs=1,
                overrides={"sampling.rate": 5.0})
    table = pacsv.read_csv(out / "results.csv")
    res = {k: table.column(k).to_numpy() for k in table.column_names}
    sc = load_scenario(None, {"sampling.rate": 5.0})
    plan = make_plan(sc, robot_for(sc))
    n = len(res["t"])
    plots, window = PlotBuffer(n, points=150), cycle_window(sc, plan.gait)
    cycle = WindowBuffer(plan.t, *window)
    for s in range(0, n, 37):
        part = {k: v[s:s + 37] for k, v in res.items()}
        plots.add(s, part)
        cycle.add(s, part)
    data = dict(plots.data(), mu=np.array([sc.friction]))
    kw = {"cycle": cycle.data(), "window": window, "title": TITLE}
    ref = out.parent / "reference"
    save_figures(make_figures(data, plan.gait, **kw), ref)
    return data, plan.gait, kw, ref


def pixels(path):
    return mpimg.imread(path)[..., :3]


def assert_same_pictures(folder, ref, names):
    for name in names:
        a, b = pixels(ref / name), pixels(folder / name)
        assert a.shape == b.shape and np.array_equal(a, b), name


def test_reused_figures_draw_the_same_pixels(inputs, tmp_path, monkeypatch):
    data, gait, kw, ref = inputs
    names = figure_names(data, cycle=True)
    assert len(names) == 77 and len(set(names)) == 77
    pools = []
    monkeypatch.setattr(figures, "_FigurePool", lambda cls=figures._FigurePool:
                        pools.append(cls()) or pools[-1])
    assert paint_figures(data, gait, ("", "_static"), tmp_path / "a", names, **kw) == \
        sorted(names)
    assert_same_pictures(tmp_path / "a", ref, names)
    (pool,) = pools
    # the reuse happened: a handful of figures for the 77, legends kept and pasted
    assert len(pool.figures) == 2                    # the one-axes and the force layouts
    assert 1 <= len(pool.legends) <= 12
    # the time axes of most figures played back (each layout's plain and zoomed time axes
    # recorded once), not the value axes
    assert 50 <= pool.played <= 77
    assert len(pool.axes_drawn) == 2 * (1 + 3)
    # a value axis recorded in at most RECORDED states (none played back), a time axis in two
    kept = [{k for k in states if k != "played"} for states in pool.axes_drawn.values()]
    assert sorted(map(len, kept)) == [2] * 4 + [figures.RECORDED] * 4
    # the lines of the legs drawn again (_FigurePool.plot_lines): all but those of each axes'
    # first figure, of the first after the μ figure (its lines by ax.plot) and of the figures
    # whose columns are integers (θ15's, zero in the CSV at 5 Hz: ax.plot)
    def integers(n):
        stem = n[:-len(CYCLE_SUFFIX)] if n.endswith(CYCLE_SUFFIX) else n[:-4]
        column = (kw["cycle"] if n.endswith(CYCLE_SUFFIX) else data).get(f"leg1_{stem}")
        return column is not None and column.dtype.kind != "f"
    legs_axes = sum(3 if n.startswith("grf_") else 1 for n in names
                    if not n.startswith(("gait", "path", "mu_", "stability")))
    assert 0 < sum(map(integers, names)) < 10
    assert pool.lines_reused == 8 * (legs_axes - 4 - sum(map(integers, names)))
    # zoomed before plain, each layout: the limits, the title size, the colours start anew
    some = [n for n in names[::-1] if n.startswith(("q6", "grf_static", "tau2_static",
                                                      "mu_required", "friction_use_dynamic"))]
    assert any(n.endswith(CYCLE_SUFFIX) for n in some[:3])
    paint_figures(data, gait, ("", "_static"), tmp_path / "b", some, **kw)
    assert_same_pictures(tmp_path / "b", ref, some)


def test_another_matplotlib_draws_the_plain_way_the_same_pictures(inputs, tmp_path,
                                                                   monkeypatch):
    """The fast way uses matplotlib internals: only on the minor release it was written for
    (this environment's: it is what the tests above check), else ``make_figures`` and
    ``savefig`` — the same pictures, no Figure reused (matplotlib 3.8 and 3.10 have no
    ``ft2font.RenderMode``: ``import octopod.figures`` failed there)."""
    import matplotlib
    data, gait, kw, ref = inputs
    assert figures.FAST_FIGURES and figures._fast_figures_available()
    for version in ("3.10.9", "3.12.0", "4.0"):
        monkeypatch.setattr(matplotlib, "__version__", version)
        assert not figures._fast_figures_available()
    monkeypatch.undo()
    monkeypatch.setattr(figures, "RenderMode", None)
    assert not figures._fast_figures_available()
    monkeypatch.setattr(figures, "FAST_FIGURES", False)
    monkeypatch.setattr(figures, "_FigurePool", None)     # not used: it would fail
    some = ["q6.png", "gait.png", "grf_static.png", "q6" + CYCLE_SUFFIX]
    assert paint_figures(data, gait, ("", "_static"), tmp_path, some, **kw) == sorted(some)
    assert_same_pictures(tmp_path, ref, some)
    with pytest.raises(ValueError):                      # as the fast way: not a figure's name
        paint_figures(data, gait, ("", "_static"), tmp_path, ["nonexistent.png"], **kw)


def test_the_written_pngs_carry_the_metadata_of_savefig(inputs, tmp_path):
    """Our PNG writer (unfiltered rows, deflate level 1): a valid PNG read by Pillow, the same
    resolution and software text as matplotlib's ``savefig``; RGB when opaque."""
    import PIL.Image
    data, gait, kw, ref = inputs
    paint_figures(data, gait, ("", "_static"), tmp_path, ["q6.png", "gait.png"], **kw)
    for name in ("q6.png", "gait.png"):
        with PIL.Image.open(ref / name) as a, PIL.Image.open(tmp_path / name) as b:
            b.verify()
        with PIL.Image.open(ref / name) as a, PIL.Image.open(tmp_path / name) as b:
            assert b.mode == "RGB" and b.size == a.size
            assert b.info["Software"] == a.info["Software"] and "Matplotlib" in b.info["Software"]
            assert np.allclose(b.info["dpi"], a.info["dpi"]) and round(b.info["dpi"][0]) == 80
            assert np.array_equal(np.asarray(b), np.asarray(a.convert("RGB")))


def test_the_pngs_deflate_inflates_to_the_rows_with_isal_or_zlib(monkeypatch):
    """``_deflate`` (ISA-L where installed, else zlib): zlib-format data that inflates to the
    rows given, both ways; where pyproject.toml installs isal (x86-64, ARM64), it is used."""
    import builtins
    import platform
    import zlib
    rows = np.zeros((384, 1 + 800 * 3), np.uint8)
    rows[:, 1:] = 255
    rows[100:110, 200:1900] = np.arange(1700) % 251
    data = rows.tobytes()
    fast = figures._deflate(data)
    assert zlib.decompress(fast) == data and len(fast) < len(data) / 20
    if platform.machine() in ("x86_64", "AMD64", "aarch64", "arm64"):
        import isal.isal_zlib
        assert fast == isal.isal_zlib.compress(data, 1)
    real = builtins.__import__

    def no_isal(name, *a, **k):
        if name.startswith("isal"):
            raise ImportError(name)
        return real(name, *a, **k)
    monkeypatch.setattr(builtins, "__import__", no_isal)
    plain = figures._deflate(data)
    assert plain == zlib.compress(data, 1) and zlib.decompress(plain) == data


def test_the_comparison_sees_a_changed_picture(inputs, tmp_path):
    """The pixel comparison above is not blind: another title, other pixels."""
    data, gait, kw, ref = inputs
    paint_figures(data, gait, ("", "_static"), tmp_path, ["q6.png"],
                  **dict(kw, title="another"))
    assert not np.array_equal(pixels(ref / "q6.png"), pixels(tmp_path / "q6.png"))
    d = data.copy()
    d["leg3_q6"] = d["leg3_q6"] + 1e-3 * (np.arange(len(d["t"])) % 2)
    paint_figures(d, gait, ("", "_static"), tmp_path, ["q6.png"], **kw)
    assert not np.array_equal(pixels(ref / "q6.png"), pixels(tmp_path / "q6.png"))


def test_background_drawing_writes_every_figure_and_can_be_ended(inputs, tmp_path):
    data, gait, kw, ref = inputs
    kw = dict(kw, cycle=None)                # without the zoomed twins: half the figures
    job = start_figures(data, gait, ("", "_static"), tmp_path / "f", jobs=2, **kw)
    names, seconds = job.wait()
    assert names == sorted(figure_names(data)) and len(names) == 41 and seconds > 0
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == names
    assert_same_pictures(tmp_path / "f", ref, names)      # drawn in batches, figures kept
    job = start_figures(data, gait, ("", "_static"), tmp_path / "g", jobs=2, **kw)
    procs = list(job.pool._processes.values())
    assert len(procs) == 2
    # a drawing process's collector leaves the objects it was forked with alone (issue 12):
    # the processes' initializer, asked in a pool of its own (behind the batches, the answer
    # came once the drawing was nearly done, and the cancel ended idle processes; review 11)
    import gc
    from concurrent.futures import ProcessPoolExecutor
    assert job.pool._initializer is figures._drawing_process
    job.cancel()                             # at once, with batches still to draw
    assert not all(f.done() and not f.cancelled() for f in job.futures)
    with ProcessPoolExecutor(1, mp_context=mp.get_context("fork"),
                             initializer=figures._drawing_process,
                             initargs=(os.getpid(),)) as pool:
        assert pool.submit(gc.get_freeze_count).result() > 10000 > gc.get_freeze_count()
    # killed at once; the pool's own thread may reap a child first, and its state shows a moment
    # later (the process is gone either way): wait for that, at most a few seconds
    deadline = time.monotonic() + 5.0
    while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert all(not p.is_alive() for p in procs)
    assert all(p.exitcode is not None for p in procs)


def test_a_run_waits_for_its_figures_and_reports_their_time(tmp_path):
    import json
    out = tmp_path / "run"
    r = octopod.run(None, out=out, report=False, jobs=2, overrides={"sampling.rate": 1.0})
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["stage_seconds"] == r.summary["stage_seconds"]       # rewritten at the end
    st = on_disk["stage_seconds"]
    assert st["figures"] >= st["figures_waited"] >= 0
    assert on_disk["wall_seconds"] >= st["figures"] - 0.05
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert pngs == on_disk["figures"] and len(pngs) == 80
    assert not list((out / "figures").glob("*.partial")) and not list(tmp_path.glob(".*"))


def _line_look(line):
    """What a Line2D's pixels follow from, besides its axes: its data, look and label."""
    x, y = line.get_data()
    return (np.asarray(x).tobytes(), np.asarray(y).tobytes(), line.get_label(),
            line.get_color(), line.get_linestyle(), line.get_linewidth(), line._dash_pattern,
            line.get_marker(), line.get_markersize(), line.get_zorder(), line.get_alpha(),
            line.get_antialiased(), line.get_dash_capstyle(), line.get_solid_capstyle(),
            line.get_dash_joinstyle(), line.get_solid_joinstyle(), line.get_drawstyle(),
            line.get_visible(), line.get_clip_on(), line._sketch, line._path_effects)


def _same_axes_state(ax, ref):
    """``ax`` (a kept figure's, its lines by ``_plot_lines``) as ``ref`` (a new Figure's, by
    ``ax.plot``): the lines in order, their clip path and transform, the data limits to the
    bit (the sign of a zero too), the view limits, the property cycle's place."""
    assert [_line_look(a) for a in ax.lines] == [_line_look(b) for b in ref.lines]
    assert all((a.get_transform() == ax.transData) == (b.get_transform() == ref.transData)
               and a.get_clip_box().bounds == ax.bbox.bounds == b.get_clip_box().bounds
               and a.axes is ax and a._remove_method == ax._children.remove
               and a.get_figure() is ax.figure for a, b in zip(ax.lines, ref.lines))
    for name in ("_points", "_minpos"):
        a, b = getattr(ax.dataLim, name), getattr(ref.dataLim, name)
        assert a.tobytes() == b.tobytes(), (name, a, b)
    assert ax.ignore_existing_data_limits == ref.ignore_existing_data_limits
    assert ax.get_xlim() == ref.get_xlim() and ax.get_ylim() == ref.get_ylim()
    assert ax.get_legend_handles_labels()[1] == ref.get_legend_handles_labels()[1]
    assert ax._get_lines.get_next_color() == ref._get_lines.get_next_color()


def test_kept_lines_are_the_lines_ax_plot_makes(monkeypatch):
    """``_FigurePool.plot_lines`` (issue 12: the previous figure's lines given the next one's
    data, style, label and colour) leaves the axes as ``ax.plot`` of new lines does — and
    falls back to ``ax.plot`` where a kept line could differ (integer data, other rc
    parameters); more lines than kept: the others new; the data limits computed from the data
    (``_update_data_limits``) bit for bit those of ``add_line``, also with NaN, inf, all-NaN
    lines, zeros of both signs, limits there before."""
    import matplotlib
    from matplotlib.figure import Figure
    pool = figures._FigurePool()
    monkeypatch.setattr(figures, "_POOL", pool)
    adjust = dict(left=0.08, right=0.86, bottom=0.11, top=0.92)
    rng = np.random.default_rng(12)
    t = np.linspace(0.0, 4.0, 400)

    def series(k, scale=1.0):
        return [scale * rng.standard_normal(len(t)) for _ in range(k)]
    nan = series(3)
    nan[0][::7] = np.nan
    nan[1][:] = np.nan
    nan[2][5] = np.inf
    zeros = series(4)
    zeros[0][:] = 0.0
    zeros[1][:] = -0.0
    zeros[2] = np.abs(zeros[2])
    positive = [np.abs(y) + 1.0 for y in series(8)]
    # the least y a zero of both signs: in the order of the lines, 0.0 (then -0.0 is not less)
    signed = [np.abs(series(1)[0]), np.zeros(len(t)), -np.zeros(len(t))]
    cases = [  # (x, ys, rc, something plotted before, lines drawn again)
        (t, series(8), {}, False, 0), (t, series(8), {}, False, 8),
        (t, series(10, 1e3), {}, False, 8), (t, series(3), {}, False, 3),
        (t, nan, {}, False, 3), (t - 2.0, zeros, {}, False, 3),
        (-t, positive, {}, False, 4), (t, positive, {}, True, 8), (t, zeros, {}, True, 4),
        (np.arange(400), [np.arange(400) * k for k in range(8)], {}, False, 0),
        (t, series(8), {"lines.solid_capstyle": "round", "path.sketch": None}, False, 0),
        (t, series(8), {"lines.solid_capstyle": "round", "path.sketch": None}, False, 8),
        (t, signed, {}, False, 0), (t, signed[::-1], {}, False, 3),
        (t, series(8), {}, False, 3)]
    for x, ys, rc, before, again in cases:
        with matplotlib.rc_context(rc):
            fig, (ax,) = pool.get((10, 4.8), adjust, 1, False)
            ref = Figure(figsize=(10, 4.8))
            ref.subplots_adjust(**adjust)
            ref = ref.subplots(1, 1, squeeze=False)[0, 0]
            if before:
                for a in (ax, ref):
                    a.plot([0.5, 1.5], [0.0, 2.0])
            styles = ["-" if i < 4 else "--" for i in range(len(ys))]
            labels = [f"leg {i + 1}" for i in range(len(ys))]
            reused = pool.lines_reused
            lines = figures._plot_lines(ax, x, ys, styles, labels, 1.0)
            for y, style, label in zip(ys, styles, labels):
                ref.plot(x, y, linestyle=style, linewidth=1.0, label=label)
            assert pool.lines_reused - reused == again and lines == ax.lines[before:]
            for a in (ax, ref):
                a.axhline(1.0, color="r", linewidth=1.2, label="slip (1)")
            _same_axes_state(ax, ref)
    # outside a kept figure: ax.plot
    ref = Figure().subplots()
    assert pool.plot_lines(ref, t, series(2), ["-", "--"], ["a", "b"], 1.0) is None


def test_the_recorded_paths_are_deep_copies():
    """``_copy_path`` (the axis recorder's copy of a path, issue 12): what ``copy.deepcopy``
    gives — the same attributes, arrays not shared, writable — also for a read-only path; a
    subclass or an attribute of another kind: ``copy.deepcopy`` itself."""
    import copy
    from matplotlib.markers import MarkerStyle
    from matplotlib.path import Path as MplPath
    paths = [MplPath([[0.0, 1.0], [2.0, 3.0]]), MplPath.unit_circle(),
             MarkerStyle("|").get_path(), MplPath([[0, 0], [1, 1]], [1, 2], readonly=True)]
    for path in paths:
        a, b = figures._copy_path(path), copy.deepcopy(path)
        assert type(a) is type(b) is MplPath and vars(a).keys() == vars(b).keys()
        for k, v in vars(b).items():
            w = getattr(a, k)
            if isinstance(v, np.ndarray):
                assert w.dtype == v.dtype and np.array_equal(w, v) and w is not getattr(path, k)
                assert w.flags.writeable
            else:
                assert w == v, k
        assert not a._readonly
    class Odd(MplPath):
        pass
    odd = Odd([[0.0, 1.0], [2.0, 3.0]])
    assert type(figures._copy_path(odd)) is Odd
    odd = MplPath([[0.0, 1.0], [2.0, 3.0]])
    odd.note = ["a list"]
    copied = figures._copy_path(odd)
    assert copied.note == ["a list"] and copied.note is not odd.note


def test_opaque_is_every_alpha_255():
    """``_opaque`` (the PNG writer's choice of RGB, read as 32-bit words: issue 12): the least
    alpha byte is 255, whatever the colour bytes; also for a buffer not contiguous."""
    rng = np.random.default_rng(5)
    rgba = rng.integers(0, 256, (384, 800, 4), dtype=np.uint8)
    rgba[..., 3] = 255
    assert figures._opaque(rgba) and figures._opaque(rgba[:, ::3])
    for y, x, alpha in ((0, 0, 254), (383, 799, 0), (200, 17, 128)):
        some = rgba.copy()
        some[y, x, 3] = alpha
        assert not figures._opaque(some) and not figures._opaque(some[y:, x:])
        some[y, x, :3] = 0
        assert not figures._opaque(some)
    rgba[..., :3] = 0
    assert figures._opaque(rgba)
