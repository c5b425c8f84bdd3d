"""Shared test fixtures: smooth random motions of modules and feet with analytic derivatives."""

from __future__ import annotations

import numpy as np

import octopod


def standing(robot, n=1, height=None):
    """Level modules at the neutral height, feet at their neutral positions: (poses, feet)."""
    h = robot.height if height is None else height
    poses = np.zeros((n, 2, 6))
    poses[:, :, 2] = h
    poses[:, 1, 0] = robot.s1[0] - robot.s2[0]
    feet = poses[:, robot.module_of_leg, :3] + robot.neutral[None]
    feet[..., 2] = 0.0
    return poses, feet


def scenario_system(tmp_path=None, text=None, every=1):
    """A scenario (the default, or ``text`` written to tmp_path), its motion every ``every``
    samples and the Newton–Euler system there: (sc, robot, motion, slice, kin, system)."""
    from octopod import dynamics as D
    from octopod.kinematics import leg_kinematics
    from octopod.scenario import build_motion, load_scenario, robot_for

    if text is None:
        sc = load_scenario()
    else:
        p = tmp_path / "s.toml"
        p.write_text(text)
        sc = load_scenario(p)
    robot = robot_for(sc)
    m = build_motion(sc, robot)
    sl = slice(None, None, every)
    state = m.state.take(sl)
    kin = leg_kinematics(robot, state)
    system = D.assemble(robot, state, m.contact[sl], gravity=sc.gravity, kin=kin,
                        normals=m.surface.normal(state.feet))
    return sc, robot, m, sl, kin, system


def waves(duration, rate, extra=""):
    """A scenario: a wavy path over a sine surface (z solved on the surface)."""
    return ('name = "waves"\n[surface]\nf = "z - 0.03*sin(2*x) * cos(1.5*y)"\n'
            '[path]\nx = "gamma"\ny = "0.3*sin(0.5*gamma)"\ngamma = [0.0, 2.5]\n'
            f"duration = {duration}\n[sampling]\nrate = {rate}\n{extra}")


class SmoothMotion:
    """Module poses and feet as sums of sinusoids in t, with exact derivatives.

    x(t) = x0 + Σ_k A_k sin(w_k t + f_k): the module pose (tilts up to ``tilt``) and each foot
    oscillating around its neutral position by up to ``foot_amp`` metres.
    """

    def __init__(self, robot, rng, count, tilt=np.radians(20), foot_amp=0.03, body_amp=0.02,
                 harmonics=2):
        self.robot = robot
        poses0, feet0 = standing(robot, count)
        # give each trajectory a random base tilt; feet follow the tilted module frame
        base = poses0.copy()
        base[:, :, 3:] = rng.uniform(-0.5, 0.5, (count, 2, 3)) * tilt
        base[:, :, 5] = rng.uniform(-np.pi, np.pi, (count, 1))
        Rc = octopod.rotations.euler_xyz_matrix(base[..., 3], base[..., 4], base[..., 5])
        legs = robot.module_of_leg
        feet = base[:, legs, :3] + np.einsum("nlij,lj->nli", Rc[:, legs], robot.neutral)
        self.x0 = np.concatenate([base.reshape(count, 12), feet.reshape(count, 24)], 1)
        amp = np.concatenate([np.r_[np.full(3, body_amp), np.full(3, 0.5 * tilt)]] * 2
                             + [np.full(24, foot_amp)])
        self.A = rng.uniform(-1, 1, (count, harmonics, 36)) * amp / harmonics
        self.w = rng.uniform(0.5, 2.0, (count, harmonics, 36))
        self.f = rng.uniform(0, 2 * np.pi, (count, harmonics, 36))

    def take(self, idx):
        """The trajectories idx only."""
        out = object.__new__(SmoothMotion)
        out.robot = self.robot
        out.x0, out.A, out.w, out.f = (a[idx] for a in (self.x0, self.A, self.w, self.f))
        return out

    def at(self, t):
        """Values and derivatives at times t (count, K): poses, poses_d, poses_dd, feet, d, dd."""
        t = np.asarray(t)[..., None, None]       # (count, K, 1, 1)
        A, w, f = (a[:, None] for a in (self.A, self.w, self.f))   # (count, 1, H, 36)
        arg = w * t + f
        x = self.x0[:, None] + (A * np.sin(arg)).sum(-2)
        xd = (A * w * np.cos(arg)).sum(-2)
        xdd = (-A * w * w * np.sin(arg)).sum(-2)
        out = []
        for a in (x, xd, xdd):
            a = a.reshape(-1, 36)
            out.append((a[:, :12].reshape(-1, 2, 6), a[:, 12:].reshape(-1, 8, 3)))
        (p, fp), (pd, fd), (pdd, fdd) = out
        return p, pd, pdd, fp, fd, fdd


def random_poses(rng, n, tilt):
    """n random pairs of module poses (n, 2, 6): positions in a 2 m box, tilts up to ±tilt, any
    heading; and their rotation matrices (n, 2, 3, 3)."""
    poses = np.zeros((n, 2, 6))
    poses[..., :3] = rng.uniform(-1, 1, (n, 2, 3))
    poses[..., 3:5] = rng.uniform(-tilt, tilt, (n, 2, 2))
    poses[..., 5] = rng.uniform(-np.pi, np.pi, (n, 2))
    return poses, octopod.rotations.euler_xyz_matrix(poses[..., 3], poses[..., 4], poses[..., 5])


def reachable_motions(robot, rng, count, samples, duration, tilt=np.radians(20)):
    """``count`` :class:`SmoothMotion` trajectories whose every leg stays more than 2 mm inside
    its reach over [0, duration] (the first of twice as many candidates that do), and their
    sample times (count, samples) on that interval."""
    motion = SmoothMotion(robot, rng, 2 * count, tilt=tilt)
    t = np.tile(np.linspace(0.0, duration, 4 * samples), (2 * count, 1))
    p, _, _, f, _, _ = motion.at(t)
    margin = octopod.reach_margins(robot, p, f)["min"].reshape(2 * count, -1).min(1)
    motion = motion.take(np.flatnonzero(margin > 2e-3)[:count])
    assert len(motion.x0) == count
    return motion, np.tile(np.linspace(0.0, duration, samples), (count, 1))


def assert_rates_match_differences(q, rates, ok_foot, count, k, h):
    """Exact rates agree with 4th-order central differences of the angles: q {s: {angle: values
    (count·k, 8)}} at the times t + s h, s = −2 … 2; rates(angle) → (rate, acceleration); the
    foot's Euler angles compared only where ``ok_foot`` (|cos θ16| not small).  Each relative to
    its trajectory's scale of that rate: 1e-6 for rates, 1e-5 for accelerations."""
    for a in q[0]:
        d = {s: np.angle(np.exp(1j * (q[s][a] - q[0][a]))) for s in q}  # continuous differences
        fd1 = (-d[2] + 8 * d[1] - 8 * d[-1] + d[-2]) / (12 * h)
        fd2 = (-d[2] + 16 * d[1] + 16 * d[-1] - d[-2]) / (12 * h * h)
        m = ok_foot if a in ("q15", "q16", "q17") else np.ones_like(ok_foot)
        e1, e2 = rates(a)
        s1 = np.maximum(np.abs(e1).reshape(count, k, 8).max(1, keepdims=True), 1e-3)
        s2 = np.maximum(np.abs(e2).reshape(count, k, 8).max(1, keepdims=True), 1e-3)
        r1 = (np.abs(fd1 - e1).reshape(count, k, 8) / s1).reshape(-1, 8)[m]
        r2 = (np.abs(fd2 - e2).reshape(count, k, 8) / s2).reshape(-1, 8)[m]
        assert r1.max() <= 1e-6, (a, r1.max())
        assert r2.max() <= 1e-5, (a, r2.max())


def assert_results_finite(res):
    """Every column of a results table (read from CSV) finite, except ``leg{i}_friction_use``
    (issue 15), which is NaN (an empty CSV field) exactly where the leg swings."""
    for k, v in res.items():
        if "_friction_use" in k:
            leg = k[:k.index("_")]
            assert (np.equal(v, None) == (res[f"{leg}_contact"] == 0)).all(), k
            continue
        assert np.isfinite(v).all(), k


def assert_mu_tight(A, b, normals, contact, mu, label=None):
    """The needed friction ``mu`` of one sample and mode is tight on the full problem (A x = b,
    Clarabel): feasible at μ (1 + 1e-6), infeasible at μ (1 − 1e-3) (issue 15)."""
    from octopod.constrained import clarabel_feasible
    stance = np.flatnonzero(contact)
    ok = clarabel_feasible(A, b, normals, stance, mu * (1 + 1e-6))
    no = clarabel_feasible(A, b, normals, stance, mu * (1 - 1e-3))
    assert ok[0] in ("Solved", "AlmostSolved") and no[0] == "PrimalInfeasible", (label, mu)


def alive(pid):
    """Whether process ``pid`` exists and is not a zombie (Linux /proc)."""
    from pathlib import Path
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_gone(pids, seconds=10):
    """Wait up to ``seconds`` for the processes ``pids`` to end; whether none is alive."""
    import time
    deadline = time.monotonic() + seconds
    while any(alive(k) for k in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return not any(alive(k) for k in pids)
