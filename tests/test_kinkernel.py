"""The compiled joint kinematics (issue 12, ``octopod._kinkernel``) against its NumPy reference
twin (``leg_jets(kernel="numpy")``: :func:`octopod.kinematics._ik` on jets): angles, rates,
accelerations, reach margins, singularity measures and module frames agree to 1e-12 relative on
the default scenario, on a wavy sloped surface and on thousands of random tilted configurations
of every knee branch; the reach and singularity errors are the same; unwrapping is the same; and
the compiled rates agree with finite differences of the compiled angles."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import octopod
from octopod import kinematics as K
from octopod.errors import ReachError, SingularityError
from octopod.jet import Jet
from octopod.kinematics import ANGLES, MotionState, leg_jets, leg_kinematics
from octopod.scenario import build_motion, load_scenario, robot_for

from helpers import (assert_rates_match_differences, random_poses, reachable_motions, standing,
                     waves)

TOL = 1e-12
MARGINS = ("yaw", "chain19-21", "chain6-9")
EXTRAS = ("sin21", "sin9", "yaw_cos")


@pytest.fixture(scope="module")
def robot():
    return octopod.load_robot()


def rel_err(got, ref, axis=0):
    """|got − ref| relative to |ref| plus the mean |ref| of its column (a leg over the samples:
    the scale of that quantity there, so that a value crossing zero is not divided by ~0)."""
    ref = np.asarray(ref)
    scale = np.abs(ref) + np.abs(ref).mean(axis=axis, keepdims=True)
    err = np.abs(np.asarray(got) - ref)
    return np.where(err == 0.0, 0.0, err / np.where(scale > 0, scale, np.inf))


def assert_agree(got, ref, tol=TOL, where=None, what="", weight=1.0):
    e = rel_err(got, ref) * weight
    if where is not None:
        e = e[where]
    assert np.isfinite(np.asarray(ref)).all(), what
    assert e.max(initial=0.0) <= tol, (what, e.max())


def numpy_raw(robot, state):
    """The NumPy twin's angles (not unwrapped), margins and extras, unchecked."""
    pc, Rc = K.module_jets(*tuple(state)[:3])
    F = Jet(*(np.asarray(a, float) for a in tuple(state)[3:]))
    with np.errstate(invalid="ignore", divide="ignore"):
        return K._ik(robot, K._legs_of(robot, pc), K._legs_of(robot, Rc), F, check=False)


def compare_raw(robot, state, where=None):
    """Compiled against NumPy before unwrapping: (NumPy angles, NumPy extras, A, wraps)."""
    A, wraps, margins, extras, pc, Rc, flags = K._ik_compiled(robot, *state)
    q, m, x = numpy_raw(robot, state)
    # the kernel's flags: whether the checks have anything to find
    np.testing.assert_array_equal(flags.astype(bool), [(margins[k] < 0).any() for k in MARGINS]
                                  + [(np.abs(extras[k]) < K.SINGULAR_TOL).any() for k in EXTRAS])
    for i, k in enumerate(ANGLES):
        for c, part in enumerate(("v", "d", "dd")):
            assert_agree(A[i, c], getattr(q[k], part), where=where, what=(k, part))
    for k in MARGINS:
        assert_agree(margins[k], m[k], what=k)
    for k in EXTRAS:
        assert_agree(extras[k], x[k], what=k)
    # the module frames: pc is the poses' own columns, Rc its rotation jets
    pr, Rr = K.module_jets(*tuple(state)[:3])
    for part in ("v", "d", "dd"):
        np.testing.assert_array_equal(getattr(pc, part), getattr(pr, part))
        assert np.abs(getattr(Rc, part) - getattr(Rr, part)).max() <= \
            TOL * max(1.0, np.abs(getattr(Rr, part)).max())
    return q, x, A, wraps


def compare_leg_jets(robot, state, t=None, weight=1.0):
    """leg_kinematics compiled against NumPy (unwrapped angles, margins, module jets); the
    angles' relative differences times ``weight`` to 1e-12."""
    a = leg_kinematics(robot, state, t=t)
    b = leg_kinematics(robot, state, t=t, kernel="numpy")
    assert isinstance(a, K.LegKinematics)
    for k in ANGLES:
        for part in ("v", "d", "dd"):
            x, y = getattr(a.angles[k], part), getattr(b.angles[k], part)
            assert x.shape == y.shape == (len(state), robot.n_legs)
            assert_agree(x, y, what=(k, part), weight=weight)
    assert set(a.margins) == set(b.margins) == set(MARGINS)
    for k in MARGINS:
        assert_agree(a.margins[k], b.margins[k], what=k)
    for part in ("v", "d", "dd"):
        np.testing.assert_array_equal(getattr(a.pc, part), getattr(b.pc, part))
        np.testing.assert_allclose(getattr(a.Rc, part), getattr(b.Rc, part), rtol=0, atol=1e-14)
    return a, b


def test_the_kernel_is_built_and_checks_its_arrays():
    assert K._kinkernel is not None        # `pip install -e .` builds it
    assert K._kinkernel.GEO[:3] == ("dx", "dy", "dz")
    e = np.empty
    good = [e((4, 2, 6))] * 3 + [e((4, 8, 3))] * 3 + [
        np.zeros(8, np.intc), e((8, 13)), 1, 1, e((9, 3, 4, 8)), e((3, 4, 2, 3, 3)),
        e((3, 4, 8)), e((3, 4, 8)), np.zeros(9, np.uint8), 1e-3, np.zeros(6, np.uint8)]
    K._kinkernel.leg_jets(*good)
    for i, bad in ((5, e((4, 8, 2))), (1, e((3, 2, 6))), (11, e((3, 4, 2, 3, 2))),
                   (6, np.full(8, 2, np.intc))):
        with pytest.raises(ValueError):
            K._kinkernel.leg_jets(*good[:i], bad, *good[i + 1:])


@pytest.mark.parametrize("scenario", ["default", "waves"])
def test_compiled_agrees_with_numpy_on_a_scenario(robot, scenario, tmp_path):
    """Every sample of the default run (40 s at its 100 Hz) and of a wavy path over a sloped,
    curved surface (modules tilted, θ15 ≠ 0)."""
    if scenario == "default":
        sc = load_scenario()
    else:
        p = tmp_path / "w.toml"
        p.write_text(waves(20.0, 100.0))
        sc = load_scenario(p)
    robot = robot_for(sc)
    m = build_motion(sc, robot)
    state = m.state
    assert len(state) >= 2000
    if scenario == "waves":
        assert np.abs(state.poses[..., 3:5]).max() > 0.01       # tilted modules
    q, x, _, _ = compare_raw(robot, state)
    a, b = compare_leg_jets(robot, state, t=m.t)
    # the rates are not all zero: the comparison compares something
    assert np.abs(b.angles["q2"].d).max() > 1e-3 and np.abs(b.angles["q21"].dd).max() > 1e-3
    if scenario == "waves":
        assert np.abs(b.angles["q15"].v).max() > 1e-3


def random_states(robot, rng, n, tilt=np.radians(30), candidates=24, min_margin=1e-3):
    """n random module poses (position in a 2 m box, tilts up to ±tilt, any heading), each foot
    the first of ``candidates`` random targets around its hip that the leg reaches with this
    robot's branches (margin > ``min_margin``), and random rates and accelerations of both:
    a MotionState of the samples where every leg found one."""
    poses, Rc = random_poses(rng, n, tilt)
    legs = robot.module_of_leg
    side = np.sign(robot.hip[:, 1])[:, None] * [0, 1, 0] + [1, 0, 1]
    local = robot.hip[None, None] + side * rng.uniform([-0.1, 0.05, -0.35], [0.35, 0.35, 0.05],
                                                       (candidates, n, 8, 3))
    feet = poses[None, :, legs, :3] + np.einsum("nlij,knlj->knli", Rc[:, legs], local)
    margin = K.reach_margins(robot, np.broadcast_to(poses, (candidates,) + poses.shape)
                             .reshape(-1, 2, 6), feet.reshape(-1, 8, 3))["min"]
    ok = (margin.reshape(candidates, n, 8) > min_margin)
    first = np.argmax(ok, axis=0)                                    # (n, 8)
    chosen = np.take_along_axis(feet, first[None, ..., None], 0)[0]
    keep = ok.any(axis=0).all(axis=1)
    poses, feet = poses[keep], chosen[keep]
    return MotionState(poses, rng.normal(0, 0.3, poses.shape), rng.normal(0, 1.0, poses.shape),
                       feet, rng.normal(0, 0.3, feet.shape), rng.normal(0, 1.0, feet.shape))


@pytest.mark.parametrize("knees", [(1, 1), (1, -1), (-1, 1), (-1, -1)])
def test_compiled_agrees_with_numpy_on_random_configurations(robot, knees):
    """Several thousand random tilted configurations of each branch pair (kinematics.md: the
    branches are a model setting), with random rates and accelerations.  Where the problem is
    well conditioned (s, the least of |sin θ21|, |sin θ9| and |cos θ16|, above 0.3: most samples)
    to 1e-12 relative; nearer a stretched or folded sub-chain or the foot's Euler singularity
    (s down to ~0.004 here) both twins amplify their round-off of the inputs (the rotation and the
    foot in module axes, summed in different orders) by the problem's own condition, and agree
    to 1e-12 relative times 1/s²."""
    r = dataclasses.replace(robot, knee21=knees[0], knee9=knees[1])
    state = random_states(r, np.random.default_rng(20 + knees[0] + 3 * knees[1]), 4000)
    assert len(state) >= 3000
    qn, mn, xn = numpy_raw(r, state)
    s = np.minimum.reduce([np.abs(xn["sin21"]), np.abs(xn["sin9"]),
                           np.abs(np.cos(qn["q16"].v))])
    good = s > 0.3
    assert good.mean() > 0.75 and (s < 0.03).sum() >= 5
    compare_raw(r, state, where=good)
    A, wraps, margins, extras, _, _, _ = K._ik_compiled(r, *state)
    for i, k in enumerate(ANGLES):
        for c, part in enumerate(("v", "d", "dd")):
            e = rel_err(A[i, c], getattr(qn[k], part)) * s ** 2
            assert e.max() <= TOL, (k, part, e.max())
    # the branches are the robot's
    assert (np.sign(A[ANGLES.index("q21"), 0]) == knees[0]).all()
    assert (np.sign(A[ANGLES.index("q9"), 0]) == knees[1]).all()
    # as a "time series" these jump: the unwrapping path is exercised, the same both ways
    assert wraps.any()
    compare_leg_jets(r, state, weight=s ** 2)


def test_unwrapping_is_the_same(robot):
    """_unwrap_flagged gives exactly _unwrap's values (signed zeros too), and the kernel's wrap
    flags are exactly "some step not below π" (np.unwrap's own test)."""
    rng = np.random.default_rng(7)
    cases = [random_states(robot, rng, 400), build_motion(load_scenario(), robot).state]
    poses, feet = standing(robot, 50)          # level: θ15 is a signed zero
    z = np.zeros_like(feet)
    cases.append(MotionState(poses, 0 * poses, 0 * poses, feet, z, z))
    cases.append(MotionState(poses[:1], 0 * poses[:1], 0 * poses[:1], feet[:1], z[:1], z[:1]))
    for state in cases:
        A, wraps, *_ = K._ik_compiled(robot, *state)
        steps = np.abs(np.diff(A[:, 0], axis=1))
        np.testing.assert_array_equal(wraps.astype(bool), ~(steps < np.pi).all(axis=(1, 2)))
        ref = K._unwrap({k: Jet(A[i, 0].copy(), A[i, 1], A[i, 2]) for i, k in enumerate(ANGLES)})
        got = K._unwrap_flagged(A.copy(), wraps)
        for k in ANGLES:
            for part in ("v", "d", "dd"):
                x, y = getattr(got[k], part), getattr(ref[k], part)
                np.testing.assert_array_equal(x, y)
                np.testing.assert_array_equal(np.signbit(x), np.signbit(y))
    assert np.signbit(K._ik_compiled(robot, *cases[2])[0][ANGLES.index("q15"), 0]).any()


def _both(robot, poses, feet, t=None, offset=0, pd=None, **kw):
    """The error (type, message, leg, sample) each kernel raises on these poses and feet."""
    z, zp = np.zeros_like(feet), np.zeros_like(poses)
    out = []
    for kernel in ("compiled", "numpy"):
        with pytest.raises((ReachError, SingularityError)) as e:
            leg_jets(robot, poses, zp if pd is None else pd, zp, feet, z, z, t=t, offset=offset,
                     kernel=kernel, **kw)
        out.append((type(e.value), str(e.value), e.value.leg, e.value.sample))
    assert out[0] == out[1]
    return out[0]


def test_the_same_reach_errors(robot):
    n = 6
    t = np.arange(n) * 0.5
    # far foot (chain 19 -> 21 -> foot) on leg 5 at sample 3
    poses, feet = standing(robot, n)
    feet[3, 4] = poses[3, 1, :3] + robot.hip[4] + [0.0, 0.6, -0.17]
    kind, msg, leg, sample = _both(robot, poses, feet, t=t, offset=100)
    assert (kind, leg, sample) == (ReachError, 5, 103) and "joint 19 -> joint 21" in msg
    # the yaw check comes first over all samples: a foot on leg 2's yaw axis at a later sample
    feet[5, 1] = poses[5, 0, :3] + robot.hip[1] + [0.005, 0.0, -0.15]
    kind, msg, leg, sample = _both(robot, poses, feet, t=t)
    assert (leg, sample) == (2, 5) and "yaw axis" in msg
    # two legs out of reach at the same sample: the worse one is named
    poses, feet = standing(robot, n)
    feet[2, 0] = poses[2, 0, :3] + robot.hip[0] + [0.0, 0.5, -0.17]
    feet[2, 6] = poses[2, 1, :3] + robot.hip[6] + [0.0, -0.7, -0.17]
    kind, msg, leg, sample = _both(robot, poses, feet)
    assert (leg, sample) == (7, 2)
    # the upper chain 6 -> 9 -> 12 alone out of reach
    rng = np.random.default_rng(3)
    m = 20000
    poses, feet = standing(robot, m)
    feet[:, 0] = poses[:, 0, :3] + robot.hip[0] + rng.uniform([-0.1, 0.0, -0.35],
                                                              [0.4, 0.4, 0.1], (m, 3))
    mg = K.reach_margins(robot, poses, feet)
    k = int(np.flatnonzero((mg["yaw"][:, 0] > 0) & (mg["chain19-21"][:, 0] > 0)
                           & (mg["chain6-9"][:, 0] < -1e-3))[0])
    p5, f5 = standing(robot, 5)
    f5[3, 0] = feet[k, 0]
    kind, msg, leg, sample = _both(robot, p5, f5)
    assert (leg, sample) == (1, 3) and "joint 6 -> joint 9 -> joint 12" in msg


def test_the_same_singularity_errors(robot):
    """Leg 6's lower chain stretched to its reach limit at sample 2 (test_rates' case)."""
    poses, feet = standing(robot, 4)
    g = robot.g
    joint19 = np.array([g("d4")[5], 0, g("d3")[5] - g("d18")[5]])
    reach = g("d20")[5] + g("d14")[5] - 1e-9
    e = g("d5")[5] - g("d22")[5]
    local2 = joint19 + reach * np.array([np.cos(-0.6), 0, np.sin(-0.6)])
    c, s = np.cos(-np.pi / 2), np.sin(-np.pi / 2)
    feet[2, 5] = poses[2, 1, :3] + robot.hip[5] + [c * local2[0] - s * e,
                                                   s * local2[0] + c * e, local2[2]]
    kind, msg, leg, sample = _both(robot, poses, feet, t=np.arange(4) * 0.1, offset=7)
    assert (kind, leg, sample) == (SingularityError, 6, 9) and "θ21" in msg
    # a tolerance of the caller's: the neutral stance is "singular" at |sin| < 0.99
    poses, feet = standing(robot, 3)
    kind, msg, leg, sample = _both(robot, poses, feet, singular_tol=0.99)
    assert kind == SingularityError and sample == 0


def test_non_finite_input_gives_the_same_nans(robot):
    poses, feet = standing(robot, 5)
    feet[3, 2, 0] = np.nan
    z, zp = np.zeros_like(feet), np.zeros_like(poses)
    a = leg_jets(robot, poses, zp, zp, feet, z, z)
    with np.errstate(invalid="ignore"):
        b = leg_jets(robot, poses, zp, zp, feet, z, z, kernel="numpy")
    for k in ANGLES:
        np.testing.assert_array_equal(np.isnan(a.angles[k].v), np.isnan(b.angles[k].v))
        assert np.isnan(a.angles[k].v[3, 2]) and np.isfinite(a.angles[k].v[:3]).all()


def test_compiled_rates_agree_with_finite_differences(robot):
    """An independent check of the compiled derivatives: 4th-order central differences of the
    compiled angles on smooth random trajectories (tilted modules, moving feet)."""
    rng = np.random.default_rng(11)
    count, k = 60, 6
    motion, t = reachable_motions(robot, rng, count, k, 3.0)
    kin = leg_jets(robot, *motion.at(t), kernel="compiled")
    h = 1e-3
    qs = {}
    for s in (-2, -1, 0, 1, 2):
        p, pd, pdd, f, fd, fdd = motion.at(t + s * h)
        qs[s] = leg_jets(robot, p, 0 * pd, 0 * pdd, f, 0 * fd, 0 * fdd).angles
    ok_foot = np.abs(np.cos(kin.angles["q16"].v)) > 0.3
    assert ok_foot.mean() > 0.2
    q = {s: {a: qs[s][a].v for a in ANGLES} for s in qs}
    assert_rates_match_differences(q, lambda a: (kin.angles[a].d, kin.angles[a].dd), ok_foot,
                                   count, k, h)


def test_an_unknown_kernel_is_refused(robot):
    poses, feet = standing(robot, 2)
    z, zp = np.zeros_like(feet), np.zeros_like(poses)
    with pytest.raises(ValueError, match="kernel"):
        leg_jets(robot, poses, zp, zp, feet, z, z, kernel="fortran")
