"""Position kinematics (kinematics.md steps 1-5): IK then FK on random reachable configurations,
frames, θ15 on level ground, and every out-of-reach case."""

from __future__ import annotations

import numpy as np
import pytest

import octopod
from octopod import kinematics as K
from octopod.errors import ReachError
from octopod.rotations import euler_xyz_matrix

from helpers import random_poses, standing


@pytest.fixture(scope="module")
def robot():
    return octopod.load_robot()


def random_reachable(robot, rng, n, tilt=np.radians(30)):
    """n random module poses (tilts up to ±tilt) with feet at random reachable targets."""
    poses, Rc = random_poses(rng, n, tilt)
    legs = robot.module_of_leg
    local = robot.neutral[None] + rng.uniform(-1, 1, (n, 8, 3)) * [0.08, 0.06, 0.06]
    feet = poses[:, legs, :3] + np.einsum("nlij,nlj->nli", Rc[:, legs], local)
    keep = (K.reach_margins(robot, poses, feet)["min"] > 1e-4).all(axis=1)
    return poses[keep], feet[keep]


def test_ik_then_fk_closes_everything_on_10000_random_configurations(robot):
    rng = np.random.default_rng(1)
    poses, feet = random_reachable(robot, rng, 16000)
    assert len(poses) >= 10000
    q = octopod.inverse_kinematics(robot, poses, feet)
    for k in K.ANGLES:
        assert np.isfinite(q[k]).all()
    fk = octopod.forward_kinematics(robot, poses, q)
    assert np.abs(fk.feet - feet).max() <= 1e-9
    assert fk.loop_position.max() <= 1e-9
    assert fk.loop_orientation.max() <= 1e-9
    # frame 17i is parallel to the world frame
    assert np.abs(fk.R["17"] - np.eye(3)).max() <= 1e-9
    # branches of kinematics.md: θ21 > 0, θ9 > 0, foot ahead of the leg plane's origin
    assert (q["q21"] > 0).all() and (q["q9"] > 0).all()
    u = np.einsum("nlji,nlj->nli", fk.R["2"], feet - fk.p["2"])
    assert (u[..., 0] > 0).all()
    # the foot lies at lateral offset d5 - d22 in frame 2i
    np.testing.assert_allclose(u[..., 1], np.broadcast_to(robot.g("d5") - robot.g("d22"),
                                                          u[..., 1].shape), atol=1e-12)
    # θ6 + θ9 + θ12 = θ19 + θ21 (mod 2π)
    d = q["q6"] + q["q9"] + q["q12"] - q["q19"] - q["q21"]
    assert np.abs(np.angle(np.exp(1j * d))).max() < 1e-12


def test_fk_detects_an_open_loop(robot):
    poses, feet = standing(robot, 2)
    q = octopod.inverse_kinematics(robot, poses, feet)
    q = dict(q)
    q["q12"] = q["q12"] + np.array([[0.0] * 8, [0.01] + [0.0] * 7])
    fk = octopod.forward_kinematics(robot, poses, q)
    assert fk.loop_position[0].max() < 1e-12
    assert fk.loop_position[1, 0] > 1e-3 and fk.loop_orientation[1, 0] > 1e-3


def test_theta15_is_zero_on_level_ground_with_level_modules(robot):
    rng = np.random.default_rng(2)
    n = 500
    poses, feet = standing(robot, n)
    poses[:, :, :2] += rng.uniform(-2, 2, (n, 2, 2))
    poses[:, :, 5] = rng.uniform(-np.pi, np.pi, (n, 2))      # heading: still level
    Rc = euler_xyz_matrix(0 * poses[..., 5], 0 * poses[..., 5], poses[..., 5])
    legs = robot.module_of_leg
    local = robot.neutral + rng.uniform(-0.05, 0.05, (n, 8, 3)) * [1, 1, 0]
    feet = poses[:, legs, :3] + np.einsum("nlij,nlj->nli", Rc[:, legs], local)
    feet[..., 2] = 0.0
    q = octopod.inverse_kinematics(robot, poses, feet)
    assert np.abs(q["q15"]).max() < 1e-12
    # ... and on a tilted module it is not
    poses[:, :, 3] = 0.05
    feet2 = feet.copy()
    q2 = octopod.inverse_kinematics(robot, poses, feet2)
    assert np.abs(q2["q15"]).max() > 0.05


def test_foot_angles_are_continuous_through_theta16_minus_90(robot):
    """kinematics.md step 5: θ16 may pass ±π/2; the solution stays continuous in time."""
    poses, feet = standing(robot, 400)
    # slide leg 3's foot outward then inward so its terminal link passes the vertical
    feet[:, 2, 1] += np.linspace(-0.04, 0.04, 400)
    q = octopod.inverse_kinematics(robot, poses, feet)
    q16 = q["q16"][:, 2]
    assert q16.min() < -np.pi / 2 < q16.max()
    for k in ("q15", "q16", "q17"):
        assert np.abs(np.diff(q[k][:, 2])).max() < 0.01, k
    assert K.foot_singular(q16).any() and not K.foot_singular(q16).all()
    fk = octopod.forward_kinematics(robot, poses, q)
    assert np.abs(fk.R["17"] - np.eye(3)).max() < 1e-9


def test_reach_margins_of_the_neutral_stance(robot):
    poses, feet = standing(robot)
    m = octopod.reach_margins(robot, poses, feet)
    assert set(m) == {"yaw", "chain19-21", "chain6-9", "min"}
    assert (m["min"] > 0.04).all()
    np.testing.assert_array_equal(m["min"], np.minimum.reduce([m["yaw"], m["chain19-21"],
                                                               m["chain6-9"]]))


def _unreachable(robot, leg, sample, n, target_local):
    poses, feet = standing(robot, n)
    feet[sample, leg - 1] = poses[sample, robot.module_of_leg[leg - 1], :3] + target_local
    return poses, feet


def test_out_of_reach_far_foot(robot):
    hip = robot.hip[4]
    poses, feet = _unreachable(robot, 5, 3, 6, hip + [0.0, 0.6, -0.17])
    t = np.arange(6) * 0.5
    with pytest.raises(ReachError) as e:
        octopod.inverse_kinematics(robot, poses, feet, t=t)
    err = e.value
    assert (err.leg, err.sample) == (5, 3) and err.distance > 0.1
    msg = str(err)
    assert "leg 5" in msg and "sample 3" in msg and "t = 1.5000 s" in msg
    assert "joint 19 -> joint 21 -> foot" in msg and "out of reach by" in msg and "mm" in msg
    m = octopod.reach_margins(robot, poses, feet)
    assert m["chain19-21"][3, 4] == pytest.approx(-err.distance)


def test_out_of_reach_foot_on_the_yaw_axis(robot):
    hip = robot.hip[1]
    poses, feet = _unreachable(robot, 2, 0, 2, hip + [0.005, 0.0, -0.15])
    with pytest.raises(ReachError) as e:
        octopod.inverse_kinematics(robot, poses, feet)
    assert e.value.leg == 2 and "yaw axis" in str(e.value)
    assert e.value.distance == pytest.approx(abs(robot.g("d5")[1] - robot.g("d22")[1]) - 0.005)


def test_out_of_reach_upper_chain(robot):
    """A target the lower chain reaches but the chain joint 6 -> 9 -> 12 does not."""
    rng = np.random.default_rng(3)
    n = 20000
    poses, feet = standing(robot, n)
    local = robot.hip[0] + rng.uniform([-0.1, 0.0, -0.35], [0.4, 0.4, 0.1], (n, 3))
    feet[:, 0] = poses[:, 0, :3] + local
    m = octopod.reach_margins(robot, poses, feet)
    sel = np.flatnonzero((m["yaw"][:, 0] > 0) & (m["chain19-21"][:, 0] > 0)
                         & (m["chain6-9"][:, 0] < -1e-3))
    assert sel.size
    k = int(sel[0])
    with pytest.raises(ReachError) as e:
        octopod.inverse_kinematics(robot, poses[k:k + 1], feet[k:k + 1])
    assert e.value.leg == 1 and "joint 6 -> joint 9 -> joint 12" in str(e.value)
    assert e.value.distance == pytest.approx(-m["chain6-9"][k, 0])
