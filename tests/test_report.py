"""The interactive report (issue 13): report.html written by ``octopod run`` and rebuilt by
``octopod report``, checked in a real browser (headless Debian Chromium through selenium): no
console errors, no network, the expected frames, the slider moves the feet to the positions of the
results file, linked plots follow the scene, a screenshot that is not blank; and the command line's
errors."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import time

import matplotlib.image as mpimg
import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

import browser
from octopod.cli import main
from octopod.report import MAX_FRAMES, load_run, report_data, surface_z, write_report

TOL = 1e-6      # m, feet on the page against the results file


def read_table(path):
    t = pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)
    return {k: np.asarray(v) for k, v in t.to_pydict().items()}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "default"
    assert main(["run", "--rate", "5", "--no-plots", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def results(run_dir):
    return read_table(run_dir / "results.csv")


@pytest.fixture(scope="module")
def session():
    """One browser for the module (it takes seconds to start and to load a report)."""
    with browser.chromium() as driver:
        driver.octopod_logs = []
        yield driver


def on(driver, report):
    """The driver showing ``report`` (loaded unless it is already the page shown)."""
    url = f"file://{os.path.abspath(report)}"
    if driver.current_url != url:
        browser.open_report(driver, report)
        logs(driver)
    return driver


@pytest.fixture
def page(session, run_dir):
    return on(session, run_dir / "report.html")


def logs(driver):
    driver.octopod_logs += driver.get_log("browser")
    return driver.octopod_logs


def expected_frames(res):
    """The frame samples by the rule of report.py, computed here sample by sample."""
    n = len(res["t"])
    stride = math.ceil(n / MAX_FRAMES)
    keep = {k for k in range(n) if k % stride == 0} | {n - 1}
    for k in range(1, n):
        if any(res[f"leg{i}_contact"][k] != res[f"leg{i}_contact"][k - 1] for i in range(1, 9)):
            keep |= {k - 1, k}
    return sorted(keep)


def js_feet(driver):
    """The feet as drawn: the 'feet' and 'stance feet' traces of the scene."""
    return driver.execute_script("""
        const d = document.getElementById('scene').data;
        const f = d.find(t => t.name === 'feet'), s = d.find(t => t.name === 'stance feet');
        return {x: Array.from(f.x), y: Array.from(f.y), z: Array.from(f.z),
                sx: Array.from(s.x), sy: Array.from(s.y), sz: Array.from(s.z),
                frame: window.octopodReport.frame(),
                slider: +document.getElementById('slider').value,
                label: document.getElementById('tlabel').textContent,
                cursors: Array.from(document.querySelectorAll('.cursor')).map(c => +c.dataset.t)};
    """)


def test_run_writes_the_report_and_no_report_does_not(run_dir, tmp_path):
    html = (run_dir / "report.html").read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>") and "Plotly" in html
    # one file: every script inline, nothing referenced outside it
    assert not re.search(r"<script[^>]*\bsrc=", html) and not re.search(r"<link\b", html)
    assert 3e6 < len(html.encode()) < 15e6
    out = tmp_path / "quiet"
    assert main(["run", "--rate", "1", "--no-plots", "--no-report", "--out", str(out)]) == 0
    assert (out / "summary.json").is_file() and not (out / "report.html").exists()


def test_scene_data_are_the_forward_kinematics_of_the_results(run_dir, results):
    data = report_data(load_run(run_dir))
    fr = data["frames"]
    assert fr["sample"] == expected_frames(results)
    idx = np.array(fr["sample"])
    np.testing.assert_array_equal(fr["t"], np.round(results["t"][idx], 9))
    pts = np.array(fr["points"]).reshape(len(idx), 8, 8, 3)
    for i in range(8):
        foot = np.stack([results[f"leg{i + 1}_foot_{c}"][idx] for c in "xyz"], 1)
        assert np.abs(pts[:, i, 4] - foot).max() < TOL            # frame 14i is the foot
        hip_to_foot = np.linalg.norm(pts[:, i, 4] - pts[:, i, 0], axis=1)
        assert (hip_to_foot > 0.1).all() and (hip_to_foot < 0.6).all()
    # every gait event of summary.json is a frame: the first sample at or after it and the one
    # before
    t = results["t"]
    events = json.loads((run_dir / "summary.json").read_text())["gait_events"]
    times = [e[k] for ev in events.values() for e in ev for k in ("lift_off_s", "touchdown_s")]
    assert len(times) > 40
    for te in times:
        k = int(np.searchsorted(t, te - 1e-9))
        if k < len(t):
            assert k in fr["sample"] and (k == 0 or k - 1 in fr["sample"]), te
    # the surface mesh is the plane z = 0 and spans the path with a margin
    assert np.nanmax(np.abs(np.array(data["surface"]["z"], float))) < 1e-9
    assert data["surface"]["x"][0] < -0.3 and data["surface"]["x"][-1] > 3.0
    # footholds: one per stance of every leg
    stances = sum(int(np.sum(np.diff(np.r_[0, results[f"leg{i}_contact"]]) == 1))
                  for i in range(1, 9))
    assert len(data["footholds"]["x"]) == stances


def test_surface_mesh_solves_the_scenario_surface():
    from octopod.expressions import parse_expression
    f = parse_expression("z - 0.03*sin(2*x) * cos(1.5*y) - 0.1*x", "surface.f", ("x", "y", "z"))
    X, Y = np.meshgrid(np.linspace(-1, 3, 30), np.linspace(-1, 1, 20))
    Z = surface_z(f, X, Y)
    assert np.abs(f(X, Y, Z)).max() < 1e-10
    assert np.abs(Z - 0.1 * X).max() > 0.02                       # not just the plane
    sphere = parse_expression("x**2 + y**2 + z**2 - 1", "surface.f", ("x", "y", "z"))
    Zs = surface_z(sphere, np.array([0.0, 2.0]), np.array([0.0, 0.0]), z0=0.5)
    assert Zs[0] == pytest.approx(1.0) and np.isnan(Zs[1])          # no root: a hole


def test_the_page_has_every_frame_and_no_network(page, results):
    n = page.execute_script("return window.octopodReport.frames")
    assert n == len(expected_frames(results))
    assert page.execute_script("return +document.getElementById('slider').max") == n - 1
    # nothing was fetched: the page is its only resource
    assert page.execute_script("return performance.getEntriesByType('resource').length") == 0
    names = page.execute_script("return document.getElementById('scene').data.map(t => t.name)")
    for name in ["surface", "path", "footholds", "feet", "stance feet", "modules"] + \
            [f"leg {i}" for i in range(1, 9)]:
        assert name in names


def test_slider_moves_the_feet_to_the_results(page, results):
    frames = expected_frames(results)
    t = results["t"]
    contact = np.stack([results[f"leg{i}_contact"] for i in range(1, 9)], 1)
    change = [k for k in frames if k > 0 and (contact[k] != contact[k - 1]).any()]
    for f in [0, len(frames) // 3, frames.index(change[3]), len(frames) - 1]:
        page.execute_script("const s = document.getElementById('slider'); s.value = arguments[0];"
                            "s.dispatchEvent(new Event('input'));", f)
        got = js_feet(page)
        k = frames[f]
        assert got["frame"] == f and got["slider"] == f
        assert f"t = {t[k]:.3f} s" in got["label"]
        for i in range(8):
            for c, a in zip("xyz", ("x", "y", "z")):
                assert abs(got[a][i] - results[f"leg{i + 1}_foot_{c}"][k]) < TOL, (f, i, c)
        stance = [i for i in range(8) if contact[k, i]]
        assert len(got["sx"]) == len(stance) == 6
        for j, i in enumerate(stance):
            assert abs(got["sx"][j] - results[f"leg{i + 1}_foot_x"][k]) < TOL
        # the cursor of every linked plot is at the scene's time
        assert len(got["cursors"]) >= 2
        assert all(abs(c - t[k]) < 1e-9 for c in got["cursors"])
    # the keyboard moves the slider one frame
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    page.execute_script("const s = document.getElementById('slider'); s.value = 10;"
                        "s.dispatchEvent(new Event('input'));")
    page.find_element(By.ID, "slider").send_keys(Keys.ARROW_RIGHT)
    got = js_feet(page)
    assert got["frame"] == 11
    assert abs(got["x"][0] - results["leg1_foot_x"][frames[11]]) < TOL


def test_play_advances_and_seek_by_time(page, results):
    page.execute_script("window.octopodReport.show(0);"
                        "document.getElementById('speed').value = '10';")
    page.execute_script("document.getElementById('play').click()")
    time.sleep(1.0)
    page.execute_script("document.getElementById('play').click()")   # pause
    f1 = page.execute_script("return window.octopodReport.frame()")
    time.sleep(0.5)
    assert f1 > 0 and page.execute_script("return window.octopodReport.frame()") == f1
    # a time between frames shows the last frame at or before it
    frames = expected_frames(results)
    t = results["t"]
    k = frames[40]
    page.execute_script("window.octopodReport.seekTime(arguments[0])", float(t[k]) + 1e-4)
    assert js_feet(page)["frame"] == 40


def test_camera_follows_or_stays_and_plots_move_the_scene(page, results):
    frames = expected_frames(results)
    page.execute_script("window.octopodReport.show(arguments[0])", len(frames) // 2)
    k = frames[len(frames) // 2]
    rng = "return document.getElementById('scene').layout.scene.xaxis.range"
    follow = page.execute_script(rng)
    # following: centred on the spherical joint, which is between the module centres
    assert abs(0.5 * (follow[0] + follow[1]) - 0.5 * (results["m1_x"][k] + results["m2_x"][k])) \
        < 0.01
    assert follow[1] - follow[0] < 2.0
    page.execute_script("const c = document.getElementById('follow'); c.checked = false;"
                        "c.dispatchEvent(new Event('change'));")
    stay = page.execute_script(rng)
    assert stay[0] < results["m2_x"].min() - 0.1 and stay[1] > results["m1_x"].max() + 0.1
    page.execute_script("const c = document.getElementById('follow'); c.checked = true;"
                        "c.dispatchEvent(new Event('change'));")
    # a click on a plot at time t shows the scene's last frame at or before t
    page.execute_script("document.getElementById('gait').emit('plotly_click', "
                        "{points: [{x: arguments[0]}]})", float(results["t"][frames[25]]))
    assert js_feet(page)["frame"] == 25


def test_actuator_table_rolls_up_the_summary(run_dir, results):
    from octopod.report import actuator_rows
    summary = json.loads((run_dir / "summary.json").read_text())
    title, header, rows = actuator_rows(summary)
    assert "actuators" in title and len(rows) == 6
    row = next(r for r in rows if r[0] == "τ19" and r[1].startswith("long"))
    peaks = {i: np.abs(results[f"leg{i}_tau19"]).max() for i in (1, 2, 7, 8)}
    worst = max(peaks, key=peaks.get)
    assert row[2] == pytest.approx(peaks[worst]) and row[3] == worst
    rms = max(np.sqrt(np.mean(results[f"leg{i}_tau19"] ** 2)) for i in (1, 2, 7, 8))
    assert row[4] == pytest.approx(rms)


def test_leg_selector_shows_that_legs_torques(page, results):
    from selenium.webdriver.support.ui import Select
    from selenium.webdriver.common.by import By
    Select(page.find_element(By.ID, "leg")).select_by_value("6")
    traces = page.execute_script("return document.getElementById('torques').data.map("
                                 "t => [t.name, Array.from(t.x), Array.from(t.y)])")
    assert [n for n, _, _ in traces] == ["τ2 dynamic", "τ2 static", "τ6 dynamic", "τ6 static",
                                         "τ19 dynamic", "τ19 static"]
    for (name, x, y), col in zip(traces, ["leg6_tau2", "leg6_tau2_static", "leg6_tau6",
                                          "leg6_tau6_static", "leg6_tau19", "leg6_tau19_static"]):
        np.testing.assert_allclose(x, results["t"], atol=1e-6)
        np.testing.assert_allclose(y, results[col], atol=1e-5)
    gait = page.execute_script("return document.getElementById('gait').data.length")
    assert gait == 8
    # every run has the feasibility columns (issue 15): their plots are shown
    assert page.execute_script("return document.getElementById('margins').style.display") != \
        "none"


def test_screenshot_is_not_blank(page, tmp_path):
    png = tmp_path / "report.png"
    page.execute_script("window.octopodReport.show(Math.floor(window.octopodReport.frames / 2))")
    time.sleep(0.5)
    assert page.save_screenshot(str(png))
    img = mpimg.imread(png)[..., :3]
    assert img.shape[0] > 800 and img.shape[1] > 1200
    assert img.std() > 0.05
    # the 3D scene itself is drawn (its canvas is not one colour)
    from selenium.webdriver.common.by import By
    scene = tmp_path / "scene.png"
    page.find_element(By.ID, "scene").screenshot(str(scene))
    s = mpimg.imread(scene)[..., :3]
    assert s.std() > 0.03
    assert len(np.unique((s * 255).astype(int).reshape(-1, 3), axis=0)) > 200


def _fake_feasibility_run(run_dir, tmp_path, fmt):
    """A copy of the run with issue 15's feasibility columns and summary tables added."""
    out = tmp_path / f"feasible-{fmt}"
    shutil.copytree(run_dir, out)
    (out / "report.html").unlink()
    res = read_table(out / "results.csv")
    t = res["t"]
    res["stability_margin"] = 0.05 + 0.01 * np.sin(t)
    res["m1_stability_margin"] = 0.06 + 0.01 * np.cos(t)
    res["zmp_margin_static"] = 0.04 + 0.0 * t
    res["mu_required"] = 0.2 + 0.05 * np.sin(t)
    for i in range(1, 9):
        res[f"leg{i}_friction_use"] = i / 10 + 0.0 * t
    import pyarrow as pa
    table = pa.table(res)
    if fmt == "parquet":
        (out / "results.csv").unlink()
        pq.write_table(table, out / "results.parquet")
    else:
        pacsv.write_csv(table, out / "results.csv")
    s = json.loads((out / "summary.json").read_text())
    s["feasibility"] = {
        "reach": {"pass": True, "worst": 0.0305, "time_s": 12.0, "leg": 6,
                  "first_failure_s": None},
        "friction": {"pass": False, "worst": 1.4, "time_s": 1.5, "leg": 3,
                     "first_failure_s": 1.25}}
    assert "actuators_by_type" in s            # the run's own (octopod.actuators)
    (out / "summary.json").write_text(json.dumps(s))
    return out


def test_feasibility_margins_and_tables_appear_when_present(run_dir, session, tmp_path):
    out = _fake_feasibility_run(run_dir, tmp_path, "parquet")     # a Parquet run, too
    assert main(["report", str(out)]) == 0
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "FAILS" in html and "1 of 2 checks pass" in html
    assert "actuators_by_type" in html and "long (1, 2, 7, 8)" in html and "positive work" in html
    d = on(session, out / "report.html")        # the same browser, now on this report
    names = d.execute_script("return document.getElementById('margins').data.map(t => t.name)")
    # the run's own m2_stability_margin and zmp_margin (issue 15), and the fake static column
    assert names == ["stability_margin", "m1_stability_margin", "m2_stability_margin",
                     "zmp_margin", "zmp_margin_static"]
    fr = d.execute_script("return document.getElementById('friction').data.map("
                          "t => [t.name, t.y[0]])")
    # the fake dynamic columns, and the run's own static ones (issue 15)
    assert [n for n, _ in fr] == ["mu_required", "mu_required_static", "leg1_friction_use",
                                  "leg1_friction_use_static"]
    assert dict(fr)["mu_required"] == pytest.approx(0.2)
    assert dict(fr)["leg1_friction_use"] == pytest.approx(0.1)
    from selenium.webdriver.support.ui import Select
    from selenium.webdriver.common.by import By
    Select(d.find_element(By.ID, "leg")).select_by_value("7")
    fr = d.execute_script("return document.getElementById('friction').data.map(t => t.name)")
    assert fr == ["mu_required", "mu_required_static", "leg7_friction_use",
                  "leg7_friction_use_static"]
    d.execute_script("window.octopodReport.show(5)")
    cursors = d.execute_script("return Array.from(document.querySelectorAll('.cursor'))"
                               ".map(c => +c.dataset.t)")
    assert len(cursors) == 4 and len(set(cursors)) == 1
    assert [e for e in logs(d) if e["level"] == "SEVERE"] == []


def test_no_console_errors(session):
    """Every page the session showed (the main report, the one with feasibility columns)."""
    severe = [e for e in logs(session) if e["level"] == "SEVERE"]
    assert severe == []


def test_rebuild_writes_only_the_report_atomically(run_dir, tmp_path):
    out = tmp_path / "again"
    shutil.copytree(run_dir, out)
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.iterdir()
              if p.is_file() and p.name != "report.html"}
    original = (out / "report.html").read_bytes()
    (out / "report.html").write_text("stale")
    r = subprocess.run([sys.executable, "-m", "octopod", "report", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert str(out / "report.html") in r.stdout and "MB" in r.stdout
    assert (out / "report.html").read_bytes() == original        # the same report again
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.iterdir()
             if p.is_file() and p.name != "report.html"}
    assert after == before                                       # nothing else touched or left
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(set(os.listdir(run_dir)))               # no temporary file left
    assert write_report(out) == out / "report.html"


@pytest.mark.parametrize("make", ["empty", "missing", "no-summary", "a-file"])
def test_report_on_a_folder_that_is_not_a_run_exits_2_naming_it(run_dir, tmp_path, make,
                                                                 capsys):
    target = tmp_path / f"not-a-run-{make}"
    if make == "empty":
        target.mkdir()
    elif make == "no-summary":
        shutil.copytree(run_dir, target)
        (target / "summary.json").unlink()
        old = (target / "report.html").read_bytes()
    elif make == "a-file":
        target.write_text("x")
    if make == "empty":     # the real command line once; the others in this process
        r = subprocess.run([sys.executable, "-m", "octopod", "report", str(target)],
                           capture_output=True, text=True)
        code, err = r.returncode, r.stderr
    else:
        code, err = main(["report", str(target)]), capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(target) in lines[0] and "not a run folder" in lines[0]
    assert "Traceback" not in err
    if make == "no-summary":
        assert "summary.json" in lines[0]
        assert (target / "report.html").read_bytes() == old    # an old report is left as it was
    assert not any(p.name.endswith(".partial") for p in tmp_path.rglob("*"))
    assert os.path.exists(target) == (make != "missing")


@pytest.mark.parametrize("summary", [
    [], 3, None, "x", {"feasibility": 3}, {"warnings": 5}, {"inputs": []},
    {"inputs": {"dynamics": [1]}}, {"actuators_by_type": "x"}, {"robot": 1},
    {"smallest_reach_margin": {"margin_m": "x"}},
    {"actuators_by_type": {}, "actuators": {"leg1_tau2": 3}},
    {"actuators_by_type": {"tau2": {"sets": {"long": 3}}}}])
def test_report_on_a_summary_of_the_wrong_shape_exits_2_naming_it(run_dir, tmp_path, summary,
                                                                   capsys):
    """A summary.json edited into the wrong shape (valid JSON) is one line naming it, exit 2,
    and the old report stays (it was an internal error: 'list' object has no attribute 'get')."""
    target = tmp_path / "run"
    shutil.copytree(run_dir, target)
    good = json.loads((target / "summary.json").read_text())
    old = (target / "report.html").read_bytes()
    data = {**good, **summary} if isinstance(summary, dict) else summary
    (target / "summary.json").write_text(json.dumps(data))
    assert main(["report", str(target)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert str(target / "summary.json") in lines[0] and "not a run's summary.json" in lines[0]
    assert (target / "report.html").read_bytes() == old


def test_the_results_file_is_the_one_the_run_wrote(tmp_path):
    """A folder holding both results.csv and results.parquet: the report reads the one its run
    wrote (by the marker); with no marker to tell, one line naming the folder (found by a new
    user's trial: the Parquet file of another run was taken silently)."""
    import json as _json
    from octopod.errors import InputError
    from octopod.report import _results_path
    from octopod.results import RUN_MARKER
    (tmp_path / "results.csv").write_text("t\n0\n")
    assert _results_path(tmp_path) == tmp_path / "results.csv"
    (tmp_path / "results.parquet").write_bytes(b"PAR1")
    (tmp_path / RUN_MARKER).write_text(_json.dumps({"files": ["results.csv", "summary.json"]}))
    assert _results_path(tmp_path) == tmp_path / "results.csv"
    (tmp_path / RUN_MARKER).unlink()
    with pytest.raises(InputError) as e:
        _results_path(tmp_path)
    assert "holds both results.csv and results.parquet" in str(e.value)
    assert str(tmp_path) in str(e.value) and "\n" not in str(e.value)
