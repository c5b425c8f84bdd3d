"""The immutable robot model (``robot.md``), loaded from a TOML file.

``load_robot()`` reads the built-in ``data/robot.toml``; ``load_robot(path)`` a user's file with the
same keys.  Every number is checked; a bad file raises :class:`~octopod.errors.ModelError` naming
the file, the key, the value and the reason.  Per-run data never lives here (model and data apart).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import ModelError

__all__ = ["Robot", "load_robot", "GEOMETRY_KEYS", "LINK_BODIES", "LEG_COUNT", "builtin_robot_path"]

LEG_COUNT = 8
GEOMETRY_KEYS = ("dx", "dy", "dz", "d3", "d4", "d5", "d7", "d8", "d10", "d11", "d13", "d14",
                 "d18", "d20", "d22")
#: lengths that must be strictly positive (links of the five-bar and the terminal link)
LENGTH_KEYS = ("d7", "d10", "d13", "d14", "d18", "d20")
#: the five links of every leg, by the thesis' body number
LINK_BODIES = ("body3", "body4", "body5", "body6", "body7")


def builtin_robot_path() -> Path:
    return Path(str(resources.files("octopod") / "data" / "robot.toml"))


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Inertia:
    """Masses (n,), centres of mass (n, 3) and inertia tensors about the CG (n, 3, 3)."""
    mass: np.ndarray
    cg: np.ndarray
    tensor: np.ndarray


@dataclass(frozen=True)
class Robot:
    """The robot of robot.md. Arrays are read-only; per-leg arrays have a leading axis of 8."""

    name: str
    source: str                     # file the model was read from
    text: str                       # the TOML text, written back as robot.toml with every run
    geometry: dict                  # key of GEOMETRY_KEYS -> (8,) array
    hip: np.ndarray                 # (8, 3) = (dx, dy, dz)
    module_of_leg: np.ndarray       # (8,) int, 0 for legs 1-4, 1 for legs 5-8
    long: np.ndarray                # (8,) bool
    s1: np.ndarray                  # (3,) spherical joint in module 1's frame
    s2: np.ndarray                  # (3,) spherical joint in module 2's frame
    height: float                   # nominal body height of the neutral stance
    long_reach: float               # neutral feet: distance out from the hip, long legs
    short_reach: float              # ... and short legs
    neutral: np.ndarray             # (8, 3) neutral foot positions in the module frame
    knee21: int
    knee9: int
    modules: Inertia                # (2,)
    links: dict = field(default_factory=dict)   # body name -> Inertia with (8,) leading axis

    def g(self, key: str) -> np.ndarray:
        """A geometry column, e.g. ``robot.g("d13")`` -> (8,)."""
        return self.geometry[key]

    @property
    def total_mass(self) -> float:
        return float(self.modules.mass.sum() + sum(b.mass.sum() for b in self.links.values()))


class _Reader:
    """Typed access to a parsed TOML table with messages that name file and key."""

    def __init__(self, data: dict, file: str, given=None):
        self.data, self.file = data, file
        self.given = given or {}            # dotted key -> its name where it was overridden

    def err(self, key, value, reason):
        for g, name in self.given.items():
            if key == g or key.startswith((g + "[", g + ".")):
                return ModelError(reason, file="command line", key=name + key[len(g):],
                                  value=value)
        return ModelError(reason, file=self.file, key=key, value=value)

    def get(self, key: str):
        node = self.data
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                raise self.err(key, None, "missing key")
            node = node[part]
        return node

    def number(self, key, value=None):
        v = self.get(key) if value is None else value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(key, v, f"expected a number, got {type(v).__name__}")
        if not math.isfinite(v):
            raise self.err(key, v, "not a finite number")
        return float(v)

    def vector(self, key, n):
        v = self.get(key)
        if not isinstance(v, list) or len(v) != n:
            raise self.err(key, v, f"expected a list of {n} numbers")
        return np.array([self.number(f"{key}[{i}]", x) for i, x in enumerate(v)])

    def matrix3(self, key):
        v = self.get(key)
        if not isinstance(v, list) or len(v) != 3 or any(not isinstance(r, list) or len(r) != 3
                                                          for r in v):
            raise self.err(key, v, "expected a 3 x 3 list of numbers")
        return np.array([[self.number(f"{key}[{i}][{j}]", x) for j, x in enumerate(r)]
                         for i, r in enumerate(v)])

    def legs(self, key):
        v = self.get(key)
        if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, int)
                                          or not 1 <= x <= LEG_COUNT for x in v) \
                or len(set(v)) != len(v):
            raise self.err(key, v, "expected a list of distinct leg numbers 1..8")
        return v

    def check_keys(self, key, allowed):
        table = self.data if key == "" else self.get(key)
        if not isinstance(table, dict):
            raise self.err(key, table, "expected a table")
        for k in table:
            if k not in allowed:
                name = f"{key}.{k}" if key else k
                raise self.err(name, None, f"unknown key (expected one of: {', '.join(allowed)})")


def _check_inertia(r: _Reader, key: str, mass, tensor):
    if mass <= 0:
        raise r.err(f"{key}.mass", mass, "mass must be > 0")
    if not np.allclose(tensor, tensor.T, rtol=0, atol=1e-12 * max(1.0, np.abs(tensor).max())):
        raise r.err(f"{key}.tensor", tensor.tolist(), "inertia tensor is not symmetric")
    ev = np.linalg.eigvalsh(tensor)
    if ev.min() <= 0:
        raise r.err(f"{key}.tensor", tensor.tolist(),
                    f"inertia tensor is not positive definite (eigenvalues {ev.tolist()})")
    d = np.diag(tensor)
    for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        if d[a] + d[b] < d[c] * (1 - 1e-12):
            raise r.err(f"{key}.tensor", tensor.tolist(),
                        "inertia tensor breaks the triangle inequality "
                        f"(I{'xyz'[a]} + I{'xyz'[b]} < I{'xyz'[c]})")


def neutral_stance(geometry, long, height, long_reach, short_reach) -> np.ndarray:
    """Neutral feet in the module frame (robot.md [decision]): straight out from the hip along ±y
    by the reach of the leg's set, at the hip's x, on the ground ``height`` below the CG."""
    side = np.where(np.arange(LEG_COUNT) % 2 == 0, 1.0, -1.0)   # odd legs (index even) left
    reach = np.where(long, long_reach, short_reach)
    return np.stack([geometry["dx"], geometry["dy"] + side * reach,
                     np.full(LEG_COUNT, -height)], -1)


def load_robot(path=None, overrides=None, override_names=None) -> Robot:
    """Load and validate a robot model (robot.md); the built-in one when ``path`` is None.
    ``overrides`` {"geometry.d14": [...], "stance.height": 0.16, ...}: dotted keys of the robot
    file set on the parsed TOML before anything is validated (as scenario overrides are); an
    error in one names the command line and ``override_names[key]`` (or the key).  With
    overrides, ``Robot.text`` is the TOML of the robot as overridden (written as robot.toml)."""
    if overrides:
        load_robot(path)                    # the file must be valid on its own, too
    p = builtin_robot_path() if path is None else Path(path)
    file = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError("robot file not found", file=file) from None
    except OSError as e:
        raise ModelError(f"cannot read robot file ({e.strerror})", file=file) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ModelError(f"not valid TOML ({e})", file=file) from None
    if overrides:
        import tomli_w

        from .scenario import apply_overrides
        data = apply_overrides(data, overrides)
        listed = ", ".join(f"{k} = {v!r}" for k, v in overrides.items())
        text = (f"# robot {file} with overrides: {listed}\n" + tomli_w.dumps(data))
    r = _Reader(data, file, {k: (override_names or {}).get(k, k) for k in (overrides or {})})

    r.check_keys("", ("name", "legs", "geometry", "spherical_joint", "stance", "branches",
                      "inertia"))
    name = r.get("name")
    if not isinstance(name, str):
        raise r.err("name", name, "expected a string")

    r.check_keys("legs", ("long", "mirror"))
    long_legs = r.legs("legs.long")
    mirror_legs = r.legs("legs.mirror")
    long = np.array([i + 1 in long_legs for i in range(LEG_COUNT)])
    mirror = np.array([i + 1 in mirror_legs for i in range(LEG_COUNT)])

    r.check_keys("geometry", GEOMETRY_KEYS)
    geometry = {k: r.vector(f"geometry.{k}", LEG_COUNT) for k in GEOMETRY_KEYS}
    for k in LENGTH_KEYS:
        bad = np.flatnonzero(geometry[k] <= 0)
        if bad.size:
            i = int(bad[0])
            raise r.err(f"geometry.{k}[{i}]", float(geometry[k][i]),
                        f"link length of leg {i + 1} must be > 0")
    closure = geometry["d8"] - geometry["d11"] + geometry["d22"]
    bad = np.flatnonzero(np.abs(closure) > 1e-12)
    if bad.size:
        i = int(bad[0])
        raise r.err(f"geometry.d22[{i}]", float(geometry["d22"][i]),
                    f"the loop of leg {i + 1} cannot close: d8 - d11 + d22 = {closure[i]:.6g} != 0")

    r.check_keys("spherical_joint", ("module1", "module2"))
    s1 = r.vector("spherical_joint.module1", 3)
    s2 = r.vector("spherical_joint.module2", 3)
    if s2[0] <= 0 or s2[1] != 0 or s2[2] != 0:
        raise r.err("spherical_joint.module2", s2.tolist(),
                    "must be (a, 0, 0) with a > 0: module 2 hangs behind the joint along its x axis")
    if s1[0] >= 0:
        raise r.err("spherical_joint.module1", s1.tolist(),
                    "x must be < 0: the joint is behind module 1's centre of mass")

    r.check_keys("stance", ("height", "long_reach", "short_reach"))
    height = r.number("stance.height")
    long_reach = r.number("stance.long_reach")
    short_reach = r.number("stance.short_reach")
    for k, v in (("stance.height", height), ("stance.long_reach", long_reach),
                 ("stance.short_reach", short_reach)):
        if v <= 0:
            raise r.err(k, v, "must be > 0")

    r.check_keys("branches", ("knee21", "knee9"))
    knees = {}
    for k in ("knee21", "knee9"):
        v = r.get(f"branches.{k}")
        if v not in (1, -1) or isinstance(v, bool):
            raise r.err(f"branches.{k}", v, "must be 1 or -1")
        knees[k] = int(v)

    r.check_keys("inertia", ("module1", "module2") + LINK_BODIES)
    mm, mc, mt = [], [], []
    for j in (1, 2):
        key = f"inertia.module{j}"
        r.check_keys(key, ("mass", "cg", "tensor"))
        m, c, t = r.number(f"{key}.mass"), r.vector(f"{key}.cg", 3), r.matrix3(f"{key}.tensor")
        _check_inertia(r, key, m, t)
        mm.append(m), mc.append(c), mt.append(t)
    modules = Inertia(_readonly(mm), _readonly(mc), _readonly(mt))

    links = {}
    flip = np.array([[1, -1, 1], [-1, 1, -1], [1, -1, 1]], dtype=float)
    for body in LINK_BODIES:
        r.check_keys(f"inertia.{body}", ("long", "short"))
        sets = {}
        for kind in ("long", "short"):
            key = f"inertia.{body}.{kind}"
            r.check_keys(key, ("mass", "cg", "tensor"))
            m, c, t = r.number(f"{key}.mass"), r.vector(f"{key}.cg", 3), r.matrix3(f"{key}.tensor")
            _check_inertia(r, key, m, t)
            sets[kind] = (m, c, t)
        masses, cgs, tensors = [], [], []
        for i in range(LEG_COUNT):
            m, c, t = sets["long" if long[i] else "short"]
            if mirror[i]:
                c = c * np.array([1.0, -1.0, 1.0])
                t = t * flip
            masses.append(m), cgs.append(c), tensors.append(t)
        links[body] = Inertia(_readonly(masses), _readonly(cgs), _readonly(tensors))

    hip = np.stack([geometry["dx"], geometry["dy"], geometry["dz"]], -1)
    neutral = neutral_stance(geometry, long, height, long_reach, short_reach)

    return Robot(
        name=name, source=file, text=text,
        geometry={k: _readonly(v) for k, v in geometry.items()},
        hip=_readonly(hip), module_of_leg=np.repeat([0, 1], 4), long=long,
        s1=_readonly(s1), s2=_readonly(s2), height=height, long_reach=long_reach,
        short_reach=short_reach, neutral=_readonly(neutral),
        knee21=knees["knee21"], knee9=knees["knee9"], modules=modules, links=links,
    )
