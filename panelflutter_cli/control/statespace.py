"""Linear state-space design model (paper eqs. 21-23 at q = 0) in omega-scaled coordinates.

Physical state ``x = [q, q']`` (m, m/s).  The design works in the scaled state
``x_s = T x = [Omega q, q']`` with ``Omega = diag(omega_r)`` (both blocks in m/s):
with modal displacements in metres and omega up to ~7000 rad/s, cond(A) drops from
~5e7 to ~1e2 (the plate-like 16-mode model of
``tests/test_statespace.py::test_scaling_improves_conditioning``).

Conversions (all exact, all invariant):

* states          ``x_s = T x``
* system          ``A_s = T A T^-1``, ``B_s = T B``, ``C_s = C T^-1``
* state weights   ``Q_s = T^-T Q T^-1``     (so ``x^T Q x = x_s^T Q_s x_s``)
* covariances     ``P_s = T P T^T``         (process noise ``Q_e`` likewise)
* feedback gains  ``u = -K x = -K_s x_s``  ->  ``K = K_s T``
* filter gains    ``K_e = T^-1 K_e,s``
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panelflutter_cli.dynamics.linear import augmented_matrix, first_order_matrix, mass_normalized
from panelflutter_cli.rom.model import ModalModel


@dataclass(frozen=True)
class StateSpace:
    """Linear design model ``x_s' = A x_s + B u``, ``y = C x_s`` in scaled coordinates.

    Attributes
    ----------
    A : ndarray, shape (2n, 2n)
        Scaled system matrix [1/s].
    B : ndarray, shape (2n, m)
        Scaled input matrix [m/(s^2 V)].
    C : ndarray, shape (p, 2n)
        Scaled output matrix (charge sensors [C s/m], displacement sensors [s]).
    omega : ndarray, shape (n,)
        Scaling frequencies ``omega_r`` [rad/s] (``Omega = diag(omega)``).
    Q : ndarray, shape (2n, 2n)
        Energy weight ``blockdiag(K_L, M)`` (paper eq. 32) in scaled coordinates.
    Q_kind : str
        ``"K_L"`` when the symmetric part of the total linear stiffness at the design
        lambda was positive semidefinite and used, ``"K"`` when the structural K was used.
    C_phys : ndarray, shape (p, 2n)
        Output matrix in physical coordinates (for ``R_e = C C^T``).
    M, Cd, Kt : ndarray, shape (n, n)
        Modal mass [kg], total damping [N s/m] and total linear stiffness [N/m].
    Bv : ndarray, shape (n, m)
        Modal force per actuator voltage [N/V] (patch selection applied).
    Cy : ndarray, shape (p, n)
        Sensor output per modal displacement (``y = Cy q``).
    lam, yaw_deg, ca : float
        Design point.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    omega: np.ndarray
    Q: np.ndarray
    Q_kind: str
    C_phys: np.ndarray
    M: np.ndarray
    Cd: np.ndarray
    Kt: np.ndarray
    Bv: np.ndarray
    Cy: np.ndarray
    lam: float
    yaw_deg: float
    ca: float

    @property
    def n(self) -> int:
        """Number of modes."""
        return self.omega.shape[0]

    @property
    def T(self) -> np.ndarray:
        """``T = blockdiag(Omega, I)``, shape (2n, 2n): ``x_s = T x``."""
        return np.diag(np.concatenate([self.omega, np.ones(self.n)]))

    @property
    def T_inv(self) -> np.ndarray:
        """``T^-1``, shape (2n, 2n)."""
        return np.diag(np.concatenate([1.0 / self.omega, np.ones(self.n)]))

    @property
    def A_phys(self) -> np.ndarray:
        """System matrix in physical coordinates ``[q, q']``, shape (2n, 2n)."""
        return self.T_inv @ self.A @ self.T

    @property
    def B_phys(self) -> np.ndarray:
        """Input matrix in physical coordinates, shape (2n, m)."""
        return self.T_inv @ self.B

    def to_scaled(self, x: np.ndarray) -> np.ndarray:
        """Physical state(s) ``[q, q']`` (..., 2n) -> scaled state(s) (..., 2n)."""
        return np.asarray(x) * np.concatenate([self.omega, np.ones(self.n)])

    def from_scaled(self, xs: np.ndarray) -> np.ndarray:
        """Scaled state(s) (..., 2n) -> physical state(s) ``[q, q']`` (..., 2n)."""
        return np.asarray(xs) / np.concatenate([self.omega, np.ones(self.n)])

    def weight_to_scaled(self, Q: np.ndarray) -> np.ndarray:
        """Physical state weight (2n, 2n) -> scaled weight ``T^-T Q T^-1``."""
        Ti = self.T_inv
        return Ti.T @ Q @ Ti

    def cov_to_scaled(self, P: np.ndarray) -> np.ndarray:
        """Physical covariance (2n, 2n) -> scaled covariance ``T P T^T``."""
        T = self.T
        return T @ P @ T.T

    def gain_to_physical(self, K_s: np.ndarray) -> np.ndarray:
        """Scaled feedback gain (m, 2n) -> physical gain ``K = K_s T`` (m, 2n) [V/m, V s/m]."""
        return K_s @ self.T

    def filter_gain_to_physical(self, Ke_s: np.ndarray) -> np.ndarray:
        """Scaled filter gain (2n, p) -> physical filter gain ``T^-1 K_e,s`` (2n, p)."""
        return self.T_inv @ Ke_s

    def with_lag(self, lag) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, Q)`` of this design model with the aerodynamic lag states ``lag``
        (:class:`panelflutter_cli.rom.lag.LagStates`) appended to the scaled state, ``x = [om q, q', x_a]``
        (2n + n_a): A of :func:`panelflutter_cli.dynamics.linear.augmented_matrix`, the inputs acting on
        q'' only, and the weight Q on the structural states only (zero on the lag states, which decay on
        their own: the pair stays detectable)."""
        na, N = lag.size, self.A.shape[0]
        A = augmented_matrix(self.A, np.ascontiguousarray(lag.rate, dtype=float),
                             np.ascontiguousarray(lag.F, dtype=float), np.linalg.solve(self.M, lag.D))
        B = np.vstack([self.B, np.zeros((na, self.B.shape[1]))])
        Q = np.zeros((N + na, N + na))
        Q[:N, :N] = self.Q
        return A, B, Q


def selection_matrix(actuators, n_patch: int) -> np.ndarray:
    """Patch selection matrix, shape (n_patch, m).

    Parameters
    ----------
    actuators : None, sequence of int, or ndarray, shape (n_patch, m)
        ``None``: every patch is its own actuator; a list of patch indices; or a
        matrix whose column j lists the weights of the patches wired to actuator j.
    n_patch : int
        Number of patches in the model.
    """
    if actuators is None:
        return np.eye(n_patch)
    arr = np.asarray(actuators)
    if arr.ndim == 2:
        if arr.shape[0] != n_patch:
            raise ValueError(f"`actuators` matrix must have {n_patch} rows, got {arr.shape[0]}.")
        return arr.astype(float)
    idx = arr.astype(int).ravel()
    if idx.size and (idx.min() < 0 or idx.max() >= n_patch):
        raise ValueError(f"`actuators` indices must lie in [0, {n_patch}).")
    S = np.zeros((n_patch, idx.size))
    S[idx, np.arange(idx.size)] = 1.0
    return S


def energy_stiffness(model: ModalModel, Kt: np.ndarray) -> tuple[np.ndarray, str]:
    """Stiffness block of the energy weight (paper eq. 32), shape (n, n) [N/m].

    The symmetric part of the total linear stiffness ``K_L`` is used when it is
    positive semidefinite (smallest eigenvalue >= -1e-10 ||K_L||); beyond that (high
    lambda) the structural ``K`` is used.  Returns the matrix and ``"K_L"`` or ``"K"``.
    """
    KL = 0.5 * (Kt + Kt.T)
    ev = np.linalg.eigvalsh(KL)
    if ev.min() >= -1e-10 * np.abs(ev).max():
        return KL, "K_L"
    return 0.5 * (model.K + model.K.T), "K"


def design_model(model: ModalModel, lam: float, yaw_deg: float, ca: float,
                 actuators=None, sensors="charge") -> StateSpace:
    """Build the linear design model at ``lam``, yaw, ``ca`` in scaled coordinates.

    Parameters
    ----------
    model : ModalModel
    lam, yaw_deg, ca : float
        Nondimensional dynamic pressure, flow yaw [deg], aerodynamic damping coefficient.
    actuators : see `selection_matrix`
        Actuated patches (one voltage per actuator, ``V_patch = S V``).
    sensors : ``"charge"`` or ndarray, shape (p, n)
        ``"charge"``: self-sensing, the charges of the actuator patches
        (``y = S^T Cq q``); otherwise a displacement-sensor matrix ``Cd`` with
        ``w_sensor = Cd @ q`` [m].

    Returns
    -------
    StateSpace
    """
    M, Cd, Kt = model.linear_matrices(lam, yaw_deg, ca)
    n = model.n
    S = selection_matrix(actuators, model.Bv.shape[1])
    Bv = model.Bv @ S
    if isinstance(sensors, str):
        if sensors != "charge":
            raise ValueError("`sensors` must be 'charge' or a (p, n) matrix.")
        Cy = S.T @ model.Cq
    else:
        Cy = np.atleast_2d(np.asarray(sensors, dtype=float))
        if Cy.shape[1] != n:
            raise ValueError(f"`sensors` matrix must have {n} columns, got {Cy.shape[1]}.")
    omega = np.ascontiguousarray(model.omega, dtype=float)
    if np.any(omega <= 0):
        raise ValueError("model.omega must be positive for the scaling.")
    Minv, MK, MC = mass_normalized(M, Cd, Kt)
    B = np.vstack([np.zeros((n, Bv.shape[1])), Minv @ Bv])
    C = np.hstack([Cy, np.zeros((Cy.shape[0], n))])
    t = np.concatenate([omega, np.ones(n)])
    KL, kind = energy_stiffness(model, Kt)
    Qp = np.zeros((2 * n, 2 * n))
    Qp[:n, :n] = KL
    Qp[n:, n:] = 0.5 * (M + M.T)
    Qs = Qp / t[:, None] / t[None, :]
    return StateSpace(
        A=first_order_matrix(MK, MC, omega), B=B * t[:, None], C=C / t[None, :], omega=omega,
        Q=0.5 * (Qs + Qs.T), Q_kind=kind, C_phys=C, M=M, Cd=Cd, Kt=Kt, Bv=Bv, Cy=Cy,
        lam=float(lam), yaw_deg=float(yaw_deg), ca=float(ca))
