"""The layout rules of docs/architecture.md, checked on the source.

* The core (everything under ``fdmm/`` and ``interpolators/`` except the composition
  layer: the CLI, the runner and the run snapshots) imports neither ``fdmm.verification``
  nor plotting.
* No module above :data:`MAX_MODULE_LINES` lines and no function above
  :data:`MAX_FUNCTION_LINES` lines, except those named in the "Size exceptions" list of
  docs/architecture.md (kernels and assembly loops).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
#: Modules that compose the core with verification and presentation.
COMPOSITION = {"fdmm/cli.py", "fdmm/runner.py", "fdmm/plotting.py", "fdmm/render_process.py"}
SOURCE_DIRS = ("fdmm", "interpolators", "verification", "benchmarks", "tests")


def _sources(*dirs: str) -> list[Path]:
    return sorted(p for d in dirs for p in (ROOT / d).rglob("*.py") if "__pycache__" not in p.parts)


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def _exceptions() -> set[str]:
    """``path`` or ``path:function`` entries of the "Size exceptions" section of docs/architecture.md."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = text.split("## Size exceptions", 1)[1].split("\n## ", 1)[0]
    return set(re.findall(r"^- `([^`]+)`", section, flags=re.M))


def test_core_imports_neither_verification_nor_plotting():
    offenders = []
    for path in _sources("fdmm", "interpolators"):
        rel = path.relative_to(ROOT).as_posix()
        if rel in COMPOSITION:
            continue
        bad = {n for n in _imports(path)
               if n.startswith(("fdmm.verification", "fdmm.plotting", "matplotlib"))}
        if bad:
            offenders.append(f"{rel}: {', '.join(sorted(bad))}")
    assert not offenders, "core modules import verification or plotting:\n" + "\n".join(offenders)


def test_module_and_function_sizes():
    allowed = _exceptions()
    problems = []
    for path in _sources(*SOURCE_DIRS):
        rel = path.relative_to(ROOT).as_posix()
        text = path.read_text()
        n = len(text.splitlines())
        if n > MAX_MODULE_LINES and rel not in allowed:
            problems.append(f"{rel}: {n} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES and f"{rel}:{node.name}" not in allowed:
                    problems.append(f"{rel}:{node.name}: {length} lines")
    assert not problems, ("over the size limits and not among docs/architecture.md's size exceptions:\n"
                          + "\n".join(problems))


def test_size_exceptions_exist():
    # an exception that no longer exists (or no longer needs to be one) is removed from the list
    stale = []
    for entry in _exceptions():
        rel, _, func = entry.partition(":")
        path = ROOT / rel
        if not path.is_file():
            stale.append(f"{entry}: no such file")
            continue
        text = path.read_text()
        if not func:
            if len(text.splitlines()) <= MAX_MODULE_LINES:
                stale.append(f"{entry}: within the limit")
            continue
        lengths = [n.end_lineno - n.lineno + 1 for n in ast.walk(ast.parse(text))
                   if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.name == func]
        if not lengths:
            stale.append(f"{entry}: no such function")
        elif max(lengths) <= MAX_FUNCTION_LINES:
            stale.append(f"{entry}: within the limit")
    assert not stale, "stale size exceptions in docs/architecture.md:\n" + "\n".join(stale)
