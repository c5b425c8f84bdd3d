"""Results people can use (``interfaces.md``): results and reactions tables in CSV or Parquet,
``summary.json``, the resolved ``scenario.toml`` and ``robot.toml``, written to a temporary folder
that is renamed into place at the end, so that a failed run leaves no partial output."""

from __future__ import annotations

import json
import math
import os
import secrets
import shutil
import socket
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from .columns import field_metadata
from .errors import InputError
from .model import LEG_COUNT

__all__ = ["TableWriter", "OutputFolder", "Stats", "PlotBuffer", "WindowBuffer",
           "cycle_window", "RUN_MARKER", "is_run_folder", "remove_stale_partials"]


_ARROW_TYPES = {np.dtype(np.float64): pa.float64(), np.dtype(np.int8): pa.int8()}


def _arrow(block):
    """A C-contiguous float64 or int8 NumPy block as one flat Arrow array over its memory (no
    copy; the array keeps the block alive, as ``pa.array`` does). ``pa.array``'s own route
    probes for pandas and imports ``numpy.ma`` on the first chunk (issue 12)."""
    t = _ARROW_TYPES.get(block.dtype)
    if t is None or not block.flags.c_contiguous:
        return pa.array(block.reshape(-1))
    return pa.Array.from_buffers(t, block.size, [None, pa.py_buffer(block)])


def _arrays_by_column(columns, schema, n):
    """The reference of :meth:`TableWriter._from_blocks`, simple and slow: each column of a dict
    of columns (``pipeline.Columns``) converted to its field's type on its own."""
    return [pa.array(np.ascontiguousarray(columns[f.name]), type=f.type) for f in schema]


class TableWriter:
    """Streams columns chunk by chunk into ``<stem>.csv`` or ``<stem>.parquet``.

    The encoding and compression run on a thread of their own (pyarrow releases the GIL), one
    batch or row group at a time, so that writing overlaps the computation of the next chunks
    (issue 12); an error there (a full disk) is raised by the next :meth:`write` or by
    :meth:`close`.  The columns handed over must not be changed afterwards."""

    def __init__(self, path: Path, columns, fmt: str):
        from concurrent.futures import ThreadPoolExecutor
        self.path, self.columns, self.fmt = Path(path), list(columns), fmt
        # unit and description of every column as field metadata (columns.py)
        # every value is present (NaN is a value): required fields carry no definition
        # levels, whose encoding was a third of the Parquet writer's time (issue 12)
        fields = [pa.field(c, pa.int8() if c.endswith("_contact") else pa.float64(),
                           nullable=False, metadata=field_metadata(c)) for c in self.columns]
        self.schema = pa.schema(fields)
        self._pending, self._rows = [], 0
        self._plans = {}                    # layout of the blocks -> _plan (issue 12)
        self._thread, self._busy = ThreadPoolExecutor(1, "octopod-writer"), None
        #: seconds spent writing on the writer thread
        self.seconds = 0.0
        if fmt == "parquet":
            # float columns gain nothing from dictionary encoding, which costs 3x the write time;
            # snappy: the fastest of pyarrow's codecs here (none, lz4, zstd measured; issue 12)
            self._w = pq.ParquetWriter(str(self.path), self.schema, compression="snappy",
                                       use_dictionary=False, write_statistics=False)
        else:
            self._w = pacsv.CSVWriter(str(self.path), self.schema)

    def write(self, data: dict):
        blocks = getattr(data, "blocks", None)
        if blocks is not None:
            batch = self._batch_from_blocks(blocks, len(data["t"]))
        else:
            # contiguous columns (pipeline.sample_rows) are taken without a copy
            arrays = [pa.array(np.ascontiguousarray(data[c]), type=f.type)
                      for c, f in zip(self.columns, self.schema)]
            batch = pa.RecordBatch.from_arrays(arrays, schema=self.schema)
        if self.fmt == "parquet":
            self._pending.append(batch)
            self._rows += batch.num_rows
            if self._rows >= self.ROW_GROUP:
                self._flush()
        else:
            self._submit(self._w.write, batch)

    #: rows per Parquet row group
    ROW_GROUP = 8192

    @classmethod
    def chunks_held(cls, fmt: str, chunk: int) -> int:
        """How many chunks of ``chunk`` rows a writer of ``fmt`` keeps referring to at most
        besides the one just given to :meth:`write`: a row group pending and the one being
        written (Parquet), the batch being written (CSV)."""
        return 2 * (cls.ROW_GROUP // max(int(chunk), 1) + 1) if fmt == "parquet" else 1

    def _batch_from_blocks(self, blocks, n):
        """The record batch of the 2-D blocks [(names, block)] of a ``pipeline.Columns``,
        without a copy: built in C++ through the Arrow C data interface, each column a row of
        its block, no Python object per column (:func:`octopod._blockkernel.batch_from_blocks`;
        issue 12), the columns that need a cast cast after; where a block is not C-contiguous
        or not float64 or int8 (fixed-width types as NumPy lays them out), from the arrays of
        :meth:`_from_blocks` (the same values; the reference of both:
        :func:`_arrays_by_column`)."""
        where, casts, block_of, row_of, as_blocks = self._plan_of(blocks)
        if not all(block.dtype in _ARROW_TYPES and block.flags.c_contiguous
                   and block.shape[1] == n for _, block in blocks):
            return pa.RecordBatch.from_arrays(self._from_blocks(blocks, n), schema=self.schema)
        from ._blockkernel import batch_from_blocks
        arrays = [block for _, block in blocks]
        batch = batch_from_blocks([a.__array_interface__["data"][0] for a in arrays],
                                  [n * a.itemsize for a in arrays], [len(a) for a in arrays],
                                  block_of, row_of, n, tuple(arrays), as_blocks)
        if casts:                           # (none in a run: its flags are float64 already)
            # (RecordBatch.set_column is pyarrow 16's; ci/min-versions has 14: review9)
            columns = batch.columns
            for i, t in casts:
                columns[i] = columns[i].cast(t)
            batch = pa.RecordBatch.from_arrays(columns, schema=self.schema)
        return batch

    def _from_blocks(self, blocks, n):
        """The schema's arrays from the 2-D blocks [(names, block)] of a ``pipeline.Columns``:
        one Arrow array per block (no copy) and a slice of it per column, the columns whose
        dtype differs from their field's converted one by one (issue 12)."""
        where, casts = self._plan_of(blocks)[:2]
        sl = [_arrow(block).slice for _, block in blocks]
        arrays = [sl[b](r * n, n) for b, r in where]
        for i, t in casts:
            arrays[i] = arrays[i].cast(t)
        return arrays

    def _plan_of(self, blocks):
        """Where each column is, (block, row), and which ones need a cast, worked out once per
        layout of the blocks (their names and dtypes: the same for every chunk of a run)."""
        key = tuple((tuple(names), block.dtype.str) for names, block in blocks)
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._plan(blocks)
        return plan

    def _plan(self, blocks):
        """(the (block, row) of every schema column, [(column index, field type)] of the
        columns whose block's Arrow type is not their field's, the blocks and the rows as two
        index arrays, the schema with the blocks' types)."""
        pos = {}
        for b, (names, _) in enumerate(blocks):
            pos.update((k, (b, r)) for r, k in enumerate(names))
        where = [pos[c] for c in self.columns]
        types = [_arrow(block[:, :0]).type for _, block in blocks]
        casts = [(i, f.type) for i, ((b, _), f) in enumerate(zip(where, self.schema))
                 if types[b] != f.type]
        block_of, row_of = (np.array(x, np.intp).reshape(-1) for x in zip(*where)) \
            if where else (np.zeros(0, np.intp), np.zeros(0, np.intp))
        # the schema with the blocks' own types where a cast follows
        as_blocks = self.schema
        for i, _ in casts:
            f = self.schema.field(i)
            as_blocks = as_blocks.set(i, f.with_type(types[where[i][0]]))
        return where, casts, block_of, row_of, as_blocks

    def _submit(self, fn, arg):
        """Run fn(arg) on the writer thread after the previous call (at most one in flight)."""
        self._wait()
        self._busy = self._thread.submit(self._timed, fn, arg)

    def _timed(self, fn, arg):
        t0 = time.perf_counter()
        try:
            fn(arg)
        finally:
            self.seconds += time.perf_counter() - t0

    def _wait(self):
        busy, self._busy = self._busy, None
        if busy is not None:
            busy.result()

    def _flush(self):
        if self._pending:
            self._submit(self._w.write_table, pa.Table.from_batches(self._pending,
                                                                    schema=self.schema))
        self._pending, self._rows = [], 0

    def flush(self):
        """Hand the rows still pending to the writer thread, without waiting for it (the run
        flushes both of its writers, then closes them: their last row groups are encoded at
        once, on two cores; issue 12); :meth:`close` waits."""
        if self.fmt == "parquet":
            self._flush()

    def close(self):
        try:
            self.flush()
            self._wait()
        finally:
            self._thread.shutdown(wait=True)
            self._w.close()

    def abort(self):
        """On a failed run: wait for the write in flight (its error ignored), end the thread and
        close the file, so that nothing writes into a folder being removed."""
        try:
            self._wait()
        except BaseException:
            pass
        finally:
            self._pending = []
            self._thread.shutdown(wait=True)
            try:
                self._w.close()
            except BaseException:
                pass


#: the file that marks a folder as an octopod run's (JSON: version and the entries it wrote)
RUN_MARKER = ".octopod-run"
#: the file inside a temporary folder naming the process that builds it (stale-folder cleanup)
PARTIAL_MARKER = ".octopod-partial"
#: what other octopod commands add to a finished run folder (``octopod report RUN_DIR``, the
#: actuator and column tables; interfaces.md "Additions"): replaced with the run, like its own
LATER_ENTRIES = {"report.html", "actuators.csv", "columns.csv"}
#: longest folder name (bytes) most file systems accept
NAME_MAX = 255


def is_run_folder(path: Path) -> bool:
    """Whether ``path`` is a folder an octopod run wrote (it holds the :data:`RUN_MARKER`)."""
    path = Path(path)
    return (path.is_dir() and not path.is_symlink()
            and (path / RUN_MARKER).is_file() and not (path / RUN_MARKER).is_symlink())


def _tree(root: Path) -> set:
    """Everything under ``root`` as relative POSIX paths, folders with a trailing ``/``
    (symbolic links listed, never followed).  A folder that cannot be listed raises its
    OSError: what is in it is unknown, never taken for nothing."""
    def unreadable(e):
        raise e
    out = set()
    for dirpath, dirnames, filenames in os.walk(root, onerror=unreadable):
        rel = os.path.relpath(dirpath, root)
        pre = "" if rel == "." else rel.replace(os.sep, "/") + "/"
        out.update(pre + d + "/" for d in dirnames)
        out.update(pre + f for f in filenames)
    return out


def _run_files(path: Path):
    """What the run in ``path`` wrote, by its :data:`RUN_MARKER`: the relative paths of every file
    and folder in it (``"files"``), with what later commands add and the marker itself; None
    where the marker does not list them (an older octopod's lists only the top-level entries,
    not what is inside its folders)."""
    try:
        files = json.loads((path / RUN_MARKER).read_text())["files"]
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            return None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return set(files) | {RUN_MARKER} | LATER_ENTRIES


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True                 # alive, someone else's
    return True


def remove_stale_partials(parent: Path):
    """Remove the temporary folders of earlier runs in ``parent`` that are provably octopod's and
    dead: named ``.octopod-<pid>-*.partial``, holding a :data:`PARTIAL_MARKER` that names the same
    pid on this host, and that process no longer running."""
    try:
        names = os.listdir(parent)
    except OSError:
        return
    host = socket.gethostname()
    for n in names:
        if not (n.startswith(".octopod-") and n.endswith(".partial")):
            continue
        p = Path(parent) / n
        try:
            pid = int(n.split("-")[1])
            info = json.loads((p / PARTIAL_MARKER).read_text())
        except (OSError, ValueError, IndexError):
            continue
        if (p.is_symlink() or info.get("pid") != pid or info.get("host") != host
                or pid == os.getpid() or _pid_alive(pid)):
            continue
        shutil.rmtree(p, ignore_errors=True)


def _empty_folder(path: Path) -> bool:
    """Whether ``path`` is an existing, empty folder of its own (not a symbolic link, not a mount
    point): refused with its own message (a run makes its folder itself)."""
    try:
        if not path.is_dir() or path.is_symlink() or os.path.ismount(path):
            return False
        with os.scandir(path) as entries:
            return not any(True for _ in entries)
    except OSError:
        return False


def utf8_path(path, key="--out"):
    """``path`` must be UTF-8 text: the results tables' writer (pyarrow) takes only such paths
    (trust 10: a folder named in another encoding was an internal error, UnicodeEncodeError, at
    a run's first table; review 10b: also through the library, ``octopod.run`` and a sweep's
    kept runs).  Else one :class:`InputError` naming it (its bytes escaped) and ``key``."""
    where = os.fsencode(os.path.abspath(path))
    try:
        where.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("is not a UTF-8 path (a folder named in another encoding): the results "
                         "tables' writer takes only UTF-8 paths; give another --out",
                         file=where.decode("utf-8", "backslashreplace"), key=key) from None


class OutputFolder:
    """A run's output folder, built in a temporary sibling and renamed into place on success.

    Output safety (issue 9; README "Output folders"): an existing target is replaced only when it
    is an octopod run folder (:data:`RUN_MARKER`), only with ``force``, and only if it holds
    nothing but what that run wrote; anything else (an empty folder too) is refused before any
    computation.  The temporary folder is made with the usual umask permissions (one that
    replaces an earlier run folder is given that folder's permissions and group); the
    permissions of existing folders are never changed; a failed run removes only what it
    created.
    """

    def __init__(self, target: Path, force=False):
        self.target = Path(os.path.abspath(target))
        self.force = force
        self.tmp = None
        name = self.target.name
        if not name or name in (".", ".."):
            raise self._err("is not a folder name a run can be written to")
        if len(os.fsencode(name)) > NAME_MAX:
            raise self._err(f"folder name is longer than {NAME_MAX} bytes")
        utf8_path(self.target, "--out")
        self._check_target()
        parent = self.target.parent
        # the folders this run creates above the target, removed again if the run fails
        self.created = [p for p in [parent, *parent.parents] if not os.path.lexists(p)]
        try:
            parent.mkdir(parents=True, exist_ok=True)
            remove_stale_partials(parent)
            tmp = parent / f".octopod-{os.getpid()}-{secrets.token_hex(4)}.partial"
            os.mkdir(tmp)                               # umask permissions, unlike mkdtemp
            self.tmp = tmp
            (tmp / PARTIAL_MARKER).write_text(json.dumps({"pid": os.getpid(),
                                                          "host": socket.gethostname()}))
        except OSError as e:
            self.discard()
            raise InputError(f"cannot write the output folder ({e.strerror})",
                             file=str(self.target), key="--out") from None

    def _err(self, reason):
        return InputError(reason, file=str(self.target), key="--out")

    def _check_target(self):
        t = self.target
        if not os.path.lexists(t):
            return
        if t.is_symlink():
            raise self._err("exists and is a symbolic link: octopod writes only to a new folder "
                            "or replaces its own run folder; choose another --out")
        if _empty_folder(t):
            # (adopting it was tried this session and withdrawn: it takes the folder's place by
            # rmdir + rename, and a second audit found a Ctrl-C between the two lost the user's
            # folder, `--out .` unlinked the shell's working directory, and a parent the user
            # cannot write, or a sticky one, refused the run only after its computation)
            raise self._err("exists (an empty folder): octopod run makes its output folder "
                            "itself, built beside it and renamed into place, so that a failed "
                            "or interrupted run leaves nothing; give a path that does not exist "
                            "yet (it is created), or remove the empty folder")
        if not is_run_folder(t):
            kind = "folder" if t.is_dir() else "file"
            raise self._err(f"exists and is not an octopod run folder (a {kind} without "
                            f"{RUN_MARKER}): octopod never replaces what it did not write; "
                            "choose another --out")
        if not self.force:
            raise self._err("holds an earlier octopod run: use --force to replace it, or "
                            "choose another --out")
        # everything inside it, folders too: a file added to figures/ is the user's (issue 9)
        wrote = _run_files(t)
        try:
            present = _tree(t)
        except OSError as e:
            raise self._err(f"holds an earlier run with a folder that cannot be read "
                            f"({e.filename or t}: {e.strerror}): what is in it is unknown; "
                            "make it readable or choose another --out") from None
        if wrote is None:
            raise self._err("holds an earlier run of an older octopod, which did not record what "
                            "it wrote inside its folders: remove that folder yourself, or choose "
                            "another --out")
        extra = sorted(present - wrote)
        if extra:
            raise self._err(f"holds files the earlier run did not write ({', '.join(extra[:5])}"
                            f"{', ...' if len(extra) > 5 else ''}): move them away first")
        # it must be removable whole, else it would be left behind as a hidden .partial folder
        for d in [""] + sorted(f for f in present if f.endswith("/")):
            if not os.access(t / d, os.R_OK | os.W_OK | os.X_OK):
                raise self._err(f"holds an earlier run that cannot be removed: its folder "
                                f"{(d or '.').rstrip('/')!r} is not readable and writable; "
                                "make it so or choose another --out")

    def path(self, name) -> Path:
        return self.tmp / name

    def commit(self):
        entries = sorted(set(os.listdir(self.tmp)) - {PARTIAL_MARKER})
        files = sorted(_tree(self.tmp) - {PARTIAL_MARKER})
        (self.tmp / RUN_MARKER).write_text(json.dumps({"octopod": "run folder",
                                                       "entries": entries,
                                                       "files": files}) + "\n")
        (self.tmp / PARTIAL_MARKER).unlink()
        self._check_target()                # again: it may have appeared meanwhile
        old = None
        if os.path.lexists(self.target):
            # the earlier run folder's permissions and group kept (a second audit: a private
            # 2750 folder came back 755 from a --force rerun, its results world-readable)
            st = os.stat(self.target)
            try:
                os.chown(self.tmp, -1, st.st_gid)
            except OSError:
                pass
            os.chmod(self.tmp, st.st_mode & 0o7777)
            old = self.target.parent / f".octopod-{os.getpid()}-{secrets.token_hex(4)}.partial"
            os.rename(self.target, old)
            # marked like a temporary folder, so that a kill right now leaves nothing for good
            (old / PARTIAL_MARKER).write_text(json.dumps({"pid": os.getpid(),
                                                          "host": socket.gethostname()}))
        os.rename(self.tmp, self.target)
        self.tmp = None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def discard(self):
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        for p in self.created:                      # innermost first
            try:
                p.rmdir()
            except OSError:
                break


class Stats:
    """Per-actuator peaks and RMS, accumulated chunk by chunk (summary.json).

    :meth:`add` takes the 24 rate and 24 × modes torque columns of a chunk as the rows of two
    arrays (``blockrows.RowTaker``) and reduces them in one compiled pass
    (:func:`octopod._actkernel.stats_chunk`; issue 12); the same numbers, to the bit, as
    :meth:`_add_reference`, column by column (Σ τ² in NumPy's pairwise order, as its
    ``np.sum``)."""

    JOINTS = (2, 6, 19)

    def __init__(self, modes, n_legs=LEG_COUNT):
        from .blockrows import RowTaker
        self.modes = modes
        self.n = 0
        self.n_legs = n_legs                # the robot's (model.Robot.n_legs)
        shape = (n_legs, len(self.JOINTS))
        # [leg, joint] and [leg, joint, mode]
        self.peak_rate = np.zeros(shape)
        self.peak_tau, self.sumsq, self.peak_power = (np.zeros((*shape, len(modes)))
                                                      for _ in range(3))
        self.margin = np.full(n_legs, np.inf)
        self.foot_singular = np.zeros(n_legs, int)
        legs = range(1, n_legs + 1)
        self._rate = RowTaker([f"leg{i}_q{k}_d" for i in legs for k in self.JOINTS])
        self._tau = RowTaker([f"leg{i}_tau{k}{m}" for i in legs for k in self.JOINTS
                              for m in modes])
        # the rate row of each torque row
        self._rate_row = np.repeat(np.arange(n_legs * len(self.JOINTS)), len(modes))

    def add(self, res: dict, stats: dict):
        self.n += len(res["t"])
        self.margin = np.minimum(self.margin, stats["margin_min"])
        self.foot_singular += stats["foot_singular"]
        from ._actkernel import stats_chunk
        rate = self._rate(res)
        tau = self._tau(res) if self.modes else np.empty((0, rate.shape[1]))
        peak_rate, peak_tau, peak_power, sumsq = stats_chunk(tau, rate, self._rate_row)
        for old, new in ((self.peak_rate, peak_rate), (self.peak_tau, peak_tau),
                         (self.peak_power, peak_power)):
            new = new.reshape(old.shape)
            np.copyto(old, new, where=new > old)            # as max(old, new)
        self.sumsq += sumsq.reshape(self.sumsq.shape)

    def _add_reference(self, res: dict, stats: dict):
        """:meth:`add` column by column (the slow, obvious twin)."""
        self.n += len(res["t"])
        self.margin = np.minimum(self.margin, stats["margin_min"])
        self.foot_singular += stats["foot_singular"]
        for i in range(1, self.n_legs + 1):
            for j, k in enumerate(self.JOINTS):
                key = f"leg{i}_tau{k}"
                rate = res[f"leg{i}_q{k}_d"]
                at = (i - 1, j)
                self.peak_rate[at] = max(self.peak_rate[at], float(np.abs(rate).max()))
                for m, suffix in enumerate(self.modes):
                    tau = res[key + suffix]
                    kk = (i - 1, j, m)
                    self.peak_tau[kk] = max(self.peak_tau[kk], float(np.abs(tau).max()))
                    self.sumsq[kk] = self.sumsq[kk] + float(np.sum(tau * tau))
                    self.peak_power[kk] = max(self.peak_power[kk],
                                              float(np.abs(tau * rate).max()))

    def actuators(self):
        out = {}
        for i in range(1, self.n_legs + 1):
            for j, k in enumerate(self.JOINTS):
                key = f"leg{i}_tau{k}"
                entry = {"peak_abs_rate_rad_s": float(self.peak_rate[i - 1, j])}
                for m, suffix in enumerate(self.modes):
                    name = "dynamic" if suffix == "" else "static"
                    kk = (i - 1, j, m)
                    entry[name] = {"peak_abs_torque_Nm": float(self.peak_tau[kk]),
                                   "rms_torque_Nm": math.sqrt(float(self.sumsq[kk])
                                                              / max(self.n, 1)),
                                   "peak_mechanical_power_W": float(self.peak_power[kk])}
                out[key] = entry
        return out


def _select(res: dict, keep) -> dict:
    """The samples ``keep`` (a mask) of every column: one selection per 2-D block of a
    ``pipeline.Columns`` (issue 12), else per column (the reference of :class:`_Parts`)."""
    blocks = getattr(res, "blocks", None)
    if blocks is None:
        return {k: np.asarray(v)[keep] for k, v in res.items()}
    cols = {}
    for names, block in blocks:
        cols.update(zip(names, block[:, keep]))
    return {k: cols[k] for k in res}


class _Parts:
    """The selected samples of chunk after chunk, joined on demand (:meth:`data`): from a
    ``pipeline.Columns``, the selection of each of its 2-D blocks kept as a block (no dict of
    its ≈ 1100 columns per chunk; joined block by block, issue 12), else a dict of columns as
    :func:`_select` gives."""

    def __init__(self):
        self.parts = []

    def __len__(self):
        return len(self.parts)

    def add(self, res, keep):
        blocks = getattr(res, "blocks", None)
        if blocks is None:
            self.parts.append(_select(res, keep))
            return
        k = np.flatnonzero(keep)
        self.parts.append((list(res), [(names, block.take(k, axis=1))
                                       for names, block in blocks]))

    @staticmethod
    def _columns(part):
        if isinstance(part, dict):
            return part
        order, blocks = part
        cols = {}
        for names, block in blocks:
            cols.update(zip(names, block))
        return {k: cols[k] for k in order}

    def _joined(self):
        """The parts as one part of blocks if they all are blocks of the same layout, else
        None."""
        first = self.parts[0]
        if isinstance(first, dict):
            return None
        order, names = first[0], [n for n, _ in first[1]]
        if not all(not isinstance(p, dict) and p[0] == order and [n for n, _ in p[1]] == names
                   for p in self.parts):
            return None
        return order, [(n, np.concatenate([p[1][b][1] for p in self.parts], axis=1))
                       for b, n in enumerate(names)]

    def data(self) -> dict:
        """Every column, its parts joined, in the first part's order (each a new array)."""
        joined = self._joined()
        if joined is not None:
            return self._columns(joined)
        parts = [self._columns(p) for p in self.parts]
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def join(self):
        """The parts as one (memory flat in run length)."""
        joined = self._joined()
        self.parts = [self.data() if joined is None else joined]


class PlotBuffer:
    """A decimated copy of the columns the figures need (at most ~``points`` samples per line)."""

    def __init__(self, n_samples: int, points=1500):
        self.stride = max(1, int(math.ceil(n_samples / points)))
        self.n = n_samples
        self.parts = _Parts()

    def add(self, start: int, res: dict):
        idx = np.arange(len(res["t"])) + start
        keep = (idx % self.stride == 0) | (idx == self.n - 1)
        self.parts.add(res, keep)
        if len(self.parts) >= 32:
            # one block instead of many small arrays per chunk: memory flat in run length
            self.parts.join()

    def data(self) -> dict:
        return self.parts.data()


class WindowBuffer:
    """The samples of a time window [t0, t1] at full rate (the zoomed figures, issue 11); above
    ``points`` samples in the window it keeps every k-th, like :class:`PlotBuffer`."""

    def __init__(self, t, t0: float, t1: float, points=20000):
        t = np.asarray(t)
        self.i0 = int(np.searchsorted(t, t0, side="left"))
        self.i1 = int(np.searchsorted(t, t1, side="right"))      # exclusive
        self.stride = max(1, int(math.ceil((self.i1 - self.i0) / points)))
        self.parts = _Parts()

    def add(self, start: int, res: dict):
        n = len(res["t"])
        if start >= self.i1 or start + n <= self.i0:
            return                          # (the chunk is outside the window)
        idx = np.arange(n) + start
        keep = (idx >= self.i0) & (idx < self.i1) & ((idx - self.i0) % self.stride == 0)
        if keep.any():
            self.parts.add(res, keep)

    def data(self):
        """The window's columns, or None if it holds no sample."""
        if not len(self.parts):
            return None
        return self.parts.data()


def cycle_window(sc, gait):
    """The time window of the zoomed figures: the scenario's ``[figures] window`` if given, else
    the gait cycle (``gait.n_groups`` phases — four with the default gait —, every leg swings
    once; cycles counted from t = 0) around mid-run; the whole run if it has fewer phases."""
    given = getattr(sc, "figure_window", None)
    if given is not None:
        return float(given[0]), float(given[1])
    T = np.asarray(gait.phase_times, float)
    n, g = len(T) - 1, int(gait.n_groups)
    if n < g:
        return float(T[0]), float(T[-1])
    k = int(np.clip(np.searchsorted(T, 0.5 * (T[0] + T[-1]), side="right") - 1, 0, n - 1))
    start = min(g * (k // g), n - g)
    return float(T[start]), float(T[start + g])


def first_nonfinite_entry(obj, where=""):
    """The first number in a JSON-like ``obj`` (dicts, lists, floats, NumPy scalars and arrays)
    that is not finite, as (its dotted path, the value), or None."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            bad = first_nonfinite_entry(v, f"{where}.{k}" if where else str(k))
            if bad:
                return bad
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            bad = first_nonfinite_entry(v, f"{where}[{i}]")
            if bad:
                return bad
    elif isinstance(obj, np.ndarray):
        return first_nonfinite_entry(obj.tolist(), where)
    elif isinstance(obj, (float, np.floating)) and not math.isfinite(obj):
        return where, float(obj)
    return None


def write_json(path: Path, obj):
    def default(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(type(o))
    # strict JSON: a NaN or infinity is a bug caught here, never a file (issue 9)
    Path(path).write_text(json.dumps(obj, indent=2, default=default, allow_nan=False) + "\n")
