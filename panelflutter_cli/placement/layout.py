"""Cell selection by a score map: best cells, best rectangles, their ties, grouping over yaw.

Cells and patches are numbered ``c = i + nx * j`` (i along x from the leading edge at yaw 0,
j along y); a map ``values`` of shape (nx * ny,) is shown as ``values.reshape(ny, nx)``. The maps
are the NFCG / NKFEG norms of :mod:`panelflutter_cli.placement.norms`.

Ties (:data:`TIE_RTOL`). On a mirror-symmetric panel (the isotropic square at yaw 0 and 90 deg
about its centre line, at 45 deg about its diagonal) mirror-image cells and rectangles have equal
scores in exact arithmetic, but computed scores differ by round-off, so a plain argmax picks one or
the other depending on the machine. Scores that agree within ``TIE_RTOL`` relative are therefore
ties, broken by a fixed rule:

* cells (:func:`best_cells`): repeatedly, among the remaining cells whose value lies within
  ``TIE_RTOL * max|values|`` of the largest remaining value, the **lowest cell index** is taken;
* rectangles (:func:`best_rectangle`): among all rectangles whose summed value lies within
  ``TIE_RTOL * |best|`` of the best sum, the **lowest corner** is taken: lowest ``j0``, then lowest
  ``i0``, then the narrowest (lowest ``w``).

:func:`group` works on the chosen rectangles (sets of integer cells) and compares ratios of cell
counts with ``cover``; it has no scores and no ties of its own, so equal rectangles give equal groups.

Grouping over a yaw range (:func:`group`), deterministic:

1. The yaws are visited range ends first, then by repeated bisection of the range
   (0, 90, 45, then 15/30/60/75 in the order of their distance to the visited ones), so the
   patches come from the extreme flow directions and interior yaws only add what those miss.
2. At each yaw, each role's rectangle (actuator, then sensor) is compared with the patches
   chosen so far: if at least ``cover`` (default 0.5) of its cells lie in existing patches,
   it is *covered* (recorded, no new patch); otherwise a new patch is made from its cells not
   yet used by another patch (a cell carries one electrode), named ``<yaw>LE`` for an
   actuator rectangle and ``<yaw>TE`` for a sensor rectangle (the NFCG optimum lies at the
   flow's leading edge, the NKFEG optimum at its trailing edge).
3. Self-sensing (charge sensors): every patch of a configuration actuates and senses.
   Otherwise (displacement sensors) only actuator rectangles are grouped.
"""
from __future__ import annotations

import numpy as np

#: Relative tolerance below which two scores of one map are a tie (cells: relative to the map's
#: largest value; rectangles: relative to the best rectangle sum). Chosen from a measurement on the
#: paper cases (isotropic square and composite rectangle, 10 x 10 and the 6 x 6 quick mesh, yaw
#: 0..90 deg): under modal matrices perturbed by 1e-13 relative and 1 or 2 BLAS threads, scores move
#: by at most 1.1e-11 and mirror-image cells differ by at most 1.1e-12, while the smallest gap
#: between two genuinely different scores (any two cells or rectangles of one map) is 1.9e-7. The
#: tolerance sits ~90x above the former and ~190x below the latter.
TIE_RTOL = 1e-9


def _check_rtol(rtol: float) -> float:
    rtol = float(rtol)
    if not 0.0 <= rtol < 1.0:
        raise ValueError(f"`rtol` must lie in [0, 1), got {rtol}.")
    return rtol


def _finite_map(values, size=None) -> np.ndarray:
    v = np.asarray(values, float).ravel()
    if size is not None and v.size != size:
        raise ValueError(f"`values` must have {size} entries (nx * ny), got {v.size}.")
    if not np.all(np.isfinite(v)):
        raise ValueError("`values` must be finite.")
    return v


def best_cells(values, n: int, rtol: float = TIE_RTOL) -> tuple[int, ...]:
    """Indices of the ``n`` largest values, largest first; ties go to the lowest index.

    Parameters
    ----------
    values : array_like, shape (n_cells,)
        Cell map (cell ``i + nx j``).
    n : int
        Number of cells, ``1 <= n <= n_cells``.
    rtol : float
        Tie tolerance relative to ``max|values|`` (default :data:`TIE_RTOL`).

    Returns
    -------
    tuple of int
        At each step, among the remaining cells within ``rtol * max|values|`` of the largest
        remaining value, the lowest index (module docstring).
    """
    v = _finite_map(values)
    if not 1 <= n <= v.size:
        raise ValueError(f"`n` must lie in [1, {v.size}], got {n}.")
    tol = _check_rtol(rtol) * float(np.abs(v).max())
    left = np.ones(v.size, bool)
    out = []
    for _ in range(n):
        top = v[left].max()
        c = int(np.flatnonzero(left & (v >= top - tol))[0])
        out.append(c)
        left[c] = False
    return tuple(out)


def rectangles(nx: int, ny: int, n: int) -> list[tuple[int, int]]:
    """Shapes ``(w, h)`` (cells along x, along y) with ``w h = n`` that fit the mesh."""
    return [(w, n // w) for w in range(1, n + 1) if n % w == 0 and w <= nx and n // w <= ny]


def rect_cells(i0: int, j0: int, w: int, h: int, nx: int) -> tuple[int, ...]:
    """Cells ``i + nx j`` of the rectangle ``i0 <= i < i0 + w``, ``j0 <= j < j0 + h``, sorted."""
    return tuple(sorted(i + nx * j for j in range(j0, j0 + h) for i in range(i0, i0 + w)))


def rectangle_sums(values, nx: int, ny: int, n: int) -> list[tuple[int, int, np.ndarray]]:
    """Summed value of every rectangle of ``n`` cells, per shape.

    Parameters
    ----------
    values : array_like, shape (nx * ny,)
        Map, cell ``i + nx j``.
    nx, ny, n : int

    Returns
    -------
    list of (w, h, sums)
        For each shape of :func:`rectangles`, ``sums[j0, i0]`` (shape ``(ny - h + 1, nx - w + 1)``)
        is the sum over the rectangle with lower corner ``(i0, j0)``, summed window by window (no
        summed-area table, whose differences would carry round-off of the whole map's sum).
    """
    v = _finite_map(values, nx * ny).reshape(ny, nx)
    win = np.lib.stride_tricks.sliding_window_view
    return [(w, h, win(v, (h, w)).sum(axis=(-2, -1))) for w, h in rectangles(nx, ny, n)]


def best_rectangle_candidates(values, nx: int, ny: int, n: int,
                              rtol: float = TIE_RTOL) -> list[tuple[int, int, int, int]]:
    """Rectangles of ``n`` cells whose sum ties with the best one, in the tie-break order.

    Parameters
    ----------
    values : array_like, shape (nx * ny,)
        Map, cell ``i + nx j``.
    nx, ny, n : int
    rtol : float
        Tie tolerance relative to the best sum (default :data:`TIE_RTOL`).

    Returns
    -------
    list of (i0, j0, w, h)
        Every rectangle whose sum lies within ``rtol * |best|`` of the best sum, sorted by
        ``(j0, i0, w)``; the first is :func:`best_rectangle`.
    """
    sums = rectangle_sums(values, nx, ny, n)
    if not sums:
        raise ValueError(f"no rectangle of {n} cells fits a {nx} x {ny} mesh.")
    best = max(float(t.max()) for _, _, t in sums)
    tol = _check_rtol(rtol) * abs(best)
    cands = [(int(i0), int(j0), w, h) for w, h, t in sums for j0, i0 in np.argwhere(t >= best - tol)]
    return sorted(cands, key=lambda r: (r[1], r[0], r[2]))


def best_rectangle(values, nx: int, ny: int, n: int, rtol: float = TIE_RTOL) -> tuple[int, ...]:
    """Rectangle of ``n`` cells maximising the summed value; ties go to the lowest corner.

    Every factorisation ``w x h = n`` that fits the ``nx x ny`` mesh and every position is tried.
    Sums within ``rtol * |best|`` of the best are ties, resolved by lowest ``j0``, then lowest
    ``i0``, then lowest ``w`` (:func:`best_rectangle_candidates`, module docstring). The
    parameters are those of :func:`best_rectangle_candidates`.

    Returns
    -------
    tuple of int
        Sorted cells of the rectangle.
    """
    return rect_cells(*best_rectangle_candidates(values, nx, ny, n, rtol)[0], nx)


def visit_order(yaws) -> list[float]:
    """Yaws ordered range ends first, then farthest from the visited ones (ties: smaller yaw)."""
    ys = sorted({float(y) for y in yaws})
    if len(ys) <= 2:
        return ys
    order = [ys[0], ys[-1]]
    rest = ys[1:-1]
    while rest:
        dist = [min(abs(y - o) for o in order) for y in rest]
        k = int(np.argmax(dist))  # first maximum = smallest yaw among ties
        order.append(rest.pop(k))
    return order


def _label(yaw: float) -> str:
    return f"{yaw:g}"


def group(configs_by_yaw: dict, cover: float = 0.5) -> dict:
    """Group the optimal rectangles of several yaws into one configuration (module docstring).

    Parameters
    ----------
    configs_by_yaw : dict
        ``yaw [deg] -> {"actuator": cells, "sensor": cells or None}``.
    cover : float
        Fraction of a rectangle's cells that existing patches must hold for it to count as
        covered (0 < cover <= 1).

    Returns
    -------
    dict
        ``{"patches": [{"name", "cells"}], "actuators": [names], "sensors": [names] or None,
        "log": [{"yaw_deg", "role", "covered_fraction", "action", "patch"}]}``; sensors are the
        patches themselves when any sensor rectangle is given (self-sensing), else None.
    """
    if not 0 < cover <= 1:
        raise ValueError("`cover` must lie in (0, 1].")
    by = {float(k): v for k, v in configs_by_yaw.items()}
    patches: list[dict] = []
    used: set[int] = set()
    log = []
    self_sensing = any(v.get("sensor") for v in by.values())
    for yaw in visit_order(by):
        for role, tag in (("actuator", "LE"), ("sensor", "TE")):
            cells = by[yaw].get(role)
            if not cells:
                continue
            cells = set(int(c) for c in cells)
            frac = len(cells & used) / len(cells)
            if frac >= cover:
                log.append({"yaw_deg": yaw, "role": role, "covered_fraction": frac, "action": "covered",
                            "patch": None})
                continue
            name = _label(yaw) + tag
            new = sorted(cells - used)
            patches.append({"name": name, "cells": new})
            used |= set(new)
            log.append({"yaw_deg": yaw, "role": role, "covered_fraction": frac, "action": "new patch",
                        "patch": name})
    names = [p["name"] for p in patches]
    return {"patches": patches, "actuators": names, "sensors": list(names) if self_sensing else None,
            "log": log}
