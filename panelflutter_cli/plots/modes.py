"""Flutter deflection shapes (paper Fig. 5)."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np


def flutter_shapes(res: dict):
    """Fig. 5: contour plots of w/h, one per yaw, with the flow direction as an arrow.

    Parameters
    ----------
    res : dict
        ``n_modes`` and ``shapes`` (yaw [deg] -> ``x`` (x/a), ``y`` (y/b), ``w_over_h``
        (ny+1, nx+1), ``lambda``, ``converged``; ``studies/fig05_flutter_shapes.py``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    shapes = res["shapes"]
    fig, axes = plt.subplots(1, len(shapes), figsize=(3.6 * len(shapes), 3.4), squeeze=False, layout="constrained")
    levels, cs = np.linspace(-1.0, 1.0, 21), None
    for ax, (yaw, s) in zip(axes[0], shapes.items()):
        W = np.asarray(s["w_over_h"], dtype=float)
        a = np.deg2rad(float(yaw))
        ax.annotate("", xy=(0.5 + 0.2 * np.cos(a), 0.5 + 0.2 * np.sin(a)), xytext=(0.5, 0.5),
                    arrowprops={"arrowstyle": "->", "color": "k"})
        ax.set(xlabel="x/a", ylabel="y/b", aspect="equal", xlim=(0, 1), ylim=(0, 1))
        if not s["converged"] or not np.isfinite(W).all():   # no shape to draw: say why
            ax.set_title(f"yaw {yaw} deg")
            ax.text(0.5, 0.25, f"harmonic balance not converged\nup to $W_{{max}}/h$ = 1\n"
                    f"({res['n_modes']} modes)", ha="center", va="center", fontsize=9)
            continue
        cs = ax.contourf(s["x"], s["y"], W, levels=levels, cmap="RdBu_r")
        ax.contour(s["x"], s["y"], W, levels=[0.0], colors="k", linewidths=0.6)
        ax.set_title(f"yaw {yaw} deg, $\\lambda$={s['lambda']:.0f}")
    if cs is not None:
        fig.colorbar(cs, ax=axes[0].tolist(), label="w/h")
    return fig
