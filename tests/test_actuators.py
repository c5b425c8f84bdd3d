"""Actuator sizing (issue 11): the roll-ups against the results table, work and power by an
independent computation, limits in the robot file (violations, bad tables), the torque–speed
histograms and their envelope, the zoomed figures, the column metadata."""

from __future__ import annotations

import csv
import json

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from scipy.integrate import trapezoid

import octopod
from octopod.actuators import ActuatorRequirements, GrowingHistogram, format_table
from octopod.cli import main
from octopod.columns import describe
from octopod.figures import CYCLE_SUFFIX, cycle_window, figure_names, make_figures
from octopod.model import builtin_robot_path, load_robot
from octopod.pipeline import make_plan, reaction_columns, result_columns
from octopod.scenario import load_scenario, robot_for

RATE = 20.0          # 801 samples: two chunks of the run
ANGLE = {"tau2": "q2", "tau6": "q6", "tau19": "q19"}


def read_table(path):
    t = pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)
    return {k: np.asarray(v) for k, v in t.to_pydict().items()}


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    out = tmp_path_factory.mktemp("act") / "base"
    r = octopod.run(None, out=out, plots=False, jobs=1, overrides={"sampling.rate": RATE})
    return r, read_table(out / "results.csv")


def _robot_with(tmp_path, limits: str):
    p = tmp_path / "r.toml"
    p.write_text(builtin_robot_path().read_text() + "\n" + limits)
    sc = tmp_path / "s.toml"
    sc.write_text(f'name = "lim"\n[robot]\nfile = "r.toml"\n[sampling]\nrate = {RATE}\n')
    return sc


def _legs(res, fmt):
    return np.stack([res[fmt.format(i=i)] for i in range(1, 9)], 1)


# -- roll-ups ------------------------------------------------------------------------------------

def test_rollup_per_type_set_and_leg_equals_the_results_table(base):
    r, res = base
    by = r.summary["actuators_by_type"]
    t = res["t"]
    long = load_robot().long
    for a, q in ANGLE.items():
        rate = _legs(res, f"leg{{i}}_{q}_d")
        for mode, suffix in (("dynamic", ""), ("static", "_static")):
            tau = _legs(res, f"leg{{i}}_{a}{suffix}")
            p = tau * rate
            for scope, legs in (("all", np.arange(8)), ("long", np.flatnonzero(long)),
                                ("short", np.flatnonzero(~long))):
                e = by[a]["all"][mode] if scope == "all" else by[a]["sets"][scope][mode]
                sub = np.abs(tau[:, legs])
                j, k = np.unravel_index(np.argmax(sub), sub.shape)
                assert e["peak_abs_torque_Nm"] == sub.max()
                assert e["peak_torque_leg"] == legs[k] + 1 and e["peak_torque_time_s"] == t[j]
                assert e["rate_at_peak_torque_rad_s"] == rate[j, legs[k]]
                rms = np.sqrt(np.mean(tau[:, legs] ** 2, 0))
                assert e["rms_torque_Nm"] == pytest.approx(rms.max(), rel=1e-12)
                assert e["rms_torque_leg"] == legs[np.argmax(rms)] + 1
                assert e["peak_abs_rate_rad_s"] == np.abs(rate[:, legs]).max()
                assert e["peak_mechanical_power_W"] == np.abs(p[:, legs]).max()
                # work: the trapezoid of the clipped power over the samples, summed over legs
                wpos = sum(trapezoid(np.maximum(p[:, i], 0), t) for i in legs)
                wneg = sum(trapezoid(np.minimum(p[:, i], 0), t) for i in legs)
                assert e["positive_work_J"] == pytest.approx(wpos, rel=1e-12)
                assert e["negative_work_J"] == pytest.approx(wneg, rel=1e-12)
                assert e["positive_work_J"] > 0 > e["negative_work_J"]
            for i in range(8):
                e = by[a]["legs"][f"leg{i + 1}"][mode]
                assert by[a]["legs"][f"leg{i + 1}"]["set"] == ("long" if long[i] else "short")
                assert e["peak_abs_torque_Nm"] == np.abs(tau[:, i]).max()
                assert e["peak_torque_time_s"] == t[np.argmax(np.abs(tau[:, i]))]
                assert e["positive_work_J"] == pytest.approx(
                    trapezoid(np.maximum(p[:, i], 0), t), rel=1e-12)
    # and the old per-actuator table still agrees
    assert r.summary["actuators"]["leg3_tau19"]["dynamic"]["peak_abs_torque_Nm"] == \
        by["tau19"]["legs"]["leg3"]["dynamic"]["peak_abs_torque_Nm"]


def test_work_by_an_independent_computation_on_a_known_motion():
    """τ = k sin t, θ̇ = cos t on [0, 2π]: P = k sin 2t / 2, W+ = k, W− = −k (analytic), and the
    accumulation over uneven chunks equals one trapezoid over all samples."""
    from octopod.actuators import _Mode
    t = np.linspace(0, 2 * np.pi, 4001)
    tau = np.sin(t)[:, None] * np.arange(1, 9)
    rate = np.cos(t)[:, None] * np.ones(8)
    m = _Mode()
    for a, b in ((0, 7), (7, 1500), (1500, 1501), (1501, 4001)):
        m.add(t[a:b], tau[a:b], rate[a:b])
    np.testing.assert_allclose(m.w_pos, np.arange(1, 9), rtol=1e-5)
    np.testing.assert_allclose(m.w_neg, -np.arange(1, 9), rtol=1e-5)
    p = tau * rate
    np.testing.assert_allclose(m.w_pos, trapezoid(np.maximum(p, 0), t, axis=0), rtol=1e-13)
    np.testing.assert_allclose(m.power.value, np.abs(p).max(0))
    np.testing.assert_allclose(m.rms, np.sqrt(np.mean(tau ** 2, 0)), rtol=1e-13)


def test_energy_and_cost_of_transport(base):
    r, res = base
    e = r.summary["energy"]
    t = res["t"]
    total = 0.0
    for a, q in ANGLE.items():
        p = _legs(res, f"leg{{i}}_{a}") * _legs(res, f"leg{{i}}_{q}_d")
        total += trapezoid(np.maximum(p, 0), t, axis=0).sum()
    robot = load_robot()
    assert e["dynamic"]["positive_work_J"] == pytest.approx(total, rel=1e-12)
    assert e["distance_m"] == pytest.approx(3.0, rel=1e-9)        # the straight 3 m path
    assert e["total_mass_kg"] == robot.total_mass
    assert e["dynamic"]["cost_of_transport"] == pytest.approx(
        total / (robot.total_mass * 9.81 * 3.0), rel=1e-12)
    assert e["static"]["positive_work_J"] > 0
    table = format_table(r.summary)
    assert "cost of transport" in table and "tau19  short" in table


def test_the_actuators_net_work_is_the_change_of_energy(base):
    """Physics check: stance feet do not move, swing feet carry no force, the passive joints
    take no moment about their axes and the spherical joint is internal, so Σ τ θ̇ is the rate of
    change of the robot's kinetic plus potential energy (dynamic), of its potential energy
    (static). The default run starts and ends at rest at the same height: the net work of all
    24 actuators, W+ + W−, must vanish up to the trapezoid's error (measured 1.5e-4 of W+)."""
    r, _ = base
    for mode in ("dynamic", "static"):
        e = r.summary["energy"][mode]
        assert abs(e["positive_work_J"] + e["negative_work_J"]) < 1e-3 * e["positive_work_J"]


def test_actuators_csv_holds_the_summary(base):
    r, _ = base
    rows = list(csv.DictReader(open(r.folder / "actuators.csv")))
    assert len(rows) == 3 * 11 * 2                   # actuators x (all, 2 sets, 8 legs) x modes
    by = r.summary["actuators_by_type"]
    row = next(x for x in rows if x["actuator"] == "tau6" and x["scope"] == "short"
               and x["mode"] == "static")
    e = by["tau6"]["sets"]["short"]["static"]
    assert float(row["peak_abs_torque_Nm"]) == e["peak_abs_torque_Nm"]
    assert int(row["peak_torque_leg"]) == e["peak_torque_leg"] and row["legs"] == "3 4 5 6"


# -- limits --------------------------------------------------------------------------------------

def test_a_limit_below_the_peak_is_a_violation_with_leg_and_time(base, tmp_path, capsys):
    r, res = base
    peak = r.summary["actuators_by_type"]["tau19"]["all"]["dynamic"]
    limit = 0.9 * peak["peak_abs_torque_Nm"]
    lo, hi = float(np.min(_legs(res, "leg{i}_q6"))) - 1.0, float(np.max(_legs(res, "leg{i}_q6"))) - 0.01
    sc = _robot_with(tmp_path, f"[limits.tau19]\npeak_torque = {limit!r}\n"
                               f"[limits.angles]\nq6 = [{lo}, {hi!r}]\n")
    out = tmp_path / "o"
    assert main(["run", str(sc), "--out", str(out), "--no-plots", "--jobs", "1"]) == 0
    cap = capsys.readouterr()
    s = json.loads((out / "summary.json").read_text())
    f = s["feasibility"]["actuator_limits"]
    assert f["pass"] is False and f["mode"] == "dynamic"
    assert f["worst"] == pytest.approx(1 / 0.9)
    assert f["leg"] == peak["peak_torque_leg"] and f["time_s"] == peak["peak_torque_time_s"]
    # the first sample of any leg above the limit
    a = np.abs(_legs(res, "leg{i}_tau19"))
    j = int(np.flatnonzero((a > limit).any(1))[0])
    leg = int(np.argmax(np.where(a[j] > limit, a[j], -np.inf)))
    assert f["first_failure_s"] == res["t"][j]
    assert f["first_failure"]["leg"] == leg + 1
    assert f["first_failure"]["excess"] == pytest.approx(a[j, leg] - limit)
    assert f["checks"]["tau19.peak_torque"]["limit"] == limit
    # the joint range
    g = s["feasibility"]["joint_limits"]
    q6 = _legs(res, "leg{i}_q6")
    assert g["pass"] is False and g["angle"] == "q6"
    assert g["worst"] == pytest.approx(q6.max() - hi)
    j, k = np.unravel_index(np.argmax(q6), q6.shape)
    assert g["leg"] == k + 1 and g["time_s"] == res["t"][j]
    assert g["first_failure_s"] == res["t"][np.flatnonzero((q6 > hi).any(1))[0]]
    # on stderr, and in the printed table
    assert "actuator limit tau19.peak_torque exceeded first at t = " in cap.err
    assert "joint limit q6 exceeded" in cap.err
    # the worst as value, limit and excess (the audit read its value alone as the excess)
    line = next(ln for ln in cap.err.splitlines() if "joint limit q6 exceeded" in ln)
    assert f"worst {q6.max():.4g} against {hi:.4g} (by {q6.max() - hi:.4g})" in line
    assert "actuator limits: FAIL" in cap.out
    assert any("tau19.peak_torque" in w for w in s["warnings"])


def test_limits_above_the_run_pass_and_every_kind_is_checked(base, tmp_path, capsys):
    r, res = base
    by = r.summary["actuators_by_type"]
    lines = []
    for a in ANGLE:
        e = by[a]["all"]["dynamic"]
        tp, w = e["peak_abs_torque_Nm"], e["peak_abs_rate_rad_s"]
        lines += [f"[limits.{a}]", f"peak_torque = {1.1 * tp!r}", f"rms_torque = {tp!r}",
                  f"max_speed = {1.1 * w!r}", f"stall_torque = {2.2 * tp!r}",
                  f"no_load_speed = {2.2 * w!r}"]
    lines += ["[limits.angles]"] + [f"{q} = [-6.0, 6.0]" for q in ("q2", "q6", "q19", "q16")]
    sc = _robot_with(tmp_path, "\n".join(lines) + "\n")
    out = tmp_path / "o"
    assert main(["run", str(sc), "--out", str(out), "--no-plots", "--jobs", "1"]) == 0
    assert "limit" not in capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    f = s["feasibility"]["actuator_limits"]
    assert f["pass"] is True and f["first_failure_s"] is None
    assert set(f["checks"]) == {f"{a}.{q}" for a in ANGLE for q in
                                ("peak_torque", "rms_torque", "max_speed", "dc_line")}
    assert f["checks"]["tau6.peak_torque"]["worst"] == pytest.approx(1 / 1.1)
    assert f["checks"]["tau6.max_speed"]["worst"] == pytest.approx(1 / 1.1)
    # the DC line: |τ|/stall + |θ̇|/no_load, the largest over the samples
    tau, rate = np.abs(_legs(res, "leg{i}_tau2")), np.abs(_legs(res, "leg{i}_q2_d"))
    e = by["tau2"]["all"]["dynamic"]
    dc = tau / (2.2 * e["peak_abs_torque_Nm"]) + rate / (2.2 * e["peak_abs_rate_rad_s"])
    assert f["checks"]["tau2.dc_line"]["worst"] == pytest.approx(dc.max(), rel=1e-12)
    rms = by["tau19"]["all"]["dynamic"]["rms_torque_Nm"]
    assert f["checks"]["tau19.rms_torque"]["worst"] == pytest.approx(
        rms / by["tau19"]["all"]["dynamic"]["peak_abs_torque_Nm"])
    assert s["feasibility"]["joint_limits"]["pass"] is True
    assert s["feasibility"]["joint_limits"]["worst"] < 0            # a margin inside the range


def test_per_set_limits_and_the_built_in_robot_has_none(tmp_path):
    assert not load_robot().limits
    p = tmp_path / "r.toml"
    p.write_text(builtin_robot_path().read_text() + "\n[limits.tau6]\npeak_torque = 3.0\n"
                 "[limits.tau6.short]\npeak_torque = 1.5\nmax_speed = 2.0\n")
    lim = load_robot(p).limits.actuators["tau6"]
    np.testing.assert_array_equal(lim.peak_torque, [3, 3, 1.5, 1.5, 1.5, 1.5, 3, 3])
    assert np.isnan(lim.max_speed[[0, 1, 6, 7]]).all() and (lim.max_speed[2:6] == 2).all()
    with pytest.raises(ValueError):
        lim.peak_torque[0] = 1.0                        # read-only
    with pytest.raises(TypeError):
        load_robot(p).limits.angles["q6"] = (0, 1)


BAD_LIMITS = [
    ("negative", "[limits.tau19]\npeak_torque = -1.0\n", "limits.tau19.peak_torque", "> 0"),
    ("zero", "[limits.tau2]\nmax_speed = 0\n", "limits.tau2.max_speed", "> 0"),
    ("not finite", "[limits.tau2]\nmax_speed = inf\n", "limits.tau2.max_speed", "finite"),
    ("not a number", "[limits.tau2]\nrms_torque = \"3\"\n", "limits.tau2.rms_torque",
     "expected a number"),
    ("unknown actuator", "[limits.tau3]\npeak_torque = 1.0\n", "limits.tau3", "unknown key"),
    ("unknown limit", "[limits.tau6]\npeak = 1.0\n", "limits.tau6.peak", "unknown key"),
    ("unknown set", "[limits.tau6.medium]\npeak_torque = 1.0\n", "limits.tau6.medium",
     "unknown key"),
    ("negative in a set", "[limits.tau6.short]\npeak_torque = -2.0\n",
     "limits.tau6.short.peak_torque", "> 0"),
    ("half a motor line", "[limits.tau6]\nstall_torque = 2.0\n", "limits.tau6.no_load_speed",
     "needs both"),
    ("rms above peak", "[limits.tau6]\npeak_torque = 1.0\nrms_torque = 2.0\n",
     "limits.tau6.rms_torque", "<= peak_torque"),
    ("lo > hi", "[limits.angles]\nq6 = [1.0, -1.0]\n", "limits.angles.q6", "lo < hi"),
    ("unknown angle", "[limits.angles]\nq7 = [-1.0, 1.0]\n", "limits.angles.q7", "unknown key"),
    ("angle not finite", "[limits.angles]\nq2 = [-1.0, nan]\n", "limits.angles.q2[1]",
     "finite"),
    ("angle not a pair", "[limits.angles]\nq2 = [1.0]\n", "limits.angles.q2", "list of 2"),
    ("not a table", "limits = 3\n", "limits", "expected a table"),
]


@pytest.mark.parametrize("what,text,key,reason", BAD_LIMITS, ids=[b[0] for b in BAD_LIMITS])
def test_bad_limit_tables_exit_2_naming_the_key(tmp_path, capsys, what, text, key, reason):
    if text.startswith("limits ="):
        p = tmp_path / "r.toml"
        p.write_text(text + builtin_robot_path().read_text())
        sc = tmp_path / "s.toml"
        sc.write_text('[robot]\nfile = "r.toml"\n')
    else:
        sc = _robot_with(tmp_path, text)
    assert main(["run", str(sc), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert err.count("octopod: error:") == 1 and "Traceback" not in err
    assert f"key '{key}'" in err and reason in err and "r.toml" in err, err
    assert not (tmp_path / "o").exists()


# -- torque-speed figures ------------------------------------------------------------------------

def test_growing_histogram_counts_exactly_like_numpy():
    rng = np.random.default_rng(3)
    h = GrowingHistogram(2, bins=16)
    xs, ys, ws = [], [], []
    for scale in (0.01, 0.1, 1.0, 7.0, 0.5):          # the range grows chunk by chunk
        x, y = rng.uniform(0, scale, 300), rng.uniform(0, 3 * scale, 300)
        w = rng.integers(0, 2, 300)
        h.add(w, x, y)
        xs.append(x), ys.append(y), ws.append(w)
    x, y, w = map(np.concatenate, (xs, ys, ws))
    ex, ey = h.edges()
    assert ex[-1] > x.max() and ey[-1] > y.max() and ex[-1] < 4 * x.max()
    for k in (0, 1):
        ref, _, _ = np.histogram2d(x[w == k], y[w == k], bins=(ex, ey))
        np.testing.assert_array_equal(h.counts[k], ref)
    assert h.total == 1500


def _same(a, b, where=""):
    """Nested summaries equal, numbers to round-off (sums over different chunks)."""
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12), where
    else:
        assert a == b, where


def _collector(tmp_path, limits=""):
    """The run's collector fed with the results table in uneven chunks."""
    sc_file = _robot_with(tmp_path, limits)
    sc = load_scenario(sc_file)
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    return sc, robot, plan, ActuatorRequirements(sc, robot, plan, ("", "_static"))


def test_torque_speed_figure_counts_every_sample_and_draws_the_envelope(base, tmp_path):
    r, res = base
    n = len(res["t"])
    sc, robot, plan, c = _collector(tmp_path, "[limits.tau19]\npeak_torque = 15.0\n"
                                              "stall_torque = 20.0\nno_load_speed = 9.0\n"
                                              "[limits.tau19.short]\npeak_torque = 13.0\n")
    for a, b in ((0, 100), (100, 613), (613, n)):
        c.add(a, {k: v[a:b] for k, v in res.items()}, {})
    # the same summary as the run's, which saw other chunks
    _same(c.by_type(), r.summary["actuators_by_type"])
    figs = c.figures()
    assert sorted(figs) == [f"torque_speed_tau{k}.png" for k in (19, 2, 6)]
    fig = figs["torque_speed_tau19.png"]
    axes = [ax for ax in fig.axes if ax.get_images()]
    assert len(axes) == 4
    contact = _legs(res, "leg{i}_contact")
    total = 0
    for ax in axes:
        counts = ax.get_images()[0].get_array()
        kind = "long" if "long" in ax.get_title() else "short"
        phase = "stance" if "stance" in ax.get_title() else "swing"
        legs = np.flatnonzero(robot.long if kind == "long" else ~robot.long)
        expect = int((contact[:, legs] == (phase == "stance")).sum())
        assert int(counts.sum()) == expect, ax.get_title()
        total += int(counts.sum())
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        assert lines["peak torque"].get_ydata()[0] == (15.0 if kind == "long" else 13.0)
        np.testing.assert_array_equal(lines["DC motor line"].get_xydata(), [[0, 20.0], [9.0, 0]])
        assert "max speed" not in lines
        assert ax.get_ylim()[1] >= 20.0
        if phase == "swing":
            assert ax.get_xlim()[1] >= 9.0
        else:       # stance: the range of its data
            edges = ax.get_images()[0].get_extent()
            assert ax.get_xlim()[1] <= edges[1]
    assert total == 8 * n
    # without limits: no envelope
    (tmp_path / "none").mkdir()
    sc, robot, plan, c = _collector(tmp_path / "none")
    c.add(0, res, {})
    ax = c.figures()["torque_speed_tau6.png"].axes[0]
    assert not ax.get_lines() and int(ax.get_images()[0].get_array().sum()) > 0


def test_the_written_torque_speed_figures_are_those_of_new_figures(base, tmp_path):
    """``finish`` draws the three figures into one Figure (its axes and colorbars kept), the
    fast way (``figures.paint_painters``), and so do the figure processes of a run
    (``start_figures(painters=...)``, among the other figures): the same pixels as each drawn
    into a new Figure (``figures()``) and saved by ``save_figures``, with an envelope and a
    legend (a limit set) and without, tau19 first and its envelope gone in the next."""
    import matplotlib.image as mpimg
    from octopod import figures
    from octopod.figures import paint_painters, save_figures, start_figures
    r, res = base
    limits = ("[limits.tau19]\npeak_torque = 15.0\nstall_torque = 20.0\nno_load_speed = 9.0\n"
              "rms_torque = 6.0\n[limits.tau2]\nmax_speed = 3.0\n")
    data = {k: v[::40] for k, v in res.items()}          # (the other figures: a few points)
    for sub, lim in (("lim", limits), ("none", None)):
        (tmp_path / sub).mkdir()
        *_, c = _collector(tmp_path / sub, lim) if lim else _collector(tmp_path / sub)
        c.add(0, res, {})
        (tmp_path / sub / "run").mkdir()
        names = c.finish(tmp_path / sub / "run", plots=True)
        assert names == sorted(f"torque_speed_tau{k}.png" for k in (19, 2, 6))
        ref = save_figures(c.figures(), tmp_path / sub / "ref")
        assert ref == names
        job = start_figures(data, None, (), tmp_path / sub / "bg", jobs=2,
                            painters=c.figure_painters())
        drawn, _ = job.wait()
        assert job.names == drawn and set(names) < set(drawn)
        # with another matplotlib than the fast way's: savefig, the same pictures
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(figures, "FAST_FIGURES", False)
            assert paint_painters(c.figure_painters(), tmp_path / sub / "plain") == names
        for name in names:
            a = mpimg.imread(tmp_path / sub / "ref" / name)
            assert (a[..., 3] == 1).all()           # opaque: written as RGB the fast way
            for folder in (tmp_path / sub / "run" / "figures", tmp_path / sub / "bg",
                           tmp_path / sub / "plain"):
                b = mpimg.imread(folder / name)[..., :3]
                assert a[..., :3].shape == b.shape and np.array_equal(a[..., :3], b), \
                    (sub, name, folder.name)


def test_a_failing_painter_fails_the_wait_and_a_run_leaves_nothing(base, tmp_path, monkeypatch):
    """An error while a figure process draws a torque–speed figure is raised by
    ``FigureJob.wait``; the run that started it fails with it and leaves no folder."""
    from octopod import actuators
    from octopod.figures import start_figures
    r, res = base
    *_, c = _collector(tmp_path)
    c.add(0, res, {})

    def broken(*a, **kw):
        raise RuntimeError("no torque-speed figure")
    monkeypatch.setattr(actuators, "torque_speed_figure", broken)
    data = {k: v[::40] for k, v in res.items()}          # (the other figures: a few points)
    job = start_figures(data, None, (), tmp_path / "bg", jobs=2, painters=c.figure_painters())
    with pytest.raises(RuntimeError, match="no torque-speed figure"):
        job.wait()
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="no torque-speed figure"):
        octopod.run(None, out=out, report=False, jobs=1, overrides={"sampling.rate": 1.0})
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_figure_drawn_into_another_with_a_colorbar_less_is_a_new_one(tmp_path):
    """``torque_speed_figure(into=...)`` where the last figure had a colorbar this one has not
    (no swing samples): a new Figure, the same pixels as drawn into none (review)."""
    import matplotlib.image as mpimg
    from octopod.actuators import torque_speed_figure
    from octopod.figures import save_figures
    robot = robot_for(load_scenario())
    rng = np.random.default_rng(0)

    def hists(swing):
        a, b = GrowingHistogram(2), GrowingHistogram(2)
        a.add(rng.integers(0, 2, 500), rng.random(500), rng.random(500) * 5)
        if swing:
            b.add(rng.integers(0, 2, 500), rng.random(500) * 3, rng.random(500) * 5)
        return a, b
    first = torque_speed_figure("tau2", hists(True), robot, "x")
    h = hists(False)
    fig = torque_speed_figure("tau6", h, robot, "x", into=first)
    assert fig is not first and len(fig.axes) == 5        # four axes, one colorbar
    save_figures({"a.png": fig}, tmp_path / "into")
    save_figures({"a.png": torque_speed_figure("tau6", h, robot, "x")}, tmp_path / "new")
    assert np.array_equal(mpimg.imread(tmp_path / "into" / "a.png"),
                          mpimg.imread(tmp_path / "new" / "a.png"))


# -- zoomed figures, titles, zero line -----------------------------------------------------------

def test_zoomed_figures_show_one_gait_cycle_at_full_rate(base):
    r, res = base
    sc = load_scenario(None, {"sampling.rate": RATE})
    plan = make_plan(sc, robot_for(sc))
    T = plan.gait.phase_times
    w = cycle_window(sc, plan.gait)
    k = int(np.flatnonzero(np.isclose(T, w[0]))[0])
    assert k % 4 == 0 and w[1] == T[k + 4]               # four phases: one gait cycle
    assert w[0] <= 20.0 <= w[1]                          # around mid-run
    for leg in range(8):                                 # every leg swings once in it
        assert sum(w[0] <= a < w[1] for a, _ in plan.gait.events()[leg + 1]) == 1
    assert r.summary["figure_window_s"] == list(w)
    inside = (res["t"] >= w[0]) & (res["t"] <= w[1])
    cycle = {k_: v[inside] for k_, v in res.items()}
    decimated = {k_: v[::7] for k_, v in res.items()}
    figs = make_figures(decimated, plan.gait, cycle=cycle, window=w,
                        title="straight-3m, solver min-norm")
    names = figure_names(decimated, cycle=True)
    assert sorted(figs) == sorted(names)
    zoomed = [n for n in names if n.endswith(CYCLE_SUFFIX)]
    assert len(zoomed) == 27 + 6 + 2 + 1
    for name in zoomed:
        for ax in figs[name].axes:
            assert ax.get_xlim() == pytest.approx(w)
        assert "one gait cycle" in figs[name].axes[0].get_title()
    ax = figs["tau19_dynamic" + CYCLE_SUFFIX].axes[0]
    np.testing.assert_array_equal(ax.get_lines()[2].get_xdata(), res["t"][inside])  # full rate
    np.testing.assert_array_equal(ax.get_lines()[2].get_ydata(), res["leg3_tau19"][inside])
    for name, fig in figs.items():                       # titles: scenario and solver
        assert "straight-3m, solver min-norm" in fig.axes[0].get_title(), name
    for ax in figs["grf_static.png"].axes:               # force figures: the zero line
        zero = [ln for ln in ax.get_lines() if list(ln.get_ydata()) == [0, 0]]
        assert len(zero) == 1


def test_figure_window_in_the_scenario(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text("[figures]\nwindow = [10.0, 12.5]\n[sampling]\nrate = 5.0\n")
    s = load_scenario(sc)
    assert s.figure_window == (10.0, 12.5)
    assert cycle_window(s, None) == (10.0, 12.5)
    assert "[figures]\nwindow = [10.0, 12.5]" in octopod.scenario.scenario_toml(s)
    for bad, reason in (("[12.0, 10.0]", "t0 < t1"), ("[0.0, 41.0]", "t1 <= 40.0"),
                        ("[-1.0, 2.0]", "0 <= t0"), ("[1.0]", "two numbers"),
                        ("[1.0, nan]", "finite"), ('["a", 2]', "two numbers")):
        sc.write_text(f"[figures]\nwindow = {bad}\n")
        assert main(["run", str(sc), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
        err = capsys.readouterr().err
        # the key, or the element of it that is wrong (a non-finite number is found by the
        # file's number check first: figures.window[1])
        assert "key 'figures.window" in err and reason in err, err


# -- self-describing files -----------------------------------------------------------------------

def test_every_column_is_described_in_parquet_metadata_and_columns_csv(tmp_path):
    out = tmp_path / "pq"
    r = octopod.run(None, out=out, fmt="parquet", plots=False, jobs=1,
                    overrides={"sampling.rate": 1.0})
    for name, cols in (("results", result_columns("both")),
                       ("reactions", reaction_columns("both"))):
        schema = pq.read_schema(out / f"{name}.parquet")
        assert schema.names == cols
        for f in schema:
            md = f.metadata or {}
            assert md.get(b"unit", b"") != b"" and len(md.get(b"description", b"")) > 5, f.name
        if name == "results":
            assert schema.field("leg3_tau19_static").metadata[b"unit"] == "N·m".encode()
            assert b"static" in schema.field("leg3_tau19_static").metadata[b"description"]
    assert schema.field("leg2_j21_mx").metadata[b"unit"] == "N·m".encode()
    rows = list(csv.DictReader(open(r.folder / "columns.csv", encoding="utf-8")))
    assert len(rows) == len(result_columns("both")) + len(reaction_columns("both"))
    assert all(x["unit"] and x["description"] for x in rows)
    unit = {x["name"]: x["unit"] for x in rows if x["file"] == "results.parquet"}
    assert unit["leg4_q6_dd"] == "rad/s²" and unit["m2_z_d"] == "m/s" and unit["t"] == "s"
    # the columns of issue 15, described before they exist
    for c in ("leg3_friction_use", "mu_required", "stability_margin", "m1_stability_margin",
              "m2_stability_margin", "zmp_margin", "mu_required_static",
              "leg8_friction_use_static"):
        u, d = describe(c)
        assert u and d, c
    assert describe("no_such_column") == ("", "")


def test_the_run_prints_the_requirement_table(tmp_path, capsys):
    assert main(["run", "--rate", "2", "--out", str(tmp_path / "o"), "--no-plots",
                 "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert "actuator requirements (dynamic" in out and "tau19  long" in out
    assert "cost of transport" in out


def test_a_histogram_of_other_than_a_power_of_two_bins_is_refused():
    """The grid grows by several doublings at once (2^d bins merged): a power of two only
    (review of the ninth session: 6 bins failed in add, 16 works)."""
    for bins in (0, 1, 6, 12, 100):
        with pytest.raises(ValueError, match="power of two"):
            GrowingHistogram(1, bins)
    GrowingHistogram(1, 16).add(np.zeros(3, int), np.arange(3.0), np.arange(3.0))
