"""Issue 12: the chunks' way from the workers to the writer — shared slots instead of pickles,
the finiteness check and the writer a block at a time — gives the same columns, the same errors
and the same files as the column-by-column reference, and leaves nothing in /dev/shm."""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from octopod import pipeline as P
from octopod.limits import first_nonfinite, first_nonfinite_blocks
from octopod.results import TableWriter
from octopod.scenario import load_scenario, robot_for

from helpers import wait_gone


def _table(rng, n_float=7, n_int=2, n=33):
    cols = {"t": np.arange(n) * 0.01}
    for i in range(n_float + n_int):
        if i % 4 == 3 and n_int:
            cols[f"c{i}_contact"] = rng.integers(0, 2, n).astype(np.int8)
            n_int -= 1
        else:
            cols[f"c{i}"] = rng.standard_normal(n)
    return cols


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.lists(st.tuples(st.integers(0, 9), st.integers(0, 32),
                                                    st.sampled_from([np.nan, np.inf, -np.inf])),
                                          max_size=4),
       st.booleans())
def test_first_nonfinite_of_blocks_is_the_reference(seed, bad, skip_some):
    """The block check names the same column and sample as first_nonfinite on the columns,
    ties (the same sample in several columns) going to the first column in the table's order."""
    rng = np.random.default_rng(seed)
    cols = _table(rng)
    names = list(cols)
    for c, k, v in bad:
        name = names[c % len(names)]
        if cols[name].dtype.kind == "f":
            cols[name][k] = v
    skip = frozenset(names[1::3]) if skip_some else None
    packed = P._unpack(P._pack(cols))
    ref = first_nonfinite({k: v for k, v in cols.items() if not (skip and k in skip)},
                          cols["t"])
    assert first_nonfinite_blocks(packed, packed.blocks, skip) == ref
    assert (ref is None) == all(np.isfinite(v).all() or (skip and k in skip)
                                for k, v in cols.items())


def test_the_finiteness_error_is_the_same_from_blocks_and_from_columns():
    """_check_finite on a Columns (blocks) raises the message of the column-by-column check."""
    from octopod.errors import InputError
    sc = load_scenario()
    plan = P.make_plan(sc, robot_for(sc))
    res, reac, _, _ = P.compute_chunk(plan, 100, 164)
    res["leg3_tau6"][40] = np.inf
    res["leg2_q2_dd"][40] = np.nan               # the same sample, an earlier column: named
    res["leg1_grf_x"][50] = np.nan
    reac[list(reac)[5]][10] = np.nan             # earlier, but reactions are checked second
    feas = next(k for k in res if P._FEASIBILITY_COLUMN.search(k))
    res[feas][:] = np.nan                        # NaN by definition in swing: not checked
    messages = []
    for r, q in ((res, reac), (P._unpack(P._pack(res)), P._unpack(P._pack(reac)))):
        with pytest.raises(InputError) as e:
            P._check_finite(plan, 100, r, q)
        messages.append(str(e.value))
    assert messages[0] == messages[1]
    assert "column leg2_q2_dd is nan" in messages[0] and "sample 140" in messages[0]


@pytest.mark.parametrize("inline", [False, True])
def test_the_workers_check_their_chunks_finiteness_and_the_error_is_the_same(monkeypatch,
                                                                              inline):
    """With workers, each chunk's finiteness is checked in its worker (the parent's CPU serves
    both: issue 12), on the blocks sent by a slot or pickled, and the error is the in-process
    run's: the same column, value and sample."""
    from octopod.errors import InputError
    sc = load_scenario(None, {"sampling.rate": 100.0})
    plan = P.make_plan(sc, robot_for(sc))
    compute = P.compute_chunk

    def spoiled(plan, start, stop, dynamics=True):
        res, reac, stats, secs = compute(plan, start, stop, dynamics)
        if start == 768:
            res["leg5_tau19_static"][7] = -np.inf
            reac[list(reac)[3]][2] = np.nan          # earlier, but reactions come second
        return res, reac, stats, secs
    monkeypatch.setattr(P, "compute_chunk", spoiled)
    if inline:                                   # no slot fits: every chunk comes back pickled
        monkeypatch.setattr(P, "_slot_bytes", lambda plan, chunk: 1)
    checked = []
    first = P._first_nonfinite
    monkeypatch.setattr(P, "_first_nonfinite", lambda *a: checked.append(1) or first(*a))
    messages = []
    for jobs in (1, 2):
        checked.clear()
        with pytest.raises(InputError) as e:
            for _ in P.run_chunks(plan, jobs=jobs, chunk=256, hold=2):
                pass
        messages.append(str(e.value))
        # in-process every chunk up to the bad one is checked here; with workers none is
        assert len(checked) == (4 if jobs == 1 else 0)
    assert messages[0] == messages[1]
    assert "column leg5_tau19_static is -inf" in messages[0] and "sample 775" in messages[0]


def test_slots_give_back_the_columns_and_refuse_what_does_not_fit():
    rng = np.random.default_rng(1)
    a, b = _table(rng, n=50), _table(rng, 3, 1, n=50)
    slots = P._Slots(2, 12 * 50 * 8 + 16 * P._ALIGN)
    layout = slots.put(1, (a, b))
    slots.free.remove(1)
    ta, tb = slots.take(1, layout)
    assert 1 in slots.free
    for x, y in ((a, ta), (b, tb)):
        assert list(x) == list(y) and len(y.blocks) == 2
        for k in x:
            assert y[k].dtype == x[k].dtype and np.array_equal(x[k], y[k])
            assert any(np.shares_memory(y[k], blk) for _, blk in y.blocks)
    ta["c0"] += 1.0                              # copies: the slot can be reused at once
    assert not np.array_equal(ta["c0"], slots.take(1, layout)[0]["c0"])
    assert slots.put(0, (_table(rng, 30, 0, n=50),)) is None      # too big: sent pickled
    slots.close()


def test_a_lent_slot_is_free_again_only_when_nothing_refers_to_its_columns():
    """take(copy=False): the columns are the slot's memory itself, and the slot goes back to the
    free list only when the last view of it — a NumPy column, an Arrow array or slice made from
    one — is gone, never before."""
    import pyarrow as pa
    rng = np.random.default_rng(2)
    a, b = _table(rng, n=50), _table(rng, 3, 1, n=50)
    slots = P._Slots(2, 12 * 50 * 8 + 16 * P._ALIGN)
    layout = slots.put(1, (a, b))
    slots.free.remove(1)
    ta, tb = slots.take(1, layout, copy=False)
    assert 1 not in slots.free
    whole = np.frombuffer(slots.mem, np.uint8, slots.nbytes, slots.nbytes)
    for x, y in ((a, ta), (b, tb)):
        assert list(x) == list(y) and len(y.blocks) == 2
        for k in x:
            assert np.array_equal(x[k], y[k]) and np.shares_memory(y[k], whole)
    del whole
    arrow = pa.array(ta["c0"]).slice(3, 10)
    expect = a["c0"][3:13].copy()
    del ta, tb, y
    assert 1 not in slots.free                  # the Arrow slice still refers to the slot
    assert np.array_equal(arrow.to_numpy(), expect)
    del arrow
    assert slots.free == [0, 1]
    slots.close()


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_a_run_with_workers_lends_every_chunk_and_writes_what_one_process_does(tmp_path,
                                                                           monkeypatch, fmt):
    """octopod.run with two workers takes every chunk's columns from its slot without a copy
    (none comes back pickled: the writers and collectors let go of them in time), and writes
    the same tables as one process, value for value."""
    import octopod
    lent = []
    take = P._Slots.take

    def spy(self, slot, layout, copy=True):
        lent.append(not copy)
        return take(self, slot, layout, copy)
    monkeypatch.setattr(P._Slots, "take", spy)
    kw = dict(fmt=fmt, plots=False, report=False, overrides={"sampling.rate": 200.0})
    two = octopod.run(None, out=tmp_path / "two", jobs=2, **kw)
    chunks = -(-two.samples // P.chunk_size(two.samples))
    assert chunks >= 8 and lent == [True] * chunks
    octopod.run(None, out=tmp_path / "one", jobs=1, **kw)
    import pyarrow.csv as pacsv
    read = pq.read_table if fmt == "parquet" else pacsv.read_csv
    for name in (f"results.{fmt}", f"reactions.{fmt}"):
        t1, t2 = (read(tmp_path / d / name) for d in ("one", "two"))
        assert t1.column_names == t2.column_names and t1.num_rows == two.samples
        for k in t1.column_names:
            assert np.array_equal(t1[k].to_numpy(), t2[k].to_numpy(), equal_nan=True), k


def test_workers_send_every_chunk_through_the_slots(monkeypatch):
    """In a run with workers each chunk comes back through a shared slot (none pickled), with
    the same columns as computed in one process (test_kernels compares them value by value)."""
    sc = load_scenario()
    plan = P.make_plan(sc, robot_for(sc))
    taken = []
    take = P._Slots.take

    def spy(self, slot, layout, copy=True):
        assert copy                         # a consumer that keeps them all: copies
        taken.append(slot)
        return take(self, slot, layout, copy)
    monkeypatch.setattr(P._Slots, "take", spy)
    chunks = list(P.run_chunks(plan, jobs=2, chunk=512))
    assert len(taken) == len(chunks) == -(-len(plan.t) // 512) and set(taken) == {0, 1, 2, 3}
    one = list(P.run_chunks(plan, jobs=1, chunk=512))[3][2]
    res, reac = chunks[3][2][:2]
    assert list(res) == list(one[0]) and list(reac) == list(one[1])
    for k in res:
        assert np.array_equal(res[k], one[0][k], equal_nan=True), k


def test_chunks_too_big_for_their_slot_come_back_pickled(monkeypatch):
    """A chunk that does not fit its slot is sent through the pipe instead: the same columns."""
    sc = load_scenario()
    plan = P.make_plan(sc, robot_for(sc))
    monkeypatch.setattr(P, "_slot_bytes", lambda plan, chunk: 4096)
    monkeypatch.setattr(P._Slots, "take", lambda *a: pytest.fail("a chunk came through a slot"))
    two = list(P.run_chunks(plan, jobs=2, chunk=512))
    one = list(P.run_chunks(plan, jobs=1, chunk=512))
    assert [c[:2] for c in one] == [c[:2] for c in two]
    for (_, _, a), (_, _, b) in zip(one, two):
        for ta, tb in ((a[0], b[0]), (a[1], b[1])):
            assert list(ta) == list(tb) and len(tb.blocks) <= 2
            for k in ta:
                assert tb[k].dtype == ta[k].dtype and \
                    np.array_equal(ta[k], tb[k], equal_nan=True), k


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_the_writer_writes_the_same_file_from_blocks(tmp_path, fmt):
    rng = np.random.default_rng(2)
    chunks = [_table(rng, n=40) for _ in range(3)]
    for c in chunks:
        c["c5"] = rng.integers(0, 2, 40).astype(np.int8)     # int8 data in a float64 field
    names = ["t", *rng.permutation(list(chunks[0])[1:])]         # not the data's order
    assert names != list(chunks[0]) and "c3_contact" in names
    files = []
    for kind in ("columns", "blocks"):
        w = TableWriter(tmp_path / f"{kind}.{fmt}", names, fmt)
        for c in chunks:
            w.write(dict(c) if kind == "columns" else P._unpack(P._pack(c)))
        w.close()
        files.append((tmp_path / f"{kind}.{fmt}").read_bytes())
    assert files[0] == files[1]
    if fmt == "parquet":
        t = pq.read_table(tmp_path / f"blocks.{fmt}")
        assert t.column_names == names and t.num_rows == 120
        assert np.array_equal(t["c5"].to_numpy(), np.concatenate([c["c5"] for c in chunks]))


def test_a_column_set_after_unpacking_is_what_is_written_and_checked(tmp_path):
    """A Columns whose column is set, added or removed drops its blocks: the writer, the figure
    buffers' selection and the finiteness check then take the columns themselves."""
    rng = np.random.default_rng(5)
    c = P._unpack(P._pack(_table(rng, n=6)))
    assert c.blocks is not None
    c["c1"] = np.array([5.0, np.nan, 7.0, 8.0, 9.0, 10.0])
    assert c.blocks is None
    w = TableWriter(tmp_path / "r.parquet", list(c), "parquet")
    w.write(c)
    w.close()
    assert np.array_equal(pq.read_table(tmp_path / "r.parquet")["c1"].to_numpy(), c["c1"],
                          equal_nan=True)
    plan = P.make_plan(load_scenario(), robot_for(load_scenario()))
    with pytest.raises(Exception, match="column c1 is nan"):
        P._check_finite(plan, 0, c, P._unpack(P._pack({"t": c["t"]})))
    for change in (lambda d: d.update(extra=np.zeros(6)), lambda d: d.pop("c2"),
                   lambda d: d.__delitem__("c2"), lambda d: d.setdefault("new", np.zeros(6))):
        d = P._unpack(P._pack(_table(rng, n=6)))
        change(d)
        assert d.blocks is None
    d = P._unpack(P._pack(_table(rng, n=6)))
    d.setdefault("t", None)                       # an existing key: nothing changes
    assert d.blocks is not None
    assert type(pickle.loads(pickle.dumps(d))) is dict


# --- nothing left in /dev/shm -----------------------------------------------------------------

def _tree(pid):
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                todo += [int(c) for c in Path(f"/proc/{p}/task/{task}/children").read_text()
                         .split()]
        except OSError:
            pass
    return out


def _shm_use(pids):
    """What the processes have open or mapped under /dev/shm with a name, and whether they map
    the slots (shared anonymous memory, "/dev/zero (deleted)" in /proc/<pid>/maps)."""
    named, anon = [], False
    for p in pids:
        try:
            maps = Path(f"/proc/{p}/maps").read_text()
            fds = [os.readlink(f"/proc/{p}/fd/{fd}") for fd in os.listdir(f"/proc/{p}/fd")]
        except OSError:
            continue
        # unlinked already ("(deleted)": the multiprocessing locks' semaphores) cannot leak
        named += [x for x in maps.splitlines() + fds
                  if "/dev/shm/" in x and not x.endswith("(deleted)")]
        anon |= "/dev/zero (deleted)" in maps
    return named, anon


@pytest.mark.parametrize("how", ["SIGINT", "SIGKILL"])
def test_an_interrupted_run_leaves_nothing_in_dev_shm(tmp_path, how):
    """The run's processes never hold a named /dev/shm file (the slots are one anonymous shared
    mapping), so neither Ctrl-C nor a SIGKILL of the main process can leave one behind."""
    before = set(os.listdir("/dev/shm"))
    import octopod
    env = dict(os.environ, PYTHONPATH=str(Path(octopod.__file__).parents[1]))
    p = subprocess.Popen([sys.executable, "-m", "octopod", "run", "--out", str(tmp_path / "o"),
                          "--no-plots", "--no-report", "--jobs", "2", "--set",
                          "sampling.rate=2000"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env,
                         start_new_session=True)
    deadline, seen = time.monotonic() + 60, None
    while time.monotonic() < deadline:
        pids = _tree(p.pid)
        named, anon = _shm_use(pids)
        assert named == [], named
        if len(pids) >= 3 and anon:
            seen = pids
            break
        assert p.poll() is None, p.communicate()
        time.sleep(0.05)
    assert seen, "the run's workers did not start"
    time.sleep(0.5)
    assert _shm_use(_tree(p.pid))[0] == []
    if how == "SIGINT":
        os.killpg(p.pid, signal.SIGINT)         # Ctrl-C reaches the whole process group
    else:
        p.kill()
    p.communicate(timeout=20)
    assert wait_gone(seen, 10)
    ours = {x for x in set(os.listdir("/dev/shm")) - before
            if not x.startswith("sem.mp-")}          # other processes' semaphores may appear
    assert ours == set()


def test_a_lent_slot_stays_lent_while_a_writers_record_batch_refers_to_it(tmp_path):
    """The writer's record batch over a lent chunk's blocks (the Arrow C data interface,
    _blockkernel) keeps the slot out of the free list until the batch is gone: the slot is
    never reused under a batch the writer has not written yet (review of the ninth session)."""
    import gc
    rng = np.random.default_rng(3)
    a = _table(rng, n=50)
    slots = P._Slots(2, 12 * 50 * 8 + 16 * P._ALIGN)
    layout = slots.put(1, (a,))
    slots.free.remove(1)
    (ta,) = slots.take(1, layout, copy=False)
    w = TableWriter(tmp_path / "x.parquet", list(ta), "parquet")
    batch = w._batch_from_blocks(ta.blocks, 50)
    expect = {k: np.array(v) for k, v in a.items()}
    del ta
    gc.collect()
    assert 1 not in slots.free                  # the batch still refers to the slot
    for k, v in expect.items():
        assert np.array_equal(batch.column(k).to_numpy(), v), k
    del batch
    gc.collect()
    assert slots.free == [0, 1]
    w.abort()
    slots.close()


def test_ending_a_pool_closes_its_results_pipe_so_the_exit_cannot_hang():
    """A worker killed while it sent its result left the pool's own thread waiting for the rest
    of the message, and the interpreter's exit joins that thread: a library caller's program
    hung at exit after an error (review 11: 1 run in 5 under load).  ``_end_pool`` closes this
    process's copy of the results pipe's write end once the workers are gone, which gives that
    wait its end of file; the pool's thread then ends."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor
    pool = ProcessPoolExecutor(2, mp_context=mp.get_context("fork"))
    futures = [pool.submit(time.sleep, 30) for _ in range(2)]
    writer = pool._result_queue._writer
    thread = pool._executor_manager_thread
    P._end_pool(pool)
    assert writer.closed
    thread.join(timeout=10)
    assert not thread.is_alive()
    assert all(f.done() for f in futures)
