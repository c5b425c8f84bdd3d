"""Benchmark (issue 12): the joint kinematics stage of the run (``kinematics.leg_kinematics``: the
nine angles of every leg with exact rates and accelerations, reach margins, singularity checks,
unwrapping, module frames) by the compiled kernel (``octopod._kinkernel``) against its NumPy twin
(``kernel="numpy"``), µs per sample, in one process on the same samples: the default scenario at
1000 Hz, in the run's chunks (``pipeline.CHUNK``).  Each figure is the best of ``--repeat`` passes,
in CPU time of this process (the machine may be shared: read the ratio).  Also the largest
difference between the two, relative to each angle's scale.  Prints JSON."""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")      # single-threaded BLAS, before NumPy
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402

import numpy as np  # noqa: E402

from octopod import kinematics as K  # noqa: E402
from octopod.pipeline import CHUNK, make_plan  # noqa: E402
from octopod.scenario import load_scenario, motion_at, robot_for  # noqa: E402
from timing import best_of  # noqa: E402  (benchmarks/timing.py)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=8, help=f"chunks of the run ({CHUNK} samples)")
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    sc = load_scenario(overrides={"sampling.rate": args.rate})
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    planned = (plan.surface, plan.curve, plan.timing, plan.gait)
    chunks = []
    for s0 in range(0, min(args.chunks * CHUNK, len(plan.t)), CHUNK):
        t = plan.t[s0:s0 + CHUNK]
        mp, feet, feet_d, feet_dd, _, _ = motion_at(sc, robot, planned, t)
        chunks.append((s0, t, K.MotionState(mp.poses, mp.poses_d, mp.poses_dd,
                                            feet, feet_d, feet_dd)))
    n = sum(len(t) for _, t, _ in chunks)

    def stage(kernel):
        return [K.leg_kinematics(robot, st, t=t, offset=s0, kernel=kernel)
                for s0, t, st in chunks]

    runs = {"compiled": lambda: stage("compiled"), "numpy": lambda: stage("numpy"),
            "kernel call only": lambda: [K._ik_compiled(robot, *st) for _, _, st in chunks]}
    us = dict.fromkeys(runs, np.inf)
    for _ in range(args.repeat):            # interleaved, so that all see the same load
        for k, fn in runs.items():
            us[k] = min(us[k], best_of(1, fn) / n * 1e6)
    a, b = stage("compiled"), stage("numpy")
    worst = 0.0
    for ka, kb in zip(a, b):
        for k in K.ANGLES:
            for part in ("v", "d", "dd"):
                x, y = getattr(ka.angles[k], part), getattr(kb.angles[k], part)
                scale = np.abs(y).max(axis=0)
                d = np.abs(x - y).max(axis=0)
                worst = max(worst, float(np.max(d[d > 0] / scale[d > 0], initial=0.0)))
    print(json.dumps({
        "benchmark": "joint kinematics (leg_kinematics), compiled kernel vs NumPy twin",
        "scenario": sc.name, "rate_hz": args.rate, "samples": n, "chunk": CHUNK, "legs": 8,
        "us_per_sample": {"compiled": round(us["compiled"], 3),
                          "numpy": round(us["numpy"], 3),
                          "compiled kernel call only": round(us["kernel call only"], 3)},
        "ratio_numpy_over_compiled": round(us["numpy"] / us["compiled"], 2),
        "max_difference_relative_to_scale": worst,
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpus": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
    }, indent=1))


if __name__ == "__main__":
    main()
