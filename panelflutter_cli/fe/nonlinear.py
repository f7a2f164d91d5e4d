"""Von Karman nonlinear internal force of the condensed FE model and its exact modal tensors.

The condensed bending force is an exact cubic polynomial of the bending DOF:
with the in-plane DOF solved from K_m W_m = -(K_mb W_b + int Bm^T A e_theta),
``f_b(W) = K_L W + f2(W) + f3(W)``. Two independent routes are implemented:
:func:`internal_force` evaluates it directly at the quadrature points (the FE reference), and
:func:`modal_tensors` builds Kq and Kqq in closed form from mode-pair strain fields.
"""
from __future__ import annotations

import numpy as np

from . import min3
from .assembly import FEModel, assemble_vec
from .condense import InplaneSolver
from .layup import einsum_resultant as es


def internal_force(fe: FEModel, ins: InplaneSolver, Wb: np.ndarray) -> np.ndarray:
    """Condensed nonlinear bending internal force, in-plane DOF solved exactly.

    Parameters
    ----------
    Wb : ndarray, shape (nb,) or (nb, nbatch)
        Bending DOF (constrained entries must be zero) [m, rad].

    Returns
    -------
    ndarray, same shape as Wb
        Internal force on every bending DOF [N, N m].
    """
    ed = fe.ed
    A, B, D = (fe.layup.per_element(k) for k in ("A", "B", "D"))
    we = Wb[fe.edof_b]                                      # (ne, 9, ...)
    th = min3.slopes(ed, we)                                # (ne, nq, 2, ...)
    eth = 0.5 * min3.slope_strain(th, th)                   # (ne, nq, 3, ...)
    kap = np.einsum("eai,ei...->ea...", ed.Bk, we)          # (ne, 3, ...)
    # membrane equilibrium: K_m W_m = -(int Bm^T (A e_theta + B kappa))
    rhs_e = es("eai,ab,eb...->ei...", ed.Bm, A, ed.integrate(eth)) \
        + es("eai,ab,eb...->ei...", ed.Bm, B, kap) * _area(ed, kap)
    Wm = ins.solve(-assemble_vec(rhs_e, fe.edof_m, fe.Km.shape[0]))
    em = np.einsum("eai,ei...->ea...", ed.Bm, Wm[fe.edof_m])  # (ne, 3, ...)
    e0 = em[:, None] + eth                                  # (ne, nq, 3, ...)
    N = es("ab,eqb...->eqa...", A, e0) + es("ab,eb...->ea...", B, kap)[:, None]
    M = es("ab,eqb...->eqa...", B, e0) + es("ab,eb...->ea...", D, kap)[:, None]
    tx, ty = th[:, :, 0], th[:, :, 1]
    Nx, Ny, Nxy = N[:, :, 0], N[:, :, 1], N[:, :, 2]
    fx = tx * Nx + ty * Nxy                                 # Theta^T N
    fy = ty * Ny + tx * Nxy
    fq = (np.einsum("eai,eqa...->eqi...", ed.Bk, M)
          + np.einsum("eqi,eq...->eqi...", ed.Nwx, fx) + np.einsum("eqi,eq...->eqi...", ed.Nwy, fy))
    fe_b = ed.integrate(fq)
    nb = fe.Kb.shape[0]
    f = assemble_vec(fe_b, fe.edof_b, nb)
    f += _shear_force(fe, Wb)
    return f


def _area(ed, like):
    return ed.area.reshape((-1,) + (1,) * (like.ndim - 1))


def _shear_force(fe: FEModel, Wb: np.ndarray) -> np.ndarray:
    """Transverse shear force phi^2 int Bg^T As Bg W (linear)."""
    ks = min3.shear_stiffness(fe.ed, fe.layup.per_element("As"), fe.phi2)
    fe_s = np.einsum("eij,ej...->ei...", ks, Wb[fe.edof_b])
    return assemble_vec(fe_s, fe.edof_b, fe.Kb.shape[0])


def modal_tensors(fe: FEModel, ins: InplaneSolver, Phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact quadratic and cubic modal stiffness of the condensed model.

    Parameters
    ----------
    Phi : ndarray, shape (nb, n)
        Mode shapes on all bending DOF (zeros at constraints).

    Returns
    -------
    Kq : ndarray, shape (n, n, n)
        ``f2_r = sum Kq[r,s,t] q_s q_t``, symmetric in (s, t).
    Kqq : ndarray, shape (n, n, n, n)
        ``f3_r = sum Kqq[r,s,t,u] q_s q_t q_u``, symmetric in (s, t, u).
    """
    ed = fe.ed
    A, B = fe.layup.per_element("A"), fe.layup.per_element("B")
    n = Phi.shape[1]
    ne, nq = ed.Nw.shape[:2]
    pe = Phi[fe.edof_b]                                     # (ne, 9, n)
    th = min3.slopes(ed, pe)                                # (ne, nq, 2, n)
    kap = np.einsum("eai,ein->ean", ed.Bk, pe)              # (ne, 3, n)
    s_idx, t_idx = np.triu_indices(n)
    npair = s_idx.size
    eps = min3.slope_strain(th[..., s_idx], th[..., t_idx])  # (ne, nq, 3, npair): eps_st
    # linear in-plane response of each mode and its resultant N1_t = A e01_t + B kappa_t
    rhs1 = es("eai,ab,ebn->ein", ed.Bm, B, kap) * ed.area[:, None, None]
    Wm1 = ins.solve(-assemble_vec(rhs1, fe.edof_m, fe.Km.shape[0]))
    e01 = np.einsum("eai,ein->ean", ed.Bm, Wm1[fe.edof_m])
    N1 = es("ab,ebn->ean", A, e01) + es("ab,ebn->ean", B, kap)  # (ne, 3, n)
    # quadratic in-plane response to 1/2 eps_st: E2_st = 1/2 eps_st + Bm Wm2_st
    rhs2 = es("eai,ab,ebp->eip", ed.Bm, A, ed.integrate(0.5 * eps))
    Wm2 = ins.solve(-assemble_vec(rhs2, fe.edof_m, fe.Km.shape[0]))
    E2 = 0.5 * eps + np.einsum("eai,eip->eap", ed.Bm, Wm2[fe.edof_m])[:, None]  # (ne, nq, 3, npair)
    wts = (ed.wq[None, :] * ed.area[:, None])               # (ne, nq)
    # pair maps: full (s, t) -> pair index
    P = np.empty((n, n), dtype=np.int64)
    P[s_idx, t_idx] = np.arange(npair); P[t_idx, s_idx] = np.arange(npair)
    # cubic: Kqq[r,s,t,u] = int eps_rs^T A E2_tu
    AE2 = es("ab,eqbp->eqap", A, E2) * wts[:, :, None, None]
    Gp = np.einsum("eqap,eqaz->pz", eps, AE2, optimize=True)        # (npair, npair)
    Kqq = Gp[P][:, :, P]                                    # (n, n, n, n): [r, s, t, u]
    Kqq = _sym3(Kqq)
    # quadratic: Kq[r,s,t] = int kappa_r^T B E2_st + int eps_rs^T N1_t
    BE2 = es("ab,eqbp->eqap", B, E2) * wts[:, :, None, None]
    T1 = np.einsum("ear,eqap->rp", kap, BE2, optimize=True)[:, P]   # (n, n, n)
    epsw = eps * wts[:, :, None, None]
    T2 = np.einsum("eqap,eat->pt", epsw, N1, optimize=True)[P]      # (r, s, t)
    Kq = T1 + T2
    Kq = 0.5 * (Kq + Kq.transpose(0, 2, 1))
    return Kq, Kqq


def _sym3(K: np.ndarray) -> np.ndarray:
    """Symmetrise a (n, n, n, n) tensor over its last three indices."""
    perms = ((1, 2, 3), (1, 3, 2), (2, 1, 3), (2, 3, 1), (3, 1, 2), (3, 2, 1))
    return sum(K.transpose((0,) + p) for p in perms) / 6.0
