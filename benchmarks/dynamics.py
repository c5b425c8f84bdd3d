"""Benchmark (issue 12): µs per sample of each stage of the run, in one process on the same
samples (the default scenario's first chunks), against one Pinocchio RNEA call on the equivalent
42-body tree (the tests' Pinocchio model) and, for the solve, against the dense thesis formula
x = Aᵀ(AAᵀ)⁻¹b by its fastest dense route (Cholesky of AAᵀ, single-threaded BLAS); the compiled
kernel against its NumPy twin. Prints JSON. The machine may be shared: the ratios, measured in the
same process on the same samples, are the numbers to read; each figure is the best of
``--repeat`` passes, in CPU time of this process."""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")      # single-threaded BLAS, before NumPy
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from octopod import dynamics as D  # noqa: E402
from octopod import kernels  # noqa: E402
from octopod.gait import feet_motion  # noqa: E402
from octopod.kinematics import leg_jets  # noqa: E402
from octopod.path import module_poses  # noqa: E402
from octopod.pipeline import CHUNK, chunk_system, make_plan  # noqa: E402
from octopod.scenario import load_scenario, robot_for  # noqa: E402
from timing import best_of  # noqa: E402  (benchmarks/timing.py)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=4, help="chunks of the default run (512 each)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--dense-samples", type=int, default=100)
    args = ap.parse_args()
    import pinocchio as pin
    from pinocchio_model import PinRobot

    sc = load_scenario()
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    spans = [(s, s + CHUNK) for s in range(0, args.chunks * CHUNK, CHUNK)]
    n = CHUNK * len(spans)
    per = {}
    stages = {"path and poses": np.inf, "gait and feet": np.inf, "joint kinematics": np.inf}
    chunks = []
    for _ in range(args.repeat):
        tot = dict.fromkeys(stages, 0.0)
        chunks = []
        for s0, s1 in spans:       # pipeline.chunk_kinematics, timed in CPU seconds
            t = plan.t[s0:s1]
            c0 = time.process_time()
            mp_ = module_poses(plan.curve, plan.timing, t, sc.height, robot.s1, robot.s2)
            c1 = time.process_time()
            feet, feet_d, feet_dd, contact = feet_motion(plan.gait, sc.gait, plan.surface, t)
            c2 = time.process_time()
            a = (mp_.poses, mp_.poses_d, mp_.poses_dd, feet, feet_d, feet_dd)
            kin = leg_jets(robot, *a, t=t, offset=s0)
            c3 = time.process_time()
            for k, dt in zip(stages, (c1 - c0, c2 - c1, c3 - c2)):
                tot[k] += dt
            chunks.append((t, a, contact, kin))
        stages = {k: min(stages[k], tot[k]) for k in stages}
    per.update({k: v / n * 1e6 for k, v in stages.items()})
    systems = []
    per["assembly (kernel)"] = best_of(args.repeat, lambda: systems.__setitem__(
        slice(None), [chunk_system(plan, *c) for c in chunks])) / n * 1e6

    def numpy_assembly():
        return [D.assemble(robot, *a, contact, gravity=sc.gravity, t=t, kin=kin, kernel=False)
                for t, a, contact, kin in chunks]
    per["assembly (NumPy twin)"] = best_of(args.repeat, numpy_assembly) / n * 1e6
    per["solve static+dynamic (kernel)"] = best_of(
        args.repeat, lambda: [D.solve(s, kernel=True) for s in systems]) / n * 1e6
    per["solve static+dynamic (NumPy twin)"] = best_of(
        args.repeat, lambda: [D.solve(s, kernel=False) for s in systems]) / n * 1e6
    x_kernel = np.concatenate([D.solve(s, kernel=True) for s in systems])
    x_numpy = np.concatenate([D.solve(s, kernel=False) for s in systems])
    scale = np.abs(x_numpy).max(axis=1, keepdims=True)

    # the dense thesis formula on the first samples: A and b built beforehand (not timed)
    m = args.dense_samples
    A, b = D.dense(systems[0].take(slice(0, m)))

    def thesis():
        out = np.empty((m, D.N_COLS, 2))
        for k in range(m):
            c = scipy.linalg.cho_factor(A[k] @ A[k].T, lower=True, check_finite=False)
            out[k] = A[k].T @ scipy.linalg.cho_solve(c, b[k], check_finite=False)
        return out
    t_dense = best_of(args.repeat, thesis) / m * 1e6
    x_dense = thesis()

    # one RNEA call of the equivalent tree per sample, on the same samples
    pinr = PinRobot(robot, sc.gravity)
    t, a, contact, kin = chunks[0]
    qj, _, (pc, Rc) = kin
    states = [pinr.state(k, pc, Rc, qj) for k in range(CHUNK)]
    model, data = pinr.model, pinr.data
    t_rnea = best_of(args.repeat, lambda: [pin.rnea(model, data, q, v, acc)
                                           for q, v, acc in states]) / CHUNK * 1e6

    dyn_kernel = per["assembly (kernel)"] + per["solve static+dynamic (kernel)"]
    dyn_numpy = per["assembly (NumPy twin)"] + per["solve static+dynamic (NumPy twin)"]
    print(json.dumps({
        "benchmark": "stages per sample, default scenario", "samples": n,
        "us_per_sample": {k: round(v, 2) for k, v in per.items()},
        "rnea_call_us": round(t_rnea, 2),
        "dynamics_us_per_sample": {"kernels": round(dyn_kernel, 2),
                                   "NumPy twins": round(dyn_numpy, 2)},
        "dynamics_in_rnea_calls": {"kernels": round(dyn_kernel / t_rnea, 2),
                                   "NumPy twins": round(dyn_numpy / t_rnea, 2)},
        "dense_thesis_formula_us": round(t_dense, 1),
        "solve_speedup_over_dense": {
            "kernel": round(t_dense / per["solve static+dynamic (kernel)"], 1),
            "NumPy twin": round(t_dense / per["solve static+dynamic (NumPy twin)"], 1)},
        "kernel_speedup_over_numpy": round(per["solve static+dynamic (NumPy twin)"]
                                           / per["solve static+dynamic (kernel)"], 2),
        "kernel_vs_numpy_max_abs_over_sample_max": float((np.abs(x_kernel - x_numpy)
                                                          / scale).max()),
        "dense_vs_kernel_max_abs_over_sample_max": float(
            (np.abs(x_dense - x_kernel[:m]) / scale[:m]).max()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, load "
                   f"{os.getloadavg()[0]:.1f}",
        "python": platform.python_version(), "numpy": np.__version__,
    }, indent=1))


if __name__ == "__main__":
    main()
