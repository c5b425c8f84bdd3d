"""Exact joint rates (kinematics.md, "Velocity and acceleration") against finite differences of
the position kinematics, and the module angular-velocity helper."""

from __future__ import annotations

import numpy as np
import pytest

import octopod
from octopod import kinematics as K
from octopod.errors import SingularityError
from octopod.rotations import euler_xyz_matrix

from helpers import assert_rates_match_differences, reachable_motions, standing


@pytest.fixture(scope="module")
def robot():
    return octopod.load_robot()


def test_rates_match_finite_differences_on_200_smooth_trajectories(robot):
    rng = np.random.default_rng(10)
    count, k = 200, 8
    motion, t = reachable_motions(robot, rng, count, k, 4.0)
    p, pd, pdd, f, fd, fdd = motion.at(t)
    assert np.abs(p[..., 3:5]).max() <= np.radians(20)
    rates = octopod.joint_rates(robot, p, pd, pdd, f, fd, fdd,
                                q=octopod.inverse_kinematics(robot, p, f, unwrap=False))
    h = 1e-3
    q = {s: octopod.inverse_kinematics(robot, *motion.at(t + s * h)[::3][:2], unwrap=False)
         for s in (-2, -1, 0, 1, 2)}
    ok_foot = np.abs(np.cos(q[0]["q16"])) > 0.3
    assert ok_foot.mean() > 0.2
    assert set(q[0]) == set(K.ANGLES)
    assert_rates_match_differences(q, lambda a: (rates[f"{a}_d"], rates[f"{a}_dd"]), ok_foot,
                                   count, k, h)


def test_theta15_rates_vanish_when_a_module_translates_over_level_ground(robot):
    n = 50
    poses, feet = standing(robot, n)
    t = np.linspace(0, 1, n)
    poses[:, :, 0] += 0.03 * np.sin(t)[:, None]
    poses[:, :, 1] += 0.02 * np.cos(2 * t)[:, None]
    pd = np.zeros_like(poses)
    pd[:, :, 0] = 0.03 * np.cos(t)[:, None]
    pd[:, :, 1] = -0.04 * np.sin(2 * t)[:, None]
    pdd = np.zeros_like(poses)
    pdd[:, :, 0] = -0.03 * np.sin(t)[:, None]
    pdd[:, :, 1] = -0.08 * np.cos(2 * t)[:, None]
    z = np.zeros_like(feet)
    r = octopod.joint_rates(robot, poses, pd, pdd, feet, z, z)
    assert np.abs(r["q15_d"]).max() < 1e-14 and np.abs(r["q15_dd"]).max() < 1e-14
    assert np.abs(r["q2_d"]).max() > 1e-3           # the rest of the leg does move


def test_singular_configuration_is_reported(robot):
    poses, feet = standing(robot, 4)
    # stretch the lower chain of leg 6 at sample 2 exactly to its reach limit
    hip = robot.hip[5]
    g = robot.g
    joint19 = np.array([g("d4")[5], 0, g("d3")[5] - g("d18")[5]])
    reach = g("d20")[5] + g("d14")[5] - 1e-9
    e = g("d5")[5] - g("d22")[5]
    direction = np.array([np.cos(-0.6), 0, np.sin(-0.6)])
    local2 = joint19 + reach * direction
    # frame 2i of a right leg pointing along -y: x2 = -y, y2 = x
    q2 = -np.pi / 2
    c, s = np.cos(q2), np.sin(q2)
    local = hip + np.array([c * local2[0] - s * e, s * local2[0] + c * e, local2[2]])
    feet[2, 5] = poses[2, 1, :3] + local
    z = np.zeros_like(feet)
    zp = np.zeros_like(poses)
    with pytest.raises(SingularityError) as err:
        octopod.joint_rates(robot, poses, zp, zp, feet, z, z, t=np.arange(4) * 0.1)
    assert err.value.leg == 6 and err.value.sample == 2
    assert "leg 6, sample 2 (t = 0.2000 s)" in str(err.value) and "θ21" in str(err.value)


def test_rates_check_the_position_solution(robot):
    poses, feet = standing(robot, 2)
    q = octopod.inverse_kinematics(robot, poses, feet)
    q = dict(q, q6=q["q6"] + 0.1)
    z, zp = np.zeros_like(feet), np.zeros_like(poses)
    with pytest.raises(ValueError, match="q6"):
        octopod.joint_rates(robot, poses, zp, zp, feet, z, z, q=q)


def test_module_angular_velocity_matches_rotation_derivative():
    rng = np.random.default_rng(4)
    n = 300
    e0 = rng.uniform(-0.6, 0.6, (n, 3))
    w = rng.uniform(-2, 2, (n, 3))
    ph = rng.uniform(0, 6, (n, 3))
    ang = lambda t: e0 + 0.3 * np.sin(w * t + ph)  # noqa: E731
    t, h = 0.7, 1e-5
    e = ang(t)
    ed = 0.3 * w * np.cos(w * t + ph)
    edd = -0.3 * w * w * np.sin(w * t + ph)
    omega, alpha, omega_b, alpha_b = octopod.module_angular_velocity(e, ed, edd)
    R = lambda t: euler_xyz_matrix(*ang(t).T)  # noqa: E731
    Rd = (R(t + h) - R(t - h)) / (2 * h)
    W = Rd @ np.swapaxes(R(t), 1, 2)
    np.testing.assert_allclose(W, -np.swapaxes(W, 1, 2), atol=1e-8)
    np.testing.assert_allclose(np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], 1), omega,
                               atol=1e-8)
    # α is the derivative of ω
    wp = octopod.module_angular_velocity(ang(t + h), 0.3 * w * np.cos(w * (t + h) + ph), edd)[0]
    wm = octopod.module_angular_velocity(ang(t - h), 0.3 * w * np.cos(w * (t - h) + ph), edd)[0]
    np.testing.assert_allclose((wp - wm) / (2 * h), alpha, atol=1e-7)
    # module axes
    Rt = np.swapaxes(R(t), 1, 2)
    np.testing.assert_allclose(omega_b, np.einsum("nij,nj->ni", Rt, omega), atol=1e-14)
    np.testing.assert_allclose(alpha_b, np.einsum("nij,nj->ni", Rt, alpha), atol=1e-13)
