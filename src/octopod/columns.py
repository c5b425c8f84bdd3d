"""Units and one-line descriptions of every results and reactions column (issue 11, item 6;
``interfaces.md``, "Results file, one row per sample" for the names and units, "Additions for
feasibility, sizing, reports and sweeps" for ``columns.csv`` and the Parquet field metadata).

One ordered table of rules, :data:`RULES`: a regular expression over the column name (without a
``_static`` suffix) → (unit, description template).  The template is formatted with the match's
named groups, so one rule covers a family of columns (``leg{i}_q{k}_d`` ...).  A column ending in
``_static`` takes the rule of its dynamic name and the note "(static analysis)".  The first rule
that matches wins.  To describe a new column, add a rule here::

    (r"leg(?P<i>\\d)_my_new_thing", "N", "my new thing of leg {i}"),

:func:`describe` gives (unit, description) of a column ("", "") if no rule matches — the test
``test_every_column_is_described`` fails then); :func:`columns_table` the rows of
``columns.csv``; :func:`field_metadata` the Parquet field metadata.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

__all__ = ["RULES", "describe", "columns_table", "write_columns_csv", "field_metadata",
           "layout_of"]

_POSE = {"x": ("m", "x of the centre of mass, world axes"),
         "y": ("m", "y of the centre of mass, world axes"),
         "z": ("m", "z of the centre of mass, world axes"),
         "psi": ("rad", "Euler XYZ angle ψ (about x)"),
         "theta": ("rad", "Euler XYZ angle θ (about y)"),
         "phi": ("rad", "Euler XYZ angle φ (about z)")}
_ANGLE = {"q2": "θ2, hip yaw (actuated)", "q6": "θ6, upper arm (actuated)",
          "q19": "θ19, lower arm (actuated)", "q9": "θ9, passive revolute of the five-bar",
          "q12": "θ12, passive revolute of the five-bar",
          "q21": "θ21, passive revolute of the five-bar",
          "q15": "θ15, spherical foot, XYZ angle about x",
          "q16": "θ16, spherical foot, XYZ angle about y",
          "q17": "θ17, spherical foot, XYZ angle about z"}
_JOINT = {"j2": "joint θ2", "j6": "joint θ6", "j19": "joint θ19", "j9": "joint θ9",
          "j12": "joint θ12", "j21": "joint θ21", "foot": "the foot (ground on foot, world axes)"}
_DER = {"": ("", ""), "_d": ("/s", "rate of "), "_dd": ("/s²", "acceleration of ")}


def _pose(m):
    unit, what = _POSE[m["p"]]
    d, word = _DER[m["der"] or ""]
    return unit + d, f"module {m['j']}: {word}{what}"


def _angle(m):
    d, word = _DER[m["der"] or ""]
    return "rad" + d, f"leg {m['i']}: {word}joint angle {_ANGLE['q' + m['k']]}"


def _foot(m):
    d, word = _DER[m["der"] or ""]
    return "m" + d, f"leg {m['i']}: {word}foot position {m['c']}, world axes"


def _reaction(m):
    force = m["c"].startswith("f")
    return ("N" if force else "N·m",
            f"leg {m['i']}: {'force' if force else 'moment'} {m['c'][1]} of the parent body on "
            f"the child at {_JOINT[m['j']]} (frame of dynamics.md)")


#: (pattern, unit, description) — unit and description may be callables of the match
RULES = [
    (r"t", "s", "time since the start of the run"),
    (r"m(?P<j>\d+)_(?P<p>x|y|z|psi|theta|phi)(?P<der>_d|_dd)?", _pose, None),
    (r"leg(?P<i>\d+)_q(?P<k>2|6|9|12|15|16|17|19|21)(?P<der>_d|_dd)?", _angle, None),
    (r"leg(?P<i>\d+)_foot_(?P<c>[xyz])(?P<der>_d|_dd)?", _foot, None),
    (r"leg(?P<i>\d+)_contact", "1", "leg {i}: 1 if the foot is on the ground (stance), 0 in swing"),
    (r"leg(?P<i>\d+)_reach_margin", "m",
     "leg {i}: smallest reach margin of its two-link sub-chains and yaw workspace"),
    (r"leg(?P<i>\d+)_tau(?P<k>2|6|19)", "N·m",
     "leg {i}: actuator torque τ{k}, parent on child about the joint's positive axis"),
    (r"leg(?P<i>\d+)_grf_(?P<c>[xyz])", "N", "leg {i}: ground force on the foot, {c}, world axes"),
    (r"sph_f(?P<c>[xyz])", "N",
     "force of module 1 on module 2 at the spherical joint, {c}, world axes"),
    (r"leg(?P<i>\d+)_(?P<j>j2|j6|j19|j9|j12|j21|foot)_(?P<c>[fm][xyz])", _reaction, None),
    # issue 15 (feasibility): covered here so that they are described when merged
    (r"leg(?P<i>\d+)_friction_use", "1",
     "leg {i}: friction use |f_t| / (mu f_n) of the stance foot (> 1 slips; NaN in swing)"),
    (r"mu_required", "1",
     "smallest friction coefficient for which some force distribution keeps every stance foot "
     "in its cone"),
    (r"stability_margin", "m",
     "static stability margin of the whole robot: signed horizontal distance from the centre of "
     "mass to the nearest edge of the stance feet's convex hull (positive inside)"),
    (r"m(?P<j>\d+)_stability_margin", "m",
     "static stability margin of module {j} against its own stance feet (positive inside)"),
    (r"zmp_margin", "m",
     "signed horizontal distance from the zero-moment point to the nearest edge of the support "
     "polygon (positive inside)"),
    (r"infeasible", "1",
     "1 where the constrained solver found no force distribution in the friction cones and "
     "reports the least-violation one (dynamics.on_infeasible = \"report\"), else 0"),
]
_COMPILED = [(re.compile(p + r"\Z"), u, d) for p, u, d in RULES]


_LEG_CONTACT = re.compile(r"leg(\d+)_contact\Z")
_MODULE_X = re.compile(r"m(\d+)_x\Z")


def layout_of(names) -> tuple:
    """(n_legs, module_of_leg) of a results table from its column names (or a dict of columns):
    its ``leg{i}_contact`` columns count the legs, its ``m{j}_x`` columns the modules, and the
    legs in order are split evenly over the modules (the model's count without pose columns),
    as :func:`octopod.model.load_robot` lays them out (8 legs, legs 1–4 on module 1, with the
    thesis robot)."""
    from .model import MODULE_COUNT
    n_legs = sum(1 for k in names if _LEG_CONTACT.match(k))
    n_modules = sum(1 for k in names if _MODULE_X.match(k)) or MODULE_COUNT
    return n_legs, tuple(i * n_modules // max(n_legs, 1) for i in range(n_legs))


def describe(name: str):
    """(unit, description) of a results or reactions column; ("", "") if no rule matches."""
    base, static = (name[:-7], True) if name.endswith("_static") else (name, False)
    for rx, unit, desc in _COMPILED:
        m = rx.match(base)
        if m is None:
            continue
        if callable(unit):
            unit, text = unit(m.groupdict())
        else:
            text = desc.format(**m.groupdict())
        return unit, text + (" (static analysis)" if static else "")
    return "", ""


def field_metadata(name: str) -> dict:
    """Parquet/Arrow field metadata of a column: {"unit": ..., "description": ...}."""
    unit, text = describe(name)
    return {"unit": unit, "description": text}


def columns_table(columns):
    """Rows (name, unit, description) of ``columns.csv``."""
    return [(c, *describe(c)) for c in columns]


def write_columns_csv(path: Path, tables: dict):
    """``columns.csv``: one row per column of each table, ``tables`` {"results": [names], ...}."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["file", "name", "unit", "description"])
        for file, cols in tables.items():
            for row in columns_table(cols):
                w.writerow([file, *row])
