"""Is the motion physically possible? Friction use, the friction a sample needs, stability margins
and the run's verdict (issue 15; ``dynamics.md``, "Solution").

Everything here is computed on every run, whatever the solver, from the force distribution the
solver returned (it satisfies the Newton–Euler equations), the stance feet and the joint point:

* ``leg{i}_friction_use`` = ‖f_t‖ / (μ f_n) for a stance foot, the tangential force about the
  surface normal over what Coulomb friction allows (NaN in swing; > 1: the foot would slip;
  negative: f_n < 0, the foot pulls on the ground — counted separately).
* ``mu_required``: the smallest μ for which *some* distribution satisfying the equations keeps
  every stance foot in its cone ‖f_t‖ ≤ μ f_n (:func:`mu_required`).  Away from leg
  singularities each leg's three actuators balance any force at its foot, so the feasible foot
  forces are exactly those that satisfy the two wrench balances of "module j with its legs"
  (stance-foot forces + the spherical-joint force F_12; gravity and inertia enter through the
  solver's own solution, which satisfies them): z = z₀ + N y with N a basis of the null space of
  those 12 equations (3·n_st + 3 unknowns).
* ``stability_margin`` (McGhee & Frank, "On the stability properties of quadruped creeping gaits",
  Math. Biosciences 3, 1968): the signed horizontal distance from the whole robot's centre of mass
  (projected along gravity, −z) to the nearest edge of the convex hull of the stance feet
  (projected likewise), positive inside, negative outside (then minus the distance to the hull).
  ``m{j}_stability_margin``: the same for module j with its four legs (its own mass and centre of
  mass) against its own stance feet — the spherical joint is passive, so a module outside its own
  feet leans on the other one through F_12.  The centres of mass come from the static solution:
  at rest the ground forces (and F_12) carry the weight, so the centre of pressure of the
  external forces of a group *is* its projected centre of mass (no mass data needed here; checked
  against the bodies' centres of gravity in the tests).
* ``zmp_margin``: the same distance for the zero-moment point of the whole robot — the point of
  the horizontal plane through the stance feet's mean height where the moment of the ground
  forces (the opposite of the gravito-inertial wrench) has no horizontal component, i.e. their
  centre of pressure on that plane.  It reduces to the projected centre of mass at rest.
"""

from __future__ import annotations

import math

import numpy as np

from . import dynamics as D
from .columns import layout_of
from .constrained import _tangents, socp
from .model import LEG_COUNT, MODULE_COUNT

#: the modules the feasibility measures know: two, joined by the spherical joint (its force
#: F_12 acts on module 1 as −F_12 and on module 2 as +F_12; spec, "dynamics.md")
MODULES = MODULE_COUNT

__all__ = ["friction_use", "mu_required", "mu_required_affine", "mu_required_warm",
           "module_balance",
           "support_margin", "centre_of_pressure", "feasibility_columns", "FeasibilityCollector",
           "verdict_lines", "FEASIBILITY_COLUMNS"]


#: a stance foot whose ground force is below this [N] is unloaded: it neither slips nor pulls
#: (a constrained solver's optimum often unloads a foot, leaving round-off forces of ~1e-12 N
#: whose ratio ‖f_t‖/f_n means nothing)
UNLOADED_N = 1e-6


def friction_use(forces, normals, contact, mu):
    """‖f_t‖ / (μ f_n) per foot (n, L); NaN for swing feet, 0 for an unloaded stance foot
    (‖f‖ < :data:`UNLOADED_N`). forces, normals (n, L, 3), L legs."""
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    fn = (forces * nrm).sum(-1)
    ft = np.linalg.norm(forces - fn[..., None] * nrm, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        use = ft / (mu * fn)
    use = np.where(np.linalg.norm(forces, axis=-1) < UNLOADED_N, 0.0, use)
    return np.where(contact, use, np.nan)


# ---------------------------------------------------------------------------------------------
# the friction a sample needs
# ---------------------------------------------------------------------------------------------

def module_balance(feet, joint, contact, module_of_leg):
    """The two "module with its legs" wrench balances as linear maps of z = (stance-foot forces
    in leg order, F_12 (the force of module 1 on module 2, world axes)): M (n, 12, 3 n_st + 3),
    moments about the joint point.  Module 1 receives −F_12, module 2 +F_12 (the spherical
    joint joins the two).  feet (n, L, 3), joint (n, 3), contact (n, L) with the same number of
    stance feet in every sample."""
    n = len(feet)
    n_st = int(contact[0].sum())
    assert (contact.sum(1) == n_st).all(), "one stance count per batch"
    legs = np.argsort(~contact, axis=1, kind="stable")[:, :n_st]       # stance legs, in order
    rows = np.arange(n)[:, None]
    p = feet[rows, legs] - joint[:, None, :]                            # (n, n_st, 3)
    mod = np.asarray(module_of_leg)[legs]                              # (n, n_st)
    W, F = D.N_WRENCH, D.N_FOOT
    M = np.zeros((n, MODULES * W, F * n_st + F))
    eye = np.eye(F)
    for k in range(n_st):
        for j in range(MODULES):
            on = (mod[:, k] == j)[:, None, None]
            M[:, W * j:W * j + F, F * k:F * (k + 1)] += np.where(on, eye, 0.0)
            M[:, W * j + F:W * (j + 1), F * k:F * (k + 1)] += np.where(on, _cross_matrix(p[:, k]),
                                                                        0.0)
    M[:, 0:F, -F:] = -eye                            # module 1 receives −F_12
    M[:, W:W + F, -F:] = eye                         # module 2 +F_12
    return M, legs


def _cross_matrix(v):
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


#: a dict to count the compiled kernel's routes into (benchmarks), or None
_mu_sequence_stats = None


def mu_required(feet, joint, contact, normals, forces, f12, module_of_leg, tol=1e-10, run=None,
                kernel="compiled", bound=None):
    """The smallest friction coefficient of each sample (n,) for which some force distribution
    satisfying the equations keeps every stance foot in its cone; ``inf`` when no distribution
    has every stance foot pushing.  ``forces`` (n, L, 3) and ``f12`` (n, 3) (world axes) are any
    solution of the equations (the solver's).  Also returns the witness foot forces (n, n_st, 3)
    at that μ (exactly balanced; in the cone of μ_required up to round-off) and the stance legs.

    ``run`` (n,) labels, optional: samples with the same label are consecutive in time, in
    order; then a warm-started fast path is used (the same values): with ``kernel="compiled"``
    the compiled sequence :func:`octopod._feaskernel.mu_sequence` (each problem from the previous
    one's certified optimum), its uncertified problems by :func:`mu_required_warm`; with
    ``kernel="numpy"`` :func:`mu_required_warm` on every problem (the NumPy twin).  Without
    ``run``, :func:`mu_required_affine` on every sample (the reference).  ``bound`` (a list,
    optional) receives a bool array (n,): the compiled path's values that are attained upper
    bounds without a certificate of optimality (feet unloading; see the README).

    Several dynamics modes at once: ``forces`` (n, L, 3, M) and ``f12`` (n, 3, M); then μ and
    ``bound`` are (n, M) and the witness forces (n, M, n_st, 3) — the compiled path solves the
    modes of a sample together (one null space; a mode's new phase starts from another's
    optimum)."""
    forces, f12 = np.asarray(forces), np.asarray(f12)
    single = forces.ndim == 3
    if single:
        forces, f12 = forces[..., None], f12[..., None]
    ub = [] if bound is not None else None
    mu, f, legs = _mu_required_modes(feet, joint, contact, normals, forces, f12, module_of_leg,
                                     tol, run, kernel, ub)
    if ub:
        bound.append(ub[0][:, 0] if single else ub[0])
    return (mu[:, 0], f[:, 0], legs) if single else (mu, f, legs)


def _mu_required_modes(feet, joint, contact, normals, forces, f12, module_of_leg, tol, run,
                       kernel, bound):
    """:func:`mu_required` of M modes: forces (n, L, 3, M), f12 (n, 3, M); μ (n, M), witness
    forces (n, M, n_st, 3), the stance legs; ``bound`` receives (n, M) (compiled path only)."""
    n, M = len(feet), forces.shape[-1]
    n_st = int(contact[0].sum()) if n else 0
    from ._feaskernel import MAX_MODES, MAX_STANCE, mu_sequence, sequence_inputs
    if run is None or kernel != "compiled" or not n or n_st > MAX_STANCE or M > MAX_MODES:
        # the NumPy path, one mode after the other
        legs = np.argsort(~contact, axis=1, kind="stable")[:, :n_st]    # stance legs, in order
        if run is not None:
            run = _phases(run, legs)
        outs = [_mu_required_numpy(feet, joint, contact, normals, forces[..., j], f12[..., j],
                                   module_of_leg, tol, run) for j in range(M)]
        return (np.stack([o[0] for o in outs], 1), np.stack([o[1] for o in outs], 1), legs)
    # the kernel's inputs in one compiled pass (its NumPy twin: _sequence_inputs_numpy)
    f64 = lambda a: np.asarray(a, dtype=float)                             # noqa: E731
    p, mod, z0, nrm, run, legs, unloaded = sequence_inputs(
        f64(feet), f64(joint), np.asarray(contact, dtype=bool).view(np.uint8), f64(normals),
        f64(forces), f64(f12), np.asarray(module_of_leg, dtype=np.int64),
        np.asarray(run, dtype=np.int64))
    mu, f, cert, how = mu_sequence(p, mod, z0, nrm, run, legs)
    if _mu_sequence_stats is not None:                 # (the benchmark's statistics)
        for k, v in zip(*np.unique(how, return_counts=True)):
            h = _mu_sequence_stats.setdefault("how", {})
            h[int(k)] = h.get(int(k), 0) + int(v)
    for j in range(M):
        rest = np.flatnonzero(cert[:, j] == 0)
        if len(rest):
            mu[rest, j], f[rest, j] = _mu_required_numpy(
                feet[rest], joint[rest], contact[rest], normals[rest], forces[rest, ..., j],
                f12[rest, :, j], module_of_leg, tol, run[rest])
        # an uncertified bound (status 2) where the solver's forces leave a stance foot
        # unloaded (to round-off), solved again from the least-norm distribution of the same
        # equations, with no neighbour: from such a start the kernel's barrier path can stall
        # far above the optimum (measured: 2.26 for an optimum of 0.118, the friction solver's
        # least-violation forces, two feet at 1e-17 of the others); the smaller attained value
        # is kept, certified if that solve is.  (Every status-2 problem solved again: +8.5 % of
        # the feasibility columns' time at 1 kHz for 1.5e-5 at most on the default run.)
        two = np.flatnonzero((cert[:, j] == 2) & unloaded[:, j])
        if len(two):
            Mb, _ = module_balance(feet[two], joint[two], contact[two], module_of_leg)
            z = z0[two, j]
            # Mᵀ (M Mᵀ)⁻¹ M z: the same wrenches, the least-norm forces
            zl = np.einsum("bji,bj->bi", Mb, np.linalg.solve(
                Mb @ np.swapaxes(Mb, -1, -2), np.einsum("bji,bi->bj", Mb, z)[..., None])[..., 0])
            m2, f2, c2, _ = mu_sequence(p[two], mod[two], np.ascontiguousarray(zl), nrm[two],
                                        np.arange(len(two), dtype=np.int64),
                                        np.ascontiguousarray(legs[two], dtype=np.int64))
            better = ((c2 == 1) | (c2 == 2)) & (m2 < mu[two, j])
            mu[two[better], j], f[two[better], j] = m2[better], f2[better]
            cert[two[better & (c2 == 1)], j] = 1
    if bound is not None:
        bound.append(cert == 2)
    return mu, f, legs


def _phases(run, legs):
    """Support phases 0, 1, … of a batch: a new one where the label ``run`` or the stance legs
    change."""
    run = np.asarray(run)
    brk = np.r_[True, (run[1:] != run[:-1]) | (legs[1:] != legs[:-1]).any(-1)]
    return np.cumsum(brk) - 1


def _sequence_inputs_numpy(feet, joint, contact, normals, forces, f12, module_of_leg, run):
    """:func:`octopod._feaskernel.sequence_inputs` in NumPy (its tested reference): the compiled
    sequence's inputs (p, mod, z0, nrm, run, legs) and the modes' flags of a stance foot unloaded
    by the solver's forces (n, M)."""
    n, M = len(feet), forces.shape[-1]
    n_st = int(contact[0].sum()) if n else 0
    assert (contact.sum(1) == n_st).all(), "one stance count per batch"
    legs = np.argsort(~contact, axis=1, kind="stable")[:, :n_st]        # stance legs, in order
    rows = np.arange(n)[:, None]
    nrm = normals[rows, legs]
    nrm = np.ascontiguousarray(nrm / np.linalg.norm(nrm, axis=-1, keepdims=True))
    fl = np.moveaxis(forces[rows, legs], -1, 1).reshape(n, M, -1)       # (n, M, 3 n_st)
    z0 = np.ascontiguousarray(np.concatenate([fl, np.moveaxis(f12, -1, 1)], -1))
    p = np.ascontiguousarray(feet[rows, legs] - joint[:, None, :])
    mod = np.ascontiguousarray(np.asarray(module_of_leg, dtype=np.int64)[legs])
    fn = np.einsum("bmci,bci->bmc", z0[:, :, :-3].reshape(n, M, n_st, 3), nrm)
    unloaded = (fn <= 1e-9 * np.abs(fn).max(-1, keepdims=True)).any(-1)
    return p, mod, z0, nrm, _phases(run, legs), legs, unloaded


def _mu_required_numpy(feet, joint, contact, normals, forces, f12, module_of_leg, tol, run):
    """:func:`mu_required` in NumPy: (μ, witness forces); ``run`` the phase labels or None."""
    n = len(feet)
    M, legs = module_balance(feet, joint, contact, module_of_leg)
    n_st = legs.shape[1]
    rows = np.arange(n)[:, None]
    z0 = np.concatenate([forces[rows, legs].reshape(n, -1), f12], 1)
    Q, _ = np.linalg.qr(np.swapaxes(M, -1, -2), mode="complete")
    N = Q[:, :, M.shape[1]:]                                           # (n, 3 n_st + 3, k)
    k = N.shape[-1]
    f0 = z0[:, :3 * n_st].reshape(n, n_st, 3)
    Fy = N[:, :3 * n_st].reshape(n, n_st, 3, k)
    if run is None:
        mu, y = mu_required_affine(f0, Fy, normals[rows, legs], tol=tol)
    else:
        mu, y = mu_required_warm(f0, Fy, normals[rows, legs], run, tol=tol)
    return mu, f0 + np.einsum("nfik,nk->nfi", Fy, y)


def _ratios(f, nrm):
    fn = (f * nrm).sum(-1)
    ft = np.linalg.norm(f - fn[..., None] * nrm, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(fn > 0, ft / fn, np.inf)
    return r.max(-1), fn


def mu_required_affine(f0, Fy, normals, tol=1e-9, iters=12):
    """min over y of max_i ‖f_t,i‖ / f_n,i for foot forces f_i = f0_i + Fy_i y (batched:
    f0 (B, c, 3), Fy (B, c, 3, k), normals (B, c, 3)).  Returns μ (B,) and the minimizer y (B, k).

    A generalized fractional program (a max of ratios of convex to affine functions: quasiconvex),
    solved by the Dinkelbach-type method of Crouzeix, Ferland & Schaible (J. Optim. Theory Appl.
    47, 1985): at μ_k, the ratio of the previous point, solve the convex problem
    min_y,t t  s.t. ‖f_t,i‖ − μ_k f_n,i ≤ t f_n,i(y_{k−1}) (an SOCP, batched :func:`socp`); its
    minimizer's ratio is μ_{k+1} < μ_k unless t = 0, which certifies μ_k optimal.  Every μ_k is
    attained by an exact distribution, so the result is feasible by construction; the iteration
    converges superlinearly, stopped at a relative change of ``tol``.  The search is bounded to
    |y_j| ≤ 10⁴ (1 + max|f0|) (a squeeze of the feet against each other beyond that is not a
    useful distribution).  A first LP maximizes the smallest normal force where the given
    distribution pulls; if it cannot be made positive, μ = inf."""
    B, c, _, k = Fy.shape
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    t1, t2 = _tangents(nrm)
    T = np.stack([t1, t2], -2)                                          # (B, c, 2, 3)
    a = (nrm * f0).sum(-1)                                              # (B, c)
    b = np.einsum("bci,bcik->bck", nrm, Fy)                             # (B, c, k)
    cc = np.einsum("bcji,bci->bcj", T, f0)                              # (B, c, 2)
    Dm = np.einsum("bcji,bcik->bcjk", T, Fy)                            # (B, c, 2, k)
    R = 1e4 * (1.0 + np.abs(f0).max((-1, -2)))                          # (B,)
    eye = np.eye(k)
    box_G = np.concatenate([eye, -eye])                                 # (2k, k)
    y = np.zeros((B, k))
    mu = np.full(B, np.inf)
    r0, fn0 = _ratios(f0, nrm)
    push = (fn0 > 0).all(-1)
    # phase 1 where the given distribution pulls: max s s.t. f_n,i ≥ s, |y| ≤ R
    idx = np.flatnonzero(~push)
    if len(idx):
        Bi = len(idx)
        G = np.zeros((Bi, c + 2 * k, k + 1))
        G[:, :c, :k] = -b[idx]
        G[:, :c, k] = 1.0
        G[:, c:, :k] = box_G
        h = np.concatenate([a[idx], np.repeat(R[idx, None], 2 * k, 1)], 1)
        q = np.zeros((Bi, k + 1))
        q[:, k] = -1.0
        x, _, _, ok = socp(None, q, G, h, c + 2 * k, tol=1e-8, iters=40, refine=0)
        good = ok & (x[:, k] > 1e-9 * (1.0 + np.abs(a[idx]).max(-1)))
        y[idx[good]] = x[good, :k]
        push[idx[good]] = True
    act = np.flatnonzero(push)
    f = f0[act] + np.einsum("bcik,bk->bci", Fy[act], y[act])
    mu[act], d = _ratios(f, nrm[act])
    for _ in range(iters):
        if not len(act):
            break
        Ba = len(act)
        m_k = mu[act]
        # rows: the box (2k linear), then per foot the cone (μ_k f_n + t d, f_t)
        G = np.zeros((Ba, 2 * k + 3 * c, k + 1))
        h = np.zeros((Ba, 2 * k + 3 * c))
        G[:, :2 * k, :k] = box_G
        h[:, :2 * k] = R[act, None]
        cone_G = np.zeros((Ba, c, 3, k + 1))
        cone_G[:, :, 0, :k] = -m_k[:, None, None] * b[act]
        cone_G[:, :, 0, k] = -d
        cone_G[:, :, 1:, :k] = -Dm[act]
        cone_h = np.concatenate([(m_k[:, None] * a[act])[..., None], cc[act]], -1)
        G[:, 2 * k:] = cone_G.reshape(Ba, 3 * c, k + 1)
        h[:, 2 * k:] = cone_h.reshape(Ba, 3 * c)
        q = np.zeros((Ba, k + 1))
        q[:, k] = 1.0
        x, _, _, ok = socp(None, q, G, h, 2 * k, tol=1e-9, iters=40, refine=1)
        # any point is an upper bound: an unconverged iterate that lowers the ratio is kept
        ok = np.isfinite(x).all(-1)
        ya = np.where(ok[:, None], x[:, :k], y[act])
        f = f0[act] + np.einsum("bcik,bk->bci", Fy[act], ya)
        r, dn = _ratios(f, nrm[act])
        better = ok & (r < m_k)
        y[act[better]] = ya[better]
        mu[act[better]] = r[better]
        d = np.where(better[:, None], dn, d)
        # t ≥ 0 certifies μ_k optimal (no point strictly inside every cone of μ_k)
        keep = better & (m_k - r > tol * m_k) & (x[:, k] < -tol)
        act, d = act[keep], d[keep]
    return mu, y


#: the fast path's seeds: one solved sample per block of this many samples of a support phase
WARM_STRIDE = 32


def mu_required_warm(f0, Fy, normals, run, tol=1e-10, stride=None, iters=30, stats=None):
    """The values of :func:`mu_required_affine` (same arguments; ``run`` (B,) phase labels,
    nondecreasing, the problems of a label consecutive samples in time with the same stance
    legs), much cheaper on densely sampled phases.

    The optimum varies smoothly within a support phase.  One problem per block of ``stride``
    samples of a phase (its middle, the *seed*) is solved by the reference
    :func:`mu_required_affine`; every other problem starts from its block's seed — the seed's
    optimal foot forces projected onto the problem's own balanced set (least squares in y), the
    seed's active feet (ratio = μ) — and is finished by Newton's method on the optimality
    conditions of min μ s.t. h_i = ‖f_t,i‖ − μ f_n,i ≤ 0:  Σ λ_i ∇_y h_i = 0, Σ λ_i f_n,i = 1,
    h_i = 0 on the active feet, λ_i = 0 elsewhere (Levenberg–Marquardt-regularized: the
    optimal y is usually not unique, μ is).  A Newton result is accepted only with a certificate
    of optimality: λ ≥ 0 and the feet smooth (f_n > 0, f_t ≠ 0) where active, every other foot
    inside the cone, the residual at round-off.  Then μ is exact: for μ' < μ, h_i(·, μ) is convex
    for each i, so Σ λ_i h_i(y, μ) ≥ 0 everywhere, while any y' inside every cone of μ' would
    give Σ λ_i h_i(y', μ) ≤ (μ' − μ) Σ λ_i f_n,i(y') < 0.  As in the reference, μ is the largest
    ratio of the returned point (attained by an exact distribution).  Problems without a
    certificate (an active set that changed too much, a far seed) are solved by the reference.
    ``stats`` (a dict, optional) receives the counts of seeds, accepted and fallback problems."""
    B, c, _, k = Fy.shape
    run = np.asarray(run)
    mu = np.full(B, np.inf)
    y = np.zeros((B, k))
    # μ = 0 where the equations allow purely normal foot forces, all pushing (at rest on level
    # ground): the least-squares y of f_t = 0, exact to round-off, certifies it (no optimum
    # for Newton to converge to: the cones' axes)
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    t1, t2 = _tangents(nrm)
    T = np.stack([t1, t2], -2)
    Dm = np.einsum("bcji,bcik->bcjk", T, Fy).reshape(B, 2 * c, k)
    cc = np.einsum("bcji,bci->bcj", T, f0).reshape(B, 2 * c)
    U, S, Vt = np.linalg.svd(Dm, full_matrices=False)
    keep = S > 1e-10 * S[:, :1]
    y0 = -np.einsum("bjk,bj,bij,bi->bk", Vt, np.where(keep, 1.0 / S, 0.0), U, cc)
    scl = 1.0 + np.abs(f0).max((-1, -2))
    b = np.einsum("bci,bcik->bck", nrm, Fy)
    fn0 = (nrm * f0).sum(-1) + np.einsum("bck,bk->bc", b, y0)
    # f_t = 0 on y0 + w z when the null space of f_t is one direction z: the normal forces
    # f_n,i = fn0_i + g_i w ≥ 0 on an interval of w (its middle)
    one = keep.sum(-1) == k - 1
    z = Vt[:, -1]
    g = np.einsum("bck,bk->bc", b, z) * one[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        wb = -fn0 / g
        lo = np.where(g > 1e-12, wb, -np.inf).max(-1)
        hi = np.where(g < -1e-12, wb, np.inf).min(-1)
    wm = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi),
                  np.where(np.isfinite(lo), lo + 1.0, np.where(np.isfinite(hi), hi - 1.0, 0.0)))
    y0 = y0 + np.where(one & (lo <= hi), wm, 0.0)[:, None] * z
    f = f0 + np.einsum("bcik,bk->bci", Fy, y0)
    fn = (f * nrm).sum(-1)
    loaded = np.linalg.norm(f, axis=-1) > 1e-12 * scl[:, None]
    zero = ((np.abs(cc + np.einsum("bjk,bk->bj", Dm, y0)).max(-1) <= 1e-12 * scl)
            & ((fn > 0) | ~loaded).all(-1))
    # the unloaded feet (f = 0, the apex) are in every cone: their ratio 0/0 counts as 0
    fz = np.where(loaded[..., None], f, nrm)
    mu[zero], y[zero] = _ratios(fz[zero], nrm[zero])[0], y0[zero]
    rest = np.flatnonzero(~zero)
    st = {}
    if len(rest):
        mu[rest], y[rest] = _mu_warm(f0[rest], Fy[rest], normals[rest], run[rest], tol, stride,
                                     iters, st)
    if stats is not None:
        stats.update(st, zero=int(zero.sum()))
    return mu, y


def _mu_warm(f0, Fy, normals, run, tol, stride, iters, stats):
    """:func:`mu_required_warm` where μ > 0: seeds, Newton, fallbacks."""
    B, c, _, k = Fy.shape
    stride = WARM_STRIDE if stride is None else int(stride)
    # seeds: the middle of each block of `stride` samples of a phase
    first = np.flatnonzero(np.r_[True, run[1:] != run[:-1]])
    length = np.diff(np.r_[first, B])
    rid = np.cumsum(np.r_[True, run[1:] != run[:-1]]) - 1
    pos = np.arange(B) - first[rid]
    blk0 = (pos // stride) * stride
    blen = np.minimum(stride, length[rid] - blk0)
    seed = first[rid] + blk0 + (blen - 1) // 2
    seeds = np.unique(seed)
    mu = np.full(B, np.inf)
    y = np.zeros((B, k))
    mu[seeds], y[seeds] = mu_required_affine(f0[seeds], Fy[seeds], normals[seeds], tol=tol)
    solved = np.zeros(B, bool)
    solved[seeds] = True
    cert = np.zeros(B, bool)

    def newton(idx, src, near=1e-3):
        ok, m_, y_ = _mu_newton(f0[idx], Fy[idx], normals[idx],
                                f0[src] + np.einsum("bcik,bk->bci", Fy[src], y[src]), mu[src],
                                iters=iters, near=near)
        # a certified optimum: exact (never above the reference's attained upper bound)
        ok &= ~solved[idx] | (m_ <= mu[idx])
        mu[idx[ok]], y[idx[ok]] = m_[ok], y_[ok]
        cert[idx[ok]] = True
        return ok

    # the seeds' own optimality certificates (the reference stalls where a foot unloads)
    fin = seeds[np.isfinite(mu[seeds])]
    for near in (1e-3, 1e-2, 3e-2, 1e-1):          # the active feet: ratio or load "near"
        if not len(fin):
            break
        fin = fin[~newton(fin, fin, near)]
    # then the others (and the seeds without a certificate): from the block's seed, then from
    # the nearest certified problem of the phase, on either side, a few rounds
    pend = np.flatnonzero(~cert & np.isfinite(mu[seed]))
    src = seed[pend]
    ar = np.arange(B)
    for _ in range(6):
        if not len(pend):
            break
        ok = newton(pend, src)
        solved[pend[ok]] = True
        pend, src = pend[~ok], src[~ok]
        left = np.maximum.accumulate(np.where(cert, ar, -1))[pend]
        right = np.minimum.accumulate(np.where(cert, ar, B)[::-1])[::-1][pend]
        lv = (left >= 0) & (rid[np.maximum(left, 0)] == rid[pend]) & (left != src)
        rv = (right < B) & (rid[np.minimum(right, B - 1)] == rid[pend]) & (right != src)
        use_l = lv & (~rv | (pend - left <= right - pend))
        has = lv | rv
        pend, src = pend[has], np.where(use_l, left, right)[has]
    fall = np.flatnonzero(~solved)
    if len(fall):
        mu[fall], y[fall] = mu_required_affine(f0[fall], Fy[fall], normals[fall], tol=tol)
    if stats is not None:
        stats.update(seeds=len(seeds), certified=int(cert.sum()), fallback=len(fall),
                     fallback_problems=fall)
    return mu, y


#: a Newton step damped below this twice in a row stops :func:`_mu_newton` (no certificate;
#: measured on the default run: no call that converged ever did this)
STALL = 1e-4


def _mu_newton(f0, Fy, normals, f_start, mu_start, iters=30, rho=1e-10, near=1e-3):
    """Newton's method of :func:`mu_required_warm` from the foot forces ``f_start`` (B, c, 3)
    of a neighbour with its μ ``mu_start`` (B,).  Returns (certified (B,), μ (B,), y (B, k)).

    Three kinds of stance feet, first from the neighbour (``near``: the relative closeness of a
    ratio to μ, of a load to zero), then updated at each converged point: on the cone (ratio =
    μ: h_i = 0, a multiplier λ_i ≥ 0; dropped if λ_i < 0), unloaded (f_i = 0, the apex: a
    multiplier vector ζ_i in the dual cone ‖T ζ‖ ≤ n·ζ / μ; released if not) and inside (no
    multiplier; on the cone if its ratio exceeds μ, at the apex if it stops pushing).  Unknowns
    (y, μ, 3 multiplier slots per foot); steps damped to keep the normal forces positive; a
    problem whose steps are damped below ``STALL`` twice in a row has stalled (uncertified)."""
    B, c, _, k = Fy.shape
    nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    t1, t2 = _tangents(nrm)
    T = np.stack([t1, t2], -2)                                          # (B, c, 2, 3)
    scale = 1.0 + np.abs(f0).max((-1, -2))                              # force unit per problem
    f0s = f0 / scale[:, None, None]
    a = (nrm * f0s).sum(-1)                                             # f_n = a + b·y
    b = np.einsum("bci,bcik->bck", nrm, Fy)
    cc = np.einsum("bcji,bci->bcj", T, f0s)                             # f_t = cc + Dm y
    Dm = np.einsum("bcji,bcik->bcjk", T, Fy)
    FyT = np.swapaxes(Fy, -1, -2)                                       # (B, c, k, 3)
    # start: the neighbour's forces projected on this problem's balanced set; its active feet
    Fm = Fy.reshape(B, 3 * c, k)
    FtF = np.swapaxes(Fm, -1, -2) @ Fm
    fst = f_start / scale[:, None, None]
    rhs = np.einsum("bik,bi->bk", Fm, (fst - f0s).reshape(B, -1))
    y = np.linalg.solve(FtF, rhs[..., None])[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        fs_n = (nrm * fst).sum(-1)
        fs_t = np.linalg.norm(np.einsum("bcji,bci->bcj", T, fst), axis=-1)
        fs_a = np.linalg.norm(fst, axis=-1)
        apex = fs_a <= near * fs_a.max(-1, keepdims=True)
        act = ~apex & (fs_t >= (1.0 - near) * mu_start[:, None] * fs_n)
    m = k + 1 + 3 * c
    sl = k + 1 + np.arange(3 * c)                                       # multiplier slots
    mu = np.zeros(B)
    mult = np.zeros((B, c, 3))
    done = np.zeros(B, bool)
    bad = np.zeros(B, bool)
    small = np.zeros(B, int)                  # steps in a row damped below STALL

    def parts(i):
        """Values at the problems i: f_n, f_t, ‖f_t‖, u, h, ∇_y h, the whole force."""
        fn = a[i] + np.einsum("bck,bk->bc", b[i], y[i])
        v = cc[i] + np.einsum("bcjk,bk->bcj", Dm[i], y[i])
        nv = np.linalg.norm(v, axis=-1)
        u = v / nv[..., None]
        gy = np.einsum("bcjk,bcj->bck", Dm[i], u) - mu[i, None, None] * b[i]
        return fn, v, nv, u, nv - mu[i, None] * fn, gy, f0s[i] + np.einsum("bcik,bk->bci",
                                                                             Fy[i], y[i])

    def columns(i, fn, gy):
        """The multiplier columns (B, k+1, 3c) of the stationarity rows."""
        ac, ap = act[i], apex[i]
        col = np.zeros((len(i), c, k + 1, 3))
        col[..., :k, 0] = np.where(ac[..., None], gy, 0.0)
        col[..., k, 0] = np.where(ac, -fn, 0.0)
        col[..., :k, :] += np.where(ap[..., None, None], -FyT[i], 0.0)
        return np.moveaxis(col, 1, -2).reshape(len(i), k + 1, 3 * c)

    with np.errstate(all="ignore"):
        # μ and the least-squares multipliers of the start's active set (against (0, −1))
        fn = a + np.einsum("bck,bk->bc", b, y)
        nv = np.linalg.norm(cc + np.einsum("bcjk,bk->bcj", Dm, y), axis=-1)
        apex |= fn <= 0                          # a pulling foot: try it unloaded
        act &= ~apex
        mu[:] = np.where(apex, 0.0, nv / fn).max(-1)
        allb = np.arange(B)
        fn, v, nv, u, h, gy, fa = parts(allb)
        Gm = columns(allb, fn, gy)
        used = np.stack([act | apex, apex, apex], -1).reshape(B, 3 * c)
        GG = np.swapaxes(Gm, -1, -2) @ Gm + np.where(used, 1e-14, 1.0)[..., None] * np.eye(3 * c)
        sol = np.linalg.solve(GG, -Gm[:, k, :, None])[..., 0]
        mult = (sol * used).reshape(B, c, 3)
        live = np.flatnonzero(np.isfinite(mu))
        bad[~np.isfinite(mu)] = True
        for _ in range(iters):
            if not len(live):
                break
            i = live
            n_ = len(i)
            ac, ap = act[i], apex[i]
            fn, v, nv, u, h, gy, fa = parts(i)
            lam = np.where(ac, mult[i, :, 0], 0.0)
            zeta = np.where(ap[..., None], mult[i], 0.0)
            up = np.stack([-u[..., 1], u[..., 0]], -1)
            w = np.where(ac[..., None], np.einsum("bcjk,bcj->bck", Dm[i], up)
                         / np.sqrt(nv)[..., None], 0.0)
            sb = np.einsum("bc,bck->bk", lam, b[i])
            stat = (np.einsum("bc,bck->bk", lam, np.where(ac[..., None], gy, 0.0))
                    - np.einsum("bcki,bci->bk", FyT[i], zeta))
            slot = np.where(ac[..., None], np.stack([h, mult[i, :, 1], mult[i, :, 2]], -1),
                            np.where(ap[..., None], -fa, mult[i]))
            Fvec = np.concatenate([stat, (1.0 - (lam * fn).sum(-1))[:, None],
                                   slot.reshape(n_, 3 * c)], -1)
            res = np.abs(Fvec).max(-1)
            fin = np.isfinite(Fvec).all(-1)
            conv = fin & (res <= 1e-13)
            # at a converged point: update the kinds of feet
            zn = (nrm[i] * zeta).sum(-1)
            zt = np.linalg.norm(np.einsum("bcji,bci->bcj", T[i], zeta), axis=-1)
            cv = conv[:, None]
            drop = cv & ac & (lam < -1e-12)
            release = cv & ap & (mu[i, None] * zt > zn + 1e-12 * (1.0 + np.abs(zeta).max(-1)))
            inside = ~ac & ~ap
            unload = cv & inside & (fn <= 1e-13)
            add = cv & inside & ~unload & (h > 1e-13 * (1.0 + mu[i])[:, None])
            change = (drop | release | unload | add).any(-1)
            act[i] = (ac & ~drop) | add
            apex[i] = (ap & ~release) | unload
            mult[i] = np.where((drop | release | unload | add)[..., None], 0.0, mult[i])
            done[i] = conv & ~change
            bad[i] |= ~fin
            step = ~conv & fin
            j = i[step]
            if len(j):
                # the Newton step on the problems j
                ac, ap = act[j], apex[j]
                fn, v, nv, u, h, gy, fa = (q[step] for q in (fn, v, nv, u, h, gy, fa))
                w, sb = w[step], sb[step]
                lam = np.where(ac, mult[j, :, 0], 0.0)
                nj = len(j)
                J = np.zeros((nj, m, m))
                J[:, :k, :k] = np.swapaxes(lam[..., None] * w, -1, -2) @ w
                J[:, :k, k] = J[:, k, :k] = -sb
                J[:, np.arange(k + 1), np.arange(k + 1)] += rho
                J[:, :k + 1, k + 1:] = columns(j, fn, gy)
                rowm = np.zeros((nj, c, 3, k + 1))
                rowm[:, :, 0, :k] = np.where(ac[..., None], gy, 0.0)
                rowm[:, :, 0, k] = np.where(ac, -fn, 0.0)
                rowm[..., :k] += np.where(ap[..., None, None], -Fy[j], 0.0)
                J[:, k + 1:, :k + 1] = rowm.reshape(nj, 3 * c, k + 1)
                ident = np.stack([~ac & ~ap, ~ap, ~ap], -1).reshape(nj, 3 * c)
                J[:, sl, sl] = np.where(ident, 1.0, -rho)
                try:
                    d = np.linalg.solve(J, -Fvec[step][..., None])[..., 0]
                except np.linalg.LinAlgError:
                    bad[j] = True
                    live = live[~done[live] & ~bad[live]]
                    continue
                # damped: the normal forces of the loaded feet stay positive
                dfn = np.einsum("bck,bk->bc", b[j], d[:, :k])
                shrink = ~ap & (dfn < 0) & (fn > 0)
                alpha = np.minimum(1.0, np.where(shrink, 0.9 * fn / -dfn, np.inf).min(-1))
                # and the feet inside their cones stay inside (halving the step): the first
                # foot to leave joins the cone feet (a blocking constraint)
                ins = ~ac & ~ap & (h <= 0) & (fn > 0)
                dv = np.einsum("bcjk,bk->bcj", Dm[j], d[:, :k])
                block = np.zeros_like(ins)
                for _h in range(12):
                    vh = v + alpha[:, None, None] * dv
                    hh = np.linalg.norm(vh, axis=-1) - (mu[j] + alpha * d[:, k])[:, None] * (
                        fn + alpha[:, None] * dfn)
                    out = ins & (hh > 0)
                    o = out.any(-1)
                    if not o.any():
                        break
                    if _h == 0:
                        block = out
                    alpha = np.where(o, 0.5 * alpha, alpha)
                # stalled: two steps in a row damped below STALL (the kernel's rule: it stops
                # before that step, at the point it had)
                small[j] = np.where(alpha < STALL, small[j] + 1, 0)
                stalled = small[j] >= 2
                bad[j] |= stalled
                alpha = np.where(stalled, 0.0, alpha)
                blocked = ins & block
                act[j] |= blocked
                mult[j] = np.where(blocked[..., None], 0.0, mult[j])
                y[j] += alpha[:, None] * d[:, :k]
                mu[j] += alpha * d[:, k]
                mult[j] += alpha[:, None, None] * d[:, k + 1:].reshape(nj, c, 3)
                # a foot whose load the damped steps only shrink: to the apex
                fnew = np.linalg.norm(f0s[j] + np.einsum("bcik,bk->bci", Fy[j], y[j]), axis=-1)
                gone = ~apex[j] & (fnew <= 1e-7)
                apex[j] |= gone
                act[j] &= ~gone
                mult[j] = np.where(gone[..., None], 0.0, mult[j])
            live = live[~done[live] & ~bad[live]]
        # the certificate, at the final point
        fn = a + np.einsum("bck,bk->bc", b, y)
        nv = np.linalg.norm(cc + np.einsum("bcjk,bk->bcj", Dm, y), axis=-1)
        ratio = np.where(apex, 0.0, np.where(fn > 0, nv / fn, np.inf))
        mu_out = ratio.max(-1)
        lam = np.where(act, mult[..., 0], 0.0)
        zeta = np.where(apex[..., None], mult, 0.0)
        zn = (nrm * zeta).sum(-1)
        zt = np.linalg.norm(np.einsum("bcji,bci->bcj", T, zeta), axis=-1)
        cert = (done & ~bad & np.isfinite(mu_out) & (lam >= -1e-12).all(-1)
                & (~act | ((fn > 0) & (nv > 1e-9))).all(-1)
                & (~apex | (mu_out[:, None] * zt <= zn + 1e-12)).all(-1)
                & (np.abs(mu_out - mu) <= 1e-10 * (1.0 + mu)) & act.any(-1))
    return cert, mu_out, y * scale[:, None]


# ---------------------------------------------------------------------------------------------
# the interior-point method for the hard problems (issue 15, its last point)
# ---------------------------------------------------------------------------------------------

#: the interior-point method's options (:func:`_mu_ipm`): the start's margin on the largest
#: ratio, the lift of (nearly) unloaded feet, the wide neighbourhood, the hand-over tolerances to
#: Newton (relative gap and dual residual, the second and third where Newton does not certify
#: from the one before) and the iteration limit — those of the prototype that were measured and
#: kept (the third added in the port: one more certified at 100 Hz)
IPM_REL = 0.1
IPM_LIFT = 1e-2
IPM_GAMMA = 0.1
IPM_SWITCH = 1e-5
IPM_SWITCH2 = 1e-7
IPM_SWITCH3 = 1e-8
IPM_MAXIT = 60

_JM = np.array([1.0, -1.0, -1.0])


def _jdet(v):
    """det of vectors (…, 3) in the second-order cone's Jordan algebra: (v₀ − ‖v₁‖)(v₀ + ‖v₁‖)."""
    n1 = np.sqrt(v[..., 1] ** 2 + v[..., 2] ** 2)
    return (v[..., 0] - n1) * (v[..., 0] + n1)


def _jprod(a, b):
    """The Jordan product a ∘ b = (aᵀb, a₀ b₁ + b₀ a₁) of (…, 3) vectors."""
    return np.concatenate([(a * b).sum(-1, keepdims=True),
                           a[..., :1] * b[..., 1:] + b[..., :1] * a[..., 1:]], -1)


def _jdiv(lam, v):
    """x with lam ∘ x = v (the arrow matrix solved in closed form), (…, 3)."""
    d = _jdet(lam)
    x0 = (lam[..., 0] * v[..., 0] - (lam[..., 1:] * v[..., 1:]).sum(-1)) / d
    return np.concatenate([x0[..., None], (v[..., 1:] - x0[..., None] * lam[..., 1:])
                           / lam[..., :1]], -1)


def _max_step(x, d):
    """The largest α ≥ 0 with x + α d in the cone (x interior, both 3-vectors); inf if none."""
    A = d[0] ** 2 - d[1] ** 2 - d[2] ** 2
    B = 2.0 * (x[0] * d[0] - x[1] * d[1] - x[2] * d[2])
    n1 = math.sqrt(x[1] ** 2 + x[2] ** 2)
    C = (x[0] - n1) * (x[0] + n1)                  # factored: no cancellation near the boundary
    roots = [math.inf]
    if abs(A) < 1e-300:
        if B < 0:
            roots.append(-C / B)
    else:
        D2 = B * B - 4.0 * A * C
        if D2 >= 0:
            q = -0.5 * (B + math.copysign(math.sqrt(D2), B))
            roots += [r for r in (q / A, C / q if q != 0 else math.inf) if r > 0]
    if d[0] < 0:
        roots.append(-x[0] / d[0])
    return min(roots)


class _IpmData:
    """One problem of the interior-point method in the kernel's units (forces / scale):
    f_n,i = a_i + b_i·y, f_t,i = cc_i + Dm_i y (:func:`octopod._feaskernel.problem`)."""

    def __init__(self, a, b, cc, Dm):
        self.a, self.b, self.cc, self.Dm = (np.asarray(v, float) for v in (a, b, cc, Dm))
        self.c, self.k = self.b.shape

    def u(self, x):
        """u_i(x) = (μ f_n,i(y), f_t,i(y)) (c × 3) and f_n (c)."""
        y, mu = x[:-1], x[-1]
        fn = self.a + self.b @ y
        return np.concatenate([(mu * fn)[:, None], self.cc + self.Dm @ y], 1), fn

    def jac(self, x):
        """J_i = ∂u_i/∂x (c, 3, k + 1)."""
        y, mu = x[:-1], x[-1]
        J = np.zeros((self.c, 3, self.k + 1))
        J[:, 0, :-1] = mu * self.b
        J[:, 0, -1] = self.a + self.b @ y
        J[:, 1:, :-1] = self.Dm
        return J

    def merit(self, x, tau):
        """The barrier merit μ − τ/2 Σ log det u_i(x) (inf outside the cones)."""
        u, _ = self.u(x)
        if not np.all(u[:, 0] - np.linalg.norm(u[:, 1:], axis=1) > 0):
            return math.inf
        return x[-1] - 0.5 * tau * float(np.sum(np.log(_jdet(u))))


def _ipm_start(D, y0, rel=IPM_REL, lift=IPM_LIFT):
    """A strictly feasible start (x, z) near y0 for :func:`_mu_ipm`, or None if a foot does not
    push: the feet with f_n ≤ ``lift`` × the largest f_n lifted along the least-norm (least-squares
    where overdetermined) direction d with b_i·d = lift max f_n − f_n,i, Dm_i d = −f_t,i for them
    (normal force added to them only), μ = (1 + ``rel``) × the largest ratio + 1e-12, and the
    central dual z_i = u_i⁻¹ scaled to Σ z_i0 f_n,i = 1."""
    y = np.array(y0, float)
    u, fn = D.u(np.append(y, 0.0))
    fmax = max(fn.max(), 1e-6)
    low = np.flatnonzero(fn <= lift * fmax)
    if len(low):
        A = np.concatenate([np.concatenate([D.b[i][None], D.Dm[i]]) for i in low])
        rhs = np.concatenate([[lift * fmax - fn[i], -u[i, 1], -u[i, 2]] for i in low])
        y = y + np.linalg.lstsq(A, rhs, rcond=None)[0]
        u, fn = D.u(np.append(y, 0.0))
    if np.any(fn <= 0):
        return None
    mu = (1.0 + rel) * float(np.max(np.linalg.norm(u[:, 1:], axis=1) / fn)) + 1e-12
    x = np.append(y, mu)
    u, fn = D.u(x)
    z = _JM * u / _jdet(u)[:, None]
    return x, z / np.sum(z[:, 0] * fn)


def _nt_scaling(s, z):
    """The Nesterov–Todd scaling of each cone pair (c, 3): W, W⁻¹ (c, 3, 3), W z = W⁻¹ s = λ
    (CVXOPT's formulas)."""
    ns, nz = np.sqrt(_jdet(s)), np.sqrt(_jdet(z))
    sb, zb = s / ns[:, None], z / nz[:, None]
    gam = np.sqrt((1.0 + (sb * zb).sum(1)) / 2.0)
    wb = (sb + _JM * zb) / (2.0 * gam[:, None])
    beta = np.sqrt(ns / nz)[:, None, None]
    v = (wb + [1.0, 0.0, 0.0]) / np.sqrt(2.0 * (wb[:, :1] + 1.0))
    vv = v[:, :, None] * v[:, None, :]
    W = beta * (2.0 * vv - np.diag(_JM))
    Wi = (2.0 * _JM[:, None] * vv * _JM - np.diag(_JM)) / beta
    return W, Wi


def _mu_ipm(D, x, z, tol=IPM_SWITCH, it=0, maxit=IPM_MAXIT, gamma=IPM_GAMMA):
    """The interior-point method for the hard μ_required problems (issue 15; ``dynamics.md``,
    "Solution"): min μ over x = (y, μ) s.t. u_i(x) = (μ f_n,i, f_t,i) ∈ SOC, a bilinear (not
    convex) problem, from a strictly feasible (x, z) (:func:`_ipm_start`), until the relative
    duality gap Σ z·u / max(μ, 1e-6) and max |r_d| (r_d = e_μ − Σ J_iᵀ z_i) are below ``tol``.
    The NumPy twin of :func:`octopod._feaskernel.ipm` (the tested reference); the kernel hands the
    point to its Newton (:func:`_mu_newton`), whose certificate decides.

    Primal-feasible: s_i = u_i(x) strictly inside every cone throughout; Nesterov–Todd scaling
    per foot, z eliminated: M dx = −r_d + Σ J_iᵀ W_i⁻² W_i (λ_i \\ r_c,i), M = Σ J_iᵀ W_i⁻² J_i + H,
    H = −Σ z_i0 ∂²(μ f_n,i) (the cross block −Σ z_i0 b_i), factored by Cholesky with a multiple
    of I added where M is not positive definite; Mehrotra's predictor–corrector (without the
    corrector where it breaks descent); a backtracking line search on the barrier merit
    μ − τ/2 Σ log det u_i (τ = σ gap / c) inside the wide neighbourhood √(det u_i det z_i) ≥
    ``gamma`` mean u·z, and where the step is cut below 1e-2 a centring step (σ = 1, the same
    factors).  Returns (status, x, z, iterations): status 1 at the tolerance, 0 at ``maxit``
    iterations (counted from ``it``, so that a call goes on from where the last one stopped), −1
    where the line search fails, −2 where z leaves its cone by rounding."""
    c, k = D.c, D.k
    n = k + 1
    x, z = np.array(x, float), np.array(z, float)
    while True:
        J = D.jac(x)
        u, fn = D.u(x)
        rd = -np.einsum("cij,ci->j", J, z)
        rd[k] += 1.0
        gap = float(np.sum(u * z))
        m = gap / c
        if np.max(np.abs(rd)) < tol and gap < tol * max(abs(x[k]), 1e-6):
            return 1, x, z, it
        if it >= maxit:
            return 0, x, z, it
        it += 1
        W, Wi = _nt_scaling(u, z)
        W2i = Wi @ Wi
        lam = np.einsum("cij,cj->ci", W, z)
        M = np.einsum("cik,cij,cjl->kl", J, W2i, J)
        hb = -z[:, 0] @ D.b
        M[:k, k] += hb
        M[k, :k] += hb
        dmax, delta = np.max(np.diag(M)), 0.0
        while True:
            try:
                L = np.linalg.cholesky(M + delta * np.eye(n))
                break
            except np.linalg.LinAlgError:
                delta = max(1e-10 * dmax, 10.0 * delta)
                if not np.isfinite(delta) or delta == 0.0:
                    return -2, x, z, it

        def solve(rc):
            t = np.einsum("cij,cj->ci", W2i, np.einsum("cij,cj->ci", W, _jdiv(lam, rc)))
            rhs = -rd + np.einsum("cij,ci->j", J, t)
            dx = np.linalg.solve(L.T, np.linalg.solve(L, rhs))
            ds = np.einsum("cij,j->ci", J, dx)
            return dx, ds, t - np.einsum("cij,cj->ci", W2i, ds)

        def step_len(ds, dz):
            return min(min(_max_step(u[i], ds[i]), _max_step(z[i], dz[i])) for i in range(c))

        def gradient(tau):
            g = -tau * np.einsum("cij,ci->j", J, _JM * u / _jdet(u)[:, None])
            g[k] += 1.0
            return g

        def search(dx, dz, slope, phi0, tau, nls):
            al = min(1.0, 0.99 * step_len(np.einsum("cij,j->ci", J, dx), dz))
            for _ in range(nls):
                xt, zt = x + al * dx, z + al * dz
                ok = D.merit(xt, tau) <= phi0 + 1e-4 * al * min(slope, 0.0)
                if ok:
                    ut, _ = D.u(xt)
                    dzt = _jdet(zt)
                    ok = bool(np.all(dzt > 0)) and bool(np.all(
                        np.sqrt(np.maximum(_jdet(ut), 0) * dzt) >= gamma * np.sum(ut * zt) / c))
                if ok:
                    return al, xt, zt
                al *= 0.5
            return 0.0, None, None

        rc = -_jprod(lam, lam)
        dxa, dsa, dza = solve(rc)
        aa = min(1.0, step_len(dsa, dza))
        sigma = min(1.0, max(0.0, float(np.sum((u + aa * dsa) * (z + aa * dza))) / gap)) ** 3
        e = np.array([sigma * m, 0.0, 0.0])
        rc = (-_jprod(lam, lam) + e
              - _jprod(np.einsum("cij,cj->ci", Wi, dsa), np.einsum("cij,cj->ci", W, dza)))
        dx, ds, dz = solve(rc)
        tau = sigma * m
        g = gradient(tau)
        slope = float(g @ dx)
        if not slope < 0:
            # the corrector broke descent: without it
            dx, ds, dz = solve(-_jprod(lam, lam) + e)
            slope = float(g @ dx)
        al, xt, zt = search(dx, dz, slope, D.merit(x, tau), tau, 8)
        if al < 1e-2:
            # the step is cut to (nearly) nothing: a centring step (σ = 1, the same factors)
            dx, ds, dz = solve(-_jprod(lam, lam) + [m, 0.0, 0.0])
            a2, x2, z2 = search(dx, dz, float(gradient(m) @ dx), D.merit(x, m), m, 40)
            if a2 > al:
                al, xt, zt = a2, x2, z2
        if al == 0.0:
            return -1, x, z, it
        if not (np.all(_jdet(zt) > 0) and np.all(zt[:, 0] > 0)):
            return -2, x, z, it
        x, z = xt, zt


# ---------------------------------------------------------------------------------------------
# stability margins
# ---------------------------------------------------------------------------------------------

def support_margin(point, feet, mask, kernel="compiled"):
    """Signed horizontal distance (n,) from ``point`` (n, 2 or 3; x, y used) to the boundary of
    the convex hull of the feet ``feet`` (n, L, 3) selected by ``mask`` (n, L), positive inside,
    negative outside; with no area (one foot, or every foot on one line) minus the distance to
    that point or segment (≤ 0: the support cannot hold a moment about it); −inf with no foot.

    Vectorized: an ordered pair of feet (a, b) is a counter-clockwise hull edge when no selected
    foot lies to its right; the distance to the hull's boundary is the smallest distance to the
    segments of those edges, inside when the point is left of every edge.  ``kernel="compiled"``:
    the same rule in :func:`octopod._feaskernel.support_margin` (NaN for a non-finite point);
    ``"numpy"``: this code, the reference."""
    if kernel == "compiled":
        from ._feaskernel import support_margin as _compiled
        pt = np.asarray(point, dtype=float)
        return _compiled(pt[:, :2], np.asarray(feet, dtype=float)[..., :2],
                         np.ascontiguousarray(mask, dtype=np.uint8))
    P = feet[..., :2]
    c = np.asarray(point)[:, :2]
    n, L, _ = P.shape
    a = P[:, :, None, :]                                               # (n, L, 1, 2)
    e = P[:, None, :, :] - a                                           # (n, L, L, 2) b − a
    length = np.linalg.norm(e, axis=-1)
    w = P[:, None, None, :, :] - a[:, :, :, None, :]                    # (n, L, L, L, 2)
    cross = e[..., None, 0] * w[..., 1] - e[..., None, 1] * w[..., 0]  # (n, L, L, L)
    eps = 1e-12 * (1.0 + np.abs(P).max((-1, -2)))[:, None, None, None]
    others = mask[:, None, None, :]
    pair = mask[:, :, None] & mask[:, None, :] & (length > 1e-12)
    edge = pair & ~((cross < -eps * np.maximum(length, 1.0)[..., None]) & others).any(-1)
    # at least one edge with a point strictly to its left: the hull has area
    area = (edge[..., None] & (cross > eps * np.maximum(length, 1.0)[..., None]) & others).any(
        (-1, -2, -3))
    wc = c[:, None, None, :] - a                                       # (n, L, L, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        side = (e[..., 0] * wc[..., 1] - e[..., 1] * wc[..., 0]) / length   # left > 0
        s = np.clip((e * wc).sum(-1) / length ** 2, 0.0, 1.0)
    dist = np.linalg.norm(wc - s[..., None] * e, axis=-1)
    inside = np.where(edge, side >= 0, True).all((-1, -2))
    d = np.where(edge, dist, np.inf).min((-1, -2))
    # no area (one foot, or feet on one line): minus the distance to that point or segment, so a
    # trot's two-footed module has a finite, meaningful (never positive) margin; −inf: no foot
    nearest = np.where(mask, np.linalg.norm(P - c[:, None, :], axis=-1), np.inf).min(-1)
    return np.where(area, np.where(inside, d, -d), -np.minimum(d, nearest))


def centre_of_pressure(feet, forces, mask, height, extra=None):
    """The point (n, 2) of the horizontal plane z = ``height`` (n,) where the moment of the given
    forces (feet (n, L, 3) where ``mask``, plus ``extra`` = (point (n, 3), force (n, 3))) has no
    horizontal component: x = (h F_x − M_y)/F_z, y = (M_x + h F_y)/F_z, M about the origin."""
    f = np.where(mask[..., None], forces, 0.0)
    F = f.sum(1)
    Mo = np.cross(feet, f).sum(1)
    if extra is not None:
        F = F + extra[1]
        Mo = Mo + np.cross(extra[0], extra[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (height * F[:, 0] - Mo[:, 1]) / F[:, 2]
        y = (Mo[:, 0] + height * F[:, 1]) / F[:, 2]
    return np.stack([x, y], -1)


#: the feasibility columns of the results table (per dynamics mode: friction use and the needed
#: μ take the mode's suffix; the static stability margins have none; the ZMP is dynamic)
def feasibility_column_names(mode, n_legs=LEG_COUNT):
    cols = []
    sfx = {"dynamic": ("",), "static": ("_static",), "both": ("", "_static")}[mode]
    for s in sfx:
        cols += [f"leg{i}_friction_use{s}" for i in range(1, n_legs + 1)] + [f"mu_required{s}"]
    cols += ["stability_margin"] + [f"m{j}_stability_margin" for j in range(1, MODULES + 1)]
    if mode in ("dynamic", "both"):
        cols += ["zmp_margin"]
    return cols


FEASIBILITY_COLUMNS = feasibility_column_names


def feasibility_columns(robot, feet, joint, contact, normals, x, mu, mode, R1, kernel="compiled"):
    """The feasibility columns (dict) of a chunk from a solution x (n, n_cols, 2) of its
    system (static [..., 0], dynamic [..., 1]), the feet (n, L, 3), the joint point (n, 3).
    ``kernel="compiled"``: the friction use, normal forces and centres of pressure in one
    compiled pass (:func:`octopod._feaskernel.contact_columns`) and the compiled kernels of
    :func:`mu_required` and :func:`support_margin`; ``"numpy"``: the NumPy code, the tested
    reference."""
    n, L = len(x), robot.n_legs
    xl = x[:, :L * D.N_LEG].reshape(n, L, len(D.JOINTS), D.N_WRENCH, 2)
    grf = xl[:, :, D.JOINTS.index("foot"), :D.N_FOOT]                  # (n, L, 3, 2) world
    f12 = R1 @ x[:, L * D.N_LEG:L * D.N_LEG + D.N_FOOT]                # (n, 3, 2)
    out = {}
    modes = {"dynamic": ((1, ""),), "static": ((0, "_static"),),
             "both": ((1, ""), (0, "_static"))}[mode]
    # solve for the needed μ by stance count (uniform within each group)
    counts = contact.sum(1)
    J = [j for j, _ in modes]
    # the modes' forces in J's order as a view (dynamic then static: reversed), not a copy
    Jv = slice(None, None, -1) if J == [1, 0] else slice(J[0], J[0] + 1)
    need = np.full((n, len(J)), np.inf)
    uncertified = np.zeros((n, len(J)), bool)     # the needed μ an upper bound (no certificate)
    for cnt in np.flatnonzero(np.bincount(counts)):     # the counts present, in order
        g = np.flatnonzero(counts == cnt)
        # consecutive samples share a label: the warm-started fast path, the modes together
        seg = np.cumsum(np.r_[True, np.diff(g) != 1])
        ub = []
        # (one stance count in the whole chunk, the usual case: views, not copies)
        part = (lambda a: a) if len(g) == n else (lambda a: a[g])         # noqa: E731
        need[g] = mu_required(part(feet), part(joint), part(contact), part(normals),
                              part(grf)[..., Jv], part(f12)[..., Jv], robot.module_of_leg,
                              run=seg, bound=ub, kernel=kernel)[0]
        if ub:
            uncertified[g] |= ub[0]
    mod = np.asarray(robot.module_of_leg)
    if kernel == "compiled":
        from ._feaskernel import contact_columns
        use2, fn2, cop = contact_columns(
            np.ascontiguousarray(feet, dtype=float), np.ascontiguousarray(grf, dtype=float),
            np.ascontiguousarray(normals, dtype=float), np.ascontiguousarray(contact, np.uint8),
            np.ascontiguousarray(mod, dtype=np.int64), np.ascontiguousarray(joint, dtype=float),
            np.ascontiguousarray(f12, dtype=float), float(mu), UNLOADED_N)
    else:
        nrm = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    for c, (j, s) in enumerate(modes):
        if kernel == "compiled":
            fn, use = fn2[..., j], use2[..., j]
        else:
            # the normal forces of the stance feet (not a results column: for the verdict)
            fn = (grf[..., j] * nrm).sum(-1)
            fn = np.where(np.linalg.norm(grf[..., j], axis=-1) < UNLOADED_N, 0.0, fn)
            fn = np.where(contact, fn, np.nan)
            use = friction_use(grf[..., j], normals, contact, mu)
        out[f"_normal_force{s}"] = fn
        for i in range(L):
            out[f"leg{i + 1}_friction_use{s}"] = use[:, i]
        out[f"mu_required{s}"] = need[:, c]
        out[f"_mu_bound{s}"] = int(uncertified[:, c].sum())          # (a count, for the summary)
    # static centres of mass: centres of pressure of each group's external forces at rest
    masks = [contact] + [contact & (mod == j)[None] for j in range(MODULES)]
    if kernel == "compiled":
        points = [cop[:, 0], cop[:, 1], cop[:, 2], cop[:, 3]]
    else:
        hgt = np.where(contact, feet[..., 2], 0.0).sum(1) / np.maximum(contact.sum(1), 1)
        gs = grf[..., 0]
        points = [centre_of_pressure(feet, gs, contact, hgt)]
        for j in range(MODULES):
            sign = -1.0 if j == 0 else 1.0              # module 1 receives −F_12, module 2 +F_12
            points.append(centre_of_pressure(feet, gs, masks[1 + j], hgt,
                                             extra=(joint, sign * f12[..., 0])))
        points.append(centre_of_pressure(feet, grf[..., 1], contact, hgt))
    out["stability_margin"] = support_margin(points[0], feet, contact, kernel)
    for j in range(MODULES):
        out[f"m{j + 1}_stability_margin"] = support_margin(points[1 + j], feet, masks[1 + j],
                                                           kernel)
    if mode in ("dynamic", "both"):
        out["zmp_margin"] = support_margin(points[3], feet, contact, kernel)
    return out


# ---------------------------------------------------------------------------------------------
# the run's verdict
# ---------------------------------------------------------------------------------------------

class _Worst:
    """Running extreme of a (n, legs) or (n,) series with its time and leg, and first failure."""

    def __init__(self, largest=True):
        self.sign = 1.0 if largest else -1.0
        self.value, self.t, self.leg, self.first = -np.inf, None, None, None
        self.count = 0

    def add(self, t, v, fail, legs=True):
        v = np.asarray(v, float)
        sv = np.where(np.isnan(v), -np.inf, self.sign * v)
        if sv.size and np.isfinite(sv).any() or (sv == np.inf).any():
            k = np.unravel_index(int(np.argmax(sv)), sv.shape)
            if sv[k] > self.value:
                self.value, self.t = float(sv[k]), float(t[k[0]])
                self.leg = int(k[1]) + 1 if legs and v.ndim == 2 else None
        rows = np.asarray(fail).reshape(len(t), -1).any(1)
        self.count += int(rows.sum())
        if self.first is None and rows.any():
            self.first = float(t[int(np.argmax(rows))])

    def table(self, ok, **extra):
        worst = self.sign * self.value if np.isfinite(self.value) else (
            None if self.value == -np.inf else self.sign * math.inf)
        d = {"pass": bool(ok), "worst": _json_num(worst), "time_s": self.t, "leg": self.leg,
             "first_failure_s": self.first, "failing_samples": self.count}
        d.update(extra)
        return d


def _json_num(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else ("inf" if v > 0 else "-inf")


class FeasibilityCollector:
    """The ``feasibility`` verdict of ``summary.json`` (checks reach, friction, unilateral and
    stability), gathered chunk by chunk, plus ``friction_needed`` (the run's largest
    ``mu_required``: "this gait needs μ ≥ …") and the smallest stability margins."""

    def __init__(self, sc, mode_suffixes, existence=False):
        #: existence=True (``octopod check``): friction and unilateral judged by whether *some*
        #: distribution exists (μ_required ≤ μ, finite), not by the solver's own forces
        self.existence = existence
        self.mu = sc.friction
        self.gravity = sc.gravity
        self.sfx = mode_suffixes
        self.reach = _Worst(largest=False)
        self.friction = {s: _Worst() for s in mode_suffixes}
        self.pull = {s: _Worst(largest=False) for s in mode_suffixes}
        self.need = {s: _Worst() for s in mode_suffixes}
        self.margins = {k: _Worst(largest=False) for k in
                        ["stability_margin"] + [f"m{j}_stability_margin"
                                                for j in range(1, MODULES + 1)] + ["zmp_margin"]}
        self.infeasible = {s: 0 for s in mode_suffixes}
        self.infeasible_first = {s: None for s in mode_suffixes}
        #: samples whose mu_required is an attained upper bound without a certificate
        self.bounds = {s: 0 for s in mode_suffixes}
        #: samples failing a check in either mode (its merged ``failing_samples``)
        self.either = {"friction": 0, "unilateral": 0, "need": 0}

    def add(self, start, res, st):
        t = res["t"]
        legs = range(1, layout_of(res)[0] + 1)
        reach = np.stack([res[f"leg{i}_reach_margin"] for i in legs], 1)
        self.reach.add(t, reach, reach < 0)
        either = {k: np.zeros(len(t), bool) for k in self.either}
        for s in self.sfx:
            if f"mu_required{s}" not in res:
                continue
            use = np.stack([res[f"leg{i}_friction_use{s}"] for i in legs], 1)
            pulling = use < 0
            slips = (use > 1 + 1e-9) | pulling
            self.friction[s].add(t, np.where(pulling, np.inf, use), slips)
            either["friction"] |= slips.any(1)
            either["unilateral"] |= pulling.any(1)
            # unilateral: the smallest normal force (about the surface normal) of a stance foot
            fn = st.get(f"normal_force{s}") if isinstance(st, dict) else None
            if fn is None:
                fn = np.where(pulling, -1.0, np.where(np.isnan(use), np.nan, 1.0))
            self.pull[s].add(t, fn, pulling)
            need = res[f"mu_required{s}"]
            if isinstance(st, dict):
                self.bounds[s] += int(st.get(f"mu_bound{s}", 0))
            self.need[s].add(t, need, need > self.mu * (1 + 1e-9), legs=False)
            either["need"] |= np.asarray(need > self.mu * (1 + 1e-9))
            if f"infeasible{s}" in res:
                bad = np.asarray(res[f"infeasible{s}"]) != 0
                self.infeasible[s] += int(bad.sum())
                if self.infeasible_first[s] is None and bad.any():
                    self.infeasible_first[s] = float(t[int(np.argmax(bad))])
        for k in self.either:
            self.either[k] += int(either[k].sum())
        for k, w in self.margins.items():
            if k in res:
                w.add(t, res[k], np.asarray(res[k]) < 0, legs=False)

    def summary(self):
        feas = {"reach": self.reach.table(self.reach.count == 0, unit="m")}
        fr, un = {}, {}
        for s in self.sfx:
            mode = "dynamic" if s == "" else "static"
            f, p, nd = self.friction[s], self.pull[s], self.need[s]
            if self.existence:
                fr[mode] = nd.table(nd.count == 0, mu=self.mu, quantity="mu_required (some "
                                    "distribution in the cones)", mu_required=nd.table(
                                        nd.count == 0))
                un[mode] = {"pass": nd.value < math.inf, "worst": None,
                            "time_s": None, "leg": None, "first_failure_s": None,
                            "quantity": "some distribution pushes with every stance foot"
                            + (" at every sample" if nd.value < math.inf else
                               f" — not at t = {nd.t:.3f} s")}
                continue
            fr[mode] = f.table(f.count == 0, mu=self.mu, quantity="friction use |f_t|/(mu f_n)",
                               mu_required=nd.table(nd.count == 0))
            un[mode] = p.table(p.count == 0, quantity="smallest stance normal force [N]")
        if fr:
            need = self.either["need"]
            feas["friction"] = _merge_modes(
                fr, largest=True, failing=need if self.existence else self.either["friction"],
                nested={"mu_required": need})
            feas["unilateral"] = _merge_modes(un, largest=False,
                                              failing=None if self.existence
                                              else self.either["unilateral"])
        m = self.margins["stability_margin"]
        st = m.table(m.count == 0, unit="m", quantity="static stability margin (McGhee & Frank)")
        if m.t is None:
            # no sample has a margin: the check is not applicable, and says why (found by the
            # audit: with gravity 0 it was "pass" without a value)
            st.update({"pass": None, "applicable": False, "reason": _no_margin(self.gravity)})
        for k in [f"m{j}_stability_margin" for j in range(1, MODULES + 1)] + ["zmp_margin"]:
            if self.margins[k].t is not None:
                w = self.margins[k]
                st[k] = w.table(w.count == 0, unit="m")
        feas["stability"] = st
        out = {"feasibility": feas}
        need = {("dynamic" if s == "" else "static"): _json_num(self.need[s].value)
                for s in self.sfx if self.need[s].t is not None}
        if need:
            out["friction_needed"] = need
            # how many of the samples' values are upper bounds (no certificate; README)
            out["friction_needed_uncertified_samples"] = {
                ("dynamic" if s == "" else "static"): self.bounds[s]
                for s in self.sfx if self.need[s].t is not None}
        if any(self.infeasible.values()):
            out["infeasible_samples"] = {("dynamic" if s == "" else "static"):
                                         {"count": c, "first_s": self.infeasible_first[s]}
                                         for s, c in self.infeasible.items()}
        return out


def _no_margin(gravity):
    """Why a run has no static stability margin (the verdict's "not applicable")."""
    if gravity == 0:
        return ("dynamics.gravity = 0, and without gravity there is no static "
                "stability margin (the centre of mass, projected along gravity, against the "
                "stance feet: at rest no foot carries a load that would locate it)")
    return "no sample has a static stability margin (no static ground forces)"


def _run_warnings(self):
    """Warnings of an infeasible run (stderr and summary.json), and of a check that does not
    apply."""
    out = []
    s = self.summary()
    feas = s["feasibility"]
    for name in ("friction", "unilateral", "stability"):
        c = feas.get(name)
        if c is not None and c.get("applicable") is False:
            out.append(f"not checked: {verdict_lines({name: c})[0]}")
        elif c is not None and not c["pass"]:
            out.append(f"infeasible forces: {verdict_lines({name: c})[0]}")
    for mode, d in s.get("infeasible_samples", {}).items():
        if not d["count"]:
            continue                # (the other mode's: none infeasible, no first time; audit 8b)
        one = d["count"] == 1
        out.append(f"infeasible: {d['count']} {mode} sample{'' if one else 's'} "
                   f"{'has' if one else 'have'} no force distribution in the "
                   f"friction cones (first at t = {d['first_s']:.3f} s); "
                   f"{'it carries' if one else 'they carry'} the "
                   "least-violation distribution and "
                   f"{'is' if one else 'are'} flagged in the column "
                   f"infeasible{'' if mode == 'dynamic' else '_static'}")
    return out


FeasibilityCollector.run_warnings = _run_warnings


def _worst_mode(tables, largest):
    """The mode whose table's ``worst`` is the extreme one (the largest, or the smallest; the
    dynamic mode where they are equal or none has a value)."""
    names = [m for m in ("dynamic", "static") if m in tables]
    # (±inf as summary.json holds it, the strings of _json_num: review 8)
    value = {m: {"inf": math.inf, "-inf": -math.inf}.get(w, w) if isinstance(w, str) else w
             for m in names for w in [tables[m].get("worst")]}
    have = [m for m in names if isinstance(value[m], (int, float))
            and not isinstance(value[m], bool)]
    if not have:
        return names[0]
    pick = max if largest else min
    return pick(have, key=lambda m: (value[m], m == "dynamic") if largest
                else (value[m], m != "dynamic"))


def _merge_modes(tables, largest=True, failing=None, nested=(), keep_modes=True):
    """One check over the modes: pass if every mode passes; the worst value, its time and leg
    from the mode where it is worst (``mode`` names it), the first failure of either mode,
    ``failing_samples`` the samples failing in either (``failing``, counted by the collector:
    not the sum, a sample may fail in both), and each mode's table under its name.  ``nested``
    {"mu_required": failing}: a table inside each mode's, merged the same way (the largest).
    (Found by the audit: the worst, time and count were the dynamic mode's while the pass was
    both modes': "FAIL: worst 0.998 … 0 failing samples" where the static mode failed.)"""
    mode = _worst_mode(tables, largest)
    out = dict(tables[mode])
    out["mode"] = mode
    out["pass"] = all(t["pass"] for t in tables.values())
    out["first_failure_s"] = min((t["first_failure_s"] for t in tables.values()
                                  if t.get("first_failure_s") is not None), default=None)
    if failing is not None and "failing_samples" in out:
        out["failing_samples"] = int(failing)
    for key, count in dict(nested).items():
        sub = {m: t[key] for m, t in tables.items() if isinstance(t.get(key), dict)}
        if sub:
            out[key] = _merge_modes(sub, largest=True, failing=count, keep_modes=False)
    if keep_modes:
        out.update(tables)
    return out


def verdict_lines(feas: dict):
    """Human-readable lines of a ``feasibility`` table (for stderr and ``octopod check``)."""
    lines = []
    for name, c in feas.items():
        if c.get("applicable") is False:
            lines.append(f"{name}: n/a: {c.get('reason', 'not applicable')}")
            continue
        state = "pass" if c.get("pass") else "FAIL"
        where = "" if c.get("time_s") is None else f" at t = {c['time_s']:.3f} s"
        # (of a run of both modes: the mode where the worst value is)
        both = "dynamic" in c and "static" in c and c.get("mode")
        leg = "" if c.get("leg") is None else f" (leg {c['leg']}"
        leg = (f"{leg}, {c['mode']})" if leg else f" ({c['mode']})") if both else (
            f"{leg})" if leg else "")
        first = "" if c.get("first_failure_s") is None else \
            f"; first failure at t = {c['first_failure_s']:.3f} s"
        extra = ""
        if name == "friction":
            need = c.get("mu_required", {}).get("worst")
            extra = f"; the motion needs mu >= {need:.4g}" if isinstance(need, float) else \
                f"; the motion needs mu >= {need}"
            if both and c.get("mu_required", {}).get("mode"):
                extra += f" ({c['mu_required']['mode']})"
            extra += f" (scenario mu = {c.get('mu')}"
            if isinstance(need, float) and need <= c.get("mu", 0) and not c.get("pass"):
                extra += "; the solver's forces slip, but a distribution inside the cones "\
                         "exists: see dynamics.solver = \"friction\""
            extra += ")"
        worst = c.get("worst")
        if worst is None and c.get("quantity"):
            head = c["quantity"]                          # a yes/no check
        elif name == "friction" and str(c.get("quantity", "")).startswith("mu_required"):
            head = f"the motion needs mu >= {_fmt(worst)}{where}"       # existence (check)
            extra = f" (scenario mu = {c.get('mu')})"
        else:
            what = c.get("quantity", "")
            what = f" ({what})" if what and name != "reach" else ""
            head = f"worst {_fmt(worst, c.get('unit'))}{what}{where}{leg}"
        lines.append(f"{name}: {state}: {head}{first}{extra}")
    return lines


def _fmt(v, unit=None):
    """A verdict's value for people: 4 significant digits, lengths in mm."""
    if isinstance(v, float):
        if unit == "m":
            return f"{1e3 * v:.4g} mm"
        return f"{v:.4g}" + (f" {unit}" if unit else "")
    return str(v)
