"""Physically constrained force distributions (``dynamics.md``, "Solution"; issue 15): solutions
of the same Newton–Euler system with every stance foot pushing (a normal force of at least
``min_normal``) inside its Coulomb friction cone ‖f_t‖ ≤ μ f_n about the surface normal (a
second-order cone; ``dynamics.cone = "exact"``, the default) or inside the inscribed pyramid
(``"pyramid"``, :func:`cone_rows`) — of least norm (solver "friction") or of least actuator torque
(solver "torque", :func:`torque_weights`).

Per sample this is a convex program: min ½ xᵀWx s.t. A x = b, each stance foot's force in its
cone.  On the reduced problem of :func:`octopod.dynamics.reduce` the equalities are eliminated
exactly (:func:`solve_constrained`), which leaves a small second-order cone program in y per
sample, solved for all samples at once by :func:`socp`, a batched primal-dual interior-point method
with Nesterov–Todd scaling.  Where the unconstrained solution already satisfies the cones, it is
the answer.  :func:`solve_friction_reference` is the slow, obvious counterpart: the dense
full problem (342 unknowns) handed to Clarabel (exact cone) or quadprog (pyramid), one sample
at a time.
"""

from __future__ import annotations

import numpy as np

from . import dynamics as D
from .errors import InputError

__all__ = ["solve_friction", "solve_constrained", "solve_friction_reference", "FrictionError",
           "cone_rows", "cone_frame", "socp", "clarabel_feasible", "CONES", "ON_INFEASIBLE",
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
    """The five facets a of the inscribed friction pyramid of each foot,
    a·f ≥ (min_normal, 0, 0, 0, 0): n, (μ/√2) n ± t1, (μ/√2) n ± t2, with (t1, t2) the tangent
    pair of :func:`_tangents` (t1 = n × e, e = x̂ unless |n_x| ≥ 0.9, then ŷ; t2 = n × t1).
    Its edges lie on the cone ‖f_t‖ = μ f_n, so it never allows more than μ (it allows at least
    μ/√2 in every direction).  normals (..., 3) → (..., 5, 3)."""
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    t1, t2 = _tangents(nrm)
    m = mu / np.sqrt(2.0)
    return np.stack([nrm, m * nrm + t1, m * nrm - t1, m * nrm + t2, m * nrm - t2], -2)


def cone_frame(normals, mu):
    """Rows (μ n, t1, t2) of the exact cone ‖(t1·f, t2·f)‖ ≤ μ n·f: (..., 3) → (..., 3, 3)."""
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    t1, t2 = _tangents(nrm)
    mu = np.asarray(mu, float)[..., None]
    return np.stack([mu * nrm, t1, t2], -2)


def _soc_min_eig(v):
    """Smallest 'eigenvalue' of cone elements: linear part v, 3-D cone parts v0 − ‖v1‖."""
    return v[..., 0] - np.linalg.norm(v[..., 1:], axis=-1)


def _split(v, nl):
    """(B, nl + 3m) → the linear part (B, nl) and the cone part (B, m, 3)."""
    return v[..., :nl], v[..., nl:].reshape(v.shape[:-1] + (-1, 3))


def _join(a, b):
    return np.concatenate([a, b.reshape(b.shape[:-2] + (-1,))], -1)


def _max_step(v, dv, nl):
    """Largest α ≤ 1 with v + α dv in the cone (v strictly inside), per problem."""
    vl, vc = _split(v, nl)
    dl, dc = _split(dv, nl)
    ratio = np.where(dl < 0, -vl / np.where(dl < 0, dl, -1.0), np.inf)
    al = ratio.min(-1) if nl else np.full(v.shape[0], np.inf)
    # q(α) = (v0 + α d0)² − ‖v1 + α d1‖² = a α² + 2 b α + c, c > 0: the first positive root
    a = dc[..., 0] ** 2 - (dc[..., 1:] ** 2).sum(-1)
    b = vc[..., 0] * dc[..., 0] - (vc[..., 1:] * dc[..., 1:]).sum(-1)
    c = np.maximum(vc[..., 0] ** 2 - (vc[..., 1:] ** 2).sum(-1), 0.0)
    disc = np.sqrt(np.maximum(b * b - a * c, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = np.where(a != 0, (-b - disc) / a, np.where(b < 0, -c / (2 * b), np.inf))
        r2 = np.where(a != 0, (-b + disc) / a, np.inf)
    r1 = np.where(r1 > 0, r1, np.inf)
    r2 = np.where(r2 > 0, r2, np.inf)
    # also never leave through the apex side: v0 + α d0 > 0
    r3 = np.where(dc[..., 0] < 0, -vc[..., 0] / np.where(dc[..., 0] < 0, dc[..., 0], -1.0),
                  np.inf)
    ac = np.minimum(np.minimum(r1, r2), r3).min(-1) if vc.shape[-2] else np.inf
    return np.minimum(1.0, np.minimum(al, ac))


def _nt_scaling(s, z, nl):
    """Nesterov–Todd scaling W (W z = W⁻¹ s = λ) of s, z: linear parts w = √(s/z); each 3-D cone
    W = β (2 v vᵀ − J), J = diag(1, −1, −1) (Vandenberghe, "The CVXOPT linear and quadratic cone
    program solvers", 2010, §4).  Returns (wl, W, Winv, λ)."""
    sl, sc = _split(s, nl)
    zl, zc = _split(z, nl)
    wl = np.sqrt(sl / zl)
    Jv = np.array([1.0, -1.0, -1.0])
    sn = np.sqrt(np.maximum(sc[..., 0] ** 2 - (sc[..., 1:] ** 2).sum(-1), 1e-300))
    zn = np.sqrt(np.maximum(zc[..., 0] ** 2 - (zc[..., 1:] ** 2).sum(-1), 1e-300))
    sb, zb = sc / sn[..., None], zc / zn[..., None]
    gamma = np.sqrt(np.maximum((1.0 + (sb * zb).sum(-1)) / 2.0, 1e-300))
    wb = (sb + Jv * zb) / (2.0 * gamma[..., None])         # W̄ z̄ = s̄ for W̄ = 2w̄w̄ᵀ − J
    wb = wb + np.array([1.0, 0.0, 0.0])                     # its square root: v = (w̄ + e) /
    wb /= np.sqrt(2.0 * wb[..., :1])                        # √(2 (w̄₀ + 1))
    beta = np.sqrt(sn / zn)
    J = np.diag(Jv)
    W = beta[..., None, None] * (2.0 * wb[..., :, None] * wb[..., None, :] - J)
    Jw = Jv * wb
    Winv = (2.0 * Jw[..., :, None] * Jw[..., None, :] - J) / beta[..., None, None]
    lam = _join(np.sqrt(sl * zl), (W @ zc[..., None])[..., 0])
    return wl, W, Winv, lam


def _jordan(u, v, nl):
    """u ∘ v: linear parts elementwise, 3-D cones (uᵀv, u0 v1 + v0 u1)."""
    ul, uc = _split(u, nl)
    vl, vc = _split(v, nl)
    c0 = (uc * vc).sum(-1, keepdims=True)
    c1 = uc[..., :1] * vc[..., 1:] + vc[..., :1] * uc[..., 1:]
    return _join(ul * vl, np.concatenate([c0, c1], -1))


def _jordan_div(lam, r, nl):
    """u with λ ∘ u = r (λ strictly inside)."""
    ll, lc = _split(lam, nl)
    rl, rc = _split(r, nl)
    det = lc[..., 0] ** 2 - (lc[..., 1:] ** 2).sum(-1)
    u0 = (lc[..., 0] * rc[..., 0] - (lc[..., 1:] * rc[..., 1:]).sum(-1)) / det
    u1 = (rc[..., 1:] - u0[..., None] * lc[..., 1:]) / lc[..., :1]
    return _join(rl / ll, np.concatenate([u0[..., None], u1], -1))


def _apply(wl, M, v, nl):
    """Block-diagonal scaling: linear parts times wl, cone parts by M (B, m, 3, 3); v (B, r)
    or (B, r, k) (columns)."""
    if v.ndim == wl.ndim:
        vl, vc = _split(v, nl)
        return _join(wl * vl, np.einsum("bmij,bmj->bmi", M, vc))     # (faster than matmul)
    B, r, k = v.shape
    vl = v[:, :nl] * wl[..., None]
    vc = M @ v[:, nl:].reshape(B, -1, 3, k)
    return np.concatenate([vl, vc.reshape(B, -1, k)], 1)




def _cholesky(H):
    """Batched Cholesky factors of symmetric matrices (B, k, k) and a flag of those that are not
    numerically positive definite (their factor is the identity's)."""
    try:
        L = np.linalg.cholesky(H)
        if np.isfinite(L).all():
            return L, np.zeros(len(H), bool)
    except np.linalg.LinAlgError:
        pass
    k = H.shape[-1]
    good = np.isfinite(H).all((-1, -2))
    H = np.where(good[:, None, None], H, np.eye(k))
    ev = np.linalg.eigvalsh(H)
    bad = ~good | (ev[:, 0] <= 1e-14 * np.abs(ev[:, -1]))
    H = np.where(bad[:, None, None], np.eye(k), H)
    return np.linalg.cholesky(H + (1e-15 * np.abs(ev[:, -1:]))[..., None] * np.eye(k)), bad

def socp(P, q, G, h, nl, tol=1e-11, iters=60, refine=2):
    """min ½ xᵀPx + qᵀx  s.t.  G x + s = h,  s ∈ K = R₊^nl × (3-D Lorentz cones), for a batch.

    P (B, k, k) or None (an LP: G must have full column rank), q (B, k), G (B, nl + 3m, k),
    h (B, nl + 3m); each 3-D cone is s0 ≥ ‖(s1, s2)‖.  Mehrotra predictor–corrector with
    Nesterov–Todd scaling (the algorithm of CVXOPT's coneqp, vectorized over the batch: every
    problem is a few dense k × k solves per iteration).  Returns (x, s, z, converged (B,)).
    Problems that are infeasible or unbounded do not converge (they are flagged, not raised)."""
    B, r, k = G.shape
    m = (r - nl) // 3
    deg = nl + m
    e = _join(np.ones((B, nl)), np.broadcast_to([1.0, 0.0, 0.0], (B, m, 3)))
    GT = np.swapaxes(G, -1, -2)
    mv = lambda M, v: (M @ v[..., None])[..., 0]  # noqa: E731
    Pm = np.zeros((B, k, k)) if P is None else np.broadcast_to(P, (B, k, k))
    sx = 1.0 + np.abs(q).max(-1)
    sz = 1.0 + np.abs(h).max(-1)
    with np.errstate(all="ignore"):
        # start: x least squares of the equalities, s and z shifted into the cone
        x = np.linalg.solve(Pm + GT @ G + 1e-12 * np.eye(k), (mv(GT, h) - q)[..., None])[..., 0]
        s = h - mv(G, x)
        z = -s.copy()

        def shift(v):
            sl_, sc_ = _split(v, nl)
            lo = np.minimum(sl_.min(-1) if nl else np.inf, _soc_min_eig(sc_).min(-1)
                            if m else np.inf)
            return v + np.where(lo < 1e-8 * sz, 1.0 * sz - lo, 0.0)[:, None] * e
        s, z = shift(s), shift(z)
        failed = np.zeros(B, bool)
        accepted = np.zeros(B, bool)      # stalled by round-off, close enough

        def converged(idx, factor):
            """Convergence of problems idx (only those are evaluated)."""
            xi, si, zi, Pi, Gi, GTi = x[idx], s[idx], z[idx], Pm[idx], G[idx], GT[idx]
            Px, Gx, GTz = mv(Pi, xi), mv(Gi, xi), mv(GTi, zi)
            rx = Px + q[idx] + GTz
            rz = Gx + si - h[idx]
            gap = (si * zi).sum(-1)
            obj = 0.5 * (xi * Px).sum(-1) + (q[idx] * xi).sum(-1)
            kx = sx[idx] + np.abs(Px).max(-1) + np.abs(GTz).max(-1)
            kz = sz[idx] + np.abs(Gx).max(-1)
            ok = ((np.abs(rx).max(-1) <= factor * tol * kx)
                  & (np.abs(rz).max(-1) <= factor * tol * kz)
                  & (gap <= factor * tol * (1.0 + np.abs(obj) + sz[idx])))
            return ok, rx, rz, gap

        done = np.zeros(B, bool)
        for _ in range(iters):
            live = np.flatnonzero(~done & ~failed)
            if not len(live):
                break
            ok_l, rx_l, rz_l, gap_l = converged(live, 1.0)
            done[live[ok_l | accepted[live]]] = True
            failed[live] |= ((np.abs(z[live]).max(-1) > 1e13 * sx[live])
                             | (np.abs(x[live]).max(-1) > 1e13 * sz[live] * sx[live]))
            sel = ~done[live] & ~failed[live]
            a = live[sel]
            if not len(a):
                break
            rx_a, rz_a, gap_a = rx_l[sel], rz_l[sel], gap_l[sel]
            Ga, GTa, sa, za, rxa, rza = G[a], GT[a], s[a], z[a], rx_a, rz_a
            wl, W, Winv, lam = _nt_scaling(sa, za, nl)
            Gs = _apply(1.0 / wl, Winv, Ga, nl)                      # W⁻¹ G
            H = Pm[a] + np.swapaxes(Gs, -1, -2) @ Gs
            Lc, bad = _cholesky(H)
            if bad.any():
                near = converged(a[bad], 1e3)[0]
                accepted[a[bad][near]] = True
                failed[a[bad][~near]] = True
            mu = gap_a / deg

            GsT = np.swapaxes(Gs, -1, -2)
            Pa = Pm[a]
            Li = np.linalg.inv(Lc)                                   # H⁻¹ = L⁻ᵀ L⁻¹
            LiT = np.swapaxes(Li, -1, -2)

            def kkt(r_x, r_z, v):
                # P dx + Gᵀ dz = −r_x, G dx + ds = −r_z, W dz + W⁻¹ ds = v
                Wr = _apply(1.0 / wl, Winv, r_z, nl)
                rhs = -r_x - mv(GsT, Wr + v)
                dx = mv(LiT, mv(Li, rhs))
                tz = mv(Gs, dx) + Wr + v                             # W dz
                ts = v - tz                                          # W⁻¹ ds
                return dx, _apply(wl, W, ts, nl), _apply(1.0 / wl, Winv, tz, nl), ts, tz

            def newton(rc):
                v = _jordan_div(lam, rc, nl)
                dx, ds, dz, ts, tz = kkt(rxa, rza, v)
                for _r in range(refine):                             # iterative refinement
                    e1 = mv(Pa, dx) + mv(GTa, dz) + rxa
                    e2 = mv(Ga, dx) + ds + rza
                    e3 = tz + ts - v
                    c = kkt(e1, e2, -e3)
                    dx, ds, dz, ts, tz = (u + w for u, w in zip((dx, ds, dz, ts, tz), c))
                return dx, ds, dz, ts, tz

            ll = _jordan(lam, lam, nl)
            dx, ds, dz, ts, tz = newton(-ll)
            alpha = np.minimum(_max_step(sa, ds, nl), _max_step(za, dz, nl))
            mu_aff = ((sa + alpha[:, None] * ds) * (za + alpha[:, None] * dz)).sum(-1) / deg
            sigma = np.clip(mu_aff / mu, 0.0, 1.0) ** 3
            dx, ds, dz, _, _ = newton(-ll - _jordan(ts, tz, nl) + (sigma * mu)[:, None] * e[a])
            alpha = np.minimum(1.0, 0.99 * np.minimum(_max_step(sa, ds, nl),
                                                      _max_step(za, dz, nl)))
            xn = x[a] + alpha[:, None] * dx
            sn = s[a] + alpha[:, None] * ds
            zn = z[a] + alpha[:, None] * dz
            fin = (np.isfinite(xn).all(-1) & np.isfinite(sn).all(-1) & np.isfinite(zn).all(-1)
                   & np.isfinite(alpha))
            # round-off ends the progress of a problem near its solution: keep its last iterate
            # and accept it if it is converged to a thousand times the tolerance
            stall = a[~fin]
            if len(stall):
                near = converged(stall, 1e3)[0]
                accepted[stall[near]] = True
                failed[stall[~near]] = True
            ok = a[fin]
            x[ok], s[ok], z[ok] = xn[fin], sn[fin], zn[fin]
        else:
            live = np.flatnonzero(~done & ~failed)
            done[live[converged(live, 1.0)[0]]] = True
        done |= accepted
    return x, s, z, done & ~failed


#: the weight of every unknown but the 24 actuator torques in the torque-optimal objective
TORQUE_REGULARIZATION = 1e-4


def torque_weights(n_legs=D.N_LEGS, n_modules=D.N_MODULES):
    """Diagonal weights of the torque-optimal objective Σ τ² + ε ‖x‖² over the unknowns
    (342 with the thesis robot; :class:`octopod.dynamics.Sizes`)."""
    w = np.full(D.Sizes(n_legs, n_modules).n_cols, TORQUE_REGULARIZATION)
    for i in range(n_legs):
        for joint, comp in (("j2", 5), ("j6", 4), ("j19", 4)):    # the actuators' axis moments
            w[D.N_LEG * i + D.N_WRENCH * D.JOINTS.index(joint) + comp] += 1.0
    return w


def polish_cones(y, G, h, nl, iters=4):
    """The exact optimum of min ½‖y‖² s.t. G y + s = h, s ∈ R₊^nl × (3-D Lorentz cones)^nl
    (the exact-cone problems of :func:`solve_constrained`: foot i has the linear row i, its
    normal force, and the cone rows nl + 3i..) from an interior-point solution y (B, k): the
    interior point stops at its tolerance, ~1e-7 of the largest force away from the optimum
    where cones are active.  Its active set — the feet at the apex (s = 0), on their cone
    (s0 = ‖s_t‖), at their lowest normal force — is made equalities c(y) = 0 and Newton's
    method solves y + ∇cᵀν = 0, c(y) = 0 (the cones' curvature in the Hessian; quadratic
    convergence from the interior point), as :func:`_polish_reference` does on the dense
    problem.  A polished point is kept only with the certificate of optimality of a convex
    problem — every cone and bound satisfied to 1e-10 of the forces, the multipliers of the
    right sign (ν ≤ 0 on the cones and bounds; −ν in the cone at the apex), the KKT residual at
    round-off; elsewhere y is returned unchanged.  Returns (y, polished (B,))."""
    B, r, k = G.shape
    c = nl
    Gl, Gc = G[:, :c], G[:, c:].reshape(B, c, 3, k)
    hl, hc = h[:, :c], h[:, c:].reshape(B, c, 3)
    sl = hl - np.einsum("bck,bk->bc", Gl, y)
    sc_ = hc - np.einsum("bcik,bk->bci", Gc, y)
    scale = 1.0 + np.abs(h).max(-1) + np.abs(np.einsum("brk,bk->br", G, y)).max(-1)
    tol = 1e-7 * scale[:, None]
    st = np.linalg.norm(sc_[..., 1:], axis=-1)
    apex = np.linalg.norm(sc_, axis=-1) <= 1e-6 * scale[:, None]
    cone = ~apex & (sc_[..., 0] - st <= tol) & (st > 1e-6 * scale[:, None])
    low = ~apex & (sl <= tol)
    m = k + 3 * c
    yy = y.copy()
    nu = np.zeros((B, c, 3))
    eye_k = np.eye(k)

    def rows(yv):
        """The constraint rows C (B, 3c, k) and values (B, 3c) in the slots; the cone parts."""
        s_l = hl - np.einsum("bck,bk->bc", Gl, yv)
        s_c = hc - np.einsum("bcik,bk->bci", Gc, yv)
        nt = np.linalg.norm(s_c[..., 1:], axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = s_c[..., 1:] / nt[..., None]
        C = np.zeros((B, c, 3, k))
        val = np.zeros((B, c, 3))
        gcone = -Gc[:, :, 0] + np.einsum("bcjk,bcj->bck", Gc[:, :, 1:], np.nan_to_num(u))
        C[:, :, 0] = np.where(cone[..., None], gcone, np.where(apex[..., None], -Gc[:, :, 0],
                                                                0.0))
        val[..., 0] = np.where(cone, s_c[..., 0] - nt, np.where(apex, s_c[..., 0], 0.0))
        C[:, :, 1] = np.where(low[..., None], -Gl, np.where(apex[..., None], -Gc[:, :, 1], 0.0))
        val[..., 1] = np.where(low, s_l, np.where(apex, s_c[..., 1], 0.0))
        C[:, :, 2] = np.where(apex[..., None], -Gc[:, :, 2], 0.0)
        val[..., 2] = np.where(apex, s_c[..., 2], 0.0)
        return C.reshape(B, 3 * c, k), val.reshape(B, 3 * c), s_l, s_c, nt, u

    used = np.stack([cone | apex, low | apex, apex], -1).reshape(B, 3 * c)
    with np.errstate(all="ignore"):
        C, val, *_ = rows(yy)
        # the multipliers of the start: least squares of y + Cᵀν = 0
        CCt = C @ np.swapaxes(C, -1, -2) + np.where(used, 1e-14, 1.0)[..., None] * np.eye(3 * c)
        nu = np.where(used, -np.linalg.solve(CCt, (C @ yy[..., None]))[..., 0], 0.0)
        for _ in range(iters):
            C, val, s_l, s_c, nt, u = rows(yy)
            nuc = nu.reshape(B, c, 3)
            # the Hessian of the Lagrangian: I + Σ ν_i ∇²g_i on the cone feet
            # (∇²g = −G_tᵀ (I − u uᵀ) G_t / ‖s_t‖)
            Gt = Gc[:, :, 1:]                                              # (B, c, 2, k)
            uperp = np.stack([-u[..., 1], u[..., 0]], -1)
            wv = np.einsum("bcjk,bcj->bck", Gt, np.nan_to_num(uperp))
            coef = np.where(cone, -nuc[..., 0] / nt, 0.0)
            H = eye_k + np.einsum("bc,bck,bcl->bkl", np.nan_to_num(coef), wv, wv)
            J = np.zeros((B, m, m))
            J[:, :k, :k] = H
            J[:, :k, k:] = np.swapaxes(C, -1, -2)
            J[:, k:, :k] = C
            J[:, k + np.arange(3 * c), k + np.arange(3 * c)] = np.where(used, 0.0, 1.0)
            rhs = -np.concatenate([yy + np.einsum("bjk,bj->bk", C, nu), val], -1)
            fin = np.isfinite(J).all((-1, -2)) & np.isfinite(rhs).all(-1)
            J[~fin] = np.eye(m)
            rhs[~fin] = 0.0
            try:
                d = np.linalg.solve(J, rhs[..., None])[..., 0]
            except np.linalg.LinAlgError:
                break
            yy = yy + d[:, :k]
            nu = np.where(used, nu + d[:, k:], 0.0)
        # the certificate
        C, val, s_l, s_c, nt, u = rows(yy)
        nuc = nu.reshape(B, c, 3)
        res = np.abs(yy + np.einsum("bjk,bj->bk", C, nu)).max(-1)
        ok = (np.isfinite(yy).all(-1) & (res <= 1e-11 * scale) & (np.abs(val).max(-1) <= 1e-11 *
                                                                      scale)
              & ((s_c[..., 0] - nt) >= -1e-10 * scale[:, None]).all(-1)
              & (s_l >= -1e-10 * scale[:, None]).all(-1)
              & np.where(cone, nuc[..., 0] <= 1e-12 * scale[:, None], True).all(-1)
              & np.where(low, nuc[..., 1] <= 1e-12 * scale[:, None], True).all(-1)
              & np.where(apex, -nuc[..., 0] >= np.linalg.norm(nuc[..., 1:], axis=-1)
                         - 1e-12 * scale[:, None], True).all(-1))
    return np.where(ok[:, None], yy, y), ok


CONES = ("exact", "pyramid")
ON_INFEASIBLE = ("error", "report")
#: in "report" mode an infeasible sample is solved at this multiple of the μ it needs
REPORT_MARGIN = 1.001


def _cone_problem(Fy, f0, normals, mu, min_normal, cone):
    """G (B, r, k), h (B, r), nl of the cone constraints G y + s = h, s ∈ K, on the stance-foot
    forces f = f0 + Fy y (Fy (B, c, 3, k), f0 (B, c, 3)); mu, min_normal per problem (B,)."""
    B, c, _, k = Fy.shape
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    if cone == "pyramid":
        t1, t2 = _tangents(nrm)
        m = (mu / np.sqrt(2.0))[:, None, None]
        F = np.stack([nrm, m * nrm + t1, m * nrm - t1, m * nrm + t2, m * nrm - t2], -2)
        lower = np.zeros((B, c, 5))
        lower[..., 0] = min_normal[:, None]
        G = -(F @ Fy).reshape(B, 5 * c, k)
        h = ((F @ f0[..., None])[..., 0] - lower).reshape(B, 5 * c)
        return G, h, 5 * c
    Tm = cone_frame(nrm, mu[:, None])                                   # (B, c, 3, 3)
    G = np.concatenate([-np.einsum("bci,bcik->bck", nrm, Fy),
                        -(Tm @ Fy).reshape(B, 3 * c, k)], 1)
    h = np.concatenate([(nrm * f0).sum(-1) - min_normal[:, None],
                        (Tm @ f0[..., None])[..., 0].reshape(B, 3 * c)], 1)
    return G, h, c


def solve_constrained(system: D.System, mu=0.5, min_normal=0.0, t=None, tol=1e-11, weights=None,
                      cone="exact", offset=0, on_infeasible="error", weightless=False):
    """x (n, n_cols, 2) minimizing ½ xᵀ W x (W = diag(``weights``), default the identity: the
    minimum norm) with every stance foot's force in its friction cone — exact (‖f_t‖ ≤ μ f_n
    about the surface normal) or the inscribed pyramid (:func:`cone_rows`) — and a normal force
    ≥ ``min_normal`` [N] (static [..., 0] and dynamic [..., 1]), and a flag (n, 2) of the
    infeasible problems.  ``weights=torque_weights()`` gives the torque-optimal distribution.

    Where no distribution exists: ``on_infeasible="error"`` raises :class:`FrictionError`
    (``weightless``: the scenario's gravity is 0, which its message then names as the cause)
    naming the sample (``offset`` + its index: counted over the run), its time, static or
    dynamic, the stance legs and the μ it needs; ``"report"`` gives it the least-violation
    distribution — the same optimum with μ raised to 1.001 × the μ that sample needs
    (:func:`octopod.feasibility.mu_required_affine`) and no minimum normal force; where no
    distribution pushes at all (μ needed infinite), the unconstrained optimum (min-norm) — and
    flags it.

    Per sample: the reduced problem of :func:`octopod.dynamics.reduce` (‖x‖² = ‖w‖² + const,
    Â w = r̂), its equalities eliminated exactly — w = w_p + Z y with w_p the minimum-norm
    solution and Z an orthonormal basis of null(Â), so ‖w‖² = ‖w_p‖² + ‖y‖² (for W ≠ I a
    Cholesky change of variables gives the same form) — leaves min ½‖y‖² with one cone per
    stance foot affine in y: a small SOCP, solved for all samples and both modes at once by the
    batched interior-point method :func:`socp`, then (exact cone) polished to its exact optimum
    on its active set (:func:`polish_cones`).  Every size comes from the batch (the number of
    stance feet is uniform within it)."""
    if cone not in CONES:
        raise ValueError(f"cone must be one of {CONES}")
    red = D.reduce(system)
    n = len(system)
    n_st = int(system.contact[0].sum())
    assert (system.contact.sum(1) == n_st).all(), "one stance count per batch"
    nr, nw = red.A.shape[1:]
    Q, R = np.linalg.qr(np.swapaxes(red.A, -1, -2), mode="complete")
    R1 = R[:, :nr]
    dg = np.abs(np.diagonal(R1, axis1=-2, axis2=-1))
    D._check_rank(dg.min(-1) / dg.max(-1), 1e-11, t, "the reduced system")
    Z = Q[:, :, nr:]                                                    # (n, nw, ny)
    ny = Z.shape[-1]
    w_p = Q[:, :, :nr] @ np.linalg.solve(np.swapaxes(R1, -1, -2), red.r)   # (n, nw, 2)
    # the foot force of the stance leg at position k of w: f = L⁻ᵀ[5:8, 5:8] (v[5:8] − c[5:8])
    rows = np.arange(n)[:, None]
    legs = red.order[:, :n_st]
    U = D.U_SWING                                 # the foot force's place in a leg's w
    P = red.LiT[rows, legs][..., U:, U:]                                 # (n, c, 3, 3)
    cg = red.c[rows, legs][..., U:, :]                                   # (n, c, 3, 2)
    idx = (D.U_STANCE * np.arange(n_st)[:, None] + U + np.arange(D.N_FOOT)).ravel()
    Fy = P @ Z[:, idx].reshape(n, n_st, 3, ny)                           # (n, c, 3, ny)
    f0 = P @ (w_p[:, idx].reshape(n, n_st, 3, 2) - cg)                   # (n, c, 3, 2)
    normals = system.normals[rows, legs]
    if weights is not None:
        # ½ xᵀWx with x = x_off + X w, w = w_p + Z y: ½ yᵀ Hy y + qyᵀ y + const; with Hy = L Lᵀ
        # and ỹ = Lᵀ y + L⁻¹ qy it is ½‖ỹ‖² again: y = L⁻ᵀ (ỹ − L⁻¹ qy)
        X = D.expand(red, np.broadcast_to(np.eye(nw), (n, nw, nw)), affine=False)
        WX = np.asarray(weights, float)[:, None] * X
        H = np.swapaxes(X, -1, -2) @ WX
        g = np.swapaxes(WX, -1, -2) @ D.expand(red, np.zeros((n, nw, 2)))
        ZT = np.swapaxes(Z, -1, -2)
        Li = np.linalg.inv(np.linalg.cholesky(ZT @ H @ Z))
        LiT = np.swapaxes(Li, -1, -2)
        qt = Li @ (ZT @ (H @ w_p + g))                                   # (n, ny, 2)
    else:
        LiT, qt = np.broadcast_to(np.eye(ny), (n, ny, ny)), np.zeros((n, ny, 2))
    # both modes as one batch: problem j·n + s is sample s, mode j (0 static, 1 dynamic)
    F2 = np.concatenate([Fy, Fy])
    f02 = np.concatenate([f0[..., 0], f0[..., 1]])
    # in ỹ: f = f0 − Fy L⁻ᵀ qt + Fy L⁻ᵀ ỹ
    LiT2 = np.concatenate([LiT, LiT])
    qt2 = np.concatenate([qt[..., 0], qt[..., 1]])
    Ft = F2 @ LiT2[:, None]
    ft0 = f02 - np.einsum("bcik,bk->bci", Ft, qt2)
    nrm2 = np.concatenate([normals, normals])
    mu2 = np.full(2 * n, float(mu))
    mn2 = np.full(2 * n, float(min_normal))
    G, h, nl = _cone_problem(Ft, ft0, nrm2, mu2, mn2, cone)
    eye = np.broadcast_to(np.eye(ny), (2 * n, ny, ny))
    yt, _, _, ok = socp(eye, np.zeros((2 * n, ny)), G, h, nl, tol=tol)
    if cone == "exact" and ok.any():
        yt[ok] = polish_cones(yt[ok], G[ok], h[ok], nl)[0]
    infeasible = ~ok

    def settle(idx):
        """The needed μ of the flagged problems ``idx``, and those of them the interior point
        stopped short of ``tol`` on although the cone of μ holds them (found by a new user's
        trial: the default scenario at 20 Hz, μ = 0.2, stopped at a sample that needs 0.1476 —
        its residual stalled above 1e-11 by round-off in a batch of 1 024 problems, not in one
        of 24) solved again at RETRY_TOL, kept where that converges, polished as above; only
        where the needed μ proves that a distribution exists (no least normal force; for the
        pyramid √2 × the needed μ: elsewhere a retry is time lost on a true failure).  Returns
        the problems still infeasible and their needed μ."""
        nd, _ = mu_required_affine(f02[idx], F2[idx], nrm2[idx])
        sure = np.isfinite(nd) & (nd * (np.sqrt(2) if cone == "pyramid" else 1.0) <= mu)
        again = np.flatnonzero(sure) if min_normal <= 0 and tol < RETRY_TOL else []
        if len(again):
            ba = idx[again]
            y3, _, _, ok3 = socp(eye[ba], np.zeros((len(ba), ny)), G[ba], h[ba], nl,
                                 tol=RETRY_TOL, iters=120)
            if cone == "exact" and ok3.any():
                y3[ok3] = polish_cones(y3[ok3], G[ba][ok3], h[ba][ok3], nl)[0]
            yt[ba[ok3]] = y3[ok3]
            infeasible[ba[ok3]] = False
            keep = np.ones(len(idx), bool)
            keep[again[ok3]] = False
            idx, nd = idx[keep], nd[keep]
        return idx, nd

    if infeasible.any():
        from .feasibility import mu_required_affine
        bad = np.flatnonzero(infeasible)
        if on_infeasible == "error":
            # only the first sample that truly fails is wanted: its problems one sample at a
            # time, in order (the needed μ of a whole infeasible chunk took 16 s)
            flagged = bad
            for k in np.unique(flagged % n):
                bad, need = settle(flagged[flagged % n == k])
                if len(bad):
                    break
        else:
            bad, need = settle(bad)
    if infeasible.any():
        if on_infeasible == "error":
            j = int(np.argmin(bad % n))
            k = int(bad[j] % n)
            mode = "static" if bad[j] < n else "dynamic"
            stance = ", ".join(str(i + 1) for i in legs[k])
            when = f"sample {offset + k}" + ("" if t is None else
                                            f" (t = {np.asarray(t)[k]:.4f} s)")
            nd = need[j]
            needs = ("every distribution has a stance foot pulling on the ground (no mu is "
                     "enough)") if not np.isfinite(nd) else f"this sample needs mu >= {nd:.4g}"
            advice, key, value = "raise dynamics.friction", "dynamics.friction", mu
            if np.isfinite(nd) and nd <= mu:
                # the exact cone of mu holds this sample without the least normal force: the
                # cause is the pyramid or that force (found by a new user's trial: the message
                # said "needs mu >= 0.2391" after mu = 0.33 failed, and to raise mu)
                if cone == "pyramid" and mu < np.sqrt(2) * nd:
                    # (at √2 × nd or more the pyramid holds whatever its orientation)
                    needs += (f" with the exact cone, which mu = {mu} gives, but the inscribed "
                              "pyramid of dynamics.cone = \"pyramid\" allows only mu/sqrt(2) "
                              f"= {mu / np.sqrt(2):.4g} along its tangent axes (its edges, "
                              "between them, reach mu)")
                    advice = (f"set dynamics.cone = \"exact\", raise dynamics.friction to "
                              f"{np.sqrt(2) * nd:.4g} (sqrt(2) x {nd:.4g}) or more")
                    key, value = "dynamics.cone", "pyramid"
                elif min_normal > 0:
                    needs += (f" without the minimum normal force, but not every stance foot "
                              f"can carry {min_normal} N here")
                    advice = "lower dynamics.min_normal_force"
                    key, value = "dynamics.min_normal_force", min_normal
            if weightless and key == "dynamics.friction":
                # ``weightless``: dynamics.gravity = 0, so only the motion presses the feet on
                # the ground and no μ is the cure (found by an audit: the message said to raise
                # dynamics.friction)
                needs += ("; with dynamics.gravity = 0 no weight presses the stance feet on the "
                          "ground (the cause, not mu)")
                advice = ("set dynamics.gravity > 0 (9.81 m/s^2 on Earth), "
                          + ("raise dynamics.friction, " if np.isfinite(nd) else "")
                          + "use dynamics.solver = \"min-norm\" (no friction cones)")
                key, value = "dynamics.gravity", 0.0
            # (the first failing sample's μ; the run's own is `octopod check`'s, or the report
            # mode's: found by a second audit, raising μ to each error's value took 14 runs)
            raise FrictionError(
                f"{when}, {mode}: no force distribution keeps every stance foot (legs {stance}) "
                f"inside its friction cone (mu = {mu}, minimum normal force {min_normal} N); "
                f"{needs}; {advice}, or set dynamics.on_infeasible = \"report\" "
                "to complete the run with these samples flagged"
                + (" (later samples may need more: octopod check gives the whole run's needed "
                   "mu)" if key in ("dynamics.friction", "dynamics.cone") else ""),
                key=key, value=value)
        fin = np.isfinite(need)
        yt[bad] = 0.0                      # the unconstrained optimum where nothing pushes
        if fin.any():
            b2 = bad[fin]
            G2, h2, _ = _cone_problem(Ft[b2], ft0[b2], nrm2[b2],
                                      np.maximum(need[fin] * REPORT_MARGIN, 1e-12),
                                      np.zeros(len(b2)), cone)
            y2, _, _, ok2 = socp(eye[b2], np.zeros((len(b2), ny)), G2, h2, nl, tol=tol)
            if cone == "exact" and ok2.any():
                y2[ok2] = polish_cones(y2[ok2], G2[ok2], h2[ok2], nl)[0]
            yt[b2[ok2]] = y2[ok2]
    yt = np.stack([yt[:n], yt[n:]], -1)                                 # (n, ny, 2)
    y = LiT @ (yt - qt)
    return D.expand(red, w_p + Z @ y), np.stack([infeasible[:n], infeasible[n:]], -1)


#: the interior point's tolerance for a second try on the problems that did not converge at
#: ``tol`` although their needed μ is below the scenario's (see :func:`solve_constrained`)
RETRY_TOL = 1e-9


def solve_friction(system: D.System, mu=0.5, min_normal=0.0, t=None, tol=1e-11, weights=None,
                   cone="exact", offset=0):
    """x (n, n_cols, 2) of :func:`solve_constrained`, raising :class:`FrictionError` where no
    distribution keeps the feet in their cones."""
    return solve_constrained(system, mu, min_normal, t, tol, weights, cone, offset, "error")[0]


def _foot_col(i):
    return D.N_LEG * i + D.N_WRENCH * D.JOINTS.index("foot")


def solve_friction_reference(system: D.System, mu=0.5, min_normal=0.0, weights=None,
                             cone="exact"):
    """The same problem, dense, one sample at a time: the n_cols-unknown problem (342)
    min ½ xᵀWx s.t. A x = b with the stance feet in their cones, handed to Clarabel (interior
    point, a test dependency) for the exact cone and to quadprog (Goldfarb–Idnani active set)
    for the pyramid.  Slow; for tests."""
    A, b = D.dense(system)
    n = len(A)
    x = np.zeros((n, system.n_cols, 2))
    W = np.ones(system.n_cols) if weights is None else np.asarray(weights, float)
    for s in range(n):
        stance = np.flatnonzero(system.contact[s])
        for mode in (0, 1):
            if cone == "pyramid":
                x[s, :, mode] = _quadprog(A[s], b[s, :, mode], W, system.normals[s], stance,
                                          mu, min_normal)
            else:
                x[s, :, mode] = _clarabel(A[s], b[s, :, mode], W, system.normals[s], stance,
                                          mu, min_normal)
    return x


def _quadprog(A, b, W, normals, stance, mu, min_normal):
    import quadprog

    F = cone_rows(normals, mu)
    rows, lo = [], []
    for i in stance:
        blk = np.zeros((5, A.shape[1]))
        blk[:, _foot_col(i):_foot_col(i) + 3] = F[i]
        rows.append(blk)
        lo += [min_normal, 0.0, 0.0, 0.0, 0.0]
    Cmat = np.vstack([A] + rows)
    return quadprog.solve_qp(np.diag(W), np.zeros(A.shape[1]), Cmat.T,
                             np.concatenate([b, lo]), meq=len(A))[0]


def clarabel_feasible(A, b, normals, stance, mu, min_normal=0.0, W=None):
    """Clarabel on the dense problem of one sample and mode: (status, x). For tests."""
    import clarabel
    import scipy.sparse as sp

    nc = A.shape[1]
    rows = [A]
    rhs = [b]
    lin = np.zeros((len(stance), nc))
    soc = np.zeros((3 * len(stance), nc))
    Tm = cone_frame(normals, mu)
    for k, i in enumerate(stance):
        c0 = _foot_col(i)
        lin[k, c0:c0 + 3] = -Tm[i, 0] / mu if mu > 0 else -normals[i]
        soc[3 * k:3 * k + 3, c0:c0 + 3] = -Tm[i]
    Gm = np.vstack(rows + [lin, soc])
    h = np.concatenate(rhs + [np.full(len(stance), -min_normal), np.zeros(3 * len(stance))])
    cones = [clarabel.ZeroConeT(len(A)), clarabel.NonnegativeConeT(len(stance))] + \
        [clarabel.SecondOrderConeT(3)] * len(stance)
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-12
    st.tol_ktratio = 1e-10
    st.max_iter = 400
    Pm = sp.csc_matrix(np.diag(np.ones(nc) if W is None else W))
    sol = clarabel.DefaultSolver(Pm, np.zeros(nc), sp.csc_matrix(Gm), h, cones, st).solve()
    return str(sol.status), np.array(sol.x)


def _clarabel(A, b, W, normals, stance, mu, min_normal):
    status, x = clarabel_feasible(A, b, normals, stance, mu, min_normal, W)
    if status not in ("Solved", "AlmostSolved"):
        raise FrictionError(f"the reference conic solver finds no distribution ({status})")
    return _polish_reference(A, b, W, normals, stance, mu, min_normal, x)


def _polish_reference(A, b, W, normals, stance, mu, min_normal, x, iters=20):
    """Clarabel stops at ~1e-9 relative (its solutions leave the cones by ~1e-9 N, measured):
    polish on its active set.  The cones it finds tight, g(x) = μ f_n − ‖f_t‖ = 0, and the
    normal forces at their lower bound are made equalities and iterated to the fixed point of
    x ← argmin ½ xᵀWx s.t. A x = b, g(x_k) + ∇g(x_k)(x − x_k) = 0 (dense KKT solves): at the
    fixed point g = 0 and W x + Aᵀλ + ∇gᵀν = 0, the KKT conditions of the problem with that
    active set (Newton steps with the cones' curvature: quadratic convergence from Clarabel's
    point)."""
    Tm = cone_frame(normals, mu)
    nc = len(x)
    scale = np.abs(x).max()

    def parts(xx):
        out = []
        for i in stance:
            c0 = _foot_col(i)
            f = xx[c0:c0 + 3]
            v = Tm[i] @ f
            out.append((i, c0, f, v))
        return out

    cone_act, lin_act, apex = [], [], []
    for i, c0, f, v in parts(x):
        ft = np.linalg.norm(v[1:])
        if np.linalg.norm(f) <= 1e-6 * scale and min_normal == 0:
            apex.append(i)                      # an unloaded foot: f = 0
        elif v[0] - ft <= 1e-7 * scale and ft > 1e-6 * scale:
            cone_act.append(i)
        elif mu > 0 and v[0] / mu - min_normal <= 1e-7 * scale:
            lin_act.append(i)
    Wd = np.diag(W)
    lam = None
    for _ in range(iters):
        # Newton (SQP) on the KKT conditions: H dx + Cᵀλ = −W x, C dx = −r, with H the Hessian
        # of the Lagrangian ½xᵀWx + λᵀ(constraints) (curvature of the active cones)
        rows, res = [A], [A @ x - b]
        H = Wd.copy()
        k = len(A)
        for i, c0, f, v in parts(x):
            if i in cone_act:
                ft = np.linalg.norm(v[1:])
                u = v[1:] / ft
                Tt = Tm[i, 1:]
                grad = Tm[i, 0] - u @ Tt                                   # ∇(μ f_n − ‖f_t‖)
                r = np.zeros(nc)
                r[c0:c0 + 3] = grad
                rows.append(r[None])
                res.append(np.array([v[0] - ft]))
                if lam is not None:
                    hess = -Tt.T @ (np.eye(2) - np.outer(u, u)) @ Tt / ft
                    H[c0:c0 + 3, c0:c0 + 3] += lam[k] * hess
                k += 1
            elif i in lin_act:
                r = np.zeros(nc)
                r[c0:c0 + 3] = Tm[i, 0] / mu
                rows.append(r[None])
                res.append(np.array([v[0] / mu - min_normal]))
                k += 1
            elif i in apex:
                r = np.zeros((3, nc))
                r[:, c0:c0 + 3] = np.eye(3)
                rows.append(r)
                res.append(f.copy())
                k += 3
        C = np.vstack(rows)
        m = len(C)
        K = np.block([[H, C.T], [C, np.zeros((m, m))]])
        sol = np.linalg.lstsq(K, np.concatenate([-Wd @ x, -np.concatenate(res)]), rcond=None)[0]
        dx, lam = sol[:nc], sol[nc:]
        x = x + dx
        if np.abs(dx).max() <= 1e-11 * scale:
            break
    return x
