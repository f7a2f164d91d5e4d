"""Alternating frequency-time (AFT) projection of a nonlinear force's Jacobian onto harmonic coefficients.

With N time samples ``q = B X`` of the harmonic coefficients X (B: (N, 2H+1) basis samples, P its
(pseudo-)inverse (2H+1, N)) and the sampled Jacobians ``J[j] = df/dq`` at sample j (N, n, n), the
Jacobian of the coefficients ``F = P f(B X)`` with respect to X is
``dF[k, r] / dX[l, s] = sum_j P[k, j] J[j, r, s] B[j, l]``. The harmonic balance of the LCO
(:mod:`panelflutter_cli.dynamics.lco_freq`), its continuation (:mod:`panelflutter_cli.dynamics.continuation`)
and Hill's method (:mod:`panelflutter_cli.dynamics.floquet`) all use this one projection.
"""
from __future__ import annotations

import numpy as np

__all__ = ["project_jacobian"]


def project_jacobian(P: np.ndarray, J: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``sum_j P[k, j] J[j, r, s] B[j, l]`` reshaped to the coefficient Jacobian.

    Parameters
    ----------
    P : ndarray, shape (K, N)
        Projection of N time samples onto K harmonic coefficients.
    J : ndarray, shape (N, n, n)
        Jacobian of the force at each sample.
    B : ndarray, shape (N, L)
        Samples of the L basis functions the Jacobian acts on (B for displacements, B D for velocities).

    Returns
    -------
    ndarray, shape (K n, L n)
        Rows ``k n + r``, columns ``l n + s``.
    """
    K, L, n = P.shape[0], B.shape[1], J.shape[1]
    return np.einsum("kj,jrs,jl->krls", P, J, B, optimize=True).reshape(K * n, L * n)
