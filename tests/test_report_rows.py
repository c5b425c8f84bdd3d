"""The run's own report from the columns it computed (``report.ReportRows``, issue 12) against
the report built from the run folder's files (``octopod report``'s way): the same page, byte for
byte; the rows kept whatever the chunks' borders and order; the page's JSON block (orjson) the
values ``json.dumps`` writes."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from octopod.cli import main
from octopod.model import load_robot
from octopod.pipeline import result_columns
from octopod.report import (ReportRows, _nanmedian, _payload, _plotlyjs, _union, _wanted,
                            frame_indices, load_run, plot_indices, report_data, write_report)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("report_rows")
    made = {}
    # Parquet at 100 Hz: 4001 samples, several chunks computed by two workers
    made["parquet"] = base / "pq"
    assert main(["run", "--no-plots", "--format", "parquet", "--out", str(made["parquet"])]) == 0
    # CSV, one worker, a static run with its own columns, a rate whose samples end mid-chunk
    made["csv"] = base / "csv"
    assert main(["run", "--no-plots", "--rate", "37", "--jobs", "1", "--set",
                 "dynamics.mode=static", "--out", str(made["csv"])]) == 0
    return made


@pytest.mark.parametrize("kind", ["parquet", "csv"])
def test_the_runs_report_is_the_one_built_from_its_files(runs, kind, tmp_path):
    folder = runs[kind]
    rebuilt = write_report(folder, out=tmp_path / "rebuilt.html")
    written = (folder / "report.html").read_bytes()
    assert len(written) > 3e6
    assert written == rebuilt.read_bytes()


def _table(folder):
    path = next(p for p in (folder / "results.parquet", folder / "results.csv") if p.exists())
    t = pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)
    return path, {k: t.column(k).to_numpy() for k in t.column_names}


def test_rows_kept_whatever_the_chunks_borders_and_order(runs):
    folder = runs["parquet"]
    _, table = _table(folder)
    robot = load_robot(folder / "robot.toml")
    # the table four times over (16 004 samples: every 5th in the plots, every 14th a frame)
    res = {k: np.tile(v, 4) for k, v in table.items()}
    n = len(res["t"])
    res["t"] = np.arange(n) / 100.0
    flags = np.stack([res[f"leg{i}_contact"] for i in range(1, robot.n_legs + 1)], 1)
    change = np.flatnonzero((flags[1:] != flags[:-1]).any(axis=1)) + 1
    assert len(change) > 80
    # borders at gait events (a chunk starting with the change, one ending just before it),
    # random ones, chunks of one sample; the chunks given in a shuffled order
    rng = np.random.default_rng(7)
    borders = np.unique(np.r_[0, change[::3], change[1::3] + 1, rng.integers(1, n, 40),
                              np.arange(100, 106), n])
    chunks = list(zip(borders[:-1], borders[1:]))
    rng.shuffle(chunks)
    names = list(res)
    assert set(names) == set(result_columns("both", robot.n_legs, robot.n_modules))
    got = ReportRows(n, names, robot)
    for a, b in chunks:
        got.add(int(a), {k: v[a:b] for k, v in res.items()})
    rows = np.union1d(frame_indices(n, flags.astype(bool)), plot_indices(n))
    assert 3200 < len(rows) < n / 2
    cols = got.columns(rows)
    assert list(cols) == _wanted(names, robot) and len(cols) > 100
    for k in cols:
        np.testing.assert_array_equal(cols[k], res[k][rows].astype(float), err_msg=k)
        assert cols[k].dtype == np.float64
    first = got.first()
    np.testing.assert_array_equal(first["t"], res["t"])
    np.testing.assert_array_equal(first["leg3_contact"], res["leg3_contact"])
    # fewer rows kept than samples; a row not kept is an error, not a wrong value
    kept = np.concatenate([k for k, _ in got.parts])
    assert len(np.unique(kept)) < n / 2
    with pytest.raises(ValueError, match="not kept"):
        got.columns(np.array([int(np.setdiff1d(np.arange(n), kept)[0])]))


def test_a_chunk_never_given_is_the_tables_one_line_error(runs, tmp_path):
    from octopod.errors import InputError
    folder = runs["csv"]
    path, res = _table(folder)
    robot = load_robot(folder / "robot.toml")
    n = len(res["t"])
    got = ReportRows(n, list(res), robot)
    got.add(0, {k: v[:n // 2] for k, v in res.items()})
    with pytest.raises(InputError, match=r"t is empty or NaN at sample"):
        load_run(folder, got)


def test_the_pages_json_block_holds_the_values_json_dumps_writes(runs):
    data = report_data(load_run(runs["parquet"]))
    text = _payload(data)
    assert "<" not in text
    reference = json.dumps(data, separators=(",", ":"), allow_nan=False)
    assert json.loads(text) == json.loads(reference)
    # the escaped "<" and non-ASCII text read back as written
    odd = {"name": "τ19 </script><!-- ü", "x": [1e-05, 0.1, -0.0, 1e300, 2.5e-300]}
    assert json.loads(_payload(odd)) == odd


def test_plotlyjs_is_plotlys_own_and_the_indices_as_numpys():
    from plotly.offline import get_plotlyjs
    assert _plotlyjs() == get_plotlyjs() and len(_plotlyjs()) > 1e6
    for n in (1, 2, 3, 4000, 4001, 4002, 8002, 8003, 12345):
        for points in (1, 2, 7, 4001):
            stride = max(1, -(-n // points))
            np.testing.assert_array_equal(plot_indices(n, points),
                                          np.unique(np.r_[np.arange(0, n, stride), n - 1]))
    rng = np.random.default_rng(3)
    for n in (1, 5, 1000):
        a, b = rng.integers(0, n, 30), rng.integers(0, n, 7)
        np.testing.assert_array_equal(_union(n, a, b), np.union1d(a, b))
    for a in (rng.normal(size=400), rng.normal(size=401), np.r_[np.nan, 1.0, np.inf, 2.0],
              np.r_[3.0], np.r_[np.nan, 5.0, np.nan], np.r_[1e300, 1e300], rng.integers(0, 3, 50)):
        assert _nanmedian(a) == float(np.nanmedian(a))
    assert np.isnan(_nanmedian(np.r_[np.nan, np.nan]))


def _with_friction(runs, tmp_path, value):
    import re
    import shutil
    folder = tmp_path / "run"
    shutil.copytree(runs["csv"], folder)
    toml = folder / "scenario.toml"
    text, k = re.subn(r"(?m)^friction = .*$", f"friction = {value}", toml.read_text())
    assert k == 1
    toml.write_text(text)
    return folder


@pytest.mark.parametrize("value", ["nan", "inf", "-0.5", '"high"', "true"])
def test_a_hand_edited_friction_is_one_line_naming_it(runs, tmp_path, capsys, value):
    """(review 10: NaN made the friction plot's μ line vanish silently)"""
    folder = _with_friction(runs, tmp_path, value)
    capsys.readouterr()
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenario.toml" in err[0] and "dynamics.friction" in err[0], err
    assert "finite" in err[0]


def test_a_whole_number_friction_beyond_64_bits_is_its_float(runs, tmp_path):
    """(review 10: orjson's integers end at 64 bits, an internal error; TOML allows any)"""
    folder = _with_friction(runs, tmp_path, "99999999999999999999")
    assert main(["report", str(folder)]) == 0
    assert report_data(load_run(folder))["mu"] == 1e20
    page = (folder / "report.html").read_text(encoding="utf-8")
    block = page.split('<script type="application/json" id="octopod-data">')[1]
    assert json.loads(block.split("</script>")[0])["mu"] == 1e20    # (orjson 3.9: 1e20)


def test_the_runs_report_reads_no_results_table(tmp_path, monkeypatch):
    """The run's report is built from the columns it kept (``gathered``), not read back."""
    import octopod.report as report
    from octopod.runner import run
    calls = []
    real = report._read_columns
    monkeypatch.setattr(report, "_read_columns", lambda *a, **k: calls.append(a) or real(*a, **k))
    run(None, out=tmp_path / "r", overrides={"sampling.rate": 5.0}, plots=False, jobs=1)
    assert (tmp_path / "r" / "report.html").stat().st_size > 3e6
    assert calls == []
    write_report(tmp_path / "r", out=tmp_path / "again.html")      # (the check can see a read)
    assert len(calls) == 2
    assert (tmp_path / "again.html").read_bytes() == (tmp_path / "r" / "report.html").read_bytes()
