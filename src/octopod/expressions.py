"""Scenario expressions, parsed with a whitelist (``interfaces.md``, "Scenario file").

A scenario file is untrusted input.  An expression string is parsed by :mod:`ast` into a syntax
tree, and every node is checked against a whitelist -- numbers, ``+ - * / **``, parentheses, the
variables of the field, the constants ``pi, e`` and the functions ``sin cos tan asin acos atan
atan2 sinh cosh tanh exp log sqrt abs`` -- before anything is evaluated; nothing else is accepted
(no attribute access, no other names or calls, no subscripts, lambdas, comprehensions, strings).
The checked tree is translated node by node into a SymPy expression, which gives exact derivatives,
and compiled with ``lambdify`` into a NumPy function that also accepts :class:`~octopod.jet.Jet` s.
The user's text itself is never passed to ``eval`` or ``exec``.

An expression that is only a variable or a whole number (``"z"``, ``"gamma"``, ``"0"``, ``"-2"``:
every expression of the default scenario) needs no computer algebra: it is made without SymPy,
whose import is ≈ 0.35 s of every run's start (issue 12), with the values, derivatives and
``sym`` that SymPy gives it (``tests/test_expressions.py`` compares the two).
"""

from __future__ import annotations

import ast
import functools
import math

import numpy as np

from .errors import ExpressionError
from .jet import Jet
from .limits import MAX_EXPONENT, MAX_EXPR_DEPTH, MAX_EXPR_NODES

__all__ = ["Expression", "parse_expression", "FUNCTIONS", "CONSTANTS", "MAX_LENGTH"]

MAX_LENGTH = 2000


class _SympyOnDemand:
    """SymPy, imported on first use (≈ 0.2 s): importing octopod, ``octopod --help`` and
    ``octopod init`` do not pay for it; the first parsed expression does."""

    def __getattr__(self, name):
        import sympy
        globals()["sp"] = sympy
        return getattr(sympy, name)


sp = _SympyOnDemand()
#: name: (SymPy function, argument count)
FUNCTIONS = {
    "sin": ("sin", 1), "cos": ("cos", 1), "tan": ("tan", 1), "asin": ("asin", 1),
    "acos": ("acos", 1), "atan": ("atan", 1), "atan2": ("atan2", 2), "sinh": ("sinh", 1),
    "cosh": ("cosh", 1), "tanh": ("tanh", 1), "exp": ("exp", 1), "log": ("log", 1),
    "sqrt": ("sqrt", 1), "abs": ("Abs", 1),
}
#: name: SymPy constant
CONSTANTS = {"pi": "pi", "e": "E"}
_BINOPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b}
_SYMBOL_CACHE = {}


def _numpy_printer():
    """NumPy's printer with the settings ``lambdify`` gives it for ``modules="numpy"``, but the
    functions named by their module (numpy.sin), the only name in the namespace."""
    from sympy.printing.numpy import NumPyPrinter
    return NumPyPrinter({"fully_qualified_modules": True, "inline": True,
                         "allow_unknown_functions": True})


def _symbol(name):
    if name not in _SYMBOL_CACHE:
        _SYMBOL_CACHE[name] = sp.Symbol(name, real=True)
    return _SYMBOL_CACHE[name]


class Expression:
    """A checked expression of some variables, with exact derivatives.

    ``expr(*args)`` evaluates on arrays or jets (broadcast to the arguments' shape);
    ``expr.diff(var)`` is the derivative, itself an :class:`Expression`.
    """

    def __init__(self, field: str, text: str, sym, variables: tuple, simple=None):
        self.field, self.text, self.variables = field, text, variables
        self._sym, self._simple = sym, simple
        self._diff = {}
        if simple is not None:
            # a lone variable or a whole number (:func:`_simple`): the function lambdify makes
            # of it (``return gamma``; a number is evaluated as its float, like the constant
            # below), without SymPy
            kind, value = simple
            if kind == "var":
                i = variables.index(value)
                self._fn, self.constant = (lambda *args: args[i]), None
            else:
                self._fn, self.constant = None, float(value)
            return
        # NumPy's printer, with only the module itself in the namespace: modules="numpy" would
        # run ``from numpy import *``, which imports NumPy's lazily loaded submodules (f2py,
        # testing...: 0.12 s of every run's start, measured; issue 12); the code printed is the
        # same functions (numpy.sin for sin), so the values are the same
        # (the printer writes Abs as abs: NumPy's, as ``from numpy import *`` made it)
        self._fn = sp.lambdify([_symbol(v) for v in variables], sym,
                               modules=[{"numpy": np, "abs": np.abs}], printer=_numpy_printer())
        #: the value of an expression without variables (a float), else None: evaluated as
        #: np.full, without calling the lambdified function (issue 12)
        #: (the lambdified function's own value, so the same float as before to the last bit)
        self.constant = (float(np.asarray(self._fn(*[0.0] * len(variables)), float))
                         if not sym.free_symbols else None)

    def __call__(self, *args):
        shapes = [(a.v if isinstance(a, Jet) else a) for a in args]
        shape = (np.shape(shapes[0]) if len(shapes) == 1
                 else np.broadcast_shapes(*(np.shape(a) for a in shapes)))
        jets = any(isinstance(a, Jet) for a in args)
        if self.constant is not None:
            out = np.full(shape, self.constant)
            return Jet(out) if jets else out
        out = self._fn(*args)
        if isinstance(out, Jet):
            return out if out.shape == shape else Jet(*(np.broadcast_to(a, shape).copy()
                                                       for a in (out.v, out.d, out.dd)))
        if jets:
            return Jet(np.broadcast_to(np.asarray(out, float), shape).copy())
        if (isinstance(out, np.ndarray) and out.dtype == float and out.shape == shape
                and not any(out is a for a in args)):
            return out          # a new array of the arguments' shape: no broadcast, no copy
        return np.broadcast_to(np.asarray(out, float), shape).copy()

    def value_at(self, *args):
        """Like calling the expression, but a constant expression gives a float instead of an
        array of the arguments' shape (for arithmetic that broadcasts; issue 12)."""
        if self.constant is not None:
            return self.constant
        return self(*args)

    @property
    def sym(self):
        """The SymPy expression (made on first use for a variable or a whole number)."""
        if self._sym is None:
            kind, value = self._simple
            self._sym = _symbol(value) if kind == "var" else sp.Integer(value)
        return self._sym

    def depends_on(self, var: str) -> bool:
        """Whether ``var`` appears in the expression (after SymPy's simplification)."""
        if self._simple is not None:
            return self._simple == ("var", var)
        return var in {v.name for v in self.sym.free_symbols}

    def diff(self, var: str) -> "Expression":
        if var not in self._diff:
            if self._simple is not None:        # d gamma / d gamma = 1, else 0
                self._diff[var] = Expression(self.field, self.text, None, self.variables,
                                             simple=("num", int(self.depends_on(var))))
            else:
                self._diff[var] = Expression(self.field, self.text,
                                             sp.diff(self.sym, _symbol(var)), self.variables)
        return self._diff[var]

    def __repr__(self):
        return f"Expression({self.field}={self.text!r})"


def _token(node, text):
    seg = ast.get_source_segment(text, node)
    return seg if seg is not None else type(node).__name__


def _reject(field, text, node, what, file=None):
    tok = _token(node, text) if isinstance(node, ast.AST) else str(node)
    return ExpressionError(f"{what}: '{tok}' in {text!r} (allowed: numbers, + - * / **, "
                           "parentheses, the field's variables, pi, e and the functions "
                           f"{', '.join(FUNCTIONS)})", file=file, key=field, value=None)


def _check_size(tree, field, file):
    """Bound the syntax tree's depth and size before anything recursive sees it (limits.py)."""
    nodes, stack = 0, [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        nodes += 1
        if depth > MAX_EXPR_DEPTH or nodes > MAX_EXPR_NODES:
            what = (f"nested deeper than {MAX_EXPR_DEPTH} levels" if depth > MAX_EXPR_DEPTH
                    else f"more than {MAX_EXPR_NODES} terms and operators")
            raise ExpressionError(f"expression is {what}; write it more simply", file=file,
                                  key=field)
        stack += [(c, depth + 1) for c in ast.iter_child_nodes(node)
                  if not isinstance(c, (ast.operator, ast.unaryop, ast.expr_context))]


def _simple(node, variables):
    """("var", name) for a lone variable, ("num", k) for a whole number |k| <= 10**6 with an
    optional sign -- the expressions SymPy would make a Symbol or an Integer of, exactly --,
    else None (everything else is built by SymPy)."""
    sign = 1
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        sign = -1 if isinstance(node.op, ast.USub) else 1
        node = node.operand
        if isinstance(node, ast.Name):
            return None                     # -gamma: SymPy's (a product)
    if isinstance(node, ast.Name) and node.id in variables:
        return ("var", node.id)
    if isinstance(node, ast.Constant) and type(node.value) is int and abs(node.value) <= 10**6:
        return ("num", sign * node.value)
    return None


def _number(fn, args, field, text, node, file):
    """A constant sub-expression evaluated now, as one finite real float (so that huge integer
    products, overflows and poles are errors here, not in NumPy later)."""
    try:
        val = fn(*args)
        val = complex(sp.N(val, 17)) if val.is_finite is not False else math.inf
    except (OverflowError, ZeroDivisionError, TypeError, ValueError, RecursionError):
        val = math.inf
    if abs(val.imag) > 0 if isinstance(val, complex) else False:
        raise _reject(field, text, node, "value is not real (not a finite real)", file)
    val = val.real if isinstance(val, complex) else val
    if not math.isfinite(val):
        raise _reject(field, text, node, "value of numbers is not a finite real float", file)
    exact = fn(*args)
    if exact.is_Rational and max(abs(exact.p), exact.q) > 10**15:
        return sp.Float(val)            # keep huge integers and fractions out of SymPy
    return exact


def parse_expression(text, field: str, variables: tuple, file=None) -> Expression:
    """Parse ``text`` (the value of scenario key ``field``) as arithmetic in ``variables``.

    Raises :class:`~octopod.errors.ExpressionError` naming the field and the offending token.
    The same expression parsed again (a scenario is loaded, then its geometry built) is the
    same checked :class:`Expression`: SymPy and ``lambdify`` run once per text.
    """
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}",
                              file=file, key=field, value=text)
    return _parse_cached(type(text), text, field, tuple(variables), file)


@functools.lru_cache(maxsize=256)
def _parse_cached(_kind, text, field: str, variables: tuple, file) -> Expression:
    text = str(text)
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters", file=file,
                              key=field)
    if not text.strip():
        raise ExpressionError("empty expression", file=file, key=field)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ExpressionError(f"not an arithmetic expression ({e.msg}): {text!r}", file=file,
                              key=field) from None
    except (ValueError, RecursionError, MemoryError) as e:
        raise ExpressionError(f"not an arithmetic expression ({type(e).__name__}): "
                              f"{text[:60]!r}", file=file, key=field) from None
    text = text.strip()
    _check_size(tree, field, file)
    simple = _simple(tree.body, variables)
    if simple is not None:
        return Expression(field, text, None, tuple(variables), simple=simple)

    def build(node):
        if isinstance(node, ast.Expression):
            return build(node.body)
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise _reject(field, text, node, "only numbers are allowed as constants", file)
            if isinstance(v, float) and not math.isfinite(v):
                raise _reject(field, text, node, "number is not finite", file)
            if isinstance(v, int) and abs(v) <= 10**6:
                return sp.Integer(v)
            try:
                return sp.Float(float(v))
            except OverflowError:
                raise _reject(field, text, node, "number is out of the range of a float",
                              file) from None
        if isinstance(node, ast.Name):
            if node.id in variables:
                return _symbol(node.id)
            if node.id in CONSTANTS:
                return getattr(sp, CONSTANTS[node.id])
            if node.id in FUNCTIONS:
                raise _reject(field, text, node, "function used without a call", file)
            raise _reject(field, text, node,
                          f"unknown name (variables here: {', '.join(variables)})", file)
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            a, b = build(node.left), build(node.right)
            if isinstance(node.op, ast.Pow) and not a.free_symbols and not b.free_symbols:
                try:
                    val = float(a) ** float(b)
                except (OverflowError, ZeroDivisionError, TypeError):
                    val = math.inf
                if isinstance(val, complex) or not math.isfinite(val):
                    raise _reject(field, text, node, "power of numbers is not a finite real", file)
                return sp.Float(val)
            if isinstance(node.op, ast.Pow) and not b.free_symbols and abs(float(b)) > MAX_EXPONENT:
                raise _reject(field, text, node, f"exponent larger than {MAX_EXPONENT} in "
                              "magnitude", file)
            if not a.free_symbols and not b.free_symbols:
                return _number(_BINOPS[type(node.op)], (a, b), field, text, node, file)
            return _BINOPS[type(node.op)](a, b)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
            a = build(node.operand)
            return -a if isinstance(node.op, ast.USub) else a
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                raise _reject(field, text, node.func, "call of something that is not an allowed "
                              "function", file)
            fname, nargs = FUNCTIONS[node.func.id]
            fn = getattr(sp, fname)
            if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
                raise _reject(field, text, node, "only plain positional arguments are allowed",
                              file)
            if len(node.args) != nargs:
                raise _reject(field, text, node, f"{node.func.id} takes {nargs} argument(s)", file)
            args = [build(a) for a in node.args]
            if not any(a.free_symbols for a in args):
                return _number(fn, args, field, text, node, file)
            return fn(*args)
        kind = {ast.Attribute: "attribute access", ast.Subscript: "subscript",
                ast.Lambda: "lambda", ast.ListComp: "comprehension",
                ast.GeneratorExp: "comprehension", ast.SetComp: "comprehension",
                ast.DictComp: "comprehension", ast.Compare: "comparison",
                ast.BoolOp: "boolean operator", ast.IfExp: "conditional",
                ast.NamedExpr: "assignment", ast.JoinedStr: "string"}.get(type(node))
        if kind is None and isinstance(node, (ast.BinOp, ast.UnaryOp)):
            kind = f"operator {type(node.op).__name__}"
        raise _reject(field, text, node, f"not allowed ({kind or type(node).__name__})", file)

    sym = build(tree)
    if sym.has(sp.I):
        raise ExpressionError(f"expression is not real: {text!r}", file=file, key=field)
    if sym.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ExpressionError(f"expression is not finite: {text!r}", file=file, key=field)
    return Expression(field, text, sym, tuple(variables))
