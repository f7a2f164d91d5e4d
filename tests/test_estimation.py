"""Compiled plant kernels and the discrete EKF: against full-tensor forces (tests/reference), closed forms and the continuous filter."""
import itertools

import numpy as np
import pytest

from panelflutter_cli.control.ekf import build_plant, ekf_filter, ekf_update, propagate_covariance, taylor4_transition
from panelflutter_cli.control.riccati import kalman, measurement_noise
from panelflutter_cli.control.statespace import design_model
from panelflutter_cli.dynamics.integrate import rk4_steps
from panelflutter_cli.dynamics.linear import first_order_matrix
from panelflutter_cli.dynamics.plant import Linearization, linearized_A, rhs, scratch
from panelflutter_cli.rom.model import ModalModel
from tests.reference import tensor_forces as ref_nl


def random_model(n=4, seed=0, nonlinear=True):
    rng = np.random.default_rng(seed)
    Kq = rng.normal(size=(n, n, n))
    K4 = rng.normal(size=(n, n, n, n))
    Kqq = sum(K4.transpose(0, *[1 + i for i in p]) for p in itertools.permutations(range(3))) / 6
    om = 100.0 * np.arange(1, n + 1)
    if not nonlinear:
        Kq, Kqq = 0 * Kq, 0 * Kqq
    return ModalModel(
        M=2 * np.eye(n), K=2 * np.diag(om**2), Cs=np.diag(0.04 * om), G=np.eye(n),
        Ax=30 * rng.normal(size=(n, n)), Ay=np.zeros((n, n)), Kq=1e5 * Kq, Kqq=1e8 * Kqq,
        Bv=rng.normal(size=(n, 2)), Cq=rng.normal(size=(2, n)), omega=om, mn=np.zeros((n, 2), int),
        nodes=np.zeros((3, 2)), w_modes=rng.normal(size=(3, n)), a=1.0, b=1.0, h=1e-3,
        D110=1e4, rho_h=1.0)


def test_compact_force_and_linearisations_match_einsum():
    m = random_model()
    n = m.n
    ss = design_model(m, 20.0, 30.0, 0.01)
    pl = build_plant(m, ss)
    rng = np.random.default_rng(3)
    q, v, u = 1e-3 * rng.normal(size=n), rng.normal(size=n), rng.normal(size=2)
    xs = np.concatenate([m.omega * q, v])
    out = np.empty(2 * n)
    rhs(xs, pl.MB @ u, pl, out, scratch(pl))
    M, C, Kt = m.linear_matrices(20.0, 30.0, 0.01)
    acc = np.linalg.solve(M, m.Bv @ u - C @ v - Kt @ q - ref_nl.force(m.Kq, m.Kqq, q))
    np.testing.assert_allclose(out[n:], acc, rtol=1e-12, atol=1e-12 * np.abs(acc).max())
    np.testing.assert_allclose(out[:n], m.omega * v, rtol=1e-15)
    # Jacobian: d(accel)/d(x1) = -M^-1 (Kt + J(q)) / omega
    Aj = linearized_A(xs, pl, Linearization.JACOBIAN)
    ref = -np.linalg.solve(M, Kt + ref_nl.jacobian(m.Kq, m.Kqq, q)) / m.omega[None, :]
    np.testing.assert_allclose(Aj[n:, :n], ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())
    # secant: S(q) q = f2 + f3, S = sym Kq(., ., q) + Kqq(., ., q, q)
    As = linearized_A(xs, pl, Linearization.SECANT)
    ref = -np.linalg.solve(M, Kt + ref_nl.secant(m.Kq, m.Kqq, q)) / m.omega[None, :]
    np.testing.assert_allclose(As[n:, :n], ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(As[n:, :n] @ xs[:n], -np.linalg.solve(M, Kt @ q + ref_nl.force(m.Kq, m.Kqq, q)),
                               rtol=1e-11)
    # both reduce to the design A at q = 0
    np.testing.assert_allclose(linearized_A(np.zeros(2 * n), pl, Linearization.SECANT), ss.A, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("first_order", [False, True])
def test_taylor4_transition_of_rotation(first_order):
    th = 0.3   # [[0, 1], [-1, 0]] is also the first-order matrix of q'' + q = 0 (om = 1)
    Phi = taylor4_transition(np.array([[0.0, 1.0], [-1.0, 0.0]]), th, first_order)
    c = 1 - th**2 / 2 + th**4 / 24
    s = th - th**3 / 6
    np.testing.assert_allclose(Phi, [[c, s], [-s, c]], rtol=1e-15)


def test_taylor4_transition_of_a_first_order_matrix_skips_only_zeros():
    """The structured products give the full products' transition to round-off (the skipped
    terms are exact zeros)."""
    rng = np.random.default_rng(3)
    n, dt = 16, 1e-4
    om = np.sort(rng.uniform(400.0, 6000.0, n))
    A = first_order_matrix(rng.standard_normal((n, n)) * np.outer(om, om), rng.standard_normal((n, n)) * 10.0, om)
    full, fast = taylor4_transition(A, dt), taylor4_transition(A, dt, True)
    np.testing.assert_allclose(fast, full, rtol=0.0, atol=1e-14 * np.abs(full).max())


def test_taylor4_transition_with_lag_states_skips_only_zeros():
    """With aerodynamic lag states appended (potential flow, N = 2n + n_a) the structured products
    (top n rows a scaled identity, the other N - n rows general) give the full products' transition;
    the n = N/2 split that ignores the lag states does not."""
    from panelflutter_cli.dynamics.linear import augmented_matrix
    rng = np.random.default_rng(5)
    n, na, dt = 6, 12, 1e-4
    om = np.sort(rng.uniform(400.0, 6000.0, n))
    A0 = first_order_matrix(rng.standard_normal((n, n)) * np.outer(om, om), rng.standard_normal((n, n)) * 10.0, om)
    A = augmented_matrix(A0, rng.uniform(100.0, 3000.0, na), rng.standard_normal((na, n)),
                         rng.standard_normal((n, na)) * 1e5)
    full, fast = taylor4_transition(A, dt), taylor4_transition(A, dt, True, n)
    np.testing.assert_allclose(fast, full, rtol=0.0, atol=1e-14 * np.abs(full).max())
    wrong = taylor4_transition(A, dt, True)
    assert np.abs(wrong - full).max() > 1e-6 * np.abs(full).max()


def test_propagate_covariance_is_the_symmetric_product():
    rng = np.random.default_rng(4)
    N = 32
    Phi, G = rng.standard_normal((N, N)), rng.standard_normal((N, N))
    P, Qd = G @ G.T, np.diag(rng.uniform(0.1, 1.0, N))
    got = propagate_covariance(Phi, P, Qd)
    assert np.array_equal(got, got.T)
    np.testing.assert_allclose(got, Phi @ P @ Phi.T + Qd, rtol=0.0, atol=1e-13 * np.abs(got).max())


@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_scalar_discrete_filter_closed_form(dt):
    # A = 0, C = 1: prior P- solves P^2 - Qd P - Qd Rd = 0 with Qd = Qe dt, Rd = Re/dt
    Qe, Re = 4.0, 0.25
    Qd, Rd = Qe * dt, Re / dt
    x, P = np.zeros(1), np.eye(1)
    for _ in range(int(20 / (np.sqrt(Qe / Re) * dt))):
        x, P, K = ekf_update(x, P, np.zeros(1), np.eye(1), np.array([[Rd]]))
        P = P + Qd
    Pm = 0.5 * (Qd + np.sqrt(Qd**2 + 4 * Qd * Rd))
    assert P[0, 0] == pytest.approx(Pm, rel=1e-10)
    assert K[0, 0] == pytest.approx(Pm / (Pm + Rd), rel=1e-10)
    # continuous limit: P- -> sqrt(Qe Re), K/dt -> sqrt(Qe/Re), error O(sqrt(dt)) in P- - P
    assert P[0, 0] == pytest.approx(np.sqrt(Qe * Re), rel=2 * np.sqrt(Qe / Re) * dt)


def linear_setup():
    m = random_model(n=2, nonlinear=False)
    ss = design_model(m, 20.0, 0.0, 0.01)
    Re = 1e-4 * measurement_noise(ss.C)
    return m, ss, build_plant(m, ss, nonlinear=False), np.eye(4), Re


def test_ekf_on_linear_plant_tends_to_continuous_kalman_gain():
    m, ss, pl, Qe, Re = linear_setup()
    Ke, P, _ = kalman(ss.A, ss.C, Qe, Re)
    errs = []
    for dt in (2e-4, 5e-5):
        ns = int(0.4 / dt)
        _, Pd, Kd = ekf_filter(pl, ss.C, Qe, Re, dt, np.zeros((ns, 2)), np.zeros((ns, 2)),
                               np.zeros(4), np.eye(4))
        errs.append(np.linalg.norm(Kd / dt - Ke) / np.linalg.norm(Ke))
    # measured: 3.2e-2 at dt = 2e-4, 8.1e-3 at dt = 5e-5 (first order in dt)
    assert errs[1] < 1.5e-2
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.25)


def test_ekf_on_linear_plant_equals_discrete_kalman_filter():
    m, ss, pl, Qe, Re = linear_setup()
    dt, ns = 1e-4, 600
    rng = np.random.default_rng(5)
    x = ss.to_scaled(np.array([1e-3, -5e-4, 0.0, 0.1]))
    xs, ys = [], []
    for _ in range(ns):                 # true trajectory (u = 0) and noisy charges
        xs.append(x)
        ys.append(ss.C @ x + 1e-7 * rng.normal(size=2))
        x = rk4_steps(x, np.zeros(2), dt, 1, pl)
    ys = np.array(ys)
    X, _, _ = ekf_filter(pl, ss.C, Qe, Re, dt, np.zeros((ns, 2)), ys, np.zeros(4), np.eye(4),
                         linearization="jacobian")
    # independent textbook discrete KF with Phi = 4th-order series of expm(A dt)
    Z = ss.A * dt
    Phi = np.eye(4) + Z + Z @ Z / 2 + Z @ Z @ Z / 6 + Z @ Z @ Z @ Z / 24
    xh, P, ref = np.zeros(4), np.eye(4), []
    for k in range(ns):
        S = ss.C @ P @ ss.C.T + Re / dt
        K = P @ ss.C.T @ np.linalg.inv(S)
        xh = xh + K @ (ys[k] - ss.C @ xh)
        P = (np.eye(4) - K @ ss.C) @ P
        ref.append(xh)
        xh, P = Phi @ xh, Phi @ P @ Phi.T + Qe * dt
    ref = np.array(ref)
    np.testing.assert_allclose(X, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    # and it tracks the plant: error from 100 % (x_hat0 = 0) to < 2 % of the state within 0.06 s
    assert np.linalg.norm(X[-1] - xs[-1]) < 2e-2 * np.linalg.norm(xs[-1])


def test_information_form_update_equals_joseph_update():
    from panelflutter_cli.control.ekf import ekf_update_info
    rng = np.random.default_rng(2)
    N, p = 6, 15                                   # more sensors than states
    L = rng.normal(size=(N, N))
    P = L @ L.T + np.eye(N)
    C = rng.normal(size=(p, N))
    Rd = np.diag(rng.uniform(0.5, 2.0, p))
    x, y = rng.normal(size=N), rng.normal(size=p)
    x1, P1, K1 = ekf_update(x, P, y, C, Rd)
    CtRi = np.linalg.solve(Rd, C).T
    x2, P2, K2 = ekf_update_info(x, P, y, C, CtRi, CtRi @ C)
    np.testing.assert_allclose(K2, K1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(P2, P1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(x2, x1, rtol=1e-9, atol=1e-12)
