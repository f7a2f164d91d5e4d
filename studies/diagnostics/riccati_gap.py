"""Diagnostic of the full model: where the Kalman Riccati backward errors of accurate designs and of
equations without a solution lie, against the acceptance threshold of
:mod:`panelflutter_cli.control.riccati` (`RESIDUAL_TOL`, and its reporting band `RESIDUAL_MARGIN`).

The LE/TE case (``configs/isotropic_le_te_patches.yaml``, full mesh, 16 modes, charge sensing, yaw 0)
at ``lambda = lambda_cr (1 + 0.04 k)``, k = 0 .. 39 (past the flutter of the n-even family, which the
y-symmetric patches cannot observe), for the filter weights ``R_e x`` :data:`RE_SCALES`. At each point,
over four builds (1 and 2 BLAS threads, and two 1e-13 relative perturbations of the modal matrices):

* the bare Schur solve's backward error (``scipy.linalg.solve_continuous_are``, the PBH refusal
  bypassed; infinite where it finds no finite solution);
* the backward error after the one Newton-Kleinman step (what `kalman` accepts or refuses), where
  the step is defined (``A^T - C^T K_0^T`` Hurwitz);
* the spread of the gain ``K_e`` over the four builds (relative Frobenius norm).

Run: ``python studies/diagnostics/riccati_gap.py`` (about 2 min on 2 cores; the modal model is built
or read from the studies' cache). Writes ``studies/out/riccati_gap.json`` and prints a table.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from studies import common  # noqa: E402

CASE = "isotropic_le_te_patches"
RE_SCALES = (1.0, 1e-6, 1e-7, 1e-8)
STEPS = range(0, 80, 2)          # k of lambda_cr (1 + 0.02 k)
NAME = "riccati_gap"


def _builds(model):
    """The four builds: (BLAS threads, modal model)."""
    from tests.regression.perturb import DESIGN_BUILDS, noisy_modal
    return [(threads, noisy_modal(model, rel, seed)) for threads, rel, seed in DESIGN_BUILDS]


def point(builds, lam: float, ca: float, actuators, sensors, re_mode: str, re_scale: float) -> dict:
    """Residuals and gain spread at one lambda and R_e factor (module notes)."""
    from scipy.linalg import solve_continuous_are
    from threadpoolctl import threadpool_limits

    from panelflutter_cli.control.riccati import kleinman_step, measurement_noise, riccati_residual
    from panelflutter_cli.control.statespace import design_model
    schur, newton, gains = [], [], []
    for threads, m in builds:
        with threadpool_limits(threads, "blas"):
            ss = design_model(m, lam, 0.0, ca, actuators, sensors)
            A, C = ss.A.T, ss.C.T                       # the filter equation as its dual LQR
            Q, R = np.eye(A.shape[0]), measurement_noise(ss.C, re_mode) * re_scale
            try:
                P0 = solve_continuous_are(A, C, Q, R)
            except (np.linalg.LinAlgError, ValueError):
                schur.append(float("inf"))
                continue
            P0 = 0.5 * (P0 + P0.T)
            schur.append(riccati_residual(A, C, Q, R, P0))
            P1, _ = kleinman_step(A, C, Q, R, P0)
            if P1 is not None:
                newton.append(riccati_residual(A, C, Q, R, P1))
                gains.append(np.linalg.solve(R, ss.C @ P1).T)
    spread = (max(np.linalg.norm(g - gains[0]) / np.linalg.norm(gains[0]) for g in gains)
              if len(gains) == len(builds) else float("nan"))
    return {"lam": lam, "re_scale": re_scale, "schur_max": max(schur),
            "newton_max": max(newton) if len(newton) == len(builds) else float("nan"), "gain_spread": spread}


def main() -> dict:
    from panelflutter_cli.control.config import ClosedLoopConfig
    from panelflutter_cli.control.riccati import RESIDUAL_MARGIN, RESIDUAL_TOL
    from panelflutter_cli.dynamics.linear import flutter_boundary
    case = common.case(CASE, ["control.controller=lqg"])
    model = common.model_of(case)
    cfg = ClosedLoopConfig.from_case(case, model)
    ca = case.aero.ca
    lam_cr = float(flutter_boundary(model, 0.0, ca).lambda_cr)
    builds = _builds(model)
    rows = [point(builds, lam_cr * (1 + 0.02 * k), ca, cfg.actuators, cfg.sensors, cfg.re_mode, s)
            for k in STEPS for s in RE_SCALES]
    print(f"{'lambda':>8} {'R_e x':>6} {'Schur':>9} {'Newton':>9} {'K_e spread':>10}")
    for r in rows:
        print(f"{r['lam']:8.1f} {r['re_scale']:6g} {r['schur_max']:9.2e} {r['newton_max']:9.2e} {r['gain_spread']:10.1e}")
    ok = [r["newton_max"] for r in rows if np.isfinite(r["newton_max"])]
    no = [r["schur_max"] for r in rows if not np.isfinite(r["newton_max"])]
    res = {"case": CASE, "lambda_cr": lam_cr, "threshold": RESIDUAL_TOL, "margin": RESIDUAL_MARGIN, "rows": rows,
           "accurate_worst": max(ok), "no_solution_least": min(no) if no else None,
           "accurate_lambda_max": max(r["lam"] for r in rows if np.isfinite(r["newton_max"])),
           "gain_spread_worst": max(r["gain_spread"] for r in rows if np.isfinite(r["newton_max"]))}
    print(f"accurate designs: worst backward error {res['accurate_worst']:.2e} = threshold "
          f"{RESIDUAL_TOL:.2e} / {RESIDUAL_TOL / res['accurate_worst']:.0f}; K_e spread <= "
          f"{res['gain_spread_worst']:.1e}; no solution (lambda > {res['accurate_lambda_max']:.1f}): least "
          + (f"{res['no_solution_least']:.2e} = {res['no_solution_least'] / RESIDUAL_TOL:.1e} x threshold" if no else "none"))
    path = common.out_dir() / f"{NAME}.json"
    path.write_text(json.dumps(res, indent=1, default=float))
    print(f"wrote {path}")
    return res


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1].startswith("--out-dir="):   # default studies/out
        common.OUT = Path(sys.argv[1].split("=", 1)[1]).resolve()
    main()
