"""The compiled needed friction (octopod._feaskernel.mu_sequence, the production path of
feasibility.mu_required) against its NumPy twin (the same Newton method and certificate,
feasibility._mu_newton) and Clarabel on the dense 342-unknown problem, on consecutive samples of
the default run."""

from __future__ import annotations

import numpy as np
import pytest

from octopod import dynamics as D
from octopod import feasibility as F
from octopod._feaskernel import mu_sequence, problem
from octopod.constrained import clarabel_feasible

from helpers import assert_mu_tight
from test_mu_warm import _chunk_forces


@pytest.fixture(scope="module")
def chunk():
    robot, system, st, contact, joint, normals, grf, f12 = _chunk_forces(560, 660)
    A, b = D.dense(system)
    return robot, st, contact, joint, normals, grf, f12, A, b


def _inputs(robot, st, contact, joint, normals, grf, f12, mode):
    n = len(contact)
    rows = np.arange(n)[:, None]
    n_st = int(contact[0].sum())
    legs = np.argsort(~contact, axis=1, kind="stable")[:, :n_st]
    run = np.cumsum(np.r_[True, (legs[1:] != legs[:-1]).any(-1)]) - 1
    nrm = normals[rows, legs]
    nrm = np.ascontiguousarray(nrm / np.linalg.norm(nrm, axis=-1, keepdims=True))
    z0 = np.ascontiguousarray(np.concatenate([grf[rows, legs, :, mode].reshape(n, -1),
                                              f12[:, :, mode]], 1))
    p = np.ascontiguousarray(st.feet[rows, legs] - joint[:, None, :])
    mod = np.ascontiguousarray(np.asarray(robot.module_of_leg, dtype=np.int64)[legs])
    return p, mod, z0, nrm, run.astype(np.int64), np.ascontiguousarray(legs, dtype=np.int64)


def test_null_space_is_that_of_the_module_balances(chunk):
    robot, st, contact, joint, normals, grf, f12, A, b = chunk
    p, mod, z0, nrm, run, legs = _inputs(robot, st, contact, joint, normals, grf, f12, 1)
    M, _ = F.module_balance(st.feet, joint, contact, robot.module_of_leg)
    for k in (0, 37, 99):
        for blocks in (True, False):
            scale, f0s, Fy, a, bb, cc, Dm, N12, used = problem(p[k], mod[k], z0[k], nrm[k],
                                                               blocks)
            assert used == blocks                 # (3 + 3 stance feet: by modules)
            _assert_null_space(M[k], Fy, N12)
            assert np.abs(a - (nrm[k] * f0s).sum(-1)).max() < 1e-15
            assert scale * f0s == pytest.approx(z0[k, :f0s.size].reshape(-1, 3), rel=1e-15)


def _assert_null_space(M, Fy, N12):
    """(Fy; N12) is an orthonormal basis of the null space of the module balances M."""
    c, kk = Fy.shape[0], Fy.shape[-1]
    assert kk == 3 * c + 3 - 12
    N = np.concatenate([Fy.reshape(3 * c, kk), N12])
    assert np.abs(N.T @ N - np.eye(kk)).max() < 1e-12
    assert np.abs(M @ N).max() < 1e-12 * (1.0 + np.abs(M).max())


def test_null_space_by_modules_and_by_one_qr():
    """The module-by-module null space (each module ≥ 3 feet not on a line) and the one-QR
    fallback (a module with fewer feet, or its feet on a line) are orthonormal bases of the
    module balances' null space, for random stances of 4 to 8 feet (a module's feet on a line
    or up to 1e-8 m from one included)."""
    rng = np.random.default_rng(12)
    seen = set()
    for trial in range(400):
        c = int(rng.integers(4, 9))
        mod = np.sort(rng.integers(0, 2, size=c))
        p = rng.normal(size=(c, 3)) * [0.4, 0.4, 0.1]
        if trial % 5 in (0, 1) and (mod == 0).sum() >= 3:
            sel = np.flatnonzero(mod == 0)       # module 1's feet on a line, or nearly
            p[sel] = p[sel[0]] + np.outer(rng.normal(size=len(sel)), [1.0, 0.5, 0.0])
            if trial % 5 == 1:
                p[sel[-1], 2] += 10.0 ** -rng.integers(2, 9)
        nrm = np.tile([0.0, 0.0, 1.0], (c, 1))
        z0 = rng.normal(size=3 * c + 3)
        feet = p[None]
        contact = np.ones((1, c), bool)
        M, _ = F.module_balance(feet, np.zeros((1, 3)), contact, mod)
        for blocks in (True, False):
            out = problem(np.ascontiguousarray(p), mod.astype(np.int64), z0, nrm, blocks)
            _assert_null_space(M[0], out[2], out[7])
            seen.add((blocks, out[8]))
    assert seen == {(True, True), (True, False), (False, False)}
    with pytest.raises(ValueError):
        problem(np.ascontiguousarray(p), np.full(len(p), 2, np.int64), z0, nrm)


@pytest.mark.parametrize("mode", [0, 1])
def test_kernel_agrees_with_its_numpy_twin_and_clarabel(chunk, mode):
    robot, st, contact, joint, normals, grf, f12, A, b = chunk
    args = _inputs(robot, st, contact, joint, normals, grf, f12, mode)
    mu, f, status, _ = mu_sequence(*args)
    n = len(mu)
    assert (status > 0).all()
    assert (status == 1).sum() >= 0.85 * n     # certified exact by Newton (a hard stretch here)
    # the NumPy twin from the kernel's own witness: the same certified optimum
    p, mod, z0, nrm, run, legs = args
    one = np.flatnonzero((status == 1) & (mu > 1e-9))       # (not the zero test's μ = 0)
    M, _ = F.module_balance(st.feet, joint, contact, robot.module_of_leg)
    Q, _ = np.linalg.qr(np.swapaxes(M, -1, -2), mode="complete")
    c = legs.shape[1]
    Fy = Q[:, :3 * c, 12:].reshape(n, c, 3, -1)
    f0 = z0[:, :3 * c].reshape(n, c, 3)
    cert = np.zeros(len(one), bool)
    mu_np = np.full(len(one), np.nan)
    for near in (1e-6, 1e-3, 1e-2, 1e-1):          # the start rule's closeness (see _mu_newton)
        todo = np.flatnonzero(~cert)
        if not len(todo):
            break
        ok, m_, _ = F._mu_newton(f0[one[todo]], Fy[one[todo]], nrm[one[todo]], f[one[todo]],
                                 mu[one[todo]], near=near)
        cert[todo[ok]], mu_np[todo[ok]] = True, m_[ok]
    assert cert.mean() > 0.95
    assert np.abs(mu_np[cert] - mu[one][cert]).max() <= 1e-12 * mu[one].max()
    # mu_required reports the same uncertified problems (its ``bound`` list)
    ub = []
    via = F.mu_required(st.feet, joint, contact, normals, grf[..., mode], f12[..., mode],
                        robot.module_of_leg, run=np.zeros(n, int), bound=ub)[0]
    assert (ub[0] == (status == 2)).all() and np.array_equal(via, mu)
    # never above the NumPy path (an attained upper bound too), the witness in its cone
    ref = F.mu_required(st.feet, joint, contact, normals, grf[..., mode], f12[..., mode],
                        robot.module_of_leg, run=np.zeros(n, int), kernel="numpy")[0]
    assert (mu <= ref * (1 + 1e-10) + 1e-12).all()        # (μ = 0 to round-off alike)
    fn = (f * nrm).sum(-1)
    ft = np.linalg.norm(f - fn[..., None] * nrm, axis=-1)
    assert (ft <= mu[:, None] * fn + 1e-9 * np.abs(f).max()).all()
    # balanced: the module balances hold for the witness as for the solver's forces
    zw = np.concatenate([f.reshape(n, -1), z0[:, 3 * c:]], 1)
    # (F_12 of the witness is not returned: compare the feet's part through the null space)
    dz = (zw - z0)[:, :3 * c]
    coef = np.linalg.lstsq(Fy[5].reshape(3 * c, -1), dz[5], rcond=None)[0]
    assert np.abs(Fy[5].reshape(3 * c, -1) @ coef - dz[5]).max() < 1e-9 * np.abs(z0).max()
    # tight on the full problem (Clarabel), certified and uncertified problems alike
    pos = np.flatnonzero(mu > 1e-9)
    picks = {int(np.argmax(mu)), int(pos[0]), int(pos[len(pos) // 2]),
             int(pos[np.argmin(mu[pos])])}
    picks |= set(np.flatnonzero(status == 2)[:2].tolist())
    for k in picks:
        assert_mu_tight(A[k], b[k, :, mode], normals[k], contact[k], mu[k], k)


def test_kernel_certifies_zero_friction_at_rest():
    robot, system, st, contact, joint, normals, grf, f12 = _chunk_forces(600, 640)
    mu, f, status, _ = mu_sequence(*_inputs(robot, st, contact, joint, normals, grf, f12, 0))
    zero = np.flatnonzero(mu <= 1e-12)
    assert len(zero) > len(mu) // 4 and (status[zero] == 1).all()
    A, b = D.dense(system)
    for k in zero[[0, -1]]:
        stance = np.flatnonzero(contact[k])
        assert clarabel_feasible(A[k], b[k, :, 0], normals[k], stance, 1e-9)[0] in (
            "Solved", "AlmostSolved")


def test_a_singular_barrier_hessian_is_not_a_failure():
    """At 1 kHz, samples 10551–10561 of the default run, static mode: μ_required falls to 1e-5;
    from the fifth sample's cold start, Dinkelbach's barrier Hessian turns singular on the last
    one (the cones are thin), which left it unsolved (for the slow NumPy path, whose value there
    is 11× too high). Now the kernel solves it: no higher than the value of a longer history
    (and within 1e-6 of it where that one is certified), feasible on the full problem (Clarabel)
    at μ (1 + 1e-6) and infeasible at μ (1 − 1e-2) (at this μ Clarabel cannot tell 1e-3 apart:
    "AlmostSolved" there).  Certified or an attained bound: which of the two is decided by
    round-off there (inputs moved by ±1 ulp at random left it certified in 21 of 200 trials;
    NumPy 1.26's give the bound, 5e-7 above the certified value), so the test takes either."""
    def last(start):
        robot, system, st, contact, joint, normals, grf, f12 = _chunk_forces(start, 10562, 1000)
        mu, _, status, _ = mu_sequence(*_inputs(robot, st, contact, joint, normals, grf, f12, 0))
        return mu, status, system, contact, normals
    mu, status, system, contact, normals = last(10551)
    assert (status > 0).all()
    bound, status_long, *_ = last(10500)
    # (an attained bound or certified: to the certificate's tolerance on μ, 1e-10 (1 + μ))
    assert status_long[-1] > 0 and mu[-1] <= bound[-1] + 1e-10 * (1 + bound[-1])
    if status_long[-1] == 1:
        assert mu[-1] <= bound[-1] * (1 + 1e-6)
    assert 5e-6 < mu[-1] < 2e-5
    A, b = D.dense(system)
    stance = np.flatnonzero(contact[-1])
    ok, _ = clarabel_feasible(A[-1], b[-1, :, 0], normals[-1], stance, mu[-1] * (1 + 1e-6))
    no, _ = clarabel_feasible(A[-1], b[-1, :, 0], normals[-1], stance, mu[-1] * (1 - 1e-2))
    assert ok in ("Solved", "AlmostSolved") and no == "PrimalInfeasible"


def test_modes_solved_together_equal_modes_solved_apart(chunk):
    """mu_sequence with both dynamics modes of each sample (one null space per sample; a mode's
    new phase may start from the other mode's optimum) gives the values of one mode at a time:
    the same certified optimum to round-off, tight on the full problem (Clarabel) where it came
    from the other mode."""
    robot, st, contact, joint, normals, grf, f12, A, b = chunk
    apart = [mu_sequence(*_inputs(robot, st, contact, joint, normals, grf, f12, mode))
             for mode in (1, 0)]
    p, mod, _, nrm, run, legs = _inputs(robot, st, contact, joint, normals, grf, f12, 1)
    z0 = np.stack([_inputs(robot, st, contact, joint, normals, grf, f12, mode)[2]
                   for mode in (1, 0)], 1)
    mu, f, status, how = mu_sequence(p, mod, z0, nrm, run, legs)
    assert mu.shape == status.shape == (len(p), 2) and f.shape == (len(p), 2) + p.shape[1:]
    assert (status > 0).all()
    for j, (mu_j, f_j, st_j, _) in enumerate(apart):
        both = (status[:, j] == 1) & (st_j == 1)
        assert both.mean() > 0.85
        assert np.abs(mu[both, j] - mu_j[both]).max() <= 1e-10 * mu_j.max()
    # the witness forces are balanced and in the cones of their μ (static mode: lane 1)
    fn = (f * nrm[:, None]).sum(-1)
    ft = np.linalg.norm(f - fn[..., None] * nrm[:, None], axis=-1)
    assert (ft <= mu[..., None] * fn + 1e-9 * np.abs(f).max()).all()
    other = np.flatnonzero(np.isin(how[:, 1], (8, 9)) & (mu[:, 1] > 1e-9))
    assert len(other)                       # (the chunk has a new phase: a route-8 start)
    for k in other[:2]:
        assert_mu_tight(A[k], b[k, :, 0], normals[k], contact[k], mu[k, 1], k)


def _same(a, b, tol=1e-12):
    """Equal to round-off (relative to the largest finite value), NaN and ±inf alike."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.array_equal(np.isposinf(a), np.isposinf(b))
    assert np.array_equal(np.isneginf(a), np.isneginf(b))
    fin = np.isfinite(b)
    scale = max(1.0, np.abs(b[fin]).max()) if fin.any() else 1.0
    assert np.abs(a[fin] - b[fin]).max(initial=0.0) <= tol * scale


def test_sequence_inputs_equal_their_numpy_reference(chunk):
    """The compiled sequence's inputs (_feaskernel.sequence_inputs: stance legs, phases, feet
    from the joint, unit normals, forces in leg order, unloaded feet) equal their NumPy code
    (feasibility._sequence_inputs_numpy) bit for bit: on a chunk of the default run (both modes)
    and on random stances (six of eight feet, tilted normals, strided views as inputs, a stance
    change and a relabelled run, feet unloaded by a mode's forces)."""
    from octopod._feaskernel import sequence_inputs
    robot, st, contact, joint, normals, grf, f12, A, b = chunk
    mod = np.asarray(robot.module_of_leg, dtype=np.int64)
    rng = np.random.default_rng(7)
    n, L = 300, 8
    cont = np.zeros((n, L), bool)
    for s in range(n):
        cont[s, rng.choice(L, 6, replace=False) if s >= 150 else [0, 1, 3, 4, 6, 7]] = True
    forces = rng.normal(size=(n, L, 3, 4))[..., ::2] * 10.0         # a strided view (M = 2)
    forces[:, :, 2] += 60.0                                          # pushing, about the normals
    forces[::7, 3, :, 1] = 0.0                          # leg 4 unloaded in mode 1, every 7th
    forces[100:150:10, 0, 2, 0] = -5.0                  # leg 1 pulling in mode 0
    cases = [(st.feet, joint, contact, normals, grf, f12, np.zeros(len(contact), np.int64)),
             (rng.normal(size=(n, L, 3)), rng.normal(size=(n, 3)), cont,
              rng.normal(size=(n, L, 3)) * 0.1 + [0.0, 0.0, 1.0], forces,
              rng.normal(size=(n, 3, 2)), np.repeat(np.arange(6), 50))]
    for feet, jt, ct, nr, fo, f2, run in cases:
        ref = F._sequence_inputs_numpy(feet, jt, ct, nr, fo, f2, mod, run)
        got = sequence_inputs(np.asarray(feet, float), jt, ct.view(np.uint8), nr, fo, f2, mod,
                              run)
        for a, r in zip(got, ref):
            assert a.shape == r.shape and a.dtype.kind == r.dtype.kind
            assert np.array_equal(a, r)
    unl = got[-1][:150]                                  # (leg 4 in stance there)
    assert unl[::7, 1].all() and unl[100:150:10, 0].all()
    assert unl.sum() == len(unl[::7]) + 5                 # nowhere else
    # a new phase at every change of label or of stance legs (counted here sample by sample)
    new = [s for s in range(1, n) if run[s] != run[s - 1] or (cont[s] != cont[s - 1]).any()]
    assert len(new) > 100 and got[4][-1] == len(new)
    assert (np.flatnonzero(np.diff(got[4])) + 1).tolist() == new
    with pytest.raises(ValueError, match="one stance count"):
        bad = cont.copy()
        bad[5, :] = True
        sequence_inputs(np.asarray(feet, float), jt, bad.view(np.uint8), nr, fo, f2, mod, run)


def test_contact_columns_equal_their_numpy_reference():
    """The compiled friction use, normal forces and centres of pressure
    (_feaskernel.contact_columns) equal feasibility.friction_use / centre_of_pressure on random
    stances: feet unloaded (‖f‖ below UNLOADED_N), pulling, in swing; tilted normals; modules
    with no, one or several stance feet; non-finite centres where no force acts."""
    from octopod._feaskernel import contact_columns
    rng = np.random.default_rng(15)
    n, L = 3000, 8
    mod = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    feet = rng.normal(size=(n, L, 3)) * [0.4, 0.4, 0.05]
    grf = rng.normal(size=(n, L, 3, 2)) * 20.0 + np.array([0.0, 0.0, 60.0])[:, None] \
        * (rng.random((n, 1, 1, 1)) > 0.1)
    grf[rng.random((n, L)) < 0.05] *= 1e-9                        # unloaded feet
    normals = np.array([0.0, 0.0, 1.0]) + rng.normal(size=(n, L, 3)) * 0.2
    normals *= rng.uniform(0.5, 2.0, size=(n, L, 1))              # not unit length
    contact = rng.random((n, L)) < 0.7
    contact[:5, :4] = False                                       # a module without feet
    contact[5:10, 1:4] = False                                    # ... with one foot
    joint = rng.normal(size=(n, 3)) * 0.1
    f12 = rng.normal(size=(n, 3, 2)) * 30.0
    mu = 0.6
    use, fn, cop = contact_columns(feet, grf, normals, contact.astype(np.uint8), mod, joint,
                                   f12, mu, F.UNLOADED_N)
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    hgt = np.where(contact, feet[..., 2], 0.0).sum(1) / np.maximum(contact.sum(1), 1)
    with np.errstate(all="ignore"):
        for j in range(2):
            _same(use[..., j], F.friction_use(grf[..., j], normals, contact, mu))
            ref = (grf[..., j] * nrm).sum(-1)
            ref = np.where(np.linalg.norm(grf[..., j], axis=-1) < F.UNLOADED_N, 0.0, ref)
            _same(fn[..., j], np.where(contact, ref, np.nan))
        _same(cop[:, 0], F.centre_of_pressure(feet, grf[..., 0], contact, hgt))
        for j in range(2):
            sign = -1.0 if j == 0 else 1.0
            _same(cop[:, 1 + j], F.centre_of_pressure(feet, grf[..., 0], contact & (mod == j),
                                                      hgt, extra=(joint, sign * f12[..., 0])))
        _same(cop[:, 3], F.centre_of_pressure(feet, grf[..., 1], contact, hgt))
    assert (fn[contact] < 0).any() and (fn[contact] == 0).any() and np.isnan(use).any()
    with pytest.raises(ValueError):
        contact_columns(feet, grf, normals, contact.astype(np.uint8), mod + 1, joint, f12, mu,
                        F.UNLOADED_N)


def test_feasibility_columns_compiled_equal_numpy():
    """feasibility_columns with the compiled kernels equals its NumPy code (the margins and
    per-foot columns to round-off; the needed μ nowhere above the NumPy path's) on a chunk of
    the default run."""
    from octopod.pipeline import _feasibility, chunk_kinematics, chunk_system, make_plan
    from octopod.scenario import load_scenario, robot_for
    sc = load_scenario()
    plan = make_plan(sc, robot_for(sc))
    t, st, contact, kin, _, _ = chunk_kinematics(plan, 400, 700)
    x = D.solve(chunk_system(plan, t, st, contact, kin), t=t)
    a = _feasibility(plan, st, kin, contact, x, "both")
    b = _feasibility(plan, st, kin, contact, x, "both", "numpy")
    assert a.keys() == b.keys()
    for k in a:
        if k.startswith("mu_required"):
            assert (a[k] <= b[k] * (1 + 1e-10) + 1e-12).all()
            assert np.abs(a[k] - b[k]).max() <= 1e-3 * b[k].max()
        elif not k.startswith("_mu_bound"):
            _same(a[k], b[k])


def test_geometry_kept_while_the_feet_stay_equals_geometry_made_anew(chunk):
    """mu_sequence keeps each module's QR and internal forces from sample to sample while its
    stance feet stay where they are (block_nullspace's cache, moments about the module's first
    stance foot): the same certified optimum as the null space made anew at every sample, to
    round-off, on both modes of a chunk of the default run; and a foot moved within a phase
    (the cache's key) is not given the old geometry."""
    from octopod._feaskernel import geometry_reuse, set_geometry_cache
    robot, st, contact, joint, normals, grf, f12, A, b = chunk
    p, mod, _, nrm, run, legs = _inputs(robot, st, contact, joint, normals, grf, f12, 1)
    z0 = np.stack([_inputs(robot, st, contact, joint, normals, grf, f12, mode)[2]
                   for mode in (1, 0)], 1)
    # a foot of module 1 moved by 2 cm at one sample inside a phase (samples around it: the
    # same phase label), and back at the next
    j = next(i for i in range(5, len(run) - 5) if (run[i - 5:i + 6] == run[i]).all())
    p2 = p.copy()
    p2[j, 0, :2] += 0.02
    out = {}
    old = set_geometry_cache(True)
    try:
        for on in (True, False):
            set_geometry_cache(on)
            h0, m0 = geometry_reuse()
            out[on] = (mu_sequence(p, mod, z0, nrm, run, legs),
                       mu_sequence(p2, mod, z0, nrm, run, legs))
            hits, misses = np.subtract(geometry_reuse(), (h0, m0))
            if on:
                # the cache is used: most modules kept (all but a phase's first sample, and
                # the moved foot's sample and the one after it)
                assert hits > 0.8 * (hits + misses) and misses >= 2
            else:
                assert hits == misses == 0
    finally:
        set_geometry_cache(old)
    for k in range(2):
        (mu1, f1, s1, _), (mu0, f0, s0, _) = out[True][k], out[False][k]
        both = (s1 == 1) & (s0 == 1)
        assert both.mean() > 0.9
        assert np.abs(mu1[both] - mu0[both]).max() <= 1e-10 * max(1.0, mu0[both].max())
        # the witness forces of both are in the cones of their μ
        fn = (f1 * nrm[:, None]).sum(-1)
        ft = np.linalg.norm(f1 - fn[..., None] * nrm[:, None], axis=-1)
        assert (ft <= mu1[..., None] * fn + 1e-9 * np.abs(f1).max()).all()
    # the moved foot changed that sample's problem (else the key would not be tested)
    (mu_a, _, sa, _), (mu_b, _, sb, _) = out[False]
    assert sa[j].all() and sb[j].all() and np.abs(mu_b[j] - mu_a[j]).max() > 1e-4
    # its witness forces balance the moved geometry's modules as the solver's (z0) do: the
    # feet's total force (F_12 is internal to the robot) and each module's moment about the
    # joint (where F_12 acts)
    f_b = out[True][1][1][j]                                  # (2, c, 3)
    for ln in range(2):
        zf = z0[j, ln, :-3].reshape(-1, 3)
        tol = 1e-9 * np.abs(zf).max()
        assert np.abs(f_b[ln].sum(0) - zf.sum(0)).max() <= tol
        for m in (0, 1):
            sel = mod[j] == m
            assert np.abs(np.cross(p2[j][sel], f_b[ln][sel] - zf[sel]).sum(0)).max() <= tol


def test_warm_tries_that_give_up_early_lose_nothing():
    """A warm Newton try still far from converging after a few steps gives up (the interior
    point takes the problem over), and the warm tries are made again to the end where nothing
    after them certified: on the default run's first 1 000 samples at 100 Hz (both modes), the
    same certified optima as without the give-up, to round-off, as many of them, and the
    give-up did happen."""
    from octopod._feaskernel import set_warm_giveup
    from test_mu_ipm import _sequence_inputs
    robot, _, *rest = _chunk_forces(0, 1000, rate=100.0)
    args = _sequence_inputs(robot, *rest)
    out = {}
    old = set_warm_giveup(10 ** 6, 0.0)
    try:
        out["never"] = mu_sequence(*args)
        set_warm_giveup(*old)
        out["default"] = mu_sequence(*args)
        set_warm_giveup(0, 0.0)                 # every warm try gives up at once
        out["always"] = mu_sequence(*args)
    finally:
        set_warm_giveup(*old)
    mu0, _, s0, h0 = out["never"]
    for k in ("default", "always"):
        mu, f, s, how = out[k]
        assert (s == 1).sum() >= (s0 == 1).sum() - (0 if k == "default" else 2)
        both = (s == 1) & (s0 == 1)
        assert np.abs(mu[both] - mu0[both]).max() <= 1e-10 * max(1.0, mu0.max())
        # the uncertified bounds are within 1e-8 of the optimum the other found
        other = (s != 1) & (s0 == 1)
        assert (np.abs(mu[other] - mu0[other]) <= 1e-8 * max(1.0, mu0.max())).all()
    # the give-up happened: fewer problems by route 2, more by the interior point (route 10)
    for k in ("default", "always"):
        how = out[k][3]
        assert (how == 10).sum() > (h0 == 10).sum()
