"""Early exit of a closed-loop run as suppressed (a cost measure of the lambda_max protocol).

Rule: a run may stop before its horizon, as ``"suppressed"``, when after switch-on W_max/h has
stayed below ``EARLY_FRACTION x wmax_tol`` and the estimation error below the same relative level
for :data:`PERIODS` consecutive LCO periods (the least-damped period of the linear plant,
:func:`panelflutter_cli.dynamics.linear.lco_period`), and the sampled linear closed loop at this
lambda is asymptotically stable: the spectral radius of its one-sample transition is below 1
(:func:`sampled_radius`). The estimation error's relative level is ``||x_hat - x|| / (omega_1 h)``
in the scaled coordinates ``[Omega q, q']`` (omega_1 the lowest retained mode frequency: the
largest displacement, in units of h, that an error of that norm can stand for). At that level the
cubic terms are ~1e-12 of the linear ones and the actuators far from saturation, so the linear
stable loop decays from there on. Off by default in
:func:`panelflutter_cli.control.closedloop.simulate`; the protocol turns it on
(``simulation.early_exit``).

The one-sample transition uses the zero-order-hold plant ``Phi = e^{A dt}``,
``Gamma = int_0^dt e^{A s} ds B`` (plant at the simulated lambda) and the design's gains:

* ``"lqr"``: ``Phi - Gamma K``;
* ``"lqg"``: ``[[Phi, -Gamma K], [Gy C, F - Gu K]]`` (C the design's output matrix, as the loop measures) with the discretised fixed-gain filter
  ``F, Gu, Gy`` of :func:`panelflutter_cli.control.ekf.discretize_filter` (as the loop runs it);
* ``"lqr-ekf"``: the same matrix with the steady-state Kalman gain of the design, the stated
  approximation of the EKF (whose gain converges to it on the linear plant).
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import expm

from panelflutter_cli.control.ekf import discretize_filter

#: Relative level, as a fraction of ``simulation.wmax_tol``, below which a run may stop early.
EARLY_FRACTION = 1e-3
#: LCO periods the response must stay below that level.
PERIODS = 3


@dataclasses.dataclass(frozen=True)
class EarlyExit:
    """Early-exit setting of one run.

    Attributes
    ----------
    level : float
        Relative level of W_max/h and of the scaled estimation error (``EARLY_FRACTION x wmax_tol``).
    periods : float
        LCO periods below it.
    radius : float
        Spectral radius of the sampled linear closed loop (< 1, else no early exit).
    """

    level: float
    periods: float
    radius: float


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation ``(Phi, Gamma)`` of ``x' = A x + B u`` over ``dt``."""
    N, m = B.shape
    Z = np.zeros((N + m, N + m))
    Z[:N, :N], Z[:N, N:] = A, B
    E = expm(Z * dt)
    return E[:N, :N], E[:N, N:]


def sampled_radius(design, plant_ss, controller: str, dt: float) -> float:
    """Spectral radius of the one-sample transition of the sampled linear closed loop (module docstring).

    Parameters
    ----------
    design : panelflutter_cli.control.design.ControllerDesign
    plant_ss : panelflutter_cli.control.statespace.StateSpace
        Linear plant at the simulated lambda (scaled coordinates).
    controller : {"lqr", "lqg", "lqr-ekf"}
    dt : float
        Sample period [s].
    """
    Phi, Gam = zoh(plant_ss.A, plant_ss.B, dt)
    K = design.K
    if controller == "lqr":
        T = Phi - Gam @ K
    else:
        ss = design.ss
        F, Gu, Gy = discretize_filter(ss.A, ss.B, ss.C, design.Ke, dt)
        T = np.block([[Phi, -Gam @ K], [Gy @ ss.C, F - Gu @ K]])
    return float(np.abs(np.linalg.eigvals(T)).max())


def early_exit_for(design, plant_ss, controller: str, dt: float, wmax_tol: float) -> EarlyExit | None:
    """The :class:`EarlyExit` of a run, or None when the sampled closed loop is not asymptotically
    stable (or there is no controller)."""
    if controller == "none":
        return None
    rho = sampled_radius(design, plant_ss, controller, dt)
    return EarlyExit(EARLY_FRACTION * wmax_tol, float(PERIODS), rho) if rho < 1.0 else None
