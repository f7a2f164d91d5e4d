"""Tests of the independent Ritz/Galerkin plate references against closed forms."""
import numpy as np
import pytest

try:  # tests/ is a rootdir-less folder (pytest puts it on sys.path) ...
    from reference.ritz_plate import (
        duffing_gamma,
        galerkin_flutter_ss,
        linear_frequency_squared,
        membrane_quartic_coefficient,
    )
except ImportError:  # ... or a package, if tests/__init__.py is added
    from tests.reference.ritz_plate import (
        duffing_gamma,
        galerkin_flutter_ss,
        linear_frequency_squared,
        membrane_quartic_coefficient,
    )

H, E, NU = 1.27e-3, 72.4e9, 0.3
RECT = 0.381 / 0.305


def _ratios(a, b):
    s = 1 / a**2 + 1 / b**2
    return (1 / a**4 + 1 / b**4) / s**2, 1 / (a**2 * b**2) / s**2


def gamma_restrained_exact(a, b):
    """u = v = 0 everywhere: U = 1/2 int e_th^T A e_th dA, by hand.

    With int c^4 = int s^4 = 3L/8, int c^2 s^2 = L/8:
    C0 = a b pi^4 A11 (9/a^4 + 9/b^4 + 2/(a^2 b^2)) / 512 (2 A12 + 4 A66 = 2 A11),
    gamma = 16 C0 h^2 / (a b D pi^4 S^2) with A11/D = 12/h^2.
    """
    r1, r2 = _ratios(a, b)
    return 3.0 / 8.0 * (9 * r1 + 2 * r2)


def gamma_movable_exact(a, b, nu):
    """Straight movable edges, zero mean edge force: Airy F = E h W^2/32 [(a/b)^2 cos 2px + (b/a)^2 cos 2qy].

    U_m = E h W^4 a b (p^4 + q^4)/256, p = pi/a, q = pi/b  ->  gamma = 3/4 (1 - nu^2) R1.
    """
    r1, _ = _ratios(a, b)
    return 0.75 * (1 - nu**2) * r1


def gamma_normal_immovable_exact(a, b, nu):
    """Chu-Herrmann edges (normal displacement zero, tangential free, Nxy = 0).

    Movable solution plus uniform strains e_x0 = W^2 p^2/8, e_y0 = W^2 q^2/8 that
    close the mean stretching: extra U = a b E h W^4 (p^4 + 2 nu p^2 q^2 + q^4)/(128 (1 - nu^2)),
    i.e. gamma += 3/2 (R1 + 2 nu R2).
    """
    r1, r2 = _ratios(a, b)
    return gamma_movable_exact(a, b, nu) + 1.5 * (r1 + 2 * nu * r2)


@pytest.mark.parametrize("b", [0.305, 0.381, 0.61])
@pytest.mark.parametrize("nu", [0.3, 0.25])
def test_restrained_energy_matches_hand_integral(b, nu):
    a = 0.305
    C, C0 = membrane_quartic_coefficient(a, b, H, E, nu, n_terms=4)
    D = E * H**3 / (12 * (1 - nu**2))
    g0 = 16 * C0 * H**2 / (a * b * D * np.pi**4 * (1 / a**2 + 1 / b**2) ** 2)
    assert g0 == pytest.approx(gamma_restrained_exact(a, b), rel=1e-12)
    assert C < C0


@pytest.mark.parametrize("b", [0.305, 0.381, 0.61])
@pytest.mark.parametrize("nu", [0.3, 0.25])
def test_normal_immovable_ritz_is_exact(b, nu):
    # the exact Chu-Herrmann in-plane field lies in the sin-cos basis: Ritz must hit it
    a = 0.305
    g = duffing_gamma(a, b, H, E, nu, n_terms=3, edges="normal_immovable")
    assert g == pytest.approx(gamma_normal_immovable_exact(a, b, nu), rel=1e-10)


def test_square_plate_closed_forms_values():
    a = 0.305
    assert gamma_restrained_exact(a, a) == pytest.approx(15 / 8, rel=1e-14)
    assert gamma_normal_immovable_exact(a, a, 0.3) == pytest.approx(0.375 * 0.91 + 1.5 * 0.65)


@pytest.mark.parametrize("b", [0.305, 0.381])
def test_immovable_gamma_converges_and_is_bracketed(b):
    a = 0.305
    g24 = duffing_gamma(a, b, H, E, NU, n_terms=24)
    g32 = duffing_gamma(a, b, H, E, NU, n_terms=32)
    assert abs(g32 - g24) / g32 < 1e-4
    # Ritz converges from above (energy minimisation over nested spaces)
    assert g32 <= g24 * (1 + 1e-13)
    # u = v = 0 on all edges: stiffer than tangentially free edges, softer than u = v = 0 everywhere
    assert gamma_movable_exact(a, b, NU) < gamma_normal_immovable_exact(a, b, NU) < g32
    assert g32 < gamma_restrained_exact(a, b)


def test_gamma_square_value_and_scale_invariance():
    g = duffing_gamma(0.305, 0.305, H, E, NU, n_terms=32)
    assert g == pytest.approx(1.32295, abs=1e-5)
    # gamma depends only on a/b and nu
    g2 = duffing_gamma(0.61, 0.61, 2.0e-3, 200e9, NU, n_terms=16)
    assert g2 == pytest.approx(duffing_gamma(0.305, 0.305, H, E, NU, n_terms=16), rel=1e-12)


def test_linear_frequency_square_aluminium():
    a = 0.305
    D = E * H**3 / (12 * (1 - NU**2))
    w2 = linear_frequency_squared(a, a, H, E, NU, 2700.0)
    assert w2 == pytest.approx(4 * np.pi**4 * D / (2700.0 * H * a**4), rel=1e-14)


def _two_mode_exact(ca):
    """det of the 2-mode problem q'' + g q' + (K + lam A) q = 0, A = [[0, -8/3], [8/3, 0]].

    mu = S +- i sqrt(64 lam^2/9 - Delta^2); with g = sqrt(ca lam) on both modes,
    Re s > 0 iff Im(mu)^2 > g^2 Re(mu): 64/9 lam^2 - ca S lam - Delta^2 = 0;
    the flutter frequency is sqrt(S).
    """
    k1, k2 = 4 * np.pi**4, 25 * np.pi**4
    S, dlt = (k1 + k2) / 2, (k2 - k1) / 2
    c = 64.0 / 9.0
    lam = (ca * S + np.sqrt((ca * S) ** 2 + 4 * c * dlt**2)) / (2 * c)
    return lam, np.sqrt(S)


@pytest.mark.parametrize("ca", [0.0, 0.01, 0.1])
def test_two_mode_flutter_closed_form(ca):
    lam, om = galerkin_flutter_ss(1.0, 2, ca=ca)
    lam_x, om_x = _two_mode_exact(ca)
    assert lam == pytest.approx(lam_x, rel=1e-8)
    assert om == pytest.approx(om_x, rel=1e-6)
    if ca == 0.0:
        assert lam == pytest.approx(63 * np.pi**4 / 16, rel=1e-8)


def test_six_mode_classical_value_and_convergence():
    lam = {n: galerkin_flutter_ss(1.0, n)[0] for n in (2, 4, 6, 8)}
    assert lam[6] == pytest.approx(512.0, abs=1.0)  # Dowell's 6-mode square plate
    assert abs(lam[8] - lam[6]) < abs(lam[6] - lam[4]) < abs(lam[4] - lam[2])
    assert abs(lam[8] - lam[6]) / lam[8] < 2e-3


def test_yaw_symmetry_and_rise_square():
    lam = [galerkin_flutter_ss(1.0, 4, 4, yaw, ca=0.01)[0] for yaw in (0, 15, 30, 45)]
    assert galerkin_flutter_ss(1.0, 4, 4, 75.0, ca=0.01)[0] == pytest.approx(lam[1], rel=1e-8)
    assert np.all(np.diff(lam) > 0)
    assert lam[3] / lam[0] < 1.05  # "slightly"


def test_yaw_90_equals_swapped_panel():
    # flow along y over an a x b plate = flow along x over a b x a plate with
    # lam' = lam (b/a)^3, omega0' = omega0 (a/b)^2, ca' = ca b/a (same physical q and damping)
    r = RECT
    lam90, om90 = galerkin_flutter_ss(r, 4, 3, 90.0, ca=0.01)
    lam0, om0 = galerkin_flutter_ss(1 / r, 3, 4, 0.0, ca=0.01 / r)
    assert lam90 == pytest.approx(r**3 * lam0, rel=1e-7)
    assert om90 == pytest.approx(r**2 * om0, rel=1e-6)
