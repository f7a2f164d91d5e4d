"""Laminate resultants (FSDT) against hand formulas for isotropic, orthotropic and piezo stacks."""
import numpy as np
import pytest

from panelflutter_cli.fe.laminate import (
    Ply, isotropic_Q, laminate, orthotropic_Q, qbar, qbar_shear,
)

E, NU, RHO, H = 72.4e9, 0.3, 2700.0, 1.27e-3
GR = dict(E1=155.1e9, E2=8.1e9, G12=4.6e9, G13=4.6e9, G23=3.0e9, nu12=0.22)
RTOL = 1e-12  # round-off, relative to the norm of the matrix compared


def _close(A, B, rtol=RTOL):
    scale = max(np.linalg.norm(A), np.linalg.norm(B))
    return np.linalg.norm(np.asarray(A) - np.asarray(B)) <= rtol * scale


def _graphite(angles, t=0.15e-3):
    Q, Qs = orthotropic_Q(**GR)
    return [Ply(Q=Q, Qs=Qs, rho=1550.0, thickness=t, angle_deg=a) for a in angles]


def test_isotropic_single_ply_closed_form():
    Q, Qs = isotropic_Q(E, NU)
    lam = laminate([Ply(Q=Q, Qs=Qs, rho=RHO, thickness=H)])
    G = E / (2 * (1 + NU))
    c = np.array([[1, NU, 0], [NU, 1, 0], [0, 0, (1 - NU) / 2]])
    assert _close(lam.A, E * H / (1 - NU**2) * c)
    assert _close(lam.D, E * H**3 / (12 * (1 - NU**2)) * c)
    assert np.linalg.norm(lam.B) <= RTOL * np.linalg.norm(lam.A) * H
    assert _close(lam.As, 5.0 / 6.0 * G * H * np.eye(2))
    assert lam.D110 == pytest.approx(lam.D[0, 0], rel=1e-14)
    assert lam.D110 == pytest.approx(E * H**3 / (12 * (1 - NU**2)), rel=1e-14)
    assert lam.I0 == pytest.approx(RHO * H, rel=1e-14)
    assert lam.I2 == pytest.approx(RHO * H**3 / 12, rel=1e-14)
    assert abs(lam.I1) <= 1e-14 * RHO * H**2
    assert not lam.has_piezo and lam.h == pytest.approx(H, rel=1e-15)


@pytest.mark.parametrize("angle", [13.0, 30.0, 45.0, 90.0, -60.0])
def test_isotropic_qbar_is_rotation_invariant(angle):
    Q, Qs = isotropic_Q(E, NU)
    assert _close(qbar(Q, angle), Q)
    assert _close(qbar_shear(Qs, angle), Qs)


def test_qbar_90_swaps_11_and_22():
    Q, Qs = orthotropic_Q(**GR)
    Qb = qbar(Q, 90.0)
    assert Qb[0, 0] == pytest.approx(Q[1, 1], rel=1e-12)
    assert Qb[1, 1] == pytest.approx(Q[0, 0], rel=1e-12)
    assert Qb[0, 1] == pytest.approx(Q[0, 1], rel=1e-12)
    assert Qb[2, 2] == pytest.approx(Q[2, 2], rel=1e-12)
    assert abs(Qb[0, 2]) + abs(Qb[1, 2]) <= 1e-12 * Q[0, 0]
    # transverse shear (order yz, xz): G13 <-> G23 at 90 deg
    Qs90 = qbar_shear(Qs, 90.0)
    assert Qs90[0, 0] == pytest.approx(GR["G13"], rel=1e-12)
    assert Qs90[1, 1] == pytest.approx(GR["G23"], rel=1e-12)
    assert abs(Qs90[0, 1]) <= 1e-12 * GR["G13"]


def test_qbar_45_matches_hand_formula():
    """Qbar11(45) = (Q11 + Q22 + 2 Q12 + 4 Q66) / 4 (Jones, Mechanics of Composite Materials)."""
    Q, _ = orthotropic_Q(**GR)
    Qb = qbar(Q, 45.0)
    assert Qb[0, 0] == pytest.approx((Q[0, 0] + Q[1, 1] + 2 * Q[0, 1] + 4 * Q[2, 2]) / 4, rel=1e-12)
    assert Qb[0, 2] == pytest.approx((Q[0, 0] - Q[1, 1]) / 4, rel=1e-12)


def test_symmetric_balanced_laminate_uncoupled():
    lam = laminate(_graphite([0, 45, -45, 90, 90, -45, 45, 0]))
    assert np.linalg.norm(lam.B) <= RTOL * np.linalg.norm(lam.A) * lam.h
    assert abs(lam.A[0, 2]) <= RTOL * np.linalg.norm(lam.A)
    assert abs(lam.A[1, 2]) <= RTOL * np.linalg.norm(lam.A)
    assert lam.D[0, 2] != 0.0  # bending-twisting coupling remains for +-45 off the midplane
    # D110: every ply at 0 deg -> Q11 h^3 / 12
    Q, _ = orthotropic_Q(**GR)
    assert lam.D110 == pytest.approx(Q[0, 0] * lam.h**3 / 12, rel=1e-12)


def test_unsymmetric_laminate_is_coupled():
    lam = laminate(_graphite([0, 45, -45, 90]))
    # B ~ A h / 8 in size for such a stack; demand far above round-off
    assert np.linalg.norm(lam.B) > 1e-3 * np.linalg.norm(lam.A) * lam.h


def test_symmetric_pzt_pair_gives_pure_moment():
    """Bottom/top PZT layers with opposite field: n_phi = 0, m_phi = Qbar d * 2 int_0 z dz / h_p."""
    Ep, nup, d31, hp = 68.3e9, 0.31, -171e-12, 0.254e-3
    Qp, Qsp = orthotropic_Q(Ep, Ep, Ep / (2 * (1 + nup)), 26.3e9, 26.3e9, nup)
    d = np.array([d31, d31])
    Qa, Qsa = isotropic_Q(E, NU)
    plies = [Ply(Q=Qp, Qs=Qsp, rho=7700.0, thickness=hp, d=d, voltage_sign=-1),
             Ply(Q=Qa, Qs=Qsa, rho=RHO, thickness=H),
             Ply(Q=Qp, Qs=Qsp, rho=7700.0, thickness=hp, d=d, voltage_sign=+1)]
    lam = laminate(plies)
    # hand formula: e = Qbar d / h_p per volt; top layer int_{H/2}^{H/2+hp} z dz, bottom the same with sign -1 * -1
    e = Qp @ np.array([d31, d31, 0.0]) / hp
    z1, z2 = H / 2, H / 2 + hp
    m_hand = 2 * e * (z2**2 - z1**2) / 2
    assert np.linalg.norm(lam.n_phi) <= 1e-12 * np.linalg.norm(e * hp)
    assert np.allclose(lam.m_phi, m_hand, rtol=1e-12, atol=1e-12 * np.abs(m_hand).max())
    # isotropic-like PZT: m_x = m_y = E d31 / (1 - nu) * (z2^2 - z1^2) / hp, no twist
    mx = Ep * d31 / (1 - nup) * (z2**2 - z1**2) / hp
    assert lam.m_phi[0] == pytest.approx(mx, rel=1e-12)
    assert lam.m_phi[1] == pytest.approx(mx, rel=1e-12)
    assert abs(lam.m_phi[2]) <= 1e-12 * abs(mx)
    assert lam.has_piezo and lam.h_piezo == hp
    # same-sign driving instead gives pure extension
    same = [plies[0].__class__(**{**plies[0].__dict__, "voltage_sign": 1}), plies[1], plies[2]]
    lam2 = laminate(same)
    assert np.linalg.norm(lam2.m_phi) <= 1e-12 * abs(mx)
    assert lam2.n_phi[0] == pytest.approx(2 * Ep * d31 / (1 - nup), rel=1e-12)
