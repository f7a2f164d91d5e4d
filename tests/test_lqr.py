"""LQR / Kalman gains: closed-form scalar cases, python-control, residual on a badly scaled plate-like model."""
import control as ct
import numpy as np
import pytest

from panelflutter_cli.errors import NumericalError
from panelflutter_cli.lqr import kalman, lqr, measurement_noise, riccati_residual
from panelflutter_cli.statespace import design_model

from test_statespace import plate_like


@pytest.mark.parametrize("Q,R", [(1.0, 1.0), (4.0, 0.25), (1e6, 1e-3)])
def test_scalar_lqr_closed_form(Q, R):
    # A = 0, B = 1: S^2 / R = Q  ->  S = sqrt(Q R), K = S / R
    K, S, res = lqr([[0.0]], [[1.0]], [[Q]], R)
    assert S[0, 0] == pytest.approx(np.sqrt(Q * R), rel=1e-12)
    assert K[0, 0] == pytest.approx(np.sqrt(Q * R) / R, rel=1e-12)
    assert res < 1e-12


@pytest.mark.parametrize("Qe,Re", [(1.0, 1.0), (9.0, 0.01)])
def test_scalar_kalman_closed_form(Qe, Re):
    # A = 0, C = 1: P^2 / Re = Qe -> P = sqrt(Qe Re), filter gain Ke = P / Re
    Ke, P, res = kalman([[0.0]], [[1.0]], [[Qe]], [[Re]])
    assert P[0, 0] == pytest.approx(np.sqrt(Qe * Re), rel=1e-12)
    assert Ke[0, 0] == pytest.approx(np.sqrt(Qe * Re) / Re, rel=1e-12)


def test_two_state_against_python_control():
    A = np.array([[0.0, 1.0], [-4.0, 0.3]])   # unstable oscillator
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.2]])
    Q = np.array([[2.0, 0.1], [0.1, 1.0]])
    K, S, _ = lqr(A, B, Q, 0.5)
    Kc, Sc, _ = ct.lqr(A, B, Q, 0.5 * np.eye(1), method="scipy")
    np.testing.assert_allclose(K, Kc, rtol=1e-10)
    np.testing.assert_allclose(S, Sc, rtol=1e-10)
    Ke, P, _ = kalman(A, C, Q, 0.3)
    L, Pc, _ = ct.lqe(A, np.eye(2), C, Q, 0.3 * np.eye(1), method="scipy")
    np.testing.assert_allclose(Ke, L, rtol=1e-10)   # python-control's lqe gives the filter gain too
    np.testing.assert_allclose(P, Pc, rtol=1e-10)


def test_plate_like_residual_after_scaling():
    m = plate_like(n=16, n_patch=6)
    ss = design_model(m, 400.0, 0.0, 0.01)
    K, S, res = lqr(ss.A, ss.B, ss.Q, 1e-6)
    assert res < 1e-9
    assert np.linalg.eigvals(ss.A - ss.B @ K).real.max() < 0
    Re = measurement_noise(ss.C)
    Ke, P, res_e = kalman(ss.A, ss.C, np.eye(32), Re)
    # weak sensing of 32 states by 6 sensors: ||P|| ~ 2e5, so ||P A|| / ||Q_e|| ~ 1e9 and
    # 1e-7 is round-off level; the bare scipy solve gives 6.2 here, the Newton step fixes it
    assert res_e < 1e-6
    assert np.linalg.eigvals(ss.A - Ke @ ss.C).real.max() < 0
    # the physical-coordinate gain reproduces the same closed loop
    Kp = ss.gain_to_physical(K)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(ss.A_phys - ss.B_phys @ Kp)),
                               np.sort_complex(np.linalg.eigvals(ss.A - ss.B @ K)), rtol=1e-7)


def test_residual_check_raises():
    with pytest.raises(NumericalError, match="residual"):
        lqr([[0.0]], [[1.0]], [[1.0]], 1.0, tol=0.0 - 1.0)


def test_measurement_noise_options():
    rng = np.random.default_rng(0)
    C = rng.normal(size=(10, 4))               # more sensors than states: C C^T singular
    G = C @ C.T
    assert np.linalg.matrix_rank(G) == 4
    np.testing.assert_allclose(measurement_noise(C), np.diag(np.diag(G)))
    Rr = measurement_noise(C, "reg", eps=1e-6)
    assert np.linalg.eigvalsh(Rr).min() == pytest.approx(1e-6 * np.trace(G) / 10, rel=1e-6)
    with pytest.raises(ValueError, match="mode"):
        measurement_noise(C, "bogus")
    assert riccati_residual(np.zeros((1, 1)), np.eye(1), np.eye(1), np.eye(1), np.eye(1)) == 0.0
