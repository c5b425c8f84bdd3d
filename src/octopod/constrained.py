"""Physically constrained force distributions (``dynamics.md``, "Solution"): solutions of the
same Newton–Euler system with every stance foot pushing (a normal force of at least
``min_normal``) inside a friction pyramid of coefficient μ — of least norm (solver "friction") or
of least actuator torque (solver "torque", :func:`torque_weights`).

Per sample this is a convex quadratic program: min ½ xᵀWx s.t. A x = b, C x ≥ d.  On the reduced
problem of :func:`octopod.dynamics.reduce` (‖x‖² = ‖w‖² + const, Â w = r̂) the equalities are
eliminated exactly — w = w_p + Z y with w_p the minimum-norm solution and Z an orthonormal basis of
null(Â), so ‖w‖² = ‖w_p‖² + ‖y‖² (for W ≠ I a Cholesky change of variables gives the same form) —
which leaves a least-distance problem min ‖y‖² s.t. E y ≥ f, solved for all samples at once by a
primal-dual interior-point method (Mehrotra predictor–corrector) and polished on its active set.
Where the unconstrained solution already satisfies the cones, it is the answer.
:func:`solve_friction_reference` is the slow, obvious counterpart: the dense 342-unknown QP handed
to quadprog, one sample at a time.
"""

from __future__ import annotations

import numpy as np

from . import dynamics as D
from .errors import InputError

__all__ = ["solve_friction", "solve_friction_reference", "FrictionError", "cone_rows",
           "torque_weights", "TORQUE_REGULARIZATION"]


class FrictionError(InputError):
    """No force distribution satisfies the friction cone at some sample."""


def _tangents(nrm):
    """Two unit tangents orthogonal to unit normals (..., 3)."""
    ref = np.where(np.abs(nrm[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t1 = np.cross(nrm, ref)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return t1, np.cross(nrm, t1)


def cone_rows(normals, mu):
    """The five facets a of the friction pyramid of each foot, a·f ≥ (min_normal, 0, 0, 0, 0):
    n, μn ± t1, μn ± t2.  normals (..., 3) → (..., 5, 3)."""
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    t1, t2 = _tangents(nrm)
    return np.stack([nrm, mu * nrm + t1, mu * nrm - t1, mu * nrm + t2, mu * nrm - t2], -2)


def _ldp(E, f, tol=1e-10, iters=100):
    """min ½‖y‖² s.t. E y ≥ f for a batch: E (B, m, k), f (B, m). Primal-dual interior point.
    Returns y (B, k) and a per-problem flag of convergence."""
    B, m, k = E.shape
    ET = np.swapaxes(E, -1, -2)
    scale = 1.0 + np.abs(f).max(-1)                                      # (B,)
    y = np.zeros((B, k))
    s = np.maximum(-f, 1e-2 * scale[:, None])
    z = np.ones((B, m))
    eye = np.eye(k)
    done = np.zeros(B, bool)
    failed = np.zeros(B, bool)          # diverged (an infeasible problem): given up
    mv = lambda M, v: (M @ v[..., None])[..., 0]  # noqa: E731
    with np.errstate(all="ignore"):
        y, s, z, done, failed = _ipm_loop(E, ET, f, y, s, z, done, failed, eye, scale, tol,
                                          iters, m, mv)
    return _polish(E, f, y, s, z, done, scale, tol, mv)


def _ipm_loop(E, ET, f, y, s, z, done, failed, eye, scale, tol, iters, m, mv):
    def step_to_boundary(v, dv):
        ratio = np.where(dv < 0, -v / np.where(dv < 0, dv, -1.0), np.inf)
        return np.minimum(1.0, ratio.min(-1))

    for _ in range(iters):
        r_d = y - mv(ET, z)
        r_p = mv(E, y) - s - f
        mu = (s * z).sum(-1) / m
        done = ((np.abs(r_d).max(-1) <= tol * scale) & (np.abs(r_p).max(-1) <= tol * scale)
                & (mu <= tol * scale ** 2))
        failed |= ~(np.isfinite(y).all(-1) & np.isfinite(s).all(-1) & np.isfinite(z).all(-1)
                    & (z.max(-1) < 1e12 * scale))
        a = ~done & ~failed
        if not a.any():
            break
        Ea, ETa, sa, za, r_da, r_pa, mua = E[a], ET[a], s[a], z[a], r_d[a], r_p[a], mu[a]
        M = eye + ETa @ (Ea * (za / sa)[..., None])
        bad = ~np.isfinite(M).all((-1, -2))
        if bad.any():                                # diverging: give those problems up
            failed[np.flatnonzero(a)[bad]] = True
            M[bad] = eye

        def newton(rc):
            rhs = -r_da - mv(ETa, (rc + za * r_pa) / sa)
            dy = np.linalg.solve(M, rhs[..., None])[..., 0]
            ds = mv(Ea, dy) + r_pa
            dz = -(rc + za * ds) / sa
            return dy, ds, dz

        dy, ds, dz = newton(sa * za)
        ap, ad = step_to_boundary(sa, ds), step_to_boundary(za, dz)
        mu_aff = ((sa + ap[:, None] * ds) * (za + ad[:, None] * dz)).sum(-1) / m
        sigma = (mu_aff / mua) ** 3
        dy, ds, dz = newton(sa * za + ds * dz - (sigma * mua)[:, None])
        ap = np.minimum(1.0, 0.995 * step_to_boundary(sa, ds))
        ad = np.minimum(1.0, 0.995 * step_to_boundary(za, dz))
        y[a] += ap[:, None] * dy
        s[a] += ap[:, None] * ds
        z[a] += ad[:, None] * dz
    return y, s, z, done & ~failed, failed


def _polish(E, f, y, s, z, done, scale, tol, mv):
    # polish: with the active set the interior point found (z > s), the exact minimum-norm
    # solution of E_act y = f_act (pseudo-inverse: active facets may be dependent, e.g. all five
    # of a foot carrying no force); kept where it is primal and dual feasible
    if not done.any():
        return y, done
    idx = np.flatnonzero(done)
    act = s[idx] < z[idx]
    Em = E[idx] * act[..., None]
    yp = mv(np.linalg.pinv(Em, rcond=1e-12), f[idx] * act)
    lam = mv(np.linalg.pinv(np.swapaxes(Em, -1, -2), rcond=1e-12), yp)
    slack = tol * scale[idx, None]
    good = (mv(E[idx], yp) >= f[idx] - slack).all(-1) & (lam >= -slack).all(-1)
    y[idx[good]] = yp[good]
    return y, done


#: the weight of every unknown but the 24 actuator torques in the torque-optimal objective
TORQUE_REGULARIZATION = 1e-4


def torque_weights():
    """Diagonal weights of the torque-optimal objective Σ τ² + ε ‖x‖² over the 342 unknowns."""
    w = np.full(D.N_COLS, TORQUE_REGULARIZATION)
    for i in range(8):
        for joint, comp in (("j2", 5), ("j6", 4), ("j19", 4)):
            w[D.N_LEG * i + 6 * D.JOINTS.index(joint) + comp] += 1.0
    return w


def solve_friction(system: D.System, mu=0.5, min_normal=0.0, t=None, tol=1e-10, weights=None,
                   offset=0):
    """x (n, 342, 2) minimizing ½ xᵀ W x (W = diag(``weights``), default the identity: the
    minimum norm) with every stance foot's force in its friction pyramid and a normal force
    ≥ ``min_normal`` [N] (static [..., 0] and dynamic [..., 1]).  ``weights=torque_weights()``
    gives the torque-optimal distribution."""
    red = D.reduce(system)
    n = len(system)
    ne, nw, ns = red.n_eq, red.n_w, red.n_stance     # 28, 61, 6 with the default gait
    Q, R = np.linalg.qr(np.swapaxes(red.A, -1, -2), mode="complete")   # (n,61,61), (n,61,28)
    R1 = R[:, :ne]
    dg = np.abs(np.diagonal(R1, axis1=-2, axis2=-1))
    D._check_rank(dg.min(-1) / dg.max(-1), 1e-11, t, "the reduced system")
    Z = Q[:, :, ne:]                                                    # (n, 61, 33)
    w_p = Q[:, :, :ne] @ np.linalg.solve(np.swapaxes(R1, -1, -2), red.r)   # (n, 61, 2)
    # foot force of the stance leg at position k of w: f = L⁻ᵀ[5:8, 5:8] (v[5:8] − c[5:8])
    rows = np.arange(n)[:, None]
    legs = red.order[:, :ns]
    P = red.LiT[rows, legs][..., 5:, 5:]                                 # (n, 6, 3, 3)
    cg = red.c[rows, legs][..., 5:, :]                                   # (n, 6, 3, 2)
    F = cone_rows(system.normals[rows, legs], mu)                        # (n, 6, 5, 3)
    FP = F @ P                                                           # (n, 6, 5, 3)
    C = np.zeros((n, 5 * ns, nw))
    for k in range(ns):
        C[:, 5 * k:5 * k + 5, 8 * k + 5:8 * k + 8] = FP[:, k]
    lower = np.zeros((n, ns, 5, 2))
    lower[:, :, 0, :] = min_normal
    d = (lower + FP @ cg).reshape(n, 5 * ns, 2)
    E = C @ Z                                                            # (n, 30, 33)
    f = d - C @ w_p                                                      # (n, 30, 2)
    if weights is not None:
        # ½ xᵀWx with x = x_off + X w, w = w_p + Z y: ½ yᵀ Hy y + qyᵀ y + const; with Hy = L Lᵀ
        # and ỹ = Lᵀ y + L⁻¹ qy it is ½‖ỹ‖² again, under E L⁻ᵀ ỹ ≥ f + E L⁻ᵀ L⁻¹ qy
        X = D.expand(red, np.broadcast_to(np.eye(nw), (n, nw, nw)), affine=False)
        WX = np.asarray(weights, float)[:, None] * X
        H = np.swapaxes(X, -1, -2) @ WX                                  # (n, 61, 61)
        g = np.swapaxes(WX, -1, -2) @ D.expand(red, np.zeros((n, nw, 2)))
        ZT = np.swapaxes(Z, -1, -2)
        Li = np.linalg.inv(np.linalg.cholesky(ZT @ H @ Z))
        LiT = np.swapaxes(Li, -1, -2)
        qt = Li @ (ZT @ (H @ w_p + g))                                   # L⁻¹ qy, (n, 33, 2)
        E = E @ LiT
        f = f + E @ qt
    y, ok = _ldp(np.concatenate([E, E]), np.concatenate([f[..., 0], f[..., 1]]), tol=tol)
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0]) % n
        # sample counted over the whole run: ``offset`` is the chunk's first sample (issue 9)
        when = f"sample {k + offset}" + ("" if t is None else f" (t = {np.asarray(t)[k]:.4f} s)")
        raise FrictionError(f"{when}: no force distribution keeps every stance foot inside the "
                            f"friction cone (mu = {mu}, minimum normal force {min_normal} N)",
                            key="dynamics.friction", value=mu)
    y = np.stack([y[:n], y[n:]], -1)                                    # (n, 33, 2)
    if weights is not None:
        y = LiT @ (y - qt)
    return D.expand(red, w_p + Z @ y)


def solve_friction_reference(system: D.System, mu=0.5, min_normal=0.0, weights=None):
    """The same problem, dense, one sample at a time: the 342-unknown QP min ½ xᵀWx s.t. A x = b,
    C x ≥ d handed to quadprog (Goldfarb–Idnani active set; a test dependency). Slow; for tests."""
    import quadprog

    A, b = D.dense(system)
    m = D.row_counts(system)                 # each sample's rows (dense pads to the largest)
    n = len(A)
    x = np.zeros((n, D.N_COLS, 2))
    F = cone_rows(system.normals, mu)                                    # (n, 8, 5, 3)
    eye = np.eye(D.N_COLS) if weights is None else np.diag(np.asarray(weights, float))
    for s in range(n):
        rows, lo = [], []
        for i in np.flatnonzero(system.contact[s]):
            c0 = D.N_LEG * i + 6 * D.JOINTS.index("foot")
            blk = np.zeros((5, D.N_COLS))
            blk[:, c0:c0 + 3] = F[s, i]
            rows.append(blk)
            lo += [min_normal, 0.0, 0.0, 0.0, 0.0]
        Cmat = np.vstack([A[s, :m[s]]] + rows)
        for mode in (0, 1):
            rhs = np.concatenate([b[s, :m[s], mode], lo])
            x[s, :, mode] = quadprog.solve_qp(eye, np.zeros(D.N_COLS), Cmat.T, rhs,
                                              meq=int(m[s]))[0]
    return x
