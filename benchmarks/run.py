"""Benchmark (issue 6): `octopod run` end to end at 1000 Hz with --format parquet, for runs of
10, 40 and 160 s (the 3 m / 40 s example's path scaled with the duration, so the robot walks at
the same speed). Wall time, and the peak memory of the whole process tree (the main process and
its workers: PSS sampled every 0.5 s, and a cheap upper bound every 50 ms), the CPU seconds of
the process tree, the files' sizes and the run's stage_seconds. Several worker counts and source
trees (``--src before=/tmp/base/src after=src``) are measured interleaved in one process, so
that their ratios see the same machine load (issue 12). Prints JSON."""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


HERE = Path(__file__).resolve().parent
PAGE_KB = os.sysconf("SC_PAGE_SIZE") // 1024


def _tree(pid):
    todo, out = [pid], []
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except (FileNotFoundError, ProcessLookupError):
            pass
    return out


def tree_pss_kb(pid):
    """Proportional set size of a process and its descendants [kB]: resident memory with the
    pages the forked workers share with their parent counted once (/proc/<pid>/smaps_rollup;
    reading it stalls the process a little, so it is sampled rarely)."""
    total = 0
    for p in _tree(pid):
        try:
            with open(f"/proc/{p}/smaps_rollup") as f:
                total += sum(int(line.split()[1]) for line in f if line.startswith("Pss:"))
        except (FileNotFoundError, ProcessLookupError):
            pass
    return total


def tree_upper_kb(pid):
    """An upper bound of the same, cheap to read (/proc/<pid>/statm): every process's private
    resident pages (pages a worker shares copy-on-write with its parent counted in both) plus
    the largest file-backed part once."""
    private, shared = 0, 0
    for p in _tree(pid):
        try:
            with open(f"/proc/{p}/statm") as f:
                fields = [int(x) for x in f.read().split()]
        except (FileNotFoundError, ProcessLookupError):
            continue
        private += (fields[1] - fields[2]) * PAGE_KB
        shared = max(shared, fields[2] * PAGE_KB)
    return private + shared


def measure(duration, rate, folder, jobs=None, plots=True, src=None, feasibility=True,
            label=None, report=True):
    """One ``octopod run`` in a subprocess: wall, CPU seconds of the process tree, peak memory
    and the run's own ``stage_seconds``.  ``src``: the source tree to run (PYTHONPATH; default
    this checkout's); ``feasibility=False``: through benchmarks/without_feasibility.py."""
    sc = Path(folder) / f"run-{duration:g}s.toml"
    length = 3.0 * duration / 40.0
    sc.write_text(f'name = "bench-{duration:g}s"\n[path]\ngamma = [0.0, {length}]\n'
                  f"duration = {duration}\n[sampling]\nrate = {rate}\n")
    outdir = Path(tempfile.mkdtemp(dir=folder)) / "out"
    launcher = ["-m", "octopod"] if feasibility else [str(HERE / "without_feasibility.py")]
    cmd = [sys.executable, *launcher, "run", str(sc), "--format", "parquet", "--out", str(outdir)]
    cmd += [] if report else ["--no-report"]
    cmd += [] if jobs is None else ["--jobs", str(jobs)]
    cmd += [] if plots else ["--no-plots"]
    env = dict(os.environ, PYTHONPATH=str(Path(src or HERE.parent / "src").resolve()),
               OPENBLAS_NUM_THREADS="1")
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    peak, upper = 0, 0
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)

    def sample():
        nonlocal peak, upper
        k = 0
        while proc.poll() is None:
            upper = max(upper, tree_upper_kb(proc.pid))
            if k % 10 == 5:
                peak = max(peak, tree_pss_kb(proc.pid))
            k += 1
            time.sleep(0.05)

    th = threading.Thread(target=sample)
    th.start()
    out, err = proc.communicate()
    wall = time.perf_counter() - t0
    th.join()
    if proc.returncode != 0:
        raise SystemExit(f"run failed ({proc.returncode}): {err.decode()}")
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    summary = json.loads((outdir / "summary.json").read_text())
    sizes = {p.name: round(p.stat().st_size / 1e6, 1) for p in outdir.glob("*.parquet")}
    shutil.rmtree(outdir.parent)
    return {"label": label or "this checkout", "duration_s": duration, "jobs": jobs,
            "plots": plots, "feasibility": feasibility,
            "samples": summary["samples"], "wall_s": round(wall, 2),
            "cpu_s": round(cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime, 2),
            "user_s": round(cpu1.ru_utime - cpu0.ru_utime, 2),
            "sys_s": round(cpu1.ru_stime - cpu0.ru_stime, 2),
            "peak_memory_MB": round(peak / 1024, 1),
            "peak_memory_upper_bound_MB": round(upper / 1024, 1),
            "files_MB": sizes, "stage_seconds": summary["stage_seconds"]}


def _range(values):
    return [min(values), max(values)] if len(values) > 1 else values[0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--durations", type=float, nargs="+", default=[10.0, 40.0, 160.0])
    ap.add_argument("--jobs", type=int, nargs="+", default=[None],
                    help="worker counts to measure (default: the run's own default)")
    ap.add_argument("--no-plots", action="store_true", help="also measure each run without figures")
    ap.add_argument("--only-no-plots", action="store_true",
                    help="measure runs without figures only")
    ap.add_argument("--without-feasibility", action="store_true",
                    help="the feasibility columns replaced by zeros (benchmarks/"
                         "without_feasibility.py): the other stages alone")
    ap.add_argument("--src", nargs="+", default=None, metavar="LABEL=DIR",
                    help="source trees to compare (e.g. before=/tmp/base/src), run interleaved")
    ap.add_argument("--no-report", action="store_true", help="runs without report.html")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each configuration")
    args = ap.parse_args()
    plots = [False] if args.only_no_plots else [True, False] if args.no_plots else [True]
    srcs = [tuple(x.split("=", 1)) for x in args.src] if args.src else [(None, None)]
    configs = [(d, j, p, lab, src) for d in args.durations for j in args.jobs for p in plots
               for lab, src in srcs]
    runs, load0 = [], os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeat):            # interleaved: the same load for every config
            runs += [measure(d, args.rate, folder, j, p, src, not args.without_feasibility, lab,
                             not args.no_report) for d, j, p, lab, src in configs]
    # ratios within this process (the machine may be shared: read these rather than seconds)
    wall, cpu, user, sys_ = {}, {}, {}, {}
    for r in runs:
        key = (r["duration_s"], r["jobs"], r["plots"], r["label"])
        wall.setdefault(key, []).append(r["wall_s"])
        cpu.setdefault(key, []).append(r["cpu_s"])
        user.setdefault(key, []).append(r["user_s"])
        sys_.setdefault(key, []).append(r["sys_s"])
    best = {k: min(v) for k, v in wall.items()}
    labels = [lab or "this checkout" for lab, _ in srcs]
    ratios = {f"{d:g}s plots={p} {lab}: jobs {a} / jobs {b}":
              round(best[d, a, p, lab] / best[d, b, p, lab], 2)
              for d in args.durations for p in plots for lab in labels for a in args.jobs
              for b in args.jobs if a is not None and b is not None and a > b}
    ratios.update({f"{d:g}s jobs={j} {lab}: with / without figures":
                   round(best[d, j, True, lab] / best[d, j, False, lab], 2)
                   for d in args.durations for j in args.jobs for lab in labels
                   if len(plots) == 2})
    ratios.update({f"{d:g}s jobs={j} plots={p}: {a} / {b}":
                   round(best[d, j, p, a] / best[d, j, p, b], 2)
                   for d in args.durations for j in args.jobs for p in plots
                   for a in labels for b in labels if a < b})
    summary = {f"{k[3]} {k[0]:g}s jobs={k[1]} plots={k[2]}":
               {"wall_s": _range(v), "cpu_s": _range(cpu[k]), "user_s": _range(user[k]),
                "sys_s": _range(sys_[k])} for k, v in wall.items()}
    print(json.dumps({"benchmark": "octopod run, --format parquet"
                                   + (", --no-report" if args.no_report else ""),
                      "rate_hz": args.rate, "feasibility": not args.without_feasibility,
                      "summary": summary, "wall_ratios_of_best": ratios, "runs": runs,
                      "machine": f"{platform.machine()}, {os.cpu_count()} cores, load "
                                 f"{load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end",
                      "python": platform.python_version()}, indent=1))


if __name__ == "__main__":
    main()
