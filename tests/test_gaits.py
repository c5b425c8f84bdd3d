"""Any stance set (issue 10, item 4): gaits given as groups of legs that swing together, run end to
end, checked against the independent Pinocchio model and the dense SVD reference; the solvers on
batches that mix stance counts."""

from __future__ import annotations

import numpy as np
import pyarrow.csv as pacsv
import pytest

from octopod import dynamics as D
from octopod.cli import main
from octopod.errors import InputError
from octopod.scenario import load_scenario

from helpers import assert_results_finite, scenario_system
from pinocchio_model import PinRobot

BASE = """
name = "{name}"
[path]
gamma = [0.0, 0.6]
duration = 10.0
[gait]
order = {order}
stride = {stride}
[sampling]
rate = {rate}
"""

#: two legs per module at a time, on diagonals: four feet down (a trot)
TROT = [[1, 4, 5, 8], [2, 3, 6, 7]]
#: one leg at a time: seven feet down (the stance foot sweeps 7/8 of the stride)
ONE = [[3], [7], [1], [5], [4], [8], [2], [6]]
#: groups of different sizes: six and four feet down in turn, so a chunk mixes stance counts
MIXED = [[1, 5], [2, 3, 6, 7], [4, 8]]
#: name -> (gait.order, stride, the numbers of feet down)
GAITS = {"trot": (TROT, 0.16, {4}), "one-at-a-time": (ONE, 0.12, {7}),
         "mixed": (MIXED, 0.16, {4, 6})}


def _text(name, rate=20.0):
    order, stride, _ = GAITS[name]
    return BASE.format(name=name, order=order, stride=stride, rate=rate)


@pytest.fixture(scope="module", params=list(GAITS))
def gait_case(request, tmp_path_factory):
    name = request.param
    return name, scenario_system(tmp_path_factory.mktemp(name), _text(name))


@pytest.mark.parametrize("name", list(GAITS))
def test_gait_runs_end_to_end(tmp_path, name):
    """``octopod run`` at a low rate: exit 0, every value finite, the gait's feet down."""
    src = tmp_path / "s.toml"
    src.write_text(_text(name, rate=5.0))
    out = tmp_path / "out"
    assert main(["run", str(src), "--out", str(out), "--no-plots"]) == 0
    res = {k: np.asarray(v) for k, v in pacsv.read_csv(out / "results.csv").to_pydict().items()}
    assert_results_finite(res)     # friction use empty exactly in swing (issue 15)
    down = sum(res[f"leg{i}_contact"] for i in range(1, 9))
    assert set(down.tolist()) == GAITS[name][2]
    # every foot swings at least once, and a swing foot carries nothing
    for i in range(1, 9):
        swing = res[f"leg{i}_contact"] == 0
        assert swing.any()
        assert np.all(res[f"leg{i}_grf_z"][swing] == 0.0)
    W = sum(res[f"leg{i}_grf_z_static"] for i in range(1, 9))
    assert np.ptp(W) < 1e-9 * W.max() and W.min() > 0       # the weight, on the stance feet


def test_gait_phases_and_footholds(gait_case):
    name, (sc, robot, m, sl, kin, system) = gait_case
    order, stride, feet = GAITS[name]
    g = m.gait
    assert g.n_groups == len(order)
    assert set(m.contact.sum(1).tolist()) == feet
    # the legs of a group swing together, each leg once per cycle of len(order) phases
    for k, group in enumerate(order):
        legs = np.array(group) - 1
        assert (g.swing_phase[legs] == k).all()
        for leg in legs:
            np.testing.assert_array_equal(g.swings[leg], np.arange(k, g.n_phases, len(order)))
    # distance timing: one phase per 1/G stride of master travel
    s = m.timing.profile(g.phase_times)[0]
    np.testing.assert_allclose(np.diff(s), m.timing.length / g.n_phases, rtol=1e-9)
    assert abs(m.timing.length / g.n_phases - stride / len(order)) < 0.5 * stride / len(order)


def test_gait_pinocchio_balance_and_dense_reference(gait_case):
    """The same two independent checks as the default gait's (test_dynamics.py)."""
    name, (sc, robot, m, sl, kin, system) = gait_case
    idx = np.linspace(0, len(system) - 1, 12).round().astype(int)
    sub = system.take(idx)
    x, xr, scale, big = _against_reference(sub)
    assert (np.abs(x - xr) / scale)[~big].max() <= 1e-13
    A, b = D.dense(sub)
    assert A.shape[1] == D.n_rows(8 - min(GAITS[name][2]))
    assert np.abs(np.einsum("nij,njk->nik", A, x) - b).max() <= 1e-10 * np.abs(b).max()
    # Pinocchio: τ_RNEA − Sᵀτ − Σ J_footᵀ f in the span of the loop constraints' Jacobians
    qj, _, (pc, Rc) = kin
    pinr = PinRobot(robot, sc.gravity)
    worst = 0.0
    for mode in (0, 1):
        out, _ = D.outputs(sub, x[..., mode])
        for j, k in enumerate(idx):
            tau = {n: np.array([out[f"leg{i + 1}_tau{n[1:]}"][j] for i in range(8)])
                   for n in ("q2", "q6", "q19")}
            grf = np.array([[out[f"leg{i + 1}_grf_{c}"][j] for c in "xyz"] for i in range(8)])
            q, v, a = pinr.state(k, pc, Rc, qj)
            if mode == 0:
                v[:], a[:] = 0.0, 0.0
            res, _ = pinr.residual(q, v, a, tau, grf, sub.contact[j])
            worst = max(worst, res)
            if j == 1 and mode == 1:
                bad = {**tau, "q19": tau["q19"] + np.r_[0.1, np.zeros(7)]}
                assert pinr.residual(q, v, a, bad, grf, sub.contact[j])[0] > 1e-6
    assert worst <= 1e-8


def test_mixed_stance_batch_matches_the_reference(tmp_path):
    """One batch with 5, 6, 7 and 8 feet down: grouped by stance count, scattered back."""
    sc, robot, m, sl, kin, system = scenario_system(tmp_path, None, 401)
    sub = system.take(np.arange(8))
    contact = sub.contact.copy()
    contact[1] = True                               # all eight down
    for k in (2, 5):                                # seven down: the swing leg of module 2 lands
        contact[k, 4:] = True
    for k in (3, 6):                                # five down: one more leg of module 1 lifts
        leg = int(np.flatnonzero(contact[k, :4])[0])
        contact[k, leg] = False
    sub = D.System(sub.Q, sub.Cq, sub.D, sub.b_leg, sub.b_mod, contact, sub.R1, sub.normals)
    assert len(np.unique(contact.sum(1))) == 4
    x, xr, scale, big = _against_reference(sub)
    # dense pads each sample to the batch's largest row count with zero rows
    A, b = D.dense(sub)
    counts = D.row_counts(sub)
    assert A.shape[1] == counts.max() == D.n_rows(3) and counts.min() == D.n_rows(0)
    for s in range(len(sub)):
        assert not A[s, counts[s]:].any() and not b[s, counts[s]:].any()
        assert len(D.row_labels(contact[s])) == counts[s]
        A1, _ = D.dense(sub, s)
        np.testing.assert_array_equal(A1[0], A[s, :counts[s]])
    assert np.abs(np.einsum("nij,njk->nik", A, x) - b).max() <= 1e-10 * np.abs(b).max()
    # a swing foot carries nothing; reduce itself wants one stance count per batch
    f = x[:, :8 * D.N_LEG].reshape(8, 8, 7, 6, 2)[:, :, 6, :3]
    assert np.all(f[~contact] == 0.0)
    with pytest.raises(ValueError, match="same number of stance feet"):
        D.reduce(sub)
    red = D.reduce(sub.take([2, 5]))
    assert (red.n_stance, red.n_w, red.n_eq) == (7, 64, 28)


def test_rank_loss_in_a_mixed_batch_names_the_sample_of_the_batch(tmp_path):
    """A module on one foot: the spherical joint carries no moment, the system loses rank; the
    error names the sample's index in the whole batch, not in its stance group."""
    sc, robot, m, sl, kin, system = scenario_system(tmp_path, None, 401)
    sub = system.take(np.arange(4))
    contact = sub.contact.copy()
    contact[2, :4] = [True, False, False, False]     # module 1 on one foot
    sub = D.System(sub.Q, sub.Cq, sub.D, sub.b_leg, sub.b_mod, contact, sub.R1, sub.normals)
    with pytest.raises(D.RankError, match=r"sample 2 .*loses rank"):
        D.solve(sub, t=np.arange(4) * 0.5)
    assert D.solve_reference(sub)[1][2] < 1e-8


@pytest.mark.parametrize("order,reason", [
    ([[1, 2], [3, 4], [5, 6], [7, 8], [1]], "every leg exactly once"),
    ([[1, 2, 3], [4, 5, 6, 7, 8]], "leaves module 1 on 1 feet"),
    ([[1, 2, 3, 4, 5, 6, 7, 8]], "leaves module 1 on 0 feet"),
    ([[1, 5], [2, 6], [3, 7], []], "expected a list of groups"),
    ([[1, 5], [2, 6], [3, 7], [4, 9]], "every leg exactly once"),
])
def test_bad_gait_order_is_an_input_error(tmp_path, order, reason):
    p = tmp_path / "s.toml"
    p.write_text(f"[gait]\norder = {order}\n")
    with pytest.raises(InputError, match=reason) as e:
        load_scenario(p)
    assert e.value.key == "gait.order"
    # and on the command line: exit status 2
    assert main(["check", str(p)]) == 2


def test_default_gait_is_the_thesis_wave(tmp_path):
    sc = load_scenario()
    assert sc.gait.order == ((3, 7), (1, 5), (4, 8), (2, 6))


def test_friction_solver_on_any_gait_and_a_mixed_batch(gait_case, tmp_path):
    """pipeline.solve hands the constrained solver one stance count at a time: on the gait's
    samples, and on a batch mixing them with six-feet samples, it agrees with the dense QP."""
    from dataclasses import replace

    from octopod.constrained import solve_friction_reference
    from octopod.pipeline import solve

    name, (sc, robot, m, sl, kin, system) = gait_case
    idx = np.linspace(0, len(system) - 1, 6).round().astype(int)
    sub = system.take(idx)
    contact = sub.contact.copy()
    contact[::2] = True                               # and samples with all eight feet down
    sub = D.System(sub.Q, sub.Cq, sub.D, sub.b_leg, sub.b_mod, contact, sub.R1, sub.normals)
    fsc = replace(sc, solver="friction", friction=0.6)
    x = solve(sub, fsc, t=m.t[idx])
    xr = solve_friction_reference(sub, mu=0.6)
    scale = np.abs(xr).max(axis=1, keepdims=True)
    assert (np.abs(x - xr) / scale).max() <= 1e-6
    f = x[:, :8 * D.N_LEG].reshape(len(x), 8, 7, 6, 2)[:, :, 6, :3]
    # inside the exact cone |f_t| <= mu f_n about the normal (issue 15's default cone)
    nrm = sub.normals / np.linalg.norm(sub.normals, axis=-1, keepdims=True)
    fn = np.einsum("nli,nlik->nlk", nrm, f)
    ft = np.linalg.norm(f - nrm[..., None] * fn[:, :, None, :], axis=2)
    inside = 0.6 * fn - ft
    assert inside[contact].min() >= -1e-9 * scale.max()
    assert np.all(f[~contact] == 0.0)


def _against_reference(sub):
    """The production solve of the samples ``sub`` against the dense SVD reference: well
    conditioned, the large unknowns equal to 1e-9 relative.  Returns (x, xr, scale, big)."""
    x = D.solve(sub)
    xr, rcond = D.solve_reference(sub)
    assert rcond.min() > 1e-4
    scale = np.abs(xr).max(axis=1, keepdims=True)
    big = np.abs(xr) > 1e-4 * scale
    assert (np.abs(x - xr)[big] / np.abs(xr)[big]).max() <= 1e-9
    return x, xr, scale, big
