"""Benchmark (issue 15): per-sample cost of the feasibility measures and of the exact-cone solver
next to the minimum-norm dynamics they accompany, on the same chunk of samples of the default
scenario, in one process; and the same over whole default runs at 100 Hz and 1 kHz
(``whole_runs``), chunked as the run is. Prints JSON.

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/feasibility.py [--samples 512]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import time

import numpy as np

from octopod import dynamics as D
from octopod.constrained import solve_constrained
from octopod.pipeline import _feasibility, chunk_kinematics, chunk_system, make_plan
from octopod.scenario import load_scenario, robot_for


def _best(f, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _whole_run(sc, robot, repeat):
    """Assembly, min-norm solve and feasibility columns over every sample of the scenario's run,
    in the run's chunks (:func:`octopod.pipeline.chunk_size`: each chunk's warm starts begin
    cold, as in the run), best of ``repeat`` per chunk: µs per sample and the ratio."""
    from octopod import feasibility as F
    from octopod.pipeline import chunk_size
    plan = make_plan(sc, robot)
    n_all = len(plan.t)
    size = chunk_size(n_all)
    tot = {"assembly": 0.0, "min_norm_solve": 0.0, "feasibility_columns_both_modes": 0.0}
    routes = {}
    F._mu_sequence_stats = routes
    try:
        for s0 in range(0, n_all, size):
            t, st, contact, kin, _, _ = chunk_kinematics(plan, s0, min(s0 + size, n_all))
            t_asm, system = _best(lambda: chunk_system(plan, t, st, contact, kin), repeat)
            t_mn, x = _best(lambda: D.solve(system, t=t), repeat)
            t_feas, _ = _best(lambda: _feasibility(plan, st, kin, contact, x, "both"), repeat)
            for k, v in zip(tot, (t_asm, t_mn, t_feas)):
                tot[k] += v
    finally:
        F._mu_sequence_stats = None
    from octopod._feaskernel import HOW
    return {"samples": n_all, "chunk": size,
            "per_sample_us": {k: 1e6 * v / n_all for k, v in tot.items()},
            "feasibility_columns / (assembly + min_norm_solve)":
                tot["feasibility_columns_both_modes"] / (tot["assembly"] + tot["min_norm_solve"]),
            "mu_required_problems_by_route":          # (each pass counted the same problems)
                {HOW[k]: int(v) // repeat for k, v in sorted(routes.get("how", {}).items())}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--start", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--rates", default="100,1000",
                    help="whole default runs at these sampling rates (Hz), in chunks as the run's")
    args = ap.parse_args()
    sc = load_scenario()
    robot = robot_for(sc)
    whole = {f"{float(r):g} Hz": _whole_run(dataclasses.replace(sc, rate=float(r)), robot,
                                            args.repeat) for r in args.rates.split(",") if r}
    plan = make_plan(sc, robot)
    s0, s1 = args.start, args.start + args.samples
    t, st, contact, kin, _, _ = chunk_kinematics(plan, s0, s1)
    n = len(t)
    system = chunk_system(plan, t, st, contact, kin)
    normals = plan.surface.normal(st.feet)
    system_n = dataclasses.replace(system, normals=normals)
    t_asm, _ = _best(lambda: chunk_system(plan, t, st, contact, kin), args.repeat)
    t_mn, x = _best(lambda: D.solve(system, t=t), args.repeat)
    t_feas, cols = _best(lambda: _feasibility(plan, st, kin, contact, x, "both"), args.repeat)
    # the same columns with the NumPy twins (the fast path before the compiled kernels)
    from octopod import feasibility as F
    t_ref, cols_ref = _best(lambda: _feasibility(plan, st, kin, contact, x, "both", "numpy"), 1)
    # how the compiled kernel solved the problems of the chunk
    from octopod._feaskernel import HOW, ipm_iterations, iterations
    routes = {}
    orig_seq = F._mu_sequence_stats
    F._mu_sequence_stats = routes
    try:
        i0 = iterations() + (ipm_iterations(),)
        _feasibility(plan, st, kin, contact, x, "both")
        i1 = iterations() + (ipm_iterations(),)
    finally:
        F._mu_sequence_stats = orig_seq
    how = {HOW[k]: int(v) for k, v in routes.get("how", {}).items()}
    t_cone, (xc, bad) = _best(lambda: solve_constrained(system_n, mu=0.5, t=t,
                                                        on_infeasible="report"), args.repeat)
    need = np.maximum(cols["mu_required"], cols["mu_required_static"])
    out = {
        "benchmark": "feasibility (issue 15)",
        "samples": n, "first_sample": s0,
        "per_sample_us": {
            "assembly": 1e6 * t_asm / n,
            "min_norm_solve": 1e6 * t_mn / n,
            "feasibility_columns_both_modes": 1e6 * t_feas / n,
            "feasibility_columns_numpy_twins": 1e6 * t_ref / n,
            "exact_cone_solver_mu_0.5_both_modes": 1e6 * t_cone / n,
        },
        "ratios": {
            "feasibility_columns / min_norm_solve": t_feas / t_mn,
            "feasibility_columns / (assembly + min_norm_solve)": t_feas / (t_asm + t_mn),
            "feasibility_columns / (assembly + min_norm_solve), NumPy twins":
                t_ref / (t_asm + t_mn),
            "compiled speed-up (NumPy twins / compiled)": t_ref / t_feas,
            "exact_cone_solver / min_norm_solve": t_cone / t_mn,
        },
        "mu_required_max": float(need.max()),
        "mu_required_max_numpy_twin": float(np.maximum(cols_ref["mu_required"],
                                                       cols_ref["mu_required_static"]).max()),
        "mu_required_problems_by_route": how,
        "newton_iterations, barrier_newton_steps, dinkelbach_steps, ipm_iterations":
            [int(b - a) for a, b in zip(i0, i1)],
        "cone_solver_infeasible_problems": int(bad.sum()),
        "whole_runs": whole,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python "
                   f"{platform.python_version()}, numpy {np.__version__}",
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
