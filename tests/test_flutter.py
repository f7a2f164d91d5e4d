"""Linear flutter boundary of the FE modal model vs Galerkin (Kirchhoff) and the paper's composite values."""
import numpy as np
import pytest

try:  # tests/ on sys.path (rootdir-less) or tests as a package
    from reference.ritz_plate import galerkin_flutter_ss
except ImportError:
    from tests.reference.ritz_plate import galerkin_flutter_ss

from panelflutter_cli.fe.laminate import Ply, isotropic_Q, orthotropic_Q
from panelflutter_cli.dynamics.linear import flutter_boundary, growth_rate
from panelflutter_cli.rom.build import build_from_parts

E, NU, RHO, H, A = 72.4e9, 0.3, 2700.0, 1.27e-3, 0.305
CA = 0.01
SS = "simply-supported"
Q, QS = isotropic_Q(E, NU)
ALU = [Ply(Q=Q, Qs=QS, rho=RHO, thickness=H)]


@pytest.fixture(scope="module")
def x_modes():
    return build_from_parts(ALU, A, A, 12, 12, SS, count=None, mn_max=(6, 1), nonlinear_terms=False)[0]


@pytest.fixture(scope="module")
def square_4x4():
    return build_from_parts(ALU, A, A, 12, 12, SS, count=None, mn_max=(4, 4), nonlinear_terms=False)[0]


@pytest.fixture(scope="module")
def composite():
    Qg, Qsg = orthotropic_Q(155.1e9, 8.1e9, 4.6e9, 4.6e9, 3.0e9, 0.22)
    plies = [Ply(Q=Qg, Qs=Qsg, rho=1550.0, thickness=0.15e-3, angle_deg=t) for t in (0, 45, -45, 90, 90, -45, 45, 0)]
    return build_from_parts(plies, 0.381, 0.305, 12, 12, SS, count=16, nonlinear_terms=False)[0]


def test_x_modes_vs_galerkin(x_modes):
    assert [tuple(x) for x in x_modes.mn.tolist()] == [(m, 1) for m in range(1, 7)]
    ref, om_ref = galerkin_flutter_ss(1.0, 6, 1, ca=CA)          # 514.09, 43.00 omega0
    res = flutter_boundary(x_modes, 0.0, CA)
    assert res.lambda_cr == pytest.approx(ref, rel=1e-2)         # observed 511.48 (-0.51 %)
    f_ref = om_ref * x_modes.omega0 / (2 * np.pi)
    assert res.frequency_hz == pytest.approx(f_ref, rel=1.5e-2)  # observed 146.27 Hz vs 147.2 Hz
    assert set(res.mn) == {(1, 1), (2, 1)}


@pytest.mark.parametrize("yaw", [0.0, 15.0, 30.0, 45.0])
def test_yawed_flow_vs_galerkin_4x4(square_4x4, yaw):
    ref, _ = galerkin_flutter_ss(1.0, 4, 4, yaw_deg=yaw, ca=CA)
    lam = flutter_boundary(square_4x4, yaw, CA).lambda_cr
    # observed -0.64 %, -0.71 %, -0.87 %, -0.97 % (507.3/511.2/520.1/525.2 vs 504.0/507.6/515.6/520.0)
    assert lam == pytest.approx(ref, rel=1.5e-2)


def test_yaw_trend_and_mesh_symmetry(square_4x4):
    yaws = [0.0, 15.0, 30.0, 45.0]
    lam = {y: flutter_boundary(square_4x4, y, CA).lambda_cr for y in yaws + [60.0, 75.0, 90.0]}
    assert np.all(np.diff([lam[y] for y in yaws]) > 0)
    for y in yaws:   # the union-jack mesh is symmetric under x <-> y
        assert lam[90.0 - y] == pytest.approx(lam[y], rel=1e-6)


@pytest.mark.parametrize("yaw,paper", [(0.0, 315.0), (45.0, 250.0), (90.0, 185.0)])
def test_composite_vs_paper(composite, yaw, paper):
    """[0/45/-45/90]s graphite/epoxy 0.381 x 0.305: observed 311.8, 247.7, 182.3."""
    res = flutter_boundary(composite, yaw, CA)
    assert res.lambda_cr == pytest.approx(paper, rel=5e-2)


@pytest.mark.parametrize("case,yaw", [("x_modes", 0.0), ("square_4x4", 30.0), ("composite", 0.0),
                                      ("composite", 45.0), ("composite", 90.0)])
def test_boundary_is_the_stability_edge(request, case, yaw):
    model = request.getfixturevalue(case)
    res = flutter_boundary(model, yaw, CA)
    tiny = 1e-9 * model.omega.min()
    for f in (0.0, 0.5, 0.9, 0.999):
        assert growth_rate(model, f * res.lambda_cr, yaw, CA)[0] <= tiny
    sigma, ev, _ = growth_rate(model, 1.001 * res.lambda_cr, yaw, CA)
    assert sigma > tiny
    # the flutter frequency lies between the coalescing modes' natural frequencies
    w = np.sort(model.omega[list(res.modes)])
    assert w[0] < 2 * np.pi * res.frequency_hz < w[1]
    assert abs(ev.imag) == pytest.approx(2 * np.pi * res.frequency_hz, rel=1e-2)
