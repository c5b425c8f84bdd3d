"""The compiled kernel of the min-norm dynamics solve (issue 12) against its NumPy twin
(dynamics.solve_numpy) and, for contact patterns other than the gait's, against a plain dense
least-norm solve of the 342 unknowns."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from octopod import dynamics as D
from octopod import kernels

from helpers import scenario_system, waves


def test_the_extension_is_built_and_used():
    """No silent fallback: the test environment has the compiled kernel, and dynamics.solve uses
    it by default."""
    from octopod import _nekernel  # noqa: F401  (ImportError here: `pip install -e .` not run)
    assert kernels.AVAILABLE
    sc, robot, m, sl, kin, system = scenario_system(every=400)
    x, ratio = kernels.solve(system)
    assert np.array_equal(D.solve(system), x)
    assert not np.array_equal(D.solve_numpy(system), x)      # another computation, round-off
    assert (ratio > 1e-4).all() and (ratio <= 1).all()


def _agree(x, xr, small=2e-14, big=1e-10, top=1e-12):
    """Round-off agreement: every unknown to ``small`` of the sample's largest (per mode), those
    above 1e-4 of it to ``big`` relative, those above 1e-1 of it to ``top`` relative. (1e-12
    relative down at 1e-4 of the largest is below the round-off of either solver: the NumPy
    solver and the dense SVD reference differ by ≈ 6e-11 relative there.)"""
    scale = np.abs(xr).max(axis=1, keepdims=True)
    err = np.abs(x - xr)
    b = np.abs(xr) > 1e-4 * scale
    t = np.abs(xr) > 1e-1 * scale
    assert (err / scale).max() <= small
    assert (err[b] / np.abs(xr)[b]).max() <= big
    assert (err[t] / np.abs(xr)[t]).max() <= top


@pytest.mark.parametrize("text,every", [(None, 1), (waves(20.0, 10.0), 1)],
                         ids=["default", "waves"])
def test_kernel_matches_the_numpy_solver(tmp_path, text, every):
    sc, robot, m, sl, kin, system = scenario_system(tmp_path, text, every)
    x = kernels.solve(system)[0]
    xn = D.solve_numpy(system)
    assert np.isfinite(x).all()
    _agree(x, xn)
    assert np.abs(xn).max() > 1.0          # forces of newtons: not an all-zero agreement


def _dense_any_contact(system):
    """A (n, 303 + 3 × swing, 342) and b of the samples, the swing-foot rows from the contact
    (dynamics.dense with its fixed count of swing feet lifted), and their least-norm x."""
    six = D.System(system.Q, system.Cq, system.D, system.b_leg, system.b_mod,
                   np.tile([True, True, True, False, True, True, True, False], (len(system), 1)),
                   system.R1)
    A6, b6 = D.dense(six)
    xs = []
    for s in range(len(system)):
        swing = np.flatnonzero(~system.contact[s])
        rows = [np.eye(D.N_COLS)[D.N_LEG * i + c] for i in swing for c in D._FOOT_F]
        A = np.vstack([A6[s, :D.N_BAL + 51]] + ([np.array(rows)] if rows else []))
        b = np.vstack([b6[s, :D.N_BAL + 51], np.zeros((len(rows), 2))])
        x, _, rank, _ = scipy.linalg.lstsq(A, b, lapack_driver="gelsd")
        assert rank == len(A)
        xs.append(x)
    return np.array(xs)


PATTERNS = {"all eight": [1, 1, 1, 1, 1, 1, 1, 1],
            "one swing": [1, 1, 0, 1, 1, 1, 1, 1],
            "two per module": [0, 1, 0, 1, 1, 0, 1, 0],
            "two in module 2": [1, 1, 1, 1, 0, 1, 0, 1],
            "gait's pair moved": [1, 0, 1, 1, 1, 1, 0, 1]}


@pytest.mark.parametrize("pattern", list(PATTERNS.values()), ids=list(PATTERNS))
def test_kernel_solves_any_contact_pattern(pattern):
    """A stance leg has 8 reduced unknowns, a swing leg 5: any support set is the same 28-row
    reduced problem. Checked against a dense least-norm solve (SVD) on the default run's samples,
    to the round-off of a system conditioned as these are (the dense A's cond ≈ 150)."""
    sc, robot, m, sl, kin, system = scenario_system(every=500)
    sub = system.take(slice(None))
    sub.contact = np.tile(np.array(pattern, bool), (len(sub), 1))
    x, ratio = kernels.solve(sub)
    xr = _dense_any_contact(sub)
    assert (ratio > 1e-5).all()
    _agree(x, xr, small=1e-12, big=1e-9, top=1e-11)
    swing = np.flatnonzero(~sub.contact[0])
    foot = x[:, :8 * D.N_LEG].reshape(len(sub), 8, 7, 6, 2)[:, :, D._J["foot"], :3]
    assert (foot[:, swing] == 0.0).all()
    assert (np.abs(foot[:, np.flatnonzero(sub.contact[0]), 2]) > 1.0).all()   # all carry


def test_a_module_on_one_foot_is_a_rank_loss():
    """Module 1 on a single foot: nothing balances its moment about the line from that foot to
    the spherical joint — the kernel reports the rank loss (any pattern reaches it)."""
    sc, robot, m, sl, kin, system = scenario_system(every=500)
    sub = system.take(slice(None))
    sub.contact = np.tile(np.array([0, 0, 1, 0, 1, 1, 1, 1], bool), (len(sub), 1))
    assert (kernels.solve(sub)[1] < 1e-12).all()        # 0 where Cholesky fails, else ~1e-17
    with pytest.raises(D.RankError, match=r"sample 0 \(t = 0\.0000 s\).*loses rank"):
        D.solve(sub, t=m.t[sl])


@pytest.mark.parametrize("kernel", [True, False], ids=["kernel", "numpy"])
def test_rank_loss_names_the_sample_in_both_solvers(kernel):
    """A leg whose loop-closing and foot wrenches vanish from its terminal link's balance leaves
    the system without full row rank: both solvers say where, neither returns garbage."""
    sc, robot, m, sl, kin, system = scenario_system(every=1)
    sub = system.take(slice(100, 104))
    Q = dict(sub.Q)
    for key in (("12", "21"), ("12", "foot")):
        Q[key] = Q[key].copy()
        Q[key][2, 3] = 0.0
    broken = D.System(Q, sub.Cq, sub.D, sub.b_leg, sub.b_mod, sub.contact, sub.R1)
    with pytest.raises(D.RankError, match=r"sample 2 \(t = 1\.0200 s\).*loses rank"):
        D.solve(broken, t=m.t[100:104], kernel=kernel)
    D.solve(sub, t=m.t[100:104], kernel=kernel)         # the intact samples solve
    if kernel:
        x, ratio = kernels.solve(broken)
        assert ratio[2] == 0.0 and np.isnan(x[2]).all() and np.isfinite(x[[0, 1, 3]]).all()


def test_chunks_from_workers_are_the_same_columns():
    """Workers return each table as a few 2-D arrays (pipeline._pack): the parent gets back the
    same columns, in order, with their dtypes, as views it can adjust in place."""
    from octopod import pipeline as P
    from octopod.scenario import load_scenario, robot_for

    sc = load_scenario()
    robot = robot_for(sc)
    plan = P.make_plan(sc, robot)
    one = list(P.run_chunks(plan, jobs=1, chunk=256))[:8]
    plan = P.make_plan(sc, robot)
    two = list(P.run_chunks(plan, jobs=2, chunk=256))[:8]
    assert [c[:2] for c in one] == [c[:2] for c in two]
    for (_, _, a), (_, _, b) in zip(one, two):
        for ta, tb in ((a[0], b[0]), (a[1], b[1])):
            assert list(ta) == list(tb) and len(ta) > 400
            for k in ta:
                assert tb[k].dtype == ta[k].dtype and np.array_equal(ta[k], tb[k], equal_nan=True), k
    packed = P._pack(one[0][2][0])
    assert len(packed[1]) <= 3                       # float64, int8: a few buffers, not ~450


@pytest.mark.parametrize("text,every", [(None, 7), (waves(20.0, 10.0), 1)], ids=["default", "waves"])
def test_kernel_assembly_matches_the_numpy_assembly(tmp_path, text, every):
    """The legs' blocks by the compiled kernel against dynamics.assemble's NumPy code (itself
    tested against the world-frame reference of assemble_reference)."""
    sc, robot, m, sl, kin, system = scenario_system(tmp_path, text, every)
    args = [a[sl] for a in (m.poses, m.poses_d, m.poses_dd, m.feet, m.feet_d, m.feet_dd)]
    a = D.assemble(robot, *args, m.contact[sl], gravity=sc.gravity, kin=kin, kernel=False)
    b = D.assemble(robot, *args, m.contact[sl], gravity=sc.gravity, kin=kin, kernel=True)
    assert b.Q.keys() == a.Q.keys()
    for key in a.Q:
        np.testing.assert_allclose(b.Q[key], a.Q[key], rtol=0, atol=1e-15, err_msg=key)
    for name in ("Cq", "D", "b_leg", "b_mod", "R1", "contact", "normals"):
        x, y = getattr(b, name), getattr(a, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-14 * max(1.0, np.abs(y).max()),
                                   err_msg=name)
    assert np.abs(a.b_leg[..., 1] - a.b_leg[..., 0]).max() > 1e-3       # inertia is in


def test_compiled_module_blocks_match_the_numpy_twin():
    """The modules' part of the assembly by the kernel (kernels.module_blocks) against
    dynamics.module_blocks on random module motions (any orientation, rates and accelerations):
    the body-axes states, the spherical joint's blocks and both right-hand sides."""
    from octopod.kinematics import module_jets
    from octopod.model import load_robot
    robot = load_robot()
    rng = np.random.default_rng(7)
    pc, R = module_jets(*(rng.normal(size=(50, 2, 6)) for _ in range(3)))
    a = D.module_blocks(robot, pc, R, gravity=7.5)
    b = kernels.module_blocks(robot, pc, R, gravity=7.5)
    for x, y in zip((np.concatenate(a[0], -1), a[1], a[2]), b):
        assert x.shape == y.shape
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-13 * np.abs(x).max())
    assert np.abs(b[2][..., 1] - b[2][..., 0]).max() > 1e-3            # inertia is in
