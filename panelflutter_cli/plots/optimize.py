"""Figures of ``flutter optimize``: the front (added mass against min-over-yaw lambda_max / lambda_cr) and layouts drawn on the panel.

The result is a :class:`panelflutter_cli.stages.optimize.OptimizationResult`; cells are numbered
``c = i + nx j`` (i along x from the leading edge at yaw 0), drawn on ``[0, a] x [0, b]`` [m].
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from panelflutter_cli.plots.common import case_title

#: Marker of each reference layout on the front.
REF_MARKERS = {"case": "s", "opt0": "^", "opt45": "v", "grouped": "D"}
PATCH_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive")


def draw_layout(ax, layout, nx: int, ny: int, a: float, b: float, title: str | None = None) -> None:
    """The patches of ``layout`` (tuple of cell tuples) as coloured cells on the panel outline."""
    dx, dy = a / nx, b / ny
    ax.add_patch(Rectangle((0, 0), a, b, fill=False, ec="k", lw=1.0))
    for k, patch in enumerate(layout):
        for c in patch:
            i, j = int(c) % nx, int(c) // nx
            ax.add_patch(Rectangle((i * dx, j * dy), dx, dy, fc=PATCH_COLOURS[k % len(PATCH_COLOURS)], ec="w",
                                   lw=0.5, alpha=0.85))
    ax.set_xlim(0, a)
    ax.set_ylim(0, b)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=8)


def _ref_name(role: str) -> str | None:
    return role.split("reference:", 1)[1] if "reference:" in role else None


def reference_label(name: str) -> str:
    """Legend and layout label of a reference layout: ``"case"`` is the case file's own layout, any other
    name an NFCG / NKFEG layout of the placement (``opt0``, ``opt45``, ``grouped``)."""
    return "the case's own layout" if name == "case" else f"NFCG layout {name}"


def _role_label(role: str) -> str:
    name = _ref_name(role)
    return role if name is None else ("case's layout" if name == "case" else f"NFCG {name}")


def front_axes(ax, res, paper: dict | None = None) -> None:
    """Added mass [g] against the objective: every verified layout, the pruned ones at their bound,
    the front joined, the references marked; ``paper``: label -> objective drawn as horizontal lines."""
    st = np.asarray(res.status)
    m = 1e3 * np.asarray(res.added_mass)
    obj = np.asarray(res.objective)
    ver, pr = st == 1, st == 2
    ax.plot(m[ver], obj[ver], "o", color="0.6", ms=4, label="verified")
    if pr.any():
        ax.plot(m[pr], obj[pr], "x", color="0.75", ms=4, label="pruned (upper bound)")
    f = np.asarray(res.front, int)
    if f.size:
        ax.plot(m[f], obj[f], "-o", color="tab:blue", ms=5, label="front")
    for i, role in enumerate(res.roles):
        name = _ref_name(role)
        if name is not None and np.isfinite(obj[i]):
            ax.plot(m[i], obj[i], REF_MARKERS.get(name, "P"), mfc="none", mec="k", ms=9, label=reference_label(name))
    for label, v in (paper or {}).items():
        ax.axhline(v, ls=":", color="tab:red", lw=1)
        ax.annotate(label, (ax.get_xlim()[0], v), fontsize=7, color="tab:red", va="bottom")
    ax.set_xlabel("added PZT mass [g]")
    ax.set_ylabel(r"min over yaw of $\lambda_{max}/\lambda_{cr,host}$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")


def proxy_axes(ax, res) -> None:
    """The proxy against the verified objective (the rank correlation's data)."""
    ver = np.asarray(res.status) == 1
    ax.plot(np.asarray(res.proxy)[ver], np.asarray(res.objective)[ver], "o", ms=4)
    sp = res.summary.get("spearman", {}).get("proxy", {})
    rho = sp.get("rho")
    ax.set_title(f"Spearman {rho:.2f} on {sp.get('n')} layouts" if rho is not None else "proxy vs verdict", fontsize=9)
    ax.set_xlabel("proxy: min linear cap / lambda_cr_host (+ score)")
    ax.set_ylabel("verified objective")
    ax.grid(alpha=0.3)


def shown_layouts(res, n: int = 4) -> list[int]:
    """The layouts drawn: the front (best first, at most ``n``), the best of the search when the front
    does not hold it (a reference can beat it), then the references."""
    f = sorted((int(i) for i in res.front), key=lambda i: -float(res.objective[i]))[:n]
    if res.best >= 0 and res.best not in f:
        f.append(int(res.best))
    return f + [i for i, r in enumerate(res.roles) if _ref_name(r) is not None and i not in f]


def optimization_figure(res, paper: dict | None = None, case: str | None = None):
    """Front (two objectives) or proxy-vs-verdict scatter (one), beside the best layouts drawn on the panel;
    titled with ``case`` (the case's name) and the yaws of the objective."""
    nx, ny, a, b = res.grid
    show = shown_layouts(res)
    ncol = max(2, len(show))
    fig = plt.figure(figsize=(3.0 * ncol, 6.4))
    gs = fig.add_gridspec(2, ncol, height_ratios=[1.4, 1.0])
    ax = fig.add_subplot(gs[0, : ncol // 2 if len(res.summary.get("settings", {}).get("objectives", [])) == 1 else ncol])
    if len(res.summary.get("settings", {}).get("objectives", [])) == 2:
        front_axes(ax, res, paper)
    else:
        proxy_axes(ax, res)
        ax2 = fig.add_subplot(gs[0, ncol // 2:])
        front_axes(ax2, res, paper)
    lay = res.layouts()
    for k, i in enumerate(show):
        axl = fig.add_subplot(gs[1, k])
        role = res.roles[i]
        obj = res.objective[i]
        draw_layout(axl, lay[i], nx, ny, a, b,
                    f"#{i} {_role_label(role)}\n{1e3 * res.added_mass[i]:.0f} g, "
                    + (f"{obj:.2f}" if np.isfinite(obj) else "-"))
    yaws = res.summary.get("settings", {}).get("yaw_deg")
    over = f" over yaw {', '.join(f'{float(y):g}' for y in yaws)} deg" if yaws else ""
    fig.suptitle(case_title(case, "layout search: min " + r"$\lambda_{max}/\lambda_{cr,host}$" + over), fontsize=10)
    fig.tight_layout()
    return fig
