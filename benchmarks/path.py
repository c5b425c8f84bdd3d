"""Benchmark (issue 12): the run's stages "path and poses" (``path.module_poses``) and "gait and
feet" (``gait.feet_motion``), µs per sample, against the kept reference code paths
(``path.module_poses_reference``, ``gait.feet_motion_reference``: today's code before the fast
paths), in one process on the same samples: chunks of ``pipeline.MAX_CHUNK`` (2048) samples spread
over the run at 1000 Hz, for the default scenario and the curved paths and slopes of the tests.
Each figure is the best of ``--repeat`` passes, in CPU time of this process, the four code paths
interleaved (the machine may be shared: read the ratios).  Also the largest difference between
fast and reference, relative to each array's scale.  Prints JSON."""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")      # single-threaded BLAS, before NumPy
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from octopod import gait as G  # noqa: E402
from octopod import path as P  # noqa: E402
from octopod.pipeline import MAX_CHUNK  # noqa: E402
from octopod.scenario import load_scenario, plan_motion, robot_for, sample_times  # noqa: E402
from timing import best_of  # noqa: E402  (benchmarks/timing.py)

#: the curved paths and slopes of tests/ (test_path.py, helpers.waves, test_dynamics.py)
SCENARIOS = {
    "circle-tilted": 'f = "z - 0.2*x - 0.1*y"\n[path]\nx = "1.2*cos(gamma)"\n'
                     'y = "1.2*sin(gamma)"\ngamma = [0.0, 2.0]\nduration = 30.0\n',
    "waves": 'f = "z - 0.03*sin(2*x) * cos(1.5*y)"\n[path]\nx = "gamma"\n'
             'y = "0.3*sin(0.5*gamma)"\ngamma = [0.0, 2.5]\nduration = 30.0\n'
             '[gait]\ntiming = "time"\nperiod = 4.0\nswing_inclination = 0.3\n',
    "slope": 'f = "z - 0.15*x - 0.1*y"\n',
    "bumpy": 'f = "z - 0.004*sin(25*x)"\n[path]\ngamma = [0.0, 0.6]\nduration = 12.0\n',
}


def _worst(ref, fast):
    """Largest |fast − ref| relative to the reference array's scale (max |ref|)."""
    ref, fast = np.asarray(ref, float), np.asarray(fast, float)
    scale = np.abs(ref).max(initial=0.0)
    d = np.abs(fast - ref).max(initial=0.0)
    return 0.0 if d == 0 else float(d / scale)


def measure(name, sc, chunks, repeat):
    robot = robot_for(sc)
    surface, curve, timing, gait = plan_motion(sc, robot)
    t_all = sample_times(sc)
    starts = np.linspace(0, max(len(t_all) - MAX_CHUNK, 0), chunks).astype(int)
    ts = [t_all[s:s + MAX_CHUNK] for s in starts]
    n = sum(len(t) for t in ts)
    args = (sc.height, robot.s1, robot.s2)
    runs = {
        "path and poses, reference": lambda: [P.module_poses_reference(curve, timing, t, *args)
                                              for t in ts],
        "path and poses, fast": lambda: [P.module_poses(curve, timing, t, *args) for t in ts],
        "gait and feet, reference": lambda: [G.feet_motion_reference(gait, sc.gait, surface, t, [])
                                             for t in ts],
        "gait and feet, fast": lambda: [G.feet_motion(gait, sc.gait, surface, t, []) for t in ts],
    }
    us = dict.fromkeys(runs, np.inf)
    for _ in range(repeat):                 # interleaved, so that all see the same load
        for k, fn in runs.items():
            us[k] = min(us[k], best_of(1, fn) / n * 1e6)
    worst = 0.0
    for t in ts:
        a, b = P.module_poses_reference(curve, timing, t, *args), P.module_poses(curve, timing, t,
                                                                                    *args)
        for f in ("poses", "poses_d", "poses_dd", "gamma", "joint", "R"):
            worst = max(worst, _worst(getattr(a, f), getattr(b, f)))
        for x, y in zip(G.feet_motion_reference(gait, sc.gait, surface, t),
                        G.feet_motion(gait, sc.gait, surface, t)):
            worst = max(worst, _worst(x, y))
    out = {k: round(v, 3) for k, v in us.items()}
    out["ratio path and poses (reference / fast)"] = round(
        us["path and poses, reference"] / us["path and poses, fast"], 2)
    out["ratio gait and feet (reference / fast)"] = round(
        us["gait and feet, reference"] / us["gait and feet, fast"], 2)
    out["ratio both stages (reference / fast)"] = round(
        (us["path and poses, reference"] + us["gait and feet, reference"])
        / (us["path and poses, fast"] + us["gait and feet, fast"]), 2)
    out["max_difference_relative_to_scale"] = worst
    out["samples"] = n
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=4, help=f"chunks of {MAX_CHUNK} samples")
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--only-default", action="store_true")
    args = ap.parse_args()
    over = {"sampling.rate": args.rate}
    results = {"default": measure("default", load_scenario(overrides=over), args.chunks,
                                  args.repeat)}
    if not args.only_default:
        with tempfile.TemporaryDirectory() as tmp:
            for name, text in SCENARIOS.items():
                p = Path(tmp, f"{name}.toml")
                p.write_text(f'name = "{name}"\n[surface]\n{text}')
                results[name] = measure(name, load_scenario(p, overrides=over), args.chunks,
                                        args.repeat)
    print(json.dumps({
        "benchmark": "path and poses (module_poses), gait and feet (feet_motion): fast paths vs "
                     "their references, µs per sample (CPU)",
        "rate_hz": args.rate, "chunk": MAX_CHUNK, "chunks": args.chunks,
        "us_per_sample": results,
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpus": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
    }, indent=1))


if __name__ == "__main__":
    main()
