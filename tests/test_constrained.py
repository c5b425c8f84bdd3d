"""The friction-cone solver (dynamics.md, "Solution": physically constrained distributions)
against an independent dense QP solver, the equations of motion and the cone itself."""

from __future__ import annotations

import numpy as np
import pytest

from octopod import dynamics as D
from octopod.cli import main
from octopod.constrained import (FrictionError, cone_rows, solve_friction,
                                 solve_friction_reference)

from helpers import scenario_system
from pinocchio_model import PinRobot


def _system(text=None, tmp_path=None, every=200):
    sc, robot, m, sl, kin, system = scenario_system(tmp_path, text, every)
    return sc, robot, m.t[sl], kin, system


def _cone_values(system, x, mu):
    """μ f_n − ‖f_t‖ and f_n per stance foot (n, 8, 2, 2): the exact cone (inf in swing)."""
    f = x[:, :8 * D.N_LEG].reshape(len(x), 8, 7, 6, 2)[:, :, 6, :3]      # (n, 8, 3, 2)
    nrm = system.normals / np.linalg.norm(system.normals, axis=-1, keepdims=True)
    fn = np.einsum("nli,nlik->nlk", nrm, f)
    ft = np.linalg.norm(f - fn[:, :, None] * nrm[..., None], axis=2)
    val = np.stack([fn, mu * fn - ft], 2)
    return np.where(system.contact[:, :, None, None], val, np.inf)


@pytest.fixture(scope="module")
def default_system():
    return _system()


@pytest.mark.parametrize("mu", [0.3, 0.5])
def test_friction_solution_matches_the_dense_qp_and_respects_the_cone(default_system, mu):
    sc, robot, t, kin, system = default_system
    x = solve_friction(system, mu=mu, t=t)
    xm = D.solve(system)
    # the cone is active: the min-norm solution leaves it, the constrained one does not
    assert _cone_values(system, xm, mu).min() < -1.0
    assert _cone_values(system, x, mu).min() >= -1e-9                # the exact cone
    A, b = D.dense(system)
    assert np.abs(np.einsum("nij,njk->nik", A, x) - b).max() <= 1e-10 * np.abs(b).max()
    # the constrained minimum costs more norm than the unconstrained one
    assert (np.linalg.norm(x, axis=1) >= np.linalg.norm(xm, axis=1) * (1 - 1e-12)).all()
    idx = np.r_[0, 5, 10]
    xr = solve_friction_reference(system.take(idx), mu=mu)       # Clarabel, dense
    sub = x[idx]
    # both polished on their active sets (constrained.polish_cones, _polish_reference): they
    # agree to 1e-8 of the largest unknown (measured 7e-13; 7e-8 before the polish)
    assert np.abs(sub - xr).max() <= 1e-8 * np.abs(xr).max()
    cost = lambda v: (v * v).sum(1)  # noqa: E731
    assert (cost(sub) <= cost(xr) * (1 + 1e-9)).all()


def test_a_wide_cone_changes_nothing(default_system):
    sc, robot, t, kin, system = default_system
    xm = D.solve(system)
    x = solve_friction(system, mu=1e3)
    assert np.abs(x - xm).max() <= 1e-8 * np.abs(xm).max()


def test_minimum_normal_force(default_system):
    sc, robot, t, kin, system = default_system
    x = solve_friction(system, mu=0.6, min_normal=20.0)
    fn = _cone_values(system, x, 0.6)[:, :, 0]
    assert _cone_values(system, x, 0.6)[:, :, 1].min() >= -1e-9
    assert fn.min() >= 20.0 - 1e-9


def test_friction_solution_satisfies_the_pinocchio_balance(default_system):
    sc, robot, t, kin, system = default_system
    x = solve_friction(system, mu=0.3)
    qj, _, (pc, Rc) = kin
    pinr = PinRobot(robot, sc.gravity)
    out, _ = D.outputs(system, x[..., 1])
    for k in (3, 11, 17):
        tau = {n: np.array([out[f"leg{i + 1}_tau{n[1:]}"][k] for i in range(8)])
               for n in ("q2", "q6", "q19")}
        grf = np.array([[out[f"leg{i + 1}_grf_{c}"][k] for c in "xyz"] for i in range(8)])
        q, v, a = pinr.state(k, pc, Rc, qj)
        assert pinr.residual(q, v, a, tau, grf, system.contact[k])[0] <= 1e-8


SLOPE = """
[surface]
f = "z - 0.3*x"
[path]
gamma = [0.0, 1.0]
duration = 10.0
[sampling]
rate = 5.0
[dynamics]
solver = "friction"
friction = {mu}
"""


def test_too_little_friction_for_the_slope_is_an_error(tmp_path, capsys):
    sc, robot, t, kin, system = _system(SLOPE.format(mu=0.1), tmp_path, every=1)
    with pytest.raises(FrictionError, match=r"sample 10\d\d \(t = [\d.]+ s\), (static|dynamic): no "
                       r"force distribution keeps every stance foot \(legs [1-8, ]+\) inside its"
                       r" friction cone .*this sample needs mu >= 0\.\d+"):
        solve_friction(system, mu=0.1, t=t, offset=1000)
    solve_friction(system.take(slice(0, 12)), mu=1.2, t=t[:12])   # grippier ground holds it
    (tmp_path / "s.toml").write_text(SLOPE.format(mu=0.1))
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "key 'dynamics.friction'" in err and "Traceback" not in err and not out.exists()
    assert "needs mu >=" in err and "legs" in err


def test_run_with_the_friction_solver(tmp_path):
    import pyarrow.csv as pacsv
    (tmp_path / "s.toml").write_text('[dynamics]\nsolver = "friction"\nfriction = 0.5\n'
                                     '[sampling]\nrate = 4.0\n')
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(out), "--no-plots"]) == 0
    res = {k: np.asarray(v) for k, v in pacsv.read_csv(out / "results.csv").to_pydict().items()}
    for suffix in ("", "_static"):
        for i in range(1, 9):
            f = np.stack([res[f"leg{i}_grf_{c}{suffix}"] for c in "xyz"], 1)
            down = res[f"leg{i}_contact"] == 1
            assert (f[down, 2] >= -1e-9).all()                       # the feet push ...
            assert (np.linalg.norm(f[down, :2], axis=1) <= 0.5 * f[down, 2] + 1e-9).all()


def test_torque_optimal_distribution(default_system, tmp_path):
    """Least Σ τ² (+ 1e-4 ‖x‖²) with the feet in their cones: equal to the dense QP, no more
    torque than the min-norm friction solution, and a valid run."""
    from octopod.constrained import torque_weights
    sc, robot, t, kin, system = default_system
    W = torque_weights()
    assert (W > 1).sum() == 24
    x = solve_friction(system, mu=0.5, weights=W)
    xf = solve_friction(system, mu=0.5)
    idx = np.r_[0, 7, 14]
    xr = solve_friction_reference(system.take(idx), mu=0.5, weights=W)
    assert np.abs(x[idx] - xr).max() <= 1e-8 * np.abs(xr).max()    # both polished
    cost = lambda v: (W[None, :, None] * v * v).sum(1)  # noqa: E731
    assert (cost(x) <= cost(xf) * (1 + 1e-12)).all()
    assert (cost(x) < cost(xf) * (1 - 1e-4)).any()                 # and it does better somewhere
    assert _cone_values(system, x, 0.5).min() >= -1e-9
    A, b = D.dense(system)
    assert np.abs(np.einsum("nij,njk->nik", A, x) - b).max() <= 1e-10 * np.abs(b).max()
    (tmp_path / "s.toml").write_text('[dynamics]\nsolver = "torque"\n[sampling]\nrate = 2.0\n')
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--no-plots"]) == 0


def test_inscribed_pyramid_against_quadprog(default_system):
    """dynamics.cone = "pyramid": the inscribed pyramid (never more than μ), the dense QP by
    quadprog as the reference."""
    sc, robot, t, kin, system = default_system
    x = solve_friction(system, mu=0.5, cone="pyramid")
    f = x[:, :8 * D.N_LEG].reshape(len(x), 8, 7, 6, 2)[:, :, 6, :3]
    val = np.einsum("nlij,nljk->nlik", cone_rows(system.normals, 0.5), f)
    assert np.where(system.contact[:, :, None, None], val, 1.0).min() >= -1e-9
    assert _cone_values(system, x, 0.5).min() >= -1e-9            # inside the exact cone too
    idx = np.r_[2, 9]
    xr = solve_friction_reference(system.take(idx), mu=0.5, cone="pyramid")
    assert np.abs(x[idx] - xr).max() <= 1e-7 * np.abs(xr).max()
