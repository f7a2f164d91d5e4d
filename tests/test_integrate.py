"""Tests of the compiled modal integrators against exact solutions and scipy."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipk

from panelflutter_cli.rom.forces import CubicForce
from panelflutter_cli.dynamics.integrate import (ModalODE, default_dt, integrate, integrate_adaptive,
                                        integrate_fixed)


def zero_cubic(n):
    return CubicForce.from_tensors(np.zeros((n, n, n)), np.zeros((n, n, n, n)))


# damped oscillator  m q'' + 2 z w m q' + w^2 m q = 0,  q(0) = a, q'(0) = 0
M0, W, Z, A0 = 0.7, 300.0, 0.03, 1e-3


def damped_ode():
    return ModalODE.from_matrices([[M0]], [[2 * Z * W * M0]], [[W * W * M0]], zero_cubic(1))


def damped_exact(t):
    wd = W * np.sqrt(1 - Z * Z)
    e = np.exp(-Z * W * t)
    q = A0 * e * (np.cos(wd * t) + Z * W / wd * np.sin(wd * t))
    v = -A0 * e * (W * W / wd) * np.sin(wd * t)
    return np.stack([q, v], axis=1)


def test_rk4_order_on_damped_oscillator():
    ode = damped_ode()
    errs = []
    dts = [4e-4, 2e-4, 1e-4]
    for dt in dts:
        r = integrate_fixed(ode, [A0, 0.0], 0.2, dt=dt)
        assert r.success and r.status == 0
        errs.append(np.abs(r.x[:, 0] - damped_exact(r.t)[:, 0]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.3), orders
    assert errs[-1] < 2e-7 * A0  # w dt = 0.03: (w dt)^4 / 120 * w t ~ 4e-8


def test_dopri5_error_in_tolerance_units():
    ode = damped_ode()
    rtol = 1e-8
    atol = np.array([1e-12, 1e-12 * W])
    r = integrate_adaptive(ode, [A0, 0.0], 0.2, rtol=rtol, atol=atol)
    assert r.success
    ex = damped_exact(r.t)
    err = np.abs(r.x - ex) / (atol + rtol * np.abs(ex))
    # global error over ~9 periods, in units of the local tolerance
    assert err.max() < 50, err.max()
    assert r.t[-1] == 0.2
    assert r.nfev < 6 * r.nsteps + 50 + 1


def test_record_every_and_exact_end_time():
    ode = damped_ode()
    r = integrate_fixed(ode, [A0, 0.0], 0.1, dt=1e-4, record_every=10)
    assert r.t.shape == (101,) and r.x.shape == (101, 2)
    assert r.t[-1] == pytest.approx(0.1, rel=1e-14)
    np.testing.assert_allclose(np.diff(r.t), 1e-3, rtol=1e-9)


def duffing_ode(w, g, m=1.3):
    Kqq = np.full((1, 1, 1, 1), m * w * w * g)
    cf = CubicForce.from_tensors(np.zeros((1, 1, 1)), Kqq)
    return ModalODE.from_matrices([[m]], [[0.0]], [[m * w * w]], cf)


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_duffing_period_and_energy(method):
    # q'' + w^2 (q + g q^3) = 0, q(0) = a: T = 4 K(m) / (w sqrt(1 + g a^2)), m = g a^2 / (2 (1 + g a^2))
    w, g, a = 500.0, 1e6, 2e-3  # g a^2 = 4: strongly nonlinear
    mpar = g * a * a / (2 * (1 + g * a * a))
    T = 4 * ellipk(mpar) / (w * np.sqrt(1 + g * a * a))
    ode = duffing_ode(w, g)
    nper = 10
    if method == "rk4":
        r = integrate(ode, [a, 0.0], nper * T, method="rk4", dt=T / 2000)
    else:
        r = integrate(ode, [a, 0.0], nper * T, method="dopri5", rtol=1e-12,
                      atol=[1e-16, 1e-16 * w])
    assert r.success
    q, v = r.x[:, 0], r.x[:, 1]
    E = 0.5 * v**2 + w * w * (0.5 * q**2 + 0.25 * g * q**4)
    assert np.abs(E / E[0] - 1).max() < 1e-10  # seen: 4e-12 (rk4), 8e-12 (dopri5)
    # after exactly nper exact periods the state returns to (a, 0); a period error dT
    # shows as |v| ~ 2 pi nper (dT/T) * (a w_eff), so this bounds dT/T to 1e-9
    w_eff = 2 * np.pi / T
    assert abs(q[-1] / a - 1) < 1e-9
    assert abs(v[-1]) / (a * w_eff) / (2 * np.pi * nper) < 1e-9  # seen: 5e-12, 1e-12


def random_system(n, seed):
    """Stable random modal system with a stiffening cubic derived from a quartic potential."""
    rng = np.random.default_rng(seed)
    omega = np.sort(rng.uniform(100, 2000, n))
    B = rng.standard_normal((n, n)) * 0.1 + np.eye(n)
    M = B @ B.T
    K = B @ np.diag(omega**2) @ B.T
    K = K + 0.05 * np.abs(K).max() * rng.standard_normal((n, n)) * 0.1  # non-symmetric aero-like part
    C = 0.02 * (M @ np.diag(omega))
    a_vec = rng.standard_normal((3 * n, n))
    c = rng.uniform(0.5, 1.0, 3 * n) * omega.max() ** 2 * 1e3
    Kqq = np.einsum("k,kr,ks,kt,ku->rstu", c, a_vec, a_vec, a_vec, a_vec) / (3 * n)
    Kq = 1e1 * omega.max() ** 2 * rng.standard_normal((n, n, n)) / n
    return M, C, K, Kq, Kqq


def test_agrees_with_solve_ivp_dop853_six_modes():
    n = 6
    M, C, K, Kq, Kqq = random_system(n, 3)
    ode = ModalODE.from_matrices(M, C, K, CubicForce.from_tensors(Kq, Kqq))
    rng = np.random.default_rng(4)
    x0 = np.concatenate([2e-3 * rng.standard_normal(n), np.zeros(n)])

    def rhs_full(t, x):
        q, v = x[:n], x[n:]
        f = np.einsum("rst,s,t->r", Kq, q, q) + np.einsum("rstu,s,t,u->r", Kqq, q, q, q)
        return np.concatenate([v, np.linalg.solve(M, -C @ v - K @ q - f)])

    t_end = 0.02
    ref = solve_ivp(rhs_full, (0, t_end), x0, method="DOP853", rtol=1e-10, atol=1e-14,
                    dense_output=True)
    assert ref.success
    # the numpy rhs of the ODE equals the full-tensor rhs
    np.testing.assert_allclose(ode.rhs(0, x0), rhs_full(0, x0), rtol=1e-10,
                               atol=1e-12 * np.abs(rhs_full(0, x0)).max())
    rtol = 1e-10
    scale = np.abs(ref.y).max(axis=1)
    atol = 1e-12 * scale  # per-component, relative to each component's size
    ra = integrate_adaptive(ode, x0, t_end, rtol=rtol, atol=atol)
    rf = integrate_fixed(ode, x0, t_end, dt=default_dt(ode, 0.02))
    # adaptive: global error within 1e-8 of each component's scale; RK4 at
    # dt omega_max = 0.02 (about 5 periods, local error ~ 0.02^5/120 per step): 1e-7
    for r, tol in ((ra, 1e-8), (rf, 1e-7)):
        assert r.success
        xr = ref.sol(r.t).T
        err = np.abs(r.x - xr) / scale
        assert err.max() < tol, err.max()


def test_guard_bound_stops_with_finite_state():
    # unstable linear system q'' - w^2 q = 0 grows like cosh(w t)
    ode = ModalODE.from_matrices([[1.0]], [[0.0]], [[-1e4]], zero_cubic(1))
    for method in ("rk4", "dopri5"):
        r = integrate(ode, [1e-6, 0.0], 10.0, method=method, q_bound=1e-1)
        assert not r.success and r.status == 1
        assert np.all(np.isfinite(r.x)) and np.isfinite(r.x_final).all()
        assert abs(r.x_final[0]) > 1e-1
        t_cross = np.arccosh(1e5) / 100.0
        assert r.t[-2] < t_cross * (1 + 1e-3) < r.t_final * (1 + 2e-3)
        assert r.t[-1] == r.t_final


def test_guard_nonfinite_stops_with_finite_state():
    # softening cubic q'' + q - 1e6 q^3 = 0 escapes to infinity in finite time
    cf = CubicForce.from_tensors(np.zeros((1, 1, 1)), np.full((1, 1, 1, 1), -1e6))
    ode = ModalODE.from_matrices([[1.0]], [[0.0]], [[1.0]], cf)
    r = integrate_fixed(ode, [0.1, 0.0], 10.0, dt=1e-3)
    assert r.status == 2 and not r.success
    assert np.all(np.isfinite(r.x)) and np.all(np.isfinite(r.x_final))
    assert r.t_final < 1.0


def test_bad_inputs_raise():
    ode = damped_ode()
    with pytest.raises(ValueError, match="x0"):
        integrate_fixed(ode, [1.0], 1.0)
    with pytest.raises(ValueError, match="dt"):
        integrate_fixed(ode, [1.0, 0.0], 1.0, dt=-1.0)
    with pytest.raises(ValueError, match="method"):
        integrate(ode, [1.0, 0.0], 1.0, method="euler")


def test_default_dt_resolves_highest_mode():
    ode = damped_ode()
    assert default_dt(ode) * W == pytest.approx(0.5, rel=1e-9)
