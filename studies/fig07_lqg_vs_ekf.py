"""Paper Fig. 7: LQG vs LQR/EKF with the yaw-0 LE/TE patches, at lambda = 1500 (paper) and at 900,
between our two lambda_max values (with y-symmetric patches nothing can be suppressed above the
n-even family flutter point, ~1056, so 1500 shows both loops failing)."""
from __future__ import annotations

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common
try:
    from studies.lambda_max_isotropic import le_te_overrides
except ImportError:
    from lambda_max_isotropic import le_te_overrides

from panelflutter_cli.stages.control import OpenLoopLCO, run_simulation
from panelflutter_cli.errors import NumericalError

NAME = "fig07_lqg_vs_ekf"
LAMBDAS = (1500.0, 900.0)
CONTROLLERS = ("lqg", "lqr-ekf")


def main(quick: bool = False) -> dict:
    mesh = common.mesh_overrides(quick, full=10, coarse=6) + le_te_overrides(quick)
    modes = ["modes.count=9", "modes.mn_max=[3,3]"] if quick else []
    extra = ["simulation.duration=0.1"] if quick else []
    base = common.case("isotropic_piezo_le_te", mesh + modes + extra)
    model = common.model_of(base)
    ol = OpenLoopLCO(model, base.aero.yaw_deg, base.aero.ca)
    runs, summary = {}, []
    for lam in LAMBDAS:
        for ctl in CONTROLLERS:
            c = common.case("isotropic_piezo_le_te", mesh + modes + extra + [f"control.controller={ctl}",
                                                                              f"aero.lambda={lam}"])
            key = f"{ctl}@{lam:g}"
            try:
                r = run_simulation(model, c, lam, ol=ol)
            except NumericalError as exc:       # no stabilising LQR/Kalman design at this lambda
                runs[key] = {"status": "design failed", "message": str(exc), "suppressed": False}
                summary.append((f"{key}: suppressed", "design failed", _paper(lam, ctl)))
                continue
            runs[key] = {"status": r.status, "suppressed": r.suppressed, "wmax_before": r.wmax_before,
                         "wmax_after": r.wmax_after, "peak_voltage": r.peak_voltage, "decay_rate": r.decay_rate,
                         "saturated_fraction": r.saturated_fraction, "t": r.t, "wmax_h": r.wmax_h,
                         "voltages": r.voltages, "est_error": r.est_error,
                         "q_dominant": r.q[:, np.argsort(-np.abs(r.q).max(axis=0))[:3]] / model.h,
                         "protocol": r.protocol}
            # compared: the verdict, the open-loop LCO amplitude and (suppressed runs only) the decay rate
            # of the small-amplitude tail; the saturated transient in between is chaotic (measured: peak
            # |V| 44 -> 105 V and W/h after 0.58 -> 0.70 on another machine), so its peaks are "(info) "
            # rows that the regression record does not compare
            summary += [(f"{key}: suppressed", r.suppressed, _paper(lam, ctl)),
                        (f"{key}: W_max/h before", r.wmax_before, None),
                        (f"{key}: W_max/h decay rate [1/s] (suppressed runs)",
                         r.decay_rate if r.suppressed else None, None),
                        (f"(info) {key}: W_max/h after", r.wmax_after, None),
                        (f"(info) {key}: peak |V|", r.peak_voltage, 152.0)]
    out = {"quick": quick, "patches": list(model.patch_names), "runs": runs, "summary": summary}
    out["files"] = {"json": str(common.save_json(NAME, out))}
    return out


def _paper(lam, ctl):
    """Paper Fig. 7 verdict at 1500 (LQR/EKF suppresses, LQG does not); nothing stated at 900."""
    return (ctl == "lqr-ekf") if lam == 1500.0 else None


def plot(res):
    import textwrap

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, len(LAMBDAS), figsize=(11, 8), sharex="col")
    for j, lam in enumerate(LAMBDAS):
        failed = [c for c in CONTROLLERS if "t" not in res["runs"][f"{c}@{lam:g}"]]
        if failed:   # no time history to draw: the reason goes into the panels
            msg = "\n".join(f"{c}: {res['runs'][f'{c}@{lam:g}']['status']}" for c in failed)
            note = "\n".join(textwrap.wrap(res["runs"][f"{failed[0]}@{lam:g}"].get("message", ""), 70)[:4])
            for i in range(3):
                ax[i, j].text(0.5, 0.5 if len(failed) == len(CONTROLLERS) else 0.1,
                              msg + (f"\n({note})" if note and i == 0 else ""),
                              transform=ax[i, j].transAxes, ha="center", va="center", fontsize=7)
                if len(failed) == len(CONTROLLERS):
                    ax[i, j].set(xticks=[], yticks=[])
        for ctl, col in zip(CONTROLLERS, ("C0", "C3")):
            r = res["runs"][f"{ctl}@{lam:g}"]
            if "t" not in r:
                ax[0, j].plot([], [], col, label=f"{ctl}: {r['status']}")
                continue
            t = np.asarray(r["t"])
            ax[0, j].semilogy(t, np.maximum(r["wmax_h"], 1e-8), col, lw=0.8, label=ctl)
            V = np.asarray(r["voltages"])
            for k, ls in enumerate(("-", "--")[:V.shape[1]]):
                ax[1, j].plot(t, V[:, k], col, ls=ls, lw=0.6, label=f"{ctl} {res['patches'][k]}")
            ax[2, j].semilogy(t, np.maximum(r["est_error"], 1e-12), col, lw=0.8, label=ctl)
        ax[0, j].set_title(f"lambda = {lam:g}, yaw 0"); ax[0, j].set_ylabel("W_max/h"); ax[0, j].legend(fontsize=7)
        ax[1, j].set_ylabel("V [V]")
        if ax[1, j].get_legend_handles_labels()[0]:
            ax[1, j].legend(fontsize=7)
        ax[2, j].set_ylabel("||x_hat - x|| (scaled)"); ax[2, j].set_xlabel("t [s]")
    fig.tight_layout()
    return common.save_png(fig, NAME)


if __name__ == "__main__":
    plot(common.cli_main(main))
