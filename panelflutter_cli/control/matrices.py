"""Small matrix helpers of the Riccati solves and PBH tests."""
from __future__ import annotations

import numpy as np


def sym(M) -> np.ndarray:
    """Symmetric part ``(M + M^T) / 2`` of a float matrix (a scalar becomes (1, 1))."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    return 0.5 * (M + M.T)


def check_square(M: np.ndarray, n: int, name: str) -> None:
    """Raise ValueError unless ``M`` has shape (n, n)."""
    if M.shape != (n, n):
        raise ValueError(f"`{name}` must have shape ({n}, {n}), got {M.shape}.")


def fro(M) -> float:
    """Frobenius norm."""
    return float(np.linalg.norm(M))
