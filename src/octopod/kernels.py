"""The compiled kernels (issue 12): a thin wrapper over the Cython extension ``_nekernel``.

:func:`solve` is the minimum-norm Newton–Euler solve of :func:`octopod.dynamics.solve` sample by
sample in compiled code (the per-leg elimination, the per-leg Cholesky change of variables, the
reduced normal equations formed leg by leg and the expansion — ``_nekernel.pyx`` says how);
:func:`assemble` is :func:`octopod.dynamics.assemble` with the legs' blocks (forward pass, Q blocks,
gravity and inertia wrenches) and the modules' part (:func:`module_blocks`) by the kernel. The
NumPy code of :mod:`octopod.dynamics` is their tested reference twin (``kernel=False``). ``AVAILABLE`` is False only where the extension was not
built (then dynamics uses NumPy); the tests require it (``pip install -e .`` builds it; in a
source tree, ``python setup.py build_ext --inplace``).
"""

from __future__ import annotations

import functools

import numpy as np

try:
    from . import _nekernel
except ImportError:             # not built (a source tree without `pip install -e .`)
    _nekernel = None

AVAILABLE = _nekernel is not None


@functools.cache
def _check_sizes():
    """The per-leg sizes compiled into the kernel are dynamics' (a stale build fails loudly)."""
    from . import dynamics as D
    want = (D.N_LEG, D.N_FREE, D.U_STANCE, D.U_SWING)
    have = _nekernel.sizes() if hasattr(_nekernel, "sizes") else "unknown (an older build)"
    if have != want:
        raise ImportError(f"octopod._nekernel was built with per-leg sizes {have}, "
                          f"dynamics has {want}: rebuild it (`pip install -e .`)")

#: the order of the Q blocks the kernel takes
_Q_KEYS = (("2", "6"), ("2", "19"), ("6", "9"), ("19", "21"), ("9", "12"), ("12", "21"),
           ("12", "foot"))


def solve(system):
    """Minimum-norm x (n, n_cols, 2) of a :class:`octopod.dynamics.System`, static [..., 0] and
    dynamic [..., 1], any contact pattern (a stance leg has 8 reduced unknowns, a swing leg 5),
    and per sample (smallest / largest Cholesky pivot)² of the reduced normal matrix (n,) — 0 where
    it is not positive definite (x is NaN there) — for :func:`octopod.dynamics._check_rank`."""
    if _nekernel is None:
        raise ImportError("octopod._nekernel is not built: run `pip install -e .`")
    _check_sizes()
    n = len(system)
    f = lambda a: np.asarray(a, dtype=float)  # noqa: E731  (strided views are fine)
    x = np.zeros((n, system.n_cols, 2))
    ratio = np.empty(n)
    contact = np.ascontiguousarray(system.contact, dtype=bool).view(np.uint8)
    module_of_leg = np.ascontiguousarray(system.module_of_leg, dtype=np.intc)
    _nekernel.solve(*(f(system.Q[k]) for k in _Q_KEYS), f(system.Cq), f(system.D),
                    f(system.b_leg), f(system.b_mod), contact, module_of_leg, x, ratio)
    return x, ratio


_ANGLES = ("q2", "q6", "q9", "q12", "q19", "q21")
_GEO = ("d3", "d4", "d5", "d7", "d8", "d10", "d11", "d13", "d14", "d18", "d20")


def assemble_legs(robot, qj, mod, R):
    """The legs' blocks of :func:`octopod.dynamics.assemble` by the compiled kernel: from the
    angle jets ``qj``, the modules' body-axes state ``mod`` (g, ω, α, a: 4 × (n, 2, 3), or
    them side by side, (n, 2, 12), as :func:`module_blocks` gives them) and
    rotations ``R`` (n, M, 3, 3); each leg takes its module's (``robot.module_of_leg``). Returns
    (Q dict without ("12", "21"), Cq, b_leg), every leading leg axis of ``robot.n_legs``."""
    if _nekernel is None:
        raise ImportError("octopod._nekernel is not built: run `pip install -e .`")
    from .dynamics import N_LEG_ROWS
    from .model import LINK_BODIES
    legs = robot.module_of_leg
    n, L = len(R), robot.n_legs
    q = np.stack([np.stack([qj[k].v, qj[k].d, qj[k].dd], -1) for k in _ANGLES], -1)  # n,L,3,6
    mod = mod if isinstance(mod, np.ndarray) else np.concatenate(mod, -1)
    st = np.ascontiguousarray(mod[:, legs])                                             # n,L,12
    geo = np.ascontiguousarray(np.column_stack([robot.hip] + [robot.g(k) for k in _GEO]),
                               dtype=float)
    links = [robot.links[b] for b in LINK_BODIES]
    mass = np.ascontiguousarray([b.mass for b in links], dtype=float)
    cg = np.ascontiguousarray([b.cg for b in links], dtype=float)
    inertia = np.ascontiguousarray([b.tensor for b in links], dtype=float)
    out = np.empty((7, n, L, 6, 6))
    b_leg = np.empty((n, L, N_LEG_ROWS, 2))
    _nekernel.assemble_legs(q, st, np.asarray(R, float)[:, legs], geo, mass, cg, inertia,
                            *out, b_leg)
    keys = (("2", "6"), ("2", "19"), ("6", "9"), ("19", "21"), ("9", "12"), ("12", "foot"))
    return dict(zip(keys, out[:6])), out[6], b_leg


def module_blocks(robot, pc, Rc, gravity=9.81):
    """:func:`octopod.dynamics.module_blocks` (its NumPy twin) by the compiled kernel: (mod
    (n, M, 12): g, ω, α, a side by side, D, b_mod); the NumPy code for other than two modules."""
    if _nekernel is None:
        raise ImportError("octopod._nekernel is not built: run `pip install -e .`")
    from .dynamics import N_WRENCH, module_blocks as numpy_blocks
    M = robot.n_modules
    if M != 2:
        mod, D, b_mod = numpy_blocks(robot, pc, Rc, gravity)
        return np.concatenate(mod, -1), D, b_mod
    f = lambda a: np.asarray(a, dtype=float)  # noqa: E731
    n = len(Rc.v)
    mod = np.empty((n, M, 12))
    D = np.empty((n, M * N_WRENCH, N_WRENCH))
    b_mod = np.empty((n, M * N_WRENCH, 2))
    m = robot.modules
    _nekernel.module_blocks(f(Rc.v), f(Rc.d), f(Rc.dd), f(pc.dd), float(gravity),
                            np.ascontiguousarray(robot.s1, float),
                            np.ascontiguousarray(robot.s2, float),
                            np.ascontiguousarray(m.mass, float), np.ascontiguousarray(m.cg, float),
                            np.ascontiguousarray(m.tensor, float), mod, D, b_mod)
    return mod, D, b_mod


def assemble(robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd, contact, gravity=9.81,
             t=None, kin=None, normals=None):
    """:func:`octopod.dynamics.assemble` with the legs' blocks and the modules' part by the
    compiled kernels (:func:`assemble_legs`, :func:`module_blocks`)."""
    from .dynamics import System, _qblock
    from .kinematics import leg_jets

    qj, _, (pc, Rc) = kin if kin is not None else leg_jets(
        robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd, t=t)
    n, L = len(np.asarray(poses)), robot.n_legs
    R = Rc.v
    mod, D, b_mod = module_blocks(robot, pc, Rc, gravity)       # the modules
    Q, Cq, b_leg = assemble_legs(robot, qj, mod, R)
    Q[("12", "21")] = np.broadcast_to(_qblock(np.broadcast_to(np.eye(3), (L, 3, 3)),
                                              robot.loop_offset()), (n, L, 6, 6))
    if normals is None:
        normals = np.broadcast_to([0.0, 0.0, 1.0], (n, L, 3))
    return System(Q=Q, Cq=Cq, D=D, b_leg=b_leg, b_mod=b_mod, contact=np.asarray(contact, bool),
                  R1=R[:, 0], normals=np.asarray(normals, float),
                  module_of_leg=np.asarray(robot.module_of_leg))
