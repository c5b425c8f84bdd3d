"""Audit 7b, "Trust": a progress function of one argument, NumPy values in octopod.run's overrides
(and every InputError on one line), robot-file keys given to run or check, and a run, check or
sweep whose stdout reader goes away early."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import octopod
from octopod.cli import main
from octopod.errors import InputError
from octopod.scenario import load_scenario, robot_for

FAST = {"path.duration": 2.0, "sampling.rate": 20.0}
FAST_SET = ["--set", "path.duration=2", "--set", "sampling.rate=20"]
# (the subprocesses run in a temporary folder: octopod found there by an absolute path)
SRC = os.path.dirname(os.path.dirname(os.path.abspath(octopod.__file__)))
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
       "PYTHONPATH": os.pathsep.join([SRC] + [p for p in os.environ.get("PYTHONPATH", "")
                                              .split(os.pathsep) if p])}
ORDER = [[3, 7], [1, 5], [4, 8], [2, 6]]


# --- 1. progress -------------------------------------------------------------------------------

def test_a_progress_function_of_one_argument_is_told_the_text(tmp_path):
    """progress=lambda text: ... (or print) was a TypeError deep in the run (its done=True)."""
    told = []
    r = octopod.run(None, out=tmp_path / "o", plots=False, report=False, overrides=FAST,
                    progress=lambda text: told.append(text))
    assert (r.folder / "summary.json").is_file()
    assert told[0].startswith("planning") and any("done (41 samples)" in t for t in told)
    # the documented signature is still told done=True at the end of a stage
    both = []
    octopod.run(None, out=tmp_path / "p", plots=False, report=False, overrides=FAST,
                progress=lambda text, done=False: both.append(done))
    assert True in both and False in both


def test_a_logger_and_a_done_without_default_are_progress_functions(tmp_path, caplog):
    """logging.Logger.info takes **kwargs, so it binds done=True, then fails on it (review 8:
    a TypeError after the computation): told the text alone; a ``done`` without a default is
    always given one."""
    import logging
    log = logging.getLogger("octopod-progress-test")
    with caplog.at_level(logging.INFO, logger="octopod-progress-test"):
        r = octopod.run(None, out=tmp_path / "o", plots=False, report=False, overrides=FAST,
                        progress=log.info)
    assert (r.folder / "summary.json").is_file()
    assert any(m.startswith("planning") for m in caplog.messages)
    told = []
    octopod.run(None, out=tmp_path / "p", plots=False, report=False, overrides=FAST,
                progress=lambda text, done: told.append(done))
    assert True in told and False in told


def test_a_builtin_whose_signature_python_cannot_tell_is_told_the_text(tmp_path):
    """deque().append, set().add: no signature to inspect; told the text alone (audit 8b: called
    with done=, a TypeError after the computation)."""
    import collections
    told = collections.deque()
    r = octopod.run(None, out=tmp_path / "o", plots=False, report=False, overrides=FAST,
                    progress=told.append)
    assert (r.folder / "summary.json").is_file() and told[0].startswith("planning")


def test_numpy_values_in_robot_overrides_are_taken_as_their_numbers():
    """robot_overrides, which the robot-key message names, take NumPy numbers as
    octopod.run's overrides do (review 8: a TypeError from the TOML writer)."""
    plain = robot_for(load_scenario(None, robot_overrides={"inertia.module1.mass": 20.0}))
    for v in (np.int64(20), np.float32(20.0), np.float64(20.0)):
        r = robot_for(load_scenario(None, robot_overrides={"inertia.module1.mass": v}))
        assert r.total_mass == plain.total_mass


def test_print_is_a_progress_function(tmp_path, capsys):
    octopod.run(None, out=tmp_path / "o", plots=False, report=False, overrides=FAST,
                progress=print)
    assert "planning path and gait ..." in capsys.readouterr().out.splitlines()


@pytest.mark.parametrize("progress, takes", [(lambda: None, "()"),
                                              (lambda text, more: None, "(text, more)"),
                                              (lambda *, text: None, "(*, text)")])
def test_a_progress_function_it_cannot_call_is_refused_before_any_work(tmp_path, progress,
                                                                        takes):
    with pytest.raises(InputError) as e:
        octopod.run(None, out=tmp_path / "o", plots=False, report=False, overrides=FAST,
                    progress=progress)
    msg = str(e.value)
    assert e.value.file == "octopod.run" and e.value.key == "progress"
    assert "progress(text, done=False) or progress(text)" in msg
    assert msg.endswith(f"this one takes {takes}") and "<lambda>" in msg
    assert not (tmp_path / "o").exists()


def test_run_sweep_checks_its_progress_function_as_octopod_run(tmp_path, monkeypatch):
    from octopod.runner import progress_function
    from octopod.sweep import run_sweep
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as e:
        run_sweep(None, out=tmp_path / "s", progress=lambda: None)
    assert e.value.file == "run_sweep" and e.value.key == "progress"
    assert list(tmp_path.iterdir()) == []
    told = []
    progress_function(told.append)("x", done=True)
    assert told == ["x"]


# --- 2. NumPy values, one line ----------------------------------------------------------------

def test_an_error_shows_a_numpy_array_on_one_line():
    e = InputError("bad", file="f", key="k", value=np.array(ORDER))
    assert "\n" not in str(e)
    assert str(e) == "f, key 'k', value array([[3, 7], [1, 5], [4, 8], [2, 6]]): bad"
    # a string's own spaces and newline kept as repr shows them
    assert str(InputError("bad", value="a  b\nc")) == r"value 'a  b\nc': bad"
    # and a reason that spans lines is one line too
    assert str(InputError("one\ntwo", key="k")) == r"key 'k': one\ntwo"


def test_numpy_values_in_overrides_are_taken_as_their_lists_and_numbers():
    sc = load_scenario(None, {"gait.order": np.array(ORDER), "sampling.rate": np.int64(20),
                              "path.gamma": [np.float32(0.0), np.int32(1)]})
    assert sc.gait.order == tuple(map(tuple, ORDER)) and sc.rate == 20.0
    assert sc.gamma == (0.0, 1.0)
    assert sc == load_scenario(None, {"gait.order": ORDER, "sampling.rate": 20,
                                      "path.gamma": [0.0, 1.0]})


def test_octopod_run_takes_a_numpy_gait_order(tmp_path):
    r = octopod.run(None, out=tmp_path / "o", plots=False, report=False,
                    overrides={**FAST, "gait.order": np.array(ORDER)})
    assert r.summary["inputs"]["gait"]["order"] == ORDER


@pytest.mark.parametrize("key, value, words", [
    ("gait.order", np.array([[3, 7], [1, 5], [4, 8]]), "groups of legs that swing together"),
    ("path.gamma", np.array([0.0, np.nan]), "not a finite number"),
    ("sampling.rate", np.array([[20.0], [30.0]]), "expected a number, got list")])
def test_a_bad_numpy_override_is_one_line(tmp_path, key, value, words):
    with pytest.raises(InputError) as e:
        octopod.run(None, out=tmp_path / "o", plots=False, report=False,
                    overrides={**FAST, key: value})
    msg = str(e.value)
    assert "\n" not in msg and words in msg and f'overrides["{key}"]' in msg
    assert not (tmp_path / "o").exists()


# --- 3. robot-file keys -----------------------------------------------------------------------

@pytest.mark.parametrize("command", ["run", "check"])
def test_a_robot_file_key_set_on_run_or_check_says_where_it_can_be_set(tmp_path, capsys,
                                                                       command):
    args = [command, "--set", "robot.inertia.module1.mass=2"]
    if command == "run":
        args += ["--out", str(tmp_path / "o")]
    else:
        (tmp_path / "s.toml").write_text('name = "s"\n')
        args.insert(1, str(tmp_path / "s.toml"))
    assert main(args) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("octopod: error: command line, key '--set "
                           "robot.inertia.module1.mass', value 2: is a robot-file key")
    for words in ('octopod sweep (a [[parameter]] with key = "robot.inertia.module1.mass")',
                  "edit the robot file", "--set robot.file="):
        assert words in line, (words, line)
    assert not (tmp_path / "o").exists()


def test_a_robot_file_key_in_octopod_runs_overrides_says_where_it_can_be_set(tmp_path):
    with pytest.raises(InputError) as e:
        octopod.run(None, out=tmp_path / "o", plots=False, report=False,
                    overrides={**FAST, "robot.inertia.module1.mass": 2e6})
    msg = str(e.value)
    assert msg.startswith("octopod.run, key 'overrides[\"robot.inertia.module1.mass\"]', value "
                          "2000000.0: is a robot-file key")
    assert 'octopod sweep (a [[parameter]] with key = "robot.inertia.module1.mass")' in msg
    assert 'load_scenario(path, robot_overrides={"inertia.module1.mass": ...})' in msg
    assert not (tmp_path / "o").exists()
    # the ways it names are real: the robot override, and the sweep key
    plain = robot_for(load_scenario(None)).total_mass
    heavy = robot_for(load_scenario(None, robot_overrides={"inertia.module1.mass": 20.0}))
    assert heavy.total_mass - plain == pytest.approx(20.0 - 13.441031938177)
    from octopod.sweep import load_sweep
    (tmp_path / "w.toml").write_text('name = "w"\n[[parameter]]\nkey = '
                                     '"robot.inertia.module1.mass"\nvalues = [10.0, 20.0]\n')
    sw = load_sweep(tmp_path / "w.toml")
    assert [d["robot.inertia.module1.mass"] for d in sw.designs] == [10.0, 20.0]


def test_a_robot_file_key_in_the_scenario_file_says_where_it_goes(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\n[robot]\nfile = ""\n[robot.inertia.module1]\nmass = 2\n')
    assert main(["check", str(p)]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"octopod: error: {p}, key 'robot.inertia': the scenario's [robot] "
                           "table takes only 'file'") and "\n" not in line
    assert "robot.inertia.module1.mass go in the robot file" in line and "octopod sweep" in line


# --- 4. a reader that goes away ---------------------------------------------------------------

def _closed_stdout(args, cwd):
    """``python -m octopod ARGS`` with its stdout a pipe closed before it writes: (status,
    stderr)."""
    p = subprocess.Popen([sys.executable, "-m", "octopod", *map(str, args)], cwd=cwd, env=ENV,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    p.stdout.close()
    try:
        err = p.stderr.read()
        return p.wait(timeout=120), err
    finally:
        p.kill()


def _quiet(err):
    """stderr without the warnings the fast settings give (a low rate, forces)."""
    lines = [x for x in err.splitlines() if not x.startswith("octopod: warning:")]
    assert lines == [], err
    assert "Traceback" not in err and "Exception ignored" not in err and "Broken" not in err


def test_a_run_whose_stdout_reader_went_away_is_still_a_success(tmp_path):
    """Audit 7b: octopod run ... | head -1 exited 1 after a completed run."""
    rc, err = _closed_stdout(["run", "--out", tmp_path / "o", "--no-plots", "--no-report",
                              *FAST_SET], tmp_path)
    assert rc == 0
    _quiet(err)
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["samples"] == 41
    # as a shell pipeline: the first line read, the rest not
    cmd = (f"{sys.executable} -m octopod run --out {tmp_path / 'h'} --no-plots --no-report "
           f"{' '.join(FAST_SET)} | head -1; exit ${{PIPESTATUS[0]}}")
    r = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, env=ENV,
                       timeout=120, cwd=tmp_path)
    assert r.returncode == 0
    assert r.stdout.startswith("straight-3m: 41 samples in ") and r.stdout.count("\n") == 1
    _quiet(r.stderr)


def test_a_check_and_a_sweep_whose_stdout_reader_went_away_are_still_a_success(tmp_path):
    (tmp_path / "base.toml").write_text('name = "b"\n[path]\nduration = 2.0\n[sampling]\n'
                                        'rate = 20.0\n')
    rc, err = _closed_stdout(["check", tmp_path / "base.toml"], tmp_path)
    assert rc == 0
    _quiet(err)
    (tmp_path / "w.toml").write_text('name = "w"\nscenario = "base.toml"\n[[parameter]]\n'
                                     'key = "gait.stride"\nvalues = [0.15]\n')
    rc, err = _closed_stdout(["sweep", tmp_path / "w.toml", "--out", tmp_path / "s",
                              "--workers", "1", "--no-plots"], tmp_path)
    assert rc == 0
    _quiet(err)
    assert (tmp_path / "s" / "sweep.parquet").is_file()


def test_a_broken_pipe_that_is_not_stdout_is_an_internal_error(monkeypatch, capsys):
    """(not taken for a reader that went away: a worker's pipe is a bug, status 1, one line)"""
    import octopod.cli as cli

    def broken(args, progress):
        raise BrokenPipeError(32, "Broken pipe")
    monkeypatch.setattr(cli, "cmd_init", broken)
    assert main(["init", "x.toml"]) == 1
    assert capsys.readouterr().err.startswith("octopod: internal error: BrokenPipeError")
