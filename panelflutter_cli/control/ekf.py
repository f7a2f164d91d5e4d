"""Discrete-time EKF (paper eq. 29).

Everything here works in the omega-scaled state ``x_s = [Omega q, q']`` of
`panelflutter_cli.control.statespace`; the nonlinear plant, its right-hand side and its
linearisations ``A_bar`` are those of :mod:`panelflutter_cli.dynamics.plant`.

EKF (discrete time, at the controller sample period ``dt``; default
:data:`panelflutter_cli.control.config.DEFAULT_SAMPLE_RATE_HZ`, 10 kHz):

* update with ``y_k``: ``S = C P C^T + R_d``, ``K_k = P C^T S^-1``,
  ``x += K_k (y - C x)``, Joseph form ``P = (I-KC) P (I-KC)^T + K R_d K^T``;
* predict over ``dt`` with ``u_k`` held: the state by RK4 substeps of the *nonlinear*
  model, the covariance by ``P = Phi P Phi^T + Q_d`` with ``Phi`` the 4th-order Taylor series of
  ``expm(A_bar dt)`` (the RK4 transition matrix of the linearisation; in ``n_cov`` substeps,
  ``T4(A_bar dt / n_cov)^n_cov``, where one step would leave Taylor-4's stability region:
  :func:`covariance_substeps`, one for piston theory, two for potential flow's fast lag states),
  ``A_bar`` evaluated at the estimate at the start of the interval (``Phi`` by
  products that skip the zero and diagonal blocks of ``A_bar``, ``P`` on its upper triangle:
  ``docs/performance.md``);
* ``Q_d = Q_e dt``, ``R_d = R_e / dt`` (continuous intensities ``Q_e``, ``R_e``), so that the
  filter tends to the continuous Kalman filter of `panelflutter_cli.control.riccati.kalman` as dt -> 0
  (``K_k / dt -> K_e``).

``A_bar`` is either the paper's secant form ``A + Delta A_q(x_hat)`` (``"secant"``) or the
true Jacobian of the nonlinear force (``"jacobian"``).
"""
from __future__ import annotations

import numpy as np
from panelflutter_cli.jit import njit

from panelflutter_cli.control.statespace import StateSpace
from panelflutter_cli.dynamics.integrate import rk4_steps
from panelflutter_cli.dynamics.plant import Linearization, Plant, linearized_A, make_plant
from panelflutter_cli.rom.forces import FASTMATH, CubicForce
from panelflutter_cli.rom.model import ModalModel

LINEARIZATIONS = {"secant": int(Linearization.SECANT), "jacobian": int(Linearization.JACOBIAN)}


def build_plant(model: ModalModel, ss: StateSpace, nonlinear: bool = True, lag=None) -> Plant:
    """Plant (omega-scaled state) of `model` at the design point and actuators of `ss`.

    ``nonlinear=False`` drops f2 + f3 (a linear plant); ``lag`` the aerodynamic lag states
    (:class:`panelflutter_cli.rom.lag.LagStates`, appended to the state; default none).
    """
    n = model.n
    force = CubicForce.from_model(model) if nonlinear else \
        CubicForce.from_tensors(np.zeros((n, n, n)), np.zeros((n, n, n, n)))
    return make_plant(ss.M, ss.Cd, ss.Kt, force, om=ss.omega, Bv=ss.Bv, lag=lag)


@njit(cache=True)
def taylor4_transition(A, dt, first_order=False, n=-1):
    """``I + Z + Z^2/2 + Z^3/6 + Z^4/24`` with ``Z = A dt`` (shape (N, N)), Horner form.

    ``first_order``: A is a first-order matrix whose first n rows are ``[0, diag(om), 0]`` (row r
    only in column n + r), the other N - n rows general: ``[[0, diag(om)], [X, Y]]`` (n = N/2, as
    :func:`panelflutter_cli.dynamics.linear.first_order_matrix` builds it; the default ``n < 0``), or
    that matrix with lag states appended (:func:`panelflutter_cli.dynamics.linear.augmented_matrix`,
    N = 2n + n_a: pass n). Each product ``Z @ Phi`` then costs one (N - n, N) @ (N, N) product and a
    row scaling instead of a full (N, N) @ (N, N) product (the same transition to round-off).
    """
    N = A.shape[0]
    if not first_order:
        Z = A * dt
        Phi = np.eye(N) + Z / 4.0
        for k in (3.0, 2.0, 1.0):
            Phi = Z @ Phi / k
            for i in range(N):
                Phi[i, i] += 1.0
        return Phi
    if n < 0:
        n = N // 2
    nb = N - n
    Zb = A[n:, :] * dt            # (N - n, N): the rows of Z that are not a scaled identity
    zt = np.empty(n)              # Z[r, n + r], the rest of the top rows being zeros
    for r in range(n):
        zt[r] = A[r, n + r] * dt
    Phi = np.zeros((N, N))
    for r in range(n):
        Phi[r, n + r] = zt[r] / 4.0
    for r in range(nb):
        for j in range(N):
            Phi[n + r, j] = Zb[r, j] / 4.0
    for i in range(N):
        Phi[i, i] += 1.0
    New = np.empty((N, N))
    for k in (3.0, 2.0, 1.0):
        Yb = Zb @ Phi
        for r in range(n):
            z = zt[r] / k
            for j in range(N):
                New[r, j] = z * Phi[n + r, j]
        for r in range(nb):
            for j in range(N):
                New[n + r, j] = Yb[r, j] / k
        for i in range(N):
            New[i, i] += 1.0
        Phi, New = New, Phi
    return Phi


#: Largest ``max|eig(A)| dt / n_cov`` of one Taylor-4 step of the EKF's covariance prediction: inside the
#: stability bound of the Taylor-4 (RK4) transition on the negative real axis (about 2.785), with a margin.
COV_STEP_LIMIT = 2.5


def covariance_substeps(A, dt: float) -> int:
    """Substeps ``n_cov`` of the EKF's covariance transition (:func:`rk4_transition`): the fewest with
    ``max|eig(A)| dt / n_cov <= COV_STEP_LIMIT``. One for piston theory's panels at 10 kHz (max|eig| dt
    <= 0.7 for the 16-mode square), so their transition is the one-step Taylor-4 matrix; two for the fast
    aerodynamic lag states of potential flow (rate dt about 2.9), whose one-step matrix grows."""
    rho = float(np.abs(np.linalg.eigvals(np.asarray(A, dtype=float))).max())
    return max(1, int(np.ceil(rho * dt / COV_STEP_LIMIT)))


@njit(cache=True)
def rk4_transition(A, dt, nsub=1, first_order=False, n=-1):
    """The RK4 transition matrix of ``x' = A x`` over ``dt`` in ``nsub`` substeps: the Taylor-4 matrix of
    ``A dt / nsub`` (:func:`taylor4_transition`) to the power ``nsub`` (shape (N, N)); ``nsub = 1`` is
    :func:`taylor4_transition` itself (:func:`covariance_substeps` chooses nsub)."""
    Phi1 = taylor4_transition(A, dt / nsub, first_order, n)
    if nsub == 1:
        return Phi1
    Phi = Phi1.copy()
    for _ in range(nsub - 1):
        Phi = Phi1 @ Phi
    return Phi


@njit(cache=True, fastmath=FASTMATH)
def propagate_covariance(Phi, P, Qd):
    """``Phi P Phi^T + Q_d`` for symmetric P and Q_d (each (N, N)): ``W = Phi P`` by BLAS, then the
    upper triangle of ``W Phi^T + Q_d`` by dot products (N(N+1)/2 of the N^2), mirrored; the
    result is symmetric by construction."""
    N = P.shape[0]
    W = Phi @ P
    out = np.empty((N, N))
    for i in range(N):
        w = W[i]
        for j in range(i, N):
            f = Phi[j]
            acc = 0.0
            for k in range(N):
                acc += w[k] * f[k]
            out[i, j] = acc + Qd[i, j]
    for i in range(N):
        for j in range(i):
            out[i, j] = out[j, i]
    return out


@njit(cache=True)
def _spd_solve(S, B):
    """``S^-1 B`` for a small symmetric positive definite S (p, p) by Cholesky loops; B (p, k).

    Falls back to `np.linalg.solve` when S is not numerically positive definite.
    """
    p = S.shape[0]
    L = np.zeros((p, p))
    for i in range(p):
        for j in range(i + 1):
            acc = S[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:
                    return np.linalg.solve(S, B)
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    X = B.copy()
    for c in range(X.shape[1]):
        for i in range(p):                  # L z = b
            acc = X[i, c]
            for k in range(i):
                acc -= L[i, k] * X[k, c]
            X[i, c] = acc / L[i, i]
        for i in range(p - 1, -1, -1):      # L^T x = z
            acc = X[i, c]
            for k in range(i + 1, p):
                acc -= L[k, i] * X[k, c]
            X[i, c] = acc / L[i, i]
    return X


@njit(cache=True)
def ekf_update(xh, P, y, C, Rd):
    """Measurement update (Joseph form); returns ``(x, P, K)``, K shape (N, p).

    The Joseph form ``(I-KC) P (I-KC)^T + K R_d K^T`` is evaluated expanded as
    ``P - K (C P) - (C P)^T K^T + K S K^T`` with ``S = C P C^T + R_d``: the same expression
    for any K (not only the optimal one), in O(N^2 p) instead of two N^3 products; the
    N x p and p x p products are plain loops (p is small: one sensor per patch).
    """
    N = P.shape[0]
    p = C.shape[0]
    CP = np.zeros((p, N))
    for i in range(p):
        for k in range(N):
            c = C[i, k]
            if c != 0.0:
                for j in range(N):
                    CP[i, j] += c * P[k, j]
    S = Rd.copy()
    for i in range(p):
        for j in range(p):
            acc = 0.0
            for k in range(N):
                acc += CP[i, k] * C[j, k]
            S[i, j] += acc
    S = 0.5 * (S + S.T)
    K = _spd_solve(S, CP).T.copy()                # (N, p)
    innov = y.copy()
    for i in range(p):
        for k in range(N):
            innov[i] -= C[i, k] * xh[k]
    x = xh.copy()
    KS = np.zeros((N, p))
    for r in range(N):
        for i in range(p):
            x[r] += K[r, i] * innov[i]
            acc = 0.0
            for j in range(p):
                acc += K[r, j] * S[j, i]
            KS[r, i] = acc
    Kt = K.T.copy()                               # (p, N): contiguous inner loops below
    Pn = P.copy()
    for r in range(N):
        for i in range(p):
            a = K[r, i]
            b = KS[r, i] - CP[i, r]
            for c in range(N):
                Pn[r, c] += b * Kt[i, c] - a * CP[i, c]
    for r in range(N):
        for c in range(r + 1, N):
            v = 0.5 * (Pn[r, c] + Pn[c, r])
            Pn[r, c] = v
            Pn[c, r] = v
    return x, Pn, K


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
def ekf_predict(xh, P, u, dt, nsub, Qd, pl, mode, ncov=1):
    """Prediction over one sample: nonlinear RK4 state (``nsub`` substeps), Taylor-4 covariance in
    ``ncov`` substeps (:func:`covariance_substeps`); returns ``(x, P)``."""
    Ab = linearized_A(xh, pl, mode)      # (2n + n_a) square: the lag states of the plant, if any
    Phi = rk4_transition(Ab, dt, ncov, True, pl.om.shape[0])
    x = rk4_steps(xh, pl.MB @ u, dt / nsub, nsub, pl)
    return x, propagate_covariance(Phi, P, Qd)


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
                    f(C), f(Qe) * dt, f(Re) / dt, plant, mode)
