"""Memory budget of a modal build: an estimate made from the mesh and the modes before allocating.

The build holds dense matrices over the free DOF (the condensation ``K_bm K_m^-1 K_mb``, the
condensed stiffness and mass, the eigen-solver's copies), so its peak grows with the square of
the node count ``N = (nx + 1)(ny + 1)``. The constants are a conservative fit of peak resident
memory measured for the isotropic square with 16 modes on 4x4 .. 48x48 meshes (86, 127, 272, 648
and 1578 MB at nx = 4, 12, 24, 36, 48; the estimate lies above each of them).
"""
from __future__ import annotations

import math
import os

from panelflutter_cli.errors import CaseError

#: Environment variable with the budget in GB (default: half of the physical memory).
ENV_VAR = "FLUTTER_MEMORY_BUDGET_GB"
_BASE_BYTES = 100e6            # interpreter, numpy, scipy, numba
_PER_NODE_BYTES = 0.16e6       # sparse FE matrices, element tables
_DENSE_COPIES = 30.0           # dense (N x N) float64 arrays alive at the peak


def estimate_build_bytes(nx: int, ny: int, n_modes: int) -> float:
    """Estimated peak memory [bytes] of building the modal model of an ``nx`` x ``ny`` mesh."""
    N = (nx + 1.0) * (ny + 1.0)
    return _BASE_BYTES + _PER_NODE_BYTES * N + _DENSE_COPIES * 8.0 * N * N + 4 * 8.0 * float(n_modes) ** 4


def budget_bytes() -> float:
    """The memory budget [bytes]: ``$FLUTTER_MEMORY_BUDGET_GB``, else half of the physical memory."""
    raw = os.environ.get(ENV_VAR)
    if raw:
        try:
            gb = float(raw)
        except ValueError:
            gb = float("nan")
        if not math.isfinite(gb) or gb <= 0:
            raise CaseError(f"{ENV_VAR}={raw!r}: allowed: a positive number of GB")
        return gb * 1e9
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8e9


def check_build_budget(nx: int, ny: int, n_modes: int) -> float:
    """Refuse (exit 2) a build whose estimated peak exceeds the budget; returns the estimate [bytes]."""
    need, have = estimate_build_bytes(nx, ny, n_modes), budget_bytes()
    if need > have:
        side = nx
        while side > 2 and estimate_build_bytes(side, side, n_modes) > have:
            side -= 1
        raise CaseError(f"mesh.nx, mesh.ny: a {nx} x {ny} mesh needs about {need / 1e9:.1f} GB to build the "
                        f"modal model, over the budget of {have / 1e9:.1f} GB (set {ENV_VAR} to change it); "
                        f"allowed within it: square meshes up to about {side} x {side}")
    return need
