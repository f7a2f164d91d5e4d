"""Full-tensor (einsum) nonlinear modal force, Jacobian and secant: the independent reference
of the distinct-monomial kernels of `panelflutter_cli.rom.forces` (tests only).

``f_r = sum_st Kq[r,s,t] q_s q_t + sum_stu Kqq[r,s,t,u] q_s q_t q_u`` [N] for q (n,) [m].
"""
from __future__ import annotations

import numpy as np


def force(Kq: np.ndarray, Kqq: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``f2(q) + f3(q)``, shape (n,)."""
    return np.einsum("rst,s,t->r", Kq, q, q) + np.einsum("rstu,s,t,u->r", Kqq, q, q, q)


def jacobian(Kq: np.ndarray, Kqq: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``d(f2 + f3)/dq``, shape (n, n), valid for any (unsymmetric) Kq and Kqq."""
    J2 = np.einsum("rst,t->rs", Kq, q) + np.einsum("rts,t->rs", Kq, q)
    J3 = np.einsum("rstu,t,u->rs", Kqq, q, q) + np.einsum("rtsu,t,u->rs", Kqq, q, q) \
        + np.einsum("rtus,t,u->rs", Kqq, q, q)
    return J2 + J3


def secant(Kq: np.ndarray, Kqq: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Paper-form secant ``sym_st Kq[r,s,t] q_t + Kqq[r,s,t,u] q_t q_u`` (Kqq symmetric in s, t, u)."""
    return 0.5 * (np.einsum("rst,t->rs", Kq, q) + np.einsum("rts,t->rs", Kq, q)) \
        + np.einsum("rstu,t,u->rs", Kqq, q, q)
