"""Benchmark (issue 5): the dense minimum-norm reference against the block-structured production
solver on the same samples of the default scenario, side by side in one process. Prints JSON."""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from octopod import dynamics as D
from octopod.scenario import build_motion, load_scenario, robot_for


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=2000)
    args = ap.parse_args()
    sc = load_scenario()
    robot = robot_for(sc)
    m = build_motion(sc, robot)
    idx = np.linspace(0, len(m.t) - 1, args.samples).round().astype(int)
    sel = [a[idx] for a in (m.poses, m.poses_d, m.poses_dd, m.feet, m.feet_d, m.feet_dd,
                            m.contact)]
    t0 = time.perf_counter()
    system = D.assemble(robot, *sel, gravity=sc.gravity)
    t_asm = time.perf_counter() - t0
    t0 = time.perf_counter()
    x = np.concatenate([D.solve(system.take(slice(i, i + 512)))
                        for i in range(0, len(idx), 512)])
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    xr, rcond = D.solve_reference(system)
    t_ref = time.perf_counter() - t0
    scale = np.abs(xr).max(axis=1, keepdims=True)
    big = np.abs(xr) > 1e-4 * scale
    print(json.dumps({
        "benchmark": "newton-euler min-norm solver", "scenario": sc.name,
        "samples": int(len(idx)), "rhs_per_sample": 2,
        "assemble_per_sample_ms": round(1e3 * t_asm / len(idx), 4),
        "reference_per_sample_ms": round(1e3 * t_ref / len(idx), 4),
        "production_per_sample_ms": round(1e3 * t_fast / len(idx), 4),
        "speedup": round(t_ref / t_fast, 1),
        "max_abs_difference": float(np.abs(x - xr).max()),
        "max_rel_difference": float((np.abs(x - xr)[big] / np.abs(xr)[big]).max()),
        "min_relative_singular_value": float(rcond.min()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "python": platform.python_version(), "numpy": np.__version__,
    }))


if __name__ == "__main__":
    main()
