"""Early exit of a closed-loop run as suppressed (a cost measure of the lambda_max protocol).

Rule: a run may stop before its horizon, as ``"suppressed"``, when after switch-on W_max/h has
stayed below ``EARLY_FRACTION x wmax_tol`` and the estimation error below the same relative level
for :data:`PERIODS` consecutive LCO periods (the least-damped period of the linear plant,
:func:`panelflutter_cli.dynamics.linear.lco_period`), and the sampled linear closed loop at this
lambda is asymptotically stable: the spectral radius of its one-sample transition is below 1.
The estimation error's relative level is ``||x_hat - x|| / (omega_1 h)``
in the scaled coordinates ``[Omega q, q']`` (omega_1 the lowest retained mode frequency: the
largest displacement, in units of h, that an error of that norm can stand for). At that level the
cubic terms are ~1e-12 of the linear ones and the actuators far from saturation, so the linear
stable loop decays from there on. Off unless the closed-loop configuration asks for it
(``ClosedLoopConfig.early_exit``, ``simulation.early_exit`` of the protocol's cases).

The one-sample transition is :func:`panelflutter_cli.control.sampled.sampled_transition`, the same
matrix whose eigenvalues :func:`panelflutter_cli.control.closedloop_modes.closed_loop_spectrum`
reports as the sampled-data spectrum: the plant at the simulated lambda under zero-order hold, the
design's gains, the LQG's discretised filter as the loop runs it and, for LQR/EKF, the EKF about
rest with its steady-state discrete gain.
"""
from __future__ import annotations

import dataclasses

from panelflutter_cli.control.config import Controller
from panelflutter_cli.control.sampled import sampled_transition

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


def sampled_radius(design, plant_ss, controller: Controller, dt: float, estimator_ss=None, plant_lag=None) -> float:
    """Spectral radius of the one-sample transition of the sampled linear closed loop
    (:func:`panelflutter_cli.control.sampled.sampled_transition`; ``estimator_ss`` the EKF's model,
    default the plant; ``plant_lag`` the plant's aerodynamic lag states)."""
    return sampled_transition(design, plant_ss, controller, dt, estimator_ss, plant_lag).radius


def early_exit_for(design, plant_ss, controller: Controller, dt: float, wmax_tol: float,
                   estimator_ss=None, plant_lag=None) -> EarlyExit | None:
    """The :class:`EarlyExit` of a run, or None when the sampled closed loop is not asymptotically
    stable (or there is no controller). With the plant's lag states (``plant_lag``, potential flow)
    the check is on the loop with them."""
    if not controller.feedback:
        return None
    rho = sampled_radius(design, plant_ss, controller, dt, estimator_ss, plant_lag)
    return EarlyExit(EARLY_FRACTION * wmax_tol, float(PERIODS), rho) if rho < 1.0 else None
