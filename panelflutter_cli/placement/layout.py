"""Actuator and sensor placement by NFCG / NKFEG (paper section III.B, IV.C).

Conventions
-----------
* Cells and patches are numbered ``c = i + nx * j`` (i along x from the leading edge at
  yaw 0, j along y); a map ``values`` of shape (nx * ny,) is shown as ``values.reshape(ny, nx)``.
* Gains are those of :func:`panelflutter_cli.control.closedloop.design_gains` with **every** patch
  an actuator and a charge sensor (paper: 100 patches, K is 100 x 32, K_e is 32 x 100), in the
  omega-scaled design coordinates ``x_s = [Omega q, q']`` of
  :mod:`panelflutter_cli.control.statespace` (both blocks in m/s, so displacement and velocity
  feedback weigh alike in the norms).
* ``NFCG_i = ||row i of K_s||_2`` [V s/m], ``NKFEG_i = ||column i of K_e,s||_2`` [m/(s C)].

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

import json
from dataclasses import dataclass

import numpy as np

from panelflutter_cli.control.closedloop import design_gains
from panelflutter_cli.errors import CaseError, NumericalError
from panelflutter_cli.control.riccati import measurement_noise

#: Largest accepted condition number of R_e before the Kalman design is refused.
RE_COND_MAX = 1e12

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


@dataclass(frozen=True)
class YawPlacement:
    """Norm maps and chosen cells at one yaw angle.

    Attributes
    ----------
    yaw_deg : float
    nfcg, nkfeg : ndarray, shape (n_patch,)
        Actuator / sensor gain norms (scaled design coordinates, see module docstring).
    actuator_cells, sensor_cells : tuple of int
        The ``n`` best cells by NFCG / NKFEG, best first (ties within :data:`TIE_RTOL`: lowest
        cell index first).
    actuator_rect, sensor_rect : tuple of int
        Best rectangle of ``n`` cells by NFCG / NKFEG, sorted (ties within :data:`TIE_RTOL`:
        lowest corner ``(j0, i0)``, then lowest width).
    lqr_residual, kalman_residual : float
    """

    yaw_deg: float
    nfcg: np.ndarray
    nkfeg: np.ndarray
    actuator_cells: tuple
    sensor_cells: tuple
    actuator_rect: tuple
    sensor_rect: tuple
    lqr_residual: float
    kalman_residual: float


def check_re(model, re_mode: str = "diag") -> None:
    """Refuse a singular or badly conditioned ``R_e`` of the all-patch charge sensors.

    Raises
    ------
    CaseError
        Naming ``placement.re_mode`` and the alternatives when ``cond(R_e) > RE_COND_MAX``
        or a patch sees no mode.
    """
    Cq = np.asarray(model.Cq, float)
    C = np.hstack([Cq, np.zeros_like(Cq)])
    try:
        Re = measurement_noise(C, re_mode)
    except ValueError as exc:
        raise CaseError(f"placement.re_mode={re_mode!r}: {exc}") from None
    cond = float(np.linalg.cond(Re))
    if not np.isfinite(cond) or cond > RE_COND_MAX:
        p, N = C.shape
        raise CaseError(
            f"placement.re_mode={re_mode!r}: R_e = C C^T of {p} charge sensors is singular or badly "
            f"conditioned (cond {cond:.2e} > {RE_COND_MAX:.0e}; rank <= {N} states < {p} sensors); "
            "use placement.re_mode 'diag' (diag(C C^T), default) or 'reg' (C C^T + eps I)")


def gain_norms(model, lam: float, yaw_deg: float, ca: float, r: float = 1.0,
               re_mode: str = "diag") -> tuple[np.ndarray, np.ndarray]:
    """NFCG and NKFEG of every patch at one design point.

    Parameters
    ----------
    model : ModalModel
        With one patch per cell (``Bv`` (n, n_patch), ``Cq`` (n_patch, n)).
    lam, yaw_deg, ca : float
        Design lambda, flow yaw [deg], aerodynamic damping coefficient.
    r : float
        LQR control weight ``R = r I``.
    re_mode : {"diag", "reg", "full"}
        ``R_e`` from ``C C^T`` (see `panelflutter_cli.control.riccati.measurement_noise`).

    Returns
    -------
    nfcg : ndarray, shape (n_patch,)
        ``||K_s[i, :]||_2`` [V s/m].
    nkfeg : ndarray, shape (n_patch,)
        ``||K_e,s[:, i]||_2``.

    Raises
    ------
    CaseError
        Singular / badly conditioned ``R_e``.
    NumericalError
        A Riccati equation without an accurate stabilising solution.
    """
    check_re(model, re_mode)
    d = design_gains(model, lam, yaw_deg, ca, actuators=None, sensors="charge", r=r, re_mode=re_mode)
    return np.linalg.norm(d.K, axis=1), np.linalg.norm(d.Ke, axis=0)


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
    ``i0``, then lowest ``w`` (:func:`best_rectangle_candidates`, module docstring).

    Parameters
    ----------
    values : array_like, shape (nx * ny,)
        Map, cell ``i + nx j``.
    nx, ny, n : int
    rtol : float
        Tie tolerance relative to the best sum (default :data:`TIE_RTOL`).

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


def single_yaw_configuration(yp: YawPlacement, self_sensing: bool) -> dict:
    """The optimal configuration of one yaw: LE actuator rectangle (+ TE sensor rectangle)."""
    return group({yp.yaw_deg: {"actuator": yp.actuator_rect,
                               "sensor": yp.sensor_rect if self_sensing else None}}, cover=1.0)


def placement_case(case):
    """The case with ``piezo.patches: all-cells`` (one patch per cell) and no patch selections."""
    if case.piezo.patches == "all-cells" and case.control.actuators is None and case.sensors.patches is None:
        return case
    return case.model_copy(update={
        "piezo": case.piezo.model_copy(update={"patches": "all-cells"}),
        "control": case.control.model_copy(update={"actuators": None}),
        "sensors": case.sensors.model_copy(update={"patches": None})})


def place_yaw(model, case, yaw_deg: float) -> YawPlacement:
    """Norm maps, best cells and best rectangles at one yaw (case ``placement`` section)."""
    p = case.placement
    nx, ny = case.mesh.nx, case.mesh.ny
    n_patch = model.Bv.shape[1]
    if n_patch != nx * ny:
        raise CaseError(f"placement needs one patch per cell (piezo.patches: all-cells): the model has "
                        f"{n_patch} patches for {nx * ny} cells")
    try:
        d = design_gains(model, p.lam, yaw_deg, case.aero.ca, actuators=None, sensors="charge",
                         r=case.control.r, re_mode=p.re_mode)
    except NumericalError as exc:
        raise NumericalError(f"stage place: yaw {yaw_deg:g} deg, lambda {p.lam:g}: {exc}") from None
    nf, nk = np.linalg.norm(d.K, axis=1), np.linalg.norm(d.Ke, axis=0)
    n = p.n_elements
    return YawPlacement(yaw_deg=float(yaw_deg), nfcg=nf, nkfeg=nk, actuator_cells=best_cells(nf, n),
                        sensor_cells=best_cells(nk, n), actuator_rect=best_rectangle(nf, nx, ny, n),
                        sensor_rect=best_rectangle(nk, nx, ny, n), lqr_residual=d.lqr_residual,
                        kalman_residual=d.kalman_residual)


def place(model, case, yaws=None) -> list[YawPlacement]:
    """:func:`place_yaw` at each yaw (default ``case.placement.yaw_deg``)."""
    n_cells = case.mesh.nx * case.mesh.ny
    if not 1 <= case.placement.n_elements <= n_cells:
        from panelflutter_cli.errors import CaseError
        raise CaseError(f"placement.n_elements: {case.placement.n_elements} exceeds the {n_cells} cells of the mesh; "
                        f"allowed 1..{n_cells}")
    check_re(model, case.placement.re_mode)
    yaws = case.placement.yaw_deg if yaws is None else yaws
    return [place_yaw(model, case, float(y)) for y in yaws]


def configurations(results: list[YawPlacement], self_sensing: bool, cover: float = 0.5) -> dict:
    """``opt0``, ``opt45`` (when those yaws are in `results`) and ``grouped`` over all of them."""
    by = {r.yaw_deg: r for r in results}
    out = {}
    for key, yaw in (("opt0", 0.0), ("opt45", 45.0)):
        if yaw in by:
            out[key] = single_yaw_configuration(by[yaw], self_sensing)
    out["grouped"] = group({r.yaw_deg: {"actuator": r.actuator_rect,
                                        "sensor": r.sensor_rect if self_sensing else None}
                            for r in results}, cover=cover)
    return out


def is_self_sensing(case) -> bool:
    """Charge sensors (self-sensing patches) rather than displacement sensors."""
    return case.sensors.kind == "charge"


def optimal_configurations(case, yaws=(0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0), *, model) -> dict:
    """Placement configurations ``opt0``, ``opt45`` and ``grouped`` of a case.

    Parameters
    ----------
    case : Case
        Any case of the panel; its patches are replaced by one per cell for the placement
        (``placement.lambda``, ``placement.n_elements``, ``placement.re_mode``,
        ``placement.group_cover``, ``aero.ca``, ``control.r``, ``sensors.kind`` are used).
    yaws : sequence of float
        Yaw angles [deg] grouped into ``grouped``; 0 and 45 are added for ``opt0``/``opt45``.
    model : ModalModel
        The modal model of :func:`placement_case` of ``case`` (one patch per cell).

    Returns
    -------
    dict
        ``{"opt0" | "opt45" | "grouped": {"patches": [{"name", "cells"}], "actuators": [names],
        "sensors": [names] or None, "log": [...]}}``; ``sensors`` None means the case's own
        (displacement) sensors.
    """
    pcase = placement_case(case)
    yaws = [float(y) for y in yaws]
    need = sorted(set(yaws) | {0.0, 45.0})
    res = {r.yaw_deg: r for r in place(model, pcase, need)}
    ss = is_self_sensing(case)
    out = {"opt0": single_yaw_configuration(res[0.0], ss), "opt45": single_yaw_configuration(res[45.0], ss)}
    out["grouped"] = group({y: {"actuator": res[y].actuator_rect, "sensor": res[y].sensor_rect if ss else None}
                            for y in yaws}, cover=case.placement.group_cover)
    return out


def _flow(obj) -> str:
    return json.dumps(obj)


def config_fragment(configuration: dict) -> str:
    """YAML for ``piezo.patches``, ``control.actuators`` and ``sensors.patches`` of a configuration.

    Merge the keys into a case (``piezo.v_max`` and the other keys stay), or pass them as
    ``--set`` items (:func:`fragment_overrides`).
    """
    lines = ["piezo:", "  patches:"]
    for p in configuration["patches"]:
        lines.append(f"    - {{name: {_flow(p['name'])}, cells: {_flow([int(c) for c in p['cells']])}}}")
    lines += ["control:", f"  actuators: {_flow(list(configuration['actuators']))}"]
    if configuration.get("sensors") is not None:
        lines += ["sensors:", "  kind: charge", f"  patches: {_flow(list(configuration['sensors']))}"]
    return "\n".join(lines) + "\n"


def fragment_overrides(configuration: dict) -> list[str]:
    """The configuration as ``--set KEY=VALUE`` items (values in YAML flow style)."""
    pats = [{"name": p["name"], "cells": [int(c) for c in p["cells"]]} for p in configuration["patches"]]
    out = [f"piezo.patches={_flow(pats)}", f"control.actuators={_flow(list(configuration['actuators']))}"]
    if configuration.get("sensors") is not None:
        out += ["sensors.kind=charge", f"sensors.patches={_flow(list(configuration['sensors']))}"]
    return out


def sweep_fragment(configs: dict) -> str:
    """YAML of ``sweep.configurations`` (name -> patch list) for several configurations."""
    lines = ["sweep:", "  configurations:"]
    for name, conf in configs.items():
        lines.append(f"    {name}:")
        for p in conf["patches"]:
            lines.append(f"      - {{name: {_flow(p['name'])}, cells: {_flow([int(c) for c in p['cells']])}}}")
    return "\n".join(lines) + "\n"


def draw_map(ax, values, nx: int, ny: int, a: float, b: float, cells=None, title: str | None = None,
             cmap: str = "viridis"):
    """Heat map of a cell map on the panel ``[0, a] x [0, b]`` with ``cells`` outlined.

    Parameters
    ----------
    ax : matplotlib Axes
    values : array_like, shape (nx * ny,)
        Cell ``i + nx j`` -> value (normalised here by its maximum).
    a, b : float
        Panel lengths [m] (x is the yaw-0 flow direction, leading edge at x = 0).
    cells : iterable of int, optional
        Cells drawn with a white frame.

    Returns
    -------
    The image artist (for a colour bar).
    """
    from matplotlib.patches import Rectangle

    v = np.asarray(values, float).reshape(ny, nx)
    im = ax.imshow(v / v.max(), origin="lower", extent=(0, a, 0, b), cmap=cmap, vmin=0, vmax=1,
                   interpolation="nearest")
    dx, dy = a / nx, b / ny
    for c in cells or ():
        i, j = int(c) % nx, int(c) // nx
        ax.add_patch(Rectangle((i * dx, j * dy), dx, dy, fill=False, ec="w", lw=1.2))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    return im
