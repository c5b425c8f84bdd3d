"""Benchmark (issue 14): designs per minute of the packaged sweep example (swing inclination x
stride at 20 Hz, `octopod sweep` with no argument) on a dask LocalCluster of 1 worker and of
all cores (processes, one thread each), measured in this one process. The cluster's start-up is
timed apart; designs/min counts the sweep itself (validation, tasks, journal, table; no figures);
the workers' CPU seconds per design tell the cost apart from the load of other processes.
By default a subset (5 inclinations x the 6 strides = 30 designs) keeps it to a few minutes;
--full runs the whole example (13 x 6 = 78). Prints JSON."""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import tempfile
import time
import tomllib
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import tomli_w  # noqa: E402
from dask.distributed import Client, LocalCluster  # noqa: E402

from octopod.sweep import default_sweep_path, run_sweep  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--full", action="store_true", help="all 78 designs of the example")
    ap.add_argument("--inclinations", type=int, default=5, help="inclinations of the subset")
    args = ap.parse_args()
    data = tomllib.loads(default_sweep_path().read_text())
    if not args.full:
        data["parameter"][0]["range"][2] = args.inclinations
    cores = os.cpu_count() or 1
    out = {"benchmark": "sweep", "machine": f"{platform.machine()}, {cores} cores, Python "
           f"{platform.python_version()}", "load_average_at_start": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sweep.toml"
        path.write_text(tomli_w.dumps(data))
        for n in sorted({1, cores}):
            t0 = time.perf_counter()
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
            client = Client(cluster)
            start = time.perf_counter() - t0
            t0 = time.perf_counter()
            res = run_sweep(path, out=Path(tmp) / f"w{n}", client=client, figures=False)
            wall = time.perf_counter() - t0
            journal = (Path(tmp) / f"w{n}" / "journal.jsonl").read_text().splitlines()
            cpu = [json.loads(ln).get("cpu_s", 0.0) for ln in journal]
            client.close()
            cluster.close()
            out[f"workers_{n}"] = {
                "designs": len(res.rows), "failed": res.failed,
                "cluster_start_s": round(start, 2), "sweep_s": round(wall, 2),
                "designs_per_minute": round(60 * len(res.rows) / wall, 1),
                "median_design_wall_s": round(sorted(r["wall_s"] for r in res.rows)[
                    len(res.rows) // 2], 3),
                "median_design_cpu_s": round(sorted(cpu)[len(cpu) // 2], 3)}
    if cores > 1:
        out["speedup_all_cores_vs_1"] = round(
            out[f"workers_{cores}"]["designs_per_minute"] / out["workers_1"]["designs_per_minute"],
            2)
    out["load_average_at_end"] = os.getloadavg()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
