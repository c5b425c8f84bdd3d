"""Scenario expressions are untrusted: a whitelist parser, never eval (interfaces.md)."""

from __future__ import annotations

import builtins

import numpy as np
import pytest

from octopod.errors import ExpressionError
from octopod.expressions import parse_expression
from octopod.jet import Jet

XYZ = ("x", "y", "z")


def hostile(marker):
    m = str(marker)
    return [
        (f"__import__('os').system('touch {m}')", "__import__"),
        (f"open('{m}', 'w').write('x')", "open"),
        (f"exec(\"open('{m}', 'w')\")", "exec"),
        ("eval('1+1')", "eval"),
        ("x.__class__", "x.__class__"),
        ("().__class__.__bases__[0].__subclasses__()", "__subclasses__"),
        ("lambda: 0", "lambda"),
        ("[i for i in range(10)]", "for"),
        ("{'a': 1}", "Dict"),
        ("'abc'", "'abc'"),
        ("x if x else y", "if"),
        ("x and y", "and"),
        ("x < 1", "<"),
        ("globals()", "globals"),
        ("sin(x, y)", "takes 1 argument"),
        ("sin(x=1)", "positional"),
        ("9**9**9**9", "not a finite real"),
        ("x @ y", "MatMult"),
        ("x // 2", "FloorDiv"),
        ("x % 2", "Mod"),
        ("numpy.sin(x)", "numpy.sin"),
        ("(x := 1)", "assignment"),
        ("f'{x}'", "string"),
        ("x; import os", "not an arithmetic expression"),
        ("sin", "without a call"),
        ("", "empty"),
        ("1e400", "not finite"),
        ("gamma", "unknown name"),
        ("sin(*x)", "positional"),
        ("True", "only numbers"),
        ("x[0]", "subscript"),
        ("(1).real", "attribute"),
        ("sqrt(-1) ** 0.5 + 'a'", "not a finite real"),
        ("sqrt(-1)", "not real"),
        ("x + log(-2)", "not real"),
    ]


def test_hostile_expressions_are_rejected_and_execute_nothing(tmp_path, monkeypatch):
    marker = tmp_path / "MARK"
    calls = []
    real_import = builtins.__import__

    def spy(name, *a, **k):
        if name in ("os", "subprocess"):
            calls.append(name)
        return real_import(name, *a, **k)

    cases = hostile(marker)
    parse_expression("2*x", "surface.f", XYZ)   # SymPy is imported on first use: not under the spy
    monkeypatch.setattr(builtins, "__import__", spy)
    # the spy sees an import of os: the final check below can fail
    __import__("os")
    assert calls == ["os"]
    calls.clear()
    for text, token in cases:
        with pytest.raises(ExpressionError) as e:
            parse_expression(text, "surface.f", XYZ, file="s.toml")
        msg = str(e.value)
        assert "s.toml" in msg and "key 'surface.f'" in msg, msg
        assert token in msg, (text, msg)
    monkeypatch.setattr(builtins, "__import__", real_import)
    assert not marker.exists()
    assert calls == []


def test_non_string_expression_is_rejected():
    with pytest.raises(ExpressionError, match="expected an expression string"):
        parse_expression(["x"], "path.x", ("gamma",))
    with pytest.raises(ExpressionError, match="longer than"):
        parse_expression("x+" * 2000 + "x", "surface.f", XYZ)


def test_allowed_arithmetic_evaluates_with_exact_derivatives():
    text = "0.1*sin(2*x) + cos(y)**2 - z + atan2(y, 1 + x**2) + sqrt(4 + x) + exp(-x) * log(2 + y)" \
           " + abs(y - 3) + tanh(x) + sinh(0.1*x) + cosh(0.1*y) + tan(0.1*x) + asin(0.1*x)" \
           " + acos(0.1*y) + atan(x) + pi + e"
    f = parse_expression(text, "surface.f", XYZ)
    x, y, z = 0.3, -0.4, 0.2
    np.testing.assert_allclose(f(x, y, z), (
        0.1 * np.sin(2 * x) + np.cos(y) ** 2 - z + np.arctan2(y, 1 + x ** 2) + np.sqrt(4 + x)
        + np.exp(-x) * np.log(2 + y) + abs(y - 3) + np.tanh(x) + np.sinh(0.1 * x)
        + np.cosh(0.1 * y) + np.tan(0.1 * x) + np.arcsin(0.1 * x) + np.arccos(0.1 * y)
        + np.arctan(x) + np.pi + np.e), rtol=1e-14)
    # derivative from SymPy vs central difference
    h = 1e-6
    for v, dv in (("x", (h, 0, 0)), ("y", (0, h, 0)), ("z", (0, 0, h))):
        fd = (f(x + dv[0], y + dv[1], z + dv[2]) - f(x - dv[0], y - dv[1], z - dv[2])) / (2 * h)
        assert f.diff(v)(x, y, z) == pytest.approx(fd, rel=1e-8, abs=1e-9)
    # jets pass through the compiled function: d/dt f(x0 + t, y, z) = f_x
    jx = Jet(np.array([x]), np.array([1.0]), np.array([0.0]))
    out = f(jx, y, z)
    assert out.d[0] == pytest.approx(f.diff("x")(x, y, z), rel=1e-12)
    assert out.dd[0] == pytest.approx(f.diff("x").diff("x")(x, y, z), rel=1e-10)
    # constants broadcast to the argument shape
    c = parse_expression("0", "path.y", ("gamma",))
    assert c(np.zeros(5)).shape == (5,)
    assert c(Jet(np.zeros(5))).d.shape == (5,)


def test_compiled_expressions_equal_sympys_numpy_lambdify_and_load_no_numpy_submodules():
    """The expressions are compiled with NumPy's printer and only ``numpy`` in their namespace
    (not ``modules="numpy"``, whose ``from numpy import *`` imports f2py, testing...): the same
    values as SymPy's own NumPy lambdify, on arrays and on jets, every whitelisted function."""
    import subprocess
    import sys

    import sympy
    text = ("sin(x)**2 + cos(y) + tan(x/3) + asin(x/4) + acos(x/5) + atan(y) + atan2(y, x) "
            "+ sinh(x) + cosh(y) + tanh(x) + exp(-x) + log(x + 2) + sqrt(x) + abs(y - 1) "
            "+ pi*e + x**y")
    ex = parse_expression(text, "path.x", ("x", "y"))
    ref = sympy.lambdify([sympy.Symbol("x", real=True), sympy.Symbol("y", real=True)], ex.sym,
                         modules="numpy")
    x = np.linspace(0.1, 2.0, 9)
    y = np.linspace(-1.0, 3.0, 9)
    assert np.array_equal(ex(x, y), ref(x, y))
    jx, jy = Jet(x, np.ones_like(x), np.zeros_like(x)), Jet(y, 2 * np.ones_like(y), y)
    a, b = ex(jx, jy), ref(jx, jy)
    for u, v in zip((a.v, a.d, a.dd), (b.v, b.d, b.dd)):
        assert np.array_equal(u, v)
    dx = ex.diff("x")
    assert np.array_equal(dx(x, y), sympy.lambdify(
        [sympy.Symbol("x", real=True), sympy.Symbol("y", real=True)], dx.sym, modules="numpy")(x, y))
    # parsing an expression does not import NumPy's lazily loaded submodules
    code = ("import sys; from octopod.expressions import parse_expression; "
            "parse_expression('sin(gamma) + 2*gamma', 'path.x', ('gamma',))(1.0); "
            "print(int(any(m in sys.modules for m in ('numpy.f2py', 'numpy.testing'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "0"


def test_a_derivative_of_a_derivative_of_abs_is_made_as_before():
    """The printer has lambdify's own settings (unknown functions allowed): the second
    derivative of abs (a DiracDelta) is made, as with modules="numpy", and the first evaluates
    (review)."""
    ex = parse_expression("abs(x - 1) + x", "path.x", ("x",))
    d1 = ex.diff("x")
    d2 = d1.diff("x")                                    # made, not an error
    assert "DiracDelta" in str(d2.sym)
    assert np.array_equal(d1(np.array([0.0, 2.0])), [0.0, 2.0])


@pytest.mark.parametrize("text", ["gamma", "z", "0", "-2", "+7", "1000000", "-0"])
def test_a_variable_or_a_whole_number_is_made_without_sympy_as_sympy_makes_it(text):
    """A lone variable or a whole number (every expression of the default scenario) is made
    without SymPy (issue 12: its import is ≈ 0.35 s of a run's start): the same values on
    arrays and jets, the same derivatives, constant, ``sym`` and dependence as the expression
    SymPy builds of it."""
    import sympy

    from octopod.expressions import Expression
    variables = ("x", "y", "z", "gamma")
    fast = parse_expression(text, "surface.f", variables)
    assert fast._simple is not None
    sym = sympy.sympify(text, locals={v: sympy.Symbol(v, real=True) for v in variables})
    ref = Expression("surface.f", text, sym, variables)
    args = [np.linspace(-1.0, 2.0, 7) * (k + 1) for k in range(4)]
    jets = [Jet(a, np.full(7, k + 1.0), a ** 2) for k, a in enumerate(args)]
    for f, g in [(fast, ref), (fast.diff("z"), ref.diff("z")), (fast.diff("gamma"),
                 ref.diff("gamma")), (fast.diff("z").diff("x"), ref.diff("z").diff("x"))]:
        assert f.constant == g.constant
        assert f.sym == g.sym
        assert np.array_equal(f(*args), g(*args))
        assert f(*args) is not args[0]                     # a new array, as SymPy's
        a, b = f(*jets), g(*jets)
        for u, v in zip((a.v, a.d, a.dd), (b.v, b.d, b.dd)):
            assert np.array_equal(u, v)
        assert np.array_equal(f.value_at(*args), g.value_at(*args))
        assert all(f.depends_on(v) == g.depends_on(v) for v in variables)


def test_the_default_scenario_is_loaded_without_importing_sympy():
    """Its expressions ("z", "gamma", "0") need no computer algebra (issue 12); an expression
    that does still imports SymPy."""
    import subprocess
    import sys
    code = ("import sys; from octopod.scenario import load_scenario, robot_for; "
            "from octopod.pipeline import make_plan; sc = load_scenario(None); "
            "make_plan(sc, robot_for(sc)); a = 'sympy' in sys.modules; "
            "from octopod.expressions import parse_expression; "
            "parse_expression('2*gamma', 'path.x', ('gamma',)); "
            "print(int(a), int('sympy' in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["0", "1"]
