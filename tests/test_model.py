"""The robot model: numbers read back against robot.md, and every rejection of the loader."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import octopod
from octopod.errors import ModelError
from octopod.model import GEOMETRY_KEYS, builtin_robot_path

SPEC = Path(__file__).resolve().parents[2] / "shared" / "spec" / "robot.md"
SPEC_COPY = Path(__file__).parent / "data" / "robot.md"


def spec_text():
    """robot.md from the shared specification beside the clone, else the copy in tests/data."""
    return (SPEC if SPEC.exists() else SPEC_COPY).read_text(encoding="utf-8")


def spec_tables():
    geometry, inertia = {}, {}
    for line in spec_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 9 and cells[0] in GEOMETRY_KEYS:
            geometry[cells[0]] = [float(c.replace("−", "-")) for c in cells[1:]]
        if len(cells) == 4 and (cells[0].startswith("module") or re.match(r"\di ", cells[0])):
            nums = lambda s: [float(x.replace("−", "-")) for x in re.findall(r"−?[\d.e-]+", s)]  # noqa
            inertia[cells[0]] = (float(cells[1]), nums(cells[2]), nums(cells[3]))
    return geometry, inertia


@pytest.fixture(scope="module")
def robot():
    return octopod.load_robot()


def test_geometry_matches_spec_table(robot):
    geometry, _ = spec_tables()
    assert set(geometry) == set(GEOMETRY_KEYS)
    for k, row in geometry.items():
        np.testing.assert_array_equal(robot.g(k), row, err_msg=k)


def test_inertia_matches_spec_with_long_short_sets_and_mirror_rule(robot):
    _, table = spec_tables()
    assert len(table) == 2 + 1 + 4 * 2   # modules, 3i (all), 4i-7i long and short
    for j in (1, 2):
        m, cg, t = table[f"module {j}"]
        assert robot.modules.mass[j - 1] == m
        np.testing.assert_array_equal(robot.modules.cg[j - 1], cg)
        np.testing.assert_array_equal(robot.modules.tensor[j - 1], np.reshape(t, (3, 3)))
    flip = np.array([[1, -1, 1], [-1, 1, -1], [1, -1, 1]])
    for body in ("3", "4", "5", "6", "7"):
        links = robot.links[f"body{body}"]
        for leg in range(1, 9):
            long = leg in (1, 2, 7, 8)
            key = f"{body}i (all)" if body == "3" else f"{body}i {'long' if long else 'short'}"
            m, cg, t = table[key]
            t = np.reshape(t, (3, 3))
            mirror = leg % 2 == 0
            cg = np.array(cg) * ([1, -1, 1] if mirror else 1)
            t = t * flip if mirror else t
            assert links.mass[leg - 1] == m, (body, leg)
            np.testing.assert_array_equal(links.cg[leg - 1], cg, err_msg=f"{body} {leg}")
            np.testing.assert_array_equal(links.tensor[leg - 1], t, err_msg=f"{body} {leg}")
    # the mirror rule really changes a right-side leg where it matters (body 6i)
    assert robot.links["body6"].cg[1, 1] == -robot.links["body6"].cg[0, 1] != 0
    assert robot.links["body6"].tensor[1, 0, 1] == -robot.links["body6"].tensor[0, 0, 1] != 0


def test_total_mass_and_sets(robot):
    assert robot.total_mass == pytest.approx(44.3, abs=0.05)
    assert list(np.flatnonzero(robot.long) + 1) == [1, 2, 7, 8]
    assert list(robot.module_of_leg) == [0, 0, 0, 0, 1, 1, 1, 1]
    np.testing.assert_array_equal(robot.s1, [-0.25, 0, 0])
    np.testing.assert_array_equal(robot.s2, [0.25, 0, 0])
    # the loop of every leg closes in a plane
    d = robot.g("d8") - robot.g("d11") + robot.g("d22")
    np.testing.assert_array_equal(d, 0)


def test_model_is_immutable(robot):
    with pytest.raises(ValueError):
        robot.g("d13")[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.height = 1.0


BASE = builtin_robot_path().read_text()


def _load_variant(tmp_path, old, new, count=1):
    assert old in BASE, old
    text = BASE.replace(old, new, count)
    p = tmp_path / "robot.toml"
    p.write_text(text)
    return lambda: octopod.load_robot(p), str(p)


@pytest.mark.parametrize("old,new,key,reason", [
    ("mass = 0.490708384705", "", "inertia.body3.long.mass", "missing key"),
    ("d13 = [0.15,", 'd13 = ["0.15",', "geometry.d13[0]", "expected a number"),
    ("height = 0.17", "height = 0.17\nheigth = 0.2", "stance.heigth", "unknown key"),
    ("d4  = [0.08,", "d4  = [nan,", "geometry.d4[0]", "not a finite number"),
    ("d4  = [0.08,", "d4  = [inf,", "geometry.d4[0]", "not a finite number"),
    ("mass = 1.390304111065", "mass = -1.0", "inertia.body7.long.mass", "mass must be > 0"),
    ("mass = 13.441031938177", "mass = 0", "inertia.module1.mass", "mass must be > 0"),
    # absurd magnitudes (found by a new user's trial: a 1e308 kg module or centre of mass made
    # the dynamics NaN, which `octopod check` passed as "ok")
    ("mass = 13.441031938177", "mass = 1e308", "inertia.module1.mass", "above 1e+06"),
    ("mass = 13.441031938177\ncg = [0.0, 0.0, 0.0]", "mass = 13.441031938177\ncg = [0.0, -2e6, 0.0]",
     "inertia.module1.cg[1]", "check the units"),
    ("[-8.94e-12, 0.00361641087543", "[-8.94e-10, 0.00361641087543", "inertia.body3.long.tensor",
     "not symmetric"),
    ("tensor = [[0.000015646823, 0.0, 0.000036699752]",
     "tensor = [[-0.000015646823, 0.0, 0.000036699752]", "inertia.body4.long.tensor",
     "not positive definite"),
    ("[0.000004763094, 0.0, 0.000683882127]]", "[0.000004763094, 0.0, 0.002]]", "inertia.body6.short.tensor",
     "triangle inequality"),
    ("d22 = [-0.01,", "d22 = [-0.02,", "geometry.d22[0]", "cannot close"),
    ("d20 = [0.15,", "d20 = [0.0,", "geometry.d20[0]", "link length of leg 1 must be > 0"),
    ("d14 = [0.2, 0.2, 0.143", "d14 = [0.2, 0.2, -0.143", "geometry.d14[2]",
     "link length of leg 3 must be > 0"),
    ("knee21 = 1", "knee21 = 2", "branches.knee21", "must be 1 or -1"),
    ("long = [1, 2, 7, 8]", "long = [1, 2, 7, 9]", "legs.long", "leg numbers"),
    ("module2 = [0.25, 0.0, 0.0]", "module2 = [0.25, 0.1, 0.0]", "spherical_joint.module2",
     "must be (a, 0, 0)"),
    ("dx  = [0.025, 0.025, -0.155, -0.155, 0.155, 0.155, -0.025, -0.025]",
     "dx  = [0.025, 0.025, -0.155, -0.155, 0.155, 0.155, -0.025]", "geometry.dx",
     "list of 8 numbers"),
])
def test_loader_rejections(tmp_path, old, new, key, reason):
    load, file = _load_variant(tmp_path, old, new)
    with pytest.raises(ModelError) as e:
        load()
    msg = str(e.value)
    assert file in msg and f"key '{key}'" in msg and reason in msg, msg
    assert e.value.key == key


def test_loader_file_errors(tmp_path):
    with pytest.raises(ModelError, match="robot file not found"):
        octopod.load_robot(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(ModelError, match=r"bad\.toml: not valid TOML"):
        octopod.load_robot(bad)


def test_user_file_loads_like_builtin(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text(BASE.replace("long_reach = 0.28", "long_reach = 0.27"))
    r = octopod.load_robot(p)
    assert r.source == str(p)
    assert r.neutral[0, 1] == pytest.approx(0.135 + 0.27)


def test_a_scenario_takes_the_stance_of_its_robot_file(tmp_path):
    from octopod.scenario import load_scenario, robot_for
    (tmp_path / "r.toml").write_text(BASE.replace("long_reach = 0.28", "long_reach = 0.27")
                                     .replace("height = 0.17", "height = 0.16"))
    (tmp_path / "s.toml").write_text('[robot]\nfile = "r.toml"\n')
    sc = load_scenario(tmp_path / "s.toml")
    assert (sc.long_reach, sc.short_reach, sc.height) == (0.27, 0.17, 0.16)
    robot = robot_for(sc)
    assert robot.neutral[0, 1] == pytest.approx(0.135 + 0.27) and robot.neutral[0, 2] == -0.16
    # ... unless the scenario says otherwise
    (tmp_path / "s.toml").write_text('[robot]\nfile = "r.toml"\n[stance]\nlong_reach = 0.26\n')
    assert robot_for(load_scenario(tmp_path / "s.toml")).neutral[1, 1] == pytest.approx(
        -0.135 - 0.26)
