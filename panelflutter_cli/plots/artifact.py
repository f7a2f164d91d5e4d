"""The figure that fits an artifact's kind (``flutter plot ARTIFACT -o fig.png``).

:func:`artifact_figure` dispatches on the ``kind`` attribute through :data:`FIGURES` (kind ->
``function(datasets, attrs, result) -> Figure``); to plot a new kind, add its function there. ``result``
is the artifact decoded by its stage's result type (``flutter plot`` decodes it through
:func:`panelflutter_cli.stages.registry.decode`; None for the kinds drawn from the raw datasets), so
this package imports no stage. Every title names the artifact's case (its ``case_name`` attribute). A
``lambda_max_point`` artifact has no figure of its own: it holds the outcome of each run of one lambda,
not their time histories; its ``lambda_max`` artifact draws it among the others.
"""
from __future__ import annotations

import json
import re

import matplotlib.pyplot as plt
import numpy as np

from panelflutter_cli.plots.bifurcation import bifurcation_diagram
from panelflutter_cli.plots.common import LAMBDA, LAMBDA_CR, LAMBDA_MAX, TIME, VOLTAGE, W_H, YAW, case_title
from panelflutter_cli.plots.placement import draw_map as draw_cell_map
from panelflutter_cli.plots.suppression import OUTCOME_STYLE

#: Modes drawn of a modal artifact.
MAX_MODES = 6


def modal_figure(ds: dict, attrs: dict, result=None):
    """Contours of the first :data:`MAX_MODES` mode shapes on the node grid, titled (m, n) and f [Hz]."""
    nodes, W = np.asarray(ds["nodes"], float), np.asarray(ds["w_modes"], float)
    xs, ys = np.unique(nodes[:, 0]), np.unique(nodes[:, 1])
    k = min(MAX_MODES, W.shape[1])
    fig, axes = plt.subplots(1, k, figsize=(2.6 * k + 0.8, 3.0), squeeze=False, layout="constrained")
    for r, ax in enumerate(axes[0]):
        grid = np.full((ys.size, xs.size), np.nan)
        grid[np.searchsorted(ys, nodes[:, 1]), np.searchsorted(xs, nodes[:, 0])] = W[:, r]
        cs = ax.contourf(xs, ys, grid, levels=np.linspace(-1, 1, 21), cmap="RdBu_r")
        m, n = np.asarray(ds["mn"])[r]
        ax.set(aspect="equal", xlabel="x [m]", title=f"({m},{n}) {ds['frequencies_hz'][r]:.1f} Hz")
    axes[0][0].set_ylabel("y [m]")
    fig.colorbar(cs, ax=axes[0].tolist(), shrink=0.8, label=r"$w$ / max$|w|$", ticks=[-1, -0.5, 0, 0.5, 1])
    fig.suptitle(case_title(attrs.get("case_name"), f"mode shapes (lowest {k} of {W.shape[1]})"))
    return fig


def lco_figure(ds: dict, attrs: dict, res):
    """W_max/h against lambda per method (the continuation branches with stability when stored);
    ``res`` the decoded :class:`panelflutter_cli.stages.lco.LcoResult`."""
    fig, ax = plt.subplots(figsize=(5.5, 4.0), layout="constrained")
    title = case_title(attrs.get("case_name"), f"LCO, yaw {res.yaw_deg:g} deg")
    if res.branches:
        bifurcation_diagram(ax, res.branches, res.bifurcations, lambda_cr=res.lambda_cr)
        ax.set_title(title, fontsize=10)
        return fig
    for (name, c), marker in zip(res.curves.items(), "os^"):
        ax.plot(c.lam, c.wmax_over_h, marker=marker, ms=4, label=name)
    if np.isfinite(res.lambda_cr):
        ax.axvline(res.lambda_cr, color="k", lw=0.8, ls=":", label=f"{LAMBDA_CR} = {res.lambda_cr:.1f}")
    ax.set(xlabel=LAMBDA, ylabel=W_H)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return fig


def _protocol(attrs: dict) -> dict:
    """The ``protocol`` of an artifact's ``summary`` attribute (empty when absent)."""
    return json.loads(attrs.get("summary", "{}")).get("protocol", {}) or {}


def _criterion(protocol: dict) -> float | None:
    """The suppression criterion on W_max/h of a protocol (``wmax_tol``), or None."""
    v = protocol.get("wmax_tol")
    if isinstance(v, (int, float)):
        return float(v)
    m = re.search(r"<\s*([0-9.eE+-]+)\s*$", str(protocol.get("criterion", "")))   # artifacts without wmax_tol
    return float(m.group(1)) if m else None


def simulation_figure(ds: dict, attrs: dict, result=None):
    """Time histories: W_max/h (log) with the suppression criterion and its window (the last 10 % of the
    horizon), the patch voltages [V] with +-v_max, the estimation error; the switch-on time on each."""
    t = np.asarray(ds["t"], float)
    names = json.loads(attrs.get("voltage_columns", "[]"))
    s = json.loads(attrs.get("summary", "{}"))
    proto = s.get("protocol", {}) or {}
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 6.8), sharex=True, layout="constrained")
    axes[0].semilogy(t, np.maximum(np.asarray(ds["wmax_over_h"], float), 1e-16), lw=0.8, color="tab:blue")
    axes[0].set_ylabel(W_H)
    tol = _criterion(proto)
    if tol is not None:
        axes[0].axhline(tol, color="tab:red", ls="--", lw=0.8, label=f"criterion {W_H} < {tol:g}")
    if t.size:
        axes[0].axvspan(t[0] + 0.9 * (t[-1] - t[0]), t[-1], color="0.85", zorder=0, label="criterion window")
    V = np.asarray(ds["voltages"], float).reshape(t.size, -1)
    for j in range(V.shape[1]):
        axes[1].plot(t, V[:, j], lw=0.7, label=names[j] if j < len(names) else f"patch {j}")
    vmax = proto.get("v_max_V")
    if isinstance(vmax, (int, float)) and np.isfinite(vmax):
        for sign in (1, -1):
            axes[1].axhline(sign * vmax, color="k", ls=":", lw=0.8, label=r"$\pm v_{max}$" if sign > 0 else None)
    axes[1].set_ylabel(VOLTAGE)
    if V.shape[1]:
        axes[1].legend(fontsize=7, ncol=5, loc="upper right")
    axes[2].plot(t, np.asarray(ds["est_error"], float), lw=0.8)
    axes[2].set(ylabel="estimation error [m/s]", xlabel=TIME)
    on = proto.get("control_on_s")
    if isinstance(on, (int, float)):
        for k, ax in enumerate(axes):
            ax.axvline(on, color="tab:green", lw=0.9, label=f"switch-on {on:g} s" if k == 0 else None)
    axes[0].legend(fontsize=7, loc="lower left")
    axes[0].set_title(case_title(attrs.get("case_name"), f"{s.get('controller', '')} at {LAMBDA} = "
                                 f"{s.get('lambda', float('nan')):g}: {_run_outcome(s)}"), fontsize=10)
    return fig


def _run_outcome(summary: dict) -> str:
    """The run's outcome class (the verdict of control/suppression.py); artifacts written before the
    classes say only whether the run was suppressed."""
    if summary.get("outcome"):
        return str(summary["outcome"])
    return "suppressed" if summary.get("suppressed") else "not suppressed"


def _outcome_scatter(ax, lam, outcome_codes, y, codes: dict, early=None) -> None:
    """Points coloured by outcome; those in ``early`` (a boolean mask) drawn hollow."""
    names = {v: k for k, v in codes.items()}
    out = np.array([names.get(int(c), "?") for c in outcome_codes], dtype=object)
    lam, y = np.asarray(lam, float), np.asarray(y, float)
    early = np.zeros(lam.size, bool) if early is None else np.asarray(early, bool)
    for kind in dict.fromkeys(out.tolist()):
        colour, marker = OUTCOME_STYLE.get(kind, ("lightgray", "o"))
        labelled = False
        for hollow in (False, True):
            sel = (out == kind) & (early == hollow)
            if sel.any():
                ax.scatter(lam[sel], y[sel], marker=marker, s=30, label=None if labelled else kind,
                           facecolors="none" if hollow else colour, edgecolors=colour, linewidths=1.0)
                labelled = True


def _early_exit(lam, attrs: dict) -> np.ndarray:
    """Per map lambda: whether its runs stopped early as suppressed (their W_max/h after is measured over
    the calm window where they stopped, not over the last 10 % of the horizon)."""
    points = json.loads(attrs.get("points", "[]"))
    stopped = {}
    for p in points:
        runs = p.get("runs") or []
        stopped[float(p["lam"])] = bool(runs) and all(r.get("early_exit") for r in runs)
    return np.array([stopped.get(float(x), False) for x in np.asarray(lam, float)], bool)


def lambda_max_figure(ds: dict, attrs: dict, result=None):
    """The suppression map: peak voltage (with v_max) and W_max/h after (with the suppression criterion)
    against lambda, coloured by outcome, runs stopped early hollow, with lambda_cr and lambda_max."""
    codes = json.loads(attrs.get("map_codes", "{}")).get("map_outcome", {})
    s = json.loads(attrs.get("summary", "{}"))
    proto = s.get("protocol", {}) or {}
    lam = ds.get("map_lambda", ds.get("points_lambda"))
    outc = ds.get("map_outcome", ds.get("points_outcome"))
    volt = ds.get("map_peak_voltage", ds.get("points_peak_voltage"))
    after = ds.get("map_wmax_after", ds.get("points_wmax_after"))
    early = _early_exit(lam, attrs)
    fig, axes = plt.subplots(2, 1, figsize=(6.5, 6.0), sharex=True, layout="constrained")
    _outcome_scatter(axes[0], lam, outc, volt, codes, early)
    _outcome_scatter(axes[1], lam, outc, np.maximum(np.asarray(after, float), 1e-16), codes, early)
    axes[1].set_yscale("log")
    vmax = proto.get("v_max_V")
    if isinstance(vmax, (int, float)) and np.isfinite(vmax):
        axes[0].axhline(vmax, color="0.4", ls="-.", lw=0.8, label=f"$v_{{max}}$ = {vmax:g} V")
    tol = _criterion(proto)
    if tol is not None:
        axes[1].axhline(tol, color="tab:red", ls="--", lw=0.8, label=f"criterion {tol:g}")
    if early.any():
        axes[1].scatter([], [], marker="s", s=30, facecolors="none", edgecolors="k",
                        label="stopped early (W/h of its calm window)")
    for ax in axes:
        for key, style, lab in (("lambda_cr", ":", LAMBDA_CR), ("lambda_max", "--", LAMBDA_MAX)):
            if isinstance(s.get(key), (int, float)) and np.isfinite(s[key]):
                ax.axvline(s[key], color="k", lw=0.8, ls=style, label=f"{lab} = {s[key]:.1f}")
    axes[0].set_ylabel("peak voltage [V]")
    axes[1].set(ylabel=f"{W_H} after", xlabel=LAMBDA)
    axes[0].legend(fontsize=7, loc="best")
    axes[1].legend(fontsize=7, loc="best")
    controller = s.get("controller") or proto.get("controller") or ""
    axes[0].set_title(case_title(attrs.get("case_name"), f"{controller} suppression map".strip()), fontsize=10)
    return fig


def placement_figure(ds: dict, attrs: dict, result=None):
    """NFCG and NKFEG cell maps per yaw with the best rectangles outlined."""
    grid = json.loads(attrs.get("grid", "[]"))
    nfcg, nkfeg = np.asarray(ds["nfcg"], float), np.asarray(ds["nkfeg"], float)
    nx, ny, a, b = grid if grid else (nfcg.shape[1], 1, 1.0, 1.0)
    yaws = np.asarray(ds["yaw_deg"], float)
    fig, axes = plt.subplots(2, yaws.size, figsize=(3.0 * yaws.size + 0.8, 5.8), squeeze=False, layout="constrained")
    for k, yaw in enumerate(yaws):
        im = draw_cell_map(axes[0][k], nfcg[k], nx, ny, a, b, list(ds["actuator_rect"][k]), f"NFCG, yaw {yaw:g} deg")
        draw_cell_map(axes[1][k], nkfeg[k], nx, ny, a, b, list(ds["sensor_rect"][k]), f"NKFEG, yaw {yaw:g} deg")
    for row in axes:
        fig.colorbar(im, ax=list(row), shrink=0.85, label="norm / max")
    fig.suptitle(case_title(attrs.get("case_name"), "placement (outlined: best rectangle)"))
    return fig


def sweep_figure(ds: dict, attrs: dict, result=None):
    """lambda_cr and lambda_max per configuration against yaw."""
    yaw = np.asarray(ds["yaw_deg"], float)
    fig, ax = plt.subplots(figsize=(5.5, 4.0), layout="constrained")
    ax.plot(yaw, ds["lambda_cr"], "k-o", ms=4, label=LAMBDA_CR)
    for name, row in zip(json.loads(attrs.get("configurations", "[]")), np.atleast_2d(ds["lambda_max"])):
        ax.plot(yaw, row, "-s", ms=4, label=f"{LAMBDA_MAX} {name}")
    ax.set(xlabel=YAW, ylabel=LAMBDA, title=case_title(attrs.get("case_name"), "yaw sweep"))
    ax.legend(fontsize=8)
    return fig


def sweep_point_figure(ds: dict, attrs: dict, result=None):
    """A sweep point: its LCO curve (base task) or its suppression map (lambda_max task)."""
    if "map_lambda" in ds:
        return lambda_max_figure(ds, attrs, result)
    fig, ax = plt.subplots(figsize=(5.5, 4.0), layout="constrained")
    ax.plot(ds["lco_lambda"], ds["lco_wmax_over_h"], "o-", ms=4, label="LCO")
    lcr = json.loads(attrs.get("summary", "{}")).get("lambda_cr")
    if isinstance(lcr, (int, float)) and np.isfinite(lcr):
        ax.axvline(lcr, color="k", lw=0.8, ls=":", label=f"{LAMBDA_CR} = {lcr:.1f}")
    ax.set(xlabel=LAMBDA, ylabel=W_H, title=case_title(attrs.get("case_name"), str(attrs.get("task", ""))))
    ax.legend(fontsize=8)
    return fig


def thermal_map_figure(ds: dict, attrs: dict, res):
    """The stability-region map and the W_max/h curves of a thermal map (``res`` the decoded
    :class:`panelflutter_cli.stages.thermal_map.ThermalMapResult`)."""
    from panelflutter_cli.dynamics.thermal_map import LABELS
    from panelflutter_cli.plots.thermal import thermal_map_figure as draw

    return draw(res, LABELS, case_title(attrs.get("case_name"), "stability regions"))


def robust_figure(ds: dict, attrs: dict, res):
    """P(suppressed), residual W_max/h and peak voltage against lambda of a Monte Carlo run (``res``
    the decoded :class:`panelflutter_cli.stages.robust.RobustResult`)."""
    from panelflutter_cli.plots.robust import robust_figure as draw

    return draw(res.to_json(), attrs.get("case_name"))


def aero_figure(ds: dict, attrs: dict, res):
    """The diagonal potential-flow forces against k: table, rational fit and piston theory (``res`` the
    decoded :class:`panelflutter_cli.stages.aero.AeroResult`)."""
    from panelflutter_cli.plots.potential_flow import gaf_figure

    return gaf_figure(res.k, res.Q, res.fit, res.Q_piston,
                      case_title(attrs.get("case_name"),
                                 f"M = {res.mach:g}, yaw {res.yaw_deg:g} deg, {res.fit.poles.size} lag roots"))


def layout_proxy_figure(ds: dict, attrs: dict, result=None):
    """One layout's proxies against yaw: the linear cap over the layout panel's lambda_cr, and the PBH
    shares of the actuators' force on each parity family (log scale: a mirror-blind family sits near 1e-13)."""
    yaw = np.asarray(ds["yaw_deg"], float)
    fams = json.loads(attrs.get("families", "[]"))
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), layout="constrained")
    axes[0].plot(yaw, np.asarray(ds["lambda_lin"], float) / np.asarray(ds["lambda_cr"], float), "o-")
    axes[0].set(xlabel="yaw [deg]", ylabel=r"$\lambda_{lin}/\lambda_{cr}$ (layout panel)", title="linear cap")
    share = np.asarray(ds["input_share"], float).reshape(yaw.size, -1)
    for k, name in enumerate(fams):
        axes[1].semilogy(yaw, np.maximum(share[:, k], 1e-16), "o-", label=name)
    axes[1].set(xlabel="yaw [deg]", ylabel="actuator force share", title="PBH family shares")
    axes[1].legend(fontsize=8)
    if yaw.size == 1:                    # one yaw: a readable axis around it, not a sliver of round-off width
        for ax in axes:
            ax.set_xlim(yaw[0] - 10.0, yaw[0] + 10.0)
            ax.set_xticks([yaw[0]])
    fig.suptitle(case_title(attrs.get("case_name"), "layout proxies"), fontsize=10)
    return fig


def optimization_figure(ds: dict, attrs: dict, res):
    """The front (or proxy against verdict) of a layout search and its best layouts on the panel (``res``
    the decoded :class:`panelflutter_cli.stages.optimize_result.OptimizationResult`)."""
    from panelflutter_cli.plots.optimize import optimization_figure as draw

    return draw(res, case=attrs.get("case_name"))


#: kind -> figure function.
FIGURES = {"modal": modal_figure, "aero": aero_figure, "lco": lco_figure, "simulation": simulation_figure,
           "lambda_max": lambda_max_figure, "placement": placement_figure,
           "sweep": sweep_figure, "sweep_point": sweep_point_figure, "thermal_map": thermal_map_figure,
           "robust": robust_figure, "optimization": optimization_figure,
           "layout_proxy": layout_proxy_figure}


def artifact_figure(kind: str, datasets: dict, attrs: dict, result=None):
    """The figure of an artifact of ``kind`` (KeyError for a kind without one); ``result`` the artifact
    decoded by its stage's result type (needed for ``aero``, ``lco``, ``thermal_map``, ``robust`` and
    ``optimization``)."""
    return FIGURES[kind](datasets, attrs, result)
