"""The parser of :mod:`fdmm.expressions`: the whitelist and the checked tree.

:func:`parse` turns an expression's text into a tree of this module's node classes:
:func:`ast.parse` (which builds a syntax tree and never a code object), a depth limit,
then ``_Builder`` checks every syntax node against the whitelist (the operators below,
the names given, the calls of :data:`FUNCTIONS`) and converts it. The nodes evaluate
themselves with numpy (``Node.eval``); :class:`fdmm.expressions.Expression` is the
public front.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np
import scipy.special
from fdmm.spelling import closest

#: Longest accepted expression text, in characters.
MAX_LENGTH: int = 2000
#: Deepest accepted nesting of operations (depth of the expression tree).
MAX_DEPTH: int = 64


def _heaviside(x, h0=0.5):
    return np.heaviside(x, h0)


#: The callable functions: name -> (numpy implementation, min args, max args).
FUNCTIONS: dict[str, tuple[Callable, int, int]] = {
    "sin": (np.sin, 1, 1),
    "cos": (np.cos, 1, 1),
    "tan": (np.tan, 1, 1),
    "arcsin": (np.arcsin, 1, 1),
    "arccos": (np.arccos, 1, 1),
    "arctan": (np.arctan, 1, 1),
    "arctan2": (np.arctan2, 2, 2),
    "sinh": (np.sinh, 1, 1),
    "cosh": (np.cosh, 1, 1),
    "tanh": (np.tanh, 1, 1),
    "exp": (np.exp, 1, 1),
    "log": (np.log, 1, 1),
    "log10": (np.log10, 1, 1),
    "sqrt": (np.sqrt, 1, 1),
    "abs": (np.abs, 1, 1),
    "minimum": (np.minimum, 2, 2),
    "maximum": (np.maximum, 2, 2),
    "where": (lambda c, a, b: np.where(np.asarray(c).astype(bool), a, b), 3, 3),
    "clip": (np.clip, 3, 3),
    "floor": (np.floor, 1, 1),
    "ceil": (np.ceil, 1, 1),
    "heaviside": (_heaviside, 1, 2),
    "erf": (scipy.special.erf, 1, 1),
    "erfc": (scipy.special.erfc, 1, 1),
    "hypot": (np.hypot, 2, 2),
}

#: Common spellings from other languages, mapped to a hint.
_HINTS: dict[str, str] = {
    "asin": "arcsin", "acos": "arccos", "atan": "arctan", "atan2": "arctan2", "ln": "log",
    "min": "minimum", "max": "maximum", "fabs": "abs", "pow": "the ** operator", "power": "the ** operator",
    "if": "'a if condition else b'", "ifelse": "'a if condition else b'",
}


class ExpressionError(ValueError):
    """An expression that cannot be parsed, uses something off the whitelist, or cannot be evaluated.

    Attributes
    ----------
    text : str
        The expression text.
    column : int or None
        1-based column of the refused construct, where known.
    """

    def __init__(self, message: str, text: str = "", column: int | None = None) -> None:
        super().__init__(message)
        self.text = text
        self.column = column


# ---------------------------------------------------------------------------
# The interpreter's own node classes
# ---------------------------------------------------------------------------

_BINARY: dict[type, tuple[str, Callable]] = {
    ast.Add: ("+", np.add),
    ast.Sub: ("-", np.subtract),
    ast.Mult: ("*", np.multiply),
    ast.Div: ("/", np.true_divide),
    ast.Pow: ("**", np.power),
    ast.Mod: ("%", np.mod),
}
_REFUSED_BINARY: dict[type, str] = {
    ast.FloorDiv: "'//' (floor division) is not allowed; use floor(a / b)",
    ast.MatMult: "'@' (matrix product) is not allowed",
    ast.BitAnd: "'&' is not allowed; use 'and' (elementwise)",
    ast.BitOr: "'|' is not allowed; use 'or' (elementwise)",
    ast.BitXor: "'^' is not allowed; use '**' for powers",
    ast.LShift: "'<<' is not allowed",
    ast.RShift: "'>>' is not allowed",
}
_COMPARE: dict[type, Callable] = {
    ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater, ast.GtE: np.greater_equal,
    ast.Eq: np.equal, ast.NotEq: np.not_equal,
}
_DESCRIBE: dict[type, str] = {
    ast.Attribute: "attribute access", ast.Subscript: "subscript (indexing)", ast.Lambda: "lambda",
    ast.ListComp: "list comprehension", ast.SetComp: "set comprehension", ast.DictComp: "dict comprehension",
    ast.GeneratorExp: "generator expression", ast.List: "list", ast.Tuple: "tuple", ast.Set: "set",
    ast.Dict: "dict", ast.JoinedStr: "f-string", ast.FormattedValue: "f-string", ast.Starred: "starred argument",
    ast.NamedExpr: "assignment expression ':='", ast.Await: "await", ast.Yield: "yield",
    ast.YieldFrom: "yield", ast.Slice: "slice",
}


class Node:
    __slots__ = ()

    def eval(self, env: Mapping[str, object]):  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True, slots=True)
class _Number(Node):
    value: float

    def eval(self, env):
        return self.value


@dataclass(frozen=True, slots=True)
class _Name(Node):
    name: str

    def eval(self, env):
        return env[self.name]


@dataclass(frozen=True, slots=True)
class _Binary(Node):
    func: Callable
    left: Node
    right: Node

    def eval(self, env):
        return self.func(np.asarray(self.left.eval(env), dtype=float), np.asarray(self.right.eval(env), dtype=float))


@dataclass(frozen=True, slots=True)
class _Negate(Node):
    operand: Node

    def eval(self, env):
        return np.negative(np.asarray(self.operand.eval(env), dtype=float))


@dataclass(frozen=True, slots=True)
class _Not(Node):
    operand: Node

    def eval(self, env):
        return np.logical_not(self.operand.eval(env))


@dataclass(frozen=True, slots=True)
class _Logical(Node):
    func: Callable  # np.logical_and or np.logical_or
    operands: tuple[Node, ...]

    def eval(self, env):
        out = self.operands[0].eval(env)
        for op in self.operands[1:]:
            out = self.func(out, op.eval(env))
        return out


@dataclass(frozen=True, slots=True)
class _Compare(Node):
    first: Node
    funcs: tuple[Callable, ...]
    rest: tuple[Node, ...]

    def eval(self, env):
        # A comparison with an undefined (NaN) operand is undefined too, not False: a predicate
        # such as ``sqrt(x - 1) > 0`` must not silently read "outside" where it has no value.
        left = np.asarray(self.first.eval(env), dtype=float)
        undefined = np.isnan(left)
        out = None
        for func, node in zip(self.funcs, self.rest):
            right = np.asarray(node.eval(env), dtype=float)
            undefined = undefined | np.isnan(right)
            term = func(left, right)
            out = term if out is None else np.logical_and(out, term)
            left = right
        return np.where(undefined, np.nan, out) if np.any(undefined) else out


@dataclass(frozen=True, slots=True)
class _Conditional(Node):
    test: Node
    body: Node
    orelse: Node

    def eval(self, env):
        cond = np.asarray(self.test.eval(env)).astype(bool)
        return np.where(cond, self.body.eval(env), self.orelse.eval(env))


@dataclass(frozen=True, slots=True)
class _Call(Node):
    func: Callable
    args: tuple[Node, ...]

    def eval(self, env):
        return self.func(*(a.eval(env) for a in self.args))


# ---------------------------------------------------------------------------
# Validation: ast -> own nodes
# ---------------------------------------------------------------------------

def shorten(text: str, limit: int = 80) -> str:
    """``text``, cut to ``limit`` characters with ``...`` (for error messages)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _Builder:
    """Checks a parsed tree against the whitelist and converts it to interpreter nodes."""

    def __init__(self, text: str, names: Iterable[str], offset: int) -> None:
        self.text = text
        self.names = tuple(names)
        self.offset = offset  # characters stripped from the front of ``text``
        self.used: set[str] = set()

    def fail(self, node: ast.AST | None, what: str, extra: str = "", column: int | None = None) -> ExpressionError:
        """An :class:`ExpressionError` ``expression '...', column N: what; extra``."""
        line = getattr(node, "lineno", 1) if node is not None else 1
        col = column
        if col is None and node is not None and getattr(node, "col_offset", None) is not None:
            col = self.char_column(line, node.col_offset) + 1
        where = ""
        if col is not None:
            where = f", column {col + self.offset}" if line == 1 else f", line {line}, column {col}"
        msg = f"expression {shorten(self.text.strip())!r}{where}: {what}"
        if extra:
            msg += f"; {extra}"
        return ExpressionError(msg, self.text, None if col is None else (col + self.offset if line == 1 else col))

    def char_column(self, line: int, byte_offset: int) -> int:
        """The ast's UTF-8 byte offset on ``line`` as a character offset."""
        lines = self.text.strip().splitlines() or [""]
        raw = lines[min(line, len(lines)) - 1].encode("utf-8")
        return len(raw[:byte_offset].decode("utf-8", errors="ignore"))

    def operator_column(self, node: ast.BinOp) -> int | None:
        """1-based column of a binary operator (the ast records operand positions only)."""
        left, right = node.left, node.right
        if getattr(left, "end_lineno", None) != getattr(right, "lineno", None) or left.end_lineno != node.lineno:
            return None
        lines = self.text.strip().splitlines()
        start = self.char_column(node.lineno, left.end_col_offset)
        between = lines[node.lineno - 1][start:self.char_column(node.lineno, right.col_offset)]
        k = len(between) - len(between.lstrip(" \t()"))
        return start + k + 1

    def segment(self, node: ast.AST) -> str:
        seg = ast.get_source_segment(self.text.strip(), node)
        return shorten(seg, 40) if seg else ""

    # -- the conversion ---------------------------------------------------
    def build(self, node: ast.AST) -> Node:
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                return _Number(np.bool_(v))
            if isinstance(v, (int, float)):
                try:
                    return _Number(np.float64(float(v)))
                except OverflowError:
                    raise self.fail(node, f"number {self.segment(node)} is too large") from None
            kind = "string" if isinstance(v, (str, bytes)) else "complex number" if isinstance(v, complex) \
                else repr(v)
            raise self.fail(node, f"{kind} {self.segment(node)} is not allowed",
                            "expressions compute numbers only")
        if isinstance(node, ast.Name):
            if node.id in self.names:
                self.used.add(node.id)
                return _Name(node.id)
            if node.id in FUNCTIONS:
                raise self.fail(node, f"function {node.id!r} used without calling it",
                                f"write {node.id}(...)")
            mean, extra = self._suggest(node.id, self.names, "names")
            raise self.fail(node, f"unknown name {node.id!r}{mean}", extra)
        if isinstance(node, ast.BinOp):
            op = type(node.op)
            if op in _REFUSED_BINARY:
                raise self.fail(node, _REFUSED_BINARY[op], column=self.operator_column(node))
            if op not in _BINARY:  # pragma: no cover - all binary operators are listed
                raise self.fail(node, f"operator {op.__name__} is not allowed")
            return _Binary(_BINARY[op][1], self.build(node.left), self.build(node.right))
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.UAdd):
                return self.build(node.operand)
            if isinstance(node.op, ast.USub):
                return _Negate(self.build(node.operand))
            if isinstance(node.op, ast.Not):
                return _Not(self.build(node.operand))
            raise self.fail(node, "'~' is not allowed; use 'not' (elementwise)")
        if isinstance(node, ast.BoolOp):
            func = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
            return _Logical(func, tuple(self.build(v) for v in node.values))
        if isinstance(node, ast.Compare):
            funcs = []
            for op in node.ops:
                if type(op) not in _COMPARE:
                    name = {ast.Is: "is", ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in"}.get(type(op), "?")
                    raise self.fail(node, f"comparison {name!r} is not allowed",
                                    "allowed: <, <=, >, >=, ==, !=")
                funcs.append(_COMPARE[type(op)])
            return _Compare(self.build(node.left), tuple(funcs), tuple(self.build(c) for c in node.comparators))
        if isinstance(node, ast.IfExp):
            return _Conditional(self.build(node.test), self.build(node.body), self.build(node.orelse))
        if isinstance(node, ast.Call):
            return self.build_call(node)
        what = _DESCRIBE.get(type(node), f"{type(node).__name__} syntax")
        seg = self.segment(node)
        raise self.fail(node, f"{what} {seg!r} is not allowed" if seg else f"{what} is not allowed",
                        "expressions may use numbers, names, arithmetic, comparisons, and/or/not, "
                        "'a if c else b' and calls of the allowed functions")

    def build_call(self, node: ast.Call) -> Node:
        if not isinstance(node.func, ast.Name):
            what = _DESCRIBE.get(type(node.func), "expression")
            raise self.fail(node.func, f"call of {what} {self.segment(node.func)!r} is not allowed",
                            f"only these functions can be called: {', '.join(FUNCTIONS)}")
        name = node.func.id
        if name not in FUNCTIONS:
            if name in self.names:
                raise self.fail(node, f"{name!r} is a variable or constant, not a function")
            mean, extra = self._suggest(name, FUNCTIONS, "functions")
            raise self.fail(node, f"unknown function {name!r}{mean}", extra)
        if node.keywords:
            kw = node.keywords[0]
            label = f"'{kw.arg}='" if kw.arg else "'**'"
            raise self.fail(kw if hasattr(kw, "col_offset") else node,
                            f"keyword argument {label} in call of {name!r} is not allowed",
                            "pass arguments by position")
        for a in node.args:
            if isinstance(a, ast.Starred):
                raise self.fail(a, f"starred argument in call of {name!r} is not allowed")
        func, lo, hi = FUNCTIONS[name]
        n = len(node.args)
        if not lo <= n <= hi:
            want = str(lo) if lo == hi else f"{lo} or {hi}"
            raise self.fail(node, f"function {name!r} takes {want} argument{'s' if hi > 1 else ''}, got {n}")
        return _Call(func, tuple(self.build(a) for a in node.args))

    @staticmethod
    def _suggest(name: str, allowed: Iterable[str], label: str) -> tuple[str, str]:
        """``(" (did you mean 'x'?)", "allowed names: ...")`` for an unknown ``name``."""
        allowed = list(allowed)
        hint = _HINTS.get(name)
        if hint:
            mean = f" (use {hint})" if hint.startswith(("the ", "'")) else f" (did you mean {hint!r}?)"
        else:
            close = closest(name, allowed)
            mean = f" (did you mean {close!r}?)" if close else ""
        extra = f"allowed {label}: {', '.join(allowed)}"
        if label == "names":
            extra += f"; allowed functions: {', '.join(FUNCTIONS)}"
        return mean, extra


def _tree_depth(tree: ast.AST) -> int:
    """Depth of the expression tree, walked iteratively (no recursion on hostile input)."""
    deepest = 0
    stack = [(tree, 1)]
    while stack:
        node, d = stack.pop()
        if d > deepest:
            deepest = d
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.expr_context, ast.operator, ast.unaryop, ast.boolop, ast.cmpop)):
                continue
            stack.append((child, d + 1))
    return deepest


def parse(text: str, names: Iterable[str]) -> tuple[Node, frozenset[str]]:
    """Parse ``text``, check it against the whitelist and convert it to interpreter nodes.

    Parameters
    ----------
    text : str
        The expression text (leading and trailing blanks allowed).
    names : iterable of str
        The names it may use besides the functions: variables and constants.

    Returns
    -------
    root : Node
        The tree to evaluate (``root.eval(env)`` with ``env`` mapping every name to a value).
    used : frozenset of str
        The names of ``names`` the expression refers to.

    Raises
    ------
    ExpressionError
        Too long, empty, a syntax error, nested too deeply, or off the whitelist; the
        message names the column.
    """
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression is too long: {len(text)} characters (limit {MAX_LENGTH})", text)
    stripped = text.strip()
    if not stripped:
        raise ExpressionError("expression is empty", text)
    offset = len(text) - len(text.lstrip())
    try:
        tree = ast.parse(stripped, mode="eval")  # parse only: builds a tree, no code object
    except SyntaxError as exc:
        line = exc.lineno or 1
        col = max(1, min(exc.offset or 1, len(stripped.splitlines()[line - 1]) + 1 if stripped else 1))
        reason = exc.msg or "invalid syntax"
        if "nested" in reason or "too complex" in reason:
            raise ExpressionError(f"expression {shorten(stripped)!r} is nested too deeply ({reason})",
                                  text, None) from None
        where = f"column {col + offset}" if line == 1 else f"line {line}, column {col}"
        hint = ""
        if "\n" in stripped and not stripped.startswith("("):
            hint = "; a multi-line expression must be wrapped in parentheses"
        raise ExpressionError(f"expression {shorten(stripped)!r}, {where}: {reason}{hint}",
                              text, col + offset if line == 1 else col) from None
    except (RecursionError, MemoryError, ValueError) as exc:
        raise ExpressionError(f"expression {shorten(stripped)!r} cannot be parsed: "
                              f"{exc or type(exc).__name__}", text) from None
    depth = _tree_depth(tree.body)
    if depth > MAX_DEPTH:
        raise ExpressionError(f"expression {shorten(stripped)!r} is nested too deeply "
                              f"(depth {depth}, limit {MAX_DEPTH})", text)
    builder = _Builder(text, names, offset)
    root = builder.build(tree.body)
    return root, frozenset(builder.used)
