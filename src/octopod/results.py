"""Results people can use (``interfaces.md``): results and reactions tables in CSV or Parquet,
``summary.json``, the resolved ``scenario.toml`` and ``robot.toml``, written to a temporary folder
that is renamed into place at the end, so that a failed run leaves no partial output."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from .columns import field_metadata
from .errors import InputError

__all__ = ["TableWriter", "OutputFolder", "Stats", "PlotBuffer", "WindowBuffer",
           "cycle_window"]


class TableWriter:
    """Streams columns chunk by chunk into ``<stem>.csv`` or ``<stem>.parquet``."""

    def __init__(self, path: Path, columns, fmt: str):
        self.path, self.columns, self.fmt = Path(path), list(columns), fmt
        # unit and description of every column as field metadata (columns.py)
        fields = [pa.field(c, pa.int8() if c.endswith("_contact") else pa.float64(),
                           metadata=field_metadata(c)) for c in self.columns]
        self.schema = pa.schema(fields)
        self._pending, self._rows = [], 0
        if fmt == "parquet":
            # float columns gain nothing from dictionary encoding, which costs 3x the write time
            self._w = pq.ParquetWriter(str(self.path), self.schema, compression="snappy",
                                       use_dictionary=False, write_statistics=False)
        else:
            self._w = pacsv.CSVWriter(str(self.path), self.schema)

    def write(self, data: dict):
        arrays = [pa.array(np.ascontiguousarray(data[c]), type=f.type)
                  for c, f in zip(self.columns, self.schema)]
        batch = pa.record_batch(arrays, schema=self.schema)
        if self.fmt == "parquet":
            self._pending.append(batch)
            self._rows += batch.num_rows
            if self._rows >= self.ROW_GROUP:
                self._flush()
        else:
            self._w.write(batch)

    #: rows per Parquet row group
    ROW_GROUP = 8192

    def _flush(self):
        if self._pending:
            self._w.write_table(pa.Table.from_batches(self._pending, schema=self.schema))
        self._pending, self._rows = [], 0

    def close(self):
        if self.fmt == "parquet":
            self._flush()
        self._w.close()


class OutputFolder:
    """A run's output folder, built in a temporary sibling and renamed into place on success."""

    def __init__(self, target: Path):
        self.target = Path(target).absolute()
        parent = self.target.parent
        # the folders this run creates above the target, removed again if the run fails
        self.created = [p for p in [parent, *parent.parents] if not p.exists()]
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.", suffix=".partial",
                                             dir=parent))
        except OSError as e:
            raise InputError(f"cannot write the output folder ({e.strerror})",
                             file=str(self.target), key="--out") from None

    def path(self, name) -> Path:
        return self.tmp / name

    def commit(self):
        old = None
        if self.target.exists():
            old = self.target.with_name(f".{self.target.name}.old-{os.getpid()}")
            os.replace(self.target, old)
        os.replace(self.tmp, self.target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def discard(self):
        shutil.rmtree(self.tmp, ignore_errors=True)
        for p in self.created:                      # innermost first
            try:
                p.rmdir()
            except OSError:
                break


class Stats:
    """Per-actuator peaks and RMS, accumulated chunk by chunk (summary.json)."""

    def __init__(self, modes):
        self.modes = modes
        self.n = 0
        self.peak_tau, self.sumsq, self.peak_rate, self.peak_power = {}, {}, {}, {}
        self.margin = np.full(8, np.inf)
        self.foot_singular = np.zeros(8, int)

    def add(self, res: dict, stats: dict):
        self.n += len(res["t"])
        self.margin = np.minimum(self.margin, stats["margin_min"])
        self.foot_singular += stats["foot_singular"]
        for i in range(1, 9):
            for k in (2, 6, 19):
                key = f"leg{i}_tau{k}"
                rate = res[f"leg{i}_q{k}_d"]
                self.peak_rate[key] = max(self.peak_rate.get(key, 0.0), float(np.abs(rate).max()))
                for suffix in self.modes:
                    tau = res[key + suffix]
                    kk = key + suffix
                    self.peak_tau[kk] = max(self.peak_tau.get(kk, 0.0), float(np.abs(tau).max()))
                    self.sumsq[kk] = self.sumsq.get(kk, 0.0) + float(np.sum(tau * tau))
                    self.peak_power[kk] = max(self.peak_power.get(kk, 0.0),
                                              float(np.abs(tau * rate).max()))

    def actuators(self):
        out = {}
        for i in range(1, 9):
            for k in (2, 6, 19):
                key = f"leg{i}_tau{k}"
                entry = {"peak_abs_rate_rad_s": self.peak_rate.get(key, 0.0)}
                for suffix in self.modes:
                    name = "dynamic" if suffix == "" else "static"
                    kk = key + suffix
                    entry[name] = {"peak_abs_torque_Nm": self.peak_tau[kk],
                                   "rms_torque_Nm": math.sqrt(self.sumsq[kk] / max(self.n, 1)),
                                   "peak_mechanical_power_W": self.peak_power[kk]}
                out[key] = entry
        return out


class PlotBuffer:
    """A decimated copy of the columns the figures need (at most ~``points`` samples per line)."""

    def __init__(self, n_samples: int, points=1500):
        self.stride = max(1, int(math.ceil(n_samples / points)))
        self.n = n_samples
        self.parts = []

    def add(self, start: int, res: dict):
        idx = np.arange(len(res["t"])) + start
        keep = (idx % self.stride == 0) | (idx == self.n - 1)
        self.parts.append({k: np.asarray(v)[keep] for k, v in res.items()})

    def data(self) -> dict:
        return {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}


class WindowBuffer:
    """The samples of a time window [t0, t1] at full rate (the zoomed figures, issue 11); above
    ``points`` samples in the window it keeps every k-th, like :class:`PlotBuffer`."""

    def __init__(self, t, t0: float, t1: float, points=20000):
        t = np.asarray(t)
        self.i0 = int(np.searchsorted(t, t0, side="left"))
        self.i1 = int(np.searchsorted(t, t1, side="right"))      # exclusive
        self.stride = max(1, int(math.ceil((self.i1 - self.i0) / points)))
        self.parts = []

    def add(self, start: int, res: dict):
        idx = np.arange(len(res["t"])) + start
        keep = (idx >= self.i0) & (idx < self.i1) & ((idx - self.i0) % self.stride == 0)
        if keep.any():
            self.parts.append({k: np.asarray(v)[keep] for k, v in res.items()})

    def data(self):
        """The window's columns, or None if it holds no sample."""
        if not self.parts:
            return None
        return {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}


def cycle_window(sc, gait):
    """The time window of the zoomed figures: the scenario's ``[figures] window`` if given, else
    the gait cycle (four phases, every leg swings once; cycles counted from t = 0) around mid-run;
    the whole run if it has fewer than four phases."""
    given = getattr(sc, "figure_window", None)
    if given is not None:
        return float(given[0]), float(given[1])
    T = np.asarray(gait.phase_times, float)
    n = len(T) - 1
    if n < 4:
        return float(T[0]), float(T[-1])
    k = int(np.clip(np.searchsorted(T, 0.5 * (T[0] + T[-1]), side="right") - 1, 0, n - 1))
    start = min(4 * (k // 4), n - 4)
    return float(T[start]), float(T[start + 4])


def write_json(path: Path, obj):
    def default(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(type(o))
    Path(path).write_text(json.dumps(obj, indent=2, default=default) + "\n")
