"""Global assembly of the MIN3 panel model: DOF maps, sparse matrices, boundary conditions."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import min3
from .laminate import Laminate
from .layup import Layup, uniform_layup
from .mesh import PanelMesh

EDGE_NAMES = ("x0", "xa", "y0", "yb")
BC_KINDS = ("simply-supported", "clamped", "free")


def bending_dofs(tris: np.ndarray) -> np.ndarray:
    """Global bending DOF of each element in local order, (ne, 9); node DOF = 3*node + (w, psi_x, psi_y)."""
    return np.concatenate([3 * tris + c for c in range(3)], axis=1)


def membrane_dofs(tris: np.ndarray) -> np.ndarray:
    """Global membrane DOF of each element in local order, (ne, 6); node DOF = 2*node + (u, v)."""
    return np.concatenate([2 * tris + c for c in range(2)], axis=1)


def assemble(ke: np.ndarray, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> sp.csr_matrix:
    """Sum stacked element matrices ``ke`` (ne, p, q) into a CSR matrix."""
    r = np.broadcast_to(rows[:, :, None], ke.shape).ravel()
    c = np.broadcast_to(cols[:, None, :], ke.shape).ravel()
    return sp.coo_matrix((ke.ravel(), (r, c)), shape=shape).tocsr()


def assemble_vec(fe: np.ndarray, dofs: np.ndarray, n: int) -> np.ndarray:
    """Sum stacked element vectors ``fe`` (ne, p, ...) into a global array (n, ...)."""
    out = np.zeros((n,) + fe.shape[2:])
    np.add.at(out, dofs, fe)
    return out


def normalise_boundary(boundary) -> dict[str, str]:
    """Per-edge boundary kinds from ``'simply-supported'``, ``'clamped'`` or an edge mapping."""
    if isinstance(boundary, str):
        return {e: boundary for e in EDGE_NAMES}
    return {e: str(boundary[e]) for e in EDGE_NAMES}


def constrained_dofs(mesh: PanelMesh, boundary) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks (fixed bending DOF (3 n_nodes,), fixed membrane DOF (2 n_nodes,)).

    Simply supported (immovable): w = u = v = 0 and the rotation paired with the slope
    along the edge is zero (psi_x on x = const edges, psi_y on y = const edges).
    """
    bc = normalise_boundary(boundary)
    fb = np.zeros(3 * mesh.n_nodes, bool)
    fm = np.zeros(2 * mesh.n_nodes, bool)
    for edge, kind in bc.items():
        nodes = mesh.edge_nodes(edge)
        if kind == "free":
            continue
        fb[3 * nodes] = True
        fm[2 * nodes] = True
        fm[2 * nodes + 1] = True
        along = 1 if edge in ("x0", "xa") else 2   # psi_x pairs with w_,y (slope along x = const)
        fb[3 * nodes + along] = True
        if kind == "clamped":
            fb[3 * nodes + 1] = True
            fb[3 * nodes + 2] = True
    return fb, fm


@dataclass(frozen=True)
class FEModel:
    """Assembled linear finite-element matrices of a panel (all DOF, constraints as masks).

    Attributes
    ----------
    mesh : PanelMesh
    layup : Layup
        The laminate of every element (host and patch stacks).
    ed : min3.ElementData
    edof_b, edof_m : (ne, 9), (ne, 6) element DOF maps
    Kb : bending + relaxed shear stiffness (nb, nb) [N/m-ish mixed units]
    Km : membrane stiffness (nm, nm) [N/m]
    Kbm : coupling (nb, nm)
    Mb : bending mass (nb, nb) [kg]
    Ax, Ay, G : piston-theory integrals int N^T N_,x, int N^T N_,y, int N^T N, (nb, nb)
    Fb, Fm : nodal force per unit voltage of each patch, (nb, n_patch), (nm, n_patch) [N/V]
    fixed_b, fixed_m : boolean constraint masks
    phi2 : (ne,) shear relaxation factors
    """

    mesh: PanelMesh
    layup: Layup
    ed: min3.ElementData
    edof_b: np.ndarray
    edof_m: np.ndarray
    Kb: sp.csr_matrix
    Km: sp.csr_matrix
    Kbm: sp.csr_matrix
    Mb: sp.csr_matrix
    Ax: sp.csr_matrix
    Ay: sp.csr_matrix
    G: sp.csr_matrix
    Fb: np.ndarray
    Fm: np.ndarray
    fixed_b: np.ndarray
    fixed_m: np.ndarray
    phi2: np.ndarray

    @property
    def lam(self) -> Laminate:
        """The one laminate of a uniform panel (ValueError when the cells have different stacks)."""
        if not self.layup.uniform:
            raise ValueError("FEModel.lam: the panel has more than one stack; use FEModel.layup")
        return self.layup.stacks[int(self.layup.elem_stack[0])]

    @property
    def free_b(self) -> np.ndarray:
        return np.flatnonzero(~self.fixed_b)

    @property
    def free_m(self) -> np.ndarray:
        return np.flatnonzero(~self.fixed_m)


def _by_stack(layup: Layup, ed: min3.ElementData, kernel) -> np.ndarray:
    """``kernel(ed_k, lam_k, idx_k)`` of every stack k on its own elements, stacked to (ne, ...).

    A stack that holds every element gets ``ed`` itself (the one-laminate computation, bit for bit).
    """
    groups = layup.groups()
    ne = ed.area.size
    if len(groups) == 1 and groups[0][1].size == ne:
        return kernel(ed, groups[0][0], groups[0][1])
    out = None
    for lam, idx in groups:
        part = kernel(ed.take(idx), lam, idx)
        if out is None:
            out = np.zeros((ne,) + part.shape[1:])
        out[idx] = part
    return out


def assemble_model(mesh: PanelMesh, lam: Laminate | Layup, boundary, patches: list[np.ndarray] = (),
                   c_b: float = min3.C_B) -> FEModel:
    """Assemble every linear matrix of the panel.

    Parameters
    ----------
    mesh : PanelMesh
    lam : Laminate or Layup
        One laminate for every element, or the laminate of each element
        (:func:`panelflutter_cli.fe.layup.patch_layup`). Each element's mass, stiffness and
        piezoelectric force come from its own stack.
    boundary : str or mapping
        Edge conditions (:func:`normalise_boundary`).
    patches : list of int arrays
        Cells covered by each piezoelectric patch (one voltage DOF per patch).
    c_b : float
        Shear relaxation constant (:func:`panelflutter_cli.fe.min3.shear_relaxation`).
    """
    layup = lam if isinstance(lam, Layup) else uniform_layup(lam, mesh.n_elem)
    xy = mesh.nodes[mesh.tris]
    ed = min3.element_data(xy)
    eb, em = bending_dofs(mesh.tris), membrane_dofs(mesh.tris)
    nb, nm = 3 * mesh.n_nodes, 2 * mesh.n_nodes
    phi2 = _by_stack(layup, ed, lambda e, s, i: min3.shear_relaxation(e, s.As, s.D, c_b))
    kb = _by_stack(layup, ed, lambda e, s, i: min3.bending_stiffness(e, s.D)
                   + min3.shear_stiffness(e, s.As, phi2[i]))
    Kb = assemble(kb, eb, eb, (nb, nb))
    Km = assemble(_by_stack(layup, ed, lambda e, s, i: min3.membrane_stiffness(e, s.A)), em, em, (nm, nm))
    Kbm = assemble(_by_stack(layup, ed, lambda e, s, i: min3.coupling_stiffness(e, s.B)), eb, em, (nb, nm))
    Mb = assemble(_by_stack(layup, ed, lambda e, s, i: min3.mass(e, s.I0, s.I2)), eb, eb, (nb, nb))
    ax, ay, g = min3.aero_matrices(ed)
    Ax, Ay, G = (assemble(m, eb, eb, (nb, nb)) for m in (ax, ay, g))
    f_e = _by_stack(layup, ed, lambda e, s, i: np.concatenate(min3.piezo_forces(e, s.n_phi, s.m_phi), axis=1))
    fb_e, fm_e = f_e[:, :9], f_e[:, 9:]
    Fb = np.zeros((nb, len(patches))); Fm = np.zeros((nm, len(patches)))
    for p, cells in enumerate(patches):
        sel = np.isin(mesh.cell, np.asarray(cells))
        np.add.at(Fb[:, p], eb[sel], fb_e[sel])
        np.add.at(Fm[:, p], em[sel], fm_e[sel])
    fixed_b, fixed_m = constrained_dofs(mesh, boundary)
    return FEModel(mesh=mesh, layup=layup, ed=ed, edof_b=eb, edof_m=em, Kb=Kb, Km=Km, Kbm=Kbm, Mb=Mb,
                   Ax=Ax, Ay=Ay, G=G, Fb=Fb, Fm=Fm, fixed_b=fixed_b, fixed_m=fixed_m, phi2=phi2)
