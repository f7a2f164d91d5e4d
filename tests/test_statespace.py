"""Design model: scaled matrices against an unscaled build, invariance of the energy weight, conditioning."""
import numpy as np
import pytest

from panelflutter_cli.rom.model import ModalModel
from panelflutter_cli.control.statespace import design_model, selection_matrix


def plate_like(n=16, n_patch=6, seed=0, sym_aero=0.0):
    """Badly scaled modal model: omega 100..7000 rad/s, q in metres."""
    rng = np.random.default_rng(seed)
    om = np.geomspace(100.0, 7000.0, n)
    mass = rng.uniform(0.05, 0.2, n)
    M = np.diag(mass)
    S = rng.normal(size=(n, n))
    Ax = 50.0 * (S - S.T) + sym_aero * (S + S.T)
    return ModalModel(
        M=M, K=np.diag(mass * om**2), Cs=np.diag(2 * 0.01 * om * mass), G=np.diag(mass) * 10.0,
        Ax=Ax, Ay=np.zeros((n, n)), Kq=np.zeros((n, n, n)), Kqq=np.zeros((n, n, n, n)),
        Bv=1e-2 * rng.normal(size=(n, n_patch)), Cq=1e-3 * rng.normal(size=(n_patch, n)), omega=om,
        mn=np.zeros((n, 2), int), nodes=np.zeros((4, 2)), w_modes=rng.normal(size=(4, n)),
        a=0.3, b=0.3, h=1.3e-3, D110=20.0, rho_h=3.5)


def unscaled(model, lam, yaw, ca, S):
    M, C, K = model.linear_matrices(lam, yaw, ca)
    n = model.n
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    B = np.vstack([np.zeros((n, S.shape[1])), Mi @ model.Bv @ S])
    Cm = np.hstack([S.T @ model.Cq, np.zeros((S.shape[1], n))])
    return A, B, Cm


def test_scaled_matrices_match_unscaled_build():
    m = plate_like()
    ss = design_model(m, 300.0, 30.0, 0.01, actuators=[1, 4])
    A, B, C = unscaled(m, 300.0, 30.0, 0.01, selection_matrix([1, 4], 6))
    T, Ti = ss.T, ss.T_inv
    np.testing.assert_allclose(ss.A, T @ A @ Ti, rtol=1e-12, atol=1e-12 * np.abs(ss.A).max())
    np.testing.assert_allclose(ss.B, T @ B, rtol=1e-12)
    np.testing.assert_allclose(ss.C, C @ Ti, rtol=1e-12)
    np.testing.assert_allclose(ss.A_phys, A, rtol=1e-10, atol=1e-12 * np.abs(A).max())
    # eigenvalues are coordinate-free
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(ss.A)),
                               np.sort_complex(np.linalg.eigvals(A)), rtol=1e-9)


def test_scaling_improves_conditioning():
    m = plate_like()
    ss = design_model(m, 300.0, 0.0, 0.01)
    c_phys, c_scaled = np.linalg.cond(ss.A_phys), np.linalg.cond(ss.A)
    assert c_phys > 1e6          # ~ (7000)^2-ish spread
    assert c_scaled < 1e3        # measured: ~160


def test_energy_weight_invariant_and_conversions():
    m = plate_like()
    ss = design_model(m, 200.0, 0.0, 0.01)
    rng = np.random.default_rng(1)
    x = rng.normal(size=2 * m.n) * np.concatenate([1e-3 * np.ones(m.n), np.ones(m.n)])
    xs = ss.to_scaled(x)
    np.testing.assert_allclose(ss.from_scaled(xs), x, rtol=1e-15)
    M, _, Kt = m.linear_matrices(200.0, 0.0, 0.01)
    energy = x[:m.n] @ (0.5 * (Kt + Kt.T)) @ x[:m.n] + x[m.n:] @ M @ x[m.n:]
    assert ss.Q_kind == "K_L"
    assert xs @ ss.Q @ xs == pytest.approx(energy, rel=1e-12)
    Ks = rng.normal(size=(2, 2 * m.n))
    np.testing.assert_allclose(Ks @ xs, ss.gain_to_physical(Ks) @ x, rtol=1e-12)
    P = np.diag(rng.uniform(1, 2, 2 * m.n))
    np.testing.assert_allclose(ss.cov_to_scaled(P), ss.T @ P @ ss.T, rtol=1e-15)


def test_indefinite_aero_stiffness_falls_back_to_structural_K():
    m = plate_like(sym_aero=2000.0)
    assert design_model(m, 0.0, 0.0, 0.01).Q_kind == "K_L"
    ss = design_model(m, 1e4, 0.0, 0.01)
    assert ss.Q_kind == "K"
    np.testing.assert_allclose(ss.Q[:m.n, :m.n] * np.outer(m.omega, m.omega), m.K, rtol=1e-12)


def test_selection_and_sensor_options():
    m = plate_like()
    Sm = np.zeros((6, 2))
    Sm[[0, 1], 0] = 1.0
    Sm[[3, 4, 5], 1] = 1.0
    ss = design_model(m, 100.0, 0.0, 0.01, actuators=Sm)
    np.testing.assert_allclose(ss.Bv, m.Bv @ Sm)
    np.testing.assert_allclose(ss.Cy, Sm.T @ m.Cq)
    Cd = m.w_modes[:3]
    ss2 = design_model(m, 100.0, 0.0, 0.01, actuators=[2], sensors=Cd)
    assert ss2.C.shape == (3, 2 * m.n) and ss2.B.shape == (2 * m.n, 1)
    np.testing.assert_allclose(ss2.C_phys[:, :m.n], Cd)
    with pytest.raises(ValueError, match="actuators"):
        design_model(m, 100.0, 0.0, 0.01, actuators=[7])
    with pytest.raises(ValueError, match="sensors"):
        design_model(m, 100.0, 0.0, 0.01, sensors=np.ones((2, 3)))
