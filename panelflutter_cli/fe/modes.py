"""Linear vibration modes of the condensed panel: solve, normalise, label (m, n), select."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .mesh import PanelMesh


@dataclass(frozen=True)
class Modes:
    """Vibration modes.

    Attributes
    ----------
    omega : (k,) natural frequencies [rad/s], ascending
    Phi : (nb, k) shapes on every bending DOF, scaled to max nodal |w| = 1
    mn : (k, 2) half-wave numbers
    """

    omega: np.ndarray
    Phi: np.ndarray
    mn: np.ndarray


def sine_basis(mesh: PanelMesh, mmax: int, nmax: int) -> tuple[np.ndarray, np.ndarray]:
    """sin(m pi x/a) sin(n pi y/b) at the nodes, (n_nodes, mmax*nmax), and the (m, n) labels."""
    x, y = mesh.nodes[:, 0] / mesh.a, mesh.nodes[:, 1] / mesh.b
    labels = np.array([(m, n) for n in range(1, nmax + 1) for m in range(1, mmax + 1)])
    S = np.sin(np.pi * np.outer(x, labels[:, 0])) * np.sin(np.pi * np.outer(y, labels[:, 1]))
    return S, labels


def solve_modes(K: np.ndarray, M: np.ndarray, free_b: np.ndarray, nb: int, mesh: PanelMesh,
                n_solve: int, degeneracy_rtol: float = 1e-6) -> Modes:
    """Lowest ``n_solve`` modes of ``K phi = omega^2 M phi`` on the free bending DOF.

    Degenerate groups (square panels) are rotated, within the group and M-orthogonally,
    onto the sine modes they resemble so that labels and selections are reproducible.
    """
    n_solve = min(n_solve, K.shape[0])
    lam, V = sla.eigh(K, M, subset_by_index=[0, n_solve - 1])
    S, labels = sine_basis(mesh, min(16, mesh.nx), min(16, mesh.ny))
    Sn = S / np.linalg.norm(S, axis=0)
    wdofs = 3 * np.arange(mesh.n_nodes)
    loc = {d: i for i, d in enumerate(free_b)}
    widx = np.array([loc.get(d, -1) for d in wdofs])
    def wnodes(vv):
        out = np.zeros((mesh.n_nodes,) + vv.shape[1:])
        ok = widx >= 0
        out[ok] = vv[widx[ok]]
        return out
    # rotate degenerate groups
    i = 0
    while i < n_solve:
        j = i + 1
        while j < n_solve and abs(lam[j] - lam[i]) <= degeneracy_rtol * abs(lam[i]):
            j += 1
        if j - i > 1:
            C = Sn.T @ wnodes(V[:, i:j])                    # (nbasis, k)
            best = np.argsort(-np.linalg.norm(C, axis=1))[: j - i]
            U, _, Vt = np.linalg.svd(C[np.sort(best)])
            V[:, i:j] = V[:, i:j] @ (U @ Vt).T
        i = j
    W = wnodes(V)
    C = Sn.T @ W
    mn = labels[np.argmax(np.abs(C), axis=0)]
    scale = W[np.argmax(np.abs(W), axis=0), np.arange(n_solve)]
    Phi = np.zeros((nb, n_solve))
    Phi[free_b] = V / scale
    return Modes(omega=np.sqrt(np.maximum(lam, 0.0)), Phi=Phi, mn=mn)


def select_modes(modes: Modes, count: int | None, mn_max: tuple[int, int] | None) -> np.ndarray:
    """Indices of the retained modes: the lowest mode of each label (m, n) with m <= M, n <= N
    (if given), then the lowest ``count``."""
    idx = np.arange(modes.omega.size)
    if mn_max is not None:
        idx = idx[(modes.mn[:, 0] <= mn_max[0]) & (modes.mn[:, 1] <= mn_max[1])]
        # one mode per label, the lowest: high shear/rotation modes can alias onto a low label
        _, first = np.unique(modes.mn[idx], axis=0, return_index=True)
        idx = idx[np.sort(first)]
    if count is not None:
        idx = idx[:count]
    return idx
