"""MIN3 triangle (Tessler & Hughes 1985) with improved transverse shear: vectorised kernels.

Local bending DOF order: ``[w1 w2 w3, psi_x1 psi_x2 psi_x3, psi_y1 psi_y2 psi_y3]``;
membrane DOF order ``[u1 u2 u3, v1 v2 v3]``. Paper conventions: gamma_xz = w_,x + psi_y,
gamma_yz = w_,y + psi_x, kappa = (psi_y,x, psi_x,y, psi_x,x + psi_y,y).
The transverse displacement is anisoparametric (quadratic, with the tangential shear strain constant
along each edge)::

    w = sum L_i w_i + sum_edges(i,j) L_i L_j [(x_j-x_i)(psi_y,j-psi_y,i) + (y_j-y_i)(psi_x,j-psi_x,i)] / 2
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .quadrature import dunavant4

EDGES = ((0, 1), (1, 2), (2, 0))
#: constant of the shear relaxation factor phi^2 = 1 / (1 + alpha / C_B)
C_B = 4.0


@dataclass(frozen=True)
class ElementData:
    """Shape-function data of every element at every quadrature point.

    Shapes: ne elements, nq quadrature points.

    Attributes
    ----------
    area : (ne,) element areas [m^2]
    wq : (nq,) quadrature weights (sum 1)
    Nw, Nwx, Nwy : (ne, nq, 9) transverse displacement row and its x, y derivatives
    L : (nq, 3) area coordinates of the points
    Bk : (ne, 3, 9) curvature matrix (constant)
    Bg : (ne, nq, 2, 9) transverse shear strain matrix, rows (yz, xz)
    Bm : (ne, 3, 6) membrane strain matrix (constant)
    """

    area: np.ndarray
    wq: np.ndarray
    L: np.ndarray
    Nw: np.ndarray
    Nwx: np.ndarray
    Nwy: np.ndarray
    Bk: np.ndarray
    Bg: np.ndarray
    Bm: np.ndarray

    def take(self, idx: np.ndarray) -> "ElementData":
        """The data of the elements ``idx`` (int array, shape (k,)) only."""
        return ElementData(area=self.area[idx], wq=self.wq, L=self.L, Nw=self.Nw[idx], Nwx=self.Nwx[idx],
                           Nwy=self.Nwy[idx], Bk=self.Bk[idx], Bg=self.Bg[idx], Bm=self.Bm[idx])

    def integrate(self, f: np.ndarray) -> np.ndarray:
        """Integrate ``f`` shaped (ne, nq, ...) over each element -> (ne, ...)."""
        return np.einsum("q,eq...->e...", self.wq, f) * self.area.reshape((-1,) + (1,) * (f.ndim - 2))


def element_data(xy: np.ndarray) -> ElementData:
    """Compute shape data for triangles with vertex coordinates ``xy`` (ne, 3, 2) [m]."""
    x, y = xy[..., 0], xy[..., 1]
    ne = xy.shape[0]
    j, k = [1, 2, 0], [2, 0, 1]
    bcoef = y[:, j] - y[:, k]          # (ne, 3): 2A dL_i/dx
    ccoef = x[:, k] - x[:, j]          # 2A dL_i/dy
    area = 0.5 * (bcoef[:, 0] * ccoef[:, 1] - bcoef[:, 1] * ccoef[:, 0])
    Lx = bcoef / (2.0 * area[:, None])
    Ly = ccoef / (2.0 * area[:, None])
    L, wq = dunavant4()
    nq = L.shape[0]
    Nw = np.zeros((ne, nq, 9)); Nwx = np.zeros((ne, nq, 9)); Nwy = np.zeros((ne, nq, 9))
    Nw[:, :, 0:3] = L[None]
    Nwx[:, :, 0:3] = Lx[:, None, :]
    Nwy[:, :, 0:3] = Ly[:, None, :]
    for (p, r) in EDGES:
        bub = L[:, p] * L[:, r]                                         # (nq,)
        bx = Lx[:, p, None] * L[None, :, r] + L[None, :, p] * Lx[:, r, None]  # (ne, nq)
        by = Ly[:, p, None] * L[None, :, r] + L[None, :, p] * Ly[:, r, None]
        dx = (x[:, r] - x[:, p]) / 2.0                                    # (ne,)
        dy = (y[:, r] - y[:, p]) / 2.0
        for (col, coef) in ((6 + r, dx), (6 + p, -dx), (3 + r, dy), (3 + p, -dy)):
            Nw[:, :, col] += coef[:, None] * bub[None, :]
            Nwx[:, :, col] += coef[:, None] * bx
            Nwy[:, :, col] += coef[:, None] * by
    Bk = np.zeros((ne, 3, 9))
    Bk[:, 0, 6:9] = Lx
    Bk[:, 1, 3:6] = Ly
    Bk[:, 2, 3:6] = Lx
    Bk[:, 2, 6:9] = Ly
    Bg = np.zeros((ne, nq, 2, 9))
    Bg[:, :, 0, :] = Nwy
    Bg[:, :, 0, 3:6] += L[None]
    Bg[:, :, 1, :] = Nwx
    Bg[:, :, 1, 6:9] += L[None]
    Bm = np.zeros((ne, 3, 6))
    Bm[:, 0, 0:3] = Lx
    Bm[:, 1, 3:6] = Ly
    Bm[:, 2, 0:3] = Ly
    Bm[:, 2, 3:6] = Lx
    return ElementData(area=area, wq=wq, L=L, Nw=Nw, Nwx=Nwx, Nwy=Nwy, Bk=Bk, Bg=Bg, Bm=Bm)


def shear_relaxation(ed: ElementData, As: np.ndarray, D: np.ndarray, c_b: float = C_B) -> np.ndarray:
    """Shear relaxation factor phi^2 (ne,) = 1 / (1 + alpha / c_b).

    alpha is the ratio of the element's transverse shear stiffness to its bending
    stiffness, ``alpha = mean(As_11, As_22) * area / mean(D_11, D_22)``: thin elements
    (alpha >> 1) get their shear penalty relaxed towards the bending scale.
    """
    alpha = 0.5 * (As[0, 0] + As[1, 1]) * ed.area / (0.5 * (D[0, 0] + D[1, 1]))
    return 1.0 / (1.0 + alpha / c_b)


def bending_stiffness(ed: ElementData, D: np.ndarray) -> np.ndarray:
    """Curvature stiffness int Bk^T D Bk, shape (ne, 9, 9) [N m]."""
    return np.einsum("eai,ab,ebj->eij", ed.Bk, D, ed.Bk) * ed.area[:, None, None]


def shear_stiffness(ed: ElementData, As: np.ndarray, phi2: np.ndarray) -> np.ndarray:
    """Relaxed transverse shear stiffness int phi^2 Bg^T As Bg, shape (ne, 9, 9).

    ``As`` is one laminate's (2, 2) [N/m] or one per element, (ne, 2, 2).
    """
    sub = "eqai,ab,eqbj->eqij" if As.ndim == 2 else "eqai,eab,eqbj->eqij"
    k = ed.integrate(np.einsum(sub, ed.Bg, As, ed.Bg))
    return k * phi2[:, None, None]


def membrane_stiffness(ed: ElementData, A: np.ndarray) -> np.ndarray:
    """int Bm^T A Bm, shape (ne, 6, 6) [N/m]."""
    return np.einsum("eai,ab,ebj->eij", ed.Bm, A, ed.Bm) * ed.area[:, None, None]


def coupling_stiffness(ed: ElementData, B: np.ndarray) -> np.ndarray:
    """Bending-membrane coupling K_bm = int Bk^T B Bm, shape (ne, 9, 6) [N]."""
    return np.einsum("eai,ab,ebj->eij", ed.Bk, B, ed.Bm) * ed.area[:, None, None]


def mass(ed: ElementData, I0: float, I2: float) -> np.ndarray:
    """Consistent bending mass: I0 int Nw^T Nw + I2 int (psi_x^2 + psi_y^2), (ne, 9, 9) [kg]."""
    m = I0 * ed.integrate(np.einsum("eqi,eqj->eqij", ed.Nw, ed.Nw))
    LL = np.einsum("q,qi,qj->ij", ed.wq, ed.L, ed.L)  # int L_i L_j / area
    rot = I2 * LL[None] * ed.area[:, None, None]
    m[:, 3:6, 3:6] += rot
    m[:, 6:9, 6:9] += rot
    return m


def aero_matrices(ed: ElementData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Piston-theory element integrals int Nw^T Nw_,x ; int Nw^T Nw_,y ; int Nw^T Nw, each (ne, 9, 9)."""
    ax = ed.integrate(np.einsum("eqi,eqj->eqij", ed.Nw, ed.Nwx))
    ay = ed.integrate(np.einsum("eqi,eqj->eqij", ed.Nw, ed.Nwy))
    g = ed.integrate(np.einsum("eqi,eqj->eqij", ed.Nw, ed.Nw))
    return ax, ay, g


def piezo_forces(ed: ElementData, n_phi: np.ndarray, m_phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodal forces per unit patch voltage: bending int Bk^T m_phi (ne, 9), membrane int Bm^T n_phi (ne, 6)."""
    fb = np.einsum("eai,a->ei", ed.Bk, m_phi) * ed.area[:, None]
    fm = np.einsum("eai,a->ei", ed.Bm, n_phi) * ed.area[:, None]
    return fb, fm


def slopes(ed: ElementData, wb_e: np.ndarray) -> np.ndarray:
    """Von Karman slopes theta = (w_,x, w_,y) at the quadrature points.

    Parameters
    ----------
    wb_e : ndarray, shape (ne, 9, ...)
        Element bending DOF (trailing axes are batch axes).

    Returns
    -------
    ndarray, shape (ne, nq, 2, ...)
    """
    tx = np.einsum("eqi,ei...->eq...", ed.Nwx, wb_e)
    ty = np.einsum("eqi,ei...->eq...", ed.Nwy, wb_e)
    return np.stack([tx, ty], axis=2)


def slope_strain(ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """Symmetric bilinear von Karman strain of two slope fields, (.., 2, ..) -> (.., 3, ..).

    ``slope_strain(t, t) / 2`` is the membrane strain 1/2 [theta]{theta}.
    """
    ax, ay = ta[:, :, 0], ta[:, :, 1]
    bx, by = tb[:, :, 0], tb[:, :, 1]
    return np.stack([ax * bx, ay * by, ax * by + ay * bx], axis=2)
