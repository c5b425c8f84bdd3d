"""A run's interactive report: one self-contained ``report.html`` (issue 13; ``interfaces.md``,
"Additions for feasibility, sizing, reports and sweeps": ``report.html`` in the run folder,
``octopod report RUN_DIR``).

The report is built from the files of a run folder alone (``results.csv`` or ``.parquet``,
``summary.json``, ``scenario.toml``, ``robot.toml``), so ``octopod report`` rebuilds it from an old
run and ``octopod run`` writes it with the same code, into its temporary folder before the commit —
the run with the results columns it kept as it computed them (:class:`ReportRows`) in place of
reading its results table back, the same page to the byte.
Files edited by hand are checked before anything is built, each error one line naming the file
(audit 8): ``summary.json`` against the shape a run writes (:data:`SUMMARY`, one schema walk,
:func:`shape_error`, the key path named), the results table for every column the page reads of
its mode (:func:`_check_columns`) and for the samples the run wrote (:func:`_check_samples`).

What it shows:

- at the top, the feasibility verdict (``summary["feasibility"]``, one row per check) and the
  actuator requirements (``summary["actuators_by_type"]`` when the run has it, else rolled up per
  actuator and leg set from ``summary["actuators"]``);
- a 3D scene: the surface as a mesh around the path (the scenario's ``surface.f`` solved for z on a
  grid), the path r(γ), every foothold, both modules (the plate through their four hips and the
  spine centre → spherical joint → centre), every link of the eight legs (bodies 3i–7i as segments
  between the joint origins of :func:`octopod.forward_kinematics` of the reported angles: frames
  2, 6, 9, 12, 22, 14 and 6, 19, 21, 22, ``robot.md``), the feet, stance feet marked; play/pause, a
  time slider, the playback speed, a camera that follows the robot or stays;
- linked plots, each with a cursor at the scene's time (a click on a plot moves the scene there):
  τ2, τ6, τ19 of a chosen leg (static and dynamic), the gait diagram, and the feasibility margins
  (``stability_margin``, ``m1_/m2_stability_margin``, ``zmp_margin``, ``mu_required``,
  ``leg{i}_friction_use``, each with ``_static`` when present) when the run has those columns;
- the scenario as resolved (``scenario.toml``) and the robot file.

The page is one file that opens offline: Plotly's own bundled plotly.js (from its PyPI package) is
embedded, and the run's data as one JSON block; a small player written here moves the scene with
``Plotly.update`` of the moving traces only (rather than a Plotly figure with one full copy of
every trace per frame, which is several times larger and slower to scrub, and gives no cursors
in the other plots).

Frames: every ``ceil(n / MAX_FRAMES)``-th sample, the last sample, and every gait event — both the
first sample at or after each lift-off or touchdown and the sample before it — so each event shows
(:func:`frame_indices`).  Budget: ≤ 15 MB for the default run at 100 Hz (measured: 1111 frames,
8.5 MB, of which plotly.js is 4.8 MB; the README has the measurements).
"""

from __future__ import annotations

import html
import json
import math
import os
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError, PathError

__all__ = ["REPORT_NAME", "MAX_FRAMES", "PLOT_POINTS", "FRAME_JOINTS", "RunData", "ReportRows",
           "load_run",
           "frame_indices", "plot_indices", "scene_frames", "report_data", "render", "write_report"]

REPORT_NAME = "report.html"
#: regular frames of the 3D scene (gait events are added on top)
MAX_FRAMES = 1200
#: samples per line in the 2D plots (every sample of the default 100 Hz run)
PLOT_POINTS = 4001
#: surface mesh: grid step [m] and the most grid points per side
SURFACE_STEP, SURFACE_MAX = 0.04, 250
#: the frame origins of every leg drawn, in this order (robot.md, "Frames and transformation chain")
FRAME_JOINTS = ("2", "6", "9", "12", "14", "19", "21", "22")
#: feasibility columns drawn when a run has them (issue 15), lengths [m] and friction [-]
MARGIN_COLUMNS = ("stability_margin", "m1_stability_margin", "m2_stability_margin", "zmp_margin")


def friction_columns(n_legs: int) -> tuple:
    """The friction columns drawn when a run has them, for a robot of ``n_legs`` legs."""
    return ("mu_required",) + tuple(f"leg{i}_friction_use" for i in range(1, n_legs + 1))


POSE_NAMES = ("x", "y", "z", "psi", "theta", "phi")
DECIMALS_M = 7          # positions in the scene: 1e-7 m
DECIMALS_PLOT = 5


@dataclass
class RunData:
    """What a report is made of: the files of one run folder.  The results table is read in two
    streamed passes, so memory stays flat with the run's length: ``t`` and the contact flags of
    every sample, then the other columns the report uses at the samples ``rows`` only (the
    scene's frames and the plots' points)."""
    folder: Path
    t: np.ndarray           # (N,) every sample's time
    contact: np.ndarray     # (N, n_legs) bool
    rows: np.ndarray        # the samples kept in ``columns``, increasing
    columns: dict           # results column name -> (len(rows),) array
    summary: dict
    scenario_text: str
    scenario: dict          # scenario.toml parsed
    robot_text: str
    robot: object           # octopod.model.Robot read from the folder's robot.toml
    #: the tables made from ``summary`` (:func:`actuator_rows`, :func:`feasibility_html`),
    #: built once when the folder is read (:func:`_check_summary`)
    actuator_table: tuple = ()
    feasibility: str = ""
    #: the results file read (:func:`_results_path`)
    results: Path = None

    def at(self, samples):
        """Positions in ``columns`` of the given samples (which must be in ``rows``)."""
        return np.searchsorted(self.rows, samples)


def _results_path(folder: Path):
    """The run's results file: the one of ``results.parquet`` and ``results.csv`` that the
    folder holds, or where it holds both, the one its run wrote: by its marker's list of files
    (or an older marker's top-level entries), else by its ``columns.csv``, which names the
    results file the run wrote; both and nothing to tell is an error (found by a new user's
    trial: the Parquet file was taken silently, though it came from another run)."""
    found = [folder / n for n in ("results.parquet", "results.csv") if (folder / n).is_file()]
    if len(found) < 2:
        return found[0] if found else None
    for wrote in (_marker_files(folder), _columns_files(folder)):
        mine = [p for p in found if p.name in wrote]
        if len(mine) == 1:
            return mine[0]
    raise InputError("holds both results.csv and results.parquet, and neither its .octopod-run "
                     "marker nor its columns.csv tells which one its run wrote: remove the "
                     "other one", file=str(folder))


def _marker_files(folder: Path) -> set:
    """The names the run's marker lists (its files, or an older marker's entries); empty if
    it has none or cannot be read."""
    from .results import RUN_MARKER, _run_files
    files = _run_files(folder)
    if files is not None:
        return files
    try:
        entries = json.loads((folder / RUN_MARKER).read_text(encoding="utf-8"))["entries"]
    except (OSError, ValueError, KeyError, TypeError):
        return set()
    return {e for e in entries if isinstance(e, str)} if isinstance(entries, list) else set()


def _columns_files(folder: Path) -> set:
    """The results files ``columns.csv`` describes (its ``file`` column: what the run wrote)."""
    import csv
    try:
        with (folder / "columns.csv").open(encoding="utf-8", newline="") as fh:
            return {row.get("file") for row in csv.DictReader(fh)}
    except (OSError, ValueError, csv.Error):
        return set()


def _wanted(names, robot):
    want = {"t"}
    want |= {f"m{j}_{p}" for j in range(1, robot.n_modules + 1) for p in POSE_NAMES}
    for i in range(1, robot.n_legs + 1):
        want |= {f"leg{i}_{k}" for k in ("q2", "q6", "q9", "q12", "q15", "q16", "q17", "q19",
                                          "q21")}
        want |= {f"leg{i}_foot_{c}" for c in "xyz"} | {f"leg{i}_contact"}
        want |= {f"leg{i}_tau{k}{s}" for k in (2, 6, 19) for s in ("", "_static")}
    want |= {f"{c}{s}" for c in MARGIN_COLUMNS + friction_columns(robot.n_legs)
             for s in ("", "_static")}
    return [n for n in names if n in want]


def _column_names(path: Path):
    import pyarrow.parquet as pq
    if path.suffix == ".parquet":
        return pq.read_schema(path).names
    with path.open("rb") as fh:
        header = fh.readline().decode("utf-8").strip()
    return [h.strip().strip('"') for h in header.split(",")]


def _batches(path: Path, columns):
    """The given columns of a results table, batch by batch, as {name: array}."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    if path.suffix == ".parquet":
        batches = pq.ParquetFile(path).iter_batches(columns=columns, batch_size=8192)
    else:
        types = {c: pa.int8() if c.endswith("_contact") else pa.float64() for c in columns}
        batches = pacsv.open_csv(path, read_options=pacsv.ReadOptions(block_size=1 << 22),
                                 convert_options=pacsv.ConvertOptions(include_columns=columns,
                                                                      column_types=types))
    for b in batches:
        yield {name: b.column(k).to_numpy(zero_copy_only=False)
               for k, name in enumerate(b.schema.names)}


def _read_columns(path: Path, columns, rows=None) -> dict:
    """Columns of a results table, at the samples ``rows`` (increasing) or all of them."""
    parts, start = [], 0
    try:
        for b in _batches(path, columns):
            n = len(next(iter(b.values())))
            if rows is None:
                parts.append(b)
            else:
                lo, hi = np.searchsorted(rows, [start, start + n])
                parts.append({k: v[rows[lo:hi] - start] for k, v in b.items()})
            start += n
    except (OSError, ValueError) as e:
        raise InputError(f"cannot read the results table ({e})", file=str(path)) from None
    if not parts:
        raise InputError("the results table has no rows", file=str(path))
    return {k: np.concatenate([p[k] for p in parts]).astype(float) for k in columns}


def plot_indices(n: int, points: int = PLOT_POINTS) -> np.ndarray:
    """The samples drawn in the 2D plots: every ``ceil(n / points)``-th and the last."""
    idx = np.arange(0, n, _stride(n, points))
    # (not np.unique: NumPy 2.4's imports numpy.ma, 0.03 s of the run's report)
    return idx if not len(idx) or idx[-1] == n - 1 else np.r_[idx, n - 1]


def _stride(n: int, points: int) -> int:
    """Every how many samples of ``n`` one is kept for at most ``points`` (and the last):
    :func:`plot_indices`, :func:`frame_indices`, :class:`ReportRows`."""
    return max(1, math.ceil(n / points))


def _changes(flags) -> np.ndarray:
    """The samples k whose contact flags differ from those of k − 1 (a gait event between
    them), of flags (N, legs): :func:`frame_indices`, :class:`ReportRows`."""
    return np.flatnonzero((flags[1:] != flags[:-1]).any(axis=1)) + 1


def _union(n: int, *samples) -> np.ndarray:
    """The samples in any of ``samples`` (each within 0 ... n − 1), increasing, each once: as
    ``np.union1d`` (which imports numpy.ma through np.unique, :func:`plot_indices`)."""
    keep = np.zeros(n, bool)
    for s in samples:
        keep[s] = True
    return np.flatnonzero(keep)


class ReportRows:
    """The results columns a report reads (:func:`_wanted`) at the samples it reads them
    (:func:`frame_indices`, :func:`plot_indices`), gathered chunk by chunk while ``octopod run``
    computes, so that the run's report is built without reading its results table back
    (issue 12: 0.2 s of a 1 kHz run; :func:`load_run` with ``gathered``).  Kept per chunk: every
    sample's ``t`` and contact flags, and the columns at a superset of the rows read — the
    frames' and plots' regular samples, every contact change and the sample before it, and each
    chunk's first and last sample (a change at a chunk's border) —, cut to the report's rows by
    :meth:`columns` once the run's contact flags are all known.  Chunks may come in any order.
    The page is byte for byte the one built from the files (``tests/test_report_rows.py``)."""

    def __init__(self, n: int, names, robot):
        self.n, self.legs = int(n), robot.n_legs
        self.names = list(names)                    # the results table's columns
        self.wanted = _wanted(self.names, robot)
        self.strides = (_stride(self.n, MAX_FRAMES), _stride(self.n, PLOT_POINTS))
        self.t = np.full(self.n, np.nan)
        self.flags = np.full((self.n, self.legs), -1, np.int8)     # -1: not given
        self.parts = []                             # (samples kept, {name: values there})

    def add(self, start: int, res):
        """The chunk of results columns ``res`` (a dict or ``pipeline.Columns``) of the samples
        ``start``, ``start + 1``, ..."""
        t = np.asarray(res["t"])
        m = len(t)
        if not m:
            return
        flags = np.stack([np.asarray(res[f"leg{i}_contact"]) for i in range(1, self.legs + 1)],
                         1)
        self.t[start:start + m] = t
        self.flags[start:start + m] = flags
        idx = np.arange(start, start + m)
        keep = (idx % self.strides[0] == 0) | (idx % self.strides[1] == 0)
        keep[[0, -1]] = True
        change = _changes(flags)
        keep[change] = keep[change - 1] = True
        k = np.flatnonzero(keep)
        self.parts.append((idx[k], {name: np.asarray(res[name])[k] for name in self.wanted}))

    def first(self) -> dict:
        """``t`` and the contact flags of every sample, as :func:`_read_columns` reads them
        (float; a sample of no chunk given: ``t`` NaN, which :func:`_check_samples` names)."""
        return {"t": self.t, **{f"leg{i}_contact": self.flags[:, i - 1].astype(float)
                                for i in range(1, self.legs + 1)}}

    def columns(self, rows) -> dict:
        """The wanted columns at the samples ``rows`` (increasing, each one kept), as
        :func:`_read_columns` reads them (float)."""
        kept = np.concatenate([k for k, _ in self.parts])
        order = np.argsort(kept, kind="stable")
        at = order[np.searchsorted(kept[order], rows)]
        if not np.array_equal(kept[at], rows):
            raise ValueError("ReportRows: a row the report reads was not kept")
        return {name: np.concatenate([v[name] for _, v in self.parts])[at].astype(float)
                for name in self.wanted}


def load_run(folder, gathered: ReportRows | None = None) -> RunData:
    """Read a run folder; a folder that is not a run raises :class:`InputError` naming it.
    ``gathered``: the results columns as the run computed them (:class:`ReportRows`, the run's
    own report), instead of reading them back from its results table; the folder's other files
    are read, and every check made, all the same."""
    from .model import load_robot
    folder = Path(folder)
    if not folder.is_dir():
        what = "a file, not a folder" if folder.exists() else "no such folder"
        raise InputError(f"not a run folder ({what}); give the folder a run wrote "
                         "(octopod run --out DIR)", file=str(folder))
    missing = [n for n in ("summary.json", "scenario.toml", "robot.toml")
               if not (folder / n).is_file()]
    res = _results_path(folder)
    if res is None:
        missing.insert(0, "results.csv or results.parquet")
    if missing:
        raise InputError(f"not a run folder (missing {', '.join(missing)})", file=str(folder))
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise InputError(f"cannot read summary.json ({e})", file=str(folder / "summary.json")) \
            from None
    scenario_text = (folder / "scenario.toml").read_text(encoding="utf-8")
    try:
        scenario = tomllib.loads(scenario_text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"not valid TOML ({e})", file=str(folder / "scenario.toml")) from None
    robot = load_robot(folder / "robot.toml")
    tables = _check_summary(summary, folder / "summary.json", robot)
    try:
        names = _column_names(res) if gathered is None else gathered.names
    except (OSError, ValueError) as e:
        raise InputError(f"cannot read the results table ({e})", file=str(res)) from None
    legs = range(1, robot.n_legs + 1)
    _check_columns(names, res, robot, _run_mode(scenario, folder), summary)
    first = (_read_columns(res, ["t"] + [f"leg{i}_contact" for i in legs]) if gathered is None
             else gathered.first())
    t = first["t"]
    contact = _check_samples(first, res, robot, summary)
    rows = _union(len(t), frame_indices(len(t), contact), plot_indices(len(t)))
    columns = (_read_columns(res, _wanted(names, robot), rows) if gathered is None
               else gathered.columns(rows))
    _check_finite(columns, rows, t, res, robot)
    return RunData(folder=folder, t=t, contact=contact, rows=rows, columns=columns,
                   summary=summary, scenario_text=scenario_text, scenario=scenario,
                   robot_text=(folder / "robot.toml").read_text("utf-8"), robot=robot,
                   actuator_table=tables[0], feasibility=tables[1], results=res)


def _table_error(res, why):
    return InputError(f"not a run's results table ({why}); run the scenario again to rebuild "
                      "the folder", file=str(res))


def _run_mode(scenario: dict, folder: Path) -> str:
    """The dynamics mode of the run (its scenario.toml's ``dynamics.mode``)."""
    from .scenario import MODES
    dyn = scenario.get("dynamics", {})
    mode = dyn.get("mode", "both") if isinstance(dyn, dict) else None
    if mode not in MODES:
        raise InputError(f"not a run's scenario.toml (expected one of {', '.join(MODES)})",
                         file=str(folder / "scenario.toml"), key="dynamics.mode",
                         value=mode if isinstance(mode, (str, int, float)) else None)
    return mode


def _check_columns(names, res, robot, mode, summary):
    """Every column the page reads that a run of ``mode`` writes is in the table (its scene's
    poses, angles, feet and contact flags, the torques of the mode, and the feasibility columns
    where the run checked feasibility), else one line naming the file and the columns missing
    (found by audit 8: one angle column removed was a KeyError deep in the scene)."""
    from .pipeline import result_columns
    written = result_columns(mode, robot.n_legs, robot.n_modules)
    if not summary.get("feasibility"):          # (an older run: no feasibility columns)
        feas = set(_feasibility_names(robot))
        written = [c for c in written if c not in feas]
    have = set(names)
    absent = [c for c in _wanted(written, robot) if c not in have]
    if absent:
        more = f", ... ({len(absent)} in all)" if len(absent) > 6 else ""
        raise _table_error(res, f"no column{'s' if len(absent) > 1 else ''} "
                                f"{', '.join(absent[:6])}{more}")


def _check_samples(first, res, robot, summary):
    """The table's samples as the run wrote them: as many rows as summary.json's ``samples``,
    ``t`` a finite number at every sample and strictly increasing, ending at its
    ``duration_s`` and stepping by 1 / ``rate_hz`` (``scenario.sample_times``), the contact
    flags 0 or 1
    (found by audit 8: a table cut to 100 of 801 rows, or rotated, or with an empty t, made a
    page whose header, slider and plots disagreed).  Returns the contact flags (N, legs)."""
    t = first["t"]
    if len(t) != summary["samples"]:
        raise _table_error(res, f"{len(t)} rows, but summary.json says the run wrote "
                                f"{summary['samples']} samples")
    bad = np.flatnonzero(~np.isfinite(t))
    if len(bad):
        raise _table_error(res, f"t is {'empty or NaN' if np.isnan(t[bad[0]]) else t[bad[0]]} "
                                f"at sample {bad[0]}")
    back = np.flatnonzero(np.diff(t) <= 0)
    if len(back):
        k = back[0] + 1
        raise _table_error(res, f"t is not increasing: {t[k]:.9g} s at sample {k} after "
                                f"{t[k - 1]:.9g} s")
    # the header's "N samples, D s at R Hz" (from summary.json) as the table has them
    duration, rate = summary.get("duration_s"), summary.get("rate_hz")
    if duration is not None and abs(t[-1] - duration) > 1e-9 * max(1.0, abs(duration)):
        raise _table_error(res, f"t ends at {t[-1]:.9g} s, but summary.json says the run lasted "
                                f"{duration:.9g} s")
    if rate is not None and len(t) > 2 and not (
            rate > 0 and abs((t[1] - t[0]) * rate - 1) < 1e-6):
        raise _table_error(res, f"t steps by {t[1] - t[0]:.9g} s, but summary.json says the run "
                                f"sampled at {rate:.9g} Hz")
    flags = np.stack([first[f"leg{i}_contact"] for i in range(1, robot.n_legs + 1)], 1)
    wrong = ~((flags == 0) | (flags == 1))
    if wrong.any():
        k, leg = np.argwhere(wrong)[0]
        v = flags[k, leg]
        raise _table_error(res, f"leg{leg + 1}_contact is "
                                f"{'empty or NaN' if np.isnan(v) else f'{v:g}'} at sample {k} "
                                f"(t = {t[k]:.9g} s), not 0 or 1")
    return flags.astype(bool)


def _check_finite(columns, rows, t, res, robot):
    """The columns read (at ``rows``) finite where a run writes finite numbers: all but the
    feasibility columns, which are NaN in swing or where a check does not apply (the run's own
    check, ``pipeline._check_finite``)."""
    feas = set(_feasibility_names(robot))
    for name, v in columns.items():
        bad = np.flatnonzero(~np.isfinite(v))
        if name in feas or name == "t" or not len(bad):
            continue
        k, v = rows[bad[0]], v[bad[0]]
        raise _table_error(res, f"{name} is {'empty or NaN' if np.isnan(v) else v} at sample "
                                f"{k} (t = {t[k]:.9g} s): a run writes a finite number there")


def _feasibility_names(robot):
    """The feasibility columns the report draws (issue 15), each with and without ``_static``."""
    return [f"{c}{s}" for c in MARGIN_COLUMNS + friction_columns(robot.n_legs)
            for s in ("", "_static")]


# --- summary.json as a run writes it --------------------------------------------------------
@dataclass(frozen=True)
class Table:
    """The shape of a JSON object in summary.json: ``keys`` the shapes of the keys it may hold,
    ``required`` those it must, ``other`` the shape of any other key's value (None: not read,
    not checked)."""
    keys: dict = field(default_factory=dict)
    required: tuple = ()
    other: object = None


@dataclass(frozen=True)
class Array:
    """The shape of a JSON array: every item of the shape ``item``."""
    item: object


#: leaf shapes: a tuple of the JSON kinds allowed ("number" is finite and not true/false;
#: "integer" a whole number; "infinite" the strings "inf" and "-inf" that stand for a worst value
#: beyond any number, ``feasibility._json_num``), or a Table / Array, or a tuple mixing them
NUMBER, INTEGER, TEXT = ("number",), ("integer",), ("string",)
NUMBER_OR_NULL, INTEGER_OR_NULL = ("number", "null"), ("integer", "null")
#: a check of summary.json's feasibility table, as the page's verdict reads it (issue 15,
#: octopod.feasibility / octopod.actuators: "pass" true, false, or null where it does not apply)
CHECK = Table(keys={"pass": ("bool", "null"), "applicable": ("bool",), "reason": TEXT,
                    "worst": ("number", "infinite", "null"), "quantity": TEXT, "unit": TEXT,
                    "time_s": NUMBER_OR_NULL, "leg": INTEGER_OR_NULL,
                    "first_failure_s": NUMBER_OR_NULL},
              required=("pass",))
#: one mode's requirements of an actuator set (octopod.actuators: actuators_by_type)
_BY_TYPE_MODE = Table(keys={k: INTEGER_OR_NULL if k.endswith("_leg") else NUMBER_OR_NULL
                            for k in ("peak_abs_torque_Nm", "peak_torque_leg", "rms_torque_Nm",
                                      "peak_mechanical_power_W", "positive_work_J",
                                      "peak_abs_rate_rad_s")})
#: an actuator set: its legs and each mode's requirements
_BY_TYPE_SET = Table(keys={"legs": Array(INTEGER), "dynamic": _BY_TYPE_MODE,
                           "static": _BY_TYPE_MODE}, required=("legs",))
#: one mode's peaks of an actuator (octopod.results.Stats: actuators)
_ACTUATOR_MODE = Table(keys={k: NUMBER for k in ("peak_abs_torque_Nm", "rms_torque_Nm",
                                                 "peak_mechanical_power_W")},
                       required=("peak_abs_torque_Nm", "rms_torque_Nm",
                                 "peak_mechanical_power_W"))
#: what the report reads of summary.json, in the shape octopod.runner.run writes it
SUMMARY = Table(keys={
    "octopod_version": TEXT, "scenario": TEXT, "samples": INTEGER, "duration_s": NUMBER,
    "rate_hz": NUMBER, "warnings": Array(TEXT),
    "inputs": Table(keys={"dynamics": Table(keys={"mode": TEXT, "solver": TEXT})}),
    "robot": Table(keys={"name": TEXT, "total_mass_kg": NUMBER}),
    "smallest_reach_margin": Table(keys={"leg": INTEGER, "margin_m": NUMBER}),
    "feasibility": Table(other=CHECK),
    "actuators": Table(other=Table(keys={"peak_abs_rate_rad_s": NUMBER,
                                         "dynamic": _ACTUATOR_MODE, "static": _ACTUATOR_MODE})),
    "actuators_by_type": Table(other=Table(keys={"all": _BY_TYPE_SET,
                                                 "sets": Table(other=_BY_TYPE_SET)},
                                           required=("sets",))),
}, required=("samples",))


def json_kind(v) -> str:
    """What a JSON value is, in the words of the messages."""
    if isinstance(v, bool):
        return "true or false"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v).replace("inf", "Infinity").replace("nan", "NaN")
    return {dict: "an object", list: "an array", str: "a string", type(None): "null",
            int: "a number", float: "a number"}.get(type(v), type(v).__name__)


_KIND_WORDS = {"number": "a number", "integer": "a whole number", "string": "a string",
               "infinite": '"inf", "-inf"', "bool": "true, false", "null": "null",
               Table: "an object", Array: "an array"}


def _is_kind(v, kind) -> bool:
    if kind == "number":
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if kind == "integer":
        return isinstance(v, int) and not isinstance(v, bool)
    if kind == "infinite":
        return v in ("inf", "-inf")
    return {"string": str, "bool": bool, "null": type(None)}[kind] is type(v)


def shape_error(value, shape, where="it"):
    """The first place where ``value`` (parsed JSON) is not of ``shape``, as (key path, what it
    should be, what it is); None where it is.  One walk for every table: what a key may be is
    the schema's (:data:`SUMMARY`), not a test written for that key."""
    alternatives = shape if isinstance(shape, tuple) else (shape,)
    for alt in alternatives:
        if isinstance(alt, Table) and isinstance(value, dict):
            for k in alt.required:
                if k not in value:
                    return _join(where, k), "present", "missing"
            for k, v in value.items():
                sub = alt.keys.get(k, alt.other)
                found = None if sub is None else shape_error(v, sub, _join(where, k))
                if found:
                    return found
            return None
        if isinstance(alt, Array) and isinstance(value, list):
            for i, v in enumerate(value):
                found = shape_error(v, alt.item, f"{where}[{i}]")
                if found:
                    return found
            return None
        if isinstance(alt, str) and _is_kind(value, alt):
            return None
    want = ", ".join(_KIND_WORDS[a if isinstance(a, str) else type(a)] for a in alternatives)
    if want == "true, false":
        want = "true or false"
    head, _, last = want.rpartition(", ")
    return where, f"{head} or {last}" if head else last, json_kind(value)


def _join(where, key):
    return str(key) if where == "it" else f"{where}.{key}"


def _check_summary(summary, path, robot=None):
    """A summary.json of the wrong shape (edited, or not a run's) is an input error naming it
    and the key path, not a crash of the report nor a check silently dropped: what the report
    reads is walked against :data:`SUMMARY` (:func:`shape_error`), and the tables built from it
    are returned: (:func:`actuator_rows`, :func:`feasibility_html`) of ``robot``, for the page."""
    def bad(why):
        return InputError(f"not a run's summary.json ({why}); run the scenario again to rebuild "
                          "the folder", file=str(path))

    found = shape_error(summary, SUMMARY)
    if found:
        where, want, got = found
        if got == "missing":
            raise bad(f"key {where!r} is missing")
        raise bad(f"{'it' if where == 'it' else f'key {where!r}'} is {got}, not {want}")
    try:
        return actuator_rows(summary, robot), feasibility_html(summary)
    except (TypeError, AttributeError, KeyError, ValueError, IndexError) as e:
        raise bad(f"{type(e).__name__}: {e}") from None


# --- the 3D scene ------------------------------------------------------------------------------
def frame_indices(n: int, contact: np.ndarray, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """The samples shown as frames: every ``ceil(n / max_frames)``-th, the last, and at every gait
    event (a contact flag that changes between samples k − 1 and k) both k − 1 and k."""
    keep = np.zeros(n, bool)
    keep[::_stride(n, max_frames)] = True
    keep[-1] = True
    change = _changes(contact)
    keep[change] = True
    keep[change - 1] = True
    return np.flatnonzero(keep)


def scene_frames(robot, columns, idx) -> dict:
    """Per frame: the origins of FRAME_JOINTS of every leg (F, L, 8, 3) from the forward
    kinematics of the reported angles, the module centres (F, 2, 3) and the spherical joint
    (F, 3)."""
    from .kinematics import ANGLES, forward_kinematics
    from .rotations import euler_xyz_matrix
    poses = np.stack([np.stack([columns[f"m{j}_{p}"][idx] for p in POSE_NAMES], -1)
                      for j in range(1, robot.n_modules + 1)], 1)
    q = {k: np.stack([columns[f"leg{i}_{k}"][idx] for i in range(1, robot.n_legs + 1)], 1)
         for k in ANGLES}
    fk = forward_kinematics(robot, poses, q)
    points = np.stack([fk.p[name] for name in FRAME_JOINTS], 2)
    R1 = euler_xyz_matrix(poses[:, 0, 3], poses[:, 0, 4], poses[:, 0, 5])
    joint = poses[:, 0, :3] + R1 @ np.asarray(robot.s1)
    return {"points": points, "centers": poses[..., :3], "joint": joint}


def _expressions(scenario: dict, source: str):
    from .expressions import parse_expression
    s = scenario.get("surface", {})
    p = scenario.get("path", {})
    f = parse_expression(s.get("f", "z"), "surface.f", ("x", "y", "z"), file=source)
    x = parse_expression(p.get("x", "gamma"), "path.x", ("gamma",), file=source)
    y = parse_expression(p.get("y", "0"), "path.y", ("gamma",), file=source)
    z = parse_expression(p["z"], "path.z", ("gamma",), file=source) if "z" in p else None
    return f, x, y, z


def surface_z(f, X, Y, z0=0.0, iterations=60):
    """z with f(X, Y, z) = 0 on a grid by Newton from z0 (as ``path.Curve._z_on_surface``); NaN
    where no root is found (the mesh has a hole there)."""
    fz = f.diff("z")
    Z = np.full(np.shape(X), float(z0))
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            d = fz(X, Y, Z)
            step = f(X, Y, Z) / np.where(d == 0, np.nan, d)
            Z = Z - step
            if np.all(~np.isfinite(step) | (np.abs(step) < 1e-12)):
                break
        bad = ~np.isfinite(Z) | ~(np.abs(f(X, Y, Z)) < 1e-8)
    return np.where(bad, np.nan, Z)


def _path_points(scenario, f, x, y, z, fallback):
    from .path import Curve, Surface
    g = scenario.get("path", {}).get("gamma", [0.0, 1.0])
    try:
        P = Curve(Surface(f), x, y, z).point(np.linspace(float(g[0]), float(g[1]), 400))
    except PathError:
        return fallback
    return P if np.all(np.isfinite(P)) else fallback


def footholds(run: RunData) -> np.ndarray:
    """Every foothold: the foot's position at the first sample of each stance (a frame: a gait
    event or the first sample), (M, 4) rows of (x, y, z, leg)."""
    out = []
    for i in range(run.contact.shape[1]):
        c = run.contact[:, i]
        start = run.at(np.flatnonzero(c & np.r_[True, ~c[:-1]]))
        P = np.stack([run.columns[f"leg{i + 1}_foot_{a}"][start] for a in "xyz"], 1)
        out.append(np.c_[P, np.full(len(start), i + 1)])
    return np.concatenate(out) if out else np.zeros((0, 4))


def _rounded(a, decimals):
    """A JSON-ready (nested) list, NaN and ±inf as null: one rounding and one ``tolist`` of the
    whole array (per row, 4 083 calls at 1 kHz, it was 0.11 s of the report, issue 12)."""
    a = np.round(np.asarray(a, float), decimals)
    finite = np.isfinite(a)
    if finite.all():                            # (most series: no element to replace)
        return a.tolist()
    out = a.astype(object)
    out[~finite] = None
    return out.tolist()


def _series(columns, names, idx):
    return {n: _rounded(columns[n][idx], DECIMALS_PLOT) for n in names if n in columns}


def _stance_bars(t, contact):
    bars = []
    for i in range(contact.shape[1]):
        c = contact[:, i].astype(int)
        edges = np.flatnonzero(np.diff(np.r_[0, c, 0]))
        bars.append([[float(t[a]), float(t[min(b, len(t) - 1)])]
                     for a, b in zip(edges[::2], edges[1::2])])
    return bars


def report_data(run: RunData) -> dict:
    """Everything the page draws, as plain JSON-ready data."""
    cols = run.columns
    t, contact = run.t, run.contact
    n = len(t)
    idx = frame_indices(n, contact)
    sc = scene_frames(run.robot, cols, run.at(idx))
    pts = sc["points"]
    f, x, y, z = _expressions(run.scenario, str(run.folder / "scenario.toml"))
    track = np.stack([cols[f"m1_{a}"][run.at(idx)] for a in "xyz"], 1)
    path = _path_points(run.scenario, f, x, y, z, track)
    holds = footholds(run)
    allp = np.concatenate([pts.reshape(-1, 3), path, sc["joint"]])
    lo, hi = np.nanmin(allp, 0), np.nanmax(allp, 0)
    margin = 0.3
    gx, gy = (np.linspace(lo[k] - margin, hi[k] + margin, int(np.clip(
        math.ceil((hi[k] - lo[k] + 2 * margin) / SURFACE_STEP) + 1, 20, SURFACE_MAX)))
        for k in (0, 1))
    GX, GY = np.meshgrid(gx, gy)
    GZ = surface_z(f, GX, GY, z0=_nanmedian(path[:, 2]))
    zlo = float(np.nanmin(np.r_[GZ.ravel(), lo[2]])) if np.isfinite(GZ).any() else float(lo[2])
    pidx = plot_indices(n)
    L = run.robot.n_legs
    torque_names = [f"leg{i}_tau{k}{s}" for i in range(1, L + 1) for k in (2, 6, 19)
                    for s in ("", "_static")]
    feas = [f"{c}{s}" for c in MARGIN_COLUMNS + friction_columns(L) for s in ("", "_static")]
    summary = run.summary
    drawn, not_drawn = _drawable(_series(cols, feas, run.at(pidx)), summary)
    return {
        "name": summary.get("scenario", run.scenario.get("name", "")),
        "frames": {
            "t": _rounded(t[idx], 9), "sample": idx.tolist(),
            "points": _rounded(pts.reshape(len(pts), -1), DECIMALS_M),
            "centers": _rounded(sc["centers"].reshape(len(pts), -1), DECIMALS_M),
            "joint": _rounded(sc["joint"], DECIMALS_M),
            "contact": ["".join("1" if v else "0" for v in row) for row in contact[idx]],
        },
        "joints": list(FRAME_JOINTS),
        "surface": {"x": _rounded(gx, 5), "y": _rounded(gy, 5), "z": _rounded(GZ, 5)},
        "path": {a: _rounded(path[:, k], 5) for k, a in enumerate("xyz")},
        "footholds": {"x": _rounded(holds[:, 0], DECIMALS_M), "y": _rounded(holds[:, 1],
                      DECIMALS_M), "z": _rounded(holds[:, 2], DECIMALS_M),
                      "leg": holds[:, 3].astype(int).tolist()},
        "bounds": {"lo": _rounded([lo[0] - 0.1, lo[1] - 0.1, zlo - 0.02], 5),
                   "hi": _rounded([hi[0] + 0.1, hi[1] + 0.1, hi[2] + 0.05], 5)},
        "plots": {"t": _rounded(t[pidx], 6),
                  "torque": _series(cols, torque_names, run.at(pidx)),
                  "feasibility": drawn,
                  "gait": _stance_bars(t, contact)},
        "not_drawn": not_drawn,
        "mu": _friction(run.scenario, run.folder / "scenario.toml"),
        "duration": float(t[-1]),
        "layout": _layout(run.robot),
    }


def _friction(scenario: dict, path: Path):
    """The scenario's ``dynamics.friction`` μ (the friction plot's dashed line) as a float, or
    None if it has none; a value a run never writes (NaN, ±inf, not a number, beyond a float:
    a scenario.toml edited by hand) is one line naming the file and key (review 10: NaN made
    the line vanish without a word, a huge whole number was an internal error)."""
    dyn = scenario.get("dynamics", {})
    mu = dyn.get("friction") if isinstance(dyn, dict) else None
    if mu is None:
        return None
    try:
        value = float(mu) if isinstance(mu, (int, float)) and not isinstance(mu, bool) \
            else math.nan
    except OverflowError:
        value = math.inf
    if not math.isfinite(value) or value < 0:
        raise InputError("not a run's scenario.toml (a friction coefficient μ ≥ 0, a finite "
                         "number, is expected)", file=str(path), key="dynamics.friction",
                         value=mu if isinstance(mu, (str, int, float)) else None)
    return value


def _nanmedian(a) -> float:
    """``float(np.nanmedian(a))`` of a 1-D array (NaN if it holds no number), without NumPy's
    median, which imports numpy.ma (0.03 s of the run's report, issue 12)."""
    v = np.sort(np.asarray(a, float)[~np.isnan(a)])
    if not len(v):
        return math.nan
    k = len(v) // 2
    return float(v[k]) if len(v) % 2 else float((v[k - 1] + v[k]) / 2)


def _drawable(series: dict, summary: dict):
    """The feasibility series that have a value at some point, and what is left out: a column
    without any value (the stability margins with dynamics.gravity = 0, NaN at every sample)
    is not drawn as an empty line but named, with the reason of the checks that do not apply
    (``"applicable": false``), as the verdict shows it (audit 8: three all-NaN traces in the
    margins plot).  Returns (series drawn, {"columns": [...], "reasons": [...]} or None)."""
    empty = [k for k, v in series.items() if all(x is None for x in v)]
    if not empty:
        return series, None
    feas = summary.get("feasibility") or {}
    reasons = [f"{name} n/a: {c['reason']}" for name, c in feas.items()
               if c.get("applicable") is False and c.get("reason")]
    return ({k: v for k, v in series.items() if k not in empty},
            {"columns": empty, "reasons": reasons})


def _layout(robot) -> dict:
    """The robot's layout for the scene: the number of legs and each module's outline through
    its hips (left legs front to back, then the right legs back to front: the model's legs
    alternate left, right), as a polygon of leg indices and its fan of triangles."""
    outline, tri = [], {"i": [], "j": [], "k": []}
    for legs in robot.legs_of_module:
        left, right = list(legs[0::2]), list(legs[1::2])
        poly = left[:1] + right + left[1:][::-1]
        o = len(outline)
        for a in range(1, len(poly) - 1):
            tri["i"].append(o), tri["j"].append(o + a), tri["k"].append(o + a + 1)
        outline += poly
    return {"n_legs": robot.n_legs, "outline": outline, "mesh": tri}


# --- the page ----------------------------------------------------------------------------------
def _fmt(v):
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if v is None:
        return "–"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def _table(header, rows, cls=""):
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f'<table class="{cls}"><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>'


def actuator_rows(summary: dict, robot=None):
    """(title, header, rows) of the actuator requirement table: ``actuators_by_type`` when the run
    has it (one row per type, or per type and set), else rolled up from ``actuators`` per actuator
    and leg set of ``robot`` (default the built-in one: long legs 1, 2, 7, 8; short 3–6): the
    worst leg's peak |τ|, the largest RMS τ, peak |θ̇| and peak mechanical power."""
    by_type = summary.get("actuators_by_type")
    if isinstance(by_type, dict) and by_type:
        # the structure of octopod.actuators: {"tau19": {"sets": {"long": {"legs": [...],
        # "dynamic": {...}, "static": {...}}, ...}, ...}, ...}
        modes = [m for m in ("dynamic", "static")
                 if any(m in st for v in by_type.values() for st in v.get("sets", {}).values())]
        header = ["actuator", "legs"]
        for m in modes:
            header += [f"peak |τ| {m} [N·m]", "at leg", f"RMS τ {m} [N·m]",
                       f"peak power {m} [W]", f"positive work {m} [J]"]
        header += ["peak |θ̇| [rad/s]"]
        rows = []
        for k in ("tau2", "tau6", "tau19"):
            for set_name, st in by_type.get(k, {}).get("sets", {}).items():
                row = [f"τ{k[3:]}", f"{set_name} ({', '.join(map(str, st['legs']))})"]
                for m in modes:
                    r = st.get(m, {})
                    row += [r.get("peak_abs_torque_Nm"), r.get("peak_torque_leg"),
                            r.get("rms_torque_Nm"), r.get("peak_mechanical_power_W"),
                            r.get("positive_work_J")]
                row.append(max((st[m].get("peak_abs_rate_rad_s") or 0.0) for m in modes))
                rows.append(row)
        return ("actuator requirements (worst leg of each set, from summary.json: "
                "actuators_by_type)", header, rows)
    act = summary.get("actuators", {})
    modes = [m for m in ("dynamic", "static") if any(m in e for e in act.values())]
    header = ["actuator", "legs"]
    for m in modes:
        header += [f"peak |τ| {m} [N·m]", "at leg", f"RMS τ {m} [N·m]",
                   f"peak power {m} [W]"]
    header += ["peak |θ̇| [rad/s]"]
    rows = []
    for k in (2, 6, 19):
        if robot is None:
            from .model import load_robot
            robot = load_robot()
        sets = {kind: tuple(int(i) + 1 for i in np.flatnonzero(robot.long == (kind == "long")))
                for kind in ("long", "short")}
        for set_name, legs in sets.items():
            entries = {i: act.get(f"leg{i}_tau{k}") for i in legs}
            entries = {i: e for i, e in entries.items() if e}
            if not entries:
                continue
            row = [f"τ{k}", f"{set_name} ({', '.join(map(str, legs))})"]
            for m in modes:
                peak = {i: e[m]["peak_abs_torque_Nm"] for i, e in entries.items() if m in e}
                worst = max(peak, key=peak.get)
                row += [peak[worst], worst,
                        max(e[m]["rms_torque_Nm"] for e in entries.values() if m in e),
                        max(e[m]["peak_mechanical_power_W"] for e in entries.values() if m in e)]
            row.append(max(e.get("peak_abs_rate_rad_s", 0.0) for e in entries.values()))
            rows.append(row)
    return "actuator requirements (worst leg of each set, from summary.json: actuators)", \
        header, rows


def feasibility_html(summary: dict) -> str:
    feas = summary.get("feasibility")
    if not isinstance(feas, dict) or not feas:
        return ('<p class="verdict none">feasibility: not checked by this run (no '
                '<code>feasibility</code> table in summary.json)</p>')
    # a check that does not apply ("applicable": false, e.g. stability with gravity 0) is "n/a"
    na = lambda v: v.get("applicable") is False         # noqa: E731
    ok = all(bool(v.get("pass")) or na(v) for v in feas.values() if isinstance(v, dict))
    rows = []
    for name, v in feas.items():
        if not isinstance(v, dict):
            continue
        # what "worst" is, with its unit (found by a new user's trial: the reach margin's 0.03051
        # read without "m", the command line prints mm)
        what = " ".join(x for x in (str(v.get("quantity") or ""),
                                    f"[{v['unit']}]" if v.get("unit") else "") if x)
        if na(v) and v.get("reason"):
            what = str(v["reason"])                     # why it does not apply (the review)
        rows.append([name, "n/a" if na(v) else "pass" if v.get("pass") else "FAIL",
                     v.get("worst"), what, v.get("time_s"), v.get("leg"),
                     v.get("first_failure_s")])
    applicable = sum(r[1] != "n/a" for r in rows)
    verdict = (f'<p class="verdict {"pass" if ok else "fail"}" id="verdict">feasibility: '
               f'{"every check passes" if ok else "FAILS"} '
               f'({sum(r[1] == "pass" for r in rows)} of {applicable} checks pass'
               f'{"" if applicable == len(rows) else f"; {len(rows) - applicable} n/a"})</p>')
    return verdict + _table(["check", "result", "worst", "of", "at t [s]", "leg",
                             "first failure [s]"], rows, "feasibility")


_CSS = """
body{font-family:system-ui,sans-serif;margin:12px 18px;color:#222;background:#fff}
h1{font-size:1.4em;margin:0 0 4px} h2{font-size:1.1em;margin:14px 0 6px}
table{border-collapse:collapse;font-size:12px;margin:4px 0}
td,th{border:1px solid #ccc;white-space:nowrap;
padding:2px 6px;text-align:right} th{background:#f0f0f0} td:first-child{text-align:left}
.verdict{font-weight:bold;padding:4px 8px;display:inline-block;border-radius:4px}
.verdict.pass{background:#d8f5d8;color:#145214}.verdict.fail{background:#fbd5d5;color:#8a1010}
.verdict.none{background:#eee;color:#555;font-weight:normal}
#top{display:flex;flex-wrap:wrap;gap:24px} #main{display:flex;flex-wrap:wrap;gap:10px}
#scenebox{flex:3 1 640px;min-width:520px} #side{flex:2 1 420px;min-width:380px}
#scene{height:620px;border:1px solid #ddd} .plot{height:270px;position:relative}
.cursor{position:absolute;width:0;border-left:2px solid #d62728;pointer-events:none;z-index:10}
#controls{display:flex;align-items:center;gap:10px;margin:6px 0;font-size:13px}
#slider{flex:1} pre{background:#f7f7f7;border:1px solid #ddd;padding:8px;font-size:12px;
overflow:auto;max-height:420px} .meta{color:#555;font-size:13px}
"""

_JS = r"""
(function(){
const D = JSON.parse(document.getElementById('octopod-data').textContent);
const F = D.frames, NF = F.t.length, NJ = D.joints.length, NL = D.layout.n_legs;
const PAT = [0,1,2,3,7,4,-1,1,5,6,7];   // 2-6-9-12-22-14 | 6-19-21-22 (indices into D.joints)
const LEGC = ['#1f77b4','#2ca02c','#9467bd','#17becf','#ff7f0e','#d62728','#8c564b','#e377c2'];
const sceneDiv = document.getElementById('scene');
const slider = document.getElementById('slider'), tlabel = document.getElementById('tlabel');
const playBtn = document.getElementById('play'), speedSel = document.getElementById('speed');
const follow = document.getElementById('follow'), legSel = document.getElementById('leg');
let cur = 0, playing = false, simT = 0, lastWall = null;

function legXYZ(f, leg){
  const P = F.points[f], x=[], y=[], z=[];
  for (const k of PAT){
    if (k < 0){ x.push(null); y.push(null); z.push(null); continue; }
    const o = (leg*NJ + k)*3; x.push(P[o]); y.push(P[o+1]); z.push(P[o+2]);
  }
  return [x,y,z];
}
function feet(f){
  const P = F.points[f], x=[], y=[], z=[], sx=[], sy=[], sz=[], c = F.contact[f];
  for (let i=0;i<NL;i++){
    const o = (i*NJ + 4)*3; x.push(P[o]); y.push(P[o+1]); z.push(P[o+2]);
    if (c[i]==='1'){ sx.push(P[o]); sy.push(P[o+1]); sz.push(P[o+2]); }
  }
  return [[x,y,z],[sx,sy,sz]];
}
function modules(f){
  const P = F.points[f], x=[], y=[], z=[];
  for (const leg of D.layout.outline){
    const o = leg*NJ*3; x.push(P[o]); y.push(P[o+1]); z.push(P[o+2]);
  }
  const C = F.centers[f], J = F.joint[f];
  return [[x,y,z],[[C[0],J[0],C[3]],[C[1],J[1],C[4]],[C[2],J[2],C[5]]]];
}
function moving(f){
  const xs=[], ys=[], zs=[];
  for (let i=0;i<NL;i++){ const a = legXYZ(f,i); xs.push(a[0]); ys.push(a[1]); zs.push(a[2]); }
  const ft = feet(f), m = modules(f);
  for (const a of [ft[0], ft[1], m[0], m[1]]){ xs.push(a[0]); ys.push(a[1]); zs.push(a[2]); }
  return {x: xs, y: ys, z: zs};
}
const MOVING = Array.from({length: NL + 4}, (_, k) => 3 + k);   // legs, feet, stance, modules, spine
const lo = D.bounds.lo, hi = D.bounds.hi;
function ranges(f){
  if (!follow.checked){
    const s = [hi[0]-lo[0], hi[1]-lo[1], hi[2]-lo[2]], m = Math.max(s[0], s[1], s[2]);
    return {'scene.xaxis.range':[lo[0],hi[0]], 'scene.yaxis.range':[lo[1],hi[1]],
            'scene.zaxis.range':[lo[2],hi[2]],
            'scene.aspectratio':{x:s[0]/m, y:s[1]/m, z:Math.max(s[2]/m, 0.05)}};
  }
  const J = F.joint[f], h = 0.75;
  return {'scene.xaxis.range':[J[0]-h,J[0]+h], 'scene.yaxis.range':[J[1]-h,J[1]+h],
          'scene.zaxis.range':[J[2]-0.45,J[2]+0.3], 'scene.aspectratio':{x:1,y:1,z:0.5}};
}
function init(){
  const m0 = moving(0), traces = [];
  traces.push({type:'surface', x:D.surface.x, y:D.surface.y, z:D.surface.z, name:'surface',
    colorscale:[[0,'#d9d2c3'],[1,'#b8ad96']], showscale:false, opacity:0.85, hoverinfo:'skip',
    contours:{x:{show:false},y:{show:false},z:{show:false}}});
  traces.push({type:'scatter3d', mode:'lines', name:'path', x:D.path.x, y:D.path.y, z:D.path.z,
    line:{color:'#444', width:3, dash:'dash'}, hoverinfo:'skip'});
  traces.push({type:'scatter3d', mode:'markers', name:'footholds', x:D.footholds.x,
    y:D.footholds.y, z:D.footholds.z, text:D.footholds.leg.map(l=>'leg '+l),
    marker:{size:2.5, color:'#666', symbol:'square'}});
  for (let i=0;i<NL;i++) traces.push({type:'scatter3d', mode:'lines+markers', name:'leg '+(i+1),
    x:m0.x[i], y:m0.y[i], z:m0.z[i], line:{color:LEGC[i % LEGC.length], width:6},
    marker:{size:2, color:LEGC[i % LEGC.length]}, connectgaps:false});
  traces.push({type:'scatter3d', mode:'markers', name:'feet', x:m0.x[NL], y:m0.y[NL], z:m0.z[NL],
    text:Array.from({length: NL}, (_, l) => 'foot '+(l+1)), marker:{size:3, color:'#1f3f9f'}});
  traces.push({type:'scatter3d', mode:'markers', name:'stance feet', x:m0.x[NL+1], y:m0.y[NL+1],
    z:m0.z[NL+1], marker:{size:5, color:'#d62728', symbol:'circle'}});
  traces.push({type:'mesh3d', name:'modules', x:m0.x[NL+2], y:m0.y[NL+2], z:m0.z[NL+2],
    i:D.layout.mesh.i, j:D.layout.mesh.j, k:D.layout.mesh.k, color:'#7f8fa6', opacity:0.9,
    flatshading:true,
    hoverinfo:'name'});
  traces.push({type:'scatter3d', mode:'lines+markers', name:'spine (centre–joint–centre)',
    x:m0.x[NL+3], y:m0.y[NL+3], z:m0.z[NL+3], line:{color:'#333', width:8},
    marker:{size:[3,6,3], color:'#333'}});
  const layout = {margin:{l:0,r:0,t:0,b:0}, showlegend:true, legend:{x:0,y:1,font:{size:10}},
    uirevision:'keep', scene:{aspectmode:'manual', xaxis:{title:{text:'x [m]'}},
    yaxis:{title:{text:'y [m]'}}, zaxis:{title:{text:'z [m]'}},
    camera:{eye:{x:-1.1,y:-1.5,z:0.9}}}};
  const r = ranges(0);
  for (const a of ['xaxis','yaxis','zaxis']) layout.scene[a].range = r['scene.'+a+'.range'];
  layout.scene.aspectratio = r['scene.aspectratio'];
  return Plotly.newPlot(sceneDiv, traces, layout, {responsive:true, displaylogo:false});
}

// --- 2D plots with cursors ---------------------------------------------------------------
// the cursor is an HTML line over the plot area, moved without redrawing the plot
const T = D.plots.t, plots = [];
function placeCursor(div){
  const c = div.querySelector('.cursor'), L = div._fullLayout;
  if (!c || !L || !L._size) return;
  const t = F.t[cur], r = L.xaxis.range, S = L._size;
  const u = (t - r[0]) / (r[1] - r[0]);
  c.style.display = (u >= 0 && u <= 1) ? 'block' : 'none';
  c.style.left = (S.l + u * S.w) + 'px'; c.style.top = S.t + 'px'; c.style.height = S.h + 'px';
  c.dataset.t = t;
}
function plot2d(id, traces, ytitle, shapes, yaxis){
  const div = document.getElementById(id);
  const layout = {margin:{l:55,r:10,t:26,b:36}, xaxis:{title:{text:'t [s]'}, range:[0, D.duration]},
    yaxis:Object.assign({title:{text:ytitle}}, yaxis||{}),
    legend:{orientation:'h', y:1.15, font:{size:10}},
    shapes:shapes||[]};
  plots.push(div);
  const p = Plotly.newPlot(div, traces, layout, {displaylogo:false, responsive:true}).then(() => {
    const c = document.createElement('div'); c.className = 'cursor'; div.appendChild(c);
    div.on('plotly_afterplot', () => placeCursor(div));
    placeCursor(div);
  });
  div.on('plotly_click', ev => { if (ev.points && ev.points.length) seekTime(ev.points[0].x); });
  return p;
}
function torqueTraces(leg){
  const out = [], col = {2:'#1f77b4', 6:'#ff7f0e', 19:'#2ca02c'};
  for (const k of [2,6,19]) for (const s of ['', '_static']){
    const y = D.plots.torque['leg'+leg+'_tau'+k+s];
    if (!y) continue;
    out.push({type:'scatter', mode:'lines', x:T, y:y, name:'τ'+k+(s?' static':' dynamic'),
      line:{color:col[k], width:1.2, dash:s?'dot':'solid'}});
  }
  return out;
}
function gaitTraces(){
  const out = [];
  for (let i=0;i<NL;i++){
    const x=[], y=[];
    for (const b of D.plots.gait[i]){ x.push(b[0], b[1], null); y.push(i+1, i+1, null); }
    out.push({type:'scatter', mode:'lines', x:x, y:y, name:'leg '+(i+1), showlegend:false,
      line:{color:LEGC[i % LEGC.length], width:9}, hoverinfo:'x+name'});
  }
  return out;
}
function feasTraces(names, leg){
  const out = [];
  for (const n of names) for (const s of ['', '_static']){
    const key = n.replace('{leg}', leg) + s, y = D.plots.feasibility[key];
    if (!y) continue;
    out.push({type:'scatter', mode:'lines', x:T, y:y, name:key,
      line:{width:1.2, dash:s?'dot':'solid'}});
  }
  return out;
}
const MARGINS = ['stability_margin','m1_stability_margin','m2_stability_margin','zmp_margin'];
const FRICTION = ['mu_required','leg{leg}_friction_use'];
function drawLegPlots(){
  const leg = +legSel.value;
  Plotly.react('torques', torqueTraces(leg), document.getElementById('torques').layout);
  const fr = document.getElementById('friction');
  if (fr.layout) Plotly.react(fr, feasTraces(FRICTION, leg), fr.layout);
}

// --- the player ----------------------------------------------------------------------------
function show(f){
  f = Math.max(0, Math.min(NF-1, f|0)); cur = f;
  const m = moving(f);
  Plotly.update(sceneDiv, m, ranges(f), MOVING);
  slider.value = f;
  const c = F.contact[f], air = [];
  for (let i=0;i<NL;i++) if (c[i]==='0') air.push(i+1);
  tlabel.textContent = 't = ' + F.t[f].toFixed(3) + ' s (sample ' + F.sample[f] + ', frame ' +
    (f+1) + '/' + NF + '; in the air: ' + (air.length ? 'legs ' + air.join(', ') : 'none') + ')';
  for (const div of plots) placeCursor(div);
}
function frameAt(t){   // the last frame at or before t
  let a = 0, b = NF-1;
  if (t >= F.t[b]) return b;
  while (b - a > 1){ const m = (a+b)>>1; if (F.t[m] <= t) a = m; else b = m; }
  return a;
}
function seekTime(t){ simT = t; show(frameAt(t + 1e-9)); }
function tick(now){
  if (!playing) return;
  if (lastWall === null) lastWall = now;
  simT += (now - lastWall) / 1000 * (+speedSel.value); lastWall = now;
  if (simT >= F.t[NF-1]){ simT = F.t[NF-1]; show(NF-1); setPlaying(false); return; }
  const f = frameAt(simT);
  if (f !== cur) show(f);
  requestAnimationFrame(tick);
}
function setPlaying(p){
  playing = p; playBtn.textContent = p ? '❚❚ pause' : '▶ play'; lastWall = null;
  if (!p) return;
  if (cur >= NF-1) { simT = 0; show(0); } else simT = F.t[cur];
  requestAnimationFrame(tick);
}
slider.max = NF - 1;
slider.addEventListener('input', () => {
  setPlaying(false); show(+slider.value); simT = F.t[cur];
});
playBtn.addEventListener('click', () => setPlaying(!playing));
follow.addEventListener('change', () => show(cur));
legSel.addEventListener('change', drawLegPlots);

const ready = [init()];
ready.push(plot2d('torques', torqueTraces(+legSel.value), 'τ [N·m]'));
ready.push(plot2d('gait', gaitTraces(), 'leg (bar: on the ground)', [],
  {autorange:'reversed', dtick:1}));
const mt = feasTraces(MARGINS, 1);
if (mt.length) ready.push(plot2d('margins', mt, 'margin [m]'));
else document.getElementById('margins').style.display = 'none';
const ft = feasTraces(FRICTION, +legSel.value);
if (ft.length){
  const mu = D.mu === null || D.mu === undefined ? [] : [{type:'line', xref:'paper', yref:'y',
    x0:0, x1:1, y0:D.mu, y1:D.mu, line:{color:'#555', dash:'dash', width:1}}];
  ready.push(plot2d('friction', ft, 'friction use, μ required', mu));
} else document.getElementById('friction').style.display = 'none';
if (!mt.length && !ft.length) document.getElementById('nofeas').style.display = 'block';
Promise.all(ready).then(() => {
  show(0);
  window.octopodReport.ready = true;
});
window.octopodReport = {data: D, show: show, seekTime: seekTime, frame: () => cur,
  frames: NF, ready: false, setPlaying: setPlaying};
})();
"""


def _source(run: RunData) -> str:
    """Which results file the page shows, and that the other one beside it is not the run's
    (a folder holding both: :func:`_results_path`)."""
    if run.results is None:
        return ""
    other = run.results.with_name("results.csv" if run.results.suffix == ".parquet"
                                  else "results.parquet")
    beside = (f" (not {other.name} beside it: the run wrote {run.results.name})"
              if other.is_file() else "")
    return f"; from {html.escape(run.results.name)}{html.escape(beside)}"


def render(run: RunData, data: dict) -> str:
    """The page: tables, the scene and plots, plotly.js and the data embedded."""
    return "".join(render_parts(run, data))


def _payload(data: dict) -> str:
    """``data`` as the page's JSON block: compact, ``<`` escaped (no ``</script>`` inside).
    Encoded by orjson, 12× ``json.dumps`` on the default run's 4.7 MB at 1 kHz (0.024 s against
    0.29, issue 12); the same values (``tests/test_report_rows.py`` parses both): numbers as
    shortest round-trip decimals either way (orjson writes ``1e-05`` as ``0.00001``), NaN as
    ``null`` (there is none: :func:`_rounded`), text as UTF-8 rather than ``\\u`` escapes."""
    import orjson
    return orjson.dumps(data, option=orjson.OPT_SERIALIZE_NUMPY).decode("utf-8") \
        .replace("<", "\\u003c")


def _plotlyjs() -> str:
    """plotly.js as Plotly's PyPI package bundles it: ``plotly.offline.get_plotlyjs()``'s text,
    read from the same file (``plotly/package_data/plotly.min.js``) without importing plotly
    (0.05 s of the run's report, issue 12; ``tests/test_report_rows.py`` compares them)."""
    import importlib.util
    spec = importlib.util.find_spec("plotly")
    locations = list(spec.submodule_search_locations or []) if spec is not None else []
    for folder in locations:
        path = Path(folder) / "package_data" / "plotly.min.js"
        if path.is_file():
            return path.read_bytes().decode("utf-8")
    from plotly.offline import get_plotlyjs         # (another layout: as Plotly reads it)
    return get_plotlyjs()


def render_parts(run: RunData, data: dict):
    """The page in pieces (written one after the other: no copy of the whole page in memory)."""
    s = run.summary
    title, header, rows = run.actuator_table
    warnings = s.get("warnings") or []
    reach = s.get("smallest_reach_margin", {})
    inputs = s.get("inputs", {})
    dyn = inputs.get("dynamics", run.scenario.get("dynamics", {}))
    meta = (f"{s.get('samples', len(data['frames']['t']))} samples, "
            f"{_fmt(s.get('duration_s'))} s at {_fmt(s.get('rate_hz'))} Hz; robot "
            f"{html.escape(str(s.get('robot', {}).get('name', run.robot.name)))} "
            f"({_fmt(s.get('robot', {}).get('total_mass_kg'))} kg); dynamics "
            f"{html.escape(str(dyn.get('mode', '')))}, solver "
            f"{html.escape(str(dyn.get('solver', '')))}; smallest reach margin "
            f"{_fmt(1e3 * reach['margin_m']) if 'margin_m' in reach else '–'} mm "
            f"(leg {reach.get('leg', '–')}); octopod {html.escape(str(s.get('octopod_version')))}"
            f"; {len(data['frames']['t'])} frames in the scene{_source(run)}")
    warn = ("<h2>warnings</h2><ul>" + "".join(f"<li>{html.escape(str(w))}</li>" for w in warnings)
            + "</ul>") if warnings else ""
    legs = "".join(f'<option value="{i}">leg {i}</option>'
                   for i in range(1, data["layout"]["n_legs"] + 1))
    payload = _payload(data)
    name = html.escape(str(data["name"]))
    na = data.get("not_drawn")
    na = "" if not na else (
        '\n<p id="notdrawn" class="meta">not drawn, no value at any sample: '
        + html.escape(", ".join(na["columns"]))
        + "".join(f" ({html.escape(r)})" for r in na["reasons"]) + "</p>")
    yield f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>octopod report: {name}</title>
<style>{_CSS}</style>
<script type="text/javascript">"""
    yield _plotlyjs()
    yield f"""</script>
</head><body>
<h1>octopod run: {name}</h1>
<p class="meta">{meta}</p>
<div id="top">
<div>{run.feasibility}</div>
<div><h2>{html.escape(title)}</h2>{_table(header, rows, "actuators")}</div>
</div>
{warn}
<div id="main">
<div id="scenebox"><h2>the robot along the path</h2>
<div id="scene"></div>
<div id="controls"><button id="play">▶ play</button>
<input type="range" id="slider" min="0" max="0" value="0" step="1">
<label>speed <select id="speed"><option value="0.25">¼×</option><option value="0.5">½×</option>
<option value="1" selected>1×</option><option value="2">2×</option><option value="4">4×</option>
<option value="10">10×</option></select></label>
<label><input type="checkbox" id="follow" checked> camera follows</label></div>
<div id="tlabel" class="meta"></div>
</div>
<div id="side">
<h2>actuator torques of <select id="leg">{legs}</select> (dotted: static)</h2>
<div id="torques" class="plot"></div>
<h2>gait diagram</h2><div id="gait" class="plot" style="height:230px"></div>
</div></div>
<h2>feasibility margins</h2>
<p id="nofeas" class="meta" style="display:none">this run has no margin columns</p>{na}
<div style="display:flex;flex-wrap:wrap;gap:10px">
<div id="margins" class="plot" style="flex:1 1 500px"></div>
<div id="friction" class="plot" style="flex:1 1 500px"></div></div>
<h2>the scenario as resolved (scenario.toml)</h2>
<pre id="scenario">{html.escape(run.scenario_text)}</pre>
<details><summary>robot.toml</summary><pre>{html.escape(run.robot_text)}</pre></details>
<script type="application/json" id="octopod-data">"""
    yield payload
    yield f"""</script>
<script type="text/javascript">{_JS}</script>
</body></html>
"""


def write_report(folder, out=None, *, final=None, gathered: ReportRows | None = None) -> Path:
    """Build ``report.html`` of the run in ``folder`` (atomically: a temporary file in the same
    folder renamed over it; nothing else is written).  Returns its path.

    ``final``: where the report ends up when ``folder`` is a run's temporary folder
    (:class:`~octopod.results.OutputFolder`, ``octopod run``): a report that cannot be written
    (a full disk) is then an error naming that path and the key ``--out``, as the run's other
    output errors, not the hidden temporary path, which is removed with the run (audit 8).
    ``gathered``: the run's results columns as it computed them (:func:`load_run`)."""
    folder = Path(folder)
    run = load_run(folder, gathered)
    parts = render_parts(run, report_data(run))
    target = Path(out) if out is not None else folder / REPORT_NAME
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".partial",
                                   dir=target.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                for part in parts:
                    fh.write(part)
            os.chmod(tmp, 0o644)
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as e:
        if final is not None:
            raise InputError(f"cannot write the report ({e.strerror or e}): the run is not "
                             "kept", file=str(final), key="--out") from None
        raise InputError(f"cannot write the report ({e.strerror or e})", file=str(target)) \
            from None
    return target


def timed_report(folder):
    """``write_report`` and the seconds it took (for the command line)."""
    t0 = time.perf_counter()
    path = write_report(folder)
    return path, time.perf_counter() - t0
