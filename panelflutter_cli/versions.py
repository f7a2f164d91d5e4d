"""Versions of Python and of the numerical packages a result depends on (recorded in artifacts)."""
from __future__ import annotations

import functools
import importlib.metadata
import platform

#: Distribution names whose versions are recorded, in this order (``panelflutter_cli`` is added last).
DISTRIBUTIONS = ("numpy", "scipy", "numba", "llvmlite", "h5py", "control", "pydantic")


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    from panelflutter_cli import __version__

    out = [("python", platform.python_version())]
    for dist in DISTRIBUTIONS:
        try:
            out.append((dist, importlib.metadata.version(dist)))
        except importlib.metadata.PackageNotFoundError:
            out.append((dist, "not installed"))
    out.append(("panelflutter_cli", __version__))
    return tuple(out)


def package_versions() -> dict[str, str]:
    """Versions of the software that produced a result.

    Read from the installed distributions' metadata (no package is imported), once per process.

    Returns
    -------
    dict of str -> str
        Keys ``python, numpy, scipy, numba, llvmlite, h5py, control, pydantic, panelflutter_cli``;
        values are version strings (``"not installed"`` for a missing distribution). A fresh dict
        on every call: the caller may modify it.
    """
    return dict(_versions())
