"""The fast paths of the path and gait stages (issue 12) against their kept references:
``path.module_poses`` vs ``path.module_poses_reference`` and ``gait.feet_motion`` vs
``gait.feet_motion_reference`` agree to round-off (1e-12 of each array's scale) on the default
scenario and on curved paths and slopes, raise the same errors and give the same warnings; the
expressions' shortcuts (constants, no copy) give the same values as the lambdified functions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import sympy as sp

from octopod.errors import PathError
from octopod.expressions import parse_expression
from octopod.gait import feet_motion, feet_motion_reference
from octopod.jet import Jet
from octopod.path import module_poses, module_poses_reference
from octopod.scenario import geometry_of, load_scenario, plan_motion, robot_for, sample_times

from helpers import waves

REL = 1e-12
FIELDS = ("poses", "poses_d", "poses_dd", "gamma", "joint", "R")
SCENARIOS = {
    "circle-tilted": '[surface]\nf = "z - 0.2*x - 0.1*y"\n[path]\nx = "1.2*cos(gamma)"\n'
                     'y = "1.2*sin(gamma)"\ngamma = [0.0, 2.0]\nduration = 30.0\n',
    "waves": waves(30.0, 20.0, '[gait]\ntiming = "time"\nperiod = 4.0\n'
                               'swing_inclination = 0.3\n'),
    "slope": '[surface]\nf = "z - 0.15*x - 0.1*y"\n',
    # z given off a curved surface's plane: the on-surface check of the given z is exercised
    "bumpy-low-swing": '[surface]\nf = "z - 0.004*sin(25*x)"\n[path]\ngamma = [0.0, 0.6]\n'
                       'duration = 12.0\n[gait]\nswing_height = 0.0\n',
    "helix-on-cone": '[surface]\nf = "z - 0.1*sqrt(x**2 + y**2 + 1)"\n[path]\n'
                     'x = "2*cos(0.3*gamma)"\ny = "2*sin(0.3*gamma) + 0.1*gamma**2"\n'
                     'gamma = [0.0, 3.0]\nduration = 30.0\n',
}


def _load(tmp_path, name, rate):
    if name == "default":
        return load_scenario(overrides={"sampling.rate": rate})
    p = tmp_path / f"{name}.toml"
    p.write_text(SCENARIOS[name])
    return load_scenario(p, overrides={"sampling.rate": rate})


def _assert_close(ref, fast, what):
    ref, fast = np.asarray(ref, float), np.asarray(fast, float)
    assert ref.shape == fast.shape, what
    scale = np.abs(ref).max(initial=0.0)
    assert np.abs(fast - ref).max(initial=0.0) <= REL * scale, what


@pytest.mark.parametrize("name,rate", [("default", 1000.0), ("circle-tilted", 100.0),
                                       ("waves", 100.0), ("slope", 100.0),
                                       ("bumpy-low-swing", 50.0), ("helix-on-cone", 100.0)])
def test_fast_paths_agree_with_their_references(tmp_path, name, rate):
    sc = _load(tmp_path, name, rate)
    robot = robot_for(sc)
    surface, curve, timing, gait = plan_motion(sc, robot)
    t_all = sample_times(sc)
    rng = np.random.default_rng(3)
    # a run's chunk, the whole run, a single sample and unsorted times (as plan_gait asks)
    cases = [t_all[len(t_all) // 3:len(t_all) // 3 + 2048], t_all, t_all[7:8],
             rng.permutation(t_all)[:300]]
    for t in cases:
        a = module_poses_reference(curve, timing, t, sc.height, robot.s1, robot.s2)
        b = module_poses(curve, timing, t, sc.height, robot.s1, robot.s2)
        for f in FIELDS:
            _assert_close(getattr(a, f), getattr(b, f), f"{name} {f} ({len(t)} samples)")
        wa, wb = [], []
        fa = feet_motion_reference(gait, sc.gait, surface, t, wa)
        fb = feet_motion(gait, sc.gait, surface, t, wb)
        for x, y in zip(fa, fb):
            assert x.dtype == y.dtype and x.shape == y.shape
            np.testing.assert_array_equal(x, y)         # the same arithmetic: bit for bit
        assert wa == wb
    if name == "bumpy-low-swing":       # a flat swing across bumps: the warnings are exercised
        w = []
        feet_motion(gait, sc.gait, surface, t_all, w)
        assert w and all(x.startswith("leg ") for x in w)
    # the default straight path: the fast path gives exactly today's values
    if name == "default":
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_feet_tables_follow_a_changed_gait(tmp_path):
    """The per-run tables cached on the gait are rebuilt for a gait with other footholds and for
    another swing inclination."""
    sc = load_scenario()
    robot = robot_for(sc)
    surface, curve, timing, gait = plan_motion(sc, robot)
    t = sample_times(sc)[::3]
    feet_motion(gait, sc.gait, surface, t)
    moved = replace(gait, footholds=[F + [0.01, -0.02, 0.0] for F in gait.footholds])
    tilted = replace(sc.gait, swing_inclination=0.5)
    for g, s in ((moved, sc.gait), (gait, tilted), (moved, tilted)):
        for x, y in zip(feet_motion_reference(g, s, surface, t), feet_motion(g, s, surface, t)):
            np.testing.assert_array_equal(x, y)
    assert not np.array_equal(feet_motion(moved, sc.gait, surface, t)[0],
                              feet_motion(gait, sc.gait, surface, t)[0])


@pytest.mark.parametrize("text", [
    # module 2 cannot be placed: the offset circle is too small for ‖s2‖
    '[surface]\nf = "z"\n[path]\nx = "0.2*cos(gamma)"\ny = "0.2*sin(gamma)"\n'
    'gamma = [0.0, 6.0]\nduration = 30.0\n',
    # the curve's speed vanishes at γ = 0
    '[surface]\nf = "z"\n[path]\nx = "gamma**3"\ny = "0"\ngamma = [-1.0, 1.0]\n'
    'duration = 30.0\n',
    # a given z that leaves the surface
    '[surface]\nf = "z - 0.1*x"\n[path]\nz = "0.1*gamma + 0.01*gamma**2"\n',
], ids=["module-2-unplaceable", "vanishing-speed", "z-off-the-surface"])
def test_fast_path_raises_as_the_reference(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    sc = load_scenario(p)
    robot = robot_for(sc)
    surface, curve, timing = geometry_of(sc)
    t = sample_times(sc)
    msgs = []
    for fn in (module_poses_reference, module_poses):
        with np.errstate(all="ignore"), pytest.raises(PathError) as e:
            fn(curve, timing, t, sc.height, robot.s1, robot.s2)
        msgs.append(str(e.value))
    assert msgs[0] == msgs[1]


def test_expression_shortcuts_give_the_lambdified_values():
    g = np.linspace(-1.0, 2.0, 7)
    for text in ("0", "3.5", "pi/7", "sin(1) * exp(2)", "sqrt(2)", "gamma", "2*gamma",
                 "cos(gamma)"):
        e = parse_expression(text, "path.x", ("gamma",))
        assert (e.constant is not None) == (text not in ("gamma", "2*gamma", "cos(gamma)"))
        # (SymPy's own lambdify of the text: the shortcuts of a number or a lone variable have
        # no lambdified function of their own, e._fn None for "0" since 7dafaa7)
        gamma = sp.Symbol("gamma")
        ref = sp.lambdify([gamma], sp.sympify(text, locals={"gamma": gamma}), "numpy")
        want = np.broadcast_to(np.asarray(ref(g), float), g.shape)
        got = e(g)
        np.testing.assert_array_equal(got, want)
        assert got is not g and not np.shares_memory(got, g)     # never the argument itself
        got[:] = 99.0                                              # a result is the caller's
        np.testing.assert_array_equal(e(g), want)
        jet = e(Jet(g, np.ones_like(g)))
        assert isinstance(jet, Jet) and jet.shape == g.shape
        if e.constant is not None:
            assert e.value_at(g) == e.constant == float(want[0])
            assert not jet.d.any() and not jet.dd.any()
            np.testing.assert_array_equal(jet.v, want)
    f = parse_expression("z - 0.5", "surface.f", ("x", "y", "z"))
    fz = f.diff("z")
    assert fz.constant == 1.0 and fz(g, g[:, None], 0.0).shape == (7, 7)
    assert f.diff("x").value_at(g, g, g) == 0.0


def test_the_gaits_cached_tables_follow_a_gait_changed_in_place():
    """feet_motion's tables, cached on the Gait, are those of its footholds and swings now: a
    foothold moved in place, a swing taken away — the same feet as the reference (review)."""
    from octopod.scenario import load_scenario, plan_motion, robot_for, sample_times
    sc = load_scenario()
    surface, curve, timing, gait = plan_motion(sc, robot_for(sc))
    t = sample_times(sc)[::7]
    feet_motion(gait, sc.gait, surface, t)               # the tables made and kept
    gait.footholds[0][1:] += [0.0, 0.05, 0.0]
    for a, b in zip(feet_motion_reference(gait, sc.gait, surface, t),
                    feet_motion(gait, sc.gait, surface, t)):
        assert np.array_equal(a, b)
    gait.swings[0], gait.footholds[0] = gait.swings[0][:-1], gait.footholds[0][:-1]
    for a, b in zip(feet_motion_reference(gait, sc.gait, surface, t),
                    feet_motion(gait, sc.gait, surface, t)):
        assert np.array_equal(a, b)


def test_the_normal_of_a_plane_is_the_general_formula_to_the_bit():
    """Surface.normal of a plane (every partial derivative a constant) is worked out once and
    filled in: the same floats as the gradient's formula at every point, either side; a curved
    surface goes the general way."""
    from octopod.expressions import parse_expression
    from octopod.path import Surface
    rng = np.random.default_rng(3)
    P = rng.normal(size=(7, 8, 3))
    for text, side in (("z", 1.0), ("z - 0.1*x + 0.37*y", -1.0), ("0.3*x - 2*y + z/3", 1.0),
                       ("z - 0.1*x**2", 1.0)):
        s = Surface(parse_expression(text, "surface.f", ("x", "y", "z")), side=side)
        g = s.gradient(P)
        ref = g * (side / np.linalg.norm(g, axis=-1))[..., None]
        got = s.normal(P)
        assert got.shape == P.shape and np.array_equal(got, ref)
