# cython: boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled needed friction (issues 15 and 12): :func:`octopod.feasibility.mu_required` on a
time-ordered batch of samples, one after the other, each of its dynamics modes warm-started from
that mode's previous certified optima (:func:`mu_sequence` says the order of the routes); and
the per-foot and centre-of-pressure columns (:func:`contact_columns`) and the support margins.

For each sample: the two "module with its legs" wrench balances M z = M z₀ on z = (stance-foot
forces, F_12) (:func:`octopod.feasibility.module_balance`) and an orthonormal basis N of their
null space, shared by the sample's modes — module by module where it applies
(:func:`block_nullspace`), else by one Householder QR of Mᵀ (:func:`nullspace`, as NumPy's
``qr(mode="complete")``).  For each mode, the active-set Newton method with its optimality
certificate of :func:`octopod.feasibility._mu_newton` — the NumPy twin, which stays the tested
reference: the same start rule (forces projected on this problem's balanced set by least squares,
the start's active and unloaded feet), the same damping, stall rule, foot updates and
certificate, so that a certified μ is exact (see :func:`octopod.feasibility.mu_required_warm`
for the argument); its steps solve the same optimality system, but with the unloaded feet's
linear constraints eliminated (:func:`kkt_reduced`, which drops the system's 1e-10
regularization on those rows) and, where the last step was full and cut the residual by
``CHORD``, with the last factorization again (a chord step) — the residual, not the step,
decides convergence; the zero test; for the hard problems (transitions, cold starts) a
primal–dual interior-point method whose point Newton finishes (:func:`ipm`,
:func:`ipm_newton`; twin :func:`octopod.feasibility._mu_ipm`), and where that does not certify
Dinkelbach's iteration on a log-barrier path.  A problem without a certificate is returned
flagged (an attained upper bound) or unsolved; :func:`octopod.feasibility.mu_required` solves the unsolved ones with the NumPy path.

The factorizations (LU with partial pivoting of ≤ 40 × 40, Householder QR of ≤ 27 × 12 and of
the unloaded feet's ≤ 15 × 12 rows) are written here rather than called from LAPACK for the
reason given in :mod:`octopod._nekernel`: at these sizes a library call costs more than the
arithmetic.
"""

from libc.math cimport sqrt, fabs, log, INFINITY, NAN, isfinite

import numpy as np

cdef enum:
    MMODES = 2      # dynamics modes solved together
    CMAX = 8        # stance feet
    ZMAX = 27       # unknowns of the module balances: 3 CMAX + 3
    KMAX = 15       # null-space dimension: ZMAX − 12
    NMAX = 40       # Newton unknowns: KMAX + 1 + 3 CMAX
    NEQ = 12        # the two module wrench balances
    LMAX = 64       # legs (sequence_inputs)



#: the null space module by module where it applies (:func:`block_nullspace`), else one QR
cdef bint BLOCKS = True
#: :func:`mu_sequence` keeps each module's QR and internal forces while its stance feet stay
#: where they are (:class:`ModGeo`; off only for the tests)
cdef bint GEO_CACHE = True
#: a warm Newton try (:func:`warm_newton`) whose residual is still above GIVEUP_RES after
#: GIVEUP_IT steps gives up (measured on the default run at 100 Hz: the warm tries that
#: certify are below 1e-2 after 3 steps but for 1 in 400, those that fail above it in 2 of 3;
#: the kernel 8 % faster, as many certified; at 1 kHz the same time)
cdef int GIVEUP_IT = 3
cdef double GIVEUP_RES = 1e-2
#: a module whose wrench map's R has a diagonal below this fraction of its largest (feet
#: nearly on a line) takes the one-QR path: the F_12 directions, A_j⁺ (e_r, 0), are then
#: computed to ≈ 1e-16 / BLOCK_RCOND
cdef double BLOCK_RCOND = 1e-4

#: a Newton step damped below this twice in a row stops the method (no certificate)
cdef double STALL = 1e-4

#: Newton reuses its last factorization (a chord step) where the last step was full and cut
#: the residual by this factor or more
cdef double CHORD = 1e-4

cdef long N_ITER = 0      # Newton iterations (statistics, for the benchmark)
cdef long N_BARRIER = 0   # Newton steps on the barrier path of Dinkelbach's steps
cdef long N_OUT = 0       # Dinkelbach steps
cdef long N_GEO_HIT = 0   # block_nullspace's modules kept from the sample before (statistics)
cdef long N_GEO_MISS = 0  # and made anew


cdef struct ApexBasis:
    # the unloaded feet's constraints f_i(y) = 0 of :func:`newton`, F y = −f0 (F: their 3a rows
    # of Fy, q = 3a < k): Z (k × p, p = k − q) an orthonormal basis of F's null space and
    # P1 = F⁺ = Fᵀ (F Fᵀ)⁻¹ (k × q), from the Householder QR of Fᵀ
    int q, p
    double Z[KMAX * KMAX]         # Z[l * KMAX + j]
    double P1[KMAX * 3 * CMAX]    # P1[l * 3 CMAX + j]


cdef struct Prob:
    int c, k
    double scale
    double f0s[CMAX * 3]          # the solver's forces / scale
    double Fy[CMAX * 3 * KMAX]    # feet rows of N: Fy[(i*3 + r)*KMAX + j]
    double nrm[CMAX * 3]
    double t1[CMAX * 3]           # the tangents of each foot (:func:`tangents`)
    double t2[CMAX * 3]
    double a[CMAX]                # f_n = a + b·y
    double b[CMAX * KMAX]
    double cc[CMAX * 2]           # f_t = cc + Dm y (tangent coordinates)
    double Dm[CMAX * 2 * KMAX]
    double Nf[3 * KMAX]           # the F_12 rows of N: Fyᵀ Fy = I − Nfᵀ Nf (N orthonormal to
                                  # round-off: tests/test_feaskernel.py, 1e-12)
    double S3[9]                  # (I₃ − Nf Nfᵀ)⁻¹, row-major, for project()
    int s3ok                      # 0 if I₃ − Nf Nfᵀ is singular
    # the geometry's last ApexBasis (shared by its modes and Newton's tries): for the unloaded
    # feet of bit mask ab_mask (−1: none yet), ab_ok whether it exists
    int ab_mask, ab_ok
    ApexBasis ab


cdef inline int pivot(int n, double* A, int lda, int j) noexcept nogil:
    """Partial pivoting at column j of A (row-major n × n): the row of the largest |A[i, j]|,
    i ≥ j, exchanged with row j; returns it, or −1 if that entry is zero or not finite."""
    cdef int i, r, p = j
    cdef double m = fabs(A[j * lda + j]), tmp
    for i in range(j + 1, n):
        if fabs(A[i * lda + j]) > m:
            m = fabs(A[i * lda + j])
            p = i
    if not (m > 0.0 and isfinite(m)):
        return -1
    if p != j:
        for r in range(n):
            tmp = A[j * lda + r]
            A[j * lda + r] = A[p * lda + r]
            A[p * lda + r] = tmp
    return p


cdef int lu_solve(int n, double* A, int lda, double* rhs) noexcept nogil:
    """Solve A x = rhs in place (A row-major n × n, destroyed; rhs := x) by Gaussian elimination
    with partial pivoting; returns 0, or 1 if a pivot is zero or not finite."""
    cdef int i, j, r, p
    cdef double m, piv, tmp
    for j in range(n):
        p = pivot(n, A, lda, j)
        if p < 0:
            return 1
        if p != j:
            tmp = rhs[j]
            rhs[j] = rhs[p]
            rhs[p] = tmp
        piv = A[j * lda + j]
        for i in range(j + 1, n):
            m = A[i * lda + j] / piv
            if m != 0.0:
                for r in range(j + 1, n):
                    A[i * lda + r] -= m * A[j * lda + r]
                rhs[i] -= m * rhs[j]
    for j in range(n - 1, -1, -1):
        tmp = rhs[j]
        for r in range(j + 1, n):
            tmp -= A[j * lda + r] * rhs[r]
        rhs[j] = tmp / A[j * lda + j]
    return 0


cdef int lu_factor(int n, double* A, int lda, int* piv) noexcept nogil:
    """A := its LU factors (row-major n × n: unit L below the diagonal, U on and above it) by
    the elimination of :func:`lu_solve`, the row exchanges in piv, for :func:`lu_apply`;
    returns 0, or 1 if a pivot is zero or not finite."""
    cdef int i, j, r, p
    cdef double m, pv
    for j in range(n):
        p = pivot(n, A, lda, j)
        if p < 0:
            return 1
        piv[j] = p
        pv = A[j * lda + j]
        for i in range(j + 1, n):
            m = A[i * lda + j] / pv
            A[i * lda + j] = m
            if m != 0.0:
                for r in range(j + 1, n):
                    A[i * lda + r] -= m * A[j * lda + r]
    return 0


cdef void lu_apply(int n, const double* A, int lda, const int* piv, double* rhs) noexcept nogil:
    """rhs := A⁻¹ rhs from :func:`lu_factor`'s A and piv: the row exchanges, then the two
    triangular solves (each row of rhs gets the arithmetic of :func:`lu_solve`, in its order)."""
    cdef int i, j, r
    cdef double tmp
    for j in range(n):
        if piv[j] != j:
            tmp = rhs[j]
            rhs[j] = rhs[piv[j]]
            rhs[piv[j]] = tmp
    for j in range(n):
        tmp = rhs[j]
        if tmp != 0.0:
            for i in range(j + 1, n):
                if A[i * lda + j] != 0.0:
                    rhs[i] -= A[i * lda + j] * tmp
    for j in range(n - 1, -1, -1):
        tmp = rhs[j]
        for r in range(j + 1, n):
            tmp -= A[j * lda + r] * rhs[r]
        rhs[j] = tmp / A[j * lda + j]


cdef inline int householder(int m, int n, double* A, int lda, double* V, int ldv) noexcept nogil:
    """A = QR of A (m × n, m ≥ n, row-major, leading dimension lda) by Householder reflectors:
    A := R on and above its diagonal (below it, round-off), Q = H_0 … H_{n−1} with
    H_j = I − 2 v_j v_jᵀ, the unit vectors v_j the columns of V (m × n, leading dimension ldv;
    zero above row j).  Returns how many columns had nothing left to reflect (v_j = 0, H_j = I:
    the column already zero on and below the diagonal)."""
    cdef int i, j, l, zero = 0
    cdef double s, nx, alpha
    for j in range(n):
        nx = 0.0
        for i in range(j, m):
            nx += A[i * lda + j] * A[i * lda + j]
        nx = sqrt(nx)
        alpha = -nx if A[j * lda + j] >= 0.0 else nx
        for i in range(m):
            V[i * ldv + j] = A[i * lda + j] if i >= j else 0.0
        V[j * ldv + j] -= alpha
        s = 0.0
        for i in range(j, m):
            s += V[i * ldv + j] * V[i * ldv + j]
        s = sqrt(s)
        if s > 0.0:
            for i in range(j, m):
                V[i * ldv + j] /= s
        else:
            zero += 1
        # A[j:, j:] := (I − 2 v vᵀ) A[j:, j:]
        for l in range(j, n):
            s = 0.0
            for i in range(j, m):
                s += V[i * ldv + j] * A[i * lda + l]
            for i in range(j, m):
                A[i * lda + l] -= 2.0 * s * V[i * ldv + j]
    return zero


cdef inline void apply_q(const double* V, int ldv, int n, int m, double* x,
                         int incx) noexcept nogil:
    """x := Q x (x of m entries, stride incx), Q = H_0 … H_{n−1} of :func:`householder`."""
    cdef int a, i
    cdef double sv
    for a in range(n - 1, -1, -1):
        sv = 0.0
        for i in range(a, m):
            sv += V[i * ldv + a] * x[i * incx]
        for i in range(a, m):
            x[i * incx] -= 2.0 * sv * V[i * ldv + a]


cdef void nullspace(int m, double* A, double* N) noexcept nogil:
    """N (m × (m − 12), row-major, leading dimension KMAX) := an orthonormal basis of the null
    space of Aᵀ, A (m × 12, row-major, destroyed): the last columns of Q of A = QR (Householder)."""
    cdef double V[ZMAX * NEQ]
    cdef int i, l, kk = m - NEQ
    householder(m, NEQ, A, NEQ, V, NEQ)
    # N = H_0 H_1 … H_11 [0; I]
    for i in range(m):
        for l in range(kk):
            N[i * KMAX + l] = 1.0 if i == NEQ + l else 0.0
    for l in range(kk):
        apply_q(V, NEQ, NEQ, m, &N[l], KMAX)


cdef inline void tangents(const double* n, double* t1, double* t2) noexcept nogil:
    """As constrained._tangents: t1 = n × e (e = x̂ unless |n_x| ≥ 0.9, then ŷ), t2 = n × t1."""
    cdef double e0 = 1.0, e1 = 0.0, s
    if not fabs(n[0]) < 0.9:
        e0 = 0.0
        e1 = 1.0
    # n × (e0, e1, 0)
    t1[0] = -n[2] * e1
    t1[1] = n[2] * e0
    t1[2] = n[0] * e1 - n[1] * e0
    s = sqrt(t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2])
    t1[0] /= s
    t1[1] /= s
    t1[2] /= s
    t2[0] = n[1] * t1[2] - n[2] * t1[1]
    t2[1] = n[2] * t1[0] - n[0] * t1[2]
    t2[2] = n[0] * t1[1] - n[1] * t1[0]


cdef inline void apply_q6(const double* V, int mj, double* x) noexcept nogil:
    """x := Q x, Q = H_0 … H_5 the Householder reflectors of a QR of an mj × 6 matrix (their
    unit vectors the columns of V, leading dimension 6): :func:`apply_q` written out for six
    reflectors and a constant stride, like the QR of :func:`block_nullspace`, which is
    :func:`householder`'s for six columns (once per sample: the general functions there
    measured the whole kernel 3 % slower on the default run's problems)."""
    cdef int a, i
    cdef double sv
    for a in range(5, -1, -1):
        sv = 0.0
        for i in range(a, mj):
            sv += V[i * 6 + a] * x[i]
        for i in range(a, mj):
            x[i] -= 2.0 * sv * V[i * 6 + a]


cdef struct ModGeo:
    # the part of :func:`block_nullspace` for one module that depends only on where its stance
    # feet are relative to each other (a module's internal forces do not depend on the point
    # moments are taken about): :func:`mu_sequence` keeps it from sample to sample while the
    # module's stance feet stay where they are (a support phase: the feet do not move)
    bint valid
    int cnt
    double d[3 * CMAX]            # the feet from the module's first stance foot, (cnt, 3)
    double V[3 * CMAX * 6]        # the Householder vectors of the QR of A'_jᵀ (mj × 6)
    double R[36]                  # its R (6 × 6, upper)
    double X[3 * CMAX * 3 * CMAX] # the internal forces: mj × (mj − 6), leading dimension 3 CMAX


cdef int module_qr(int cnt, const double* d, ModGeo* G) noexcept nogil:
    """G := the QR of A'_jᵀ (mj × 6, mj = 3 cnt) for feet at d (cnt × 3) from the module's first
    stance foot — the force rows (identity) and the moment rows ([d]×) of each foot — by
    Householder reflectors, and the module's internal forces Q e_t, t = 6 … mj − 1.  Returns 1,
    or 0 where A'_j is (nearly) rank deficient (feet nearly on a line: the general path)."""
    cdef double At[3 * CMAX * 6]
    cdef double x[3 * CMAX]
    cdef int mj = 3 * cnt, i, t, r, a, l
    cdef double nx, alpha, sv, rmax = 0.0
    G.valid = False
    for i in range(mj * 6):
        At[i] = 0.0
    for t in range(cnt):
        for r in range(3):
            At[(3 * t + r) * 6 + r] = 1.0
            G.d[3 * t + r] = d[3 * t + r]
        At[(3 * t + 0) * 6 + 4] = d[3 * t + 2]
        At[(3 * t + 0) * 6 + 5] = -d[3 * t + 1]
        At[(3 * t + 1) * 6 + 3] = -d[3 * t + 2]
        At[(3 * t + 1) * 6 + 5] = d[3 * t + 0]
        At[(3 * t + 2) * 6 + 3] = d[3 * t + 1]
        At[(3 * t + 2) * 6 + 4] = -d[3 * t + 0]
    for a in range(6):
        nx = 0.0
        for i in range(a, mj):
            nx += At[i * 6 + a] * At[i * 6 + a]
        nx = sqrt(nx)
        alpha = -nx if At[a * 6 + a] >= 0.0 else nx
        for i in range(mj):
            G.V[i * 6 + a] = At[i * 6 + a] if i >= a else 0.0
        G.V[a * 6 + a] -= alpha
        sv = 0.0
        for i in range(a, mj):
            sv += G.V[i * 6 + a] * G.V[i * 6 + a]
        sv = sqrt(sv)
        if not sv > 0.0:
            return 0
        for i in range(a, mj):
            G.V[i * 6 + a] /= sv
        for l in range(a, 6):
            sv = 0.0
            for i in range(a, mj):
                sv += G.V[i * 6 + a] * At[i * 6 + l]
            for i in range(a, mj):
                At[i * 6 + l] -= 2.0 * sv * G.V[i * 6 + a]
        for l in range(6):
            G.R[a * 6 + l] = At[a * 6 + l] if l >= a else 0.0
        if fabs(G.R[a * 6 + a]) > rmax:
            rmax = fabs(G.R[a * 6 + a])
    for a in range(6):
        if not fabs(G.R[a * 6 + a]) > BLOCK_RCOND * rmax:
            return 0                        # feet (nearly) on a line: the general path
    # the module's internal forces: Q e_t, t = 6 .. mj − 1 (Q = H_0 … H_5)
    for t in range(6, mj):
        for i in range(mj):
            x[i] = 1.0 if i == t else 0.0
        apply_q6(G.V, mj, x)
        for i in range(mj):
            G.X[i * 3 * CMAX + t - 6] = x[i]
    G.cnt = cnt
    G.valid = True
    return 1


cdef int block_nullspace(int c, const double* p, const long* mod, double* N,
                         ModGeo* cache=NULL) noexcept nogil:
    """N (3c + 3 rows, leading dimension KMAX) := an orthonormal basis of the null space of the
    module balances built module by module, where each module has ≥ 3 stance feet whose
    wrench map A_j (6 × 3 c_j: forces; moments p × f about the joint) has full rank: the null
    space of each A_j (the module's internal forces, from a Householder QR of A_jᵀ), and the
    three F_12 directions (F_12 = e_r with module 1's feet carrying A_1⁺ (e_r, 0), module 2's
    A_2⁺ (−e_r, 0): module 1 receives −F_12), orthonormalized (Cholesky of their Gram).  The
    groups are orthogonal (range(A_jᵀ) ⟂ null(A_j)); the same subspace as :func:`nullspace`,
    at a fraction of its cost.  Returns 1, or 0 where it does not apply (N then partly written:
    the caller builds it by :func:`nullspace`).

    The QR is of A'_jᵀ, moments about the module's first stance foot p₀ (:func:`module_qr`):
    A'_j = T A_j with T = [I 0; −[p₀]× I] invertible, so the same null space, and
    A_j⁺ b = A'_j⁺ T b.  With ``cache`` (two :class:`ModGeo`; NULL: none) a module whose stance
    feet are where they were at the last call (their positions from p₀ the same to 1e-14 of
    their size) keeps its QR and internal forces, and only its F_12 directions are computed."""
    global N_GEO_HIT, N_GEO_MISS
    cdef int idx[2][CMAX]
    cdef int cnt[2]
    cdef double W[ZMAX * 3]
    cdef double x[3 * CMAX]
    cdef double u[6]
    cdef double bq[6]
    cdef double G[9]
    cdef double Lc[9]
    cdef int m = 3 * c + 3, kk = m - NEQ, i, j, t, r, q, l, a, col = 0, mj, i0
    cdef double sv, sgn, tol
    cdef bint second = False, hit
    cdef ModGeo local
    cdef ModGeo* M
    cnt[0] = cnt[1] = 0
    for i in range(c):
        idx[mod[i]][cnt[mod[i]]] = i
        cnt[mod[i]] += 1
    if cnt[0] < 3 or cnt[1] < 3:
        return 0
    for i in range(m * 3):
        W[i] = 0.0
    for j in range(2):
        mj = 3 * cnt[j]
        M = &cache[j] if cache != NULL else &local
        i0 = idx[j][0]
        tol = 0.0
        for t in range(cnt[j]):
            for r in range(3):
                x[3 * t + r] = p[3 * idx[j][t] + r] - p[3 * i0 + r]
                if fabs(x[3 * t + r]) > tol:
                    tol = fabs(x[3 * t + r])
        tol *= 1e-14
        hit = cache != NULL and M.valid and M.cnt == cnt[j]
        if hit:
            for t in range(mj):
                if not fabs(x[t] - M.d[t]) <= tol:
                    hit = False
                    break
        if cache != NULL:
            if hit:
                N_GEO_HIT += 1
            else:
                N_GEO_MISS += 1
        if not hit and not module_qr(cnt[j], x, M):
            return 0
        # the module's internal forces: its columns of N
        for t in range(mj - 6):
            for q in range(m):
                N[q * KMAX + col] = 0.0
            for q in range(cnt[j]):
                for r in range(3):
                    N[(3 * idx[j][q] + r) * KMAX + col] = M.X[(3 * q + r) * 3 * CMAX + t]
            col += 1
        # the F_12 directions: the least-norm feet forces A_j⁺ (s_j e_r, 0) = Q [R⁻ᵀ b; 0],
        # b = T (s_j e_r, 0) = (s_j e_r, −p₀ × s_j e_r) (p₀ from the joint point)
        sgn = 1.0 if j == 0 else -1.0
        for r in range(3):
            for a in range(6):
                bq[a] = 0.0
            bq[r] = sgn
            bq[3 + (r + 1) % 3] = -sgn * p[3 * i0 + (r + 2) % 3]
            bq[3 + (r + 2) % 3] = sgn * p[3 * i0 + (r + 1) % 3]
            for a in range(6):
                sv = bq[a]
                for q in range(a):
                    sv -= M.R[q * 6 + a] * u[q]
                u[a] = sv / M.R[a * 6 + a]
            for i in range(mj):
                x[i] = u[i] if i < 6 else 0.0
            apply_q6(M.V, mj, x)
            for q in range(cnt[j]):
                for l in range(3):
                    W[(3 * idx[j][q] + l) * 3 + r] = x[3 * q + l]
    for r in range(3):
        W[(3 * c + r) * 3 + r] = 1.0
    # orthonormal: W := W L⁻ᵀ with L Lᵀ = Wᵀ W.  Cholesky-QR loses orthogonality as cond(W)²:
    # where L's diagonal spans more than 10 (feet nearly on a line), a second pass restores
    # it to round-off
    for a in range(2):
        if a == 1 and not second:
            break
        for r in range(3):
            for q in range(3):
                sv = 0.0
                for i in range(m):
                    sv += W[i * 3 + r] * W[i * 3 + q]
                G[3 * r + q] = sv
        Lc[0] = sqrt(G[0])
        Lc[3] = G[3] / Lc[0]
        Lc[6] = G[6] / Lc[0]
        Lc[4] = sqrt(G[4] - Lc[3] * Lc[3])
        Lc[7] = (G[7] - Lc[6] * Lc[3]) / Lc[4]
        Lc[8] = sqrt(G[8] - Lc[6] * Lc[6] - Lc[7] * Lc[7])
        if not (Lc[0] > 0.0 and Lc[4] > 0.0 and Lc[8] > 0.0):
            return 0
        if a == 0:
            second = (min(Lc[0], min(Lc[4], Lc[8]))
                      < 0.1 * max(Lc[0], max(Lc[4], Lc[8])))
        for i in range(m):
            u[0] = W[i * 3] / Lc[0]
            u[1] = (W[i * 3 + 1] - Lc[3] * u[0]) / Lc[4]
            u[2] = (W[i * 3 + 2] - Lc[6] * u[0] - Lc[7] * u[1]) / Lc[8]
            for r in range(3):
                W[i * 3 + r] = u[r]
    for i in range(m):
        for r in range(3):
            N[i * KMAX + col + r] = W[i * 3 + r]
    return col + 3 == kk


cdef void setup_geometry(Prob* P, int c, const double* p, const long* mod,
                         const double* nrm, ModGeo* cache=NULL) noexcept nogil:
    """The part of a sample's problem that its dynamics modes share: p (c × 3) stance feet
    from the joint point, mod (c) their module (0, 1), nrm (c × 3) unit normals — the null
    space of the module balances and the feet's rows of it (:func:`setup_forces` adds a mode's
    forces); ``cache``: :func:`block_nullspace`'s (NULL: none)."""
    cdef double A[ZMAX * NEQ]
    cdef double N[ZMAX * KMAX]
    cdef int m = 3 * c + 3, k = m - NEQ, i, r, o
    P.ab_mask = -1                      # no ApexBasis of this geometry yet
    P.c = c
    P.k = k
    if BLOCKS and block_nullspace(c, p, mod, N, cache):
        setup_rows(P, c, N, nrm)
        return
    # Aᵀ = M: rows 6 j + (0..2) forces of module j, 6 j + (3..5) moments about the joint
    for i in range(m * NEQ):
        A[i] = 0.0
    for i in range(c):
        o = 6 * mod[i]
        for r in range(3):
            A[(3 * i + r) * NEQ + o + r] = 1.0
        # moment p × f: column r of the cross matrix of p
        A[(3 * i + 0) * NEQ + o + 4] = p[3 * i + 2]
        A[(3 * i + 0) * NEQ + o + 5] = -p[3 * i + 1]
        A[(3 * i + 1) * NEQ + o + 3] = -p[3 * i + 2]
        A[(3 * i + 1) * NEQ + o + 5] = p[3 * i + 0]
        A[(3 * i + 2) * NEQ + o + 3] = p[3 * i + 1]
        A[(3 * i + 2) * NEQ + o + 4] = -p[3 * i + 0]
    for r in range(3):
        A[(3 * c + r) * NEQ + r] = -1.0
        A[(3 * c + r) * NEQ + 6 + r] = 1.0
    nullspace(m, A, N)
    setup_rows(P, c, N, nrm)


cdef void setup_rows(Prob* P, int c, const double* N, const double* nrm) noexcept nogil:
    """The parts of the problem taken from the null-space basis N (3c + 3 rows, leading
    dimension KMAX) and the unit normals: the feet's rows Fy, f_n and f_t per unit y, and the
    F_12 rows for project()."""
    cdef int k = P.k, i, r, l
    # project()'s (Fyᵀ Fy)⁻¹ = I + Nfᵀ (I₃ − Nf Nfᵀ)⁻¹ Nf (Woodbury): a 3 × 3 inverse
    for r in range(3):
        for l in range(k):
            P.Nf[r * KMAX + l] = N[(3 * c + r) * KMAX + l]
    P.s3ok = inverse3(P.Nf, k, P.S3)
    for i in range(c):
        for r in range(3):
            P.nrm[3 * i + r] = nrm[3 * i + r]
            for l in range(k):
                P.Fy[(3 * i + r) * KMAX + l] = N[(3 * i + r) * KMAX + l]
        tangents(&nrm[3 * i], &P.t1[3 * i], &P.t2[3 * i])
        for l in range(k):
            P.b[i * KMAX + l] = 0.0
            P.Dm[(2 * i) * KMAX + l] = 0.0
            P.Dm[(2 * i + 1) * KMAX + l] = 0.0
            for r in range(3):
                P.b[i * KMAX + l] += nrm[3 * i + r] * N[(3 * i + r) * KMAX + l]
                P.Dm[(2 * i) * KMAX + l] += P.t1[3 * i + r] * N[(3 * i + r) * KMAX + l]
                P.Dm[(2 * i + 1) * KMAX + l] += P.t2[3 * i + r] * N[(3 * i + r) * KMAX + l]


cdef void setup_forces(Prob* P, const double* z0) noexcept nogil:
    """A mode's part of the problem: z0 (3c + 3) the solver's (feet, F_12) — the force unit
    and f_n, f_t of the solver's forces."""
    cdef int c = P.c, i, r
    cdef double s = 0.0
    for i in range(3 * c):
        if fabs(z0[i]) > s:
            s = fabs(z0[i])
    P.scale = 1.0 + s
    for i in range(c):
        P.a[i] = 0.0
        P.cc[2 * i] = 0.0
        P.cc[2 * i + 1] = 0.0
        for r in range(3):
            P.f0s[3 * i + r] = z0[3 * i + r] / P.scale
            P.a[i] += P.nrm[3 * i + r] * P.f0s[3 * i + r]
            P.cc[2 * i] += P.t1[3 * i + r] * P.f0s[3 * i + r]
            P.cc[2 * i + 1] += P.t2[3 * i + r] * P.f0s[3 * i + r]


cdef void setup(Prob* P, int c, const double* p, const long* mod, const double* z0,
                const double* nrm) noexcept nogil:
    """The problem of one sample and mode: :func:`setup_geometry` then :func:`setup_forces`."""
    setup_geometry(P, c, p, mod, nrm)
    setup_forces(P, z0)


cdef struct Parts:
    double fn[CMAX]
    double v[CMAX * 2]
    double nv[CMAX]
    double u[CMAX * 2]
    double h[CMAX]
    double gy[CMAX * KMAX]


cdef inline void foot_at(const Prob* P, int i, const double* y, double* fn, double* v0,
                         double* v1) noexcept nogil:
    """Foot i's normal force f_n and tangential force (v0, v1) at the point y (scaled): the
    rows a + b·y, cc + Dm y of :func:`setup_rows`."""
    cdef int l
    cdef double s = P.a[i], t0 = P.cc[2 * i], t1 = P.cc[2 * i + 1]
    for l in range(P.k):
        s += P.b[i * KMAX + l] * y[l]
        t0 += P.Dm[(2 * i) * KMAX + l] * y[l]
        t1 += P.Dm[(2 * i + 1) * KMAX + l] * y[l]
    fn[0] = s
    v0[0] = t0
    v1[0] = t1


cdef void parts(const Prob* P, const double* y, double mu, Parts* Q) noexcept nogil:
    cdef int i, j, l, c = P.c, k = P.k
    cdef double s
    for i in range(c):
        foot_at(P, i, y, &Q.fn[i], &Q.v[2 * i], &Q.v[2 * i + 1])
        Q.nv[i] = sqrt(Q.v[2 * i] * Q.v[2 * i] + Q.v[2 * i + 1] * Q.v[2 * i + 1])
        Q.u[2 * i] = Q.v[2 * i] / Q.nv[i]
        Q.u[2 * i + 1] = Q.v[2 * i + 1] / Q.nv[i]
        Q.h[i] = Q.nv[i] - mu * Q.fn[i]
        for l in range(k):
            Q.gy[i * KMAX + l] = (P.Dm[(2 * i) * KMAX + l] * Q.u[2 * i]
                                  + P.Dm[(2 * i + 1) * KMAX + l] * Q.u[2 * i + 1]
                                  - mu * P.b[i * KMAX + l])


cdef void retarget(const Prob* P, double mu, Parts* Q) noexcept nogil:
    """Q := parts(P, y, mu, Q) from Q = parts(P, y, μ', Q) of the same y: h and ∇_y h at μ."""
    cdef int i, l, c = P.c, k = P.k
    for i in range(c):
        Q.h[i] = Q.nv[i] - mu * Q.fn[i]
        for l in range(k):
            Q.gy[i * KMAX + l] = (P.Dm[(2 * i) * KMAX + l] * Q.u[2 * i]
                                  + P.Dm[(2 * i + 1) * KMAX + l] * Q.u[2 * i + 1]
                                  - mu * P.b[i * KMAX + l])


cdef int inverse3(const double* Nf, int k, double* S3) noexcept nogil:
    """S3 := (I₃ − Nf Nfᵀ)⁻¹ (Nf 3 × k, leading dimension KMAX); returns 1, or 0 if singular."""
    cdef double G[9]
    cdef double det, s
    cdef int r, q, l
    for r in range(3):
        for q in range(3):
            s = 1.0 if r == q else 0.0
            for l in range(k):
                s -= Nf[r * KMAX + l] * Nf[q * KMAX + l]
            G[3 * r + q] = s
    S3[0] = G[4] * G[8] - G[5] * G[7]
    S3[1] = G[2] * G[7] - G[1] * G[8]
    S3[2] = G[1] * G[5] - G[2] * G[4]
    S3[3] = G[5] * G[6] - G[3] * G[8]
    S3[4] = G[0] * G[8] - G[2] * G[6]
    S3[5] = G[2] * G[3] - G[0] * G[5]
    S3[6] = G[3] * G[7] - G[4] * G[6]
    S3[7] = G[1] * G[6] - G[0] * G[7]
    S3[8] = G[0] * G[4] - G[1] * G[3]
    det = G[0] * S3[0] + G[1] * S3[3] + G[2] * S3[6]
    if not (fabs(det) > 1e-12 and isfinite(det)):
        return 0
    for r in range(9):
        S3[r] /= det
    return 1


cdef int project(const Prob* P, const double* fst, double* y) noexcept nogil:
    """y := the least-squares y of f0 + Fy y = fst (scaled): the forces projected on the
    problem's balanced set (the start of :func:`newton`), y = (Fyᵀ Fy)⁻¹ Fyᵀ (fst − f0) with
    the inverse by Woodbury (setup's S3). Returns 0, or 1 if singular."""
    cdef int c = P.c, k = P.k, i, r, l
    cdef double u[3]
    cdef double w[3]
    cdef double s
    if not P.s3ok:
        return 1
    for l in range(k):
        s = 0.0
        for i in range(3 * c):
            s += P.Fy[i * KMAX + l] * (fst[i] - P.f0s[i])
        y[l] = s
    for r in range(3):
        s = 0.0
        for l in range(k):
            s += P.Nf[r * KMAX + l] * y[l]
        u[r] = s
    for r in range(3):
        w[r] = P.S3[3 * r] * u[0] + P.S3[3 * r + 1] * u[1] + P.S3[3 * r + 2] * u[2]
    for l in range(k):
        y[l] += P.Nf[l] * w[0] + P.Nf[KMAX + l] * w[1] + P.Nf[2 * KMAX + l] * w[2]
    return 0


cdef inline double force_row(const Prob* P, int i, const double* y) noexcept nogil:
    """Row i of f0 + Fy y (scaled): component i % 3 of foot i // 3's force at y."""
    cdef int l
    cdef double s = P.f0s[i]
    for l in range(P.k):
        s += P.Fy[i * KMAX + l] * y[l]
    return s


cdef void forces(const Prob* P, const double* y, double* f) noexcept nogil:
    """f := f0 + Fy y (scaled), c × 3."""
    cdef int i
    for i in range(3 * P.c):
        f[i] = force_row(P, i, y)


cdef void classify(const Prob* P, const double* fst, double mu_start, double near, char* act,
                   char* apex) noexcept nogil:
    """The start rule of :func:`newton`'s kinds of feet from the forces ``fst`` (c × 3, scaled)
    and ``mu_start``: unloaded if its load is within ``near`` of the largest, else on the cone if
    its ratio is within ``near`` of ``mu_start``."""
    cdef int c = P.c, i
    cdef double fmax = 0.0, fs_a, fs_n, fs_t
    for i in range(c):
        fs_a = sqrt(fst[3 * i] ** 2 + fst[3 * i + 1] ** 2 + fst[3 * i + 2] ** 2)
        if fs_a > fmax:
            fmax = fs_a
    for i in range(c):
        fs_a = sqrt(fst[3 * i] ** 2 + fst[3 * i + 1] ** 2 + fst[3 * i + 2] ** 2)
        fs_n = (P.nrm[3 * i] * fst[3 * i] + P.nrm[3 * i + 1] * fst[3 * i + 1]
                + P.nrm[3 * i + 2] * fst[3 * i + 2])
        fs_t = sqrt(fabs(fs_a * fs_a - fs_n * fs_n))
        apex[i] = fs_a <= near * fmax
        act[i] = (not apex[i]) and fs_t >= (1.0 - near) * mu_start * fs_n


cdef bint same_kinds(int c, const char* act, const char* apex, const char* act2,
                     const char* apex2) noexcept nogil:
    cdef int i
    for i in range(c):
        if act[i] != act2[i] or apex[i] != apex2[i]:
            return False
    return True


cdef inline void curvature(const Prob* P, const Parts* Q, int i, double* w) noexcept nogil:
    """w (k) := the curvature direction of ‖v_i‖ at the point of Q: its Hessian in y is
    w wᵀ (the tangent perpendicular to v_i, over √‖v_i‖): Newton's Σ λ_i w_i w_iᵀ."""
    cdef int l
    cdef double s = 1.0 / sqrt(Q.nv[i])
    for l in range(P.k):
        w[l] = (-P.Dm[(2 * i) * KMAX + l] * Q.u[2 * i + 1]
                + P.Dm[(2 * i + 1) * KMAX + l] * Q.u[2 * i]) * s


cdef inline void hyy_times(int k, int na, const int* ia, const double* wl, const double* mult,
                           double rho, const double* v, double* out) noexcept nogil:
    """out := (Σ λ_i w_i w_iᵀ + ρ I) v over the cone feet ia (their w in the rows of wl):
    stationarity's y block times v (:func:`kkt_reduced`)."""
    cdef int j, l
    cdef double s
    for l in range(k):
        out[l] = rho * v[l]
    for j in range(na):
        s = 0.0
        for l in range(k):
            s += wl[j * KMAX + l] * v[l]
        s *= mult[3 * ia[j]]
        for l in range(k):
            out[l] += s * wl[j * KMAX + l]


cdef int apex_basis(const Prob* P, const char* apex, ApexBasis* B) noexcept nogil:
    """B := the null-space basis and pseudo-inverse of the unloaded feet's rows (ApexBasis);
    returns 0, or 1 if there are at least as many of them as unknowns or they are nearly
    dependent (R's smallest diagonal below 1e-4 of its largest): the caller then solves the
    whole system."""
    cdef int k = P.k, q = 0, i, r, j, l, t
    cdef double Ft[KMAX * 3 * CMAX]           # Fᵀ (k × q)
    cdef double A[KMAX * 3 * CMAX]            # Fᵀ, then R on and above the diagonal
    cdef double V[KMAX * 3 * CMAX]            # the Householder vectors
    cdef double Ri[3 * CMAX * 3 * CMAX]       # R⁻¹
    cdef double M[3 * CMAX * 3 * CMAX]        # (F Fᵀ)⁻¹ = R⁻¹ R⁻ᵀ
    cdef double nx, rmax = 0.0, rmin = INFINITY
    for i in range(P.c):
        if apex[i]:
            for r in range(3):
                for l in range(k):
                    Ft[l * 3 * CMAX + q] = A[l * 3 * CMAX + q] = P.Fy[(3 * i + r) * KMAX + l]
                q += 1
    if q == 0 or q >= k:
        return 1
    if householder(k, q, A, 3 * CMAX, V, 3 * CMAX):
        return 1
    for j in range(q):
        if fabs(A[j * 3 * CMAX + j]) > rmax:
            rmax = fabs(A[j * 3 * CMAX + j])
        if fabs(A[j * 3 * CMAX + j]) < rmin:
            rmin = fabs(A[j * 3 * CMAX + j])
    if not rmin > 1e-4 * rmax:
        return 1
    B.q = q
    B.p = k - q
    # Z = the last p columns of Q = H_0 … H_{q−1}: Q e_{q+t}
    for t in range(k - q):
        for l in range(k):
            B.Z[l * KMAX + t] = 1.0 if l == q + t else 0.0
        apply_q(V, 3 * CMAX, q, k, &B.Z[t], KMAX)
    # P1 = Fᵀ (Rᵀ R)⁻¹: R⁻¹ by back substitution, M = R⁻¹ R⁻ᵀ
    for t in range(q - 1, -1, -1):
        for j in range(q):
            Ri[j * 3 * CMAX + t] = 0.0
        Ri[t * 3 * CMAX + t] = 1.0 / A[t * 3 * CMAX + t]
        for j in range(t - 1, -1, -1):
            nx = 0.0
            for l in range(j + 1, t + 1):
                nx += A[j * 3 * CMAX + l] * Ri[l * 3 * CMAX + t]
            Ri[j * 3 * CMAX + t] = -nx / A[j * 3 * CMAX + j]
    for j in range(q):
        for t in range(j, q):
            nx = 0.0
            for l in range(t, q):
                nx += Ri[j * 3 * CMAX + l] * Ri[t * 3 * CMAX + l]
            M[j * 3 * CMAX + t] = nx
            M[t * 3 * CMAX + j] = nx
    for l in range(k):
        for t in range(q):
            nx = 0.0
            for j in range(q):
                nx += Ft[l * 3 * CMAX + j] * M[j * 3 * CMAX + t]
            B.P1[l * 3 * CMAX + t] = nx
    return 0


cdef int kkt_reduced(const Prob* P, const Parts* Q, const ApexBasis* B, const char* act,
                     const char* apex, const int* slot, const double* mult, double rho,
                     double* rhs) noexcept nogil:
    """:func:`newton`'s step (rhs := J⁻¹ rhs, J its whole system) with the unloaded feet's
    constraints, which are linear, eliminated: dy = dy_p + Z dw with F dy_p = −(their
    residuals), a (p + 1 + cone feet) system for (dw, dμ, dλ) — Zᵀ J Z, where J is
    stationarity's (y, μ) block (Σ λ w wᵀ + ρ I, −Σ λ b) and the cone feet's rows — and their
    multipliers' step by dζ = P1ᵀ (the y rows' remainder).  The same step as the whole system's
    but for its ρ on the unloaded feet's rows (1e-10).  Returns 0, or 1 if the reduced system is
    singular."""
    cdef int k = P.k, p = B.p, q = B.q, c = P.c, i, j, l, r, t, na = 0, nr
    cdef double ra[3 * CMAX]
    cdef double dyp[KMAX]
    cdef double dy[KMAX]
    cdef double hy[KMAX]
    cdef double wz[CMAX * KMAX]
    cdef double wl[CMAX * KMAX]
    cdef double gz[CMAX * KMAX]
    cdef double hz[KMAX]
    cdef double Jr[NMAX * NMAX]
    cdef double xr[NMAX]
    cdef double tt[KMAX]
    cdef double s, sw, lam
    cdef int ia[CMAX]
    # the unloaded feet's residuals, in B's order, and dy_p = −P1 ra
    j = 0
    for i in range(c):
        if apex[i]:
            for r in range(3):
                ra[j] = rhs[slot[i] + r]
                j += 1
        elif act[i]:
            ia[na] = i
            na += 1
    for l in range(k):
        s = 0.0
        for j in range(q):
            s -= B.P1[l * 3 * CMAX + j] * ra[j]
        dyp[l] = s
    # the cone feet's w (the curvature direction of ‖v‖, as in newton) and their Zᵀ images
    for l in range(k):
        hy[l] = 0.0
    for j in range(na):
        i = ia[j]
        lam = mult[3 * i]
        curvature(P, Q, i, &wl[j * KMAX])
        for l in range(k):
            hy[l] -= lam * P.b[i * KMAX + l]
        for t in range(p):
            s = 0.0
            sw = 0.0
            for l in range(k):
                s += B.Z[l * KMAX + t] * wl[j * KMAX + l]
                sw += B.Z[l * KMAX + t] * Q.gy[i * KMAX + l]
            wz[j * KMAX + t] = s
            gz[j * KMAX + t] = sw
    for t in range(p):
        s = 0.0
        for l in range(k):
            s += B.Z[l * KMAX + t] * hy[l]
        hz[t] = s
    hyy_times(k, na, ia, wl, mult, rho, dyp, tt)          # H dy_p
    # the reduced system: unknowns dw (p), dμ, dλ (na)
    nr = p + 1 + na
    for i in range(nr * NMAX):
        Jr[i] = 0.0
    for l in range(p):
        for t in range(l, p):
            s = 0.0
            for j in range(na):
                s += mult[3 * ia[j]] * wz[j * KMAX + l] * wz[j * KMAX + t]
            Jr[l * NMAX + t] = s
            Jr[t * NMAX + l] = s
        Jr[l * NMAX + l] += rho
        Jr[l * NMAX + p] = hz[l]
        Jr[p * NMAX + l] = hz[l]
        for j in range(na):
            Jr[l * NMAX + p + 1 + j] = gz[j * KMAX + l]
            Jr[(p + 1 + j) * NMAX + l] = gz[j * KMAX + l]
        s = 0.0
        for r in range(k):
            s += B.Z[r * KMAX + l] * (rhs[r] - tt[r])
        xr[l] = s
    Jr[p * NMAX + p] = rho
    s = 0.0
    for l in range(k):
        s += hy[l] * dyp[l]
    xr[p] = rhs[k] - s
    for j in range(na):
        i = ia[j]
        Jr[p * NMAX + p + 1 + j] = -Q.fn[i]
        Jr[(p + 1 + j) * NMAX + p] = -Q.fn[i]
        Jr[(p + 1 + j) * NMAX + p + 1 + j] = -rho
        s = 0.0
        for l in range(k):
            s += Q.gy[i * KMAX + l] * dyp[l]
        xr[p + 1 + j] = rhs[slot[i]] - s
    if lu_solve(nr, Jr, NMAX, xr):
        return 1
    # dy = dy_p + Z dw, then the y rows' remainder t = H dy + hy dμ + G dλ − r_y = Fᵀ dζ
    for l in range(k):
        s = dyp[l]
        for t in range(p):
            s += B.Z[l * KMAX + t] * xr[t]
        dy[l] = s
    # H dy (the product of hyy_times) with the other blocks' terms, summed foot by foot
    for l in range(k):
        tt[l] = rho * dy[l] + hy[l] * xr[p] - rhs[l]
    for j in range(na):
        i = ia[j]
        s = 0.0
        for l in range(k):
            s += wl[j * KMAX + l] * dy[l]
        s *= mult[3 * i]
        for l in range(k):
            tt[l] += s * wl[j * KMAX + l] + xr[p + 1 + j] * Q.gy[i * KMAX + l]
    # the step, in the whole system's layout
    for l in range(k):
        rhs[l] = dy[l]
    rhs[k] = xr[p]
    for j in range(na):
        rhs[slot[ia[j]]] = xr[p + 1 + j]
    j = 0
    for i in range(c):
        if apex[i]:
            for r in range(3):
                s = 0.0
                for l in range(k):
                    s += B.P1[l * 3 * CMAX + j] * tt[l]
                rhs[slot[i] + r] = s
                j += 1
    return 0


cdef inline int na_cone(int c, const char* act) noexcept nogil:
    cdef int i, n = 0
    for i in range(c):
        n += act[i]
    return n


cdef inline bint reduced_ok(const Prob* P, const char* apex) noexcept nogil:
    """Whether :func:`kkt_reduced` applies: the geometry's ApexBasis for these unloaded feet
    (a one-entry cache in P: the last set's basis is kept, another set's computed anew)."""
    cdef int i, mask = 0
    cdef Prob* Pm = <Prob*>P
    for i in range(P.c):
        if apex[i]:
            mask |= 1 << i
    if mask != P.ab_mask:
        Pm.ab_ok = apex_basis(P, apex, &Pm.ab) == 0
        Pm.ab_mask = mask
    return P.ab_ok


cdef int newton(const Prob* P, const double* fst, double mu_start, char* act, char* apex,
                bint carried, double near, int iters, double* y, double* mu_out,
                bint giveup=False) noexcept nogil:
    """:func:`octopod.feasibility._mu_newton` on one problem from the forces ``fst`` (c × 3,
    scaled) and ``mu_start``; with ``carried``, ``act`` and ``apex`` are the start's kinds of
    feet (else they are found by the rule ``near``).  Returns 1 with a certificate (else ≤ 0:
    why not, for the tests); y (k,
    scaled units), mu_out (the largest ratio of the point), act, apex: the final point.
    The steps: :func:`kkt_reduced` where there are unloaded feet (and their rows are
    independent), a chord step with the last LU where the kinds of feet are those of its
    factorization, the last step was full and the residual fell by ``CHORD``, else the whole
    system by LU.  With ``giveup``, −10 where the residual is still above GIVEUP_RES after
    GIVEUP_IT steps (:func:`warm_newton`'s tries)."""
    cdef int c = P.c, k = P.k, i, j, l, r, n, it, hh, col
    cdef double rhs[NMAX]
    cdef double fa[CMAX * 3]
    cdef double J[NMAX * NMAX]
    cdef double G[(KMAX + 1) * NMAX]
    cdef double mult[CMAX * 3]
    cdef int slot[CMAX]
    cdef double w[CMAX * KMAX]
    cdef double dfn[CMAX]
    cdef double dv[CMAX * 2]
    cdef char block[CMAX]
    cdef char ins[CMAX]
    cdef double s, s2, mu, res, alpha, zn, zt, za, rho = 1e-10
    cdef double vh0, vh1
    cdef bint done = False, bad = False, change, out_any, first
    cdef int small = 0
    cdef bint fresh
    cdef int piv[NMAX]
    cdef int lu_n = 0                   # the size of J's factorization, 0 if none to reuse
    cdef double res_prev = INFINITY
    cdef Parts Q
    alpha = 0.0
    # start: the neighbour's forces projected on this problem's balanced set (least squares in y)
    if project(P, fst, y):
        return -1
    if not carried:
        classify(P, fst, mu_start, near, act, apex)
    # μ and the least-squares multipliers of the start's active set (against (0, −1))
    mu = 0.0
    parts(P, y, 0.0, &Q)
    for i in range(c):
        if Q.fn[i] <= 0.0:
            apex[i] = 1
        if apex[i]:
            act[i] = 0
        else:
            s = Q.nv[i] / Q.fn[i]
            if not s <= mu:
                mu = s
    if not isfinite(mu):
        return -2
    retarget(P, mu, &Q)
    fresh = True                        # Q is parts(P, y, mu): y and mu unchanged since
    for i in range(3 * c):
        mult[i] = 0.0
    # the used multiplier columns of the stationarity rows (k + 1 rows)
    n = 0
    for i in range(c):
        slot[i] = n
        if act[i]:
            for l in range(k):
                G[l * NMAX + n] = Q.gy[i * KMAX + l]
            G[k * NMAX + n] = -Q.fn[i]
            n += 1
        elif apex[i]:
            for r in range(3):
                for l in range(k):
                    G[l * NMAX + n] = -P.Fy[(3 * i + r) * KMAX + l]
                G[k * NMAX + n] = 0.0
                n += 1
    if n:
        for i in range(n):
            for j in range(i, n):
                # (GᵀG is symmetric to the bit: the same products summed in the same order)
                s = 0.0
                for l in range(k + 1):
                    s += G[l * NMAX + i] * G[l * NMAX + j]
                J[i * NMAX + j] = s + (1e-14 if i == j else 0.0)
                J[j * NMAX + i] = J[i * NMAX + j]
            rhs[i] = -G[k * NMAX + i]
        if lu_solve(n, J, NMAX, rhs):
            return -3
        for i in range(c):
            if act[i]:
                mult[3 * i] = rhs[slot[i]]
            elif apex[i]:
                for r in range(3):
                    mult[3 * i + r] = rhs[slot[i] + r]
    global N_ITER
    for it in range(iters):
        N_ITER += 1
        if not fresh:
            parts(P, y, mu, &Q)
            fresh = True
        # the residual: stationarity (k), Σ λ f_n = 1, the slots
        s2 = 0.0
        for i in range(c):
            if act[i]:
                s2 += mult[3 * i] * Q.fn[i]
        res = fabs(1.0 - s2)
        for l in range(k):
            s = 0.0
            for i in range(c):
                if act[i]:
                    s += mult[3 * i] * Q.gy[i * KMAX + l]
                elif apex[i]:
                    for r in range(3):
                        s -= P.Fy[(3 * i + r) * KMAX + l] * mult[3 * i + r]
            rhs[l] = -s
            if not fabs(s) <= res:
                res = fabs(s)
        rhs[k] = -(1.0 - s2)
        for i in range(c):
            if act[i]:
                if not fabs(Q.h[i]) <= res:
                    res = fabs(Q.h[i])
            elif apex[i]:
                # an unloaded foot's force at y (only theirs are needed)
                for r in range(3):
                    s = force_row(P, 3 * i + r, y)
                    fa[3 * i + r] = s
                    if not fabs(s) <= res:
                        res = fabs(s)
        if giveup and it >= GIVEUP_IT and res > GIVEUP_RES:
            return -10
        if not isfinite(res):
            bad = True
            break
        if res <= 1e-13:
            # a converged point: update the kinds of feet
            change = False
            for i in range(c):
                if apex[i]:
                    za = 0.0
                    for r in range(3):
                        if fabs(mult[3 * i + r]) > za:
                            za = fabs(mult[3 * i + r])
                    zn = (P.nrm[3 * i] * mult[3 * i] + P.nrm[3 * i + 1] * mult[3 * i + 1]
                          + P.nrm[3 * i + 2] * mult[3 * i + 2])
                    zt = sqrt(fabs(mult[3 * i] ** 2 + mult[3 * i + 1] ** 2
                                   + mult[3 * i + 2] ** 2 - zn * zn))
                    if mu * zt > zn + 1e-12 * (1.0 + za):          # release
                        apex[i] = 0
                        change = True
                        mult[3 * i] = mult[3 * i + 1] = mult[3 * i + 2] = 0.0
                elif act[i]:
                    if mult[3 * i] < -1e-12:                       # drop
                        act[i] = 0
                        change = True
                        mult[3 * i] = 0.0
                elif Q.fn[i] <= 1e-13:                             # unload
                    apex[i] = 1
                    change = True
                elif Q.h[i] > 1e-13 * (1.0 + mu):                  # add
                    act[i] = 1
                    change = True
            if not change:
                done = True
                break
            lu_n = 0
            res_prev = INFINITY
            continue
        # the Newton step: unknowns y (k), μ, λ of the cone feet, ζ of the unloaded feet
        n = k + 1
        for i in range(c):
            slot[i] = n
            if act[i]:
                rhs[n] = -Q.h[i]
                n += 1
            elif apex[i]:
                for r in range(3):
                    rhs[n + r] = fa[3 * i + r]
                n += 3
        if lu_n == n and alpha == 1.0 and res <= CHORD * res_prev:
            # a chord step: the last step was full, the kinds of feet are those of J's
            # factorization and the residual fell by CHORD or more (Newton's region): the same
            # factors, a new right-hand side (the residual decides convergence, not the step)
            lu_apply(n, J, NMAX, piv, rhs)
        elif n > k + 1 + na_cone(c, act) and reduced_ok(P, apex) and \
                kkt_reduced(P, &Q, &P.ab, act, apex, slot, mult, rho, rhs) == 0:
            # unloaded feet: their linear constraints eliminated (a much smaller system)
            lu_n = 0
        else:
            for i in range(n * NMAX):
                J[i] = 0.0
            for i in range(c):
                if act[i]:
                    curvature(P, &Q, i, &w[i * KMAX])
            for l in range(k):
                for j in range(l, k):
                    s = 0.0
                    for i in range(c):
                        if act[i]:
                            s += mult[3 * i] * w[i * KMAX + l] * w[i * KMAX + j]
                    J[l * NMAX + j] = s
                    J[j * NMAX + l] = s
                J[l * NMAX + l] += rho
                s = 0.0
                for i in range(c):
                    if act[i]:
                        s += mult[3 * i] * P.b[i * KMAX + l]
                J[l * NMAX + k] = -s
                J[k * NMAX + l] = -s
            J[k * NMAX + k] = rho
            for i in range(c):
                col = slot[i]
                if act[i]:
                    for l in range(k):
                        J[l * NMAX + col] = Q.gy[i * KMAX + l]
                        J[col * NMAX + l] = Q.gy[i * KMAX + l]
                    J[k * NMAX + col] = -Q.fn[i]
                    J[col * NMAX + k] = -Q.fn[i]
                    J[col * NMAX + col] = -rho
                elif apex[i]:
                    for r in range(3):
                        for l in range(k):
                            J[l * NMAX + col + r] = -P.Fy[(3 * i + r) * KMAX + l]
                            J[(col + r) * NMAX + l] = -P.Fy[(3 * i + r) * KMAX + l]
                        J[(col + r) * NMAX + col + r] = -rho
            if lu_factor(n, J, NMAX, piv):
                bad = True
                break
            lu_apply(n, J, NMAX, piv, rhs)
            lu_n = n
        res_prev = res
        alpha = 1.0
        # damped: the normal forces of the loaded feet stay positive
        for i in range(c):
            s = 0.0
            for l in range(k):
                s += P.b[i * KMAX + l] * rhs[l]
            dfn[i] = s
            if not apex[i] and s < 0.0 and Q.fn[i] > 0.0:
                if 0.9 * Q.fn[i] / -s < alpha:
                    alpha = 0.9 * Q.fn[i] / -s
            ins[i] = (not act[i]) and (not apex[i]) and Q.h[i] <= 0.0 and Q.fn[i] > 0.0
            block[i] = 0
            if ins[i]:
                # (the tangential step of the feet inside, for the test below)
                for j in range(2):
                    s = 0.0
                    for l in range(k):
                        s += P.Dm[(2 * i + j) * KMAX + l] * rhs[l]
                    dv[2 * i + j] = s
        # and the feet inside their cones stay inside (halving): the first to leave joins the
        # cone feet (a blocking constraint)
        first = True
        for hh in range(12):
            out_any = False
            for i in range(c):
                if ins[i]:
                    vh0 = Q.v[2 * i] + alpha * dv[2 * i]
                    vh1 = Q.v[2 * i + 1] + alpha * dv[2 * i + 1]
                    s = sqrt(vh0 * vh0 + vh1 * vh1) - (mu + alpha * rhs[k]) * (
                        Q.fn[i] + alpha * dfn[i])
                    if s > 0.0:
                        out_any = True
                        if first:
                            block[i] = 1
            if not out_any:
                break
            first = False
            alpha *= 0.5
        # stalled: two steps in a row damped below STALL (it will not converge; measured on the
        # default run, no call that converged ever did this)
        small = small + 1 if alpha < STALL else 0
        if small >= 2:
            bad = True
            break
        for l in range(k):
            y[l] += alpha * rhs[l]
        mu += alpha * rhs[k]
        fresh = False
        for i in range(c):
            if act[i]:
                mult[3 * i] += alpha * rhs[slot[i]]
            elif apex[i]:
                for r in range(3):
                    mult[3 * i + r] += alpha * rhs[slot[i] + r]
            if ins[i] and block[i]:
                act[i] = 1
                mult[3 * i] = mult[3 * i + 1] = mult[3 * i + 2] = 0.0
                lu_n = 0
        # a foot whose load the damped steps only shrink: to the apex (its force computed only
        # where its normal force, linear in y, is within 1e-7 of zero: ‖f‖ ≥ |f_n|)
        for i in range(c):
            if not apex[i] and fabs(Q.fn[i] + alpha * dfn[i]) <= 1.000001e-7:
                s = 0.0
                for r in range(3):
                    s2 = force_row(P, 3 * i + r, y)
                    s += s2 * s2
                if sqrt(s) <= 1e-7:
                    apex[i] = 1
                    act[i] = 0
                    mult[3 * i] = mult[3 * i + 1] = mult[3 * i + 2] = 0.0
                    lu_n = 0
    # the certificate, at the final point
    if not fresh:
        parts(P, y, mu, &Q)
    s = 0.0
    for i in range(c):
        if not apex[i]:
            s2 = Q.nv[i] / Q.fn[i] if Q.fn[i] > 0.0 else INFINITY
            if not s2 <= s:
                s = s2
    mu_out[0] = s
    if not done:
        return -4
    if bad:
        return -5
    if not isfinite(s) or not fabs(s - mu) <= 1e-10 * (1.0 + mu):
        return -6
    first = False
    for i in range(c):
        if act[i]:
            first = True
            if not (mult[3 * i] >= -1e-12 and Q.fn[i] > 0.0 and Q.nv[i] > 1e-9):
                return -7
        elif apex[i]:
            zn = (P.nrm[3 * i] * mult[3 * i] + P.nrm[3 * i + 1] * mult[3 * i + 1]
                  + P.nrm[3 * i + 2] * mult[3 * i + 2])
            zt = sqrt(fabs(mult[3 * i] ** 2 + mult[3 * i + 1] ** 2 + mult[3 * i + 2] ** 2
                           - zn * zn))
            if not s * zt <= zn + 1e-12:
                return -8
    return 1 if first else -9


cdef double ratio_max(const Prob* P, const double* y) noexcept nogil:
    """The largest ‖f_t‖ / f_n of the point y (inf if a foot does not push)."""
    cdef int i, l, j
    cdef double fn, v0, v1, r = 0.0
    for i in range(P.c):
        foot_at(P, i, y, &fn, &v0, &v1)
        if not fn > 0.0:
            return INFINITY
        if sqrt(v0 * v0 + v1 * v1) / fn > r:
            r = sqrt(v0 * v0 + v1 * v1) / fn
    return r


cdef double barrier(const Prob* P, const double* x, double mu, const double* d, double tau,
                    double R, double* g, double* H) noexcept nogil:
    """The inner problem of one Dinkelbach step at μ (the reference's, ``mu_required_affine``):
    min t s.t. ‖f_t,i(y)‖ ≤ μ f_n,i(y) + t d_i, |y_j| ≤ R, on its barrier path:
    F(x) = τ t − Σ log(s_i² − ‖v_i‖²) − Σ log(R² − y_j²), x = (y, t), s_i = μ f_n,i + t d_i
    (inf outside) and, with g, H not NULL, its gradient and Hessian (row-major, KMAX + 1).
    Each foot adds ∇q ∇qᵀ / q² − 2 e eᵀ / q + 2 (D₀ D₀ᵀ + D₁ D₁ᵀ) / q to the Hessian
    (q = s² − ‖v‖², e = ∂s/∂x, D_r = ∂v_r/∂x): four symmetric rank-one updates of its upper
    triangle, mirrored at the end."""
    cdef int i, l, j, k = P.k, n = P.k + 1
    cdef double fn, v0, v1, q, sn, val, iq, c1, c2, c3, c4
    cdef double dq[KMAX + 1]
    cdef double e[KMAX + 1]
    cdef double D0[KMAX + 1]
    cdef double D1[KMAX + 1]
    cdef double* Hl
    val = tau * x[k]
    if g != NULL:
        for l in range(n):
            g[l] = 0.0
            for j in range(n):
                H[l * (KMAX + 1) + j] = 0.0
        g[k] = tau
    for l in range(k):
        q = R * R - x[l] * x[l]
        if not q > 0.0:
            return INFINITY
        val -= log(q)
        if g != NULL:
            g[l] += 2.0 * x[l] / q
            H[l * (KMAX + 1) + l] += 2.0 * (R * R + x[l] * x[l]) / (q * q)
    for i in range(P.c):
        foot_at(P, i, x, &fn, &v0, &v1)
        sn = mu * fn + x[k] * d[i]
        q = sn * sn - v0 * v0 - v1 * v1
        if not (sn > 0.0 and q > 0.0):
            return INFINITY
        val -= log(q)
        if g != NULL:
            # q = s² − ‖v‖²: ∇q = 2 s e − 2 (D₀ v₀ + D₁ v₁), ∇²q = 2 e eᵀ − 2 (D₀ D₀ᵀ + D₁ D₁ᵀ)
            iq = 1.0 / q
            for l in range(k):
                e[l] = mu * P.b[i * KMAX + l]
                D0[l] = P.Dm[(2 * i) * KMAX + l]
                D1[l] = P.Dm[(2 * i + 1) * KMAX + l]
                dq[l] = 2.0 * sn * e[l] - 2.0 * (D0[l] * v0 + D1[l] * v1)
            e[k] = d[i]
            D0[k] = D1[k] = 0.0
            dq[k] = 2.0 * sn * d[i]
            for l in range(n):
                g[l] -= dq[l] * iq
            for l in range(n):
                c1 = dq[l] * iq * iq
                c2 = -2.0 * e[l] * iq
                c3 = 2.0 * D0[l] * iq
                c4 = 2.0 * D1[l] * iq
                Hl = &H[l * (KMAX + 1)]
                for j in range(l, n):
                    Hl[j] += c1 * dq[j] + c2 * e[j] + c3 * D0[j] + c4 * D1[j]
    if g != NULL:
        for l in range(n):
            for j in range(l):
                H[l * (KMAX + 1) + j] = H[j * (KMAX + 1) + l]
    return val


cdef int dinkelbach(const Prob* P, double* y, double rel, int outer, double last0) noexcept nogil:
    """A cold start (no neighbour): the reference's Dinkelbach-type iteration (Crouzeix, Ferland
    & Schaible 1985; :func:`octopod.feasibility.mu_required_affine`) from y (every foot
    pushing), each convex step solved on its log-barrier path (damped Newton, τ × 30 per round,
    to a gap of a hundredth of the previous step's change of μ — ``last0`` μ for the first
    — at least of ``rel`` μ).  Stops at a relative change ``rel`` of μ: an attained upper bound near
    the optimum, for Newton to finish; or where a step does not lower μ, or after ``outer``
    steps; or where a barrier Hessian is singular (μ tiny: the cones thin) after some step lowered
    μ: y is then the last such step's point, an attained upper bound all the same.  Returns 1 in
    those cases, 0 if y does not push, the barrier is infinite or the Hessian singular before
    any step lowered μ (y unchanged)."""
    cdef int k = P.k, n = P.k + 1, it, rnd, nt, l, ls, i
    cdef double g[KMAX + 1]
    cdef double H[(KMAX + 1) * (KMAX + 1)]
    cdef double dx[KMAX + 1]
    cdef double x[KMAX + 1]
    cdef double xt[KMAX + 1]
    cdef double d[CMAX]
    cdef double mu, r, val, vt, dec, step, tau, R = 1e4, gap, last
    cdef double theta = 2.0 * P.c + 2.0 * P.k           # the barrier parameter
    cdef bint stuck = False, progressed = False
    global N_BARRIER, N_OUT
    mu = ratio_max(P, y)
    if not isfinite(mu):
        return 0
    last = last0 * mu
    for it in range(outer):
        N_OUT += 1
        for i in range(P.c):
            d[i] = P.a[i]
            for l in range(k):
                d[i] += P.b[i * KMAX + l] * y[l]
        for l in range(k):
            x[l] = y[l]
        x[k] = 1e-2 * mu + 1e-12
        tau = 10.0 * theta / (mu + 1e-12)
        # the inner accuracy: a hundredth of the last step's change of μ, at least of rel μ
        gap = 1e-2 * (rel * mu if rel * mu > last else last) + 1e-15
        for rnd in range(16):
            for nt in range(60):
                N_BARRIER += 1
                val = barrier(P, x, mu, d, tau, R, g, H)
                if not isfinite(val):
                    return 0
                for l in range(n):
                    dx[l] = -g[l]
                if lu_solve(n, H, KMAX + 1, dx):
                    # a singular Hessian (μ tiny, the cones thin): this step's point is as far
                    # as the path gets; x is strictly feasible, y the last step's attained point
                    stuck = True
                    break
                dec = 0.0
                for l in range(n):
                    dec -= g[l] * dx[l]
                if dec < 1e-6:
                    break
                step = 1.0
                for ls in range(50):
                    for l in range(n):
                        xt[l] = x[l] + step * dx[l]
                    vt = barrier(P, xt, mu, d, tau, R, NULL, NULL)
                    if vt <= val - 0.25 * step * dec:
                        break
                    step *= 0.5
                for l in range(n):
                    x[l] = xt[l]
            if stuck or theta / tau < gap:
                break
            tau *= 30.0
        r = ratio_max(P, x)
        if not (r < mu):
            # (stuck before any step lowered μ: y is only the start, not a bound worth keeping)
            return 0 if stuck and not progressed else 1
        for l in range(k):
            y[l] = x[l]
        progressed = True
        if stuck or mu - r <= rel * mu:
            return 1
        last = mu - r
        mu = r
    return 1


cdef void svd_jacobi(int m, int n, double* A, int lda, double* S, double* V) noexcept nogil:
    """A (m × n, row-major, leading dimension lda) = U diag(S) Vᵀ by one-sided Jacobi
    (Hestenes): on return the columns of A are U_j S_j, S the singular values (unsorted), V
    (n × n, row-major, leading dimension KMAX) the right singular vectors as columns."""
    cdef int i, j, l, sweep
    cdef double al, be, ga, zeta, t, cs, sn, tmp, off
    for i in range(n):
        for j in range(n):
            V[i * KMAX + j] = 1.0 if i == j else 0.0
    for sweep in range(30):
        off = 0.0
        for i in range(n - 1):
            for j in range(i + 1, n):
                al = 0.0
                be = 0.0
                ga = 0.0
                for l in range(m):
                    al += A[l * lda + i] * A[l * lda + i]
                    be += A[l * lda + j] * A[l * lda + j]
                    ga += A[l * lda + i] * A[l * lda + j]
                if ga == 0.0 or fabs(ga) <= 1e-15 * sqrt(al * be):
                    continue
                if fabs(ga) / sqrt(al * be) > off:
                    off = fabs(ga) / sqrt(al * be)
                zeta = (be - al) / (2.0 * ga)
                t = (1.0 if zeta >= 0.0 else -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta))
                cs = 1.0 / sqrt(1.0 + t * t)
                sn = cs * t
                for l in range(m):
                    tmp = A[l * lda + i]
                    A[l * lda + i] = cs * tmp - sn * A[l * lda + j]
                    A[l * lda + j] = sn * tmp + cs * A[l * lda + j]
                for l in range(n):
                    tmp = V[l * KMAX + i]
                    V[l * KMAX + i] = cs * tmp - sn * V[l * KMAX + j]
                    V[l * KMAX + j] = sn * tmp + cs * V[l * KMAX + j]
        if off <= 1e-15:
            break
    for j in range(n):
        al = 0.0
        for l in range(m):
            al += A[l * lda + j] * A[l * lda + j]
        S[j] = sqrt(al)


cdef int zero_friction(const Prob* P, double* y, double* mu_out) noexcept nogil:
    """μ = 0 where the equations allow purely normal foot forces, all pushing (at rest on level
    ground), as :func:`octopod.feasibility.mu_required_warm` certifies it: the least-squares y
    of f_t = 0 (by SVD, singular values below 1e-10 of the largest dropped), moved along a
    single null direction to the middle of the interval where every normal force is ≥ 0;
    accepted if f_t = 0 to round-off and every loaded foot pushes.  Returns 1 then."""
    cdef int c = P.c, k = P.k, i, j, l, nkeep = 0, jz = -1
    cdef double A[CMAX * 2 * KMAX]
    cdef double S[KMAX]
    cdef double V[KMAX * KMAX]
    cdef double coef[KMAX]
    cdef double smax = 0.0, s, g, fn, lo = -INFINITY, hi = INFINITY, wm, r, ft
    for i in range(2 * c * k):
        A[i] = P.Dm[(i // k) * KMAX + i % k]
    svd_jacobi(2 * c, k, A, k, S, V)
    for j in range(k):
        if S[j] > smax:
            smax = S[j]
    # y = −V diag(1/S) Uᵀ cc, U_j = A[:, j] / S_j
    for l in range(k):
        y[l] = 0.0
    for j in range(k):
        if S[j] > 1e-10 * smax:
            nkeep += 1
            s = 0.0
            for i in range(2 * c):
                s += A[i * k + j] * P.cc[i]
            coef[j] = -s / (S[j] * S[j])
            for l in range(k):
                y[l] += V[l * KMAX + j] * coef[j]
        else:
            jz = j
    if nkeep == k - 1:
        for i in range(c):
            fn = P.a[i]
            g = 0.0
            for l in range(k):
                fn += P.b[i * KMAX + l] * y[l]
                g += P.b[i * KMAX + l] * V[l * KMAX + jz]
            if g > 1e-12 and -fn / g > lo:
                lo = -fn / g
            if g < -1e-12 and -fn / g < hi:
                hi = -fn / g
        if lo <= hi:
            if isfinite(lo) and isfinite(hi):
                wm = 0.5 * (lo + hi)
            elif isfinite(lo):
                wm = lo + 1.0
            elif isfinite(hi):
                wm = hi - 1.0
            else:
                wm = 0.0
            for l in range(k):
                y[l] += wm * V[l * KMAX + jz]
    r = 0.0
    for i in range(c):
        fn = P.a[i]
        for l in range(k):
            fn += P.b[i * KMAX + l] * y[l]
        ft = 0.0
        for j in range(2):
            s = P.cc[2 * i + j]
            for l in range(k):
                s += P.Dm[(2 * i + j) * KMAX + l] * y[l]
            if fabs(s) > 1e-12:
                return 0
            ft += s * s
        s = 0.0
        for j in range(3):
            g = P.f0s[3 * i + j]
            for l in range(k):
                g += P.Fy[(3 * i + j) * KMAX + l] * y[l]
            s += g * g
        if sqrt(s) > 1e-12:                      # loaded: it must push
            if not fn > 0.0:
                return 0
            if sqrt(ft) / fn > r:
                r = sqrt(ft) / fn
    mu_out[0] = r
    return 1


# ---------------------------------------------------------------------------------------------
# The interior-point method for the hard problems (issue 15): :func:`octopod.feasibility._mu_ipm`
# compiled (its NumPy twin and the reference of tests/test_mu_ipm.py; the method, its options and
# the prototype's measurements: issue 15, the interior-point prototype)

#: the IPM's options (the prototype's kept ones): the start's margin on the largest ratio, the
#: lift of the (nearly) unloaded feet (a fraction of the largest load), the wide neighbourhood,
#: the hand-over tolerances (relative gap and dual residual) and the iteration limit
cdef double IPM_REL = 0.1
cdef double IPM_LIFT = 1e-2
cdef double IPM_GAMMA = 0.1
cdef double IPM_SWITCH = 1e-5
cdef double IPM_SWITCH2 = 1e-7
cdef double IPM_SWITCH3 = 1e-8
cdef int IPM_MAXIT = 60
#: whether :func:`solve_one` tries the IPM before Dinkelbach (:func:`set_ipm`, for the tests)
cdef bint IPM_ON = True
cdef long N_IPM = 0       # IPM iterations (statistics, for the benchmark)

cdef enum:
    XMAX = KMAX + 1     # the IPM's unknowns x = (y, μ)


cdef struct Ipm:
    # one IPM iteration's data: the point's u_i = (μ f_n,i, f_t,i) and f_n, the NT scalings,
    # the Cholesky factor of the reduced matrix (row-major, lower), the dual residual
    double u[CMAX * 3]
    double fn[CMAX]
    double W[CMAX * 9]
    double Wi[CMAX * 9]
    double W2i[CMAX * 9]
    double lam[CMAX * 3]
    double L[XMAX * XMAX]
    double rd[XMAX]


cdef inline double jdet3(const double* v) noexcept nogil:
    """det of a 3-vector in the second-order cone's Jordan algebra, (v₀ − ‖v₁‖)(v₀ + ‖v₁‖)."""
    cdef double n1 = sqrt(v[1] * v[1] + v[2] * v[2])
    return (v[0] - n1) * (v[0] + n1)


cdef void ipm_u(const Prob* P, const double* x, double* u, double* fn) noexcept nogil:
    """u_i(x) = (μ f_n,i(y), f_t,i(y)) (c × 3) and f_n (c) at x = (y, μ)."""
    cdef int i, l, k = P.k
    cdef double s, v0, v1
    for i in range(P.c):
        foot_at(P, i, x, &s, &v0, &v1)
        fn[i] = s
        u[3 * i] = x[k] * s
        u[3 * i + 1] = v0
        u[3 * i + 2] = v1


cdef inline void jt_times(const Prob* P, int i, double mu, double fni, const double* v,
                          double* out) noexcept nogil:
    """out (k + 1) += J_iᵀ v, J_i = ∂u_i/∂x: rows (μ b_i, f_n,i), (Dm_i,0, 0), (Dm_i,1, 0)."""
    cdef int l, k = P.k
    for l in range(k):
        out[l] += (mu * P.b[i * KMAX + l] * v[0] + P.Dm[(2 * i) * KMAX + l] * v[1]
                   + P.Dm[(2 * i + 1) * KMAX + l] * v[2])
    out[k] += fni * v[0]


cdef inline void j_times(const Prob* P, int i, double mu, double fni, const double* dx,
                         double* out) noexcept nogil:
    """out (3) := J_i dx."""
    cdef int l, k = P.k
    cdef double s0 = 0.0, s1 = 0.0, s2 = 0.0
    for l in range(k):
        s0 += P.b[i * KMAX + l] * dx[l]
        s1 += P.Dm[(2 * i) * KMAX + l] * dx[l]
        s2 += P.Dm[(2 * i + 1) * KMAX + l] * dx[l]
    out[0] = mu * s0 + fni * dx[k]
    out[1] = s1
    out[2] = s2


cdef inline void mat3_vec(const double* A, const double* v, double* out) noexcept nogil:
    out[0] = A[0] * v[0] + A[1] * v[1] + A[2] * v[2]
    out[1] = A[3] * v[0] + A[4] * v[1] + A[5] * v[2]
    out[2] = A[6] * v[0] + A[7] * v[1] + A[8] * v[2]


cdef inline void jprod3(const double* a, const double* b, double* out) noexcept nogil:
    """The Jordan product a ∘ b = (aᵀb, a₀ b₁ + b₀ a₁)."""
    out[0] = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    out[1] = a[0] * b[1] + b[0] * a[1]
    out[2] = a[0] * b[2] + b[0] * a[2]


cdef inline void jdiv3(const double* lam, const double* v, double* out) noexcept nogil:
    """out with lam ∘ out = v (the arrow matrix solved in closed form)."""
    cdef double d = lam[0] * lam[0] - lam[1] * lam[1] - lam[2] * lam[2]
    cdef double x0 = (lam[0] * v[0] - lam[1] * v[1] - lam[2] * v[2]) / d
    out[0] = x0
    out[1] = (v[1] - x0 * lam[1]) / lam[0]
    out[2] = (v[2] - x0 * lam[2]) / lam[0]


cdef double max_step3(const double* x, const double* d) noexcept nogil:
    """The largest α ≥ 0 with x + α d in the cone (x interior); inf if none."""
    cdef double A = d[0] * d[0] - d[1] * d[1] - d[2] * d[2]
    cdef double B = 2.0 * (x[0] * d[0] - x[1] * d[1] - x[2] * d[2])
    cdef double n1 = sqrt(x[1] * x[1] + x[2] * x[2])
    cdef double C = (x[0] - n1) * (x[0] + n1)
    cdef double best = INFINITY, D, sq, q, r
    if fabs(A) < 1e-300:
        if B < 0.0:
            best = -C / B
    else:
        D = B * B - 4.0 * A * C
        if D >= 0.0:
            sq = sqrt(D)
            q = -0.5 * (B + (sq if B >= 0.0 else -sq))
            r = q / A
            if r > 0.0 and r < best:
                best = r
            if q != 0.0:
                r = C / q
                if r > 0.0 and r < best:
                    best = r
    if d[0] < 0.0:
        r = -x[0] / d[0]
        if r < best:
            best = r
    return best


cdef double ipm_merit(const Prob* P, const double* x, double tau, double* u,
                      double* fn) noexcept nogil:
    """The barrier merit μ − τ/2 Σ log det u_i(x) (inf outside the cones); u, fn at x."""
    cdef int i
    cdef double val = x[P.k], n1
    ipm_u(P, x, u, fn)
    for i in range(P.c):
        n1 = sqrt(u[3 * i + 1] ** 2 + u[3 * i + 2] ** 2)
        if not u[3 * i] - n1 > 0.0:
            return INFINITY
        val -= 0.5 * tau * log((u[3 * i] - n1) * (u[3 * i] + n1))
    return val


cdef int ipm_start(const Prob* P, const double* y0, double* x, double* z) noexcept nogil:
    """:func:`octopod.feasibility._ipm_start`: a strictly feasible x = (y, μ) near y0 — the feet
    with f_n ≤ IPM_LIFT max f_n lifted along the least-norm (least-squares if overdetermined)
    direction d with b_i·d = IPM_LIFT max f_n − f_n,i, Dm_i d = −f_t,i for them; μ = (1 +
    IPM_REL) × the largest ratio + 1e-12 — and the central dual z_i = u_i⁻¹ scaled to
    Σ z_i0 f_n,i = 1.  Returns 0, or 1 if a foot does not push."""
    cdef int c = P.c, k = P.k, i, j, l, r, q = 0, m
    cdef double fn[CMAX]
    cdef double ft[CMAX * 2]
    cdef double A[3 * CMAX * KMAX]
    cdef double rhs[3 * CMAX]
    cdef double G[3 * CMAX * 3 * CMAX]
    cdef double w[3 * CMAX]
    cdef int low[CMAX]
    cdef double fmax = 1e-6, s, mu, u0, u1, u2, dt, psi
    for l in range(k):
        x[l] = y0[l]
    x[k] = 0.0
    ipm_u(P, x, z, fn)          # (z as scratch for u)
    for i in range(c):
        ft[2 * i] = z[3 * i + 1]
        ft[2 * i + 1] = z[3 * i + 2]
        if fn[i] > fmax:
            fmax = fn[i]
    for i in range(c):
        if fn[i] <= IPM_LIFT * fmax:
            low[q] = i
            q += 1
    if q:
        m = 3 * q
        for j in range(q):
            i = low[j]
            for l in range(k):
                A[(3 * j) * KMAX + l] = P.b[i * KMAX + l]
                A[(3 * j + 1) * KMAX + l] = P.Dm[(2 * i) * KMAX + l]
                A[(3 * j + 2) * KMAX + l] = P.Dm[(2 * i + 1) * KMAX + l]
            rhs[3 * j] = IPM_LIFT * fmax - fn[i]
            rhs[3 * j + 1] = -ft[2 * i]
            rhs[3 * j + 2] = -ft[2 * i + 1]
        if m <= k:
            # least norm: d = Aᵀ (A Aᵀ)⁻¹ rhs
            for j in range(m):
                for r in range(m):
                    s = 0.0
                    for l in range(k):
                        s += A[j * KMAX + l] * A[r * KMAX + l]
                    G[j * 3 * CMAX + r] = s
                w[j] = rhs[j]
            if lu_solve(m, G, 3 * CMAX, w):
                return 1
            for l in range(k):
                s = 0.0
                for j in range(m):
                    s += A[j * KMAX + l] * w[j]
                x[l] += s
        else:
            # least squares: d = (Aᵀ A)⁻¹ Aᵀ rhs
            for l in range(k):
                for r in range(k):
                    s = 0.0
                    for j in range(m):
                        s += A[j * KMAX + l] * A[j * KMAX + r]
                    G[l * 3 * CMAX + r] = s
                s = 0.0
                for j in range(m):
                    s += A[j * KMAX + l] * rhs[j]
                w[l] = s
            if lu_solve(k, G, 3 * CMAX, w):
                return 1
            for l in range(k):
                x[l] += w[l]
        ipm_u(P, x, z, fn)
    mu = 0.0
    for i in range(c):
        if not fn[i] > 0.0:
            return 1
        s = sqrt(z[3 * i + 1] ** 2 + z[3 * i + 2] ** 2) / fn[i]
        if s > mu:
            mu = s
    mu = (1.0 + IPM_REL) * mu + 1e-12
    if not isfinite(mu):
        return 1
    x[k] = mu
    # the central dual: z_i = u_i⁻¹ = J u_i / det u_i, scaled
    psi = 0.0
    for i in range(c):
        u0 = mu * fn[i]
        u1 = z[3 * i + 1]
        u2 = z[3 * i + 2]
        dt = u0 * u0 - u1 * u1 - u2 * u2
        z[3 * i] = u0 / dt
        z[3 * i + 1] = -u1 / dt
        z[3 * i + 2] = -u2 / dt
        psi += z[3 * i] * fn[i]
    for i in range(3 * c):
        z[i] /= psi
    return 0


cdef int chol(int n, double* A, int lda) noexcept nogil:
    """A := its Cholesky factor L (lower triangle, row-major); returns 0, or 1 if A is not
    positive definite (a pivot ≤ 0 or not finite)."""
    cdef int i, j, l
    cdef double s
    for j in range(n):
        s = A[j * lda + j]
        for l in range(j):
            s -= A[j * lda + l] * A[j * lda + l]
        if not s > 0.0:
            return 1
        s = sqrt(s)
        A[j * lda + j] = s
        for i in range(j + 1, n):
            A[i * lda + j] = A[i * lda + j]
            for l in range(j):
                A[i * lda + j] -= A[i * lda + l] * A[j * lda + l]
            A[i * lda + j] /= s
    return 0


cdef void chol_solve(int n, const double* L, int lda, double* b) noexcept nogil:
    """b := (L Lᵀ)⁻¹ b."""
    cdef int i, l
    cdef double s
    for i in range(n):
        s = b[i]
        for l in range(i):
            s -= L[i * lda + l] * b[l]
        b[i] = s / L[i * lda + i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for l in range(i + 1, n):
            s -= L[l * lda + i] * b[l]
        b[i] = s / L[i * lda + i]


cdef void ipm_solve(const Prob* P, const Ipm* I, const double* x, const double* rc, double* dx,
                    double* ds, double* dz) noexcept nogil:
    """The NT-scaled Newton direction with z eliminated for the complementarity right-hand sides
    rc (c × 3): t_i = W_i⁻² W_i (λ_i \\ rc_i), M dx = −r_d + Σ J_iᵀ t_i, dz_i = t_i − W_i⁻² J_i dx,
    ds_i = J_i dx."""
    cdef int c = P.c, k = P.k, n = P.k + 1, i, l
    cdef double mu = x[P.k]
    cdef double t[CMAX * 3]
    cdef double a[3]
    cdef double b[3]
    for l in range(n):
        dx[l] = -I.rd[l]
    for i in range(c):
        jdiv3(&I.lam[3 * i], &rc[3 * i], a)
        mat3_vec(&I.W[9 * i], a, b)
        mat3_vec(&I.W2i[9 * i], b, &t[3 * i])
        jt_times(P, i, mu, I.fn[i], &t[3 * i], dx)
    chol_solve(n, I.L, XMAX, dx)
    for i in range(c):
        j_times(P, i, mu, I.fn[i], dx, &ds[3 * i])
        mat3_vec(&I.W2i[9 * i], &ds[3 * i], a)
        for l in range(3):
            dz[3 * i + l] = t[3 * i + l] - a[l]


cdef double ipm_step_len(int c, const double* s, const double* z, const double* ds,
                         const double* dz) noexcept nogil:
    cdef int i
    cdef double a = INFINITY, r
    for i in range(c):
        r = max_step3(&s[3 * i], &ds[3 * i])
        if r < a:
            a = r
        r = max_step3(&z[3 * i], &dz[3 * i])
        if r < a:
            a = r
    return a


cdef double ipm_slope(const Prob* P, const Ipm* I, const double* x, double tau, const double* dx,
                      double* g) noexcept nogil:
    """g := the merit's gradient e_μ − τ Σ J_iᵀ u_i⁻¹ (u_i⁻¹ = J u_i / det u_i); returns g·dx."""
    cdef int i, l, n = P.k + 1
    cdef double v[3]
    cdef double dt, s = 0.0
    for l in range(n):
        g[l] = 0.0
    for i in range(P.c):
        dt = jdet3(&I.u[3 * i])
        v[0] = -tau * I.u[3 * i] / dt
        v[1] = tau * I.u[3 * i + 1] / dt
        v[2] = tau * I.u[3 * i + 2] / dt
        jt_times(P, i, x[P.k], I.fn[i], v, g)
    g[P.k] += 1.0
    for l in range(n):
        s += g[l] * dx[l]
    return s


cdef double ipm_search(const Prob* P, const double* x, const double* z, const double* dx,
                       const double* ds, const double* dz, const double* s, double slope,
                       double phi0, double tau, int nls, double* xt, double* zt) noexcept nogil:
    """The backtracking line search from the fraction 0.99 of the step to the cones' boundary:
    the barrier merit's Armijo test and the wide neighbourhood √(det u_i det z_i) ≥ γ mean u·z;
    returns the step (xt, zt the point) or 0 if none of ``nls`` halvings passes."""
    cdef int c = P.c, n = P.k + 1, i, l, ls
    cdef double ut[CMAX * 3]
    cdef double fnt[CMAX]
    cdef double al = 0.99 * ipm_step_len(c, s, z, ds, dz), ph, tot, du, dzz
    cdef bint ok
    if al > 1.0:
        al = 1.0
    for ls in range(nls):
        for l in range(n):
            xt[l] = x[l] + al * dx[l]
        ph = ipm_merit(P, xt, tau, ut, fnt)
        ok = ph <= phi0 + 1e-4 * al * (slope if slope < 0.0 else 0.0)
        if ok:
            tot = 0.0
            for i in range(3 * c):
                zt[i] = z[i] + al * dz[i]
                tot += ut[i] * zt[i]
            for i in range(c):
                du = jdet3(&ut[3 * i])
                dzz = jdet3(&zt[3 * i])
                if not dzz > 0.0:
                    ok = False
                    break
                if not sqrt((du if du > 0.0 else 0.0) * dzz) >= IPM_GAMMA * tot / c:
                    ok = False
                    break
        if ok:
            return al
        al *= 0.5
    return 0.0


cdef int ipm(const Prob* P, double* x, double* z, int* it, double tol) noexcept nogil:
    """:func:`octopod.feasibility._mu_ipm` compiled: the primal-feasible primal–dual method on
    min μ s.t. u_i(y, μ) ∈ SOC from x, z (strictly feasible, :func:`ipm_start`), on until the
    relative gap Σ z·u / max(μ, 1e-6) and max |r_d| are below ``tol`` (tested at the top of an
    iteration; ``it`` counts the iterations, to IPM_MAXIT, so that a call may go on from where
    the last one stopped).  Returns 1 there; 0 at the iteration limit, −1 where the line search
    fails, −2 where z leaves its cone by rounding."""
    global N_IPM
    cdef int c = P.c, k = P.k, n = P.k + 1, i, j, l, r
    cdef Ipm I
    cdef double M[XMAX * XMAX]
    cdef double G[3 * XMAX]
    cdef double rc[CMAX * 3]
    cdef double dxa[XMAX]
    cdef double dsa[CMAX * 3]
    cdef double dza[CMAX * 3]
    cdef double dx[XMAX]
    cdef double ds[CMAX * 3]
    cdef double dz[CMAX * 3]
    cdef double g[XMAX]
    cdef double xt[XMAX]
    cdef double zt[CMAX * 3]
    cdef double x2[XMAX]
    cdef double z2[CMAX * 3]
    cdef double ut[CMAX * 3]
    cdef double fnt[CMAX]
    cdef double tmp[3]
    cdef double tmp2[3]
    cdef double tmp3[3]
    cdef double gap, m, mu, nrd, delta, dmax, sigma, aa, gap_a, tau, slope, phi0, al, a2
    cdef double ns, nz, gam, beta, vv, hb
    cdef double sb[3]
    cdef double zb[3]
    cdef double wb[3]
    cdef double v[3]
    while True:
        mu = x[k]
        ipm_u(P, x, I.u, I.fn)
        for l in range(n):
            I.rd[l] = 0.0
        for i in range(c):
            jt_times(P, i, mu, I.fn[i], &z[3 * i], I.rd)
        gap = 0.0
        for l in range(n):
            I.rd[l] = -I.rd[l]
        I.rd[k] += 1.0
        nrd = 0.0
        for l in range(n):
            if fabs(I.rd[l]) > nrd:
                nrd = fabs(I.rd[l])
        for i in range(3 * c):
            gap += I.u[i] * z[i]
        m = gap / c
        if nrd < tol and gap < tol * (fabs(mu) if fabs(mu) > 1e-6 else 1e-6):
            return 1
        if it[0] >= IPM_MAXIT:
            return 0
        it[0] += 1
        N_IPM += 1
        # NT scaling of each pair (s = u_i, z_i) and M = Σ J_iᵀ W_i⁻² J_i + H
        for l in range(n * XMAX):
            M[l] = 0.0
        for i in range(c):
            ns = sqrt(jdet3(&I.u[3 * i]))
            nz = sqrt(jdet3(&z[3 * i]))
            for l in range(3):
                sb[l] = I.u[3 * i + l] / ns
                zb[l] = z[3 * i + l] / nz
            gam = sqrt((1.0 + sb[0] * zb[0] + sb[1] * zb[1] + sb[2] * zb[2]) / 2.0)
            wb[0] = (sb[0] + zb[0]) / (2.0 * gam)
            wb[1] = (sb[1] - zb[1]) / (2.0 * gam)
            wb[2] = (sb[2] - zb[2]) / (2.0 * gam)
            beta = sqrt(ns / nz)
            vv = sqrt(2.0 * (wb[0] + 1.0))
            v[0] = (wb[0] + 1.0) / vv
            v[1] = wb[1] / vv
            v[2] = wb[2] / vv
            for l in range(3):
                for r in range(3):
                    # W = β (2 v vᵀ − JM), W⁻¹ = (2 JM v vᵀ JM − JM) / β, JM = diag(1, −1, −1)
                    I.W[9 * i + 3 * l + r] = beta * (2.0 * v[l] * v[r]
                                                     - ((1.0 if l == 0 else -1.0) if l == r else 0.0))
                    I.Wi[9 * i + 3 * l + r] = (2.0 * v[l] * v[r] * (1.0 if l == 0 else -1.0)
                                               * (1.0 if r == 0 else -1.0)
                                               - ((1.0 if l == 0 else -1.0) if l == r else 0.0)) / beta
            for l in range(3):
                for r in range(3):
                    I.W2i[9 * i + 3 * l + r] = (I.Wi[9 * i + 3 * l] * I.Wi[9 * i + r]
                                                + I.Wi[9 * i + 3 * l + 1] * I.Wi[9 * i + 3 + r]
                                                + I.Wi[9 * i + 3 * l + 2] * I.Wi[9 * i + 6 + r])
            mat3_vec(&I.W[9 * i], &z[3 * i], &I.lam[3 * i])
            # G = W⁻² J_i (3 × n), M += J_iᵀ G
            for r in range(3):
                for l in range(k):
                    G[r * XMAX + l] = (I.W2i[9 * i + 3 * r] * mu * P.b[i * KMAX + l]
                                       + I.W2i[9 * i + 3 * r + 1] * P.Dm[(2 * i) * KMAX + l]
                                       + I.W2i[9 * i + 3 * r + 2] * P.Dm[(2 * i + 1) * KMAX + l])
                G[r * XMAX + k] = I.W2i[9 * i + 3 * r] * I.fn[i]
            # (M's lower triangle: all that chol reads)
            for l in range(k):
                for j in range(l + 1):
                    M[l * XMAX + j] += (mu * P.b[i * KMAX + l] * G[j]
                                        + P.Dm[(2 * i) * KMAX + l] * G[XMAX + j]
                                        + P.Dm[(2 * i + 1) * KMAX + l] * G[2 * XMAX + j])
            for j in range(n):
                M[k * XMAX + j] += I.fn[i] * G[j]
        # the Lagrangian's Hessian: −Σ z_i0 b_i in the (y, μ) cross terms
        for l in range(k):
            hb = 0.0
            for i in range(c):
                hb -= z[3 * i] * P.b[i * KMAX + l]
            M[k * XMAX + l] += hb
        # Cholesky, a multiple of I added where M is not positive definite
        dmax = M[0]
        for l in range(n):
            if M[l * XMAX + l] > dmax:
                dmax = M[l * XMAX + l]
        delta = 0.0
        while True:
            for l in range(n):
                for j in range(l + 1):
                    I.L[l * XMAX + j] = M[l * XMAX + j]
                I.L[l * XMAX + l] += delta
            if not chol(n, I.L, XMAX):
                break
            delta = 1e-10 * dmax if 1e-10 * dmax > 10.0 * delta else 10.0 * delta
            if not isfinite(delta) or delta == 0.0:
                return -2
        # Mehrotra's predictor-corrector
        for i in range(c):
            jprod3(&I.lam[3 * i], &I.lam[3 * i], &rc[3 * i])
            for l in range(3):
                rc[3 * i + l] = -rc[3 * i + l]
        ipm_solve(P, &I, x, rc, dxa, dsa, dza)
        aa = ipm_step_len(c, I.u, z, dsa, dza)
        if aa > 1.0:
            aa = 1.0
        gap_a = 0.0
        for i in range(3 * c):
            gap_a += (I.u[i] + aa * dsa[i]) * (z[i] + aa * dza[i])
        sigma = gap_a / gap
        sigma = 0.0 if sigma < 0.0 else (1.0 if sigma > 1.0 else sigma)
        sigma = sigma * sigma * sigma
        for i in range(c):
            # rc = −λ∘λ + σ m e − (W⁻¹ ds_a) ∘ (W dz_a)
            mat3_vec(&I.Wi[9 * i], &dsa[3 * i], tmp)
            mat3_vec(&I.W[9 * i], &dza[3 * i], tmp2)
            jprod3(tmp, tmp2, tmp3)
            jprod3(&I.lam[3 * i], &I.lam[3 * i], &rc[3 * i])
            for l in range(3):
                rc[3 * i + l] = -rc[3 * i + l] - tmp3[l]
            rc[3 * i] += sigma * m
        ipm_solve(P, &I, x, rc, dx, ds, dz)
        tau = sigma * m
        slope = ipm_slope(P, &I, x, tau, dx, g)
        if not slope < 0.0:
            # the corrector broke descent: without it
            for i in range(c):
                jprod3(&I.lam[3 * i], &I.lam[3 * i], &rc[3 * i])
                for l in range(3):
                    rc[3 * i + l] = -rc[3 * i + l]
                rc[3 * i] += sigma * m
            ipm_solve(P, &I, x, rc, dx, ds, dz)
            slope = 0.0
            for l in range(n):
                slope += g[l] * dx[l]
        phi0 = ipm_merit(P, x, tau, ut, fnt)
        al = ipm_search(P, x, z, dx, ds, dz, I.u, slope, phi0, tau, 8, xt, zt)
        if al < 1e-2:
            # the step cut to nothing (or nearly): a centring step (σ = 1, the same factors)
            tau = m
            phi0 = ipm_merit(P, x, tau, ut, fnt)
            for i in range(c):
                jprod3(&I.lam[3 * i], &I.lam[3 * i], &rc[3 * i])
                for l in range(3):
                    rc[3 * i + l] = -rc[3 * i + l]
                rc[3 * i] += m
            ipm_solve(P, &I, x, rc, dx, ds, dz)
            slope = ipm_slope(P, &I, x, tau, dx, g)
            a2 = ipm_search(P, x, z, dx, ds, dz, I.u, slope, phi0, tau, 40, x2, z2)
            if a2 > al:
                al = a2
                for l in range(n):
                    xt[l] = x2[l]
                for i in range(3 * c):
                    zt[i] = z2[i]
        if al == 0.0:
            return -1
        for i in range(c):
            if not (jdet3(&zt[3 * i]) > 0.0 and zt[3 * i] > 0.0):
                return -2
        for l in range(n):
            x[l] = xt[l]
        for i in range(3 * c):
            z[i] = zt[i]


cdef int ipm_newton(const Prob* P, const double* fst, int iters, double* y, double* m, char* act,
                    char* apex, double* yb, double* mb, double* reached) noexcept nogil:
    """Route 10 of :data:`HOW`: :func:`ipm` from the forces ``fst`` (scaled; NULL: none)
    projected on the problem, else (no start there) from the solver's; at a relative gap and
    dual residual IPM_SWITCH its point goes to :func:`newton` (the kinds of feet by
    :func:`classify`, as the Dinkelbach branch: ``near`` 1e-3, 1e-2, 1e-1), and if that does not
    certify on to IPM_SWITCH2 and Newton again, then to IPM_SWITCH3 (measured on the 100 Hz run:
    one more certified, where Newton reached the value without a certificate from the 1e-7
    point).  Returns 1 with a certificate (y, m, act, apex
    Newton's point), else 0 with the IPM's last point in yb and its largest ratio in mb (an
    attained upper bound: the IPM's points are strictly feasible; inf without a start) and in
    ``reached`` the smallest of the three tolerances its point met (inf: none)."""
    cdef double x[XMAX]
    cdef double z[CMAX * 3]
    cdef double y0[KMAX]
    cdef double fw[CMAX * 3]
    cdef char sact[CMAX]
    cdef char sapex[CMAX]
    cdef double near_c[3]
    cdef int it = 0, it1 = -1, rnd, tries, i, l, k = P.k
    cdef bint started = False
    cdef double tol
    near_c[0] = 1e-3
    near_c[1] = 1e-2
    near_c[2] = 1e-1
    mb[0] = INFINITY
    reached[0] = INFINITY
    if fst != NULL and not project(P, fst, y0):
        started = ipm_start(P, y0, x, z) == 0
    if not started:
        for l in range(k):
            y0[l] = 0.0
        if ipm_start(P, y0, x, z):
            return 0
    for rnd in range(3):
        tol = IPM_SWITCH if rnd == 0 else (IPM_SWITCH2 if rnd == 1 else IPM_SWITCH3)
        if ipm(P, x, z, &it, tol) != 1:
            break
        reached[0] = tol
        if it == it1:
            # already there: Newton failed from this point
            break
        it1 = it
        forces(P, x, fw)
        for tries in range(3):
            classify(P, fw, x[k], near_c[tries], act, apex)
            if tries and same_kinds(P.c, act, apex, sact, sapex):
                continue
            for i in range(P.c):
                sact[i] = act[i]
                sapex[i] = apex[i]
            if newton(P, fw, x[k], act, apex, True, 0.0, iters, y, m) == 1:
                return 1
    for l in range(k):
        yb[l] = x[l]
    mb[0] = ratio_max(P, x)
    return 0


#: the most stance feet a problem may have
MAX_STANCE = CMAX

#: how each problem was solved (the ``how`` output of :func:`mu_sequence`)
#: (3, 7 and 9 — Newton from the start rule's kinds of feet, Newton "along the way" from the
#: neighbour or from the other mode — were routes until the seventh session of 2026-12-13: the
#: interior point solves those problems for less, see :func:`solve_one`)
HOW = {0: "not solved", 1: "zero, as its neighbour", 2: "Newton from the neighbour, its feet",
       4: "zero test", 5: "Dinkelbach then Newton", 6: "Dinkelbach's bound",
       8: "Newton from the other mode's optimum", 10: "interior point then Newton",
       11: "the interior point's bound"}

#: the most dynamics modes :func:`mu_sequence` solves together (static and dynamic)
MAX_MODES = MMODES


cdef struct Lane:
    # one dynamics mode's sequence: its last solved problem (the *neighbour*) and the one before
    bint have, prev_zero, prev_cert, pred
    long lab
    Py_ssize_t prev_bi
    double prev_mu, prev2_mu
    double prev_f[CMAX * 3]
    double prev2_f[CMAX * 3]
    double prev3_f[CMAX * 3]
    int npred                     # consecutive certified optima behind (for the predictor)
    long prev_legs[CMAX]
    char pact[CMAX]
    char papex[CMAX]


cdef int warm_newton(const Prob* P, const Lane* S, Py_ssize_t bi, const double* fst,
                     const char* kact, const char* kapex, int warm_iters, bint giveup,
                     double* y, double* m, char* act, char* apex) noexcept nogil:
    """Route 2 of :data:`HOW` (a problem inside a phase after a certified neighbour): Newton
    with the neighbour's kinds of feet ``kact``, ``kapex`` — first from the parabola through the
    phase's last three optima (the line through two), then from the neighbour's forces ``fst``
    (``warm_iters`` each).  With ``giveup`` a try whose residual is still above GIVEUP_RES after
    GIVEUP_IT iterations stops there (:func:`newton`).  Returns 1 with a certificate (y, m,
    act, apex Newton's point), else −10 if a try gave up, else 0."""
    cdef int c = P.c, i, r, gave = 0
    cdef double fw[CMAX * 3]
    for i in range(c):
        act[i] = kact[i]
        apex[i] = kapex[i]
    if S.pred and S.prev_bi == bi - 1:
        if S.npred >= 3:
            # the parabola through the last three optima
            for i in range(3 * c):
                fw[i] = (3.0 * S.prev_f[i] - 3.0 * S.prev2_f[i] + S.prev3_f[i]) / P.scale
        else:
            # the line through the last two
            for i in range(3 * c):
                fw[i] = (2.0 * S.prev_f[i] - S.prev2_f[i]) / P.scale
        r = newton(P, fw, 2.0 * S.prev_mu - S.prev2_mu, act, apex, True, 0.0, warm_iters, y, m,
                   giveup)
        if r == 1:
            return 1
        gave = r == -10
        for i in range(c):
            act[i] = kact[i]
            apex[i] = kapex[i]
    r = newton(P, fst, S.prev_mu, act, apex, True, 0.0, warm_iters, y, m, giveup)
    if r == 1:
        return 1
    return -10 if gave or r == -10 else 0


cdef int solve_one(const Prob* P, Lane* S, const Lane* S0, int lane, Py_ssize_t bi,
                   const long[::1] run, const long[:, ::1] legs, int iters, int warm_iters,
                   double* y, double* m, char* act, char* apex, bint* zero,
                   int* how) noexcept nogil:
    """One problem (sample bi, mode ``lane``) of :func:`mu_sequence` from its mode's sequence S
    and, for a mode after the first, the first mode's state S0 at this sample.  Returns the
    status (1, 2 or 0) with μ in m, the point in y, its kinds of feet in act, apex."""
    cdef int c = P.c, i, j, r, l, ok = 0, tries, rnd, hw = 0
    cdef double fst[CMAX * 3]
    cdef double fw[CMAX * 3]
    cdef double yd[KMAX]
    cdef char sact[CMAX]
    cdef char sapex[CMAX]
    cdef double md, last, mb = INFINITY, reached = INFINITY
    cdef char kact[CMAX]
    cdef char kapex[CMAX]
    cdef bint warm_gave = False
    cdef double yb[KMAX]
    cdef double near_c[3]
    near_c[0] = 1e-3
    near_c[1] = 1e-2
    near_c[2] = 1e-1
    cdef bint same = S.have and run[bi] == S.lab
    # the first mode's certified optimum of this sample (the same feet, in the same order)
    cdef bint other = lane > 0 and S0.prev_bi == bi and S0.prev_cert and not S0.prev_zero
    zero[0] = False
    if S.have and S.prev_zero:
        ok = zero[0] = zero_friction(P, y, m)
        hw = 1
    if not ok and other and not (same and S.prev_cert):
        # a new phase (or after an uncertified neighbour): from the other mode's optimum
        for i in range(3 * c):
            fst[i] = S0.prev_f[i] / P.scale
        for i in range(c):
            act[i] = S0.pact[i]
            apex[i] = S0.papex[i]
        if newton(P, fst, S0.prev_mu, act, apex, True, 0.0, warm_iters, y, m) == 1:
            ok = 1
            hw = 8
    if S.have and not ok:
        # the neighbour's forces on the legs still in stance (also the interior point's and
        # Dinkelbach's start below)
        for i in range(c):
            for r in range(3):
                fst[3 * i + r] = P.f0s[3 * i + r]    # a landing foot: the solver's
            act[i] = 0
            apex[i] = 0
            for j in range(c):
                if S.prev_legs[j] == legs[bi, i]:
                    for r in range(3):
                        fst[3 * i + r] = S.prev_f[3 * j + r] / P.scale
                    if same and S.prev_cert:
                        act[i] = S.pact[j]
                        apex[i] = S.papex[j]
        # Newton with the neighbour's kinds of feet, within a phase after a certified neighbour
        # (after an uncertified one it would fail again).  Measured on the default run at 100 Hz
        # (kernel timers): the kinds of feet by the start rule and Newton "along the way" from
        # the neighbour (its data moved in four steps, routes 3 and 7 until the seventh session)
        # rescued 151 of the 483 problems they were tried on, for 8.8 µs per sample (≈ 230 µs
        # per rescue), where the interior point below solves such a problem in ≈ 62 µs: without
        # them the kernel's time 40.9–41.7 → 33.2–33.9 µs per sample, as many certified, the
        # certified values the same to 2e-11
        if same and S.prev_cert:
            for i in range(c):
                kact[i] = act[i]
                kapex[i] = apex[i]
            r = warm_newton(P, S, bi, fst, kact, kapex, warm_iters, True, y, m, act, apex)
            if r == 1:
                ok = 1
                hw = 2
            warm_gave = r == -10
    if not ok and not (S.have and S.prev_zero) and (not same or S.prev_mu < 1e-2):
        ok = zero[0] = zero_friction(P, y, m)
        hw = 4
    if not ok and IPM_ON:
        # the interior-point method from the neighbour's forces (fst, from above)
        # within a phase, else from the solver's (the prototype's starts: from a neighbour of
        # another phase, the landing feet's forces the solver's, it jams — measured: 35 of the
        # 326 hard problems at 100 Hz did not reach the hand-over in 60 iterations), then Newton
        if ipm_newton(P, fst if same else NULL, iters, y, m, act, apex, yb, &mb, &reached):
            ok = 1
            hw = 10
    if not ok and not reached <= IPM_SWITCH3:
        # Dinkelbach from the neighbour's forces, else from the solver's, then Newton, where
        # the interior-point method does not certify and its last point is not within a
        # relative gap of IPM_SWITCH3 (there its bound is kept, route 11: measured at 1 kHz,
        # Dinkelbach then certified 4 of 180 such problems, 1.9e-8 relative below the bound,
        # for 9 % of the kernel's time)
        md = INFINITY
        # (fst: the neighbour's forces on the legs still in stance, from above)
        if S.have and not project(P, fst, y):
            md = ratio_max(P, y)
        last = 1e-2
        if not isfinite(md):
            for l in range(P.k):
                y[l] = 0.0
            last = 1.0
        # two of its steps, then (the inner accuracy back at a hundredth of μ) on to a relative
        # change of 3e-2, Newton, and if that fails on to 1e-3, Newton (measured: Newton after
        # the first two steps certified 13 of 559 problems at 1 kHz, for 7 % of the kernel's
        # time; from the 3e-2 point it certifies problems it does not from the 1e-3 one: 254 →
        # 198 uncertified at 1 kHz, 36 → 21 at 100 Hz, for 1–4 % less time)
        if dinkelbach(P, y, 1e-3, 2, last):
            # (y stays an attained point whatever the rest of the iteration returns)
            for rnd in range(2):
                dinkelbach(P, y, 3e-2 if rnd == 0 else 1e-3, 30, 1e-2)
                md = ratio_max(P, y)
                forces(P, y, fw)
                for l in range(P.k):
                    yd[l] = y[l]
                for tries in range(3):
                    classify(P, fw, md, near_c[tries], act, apex)
                    if tries and same_kinds(c, act, apex, sact, sapex):
                        continue
                    for i in range(c):
                        sact[i] = act[i]
                        sapex[i] = apex[i]
                    if newton(P, fw, md, act, apex, True, 0.0, iters, y, m) == 1:
                        ok = 1
                        hw = 5
                        break
                if ok:
                    break
                for l in range(P.k):
                    y[l] = yd[l]
                if rnd == 1 and isfinite(md):
                    # no certificate: Dinkelbach's attained upper bound
                    ok = 2
                    hw = 6
                    m[0] = md
    if ok != 1 and warm_gave:
        # a warm try gave up early and nothing after it certified: the warm tries again, to
        # the end (measured on the default run at 100 Hz: giving up a warm try whose residual
        # is above GIVEUP_RES after GIVEUP_IT iterations, −8 % of the kernel's time, lost the
        # certificate of 1 of 8 002 problems, which this try gives back)
        if warm_newton(P, S, bi, fst, kact, kapex, warm_iters, False, yd, &md, sact,
                       sapex) == 1:
            for l in range(P.k):
                y[l] = yd[l]
            for i in range(c):
                act[i] = sact[i]
                apex[i] = sapex[i]
            m[0] = md
            ok = 1
            hw = 2
    if ok != 1 and mb < (m[0] if ok else INFINITY):
        # the interior-point method's last point: a lower attained upper bound than Dinkelbach's
        for l in range(P.k):
            y[l] = yb[l]
        m[0] = mb
        ok = 2
        hw = 11
    how[0] = hw if ok else 0                   # (0: not solved, whatever was tried)
    return ok


def sequence_inputs(const double[:, :, :] feet, const double[:, :] joint,
                    const unsigned char[:, :] contact, const double[:, :, :] normals,
                    const double[:, :, :, :] forces, const double[:, :, :] f12,
                    const long[:] module_of_leg, const long[:] run):
    """:func:`mu_sequence`'s inputs from a batch's arrays in one pass (the NumPy code,
    :func:`octopod.feasibility._sequence_inputs_numpy`, is the tested reference: the same
    values, bit for bit): feet (n, L, 3), joint (n, 3), contact (n, L) with the same number c
    of stance feet in every row, normals (n, L, 3), forces (n, L, 3, M) and f12 (n, 3, M) the
    solver's in M modes (world axes), module_of_leg (L,), run (n,) labels of consecutive
    samples.  Returns (p (n, c, 3) the stance feet from the joint point, mod (n, c), z0 (n, M,
    3c + 3) the stance forces in leg order and F_12, nrm (n, c, 3) unit normals, run (n,) the
    support phases 0, 1, … (a new one where the label or the stance legs change), legs (n, c)
    the stance legs in leg order, unloaded (n, M): whether the solver's forces leave a stance
    foot's normal force at or below 1e-9 of the largest |f_n|)."""
    cdef Py_ssize_t n = feet.shape[0], s
    cdef int L = feet.shape[1], M = forces.shape[3], c, i, j, r, q
    if (feet.shape[2] != 3 or joint.shape[0] != n or joint.shape[1] != 3 or contact.shape[0] != n
            or contact.shape[1] != L or normals.shape[0] != n or normals.shape[1] != L
            or normals.shape[2] != 3 or forces.shape[0] != n or forces.shape[1] != L
            or forces.shape[2] != 3 or f12.shape[0] != n or f12.shape[1] != 3
            or f12.shape[2] != M or module_of_leg.shape[0] != L or run.shape[0] != n):
        raise ValueError("sequence_inputs: feet, normals (n, L, 3), joint (n, 3), contact (n, L), "
                         "forces (n, L, 3, M), f12 (n, 3, M), module_of_leg (L,), run (n,)")
    c = int(np.count_nonzero(contact[0])) if n else 0
    p_np = np.empty((n, c, 3))
    mod_np = np.empty((n, c), np.int64)
    z0_np = np.empty((n, M, 3 * c + 3))
    nrm_np = np.empty((n, c, 3))
    run_np = np.empty(n, np.int64)
    legs_np = np.empty((n, c), np.int64)
    unl_np = np.zeros((n, M), np.uint8)
    cdef double[:, :, ::1] po = p_np
    cdef long[:, ::1] modo = mod_np
    cdef double[:, :, ::1] zo = z0_np
    cdef double[:, :, ::1] no = nrm_np
    cdef long[::1] ro = run_np
    cdef long[:, ::1] lo = legs_np
    cdef unsigned char[:, ::1] uo = unl_np
    cdef double nn, fn, big
    cdef double fns[LMAX]
    cdef long lab = -1
    cdef bint bad = False, brk
    if L > LMAX:
        raise ValueError("sequence_inputs: at most 64 legs")
    with nogil:
        for s in range(n):
            q = 0
            for i in range(L):
                if contact[s, i]:
                    if q < c:
                        lo[s, q] = i
                    q += 1
            if q != c:
                bad = True
                break
            brk = s == 0 or run[s] != run[s - 1]
            for q in range(c):
                i = lo[s, q]
                if s and i != lo[s - 1, q]:
                    brk = True
                modo[s, q] = module_of_leg[i]
                for r in range(3):
                    po[s, q, r] = feet[s, i, r] - joint[s, r]
                nn = sqrt(normals[s, i, 0] * normals[s, i, 0] + normals[s, i, 1] * normals[s, i, 1]
                          + normals[s, i, 2] * normals[s, i, 2])
                for r in range(3):
                    no[s, q, r] = normals[s, i, r] / nn
            if brk:
                lab += 1
            ro[s] = lab
            for j in range(M):
                big = 0.0
                for q in range(c):
                    i = lo[s, q]
                    for r in range(3):
                        zo[s, j, 3 * q + r] = forces[s, i, r, j]
                    fn = (forces[s, i, 0, j] * no[s, q, 0] + forces[s, i, 1, j] * no[s, q, 1]
                          + forces[s, i, 2, j] * no[s, q, 2])
                    fns[q] = fn
                    if fabs(fn) > big:
                        big = fabs(fn)
                for r in range(3):
                    zo[s, j, 3 * c + r] = f12[s, r, j]
                for q in range(c):
                    if fns[q] <= 1e-9 * big:
                        uo[s, j] = 1
    if bad:
        raise ValueError("sequence_inputs: one stance count per batch")
    return p_np, mod_np, z0_np, nrm_np, run_np, legs_np, unl_np.astype(bool)


def mu_sequence(const double[:, :, ::1] p, const long[:, ::1] mod, z0,
                const double[:, :, ::1] nrm, const long[::1] run, const long[:, ::1] legs,
                int iters=30, int warm_iters=10):
    """μ_required of B time-ordered samples with c stance feet each, in one or more dynamics
    modes: p (B, c, 3) stance feet from the joint point, mod (B, c) their module (0 or 1), z0
    (B, 3c + 3) or (B, M, 3c + 3) the solver's (stance forces in leg order, F_12) in each of M
    modes, nrm (B, c, 3) unit normals, run (B,) support-phase labels (consecutive samples with
    the same label are consecutive samples of one phase), legs (B, c) the stance legs.  The
    modes of a sample share its null space (:func:`setup_geometry`, computed once), and each
    module keeps its QR and internal forces from the sample before while its stance feet stay
    where they are (:func:`block_nullspace`'s cache).

    Each mode is a sequence: each problem starts from the previous solved one of its mode (the
    *neighbour*): μ = 0 again if it was zero (:func:`zero_friction`); else Newton
    (:func:`newton`) from its forces on the legs still in stance (a landing foot: the solver's
    force), with its kinds of feet, within a phase after a certified neighbour — first from the
    parabola through the phase's last three optima (the line through two), then from the
    neighbour (``warm_iters`` each: from a close neighbour Newton converges in a few; a try
    still far after GIVEUP_IT steps gives up, and is tried again to the end where nothing
    after it certifies; :func:`warm_newton`).  A mode
    after the first starts from the first mode's certified optimum of the same sample where it
    has no certified neighbour in its phase (a new phase).  Else the zero test; else the
    interior-point method from the neighbour's forces projected on this problem (or the
    solver's) and Newton from its point (:func:`ipm_newton`, route 10); else, unless the
    interior point's last point met its tightest tolerance (IPM_SWITCH3: then its bound, route
    11), :func:`dinkelbach` from the
    neighbour's forces projected on this problem (or, without one or if they do not push, the
    solver's forces): two of its steps, then on to a relative change of 3e-2, Newton, then on to
    1e-3, Newton.  Newton gives up when two steps in a row are damped below ``STALL`` (measured: no
    converging call did that).
    Returns (μ, witness forces (…, c, 3), status, how), each (B,) or (B, M) like z0: status 1
    certified (exact), 2 an attained upper bound without a Newton certificate (where a foot
    unloads at the optimum; see the README): Dinkelbach's, or the IPM's last point where that
    is lower (route 11), 0 not solved (the solver's distribution
    pulls and no neighbour: the caller's NumPy path, with its phase 1); ``how`` the route
    (:data:`HOW`)."""
    z = np.ascontiguousarray(z0, dtype=float)
    single = z.ndim == 2
    if single:
        z = z[:, None, :]
    cdef const double[:, :, ::1] zz = z
    cdef Py_ssize_t B = p.shape[0], bi
    cdef int c = p.shape[1], k = 3 * c + 3 - NEQ, M = z.shape[1], i, r, ok, hw = 0, ln
    if c > CMAX or k < 1:
        raise ValueError("mu_sequence: 1..8 stance feet with a null space")
    if M < 1 or M > MMODES or z.shape[0] != B or z.shape[2] != 3 * c + 3:
        raise ValueError("mu_sequence: z0 (B, 3c + 3) or (B, M, 3c + 3), M = 1 or 2")
    if B and (np.min(mod) < 0 or np.max(mod) > 1):
        raise ValueError("mu_sequence: modules 0 and 1 (two modules, one spherical joint)")
    mu_np = np.full((B, M), np.inf)
    f_np = np.zeros((B, M, c, 3))
    cert_np = np.zeros((B, M), np.uint8)
    how_np = np.zeros((B, M), np.uint8)
    cdef double[:, ::1] mu_o = mu_np
    cdef double[:, :, :, ::1] f_o = f_np
    cdef unsigned char[:, ::1] cert_o = cert_np
    cdef unsigned char[:, ::1] how_o = how_np
    cdef Prob P
    cdef Lane lanes[MMODES]
    cdef double y[KMAX]
    cdef double fw[CMAX * 3]
    cdef char act[CMAX]
    cdef char apex[CMAX]
    cdef double m = 0.0
    cdef bint zero = False
    cdef ModGeo geo[2]
    geo[0].valid = geo[1].valid = False
    for ln in range(MMODES):
        lanes[ln].have = lanes[ln].prev_zero = lanes[ln].prev_cert = lanes[ln].pred = False
        lanes[ln].lab = 0
        lanes[ln].prev_bi = -1
        lanes[ln].npred = 0
        lanes[ln].prev_mu = lanes[ln].prev2_mu = 0.0
    with nogil:
        for bi in range(B):
            setup_geometry(&P, c, &p[bi, 0, 0], &mod[bi, 0], &nrm[bi, 0, 0],
                           geo if GEO_CACHE else NULL)
            for ln in range(M):
                setup_forces(&P, &zz[bi, ln, 0])
                ok = solve_one(&P, &lanes[ln], &lanes[0], ln, bi, run,
                               legs, iters, warm_iters, y, &m, act, apex, &zero, &hw)
                how_o[bi, ln] = hw
                if not ok:
                    continue
                S = &lanes[ln]
                if zero:
                    for i in range(c):
                        act[i] = 0
                        apex[i] = 0
                mu_o[bi, ln] = m
                cert_o[bi, ln] = ok
                for i in range(3 * c):
                    S.prev3_f[i] = S.prev2_f[i]
                    S.prev2_f[i] = S.prev_f[i]
                forces(&P, y, fw)
                for i in range(c):
                    for r in range(3):
                        f_o[bi, ln, i, r] = fw[3 * i + r] * P.scale
                        S.prev_f[3 * i + r] = fw[3 * i + r] * P.scale
                    S.pact[i] = act[i]
                    S.papex[i] = apex[i]
                    S.prev_legs[i] = legs[bi, i]
                # the last two optima of the phase, certified, consecutive: the predictor's
                S.pred = (S.have and run[bi] == S.lab and ok == 1 and S.prev_cert
                          and S.prev_bi == bi - 1 and not zero)
                S.npred = S.npred + 1 if S.pred else (1 if ok == 1 and not zero else 0)
                S.prev2_mu = S.prev_mu
                S.prev_mu = m
                S.prev_bi = bi
                S.prev_zero = zero
                S.prev_cert = ok == 1
                S.lab = run[bi]
                S.have = True
    if single:
        return mu_np[:, 0], f_np[:, 0], cert_np[:, 0], how_np[:, 0]
    return mu_np, f_np, cert_np, how_np


def problem(const double[:, ::1] p, const long[::1] mod, const double[::1] z0,
            const double[:, ::1] nrm, bint blocks=True):
    """The data of one problem as the kernel builds it (for the tests): (scale, f0/scale (c, 3),
    Fy (c, 3, k) the feet rows of the null-space basis, a (c), b (c, k), cc (c, 2),
    Dm (c, 2, k), Nf (3, k) its F_12 rows, whether :func:`block_nullspace` built it);
    ``blocks=False``: by the one QR (:func:`nullspace`) in any case."""
    global BLOCKS
    cdef Prob P
    cdef int c = p.shape[0]
    cdef double N[ZMAX * KMAX]
    if (c > CMAX or 3 * c + 3 - NEQ < 1 or p.shape[1] != 3 or mod.shape[0] != c
            or z0.shape[0] != 3 * c + 3 or nrm.shape[0] != c or nrm.shape[1] != 3):
        raise ValueError("problem: 1..8 stance feet (c, 3), a module each, z0 (3c + 3)")
    if c and (np.min(mod) < 0 or np.max(mod) > 1):
        raise ValueError("problem: modules 0 and 1 (two modules, one spherical joint)")
    used = bool(blocks) and block_nullspace(c, &p[0, 0], &mod[0], N) == 1
    BLOCKS = bool(blocks)
    try:
        setup(&P, c, &p[0, 0], &mod[0], &z0[0], &nrm[0, 0])
    finally:
        BLOCKS = True
    k = P.k
    Fy = np.array([P.Fy[i] for i in range(CMAX * 3 * KMAX)]).reshape(CMAX, 3, KMAX)[:c, :, :k]
    b = np.array([P.b[i] for i in range(CMAX * KMAX)]).reshape(CMAX, KMAX)[:c, :k]
    Dm = np.array([P.Dm[i] for i in range(CMAX * 2 * KMAX)]).reshape(CMAX, 2, KMAX)[:c, :, :k]
    Nf = np.array([P.Nf[i] for i in range(3 * KMAX)]).reshape(3, KMAX)[:, :k]
    return (P.scale, np.array([P.f0s[i] for i in range(3 * c)]).reshape(c, 3), Fy,
            np.array([P.a[i] for i in range(c)]), b,
            np.array([P.cc[i] for i in range(2 * c)]).reshape(c, 2), Dm, Nf, used)


def interior_point(const double[:, ::1] p, const long[::1] mod, const double[::1] z0,
                   const double[:, ::1] nrm, f_start=None, double tol=1e-5):
    """The compiled interior-point method (:func:`ipm`, for the tests) on one problem as
    :func:`solve_one` starts it: from ``f_start`` (c × 3, unscaled forces; None: none) projected
    on the problem, else from the solver's forces (:func:`ipm_start`), to the tolerance ``tol``.
    Returns (status of :func:`ipm`, or −3 without a strictly feasible start; iterations; whether
    from the solver's forces; the start's x (k + 1) and z (c, 3); the end's x and z), x = (y, μ)
    in the scaled units of :func:`problem`."""
    cdef Prob P
    cdef int c = p.shape[0], i, l, it = 0, st
    cdef double fst[CMAX * 3]
    cdef double y0[KMAX]
    cdef double x[XMAX]
    cdef double z[CMAX * 3]
    cdef bint started = False
    if (c > CMAX or 3 * c + 3 - NEQ < 1 or p.shape[1] != 3 or mod.shape[0] != c
            or z0.shape[0] != 3 * c + 3 or nrm.shape[0] != c or nrm.shape[1] != 3):
        raise ValueError("interior_point: 1..8 stance feet (c, 3), a module each, z0 (3c + 3)")
    setup(&P, c, &p[0, 0], &mod[0], &z0[0], &nrm[0, 0])
    k = P.k
    if f_start is not None:
        fs = np.ascontiguousarray(f_start, dtype=float).reshape(3 * c)
        for i in range(3 * c):
            fst[i] = fs[i] / P.scale
        if not project(&P, fst, y0):
            started = ipm_start(&P, y0, x, z) == 0
    cold = not started
    if not started:
        for l in range(k):
            y0[l] = 0.0
        if ipm_start(&P, y0, x, z):
            return -3, 0, True, None, None, None, None
    xs = np.array([x[l] for l in range(k + 1)])
    zs = np.array([z[i] for i in range(3 * c)]).reshape(c, 3)
    st = ipm(&P, x, z, &it, tol)
    return (st, it, cold, xs, zs, np.array([x[l] for l in range(k + 1)]),
            np.array([z[i] for i in range(3 * c)]).reshape(c, 3))


def interior_point_newton(const double[:, ::1] p, const long[::1] mod, const double[::1] z0,
                          const double[:, ::1] nrm, f_start=None, int iters=30):
    """Route 10 of :data:`HOW` on one problem (:func:`ipm_newton`, for the tests): the IPM from
    ``f_start`` (c × 3, unscaled; None: the solver's forces), then Newton.  Returns (1 and the
    certified μ and witness forces (c, 3, unscaled), or 0 and the IPM's attained bound and its
    forces (μ inf and None without a start))."""
    cdef Prob P
    cdef int c = p.shape[0], i, l, ok
    cdef double fst[CMAX * 3]
    cdef double y[KMAX]
    cdef double yb[KMAX]
    cdef double fw[CMAX * 3]
    cdef double m = INFINITY, mb = INFINITY, reached
    cdef char act[CMAX]
    cdef char apex[CMAX]
    if (c > CMAX or 3 * c + 3 - NEQ < 1 or p.shape[1] != 3 or mod.shape[0] != c
            or z0.shape[0] != 3 * c + 3 or nrm.shape[0] != c or nrm.shape[1] != 3):
        raise ValueError("interior_point_newton: 1..8 stance feet (c, 3), a module each, z0 (3c + 3)")
    setup(&P, c, &p[0, 0], &mod[0], &z0[0], &nrm[0, 0])
    if f_start is not None:
        fs = np.ascontiguousarray(f_start, dtype=float).reshape(3 * c)
        for i in range(3 * c):
            fst[i] = fs[i] / P.scale
    ok = ipm_newton(&P, fst if f_start is not None else NULL, iters, y, &m, act, apex, yb, &mb,
                    &reached)
    if not ok:
        if not isfinite(mb):
            return 0, mb, None
        m = mb
        for l in range(P.k):
            y[l] = yb[l]
    forces(&P, y, fw)
    return ok, m, np.array([fw[i] * P.scale for i in range(3 * c)]).reshape(c, 3)


def newton_from(const double[:, ::1] p, const long[::1] mod, const double[::1] z0,
                const double[:, ::1] nrm, f_start, double mu_start, double near=1e-3,
                int iters=30):
    """:func:`newton` on one problem from the forces ``f_start`` (c × 3, unscaled) and
    ``mu_start``, the kinds of feet by the rule ``near`` (for the tests and measurements).
    Returns (newton's code: 1 certified, else ≤ 0, μ, the point's forces (c, 3, unscaled))."""
    cdef Prob P
    cdef int c = p.shape[0], i, r
    cdef double fst[CMAX * 3]
    cdef double y[KMAX]
    cdef double fw[CMAX * 3]
    cdef double m = INFINITY
    cdef char act[CMAX]
    cdef char apex[CMAX]
    if (c > CMAX or 3 * c + 3 - NEQ < 1 or p.shape[1] != 3 or mod.shape[0] != c
            or z0.shape[0] != 3 * c + 3 or nrm.shape[0] != c or nrm.shape[1] != 3):
        raise ValueError("newton_from: 1..8 stance feet (c, 3), a module each, z0 (3c + 3)")
    setup(&P, c, &p[0, 0], &mod[0], &z0[0], &nrm[0, 0])
    fs = np.ascontiguousarray(f_start, dtype=float).reshape(3 * c)
    for i in range(3 * c):
        fst[i] = fs[i] / P.scale
    r = newton(&P, fst, mu_start, act, apex, False, near, iters, y, &m)
    forces(&P, y, fw)
    return r, m, np.array([fw[i] * P.scale for i in range(3 * c)]).reshape(c, 3)


def set_warm_giveup(int steps, double res):
    """The early give-up of a warm Newton try (GIVEUP_IT steps, GIVEUP_RES; a large ``steps``:
    none); returns the previous setting (for the tests)."""
    global GIVEUP_IT, GIVEUP_RES
    old = (GIVEUP_IT, GIVEUP_RES)
    GIVEUP_IT = steps
    GIVEUP_RES = res
    return old


def set_geometry_cache(bint on):
    """Whether :func:`mu_sequence` keeps each module's part of the null space from sample to
    sample while its stance feet stay where they are (:class:`ModGeo`; default on); returns the
    previous setting (for the tests)."""
    global GEO_CACHE
    old = GEO_CACHE
    GEO_CACHE = on
    return old


def set_ipm(bint on, int maxit=-1):
    """Whether :func:`mu_sequence` tries the interior-point method before Dinkelbach (route 10 of
    :data:`HOW`; default on) and, if ``maxit`` ≥ 0, its iteration limit (default 60); returns
    the previous setting (for the tests and the benchmark)."""
    global IPM_ON, IPM_MAXIT
    old = IPM_ON
    IPM_ON = on
    if maxit >= 0:
        IPM_MAXIT = maxit
    return old


def ipm_options():
    """The interior-point method's settings as compiled (its NumPy twin's ``feasibility.IPM_*``
    must be the same: ``tests/test_mu_ipm.py``)."""
    return {"IPM_REL": IPM_REL, "IPM_LIFT": IPM_LIFT, "IPM_GAMMA": IPM_GAMMA,
            "IPM_SWITCH": IPM_SWITCH, "IPM_SWITCH2": IPM_SWITCH2, "IPM_SWITCH3": IPM_SWITCH3,
            "IPM_MAXIT": IPM_MAXIT}


def ipm_iterations():
    """IPM iterations done so far by this process (statistics, for the benchmark)."""
    return N_IPM


def geometry_reuse():
    """(modules whose QR and internal forces :func:`mu_sequence` kept from the sample before,
    modules made anew) so far by this process (statistics, for the tests and the benchmark)."""
    return N_GEO_HIT, N_GEO_MISS


def iterations():
    """(Newton iterations, barrier Newton steps, Dinkelbach steps) done so far by this process
    (statistics, for the benchmark)."""
    return N_ITER, N_BARRIER, N_OUT


def support_margin(const double[:, :] point, const double[:, :, :] feet,
                   const unsigned char[:, :] mask):
    """:func:`octopod.feasibility.support_margin` compiled (the NumPy version is the tested
    reference): the signed horizontal distance (n,) from point (n, ≥ 2; x, y) to the boundary of
    the convex hull of the feet (n, L, ≥ 2) selected by mask (n, L), positive inside; with no
    area minus the distance to the point or segment; −inf with no foot; NaN for a point that is
    not finite.  The same edge rule: an ordered pair (a, b) is a counter-clockwise hull edge when
    no selected foot lies to its right (beyond 1e-12 (1 + max |x|, |y| of the feet))."""
    cdef Py_ssize_t n = feet.shape[0], s
    cdef int L = feet.shape[1], a, b, w
    out_np = np.empty(n)
    cdef double[::1] out = out_np
    cdef double eps, ex, ey, ln, lm, cr, cx, cy, wx, wy, side, t, dx, dy, dist, d, nearest
    cdef bint area, inside, edge, anyf
    with nogil:
        for s in range(n):
            cx = point[s, 0]
            cy = point[s, 1]
            eps = 0.0
            for a in range(L):
                if fabs(feet[s, a, 0]) > eps:
                    eps = fabs(feet[s, a, 0])
                if fabs(feet[s, a, 1]) > eps:
                    eps = fabs(feet[s, a, 1])
            eps = 1e-12 * (1.0 + eps)
            area = False
            inside = True
            d = INFINITY
            nearest = INFINITY
            anyf = False
            for a in range(L):
                if not mask[s, a]:
                    continue
                anyf = True
                dx = feet[s, a, 0] - cx
                dy = feet[s, a, 1] - cy
                if sqrt(dx * dx + dy * dy) < nearest:
                    nearest = sqrt(dx * dx + dy * dy)
                for b in range(L):
                    if not mask[s, b] or b == a:
                        continue
                    ex = feet[s, b, 0] - feet[s, a, 0]
                    ey = feet[s, b, 1] - feet[s, a, 1]
                    ln = sqrt(ex * ex + ey * ey)
                    if not ln > 1e-12:
                        continue
                    lm = eps * (ln if ln > 1.0 else 1.0)
                    edge = True
                    for w in range(L):
                        if mask[s, w]:
                            cr = ex * (feet[s, w, 1] - feet[s, a, 1]) - ey * (
                                feet[s, w, 0] - feet[s, a, 0])
                            if cr < -lm:
                                edge = False
                                break
                    if not edge:
                        continue
                    if not area:
                        for w in range(L):
                            if mask[s, w]:
                                cr = ex * (feet[s, w, 1] - feet[s, a, 1]) - ey * (
                                    feet[s, w, 0] - feet[s, a, 0])
                                if cr > lm:
                                    area = True
                                    break
                    wx = cx - feet[s, a, 0]
                    wy = cy - feet[s, a, 1]
                    side = (ex * wy - ey * wx) / ln
                    if not side >= 0.0:
                        inside = False
                    t = (ex * wx + ey * wy) / (ln * ln)
                    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                    dist = sqrt((wx - t * ex) ** 2 + (wy - t * ey) ** 2)
                    if dist < d:
                        d = dist
            if not (isfinite(cx) and isfinite(cy)):
                out[s] = NAN if anyf else -INFINITY
            elif area:
                out[s] = d if inside else -d
            else:
                out[s] = -(d if d < nearest else nearest)
    return out_np


def contact_columns(const double[:, :, ::1] feet, const double[:, :, :, ::1] grf,
                    const double[:, :, ::1] normals, const unsigned char[:, ::1] contact,
                    const long[::1] module_of_leg, const double[:, ::1] joint,
                    const double[:, :, ::1] f12, double mu, double unloaded):
    """The per-foot and centre-of-pressure parts of
    :func:`octopod.feasibility.feasibility_columns` in one pass (its NumPy code is the tested
    reference): feet (n, L, 3), grf (n, L, 3, 2) the world foot forces (static [..., 0],
    dynamic [..., 1]), normals (n, L, 3), contact (n, L), module_of_leg (L,) 0 or 1, joint
    (n, 3), f12 (n, 3, 2).  Returns

    - friction use (n, L, 2) = :func:`~octopod.feasibility.friction_use` per mode;
    - normal forces (n, L, 2): f·n̂, 0 where ‖f‖ < ``unloaded``, NaN in swing;
    - centres of pressure (n, 4, 2) (:func:`~octopod.feasibility.centre_of_pressure` on the
      plane at the stance feet's mean height): the static forces on all stance feet, on each
      module's with the joint force (module 1 receives −F_12, module 2 +F_12), the dynamic
      forces on all stance feet."""
    cdef Py_ssize_t n = feet.shape[0], s
    cdef int L = feet.shape[1], i, j, r, g, md
    if grf.shape[3] != 2 or f12.shape[2] != 2:
        raise ValueError("contact_columns: both modes (static, dynamic)")
    if (feet.shape[2] != 3 or grf.shape[0] != n or grf.shape[1] != L or grf.shape[2] != 3
            or normals.shape[0] != n or normals.shape[1] != L or normals.shape[2] != 3
            or contact.shape[0] != n or contact.shape[1] != L or joint.shape[0] != n
            or joint.shape[1] != 3 or f12.shape[0] != n or f12.shape[1] != 3):
        raise ValueError("contact_columns: feet, forces, normals (n, L, 3), contact (n, L), "
                         "joint (n, 3), f12 (n, 3, 2)")
    if module_of_leg.shape[0] != L or (L and (np.min(module_of_leg) < 0
                                              or np.max(module_of_leg) > 1)):
        raise ValueError("contact_columns: a module, 0 or 1, for every leg")
    use_np = np.empty((n, L, 2))
    fn_np = np.empty((n, L, 2))
    cop_np = np.empty((n, 4, 2))
    cdef double[:, :, ::1] use = use_np
    cdef double[:, :, ::1] fno = fn_np
    cdef double[:, :, ::1] cop = cop_np
    cdef double nn, u0, u1, u2, f0, f1, f2, fn, t0, t1, t2, h, cnt, sgn
    cdef double F[4][3]
    cdef double Mo[4][3]
    with nogil:
        for s in range(n):
            h = 0.0
            cnt = 0.0
            for g in range(4):
                for r in range(3):
                    F[g][r] = 0.0
                    Mo[g][r] = 0.0
            for i in range(L):
                nn = sqrt(normals[s, i, 0] ** 2 + normals[s, i, 1] ** 2 + normals[s, i, 2] ** 2)
                u0 = normals[s, i, 0] / nn
                u1 = normals[s, i, 1] / nn
                u2 = normals[s, i, 2] / nn
                for j in range(2):
                    f0 = grf[s, i, 0, j]
                    f1 = grf[s, i, 1, j]
                    f2 = grf[s, i, 2, j]
                    if not contact[s, i]:
                        use[s, i, j] = NAN
                        fno[s, i, j] = NAN
                        continue
                    fn = f0 * u0 + f1 * u1 + f2 * u2
                    if sqrt(f0 * f0 + f1 * f1 + f2 * f2) < unloaded:
                        use[s, i, j] = 0.0
                        fno[s, i, j] = 0.0
                        continue
                    t0 = f0 - fn * u0
                    t1 = f1 - fn * u1
                    t2 = f2 - fn * u2
                    use[s, i, j] = sqrt(t0 * t0 + t1 * t1 + t2 * t2) / (mu * fn)
                    fno[s, i, j] = fn
                if not contact[s, i]:
                    continue
                h += feet[s, i, 2]
                cnt += 1.0
                md = 1 + module_of_leg[i]
                # static forces: all stance feet (0) and the foot's module (1, 2); dynamic (3)
                for g in range(4):
                    if g == 1 or g == 2:
                        if g != md:
                            continue
                    j = 1 if g == 3 else 0
                    f0 = grf[s, i, 0, j]
                    f1 = grf[s, i, 1, j]
                    f2 = grf[s, i, 2, j]
                    F[g][0] += f0
                    F[g][1] += f1
                    F[g][2] += f2
                    Mo[g][0] += feet[s, i, 1] * f2 - feet[s, i, 2] * f1
                    Mo[g][1] += feet[s, i, 2] * f0 - feet[s, i, 0] * f2
                    Mo[g][2] += feet[s, i, 0] * f1 - feet[s, i, 1] * f0
            h = h / (cnt if cnt > 1.0 else 1.0)
            for g in range(1, 3):
                sgn = -1.0 if g == 1 else 1.0
                f0 = sgn * f12[s, 0, 0]
                f1 = sgn * f12[s, 1, 0]
                f2 = sgn * f12[s, 2, 0]
                F[g][0] += f0
                F[g][1] += f1
                F[g][2] += f2
                Mo[g][0] += joint[s, 1] * f2 - joint[s, 2] * f1
                Mo[g][1] += joint[s, 2] * f0 - joint[s, 0] * f2
                Mo[g][2] += joint[s, 0] * f1 - joint[s, 1] * f0
            for g in range(4):
                cop[s, g, 0] = (h * F[g][0] - Mo[g][1]) / F[g][2]
                cop[s, g, 1] = (Mo[g][0] + h * F[g][1]) / F[g][2]
    return use_np, fn_np, cop_np
