"""The immutable robot model (``robot.md``), loaded from a TOML file.

``load_robot()`` reads the built-in ``data/robot.toml``; ``load_robot(path)`` a user's file with the
same keys.  Every number is checked; a bad file raises :class:`~octopod.errors.ModelError` naming
the file, the key, the value and the reason.  Per-run data never lives here (model and data apart).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import ModelError

__all__ = ["Robot", "load_robot", "GEOMETRY_KEYS", "LINK_BODIES", "LEG_COUNT", "builtin_robot_path",
           "Limits", "ActuatorLimits", "ACTUATORS", "ACTUATOR_LIMIT_KEYS", "ANGLE_NAMES",
           "MODULE_COUNT", "LegJoint", "LEG_TREE", "LEG_FRAMES", "LEG_LOOP"]

#: legs (robot.md): the one place the count is written; everything else takes it from the Robot
#: (``Robot.n_legs``) or from sizes derived from it (``dynamics.Sizes``)
LEG_COUNT = 8
#: modules, joined by the spherical joint; the legs are split evenly, module 1 first (robot.md)
MODULE_COUNT = 2
#: relative round-off allowed in the robot file's checks (tensor symmetry, triangle inequality)
MODEL_RTOL = 1e-12
#: |d8 − d11 + d22| above this [m]: the five-bar's two branches are not in one plane
PLANAR_TOL = 1e-12
#: the least distance [m] of module 2's centre of mass behind the spherical joint (a micrometre:
#: module 2 is placed on the path that far behind the joint, found by a search that cannot
#: tell 1e-20 m from 0)
MIN_JOINT_OFFSET = 1e-6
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


#: the three actuators of every leg (the generalized forces on θ2, θ6, θ19)
ACTUATORS = ("tau2", "tau6", "tau19")
#: the keys of a [limits.<actuator>] table, joint side, SI (N·m, rad/s)
ACTUATOR_LIMIT_KEYS = ("peak_torque", "rms_torque", "max_speed", "stall_torque", "no_load_speed")
#: the nine angles of every leg, for [limits.angles]
ANGLE_NAMES = ("q2", "q6", "q9", "q12", "q15", "q16", "q17", "q19", "q21")


class FrozenDict(dict):
    """A read-only dict (the tables of a frozen model); pickles as itself."""

    def _readonly(self, *a, **k):
        raise TypeError("the robot model is read-only")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _readonly

    def __reduce__(self):
        return (FrozenDict, (dict(self),))


@dataclass(frozen=True)
class ActuatorLimits:
    """The limits of one actuator type, per leg (8,) read-only arrays; NaN where not given.
    ``peak_torque``, ``rms_torque`` [N·m], ``max_speed`` [rad/s], and the DC-motor line from
    ``stall_torque`` [N·m] at rest to ``no_load_speed`` [rad/s] at zero torque."""
    peak_torque: np.ndarray
    rms_torque: np.ndarray
    max_speed: np.ndarray
    stall_torque: np.ndarray
    no_load_speed: np.ndarray

    def get(self, key: str) -> np.ndarray:
        return getattr(self, key)


@dataclass(frozen=True)
class Limits:
    """The optional ``[limits]`` table of a robot file (issue 11): actuator limits by actuator
    name (only those given) and joint-angle ranges ``{"q6": (lo, hi)}`` (rad, every leg)."""
    actuators: dict = field(default_factory=FrozenDict)     # "tau19" -> ActuatorLimits
    angles: dict = field(default_factory=FrozenDict)        # "q6" -> (lo, hi)

    def __bool__(self):
        return bool(self.actuators or self.angles)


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
    limits: Limits = field(default_factory=Limits)   # the optional [limits] table (issue 11)

    def g(self, key: str) -> np.ndarray:
        """A geometry column, e.g. ``robot.g("d13")`` -> (8,)."""
        return self.geometry[key]

    @property
    def n_legs(self) -> int:
        """Number of legs (robot.md: 8)."""
        return len(self.module_of_leg)

    @property
    def n_modules(self) -> int:
        """Number of modules (robot.md: 2, joined by the spherical joint)."""
        return int(self.module_of_leg.max()) + 1

    @property
    def legs_of_module(self) -> tuple:
        """Per module, the indices (0-based) of its legs: ((0, 1, 2, 3), (4, 5, 6, 7))."""
        return tuple(tuple(int(i) for i in np.flatnonzero(self.module_of_leg == j))
                     for j in range(self.n_modules))

    def leg_offset(self, frame: str) -> np.ndarray:
        """(8, 3): the origin of ``frame`` in its parent's axes (:data:`LEG_TREE`), per leg."""
        return _offset(self, LEG_FRAMES[frame].offset)

    def loop_offset(self) -> np.ndarray:
        """(8, 3): frame 21's origin in frame 12's axes when the loop is closed (R21 = R12):
        the loop point of :data:`LEG_LOOP` less frame 22's offset, (d13, d22, 0)."""
        return _offset(self, LEG_LOOP.point) - self.leg_offset(LEG_LOOP.closes)

    @property
    def span(self) -> float:
        """The farthest any foot can be from its module's centre of mass [m]: the hip's distance
        plus every length of the leg (robot.md, "Frames and transformation chain"), the largest
        over the legs.  An upper bound, not the reach: a scenario that puts a foot farther (a
        body height, a reach, a swing height beyond it) cannot be walked (trust 11: a body
        height of 1e308 m was "out of reach by inf mm")."""
        lengths = sum(np.abs(self.g(k)) for k in GEOMETRY_KEYS if k not in ("dx", "dy", "dz"))
        return float(np.max(np.linalg.norm(self.hip, axis=1) + lengths))

    @property
    def total_mass(self) -> float:
        return float(self.modules.mass.sum() + sum(b.mass.sum() for b in self.links.values()))


class _Reader:
    """Typed access to a parsed TOML table with messages that name file and key."""

    def __init__(self, data: dict, file: str, given=None, source="load_robot"):
        self.data, self.file = data, file
        self.given = given or {}            # dotted key -> its name where it was overridden
        self.source = source                # what gave the overrides (named by their errors)

    def err(self, key, value, reason):
        for g, name in self.given.items():
            if key == g or key.startswith((g + "[", g + ".")):
                return ModelError(reason, file=self.source, key=name + key[len(g):],
                                  value=value)
        for g, name in self.given.items():
            if g.startswith(key + "."):
                # a table an override made (its key unknown, or not a table): the override's
                # name (trust 11: "\x1b[0mgeometry.d14" was blamed on the robot file)
                return ModelError(reason, file=self.source, key=name, value=value)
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
        from .limits import MAX_ROBOT_NUMBER
        if abs(v) > MAX_ROBOT_NUMBER:
            raise self.err(key, v, f"|value| is above {MAX_ROBOT_NUMBER:g}, far outside any robot "
                           "of this kind (SI units: m, kg, kg m^2, N m, rad/s): check the units")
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
            raise self.err(key, v, f"expected a list of distinct leg numbers 1..{LEG_COUNT}")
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
    if not np.allclose(tensor, tensor.T, rtol=0, atol=MODEL_RTOL * max(1.0, np.abs(tensor).max())):
        raise r.err(f"{key}.tensor", tensor.tolist(), "inertia tensor is not symmetric")
    ev = np.linalg.eigvalsh(tensor)
    if ev.min() <= 0:
        raise r.err(f"{key}.tensor", tensor.tolist(),
                    f"inertia tensor is not positive definite (eigenvalues {ev.tolist()})")
    d = np.diag(tensor)
    for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        if d[a] + d[b] < d[c] * (1 - MODEL_RTOL):
            raise r.err(f"{key}.tensor", tensor.tolist(),
                        "inertia tensor breaks the triangle inequality "
                        f"(I{'xyz'[a]} + I{'xyz'[b]} < I{'xyz'[c]})")


def read_toml_once(path, what, error):
    """``(data, raw)``: the parsed TOML of ``path`` and the bytes it was parsed from, the file
    read once (trust 11: the robot file was parsed, then read again for ``robot.toml``, and a
    sweep file parsed, then read again for the sweep folder's copy, so an edit in between was
    copied but not run); every check and message :func:`~octopod.limits.read_toml_file`'s."""
    from .limits import read_toml_file
    return read_toml_file(path, what, error, raw=True)


def empty_path_error(path, what, error, default):
    """An empty path (``octopod check ""``, an empty variable in a script; trust 11: "'.': not a
    regular file") said as such: ``error`` naming it, or None for a path that is not empty."""
    if path is None or os.fspath(path) != "":
        return None
    return error(f"an empty path is no {what} file (an empty variable?): give the file's path, "
                 f"or none for {default}", file='""')


def neutral_stance(geometry, long, height, long_reach, short_reach) -> np.ndarray:
    """Neutral feet in the module frame (robot.md [decision]): straight out from the hip along ±y
    by the reach of the leg's set, at the hip's x, on the ground ``height`` below the CG."""
    n_legs = len(long)
    side = np.where(np.arange(n_legs) % 2 == 0, 1.0, -1.0)   # odd legs (index even) left
    reach = np.where(long, long_reach, short_reach)
    return np.stack([geometry["dx"], geometry["dy"] + side * reach,
                     np.full(n_legs, -height)], -1)


def load_robot(path=None, overrides=None, override_names=None,
               override_source="load_robot") -> Robot:
    """Load and validate a robot model (robot.md); the built-in one when ``path`` is None.
    ``overrides`` {"geometry.d14": [...], "stance.height": 0.16, ...}: dotted keys of the robot
    file set on the parsed TOML before anything is validated (as scenario overrides are); an
    error in one names ``override_source`` (what gave them: this library call, or
    ``load_scenario`` for its ``robot_overrides``, or a sweep's "design"; the command line sets
    no robot key) and ``override_names[key]`` (or the key).  With
    overrides, ``Robot.text`` is the TOML of the robot as overridden (written as robot.toml)."""
    # the library's arguments checked (trust 11: a number as the path was a TypeError, a list
    # of overrides an AttributeError, an ndarray or None a TypeError of the TOML writer)
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise ModelError("expected a robot file's path or None (the built-in robot)",
                         file="load_robot", key="path", value=type(path).__name__)
    if override_names is not None and not (isinstance(override_names, dict) and all(
            isinstance(k, str) and isinstance(v, str) for k, v in override_names.items())):
        raise ModelError("expected None or a dict of strings (the names the errors give the "
                         "overrides)", file="load_robot", key="override_names",
                         value=type(override_names).__name__)
    if not isinstance(override_source, str):
        raise ModelError("expected a string (what gave the overrides)", file="load_robot",
                         key="override_source", value=type(override_source).__name__)
    from .scenario import ROBOT_EXAMPLE, plain_overrides
    overrides = plain_overrides(overrides, "overrides", "load_robot", override_names,
                                ModelError, given=override_source, example=ROBOT_EXAMPLE)
    empty = empty_path_error(path, "robot", ModelError, "the built-in robot")
    if empty is not None:
        raise empty
    if overrides:
        load_robot(path)                    # the file must be valid on its own, too
    p = builtin_robot_path() if path is None else Path(path)
    file = str(p)
    # a regular UTF-8 TOML file of bounded size, every number finite (limits.py, issue 9),
    # read once: robot.toml is the text the model was parsed from (trust 11)
    data, raw = read_toml_once(p, "robot", ModelError)
    # (newlines as read_text read them, universal: the text a sweep's design hash takes)
    text = raw.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    if overrides:
        from .limits import check_numbers
        from .scenario import apply_overrides
        data = apply_overrides(data, overrides)
    r = _Reader(data, file, {k: (override_names or {}).get(k, k) for k in (overrides or {})},
                override_source)
    if overrides:
        # (every number finite, as the file's own: trust 11, an integer 10**400 was an
        # OverflowError)
        check_numbers(data, r.err)

    r.check_keys("", ("name", "legs", "geometry", "spherical_joint", "stance", "branches",
                      "inertia", "limits"))
    name = r.get("name")
    if not isinstance(name, str):
        raise r.err("name", name, "expected a string")
    from .errors import has_control
    if has_control(name):
        # (shown by the report and written to summary.json: one line, as a scenario's name;
        # trust 11)
        raise r.err("name", name, "must not contain control characters (a newline, a tab): "
                    "give the robot a name of one line")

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
    bad = np.flatnonzero(np.abs(closure) > PLANAR_TOL)
    if bad.size:
        i = int(bad[0])
        raise r.err(f"geometry.d22[{i}]", float(geometry["d22"][i]),
                    f"the loop of leg {i + 1} cannot close: d8 - d11 + d22 = {closure[i]:.6g} != 0")

    r.check_keys("spherical_joint", ("module1", "module2"))
    s1 = r.vector("spherical_joint.module1", 3)
    s2 = r.vector("spherical_joint.module2", 3)
    if s2[0] < MIN_JOINT_OFFSET or s2[1] != 0 or s2[2] != 0:
        # (a > 0 but 1e-20 m was taken, and module 2 then "could not be placed" on the
        # scenario's path, which was blamed: trust 11)
        raise r.err("spherical_joint.module2", s2.tolist(),
                    f"must be (a, 0, 0) with a >= {MIN_JOINT_OFFSET:g} m: module 2 hangs "
                    "behind the joint along its x axis")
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
    limits = _read_limits(r, long)
    if overrides:
        # written once every value is checked (trust 11: a value the TOML writer cannot take,
        # None, was its TypeError before the check that refuses it)
        import tomli_w
        listed = ", ".join(f"{k} = {v!r}" for k, v in overrides.items())
        text = (f"# robot {file} with overrides: {listed}\n" + tomli_w.dumps(data))

    return Robot(
        name=name, source=file, text=text,
        geometry={k: _readonly(v) for k, v in geometry.items()},
        hip=_readonly(hip), long=long,
        module_of_leg=np.repeat(np.arange(MODULE_COUNT), LEG_COUNT // MODULE_COUNT),
        s1=_readonly(s1), s2=_readonly(s2), height=height, long_reach=long_reach,
        short_reach=short_reach, neutral=_readonly(neutral),
        knee21=knees["knee21"], knee9=knees["knee9"], modules=modules, links=links,
        limits=limits,
    )


def _read_limits(r: _Reader, long: np.ndarray) -> Limits:
    """The optional ``[limits]`` table (issue 11), joint side, SI::

        [limits.tau19]            # every leg's τ19 actuator
        peak_torque = 12.0        # N·m, |τ| at any sample
        rms_torque = 5.0          # N·m, RMS over the run (continuous rating)
        max_speed = 6.0           # rad/s, |θ̇| at any sample
        stall_torque = 15.0       # optional DC-motor line: |τ|/stall + |θ̇|/no_load <= 1
        no_load_speed = 8.0       # (both or neither)
        [limits.tau19.short]      # optional: keys that differ for the short legs (or .long)
        peak_torque = 6.0
        [limits.angles]           # rad, every leg
        q6 = [-1.0, 1.0]

    Every key is optional; a given number must be finite and > 0, an angle range two finite
    numbers lo < hi."""
    if "limits" not in r.data:
        return Limits()
    r.check_keys("limits", ACTUATORS + ("angles",))
    actuators = {}
    for act in ACTUATORS:
        if act not in r.get("limits"):
            continue
        key = f"limits.{act}"
        r.check_keys(key, ACTUATOR_LIMIT_KEYS + ("long", "short"))
        base = {}
        for k in ACTUATOR_LIMIT_KEYS:
            if k in r.get(key):
                base[k] = _positive(r, f"{key}.{k}")
        per_set = {}
        for kind in ("long", "short"):
            vals = dict(base)
            if kind in r.get(key):
                r.check_keys(f"{key}.{kind}", ACTUATOR_LIMIT_KEYS)
                for k in r.get(f"{key}.{kind}"):
                    vals[k] = _positive(r, f"{key}.{kind}.{k}")
                where = f"{key}.{kind}"
            else:
                where = key
            has = ("stall_torque" in vals, "no_load_speed" in vals)
            if has[0] != has[1]:
                missing = "no_load_speed" if has[0] else "stall_torque"
                raise r.err(f"{where}.{missing}", None,
                            "missing key: the DC-motor line needs both stall_torque and "
                            "no_load_speed")
            if "rms_torque" in vals and "peak_torque" in vals and \
                    vals["rms_torque"] > vals["peak_torque"]:
                raise r.err(f"{where}.rms_torque", vals["rms_torque"],
                            f"must be <= peak_torque ({vals['peak_torque']})")
            per_set[kind] = vals
        arrays = {k: _readonly([per_set["long" if long[i] else "short"].get(k, np.nan)
                                for i in range(LEG_COUNT)]) for k in ACTUATOR_LIMIT_KEYS}
        actuators[act] = ActuatorLimits(**arrays)
    angles = {}
    if "angles" in r.get("limits"):
        r.check_keys("limits.angles", ANGLE_NAMES)
        for q in r.get("limits.angles"):
            key = f"limits.angles.{q}"
            v = r.vector(key, 2)
            if not v[0] < v[1]:
                raise r.err(key, v.tolist(), "expected [lo, hi] with lo < hi")
            angles[q] = (float(v[0]), float(v[1]))
    return Limits(actuators=FrozenDict(actuators), angles=FrozenDict(angles))


def _positive(r: _Reader, key: str) -> float:
    v = r.number(key)
    if v <= 0:
        raise r.err(key, v, "must be > 0")
    return v
# --- the leg's kinematic tree as data (robot.md, "Frames and transformation chain") -------------
@dataclass(frozen=True)
class LegJoint:
    """One frame of a leg's tree: T_parent,frame = Trans(offset) · Rot(axes, angles).

    ``offset``: "hip" (the leg's hip position dx, dy, dz) or three terms, each a tuple of geometry
    keys summed, a leading "-" subtracting (``()`` is zero), in the parent's axes.  ``axes``: the
    joint's rotation axes in order ("z", "y"; "xyz" for the foot's spherical joint; "" a fixed
    frame), ``angles`` their angle names."""
    frame: str
    parent: str
    offset: object
    axes: str = ""
    angles: tuple = ()


@dataclass(frozen=True)
class LoopClosure:
    """The five-bar loop cut at joint 21: frame ``frame``'s point ``point`` (geometry terms, as
    :class:`LegJoint`'s offset) coincides with frame ``closes`` in position and orientation."""
    frame: str
    point: tuple
    closes: str


#: every frame of a leg, parents first. Frame 5i (the five-bar's base point) is folded into its
#: children 6i and 19i; frame 22i is 21i's point (0, −d22, 0) where the loop closes.
LEG_TREE = (
    LegJoint("2", "c", "hip", "z", ("q2",)),
    LegJoint("6", "2", (("d4",), ("d5",), ("d3",)), "y", ("q6",)),
    LegJoint("9", "6", (("d7",), ("d8",), ()), "y", ("q9",)),
    LegJoint("12", "9", (("d10",), ("-d11",), ()), "y", ("q12",)),
    LegJoint("14", "12", (("d13", "d14"), (), ())),
    LegJoint("17", "14", ((), (), ()), "xyz", ("q15", "q16", "q17")),
    LegJoint("19", "2", (("d4",), ("d5",), ("d3", "-d18")), "y", ("q19",)),
    LegJoint("21", "19", (("d20",), (), ()), "y", ("q21",)),
    LegJoint("22", "21", ((), ("-d22",), ())),
)
LEG_FRAMES = {j.frame: j for j in LEG_TREE}
LEG_LOOP = LoopClosure("12", (("d13",), (), ()), "22")


def _offset(robot: "Robot", offset) -> np.ndarray:
    if isinstance(offset, str):
        return getattr(robot, offset)
    zero = np.zeros(robot.n_legs)

    def term(keys):
        return sum((-robot.g(k[1:]) if k.startswith("-") else robot.g(k) for k in keys), zero)

    return np.stack([term(t) for t in offset], -1)
