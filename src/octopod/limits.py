"""Stated limits on what an input may ask for, checked before any work is allocated (issue 9;
``interfaces.md``, "Scenario file").  README "Limits and output folders" lists them.

Input files are untrusted: a scenario or robot file must be a regular file of at most
:data:`MAX_FILE_BYTES`, UTF-8 TOML, and every number in it a finite float (integers beyond the
range of a float are refused, not rounded to infinity).
"""

from __future__ import annotations

import math
import os
import stat
import tomllib

__all__ = ["MAX_FILE_BYTES", "MAX_SAMPLES", "MAX_PHASES", "MAX_PATH_LENGTH", "MIN_PATH_LENGTH",
           "MAX_EXPR_DEPTH", "MAX_EXPR_NODES", "MAX_EXPONENT", "MIN_DURATION", "MAX_GRAVITY",
           "MAX_ROBOT_NUMBER",
           "read_toml_file", "check_numbers", "first_nonfinite", "first_nonfinite_blocks"]

#: largest scenario or robot file read [bytes]
MAX_FILE_BYTES = 1 << 20
#: most samples of one run (path.duration x sampling.rate + 1)
MAX_SAMPLES = 5_000_000
#: most gait phases of one run (path length / (gait.stride / 4), or duration / (gait.period / 4))
MAX_PHASES = 100_000
#: longest path [m] (the arc-length table is built by at most 2^16 Gauss-Legendre panels)
MAX_PATH_LENGTH = 1e5
#: the shortest path (m): a micrometre (shorter ones were walked, their cost of transport
#: E / (m g d) beyond any meaning)
MIN_PATH_LENGTH = 1e-6
#: deepest and largest expression syntax tree given to SymPy
MAX_EXPR_DEPTH = 60
MAX_EXPR_NODES = 400
#: largest |exponent| of a power of a variable (gamma**1000000 overflows any float)
MAX_EXPONENT = 64
#: shortest run [s] (the motion's derivatives scale as 1/duration^2)
MIN_DURATION = 1e-3
#: strongest gravity [m/s^2]
MAX_GRAVITY = 1e3
#: largest |number| in a robot file (SI: m, kg, kg m^2, N m, rad/s): a 1e308 kg module or
#: centre of mass overflowed the dynamics to NaN, which `octopod check` then passed as "ok"
MAX_ROBOT_NUMBER = 1e6


def read_toml_file(path, what, error, raw=False):
    """The parsed TOML of ``path`` (a scenario, robot or sweep file); anything but a regular
    UTF-8 TOML file of at most :data:`MAX_FILE_BYTES` raises ``error(reason, file=...)`` naming
    it.  ``raw``: ``(data, the bytes parsed)``, the file read once (a copy of it is then the
    file that was run, even if it is edited meanwhile: trust 11)."""
    file = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{what} file not found", file=file) from None
    except (OSError, ValueError) as e:       # ValueError: a NUL character in the path
        raise error(f"cannot read {what} file ({getattr(e, 'strerror', None) or e})",
                    file=file) from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"not a regular file (a {what} file must be a plain file, not a device, "
                    "pipe or folder)", file=file)
    if st.st_size > MAX_FILE_BYTES:
        raise error(f"{what} file is {st.st_size} bytes, more than the limit of "
                    f"{MAX_FILE_BYTES}", file=file)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise error(f"cannot read {what} file ({e.strerror})", file=file) from None
    if len(data) > MAX_FILE_BYTES:
        raise error(f"{what} file is more than {MAX_FILE_BYTES} bytes", file=file)
    return (parse_toml_bytes(data, file, what, error), data) if raw else \
        parse_toml_bytes(data, file, what, error)


def parse_toml_bytes(raw: bytes, file: str, what, error):
    """The parsed TOML of the bytes of a file (:func:`read_toml_file`): not UTF-8, not TOML or
    a number out of range raises ``error(reason, file=file, ...)``."""
    try:
        # a byte-order mark (what some editors put at the start of UTF-8) is not TOML: skipped
        text = raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as e:
        raise error(f"not UTF-8 text (byte {e.start}); save the file as UTF-8", file=file) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(f"not valid TOML ({e})", file=file) from None
    except RecursionError:
        raise error("not valid TOML (nested too deeply)", file=file) from None
    except ValueError as e:                  # e.g. an integer of more than 4300 digits
        why = ("an integer of more than 4300 digits" if "digits" in str(e) else str(e)[:120])
        raise error(f"not valid TOML ({why})", file=file) from None
    check_numbers(data, lambda key, value, reason: error(reason, file=file, key=key,
                                                         value=value))
    return data


def int_digits(v: int) -> str:
    """The decimal digits of the integer ``v``, said: their count where Python prints it, else
    "about" its estimate from the bits (``str`` of an integer of over 4300 digits is refused,
    and a hexadecimal literal has no such limit; review 11: an internal error)."""
    try:
        return str(len(str(abs(v))))
    except ValueError:
        return f"about {int(abs(v).bit_length() * 0.30103) + 1}"


def check_numbers(data, err, prefix=""):
    """Every number in parsed TOML ``data`` must be a finite float: ``err(key, value, reason)``
    is raised for the first that is not (an integer out of float range, nan, inf)."""
    stack = [(prefix, data)]
    while stack:
        key, v = stack.pop()
        if isinstance(v, dict):
            stack += [(f"{key}.{k}" if key else str(k), x) for k, x in v.items()]
        elif isinstance(v, list):
            stack += [(f"{key}[{i}]", x) for i, x in enumerate(v)]
        elif isinstance(v, bool):
            continue
        elif isinstance(v, int):
            try:
                float(v)
            except OverflowError:
                raise err(key, None, f"integer of {int_digits(v)} digits is out of the range "
                          "of a float (at most about 1.8e308)") from None
        elif isinstance(v, float) and not math.isfinite(v):
            raise err(key, v, "not a finite number")


def first_nonfinite(columns: dict, t):
    """The first (column, sample index) whose value is not finite, or None."""
    import numpy as np
    first = None
    for name, a in columns.items():
        a = np.asarray(a)
        if a.dtype.kind != "f":
            continue
        bad = ~np.isfinite(a)
        if bad.any():
            k = int(np.argmax(bad))
            if first is None or k < first[1]:
                first = (name, k)
    return first


def first_nonfinite_blocks(order, blocks, skip=None):
    """:func:`first_nonfinite` of the columns ``order`` (names in the table's order) kept as the
    rows of a few 2-D ``blocks`` [(names, block)] (``pipeline.Columns``), the columns whose name
    is in ``skip`` left out: one ``isfinite`` per block instead of one per column (issue 12)."""
    import numpy as np
    found = []
    for names, block in blocks:
        if block.dtype.kind != "f":
            continue
        rows = np.flatnonzero(~np.isfinite(block).all(axis=1))
        found += [(int(np.argmax(~np.isfinite(block[r]))), names[r]) for r in rows
                  if not (skip and names[r] in skip)]
    if not found:
        return None
    position = {name: i for i, name in enumerate(order)}
    k, name = min(found, key=lambda f: (f[0], position[f[1]]))
    return name, k
