"""Path following: surface, curve, timing along the path and the poses of both modules
(``trajectory.md``, "Timing along the path", "Module 1", "Module 2"; thesis chapter 4, appendix B).

Everything is evaluated on :class:`~octopod.jet.Jet` s in time, so positions, Euler angles and their
first and second derivatives come out exact together; where a root is involved (γ(t), z on the
surface, module 2's sphere–curve intersection) the value is found numerically and its derivatives
by implicit differentiation, order by order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import jet as J
from .errors import PathError
from .expressions import Expression
from .jet import Jet
from .limits import MAX_PATH_LENGTH, MIN_PATH_LENGTH
from .rotations import euler_xyz_angles

#: |f| a projected point may keep (Surface.project raises beyond it)
PROJECT_TOL = 1e-10
#: Surface.project stops iterating once |f| is below this
PROJECT_STOP = 1e-13
#: arc-length error of γ(t), relative to the path's length (Timing.gamma raises beyond it)
GAMMA_TOL = 1e-9
#: Newton steps of z on the surface stop below this [m]; the root must leave |f| ≤ PROJECT_TOL
Z_STEP_TOL = 1e-14
#: relative convergence of the arc-length quadrature and of γ(t)'s Newton iteration
ARC_RTOL = 1e-13
#: bisection width of time_of_distance (fraction of the duration)
BISECT_TOL = 1e-15
#: a curve speed ‖r′(γ)‖ or surface gradient below this is "vanishing"
DEGENERATE = 1e-12
#: a given path.z must keep the path on the surface to this [m] (trajectory.md)
ON_SURFACE_TOL = 1e-6
#: module 2's joint-distance residual, relative to ‖s2‖² (Newton stop) and absolute [m] (check)
JOINT_RTOL = 1e-14
JOINT_TOL = 1e-12

__all__ = ["Surface", "Curve", "quintic", "Timing", "module_poses", "ModulePoses"]


def quintic(tau):
    """Rest-to-rest quintic (appendix B, corrected): 10τ³ − 15τ⁴ + 6τ⁵ and its τ-derivatives."""
    tau = np.asarray(tau, float)
    return (tau ** 3 * (10 - 15 * tau + 6 * tau * tau), 30 * tau ** 2 * (1 - tau) ** 2,
            60 * tau * (1 - tau) * (1 - 2 * tau))


@dataclass(frozen=True)
class Surface:
    """The terrain f(x, y, z) = 0, with the robot on the side its oriented normal points to."""
    f: Expression
    side: float = 1.0   # +1 or -1: n̂ = side ∇f/‖∇f‖

    def value(self, P):
        return self.f(P[..., 0], P[..., 1], P[..., 2])

    def gradient(self, P):
        return J.stack([self.f.diff(v)(P[..., 0], P[..., 1], P[..., 2]) for v in "xyz"], -1) \
            if isinstance(P, Jet) else np.stack([self.f.diff(v)(P[..., 0], P[..., 1], P[..., 2])
                                                  for v in "xyz"], -1)

    def normal(self, P):
        """Unit normal, oriented to the robot's side (values or jets)."""
        if not isinstance(P, Jet):
            c = [self.f.diff(v).constant for v in "xyz"]
            if None not in c:
                # a plane: the same normal everywhere, worked out once (the arithmetic of the
                # general case below on one point, so the same floats; issue 12)
                g = np.array([c])
                out = np.empty(np.shape(P))
                out[...] = (g * (self.side / np.linalg.norm(g, axis=-1))[..., None])[0]
                return out
        g = self.gradient(P)
        if isinstance(g, Jet):
            return _scale(g, self.side / J.norm(g))
        return g * (self.side / np.linalg.norm(g, axis=-1))[..., None]

    def project(self, P, iterations=60, tol=PROJECT_STOP):
        """The point of the surface reached from P along the gradient (Newton), values only."""
        X = np.array(P, float)
        for _ in range(iterations):
            g = self.gradient(X)
            f = self.value(X)
            X = X - (f / np.einsum("...i,...i", g, g))[..., None] * g
            if np.abs(f).max(initial=0.0) < tol:
                break
        f = np.abs(self.value(X))
        if not np.all(f <= PROJECT_TOL):            # also NaN: a vanishing gradient
            k = np.unravel_index(int(np.argmax(np.where(np.isfinite(f), f, np.inf))), f.shape)
            raise PathError(f"cannot project the point {np.asarray(P)[k].tolist()} onto the "
                            f"surface (Newton along the gradient did not converge: |f| = "
                            f"{float(f[k]):.3g})", key="surface.f")
        return X


def _scale(v: Jet, s: Jet) -> Jet:
    """Vector jet (..., 3) times scalar jet (...)."""
    return v * J.expand(s, -1)


class Curve:
    """The path r(γ) on the surface; z(γ) solved on the surface when no z expression is given."""

    def __init__(self, surface: Surface, x: Expression, y: Expression, z: Expression | None):
        self.surface, self.x, self.y, self.z = surface, x, y, z
        self.xd, self.yd = x.diff("gamma"), y.diff("gamma")
        self.zd = None if z is None else z.diff("gamma")
        #: ‖r′‖ when it does not depend on γ (z given, x′ y′ z′ constant), else None
        self.constant_speed = None
        if self.zd is not None and all(e.constant is not None for e in (self.xd, self.yd,
                                                                          self.zd)):
            self.constant_speed = float(self.speed(np.zeros(1))[0])
        #: z solved on the surface, whose gradient does not depend on z (f = c z + a(x, y), a
        #: height field): r′ and so ‖r′‖ need no z
        self._speed_without_z = self.zd is None and all(
            not surface.f.diff(c).depends_on("z") for c in "xyz")

    def _z_on_surface(self, X, Y, key="path.z"):
        """z with f(X, Y, z) = 0 by Newton from z = 0, values only."""
        f, fz = self.surface.f, self.surface.f.diff("z")
        Z = np.zeros(np.shape(X))
        for _ in range(100):
            fv, fzv = f(X, Y, Z), fz(X, Y, Z)
            step = fv / np.where(fzv == 0, np.nan, fzv)
            Z = Z - step
            if np.all(np.abs(step) < Z_STEP_TOL):
                break
        if not np.all(np.isfinite(Z)) or np.abs(f(X, Y, Z)).max(initial=0) > PROJECT_TOL:
            raise PathError("cannot solve the surface for z on the path (no root found from "
                            "z = 0, by Newton's method); give the path's height as path.z, or "
                            "write surface.f so that the ground is its root nearest z = 0 "
                            "(e.g. z - h(x, y))", key=key)
        return Z

    def point(self, G):
        """r(γ) for γ values or a γ jet."""
        X, Y = self.x(G), self.y(G)
        if self.z is not None:
            Z = self.z(G)
        else:
            Xv, Yv = J.value(X), J.value(Y)
            zv = self._z_on_surface(Xv, Yv)
            if not isinstance(G, Jet):
                Z = zv
            else:
                # implicit differentiation of f(x, y, z) = 0, one order at a time
                fz = self.surface.f.diff("z")(Xv, Yv, zv)
                F0 = self.surface.f(X, Y, Jet(zv))
                zd = -F0.d / fz
                F1 = self.surface.f(X, Y, Jet(zv, zd))
                Z = Jet(zv, zd, -F1.dd / fz)
        return J.stack([X, Y, Z], -1) if isinstance(G, Jet) else np.stack([X, Y, Z], -1)

    def tangent(self, G):
        """r′(γ) (not normalized) for γ values or a γ jet."""
        Xd, Yd = self.xd(G), self.yd(G)
        if self.zd is not None:
            Zd = self.zd(G)
        else:
            P = self.point(G)
            grad = self.surface.gradient(P)
            Zd = -(grad[..., 0] * Xd + grad[..., 1] * Yd) / grad[..., 2]
        return J.stack([Xd, Yd, Zd], -1) if isinstance(G, Jet) else np.stack([Xd, Yd, Zd], -1)

    def speed(self, G):
        T = self.tangent(G)
        return J.norm(T) if isinstance(T, Jet) else np.linalg.norm(T, axis=-1)

    def speed_values(self, G):
        """‖r′(γ)‖ at γ values (an array of G's shape), as :meth:`speed` but without stacking
        r′ when z is given (issue 12)."""
        if self.zd is None and self._speed_without_z:
            # tangent(G) without solving for z: z′ = −(f_x x′ + f_y y′)/f_z, f's gradient free of z
            X, Y = self.x(G), self.y(G)
            gx, gy, gz = (self.surface.f.diff(c).value_at(X, Y, 0.0) for c in "xyz")
            xd, yd = self.xd.value_at(G), self.yd.value_at(G)
            zd = -(gx * xd + gy * yd) / gz
            return np.broadcast_to(np.sqrt(xd * xd + yd * yd + zd * zd), np.shape(G))
        if self.zd is None:
            return self.speed(G)
        if self.constant_speed is not None:
            return np.full(np.shape(G), self.constant_speed)
        xd, yd, zd = (e.value_at(G) for e in (self.xd, self.yd, self.zd))
        return np.broadcast_to(np.sqrt(xd * xd + yd * yd + zd * zd), np.shape(G))

    def not_finite(self, g, gamma0, gamma1, values_only=False):
        """Why the path is not finite at γ = ``g`` (inside path.gamma = [gamma0, gamma1]): a
        PathError naming the first of path.x, path.y, path.z whose value there — or derivative
        d/dγ, unless ``values_only`` — is not a finite real, or whose derivative is too large for
        the speed ‖r′(γ)‖ to be one, with what to change; None when none is (z solved on the
        surface)."""
        G = np.array([float(g)])
        exprs = [(self.x, self.xd), (self.y, self.yd)]
        if self.z is not None:
            exprs.append((self.z, self.zd))
        limit = np.sqrt(np.finfo(float).max / 3)        # ‖r′‖ = sqrt(x′² + y′² + z′²)
        why = None
        with np.errstate(all="ignore"):
            for e, ed in exprs:
                v = float(e(G)[0])
                d = float(ed(G)[0]) if not values_only else 0.0
                if np.isnan(v):
                    why = "is not a finite real", "NaN: e.g. the root or log of a negative number"
                elif not np.isfinite(v):
                    why = (f"is {v:g}", "it overflows beyond the largest float, 1.8e308, or "
                           "has a pole")
                elif np.isnan(d):
                    why = "has no real derivative d/dγ", "NaN"
                elif not np.isfinite(d):
                    why = (f"has the derivative d/dγ = {d:g}", "it overflows or is not "
                           "differentiable")
                elif abs(d) > limit:
                    why = (f"has the derivative d/dγ = {d:.3g}", "too large for the path's speed "
                           "‖r′(γ)‖: it overflows beyond the largest float, 1.8e308")
                if why is not None:
                    break
        if why is None:
            return None
        # (NaN is usually a whole interval, not a point: the review)
        narrow = "to where it is a finite real" if why[1].startswith("NaN") else \
            f"to leave γ = {g:.6g} out"
        return PathError(f"{why[0]} at γ = {g:.6g} ({why[1]}), inside path.gamma = "
                         f"[{gamma0:g}, {gamma1:g}]: change {e.field}, or narrow path.gamma "
                         f"{narrow}", key=e.field, value=e.text)

    def offset(self, G, h):
        """q(γ) = r(γ) + h n̂(r(γ)), the curve module 1's centre of mass follows."""
        P = self.point(G)
        N = self.surface.normal(P)
        return P + N * h


_GL_X, _GL_W = np.polynomial.legendre.leggauss(10)


class Timing:
    """Arc length, the quintic profile s(t) and γ(t) with exact γ̇, γ̈ (trajectory.md)."""

    def __init__(self, curve: Curve, gamma0: float, gamma1: float, duration: float):
        self.curve, self.g0, self.g1, self.tf = curve, gamma0, gamma1, duration
        panels = 64
        total = self._cumulative(panels)[-1]
        while panels < 2 ** 16:
            finer = self._cumulative(2 * panels)
            if not np.isfinite(finer[-1]):
                break
            if abs(finer[-1] - total) <= ARC_RTOL * max(finer[-1], 1e-300):
                break
            panels, total = 2 * panels, finer[-1]
        self.edges = np.linspace(gamma0, gamma1, 2 * panels + 1)
        self.cum = self._cumulative(2 * panels)
        self.length = float(self.cum[-1])
        if not np.all(np.isfinite(self.cum)) or self.length > MAX_PATH_LENGTH:
            # a pole of path.x/y/z inside the range, or a path too long for the table
            probe = np.linspace(gamma0, gamma1, 2 * panels + 1)
            with np.errstate(all="ignore"):
                spd = self.curve.speed(probe)
            bad = ~np.isfinite(spd)
            if bad.any() or not np.isfinite(self.length):
                k = int(np.argmax(bad)) if bad.any() else int(np.nanargmax(spd))
                err = self.curve.not_finite(probe[k], gamma0, gamma1)
                if err is not None:
                    raise err
                raise PathError(f"the path is not defined (its derivative is not a finite "
                                f"real) near γ = {probe[k]:.6g} inside path.gamma: a pole or "
                                "the root of a negative number in path.x, path.y or path.z; "
                                "narrow path.gamma or change the expressions",
                                key="path.gamma", value=[gamma0, gamma1])
            k = int(np.argmax(spd))
            raise PathError(f"the path is {self.length:.3g} m long, more than the limit of "
                            f"{MAX_PATH_LENGTH:g} m (its speed is largest, {spd[k]:.3g}, at "
                            f"γ = {probe[k]:.6g}: a pole there, or an expression that grows too "
                            "fast?); narrow path.gamma or change path.x, path.y, path.z",
                            key="path.gamma", value=[gamma0, gamma1])
        with np.errstate(all="ignore"):
            ends = self.curve.speed(np.array([gamma0, gamma1]))
        if not np.all(np.isfinite(ends)):
            # the quadrature's nodes miss the ends: an infinite slope there (γ**γ at γ = 0) left
            # γ(t) without a root, found by the audit
            g = gamma0 if not np.isfinite(ends[0]) else gamma1
            raise self.curve.not_finite(g, gamma0, gamma1) or PathError(
                f"the path's speed ‖r′(γ)‖ is not finite at γ = {g:g} (z solved on surface.f "
                "there): change surface.f, path.x or path.y, or narrow path.gamma to leave "
                f"γ = {g:g} out", key="path.gamma", value=[gamma0, gamma1])
        if not self.length > 0:
            raise PathError("the path has zero length (path.x, path.y and path.z do not change "
                            "over path.gamma): make one of them depend on gamma",
                            key="path.gamma", value=[gamma0, gamma1])
        if self.length < MIN_PATH_LENGTH:
            # (path.gamma = [0, 1e-300] walked, and its cost of transport was a 306-digit number)
            raise PathError(f"the path is {self.length:.3g} m long, shorter than the limit of "
                            f"{MIN_PATH_LENGTH:g} m: widen path.gamma or change path.x, path.y",
                            key="path.gamma", value=[gamma0, gamma1])

    def _cumulative(self, panels):
        e = np.linspace(self.g0, self.g1, panels + 1)
        a, b = e[:-1], e[1:]
        parts = []
        for i in range(0, panels, 4096):        # bounded memory: 4096 panels at a time
            aa, bb = a[i:i + 4096], b[i:i + 4096]
            nodes = 0.5 * (aa + bb)[:, None] + 0.5 * (bb - aa)[:, None] * _GL_X
            parts.append(0.5 * (bb - aa) * (self.curve.speed(nodes) * _GL_W).sum(1))
        return np.concatenate([[0.0], np.cumsum(np.concatenate(parts))])

    def arc(self, gamma):
        """s_arc(γ) = ∫ ‖r′‖ dγ from γ0 (γ inside [γ0, γ1])."""
        gamma = np.asarray(gamma, float)
        k = np.clip(np.searchsorted(self.edges, gamma, side="right") - 1, 0, len(self.edges) - 2)
        a = self.edges[k]
        nodes = a[..., None] + 0.5 * (gamma - a)[..., None] * (_GL_X + 1)
        return self.cum[k] + 0.5 * (gamma - a) * (self.curve.speed(nodes) * _GL_W).sum(-1)

    def arc_fast(self, gamma):
        """:meth:`arc` by :meth:`Curve.speed_values`, and without the quadrature nodes when the
        speed is constant (issue 12; the same to round-off, tests/test_path_fast.py)."""
        gamma = np.asarray(gamma, float)
        k = np.clip(np.searchsorted(self.edges, gamma, side="right") - 1, 0, len(self.edges) - 2)
        a = self.edges[k]
        if self.curve.constant_speed is not None:
            return self.cum[k] + 0.5 * (gamma - a) * float((self.curve.constant_speed
                                                            * _GL_W).sum())
        nodes = a[..., None] + 0.5 * (gamma - a)[..., None] * (_GL_X + 1)
        return self.cum[k] + 0.5 * (gamma - a) * (self.curve.speed_values(nodes) * _GL_W).sum(-1)

    def profile(self, t):
        """s, ṡ, s̈ of the quintic rest-to-rest profile over [0, t_f]."""
        tau = np.clip(np.asarray(t, float) / self.tf, 0.0, 1.0)
        u, ud, udd = quintic(tau)
        return self.length * u, self.length * ud / self.tf, self.length * udd / self.tf ** 2

    def time_of_distance(self, s):
        """The t at which the profile has covered s (the quintic is monotone: bisection)."""
        target = np.clip(np.asarray(s, float) / self.length, 0.0, 1.0)
        lo, hi = np.zeros_like(target), np.ones_like(target)
        tau = target.copy()
        for _ in range(200):
            u = quintic(tau)[0]
            lo, hi = np.where(u < target, tau, lo), np.where(u >= target, tau, hi)
            if np.all(hi - lo < BISECT_TOL):
                break
            tau = 0.5 * (lo + hi)
        return 0.5 * (lo + hi) * self.tf

    def gamma(self, t) -> Jet:
        """γ(t) as a jet: s_arc(γ(t)) = s(t) to 1e-9 L, with γ̇ and γ̈ exact from the relation."""
        s, sd, sdd = self.profile(t)
        g = self._solve_arc(t, s, self.curve.speed, self.arc)
        speed = self.curve.speed(g)
        if speed.min(initial=np.inf) <= DEGENERATE:
            k = int(np.argmin(speed))
            raise PathError(f"the curve's speed ‖r′(γ)‖ vanishes at γ = {g[k]:.6g} "
                            f"(t = {np.asarray(t)[k]:.4f} s)", key="path")
        gd = sd / speed
        sig = self.curve.speed(Jet(g, gd))      # σ(γ(t)) with γ̈ = 0: σ.d = σ′ γ̇
        gdd = (sdd - sig.d * gd) / speed
        return Jet(g, gd, gdd)

    def gamma_values(self, t):
        """γ(t) as :meth:`gamma` finds it (the same Newton iteration and checks, by
        :meth:`arc_fast`), without its derivatives: (γ, s, ṡ, s̈).  :func:`module_poses` takes γ̇
        and γ̈ from the curve's speed and its γ-derivative at γ, which it computes anyway."""
        s, sd, sdd = self.profile(t)
        return self._solve_arc(t, s, self.curve.speed_values, self.arc_fast), s, sd, sdd

    def _solve_arc(self, t, s, speed_of, arc_of):
        """γ with arc_of(γ) = s by Newton from the tabulated arc length (slope speed_of(γ)), to
        ARC_RTOL; a PathError naming the time where it is not within GAMMA_TOL."""
        g = np.interp(s, self.cum, self.edges)
        for _ in range(50):
            speed = speed_of(g)
            err = arc_of(g) - s
            g = np.clip(g - err / speed, self.g0, self.g1)
            if np.abs(err).max(initial=0) <= ARC_RTOL * self.length:
                break
        err = np.abs(arc_of(g) - s)
        if not np.all(err <= GAMMA_TOL * self.length):
            k = int(np.argmax(np.where(np.isfinite(err), err, np.inf)))
            raise PathError(f"cannot find γ(t) at t = {np.asarray(t).ravel()[k]:.4f} s (Newton on "
                            f"the arc length did not converge: error {float(err.ravel()[k]):.3g} m): "
                            "smooth path.x, path.y, path.z or narrow path.gamma", key="path")
        return g


@dataclass
class ModulePoses:
    """Both modules' poses with exact derivatives; arrays (N, 2, 6)."""
    poses: np.ndarray
    poses_d: np.ndarray
    poses_dd: np.ndarray
    gamma: np.ndarray        # (N, 2): curve parameter of module 1's and module 2's point
    joint: np.ndarray        # (N, 3): the spherical joint in the world
    R: np.ndarray            # (N, 2, 3, 3)


def _unit(v: Jet) -> Jet:
    return _scale(v, 1.0 / J.norm(v))


def _frame_jet(x, y, z) -> Jet:
    """Rotation matrix jet with columns x̂, ŷ, ẑ."""
    return J.stack([x, y, z], -1)


def _euler_jet(R: Jet, unwrap=True):
    psi, th, ph = euler_xyz_angles(R)
    out = []
    for a in (psi, th, ph):
        v = np.unwrap(a.v) if unwrap and a.v.size > 1 else a.v
        out.append(Jet(v, a.d, a.dd))
    return out


def _where(gam, t, timing=None):
    """Where on the path, for a message: γ and t, and, for module 2's point (``timing`` given),
    that it trails the joint — beyond path.gamma when γ is outside it (the path extended)."""
    if timing is None:
        return f"at γ = {gam:.6g} (t = {t:.4f} s)"
    lo, hi = sorted((timing.g0, timing.g1))
    out = "" if lo <= gam <= hi else (f", outside path.gamma = [{timing.g0:g}, {timing.g1:g}]: "
                                      "the path's expressions extended beyond its ends")
    return f"at γ = {gam:.6g} (t = {t:.4f} s, module 2's point behind the joint{out})"


def _check_on_surface(curve: Curve, P, gam, t, timing=None, gnorm=None):
    """A given z must keep the path on the surface to 1e-6 m (trajectory.md).  ``gnorm``: the
    gradient's norm at P, if known."""
    if curve.z is None:
        return
    f = curve.surface.value(P)
    g = np.linalg.norm(curve.surface.gradient(P), axis=-1) if gnorm is None else gnorm
    dist = np.abs(f) / g
    if dist.max(initial=0) > ON_SURFACE_TOL:
        k = int(np.argmax(dist))
        raise PathError(f"the path leaves the surface by {dist[k]:.3g} m "
                        f"{_where(gam[k], t[k], timing)}; omit path.z to put it on the surface",
                        key="path.z", value=curve.z.text)


def _check_gradient(curve: Curve, P, gam, t, timing=None, gnorm=None):
    g = np.linalg.norm(curve.surface.gradient(P), axis=-1) if gnorm is None else gnorm
    if not np.all(np.isfinite(g)) or g.min(initial=np.inf) < DEGENERATE:
        k = int(np.nanargmin(np.where(np.isfinite(g), g, -1)))
        # (an overflowing gradient is not a vanishing one: found by a new user's trial,
        # surface.f = "z - exp(exp(exp(exp(x))))" read "vanishes")
        what = "vanishes" if np.isfinite(g[k]) else (
            "is not finite (it overflows)" if np.isinf(g[k]) else "is not a finite real")
        raise PathError(f"the surface gradient {what} on the path "
                        f"{_where(gam[k], t[k], timing)}: no normal there; change surface.f, "
                        "or path.gamma to keep the path where it is smooth", key="surface.f",
                        value=curve.surface.f.text)


def _check_module2(g2, res, behind, t, gamma, L2):
    """Module 2's point γ2 found: finite, ‖s2‖ from the joint to JOINT_TOL (``res``) and behind
    it; else a PathError at the first sample where not (γ: module 1's)."""
    bad = ~np.isfinite(g2) | (res > JOINT_TOL) | ~behind
    if bad.any():
        k = int(np.argmax(bad))
        raise PathError(f"no point of the offset path lies at {L2} m behind the spherical joint "
                        f"at t = {t[k]:.4f} s (γ = {gamma[k]:.6g}): module 2 cannot be placed",
                        key="path")


def module_poses_reference(curve: Curve, timing: Timing, t, height: float, s1,
                           s2) -> ModulePoses:
    """Poses of module 1 (on the offset path, frame from tangent and normal) and module 2 (on the
    sphere–curve intersection behind the spherical joint), with exact derivatives: the obvious
    version, every quantity a time jet (the reference of :func:`module_poses`)."""
    t = np.asarray(t, float)
    G = timing.gamma(t)
    C = curve.point(G)
    _check_on_surface(curve, C.v, G.v, t)
    _check_gradient(curve, C.v, G.v, t)
    N = curve.surface.normal(C)
    p1 = C + N * height
    T = curve.tangent(G)
    xt = T - _scale(N, J.dot(T, N))
    x1 = _unit(xt)
    y1 = J.cross(N, x1)
    R1 = _frame_jet(x1, y1, N)
    joint = p1 + J.matvec(R1, s1)

    # module 2: |q(γ2) − J| = ‖s2‖ behind the joint
    L2 = float(np.linalg.norm(s2))
    g2 = G.v - (np.linalg.norm(s1) + L2) / curve.speed(G.v)
    Jv = joint.v
    for _ in range(100):
        Q = curve.offset(Jet(g2, np.ones_like(g2)), height)
        dq = Q.v - Jv
        res = np.einsum("ni,ni->n", dq, dq) - L2 * L2
        slope = 2.0 * np.einsum("ni,ni->n", dq, Q.d)
        step = res / np.where(slope == 0, np.nan, slope)
        step = np.clip(step, -0.5 * L2 / curve.speed(g2), 0.5 * L2 / curve.speed(g2))
        g2 = g2 - step
        if np.all(np.abs(res) < JOINT_RTOL * L2 * L2):
            break
    Q = curve.offset(g2, height)
    res = np.abs(np.linalg.norm(Q - Jv, axis=-1) - L2)
    behind = np.einsum("ni,ni->n", Q - Jv, x1.v) < 0
    _check_module2(g2, res, behind, t, G.v, L2)
    Ppath2 = curve.point(g2)
    _check_on_surface(curve, Ppath2, g2, t, timing)
    _check_gradient(curve, Ppath2, g2, t, timing)
    # implicit differentiation of |q(γ2) − J(t)|² = L2², order by order
    q0 = curve.offset(Jet(g2), height)
    gg = 2.0 * np.einsum("ni,ni->n", q0.v - Jv, curve.offset(Jet(g2, np.ones_like(g2)),
                                                                 height).d)
    dq0 = q0 - joint
    g2d = -J.dot(dq0, dq0).d / gg
    q1 = curve.offset(Jet(g2, g2d), height)
    dq1 = q1 - joint
    g2dd = -J.dot(dq1, dq1).dd / gg
    G2 = Jet(g2, g2d, g2dd)
    C2 = curve.point(G2)
    N2 = curve.surface.normal(C2)
    p2 = C2 + N2 * height
    x2 = _unit(joint - p2)
    y2 = _unit(J.cross(N2, x2))
    z2 = J.cross(x2, y2)
    R2 = _frame_jet(x2, y2, z2)

    e1, e2 = _euler_jet(R1), _euler_jet(R2)
    comps = [[p1[..., 0], p1[..., 1], p1[..., 2], *e1], [p2[..., 0], p2[..., 1], p2[..., 2], *e2]]
    P = J.stack([J.stack(c, -1) for c in comps], 1)
    return ModulePoses(poses=P.v, poses_d=P.d, poses_dd=P.dd, gamma=np.stack([G.v, g2], 1),
                       joint=Jv, R=np.stack([R1.v, R2.v], 1))


# --- the fast path (issue 12) -------------------------------------------------------------------
# The same quantities as module_poses_reference, computed once each: the curve's point, normal and
# tangent are evaluated as jets in γ (seed dγ/dγ = 1, d²γ/dγ² = 0) at γ values, and turned into
# time jets by the chain rule φ(γ(t))˙ = φ′ γ̇, φ(γ(t))¨ = φ′ γ̈ + φ″ γ̇² — exact, like the time jets
# of the reference.  Vectors are jets of shape (3, n) (one contiguous row per component) so that
# dot and cross products are a few operations on rows; module 2's Newton iteration takes the
# curve's speed from the point's γ-jet instead of evaluating the tangent again; the gradient found
# for the normal also serves the checks.  tests/test_path_fast.py: the same to round-off.

def _vec(a, b, c) -> Jet:
    """A vector jet (3, n) from three scalar jets (n,)."""
    return Jet(np.array([a.v, b.v, c.v]), np.array([a.d, b.d, c.d]),
               np.array([a.dd, b.dd, c.dd]))


def _rows_dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _rows_cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _vdot(a: Jet, b: Jet) -> Jet:
    """Dot product of vector jets (3, n)."""
    return Jet(_rows_dot(a.v, b.v), _rows_dot(a.d, b.v) + _rows_dot(a.v, b.d),
               _rows_dot(a.dd, b.v) + 2.0 * _rows_dot(a.d, b.d) + _rows_dot(a.v, b.dd))


def _vcross(a: Jet, b: Jet) -> Jet:
    """Cross product of vector jets (3, n)."""
    c = _rows_cross
    return Jet(c(a.v, b.v), c(a.d, b.v) + c(a.v, b.d),
               c(a.dd, b.v) + 2.0 * c(a.d, b.d) + c(a.v, b.dd))


def _vunit(v: Jet) -> Jet:
    return v * (1.0 / J.sqrt(_vdot(v, v)))


def _in_time(phi: Jet, gd, gdd) -> Jet:
    """The time jet of φ(γ(t)) from φ's γ-jet (φ, φ′, φ″) and γ̇, γ̈."""
    return Jet(phi.v, phi.d * gd, phi.d * gdd + phi.dd * (gd * gd))


def _gamma_jets(curve: Curve, g, tangent: bool):
    """γ-jets at γ values g (n,): the point r (3, n), the surface gradient ∇f(r) (3, n) and, if
    ``tangent``, r′ (3, n) — as :meth:`Curve.point`, :meth:`Surface.gradient` and
    :meth:`Curve.tangent` compute them, on jets in γ."""
    Jg = Jet(g, np.ones_like(g))
    f = curve.surface.f
    X, Y = curve.x(Jg), curve.y(Jg)
    if curve.z is not None:
        Z = curve.z(Jg)
    else:
        zv = curve._z_on_surface(X.v, Y.v)
        # implicit differentiation of f(x, y, z) = 0, one order at a time (Curve.point)
        fz = f.diff("z")(X.v, Y.v, zv)
        zd = -f(X, Y, Jet(zv)).d / fz
        Z = Jet(zv, zd, -f(X, Y, Jet(zv, zd)).dd / fz)
    grad = [f.diff(v)(X, Y, Z) for v in "xyz"]
    T = None
    if tangent:
        Xd, Yd = curve.xd(Jg), curve.yd(Jg)
        Zd = (curve.zd(Jg) if curve.zd is not None
              else -(grad[0] * Xd + grad[1] * Yd) / grad[2])
        T = _vec(Xd, Yd, Zd)
    return _vec(X, Y, Z), _vec(*grad), T


def _normal(surface: Surface, grad: Jet) -> Jet:
    """n̂ = side ∇f/‖∇f‖ from the gradient's jet (Surface.normal)."""
    return grad * (surface.side / J.sqrt(_vdot(grad, grad)))


def _angles(x, y, z):
    """Euler XYZ angle jets of the frame with columns x, y, z (rotations.euler_xyz_angles on
    R = [x y z]: R02 = z0, R12 = z1, R22 = z2, R01 = y0, R00 = x0), unwrapped as _euler_jet."""
    out = []
    for a in (J.arctan2(-z[1], z[2]), J.arcsin(z[0]), J.arctan2(-y[0], x[0])):
        v = np.unwrap(a.v) if a.v.size > 1 else a.v
        out.append(Jet(v, a.d, a.dd))
    return out


def module_poses(curve: Curve, timing: Timing, t, height: float, s1, s2) -> ModulePoses:
    """Poses of module 1 (on the offset path, frame from tangent and normal) and module 2 (on the
    sphere–curve intersection behind the spherical joint), with exact derivatives.

    The same computation as :func:`module_poses_reference`, each quantity evaluated once (see the
    comment above :func:`_vec`)."""
    t = np.asarray(t, float)
    n = len(t)
    s1, s2 = np.asarray(s1, float), np.asarray(s2, float)
    g, _, sd, sdd = timing.gamma_values(t)
    P, Gr, T = _gamma_jets(curve, g, tangent=True)
    speed = np.sqrt(_rows_dot(T.v, T.v))
    if speed.min(initial=np.inf) <= DEGENERATE:
        k = int(np.argmin(speed))
        raise PathError(f"the curve's speed ‖r′(γ)‖ vanishes at γ = {g[k]:.6g} "
                        f"(t = {t[k]:.4f} s)", key="path")
    gd = sd / speed
    gdd = (sdd - _rows_dot(T.v, T.d) / speed * gd * gd) / speed     # σ′ = r′·r″/σ
    gnorm = np.sqrt(_rows_dot(Gr.v, Gr.v))
    _check_on_surface(curve, P.v.T, g, t, gnorm=gnorm)
    _check_gradient(curve, P.v.T, g, t, gnorm=gnorm)
    C = _in_time(P, gd, gdd)
    N = _in_time(_normal(curve.surface, Gr), gd, gdd)
    T = _in_time(T, gd, gdd)
    p1 = C + N * height
    x1 = _vunit(T - N * _vdot(T, N))
    y1 = _vcross(N, x1)
    joint = p1 + x1 * s1[0] + y1 * s1[1] + N * s1[2]

    # module 2: |q(γ2) − J| = ‖s2‖ behind the joint (Newton, as the reference)
    L2 = float(np.linalg.norm(s2))
    g2 = g - (np.linalg.norm(s1) + L2) / speed
    Jv = joint.v
    for _ in range(100):
        P2, Gr2, _ = _gamma_jets(curve, g2, tangent=False)
        Q = P2 + _normal(curve.surface, Gr2) * height
        dq = Q.v - Jv
        res = _rows_dot(dq, dq) - L2 * L2
        slope = 2.0 * _rows_dot(dq, Q.d)
        step = res / np.where(slope == 0, np.nan, slope)
        bound = 0.5 * L2 / np.sqrt(_rows_dot(P2.d, P2.d))        # ½ ‖s2‖ / ‖r′(γ2)‖
        step = np.clip(step, -bound, bound)
        g2 = g2 - step
        if np.all(np.abs(res) < JOINT_RTOL * L2 * L2):
            break
    P2, Gr2, _ = _gamma_jets(curve, g2, tangent=False)
    N2 = _normal(curve.surface, Gr2)
    Q = P2 + N2 * height                    # q(γ2) and its γ-derivatives q′, q″
    dq = Q.v - Jv
    res = np.abs(np.sqrt(_rows_dot(dq, dq)) - L2)
    behind = _rows_dot(dq, x1.v) < 0
    _check_module2(g2, res, behind, t, g, L2)
    gnorm2 = np.sqrt(_rows_dot(Gr2.v, Gr2.v))
    _check_on_surface(curve, P2.v.T, g2, t, timing, gnorm=gnorm2)
    _check_gradient(curve, P2.v.T, g2, t, timing, gnorm=gnorm2)
    # implicit differentiation of |q(γ2) − J(t)|² = L2², order by order
    gg = 2.0 * _rows_dot(dq, Q.d)
    g2d = 2.0 * _rows_dot(dq, joint.d) / gg
    e1 = Q.d * g2d - joint.d                # d/dt (q − J) with γ̈2 = 0
    e2 = Q.dd * (g2d * g2d) - joint.dd
    g2dd = -2.0 * (_rows_dot(e1, e1) + _rows_dot(dq, e2)) / gg
    p2 = _in_time(Q, g2d, g2dd)
    N2 = _in_time(N2, g2d, g2dd)
    x2 = _vunit(joint - p2)
    y2 = _vunit(_vcross(N2, x2))
    z2 = _vcross(x2, y2)

    ang = (_angles(x1, y1, N), _angles(x2, y2, z2))
    out = [np.empty((n, 2, 6)) for _ in range(3)]
    for m, p in enumerate((p1, p2)):
        for o, a in zip(out, ("v", "d", "dd")):
            o[:, m, :3] = getattr(p, a).T
            for k in range(3):
                o[:, m, 3 + k] = getattr(ang[m][k], a)
    R = np.empty((n, 2, 3, 3))
    for m, cols in enumerate(((x1, y1, N), (x2, y2, z2))):
        for j, c in enumerate(cols):
            R[:, m, :, j] = c.v.T
    return ModulePoses(poses=out[0], poses_d=out[1], poses_dd=out[2], gamma=np.stack([g, g2], 1),
                       joint=np.ascontiguousarray(Jv.T), R=R)
