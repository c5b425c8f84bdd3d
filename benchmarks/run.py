"""Benchmark (issue 6): `octopod run` end to end at 1000 Hz with --format parquet, for runs of
10, 40 and 160 s (the 3 m / 40 s example's path scaled with the duration, so the robot walks at
the same speed). Wall time, and the peak memory of the whole process tree (the main process and
its workers: PSS sampled every 0.5 s, and a cheap upper bound every 50 ms). Prints JSON."""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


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


def measure(duration, rate, folder, jobs=None, plots=True):
    sc = Path(folder) / f"run-{duration:g}s.toml"
    length = 3.0 * duration / 40.0
    sc.write_text(f'name = "bench-{duration:g}s"\n[path]\ngamma = [0.0, {length}]\n'
                  f"duration = {duration}\n[sampling]\nrate = {rate}\n")
    cmd = [sys.executable, "-m", "octopod", "run", str(sc), "--format", "parquet",
           "--out", str(Path(folder) / f"out-{duration:g}")]
    cmd += [] if jobs is None else ["--jobs", str(jobs)]
    cmd += [] if plots else ["--no-plots"]
    peak, upper = 0, 0
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)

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
    summary = json.loads((Path(folder) / f"out-{duration:g}" / "summary.json").read_text())
    return {"duration_s": duration, "jobs": jobs, "plots": plots,
            "samples": summary["samples"], "wall_s": round(wall, 2),
            "peak_memory_MB": round(peak / 1024, 1),
            "peak_memory_upper_bound_MB": round(upper / 1024, 1),
            "stage_seconds": summary["stage_seconds"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--durations", type=float, nargs="+", default=[10.0, 40.0, 160.0])
    ap.add_argument("--jobs", type=int, nargs="+", default=[None],
                    help="worker counts to measure (default: the run's own default)")
    ap.add_argument("--no-plots", action="store_true", help="also measure each run without figures")
    args = ap.parse_args()
    plots = [True, False] if args.no_plots else [True]
    with tempfile.TemporaryDirectory() as folder:
        runs = [measure(d, args.rate, folder, j, p) for d in args.durations for j in args.jobs
                for p in plots]
    # ratios within this process (the machine may be shared: read these rather than seconds)
    wall = {(r["duration_s"], r["jobs"], r["plots"]): r["wall_s"] for r in runs}
    ratios = {f"{d:g}s plots={p}: jobs {a} / jobs {b}": round(wall[d, a, p] / wall[d, b, p], 2)
              for d in args.durations for p in plots for a in args.jobs for b in args.jobs
              if a is not None and b is not None and a > b}
    ratios.update({f"{d:g}s jobs={j}: with / without figures": round(wall[d, j, True]
                                                                      / wall[d, j, False], 2)
                   for d in args.durations for j in args.jobs if len(plots) == 2})
    print(json.dumps({"benchmark": "octopod run, --format parquet", "rate_hz": args.rate,
                      "runs": runs, "wall_ratios": ratios, "machine": f"{platform.machine()}, {os.cpu_count()} cores, load "
                                 f"{os.getloadavg()[0]:.1f}",
                      "python": platform.python_version()}, indent=1))


if __name__ == "__main__":
    main()
