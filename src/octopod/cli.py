"""The command line (``interfaces.md``, "Command line")::

    octopod run [SCENARIO.toml] [--out DIR] [--rate HZ] [--format csv|parquet] [--no-plots]
    octopod check SCENARIO.toml
    octopod init [FILE.toml]
    octopod system SCENARIO.toml --time T [--static] --out FILE.npz
    octopod sweep [SWEEP.toml] [--out DIR] [--scheduler ADDRESS] [--workers N] [--resume]
                  [--keep-runs] [--no-plots]

Bad input exits with status 2 and one message naming the file, the key and the reason, without a
traceback (``--debug`` shows one); any other failure exits 1.
"""

from __future__ import annotations

import os

# The work is many small batched linear-algebra problems in (up to) two worker processes: a
# threaded BLAS only adds contention (measured: 10-15 % slower runs on 2 cores). An explicit
# setting of the user's wins. This must happen before NumPy is imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from . import __version__  # noqa: E402
from . import dynamics as D  # noqa: E402
from .errors import InputError  # noqa: E402
from .pipeline import (chunk_kinematics, chunk_system, default_jobs, make_plan,  # noqa: E402
                       run_chunks, solve)
from .scenario import (default_scenario_path, load_scenario, naming_the_file,  # noqa: E402
                       robot_for)

__all__ = ["main"]


class Progress:
    """One self-overwriting line on a terminal; silent otherwise."""

    def __init__(self, enabled):
        self.enabled = enabled
        self.last = 0.0

    def __call__(self, text, done=False):
        if not self.enabled:
            return
        now = time.monotonic()
        if done or now - self.last > 0.2:
            self.last = now
            sys.stderr.write(f"\r\033[K{text}" + ("\n" if done else ""))
            sys.stderr.flush()


def _overrides(args):
    return {"sampling.rate": args.rate} if getattr(args, "rate", None) is not None else {}


def cmd_run(args, progress):
    from .runner import run
    wall0 = time.perf_counter()
    jobs = default_jobs() if args.jobs is None else args.jobs
    result = run(args.scenario, out=args.out, fmt=args.format, plots=not args.no_plots,
                 jobs=jobs, overrides=_overrides(args),
                 override_names={"sampling.rate": "--rate"}, progress=progress)
    for w in result.warnings:
        print(f"octopod: warning: {w}", file=sys.stderr)
    print(f"{result.summary['scenario']}: {result.samples} samples in "
          f"{time.perf_counter() - wall0:.2f} s -> {result.folder}")
    return 0


def cmd_check(args, progress):
    sc = load_scenario(args.scenario, _overrides(args), {"sampling.rate": "--rate"})
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    n = len(plan.t)
    margin = np.full(8, np.inf)
    warnings = []
    for _start, stop, (_res, _reac, st, _secs) in run_chunks(plan, jobs=args.jobs,
                                                             dynamics=False):
        margin = np.minimum(margin, st["margin_min"])
        warnings += st["warnings"]
        progress(f"checking reach: {100 * stop / n:5.1f} %")
    progress("checking reach: done", done=True)
    for w in warnings:
        print(f"octopod: warning: {w}", file=sys.stderr)
    worst = int(np.argmin(margin))
    print(f"{sc.source}: ok: {n} samples, {plan.gait.n_phases} gait phases; smallest reach "
          f"margin {margin[worst] * 1e3:.1f} mm (leg {worst + 1})")
    for i in range(8):
        print(f"  leg {i + 1}: smallest reach margin {margin[i] * 1e3:.1f} mm")
    return 0


def cmd_init(args, progress):
    target = Path(args.file)
    if target.exists() and not args.force:
        raise InputError("file exists (use --force to overwrite)", file=str(target))
    try:
        target.write_text(default_scenario_path().read_text())
    except OSError as e:
        raise InputError(f"cannot write ({e.strerror})", file=str(target)) from None
    print(f"wrote {target}: the default scenario, commented; run it with 'octopod run {target}'")
    return 0


def cmd_system(args, progress):
    sc = load_scenario(args.scenario)
    robot = robot_for(sc)
    if not np.isfinite(args.time) or not 0 <= args.time <= sc.duration:
        raise InputError(f"must be within [0, {sc.duration}] s (the scenario's duration)",
                         file="command line", key="--time", value=args.time)
    plan = make_plan(sc, robot)
    k = int(np.argmin(np.abs(plan.t - args.time)))
    with naming_the_file(sc):
        t, state, contact, kin, _, _ = chunk_kinematics(plan, k, k + 1)
        system = chunk_system(plan, t, state, contact, kin)
    A, b = D.dense(system)
    mode = 0 if args.static else 1
    x = solve(system, sc, t)[0, :, mode]
    out = Path(args.out)
    tmp = out.with_name(f".{out.name}.partial.npz")
    try:
        np.savez(tmp, A=A[0], b=b[0, :, mode], x=x, rows=np.array(D.row_labels(contact[0])),
                 cols=np.array(D.column_labels()), t=t[0], sample=k,
                 mode="static" if args.static else "dynamic")
        os.replace(tmp, out)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write ({e.strerror})", file=str(out), key="--out") from None
    print(f"{out}: Newton-Euler system at t = {t[0]:.4f} s (sample {k}), "
          f"{'static' if args.static else 'dynamic'}: A {A.shape[1]} x {A.shape[2]}, "
          f"residual {np.abs(A[0] @ x - b[0, :, mode]).max():.2e}")
    return 0


def cmd_sweep(args, progress):
    from .sweep import run_sweep, summary_lines
    result = run_sweep(args.sweep, out=args.out, scheduler=args.scheduler, workers=args.workers,
                       resume=args.resume, keep_runs=args.keep_runs, progress=progress,
                       figures=not args.no_plots)
    n = len(result.rows)
    print(f"{result.folder}: {n} designs ({result.ran} run, {result.skipped} from the journal, "
          f"{result.failed} failed) in {result.wall_s:.1f} s -> sweep.parquet, sweep.csv, "
          f"{len(result.figures)} figures")
    for line in summary_lines(result):
        print(line)
    return 0


def _rate(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def parser():
    ap = argparse.ArgumentParser(prog="octopod", description="Kinematics, trajectories and "
                                 "Newton-Euler dynamics of the eight-legged octopod robot.")
    ap.add_argument("--version", action="version", version=f"octopod {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", help="show a traceback on errors")
    common.add_argument("--jobs", type=int, default=None,
                        help="worker processes (default: up to 2, the cores of this machine)")
    r = sub.add_parser("run", parents=[common], help="run a scenario (default: the thesis' example)")
    r.add_argument("scenario", nargs="?", default=None)
    r.add_argument("--out", default=None, help="output folder (default: runs/<name>/)")
    r.add_argument("--rate", type=_rate, default=None, help="sampling rate [Hz]")
    r.add_argument("--format", choices=("csv", "parquet"), default="csv")
    r.add_argument("--no-plots", action="store_true")
    c = sub.add_parser("check", parents=[common], help="validate a scenario and its reachability")
    c.add_argument("scenario")
    c.add_argument("--rate", type=_rate, default=None)
    i = sub.add_parser("init", parents=[common], help="write the default scenario for editing")
    i.add_argument("file", nargs="?", default="scenario.toml")
    i.add_argument("--force", action="store_true")
    s = sub.add_parser("system", parents=[common], help="write the Newton-Euler system at a time")
    s.add_argument("scenario")
    s.add_argument("--time", type=_rate, required=True)
    s.add_argument("--static", action="store_true")
    s.add_argument("--out", required=True)
    w = sub.add_parser("sweep", parents=[common], help="run a design study on Dask (default: "
                       "swing inclination x stride)")
    w.add_argument("sweep", nargs="?", default=None, help="sweep file (default: the packaged "
                   "example)")
    w.add_argument("--out", default=None, help="sweep folder (default: runs/<name>/)")
    w.add_argument("--scheduler", default=None, help="address of a running Dask scheduler "
                   "(tcp://host:port); default: a local cluster")
    w.add_argument("--workers", type=int, default=None,
                   help="local cluster workers (default: the cores)")
    w.add_argument("--resume", action="store_true", help="skip the designs already in the "
                   "folder's journal")
    w.add_argument("--keep-runs", action="store_true", help="keep every design's run folder "
                   "under runs/")
    w.add_argument("--no-plots", action="store_true", help="no figures")
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    progress = Progress(sys.stderr.isatty())
    commands = {"run": cmd_run, "check": cmd_check, "init": cmd_init, "system": cmd_system,
                "sweep": cmd_sweep}
    try:
        return commands[args.command](args, progress)
    except InputError as e:
        if args.debug:
            traceback.print_exc()
        print(f"octopod: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("octopod: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - anything else is a bug: exit 1
        if args.debug:
            traceback.print_exc()
        print(f"octopod: internal error: {type(e).__name__}: {e} (run with --debug for a "
              "traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
