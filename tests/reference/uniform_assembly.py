"""The one-laminate assembly of the MIN3 matrices as it was before per-cell stacks (for bit-for-bit checks)."""
from __future__ import annotations

import numpy as np

from panelflutter_cli.fe import min3
from panelflutter_cli.fe.assembly import assemble, bending_dofs, membrane_dofs


def uniform_matrices(mesh, lam, patches, c_b: float = min3.C_B) -> dict:
    """``Kb, Km, Kbm, Mb`` (sparse), ``Fb, Fm`` (dense (n, n_patch)) and ``phi2`` (ne,) of one laminate."""
    ed = min3.element_data(mesh.nodes[mesh.tris])
    eb, em = bending_dofs(mesh.tris), membrane_dofs(mesh.tris)
    nb, nm = 3 * mesh.n_nodes, 2 * mesh.n_nodes
    phi2 = min3.shear_relaxation(ed, lam.As, lam.D, c_b)
    kb = min3.bending_stiffness(ed, lam.D) + min3.shear_stiffness(ed, lam.As, phi2)
    out = {"Kb": assemble(kb, eb, eb, (nb, nb)),
           "Km": assemble(min3.membrane_stiffness(ed, lam.A), em, em, (nm, nm)),
           "Kbm": assemble(min3.coupling_stiffness(ed, lam.B), eb, em, (nb, nm)),
           "Mb": assemble(min3.mass(ed, lam.I0, lam.I2), eb, eb, (nb, nb)), "phi2": phi2}
    fb_e, fm_e = min3.piezo_forces(ed, lam.n_phi, lam.m_phi)
    Fb = np.zeros((nb, len(patches))); Fm = np.zeros((nm, len(patches)))
    for p, cells in enumerate(patches):
        sel = np.isin(mesh.cell, np.asarray(cells))
        np.add.at(Fb[:, p], eb[sel], fb_e[sel])
        np.add.at(Fm[:, p], em[sel], fm_e[sel])
    out.update(Fb=Fb, Fm=Fm)
    return out
