"""Forward and closed-form inverse kinematics of all eight legs, with exact rates
(``robot.md``, "Frames and transformation chain"; ``kinematics.md``).

Arrays have a leading sample axis N and a leg axis of 8.  Module poses are (N, 2, 6) rows of
(x, y, z, ψ, θ, φ); feet are (N, 8, 3) world positions; joint angles are a mapping
``{"q2": (N, 8), ..., "q21": (N, 8)}``.

The inverse kinematics is written once, for plain arrays and for :class:`~octopod.jet.Jet` s; fed
jets it returns exact first and second time derivatives (forward-mode automatic differentiation,
``kinematics.md`` "Velocity and acceleration": never finite differences).  What a run computes,
:func:`leg_jets`, goes through the compiled kernel :mod:`octopod._kinkernel` by default (the same
steps and jet rules, issue 12); this code on jets is its tested reference twin
(``kernel="numpy"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import jet as J
from .errors import ReachError, SingularityError
from .jet import Jet
from .model import LEG_LOOP, LEG_TREE, Robot, _offset
from .rotations import euler_xyz_matrix, rx, ry, rz

try:
    from . import _kinkernel
except ImportError:             # not built (a source tree without `pip install -e .`)
    _kinkernel = None

__all__ = ["ANGLES", "forward_kinematics", "inverse_kinematics", "reach_margins",
           "joint_rates", "module_jets", "FKResult", "foot_singular", "MotionState",
           "LegKinematics", "leg_kinematics"]

#: the nine angles of a leg, in the order of interfaces.md
ANGLES = ("q2", "q6", "q9", "q12", "q15", "q16", "q17", "q19", "q21")
#: |cos θ16| below this flags the foot's Euler-angle singularity (kinematics.md step 5)
FOOT_SINGULAR_COS = 0.05
#: |sin θ21|, |sin θ9| or the yaw cosine below this: a stretched or folded sub-chain, unbounded
#: rates (SingularityError)
SINGULAR_TOL = 1e-3
#: a given position solution q must match the closed form to this [rad] (joint_rates)
MATCH_TOL = 1e-6


def _mm(a, b):
    return J.matmul(a, b) if isinstance(a, Jet) or isinstance(b, Jet) else a @ b


def _mv(a, x):
    if isinstance(a, Jet) or isinstance(x, Jet):
        return J.matvec(a, x)
    return (a @ np.asarray(x)[..., None])[..., 0]


def _T(a):
    return J.transpose(a) if isinstance(a, Jet) else np.swapaxes(a, -1, -2)


def _legs_of(robot: Robot, a):
    """Module quantity (N, M, ...) -> per leg (N, L, ...) (each leg its module's)."""
    return a[:, robot.module_of_leg]


def module_jets(poses, poses_d=None, poses_dd=None):
    """Module positions and orientations as jets: ``(p (N,2,3), R (N,2,3,3))``."""
    poses = np.asarray(poses, float)
    z = np.zeros_like(poses)
    P = Jet(poses, z if poses_d is None else poses_d, z if poses_dd is None else poses_dd)
    return P[..., :3], euler_xyz_matrix(P[..., 3], P[..., 4], P[..., 5])


@dataclass(frozen=True)
class MotionState:
    """Module poses (N, M, 6) and feet (N, L, 3) with their first and second time derivatives:
    what the joint kinematics and the dynamics take.  Iterates as the six arrays in this order
    (``assemble(robot, *state, contact)`` is the positional form)."""
    poses: np.ndarray
    poses_d: np.ndarray
    poses_dd: np.ndarray
    feet: np.ndarray
    feet_d: np.ndarray
    feet_dd: np.ndarray

    def __iter__(self):
        return iter((self.poses, self.poses_d, self.poses_dd, self.feet, self.feet_d,
                     self.feet_dd))

    def __len__(self):
        return len(self.poses)

    def take(self, idx) -> "MotionState":
        """The samples idx (a slice or index array) only."""
        return MotionState(*(a[idx] for a in self))


@dataclass(frozen=True)
class LegKinematics:
    """The joint kinematics of a chunk: every angle as a jet (value, rate, acceleration; (N, 8)),
    the reach margins per sub-chain (N, 8) and the module frames as jets (pc (N, 2, 3),
    Rc (N, 2, 3, 3)).  Iterates as ``(angles, margins, (pc, Rc))``."""
    angles: dict
    margins: dict
    pc: Jet
    Rc: Jet

    def __iter__(self):
        return iter((self.angles, self.margins, (self.pc, self.Rc)))


@dataclass
class FKResult:
    """World poses of the frames of every leg and the loop-closure residuals."""
    R: dict            # frame name -> (N, 8, 3, 3) orientation (or Jet)
    p: dict            # frame name -> (N, 8, 3) origin (or Jet)
    feet: object       # (N, 8, 3) = origin of frame 14i
    loop_position: np.ndarray     # (N, 8) |origin(T12 Trans(d13,0,0)) - origin(T22)| [m]
    loop_orientation: np.ndarray  # (N, 8) max |R12ᵀ R22 - I|


_ROT = {"x": rx, "y": ry, "z": rz}


def _fk(robot: Robot, pc, Rc, q, foot_frame=True) -> FKResult:
    """The transformation chain of robot.md for per-leg module poses pc (N,8,3), Rc (N,8,3,3),
    frame by frame along the leg's tree (:data:`octopod.model.LEG_TREE`).
    ``foot_frame=False`` skips frame 17i (the foot's spherical joint), which the dynamics does
    not need (the foot wrench is in world axes)."""
    R, p = {"c": Rc}, {"c": pc}
    for j in LEG_TREE:
        if j.frame == "17" and not foot_frame:
            continue
        Rf = R[j.parent]
        p[j.frame] = p[j.parent] + _mv(Rf, robot.leg_offset(j.frame))
        for axis, angle in zip(j.axes, j.angles):
            Rf = _mm(Rf, _ROT[axis](q[angle]))
        R[j.frame] = Rf
    loop = LEG_LOOP
    loop_p = p[loop.frame] + _mv(R[loop.frame], _offset(robot, loop.point))
    v = lambda a: J.value(a)  # noqa: E731
    pos_res = np.linalg.norm(v(loop_p) - v(p[loop.closes]), axis=-1)
    ori_res = np.abs(np.swapaxes(v(R[loop.frame]), -1, -2) @ v(R[loop.closes])
                     - np.eye(3)).max(axis=(-1, -2))
    return FKResult(R=R, p=p, feet=p["14"], loop_position=pos_res, loop_orientation=ori_res)


def forward_kinematics(robot: Robot, poses, q) -> FKResult:
    """World pose of every frame of robot.md (2i, 6i, 9i, 12i, 14i, 17i, 19i, 21i, 22i) of every
    leg, the feet (N, 8, 3) and the loop-closure residual of each leg.

    ``poses``: (N, 2, 6) module poses; ``q``: mapping of the nine angle names to (N, 8) arrays.
    """
    poses = np.asarray(poses, float)
    pc = poses[..., :3]
    Rc = euler_xyz_matrix(poses[..., 3], poses[..., 4], poses[..., 5])
    qa = {k: np.asarray(q[k], float) for k in ANGLES}
    return _fk(robot, _legs_of(robot, pc), _legs_of(robot, Rc), qa)


# --- inverse kinematics ----------------------------------------------------------------------------
def _val(x):
    return J.value(x)


def _sub_chains(robot: Robot, pc, Rc, feet):
    """Steps 1-3 quantities shared by the IK and the reach margins (values or jets)."""
    g = robot.g
    u = _mv(_T(Rc), feet - pc) - robot.hip
    ux, uy, uz = u[..., 0], u[..., 1], u[..., 2]
    e = g("d5") - g("d22")
    rho = J.sqrt(ux * ux + uy * uy) if isinstance(u, Jet) else np.sqrt(ux * ux + uy * uy)
    return u, ux, uy, uz, e, rho


_SUBCHAIN_TEXT = {
    "yaw": "foot too close to the yaw axis (joint 2)",
    "chain19-21": "sub-chain joint 19 -> joint 21 -> foot (links d20, d14)",
    "chain6-9": "sub-chain joint 6 -> joint 9 -> joint 12 (links d7, d10)",
}


def _raise_if_unreachable(margins, names, t=None, offset=0):
    for name in names:
        m = margins[name]
        bad = (m < 0).any(axis=1)
        if bad.any():
            n = int(np.argmax(bad))                 # the first sample out of reach ...
            leg = int(np.argmin(m[n]))              # ... and its worst leg
            time = None if t is None else float(np.asarray(t)[n])
            raise ReachError("out of reach", leg=leg + 1, sample=n + offset, time=time,
                             subchain=_SUBCHAIN_TEXT[name], distance=float(-m[n, leg]))


def _ik(robot: Robot, pc, Rc, feet, t=None, check=True, offset=0):
    """Closed-form IK of kinematics.md steps 1-5 on per-leg poses pc (N,8,3), Rc (N,8,3,3) and
    feet (N,8,3); values or jets. Returns (angles dict, margins dict, extras)."""
    g = robot.g
    jet = isinstance(feet, Jet) or isinstance(pc, Jet)
    sin, cos, atan2, asin, acos, sqrt = (
        (J.sin, J.cos, J.arctan2, J.arcsin, J.arccos, J.sqrt) if jet else
        (np.sin, np.cos, np.arctan2, np.arcsin, np.arccos, np.sqrt))
    u, ux, uy, uz, e, rho = _sub_chains(robot, pc, Rc, feet)
    # step 3 needs q2 first; margins of the yaw step before anything can be NaN
    m_yaw = _val(rho) - np.abs(e)
    if check:
        _raise_if_unreachable({"yaw": m_yaw}, ["yaw"], t, offset)
    # step 2: θ2 from the lateral offset, branch with the foot ahead (x2 > 0)
    q2 = atan2(uy, ux) - asin(e / rho)
    x2 = cos(q2) * ux + sin(q2) * uy
    # step 3: two-link arm joint 19 -> joint 21 -> foot in the leg plane (X, W = -z)
    a = x2 - g("d4")
    b = -uz + g("d3") - g("d18")
    r = np.sqrt(_val(a) ** 2 + _val(b) ** 2)
    margins = {"yaw": m_yaw,
               "chain19-21": np.minimum(g("d20") + g("d14") - r, r - np.abs(g("d20") - g("d14")))}
    if check:
        _raise_if_unreachable(margins, ["chain19-21"], t, offset)
    d20, d14 = g("d20"), g("d14")
    c21 = (a * a + b * b - d20 * d20 - d14 * d14) / (2.0 * d20 * d14)
    q21 = robot.knee21 * acos(c21)
    s21 = sin(q21)
    q19 = atan2(b, a) - atan2(d14 * s21, d20 + d14 * cos(q21))
    beta = q19 + q21
    # step 4: joint 12 = joint 21 - d13 (cos β, sin β); chain joint 6 -> joint 9 -> joint 12
    d7, d10, d13 = g("d7"), g("d10"), g("d13")
    a2 = d20 * cos(q19) - d13 * cos(beta)
    b2 = g("d18") + d20 * sin(q19) - d13 * sin(beta)
    r2sq = _val(a2) ** 2 + _val(b2) ** 2
    r2 = np.sqrt(r2sq)
    margins["chain6-9"] = np.minimum(d7 + d10 - r2, r2 - np.abs(d7 - d10))
    if check:
        _raise_if_unreachable(margins, ["chain6-9"], t, offset)
    c9 = (a2 * a2 + b2 * b2 - d7 * d7 - d10 * d10) / (2.0 * d7 * d10)
    q9 = robot.knee9 * acos(c9)
    q6 = atan2(b2, a2) - atan2(d10 * sin(q9), d7 + d10 * cos(q9))
    q12 = beta - q6 - q9
    # step 5: foot spherical joint, Rx(θ15)Ry(θ16)Rz(θ17) = (Rc Rz(θ2) Ry(β))ᵀ, branch |θ15| < π/2
    # M_ij = A[:, i] · Rc[j, :] with A = Rz(θ2) Ry(β) written out (no 3x3 products)
    c2, s2, cb, sb = cos(q2), sin(q2), cos(beta), sin(beta)
    A0, A1, A2 = (c2 * cb, s2 * cb, -sb), (-s2, c2, 0.0), (c2 * sb, s2 * sb, cb)
    row = lambda j: (Rc[..., j, 0], Rc[..., j, 1], Rc[..., j, 2])  # noqa: E731
    dot3 = lambda a, b: a[0] * b[0] + a[1] * b[1] + a[2] * b[2]  # noqa: E731
    rc0, rc1, rc2 = row(0), row(1), row(2)
    m00, m01, m02 = dot3(A0, rc0), dot3(A0, rc1), dot3(A0, rc2)
    m12, m22 = dot3(A1, rc2), dot3(A2, rc2)
    s = np.where(_val(m22) >= 0.0, 1.0, -1.0)
    q15 = atan2(-m12 * s, m22 * s)
    c16 = sqrt(m12 * m12 + m22 * m22) * s
    q16 = atan2(m02, c16)
    q17 = atan2(-m01 * s, m00 * s)
    angles = {"q2": q2, "q6": q6, "q9": q9, "q12": q12, "q15": q15, "q16": q16, "q17": q17,
              "q19": q19, "q21": q21}
    extras = {"sin21": _val(s21), "sin9": np.sin(_val(q9)),
              "yaw_cos": np.sqrt(np.maximum(0.0, 1.0 - (e / _val(rho)) ** 2))}
    return angles, margins, extras


#: samples per chunk: the working set of a chunk stays in cache (about 2x faster than one pass)
CHUNK = 512


def _chunks(n, chunk=CHUNK):
    return [slice(i, min(i + chunk, n)) for i in range(0, n, chunk)]


def _concat(parts):
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _unwrap(q, axis=0):
    """Make the angle histories continuous in time (kinematics.md step 5; robot.md 'unwrap')."""
    out = {}
    for k, a in q.items():
        if isinstance(a, Jet):
            shift = np.unwrap(a.v, axis=axis) - a.v if a.shape[0] > 1 else 0.0
            out[k] = Jet(a.v + shift, a.d, a.dd)
        else:
            out[k] = np.unwrap(a, axis=axis) if a.shape[0] > 1 else a
    return out


def inverse_kinematics(robot: Robot, poses, feet, t=None, unwrap=True):
    """The nine angles of every leg (kinematics.md, steps 1-5), closed form, vectorized.

    ``poses`` (N, 2, 6), ``feet`` (N, 8, 3) world positions; ``t`` (N,) optional times, used only
    to name the time in errors.  Returns ``{"q2": (N, 8), ...}``.  A target out of reach raises
    :class:`~octopod.errors.ReachError` naming the leg, the sample, the sub-chain and the distance.
    """
    poses, feet = np.asarray(poses, float), np.asarray(feet, float)
    parts = []
    for s in _chunks(len(poses)):
        pc = poses[s, :, :3]
        Rc = euler_xyz_matrix(poses[s, :, 3], poses[s, :, 4], poses[s, :, 5])
        q, _, _ = _ik(robot, _legs_of(robot, pc), _legs_of(robot, Rc), feet[s],
                      t=None if t is None else np.asarray(t)[s], offset=s.start)
        parts.append(q)
    q = _concat(parts)
    return _unwrap(q) if unwrap else q


def reach_margins(robot: Robot, poses, feet):
    """Per sample and leg, the distance [m] by which each sub-chain is inside its reach:
    ``{"yaw", "chain19-21", "chain6-9", "min"}`` of (N, 8) arrays (negative = out of reach)."""
    poses, feet = np.asarray(poses, float), np.asarray(feet, float)
    pc = poses[..., :3]
    Rc = euler_xyz_matrix(poses[..., 3], poses[..., 4], poses[..., 5])
    with np.errstate(invalid="ignore"):
        _, m, _ = _ik(robot, _legs_of(robot, pc), _legs_of(robot, Rc), feet, check=False)
    m = {k: np.nan_to_num(v, nan=-np.inf) for k, v in m.items()}
    m["min"] = np.minimum(np.minimum(m["yaw"], m["chain19-21"]), m["chain6-9"])
    return m


def foot_singular(q16) -> np.ndarray:
    """Samples where the foot's XYZ Euler angles are ill-conditioned (|cos θ16| small)."""
    return np.abs(np.cos(np.asarray(q16))) < FOOT_SINGULAR_COS


def joint_rates(robot: Robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd, q=None, t=None,
                singular_tol=SINGULAR_TOL):
    """Exact first and second time derivatives of the nine angles of every leg.

    Forward-mode automatic differentiation (:mod:`octopod.jet`) of the closed-form IK: exact to
    round-off, no finite differences.  Returns ``{"q2_d": (N, 8), "q2_dd": ..., ...}``.
    ``q`` (optional) is the position solution the rates belong to; it is checked to match.
    Near a stretched or folded sub-chain (|sin θ21| or |sin θ9| below ``singular_tol``) or a foot
    on the yaw axis the rates are unbounded: :class:`~octopod.errors.SingularityError` names the
    leg and sample.  The foot's Euler singularity (θ16 = ±90°) is not an error (kinematics.md).
    """
    args = [np.asarray(a, float) for a in (poses, poses_d, poses_dd, feet, feet_d, feet_dd)]
    parts = []
    for sl in _chunks(len(args[0])):
        tt = None if t is None else np.asarray(t)[sl]
        parts.append(_rates_chunk(robot, *(a[sl] for a in args), tt, sl.start, singular_tol))
    out = _concat(parts)
    if q is not None:
        for k in ANGLES:
            diff = np.angle(np.exp(1j * (np.asarray(q[k]) - out.pop(k))))
            if np.abs(diff).max() > MATCH_TOL:
                raise ValueError(f"joint_rates: q['{k}'] does not match the closed-form solution "
                                 "of these poses and feet")
    return {k: v for k, v in out.items() if k not in ANGLES}


def _rates_chunk(robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd, t, offset, singular_tol):
    qj, _, _ = leg_jets(robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd, t=t,
                        offset=offset, singular_tol=singular_tol)
    out = {}
    for k in ANGLES:
        out[k] = qj[k].v
        out[f"{k}_d"] = qj[k].d
        out[f"{k}_dd"] = qj[k].dd
    return out


_SINGULAR_TEXT = (
    ("sin21", "sub-chain joint 19 -> 21 -> foot is stretched or folded (|sin θ21| = {:.2e})"),
    ("sin9", "sub-chain joint 6 -> 9 -> 12 is stretched or folded (|sin θ9| = {:.2e})"),
    ("yaw_cos", "foot on the edge of the yaw workspace (cos = {:.2e})"))


def check_singular(extras, t=None, offset=0, tol=SINGULAR_TOL):
    """Raise :class:`~octopod.errors.SingularityError` where a sub-chain is stretched or folded."""
    for name, what in _SINGULAR_TEXT:
        s = np.abs(extras[name])
        if (s < tol).any():
            n, leg = np.unravel_index(np.argmin(s), s.shape)
            time = None if t is None else float(t[n])
            raise SingularityError(what.format(s[n, leg]) + ": joint rates are unbounded",
                                   leg=int(leg) + 1, sample=int(n) + offset, time=time)


def _kin_geometry(robot: Robot):
    """(L, 13) the per-leg columns the compiled kernel takes (``_kinkernel.GEO``)."""
    cols = {"dx": robot.hip[:, 0], "dy": robot.hip[:, 1], "dz": robot.hip[:, 2]}
    return np.ascontiguousarray(np.column_stack(
        [cols[k] if k in cols else robot.g(k) for k in _kinkernel.GEO]), dtype=float)


def _unwrap_flagged(A, wraps):
    """:func:`_unwrap` of the compiled kernel's angles A (9, 3, N, L), the same values: an angle
    whose every step between consecutive samples is below π (``wraps[k]`` = 0) is left as it is
    but for ``+ 0.0`` (what ``v + (np.unwrap(v) - v)`` gives there: -0.0 becomes 0.0), the others
    go through :func:`_unwrap`."""
    out = {}
    for k, name in enumerate(ANGLES):
        a = A[k]
        if wraps[k]:
            out.update(_unwrap({name: Jet(a[0], a[1], a[2])}))
        else:
            a[0] += 0.0
            out[name] = Jet(a[0], a[1], a[2])
    return out


def _ik_compiled(robot: Robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd,
                 singular_tol=SINGULAR_TOL):
    """:func:`_ik` of :func:`module_jets` and the feet's jets by the compiled kernel
    (:func:`octopod._kinkernel.leg_jets`), without the checks: (angle array A (9, 3, N, L) of
    values, rates and accelerations, wrap flags (9,), margins dict, extras dict, pc, Rc, flags
    (6,): whether any margin is negative (yaw, chain19-21, chain6-9), any |extra| below
    ``singular_tol`` (sin21, sin9, yaw_cos))."""
    if _kinkernel is None:
        raise ImportError("octopod._kinkernel is not built: run `pip install -e .` "
                          "(or `python setup.py build_ext --inplace`)")
    c = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    poses = c(poses)
    z = np.zeros_like(poses)
    pd = z if poses_d is None else c(poses_d)
    pdd = z if poses_dd is None else c(poses_dd)
    feet, fd, fdd = c(feet), c(feet_d), c(feet_dd)
    n, M = poses.shape[:2]
    L = robot.n_legs
    A = np.empty((len(ANGLES), 3, n, L))
    R = np.empty((3, n, M, 3, 3))
    m = np.empty((3, n, L))
    x = np.empty((3, n, L))
    wraps = np.zeros(len(ANGLES), np.uint8)
    flags = np.zeros(6, np.uint8)
    _kinkernel.leg_jets(poses, pd, pdd, feet, fd, fdd,
                        np.ascontiguousarray(robot.module_of_leg, dtype=np.intc),
                        _kin_geometry(robot), int(robot.knee21), int(robot.knee9),
                        A, R, m, x, wraps, float(singular_tol), flags)
    margins = dict(zip(("yaw", "chain19-21", "chain6-9"), m))
    extras = dict(zip(("sin21", "sin9", "yaw_cos"), x))
    pc = Jet(poses[..., :3], pd[..., :3], pdd[..., :3])
    return A, wraps, margins, extras, pc, Jet(R[0], R[1], R[2]), flags


def leg_jets(robot: Robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd, t=None, offset=0,
             singular_tol=SINGULAR_TOL, kernel="compiled"):
    """The nine angles of every leg as jets (value, rate, acceleration), unwrapped in time, and
    the module poses as jets: what the dynamics needs.  Checks reach and singularities like
    :func:`joint_rates`.  Returns a :class:`LegKinematics` (which unpacks as
    (angles, margins, (pc, Rc))).

    ``kernel="compiled"``: the per-sample compiled kernel (:mod:`octopod._kinkernel`, the same
    steps, exact derivatives; its margins and singularity measures go through the same checks
    here, in the NumPy path's order, wherever the kernel flags something to find);
    ``kernel="numpy"``: :func:`_ik` on jets, its tested reference twin."""
    if kernel == "compiled":
        A, wraps, margins, extras, pc, Rc, flags = _ik_compiled(
            robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd, singular_tol)
        if flags[:3].any():
            _raise_if_unreachable(margins, ("yaw", "chain19-21", "chain6-9"), t, offset)
        if flags[3:].any():
            check_singular(extras, None if t is None else np.asarray(t), offset, singular_tol)
        return LegKinematics(_unwrap_flagged(A, wraps), margins, pc, Rc)
    if kernel != "numpy":
        raise ValueError(f"kernel must be 'compiled' or 'numpy', not {kernel!r}")
    pc, Rc = module_jets(poses, poses_d, poses_dd)
    F = Jet(np.asarray(feet, float), np.asarray(feet_d, float), np.asarray(feet_dd, float))
    qj, margins, extras = _ik(robot, _legs_of(robot, pc), _legs_of(robot, Rc), F, t=t,
                              offset=offset)
    check_singular(extras, None if t is None else np.asarray(t), offset, singular_tol)
    return LegKinematics(_unwrap(qj), margins, pc, Rc)


def leg_kinematics(robot: Robot, state: MotionState, t=None, offset=0,
                   singular_tol=SINGULAR_TOL, kernel="compiled") -> LegKinematics:
    """:func:`leg_jets` of a :class:`MotionState`."""
    return leg_jets(robot, *state, t=t, offset=offset, singular_tol=singular_tol, kernel=kernel)


def frame_jets(robot: Robot, qj, pc, Rc) -> FKResult:
    """World pose of every frame (but 17i) as jets: exact velocities and accelerations."""
    return _fk(robot, _legs_of(robot, pc), _legs_of(robot, Rc), qj, foot_frame=False)
