# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""Compiled per-sample kernel of the joint kinematics (issue 12): :func:`leg_jets`.

The same mathematics as :func:`octopod.kinematics._ik` on jets fed by
:func:`octopod.kinematics.module_jets` (their NumPy code is the tested reference twin,
``leg_jets(..., kernel="numpy")``): the closed-form inverse kinematics of ``kinematics.md``
steps 1-5 with exact first and second time derivatives (``kinematics.md``, "Velocity and
acceleration": never finite differences), done sample by sample in one compiled loop.

Every quantity is a jet ``{v, d, dd}`` on the stack (value and first and second time derivative),
carried through the same Taylor rules as :class:`octopod.jet.Jet` -- the product rule to second
order, the quotient rule, and the chain rule ``g(a)`` = (g, g' a', g' a'' + g'' a'²) for sin, cos,
sqrt, asin, acos, and the two-argument atan2 -- in the same order of operations, so the two
agree to round-off.

The structure is used rather than translated: per sample the orientation R = Rx(ψ) Ry(θ) Rz(φ)
of each module and its two derivatives are formed once, written out as its nine products of
sines and cosines (no 3 × 3 jet products), and shared by the module's legs; each leg is then
independent (steps 1-5 from its foot and its module's jets); sine and cosine of one angle come
from one ``sincos`` (the compiler pairs them).  The kernel only computes: the reach margins and
the singularity measures are returned and :mod:`octopod.kinematics` raises its errors from them
with the NumPy path's own checks (same exceptions, messages, sample and leg).  It also reports, per
angle, whether any step between consecutive samples reaches π -- where ``np.unwrap`` would change
the history; elsewhere unwrapping is the identity (``kinematics._unwrap_flagged``).
"""

from libc.math cimport sqrt, sin, cos, atan2, asin, acos, fabs, M_PI, NAN

cdef enum:
    MMAX = 8        # modules (the robot has 2)
    NGEO = 13       # per-leg geometry columns: see GEO


#: the per-leg geometry columns the kernel takes, in this order (``kinematics._kin_geometry``)
GEO = ("dx", "dy", "dz", "d3", "d4", "d5", "d7", "d10", "d13", "d14", "d18", "d20", "d22")
#: the modules a call can have at most
MAX_MODULES = MMAX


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


cdef inline Jt jasin(Jt a) noexcept nogil:
    cdef double w = 1.0 - a.v * a.v
    cdef double r = 1.0 / sqrt(w)
    return chain(a, asin(a.v), r, a.v * r / w)


cdef inline Jt jacos(Jt a) noexcept nogil:
    cdef double w = 1.0 - a.v * a.v
    cdef double r = 1.0 / sqrt(w)
    return chain(a, acos(a.v), -r, -a.v * r / w)


cdef inline Jt jatan2(Jt y, Jt x) noexcept nogil:
    cdef double r2 = x.v * x.v + y.v * y.v
    cdef double num = x.v * y.d - y.v * x.d
    cdef double num_d = x.v * y.dd - y.v * x.dd
    cdef double r2_d = 2.0 * (x.v * x.d + y.v * y.d)
    return mk(atan2(y.v, x.v), num / r2, (num_d * r2 - num * r2_d) / (r2 * r2))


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


def leg_jets(const double[:, :, ::1] P, const double[:, :, ::1] Pd,
             const double[:, :, ::1] Pdd, const double[:, :, ::1] F,
             const double[:, :, ::1] Fd, const double[:, :, ::1] Fdd,
             const int[::1] module_of_leg, const double[:, ::1] geo, int knee21, int knee9,
             double[:, :, :, ::1] A, double[:, :, :, :, ::1] R, double[:, :, ::1] margins,
             double[:, :, ::1] extras, unsigned char[::1] wraps):
    """The joint kinematics of a chunk, sample by sample, leg by leg.

    P, Pd, Pdd (n, M, 6): module poses (x, y, z, ψ, θ, φ) and their first and second time
    derivatives; F, Fd, Fdd (n, L, 3) the feet and theirs; module_of_leg (L,); geo (L, 13) the
    columns :data:`GEO`; knee21, knee9 the branches (±1).  Fills A (9, 3, n, L): per angle of
    ``kinematics.ANGLES`` its value, rate and acceleration; R (3, n, M, 3, 3): the module
    orientations' value, rate, acceleration; margins (3, n, L): yaw, chain19-21, chain6-9;
    extras (3, n, L): sin θ21, sin θ9, the yaw cosine; wraps (9,): 1 where some step of that
    angle between consecutive samples is not below π (or not a number), else 0."""
    cdef Py_ssize_t n = P.shape[0], s
    cdef int M = P.shape[1], L = F.shape[1], l, m, i, k
    cdef Jt Rm[MMAX * 9]
    cdef Jt pc[3]
    cdef Jt w[3]
    cdef Jt q[9]
    cdef Jt* Rl
    cdef Jt ux, uy, uz, rho, q2, s2, c2, x2, a, b, c21, q21, s21, c21j, q19, s19, c19, beta
    cdef Jt sb, cb, a2, b2, c9, q9, s9, c9j, q6, q12, m00, m01, m02, m12, m22, c16
    cdef Jt A00, A01, A02, A10, A11, A20, A21, zero
    cdef double e, r, r2, d3, d4, d7, d10, d13, d14, d18, d20, sg, ratio
    if M > MMAX:
        raise ValueError(f"at most {MMAX} modules")
    if (Pd.shape[0] != n or Pdd.shape[0] != n or F.shape[0] != n or Fd.shape[0] != n
            or Fdd.shape[0] != n or A.shape[2] != n or R.shape[1] != n
            or margins.shape[1] != n or extras.shape[1] != n):
        raise ValueError("every array must have the same number of samples")
    if (module_of_leg.shape[0] != L or geo.shape[0] != L or geo.shape[1] != NGEO
            or A.shape[0] != 9 or A.shape[1] != 3 or A.shape[3] != L or R.shape[2] != M
            or margins.shape[2] != L or extras.shape[2] != L or wraps.shape[0] != 9):
        raise ValueError("array shapes do not match")
    for l in range(L):
        if module_of_leg[l] < 0 or module_of_leg[l] >= M:
            raise ValueError("module_of_leg out of range")
    zero = mk(0.0, 0.0, 0.0)
    for k in range(9):
        wraps[k] = 0
    with nogil:
        for s in range(n):
            for m in range(M):
                module_frame(&P[s, m, 0], &Pd[s, m, 0], &Pdd[s, m, 0], &Rm[9 * m])
                for i in range(9):
                    R[0, s, m, i // 3, i % 3] = Rm[9 * m + i].v
                    R[1, s, m, i // 3, i % 3] = Rm[9 * m + i].d
                    R[2, s, m, i // 3, i % 3] = Rm[9 * m + i].dd
            for l in range(L):
                m = module_of_leg[l]
                Rl = &Rm[9 * m]
                d3, d4, d7, d10 = geo[l, 3], geo[l, 4], geo[l, 6], geo[l, 7]
                d13, d14, d18, d20 = geo[l, 8], geo[l, 9], geo[l, 10], geo[l, 11]
                # step 1: u = Rcᵀ (foot − pc) − hip
                for i in range(3):
                    w[i] = sub(mk(F[s, l, i], Fd[s, l, i], Fdd[s, l, i]),
                               mk(P[s, m, i], Pd[s, m, i], Pdd[s, m, i]))
                ux = addc(dot3(Rl[0], Rl[3], Rl[6], w[0], w[1], w[2]), -geo[l, 0])
                uy = addc(dot3(Rl[1], Rl[4], Rl[7], w[0], w[1], w[2]), -geo[l, 1])
                uz = addc(dot3(Rl[2], Rl[5], Rl[8], w[0], w[1], w[2]), -geo[l, 2])
                e = geo[l, 5] - geo[l, 12]
                rho = jsqrt(add(mul(ux, ux), mul(uy, uy)))
                margins[0, s, l] = rho.v - fabs(e)
                # step 2: θ2, the branch with the foot ahead (x2 > 0)
                q2 = sub(jatan2(uy, ux), jasin(cdiv(e, rho)))
                sincos_jet(q2, &s2, &c2)
                x2 = add(mul(c2, ux), mul(s2, uy))
                # step 3: two-link arm joint 19 -> joint 21 -> foot in the leg plane
                a = addc(x2, -d4)
                b = addc(addc(neg(uz), d3), -d18)
                r = sqrt(a.v * a.v + b.v * b.v)
                margins[1, s, l] = nmin(d20 + d14 - r, r - fabs(d20 - d14))
                c21 = divc(addc(addc(add(mul(a, a), mul(b, b)), -(d20 * d20)), -(d14 * d14)),
                           2.0 * d20 * d14)
                q21 = scale(jacos(c21), knee21)
                sincos_jet(q21, &s21, &c21j)
                q19 = sub(jatan2(b, a), jatan2(scale(s21, d14), addc(scale(c21j, d14), d20)))
                beta = add(q19, q21)
                # step 4: joint 12 = joint 21 − d13 (cos β, sin β); chain 6 -> 9 -> 12
                sincos_jet(q19, &s19, &c19)
                sincos_jet(beta, &sb, &cb)
                a2 = sub(scale(c19, d20), scale(cb, d13))
                b2 = sub(addc(scale(s19, d20), d18), scale(sb, d13))
                r2 = sqrt(a2.v * a2.v + b2.v * b2.v)
                margins[2, s, l] = nmin(d7 + d10 - r2, r2 - fabs(d7 - d10))
                c9 = divc(addc(addc(add(mul(a2, a2), mul(b2, b2)), -(d7 * d7)), -(d10 * d10)),
                          2.0 * d7 * d10)
                q9 = scale(jacos(c9), knee9)
                sincos_jet(q9, &s9, &c9j)
                q6 = sub(jatan2(b2, a2), jatan2(scale(s9, d10), addc(scale(c9j, d10), d7)))
                q12 = sub(sub(beta, q6), q9)
                # step 5: Rx(θ15) Ry(θ16) Rz(θ17) = (Rc Rz(θ2) Ry(β))ᵀ, branch |θ15| < π/2;
                # M_ij = A[:, i] · Rc[j, :] with A = Rz(θ2) Ry(β)
                A00, A01, A02 = mul(c2, cb), mul(s2, cb), neg(sb)
                A10, A11 = neg(s2), c2
                A20, A21 = mul(c2, sb), mul(s2, sb)
                m00 = dot3(A00, A01, A02, Rl[0], Rl[1], Rl[2])
                m01 = dot3(A00, A01, A02, Rl[3], Rl[4], Rl[5])
                m02 = dot3(A00, A01, A02, Rl[6], Rl[7], Rl[8])
                m12 = dot3(A10, A11, zero, Rl[6], Rl[7], Rl[8])
                m22 = dot3(A20, A21, cb, Rl[6], Rl[7], Rl[8])
                sg = 1.0 if m22.v >= 0.0 else -1.0
                c16 = scale(jsqrt(add(mul(m12, m12), mul(m22, m22))), sg)
                q[0] = q2
                q[1] = q6
                q[2] = q9
                q[3] = q12
                q[4] = jatan2(scale(neg(m12), sg), scale(m22, sg))
                q[5] = jatan2(m02, c16)
                q[6] = jatan2(scale(neg(m01), sg), scale(m00, sg))
                q[7] = q19
                q[8] = q21
                for k in range(9):
                    A[k, 0, s, l] = q[k].v
                    A[k, 1, s, l] = q[k].d
                    A[k, 2, s, l] = q[k].dd
                    if s > 0 and not fabs(q[k].v - A[k, 0, s - 1, l]) < M_PI:
                        wraps[k] = 1
                extras[0, s, l] = s21.v
                extras[1, s, l] = sin(q9.v)
                ratio = e / rho.v
                extras[2, s, l] = sqrt(nmax(0.0, 1.0 - ratio * ratio))
