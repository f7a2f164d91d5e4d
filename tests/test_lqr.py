"""LQR / Kalman gains: closed-form cases, python-control, the backward-error residual and its margin
on the real design models, the Newton-Kleinman step, and PBH diagnostics naming the modes that
the patches cannot reach."""
import dataclasses

import control as ct
import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from panelflutter_cli.control.design import design_gains
from panelflutter_cli.case import load_case
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.control.pbh import PBH_TOL, pbh_report
from panelflutter_cli.control.riccati import (EPS, RESIDUAL_MARGIN, RESIDUAL_TOL, kalman, kleinman_step, lqr,
                                              lyapunov_residual, measurement_noise, riccati_residual)
from panelflutter_cli.stages.modal import load_or_build_modal
from panelflutter_cli.control.statespace import design_model

from conftest import CONFIGS
from tests.regression.perturb import DESIGN_BUILDS, noisy_modal
from test_statespace import plate_like


def roundoff(n_states: int) -> float:
    """1000 N eps: the round-off scale of a backward-stable solve of an N-state problem that is not
    ill-conditioned (the Schur / Bartels-Stewart residual is c N eps with c small; measured <= 1.3 N eps
    below). The acceptance threshold `RESIDUAL_TOL` lies far above it."""
    return 1000.0 * max(int(n_states), 1) * EPS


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


def test_double_integrator_closed_form():
    # A = [[0, 1], [0, 0]], B = e2, Q = I, R = 1: S = [[sqrt 3, 1], [1, sqrt 3]], K = [1, sqrt 3]
    K, S, res = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), 1.0)
    r3 = np.sqrt(3.0)
    np.testing.assert_allclose(S, [[r3, 1.0], [1.0, r3]], rtol=1e-13)
    np.testing.assert_allclose(K, [[1.0, r3]], rtol=1e-13)
    assert res <= roundoff(2)


def known_solution_problem(N=8, m=3, seed=5):
    """A problem built around a chosen stabilising solution S*: A = A0 + G S* with A0 Hurwitz,
    Q = -(A^T S* + S* A - S* G S*), so that A - G S* = A0 and S* is the stabilising solution."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(N, N))
    S_star = X @ X.T / N + np.eye(N)
    B = rng.normal(size=(N, m))
    Y = rng.normal(size=(m, m))
    R = Y @ Y.T + np.eye(m)
    G = B @ np.linalg.solve(R, B.T)
    A0 = rng.normal(size=(N, N))
    A0 -= (np.linalg.eigvals(A0).real.max() + 1.0) * np.eye(N)
    A = A0 + G @ S_star
    Q = -(A.T @ S_star + S_star @ A - S_star @ G @ S_star)
    return A, B, 0.5 * (Q + Q.T), R, S_star


def test_known_solution_passes():
    A, B, Q, R, S_star = known_solution_problem()
    K, S, res = lqr(A, B, Q, R)
    print(f"backward error {res:.2e} = {res / (8 * EPS):.2f} N eps; "
          f"forward error {np.linalg.norm(S - S_star) / np.linalg.norm(S_star):.2e}")
    assert res <= roundoff(8)
    np.testing.assert_allclose(S, S_star, rtol=1e-9, atol=1e-9 * np.abs(S_star).max())
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ S_star), rtol=1e-9, atol=1e-9)


def test_kleinman_step_converges_quadratically():
    A, B, Q, R, S_star = known_solution_problem()
    rng = np.random.default_rng(1)
    E = rng.normal(size=S_star.shape)
    E = (E + E.T) / np.linalg.norm(E + E.T)
    nS = np.linalg.norm(S_star)
    errs = []
    for d in (1e-2, 1e-3, 1e-4):
        S1, lyap = kleinman_step(A, B, Q, R, S_star + d * nS * E)
        assert lyap <= roundoff(8)                  # the Lyapunov solve itself is at round-off
        errs.append(np.linalg.norm(S1 - S_star) / nS)
    print("relative errors after one step for 1e-2, 1e-3, 1e-4:", errs)
    # Newton: error_1 = O(error_0^2), so 10x smaller error_0 -> ~100x smaller error_1
    assert errs[0] / errs[1] > 50 and errs[1] / errs[2] > 50
    assert all(e <= 10 * d**2 for e, d in zip(errs, (1e-2, 1e-3, 1e-4)))   # measured 1.4 d^2
    # a non-stabilising iterate has no Newton-Kleinman step
    assert np.linalg.eigvals(A).real.max() > 0
    assert kleinman_step(A, B, Q, R, np.zeros_like(S_star))[0] is None


def test_lyapunov_residual_closed_form():
    # F = -I, W = 2 I: X = I exactly
    F, W = -np.eye(3), 2 * np.eye(3)
    assert lyapunov_residual(F, np.eye(3), W) == 0.0
    assert lyapunov_residual(F, 1.1 * np.eye(3), W) == pytest.approx(0.2 / (1.1 + 1.1 + 2.0), rel=1e-14)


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


def test_residual_measure_scale_invariant():
    """Scaling Q and R together, the states, the inputs, or rotating the states changes the
    backward-error residual by round-off only (evaluated on a perturbed S, residual ~1e-6)."""
    rng = np.random.default_rng(3)
    N, m = 6, 2
    A = rng.normal(size=(N, N))
    B = rng.normal(size=(N, m))
    X, Y = rng.normal(size=(N, N)), rng.normal(size=(m, m))
    Q, R = X @ X.T, Y @ Y.T + np.eye(m)
    _, S, _ = lqr(A, B, Q, R)
    E = rng.normal(size=(N, N))
    Sp = S + 1e-6 * np.linalg.norm(S) * (E + E.T)
    rho = riccati_residual(A, B, Q, R, Sp)
    assert 1e-8 < rho < 1e-4                        # far above round-off, so invariance is testable
    a = 1e3 / 7
    U, _ = np.linalg.qr(rng.normal(size=(N, N)))
    variants = {                                     # (A, B, Q, R, S) of the transformed problem
        "Q, R x a": (A, B, a * Q, a * R, a * Sp),
        "states x -> a x": (A, a * B, Q / a**2, R, Sp / a**2),
        "inputs u -> u / a": (A, a * B, Q, a**2 * R, Sp),
        "states rotated": (U @ A @ U.T, U @ B, U @ Q @ U.T, R, U @ Sp @ U.T),
    }
    for name, (A2, B2, Q2, R2, S2) in variants.items():
        assert riccati_residual(A2, B2, Q2, R2, S2) == pytest.approx(rho, rel=1e-8), name
        _, S2_solved, res2 = lqr(A2, B2, Q2, R2)      # the solver's own residual stays at round-off
        assert res2 <= roundoff(N), name
    # the same for the filter equation (duality: A^T, C^T)
    C = rng.normal(size=(3, N))
    Ke, P, res_e = kalman(A, C, Q, np.eye(3))
    Ke2, P2, res_e2 = kalman(A, C, a * Q, a * np.eye(3))
    np.testing.assert_allclose(P2, a * P, rtol=1e-9)
    np.testing.assert_allclose(Ke2, Ke, rtol=1e-9)
    assert max(res_e, res_e2) <= roundoff(N)


def test_plate_like_residual_after_scaling():
    m = plate_like(n=16, n_patch=6)
    ss = design_model(m, 400.0, 0.0, 0.01)
    tol = roundoff(32)
    K, S, res = lqr(ss.A, ss.B, ss.Q, 1e-6)
    assert res <= tol
    assert np.linalg.eigvals(ss.A - ss.B @ K).real.max() < 0
    Re = measurement_noise(ss.C)
    Ke, P, res_e = kalman(ss.A, ss.C, np.eye(32), Re)
    # weak sensing of 32 states by 6 sensors: ||P|| ~ 2e5, so ||P A|| / ||Q_e|| ~ 1e9: the former
    # ||ARE|| / ||Q_e|| put round-off at ~1e-7 (and tripped its 1e-6 at 1.5e-6 on another machine);
    # the backward error is N eps-level (measured 1.3 N eps after the Newton step)
    print(f"LQR {res:.2e}, Kalman {res_e:.2e} = {res_e / (32 * EPS):.2f} N eps (tol {tol:.1e})")
    assert res_e <= tol
    den = sum(np.linalg.norm(X) for X in (ss.A @ P, P @ ss.A.T, np.eye(32)))
    assert den / np.linalg.norm(np.eye(32)) > 1e6          # why the old measure saw round-off as error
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


# ----------------------------------------------------------------------------- PBH diagnostics

MN = np.array([[1, 1], [2, 1], [1, 2], [2, 2]])


def second_order(zeta, reach):
    """Modal design model in the layout of `design_model` (states [omega q, q']), M = I,
    K = omega^2, damping 2 zeta omega; an input / output per mode only where ``reach`` is True."""
    om = np.array([100.0, 250.0, 260.0, 400.0])
    n = om.size
    A = np.block([[np.zeros((n, n)), np.diag(om)], [-np.diag(om), -np.diag(2 * np.asarray(zeta) * om)]])
    Bv = np.diag(np.asarray(reach, float))[:, np.asarray(reach)]
    B = np.vstack([np.zeros_like(Bv), Bv])
    return A, B, B.T.copy()


@pytest.mark.parametrize("bad,family,layout", [(2, "n even", "mirror-symmetric about y = b/2"),
                                               (1, "m even", "mirror-symmetric about x = a/2")])
def test_uncontrollable_unstable_mode_is_named(bad, family, layout):
    zeta = [0.01] * 4
    zeta[bad] = -0.02                                 # this mode is unstable
    fam_col = 1 if family.startswith("n") else 0
    reach = MN[:, fam_col] % 2 == 1                   # inputs / outputs reach only the odd family
    A, B, C = second_order(zeta, reach)
    label = f"({MN[bad, 0]},{MN[bad, 1]})"
    with pytest.raises(NumericalError, match="no stabilising") as exc:
        lqr(A, B, np.eye(8), 1.0, mode_labels=MN)
    msg = str(exc.value)
    print(msg)
    assert label in msg and "cannot be controlled" in msg
    assert f"family {family}" in msg and layout in msg
    with pytest.raises(NumericalError, match="cannot be observed") as exc:
        kalman(A, C, np.eye(8), 1.0, mode_labels=MN)
    assert label in str(exc.value) and f"family {family}" in str(exc.value)
    # typed report
    rep = pbh_report(A, B, C, MN)
    assert [c.label for c in rep.uncontrollable] == [label] == [c.label for c in rep.unobservable]
    assert family in rep.uncontrollable[0].families
    assert rep.input_share[family] == 0.0 and rep.output_share[family] == 0.0
    # the same mode stable: stabilisable and detectable, the design goes through
    A_ok, B_ok, C_ok = second_order([0.01] * 4, reach)
    assert lqr(A_ok, B_ok, np.eye(8), 1.0, mode_labels=MN)[2] <= roundoff(8)
    assert kalman(A_ok, C_ok, np.eye(8), 1.0, mode_labels=MN)[2] <= roundoff(8)


def test_pbh_margin_relative():
    """The margin is 0 for an unreachable mode and unchanged by time and input scaling."""
    zeta = [0.01, -0.02, -0.02, 0.01]
    A, B, _ = second_order(zeta, [True, True, False, True])
    rep = pbh_report(A, B, None, MN)
    m = {c.label: c.ctrb for c in rep.critical}
    assert set(m) == {"(2,1)", "(1,2)"}
    assert m["(1,2)"] <= 1e-15 and m["(2,1)"] > 1e-3
    rep2 = pbh_report(1e3 * A, 1e6 * B, None, MN)
    for c in rep2.critical:
        assert c.ctrb == pytest.approx(m[c.label], rel=1e-9, abs=1e-15)


# ----------------------------------------------------------------------------- real design models

N_QUICK = 6
LE = [N_QUICK * j for j in range(1, 5)]             # first column, rows 1..4: symmetric about y = b/2
TE = [N_QUICK - 1 + N_QUICK * j for j in range(1, 5)]


@pytest.fixture(scope="module")
def le_te_quick(tmp_path_factory):
    """LE/TE self-sensing patches on a 6 x 6 mesh, modes (1,1)..(3,3) (as tests/test_control_model.py)."""
    spec = f"{{name: LE, cells: {LE}}}, {{name: TE, cells: {TE}}}"
    case = load_case(CONFIGS / "isotropic_piezo_le_te.yaml",
                     [f"mesh.nx={N_QUICK}", f"mesh.ny={N_QUICK}", "modes.count=9", "modes.mn_max=[3,3]",
                      f"piezo.patches=[{spec}]"])
    model, _, _ = load_or_build_modal(case, tmp_path_factory.mktemp("cache"))
    even = np.nonzero(model.mn[:, 1] % 2 == 0)[0]
    k = np.ix_(even, even)
    # independent reference: the flutter boundary of the n-even modes on their own
    sub = dataclasses.replace(model, M=model.M[k], K=model.K[k], Cs=model.Cs[k], G=model.G[k], Ax=model.Ax[k],
                              Ay=model.Ay[k], Kq=model.Kq[np.ix_(even, even, even)],
                              Kqq=model.Kqq[np.ix_(even, even, even, even)], Bv=model.Bv[even],
                              Cq=model.Cq[:, even], omega=model.omega[even], mn=model.mn[even],
                              w_modes=model.w_modes[:, even])
    return dict(model=model, lam_cr=flutter_boundary(model, 0.0, 0.01).lambda_cr,
                lam_even=flutter_boundary(sub, 0.0, 0.01).lambda_cr)


def test_le_te_above_n_even_flutter_names_the_family(le_te_quick):
    model, lam_even = le_te_quick["model"], le_te_quick["lam_even"]
    assert lam_even > le_te_quick["lam_cr"]
    d = design_gains(model, 0.97 * lam_even, 0.0, 0.01, [0, 1], "charge")   # below: a design exists
    assert max(d.lqr_residual, d.kalman_residual) <= roundoff(18)
    with pytest.raises(NumericalError, match="no stabilising") as exc:
        design_gains(model, 1.03 * lam_even, 0.0, 0.01, [0, 1], "charge")
    msg = str(exc.value)
    print(f"lambda_cr {le_te_quick['lam_cr']:.1f}, n-even flutter {lam_even:.1f}: {msg}")
    assert "cannot be controlled by the actuators" in msg
    assert "family n even" in msg and "mirror-symmetric about y = b/2" in msg
    assert any(f"({m},2)" in msg for m in (1, 2, 3))
    assert "scale the states" not in msg


def design_spread(model, points, act, sens, re_mode="diag"):
    """Backward-error residuals of LQR and Kalman at each (lambda, yaw), 1 and 2 BLAS threads,
    unperturbed and with the modal matrices perturbed by 1e-13 relative (two seeds)."""
    out = []
    for lam, yaw in points:
        for threads in (1, 2):
            for rel, seed in ((0.0, 0), (1e-13, 1), (1e-13, 2)):
                m = noisy_modal(model, rel, seed)
                with threadpool_limits(threads, "blas"):
                    d = design_gains(m, lam, yaw, 0.01, act, sens, r=1.0, re_mode=re_mode)
                rep = pbh_report(d.ss.A, d.ss.B, d.ss.C, m.mn)
                out.append((d.lqr_residual, d.kalman_residual,
                            min([c.ctrb for c in rep.critical] + [c.obsv for c in rep.critical] + [1.0])))
    return np.array(out)


def test_residual_margin_on_quick_le_te_model(le_te_quick):
    model, lc, le = le_te_quick["model"], le_te_quick["lam_cr"], le_te_quick["lam_even"]
    N = 2 * model.n
    r = design_spread(model, [(0.0, 0.0), (1.2 * lc, 0.0), (0.97 * le, 0.0)], [0, 1], "charge")
    worst = r[:, :2].max()
    print(f"worst residual {worst:.2e} = {worst / (N * EPS):.2f} N eps; tol {roundoff(N):.1e}; "
          f"least PBH margin of an unstable mode {r[:, 2].min():.2e}")
    assert worst <= roundoff(N) / 30           # measured 0.6-1.0 N eps; the solver-quality bound
    #                                                 (1000 N eps) is 1000x above; asserted at 33 N eps
    assert r[:, 2].min() > 1e3 * PBH_TOL            # controllable modes sit far above the PBH tolerance


@pytest.mark.slow
def test_residual_margin_on_real_design_models(tmp_path):
    """The round-off of the paper's designs (the solver-quality bound 1000 N eps; the acceptance threshold
    `RESIDUAL_TOL` is measured in `test_residual_threshold_sits_in_the_gap_between_round_off_and_failure`): full LE/TE case (10 x 10, 16 modes) at lambdas up to
    the n-even flutter, the all-cells composite and isotropic placement models at lambda 800, and
    the composite case with its displacement sensors at 1.2 and 1.6 lambda_cr, yaw 0 / 45 / 90."""
    from panelflutter_cli.control.config import io_plan
    le_case = load_case(CONFIGS / "isotropic_piezo_le_te.yaml")
    mle, _, _ = load_or_build_modal(le_case, tmp_path)
    r = [design_spread(mle, [(lam, 0.0) for lam in (0.0, 300.0, 500.0, 600.0, 800.0, 1000.0, 1040.0)],
                       [0, 1], "charge")]
    for cfg, yaws in (("composite_rect_piezo.yaml", (0.0, 45.0, 90.0)), ("isotropic_square_piezo.yaml", (0.0, 45.0))):
        c = load_case(CONFIGS / cfg)
        m, _, _ = load_or_build_modal(c, tmp_path)
        r.append(design_spread(m, [(800.0, y) for y in yaws], None, "charge", c.placement.re_mode))
        if cfg.startswith("composite"):      # the case's own estimator: three displacement sensors
            _, sens = io_plan(m, c)
            pts = [(f * flutter_boundary(m, y, 0.01).lambda_cr, y) for y in yaws for f in (1.2, 1.6)]
            r.append(design_spread(m, pts, None, sens))
    r = np.vstack(r)
    worst = r[:, :2].max()
    print(f"{len(r)} designs: worst residual {worst:.2e} = {worst / (32 * EPS):.2f} N eps "
          f"(tol {roundoff(32):.1e}); least PBH margin {r[:, 2].min():.2e}")
    assert worst <= roundoff(32) / 30          # measured 0.6-0.8 N eps: 1300x below the solver-quality
    #                                                 bound (asserted at 33 N eps)
    assert r[:, 2].min() > 1e3 * PBH_TOL           # measured 0.029


def _filter_residuals(model, lam, re_scale):
    """Kalman backward errors of the LE/TE charge-sensing filter at ``lambda``: the bare Schur solve
    (PBH refusal bypassed; infinite where it finds no finite solution) and, where a design exists, ``kalman``'s, with K_e, over 1 and 2 BLAS
    threads and two 1e-13 perturbations of the modal matrices."""
    from scipy.linalg import solve_continuous_are
    out = []
    for threads, rel, seed in DESIGN_BUILDS:
        m = noisy_modal(model, rel, seed)
        with threadpool_limits(threads, "blas"):
            ss = design_model(m, lam, 0.0, 0.01, [0, 1], "charge")
            N = ss.A.shape[0]
            Re = measurement_noise(ss.C) * re_scale
            try:
                P0 = solve_continuous_are(ss.A.T, ss.C.T, np.eye(N), Re)
                schur = riccati_residual(ss.A.T, ss.C.T, np.eye(N), Re, 0.5 * (P0 + P0.T))
            except np.linalg.LinAlgError:        # no finite solution found: residual counted as infinite
                schur = float("inf")
            try:
                Ke, _, res = kalman(ss.A, ss.C, np.eye(N), Re, tol=1.0)
            except NumericalError:
                Ke, res = None, float("nan")
        out.append((schur, res, Ke))
    return out


def test_residual_threshold_sits_in_the_gap_between_round_off_and_failure(le_te_quick):
    """`RESIDUAL_TOL` separates the round-off of accurate designs, fast filters included (R_e x 1e-8),
    from the residual of an equation without a stabilising solution (past the n-even flutter, which
    the y-symmetric patches cannot observe) by more than `RESIDUAL_MARGIN` on each side; the accepted
    fast-filter gains agree between builds (BLAS threads, 1e-13 perturbations) to round-off."""
    model, lc, le = le_te_quick["model"], le_te_quick["lam_cr"], le_te_quick["lam_even"]
    accurate, spread = [], []
    for re_scale in (1.0, 1e-6, 1e-7, 1e-8):
        for lam in (1.02 * lc, 1.3 * lc, 0.97 * le):
            rows = _filter_residuals(model, lam, re_scale)
            accurate += [r[1] for r in rows]
            spread += [np.linalg.norm(r[2] - rows[0][2]) / np.linalg.norm(rows[0][2]) for r in rows[1:]]
    failed = [r[0] for f in (1.03, 1.2) for re_scale in (1.0, 1e-8)
              for r in _filter_residuals(model, f * le, re_scale)]
    print(f"accurate designs: worst {max(accurate):.2e} (threshold {RESIDUAL_TOL:.1e} / {RESIDUAL_TOL / max(accurate):.0f}); "
          f"K_e spread {max(spread):.1e}; no solution: least {min(failed):.2e} ({min(failed) / RESIDUAL_TOL:.0f} x threshold)")
    assert max(accurate) <= RESIDUAL_TOL / RESIDUAL_MARGIN
    assert min(failed) >= RESIDUAL_TOL * RESIDUAL_MARGIN
    assert max(spread) <= 1e-10


def test_a_design_near_the_threshold_is_reported(le_te_quick):
    """With the threshold set at the design's own residual the design is accepted with a SanityWarning;
    set 10x below, it is refused with an error that says the refusal is near round-off."""
    from panelflutter_cli.notices import SanityWarning
    model, lc = le_te_quick["model"], le_te_quick["lam_cr"]
    ss = design_model(model, 1.3 * lc, 0.0, 0.01, [0, 1], "charge")
    N = ss.A.shape[0]
    Re = measurement_noise(ss.C) * 1e-8
    _, _, res = kalman(ss.A, ss.C, np.eye(N), Re)
    with pytest.warns(SanityWarning, match="near round-off"):
        kalman(ss.A, ss.C, np.eye(N), Re, tol=1.01 * res)
    with pytest.raises(NumericalError, match="a refusal near round-off"):
        kalman(ss.A, ss.C, np.eye(N), Re, tol=0.1 * res)
    with pytest.raises(NumericalError) as exc:
        kalman(ss.A, ss.C, np.eye(N), Re, tol=res / (10 * RESIDUAL_MARGIN))
    assert "near round-off" not in str(exc.value)
