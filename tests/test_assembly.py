"""Global assembly: constraint masks, matrix symmetry, piston-theory identities, condensation."""
import numpy as np
import pytest
import scipy.sparse as sp

from panelflutter_cli.fe import condense
from panelflutter_cli.fe.assembly import assemble_model, constrained_dofs
from panelflutter_cli.fe.laminate import Ply, isotropic_Q, laminate, orthotropic_Q
from panelflutter_cli.fe.mesh import rect_mesh

A_, B_ = 0.381, 0.305


def _iso():
    Q, Qs = isotropic_Q(72.4e9, 0.3)
    return laminate([Ply(Q=Q, Qs=Qs, rho=2700.0, thickness=1.27e-3)])


def _unsym():
    Q, Qs = orthotropic_Q(155.1e9, 8.1e9, 4.6e9, 4.6e9, 3.0e9, 0.22)
    return laminate([Ply(Q=Q, Qs=Qs, rho=1550.0, thickness=0.15e-3, angle_deg=t) for t in (0, 45, -45, 90)])


@pytest.fixture(scope="module", params=["iso", "unsym"])
def fe(request):
    lam = _iso() if request.param == "iso" else _unsym()
    return assemble_model(rect_mesh(A_, B_, 6, 4), lam, "simply-supported")


@pytest.mark.parametrize("boundary", ["simply-supported", "clamped"])
def test_constraint_masks(boundary):
    mesh = rect_mesh(A_, B_, 6, 4)
    fb, fm = constrained_dofs(mesh, boundary)
    edge = np.zeros(mesh.n_nodes, bool)
    for e in ("x0", "xa", "y0", "yb"):
        edge[mesh.edge_nodes(e)] = True
    assert np.array_equal(fb[0::3], edge)                              # w = 0 on all edges
    assert np.array_equal(fm[0::2], edge) and np.array_equal(fm[1::2], edge)  # immovable
    x0 = np.isin(np.arange(mesh.n_nodes), np.r_[mesh.edge_nodes("x0"), mesh.edge_nodes("xa")])
    y0 = np.isin(np.arange(mesh.n_nodes), np.r_[mesh.edge_nodes("y0"), mesh.edge_nodes("yb")])
    if boundary == "clamped":
        assert np.array_equal(fb[1::3], edge) and np.array_equal(fb[2::3], edge)
    else:  # simple support: psi_x = 0 on x = const, psi_y = 0 on y = const, the other rotation free
        assert np.array_equal(fb[1::3], x0)
        assert np.array_equal(fb[2::3], y0)
    assert fb.sum() == (3 if boundary == "clamped" else 1) * edge.sum() + (0 if boundary == "clamped" else x0.sum() + y0.sum())


def _asym(M):
    M = M.toarray() if sp.issparse(M) else M
    return np.abs(M - M.T).max() / np.abs(M).max()


def test_matrices_symmetric(fe):
    for name in ("Kb", "Km", "Mb", "G"):
        assert _asym(getattr(fe, name)) <= 1e-13, name


def test_mass_and_area_totals(fe):
    """w = 1 everywhere: 1^T Mb_ww 1 = I0 a b, 1^T G_ww 1 = a b; Ax, Ay of a constant vanish."""
    nb = fe.Kb.shape[0]
    one = np.zeros(nb); one[0::3] = 1.0
    ab = A_ * B_
    assert one @ fe.Mb @ one == pytest.approx(fe.lam.I0 * ab, rel=1e-13)
    assert one @ fe.G @ one == pytest.approx(ab, rel=1e-13)
    assert np.abs(fe.Ax @ one).max() <= 1e-13 * np.abs(fe.Ax).max()
    # w = x: int w w_,x = int x = a^2 b / 2 ; psi_y = -1 keeps the bubble at zero
    wx = np.zeros(nb); wx[0::3] = fe.mesh.nodes[:, 0]; wx[2::3] = -1.0
    assert wx @ fe.Ax @ wx == pytest.approx(A_**2 * B_ / 2, rel=1e-13)
    wy = np.zeros(nb); wy[0::3] = fe.mesh.nodes[:, 1]; wy[1::3] = -1.0
    assert wy @ fe.Ay @ wy == pytest.approx(A_ * B_**2 / 2, rel=1e-13)


def test_piston_matrices_antisymmetric_on_free_dofs(fe):
    """w = 0 on the boundary (the edge bubble vanishes with the constrained tangential rotation), so
    int N_i N_j,x + N_j N_i,x = boundary term = 0: Ax, Ay antisymmetric on the free DOF."""
    f = fe.free_b
    for M in (fe.Ax, fe.Ay):
        Mf = M[f][:, f].toarray()
        assert np.abs(Mf + Mf.T).max() <= 1e-12 * np.abs(Mf).max()
    Mall = fe.Ax.toarray()  # all DOF: a nonzero boundary term remains
    assert np.abs(Mall + Mall.T).max() > 1e-3 * np.abs(Mall).max()


def test_condensed_stiffness(fe):
    ins = condense.inplane_solver(fe)
    KL = condense.condensed_stiffness(fe, ins)
    f = fe.free_b
    Kbb = fe.Kb[f][:, f].toarray()
    ev = np.linalg.eigvalsh(KL)
    assert ev.min() > 0
    diff = np.abs(KL - Kbb).max() / np.abs(Kbb).max()
    if np.linalg.norm(fe.lam.B) == 0.0:
        assert diff <= 1e-14                  # B = 0: nothing to condense
    else:
        assert diff > 1e-6                    # coupling softens K_b ...
        assert np.all(np.linalg.eigvalsh(Kbb - KL) > -1e-10 * ev.max())  # ... never stiffens it
    # the exact Schur complement, densely
    m = fe.free_m
    Kbm = fe.Kbm[f][:, m].toarray()
    ref = Kbb - Kbm @ np.linalg.solve(fe.Km[m][:, m].toarray(), Kbm.T)
    assert np.abs(KL - ref).max() <= 1e-10 * np.abs(Kbb).max()
