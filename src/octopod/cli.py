"""The command line (``interfaces.md``, "Command line")::

    octopod run [SCENARIO.toml] [--out DIR] [--rate HZ] [--format csv|parquet] [--no-plots]
                [--no-report]
    octopod check SCENARIO.toml
    octopod init [FILE.toml | -]          (-: the scenario to standard output)
    octopod system SCENARIO.toml --time T [--static] --out FILE.npz
    octopod report RUN_DIR
    octopod sweep [SWEEP.toml] [--out DIR] [--scheduler ADDRESS] [--workers N] [--resume]
                  [--keep-runs] [--no-plots]

Bad input exits with status 2 and one message naming the file, the key and the reason, without a
traceback (``--debug`` shows one); any other failure exits 1.
"""

from __future__ import annotations

import math
import os

# The work is many small batched linear-algebra problems in (up to) two worker processes: a
# threaded BLAS only adds contention (measured: 10-15 % slower runs on 2 cores). An explicit
# setting of the user's wins. This must happen before NumPy is imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import select  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import tomllib  # noqa: E402
import warnings  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from . import __version__  # noqa: E402
from . import dynamics as D  # noqa: E402
from .errors import (SIGNALS, InputError, Interrupted, has_control,  # noqa: E402
                     one_line)
from .pipeline import (chunk_kinematics, chunk_system, default_jobs, make_plan,  # noqa: E402
                       run_chunks, solve)
from .scenario import (default_scenario_path, load_scenario, naming_the_file,  # noqa: E402
                       robot_for)

__all__ = ["main", "entry"]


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
    out = {"sampling.rate": args.rate} if getattr(args, "rate", None) is not None else {}
    sets = _sets(args)[0]
    # --rate HZ is --set sampling.rate=HZ: two different values are refused, not one silently
    # taken (audit 8: --rate 20 --set sampling.rate=50 ran at 50 Hz)
    # (a --set value that is no number is left to its own error, "expected a number"; NaN is
    # NaN's own error, not a conflict: trust 10)
    given = sets.get("sampling.rate")
    if out and isinstance(given, (int, float)) and not isinstance(given, bool) and \
            not _same_value("rate", float(given), out["sampling.rate"]):
        raise InputError(f"conflicts with --set sampling.rate={sets['sampling.rate']} (two "
                         "sampling rates): give one of them", file="command line",
                         key="--rate", value=args.rate)
    out.update(sets)
    return out


def _override_names(args):
    names = {"sampling.rate": "--rate"}
    names.update(_sets(args)[1])
    return names


def _sets(args):
    """The ``--set KEY=VALUE`` options: VALUE parsed as a TOML value (``0.2``, ``"time"``,
    ``[0, 3]``), else taken as a bare string; the last one of a key wins."""
    values, names = {}, {}
    for item in getattr(args, "set", None) or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not p for p in key.split(".")):
            raise InputError("expected KEY=VALUE with a dotted scenario key, e.g. "
                             "gait.stride=0.2", file="command line", key="--set", value=item)
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except ValueError as e:
            if "digits" in str(e) and not isinstance(e, tomllib.TOMLDecodeError):
                # (an integer of over 4300 digits, which Python will not convert: a number,
                # not the string "expected a number, got str" said it was; trust 11)
                digits = len(text.strip().lstrip("+-"))
                raise InputError(f"an integer of {digits} digits is out of the range of a "
                                 "float (at most about 1.8e308)", file="command line",
                                 key=f"--set {key}") from None
            value = text
        except RecursionError:
            value = text
        values[key], names[key] = value, f"--set {key}"
    return values, names


def _jobs(args):
    """--jobs: 1 ... the cores of this machine (issue 9)."""
    if args.jobs is None:
        return default_jobs()
    cores = os.cpu_count() or 1
    if not 1 <= args.jobs <= cores:
        raise InputError(f"must be within 1 ... {cores} (the cores of this machine)",
                         file="command line", key="--jobs", value=args.jobs)
    return args.jobs


def _no_empty_out(args):
    """--out "" is a mistake (an empty variable in a script), not the default folder; so is a
    control character in it (trust 10: a newline made a folder "a\\nb", whose path was printed
    over two lines), as in a scenario's name."""
    out = getattr(args, "out", None)
    if out == "":
        raise InputError("is empty: give a folder, or leave --out out for runs/<name>/",
                         file="command line", key="--out", value="")
    if isinstance(out, str) and has_control(out):
        raise InputError("contains a control character (a newline, a tab ...): give a path "
                         "without one", file="command line", key="--out", value=out)


def _utf8_out(args):
    """The folder a run (or a sweep's kept runs) is written in must have a UTF-8 path
    (:func:`octopod.results.utf8_path`), told before anything runs."""
    from .results import utf8_path
    utf8_path(args.out if args.out is not None else "runs", "--out")


def _write_problem(target: Path, e: OSError) -> str:
    """Why a file could not be written, and what to do (trust 10: "cannot write (No such file
    or directory)" for a folder that does not exist)."""
    import errno
    parent = target.parent
    if e.errno == errno.ENOENT and not parent.is_dir():
        return f"cannot write: its folder {parent} does not exist (make it, or give another path)"
    if e.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"cannot write ({e.strerror}): make room, or give another path"
    return f"cannot write ({e.strerror or e}): give another path"


def _usable_path(target: Path, key=None):
    """A path that the system can look up (absent is fine), else one line (trust 10: a name over
    255 bytes, or a path over 4096, was an internal error, exit 1)."""
    import errno
    try:
        os.lstat(target)
    except (FileNotFoundError, NotADirectoryError):
        pass
    except OSError as e:
        why = " (a name of at most 255 bytes, a path of at most 4095)" \
            if e.errno == errno.ENAMETOOLONG else ""
        raise InputError(f"cannot use this path ({e.strerror or e}{why}): give another",
                         file=str(target), key=key) from None


def _not_a_plain_file(target: Path) -> bool:
    """An existing path that is not a regular file nor a symbolic link: a device, a pipe, a
    socket (trust 10: init --force into a named pipe hung; system --force replaced one)."""
    import stat
    try:
        st = target.lstat()
    except OSError:
        return False
    return not (stat.S_ISREG(st.st_mode) or stat.S_ISLNK(st.st_mode) or stat.S_ISDIR(st.st_mode))


def cmd_run(args, progress):
    from .runner import run
    wall0 = time.perf_counter()
    _no_empty_out(args)
    _utf8_out(args)
    jobs = _jobs(args)
    result = run(args.scenario, out=args.out, fmt=args.format, plots=not args.no_plots,
                 jobs=jobs, overrides=_overrides(args),
                 override_names=_override_names(args), progress=progress, force=args.force,
                 report=not args.no_report)
    for w in result.warnings:
        print(f"octopod: warning: {w}", file=sys.stderr)
    print(f"{result.summary['scenario']}: {result.samples} samples in "
          f"{time.perf_counter() - wall0:.2f} s -> {result.folder}")
    from .actuators import format_table
    table = format_table(result.summary)
    if table:
        print(table)
    return 0


def _solver_notes(sc, summary) -> list:
    """What ``octopod check``'s static verdict (the exact cone, no least normal force) does not
    test of the scenario's constrained solver: the inscribed pyramid, which holds only μ/√2
    along its tangent axes, and ``dynamics.min_normal_force``."""
    if sc.solver not in ("friction", "torque"):
        return []
    notes = []
    need = _pyramid_short(sc, summary)
    if need is not None:
        # (also where the exact cone fails: the pyramid then needs up to √2 × more, found by a
        # second audit)
        sure = math.sqrt(2) * need
        notes.append(f"dynamics.cone = \"pyramid\" (inscribed) holds only mu/sqrt(2) = "
                     f"{sc.friction / math.sqrt(2):.4g} along its tangent axes: the friction "
                     f"check is for the exact cone (mu >= {need:.4g}); the run's {sc.solver} "
                     f"solver may find no distribution below dynamics.friction = {sure:.4g} "
                     f"(sqrt(2) x {need:.4g}): set dynamics.cone = \"exact\" or raise "
                     "dynamics.friction")
    if sc.min_normal_force > 0:
        notes.append(f"the static check does not test dynamics.min_normal_force = "
                     f"{sc.min_normal_force:g} N (the run's {sc.solver} solver does: every "
                     "stance foot must carry it at every sample)")
    return notes


def _pyramid_short(sc, summary):
    """The static μ the exact cone needs where the scenario's inscribed pyramid
    (``dynamics.cone = "pyramid"``) may hold too little of it (μ < √2 × that), else None."""
    need = summary.get("friction_needed", {}).get("static")
    if sc.cone == "pyramid" and isinstance(need, float) and sc.friction < math.sqrt(2) * need:
        return need
    return None


def cmd_check(args, progress):
    jobs = _jobs(args)
    sc = load_scenario(args.scenario, _overrides(args), _override_names(args))
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    n = len(plan.t)
    margin = np.full(robot.n_legs, np.inf)
    warnings = []
    from .feasibility import FeasibilityCollector, verdict_lines
    verdict = FeasibilityCollector(sc, ("_static",), existence=True)
    # the robot file's [limits], by the run's own collector (README "Actuator sizing"): the
    # angles and speeds exactly as the run (kinematic), the torques where check has the run's
    # (the "min-norm" solver's; found by audit 8: "ok" where the run failed its joint limits)
    from .actuators import ActuatorRequirements
    from .pipeline import check_torque_modes
    sizing = ActuatorRequirements(sc, robot, plan, check_torque_modes(plan),
                                  histograms=False) if robot.limits else None
    for _start, stop, (_res, _reac, st, _secs) in run_chunks(plan, jobs=jobs,
                                                             dynamics="static-feasibility"):
        margin = np.minimum(margin, st["margin_min"])
        warnings += st["warnings"]
        verdict.add(_start, _res, st)
        if sizing:
            sizing.add(_start, _res, st)
        progress(f"checking reach: {100 * stop / n:5.1f} %")
    progress("checking reach: done", done=True)
    summary = verdict.summary()
    feas = summary["feasibility"]
    limits = sizing.feasibility() if sizing else {}
    if sizing:
        warnings += sizing.warnings()
    # what the run warns of too, and what the static check leaves to the run's solver (found by
    # a new user's trial: "ok" at a rate that missed a foot's unreachable point, and for a
    # pyramid or a least normal force that the run's friction solver then refused)
    from .pipeline import sampling_warnings
    warnings = sampling_warnings(plan) + warnings + _solver_notes(sc, summary)
    for w in warnings:
        print(f"octopod: warning: {w}", file=sys.stderr)
    worst = int(np.argmin(margin))
    # (a check that does not apply, "pass" None, is neither: dynamics.gravity = 0's stability)
    every = {**feas, **limits}
    state = "ok" if all(c["pass"] is not False for c in every.values()) else \
        "infeasible (" + ", ".join(k for k, c in every.items() if c["pass"] is False) + ")"
    if state == "ok":
        # not a plain "ok" where a limit was left to the run's constrained solver (trust 9: "ok"
        # first, the "not tested" line further down)
        state += _untested(sc, sizing, summary)
    phases = plan.gait.n_phases
    print(f"{sc.source}: {state}: {n} samples, {phases} gait phase{'' if phases == 1 else 's'}; "
          f"smallest reach margin {margin[worst] * 1e3:.1f} mm (leg {worst + 1})")
    for i in range(robot.n_legs):
        print(f"  leg {i + 1}: smallest reach margin {margin[i] * 1e3:.1f} mm")
    print("static feasibility (min-norm static forces):")
    for line in verdict_lines(feas):
        print(f"  {line}")
    if sizing:
        for line in _limit_lines(sc, robot, sizing, limits):
            print(line)
    return 0


def _untested(sc, sizing, summary) -> str:
    """What ``octopod check``'s verdict "ok" leaves untested, in its words: the robot file's
    torque limits, ``dynamics.min_normal_force`` and an inscribed pyramid short of the friction
    the exact cone needs (:func:`_solver_notes`) under a constrained solver, e.g. ' (torque
    limits not tested: solver "friction")'; "" when check tested every limit."""
    constrained = sc.solver in ("friction", "torque")
    what = (["torque limits"] if sizing and sizing.untested else []) + \
        (["dynamics.min_normal_force"] if constrained and sc.min_normal_force > 0 else []) + \
        (['dynamics.cone = "pyramid"'] if constrained and _pyramid_short(sc, summary) is not None
         else [])
    return f" ({' and '.join(what)} not tested: solver \"{sc.solver}\")" if what else ""


def _limit_lines(sc, robot, sizing, limits) -> list:
    """``octopod check``'s lines of the robot file's limits: each table's verdict line and one
    per limit (``q6``, ``tau19.peak_torque`` ...), in the run's words; the torque limits check
    does not test said so."""
    from .actuators import limit_text
    from .feasibility import verdict_lines
    torques = {"": "the dynamic min-norm torques, as the run's",
               "_static": "the static min-norm torques, as the run's (dynamics.mode = "
                          "\"static\")"}.get(sizing.design) if robot.limits.actuators else None
    lines = [f"limits of the robot file {robot.source} (angles and speeds: as the run checks "
             "them" + (f"; torques: {torques}" if torques else "") + "):"]
    what = {"actuator_limits": ("limit_name", "demand / limit"),
            "joint_limits": ("angle", "rad beyond its range")}
    for name, c in limits.items():
        key, quantity = what[name]
        named = {**c, "quantity": f"{c[key]}: {quantity}"} if c.get(key) else c
        lines.append(f"  {verdict_lines({name: named})[0]}")
        for k, e in c["checks"].items():
            # (an RMS is a value over the run: no time, no first failure)
            when = " over the run" if e["time_s"] is None else f" at t = {e['time_s']:.3f} s"
            first = "" if e["first_failure_s"] is None else \
                f"; first failure at t = {e['first_failure_s']:.3f} s " \
                f"(leg {e['first_failure']['leg']})"
            lines.append(f"    {k}: {'pass' if e['pass'] else 'FAIL'}: worst "
                         f"{limit_text(e, e['unit'])}{when} (leg {e['leg']}){first}")
    if sizing.untested:
        lines.append(f"  actuator torque limits: not tested by check ({', '.join(sizing.untested)}"
                     f"): the {sc.solver} solver's torques come from its own optimization, "
                     "which check does not run; octopod run tests them")
    return lines


def cmd_init(args, progress):
    if args.file == "-":
        # "-" is standard output, as by convention (trust 9: a file named "-" was made):
        # octopod init - > x.toml.  The name line is left out, commented, so that the scenario
        # is named after the file it is saved as (runs/<stem>/), as init FILE names it
        import re
        text = re.sub(r'^name = "[^"\n]*"', "# name = \"...\"                # the run's name "
                      "(runs/<name>/); omitted: the file's stem",
                      default_scenario_path().read_text(), count=1, flags=re.M)
        if _STDOUT_CLOSED:
            raise InputError("standard output is closed: give a file name, or redirect it "
                             "(octopod init - > scenario.toml)", file="command line",
                             key="FILE", value="-")
        try:
            sys.stdout.write(text)
            sys.stdout.flush()
        except BrokenPipeError:
            raise                           # (main's: the reader went away)
        except OSError as e:
            # (a full disk behind the redirection: audit 9, an internal error)
            raise InputError(f"cannot write the scenario to standard output "
                             f"({e.strerror or e}): give a file name, or redirect it elsewhere",
                             file="command line", key="FILE", value="-") from None
        return 0
    if args.file == "":
        raise InputError("is empty: give a file name, e.g. my-scenario.toml (or leave FILE out "
                         "for scenario.toml)", file="command line", key="FILE", value="")
    if has_control(args.file):
        # (as --out: a newline made a file "a\\nb.toml", its name printed over two lines)
        raise InputError("contains a control character (a newline, a tab ...): give a name "
                         "without one", file="command line", key="FILE", value=args.file)
    target = Path(args.file)
    _usable_path(target)
    if target.is_symlink():
        # (a dangling link was written through: the file appeared at its target, elsewhere)
        raise InputError("is a symbolic link: init writes a plain file only; give the file's "
                         "own path", file=str(target))
    if target.is_dir():
        raise InputError("is a folder: give a file name, e.g. my-scenario.toml", file=str(target))
    if _not_a_plain_file(target):
        raise InputError("is not a regular file (a device, pipe or socket): init writes a plain "
                         "file; give another name", file=str(target))
    if target.exists() and not args.force:
        raise InputError("file exists (use --force to overwrite)", file=str(target))
    # the new scenario is named after its file, so that two scenarios made by init never share
    # runs/<name>/ (the default scenario itself is "straight-3m")
    import json
    import re
    text = re.sub(r'^name = "[^"\n]*"', lambda m: f"name = {json.dumps(target.stem)}",
                  default_scenario_path().read_text(), count=1, flags=re.M)
    # written beside it and renamed: a full disk leaves no half-written scenario (nor, with
    # --force, half of the file it replaces); the file rewritten in place, as before, where a
    # rename would not be the same file (review 10b): a hard link (its other names kept the old
    # text), or a folder init may not write into beside a file it may (then a failure leaves
    # the file cut, as any in-place write)
    import errno
    tmp = target.with_name(f".octopod-{os.getpid()}.partial.toml")

    def in_place():
        with open(target, "w", encoding="utf-8") as fh:
            fh.write(text)
    try:
        if target.exists() and os.stat(target).st_nlink > 1:
            in_place()
        else:
            try:
                tmp.write_text(text, encoding="utf-8")
            except OSError as e:
                if not (target.exists() and e.errno in (errno.EACCES, errno.EPERM)):
                    raise
                in_place()
            else:
                if target.exists():         # (--force: the replaced file's mode and owner)
                    import shutil
                    st = os.stat(target)
                    shutil.copymode(target, tmp)
                    with contextlib.suppress(OSError):
                        os.chown(tmp, st.st_uid, st.st_gid)
                os.replace(tmp, target)
    except OSError as e:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise InputError(_write_problem(target, e), file=str(target)) from None
    print(f"wrote {target}: the default scenario, commented; run it with 'octopod run {target}'")
    return 0


def cmd_system(args, progress):
    _no_empty_out(args)
    sc = load_scenario(args.scenario, _overrides(args), _override_names(args))
    out = Path(args.out)
    _usable_path(out, "--out")
    # (a folder first: "use --force" was the advice for ".", which --force then refused)
    if out.is_dir() and not out.is_symlink():
        raise InputError("is a folder, not a file: give a file name, e.g. system.npz",
                         file=str(out), key="--out")
    if _not_a_plain_file(out):
        raise InputError("is not a regular file (a device, pipe or socket): give a file name",
                         file=str(out), key="--out")
    if os.path.lexists(out) and not args.force:
        raise InputError("file exists (use --force to overwrite)", file=str(out), key="--out")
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
    x = solve(system, sc, t, offset=k)[0, :, mode]
    tmp = out.with_name(f".octopod-{os.getpid()}.partial.npz")
    try:
        np.savez(tmp, A=A[0], b=b[0, :, mode], x=x,
                 rows=np.array(D.row_labels(contact[0], robot.n_modules)),
                 cols=np.array(D.column_labels(robot.n_legs)), t=t[0], sample=k,
                 mode="static" if args.static else "dynamic")
        os.replace(tmp, out)
    except OSError as e:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise InputError(_write_problem(out, e), file=str(out), key="--out") from None
    print(f"{out}: Newton-Euler system at t = {t[0]:.4f} s (sample {k}), "
          f"{'static' if args.static else 'dynamic'}: A {A.shape[1]} x {A.shape[2]}, "
          f"residual {np.abs(A[0] @ x - b[0, :, mode]).max():.2e}")
    return 0


def cmd_report(args, progress):
    from .report import timed_report
    _usable_path(Path(args.run_dir))      # (a name too long: one line, review 10b)
    path, secs = timed_report(args.run_dir)
    print(f"{path}: {path.stat().st_size / 1e6:.1f} MB in {secs:.2f} s")
    return 0


def cmd_sweep(args, progress):
    from .sweep import run_sweep, summary_lines
    _no_empty_out(args)
    if args.keep_runs:
        _utf8_out(args)
    try:
        result = run_sweep(args.sweep, out=args.out, scheduler=args.scheduler,
                           workers=args.workers, resume=args.resume, keep_runs=args.keep_runs,
                           progress=progress, figures=not args.no_plots)
    except InputError as e:
        if e.file == "run_sweep" and e.key in ("workers", "scheduler"):
            # run_sweep names its arguments; here they are the command's options (trust 11:
            # the library's errors said "command line, key '--workers'")
            raise InputError(e.reason, file="command line", key=f"--{e.key}",
                             value=e.value) from None
        raise
    n = len(result.rows)
    print(f"{result.folder}: {n} design{'' if n == 1 else 's'} ({result.ran} run, "
          f"{result.skipped} from the journal, "
          f"{result.failed} failed) in {result.wall_s:.1f} s -> sweep.parquet, sweep.csv, "
          f"{len(result.figures)} figures")
    for line in summary_lines(result):
        print(line)
    for note in result.notes + ([result.no_figures] if result.no_figures else []):
        print(f"octopod: note: {note}", file=sys.stderr)
    if n and result.failed == n:
        # a sweep's designs may fail (out of reach...) and it still ends well; all of them
        # failing is worth a word (often one mistake shared by every design)
        first = next(r["error"] for r in result.rows if r["error"])
        print(f"octopod: warning: every design of the sweep failed; the first: {first}",
              file=sys.stderr)
    return 0


def _rate(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


class _Once(argparse.Action):
    """A single-valued option (``--rate``, ``--out``, ``--format``, ``--jobs`` ...): given again
    with another value it is refused (one line, exit 2: :func:`_refuse_repeats`), not the last
    one silently taken (trust 9: ``--rate 20 --rate 21`` ran at 21 Hz); the same value again is
    accepted (:func:`_same_value`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given", {})
        if self.dest in given and not _same_value(self.dest, given[self.dest], values):
            namespace.__dict__.setdefault("_repeats", []).append(
                (self.option_strings[-1], given[self.dest], values))
        given.setdefault(self.dest, values)
        setattr(namespace, self.dest, values)


def _same_value(dest, a, b) -> bool:
    """Whether two values of one single-valued option are the same (trust 10): a path (``--out``)
    compared as the command uses it, a ``pathlib.Path`` (``r``, ``r/``, ``./r``, ``r//`` are one
    folder; ``..`` and symbolic links are not resolved, so ``a/../r`` is another spelling); a
    number by value, NaN the same as NaN (``--rate nan --rate nan`` is then the rate's own
    error, not a repeat)."""
    if dest == "out" and isinstance(a, str) and isinstance(b, str):
        return a == b or (a != "" and b != "" and Path(a) == Path(b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _refuse_repeats(args):
    """The first single-valued option given twice with different values (:class:`_Once`)."""
    for option, first, again in getattr(args, "_repeats", None) or []:
        raise InputError(f"given twice with different values ({first!r}, then {again!r}): "
                         "give it once", file="command line", key=option, value=again)


class _Parser(argparse.ArgumentParser):
    """argparse's parser with its errors in one line, as every other bad input (``octopod:
    error: command line: ...``, exit 2), not its usage block and a second line (trust 10); a
    value argparse takes for an option (``--out -x``) is told to be written with ``=``."""

    def error(self, message):
        import re
        m = re.match(r"argument (--[\w-]+)(?:/\S+)?: expected one argument", message)
        if m and m.group(1) in _ARGV:
            i = _ARGV.index(m.group(1))
            value = _ARGV[i + 1] if i + 1 < len(_ARGV) else None
            # (not when the "value" is one of this command's options: the value is missing,
            # review 10b: "--rate --jobs 2" was told to write --rate=--jobs)
            taken = {o for a in self._actions for o in a.option_strings}
            for sub in (a for a in self._actions if isinstance(a, argparse._SubParsersAction)):
                taken |= {o for p in sub.choices.values() for a in p._actions
                          for o in a.option_strings}
            if value is not None and value.startswith("-") and value != "--" and \
                    value.split("=")[0] not in taken:
                message += (f" (a value that starts with '-' is written with '=': "
                            f"{m.group(1)}={value})")
        self.exit(2, f"octopod: error: command line: {message}; see '{self.prog} --help'\n")


#: the command line being parsed (for :meth:`_Parser.error`'s hint)
_ARGV: list = []


#: the options whose value is a number: a negative one that argparse does not take for a number
#: (``-1e3``, ``-inf``, ``-nan``, ``-1.``) was "expected one argument" (trust 10), now joined to
#: its option (``--rate=-1e3``) so that its own error is given (:func:`_numbers_joined`)
_NUMBER_OPTIONS = ("--rate", "--time", "--jobs", "--workers")


def _numbers_joined(argv) -> list:
    """``argv`` with ``--rate -1e3`` (a number option followed by a negative number) written as
    ``--rate=-1e3``; nothing after ``--`` is changed."""
    out, rest = [], list(argv)
    while rest:
        a = rest.pop(0)
        if a == "--":
            return out + [a] + rest
        if a in _NUMBER_OPTIONS and rest and rest[0].startswith("-"):
            try:
                float(rest[0])
            except ValueError:
                pass
            else:
                a = f"{a}={rest.pop(0)}"
        out.append(a)
    return out


def parser():
    ap = _Parser(prog="octopod", description="Kinematics, trajectories and "
                                 "Newton-Euler dynamics of the eight-legged octopod robot.")
    ap.add_argument("--version", action="version", version=f"octopod {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", help="show a traceback on errors")
    # (only where there are worker processes: run and check)
    jobs = argparse.ArgumentParser(add_help=False)
    jobs.add_argument("--jobs", type=int, default=None, action=_Once,
                      help="worker processes, 1 ... the cores of this machine (default: up "
                           "to 2)")
    sets = argparse.ArgumentParser(add_help=False)
    sets.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                      help="set a scenario key, e.g. --set gait.stride=0.2 (a TOML value; "
                           "repeatable)")
    r = sub.add_parser("run", parents=[common, jobs, sets],
                       help="run a scenario (default: the thesis' example)")
    r.add_argument("scenario", nargs="?", default=None)
    r.add_argument("--out", default=None, action=_Once,
                   help="output folder (default: runs/<name>/)")
    r.add_argument("--rate", type=_rate, default=None, action=_Once,
                   help="sampling rate [Hz] (--set sampling.rate=HZ; both with different "
                   "rates: exit 2)")
    r.add_argument("--format", choices=("csv", "parquet"), default="csv", action=_Once)
    r.add_argument("--no-plots", action="store_true")
    r.add_argument("--no-report", action="store_true", help="do not write report.html")
    r.add_argument("--force", action="store_true",
                   help="replace an earlier run's folder at --out")
    c = sub.add_parser("check", parents=[common, jobs, sets],
                       help="validate a scenario: reachability, static feasibility and "
                       "the robot file's limits")
    c.add_argument("scenario")
    c.add_argument("--rate", type=_rate, default=None, action=_Once,
                   help="sampling rate [Hz] (as run's)")
    i = sub.add_parser("init", parents=[common], help="write the default scenario for editing")
    i.add_argument("file", nargs="?", default="scenario.toml")
    i.add_argument("--force", action="store_true", help="replace an existing file")
    s = sub.add_parser("system", parents=[common, sets],
                       help="write the Newton-Euler system at a time")
    s.add_argument("scenario")
    s.add_argument("--time", type=_rate, required=True, action=_Once)
    s.add_argument("--static", action="store_true")
    s.add_argument("--out", required=True, action=_Once)
    s.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    rp = sub.add_parser("report", parents=[common],
                        help="(re)build report.html, the interactive report, of a run folder")
    rp.add_argument("run_dir")
    w = sub.add_parser("sweep", parents=[common], help="run a design study on Dask (default: "
                       "swing inclination x stride)")
    w.add_argument("sweep", nargs="?", default=None, help="sweep file (default: the packaged "
                   "example)")
    w.add_argument("--out", default=None, action=_Once,
                   help="sweep folder (default: runs/<name>/)")
    w.add_argument("--scheduler", default=None, action=_Once,
                   help="address of a running Dask scheduler "
                   "(tcp://host:port); default: a local cluster")
    w.add_argument("--workers", type=int, default=None, action=_Once,
                   help="local cluster workers, 1 ... the cores (default: the cores; not "
                        "with --scheduler)")
    w.add_argument("--resume", action="store_true", help="skip the designs already in the "
                   "folder's journal")
    w.add_argument("--keep-runs", action="store_true", help="keep every design's run folder "
                   "under runs/")
    w.add_argument("--no-plots", action="store_true", help="no figures")
    ap.commands = {"run": r, "check": c, "init": i, "system": s, "report": rp, "sweep": w}
    return ap


def _on_signal(signum, frame):
    # SIGTERM and SIGHUP once: a second must not interrupt the cleanup; Ctrl-C each time, as
    # Python's own handler (a Ctrl-C lost where CPython drops exceptions, a finalizer, must not
    # make the next ones ignored)
    if SIGNALS and signum != signal.SIGINT:
        return
    SIGNALS.append(signum)      # (seen after a fork that lost it: errors.raise_lost_interrupt)
    raise Interrupted(signum)


@contextlib.contextmanager
def _signals_and_warnings():
    """While a command runs: SIGTERM and SIGHUP interrupt it like Ctrl-C (workers ended, the
    partial folder removed), Ctrl-C too through the same handler (which notes the signal, so
    that an interruption lost in a fork is raised after it: :func:`errors.raise_lost_interrupt`),
    and numerical warnings stay off the terminal (the results are checked for non-finite values
    instead).  Restored afterwards."""
    old = {}
    SIGNALS.clear()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            # a signal ignored by whoever started the command stays ignored (`nohup octopod
            # run ...` ignores SIGHUP, a shell's background job SIGINT)
            if signal.getsignal(sig) != signal.SIG_IGN:
                old[sig] = signal.signal(sig, _on_signal)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _stdout_gone() -> bool:
    """Whether stdout is a pipe (or socket) whose reader has closed it: ``poll`` reports an
    error or a hang-up on its write end."""
    try:
        p = select.poll()
        p.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in p.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


class _StdoutError(OSError):
    """Standard output could not be written (not a reader gone: that is BrokenPipeError)."""


class _Stdout:
    """``sys.stdout`` while a command runs: a write or flush that fails is :class:`_StdoutError`,
    told apart from the command's own OSErrors (a bug's, exit 1); everything else is the
    stream's own."""

    def __init__(self, stream):
        self._stream = stream

    def _call(self, name, *a):
        try:
            return getattr(self._stream, name)(*a)
        except BrokenPipeError:
            raise
        except OSError as e:
            raise _StdoutError(e.errno, e.strerror or str(e)) from None

    def write(self, text):
        return self._call("write", text)

    def flush(self):
        return self._call("flush")

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _stdout_to_devnull():
    """The null device over standard output's descriptor, so that nothing more is written to
    it (a reader gone, a full disk behind it)."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, sys.stdout.fileno())
        finally:
            os.close(devnull)


def _stdout_unwritable(e: OSError) -> int:
    """Standard output could not be written at the command's end (a full disk behind its
    redirection, ``> /dev/full``): the work is done (every command writes its standard output
    only after it), its lines lost; one line and status 2, not an internal error (trust 10)."""
    _stdout_to_devnull()
    print(f"octopod: error: cannot write to standard output ({e.strerror or e}): its lines "
          "are lost, though the command completed (any files it writes are complete); make "
          "room, or redirect it elsewhere", file=sys.stderr)
    return 2


#: standard output was closed when the command started (``>&-``; audit 9)
_STDOUT_CLOSED = False


def _closed_streams():
    """A closed standard output or error (``>&-``, ``2>&-``: Python's ``sys.stdout`` is None)
    becomes the null device, so that what a command prints is dropped instead of failing
    (audit 9: a traceback and status 1 after a correct one-line error); ``init -`` refuses a
    closed standard output (:data:`_STDOUT_CLOSED`)."""
    global _STDOUT_CLOSED
    for name in ("stdout", "stderr"):
        if getattr(sys, name) is None:
            setattr(sys, name, open(os.devnull, "w"))
            if name == "stdout":
                _STDOUT_CLOSED = True


def main(argv=None) -> int:
    _closed_streams()
    try:
        ap = parser()
        _ARGV[:] = _numbers_joined(sys.argv[1:] if argv is None else argv)
        args, extra = ap.parse_known_args(_ARGV)
        if extra:       # (named by the command's own parser: its --help lists its options)
            ap.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as e:
        # --help, --version, or a usage error (one line, printed: _Parser.error): a status
        # returned, as every other command's (main's callers get a status, not an exception)
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    except KeyboardInterrupt:
        print("octopod: interrupted", file=sys.stderr)
        return 128 + signal.SIGINT
    progress = Progress(sys.stderr.isatty())
    commands = {"run": cmd_run, "check": cmd_check, "init": cmd_init, "system": cmd_system,
                "report": cmd_report, "sweep": cmd_sweep}
    code = None
    # a path in another encoding than UTF-8 (its bytes held as surrogates) printed as its bytes,
    # as ls prints it (trust 10: under a strict UTF-8 locale, init's "wrote <file>" was an
    # internal error, UnicodeEncodeError, after the file was written)
    errors = getattr(sys.stdout, "errors", None)
    with contextlib.suppress(AttributeError, ValueError, OSError):
        sys.stdout.reconfigure(errors="surrogateescape")
    real_stdout, sys.stdout = sys.stdout, _Stdout(sys.stdout)
    try:
        _refuse_repeats(args)
        with _signals_and_warnings():
            code = commands[args.command](args, progress)
        # flushed here, where a reader that went away is caught below, not at the interpreter's
        # shutdown (a traceback-like "Exception ignored" and status 120)
        sys.stdout.flush()
        return code
    except BrokenPipeError as e:
        if not _stdout_gone():              # (a worker's pipe, not stdout: a bug)
            return _internal_error(e, args)
        # stdout closed by its reader (octopod run | head -1): Python's recipe (signal module,
        # "Note on SIGPIPE"): devnull over stdout, so that nothing more is written to the pipe,
        # and end quietly.  The status is the command's own, 0: every command writes its
        # stdout only after its work is done (a run's folder, a sweep's table and figures are
        # complete and committed; check's verdict is made), so the work did not fail, only
        # the reader left early (audit 7b: a completed run exited 1)
        _stdout_to_devnull()
        return 0 if code is None else code
    except _StdoutError as e:
        return _stdout_unwritable(e)
    except InputError as e:
        if args.debug:
            traceback.print_exc()
        print(f"octopod: error: {one_line(str(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print("octopod: interrupted", file=sys.stderr)
        return 128 + (e.args[0] if isinstance(e, Interrupted) else signal.SIGINT)
    except Exception as e:  # noqa: BLE001 - anything else is a bug: exit 1
        return _internal_error(e, args)
    finally:
        sys.stdout = real_stdout
        if errors is not None:
            with contextlib.suppress(AttributeError, ValueError, OSError):
                sys.stdout.reconfigure(errors=errors)


def _internal_error(e, args) -> int:
    """A bug: one line (``--debug``: the traceback too), exit status 1."""
    if args.debug:
        traceback.print_exception(e)
    print(f"octopod: internal error: {type(e).__name__}: {one_line(str(e))} (run with "
          "--debug for a "
          "traceback)", file=sys.stderr)
    return 1


def entry():
    """The ``octopod`` command (and ``python -m octopod``): :func:`main`, whose exit status is the
    process's.  After an interruption (status 128 + the signal) or an error (status 1 or 2) the
    command has already done its cleanup (a run: its workers ended, its partial folder removed;
    a sweep: its Dask cluster closed, its journal kept for ``--resume``): the process then exits
    at once, without the interpreter's shutdown, which waits for the pools' helper threads (on a
    loaded machine a run had printed "interrupted" and was still alive 20 s later, a test's
    timeout; a run whose disk filled printed its one line and was still alive 600 s later, once
    in a suite run on a loaded machine)."""
    code = main()
    if code != 0:
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except (OSError, ValueError, AttributeError):   # (None: closed, audit 9)
                pass
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
