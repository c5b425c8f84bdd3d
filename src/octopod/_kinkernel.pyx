# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""Compiled per-sample kernel of the joint kinematics (issue 12): :func:`leg_jets`.

The same mathematics as :func:`octopod.kinematics._ik` on jets fed by
:func:`octopod.kinematics.module_jets` (their NumPy code is the tested reference twin,
``leg_jets(..., kernel="numpy")``): the closed-form inverse kinematics of ``kinematics.md``
steps 1-5 with exact first and second time derivatives (``kinematics.md``, "Velocity and
acceleration": never finite differences), in one compiled pass over a chunk of samples.

Every quantity is a jet ``{v, d, dd}`` (value and first and second time derivative), carried
through the same Taylor rules as :class:`octopod.jet.Jet` -- the product rule to second order,
the quotient rule, and the chain rule ``g(a)`` = (g, g' a', g' a'' + g'' a'²) for sqrt, asin,
acos, sin, cos and the two-argument atan2 -- so the two agree to round-off (the tests:
``tests/test_kinkernel.py``).

The structure is used rather than translated.  Per sample the orientation R = Rx(ψ) Ry(θ) Rz(φ)
of each module and its two derivatives are formed once, written out as its nine products of
sines and cosines (no 3 × 3 jet products), and shared by the module's legs.  The legs are then
independent, and each is solved for a block of B samples at a time, step after step of
``kinematics.md``: every step is one loop over the block of plain arithmetic on jets kept in
rows of B (the compiler vectorizes these loops: two samples per instruction), and the
transcendental values a step needs (atan2, asin, acos) come from a separate loop of libm calls
between two steps, so that no call breaks a vectorized loop or spills its registers.  The sines
and cosines of the angles the later steps use are not libm calls but the closed form's own
algebra, exact jets all the same: θ21 = k acos c21 has cos θ21 = c21 and sin θ21 = k √(1 − c21²)
(θ9 likewise); θ2 = α − γ with cos α = u_x/ρ, sin α = u_y/ρ, sin γ = (d5 − d22)/ρ; θ19 is the
difference of the angles of (a, b) and (X, Y) = (d20 + d14 cos θ21, d14 sin θ21), which have the
same length, so cos θ19 = (a X + b Y)/(a² + b²) and sin θ19 = (b X − a Y)/(a² + b²); β = θ19 + θ21
by the sum formulas.  (That leaves 8 atan2, 1 asin and 2 acos per leg and sample.)
``-fno-math-errno`` (setup.py) only lets sqrt be an instruction in those loops; no result
changes.

The kernel only computes: the reach margins and the singularity measures are returned and
:mod:`octopod.kinematics` raises its errors from them with the NumPy path's own checks (same
exceptions, messages, sample and leg).  It also reports, per angle, whether any step between
consecutive samples is not below π -- where ``np.unwrap`` would change the history; elsewhere
unwrapping is the identity (``kinematics._unwrap_flagged``).
"""

from libc.math cimport sqrt, sin, cos, atan2, asin, acos, fabs, M_PI

cdef enum:
    NGEO = 13       # per-leg geometry columns: see GEO


#: the per-leg geometry columns the kernel takes, in this order (``kinematics._kin_geometry``)
GEO = ("dx", "dy", "dz", "d3", "d4", "d5", "d7", "d10", "d13", "d14", "d18", "d20", "d22")


cdef struct Jt:
    double v
    double d
    double dd


# --- Taylor arithmetic, as octopod.jet ---------------------------------------------------------
cdef inline Jt mk(double v, double d, double dd) noexcept nogil:
    cdef Jt r
    r.v = v
    r.d = d
    r.dd = dd
    return r


cdef inline Jt add(Jt a, Jt b) noexcept nogil:
    return mk(a.v + b.v, a.d + b.d, a.dd + b.dd)


cdef inline Jt sub(Jt a, Jt b) noexcept nogil:
    return mk(a.v - b.v, a.d - b.d, a.dd - b.dd)


cdef inline Jt addc(Jt a, double c) noexcept nogil:
    """a + c for a constant c."""
    return mk(a.v + c, a.d, a.dd)


cdef inline Jt neg(Jt a) noexcept nogil:
    return mk(-a.v, -a.d, -a.dd)


cdef inline Jt mul(Jt a, Jt b) noexcept nogil:
    return mk(a.v * b.v, a.d * b.v + a.v * b.d, a.dd * b.v + 2.0 * a.d * b.d + a.v * b.dd)


cdef inline Jt scale(Jt a, double c) noexcept nogil:
    return mk(a.v * c, a.d * c, a.dd * c)


cdef inline Jt divc(Jt a, double c) noexcept nogil:
    return mk(a.v / c, a.d / c, a.dd / c)


cdef inline Jt cdiv(double c, Jt b) noexcept nogil:
    """c / b for a constant c (the quotient rule with c' = c'' = 0)."""
    cdef double f = c / b.v
    cdef double fd = (0.0 - f * b.d) / b.v
    cdef double fdd = (0.0 - 2.0 * fd * b.d - f * b.dd) / b.v
    return mk(f, fd, fdd)


cdef inline Jt div(Jt a, Jt b) noexcept nogil:
    """a / b (the quotient rule to second order)."""
    cdef double f = a.v / b.v
    cdef double fd = (a.d - f * b.d) / b.v
    cdef double fdd = (a.dd - 2.0 * fd * b.d - f * b.dd) / b.v
    return mk(f, fd, fdd)


cdef inline Jt chain(Jt a, double f, double f1, double f2) noexcept nogil:
    """g(a) from g, g', g'' at a.v."""
    return mk(f, f1 * a.d, f1 * a.dd + f2 * a.d * a.d)


cdef inline void sincos_jet(Jt a, Jt* s, Jt* c) noexcept nogil:
    """sin(a) and cos(a) from one sine and one cosine of a.v."""
    cdef double sv = sin(a.v), cv = cos(a.v)
    s[0] = chain(a, sv, cv, -sv)
    c[0] = chain(a, cv, -sv, -cv)


cdef inline Jt jsqrt(Jt a) noexcept nogil:
    cdef double s = sqrt(a.v)
    return chain(a, s, 0.5 / s, -0.25 / (s * a.v))


cdef inline Jt jasin(Jt a, double f) noexcept nogil:
    """asin(a), its value f = asin(a.v) given (computed apart, in a loop of libm calls)."""
    cdef double w = 1.0 - a.v * a.v
    cdef double r = 1.0 / sqrt(w)
    return chain(a, f, r, a.v * r / w)


cdef inline Jt jacos(Jt a, double f) noexcept nogil:
    """acos(a), its value f = acos(a.v) given."""
    cdef double w = 1.0 - a.v * a.v
    cdef double r = 1.0 / sqrt(w)
    return chain(a, f, -r, -a.v * r / w)


cdef inline Jt jatan2(Jt y, Jt x, double f) noexcept nogil:
    """atan2(y, x), its value f = atan2(y.v, x.v) given."""
    cdef double r2 = x.v * x.v + y.v * y.v
    cdef double num = x.v * y.d - y.v * x.d
    cdef double num_d = x.v * y.dd - y.v * x.dd
    cdef double r2_d = 2.0 * (x.v * x.d + y.v * y.d)
    return mk(f, num / r2, (num_d * r2 - num * r2_d) / (r2 * r2))


cdef inline Jt dot3(Jt a0, Jt a1, Jt a2, Jt b0, Jt b1, Jt b2) noexcept nogil:
    return add(add(mul(a0, b0), mul(a1, b1)), mul(a2, b2))


cdef inline double nmin(double a, double b) noexcept nogil:
    """np.minimum: NaN if either is."""
    return a if (a <= b or a != a) else b


cdef inline double nmax(double a, double b) noexcept nogil:
    """np.maximum: NaN if either is."""
    return a if (a >= b or a != a) else b


# --- the kernel ----------------------------------------------------------------------------------
cdef inline void module_frame(const double* P, const double* Pd, const double* Pdd,
                              Jt* R) noexcept nogil:
    """R = Rx(ψ) Ry(θ) Rz(φ) (robot.md, thesis eq. 2.8) of the pose row (x, y, z, ψ, θ, φ) and
    its rates, as nine jets in row-major order."""
    cdef Jt sx, cx, sy, cy, sz, cz, sxsy, cxsy
    sincos_jet(mk(P[3], Pd[3], Pdd[3]), &sx, &cx)
    sincos_jet(mk(P[4], Pd[4], Pdd[4]), &sy, &cy)
    sincos_jet(mk(P[5], Pd[5], Pdd[5]), &sz, &cz)
    sxsy = mul(sx, sy)
    cxsy = mul(cx, sy)
    R[0] = mul(cy, cz)
    R[1] = neg(mul(cy, sz))
    R[2] = sy
    R[3] = add(mul(sxsy, cz), mul(cx, sz))
    R[4] = add(neg(mul(sxsy, sz)), mul(cx, cz))
    R[5] = neg(mul(sx, cy))
    R[6] = add(neg(mul(cxsy, cz)), mul(sx, sz))
    R[7] = add(mul(cxsy, sz), mul(sx, cz))
    R[8] = mul(cx, cy)


# the per-leg scratch of a block of samples: jets (3 rows of B) and plain values (1 row of B)
cdef enum:
    B = 16          # samples per block
    UX = 0
    UY = 1
    UZ = 2
    TQ = 3          # (d5 − d22) / ρ
    Q2 = 4
    S2 = 5
    C2 = 6
    AA = 7          # the leg-plane arm 19 -> 21 -> foot: a, b
    BB = 8
    C21 = 9
    Q21 = 10
    YA = 11         # d14 sin θ21, d20 + d14 cos θ21
    XA = 12
    Q19 = 13
    BETA = 14
    A2 = 15         # the arm 6 -> 9 -> 12: a2, b2
    B2 = 16
    C9 = 17
    Q9 = 18
    Y2 = 19         # d10 sin θ9, d7 + d10 cos θ9
    X2 = 20
    SB = 21
    CB = 22
    M12S = 23       # −m12 s, m22 s, m02, c16, −m01 s, m00 s: the foot angles' atan2 arguments
    M22S = 24
    M02 = 25
    C16 = 26
    M01S = 27
    M00S = 28
    Q6 = 29
    Q12 = 30
    RHO = 31
    S21 = 32
    NJET = 33
    NVAL = 6


cdef inline Jt rget(const double* R, Py_ssize_t sc, Py_ssize_t o) noexcept nogil:
    """Entry o of the rotation jets R (3, n, M, 3, 3), C order: value, rate, acceleration
    (sc = n M 9 apart)."""
    return mk(R[o], R[o + sc], R[o + 2 * sc])


cdef inline Jt elbow_cos(Jt a, Jt b, double l1, double l2, double* margin) noexcept nogil:
    """A two-link arm (lengths l1 then l2) reaching (a, b): the cosine of its elbow angle by the
    law of cosines, (a² + b² − l1² − l2²) / (2 l1 l2), and in ``margin`` its reach margin (the
    distance of |(a, b)| inside [|l1 − l2|, l1 + l2])."""
    cdef double r = sqrt(a.v * a.v + b.v * b.v)
    margin[0] = nmin(l1 + l2 - r, r - fabs(l1 - l2))
    return divc(addc(addc(add(mul(a, a), mul(b, b)), -(l1 * l1)), -(l2 * l2)), 2.0 * l1 * l2)


cdef inline Jt elbow(Jt c, double acos_c, double knee, double l1, double l2, Jt* s, Jt* x,
                     Jt* y) noexcept nogil:
    """The elbow angle θ = knee · acos c of :func:`elbow_cos` (``acos_c``: acos of c.v, by the
    caller's batched libm call); its sine in ``s`` (knee √(1 − c²)) and the far link's end in
    the near link's axes, x = l1 + l2 cos θ, y = l2 sin θ."""
    s[0] = scale(jsqrt(addc(neg(mul(c, c)), 1.0)), knee)
    y[0] = scale(s[0], l2)
    x[0] = addc(scale(c, l2), l1)
    return scale(jacos(c, acos_c), knee)


cdef inline Jt ld(const double* w, int k, int j) noexcept nogil:
    return mk(w[3 * k * B + j], w[(3 * k + 1) * B + j], w[(3 * k + 2) * B + j])


cdef inline void st(double* w, int k, int j, Jt a) noexcept nogil:
    w[3 * k * B + j] = a.v
    w[(3 * k + 1) * B + j] = a.d
    w[(3 * k + 2) * B + j] = a.dd


def leg_jets(const double[:, :, ::1] P, const double[:, :, ::1] Pd,
             const double[:, :, ::1] Pdd, const double[:, :, ::1] F,
             const double[:, :, ::1] Fd, const double[:, :, ::1] Fdd,
             const int[::1] module_of_leg, const double[:, ::1] geo, int knee21, int knee9,
             double[:, :, :, ::1] A, double[:, :, :, :, ::1] R, double[:, :, ::1] margins,
             double[:, :, ::1] extras, unsigned char[::1] wraps, double singular_tol,
             unsigned char[::1] flags):
    """The joint kinematics of a chunk, in blocks of samples, leg by leg.

    P, Pd, Pdd (n, M, 6): module poses (x, y, z, ψ, θ, φ) and their first and second time
    derivatives; F, Fd, Fdd (n, L, 3) the feet and theirs; module_of_leg (L,); geo (L, 13) the
    columns :data:`GEO`; knee21, knee9 the branches (±1).  Fills A (9, 3, n, L): per angle of
    ``kinematics.ANGLES`` its value, rate and acceleration; R (3, n, M, 3, 3): the module
    orientations' value, rate, acceleration; margins (3, n, L): yaw, chain19-21, chain6-9;
    extras (3, n, L): sin θ21, sin θ9, the yaw cosine; wraps (9,): 1 where some step of that
    angle between consecutive samples is not below π (or not a number), else 0; flags (6,): 1
    where some margin of (yaw, chain19-21, chain6-9) is below 0, some |extra| of (sin21, sin9,
    yaw_cos) below singular_tol, else 0 -- whether the checks of :mod:`octopod.kinematics` have
    anything to find."""
    cdef Py_ssize_t n = P.shape[0], s0, s
    cdef int M = P.shape[1], L = F.shape[1], l, m, i, k, j, nb
    cdef Jt Rm[9]
    cdef Jt q[9]
    cdef double W[NJET * 3 * B]
    cdef double T[NVAL * B]
    cdef Jt ux, uy, uz, w0, w1, w2, rho, x2, a, b, c21, s21, q19, s19, c19, sb, cb
    cdef Jt a2, b2, s9, xa, ya, q6, m00, m01, m02, m12, m22, A00, A01, A02, A20, A21
    cdef Jt zero, s2, c2, r6, r7, r8, r2j
    cdef Py_ssize_t o, sc = n * M * 9
    cdef double* R0 = &R[0, 0, 0, 0, 0] if n > 0 else NULL
    cdef double e, d3, d4, d7, d10, d13, d14, d18, d20, sg, ratio
    if (Pd.shape[0] != n or Pdd.shape[0] != n or F.shape[0] != n or Fd.shape[0] != n
            or Fdd.shape[0] != n or A.shape[2] != n or R.shape[1] != n
            or margins.shape[1] != n or extras.shape[1] != n):
        raise ValueError("every array must have the same number of samples")
    if (P.shape[2] != 6 or Pd.shape[1] != M or Pd.shape[2] != 6 or Pdd.shape[1] != M
            or Pdd.shape[2] != 6 or F.shape[2] != 3 or Fd.shape[1] != L or Fd.shape[2] != 3
            or Fdd.shape[1] != L or Fdd.shape[2] != 3
            or module_of_leg.shape[0] != L or geo.shape[0] != L or geo.shape[1] != NGEO
            or A.shape[0] != 9 or A.shape[1] != 3 or A.shape[3] != L
            or R.shape[0] != 3 or R.shape[2] != M or R.shape[3] != 3 or R.shape[4] != 3
            or margins.shape[0] != 3 or margins.shape[2] != L
            or extras.shape[0] != 3 or extras.shape[2] != L
            or wraps.shape[0] != 9 or flags.shape[0] != 6):
        raise ValueError("array shapes do not match")
    for l in range(L):
        if module_of_leg[l] < 0 or module_of_leg[l] >= M:
            raise ValueError("module_of_leg out of range")
    zero = mk(0.0, 0.0, 0.0)
    for k in range(9):
        wraps[k] = 0
    for k in range(6):
        flags[k] = 0
    with nogil:
        s0 = 0
        while s0 < n:
            nb = <int>(n - s0) if n - s0 < B else B
            # the modules' frames, once per sample, shared by their legs (read back from R)
            for s in range(s0, s0 + nb):
                for m in range(M):
                    module_frame(&P[s, m, 0], &Pd[s, m, 0], &Pdd[s, m, 0], Rm)
                    for i in range(9):
                        R[0, s, m, i // 3, i % 3] = Rm[i].v
                        R[1, s, m, i // 3, i % 3] = Rm[i].d
                        R[2, s, m, i // 3, i % 3] = Rm[i].dd
            for l in range(L):
                m = module_of_leg[l]
                d3, d4, d7, d10 = geo[l, 3], geo[l, 4], geo[l, 6], geo[l, 7]
                d13, d14, d18, d20 = geo[l, 8], geo[l, 9], geo[l, 10], geo[l, 11]
                e = geo[l, 5] - geo[l, 12]
                # step 1: u = Rcᵀ (foot − pc) − hip; ρ and the yaw margin
                for j in range(nb):
                    s = s0 + j
                    w0 = sub(mk(F[s, l, 0], Fd[s, l, 0], Fdd[s, l, 0]),
                             mk(P[s, m, 0], Pd[s, m, 0], Pdd[s, m, 0]))
                    w1 = sub(mk(F[s, l, 1], Fd[s, l, 1], Fdd[s, l, 1]),
                             mk(P[s, m, 1], Pd[s, m, 1], Pdd[s, m, 1]))
                    w2 = sub(mk(F[s, l, 2], Fd[s, l, 2], Fdd[s, l, 2]),
                             mk(P[s, m, 2], Pd[s, m, 2], Pdd[s, m, 2]))
                    o = (s * M + m) * 9
                    ux = addc(dot3(rget(R0, sc, o), rget(R0, sc, o + 3), rget(R0, sc, o + 6),
                                   w0, w1, w2), -geo[l, 0])
                    uy = addc(dot3(rget(R0, sc, o + 1), rget(R0, sc, o + 4), rget(R0, sc, o + 7),
                                   w0, w1, w2), -geo[l, 1])
                    uz = addc(dot3(rget(R0, sc, o + 2), rget(R0, sc, o + 5), rget(R0, sc, o + 8),
                                   w0, w1, w2), -geo[l, 2])
                    st(W, UX, j, ux)
                    st(W, UY, j, uy)
                    st(W, UZ, j, uz)
                    rho = jsqrt(add(mul(ux, ux), mul(uy, uy)))
                    margins[0, s, l] = rho.v - fabs(e)
                    ratio = e / rho.v
                    extras[2, s, l] = sqrt(nmax(0.0, 1.0 - ratio * ratio))
                    st(W, TQ, j, cdiv(e, rho))
                    st(W, RHO, j, rho)
                # step 2: θ2, the branch with the foot ahead (x2 > 0)
                for j in range(nb):
                    T[j] = atan2(W[3 * UY * B + j], W[3 * UX * B + j])
                    T[B + j] = asin(W[3 * TQ * B + j])
                # step 3: two-link arm joint 19 -> joint 21 -> foot in the leg plane; with
                # θ2 = α − γ, α = atan2(u_y, u_x), sin γ = (d5 − d22)/ρ: cos θ2 and sin θ2 from
                # cos α = u_x/ρ, sin α = u_y/ρ, cos γ = √(1 − sin²γ) (no libm call)
                for j in range(nb):
                    s = s0 + j
                    ux, uy, rho, a = ld(W, UX, j), ld(W, UY, j), ld(W, RHO, j), ld(W, TQ, j)
                    st(W, Q2, j, sub(jatan2(uy, ux, T[j]), jasin(a, T[B + j])))
                    b = jsqrt(addc(neg(mul(a, a)), 1.0))
                    c2 = div(add(mul(ux, b), mul(uy, a)), rho)
                    s2 = div(sub(mul(uy, b), mul(ux, a)), rho)
                    st(W, S2, j, s2)
                    st(W, C2, j, c2)
                    x2 = add(mul(c2, ux), mul(s2, uy))
                    a = addc(x2, -d4)
                    b = addc(addc(neg(ld(W, UZ, j)), d3), -d18)
                    st(W, AA, j, a)
                    st(W, BB, j, b)
                    st(W, C21, j, elbow_cos(a, b, d20, d14, &margins[1, s, l]))
                for j in range(nb):
                    T[j] = acos(W[3 * C21 * B + j])
                    T[2 * B + j] = atan2(W[3 * BB * B + j], W[3 * AA * B + j])
                # θ21 = k acos c21: cos θ21 = c21, sin θ21 = k √(1 − c21²)
                for j in range(nb):
                    s = s0 + j
                    st(W, Q21, j, elbow(ld(W, C21, j), T[j], knee21, d20, d14, &s21, &xa, &ya))
                    st(W, S21, j, s21)
                    extras[0, s, l] = s21.v
                    st(W, YA, j, ya)
                    st(W, XA, j, xa)
                for j in range(nb):
                    T[3 * B + j] = atan2(W[3 * YA * B + j], W[3 * XA * B + j])
                # step 4: θ19 = atan2(b, a) − atan2(Y, X), with X² + Y² = a² + b²: its cosine
                # and sine (a X + b Y, b X − a Y)/(a² + b²); β = θ19 + θ21 by the sum formulas;
                # joint 12 = joint 21 − d13 (cos β, sin β); chain 6 -> 9 -> 12
                for j in range(nb):
                    s = s0 + j
                    a, b, x2, c21 = ld(W, AA, j), ld(W, BB, j), ld(W, XA, j), ld(W, YA, j)
                    q19 = sub(jatan2(b, a, T[2 * B + j]), jatan2(c21, x2, T[3 * B + j]))
                    st(W, Q19, j, q19)
                    st(W, BETA, j, add(q19, ld(W, Q21, j)))
                    r2j = add(mul(a, a), mul(b, b))
                    c19 = div(add(mul(a, x2), mul(b, c21)), r2j)
                    s19 = div(sub(mul(b, x2), mul(a, c21)), r2j)
                    c21, s21 = ld(W, C21, j), ld(W, S21, j)
                    cb = sub(mul(c19, c21), mul(s19, s21))
                    sb = add(mul(s19, c21), mul(c19, s21))
                    st(W, SB, j, sb)
                    st(W, CB, j, cb)
                    a2 = sub(scale(c19, d20), scale(cb, d13))
                    b2 = sub(addc(scale(s19, d20), d18), scale(sb, d13))
                    st(W, A2, j, a2)
                    st(W, B2, j, b2)
                    st(W, C9, j, elbow_cos(a2, b2, d7, d10, &margins[2, s, l]))
                for j in range(nb):
                    T[j] = acos(W[3 * C9 * B + j])
                    T[4 * B + j] = atan2(W[3 * B2 * B + j], W[3 * A2 * B + j])
                # θ9 = k acos c9: cos θ9 = c9, sin θ9 = k √(1 − c9²)
                for j in range(nb):
                    s = s0 + j
                    st(W, Q9, j, elbow(ld(W, C9, j), T[j], knee9, d7, d10, &s9, &xa, &ya))
                    extras[1, s, l] = s9.v
                    st(W, Y2, j, ya)
                    st(W, X2, j, xa)
                for j in range(nb):
                    T[5 * B + j] = atan2(W[3 * Y2 * B + j], W[3 * X2 * B + j])
                # step 5: Rx(θ15) Ry(θ16) Rz(θ17) = (Rc Rz(θ2) Ry(β))ᵀ, branch |θ15| < π/2;
                # M_ij = A[:, i] · Rc[j, :] with A = Rz(θ2) Ry(β)
                for j in range(nb):
                    s = s0 + j
                    q6 = sub(jatan2(ld(W, B2, j), ld(W, A2, j), T[4 * B + j]),
                             jatan2(ld(W, Y2, j), ld(W, X2, j), T[5 * B + j]))
                    st(W, Q6, j, q6)
                    st(W, Q12, j, sub(sub(ld(W, BETA, j), q6), ld(W, Q9, j)))
                    o = (s * M + m) * 9
                    c2 = ld(W, C2, j)
                    s2 = ld(W, S2, j)
                    cb = ld(W, CB, j)
                    sb = ld(W, SB, j)
                    A00, A01, A02 = mul(c2, cb), mul(s2, cb), neg(sb)
                    A20, A21 = mul(c2, sb), mul(s2, sb)
                    m00 = dot3(A00, A01, A02, rget(R0, sc, o), rget(R0, sc, o + 1),
                               rget(R0, sc, o + 2))
                    m01 = dot3(A00, A01, A02, rget(R0, sc, o + 3), rget(R0, sc, o + 4),
                               rget(R0, sc, o + 5))
                    r6, r7, r8 = rget(R0, sc, o + 6), rget(R0, sc, o + 7), rget(R0, sc, o + 8)
                    m02 = dot3(A00, A01, A02, r6, r7, r8)
                    m12 = dot3(neg(s2), c2, zero, r6, r7, r8)
                    m22 = dot3(A20, A21, cb, r6, r7, r8)
                    sg = 1.0 if m22.v >= 0.0 else -1.0
                    st(W, M12S, j, scale(neg(m12), sg))
                    st(W, M22S, j, scale(m22, sg))
                    st(W, M02, j, m02)
                    st(W, C16, j, scale(jsqrt(add(mul(m12, m12), mul(m22, m22))), sg))
                    st(W, M01S, j, scale(neg(m01), sg))
                    st(W, M00S, j, scale(m00, sg))
                for j in range(nb):
                    T[j] = atan2(W[3 * M12S * B + j], W[3 * M22S * B + j])
                    T[B + j] = atan2(W[3 * M02 * B + j], W[3 * C16 * B + j])
                    T[2 * B + j] = atan2(W[3 * M01S * B + j], W[3 * M00S * B + j])
                for j in range(nb):
                    s = s0 + j
                    q[0] = ld(W, Q2, j)
                    q[1] = ld(W, Q6, j)
                    q[2] = ld(W, Q9, j)
                    q[3] = ld(W, Q12, j)
                    q[4] = jatan2(ld(W, M12S, j), ld(W, M22S, j), T[j])
                    q[5] = jatan2(ld(W, M02, j), ld(W, C16, j), T[B + j])
                    q[6] = jatan2(ld(W, M01S, j), ld(W, M00S, j), T[2 * B + j])
                    q[7] = ld(W, Q19, j)
                    q[8] = ld(W, Q21, j)
                    for k in range(9):
                        A[k, 0, s, l] = q[k].v
                        A[k, 1, s, l] = q[k].d
                        A[k, 2, s, l] = q[k].dd
                        if s > 0 and not fabs(q[k].v - A[k, 0, s - 1, l]) < M_PI:
                            wraps[k] = 1
            s0 += B
        for k in range(3):
            for s in range(n):
                for l in range(L):
                    if margins[k, s, l] < 0.0:
                        flags[k] = 1
                    if fabs(extras[k, s, l]) < singular_tol:
                        flags[3 + k] = 1
