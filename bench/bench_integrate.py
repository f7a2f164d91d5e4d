"""Wall time per simulated second of a random 16-mode nonlinear modal model.

Compares scipy ``solve_ivp`` RK45 (rtol 1e-8) with a numpy full-tensor
right-hand side (baseline) against the compiled paths of
``panelflutter_cli.dynamics.integrate``; each line also gives the error at the end time
against a DOP853 rtol 1e-12 reference, relative to max |x| per component.
Run: ``python bench/bench_integrate.py [t_sim]``. Timings vary 2-5x run to run.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from panelflutter_cli.rom.forces import CubicForce
from panelflutter_cli.dynamics.integrate import ModalODE, default_dt, integrate_adaptive, integrate_fixed


def random_model(n: int = 16, seed: int = 0):
    """Panel-like random model: omega 300..7000 rad/s, stiffening quartic-potential cubic."""
    rng = np.random.default_rng(seed)
    omega = np.sort(rng.uniform(300, 7000, n))
    omega[0] = 300.0
    B = np.eye(n) + 0.05 * rng.standard_normal((n, n))
    M = B @ B.T * 0.5
    K = B @ np.diag(omega**2) @ B.T * 0.5
    K = K + 2e-3 * np.abs(K).max() * rng.standard_normal((n, n))
    C = 0.01 * M @ np.diag(omega)
    a = rng.standard_normal((3 * n, n))
    c = rng.uniform(0.5, 1.0, 3 * n) * 1e4 / 1e-6 / (3 * n)
    Kqq = np.einsum("k,kr,ks,kt,ku->rstu", c, a, a, a, a)
    Kq = 1e6 * rng.standard_normal((n, n, n)) / n
    return M, C, K, Kq, Kqq


def timed(f):
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def main(t_sim: float = 0.05) -> None:
    n = 16
    M, C, K, Kq, Kqq = random_model(n)
    cf = CubicForce.from_tensors(Kq, Kqq)
    ode = ModalODE.from_matrices(M, C, K, cf)
    x0 = np.concatenate([1e-3 * np.ones(n), np.zeros(n)])
    Minv = np.linalg.inv(M)
    path2 = np.einsum_path("rst,s,t->r", Kq, x0[:n], x0[:n], optimize="optimal")[0]
    path3 = np.einsum_path("rstu,s,t,u->r", Kqq, x0[:n], x0[:n], x0[:n], optimize="optimal")[0]

    def rhs_full(t, x):
        q, v = x[:n], x[n:]
        f = np.einsum("rst,s,t->r", Kq, q, q, optimize=path2) \
            + np.einsum("rstu,s,t,u->r", Kqq, q, q, q, optimize=path3)
        return np.concatenate([v, -Minv @ (C @ v + K @ q + f)])

    # warm the numba caches
    integrate_fixed(ode, x0, 1e-4)
    integrate_adaptive(ode, x0, 1e-4)
    ode.rhs(0.0, x0)
    ref = solve_ivp(ode.rhs, (0, t_sim), x0, method="DOP853", rtol=1e-12, atol=1e-16)
    xref = ref.y[:, -1]
    scale = np.abs(ref.y).max(axis=1)

    def err(xe):
        return float(np.max(np.abs(xe - xref) / scale))

    print(f"16 modes, omega_max = {ode.omega_max:.0f} rad/s, t_sim = {t_sim} s, "
          f"default RK4 dt = {default_dt(ode):.2e} s")
    print(f"{'method':48s} {'wall s / sim s':>14s} {'nfev':>8s} {'rel err':>9s}")
    rows = []
    w, r = timed(lambda: solve_ivp(rhs_full, (0, t_sim), x0, method="RK45", rtol=1e-8, atol=1e-14))
    rows.append(("solve_ivp RK45 rtol 1e-8, numpy full tensor", w, r.nfev, err(r.y[:, -1])))
    w, r = timed(lambda: solve_ivp(ode.rhs, (0, t_sim), x0, method="DOP853", rtol=1e-8, atol=1e-14))
    rows.append(("solve_ivp DOP853 rtol 1e-8, numba monomial rhs", w, r.nfev, err(r.y[:, -1])))
    for fac in (0.5, 0.2, 0.1):
        dt = default_dt(ode, fac)
        w, r = timed(lambda: integrate_fixed(ode, x0, t_sim, dt=dt, record_every=100))
        rows.append((f"compiled RK4 dt = {fac} / omega_max", w, r.nfev, err(r.x_final)))
    for rtol in (1e-6, 1e-8):
        w, r = timed(lambda: integrate_adaptive(ode, x0, t_sim, rtol=rtol, record_every=100))
        rows.append((f"compiled Dormand-Prince 5(4) rtol {rtol:g}", w, r.nfev, err(r.x_final)))
    for name, w, nfev, e in rows:
        print(f"{name:48s} {w / t_sim:14.3f} {nfev:8d} {e:9.1e}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 0.05)
