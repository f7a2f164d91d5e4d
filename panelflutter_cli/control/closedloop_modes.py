"""Eigenvalues of the linearised closed loop at one lambda, continuous and sampled, and its least-damped mode.

The loop is linearised about the equilibrium ``x = 0`` (the panel at rest; no saturation), in the
omega-scaled state of :mod:`panelflutter_cli.control.statespace`, with the gains of
:func:`panelflutter_cli.control.design.design_gains` (designed at ``design_lam``, default the plant's
lambda; reduced-order where the full design has no stabilising solution, when asked):

* ``"lqr"``: ``A - B K`` (the true state is fed back);
* ``"lqg"``: ``[x; x_hat]' = [[A, -B K], [K_e C, A_d - B K - K_e C]]``, the design's continuous
  Kalman gain ``K_e`` and design model ``A_d``;
* ``"lqr-ekf"``: the same loop with ``A`` in place of ``A_d`` (the EKF predicts with the model of
  the simulated lambda) and, approximation, the EKF's gain replaced by its steady state about the
  equilibrium: the continuous ``K_e`` for the continuous loop, the steady-state discrete update gain
  (discrete Riccati equation of the EKF's covariance recursion with its Taylor-4 transition
  matrix, ``Q_d = Q_e dt``, ``R_d = R_e / dt``) for the sampled loop. The EKF's gain on a
  large-amplitude LCO differs; these are the rates of the small-amplitude tail of a decay.

The sampled-data loop is the one of :mod:`panelflutter_cli.control.loop` on the linear plant over
one controller sample ``dt = 1 / sample_rate_hz``: measure ``y_k = C x_k``, (EKF update), hold
``u_k`` over the sample (exact zero-order hold ``Phi = expm(A dt)``, ``Gamma``), (EKF predict or
the ZOH-discretised LQG filter). Its eigenvalues ``z`` are mapped back to ``s = ln(z) / dt``, so
a sampled controller is judged at its rate. Eigenvalues ``z = 0`` (dead-beat directions) map to
``Re s = -inf``.

Shares of an eigenvector on the modes are energy fractions of its plant part ``x`` (``|x_r|^2 +
|x_{n+r}|^2`` per mode r, normalised), or of its estimation-error part ``e = x - x_hat`` when the
error carries most of the eigenvector (an estimator mode); labels from ``model.mn``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from panelflutter_cli.control.design import ControllerDesign, design_gains, lqg_closed_loop_matrix
from panelflutter_cli.control.ekf import DEFAULT_SAMPLE_RATE_HZ, discretize_filter, taylor4_transition
from panelflutter_cli.control.pbh import _label_strings
from panelflutter_cli.control.statespace import design_model
from panelflutter_cli.rom.model import ModalModel

CONTROLLERS = ("lqr", "lqg", "lqr-ekf")
#: Shares below this fraction are not listed in a mode's content.
CONTENT_MIN = 0.05


@dataclass(frozen=True)
class ClosedLoopMode:
    """One eigenvalue of a closed loop and what carries it.

    Attributes
    ----------
    eigenvalue : complex
        ``s`` [1/s] (``Im s >= 0`` of a conjugate pair).
    damping_ratio : float
        ``-Re s / |s|`` (negative when unstable).
    frequency_hz : float
        ``|Im s| / (2 pi)`` [Hz].
    content : tuple of (str, float)
        Mode labels and shares (at least :data:`CONTENT_MIN`, largest first) of the plant part of
        the eigenvector, or of its estimation-error part when `error_share` > 0.5.
    error_share : float
        Fraction of the eigenvector's squared norm in the estimation error ``e = x - x_hat``
        (0 for ``"lqr"``; about 0 for a regulator mode, about 1 for an estimator mode).
    """

    eigenvalue: complex
    damping_ratio: float
    frequency_hz: float
    content: tuple
    error_share: float

    def describe(self) -> str:
        """E.g. ``"-1.97+-2313j 1/s (zeta 8.5e-04, 368.2 Hz): (2,1) 71% + (1,1) 22%, error 3%"``."""
        s = self.eigenvalue
        mix = " + ".join(f"{lab} {100 * w:.0f}%" for lab, w in self.content)
        return (f"{s.real:.4g}+-{abs(s.imag):.5g}j 1/s (zeta {self.damping_ratio:.2e}, {self.frequency_hz:.1f} Hz): "
                f"{mix}, error {100 * self.error_share:.0f}%")


@dataclass(frozen=True)
class ClosedLoopSpectrum:
    """The closed-loop linearisation at one lambda (module notes).

    Attributes
    ----------
    lam, design_lam : float
        Plant and design dynamic pressure.
    controller : str
    design : {"full", "reduced"}
    continuous : ndarray of complex, shape (N_cl,)
        Eigenvalues of the continuous loop [1/s], sorted by decreasing real part.
    sampled : ndarray of complex, shape (N_cl,)
        ``ln(z) / dt`` of the sampled-data loop [1/s], sorted likewise.
    sample_rate_hz : float
    least_damped, least_damped_sampled : ClosedLoopMode
        The eigenvalue with the largest real part of each loop.
    filter_gain : str
        Which estimator gain the loop uses ("" for ``"lqr"``).
    """

    lam: float
    design_lam: float
    controller: str
    design: str
    continuous: np.ndarray
    sampled: np.ndarray
    sample_rate_hz: float
    least_damped: ClosedLoopMode
    least_damped_sampled: ClosedLoopMode
    filter_gain: str

    @property
    def sigma(self) -> float:
        """Largest real part of the continuous loop [1/s]."""
        return float(self.least_damped.eigenvalue.real)

    @property
    def sigma_sampled(self) -> float:
        """Largest real part of the sampled-data loop [1/s]."""
        return float(self.least_damped_sampled.eigenvalue.real)


def ekf_steady_gain(A: np.ndarray, C: np.ndarray, Qe: np.ndarray, Re: np.ndarray, dt: float) -> np.ndarray:
    """Steady-state update gain of the discrete EKF of :mod:`panelflutter_cli.control.ekf` about x = 0.

    The a-priori covariance solves ``P = Phi (P - P C^T S^-1 C P) Phi^T + Q_d``, ``S = C P C^T + R_d``,
    with ``Phi`` the Taylor-4 transition of ``A dt``, ``Q_d = Q_e dt``, ``R_d = R_e / dt``.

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
    Phi = taylor4_transition(np.ascontiguousarray(A, dtype=float), float(dt))
    Rd = Re / dt
    P = solve_discrete_are(Phi.T, C.T, Qe * dt, Rd)
    return np.linalg.solve(C @ P @ C.T + Rd, C @ P).T


def _mode(s: complex, v: np.ndarray, n_plant: int, labels: list) -> ClosedLoopMode:
    """The mode of eigenvalue s with eigenvector v in ``[x]`` or ``[x; e]`` coordinates."""
    x, e = v[:n_plant], v[n_plant:]
    ex, ee = float(np.sum(np.abs(x) ** 2)), float(np.sum(np.abs(e) ** 2))
    err = ee / (ex + ee) if ex + ee > 0 else 0.0
    part = e if err > 0.5 else x
    n = n_plant // 2
    p = np.abs(part[:n]) ** 2 + np.abs(part[n:]) ** 2
    p = p / p.sum()
    order = np.argsort(-p, kind="stable")
    content = tuple((labels[r], float(p[r])) for r in order if p[r] >= CONTENT_MIN)
    mag = abs(s)
    return ClosedLoopMode(complex(s.real, abs(s.imag)), float(-s.real / mag) if mag > 0 else 0.0,
                          float(abs(s.imag) / (2 * np.pi)), content, err)


def _least(ev: np.ndarray, V: np.ndarray, n_plant: int, labels: list) -> tuple[np.ndarray, ClosedLoopMode]:
    order = np.argsort(-ev.real, kind="stable")
    k = order[0]
    return ev[order], _mode(ev[k], V[:, k], n_plant, labels)


def _to_error_coordinates(M: np.ndarray, N: int) -> np.ndarray:
    """``[x; x_hat]`` loop matrix -> the same loop in ``[x; x - x_hat]`` (eigenvalues unchanged)."""
    T = np.block([[np.eye(N), np.zeros((N, N))], [np.eye(N), -np.eye(N)]])
    return T @ M @ T  # T is its own inverse


def closed_loop_spectrum(model: ModalModel, lam: float, yaw_deg: float, ca: float, controller: str,
                         actuators=None, sensors="charge", r: float = 1.0, re_scale: float = 1.0,
                         design_lam: float | None = None, reduced_order: bool = True,
                         sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ) -> ClosedLoopSpectrum:
    """Continuous and sampled-data closed-loop eigenvalues at ``lam`` and the least-damped mode (module notes).

    Parameters
    ----------
    model, lam, yaw_deg, ca, controller, actuators, sensors, r, re_scale, design_lam, reduced_order
        As :func:`panelflutter_cli.control.stabilizability.cap_point` (``lam`` is the plant's lambda).
    sample_rate_hz : float
        Controller rate [Hz] of the sampled-data loop (default that of the simulations).

    Returns
    -------
    ClosedLoopSpectrum

    Raises
    ------
    panelflutter_cli.errors.NumericalError
        No stabilising design (:func:`panelflutter_cli.control.design.design_gains`).
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"`controller` must be one of {CONTROLLERS}, got {controller!r}.")
    if not sample_rate_hz > 0:
        raise ValueError("`sample_rate_hz` must be positive.")
    d_lam = float(lam if design_lam is None else design_lam)
    estimated = controller != "lqr"
    d: ControllerDesign = design_gains(model, d_lam, yaw_deg, ca, actuators, sensors, r, re_scale=re_scale,
                                       with_kalman=estimated, reduced_order=reduced_order)
    plant = d.ss if d_lam == lam else design_model(model, lam, yaw_deg, ca, actuators, sensors)
    A, B, C, K = plant.A, plant.B, plant.C, d.K
    N = A.shape[0]
    dt = 1.0 / sample_rate_hz
    labels = _label_strings(model.mn, model.n)[0]
    Phi, Gam, _ = discretize_filter(A, B, C, np.zeros((N, C.shape[0])), dt)
    note = ""
    if controller == "lqr":
        Mc, Md = A - B @ K, Phi - Gam @ K
    else:
        Ad = A if controller == "lqr-ekf" else d.ss.A
        # the EKF's filter is that of the plant at lam (the design's only when design_lam = lam)
        Ke = d.Ke if controller == "lqg" or plant is d.ss else design_gains(
            model, lam, yaw_deg, ca, actuators, sensors, r, re_scale=re_scale, with_lqr=False,
            reduced_order=reduced_order).Ke
        Mc = _to_error_coordinates(lqg_closed_loop_matrix(A, B, C, K, Ke) if Ad is A else np.block(
            [[A, -B @ K], [Ke @ C, Ad - B @ K - Ke @ C]]), N)
        if controller == "lqg":
            F, Gu, Gy = discretize_filter(Ad, B, C, d.Ke, dt)
            Md = np.block([[Phi, -Gam @ K], [Gy @ C, F - Gu @ K]])
            note = "continuous Kalman gain K_e of the design; sampled: its ZOH-discretised filter"
        else:
            try:
                L = ekf_steady_gain(A, C, d.Qe, d.Re, dt)
                note = "EKF about x = 0: continuous K_e; sampled: steady-state discrete update gain"
            except (np.linalg.LinAlgError, ValueError):
                L = Ke * dt
                note = "EKF about x = 0: continuous K_e; sampled: K_e dt (no discrete steady state)"
            I_LC = np.eye(N) - L @ C
            G = Phi - Gam @ K   # the EKF predicts with the plant's own transition
            Md = np.block([[Phi - Gam @ K @ L @ C, -Gam @ K @ I_LC], [G @ L @ C, G @ I_LC]])
        Md = _to_error_coordinates(Md, N)
    ev_c, V_c = np.linalg.eig(Mc)
    z, V_d = np.linalg.eig(Md)
    with np.errstate(divide="ignore"):
        ev_d = np.log(z.astype(complex)) / dt
    cont, least_c = _least(ev_c, V_c, N, labels)
    samp, least_d = _least(ev_d, V_d, N, labels)
    return ClosedLoopSpectrum(float(lam), d_lam, controller, "reduced" if d.reduced else "full", cont, samp,
                              float(sample_rate_hz), least_c, least_d, note)
