"""Open-loop 16-mode simulation of 1 s physical time: project path vs a plain SciPy baseline.

Baseline (what a careful user writes without this tool): ``solve_ivp(method="RK45", rtol=1e-8)``
with a numpy right-hand side using the full Kqq tensor. Project path: the compiled fixed-step RK4
of ``lco_time`` (dt = 0.1/omega_max) and the compiled Dormand-Prince 5(4). Both start from the same
converged LCO state of ``isotropic_piezo_le_te.yaml`` at lambda = 900 (yaw 0); accuracy is W_max/h
over the last 0.1 s against a DOP853 rtol 1e-10 reference (target: within 0.5 %).
Run: ``python bench/bench_openloop.py [t_sim] [repeats]``.
"""
from __future__ import annotations

import sys

import numpy as np
from scipy.integrate import solve_ivp

from common import alternate, load_model

from panelflutter_cli.rom.forces import CubicForce
from panelflutter_cli.dynamics.integrate import ModalODE, integrate_adaptive, integrate_fixed
from panelflutter_cli.dynamics.lco_time import lco_time

LAM, YAW, CA = 900.0, 0.0, 0.01


def wmax_last(model, t, q, window=0.1):
    sel = t >= t[-1] - window
    return float(np.abs(q[sel] @ model.w_modes.T).max() / model.h)


def main(t_sim: float = 1.0, repeats: int = 3) -> dict:
    case, model = load_model("isotropic_piezo_le_te.yaml")
    n = model.n
    x0 = lco_time(model, LAM, YAW, CA, t_max=3.0).x_final
    M, C, K = model.linear_matrices(LAM, YAW, CA)
    Minv = np.linalg.inv(M)
    Kq, Kqq = model.Kq, model.Kqq

    def rhs_full(t, x):
        q, v = x[:n], x[n:]
        f = np.einsum("rst,s,t->r", Kq, q, q) + np.einsum("rstu,s,t,u->r", Kqq, q, q, q)
        return np.concatenate([v, -Minv @ (C @ v + K @ q + f)])

    ode = ModalODE.from_matrices(M, C, K, CubicForce.from_model(model))
    dt = 0.1 / ode.omega_max
    t_eval = np.arange(0.0, t_sim, 2e-5)

    def baseline():
        s = solve_ivp(rhs_full, (0, t_sim), x0, method="RK45", rtol=1e-8, t_eval=t_eval)
        return wmax_last(model, s.t, s.y[:n].T)

    def rk4():
        r = integrate_fixed(ode, x0, t_sim, dt=dt, record_every=1)
        return wmax_last(model, r.t, r.x[:, :n])

    def dp5():
        r = integrate_adaptive(ode, x0, t_sim, rtol=1e-6, record_every=1)
        return wmax_last(model, r.t, r.x[:, :n])

    rk4(); dp5()                                   # compile / load the numba caches
    ref_sol = solve_ivp(ode.rhs, (0, t_sim), x0, method="DOP853", rtol=1e-10, atol=1e-14, dense_output=True)
    tt = np.arange(t_sim - 0.1, t_sim, 1e-6)
    ref = float(np.abs(ref_sol.sol(tt)[:n].T @ model.w_modes.T).max() / model.h)
    res = alternate({"baseline RK45 rtol 1e-8 (numpy full tensor)": baseline,
                     "project RK4 dt=0.1/omega_max (numba)": rk4,
                     "project DP5 rtol 1e-6 (numba)": dp5}, repeats)
    base = res["baseline RK45 rtol 1e-8 (numpy full tensor)"][0]
    print(f"open loop, 16 modes, {t_sim:g} s physical, lambda={LAM:g}; reference W/h = {ref:.5f} (DOP853 1e-10)")
    print(f"{'path':<46} {'median wall [s]':>15} {'speed-up':>9} {'W/h err':>9}")
    out = {}
    for k, (t, w) in res.items():
        err = abs(w - ref) / ref
        print(f"{k:<46} {t:15.3f} {base / t:9.1f} {100 * err:8.3f}%")
        out[k] = {"wall_s": t, "speedup": base / t, "wmax_rel_err": err}
    return out


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:2]), *(int(a) for a in sys.argv[2:3]))
