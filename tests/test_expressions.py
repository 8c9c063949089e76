"""The safe expression language of model files (fdmm.expressions)."""

import ast
import builtins

import numpy as np
import pytest
import scipy.special

from fdmm.expression_parser import MAX_DEPTH, MAX_LENGTH
from fdmm.expressions import FUNCTIONS, Expression, ExpressionError, parse_expression

X = np.linspace(-1.0, 2.0, 7)
Y = np.linspace(0.5, 3.0, 7)
T = 1.5

# (expression, the same formula in numpy)
ALLOWED = [
    ("x + y * 2 - 3 / y", lambda x, y, t: x + y * 2 - 3 / y),
    ("x ** 2 % 0.7", lambda x, y, t: x ** 2 % 0.7),
    ("-x + +y", lambda x, y, t: -x + y),
    ("sin(pi * x) * cos(y) + tan(0.1 * x)", lambda x, y, t: np.sin(np.pi * x) * np.cos(y) + np.tan(0.1 * x)),
    ("arcsin(x / 3) + arccos(x / 3) + arctan(x) + arctan2(y, x)",
     lambda x, y, t: np.arcsin(x / 3) + np.arccos(x / 3) + np.arctan(x) + np.arctan2(y, x)),
    ("sinh(x) + cosh(x) + tanh(x)", lambda x, y, t: np.sinh(x) + np.cosh(x) + np.tanh(x)),
    ("exp(-x) + log(y) + log10(y) + sqrt(y)", lambda x, y, t: np.exp(-x) + np.log(y) + np.log10(y) + np.sqrt(y)),
    ("abs(x) + minimum(x, y) + maximum(x, 0) + hypot(x, y)",
     lambda x, y, t: np.abs(x) + np.minimum(x, y) + np.maximum(x, 0) + np.hypot(x, y)),
    ("clip(x, 0, 1) + floor(y) + ceil(y)", lambda x, y, t: np.clip(x, 0, 1) + np.floor(y) + np.ceil(y)),
    ("heaviside(x) + heaviside(x, 1)", lambda x, y, t: np.heaviside(x, 0.5) + np.heaviside(x, 1.0)),
    ("erf(x) * erfc(y)", lambda x, y, t: scipy.special.erf(x) * scipy.special.erfc(y)),
    ("where(x > 0, y, -y)", lambda x, y, t: np.where(x > 0, y, -y)),
    ("1 if x < 0.5 else 2 * y", lambda x, y, t: np.where(x < 0.5, 1.0, 2 * y)),
    ("0 < x <= 1", lambda x, y, t: ((0 < x) & (x <= 1)).astype(float)),
    ("x > 0 and y < 2 or not x != 2", lambda x, y, t: (((x > 0) & (y < 2)) | ~(x != 2)).astype(float)),
    ("(x >= 0.5) == (y > 1)", lambda x, y, t: ((x >= 0.5) == (y > 1)).astype(float)),
    ("(sin)(x)", lambda x, y, t: np.sin(x)),
    ("1600 + 0.5 * t * e", lambda x, y, t: 1600 + 0.5 * t * np.e + 0 * x),
    ("2.5e3", lambda x, y, t: np.full_like(x, 2500.0)),
]


@pytest.mark.parametrize("text, reference", ALLOWED, ids=[a for a, _ in ALLOWED])
def test_allowed_expressions_match_numpy(text, reference):
    with np.errstate(all="ignore"):
        expected = reference(X, Y, T)
    got = Expression(text)(x=X, y=Y, t=T)
    assert got.dtype == np.float64 and got.shape == X.shape
    np.testing.assert_allclose(got, expected, rtol=1e-14, atol=0)


def test_constants_broadcasting_and_metadata():
    f = parse_expression("T0 + dT * y / H", constants={"T0": 273.0, "dT": 1000, "H": 2.0})
    xx, yy = np.meshgrid(np.arange(3.0), np.arange(4.0))
    np.testing.assert_allclose(f(x=xx, y=yy), 273.0 + 500.0 * yy)
    assert f.names_used == {"T0", "dT", "y", "H"}
    assert f.variables_used == {"y"} and f.text == "T0 + dT * y / H"
    # the result has the broadcast shape of all inputs, also for a constant expression
    assert Expression("3")(x=np.zeros((2, 5))).shape == (2, 5)
    assert Expression("x + y")(x=np.zeros((3, 1)), y=np.zeros(4)).shape == (3, 4)
    assert Expression("1 + 1")().shape == ()
    # a bound function of (x, y), as boundary conditions need
    g = Expression("x * t").bind(t=2.0)
    np.testing.assert_allclose(g(np.array([1.0, 2.0]), np.array([0.0, 0.0])), [2.0, 4.0])
    assert Expression("x > 0.5").mask(x=np.array([0.0, 1.0])).tolist() == [False, True]


def test_call_errors():
    f = Expression("x + t")
    with pytest.raises(ExpressionError, match="uses t but no value"):
        f(x=1.0)
    with pytest.raises(ExpressionError, match="unknown variable 'z'"):
        f(x=1.0, t=1.0, z=2.0)
    with pytest.raises(ExpressionError, match="do not broadcast"):
        f(x=np.zeros(3), t=np.zeros(4))


# (text, pieces of the message). Every refused input names what was refused and where.
REFUSED = [
    ("x.__class__", ["attribute access", "'x.__class__'", "column 1"]),
    ("__import__('os').system('x')", ["call of attribute access", "is not allowed", "column 1"]),
    ("__import__('os')", ["unknown function '__import__'", "allowed functions: sin, cos"]),
    ("open('/etc/passwd')", ["unknown function 'open'", "allowed functions:"]),
    ("eval('1 + 1')", ["unknown function 'eval'"]),
    ("exec('x = 1')", ["unknown function 'exec'"]),
    ("lambda: 1", ["lambda", "not allowed", "column 1"]),
    ("x[0]", ["subscript", "not allowed"]),
    ("[i for i in x]", ["list comprehension", "not allowed"]),
    ("sum(i for i in x)", ["unknown function 'sum'"]),
    ("z + 1", ["unknown name 'z'", "column 1", "allowed names: x, y, t, pi, e"]),
    ("2 * yy", ["unknown name 'yy' (did you mean 'y'?)", "column 5"]),
    ("sinn(x)", ["unknown function 'sinn' (did you mean 'sin'?)", "allowed functions: sin, cos, tan"]),
    ("asin(x)", ["did you mean 'arcsin'?"]),
    ("sin(x=1)", ["keyword argument 'x='", "column 5", "pass arguments by position"]),
    ("clip(x, *y)", ["starred argument"]),
    ("sin(x, y)", ["'sin' takes 1 argument, got 2"]),
    ("f'{x}'", ["f-string"]),
    ("'text'", ["string 'text' is not allowed"]),
    ("1j * x", ["complex number"]),
    ("x & y", ["'&' is not allowed", "use 'and'", "column 3"]),
    ("x | y", ["'|' is not allowed", "use 'or'"]),
    ("x ^ 2", ["use '**' for powers"]),
    ("~x", ["'~' is not allowed"]),
    ("x // 2", ["'//'"]),
    ("x is None", ["comparison 'is'"]),
    ("x in y", ["comparison 'in'"]),
    ("(y := 2)", ["assignment expression"]),
    ("(1, 2)", ["tuple"]),
    ("{'a': 1}", ["dict"]),
    ("sin", ["function 'sin' used without calling it"]),
    ("x(2)", ["'x' is a variable or constant, not a function"]),
    ("x.real(1)", ["call of attribute access"]),
    ("x +", ["invalid syntax"]),
    ("", ["empty"]),
    ("x" * (MAX_LENGTH + 1), [f"too long: {MAX_LENGTH + 1} characters (limit {MAX_LENGTH})"]),
    ("-" * 1000 + "x", ["nested too deeply", f"limit {MAX_DEPTH}"]),
    ("(" * 300 + "x" + ")" * 300, ["nested too deeply"]),
]


@pytest.mark.parametrize("text, pieces", REFUSED, ids=[t[:30] or "empty" for t, _ in REFUSED])
def test_refused_inputs_say_what_and_where(text, pieces):
    with pytest.raises(ExpressionError) as info:
        Expression(text)
    msg = str(info.value)
    for piece in pieces:
        assert piece in msg, f"{piece!r} not in {msg!r}"


def test_bad_constants_are_refused_and_never_touched():
    calls = []

    def side_effect(*args, **kwargs):
        calls.append(args)
        return 0.0

    class Sneaky:
        def __float__(self):
            calls.append("float")
            return 1.0

    for constants in ({"f": side_effect}, {"s": Sneaky()}, {"b": True}, {"n": float("nan")}, {"sin": 1.0},
                      {"x": 1.0}, {"1a": 2.0}):
        with pytest.raises(ExpressionError):
            Expression("x", constants=constants)
    for text in ("f(1)", "f.__call__(1)", "f", "s + 1"):
        with pytest.raises(ExpressionError):
            Expression(text, constants={"c": 1.0})
    assert calls == []


def test_no_code_is_ever_compiled_or_executed(monkeypatch):
    """Only ast.parse (compile with PyCF_ONLY_AST) runs; eval/exec/code-object compile never do."""
    real_compile = builtins.compile
    used = []

    def guarded_compile(source, filename, mode, flags=0, *args, **kwargs):
        if not flags & ast.PyCF_ONLY_AST:
            used.append(("compile", source))
            raise AssertionError("compile to a code object")
        return real_compile(source, filename, mode, flags, *args, **kwargs)

    def forbidden(name):
        def f(*args, **kwargs):
            used.append((name, args))
            raise AssertionError(name)
        return f

    monkeypatch.setattr(builtins, "compile", guarded_compile)
    monkeypatch.setattr(builtins, "eval", forbidden("eval"))
    monkeypatch.setattr(builtins, "exec", forbidden("exec"))
    for text, _ in ALLOWED:
        Expression(text)(x=X, y=Y, t=T)
    for text, _ in REFUSED:
        try:
            Expression(text)
        except ExpressionError:
            pass
    assert used == []


def test_function_table_is_the_documented_whitelist():
    assert set(FUNCTIONS) == {"sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh",
                              "exp", "log", "log10", "sqrt", "abs", "minimum", "maximum", "where", "clip", "floor",
                              "ceil", "heaviside", "erf", "erfc", "hypot"}


def test_overflow_and_invalid_values_are_quiet_floats():
    with np.errstate(all="raise"):  # evaluation silences its own warnings
        v = Expression("10 ** 1000 + sqrt(x) + 1 / x")(x=np.array([-1.0, 0.0]))
    assert np.isinf(v[1]) and np.isnan(v[0])
    assert Expression("sqrt(x) if x > 0 else 0")(x=np.array([-4.0, 4.0])).tolist() == [0.0, 2.0]


def test_comparison_with_an_undefined_operand_is_undefined():
    # NaN > 100 is False in floating point; a predicate with no value somewhere must say so (NaN), not "outside"
    e = Expression("sqrt(x - 1) > 0")
    v = e(x=np.array([0.0, 2.0]))
    assert np.isnan(v[0]) and v[1] == 1.0
    assert Expression("x < 1")(x=np.array([0.0, 2.0])).tolist() == [1.0, 0.0]  # defined: unchanged
