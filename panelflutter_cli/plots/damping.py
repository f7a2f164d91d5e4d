"""The least-damped closed-loop eigenvalue against lambda and the measured decay rates."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

#: Line style per configuration.
STYLE = {"grouped": "C0", "opt0": "C3", "opt45": "C2"}


def closed_loop_damping(out: dict):
    """sigma(lambda) (top) and the frequency of the least-damped mode (bottom), one column per yaw.

    Parameters
    ----------
    out : dict
        ``results``: ``"<configuration>@<yaw>"`` -> ``yaw_deg``, ``configuration``, ``scan`` (lists
        ``lam``, ``sigma``, ``sigma_sampled`` [1/s], ``sigma_open`` [1/s], ``frequency_hz``),
        ``closest`` (``lam``, ``sigma``) and ``runs`` (``lam`` and, where simulated,
        ``small_decay_rate``, ``lco_decay_rate`` [1/s]); ``duration_s`` (``studies/closed_loop_damping.py``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    yaws = sorted({r["yaw_deg"] for r in out["results"].values()})
    fig, ax = plt.subplots(2, len(yaws), figsize=(5.5 * len(yaws), 6.5), sharex=True, squeeze=False)
    for r in out["results"].values():
        j = yaws.index(r["yaw_deg"])
        c, sc, conf = STYLE.get(r["configuration"], "k"), r["scan"], r["configuration"]
        lam = np.asarray(sc["lam"], float)
        f = lambda key: np.asarray([np.nan if v is None else v for v in sc[key]], float)  # noqa: E731
        ax[0, j].plot(lam, f("sigma"), "-", color=c, label=f"{conf}: closed loop")
        ax[0, j].plot(lam, f("sigma_sampled"), ":", color=c, label=f"{conf}: sampled")
        ax[0, j].plot(lam, f("sigma_open"), "--", color=c, lw=0.8, label=f"{conf}: same mode, open loop")
        ax[0, j].axvline(r["closest"]["lam"], color=c, lw=0.6)
        runs = [x for x in r["runs"] if "small_decay_rate" in x]
        if runs:
            ax[0, j].plot([x["lam"] for x in runs], [-x["small_decay_rate"] for x in runs], "o", color=c,
                          label=f"{conf}: -decay rate, linear regime")
            ax[0, j].plot([x["lam"] for x in runs], [-x["lco_decay_rate"] for x in runs], "x", color=c, ms=8,
                          label=f"{conf}: -decay rate from the LCO ({out['duration_s']:g} s)")
        ax[1, j].plot(lam, f("frequency_hz"), "-", color=c, label=conf)
    for j, yaw in enumerate(yaws):
        ax[0, j].axhline(0.0, color="k", lw=0.6)
        ax[0, j].set_ylim(-80, 40)
        ax[0, j].set_title(f"yaw {yaw:g} deg")
        ax[0, j].set_ylabel(r"largest Re $s$ [1/s]")
        ax[1, j].set_ylabel("its frequency [Hz]")
        ax[1, j].set_xlabel(r"$\lambda$")
        ax[1, j].legend(fontsize=7)
    ax[0, 0].legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    return fig
