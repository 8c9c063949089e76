"""Safe arithmetic expressions for model files.

Model files are data. Wherever a model file holds a formula (an initial
temperature, a prescribed boundary velocity, a layout predicate) the text is
parsed with :func:`ast.parse` into a syntax tree, every node is checked against
a whitelist, and the checked tree is converted into this module's own small
node classes, which are then *interpreted* with numpy. Nothing is ever passed
to ``eval``, ``exec`` or ``compile`` into a code object: names resolve only to
the variables and constants the caller supplies and the functions in
:data:`~fdmm.expression_parser.FUNCTIONS`, so a model file cannot reach Python objects, attributes,
modules or files.

The language
------------
* numbers: ``1``, ``2.5``, ``1e-3`` (all arithmetic is in float64), ``True``, ``False``;
* names: the variables (by default ``x``, ``y``, ``t``), ``pi``, ``e`` and the
  caller's named constants (a model file's ``[constants]`` table);
* arithmetic: ``+ - * / ** %`` and unary ``+ -``;
* comparisons ``< <= > >= == !=`` (chains such as ``0 < x < 1`` allowed) and the
  logical operators ``and``, ``or``, ``not``, all elementwise;
* the conditional ``a if cond else b``, elementwise (``numpy.where``);
* calls of the functions in :data:`~fdmm.expression_parser.FUNCTIONS`, positional arguments only.

Everything else (attribute access, subscripts, lambdas, comprehensions, keyword
arguments, strings, f-strings, ``&``/``|``, calls of other names, ...) raises
:class:`ExpressionError`, as do inputs longer than
:data:`~fdmm.expression_parser.MAX_LENGTH` characters or nested deeper than
:data:`~fdmm.expression_parser.MAX_DEPTH`. Error messages say what was refused and
at which column, and list the allowed names where a name is unknown.

Both branches of a conditional are evaluated (elementwise selection), so
floating-point warnings (division by zero, ``sqrt`` of a negative number in the
branch not taken) are silenced during evaluation; callers that need finite
values check the result.
"""

from __future__ import annotations

import math
import numbers
from typing import Callable, Iterable, Mapping

import numpy as np

from fdmm.expression_parser import FUNCTIONS, ExpressionError, parse, shorten

#: Names always defined (in addition to the caller's variables and constants).
BUILTIN_CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}


def _check_constants(constants: Mapping[str, object] | None, variables: tuple[str, ...]) -> dict[str, float]:
    out: dict[str, float] = dict(BUILTIN_CONSTANTS)
    for name, value in (constants or {}).items():
        if not isinstance(name, str) or not name.isidentifier():
            raise ExpressionError(f"constant name {name!r} is not a valid identifier")
        if name in variables:
            raise ExpressionError(f"constant {name!r} clashes with the variable of the same name")
        if name in FUNCTIONS:
            raise ExpressionError(f"constant {name!r} clashes with the function of the same name")
        # Only plain numbers: anything else (a callable, an object with __float__) is refused untouched.
        if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
            raise ExpressionError(f"constant {name!r} must be a number, got {type(value).__name__}")
        v = float(value)
        if not math.isfinite(v):
            raise ExpressionError(f"constant {name!r} must be finite, got {value!r}")
        out[name] = v
    return out


class Expression:
    """A validated arithmetic expression, evaluated elementwise with numpy.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"1600 + 0.5 * (1 - y / H)"``.
    variables : sequence of str, optional
        Names supplied at call time (default ``("x", "y", "t")``).
    constants : mapping of str to float, optional
        Named numbers bound now (e.g. a model file's ``[constants]``); ``pi`` and
        ``e`` are always defined and may be overridden here.

    Raises
    ------
    ExpressionError
        Syntax error, a construct or name off the whitelist, an over-long or
        over-deep expression, or a bad constant.

    Examples
    --------
    >>> f = Expression("where(x < 0.5, 1, 2) * sin(pi * y)")
    >>> f(x=np.array([0.0, 1.0]), y=0.5)
    array([1., 2.])
    """

    def __init__(self, text: str, variables: Iterable[str] = ("x", "y", "t"),
                 constants: Mapping[str, float] | None = None) -> None:
        if not isinstance(text, str):
            raise ExpressionError(f"an expression must be a string, got {type(text).__name__}")
        self._text = text
        self._variables = tuple(variables)
        for v in self._variables:
            if not isinstance(v, str) or not v.isidentifier() or v in FUNCTIONS:
                raise ExpressionError(f"invalid variable name {v!r}")
        self._constants = _check_constants(constants, self._variables)
        self._root, self._names_used = parse(text, (*self._variables, *self._constants))

    # ------------------------------------------------------------ properties
    @property
    def text(self) -> str:
        """The expression text as given."""
        return self._text

    @property
    def variables(self) -> tuple[str, ...]:
        """The names supplied at call time."""
        return self._variables

    @property
    def constants(self) -> dict[str, float]:
        """The bound constants, ``pi`` and ``e`` included (a copy)."""
        return dict(self._constants)

    @property
    def names_used(self) -> frozenset[str]:
        """Variable and constant names the expression refers to."""
        return self._names_used

    @property
    def variables_used(self) -> frozenset[str]:
        """The variables (not constants) the expression refers to."""
        return self._names_used & frozenset(self._variables)

    # ------------------------------------------------------------ evaluation
    def __call__(self, **arrays) -> np.ndarray:
        """Evaluate elementwise.

        Parameters
        ----------
        **arrays : array_like
            Values of the variables (broadcast together). Variables the
            expression does not use may be omitted.

        Returns
        -------
        ndarray
            Float array of the broadcast shape of the inputs and the result.

        Raises
        ------
        ExpressionError
            An unknown keyword, a used variable without a value, or a
            non-numeric input.
        """
        env: dict[str, object] = dict(self._constants)
        shapes = []
        for name, value in arrays.items():
            if name not in self._variables:
                raise ExpressionError(f"expression {shorten(self._text.strip())!r}: unknown variable {name!r}; "
                                      f"variables: {', '.join(self._variables)}", self._text)
            try:
                a = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise ExpressionError(f"expression {shorten(self._text.strip())!r}: value of {name!r} must be "
                                      f"numeric, got {type(value).__name__}", self._text) from None
            env[name] = a
            shapes.append(a.shape)
        missing = sorted(self.variables_used - set(arrays))
        if missing:
            raise ExpressionError(f"expression {shorten(self._text.strip())!r} uses {', '.join(missing)} "
                                  "but no value was given", self._text)
        try:
            shape = np.broadcast_shapes(*shapes)
        except ValueError:
            raise ExpressionError(f"expression {shorten(self._text.strip())!r}: input shapes "
                                  f"{', '.join(map(str, shapes))} do not broadcast", self._text) from None
        with np.errstate(all="ignore"):
            out = np.asarray(self._root.eval(env), dtype=float)
        return np.broadcast_to(out, np.broadcast_shapes(out.shape, shape)).copy()

    def mask(self, **arrays) -> np.ndarray:
        """Evaluate as a predicate: a boolean array, True where the value is non-zero."""
        return self(**arrays) != 0.0

    def bind(self, **values) -> Callable[..., np.ndarray]:
        """A function of the remaining variables with some variables fixed.

        Examples
        --------
        >>> f = Expression("x * t").bind(t=2.0)   # f(x, y) -> ndarray
        >>> f(np.array([1.0]), np.array([0.0]))
        array([2.])
        """
        rest = tuple(v for v in self._variables if v not in values)

        def bound(*args, **kwargs):
            if len(args) > len(rest):
                raise TypeError(f"expected at most {len(rest)} positional arguments ({', '.join(rest)})")
            kw = dict(zip(rest, args))
            kw.update(kwargs)
            kw.update(values)
            return self(**kw)

        bound.__doc__ = f"{self._text} with {values}, as a function of ({', '.join(rest)})"
        return bound

    def __repr__(self) -> str:
        return f"Expression({self._text!r})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Expression):
            return NotImplemented
        return (self._text, self._variables, self._constants) == (other._text, other._variables, other._constants)

    def __hash__(self) -> int:
        return hash((self._text, self._variables))


def parse_expression(text: str, variables: Iterable[str] = ("x", "y", "t"),
                     constants: Mapping[str, float] | None = None) -> Expression:
    """Parse and validate ``text``; shorthand for :class:`Expression` with the same arguments.

    Returns
    -------
    Expression
    """
    return Expression(text, variables, constants)
