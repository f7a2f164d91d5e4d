"""LQR and steady Kalman-filter gains from continuous algebraic Riccati equations (paper eqs. 25-28).

Conventions
-----------
* LQR: ``u = -K x`` with ``K = R^-1 B^T S`` and ``A^T S + S A - S B R^-1 B^T S + Q = 0``.
* Kalman: the *filter* gain of the continuous filter
  ``x_hat' = A x_hat + B u + K_e (y - C x_hat)``, ``K_e = P C^T R_e^-1`` with
  ``A P + P A^T - P C^T R_e^-1 C P + Q_e = 0`` (not a discrete predictor gain).

Both are solved with ``scipy.linalg.solve_continuous_are`` on symmetrised weights
(plus one Newton-Kleinman refinement step, kept if it lowers the residual) and the
relative residual ``||ARE(S)||_F / ||Q||_F`` is returned and checked.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

try:  # the project's error hierarchy, when present
    from .errors import NumericalError
except ImportError:  # pragma: no cover - fallback until errors.py exists
    class NumericalError(RuntimeError):
        """A numerical procedure failed its own accuracy check."""

        exit_code = 1

RESIDUAL_TOL = 1e-6


def _sym(M: np.ndarray) -> np.ndarray:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    return 0.5 * (M + M.T)


def _check_square(M: np.ndarray, n: int, name: str) -> None:
    if M.shape != (n, n):
        raise ValueError(f"`{name}` must have shape ({n}, {n}), got {M.shape}.")


def riccati_residual(A, B, Q, R, S) -> float:
    """Relative residual ``||A^T S + S A - S B R^-1 B^T S + Q||_F / ||Q||_F``."""
    SB = S @ B
    res = A.T @ S + S @ A - SB @ np.linalg.solve(R, SB.T) + Q
    return float(np.linalg.norm(res) / max(np.linalg.norm(Q), np.finfo(float).tiny))


def lqr(A, B, Q, R, tol: float = RESIDUAL_TOL):
    """Continuous LQR gain.

    Parameters
    ----------
    A : array_like, shape (N, N)
    B : array_like, shape (N, m)
    Q : array_like, shape (N, N)
        State weight, symmetric positive semidefinite (symmetrised here).
    R : array_like, shape (m, m) or float
        Control weight, symmetric positive definite; a scalar means ``R I``.
    tol : float
        Largest accepted relative Riccati residual.

    Returns
    -------
    K : ndarray, shape (m, N)
        Gain, ``u = -K x``.
    S : ndarray, shape (N, N)
        Stabilising Riccati solution.
    residual : float
        Relative Riccati residual.

    Raises
    ------
    NumericalError
        If the residual exceeds `tol` or the solver fails.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    N, m = B.shape
    Q = _sym(Q)
    R = _sym(R * np.eye(m) if np.ndim(R) == 0 else R)
    _check_square(A, N, "A")
    _check_square(Q, N, "Q")
    _check_square(R, m, "R")
    try:
        S = solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise NumericalError(f"LQR Riccati solve failed: {exc}") from exc
    S = 0.5 * (S + S.T)
    res = riccati_residual(A, B, Q, R, S)
    # one Newton-Kleinman refinement, kept only if it helps (weak-control cases)
    K = np.linalg.solve(R, B.T @ S)
    try:
        S1 = solve_continuous_lyapunov((A - B @ K).T, -(Q + K.T @ R @ K))
        S1 = 0.5 * (S1 + S1.T)
        res1 = riccati_residual(A, B, Q, R, S1)
        if res1 < res:
            S, res = S1, res1
    except (np.linalg.LinAlgError, ValueError):
        pass
    if not np.isfinite(res) or res > tol:
        raise NumericalError(f"LQR Riccati residual {res:.3e} exceeds {tol:.1e}; scale the states.")
    K = np.linalg.solve(R, B.T @ S)
    return K, S, res


def measurement_noise(C, mode: str = "diag", eps: float = 1e-6) -> np.ndarray:
    """Sensor-noise weight ``R_e`` from ``C C^T`` (paper eq. 33).

    ``C C^T`` is singular when there are more sensors than states (100 charges,
    32 states), so by default its diagonal is used.

    Parameters
    ----------
    C : array_like, shape (p, N)
        Output matrix (physical coordinates, so that R_e does not depend on scaling).
    mode : {"diag", "reg", "full"}
        ``"diag"`` (default): ``diag(C C^T)``; ``"reg"``: ``C C^T + eps trace(C C^T)/p I``;
        ``"full"``: ``C C^T`` itself (only when nonsingular).
    eps : float
        Relative regularisation for ``"reg"``.

    Returns
    -------
    ndarray, shape (p, p)
    """
    C = np.atleast_2d(np.asarray(C, dtype=float))
    G = C @ C.T
    if mode == "diag":
        Re = np.diag(np.diag(G))
    elif mode == "reg":
        Re = G + eps * np.trace(G) / G.shape[0] * np.eye(G.shape[0])
    elif mode == "full":
        Re = G
    else:
        raise ValueError("`mode` must be 'diag', 'reg' or 'full'.")
    if np.any(np.diag(Re) <= 0):
        raise ValueError("R_e has a zero diagonal entry: a sensor sees no mode.")
    return _sym(Re)


def kalman(A, C, Qe, Re, tol: float = RESIDUAL_TOL):
    """Steady continuous Kalman filter gain (filter convention ``K_e = P C^T R_e^-1``).

    Parameters
    ----------
    A : array_like, shape (N, N)
    C : array_like, shape (p, N)
    Qe : array_like, shape (N, N)
        Process-noise intensity (noise enters every state).
    Re : array_like, shape (p, p) or float
        Measurement-noise intensity, positive definite (see `measurement_noise`).
    tol : float
        Largest accepted relative residual ``||ARE(P)|| / ||Q_e||``.

    Returns
    -------
    Ke : ndarray, shape (N, p)
    P : ndarray, shape (N, N)
        Steady error covariance.
    residual : float

    Raises
    ------
    NumericalError
        If the residual exceeds `tol` or the solver fails.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    C = np.asarray(C, dtype=float).reshape(-1, A.shape[0])
    p = C.shape[0]
    Re = Re * np.eye(p) if np.ndim(Re) == 0 else Re
    # duality: the filter Riccati equation is the LQR one for (A^T, C^T)
    try:
        _, P, res = lqr(A.T, C.T, Qe, Re, tol=tol)
    except NumericalError as exc:
        raise NumericalError(f"Kalman {exc}") from exc
    Ke = np.linalg.solve(_sym(Re), C @ P).T
    return Ke, P, res
