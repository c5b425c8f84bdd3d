"""Newton–Euler inverse dynamics of the 42 bodies: the 309 × 342 system and its minimum-norm
solution (``dynamics.md``; thesis chapter 3 and appendix D).  The counts here are the thesis
robot's (8 legs, 2 modules); the code takes every count from the robot (:class:`Sizes`).

Unknowns (342), per leg i (42, in this order): the wrenches ``j2`` = F_13 (module on body 3i, in
frame 2i), ``j6`` = F_34 (in 6i), ``j19`` = F_35 (in 19i), ``j9`` = F_46 (in 9i), ``j12`` = F_67
(in 12i), ``j21`` = F_57 (in 21i), ``foot`` = F_07 (ground on foot, world axes at the foot), each
[fx, fy, fz, mx, my, mz]; then ``sph`` = F_12 (module 1 on module 2, at the joint point, module 1's
axes).  The actuator torques are moments of the actuated joints about their axes: τ2 = j2 mz,
τ6 = j6 my, τ19 = j19 my.

Equations (309 with the default gait): the 252 wrench balances of bodies 1, 2 and 3i–7i, each in
its own frame about its origin; the 51 constraints (j9, j12, j21 axis moments, foot moments,
spherical-joint moments = 0); three per swing foot that zero its force (6 with the default gait's
two swing feet).  Any stance set is allowed: the row count is a function of the sample's contacts
(:func:`n_rows`); the system needs full row rank, which fails where a module stands on fewer than
two feet (the spherical joint carries no moment).

Two solvers give the same x, the minimum-norm solution x = Aᵀ(AAᵀ)⁻¹b of the thesis (eq. 3.68):
:func:`solve_reference` (dense, one SVD least-squares solve per sample) and :func:`solve` (batched
over samples, exploiting the block structure: legs couple only through the module balances).
Likewise two assemblies: :func:`assemble` (recursive, closed form) and
:func:`assemble_reference` (from world-frame jets).  The physically constrained solvers are in
:mod:`octopod.constrained`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels as _kernels
from .errors import InputError
from .jet import Jet
from .kinematics import MotionState, frame_jets, leg_kinematics
from .model import LEG_COUNT, LEG_FRAMES, LEG_LOOP, LEG_TREE, LINK_BODIES, MODULE_COUNT, Robot
from .rotations import angular_from_rotation_jet

__all__ = ["JOINTS", "COMPONENTS", "assemble", "assemble_reference", "System", "solve",
           "solve_numpy", "solve_reference", "dense",
           "reduce", "expand", "Reduced", "by_stance", "n_rows", "row_counts",
           "column_labels", "row_labels", "outputs", "N_ROWS", "N_COLS", "Sizes",
           "DEFAULT_SIZES"]

JOINTS = ("j2", "j6", "j19", "j9", "j12", "j21", "foot")
COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")
BODIES = ("b3", "b4", "b5", "b6", "b7")
#: the frame each link body is described in (robot.md)
BODY_FRAME = {"body3": "2", "body4": "6", "body5": "19", "body6": "9", "body7": "12"}
N_WRENCH = len(COMPONENTS)                     # 6: force and moment
N_LEG = len(JOINTS) * N_WRENCH                 # unknowns per leg: seven wrenches
N_SPH = N_WRENCH                               # F_12, the spherical joint's wrench
N_LEG_ROWS = len(BODIES) * N_WRENCH            # a leg's five body balances
N_FOOT = 3                                     # foot force components (zeroed on a swing foot)
_J = {j: k for k, j in enumerate(JOINTS)}
#: constrained (zero) unknowns of a leg: passive axis moments and the foot moments
_ZERO = [N_WRENCH * _J["j9"] + 4, N_WRENCH * _J["j12"] + 4, N_WRENCH * _J["j21"] + 4,
         N_WRENCH * _J["foot"] + 3, N_WRENCH * _J["foot"] + 4, N_WRENCH * _J["foot"] + 5]
FREE = np.array([c for c in range(N_LEG) if c not in _ZERO])          # free leg unknowns
N_FREE = len(FREE)
_FOOT_F = [N_WRENCH * _J["foot"] + k for k in range(N_FOOT)]
_SPH_ZERO = (3, 4, 5)                          # the spherical joint carries no moment
#: the reduced per-leg variable u: the five free components of F_57, then the foot force
U_SWING = 5
U_STANCE = U_SWING + N_FOOT
N_LEG_EQ = 2                                   # the two axis-moment constraints H u = −h per leg


@dataclass(frozen=True)
class Sizes:
    """Every count of the system (dynamics.md), from the robot's two: ``n_legs`` legs on
    ``n_modules`` modules (:class:`~octopod.model.Robot`; a :class:`System` carries its own).
    With the thesis robot (8 legs, 2 modules): 342 unknowns, 252 balances, 51 constraints, 309
    rows with the default gait's two swing feet, a reduced problem of 28 rows."""
    n_legs: int
    n_modules: int

    @classmethod
    def of(cls, robot) -> "Sizes":
        """The sizes of a :class:`~octopod.model.Robot` or a :class:`System`."""
        return cls(int(robot.n_legs), int(robot.n_modules))

    @property
    def n_cols(self) -> int:
        """Unknowns: N_LEG per leg, then F_12."""
        return self.n_legs * N_LEG + N_SPH

    @property
    def n_mod_rows(self) -> int:
        """The modules' wrench balances (the first rows)."""
        return self.n_modules * N_WRENCH

    @property
    def n_bal(self) -> int:
        """Wrench balances: the modules', then each leg's five bodies'."""
        return self.n_mod_rows + self.n_legs * N_LEG_ROWS

    @property
    def n_con(self) -> int:
        """Constraint rows: the zero unknowns of every leg and F_12's moments."""
        return self.n_legs * len(_ZERO) + len(_SPH_ZERO)

    @property
    def default_swing(self) -> int:
        """Swing feet of the default wave gait: one per module."""
        return self.n_modules

    def n_rows(self, n_swing):
        """Rows with ``n_swing`` feet in the air: balances, constraints, 3 per swing foot."""
        return self.n_bal + self.n_con + N_FOOT * np.asarray(n_swing)

    @property
    def n_eq(self) -> int:
        """Rows of the reduced problem (:class:`Reduced`): 2 per leg, the module balances."""
        return N_LEG_EQ * self.n_legs + self.n_mod_rows


#: the sizes of the model's default robot (model.LEG_COUNT legs, model.MODULE_COUNT modules);
#: code that has a robot or a System uses :meth:`Sizes.of` instead
DEFAULT_SIZES = Sizes(LEG_COUNT, MODULE_COUNT)
N_LEGS = DEFAULT_SIZES.n_legs
N_MODULES = DEFAULT_SIZES.n_modules
N_COLS = DEFAULT_SIZES.n_cols                  # 342 with the default robot
N_BAL = DEFAULT_SIZES.n_bal                    # 252
N_CON = DEFAULT_SIZES.n_con                    # 51


def n_rows(n_swing, n_legs=N_LEGS, n_modules=N_MODULES):
    """Rows of the system with ``n_swing`` feet in the air (309 for the default two)."""
    return Sizes(n_legs, n_modules).n_rows(n_swing)


N_ROWS = int(DEFAULT_SIZES.n_rows(DEFAULT_SIZES.default_swing))    # 309: six feet down


def row_counts(system) -> np.ndarray:
    """The true row count of every sample's system (n,) (:func:`dense` pads to the largest)."""
    return system.sizes.n_rows(system.n_legs - system.contact.sum(1))


def column_labels(n_legs=N_LEGS):
    """The 342 unknowns: ``leg{i}_{joint}_{component}`` and ``sph_{component}``."""
    return [f"leg{i + 1}_{j}_{c}" for i in range(n_legs) for j in JOINTS for c in COMPONENTS] + \
        [f"sph_{c}" for c in COMPONENTS]


def row_labels(contact_row, n_modules=N_MODULES):
    """The equations for one sample (309 with two swing feet; the swing-foot rows name the swing
    legs), in the order of :func:`dense`."""
    n_legs = len(contact_row)
    rows = [f"body{j + 1}_{c}" for j in range(n_modules) for c in COMPONENTS]
    rows += [f"leg{i + 1}_{b}_{c}" for i in range(n_legs) for b in BODIES for c in COMPONENTS]
    rows += [f"leg{i + 1}_{column_labels(n_legs)[k][len(f'leg{i + 1}_'):]}=0"
             for i in range(n_legs) for k in _ZERO]
    rows += [f"sph_{COMPONENTS[c]}=0" for c in _SPH_ZERO]
    swing = [i for i in range(n_legs) if not contact_row[i]]
    rows += [f"leg{i + 1}_foot_{c}=0" for i in swing for c in ("fx", "fy", "fz")]
    return rows


def _qblock(R, p):
    """Q = [[R, 0], [S(p) R, R]]: carries a wrench at the origin of a frame b (rotation R, origin p
    in frame a) from b's axes to a's origin in a's axes (dynamics.md). S(p) R is written out."""
    p = np.broadcast_to(p, R.shape[:-1])
    Q = np.zeros(R.shape[:-2] + (6, 6))
    Q[..., :3, :3] = R
    Q[..., 3:, 3:] = R
    p0, p1, p2 = p[..., 0, None], p[..., 1, None], p[..., 2, None]
    Q[..., 3, :3] = p1 * R[..., 2, :] - p2 * R[..., 1, :]
    Q[..., 4, :3] = p2 * R[..., 0, :] - p0 * R[..., 2, :]
    Q[..., 5, :3] = p0 * R[..., 1, :] - p1 * R[..., 0, :]
    return Q


def _qmat(Ra, pa, Rb, pb):
    """Q_b^a from the world poses of frames a and b: R = R_aᵀR_b, p = R_aᵀ(p_b − p_a)."""
    return _qblock(np.swapaxes(Ra, -1, -2) @ Rb, np.einsum("...ji,...j->...i", Ra, pb - pa))


def _known_wrench(Rj: Jet, pj: Jet, mass, cg, inertia, gvec):
    """Gravity (static) and gravity + inertia (dynamic) wrenches on a body, in its frame about its
    origin: [m Rᵀg ; r_G × m Rᵀg] and F^I = [−m a_G ; −(I α + ω × I ω) − r_G × m a_G]."""
    R = Rj.v
    Rt = np.swapaxes(R, -1, -2)
    m = np.asarray(mass)[..., None]
    fg = m * (Rt @ gvec)
    ng = np.cross(cg, fg)
    w_world, a_world = angular_from_rotation_jet(Rj)
    w = (Rt @ w_world[..., None])[..., 0]
    al = (Rt @ a_world[..., None])[..., 0]
    aG = (Rt @ (pj.dd + (Rj.dd @ cg[..., None])[..., 0])[..., None])[..., 0]
    Iw = (inertia @ w[..., None])[..., 0]
    Ia = (inertia @ al[..., None])[..., 0]
    fi = -m * aG
    ni = -(Ia + np.cross(w, Iw)) - np.cross(cg, m * aG)
    static = np.concatenate([fg, ng], -1)
    return static, static + np.concatenate([fi, ni], -1)


#: the body of each frame of a link body ("2" -> "b3", ...)
_FRAME_BODY = {f: "b" + body[len("body"):] for body, f in BODY_FRAME.items()}
#: the coupling blocks of a leg: (body frame, wrench frame) -> Q_wrench^body. The joints of the
#: tree between two link bodies (the wrench of the joint of frame b, F_{parent, child}, in b's
#: axes, in the balance of the parent body), then the loop joint 21 seen from body 7, the foot
_TREE_Q = tuple((j.parent, j.frame) for j in LEG_TREE
                if j.parent in _FRAME_BODY and j.axes and len(j.axes) == 1)
_LEG_Q = _TREE_Q + ((LEG_LOOP.frame, "21"), ("12", "foot"))
#: where each block stands in a leg's 30 × 42 balance matrix: (body, joint, sign): a joint's
#: wrench acts with − on its parent body, and + (F_57, the foot's) on body 7 that they act on
_LEG_LAYOUT = {**{(a, b): (_FRAME_BODY[a], "j" + b, -1) for a, b in _TREE_Q},
               (LEG_LOOP.frame, "21"): (_FRAME_BODY[LEG_LOOP.frame], "j21", 1),
               ("12", "foot"): (_FRAME_BODY["12"], "foot", 1)}
#: each body's own joint wrench (the joint of its frame), identity block in its balance
_CHILD = tuple((_FRAME_BODY[f], "j" + f) for f in BODY_FRAME.values())


@dataclass
class System:
    """The Newton–Euler system of n samples, in blocks (dense A from :func:`dense`).

    ``Q`` {(a, b): (n, L, 6, 6)}: Q_b^a, the wrench at frame b in the balance of the body of
    frame a, for the couplings of a leg; ``Cq`` (n, L, 6, 6): the block of a leg's j2 wrench in
    its module's balance (−Q_2i^cj); ``D`` (n, 6M, 6): the spherical-joint wrench in the two module
    balances; ``b_leg`` (n, L, 30, 2), ``b_mod`` (n, 6M, 2): right-hand sides (−gravity, −gravity −
    inertia), static [..., 0] and dynamic [..., 1]; ``contact`` (n, L), any stance set;
    ``R1`` (n, 3, 3) module 1's orientation (F_12's axes); ``module_of_leg`` (L,) the module of
    each leg (default: the legs split evenly, the first half on module 1).  The counts are those
    of the arrays: :attr:`n_legs`, :attr:`n_modules`.
    """
    Q: dict
    Cq: np.ndarray
    D: np.ndarray
    b_leg: np.ndarray
    b_mod: np.ndarray
    contact: np.ndarray
    R1: np.ndarray
    normals: np.ndarray = None      # (n, L, 3) surface normal under each foot (friction solver)
    module_of_leg: np.ndarray = None    # (L,) int

    def __post_init__(self):
        if self.module_of_leg is None:
            m = self.D.shape[-2] // N_WRENCH
            self.module_of_leg = np.repeat(np.arange(m), self.Cq.shape[1] // m)

    def __len__(self):
        return len(self.Cq)

    @property
    def n_legs(self) -> int:
        return self.Cq.shape[1]

    @property
    def n_modules(self) -> int:
        return self.D.shape[-2] // N_WRENCH

    @property
    def sizes(self) -> Sizes:
        """Every count of this system (:class:`Sizes`), from its arrays."""
        return Sizes(self.n_legs, self.n_modules)

    @property
    def n_cols(self) -> int:
        """Unknowns: N_LEG per leg and F_12 (342 with the default robot)."""
        return self.sizes.n_cols

    def take(self, idx) -> "System":
        """The samples idx (a slice or index array) only."""
        return System({k: v[idx] for k, v in self.Q.items()}, self.Cq[idx], self.D[idx],
                      self.b_leg[idx], self.b_mod[idx], self.contact[idx], self.R1[idx],
                      None if self.normals is None else self.normals[idx], self.module_of_leg)

    @property
    def B(self):
        """Each leg's five body balances in its N_LEG unknowns: (n, L, N_LEG_ROWS, N_LEG)."""
        n = len(self)
        B = np.zeros((n, self.n_legs, N_LEG_ROWS, N_LEG))
        eye = np.eye(N_WRENCH)
        for body, joint in _CHILD:
            r, c = N_WRENCH * BODIES.index(body), N_WRENCH * _J[joint]
            B[:, :, r:r + N_WRENCH, c:c + N_WRENCH] = eye
        for key, (body, joint, sign) in _LEG_LAYOUT.items():
            r, c = N_WRENCH * BODIES.index(body), N_WRENCH * _J[joint]
            B[:, :, r:r + N_WRENCH, c:c + N_WRENCH] = sign * self.Q[key]
        return B


def _rotT(axis, c, s, v):
    """Rᵀ v for R = Ry(q) or Rz(q) given cos, sin (..., ) and vectors v (..., 3)."""
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    if axis == "y":
        return np.stack([c * v0 - s * v2, v1, s * v0 + c * v2], -1)
    return np.stack([c * v0 + s * v1, -s * v0 + c * v1, v2], -1)


def _rot(axis, c, s):
    """Ry(q) or Rz(q) as (..., 3, 3) from cos, sin."""
    R = np.zeros(c.shape + (3, 3))
    if axis == "y":
        R[..., 0, 0] = R[..., 2, 2] = c
        R[..., 0, 2], R[..., 2, 0] = s, -s
        R[..., 1, 1] = 1.0
    else:
        R[..., 0, 0] = R[..., 1, 1] = c
        R[..., 0, 1], R[..., 1, 0] = -s, s
        R[..., 2, 2] = 1.0
    return R


def _child(state, p, axis, q: Jet):
    """Body-axes gravity, ω, α and origin acceleration of a child frame T = Trans(p) Rot(axis, q)
    from its parent's: ω = Rᵀω_p + q̇e, α = Rᵀα_p + q̈e + (Rᵀω_p) × q̇e,
    a = Rᵀ(a_p + α_p × p + ω_p × (ω_p × p)), g = Rᵀ g_p."""
    g, w, al, a = state
    c, s = np.cos(q.v), np.sin(q.v)
    e = np.zeros(3)
    e["yz".index(axis) + 1] = 1.0
    qd, qdd = q.d[..., None] * e, q.dd[..., None] * e
    a_o = a + np.cross(al, p) + np.cross(w, np.cross(w, p))
    wr = _rotT(axis, c, s, w)
    return (_rotT(axis, c, s, g), wr + qd, _rotT(axis, c, s, al) + qdd + np.cross(wr, qd),
            _rotT(axis, c, s, a_o))


def _wrenches(state, mass, cg, inertia):
    """Gravity (static) and gravity + inertia (dynamic) wrenches on a body, in its frame about its
    origin: [m g_b ; r_G × m g_b] and F^I = [−m a_G ; −(I α + ω × I ω) − r_G × m a_G]."""
    g, w, al, a = state
    m = np.asarray(mass)[..., None]
    fg = m * g
    aG = a + np.cross(al, cg) + np.cross(w, np.cross(w, cg))
    Iw = (inertia @ w[..., None])[..., 0]
    Ia = (inertia @ al[..., None])[..., 0]
    static = np.concatenate([fg, np.cross(cg, fg)], -1)
    inert = np.concatenate([-m * aG, -(Ia + np.cross(w, Iw)) - np.cross(cg, m * aG)], -1)
    return static, static + inert


def _motion_args(args):
    """(MotionState, contact) from ``(state, contact)`` or the positional six arrays + contact."""
    if len(args) == 2 and isinstance(args[0], MotionState):
        return args
    if len(args) != 7:
        raise TypeError("expected (MotionState, contact) or the six pose and feet arrays and "
                        "contact")
    return MotionState(*args[:6]), args[6]


def assemble(robot: Robot, *motion, gravity=9.81, t=None, kin=None, normals=None,
             kernel=None) -> System:
    """The system of dynamics.md for every sample, static and dynamic right-hand sides:
    ``assemble(robot, state, contact)`` with a :class:`~octopod.kinematics.MotionState` (or the
    positional form ``assemble(robot, poses, poses_d, poses_dd, feet, feet_d, feet_dd,
    contact)``).

    Body velocities and accelerations by the recursive forward pass along each leg, in body axes
    (θ2 about z, then θ6, θ9, θ12 and θ19 about y, robot.md), and every Q in closed form from the
    joint angles and robot.md's offsets; :func:`assemble_reference` builds the same from world
    frames.  ``kin``: (angle jets, margins, module jets) of :func:`octopod.kinematics.leg_jets`, if
    already computed; ``normals`` (n, L, 3): the surface normal under each foot, for the
    friction-cone solver (default: world z, level ground).  ``kernel``: the legs' blocks by the
    compiled kernel (:func:`octopod.kernels.assemble`), by default wherever it is built;
    ``False``: the NumPy code below (its reference twin).
    """
    state, contact = _motion_args(motion)
    if kernel is None:
        kernel = _kernels.AVAILABLE
    if kernel:
        return _kernels.assemble(robot, *state, contact, gravity, t, kin, normals)
    qj, _, (pc, Rc) = kin if kin is not None else leg_kinematics(robot, state, t=t)
    n = len(state)
    L = robot.n_legs
    R = Rc.v
    mod, D, b_mod = module_blocks(robot, pc, Rc, gravity)
    legs = robot.module_of_leg
    # the forward pass down the leg's tree (model.LEG_TREE), for the frames of the link bodies
    st = {"c": tuple(x[:, legs] for x in mod)}
    body_frames = set(BODY_FRAME.values())
    for j in LEG_TREE:
        if j.frame in body_frames:
            st[j.frame] = _child(st[j.parent], robot.leg_offset(j.frame), j.axes, qj[j.angles[0]])
    revolute = [j for j in LEG_TREE if len(j.axes) == 1]
    cs = {j.angles[0]: (np.cos(qj[j.angles[0]].v), np.sin(qj[j.angles[0]].v)) for j in revolute}
    # Q_b^a of a joint of the tree: its rotation and its offset in the parent's axes
    Q = {(j.parent, j.frame): _qblock(_rot(j.axes, *cs[j.angles[0]]), robot.leg_offset(j.frame))
         for j in revolute if (j.parent, j.frame) in _LEG_Q}
    # the loop (frame 21 on body 7, R21 = R12) and the foot (world axes at the foot point)
    Q[("12", "21")] = np.broadcast_to(_qblock(np.broadcast_to(np.eye(3), (L, 3, 3)),
                                              robot.loop_offset()), (n, L, 6, 6))
    beta = qj["q6"].v + qj["q9"].v + qj["q12"].v
    R12 = R[:, legs] @ _rot("z", *cs["q2"]) @ _rot("y", np.cos(beta), np.sin(beta))
    Q[("12", "foot")] = _qblock(np.swapaxes(R12, -1, -2), robot.leg_offset("14"))
    Q = {key: Q[key] for key in _LEG_Q}
    j2 = LEG_FRAMES["2"]
    Cq = -_qblock(_rot(j2.axes, *cs[j2.angles[0]]), robot.leg_offset("2"))
    b_leg = np.zeros((n, L, N_LEG_ROWS, 2))
    for k, body in enumerate(LINK_BODIES):
        ine = robot.links[body]
        s_, d_ = _wrenches(st[BODY_FRAME[body]], ine.mass, ine.cg, ine.tensor)
        b_leg[:, :, N_WRENCH * k:N_WRENCH * (k + 1), 0] = -s_
        b_leg[:, :, N_WRENCH * k:N_WRENCH * (k + 1), 1] = -d_
    if normals is None:
        normals = np.broadcast_to([0.0, 0.0, 1.0], (n, L, 3))
    return System(Q=Q, Cq=Cq, D=D, b_leg=b_leg, b_mod=b_mod, contact=np.asarray(contact, bool),
                  R1=R[:, 0], normals=np.asarray(normals, float),
                  module_of_leg=np.asarray(robot.module_of_leg))


def module_blocks(robot: Robot, pc: Jet, Rc: Jet, gravity=9.81):
    """The modules' part of the system (dynamics.md, bodies 1 and 2), shared by :func:`assemble`
    and the compiled kernel's assembly: the modules' body-axes gravity, ω, α and centre-of-mass
    acceleration ``mod`` (each (n, M, 3)), the spherical-joint blocks ``D`` (n, 6M, 6) and the
    right-hand sides ``b_mod`` (n, 6M, 2) (−gravity, −gravity − inertia)."""
    n, M = len(pc.v), robot.n_modules
    gvec = np.array([0.0, 0.0, -gravity])
    R = Rc.v
    Rt = np.swapaxes(R, -1, -2)
    w_world, a_world = angular_from_rotation_jet(Rc)
    mv = lambda A, v: (A @ v[..., None])[..., 0]  # noqa: E731
    mod = (mv(Rt, np.broadcast_to(gvec, pc.v.shape)), mv(Rt, w_world), mv(Rt, a_world),
           mv(Rt, pc.dd))
    D = np.zeros((n, M * N_WRENCH, N_WRENCH))
    D[:, :N_WRENCH] = -_qblock(np.broadcast_to(np.eye(3), (n, 3, 3)), robot.s1)
    D[:, N_WRENCH:] = _qblock(Rt[:, 1] @ R[:, 0], robot.s2)
    s_, d_ = _wrenches(mod, robot.modules.mass, robot.modules.cg, robot.modules.tensor)
    b_mod = np.stack([-s_.reshape(n, M * N_WRENCH), -d_.reshape(n, M * N_WRENCH)], -1)
    return mod, D, b_mod


def assemble_reference(robot: Robot, *motion, gravity=9.81, t=None, kin=None,
                       normals=None) -> System:
    """The same system as :func:`assemble`, the slow obvious way: every frame's world pose,
    velocity and acceleration as jets from the forward kinematics (:func:`frame_jets`), every Q
    from two world poses, every body's ω, α and a_G from its rotation jet (Ṙ Rᵀ = [ω]×)."""
    state, contact = _motion_args(motion)
    qj, _, (pc, Rc) = kin if kin is not None else leg_kinematics(robot, state, t=t)
    fk = frame_jets(robot, qj, pc, Rc)
    n = len(state)
    L, M = robot.n_legs, robot.n_modules
    gvec = np.array([0.0, 0.0, -gravity])
    Rv = {k: v.v for k, v in fk.R.items()}
    pv = {k: v.v for k, v in fk.p.items()}
    Rv["foot"] = np.broadcast_to(np.eye(3), Rv["12"].shape)
    pv["foot"] = pv["14"]
    Q = {(a, b): _qmat(Rv[a], pv[a], Rv[b], pv[b]) for a, b in _LEG_Q}
    Cq = -_qmat(Rv["c"], pv["c"], Rv["2"], pv["2"])
    # the spherical joint: at J, axes of module 1
    R1, p1 = Rc.v[:, 0], pc.v[:, 0]
    Jp = p1 + (R1 @ robot.s1)
    D = np.zeros((n, M * N_WRENCH, N_WRENCH))
    D[:, :N_WRENCH] = -_qmat(R1, p1, R1, Jp)
    D[:, N_WRENCH:] = _qmat(Rc.v[:, 1], pc.v[:, 1], R1, Jp)
    # right-hand sides: −(gravity [+ inertia])
    b_leg = np.zeros((n, L, N_LEG_ROWS, 2))
    for k, body in enumerate(LINK_BODIES):
        f = BODY_FRAME[body]
        ine = robot.links[body]
        st, dy = _known_wrench(fk.R[f], fk.p[f], ine.mass, ine.cg, ine.tensor, gvec)
        b_leg[:, :, N_WRENCH * k:N_WRENCH * (k + 1), 0] = -st
        b_leg[:, :, N_WRENCH * k:N_WRENCH * (k + 1), 1] = -dy
    st, dy = _known_wrench(Rc, pc, robot.modules.mass, robot.modules.cg, robot.modules.tensor,
                           gvec)
    b_mod = np.stack([-st.reshape(n, M * N_WRENCH), -dy.reshape(n, M * N_WRENCH)], -1)
    if normals is None:
        normals = np.broadcast_to([0.0, 0.0, 1.0], (n, L, 3))
    return System(Q=Q, Cq=Cq, D=D, b_leg=b_leg, b_mod=b_mod,
                  contact=np.asarray(contact, bool), R1=R1, normals=np.asarray(normals, float),
                  module_of_leg=np.asarray(robot.module_of_leg))


def dense(system: System, k=None):
    """Dense A (n, rows, 342) and b (n, rows, 2) of the samples (or of sample ``k`` only), for any
    stance set.  Where the samples' row counts differ (different numbers of swing feet), every
    sample's rows are padded at the end with zero rows (zero b) up to the largest count: a zero
    row changes neither the minimum-norm solution nor the nonzero singular values;
    :func:`row_counts` gives each sample's true count (309 with the default gait)."""
    sl = slice(None) if k is None else slice(k, k + 1)
    B, Cq, D = system.B[sl], system.Cq[sl], system.D[sl]
    n, L = len(B), system.n_legs
    contact = system.contact[sl]
    sz = system.sizes
    n_mod_rows = sz.n_mod_rows
    rows = int(sz.n_rows((L - contact.sum(1)).max(initial=0)))
    A = np.zeros((n, rows, system.n_cols))
    b = np.zeros((n, rows, 2))
    b[:, :n_mod_rows] = system.b_mod[sl]
    for i in range(L):
        j = N_WRENCH * system.module_of_leg[i]
        r = n_mod_rows + N_LEG_ROWS * i
        A[:, j:j + 6, N_LEG * i:N_LEG * i + 6] = Cq[:, i]
        A[:, r:r + N_LEG_ROWS, N_LEG * i:N_LEG * (i + 1)] = B[:, i]
        b[:, r:r + N_LEG_ROWS] = system.b_leg[sl, i]
    A[:, :n_mod_rows, L * N_LEG:] = D
    r = n_mod_rows + L * N_LEG_ROWS
    for i in range(L):
        for c in _ZERO:
            A[:, r, N_LEG * i + c] = 1.0
            r += 1
    for c in _SPH_ZERO:
        A[:, r, L * N_LEG + c] = 1.0
        r += 1
    # the swing feet's zero-force rows, in leg order, per sample
    s_idx, legs = np.nonzero(~contact)
    pos = np.cumsum(~contact, 1)[s_idx, legs] - 1          # rank of the leg among the swing legs
    for c, col in enumerate(_FOOT_F):
        A[s_idx, r + N_FOOT * pos + c, N_LEG * legs + col] = 1.0
    return A, b


def solve_reference(system: System):
    """The thesis' minimum-norm solution, one dense SVD least-squares solve per sample (reference).
    Returns x (n, 342, 2) and the smallest singular value of A relative to the largest (n,), over
    each sample's true rows (the zero padding rows of :func:`dense` excluded)."""
    import scipy.linalg

    A, b = dense(system)
    m = row_counts(system)
    n = len(A)
    x = np.zeros((n, system.n_cols, 2))
    rcond = np.zeros(n)
    for s in range(n):
        x[s], _, _, sv = scipy.linalg.lstsq(A[s], b[s], lapack_driver="gelsd")
        rcond[s] = sv[m[s] - 1] / sv[0]
    return x, rcond


class RankError(InputError):
    """The system has no full row rank at a sample (a singular configuration)."""


_P5 = np.array([0, 1, 2, 3, 5])      # the free components of a passive revolute (all but my)


def _leg_affine(system: System):
    """Every free unknown of a leg as an affine function of u = (F_57 free 5, foot force 3).

    Solving the balances from the terminal link down (dynamics.md): body 7 gives w12, body 6 w9,
    body 5 w19, body 4 w6, body 3 w2; the axis-moment rows of bodies 6 and 7 (θ9, θ12 passive)
    leave two constraints H u = −h.  Returns x0 (n, L, 36, 2), G (n, L, 36, 8), H (n, L, 2, 8),
    h (n, L, 2, 2), v2 and J2 (the j2 wrench: value and Jacobian)."""
    Q, rhs = system.Q, system.b_leg
    n, L = len(system), system.n_legs
    r3, r4, r5, r6, r7 = (rhs[:, :, N_WRENCH * k:N_WRENCH * (k + 1)]
                          for k in range(len(BODIES)))
    K7 = np.concatenate([Q[("12", "21")][..., _P5], Q[("12", "foot")][..., :3]], -1)
    J12, v12 = -K7, r7                              # w12 (full 6) = v12 + J12 u
    zero_my = lambda a: np.concatenate([a[..., :4, :], 0 * a[..., 4:5, :], a[..., 5:, :]], -2)  # noqa
    v9 = r6 + Q[("9", "12")] @ zero_my(v12)
    J9 = Q[("9", "12")] @ zero_my(J12)
    J19 = np.concatenate([Q[("19", "21")][..., _P5], np.zeros((n, L, 6, N_FOOT))], -1)
    v19 = r5
    v6 = r4 + Q[("6", "9")] @ zero_my(v9)
    J6 = Q[("6", "9")] @ zero_my(J9)
    v2 = r3 + Q[("2", "6")] @ v6 + Q[("2", "19")] @ v19
    J2 = Q[("2", "6")] @ J6 + Q[("2", "19")] @ J19
    x0 = np.concatenate([v2, v6, v19, v9[..., _P5, :], v12[..., _P5, :],
                         np.zeros((n, L, U_STANCE, 2))], -2)
    G = np.concatenate([J2, J6, J19, J9[..., _P5, :], J12[..., _P5, :],
                        np.broadcast_to(np.eye(U_STANCE), (n, L, U_STANCE, U_STANCE))], -2)
    H = np.stack([J12[..., 4, :], J9[..., 4, :]], -2)
    h = np.stack([v12[..., 4, :], v9[..., 4, :]], -2)
    return x0, G, H, h, v2, J2


@dataclass
class Reduced:
    """The minimum-norm problem of a :class:`System` reduced to w ∈ R^n_w per sample (see
    :func:`solve`): Â w = r̂, with ‖x‖² = ‖w‖² + const and x affine in w (:func:`expand`).

    Every sample of a batch has the same number ``n_stance`` of stance feet (:func:`by_stance`
    groups a mixed batch).  w holds the v of the stance legs (8 each), then of the swing legs (5
    each), then the three F_12 forces: n_w = 8 n_stance + 5 n_swing + 3 (61 with the default
    gait); the n_eq = 2 n_legs + 6 n_modules rows (28) are the legs' two axis-moment constraints,
    in the order of w, then the module balances."""
    A: np.ndarray           # (n, n_eq, n_w)
    r: np.ndarray           # (n, n_eq, 2)
    order: np.ndarray       # (n, L): legs by position in w (stance legs, then swing legs)
    c: np.ndarray           # (n, L, 8, 2): v = Lᵀu + c per leg (leg order)
    LiT: np.ndarray         # (n, L, 8, 8): L⁻ᵀ per leg (leg order), u = L⁻ᵀ(v − c)
    x0: np.ndarray          # (n, L, 36, 2)
    G: np.ndarray           # (n, L, 36, 8)
    contact: np.ndarray     # (n, L)
    n_stance: int = None    # stance feet of every sample of the batch (default: sample 0's)
    n_modules: int = N_MODULES

    def __post_init__(self):
        if self.n_stance is None:
            self.n_stance = int(self.contact[0].sum()) if len(self.contact) else self.n_legs

    @property
    def n_legs(self) -> int:
        return self.contact.shape[1]

    @property
    def n_swing(self) -> int:
        return self.n_legs - self.n_stance

    @property
    def n_w_stance(self) -> int:
        """Columns of the stance legs' v (the first of w)."""
        return U_STANCE * self.n_stance

    @property
    def n_w_legs(self) -> int:
        """Columns of all legs' v; F_12's three forces follow."""
        return self.n_w_stance + U_SWING * self.n_swing

    @property
    def n_w(self) -> int:
        return self.n_w_legs + N_FOOT

    @property
    def n_eq(self) -> int:
        return Sizes(self.n_legs, self.n_modules).n_eq


def reduce(system: System) -> Reduced:
    """Each leg's balances solved in closed form for its free unknowns as x = x0 + G u, u the
    8 (stance) or 5 (swing: no foot force) components of the loop-closing and foot wrenches, with
    two scalar constraints H u = −h (:func:`_leg_affine`).  With GᵀG = L Lᵀ and v = Lᵀu + L⁻¹Gᵀx0,
    ‖x‖² = Σ‖vᵢ‖² + ‖F_12‖² + const: the minimum-norm problem becomes 28 constraints (16 of the
    legs, 12 module balances) on w = (v of the stance legs, v of the swing legs, F_12 forces).
    Every sample must have the same number of stance feet (ValueError otherwise; group a mixed
    batch with :func:`by_stance`)."""
    n, L, M = len(system), system.n_legs, system.n_modules
    contact = system.contact
    counts = contact.sum(1)
    ns = int(counts[0]) if n else L
    if (counts != ns).any():
        raise ValueError("reduce: the samples of a batch must have the same number of stance "
                         f"feet (found {sorted(set(counts.tolist()))}); group them with by_stance")
    nw = L - ns
    x0, G, H, h, v2, J2 = _leg_affine(system)
    # per leg, with all 8 components of u: N = GᵀG = L Lᵀ. A swing leg uses the first 5 (no foot
    # force): its factor L₅ and L₅⁻¹ are the leading blocks of L and L⁻¹ (triangular), so every
    # swing quantity below is a truncation of the stance one.
    GT = np.swapaxes(G, -1, -2)
    Li = np.linalg.inv(np.linalg.cholesky(GT @ G))                     # (n, L, 8, 8) lower
    LiT = np.swapaxes(Li, -1, -2)
    c = Li @ (GT @ x0)                                                  # (n, L, 8, 2)
    HL = H @ LiT                                                        # (n, L, 2, 8)
    CL = system.Cq @ J2 @ LiT                                           # (n, L, 6, 8)
    Cv = system.Cq @ v2                                                 # (n, L, 6, 2)
    stance = contact[:, :, None, None]
    S = U_SWING
    r_leg = -h + np.where(stance, HL @ c, HL[..., :S] @ c[..., :S, :])  # (n, L, 2, 2)
    r_mod = np.where(stance, CL @ c, CL[..., :S] @ c[..., :S, :]) - Cv  # (n, L, 6, 2)
    module = np.eye(M)[system.module_of_leg]                            # (8, 2) one-hot
    # the reduced system: stance legs (8 columns each), swing legs (5), F_12 forces (3)
    order = np.argsort(~contact, axis=1, kind="stable")                 # (n, L)
    rows = np.arange(n)[:, None]
    HLg, CLg, oh = HL[rows, order], CL[rows, order], module[order]      # gathered per sample
    red = Reduced(A=None, r=None, order=order, c=c, LiT=LiT, x0=x0, G=G, contact=contact,
                  n_stance=ns, n_modules=M)
    E, ws, wl = N_LEG_EQ * L, red.n_w_stance, red.n_w_legs
    A = np.zeros((n, red.n_eq, red.n_w))
    eye_s, eye_w = np.eye(ns), np.eye(nw)
    A[:, :N_LEG_EQ * ns, :ws] = (HLg[:, :ns, :, None, :] * eye_s[None, :, None, :, None]).reshape(
        n, N_LEG_EQ * ns, ws)
    A[:, N_LEG_EQ * ns:E, ws:wl] = (HLg[:, ns:, :, None, :S] * eye_w[None, :, None, :, None]
                                    ).reshape(n, N_LEG_EQ * nw, wl - ws)
    blk = oh[:, :, :, None, None] * CLg[:, :, None]                     # (n, L, 2, 6, 8)
    A[:, E:, :ws] = blk[:, :ns].transpose(0, 2, 3, 1, 4).reshape(n, M * N_WRENCH, ws)
    A[:, E:, ws:wl] = blk[:, ns:, ..., :S].transpose(0, 2, 3, 1, 4).reshape(n, M * N_WRENCH,
                                                                           wl - ws)
    A[:, E:, wl:] = system.D[:, :, :N_FOOT]
    r = np.concatenate([r_leg[rows, order].reshape(n, E, 2),
                        system.b_mod + np.einsum("lj,nlik->njik", module, r_mod).reshape(
                            n, M * N_WRENCH, 2)], 1)
    red.A, red.r = A, r
    return red


def expand(red: Reduced, w, affine=True) -> np.ndarray:
    """x (n, 342, k) from w (n, n_w, k) of the reduced problem: u = L⁻ᵀ(v − c) per leg, in the
    legs' own order (swing legs: zero foot force), x = x0 + G u; with ``affine=False`` only the
    linear part (no c, no x0), for the columns of the map w ↦ x."""
    n, _, k = w.shape
    L, ns, S = red.n_legs, red.n_stance, U_SWING
    ws, wl = red.n_w_stance, red.n_w_legs
    rows = np.arange(n)[:, None]
    y = np.zeros((n, L, U_STANCE, k))
    y[:, :ns] = w[:, :ws].reshape(n, ns, U_STANCE, k)
    y[:, ns:, :S] = w[:, ws:wl].reshape(n, L - ns, S, k)
    back = np.empty_like(y)
    back[rows, red.order] = y
    if affine:
        c = red.c[..., :k]
        back -= np.where(red.contact[:, :, None, None], c,
                         np.concatenate([c[..., :S, :], np.zeros((n, L, N_FOOT, k))], -2))
    x_free = red.G @ (red.LiT @ back)
    if affine:
        x_free += red.x0[..., :k]
    x = np.zeros((n, L * N_LEG + N_SPH, k))
    xl = x[:, :L * N_LEG].reshape(n, L, N_LEG, k)
    xl[:, :, FREE] = x_free
    x[:, L * N_LEG:L * N_LEG + N_FOOT] = w[:, wl:]
    return x


def by_stance(system: System, fn, t=None):
    """fn(sub-system, its times, its sample indices) -> (n_sub, ...) on each group of samples
    with the same number of stance feet (what :func:`reduce` and the solvers built on it need),
    the results scattered back into sample order.  One group (any fixed gait's chunk between
    support changes, the default gait always): one call on the whole batch, no copy."""
    counts = system.contact.sum(1)
    values = np.unique(counts)
    if len(values) <= 1:
        return fn(system, t, None)
    out = None
    for v in values:
        idx = np.flatnonzero(counts == v)
        x = fn(system.take(idx), None if t is None else np.asarray(t)[idx], idx)
        if out is None:
            out = np.empty((len(system),) + x.shape[1:], x.dtype)
        out[idx] = x
    return out


#: the rank threshold: smallest pivot ratio of the reduced normal equations' Cholesky factor
RANK_TOL = 1e-11


def solve(system: System, t=None, tol=RANK_TOL, offset=0, kernel=None):
    """The same minimum-norm x as :func:`solve_reference`, batched and block-structured: the
    minimum-norm solution of the reduced problem (:func:`reduce`), expanded, per group of samples
    with the same number of stance feet (:func:`by_stance`).
    Returns x (n, 342, 2) (static [..., 0], dynamic [..., 1]).
    ``kernel``: the compiled per-sample kernel (:func:`octopod.kernels.solve`, the same
    mathematics), by default wherever it is built; ``False``: the NumPy code below (its
    reference twin, :func:`solve_numpy`).
    """
    if kernel is None:
        kernel = _kernels.AVAILABLE
    if kernel:
        # the compiled kernel solves any contact pattern per sample: no grouping needed
        x, ratio = _kernels.solve(system)
        _check_rank(ratio, tol, t, "the reduced system", None, offset)
        return x
    return by_stance(system, lambda s, tt, idx: _solve_uniform(s, tt, tol, idx, offset), t)


def _solve_uniform(system: System, t, tol, samples=None, offset=0):
    red = reduce(system)
    # minimum-norm w = Âᵀ(ÂÂᵀ)⁻¹r. The reduced Â is well conditioned (cond ≈ 60 along the
    # default run, against ≈ 220 for the full 309 × 342 A), so its normal equations lose
    # nothing measurable: the agreement with the dense SVD reference is tested to 1e-9.
    AT = np.swapaxes(red.A, -1, -2)
    N2 = red.A @ AT                                                     # (n, 28, 28)
    try:
        L2 = np.linalg.cholesky(N2)
    except np.linalg.LinAlgError:
        L2 = None
    if L2 is None or not np.all(np.isfinite(L2)):
        # no Cholesky factor: some sample is singular; name the worst one (always raises)
        ev = np.linalg.eigvalsh(N2)
        _check_rank(np.maximum(ev[:, 0], 0) / ev[:, -1], np.inf, t, "the reduced system",
                    samples, offset)
    d = np.abs(np.diagonal(L2, axis1=-2, axis2=-1))
    _check_rank((d.min(-1) / d.max(-1)) ** 2, tol, t, "the reduced system", samples, offset)
    return expand(red, AT @ np.linalg.solve(N2, red.r))


def solve_numpy(system: System, t=None, tol=RANK_TOL, offset=0):
    """:func:`solve` by NumPy only (the compiled kernel's reference twin)."""
    return solve(system, t, tol, offset, kernel=False)


def _check_rank(ratio, tol, t, what, samples=None, offset=0):
    """Raise RankError naming the worst sample below tol: its index in ``samples`` if given, plus
    ``offset`` (the batch's first sample in the whole run)."""
    ratio = np.asarray(ratio)
    bad = ratio < tol
    if bad.any():
        k = np.unravel_index(int(np.argmin(ratio)), ratio.shape)[0]
        name = (k if samples is None else int(samples[k])) + offset
        when = f"sample {name}" + ("" if t is None else f" (t = {np.asarray(t)[k]:.4f} s)")
        # what to change (trust 11: a robot with its hips 1 km out was told this alone): a
        # leg at full stretch or folded, or lengths so unlike that the balances lose precision
        raise RankError(f"{when}: the Newton–Euler system loses rank in {what} "
                        f"(pivot ratio {ratio.min():.2e}): a singular configuration — a leg "
                        "at full stretch or folded flat, or a robot whose lengths differ by "
                        "orders of magnitude; check the path, body.height, the stance and the "
                        "robot file's [geometry] and [spherical_joint]")


def outputs(system: System, x):
    """Named results of one solution x (n, 342) of one mode: torques, ground forces, the force at
    the spherical joint in world axes, and every joint reaction wrench (interfaces.md)."""
    n, L = len(x), system.n_legs
    xl = x[:, :L * N_LEG].reshape(n, L, len(JOINTS), N_WRENCH)
    out = {}
    for i in range(L):
        out[f"leg{i + 1}_tau2"] = xl[:, i, _J["j2"], 5]
        out[f"leg{i + 1}_tau6"] = xl[:, i, _J["j6"], 4]
        out[f"leg{i + 1}_tau19"] = xl[:, i, _J["j19"], 4]
    for i in range(L):
        for k, c in enumerate("xyz"):
            out[f"leg{i + 1}_grf_{c}"] = xl[:, i, _J["foot"], k]
    f12 = np.einsum("nij,nj->ni", system.R1, x[:, L * N_LEG:L * N_LEG + N_FOOT])
    for k, c in enumerate("xyz"):
        out[f"sph_f{c}"] = f12[:, k]
    reactions = {}
    for i in range(L):
        for jj, j in enumerate(JOINTS):
            for k, c in enumerate(COMPONENTS):
                reactions[f"leg{i + 1}_{j}_{c}"] = xl[:, i, jj, k]
    return out, reactions
