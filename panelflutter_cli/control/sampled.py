"""The sampled closed loop on the linear plant: the plant at the simulated lambda, zero-order hold,
the discretised filters, and the one-sample transition that the early exit and the spectrum share.

The loop of :mod:`panelflutter_cli.control.loop` over one controller sample ``dt``, linearised about
rest (no saturation), in the omega-scaled state of :mod:`panelflutter_cli.control.statespace`:
measure ``y_k = C_m x_k`` (``C_m`` the simulated plant's output matrix), hold ``u_k`` over the sample
(exact zero-order hold ``Phi = expm(A dt)``, ``Gamma = int_0^dt expm(A s) ds B``), advance the
estimator. :func:`sampled_transition` returns that map:

* LQR: ``x_{k+1} = (Phi - Gamma K) x_k``;
* LQG: ``[x; x_hat]`` with the ZOH-discretised fixed-gain filter the loop runs (:func:`lqg_filter`,
  the design model, projected on the estimated subspace of a reduced-order design):
  ``[[Phi, -Gamma K], [G_y C_m, F - G_u K]]``;
* LQR/EKF: ``[x; x_hat^-]`` (``x_hat^-`` the a-priori estimate) with the EKF linearised about rest,
  its gain at its steady state (:func:`ekf_steady_gain`: the discrete Riccati equation of the EKF's
  covariance recursion, Taylor-4 transition, ``Q_d = Q_e dt``, ``R_d = R_e / dt``) and its
  prediction on the estimator's model (the plant at lambda, or the design model when the plant is
  another one): update ``x_hat^+ = (I - L C) x_hat^- + L C_m x``, ``u = -K x_hat^+``,
  ``x_hat^-_{k+1} = (Phi_e - Gamma_e K) x_hat^+``. Where the discrete Riccati equation has no
  stabilising solution the gain is ``K_e dt`` (its limit as dt -> 0), and the transition says so.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from panelflutter_cli.control.config import ClosedLoopConfig, Controller, Flight
from panelflutter_cli.control.design import ControllerDesign, pad_columns
from panelflutter_cli.control.design import estimator_model as design_estimator_model
from panelflutter_cli.control.ekf import covariance_substeps, rk4_transition
from panelflutter_cli.control.statespace import StateSpace, design_model

__all__ = ["Transition", "discretize_filter", "ekf_steady_gain", "lqg_filter", "plant_at", "sampled_transition",
           "substeps", "zoh"]


def plant_at(model, flight: Flight, config: ClosedLoopConfig, design: ControllerDesign, truth=None) -> StateSpace:
    """The linear plant a run at ``flight`` simulates (scaled coordinates).

    ``truth`` (:class:`panelflutter_cli.control.mismatch.TruePlant`): its state space; else the
    design's model when the design is at the simulated lambda, else the model at ``flight.lam``.
    """
    if truth is not None:
        return truth.ss
    if config.designed_at(flight.lam):
        return design.ss
    return design_model(model, flight.lam, flight.yaw_deg, flight.ca, config.actuators, config.sensors)


def estimator_model(plant_ss: StateSpace, design: ControllerDesign, truth=None) -> StateSpace:
    """The model the EKF predicts with: the plant at lambda, or the design's when the simulated plant
    is another (mismatch, failed patches)."""
    return design.ss if truth is not None else plant_ss


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of ``x' = A x + B u`` over ``dt``.

    Parameters
    ----------
    A : ndarray, shape (N, N)
    B : ndarray, shape (N, m)
    dt : float
        [s].

    Returns
    -------
    Phi : ndarray, shape (N, N)
        ``expm(A dt)``.
    Gamma : ndarray, shape (N, m)
        ``int_0^dt expm(A s) ds B``.
    """
    N, m = B.shape
    Z = np.zeros((N + m, N + m))
    Z[:N, :N], Z[:N, N:] = A, B
    E = expm(Z * dt)
    return E[:N, :N], E[:N, N:]


def discretize_filter(A, B, C, Ke, dt: float):
    """Exact zero-order-hold discretisation of the fixed-gain continuous filter.

    ``x_hat' = (A - K_e C) x_hat + B u + K_e y`` with ``u`` and ``y`` held over a sample:
    ``x_hat[k+1] = F x_hat[k] + Gu u[k] + Gy y[k]``.

    Returns
    -------
    F : ndarray, shape (N, N)
    Gu : ndarray, shape (N, m)
    Gy : ndarray, shape (N, p)
    """
    m = B.shape[1]
    F, G = zoh(A - Ke @ C, np.hstack([B, Ke]), dt)
    return F, G[:, :m], G[:, m:]


def lqg_filter(design: ControllerDesign, dt: float):
    """The sampled fixed-gain Kalman filter of an LQG design, ``x_hat[k+1] = F x_hat[k] + Gu u[k] + Gy y[k]``.

    A reduced-order filter (``design.estimator_basis`` = W) estimates only ``z = W^T x``:
    ``z' = W^T A W z + W^T B u + K_e,z (y - C W z)``, i.e. the model projected by ``P = W W^T``, so
    that ``x_hat`` never leaves the range of W (the unobservable left-out dynamics, unstable, are
    not copied into the estimate and from there into the control).

    Returns
    -------
    F : ndarray, shape (N, N)
    Gu : ndarray, shape (N, m)
    Gy : ndarray, shape (N, p)
    """
    A, B, C = design.estimator_matrices
    if design.estimator_basis is not None:
        P = design.estimator_basis @ design.estimator_basis.T
        A, B = P @ A @ P, P @ B
    return discretize_filter(A, B, C, design.Ke, dt)


def ekf_steady_gain(A: np.ndarray, C: np.ndarray, Qe: np.ndarray, Re: np.ndarray, dt: float,
                    nsub: int | None = None) -> np.ndarray:
    """Steady-state update gain of the discrete EKF of :mod:`panelflutter_cli.control.ekf` about x = 0.

    The a-priori covariance solves ``P = Phi (P - P C^T S^-1 C P) Phi^T + Q_d``, ``S = C P C^T + R_d``,
    with ``Phi`` the Taylor-4 transition of ``A dt`` in the EKF's covariance substeps
    (:func:`panelflutter_cli.control.ekf.rk4_transition`; ``nsub`` default
    :func:`panelflutter_cli.control.ekf.covariance_substeps`, as the loop), ``Q_d = Q_e dt``, ``R_d = R_e / dt``.

    Parameters
    ----------
    A : ndarray, shape (N, N)
        Scaled system matrix [1/s].
    C : ndarray, shape (p, N)
    Qe, Re : ndarray, shapes (N, N), (p, p)
        Continuous noise intensities.
    dt : float
        Sample period [s].

    Returns
    -------
    ndarray, shape (N, p)
        ``L = P C^T S^-1`` (``x_hat+ = x_hat- + L (y - C x_hat-)``; ``L / dt -> K_e`` as dt -> 0).

    Raises
    ------
    numpy.linalg.LinAlgError, ValueError
        No stabilising solution (a mode that the sensors cannot observe grows).
    """
    A = np.ascontiguousarray(A, dtype=float)
    Phi = rk4_transition(A, float(dt), covariance_substeps(A, dt) if nsub is None else int(nsub))
    Rd = Re / dt
    P = solve_discrete_are(Phi.T, C.T, Qe * dt, Rd)
    return np.linalg.solve(C @ P @ C.T + Rd, C @ P).T


def substeps(A: np.ndarray, dt: float, max_omega_dt: float = 0.5) -> int:
    """RK4 substeps per sample so that ``(dt/nsub) max|eig(A)| <= max_omega_dt``."""
    rho = float(np.abs(np.linalg.eigvals(A)).max())
    return max(1, int(np.ceil(dt * rho / max_omega_dt)))


@dataclass(frozen=True)
class Transition:
    """The one-sample map of the sampled linear closed loop (module docstring).

    Attributes
    ----------
    matrix : ndarray, shape (N, N) or (2N, 2N)
        ``x`` (LQR) or ``[x; x_hat]`` (LQG, LQR/EKF) at sample k -> at sample k + 1.
    n_plant : int
        N, the plant part of the state.
    filter_gain : str
        Which estimator gain the map uses ("" for LQR).
    """

    matrix: np.ndarray
    n_plant: int
    filter_gain: str

    @property
    def radius(self) -> float:
        """Spectral radius (< 1: asymptotically stable)."""
        return float(np.abs(np.linalg.eigvals(self.matrix)).max())


def sampled_transition(design: ControllerDesign, plant_ss: StateSpace, controller: Controller, dt: float,
                       estimator_ss: StateSpace | None = None, plant_lag=None) -> Transition:
    """The one-sample transition of the sampled linear closed loop (module docstring).

    Parameters
    ----------
    design : ControllerDesign
    plant_ss : StateSpace
        The simulated plant (:func:`plant_at`).
    controller : Controller
        LQR, LQG or LQR/EKF.
    dt : float
        Sample period [s].
    estimator_ss : StateSpace, optional
        The EKF's model (:func:`estimator_model`; default the plant).
    plant_lag : panelflutter_cli.rom.lag.LagStates, optional
        The simulated plant's aerodynamic lag states (potential flow): the plant and the EKF's model
        (with ``estimator_ss`` None) run with them, ``x = [om q, q', x_a]``, and a gain on the
        structural states alone reads none of them.
    """
    if not controller.feedback:
        raise ValueError("`controller` must apply feedback (LQR, LQG or LQR/EKF).")
    lag = plant_lag if plant_lag is not None and plant_lag.size else None
    Ap, Bp, Cm = design_estimator_model(plant_ss, lag)
    Phi, Gam = zoh(Ap, Bp, dt)
    N = Ap.shape[0]
    K = pad_columns(design.K, N)
    if controller is Controller.LQR:
        return Transition(Phi - Gam @ K, N, "")
    if controller is Controller.LQG:
        F, Gu, Gy = lqg_filter(design, dt)
        return Transition(np.block([[Phi, -Gam @ K], [Gy @ Cm, F - Gu @ K]]), N,
                          "continuous Kalman gain K_e of the design; sampled: its ZOH-discretised filter")
    if estimator_ss is None or estimator_ss is plant_ss:
        Ae, Phi_e, Gam_e = Ap, Phi, Gam
    else:
        Ae, Be, _ = design_estimator_model(estimator_ss, design.lag)
        Phi_e, Gam_e = zoh(Ae, Be, dt)
    C = design.estimator_matrices[2]
    try:
        L = ekf_steady_gain(Ae, C, design.Qe, design.Re, dt)
        note = "EKF about x = 0: steady-state discrete update gain"
    except (np.linalg.LinAlgError, ValueError):
        L = design.Ke * dt
        note = "EKF about x = 0: K_e dt (no discrete steady state)"
    I_LC = np.eye(N) - L @ C
    G = Phi_e - Gam_e @ K
    return Transition(np.block([[Phi - Gam @ K @ L @ Cm, -Gam @ K @ I_LC], [G @ L @ Cm, G @ I_LC]]), N, note)
