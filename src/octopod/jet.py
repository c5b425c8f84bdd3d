"""Second-order forward-mode automatic differentiation ("jets").

A :class:`Jet` carries a value and its first and second derivatives with respect to one scalar
parameter (time, in this project): ``Jet(v, d, dd)``.  Arithmetic on jets is exact Taylor
arithmetic, so a closed-form function written once -- the inverse kinematics of
``kinematics.md``, the frame construction of ``trajectory.md`` -- yields its exact first and
second time derivatives when fed jets (``kinematics.md``, "Velocity and acceleration": exact,
never finite differences).  NumPy ufuncs dispatch to jets through ``__array_ufunc__``, so the
functions that SymPy's ``lambdify`` generates for scenario expressions work on jets unchanged.

All three arrays have the same shape; the leading axis is the sample (time) axis.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Jet", "stack", "as_jet", "value", "matmul", "transpose", "cross", "dot", "norm"]


def _arr(x):
    return np.asarray(x, dtype=float)


def _fit(a, v):
    a = _arr(a)
    return a if a.shape == v.shape else np.broadcast_to(a, v.shape).copy()


class Jet:
    """A value with exact first and second derivatives: ``v``, ``d`` = dv/dt, ``dd`` = d²v/dt²."""

    __slots__ = ("v", "d", "dd")
    __array_priority__ = 1000

    def __init__(self, v, d=None, dd=None):
        v = _arr(v)
        self.v = v
        self.d = np.zeros_like(v) if d is None else _fit(d, v)
        self.dd = np.zeros_like(v) if dd is None else _fit(dd, v)

    # --- container protocol -------------------------------------------------------------
    @property
    def shape(self):
        return self.v.shape

    @property
    def ndim(self):
        return self.v.ndim

    def __getitem__(self, idx):
        return Jet(self.v[idx], self.d[idx], self.dd[idx])

    def __repr__(self):
        return f"Jet(v={self.v!r}, d={self.d!r}, dd={self.dd!r})"

    def reshape(self, *shape):
        return Jet(self.v.reshape(*shape), self.d.reshape(*shape), self.dd.reshape(*shape))

    def __abs__(self):
        return absolute(self)

    def __len__(self):
        return len(self.v)

    # --- arithmetic -------------------------------------------------------------------------
    def __add__(self, o):
        o = as_jet(o)
        return Jet(self.v + o.v, self.d + o.d, self.dd + o.dd)

    __radd__ = __add__

    def __sub__(self, o):
        o = as_jet(o)
        return Jet(self.v - o.v, self.d - o.d, self.dd - o.dd)

    def __rsub__(self, o):
        return as_jet(o) - self

    def __neg__(self):
        return Jet(-self.v, -self.d, -self.dd)

    def __pos__(self):
        return self

    def __mul__(self, o):
        if not isinstance(o, Jet):
            o = _arr(o)
            return Jet(self.v * o, self.d * o, self.dd * o)
        return Jet(self.v * o.v, self.d * o.v + self.v * o.d,
                   self.dd * o.v + 2.0 * self.d * o.d + self.v * o.dd)

    __rmul__ = __mul__

    def __truediv__(self, o):
        if not isinstance(o, Jet):
            o = _arr(o)
            return Jet(self.v / o, self.d / o, self.dd / o)
        f = self.v / o.v
        fd = (self.d - f * o.d) / o.v
        fdd = (self.dd - 2.0 * fd * o.d - f * o.dd) / o.v
        return Jet(f, fd, fdd)

    def __rtruediv__(self, o):
        return as_jet(o) / self

    def __pow__(self, p):
        if isinstance(p, Jet):
            return exp(p * log(self))
        p = float(p)
        if p == 2.0:
            return self * self
        if p == 1.0:
            return self
        if p == 0.0:
            return Jet(np.ones_like(self.v))
        if p == 0.5:
            return sqrt(self)
        f = self.v ** p
        f1 = p * self.v ** (p - 1.0)
        f2 = p * (p - 1.0) * self.v ** (p - 2.0)
        return _chain(self, f, f1, f2)

    def __rpow__(self, base):
        return exp(self * np.log(_arr(base)))

    # --- NumPy interoperability ----------------------------------------------------------
    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if method != "__call__" or kwargs.get("out") is not None:
            return NotImplemented
        fn = _UFUNCS.get(ufunc)
        if fn is None:
            return NotImplemented
        return fn(*inputs)


def as_jet(x) -> Jet:
    """A jet from a jet or a constant (zero derivatives)."""
    return x if isinstance(x, Jet) else Jet(x)



def value(x):
    """The value of a jet, or the argument itself."""
    return x.v if isinstance(x, Jet) else x


def _chain(a: Jet, f, f1, f2) -> Jet:
    """g(a(t)) from g, g', g'' evaluated at a.v."""
    return Jet(f, f1 * a.d, f1 * a.dd + f2 * a.d * a.d)


def sin(a):
    a = as_jet(a)
    s, c = np.sin(a.v), np.cos(a.v)
    return _chain(a, s, c, -s)


def cos(a):
    a = as_jet(a)
    s, c = np.sin(a.v), np.cos(a.v)
    return _chain(a, c, -s, -c)


def tan(a):
    a = as_jet(a)
    t = np.tan(a.v)
    sec2 = 1.0 + t * t
    return _chain(a, t, sec2, 2.0 * t * sec2)


def exp(a):
    a = as_jet(a)
    e = np.exp(a.v)
    return _chain(a, e, e, e)


def log(a):
    a = as_jet(a)
    return _chain(a, np.log(a.v), 1.0 / a.v, -1.0 / (a.v * a.v))


def sqrt(a):
    a = as_jet(a)
    s = np.sqrt(a.v)
    return _chain(a, s, 0.5 / s, -0.25 / (s * a.v))


def arcsin(a):
    a = as_jet(a)
    w = 1.0 - a.v * a.v
    r = 1.0 / np.sqrt(w)
    return _chain(a, np.arcsin(a.v), r, a.v * r / w)


def arccos(a):
    a = as_jet(a)
    w = 1.0 - a.v * a.v
    r = 1.0 / np.sqrt(w)
    return _chain(a, np.arccos(a.v), -r, -a.v * r / w)


def arctan(a):
    a = as_jet(a)
    w = 1.0 / (1.0 + a.v * a.v)
    return _chain(a, np.arctan(a.v), w, -2.0 * a.v * w * w)


def arctan2(y, x):
    y, x = as_jet(y), as_jet(x)
    r2 = x.v * x.v + y.v * y.v
    num = x.v * y.d - y.v * x.d
    d = num / r2
    num_d = x.v * y.dd - y.v * x.dd
    r2_d = 2.0 * (x.v * x.d + y.v * y.d)
    dd = (num_d * r2 - num * r2_d) / (r2 * r2)
    return Jet(np.arctan2(y.v, x.v), d, dd)


def sinh(a):
    a = as_jet(a)
    s, c = np.sinh(a.v), np.cosh(a.v)
    return _chain(a, s, c, s)


def cosh(a):
    a = as_jet(a)
    s, c = np.sinh(a.v), np.cosh(a.v)
    return _chain(a, c, s, c)


def tanh(a):
    a = as_jet(a)
    t = np.tanh(a.v)
    s2 = 1.0 - t * t
    return _chain(a, t, s2, -2.0 * t * s2)


def absolute(a):
    a = as_jet(a)
    s = np.sign(a.v)
    return Jet(np.abs(a.v), s * a.d, s * a.dd)


def sign(a):
    a = as_jet(a)
    return Jet(np.sign(a.v))


_UFUNCS = {
    np.add: lambda a, b: as_jet(a) + b,
    np.subtract: lambda a, b: as_jet(a) - b,
    np.multiply: lambda a, b: as_jet(a) * b,
    np.true_divide: lambda a, b: as_jet(a) / b,
    np.power: lambda a, b: as_jet(a) ** b,
    np.negative: lambda a: -as_jet(a),
    np.positive: lambda a: as_jet(a),
    np.sin: sin, np.cos: cos, np.tan: tan,
    np.arcsin: arcsin, np.arccos: arccos, np.arctan: arctan, np.arctan2: arctan2,
    np.sinh: sinh, np.cosh: cosh, np.tanh: tanh,
    np.exp: exp, np.log: log, np.sqrt: sqrt, np.absolute: absolute, np.sign: sign,
    np.square: lambda a: as_jet(a) * as_jet(a),
}


# --- arrays of jets ----------------------------------------------------------------------------
def stack(items, axis=-1) -> Jet:
    """np.stack for jets (constants allowed), broadcasting the items to a common shape."""
    js = [as_jet(i) for i in items]
    shape = np.broadcast_shapes(*(j.shape for j in js))
    b = lambda a: np.broadcast_to(a, shape)  # noqa: E731
    return Jet(np.stack([b(j.v) for j in js], axis),
               np.stack([b(j.d) for j in js], axis),
               np.stack([b(j.dd) for j in js], axis))


def matmul(a, b) -> Jet:
    """Product of jet matrices (or vectors) with the product rule to second order."""
    if not isinstance(a, Jet) and not isinstance(b, Jet):
        return Jet(np.matmul(a, b))
    if not isinstance(b, Jet):
        b = _arr(b)
        return Jet(np.matmul(a.v, b), np.matmul(a.d, b), np.matmul(a.dd, b))
    if not isinstance(a, Jet):
        a = _arr(a)
        return Jet(np.matmul(a, b.v), np.matmul(a, b.d), np.matmul(a, b.dd))
    return Jet(a.v @ b.v, a.d @ b.v + a.v @ b.d, a.dd @ b.v + 2.0 * (a.d @ b.d) + a.v @ b.dd)


def matvec(a, x) -> Jet:
    """Matrix (..., 3, 3) times vector (..., 3)."""
    ex = lambda u: u[..., None]  # noqa: E731
    if isinstance(x, Jet):
        x = Jet(ex(x.v), ex(x.d), ex(x.dd))
    else:
        x = ex(_arr(x))
    r = matmul(a, x)
    return Jet(r.v[..., 0], r.d[..., 0], r.dd[..., 0])


def transpose(a: Jet) -> Jet:
    """Swap the last two axes."""
    s = lambda u: np.swapaxes(u, -1, -2)  # noqa: E731
    return Jet(s(a.v), s(a.d), s(a.dd))


def dot(a, b) -> Jet:
    """Dot product over the last axis."""
    a, b = as_jet(a), as_jet(b)
    p = a * b
    return Jet(p.v.sum(-1), p.d.sum(-1), p.dd.sum(-1))


def cross(a, b) -> Jet:
    """Cross product over the last axis."""
    a, b = as_jet(a), as_jet(b)
    cr = np.cross
    return Jet(cr(a.v, b.v), cr(a.d, b.v) + cr(a.v, b.d),
               cr(a.dd, b.v) + 2.0 * cr(a.d, b.d) + cr(a.v, b.dd))


def norm(a) -> Jet:
    """Euclidean norm over the last axis."""
    return sqrt(dot(a, a))


def expand(a, axis=-1) -> Jet:
    """np.expand_dims for jets."""
    a = as_jet(a)
    e = lambda u: np.expand_dims(u, axis)  # noqa: E731
    return Jet(e(a.v), e(a.d), e(a.dd))
