# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""Compiled per-chunk loops of the actuator sizing (issue 12): :func:`modes_chunk` and
:func:`hist_add`, used by :class:`octopod.actuators._Modes` and
:class:`octopod.actuators.GrowingHistogram`.

The reference twins are the NumPy code of :class:`octopod.actuators._Mode` and
``GrowingHistogram._add_reference``; the results are the same to the bit
(``tests/test_actuators.py``): every sum runs sample after sample from 0.0, as NumPy's sum over
the first axis of an (n, legs) array does, with the same IEEE operations in the same order
(setup.py compiles this file with ``-ffp-contract=off``: no fused multiply-add), the peaks are
the first sample of the largest value, as ``np.argmax``, a NaN the largest as there."""

from libc.math cimport fabs, isnan

import numpy as np


cdef inline bint _above(double v, double best) noexcept nogil:
    # np.argmax's order: the first NaN wins, else the first strictly larger value
    return (v > best or isnan(v)) and not isnan(best)


def modes_chunk(const double[::1] t, const double[:, ::1] tau, const double[:, ::1] rate,
                const Py_ssize_t[::1] rate_row, bint has_last, double last_t,
                const double[::1] last_p):
    """One chunk of :meth:`octopod.actuators._Modes.add` for the K series tau (K, n), series k
    with the rates rate[rate_row[k]] (n): (the sample of the largest |tau|, of the largest
    |tau rate|, each (K,) int64; Σ tau² (K,); the trapezoid sums of max(p, 0) and min(p, 0),
    p = tau rate, over the chunk's samples, after (last_t, last_p[k]) if ``has_last``; p at
    the last sample (K,))."""
    cdef Py_ssize_t K = tau.shape[0], n = tau.shape[1], k, i, r, jt, jp
    if t.shape[0] != n or rate_row.shape[0] != K or last_p.shape[0] != K:
        raise ValueError("modes_chunk: shapes")
    if n == 0:
        raise ValueError("modes_chunk: an empty chunk")
    out_jt = np.empty(K, np.int64)
    out_jp = np.empty(K, np.int64)
    out_sq = np.empty(K)
    out_pos = np.empty(K)
    out_neg = np.empty(K)
    out_last = np.empty(K)
    cdef long long[::1] ojt = out_jt, ojp = out_jp
    cdef double[::1] osq = out_sq, opos = out_pos, oneg = out_neg, olast = out_last
    cdef double x, y, p, a, bt, bp, sq, sp, sn, qp, qn, qp0, qn0, dt
    for k in range(K):
        r = rate_row[k]
        if r < 0 or r >= rate.shape[0]:
            raise ValueError("modes_chunk: rate_row")
    with nogil:
        for k in range(K):
            r = rate_row[k]
            sq = 0.0
            sp = 0.0
            sn = 0.0
            x = tau[k, 0]
            p = x * rate[r, 0]
            bt = fabs(x)
            bp = fabs(p)
            jt = 0
            jp = 0
            sq = sq + x * x
            qp = p if p > 0.0 else 0.0
            qn = p if p < 0.0 else 0.0
            if isnan(p):
                qp = p
                qn = p
            if has_last:
                qp0 = last_p[k] if last_p[k] > 0.0 else 0.0
                qn0 = last_p[k] if last_p[k] < 0.0 else 0.0
                if isnan(last_p[k]):
                    qp0 = last_p[k]
                    qn0 = last_p[k]
                dt = t[0] - last_t
                sp = sp + 0.5 * (qp + qp0) * dt
                sn = sn + 0.5 * (qn + qn0) * dt
            for i in range(1, n):
                x = tau[k, i]
                p = x * rate[r, i]
                a = fabs(x)
                if _above(a, bt):
                    bt = a
                    jt = i
                a = fabs(p)
                if _above(a, bp):
                    bp = a
                    jp = i
                sq = sq + x * x
                qp0 = qp
                qn0 = qn
                qp = p if p > 0.0 else 0.0
                qn = p if p < 0.0 else 0.0
                if isnan(p):
                    qp = p
                    qn = p
                dt = t[i] - t[i - 1]
                sp = sp + 0.5 * (qp + qp0) * dt
                sn = sn + 0.5 * (qn + qn0) * dt
            ojt[k] = jt
            ojp[k] = jp
            osq[k] = sq
            opos[k] = sp
            oneg[k] = sn
            olast[k] = p
    return out_jt, out_jp, out_sq, out_pos, out_neg, out_last


def hist_add(long long[:, :, ::1] counts, const long long[::1] which, const double[::1] x,
             const double[::1] y, double wx, double wy):
    """Count the points (x[k], y[k]) of series which[k] into counts (series, B, B), bins of
    widths (wx, wy) from 0, the last bin taking what is beyond (the caller has grown the grid
    first: :meth:`octopod.actuators.GrowingHistogram.add`)."""
    cdef Py_ssize_t m = x.shape[0], k, B = counts.shape[1], S = counts.shape[0]
    cdef long long ix, iy, w
    if y.shape[0] != m or which.shape[0] != m or counts.shape[2] != B:
        raise ValueError("hist_add: shapes")
    for k in range(m):
        w = which[k]
        if w < 0 or w >= S or not (x[k] >= 0.0 and y[k] >= 0.0):
            raise ValueError("hist_add: a series or a value out of range")
    with nogil:
        for k in range(m):
            ix = <long long>(x[k] / wx)
            iy = <long long>(y[k] / wy)
            if ix > B - 1:
                ix = B - 1
            if iy > B - 1:
                iy = B - 1
            counts[which[k], ix, iy] += 1
    return counts


def masked_abs_max(const unsigned char[:, ::1] swing, bint phase, const double[:, ::1] x,
                   const double[:, ::1] y):
    """(max |x|, max |y|, how many) over the legs × samples where (swing != 0) == phase
    (a NaN is the largest, as NumPy's max); (0, 0, 0) where none."""
    cdef Py_ssize_t L = x.shape[0], n = x.shape[1], l, i, m = 0
    cdef double xm = 0.0, ym = 0.0, a
    if y.shape[0] != L or y.shape[1] != n or swing.shape[0] != L or swing.shape[1] != n:
        raise ValueError("masked_abs_max: shapes")
    with nogil:
        for l in range(L):
            for i in range(n):
                if (swing[l, i] != 0) != phase:
                    continue
                a = fabs(x[l, i])
                if m == 0 or a > xm or isnan(a):
                    if not isnan(xm) or m == 0:
                        xm = a
                a = fabs(y[l, i])
                if m == 0 or a > ym or isnan(a):
                    if not isnan(ym) or m == 0:
                        ym = a
                m += 1
    return xm, ym, m


def hist_add_masked(long long[:, :, ::1] counts, const long long[::1] series_of_leg,
                    const unsigned char[:, ::1] swing, bint phase, const double[:, ::1] x,
                    const double[:, ::1] y, double wx, double wy):
    """:func:`hist_add` of the points (|x|, |y|) of the legs × samples where
    (swing != 0) == phase, leg l's in series series_of_leg[l]."""
    cdef Py_ssize_t L = x.shape[0], n = x.shape[1], l, i, B = counts.shape[1]
    cdef long long ix, iy, w
    cdef double a, b
    if y.shape[0] != L or y.shape[1] != n or swing.shape[0] != L or swing.shape[1] != n \
            or series_of_leg.shape[0] != L or counts.shape[2] != B:
        raise ValueError("hist_add_masked: shapes")
    for l in range(L):
        if series_of_leg[l] < 0 or series_of_leg[l] >= counts.shape[0]:
            raise ValueError("hist_add_masked: a series out of range")
    with nogil:
        for l in range(L):
            w = series_of_leg[l]
            for i in range(n):
                if (swing[l, i] != 0) != phase:
                    continue
                a = fabs(x[l, i])
                b = fabs(y[l, i])
                if isnan(a) or isnan(b):
                    with gil:
                        raise ValueError("hist_add_masked: a NaN")
                ix = <long long>(a / wx)
                iy = <long long>(b / wy)
                if ix > B - 1:
                    ix = B - 1
                if iy > B - 1:
                    iy = B - 1
                counts[w, ix, iy] += 1
    return counts


cdef double _pairwise_sq(const double* a, Py_ssize_t n) noexcept nogil:
    # Σ a[i]², the squares summed in NumPy's pairwise order (numpy/_core/src/umath/
    # loops_utils.h.src, DOUBLE_pairwise_sum: below 8 one after the other, up to 128 eight
    # accumulators, else the two halves, cut at a multiple of 8)
    cdef Py_ssize_t i, n2
    cdef double res, r0, r1, r2, r3, r4, r5, r6, r7
    if n < 8:
        res = 0.0
        for i in range(n):
            res = res + a[i] * a[i]
        return res
    elif n <= 128:
        r0 = a[0] * a[0]
        r1 = a[1] * a[1]
        r2 = a[2] * a[2]
        r3 = a[3] * a[3]
        r4 = a[4] * a[4]
        r5 = a[5] * a[5]
        r6 = a[6] * a[6]
        r7 = a[7] * a[7]
        i = 8
        while i < n - (n % 8):
            r0 = r0 + a[i] * a[i]
            r1 = r1 + a[i + 1] * a[i + 1]
            r2 = r2 + a[i + 2] * a[i + 2]
            r3 = r3 + a[i + 3] * a[i + 3]
            r4 = r4 + a[i + 4] * a[i + 4]
            r5 = r5 + a[i + 5] * a[i + 5]
            r6 = r6 + a[i + 6] * a[i + 6]
            r7 = r7 + a[i + 7] * a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res = res + a[i] * a[i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sq(a, n2) + _pairwise_sq(a + n2, n - n2)


cdef inline double _absmax_step(double m, double a) noexcept nogil:
    # NumPy's max: a NaN wins and stays
    if a > m or isnan(a):
        if not isnan(m):
            return a
    return m


def stats_chunk(const double[:, ::1] tau, const double[:, ::1] rate,
                const Py_ssize_t[::1] rate_row):
    """One chunk of :meth:`octopod.results.Stats.add`: (max |rate| per rate row (R,), and per
    torque row k (K,) with its rates rate[rate_row[k]]: max |tau|, max |tau rate|, Σ tau² as
    ``np.sum(tau * tau)`` (from 0.0, NumPy's pairwise order))."""
    cdef Py_ssize_t K = tau.shape[0], R = rate.shape[0], n = tau.shape[1], k, i, r
    if rate.shape[1] != n or rate_row.shape[0] != K or n == 0:
        raise ValueError("stats_chunk: shapes")
    for k in range(K):
        if rate_row[k] < 0 or rate_row[k] >= R:
            raise ValueError("stats_chunk: rate_row")
    out_rate = np.empty(R)
    out_tau = np.empty(K)
    out_pow = np.empty(K)
    out_sq = np.empty(K)
    cdef double[::1] orate = out_rate, otau = out_tau, opow = out_pow, osq = out_sq
    cdef double mt, mp
    with nogil:
        for r in range(R):
            mt = fabs(rate[r, 0])
            for i in range(1, n):
                mt = _absmax_step(mt, fabs(rate[r, i]))
            orate[r] = mt
        for k in range(K):
            r = rate_row[k]
            mt = fabs(tau[k, 0])
            mp = fabs(tau[k, 0] * rate[r, 0])
            for i in range(1, n):
                mt = _absmax_step(mt, fabs(tau[k, i]))
                mp = _absmax_step(mp, fabs(tau[k, i] * rate[r, i]))
            otau[k] = mt
            opow[k] = mp
            osq[k] = 0.0 + _pairwise_sq(&tau[k, 0], n)
    return out_rate, out_tau, out_pow, out_sq
