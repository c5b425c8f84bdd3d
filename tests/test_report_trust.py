"""``octopod report`` on run folders edited by hand, and the report's own output errors (audit 8):
a column the page reads missing, a results table cut, reordered or with a bad t, a summary.json of
another shape than a run writes (deep, by the key path), a full disk while report.html is written
during a run, the stability margins of a gravity-0 run, and a folder holding both results files.
No browser here: the exit status, the message, and the data given to the page."""

from __future__ import annotations

import copy
import errno
import json
import os
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

import octopod
from octopod import report as report_module
from octopod.cli import main
from octopod.errors import InputError
from octopod.report import (SUMMARY, Array, Table, load_run, report_data, shape_error,
                            write_report)
from octopod.results import RUN_MARKER


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Runs of the default scenario at 5 Hz (201 samples): CSV, Parquet, gravity 0; and a
    static-only run at 2 Hz."""
    root = tmp_path_factory.mktemp("trust")
    out = {}
    for name, extra in {"csv": [], "parquet": ["--format", "parquet"],
                        "g0": ["--set", "dynamics.gravity=0"]}.items():
        out[name] = root / name
        assert main(["run", "--rate", "5", "--no-plots", *extra, "--out", str(out[name])]) == 0
    out["static"] = root / "static"
    assert main(["run", "--rate", "2", "--no-plots", "--set", "dynamics.mode=static",
                 "--out", str(out["static"])]) == 0
    return out


def copy_run(src, tmp_path, name="run"):
    d = tmp_path / name
    shutil.copytree(src, d)
    return d


def results_file(d):
    return d / "results.parquet" if (d / "results.parquet").is_file() else d / "results.csv"


def read_table(path):
    return pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)


def write_table(table, path):
    if path.suffix == ".parquet":
        pq.write_table(table, path)
    else:
        pacsv.write_csv(table, path)


def one_line_error(d, capsys):
    """``octopod report d``: exit 2, one line on stderr (returned), the old report untouched,
    no temporary file left."""
    old = (d / "report.html").read_bytes()
    assert main(["report", str(d)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and "internal error" not in err, err
    assert (d / "report.html").read_bytes() == old
    assert not [p for p in d.iterdir() if p.name.endswith(".partial")]
    return lines[0]


# --- 5: every column the page reads --------------------------------------------------------------
@pytest.mark.parametrize("fmt", ["csv", "parquet"])
@pytest.mark.parametrize("drop", [["leg3_q6"], ["leg5_q19"], ["m2_psi"], ["leg7_foot_y"],
                                  ["leg1_tau19_static"], ["leg4_tau6"], ["mu_required"],
                                  ["leg3_q6", "leg5_q19", "m1_z"]])
def test_a_column_the_page_reads_missing_is_one_line_naming_it(runs, tmp_path, capsys, fmt,
                                                                drop):
    """(audit 8: one angle column removed was 'internal error: KeyError: leg3_q6', exit 1)"""
    d = copy_run(runs[fmt], tmp_path)
    res = results_file(d)
    write_table(read_table(res).drop(drop), res)
    line = one_line_error(d, capsys)
    assert line.startswith(f"octopod: error: {res}: not a run's results table (no column")
    if len(drop) == 1:
        assert f"(no column {drop[0]}); run the scenario again to rebuild the folder" in line
    else:                       # every one named, in the order of the table a run writes
        assert "(no columns m1_z, leg3_q6, leg5_q19); run the scenario again" in line


def test_the_columns_required_are_the_ones_the_run_of_its_mode_writes(runs, tmp_path):
    """A static run has no dynamic torques (its report is built: by the run itself, and again);
    an older run without a feasibility table needs no feasibility columns."""
    names = pacsv.read_csv(runs["static"] / "results.csv").column_names
    assert "leg1_tau2" not in names and "leg1_tau2_static" in names
    assert (runs["static"] / "report.html").is_file()
    assert write_report(runs["static"]) == runs["static"] / "report.html"
    d = copy_run(runs["csv"], tmp_path)
    s = json.loads((d / "summary.json").read_text())
    del s["feasibility"]
    (d / "summary.json").write_text(json.dumps(s))
    res = d / "results.csv"
    table = read_table(res)
    feas = [c for c in table.column_names
            if "stability_margin" in c or "friction_use" in c or c.startswith(("mu_req", "zmp"))]
    assert len(feas) > 10
    write_table(table.drop(feas), res)
    write_report(d)
    html = (d / "report.html").read_text(encoding="utf-8")
    assert "not checked by this run" in html
    # the same table with a feasibility table in summary.json: its columns are required
    s["feasibility"] = json.loads((runs["csv"] / "summary.json").read_text())["feasibility"]
    (d / "summary.json").write_text(json.dumps(s))
    with pytest.raises(InputError, match=r"no columns leg1_friction_use, .* \(\d+ in all\)"):
        load_run(d)


# --- 6a: the rows of the results table -----------------------------------------------------------
@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_a_cut_or_reordered_table_is_one_line(runs, tmp_path, capsys, fmt):
    """(audit 8: 100 of 801 rows made a page saying '801 samples, 40 s' with 5 s of frames;
    rotated rows made the slider show t = 20 s at 2 s)"""
    d = copy_run(runs[fmt], tmp_path)
    res = results_file(d)
    table = read_table(res)
    n = table.num_rows
    assert n == 201
    write_table(table.slice(0, 100), res)
    line = one_line_error(d, capsys)
    assert f"{res}: not a run's results table (100 rows, but summary.json says the run wrote " \
           "201 samples)" in line
    write_table(table.take(pa.array(list(range(40, n)) + list(range(40)))), res)
    line = one_line_error(d, capsys)
    assert f"{res}: not a run's results table (t is not increasing: 0 s at sample 161 after " \
           "40 s)" in line
    t = table["t"].to_numpy().copy()
    t[50] = t[49]                                   # a repeated time: not strictly increasing
    write_table(table.set_column(0, "t", pa.array(t)), res)
    assert "t is not increasing: 9.8 s at sample 50 after 9.8 s" in one_line_error(d, capsys)
    # the header's duration and rate are summary.json's: they must be the table's
    write_table(table, res)
    s = json.loads((d / "summary.json").read_text())
    (d / "summary.json").write_text(json.dumps({**s, "duration_s": -5}))
    assert "(t ends at 40 s, but summary.json says the run lasted -5 s)" in \
        one_line_error(d, capsys)
    (d / "summary.json").write_text(json.dumps({**s, "rate_hz": 20}))
    assert "(t steps by 0.2 s, but summary.json says the run sampled at 20 Hz)" in \
        one_line_error(d, capsys)
    (d / "summary.json").write_text(json.dumps(s))
    assert main(["report", str(d)]) == 0


def edit_cell(path, column, row, value):
    """The CSV ``path`` with the cell of ``column`` at sample ``row`` set to the text ``value``."""
    lines = path.read_text().split("\n")
    header = [h.strip('"') for h in lines[0].split(",")]
    cells = lines[row + 1].split(",")
    cells[header.index(column)] = value
    lines[row + 1] = ",".join(cells)
    path.write_text("\n".join(lines))


@pytest.mark.parametrize("column, value, says", [
    ("t", "nan", "t is empty or NaN at sample 100"),
    ("t", "", "t is empty or NaN at sample 100"),
    ("t", "inf", "t is inf at sample 100"),
    ("leg1_contact", "7", "leg1_contact is 7 at sample 100 (t = 20 s), not 0 or 1"),
    ("leg2_contact", "", "leg2_contact is empty or NaN at sample 100 (t = 20 s), not 0 or 1"),
    ("leg1_q6", "nan", "leg1_q6 is empty or NaN at sample 100 (t = 20 s): a run writes a finite"),
    ("leg3_foot_z", "", "leg3_foot_z is empty or NaN at sample 100 (t = 20 s)"),
    ("m1_x", "inf", "m1_x is inf at sample 100 (t = 20 s)"),
])
def test_a_bad_cell_the_page_reads_is_one_line(runs, tmp_path, capsys, column, value, says):
    """(audit 8: t NaN or empty accepted; a contact flag 7 drawn as stance)"""
    d = copy_run(runs["csv"], tmp_path)
    edit_cell(d / "results.csv", column, 100, value)
    # sample 100 is a row the page reads (a plot point: every sample of a short run)
    line = one_line_error(d, capsys)
    assert f"{d / 'results.csv'}: not a run's results table ({says}" in line


def test_a_feasibility_column_may_be_nan(runs, tmp_path):
    """The feasibility columns are NaN in swing or where a check does not apply: not an error."""
    d = copy_run(runs["csv"], tmp_path)
    edit_cell(d / "results.csv", "stability_margin", 100, "nan")
    run = load_run(d)
    assert np.isnan(run.columns["stability_margin"][run.at(100)])


# --- 6b: summary.json against the shape a run writes ----------------------------------------------
def set_path(s, path, value):
    d = s
    for k in path[:-1]:
        d = d[k]
    if value is KeyError:
        del d[path[-1]]
    else:
        d[path[-1]] = value


@pytest.mark.parametrize("path, value, says", [
    (["feasibility", "friction"], 5, "key 'feasibility.friction' is a number, not an object"),
    (["feasibility", "reach", "pass"], "yes",
     "key 'feasibility.reach.pass' is a string, not true, false or null"),
    (["feasibility", "reach", "pass"], KeyError, "key 'feasibility.reach.pass' is missing"),
    (["feasibility", "friction", "worst"], "abc",
     "key 'feasibility.friction.worst' is a string, not a number, \"inf\", \"-inf\" or null"),
    (["feasibility", "reach", "worst"], float("nan"),
     "key 'feasibility.reach.worst' is NaN, not a number"),
    (["feasibility", "reach", "time_s"], "later",
     "key 'feasibility.reach.time_s' is a string, not a number or null"),
    (["feasibility", "reach", "leg"], 6.5, "key 'feasibility.reach.leg' is a number, not a whole"),
    (["feasibility", "stability", "applicable"], 0,
     "key 'feasibility.stability.applicable' is a number, not true or false"),
    (["actuators_by_type", "tau2", "all", "dynamic", "peak_abs_torque_Nm"], "x",
     "key 'actuators_by_type.tau2.all.dynamic.peak_abs_torque_Nm' is a string, not a number"),
    (["actuators_by_type", "tau19", "sets", "long", "dynamic", "peak_torque_leg"], "two",
     "key 'actuators_by_type.tau19.sets.long.dynamic.peak_torque_leg' is a string, not a whole"),
    (["actuators_by_type", "tau6", "sets", "short", "legs"], [3, "4"],
     "key 'actuators_by_type.tau6.sets.short.legs[1]' is a string, not a whole number"),
    (["actuators_by_type", "tau2", "sets"], None,
     "key 'actuators_by_type.tau2.sets' is null, not an object"),
    (["actuators", "leg1_tau2", "dynamic", "rms_torque_Nm"], True,
     "key 'actuators.leg1_tau2.dynamic.rms_torque_Nm' is true or false, not a number"),
    (["warnings"], [1, {"a": 2}], "key 'warnings[0]' is a number, not a string"),
    (["inputs", "dynamics", "solver"], 7, "key 'inputs.dynamics.solver' is a number, not a string"),
    (["rate_hz"], "fast", "key 'rate_hz' is a string, not a number"),
    (["samples"], "many", "key 'samples' is a string, not a whole number"),
    (["samples"], KeyError, "key 'samples' is missing"),
    (["scenario"], 5, "key 'scenario' is a number, not a string"),
    (["smallest_reach_margin", "leg"], "six",
     "key 'smallest_reach_margin.leg' is a string, not a whole number"),
    (["robot", "total_mass_kg"], "heavy", "key 'robot.total_mass_kg' is a string, not a number"),
])
def test_a_summary_of_another_shape_names_the_key_path(runs, tmp_path, capsys, path, value, says):
    """(audit 8: feasibility.friction = 5 silently dropped the check, 'pass': 'yes' shown as a
    pass, a peak torque 'x' accepted: only the top level was checked)"""
    d = copy_run(runs["csv"], tmp_path)
    s = json.loads((d / "summary.json").read_text())
    set_path(s, path, value)
    (d / "summary.json").write_text(json.dumps(s))
    line = one_line_error(d, capsys)
    assert line.startswith(f"octopod: error: {d / 'summary.json'}: not a run's summary.json (")
    assert says in line


def test_every_summary_a_run_writes_has_the_shape(runs):
    """The runs' own summaries (CSV, Parquet, gravity 0 with its "inf" worst friction use and its
    n/a stability check, static only) pass the walk."""
    for d in runs.values():
        s = json.loads((d / "summary.json").read_text())
        assert shape_error(s, SUMMARY) is None
    g0 = json.loads((runs["g0"] / "summary.json").read_text())["feasibility"]
    assert g0["stability"]["applicable"] is False and g0["stability"]["pass"] is None
    assert g0["friction"]["worst"] == "inf"


def test_the_schema_walk():
    """One walk for every table: objects (keys, required, any other key), arrays, alternatives;
    the first wrong place by its key path."""
    shape = Table(keys={"a": ("number",), "b": Array(("integer", "null"))},
                  required=("a",), other=Table(keys={"x": ("string",)}))
    assert shape_error({"a": 1.5, "b": [1, None], "z": {"x": "s", "y": 3}}, shape) is None
    assert shape_error({"b": []}, shape) == ("a", "present", "missing")
    assert shape_error({"a": True}, shape) == ("a", "a number", "true or false")
    assert shape_error({"a": float("inf")}, shape) == ("a", "a number", "Infinity")
    assert shape_error({"a": 1, "b": [1, 2.0]}, shape) == ("b[1]", "a whole number or null",
                                                           "a number")
    assert shape_error({"a": 1, "q": {"x": 1}}, shape) == ("q.x", "a string", "a number")
    assert shape_error({"a": 1, "q": []}, shape) == ("q", "an object", "an array")
    assert shape_error([], shape) == ("it", "an object", "an array")
    assert shape_error(None, (Table(), "null")) is None
    # a key the report does not read is not checked (a run may add tables)
    assert shape_error({"a": 1, "b": [], "later": 5}, Table(keys=shape.keys)) is None


# --- 8: a full disk while report.html is written ------------------------------------------------
class _FullFile:
    """A file whose every write fails as on a full disk."""

    def __init__(self, fh):
        self.fh = fh

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()

    def write(self, text):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


class _FullDiskOs:
    """``os`` as report.py sees it, its files opened on a full disk."""

    def __getattr__(self, name):
        return getattr(os, name)

    @staticmethod
    def fdopen(fd, *args, **kwargs):
        return _FullFile(os.fdopen(fd, *args, **kwargs))


def test_a_full_disk_while_a_run_writes_its_report_names_the_report_and_out(tmp_path, capsys,
                                                                          monkeypatch):
    """(audit 8: it named '.octopod-16926-d164ce09.partial/report.html', a hidden temporary
    path already removed)"""
    monkeypatch.setattr(report_module, "os", _FullDiskOs())
    out = tmp_path / "out"
    assert main(["run", "--rate", "1", "--no-plots", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert lines[-1] == (f"octopod: error: {out / 'report.html'}, key '--out': cannot write the "
                         "report (No space left on device): the run is not kept"), err
    assert ".partial" not in err and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == []            # nothing left, no temporary folder
    with pytest.raises(InputError) as e:                 # the library the same
        octopod.run(out=tmp_path / "lib", plots=False, overrides={"sampling.rate": 1})
    assert str(e.value) == (f"{tmp_path / 'lib' / 'report.html'}, key '--out': cannot write the "
                            "report (No space left on device): the run is not kept")
    assert sorted(os.listdir(tmp_path)) == []


def test_a_full_disk_while_octopod_report_writes_names_the_report(runs, tmp_path, capsys,
                                                                  monkeypatch):
    d = copy_run(runs["csv"], tmp_path)
    monkeypatch.setattr(report_module, "os", _FullDiskOs())
    line = one_line_error(d, capsys)
    assert line == (f"octopod: error: {d / 'report.html'}: cannot write the report (No space "
                    "left on device)")


# --- confusing items: gravity 0's margins, both results files -------------------------------------
def test_gravity_0_margins_without_a_value_are_not_drawn_but_named(runs):
    """(audit 8: the margins plot drew three all-NaN traces)"""
    data = report_data(load_run(runs["g0"]))
    drawn = data["plots"]["feasibility"]
    gone = ["stability_margin", "m1_stability_margin", "m2_stability_margin"]
    assert not set(gone) & set(drawn)
    assert "zmp_margin" in drawn and "mu_required" in drawn
    assert all(any(v is not None for v in y) for y in drawn.values())
    assert data["not_drawn"]["columns"] == gone
    assert len(data["not_drawn"]["reasons"]) == 1
    assert data["not_drawn"]["reasons"][0].startswith("stability n/a: dynamics.gravity = 0")
    html = (runs["g0"] / "report.html").read_text(encoding="utf-8")
    assert ('<p id="notdrawn" class="meta">not drawn, no value at any sample: stability_margin, '
            'm1_stability_margin, m2_stability_margin (stability n/a: dynamics.gravity = 0')\
        in html
    # with gravity: every margin drawn, nothing said
    data = report_data(load_run(runs["csv"]))
    assert data["not_drawn"] is None and set(gone) <= set(data["plots"]["feasibility"])
    assert 'id="notdrawn"' not in (runs["csv"] / "report.html").read_text(encoding="utf-8")


def test_both_results_files_the_runs_is_read_and_the_page_says_so(runs, tmp_path):
    """The marker tells (main's rule), else an older marker's entries, else columns.csv (it names
    the file the run wrote); the page says which it shows."""
    d = copy_run(runs["csv"], tmp_path)
    other = pacsv.read_csv(d / "results.csv").slice(0, 10)
    pq.write_table(other, d / "results.parquet")             # another run's, 10 rows
    assert load_run(d).results == d / "results.csv"
    write_report(d)
    html = (d / "report.html").read_text(encoding="utf-8")
    assert "; from results.csv (not results.parquet beside it: the run wrote results.csv)" in html
    marker = json.loads((d / RUN_MARKER).read_text())
    (d / RUN_MARKER).write_text(json.dumps({"octopod": "run folder",
                                            "entries": marker["entries"]}))  # an older marker
    assert load_run(d).results == d / "results.csv"
    (d / RUN_MARKER).unlink()
    assert load_run(d).results == d / "results.csv"           # by columns.csv
    (d / "columns.csv").unlink()
    with pytest.raises(InputError, match="holds both results.csv and results.parquet"):
        load_run(d)
    # a Parquet run with a stray CSV beside it: the Parquet one
    p = copy_run(runs["parquet"], tmp_path, "pq")
    pacsv.write_csv(other, p / "results.csv")
    assert load_run(p).results == p / "results.parquet"
    (p / RUN_MARKER).unlink()
    assert load_run(p).results == p / "results.parquet"
    s = copy.deepcopy(json.loads((p / "summary.json").read_text()))
    assert s["samples"] == 201
