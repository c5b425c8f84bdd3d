"""Path following (trajectory.md): timing, module poses, gait and feet."""

from __future__ import annotations

import numpy as np
import pytest

import octopod
from octopod.errors import PathError, ScenarioError
from octopod.path import quintic
from octopod.scenario import build_motion, load_scenario, robot_for, sample_times

from helpers import waves


def scenario(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return load_scenario(p)


CIRCLE = """
name = "circle-tilted"
[surface]
f = "z - 0.2*x - 0.1*y"
[path]
x = "1.2*cos(gamma)"
y = "1.2*sin(gamma)"
gamma = [0.0, 2.0]
duration = 30.0
[sampling]
rate = 20.0
"""

WAVES = waves(30.0, 20.0, "[gait]\ntiming = \"time\"\nperiod = 4.0\nswing_inclination = 0.3\n")


@pytest.fixture(scope="module")
def default_motion():
    sc = load_scenario()
    return sc, build_motion(sc, robot_for(sc))


def test_default_module1_follows_the_quintic_profile(default_motion):
    sc, m = default_motion
    tau = m.t / sc.duration
    u, ud, udd = quintic(tau)
    L = 3.0
    assert np.abs(m.poses[:, 0, 0] - L * u).max() <= 1e-12
    assert np.abs(m.poses_d[:, 0, 0] - L * ud / sc.duration).max() <= 1e-12
    assert np.abs(m.poses_dd[:, 0, 0] - L * udd / sc.duration ** 2).max() <= 1e-12
    assert np.abs(m.poses[:, 0, 2] - sc.height).max() <= 1e-15
    # arc length, and γ(t) inverts it to 1e-9 L
    assert m.timing.length == pytest.approx(3.0, rel=1e-14)
    s = m.timing.profile(m.t)[0]
    assert np.abs(m.timing.arc(m.gamma[:, 0]) - s).max() <= 1e-9 * m.timing.length
    # module 2 trails 0.5 m behind, level
    np.testing.assert_allclose(m.poses[:, 1, 0], m.poses[:, 0, 0] - 0.5, atol=1e-12)
    assert np.abs(m.poses[:, :, 3:]).max() < 1e-12


@pytest.mark.parametrize("text", [CIRCLE, WAVES], ids=["circle-on-tilted-plane", "sine-surface"])
def test_curved_paths(tmp_path, text):
    sc = scenario(tmp_path, text)
    robot = robot_for(sc)
    m = build_motion(sc, robot)
    surf = m.surface
    R = m.R
    # frames orthonormal and right-handed
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # Euler angles reproduce the frames
    Re = octopod.rotations.euler_xyz_matrix(m.poses[..., 3], m.poses[..., 4], m.poses[..., 5])
    np.testing.assert_allclose(Re, R, atol=1e-12)
    # module 1: z axis is the surface normal at the path point; centre of mass at height h on it
    c1 = m.curve.point(m.gamma[:, 0])
    n1 = surf.normal(c1)
    np.testing.assert_allclose(R[:, 0, :, 2], n1, atol=1e-12)
    np.testing.assert_allclose(m.poses[:, 0, :3], c1 + sc.height * n1, atol=1e-12)
    # module 2: on the offset curve, y axis in the tangent plane, the joint constraint holds
    c2 = m.curve.point(m.gamma[:, 1])
    n2 = surf.normal(c2)
    np.testing.assert_allclose(m.poses[:, 1, :3], c2 + sc.height * n2, atol=1e-12)
    assert np.abs(np.einsum("ni,ni->n", R[:, 1, :, 1], n2)).max() < 1e-12
    J1 = m.poses[:, 0, :3] + R[:, 0] @ robot.s1
    J2 = m.poses[:, 1, :3] + R[:, 1] @ robot.s2
    assert np.abs(J1 - J2).max() <= 1e-12
    assert (m.gamma[:, 1] < m.gamma[:, 0]).all()
    # the path point is on the surface
    assert np.abs(surf.value(c1)).max() < 1e-12
    _check_gait(m, robot)
    _check_derivatives(sc, robot, m)


def _check_gait(m, robot):
    c = m.contact
    assert (c.sum(1) == 6).all()
    assert (c[:, :4].sum(1) == 3).all() and (c[:, 4:].sum(1) == 3).all()
    # stance feet do not move, and lie on the surface
    for leg in range(8):
        st = c[:, leg]
        runs = np.split(np.flatnonzero(st), np.flatnonzero(np.diff(np.flatnonzero(st)) > 1) + 1)
        for r in runs:
            assert np.abs(m.feet[r, leg] - m.feet[r[0], leg]).max() <= 1e-12
        assert np.abs(m.feet_d[st, leg]).max() == 0 and np.abs(m.feet_dd[st, leg]).max() == 0
        assert np.abs(m.surface.value(m.feet[st, leg])).max() < 1e-10
    # swing feet leave and land with zero velocity and acceleration (exact jets at the events)
    events = m.gait.events()
    times = np.array([x for leg in events.values() for ev in leg for x in ev])
    from octopod.gait import feet_motion
    f, fd, fdd, _ = feet_motion(m.gait, m.settings, m.surface, times)
    assert np.abs(fd).max() < 1e-12 and np.abs(fdd).max() < 1e-12
    # every leg swings, in the order given, one per module per phase
    assert all(len(v) >= 2 for v in events.values())


def _fd5(fun, t, h):
    vals = {s: fun(t + s * h) for s in (-2, -1, 0, 1, 2)}
    d1 = (-vals[2] + 8 * vals[1] - 8 * vals[-1] + vals[-2]) / (12 * h)
    d2 = (-vals[2] + 16 * vals[1] - 30 * vals[0] + 16 * vals[-1] - vals[-2]) / (12 * h * h)
    return d1, d2


def _check_derivatives(sc, robot, m):
    from octopod.path import module_poses
    t = m.t[5:-5:7]
    h = 1e-3
    f = lambda tt: module_poses(m.curve, m.timing, tt, sc.height, robot.s1, robot.s2).poses  # noqa
    exact = module_poses(m.curve, m.timing, t, sc.height, robot.s1, robot.s2)
    d1, d2 = _fd5(f, t, h)
    # relative to each component's scale over the run (floor 1e-3: FD round-off ~1e-10)
    scale1 = np.maximum(np.abs(exact.poses_d).max(0), 1e-3)
    scale2 = np.maximum(np.abs(exact.poses_dd).max(0), 1e-3)
    assert (np.abs(d1 - exact.poses_d) / scale1).max() <= 1e-6
    assert (np.abs(d2 - exact.poses_dd) / scale2).max() <= 1e-5
    # swing feet: away from the phase boundaries
    from octopod.gait import feet_motion
    T = m.gait.phase_times
    ts = 0.5 * (T[:-1] + T[1:])[:: max(1, len(T) // 12)]
    g = lambda tt: feet_motion(m.gait, m.settings, m.surface, tt)[0]  # noqa: E731
    _, fd, fdd, _ = feet_motion(m.gait, m.settings, m.surface, ts)
    d1, d2 = _fd5(g, ts, 1e-3 * (T[1] - T[0]))
    assert (np.abs(d1 - fd) / (np.abs(fd).max() + 1e-9)).max() <= 1e-6
    assert (np.abs(d2 - fdd) / (np.abs(fdd).max() + 1e-9)).max() <= 1e-5


def test_swing_parabola_height_and_inclination(tmp_path):
    sc = scenario(tmp_path, "[gait]\nswing_inclination = 0.4\nswing_height = 0.05\n"
                            "[sampling]\nrate = 50.0\n")
    m = build_motion(sc, robot_for(sc))
    from octopod.gait import _lift_direction
    leg = 2
    ev = m.gait.events()[leg + 1][3]
    tm = 0.5 * (ev[0] + ev[1])
    from octopod.gait import feet_motion
    f = feet_motion(m.gait, m.settings, m.surface, np.array([ev[0], tm, ev[1]]))[0][:, leg]
    mid = 0.5 * (f[0] + f[2])
    e = _lift_direction(m.surface, f[:1], f[2:], 0.4)[0]
    np.testing.assert_allclose(f[1], mid + 0.05 * e, atol=1e-12)
    # the plane is tilted by the inclination about the chord
    assert np.degrees(np.arccos(e[2])) == pytest.approx(np.degrees(0.4), abs=1e-9)


def test_footholds_centre_the_stance_on_the_neutral_position(default_motion):
    sc, m = default_motion
    robot = robot_for(sc)
    T = m.gait.phase_times
    for leg in (0, 4):
        ks = m.gait.swings[leg]
        k = ks[3]
        t_mid = m.timing.time_of_distance(m.timing.profile(T[k + 1])[0] + 1.5 * (
            m.timing.profile(T[k + 2])[0] - m.timing.profile(T[k + 1])[0]))
        pose = build_motion(sc, robot, t=np.array([t_mid])).poses[0, robot.module_of_leg[leg]]
        expected = pose[:3] + robot.neutral[leg]
        expected[2] = 0.0
        np.testing.assert_allclose(m.gait.footholds[leg][4], expected, atol=1e-9)


def test_path_z_solved_on_the_surface(tmp_path):
    sc = scenario(tmp_path, WAVES)
    assert sc.path_z is None
    m = build_motion(sc, robot_for(sc))
    c = m.curve.point(m.gamma[:, 0])
    assert np.abs(c[:, 2] - 0.03 * np.sin(2 * c[:, 0]) * np.cos(1.5 * c[:, 1])).max() < 1e-12


def test_path_errors(tmp_path):
    off = scenario(tmp_path, "[surface]\nf = \"z - 0.1*x\"\n[path]\nz = \"0\"\n")
    with pytest.raises(PathError) as e:
        build_motion(off, robot_for(off))
    assert "leaves the surface" in str(e.value) and "γ = " in str(e.value) and "t = " in str(e.value)
    assert e.value.key == "path.z"
    flat = scenario(tmp_path, "[surface]\nf = \"z**2\"\n[path]\nz = \"0\"\n")
    with pytest.raises(PathError, match="gradient vanishes|normal at the start"):
        build_motion(flat, robot_for(flat))
    # an overflowing gradient is said to overflow, not to vanish (found by a new user's trial)
    from octopod.scenario import load_scenario
    steep = load_scenario(None, {"surface.f": "z - 1e-300*exp(700*x)", "sampling.rate": 5.0})
    with pytest.raises(PathError) as e:
        build_motion(steep, robot_for(steep))
    assert "gradient is not finite (it overflows)" in str(e.value), str(e.value)
    assert e.value.key == "surface.f" and "change surface.f" in str(e.value)
    short = scenario(tmp_path, "[path]\nx = \"0.2*cos(gamma)\"\ny = \"0.2*sin(gamma)\"\n"
                               "gamma = [0.0, 6.0]\n")
    with pytest.raises(PathError, match="module 2 cannot be placed"):
        build_motion(short, robot_for(short))
    with pytest.raises(ScenarioError, match="gamma1 must be greater"):
        scenario(tmp_path, "[path]\ngamma = [1.0, 1.0]\n")


def test_sample_times():
    sc = load_scenario()
    t = sample_times(sc)
    assert t[0] == 0 and t[-1] == 40.0 and len(t) == 4001


def test_fewer_than_two_samples_is_one_line_naming_the_rate(tmp_path, capsys):
    """Audit 7: sampling.rate = 1e-308 checked "ok: 1 samples", 0.01 on the 40 s default ran on
    t = 0 and 40 s (every speed 0).  Refused at validation (run, check, octopod.run), naming the
    least rate that gives two samples; a Scenario made without load_scenario by sample_times."""
    from dataclasses import replace

    from octopod.cli import main
    from octopod.errors import InputError
    from octopod.scenario import default_scenario_path
    default = str(default_scenario_path())
    assert main(["check", default, "--set", "sampling.rate=1e-308"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "key '--set sampling.rate'" in err
    assert "fewer than two samples; sampling.rate >= 0.025 Hz gives two" in err
    out = tmp_path / "out"
    assert main(["run", "--rate", "0.01", "--out", str(out), "--no-plots", "--no-report"]) == 2
    err = capsys.readouterr().err
    assert "key '--rate', value 0.01" in err and "fewer than two samples" in err
    assert not out.exists()
    with pytest.raises(InputError, match=r"octopod.run, key 'overrides\[\"sampling.rate\"\]', "
                       "value 0.02: .*fewer than two samples"):
        octopod.run(overrides={"sampling.rate": 0.02}, out=out, plots=False, report=False)
    # a short duration at the default rate blames the duration
    assert main(["check", default, "--set", "path.duration=0.005"]) == 2
    err = capsys.readouterr().err
    assert "key '--set path.duration'" in err and "path.duration >= 0.01 s gives two" in err
    with pytest.raises(ScenarioError, match="key 'sampling.rate'.*fewer than two samples"):
        scenario(tmp_path, "[path]\nduration = 3.0\n[sampling]\nrate = 0.3333333\n")
    # the bound the message gives is accepted: two samples, t = 0 and the duration
    sc = load_scenario(None, {"sampling.rate": 0.025})
    assert sample_times(sc).tolist() == [0.0, 40.0]
    assert len(sample_times(scenario(tmp_path, "[path]\nduration = 3.0\n[sampling]\n"
                                     "rate = 0.334\n"))) == 3
    with pytest.raises(ScenarioError, match="key 'sampling.rate', value 1e-308: .*fewer than"):
        sample_times(replace(sc, rate=1e-308))


def test_swing_below_a_bumpy_surface_is_warned_about(tmp_path):
    """A flat swing (no height) across bumps dips below the surface: a warning names leg and
    time; with a real swing height the same path is clear."""
    bumpy = ('[surface]\nf = "z - 0.004*sin(25*x)"\n[path]\ngamma = [0.0, 0.6]\nduration = 12.0\n'
             '[sampling]\nrate = 50.0\n[gait]\nswing_height = {h}\n')
    low = scenario(tmp_path, bumpy.format(h=0.0), "low.toml")
    m = build_motion(low, robot_for(low))
    assert m.warnings and all("below the surface at t =" in w and w.startswith("leg ")
                              for w in m.warnings)
    high = scenario(tmp_path, bumpy.format(h=0.05), "high.toml")
    assert build_motion(high, robot_for(high)).warnings == []
