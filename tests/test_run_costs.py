"""The run's fixed costs (issue 12): chunks sized by the run's length, columns handed on as
contiguous rows, and the results writer on a thread of its own."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from octopod.pipeline import CHUNK, MAX_CHUNK, chunk_size, compute_chunk, make_plan, sample_rows
from octopod.results import TableWriter
from octopod.scenario import load_scenario, robot_for


@pytest.mark.parametrize("shape", [(1000,), (1000, 8), (700, 2, 6), (1000, 342, 2), (3, 300),
                                   (0, 342, 2), (257, 300)])
def test_sample_rows_is_the_columns_of_the_array(shape):
    a = np.random.default_rng(1).normal(size=shape)
    rows = sample_rows(a)
    assert rows.flags.c_contiguous and rows.shape == shape[1:] + shape[:1]
    # the obvious reference: column by column
    ref = np.moveaxis(a, 0, -1)
    for idx in np.ndindex(*shape[1:]):
        np.testing.assert_array_equal(rows[idx], ref[idx])
    assert sample_rows(a.astype(np.int8)).dtype == np.int8


def test_chunk_size_depends_on_the_run_only_within_its_bounds():
    from octopod.pipeline import MIN_CHUNKS
    # (no worker count among its arguments: test_results_do_not_depend_on_the_number_of_workers)
    assert chunk_size(40000) == MAX_CHUNK
    assert chunk_size(100) == CHUNK
    for n in (1, 3000, 10000, 40001, 10 ** 6):
        c = chunk_size(n)
        assert CHUNK <= c <= MAX_CHUNK
        if n >= MIN_CHUNKS * CHUNK:                 # enough samples: ≥ 8 chunks (4 a worker)
            assert -(-n // c) >= min(MIN_CHUNKS, -(-n // MAX_CHUNK))


def test_results_do_not_depend_on_the_number_of_workers(tmp_path):
    """The same bytes of results.csv and the same summary (but the timings) with one worker
    and with two (review: the chunk size followed --jobs, and with it the warm starts of the
    needed friction and the summary's sums)."""
    import json
    import octopod
    out = {}
    for jobs in (1, 2):
        d = tmp_path / f"j{jobs}"
        octopod.run(None, out=d, fmt="csv", plots=False, report=False, jobs=jobs,
                    overrides={"sampling.rate": 60.0})   # 2401 samples: 601 a chunk before
        out[jobs] = d
    assert (out[1] / "results.csv").read_bytes() == (out[2] / "results.csv").read_bytes()
    assert (out[1] / "reactions.csv").read_bytes() == (out[2] / "reactions.csv").read_bytes()
    drop = ("stage_seconds", "stage_seconds_note", "wall_seconds", "jobs", "seconds")
    s1, s2 = (json.loads((out[j] / "summary.json").read_text()) for j in (1, 2))
    s1, s2 = ({k: v for k, v in s.items() if not any(x in k for x in drop)} for s in (s1, s2))
    assert s1 == s2


def test_chunk_columns_are_contiguous_rows_and_the_same_for_any_chunking():
    sc = load_scenario(None, {"sampling.rate": 50.0})
    plan = make_plan(sc, robot_for(sc))
    res, reac, _, _ = compute_chunk(plan, 0, 300)
    assert all(np.asarray(v).flags.c_contiguous for v in {**res, **reac}.values())
    a, ra, _, _ = compute_chunk(plan, 100, 200)
    for k, v in a.items():
        if "friction_use" in k or "mu_required" in k:
            continue              # the needed friction is solved to a tolerance, warm-started
        np.testing.assert_array_equal(v, res[k][100:200], err_msg=k)
    for k, v in ra.items():
        np.testing.assert_array_equal(v, reac[k][100:200], err_msg=k)


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_writer_thread_writes_every_row_in_order(tmp_path, fmt):
    cols = ["t", "a", "leg1_contact"]
    w = TableWriter(tmp_path / f"x.{fmt}", cols, fmt)
    w.ROW_GROUP = 250
    parts = []
    for s in range(0, 1000, 100):
        part = {"t": np.arange(s, s + 100, dtype=float), "a": np.sin(np.arange(s, s + 100)),
                "leg1_contact": (np.arange(s, s + 100) % 3 == 0).astype(np.int8)}
        parts.append(part)
        w.write(part)
    w.flush()                                        # (the run's: flush, then close)
    w.close()
    assert w.seconds > 0
    if fmt == "parquet":
        table = pq.read_table(tmp_path / "x.parquet")
        got = {c: table[c].to_numpy() for c in cols}
    else:
        import pyarrow.csv as pacsv
        table = pacsv.read_csv(tmp_path / "x.csv")
        got = {c: table[c].to_numpy() for c in cols}
    for c in cols:
        np.testing.assert_array_equal(got[c], np.concatenate([p[c] for p in parts]))


def test_writer_thread_error_is_raised_in_the_caller(tmp_path):
    w = TableWriter(tmp_path / "x.parquet", ["t"], "parquet")
    w.ROW_GROUP = 10

    def full_disk(table):
        raise OSError(28, "No space left on device")
    w._w.write_table = full_disk
    w.write({"t": np.arange(20.0)})                  # handed to the thread
    with pytest.raises(OSError, match="No space"):
        w.write({"t": np.arange(20.0)})              # the next call finds the failure
    with pytest.raises(OSError, match="No space"):
        w2 = TableWriter(tmp_path / "y.parquet", ["t"], "parquet")
        w2._w.write_table = full_disk
        w2.write({"t": np.arange(5.0)})
        w2.close()                                   # or close does
    w.abort()
    w2.abort()


def test_a_failed_run_stops_its_writer_threads_and_leaves_nothing(tmp_path, monkeypatch):
    """An error in the middle of a run (here a collector's): the writers' threads end, their
    files are closed, the partial folder is removed, the error arrives as raised."""
    import threading
    import octopod
    from octopod import runner

    class Boom(Exception):
        pass

    orig = runner.collectors

    def failing(*a, **k):
        class Bad:
            def add(self, *a):
                raise Boom("collector")

            def summary(self):
                return {}
        return orig(*a, **k) + [Bad()]

    monkeypatch.setattr(runner, "collectors", failing)
    before = set(threading.enumerate())             # (other tests' writers may still be idle)
    with pytest.raises(Boom):
        octopod.run(None, out=tmp_path / "run", plots=False, report=False, jobs=1,
                    overrides={"sampling.rate": 5.0})
    assert not any(t.name.startswith("octopod-writer") and t.is_alive()
                   for t in set(threading.enumerate()) - before)
    assert list(tmp_path.iterdir()) == []


def test_parquet_columns_are_required_fields_with_every_value(tmp_path):
    """Every column's field is required (no definition levels to encode, issue 12): the file
    says so, and NaN and ±inf (the feasibility columns' swing and no-support values) are
    written as values, not as nulls."""
    w = TableWriter(tmp_path / "x.parquet", ["t", "a", "leg1_contact"], "parquet")
    a = np.array([0.5, np.nan, np.inf, -np.inf, -0.0])
    w.write({"t": np.arange(5.0), "a": a, "leg1_contact": np.array([1, 0, 1, 1, 0], np.int8)})
    w.close()
    table = pq.read_table(tmp_path / "x.parquet")
    assert [f.nullable for f in table.schema] == [False] * 3
    assert pq.ParquetFile(tmp_path / "x.parquet").schema.column(1).max_definition_level == 0
    assert table["a"].null_count == 0
    got = table["a"].to_numpy()
    assert np.array_equal(got, a, equal_nan=True) and np.signbit(got[4])
    assert table["leg1_contact"].type == "int8"


@pytest.mark.parametrize("jobs", [1, 2])
def test_started_is_called_once_while_the_first_chunks_are_computed(jobs, monkeypatch):
    """run_chunks' ``started`` (the runner opens its writers there, issue 12): called once,
    after the first chunks are handed to the workers and before the first is waited for;
    an error there ends the workers and arrives as raised."""
    import multiprocessing as mp

    from octopod import pipeline as P
    sc = load_scenario(None, overrides={"sampling.rate": 20.0})
    plan = make_plan(sc, robot_for(sc))
    events = []
    submit = P.ProcessPoolExecutor.submit

    def spy(self, *a, **k):
        events.append("submit")
        return submit(self, *a, **k)
    monkeypatch.setattr(P.ProcessPoolExecutor, "submit", spy)
    chunks = P.run_chunks(plan, jobs=jobs, chunk=100, started=lambda: events.append("started"))
    for _ in chunks:
        events.append("chunk")
    n_chunks = -(-len(plan.t) // 100)
    assert events.count("started") == 1 and events.count("chunk") == n_chunks
    first = events.index("started")
    # (with workers: the four chunks of the first window in flight, the fifth handed over as
    # the first is taken)
    assert events[:first] == (["submit"] * 4 if jobs == 2 else [])
    assert events[first + 1:first + 3] == (["submit", "chunk"] if jobs == 2 else ["chunk"] * 2)

    class Boom(Exception):
        pass

    def fail():
        raise Boom("set-up")
    import time
    before = {p.pid for p in mp.active_children()}     # (other tests' may still be ending)
    with pytest.raises(Boom):
        list(P.run_chunks(plan, jobs=jobs, chunk=100, started=fail))
    # the workers this call started, killed and gone (within a bound: a loaded machine reaps
    # them late; the first fresh-clone CI of the ninth session saw one still listed)
    deadline = time.monotonic() + 20
    while [p for p in mp.active_children() if p.pid not in before] and \
            time.monotonic() < deadline:
        time.sleep(0.05)
    assert [p for p in mp.active_children() if p.pid not in before] == []
