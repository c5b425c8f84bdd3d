"""The main process's per-chunk work (issue 12), each fast path against its slow, obvious
reference: the writer's record batch over the blocks (the Arrow C data interface) against a
column-by-column conversion, ActuatorRequirements and Stats (compiled loops, block rows) against
their column-by-column code, bit for bit and whatever the chunking, the histograms, the figure
buffers' selections, the rows taken from the blocks."""

from __future__ import annotations

import gc
import json
import weakref

import numpy as np
import pyarrow as pa
import pytest

from octopod import pipeline as P
from octopod.actuators import ActuatorRequirements, GrowingHistogram, _Mode, _Modes
from octopod.blockrows import RowTaker
from octopod.model import ACTUATORS
from octopod.results import PlotBuffer, Stats, TableWriter, WindowBuffer, _arrays_by_column
from octopod.scenario import load_scenario, robot_for

LIMITS = "tests/data/scen-limits.toml"


def _bytes(batch):
    """The batch's schema and every column's type, nulls and values, as bytes (NaN and -0.0
    as they are)."""
    return (batch.schema.serialize().to_pybytes(),
            [(c.type, c.null_count, c.to_numpy(zero_copy_only=False).tobytes())
             for c in batch.columns])


def _table(rng, n, n_float=9, n_int=3):
    cols = {"t": np.arange(n) * 0.01}
    for i in range(n_float + n_int):
        if i % 4 == 3:
            cols[f"c{i}_contact"] = rng.integers(0, 2, n).astype(np.int8)
        else:
            cols[f"c{i}"] = rng.standard_normal(n)
    cols["c1"][: n // 3] = np.nan                       # NaN and -0.0 are values
    cols["c2"][0] = -0.0
    cols["flag"] = rng.integers(0, 2, n).astype(np.int8)  # int8 data in a float64 field
    cols["c5_contact"] = rng.integers(0, 2, n).astype(float)   # float data in an int8 field
    return cols


@pytest.mark.parametrize("n", [1, 40, 1089])
def test_the_batch_from_blocks_is_the_column_by_column_reference(tmp_path, n):
    rng = np.random.default_rng(n)
    cols = _table(rng, n)
    names = ["t", *rng.permutation(list(cols)[1:])]        # not the blocks' order
    w = TableWriter(tmp_path / "x.parquet", names, "parquet")
    c = P._unpack(P._pack(cols))
    assert len(c.blocks) == 2 and w._plan_of(c.blocks)[1]  # two blocks, casts both ways
    ref = pa.RecordBatch.from_arrays(_arrays_by_column(c, w.schema, n), schema=w.schema)
    got = w._batch_from_blocks(c.blocks, n)
    assert got.schema.equals(w.schema, check_metadata=True)
    assert _bytes(got) == _bytes(ref)
    assert got.serialize().to_pybytes() == ref.serialize().to_pybytes()    # the same layout
    slices = pa.RecordBatch.from_arrays(w._from_blocks(c.blocks, n), schema=w.schema)
    assert _bytes(slices) == _bytes(ref)
    # a block that is not C-contiguous: the slices' route, the same batch
    order, groups = P._pack(cols)
    strided = [(k, np.asfortranarray(b)) for k, b in groups]
    assert not all(b.flags.c_contiguous for _, b in strided) or n == 1
    c2 = P._unpack((order, strided))
    assert _bytes(w._batch_from_blocks(c2.blocks, n)) == _bytes(ref)
    # a block of another dtype (float32 data in float64 fields): the slices' route
    cols32 = dict(cols, c0=cols["c0"].astype(np.float32), c4=cols["c4"].astype(np.float32))
    c3 = P._unpack(P._pack(cols32))
    assert len(c3.blocks) == 3
    ref32 = pa.RecordBatch.from_arrays(_arrays_by_column(c3, w.schema, n), schema=w.schema)
    assert _bytes(w._batch_from_blocks(c3.blocks, n)) == _bytes(ref32)
    w.close()


def test_the_batch_keeps_its_blocks_alive_and_releases_them(tmp_path):
    rng = np.random.default_rng(3)
    cols = _table(rng, 50)
    w = TableWriter(tmp_path / "x.parquet", list(cols), "parquet")
    c = P._unpack(P._pack(cols))
    alive = [weakref.ref(b) for _, b in c.blocks]
    want = {k: np.array(v) for k, v in cols.items()}
    batch = w._batch_from_blocks(c.blocks, 50)
    del c, cols
    gc.collect()
    assert all(r() is not None for r in alive)          # held by the batch
    got = batch.to_pydict()
    assert np.array_equal(np.asarray(got["c1"]), want["c1"], equal_nan=True)
    assert np.array_equal(np.asarray(got["c3_contact"]), want["c3_contact"])
    assert batch.schema.field("flag").type == pa.float64()
    del batch, got
    gc.collect()
    assert all(r() is None for r in alive)              # released by Arrow
    w.close()


@pytest.fixture(scope="module")
def runs():
    """Per scenario (the default; the tests' limits example): the plan and its chunks as the
    main process receives them (Columns), in three chunkings of the same samples."""
    out = {}
    for name in (None, LIMITS):
        sc = load_scenario(name, {"sampling.rate": 20.0})
        robot = robot_for(sc)
        plan = P.make_plan(sc, robot)
        n = len(plan.t)
        res, reac, st, _ = P.compute_chunk(plan, 0, n)
        chunkings = {}
        for cuts in ((0, n), (0, 7, 300, 301, 555, n), tuple(range(0, n, 64)) + (n,)):
            chunkings[cuts] = [(a, P._unpack(P._pack({k: v[a:b] for k, v in res.items()})),
                                st) for a, b in zip(cuts[:-1], cuts[1:])]
        out[name] = (sc, robot, plan, chunkings)
    return out


def _summary(r):
    return json.loads(json.dumps(r.summary()))


@pytest.mark.parametrize("name", [None, LIMITS])
def test_actuator_requirements_is_its_reference_to_the_bit(runs, name):
    sc, robot, plan, chunkings = runs[name]
    for modes in (P.MODE_SUFFIXES[sc.mode], ("_static",), ()):
        for chunks in chunkings.values():
            fast = ActuatorRequirements(sc, robot, plan, modes)
            ref = ActuatorRequirements(sc, robot, plan, modes)
            # without the figures' histograms (a run without figures, check): the same rest
            bare = ActuatorRequirements(sc, robot, plan, modes, histograms=False)
            bare_ref = ActuatorRequirements(sc, robot, plan, modes, histograms=False)
            for start, res, st in chunks:
                fast.add(start, res, st)
                ref._add_reference(start, dict(res), st)
                bare.add(start, res, st)
                bare_ref._add_reference(start, dict(res), st)
            assert json.dumps(fast.summary()) == json.dumps(ref.summary()) == \
                json.dumps(bare.summary()) == json.dumps(bare_ref.summary())
            assert fast.warnings() == ref.warnings() == bare.warnings() == bare_ref.warnings()
            assert fast.rows() == bare.rows()
            with pytest.raises(ValueError, match="histograms=False"):
                bare.figure_painters()
            for a in ACTUATORS:
                for h, g in zip(fast.hist[a], ref.hist[a]):
                    assert np.array_equal(h.counts, g.counts)
                    assert (h.width is None and g.width is None) or \
                        np.array_equal(h.width, g.width)
    if name == LIMITS:
        f = ActuatorRequirements(sc, robot, plan, P.MODE_SUFFIXES[sc.mode]).robot.limits
        assert f.actuators and f.angles                   # the checks ran


def _numbers(obj, path=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _numbers(v, f"{path}.{k}")
    else:
        yield path, obj


@pytest.mark.parametrize("name", [None, LIMITS])
def test_actuator_requirements_gives_the_same_summary_whatever_the_chunking(runs, name):
    """Peaks, their legs, times and companion values, the histograms and the checks' worst and
    first failures: the same whatever the chunking; the sums (RMS, work, energy) to round-off
    (each chunk's sum is added to the run's)."""
    sc, robot, plan, chunkings = runs[name]
    modes = P.MODE_SUFFIXES[sc.mode]
    out = []
    for chunks in chunkings.values():
        r = ActuatorRequirements(sc, robot, plan, modes)
        for start, res, st in chunks:
            r.add(start, res, st)
        out.append((dict(_numbers(_summary(r))), r))
    first, r0 = out[0]
    summed = ("rms_torque_Nm", "positive_work_J", "negative_work_J", "cost_of_transport")
    n_summed = 0
    for other, r in out[1:]:
        assert list(other) == list(first)
        for k, v in first.items():
            if k.rsplit(".", 1)[-1] in summed or "rms_torque." in k:
                if isinstance(v, float):
                    assert other[k] == pytest.approx(v, rel=1e-12, abs=1e-300), k
                    n_summed += 1
                    continue
            assert other[k] == v, k
        for a in ACTUATORS:
            for h, g in zip(r.hist[a], r0.hist[a]):
                assert np.array_equal(h.counts, g.counts) and np.array_equal(h.width, g.width)
    assert n_summed > 100


@pytest.mark.parametrize("modes", [("", "_static"), ("",), ("_static",), ()])
def test_stats_is_its_reference_to_the_bit(runs, modes):
    for name in (None, LIMITS):
        for chunks in runs[name][3].values():
            fast, ref = Stats(modes), Stats(modes)
            for start, res, st in chunks:
                fast.add(res, st)
                ref._add_reference(dict(res), st)
            assert json.dumps(fast.actuators()) == json.dumps(ref.actuators())


def test_the_modes_loop_is_the_reference_with_nan_and_ties():
    """The compiled pass of _Modes against a _Mode per series: the first sample of the largest
    value (ties, a NaN the largest, as np.argmax), the sums in the reference's order."""
    rng = np.random.default_rng(7)
    L, n = 3, 50
    t = np.cumsum(rng.uniform(0.01, 0.02, 2 * n))
    tau = np.round(rng.standard_normal((2, L, 2 * n)), 1)         # ties
    rate = np.round(rng.standard_normal((1, L, 2 * n)), 1)
    tau[1, 2, 30] = np.nan
    tau[0, 1, 3:6] = -0.0
    fast = _Modes((2,), L)
    refs = [_Mode(L) for _ in range(2)]
    views = [fast.series(k) for k in range(2)]
    rows = np.array([0, 1, 2, 0, 1, 2], np.intp)
    for a, b in ((0, 1), (1, 40), (40, 2 * n)):
        fast.add(t[a:b], np.ascontiguousarray(tau[..., a:b].reshape(2 * L, -1)),
                 np.ascontiguousarray(rate[0, :, a:b]), rows)
        for k in range(2):              # (samples × legs, C-contiguous, as _stack gives)
            refs[k].add(t[a:b], np.ascontiguousarray(tau[k, :, a:b].T),
                        np.ascontiguousarray(rate[0, :, a:b].T))
    for v, m in zip(views, refs):
        for x, y in ((v.tau.value, m.tau.value), (v.tau.time, m.tau.time),
                     (v.tau.other, m.tau.other), (v.power.value, m.power.value),
                     (v.power.time, m.power.time), (v.power.other, m.power.other),
                     (v.sumsq, m.sumsq), (v.w_pos, m.w_pos), (v.w_neg, m.w_neg),
                     (v.rms, m.rms)):
            assert np.array_equal(x, y, equal_nan=True) and \
                np.array_equal(np.signbit(x), np.signbit(y))
    assert np.isnan(views[1].sumsq[2]) and views[1].n == 2 * n


def test_the_histogram_is_its_reference_as_it_grows():
    """add (compiled counts, several doublings at once) and add_masked (the points selected
    in the compiled pass) against the reference (one doubling at a time, bincount)."""
    rng = np.random.default_rng(11)
    set_of_leg = np.array([0, 1, 1, 0])
    for phase in (0, 1):
        fast, ref, masked = (GrowingHistogram(2, 16) for _ in range(3))
        for scale in (1e-3, 1e-3, 0.5, 3.0, 3.0, 1e4, 2.0):     # 0 ... 24 doublings
            x = rng.standard_normal((4, 30)) * scale
            y = rng.standard_normal((4, 30)) * scale * 7
            swing = rng.random((4, 30)) < 0.4
            sel = swing == bool(phase)
            which = np.broadcast_to(set_of_leg[:, None], sel.shape)[sel]
            fast.add(which, np.abs(x[sel]), np.abs(y[sel]))
            ref._add_reference(which, np.abs(x[sel]), np.abs(y[sel]))
            masked.add_masked(set_of_leg, swing, phase, x, y)
            for h in (fast, masked):
                assert np.array_equal(h.counts, ref.counts)
                assert np.array_equal(h.width, ref.width)
        assert ref.total > 0 and ref.counts[:, 0, 0].sum() < ref.total
        masked.add_masked(set_of_leg, np.full((4, 5), phase == 0), phase, np.ones((4, 5)),
                          np.ones((4, 5)))
        assert np.array_equal(masked.counts, ref.counts)      # no point of that phase


def test_the_figure_buffers_from_blocks_are_the_column_by_column_reference():
    """PlotBuffer and WindowBuffer fed Columns (blocks kept per chunk, joined every 32 chunks)
    and plain dicts (a column at a time): the same columns, dtypes and order."""
    rng = np.random.default_rng(5)
    n, chunk = 3000, 37                                       # 82 chunks: joined twice
    cols = _table(rng, n)
    cols["t"] = np.arange(n) * 0.01
    t = cols["t"]
    bufs = {kind: (PlotBuffer(n, points=400), WindowBuffer(t, 4.0, 19.5, points=300))
            for kind in ("blocks", "dict")}
    for a in range(0, n, chunk):
        part = {k: v[a:a + chunk] for k, v in cols.items()}
        for kind, (p, w) in bufs.items():
            c = P._unpack(P._pack(part)) if kind == "blocks" else dict(part)
            p.add(a, c)
            w.add(a, c)
    for i in range(2):
        got, ref = bufs["blocks"][i].data(), bufs["dict"][i].data()
        assert list(got) == list(ref) == list(cols)
        for k in ref:
            assert got[k].dtype == ref[k].dtype and np.array_equal(got[k], ref[k],
                                                                   equal_nan=True), k
        assert len(ref["t"]) > 100
    assert WindowBuffer(t, 100.0, 101.0).data() is None


def test_the_rows_taken_are_the_columns():
    rng = np.random.default_rng(2)
    cols = _table(rng, 20)
    c = P._unpack(P._pack(cols))
    for names, dtype in ((["c2", "c0", "c6"], float), (["c3_contact", "c7_contact"], float),
                         (["c0", "c3_contact"], float), (["c3_contact"], np.int8)):
        take = RowTaker(names, dtype)
        want = np.stack([np.asarray(cols[k], dtype) for k in names])
        for src in (c, cols, c):
            got = take(src)
            assert got.dtype == want.dtype and got.flags.c_contiguous
            assert np.array_equal(got, want, equal_nan=True)
        before = cols[names[0]][0]
        got[0, 0] = 100                                       # a new array, not a view
        assert cols[names[0]][0] == before != 100


def test_the_stats_pass_is_numpys_sum_and_max_for_every_length():
    """stats_chunk's Σ τ² is np.sum(τ * τ) to the bit (NumPy's pairwise order: below 8, up to
    128, the halves) and its maxima NumPy's (a NaN wins), whatever the length."""
    from octopod._actkernel import stats_chunk
    rng = np.random.default_rng(13)
    for n in [*range(1, 140), 255, 256, 257, 1089, 2048, 4099, 9000]:
        tau = rng.standard_normal((3, n)) * 10.0 ** rng.uniform(-6, 6, (3, n))
        rate = rng.standard_normal((2, n))
        if n > 5:
            tau[2, n // 2] = np.nan
            rate[1, 3] = np.nan
        rows = np.array([0, 1, 1], np.intp)
        pr, pt, pp, sq = stats_chunk(tau, rate, rows)
        for k in range(3):
            assert np.array_equal(sq[k], np.sum(tau[k] * tau[k]), equal_nan=True), n
            assert np.array_equal(pt[k], np.abs(tau[k]).max(), equal_nan=True)
            assert np.array_equal(pp[k], np.abs(tau[k] * rate[rows[k]]).max(), equal_nan=True)
        assert np.array_equal(pr, np.abs(rate).max(1), equal_nan=True)
