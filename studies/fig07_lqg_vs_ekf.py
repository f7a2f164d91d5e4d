"""Paper Fig. 7: LQG vs LQR/EKF with the yaw-0 LE/TE patches (PZT5A only in the patch cells,
``configs/isotropic_le_te_patches.yaml``), at lambda = 1500 (paper) and at 900, where LQG fails and
LQR/EKF suppresses. With y-symmetric patches the n-even family is uncontrollable above its own
flutter point (lambda_lin ~ 1051): at 1500 no full design exists, and both loops run the
reduced-order design (``control.reduced_order``), which leaves that family out, so neither
suppresses; each run's ``design`` and ``left_out`` say so."""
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

from panelflutter_cli.control.config import Controller
from panelflutter_cli.dynamics.lco_time import OpenLoop
from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.stages.control import run_simulation
from panelflutter_cli.plots.control import lqg_vs_ekf

NAME = "fig07_lqg_vs_ekf"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
LAMBDAS = (1500.0, 900.0)
CONTROLLERS = ("lqg", "lqr-ekf")


def main(quick: bool = False) -> dict:
    mesh = common.mesh_overrides(quick, full=10, coarse=6) + le_te_overrides(quick)
    modes = ["modes.count=9", "modes.mn_max=[3,3]"] if quick else []
    extra = ["simulation.duration=0.1"] if quick else []
    base = common.case("isotropic_le_te_patches", mesh + modes + extra)
    model = common.model_of(base)
    ol = OpenLoopLCO(model, base.aero.yaw_deg, base.aero.ca)
    runs, summary = {}, []
    for lam in LAMBDAS:
        open_loop = ol.start(lam)[1]   # non-periodic: the run starts from the state after the transient
        summary.append((f"(info) open loop at {lam:g}", open_loop.time_status, None))
        for ctl in CONTROLLERS:
            c = common.case("isotropic_le_te_patches", mesh + modes + extra + [f"control.controller={ctl}",
                                                                              f"aero.lambda={lam}"])
            key = f"{ctl}@{lam:g}"
            try:
                r = run_simulation(model, c, lam, ol=ol)
            except NumericalError as exc:       # no stabilising LQR/Kalman design at this lambda
                runs[key] = {"status": "design failed", "message": str(exc), "suppressed": False}
                summary.append((f"{key}: suppressed", "design failed", _paper(lam, ctl)))
                continue
            runs[key] = {"status": "diverged" if r.diverged else "ok", "suppressed": r.suppressed, "wmax_before": r.wmax_before,
                         "wmax_after": r.wmax_after, "peak_voltage": r.peak_voltage, "decay_rate": r.decay_rate,
                         "saturated_fraction": r.saturated_fraction, "t": r.t, "wmax_h": r.wmax_h,
                         "voltages": r.voltages, "est_error": r.est_error,
                         "q_dominant": r.q[:, np.argsort(-np.abs(r.q).max(axis=0))[:3]] / model.h,
                         "design": r.protocol["design"], "left_out": r.protocol["left_out"],
                         "open_loop": open_loop.time_status,
                         "protocol": r.protocol}
            # compared: the verdict, the open-loop LCO amplitude and (suppressed runs only) the decay rate
            # of the small-amplitude tail; the saturated transient in between is chaotic (measured: peak
            # |V| 44 -> 105 V and W/h after 0.58 -> 0.70 on another machine), so its peaks are "(info) "
            # rows that the regression record does not compare
            summary += [(f"{key}: suppressed", r.suppressed, _paper(lam, ctl)),
                        # a non-periodic open loop's state after 3 s hinges on round-off: informational
                        (("" if open_loop == OpenLoop.PERIODIC else "(info) ") + f"{key}: W_max/h before",
                         r.wmax_before, None),
                        (f"{key}: W_max/h decay rate [1/s] (suppressed runs)",
                         r.decay_rate if r.suppressed else None, None),
                        (f"{key}: design", r.protocol["design"], None),
                        (f"(info) {key}: W_max/h after", r.wmax_after, None),
                        (f"(info) {key}: peak |V|", r.peak_voltage, 152.0)]
    out = {"quick": quick, "patches": list(model.patch_names), "runs": runs, "summary": summary}
    out["files"] = {"json": str(common.save_json(NAME, out))}
    return out


def _paper(lam, ctl):
    """Paper Fig. 7 verdict at 1500 (LQR/EKF suppresses, LQG does not); nothing stated at 900."""
    return (Controller.parse(ctl) is Controller.LQR_EKF) if lam == 1500.0 else None


def plot(res):
    """W_max/h, voltages and estimation error of both controllers at each lambda."""
    return common.save_png(lqg_vs_ekf(res, LAMBDAS, CONTROLLERS), NAME, cases=("isotropic_le_te_patches",))


if __name__ == "__main__":
    plot(common.cli_main(main))
