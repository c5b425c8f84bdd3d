"""Benchmark (issue 12): the main process's per-chunk costs in a run — the CPU seconds of the
main thread (``time.thread_time``) in each call ``runner.run``'s chunk loop makes per chunk:
``TableWriter.write`` (results and reactions, and the record batch of the blocks inside it),
``Stats.add`` (``runner._ActuatorCollector``), ``ActuatorRequirements.add``, ``PlotBuffer.add``
and ``WindowBuffer.add``.  The chunks are computed once, in this process, as the run computes
them (``pipeline.run_chunks`` with one job: ``compute_chunk``, then ``_unpack(_pack(...))``, the
``Columns`` the main process receives from a worker); then the code of a git revision
(``--before``, default ``main``: ``results.py`` and ``actuators.py`` loaded from it) and of the
working tree (after) consume the same chunks, alternated chunk by chunk, ``--repeat`` passes
(the best pass of each). It also checks that both give the same files (bytes), the same
summaries and the same figure buffers. Prints JSON.

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/main_process.py \
        [--rate 1000] [--scenario FILE] [--before main] [--repeat 3]
"""

from __future__ import annotations

import argparse
import filecmp
import json
import platform
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np
import pyarrow as pa

import octopod
from octopod import actuators as after_actuators
from octopod import results as after_results
from octopod.pipeline import (MODE_SUFFIXES, make_plan, reaction_columns, result_columns,
                              run_chunks)
from octopod.results import cycle_window
from octopod.scenario import load_scenario, robot_for

ROOT = Path(__file__).resolve().parent.parent


def module_at(rev: str, name: str):
    """``octopod.<name>`` as it is at git revision ``rev`` (its relative imports resolved in the
    installed package)."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:src/octopod/{name}.py"],
                         check=True, capture_output=True, text=True).stdout
    mod = types.ModuleType(f"octopod._before_{name}")
    mod.__package__ = "octopod"
    mod.__file__ = f"{rev}:src/octopod/{name}.py"
    sys.modules[mod.__name__] = mod
    exec(compile(src, mod.__file__, "exec"), mod.__dict__)
    return mod


class Consumer:
    """What runner.run's chunk loop calls per chunk, with one version's classes."""

    CALLS = ("write results", "write reactions", "batch results", "batch reactions",
             "Stats.add", "ActuatorRequirements.add", "PlotBuffer.add", "WindowBuffer.add")

    def __init__(self, R, A, sc, robot, plan, folder: Path, fmt):
        modes = MODE_SUFFIXES[sc.mode]
        layout = (robot.n_legs, robot.n_modules)
        self.folder = folder
        self.writers = [R.TableWriter(folder / f"results.{fmt}",
                                      result_columns(sc.mode, *layout), fmt),
                        R.TableWriter(folder / f"reactions.{fmt}",
                                      reaction_columns(sc.mode, robot.n_legs), fmt)]
        self.stats = R.Stats(modes, robot.n_legs)
        self.req = A.ActuatorRequirements(sc, robot, plan, modes)
        self.plots = R.PlotBuffer(len(plan.t))
        self.cycle = R.WindowBuffer(plan.t, *cycle_window(sc, plan.gait))
        self.seconds = {c: 0.0 for c in self.CALLS}

    def _time(self, name, fn, *args):
        t0 = time.thread_time()
        out = fn(*args)
        self.seconds[name] += time.thread_time() - t0
        return out

    @staticmethod
    def _batch(w, tab):
        n = len(tab["t"])
        if hasattr(w, "_batch_from_blocks"):
            return w._batch_from_blocks(tab.blocks, n)
        return pa.record_batch(w._from_blocks(tab.blocks, n), schema=w.schema)

    def add(self, start, res, reac, st):
        for w, tab, kind in ((self.writers[0], res, "results"), (self.writers[1], reac,
                                                                   "reactions")):
            # the record batch of the blocks alone, then the whole write (which makes it again)
            self._time(f"batch {kind}", self._batch, w, tab)
            self._time(f"write {kind}", w.write, tab)
        self._time("Stats.add", self.stats.add, res, st)
        self._time("ActuatorRequirements.add", self.req.add, start, res, st)
        self._time("PlotBuffer.add", self.plots.add, start, res)
        self._time("WindowBuffer.add", self.cycle.add, start, res)

    def close(self):
        for w in self.writers:
            w.close()
        return {"actuators": self.stats.actuators(), **self.req.summary()}


def _same_buffers(a, b):
    if a is None or b is None:
        return a is b
    return list(a) == list(b) and all(
        a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--scenario", default=None, help="a scenario file (default: the built-in)")
    ap.add_argument("--before", default="main", help="git revision of the code before")
    ap.add_argument("--format", default="parquet", choices=("parquet", "csv"))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    sc = load_scenario(args.scenario, {"sampling.rate": args.rate})
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    t0 = time.perf_counter()
    chunks = [(start, res, reac, st) for start, _, (res, reac, st, _) in
              run_chunks(plan, jobs=1)]
    compute = time.perf_counter() - t0
    versions = {"before": (module_at(args.before, "results"), module_at(args.before, "actuators")),
                "after": (after_results, after_actuators)}
    best = {v: None for v in versions}
    same = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeat):
            cons = {}
            for v, (R, A) in versions.items():
                d = Path(tmp) / f"{v}{rep}"
                d.mkdir()
                cons[v] = Consumer(R, A, sc, robot, plan, d, args.format)
            for start, res, reac, st in chunks:
                for v in (("before", "after") if rep % 2 == 0 else ("after", "before")):
                    cons[v].add(start, res, reac, st)
            summ = {v: c.close() for v, c in cons.items()}
            b, a = cons["before"], cons["after"]
            same = {
                "files": all(filecmp.cmp(b.folder / f, a.folder / f, shallow=False)
                             for f in (f"results.{args.format}", f"reactions.{args.format}")),
                "summary": json.dumps(summ["before"]) == json.dumps(summ["after"]),
                "plot_buffer": _same_buffers(b.plots.data(), a.plots.data()),
                "window_buffer": _same_buffers(b.cycle.data(), a.cycle.data()),
            }
            for v, c in cons.items():
                if best[v] is None or sum(c.seconds.values()) < sum(best[v].values()):
                    best[v] = dict(c.seconds)
    n_chunks = len(chunks)
    calls = {}
    for c in Consumer.CALLS:
        b, a = best["before"][c], best["after"][c]
        calls[c] = {"before_s_per_run": b, "after_s_per_run": a,
                    "before_ms_per_chunk": 1e3 * b / n_chunks,
                    "after_ms_per_chunk": 1e3 * a / n_chunks,
                    "ratio_before_over_after": b / a if a > 0 else None}
    main_calls = [c for c in Consumer.CALLS if not c.startswith("batch")]
    tb = sum(best["before"][c] for c in main_calls)
    ta = sum(best["after"][c] for c in main_calls)
    print(json.dumps({
        "benchmark": "main process per-chunk costs (main thread CPU seconds, time.thread_time)",
        "octopod": octopod.__version__, "python": platform.python_version(),
        "scenario": sc.name, "rate_hz": args.rate, "samples": len(plan.t),
        "chunks": n_chunks, "format": args.format, "before": args.before,
        "repeat": args.repeat, "compute_s": compute,
        "calls": calls,
        "total": {"calls": main_calls, "before_s_per_run": tb, "after_s_per_run": ta,
                  "ratio_before_over_after": tb / ta if ta > 0 else None},
        "identical": same,
    }, indent=2))


if __name__ == "__main__":
    main()
