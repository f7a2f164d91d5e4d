"""Estimator under the stated noise: the fixed-gain Kalman filter's measured error covariance against the
steady-state Riccati covariance, in the linear regime (lambda = 0.8 lambda_cr, panel near rest).

The grouped configuration (``configs/isotropic_grouped_patches.yaml``) with LQG at 0.8 lambda_cr, yaw 0:
sensor noise and a band-limited uniform pressure as stated in :data:`NOISE`; the Kalman filter is
designed with the intensities of :func:`panelflutter_cli.control.noise.estimator_intensities`, the
plant starts at rest, and after a burn-in of :data:`BURN_IN_S` the estimation error ``x_hat - x``
(scaled state) is sampled at every controller sample. Compared: ``E||x_hat - x||^2`` with
``trace(P)`` of the filter Riccati equation (:func:`panelflutter_cli.control.riccati.kalman`). Its
sampling error is the batch-means standard error (:data:`BATCHES` batches, each far longer than the
error's correlation time). The pressure band edge (4 kHz at the 10 kHz controller rate) lies above
every retained mode, so the Riccati equation's white process noise is the simulated one over the
panel's band. Full run: 16 modes; quick: 4 modes; 30 s of simulated time each.
"""
from __future__ import annotations

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common
from panelflutter_cli.control.config import ClosedLoopConfig, Flight, sensor_count
from panelflutter_cli.control.estimator_error import BATCHES, BURN_IN_S, covariance_check
from panelflutter_cli.control.noise import NoiseLevels
from panelflutter_cli.dynamics.linear import flutter_boundary

NAME = "robust_estimator"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
CASE = "isotropic_grouped_patches"
#: charge noise density [C/sqrt(Hz)], pressure RMS [Pa], band edge [Hz]
NOISE = {"density": 1e-9, "rms": 1.0, "band_hz": 4000.0}
QUICK_OV = ["modes.count=4", "modes.mn_max=[2, 2]"]
LAM_RATIO = 0.8


def check(case, model, duration: float = 30.0) -> dict:
    """:func:`panelflutter_cli.control.estimator_error.covariance_check` of ``case`` at ``LAM_RATIO x
    lambda_cr`` with :data:`NOISE`, as the study's record."""
    config = ClosedLoopConfig.from_case(case, model)
    flight = Flight(LAM_RATIO * flutter_boundary(model, case.aero.yaw_deg, case.aero.ca).lambda_cr,
                    case.aero.yaw_deg, case.aero.ca)
    levels = NoiseLevels(np.full(sensor_count(config), NOISE["density"] * np.sqrt(0.5 / config.dt)), NOISE["rms"],
                         NOISE["band_hz"])
    c = covariance_check(model, flight, config, levels, duration)
    return {"lambda": c.lam, "lambda_ratio": LAM_RATIO, "trace_measured": c.trace_measured,
            "trace_riccati": c.trace_riccati, "relative_difference": c.relative_difference,
            "relative_sampling_error": c.relative_sampling_error, "wmax_over_h_max": c.wmax_over_h_max,
            "samples": c.samples, "noise": NOISE, "duration_s": duration, "batches": BATCHES,
            "burn_in_s": BURN_IN_S, "diverged": c.diverged}


def main(quick: bool = False) -> dict:
    case = common.case(CASE, QUICK_OV if quick else [])
    res = check(case, common.model_of(case))
    out = dict(res, quick=quick, summary=[
        ("Kalman filter E||x_hat - x||^2 / trace(P_Riccati) - 1 (linear regime, 0.8 lambda_cr)",
         res["relative_difference"], 0.0),
        ("(info) its batch-means standard error (relative)", res["relative_sampling_error"], None),
        ("(info) largest W_max/h of the run (linear regime)", res["wmax_over_h_max"], None)])
    common.save_json(NAME + ("_quick" if quick else ""), out)
    return out


def plot(out: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.bar(["measured (2 s.e.)", "Riccati trace(P)"], [out["trace_measured"], out["trace_riccati"]],
           yerr=[out["relative_sampling_error"] * out["trace_riccati"] * 2, 0], capsize=4, color=["C0", "C1"])
    n = out["noise"]
    ax.text(0.02, 0.02, f"{n['density']:g} C/sqrt(Hz), {n['rms']:g} Pa RMS to {n['band_hz']:g} Hz; "
            f"{out['samples']} samples, {out['batches']} batches; max W/h {out['wmax_over_h_max']:.2g}",
            transform=ax.transAxes, fontsize=8)
    ax.set_ylabel(r"$E\|\hat x - x\|^2$ [(m/s)$^2$]")
    ax.set_title(f"LQG at {out['lambda_ratio']:g} $\\lambda_{{cr}}$: {100 * out['relative_difference']:+.1f} %")
    fig.tight_layout()
    common.save_png(fig, NAME + ("_quick" if out["quick"] else ""), cases=(CASE,))


if __name__ == "__main__":
    plot(common.cli_main(main))
