"""The warm-started fast path of the needed friction (feasibility.mu_required_warm) against its
reference (mu_required_affine, Dinkelbach over batched SOCPs) and Clarabel on the dense
342-unknown problem, on consecutive samples of the default run (a support phase)."""

from __future__ import annotations

import dataclasses

import numpy as np

from octopod import dynamics as D
from octopod.constrained import clarabel_feasible
from octopod.feasibility import mu_required
from octopod.pipeline import chunk_kinematics, chunk_system, make_plan
from octopod.scenario import load_scenario, robot_for

from helpers import assert_mu_tight


def _chunk_forces(start, stop, rate=None):
    """Samples start:stop of the default run (at ``rate`` Hz if given): the robot, the system,
    the motion state, contacts, the spherical joint, the normals under the feet and the min-norm
    foot and joint forces (world axes, static [..., 0] and dynamic [..., 1])."""
    sc = load_scenario()
    if rate is not None:
        sc = dataclasses.replace(sc, rate=float(rate))
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    t, st, contact, kin, _, _ = chunk_kinematics(plan, start, stop)
    system = chunk_system(plan, t, st, contact, kin)
    x = D.solve(system, t=t)
    n = len(t)
    _, _, (pc, Rc) = kin
    joint = pc.v[:, 0] + Rc.v[:, 0] @ robot.s1
    normals = plan.surface.normal(st.feet)
    grf = x[:, :8 * D.N_LEG].reshape(n, 8, 7, 6, 2)[:, :, 6, :3]
    f12 = np.einsum("nij,njk->nik", Rc.v[:, 0], x[:, 8 * D.N_LEG:8 * D.N_LEG + 3])
    return robot, system, st, contact, joint, normals, grf, f12


def test_fast_path_is_exact_and_never_above_the_reference():
    robot, system, st, contact, joint, normals, grf, f12 = _chunk_forces(420, 500)
    n = len(contact)
    A, b = D.dense(system)
    stats = {}
    import octopod.feasibility as F
    orig = F.mu_required_warm
    F.mu_required_warm = lambda *a, **k: orig(*a, stats=stats, stride=16, **k)
    try:
        fast = mu_required(st.feet, joint, contact, normals, grf[..., 1], f12[..., 1],
                           robot.module_of_leg, run=np.zeros(n, int), kernel="numpy")
    finally:
        F.mu_required_warm = orig
    ref = mu_required(st.feet, joint, contact, normals, grf[..., 1], f12[..., 1],
                      robot.module_of_leg)
    assert stats["certified"] > n // 2                 # the Newton certificates do the work
    # the reference is an attained upper bound: the exact value is never above it; where a foot
    # unloads at the optimum (f = 0, the cone's apex) the reference's Dinkelbach only creeps
    # towards it (measured here: 1e-4 above in the median, up to 38 % on other phases)
    assert (fast[0] <= ref[0] * (1 + 1e-12)).all()
    assert (fast[0] >= 0.5 * ref[0]).all()
    # the witness forces are balanced (the module balances) and in the cone of mu_required
    nrm = normals[np.arange(n)[:, None], fast[2]]
    nrm = nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)
    fn = (fast[1] * nrm).sum(-1)
    ft = np.linalg.norm(fast[1] - fn[..., None] * nrm, axis=-1)
    assert (ft <= fast[0][:, None] * fn + 1e-9 * np.abs(fast[1]).max()).all()
    # tight on the full problem, also where fast and reference differ most
    d = np.argsort(fast[0] / ref[0])
    for k in {int(d[0]), int(d[1]), int(d[n // 2]), 3}:
        assert_mu_tight(A[k], b[k, :, 1], normals[k], contact[k], fast[0][k], k)


def test_zero_friction_is_certified_by_purely_normal_forces():
    """At rest on level ground most samples need no friction: purely normal foot forces balance
    the weight (one foot may be unloaded). The fast path says μ = 0 to round-off there, where the
    reference's Dinkelbach creeps towards 0; Clarabel agrees (feasible at μ = 1e-9)."""
    robot, system, st, contact, joint, normals, grf, f12 = _chunk_forces(600, 640)
    n = len(contact)
    fast = mu_required(st.feet, joint, contact, normals, grf[..., 0], f12[..., 0],
                       robot.module_of_leg, run=np.zeros(n, int), kernel="numpy")[0]
    ref = mu_required(st.feet, joint, contact, normals, grf[..., 0], f12[..., 0],
                      robot.module_of_leg)[0]
    assert (fast <= ref * (1 + 1e-12) + 1e-15).all()
    zero = np.flatnonzero(fast <= 1e-12)
    assert len(zero) > n // 4
    A, b = D.dense(system)
    for k in zero[[0, len(zero) // 2, -1]]:
        stance = np.flatnonzero(contact[k])
        assert clarabel_feasible(A[k], b[k, :, 0], normals[k], stance, 1e-9)[0] in (
            "Solved", "AlmostSolved")
