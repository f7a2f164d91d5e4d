"""LQR and steady Kalman-filter gains from continuous algebraic Riccati equations (paper eqs. 25-28).

Conventions
-----------
* LQR: ``u = -K x`` with ``K = R^-1 B^T S`` and ``A^T S + S A - S B R^-1 B^T S + Q = 0``.
* Kalman: the *filter* gain of the continuous filter
  ``x_hat' = A x_hat + B u + K_e (y - C x_hat)``, ``K_e = P C^T R_e^-1`` with
  ``A P + P A^T - P C^T R_e^-1 C P + Q_e = 0`` (not a discrete predictor gain).

Solution and checks
-------------------
1. PBH test (`panelflutter_cli.control.pbh.pbh_report`) of every unstable or marginal
   eigenvalue of ``A``: when one of them cannot be controlled (LQR) or observed (Kalman), no
   stabilising solution exists and `NumericalError` names those modes, their (m, n) labels and
   symmetry family.
2. ``scipy.linalg.solve_continuous_are`` (Schur method) on symmetrised weights.
3. One Newton-Kleinman step: with ``K_0 = R^-1 B^T S_0`` and the closed-loop matrix
   ``F = A - B K_0`` (Hurwitz when ``S_0`` is stabilising), solve the Lyapunov equation
   ``F^T S_1 + S_1 F + Q + K_0^T R K_0 = 0``; ``S_1`` is kept only if its Lyapunov residual
   passes and its Riccati residual is lower than that of ``S_0``.  Its Riccati residual is
   exactly the Lyapunov residual minus ``(S_1 - S_0) G (S_1 - S_0)``, ``G = B R^-1 B^T``:
   round-off of a backward-stable Lyapunov solve plus a term quadratic in the Schur error.
4. Acceptance: the backward-error residual (`riccati_residual`) is at most `RESIDUAL_TOL` and
   ``A - B K`` is Hurwitz.

Residual measure (a normwise backward error: the residual relative to the size of its terms)::

    rho(S) = ||A^T S + S A - S G S + Q||_F / (||A^T S||_F + ||S A||_F + ||S G S||_F + ||Q||_F)

It is 0 for the exact solution, at most 1 for any S, and unchanged (up to round-off) when
Q and R are scaled together, the states are scaled uniformly (``x -> alpha x``) or rotated
(``x -> U x``, U orthogonal), or the inputs are scaled (a non-uniform state scaling does change
it, which is why it is evaluated in the omega-scaled coordinates of
`panelflutter_cli.control.statespace`); the former ``||.||_F / ||Q||_F`` grew
with ``||S A|| / ||Q||`` (1e9 for weakly sensed models), so round-off looked like failure.
The Lyapunov check uses the same form, ``||F^T X + X F + W||_F / (||F^T X||_F + ||X F||_F + ||W||_F)``.

Threshold, in the gap between round-off and failure (a stated rule with a margin)
---------------------------------------------------------------------------------
The Schur-based (Bartels-Stewart) Lyapunov solve of step 3 works with orthogonal transformations,
so its residual is of order ``c N eps`` of these terms with c a small constant; the quadratic term
is of order ``(eps cond)^2`` and grows as the problem gets ill-conditioned (a fast filter, small
``R_e``).  Genuine failure (a Hamiltonian eigenvalue on the imaginary axis: an unstable mode the
sensors cannot observe, past the flutter of a family the patches cannot reach) leaves no accurate
solution at all.  Measured (``studies/diagnostics/riccati_gap.py``: the LE/TE case's Kalman filter,
16 modes, at ``lambda_cr (1 + 0.04 k)``, k = 0..39, R_e x 1, 1e-6, 1e-7, 1e-8, each over 1 and 2
BLAS threads and two 1e-13 relative perturbations of the modal matrices; the quick model in
`tests/test_lqr.py`):

* accurate designs, after the Newton step: at most 7.6e-11 (R_e x 1e-8; 6.9e-12 at 1e-7, 5e-15 at
  the paper's R_e), with the gains K_e of the four builds equal to 5e-11 relative;
* no solution (the Schur solve past the n-even flutter, the PBH refusal bypassed): at least 1.4e-3,
  usually 0.1 - 1, or no finite solution found.

`RESIDUAL_TOL` is ``sqrt(eps)`` = 1.5e-8 (half the digits): 196 times above the largest round-off
measured and 9.4e4 times below the smallest failure.  The former threshold, ``1000 N eps`` (7.1e-12 at
N = 32), was 1000 times the round-off of the paper's ``R_e`` and sat inside the round-off of the fast
filters: a 16-mode LQG at R_e x 1e-7 was refused at 8.41e-12 in one build and accepted at 5.99e-12
in another, so a lambda_max hinged on round-off.  A verdict inside the band
``[RESIDUAL_TOL / RESIDUAL_MARGIN, RESIDUAL_TOL RESIDUAL_MARGIN]`` (none measured) is reported as
such: an accepted design there raises a `panelflutter_cli.notices.SanityWarning`, a refused one says
so in its error.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from panelflutter_cli.control.matrices import check_square, fro, sym
from panelflutter_cli.control.pbh import PBHReport, pbh_report
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.notices import warn

EPS = float(np.finfo(float).eps)

RESIDUAL_TOL = float(np.sqrt(EPS))
"""Largest accepted backward error of a Riccati solution (module notes: the measured gap)."""
RESIDUAL_MARGIN = 100.0
"""A verdict within this factor of `RESIDUAL_TOL` (either side) is reported as near the threshold."""


def riccati_residual(A, B, Q, R, S) -> float:
    """Backward-error residual of ``A^T S + S A - S B R^-1 B^T S + Q = 0``.

    Parameters
    ----------
    A : ndarray, shape (N, N)
    B : ndarray, shape (N, m)
    Q : ndarray, shape (N, N)
    R : ndarray, shape (m, m)
    S : ndarray, shape (N, N)

    Returns
    -------
    float
        ``||res||_F / (||A^T S||_F + ||S A||_F + ||S G S||_F + ||Q||_F)`` with
        ``G = B R^-1 B^T``; 0 when every term vanishes.
    """
    A, B, Q, R, S = (np.atleast_2d(np.asarray(X, dtype=float)) for X in (A, B, Q, R, S))
    SB = S @ B
    ATS, SA, SGS = A.T @ S, S @ A, SB @ np.linalg.solve(R, SB.T)
    den = fro(ATS) + fro(SA) + fro(SGS) + fro(Q)
    return fro(ATS + SA - SGS + Q) / den if den > 0 else 0.0


def lyapunov_residual(F, X, W) -> float:
    """Backward-error residual of ``F^T X + X F + W = 0``, shapes (N, N).

    ``||F^T X + X F + W||_F / (||F^T X||_F + ||X F||_F + ||W||_F)`` (0 when all terms vanish).
    """
    FTX, XF = F.T @ X, X @ F
    den = fro(FTX) + fro(XF) + fro(W)
    return fro(FTX + XF + W) / den if den > 0 else 0.0


def _hurwitz(M: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(M))) and float(np.linalg.eigvals(M).real.max()) < 0.0


def kleinman_step(A, B, Q, R, S0):
    """One Newton-Kleinman step for ``A^T S + S A - S B R^-1 B^T S + Q = 0``.

    With ``K_0 = R^-1 B^T S_0`` and ``F = A - B K_0`` solves the Lyapunov equation
    ``F^T S_1 + S_1 F + Q + K_0^T R K_0 = 0`` (Bartels-Stewart).  The step is Newton's method on
    the Riccati operator: ``S_1 - S`` is quadratic in ``S_0 - S`` near the stabilising solution S.

    Parameters
    ----------
    A : ndarray, shape (N, N)
    B : ndarray, shape (N, m)
    Q : ndarray, shape (N, N)
    R : ndarray, shape (m, m)
    S0 : ndarray, shape (N, N)
        Current iterate; ``A - B K_0`` must be Hurwitz.

    Returns
    -------
    S1 : ndarray, shape (N, N) or None
        Symmetrised new iterate; None when ``A - B K_0`` is not Hurwitz (the step is undefined).
    lyap : float
        `lyapunov_residual` of the solve (nan when not attempted).
    """
    K0 = np.linalg.solve(R, B.T @ S0)
    F = A - B @ K0
    if not _hurwitz(F):
        return None, float("nan")
    W = Q + K0.T @ R @ K0
    S1 = solve_continuous_lyapunov(F.T, -W)
    S1 = 0.5 * (S1 + S1.T)
    return S1, lyapunov_residual(F, S1, W)


def _problem(A, B, Q, R, tol, q_name: str, r_name: str):
    """Checked float arrays of ``A^T S + S A - S B R^-1 B^T S + Q = 0`` and the residual threshold.

    Returns ``A`` (N, N), ``B`` (N, m), symmetrised ``Q`` (N, N) and ``R`` (m, m) (a scalar ``R``
    means ``R I``) and `tol` (default `RESIDUAL_TOL`); `q_name`, `r_name` name the weights
    in the shape errors.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    N, m = B.shape
    Q = sym(Q)
    R = sym(R * np.eye(m) if np.ndim(R) == 0 else R)
    check_square(A, N, "A")
    check_square(Q, N, q_name)
    check_square(R, m, r_name)
    return A, B, Q, R, RESIDUAL_TOL if tol is None else float(tol)


def _care(A, B, Q, R, tol, name: str, report: PBHReport, kind: str):
    """PBH verdict, Schur solve and one Newton-Kleinman step; returns ``(S, residual)`` or raises.

    ``kind`` "control" (LQR) or "observe" (Kalman, solved as its dual) selects the PBH test that
    must pass: an uncontrollable / unobservable unstable or marginal mode leaves no stabilising
    solution.
    """
    if report.uncontrollable if kind == "control" else report.unobservable:
        raise NumericalError(f"{name}: no stabilising Riccati solution exists: {report.summary(kind)}")
    try:
        S0 = solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise NumericalError(f"{name} Riccati solve failed (Schur method: {exc}); {report.summary(kind)}") from exc
    S0 = 0.5 * (S0 + S0.T)
    res0 = riccati_residual(A, B, Q, R, S0)
    S, res, res1, note = S0, res0, float("nan"), ""
    try:
        S1, lyap = kleinman_step(A, B, Q, R, S0)
    except (np.linalg.LinAlgError, ValueError) as exc:
        S1, note = None, f"; the Lyapunov solve failed ({exc})"
    if S1 is None and not note:
        note = "; not attempted: A - B K of the Schur solution is not Hurwitz"
    elif S1 is not None:
        res1 = riccati_residual(A, B, Q, R, S1)
        if lyap > tol:
            note = f"; its Lyapunov residual {lyap:.2e} exceeds {tol:.1e}"
        elif res1 < res0:
            S, res = S1, res1
    stabilising = _hurwitz(A - B @ np.linalg.solve(R, B.T @ S))
    if not np.isfinite(res) or res > tol or not stabilising:
        what = "" if stabilising else "; the solution is not stabilising"
        if stabilising and res <= tol * RESIDUAL_MARGIN:
            what += f" (within {RESIDUAL_MARGIN:g}x of the threshold: a refusal near round-off)"
        raise NumericalError(
            f"{name} Riccati residual (backward error) {res:.2e} exceeds {tol:.1e}{what} "
            f"(Schur solve {res0:.2e}, one Newton-Kleinman step {res1:.2e}{note}); {report.summary(kind)}")
    if res > tol / RESIDUAL_MARGIN:
        warn(f"{name} Riccati residual (backward error) {res:.2e} is within {RESIDUAL_MARGIN:g}x of its "
             f"threshold {tol:.1e}: the design is accepted, but its verdict is near round-off")
    return S, res


def lqr(A, B, Q, R, tol: float | None = None, mode_labels=None):
    """Continuous LQR gain.

    Parameters
    ----------
    A : array_like, shape (N, N)
    B : array_like, shape (N, m)
    Q : array_like, shape (N, N)
        State weight, symmetric positive semidefinite (symmetrised here).
    R : array_like, shape (m, m) or float
        Control weight, symmetric positive definite; a scalar means ``R I``.
    tol : float, optional
        Largest accepted `riccati_residual` (default `RESIDUAL_TOL`).
    mode_labels : optional
        Mode labels for the PBH diagnostics (see `panelflutter_cli.control.pbh.pbh_report`).

    Returns
    -------
    K : ndarray, shape (m, N)
        Gain, ``u = -K x``.
    S : ndarray, shape (N, N)
        Stabilising Riccati solution.
    residual : float
        Backward-error Riccati residual.

    Raises
    ------
    NumericalError
        An unstable or marginal mode that the inputs cannot control (named with its label and
        family), a failed solve, a residual above `tol`, or a non-stabilising solution.
    """
    A, B, Q, R, tol = _problem(A, B, Q, R, tol, "Q", "R")
    S, res = _care(A, B, Q, R, tol, "LQR", pbh_report(A, B, None, mode_labels), "control")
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
    return sym(Re)


def kalman(A, C, Qe, Re, tol: float | None = None, mode_labels=None):
    """Steady continuous Kalman filter gain (filter convention ``K_e = P C^T R_e^-1``).

    Parameters
    ----------
    A : array_like, shape (N, N)
    C : array_like, shape (p, N)
    Qe : array_like, shape (N, N)
        Process-noise intensity (noise enters every state).
    Re : array_like, shape (p, p) or float
        Measurement-noise intensity, positive definite (see `measurement_noise`).
    tol : float, optional
        Largest accepted backward-error residual of the filter Riccati equation
        (default `RESIDUAL_TOL`).
    mode_labels : optional
        Mode labels for the PBH diagnostics (see `panelflutter_cli.control.pbh.pbh_report`).

    Returns
    -------
    Ke : ndarray, shape (N, p)
    P : ndarray, shape (N, N)
        Steady error covariance.
    residual : float

    Raises
    ------
    NumericalError
        An unstable or marginal mode that the sensors cannot observe (named with its label and
        family), a failed solve, a residual above `tol`, or a non-stabilising solution.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    C = np.asarray(C, dtype=float).reshape(-1, A.shape[0])
    A, Ct, Qe, Re, tol = _problem(A, C.T, Qe, Re, tol, "Qe", "Re")
    # duality: the filter Riccati equation is the LQR one for (A^T, C^T)
    P, res = _care(A.T, Ct, Qe, Re, tol, "Kalman", pbh_report(A, None, C, mode_labels), "observe")
    Ke = np.linalg.solve(Re, C @ P).T
    return Ke, P, res
