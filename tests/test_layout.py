"""Counts and layout from the model (issue 10, item 1): every size of the Newton–Euler system is
the robot's (dynamics.Sizes from Robot.n_legs, n_modules), and the assembly, the compiled kernels
and their NumPy twins follow the robot's module_of_leg and leg count, not a built-in 8 / 4."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from octopod import dynamics as D
from octopod import kernels
from octopod.columns import layout_of
from octopod.pipeline import angle_columns, reaction_columns, result_columns

from helpers import scenario_system


@pytest.fixture(scope="module")
def default():
    return scenario_system(every=200)


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_sizes_are_those_of_the_assembled_system(default):
    """The named sizes equal the shapes of what is built: dense A's rows and columns, the reduced
    problem, the solution, the labels."""
    sc, robot, m, sl, kin, system = default
    sz = D.Sizes.of(robot)
    assert sz == system.sizes == D.Sizes(robot.n_legs, robot.n_modules)
    assert (sz.n_legs, sz.n_modules) == (len(robot.module_of_leg), len(robot.legs_of_module))
    A, b = D.dense(system)
    swing = robot.n_legs - system.contact.sum(1)
    assert A.shape[1:] == (int(sz.n_rows(swing.max())), sz.n_cols)
    assert (D.row_counts(system) == sz.n_rows(swing)).all()
    assert len(D.column_labels(robot.n_legs)) == sz.n_cols
    assert len(D.row_labels(system.contact[0], robot.n_modules)) == D.row_counts(system)[0]
    red = D.reduce(system.take(np.flatnonzero(swing == swing[0])))
    assert red.A.shape[1] == sz.n_eq == red.n_eq
    x = D.solve(system)
    assert x.shape == (len(system), sz.n_cols, 2)
    # the thesis robot's numbers (dynamics.md): 342 unknowns, 309 rows with two feet up
    assert (sz.n_cols, int(sz.n_rows(sz.default_swing)), sz.n_eq) == (342, 309, 28)
    assert (D.N_COLS, D.N_ROWS) == (sz.n_cols, int(sz.n_rows(2)))
    # results columns and their layout, from the robot's counts
    cols = result_columns("both", robot.n_legs, robot.n_modules)
    assert layout_of(cols) == (robot.n_legs, tuple(int(j) for j in robot.module_of_leg))
    assert len(reaction_columns("dynamic", robot.n_legs)) == 1 + robot.n_legs * D.N_LEG
    assert len(angle_columns(6, 3)) == 6 * 9 + 3 * 3


def test_a_leg_on_the_other_module(default):
    """Leg 4 moved to module 2 (same angles, its hip now in module 2's frame): the kernel's
    assembly and solve agree with their NumPy twins and with the world-frame reference and the
    dense SVD solve, and the leg's j2 wrench now stands in module 2's balance, not module 1's."""
    sc, robot, m, sl, kin, system = default
    moved = np.array([0, 0, 0, 1, 1, 1, 1, 1])
    robot2 = dataclasses.replace(robot, module_of_leg=moved)
    assert robot2.legs_of_module == ((0, 1, 2), (3, 4, 5, 6, 7))
    state, contact = m.state.take(sl), m.contact[sl]
    k = D.assemble(robot2, state, contact, gravity=sc.gravity, kin=kin, kernel=True)
    n = D.assemble(robot2, state, contact, gravity=sc.gravity, kin=kin, kernel=False)
    r = D.assemble_reference(robot2, state, contact, gravity=sc.gravity, kin=kin)
    assert (k.module_of_leg == moved).all() and (n.module_of_leg == moved).all()
    for key in D._LEG_Q:
        assert _rel(k.Q[key], n.Q[key]) < 1e-12
        assert _rel(n.Q[key], r.Q[key]) < 1e-10
    for name in ("Cq", "b_leg", "D", "b_mod"):
        assert _rel(getattr(k, name), getattr(n, name)) < 1e-12
        assert _rel(getattr(n, name), getattr(r, name)) < 1e-10
    # the move changes the system: leg 4's j2 wrench balances module 2, not module 1
    A, _ = D.dense(k)
    j2 = slice(3 * D.N_LEG, 3 * D.N_LEG + D.N_WRENCH)
    assert np.abs(A[:, D.N_WRENCH:2 * D.N_WRENCH, j2]).max() > 0.1
    assert np.abs(A[:, :D.N_WRENCH, j2]).max() == 0.0
    xk, ratio = kernels.solve(k)
    assert (ratio > 1e-8).all()
    xn = D.solve_numpy(k)
    assert _rel(xk, xn) < 1e-12
    xr = D.solve_reference(k.take(slice(0, 6)))[0]
    assert _rel(xk[:6], xr) < 1e-9
    assert _rel(xk, D.solve(system)) > 1e-3             # another robot, other forces


def _legs_only(system, legs, module_of_leg):
    """The System of a robot with only ``legs`` (the same blocks), on the modules given."""
    return D.System({key: v[:, legs] for key, v in system.Q.items()}, system.Cq[:, legs],
                    system.D, system.b_leg[:, legs], system.b_mod, system.contact[:, legs],
                    system.R1, system.normals[:, legs], np.asarray(module_of_leg))


def test_a_six_legged_robot(default):
    """Legs 4 and 8 removed (six legs, three per module): sizes, the kernel, its NumPy twin and
    the dense SVD reference all follow the System's counts."""
    system = default[-1]
    six = _legs_only(system, [0, 1, 2, 4, 5, 6], [0, 0, 0, 1, 1, 1])
    sz = six.sizes
    assert (sz.n_legs, sz.n_modules, sz.n_cols) == (6, 2, 6 * 42 + 6)
    A, b = D.dense(six)
    swing = 6 - six.contact.sum(1)
    assert A.shape[1:] == (int(sz.n_rows(swing.max())), sz.n_cols)
    assert len(set(swing.tolist())) > 1                  # mixed stance counts: by_stance groups
    xk, ratio = kernels.solve(six)
    assert (ratio > 1e-8).all() and np.isfinite(xk).all()
    xn = D.solve_numpy(six)
    assert _rel(xk, xn) < 1e-12
    xr = D.solve_reference(six.take(slice(0, 8)))[0]
    assert _rel(xk[:8], xr) < 1e-9
    assert np.abs(xk).max() > 1.0
    # the solution balances the six-legged system
    res = np.einsum("nrc,nck->nrk", A, xk) - b
    assert np.abs(res).max() < 1e-9 * np.abs(b).max()


def test_the_kernel_checks_the_layout(default):
    """A module number out of range, or a leg count that does not match, is refused."""
    system = default[-1]
    bad = dataclasses.replace(system, module_of_leg=np.array([0, 0, 0, 0, 1, 1, 1, 2]))
    with pytest.raises(ValueError, match="module_of_leg"):
        kernels.solve(bad)
    short = dataclasses.replace(system, module_of_leg=np.array([0, 0, 0, 1, 1, 1]))
    with pytest.raises(ValueError, match="inconsistent"):
        kernels.solve(short)
