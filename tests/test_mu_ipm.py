"""The interior-point method for the hard needed-friction problems (issue 15, its last point):
the compiled IPM (octopod._feaskernel.interior_point, route 10 of mu_sequence) against its NumPy
twin (feasibility._ipm_start, feasibility._mu_ipm) on the hard problems of the default run at
100 Hz (those the kernel without the IPM solves by Dinkelbach, routes 5 and 6), and
the kernel's sequence with the IPM against the one without it (the Dinkelbach route alone)."""

from __future__ import annotations

import numpy as np
import pytest

from octopod import _feaskernel as K
from octopod import feasibility as F

from test_mu_warm import _chunk_forces

HARD = (5, 6)          # the routes of HOW that end in Dinkelbach
IPM_ROUTE = 10


def _sequence_inputs(robot, st, contact, joint, normals, grf, f12):
    """mu_sequence's inputs for both modes (dynamic, then static), as the run's
    feasibility_columns builds them (one stance count: six feet throughout)."""
    n = len(contact)
    rows = np.arange(n)[:, None]
    n_st = int(contact[0].sum())
    assert (contact.sum(1) == n_st).all()
    legs = np.argsort(~contact, axis=1, kind="stable")[:, :n_st]
    run = np.cumsum(np.r_[True, (legs[1:] != legs[:-1]).any(-1)]) - 1
    nrm = normals[rows, legs]
    nrm = np.ascontiguousarray(nrm / np.linalg.norm(nrm, axis=-1, keepdims=True))
    fl = np.moveaxis(grf[rows, legs][..., [1, 0]], -1, 1).reshape(n, 2, -1)
    z0 = np.ascontiguousarray(np.concatenate([fl, np.moveaxis(f12[..., [1, 0]], -1, 1)], -1))
    p = np.ascontiguousarray(st.feet[rows, legs] - joint[:, None, :])
    mod = np.ascontiguousarray(np.asarray(robot.module_of_leg, dtype=np.int64)[legs])
    return p, mod, z0, nrm, run.astype(np.int64), np.ascontiguousarray(legs, dtype=np.int64)


def _sequence(args, ipm, chunk=None):
    """mu_sequence with or without the IPM, in chunks of ``chunk`` samples as the run computes
    it (each chunk's sequence starts anew; None: one sequence)."""
    old = K.set_ipm(ipm)
    n = len(args[0])
    chunk = chunk or n
    try:
        parts = [K.mu_sequence(*(a[s:s + chunk] for a in args)) for s in range(0, n, chunk)]
    finally:
        K.set_ipm(old)
    return tuple(np.concatenate([q[j] for q in parts]) for j in range(4))


@pytest.fixture(scope="module")
def runs():
    """The default run at 100 Hz (4 001 samples), its kernel inputs and the kernel's results
    without and with the IPM, in the run's chunks (pipeline.chunk_size: 512 samples, each
    chunk's sequence starting anew, as the run computes it).  (The IPM's route changes
    witnesses, hence the neighbours downstream; measured with the modes in the other order,
    static first: one problem certified without the IPM, sample 3400's static mode, where
    Newton from the IPM's point does not certify — round-off decides there: from its 1e-5
    point with the forces recomputed in NumPy it does — and Dinkelbach from the changed
    neighbour neither, ends as the IPM's bound, 2.7e-9 above.)"""
    from octopod.pipeline import chunk_size
    robot, system, st, contact, joint, normals, grf, f12 = _chunk_forces(0, 4001, rate=100)
    args = _sequence_inputs(robot, st, contact, joint, normals, grf, f12)
    size = chunk_size(len(contact))
    return args, _sequence(args, False, size), _sequence(args, True, size)


def _hard_problems(args, res, every=1):
    """The problems the kernel without the IPM sends to Dinkelbach, each with the start
    solve_one gives the IPM: the neighbour's (the mode's last solved problem's) witness forces
    where it is of the same phase (the same stance legs), or none (the solver's forces)."""
    p, mod, z0, nrm, run, legs = args
    mu, f, st, how = res
    out = []
    for b, lane in list(zip(*np.nonzero(np.isin(how, HARD))))[::every]:
        fs = None
        prev = np.flatnonzero(np.isfinite(mu[:b, lane]))
        if len(prev) and run[prev[-1]] == run[b]:
            nb = prev[-1]
            fs = z0[b, lane, :3 * p.shape[1]].reshape(-1, 3).copy()
            for i in range(p.shape[1]):
                j = np.flatnonzero(legs[nb] == legs[b, i])
                if len(j):
                    fs[i] = f[nb, lane, j[0]]
        out.append((b, lane, fs))
    return out


def test_compiled_ipm_agrees_with_its_numpy_twin(runs):
    args, off, on = runs
    p, mod, z0, nrm, run, legs = args
    hard = _hard_problems(args, off, every=4)
    assert len(hard) >= 100                         # (measured: 123, a fourth of 489)
    same_it, tight, close, reached = 0, 0, 0, 0
    for b, lane, fs in hard:
        st, it, cold, xs, zs, x, z = K.interior_point(p[b], mod[b], z0[b, lane], nrm[b], fs,
                                                      F.IPM_SWITCH)
        scale, f0s, Fy, a, bb, cc, Dm, _, _ = K.problem(p[b], mod[b], z0[b, lane], nrm[b])
        D = F._IpmData(a, bb, cc, Dm)
        if cold:
            y0 = np.zeros(D.k)
        else:
            y0 = np.linalg.lstsq(Fy.reshape(-1, D.k), (fs / scale - f0s).ravel(), rcond=None)[0]
        start = F._ipm_start(D, y0)
        assert (start is None) == (st == -3)
        if start is None:
            continue
        # the same start to round-off: x, z strictly inside the cones, Σ z_i0 f_n,i = 1
        assert np.abs(start[0] - xs).max() < 1e-9 * (1.0 + np.abs(xs).max())
        assert np.abs(start[1] - zs).max() < 1e-9 * (1.0 + np.abs(zs).max())
        u, fn = D.u(xs)
        assert (F._jdet(u) > 0).all() and (u[:, 0] > 0).all() and (F._jdet(zs) > 0).all()
        assert np.sum(zs[:, 0] * fn) == pytest.approx(1.0, rel=1e-12)
        st2, x2, z2, it2 = F._mu_ipm(D, *start, tol=F.IPM_SWITCH)
        assert st2 == st
        same_it += it == it2
        if st == 1:
            reached += 1
            # both at the tolerance: relative gap and dual residual below it, z in its cones
            gaps = []
            for xx, zz in ((x, z), (x2, z2)):
                u, fn = D.u(xx)
                assert (F._jdet(u) > 0).all() and (F._jdet(zz) > 0).all()
                gaps.append(np.sum(u * zz))
                assert gaps[-1] < F.IPM_SWITCH * max(xx[-1], 1e-6)
                rd = -np.einsum("cij,ci->j", D.jac(xx), zz)
                rd[-1] += 1.0
                assert np.abs(rd).max() < F.IPM_SWITCH
            # both points are at the tolerance, so their μ agree to within their duality gaps
            # (each is within its gap above the optimum; late steps differ by round-off: μ
            # itself is only determined to about the gap there; measured on all 489: at most
            # 0.78 of the two gaps)
            rel = abs(x[-1] - x2[-1]) / x2[-1]
            assert rel <= (gaps[0] + gaps[1]) / x2[-1]
            tight += rel < 1e-6
            close += rel < 1e-9
    # measured (the kernel's routes of the seventh session): the same iteration count on 122 of
    # 123, 123 at the tolerance, μ to 1e-6 on 122 and to 1e-9 on 111 of them (on all 489: 485
    # to 1e-6, 436 to 1e-9, at most 8.4e-6 apart; round-off grows in the last, regularized
    # steps, where the δI added to M is large)
    assert same_it >= 0.9 * len(hard)
    assert reached >= 0.9 * len(hard)
    assert tight >= 0.95 * reached
    assert close >= 0.8 * reached


def test_ipm_then_newton_certifies_the_kernels_values(runs):
    """From the IPM's point, Newton's NumPy twin (feasibility._mu_newton) certifies the value the
    kernel certified by Dinkelbach then Newton, exactly."""
    args, off, on = runs
    p, mod, z0, nrm, run, legs = args
    hard = _hard_problems(args, off, every=4)
    certified = 0
    for b, lane, fs in hard:
        st, it, cold, xs, zs, x, z = K.interior_point(p[b], mod[b], z0[b, lane], nrm[b], fs,
                                                      F.IPM_SWITCH)
        if st != 1:
            continue
        scale, f0s, Fy, a, bb, cc, Dm, _, _ = K.problem(p[b], mod[b], z0[b, lane], nrm[b])
        f_ipm = (f0s + np.einsum("cik,k->ci", Fy, x[:-1])) * scale
        cert, mu, y = F._mu_newton((f0s * scale)[None], Fy[None], nrm[b][None], f_ipm[None],
                                   np.array([x[-1]]))
        # the compiled route (ipm_newton: the same IPM, the kernel's Newton, three rules for the
        # kinds of feet) certifies where the twin does, the same value
        ok_k, mu_k, f_k = K.interior_point_newton(p[b], mod[b], z0[b, lane], nrm[b], fs)
        if not cert[0]:
            continue
        certified += 1
        assert ok_k == 1 and mu_k == pytest.approx(mu[0], rel=1e-9)
        # the IPM's point is strictly feasible: its μ is an attained upper bound
        assert x[-1] >= mu[0] * (1 - 1e-12)
        if off[2][b, lane] == 1:
            assert mu[0] == pytest.approx(off[0][b, lane], rel=1e-9)
        else:                                       # Dinkelbach's bound: never below the optimum
            assert mu[0] <= off[0][b, lane] * (1 + 1e-12)
    assert certified >= 0.85 * len(hard)          # (measured: 74 of 82)


def test_sequence_with_the_ipm_keeps_the_certified_values(runs):
    args, off, on = runs
    p, mod, z0, nrm, run, legs = args
    mu0, f0, st0, how0 = off
    mu1, f1, st1, how1 = on
    assert not np.isin(how0, [IPM_ROUTE]).any()
    n_ipm = int((how1 == IPM_ROUTE).sum())
    assert n_ipm >= 0.85 * np.isin(how0, HARD).sum()        # (measured: 308 of 326)
    # status 1 not fewer, no problem left unsolved that was solved
    assert (st1 == 1).sum() >= (st0 == 1).sum()
    assert ((st1 > 0) | (st0 == 0)).all()
    # certified in both: the same μ (a certified μ is exact)
    both = (st0 == 1) & (st1 == 1)
    assert np.abs(mu1[both] - mu0[both]).max() <= 1e-9 * np.abs(mu0[both]).max()
    pos = both & (mu0 > 0)
    assert (np.abs(mu1[pos] - mu0[pos]) <= 1e-9 * mu0[pos]).all()
    # certified now, a bound before: at or below the bound
    new = (st0 == 2) & (st1 == 1)
    assert (mu1[new] <= mu0[new] * (1 + 1e-12)).all()
    # a bound in both: the IPM's attained point (route 11) below Dinkelbach's bound (measured:
    # all 21, 4.8e-7 … 8.9e-7 lower)
    bnd = (st0 == 2) & (st1 == 2)
    assert bnd.any() and (how1[bnd] == 11).all()
    assert (mu1[bnd] < mu0[bnd]).all()
    # the witnesses: balanced (the module balances' null space) and in the cones of their μ
    for b, lane in zip(*np.nonzero(st1 > 0)):
        scale, f0s, Fy, a, bb, cc, Dm, Nf, _ = K.problem(p[b], mod[b], z0[b, lane], nrm[b])
        f = f1[b, lane] / scale
        y = np.linalg.lstsq(Fy.reshape(-1, Fy.shape[-1]), (f - f0s).ravel(), rcond=None)[0]
        assert np.abs(f0s + np.einsum("cik,k->ci", Fy, y) - f).max() < 1e-9
        fn = (nrm[b] * f).sum(-1)
        ft = np.linalg.norm(f - fn[:, None] * nrm[b], axis=-1)
        assert (ft - mu1[b, lane] * fn).max() <= 1e-9
        assert fn.min() >= -1e-9


def test_the_compiled_settings_are_the_twins():
    """The kernel's IPM_* and feasibility's are two copies (one compiled, one NumPy): equal."""
    from octopod import _feaskernel as K
    from octopod import feasibility as F
    opts = K.ipm_options()
    assert opts == {k: getattr(F, k) for k in opts}
