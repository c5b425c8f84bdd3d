"""Issue 10, item 6: Newton loops that do not converge raise; the robot file is read once."""

from __future__ import annotations

import os

import numpy as np
import pytest

from octopod import scenario as S
from octopod.errors import PathError
from octopod.expressions import parse_expression
from octopod.path import Surface
from octopod.scenario import geometry_of, load_scenario, robot_for


def test_surface_projection_that_does_not_converge_raises():
    # f = z² + 1 has no zero: Newton along the gradient wanders, it must not return a point
    s = Surface(parse_expression("z**2 + 1", "surface.f", ("x", "y", "z")))
    with pytest.raises(PathError, match="cannot project"):
        s.project(np.array([[0.0, 0.0, 0.3]]))
    plane = Surface(parse_expression("z - 0.1*x", "surface.f", ("x", "y", "z")))
    P = plane.project(np.array([[1.0, 2.0, 0.5]]))
    assert abs(plane.value(P)[0]) < 1e-13


def test_gamma_of_t_that_does_not_converge_raises():
    surface, curve, timing = geometry_of(load_scenario())
    g = timing.gamma(np.array([1.0, 20.0]))
    np.testing.assert_allclose(timing.arc(g.v), timing.profile(np.array([1.0, 20.0]))[0],
                               atol=1e-12)
    timing.arc = lambda gamma: np.full(np.shape(gamma), -1.0)     # an arc length with no root
    with pytest.raises(PathError, match=r"cannot find γ\(t\) at t = 20\.0000 s"):
        timing.gamma(np.array([0.0, 20.0]))


def test_the_robot_file_is_read_once(monkeypatch):
    sc = load_scenario()
    monkeypatch.setattr(S, "load_robot", lambda *a: pytest.fail("robot file read again"))
    robot = robot_for(sc)
    assert robot.height == sc.height and robot.n_legs == 8 and robot.n_modules == 2
    assert robot.legs_of_module == ((0, 1, 2, 3), (4, 5, 6, 7))


def test_report_of_a_file_says_it_is_not_a_folder(tmp_path, capsys):
    from octopod.cli import main
    f = tmp_path / "summary.json"
    f.write_text("{}")
    assert main(["report", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert "a file, not a folder" in err and str(f) in err and len(err.splitlines()) == 1
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_a_rate_that_misses_the_swings_is_warned_about(tmp_path):
    import octopod
    from octopod.pipeline import MIN_SWING_SAMPLES, make_plan, sampling_warnings
    slow = octopod.run(None, out=tmp_path / "slow", plots=False, report=False, jobs=1,
                       overrides={"sampling.rate": 5.0})
    (w,) = [w for w in slow.warnings if w.startswith("sampling.rate = 5 Hz leaves")]
    need = int(w.rsplit("at least ", 1)[1].split()[0])
    # at the rate it asks for, the shortest swing has enough samples: no warning
    sc = load_scenario(None, {"sampling.rate": float(need)})
    assert sampling_warnings(make_plan(sc, robot_for(sc))) == []
    sc = load_scenario(None, {"sampling.rate": need / 2.0})       # ≤ 5.5 samples a swing
    assert sampling_warnings(make_plan(sc, robot_for(sc)))
    assert MIN_SWING_SAMPLES == 10
    default = load_scenario()                                       # 100 Hz: enough
    assert sampling_warnings(make_plan(default, robot_for(default))) == []


def test_an_off_surface_message_says_module_2_trails_beyond_path_gamma():
    """Module 2's point trails the joint, at γ below path.gamma's start at t = 0: the message
    says so instead of naming a γ the user never gave."""
    from octopod.errors import InputError
    from octopod.pipeline import make_plan
    sc = load_scenario(None, {"path.z": "0.001*(gamma - abs(gamma))"})   # off only for γ < 0
    with pytest.raises(InputError) as e:
        make_plan(sc, robot_for(sc))
    msg = str(e.value)
    assert "leaves the surface" in msg and "module 2's point behind the joint" in msg
    assert "outside path.gamma = [0, 3]" in msg and "path.z" in msg


@pytest.mark.parametrize("jobs", [0, -1, True, 2.0, "2", (os.cpu_count() or 1) + 1, 10**6])
def test_the_library_bounds_jobs_by_the_cores_like_the_command(tmp_path, jobs):
    """octopod.run(jobs=N) takes what the command's --jobs does, 1 ... the cores: jobs=8 forked
    eight workers on two cores (found by the audit); nothing is made."""
    import octopod
    from octopod.errors import InputError
    with pytest.raises(InputError) as e:
        octopod.run(None, out=tmp_path / "out", jobs=jobs, plots=False, report=False)
    assert e.value.key == "jobs" and "within 1 ..." in str(e.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("scenario, overrides, key, words", [
    ({"name": "x"}, None, "scenario", "a scenario file's path"),
    (3, None, "scenario", "a scenario file's path"),
    (None, [("gait.stride", 0.2)], "overrides", "a dict of dotted scenario keys"),
    (None, {"gait.stride": -1}, 'overrides["gait.stride"]', "must be > 0"),
    (None, {"foo.bar": 1}, 'overrides["foo.bar"]', "unknown key")])
def test_the_library_names_its_own_arguments_in_its_errors(tmp_path, scenario, overrides, key,
                                                           words):
    """octopod.run's bad arguments are InputErrors naming octopod.run and the argument (found
    by the audit: a TypeError or AttributeError, and "command line" for an override)."""
    import octopod
    from octopod.errors import InputError
    with pytest.raises(InputError) as e:
        octopod.run(scenario, out=tmp_path / "out", overrides=overrides, plots=False,
                    report=False)
    assert e.value.file == "octopod.run" and e.value.key == key and words in str(e.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kwargs, key, words", [
    ({"scenario": "loaded", "overrides": {"gait.stride": 0.1}}, "overrides",
     "not to a loaded Scenario: pass the file's path with the overrides, or load_scenario("),
    ({"progress": 5}, "progress", "a function progress(text, done=False)"),
    ({"override_names": 5}, "override_names", "expected None or a dict"),
    ({"override_names": {"sampling.rate": 3}}, "override_names", "expected None or a dict"),
    ({"plots": "no"}, "plots", "expected True or False, got str"),
    ({"plots": 1}, "plots", "expected True or False, got int"),
    ({"report": "no"}, "report", "expected True or False, got str"),
    ({"force": None}, "force", "expected True or False, got NoneType")])
def test_the_library_refuses_arguments_it_cannot_use(tmp_path, kwargs, key, words):
    """Audit 7: a loaded Scenario with overrides was a bare ValueError, progress=5 a TypeError
    (after the folder was begun), override_names=5 an AttributeError, and plots="no" drew the
    figures (a non-empty string is true): each is one InputError naming octopod.run and the
    argument, before anything is made."""
    import octopod
    from octopod.errors import InputError
    kwargs = {"plots": False, "report": False, **kwargs}
    if kwargs.get("scenario") == "loaded":
        kwargs["scenario"] = load_scenario(None)
    with pytest.raises(InputError) as e:
        octopod.run(out=tmp_path / "out", **kwargs)
    assert e.value.file == "octopod.run" and e.value.key == key and words in str(e.value)
    assert str(e.value).startswith(f"octopod.run, key '{key}'")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("out", ["", 3, b"x"])
def test_the_library_refuses_an_out_that_is_not_a_folder_path(tmp_path, monkeypatch, out):
    """octopod.run(out="") wrote runs/<name>/ and out=3 was a TypeError (found by the review)."""
    import octopod
    from octopod.errors import InputError
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as e:
        octopod.run(None, out=out, plots=False, report=False)
    assert e.value.file == "octopod.run" and e.value.key == "out"
    assert list(tmp_path.iterdir()) == []


def test_octopod_run_takes_a_numpy_integer_for_jobs(tmp_path):
    """jobs=np.int64(1) is a whole number (a second audit: "must be a whole number within 1 ...
    2" for it)."""
    import numpy as np
    import octopod
    r = octopod.run(None, out=tmp_path / "o", plots=False, report=False, jobs=np.int64(1),
                    overrides={"sampling.rate": 5.0, "path.duration": 4.0})
    assert r.summary["jobs"] == 1 and isinstance(r.summary["jobs"], int)
