"""`octopod sweep`'s folder under stress (audit 8, defects 1 and 2): two sweeps into one folder,
a disk that fills while a sweep writes its tables, a kept run or a figure.

A disk that fills is simulated (no tmpfs in CI): the writer is made to raise
``OSError(ENOSPC)``.  The designs run on an in-process Dask cluster (one worker thread in this
process, reachable over TCP), so that a writer patched here is the one the design's run uses.
Designs are short (a 0.6 m path in 8 s at 10 Hz: 81 samples).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from octopod.cli import main
from octopod.errors import InputError
from octopod.sweep import FIGURES_RECORD, LOCK_NAME, run_sweep

from test_sweep import write  # the short base scenario and a sweep file beside it

STRIDES = """name = "strides"
scenario = "base.toml"
[[parameter]]
key = "gait.stride"
values = [0.12, 0.14, 0.16]
"""

HEIGHTS = """name = "heights"
scenario = "base.toml"
[[parameter]]
key = "body.height"
values = [0.16, 0.17]
"""

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
ENOSPC = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def journal(out: Path) -> list:
    return [json.loads(ln) for ln in (out / "journal.jsonl").read_text().splitlines()]


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("octopod: error: "), err
    return lines[0]


@contextlib.contextmanager
def sweep_running(sweep_file: Path, out: Path, until: str, wait_s: float):
    """``octopod sweep sweep_file --out out --workers 1 --no-plots`` in a process of its own
    (its session), given once ``out / until`` exists (the folder claimed, its journal opened);
    killed at the end if it still runs."""
    first = subprocess.Popen([sys.executable, "-m", "octopod", "sweep", str(sweep_file),
                              "--out", str(out), "--workers", "1", "--no-plots"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=ENV, start_new_session=True)
    try:
        deadline = time.monotonic() + wait_s
        while not (out / until).exists():
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.01)
        yield first
    finally:
        if first.poll() is None:
            os.killpg(first.pid, 9)
            first.wait()


# ---------------------------------------------------------------- 1: one sweep per folder

def test_a_second_sweep_into_a_folder_being_written_is_refused_at_once(tmp_path, capsys):
    """Audit 8: a second sweep started a second after the first (during its cluster's start-up)
    wrote the same folder, both exit 0, the journal interleaved.  The first claims the folder
    before its cluster starts; the second is refused, exit 2, one line, and writes nothing."""
    a = write(tmp_path, STRIDES, "a.toml")
    b = write(tmp_path, HEIGHTS, "b.toml")
    out = tmp_path / "out"
    # claimed (its cluster not started yet)
    with sweep_running(a, out, LOCK_NAME, 60) as first:
        t0 = time.monotonic()
        assert main(["sweep", str(b), "--out", str(out), "--workers", "1", "--no-plots"]) == 2
        refused_in = time.monotonic() - t0
        line = _one_line_error(capsys.readouterr().err)
        assert f"{out}, key '--out': another sweep is writing this folder (process " \
               f"{first.pid} on " in line, line
        assert refused_in < 10                       # no cluster started, no design run
        stdout, stderr = first.communicate(timeout=180)
    assert first.returncode == 0, stderr
    assert "3 designs (3 run, 0 from the journal, 0 failed)" in stdout
    # the folder is the first sweep's alone
    assert [r["design"] for r in journal(out)] and \
        all(list(r["design"]) == ["gait.stride"] for r in journal(out))
    assert sorted(r["design"]["gait.stride"] for r in journal(out)) == [0.12, 0.14, 0.16]
    assert (out / "sweep.toml").read_text() == a.read_text()
    assert pq.read_table(out / "sweep.parquet").column("gait.stride").to_pylist() == \
        [0.12, 0.14, 0.16]
    assert not (out / LOCK_NAME).exists()            # released at the end


def test_two_resumes_at_once_the_second_is_refused(cluster, tmp_path):
    """Audit 8: two --resume at once both reran the missing designs.  While one holds the
    folder's lock (taken here as a sweep takes it) a resume is refused, nothing written; a lock
    file left by a killed sweep (no lock held) does not stop the next one."""
    _, client = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    run_sweep(path, out=out, client=client, figures=False)
    lines = (out / "journal.jsonl").read_text().splitlines()
    (out / "journal.jsonl").write_text(lines[0] + "\n")         # as if killed after one design
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, b"4242 elsewhere\n")
        with pytest.raises(InputError) as e:
            run_sweep(path, out=out, client=client, resume=True, figures=False)
        assert e.value.key == "--out" and e.value.file == str(out)
        assert "another sweep is writing this folder (process 4242 on elsewhere)" in str(e.value)
        # nothing changed, not even the lock file
        assert {p.name: p.read_bytes() for p in out.iterdir()} == {
            **before, LOCK_NAME: b"4242 elsewhere\n"}
    finally:
        os.close(fd)                 # the file stays, unlocked: as a SIGKILLed sweep leaves it
    res = run_sweep(path, out=out, client=client, resume=True, figures=False)
    assert (res.ran, res.skipped, res.failed) == (1, 1, 0)
    assert len(journal(out)) == 2 and not (out / LOCK_NAME).exists()


def test_a_sweep_that_cannot_start_leaves_no_folder_and_no_lock(tmp_path, capsys):
    """The claim is taken before the cluster starts; an unreachable scheduler still leaves
    nothing behind (the folder the claim made removed, a folder that was there kept empty)."""
    path = write(tmp_path, HEIGHTS)
    new = tmp_path / "a" / "b" / "new"
    port = _free_port()
    assert main(["sweep", str(path), "--out", str(new), "--scheduler",
                 f"tcp://127.0.0.1:{port}"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["sweep", str(path), "--out", str(empty), "--scheduler",
                 f"tcp://127.0.0.1:{port}"]) == 2
    assert empty.is_dir() and list(empty.iterdir()) == []


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ---------------------------------------------------------------- 2: a full disk

def test_a_full_disk_while_the_table_is_written_is_one_line_exit_2(cluster, tmp_path, capsys,
                                                                   monkeypatch):
    """Audit 8: "internal error: OSError: [Errno 28] ... No space left on device", exit 1, from
    pq.write_table.  Now one line naming sweep.parquet and --out, exit 2; no half-written table
    (its temporary file removed); the journal keeps the designs and --resume writes the table."""
    addr, _ = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    real = pq.write_table

    def full(table, where, *a, **k):
        if str(where).endswith(".sweep.parquet.partial"):
            Path(where).write_bytes(b"PAR1 half")            # what a full disk leaves
            raise ENOSPC
        return real(table, where, *a, **k)
    monkeypatch.setattr(pq, "write_table", full)
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", addr, "--no-plots"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line.startswith(f"octopod: error: {out / 'sweep.parquet'}, key '--out': cannot "
                           "write it (No space left on device)"), line
    assert "--resume" in line
    assert not (out / "sweep.parquet").exists()
    assert not list(out.glob(".*partial")) and not (out / LOCK_NAME).exists()
    assert len(journal(out)) == 2
    monkeypatch.setattr(pq, "write_table", real)
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", addr, "--no-plots",
                 "--resume"]) == 0
    assert "2 designs (0 run, 2 from the journal, 0 failed)" in capsys.readouterr().out
    assert pq.read_table(out / "sweep.parquet").num_rows == 2


@pytest.mark.parametrize("keep", [True, False])
def test_a_design_whose_run_cannot_be_written_stops_the_sweep_and_resume_runs_it(
        cluster, tmp_path, monkeypatch, keep):
    """Audit 8: with --keep-runs a full disk made a design's row "failed" for good (key '--out'
    naming the inner run folder), and --resume never ran it again.  Now the sweep stops, one
    line naming the design's run folder under the sweep's --out (the key to change), the design
    not journaled; after room is made --resume runs it.  Without --keep-runs the temporary run
    folder is named, with TMPDIR."""
    import octopod.runner as runner
    _, client = cluster
    path = write(tmp_path, STRIDES)
    out = tmp_path / "out"
    real = runner.write_json

    def full(p, obj):
        if obj.get("inputs", {}).get("gait", {}).get("stride") == 0.14:
            raise ENOSPC
        return real(p, obj)
    monkeypatch.setattr(runner, "write_json", full)
    with pytest.raises(InputError) as e:
        run_sweep(path, out=out, client=client, keep_runs=keep, figures=False)
    msg = str(e.value)
    if keep:
        assert (e.value.file, e.value.key) == (str(out), "--out")
        h = [h for h in _hashes(path) if h[1] == 0.14][0][0]
        assert msg.startswith(f"{out}, key '--out': the run folder of design 1, runs/{h[:16]} "
                              "(--keep-runs), cannot be written (No space left on device); the "
                              "sweep stopped, that design not counted as failed"), msg
        assert not (out / "runs" / h[:16]).exists()
    else:
        assert e.value.key == "TMPDIR" and "the temporary run folder of design 1 (" in msg
        assert "cannot be written (No space left on device)" in msg
    assert "--resume" in msg and "\n" not in msg
    assert "cannot write the output folder" not in msg          # (the run's own words)
    before = journal(out)
    assert all(r["design"]["gait.stride"] != 0.14 for r in before)
    assert not any(r["error"] for r in before)
    monkeypatch.setattr(runner, "write_json", real)
    res = run_sweep(path, out=out, client=client, keep_runs=keep, resume=True, figures=False)
    assert (res.ran, res.skipped, res.failed) == (3 - len(before), len(before), 0)
    assert sorted(r["design"]["gait.stride"] for r in journal(out)) == [0.12, 0.14, 0.16]
    assert [r["error"] for r in res.rows] == ["", "", ""]
    if keep:        # (a design in flight when the sweep stopped ended meanwhile)
        assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(
            h[:16] for h, _ in _hashes(path))


def _hashes(path):
    from octopod.sweep import design_hash, load_sweep, resolve
    sw = load_sweep(path)
    return [(design_hash(*resolve(sw, d)), d["gait.stride"]) for d in sw.designs]


def test_an_earlier_attempts_figures_never_stay_beside_new_ones(cluster, tmp_path,
                                                                 monkeypatch):
    """Audit 8: figures/ kept 8 of 15 PNGs of a crashed attempt after --resume --no-plots.  A
    sweep removes its own earlier figures when it opens its folder and draws new ones into a
    temporary folder moved into place; a figure that cannot be written is one line naming it
    and --out, with no partial set left; a file of the user's in figures/ is kept."""
    import matplotlib.figure
    _, client = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    first = run_sweep(path, out=out, client=client)
    pngs = sorted(p.name for p in (out / "figures").iterdir() if p.name != FIGURES_RECORD)
    assert len(pngs) >= 10 and sorted(p.name for p in first.figures) == pngs
    assert sorted(_record(out)) == pngs
    (out / "figures" / "notes.txt").write_text("mine")
    lines = (out / "journal.jsonl").read_text().splitlines()
    (out / "journal.jsonl").write_text(lines[0] + "\n")        # a crashed attempt's folder
    res = run_sweep(path, out=out, client=client, resume=True, figures=False)
    assert res.ran == 1 and res.figures == []
    assert [p.name for p in (out / "figures").iterdir()] == ["notes.txt"]
    # drawing fails at the third figure (a full disk)
    real, calls = matplotlib.figure.Figure.savefig, []

    def full(self, fname, *a, **k):
        calls.append(fname)
        if len(calls) == 3:
            Path(fname).write_bytes(b"\x89PNG half")
            raise ENOSPC
        return real(self, fname, *a, **k)
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    with pytest.raises(InputError) as e:
        run_sweep(path, out=out, client=client, resume=True)
    third = Path(calls[2]).name
    assert str(e.value).startswith(f"{out / 'figures' / third}, key '--out': cannot write this "
                                   "figure (No space left on device)"), str(e.value)
    assert [p.name for p in (out / "figures").iterdir()] == ["notes.txt"]
    assert not list(out.glob(".*partial"))
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", real)
    again = run_sweep(path, out=out, client=client, resume=True)
    assert (again.ran, again.skipped) == (0, 2)
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        pngs + ["notes.txt", FIGURES_RECORD])
    assert sorted(p.name for p in again.figures) == pngs
    assert all(p.parent == out / "figures" and p.is_file() for p in again.figures)


def _record(out: Path) -> dict:
    return json.loads((out / "figures" / FIGURES_RECORD).read_text())["figures"]


def _sha(p: Path) -> str:
    import hashlib
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _cut_journal(out: Path) -> str:
    """The journal cut to its first design (as if killed after it); returns what is left."""
    first = (out / "journal.jsonl").read_text().splitlines()[0] + "\n"
    (out / "journal.jsonl").write_text(first)
    return first


# ---------------------------------------------------------------- audit 8b

@pytest.mark.parametrize("plots", [True, False])
def test_a_figures_link_or_file_is_refused_never_followed(cluster, tmp_path, capsys, plots):
    """Audit 8b: figures/ a symbolic link to a user's folder, --resume wrote the PNGs into it
    over the user's file of a figure's name.  Now refused when the folder is checked: one line,
    exit 2, naming it, before any design runs (the journal unchanged); the user's folder and a
    figures that is a file are untouched."""
    addr, client = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    run_sweep(path, out=out, client=client, figures=False)
    left = _cut_journal(out)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "tau19_peak_dynamic_Nm.png").write_text("MY DATA")
    (out / "figures").symlink_to(mine)
    cmd = ["sweep", str(path), "--out", str(out), "--scheduler", addr, "--resume"] + \
        ([] if plots else ["--no-plots"])
    assert main(cmd) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert line == (f"octopod: error: {out / 'figures'}, key '--out': figures is a symbolic "
                    "link: a sweep never writes through it; move it, or choose another --out")
    assert [p.name for p in mine.iterdir()] == ["tau19_peak_dynamic_Nm.png"]
    assert (mine / "tau19_peak_dynamic_Nm.png").read_text() == "MY DATA"
    assert (out / "journal.jsonl").read_text() == left and (out / "figures").is_symlink()
    (out / "figures").unlink()
    (out / "figures").write_text("a file")
    assert main(cmd) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "figures is not a folder: a sweep never writes through it" in line
    assert (out / "figures").read_text() == "a file"
    assert (out / "journal.jsonl").read_text() == left


def test_a_users_file_of_a_figures_name_is_kept_and_refused(cluster, tmp_path, capsys):
    """Audit 8b: --resume --no-plots removed a user's figures/tau19_peak_dynamic_Nm.png (and a
    resume with plots overwrote it).  A sweep removes only the files its record lists with their
    recorded SHA-256; one that draws refuses, before any design runs, to draw over a file of a
    figure's name that is not its own (none recorded, or its content changed)."""
    addr, client = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    run_sweep(path, out=out, client=client, figures=False)
    _cut_journal(out)
    (out / "figures").mkdir()
    user = out / "figures" / "tau19_peak_dynamic_Nm.png"
    user.write_text("MY EDITED FIGURE")
    res = run_sweep(path, out=out, client=client, resume=True, figures=False)
    assert res.ran == 1 and user.read_text() == "MY EDITED FIGURE"
    assert [p.name for p in (out / "figures").iterdir()] == [user.name]
    left = _cut_journal(out)
    cmd = ["sweep", str(path), "--out", str(out), "--scheduler", addr, "--resume"]
    assert main(cmd) == 2
    assert _one_line_error(capsys.readouterr().err) == (
        f"octopod: error: {out}, key '--out': figures/tau19_peak_dynamic_Nm.png is not one this "
        "sweep drew: move it, or choose another --out")
    assert user.read_text() == "MY EDITED FIGURE"
    assert (out / "journal.jsonl").read_text() == left           # no design ran
    # moved away: the sweep draws; then a figure of its own that the user changed is theirs
    user.unlink()
    assert main(cmd) == 0
    capsys.readouterr()
    rec = _record(out)
    assert user.name in rec and rec[user.name] == _sha(user)
    user.write_bytes(user.read_bytes() + b"my note")
    _cut_journal(out)
    assert main(cmd + ["--no-plots"]) == 0                       # kept, not removed
    assert user.read_bytes().endswith(b"my note")
    assert sorted(p.name for p in (out / "figures").iterdir()) == [user.name]
    left = _cut_journal(out)
    assert main(cmd) == 2
    assert "figures/tau19_peak_dynamic_Nm.png is not one this sweep drew" in \
        capsys.readouterr().err
    assert user.read_bytes().endswith(b"my note") and \
        (out / "journal.jsonl").read_text() == left


def test_the_sweeps_own_figures_are_replaced_on_resume(cluster, tmp_path):
    """The figures a sweep drew (its record: each name and SHA-256) are replaced by a resume
    that draws, and removed by one that does not (the record too, and figures/ if empty)."""
    _, client = cluster
    path = write(tmp_path, HEIGHTS)
    out = tmp_path / "out"
    first = run_sweep(path, out=out, client=client)
    rec = _record(out)
    assert sorted(rec) == sorted(p.name for p in first.figures)
    assert all(rec[p.name] == _sha(p) for p in first.figures)
    # as if an earlier drawing: a figure's content and its record changed together
    old = out / "figures" / "tau19_peak_dynamic_Nm.png"
    drawn = old.read_bytes()
    old.write_bytes(b"an older drawing")
    rec[old.name] = _sha(old)
    (out / "figures" / FIGURES_RECORD).write_text(json.dumps({"figures": rec}))
    _cut_journal(out)
    again = run_sweep(path, out=out, client=client, resume=True)
    assert again.ran == 1 and old.read_bytes() == drawn
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        [p.name for p in first.figures] + [FIGURES_RECORD])
    assert _record(out)[old.name] == _sha(old)
    _cut_journal(out)
    run_sweep(path, out=out, client=client, resume=True, figures=False)
    assert not (out / "figures").exists()


def test_a_sweep_that_cannot_start_removes_the_parents_it_made(tmp_path, capsys, monkeypatch):
    """Audit 8b: --out np1/np2/<300 x's> left np1/np2 behind.  A name longer than 255 bytes is
    refused before anything is made (as octopod run's); the parents are made one by one, each
    recorded, so that a folder that cannot be made leaves none of them."""
    path = write(tmp_path, HEIGHTS)
    long = tmp_path / "np1" / "np2" / ("x" * 300)
    assert main(["sweep", str(path), "--out", str(long), "--workers", "1"]) == 2
    assert _one_line_error(capsys.readouterr().err) == (
        f"octopod: error: {long}, key '--out': folder name is longer than 255 bytes")
    assert not (tmp_path / "np1").exists()
    real = os.mkdir

    def full(p, *a, **k):
        if Path(p).name == "last":
            raise ENOSPC
        return real(p, *a, **k)
    monkeypatch.setattr(os, "mkdir", full)
    assert main(["sweep", str(path), "--out", str(tmp_path / "np1" / "np2" / "last"),
                 "--workers", "1"]) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "cannot write the sweep folder (No space left on device)" in line
    assert not (tmp_path / "np1").exists()


@pytest.mark.parametrize("cut", [False, True])
def test_a_full_disk_while_the_journal_is_appended_leaves_no_half_line(tmp_path, monkeypatch,
                                                                       cut):
    """Audit 8b: a full disk left a half-written line in journal.jsonl.  The journal is cut back
    to its size before the append (a line cut by a crash before it kept as it was) and the
    error is the one line naming the journal and --out."""
    from octopod.sweep import _append, _Journal
    j = _Journal(tmp_path / "journal.jsonl")
    j.append({"design_hash": "a" * 64, "design": {"x": 1}, "error": ""})
    if cut:
        with open(j.path, "ab") as f:
            f.write(b'{"design_hash": "b')                    # a crash's cut line
    before = j.path.read_bytes()
    ino, real = os.stat(j.path).st_ino, os.write

    def half(fd, data):
        if os.fstat(fd).st_ino != ino:
            return real(fd, data)
        real(fd, bytes(data[:len(data) // 2]))
        raise ENOSPC
    monkeypatch.setattr(os, "write", half)
    with pytest.raises(InputError) as e:
        _append(j, {"design_hash": "c" * 64, "design": {"x": 3}, "error": ""})
    monkeypatch.setattr(os, "write", real)
    assert (e.value.file, e.value.key) == (str(j.path), "--out")
    assert "cannot write it (No space left on device)" in str(e.value) and "\n" not in str(e.value)
    assert j.path.read_bytes() == before
    _append(j, {"design_hash": "d" * 64, "design": {"x": 4}, "error": ""})
    assert sorted(j.read()) == ["a" * 64, "d" * 64]
