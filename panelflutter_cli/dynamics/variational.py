"""Variational equations of the nonlinear modal plant: state and state-transition matrix by compiled RK4.

``x' = f(x)`` (:func:`panelflutter_cli.dynamics.plant.rhs`) and ``Phi' = Df(x) Phi`` with the exact
Jacobian of the cubic force (:func:`panelflutter_cli.rom.forces.add_jacobian`), on the whole state
``[om q, q', x_a]`` (the lag states x_a of potential flow, if any, enter linearly); the loop polls for
interrupts like the integrators of :mod:`panelflutter_cli.dynamics.integrate`.
"""
from __future__ import annotations

import numpy as np
from panelflutter_cli.jit import njit, objmode

from panelflutter_cli.dynamics.integrate import ModalODE, check_x0
from panelflutter_cli.dynamics.plant import rhs, scratch
from panelflutter_cli.interrupt import POLL_STEPS, kernel_call, poll
from panelflutter_cli.rom.forces import FASTMATH, add_jacobian


@njit(cache=True, fastmath=FASTMATH)
def _variational_rhs(x, P, pl, b, dx, dP, work, J):
    """``x' = f(x)`` into dx (m,) and ``P' = Df(x) P`` into dP (m, m), m = 2n + n_a; J: scratch (n*n,)."""
    n = pl.om.shape[0]
    na = pl.rate.shape[0]
    rhs(x, b, pl, dx, work)
    q = work[0]                     # rhs left q = x[:n] / om there
    J[:] = pl.MK.ravel()
    add_jacobian(q, pl.nl, J, 1.0, 1.0)
    Jm = J.reshape(n, n)
    for r in range(n):
        dP[r, :] = pl.om[r] * P[n + r, :]
    Pq = np.empty((n, P.shape[1]))
    for s in range(n):
        Pq[s, :] = P[s, :] / pl.om[s]
    Pv = np.ascontiguousarray(P[n:2 * n, :])
    dP[n:2 * n, :] = -(Jm @ Pq) - pl.MC @ Pv
    if na:
        Pa = np.ascontiguousarray(P[2 * n:, :])
        dP[n:2 * n, :] -= pl.MD @ Pa
        dP[2 * n:, :] = pl.LF @ Pv
        for j in range(na):
            dP[2 * n + j, :] -= pl.rate[j] * Pa[j, :]


@njit(cache=True, fastmath=FASTMATH)
def _variational_loop(x0, P0, dt, nsteps, pl, b):
    """RK4 on the state and its variational equations; returns (x, P) after nsteps steps."""
    m = x0.shape[0]
    n = pl.om.shape[0]
    work = scratch(pl)
    J = np.empty(n * n)
    x, P = x0.copy(), P0.copy()
    kx = np.empty((4, m))
    kP = np.empty((4, m, P0.shape[1]))
    for k in range(nsteps):
        if k % POLL_STEPS == 0:
            with objmode(stop="int64"):
                stop = poll()
            if stop:
                break  # kernel_call raises on return
        _variational_rhs(x, P, pl, b, kx[0], kP[0], work, J)
        _variational_rhs(x + 0.5 * dt * kx[0], P + 0.5 * dt * kP[0], pl, b, kx[1], kP[1], work, J)
        _variational_rhs(x + 0.5 * dt * kx[1], P + 0.5 * dt * kP[1], pl, b, kx[2], kP[2], work, J)
        _variational_rhs(x + dt * kx[2], P + dt * kP[2], pl, b, kx[3], kP[3], work, J)
        x = x + dt / 6.0 * (kx[0] + 2.0 * kx[1] + 2.0 * kx[2] + kx[3])
        P = P + dt / 6.0 * (kP[0] + 2.0 * kP[1] + 2.0 * kP[2] + kP[3])
    return x, P


def integrate_variational(ode: ModalODE, x0, t_end: float, nsteps: int) -> tuple[np.ndarray, np.ndarray]:
    """State and state-transition matrix after ``t_end`` [s]: RK4 with ``nsteps`` equal steps.

    Integrates ``x' = f(x)``, ``Phi' = Df(x) Phi``, ``Phi(0) = I`` (the variational equations,
    exact Jacobian of the cubic force, :func:`panelflutter_cli.rom.forces.add_jacobian`).

    Returns
    -------
    x : ndarray, shape (m,)
        m = 2n + n_a (the lag states of the plant, if any, after ``[q, q']``).
    Phi : ndarray, shape (m, m)
    """
    x0 = check_x0(ode, x0)
    if ode.plant.nl.nz != ode.n:
        raise ValueError("integrate_variational: the force must depend on q only (nz = n).")
    if not t_end > 0 or nsteps < 1:
        raise ValueError("`t_end` and `nsteps` must be positive.")
    m = x0.size
    with kernel_call():
        return _variational_loop(x0, np.eye(m), float(t_end) / int(nsteps), int(nsteps), ode.plant, ode.b)
