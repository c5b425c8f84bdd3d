"""One run as a library call (``interfaces.md``, "Command line"; issue 10): scenario → plan →
chunks of kinematics and dynamics → results files, figures and ``summary.json``.

:func:`run` is what ``octopod run`` does, without the argument parsing::

    import octopod
    result = octopod.run("my.toml", out="runs/mine", fmt="parquet")
    result.summary["smallest_reach_margin"]

Everything a run reports is gathered chunk by chunk by *collectors*: objects with
``add(start, res, stats)`` (the chunk's results columns and per-chunk statistics, angles already
continuous across chunks) and ``summary() -> dict`` (merged into ``summary.json`` by
:func:`merge_summary`: the ``feasibility`` table, for one, collects a check from each collector:
``{"<check>": {"pass": bool, "worst": value, "time_s": t, "leg": i, "first_failure_s": t}}``).  A new kind of
report is a new collector in its own module, appended in :func:`collectors`.
"""

from __future__ import annotations

import inspect
import numbers
import os
import platform
import threading
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .actuators import ActuatorRequirements
from .columns import write_columns_csv
from .errors import InputError, has_control
from .model import Robot
from .pipeline import (MODE_SUFFIXES, chunk_size, default_jobs, make_plan, reaction_columns,
                       result_columns, run_chunks, sampling_warnings)
from .results import (OutputFolder, PlotBuffer, Stats, TableWriter, WindowBuffer,
                      cycle_window, first_nonfinite_entry, write_json)
from .scenario import Scenario, load_scenario, robot_for, scenario_toml

__all__ = ["run", "RunResult", "MODE_SUFFIXES", "collectors", "merge_summary"]


@dataclass
class RunResult:
    """What a run produced: its folder, the summary written there and its warnings."""
    folder: Path
    summary: dict
    warnings: list = field(default_factory=list)
    samples: int = 0


class _ReachCollector:
    """Smallest reach margin per leg and foot-singular sample counts."""

    def __init__(self, robot: Robot):
        self.n_legs = len(robot.module_of_leg)
        self.margin = np.full(self.n_legs, np.inf)
        self.foot_singular = np.zeros(self.n_legs, int)

    def add(self, start, res, st):
        self.margin = np.minimum(self.margin, st["margin_min"])
        self.foot_singular += st["foot_singular"]

    def summary(self):
        worst = int(np.argmin(self.margin))
        return {
            "reach_margin_min_m": {f"leg{i + 1}": float(m) for i, m in enumerate(self.margin)},
            "smallest_reach_margin": {"leg": worst + 1, "margin_m": float(self.margin[worst])},
            "foot_singular_samples": {f"leg{i + 1}": int(c)
                                      for i, c in enumerate(self.foot_singular)},
        }


class _ActuatorCollector:
    """Per-actuator peaks and RMS (``results.Stats``)."""

    def __init__(self, modes, n_legs):
        self.stats = Stats(modes, n_legs)

    def add(self, start, res, st):
        self.stats.add(res, st)

    def summary(self):
        return {"actuators": self.stats.actuators()}


def merge_summary(summary: dict, part: dict) -> dict:
    """Merge a collector's summary into the run's: tables (dicts) that several collectors fill,
    such as ``feasibility``, are merged key by key; anything else is set."""
    for k, v in part.items():
        if isinstance(v, dict) and isinstance(summary.get(k), dict):
            merge_summary(summary[k], v)
        else:
            summary[k] = v
    return summary


def collectors(sc: Scenario, robot: Robot, plan, modes, plots=True) -> list:
    """The collectors of a run, in the order their summaries are merged; ``plots``: with what
    only the figures need (the torque–speed histograms)."""
    from .feasibility import FeasibilityCollector
    return [_ActuatorCollector(modes, robot.n_legs), _ReachCollector(robot),
            ActuatorRequirements(sc, robot, plan, modes, histograms=plots),
            FeasibilityCollector(sc, modes)]


def _flag(name, value):
    """A yes/no argument of :func:`run` as a bool: ``plots="no"`` drew the figures (any
    non-empty string is true; found by audit 7)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"expected True or False, got {type(value).__name__}",
                         file="octopod.run", key=name,
                         value=value if isinstance(value, (str, int, float)) else None)
    return bool(value)


def progress_function(progress, file="octopod.run"):
    """The ``progress`` argument of :func:`run` (and of :func:`~octopod.sweep.run_sweep`) as a
    function ``progress(text, done=False)``: None is silent; a callable of that signature is
    used as it is; a callable of one argument, ``progress(text)`` (``print``, ``log.info``,
    ``lambda text: ...``), is told the text alone (``done`` marks the last line of a stage,
    which such a function does not need; audit 7b: a TypeError deep in the run).  Anything
    else, or a callable that takes neither, is refused before any work (an
    :class:`~octopod.errors.InputError` naming what it takes)."""
    if progress is None:
        return lambda text, done=False: None
    want = "expected None or a function progress(text, done=False) or progress(text)"
    if not callable(progress):
        raise InputError(want, file=file, key="progress", value=type(progress).__name__)
    try:
        sig = inspect.signature(progress)
    except (TypeError, ValueError):
        # a callable whose signature Python cannot tell (a builtin's method: deque().append,
        # set().add): told the text alone, which every such one-argument function takes (audit
        # 8b: called with done=, a TypeError after the computation)
        return lambda text, done=False: progress(text)
    # ``done`` only where the function names it: a ``**kwargs`` catch-all (logging.Logger.info)
    # binds it, then fails on it (found by the review: a TypeError after the computation)
    named = sig.parameters.get("done")
    if named is not None and named.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                           inspect.Parameter.KEYWORD_ONLY):
        try:
            sig.bind("text", done=True)
        except TypeError:
            pass
        else:
            # (always given, so a ``done`` without a default works too)
            return lambda text, done=False: progress(text, done=done)
    try:
        sig.bind("text")
    except TypeError:
        pass
    else:
        return lambda text, done=False: progress(text)
    name = getattr(progress, "__qualname__", None) or type(progress).__name__
    raise InputError(f"{want}; this one takes {sig}", file=file, key="progress", value=name)


def _scenario(scenario, overrides, override_names):
    # the library's arguments checked like the command's (found by the audit: a dict or a
    # number here, or a list of overrides, were a TypeError or an AttributeError)
    if scenario is not None and not isinstance(scenario, (str, os.PathLike, Scenario)):
        raise InputError("expected a scenario file's path, a Scenario or None (the built-in "
                         "default)", file="octopod.run", key="scenario",
                         value=type(scenario).__name__)
    if overrides is not None and not (isinstance(overrides, dict)
                                      and all(isinstance(k, str) for k in overrides)):
        raise InputError('expected a dict of dotted scenario keys, e.g. {"gait.stride": 0.2}',
                         file="octopod.run", key="overrides", value=type(overrides).__name__)
    if override_names is not None and not (isinstance(override_names, dict) and all(
            isinstance(k, str) and isinstance(v, str) for k, v in override_names.items())):
        raise InputError('expected None or a dict of the names the errors give the overrides, '
                         'e.g. {"sampling.rate": "--rate"}', file="octopod.run",
                         key="override_names", value=type(override_names).__name__)
    if isinstance(scenario, Scenario):
        if overrides:
            # (audit 7: a bare ValueError)
            raise InputError("overrides apply to a scenario file, not to a loaded Scenario: "
                             "pass the file's path with the overrides, or load_scenario(path, "
                             "overrides=...) and pass that Scenario alone", file="octopod.run",
                             key="overrides", value=type(overrides).__name__)
        return scenario
    if override_names:                      # (the command line's names: --set KEY, --rate)
        return load_scenario(scenario, overrides, override_names)
    return load_scenario(scenario, overrides, {k: f'overrides["{k}"]' for k in overrides or {}},
                         override_source="octopod.run")


def run(scenario=None, *, out=None, fmt="csv", plots=True, jobs=None, overrides=None,
        override_names=None, progress=None, force=False, report=True) -> RunResult:
    """Run a scenario (a file, a :class:`~octopod.scenario.Scenario` or None for the built-in
    default) into ``out`` (default ``runs/<name>/``): results and reactions tables (``fmt`` "csv"
    or "parquet"), ``summary.json``, the resolved ``scenario.toml``, ``robot.toml`` and, with
    ``plots``, the figures.  ``overrides`` {"gait.stride": 0.2, ...}: dotted scenario keys set
    on top of the file (:func:`~octopod.scenario.load_scenario`; NumPy arrays and numbers are
    taken as the lists and numbers they hold).  ``progress(text, done=False)`` is told how far
    it is (``done``: the last line of a stage); a function of one argument, ``progress(text)``
    such as ``print``, is told the text alone (:func:`progress_function`).  An existing ``out`` is replaced only if it is an earlier run's folder
    and ``force`` is given (:class:`~octopod.results.OutputFolder`).  With ``report``, the
    interactive ``report.html`` (:mod:`octopod.report`) is built before the folder is committed,
    from its files and the results columns kept as computed (:class:`~octopod.report.ReportRows`;
    the same page as ``octopod report`` of the folder).
    Bad input raises :class:`~octopod.errors.InputError`; nothing is left behind on failure."""
    wall0 = time.perf_counter()
    if fmt not in ("csv", "parquet"):
        raise InputError('must be "csv" or "parquet"', file="octopod.run", key="fmt", value=fmt)
    plots, force, report = _flag("plots", plots), _flag("force", force), _flag("report", report)
    progress = progress_function(progress)
    cores = os.cpu_count() or 1
    if jobs is not None and (isinstance(jobs, (bool, np.bool_))
                             or not isinstance(jobs, numbers.Integral) or not 1 <= jobs <= cores):
        # as the command's --jobs: at most a worker per core (work bounded; found by the audit:
        # jobs=8 forked eight workers on two cores; a NumPy integer is one, a second audit)
        raise InputError(f"must be a whole number within 1 ... {cores} (the cores of this "
                         "machine)", file="octopod.run", key="jobs", value=jobs)
    jobs = None if jobs is None else int(jobs)
    sc = _scenario(scenario, overrides, override_names)
    robot = robot_for(sc)
    jobs = default_jobs() if jobs is None else jobs
    if out is not None and (not isinstance(out, (str, os.PathLike)) or str(out) == ""):
        raise InputError("expected a folder's path (or None for runs/<name>/)",
                         file="octopod.run", key="out",
                         value=out if isinstance(out, str) else type(out).__name__)
    if out is not None and has_control(os.fsdecode(out)):
        # as the command's --out and run_sweep's out (trust 11: a NUL ran the whole computation,
        # then was a ValueError at the commit; a newline made a folder "a\nb")
        raise InputError("must not contain control characters (a newline, a tab, NUL): give "
                         "a folder's path of one line", file="octopod.run", key="out", value=out)
    target = Path(out) if out is not None else Path("runs") / sc.name
    folder = OutputFolder(target, force=force)
    drawing = None                          # the figures being drawn (figures.FigureJob)
    writers = []                            # the results writers (stopped on a failure)
    preload = _Preload()                    # matplotlib imported while the workers compute
    try:
        progress("planning path and gait ...")
        plan = make_plan(sc, robot)
        n = len(plan.t)
        modes = MODE_SUFFIXES[sc.mode]
        layout = (robot.n_legs, robot.n_modules)

        def open_writers():
            # called once the workers compute the first chunks: the writers' set-up (their
            # schemas, ≈ 0.05 s) overlaps the computation (issue 12)
            writers.append(TableWriter(folder.path(f"results.{fmt}"),
                                       result_columns(sc.mode, *layout), fmt))
            writers.append(TableWriter(folder.path(f"reactions.{fmt}"),
                                       reaction_columns(sc.mode, robot.n_legs), fmt))
            if plots:                       # (the workers are forked by now)
                preload.start()
        gather = collectors(sc, robot, plan, modes, plots)
        # one gait cycle at full rate, for the zoomed figures (issue 11)
        window = cycle_window(sc, plan.gait)
        # the figures' columns, kept only for figures (issue 12: 0.013 s of the parent's CPU
        # per 1 kHz run without them)
        figure_bufs = (PlotBuffer(n), WindowBuffer(plan.t, *window)) if plots else ()
        if report:                          # the report's columns kept as computed (issue 12)
            from .report import ReportRows
            report_rows = ReportRows(n, result_columns(sc.mode, *layout), robot)
        stage = dict(plan.stage_seconds)
        warnings = sampling_warnings(plan)
        # the chunks' columns lent from the workers' slots for as long as the writers keep them
        # (the collectors and figure buffers keep copies of what they need; issue 12)
        hold = TableWriter.chunks_held(fmt, chunk_size(n))
        for start, stop, (res, reac, st, secs) in run_chunks(plan, jobs=jobs, hold=hold,
                                                             started=open_writers):
            results, reactions = writers
            w0 = time.perf_counter()
            results.write(res)
            reactions.write(reac)
            stage["results"] = stage.get("results", 0.0) + time.perf_counter() - w0
            for c in gather:
                c.add(start, res, st)
            for buf in figure_bufs:
                buf.add(start, res)
            if report:
                report_rows.add(start, res)
            warnings += st["warnings"]
            for k, v in secs.items():
                stage[k] = stage.get(k, 0.0) + v
            progress(f"kinematics and dynamics: {100 * stop / n:5.1f} % ({stop}/{n} samples)")
        progress(f"kinematics and dynamics: done ({n} samples)", done=True)
        # the writer threads end before the figure processes are forked (a fork while a
        # thread holds a lock could hang the child)
        results.flush()
        reactions.flush()
        results.close()
        reactions.close()
        if plots:                           # drawn in the background from here on (issue 12)
            progress("figures ...")
            preload.join()                  # (before the figure processes are forked)
            from .figures import start_figures
            plots_buf, cycle_buf = figure_bufs
            drawing = start_figures(dict(plots_buf.data(), mu=np.array([sc.friction])),
                                    plan.gait, modes, folder.path("figures"),
                                    jobs=jobs, cycle=cycle_buf.data(), window=window,
                                    title=f"{sc.name}, solver {sc.solver}",
                                    # the collectors' figures (torque–speed), theirs complete
                                    painters={name: paint for c in gather
                                              if hasattr(c, "figure_painters")
                                              for name, paint in c.figure_painters().items()})
        # what the writer threads spent beside the computation (issue 12)
        stage["results (writer threads)"] = results.seconds + reactions.seconds
        w0 = time.perf_counter()
        folder.path("scenario.toml").write_text(scenario_toml(sc))
        folder.path("robot.toml").write_text(robot.text)
        write_columns_csv(folder.path("columns.csv"),
                          {f"results.{fmt}": result_columns(sc.mode, *layout),
                           f"reactions.{fmt}": reaction_columns(sc.mode, robot.n_legs)})
        figures = []
        if plots:                           # the names now, the files when drawing is done
            figures = list(drawing.names)
        for c in gather:                    # collectors that write files of their own (their
            if hasattr(c, "finish"):        # figure_painters' figures: being drawn above)
                f0 = time.perf_counter()
                draws = plots and not hasattr(c, "figure_painters")
                figures = sorted(figures + (c.finish(folder.path(""), plots=draws) or []))
                if draws:                   # (else its files' time is the results')
                    stage["figures"] = stage.get("figures", 0.0) + time.perf_counter() - f0
        stage["results"] = stage.get("results", 0.0) + time.perf_counter() - w0 - \
            stage.get("figures", 0.0)
        figures, finished = sorted(figures), time.time()
        summary = {
            "octopod_version": __version__,
            "scenario": sc.name,
            "inputs": tomllib.loads(scenario_toml(sc)),
            "robot": {"name": robot.name, "file": robot.source, "total_mass_kg": robot.total_mass},
            "samples": n, "duration_s": sc.duration, "rate_hz": sc.rate,
            "figure_window_s": list(window),
            "gait_events": {f"leg{leg}": [{"lift_off_s": a, "touchdown_s": b} for a, b in ev]
                            for leg, ev in plan.gait.events().items()},
        }
        for c in gather:
            merge_summary(summary, c.summary())
        for c in gather:                    # the collectors' warnings (limits, feasibility)
            for name in ("warnings", "run_warnings"):
                if hasattr(c, name):
                    warnings += getattr(c, name)()
        summary.update({
            "warnings": warnings,
            "stage_seconds": {k: round(v, 4) for k, v in stage.items()},
            "stage_seconds_note": "stages computed chunk by chunk are summed over the worker "
                                  "processes; figures and results are wall time (the "
                                  "writer threads' overlap the computation)",
            "wall_seconds": round(time.perf_counter() - wall0, 4),
            "jobs": jobs,
            "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python "
                       f"{platform.python_version()}",
            "figures": figures,
        })
        bad = first_nonfinite_entry(summary)
        if bad is not None:
            # results finite, but a sum or product of them beyond a float (a robot of 1e300 kg:
            # its RMS torques), as the results' own check (pipeline._check_finite)
            raise InputError(f"the run's summary is not finite: {bad[0]} is {bad[1]}; the "
                             "numbers are too extreme for the model: check dynamics.gravity "
                             "and the robot's masses and inertias", file=sc.source,
                             key="dynamics.gravity")
        write_json(folder.path("summary.json"), summary)
        if report:
            progress("report ...")
            from .report import write_report
            # (an error names the final report.html and --out, not the temporary folder)
            write_report(folder.path("summary.json").parent,
                         final=folder.target / "report.html", gathered=report_rows)
            progress("report: report.html written", done=True)
        if drawing is not None:
            f0 = time.perf_counter()
            drawn, seconds = drawing.wait()
            # wall seconds from the start of the drawing to its end (or to the end of the
            # collectors' files, written here meanwhile), overlapping the above, and how long
            # the run waited for them after everything else
            summary["stage_seconds"]["figures"] = round(max(seconds, finished - drawing.t0), 4)
            summary["stage_seconds"]["figures_waited"] = round(time.perf_counter() - f0, 4)
            summary["stage_seconds_note"] += "; figures are drawn while the results are " \
                                             "closed, the summary and the report written"
            summary["wall_seconds"] = round(time.perf_counter() - wall0, 4)
            drawing = None
            write_json(folder.path("summary.json"), summary)
            progress(f"figures: {len(drawn)} written", done=True)
        folder.commit()
    except OSError as e:
        # a full disk or a folder removed under us: the target named, what was made removed
        preload.join()
        _abort(drawing, writers)
        folder.discard()
        raise InputError(f"cannot write the output folder ({e.strerror or e})",
                         file=str(folder.target), key="--out") from None
    except BaseException:
        preload.join()
        _abort(drawing, writers)
        folder.discard()
        raise
    return RunResult(folder=folder.target, summary=summary, warnings=warnings, samples=n)


class _Preload:
    """``octopod.figures`` (matplotlib: ≈ 0.3 s) imported on a thread of its own while the
    workers compute (:meth:`start`, once they are forked), instead of by the main thread after
    the computation, where the figure processes waited for it (issue 12).  :meth:`join` before
    anything else forks: a fork while a thread holds an import lock could hang the child.  An
    error of the import is left to the main thread's own import, which raises it."""

    def __init__(self):
        self.thread = None

    def start(self):
        self.thread = threading.Thread(target=self._import, name="octopod-import", daemon=True)
        self.thread.start()

    @staticmethod
    def _import():
        try:
            from . import figures  # noqa: F401
        except BaseException:                       # (raised again by the main thread's)
            pass

    def join(self):
        if self.thread is not None:
            self.thread.join()
            self.thread = None


def _abort(drawing, writers):
    """A failed run: the figure processes ended, the results writers stopped and closed."""
    if drawing is not None:
        drawing.cancel()
    for w in writers:
        w.abort()
