"""fdmm: geodynamic modelling with the hybrid finite-difference / meshless-marker method.

The package map is ``docs/architecture.md``; the sub-packages ``fdmm.interpolators``
(marker <-> grid schemes) and ``fdmm.verification`` (benchmarks, FE cross-checks, the
report) install from the repository's top-level folders of the same names.
"""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("fdmm")
except _metadata.PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "unknown"
