"""Confusing messages a user's trial found (session 10): a second sweep into a folder another
sweep is still writing told to use --resume, a killed sweep's lock file replaced without a word,
two spellings of one --out refused as two values, ``--rate nan --rate nan`` refused as a repeat,
and NaN cells of ``results.csv`` read back as nulls."""

from __future__ import annotations

import fcntl
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from octopod.cli import main
from octopod.sweep import LOCK_NAME

from test_sweep import write  # the short base scenario (81 samples) and a sweep file beside it
from test_sweep_trust import sweep_running  # a sweep in a process of its own
from test_trust9 import _one_line_error, _snapshot  # one line of error; a folder's files

HEIGHTS = """name = "heights"
scenario = "base.toml"
[[parameter]]
key = "body.height"
values = [0.16, 0.17]
"""
STRIDES = """name = "strides"
scenario = "base.toml"
[[parameter]]
key = "gait.stride"
values = [0.10, 0.11, 0.12, 0.13, 0.14, 0.15, 0.16, 0.17]
"""
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}




# ---------------------------------------------------------------- 1: a sweep still running

@pytest.mark.parametrize("text", [b"4242 elsewhere\n", f"1 {socket.gethostname()}\n".encode()])
def test_a_sweep_into_a_folder_another_sweep_holds_is_told_to_wait_not_to_resume(
        tmp_path, capsys, text):
    """Trust 10: a second ``octopod sweep`` into the --out of one still running (its journal
    already there) was told "continue it with --resume", which it cannot while the first holds
    the folder's lock.  It is told another sweep is writing there (its process and host), to
    wait for it or choose another --out; exit 2, one line, nothing changed.  Once the lock is
    released (the first sweep ended), the same command is told to use --resume."""
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    out.mkdir()
    (out / "journal.jsonl").write_text("")
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, text)
        before = _snapshot(out)
        argv = ["sweep", str(path), "--out", str(out), "--workers", "1", "--no-plots"]
        assert main(argv) == 2
        line = _one_line_error(capsys.readouterr().err)
        pid, host = text.decode().split()
        assert line == (f"octopod: error: {out}, key '--out': another sweep is writing this "
                        f"folder (process {pid} on {host}): wait for it to end (then continue "
                        "it with --resume if needed), or choose another --out; nothing in it "
                        "was changed"), line
        assert _snapshot(out) == before
        # --resume too: told to wait
        assert main([*argv, "--resume"]) == 2
        assert "another sweep is writing this folder" in _one_line_error(capsys.readouterr().err)
        assert _snapshot(out) == before
    finally:
        os.close(fd)            # the lock released, its file left: as a killed sweep leaves it
    assert main(argv) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == (f"octopod: error: {out}, key '--out': this folder holds an earlier sweep's "
                    "journal: continue it with --resume, or choose another --out"), line
    assert sorted(p.name for p in out.iterdir()) == ["journal.jsonl"]


def test_a_second_sweep_while_the_first_runs_its_designs_is_told_to_wait(tmp_path, capsys):
    """The same with two real sweeps: the second started while the first runs its designs (its
    journal opened), on the command line."""
    a = write(tmp_path, STRIDES, "a.toml")
    out = tmp_path / "out"
    # its cluster started, the folder opened
    with sweep_running(a, out, "journal.jsonl", 120) as first:
        assert main(["sweep", str(a), "--out", str(out), "--workers", "1", "--no-plots"]) == 2
        still_running = first.poll() is None
        line = _one_line_error(capsys.readouterr().err)
        stdout, stderr = first.communicate(timeout=300)
    assert still_running, "the first sweep ended before the second was tried: no test"
    assert f"another sweep is writing this folder (process {first.pid} on " in line, line
    assert "--resume, or choose" not in line
    assert first.returncode == 0, stderr
    assert "8 designs (8 run, 0 from the journal, 0 failed)" in stdout


# ---------------------------------------------------------------- 2: a lock no process holds

def test_a_lock_file_no_process_holds_is_replaced_and_said_so(cluster, tmp_path, capsys):
    """Trust 10: a lock file whose text looks live ("1 <this host>": pid 1 is always alive) but
    on which no process holds a lock was taken over without a word.  The flock is the truth (a
    killed sweep's lock is released by the kernel, and its pid may be reused): it is taken over,
    and the sweep says so on stderr (one note line naming the file, the process and host)."""
    address, _ = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--scheduler", address, "--no-plots"]
    assert main(argv) == 0
    first = capsys.readouterr()
    assert "octopod: note:" not in first.err
    host = socket.gethostname()
    (out / LOCK_NAME).write_text(f"1 {host}\n")             # no flock on it
    assert main([*argv, "--resume"]) == 0
    out_err = capsys.readouterr()
    assert "2 designs (0 run, 2 from the journal, 0 failed)" in out_err.out
    notes = [ln for ln in out_err.err.splitlines() if ln.startswith("octopod: note:")]
    assert notes == [f"octopod: note: {out / LOCK_NAME}: replaced a lock file left by a sweep "
                     f"that no longer runs (it names process 1 on {host}, but no process holds "
                     "its lock, which a running sweep always does)"], out_err.err
    assert not (out / LOCK_NAME).exists()                    # this sweep's own, removed


# ---------------------------------------------------------------- 3: two spellings of --out

@pytest.mark.parametrize("second", ["r/", "./r", "r//", "./r/"])
@pytest.mark.parametrize("command", [["run", "missing.toml"],
                                     ["system", "missing.toml", "--time", "1"],
                                     ["sweep", "missing.toml"]])
def test_two_spellings_of_one_out_are_one_value(tmp_path, monkeypatch, capsys, command,
                                                second):
    """Trust 10: ``--out r --out r/`` was refused as two different values.  Paths are compared
    as the command uses them (``pathlib.Path``: a trailing or doubled slash and ``./`` do not
    change the folder; symbolic links and ``..`` are not resolved): the command goes on to its
    real error, here the missing file."""
    monkeypatch.chdir(tmp_path)
    assert main([*command, "--out", "r", "--out", second]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "given twice" not in line and "missing.toml" in line, line
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("first,second", [("r", "s"), ("r", "r/.."), ("r", "/r"), ("", "r")])
def test_two_different_outs_are_still_refused(tmp_path, monkeypatch, capsys, first, second):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "missing.toml", "--out", first, "--out", second]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == (f"octopod: error: command line, key '--out', value {second!r}: given twice "
                    f"with different values ({first!r}, then {second!r}): give it once"), line


def test_a_run_with_two_spellings_of_its_out_writes_that_folder(tmp_path, monkeypatch, capsys):
    write(tmp_path, HEIGHTS)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "base.toml", "--out", "r", "--out", "./r/", "--no-plots",
                 "--no-report", "--jobs", "1"]) == 0
    assert (tmp_path / "r" / "results.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.toml", "r", "sweep.toml"]


# ---------------------------------------------------------------- 4: NaN given twice

@pytest.mark.parametrize("argv,option", [
    (["run", "--rate", "nan"], "--rate"),
    (["check", "SCEN", "--rate", "nan"], "--rate"),
    (["check", "SCEN", "--rate=-nan"], "--rate"),
    (["system", "SCEN", "--out", "x.npz", "--time", "nan"], "--time"),
    (["run", "--jobs", "0"], "--jobs"),
    (["check", "SCEN", "--jobs", "-3"], "--jobs"),
    (["sweep", "--workers", "0"], "--workers"),
    (["run", "--rate", "inf"], "--rate"),
])
def test_an_invalid_number_given_twice_is_its_own_error(tmp_path, monkeypatch, capsys, argv,
                                                        option):
    """Trust 10: ``--rate nan --rate nan`` was refused as a repeat with different values (NaN !=
    NaN).  The same invalid value twice gives the value's own error, exactly as once."""
    (tmp_path / "s.toml").write_text("")
    monkeypatch.chdir(tmp_path)
    argv = ["s.toml" if a == "SCEN" else a for a in argv]
    assert main(argv) == 2
    once = _one_line_error(capsys.readouterr().err)
    again = argv[-1:] if argv[-1].startswith("--") else argv[-2:]
    assert main([*argv, *again]) == 2
    twice = _one_line_error(capsys.readouterr().err)
    assert twice == once and "given twice" not in once and f"'{option}'" in once, (once, twice)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_nan_then_a_number_is_still_a_repeat(capsys):
    assert main(["run", "--rate", "nan", "--rate", "20"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == ("octopod: error: command line, key '--rate', value 20.0: given twice with "
                    "different values (nan, then 20.0): give it once"), line


# ---------------------------------------------------------------- 5: NaN cells of results.csv

def _same(a, b, where=""):
    """a and b equal, NaN equal to NaN, through dicts, lists and arrays: the first difference."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, set(a) ^ set(b))
        for k in a:
            _same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape and a.dtype == b.dtype, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), where
    elif isinstance(a, float) and isinstance(b, float) and np.isnan(a):
        assert np.isnan(b), where
    else:
        assert a == b, (where, a, b)


def test_a_csv_run_reads_back_as_the_parquet_run(tmp_path):
    """Trust 10: ``pyarrow.csv``'s default null values include ``nan``, so the NaN friction-use
    cells of ``results.csv`` (a foot in its swing) read back as nulls where ``results.parquet``
    has NaN.  octopod's own reader of a run (``octopod report``: report.load_run) reads a CSV
    run exactly as the Parquet run of the same scenario: its columns, its report data and its
    page (but for the file named).  The README's way to read one back (nulls kept apart from
    NaN by ``null_values=[]``) gives the Parquet values."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    from octopod.report import load_run, render, report_data
    from octopod.runner import run
    write(tmp_path, HEIGHTS)
    for fmt in ("csv", "parquet"):
        run(tmp_path / "base.toml", out=tmp_path / fmt, fmt=fmt, plots=False, jobs=1,
            report=False)
    csv_path = tmp_path / "csv" / "results.csv"
    use = [ln.split(",") for ln in csv_path.read_text().splitlines()]
    col = [h.strip('"') for h in use[0]].index("leg1_friction_use")
    assert {r[col] for r in use[1:]} >= {"nan"}               # how NaN is written: nan
    default = pacsv.read_csv(csv_path)
    assert default["leg1_friction_use"].null_count > 0        # the defect's cause, in pyarrow
    parquet = pq.read_table(tmp_path / "parquet" / "results.parquet")
    assert parquet["leg1_friction_use"].null_count == 0
    kept = pacsv.read_csv(csv_path, convert_options=pacsv.ConvertOptions(null_values=[]))
    assert kept["leg1_friction_use"].null_count == 0
    for name in parquet.column_names:
        if parquet[name].type.id == kept[name].type.id or name.endswith("_contact"):
            _same(kept[name].to_numpy(), parquet[name].to_numpy().astype(
                kept[name].to_numpy().dtype), name)
    c, p = load_run(tmp_path / "csv"), load_run(tmp_path / "parquet")
    assert np.isnan(c.columns["leg1_friction_use"]).sum() > 0
    _same(c.columns, p.columns, "columns")
    dc, dp = report_data(c), report_data(p)
    _same(dc, dp, "report_data")
    pc, pp = render(c, dc), render(p, dp)
    assert pc.replace("from results.csv", "from results.parquet") == pp


# ---------------------------------------------------------------- 6: a hostile user's command lines

@pytest.mark.parametrize("argv", [["run", "--rate", "-1e3"], ["run", "--rate", "-inf"],
                                  ["run", "--rate", "-nan"], ["check", "s.toml", "--rate", "-1."],
                                  ["system", "s.toml", "--out", "x.npz", "--time", "-1e-3"],
                                  ["check", "s.toml", "--jobs", "-1"],
                                  ["sweep", "--workers", "-2"]])
def test_a_negative_number_is_the_value_of_its_option(tmp_path, monkeypatch, capsys, argv):
    """Trust 10: ``--rate -1e3`` (or ``-inf``, ``-nan``, ``-1.``) was argparse's usage block and
    "argument --rate: expected one argument": a negative number that argparse does not take for
    one is the option's value, and its own error is given, as with ``--rate=-1e3``."""
    (tmp_path / "s.toml").write_text("")
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    spaced = _one_line_error(capsys.readouterr().err)
    assert main([*argv[:-2], f"{argv[-2]}={argv[-1]}"]) == 2
    joined = _one_line_error(capsys.readouterr().err)
    assert spaced == joined and f"key '{argv[-2]}'" in spaced and "expected one" not in spaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


@pytest.mark.parametrize("argv,words", [
    (["run", "--format", "xml"], "argument --format: invalid choice: 'xml'"),
    (["check"], "the following arguments are required: scenario; see 'octopod check --help'"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["run", "--bogus"], "unrecognized arguments: --bogus"),
    (["run", "--jobs", "1.5"], "argument --jobs: invalid int value: '1.5'"),
    (["run", "--out", "-x"], "argument --out: expected one argument (a value that starts with "
                             "'-' is written with '=': --out=-x); see 'octopod run --help'"),
    (["run", "--rate"], "argument --rate: expected one argument; see 'octopod run --help'"),
    # (the "value" is the next option: no hint to write --out=--no-plots, review 10b)
    (["run", "--out", "--no-plots"], "argument --out: expected one argument; see 'octopod run "
                                     "--help'"),
    (["check", "a.toml", "--rate", "--jobs", "2"], "argument --rate: expected one argument; see "
                                                   "'octopod check --help'"),
    (["run", "--out", "--out=x"], "argument --out: expected one argument; see"),
    ([], "the following arguments are required: command")])
def test_a_usage_error_is_one_line_and_status_2(capsys, argv, words):
    """Trust 10: argparse's errors were its usage block (up to 4 lines) and a second line, and
    ``main`` raised SystemExit: now one line ``octopod: error: command line: ...`` naming the
    help to read, and main returns 2 (``--help`` returns 0)."""
    assert main(argv) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line.startswith("octopod: error: command line: ") and words in line, line
    assert main(["run", "--help"]) == 0
    assert "--rate RATE" in capsys.readouterr().out


def test_workers_beyond_the_cores_or_beside_a_scheduler_are_refused(tmp_path, capsys):
    """Trust 10: ``octopod sweep --workers 1000000`` started local worker processes for minutes
    (2 GB, deaf to SIGTERM: killed by hand after 10 min); ``--workers`` with ``--scheduler``
    was silently unused.  Both refused at once, exit 2, one line, nothing made."""
    path = write(tmp_path, HEIGHTS)
    cores = os.cpu_count() or 1
    out = tmp_path / "out"
    for n in (cores + 1, 10 ** 6, 10 ** 30):
        t0 = time.monotonic()
        assert main(["sweep", str(path), "--out", str(out), "--workers", str(n)]) == 2
        assert time.monotonic() - t0 < 10
        line = _one_line_error(capsys.readouterr().err)
        assert line == (f"octopod: error: command line, key '--workers', value {n}: must be a "
                        f"whole number within 1 ... {cores} (the cores of this machine, one "
                        "local worker process each; more workers: a Dask cluster's "
                        "--scheduler)"), line
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--scheduler",
                 "tcp://127.0.0.1:1"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == ("octopod: error: command line, key '--workers', value 1: sets the workers "
                    "of a local cluster, but the designs run on --scheduler's cluster, with its "
                    "own workers: give one of them"), line
    assert not out.exists()


@pytest.mark.parametrize("command", [["run", "s.toml"], ["sweep"],
                                     ["system", "s.toml", "--time", "0"]])
@pytest.mark.parametrize("out", ["a\nb", "runs/x\ty", "a\x1b[2Jb", "a\x7f"])
def test_a_control_character_in_out_is_refused(tmp_path, monkeypatch, capsys, command, out):
    """Trust 10: ``--out $'a\\nb'`` made a folder of that name, its path printed over two
    lines.  A control character in --out is refused, exit 2, one line, nothing made (as in a
    scenario's name)."""
    write(tmp_path, HEIGHTS)
    (tmp_path / "s.toml").write_text((tmp_path / "base.toml").read_text())
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main([*command, "--out", out]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == (f"octopod: error: command line, key '--out', value {out!r}: contains a "
                    "control character (a newline, a tab ...): give a path without one"), line
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_init_and_system_never_write_into_a_pipe_or_a_device(tmp_path):
    """Trust 10: ``octopod init FIFO --force`` hung (opened a named pipe for writing, waiting
    for a reader); ``octopod system --out FIFO --force`` replaced the pipe with a file, and would
    a device (``/dev/null`` as root).  Both refused at once, the pipe left as it was."""
    import stat
    write(tmp_path, HEIGHTS)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for argv, words in ((["init", str(fifo), "--force"], "init writes a plain file"),
                        (["system", str(tmp_path / "base.toml"), "--time", "1", "--out",
                          str(fifo), "--force"], "key '--out': is not a regular file"),
                        (["init", "/dev/null", "--force"], "is not a regular file")):
        p = subprocess.run([sys.executable, "-m", "octopod", *argv], capture_output=True,
                           text=True, env=ENV, timeout=60)
        assert p.returncode == 2 and words in _one_line_error(p.stderr), p.stderr
        assert "(a device, pipe or socket)" in p.stderr
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode)


def test_init_and_system_say_a_missing_folder_and_a_folder_is_not_forced(tmp_path, monkeypatch,
                                                                          capsys):
    """Trust 10: "cannot write (No such file or directory)" for a file in a folder that does not
    exist (now: which folder, and to make it); ``system --out .`` was told to use --force, which
    then refused it as a folder (now: a folder, give a file name)."""
    write(tmp_path, HEIGHTS)
    monkeypatch.chdir(tmp_path)
    assert main(["init", "no/such/x.toml"]) == 2
    assert _one_line_error(capsys.readouterr().err) == (
        "octopod: error: no/such/x.toml: cannot write: its folder no/such does not exist (make "
        "it, or give another path)")
    assert main(["system", "base.toml", "--time", "1", "--out", "none/x.npz"]) == 2
    assert _one_line_error(capsys.readouterr().err) == (
        "octopod: error: none/x.npz, key '--out': cannot write: its folder none does not exist "
        "(make it, or give another path)")
    for force in ([], ["--force"]):
        assert main(["system", "base.toml", "--time", "1", "--out", ".", *force]) == 2
        assert _one_line_error(capsys.readouterr().err) == (
            "octopod: error: ., key '--out': is a folder, not a file: give a file name, e.g. "
            "system.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.toml", "sweep.toml"]


def test_init_force_over_a_full_disk_keeps_the_old_file(tmp_path, monkeypatch, capsys):
    """``octopod init FILE --force`` wrote FILE in place: a disk that filled half-way left half a
    scenario where the user's file was.  It is written beside and renamed; on a full disk the
    old file stays, byte for byte, its permissions kept on success."""
    import errno
    target = tmp_path / "mine.toml"
    target.write_text("# my scenario\n")
    target.chmod(0o600)
    real = Path.write_text

    def full(self, text, *a, **k):
        real(self, text[:100], *a, **k)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
    monkeypatch.setattr(Path, "write_text", full)
    assert main(["init", str(target), "--force"]) == 2
    assert _one_line_error(capsys.readouterr().err) == (
        f"octopod: error: {target}: cannot write (No space left on device): make room, or "
        "give another path")
    assert target.read_text() == "# my scenario\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]
    monkeypatch.setattr(Path, "write_text", real)
    assert main(["init", str(target), "--force"]) == 0
    assert 'name = "mine"' in target.read_text() and target.stat().st_mode & 0o777 == 0o600


def test_unrecognized_arguments_name_the_commands_help(capsys):
    """Trust 10: ``octopod report DIR --out x`` was told to see ``octopod --help`` (which does
    not list report's options): the command's own help is named."""
    assert main(["report", "somewhere", "--out", "x"]) == 2
    assert _one_line_error(capsys.readouterr().err) == (
        "octopod: error: command line: unrecognized arguments: --out x; see 'octopod report "
        "--help'")


def test_a_scheduler_that_cannot_be_there_is_refused_at_once(tmp_path, capsys):
    """Trust 10: ``--scheduler tcp://127.0.0.1:99999`` (no such port), ``tcp://nohost.invalid:1``
    (no such host) were each Dask's "Timed out trying to connect ... after 20 s", 20 s later;
    ``inproc://x`` was "something answered there".  Each is one line within seconds, saying what
    is wrong; no folder made.  (A port where nothing listens is tried again until the timeout,
    as Dask does: the test below.)"""
    path = write(tmp_path, HEIGHTS)
    for address, words in (              # (a port where nothing listens: the test below)
            ("tcp://127.0.0.1:99999", "port 99999 is not within 1 ... 65535: check the address"),
            ("tcp://127.0.0.1:0", "port 0 is not within 1 ... 65535"),
            ("tcp://nohost.invalid:8786", "no such host nohost.invalid ("),
            ("inproc://x", "an in-process address names no scheduler another process can "
                           "reach: give tcp://HOST:PORT")):
        out = tmp_path / "never"
        t0 = time.monotonic()
        assert main(["sweep", str(path), "--out", str(out), "--scheduler", address]) == 2
        line = _one_line_error(capsys.readouterr().err)
        assert line.startswith(f"octopod: error: command line, key '--scheduler', value "
                               f"{address!r}: ") and words in line, line
        assert time.monotonic() - t0 < 10 and not out.exists()


def test_a_refused_port_is_tried_again_until_the_timeout_then_one_line():
    """Review 10b: the probe refused a scheduler still starting, which Dask's own connect waits
    for; a port where nothing listens is now tried again until the timeout, as Dask does, then
    one line naming it."""
    from octopod.errors import InputError
    from octopod.sweep import connect
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    free = s.getsockname()[1]
    s.close()                                   # a port where nothing listens
    t0 = time.monotonic()
    with pytest.raises(InputError, match=rf"nothing listens at 127.0.0.1:{free} \(connection "
                                         r"refused for 1.5 s\): start the scheduler there"):
        connect(f"tcp://127.0.0.1:{free}", timeout=1.5)
    assert 1.4 < time.monotonic() - t0 < 6


def test_a_port_that_starts_listening_meanwhile_is_connected():
    """Review 10b: ``dask scheduler --port P & octopod sweep --scheduler tcp://...:P`` worked
    before the probe (Dask waits for the port): the probe waits too."""
    import threading
    from octopod.errors import InputError
    from octopod.sweep import _probe
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]

    def listen_later():
        time.sleep(0.8)
        s.listen(1)
    th = threading.Thread(target=listen_later)
    th.start()
    t0 = time.monotonic()
    try:
        _probe("127.0.0.1", port, 5.0, lambda why: InputError(why))   # no error
    finally:
        th.join()
        s.close()
    assert 0.7 < time.monotonic() - t0 < 4


@pytest.mark.parametrize("argv", [["check", "base.toml"],
                                  ["run", "base.toml", "--out", "r", "--no-plots", "--jobs", "1"],
                                  ["system", "base.toml", "--time", "1", "--out", "x.npz"]])
def test_a_standard_output_that_cannot_be_written_is_one_line(tmp_path, argv):
    """Trust 10: ``octopod check ... > /dev/full`` (a full disk behind the redirection) was an
    internal error, exit 1, after the work was done.  It is one line, exit 2, saying the lines
    are lost and the files complete (the run folder, the system file are there)."""
    import octopod
    write(tmp_path, HEIGHTS)
    env = {**ENV, "PYTHONPATH": str(Path(octopod.__file__).resolve().parents[1])}
    with open("/dev/full", "w") as full:
        p = subprocess.run([sys.executable, "-m", "octopod", *argv], stdout=full,
                           stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
                           timeout=120)
    errors = [ln for ln in p.stderr.splitlines() if not ln.startswith("octopod: warning: ")]
    assert p.returncode == 2 and errors == [
        "octopod: error: cannot write to standard output (No space left on device): its lines "
        "are lost, though the command completed (any files it writes are complete); make room, "
        "or redirect it elsewhere"], p.stderr
    if argv[0] == "run":
        assert (tmp_path / "r" / "results.csv").is_file()
    if argv[0] == "system":
        assert (tmp_path / "x.npz").is_file()


def test_a_path_too_long_for_the_system_is_one_line(tmp_path, monkeypatch, capsys):
    """Trust 10: a name over 255 bytes (init, system) or a path over 4096 (sweep) was an
    internal error (OSError: File name too long), exit 1."""
    path = write(tmp_path, HEIGHTS)
    monkeypatch.chdir(tmp_path)
    name, deep = "b" * 300, "a/" * 2100
    for argv, file in ((["init", f"{name}.toml"], f"{name}.toml"),
                       (["init", f"{deep}x.toml"], f"{deep}x.toml"),
                       (["system", "base.toml", "--time", "1", "--out", f"{name}.npz"],
                        f"{name}.npz")):
        assert main(argv) == 2
        line = _one_line_error(capsys.readouterr().err)
        assert line.startswith(f"octopod: error: {Path(file)}") and line.endswith(
            "cannot use this path (File name too long (a name of at most 255 bytes, a path of "
            "at most 4095)): give another"), line[-200:]
    assert main(["sweep", str(path), "--out", deep, "--workers", "1"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line.endswith("key '--out': cannot use this folder (File name too long): choose "
                         "another --out"), line[-200:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.toml", "sweep.toml"]


@pytest.mark.parametrize("rate,setting,words", [
    ("nan", "nan", "key '--set sampling.rate', value nan: not a finite number"),
    ("20", '"20"', "key '--set sampling.rate', value '20': expected a number, got str"),
    ("20", "true", "key '--set sampling.rate', value True: expected a number, got bool")])
def test_rate_and_set_rate_conflict_only_as_two_numbers(tmp_path, monkeypatch, capsys, rate,
                                                        setting, words):
    """Trust 10: ``--rate nan --set sampling.rate=nan`` was "conflicts with ... (two sampling
    rates)", and ``--rate 20 --set sampling.rate='"20"'`` "conflicts with --set
    sampling.rate=20": the value's own error is given (two different numbers still conflict)."""
    write(tmp_path, HEIGHTS)
    monkeypatch.chdir(tmp_path)
    assert main(["check", "base.toml", "--rate", rate, "--set", f"sampling.rate={setting}"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == f"octopod: error: command line, {words}", line
    assert main(["check", "base.toml", "--rate", "20", "--set", "sampling.rate=21"]) == 2
    assert "conflicts with --set sampling.rate=21 (two sampling rates)" in \
        _one_line_error(capsys.readouterr().err)


def test_resume_into_a_folder_with_no_journal_says_every_design_ran(cluster, tmp_path, capsys):
    """Trust 10: ``--resume`` with a mistyped --out silently ran the whole sweep anew into a new
    folder; it still does (a script may always pass --resume), and says so in a note."""
    address, _ = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "typo"
    argv = ["sweep", str(path), "--out", str(out), "--scheduler", address, "--no-plots"]
    assert main([*argv, "--resume"]) == 0
    got = capsys.readouterr()
    assert "2 designs (2 run, 0 from the journal, 0 failed)" in got.out
    assert [ln for ln in got.err.splitlines() if ln.startswith("octopod: note:")] == [
        f"octopod: note: {out}: --resume found no journal there (no earlier sweep in it): "
        "every design ran"], got.err
    assert main([*argv, "--resume"]) == 0
    got = capsys.readouterr()
    assert "(0 run, 2 from the journal" in got.out and "octopod: note:" not in got.err


def test_a_folder_named_in_another_encoding(cluster, tmp_path, capsysbinary):
    """Trust 10: a sweep into a folder whose name is not UTF-8 (``--out $'\\xfb'``) ran every
    design, then failed writing its table: an internal error (pyarrow encodes paths as UTF-8).
    The table is written through a file Python opens, the folder printed as its bytes (as ls
    prints it; under a strict UTF-8 locale it was a UnicodeEncodeError); a run (``octopod
    run``, a sweep's ``--keep-runs``), whose tables are pyarrow's, refuses such a folder at
    once, one line naming it, nothing made."""
    import pyarrow.parquet as pq
    address, _ = cluster
    path = write(tmp_path, HEIGHTS)
    odd = os.fsdecode(bytes(tmp_path) + b"/\xfb")
    argv = ["sweep", str(path), "--out", odd, "--scheduler", address]
    assert main(argv) == 0
    got = capsysbinary.readouterr()
    assert b"\xfb: 2 designs (2 run, 0 from the journal, 0 failed)" in got.out, got  # its bytes
    with open(Path(odd) / "sweep.parquet", "rb") as f:
        assert pq.read_table(f).num_rows == 2
    assert (Path(odd) / "sweep.csv").is_file() and (Path(odd) / "figures").is_dir()
    shown = os.fsencode(odd).decode("utf-8", "backslashreplace")
    for argv in ([*argv[:3], odd + "2", *argv[4:], "--keep-runs"],
                 ["run", str(tmp_path / "base.toml"), "--out", odd + "/run"]):
        assert main(argv) == 2
        line = _one_line_error(capsysbinary.readouterr().err.decode())
        assert line == (f"octopod: error: {argv[3] if argv[0] == 'run' else odd + '2'}"
                        .replace(odd, shown) + ", key '--out': is not a UTF-8 path (a folder "
                        "named in another encoding): the results tables' writer takes only "
                        "UTF-8 paths; give another --out"), line
    assert not os.path.lexists(odd + "2") and not os.path.lexists(odd + "/run")


def test_a_file_named_in_another_encoding_is_printed_as_its_bytes(tmp_path):
    """Trust 10: under a strict UTF-8 standard output (a desktop's en_US.UTF-8 locale),
    ``octopod init $'\\xf7.toml'`` wrote the file, then printed its name: an internal error,
    UnicodeEncodeError, exit 1.  The name is printed as its bytes, exit 0."""
    import octopod
    env = {**ENV, "PYTHONIOENCODING": "utf-8:strict",
           "PYTHONPATH": str(Path(octopod.__file__).resolve().parents[1])}
    p = subprocess.run([sys.executable, "-m", "octopod", "init", os.fsdecode(b"\xf7.toml")],
                       capture_output=True, env=env, cwd=tmp_path, timeout=60)
    assert p.returncode == 0 and p.stdout.startswith(b"wrote \xf7.toml: "), p
    assert (tmp_path / os.fsdecode(b"\xf7.toml")).is_file()


@pytest.mark.parametrize("change", ["edit", "remove"])
def test_the_sweep_files_copy_is_the_file_that_ran(cluster, tmp_path, change):
    """Trust 10: the sweep file was copied into the folder once the cluster had started,
    seconds after it was read: edited meanwhile, the folder's ``sweep.toml`` was not the sweep
    that ran; removed, the sweep stopped with "cannot write the sweep folder (No such file or
    directory)".  The copy is the file as it was read."""
    from octopod.sweep import run_sweep
    _, client = cluster
    path = write(tmp_path, HEIGHTS)
    read = path.read_bytes()

    def meanwhile(text, done=False):
        if text.startswith("validating") and path.exists():
            path.write_text("# edited\n") if change == "edit" else path.unlink()
    res = run_sweep(path, out=tmp_path / "out", client=client, figures=False,
                    progress=meanwhile)
    assert (res.ran, res.failed) == (2, 0)
    assert (tmp_path / "out" / "sweep.toml").read_bytes() == read


@pytest.mark.parametrize("target", ["a folder", "nothing"])
def test_a_sweep_out_that_is_a_link_is_called_a_link(tmp_path, capsys, target):
    """Trust 10: ``octopod sweep --out LINK`` (to a folder) was told "exists and is not a
    folder"; it is told it is a symbolic link, which a sweep never writes through."""
    path = write(tmp_path, HEIGHTS)
    (tmp_path / "real").mkdir()
    link = tmp_path / "link"
    link.symlink_to(tmp_path / ("real" if target == "a folder" else "nowhere"))
    assert main(["sweep", str(path), "--out", str(link), "--workers", "1"]) == 2
    assert _one_line_error(capsys.readouterr().err) == (
        f"octopod: error: {link}, key '--out': is a symbolic link: a sweep writes only into a "
        "folder of its own, never through a link; give the folder's own path, or another --out")
    assert list((tmp_path / "real").iterdir()) == [] and link.is_symlink()


@pytest.mark.parametrize("name,words", [
    ("", "value '': is empty: give a file name, e.g. my-scenario.toml (or leave FILE out for "
         "scenario.toml)"),
    ("a\nb.toml", "value 'a\\nb.toml': contains a control character (a newline, a tab ...): "
                  "give a name without one")])
def test_init_refuses_an_empty_name_or_a_control_character(tmp_path, monkeypatch, capsys, name,
                                                           words):
    """Trust 10: ``octopod init ""`` was told "." is a folder; ``init $'a\\nb.toml'`` made that
    file and printed its name over two lines."""
    monkeypatch.chdir(tmp_path)
    assert main(["init", name]) == 2
    assert _one_line_error(capsys.readouterr().err) == \
        f"octopod: error: command line, key 'FILE', {words}"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("line", ["[]", '{"x": 1}', "7", '{"design_hash": 3}'])
def test_a_journal_line_of_another_shape_is_a_design_to_run_again(cluster, tmp_path, capsys,
                                                                  line):
    """Trust 10: a journal line that is JSON but not a sweep's record (edited by hand: a list,
    a record without its hash, metrics that are not a table) was an internal error (TypeError,
    ValueError) on --resume.  It is skipped as a line cut by a crash is: that design runs
    again."""
    import json
    address, _ = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--scheduler", address, "--no-plots"]
    assert main(argv) == 0
    lines = (out / "journal.jsonl").read_text().splitlines()
    bad = json.loads(lines[0])
    bad["metrics"] = "edited"
    (out / "journal.jsonl").write_text("\n".join([json.dumps(bad), lines[1], line]) + "\n")
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 0
    assert "2 designs (1 run, 1 from the journal, 0 failed)" in capsys.readouterr().out


def test_init_force_keeps_a_hard_linked_file_one_file_and_its_owner(tmp_path, capsys):
    """Review 10b: ``init --force`` wrote beside the file and renamed it, which split a hard link
    (the other name kept the old text) and gave the file to whoever ran init.  A hard-linked
    file is rewritten in place; a replaced file keeps its owner and mode."""
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text("old\n")
    os.link(a, b)
    assert main(["init", str(a), "--force"]) == 0
    assert a.read_text() == b.read_text() != "old\n" and os.stat(a).st_ino == os.stat(b).st_ino
    c = tmp_path / "c.toml"
    c.write_text("old\n")
    os.chmod(c, 0o640)
    if os.geteuid() == 0:
        os.chown(c, 65534, 65534)
    assert main(["init", str(c), "--force"]) == 0
    st = os.stat(c)
    assert c.read_text().startswith("#") or "name = " in c.read_text()
    assert oct(st.st_mode & 0o777) == oct(0o640)
    if os.geteuid() == 0:
        assert (st.st_uid, st.st_gid) == (65534, 65534)
    assert not list(tmp_path.glob(".octopod-*"))


def test_an_edited_metric_is_one_line_and_a_parameters_name_not_taken(cluster, tmp_path, capsys):
    """Review 10b: a journal record whose number was edited into text was an internal error
    (ArrowTypeError) on --resume, and a metric named as a parameter replaced the design's value
    in the table.  Text among numbers is one line naming the journal, exit 2; a parameter's
    name among the metrics is not taken."""
    import json
    import pyarrow.parquet as pq
    address, _ = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--scheduler", address, "--no-plots"]
    assert main(argv) == 0
    table = pq.read_table(out / "sweep.parquet").to_pydict()
    lines = (out / "journal.jsonl").read_text().splitlines()
    rec = json.loads(lines[0])
    metric = next(k for k, v in rec["metrics"].items() if isinstance(v, float))
    param = next(c for c in table if c not in rec["metrics"] and c not in (
        "design", "wall_s", "error", "design_hash", "feasible"))
    rec["metrics"][param] = 1234.5
    (out / "journal.jsonl").write_text("\n".join([json.dumps(rec), *lines[1:]]) + "\n")
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 0
    again = pq.read_table(out / "sweep.parquet").to_pydict()
    assert again[param] == table[param] and 1234.5 not in again[param]
    rec["metrics"][metric] = "abc"
    (out / "journal.jsonl").write_text("\n".join([json.dumps(rec), *lines[1:]]) + "\n")
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "journal.jsonl" in line and "edited by hand" in line, line


def test_a_non_utf8_folder_is_refused_by_the_library_too(tmp_path):
    """Review 10b: the UTF-8 check was the command line's only: ``octopod.run(out=...)`` and
    ``run_sweep(keep_runs=True, out=...)`` into a folder named in another encoding failed at
    the first table (every kept design journaled as failed).  Both refuse it at once, one
    InputError naming --out, nothing made."""
    import octopod
    from octopod.errors import InputError
    from octopod.sweep import run_sweep
    write(tmp_path, HEIGHTS)
    odd = os.fsdecode(bytes(tmp_path) + b"/\xfb")
    with pytest.raises(InputError, match="is not a UTF-8 path") as e:
        octopod.run(tmp_path / "base.toml", out=odd, plots=False, report=False, jobs=1)
    assert e.value.key == "--out"
    with pytest.raises(InputError, match="is not a UTF-8 path"):
        run_sweep(tmp_path / "sweep.toml", out=odd, keep_runs=True)
    assert not os.path.lexists(odd)
