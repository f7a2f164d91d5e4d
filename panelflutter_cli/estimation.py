"""Compiled nonlinear plant kernels, discrete-time EKF (paper eq. 29) and the discretised fixed-gain filter.

Everything here works in the omega-scaled state ``x_s = [Omega q, q']`` of
`panelflutter_cli.statespace`.

EKF (discrete time, at the controller sample period ``dt``; default 20 kHz):

* update with ``y_k``: ``S = C P C^T + R_d``, ``K_k = P C^T S^-1``,
  ``x += K_k (y - C x)``, Joseph form ``P = (I-KC) P (I-KC)^T + K R_d K^T``;
* predict over ``dt`` with ``u_k`` held: the state by RK4 substeps of the *nonlinear*
  model, the covariance by ``P = Phi P Phi^T + Q_d`` with ``Phi`` the 4th-order Taylor
  series of ``expm(A_bar dt)`` (which is the RK4 transition matrix of the
  linearisation), ``A_bar`` evaluated at the estimate at the start of the interval;
* ``Q_d = Q_e dt``, ``R_d = R_e / dt`` (continuous intensities ``Q_e``, ``R_e``), so that the
  filter tends to the continuous Kalman filter of `panelflutter_cli.lqr.kalman` as dt -> 0
  (``K_k / dt -> K_e``).

``A_bar`` is either the paper's secant form ``A + Delta A_q(x_hat)`` (``"secant"``,
``S(q) q = f2 + f3`` with ``S = Kq(., ., q) + Kqq(., ., q, q)`` symmetrised) or the true
Jacobian of the nonlinear force (``"jacobian"``, ``dKq + 3 Kqq(., q, q)``).

The nonlinear force uses the distinct monomials of ``q`` (``C(n+1,2)`` quadratic,
``C(n+2,3)`` cubic): ``f = C2 m2(q) + C3 m3(q)``.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import expm

from .rom import ModalModel
from .statespace import StateSpace

DEFAULT_SAMPLE_RATE_HZ = 20_000.0
LINEARIZATIONS = {"secant": 0, "jacobian": 1}


def compact_terms(Kq: np.ndarray, Kqq: np.ndarray, rtol: float = 0.0):
    """Distinct-monomial form of ``f2 + f3``.

    Parameters
    ----------
    Kq : ndarray, shape (n, n, n)
    Kqq : ndarray, shape (n, n, n, n)
    rtol : float
        Monomials whose coefficient column norm is <= rtol * max are dropped.

    Returns
    -------
    i2, j2 : ndarray of int64, shape (n2,)
        Quadratic monomials ``q_i q_j`` (i <= j).
    C2 : ndarray, shape (n, n2) [N/m^2]
    i3, j3, k3 : ndarray of int64, shape (n3,)
        Cubic monomials ``q_i q_j q_k`` (i <= j <= k).
    C3 : ndarray, shape (n, n3) [N/m^3]
    """
    n = Kq.shape[0]
    i2, j2 = np.triu_indices(n)
    C2 = Kq[:, i2, j2] + np.where(i2 != j2, 1.0, 0.0) * Kq[:, j2, i2]
    idx = [(i, j, k) for i in range(n) for j in range(i, n) for k in range(j, n)]
    C3 = np.zeros((n, len(idx)))
    for m, tri in enumerate(idx):
        for a, b, c in set(itertools.permutations(tri)):  # each distinct ordering once
            C3[:, m] += Kqq[:, a, b, c]
    i3, j3, k3 = (np.array([t[s] for t in idx], dtype=np.int64) for s in range(3))
    keep2 = _keep(C2, rtol)
    keep3 = _keep(C3, rtol)
    return (i2[keep2].astype(np.int64), j2[keep2].astype(np.int64), np.ascontiguousarray(C2[:, keep2]),
            i3[keep3], j3[keep3], k3[keep3], np.ascontiguousarray(C3[:, keep3]))


def _keep(Cm: np.ndarray, rtol: float) -> np.ndarray:
    if Cm.shape[1] == 0:
        return np.zeros(0, dtype=bool)
    nrm = np.abs(Cm).max(axis=0)
    return nrm > rtol * max(nrm.max(), np.finfo(float).tiny)


@dataclass(frozen=True)
class Plant:
    """Nonlinear modal plant in scaled coordinates, as arrays for the compiled kernels.

    ``x_s = [x1, v]``, ``q = x1 / omega``::

        x1' = omega v
        v'  = MB u - MC v - MK q - MC2 m2(q) - MC3 m3(q)

    Attributes
    ----------
    om : ndarray, shape (n,)   [rad/s]
    MK, MC : ndarray, shape (n, n)   ``M^-1 K_t`` [1/s^2], ``M^-1 C`` [1/s]
    MB : ndarray, shape (n, m)       ``M^-1 Bv`` [m/(s^2 V)]
    i2, j2, MC2 : quadratic monomials and ``(M^-1 C2)^T``, shape (n2, n)
    i3, j3, k3, MC3 : cubic monomials and ``(M^-1 C3)^T``, shape (n3, n)
        (stored transposed so that the kernels' inner loops are contiguous)
    """

    om: np.ndarray
    MK: np.ndarray
    MC: np.ndarray
    MB: np.ndarray
    i2: np.ndarray
    j2: np.ndarray
    MC2: np.ndarray
    i3: np.ndarray
    j3: np.ndarray
    k3: np.ndarray
    MC3: np.ndarray

    def as_tuple(self) -> tuple:
        """Arrays in the order the compiled kernels take them."""
        return (self.om, self.MK, self.MC, self.MB, self.i2, self.j2, self.MC2,
                self.i3, self.j3, self.k3, self.MC3)


def build_plant(model: ModalModel, ss: StateSpace, nonlinear: bool = True) -> Plant:
    """Plant arrays for `model` at the design point and actuators of `ss`."""
    Minv = np.linalg.inv(ss.M)
    n = model.n
    if nonlinear:
        i2, j2, C2, i3, j3, k3, C3 = compact_terms(model.Kq, model.Kqq, rtol=1e-14)
    else:
        e = np.zeros(0, np.int64)
        i2 = j2 = i3 = j3 = k3 = e
        C2 = C3 = np.zeros((n, 0))
    c = np.ascontiguousarray
    return Plant(om=c(ss.omega, dtype=float), MK=c(Minv @ ss.Kt), MC=c(Minv @ ss.Cd),
                 MB=c(Minv @ ss.Bv), i2=i2, j2=j2, MC2=c((Minv @ C2).T), i3=i3, j3=j3, k3=k3,
                 MC3=c((Minv @ C3).T))


# ----------------------------------------------------------------------------- kernels

@njit(cache=True, fastmath=False)
def plant_rhs(xs, u, pl, out):
    """Scaled-state derivative of the nonlinear plant (in place into `out`, shape (2n,))."""
    om, MK, MC, MB, i2, j2, MC2, i3, j3, k3, MC3 = pl
    n = om.shape[0]
    q = xs[:n] / om
    v = xs[n:]
    for r in range(n):
        out[r] = om[r] * v[r]
    acc = MB @ u - MC @ v - MK @ q
    for m in range(i2.shape[0]):
        mq = q[i2[m]] * q[j2[m]]
        for r in range(n):
            acc[r] -= MC2[m, r] * mq
    for m in range(i3.shape[0]):
        mq = q[i3[m]] * q[j3[m]] * q[k3[m]]
        for r in range(n):
            acc[r] -= MC3[m, r] * mq
    for r in range(n):
        out[n + r] = acc[r]


@njit(cache=True)
def rk4_steps(xs, u, h, nsub, pl):
    """Advance `xs` (scaled, shape (2n,)) by `nsub` RK4 steps of size `h` with `u` held; returns new array."""
    N = xs.shape[0]
    x = xs.copy()
    k1 = np.empty(N)
    k2 = np.empty(N)
    k3 = np.empty(N)
    k4 = np.empty(N)
    for _ in range(nsub):
        plant_rhs(x, u, pl, k1)
        plant_rhs(x + 0.5 * h * k1, u, pl, k2)
        plant_rhs(x + 0.5 * h * k2, u, pl, k3)
        plant_rhs(x + h * k3, u, pl, k4)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@njit(cache=True)
def linearized_A(xs, pl, mode):
    """``A_bar`` (scaled, shape (2n, 2n)) at `xs`: mode 0 secant (paper), 1 Jacobian."""
    om, MK, MC, MB, i2, j2, MC2, i3, j3, k3, MC3 = pl
    n = om.shape[0]
    q = xs[:n] / om
    w2 = 0.5 if mode == 0 else 1.0
    w3 = 1.0 / 3.0 if mode == 0 else 1.0
    J = MK.copy()
    for m in range(i2.shape[0]):
        a, b = i2[m], j2[m]
        for r in range(n):
            c = w2 * MC2[m, r]
            J[r, a] += c * q[b]
            J[r, b] += c * q[a]
    for m in range(i3.shape[0]):
        a, b, d = i3[m], j3[m], k3[m]
        qab, qad, qbd = q[a] * q[b], q[a] * q[d], q[b] * q[d]
        for r in range(n):
            c = w3 * MC3[m, r]
            J[r, a] += c * qbd
            J[r, b] += c * qad
            J[r, d] += c * qab
    A = np.zeros((2 * n, 2 * n))
    for r in range(n):
        A[r, n + r] = om[r]
        for s in range(n):
            A[n + r, s] = -J[r, s] / om[s]
            A[n + r, n + s] = -MC[r, s]
    return A


@njit(cache=True)
def taylor4_transition(A, dt):
    """``I + Z + Z^2/2 + Z^3/6 + Z^4/24`` with ``Z = A dt`` (shape (N, N))."""
    N = A.shape[0]
    Z = A * dt
    Phi = np.eye(N)
    term = np.eye(N)
    for k in range(1, 5):
        term = term @ Z / k
        Phi = Phi + term
    return Phi


@njit(cache=True)
def ekf_update(xh, P, y, C, Rd):
    """Measurement update (Joseph form); returns ``(x, P, K)``, K shape (N, p)."""
    PCt = P @ C.T
    S = C @ PCt + Rd
    S = 0.5 * (S + S.T)
    K = np.linalg.solve(S, PCt.T).T
    x = xh + K @ (y - C @ xh)
    IKC = np.eye(P.shape[0]) - K @ C
    P = IKC @ P @ IKC.T + K @ Rd @ K.T
    P = 0.5 * (P + P.T)
    return x, P, K


@njit(cache=True)
def ekf_update_info(xh, P, y, C, CtRi, CtRiC):
    """Information-form update for many sensors (p > N); returns ``(x, P, K)``.

    ``P+ = (P^-1 + C^T R_d^-1 C)^-1``, ``K = P+ C^T R_d^-1``: two N x N inversions
    instead of a p x p solve (``CtRi = C^T R_d^-1``, ``CtRiC = C^T R_d^-1 C`` precomputed).
    """
    Pp = np.linalg.inv(np.linalg.inv(P) + CtRiC)
    Pp = 0.5 * (Pp + Pp.T)
    K = Pp @ CtRi
    x = xh + K @ (y - C @ xh)
    return x, Pp, K


@njit(cache=True)
def ekf_predict(xh, P, u, dt, nsub, Qd, pl, mode):
    """Prediction over one sample: nonlinear RK4 state, Taylor-4 covariance; returns ``(x, P)``."""
    Ab = linearized_A(xh, pl, mode)
    Phi = taylor4_transition(Ab, dt)
    x = rk4_steps(xh, u, dt / nsub, nsub, pl)
    P = Phi @ P @ Phi.T + Qd
    P = 0.5 * (P + P.T)
    return x, P


@njit(cache=True)
def _ekf_run(x0, P0, us, ys, dt, nsub, C, Qd, Rd, pl, mode):
    ns = ys.shape[0]
    N = x0.shape[0]
    X = np.empty((ns, N))
    x = x0.copy()
    P = P0.copy()
    K = np.zeros((N, C.shape[0]))
    for k in range(ns):
        x, P, K = ekf_update(x, P, ys[k], C, Rd)
        X[k] = x
        x, P = ekf_predict(x, P, us[k], dt, nsub, Qd, pl, mode)
    return X, P, K


def ekf_filter(plant: Plant, C, Qe, Re, dt: float, us, ys, x0, P0, nsub: int = 1,
               linearization: str = "secant"):
    """Run the discrete EKF over recorded inputs and measurements (scaled coordinates).

    Parameters
    ----------
    plant : Plant
    C : ndarray, shape (p, N)
    Qe, Re : ndarray, shape (N, N), (p, p)
        Continuous noise intensities; discretised as ``Q_e dt`` and ``R_e / dt``.
    dt : float
        Sample period [s].
    us : ndarray, shape (ns, m)
        Input held over sample k [V].
    ys : ndarray, shape (ns, p)
        Measurement at the start of sample k.
    x0 : ndarray, shape (N,)
    P0 : ndarray, shape (N, N)
    nsub : int
        RK4 substeps per sample for the state prediction.
    linearization : {"secant", "jacobian"}

    Returns
    -------
    X : ndarray, shape (ns, N)
        Filtered (a posteriori) estimates at each sample.
    P : ndarray, shape (N, N)
        Predicted covariance after the last sample.
    K : ndarray, shape (N, p)
        Last update gain (``K / dt`` approximates the continuous ``K_e``).
    """
    mode = LINEARIZATIONS[linearization]
    f = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    return _ekf_run(f(x0), f(P0), f(np.atleast_2d(us)), f(np.atleast_2d(ys)), float(dt), int(nsub),
                    f(C), f(Qe) * dt, f(Re) / dt, plant.as_tuple(), mode)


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
    N, m = B.shape
    p = C.shape[0]
    Z = np.zeros((N + m + p, N + m + p))
    Z[:N, :N] = A - Ke @ C
    Z[:N, N:N + m] = B
    Z[:N, N + m:] = Ke
    E = expm(Z * dt)
    return E[:N, :N], E[:N, N:N + m], E[:N, N + m:]
