"""Trust 11: three input defects the tenth session left (a huge finite length said "out of reach
by inf mm", the sweep file read twice, a finished sweep's read-only folder told "cannot write"),
then a hostile user's trial of a robot file of their own and of the library calls
(``octopod.run``, ``load_scenario``, ``load_robot``, ``robot_for``, ``build_motion``).

Every bad input is one line naming the file (or the function), the key (or the argument), the
value and the reason, with what to change: exit status 2 from the command line, an
:class:`~octopod.errors.InputError` from the library.  Runs are short (5 Hz, or the 81 samples of
``test_sweep``'s base scenario)."""

from __future__ import annotations

import functools
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import octopod
from octopod import sweep as sweep_module
from octopod.cli import main
from octopod.errors import InputError, ModelError, ReachError
from octopod.gait import GaitSettings
from octopod.model import builtin_robot_path, load_robot
from octopod.scenario import build_motion, load_scenario, robot_for
from octopod.sweep import run_sweep

from test_sweep import write  # the short base scenario (81 samples) and a sweep file beside it
from test_trust9 import _one_line_error  # one line of error

HEIGHTS = """name = "heights"
scenario = "base.toml"
[[parameter]]
key = "body.height"
values = [0.16, 0.17]
"""
SRC = str(Path(__file__).resolve().parents[1] / "src")
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "PYTHONPATH": SRC}
#: "inf" or "nan" as a number said in a message
NONFINITE = re.compile(r"\b(inf|nan)\b", re.I)


def _scenario(tmp_path, text="") -> Path:
    p = tmp_path / "s.toml"
    p.write_text("[sampling]\nrate = 5.0\n" + text)
    return p


def _one_line_input_error(excinfo, *needles):
    msg = str(excinfo.value)
    assert "\n" not in msg and isinstance(excinfo.value, InputError), msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


# ---------------------------------------------------------------- 1: huge finite values

FINITE = [
    (["body.height=1e308"], "--set body.height", "must be at most 1.095 m"),
    (["stance.long_reach=1e308"], "--set stance.long_reach", "must be at most 1.095 m"),
    (["stance.short_reach=2.0"], "--set stance.short_reach", "must be at most 1.095 m"),
    (["gait.swing_height=1e308"], "--set gait.swing_height", "must be at most 1.265 m"),
    (["sampling.rate=1e308"], "--set sampling.rate", "at most 124900 Hz for this duration"),
    (["path.duration=1e308"], "--set path.duration", "at most 999000 s at this rate"),
    (["gait.stride=5e-324"], "--set gait.stride", "must be at least 4e-11 m"),
    (['gait.timing="time"', "gait.period=5e-324"], "--set gait.period",
     "must be at least 0.0016 s"),
]


@pytest.mark.parametrize("sets,key,bound", FINITE, ids=[f[1] for f in FINITE])
def test_a_huge_or_tiny_finite_value_is_one_line_with_its_range_never_inf(
        tmp_path, capsys, sets, key, bound):
    """Trust 11, defect 1: ``--set body.height=1e308`` said the foot was "out of reach by inf
    mm", ``sampling.rate=1e308`` "inf samples", ``gait.stride=5e-324`` "inf gait phases".  A
    finite value is one line naming the key and the value, the reason and the range allowed;
    no "inf" in it."""
    p = _scenario(tmp_path)
    argv = ["check", str(p)] + [a for s in sets for a in ("--set", s)]
    assert main(argv) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert f"key '{key}'" in line and bound in line, line
    assert not NONFINITE.search(line), line


def test_run_refuses_a_huge_body_height_before_making_its_folder(tmp_path, capsys):
    """The same for ``octopod run``: refused before anything is made."""
    p = _scenario(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--set", "body.height=1e308"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "'--set body.height', value 1e+308: must be at most" in line and "inf" not in line
    assert "the robot's own is 0.17 m" in line
    assert not out.exists() and sorted(os.listdir(tmp_path)) == ["s.toml"]


def test_a_body_height_within_the_span_is_still_the_kinematics_reach_error(tmp_path, capsys):
    """The bound is the robot's span, not its reach: a height within it that the legs cannot
    reach is the kinematics' own error, in millimetres."""
    p = _scenario(tmp_path)
    assert main(["check", str(p), "--set", "body.height=1.0"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "out of reach by" in line and " mm" in line and not NONFINITE.search(line), line


def test_the_span_bounds_a_library_override_and_a_robot_with_longer_legs(tmp_path):
    """The bound is the robot's own: a robot with legs ten times as long takes a body height
    of 2 m past the check (then the kinematics judges it)."""
    with pytest.raises(InputError) as e:
        load_scenario(None, overrides={"body.height": 1e300}, override_source="octopod.run",
                      override_names={"body.height": 'overrides["body.height"]'})
    _one_line_input_error(e, 'octopod.run, key \'overrides["body.height"]\'', "at most 1.095 m")
    robot = load_robot()
    long = {f"geometry.{k}": (robot.g(k) * 10).tolist() for k in ("d7", "d10", "d13", "d14",
                                                                    "d20")}
    sc = load_scenario(None, overrides={"body.height": 2.0}, robot_overrides=long)
    assert sc.height == 2.0 and robot_for(sc).span > 5.0


def test_a_reach_error_of_an_overflowed_distance_says_no_inf():
    """The last resort of defect 1: a distance that overflowed is said in words."""
    e = ReachError("out of reach", leg=1, sample=0, subchain="sub-chain", distance=float("inf"))
    assert not NONFINITE.search(str(e)) and "more than the largest number" in str(e)


# ---------------------------------------------------------------- 2: read once

def _edit_after_parse(monkeypatch, marker: str, path: Path, new_text: str):
    """Once TOML holding ``marker`` has been parsed, ``path`` is rewritten with ``new_text``
    (an edit between the reading that is run and any later one)."""
    loads = tomllib.loads
    done = []

    def editing(text, *a, **k):
        data = loads(text, *a, **k)
        if marker in text and not done:
            done.append(1)
            path.write_text(new_text)
        return data
    monkeypatch.setattr(tomllib, "loads", editing)
    return done


def test_the_sweep_file_is_read_once_so_its_copy_is_what_ran(cluster, tmp_path, monkeypatch):
    """Trust 11, defect 2: ``load_sweep`` parsed the file and ``run_sweep`` read it again for
    the folder's copy, so an edit in between was copied but not run.  Now the copy is the bytes
    parsed, and the table holds the designs of those bytes."""
    _, client = cluster
    path = write(tmp_path, HEIGHTS)
    original = path.read_bytes()
    edited = HEIGHTS.replace("[0.16, 0.17]", "[0.15]")
    done = _edit_after_parse(monkeypatch, 'name = "heights"', path, edited)
    res = run_sweep(path, out=tmp_path / "out", client=client, figures=False)
    assert done and path.read_text() == edited               # (the edit was made)
    assert (tmp_path / "out" / "sweep.toml").read_bytes() == original
    assert [r["body.height"] for r in res.rows] == [0.16, 0.17]


def test_the_robot_file_is_read_once_so_robot_toml_is_what_was_parsed(tmp_path, monkeypatch):
    """The same defect in ``load_robot``: the model was parsed, then the file read again for
    ``Robot.text`` (written as the run's robot.toml)."""
    p = tmp_path / "r.toml"
    text = builtin_robot_path().read_text(encoding="utf-8")
    p.write_text(text, encoding="utf-8")
    done = _edit_after_parse(monkeypatch, 'name = "unam-2009"', p,
                             text.replace('name = "unam-2009"', 'name = "edited"'))
    robot = load_robot(p)
    assert done and robot.name == "unam-2009" and robot.text == text


# ---------------------------------------------------------------- 3: a read-only sweep folder

def _finished_sweep(cluster, tmp_path) -> tuple:
    address, _ = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", address,
                 "--no-plots"]) == 0
    return path, out


def test_a_finished_sweeps_folder_that_cannot_be_written_is_told_to_resume(
        cluster, tmp_path, capsys, monkeypatch):
    """Trust 11, defect 3: a finished sweep's folder that cannot be written, run again
    without --resume, was told "cannot write the sweep folder (Permission denied)".  Now it is
    told that it holds an earlier sweep, to make it writable and --resume, or to choose another
    --out; with --resume, to make it writable.  Nothing in it is changed."""
    import errno
    path, out = _finished_sweep(cluster, tmp_path)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()

    def denied(self, text):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self.lock_path))
    monkeypatch.setattr(sweep_module._FolderClaim, "_new_lock", denied)
    argv = ["sweep", str(path), "--out", str(out), "--workers", "1", "--no-plots"]
    assert main(argv) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "earlier sweep's journal and cannot be written (Permission denied)" in line
    assert "--resume" in line and "another --out" in line and "chmod u+w" in line, line
    assert main([*argv, "--resume"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "cannot write the sweep folder (Permission denied): make it writable" in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def _without_write_permission():
    """The command prefix that runs a process unable to write a folder of mode r-x (root:
    without CAP_DAC_OVERRIDE, by setpriv), or None where none can be made."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        return None
    return [setpriv, "--bounding-set", "-dac_override,-dac_read_search,-fowner"]


def test_a_finished_sweeps_read_only_folder_for_real(cluster, tmp_path):
    """The same with the folder made read-only (chmod a-w), in a process that the mode
    binds."""
    prefix = _without_write_permission()
    assert prefix is not None, "root needs setpriv (util-linux) to drop CAP_DAC_OVERRIDE"
    path, out = _finished_sweep(cluster, tmp_path)
    mode = out.stat().st_mode
    os.chmod(out, 0o555)
    try:
        p = subprocess.run([*prefix, sys.executable, "-m", "octopod", "sweep", str(path),
                            "--out", str(out), "--workers", "1", "--no-plots"],
                           capture_output=True, text=True, env=ENV, timeout=60)
    finally:
        os.chmod(out, mode)
    assert p.returncode == 2, p.stderr
    line = _one_line_error(p.stderr)
    assert "holds an earlier sweep's journal and cannot be written" in line
    assert "--resume" in line and "another --out" in line, line


# ---------------------------------------------------------------- 4: a robot file of one's own

def _robot_scenario(tmp_path, robot_entry: str) -> Path:
    return _scenario(tmp_path, f'[robot]\nfile = "{robot_entry}"\n')


def _check_edited_robot(tmp_path, capsys, old: str, new: str) -> str:
    """``octopod check`` of a scenario whose robot file is the built-in one with ``old`` made
    ``new``: exit 2 asserted, its one line of error returned."""
    text = builtin_robot_path().read_text(encoding="utf-8")
    assert old in text
    (tmp_path / "r.toml").write_text(text.replace(old, new), encoding="utf-8")
    assert main(["check", str(_robot_scenario(tmp_path, "r.toml"))]) == 2
    return _one_line_error(capsys.readouterr().err)


def _symlink_loop(d: Path):
    (d / "r.toml").symlink_to(d / "r.toml")


def _big(d: Path):
    with open(d / "r.toml", "wb") as f:
        f.truncate(100 << 20)           # (sparse: 100 MB said, not written)


NOT_THERE = [
    ("missing", lambda d: None, "robot file not found"),
    ("folder", lambda d: (d / "r.toml").mkdir(), "not a regular file"),
    ("fifo", lambda d: os.mkfifo(d / "r.toml"), "not a regular file"),
    ("symlink loop", _symlink_loop, "Too many levels of symbolic links"),
    ("100 MB", _big, "104857600 bytes, more than the limit"),
]


@pytest.mark.parametrize("what,make,reason", NOT_THERE, ids=[n[0] for n in NOT_THERE])
def test_no_robot_file_at_robot_file_names_the_scenarios_key(tmp_path, capsys, what, make,
                                                             reason):
    """A scenario's ``robot.file`` naming no robot file (missing, a folder, a FIFO, a symbolic
    link loop, 100 MB) was one line naming the robot file's path alone; now it names the
    scenario file, its key ``robot.file`` and value (what to change), and the path it gave;
    never a hang on the FIFO."""
    make(tmp_path)
    p = _robot_scenario(tmp_path, "r.toml")
    t0 = time.perf_counter()
    assert main(["check", str(p)]) == 2
    assert time.perf_counter() - t0 < 5
    line = _one_line_error(capsys.readouterr().err)
    assert f"{p}, key 'robot.file', value 'r.toml': the robot file {tmp_path / 'r.toml'}" \
        in line and reason in line and 'or "" for the built-in robot' in line, line


def test_a_robot_file_that_is_there_but_not_utf8_toml_is_the_files_own_error(tmp_path, capsys):
    """A robot file that is there but not UTF-8 (or not TOML) is named itself: the file is to
    mend, not robot.file."""
    (tmp_path / "r.toml").write_bytes(b'name = "caf\xe9"\n')
    p = _robot_scenario(tmp_path, "r.toml")
    assert main(["check", str(p)]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == f"octopod: error: {tmp_path / 'r.toml'}: not UTF-8 text (byte 11); save the " \
        "file as UTF-8"


def test_a_robot_name_with_a_control_character_is_refused(tmp_path, capsys):
    """A robot's name (shown by the report, written to summary.json) with a newline was taken;
    it is refused as a scenario's name is."""
    line = _check_edited_robot(tmp_path, capsys, 'name = "unam-2009"', 'name = "a\\nb"')
    assert f"{tmp_path / 'r.toml'}, key 'name', value 'a\\nb': must not contain control" in line


# ---------------------------------------------------------------- 5: the library calls

DEEP = functools.reduce(lambda a, _: [a], range(5000), [])
LOOP = {}
LOOP["sampling.rate"] = LOOP


LIBRARY = [
    ("load_scenario(5)", lambda: load_scenario(5), "load_scenario, key 'path', value 'int'"),
    ("load_scenario(bytes)", lambda: load_scenario(b"s.toml"), "load_scenario, key 'path'"),
    ("load_robot(5)", lambda: load_robot(5), "load_robot, key 'path', value 'int'"),
    ("load_robot list", lambda: load_robot(None, ["geometry.d14"]),
     "load_robot, key 'overrides', value 'list'"),
    ("load_robot int key", lambda: load_robot(None, {1: 2}), "this one has the key 1"),
    ("load_robot None value", lambda: load_robot(None, {"inertia.module1.mass": None}),
     "load_robot, key 'inertia.module1.mass': expected a number, got NoneType"),
    ("load_robot 10**400", lambda: load_robot(None, {"inertia.module1.mass": 10 ** 400}),
     "integer of 401 digits is out of the range of a float"),
    ("load_robot deep", lambda: load_robot(None, {"geometry.d14": DEEP}),
     "key 'overrides[\"geometry.d14\"]': lists and tables nested more than 32 deep"),
    ("load_robot names", lambda: load_robot(None, {"name": "x"}, override_names=5),
     "load_robot, key 'override_names'"),
    ("load_scenario overrides list", lambda: load_scenario(None, overrides=[("a", 1)]),
     "load_scenario, key 'overrides', value 'list'"),
    ("load_scenario int key", lambda: load_scenario(None, overrides={1: 2}),
     "load_scenario, key 'overrides'"),
    ("load_scenario names", lambda: load_scenario(None, {"sampling.rate": 5.0},
                                                  override_names=5),
     "load_scenario, key 'override_names', value 'int'"),
    ("load_scenario source", lambda: load_scenario(None, {"sampling.rate": 5.0},
                                                   override_source=5),
     "load_scenario, key 'override_source'"),
    ("robot_overrides str", lambda: load_scenario(None, robot_overrides="geometry.d14"),
     "load_scenario, key 'robot_overrides', value 'str'"),
    ("robot_for(5)", lambda: robot_for(5), "robot_for, key 'sc', value 'int'"),
    ("build_motion(sc, 5)", lambda: build_motion(load_scenario(), 5),
     "build_motion, key 'robot', value 'int'"),
    ("run deep order", lambda: octopod.run(overrides={"gait.order": DEEP}),
     "octopod.run, key 'overrides[\"gait.order\"]': lists and tables nested more than 32"),
    ("run a dict holding itself", lambda: octopod.run(overrides=LOOP),
     "octopod.run, key 'overrides[\"sampling.rate\"]': lists and tables nested"),
    ("run key with '['", lambda: octopod.run(overrides={"\x1b[31msampling.rate": 5.0}),
     "octopod.run, key 'overrides[\"\\x1b[31msampling.rate\"]': unknown key"),
    ("load_robot key with '['", lambda: load_robot(None, {"\x1b[0mgeometry.d14": 1.0}),
     "load_robot, key '\\x1b[0mgeometry.d14': unknown key"),
    ("run an array of 10**7", lambda: octopod.run(overrides={"path.gamma": np.zeros(10 ** 7)}),
     "key 'overrides[\"path.gamma\"]': an array of 10000000 elements (shape (10000000,)): no "
     "key takes more than 100000"),
    ("run 200000 keys", lambda: octopod.run(overrides={f"k{i}": i for i in range(200_000)}),
     "octopod.run, key 'overrides[\"k0\"]': unknown key"),
]


@pytest.mark.parametrize("what,call,needle", LIBRARY, ids=[c[0] for c in LIBRARY])
def test_a_library_call_with_a_wrong_argument_is_one_input_error(tmp_path, monkeypatch, what,
                                                                 call, needle):
    """Wrong types for the library's arguments were a TypeError, an AttributeError, an
    OverflowError or a RecursionError (a number as a path, a list of overrides, a key 1, None
    or 10**400 as a robot value, a list 5000 deep, a dict holding itself); an override key that
    holds a '[' was blamed on the default scenario file.  Each is one InputError line naming
    the function and the argument, at once."""
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:
        call()
    assert time.perf_counter() - t0 < 5
    _one_line_input_error(e, needle)
    assert not (tmp_path / "runs").exists()


def test_numpy_values_in_the_robot_overrides_are_taken_as_numbers():
    """``load_robot``'s overrides take NumPy arrays and scalars as the lists and numbers they
    hold, as ``load_scenario``'s do (an ndarray was the TOML writer's TypeError)."""
    robot = load_robot(None, {"geometry.d14": np.full(8, 0.21),
                              "inertia.module1.mass": np.float32(14.0)})
    assert robot.g("d14").tolist() == [0.21] * 8 and robot.modules.mass[0] == 14.0
    written = tomllib.loads(robot.text)                     # (robot.toml: TOML again)
    assert written["geometry"]["d14"] == [0.21] * 8
    assert written["inertia"]["module1"]["mass"] == 14.0
    with pytest.raises(ModelError) as e:
        load_robot(None, {"geometry.d14": np.full(8, np.nan)})
    _one_line_input_error(e, "load_robot, key 'geometry.d14[", "not a finite number")


def _replaced(**kw):
    from dataclasses import replace
    return replace(load_scenario(None, {"sampling.rate": 5.0}), **kw)


REPLACED = [
    ("rate 1e9", dict(rate=1e9), "robot_for, key 'Scenario.rate', value 1000000000.0: "
     "path.duration 40 s x sampling.rate 1e+09 Hz = 4e+10 samples, more than the limit"),
    ("mode", dict(mode="quasi"), "key 'Scenario.mode', value 'quasi': expected one of"),
    ("name with a newline", dict(name="a\nb"), "key 'Scenario.name', value 'a\\nb': must not "
     "contain control characters"),
    ("order", dict(gait=GaitSettings("distance", 0.16, 5.0, ((1,),), 0.04, 0.0)),
     "key 'Scenario.gait.order', value [[1]]: groups of legs"),
    ("gait", dict(gait=None), "key 'Scenario.gait', value 'NoneType': expected a GaitSettings"),
    ("robot file", dict(robot_file="nowhere.toml"), "key 'Scenario.robot_file', value "
     "'nowhere.toml': the robot file"),
]


@pytest.mark.parametrize("what,kw,needle", REPLACED, ids=[r[0] for r in REPLACED])
def test_a_scenario_not_made_by_load_scenario_is_checked_before_use(tmp_path, what, kw,
                                                                   needle):
    """``octopod.run(dataclasses.replace(sc, rate=1e9))`` bypassed every check: a MemoryError
    of 298 GiB, a KeyError for a mode not known, the TOML parser's error for a name with a
    newline, a "singular configuration" for a gait order of one leg.  A Scenario not made by
    ``load_scenario`` is checked as its values would be in a file, before anything is made."""
    out = tmp_path / "out"
    with pytest.raises(InputError) as e:
        octopod.run(_replaced(**kw), out=out, plots=False, report=False)
    _one_line_input_error(e, needle)
    assert not out.exists()
    with pytest.raises(InputError) as e:
        build_motion(_replaced(**kw), load_robot())
    _one_line_input_error(e, needle.replace("robot_for", "build_motion"))


def test_a_valid_replaced_scenario_still_runs(tmp_path):
    """The check takes what a file could say: a replaced rate and solver run as before."""
    res = octopod.run(_replaced(rate=4.0, solver="friction", friction=0.6), out=tmp_path / "o",
                      plots=False, report=False)
    assert res.samples == 161 and (tmp_path / "o" / "results.csv").is_file()   # 40 s x 4 Hz
    assert 'solver = "friction"' in (tmp_path / "o" / "scenario.toml").read_text()


def test_a_robot_files_own_stance_beyond_its_span_is_the_robot_files_error(tmp_path, capsys):
    """A robot file whose own stance.height is beyond its span (the scenario gives no
    body.height) is the robot file's error, named by its key, not the scenario's body.height."""
    line = _check_edited_robot(tmp_path, capsys, "height = 0.17", "height = 1000.0")
    assert f"{tmp_path / 'r.toml'}, key 'stance.height', value 1000.0: must be at most 1.095 m" \
        in line, line


def test_a_robot_override_of_the_stance_beyond_the_span_is_named_as_the_override():
    """The same stance set by ``load_scenario``'s robot_overrides (or a sweep design's robot
    key) is named as that override, not as the robot file's key."""
    with pytest.raises(ModelError) as e:
        load_scenario(None, robot_overrides={"stance.height": 1e6})
    _one_line_input_error(e, "load_scenario, key 'robot_overrides[\"stance.height\"]', value "
                          "1000000.0: must be at most 1.095 m")
    from octopod.scenario import _robot
    assert _robot("", ".", {"stance.height": 0.2}, "design").height == 0.2
    with pytest.raises(ModelError) as e:
        load_scenario(None, robot_overrides={"stance.height": 1e6}, override_source="design")
    _one_line_input_error(e, "design, key 'robot.stance.height', value 1000000.0: must be")


def test_a_spherical_joint_a_hair_behind_module_two_is_the_robot_files_error(tmp_path, capsys):
    """``spherical_joint.module2 = [1e-20, 0, 0]`` (> 0, so taken) made module 2 impossible to
    place on the path, and the scenario's path was blamed.  Now the robot file's key is named,
    with the least distance allowed."""
    line = _check_edited_robot(tmp_path, capsys, "module2 = [0.25, 0.0, 0.0]",
                               "module2 = [1e-20, 0.0, 0.0]")
    assert f"{tmp_path / 'r.toml'}, key 'spherical_joint.module2', value [1e-20, 0.0, 0.0]: " \
        "must be (a, 0, 0) with a >= 1e-06 m" in line, line
    assert load_robot(None, {"spherical_joint.module2": [1e-6, 0.0, 0.0]}).s2[0] == 1e-6


def test_a_set_value_of_5000_digits_is_said_to_be_too_large_a_number(tmp_path, capsys):
    """``--set sampling.rate=999...9`` (5000 digits, beyond Python's integer conversion) was
    taken as a string and refused as "expected a number, got str"; it is a number out of the
    range of a float, as the same integer in a file is."""
    p = _scenario(tmp_path)
    assert main(["check", str(p), "--set", "sampling.rate=" + "9" * 5000]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == ("octopod: error: command line, key '--set sampling.rate': an integer of "
                    "5000 digits is out of the range of a float (at most about 1.8e308)")


SWEEP_ARGS = [
    ("path 5", dict(path=5), "load_sweep, key 'path', value 'int'"),
    ("resume 'no'", dict(resume="no"), "run_sweep, key 'resume', value 'no': expected True or "
     "False, got str"),
    ("keep_runs 1", dict(keep_runs=1), "run_sweep, key 'keep_runs', value 1"),
    ("figures 'no'", dict(figures="no"), "run_sweep, key 'figures'"),
    ("client 5", dict(client=5), "run_sweep, key 'client', value 'int': expected None or a "
     "dask.distributed.Client"),
    ("rebuild_every_s 'x'", dict(rebuild_every_s="x"), "run_sweep, key 'rebuild_every_s'"),
    ("out with NUL", dict(out="a\x00b"), "run_sweep, key 'out', value 'a\\x00b': must not "
     "contain control characters"),
    ("out with a newline", dict(out="a\nb"), "run_sweep, key 'out', value 'a\\nb'"),
]


@pytest.mark.parametrize("what,kw,needle", SWEEP_ARGS, ids=[a[0] for a in SWEEP_ARGS])
def test_run_sweeps_wrong_arguments_are_one_input_error_before_anything(tmp_path, monkeypatch,
                                                                        what, kw, needle):
    """``run_sweep``'s arguments of the wrong type were a TypeError (a number as the path), an
    AttributeError once the folder was opened (client=5), a ValueError (a NUL in out), taken
    as true (resume="no"), or made a folder named "a\\nb".  Each is one InputError before any
    folder is made or cluster started."""
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, HEIGHTS)
    args = {"path": path, "out": tmp_path / "out", **kw}
    with pytest.raises(InputError) as e:
        run_sweep(**args)
    _one_line_input_error(e, needle)
    assert sorted(os.listdir(tmp_path)) == ["base.toml", "sweep.toml"]


def test_an_empty_path_is_said_to_be_empty(tmp_path, capsys, monkeypatch):
    """``octopod check ""`` (an empty variable in a script) said "'.': not a regular file"; so
    did ``load_robot("")`` and ``octopod sweep ""``.  An empty path is said to be one."""
    monkeypatch.chdir(tmp_path)
    for argv, what in ((["check", ""], "scenario"), (["run", "", "--out", "o"], "scenario"),
                       (["sweep", ""], "sweep")):
        assert main(argv) == 2
        line = _one_line_error(capsys.readouterr().err)
        assert line.startswith(f'octopod: error: "": an empty path is no {what} file (an '
                               "empty variable?)"), line
    with pytest.raises(ModelError) as e:
        load_robot("")
    _one_line_input_error(e, '"": an empty path is no robot file')
    assert os.listdir(tmp_path) == []


def test_a_crlf_robot_files_text_is_read_with_universal_newlines_as_before(tmp_path):
    """``Robot.text`` (robot.toml, and what a sweep's design hash takes) keeps the newlines
    ``read_text`` gave before the file was read once: a CRLF file's text has "\\n" only."""
    text = builtin_robot_path().read_text(encoding="utf-8")
    p = tmp_path / "r.toml"
    p.write_bytes(text.replace("\n", "\r\n").encode("utf-8"))
    assert load_robot(p).text == text


@pytest.mark.parametrize("out", ["a\x00b", "a\nb", "runs/x\ty"])
def test_octopod_runs_out_with_a_control_character_is_refused_before_the_computation(
        tmp_path, monkeypatch, out):
    """``octopod.run(out="a\\x00b")`` computed the whole run, then was a ValueError traceback at
    the commit, and ``out="a\\nb"`` made a folder named so (the command's --out refuses both):
    one InputError naming ``out``, before anything is computed or made."""
    import octopod
    from octopod import runner
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(runner, "make_plan", lambda *a: pytest.fail("computed"))
    with pytest.raises(InputError) as e:
        octopod.run(None, out=out, plots=False, report=False)
    assert str(e.value).startswith("octopod.run, key 'out', value ") and \
        "must not contain control characters" in str(e.value), str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_a_replaced_scenarios_robot_is_its_robot_file_and_overrides(tmp_path):
    """``replace(sc, robot_file=...)`` or ``robot_overrides=...`` was checked, but the robot
    loaded for the Scenario replaced (its cache, ``robot_model``) was the one that ran (review
    11): the robot is the one the replaced fields give."""
    other = tmp_path / "other.toml"
    other.write_text(builtin_robot_path().read_text().replace('name = "unam-2009"',
                                                              'name = "other"'))
    assert robot_for(_replaced(robot_file=str(other))).name == "other"
    r = robot_for(_replaced(robot_overrides={"inertia.module1.mass": 20.0}))
    assert r.modules.mass[0] == 20.0
    assert robot_for(_replaced()).modules.mass[0] == load_robot().modules.mass[0]


@pytest.mark.parametrize("what", ["list", "shared", "dict"])
def test_overrides_of_too_many_elements_are_refused_before_the_work(what):
    """Plain lists escaped the array limit (review 11: 10⁷ numbers took 16 s and 1.7 GB before
    their error; a list holding itself twice per level 2ⁿ copies): every element counts, in
    arrays, lists, tuples and tables together, against the same limit."""
    if what == "list":
        value = [0.0] * 2_000_000
    elif what == "shared":
        value = [0.1]
        for _ in range(30):
            value = [value, value]
    else:
        value = {f"k{i}": 0.0 for i in range(200_001)}
    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:
        octopod.run(None, overrides={"gait.order": value}, plots=False, report=False)
    assert time.perf_counter() - t0 < 5
    _one_line_input_error(e, "gait.order", "more than 100000 elements")


def test_a_huge_integer_of_any_notation_is_one_line(tmp_path, capsys):
    """An integer Python will not print (over 4300 digits: from a hexadecimal literal, which has
    no such limit, or an override) was an internal error in the message's own digit count
    (review 11): one line, its digits estimated."""
    p = tmp_path / "s.toml"
    p.write_text("[sampling]\nrate = 0x" + "f" * 4000 + "\n")
    assert main(["check", str(p)]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "key 'sampling.rate': integer of about 4817 digits is out of the range" in line, line
    with pytest.raises(ModelError) as e:
        load_robot(None, {"inertia.module1.mass": 10 ** 5000})
    _one_line_input_error(e, "integer of about 5001 digits")


def test_run_sweeps_workers_and_scheduler_are_named_as_its_arguments(tmp_path, monkeypatch,
                                                                      capsys):
    """From the library, ``run_sweep``'s own arguments are named (its errors said "command
    line, key '--workers'"); the command still names its options."""
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, HEIGHTS)
    cores = os.cpu_count() or 1
    for kw, needle in (({"workers": cores + 1}, "run_sweep, key 'workers', value "),
                       ({"workers": 1, "scheduler": "tcp://127.0.0.1:1"},
                        "run_sweep, key 'workers', value 1: sets the workers"),
                       ({"scheduler": "not an address"}, "run_sweep, key 'scheduler', value ")):
        with pytest.raises(InputError) as e:
            run_sweep(path, out=tmp_path / "o", figures=False, **kw)
        assert str(e.value).startswith(needle), str(e.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o2"), "--workers",
                 str(cores + 1)]) == 2
    assert _one_line_error(capsys.readouterr().err).startswith(
        "octopod: error: command line, key '--workers', value ")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o3"), "--scheduler",
                 "not an address"]) == 2
    assert _one_line_error(capsys.readouterr().err).startswith(
        "octopod: error: command line, key '--scheduler', value 'not an address'")
