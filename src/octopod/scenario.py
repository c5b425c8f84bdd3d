"""Scenarios: the TOML file of ``interfaces.md`` parsed, validated and resolved, and the motion it
describes (``trajectory.md``): sample times, module poses, feet and contacts, with derivatives.

Every key has a default: the value in ``data/default_scenario.toml`` (the thesis' example).
Bad input raises :class:`~octopod.errors.ScenarioError` naming the file, the key, the value and the
reason.
"""

from __future__ import annotations

import math
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import InputError, ModelError, PathError, ScenarioError, has_control
from .expressions import parse_expression
from .kinematics import MotionState
from .limits import MAX_GRAVITY, MAX_SAMPLES, MIN_DURATION, check_numbers, read_toml_file
from .gait import Gait, GaitSettings, check_order, feet_motion, plan_gait
from .model import Robot, empty_path_error, load_robot, neutral_stance
from .path import Curve, Surface, Timing, module_poses

__all__ = ["Scenario", "load_scenario", "default_scenario_path", "scenario_toml", "Motion",
           "build_motion", "sample_times", "robot_for", "apply_overrides", "plan_motion",
           "motion_at"]

MODES = ("static", "dynamic", "both")
SOLVERS = ("min-norm", "friction", "torque")
CONES = ("exact", "pyramid")
ON_INFEASIBLE = ("error", "report")
TIMINGS = ("distance", "time")


def default_scenario_path() -> Path:
    return Path(str(resources.files("octopod") / "data" / "default_scenario.toml"))


@dataclass(frozen=True)
class Scenario:
    """A resolved scenario: every key with its value (defaults filled in)."""
    name: str
    surface_f: str
    path_x: str
    path_y: str
    path_z: str | None
    gamma: tuple
    duration: float
    height: float
    long_reach: float
    short_reach: float
    gait: GaitSettings
    mode: str
    solver: str
    gravity: float
    friction: float                 # μ of the friction pyramid (solvers "friction", "torque")
    min_normal_force: float         # N, the least push of a stance foot (same)
    rate: float
    robot_file: str                 # "" = built-in
    source: str = "<default>"       # file the scenario came from
    cone: str = "exact"             # friction cone of the constrained solvers: "exact" | "pyramid"
    on_infeasible: str = "error"    # constrained solvers without a distribution: "error" | "report"
    base_dir: str = "."
    figure_window: tuple | None = None   # [figures] window = [t0, t1] s of the zoomed figures
    #: the robot file's model as read while validating (so that :func:`robot_for` does not read
    #: the file a second time); not part of the scenario's value
    robot_model: Robot = field(default=None, repr=False, compare=False)
    robot_overrides: dict = field(default_factory=dict)   # robot-file keys set on the robot file
    #: the dotted keys set on top of the file (``--set``, ``--rate``, ``octopod.run``'s
    #: overrides) -> how an error names them (``--set path.x``), and what gave them; an error
    #: found later (the path, the forces) names them so (:func:`naming_the_file`)
    given: dict = field(default_factory=dict, repr=False, compare=False)
    given_source: str = field(default="command line", repr=False, compare=False)
    #: made by :func:`load_scenario`, so valid; a Scenario made otherwise (``Scenario(...)``,
    #: ``dataclasses.replace``, which leaves this False) is checked by :func:`robot_for` and
    #: :func:`build_motion` before use (:func:`check_scenario`)
    checked: bool = field(default=False, init=False, repr=False, compare=False)


_SCHEMA = {
    "": {"name"},
    "surface": {"f"},
    "path": {"x", "y", "z", "gamma", "duration"},
    "body": {"height"},
    "stance": {"long_reach", "short_reach"},
    "gait": {"timing", "stride", "period", "order", "swing_height", "swing_inclination"},
    "dynamics": {"mode", "solver", "gravity", "friction", "min_normal_force", "cone",
                 "on_infeasible"},
    "sampling": {"rate"},
    "robot": {"file"},
    "figures": {"window"},
}


def _read_toml(path: Path, what="scenario"):
    # a regular UTF-8 TOML file of bounded size, every number finite (limits.py)
    return read_toml_file(path, what, ScenarioError)


class _Keys:
    def __init__(self, data, file, given=None, source="command line"):
        self.data, self.file = data, file
        self.given = given or {}            # dotted key -> where it was given instead of the file
        self.source = source                # what gave them: the command line or the library

    def _given(self, key):
        """How the command line named the ``--set`` key that set ``key`` (or an element of it,
        ``key[2]``), or that made it: a table or key under it (``--set foo.bar=1``: the unknown
        table 'foo'; ``--set path.x.y=3``: 'path.x' made a table); None for the file's own."""
        # (the key as given first: a key of the caller's may hold a '[' itself, trust 11: an
        # override "\x1b[31msampling.rate" was blamed on the scenario file)
        for base in dict.fromkeys((key, key.split("[")[0])):
            if base in self.given:
                return self.given[base]
            for g, name in self.given.items():
                if g.startswith(base + ".") or base.startswith(g + "."):
                    return name
        return None

    def expression(self, text, key, variables):
        """The expression at ``key``, its errors naming the command line for a ``--set`` key."""
        name = self._given(key)
        if name is not None:
            return parse_expression(text, name, variables, file=self.source)
        return parse_expression(text, key, variables, file=self.file)

    def err(self, key, value, reason, cls=ScenarioError):
        name = self._given(key)
        if name is not None:
            return cls(reason, file=self.source, key=name, value=value)
        return cls(reason, file=self.file, key=key, value=value)

    def check_structure(self):
        for k, v in self.data.items():
            if k in _SCHEMA and k != "":
                if not isinstance(v, dict):
                    raise self.err(k, v, "expected a table")
                for kk in v:
                    if k == "robot" and kk not in _SCHEMA[k]:
                        raise self.robot_key_error(kk)
                    if kk not in _SCHEMA[k]:
                        raise self.err(f"{k}.{kk}", None, "unknown key (expected one of: "
                                       f"{', '.join(sorted(_SCHEMA[k]))})")
            elif k not in _SCHEMA[""]:
                raise self.err(k, None, "unknown key (expected one of: "
                               f"{', '.join(sorted(set(_SCHEMA) - {''} | _SCHEMA['']))})")

    def robot_key_error(self, kk):
        """A robot-file key (``robot.inertia.module1.mass``) where the scenario's [robot] table
        has only ``file``: where such a key can be set or varied instead (audit 7b: "unknown key
        (expected one of: file)" said none of it)."""
        key = f"robot.{kk}"
        full = next((g for g in self.given if g == key or g.startswith(key + ".")), None)
        if full is None:                    # the file's own: its first key under the table
            full, node = key, self.data["robot"][kk]
            while isinstance(node, dict) and node:
                k0 = next(iter(node))
                full, node = f"{full}.{k0}", node[k0]
        try:
            value = self.get(full, None)[0]
        except AttributeError:              # (a table given a value on the way: robot.x=1)
            value = None
        value = None if isinstance(value, dict) else value
        sweep = f"octopod sweep (a [[parameter]] with key = \"{full}\")"
        if self._given(key) is None:
            why = (f"the scenario's [robot] table takes only 'file' (the robot file to use): "
                   f"robot-file keys such as {full} go in the robot file, or a copy of it given "
                   f"by robot.file, or are varied by {sweep}")
            return self.err(key, None, why)
        if self.source == "command line":
            why = ("is a robot-file key: --set sets scenario keys only (of [robot], only "
                   f"robot.file): vary it with {sweep}, or edit the robot file, or a copy of it "
                   "given by --set robot.file=COPY.toml")
        else:
            why = ("is a robot-file key: overrides set scenario keys only (of [robot], only "
                   f"robot.file): vary it with {sweep}, pass load_scenario(path, "
                   f"robot_overrides={{\"{full.removeprefix('robot.')}\": ...}}) as the "
                   "scenario, or edit the robot file, or a copy of it given by "
                   "overrides[\"robot.file\"]")
        return self.err(key, value, why)

    def get(self, key, default):
        node = self.data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.get(p, {})
        return node.get(parts[-1], default), parts[-1] in node

    def string(self, key, default, choices=None):
        v, _ = self.get(key, default)
        if not isinstance(v, str):
            raise self.err(key, v, f"expected a string, got {type(v).__name__}")
        if choices and v not in choices:
            raise self.err(key, v, f"expected one of: {', '.join(choices)}")
        return v

    def number(self, key, default, positive=False, nonneg=False):
        v, _ = self.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(key, v, f"expected a number, got {type(v).__name__}")
        v = float(v)
        if not math.isfinite(v):
            raise self.err(key, v, "not a finite number")
        if positive and v <= 0:
            raise self.err(key, v, "must be > 0")
        if nonneg and v < 0:
            raise self.err(key, v, "must be >= 0")
        return v


#: a robot override, as the errors show one
ROBOT_EXAMPLE = '{"inertia.module1.mass": 14.0}'
#: deepest nesting of lists and tables in an override's value (a TOML file's own is bounded
#: by the parser; the deepest key of a scenario or robot file is a 3 x 3 list in a table)
MAX_NESTING = 32


#: most elements of a NumPy array given as an override's value (no key takes more than a few
#: hundred numbers; a larger array is refused before ``tolist`` makes a Python float of each)
MAX_ARRAY_ITEMS = 100_000


class _TooDeep(Exception):
    """An override's value nested deeper than :data:`MAX_NESTING` (or holding itself), or an
    array of more than :data:`MAX_ARRAY_ITEMS` elements (its message the reason)."""


def _plain(value, depth=0, budget=None):
    """An override's value with NumPy arrays and scalars as the Python lists and numbers they
    hold (``.tolist()``), inside lists, tuples and tables too, so that they are checked as the
    file's own values: a library user's ``np.array([[3, 7], ...])`` for gait.order works as the
    list (audit 7b: refused, its repr spread over four lines).  Deeper than
    :data:`MAX_NESTING` (a list that holds itself) raises :class:`_TooDeep` (trust 11: a
    RecursionError), and so do more than :data:`MAX_ARRAY_ITEMS` elements in all, arrays,
    lists, tuples and tables counted together (``budget``: the elements still allowed; review
    11: a list of 10⁷ numbers took 16 s and 1.7 GB before its error, a list holding itself
    twice per level 2ⁿ copies)."""
    budget = [MAX_ARRAY_ITEMS] if budget is None else budget
    if depth > MAX_NESTING:
        raise _TooDeep
    if isinstance(value, (np.ndarray, np.generic)):
        if isinstance(value, np.ndarray) and value.ndim > MAX_NESTING:
            raise _TooDeep
        if isinstance(value, np.ndarray) and value.size > budget[0]:
            raise _TooDeep(f"an array of {value.size} elements (shape {value.shape}): no key "
                           f"takes more than {MAX_ARRAY_ITEMS}")
        if isinstance(value, np.ndarray):
            budget[0] -= value.size
        return _plain(value.tolist(), depth, budget) if isinstance(value, np.ndarray) \
            and value.dtype == object else value.tolist()
    if isinstance(value, (list, tuple, dict)):
        budget[0] -= len(value)
        if budget[0] < 0:
            raise _TooDeep(f"more than {MAX_ARRAY_ITEMS} elements (lists and tables within it "
                           "counted together): no key takes that many")
    if isinstance(value, list):
        return [_plain(v, depth + 1, budget) for v in value]
    if isinstance(value, tuple):
        return tuple(_plain(v, depth + 1, budget) for v in value)
    if isinstance(value, dict):
        return {k: _plain(v, depth + 1, budget) for k, v in value.items()}
    return value


def plain_overrides(overrides, arg, source, names=None, error=ScenarioError, given=None,
                    example='{"gait.stride": 0.2}'):
    """``overrides`` (a library caller's dict of dotted keys) checked and with its values
    :func:`_plain`: a dict whose keys are strings, else ``error`` naming ``source`` (the
    function called) and ``arg`` (its argument); a value nested too deep names ``given`` (what
    gave the overrides, default ``source``) and its key as ``names`` does (trust 11: a list of
    overrides was an AttributeError, a key 1 a TypeError, a list holding itself a
    RecursionError)."""
    if overrides is None:
        return None
    if not isinstance(overrides, dict) or not all(isinstance(k, str) for k in overrides):
        bad = next((k for k in overrides if not isinstance(k, str)), None) \
            if isinstance(overrides, dict) else None
        which = "" if bad is None else f"; this one has the key {bad!r}"
        raise error(f"expected None or a dict of dotted keys (strings), e.g. {example}{which}",
                    file=source, key=arg, value=type(overrides).__name__)
    out = {}
    for key, v in overrides.items():
        try:
            out[key] = _plain(v)
        except _TooDeep as e:
            raise error(str(e) or f"lists and tables nested more than {MAX_NESTING} deep (or "
                        "holding themselves): no key takes that", file=given or source,
                        key=(names or {}).get(key, f'{arg}["{key}"]')) from None
    return out


def apply_overrides(data: dict, overrides) -> dict:
    """``data`` (a parsed scenario) with ``overrides`` {"gait.stride": 0.2, ...} (dotted keys,
    TOML values) set on top, tables created as needed; ``data`` itself is not changed."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for key, value in (overrides or {}).items():
        parts = str(key).split(".")
        node = out
        for p in parts[:-1]:
            nxt = node.get(p)
            if not isinstance(nxt, dict):
                nxt = {}
            node[p] = nxt = dict(nxt)
            node = nxt
        node[parts[-1]] = value
    return out


def load_scenario(path=None, overrides=None, override_names=None,
                  robot_overrides=None, override_source="command line") -> Scenario:
    """Parse and validate a scenario file (the built-in default when ``path`` is None).
    ``overrides``: {"sampling.rate": 50.0, "gait.stride": 0.2, ...}, dotted scenario keys set on
    top of the file before anything is validated, so they are checked exactly like the file's
    own values; an error in one names ``override_source`` (the command line, or
    ``octopod.run``) and ``override_names[key]`` (e.g. ``--rate``), or the dotted key.
    ``robot_overrides`` {"geometry.d14": [...], ...}: keys of the robot file set on it (:func:`~octopod.model.load_robot`; errors name them ``robot.<key>``),
    carried by the scenario to :func:`robot_for`."""
    # the library's arguments checked as octopod.run checks its own (trust 11: a number as
    # the path was a TypeError, a list of overrides an AttributeError)
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise ScenarioError("expected a scenario file's path or None (the built-in default)",
                            file="load_scenario", key="path", value=type(path).__name__)
    if not isinstance(override_source, str):
        raise ScenarioError("expected a string (what gave the overrides)", file="load_scenario",
                            key="override_source", value=type(override_source).__name__)
    if override_names is not None and not (isinstance(override_names, dict) and all(
            isinstance(k, str) and isinstance(v, str) for k, v in override_names.items())):
        raise ScenarioError("expected None or a dict of strings (the names the errors give "
                            'the overrides, e.g. {"sampling.rate": "--rate"})',
                            file="load_scenario", key="override_names",
                            value=type(override_names).__name__)
    empty = empty_path_error(path, "scenario", ScenarioError, "the built-in default scenario")
    if empty is not None:
        raise empty
    # (NumPy values as the lists and numbers they hold; the robot file's keys too: review 8)
    overrides = plain_overrides(overrides, "overrides", "load_scenario", override_names,
                                given=override_source)
    robot_overrides = plain_overrides(robot_overrides, "robot_overrides", "load_scenario",
                                      example=ROBOT_EXAMPLE)
    if overrides:
        load_scenario(path)                 # the file must be valid on its own, too
    default = _read_toml(default_scenario_path())
    if path is None:
        data, file, base = {}, "<default scenario>", "."
    else:
        p = Path(path)
        data, file, base = _read_toml(p), str(p), str(p.parent)
    data = apply_overrides(data, overrides)
    names = override_names or {}
    k = _Keys(data, file, {key: names.get(key, key) for key in (overrides or {})},
              override_source)
    k.check_structure()
    check_numbers(data, k.err)
    d = lambda key: _Keys(default, "").get(key, None)[0]  # noqa: E731

    # the run's name: the scenario's own, else its file's stem (the built-in default's name
    # for the built-in default), so that two scenarios never share runs/<name>/ by accident
    name = k.string("name", d("name") if path is None else Path(path).stem)
    exprs = {}
    for key, variables in (("surface.f", ("x", "y", "z")), ("path.x", ("gamma",)),
                           ("path.y", ("gamma",))):
        v, _ = k.get(key, d(key))
        exprs[key] = k.expression(v, key, variables).text
    z, given = k.get("path.z", None)
    if not given and path is None:
        z = d("path.z")
    path_z = None if z is None else k.expression(z, "path.z", ("gamma",)).text

    g, _ = k.get("path.gamma", d("path.gamma"))
    if (not isinstance(g, list) or len(g) != 2
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in g)):
        raise k.err("path.gamma", g, "expected a list of two numbers [gamma0, gamma1]")
    g = [float(x) for x in g]
    if not all(map(math.isfinite, g)):
        raise k.err("path.gamma", g, "not finite numbers")
    if not g[1] > g[0]:
        raise k.err("path.gamma", g, "gamma1 must be greater than gamma0")
    duration = k.number("path.duration", d("path.duration"), positive=True)
    robot_file = k.string("robot.file", d("robot.file"))
    # the stance defaults to the robot's own (robot.md: a scenario may override it)
    try:
        robot = _robot(robot_file, base, robot_overrides, override_source)
    except ModelError as e:
        if e.key is not None or not robot_file or e.file in ("load_scenario", "design") \
                or not any(m in e.reason for m in _NOT_THE_FILE):
            raise
        # no robot file there (not found, not a file, cannot be read, too large): named as
        # the scenario's robot.file too, the key to change (trust 11: the robot file's path
        # alone; a file that is there but not UTF-8 TOML is the file's to mend, named so)
        raise k.err("robot.file", robot_file, f"the robot file {e.file}: {e.reason}; give "
                    "robot.file the path of a robot file (relative to the scenario file's "
                    'folder), or "" for the built-in robot', cls=ModelError) from None
    height = k.number("body.height", robot.height, positive=True)
    long_reach = k.number("stance.long_reach", robot.long_reach, positive=True)
    short_reach = k.number("stance.short_reach", robot.short_reach, positive=True)

    order, _ = k.get("gait.order", d("gait.order"))
    why = check_order(order, robot.module_of_leg)
    if why is not None:
        raise k.err("gait.order", order, f"groups of legs that swing together: {why}")
    gait = GaitSettings(
        timing=k.string("gait.timing", d("gait.timing"), TIMINGS),
        stride=k.number("gait.stride", d("gait.stride"), positive=True),
        period=k.number("gait.period", d("gait.period"), positive=True),
        order=tuple(tuple(pq) for pq in order),
        swing_height=k.number("gait.swing_height", d("gait.swing_height"), nonneg=True),
        swing_inclination=k.number("gait.swing_inclination", d("gait.swing_inclination")),
    )
    if abs(gait.swing_inclination) >= math.pi / 2:
        raise k.err("gait.swing_inclination", gait.swing_inclination,
                    "must be within (-pi/2, pi/2)")
    _check_lengths(k, robot, height, long_reach, short_reach, gait, duration,
                   _robot_names(robot_overrides, override_source))
    rate = k.number("sampling.rate", d("sampling.rate"), positive=True)
    sc = Scenario(
        name=name, surface_f=exprs["surface.f"], path_x=exprs["path.x"], path_y=exprs["path.y"],
        path_z=path_z, gamma=tuple(g), duration=duration, height=height, long_reach=long_reach,
        short_reach=short_reach, gait=gait,
        mode=k.string("dynamics.mode", d("dynamics.mode"), MODES),
        solver=k.string("dynamics.solver", d("dynamics.solver"), SOLVERS),
        gravity=k.number("dynamics.gravity", d("dynamics.gravity"), nonneg=True),
        friction=k.number("dynamics.friction", d("dynamics.friction"), nonneg=True),
        min_normal_force=k.number("dynamics.min_normal_force", d("dynamics.min_normal_force"),
                                  nonneg=True),
        rate=rate, robot_file=robot_file, source=file, base_dir=base, robot_model=robot,
        cone=k.string("dynamics.cone", d("dynamics.cone"), CONES),
        on_infeasible=k.string("dynamics.on_infeasible", d("dynamics.on_infeasible"),
                               ON_INFEASIBLE),
        robot_overrides=dict(robot_overrides or {}), given=dict(k.given),
        given_source=override_source)
    _check_name(k, name, given=k.get("name", None)[1])
    if duration < MIN_DURATION:
        raise k.err("path.duration", duration, f"must be at least {MIN_DURATION} s")
    if sc.gravity > MAX_GRAVITY:
        raise k.err("dynamics.gravity", sc.gravity, f"must be at most {MAX_GRAVITY} m/s^2")
    window, given = k.get("figures.window", None)
    if given:
        sc = replace(sc, figure_window=_figure_window(k, window, duration))
    n = duration * sc.rate + 1
    if n > MAX_SAMPLES:
        # blame the key that made the count too large: a command-line one first, else the
        # duration if it alone exceeds the limit at the default rate, else the rate
        rate_default = d("sampling.rate")
        if "sampling.rate" in k.given:
            key, value = "sampling.rate", sc.rate
        elif "path.duration" in k.given or duration * rate_default + 1 > MAX_SAMPLES:
            key, value = "path.duration", duration
        else:
            key, value = "sampling.rate", sc.rate
        # (the count said as a number even where it overflows: 1e308 Hz, trust 11; and the
        # most the blamed key may be, the other one kept)
        count = f"{n:.3g}" if math.isfinite(n) else "more than 1.8e308"
        most = (f"at most {_down((MAX_SAMPLES - 1) / duration):g} Hz for this duration"
                if key == "sampling.rate" else
                f"at most {_down((MAX_SAMPLES - 1) / sc.rate):g} s at this rate")
        raise k.err(key, value, f"path.duration {duration:g} s x sampling.rate {sc.rate:g} Hz "
                    f"= {count} samples, more than the limit of {MAX_SAMPLES}: lower {key} "
                    f"({most})")
    why = too_few_samples(duration, sc.rate, blame_duration=False)
    if why is not None:
        # blamed as above: a command-line rate first, else a given duration that the default
        # rate cannot sample twice, else the rate
        if "sampling.rate" not in k.given and "path.duration" in k.given \
                and too_few_samples(duration, d("sampling.rate")) is not None:
            raise k.err("path.duration", duration,
                        too_few_samples(duration, sc.rate, blame_duration=True))
        raise k.err("sampling.rate", sc.rate, why)
    object.__setattr__(sc, "checked", True)
    return sc


#: a Scenario's fields and the scenario keys they hold (:func:`check_scenario`)
FIELD_KEYS = (("name", "name"), ("surface_f", "surface.f"), ("path_x", "path.x"),
              ("path_y", "path.y"), ("path_z", "path.z"), ("gamma", "path.gamma"),
              ("duration", "path.duration"), ("height", "body.height"),
              ("long_reach", "stance.long_reach"), ("short_reach", "stance.short_reach"),
              ("mode", "dynamics.mode"), ("solver", "dynamics.solver"),
              ("gravity", "dynamics.gravity"), ("friction", "dynamics.friction"),
              ("min_normal_force", "dynamics.min_normal_force"), ("cone", "dynamics.cone"),
              ("on_infeasible", "dynamics.on_infeasible"), ("rate", "sampling.rate"),
              ("figure_window", "figures.window"))
GAIT_KEYS = ("timing", "stride", "period", "order", "swing_height", "swing_inclination")


def _as_lists(v):
    return [_as_lists(x) for x in v] if isinstance(v, (list, tuple)) else v


def check_scenario(sc: Scenario, function: str) -> Scenario:
    """A Scenario not made by :func:`load_scenario` (``dataclasses.replace(sc, rate=1e9)``)
    checked as its values would be in a file: each field given as an override of the built-in
    default, an error naming ``function`` and the field, ``Scenario.rate`` (trust 11: such a
    rate was a MemoryError of 298 GiB, a mode not known a KeyError, a name with a newline the
    TOML parser's error when the run was written).  Returns the checked Scenario: ``sc`` itself
    if :func:`load_scenario` made it, else the one made from its values, whose robot is the one
    its ``robot_file`` and ``robot_overrides`` give (``robot_model`` is the loaded robot's
    cache, which ``replace`` would keep from the Scenario replaced: review 11)."""
    if sc.checked:
        return sc

    def bad(field_name, value, why):
        return ScenarioError(why, file=function, key=f"Scenario.{field_name}", value=value)
    if not isinstance(sc.gait, GaitSettings):
        raise bad("gait", type(sc.gait).__name__, "expected a GaitSettings")
    for f in ("base_dir", "robot_file"):
        if not isinstance(getattr(sc, f), str):
            raise bad(f, type(getattr(sc, f)).__name__, "expected a string")
    if sc.robot_model is not None and not isinstance(sc.robot_model, Robot):
        raise bad("robot_model", type(sc.robot_model).__name__, "expected None or a Robot")
    values = {key: getattr(sc, f) for f, key in FIELD_KEYS}
    values.update({f"gait.{g}": getattr(sc.gait, g) for g in GAIT_KEYS})
    names = {key: f"Scenario.{f}" for f, key in FIELD_KEYS}
    names.update({f"gait.{g}": f"Scenario.gait.{g}" for g in GAIT_KEYS})
    overrides = {key: _as_lists(v) for key, v in values.items() if v is not None}
    overrides["robot.file"] = str(Path(sc.base_dir, sc.robot_file)) if sc.robot_file else ""
    names["robot.file"] = "Scenario.robot_file"
    return load_scenario(None, overrides, names, robot_overrides=sc.robot_overrides,
                         override_source=function)


#: the reasons of limits.read_toml_file that say no robot file is at the path robot.file gives
_NOT_THE_FILE = ("file not found", "not a regular file", "cannot read", "more than the limit",
                 "bytes, more than")


def _robot_names(overrides, source):
    """(what gave them, {robot key: its name}) of ``load_scenario``'s robot overrides, as
    :func:`_robot` names them in errors: a sweep's design by its ``robot.`` key, else the
    library argument ``robot_overrides["stance.height"]``."""
    if source == "design":
        return "design", {k: f"robot.{k}" for k in overrides or {}}
    return "load_scenario", {k: f'robot_overrides["{k}"]' for k in overrides or {}}


def _check_lengths(k: _Keys, robot: Robot, height, long_reach, short_reach, gait, duration,
                   robot_names=(None, {})):
    """Lengths no foot of ``robot`` can ever span, and steps too small to count, refused with
    the key, the value and the range allowed (trust 11: ``--set body.height=1e308`` was "out
    of reach by inf mm", ``gait.stride=5e-324`` "inf gait phases").  The bound is
    :attr:`~octopod.model.Robot.span`, the farthest a foot can be from its module's centre
    of mass (robot.md): the feet stand ``body.height`` below it and ``stance.*_reach`` out from
    the hips, and a swing lifts them at most ``gait.swing_height`` (trajectory.md); a foot
    within it may still be out of reach, which the kinematics then says, in millimetres."""
    from .limits import MAX_PHASES, MIN_PATH_LENGTH
    span = robot.span
    where = (f"no foot of this robot ({robot.source}) is ever farther than {_down(span):g} m "
             "from its module's centre of mass (its hip's distance plus every length of the "
             "leg)")
    for key, v, own, robot_key in (
            ("body.height", height, robot.height, "stance.height"),
            ("stance.long_reach", long_reach, robot.long_reach, "stance.long_reach"),
            ("stance.short_reach", short_reach, robot.short_reach, "stance.short_reach")):
        if v > span and not k.get(key, None)[1]:
            # (not the scenario's: the robot file's own stance, its default, is to blame, or
            # the override that set it there)
            source, names = robot_names
            raise ModelError(f"must be at most {_down(span):g} m: {where}",
                             file=source if robot_key in names else robot.source,
                             key=names.get(robot_key, robot_key), value=v)
        if v > span:
            raise k.err(key, v, f"must be at most {_down(span):g} m: {where}; the robot's "
                        f"own is {own:g} m")
    if gait.swing_height > height + span:
        raise k.err("gait.swing_height", gait.swing_height,
                    f"must be at most {_down(height + span):g} m (body.height {height:g} m + "
                    f"{_down(span):g} m): {where}")
    groups = len(gait.order)
    if gait.timing == "time" and duration * groups > MAX_PHASES * gait.period:
        least = _up(duration * groups / MAX_PHASES)
        raise k.err("gait.period", gait.period,
                    f"must be at least {least:g} s: path.duration {duration:g} s in phases of "
                    f"1/{groups} of gait.period is more than the limit of {MAX_PHASES} gait "
                    "phases")
    if gait.timing == "distance" and MIN_PATH_LENGTH * groups > MAX_PHASES * gait.stride:
        # (the path's length is known later, the gait's own check; this one keeps its count
        # finite: even the shortest path, 1 um, would be more phases than the limit)
        least = _up(MIN_PATH_LENGTH * groups / MAX_PHASES)
        raise k.err("gait.stride", gait.stride,
                    f"must be at least {least:g} m: even the shortest path, {MIN_PATH_LENGTH:g} "
                    f"m, in phases of 1/{groups} of gait.stride is more than the limit of "
                    f"{MAX_PHASES} gait phases")


def _down(x: float) -> float:
    """``x`` rounded down to four significant digits (a bound the user may type back)."""
    v = float(f"{x:.4g}")
    return v if v <= x else v - 10.0 ** (math.floor(math.log10(v)) - 3)


def _up(x: float) -> float:
    """``x`` rounded up to three significant digits (a bound the user may type back)."""
    v = float(f"{x:.3g}")
    return v if v >= x else v + 10.0 ** (math.floor(math.log10(v)) - 2)


def too_few_samples(duration: float, rate: float, blame_duration=False):
    """Why ``duration`` s at ``rate`` Hz is not a run (None if it is): fewer than two samples
    t = 0, 1/rate (duration x rate < 1; :func:`sample_times` made one at t = 0, or t = 0 and the
    duration, where the robot stands still: every speed 0).  The reason names the least rate
    (``blame_duration``: the least duration) that gives two, and what a useful rate is."""
    if duration * rate >= 1.0 - 1e-9:          # sample_times' floor(duration x rate + 1e-9) >= 1
        return None
    least = (f"path.duration >= {_up(1.0 / rate):g} s gives two" if blame_duration
             else f"sampling.rate >= {_up(1.0 / duration):g} Hz gives two")
    last = 1.0 / rate if blame_duration else duration
    return (f"path.duration {duration:.10g} s x sampling.rate {rate:.10g} Hz is less than 1: "
            f"fewer than two samples; {least} (t = 0 and {last:g} s), but a useful rate samples every "
            "swing 10 times or more (octopod run warns below that, naming the rate it needs)")


def _figure_window(k: _Keys, w, duration: float) -> tuple:
    """``[figures] window = [t0, t1]``: two finite numbers, 0 <= t0 < t1 <= duration."""
    if (not isinstance(w, list) or len(w) != 2
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in w)):
        raise k.err("figures.window", w, "expected a list of two numbers [t0, t1] (s)")
    w = [float(x) for x in w]
    if not all(map(math.isfinite, w)):
        raise k.err("figures.window", w, "not finite numbers")
    if not 0 <= w[0] < w[1] <= duration:
        raise k.err("figures.window", w, f"expected 0 <= t0 < t1 <= {duration} (the duration)")
    return (w[0], w[1])


def name_problem(name: str):
    """What is wrong with ``name`` as one safe path component (runs/<name>/, of a run or a
    sweep): separators, control characters, '.' or '..', more than 200 bytes of UTF-8, empty;
    None if nothing."""
    if not name.strip():
        return "must not be empty"
    if any(c in name for c in "/\\") or name in (".", ".."):
        return "must be a single folder name, without path separators"
    if has_control(name):
        return "must not contain control characters"
    if len(name.encode("utf-8", "surrogatepass")) > 200:
        return "is longer than 200 bytes"
    return None


def _check_name(k, name, given):
    """A run's name is one safe path component (:func:`name_problem`)."""
    why = name_problem(name)
    if why is not None:
        if not given:
            why += " (it comes from the file's name: give the scenario a 'name')"
        raise k.err("name", name, why)


def _robot(robot_file: str, base_dir: str, overrides=None, source="command line") -> Robot:
    """The robot file with ``overrides`` (``load_scenario``'s ``robot_overrides``), an error in
    one named as the library argument it came from, ``load_scenario, key
    'robot_overrides["geometry.d14"][0]'`` (trust 9: it named the command line, which has no
    robot overrides), or, for a sweep's design (``source`` "design"), by its ``robot.`` key."""
    source, names = _robot_names(overrides, source)
    if not robot_file:
        return load_robot(None, overrides, names, source)
    p = Path(robot_file)
    return load_robot(p if p.is_absolute() else Path(base_dir) / p, overrides, names, source)


def _check_scenario_arg(sc, function, robot=False):
    """A library call's ``sc`` (and ``robot``) of the right type, else one line naming the
    function and the argument (trust 11: ``robot_for(5)`` was an AttributeError); a Scenario
    not made by :func:`load_scenario` is checked (:func:`check_scenario`, whose Scenario is
    returned)."""
    if not isinstance(sc, Scenario):
        raise ScenarioError("expected a Scenario (load_scenario(path))", file=function,
                            key="sc", value=type(sc).__name__)
    if robot is not False and not isinstance(robot, Robot):
        raise ScenarioError("expected a Robot (robot_for(sc))", file=function, key="robot",
                            value=type(robot).__name__)
    return check_scenario(sc, function)


def robot_for(sc: Scenario) -> Robot:
    """The robot a scenario uses, with the scenario's neutral stance and body height."""
    sc = _check_scenario_arg(sc, "robot_for")
    robot = sc.robot_model if sc.robot_model is not None else _robot(
        sc.robot_file, sc.base_dir, sc.robot_overrides, sc.given_source)
    neutral = neutral_stance(robot.geometry, robot.long, sc.height, sc.long_reach,
                             sc.short_reach)
    neutral.setflags(write=False)
    return replace(robot, neutral=neutral, height=sc.height, long_reach=sc.long_reach,
                   short_reach=sc.short_reach)


def _toml_value(v):
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def scenario_toml(sc: Scenario) -> str:
    """The scenario as resolved, every default filled in (written as scenario.toml)."""
    tables = {
        "": {"name": sc.name},
        "surface": {"f": sc.surface_f},
        "path": {"x": sc.path_x, "y": sc.path_y, **({} if sc.path_z is None else {"z": sc.path_z}),
                 "gamma": list(sc.gamma), "duration": sc.duration},
        "body": {"height": sc.height},
        "stance": {"long_reach": sc.long_reach, "short_reach": sc.short_reach},
        "gait": {"timing": sc.gait.timing, "stride": sc.gait.stride, "period": sc.gait.period,
                 "order": [list(p) for p in sc.gait.order], "swing_height": sc.gait.swing_height,
                 "swing_inclination": sc.gait.swing_inclination},
        "dynamics": {"mode": sc.mode, "solver": sc.solver, "gravity": sc.gravity,
                     "friction": sc.friction, "min_normal_force": sc.min_normal_force,
                     "cone": sc.cone, "on_infeasible": sc.on_infeasible},
        "sampling": {"rate": sc.rate},
        "robot": {"file": str(Path(sc.base_dir, sc.robot_file).resolve()) if sc.robot_file
                  else ""},
    }
    if sc.figure_window is not None:
        tables["figures"] = {"window": list(sc.figure_window)}
    lines = [f"# scenario as resolved by octopod (source: {sc.source})"]
    for t, kv in tables.items():
        if t:
            lines.append(f"\n[{t}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in kv.items()]
    return "\n".join(lines) + "\n"


def sample_times(sc: Scenario) -> np.ndarray:
    """t = 0, 1/rate, …, duration (the last sample at the duration itself); at least two
    (a :class:`Scenario` made without :func:`load_scenario` is checked here)."""
    why = too_few_samples(sc.duration, sc.rate)
    if why is not None:
        raise ScenarioError(why, file=sc.source, key="sampling.rate", value=sc.rate)
    n = int(math.floor(sc.duration * sc.rate + 1e-9))
    t = np.arange(n + 1) / sc.rate
    if sc.duration - t[-1] > 1e-9 / sc.rate:
        t = np.append(t, sc.duration)
    t[-1] = min(t[-1], sc.duration)
    return t


@dataclass
class Motion:
    """The per-run arrays of a scenario (model and data apart): the sample times, the poses and
    feet with their derivatives (``state``, a :class:`~octopod.kinematics.MotionState`; its six
    arrays are also read as ``poses`` ... ``feet_dd``), the contacts, the gait and the path."""
    t: np.ndarray
    state: MotionState
    contact: np.ndarray
    gait: Gait
    gamma: np.ndarray
    joint: np.ndarray
    R: np.ndarray
    surface: Surface = None
    curve: Curve = None
    timing: Timing = None
    warnings: list = field(default_factory=list)
    settings: GaitSettings = None    # the gait settings the feet were made with

    poses = property(lambda self: self.state.poses)
    poses_d = property(lambda self: self.state.poses_d)
    poses_dd = property(lambda self: self.state.poses_dd)
    feet = property(lambda self: self.state.feet)
    feet_d = property(lambda self: self.state.feet_d)
    feet_dd = property(lambda self: self.state.feet_dd)


def geometry_of(sc: Scenario):
    """The surface, curve and timing of a scenario."""
    f = parse_expression(sc.surface_f, "surface.f", ("x", "y", "z"), file=sc.source)
    x = parse_expression(sc.path_x, "path.x", ("gamma",), file=sc.source)
    y = parse_expression(sc.path_y, "path.y", ("gamma",), file=sc.source)
    z = None if sc.path_z is None else parse_expression(sc.path_z, "path.z", ("gamma",),
                                                        file=sc.source)
    probe = Curve(Surface(f), x, y, z)
    with naming_the_file(sc), np.errstate(all="ignore"):
        start = probe.point(np.array([sc.gamma[0]]))
        gz = Surface(f).gradient(start)[0]
        if not np.all(np.isfinite(start)):
            # the expression that is not finite there, by name, else the point
            raise probe.not_finite(sc.gamma[0], *sc.gamma, values_only=True) or PathError(
                f"the path's start point r(γ0 = {sc.gamma[0]:g}) is not a finite real "
                f"({', '.join(f'{c:g}' for c in start[0])}): change path.x, path.y, "
                "path.z or path.gamma", key="path.gamma", value=list(sc.gamma))
    n = np.linalg.norm(gz)
    if not np.isfinite(n) or n < 1e-12 or abs(gz[2]) < 1e-9 * n:
        # (named as the others: the file, or --set surface.f where that set it; audit 9)
        with naming_the_file(sc):
            raise PathError("the surface normal at the start of the path is not defined or "
                            "is horizontal: cannot tell which side the robot stands on",
                            key="surface.f", value=sc.surface_f)
    surface = Surface(f, side=float(np.sign(gz[2])))
    curve = Curve(surface, x, y, z)
    with naming_the_file(sc):
        timing = Timing(curve, sc.gamma[0], sc.gamma[1], sc.duration)
    return surface, curve, timing


@contextmanager
def naming_the_file(sc: Scenario):
    """Path errors raised deep in the geometry name the scenario file they come from, or the
    ``--set`` key (:attr:`Scenario.given`) that set what they blame."""
    try:
        yield
    except InputError as e:
        given = _naming_the_override(sc, e)
        if given is not None:
            raise given from None
        # any input error (reach, friction, singularity, path) names the file; type and fields
        # are kept (errors.InputError.naming)
        if e.file is not None:
            raise
        raise e.naming(sc.source) from None


#: the keys that make the path: a path error blamed on the path as a whole (or on one of them)
#: names the one of them a ``--set`` gave, in this order, when the key it blames was not given
PATH_KEYS = ("path.x", "path.y", "path.z", "path.gamma", "surface.f")


def _naming_the_override(sc: Scenario, e: InputError):
    """``e`` naming the command line's ``--set`` key (or ``octopod.run``'s override) instead of
    the file, when that key set what it blames: its own key, or for a path error (key "path" or
    one of :data:`PATH_KEYS`) the first path key given; None when the file's own keys are to
    blame (found by the audit: ``--set path.x=3`` was blamed on the file's path.gamma)."""
    if not sc.given or e.file not in (None, sc.source) or e.key is None \
            or type(e).__init__ is not InputError.__init__:
        return None
    key = e.key
    if key not in sc.given:
        if not (isinstance(e, PathError) and key in ("path",) + PATH_KEYS):
            return None
        key = next((k for k in PATH_KEYS if k in sc.given), None)
        if key is None or not _file_geometry_ok(sc):
            # (the file's own path fails too: the file is to blame, not a harmless --set; found
            # by the review: the file's path.x = "log(gamma)" was blamed on --set surface.f)
            return None
    value = {"path.x": sc.path_x, "path.y": sc.path_y, "path.z": sc.path_z,
             "path.gamma": list(sc.gamma), "surface.f": sc.surface_f}.get(key, e.value)
    if key == e.key and e.value is not None:
        value = e.value
    return type(e)(e.reason, file=sc.given_source, key=sc.given[key], value=value)


def _file_geometry_ok(sc: Scenario) -> bool:
    """Whether the scenario's file, without its overrides, makes a valid path (surface, curve
    and timing: :func:`geometry_of`)."""
    try:
        geometry_of(load_scenario(None if sc.source == "<default scenario>" else sc.source))
        return True
    except (InputError, OSError):
        return False


def plan_motion(sc: Scenario, robot: Robot, seconds=None):
    """What a scenario's motion needs planned once for the whole run: (surface, curve, timing,
    gait).  ``seconds``: a dict that receives the time of each stage."""
    c0 = time.perf_counter()
    surface, curve, timing = geometry_of(sc)
    c1 = time.perf_counter()

    def poses_at(times):
        m = module_poses(curve, timing, times, sc.height, robot.s1, robot.s2)
        return m.poses[..., :3], m.R

    with naming_the_file(sc):
        gait = plan_gait(sc.gait, robot, surface, timing, sc.duration, poses_at)
    if seconds is not None:
        seconds.update({"path and poses": c1 - c0, "gait and feet": time.perf_counter() - c1})
    return surface, curve, timing, gait


def motion_at(sc: Scenario, robot: Robot, planned, t, seconds=None):
    """Module poses, feet and contacts at times t, from what :func:`plan_motion` planned:
    (module poses of :func:`octopod.path.module_poses`, feet, feet_d, feet_dd, contact,
    warnings).  ``seconds``: a dict that receives the time of each stage."""
    surface, curve, timing, gait = planned
    c0 = time.perf_counter()
    with naming_the_file(sc):
        mp = module_poses(curve, timing, t, sc.height, robot.s1, robot.s2)
        c1 = time.perf_counter()
        warnings = []
        feet, feet_d, feet_dd, contact = feet_motion(gait, sc.gait, surface, t, warnings)
    if seconds is not None:
        seconds.update({"path and poses": c1 - c0, "gait and feet": time.perf_counter() - c1})
    return mp, feet, feet_d, feet_dd, contact, warnings


def build_motion(sc: Scenario, robot: Robot, t=None) -> Motion:
    """Module poses, gait, feet and contacts of a scenario at its sample times (or at ``t``):
    the same two steps as a run's (:func:`plan_motion` once, :func:`motion_at` per chunk)."""
    _check_scenario_arg(sc, "build_motion", robot)
    planned = plan_motion(sc, robot)
    surface, curve, timing, gait = planned
    t = sample_times(sc) if t is None else np.asarray(t, float)
    mp, feet, feet_d, feet_dd, contact, warnings = motion_at(sc, robot, planned, t)
    state = MotionState(mp.poses, mp.poses_d, mp.poses_dd, feet, feet_d, feet_dd)
    return Motion(t=t, state=state, contact=contact, gait=gait, gamma=mp.gamma,
                  joint=mp.joint, R=mp.R, surface=surface, curve=curve, timing=timing,
                  warnings=warnings, settings=sc.gait)
