"""Reduced-order LQR and Kalman designs on the controllable and observable part of a design model.

When an unstable or marginal eigenvalue of ``A`` cannot be controlled (observed), the full
Riccati equation has no stabilising solution (:mod:`panelflutter_cli.control.riccati`). The
design then leaves those eigenvalues out through the exact decompositions

* control: ``U`` (N, k) an orthonormal basis of the left invariant subspace of the uncontrollable
  eigenvalues (``U^T A = L U^T``, ``U^T B = 0``) and ``V`` (N, N-k) its orthogonal complement;
  in ``x = V z + U w`` the left-out coordinates obey ``w' = L w`` whatever the input, and
  ``z' = V^T A V z + V^T A U w + V^T B u``; the design on ``(V^T A V, V^T B, V^T Q V)`` gives
  ``u = -K_z V^T x``, so ``eig(A - B K) = eig(V^T A V - V^T B K_z) U eig(L)``;
* estimation (dual): ``U`` (N, k) an orthonormal basis of the right invariant subspace of the
  unobservable eigenvalues (``A U = U L``, ``C U = 0``), ``W`` its orthogonal complement; the
  coordinates ``z = W^T x`` obey ``z' = W^T A W z + W^T B u``, ``y = C W z``; the filter gain
  ``K_e = W K_e,z`` gives ``eig(A - K_e C) = eig(W^T A W - K_e,z C W) U eig(L)``.

The left-out eigenvalues keep their open-loop values in the closed loop: a reduced-order design
stabilises what the actuators and sensors can reach and reports what it cannot.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import null_space, schur

from panelflutter_cli.control.pbh import PBHMode, PBHReport
from panelflutter_cli.control.riccati import kalman, lqr


@dataclass(frozen=True)
class LeftOut:
    """One eigenvalue of the design model that a reduced-order design leaves out.

    Attributes
    ----------
    kind : {"uncontrollable", "unobservable"}
        Left out of the LQR (actuators) or of the Kalman filter (sensors).
    mode : PBHMode
        Its PBH record (eigenvalue [1/s], carrying modes, parity families, margins).
    """

    kind: str
    mode: PBHMode

    @property
    def stable(self) -> bool:
        """Whether the left-out eigenvalue is stable open loop (``Re < 0``)."""
        return self.mode.eigenvalue.real < 0.0

    def describe(self) -> str:
        """E.g. ``"uncontrollable (1,2) 100% at 12.3+-1450j 1/s, family n even, unstable open loop"``."""
        fam = f", family {' & '.join(self.mode.families)}" if self.mode.families else ""
        return f"{self.kind} {self.mode.describe()}{fam}, {'stable' if self.stable else 'unstable'} open loop"


def invariant_basis(A: np.ndarray, eigenvalues, left: bool) -> np.ndarray:
    """Real orthonormal basis of the invariant subspace of ``A`` of the given eigenvalues.

    Parameters
    ----------
    A : ndarray, shape (N, N)
        Real system matrix [1/s].
    eigenvalues : sequence of complex
        Eigenvalues of ``A`` (one of each conjugate pair suffices; the conjugates are included).
    left : bool
        True: the left invariant subspace (``U^T A = L U^T``, from the ordered real Schur form of
        ``A^T``); False: the right one (``A U = U L``).

    Returns
    -------
    ndarray, shape (N, k)
        ``k`` = number of selected eigenvalues counted with their conjugates.
    """
    M = A.T if left else A
    targets = np.array([complex(s) for s in eigenvalues])
    scale = max(float(np.linalg.norm(A, 2)), 1.0)
    # an eigenvalue belongs to the set when it lies within 1e-8 ||A|| of a target or its conjugate
    hit = lambda re, im: bool(np.min(np.abs(targets - complex(re, abs(im)))) <= 1e-8 * scale)
    ev = np.linalg.eigvals(M)
    k = int(sum(hit(s.real, s.imag) for s in ev))
    _, Z, sdim = schur(M, output="real", sort=hit)
    if sdim != k:
        raise ValueError(f"ordered Schur form selected {sdim} eigenvalues, expected {k}")
    return Z[:, :k]


def _left_out(report: PBHReport, kind: str) -> tuple:
    bad = report.uncontrollable if kind == "uncontrollable" else report.unobservable
    if not bad:
        raise ValueError(f"no {kind} unstable or marginal eigenvalue: use the full design")
    return tuple(LeftOut(kind, c) for c in bad)


def reduced_lqr(A, B, Q, r: float, report: PBHReport):
    """LQR gain on the controllable part, leaving out the uncontrollable unstable or marginal
    eigenvalues that `report` finds (module notes; ValueError when there are none).

    Parameters
    ----------
    A : ndarray, shape (N, N)
    B : ndarray, shape (N, m)
    Q : ndarray, shape (N, N)
    r : float
        Control weight ``R = r I``.
    report : PBHReport
        PBH report of ``(A, B)`` (:func:`panelflutter_cli.control.pbh.pbh_report`).

    Returns
    -------
    K : ndarray, shape (m, N)
        Gain, ``u = -K x``.
    residual : float
        Backward-error Riccati residual of the (reduced) solve.
    left_out : tuple of LeftOut
    """
    out = _left_out(report, "uncontrollable")
    U = invariant_basis(A, [c.mode.eigenvalue for c in out], left=True)
    V = null_space(U.T)
    Kz, _, res = lqr(V.T @ A @ V, V.T @ B, V.T @ Q @ V, r)
    return Kz @ V.T, res, out


def reduced_kalman(A, C, Qe, Re, report: PBHReport):
    """Kalman filter gain on the observable part, leaving out the unobservable unstable or
    marginal eigenvalues that `report` finds (module notes; ValueError when there are none).

    Parameters
    ----------
    A : ndarray, shape (N, N)
    C : ndarray, shape (p, N)
    Qe : ndarray, shape (N, N)
        Process-noise intensity.
    Re : ndarray, shape (p, p)
        Measurement-noise intensity.
    report : PBHReport
        PBH report of ``(A, C)``.

    Returns
    -------
    Ke : ndarray, shape (N, p)
        Filter gain (filter convention).
    residual : float
    left_out : tuple of LeftOut
    """
    out = _left_out(report, "unobservable")
    W = observable_basis(A, out)
    Kz, _, res = kalman(W.T @ A @ W, C @ W, W.T @ Qe @ W, Re)
    return W @ Kz, res, out


def observable_basis(A, left_out) -> np.ndarray:
    """``W`` (N, N-k): orthonormal complement of the right invariant subspace of the unobservable
    eigenvalues in `left_out` (the coordinates ``z = W^T x`` a reduced-order filter estimates;
    module notes). A filter ``x_hat = W z_hat`` stays in its range and never copies the
    left-out dynamics."""
    U = invariant_basis(A, [c.mode.eigenvalue for c in left_out if c.kind == "unobservable"], left=False)
    return null_space(U.T)
