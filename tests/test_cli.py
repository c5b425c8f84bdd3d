"""The command line end to end (interfaces.md): the default run, its files and figures, the other
subcommands, and bad input (exit 2, one message, no traceback, no output folder)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib

import matplotlib.image as mpimg
import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from octopod import ANGLES
from octopod.cli import main
from octopod.figures import figure_names, make_figures
from octopod.model import builtin_robot_path
from octopod.pipeline import reaction_columns, result_columns
from octopod.scenario import default_scenario_path

from helpers import assert_results_finite


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "default"
    assert main(["run", "--rate", "5", "--out", str(out)]) == 0
    return out


def read_table(path):
    t = pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)
    return {k: np.asarray(v) for k, v in t.to_pydict().items()}


def test_default_run_writes_every_file_and_column(default_run):
    out = default_run
    for name in ("results.csv", "reactions.csv", "summary.json", "scenario.toml", "robot.toml"):
        assert (out / name).is_file(), name
    res = read_table(out / "results.csv")
    # the columns of interfaces.md, spelled out from the spec (not from the code that writes them),
    # present and in the spec's order
    angles = (2, 6, 9, 12, 15, 16, 17, 19, 21)
    spec = ["t"] + [f"m{j}_{p}{d}" for d in ("", "_d", "_dd") for j in (1, 2)
                    for p in ("x", "y", "z", "psi", "theta", "phi")]
    spec += [f"leg{i}_q{k}{d}" for i in range(1, 9) for k in angles for d in ("", "_d", "_dd")]
    spec += [f"leg{i}_foot_{c}{d}" for i in range(1, 9) for d in ("", "_d", "_dd") for c in "xyz"]
    spec += [f"leg{i}_contact" for i in range(1, 9)]
    dyn = [f"leg{i}_tau{k}" for i in range(1, 9) for k in (2, 6, 19)]
    dyn += [f"leg{i}_grf_{c}" for i in range(1, 9) for c in "xyz"] + [f"sph_f{c}" for c in "xyz"]
    spec += dyn + [f"{c}_static" for c in dyn]
    assert len(spec) == 1 + 36 + 216 + 72 + 8 + 2 * 51
    cols = list(res)
    assert [c for c in cols if c in set(spec)] == spec
    assert cols == result_columns("both")           # the writer keeps the pipeline's order
    assert len(res["t"]) == 201 and res["t"][-1] == 40.0
    assert_results_finite(res)     # friction use empty exactly in swing (issue 15)
    for i in range(1, 9):
        for k in ANGLES:
            assert f"leg{i}_{k}_dd" in res
        for c in ("tau2", "tau6", "tau19", "grf_x", "grf_y", "grf_z"):
            assert f"leg{i}_{c}" in res and f"leg{i}_{c}_static" in res
    assert {"sph_fx", "sph_fz_static", "m2_phi_dd", "leg8_foot_z_dd"} <= set(res)
    assert (sum(res[f"leg{i}_contact"] for i in range(1, 9)) == 6).all()
    reac = read_table(out / "reactions.csv")
    assert list(reac) == reaction_columns("both")
    assert all(np.isfinite(v).all() for v in reac.values())
    # the torque is the moment of the parent on the child about the joint axis
    np.testing.assert_array_equal(reac["leg3_j6_my"], res["leg3_tau6"])
    np.testing.assert_array_equal(reac["leg5_foot_fz_static"], res["leg5_grf_z_static"])
    # scenario.toml is the resolved scenario and loads again; robot.toml is the model used
    sc = tomllib.loads((out / "scenario.toml").read_text())
    assert sc["sampling"]["rate"] == 5.0 and sc["gait"]["stride"] > 0 and sc["path"]["x"] == "gamma"
    assert (out / "robot.toml").read_text() == builtin_robot_path().read_text()
    assert main(["check", str(out / "scenario.toml")]) == 0


def test_summary_has_the_peaks_per_actuator(default_run):
    s = json.loads((default_run / "summary.json").read_text())
    assert len(s["actuators"]) == 24
    for key, a in s["actuators"].items():
        for mode in ("dynamic", "static"):
            assert a[mode]["peak_abs_torque_Nm"] >= a[mode]["rms_torque_Nm"] >= 0
            assert a[mode]["peak_mechanical_power_W"] >= 0
        assert a["peak_abs_rate_rad_s"] >= 0
    res = read_table(default_run / "results.csv")
    assert s["actuators"]["leg2_tau19"]["dynamic"]["peak_abs_torque_Nm"] == \
        pytest.approx(np.abs(res["leg2_tau19"]).max())
    assert set(s["gait_events"]) == {f"leg{i}" for i in range(1, 9)}
    assert all(e["touchdown_s"] > e["lift_off_s"] for ev in s["gait_events"].values() for e in ev)
    assert min(s["reach_margin_min_m"].values()) > 0.01
    assert s["smallest_reach_margin"]["margin_m"] == min(s["reach_margin_min_m"].values())
    for stage in ("path and poses", "gait and feet", "joint kinematics", "dynamics", "results",
                  "figures"):
        assert s["stage_seconds"][stage] >= 0


def test_figures_show_what_they_should(default_run):
    folder = default_run / "figures"
    data = read_table(default_run / "results.csv")
    names = figure_names(data)
    assert len(names) == 27 + 6 + 2 + 2 + 4      # + the 4 feasibility figures (issue 15)
    # each time-series figure also zoomed to one gait cycle, and the torque-speed figures
    every = figure_names(data, cycle=True)
    assert len(every) == 2 * (27 + 6 + 2 + 1) + 1 + 4
    assert sorted(p.name for p in folder.glob("*.png")) == sorted(
        every + [f"torque_speed_tau{k}.png" for k in (2, 6, 19)])
    figs = make_figures(data)
    for k in ANGLES:
        for suffix, unit in (("", "[rad]"), ("_d", "[rad/s]"), ("_dd", "[rad/s²]")):
            ax = figs[f"{k}{suffix}.png"].axes[0]
            lines = ax.get_lines()
            assert len(lines) == 8
            assert [ln.get_linestyle() for ln in lines] == ["-"] * 4 + ["--"] * 4
            assert ax.get_xlabel() == "t [s]" and ax.get_ylabel().endswith(unit)
            assert f"θ{k[1:]}" in ax.get_title()
            assert [t.get_text() for t in ax.get_legend().get_texts()] == \
                [f"leg {i}" for i in range(1, 9)]
            np.testing.assert_array_equal(lines[4].get_ydata(), data[f"leg5_{k}{suffix}"])
    for mode in ("dynamic", "static"):
        ax = figs[f"tau6_{mode}.png"].axes[0]
        assert ax.get_ylabel() == "τ6 [N·m]" and len(ax.get_lines()) == 8 and mode in ax.get_title()
        assert [a.get_ylabel() for a in figs[f"grf_{mode}.png"].axes] == ["Fx [N]", "Fy [N]",
                                                                          "Fz [N]"]
    gait = figs["gait.png"].axes[0]
    assert len(gait.collections) == 8
    # the PNGs hold drawn pictures, not blank canvases
    for name in ("q6.png", "tau19_dynamic.png", "gait.png", "path.png"):
        img = mpimg.imread(folder / name)
        assert img.shape[0] > 300 and img.shape[1] > 600
        assert img[..., :3].std() > 0.05


def test_parquet_and_no_plots(tmp_path):
    out = tmp_path / "pq"
    assert main(["run", "--rate", "2", "--format", "parquet", "--no-plots", "--out", str(out),
                 "--jobs", "1"]) == 0
    res = read_table(out / "results.parquet")
    assert list(res) == result_columns("both") and len(res["t"]) == 81
    assert read_table(out / "reactions.parquet")["leg1_j21_fx"].shape == (81,)
    assert not (out / "figures").exists()          # no figures, no folder


def test_static_mode_writes_only_static_columns(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text('name = "st"\n[dynamics]\nmode = "static"\n[sampling]\nrate = 2.0\n')
    out = tmp_path / "o"
    assert main(["run", str(sc), "--out", str(out), "--no-plots"]) == 0
    res = read_table(out / "results.csv")
    assert "leg1_tau2_static" in res and "leg1_tau2" not in res


def test_init_check_and_system(tmp_path, capsys):
    f = tmp_path / "mine.toml"
    assert main(["init", str(f)]) == 0
    assert f.read_text().startswith("# octopod scenario")
    assert '\nname = "mine"' in f.read_text()        # its own runs/mine/, not the default's
    assert main(["check", str(f), "--rate", "5"]) == 0
    assert "ok:" in capsys.readouterr().out
    npz = tmp_path / "sys.npz"
    assert main(["system", str(f), "--time", "20.004", "--out", str(npz)]) == 0
    z = np.load(npz)
    assert z["A"].shape == (309, 342) and z["b"].shape == (309,) and z["x"].shape == (342,)
    assert len(z["rows"]) == 309 and len(z["cols"]) == 342 and float(z["t"]) == 20.0
    assert np.abs(z["A"] @ z["x"] - z["b"]).max() < 1e-9
    assert np.linalg.matrix_rank(z["A"]) == 309
    # an existing file is overwritten only with --force (issue 9)
    before = npz.read_bytes()
    assert main(["system", str(f), "--time", "20", "--static", "--out", str(npz)]) == 2
    assert npz.read_bytes() == before
    assert main(["system", str(f), "--time", "20", "--static", "--out", str(npz),
                 "--force"]) == 0
    zs = np.load(npz)
    assert not np.allclose(zs["b"], z["b"])
    assert main(["init", str(f)]) == 2                    # no overwrite without --force
    assert main(["init", str(f), "--force"]) == 0


def _bad_robot(tmp_path):
    p = tmp_path / "bad-robot.toml"
    p.write_text(builtin_robot_path().read_text().replace("mass = 1.390304111065", "mass = -1.0"))
    return p.name


BAD = [
    ("unknown key", "[gait]\nstrid = 0.1\n", "gait.strid", "unknown key"),
    ("wrong type", "[path]\nduration = \"40\"\n", "path.duration", "expected a number"),
    ("negative duration", "[path]\nduration = -4.0\n", "path.duration", "must be > 0"),
    ("zero rate", "[sampling]\nrate = 0\n", "sampling.rate", "must be > 0"),
    ("one sample", "[path]\nduration = 1.0\n[sampling]\nrate = 0.5\n", "sampling.rate",
     "fewer than two samples; sampling.rate >= 1 Hz gives two"),
    ("unparsable toml", "[path\nx = 1\n", None, "not valid TOML"),
    ("hostile expression", "[surface]\nf = \"__import__('os').system('x')\"\n", "surface.f",
     "not an allowed function"),
    ("path off the surface", "[surface]\nf = \"z - 0.2*x\"\n[path]\nz = \"0\"\n", "path.z",
     "leaves the surface"),
    ("unreachable foothold", "[stance]\nlong_reach = 0.5\n", None, "out of reach by"),
    ("missing robot file", "[robot]\nfile = \"nope.toml\"\n", None, "robot file not found"),
    ("bad robot file", "[robot]\nfile = \"{bad}\"\n", "inertia.body7.long.mass", "mass must be > 0"),
    ("bad gait order", "[gait]\norder = [[1, 5], [2, 6], [3, 7], [3, 8]]\n", "gait.order",
     "every leg exactly once"),
    ("gamma interval", "[path]\ngamma = [2.0, 1.0]\n", "path.gamma", "gamma1 must be greater"),
    ("bad mode", "[dynamics]\nmode = \"quasi\"\n", "dynamics.mode", "expected one of"),
    ("negative height", "[body]\nheight = -0.1\n", "body.height", "must be > 0"),
    ("unknown table", "[gaits]\nstride = 0.1\n", "gaits", "unknown key"),
    ("no module-2 pose", "[path]\nx = \"0.2*cos(gamma)\"\ny = \"0.2*sin(gamma)\"\n", "path",
     "module 2 cannot be placed"),
]


@pytest.mark.parametrize("what,text,key,reason", BAD, ids=[b[0] for b in BAD])
def test_bad_scenarios_exit_2_with_one_message(tmp_path, capsys, what, text, key, reason):
    text = text.replace("{bad}", _bad_robot(tmp_path))
    sc = tmp_path / "scenario.toml"
    sc.write_text(text)
    out = tmp_path / "new" / "out"
    assert main(["run", str(sc), "--out", str(out), "--no-plots", "--rate", "2"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.count("octopod: error:") == 1, err
    assert reason in err, err
    if key is not None:
        assert f"key '{key}'" in err, err
    assert str(sc) in err or "robot" in what or "foothold" in what, err
    if what == "unreachable foothold":
        assert "leg 1" in err and "t = 0.0000 s" in err
    assert not out.exists() and not out.parent.exists()      # not even the folder above it
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.")]  # no partial folder


def test_command_line_errors_exit_2(tmp_path, capsys):
    cases = [
        (["run", str(tmp_path / "missing.toml")], "scenario file not found"),
        (["run", "--rate", "0"], "--rate"),
        (["run", "--out", str(tmp_path / "file.txt" / "out")], "cannot write the output folder"),
        (["check", str(tmp_path / "missing.toml")], "not found"),
        (["system", "--time", "99", "--out", str(tmp_path / "s.npz"),
          str(default_scenario_path())], "--time"),
        (["system", "--time", "nan", "--out", str(tmp_path / "s.npz"),
          str(default_scenario_path())], "--time"),
        (["system", "--time", "1", "--out", str(tmp_path / "no" / "s.npz"),
          str(default_scenario_path())], "cannot write"),
        (["init", str(tmp_path / "no" / "x.toml")], "cannot write"),
    ]
    (tmp_path / "file.txt").write_text("x")
    for argv, text in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert text in err and "Traceback" not in err, err
    assert not (tmp_path / "s.npz").exists()


def test_console_script_exit_codes_and_debug(tmp_path):
    """The installed entry point: exit 2 without a traceback, --debug shows one."""
    sc = tmp_path / "bad.toml"
    sc.write_text("[path]\nduration = 0\n")
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "octopod", "run", str(sc), "--out", str(tmp_path / "o")]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert p.returncode == 2 and "Traceback" not in p.stderr and "path.duration" in p.stderr
    p = subprocess.run(cmd + ["--debug"], capture_output=True, text=True, env=env)
    assert p.returncode == 2 and "Traceback" in p.stderr
    p = subprocess.run([sys.executable, "-m", "octopod", "run", "--format", "xls"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "invalid choice" in p.stderr


def test_progress_only_on_a_terminal(capsys):
    from octopod.cli import Progress
    Progress(False)("working", done=True)
    assert capsys.readouterr().err == ""
    p = Progress(True)
    p("dynamics: 50 %")
    p("dynamics: done", done=True)
    err = capsys.readouterr().err
    assert "dynamics: 50 %" in err and err.endswith("dynamics: done\n") and "\r" in err


def test_angles_stay_continuous_across_chunks(tmp_path):
    """A circle turns the modules' heading φ through ±π in the second of two chunks."""
    sc = tmp_path / "circle.toml"
    sc.write_text('name = "circle"\n[surface]\nf = "z"\n[path]\nx = "1.2*cos(gamma)"\n'
                  'y = "1.2*sin(gamma)"\ngamma = [0.0, 2.0]\nduration = 30.0\n'
                  '[sampling]\nrate = 20.0\n')
    out = tmp_path / "o"
    assert main(["run", str(sc), "--out", str(out), "--no-plots", "--jobs", "2"]) == 0
    res = read_table(out / "results.csv")
    assert len(res["t"]) > 512
    phi = res["m1_phi"]
    assert phi.min() < np.pi < phi.max()               # it really passes π ...
    for key in ("m1_phi", "m2_phi", "leg1_q2", "leg5_q17"):
        assert np.abs(np.diff(res[key])).max() < 1.0, key   # ... without a 2π jump


def test_an_error_in_a_worker_process_is_still_one_message_and_exit_2(tmp_path, capsys):
    sc = tmp_path / "far.toml"
    sc.write_text("[stance]\nlong_reach = 0.5\n[sampling]\nrate = 60.0\n")     # 2401 samples
    out = tmp_path / "o"
    assert main(["run", str(sc), "--out", str(out), "--no-plots", "--jobs", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("octopod: error:") == 1 and "Traceback" not in err
    assert "leg 1, sample 0 (t = 0.0000 s)" in err and "out of reach by" in err
    assert not out.exists()
