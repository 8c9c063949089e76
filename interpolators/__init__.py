"""Registry of marker <-> grid interpolation schemes.

Built-in schemes live one per module in this package and call :func:`register`
at the bottom of their module. Third-party schemes are discovered lazily, on the
first query, from the entry-point group ``fdmm.interpolators``: each entry point
names an :class:`~interpolators.base.Interpolator` subclass, e.g. in a plugin's
``pyproject.toml``::

    [project.entry-points."fdmm.interpolators"]
    my-scheme = "my_package.my_module:MyScheme"

As with xarray's backend plugins, a duplicate name warns (the first registration
is kept), a plugin that fails to load warns and is skipped, and an unknown name
raises an error listing the valid ones.

Functions
---------
register, available, get, describe, create, clear_plugin_cache
"""

from __future__ import annotations

import importlib
import warnings
from importlib.metadata import entry_points
from typing import Any, Mapping

from fdmm.interpolators.base import Interpolator
from fdmm.interpolators.errors import InterpolatorError
from fdmm.spelling import suggestion

#: Entry-point group searched for third-party schemes.
ENTRY_POINT_GROUP = "fdmm.interpolators"

#: Modules of the built-in schemes, in the order :func:`available` lists them.
BUILTIN_MODULES: tuple[str, ...] = (
    "fdmm.interpolators.mic",
    "fdmm.interpolators.sph_gaussian",
    "fdmm.interpolators.sph_quadratic",
    "fdmm.interpolators.sph_cubic",
    "fdmm.interpolators.sph_quintic",
    "fdmm.interpolators.mls",
)


class UnknownInterpolatorError(InterpolatorError, KeyError):
    """An interpolator name that is not registered; the message lists the valid names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class InterpolatorPluginWarning(UserWarning):
    """A plugin could not be loaded, or a scheme name was registered twice."""


_registry: dict[str, type[Interpolator]] = {}
_origin: dict[str, str] = {}
_plugin_names: set[str] = set()
_builtins_loaded = False
_plugins_loaded = False


def _qualname(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def register(cls: type[Interpolator], *, origin: str | None = None) -> type[Interpolator]:
    """Register a scheme class under ``cls.name`` (usable as a class decorator).

    Parameters
    ----------
    cls : type
        An :class:`~interpolators.base.Interpolator` subclass with a non-empty ``name``.
    origin : str, optional
        Where it came from (default: its module), shown by :func:`describe`.

    Returns
    -------
    type
        ``cls`` unchanged.

    Warns
    -----
    InterpolatorPluginWarning
        If another class already holds the name; the first registration is kept.
    """
    if not (isinstance(cls, type) and issubclass(cls, Interpolator)):
        raise TypeError(f"register() needs an Interpolator subclass, got {cls!r}")
    name = getattr(cls, "name", "")
    if not isinstance(name, str) or not name:
        raise TypeError(f"interpolator class {_qualname(cls)} has no 'name'")
    old = _registry.get(name)
    if old is not None and _qualname(old) != _qualname(cls):
        warnings.warn(f"interpolator name {name!r} is registered twice: keeping {_qualname(old)} "
                      f"({_origin[name]}), ignoring {_qualname(cls)}", InterpolatorPluginWarning, stacklevel=2)
        return cls
    _registry[name] = cls  # same class again (e.g. a module reload): replace silently
    _origin[name] = origin or cls.__module__
    return cls


def _load_builtins() -> None:
    global _builtins_loaded
    if _builtins_loaded:
        return
    _builtins_loaded = True
    for module in BUILTIN_MODULES:
        importlib.import_module(module)


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        where = f"entry point {ep.name!r} = {ep.value!r}"
        dist = getattr(ep, "dist", None)
        if dist is not None:
            where += f" of {dist.name} {dist.version}"
        try:
            cls = ep.load()
        except (Exception, SystemExit) as exc:  # a broken plugin, even one calling sys.exit, is skipped
            warnings.warn(f"skipping interpolator plugin ({where}): {type(exc).__name__}: {exc}",
                          InterpolatorPluginWarning, stacklevel=3)
            continue
        if not (isinstance(cls, type) and issubclass(cls, Interpolator)):
            warnings.warn(f"skipping interpolator plugin ({where}): {cls!r} is not an Interpolator subclass",
                          InterpolatorPluginWarning, stacklevel=3)
            continue
        if not getattr(cls, "name", ""):
            warnings.warn(f"skipping interpolator plugin ({where}): class has no 'name'",
                          InterpolatorPluginWarning, stacklevel=3)
            continue
        if cls.name != ep.name:
            warnings.warn(f"interpolator plugin ({where}) is named {cls.name!r} by its class; registered as "
                          f"{cls.name!r}", InterpolatorPluginWarning, stacklevel=3)
        register(cls, origin=where)
        if _registry.get(cls.name) is cls:
            _plugin_names.add(cls.name)


def _load() -> None:
    _load_builtins()
    _load_plugins()


def clear_plugin_cache() -> None:
    """Forget plugin registrations so the next query rescans the entry points.

    Built-in schemes and classes registered by direct calls to :func:`register` stay.
    """
    global _plugins_loaded
    for name in _plugin_names:
        _registry.pop(name, None)
        _origin.pop(name, None)
    _plugin_names.clear()
    _plugins_loaded = False


def _ordered() -> list[str]:
    """Registered names: built-ins in ``BUILTIN_MODULES`` order, then the rest in registration order."""
    rank = {m: i for i, m in enumerate(BUILTIN_MODULES)}
    names = list(_registry)
    return sorted(names, key=lambda n: (rank.get(_registry[n].__module__, len(rank)), names.index(n)))


def available() -> list[str]:
    """Names of all registered schemes (built-ins first, then plugins)."""
    _load()
    return _ordered()


def get(name: str) -> type[Interpolator]:
    """The scheme class registered as ``name``.

    Raises
    ------
    UnknownInterpolatorError
        (a ``KeyError`` and ``ValueError``) listing the valid names.
    """
    _load()
    try:
        return _registry[name]
    except (KeyError, TypeError):
        raise UnknownInterpolatorError(
            f"unknown interpolator {name!r}; available: {', '.join(_ordered())}") from None


def describe() -> list[dict[str, Any]]:
    """One entry per scheme, for ``fdmm interpolators [--json]`` and the docs.

    Returns
    -------
    list of dict
        ``{"name", "description", "parameters": {name: default}, "parameter_info":
        {name: {"default", "type", "choices", "doc"}}, "origin"}``.
    """
    _load()
    return [
        {
            "name": name,
            "description": cls.description,
            "parameters": cls.Parameters.defaults(),
            "parameter_info": cls.Parameters.info(),
            "origin": _origin[name],
        }
        for name, cls in ((n, _registry[n]) for n in _ordered())
    ]


def create(name: str, params: Mapping[str, Any] | None = None) -> Interpolator:
    """Build a scheme instance from its name and a model-file section.

    Parameters
    ----------
    name : str
        Registered scheme name.
    params : mapping, optional
        Parameter values (missing ones take their defaults).

    Raises
    ------
    UnknownInterpolatorError
        Unknown ``name`` (lists the valid ones).
    interpolators.errors.ParameterError
        Unknown parameter key (lists the allowed ones) or invalid value.
    """
    return get(name).from_config(params)


def parameter_problems(name: str, params: Mapping[str, Any] | None = None) -> list[tuple[str, str]]:
    """Every problem with a scheme name and its parameters, without building the scheme.

    The model-file validation (:mod:`fdmm.config`) calls this so that registry errors are
    collected with the file's other problems.

    Parameters
    ----------
    name : str
        Scheme name.
    params : mapping, optional
        Parameter values as in a model file.

    Returns
    -------
    list of (str, str)
        ``(key, message)`` pairs; ``key`` is ``"name"`` or a parameter name, the message
        names the bad value and the allowed ones (with the nearest spelling where there is
        one). Empty when ``name`` and ``params`` are valid.
    """

    _load()
    if name not in _registry:
        return [("name", f"unknown interpolator {name!r}{suggestion(name, _ordered())} "
                         f"(available: {', '.join(_ordered())})")]
    return _registry[name].Parameters.problems(params, name)
