"""Issue 9: never lose a user's data, never crash on input, say exactly what to change.

Every reproducer of the issue is a case here: exit 2 with one line naming the key (or the folder),
no traceback, nothing deleted, bounded time; the signal cases leave no process and no folder."""

from __future__ import annotations

import contextlib
import io
import json
import os
import pickle
import signal
import stat
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from octopod.cli import main
from octopod.errors import ReachError, ScenarioError
from octopod.results import RUN_MARKER
from octopod.scenario import load_scenario

from helpers import alive, wait_gone

FAST = ["--set", "sampling.rate=2"]


def cli(args, timeout=20.0):
    """main(args) in this process: (exit status, stdout, stderr, seconds)."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in args])
    secs = time.perf_counter() - t0
    assert secs < timeout, (args, secs)
    return rc, out.getvalue(), err.getvalue(), secs


def one_error_line(err, *needles):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("octopod: error: "), err
    assert "Traceback" not in err and "Warning" not in err, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def scenario(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


# --- output safety -------------------------------------------------------------------------

def tree(path):
    return sorted(str(p.relative_to(path)) for p in Path(path).rglob("*"))


@pytest.mark.parametrize("target", [".", "data", "table.txt", "link"])
def test_run_never_replaces_what_it_did_not_write(tmp_path, monkeypatch, target):
    proj = tmp_path / "proj"
    (proj / "docs").mkdir(parents=True)
    (proj / "main.c").write_text("int main;")
    (proj / "data").mkdir()
    (proj / "data" / "precious.txt").write_text("precious")
    (proj / "table.txt").write_text("1 2 3")
    (proj / "link").symlink_to(proj / "nowhere")
    (proj / "s.toml").write_text('name = "mine"\n')
    os.chmod(proj, 0o751)
    before = tree(proj)
    monkeypatch.chdir(proj)
    for extra in ([], ["--force"]):
        rc, _, err, _ = cli(["run", "s.toml", "--out", target, "--no-plots", *FAST, *extra])
        assert rc == 2
        line = one_error_line(err, "--out")
        assert str((proj / target).absolute()) in line or os.path.abspath(target) in line
    assert tree(proj) == before
    assert stat.S_IMODE(os.stat(proj).st_mode) == 0o751
    assert (proj / "data" / "precious.txt").read_text() == "precious"


def test_a_run_folder_is_replaced_only_with_force_and_only_if_it_holds_only_the_run(tmp_path):
    out = tmp_path / "o"
    assert cli(["run", "--out", out, "--no-plots", *FAST])[0] == 0
    marker = json.loads((out / RUN_MARKER).read_text())
    assert "summary.json" in marker["entries"] and "results.csv" in marker["entries"]
    assert "octopod_version" in json.loads((out / "summary.json").read_text())
    first = (out / "summary.json").read_text()
    rc, _, err, _ = cli(["run", "--out", out, "--no-plots", *FAST])
    assert rc == 2
    one_error_line(err, str(out), "--force")
    assert (out / "summary.json").read_text() == first
    rc, _, err, _ = cli(["run", "--out", out, "--no-plots", "--set", "sampling.rate=3",
                         "--force"])
    assert rc == 0, err
    assert json.loads((out / "summary.json").read_text())["rate_hz"] == 3.0
    # what octopod report adds to a run folder is replaced with it ...
    (out / "report.html").write_text("<html></html>")
    assert cli(["run", "--out", out, "--no-plots", *FAST, "--force"])[0] == 0
    assert (out / "report.html").read_text() != "<html></html>"   # the new run's own report
    # ... but a file the user added to a run folder is never deleted
    (out / "notes.txt").write_text("mine")
    rc, _, err, _ = cli(["run", "--out", out, "--no-plots", *FAST, "--force"])
    assert rc == 2
    one_error_line(err, "notes.txt")
    assert (out / "notes.txt").read_text() == "mine"
    # nothing left beside the target
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_force_never_deletes_what_the_user_put_inside_a_run_folders_folders(tmp_path,
                                                                          monkeypatch):
    """--force checks the earlier run folder's whole tree against what that run recorded in its
    marker (every file and folder, figures/ included): a file or folder added in figures/ is
    refused and kept; so is an older octopod's run, whose marker lists only the top level; and a
    run that could not be removed whole (a folder not writable) is refused before any
    computation, instead of being left behind as a hidden .partial folder."""
    import octopod.results as R
    out = tmp_path / "o"
    assert cli(["run", "--out", out, "--no-report", *FAST], timeout=60)[0] == 0
    marker = json.loads((out / RUN_MARKER).read_text())
    pngs = sorted(p.name for p in (out / "figures").iterdir())
    assert pngs and {f"figures/{n}" for n in pngs} | {"figures/"} <= set(marker["files"])
    first = (out / "summary.json").read_text()

    def refused(*needles):
        rc, _, err, _ = cli(["run", "--out", out, "--no-plots", *FAST, "--force"])
        assert rc == 2
        one_error_line(err, str(out), *needles)
        assert (out / "summary.json").read_text() == first
        assert set(pngs) <= {p.name for p in (out / "figures").iterdir()}  # figures kept
        assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]   # no .partial left
    (out / "figures" / "mine.txt").write_text("mine")
    (out / "figures" / "edits").mkdir()
    (out / "figures" / "edits" / "a.svg").write_text("<svg/>")
    refused("figures/mine.txt", "figures/edits/")
    assert (out / "figures" / "mine.txt").read_text() == "mine"
    assert (out / "figures" / "edits" / "a.svg").read_text() == "<svg/>"
    (out / "figures" / "mine.txt").unlink()
    (out / "figures" / "edits" / "a.svg").unlink()
    (out / "figures" / "edits").rmdir()
    # an older octopod's marker: only the top-level entries
    (out / RUN_MARKER).write_text(json.dumps({"octopod": "run folder",
                                              "entries": marker["entries"]}))
    refused("older octopod")
    (out / RUN_MARKER).write_text(json.dumps(marker))
    # a folder of it not writable (root bypasses modes: os.access as a user without the right)
    access = os.access
    monkeypatch.setattr(R.os, "access", lambda p, mode: (Path(p).name != "figures"
                                                         and access(p, mode)))
    refused("'figures' is not readable and writable")
    monkeypatch.setattr(R.os, "access", access)
    # a folder of it that cannot be listed: what is in it is unknown, so refused (found by the
    # review: os.walk skipped it silently, and a user's file there was left behind)
    walk = os.walk

    def unlistable(root, onerror=None, **kw):
        for entry in walk(root, onerror=onerror, **kw):
            if entry[0].endswith("figures"):
                onerror(PermissionError(13, "Permission denied", entry[0]))
            yield entry
    monkeypatch.setattr(R.os, "walk", unlistable)
    refused("cannot be read", "Permission denied")
    monkeypatch.setattr(R.os, "walk", walk)
    rc, _, err, _ = cli(["run", "--out", out, "--no-plots", *FAST, "--force"])
    assert rc == 0, err
    assert not (out / "figures").exists()      # the earlier run's figures went with it


def test_an_existing_empty_folder_is_refused_with_what_to_do(tmp_path):
    """``run --out DIR`` on an existing empty DIR is refused before any computation, saying why
    and what to give instead, the folder untouched (mode and group kept). (Adopting it was tried
    in the seventh session and withdrawn: a Ctrl-C between its rmdir and rename lost the user's
    folder, ``--out .`` unlinked the shell's working directory, a parent the user could not write
    refused the run after its computation.) A folder holding anything is refused as before."""
    out = tmp_path / "empty"
    out.mkdir()
    os.chmod(out, 0o2750)
    os.chown(out, -1, 65534)
    for extra in ([], ["--force"]):
        rc, _, err, secs = cli(["run", "--out", out, "--no-plots", *extra, "--set",
                                "sampling.rate=5000"], timeout=30)
        assert rc == 2 and secs < 5
        one_error_line(err, str(out), "exists (an empty folder)",
                       "give a path that does not exist yet")
        st = os.stat(out)
        assert list(out.iterdir()) == [] and stat.S_IMODE(st.st_mode) == 0o2750
        assert st.st_gid == 65534
    here = tmp_path / "cwd"
    here.mkdir()
    old = os.getcwd()
    os.chdir(here)
    try:
        rc, _, err, _ = cli(["run", "--out", ".", "--no-plots", *FAST])
        assert rc == 2 and os.path.samefile(".", here) and list(here.iterdir()) == []
    finally:
        os.chdir(old)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / ".keep").write_text("")
    for extra in ([], ["--force"]):
        rc, _, err, _ = cli(["run", "--out", busy, "--no-plots", *FAST, *extra])
        assert rc == 2
        one_error_line(err, str(busy), "not an octopod run folder")
        assert [p.name for p in busy.iterdir()] == [".keep"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy", "cwd", "empty"]


def test_new_folders_get_umask_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        out = tmp_path / "new" / "o"
        assert cli(["run", "--out", out, "--no-plots", *FAST])[0] == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o755
    assert stat.S_IMODE(os.stat(out.parent).st_mode) == 0o755
    # a --force rerun keeps the earlier run folder's permissions and group (a second audit: a
    # private 2750 folder came back 755, its results world-readable)
    os.chmod(out, 0o2750)
    os.chown(out, -1, 65534)
    assert cli(["run", "--out", out, "--no-plots", "--force", *FAST])[0] == 0
    st = os.stat(out)
    assert stat.S_IMODE(st.st_mode) == 0o2750 and st.st_gid == 65534


def test_default_name_is_the_scenario_name_else_the_file_stem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_scenario(None).name == "straight-3m"
    assert load_scenario(scenario(tmp_path, "", "walk-far.toml")).name == "walk-far"
    assert load_scenario(scenario(tmp_path, 'name = "mine"\n', "x.toml")).name == "mine"
    rc, out, err, _ = cli(["run", "walk-far.toml", "--no-plots", *FAST])
    assert rc == 0, err
    assert (tmp_path / "runs" / "walk-far" / "summary.json").is_file()
    assert not (tmp_path / "runs" / "straight-3m").exists()


@pytest.mark.parametrize("name, why", [
    ("a/b", "separators"), ("..", "separators"), ("a\u0007b", "control"), ("x" * 255, "200"),
    ("", "empty")])
def test_a_name_is_one_safe_path_component(tmp_path, monkeypatch, name, why):
    monkeypatch.chdir(tmp_path)
    p = scenario(tmp_path, f"name = {json.dumps(name)}\n")
    for cmd in (["check", p, *FAST], ["run", p, "--no-plots", *FAST]):
        rc, _, err, _ = cli(cmd)
        assert rc == 2
        one_error_line(err, "key 'name'", why)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.toml"]     # no empty runs/


def test_long_names_and_failed_runs_leave_nothing(tmp_path):
    ok = "n" * 240                              # a legal name: the temporary name is short
    assert cli(["run", "--out", tmp_path / ok, "--no-plots", *FAST])[0] == 0
    assert (tmp_path / ok / RUN_MARKER).is_file()
    ok250 = tmp_path / "a" / "b" / "c" / ("y" * 250)
    assert cli(["run", "--out", ok250, "--no-plots", *FAST])[0] == 0
    assert sorted(x.name for x in ok250.parent.iterdir()) == ["y" * 250]
    import shutil
    shutil.rmtree(tmp_path / "a")
    deep = tmp_path / "a" / "b" / "c" / ("x" * 256)
    rc, _, err, _ = cli(["run", "--out", deep, "--no-plots", *FAST])
    assert rc == 2
    one_error_line(err, "255 bytes")
    assert not (tmp_path / "a").exists()
    # a run failing in the computation removes the folders it made, and only those
    bad = scenario(tmp_path, "[gait]\nstride = 0.3\n[body]\nheight = 0.25\n")
    rc, _, err, _ = cli(["run", bad, "--out", tmp_path / "p" / "q" / "o", "--no-plots", *FAST])
    assert rc == 2
    one_error_line(err, "gait.stride")
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted([ok, "s.toml"])


@pytest.mark.parametrize("target", ["dangling", "dangling/o", "file/o", ".."])
def test_unwritable_targets_are_found_before_any_computation(tmp_path, target):
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    # a long run: were the target found unwritable only at the end, this would take minutes
    rc, _, err, secs = cli(["run", "--out", tmp_path / target, "--no-plots", "--set",
                            "sampling.rate=5000"], timeout=30)
    assert rc == 2
    one_error_line(err, "--out")
    assert secs < 5
    assert (tmp_path / "file").read_text() == "x"


def test_system_out_refuses_an_existing_file_without_force(tmp_path):
    keep = tmp_path / "keep.npz"
    keep.write_bytes(b"precious")
    p = scenario(tmp_path, "")
    rc, _, err, _ = cli(["system", p, "--time", "1", "--out", keep])
    assert rc == 2
    one_error_line(err, "keep.npz", "--force")
    assert keep.read_bytes() == b"precious"
    assert cli(["system", p, "--time", "1", "--out", keep, "--force"])[0] == 0
    assert np.load(keep)["A"].shape == (309, 342)


def test_stale_partial_folders_of_dead_runs_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".octopod-{dead.pid}-abcd.partial"
    stale.mkdir()
    (stale / ".octopod-partial").write_text(json.dumps({"pid": dead.pid,
                                                        "host": os.uname().nodename}))
    alive = tmp_path / f".octopod-{os.getppid()}-abcd.partial"        # a live process's
    alive.mkdir()
    (alive / ".octopod-partial").write_text(json.dumps({"pid": os.getppid(),
                                                        "host": os.uname().nodename}))
    foreign = tmp_path / f".octopod-{dead.pid}-ffff.partial"          # not ours: no marker
    foreign.mkdir()
    assert cli(["run", "--out", tmp_path / "o", "--no-plots", *FAST])[0] == 0
    assert not stale.exists() and alive.exists() and foreign.exists()


def test_makefile_run_passes_force():
    make = (Path(__file__).parents[1] / "Makefile").read_text()
    assert "octopod run --force" in make


# --- signals and workers -------------------------------------------------------------------

def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(d))
    return out


def _long_run(tmp_path, **kw):
    cmd = [sys.executable, "-m", "octopod", "run", "--out", str(tmp_path / "o"), "--no-plots",
           "--jobs", "2", "--set", "sampling.rate=2000"]
    import octopod
    env = dict(os.environ, PYTHONPATH=str(Path(octopod.__file__).parents[1]))
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=tmp_path, env=env, **kw)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        kids = _children(p.pid)
        if len(kids) >= 2 and any(tmp_path.glob(".octopod-*.partial")):
            return p, kids
        assert p.poll() is None, p.communicate()
        time.sleep(0.05)
    raise AssertionError("the run's workers did not start")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_signals_end_the_workers_and_remove_the_partial_folder(tmp_path, sig):
    p, kids = _long_run(tmp_path, start_new_session=True)
    time.sleep(0.5)
    t0 = time.monotonic()
    if sig == signal.SIGINT:
        os.killpg(p.pid, sig)               # Ctrl-C reaches the whole process group
    else:
        p.send_signal(sig)
    out, err = p.communicate(timeout=20)
    assert time.monotonic() - t0 < 10
    assert p.returncode == 128 + sig
    assert err.strip().splitlines()[-1] == "octopod: interrupted", err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 2, err
    time.sleep(0.2)
    assert not any(alive(k) for k in kids)
    assert sorted(x.name for x in tmp_path.iterdir()) == []


@pytest.mark.parametrize("when", ["numpy being imported", "0.3 s"])
def test_ctrl_c_while_the_command_starts_is_one_line_and_status_130(tmp_path, when):
    """Ctrl-C while the command's modules are still being imported (found by the audit: a
    KeyboardInterrupt traceback and a death by SIGINT): `octopod: interrupted`, status 130,
    nothing made.  The first case waits until NumPy's extension is mapped into the process
    (octopod's imports have begun; the interpreter's own first ≈ 40 ms are not covered)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    p = subprocess.Popen([sys.executable, "-m", "octopod", "run", "--out", str(tmp_path / "o"),
                          "--no-plots"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True, start_new_session=True, env=env, cwd=tmp_path)
    if when == "0.3 s":
        time.sleep(0.3)
    else:
        deadline = time.monotonic() + 20
        while "_multiarray_umath" not in Path(f"/proc/{p.pid}/maps").read_text():
            assert p.poll() is None and time.monotonic() < deadline
            time.sleep(0.001)
    os.killpg(p.pid, signal.SIGINT)
    err = p.communicate(timeout=30)[1]
    assert p.returncode == 130, err
    assert err.strip().splitlines() == ["octopod: interrupted"], err
    assert sorted(x.name for x in tmp_path.iterdir()) == []


@pytest.mark.parametrize("plots", [False, True])
def test_a_ctrl_c_during_a_fork_is_not_lost(tmp_path, plots):
    """A signal that arrives while the command forks (its workers, its figure processes) is
    handled by the first Python code after the fork: the at-fork callbacks (logging's), where
    CPython drops the KeyboardInterrupt as unraisable (found under load: Ctrl-C 0.3 s into a
    run, status 0 after a complete run).  Made to happen here by an at-fork callback that sends
    the signal: the command still ends interrupted, status 130, nothing left."""
    code = """if 1:
        import os, signal, sys
        from octopod.cli import main
        forks = []
        def during_fork():
            forks.append(1)
            if len(forks) == int(sys.argv[2]):
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(10000):          # (the handler runs here, in the callback)
                    pass
        os.register_at_fork(after_in_parent=during_fork)
        args = ["run", "--out", sys.argv[1], "--no-report", "--set", "sampling.rate=100"]
        status = main(args + ([] if sys.argv[3] == "plots" else ["--no-plots"]))
        print("status", status, "forks", len(forks))
        sys.stdout.flush()
        os._exit(0)
    """
    # the first fork: the first worker; with figures, the first fork after the two workers
    nth = "3" if plots else "1"
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "o"), nth,
                        "plots" if plots else "no"], capture_output=True, text=True,
                       cwd=tmp_path, timeout=120,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert r.stdout.startswith("status 130 "), (r.stdout, r.stderr)
    assert int(r.stdout.split()[-1]) >= int(nth)
    assert "octopod: interrupted" in r.stderr.splitlines(), r.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == []


def test_workers_exit_when_the_main_process_is_killed_and_the_next_run_cleans_up(tmp_path):
    p, kids = _long_run(tmp_path)
    p.kill()
    p.communicate(timeout=20)
    assert wait_gone(kids, 10)
    assert len(list(tmp_path.glob(".octopod-*.partial"))) == 1
    assert cli(["run", "--out", tmp_path / "o", "--no-plots", *FAST])[0] == 0
    assert sorted(x.name for x in tmp_path.iterdir()) == ["o"]


@pytest.mark.parametrize("jobs", ["0", "-5", "64"])
def test_jobs_is_bounded_by_the_cores(tmp_path, jobs):
    for cmd in ("run", "check"):
        args = [cmd, scenario(tmp_path, ""), "--jobs", jobs, *FAST]
        if cmd == "run":
            args += ["--out", tmp_path / "o"]
        rc, _, err, _ = cli(args)
        assert rc == 2
        one_error_line(err, "--jobs", str(os.cpu_count()))
    assert not (tmp_path / "o").exists()


def test_a_closed_stdout_ends_quietly(tmp_path):
    p = scenario(tmp_path, "")
    r = subprocess.run(f"{sys.executable} -m octopod check {p} --rate 2 | true", shell=True,
                       capture_output=True, text=True, timeout=60)
    # (only the warning that check, like run, gives at a rate this low)
    assert [x for x in r.stderr.splitlines() if "leaves 0 samples inside" not in x] == []


# --- bounded work, files and numbers ---------------------------------------------------------

SCENARIO_CASES = [
    ("[gait]\nstride = 1e-6\n", "gait.stride"),
    ("[gait]\nstride = 1e-9\n", "gait.stride"),
    ("[gait]\nstride = 5e-324\n", "gait.stride"),
    ("[gait]\nstride = 1e-300\n", "gait.stride"),
    ('[gait]\ntiming = "time"\nperiod = 1e-6\n', "gait.period"),
    ("[path]\ngamma = [0.0, 3e6]\n", "path.gamma"),
    ("[path]\ngamma = [0.0, 1e308]\n", "path.gamma"),
    ('[path]\nx = "1/(gamma-1)"\n', "path.gamma"),
    ('[path]\nx = "sqrt(gamma-5)"\n', "not a finite real"),
    ("[path]\nduration = 1" + "0" * 100 + "\n", "path.duration"),
    ("[path]\nduration = 1" + "0" * 5000 + "\n", "4300 digits"),
    ("[path]\ngamma = [0, 1" + "0" * 400 + "]\n", "path.gamma[1]"),
    ('[path]\nx = "' + "999999*" * 40 + 'gamma"\n', None),                    # fine: 1e239
    ('[path]\nx = "' + "999999*" * 60 + 'gamma"\n', "path.x"),
    ('[path]\nx = "gamma + sin(' + "9" * 400 + ')"\n', "path.x"),
    ('[path]\nx = "' + "-" * 700 + 'gamma"\n', "path.x"),
    ('[path]\nx = "gamma' + "+0" * 999 + '"\n', "path.x"),
    ('[path]\nx = "gamma**1000000"\n', "path.x"),
    ('[path]\nx = "1e308*1e308*gamma"\n', "path.x"),
    ('[path]\nx = "gamma + 1/(gamma-gamma)"\n', None),
    ("a = " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply"),
    ("[dynamics]\ngravity = 1e308\n", "dynamics.gravity"),
    ("[path]\nduration = 1e-300\n", "path.duration"),
    ("[path]\nduration = 1e9\n", "path.duration"),
    ("[path]\nduration = nan\n", "path.duration"),
    ("[path]\nduration = inf\n", "path.duration"),
    ('name = "a\\u0007b"\n', "key 'name'"),
    ('[robot]\nfile = "\\u0000"\n', "robot file"),
    ('[robot]\nfile = "/dev/zero"\n', "/dev/zero"),
    ('[robot]\nfile = "."\n', "not a regular file"),
]


@pytest.mark.parametrize("text, needle", SCENARIO_CASES)
def test_hostile_scenarios_exit_2_naming_the_key(tmp_path, text, needle):
    p = scenario(tmp_path, text)
    rc, out, err, secs = cli(["check", p, *FAST], timeout=10)
    if needle is None:
        assert rc in (0, 2), err
        if rc == 2:
            one_error_line(err)
        return
    assert rc == 2, (out, err)
    one_error_line(err, needle)


def test_a_fifo_and_a_huge_file_are_refused_by_name(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    rc, _, err, _ = cli(["check", fifo], timeout=5)
    assert rc == 2
    one_error_line(err, str(fifo), "not a regular file")
    p = scenario(tmp_path, f'[robot]\nfile = "{fifo}"\n')
    rc, _, err, _ = cli(["check", p], timeout=5)
    assert rc == 2
    one_error_line(err, str(fifo))
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (2 << 20) + "\n")
    rc, _, err, _ = cli(["check", big], timeout=5)
    assert rc == 2
    one_error_line(err, "big.toml", "bytes")


@pytest.mark.parametrize("data", [b"name = \"\xff\xfe\"\n", "name = 'x'\n".encode("utf-16")])
def test_files_must_be_utf8(tmp_path, data):
    p = tmp_path / "s.toml"
    p.write_bytes(data)
    rc, _, err, _ = cli(["check", p])
    assert rc == 2
    one_error_line(err, "s.toml", "UTF-8")


def test_robot_files_are_checked_like_scenarios(tmp_path):
    from octopod.model import builtin_robot_path
    text = builtin_robot_path().read_text()
    (tmp_path / "r.toml").write_text(text.replace("[geometry]", "huge = 1" + "0" * 400
                                                  + "\n[geometry]", 1))
    p = scenario(tmp_path, '[robot]\nfile = "r.toml"\n')
    rc, _, err, _ = cli(["check", p])
    assert rc == 2
    one_error_line(err, "r.toml", "out of the range of a float")
    (tmp_path / "r.toml").write_bytes(text.encode("utf-16"))
    rc, _, err, _ = cli(["check", p])
    assert rc == 2
    one_error_line(err, "r.toml", "UTF-8")


def test_the_sample_count_names_the_key_that_made_it_too_large(tmp_path):
    p = scenario(tmp_path, "[path]\nduration = 1e9\n")
    one_error_line(cli(["check", p])[2], "key 'path.duration'", "5000000")
    p = scenario(tmp_path, "")
    one_error_line(cli(["check", p, "--rate", "1e7"])[2], "command line", "key '--rate'")
    one_error_line(cli(["check", p, "--set", "path.duration=1e8"])[2],
                   "key '--set path.duration'")


def test_non_finite_results_are_an_error_and_never_a_file(tmp_path):
    # extreme robot masses: finite inputs, results out of float range
    from octopod.model import builtin_robot_path
    text = builtin_robot_path().read_text()
    import re
    heavy = re.sub(r"^mass = .*$", "mass = 1e308", text, count=1, flags=re.M)
    assert heavy != text
    (tmp_path / "r.toml").write_text(heavy)
    p = scenario(tmp_path, '[robot]\nfile = "r.toml"\n')
    rc, _, err, _ = cli(["run", p, "--out", tmp_path / "o", "--no-plots", *FAST])
    assert rc == 2, err
    line = one_error_line(err)
    assert "not finite" in line or "must be" in line or "r.toml" in line, line
    assert not (tmp_path / "o").exists()


def test_summary_json_is_strict_json(tmp_path):
    out = tmp_path / "o"
    assert cli(["run", "--out", out, "--no-plots", *FAST])[0] == 0

    def no_constants(name):
        raise AssertionError(f"non-strict JSON constant {name}")
    json.loads((out / "summary.json").read_text(), parse_constant=no_constants)


def test_no_warning_text_reaches_the_terminal(tmp_path):
    p = scenario(tmp_path, '[path]\nx = "sqrt(gamma-1)"\n')
    r = subprocess.run([sys.executable, "-m", "octopod", "check", str(p), "--rate", "2"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    one_error_line(r.stderr)


# --- errors that say what to change ----------------------------------------------------------

def test_errors_keep_their_type_and_fields_across_processes():
    e = ReachError("out of reach", leg=3, sample=1794, subchain="chain", distance=0.01,
                   time=17.94, file="s.toml")
    f = pickle.loads(pickle.dumps(e))
    assert type(f) is ReachError and str(f) == str(e)
    assert (f.leg, f.sample, f.time, f.file, f.distance) == (3, 1794, 17.94, "s.toml", 0.01)
    g = pickle.loads(pickle.dumps(ScenarioError("bad", file="f", key="k", value=1)))
    assert type(g) is ScenarioError and (g.file, g.key, g.value) == ("f", "k", 1)


REACH = "[gait]\nstride = 0.3\n[body]\nheight = 0.25\n"


def test_reach_errors_name_the_keys_and_are_the_same_for_any_job_count(tmp_path):
    from octopod.pipeline import CHUNK, make_plan, run_chunks
    from octopod.scenario import robot_for
    p = scenario(tmp_path, REACH)
    rc, _, err, _ = cli(["check", p, "--jobs", "1", "--set", "sampling.rate=5"])
    assert rc == 2
    one_error_line(err, str(p), "gait.stride", "body.height", "stance.")
    sc = load_scenario(p, {"sampling.rate": 50.0})
    plan = make_plan(sc, robot_for(sc))
    assert len(plan.t) > 3 * CHUNK                  # enough chunks for the worker processes
    caught = []
    for jobs in (1, 2):
        with pytest.raises(ReachError) as e:
            for _ in run_chunks(plan, jobs=jobs, dynamics=False):
                pass
        caught.append(e.value)
    a, b = caught
    assert type(a) is type(b) is ReachError
    assert (a.leg, a.sample, a.time, a.distance, a.file) == (b.leg, b.sample, b.time,
                                                             b.distance, b.file)
    assert a.file == str(p)


def test_reach_errors_advise_the_keys_of_this_gait_and_this_foot():
    """The advice names what changes the failing foot's reach in this scenario: gait.period where
    gait.timing = "time" (gait.stride is not used there: a shorter stride changed nothing),
    gait.swing_height where the foot is in its swing."""
    from octopod.scenario import default_scenario_path
    DEFAULT_SCENARIO = default_scenario_path()
    rc, _, err, _ = cli(["check", DEFAULT_SCENARIO, "--set", 'gait.timing="time"',
                         "--set", "gait.period=12.0"])
    assert rc == 2
    line = one_error_line(err, "gait.period", "body.height")
    assert "shorten gait.stride" not in line
    rc, _, err2, _ = cli(["check", DEFAULT_SCENARIO, "--set", 'gait.timing="time"',
                          "--set", "gait.period=12.0", "--set", "gait.stride=0.016"])
    assert rc == 2 and err2 == err                   # the stride is indeed not the cause
    rc, _, err, _ = cli(["check", DEFAULT_SCENARIO, "--set", "gait.swing_height=0.3"])
    assert rc == 2
    one_error_line(err, "lower gait.swing_height (the foot is in its swing there)",
                   "gait.stride")
    rc, _, err, _ = cli(["check", DEFAULT_SCENARIO, "--set", "gait.swing_height=0.3",
                         "--set", "gait.swing_height=0.05"])
    assert rc == 0, err                              # following the advice helps


def test_a_summary_beyond_a_float_is_an_input_error_naming_it(tmp_path, monkeypatch):
    """Results finite but their sums not: one line, exit 2, naming the summary entry and the keys
    to check, and no folder (it was an internal error, exit 1: "Out of range float values are
    not JSON compliant"; found by the audit with two bodies of 1e300 kg, RMS torques of inf).
    Such a robot file is refused since the seventh session (|number| <= 1e6, naming its key);
    the summary's own check stays, here given an RMS torque beyond a float."""
    from octopod import actuators, runner
    from octopod.model import builtin_robot_path
    text = Path(builtin_robot_path()).read_text()
    assert "mass = 13.441031938177" in text
    (tmp_path / "heavy.toml").write_text(text.replace("mass = 13.441031938177", "mass = 1e300"))
    p = scenario(tmp_path, '[path]\nx = "gamma"\ngamma = [0.0, 0.5]\nduration = 8.0\n'
                 '[robot]\nfile = "heavy.toml"\n')
    out = tmp_path / "out"
    rc, _, err, _ = cli(["run", p, "--out", out, "--no-plots", "--jobs", "1", "--set",
                         "sampling.rate=10"])
    assert rc == 2
    one_error_line(err, str(tmp_path / "heavy.toml"), "inertia.module1.mass", "above 1e+06")
    assert not out.exists() and sorted(x.name for x in tmp_path.iterdir()) == [
        "heavy.toml", "s.toml"]
    real = actuators.ActuatorRequirements.summary

    def huge(self, *a, **k):
        out = real(self, *a, **k)
        out["energy"]["too_much_J"] = float("inf")
        return out
    monkeypatch.setattr(actuators.ActuatorRequirements, "summary", huge)
    q = scenario(tmp_path, '[path]\nx = "gamma"\ngamma = [0.0, 0.5]\nduration = 8.0\n',
                 name="q.toml")
    with pytest.raises(runner.InputError) as e:
        runner.run(q, out=tmp_path / "o2", plots=False, report=False, jobs=1,
                   overrides={"sampling.rate": 10.0})
    assert "summary is not finite" in str(e.value) and "energy.too_much_J" in str(e.value)
    assert not (tmp_path / "o2").exists()


def test_absurd_numbers_are_refused_or_printed_readably(tmp_path):
    """Found by the audit: a path of 1e-300 m was walked (its cost of transport printed as a
    306-digit number); a link of 1e300 m printed its reach error's distance with 300 digits."""
    p = scenario(tmp_path, "")
    rc, _, err, _ = cli(["check", p, "--set", "path.gamma=[0, 1e-300]"])
    assert rc == 2
    one_error_line(err, "path.gamma", "shorter than the limit of 1e-06 m")
    from octopod.model import builtin_robot_path
    text = Path(builtin_robot_path()).read_text()
    assert "d14 = [0.2," in text
    (tmp_path / "long.toml").write_text(text.replace("d14 = [0.2,", "d14 = [9e5,", 1))
    q = scenario(tmp_path, '[robot]\nfile = "long.toml"\n', name="q.toml")
    rc, _, err, _ = cli(["check", q])
    assert rc == 2
    line = one_error_line(err, "out of reach by 9e+08 mm")
    assert len(line) < 600
    # (beyond 1e6, the robot file's own limit since the seventh session: its key is named)
    (tmp_path / "long.toml").write_text(text.replace("d14 = [0.2,", "d14 = [1e300,", 1))
    rc, _, err, _ = cli(["check", q])
    assert rc == 2
    one_error_line(err, "geometry.d14[0]", "above 1e+06")


def test_an_empty_out_and_init_through_a_symbolic_link_are_refused(tmp_path, monkeypatch):
    """Found by the audit: --out "" silently meant runs/<name>/; init through a dangling
    symbolic link wrote the link's target, elsewhere."""
    monkeypatch.chdir(tmp_path)
    for cmd in (["run", *FAST], ["sweep"], ["system", "s.toml", "--time", "1"]):
        scenario(tmp_path, "")
        rc, _, err, _ = cli([*cmd, "--out", ""])
        assert rc == 2
        one_error_line(err, "--out", "is empty")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.toml"]
    (tmp_path / "link.toml").symlink_to(tmp_path / "elsewhere" / "target.toml")
    rc, _, err, _ = cli(["init", tmp_path / "link.toml"])
    assert rc == 2
    one_error_line(err, "link.toml", "symbolic link")
    assert not (tmp_path / "elsewhere").exists()


def test_sample_numbers_count_over_the_whole_run(tmp_path):
    from octopod.pipeline import CHUNK, make_plan
    from octopod.scenario import robot_for
    sc = load_scenario(scenario(tmp_path, REACH.replace("stride = 0.3", "stride = 0.16")
                                .replace("height = 0.25", "height = 0.17")))
    plan = make_plan(sc, robot_for(sc))
    # the constrained solver told the chunk's offset reports the run's sample number
    from octopod.constrained import FrictionError, solve_friction
    from octopod.pipeline import chunk_kinematics, chunk_system
    t, args, contact, kin, _, _ = chunk_kinematics(plan, 3 * CHUNK, 3 * CHUNK + 4)
    system = chunk_system(plan, t, args, contact, kin)
    with pytest.raises(FrictionError, match=rf"sample {3 * CHUNK}\b"):
        solve_friction(system, mu=0.0, min_normal=1.0, t=t, offset=3 * CHUNK)


def test_min_normal_force_is_blamed_when_it_is_the_cause(tmp_path):
    p = scenario(tmp_path, '[dynamics]\nsolver = "friction"\nmin_normal_force = 1e6\n')
    rc, _, err, _ = cli(["run", p, "--out", tmp_path / "o", "--no-plots", *FAST], timeout=60)
    assert rc == 2
    one_error_line(err, "key 'dynamics.min_normal_force'", str(p))
    # the advice is the key's (found by a new user's trial: it began "raise dynamics.friction")
    assert "lower dynamics.min_normal_force" in err and "raise dynamics.friction" not in err
    assert not (tmp_path / "o").exists()


# --- --set -----------------------------------------------------------------------------------

def test_set_overrides_any_key_and_is_recorded(tmp_path):
    p = scenario(tmp_path, "")
    out = tmp_path / "o"
    rc, _, err, _ = cli(["run", p, "--out", out, "--no-plots", "--set", "gait.stride=0.12",
                         "--set", 'gait.timing="distance"', "--set", "path.gamma=[0, 2]",
                         "--set", "name=walk", *FAST])
    assert rc == 0, err
    resolved = tomllib.loads((out / "scenario.toml").read_text())
    assert resolved["gait"]["stride"] == 0.12 and resolved["path"]["gamma"] == [0.0, 2.0]
    assert resolved["name"] == "walk" and resolved["sampling"]["rate"] == 2.0
    rc, _, err, _ = cli(["check", p, "--set", "gait.stride=-1"])
    assert rc == 2
    one_error_line(err, "command line", "key '--set gait.stride'")
    rc, _, err, _ = cli(["check", p, "--set", "gait.nope=1"])
    assert rc == 2
    one_error_line(err, "--set gait.nope")
    rc, _, err, _ = cli(["check", p, "--set", "novalue"])
    assert rc == 2
    one_error_line(err, "--set")
    # a table or key only the --set key made is the command line's too (found by the audit:
    # these named the scenario file and a key the user never wrote)
    for given, shown in (("foo.bar=1", "key '--set foo.bar'"),
                         ("robot.geometry.d14=0.3", "key '--set robot.geometry.d14'"),
                         ("path.x.y=3", "key '--set path.x.y'")):
        rc, _, err, _ = cli(["check", p, "--set", given])
        assert rc == 2
        line = one_error_line(err, "command line", shown)
        assert str(p) not in line
    rc, _, err, _ = cli(["system", p, "--time", "1", "--out", tmp_path / "s.npz",
                         "--set", "dynamics.gravity=5e3"])
    assert rc == 2
    one_error_line(err, "--set dynamics.gravity")
    assert not (tmp_path / "s.npz").exists()


def test_a_path_made_invalid_by_set_names_the_set_key(tmp_path):
    """Found by the audit: ``--set path.x=3`` made a path of zero length, and the error blamed the
    file's path.gamma (a key the user had not touched, in a file that is valid). A path error
    names the --set key that made the path (its own key if that was given), with its value;
    octopod.run's overrides are named as such; a broken path of the file itself still names the
    file; and a key set by --set that a later stage rejects (dynamics.friction) names the --set
    key too."""
    import octopod
    from octopod.errors import InputError
    p = scenario(tmp_path, "")
    rc, _, err, _ = cli(["check", p, "--set", "path.x=3"])
    assert rc == 2
    line = one_error_line(err, "octopod: error: command line, key '--set path.x', value '3': ",
                          "zero length", "make one of them depend on gamma")
    assert str(p) not in line and "path.gamma" in line
    rc, _, err, _ = cli(["run", p, "--out", tmp_path / "o", "--no-plots", "--set", "path.x=3",
                         *FAST])
    assert rc == 2 and not (tmp_path / "o").exists()
    one_error_line(err, "command line, key '--set path.x', value '3': ", "zero length")
    rc, _, err, _ = cli(["check", p, "--set", 'path.x="sqrt(gamma - 5)"'])
    assert rc == 2
    one_error_line(err, "command line, key '--set path.x', value 'sqrt(gamma - 5)': ",
                   "is not a finite real at γ = 0")
    rc, _, err, _ = cli(["check", p, "--set", "path.gamma=[0.0, 1e-300]"])
    assert rc == 2
    one_error_line(err, "command line, key '--set path.gamma', value [0.0, 1e-300]: ",
                   "shorter than the limit")
    with pytest.raises(InputError) as e:
        octopod.run(p, out=tmp_path / "o", plots=False, overrides={"path.x": 3})
    assert str(e.value).startswith("octopod.run, key 'overrides[\"path.x\"]', value '3': ")
    assert not (tmp_path / "o").exists()
    # the file's own path is the file's fault, whatever else --set gave
    bad = scenario(tmp_path, '[path]\nx = "3"\n', "bad.toml")
    rc, _, err, _ = cli(["check", bad, "--set", "gait.stride=0.12"])
    assert rc == 2
    one_error_line(err, f"octopod: error: {bad}, key 'path.gamma', value [0.0, 3.0]: ",
                   "zero length")
    # ... also when --set gave a harmless key of the path (the review: the file's path was
    # blamed on --set surface.f, set to its own default)
    for text, what in (('[path]\nx = "log(gamma)"\ngamma = [0.0, 1.0]\n', "path.x"),
                       ('[path]\nx = "3"\n', "path.gamma")):
        own = scenario(tmp_path, text, "own.toml")
        rc, _, err, _ = cli(["check", own, "--set", 'surface.f="z"'])
        assert rc == 2
        one_error_line(err, f"octopod: error: {own}, key '{what}'")
    rc, _, err, _ = cli(["run", p, "--out", tmp_path / "o", "--no-plots", *FAST, "--set",
                         'dynamics.solver="friction"', "--set", "dynamics.friction=0.01"],
                        timeout=60)
    assert rc == 2
    one_error_line(err, "octopod: error: command line, key '--set dynamics.friction', "
                   "value 0.01: ", "friction cone")


@pytest.mark.parametrize("x, gamma, where, why", [
    # γ^(100γ): its slope is −inf at γ = 0, which the arc-length quadrature never samples, and the
    # error was "cannot find γ(t) at t = 0.0000 s (... error nan m)" on key 'path', no value
    ("gamma**(gamma*100)", "[0.0, 1.0]", "at γ = 0 ", "has the derivative d/dγ = -inf"),
    # overflows inside the range: was "a pole or the root of a negative number"
    ("gamma**(gamma*300)", "[1.0, 3.0]", "at γ = 1.875 ", "overflows beyond the largest float"),
    ("exp(300*gamma)", "[1.0, 3.0]", "at γ = 1.17188 ", "too large for the path's speed"),
    ("log(gamma)", "[0.0, 1.0]", "at γ = 0 ", "is -inf"),
])
def test_a_path_that_is_not_finite_names_the_expression_and_what_to_change(tmp_path, x, gamma,
                                                                           where, why):
    p = scenario(tmp_path, f'[path]\nx = "{x}"\ngamma = {gamma}\n')
    for cmd in (["check", p, *FAST], ["run", p, "--out", tmp_path / "o", "--no-plots", *FAST]):
        rc, _, err, _ = cli(cmd)
        assert rc == 2
        g = where.split("= ")[1].strip()
        one_error_line(err, f"octopod: error: {p}, key 'path.x', value '{x}': ", why, where,
                       "inside path.gamma = [", "change path.x, or narrow path.gamma to leave "
                       f"γ = {g}")
    assert not (tmp_path / "o").exists()


def test_a_path_not_real_over_an_interval_is_told_to_narrow_to_where_it_is(tmp_path):
    """NaN is usually a whole interval, not a point: "narrow path.gamma to leave γ = 0 out" was
    wrong for sqrt(gamma - 0.5) on [0, 1] (the review)."""
    p = scenario(tmp_path, '[path]\ny = "sqrt(gamma - 0.5)"\ngamma = [0.0, 1.0]\n')
    rc, _, err, _ = cli(["check", p, *FAST])
    assert rc == 2
    one_error_line(err, "key 'path.y'", "is not a finite real at γ = 0 ",
                   "narrow path.gamma to where it is a finite real")


def test_a_full_disk_ends_the_run_with_one_line_and_leaves_nothing(tmp_path):
    """Writes fail with EFBIG past 1 MiB (RLIMIT_FSIZE, SIGXFSZ ignored: what a full disk does to
    the writer): exit 2, one line naming the folder, no partial folder, the user's file intact."""
    import resource
    keep = tmp_path / "notes.txt"
    keep.write_text("mine")

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))

    p = subprocess.run([sys.executable, "-m", "octopod", "run", "--no-plots", "--no-report",
                        "--format", "csv", "--out", str(tmp_path / "run")],
                       preexec_fn=limit, capture_output=True, text=True, timeout=600)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot write the output folder" in lines[0], p.stderr
    assert str(tmp_path / "run") in lines[0] and "Traceback" not in p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["notes.txt"]
    assert keep.read_text() == "mine"


def test_check_refuses_static_forces_that_are_not_finite():
    """`octopod check`'s static forces not finite (the dynamics overflowed) are the run's kind of
    error, not an "ok" verdict (found by a new user's trial: a 1e308 kg module passed every check
    as NaN; such a robot file is refused since, see test_model)."""
    from octopod.errors import InputError
    from octopod.pipeline import _finite_forces, make_plan
    from octopod.scenario import robot_for
    sc = load_scenario(None, {"sampling.rate": 5.0})
    plan = make_plan(sc, robot_for(sc))
    x = np.ones((4, 342))
    _finite_forces(plan, 10, plan.t[:4], x)                 # finite: nothing
    x[2, 7] = np.nan
    with pytest.raises(InputError) as e:
        _finite_forces(plan, 10, plan.t[:4], x)
    assert e.value.key == "dynamics.gravity" and "sample 12" in str(e.value)
    assert "not finite" in str(e.value) and "masses and inertias" in str(e.value)


def test_every_ctrl_c_interrupts_but_a_second_sigterm_does_not():
    """The command's handler: Ctrl-C interrupts each time, as Python's own handler (one dropped
    where CPython drops exceptions, a finalizer, must not make the next ones ignored); SIGTERM
    and SIGHUP once, so that a second does not interrupt the cleanup."""
    from octopod import cli
    from octopod.errors import SIGNALS, Interrupted
    with cli._signals_and_warnings():
        for _ in range(2):
            with pytest.raises(Interrupted) as e:
                cli._on_signal(signal.SIGINT, None)
            assert e.value.args == (signal.SIGINT,)
        assert SIGNALS == [signal.SIGINT, signal.SIGINT]
    with cli._signals_and_warnings():
        with pytest.raises(Interrupted):
            cli._on_signal(signal.SIGTERM, None)
        assert cli._on_signal(signal.SIGTERM, None) is None
        assert cli._on_signal(signal.SIGHUP, None) is None
        with pytest.raises(Interrupted):
            cli._on_signal(signal.SIGINT, None)
