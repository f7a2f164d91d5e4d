"""Linear controller design at a flight condition: LQR (paper eq. 32) and Kalman (eq. 33) gains.

The gains act in the omega-scaled state of `panelflutter_cli.control.statespace`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panelflutter_cli.control.config import ClosedLoopConfig, Flight
from panelflutter_cli.control.pbh import pbh_report
from panelflutter_cli.control.reduced import observable_basis, reduced_kalman, reduced_lqr
from panelflutter_cli.control.riccati import kalman, lqr, measurement_noise
from panelflutter_cli.control.statespace import StateSpace, design_model
from panelflutter_cli.rom.lag import LagStates
from panelflutter_cli.rom.model import ModalModel


@dataclass(frozen=True)
class ControllerDesign:
    """Gains of the linear design (scaled coordinates; see `StateSpace` for conversions).

    Attributes
    ----------
    ss : StateSpace
    K : ndarray, shape (m, 2n), or (m, 2n + n_a) on the lag states too (:func:`design_gains`, ``lag_design``)
        LQR gain, ``u = -K x_s`` [V s/m].
    Ke : ndarray, shape (2n, p), or (2n + n_a, p) with the lag states (``lag``)
        Continuous Kalman filter gain (filter convention).
    Qe, Re : ndarray
        Noise intensities used (scaled frame / sensor units); ``Qe`` of the estimator's state
        (2n + n_a with the lag states, zero on them: the lag states are a noise-free filter of q').
    lqr_residual, kalman_residual : float
        Relative Riccati residuals.
    left_out : tuple of panelflutter_cli.control.reduced.LeftOut
        Eigenvalues a reduced-order design left out (empty for the full design).
    estimator_basis : ndarray, shape (N, N - k), or None
        Orthonormal basis of the state subspace a reduced-order Kalman filter estimates
        (:func:`panelflutter_cli.control.reduced.observable_basis`); None for the full filter.
    lag : panelflutter_cli.rom.lag.LagStates or None
        The aerodynamic lag states the estimator carries (potential flow at the design point): the
        estimators then run on the plant with its lag states, ``x = [om q, q', x_a]``
        (:attr:`estimator_matrices`); None for piston theory or a design without estimator.
    """

    ss: StateSpace
    K: np.ndarray
    Ke: np.ndarray
    Qe: np.ndarray
    Re: np.ndarray
    lqr_residual: float
    kalman_residual: float
    left_out: tuple = ()
    estimator_basis: np.ndarray | None = None
    lag: LagStates | None = None

    @property
    def reduced(self) -> bool:
        """Whether the design is reduced-order (some eigenvalue left out)."""
        return bool(self.left_out)

    @property
    def estimator_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` of the model the estimators run on (scaled state): the design model, with the
        lag states appended when the design carries them (:func:`estimator_model`)."""
        return estimator_model(self.ss, self.lag)


def pad_columns(K: np.ndarray, N: int) -> np.ndarray:
    """``K`` (m, k <= N) with zero columns appended to N columns (a gain on the structural states acting
    on a state with lag states after them)."""
    return K if K.shape[1] == N else np.hstack([K, np.zeros((K.shape[0], N - K.shape[1]))])


def estimator_model(ss: StateSpace, lag: LagStates | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of ``ss``, with the lag states ``lag`` appended when given: A of
    :meth:`StateSpace.with_lag`, the inputs acting on q'' only, the sensors (charge or displacement: the
    structure's) reading none of the lag states. Shapes (N, N), (N, m), (p, N), N = 2n + n_a."""
    if lag is None or not lag.size:
        return ss.A, ss.B, ss.C
    A, B, _ = ss.with_lag(lag)
    return A, B, pad_columns(ss.C, A.shape[0])


def pad_noise(Qe: np.ndarray, N: int) -> np.ndarray:
    """The process-noise intensity ``Qe`` (k, k) of the structural states on a state of size N: zero on
    the lag states (a noise-free filter of the modal velocities)."""
    if Qe.shape[0] == N:
        return Qe
    out = np.zeros((N, N))
    k = Qe.shape[0]
    out[:k, :k] = Qe
    return out


def design_gains(model: ModalModel, lam: float, yaw_deg: float, ca: float, actuators=None,
                 sensors="charge", r: float = 1.0, noise_frame: str = "scaled",
                 re_mode: str = "diag", re_scale: float = 1.0, with_kalman: bool = True,
                 with_lqr: bool = True, reduced_order: bool = False, noise_cov=None,
                 lag_design: str = "augmented") -> ControllerDesign:
    """LQR (paper eq. 32) and Kalman (eq. 33) gains at the design point.

    Parameters
    ----------
    r : float
        Control weight, ``R = r I`` [1/V^2 in the energy units of Q].
    noise_frame : {"scaled", "physical"}
        Frame in which paper eq. 33 (``Q_e = I``, ``R_e = C C^T``) is applied, both in the
        same frame: the scaled state (default; ``R_e`` from the scaled C) or the physical
        state ``[q, q']`` (``Q_e,s = T T^T``, ``R_e`` from the physical C).  Mixing the frames
        gives a filter with 1e6-fold mismatched noise levels and an ill-conditioned ARE.
    re_mode : see `panelflutter_cli.control.riccati.measurement_noise` (default ``"diag"``).
    re_scale : float
        Tuning factor on ``R_e`` (default 1, the paper's eq. 33); smaller is a faster filter.
    reduced_order : bool
        Where an unstable or marginal eigenvalue is uncontrollable (unobservable), design the LQR
        (Kalman filter) on the controllable (observable) part
        (:mod:`panelflutter_cli.control.reduced`) instead of failing; the full design whenever it
        exists (default False: the full design or NumericalError).
    noise_cov : (Qe, Re), optional
        Stated noise intensities (scaled state, sensor units;
        :func:`panelflutter_cli.control.noise.estimator_intensities`) in place of paper eq. 33
        (`noise_frame`, `re_mode` and `re_scale` then do not apply).
    lag_design : {"augmented", "quasi-steady"}
        With aerodynamic lag states on the model (potential flow): the LQR of the plant with its lag
        states (:meth:`StateSpace.with_lag`; ``K`` then has shape (m, 2n + n_a): the lag states are a
        linear filter of q', known with the full state), or of the fit's instantaneous part alone
        (shape (m, 2n)). The Kalman filter (LQG, LQR/EKF) is always designed on the plant with its lag
        states (:func:`estimator_model`, ``Ke`` (2n + n_a, p), ``Qe`` zero on the lag states): the
        estimate carries the lag states that the plant runs with.
    """
    ss = design_model(model, lam, yaw_deg, ca, actuators, sensors)
    N = ss.A.shape[0]
    if noise_frame not in ("scaled", "physical"):
        raise ValueError("`noise_frame` must be 'scaled' or 'physical'.")
    if lag_design not in ("augmented", "quasi-steady"):
        raise ValueError("`lag_design` must be 'augmented' or 'quasi-steady'.")
    lag = model.lag_states(lam, yaw_deg, ca)
    A, B, Q = ss.with_lag(lag) if with_lqr and lag.size and lag_design == "augmented" else (ss.A, ss.B, ss.Q)
    rep = pbh_report(ss.A, ss.B, ss.C, model.mn) if reduced_order else None
    rep_k = rep if A is ss.A or rep is None else pbh_report(A, B, None, model.mn)
    left_out = ()
    if with_lqr and rep_k is not None and rep_k.uncontrollable:
        K, res_k, left_out = reduced_lqr(A, B, Q, r, rep_k)
    elif with_lqr:
        K, _, res_k = lqr(A, B, Q, r, mode_labels=model.mn)
    else:
        K, res_k = np.zeros((ss.B.shape[1], N)), float("nan")
    if noise_frame == "scaled":
        Qe, Re = np.eye(N), measurement_noise(ss.C, re_mode)
    else:
        Qe, Re = ss.cov_to_scaled(np.eye(N)), measurement_noise(ss.C_phys, re_mode)
    if not re_scale > 0:
        raise ValueError("`re_scale` must be positive.")
    Re = Re * re_scale
    sc = 1.0  # stated intensities are solved divided by the largest R_e entry (the gain is invariant)
    if noise_cov is not None:
        Qe, Re = (np.asarray(a, dtype=float) for a in noise_cov)
        sc = 1.0 / float(np.max(np.diag(Re)))
    basis, est_lag = None, (lag if with_kalman and lag.size else None)
    Ae, _, Ce = estimator_model(ss, est_lag)
    Qe = pad_noise(Qe, Ae.shape[0])
    rep_e = rep if est_lag is None or rep is None else pbh_report(Ae, None, Ce, model.mn)
    if with_kalman and rep_e is not None and rep_e.unobservable:
        Ke, res_e, out_e = reduced_kalman(Ae, Ce, Qe * sc, Re * sc, rep_e)
        left_out += out_e
        basis = observable_basis(Ae, out_e)
    elif with_kalman:
        Ke, _, res_e = kalman(Ae, Ce, Qe * sc, Re * sc, mode_labels=model.mn)
    else:
        Ke, res_e = np.zeros((N, ss.C.shape[0])), float("nan")
    return ControllerDesign(ss=ss, K=K, Ke=Ke, Qe=Qe, Re=Re, lqr_residual=res_k,
                            kalman_residual=res_e, left_out=left_out, estimator_basis=basis, lag=est_lag)


def controller_design(model: ModalModel, flight: Flight, config: ClosedLoopConfig, noise_cov=None) -> ControllerDesign:
    """The gains of ``config`` for a run at ``flight``: designed at ``config.design_lam`` (default
    ``flight.lam``) and the measured yaw ``flight.yaw_deg`` by the gain choice ``config.gains``
    (:class:`panelflutter_cli.control.schedule.GainSchedule`); LQR for every controller but none,
    the Kalman filter for the estimated ones (LQG, LQR/EKF); ``noise_cov`` the stated noise
    intensities. NumericalError when there is no stabilising design (:func:`design_gains`)."""
    lam = config.design_lambda(flight.lam)
    ctl = config.controller

    def design_at(yaw: float) -> ControllerDesign:
        return design_gains(model, lam, yaw, flight.ca, config.actuators, config.sensors, config.r,
                            config.noise_frame, config.re_mode, config.re_scale, with_kalman=ctl.estimated,
                            with_lqr=ctl.feedback, reduced_order=config.reduced_order, noise_cov=noise_cov,
                            lag_design=config.lag_design)

    def model_at(yaw: float) -> StateSpace:
        return design_model(model, lam, yaw, flight.ca, config.actuators, config.sensors)

    return config.gains.design(design_at, model_at, flight.yaw_deg)


def lqg_closed_loop_matrix(A, B, C, K, Ke) -> np.ndarray:
    """Continuous LQG loop ``[x; x_hat]`` on a linear plant, shape (2N, 2N).

    Separation principle: its eigenvalues are ``eig(A - B K) U eig(A - K_e C)``.
    """
    return np.block([[A, -B @ K], [Ke @ C, A - B @ K - Ke @ C]])
