"""Benchmark (issue 12): the run's figures drawn the reference way (a new Figure each,
``save_figures(make_figures(...))``) and the fast way (one Figure per layout reused, legends
pasted, RGB PNG: ``figures.paint_figures``), in one process on the same data, alternating, with
the pixels of every figure compared.  The data: the decimated and the one-cycle columns as a run
gives them to the figures (``results.PlotBuffer``, ``results.WindowBuffer``), from an earlier
run's ``results.parquet``/``results.csv`` (``--run FOLDER``, its rate read from its
``scenario.toml``) or from a run of the default scenario at ``--rate`` made here without figures.
``--against FILE``: another version of ``src/octopod/figures.py`` (e.g. ``git show
main:src/octopod/figures.py``) whose ``paint_figures`` is timed too, in the same rounds
("against"), and again figure by figure in turns with this one, their CPU seconds' ratio per
round ("against_over_after_cpu_in_turns": steadier on a loaded machine); the garbage collector
off while timing in this process (:func:`no_collector`).  And the figures as
a run draws them ("run_like_cpu_s"): ``start_figures``' two forked processes, from cold, the CPU
seconds of both (with ``--against`` the two versions in turns).  The three torque–speed figures
(``actuators.py``, their histograms from the same results table) are timed apart
("torque_speed"): each a new Figure saved by ``savefig``
(reference), drawn into one Figure and saved by ``savefig`` (the ninth session's
``ActuatorRequirements.finish``), and the fast way (``figures.paint_painters``, what the figure
processes of a run do now); the first round of each includes what a fresh process pays once
(mathtext's parser and fonts, the colorbars' ticks).  Prints JSON."""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def figure_data(folder: Path, rate: float):
    """The figures' inputs of the run in ``folder`` (``runner.run``'s buffers, chunk by chunk)."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    from octopod.pipeline import make_plan
    from octopod.results import PlotBuffer, WindowBuffer, cycle_window
    from octopod.scenario import load_scenario, robot_for
    path = folder / "results.parquet"
    # (NaN cells of a CSV read as NaN, not null: trust10)
    table = pq.read_table(path) if path.exists() else pacsv.read_csv(
        folder / "results.csv", convert_options=pacsv.ConvertOptions(null_values=[]))
    res = {k: table.column(k).to_numpy() for k in table.column_names}
    sc = load_scenario(folder / "scenario.toml" if (folder / "scenario.toml").exists() else None,
                       None if (folder / "scenario.toml").exists() else {"sampling.rate": rate})
    plan = make_plan(sc, robot_for(sc))
    n = len(res["t"])
    plots, window = PlotBuffer(n), cycle_window(sc, plan.gait)
    cycle = WindowBuffer(plan.t, *window)
    for s in range(0, n, 4096):
        part = {k: np.asarray(v[s:s + 4096]) for k, v in res.items()}
        plots.add(s, part)
        cycle.add(s, part)
    data = dict(plots.data(), mu=np.array([sc.friction]))
    return data, plan.gait, cycle.data(), window, f"{sc.name}, solver {sc.solver}", sc, res, plan


@contextlib.contextmanager
def no_collector():
    """The garbage collector off while in it (a full collection first, not timed): in this
    process, holding the data and every round's garbage, a collection of the oldest generation
    costs a tenth of a second or more and falls on whichever version allocates at the time —
    measured 0.36–0.46 s of one version's 1.6 s in a round of turns, its ratio 0.79–1.17 from
    round to round with it, 1.09 steady without.  (The drawing processes of a run freeze the
    objects they were forked with: ``figures._drawing_process``.)"""
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def torque_speed(sc, plan, res, tmp: Path, repeat: int):
    """The torque–speed figures of the results ``res`` three ways, ms per figure per round,
    and the figures whose pixels differ from the reference's."""
    import matplotlib.image as mpimg
    from octopod.actuators import ACTUATORS, ActuatorRequirements
    from octopod.figures import paint_painters, save_figures
    from octopod.runner import MODE_SUFFIXES
    c = ActuatorRequirements(sc, plan.robot, plan, MODE_SUFFIXES[sc.mode])
    for s in range(0, len(res["t"]), 4096):
        c.add(s, {k: np.asarray(v[s:s + 4096]) for k, v in res.items()}, {})
    painters = c.figure_painters()
    times = {"reference": [], "into_savefig": [], "fast": []}
    for r in range(repeat):
        t0 = time.perf_counter()
        save_figures(c.figures(), tmp / "ts_reference")
        t1 = time.perf_counter()
        fig = None
        for name, p in painters.items():
            fig = p(into=fig)
            save_figures({name: fig}, tmp / "ts_into_savefig")
        t2 = time.perf_counter()
        paint_painters(painters, tmp / "ts_fast")
        t3 = time.perf_counter()
        for k, a, b in (("reference", t0, t1), ("into_savefig", t1, t2), ("fast", t2, t3)):
            times[k].append(round(1000 * (b - a) / len(ACTUATORS), 1))
    differ = [f"{k}/{n}" for n in painters for k in ("into_savefig", "fast")
              if not np.array_equal(mpimg.imread(tmp / "ts_reference" / n)[..., :3],
                                    mpimg.imread(tmp / f"ts_{k}" / n)[..., :3])]
    return {"ms_per_figure": times, "figures_with_other_pixels": differ}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, help="an earlier run's folder (default: run one here)")
    ap.add_argument("--rate", type=float, default=1000.0, help="without --run: its rate [Hz]")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--against", type=Path, help="another figures.py whose paint_figures is timed")
    a = ap.parse_args()
    import matplotlib.image as mpimg
    import octopod
    import octopod.figures as figures_module
    from octopod.figures import _FigurePool, figure_names, make_figures, paint_figures, \
        save_figures
    tmp = Path(tempfile.mkdtemp(prefix="octopod-figures-"))
    folder = a.run
    if folder is None:
        folder = tmp / "run"
        octopod.run(None, out=folder, fmt="parquet", plots=False, report=False,
                    overrides={"sampling.rate": a.rate})
    data, gait, cycle, window, title, sc, res, plan = figure_data(folder, a.rate)
    names = figure_names(data, cycle=True)
    kw = {"cycle": cycle, "window": window, "title": title}
    times = {"before": [], "after": []}
    against = None
    if a.against:
        # read, not imported from its path: also a pipe (``--against <(git show ...)``), which
        # has no name an import takes; a module of the package, for its relative imports
        import types
        against = types.ModuleType("octopod._figures_against")
        against.__package__, against.__file__ = "octopod", str(a.against)
        sys.modules[against.__name__] = against     # its start_figures' _draw pickled by name
        exec(compile(a.against.read_text(encoding="utf-8"), str(a.against), "exec"),
             vars(against))
        times["against"] = []
    for r in range(a.repeat):
        with no_collector():
            t0 = time.perf_counter()
            save_figures(make_figures(data, gait, **kw), tmp / "before")
        with no_collector():
            t1 = time.perf_counter()
            paint_figures(data, gait, ("", "_static"), tmp / "after", names, **kw)
            t2 = time.perf_counter()
        times["before"].append(1000 * (t1 - t0) / len(names))
        times["after"].append(1000 * (t2 - t1) / len(names))
        if against is not None:
            with no_collector():
                t0 = time.perf_counter()
                against.paint_figures(data, gait, ("", "_static"), tmp / "against", names,
                                      **kw)
                times["against"].append(1000 * (time.perf_counter() - t0) / len(names))
            # and figure by figure, the two in turns (which first alternating), each keeping
            # its figures: a load that drifts within a round weighs on both alike
            pools, cpu = {"after": _FigurePool(), "against": against._FigurePool()}, \
                {"after": 0.0, "against": 0.0}
            with no_collector():
                for i, n in enumerate(names):
                    for k in (("after", "against") if i % 2 == 0 else ("against", "after")):
                        mod = against if k == "against" else figures_module
                        c0 = time.process_time()
                        mod.paint_figures(data, gait, ("", "_static"), tmp / f"{k}_turns",
                                          [n], **kw, _pool=pools[k])
                        cpu[k] += time.process_time() - c0
            times.setdefault("against_over_after_cpu_in_turns", []).append(
                round(cpu["against"] / cpu["after"], 3))
    turns = times.pop("against_over_after_cpu_in_turns", None)
    # as a run draws them: two forked processes from cold (figures.start_figures, batches), the
    # CPU seconds of both; this one and --against in turns, which first alternating
    run_like, folders = {}, [k for k in times if k != "before"]
    for r in range(a.repeat):
        for k in (("after", "against") if r % 2 == 0 else ("against", "after")):
            if k == "against" and against is None:
                continue
            mod = against if k == "against" else figures_module
            gc.collect()            # the rounds' garbage not in the forked processes' heap
            c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            mod.start_figures(data, gait, ("", "_static"), tmp / f"{k}_run", jobs=2,
                              **kw).wait()
            c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            run_like.setdefault(k, []).append(round(c1.ru_utime - c0.ru_utime
                                                    + c1.ru_stime - c0.ru_stime, 3))
    folders += [f"{k}_run" for k in run_like]
    differ = [f"{k}/{n}" for n in names for k in folders
              if not np.array_equal(mpimg.imread(tmp / "before" / n)[..., :3],
                                    mpimg.imread(tmp / k / n)[..., :3])]
    size = {k: sum((tmp / k / n).stat().st_size for n in names) for k in times}
    ts = torque_speed(sc, plan, res, tmp, a.repeat)
    ratio = [b / f for b, f in zip(times["before"], times["after"])]
    print(json.dumps({
        "benchmark": "figures", "rate_hz": sc.rate,
        "samples": int(round(sc.duration * sc.rate)) + 1,
        "figures": len(names), "points_per_line": len(data["t"]),
        "cycle_points_per_line": len(cycle["t"]) if cycle else 0,
        "ms_per_figure_before": [round(x, 1) for x in times["before"]],
        "ms_per_figure_after": [round(x, 1) for x in times["after"]],
        "total_s_before": round(min(times["before"]) * len(names) / 1000, 2),
        "total_s_after": round(min(times["after"]) * len(names) / 1000, 2),
        **({"against": str(a.against),
            "ms_per_figure_against": [round(x, 1) for x in times["against"]],
            "against_over_after": [round(x / y, 2) for x, y in zip(times["against"],
                                                                    times["after"])],
            "against_over_after_cpu_in_turns": turns}
           if against is not None else {}),
        "run_like_cpu_s": run_like,
        "run_like_ms_per_figure": {k: [round(1000 * x / len(names), 1) for x in v]
                                   for k, v in run_like.items()},
        **({"run_like_against_over_after": [round(x / y, 3) for x, y in
                                            zip(run_like["against"], run_like["after"])]}
           if "against" in run_like else {}),
        "speed_up": [round(min(ratio), 2), round(max(ratio), 2)],
        "png_bytes_before": size["before"], "png_bytes_after": size["after"],
        "figures_with_other_pixels": differ,
        "torque_speed": ts,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python "
                   f"{platform.python_version()}",
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }, indent=1))


if __name__ == "__main__":
    main()
