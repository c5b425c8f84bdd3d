"""The run: scenario → path and poses → gait and feet → joint kinematics → dynamics → results.

The gait is planned once for the whole run; everything else is computed chunk by chunk over the
samples (in worker processes when there is more than one core), so memory stays nearly flat with
the run's length.  Chunks come back in order and are written as they arrive.
"""

from __future__ import annotations

import ctypes
import functools
import math
import mmap
import multiprocessing as mp
import os
import re
import time
import weakref
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from . import dynamics as D
from .errors import SIGNALS, InputError, ReachError, raise_lost_interrupt, reach_hint
from .kinematics import ANGLES, FOOT_SINGULAR_COS, MotionState, leg_kinematics
from .limits import first_nonfinite, first_nonfinite_blocks
from .model import LEG_COUNT, MODULE_COUNT, Robot
from .scenario import Scenario, motion_at, naming_the_file, plan_motion, sample_times

__all__ = ["Plan", "make_plan", "compute_chunk", "run_chunks", "result_columns",
           "reaction_columns", "POSE_NAMES", "CHUNK", "MAX_CHUNK", "chunk_size", "ANGLE_COLUMNS"]

#: the fewest samples per chunk (and the chunk of runs too short to share out)
CHUNK = 512
#: the most samples per chunk: the per-chunk set-up of path, gait and the writer (≈ 10 ms, the
#: same for 512 samples as for 2048) amortized, memory still bounded (≈ 19 MB of results per
#: chunk; 4096 measured 5 % less CPU but 20–35 % more memory; issue 12)
MAX_CHUNK = 2048
POSE_NAMES = ("x", "y", "z", "psi", "theta", "phi")
ACTUATORS = ("tau2", "tau6", "tau19")


def result_columns(mode: str, n_legs=LEG_COUNT, n_modules=MODULE_COUNT):
    """The results columns of interfaces.md, in order, for a dynamics mode."""
    legs, mods = range(1, n_legs + 1), range(1, n_modules + 1)
    cols = ["t"]
    for suffix in ("", "_d", "_dd"):
        cols += [f"m{j}_{p}{suffix}" for j in mods for p in POSE_NAMES]
    for i in legs:
        for k in ANGLES:
            cols += [f"leg{i}_{k}", f"leg{i}_{k}_d", f"leg{i}_{k}_dd"]
    for i in legs:
        for suffix in ("", "_d", "_dd"):
            cols += [f"leg{i}_foot_{c}{suffix}" for c in "xyz"]
    cols += [f"leg{i}_contact" for i in legs]
    cols += [f"leg{i}_reach_margin" for i in legs]
    dyn = [f"leg{i}_{a}" for i in legs for a in ACTUATORS]
    dyn += [f"leg{i}_grf_{c}" for i in legs for c in "xyz"]
    dyn += [f"sph_f{c}" for c in "xyz"]
    if mode in ("dynamic", "both"):
        cols += dyn
    if mode in ("static", "both"):
        cols += [f"{c}_static" for c in dyn]
    cols += _feasibility_columns(mode, n_legs)
    return cols


def _feasibility_columns(mode, n_legs=LEG_COUNT):
    """The feasibility columns of issue 15 (:mod:`octopod.feasibility`) and the flags of the
    samples a constrained solver found infeasible (``dynamics.on_infeasible = "report"``)."""
    from .feasibility import feasibility_column_names
    flags = {"dynamic": ["infeasible"], "static": ["infeasible_static"],
             "both": ["infeasible", "infeasible_static"]}[mode]
    return feasibility_column_names(mode, n_legs) + flags


def reaction_columns(mode: str, n_legs=LEG_COUNT):
    base = [f"leg{i}_{j}_{c}" for i in range(1, n_legs + 1) for j in D.JOINTS
            for c in D.COMPONENTS]
    cols = ["t"]
    if mode in ("dynamic", "both"):
        cols += base
    if mode in ("static", "both"):
        cols += [f"{c}_static" for c in base]
    return cols


@dataclass
class Plan:
    """Everything a chunk needs: the scenario, robot, geometry, gait and sample times."""
    scenario: Scenario
    robot: Robot
    surface: object
    curve: object
    timing: object
    gait: object
    t: np.ndarray
    stage_seconds: dict = field(default_factory=dict)


def make_plan(sc: Scenario, robot: Robot) -> Plan:
    """The run's plan (:func:`octopod.scenario.plan_motion`, as :func:`build_motion` makes it)."""
    secs = {}
    surface, curve, timing, gait = plan_motion(sc, robot, secs)
    return Plan(sc, robot, surface, curve, timing, gait, sample_times(sc), secs)


#: fewer samples than this inside a swing is warned about (its peaks fall between samples)
MIN_SWING_SAMPLES = 10


def sampling_warnings(plan: Plan, min_samples=MIN_SWING_SAMPLES) -> list:
    """A warning when the sampling rate leaves fewer than ``min_samples`` samples inside the
    shortest swing phase: the swing's peaks (torques, joint speeds, foot forces at touchdown)
    fall between samples and the run's maxima understate them."""
    T = plan.gait.phase_times
    phases = sorted({int(k) for s in plan.gait.swings for k in s})
    if not phases:
        return []
    k = np.asarray(phases)
    inside = np.searchsorted(plan.t, T[k + 1], side="left") - \
        np.searchsorted(plan.t, T[k], side="right")
    j = int(np.argmin(inside))
    if inside[j] >= min_samples:
        return []
    a, b = float(T[k[j]]), float(T[k[j] + 1])
    # at this rate every swing, the shortest too, has ≥ floor(d · rate) − 1 ≥ min_samples inside
    need = math.ceil((min_samples + 1) / float(np.min(T[k + 1] - T[k])))
    m = int(inside[j])
    return [f"sampling.rate = {plan.scenario.rate:g} Hz leaves {m} sample{'' if m == 1 else 's'} "
            f"inside a swing (t = {a:.3f} to {b:.3f} s, {1e3 * (b - a):.0f} ms, the fewest): its "
            f"peaks of torque, speed and force fall between samples; raise sampling.rate to at "
            f"least {need} Hz"]


def compute_chunk(plan: Plan, start: int, stop: int, dynamics=True):
    """Results of samples start:stop: (results columns, reactions columns, stats, seconds)."""
    with naming_the_file(plan.scenario):
        return _compute_chunk(plan, start, stop, dynamics)


def chunk_kinematics(plan: Plan, start: int, stop: int):
    """Module poses, feet, contacts and leg-angle jets of samples start:stop.
    Returns (t, state, contact, kin, gait warnings, seconds per stage): ``state`` the poses,
    feet and their derivatives (:class:`~octopod.kinematics.MotionState`, iterable as the six
    arrays), ``kin`` the :class:`~octopod.kinematics.LegKinematics`."""
    sc, robot = plan.scenario, plan.robot
    t = plan.t[start:stop]
    secs = {}
    mp_, feet, feet_d, feet_dd, contact, warnings = motion_at(
        sc, robot, (plan.surface, plan.curve, plan.timing, plan.gait), t, secs)
    c2 = time.perf_counter()
    args = MotionState(mp_.poses, mp_.poses_d, mp_.poses_dd, feet, feet_d, feet_dd)
    try:
        kin = leg_kinematics(robot, args, t=t, offset=start)
    except ReachError as e:
        # the advice for this gait and this foot: the key that sets how far the feet travel,
        # and the swing height where the foot is in its swing
        k = e.sample - start
        swing = 0 <= k < len(contact) and not contact[k, e.leg - 1]
        raise e.advising(reach_hint(sc.gait.timing, bool(swing))) from None
    secs["joint kinematics"] = time.perf_counter() - c2
    return t, args, contact, kin, warnings, secs


def chunk_system(plan: Plan, t, args, contact, kin) -> D.System:
    """The Newton–Euler system of a chunk; with the surface normal under each foot where the
    solver needs it (the friction cones)."""
    sc = plan.scenario
    state = args if isinstance(args, MotionState) else MotionState(*args)
    normals = None if sc.solver == "min-norm" else plan.surface.normal(state.feet)
    return D.assemble(plan.robot, state, contact, gravity=sc.gravity, t=t, kin=kin,
                      normals=normals)


def _compute_chunk(plan: Plan, start: int, stop: int, dynamics=True):
    sc = plan.scenario
    t, args, contact, kin, warnings, secs = chunk_kinematics(plan, start, stop)
    mp_poses, mp_d, mp_dd, feet, feet_d, feet_dd = args
    qj, margins, _ = kin
    c3 = time.perf_counter()
    res = {"t": t}
    n_legs = plan.robot.n_legs
    # every column a contiguous row (sample axis last): the writer, the finiteness check and
    # the transfer from a worker take it without another copy (issue 12)
    for d, suffix in ((mp_poses, ""), (mp_d, "_d"), (mp_dd, "_dd")):
        d = sample_rows(d)
        for j in range(plan.robot.n_modules):
            for k, p in enumerate(POSE_NAMES):
                res[f"m{j + 1}_{p}{suffix}"] = d[j, k]
    angles = {k: [sample_rows(a) for a in (qj[k].v, qj[k].d, qj[k].dd)] for k in ANGLES}
    feet_rows = [sample_rows(d) for d in (feet, feet_d, feet_dd)]
    contact_rows = np.ascontiguousarray(contact.T, dtype=np.int8)
    for i in range(n_legs):
        for k in ANGLES:
            v, d, dd = angles[k]
            res[f"leg{i + 1}_{k}"] = v[i]
            res[f"leg{i + 1}_{k}_d"] = d[i]
            res[f"leg{i + 1}_{k}_dd"] = dd[i]
        for d, suffix in zip(feet_rows, ("", "_d", "_dd")):
            for k, c in enumerate("xyz"):
                res[f"leg{i + 1}_foot_{c}{suffix}"] = d[i, k]
        res[f"leg{i + 1}_contact"] = contact_rows[i]
    margin = np.minimum.reduce([margins["yaw"], margins["chain19-21"], margins["chain6-9"]])
    margin_rows = sample_rows(margin)
    for i in range(n_legs):
        res[f"leg{i + 1}_reach_margin"] = margin_rows[i]
    reac = {"t": t}
    extra = {}         # per-sample feasibility data for the verdict (normal forces), not columns
    if dynamics == "static-feasibility":
        # octopod check: the static feasibility only (min-norm static balances, issue 15)
        system = chunk_system(plan, t, args, contact, kin)
        x = D.solve(system, t=t, offset=start)
        _finite_forces(plan, start, t, x[..., 0])
        feas = _feasibility(plan, args, kin, contact, x, "static")
        res.update({k: v for k, v in feas.items() if not k.startswith("_")})
        extra = {k[1:]: v for k, v in feas.items() if k.startswith("_")}
        res.update(check_torques(plan, system, x))
        dynamics = False
    if dynamics:
        system = chunk_system(plan, t, args, contact, kin)
        x, infeasible = solve(system, sc, t, offset=start, flags=True)
        xr = sample_rows(x)                         # (342, 2, n): contiguous columns
        for mode, suffix in ((1, ""), (0, "_static")):
            if (mode == 1 and sc.mode == "static") or (mode == 0 and sc.mode == "dynamic"):
                continue
            out, reactions = D.outputs(system, xr[:, mode].T)
            res.update({f"{k}{suffix}": v for k, v in out.items()})
            reac.update({f"{k}{suffix}": v for k, v in reactions.items()})
            # (float64, the column's type in the files: no cast by the writer)
            res[f"infeasible{suffix}"] = infeasible[:, mode].astype(np.float64)
        secs["dynamics"] = time.perf_counter() - c3
        c4 = time.perf_counter()
        feas = _feasibility(plan, args, kin, contact, x, sc.mode)
        res.update({k: v for k, v in feas.items() if not k.startswith("_")})
        extra = {k[1:]: v for k, v in feas.items() if k.startswith("_")}
        secs["feasibility"] = time.perf_counter() - c4
    stats = {"margin_min": margin.min(0),
             "foot_singular": (np.abs(np.cos(qj["q16"].v)) < FOOT_SINGULAR_COS).sum(0),
             "warnings": warnings, **extra}
    # the few columns still strided (the spherical joint's force, the feasibility's)
    res = {k: v if v.flags.c_contiguous else np.ascontiguousarray(v) for k, v in res.items()}
    return res, reac, stats, secs


#: results-column suffixes of each dynamics mode: dynamic "" and static "_static" (here, not in
#: runner, which loads pyarrow: ``octopod check`` reads it too)
MODE_SUFFIXES = {"both": ("", "_static"), "dynamic": ("",), "static": ("_static",)}


def check_torques(plan: Plan, system, x) -> dict:
    """``octopod check``'s torque columns for the robot file's actuator limits: with the
    "min-norm" solver the run's own torques (the minimum-norm solution ``x`` (n, 342, 2) of
    ``system`` is the run's, dynamic and static, :func:`solve`) in the scenario's modes,
    ``leg{i}_tau{2,6,19}`` and/or ``_static``; none without actuator limits, or with a
    constrained solver (its torques come from its own optimization, which check does not run,
    and says so)."""
    out = {}
    for suffix in check_torque_modes(plan):
        values, _ = D.outputs(system, x[..., 1 if suffix == "" else 0])
        out.update({f"{k}{suffix}": v for k, v in values.items() if "_tau" in k})
    return out


def check_torque_modes(plan: Plan) -> tuple:
    """The column suffixes of :func:`check_torques` ("" dynamic, "_static"): the run's modes
    (``dynamics.mode``) with actuator limits and the "min-norm" solver, else none."""
    sc = plan.scenario
    if not plan.robot.limits.actuators or sc.solver != "min-norm":
        return ()
    return MODE_SUFFIXES[sc.mode]


#: samples per block of :func:`sample_rows` (a block's rows stay in cache while transposed)
_ROWS_BLOCK = 256


def sample_rows(a):
    """An array (n, ...) as a C-contiguous (..., n): the same values, each column a contiguous
    row.  Wide arrays are transposed in blocks of samples (4x faster than one strided copy)."""
    a = np.asarray(a)
    n = a.shape[0]
    if a[:1].size <= _ROWS_BLOCK:                    # a few columns: one copy is cheaper
        return np.ascontiguousarray(np.moveaxis(a, 0, -1))
    out = np.empty(a.shape[1:] + (n,), a.dtype)
    for s in range(0, n, _ROWS_BLOCK):
        out[..., s:s + _ROWS_BLOCK] = np.moveaxis(a[s:s + _ROWS_BLOCK], 0, -1)
    return out


def _feasibility(plan: Plan, args, kin, contact, x, mode, kernel="compiled"):
    """The feasibility columns of a chunk (issue 15) from its solution x (n, n_cols, 2);
    ``kernel``: :func:`octopod.feasibility.feasibility_columns`'."""
    from .feasibility import feasibility_columns
    robot = plan.robot
    feet = tuple(args)[3]                 # a MotionState or its six arrays
    _, _, (pc, Rc) = kin
    joint = pc.v[:, 0] + Rc.v[:, 0] @ robot.s1
    normals = plan.surface.normal(feet)
    return feasibility_columns(robot, feet, joint, contact, normals, x, plan.scenario.friction,
                               mode, Rc.v[:, 0], kernel)


def default_jobs() -> int:
    """Worker processes by default: the cores of the machine, at most two."""
    return min(os.cpu_count() or 1, 2)


def solve(system, sc: Scenario, t=None, offset=0, flags=False):
    """The scenario's solver: "min-norm" (the thesis'), "friction" (the same with feet inside
    their friction cones) or "torque" (least actuator torques, feet inside their cones).
    The constrained solvers see only batches whose samples have the same number of stance feet
    (:func:`octopod.dynamics.by_stance`), as :func:`octopod.dynamics.reduce` needs.
    ``offset``: the index of the first sample in the run (errors count samples over the run);
    with ``flags``, also the (n, 2) flags of the samples the constrained solvers found
    infeasible (static, dynamic)."""
    if sc.solver in ("friction", "torque"):
        from .constrained import solve_constrained, torque_weights
        weights = torque_weights(system.n_legs, system.n_modules) if sc.solver == "torque" \
            else None

        def group(s, tt, idx):
            # (its error names the key a user would change: dynamics.friction, the pyramid's
            # dynamics.cone, dynamics.min_normal_force or a zero dynamics.gravity)
            x, bad = solve_constrained(
                s, mu=sc.friction, min_normal=sc.min_normal_force, t=tt, weights=weights,
                cone=sc.cone, offset=offset if idx is None else offset + int(idx[0]),
                on_infeasible=sc.on_infeasible, weightless=sc.gravity == 0)
            # one array for by_stance to scatter: the flags as an extra unknown
            return np.concatenate([x, bad[:, None, :].astype(float)], 1)

        xb = D.by_stance(system, group, t)
        x, bad = xb[:, :-1], xb[:, -1] > 0.5
    else:
        x = D.solve(system, t=t, offset=offset)
        bad = np.zeros((len(system), 2), bool)
    return (x, bad) if flags else x


_PLAN = None
_SLOTS = None


def _worker_init(plan, parent=None, slots=None):
    global _PLAN, _SLOTS
    _PLAN, _SLOTS = plan, slots
    _worker_signals(parent)
    keep_freed_memory()


#: glibc's mallopt parameters (malloc.h) and the largest mmap threshold it accepts (64-bit)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX = -1, -3, 32 << 20


def keep_freed_memory(trim=256 << 20):
    """glibc malloc keeps what is freed for the next chunk instead of returning it to the kernel:
    arrays up to 32 MB come from the heap (not each a fresh mmap), and the heap's top is given
    back only above ``trim`` bytes.  A chunk's large temporaries, the same size chunk after
    chunk, then reuse the same pages instead of faulting in freshly zeroed ones (issue 12: the
    workers' system time).  Called in the worker processes only (a library caller's process
    keeps its own settings).  Does nothing where the C library has no mallopt."""
    try:
        import ctypes
        libc = ctypes.CDLL(None)
        libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX)
        libc.mallopt(_M_TRIM_THRESHOLD, int(trim))
    except (OSError, AttributeError):
        pass


def _worker_signals(parent):
    """A worker leaves signals to the main process, which ends it (Ctrl-C reaches the whole
    process group: no worker traceback), and exits by itself when the main process is gone
    (killed with SIGKILL): PR_SET_PDEATHSIG on Linux, and a thread polling the parent's pid."""
    import signal
    import threading
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    if parent is None:
        return
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=watch, daemon=True).start()


def _end_pool(pool):
    """End a pool's workers now (interrupted run, error, abandoned generator): never waits on
    work in flight."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    # (taken before the shutdown, which drops the pool's reference to it: see below)
    writer = getattr(getattr(pool, "_result_queue", None), "_writer", None)
    for p in procs:
        try:
            p.kill()
        except (OSError, AttributeError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.join(timeout=2)
        except (OSError, AttributeError, AssertionError):
            pass
    # a worker killed while it sent its result leaves the pool's own thread waiting for the
    # rest of that message, and the interpreter's exit joins that thread: a library caller's
    # program hung at its exit after an error (review 11: 1 run in 5 under load).  Closing this
    # process's copy of the results pipe's write end (a private attribute of
    # concurrent.futures, looked up with care; only the workers write there) gives that wait
    # its end of file once the killed workers' copies are gone with them
    if writer is not None:
        try:
            writer.close()
        except (OSError, AttributeError):
            pass


def _worker(args, slot=None):
    """A chunk computed in a worker: (how it comes back, its tables, stats, seconds, the
    (column, sample index) of its first value that is not finite, or None).  The finiteness
    check of the chunk's ≈ 18 MB is made here, on the blocks as they are sent, instead of in
    the parent, which serves both workers (issue 12: ≈ 1 ms of the parent's CPU per chunk of
    2048 samples, 0.02 s per 1 kHz run)."""
    res, reac, stats, secs = compute_chunk(_PLAN, *args)
    tables = None if _SLOTS is None or slot is None else _SLOTS.put(slot, (res, reac))
    if tables is None:                  # no slot, or the chunk does not fit: pickled instead
        packed = (_pack(res), _pack(reac))
        return "inline", packed, stats, secs, _first_nonfinite(*map(_unpack, packed))
    return "slot", tables, stats, secs, _first_nonfinite(*_SLOTS.views(slot, tables))


class Columns(dict):
    """A chunk's table: a dict column name → column, every column a row of one of a few 2-D
    blocks (one per dtype), the blocks in :attr:`blocks` as [(names, block)]; the finiteness
    check and the writer take the blocks whole instead of ≈ 1100 columns one by one (issue 12).
    The columns are views of the blocks: a column changed in place is seen by both; a column
    set, added or removed drops :attr:`blocks` (None), and the consumers then take the columns
    one by one, as from a plain dict.  Pickled, it is a plain dict."""
    __slots__ = ("blocks",)

    def __setitem__(self, key, value):
        self.blocks = None
        super().__setitem__(key, value)

    def __delitem__(self, key):
        self.blocks = None
        super().__delitem__(key)

    def __ior__(self, other):
        self.blocks = None
        return super().__ior__(other)

    def update(self, *args, **kwargs):
        self.blocks = None
        super().update(*args, **kwargs)

    def setdefault(self, key, default=None):
        if key not in self:
            self.blocks = None
        return super().setdefault(key, default)

    def pop(self, *args):
        self.blocks = None
        return super().pop(*args)

    def popitem(self):
        self.blocks = None
        return super().popitem()

    def clear(self):
        self.blocks = None
        super().clear()

    def __reduce__(self):
        return dict, (dict(self),)


def _groups(columns):
    """The column names of a dict of columns by dtype, each group in the dict's order."""
    groups = {}
    for k, v in columns.items():
        groups.setdefault(np.asarray(v).dtype.str, []).append(k)
    return groups


def _pack(columns):
    """A dict of equal-length columns as a few contiguous arrays, one 2-D array per dtype, and
    the names: a worker's chunk goes back to the parent as a handful of buffers instead of one
    pickled array per column (≈ 1100 per chunk; issue 12)."""
    return list(columns), [(names, np.stack([columns[k] for k in names]))
                           for names in _groups(columns).values()]


def _unpack(packed):
    """The :class:`Columns` of :func:`_pack`, in its order, each a view of its 2-D array."""
    order, groups = packed
    cols = {}
    for names, block in groups:
        cols.update(zip(names, block))
    out = Columns((k, cols[k]) for k in order)     # (dict's __init__: blocks not dropped)
    out.blocks = list(groups)
    return out


#: bytes each block in a slot is aligned to
_ALIGN = 64


class _Slots:
    """Buffers shared with the forked workers, one per chunk in flight: a worker writes its
    chunk's blocks (:func:`_pack`) into the slot the parent gave it and sends back only their
    layout; the parent copies them out and frees the slot, or borrows them until it no longer
    needs them (:meth:`take`).  ≈ 18 MB per chunk no longer pickled through a pipe: one copy
    (into the slot) or two instead of the pickling, the pipe's two and the unpickling, and no
    system time in the pipe (issue 12).

    One anonymous shared mapping (``mmap(-1)``: MAP_SHARED | MAP_ANONYMOUS) made before the
    workers are forked: it has no name (nothing in /dev/shm), so nothing can leak — the kernel
    frees it with the last process that maps it, however the run and its workers end."""

    def __init__(self, count: int, nbytes: int):
        self.nbytes = -(-int(nbytes) // mmap.PAGESIZE) * mmap.PAGESIZE
        self.mem = mmap.mmap(-1, count * self.nbytes)
        self.free = list(range(count))

    def _view(self, slot, dtype, shape, offset):
        dtype = np.dtype(dtype)
        return np.frombuffer(self.mem, dtype, math.prod(shape),
                             slot * self.nbytes + offset).reshape(shape)

    def put(self, slot: int, tables):
        """In a worker: the dicts of columns ``tables`` packed into ``slot``; their layout
        [(order, [(names, dtype, shape, offset)])], or None if they do not fit."""
        groups = [_groups(c) for c in tables]
        offset, layout = 0, []
        for columns, by_dtype in zip(tables, groups):
            blocks = []
            for dtype, names in by_dtype.items():
                shape = (len(names), len(columns[names[0]]))
                blocks.append((names, dtype, shape, offset))
                offset += -(-math.prod(shape) * np.dtype(dtype).itemsize // _ALIGN) * _ALIGN
            layout.append((list(columns), blocks))
        if offset > self.nbytes:
            return None
        for columns, (_, blocks) in zip(tables, layout):
            for names, dtype, shape, off in blocks:
                np.stack([columns[k] for k in names], out=self._view(slot, dtype, shape, off))
        return layout

    def views(self, slot: int, layout):
        """In a worker, after :meth:`put`: the tables in ``slot`` as :class:`Columns` of views
        (the worker's own check of them; the slot stays the parent's to free)."""
        return [_unpack((order, [(names, self._view(slot, dtype, shape, off))
                                 for names, dtype, shape, off in blocks]))
                for order, blocks in layout]

    def take(self, slot: int, layout, copy=True):
        """In the parent: the tables of a worker's :meth:`put` (:class:`Columns`).  ``copy``:
        copied out, and the slot is free again at once.  Else *lent*: the columns are views of
        the slot, which is free again only once nothing refers to them any more — a ctypes
        array over the slot (its *lease*) owns their buffer, and its finalizer gives the slot
        back (NumPy views, and Arrow arrays made from them, keep the lease alive; issue 12: no
        copy of the ≈ 18 MB of a chunk in the parent)."""
        if copy:
            try:
                return [_unpack((order, [(names, self._view(slot, dtype, shape, off).copy())
                                         for names, dtype, shape, off in blocks]))
                        for order, blocks in layout]
            finally:
                self.free.append(slot)
        lease = (ctypes.c_char * self.nbytes).from_buffer(self.mem, slot * self.nbytes)
        weakref.finalize(lease, self.free.append, slot).atexit = False
        return [_unpack((order, [(names, np.frombuffer(lease, np.dtype(dtype), math.prod(shape),
                                                       off).reshape(shape))
                                 for names, dtype, shape, off in blocks]))
                for order, blocks in layout]

    def close(self):
        try:
            self.mem.close()
        except BufferError:             # a view still alive: the mapping goes with it
            pass


def _slot_bytes(plan: Plan, chunk: int) -> int:
    """Bytes of one chunk's results and reactions (float64 columns at most; a chunk with more
    is sent pickled)."""
    mode = plan.scenario.mode
    layout = (plan.robot.n_legs, plan.robot.n_modules)
    n_cols = len(result_columns(mode, *layout)) + len(reaction_columns(mode, layout[0]))
    return n_cols * chunk * 8 + 16 * _ALIGN


def angle_columns(n_legs=LEG_COUNT, n_modules=MODULE_COUNT) -> list:
    """The angle columns, unwrapped within each chunk and made continuous across chunks."""
    return [f"leg{i}_{k}" for i in range(1, n_legs + 1) for k in ANGLES] + \
        [f"m{j}_{a}" for j in range(1, n_modules + 1) for a in ("psi", "theta", "phi")]


#: the angle columns of the model's default robot (a plan's: ``angle_columns(robot.n_legs, ...)``)
ANGLE_COLUMNS = angle_columns()


#: chunks a run is cut into at least (as long as they keep :data:`CHUNK` samples): four for each
#: of two workers, the most :func:`default_jobs` gives (load balance at the run's end)
MIN_CHUNKS = 8


def chunk_size(n: int) -> int:
    """Samples per chunk for a run of n samples: as large as :data:`MAX_CHUNK` allows while the
    run still has :data:`MIN_CHUNKS` chunks, and at least :data:`CHUNK`.  It depends on n only,
    never on the number of workers: the chunks' boundaries are where the
    warm-started needed friction restarts and where the summary's sums are split, so the
    results do not depend on ``--jobs``."""
    return int(np.clip(-(-n // MIN_CHUNKS), CHUNK, MAX_CHUNK))


def run_chunks(plan: Plan, jobs=None, dynamics=True, chunk=None, hold=0, started=None):
    """Yield (start, stop, chunk results) in order, computed by ``jobs`` worker processes, with
    every angle column continuous across chunk boundaries (no 2π jumps between chunks).
    ``chunk``: samples per chunk (default :func:`chunk_size`).  ``hold``: how many chunks the
    consumer keeps at once after the one it is given (a writer's pending rows); with workers
    and ``hold`` > 0 the chunks' columns are views of the shared slots the workers wrote them
    into (:meth:`_Slots.take`, lent), with that many slots more — a chunk kept longer only
    makes a later one come back pickled.  ``started()``, if given, is called once the first
    chunks are being computed, before the first is waited for (the caller's set-up then
    overlaps the workers'; issue 12); an error there ends the workers as any other."""
    jobs = default_jobs() if jobs is None else jobs
    chunk = chunk_size(len(plan.t)) if chunk is None else chunk
    last = {}
    angles = angle_columns(plan.robot.n_legs, plan.robot.n_modules)
    for start, stop, out, bad in _chunks_in_order(plan, jobs, dynamics, chunk, hold, started):
        res = out[0]
        _check_finite(plan, start, res, out[1], bad)
        for key in angles:
            a = res[key]
            if key in last:
                a += 2 * np.pi * np.round((last[key] - a[0]) / (2 * np.pi))
            last[key] = a[-1]
        yield start, stop, out


_FEASIBILITY_COLUMN = re.compile(r"_friction_use|^mu_required|stability_margin|^zmp_margin")


@functools.lru_cache(maxsize=8)
def _feasibility_names(names: tuple) -> frozenset:
    """The feasibility columns among ``names`` (the same for every chunk of a run)."""
    return frozenset(k for k in names if _FEASIBILITY_COLUMN.search(k))


def _finite_forces(plan, start, t, x):
    """``octopod check``'s static forces x (n, unknowns) finite, else the run's error (its
    feasibility verdict passed NaN forces as "ok": found by a new user's trial, a 1e308 kg
    module)."""
    bad = ~np.isfinite(x).all(1)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(f"the static forces are not finite at t = {t[k]:.6g} s (sample "
                         f"{start + k}); the numbers are too extreme for the model: check "
                         "dynamics.gravity and the robot's masses and inertias",
                         file=plan.scenario.source, key="dynamics.gravity")


def _first_nonfinite(res, reac):
    """The first (column, sample index) of a chunk's results, then of its reactions, that is
    not finite, or None (:func:`_check_finite`)."""
    # the feasibility columns (issue 15) are NaN in swing and ±inf where no distribution or
    # support exists, by definition; the motion and the forces they derive from are checked
    if getattr(res, "blocks", None) is not None and \
            getattr(reac, "blocks", None) is not None:          # Columns: a block at a time
        skip = _feasibility_names(tuple(res))
        return first_nonfinite_blocks(res, res.blocks, skip) or \
            first_nonfinite_blocks(reac, reac.blocks)
    core = {k: v for k, v in res.items() if not _FEASIBILITY_COLUMN.search(k)}
    return first_nonfinite(core, res["t"]) or first_nonfinite(reac, res["t"])


#: :func:`_check_finite`'s ``bad`` when the chunk was not checked yet
_UNCHECKED = object()


def _check_finite(plan, start, res, reac, bad=_UNCHECKED):
    """Results that come out non-finite are an error naming the first column and time, before
    anything is written (issue 9): the scenario's numbers are too extreme for the model.
    ``bad``: :func:`_first_nonfinite` of the chunk if its worker found it already."""
    if bad is _UNCHECKED:
        bad = _first_nonfinite(res, reac)
    if bad is None:
        return
    col, k = bad
    value = (res if col in res else reac)[col][k]
    pose = col.startswith("m") and col[1:2] in "12"
    key = "path.duration" if pose and col.endswith("_dd") else (
        "path" if pose or "_q" in col or "foot" in col else "dynamics.gravity")
    hint = {"path.duration": "a longer path.duration (the motion's accelerations scale as "
                             "1/duration^2)",
            "path": "the path's expressions and path.gamma",
            "dynamics.gravity": "dynamics.gravity and the robot's masses and inertias"}[key]
    raise InputError(f"the results are not finite: column {col} is {value} at t = "
                     f"{res['t'][k]:.6g} s (sample {start + k}); the numbers are too extreme "
                     f"for the model: check {hint}", file=plan.scenario.source, key=key)


def _chunks_in_order(plan: Plan, jobs, dynamics, chunk, hold=0, started=None):
    n = len(plan.t)
    spans = [(s, min(s + chunk, n), dynamics) for s in range(0, n, chunk)]
    jobs = default_jobs() if jobs is None else jobs
    if jobs <= 1 or len(spans) < 4:
        if started is not None:
            started()
        for s in spans:
            res, reac, stats, secs = compute_chunk(plan, *s)
            yield s[0], s[1], (_unpack(_pack(res)), _unpack(_pack(reac)), stats, secs), \
                _UNCHECKED
        return
    ctx = mp.get_context("fork")
    # a bounded window of chunks in flight keeps memory flat; one shared slot each
    depth = 2 * jobs
    # lent: one slot more for the chunk before the one being taken (the consumer's loop, and
    # run_chunks', still refer to it while the next one is fetched); a lent slot's pages are
    # touched only when used (the free list is last in, first out)
    slots = _Slots(depth + (int(hold) + 1 if hold > 0 else 0), _slot_bytes(plan, chunk))
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init,
                               initargs=(plan, os.getpid(), slots))
    try:
        window = []
        todo = iter(spans)

        def submit(s):
            # (no free slot: every one lent out still in use: this chunk comes back pickled)
            slot = slots.free.pop() if slots.free else None
            window.append((s, slot, pool.submit(_worker, s, slot)))
        seen = len(SIGNALS)
        for s in todo:
            submit(s)                           # (the first one forks the workers)
            if len(window) >= depth:
                break
        raise_lost_interrupt(seen)              # a Ctrl-C during the fork, not lost
        if started is not None:
            started()
        while window:
            s, slot, fut = window.pop(0)
            how, tables, stats, secs, bad = fut.result()
            if how == "slot":
                res, reac = slots.take(slot, tables, copy=hold <= 0)
            else:
                if slot is not None:
                    slots.free.append(slot)
                res, reac = (_unpack(t) for t in tables)
            out = (res, reac, stats, secs)
            nxt = next(todo, None)
            if nxt is not None:
                submit(nxt)
            yield s[0], s[1], out, bad
    except BaseException:
        # interrupted (SIGINT, SIGTERM, SIGHUP), an error, or the consumer stopped: end the
        # workers now instead of waiting for the chunks in flight (issue 9)
        _end_pool(pool)
        slots.close()
        raise
    pool.shutdown(wait=True)
    slots.close()
