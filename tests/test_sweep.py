"""`octopod sweep` (issue 14): design studies on dask.distributed.

One LocalCluster (2 worker processes, one thread each, no dashboard) serves the in-process tests;
a separately started `dask scheduler` + `dask worker` serves the --scheduler test and the killed
sweep. Designs are short (a 0.6 m path in 8 s at 10 Hz: 81 samples, well under a second each).
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from octopod.cli import main
from octopod.errors import InputError
from octopod.model import load_robot
from octopod.sweep import (design_metrics, load_sweep, positive_work, resolve, run_sweep,
                           sweep_figure, write_table)

BASE = """name = "short"
[path]
gamma = [0.0, 0.6]
duration = 8.0
[sampling]
rate = 10.0
"""

GRID = """name = "grid"
scenario = "base.toml"
[[parameter]]
key = "gait.swing_inclination"
values = [-0.3, 0.0, 0.3]
[[parameter]]
key = "gait.stride"
range = [0.12, 0.18, 2]
"""

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def write(folder: Path, sweep_text: str, name="sweep.toml") -> Path:
    (folder / "base.toml").write_text(BASE)
    p = folder / name
    p.write_text(sweep_text)
    return p


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def external_cluster(tmp_path_factory):
    """`dask scheduler` and one `dask worker --nthreads 1` as subprocesses on 127.0.0.1."""
    from dask.distributed import Client
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    logs = tmp_path_factory.mktemp("dask")
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--dashboard-address", ":0"],
                              stdout=open(logs / "scheduler.log", "w"), stderr=subprocess.STDOUT,
                              env=ENV, start_new_session=True)]
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                if time.monotonic() > deadline or procs[0].poll() is not None:
                    raise RuntimeError((logs / "scheduler.log").read_text())
                time.sleep(0.2)
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", addr,
                                       "--nthreads", "1", "--nworkers", "2",
                                       "--no-dashboard"],
                                      stdout=open(logs / "worker.log", "w"),
                                      stderr=subprocess.STDOUT, env=ENV,
                                      start_new_session=True))
        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield addr
    finally:
        # each in its own process group: the worker's nanny and its worker process go together,
        # asked to end first (SIGKILL would leave their multiprocessing semaphores in /dev/shm)
        for p in reversed(procs):
            os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.fixture(scope="module")
def grid_sweep(client, tmp_path_factory):
    folder = tmp_path_factory.mktemp("grid")
    path = write(folder, GRID)
    return path, run_sweep(path, out=folder / "out", client=client)


def _comparable(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _same(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(_comparable(a), _comparable(b)):
        assert ra.keys() == rb.keys()
        for k in ra:
            if isinstance(ra[k], float) and math.isnan(ra[k]):
                assert math.isnan(rb[k]), k
            else:
                assert ra[k] == rb[k], k


def test_grid_rows_equal_separate_runs(grid_sweep, tmp_path):
    path, res = grid_sweep
    assert (res.ran, res.skipped, res.failed) == (6, 0, 0)
    table = pq.read_table(res.folder / "sweep.parquet").to_pylist()
    assert len(table) == 6
    cols = list(table[0])
    assert cols[:3] == ["design", "gait.swing_inclination", "gait.stride"]
    assert {"tau19_peak_dynamic_Nm", "tau2_rms_static_Nm", "tau6_peak_speed_rad_s",
            "positive_work_dynamic_J", "cost_of_transport_dynamic", "smallest_reach_margin_m",
            "feasible", "wall_s", "error", "design_hash"} <= set(cols)
    assert [(r["gait.swing_inclination"], r["gait.stride"]) for r in table] == [
        (a, b) for a in (-0.3, 0.0, 0.3) for b in (0.12, 0.18)]
    csv = (res.folder / "sweep.csv").read_text().splitlines()
    assert len(csv) == 7 and csv[0].startswith('"design","gait.swing_inclination"')
    # the same designs as separate `octopod run`s of scenario files written by hand
    for row in table:
        sc = tmp_path / f"d{row['design']}.toml"
        sc.write_text(BASE + f"[gait]\nswing_inclination = {row['gait.swing_inclination']!r}\n"
                      f"stride = {row['gait.stride']!r}\n")
        out = tmp_path / f"run{row['design']}"
        assert main(["run", str(sc), "--out", str(out), "--no-plots", "--jobs", "1",
                     "--format", "parquet"]) == 0
        summary = json.loads((out / "summary.json").read_text())
        act = summary["actuators"]
        for a in ("tau2", "tau6", "tau19"):
            legs = [act[f"leg{i}_{a}"] for i in range(1, 9)]
            for mode in ("dynamic", "static"):
                assert row[f"{a}_peak_{mode}_Nm"] == max(e[mode]["peak_abs_torque_Nm"]
                                                         for e in legs)
                assert row[f"{a}_peak_power_{mode}_W"] == max(
                    e[mode]["peak_mechanical_power_W"] for e in legs)
                assert row[f"{a}_rms_{mode}_Nm"] == pytest.approx(math.sqrt(np.mean(
                    [e[mode]["rms_torque_Nm"] ** 2 for e in legs])), rel=1e-14)
            assert row[f"{a}_peak_speed_rad_s"] == max(e["peak_abs_rate_rad_s"] for e in legs)
        assert row["smallest_reach_margin_m"] == summary["smallest_reach_margin"]["margin_m"]
        # positive work and cost of transport from the run's own results table
        res_t = pq.read_table(out / "results.parquet").to_pydict()
        t = np.array(res_t["t"])
        w = 0.0
        for i in range(1, 9):
            for a, q in (("tau2", "q2"), ("tau6", "q6"), ("tau19", "q19")):
                p = np.array(res_t[f"leg{i}_{a}"]) * np.array(res_t[f"leg{i}_{q}_d"])
                p = np.where(p > 0, p, 0.0)
                w += sum((p[k] + p[k + 1]) / 2 * (t[k + 1] - t[k]) for k in range(len(t) - 1))
        assert row["positive_work_dynamic_J"] == pytest.approx(w, rel=1e-12)
        d = row["path_length_m"]
        assert d == pytest.approx(0.6, rel=1e-3)        # the straight 0.6 m path
        assert row["cost_of_transport_dynamic"] == pytest.approx(
            w / (summary["robot"]["total_mass_kg"] * 9.81 * d), rel=1e-12)
        assert row["error"] == "" and row["feasible"] is True


def test_inclination_changes_the_torques(grid_sweep):
    rows = grid_sweep[1].rows
    by = {(r["gait.swing_inclination"], r["gait.stride"]): r for r in rows}
    assert by[(-0.3, 0.12)]["tau19_peak_dynamic_Nm"] != by[(0.0, 0.12)]["tau19_peak_dynamic_Nm"]
    assert len({r["design_hash"] for r in rows}) == 6


def test_figures_draw_each_metric_over_the_grid(grid_sweep):
    path, res = grid_sweep
    names = {p.name for p in res.figures}
    assert {"tau19_peak_dynamic_Nm.png", "cost_of_transport_dynamic.png"} <= names
    assert all(p.stat().st_size > 5000 for p in res.figures)
    fig = sweep_figure(res.rows, load_sweep(path), "tau19_peak_dynamic_Nm")
    mesh = fig.axes[0].collections[0]
    grid = np.asarray(mesh.get_array()).reshape(2, 3)          # rows: strides, cols: inclinations
    want = np.array([[r["tau19_peak_dynamic_Nm"] for r in res.rows if r["gait.stride"] == s]
                     for s in (0.12, 0.18)])
    np.testing.assert_array_equal(grid, want)
    assert fig.axes[0].get_xlabel() == "gait.swing_inclination"


def test_failing_designs_are_rows_with_their_error(client, tmp_path):
    path = write(tmp_path, """name = "fails"
scenario = "base.toml"
combine = "zip"
[[parameter]]
key = "gait.stride"
values = [0.16, -0.1, 0.16, 0.16]
[[parameter]]
key = "body.height"
values = [0.17, 0.17, 0.30, 0.17]
""")
    res = run_sweep(path, out=tmp_path / "out", client=client, figures=False)
    # the bad value is rejected before submitting; the repeated design runs once
    assert (res.ran, res.failed) == (2, 2)
    ok, bad, far, again = res.rows
    assert {**again, "design": 0} == ok
    assert ok["error"] == "" and ok["feasible"] is True and ok["tau19_peak_dynamic_Nm"] > 0
    assert bad["error"].startswith("design, key 'gait.stride', value -0.1: must be > 0")
    assert "out of reach" in far["error"] and far["feasible"] is False
    assert math.isnan(far["tau19_peak_dynamic_Nm"])
    table = pq.read_table(tmp_path / "out" / "sweep.parquet").to_pylist()
    assert [r["error"] for r in table] == [r["error"] for r in res.rows]
    # a zipped two-parameter sweep is drawn as a scatter with the failures marked
    fig = sweep_figure(res.rows, load_sweep(path), "tau19_peak_dynamic_Nm")
    failed = [ln for ln in fig.axes[0].lines if ln.get_label() == "failed"][0]
    assert list(zip(*failed.get_data())) == [(-0.1, 0.17), (0.16, 0.30)]
    assert len((tmp_path / "out" / "journal.jsonl").read_text().splitlines()) == 3


def test_robot_keys_by_leg(client, tmp_path):
    path = write(tmp_path, """scenario = "base.toml"
[[parameter]]
key = "robot.geometry.d14"
legs = [1, 2, 7, 8]
values = [0.19, 0.2]
""")
    sw = load_sweep(path)
    assert [d["robot.geometry.d14[1,2,7,8]"] for d in sw.designs] == [0.19, 0.2]
    sc, robot = resolve(sw, sw.designs[0])
    assert list(robot.g("d14")) == [0.19, 0.19, 0.143, 0.143, 0.143, 0.143, 0.19, 0.19]
    with pytest.raises(InputError, match=r"^design, key 'robot.geometry.d14\[0\]', value -0.1: "
                       "link length of leg 1 must be > 0"):
        resolve(sw, {"robot.geometry.d14[1,2,7,8]": -0.1})
    res = run_sweep(path, out=tmp_path / "out", client=client, figures=False)
    assert res.failed == 0
    changed, same = res.rows
    (tmp_path / "plain.toml").write_text(BASE)
    assert main(["run", str(tmp_path / "plain.toml"), "--out", str(tmp_path / "plain"),
                 "--no-plots", "--jobs", "1"]) == 0
    plain = design_metrics(json.loads((tmp_path / "plain" / "summary.json").read_text()))
    assert same["tau19_peak_dynamic_Nm"] == plain["tau19_peak_dynamic_Nm"]
    assert changed["tau19_peak_dynamic_Nm"] != plain["tau19_peak_dynamic_Nm"]
    assert changed["design_hash"] != same["design_hash"]
    # a one-parameter sweep is drawn as a line over the parameter
    fig = sweep_figure(res.rows, sw, "tau19_peak_dynamic_Nm")
    x, y = fig.axes[0].lines[0].get_data()
    assert list(x) == [0.19, 0.2]
    assert list(y) == [changed["tau19_peak_dynamic_Nm"], same["tau19_peak_dynamic_Nm"]]


def test_robot_overrides_in_load_robot():
    base = load_robot()
    d14 = list(base.g("d14"))
    d14[2] = 0.15
    r = load_robot(overrides={"geometry.d14": d14, "stance.height": 0.16})
    assert r.g("d14")[2] == 0.15 and r.height == 0.16 and base.g("d14")[2] == 0.143
    # the text written as robot.toml is the overridden robot
    again = tomllib.loads(r.text)
    assert again["geometry"]["d14"][2] == 0.15 and again["stance"]["height"] == 0.16
    d14[0] = -1.0
    # (a library call: named load_robot, not the command line, which sets no robot key)
    with pytest.raises(InputError, match=r"^load_robot, key 'robot.geometry.d14\[0\]', value "
                       r"-1.0: link length of leg 1 must be > 0"):
        load_robot(overrides={"geometry.d14": d14}, override_names={"geometry.d14":
                                                                     "robot.geometry.d14"})


def test_metrics_pick_up_the_optional_tables():
    act = {f"leg{i}_{a}": {"peak_abs_rate_rad_s": float(i),
                           "dynamic": {"peak_abs_torque_Nm": 10.0 + i, "rms_torque_Nm": 1.0 * i,
                                       "peak_mechanical_power_W": 2.0 * i}}
           for i in range(1, 9) for a in ("tau2", "tau6", "tau19")}
    summary = {"actuators": act, "smallest_reach_margin": {"leg": 3, "margin_m": 0.02}}
    m = design_metrics(summary)
    assert m["tau19_peak_dynamic_Nm"] == 18.0 and m["tau6_peak_speed_rad_s"] == 8.0
    assert m["tau2_rms_dynamic_Nm"] == pytest.approx(math.sqrt(np.mean(np.arange(1, 9) ** 2)))
    assert "tau2_peak_static_Nm" not in m and m["feasible"] is True
    summary.update({
        "actuators_by_type": {"tau19": {"long": {"dynamic": {"peak_abs_torque_Nm": 18.0,
                                                             "leg": 2}}}},
        "energy": {"positive_work_J": 5.0, "cost_of_transport": 0.1},
        # the structure octopod.feasibility writes (issue 15)
        "friction_needed": {"dynamic": 0.42, "static": 0.40},
        "feasibility": {"reach": {"pass": True, "worst": 0.02, "time_s": 1.0, "leg": 3},
                        "friction": {"pass": False, "worst": 1.3, "time_s": 2.0, "leg": 5},
                        "stability": {"pass": True, "worst": 0.031, "time_s": 3.0,
                                      "m1_stability_margin": {"pass": False, "worst": -0.02},
                                      "zmp_margin": {"pass": True, "worst": "inf"}}},
    })
    m = design_metrics(summary)
    assert m["tau19_long_dynamic_peak_abs_torque_Nm"] == 18.0
    assert m["energy_cost_of_transport"] == 0.1
    assert m["mu_required_dynamic"] == 0.42 and m["mu_required"] == 0.42
    assert m["stability_margin"] == 0.031 and m["m1_stability_margin"] == -0.02
    assert m["zmp_margin"] == math.inf
    assert m["feasible_reach"] is True and m["feasible_friction"] is False
    assert m["friction_worst"] == 1.3 and m["feasible"] is False
    summary["feasibility"]["friction"]["pass"] = True
    assert design_metrics(summary)["feasible"] is True
    # friction judged by whether some distribution fits (mu_required <= mu), not the solver's
    summary["feasibility"]["friction"] = {"pass": False, "worst": 1.3,
                                          "mu_required": {"pass": True, "worst": 0.42}}
    summary["feasibility"]["unilateral"] = {"pass": False, "worst": -1.0}
    m = design_metrics(summary)
    assert m["feasible_friction"] is False and m["feasible_friction_exists"] is True
    assert m["feasible"] is True
    summary["feasibility"]["friction"]["mu_required"]["pass"] = False
    assert design_metrics(summary)["feasible"] is False


def test_positive_work_against_a_loop():
    rng = np.random.default_rng(4)
    n = 50
    t = np.cumsum(rng.uniform(0.01, 0.1, n))
    table = {"t": t}
    for i in range(1, 9):
        for k in (2, 6, 19):
            table[f"leg{i}_tau{k}"] = rng.normal(size=n)
            table[f"leg{i}_q{k}_d"] = rng.normal(size=n)
    w = positive_work(table, ("",))
    p = [max(table["leg3_tau6"][j] * table["leg3_q6_d"][j], 0.0) for j in range(n)]
    ref = sum((p[j] + p[j + 1]) / 2 * (t[j + 1] - t[j]) for j in range(n - 1))
    assert w["leg3_tau6"] == pytest.approx(ref, rel=1e-13)
    assert len(w) == 24


@pytest.mark.parametrize("text, key, reason", [
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.strid"\nvalues = [1]\n',
     "parameter[0].key", "not a scenario key"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "robot.geometry.d99"\nvalues = [1]\n',
     "parameter[0].key", "not a key of the robot file"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "robot.limits.tau99"\nvalues = [1]\n',
     "parameter[0].key", "not a key of the robot file"),
    ('scenario = "base.toml"\nsteps = 3\n[[parameter]]\nkey = "gait.stride"\nvalues = [1]\n',
     "steps", "unknown key"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nrange = [0.1, 0.2]\n',
     "parameter[0].range", "expected [start, stop, count]"),
    ('scenario = "base.toml"\ncombine = "zip"\n[[parameter]]\nkey = "gait.stride"\n'
     'values = [0.1, 0.2]\n[[parameter]]\nkey = "body.height"\nvalues = [0.17]\n',
     "parameter[1]", "as many values"),
    ('scenario = "nowhere.toml"\n[[parameter]]\nkey = "gait.stride"\nvalues = [0.1]\n',
     "scenario", "scenario file not found"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nrandom = [0.1, 0.2]\n',
     "parameter[0].count", "need a 'count'"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "body.height"\nlegs = [1]\nvalues = [1]\n',
     "parameter[0].legs", "per-leg robot keys only"),
    ('scenario = "base.toml"\n[fixed]\n"sampling.rat" = 3\n[[parameter]]\nkey = "gait.stride"\n'
     'values = [0.1]\n', "fixed.sampling.rat", "not a scenario key"),
    # found by the audit: counts bounded before the values are made (was a MemoryError of
    # terabytes), a zip as long as the design limit, a name with a control character (made the
    # folder runs/a\ab), a nan value (the sweep then drew no figures)
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nrange = [0.1, 0.2, 1e12]\n',
     "parameter[0].range", "expected a whole number"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\n'
     'range = [0.1, 0.2, 1000000000000]\n', "parameter[0].range", "more than 100000 values"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nrandom = [0.1, 0.2]\n'
     'count = 1000000000000\n', "parameter[0].count", "more than 100000 values"),
    ('scenario = "base.toml"\ncombine = "zip"\n[[parameter]]\nkey = "gait.stride"\n'
     'range = [0.1, 0.2, 300000]\n[[parameter]]\nkey = "gait.swing_height"\n'
     'range = [0.03, 0.05, 300000]\n', "parameter[0].range", "more than 100000 values"),
    ('name = "a\\u0007b"\nscenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\n'
     'values = [0.1]\n', "name", "control characters"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nvalues = [0.14, nan]\n',
     "parameter[0].values[1]", "not a finite number"),
    # audit 7: values of mixed kinds were an internal error (ArrowInvalid) when the table was
    # written, after the folder was made (neither --resume nor a new run could use it)
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nvalues = [0.1, "x"]\n',
     "parameter[0].values", "gait.stride: values of one parameter must be all numbers, all "
     "strings, all booleans or all lists"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nvalues = [0.1, [1]]\n',
     "parameter[0].values", "all numbers, all strings, all booleans or all lists"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.timing"\nvalues = ["time", 3]\n',
     "parameter[0].values", "all numbers, all strings, all booleans or all lists"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nvalues = [true, 1]\n',
     "parameter[0].values", "all numbers, all strings, all booleans or all lists"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\nvalues = [{a = 1}]\n',
     "parameter[0].values", "all numbers, all strings, all booleans or all lists"),
    # all lists, yet not one column: lists of different depths or kinds of items, a whole
    # number no double holds among decimals
    ('scenario = "base.toml"\n[[parameter]]\nkey = "path.gamma"\nvalues = [[0.0], [[0.0]]]\n',
     "parameter[0].values", "cannot share one column of the design table"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "path.gamma"\nvalues = [[0, "a"]]\n',
     "parameter[0].values", "cannot share one column of the design table"),
    ('scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\n'
     'values = [0.5, 4611686018427387905]\n', "parameter[0].values",
     "cannot share one column of the design table"),
])
def test_bad_sweep_files_exit_2_naming_the_key(tmp_path, capsys, text, key, reason):
    path = write(tmp_path, text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"octopod: error: {path}") and f"key '{key}'" in err and reason in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_whole_numbers_and_decimals_share_a_column(tmp_path):
    """1 and 0.5 are both numbers: one parameter may mix them (a column of doubles), as lists
    may; the table of such a sweep is written."""
    path = write(tmp_path, 'scenario = "base.toml"\n[[parameter]]\nkey = "sampling.rate"\n'
                 'values = [5, 7.5]\n[[parameter]]\nkey = "path.gamma"\n'
                 'values = [[0, 0.3], [0.0, 0.5, 1]]\n')
    sweep = load_sweep(path)
    assert [d["sampling.rate"] for d in sweep.designs[::2]] == [5, 7.5]
    rows = [{"design": i, **d, "feasible": False, "wall_s": 0.0, "error": "e",
             "design_hash": str(i)} for i, d in enumerate(sweep.designs)]
    write_table(rows, tmp_path, sweep)
    t = pq.read_table(tmp_path / "sweep.parquet")
    assert t.column("sampling.rate").to_pylist() == [5.0, 5.0, 7.5, 7.5]
    assert t.column("path.gamma").to_pylist()[1] == [0.0, 0.5, 1.0]


def test_random_samples_are_seeded_and_a_folder_is_not_reused(client, tmp_path):
    path = write(tmp_path, 'scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\n'
                 'random = [0.1, 0.2]\ncount = 4\nseed = 7\n')
    a = [d["gait.stride"] for d in load_sweep(path).designs]
    assert a == np.random.default_rng(7).uniform(0.1, 0.2, 4).tolist()
    assert a == [d["gait.stride"] for d in load_sweep(path).designs]
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "journal.jsonl").write_text("")
    with pytest.raises(InputError, match="--resume"):
        run_sweep(path, out=tmp_path / "out", client=client, figures=False)


def test_a_folder_that_is_not_a_sweep_is_never_written_into(tmp_path, capsys):
    """An existing --out with the user's files in it (no journal) is refused, untouched; an
    unreachable scheduler leaves no folder behind (issue 9's output rules, for sweeps)."""
    path = write(tmp_path, 'scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\n'
                 'values = [0.14, -0.1]\n')
    mine = tmp_path / "proj"
    (mine / "figures").mkdir(parents=True)
    (mine / "sweep.csv").write_text("MY DATA")
    (mine / "figures" / "wall_s.png").write_text("mine")
    assert main(["sweep", str(path), "--out", str(mine), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "not an octopod sweep folder" in err and str(mine) in err
    assert (mine / "sweep.csv").read_text() == "MY DATA"
    assert sorted(p.name for p in mine.rglob("*")) == ["figures", "sweep.csv", "wall_s.png"]
    out = tmp_path / "new"
    assert main(["sweep", str(path), "--out", str(out), "--scheduler",
                 f"tcp://127.0.0.1:{_free_port()}"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    assert not out.exists()                 # not even the rejected design's journal line


def test_resume_after_a_killed_sweep_runs_only_the_missing_designs(client, external_cluster,
                                                                   tmp_path):
    path = write(tmp_path, GRID.replace("values = [-0.3, 0.0, 0.3]",
                                        "values = [-0.3, -0.1, 0.1, 0.3]"))
    out = tmp_path / "out"
    journal = out / "journal.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "octopod", "sweep", str(path), "--out",
                             str(out), "--scheduler", external_cluster],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not (journal.exists() and journal.read_text().count("\n") >= 2):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    text = journal.read_text()
    before = text[:text.rfind("\n") + 1].splitlines()        # whole lines (the kill may cut one)
    finished = [json.loads(ln)["design_hash"] for ln in before]
    assert 2 <= len(finished) < 8
    # the table on disk never has more rows than the journal
    if (out / "sweep.parquet").exists():
        assert pq.read_table(out / "sweep.parquet").num_rows <= len(finished)
    res = run_sweep(path, out=out, client=client, resume=True, figures=False)
    assert (res.skipped, res.ran) == (len(finished), 8 - len(finished))
    after = journal.read_text().splitlines()
    assert after[:len(before)] == before                          # nothing rerun or rewritten
    hashes = [json.loads(ln)["design_hash"] for ln in after[len(before):] if _whole(ln)]
    hashes = finished + hashes
    assert len(hashes) == len(set(hashes)) == 8
    assert {r["design_hash"] for r in res.rows} == set(hashes)
    assert pq.read_table(out / "sweep.parquet").num_rows == 8
    # a second resume has nothing left to do
    again = run_sweep(path, out=out, client=client, resume=True, figures=False)
    assert (again.ran, again.skipped) == (0, 8)
    _same(again.rows, res.rows)


def test_a_sweep_whose_every_design_fails_says_so(external_cluster, tmp_path, capsys):
    """Every design failed (here each out of reach): the sweep still ends with 0 and its table,
    and stderr says that all failed, with the first design's error."""
    path = write(tmp_path, """name = "all-fail"
scenario = "base.toml"
[[parameter]]
key = "body.height"
values = [0.30, 0.32]
""")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--scheduler",
                 external_cluster, "--no-plots"]) == 0
    out, err = capsys.readouterr()
    assert "2 designs (2 run, 0 from the journal, 2 failed)" in out
    assert "octopod: warning: every design of the sweep failed; the first: " in err
    assert "out of reach" in err


def test_same_table_through_an_external_scheduler(grid_sweep, external_cluster, tmp_path,
                                                  capsys):
    path, local = grid_sweep
    out = tmp_path / "ext"
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", external_cluster,
                 "--keep-runs", "--no-plots"]) == 0
    assert "6 designs (6 run, 0 from the journal, 0 failed)" in capsys.readouterr().out
    ext = pq.read_table(out / "sweep.parquet").to_pylist()
    _same(ext, pq.read_table(local.folder / "sweep.parquet").to_pylist())
    # --keep-runs keeps each design's run folder, named by its hash
    kept = sorted(p.name for p in (out / "runs").iterdir())
    assert kept == sorted(r["design_hash"][:16] for r in ext)
    assert (out / "runs" / kept[0] / "summary.json").exists()
    assert not (local.folder / "runs").exists()


def test_write_table_is_atomic_and_flattens_lists(tmp_path):
    path = write(tmp_path, 'scenario = "base.toml"\n[[parameter]]\nkey = "gait.order"\n'
                 'values = [[[3, 7], [1, 5], [4, 8], [2, 6]]]\n')
    sw = load_sweep(path)
    rows = [{"design": 0, "gait.order": sw.designs[0]["gait.order"], "x": 1.0, "feasible": True,
             "wall_s": 0.1, "error": "", "design_hash": "ab"}]
    write_table(rows, tmp_path, sw)
    assert pq.read_table(tmp_path / "sweep.parquet").to_pylist()[0]["gait.order"] == \
        [[3, 7], [1, 5], [4, 8], [2, 6]]
    assert "[[3, 7], [1, 5], [4, 8], [2, 6]]" in (tmp_path / "sweep.csv").read_text()
    assert not list(tmp_path.glob(".*partial"))


def _whole(line):
    """A journal line that is a whole record (not one cut by a kill)."""
    try:
        json.loads(line)
        return True
    except json.JSONDecodeError:
        return False


def test_a_journal_line_cut_by_a_crash_does_not_swallow_the_next(tmp_path):
    from octopod.sweep import _Journal
    j = _Journal(tmp_path / "journal.jsonl")
    j.append({"design_hash": "a"})
    with open(j.path, "a") as f:
        f.write('{"design_hash": "b", "met')              # cut by a crash
    j.append({"design_hash": "c"})
    assert set(j.read()) == {"a", "c"}
    assert j.path.read_text().splitlines()[-1] == '{"design_hash": "c"}'


def test_a_scheduler_address_that_is_not_a_dask_scheduler_is_one_line(tmp_path, capsys):
    """--scheduler: a malformed address, a server that answers but not as Dask (its bytes read
    as a message of exabytes: it was an internal error, exit 1) and one that accepts and says
    nothing (it hung for good: Dask's timeout does not bound its handshake) are each one
    InputError naming --scheduler; the sweep folder is not made."""
    import threading
    from octopod.sweep import connect
    path = write(tmp_path, 'scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\n'
                 'values = [0.14, 0.16]\n')
    for bad in ("notaurl", "tcp://[::1", "tcp://127.0.0.1"):
        out = tmp_path / "never"
        t0 = time.perf_counter()
        assert main(["sweep", str(path), "--out", str(out), "--scheduler", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--scheduler" in err[0] and "not a scheduler address" in err[0]
        assert time.perf_counter() - t0 < 10 and not out.exists()
    servers = []
    for mode in ("talk", "silent"):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        s.listen(8)
        servers.append(s)

        def serve(s=s, mode=mode):
            while True:
                try:
                    c, _ = s.accept()
                except OSError:
                    return
                if mode == "talk":
                    c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                servers.append(c)           # kept open (silent: never answered)
        threading.Thread(target=serve, daemon=True).start()
    talk, silent = (f"tcp://127.0.0.1:{s.getsockname()[1]}" for s in servers[:2])
    try:
        out = tmp_path / "talk"
        assert main(["sweep", str(path), "--out", str(out), "--scheduler", talk]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--scheduler" in err[0] and "not as a Dask scheduler" in err[0]
        assert not out.exists()
        t0 = time.perf_counter()
        with pytest.raises(InputError) as e:
            connect(silent, timeout=1.0)
        assert e.value.key == "scheduler" and "no answer" in str(e.value)   # run_sweep's
        assert time.perf_counter() - t0 < 15
    finally:
        for s in servers:
            s.close()


def test_scenario_robot_and_sweep_files_may_start_with_a_byte_order_mark(tmp_path):
    """UTF-8 with a byte-order mark (as some editors save it) reads as the same file (it was
    "not valid TOML (Invalid statement (at line 1, column 1))")."""
    from octopod.model import builtin_robot_path
    from octopod.scenario import load_scenario, scenario_toml
    path = write(tmp_path, 'scenario = "base.toml"\n[[parameter]]\nkey = "gait.stride"\n'
                 'values = [0.14, 0.16]\n')
    before = (load_sweep(path).designs, scenario_toml(load_scenario(tmp_path / "base.toml")))
    bom = b"\xef\xbb\xbf"
    for p in (path, tmp_path / "base.toml"):
        p.write_bytes(bom + p.read_bytes())
    assert (load_sweep(path).designs,
            scenario_toml(load_scenario(tmp_path / "base.toml"))) == before
    robot = tmp_path / "robot.toml"
    robot.write_bytes(bom + Path(builtin_robot_path()).read_bytes())
    a, b = load_robot(robot), load_robot()
    assert (a.n_legs, a.total_mass, a.name) == (b.n_legs, b.total_mass, b.name)


def test_ctrl_c_during_a_sweep_on_its_own_cluster_is_one_line(tmp_path):
    """Ctrl-C reaches the whole process group: the local cluster's workers print nothing (found
    by the audit: 34-68 lines of their tracebacks came before "octopod: interrupted"); the
    command closes the cluster itself, leaves no process, and keeps the journal for --resume."""
    path = write(tmp_path, GRID.replace("values = [-0.3, 0.0, 0.3]",
                                        "values = [-0.3, -0.1, 0.1, 0.3]"))
    out = tmp_path / "out"
    journal = out / "journal.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "octopod", "sweep", str(path), "--out",
                             str(out), "--workers", "1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=ENV, start_new_session=True)
    deadline = time.monotonic() + 90
    while not (journal.exists() and journal.read_text().count("\n") >= 1):
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["octopod: interrupted"], err
    left = []
    for _ in range(100):                       # the workers end within seconds
        left = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True,
                              text=True).stdout.split()
        if not left:
            break
        time.sleep(0.1)
    assert left == [], subprocess.run(["ps", "-o", "pid,ppid,stat,cmd", "-g", str(proc.pid)],
                                      capture_output=True, text=True).stdout
    assert journal.read_text().count("\n") >= 1


def test_ctrl_c_while_the_local_cluster_starts_interrupts_at_once():
    """A Ctrl-C while the cluster starts is not lost (found by the review: with SIGINT ignored
    there, the sweep went on); in a process of its own (the interrupted cluster is left half
    made, as the command leaves it when it exits at once)."""
    code = """if 1:
        import os, signal, sys, threading, time
        from dask.distributed import LocalCluster
        from octopod.sweep import _local_cluster
        t0 = time.monotonic()
        threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        try:
            _local_cluster(LocalCluster, 1)
            time.sleep(10)
            print("not interrupted")
        except KeyboardInterrupt:
            print(f"interrupted after {time.monotonic() - t0:.2f} s")
        sys.stdout.flush()
        os._exit(0)
    """
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV,
                       timeout=60)
    assert r.stdout.startswith("interrupted after "), (r.stdout, r.stderr)
    assert float(r.stdout.split()[2]) < 8


@pytest.mark.parametrize("out", ["", 3])
def test_run_sweep_refuses_an_out_that_is_not_a_folder_path(tmp_path, monkeypatch, out):
    """As octopod.run's: run_sweep(out="") meant runs/<name>/ (found in the last read)."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as e:
        run_sweep(None, out=out)
    assert e.value.key == "out" and list(tmp_path.iterdir()) == []


def test_a_sweep_without_figures_says_why(tmp_path):
    """Found by a new user's trial: a sweep of strings (solver x cone) wrote "0 figures" and said
    no more; the command now notes why (sweep.no_figures_reason)."""
    from octopod.sweep import load_sweep, no_figures_reason
    assert no_figures_reason(load_sweep(write(tmp_path, GRID))) is None
    words = GRID.replace('key = "gait.swing_inclination"\nvalues = [-0.3, 0.0, 0.3]',
                         'key = "dynamics.cone"\nvalues = ["exact", "pyramid"]')
    why = no_figures_reason(load_sweep(write(tmp_path, words, "w.toml")))
    assert why and "dynamics.cone takes values that are not numbers" in why
    three = GRID + '[[parameter]]\nkey = "gait.period"\nvalues = [2.0, 3.0]\n'
    why = no_figures_reason(load_sweep(write(tmp_path, three, "t.toml")))
    assert why and "a sweep of 3 parameters has no figures" in why
