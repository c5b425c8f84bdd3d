"""``octopod check`` and the robot file's ``[limits]`` (README "Actuator sizing", "Is it physically
possible?"; found by audit 8: check said "ok" for a robot file whose joint limit q6 the run
reported failing from t = 0), ``--rate`` against ``--set sampling.rate``, and the comments of the
file ``octopod init`` writes."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest

from octopod.actuators import ActuatorRequirements
from octopod.cli import main
from octopod.pipeline import check_torque_modes, make_plan, run_chunks
from octopod.runner import MODE_SUFFIXES, run
from octopod.scenario import default_scenario_path, load_scenario, robot_for

DATA = Path(__file__).parent / "data"
#: the audit's scenario (20 Hz, the built-in robot with README's own [limits] example appended)
SCEN = DATA / "scen-limits.toml"
LIMITS_START = "[limits.tau19]"


def _robot_with(tmp_path, limits: str) -> Path:
    """The audit's scenario and robot in tmp_path, the robot's [limits] replaced by ``limits``."""
    robot = (DATA / "robot-limits.toml").read_text()
    (tmp_path / "robot-limits.toml").write_text(robot[:robot.index(LIMITS_START)] + limits)
    shutil.copy(SCEN, tmp_path / "scen.toml")
    return tmp_path / "scen.toml"


def _limit_line(out, name):
    lines = [ln for ln in out.splitlines() if ln.strip().startswith(f"{name}: ")]
    assert len(lines) == 1, (name, out)
    return lines[0].strip()


def test_check_fails_the_audits_limits_as_the_run_does(tmp_path, capsys):
    """The audit's scenario: not "ok"; the failing checks named on the first line; each limit's
    line with the run's own worst value and limit; the run's limit warnings on stderr; exit 0,
    check's status for every verdict (a failing friction check too)."""
    assert main(["check", str(SCEN)]) == 0
    cap = capsys.readouterr()
    first = cap.out.splitlines()[0]
    assert ": ok:" not in first
    assert ": infeasible (actuator_limits, joint_limits):" in first, first
    assert "q6: rad beyond its range" in _limit_line(cap.out, "joint_limits")
    assert _limit_line(cap.out, "joint_limits").startswith("joint_limits: FAIL: worst 1.169 ")
    assert _limit_line(cap.out, "q6").startswith("q6: FAIL: worst -2.169 against -1 rad")
    assert "first failure at t = 0.000 s (leg 1)" in _limit_line(cap.out, "q6")
    assert "torques: the dynamic min-norm torques, as the run's" in cap.out
    assert "octopod: warning: joint limit q6 exceeded first at t = 0.0000 s on leg 1" in cap.err

    out = tmp_path / "run"
    assert main(["run", str(SCEN), "--out", str(out), "--no-plots", "--no-report"]) == 0
    run_err = capsys.readouterr().err
    feas = json.loads((out / "summary.json").read_text())["feasibility"]
    for table in ("actuator_limits", "joint_limits"):
        assert feas[table]["pass"] is False
        for k, e in feas[table]["checks"].items():
            state = "pass" if e["pass"] else "FAIL"
            assert _limit_line(cap.out, k).startswith(
                f"{k}: {state}: worst {e['value']:.4g} against {e['limit']:.4g} {e['unit']} "
                f"(by {e['excess']:.4g})"), (k, e)
    limit_warnings = [ln for ln in run_err.splitlines() if " limit " in ln]
    assert len(limit_warnings) == 4                    # 3 actuator limits, q6
    assert all(w in cap.err.splitlines() for w in limit_warnings)


@pytest.mark.parametrize("mode", ["both", "dynamic", "static"])
def test_check_limits_are_the_runs_to_the_last_bit(tmp_path, mode):
    """What check feeds the run's collector (its own chunks: angles, rates and the min-norm
    solution it computes anyway) gives the run's actuator_limits and joint_limits tables
    exactly, in each dynamics.mode (the torques checked: dynamic if the run computes them)."""
    ov = {"dynamics.mode": mode}
    sc = load_scenario(SCEN, ov)
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    assert check_torque_modes(plan) == MODE_SUFFIXES[mode]
    limits = ActuatorRequirements(sc, robot, plan, check_torque_modes(plan))
    for start, _stop, (res, _reac, st, _secs) in run_chunks(plan, jobs=1,
                                                            dynamics="static-feasibility"):
        limits.add(start, res, st)
    mine = limits.feasibility()
    r = run(SCEN, out=tmp_path / "r", plots=False, report=False, jobs=1, overrides=ov)
    assert set(mine) == {"actuator_limits", "joint_limits"}
    assert mine == {k: r.summary["feasibility"][k] for k in mine}
    assert mine["actuator_limits"]["mode"] == ("static" if mode == "static" else "dynamic")
    assert limits.warnings() == [w for w in r.warnings if " limit " in w]


def test_check_torque_modes_only_where_check_has_the_runs_torques():
    """The torques check takes: the run's modes with actuator limits and the min-norm solver;
    none without actuator limits or with a constrained solver."""
    for solver in ("min-norm", "friction", "torque"):
        for mode, suffixes in MODE_SUFFIXES.items():
            for actuators in ({}, {"tau19": None}):
                plan = SimpleNamespace(scenario=SimpleNamespace(solver=solver, mode=mode),
                                       robot=SimpleNamespace(limits=SimpleNamespace(
                                           actuators=actuators)))
                want = suffixes if actuators and solver == "min-norm" else ()
                assert check_torque_modes(plan) == want


def test_check_with_a_constrained_solver_says_it_leaves_the_torques_to_the_run(tmp_path,
                                                                                capsys):
    """With "friction" check has no torques of the run's solver: the angle and speed limits
    (kinematic) are still checked, and a line names the torque limits it does not test."""
    assert main(["check", str(SCEN), "--set", "dynamics.solver=friction"]) == 0
    out = capsys.readouterr().out
    assert ": infeasible (actuator_limits, joint_limits):" in out.splitlines()[0]
    assert _limit_line(out, "q6").startswith("q6: FAIL: worst -2.169 against -1 rad")
    assert _limit_line(out, "tau19.max_speed").startswith("tau19.max_speed: FAIL: worst 7.037 ")
    untested = _limit_line(out, "actuator torque limits")
    assert "not tested by check (tau19.peak_torque, tau19.dc_line, tau19.rms_torque)" in untested
    assert "octopod run tests them" in untested and "friction" in untested
    assert "tau19.peak_torque: " not in out.replace(untested, "")
    # torque limits only: "ok" (the checks it makes pass) saying what it did not test (trust
    # 9: a plain "ok"), with the line; min-norm: they fail
    p = _robot_with(tmp_path, "[limits.tau19]\npeak_torque = 6.0\n")
    assert main(["check", str(p), "--set", "dynamics.solver=torque"]) == 0
    out = capsys.readouterr().out
    assert ': ok (torque limits not tested: solver "torque"):' in out.splitlines()[0]
    assert "not tested by check (tau19.peak_torque): the torque solver's" in out
    assert "actuator_limits:" not in out
    assert main(["check", str(p)]) == 0
    out = capsys.readouterr().out
    assert ": infeasible (actuator_limits):" in out.splitlines()[0]
    assert _limit_line(out, "tau19.peak_torque").startswith("tau19.peak_torque: FAIL: worst 14.02 ")
    assert "not tested" not in out


def test_check_is_ok_where_the_limits_hold(tmp_path, capsys):
    """Generous limits: every limit line "pass", check "ok", and the run passes them too."""
    p = _robot_with(tmp_path, "[limits.tau19]\npeak_torque = 100.0\nrms_torque = 50.0\n"
                              "max_speed = 20.0\nstall_torque = 200.0\nno_load_speed = 50.0\n"
                              "[limits.angles]\nq6 = [-2.5, -1.5]\nq19 = [-1.0, 0.5]\n")
    assert main(["check", str(p)]) == 0
    out = capsys.readouterr().out
    assert ": ok:" in out.splitlines()[0]
    for k in ("actuator_limits", "joint_limits", "tau19.peak_torque", "tau19.rms_torque",
              "tau19.max_speed", "tau19.dc_line", "q6", "q19"):
        assert ": pass: worst " in _limit_line(out, k)
    r = run(p, out=tmp_path / "r", plots=False, report=False, jobs=1)
    assert r.summary["feasibility"]["actuator_limits"]["pass"] is True
    assert r.summary["feasibility"]["joint_limits"]["pass"] is True


def test_check_without_limits_prints_no_limits(capsys):
    assert main(["check", str(default_scenario_path()), "--rate", "5"]) == 0
    out = capsys.readouterr().out
    assert ": ok:" in out.splitlines()[0]
    assert "limits" not in out


def test_rate_and_set_sampling_rate_must_agree(tmp_path, capsys):
    """--rate HZ is --set sampling.rate=HZ: two different rates are refused (exit 2, one line,
    no folder), the same rate twice is accepted, either alone works."""
    default = str(default_scenario_path())
    for cmd in (["check", default], ["run", default, "--out", str(tmp_path / "o"), "--no-plots"]):
        assert main(cmd + ["--rate", "20", "--set", "sampling.rate=50"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        assert err.startswith("octopod: error: command line, key '--rate', value 20.0: "
                              "conflicts with --set sampling.rate=50"), err
    assert not (tmp_path / "o").exists()
    assert main(["check", default, "--set", "sampling.rate=5", "--rate", "10"]) == 2
    capsys.readouterr()
    for args, samples in ((["--rate", "5", "--set", "sampling.rate=5"], 201),
                          (["--rate", "5.0", "--set", "sampling.rate=5.0"], 201),
                          (["--set", "sampling.rate=4"], 161), (["--rate", "4"], 161)):
        assert main(["check", default, *args]) == 0, args
        assert f": ok: {samples} samples," in capsys.readouterr().out, args


def test_init_writes_no_stale_comments(tmp_path):
    """The file init writes: the constrained solvers keep the feet in the exact cone by default
    (dynamics.cone = "exact"; the pyramid is the option), mu serves every run's friction check,
    and the zoomed figures' cycle has one phase per group of gait.order (audit 8)."""
    f = tmp_path / "mine.toml"
    assert main(["init", str(f)]) == 0
    text = f.read_text()
    sc = load_scenario(f)
    assert sc.cone == "exact"
    dyn = text[text.index("[dynamics]"):text.index("[sampling]")]
    solver = dyn[dyn.index("solver ="):dyn.index("gravity =")]
    assert "pyramid" not in solver and "friction cone" in solver and "their cones" in solver
    # the pyramid is named only as the cone's option
    cone = dyn[dyn.index("cone ="):dyn.index("on_infeasible =")]
    assert text.count("pyramid") == cone.count("pyramid") == 1
    assert re.search(r'cone = "exact" +# friction cone', dyn)
    friction = dyn[dyn.index("friction ="):dyn.index("min_normal_force =")]
    assert "every run's friction check" in friction
    assert "(four phases)" not in text and "one phase per group of gait.order" in text
