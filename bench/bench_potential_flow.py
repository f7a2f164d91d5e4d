"""Cost of the potential-flow aerodynamics: building Q(k) and its rational fit for 16 modes, and the
closed-loop step with the lag states against first-order piston theory, in one run.

Case: ``configs/isotropic_piezo_le_te.yaml`` (10 x 10 mesh, 16 modes (1,1)..(4,4), LE/TE patches),
yaw 0, c_a = 0.01, at M = 1.2 and 2.0 (default k_max, quadrature and fit tolerance of the case keys).

(1) ``tabulate``: the table of Q (quadrature set-up, mode sampling, the forces at the tabulated reduced
frequencies) and the fit (the fewest lag roots that meet 1 %).
(2) The compiled sampled loop of the closed-loop simulation (:func:`panelflutter_cli.control.loop.run_loop`,
LQR on the true state, 10 kHz, RK4 substeps, |V| <= 152 V) on the plant with piston theory (32 states)
and with the lag states (32 + 16 n_lag), the same gain design for both: LQR on the linear model's
omega-scaled state (``Q = I``, ``R = I``, scipy's CARE).
(3) ``flutter simulate``'s closed loop itself (:func:`panelflutter_cli.control.closedloop.simulate`, the
case's design: ``control.lag_design: augmented``, the estimators with the lag states) for LQR, LQG and
LQR/EKF, piston theory against potential flow at M = 2, from q_1 = 0.01 h, no early exit.
Timings on a shared machine vary 2-5 x run to run (report ``uptime``).

Run: ``python bench/bench_potential_flow.py [t_sim] [reps]``.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

from panelflutter_cli.aero.model import PotentialFlow, tabulate, with_aero
from panelflutter_cli.case import load_case
from panelflutter_cli.control.closedloop import substeps
from panelflutter_cli.control.loop import Controller, LoopArgs, run_loop
from panelflutter_cli.dynamics.linear import augmented_matrix, first_order_matrix, mass_normalized
from panelflutter_cli.dynamics.plant import make_plant
from panelflutter_cli.rom.forces import CubicForce
from panelflutter_cli.stages.aero import settings_of
from panelflutter_cli.stages.modal import load_or_build_modal
from panelflutter_cli.store.cache import cache_dir

REPO = Path(__file__).resolve().parents[1]
LAM, CA, RATE = 600.0, 0.01, 10000.0


def loop_cost(model, lam: float, t_sim: float, reps: int) -> dict:
    """Wall time per simulated second of the LQR loop on ``model`` (lag states of ``model.aero`` if any)."""
    M, C, K = model.linear_matrices(lam, 0.0, CA)
    lag = model.lag_states(lam, 0.0, CA)
    om = np.asarray(model.omega, float)
    pl = make_plant(M, C, K, CubicForce.from_model(model), om=om, Bv=model.Bv, lag=lag)
    Minv, MK, MC = mass_normalized(M, C, K)
    A = first_order_matrix(MK, MC, om)
    if lag.size:
        A = augmented_matrix(A, pl.rate, pl.LF, pl.MD)
    N, n, m = A.shape[0], model.n, model.Bv.shape[1]
    B = np.zeros((N, m))
    B[n:2 * n] = pl.MB
    P = sla.solve_continuous_are(A, B, np.eye(N), np.eye(m))
    Kg = np.ascontiguousarray(B.T @ P)
    res = float(np.abs(A.T @ P + P @ A - P @ B @ Kg + np.eye(N)).max() / np.abs(P).max())
    dt = 1.0 / RATE
    ns = int(round(t_sim / dt))
    nsub = substeps(A, dt)
    c = np.ascontiguousarray
    args = LoopArgs(ctrl=int(Controller.LQR), ns=ns, nsub=nsub, k_on=0, rec=4, dt=dt, K=Kg, vmax=152.0,
                    C=np.zeros((0, N)), Qd=np.zeros((N, N)), Rd=np.zeros((0, 0)), mode=0, info=False,
                    CtRi=np.zeros((N, 0)), CtRiC=np.zeros((N, N)), F=np.eye(N), Gu=np.zeros((N, m)),
                    Gy=np.zeros((N, 0)), Wh=c(model.w_modes / model.h), qlim=100.0 * model.h, Cm=np.zeros((0, N)))
    x0 = np.zeros(N)
    x0[:n] = om * 0.01 * model.h
    run_loop(x0, np.zeros(N), np.eye(N), pl, args._replace(ns=10), pl)          # compile
    walls = []
    for _ in range(reps):
        t0 = time.perf_counter()
        run_loop(x0, np.zeros(N), np.eye(N), pl, args, pl)
        walls.append(time.perf_counter() - t0)
    w = float(np.median(walls))
    return {"states": N, "substeps": nsub, "wall_per_sim_s": w / t_sim, "us_per_sample": 1e6 * w / ns,
            "care_residual": res}


def simulate_cost(model, case, controller: str, t_sim: float, reps: int) -> dict:
    """Wall time per simulated second of ``closedloop.simulate`` with ``controller`` (the case's design, lambda
    `LAM`), the loop's state size and its RK4 / EKF-covariance substeps."""
    from panelflutter_cli.control.closedloop import simulate
    from panelflutter_cli.control.config import ClosedLoopConfig, Controller as Ctl, Flight

    config = ClosedLoopConfig.from_case(case, model).replace(controller=Ctl.parse(controller), early_exit=False,
                                                             duration=t_sim, control_on=0.0)
    flight = Flight(LAM, 0.0, CA)
    from panelflutter_cli.control.design import controller_design
    design = controller_design(model, flight, config)
    simulate(model, flight, config.replace(duration=10 * config.dt), design=design)      # compile
    walls = []
    for _ in range(reps):
        sim = simulate(model, flight, config, design=design)
        walls.append(sim.wall_s)
    N = 2 * model.n + model.lag_states(LAM, 0.0, CA).size
    return {"states": N, "substeps": sim.protocol["rk4_substeps"], "wall_per_sim_s": float(np.median(walls)) / t_sim}


def main(t_sim: float = 0.2, reps: int = 3) -> dict:
    print(f"load: {os.getloadavg()}", flush=True)
    case = load_case(REPO / "configs" / "isotropic_piezo_le_te.yaml",
                     ["aero.theory=potential-flow", "aero.mach=2", f"aero.ca={CA}"])
    model, _, _ = load_or_build_modal(case, cache_dir(None))
    out = {}
    with threadpool_limits(limits=1, user_api="blas"):
        rows = {"piston theory": loop_cost(model, LAM, t_sim, reps)}
        for mach in (1.2, 2.0):
            c = case.model_copy(update={"aero": case.aero.model_copy(update={"mach": mach})})
            st = settings_of(c, model)
            t0 = time.perf_counter()
            tab = tabulate(model, mach, 0.0, st)
            build = time.perf_counter() - t0
            out[mach] = {"build_s": build, "table_s": tab.t_table_s,
                         "fit_s": tab.t_fit_s, "n_lags": int(tab.fit.poles.size), "fit_error": tab.fit.max_error,
                         "samples": tab.n_samples, "k_max": st.k_max}
            print(f"M = {mach:g}: Q(k) of {model.n} modes at {tab.k.size} k up to {st.k_max:.2f} and the fit: {build:.1f} s "
                  f"(table {tab.t_table_s:.1f} s with {tab.n_samples} samples, "
                  f"fit {tab.t_fit_s:.1f} s: {tab.fit.poles.size} lag roots, error {100 * tab.fit.max_error:.2g} %)",
                  flush=True)
            rows[f"potential flow M = {mach:g}"] = loop_cost(with_aero(model, PotentialFlow(mach, 0.0, tab.fit)),
                                                           LAM, t_sim, reps)
    print(f"\nLQR closed loop, 10 kHz, lambda = {LAM:g}, c_a = {CA:g}, {t_sim:g} s simulated, median of {reps}:")
    print(f"{'plant':<24} {'states':>7} {'substeps':>9} {'s per sim s':>12} {'us/sample':>10} {'CARE res':>9}")
    for k, r in rows.items():
        print(f"{k:<24} {r['states']:>7} {r['substeps']:>9} {r['wall_per_sim_s']:>12.3f} {r['us_per_sample']:>10.1f} "
              f"{r['care_residual']:>9.1e}")
    out["loop"] = rows
    with threadpool_limits(limits=1, user_api="blas"):
        pf2 = with_aero(model, PotentialFlow(2.0, 0.0, tabulate(model, 2.0, 0.0, settings_of(case, model)).fit))
        sims = {}
        for ctl in ("lqr", "lqg", "lqr-ekf"):
            for name, mdl in (("piston theory", model), ("potential flow M = 2", pf2)):
                sims[(ctl, name)] = simulate_cost(mdl, case, ctl, t_sim / (10 if ctl == "lqr-ekf" else 1), reps)
    print(f"\nflutter simulate's closed loop (closedloop.simulate), 10 kHz, lambda = {LAM:g}, median of {reps}:")
    print(f"{'controller':<9} {'plant':<22} {'states':>7} {'substeps':>9} {'s per sim s':>12} {'vs piston':>10}")
    for (ctl, name), r in sims.items():
        ref = sims[(ctl, "piston theory")]["wall_per_sim_s"]
        print(f"{ctl:<9} {name:<22} {r['states']:>7} {r['substeps']:>9} {r['wall_per_sim_s']:>12.3f} "
              f"{r['wall_per_sim_s'] / ref:>9.1f}x")
    print(f"load: {os.getloadavg()}")
    out["simulate"] = {f"{c} / {n}": r for (c, n), r in sims.items()}
    return out


if __name__ == "__main__":
    args = [float(a) for a in sys.argv[1:]]
    main(args[0] if args else 0.2, int(args[1]) if len(args) > 1 else 3)
