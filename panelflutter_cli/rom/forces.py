"""Fast quadratic + cubic modal force on distinct monomials (numba kernels).

The nonlinear modal force of the ROM (the modal equations of :mod:`panelflutter_cli.rom.model`)::

    f2_r = sum_st  Kq[r,s,t]    q_s q_t
    f3_r = sum_stu Kqq[r,s,t,u] q_s q_t q_u

is a homogeneous polynomial; it only depends on the distinct monomials
``m2_p = q_i q_j`` (i <= j, n2 = n(n+1)/2 of them) and
``m3_p = q_i q_j q_k`` (i <= j <= k, n3 = C(n+2, 3)), so that
``f2 = C2 @ m2`` and ``f3 = C3 @ m3``. The coefficient of a monomial is the sum
of the tensor entries over the *distinct* permutations of its indices, which is
exact whether or not the tensors are symmetric.

The kernels are plain ``@njit`` functions on arrays so that other compiled
loops (time integration, estimators) can call them directly.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import permutations

import numpy as np
from numba import njit


def monomial_indices2(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)``, ``i <= j``, in lexicographic order; each shape (n(n+1)/2,)."""
    i, j = np.triu_indices(n)
    return i.astype(np.int64), j.astype(np.int64)


def monomial_indices3(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index triples ``(i, j, k)``, ``i <= j <= k``, lexicographic; each shape (C(n+2,3),)."""
    g = np.indices((n, n, n)).reshape(3, -1)
    keep = (g[0] <= g[1]) & (g[1] <= g[2])
    return tuple(g[a, keep].astype(np.int64) for a in range(3))


def _sum_distinct_perms(T: np.ndarray, idx: tuple[np.ndarray, ...]) -> np.ndarray:
    """Sum ``T[:, perm(idx)]`` over the distinct permutations of each index tuple.

    Parameters
    ----------
    T : ndarray, shape (n, n, ..., n)
        Tensor with ``1 + len(idx)`` axes; axis 0 is the output index r.
    idx : tuple of ndarray of int, each shape (n_mono,)
        Sorted index tuples of the monomials.

    Returns
    -------
    ndarray, shape (n, n_mono)
    """
    order = len(idx)
    stacked = np.stack(idx, axis=1)  # (n_mono, order)
    out = np.zeros((T.shape[0], stacked.shape[0]))
    for perm in permutations(range(order)):
        cols = stacked[:, perm]
        # a permutation that maps the tuple onto an earlier one is a duplicate
        dup = np.zeros(stacked.shape[0], dtype=bool)
        for prev in permutations(range(order)):
            if prev == perm:
                break
            dup |= np.all(stacked[:, prev] == cols, axis=1)
        vals = T[(slice(None),) + tuple(cols[:, a] for a in range(order))]
        out += np.where(dup[None, :], 0.0, vals)
    return out


@njit(cache=True, fastmath=True)
def cubic_force(q, i2, j2, C2, i3, j3, k3, C3, out):
    """Write ``f2(q) + f3(q)`` into ``out``.

    Parameters
    ----------
    q : ndarray, shape (n,)
        Modal coordinates [m].
    i2, j2 : ndarray of int64, shape (n2,)
        Quadratic monomial index pairs.
    C2 : ndarray, shape (n, n2), C-contiguous
        Quadratic monomial coefficients [N/m^2].
    i3, j3, k3 : ndarray of int64, shape (n3,)
        Cubic monomial index triples.
    C3 : ndarray, shape (n, n3), C-contiguous
        Cubic monomial coefficients [N/m^3].
    out : ndarray, shape (n,)
        Output force [N] (overwritten).
    """
    n = q.shape[0]
    n2 = i2.shape[0]
    n3 = i3.shape[0]
    m2 = np.empty(n2)
    for p in range(n2):
        m2[p] = q[i2[p]] * q[j2[p]]
    m3 = np.empty(n3)
    for p in range(n3):
        m3[p] = q[i3[p]] * q[j3[p]] * q[k3[p]]
    for r in range(n):
        acc = 0.0
        for p in range(n2):
            acc += C2[r, p] * m2[p]
        acc3 = 0.0
        for p in range(n3):
            acc3 += C3[r, p] * m3[p]
        out[r] = acc + acc3


@njit(cache=True, fastmath=True)
def _cubic_jac_parts(q, i2, j2, C2, i3, j3, k3, C3, J2, J3):
    """Write the exact Jacobians d f2/dq into ``J2`` and d f3/dq into ``J3`` (each (n, n))."""
    n = q.shape[0]
    J2[:, :] = 0.0
    J3[:, :] = 0.0
    for p in range(i2.shape[0]):
        a = i2[p]
        b = j2[p]
        qa = q[a]
        qb = q[b]
        for r in range(n):
            c = C2[r, p]
            J2[r, a] += c * qb
            J2[r, b] += c * qa
    for p in range(i3.shape[0]):
        a = i3[p]
        b = j3[p]
        d = k3[p]
        qbd = q[b] * q[d]
        qad = q[a] * q[d]
        qab = q[a] * q[b]
        for r in range(n):
            c = C3[r, p]
            J3[r, a] += c * qbd
            J3[r, b] += c * qad
            J3[r, d] += c * qab


@njit(cache=True, fastmath=True)
def cubic_jacobian(q, i2, j2, C2, i3, j3, k3, C3, out):
    """Write the exact Jacobian ``d(f2 + f3)/dq`` into ``out``.

    Parameters
    ----------
    q, i2, j2, C2, i3, j3, k3, C3
        As in :func:`cubic_force`.
    out : ndarray, shape (n, n)
        ``out[r, s] = d(f2_r + f3_r)/dq_s`` [N/m] (overwritten).
    """
    n = q.shape[0]
    J3 = np.empty((n, n))
    _cubic_jac_parts(q, i2, j2, C2, i3, j3, k3, C3, out, J3)
    for r in range(n):
        for s in range(n):
            out[r, s] += J3[r, s]


@njit(cache=True, fastmath=True)
def secant_matrix(q, Kq, i2, j2, C2, i3, j3, k3, C3, out):
    """Write the paper's secant matrix ``S(q)``, with ``S(q) q = f2(q) + f3(q)``, into ``out``.

    ``S[r, s] = sum_t Kq[r,s,t] q_t + sum_tu Kqq[r,s,t,u] q_t q_u`` (the
    ``[K_q] + [K_qq]`` of paper eq. 18/22, i.e. ``Delta A_q`` before ``-M^-1``).
    The quadratic part is contracted from the stored tensor ``Kq`` (its index
    order matters when Kq is not symmetric); the cubic part is ``(1/3) d f3/dq``
    from the monomials, which equals the contraction of the symmetrised Kqq
    (identical to Kqq when Kqq is symmetric in s, t, u, as the ROM requires).

    Parameters
    ----------
    q : ndarray, shape (n,)
        Modal coordinates [m].
    Kq : ndarray, shape (n, n, n)
        Quadratic modal stiffness tensor [N/m^2].
    i2, j2, C2, i3, j3, k3, C3
        Monomial data as in :func:`cubic_force`.
    out : ndarray, shape (n, n)
        Secant matrix [N/m] (overwritten).
    """
    n = q.shape[0]
    J2 = np.empty((n, n))
    J3 = np.empty((n, n))
    _cubic_jac_parts(q, i2, j2, C2, i3, j3, k3, C3, J2, J3)
    for r in range(n):
        for s in range(n):
            acc = 0.0
            for t in range(n):
                acc += Kq[r, s, t] * q[t]
            out[r, s] = acc + J3[r, s] / 3.0


@dataclass(frozen=True)
class CubicForce:
    """Distinct-monomial representation of ``f2(q) + f3(q)``.

    Attributes
    ----------
    i2, j2 : ndarray of int64, shape (n2,)
        Quadratic monomial index pairs, ``i2 <= j2``; n2 = n(n+1)/2.
    C2 : ndarray, shape (n, n2)
        ``f2 = C2 @ (q[i2] * q[j2])`` [N/m^2].
    i3, j3, k3 : ndarray of int64, shape (n3,)
        Cubic monomial index triples, ``i3 <= j3 <= k3``; n3 = C(n+2, 3).
    C3 : ndarray, shape (n, n3)
        ``f3 = C3 @ (q[i3] * q[j3] * q[k3])`` [N/m^3].
    Kq : ndarray, shape (n, n, n)
        The quadratic tensor as given (kept for the secant matrix) [N/m^2].
    """

    i2: np.ndarray
    j2: np.ndarray
    C2: np.ndarray
    i3: np.ndarray
    j3: np.ndarray
    k3: np.ndarray
    C3: np.ndarray
    Kq: np.ndarray

    @classmethod
    def from_tensors(cls, Kq: np.ndarray, Kqq: np.ndarray) -> "CubicForce":
        """Build from ``Kq`` shape (n, n, n) [N/m^2] and ``Kqq`` shape (n, n, n, n) [N/m^3]."""
        Kq = np.ascontiguousarray(Kq, dtype=float)
        Kqq = np.ascontiguousarray(Kqq, dtype=float)
        n = Kq.shape[0]
        if Kq.shape != (n, n, n):
            raise ValueError(f"`Kq` must have shape (n, n, n), got {Kq.shape}.")
        if Kqq.shape != (n, n, n, n):
            raise ValueError(f"`Kqq` must have shape ({n}, {n}, {n}, {n}), got {Kqq.shape}.")
        idx2 = monomial_indices2(n)
        idx3 = monomial_indices3(n)
        C2 = np.ascontiguousarray(_sum_distinct_perms(Kq, idx2))
        C3 = np.ascontiguousarray(_sum_distinct_perms(Kqq, idx3))
        for a in (C2, C3, Kq):
            a.flags.writeable = False
        return cls(idx2[0], idx2[1], C2, idx3[0], idx3[1], idx3[2], C3, Kq)

    @classmethod
    def from_model(cls, model) -> "CubicForce":
        """Build from a :class:`~panelflutter_cli.rom.model.ModalModel`."""
        return cls.from_tensors(model.Kq, model.Kqq)

    @property
    def n(self) -> int:
        """Number of modes."""
        return self.C2.shape[0]

    @property
    def args(self) -> tuple:
        """``(i2, j2, C2, i3, j3, k3, C3)``: the arguments the numba kernels take after q."""
        return (self.i2, self.j2, self.C2, self.i3, self.j3, self.k3, self.C3)

    def scaled(self, A: np.ndarray) -> "CubicForce":
        """Return the force ``A @ (f2 + f3)`` (e.g. ``A = M^-1``); A shape (n, n).

        The secant tensor is scaled too: ``Kq -> einsum('ra,ast->rst', A, Kq)``.
        """
        C2 = np.ascontiguousarray(A @ self.C2)
        C3 = np.ascontiguousarray(A @ self.C3)
        Kq = np.ascontiguousarray(np.einsum("ra,ast->rst", A, self.Kq))
        return CubicForce(self.i2, self.j2, C2, self.i3, self.j3, self.k3, C3, Kq)

    def force(self, q: np.ndarray) -> np.ndarray:
        """``f2(q) + f3(q)``, shape (n,) [N]; q shape (n,) [m]."""
        out = np.empty(self.n)
        cubic_force(np.ascontiguousarray(q, dtype=float), *self.args, out)
        return out

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Exact ``d(f2 + f3)/dq``, shape (n, n) [N/m]."""
        out = np.empty((self.n, self.n))
        cubic_jacobian(np.ascontiguousarray(q, dtype=float), *self.args, out)
        return out

    def secant(self, q: np.ndarray) -> np.ndarray:
        """Secant matrix ``S(q)`` with ``S(q) q = f2 + f3`` (see :func:`secant_matrix`), (n, n) [N/m]."""
        out = np.empty((self.n, self.n))
        secant_matrix(np.ascontiguousarray(q, dtype=float), self.Kq, *self.args, out)
        return out
