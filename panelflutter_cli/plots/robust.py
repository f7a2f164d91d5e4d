"""Figure of ``flutter robust``: P(suppressed) with its confidence band, residual W_max/h and peak voltage percentiles."""
from __future__ import annotations

import numpy as np

from panelflutter_cli.plots.common import LAMBDA_RATIO, W_H, case_title


def p_curve(ax, out: dict, label: str | None = None, color=None) -> None:
    """P(suppressed) against lambda / lambda_cr with the interval as a band (no band for single runs)."""
    x = np.asarray(out["lambda_ratio"])
    line, = ax.plot(x, out["p_suppressed"], "o-", color=color, label=label)
    if out["runs"] > 1:
        ax.fill_between(x, out["ci_low"], out["ci_high"], color=line.get_color(), alpha=0.2)
    ax.axhline(out["confidence"], color="k", lw=0.7, ls=":")
    ax.set_xlabel(LAMBDA_RATIO)
    ax.set_ylabel("P(suppressed)")
    ax.set_ylim(-0.02, 1.02)


def robust_figure(out: dict, case: str | None = None):
    """Three panels: P(suppressed), W_max/h after (5-95 % and median), peak voltage (same); titled with
    ``case`` (a case name) when given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 3, figsize=(13, 3.8))
    p_curve(axs[0], out)
    axs[0].set_title(f"{out['interval']} {out['confidence']:g} band, N = {out['runs']}")
    x = np.asarray(out["lambda_ratio"])
    for ax, key, lab in ((axs[1], "wmax_after_percentiles", f"{W_H} after"),
                         (axs[2], "peak_voltage_percentiles", "peak |V| [V]")):
        q = np.asarray(out[key], float)
        q = np.where(np.isfinite(q), q, np.nan)
        ax.fill_between(x, q[:, 0], q[:, 4], alpha=0.25, label="5-95 %")
        ax.plot(x, q[:, 2], "o-", label="median")
        ax.set_xlabel(LAMBDA_RATIO)
        ax.set_ylabel(lab)
        ax.legend(fontsize=8)
    vmax = (out.get("protocol") or {}).get("v_max_V")
    if isinstance(vmax, (int, float)) and np.isfinite(vmax):
        axs[2].axhline(vmax, color="k", ls=":", lw=0.8, label=r"$v_{max}$")
        axs[2].legend(fontsize=8)
    axs[1].set_yscale("log")
    fig.suptitle(case_title(case, f"{out['controller']}, yaw {out['yaw_deg']:g} deg, gains {out['gains']}"))
    fig.tight_layout()
    return fig
