"""Rotations, Euler XYZ angles and module angular velocities (``robot.md``, "Rotations and Euler
angles"; ``kinematics.md``, "Velocity and acceleration").

Every function works on plain arrays and on :class:`~octopod.jet.Jet` s, so one definition gives
values and exact time derivatives.  Angles have any leading shape; matrices add two axes.
"""

from __future__ import annotations

import numpy as np

from . import jet as J
from .jet import Jet

__all__ = ["rx", "ry", "rz", "euler_xyz_matrix", "euler_xyz_angles", "module_angular_velocity",
           "angular_from_rotation_jet"]


def _cs(a):
    if isinstance(a, Jet):
        return J.cos(a), J.sin(a)
    a = np.asarray(a, dtype=float)
    return np.cos(a), np.sin(a)


def _mat(rows):
    """Assemble a (..., 3, 3) matrix from nine entries (arrays, jets or numbers)."""
    entries = [e for r in rows for e in r]
    if any(isinstance(e, Jet) for e in entries):
        js = [J.as_jet(e) for e in entries]
        shape = np.broadcast_shapes(*(j.shape for j in js))
        parts = []
        for attr in ("v", "d", "dd"):
            out = np.empty(shape + (9,))
            for k, j in enumerate(js):
                out[..., k] = getattr(j, attr)
            parts.append(out.reshape(shape + (3, 3)))
        return Jet(*parts)
    shape = np.broadcast_shapes(*(np.shape(e) for e in entries))
    out = np.empty(shape + (9,))
    for k, e in enumerate(entries):
        out[..., k] = e
    return out.reshape(shape + (3, 3))


def rx(a):
    """Rx(a) = [[1,0,0],[0,c,-s],[0,s,c]] (robot.md; the thesis' eq. 2.5 is corrected)."""
    c, s = _cs(a)
    z, o = 0.0 * c, 0.0 * c + 1.0
    return _mat([[o, z, z], [z, c, -s], [z, s, c]])


def ry(a):
    """Ry(a) = [[c,0,s],[0,1,0],[-s,0,c]]."""
    c, s = _cs(a)
    z, o = 0.0 * c, 0.0 * c + 1.0
    return _mat([[c, z, s], [z, o, z], [-s, z, c]])


def rz(a):
    """Rz(a) = [[c,-s,0],[s,c,0],[0,0,1]] (the thesis' eq. 2.7 is corrected)."""
    c, s = _cs(a)
    z, o = 0.0 * c, 0.0 * c + 1.0
    return _mat([[c, -s, z], [s, c, z], [z, z, o]])


def _mm(a, b):
    if isinstance(a, Jet) or isinstance(b, Jet):
        return J.matmul(a, b)
    return a @ b


def euler_xyz_matrix(psi, theta, phi):
    """R = Rx(ψ) Ry(θ) Rz(φ), the module orientation of robot.md (thesis eq. 2.8)."""
    return _mm(_mm(rx(psi), ry(theta)), rz(phi))


def euler_xyz_angles(R):
    """(ψ, θ, φ) with R = Rx(ψ)Ry(θ)Rz(φ): θ = asin R02, ψ = atan2(−R12, R22), φ = atan2(−R01, R00).

    Works on arrays and jets (exact derivatives). Unwrapping over time is the caller's job.
    """
    if isinstance(R, Jet):
        return (J.arctan2(-R[..., 1, 2], R[..., 2, 2]), J.arcsin(R[..., 0, 2]),
                J.arctan2(-R[..., 0, 1], R[..., 0, 0]))
    R = np.asarray(R)
    return (np.arctan2(-R[..., 1, 2], R[..., 2, 2]), np.arcsin(np.clip(R[..., 0, 2], -1, 1)),
            np.arctan2(-R[..., 0, 1], R[..., 0, 0]))


def module_angular_velocity(euler, euler_d, euler_dd):
    """Angular velocity and acceleration of a module from its Euler XYZ rates (thesis 3.3–3.6).

    ``euler``, ``euler_d``, ``euler_dd``: (..., 3) arrays of (ψ, θ, φ) and their derivatives.
    Returns ``(omega, alpha, omega_body, alpha_body)``: world-frame ω, α and the same in module axes
    (R^T ω, R^T α):
        ω = ψ̇ x̂₀ + θ̇ Rx(ψ) ŷ + φ̇ Rx(ψ) Ry(θ) ẑ,
        α = ψ̈ x̂₀ + θ̈ Rx(ψ) ŷ + φ̈ Rx(ψ) Ry(θ) ẑ + (ψ̇ x̂₀) × (θ̇ Rx(ψ) ŷ)
            + (ψ̇ x̂₀ + θ̇ Rx(ψ) ŷ) × (φ̇ Rx(ψ) Ry(θ) ẑ).
    """
    e, ed, edd = (np.asarray(a, dtype=float) for a in (euler, euler_d, euler_dd))
    psi, th, ph = e[..., 0], e[..., 1], e[..., 2]
    X = rx(psi)
    XY = X @ ry(th)
    ex = np.zeros(e.shape[:-1] + (3,))
    ex[..., 0] = 1.0
    ey = X[..., :, 1]
    ez = XY[..., :, 2]
    w1 = ed[..., 0, None] * ex
    w2 = ed[..., 1, None] * ey
    w3 = ed[..., 2, None] * ez
    omega = w1 + w2 + w3
    alpha = (edd[..., 0, None] * ex + edd[..., 1, None] * ey + edd[..., 2, None] * ez
             + np.cross(w1, w2) + np.cross(w1 + w2, w3))
    R = XY @ rz(ph)
    Rt = np.swapaxes(R, -1, -2)
    return omega, alpha, (Rt @ omega[..., None])[..., 0], (Rt @ alpha[..., None])[..., 0]


def angular_from_rotation_jet(R: Jet):
    """World angular velocity and acceleration of a frame whose orientation jet is R:
    [ω]× = Ṙ Rᵀ and [α]× = d/dt(Ṙ Rᵀ) = R̈ Rᵀ + Ṙ Ṙᵀ."""
    Rt = np.swapaxes(R.v, -1, -2)
    W = R.d @ Rt
    A = R.dd @ Rt + R.d @ np.swapaxes(R.d, -1, -2)
    omega = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)
    alpha = np.stack([A[..., 2, 1], A[..., 0, 2], A[..., 1, 0]], -1)
    return omega, alpha
