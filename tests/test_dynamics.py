"""Newton–Euler inverse dynamics (dynamics.md): the 309 × 342 system, the reference and the
production minimum-norm solvers, the thesis' observations, and an independent Pinocchio check."""

from __future__ import annotations

import numpy as np
import pytest

from octopod import dynamics as D
from octopod.scenario import build_motion, load_scenario, robot_for

from helpers import scenario_system, waves
from pinocchio_model import PinRobot

WAVES = waves(20.0, 10.0)

SLOPE = """
name = "slope"
[surface]
f = "z - 0.15*x - 0.1*y"
[path]
x = "gamma"
y = "0.2*gamma"
gamma = [0.0, 1.5]
duration = 15.0
[sampling]
rate = 10.0
"""


def _case(tmp_path, text=None, every=1):
    return scenario_system(tmp_path, text, every)


@pytest.fixture(scope="module")
def default_case(tmp_path_factory):
    return _case(tmp_path_factory.mktemp("d"), every=1)


def test_system_shape_labels_and_rank(default_case):
    sc, robot, m, sl, kin, system = default_case
    A, b = D.dense(system, 1234)
    assert A.shape == (1, 309, 342) and b.shape == (1, 309, 2)
    assert len(D.column_labels()) == 342 and len(set(D.column_labels())) == 342
    rows = D.row_labels(system.contact[1234])
    assert len(rows) == 309 and len(set(rows)) == 309
    assert "leg1_j9_my=0" in rows and "sph_mz=0" in rows and "body1_fx" in rows
    sv = np.linalg.svd(A[0], compute_uv=False)
    assert sv[-1] / sv[0] > 1e-4                       # full row rank, well conditioned


def test_production_solver_matches_the_dense_reference(default_case):
    sc, robot, m, sl, kin, system = default_case
    idx = np.r_[0:3, 1000:1010, 2000:2003, 3998:4001]
    sub = system.take(idx)
    x = D.solve(sub)
    xr, rcond = D.solve_reference(sub)
    assert rcond.min() > 1e-4
    # relative on every unknown larger than 1e-4 of the sample's largest; the smaller ones
    # (round-off zeros and near-zeros of the reference itself) to 1e-13 of that largest
    scale = np.abs(xr).max(axis=1, keepdims=True)            # per sample and mode
    big = np.abs(xr) > 1e-4 * scale
    rel = np.abs(x - xr)[big] / np.abs(xr)[big]
    assert rel.max() <= 1e-9
    assert (np.abs(x - xr) / scale)[~big].max() <= 1e-13
    A, b = D.dense(sub)
    res = np.einsum("nij,njk->nik", A, x) - b
    assert np.abs(res).max() <= 1e-10 * np.abs(b).max()


def test_thesis_observations_on_level_ground(default_case):
    sc, robot, m, sl, kin, system = default_case
    x = D.solve(system)
    (st, _), (dy, _) = D.outputs(system, x[..., 0]), D.outputs(system, x[..., 1])
    contact = system.contact
    W = robot.total_mass * sc.gravity
    grf_z = sum(st[f"leg{i}_grf_z"] for i in range(1, 9))
    np.testing.assert_allclose(grf_z, W, rtol=1e-12)
    # module 2 with legs 5-8 stands on its feet and on module 1: sph_f is module 1's force on it
    W2 = (robot.modules.mass[1] + sum(robot.links[b].mass[4:].sum() for b in robot.links)) \
        * sc.gravity
    for c, weight in (("x", 0.0), ("y", 0.0), ("z", W2)):
        support = sum(st[f"leg{i}_grf_{c}"] for i in range(5, 9)) + st[f"sph_f{c}"]
        np.testing.assert_allclose(support, weight, atol=1e-9 * W2)
    for i in range(8):
        swing = ~contact[:, i]
        for out in (st, dy):
            for c in "xyz":
                assert np.all(out[f"leg{i + 1}_grf_{c}"][swing] == 0.0)
        # static τ2 of swing legs vanishes on level ground; dynamic τ2 does not
        assert np.abs(st[f"leg{i + 1}_tau2"][swing]).max() < 1e-9
        assert np.abs(dy[f"leg{i + 1}_tau2"][swing]).max() > 1e-6


def test_torques_jump_only_where_the_support_set_changes():
    """Evaluated at t ± ε: a finite jump across each support change, O(ε) anywhere else."""
    sc = load_scenario()
    robot = robot_for(sc)
    T = build_motion(sc, robot, t=np.array([0.0])).gait.phase_times
    eps = 1e-7
    changes = T[1:-1:7]
    inside = 0.5 * (T[1:-1:7] + T[2::7])
    for times, jumps in ((changes, True), (inside, False)):
        t = np.sort(np.concatenate([times - eps, times + eps]))
        m = build_motion(sc, robot, t=t)
        system = D.assemble(robot, m.state, m.contact, gravity=sc.gravity)
        for mode in (0, 1):
            out, _ = D.outputs(system, D.solve(system)[..., mode])
            tau = np.stack([out[f"leg{i}_tau{k}"] for i in range(1, 9) for k in (2, 6, 19)], 1)
            step = np.abs(tau[1::2] - tau[0::2]).max(1)       # per pair (t − ε, t + ε)
            if jumps:
                assert (m.contact[1::2] != m.contact[0::2]).any(1).all()
                assert step.min() > 1e-2
            else:
                assert (m.contact[1::2] == m.contact[0::2]).all()
                assert step.max() < 1e-4


def test_static_swing_tau2_on_a_slope_is_not_zero(tmp_path):
    sc, robot, m, sl, kin, system = _case(tmp_path, SLOPE)
    st, _ = D.outputs(system, D.solve(system)[..., 0])
    swing = ~system.contact[:, 0]
    assert np.abs(st["leg1_tau2"][swing]).max() > 1e-3
    W = robot.total_mass * sc.gravity
    np.testing.assert_allclose(sum(st[f"leg{i}_grf_z"] for i in range(1, 9)), W, rtol=1e-12)


@pytest.mark.parametrize("text,every", [(None, 200), (WAVES, 5)], ids=["default", "waves"])
def test_pinocchio_generalized_force_balance(tmp_path, text, every):
    """τ_RNEA − Sᵀτ − Σ J_footᵀ f lies in the span of the loop constraints' Jacobians."""
    sc, robot, m, sl, kin, system = _case(tmp_path, text, every)
    x = D.solve(system)
    qj, pc, Rc = kin.angles, kin.pc, kin.Rc
    pinr = PinRobot(robot, sc.gravity)
    contact = system.contact
    worst = 0.0
    for mode in (0, 1):
        out, _ = D.outputs(system, x[..., mode])
        for k in range(len(system)):
            tau = {n: np.array([out[f"leg{i + 1}_tau{n[1:]}"][k] for i in range(8)])
                   for n in ("q2", "q6", "q19")}
            grf = np.array([[out[f"leg{i + 1}_grf_{c}"][k] for c in "xyz"] for i in range(8)])
            q, v, a = pinr.state(k, pc, Rc, qj)
            if mode == 0:
                v[:], a[:] = 0.0, 0.0
            assert pinr.loop_gap(q, k % 8) < 1e-9
            res, _ = pinr.residual(q, v, a, tau, grf, contact[k])
            worst = max(worst, res)
            if k == 1 and mode == 1:
                # a check that can fail: 0.1 N·m off one torque breaks the balance
                bad = {**tau, "q6": tau["q6"] + np.r_[0.1, np.zeros(7)]}
                assert pinr.residual(q, v, a, bad, grf, contact[k])[0] > 1e-6
                grf2 = grf.copy()
                grf2[contact[k].argmax(), 2] += 1.0
                assert pinr.residual(q, v, a, tau, grf2, contact[k])[0] > 1e-6
    assert worst <= 1e-8
    # the dynamic case really has motion in it
    assert np.abs(qj["q6"].dd).max() > 1e-3


@pytest.mark.parametrize("text,every", [(None, 97), (WAVES, 3)], ids=["default", "waves"])
def test_fast_assembly_matches_the_world_frame_reference(tmp_path, text, every):
    """The recursive, closed-form assembly against the slow one built from world-frame jets."""
    sc, robot, m, sl, kin, system = _case(tmp_path, text, every)
    ref = D.assemble_reference(robot, m.state.take(sl), m.contact[sl], gravity=sc.gravity,
                               kin=kin)
    for key in system.Q:
        np.testing.assert_allclose(system.Q[key], ref.Q[key], rtol=0, atol=1e-12, err_msg=key)
    for name in ("Cq", "D", "b_leg", "b_mod", "R1"):
        a, b = getattr(system, name), getattr(ref, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11 * max(1.0, np.abs(b).max()),
                                   err_msg=name)
    assert np.abs(system.b_leg[..., 1] - system.b_leg[..., 0]).max() > 1e-3   # inertia is in
