"""The distribution installs one import name, ``fdmm``, with every sub-package listed.

``pyproject.toml`` maps the top-level folders ``interpolators/`` and ``verification/`` to
``fdmm.interpolators`` and ``fdmm.verification`` (``[tool.setuptools.package-dir]``), so its
package list is explicit: a new sub-package missing from it would be absent from a
wheel although an editable install finds it.
"""

from __future__ import annotations

import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _packages_on_disk(dirs: dict[str, str]) -> set[str]:
    found = set()
    for pkg, folder in dirs.items():
        base = ROOT / folder
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base)
            if "__pycache__" in rel.parts:
                continue
            found.add(".".join((pkg, *rel.parts)) if rel.parts else pkg)
    return found


def test_only_fdmm_is_installed_and_every_package_is_listed():
    st = _pyproject()["tool"]["setuptools"]
    dirs = st["package-dir"]
    assert {name.split(".")[0] for name in st["packages"]} == {"fdmm"}
    assert set(dirs) == {"fdmm", "fdmm.interpolators", "fdmm.verification"}
    on_disk = _packages_on_disk(dirs)
    assert on_disk == set(st["packages"]), (
        f"pyproject.toml [tool.setuptools] packages is out of date: missing {sorted(on_disk - set(st['packages']))}, "
        f"extra {sorted(set(st['packages']) - on_disk)}")


def test_subpackages_import_under_fdmm():
    interp = importlib.import_module("fdmm.interpolators")
    verif = importlib.import_module("fdmm.verification")
    assert Path(interp.__file__).parent == ROOT / "interpolators"
    assert Path(verif.__file__).parent == ROOT / "verification"
    assert "mic" in interp.available()


def test_no_generic_top_level_names(tmp_path):
    # Outside the checkout (a user's working directory), only ``fdmm`` is importable.
    code = ("import importlib.util as u, sys; "
            "sys.exit(0 if all(u.find_spec(n) is None for n in ('interpolators', 'verification')) "
            "and u.find_spec('fdmm.interpolators') and u.find_spec('fdmm.verification') else 1)")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr or "a generic top-level name is installed beside fdmm"
