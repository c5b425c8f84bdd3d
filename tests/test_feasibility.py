"""Feasibility (issue 15): friction use, the friction a sample needs (checked against Clarabel on
the full 342-unknown problem), stability margins on hand-made cases, the ZMP at rest, the verdict
and the report of infeasible runs."""

from __future__ import annotations

import functools
import json
import re

import numpy as np
import pytest

from octopod import dynamics as D
from octopod import feasibility as F
from octopod.cli import main
from octopod.dynamics import BODY_FRAME
from octopod.feasibility import (centre_of_pressure, friction_use, mu_required,
                                 support_margin)
from octopod.kinematics import frame_jets
from octopod.model import LINK_BODIES

from helpers import assert_mu_tight, scenario_system


KERNELS = pytest.mark.parametrize("kernel", ["compiled", "numpy"])


def _square(point, kernel="compiled"):
    feet = np.zeros((1, 8, 3))
    feet[0, :4, :2] = [[-1, -1], [1, -1], [1, 1], [-1, 1]]
    feet[0, 4:, :2] = 50.0                       # not selected: far away
    mask = np.zeros((1, 8), bool)
    mask[0, [2, 0, 3, 1]] = True
    return support_margin(np.array([point]), feet, mask, kernel=kernel)[0]


@KERNELS
@pytest.mark.parametrize("point, margin", [((0.0, 0.0), 1.0), ((0.5, 0.2), 0.5),
                                           ((1.0, 0.3), 0.0), ((2.0, 0.0), -1.0),
                                           ((2.0, 2.0), -np.sqrt(2.0)), ((0.0, -1.5), -0.5)])
def test_stability_margin_of_a_square_of_feet(point, margin, kernel):
    assert _square(point, kernel) == pytest.approx(margin, abs=1e-12)


@KERNELS
def test_stability_margin_with_collinear_and_duplicate_feet(kernel):
    support_margin = functools.partial(F.support_margin, kernel=kernel)
    feet = np.zeros((2, 8, 3))
    feet[:, :6, :2] = [[0, 0], [1, 0], [2, 0], [2, 2], [0, 2], [1, 0]]   # (1,0) twice, on an edge
    mask = np.zeros((2, 8), bool)
    mask[:, :6] = True
    m = support_margin(np.array([[1.0, 0.5], [1.0, 1.0]]), feet, mask)
    assert m == pytest.approx([0.5, 1.0], abs=1e-12)
    line = feet.copy()
    line[:, :6, 1] = 0.0                           # all on one line: no support area
    # minus the distance to the segment [(0, 0), (2, 0)]: 0 on it, 0.5 beside it, 1 beyond its end
    m = support_margin(np.array([[1.0, 0.0], [1.0, 0.5]]), line, mask)
    assert m == pytest.approx([0.0, -0.5], abs=1e-12)
    assert support_margin(np.array([[3.0, 0.0]] * 2), line, mask) == pytest.approx([-1.0, -1.0])
    one = np.zeros((1, 8), bool)
    one[0, 3] = True                               # one foot at (2, 2): minus the distance to it
    assert support_margin(np.array([[2.0, 5.0]]), feet[:1], one) == pytest.approx([-3.0])
    assert np.isneginf(support_margin(np.array([[2.0, 5.0]]), feet[:1], ~np.ones((1, 8), bool)))


def test_compiled_stability_margin_agrees_with_the_numpy_reference():
    """Random feet (some coincident, some collinear), random masks of 0..8 feet, points inside
    and outside: the compiled margin equals the NumPy one to round-off."""
    rng = np.random.default_rng(7)
    n = 4000
    feet = rng.uniform(-1, 1, (n, 8, 3))
    feet[::7, 1] = feet[::7, 0]                               # a duplicate foot
    feet[::5, :, 1] = 0.3 * feet[::5, :, 0]                   # every foot on one line
    mask = rng.random((n, 8)) < rng.uniform(0, 1, (n, 1))
    point = rng.uniform(-1.5, 1.5, (n, 2))
    point[::2] *= 0.2                                         # many inside
    a = F.support_margin(point, feet, mask, kernel="compiled")
    b = F.support_margin(point, feet, mask, kernel="numpy")
    assert np.isneginf(a[~mask.any(1)]).all() and np.isneginf(b[~mask.any(1)]).all()
    fin = mask.any(1)
    assert np.abs(a[fin] - b[fin]).max() <= 1e-12
    assert (a > 0).sum() > n // 10 and (a < 0).sum() > n // 10   # both sides exercised


@pytest.fixture(scope="module")
def default_case():
    sc, robot, m, sl, kin, system = scenario_system(None, None, 400)
    x = D.solve(system)
    feet = m.feet[sl]
    _, _, (pc, Rc) = kin
    joint = pc.v[:, 0] + Rc.v[:, 0] @ robot.s1
    normals = m.surface.normal(feet)
    return sc, robot, m, sl, kin, system, x, feet, joint, normals


def _grf(x, mode):
    n = len(x)
    return x[:, :8 * D.N_LEG].reshape(n, 8, 7, 6, 2)[:, :, 6, :3, mode]


def _f12(system, x, mode):
    return np.einsum("nij,nj->ni", system.R1, x[:, 8 * D.N_LEG:8 * D.N_LEG + 3, mode])


def test_centre_of_pressure_at_rest_is_the_projected_centre_of_mass(default_case):
    """The static ground forces' centre of pressure (any plane) = the centre of mass of all 42
    bodies from the forward kinematics; each module's likewise with the joint force."""
    sc, robot, m, sl, kin, system, x, feet, joint, normals = default_case
    qj, _, (pc, Rc) = kin
    fk = frame_jets(robot, qj, pc, Rc)
    mass = robot.modules.mass                                              # (2,)
    mc = (pc.v + np.einsum("nmij,mj->nmi", Rc.v, robot.modules.cg)) * mass[None, :, None]
    num = [mc[:, 0], mc[:, 1]]
    den = [mass[0], mass[1]]
    for body in LINK_BODIES:
        f = BODY_FRAME[body]
        ine = robot.links[body]
        cgw = fk.p[f].v + np.einsum("nlij,lj->nli", fk.R[f].v, ine.cg)   # (n, 8, 3)
        for j in (0, 1):
            legs = robot.module_of_leg == j
            num[j] = num[j] + (cgw[:, legs] * ine.mass[legs, None]).sum(1)
            den[j] = den[j] + ine.mass[legs].sum()
    com = (num[0] + num[1]) / (den[0] + den[1])
    contact = system.contact
    for h in (np.zeros(len(x)), np.full(len(x), 0.3)):
        cop = centre_of_pressure(feet, _grf(x, 0), contact, h)
        assert np.abs(cop - com[:, :2]).max() <= 1e-9
    for j, sign in ((0, -1.0), (1, 1.0)):
        mask = contact & (robot.module_of_leg == j)[None]
        cj = centre_of_pressure(feet, _grf(x, 0), mask, np.zeros(len(x)),
                                extra=(joint, sign * _f12(system, x, 0)))
        assert np.abs(cj - (num[j] / den[j])[:, :2]).max() <= 1e-9


def test_friction_use_definition(default_case):
    sc, robot, m, sl, kin, system, x, feet, joint, normals = default_case
    f = _grf(x, 1)
    use = friction_use(f, normals, system.contact, 0.5)
    assert np.isnan(use[~system.contact]).all() and np.isfinite(use[system.contact]).all()
    k, i = np.argwhere(system.contact)[3]
    nrm = normals[k, i] / np.linalg.norm(normals[k, i])
    fn = f[k, i] @ nrm
    assert use[k, i] == pytest.approx(np.linalg.norm(f[k, i] - fn * nrm) / (0.5 * fn), rel=1e-12)


def test_mu_required_is_tight_on_the_full_problem(default_case):
    """Feasible at μ_req (1 + 1e-6), infeasible at μ_req (1 − 1e-3): Clarabel on the dense
    342-unknown problem, static and dynamic, on sampled instants."""
    sc, robot, m, sl, kin, system, x, feet, joint, normals = default_case
    A, b = D.dense(system)
    for mode in (0, 1):
        mu, forces, legs = mu_required(feet, joint, system.contact, normals, _grf(x, mode),
                                       _f12(system, x, mode), robot.module_of_leg)
        assert np.isfinite(mu).all() and (mu > 0).all()
        for k in (1, 4, 8):
            assert_mu_tight(A[k], b[k, :, mode], normals[k], system.contact[k], mu[k], k)


SLOPE = """
[surface]
f = "z - {s}*x"
[path]
gamma = [0.0, 1.0]
duration = 10.0
[sampling]
rate = {rate}
[dynamics]
solver = "{solver}"
friction = {mu}
on_infeasible = "{oi}"
"""


def test_report_mode_completes_and_flags_the_infeasible_samples(tmp_path):
    text = SLOPE.format(s=0.3, rate=2.0, solver="friction", mu=0.45, oi="report")
    (tmp_path / "s.toml").write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(out), "--no-plots"]) == 0
    import pyarrow.csv as pacsv
    res = {k: np.asarray(v) for k, v in pacsv.read_csv(out / "results.csv").to_pydict().items()}
    summ = json.loads((out / "summary.json").read_text())
    for s in ("", "_static"):
        flag = res[f"infeasible{s}"] == 1
        need = res[f"mu_required{s}"]
        # flagged exactly where the sample needs more friction than the scenario has
        assert flag.any() and (~flag).any()
        assert (flag == (need > 0.45 * (1 + 1e-6))).all()
    assert summ["infeasible_samples"]["dynamic"]["count"] == int((res["infeasible"] == 1).sum())
    assert not summ["feasibility"]["friction"]["pass"]
    assert any("infeasible" in w for w in summ["warnings"])


def test_mu_required_does_not_depend_on_the_solver_that_gave_the_forces(tmp_path):
    """μ_required is a property of the motion: the same with the friction solver's
    least-violation forces (report mode, μ far too small: feet unloaded to round-off) as with
    min-norm's.  From those forces the kernel's barrier path once stalled at μ = 2.26 for an
    optimum of 0.118 (t = 5.6 s of this case, found by a new user's trial), and the run's
    headline said "the motion needs μ ≥ 2.26"."""
    import octopod
    import pyarrow.csv as pacsv
    (tmp_path / "s.toml").write_text('name = "short"\n[path]\nx = "gamma"\n'
                                     'gamma = [0.0, 0.5]\nduration = 8.0\n')
    base = {"sampling.rate": 20.0, "dynamics.friction": 0.1}
    runs = {}
    for name, extra in (("min-norm", {}), ("friction", {"dynamics.solver": "friction",
                                                        "dynamics.on_infeasible": "report"})):
        r = octopod.run(tmp_path / "s.toml", out=tmp_path / name, plots=False, report=False,
                        jobs=1, overrides={**base, **extra})
        runs[name] = (r.summary["friction_needed"],
                      pacsv.read_csv(tmp_path / name / "results.csv").to_pydict())
    (need_a, res_a), (need_b, res_b) = runs["min-norm"], runs["friction"]
    assert (np.asarray(res_b["infeasible"]) == 1).any()          # the forces were infeasible
    for mode in ("dynamic", "static"):
        assert abs(need_b[mode] - need_a[mode]) <= 1e-6 * need_a[mode], (mode, need_a, need_b)
    for c in ("mu_required", "mu_required_static"):
        a, b = np.asarray(res_a[c], float), np.asarray(res_b[c], float)
        assert np.isfinite(a).all() and np.isfinite(b).all()
        assert np.abs(b - a).max() <= 1e-6 * (1 + a.max()), c


def test_min_norm_run_reports_the_friction_it_needs(tmp_path, capsys):
    """A 10 % slope with the thesis' solver: exit 0, a warning, the needed μ in summary.json;
    the friction solver then holds at 1.001 × that μ."""
    (tmp_path / "s.toml").write_text(SLOPE.format(s=0.1, rate=2.0, solver="min-norm", mu=0.3,
                                                  oi="error"))
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(out), "--no-plots"]) == 0
    err = capsys.readouterr().err
    summ = json.loads((out / "summary.json").read_text())
    need = max(summ["friction_needed"].values())
    assert 0.3 < need < 2.0 and "needs mu >=" in err
    # how many of the needed μ are bounds without a certificate: counted per mode
    ub = summ["friction_needed_uncertified_samples"]
    assert set(ub) == set(summ["friction_needed"]) and all(isinstance(v, int) for v in ub.values())
    assert all(0 <= v <= summ["samples"] for v in ub.values())
    (tmp_path / "t.toml").write_text(SLOPE.format(s=0.1, rate=2.0, solver="friction",
                                                  mu=round(need * 1.001, 6), oi="error"))
    assert main(["run", str(tmp_path / "t.toml"), "--out", str(tmp_path / "o2"),
                 "--no-plots"]) == 0


def test_check_prints_the_static_verdict(tmp_path, capsys):
    """octopod check: does *some* static distribution fit the cones (μ_required ≤ μ)?"""
    (tmp_path / "s.toml").write_text(SLOPE.format(s=0.1, rate=1.0, solver="min-norm", mu=0.3,
                                                  oi="error"))
    assert main(["check", str(tmp_path / "s.toml")]) == 0
    out = capsys.readouterr().out
    assert "friction: FAIL" in out and "stability:" in out and "needs mu >=" in out
    assert ": infeasible (friction)" in out.splitlines()[0]
    (tmp_path / "s.toml").write_text(SLOPE.format(s=0.1, rate=1.0, solver="min-norm", mu=0.6,
                                                  oi="error"))
    assert main(["check", str(tmp_path / "s.toml")]) == 0
    out = capsys.readouterr().out
    assert ": ok:" in out.splitlines()[0] and "friction: pass" in out
    # for people: values to 4 significant digits, lengths in mm, no repeated mu_required
    assert re.search(r"reach: pass: worst -?[0-9.]+ mm at t = ", out)
    assert not re.search(r"[0-9]\.[0-9]{6,}", out)
    assert "unilateral: pass: some distribution pushes with every stance foot" in out
    assert sum("mu >=" in line for line in out.splitlines()) == 1


def test_feasibility_figures(tmp_path):
    import pyarrow.csv as pacsv
    from octopod.figures import make_figures
    (tmp_path / "s.toml").write_text(SLOPE.format(s=0.1, rate=2.0, solver="min-norm", mu=0.3,
                                                  oi="error"))
    out = tmp_path / "out"
    # (a long name: every title carries it)
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(out), "--set",
                 f'name="{"a-long-scenario-name-" * 6}"']) == 0
    for name in ("friction_use_dynamic.png", "friction_use_static.png", "mu_required.png",
                 "stability_margins.png"):
        assert (out / "figures" / name).stat().st_size > 1000
    # no text runs off any figure (found by the audit: the stability margins' title at the
    # left edge, the needed μ's legend at the right): no ink in the outermost two columns
    import matplotlib.image as mpimg
    pngs = sorted((out / "figures").glob("*.png"))
    assert len(pngs) > 30
    for png in pngs:
        grey = mpimg.imread(png)[..., :3].mean(-1)
        assert grey[:, :2].min() > 0.63 and grey[:, -2:].min() > 0.63, png.name
    data = {k: np.asarray(v, float) for k, v in
            pacsv.read_csv(out / "results.csv").to_pydict().items()}
    data["mu"] = np.array([0.3])
    figs = make_figures(data)
    ax = figs["friction_use_dynamic.png"].axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert list(lines["slip (1)"].get_ydata()) == [1.0, 1.0]
    y3 = lines["leg 3"].get_ydata()
    assert np.allclose(y3, data["leg3_friction_use"], equal_nan=True)
    ax = figs["mu_required.png"].axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert list(lines["scenario's μ"].get_ydata()) == [0.3, 0.3]
    assert np.allclose(lines["dynamic"].get_ydata(), data["mu_required"])
    ax = figs["stability_margins.png"].axes[0]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert labels[:4] == ["robot", "module 1", "module 2", "ZMP"]
    assert np.allclose(ax.get_lines()[0].get_ydata(), data["stability_margin"])


CIRCLE = """
name = "circle"
[path]
x = "1.5*sin(gamma)"
y = "1.5*(1 - cos(gamma))"
gamma = [0.0, 6.283185307179586]
duration = 60.0
[sampling]
rate = 2.0
"""


@pytest.mark.parametrize("name, text, low, high", [
    ("circle", CIRCLE, 1.0, 1.5),                                        # radius 1.5 m, 60 s
    ("slope50", SLOPE.format(s=0.5, rate=2.0, solver="min-norm", mu=0.5, oi="error"), 1.5, 3.0),
])
def test_the_issue_cases_report_the_friction_they_need(tmp_path, capsys, name, text, low, high):
    """The cases of issue 15 with the thesis' solver: exit 0, the feet pull somewhere, the verdict
    fails and warns, and summary.json says what μ the motion needs."""
    (tmp_path / "s.toml").write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(out), "--no-plots"]) == 0
    err = capsys.readouterr().err
    summ = json.loads((out / "summary.json").read_text())
    need = summ["friction_needed"]["dynamic"]
    assert low < need <= high, need
    feas = summ["feasibility"]
    assert not feas["friction"]["pass"] and feas["friction"]["mu_required"]["worst"] == need
    assert "infeasible forces: friction: FAIL" in err and f"needs mu >= {need:.4g}" in err
    assert any(w.startswith("infeasible forces") for w in summ["warnings"])


def test_gravity_zero_says_the_stability_check_does_not_apply(tmp_path, capsys):
    """Found by the audit: with dynamics.gravity = 0 the stability check was "pass" without a
    value (there is no static stability margin without gravity), and the friction solver's error
    told the user to raise dynamics.friction, when no μ helps: nothing presses the feet on the
    ground. Now the check is not applicable, with the reason, in summary.json, on stderr, in
    octopod check and in the report; the solver's error names dynamics.gravity."""
    from octopod.report import feasibility_html
    (tmp_path / "s.toml").write_text('[path]\ngamma = [0.0, 0.5]\nduration = 8.0\n'
                                     '[dynamics]\ngravity = 0.0\n')
    p, out = str(tmp_path / "s.toml"), tmp_path / "out"
    assert main(["check", p, "--rate", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert ": ok:" in lines[0]
    na = [ln for ln in lines if "stability:" in ln]
    assert len(na) == 1 and "stability: n/a: dynamics.gravity = 0" in na[0], lines
    assert "no static stability margin" in na[0] and "pass" not in na[0]
    assert main(["run", p, "--out", str(out), "--no-plots", "--rate", "2"]) == 0
    err = capsys.readouterr().err
    stab = json.loads((out / "summary.json").read_text())["feasibility"]["stability"]
    assert stab["pass"] is None and stab["applicable"] is False and stab["worst"] is None
    assert "dynamics.gravity = 0" in stab["reason"]
    assert "octopod: warning: not checked: stability: n/a: dynamics.gravity = 0" in err
    html = feasibility_html(json.loads((out / "summary.json").read_text()))
    assert "<tr><td>stability</td><td>n/a</td>" in html and "; 1 n/a)" in html
    assert "no static stability margin" in html                  # the reason, in the row
    # with gravity the check applies as before: a value, and pass
    assert main(["check", str(tmp_path / "s.toml"), "--rate", "2", "--set",
                 "dynamics.gravity=9.81"]) == 0
    assert re.search(r"stability: pass: worst [0-9.]+ mm", capsys.readouterr().out)
    # the constrained solvers: the error names the missing gravity, not mu
    for solver in ("friction", "torque"):
        rc = main(["run", p, "--out", str(tmp_path / solver), "--no-plots", "--rate", "2",
                   "--set", f'dynamics.solver="{solver}"'])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert err.startswith(f"octopod: error: {p}, key 'dynamics.gravity', value 0.0: ")
        assert "no weight presses the stance feet on the ground" in err
        assert "set dynamics.gravity > 0" in err and "raise dynamics.friction" not in err
        assert not (tmp_path / solver).exists()


def test_friction_solver_flags_exactly_the_samples_that_need_more_friction(tmp_path):
    """The friction solver (exact cone, report mode) flags a sample infeasible exactly where its
    certified needed μ is above the scenario's: found by a new user's trial, the default
    scenario at 20 Hz with μ = 0.2 stopped at sample 107, whose needed μ is 0.1476 — the
    interior point had stalled above its tolerance there in a batch of 1 024 problems (it is
    tried again at a looser one, constrained.RETRY_TOL)."""
    import octopod
    import pyarrow.csv as pacsv
    r = octopod.run(None, out=tmp_path / "f", plots=False, report=False, jobs=1,
                    overrides={"sampling.rate": 20.0, "dynamics.friction": 0.2,
                               "dynamics.solver": "friction", "dynamics.on_infeasible": "report"})
    res = pacsv.read_csv(tmp_path / "f" / "results.csv").to_pydict()
    for mode in ("", "_static"):
        need = np.asarray(res[f"mu_required{mode}"], float)
        flag = np.asarray(res[f"infeasible{mode}"]) == 1
        assert flag.any() and (~flag).any()
        # (a band of 1e-6 around μ: the needed μ and the solver's tolerance)
        assert (need[flag] > 0.2 * (1 - 1e-6)).all(), need[flag].min()
        assert (need[~flag] < 0.2 * (1 + 1e-6)).all(), need[~flag].max()
    assert r.summary["feasibility"]["friction"]["pass"] is False


def test_the_pyramid_is_named_where_the_exact_cone_would_hold(tmp_path, capsys):
    """With dynamics.cone = "pyramid" a sample whose needed μ (exact cone) is below the
    scenario's can still fail: the error names dynamics.cone and says what holds (found by a new
    user's trial: "this sample needs mu >= 0.2391" after mu = 0.33 failed, and "raise
    dynamics.friction")."""
    args = ["run", "--out", str(tmp_path / "o"), "--no-plots", "--no-report", "--rate", "20",
            "--set", "dynamics.solver=friction", "--set", "dynamics.cone=pyramid",
            "--set", "dynamics.friction=0.33"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "key '--set dynamics.cone'" in err, err
    need = float(err.split("needs mu >= ")[1].split()[0])
    assert need < 0.33 and 'set dynamics.cone = "exact"' in err
    assert f"raise dynamics.friction to {np.sqrt(2) * need:.4g}" in err
    # at a μ the pyramid holds (≥ √2 × the needed μ), a minimum normal force the feet cannot
    # all carry is the cause, not the pyramid (the review)
    assert main(args + ["--set", "dynamics.friction=0.9", "--set",
                        "dynamics.min_normal_force=150"]) == 2
    err = capsys.readouterr().err.strip()
    assert "key '--set dynamics.min_normal_force'" in err and "lower dynamics.min_normal_force" \
        in err and "dynamics.cone" not in err.split(":", 2)[1], err


def test_check_says_what_its_static_verdict_leaves_to_the_solver(capsys):
    """`octopod check` (exact cone, no least normal force) warns where the scenario's solver asks
    more: the inscribed pyramid at a μ it may not hold, a minimum normal force, and a rate that
    leaves a swing unsampled, as run does (found by a new user's trial: "ok" each time, then the
    run stopped)."""
    from octopod.scenario import default_scenario_path
    base = ["check", str(default_scenario_path()), "--rate", "20", "--set",
            "dynamics.solver=friction"]
    assert main(base + ["--set", "dynamics.cone=pyramid", "--set", "dynamics.friction=0.33"]) == 0
    err = capsys.readouterr().err
    need = float(re.search(r"exact cone \(mu >= ([0-9.]+)\)", err).group(1))
    assert need < 0.33 < np.sqrt(2) * need
    sure = float(re.search(r"below dynamics.friction = ([0-9.]+)", err).group(1))
    assert 'dynamics.cone = "pyramid"' in err and abs(sure - np.sqrt(2) * need) < 1e-3
    assert "leaves 5 samples inside a swing" in err                # as run warns
    assert "along its tangent axes" in err                # (|f·t1|, |f·t2| <= mu/sqrt(2) f_n)
    # below the exact cone's need too (the check fails): the pyramid needs up to √2 × more
    main(base + ["--set", "dynamics.cone=pyramid", "--set", "dynamics.friction=0.28"])
    assert f"below dynamics.friction = {sure:.4g}" in capsys.readouterr().err
    assert main(base + ["--set", "dynamics.friction=0.9"]) == 0              # exact: no note
    assert "pyramid" not in capsys.readouterr().err
    assert main(base + ["--set", "dynamics.min_normal_force=100"]) == 0
    assert "does not test dynamics.min_normal_force = 100 N" in capsys.readouterr().err


def test_the_reports_feasibility_table_says_what_worst_is():
    """The report's feasibility table gives each worst value's quantity and unit (found by a new
    user's trial: the reach margin read 0.03051, without "m")."""
    from octopod.report import feasibility_html
    html = feasibility_html({"feasibility": {
        "reach": {"pass": True, "worst": 0.0305, "time_s": 7.0, "leg": 6, "unit": "m"},
        "unilateral": {"pass": True, "worst": 22.8, "time_s": 2.0, "leg": 6,
                       "quantity": "smallest stance normal force [N]"}}})
    assert "<th>of</th>" in html
    assert "<td>0.0305</td><td>[m]</td>" in html
    assert "<td>smallest stance normal force [N]</td>" in html


def test_a_check_over_both_modes_reports_the_mode_where_it_fails():
    """The verdict of a run of both modes: pass only if both pass, and the worst value, its
    time, leg and the failing samples from where it fails (found by the audit: "FAIL: worst
    0.998, 0 failing samples", the dynamic mode's numbers, where the static mode slipped).
    Hand-made: three samples, two stance legs; the static mode slips at t = 1 (leg 2, 1.002)
    and t = 2, the dynamic mode at t = 2 only (0.5 elsewhere); the needed μ is largest in the
    dynamic mode; one foot pulls in the static mode at t = 0."""
    from octopod.feasibility import FeasibilityCollector, verdict_lines
    from octopod.scenario import load_scenario
    sc = load_scenario()                              # μ = 0.5
    t = np.array([0.0, 1.0, 2.0])
    nan = np.nan
    res = {"t": t}
    for i in range(1, 9):
        res[f"leg{i}_contact"] = np.full(3, 1.0 if i <= 2 else 0.0)
        res[f"leg{i}_reach_margin"] = np.full(3, 0.05)
        res[f"leg{i}_friction_use"] = np.array([0.5, 0.5, 1.5]) if i == 1 else np.full(3, nan)
        res[f"leg{i}_friction_use_static"] = np.full(3, nan)
    res["leg1_friction_use"][0] = 0.2
    res["leg2_friction_use"] = np.array([0.3, 0.4, 0.2])
    res["leg1_friction_use_static"] = np.array([-0.1, 0.9, 1.2])    # pulls at t = 0
    res["leg2_friction_use_static"] = np.array([0.3, 1.002, 0.1])
    res["mu_required"] = np.array([0.1, 0.2, 0.8])
    res["mu_required_static"] = np.array([0.1, 0.6, 0.7])
    for k in ("stability_margin", "m1_stability_margin", "m2_stability_margin", "zmp_margin"):
        res[k] = np.full(3, 0.1)
    col = FeasibilityCollector(sc, ("", "_static"))
    col.add(0, res, None)
    feas = col.summary()["feasibility"]
    fr = feas["friction"]
    # the static pull at t = 0 (leg 1) is the worst: an infinite friction use ("inf")
    assert fr["pass"] is False and fr["mode"] == "static"
    assert fr["worst"] == "inf" and fr["time_s"] == 0.0 and fr["leg"] == 1
    assert fr["dynamic"]["worst"] == 1.5 and fr["dynamic"]["time_s"] == 2.0
    assert fr["first_failure_s"] == 0.0
    assert fr["failing_samples"] == 3                           # t = 0, 1, 2, once each
    assert fr["dynamic"]["failing_samples"] == 1 and fr["static"]["failing_samples"] == 3
    need = fr["mu_required"]
    assert need["worst"] == 0.8 and need["mode"] == "dynamic" and need["failing_samples"] == 2
    un = feas["unilateral"]
    assert un["pass"] is False and un["mode"] == "static" and un["failing_samples"] == 1
    line = verdict_lines({"friction": fr})[0]
    assert "worst inf" in line and "leg 1, static" in line and "mu >= 0.8 (dynamic)" in line
    # an infeasible static sample (μ_required inf) is the needed μ's worst, not the dynamic 0.8
    res["mu_required_static"] = np.array([0.1, np.inf, 0.7])
    col = FeasibilityCollector(sc, ("", "_static"))
    col.add(0, res, None)
    need = col.summary()["feasibility"]["friction"]["mu_required"]
    assert need["worst"] == "inf" and need["mode"] == "static" and need["time_s"] == 1.0
    res["mu_required_static"] = np.array([0.1, 0.6, 0.7])
    # the static mode alone failing: its numbers, not the passing dynamic mode's
    res["leg1_friction_use"] = np.array([0.2, 0.5, 0.9])
    res["leg1_friction_use_static"] = np.array([0.1, 0.9, 0.2])
    res["mu_required"] = np.array([0.1, 0.2, 0.45])
    col = FeasibilityCollector(sc, ("", "_static"))
    col.add(0, res, None)
    fr = col.summary()["feasibility"]["friction"]
    assert fr["pass"] is False and fr["mode"] == "static" and fr["worst"] == 1.002
    assert fr["time_s"] == 1.0 and fr["leg"] == 2 and fr["failing_samples"] == 1
    assert fr["mu_required"]["worst"] == 0.7 and fr["mu_required"]["mode"] == "static"
    # infeasible samples (on_infeasible = "report") in one mode only: the warnings name that
    # mode alone (audit 8b: the other mode's first time, None, was formatted: an internal error)
    res["infeasible"] = np.zeros(3)
    res["infeasible_static"] = np.array([0.0, 1.0, 0.0])
    col = FeasibilityCollector(sc, ("", "_static"))
    col.add(0, res, None)
    assert col.summary()["infeasible_samples"] == {"dynamic": {"count": 0, "first_s": None},
                                                  "static": {"count": 1, "first_s": 1.0}}
    flagged = [w for w in col.run_warnings() if w.startswith("infeasible:")]
    assert len(flagged) == 1 and "1 static sample has no" in flagged[0] and "t = 1.000 s" in flagged[0]
