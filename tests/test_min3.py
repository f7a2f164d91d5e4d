"""MIN3 element kernels: exact quadratic fields, zero shear, rigid modes, mass, patch test."""
import dataclasses

import numpy as np
import pytest

from panelflutter_cli.fe import min3
from panelflutter_cli.fe.assembly import assemble, bending_dofs, membrane_dofs
from panelflutter_cli.fe.laminate import Ply, isotropic_Q, laminate, orthotropic_Q
from panelflutter_cli.fe.mesh import rect_mesh

# three deliberately distorted triangles (CCW), metres
TRIS = np.array([
    [[0.0, 0.0], [0.05, 0.01], [0.02, 0.04]],
    [[0.10, 0.02], [0.13, 0.05], [0.07, 0.06]],
    [[-0.02, 0.03], [0.01, -0.01], [0.03, 0.08]],
])
EXACT = 1e-12  # round-off, relative to the field's scale


def _lam():
    Q, Qs = orthotropic_Q(155.1e9, 8.1e9, 4.6e9, 4.6e9, 3.0e9, 0.22)
    return laminate([Ply(Q=Q, Qs=Qs, rho=1550.0, thickness=0.15e-3, angle_deg=t) for t in (0, 45, -45, 90)])


def _quadratic_field(xy, k1, k2, k3):
    """Zero-shear field w = k1 x^2/2 + k2 y^2/2 + k3 x y, psi_y = -w_,x, psi_x = -w_,y.

    Returns element DOF (ne, 9) and callables for w, w_,x, w_,y; curvature (psi_y,x, psi_x,y,
    psi_x,x + psi_y,y) = (-k1, -k2, -2 k3).
    """
    x, y = xy[..., 0], xy[..., 1]
    w = k1 * x**2 / 2 + k2 * y**2 / 2 + k3 * x * y
    psx = -(k2 * y + k3 * x)
    psy = -(k1 * x + k3 * y)
    dofs = np.concatenate([w, psx, psy], axis=1)
    f = lambda X, Y: k1 * X**2 / 2 + k2 * Y**2 / 2 + k3 * X * Y
    fx = lambda X, Y: k1 * X + k3 * Y
    fy = lambda X, Y: k2 * Y + k3 * X
    return dofs, f, fx, fy, np.array([-k1, -k2, -2 * k3])


def _qpoints(ed, xy):
    return np.einsum("qi,eic->eqc", ed.L, xy)


@pytest.mark.parametrize("k", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.7, -1.3, 0.4)],
                         ids=["x2/2", "y2/2", "xy", "mixed"])
def test_zero_shear_quadratic_reproduced_exactly(k):
    ed = min3.element_data(TRIS)
    dofs, f, fx, fy, kap = _quadratic_field(TRIS, *k)
    P = _qpoints(ed, TRIS)
    X, Y = P[..., 0], P[..., 1]
    scale = 0.1**2  # |w| ~ (element size)^2
    assert np.max(np.abs(np.einsum("eqi,ei->eq", ed.Nw, dofs) - f(X, Y))) <= EXACT * scale
    assert np.max(np.abs(np.einsum("eqi,ei->eq", ed.Nwx, dofs) - fx(X, Y))) <= EXACT * 0.1
    assert np.max(np.abs(np.einsum("eqi,ei->eq", ed.Nwy, dofs) - fy(X, Y))) <= EXACT * 0.1
    gamma = np.einsum("eqai,ei->eqa", ed.Bg, dofs)
    assert np.max(np.abs(gamma)) <= EXACT * 0.1
    curv = np.einsum("eai,ei->ea", ed.Bk, dofs)
    assert np.allclose(curv, kap[None], rtol=0, atol=EXACT)


def test_shear_check_can_fail():
    """A wrong rotation sign (psi_y = +x for w = x^2/2) gives shear of the order of x, not zero."""
    ed = min3.element_data(TRIS)
    dofs, *_ = _quadratic_field(TRIS, 1.0, 0.0, 0.0)
    dofs[:, 6:9] *= -1
    gxz = np.einsum("eqi,ei->eq", ed.Bg[:, :, 1], dofs)
    assert np.max(np.abs(gxz)) > 1e-2  # x ~ 0.1 m here


def _rigid_bending(xy):
    x, y = xy[..., 0], xy[..., 1]
    one, zero = np.ones_like(x), np.zeros_like(x)
    return [np.concatenate([one, zero, zero], 1),        # w = 1
            np.concatenate([x, zero, -one], 1),          # w = x, psi_y = -1
            np.concatenate([y, -one, zero], 1)]          # w = y, psi_x = -1


@pytest.mark.parametrize("c_b", [min3.C_B, 1e9], ids=["relaxed", "unrelaxed"])
def test_bending_shear_stiffness_has_three_rigid_modes(c_b):
    ed = min3.element_data(TRIS)
    lam = _lam()
    ke = min3.bending_stiffness(ed, lam.D) + min3.shear_stiffness(ed, lam.As, min3.shear_relaxation(ed, lam.As, lam.D, c_b))
    for e in range(len(TRIS)):
        ev = np.linalg.eigvalsh(ke[e])
        top = ev.max()
        assert np.sum(np.abs(ev) <= 1e-10 * top) == 3, ev / top
        assert ev[3] > 1e-8 * top            # and no fourth one
        for v in _rigid_bending(TRIS):
            assert np.linalg.norm(ke[e] @ v[e]) <= 1e-12 * top * np.linalg.norm(v[e])


def test_membrane_stiffness_has_three_rigid_modes():
    ed = min3.element_data(TRIS)
    lam = _lam()
    ke = min3.membrane_stiffness(ed, lam.A)
    x, y = TRIS[..., 0], TRIS[..., 1]
    one, zero = np.ones_like(x), np.zeros_like(x)
    rigid = [np.concatenate([one, zero], 1), np.concatenate([zero, one], 1), np.concatenate([-y, x], 1)]
    for e in range(len(TRIS)):
        ev = np.linalg.eigvalsh(ke[e])
        assert np.sum(np.abs(ev) <= 1e-12 * ev.max()) == 3
        for v in rigid:
            assert np.linalg.norm(ke[e] @ v[e]) <= 1e-12 * ev.max() * np.linalg.norm(v[e])


def test_element_mass_rigid_fields():
    """v^T m v: w = 1 gives I0 A; w = x, psi_y = -1 gives I0 int x^2 + I2 A (exact triangle integral)."""
    ed = min3.element_data(TRIS)
    I0, I2 = 3.429, 4.6e-7
    me = min3.mass(ed, I0, I2)
    d1, d2 = TRIS[:, 1] - TRIS[:, 0], TRIS[:, 2] - TRIS[:, 0]
    area = 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    assert np.allclose(ed.area, area, rtol=1e-14)
    w1, wx, _ = _rigid_bending(TRIS)
    assert np.allclose(np.einsum("ei,eij,ej->e", w1, me, w1), I0 * area, rtol=1e-13)
    x = TRIS[..., 0]
    ix2 = area / 6 * (np.sum(x**2, 1) + x[:, 0] * x[:, 1] + x[:, 1] * x[:, 2] + x[:, 2] * x[:, 0])
    assert np.allclose(np.einsum("ei,eij,ej->e", wx, me, wx), I0 * ix2 + I2 * area, rtol=1e-13)
    assert np.allclose(me, me.transpose(0, 2, 1), rtol=0, atol=1e-14 * np.abs(me).max())


def _distorted_mesh(nx=4, ny=4, a=0.3, b=0.2, seed=1):
    m = rect_mesh(a, b, nx, ny)
    rng = np.random.default_rng(seed)
    nodes = m.nodes.copy()
    i, j = np.arange(m.n_nodes) % (nx + 1), np.arange(m.n_nodes) // (nx + 1)
    inner = (i > 0) & (i < nx) & (j > 0) & (j < ny)
    nodes[inner] += rng.uniform(-0.25, 0.25, (inner.sum(), 2)) * [a / nx, b / ny]
    return dataclasses.replace(m, nodes=nodes), inner


@pytest.mark.parametrize("k", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.3, 0.8, -0.5)])
def test_patch_constant_curvature_on_distorted_mesh(k):
    """Assembled K_b on a distorted mesh: energy = A/2 kappa^T D kappa exactly, interior forces = 0."""
    mesh, inner = _distorted_mesh()
    lam = _lam()
    ed = min3.element_data(mesh.nodes[mesh.tris])
    assert np.all(ed.area > 0)
    phi2 = min3.shear_relaxation(ed, lam.As, lam.D)
    eb = bending_dofs(mesh.tris)
    nb = 3 * mesh.n_nodes
    Kb = assemble(min3.bending_stiffness(ed, lam.D) + min3.shear_stiffness(ed, lam.As, phi2), eb, eb, (nb, nb))
    x, y = mesh.nodes[:, 0], mesh.nodes[:, 1]
    k1, k2, k3 = k
    W = np.zeros(nb)
    W[0::3] = k1 * x**2 / 2 + k2 * y**2 / 2 + k3 * x * y
    W[1::3] = -(k2 * y + k3 * x)
    W[2::3] = -(k1 * x + k3 * y)
    kap = np.array([-k1, -k2, -2 * k3])
    exact = 0.5 * mesh.a * mesh.b * kap @ lam.D @ kap
    assert 0.5 * W @ (Kb @ W) == pytest.approx(exact, rel=1e-11)
    F = (Kb @ W).reshape(-1, 3)
    scale = np.abs(Kb).max() * np.abs(W).max()
    assert np.max(np.abs(F[inner])) <= 1e-11 * scale
    assert np.max(np.abs(F[~inner])) > 1e-6 * scale  # boundary carries the edge moments
    # membrane patch test: constant strain u = e1 x + g y/2, v = e2 y + g x/2
    em = membrane_dofs(mesh.tris)
    Km = assemble(min3.membrane_stiffness(ed, lam.A), em, em, (2 * mesh.n_nodes,) * 2)
    e = np.array([1e-4, -2e-4, 3e-4])
    U = np.zeros(2 * mesh.n_nodes)
    U[0::2] = e[0] * x + e[2] * y / 2
    U[1::2] = e[1] * y + e[2] * x / 2
    assert 0.5 * U @ (Km @ U) == pytest.approx(0.5 * mesh.a * mesh.b * e @ lam.A @ e, rel=1e-11)
    Fm = (Km @ U).reshape(-1, 2)
    assert np.max(np.abs(Fm[inner])) <= 1e-11 * np.abs(Km).max() * np.abs(U).max()
