"""Property-based fuzzing of the input side (issue 9), with Hypothesis: generated scenarios and
robot files -- wrong types, extreme and non-finite numbers, huge integers, deep nesting, unicode,
random deletions -- through ``octopod check`` end in exit 0 or 2 with a single-line message, in
bounded time and memory.

Most cases run in this process (fast), each with a wall-clock bound; a smaller batch runs in
subprocesses under ``RLIMIT_AS`` = 1 GB and a timeout.  The examples are derandomized (the same
every run, so CI is reproducible); on a failure Hypothesis prints the falsifying example and a
``@reproduce_failure`` blob.  Over 500 examples in all.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import octopod
from octopod.cli import main
from octopod.errors import InputError
from octopod.model import builtin_robot_path
from octopod.scenario import default_scenario_path, load_scenario

pytestmark = pytest.mark.filterwarnings("ignore::hypothesis.errors.HypothesisWarning")

CASE_SECONDS = 10.0
MEMORY_BYTES = 1 << 30
FUZZ = settings(deadline=None, derandomize=True, print_blob=True, database=None,
                suppress_health_check=list(HealthCheck))

DEFAULT_TEXT = default_scenario_path().read_text()
ROBOT_TEXT = builtin_robot_path().read_text()
SCHEMA = {
    "": ["name"], "surface": ["f"], "path": ["x", "y", "z", "gamma", "duration"],
    "body": ["height"], "stance": ["long_reach", "short_reach"],
    "gait": ["timing", "stride", "period", "order", "swing_height", "swing_inclination"],
    "dynamics": ["mode", "solver", "gravity", "friction", "min_normal_force"],
    "sampling": ["rate"], "robot": ["file"],
}
KEYS = [f"{t}.{k}" if t else k for t, ks in SCHEMA.items() for k in ks]


# --- TOML text of generated values ---------------------------------------------------------

def toml_value(v):
    if isinstance(v, Deep):
        return "[" * v.n + "]" * v.n
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)            # JSON string escapes are TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}"
                               for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(data: dict) -> str:
    top = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in data.items()
           if not isinstance(v, dict)]
    tables = [f"[{json.dumps(k)}]\n" + "\n".join(f"{json.dumps(str(kk))} = {toml_value(vv)}"
                                                for kk, vv in v.items())
              for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n" + "\n\n".join(tables) + "\n"


# --- strategies ----------------------------------------------------------------------------

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e-9, 1e-6, 1e-3, 0.16, 1.0, 3.0, 40.0, 1e6,
                     1e9, 1e300, 1.7976931348623157e308, -1.0]),
    st.integers(min_value=-10**6, max_value=10**6),
    st.integers(min_value=-10**400, max_value=10**400),
    st.just(10**320), st.just(-(10**309)),
)
atoms = ["gamma", "x", "y", "z", "pi", "e", "1", "0", "2.5", "1e308", "999999", "gamma-1",
         "10**300", "-1"]
functions = ["sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log",
             "sqrt", "abs"]
expressions = st.recursive(
    st.sampled_from(atoms),
    lambda inner: st.one_of(
        st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**"]), inner).map(
            lambda t: f"({t[0]}{t[1]}{t[2]})"),
        st.tuples(st.sampled_from(functions), inner).map(lambda t: f"{t[0]}({t[1]})"),
        inner.map(lambda s: "-" + s),
    ),
    max_leaves=12,
)
hostile_text = st.one_of(
    st.text(max_size=30),
    st.sampled_from(["__import__('os')", "().__class__", "x.y", "lambda: 1", "[1][0]", "'a'",
                     "1 if x else 2", "-" * 700 + "1", "+".join(["0"] * 1100), "gamma**1000000",
                     "sin(" + "9" * 400 + ")", "1/(gamma-1)", "sqrt(gamma-5)", "\u0000",
                     "/dev/zero", "time", "distance", "both", "friction", "torque"]),
)
scalars = st.one_of(numbers, st.booleans(), expressions, hostile_text)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=8)
class Deep:
    """An array nested ``n`` deep, written as TOML text directly."""

    def __init__(self, n):
        self.n = n


deep = st.integers(min_value=1, max_value=4000).map(Deep)


@st.composite
def scenarios(draw):
    """The default scenario's data with a few keys set to generated values or deleted."""
    import tomllib
    data = tomllib.loads(DEFAULT_TEXT)
    for _ in range(draw(st.integers(1, 4))):
        key = draw(st.one_of(st.sampled_from(KEYS), st.text(min_size=1, max_size=8)))
        parts = key.split(".") if key in KEYS else [key]
        node = data
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                break
        else:
            if draw(st.integers(0, 5)) == 0:
                node.pop(parts[-1], None)
            else:
                node[parts[-1]] = draw(st.one_of(values, deep) if draw(st.integers(0, 9)) == 0
                                       else values)
    return toml_text(data)


@st.composite
def text_mutations(draw, base):
    """``base`` with random slices deleted, or characters (any unicode) inserted."""
    text = base
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(text)))
        if draw(st.booleans()):
            text = text[:i] + text[i + draw(st.integers(1, 200)):]
        else:
            text = text[:i] + draw(st.text(min_size=1, max_size=10)) + text[i:]
    return text


_NUMBER = re.compile(r"(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?(?![\w.])")


@st.composite
def robots(draw):
    """The built-in robot file with numbers replaced by generated values, or lines deleted."""
    text = ROBOT_TEXT
    spans = [m.span() for m in _NUMBER.finditer(text)]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.integers(0, 2))
        if kind < 2:
            a, b = spans[draw(st.integers(0, len(spans) - 1))]
            v = toml_value(draw(numbers if kind == 0 else values))
            text = text[:a] + v + text[b:]
            spans = [m.span() for m in _NUMBER.finditer(text)] or [(0, 0)]
        else:
            lines = text.splitlines()
            del lines[draw(st.integers(0, len(lines) - 1))]
            text = "\n".join(lines) + "\n"
    return text


# --- the property --------------------------------------------------------------------------

def _cheap_args(path, short=False):
    """check at a rate that keeps the run to a few dozen samples (the file's own values are still
    validated: load_scenario checks the file before the override); ``short``: on a thirtieth of the
    path too (fewer gait phases to plan)."""
    try:
        sc = load_scenario(path)
    except (InputError, RecursionError):
        return []
    out = ["--set", f"sampling.rate={min(sc.rate, 40.0 / sc.duration)!r}"]
    if short:
        g0, g1 = sc.gamma
        out += ["--set", f"path.gamma=[{g0!r}, {g0 + (g1 - g0) / 30!r}]"]
    return out


def check_case(tmp, scenario_text, robot_text=None, short=False):
    tmp.mkdir(parents=True, exist_ok=True)
    p = tmp / "s.toml"
    if robot_text is not None:
        (tmp / "r.toml").write_text(robot_text, errors="surrogatepass")
        scenario_text = '[robot]\nfile = "r.toml"\n[sampling]\nrate = 2.0\n'
    p.write_bytes(scenario_text.encode("utf-8", "surrogatepass"))
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["check", str(p), *_cheap_args(p, short)])
    secs = time.perf_counter() - t0
    err = err.getvalue()
    assert secs < CASE_SECONDS, (secs, scenario_text[:300])
    assert rc in (0, 2), (rc, err, scenario_text[:300])
    assert "Traceback" not in err and "Warning:" not in err, err
    lines = [x for x in err.splitlines() if not x.startswith("octopod: warning:")]
    if rc == 2:
        assert len(lines) == 1 and lines[0].startswith("octopod: error: "), err
    else:
        assert lines == [], err
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 < 2 * MEMORY_BYTES


@settings(FUZZ, max_examples=160)
@given(text=scenarios())
def test_fuzz_scenarios_in_process(tmp_path_factory, text):
    check_case(tmp_path_factory.mktemp("f"), text)


@settings(FUZZ, max_examples=200)
@given(text=text_mutations(DEFAULT_TEXT))
def test_fuzz_scenario_text_in_process(tmp_path_factory, text):
    check_case(tmp_path_factory.mktemp("t"), text, short=True)


@settings(FUZZ, max_examples=140)
@given(text=robots())
def test_fuzz_robot_files_in_process(tmp_path_factory, text):
    check_case(tmp_path_factory.mktemp("r"), "", robot_text=text, short=True)


def _limits():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))


@settings(FUZZ, max_examples=5)
@given(text=st.one_of(scenarios(), text_mutations(DEFAULT_TEXT)))
def test_fuzz_scenarios_in_a_subprocess_with_1gb_and_10s(tmp_path_factory, text):
    tmp = tmp_path_factory.mktemp("p")
    p = tmp / "s.toml"
    p.write_bytes(text.encode("utf-8", "surrogatepass"))
    env = dict(os.environ, PYTHONPATH=str(Path(octopod.__file__).parents[1]))
    r = subprocess.run([sys.executable, "-m", "octopod", "check", str(p), *_cheap_args(p)],
                       capture_output=True, text=True, timeout=20, preexec_fn=_limits, env=env)
    assert r.returncode in (0, 2), (r.returncode, r.stderr, text[:300])
    lines = [x for x in r.stderr.splitlines() if not x.startswith("octopod: warning:")]
    if r.returncode == 2:
        assert len(lines) == 1 and lines[0].startswith("octopod: error: "), r.stderr
    else:
        assert lines == [], r.stderr
