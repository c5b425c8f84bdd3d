"""The run: scenario → path and poses → gait and feet → joint kinematics → dynamics → results.

The gait is planned once for the whole run; everything else is computed chunk by chunk over the
samples (in worker processes when there is more than one core), so memory stays nearly flat with
the run's length.  Chunks come back in order and are written as they arrive.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from . import dynamics as D
from .gait import feet_motion, plan_gait
from .kinematics import ANGLES, FOOT_SINGULAR_COS, leg_jets
from .model import Robot
from .path import module_poses
from .scenario import Scenario, geometry_of, naming_the_file, sample_times

__all__ = ["Plan", "make_plan", "compute_chunk", "run_chunks", "result_columns",
           "reaction_columns", "POSE_NAMES", "CHUNK", "ANGLE_COLUMNS"]

CHUNK = 512
POSE_NAMES = ("x", "y", "z", "psi", "theta", "phi")
ACTUATORS = ("tau2", "tau6", "tau19")


def result_columns(mode: str):
    """The results columns of interfaces.md, in order, for a dynamics mode."""
    cols = ["t"]
    for suffix in ("", "_d", "_dd"):
        cols += [f"m{j}_{p}{suffix}" for j in (1, 2) for p in POSE_NAMES]
    for i in range(1, 9):
        for k in ANGLES:
            cols += [f"leg{i}_{k}", f"leg{i}_{k}_d", f"leg{i}_{k}_dd"]
    for i in range(1, 9):
        for suffix in ("", "_d", "_dd"):
            cols += [f"leg{i}_foot_{c}{suffix}" for c in "xyz"]
    cols += [f"leg{i}_contact" for i in range(1, 9)]
    cols += [f"leg{i}_reach_margin" for i in range(1, 9)]
    dyn = [f"leg{i}_{a}" for i in range(1, 9) for a in ACTUATORS]
    dyn += [f"leg{i}_grf_{c}" for i in range(1, 9) for c in "xyz"]
    dyn += [f"sph_f{c}" for c in "xyz"]
    if mode in ("dynamic", "both"):
        cols += dyn
    if mode in ("static", "both"):
        cols += [f"{c}_static" for c in dyn]
    cols += _feasibility_columns(mode)
    return cols


def _feasibility_columns(mode):
    """The feasibility columns of issue 15 (:mod:`octopod.feasibility`) and the flags of the
    samples a constrained solver found infeasible (``dynamics.on_infeasible = "report"``)."""
    from .feasibility import feasibility_column_names
    flags = {"dynamic": ["infeasible"], "static": ["infeasible_static"],
             "both": ["infeasible", "infeasible_static"]}[mode]
    return feasibility_column_names(mode) + flags


def reaction_columns(mode: str):
    base = [f"leg{i}_{j}_{c}" for i in range(1, 9) for j in D.JOINTS for c in D.COMPONENTS]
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
    t0 = time.perf_counter()
    surface, curve, timing = geometry_of(sc)
    t = sample_times(sc)
    t1 = time.perf_counter()

    def poses_at(times):
        m = module_poses(curve, timing, times, sc.height, robot.s1, robot.s2)
        return m.poses[..., :3], m.R

    with naming_the_file(sc):
        gait = plan_gait(sc.gait, robot, surface, timing, sc.duration, poses_at)
    t2 = time.perf_counter()
    return Plan(sc, robot, surface, curve, timing, gait, t,
                {"path and poses": t1 - t0, "gait and feet": t2 - t1})


def compute_chunk(plan: Plan, start: int, stop: int, dynamics=True):
    """Results of samples start:stop: (results columns, reactions columns, stats, seconds)."""
    with naming_the_file(plan.scenario):
        return _compute_chunk(plan, start, stop, dynamics)


def chunk_kinematics(plan: Plan, start: int, stop: int):
    """Module poses, feet, contacts and leg-angle jets of samples start:stop.
    Returns (t, args, contact, kin, gait warnings, seconds per stage); ``args`` are the poses,
    feet and their derivatives as :func:`octopod.dynamics.assemble` takes them."""
    sc, robot = plan.scenario, plan.robot
    t = plan.t[start:stop]
    c0 = time.perf_counter()
    mp_ = module_poses(plan.curve, plan.timing, t, sc.height, robot.s1, robot.s2)
    c1 = time.perf_counter()
    seen = len(plan.gait.warnings)
    feet, feet_d, feet_dd, contact = feet_motion(plan.gait, sc.gait, plan.surface, t)
    warnings = plan.gait.warnings[seen:]
    del plan.gait.warnings[seen:]
    c2 = time.perf_counter()
    args = (mp_.poses, mp_.poses_d, mp_.poses_dd, feet, feet_d, feet_dd)
    kin = leg_jets(robot, *args, t=t, offset=start)
    c3 = time.perf_counter()
    secs = {"path and poses": c1 - c0, "gait and feet": c2 - c1, "joint kinematics": c3 - c2}
    return t, args, contact, kin, warnings, secs


def chunk_system(plan: Plan, t, args, contact, kin) -> D.System:
    """The Newton–Euler system of a chunk; with the surface normal under each foot where the
    solver needs it (the friction cones)."""
    sc = plan.scenario
    normals = None if sc.solver == "min-norm" else plan.surface.normal(args[3])
    return D.assemble(plan.robot, *args, contact, gravity=sc.gravity, t=t, kin=kin,
                      normals=normals)


def _compute_chunk(plan: Plan, start: int, stop: int, dynamics=True):
    sc = plan.scenario
    t, args, contact, kin, warnings, secs = chunk_kinematics(plan, start, stop)
    mp_poses, mp_d, mp_dd, feet, feet_d, feet_dd = args
    qj, margins, _ = kin
    c3 = time.perf_counter()
    res = {"t": t}
    for d, suffix in ((mp_poses, ""), (mp_d, "_d"), (mp_dd, "_dd")):
        for j in (0, 1):
            for k, p in enumerate(POSE_NAMES):
                res[f"m{j + 1}_{p}{suffix}"] = d[:, j, k]
    for i in range(8):
        for k in ANGLES:
            res[f"leg{i + 1}_{k}"] = qj[k].v[:, i]
            res[f"leg{i + 1}_{k}_d"] = qj[k].d[:, i]
            res[f"leg{i + 1}_{k}_dd"] = qj[k].dd[:, i]
        for d, suffix in ((feet, ""), (feet_d, "_d"), (feet_dd, "_dd")):
            for k, c in enumerate("xyz"):
                res[f"leg{i + 1}_foot_{c}{suffix}"] = d[:, i, k]
        res[f"leg{i + 1}_contact"] = contact[:, i].astype(np.int8)
    margin = np.minimum.reduce([margins["yaw"], margins["chain19-21"], margins["chain6-9"]])
    for i in range(8):
        res[f"leg{i + 1}_reach_margin"] = margin[:, i]
    reac = {"t": t}
    extra = {}         # per-sample feasibility data for the verdict (normal forces), not columns
    if dynamics == "static-feasibility":
        # octopod check: the static feasibility only (min-norm static balances, issue 15)
        system = chunk_system(plan, t, args, contact, kin)
        x = D.solve(system, t=t)
        feas = _feasibility(plan, args, kin, contact, x, "static")
        res.update({k: v for k, v in feas.items() if not k.startswith("_")})
        extra = {k[1:]: v for k, v in feas.items() if k.startswith("_")}
        dynamics = False
    if dynamics:
        system = chunk_system(plan, t, args, contact, kin)
        x, infeasible = solve(system, sc, t, offset=start, flags=True)
        for mode, suffix in ((1, ""), (0, "_static")):
            if (mode == 1 and sc.mode == "static") or (mode == 0 and sc.mode == "dynamic"):
                continue
            out, reactions = D.outputs(system, x[..., mode])
            res.update({f"{k}{suffix}": v for k, v in out.items()})
            reac.update({f"{k}{suffix}": v for k, v in reactions.items()})
            res[f"infeasible{suffix}"] = infeasible[:, mode].astype(np.int8)
        secs["dynamics"] = time.perf_counter() - c3
        c4 = time.perf_counter()
        feas = _feasibility(plan, args, kin, contact, x, sc.mode)
        res.update({k: v for k, v in feas.items() if not k.startswith("_")})
        extra = {k[1:]: v for k, v in feas.items() if k.startswith("_")}
        secs["feasibility"] = time.perf_counter() - c4
    stats = {"margin_min": margin.min(0),
             "foot_singular": (np.abs(np.cos(qj["q16"].v)) < FOOT_SINGULAR_COS).sum(0),
             "warnings": warnings, **extra}
    return res, reac, stats, secs


def _feasibility(plan: Plan, args, kin, contact, x, mode):
    """The feasibility columns of a chunk (issue 15) from its solution x (n, 342, 2)."""
    from .feasibility import feasibility_columns
    robot = plan.robot
    feet = args[3]
    _, _, (pc, Rc) = kin
    joint = pc.v[:, 0] + Rc.v[:, 0] @ robot.s1
    normals = plan.surface.normal(feet)
    return feasibility_columns(robot, feet, joint, contact, normals, x, plan.scenario.friction,
                               mode, Rc.v[:, 0])


def default_jobs() -> int:
    """Worker processes by default: the cores of the machine, at most two."""
    return min(os.cpu_count() or 1, 2)


def solve(system, sc: Scenario, t=None, offset=0, flags=False):
    """The scenario's solver: "min-norm" (the thesis'), "friction" (the same with feet inside
    their friction cones) or "torque" (least actuator torques, feet inside their cones).
    ``offset``: the index of the first sample in the run (for messages); with ``flags``, also
    the (n, 2) flags of the samples the constrained solvers found infeasible (static, dynamic)."""
    if sc.solver in ("friction", "torque"):
        from .constrained import solve_constrained, torque_weights
        x, bad = solve_constrained(
            system, mu=sc.friction, min_normal=sc.min_normal_force, t=t,
            weights=torque_weights() if sc.solver == "torque" else None, cone=sc.cone,
            offset=offset, on_infeasible=sc.on_infeasible)
    else:
        x = D.solve(system, t=t)
        bad = np.zeros((len(system), 2), bool)
    return (x, bad) if flags else x


_PLAN = None


def _worker_init(plan):
    global _PLAN
    _PLAN = plan


def _worker(args):
    return compute_chunk(_PLAN, *args)


#: the angle columns, unwrapped within each chunk and made continuous across chunks
ANGLE_COLUMNS = [f"leg{i}_{k}" for i in range(1, 9) for k in ANGLES] + \
    [f"m{j}_{a}" for j in (1, 2) for a in ("psi", "theta", "phi")]


def run_chunks(plan: Plan, jobs=None, dynamics=True, chunk=CHUNK):
    """Yield (start, stop, chunk results) in order, computed by ``jobs`` worker processes, with
    every angle column continuous across chunk boundaries (no 2π jumps between chunks)."""
    last = {}
    for start, stop, out in _chunks_in_order(plan, jobs, dynamics, chunk):
        res = out[0]
        for key in ANGLE_COLUMNS:
            a = res[key]
            if key in last:
                a += 2 * np.pi * np.round((last[key] - a[0]) / (2 * np.pi))
            last[key] = a[-1]
        yield start, stop, out


def _chunks_in_order(plan: Plan, jobs, dynamics, chunk):
    n = len(plan.t)
    spans = [(s, min(s + chunk, n), dynamics) for s in range(0, n, chunk)]
    jobs = default_jobs() if jobs is None else jobs
    if jobs <= 1 or len(spans) < 4:
        for s in spans:
            yield s[0], s[1], compute_chunk(plan, *s)
        return
    ctx = mp.get_context("fork")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init,
                             initargs=(plan,)) as pool:
        # a bounded window of chunks in flight keeps memory flat
        window = []
        todo = iter(spans)
        for s in todo:
            window.append((s, pool.submit(_worker, s)))
            if len(window) >= 2 * jobs:
                break
        while window:
            s, fut = window.pop(0)
            out = fut.result()
            nxt = next(todo, None)
            if nxt is not None:
                window.append((nxt, pool.submit(_worker, nxt)))
            yield s[0], s[1], out
