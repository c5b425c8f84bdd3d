# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""Compiled per-sample kernels of the Newton–Euler dynamics (issue 12): the minimum-norm solve
(:func:`solve`) and the assembly: the legs' part (:func:`assemble_legs`) and the modules'
(:func:`module_blocks`), at the end.

The same mathematics as :func:`octopod.dynamics.reduce`, :func:`octopod.dynamics.solve` and
:func:`octopod.dynamics.expand` (their NumPy code is the tested reference twin), done sample by
sample in one compiled loop on small stack arrays:

1. per leg, the balances of bodies 7, 6, 5, 4, 3 solved from the terminal link down for every free
   unknown as x = x0 + G u (u: the five free components of F_57 and the foot force), with the two
   passive-axis constraints H u = −h (``dynamics._leg_affine``); values and Jacobians are carried
   together as 6 × 10 blocks [J | v], and every product by a Q block skips its zero upper-right
   3 × 3 (Q = [[R, 0], [S(p)R, R]]);
2. per leg, GᵀG = L Lᵀ (Cholesky) and one triangular solve of L against
   [Gᵀx0 | Hᵀ | (Cq J2)ᵀ] gives c, (H L⁻ᵀ)ᵀ and (Cq J2 L⁻ᵀ)ᵀ; a swing leg (no foot force, 5
   unknowns) uses the leading 5 rows of each (L⁻¹ is lower triangular), a stance leg all 8 — any
   contact pattern, the reduced problem always has 2 rows per leg + 6 per module;
3. the (2L + 6M) × (2L + 6M) normal matrix ÂÂᵀ (L legs, M modules: 28 × 28 for the default
   robot) is formed leg by leg (each leg touches its 2 rows and its module's 6), never the dense Â:
   its 2L leg rows are block diagonal (2 × 2 per leg), so its Cholesky factorization is L
   factorizations of 2 × 2 and one of the 6M × 6M Schur complement
   of the module rows — the same pivots as the dense Cholesky of :func:`dynamics.solve`, which
   are returned for its rank check;
4. w = Âᵀy and the expansion u = L⁻ᵀ(v − c), x = x0 + G u.

Static and dynamic right-hand sides are the two columns of every right-hand side: they share every
factorization.

Every array is row-major and every inner loop runs over independent outputs (a row of a product, a
row of right-hand sides), never along one dependent sum, so the compiler keeps the FMA units busy.
The factorizations (Cholesky of 8 × 8, 2 × 2 and 6M × 6M, triangular solves with ≤ 10 right-hand
sides) are written here rather than called from LAPACK (scipy.linalg.cython_lapack dpotrf /
dtrtrs): at these sizes a library call costs more than the arithmetic — measured (wall clock, in
one process on a loaded machine), the same kernel with LAPACK calls took 33 µs per sample against
26 with inline loops, before the loops were reordered.
"""

from libc.math cimport sqrt, sin, cos, NAN
from libc.stdlib cimport malloc, free

# the free unknowns of a leg, in the order of dynamics.FREE (all but the passive axis moments and
# the foot moments): the rows of x0 and G
cdef int FREE[36]
FREE[:] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 23,
           24, 25, 26, 27, 29, 30, 31, 32, 33, 35, 36, 37, 38]
# the free components of a passive revolute (all but my)
cdef int P5[5]
P5[:] = [0, 1, 2, 3, 5]

# the per-leg sizes (dynamics.N_LEG, N_FREE, U_STANCE, U_SWING; kernels.py checks them against
# dynamics' at import): none is a count of legs or modules, which come from the arrays
cdef enum:
    N_LEG = 42      # unknowns of a leg (7 wrenches)
    NU = 8          # u of a stance leg: F_57's five free components and the foot force
    NU_SWING = 5    # u of a swing leg (no foot force)
    NGX = 28        # free unknowns of a leg above G's identity block (N_FREE − NU)
    W = NU + 2      # a [J | v] block: NU Jacobian columns (u) and 2 values (static, dynamic)
    BZ = 6 + 2      # a row of [B_l | r_l]: a module's six balances and the two right-hand sides


def sizes():
    """The per-leg sizes compiled in: (N_LEG, N_FREE, U_STANCE, U_SWING)."""
    return N_LEG, NGX + NU, NU, NU_SWING


cdef inline int potrf(int n, double* A, int lda) noexcept nogil:
    """Lower Cholesky factor in place (row-major, lower triangle), as LAPACK dpotrf('L'):
    returns 0, or the 1-based index of the first non-positive pivot."""
    cdef int i, j, k
    cdef double acc, d
    for j in range(n):
        d = A[j * lda + j]
        for k in range(j):
            d -= A[j * lda + k] * A[j * lda + k]
        if not d > 0.0:
            return j + 1
        d = sqrt(d)
        A[j * lda + j] = d
        for i in range(j + 1, n):
            acc = A[i * lda + j]
            for k in range(j):
                acc -= A[i * lda + k] * A[j * lda + k]
            A[i * lda + j] = acc / d
    return 0


cdef inline void trsm(int n, int m, const double* L, int ldl, double* B, int ldb,
                      bint trans) noexcept nogil:
    """B (n × m ≤ W, row-major) := L⁻¹B, or L⁻ᵀB with ``trans``; L lower triangular, row-major."""
    cdef int i, j, k
    cdef double a, d
    cdef double acc[W]
    if not trans:
        for i in range(n):
            for j in range(m):
                acc[j] = B[i * ldb + j]
            for k in range(i):
                a = L[i * ldl + k]
                for j in range(m):
                    acc[j] -= a * B[k * ldb + j]
            d = L[i * ldl + i]
            for j in range(m):
                B[i * ldb + j] = acc[j] / d
    else:
        for i in range(n - 1, -1, -1):
            for j in range(m):
                acc[j] = B[i * ldb + j]
            for k in range(i + 1, n):
                a = L[k * ldl + i]
                for j in range(m):
                    acc[j] -= a * B[k * ldb + j]
            d = L[i * ldl + i]
            for j in range(m):
                B[i * ldb + j] = acc[j] / d


cdef inline void qmul(const double* q, const double* M, double* out, bint zero_my,
                      bint accumulate) noexcept nogil:
    """out (6 × W) (+)= Q M, Q 6 × 6 row-major with a zero upper-right 3 × 3; with ``zero_my``
    row 4 of M (a passive revolute's axis moment) counts as zero. (A row accumulates in a local
    array: no aliasing, so the compiler vectorizes it.)"""
    cdef int i, j, k, kmax
    cdef double a
    cdef double acc[W]
    for i in range(6):
        for j in range(W):
            acc[j] = out[i * W + j] if accumulate else 0.0
        kmax = 3 if i < 3 else 6
        for k in range(kmax):
            if zero_my and k == 4:
                continue
            a = q[i * 6 + k]
            for j in range(W):
                acc[j] += a * M[k * W + j]
        for j in range(W):
            out[i * W + j] = acc[j]


cdef inline void load6(const double[:, :, :, :] Q, Py_ssize_t s, Py_ssize_t l,
                       double* q) noexcept nogil:
    cdef int i, k
    for i in range(6):
        for k in range(6):
            q[i * 6 + k] = Q[s, l, i, k]


def solve(const double[:, :, :, :] q26, const double[:, :, :, :] q219,
          const double[:, :, :, :] q69, const double[:, :, :, :] q1921,
          const double[:, :, :, :] q912, const double[:, :, :, :] q1221,
          const double[:, :, :, :] q12f, const double[:, :, :, :] Cq,
          const double[:, :, :] D, const double[:, :, :, :] b_leg,
          const double[:, :, :] b_mod, const unsigned char[:, :] contact,
          const int[::1] module_of_leg, double[:, :, ::1] x, double[::1] ratio):
    """Fill x (n, N_LEG L + 6, 2), zero on entry, with the minimum-norm solution of every sample
    (static [..., 0] and dynamic [..., 1]) and ratio (n,) with (smallest / largest Cholesky pivot)²
    of the reduced normal matrix (0 where it is not positive definite; x is NaN there).  The
    counts come from the arrays: L legs (``contact`` (n, L)), M modules (``D`` (n, 6M, 6)), leg l
    on module ``module_of_leg[l]`` (L,) — the model's (8 legs, legs 1–4 on module 1 by default)."""
    cdef Py_ssize_t n = x.shape[0], s
    cdef int l, i, j, k, r, a, b, m, kk, info, ok
    cdef double q[36]
    cdef double JV12[6 * W]
    cdef double JV9[6 * W]
    cdef double JV19[6 * W]
    cdef double JV6[6 * W]
    cdef double JV2[6 * W]
    cdef double CJV[6 * W]
    cdef double NG[NU * W]              # Gᵀ[G | x0] (without G's identity block)
    cdef double X[W * W]               # T[:k]ᵀ T[:k]
    # per leg, kept for the module elimination and the expansion
    cdef double* Gx                    # rows of [G | x0] above the identity block (NGX × W)
    cdef double* Lf                    # Cholesky factor of GᵀG (NU × NU)
    cdef double* T                     # L⁻¹[Gᵀx0 | Hᵀ | (Cq J2)ᵀ] (NU × W)
    cdef double* hl                    # h (2 × 2)
    cdef double* Cv                    # Cq v2 (6 × 2)
    cdef int* kl
    # the reduced normal equations
    cdef double* Ml                    # the leg blocks (2 × 2), then their Cholesky factors
    cdef double* Bz                    # [B_l | r_l] (2 × BZ), then ℓ⁻¹[B_l | r_l] = [W_l | z_l]
    cdef double* S                     # the module rows (nm × nm), then their Schur complement
    cdef double* rm                    # the module right-hand sides (nm × 2), then y_m
    cdef double yl[4]
    cdef double v[2 * NU]
    cdef double xf[2 * NGX]
    cdef double row[W]
    cdef double dmin, dmax, d, acc, t0, t1
    cdef double* g
    cdef double* Tl
    cdef double* Ll
    # the counts, from the arrays (the model's): legs, module rows (6 per module), unknowns
    cdef int nl = contact.shape[1], nm = D.shape[1], ncol = x.shape[1]
    cdef const int* mol = &module_of_leg[0]
    if module_of_leg.shape[0] != nl or ncol != nl * N_LEG + 6 or b_mod.shape[1] != nm:
        raise ValueError("solve: inconsistent sizes (legs, modules, unknowns)")
    for l in range(nl):
        if not 0 <= mol[l] < nm // 6:
            raise ValueError("solve: module_of_leg out of range")
    Gx = <double*> malloc(nl * (NGX * W + NU * NU + NU * W + 4 + 12 + 4 + 2 * BZ)
                          * sizeof(double))
    S = <double*> malloc(nm * (nm + 2) * sizeof(double))
    kl = <int*> malloc(nl * sizeof(int))
    if Gx == NULL or S == NULL or kl == NULL:
        free(Gx)
        free(S)
        free(kl)
        raise MemoryError()
    Lf = Gx + nl * NGX * W
    T = Lf + nl * NU * NU
    hl = T + nl * NU * W
    Cv = hl + nl * 4
    Ml = Cv + nl * 12
    Bz = Ml + nl * 4
    rm = S + nm * nm

    # (nothing below raises: the buffers are freed at the end)
    with nogil:
        for s in range(n):
            ok = 1
            dmin, dmax = 1e300, 0.0
            for l in range(nl):
                kl[l] = NU if contact[s, l] else NU_SWING
                # body 7: w12 = v12 + J12 u, J12 = −[Q_21^12 (free 5) | Q_foot^12 (forces)]
                for i in range(6):
                    for j in range(5):
                        JV12[i * W + j] = -q1221[s, l, i, P5[j]]
                    for j in range(3):
                        JV12[i * W + NU_SWING + j] = -q12f[s, l, i, j]
                    JV12[i * W + NU] = b_leg[s, l, 24 + i, 0]
                    JV12[i * W + NU + 1] = b_leg[s, l, 24 + i, 1]
                # body 6: w9 = r6 + Q_12^9 w12 (w12's my = 0)
                load6(q912, s, l, q)
                qmul(q, JV12, JV9, 1, 0)
                for i in range(6):
                    JV9[i * W + NU] += b_leg[s, l, 18 + i, 0]
                    JV9[i * W + NU + 1] += b_leg[s, l, 18 + i, 1]
                # body 5: w19 = r5 + [Q_21^19 (free 5) | 0] u
                for i in range(6):
                    for j in range(5):
                        JV19[i * W + j] = q1921[s, l, i, P5[j]]
                    for j in range(NU_SWING, NU):
                        JV19[i * W + j] = 0.0
                    JV19[i * W + NU] = b_leg[s, l, 12 + i, 0]
                    JV19[i * W + NU + 1] = b_leg[s, l, 12 + i, 1]
                # body 4: w6 = r4 + Q_9^6 w9 (w9's my = 0)
                load6(q69, s, l, q)
                qmul(q, JV9, JV6, 1, 0)
                for i in range(6):
                    JV6[i * W + NU] += b_leg[s, l, 6 + i, 0]
                    JV6[i * W + NU + 1] += b_leg[s, l, 6 + i, 1]
                # body 3: w2 = r3 + Q_6^2 w6 + Q_19^2 w19
                load6(q26, s, l, q)
                qmul(q, JV6, JV2, 0, 0)
                load6(q219, s, l, q)
                qmul(q, JV19, JV2, 0, 1)
                for i in range(6):
                    JV2[i * W + NU] += b_leg[s, l, i, 0]
                    JV2[i * W + NU + 1] += b_leg[s, l, i, 1]
                # the j2 wrench in the module balance: Cq [J2 | v2]
                load6(Cq, s, l, q)
                qmul(q, JV2, CJV, 0, 0)
                # [G | x0] rows: w2, w6, w19, w9 (free 5), w12 (free 5); then the identity
                g = Gx + l * NGX * W
                for i in range(6):
                    for j in range(W):
                        g[i * W + j] = JV2[i * W + j]
                        g[(6 + i) * W + j] = JV6[i * W + j]
                        g[(12 + i) * W + j] = JV19[i * W + j]
                for i in range(5):
                    for j in range(W):
                        g[(18 + i) * W + j] = JV9[P5[i] * W + j]
                        g[(23 + i) * W + j] = JV12[P5[i] * W + j]
                # Gᵀ[G | x0] by rank-one updates (row r of G times row r of [G | x0])
                for a in range(NU):
                    for j in range(W):
                        row[j] = 0.0
                    for r in range(NGX):
                        t0 = g[r * W + a]
                        for j in range(W):
                            row[j] += t0 * g[r * W + j]
                    for j in range(W):
                        NG[a * W + j] = row[j]
                Tl = T + l * NU * W
                Ll = Lf + l * NU * NU
                for a in range(NU):
                    for b in range(a + 1):
                        Ll[a * NU + b] = NG[a * W + b]
                    Ll[a * NU + a] += 1.0                  # G's identity block
                    Tl[a * W] = NG[a * W + NU]
                    Tl[a * W + 1] = NG[a * W + NU + 1]
                    Tl[a * W + 2] = JV12[4 * W + a]         # Hᵀ: the axis moments of w12, w9
                    Tl[a * W + 3] = JV9[4 * W + a]
                    for j in range(6):
                        Tl[a * W + 4 + j] = CJV[j * W + a]
                hl[4 * l + 0] = JV12[4 * W + NU]
                hl[4 * l + 1] = JV12[4 * W + NU + 1]
                hl[4 * l + 2] = JV9[4 * W + NU]
                hl[4 * l + 3] = JV9[4 * W + NU + 1]
                for i in range(6):
                    Cv[12 * l + 2 * i] = CJV[i * W + NU]
                    Cv[12 * l + 2 * i + 1] = CJV[i * W + NU + 1]
                potrf(NU, Ll, NU)                            # I + ..., positive definite
                trsm(NU, W, Ll, NU, Tl, W, 0)
            # the reduced normal equations, leg by leg: rows 2l, 2l+1 (leg l), 2L + 6m + c
            for a in range(nm):
                for b in range(a + 1):
                    acc = 0.0
                    for k in range(3):
                        acc += D[s, a, k] * D[s, b, k]
                    S[a * nm + b] = acc
                rm[2 * a] = b_mod[s, a, 0]
                rm[2 * a + 1] = b_mod[s, a, 1]
            for l in range(nl):
                m = 6 * mol[l]
                kk = kl[l]
                Tl = T + l * NU * W
                Ll = Lf + l * NU * NU
                # X = T[:k]ᵀT[:k] (rows 2–9): with c = T[:k, 0:2], P = T[:k, 2:4], C = T[:k, 4:]
                for a in range(2, W):
                    for b in range(W):
                        row[b] = 0.0
                    for i in range(kk):
                        t0 = Tl[i * W + a]
                        for b in range(W):
                            row[b] += t0 * Tl[i * W + b]
                    for b in range(W):
                        X[a * W + b] = row[b]
                for a in range(2):
                    Ml[4 * l + 2 * a] = X[(2 + a) * W + 2]
                    Ml[4 * l + 2 * a + 1] = X[(2 + a) * W + 3]
                    for j in range(6):                  # B_l = Pᵀ C
                        Bz[2 * BZ * l + BZ * a + j] = X[(2 + a) * W + 4 + j]
                    for j in range(2):                  # r_l = −h + Pᵀ c
                        Bz[2 * BZ * l + BZ * a + 6 + j] = (X[(2 + a) * W + j]
                                                           - hl[4 * l + 2 * a + j])
                for a in range(6):
                    for b in range(a + 1):              # CᵀC
                        S[(m + a) * nm + m + b] += X[(4 + a) * W + 4 + b]
                    for j in range(2):                  # Cᵀc − Cq v2
                        rm[2 * (m + a) + j] += X[(4 + a) * W + j] - Cv[12 * l + 2 * a + j]
                # eliminate the leg rows: M_l = ℓℓᵀ, [W_l | z_l] = ℓ⁻¹[B_l | r_l]
                info = potrf(2, Ml + 4 * l, 2)
                if info != 0:
                    ok = 0
                    break
                for i in range(2):
                    d = Ml[4 * l + 3 * i]
                    dmin = d if d < dmin else dmin
                    dmax = d if d > dmax else dmax
                trsm(2, BZ, Ml + 4 * l, 2, Bz + 2 * BZ * l, BZ, 0)
                for a in range(6):                      # S −= WᵀW, r_m −= Wᵀz
                    t0 = Bz[2 * BZ * l + a]
                    t1 = Bz[2 * BZ * l + BZ + a]
                    for b in range(a + 1):
                        S[(m + a) * nm + m + b] -= (t0 * Bz[2 * BZ * l + b]
                                                    + t1 * Bz[2 * BZ * l + BZ + b])
                    for j in range(2):
                        rm[2 * (m + a) + j] -= (t0 * Bz[2 * BZ * l + 6 + j]
                                                + t1 * Bz[2 * BZ * l + BZ + 6 + j])
            if ok:
                if potrf(nm, S, nm) != 0:
                    ok = 0
            if not ok:
                ratio[s] = 0.0
                for r in range(ncol):
                    x[s, r, 0] = NAN
                    x[s, r, 1] = NAN
                continue
            for i in range(nm):
                d = S[(nm + 1) * i]
                dmin = d if d < dmin else dmin
                dmax = d if d > dmax else dmax
            ratio[s] = (dmin / dmax) * (dmin / dmax)
            # y_m = S⁻¹ r_m
            trsm(nm, 2, S, nm, rm, 2, 0)
            trsm(nm, 2, S, nm, rm, 2, 1)
            # the spherical joint's forces: D3ᵀ y_m (its moments stay zero)
            for k in range(3):
                t0 = 0.0
                t1 = 0.0
                for a in range(nm):
                    t0 += D[s, a, k] * rm[2 * a]
                    t1 += D[s, a, k] * rm[2 * a + 1]
                x[s, nl * N_LEG + k, 0] = t0
                x[s, nl * N_LEG + k, 1] = t1
            for l in range(nl):
                m = 6 * mol[l]
                kk = kl[l]
                Tl = T + l * NU * W
                Ll = Lf + l * NU * NU
                # y_l = ℓ⁻ᵀ(z_l − W_l y_m)
                for a in range(2):
                    yl[2 * a] = Bz[2 * BZ * l + BZ * a + 6]
                    yl[2 * a + 1] = Bz[2 * BZ * l + BZ * a + 7]
                    for b in range(6):
                        yl[2 * a] -= Bz[2 * BZ * l + BZ * a + b] * rm[2 * (m + b)]
                        yl[2 * a + 1] -= Bz[2 * BZ * l + BZ * a + b] * rm[2 * (m + b) + 1]
                trsm(2, 2, Ml + 4 * l, 2, yl, 2, 1)
                # v = P y_l + C y_m − c, then u = L⁻ᵀ v (leading k × k block)
                for i in range(NU):
                    for j in range(2):
                        v[2 * i + j] = 0.0
                for i in range(kk):
                    for j in range(2):
                        acc = Tl[i * W + 2] * yl[j] + Tl[i * W + 3] * yl[2 + j] - Tl[i * W + j]
                        for b in range(6):
                            acc += Tl[i * W + 4 + b] * rm[2 * (m + b) + j]
                        v[2 * i + j] = acc
                trsm(kk, 2, Ll, NU, v, 2, 1)
                # x = x0 + G u
                g = Gx + l * NGX * W
                for r in range(NGX):
                    xf[2 * r] = g[r * W + NU]
                    xf[2 * r + 1] = g[r * W + NU + 1]
                for i in range(kk):
                    t0 = v[2 * i]
                    t1 = v[2 * i + 1]
                    for r in range(NGX):
                        xf[2 * r] += g[r * W + i] * t0
                        xf[2 * r + 1] += g[r * W + i] * t1
                for r in range(NGX):
                    x[s, N_LEG * l + FREE[r], 0] = xf[2 * r]
                    x[s, N_LEG * l + FREE[r], 1] = xf[2 * r + 1]
                for r in range(NU):
                    x[s, N_LEG * l + FREE[NGX + r], 0] = v[2 * r]
                    x[s, N_LEG * l + FREE[NGX + r], 1] = v[2 * r + 1]
    free(Gx)
    free(S)
    free(kl)


# ---------------------------------------------------------------------------------------------
# the assembly of the legs' blocks (the NumPy twin: dynamics.assemble)

cdef inline void rot_t(bint about_z, double c, double sn, const double* v,
                       double* out) noexcept nogil:
    """out = Rᵀ v for R = Ry(q) or Rz(q) (cos c, sin sn)."""
    if about_z:
        out[0] = c * v[0] + sn * v[1]
        out[1] = -sn * v[0] + c * v[1]
        out[2] = v[2]
    else:
        out[0] = c * v[0] - sn * v[2]
        out[1] = v[1]
        out[2] = sn * v[0] + c * v[2]


cdef inline void cross(const double* a, const double* b, double* out) noexcept nogil:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


cdef inline void child(const double* par, const double* p, bint about_z, double c, double sn,
                       double qd, double qdd, double* st) noexcept nogil:
    """Body-axes state (g, ω, α, a: 12) of a child frame T = Trans(p) Rot(axis, q) from its
    parent's: ω = Rᵀω_p + q̇e, α = Rᵀα_p + q̈e + (Rᵀω_p) × q̇e,
    a = Rᵀ(a_p + α_p × p + ω_p × (ω_p × p)), g = Rᵀ g_p (dynamics._child)."""
    cdef double t1[3]
    cdef double t2[3]
    cdef double ao[3]
    cdef double wr[3]
    cdef int k, e = 2 if about_z else 1
    rot_t(about_z, c, sn, par, st)                      # g
    rot_t(about_z, c, sn, par + 3, wr)                  # Rᵀω_p
    cross(par + 6, p, t1)
    cross(par + 3, p, t2)
    cross(par + 3, t2, ao)
    for k in range(3):
        ao[k] += par[9 + k] + t1[k]
    rot_t(about_z, c, sn, ao, st + 9)                   # a
    rot_t(about_z, c, sn, par + 6, st + 6)              # Rᵀα_p
    for k in range(3):
        st[3 + k] = wr[k]
    st[3 + e] += qd
    # (Rᵀω_p) × q̇e
    t1[0] = 0.0
    t1[1] = 0.0
    t1[2] = 0.0
    t1[e] = qd
    cross(wr, t1, t2)
    for k in range(3):
        st[6 + k] += t2[k]
    st[6 + e] += qdd


cdef inline void qblock(const double* R, const double* p, double sign, double* Q) noexcept nogil:
    """Q (6 × 6, row-major) = sign [[R, 0], [S(p) R, R]] (dynamics._qblock), R row-major 3 × 3."""
    cdef int i, j
    for i in range(3):
        for j in range(3):
            Q[6 * i + j] = sign * R[3 * i + j]
            Q[6 * (3 + i) + 3 + j] = sign * R[3 * i + j]
            Q[6 * i + 3 + j] = 0.0
    for j in range(3):
        Q[18 + j] = sign * (p[1] * R[6 + j] - p[2] * R[3 + j])
        Q[24 + j] = sign * (p[2] * R[j] - p[0] * R[6 + j])
        Q[30 + j] = sign * (p[0] * R[3 + j] - p[1] * R[j])


cdef inline void rot_y(double c, double sn, double* R) noexcept nogil:
    R[0] = c; R[1] = 0.0; R[2] = sn
    R[3] = 0.0; R[4] = 1.0; R[5] = 0.0
    R[6] = -sn; R[7] = 0.0; R[8] = c


cdef inline void wrenches(const double* st, double m, const double* cg, const double* I,
                          double* out) noexcept nogil:
    """−(gravity) and −(gravity + inertia) wrenches of a body in its frame about its origin into
    out (6 × 2, row-major) [:, 0] and [:, 1] (dynamics._wrenches)."""
    cdef double fg[3]
    cdef double ng[3]
    cdef double aG[3]
    cdef double t1[3]
    cdef double t2[3]
    cdef double Iw[3]
    cdef double wIw[3]
    cdef double maG[3]
    cdef double cm[3]
    cdef int k
    for k in range(3):
        fg[k] = m * st[k]
    cross(cg, fg, ng)
    cross(st + 6, cg, t1)
    cross(st + 3, cg, t2)
    cross(st + 3, t2, aG)
    for k in range(3):
        aG[k] += st[9 + k] + t1[k]
        maG[k] = m * aG[k]
        Iw[k] = I[3 * k] * st[3] + I[3 * k + 1] * st[4] + I[3 * k + 2] * st[5]
    cross(st + 3, Iw, wIw)
    cross(cg, maG, cm)
    for k in range(3):
        out[2 * k] = -fg[k]
        out[2 * (3 + k)] = -ng[k]
        out[2 * k + 1] = -(fg[k] - maG[k])
        out[2 * (3 + k) + 1] = -(ng[k] - (I[3 * k] * st[6] + I[3 * k + 1] * st[7]
                                          + I[3 * k + 2] * st[8]) - wIw[k] - cm[k])


def assemble_legs(const double[:, :, :, :] q, const double[:, :, :] mod,
                  const double[:, :, :, :] Rm, const double[:, ::1] geo,
                  const double[:, ::1] mass, const double[:, :, ::1] cg,
                  const double[:, :, :, ::1] inertia,
                  double[:, :, :, ::1] q26, double[:, :, :, ::1] q219,
                  double[:, :, :, ::1] q69, double[:, :, :, ::1] q1921,
                  double[:, :, :, ::1] q912, double[:, :, :, ::1] q12f,
                  double[:, :, :, ::1] Cq, double[:, :, :, ::1] b_leg):
    """The legs' blocks of :func:`octopod.dynamics.assemble`, sample by sample and leg by leg.

    q (n, L, 3, 6): value, first and second derivative of θ2, θ6, θ9, θ12, θ19, θ21; mod (n, L, 12)
    the state (g, ω, α, a in its body axes) of each leg's module; Rm (n, L, 3, 3) its rotation;
    geo (L, 14): hip (3), d3, d4, d5, d7, d8, d10, d11, d13, d14, d18, d20; mass (5, L), cg
    (5, L, 3), inertia (5, L, 3, 3) of bodies 3–7. Fills Q_6^2, Q_19^2, Q_9^6, Q_21^19, Q_12^9,
    Q_foot^12, Cq (n, L, 6, 6) and b_leg (n, L, 30, 2). L, the number of legs, is q's."""
    cdef Py_ssize_t n = q.shape[0], s
    cdef int l, i, j, k
    cdef double st_c[12]
    cdef double st2[12]
    cdef double st6[12]
    cdef double st9[12]
    cdef double st12[12]
    cdef double st19[12]
    cdef double cs[6]
    cdef double sn[6]
    cdef double p[3]
    cdef double R[9]
    cdef double Rz[9]
    cdef double A[9]
    cdef double R12[9]
    cdef double cb, sb
    cdef double* sts[5]
    with nogil:
        for s in range(n):
            for l in range(q.shape[1]):
                for k in range(6):
                    cs[k] = cos(q[s, l, 0, k])
                    sn[k] = sin(q[s, l, 0, k])
                for k in range(12):
                    st_c[k] = mod[s, l, k]
                # θ2 about z at the hip, then θ6, θ9, θ12 and θ19 about y
                p[0] = geo[l, 0]; p[1] = geo[l, 1]; p[2] = geo[l, 2]
                child(st_c, p, 1, cs[0], sn[0], q[s, l, 1, 0], q[s, l, 2, 0], st2)
                p[0] = geo[l, 4]; p[1] = geo[l, 5]; p[2] = geo[l, 3]
                child(st2, p, 0, cs[1], sn[1], q[s, l, 1, 1], q[s, l, 2, 1], st6)
                rot_y(cs[1], sn[1], R)
                qblock(R, p, 1.0, &q26[s, l, 0, 0])
                p[0] = geo[l, 6]; p[1] = geo[l, 7]; p[2] = 0.0
                child(st6, p, 0, cs[2], sn[2], q[s, l, 1, 2], q[s, l, 2, 2], st9)
                rot_y(cs[2], sn[2], R)
                qblock(R, p, 1.0, &q69[s, l, 0, 0])
                p[0] = geo[l, 8]; p[1] = -geo[l, 9]; p[2] = 0.0
                child(st9, p, 0, cs[3], sn[3], q[s, l, 1, 3], q[s, l, 2, 3], st12)
                rot_y(cs[3], sn[3], R)
                qblock(R, p, 1.0, &q912[s, l, 0, 0])
                p[0] = geo[l, 4]; p[1] = geo[l, 5]; p[2] = geo[l, 3] - geo[l, 12]
                child(st2, p, 0, cs[4], sn[4], q[s, l, 1, 4], q[s, l, 2, 4], st19)
                rot_y(cs[4], sn[4], R)
                qblock(R, p, 1.0, &q219[s, l, 0, 0])
                p[0] = geo[l, 13]; p[1] = 0.0; p[2] = 0.0
                rot_y(cs[5], sn[5], R)
                qblock(R, p, 1.0, &q1921[s, l, 0, 0])
                # Cq = −Q(Rz(θ2), hip)
                Rz[0] = cs[0]; Rz[1] = -sn[0]; Rz[2] = 0.0
                Rz[3] = sn[0]; Rz[4] = cs[0]; Rz[5] = 0.0
                Rz[6] = 0.0; Rz[7] = 0.0; Rz[8] = 1.0
                p[0] = geo[l, 0]; p[1] = geo[l, 1]; p[2] = geo[l, 2]
                qblock(Rz, p, -1.0, &Cq[s, l, 0, 0])
                # the foot block: Q(R12ᵀ, (d13 + d14, 0, 0)), R12 = R_module Rz(θ2) Ry(θ6 + θ9 + θ12)
                cb = cos(q[s, l, 0, 1] + q[s, l, 0, 2] + q[s, l, 0, 3])
                sb = sin(q[s, l, 0, 1] + q[s, l, 0, 2] + q[s, l, 0, 3])
                for i in range(3):
                    for j in range(3):
                        A[3 * i + j] = (Rm[s, l, i, 0] * Rz[j] + Rm[s, l, i, 1] * Rz[3 + j]
                                        + Rm[s, l, i, 2] * Rz[6 + j])
                rot_y(cb, sb, R)
                for i in range(3):
                    for j in range(3):       # R12ᵀ[i, j] = R12[j, i]
                        R12[3 * i + j] = A[3 * j] * R[i] + A[3 * j + 1] * R[3 + i] + A[3 * j + 2] * R[6 + i]
                p[0] = geo[l, 10] + geo[l, 11]; p[1] = 0.0; p[2] = 0.0
                qblock(R12, p, 1.0, &q12f[s, l, 0, 0])
                # right-hand sides: bodies 3, 4, 5, 6, 7 in frames 2, 6, 19, 9, 12
                sts[0] = st2; sts[1] = st6; sts[2] = st19; sts[3] = st9; sts[4] = st12
                for k in range(5):
                    wrenches(sts[k], mass[k, l], &cg[k, l, 0], &inertia[k, l, 0, 0], &b_leg[s, l, 6 * k, 0])


def module_blocks(const double[:, :, :, :] R, const double[:, :, :, :] Rd,
                  const double[:, :, :, :] Rdd, const double[:, :, :] pdd, double gravity,
                  const double[::1] s1, const double[::1] s2, const double[::1] mass,
                  const double[:, ::1] cg, const double[:, :, ::1] inertia,
                  double[:, :, ::1] mod, double[:, :, ::1] D, double[:, :, ::1] b_mod):
    """The modules' part of :func:`octopod.dynamics.assemble` (:func:`octopod.dynamics.
    module_blocks` is its NumPy twin), sample by sample: from the modules' rotation jets R, Ṙ, R̈
    (n, M, 3, 3) and centre accelerations p̈ (n, M, 3), fills mod (n, M, 12) with g, ω, α and a
    in each module's body axes ([ω]× = Ṙ Rᵀ, [α]× = R̈ Rᵀ + Ṙ Ṙᵀ:
    rotations.angular_from_rotation_jet),
    b_mod (n, 6M, 2) with each module's −(gravity) and −(gravity + inertia) wrench, and D
    (n, 12, 6) with the spherical joint's blocks −Q(I, s1) and Q(R2ᵀR1, s2): two modules."""
    cdef Py_ssize_t n = R.shape[0], s
    cdef int M = R.shape[1], j, i, k
    cdef double w[3]
    cdef double a[3]
    cdef double st[12]
    cdef double B[9]
    cdef double E[9]
    if M != 2 or D.shape[1] != 12 or b_mod.shape[1] != 6 * M or mod.shape[1] != M:
        raise ValueError("module_blocks: two modules")
    for i in range(9):
        E[i] = 1.0 if i % 4 == 0 else 0.0
    with nogil:
        for s in range(n):
            for j in range(M):
                for i in range(3):
                    w[i] = 0.0
                    a[i] = 0.0
                for k in range(3):
                    w[0] += Rd[s, j, 2, k] * R[s, j, 1, k]
                    w[1] += Rd[s, j, 0, k] * R[s, j, 2, k]
                    w[2] += Rd[s, j, 1, k] * R[s, j, 0, k]
                for k in range(3):
                    a[0] += Rdd[s, j, 2, k] * R[s, j, 1, k]
                    a[1] += Rdd[s, j, 0, k] * R[s, j, 2, k]
                    a[2] += Rdd[s, j, 1, k] * R[s, j, 0, k]
                for k in range(3):
                    a[0] += Rd[s, j, 2, k] * Rd[s, j, 1, k]
                    a[1] += Rd[s, j, 0, k] * Rd[s, j, 2, k]
                    a[2] += Rd[s, j, 1, k] * Rd[s, j, 0, k]
                for i in range(3):          # Rᵀ v: the body axes
                    st[i] = -gravity * R[s, j, 2, i]
                    st[3 + i] = R[s, j, 0, i] * w[0] + R[s, j, 1, i] * w[1] + R[s, j, 2, i] * w[2]
                    st[6 + i] = R[s, j, 0, i] * a[0] + R[s, j, 1, i] * a[1] + R[s, j, 2, i] * a[2]
                    st[9 + i] = (R[s, j, 0, i] * pdd[s, j, 0] + R[s, j, 1, i] * pdd[s, j, 1]
                                 + R[s, j, 2, i] * pdd[s, j, 2])
                for k in range(12):
                    mod[s, j, k] = st[k]
                wrenches(st, mass[j], &cg[j, 0], &inertia[j, 0, 0], &b_mod[s, 6 * j, 0])
            # the spherical joint at J: −Q(I, s1) on module 1, Q(R2ᵀR1, s2) on module 2
            for i in range(3):
                for k in range(3):
                    B[3 * i + k] = (R[s, 1, 0, i] * R[s, 0, 0, k] + R[s, 1, 1, i] * R[s, 0, 1, k]
                                    + R[s, 1, 2, i] * R[s, 0, 2, k])
            qblock(E, &s1[0], -1.0, &D[s, 0, 0])
            qblock(B, &s2[0], 1.0, &D[s, 6, 0])
