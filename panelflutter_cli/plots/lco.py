"""LCO amplitude against lambda and modal convergence (paper Figs. 1, 3 and 4)."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np


def lco_validation(res: dict):
    """Fig. 1: per panel, the harmonic-balance curve (line) and time-integration points (markers).

    Parameters
    ----------
    res : dict
        ``"a_isotropic"`` and ``"b_composite"``, each with ``lambda_cr``, ``lambda_hb``,
        ``wmax_hb`` (W_max/h), ``lambda_time``, ``wmax_time``, ``harmonics``, ``n_modes``, ``ca``
        (``studies/fig01_lco_validation.py``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, title in zip(axes, ("a_isotropic", "b_composite"), ("a) isotropic", "b) [0/45/-45/90]s")):
        p = res[key]
        lam = np.r_[p["lambda_cr"], p["lambda_hb"]]
        ax.plot(lam, np.r_[0.0, p["wmax_hb"]], "-", label=f"harmonic balance (H={p['harmonics']})")
        ax.plot(p["lambda_time"], p["wmax_time"], "o", mfc="none", label="time integration")
        ax.set(xlabel=r"$\lambda$", ylabel=r"$W_{max}/h$", title=f"{title}, {p['n_modes']} modes, $c_a$={p['ca']:g}")
        ax.grid(alpha=0.3)
        ax.legend()
    return fig


def modal_convergence(res: dict):
    """Fig. 3: lambda at W_max/h = 1 against the number of modes, one panel per yaw (0, 45 deg).

    Parameters
    ----------
    res : dict
        ``yaw_0``, ``yaw_45`` (square mode sets), ``yaw_0_lowest``, ``yaw_45_lowest`` (lowest N
        modes) and ``yaw_0_xmodes``, each with lists ``n_modes``, ``lambda_at_1`` (nan where the
        branch ends before W/h = 1) and ``wmax_reached`` (``studies/fig03_modal_convergence.py``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, yaw in zip(axes, (0, 45)):
        sets = [(res[f"yaw_{yaw}"], "o-", "(1,1)..(m,m)"), (res[f"yaw_{yaw}_lowest"], "^--", "lowest N modes")]
        if yaw == 0:
            x = res["yaw_0_xmodes"]
            sets.append((x, "s", f"{x['n_modes'][0]} x-modes"))
        missing = []
        for d, mk, label in sets:
            ax.plot(d["n_modes"], d["lambda_at_1"], mk, label=label)
            missing += [f"{label.split(' ')[0] if 'x-modes' not in label else 'x-modes'} N={n}: up to {w:.2g}"
                        for n, lam, w in zip(d["n_modes"], d["lambda_at_1"], d["wmax_reached"])
                        if not np.isfinite(float(lam if lam is not None else np.nan))]
        if missing:   # sets whose branch ends before W/h = 1 have no point: list them
            ax.text(0.02, 0.97, "branch ends before W/h = 1:\n" + "\n".join(missing), transform=ax.transAxes,
                    ha="left", va="top", fontsize=7)
        ax.set(xlabel="number of modes", title=f"{'ab'[yaw == 45]}) yaw {yaw} deg")
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0].set_ylabel(r"$\lambda$ at $W_{max}/h = 1$")
    return fig


def yaw_lco(res: dict):
    """Fig. 4: W_max/h against lambda per yaw: H = 3 solid, H = 1 dashed, time integration markers.

    Parameters
    ----------
    res : dict
        ``"a_isotropic"`` and ``"b_composite"``, each with ``case``, ``n_modes`` and ``curves``
        (yaw -> ``lambda_cr``, ``amplitudes``, ``lambda``, ``lambda_h1``, ``harmonics``,
        ``time_lambda``, ``time_wmax``; ``studies/fig04_yaw_lco.py``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, key in zip(axes, ("a_isotropic", "b_composite")):
        for k, (y, cv) in enumerate(res[key]["curves"].items()):
            col = f"C{k}"
            a = np.asarray(cv["amplitudes"])
            ax.plot(np.r_[cv["lambda_cr"], cv["lambda"]], np.r_[0, a], "-", color=col,
                    label=f"yaw {y}: H={cv['harmonics']}")
            ax.plot(np.r_[cv["lambda_cr"], cv["lambda_h1"]], np.r_[0, a], "--", color=col, lw=0.8)
            ax.plot(cv["time_lambda"], cv["time_wmax"], "o", mfc="none", color=col)
        ax.plot([], [], "k--", lw=0.8, label="H=1 (LUM/NTF)")
        ax.plot([], [], "ko", mfc="none", label="time integration")
        ax.set(xlabel=r"$\lambda$", ylabel=r"$W_{max}/h$",
               title=f"{key[0]}) {res[key]['case']} ({res[key]['n_modes']} modes)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig
