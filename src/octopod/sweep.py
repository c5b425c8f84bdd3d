"""Design studies: many runs of one scenario with some keys varied, on ``dask.distributed``
(issue 14; ``interfaces.md``, "Command line", for the run each design is).

A *sweep file* (TOML; ``data/sweep_default.toml`` is the packaged example, documented there and in
the README) names a base scenario, optionally a robot file, keys set on every design (``[fixed]``)
and the parameters to vary (``[[parameter]]``: a dotted scenario key such as
``gait.swing_inclination`` or a robot-file key prefixed ``robot.`` such as
``robot.geometry.d14``; ``values``, ``range = [start, stop, count]`` or ``random = [low, high]``
with ``count`` and ``seed``), combined as a full ``grid`` or ``zip``\\ ped.

Which error is which:

* the sweep file itself (its structure, an unknown key — of the sweep file, of a scenario or of
  the robot file —, a malformed range, zipped lists of unequal length, a base scenario or robot
  that is not valid on its own) raises :class:`~octopod.errors.InputError` naming the sweep file
  and the key: nothing runs (exit status 2);
* a *value* a design gives a known key that the scenario or robot validation rejects (a negative
  stride, an inclination beyond ±π/2, a link length ≤ 0), and anything that fails while a design
  runs (a foot out of reach, a singular leg, an infeasible force distribution, a bug), is that
  design's failure: a row with its ``error`` message, and the sweep goes on.  Every design's
  scenario is resolved and validated on the client before any work is submitted.

Each valid design is one task: :func:`run_design` on a Dask worker runs
:func:`octopod.runner.run` with ``jobs=1`` and no plots into a folder of its own (kept as
``runs/<hash>/`` with ``keep_runs``, a temporary folder deleted afterwards otherwise) and returns
its metrics (:func:`design_metrics`).  The client appends every finished design to
``journal.jsonl`` (one JSON line, flushed and synced) and rebuilds ``sweep.parquet`` and
``sweep.csv`` from it atomically, so an interruption loses at most the designs in flight;
``resume`` skips the designs whose hash (of the resolved scenario and robot) is in the journal.
A sweep claims its folder before its cluster starts (:class:`_FolderClaim`: ``mkdir``, then
``flock`` on :data:`LOCK_NAME`), so that two sweeps never write one folder; a file of the folder
that cannot be written (a full disk) is one :class:`~octopod.errors.InputError` naming it and
``--out``, and a design whose own run folder cannot be written stops the sweep unjournaled
(audit 8).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path

import numpy as np

from .errors import InputError, has_control

#: NumPy's trapezoid rule: np.trapezoid since NumPy 2.0, np.trapz (the same function) before;
#: pyproject allows NumPy 1.26 (scipy.integrate.trapezoid would cost each worker 0.3-0.45 s of
#: import)
_trapezoid = getattr(np, "trapezoid", None) or np.trapz

__all__ = ["Sweep", "load_sweep", "run_sweep", "run_design", "design_metrics", "SweepResult",
           "default_sweep_path", "design_hash", "HEADLINE"]

TOP_KEYS = ("name", "scenario", "robot", "combine", "fixed", "parameter")
PARAM_KEYS = ("key", "values", "range", "random", "count", "seed", "legs")
COMBINE = ("grid", "zip")
MAX_DESIGNS = 100_000
ACTUATOR_TYPES = ("tau2", "tau6", "tau19")
#: the metrics drawn against the parameters (when present in the table)
HEADLINE = tuple(f"{a}_{q}" for a in ACTUATOR_TYPES
                 for q in ("peak_dynamic_Nm", "rms_dynamic_Nm", "peak_power_dynamic_W")) + (
    "positive_work_dynamic_J", "cost_of_transport_dynamic", "smallest_reach_margin_m",
    "mu_required", "stability_margin", "wall_s")
#: summary tables of other collectors picked up, flattened, when a run has them (issues 11, 15)
OPTIONAL_TABLES = ("actuators_by_type", "energy")


def default_sweep_path() -> Path:
    from importlib import resources
    return Path(str(resources.files("octopod") / "data" / "sweep_default.toml"))


@dataclass
class Parameter:
    key: str                    # dotted key as written (robot keys with their "robot." prefix)
    values: list                # the values of the parameter, as given to the scenario/robot
    legs: tuple | None = None   # robot per-leg keys: the legs set (1-based), None = all

    @property
    def column(self) -> str:
        if self.legs is None:
            return self.key
        return f"{self.key}[{','.join(map(str, self.legs))}]"

    @property
    def is_robot(self) -> bool:
        return _is_robot_key(self.key)


@dataclass
class Sweep:
    """A validated sweep file."""
    name: str
    source: str
    scenario: str | None        # the base scenario file (absolute), None = built-in
    robot: str                  # robot file (absolute) for every design, "" = the scenario's
    combine: str
    fixed: dict
    parameters: list
    designs: list = field(default_factory=list)   # [{column: value}], in order
    base_robot_data: dict = field(default_factory=dict)
    #: the sweep file's bytes, as read once and parsed: what the sweep folder's copy holds
    raw: bytes = field(default=b"", repr=False)


def _is_robot_key(key: str) -> bool:
    return key.startswith("robot.") and key != "robot.file"


def _err(file, key, value, reason):
    return InputError(reason, file=file, key=key, value=value)


def _number(v):
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def _count(file, key, v):
    """A parameter's number of values: a whole number 1 .. :data:`MAX_DESIGNS`, checked before
    any is made (a range or random count of 1e12 was an allocation of terabytes)."""
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise _err(file, key, v, "expected a whole number >= 1")
    if v > MAX_DESIGNS:
        raise _err(file, key, v, f"more than {MAX_DESIGNS} values (a sweep has at most "
                   f"{MAX_DESIGNS} designs)")
    return v


def _value_kind(v):
    """A sweep value's kind as a column of ``sweep.parquet`` holds it (None: none of them)."""
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, (int, float)):
        return "number"             # 1 and 0.5 share a column of doubles
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "list"
    return None


def _column_problem(values):
    """Why a parameter's values cannot make one column of ``sweep.parquet`` and ``sweep.csv``
    (None: they can), found before any folder is made: the table is rebuilt after every design,
    and a column pyarrow cannot convert stopped the sweep with a folder neither ``--resume`` nor
    a new run could use."""
    kinds = {_value_kind(v) for v in values}
    if None in kinds or len(kinds) > 1:
        return ("values of one parameter must be all numbers, all strings, all booleans or all "
                "lists (one column of the design table): give them one kind, or split them "
                "into two sweeps")
    import pyarrow as pa
    try:
        pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError) as e:
        return (f"these values cannot share one column of the design table ({e}): give every "
                "value the same kind (lists of the same depth and kind of items, a whole number "
                "beyond 2**53 among decimals as a decimal)")
    return None


def load_sweep(path=None) -> Sweep:
    """Parse and validate a sweep file (the packaged example when ``path`` is None) and expand
    its designs.  Raises :class:`~octopod.errors.InputError` naming the file and the key."""
    from .limits import read_toml_file
    from .model import empty_path_error, load_robot, read_toml_once
    from .scenario import _SCHEMA, load_scenario, name_problem
    if path is not None and not isinstance(path, (str, os.PathLike)):
        # (a number was a TypeError; trust 11)
        raise InputError("expected a sweep file's path or None (the packaged example)",
                         file="load_sweep", key="path", value=type(path).__name__)
    empty = empty_path_error(path, "sweep", InputError, "the packaged example")
    if empty is not None:
        raise empty
    p = default_sweep_path() if path is None else Path(path)
    file = str(p)
    # a regular UTF-8 TOML file of bounded size, its numbers finite (as scenario files), read
    # once: the folder's copy is these bytes (trust 11: read again for the copy, an edit in
    # between was copied but not run)
    data, text = read_toml_once(p, "sweep", InputError)
    for k in data:
        if k not in TOP_KEYS:
            raise _err(file, k, None, f"unknown key (expected one of: {', '.join(TOP_KEYS)})")
    base = p.parent
    name = data.get("name", p.stem)
    why = name_problem(name) if isinstance(name, str) else "must be a string"
    if why is not None:
        raise _err(file, "name", name, f"{why} (the sweep's folder is runs/<name>)")

    def rel(key):
        v = data.get(key, "")
        if not isinstance(v, str):
            raise _err(file, key, v, "expected a file name (a string; \"\" for the default)")
        if not v:
            return None
        q = Path(v)
        return str((q if q.is_absolute() else base / q).resolve())

    scenario, robot = rel("scenario"), rel("robot") or ""
    combine = data.get("combine", "grid")
    if combine not in COMBINE:
        raise _err(file, "combine", combine, f"expected one of: {', '.join(COMBINE)}")

    # the base scenario and robot must be valid on their own: that is the sweep file's business
    try:
        load_scenario(scenario)
    except InputError as e:
        raise _err(file, "scenario", data.get("scenario"), f"the base scenario is not valid: "
                   f"{e}") from None
    if scenario is None:
        scenario_data = {}
    else:
        scenario_data = read_toml_file(scenario, "scenario", InputError)
    if not robot:
        rf = scenario_data.get("robot", {}).get("file", "")
        robot_path = (str((Path(scenario).parent / rf).resolve()) if rf else None)
    else:
        robot_path = robot
    try:
        n_legs = load_robot(robot_path).n_legs          # per-leg keys are lists of n_legs
    except InputError as e:
        raise _err(file, "robot", data.get("robot"), f"the robot is not valid: {e}") from None
    from .model import builtin_robot_path
    robot_data = read_toml_file(robot_path or builtin_robot_path(), "robot", InputError)

    def check_key(where, key, legs=None, sample=None):
        """An unknown key is the sweep file's error; a value is checked by the design."""
        if not isinstance(key, str) or not key:
            raise _err(file, where, key, "expected a dotted key such as \"gait.stride\"")
        if _is_robot_key(key):
            node = robot_data
            for part in key.split(".")[1:]:
                if not isinstance(node, dict) or part not in node:
                    # a key the file leaves out (an optional table): known if the robot loader
                    # accepts it with a value of the sweep's (any other complaint is the value's)
                    try:
                        load_robot(robot_path, {key.removeprefix("robot."): sample})
                    except InputError as e:
                        if "unknown key" in e.reason or legs is not None:
                            raise _err(file, where, key, "not a key of the robot file "
                                       f"{robot_path or '<built-in robot>'}") from None
                    return
                node = node[part]
            if isinstance(node, dict):
                raise _err(file, where, key, "names a table of the robot file, not a value")
            if legs is not None and not (isinstance(node, list) and len(node) == n_legs):
                raise _err(file, where.replace("key", "legs"), legs,
                           f"'legs' applies to per-leg keys (a list of {n_legs}), not to {key}")
            return
        parts = key.split(".")
        table, leaf = (parts[0], parts[1]) if len(parts) == 2 else ("", parts[0])
        if len(parts) > 2 or table not in _SCHEMA or leaf not in _SCHEMA[table] \
                or (table == "" and leaf in _SCHEMA):
            known = sorted(f"{t}.{k}" if t else k for t, ks in _SCHEMA.items() for k in ks)
            raise _err(file, where, key, "not a scenario key (one of: " + ", ".join(known)
                       + ") nor a robot-file key robot.<table>.<key>")
        if legs is not None:
            raise _err(file, where.replace("key", "legs"), legs,
                       "'legs' applies to per-leg robot keys only")

    fixed = data.get("fixed", {})
    if not isinstance(fixed, dict):
        raise _err(file, "fixed", fixed, "expected a table of dotted keys and values")
    for k in fixed:
        if isinstance(fixed[k], dict):
            raise _err(file, f"fixed.{k}", fixed[k], "expected a value, not a table (quote the "
                       "dotted key: \"gait.stride\" = 0.2)")
        check_key(f"fixed.{k}", k, sample=fixed[k])

    raw = data.get("parameter", [])
    if not isinstance(raw, list) or not raw or not all(isinstance(x, dict) for x in raw):
        raise _err(file, "parameter", None, "expected one or more [[parameter]] tables")
    params, seen = [], set()
    for i, t in enumerate(raw):
        where = f"parameter[{i}]"
        for k in t:
            if k not in PARAM_KEYS:
                raise _err(file, f"{where}.{k}", None,
                           f"unknown key (expected one of: {', '.join(PARAM_KEYS)})")
        key = t.get("key")
        legs = t.get("legs")
        if not isinstance(key, str) or not key:
            raise _err(file, f"{where}.key", key, "expected a dotted key such as \"gait.stride\"")
        kinds = [k for k in ("values", "range", "random") if k in t]
        if len(kinds) != 1:
            raise _err(file, where, key, "give exactly one of 'values', 'range' or 'random'")
        kind = kinds[0]
        if kind != "random" and ("seed" in t or "count" in t):
            raise _err(file, f"{where}.{'seed' if 'seed' in t else 'count'}", None,
                       "'count' and 'seed' go with 'random' (a range has its count inside)")
        if kind == "values":
            values = t["values"]
            if not isinstance(values, list) or not values:
                raise _err(file, f"{where}.values", values, "expected a non-empty list")
        elif kind == "range":
            r = t["range"]
            if not isinstance(r, list) or len(r) != 3 or not _number(r[0]) \
                    or not _number(r[1]):
                raise _err(file, f"{where}.range", r, "expected [start, stop, count] (both "
                           "ends included)")
            n = _count(file, f"{where}.range", r[2])
            values = [float(r[0])] if n == 1 else np.linspace(r[0], r[1], n).tolist()
        else:
            r = t["random"]
            if not isinstance(r, list) or len(r) != 2 or not all(map(_number, r)) \
                    or r[1] < r[0]:
                raise _err(file, f"{where}.random", r, "expected [low, high] with low <= high")
            if "count" not in t:
                raise _err(file, f"{where}.count", None, "random samples need a 'count'")
            n = _count(file, f"{where}.count", t["count"])
            seed = t.get("seed", 0)
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise _err(file, f"{where}.seed", seed, "expected a whole number >= 0")
            values = np.random.default_rng(seed).uniform(r[0], r[1], n).tolist()
        check_key(f"{where}.key", key, legs, sample=values[0])
        if legs is not None:
            if not isinstance(legs, list) or not legs or any(
                    isinstance(x, bool) or not isinstance(x, int) or not 1 <= x <= n_legs
                    for x in legs) or len(set(legs)) != len(legs):
                raise _err(file, f"{where}.legs", legs,
                           f"expected distinct leg numbers 1..{n_legs}")
            legs = tuple(legs)
        if legs is not None and not all(_number(v) for v in values):
            raise _err(file, f"{where}.{kind}", values, "with 'legs', every value is one number "
                       "(set on each of those legs)")
        why = _column_problem(values)
        if why is not None:
            raise _err(file, f"{where}.{kind}", values, f"{key}: {why}")
        par = Parameter(key=key, values=values, legs=legs)
        if par.column in seen or key in fixed:
            raise _err(file, f"{where}.key", key, "given twice (as a parameter or in [fixed])")
        seen.add(par.column)
        params.append(par)
    if combine == "zip":
        n0 = len(params[0].values)
        for i, par in enumerate(params):
            if len(par.values) != n0:
                raise _err(file, f"parameter[{i}]", par.key, f"combine = \"zip\" needs as many "
                           f"values in every parameter: {len(par.values)} here, {n0} in the "
                           "first")
        combos = list(zip(*(par.values for par in params)))
    else:
        total = math.prod(len(par.values) for par in params)
        if total > MAX_DESIGNS:
            raise _err(file, "parameter", total, f"more than {MAX_DESIGNS} designs")
        combos = list(product(*(par.values for par in params)))
    designs = [{par.column: v for par, v in zip(params, c)} for c in combos]
    return Sweep(name=name, source=file, scenario=scenario, robot=robot, combine=combine,
                 fixed=dict(fixed), parameters=params, designs=designs,
                 base_robot_data=robot_data, raw=text)


def _overrides(sweep: Sweep, design: dict):
    """A design's scenario overrides and robot-file overrides (keys without "robot.")."""
    sc, rb = {}, {}

    def robot_value(key, v, legs):
        k = key.removeprefix("robot.")
        node = sweep.base_robot_data
        for part in k.split("."):
            node = node.get(part) if isinstance(node, dict) else None   # None: not in the file
        n_legs = len(sweep.base_robot_data.get("geometry", {}).get("dx", ()))
        per_leg = isinstance(node, list) and len(node) == n_legs
        if legs is not None or (per_leg and _number(v)):
            node = list(node)
            for leg in legs or range(1, n_legs + 1):
                node[leg - 1] = v
            v = node
        rb[k] = v

    for k, v in sweep.fixed.items():
        if _is_robot_key(k):
            robot_value(k, v, None)
        else:
            sc[k] = v
    if sweep.robot:
        sc["robot.file"] = sweep.robot
    for par in sweep.parameters:
        v = design[par.column]
        if par.is_robot:
            robot_value(par.key, v, par.legs)
        else:
            sc[par.key] = v
    return sc, rb


def design_hash(sc, robot) -> str:
    """The key of a design for ``resume``: SHA-256 of the resolved scenario (without its
    comment lines, which name the source file) and of the robot's TOML text."""
    from .scenario import scenario_toml
    text = "\n".join(ln for ln in scenario_toml(sc).splitlines() if not ln.startswith("#"))
    return hashlib.sha256((text + "\n---\n" + robot.text).encode()).hexdigest()


def resolve(sweep: Sweep, design: dict):
    """A design's validated scenario and robot, or the InputError that rejects its values
    (named "design: key ..." rather than "command line: ...")."""
    from .scenario import load_scenario, robot_for
    sc_over, rb_over = _overrides(sweep, design)
    # (a robot override's error names the design too: scenario._robot)
    sc = load_scenario(sweep.scenario, sc_over or None, robot_overrides=rb_over or None,
                       override_source="design")
    return sc, robot_for(sc)


# ---------------------------------------------------------------- metrics of one run

def _flatten(prefix, obj, out):
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(f"{prefix}_{k}" if prefix else str(k), v, out)
    elif isinstance(obj, bool):
        out[prefix] = obj
    elif isinstance(obj, (int, float)):
        out[prefix] = float(obj)


def positive_work(table: dict, modes=("", "_static")) -> dict:
    """Positive mechanical work ∫ max(τ θ̇, 0) dt of every actuator (trapezoid rule on the
    samples), by results column: {"leg1_tau19": J, "leg1_tau19_static": J, ...}."""
    t = np.asarray(table["t"], float)
    out = {}
    n_legs = sum(1 for k in table if re.fullmatch(r"leg\d+_q2_d", k))      # the table's legs
    for i in range(1, n_legs + 1):
        for a in ACTUATOR_TYPES:
            rate = np.asarray(table[f"leg{i}_q{a[3:]}_d"], float)
            for s in modes:
                col = f"leg{i}_{a}{s}"
                if col in table:
                    p = np.maximum(np.asarray(table[col], float) * rate, 0.0)
                    out[col] = float(_trapezoid(p, t))
    return out


def path_length(table: dict) -> float:
    """Distance travelled by module 1's centre of mass (sum of the chords between samples)."""
    xyz = np.stack([np.asarray(table[f"m1_{c}"], float) for c in "xyz"], -1)
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=-1).sum())


def design_metrics(summary: dict, table: dict | None = None) -> dict:
    """The headline metrics of one run (a row of ``sweep.parquet``), from its ``summary.json``
    and, when given, its results columns (positive work, cost of transport).

    Always: per actuator type (``tau2``, ``tau6``, ``tau19``; max over the eight legs, RMS over
    the legs = √(mean of the legs' mean squares)) ``<a>_peak_<mode>_Nm``, ``<a>_rms_<mode>_Nm``,
    ``<a>_peak_power_<mode>_W`` (mode dynamic/static), ``<a>_peak_speed_rad_s``;
    ``smallest_reach_margin_m`` and its ``_leg``.  With the results table:
    ``<a>_positive_work_<mode>_J``, ``positive_work_<mode>_J`` (all 24 actuators),
    ``path_length_m`` and ``cost_of_transport_<mode>`` = W⁺ / (m g d).
    Optional parts, when the summary has them (issues 11 and 15): every numeric leaf of
    ``actuators_by_type``, ``energy``, ``mu_required`` and the stability margins, flattened with
    "_" (a name this function already computes is not overwritten); from ``feasibility``,
    ``feasible_<check>`` and ``<check>_worst`` per check; ``mu_required`` (and ``_dynamic``,
    ``_static``) from ``friction_needed``, the smallest ``stability_margin``,
    ``m1_/m2_stability_margin`` and ``zmp_margin`` from ``feasibility.stability``.
    ``feasible``: every check passes, friction judged by whether *some* distribution fits the
    cones (``mu_required`` ≤ μ) rather than by the solver's own one (True when the summary has
    no feasibility table: the run completed)."""
    m = {}
    act = summary.get("actuators", {})
    modes = [md for md in ("dynamic", "static")
             if any(md in e for e in act.values() if isinstance(e, dict))]
    for a in ACTUATOR_TYPES:
        legs = [e for k, e in act.items() if re.fullmatch(rf"leg\d+_{a}", k)]
        if not legs:
            continue
        for md in modes:
            e = [leg[md] for leg in legs]
            m[f"{a}_peak_{md}_Nm"] = max(x["peak_abs_torque_Nm"] for x in e)
            m[f"{a}_rms_{md}_Nm"] = math.sqrt(sum(x["rms_torque_Nm"] ** 2 for x in e) / len(e))
            m[f"{a}_peak_power_{md}_W"] = max(x["peak_mechanical_power_W"] for x in e)
        m[f"{a}_peak_speed_rad_s"] = max(leg["peak_abs_rate_rad_s"] for leg in legs)
    reach = summary.get("smallest_reach_margin")
    if reach:
        m["smallest_reach_margin_m"] = float(reach["margin_m"])
        m["smallest_reach_margin_leg"] = int(reach["leg"])
    if table is not None:
        suffixes = {"dynamic": "", "static": "_static"}
        work = positive_work(table, tuple(suffixes[md] for md in modes))
        d = path_length(table)
        m["path_length_m"] = d
        mass = summary.get("robot", {}).get("total_mass_kg")
        g = summary.get("inputs", {}).get("dynamics", {}).get("gravity")
        for md in modes:
            s = suffixes[md]
            total = 0.0
            for a in ACTUATOR_TYPES:
                w = sum(v for k, v in work.items() if re.fullmatch(rf"leg\d+_{a}{s}", k))
                m[f"{a}_positive_work_{md}_J"] = w
                total += w
            m[f"positive_work_{md}_J"] = total
            denom = (mass or 0.0) * (g or 0.0) * d
            m[f"cost_of_transport_{md}"] = total / denom if denom > 0 else float("nan")
    # -- optional parts: tables other collectors add (picked up when present)
    for name in OPTIONAL_TABLES:
        if name in summary:
            flat = {}
            _flatten("" if name == "actuators_by_type" else name, summary[name], flat)
            for k, v in flat.items():
                m.setdefault(k, v)
    feas = summary.get("feasibility")
    # the run's headline feasibility numbers (octopod.feasibility): the friction each mode needs
    # and the smallest stability margins
    need = summary.get("friction_needed")
    if isinstance(need, dict):
        for md, v in need.items():
            if _as_float(v) is not None:
                m[f"mu_required_{md}"] = _as_float(v)
        head = _as_float(need.get("dynamic", need.get("static")))
        if head is not None:
            m.setdefault("mu_required", head)
    stab = feas.get("stability") if isinstance(feas, dict) else None
    if isinstance(stab, dict):
        if _as_float(stab.get("worst")) is not None:
            m.setdefault("stability_margin", _as_float(stab["worst"]))
        for k in ("m1_stability_margin", "m2_stability_margin", "zmp_margin"):
            if isinstance(stab.get(k), dict) and _as_float(stab[k].get("worst")) is not None:
                m.setdefault(k, _as_float(stab[k]["worst"]))
    verdict = True
    if isinstance(feas, dict):
        exists = isinstance(feas.get("friction"), dict) and \
            isinstance(feas["friction"].get("mu_required"), dict)
        for check, e in feas.items():
            if isinstance(e, dict) and e.get("applicable") is False:
                continue            # a check that does not apply (stability with gravity 0)
            if isinstance(e, dict) and "pass" in e:
                m[f"feasible_{check}"] = bool(e["pass"])
                w = e.get("worst")
                if _number(w):
                    m[f"{check}_worst"] = float(w)
                # the design is feasible when *some* force distribution is: friction by the μ
                # it needs (whatever the solver's own distribution does), which also implies
                # pushing feet (the unilateral check judges the solver's distribution)
                if check == "friction" and exists:
                    ok = bool(e["mu_required"]["pass"])
                    m["feasible_friction_exists"] = ok
                elif check == "unilateral" and exists:
                    continue
                else:
                    ok = bool(e["pass"])
                verdict = verdict and ok
    m["feasible"] = verdict
    return m


def _as_float(v):
    """A summary number (strict JSON writes ±inf as the strings "inf", "-inf") as a float."""
    if isinstance(v, str) and v in ("inf", "-inf"):
        return float(v)
    return float(v) if _number(v) else None


# ---------------------------------------------------------------- one design on a worker

def run_design(sc, folder: str | None, keep: bool) -> dict:
    """Run one design (on a Dask worker): :func:`octopod.runner.run` with ``jobs=1``, no plots,
    Parquet results, into ``folder`` (kept) or a temporary folder (deleted).  Never raises: a
    failure is returned as ``error``."""
    import pyarrow.parquet as pq

    from .runner import run
    t0, c0 = time.perf_counter(), time.process_time()
    tmp = None
    target = None
    folder_error = None         # the run's folder could not be written: not the design's fault
    try:
        if folder is None:
            tmp = tempfile.mkdtemp(prefix="octopod-design-")
            target = Path(tmp) / "run"
        else:
            target = Path(folder)
        # no report (a sweep reads numbers); force: a kept folder of an interrupted earlier try
        # of this very design (OutputFolder still refuses anything that is not a run folder)
        result = run(sc, out=target, fmt="parquet", plots=False, jobs=1, report=False,
                     force=True)
        with _arrow_file(target / "results.parquet", "rb") as source:
            table = pq.read_table(source).to_pydict()
        metrics, error = design_metrics(result.summary, table), ""
        warnings = list(result.warnings)
    except InputError as e:
        metrics, error, warnings = {"feasible": False}, str(e), []
        if target is not None and e.key == "--out" and e.file == os.path.abspath(target):
            # the run's own output folder (runner.run and OutputFolder name it so): a full
            # disk, a read-only one, something in the way of runs/<hash>/ (audit 8); the
            # system's words for an OSError (pyarrow's own are longer)
            ctx = e.__context__
            folder_error = (f"cannot write the output folder ({_strerror(ctx)})"
                            if isinstance(ctx, OSError) else e.reason)
    except OSError as e:
        # the temporary folder not made, the run's table not read back: the disk's, not the
        # design's (a sweep's own computations raise InputError or a bug's exception)
        metrics, error, warnings = {"feasible": False}, f"{type(e).__name__}: {e}", []
        folder_error = f"cannot write the output folder ({_strerror(e)})"
    except Exception as e:  # noqa: BLE001 - a bug in one design must not stop the sweep
        metrics, error, warnings = {"feasible": False}, f"{type(e).__name__}: {e}", []
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    out = {"metrics": metrics, "error": error, "warnings": len(warnings),
           "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
           "worker_pid": os.getpid()}
    if folder_error is not None:
        out["folder_error"] = folder_error
        out["folder"] = str(target) if target is not None else tempfile.gettempdir()
        out["temporary"] = folder is None
        out["tmpdir"] = tempfile.gettempdir()
    return out


def _strerror(e: OSError) -> str:
    """An OSError's reason as the system says it ("No space left on device"; pyarrow's own
    words, "Error writing bytes to file. Detail: ...", are longer)."""
    if e.errno:
        try:
            return os.strerror(e.errno)
        except ValueError:
            pass
    return e.strerror or str(e) or type(e).__name__


# ---------------------------------------------------------------- the sweep on the client

@dataclass
class SweepResult:
    folder: Path
    rows: list                  # one dict per design, in design order
    ran: int                    # designs run by this call
    skipped: int                # designs found in the journal (resume)
    failed: int                 # rows with an error
    wall_s: float
    figures: list = field(default_factory=list)
    parameters: list = field(default_factory=list)   # the parameter columns
    no_figures: str | None = None   # why no figure was drawn where figures were asked for
    notes: list = field(default_factory=list)       # lines for the user (a lock file replaced)


#: the errors of a folder that cannot be written for want of permission (or a read-only mount)
_READ_ONLY = (errno.EACCES, errno.EPERM, errno.EROFS)


def _cannot_claim(folder: Path, e: OSError) -> InputError:
    """The folder's lock file could not be made: one line saying what to change (trust 11: a
    bare "cannot write the sweep folder (Permission denied)"); ``read_only`` set where it is for
    want of permission, which :func:`run_sweep` says of a finished sweep's folder."""
    read_only = e.errno in _READ_ONLY
    err = InputError(f"cannot write the sweep folder ({_strerror(e)}): "
                     + ("make it writable (chmod u+w), or choose another --out" if read_only
                        else "choose another --out"), file=str(folder), key="--out")
    err.read_only, err.why = read_only, _strerror(e)
    return err


class _Journal:
    """``journal.jsonl``: one JSON line per finished design, flushed and synced."""

    def __init__(self, path: Path):
        self.path = path

    def read(self) -> dict:
        done = {}
        if self.path.exists():
            for line in self.path.read_text(encoding="utf-8").splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue                    # a line cut by a crash: that design reruns
                if not _is_record(rec):
                    continue                    # (edited by hand: likewise; trust 10, it was
                    #                              an internal error, TypeError or ValueError)
                done[rec["design_hash"]] = rec
        return done

    def append(self, rec: dict):
        """One line, written by one system call and synced; after a line cut by a crash (no
        newline at the end of the file) the record starts on a line of its own."""
        data = (json.dumps(rec, default=_json_default) + "\n").encode("utf-8")
        fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            size = os.fstat(fd).st_size
            if size and os.pread(fd, 1, size - 1) != b"\n":
                data = b"\n" + data
            try:
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view):]
                os.fsync(fd)
            except OSError:
                # (a full disk: the part written taken back, no half line left in the journal)
                try:
                    os.ftruncate(fd, size)
                except OSError:
                    pass
                raise
        finally:
            os.close(fd)


def _is_record(rec) -> bool:
    """Whether a journal line holds a record of the shape a sweep writes (:func:`_submit`): a
    design hash, its metrics (numbers, booleans, strings), an error message and times."""
    if not isinstance(rec, dict) or not isinstance(rec.get("design_hash"), str):
        return False
    metrics = rec.get("metrics", {})
    if not isinstance(metrics, dict) or not all(
            v is None or isinstance(v, (bool, int, float, str)) for v in metrics.values()):
        return False
    return isinstance(rec.get("error", ""), str) and all(
        rec.get(k) is None or (isinstance(rec[k], (int, float)) and not isinstance(rec[k], bool))
        for k in ("wall_s", "cpu_s"))


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o))


def _row(sweep: Sweep, index: int, design: dict, rec: dict) -> dict:
    row = {"design": index}
    row.update(design)
    # (a metric named as a parameter or a column of the table's own, from a journal line edited
    # by hand, is not taken: it silently replaced the design's value, review 10b)
    row.update({k: v for k, v in rec.get("metrics", {}).items()
                if k not in row and k not in ("wall_s", "error", "design_hash")})
    row["wall_s"] = rec.get("wall_s", float("nan"))
    row["error"] = rec.get("error", "")
    row["design_hash"] = rec["design_hash"]
    return row


def table_columns(rows: list, sweep: Sweep):
    """The table's columns {name: [value per row]}: design, the parameters, the metrics (in the
    order they first appear), feasible, wall_s, error, design_hash; a metric a row lacks (a failed
    design) is NaN."""
    params = [par.column for par in sweep.parameters]
    metric_cols = []
    for r in rows:
        for k in r:
            if k not in metric_cols and k not in params and k not in (
                    "design", "wall_s", "error", "design_hash", "feasible"):
                metric_cols.append(k)
    cols = ["design", *params, *metric_cols, "feasible", "wall_s", "error", "design_hash"]
    data = {c: [r.get(c) for r in rows] for c in cols}
    for c in metric_cols + ["wall_s"]:
        if all(v is None or isinstance(v, float) for v in data[c]):
            data[c] = [float("nan") if v is None else v for v in data[c]]
    return data


def uniform_rows(rows: list, sweep: Sweep) -> list:
    """The rows with every column of the table (see :func:`table_columns`)."""
    data = table_columns(rows, sweep)
    return [{c: data[c][i] for c in data} for i in range(len(rows))]


def _cannot_write(path: Path, e: OSError, what="it") -> InputError:
    """A file of the sweep folder that cannot be written (a full disk, a read-only one...): one
    line naming the file and ``--out`` (as ``octopod run``'s output folder; audit 8: a full
    disk was an internal error, exit 1).  The journal keeps every design finished so far."""
    return InputError(f"cannot write {what} ({_strerror(e)}); the journal keeps every finished "
                      "design: make room (or choose another --out) and continue the sweep with "
                      "--resume", file=str(path), key="--out")


def _arrow_file(path: Path, mode: str):
    """``path`` as pyarrow takes it, in a ``with``: the path itself or, where its bytes are not
    UTF-8 (a folder named in another encoding, which pyarrow cannot encode: trust 10, an
    internal error after every design had run), the file opened by Python in ``mode``."""
    try:
        os.fsencode(path).decode("utf-8")
    except UnicodeDecodeError:
        return open(path, mode)
    return contextlib.nullcontext(path)


def write_table(rows: list, folder: Path, sweep: Sweep):
    """``sweep.parquet`` and ``sweep.csv`` from the rows, each written to a temporary file and
    renamed into place (a reader never sees a half-written table).  A file that cannot be
    written raises :class:`InputError` naming it and ``--out``, its temporary file removed."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    data = table_columns(rows, sweep)
    cols = list(data)
    try:
        table = pa.table(data)
    except pa.ArrowException as e:
        # a metric of mixed kinds (a number in one record, text in another): a journal line
        # edited by hand (review 10b: an internal error at --resume)
        raise InputError(f"the journal's records do not make one table ({str(e)[:120]}): a "
                         "line was edited by hand; remove it (its design runs again with "
                         "--resume) or choose another --out", file=str(folder / "journal.jsonl"),
                         key="--out") from None
    flat = pa.table({c: (pa.array([json.dumps(v) if isinstance(v, list) else v
                                   for v in data[c]]) if pa.types.is_list(table[c].type)
                         else table[c]) for c in cols})
    for name, write, t in (("sweep.parquet", pq.write_table, table),
                           ("sweep.csv", pacsv.write_csv, flat)):
        tmp = folder / f".{name}.partial"
        try:
            with _arrow_file(tmp, "wb") as where:
                write(t, where)
            os.replace(tmp, folder / name)
        except OSError as e:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            raise _cannot_write(folder / name, e) from None


def _fmt_eta(s):
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
    return f"{s // 60}:{s % 60:02d}"


#: the lock file of a sweep folder, held (``flock``) by the sweep writing it
LOCK_NAME = ".sweep.lock"
#: what a sweep writes in its lock file, and all it writes: "<process id> <host name>\n".  A
#: ``.sweep.lock`` that holds anything else (or is not a regular file) is not a sweep's: it is
#: the user's, never truncated, taken over or removed (trust 9)
_LOCK_TEXT = re.compile(rb"[0-9]+ [^\s]+\n")


def _lock_text() -> bytes:
    import socket
    return f"{os.getpid()} {socket.gethostname()}\n".encode()


#: the most a sweep's lock file holds (a pid, a host name of at most 253 bytes); callers read
#: one byte more, so that a longer file, whatever its first bytes, is never taken for one
_LOCK_MAX = 512


def _is_sweep_lock_text(data: bytes) -> bool:
    """``data``: the first ``_LOCK_MAX + 1`` bytes of a file (review9: a user's file longer
    than that, starting like a lock, was taken for a killed sweep's and removed)."""
    return len(data) <= _LOCK_MAX and _LOCK_TEXT.fullmatch(data) is not None


def _is_sweep_lock(path: Path) -> bool:
    """Whether ``path`` is a sweep's lock file (held or left by a killed sweep): a regular file
    that holds exactly what a sweep writes there (:data:`_LOCK_TEXT`)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK)
    except OSError:
        return False
    try:
        return _is_sweep_lock_fd(fd)
    finally:
        os.close(fd)


def _is_sweep_lock_fd(fd: int, st=None) -> bool:
    """:func:`_is_sweep_lock` of an open file (``st``: its ``fstat``, if taken already)."""
    import stat
    st = os.fstat(fd) if st is None else st
    return stat.S_ISREG(st.st_mode) and _is_sweep_lock_text(os.pread(fd, _LOCK_MAX + 1, 0))


#: ``os.O_TMPFILE`` where the system has it (Linux): a lock file made nameless, locked and
#: written, then linked into the folder, so that no sweep ever sees it empty (None: made with
#: ``O_EXCL``, then locked and written)
_O_TMPFILE = getattr(os, "O_TMPFILE", None)


class _FolderClaim:
    """A sweep's claim on its folder, taken before its cluster starts and held to its end
    (audit 8: two sweeps started a second apart both passed the folder checks during the
    cluster's start-up and wrote one folder, interleaved).  The folder is made with
    ``os.mkdir`` (atomic) when it does not exist; then :data:`LOCK_NAME` is made in it, new
    (never over an existing file: linked into place from a nameless file already locked
    ``flock(LOCK_EX)`` and holding :data:`_LOCK_TEXT`, or opened ``O_EXCL`` where the system has
    no ``O_TMPFILE``): a second sweep (or ``--resume``) finds it locked and is refused at once.
    The lock is the kernel's, so a killed sweep leaves no claim, only its lock file, unlocked:
    the next sweep tells it from a user's file of that name by its text (:func:`_is_sweep_lock`)
    and removes it (locked, so that no other sweep takes it meanwhile) to make its own, whatever
    process it names (the lock, not the pid, tells a live sweep), and says so
    (:meth:`replaced_note`); a
    ``.sweep.lock`` of the user's is refused, exit 2, never truncated nor removed (trust 9).  The
    sweep's own lock file is removed at the end, while still locked, and only if it is still the
    file the sweep made (a sweep that locked the removed file sees it is no longer the one at
    that path and starts again)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.fd = None
        self.created = []           # folders this claim made, innermost first
        #: the text ("<pid> <host>") of a killed sweep's lock file this claim replaced, or None
        self.replaced = None

    @property
    def lock_path(self) -> Path:
        return self.folder / LOCK_NAME

    def _new_lock(self, text: bytes):
        """A new lock file of this sweep's at :attr:`lock_path`, locked and holding ``text``: its
        descriptor; :class:`FileExistsError` when a file is there."""
        import fcntl
        if _O_TMPFILE is not None:
            try:
                fd = os.open(self.folder, _O_TMPFILE | os.O_RDWR | os.O_CLOEXEC, 0o666)
            except OSError as e:
                if e.errno not in (errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL):
                    raise
            else:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)     # (nobody else sees it)
                    os.pwrite(fd, text, 0)
                except OSError:
                    os.close(fd)
                    raise
                try:
                    os.link(f"/proc/self/fd/{fd}", self.lock_path)   # never over a file
                    return fd
                except FileExistsError:
                    os.close(fd)
                    raise
                except OSError:
                    os.close(fd)        # (no /proc to link it from: made as below)
        fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW
                     | os.O_CLOEXEC, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            # another sweep opened it in this instant (and, finding it empty, refuses it): this
            # sweep's own empty file removed, not left behind, and made again
            with contextlib.suppress(OSError):
                if os.path.samestat(os.fstat(fd), os.stat(self.lock_path,
                                                          follow_symlinks=False)):
                    os.unlink(self.lock_path)
            os.close(fd)
            raise FileExistsError(errno.EEXIST, "locked", str(self.lock_path)) from None
        try:
            os.pwrite(fd, text, 0)
        except OSError:                 # (a full disk: the empty file is not left behind)
            os.unlink(self.lock_path)
            os.close(fd)
            raise
        return fd

    def take(self):
        import fcntl
        folder = self.folder
        made = []                   # innermost first, each recorded as soon as it is made
        try:
            for q in [*reversed(folder.parents), folder]:    # outermost first, one by one
                if os.path.lexists(q):
                    continue
                try:
                    os.mkdir(q)
                except FileExistsError:
                    continue                                 # (made meanwhile: not ours)
                made.insert(0, q)
            text = _lock_text()
            empty = 0
            for _ in range(100):
                try:
                    fd = self._new_lock(text)
                    break
                except FileExistsError:
                    pass
                try:
                    fd = os.open(self.lock_path, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC)
                except FileNotFoundError:
                    continue            # removed by the sweep that just ended: make it again
                except OSError:         # (a folder, a link of that name: the user's)
                    raise self._not_ours() from None
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    data = os.pread(fd, _LOCK_MAX + 1, 0)
                    os.close(fd)
                    holder = data.decode("utf-8", "replace").split() \
                        if _is_sweep_lock_text(data) else []
                    who = f" (process {holder[0]} on {holder[1]})" if len(holder) >= 2 else ""
                    raise InputError(f"another sweep is writing this folder{who}: wait for it "
                                     "to end (then continue it with --resume if needed), or "
                                     "choose another --out; nothing in it was changed",
                                     file=str(folder), key="--out") from None
                try:
                    same = os.path.samestat(os.fstat(fd), os.stat(self.lock_path,
                                                                  follow_symlinks=False))
                except FileNotFoundError:
                    same = False
                if not same:
                    os.close(fd)        # removed by the sweep that just ended: again
                    continue
                import stat
                st = os.fstat(fd)
                if stat.S_ISREG(st.st_mode) and st.st_size == 0 and empty < 20:
                    # empty: another sweep's, made O_EXCL an instant ago and not yet locked
                    # (review9); left to it, looked at again (a user's empty file, still
                    # empty after a second, is refused below)
                    os.close(fd)
                    empty += 1
                    time.sleep(0.05)
                    continue
                if not _is_sweep_lock_fd(fd, st):
                    os.close(fd)
                    raise self._not_ours()
                # a killed sweep's, unlocked: removed while locked (no other sweep takes it
                # meanwhile), and this sweep's made anew.  The flock is the truth, not the text:
                # a process that holds no lock on it is no sweep of this folder, whatever pid it
                # names (pid 1 is always alive, and a killed sweep's pid is reused); said in
                # :meth:`replaced_note` (trust 10: it was taken over without a word)
                self.replaced = os.pread(fd, _LOCK_MAX + 1, 0).decode("utf-8", "replace").strip()
                os.unlink(self.lock_path)
                os.close(fd)
            else:
                raise InputError("its lock file keeps being replaced: choose another --out",
                                 file=str(folder), key="--out")
            self.fd = fd
            self.created = made
        except (OSError, InputError) as e:
            if self.fd is None:
                self._remove_created(made)
            self.release(remove=True)
            if isinstance(e, InputError):
                raise
            raise _cannot_claim(folder, e) from None
        return self

    def replaced_note(self):
        """One line saying that a lock file left by a sweep that no longer runs was replaced
        (None when there was none)."""
        if self.replaced is None:
            return None
        pid, _, host = self.replaced.partition(" ")
        return (f"{self.lock_path}: replaced a lock file left by a sweep that no longer runs "
                f"(it names process {pid} on {host}, but no process holds its lock, which a "
                "running sweep always does)")

    def _not_ours(self) -> InputError:
        return InputError(f"is not a sweep's lock file (a sweep's holds its process and host, "
                          f"e.g. \"{_lock_text().decode().strip()}\"): a sweep keeps its lock "
                          "there, so it does not write this folder: move the file, or choose "
                          "another --out; nothing in it was changed", file=str(self.lock_path),
                          key="--out")

    def _remove_created(self, made):
        for q in made:                                  # innermost first
            try:
                q.rmdir()
            except OSError:
                break

    def release(self, remove=False):
        """The lock file removed, if it is still the one this sweep made, and the lock
        released; with ``remove``, the folders the claim made too (a sweep that never opened
        its folder: nothing left behind)."""
        if self.fd is None:
            return
        try:
            if os.path.samestat(os.fstat(self.fd), os.stat(self.lock_path,
                                                           follow_symlinks=False)):
                self.lock_path.unlink()
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None
        if remove:
            self._remove_created(self.created)
        self.created = []


def _check_folder(folder: Path, journal, resume: bool, draws: bool = False,
                  journal_check: bool = True):
    """Never write into a folder that is not this sweep's own: an existing --out must be empty
    (or hold only a sweep's :data:`LOCK_NAME`, :func:`_is_sweep_lock`) or hold a sweep's
    journal, and that journal is continued only with ``resume`` (nothing of the user's is ever
    overwritten; ``journal_check`` False leaves that test to the check made once the folder is
    claimed: trust 10, a sweep still running there holds the journal, and the second one was
    told to use --resume instead of to wait for it).  A folder name longer than
    the system's (255 bytes, as ``octopod run``'s :data:`~octopod.results.NAME_MAX`) is refused
    before anything is made; so is a ``figures/`` that is a symbolic link or not a folder (never
    followed, audit 8b), and, where the sweep ``draws`` figures, a ``figures/<metric>.png`` that
    is not one this sweep drew (:func:`_figures_not_ours`)."""
    from .results import NAME_MAX
    if any(len(os.fsencode(part)) > NAME_MAX for part in folder.parts):
        raise InputError(f"folder name is longer than {NAME_MAX} bytes", file=str(folder),
                         key="--out")
    if journal_check and journal.path.exists() and not resume:
        raise InputError("this folder holds an earlier sweep's journal: continue it with "
                         "--resume, or choose another --out", file=str(folder), key="--out")
    if folder.exists() or folder.is_symlink():
        if folder.is_symlink():
            # (was "exists and is not a folder" for a link to one: trust 10)
            raise InputError("is a symbolic link: a sweep writes only into a folder of its "
                             "own, never through a link; give the folder's own path, or "
                             "another --out", file=str(folder), key="--out")
        if not folder.is_dir():
            raise InputError("exists and is not a folder: choose another --out",
                             file=str(folder), key="--out")
        others = [e.name for e in os.scandir(folder)
                  if e.name != LOCK_NAME or not _is_sweep_lock(Path(e.path))]
        if others == [LOCK_NAME]:               # (a file of the user's of that name alone)
            raise _FolderClaim(folder)._not_ours()
        if others and not journal.path.is_file():
            raise InputError("exists and is not an octopod sweep folder (it has no "
                             "journal.jsonl): choose another --out; nothing in it was changed",
                             file=str(folder), key="--out")
        _check_figures(folder, draws)


FIGURES = "figures"
#: in ``figures/``, what the sweep drew there: each file's name and SHA-256
FIGURES_RECORD = ".octopod-figures.json"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _figures_record(fig: Path) -> dict:
    """``{name: sha256}`` of the figures a sweep drew into ``fig`` (empty: no record, or one
    that cannot be read or is not a regular file)."""
    p = fig / FIGURES_RECORD
    try:
        if p.is_symlink() or not p.is_file():
            return {}
        rec = json.loads(p.read_text(encoding="utf-8")).get("figures", {})
    except (OSError, ValueError, AttributeError):
        return {}
    return {k: v for k, v in rec.items() if isinstance(k, str) and isinstance(v, str)} \
        if isinstance(rec, dict) else {}


def _is_ours(p: Path, record: dict) -> bool:
    """Whether ``p`` is a regular file (not a link) that the record lists with its content's
    hash: a figure this sweep drew and nobody changed since."""
    try:
        return (p.name in record and not p.is_symlink() and p.is_file()
                and _sha256(p) == record[p.name])
    except OSError:
        return False


def _figures_not_ours(folder: Path) -> list:
    """The ``figures/<metric>.png`` (of the :data:`HEADLINE` metrics, the names a sweep draws)
    present in ``folder`` but not this sweep's (no record of them, or another content)."""
    fig = folder / FIGURES
    if not fig.is_dir() or fig.is_symlink():
        return []
    record = _figures_record(fig)
    return [p for p in (fig / f"{m}.png" for m in HEADLINE)
            if os.path.lexists(p) and not _is_ours(p, record)]


def _not_ours_error(folder: Path, p: Path) -> InputError:
    return InputError(f"{FIGURES}/{p.name} is not one this sweep drew: move it, or choose "
                      "another --out", file=str(folder), key="--out")


def _check_figures(folder: Path, draws: bool):
    """``figures/`` must be a folder of its own (a symbolic link or a file is refused, never
    followed: audit 8b, a sweep wrote through a link into a user's folder); where the sweep
    draws, no figure name of it may be taken by a file the sweep did not draw."""
    fig = folder / FIGURES
    if os.path.lexists(fig) and (fig.is_symlink() or not fig.is_dir()):
        raise InputError(f"{FIGURES} is {'a symbolic link' if fig.is_symlink() else 'not a folder'}"
                         ": a sweep never writes through it; move it, or choose another --out",
                         file=str(fig), key="--out")
    if draws:
        theirs = _figures_not_ours(folder)
        if theirs:
            raise _not_ours_error(folder, theirs[0])


def _clear_figures(folder: Path):
    """Remove the figures an earlier attempt of this sweep drew (those its
    :data:`FIGURES_RECORD` lists whose content still has the recorded SHA-256, the record
    itself, and the temporary folders of an attempt killed while drawing), and ``figures/``
    itself if nothing else is in it: a resumed sweep never leaves an earlier attempt's figures
    beside its own (audit 8: 8 of 15 PNGs of a crashed attempt stayed), and never removes a file
    it did not draw (audit 8b: a user's ``figures/<metric>.png`` was removed).  Nothing else is
    touched."""
    fig = folder / FIGURES
    if fig.is_dir() and not fig.is_symlink():
        record = _figures_record(fig)
        for name in record:
            p = fig / name
            if Path(name).name == name and _is_ours(p, record):
                p.unlink()
        rp = fig / FIGURES_RECORD
        if rp.is_file() and not rp.is_symlink():
            rp.unlink()
        try:
            fig.rmdir()
        except OSError:
            pass                        # (something else is in it: left alone)
    for p in folder.glob(f".{FIGURES}-*.partial"):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)


def _draw_figures(rows, sweep: Sweep, folder: Path) -> list:
    """:func:`plot_sweep` into a temporary folder beside ``figures/``, moved into place once
    every figure is drawn (a crash while drawing leaves no partial set that looks like one).
    A figure that cannot be written raises :class:`InputError` naming it and ``--out``."""
    import secrets
    tmp = folder / f".{FIGURES}-{os.getpid()}-{secrets.token_hex(4)}.partial"
    dest = folder / FIGURES
    try:
        drawn = plot_sweep(rows, sweep, tmp)
        if not drawn:
            return []
        names = [p.name for p in drawn]
        # the record of what it drew (each name and SHA-256: the only files a later attempt
        # removes) placed with the figures, so that no kill leaves a figure of its unrecorded
        record = json.dumps({"figures": {n: _sha256(tmp / n) for n in names}}, indent=1)
        (tmp / FIGURES_RECORD).write_text(record + "\n", encoding="utf-8")
        if not os.path.lexists(dest):
            os.rename(tmp, dest)
        else:                       # (figures/ kept something else: the files one by one)
            if dest.is_symlink() or not dest.is_dir():      # (made since the folder's check)
                _check_figures(folder, False)
            for n in names:         # never over a file it did not draw (_clear_figures ran)
                if os.path.lexists(dest / n):
                    raise _not_ours_error(folder, dest / n)
            os.replace(tmp / FIGURES_RECORD, dest / FIGURES_RECORD)
            for n in names:
                os.replace(tmp / n, dest / n)
        return [dest / n for n in names]
    except OSError as e:
        p = Path(e.filename) if e.filename else None
        if p is not None and p.parent == tmp:
            raise _cannot_write(dest / p.name, e, "this figure") from None
        raise _cannot_write(dest, e, "the figures") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run_sweep(path=None, *, out=None, scheduler=None, workers=None, resume=False,
              keep_runs=False, client=None, progress=None, rebuild_every_s=2.0,
              figures=True) -> SweepResult:
    """Run a sweep file (the packaged example when ``path`` is None) into ``out`` (default
    ``runs/<name>/``) on Dask: on ``client`` if given, else on the cluster at ``scheduler``
    (``tcp://host:port``), else on a ``LocalCluster`` of ``workers`` processes (default: the
    cores) with one thread each.  ``progress(text, done=False)`` (or ``progress(text)``, as
    :func:`octopod.run`'s) is told how far it is;
    ``figures`` False skips the figures."""
    wall0 = time.perf_counter()
    from .runner import progress_function
    progress = progress_function(progress, file="run_sweep")   # (as octopod.run's)
    if out is not None and (not isinstance(out, (str, os.PathLike)) or str(out) == ""):
        # as octopod.run's out: "" is a mistake (an empty variable), not the default folder
        raise InputError("expected a folder's path (or None for runs/<name>/)",
                         file="run_sweep", key="out",
                         value=out if isinstance(out, str) else type(out).__name__)
    if out is not None and has_control(os.fsdecode(out)):
        # (as the command's --out: a NUL was a ValueError, a newline made a folder "a\nb";
        # trust 11)
        raise InputError("must not contain control characters (a newline, a tab, NUL): give "
                         "a folder's path of one line", file="run_sweep", key="out", value=out)
    for name, flag in (("resume", resume), ("keep_runs", keep_runs), ("figures", figures)):
        if not isinstance(flag, (bool, np.bool_)):
            # (resume="no" resumed: any non-empty string is true; trust 11)
            raise InputError(f"expected True or False, got {type(flag).__name__}",
                             file="run_sweep", key=name,
                             value=flag if isinstance(flag, (str, int, float)) else None)
    if isinstance(rebuild_every_s, bool) or not isinstance(rebuild_every_s, (int, float)) \
            or not 0 <= rebuild_every_s < math.inf:
        raise InputError("expected a number of seconds >= 0 (how often the table is rewritten)",
                         file="run_sweep", key="rebuild_every_s",
                         value=rebuild_every_s if isinstance(rebuild_every_s, (str, int, float))
                         else type(rebuild_every_s).__name__)
    if client is not None:
        from dask.distributed import Client
        if not isinstance(client, Client):
            # (client=5 was an AttributeError once the folder was opened; trust 11)
            raise InputError("expected None or a dask.distributed.Client",
                             file="run_sweep", key="client", value=type(client).__name__)
    sweep = load_sweep(path)
    # the sweep file as it was read and parsed, copied into the folder later: the copy is what
    # runs even if the file is edited or removed meanwhile (trust 10: removed while the cluster
    # started, the sweep stopped; trust 11: it was read a second time, so an edit between the
    # two reads was copied but not run)
    source = sweep.raw
    folder = Path(out) if out is not None else Path("runs") / sweep.name
    if keep_runs:                           # (the kept runs' tables: pyarrow's UTF-8 paths)
        from .results import utf8_path
        utf8_path(folder, "--out")
    journal = _Journal(folder / "journal.jsonl")
    draws = bool(figures) and no_figures_reason(sweep) is None
    # the journal tested once the folder is claimed: a folder another sweep is still writing
    # holds a journal too, and is refused by the claim as that sweep's (wait, or another --out),
    # not as an earlier sweep's to --resume (trust 10)
    try:
        _check_folder(folder, journal, resume, draws, journal_check=False)
    except OSError as e:
        # (a path the system cannot look up: over 4096 bytes, trust 10: an internal error)
        raise InputError(f"cannot use this folder ({_strerror(e)}): choose another --out",
                         file=str(folder), key="--out") from None
    if workers is not None:
        # a local cluster's worker processes, at most one a core (trust 10: --workers 1000000
        # started workers for minutes, 2 GB, deaf to SIGTERM); never silently unused
        cores = os.cpu_count() or 1
        if isinstance(workers, bool) or not isinstance(workers, int) or \
                not 1 <= workers <= cores:
            raise InputError(f"must be a whole number within 1 ... {cores} (the cores of this "
                             "machine, one local worker process each; more workers: a Dask "
                             "cluster's --scheduler)", file="run_sweep", key="workers",
                             value=workers)
        if scheduler or client is not None:
            raise InputError("sets the workers of a local cluster, but the designs run on "
                             + ("--scheduler's cluster, with its own workers" if scheduler else
                                "the given client's cluster")
                             + ": give one of them", file="run_sweep", key="workers",
                             value=workers)
    # the folder claimed before the cluster starts (made if new, locked), checked again now that
    # it is ours, and released (removed if this call made it and never opened it) at the end
    try:
        claim = _FolderClaim(folder).take()
    except InputError as e:
        if getattr(e, "read_only", False) and not resume and journal.path.is_file():
            # an earlier sweep's folder, read-only: said as such, what to change first (trust
            # 11: "cannot write", not that it is a finished sweep's to --resume or leave)
            raise InputError("this folder holds an earlier sweep's journal and cannot be "
                             f"written ({e.why}): to continue "
                             "that sweep, make the folder writable (chmod u+w) and give "
                             "--resume; for a new sweep, choose another --out; nothing in it was "
                             "changed", file=str(folder), key="--out") from None
        raise
    opened = False
    try:
        _check_folder(folder, journal, resume, draws)
        done = journal.read() if resume else {}
        # (a mistyped --out with --resume starts the whole sweep anew: said, trust 10)
        fresh = resume and not journal.path.exists()

        # resolve and validate every design before any work is submitted
        progress(f"validating {len(sweep.designs)} designs ...")
        records, todo = {}, []        # design index -> journal record; [(index, sc, hash)]
        rejected = []                 # records of designs rejected before running, journaled below
        skipped = 0
        for i, design in enumerate(sweep.designs):
            try:
                sc, robot = resolve(sweep, design)
                h = design_hash(sc, robot)
            except InputError as e:
                h = hashlib.sha256(("invalid\n" + json.dumps(
                    _overrides(sweep, design), sort_keys=True, default=str)).encode()).hexdigest()
                sc, err = None, str(e)
            if h in done and not done[h].get("retry"):
                records[i] = done[h]
                skipped += 1
            elif sc is None:
                rec = {"design_hash": h, "design": design, "metrics": {"feasible": False},
                       "error": err, "wall_s": 0.0}
                rejected.append(rec)
                records[i] = rec
            else:
                todo.append((i, sc, h))
        rows_of = lambda: [_row(sweep, i, sweep.designs[i], records[i])  # noqa: E731
                           for i in sorted(records)]

        def open_folder():
            # opened only once the work can start (a scheduler that cannot be reached leaves
            # nothing): the journal first (a sweep killed now leaves a folder --resume takes),
            # the sweep file's copy renamed into place, an earlier attempt's figures removed
            nonlocal opened
            try:
                os.close(os.open(journal.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666))
                opened = True
                tmp = folder / ".sweep.toml.partial"
                tmp.write_bytes(source)
                os.replace(tmp, folder / "sweep.toml")
                _clear_figures(folder)
            except OSError as e:
                with contextlib.suppress(OSError):      # (no half copy left behind)
                    (folder / ".sweep.toml.partial").unlink(missing_ok=True)
                raise InputError(f"cannot write the sweep folder ({_strerror(e)})",
                                 file=str(folder), key="--out") from None
            for rec in rejected:
                _append(journal, rec)
            if records:
                write_table(rows_of(), folder, sweep)

        ran = 0
        if not todo:
            open_folder()
        else:
            own_cluster = own_client = None
            # the cluster is closed in the finally below even when the sweep is interrupted
            # while it starts (an interrupted command ends without the interpreter's exit
            # handlers, cli.entry, so Dask's own would not run)
            try:
                if client is None:
                    from dask.distributed import Client, LocalCluster
                    if scheduler:
                        progress(f"connecting to {scheduler} ...")
                        client = own_client = connect(scheduler)
                    else:
                        n = workers or os.cpu_count() or 1
                        progress(f"starting a local Dask cluster of {n} workers ...")
                        own_cluster = _local_cluster(LocalCluster, n)
                        client = own_client = Client(own_cluster)
                open_folder()
                ran = _submit(client, sweep, todo, folder, keep_runs, journal, records,
                              rows_of, progress, len(sweep.designs), rebuild_every_s)
            finally:
                if own_client is not None:
                    own_client.close()
                if own_cluster is not None:
                    own_cluster.close()
        rows = uniform_rows(rows_of(), sweep)
        write_table(rows, folder, sweep)
        drawn = _draw_figures(rows, sweep, folder) if figures else []
    finally:
        claim.release(remove=not opened)
    failed = sum(1 for r in rows if r["error"])
    return SweepResult(folder=folder, rows=rows, ran=ran, skipped=skipped, failed=failed,
                       wall_s=time.perf_counter() - wall0, figures=drawn,
                       parameters=[par.column for par in sweep.parameters],
                       no_figures=no_figures_reason(sweep) if figures and rows and not drawn
                       else None, notes=[n for n in (
                           claim.replaced_note(),
                           f"{folder}: --resume found no journal there (no earlier sweep in "
                           "it): every design ran" if fresh else None) if n])


def _append(journal, rec):
    """A journal line, or the one-line error naming the journal and ``--out``."""
    try:
        journal.append(rec)
    except OSError as e:
        raise _cannot_write(journal.path, e) from None


def _stop_for_folder(folder: Path, index: int, h: str, out: dict) -> InputError:
    """A design whose run folder could not be written (:func:`run_design`'s ``folder_error``):
    the sweep stops with one line, the design not journaled, so that ``--resume`` runs it again
    (audit 8: a full disk made a kept design "failed" for good).  Its kept folder is named under
    the sweep's ``--out``, the key to change (the run's own message said key '--out', meaning
    the inner run folder)."""
    reason = out["folder_error"]
    m = re.fullmatch(r"cannot write the output folder \((.*)\)", reason)
    why = f" cannot be written ({m.group(1)})" if m else f": {reason}"
    if out.get("temporary"):
        return InputError(f"the temporary run folder of design {index} ({out['folder']}) on a "
                          f"worker{why}; the sweep stopped, that design not counted as failed: "
                          "make room there (or point TMPDIR elsewhere) and continue it with "
                          "--resume", file=out.get("tmpdir"), key="TMPDIR")
    return InputError(f"the run folder of design {index}, runs/{h[:16]} (--keep-runs),{why}; "
                      "the sweep stopped, that design not counted as failed: make room (or "
                      "choose another --out) and continue it with --resume",
                      file=str(folder), key="--out")


def _local_cluster(LocalCluster, n):
    """A LocalCluster of ``n`` single-threaded worker processes whose standard error is
    ``/dev/null``: the terminal's Ctrl-C reaches the whole process group, and an interrupted
    worker printed its traceback (34–68 lines, found by the audit) before the command's own
    "octopod: interrupted".  The command's own signal handling is untouched, so a Ctrl-C while
    the cluster starts interrupts it at once (ignoring SIGINT there lost it: the sweep ran on;
    blocking it did not reach the workers, whose start resets the mask).  The workers' failures
    come back through their futures; their logs are silenced anyway, and the cluster's own in
    this process below CRITICAL (its nannies' ERROR on closing after a Ctrl-C, a traceback
    before "octopod: interrupted": 2 of 8 interrupted sweeps on a loaded machine, 0 of 10
    since).  (The process's standard error is /dev/null only while the cluster starts, which is
    when the workers are made.)"""
    import logging
    import sys
    saved = None
    try:
        sys.stderr.flush()
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 2)
        os.close(null)
    except (OSError, ValueError):
        saved = None
    try:
        # no dashboard wanted; ":0" (any free port): a busy 8787 gives no warning
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                            dashboard_address=":0", silence_logs=logging.CRITICAL)
    finally:
        if saved is not None:
            os.dup2(saved, 2)
            os.close(saved)


#: seconds a Dask scheduler has to answer (Dask's own connection timeout, then a margin for its
#: handshake, which that timeout does not bound)
CONNECT_TIMEOUT = 20.0


def connect(scheduler: str, timeout: float = CONNECT_TIMEOUT):
    """A ``dask.distributed.Client`` of the scheduler at ``scheduler`` (``tcp://HOST:PORT``), or
    one :class:`InputError` naming ``scheduler``: an address that is not one, nothing that
    answers, something that answers but not as a Dask scheduler (its bytes read as a message
    length: a MemoryError), or no answer within ``timeout`` + 5 s (a server that accepts the
    connection and says nothing: Dask's own timeout does not bound its handshake)."""
    import threading
    from dask.distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    def bad(why):
        # (named as run_sweep's argument; the command names it --scheduler: cli.cmd_sweep)
        return InputError(why, file="run_sweep", key="scheduler", value=scheduler)
    try:
        kind, where = parse_address(scheduler)
        host, port = parse_host_port(where) if kind in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as e:
        raise bad(f"not a scheduler address ({e}); give tcp://HOST:PORT") from None
    if kind == "inproc":
        raise bad("an in-process address names no scheduler another process can reach: give "
                  "tcp://HOST:PORT")
    if port is not None and not 1 <= port <= 65535:
        raise bad(f"port {port} is not within 1 ... 65535: check the address")
    if host is not None:
        _probe(host, port, timeout, bad)
    box = {}

    def attempt():
        try:
            box["client"] = Client(scheduler, timeout=f"{timeout}s")
        except BaseException as e:          # (reported in the caller's thread)
            box["error"] = e
    th = threading.Thread(target=attempt, name="octopod-connect", daemon=True)
    th.start()
    th.join(timeout + 5.0)
    if th.is_alive():
        raise bad(f"no answer from a Dask scheduler within {timeout + 5:.0f} s (something "
                  "accepted the connection and said nothing): check the address and port")
    e = box.get("error")
    if e is None:
        return box["client"]
    if isinstance(e, (OSError, TimeoutError)):
        raise bad(f"cannot reach the Dask scheduler ({e})")
    if isinstance(e, (MemoryError, ValueError, TypeError, EOFError)) or \
            type(e).__module__.startswith("distributed"):
        # (a MemoryError: its first bytes read as the length of a message of exabytes)
        detail = "" if isinstance(e, MemoryError) else f" ({type(e).__name__}: {str(e)[:80]})"
        raise bad(f"something answered there, but not as a Dask scheduler{detail}: check the "
                  "address and port")
    raise e


def _probe(host, port, timeout, bad):
    """A TCP connection to the scheduler's address, opened and closed before Dask's own attempt
    (trust 10: a host that does not exist was Dask's "Timed out trying to connect ... after
    20 s", 20 s later): an unknown host is one line at once; a refused connection (a scheduler
    still starting) or a name look-up that failed for now is tried again, as Dask's own connect
    does, until ``timeout`` (review 10b: a scheduler started a second after the sweep was
    refused), then one line; no answer within ``timeout`` one line then; anything else is left to
    Dask's attempt, which says what it finds."""
    import socket
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            socket.create_connection((host, port), timeout=max(left, 0.1)).close()
            return
        except socket.gaierror as e:
            if e.errno == socket.EAI_AGAIN and left > 0:
                time.sleep(min(0.25, max(left, 0.0)))
                continue
            raise bad(f"no such host {host} ({e.strerror}): check the address") from None
        except ConnectionRefusedError:
            if left > 0:
                time.sleep(min(0.25, max(left, 0.0)))
                continue
            raise bad(f"nothing listens at {host}:{port} (connection refused for {timeout:g} s):"
                      " start the scheduler there (dask scheduler --port PORT), or check the "
                      "address and port") from None
        except TimeoutError:
            raise bad(f"no answer from {host}:{port} within {timeout:.0f} s: check the address "
                      "and port (and that no firewall drops the connection)") from None
        except OSError:
            return


def _submit(client, sweep, todo, folder, keep_runs, journal, records, rows_of, progress,
            total, rebuild_every_s):
    from dask.distributed import as_completed
    import secrets
    futures, same = {}, {}              # designs that resolve to the same scenario run once
    # a key of this call's own: the same design submitted again on the same scheduler (another
    # sweep, a --resume after a stop) while the earlier future is still being released was
    # given the earlier result (found by this session's tests: a design that failed to be
    # written came back as run)
    call = secrets.token_hex(4)
    for i, sc, h in todo:
        if h in same:
            same[h].append(i)
            continue
        same[h] = [i]
        target = str((folder / "runs" / h[:16]).absolute()) if keep_runs else None
        fut = client.submit(run_design, sc, target, keep_runs,
                            key=f"octopod-design-{h}-{call}", pure=False)
        futures[fut] = (i, h)
    t0 = time.perf_counter()
    last_write = time.perf_counter()
    ran = 0
    failed = sum(1 for r in records.values() if r.get("error"))
    for fut in as_completed(futures):
        i, h = futures[fut]
        try:
            out = fut.result()
        except Exception as e:  # noqa: BLE001 - a lost worker: failed now, retried by resume
            out = {"metrics": {"feasible": False}, "error": f"{type(e).__name__}: {e}",
                   "wall_s": float("nan"), "retry": True}
        if out.get("folder_error"):
            # the disk's fault, not the design's: stop, the design not journaled (--resume
            # runs it again); the designs in flight are dropped too
            try:
                client.cancel(list(futures))
            except Exception:  # noqa: BLE001 - (a client already closing)
                pass
            raise _stop_for_folder(folder, i, h, out)
        rec = {"design_hash": h, "design": sweep.designs[i], **out}
        _append(journal, rec)
        for j in same[h]:
            records[j] = rec
        ran += 1
        failed += bool(out["error"])
        if time.perf_counter() - last_write >= rebuild_every_s:
            write_table(rows_of(), folder, sweep)
            last_write = time.perf_counter()
        el = time.perf_counter() - t0
        eta = el / ran * (len(futures) - ran)
        progress(f"sweep {sweep.name}: {len(records)}/{total} designs, {failed} failed, "
                 f"ETA {_fmt_eta(eta)}", done=ran == len(futures))
    return ran


# ---------------------------------------------------------------- figures

def _metric_columns(rows):
    present = [m for m in HEADLINE if any(_number(r.get(m)) for r in rows)]
    return present


def plot_sweep(rows: list, sweep: Sweep, folder: Path) -> list:
    """For a one- or two-parameter sweep, each headline metric against the parameter(s): lines
    (one parameter) or a heat map (a two-parameter grid; a scatter for zipped or random ones),
    failed designs marked ×, infeasible ones hollow, the feasible region's boundary drawn.
    Returns the PNG paths (none for three or more parameters)."""
    params = [par for par in sweep.parameters]
    if not 1 <= len(params) <= 2 or not rows:
        return []
    if any(not all(_number(v) for v in par.values) for par in params):
        return []
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for metric in _metric_columns(rows):
        fig = sweep_figure(rows, sweep, metric)
        p = folder / f"{metric}.png"
        try:
            fig.savefig(p, dpi=110)
        except OSError as e:        # (a full disk: the file named, as an open error names it)
            raise OSError(e.errno, e.strerror or str(e), str(p)) from None
        finally:
            plt.close(fig)
        paths.append(p)
    return paths


def no_figures_reason(sweep: Sweep):
    """Why :func:`plot_sweep` draws no figure for this sweep (None where it draws them): found
    by a new user's trial, a sweep of strings (solver × cone) wrote "0 figures" and said no
    more."""
    params = sweep.parameters
    if not 1 <= len(params) <= 2:
        return (f"a sweep of {len(params)} parameters has no figures (they are drawn for one or "
                "two; sweep.csv has every design)")
    text = [par.column for par in params if not all(_number(v) for v in par.values)]
    if text:
        return (f"no figures: {', '.join(text)} {'takes' if len(text) == 1 else 'take'} values "
                "that are not numbers (figures plot metrics against numeric parameters; "
                "sweep.csv has every design)")
    return None


def sweep_figure(rows, sweep: Sweep, metric: str):
    """The figure of one metric (see :func:`plot_sweep`); returned for inspection."""
    import matplotlib.pyplot as plt
    params = sweep.parameters
    ok = np.array([not r["error"] for r in rows])
    feas = np.array([bool(r.get("feasible")) and not r["error"] for r in rows])
    y = np.array([r.get(metric) if _number(r.get(metric)) else np.nan for r in rows], float)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    title = f"{sweep.name}: {metric}"
    if len(params) == 1:
        x = np.array([r[params[0].column] for r in rows], float)
        order = np.argsort(x)
        x, y, ok, feas = x[order], y[order], ok[order], feas[order]
        ax.plot(x, y, "-", color="C0", label=metric)
        ax.plot(x[feas], y[feas], "o", color="C0", label="feasible")
        if (ok & ~feas).any():
            ax.plot(x[ok & ~feas], y[ok & ~feas], "o", mfc="none", color="C3",
                    label="infeasible")
        for xi in x[~ok]:
            ax.axvline(xi, color="C3", alpha=0.3, lw=4)
        if (~ok).any():
            ax.plot([], [], color="C3", alpha=0.3, lw=4, label="failed")
        if feas.any():
            ax.axvspan(x[feas].min(), x[feas].max(), color="C2", alpha=0.08,
                       label="feasible range")
        ax.set_xlabel(params[0].column)
        ax.set_ylabel(metric)
        ax.legend(fontsize=8)
    else:
        a = np.array([r[params[0].column] for r in rows], float)
        b = np.array([r[params[1].column] for r in rows], float)
        ua, ub = np.unique(a), np.unique(b)
        if sweep.combine == "grid" and len(ua) * len(ub) == len(rows):
            grid = np.full((len(ub), len(ua)), np.nan)
            fgrid = np.zeros((len(ub), len(ua)))
            ia, ib = np.searchsorted(ua, a), np.searchsorted(ub, b)
            grid[ib, ia] = y
            fgrid[ib, ia] = feas
            cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")   # failed: grey
            mesh = ax.pcolormesh(ua, ub, np.ma.masked_invalid(grid), shading="nearest",
                                 cmap=cmap)
            if fgrid.any() and not fgrid.all() and len(ua) > 1 and len(ub) > 1:
                ax.contour(ua, ub, fgrid, levels=[0.5], colors="k", linewidths=2,
                           linestyles="--")
        else:
            mesh = ax.scatter(a[ok], b[ok], c=y[ok], cmap="viridis", s=40)
        fig.colorbar(mesh, ax=ax, label=metric)
        if (~ok).any():
            ax.plot(a[~ok], b[~ok], "x", color="C3", ms=9, mew=2, label="failed")
        if (ok & ~feas).any():
            ax.plot(a[ok & ~feas], b[ok & ~feas], "o", mfc="none", color="C3", ms=9,
                    label="infeasible")
        ax.set_xlabel(params[0].column)
        ax.set_ylabel(params[1].column)
        if (~ok).any() or (ok & ~feas).any():
            ax.legend(fontsize=8, loc="upper right")
        title += " (dashed: edge of the feasible region)" if feas.any() and (~feas).any() \
            else ""
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def summary_lines(result: SweepResult) -> list:
    """The printed answer: the best feasible design for each actuator's peak dynamic torque."""
    lines = []
    good = [r for r in result.rows if not r["error"] and r.get("feasible")]
    for metric in ("tau2_peak_dynamic_Nm", "tau6_peak_dynamic_Nm", "tau19_peak_dynamic_Nm",
                   "positive_work_dynamic_J"):
        cand = [r for r in good if _number(r.get(metric))]
        if cand:
            best = min(cand, key=lambda r: r[metric])
            where = ", ".join(f"{p} = {best[p]:.4g}" if _number(best[p]) else f"{p} = {best[p]}"
                              for p in result.parameters)
            lines.append(f"  smallest {metric}: {best[metric]:.4g} at {where}")
    return lines
