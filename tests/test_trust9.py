"""Six small trust defects (session 9): a user's ``.sweep.lock`` taken as a sweep's own, a
repeated single-valued option silently overridden, ``octopod init -`` writing a file named
``-``, the library's robot overrides blamed on the command line, a negative DC-line torque
limit in a warning, and ``octopod check``'s plain "ok" over untested torque limits."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from octopod import sweep as sweep_module
from octopod.cli import main
from octopod.errors import InputError
from octopod.scenario import default_scenario_path, load_scenario, robot_for
from octopod.sweep import LOCK_NAME, _FolderClaim, run_sweep

from test_check_limits import SCEN, _limit_line, _robot_with
from test_sweep import write

HEIGHTS = """name = "heights"
scenario = "base.toml"
[[parameter]]
key = "body.height"
values = [0.16, 0.17]
"""
DEFAULT = str(default_scenario_path())


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("octopod: error: "), err
    return lines[0]


def _snapshot(folder: Path) -> dict:
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in folder.iterdir()}


# ---------------------------------------------------------------- 1: the sweep's lock file

@pytest.mark.parametrize("text", [b"my notes\n", b"", b"4242 elsewhere\nmore\n",
                                  b"1 " + b"x" * 510 + b"\n" + b"and my notes after it\n"])
def test_a_users_sweep_lock_in_an_empty_out_is_refused_untouched(tmp_path, capsys, text):
    """Trust 9: a user's own ``.sweep.lock`` alone in the folder given as --out was truncated,
    overwritten and removed at the end.  Now the folder is refused (exit 2, one line naming the
    file and --out), the file kept byte for byte, nothing else made."""
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_bytes(text)
    before = _snapshot(out)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--no-plots"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line.startswith(f"octopod: error: {out / LOCK_NAME}, key '--out': is not a sweep's "
                           "lock file"), line
    assert "nothing in it was changed" in line
    assert _snapshot(out) == before


def test_a_users_sweep_lock_beside_a_journal_is_refused_untouched(tmp_path):
    """The same file in an earlier sweep's folder (its journal there) under --resume: the claim
    refuses it rather than truncating it (the folder check lets a journal's folder through)."""
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    out.mkdir()
    (out / "journal.jsonl").write_text("")
    (out / LOCK_NAME).write_text("keep me\n")
    before = _snapshot(out)
    with pytest.raises(InputError) as e:
        run_sweep(path, out=out, resume=True, workers=1, figures=False)
    assert e.value.file == str(out / LOCK_NAME) and e.value.key == "--out"
    assert "is not a sweep's lock file" in str(e.value)
    assert _snapshot(out) == before


@pytest.mark.parametrize("tmpfile", [True, False])
def test_the_claim_makes_its_own_lock_takes_over_a_killed_sweeps_and_removes_only_its_own(
        tmp_path, monkeypatch, tmpfile):
    """The claim's lock file: made new (linked in from a nameless O_TMPFILE file already locked
    and written, or made O_EXCL where there is none), holding "<pid> <host>"; a killed sweep's
    (that text, unlocked) taken over; at the end removed only if it is still the claim's own."""
    import fcntl
    import socket
    if not tmpfile:
        monkeypatch.setattr(sweep_module, "_O_TMPFILE", None)
    links = []
    link = os.link
    monkeypatch.setattr(os, "link", lambda *a, **k: (links.append(a), link(*a, **k))[1])
    own = f"{os.getpid()} {socket.gethostname()}\n".encode()
    folder = tmp_path / "a" / "b"
    claim = _FolderClaim(folder).take()
    # the nameless file linked into place, or (no O_TMPFILE) none (review9)
    assert len(links) == (1 if tmpfile else 0)
    assert (folder / LOCK_NAME).read_bytes() == own
    fd = os.open(folder / LOCK_NAME, os.O_RDONLY)
    with pytest.raises(BlockingIOError):            # held: no other process takes it
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.close(fd)
    claim.release(remove=True)
    assert not (tmp_path / "a").exists()            # (the folders the claim made, removed)

    folder.mkdir(parents=True)
    (folder / LOCK_NAME).write_bytes(b"999999 deadhost\n")         # a SIGKILLed sweep's
    claim = _FolderClaim(folder).take()
    assert (folder / LOCK_NAME).read_bytes() == own
    # the lock file replaced by the user's meanwhile: release leaves the user's file
    (folder / "mine").write_text("user's\n")
    os.replace(folder / "mine", folder / LOCK_NAME)
    claim.release()
    assert (folder / LOCK_NAME).read_text() == "user's\n"
    with pytest.raises(InputError, match="is not a sweep's lock file"):
        _FolderClaim(folder).take()
    assert (folder / LOCK_NAME).read_text() == "user's\n"
    # a folder or a link of that name is not a sweep's either
    (folder / LOCK_NAME).unlink()
    (folder / LOCK_NAME).mkdir()
    with pytest.raises(InputError, match="is not a sweep's lock file"):
        _FolderClaim(folder).take()
    assert (folder / LOCK_NAME).is_dir()


def test_a_lock_left_by_a_killed_sweep_process_is_taken_over(tmp_path):
    """A real claim in a process killed with SIGKILL leaves its lock file (unlocked); the next
    sweep's claim takes it over."""
    folder = tmp_path / "out"
    code = ("import os, sys; from pathlib import Path; from octopod.sweep import _FolderClaim; "
            f"_FolderClaim(Path({str(folder)!r})).take(); print('taken', flush=True); "
            "os.kill(os.getpid(), 9)")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=60)
    assert p.returncode == -9 and "taken" in p.stdout, p.stderr
    left = (folder / LOCK_NAME).read_text()
    assert left.split()[0] != str(os.getpid())
    claim = _FolderClaim(folder).take()
    assert (folder / LOCK_NAME).read_text().split()[0] == str(os.getpid())
    claim.release()
    assert list(folder.iterdir()) == []


# ---------------------------------------------------------------- 2: an option given twice

@pytest.mark.parametrize("argv, key, words", [
    (["run", DEFAULT, "--rate", "20", "--rate", "21"], "--rate", "(20.0, then 21.0)"),
    (["run", DEFAULT, "--ra", "20", "--rate", "21"], "--rate", "(20.0, then 21.0)"),
    (["run", DEFAULT, "--out", "A", "--out", "B"], "--out", "('A', then 'B')"),
    (["run", DEFAULT, "--format", "csv", "--format", "parquet"], "--format",
     "('csv', then 'parquet')"),
    (["run", DEFAULT, "--jobs", "1", "--jobs", "2"], "--jobs", "(1, then 2)"),
    (["check", DEFAULT, "--rate", "5", "--rate", "6"], "--rate", "(5.0, then 6.0)"),
    (["check", DEFAULT, "--jobs", "2", "--jobs", "1"], "--jobs", "(2, then 1)"),
    (["system", DEFAULT, "--time", "1", "--time", "2", "--out", "x.npz"], "--time",
     "(1.0, then 2.0)"),
    (["system", DEFAULT, "--time", "1", "--out", "x.npz", "--out", "y.npz"], "--out",
     "('x.npz', then 'y.npz')"),
    (["sweep", "--out", "A", "--out", "B"], "--out", "('A', then 'B')"),
    (["sweep", "--workers", "1", "--workers", "2"], "--workers", "(1, then 2)"),
    (["sweep", "--scheduler", "tcp://a:1", "--scheduler", "tcp://b:1"], "--scheduler",
     "('tcp://a:1', then 'tcp://b:1')")])
def test_a_single_valued_option_given_twice_with_different_values_is_refused(
        tmp_path, monkeypatch, capsys, argv, key, words):
    """Trust 9: ``--rate 20 --rate 21`` ran at 21 Hz, the last one silently winning.  Now one
    line naming the option and both values, exit 2, before anything is made."""
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line.startswith(f"octopod: error: command line, key '{key}', value "), line
    assert f"given twice with different values {words}: give it once" in line
    assert list(tmp_path.iterdir()) == []


def test_the_same_value_twice_is_accepted(capsys):
    assert main(["check", DEFAULT, "--rate", "5", "--rate", "5.0", "--jobs", "1",
                 "--jobs", "1"]) == 0
    assert ": ok: 201 samples" in capsys.readouterr().out.splitlines()[0]


# ---------------------------------------------------------------- 3: octopod init -

def test_init_dash_writes_the_scenario_to_standard_output(tmp_path):
    """Trust 9: ``octopod init -`` made a file named "-".  Now "-" is standard output:
    ``octopod init - > x.toml`` makes x.toml, nothing named "-"; the scenario is named after the
    file it is saved as (its name line commented), as ``octopod init x.toml`` names it."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    p = subprocess.run([sys.executable, "-m", "octopod", "init", "-"], cwd=tmp_path,
                       capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "x.toml").write_text(p.stdout)
    assert main(["init", str(tmp_path / "y.toml")]) == 0
    x, y = load_scenario(tmp_path / "x.toml"), load_scenario(tmp_path / "y.toml")
    assert x.name == "x" and y.name == "y"
    assert tomllib.loads(p.stdout) == {k: v for k, v in tomllib.loads(
        (tmp_path / "y.toml").read_text()).items() if k != "name"}
    # every other line as init FILE writes it
    assert [ln for ln in p.stdout.splitlines() if "name" not in ln] == \
        [ln for ln in (tmp_path / "y.toml").read_text().splitlines() if "name" not in ln]


# ---------------------------------------------------------------- 4: robot_overrides' errors

def test_load_scenarios_robot_overrides_errors_name_the_library_argument():
    """Trust 9: "command line, key 'robot.geometry.d14[0]'" for a library call's
    robot_overrides, which the command line never gives."""
    with pytest.raises(InputError) as e:
        load_scenario(None, robot_overrides={"geometry.d14": [-1.0] * 8})
    assert e.value.file == "load_scenario"
    assert e.value.key == 'robot_overrides["geometry.d14"][0]'
    assert str(e.value) == ('load_scenario, key \'robot_overrides["geometry.d14"][0]\', value '
                            "-1.0: link length of leg 1 must be > 0")
    with pytest.raises(InputError) as e:
        load_scenario(None, robot_overrides={"inertia.module1.mass": "heavy"})
    assert e.value.file == "load_scenario"
    assert e.value.key == 'robot_overrides["inertia.module1.mass"]'
    # robot_for of a Scenario carrying them (the robot read again) names them alike
    sc = load_scenario(None, robot_overrides={"inertia.module1.mass": 20.0})
    from dataclasses import replace
    bad = replace(sc, robot_model=None, robot_overrides={"inertia.module1.mass": -2.0})
    with pytest.raises(InputError) as e:
        robot_for(bad)
    assert e.value.file == "load_scenario"
    assert e.value.key == 'robot_overrides["inertia.module1.mass"]'


# ---------------------------------------------------------------- 5: the DC line's words

def test_the_dc_line_above_the_no_load_speed_says_the_motor_cannot_turn(tmp_path, capsys):
    """Trust 9: above the no-load speed the DC line's allowed torque, stall (1 - |w| / w0), is
    negative, and the warning read "... against -3.1 N·m".  Now it says that the motor cannot
    turn that fast, with the speed and the no-load speed; the severity is unchanged."""
    p = _robot_with(tmp_path, "[limits.tau19]\nstall_torque = 100.0\nno_load_speed = 5.0\n")
    assert main(["check", str(p)]) == 0
    cap = capsys.readouterr()
    warning = next(ln for ln in cap.err.splitlines() if "tau19.dc_line" in ln)
    assert "against -" not in warning and "by -" not in warning, warning
    assert "is at or above the motor's no-load speed 5 rad/s: it cannot turn that fast at " \
           "all" in warning, warning
    line = _limit_line(cap.out, "tau19.dc_line")
    assert line.startswith("tau19.dc_line: FAIL: worst |rate| 7.037 rad/s is at or above the "
                           "motor's no-load speed 5 rad/s"), line
    assert "against -" not in cap.out
    # the summary's entry: the same severity, a limit of no torque, the speeds
    from octopod.actuators import ActuatorRequirements
    from octopod.pipeline import check_torque_modes, make_plan, run_chunks
    sc = load_scenario(p)
    robot = robot_for(sc)
    plan = make_plan(sc, robot)
    sizing = ActuatorRequirements(sc, robot, plan, check_torque_modes(plan))
    for start, _stop, (res, _reac, st, _secs) in run_chunks(plan, jobs=1,
                                                            dynamics="static-feasibility"):
        sizing.add(start, res, st)
    e = sizing.feasibility()["actuator_limits"]["checks"]["tau19.dc_line"]
    assert e["speed_rad_s"] == pytest.approx(7.037, abs=1e-3) and \
        e["no_load_speed_rad_s"] == 5.0
    assert e["worst"] == pytest.approx(e["value"] / 100.0 + e["speed_rad_s"] / 5.0, rel=1e-12)
    assert e["limit"] == 0.0 and e["excess"] == e["value"]
    ff = e["first_failure"]
    assert ff["limit"] >= 0 and ff["speed_rad_s"] >= 0 and ff["no_load_speed_rad_s"] == 5.0


def test_the_dc_line_below_the_no_load_speed_keeps_its_torque_limit():
    from octopod.actuators import limit_text
    e = {"value": 12.0, "limit": 10.0, "excess": 2.0, "speed_rad_s": 1.0,
         "no_load_speed_rad_s": 5.0}
    assert limit_text(e, "N·m") == "12 against 10 N·m (by 2)"
    assert limit_text({**e, "speed_rad_s": 5.0, "limit": 0.0, "excess": 12.0}, "N·m") == (
        "|rate| 5 rad/s is at or above the motor's no-load speed 5 rad/s: it cannot turn that "
        "fast at all, whatever the torque (|torque| 12 N·m)")


# ---------------------------------------------------------------- 6: check's verdict

def test_checks_first_line_is_not_a_plain_ok_over_untested_torque_limits(tmp_path, capsys):
    """Trust 9: with the "friction" or "torque" solver and torque limits only, check's first
    line said "ok" and a "not tested" line came further down."""
    p = _robot_with(tmp_path, "[limits.tau19]\npeak_torque = 6.0\n")
    for solver in ("friction", "torque"):
        assert main(["check", str(p), "--set", f"dynamics.solver={solver}"]) == 0
        out = capsys.readouterr().out
        first = out.splitlines()[0]
        assert f': ok (torque limits not tested: solver "{solver}"): ' in first, first
        assert ": ok: " not in first
    # and dynamics.min_normal_force, which the static check does not test either
    assert main(["check", str(p), "--set", "dynamics.solver=friction",
                 "--set", "dynamics.min_normal_force=1.0"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert ': ok (torque limits and dynamics.min_normal_force not tested: solver ' \
           '"friction"): ' in first, first
    assert main(["check", DEFAULT, "--rate", "5", "--set", "dynamics.solver=friction",
                 "--set", "dynamics.min_normal_force=1.0"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert ': ok (dynamics.min_normal_force not tested: solver "friction"): ' in first, first
    # an inscribed pyramid short of the friction the exact cone needs (the run's solver may
    # find no distribution: a warning said so under a plain "ok"; review9)
    assert main(["check", DEFAULT, "--rate", "5", "--set", "dynamics.solver=friction",
                 "--set", "dynamics.cone=pyramid", "--set", "dynamics.friction=0.33"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert ': ok (dynamics.cone = "pyramid" not tested: solver "friction"): ' in first, first
    # every limit tested (min-norm), or no limits at all: a plain "ok"
    assert main(["check", DEFAULT, "--rate", "5", "--set", "dynamics.solver=friction"]) == 0
    assert ": ok: " in capsys.readouterr().out.splitlines()[0]
    q = _robot_with(tmp_path, "[limits.tau19]\npeak_torque = 100.0\n")
    assert main(["check", str(q)]) == 0
    assert ": ok: " in capsys.readouterr().out.splitlines()[0]
    # a failing check is "infeasible (...)" as before, untested limits or not
    assert main(["check", str(SCEN), "--set", "dynamics.solver=friction"]) == 0
    assert ": infeasible (actuator_limits, joint_limits): " in \
        capsys.readouterr().out.splitlines()[0]


# ---------------------------------------------------------------- audit 9: closed or full stdout

@pytest.mark.parametrize("args, code, first", [
    ("init -", 2, "octopod: error: command line, key 'FILE', value '-': standard output is "
                  "closed"),
    (f"check {DEFAULT} --set nokey=1", 2, "octopod: error: command line, key '--set nokey'"),
    (f"check {DEFAULT} --rate 5", 0, None),
])
def test_a_closed_standard_output_is_no_internal_error(args, code, first):
    """Audit 9: with standard output closed (``>&-``) every command ended in a traceback and
    status 1, a correct one-line error included; ``init -`` has nowhere to write: refused."""
    r = subprocess.run(["bash", "-c", f"{sys.executable} -m octopod {args} >&-"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    errors = [x for x in r.stderr.splitlines() if not x.startswith("octopod: warning:")]
    if first is None:
        assert errors == [], r.stderr
    else:
        assert len(errors) == 1 and errors[0].startswith(first), r.stderr


def test_init_dash_to_a_full_disk_is_one_line():
    """Audit 9: ``octopod init - > /dev/full`` was an internal error (status 1)."""
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "octopod", "init", "-"], stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "octopod: error: command line, key 'FILE', value '-': cannot write the scenario to "
        "standard output (No space left on device): give a file name, or redirect it elsewhere"]


def test_a_horizontal_surface_set_on_the_command_line_is_blamed_on_its_set(capsys):
    """Audit 9: ``--set surface.f`` giving a horizontal normal was blamed on the scenario file
    (or ``<default scenario>``), whose own surface.f is fine."""
    for cmd in (["check", DEFAULT, "--rate", "5"], ["run", "--rate", "5", "--no-plots"]):
        assert main([*cmd, "--set", 'surface.f="x"']) == 2
        line = _one_line_error(capsys.readouterr().err)
        assert line.startswith("octopod: error: command line, key '--set surface.f', value 'x': "
                               "the surface normal at the start of the path"), line


def test_check_tests_the_no_load_speed_without_the_constrained_solvers_torques(tmp_path,
                                                                             capsys):
    """Audit 9: with the "friction" solver check left the DC line untested and said "ok"
    where the run's dc_line failed above the no-load speed, which needs no torque to know."""
    slow = _robot_with(tmp_path, "[limits.tau19]\nstall_torque = 100.0\nno_load_speed = 0.001\n")
    assert main(["check", str(slow), "--set", "dynamics.solver=friction"]) == 0
    out = capsys.readouterr().out
    assert ": infeasible (actuator_limits): " in out.splitlines()[0], out
    assert "    tau19.no_load_speed: FAIL: worst " in out and " against 0.001 rad/s" in out
    assert "not tested by check (tau19.dc_line)" in out
    # with the min-norm solver the whole line is checked, as the run does (no extra check)
    assert main(["check", str(slow)]) == 0
    out = capsys.readouterr().out
    assert "tau19.dc_line: FAIL" in out and "no_load_speed:" not in out
    fast = _robot_with(tmp_path, "[limits.tau19]\nstall_torque = 100.0\nno_load_speed = 50.0\n")
    assert main(["check", str(fast), "--set", "dynamics.solver=friction"]) == 0
    out = capsys.readouterr().out
    assert ': ok (torque limits not tested: solver "friction"): ' in out.splitlines()[0], out
    assert "    tau19.no_load_speed: pass: " in out
