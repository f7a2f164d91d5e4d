"""Figures of the potential-flow aerodynamics: the generalised forces against k, and lambda_cr against M."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

#: Diagonal entries drawn in :func:`gaf_figure`.
MAX_ENTRIES = 4


def gaf_figure(k, Q, fit=None, Q_piston=None, title: str = ""):
    """Real and imaginary parts of the diagonal forces ``Q_rr(k)`` of the first modes: the table
    (markers), the rational fit (lines) and first-order piston theory (dotted)."""
    k, Q = np.asarray(k, float), np.asarray(Q, complex)
    m = min(MAX_ENTRIES, Q.shape[1])
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8), layout="constrained")
    kf = np.linspace(0.0, k.max(), 200)
    Qf = fit(1j * kf) if fit is not None else None
    for r in range(m):
        colour = f"C{r}"
        for ax, part in zip(axes, (np.real, np.imag)):
            ax.plot(k, part(Q[:, r, r]), "o", ms=3, color=colour, label=f"mode {r + 1}" if ax is axes[0] else None)
            if Qf is not None:
                ax.plot(kf, part(Qf[:, r, r]), "-", lw=1, color=colour)
            if Q_piston is not None:
                ax.plot(k, part(np.asarray(Q_piston)[:, r, r]), ":", lw=1, color=colour)
    key = "potential flow (o), rational fit (-), piston theory (:)"
    axes[0].set(xlabel=r"$k = \omega a / U$", ylabel=r"Re $Q_{rr}$")
    axes[1].set(xlabel=r"$k = \omega a / U$", ylabel=r"Im $Q_{rr}$", title=key)
    axes[1].title.set_fontsize(9)
    fig.suptitle(title or key, fontsize=10)
    axes[0].legend(fontsize=8)
    return fig


def mach_figure(rows: list[dict], title: str = ""):
    """lambda_cr and q_cr against M: potential flow and first-order piston theory per yaw angle.

    ``rows``: dicts with ``mach``, ``yaw_deg``, ``lambda_cr_potential``, ``lambda_cr_piston``,
    ``q_cr_potential_kpa``, ``q_cr_piston_kpa`` (inf where there is no boundary below the scanned range) and
    ``kind`` (``single-mode`` or ``coupled``)."""
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0), layout="constrained")
    yaws = sorted({r["yaw_deg"] for r in rows})
    for i, yaw in enumerate(yaws):
        sel = sorted((r for r in rows if r["yaw_deg"] == yaw), key=lambda r: r["mach"])
        M = np.array([r["mach"] for r in sel])
        for ax, key, unit in ((axes[0], "lambda_cr", 1.0), (axes[1], "q_cr", 1.0)):
            suf = "" if key == "lambda_cr" else "_kpa"
            pot = np.array([r[f"{key}_potential{suf}"] for r in sel], float)
            pis = np.array([r[f"{key}_piston{suf}"] for r in sel], float)
            ax.plot(M, pis * unit, "--", color=f"C{i}", label=f"piston theory, yaw {yaw:g}")
            ax.plot(M, pot * unit, "-o", ms=3, color=f"C{i}", label=f"potential flow, yaw {yaw:g}")
            single = np.array([r["kind"] == "single-mode" for r in sel])
            if single.any():
                ax.plot(M[single], pot[single] * unit, "x", ms=7, color="k",
                        label="single-mode flutter at a lower lambda" if i == 0 else None)
    axes[0].set(xlabel="M", ylabel=r"$\lambda_{cr}$ (coupled-mode flutter)", title=title)
    axes[1].set(xlabel="M", ylabel=r"$q_{cr}$ [kPa]")
    axes[0].legend(fontsize=7)
    return fig
