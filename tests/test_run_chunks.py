"""The run as a library (issue 10, item 3): one route builds a motion, and the chunks of
``pipeline.run_chunks`` are continuous across their boundaries."""

from __future__ import annotations

import numpy as np

from octopod.pipeline import (ANGLE_COLUMNS, chunk_kinematics, compute_chunk, make_plan,
                              run_chunks)
from octopod.scenario import build_motion, load_scenario, robot_for

CIRCLE = ('name = "circle"\n[surface]\nf = "z"\n[path]\nx = "1.2*cos(gamma)"\n'
          'y = "1.2*sin(gamma)"\ngamma = [0.0, 2.0]\nduration = 30.0\n[sampling]\nrate = 10.0\n')


def _plan(tmp_path):
    p = tmp_path / "circle.toml"
    p.write_text(CIRCLE)
    sc = load_scenario(p)
    robot = robot_for(sc)
    return sc, robot, make_plan(sc, robot)


def test_run_chunks_is_continuous_across_chunk_boundaries(tmp_path):
    sc, robot, plan = _plan(tmp_path)
    chunk = 40
    parts = list(run_chunks(plan, jobs=1, dynamics=False, chunk=chunk))
    assert [p[0] for p in parts] == list(range(0, len(plan.t), chunk))
    keys = ANGLE_COLUMNS + [f"{k}_d" for k in ANGLE_COLUMNS] + ["t"]
    res = {k: np.concatenate([p[2][0][k] for p in parts]) for k in keys}
    np.testing.assert_array_equal(res["t"], plan.t)
    dt = np.diff(plan.t)
    for k in ANGLE_COLUMNS:
        # each step agrees with the trapezoid of its rate: no 2π jump anywhere, at a chunk
        # boundary or inside one
        step = np.diff(res[k]) - 0.5 * (res[f"{k}_d"][1:] + res[f"{k}_d"][:-1]) * dt
        assert np.abs(step).max() < 1.0, k
    # the heading really passes ±π, and the chunks computed alone do jump there: the check can fail
    phi = res["m1_phi"]
    assert phi.min() < np.pi < phi.max()
    raw = np.concatenate([compute_chunk(plan, s, min(s + chunk, len(plan.t)), False)[0]["m1_phi"]
                          for s in range(0, len(plan.t), chunk)])
    raw_step = np.diff(raw) - 0.5 * (res["m1_phi_d"][1:] + res["m1_phi_d"][:-1]) * dt
    assert np.abs(raw_step).max() > 6.0


def test_one_route_builds_a_motion(tmp_path):
    """build_motion (library, tests, benchmarks) and the run's chunks give the same arrays."""
    sc, robot, plan = _plan(tmp_path)
    m = build_motion(sc, robot)
    np.testing.assert_array_equal(m.t, plan.t)
    np.testing.assert_array_equal(m.gait.phase_times, plan.gait.phase_times)
    for start, stop in ((0, 37), (37, 80), (80, len(plan.t))):
        t, args, contact, kin, warnings, secs = chunk_kinematics(plan, start, stop)
        for a, b in zip(args, (m.poses, m.poses_d, m.poses_dd, m.feet, m.feet_d, m.feet_dd)):
            np.testing.assert_array_equal(a, b[start:stop])
        np.testing.assert_array_equal(contact, m.contact[start:stop])
        assert set(secs) == {"path and poses", "gait and feet", "joint kinematics"}
    # and the plan is not changed by computing chunks (no warnings appended to it)
    assert plan.gait.warnings == []
