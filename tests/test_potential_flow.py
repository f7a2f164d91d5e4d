"""Linearised supersonic potential flow (panelflutter_cli/aero): the forces against the exact 2D theory,
their convergence (quadrature and FE mesh), the rational fit and its lag states against the p-k method,
the piston-theory limit at high Mach number, single-mode flutter, and the CLI contract.

Numbers quoted in the tolerances were measured with these settings (docs/potential_flow.md).
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from panelflutter_cli.aero.flutter import boundary_at_speed, interpolant, mode_share, pk_roots, unstable_roots
from panelflutter_cli.aero.gaf import Resolution, gaf_operator
from panelflutter_cli.aero.kernel import Panel
from panelflutter_cli.aero.model import AeroSettings, PotentialFlow, tabulate, with_aero
from panelflutter_cli.aero.rfa import fit_roger
from panelflutter_cli.aero.shapes import sine_shapes, spline_shapes
from panelflutter_cli.case import load_case
from panelflutter_cli.cli.main import cli
from panelflutter_cli.dynamics.integrate import ModalODE, integrate_fixed
from panelflutter_cli.dynamics.linear import flutter_boundary, state_matrix
from panelflutter_cli.rom.build import build_modal_model
from panelflutter_cli.rom.forces import CubicForce
from panelflutter_cli.stages.base import stage_blas
from tests.reference.potential_2d import gaf_2d, strip_shapes

from conftest import CONFIGS

C0 = 340.294          # sea-level speed of sound [m/s] (the study's flight condition)


@pytest.mark.parametrize("mach, tol", [(1.2, 1e-3), (2.0, 5e-5)])
def test_forces_of_a_wide_panel_tend_to_the_exact_2d_theory(mach, tol):
    """3D source integral on panels of width B = 8, 16 chords with the span shape sin(pi y / B): per unit
    span the forces tend to the exact 2D theory as B^-2 (the span curvature), and Richardson's
    extrapolation in B^-2 meets it within tol (measured 2.5e-4 at M = 1.2, 1.2e-5 at M = 2)."""
    m = (1, 2, 3)
    ks = (0.0, 0.5, 2.0)
    Q = {}
    with stage_blas():
        for B in (8.0, 16.0):
            op = gaf_operator(Panel(B, 0.0, mach), strip_shapes(m, B), TEST_RULE)
            Q[B] = np.stack([op(k) / (B / 2) for k in ks])
    ref = np.stack([gaf_2d(k, mach, m) for k in ks])
    scale = np.abs(ref).max(axis=(1, 2))
    err = {B: (np.abs(Q[B] - ref).max(axis=(1, 2)) / scale).max() for B in Q}
    rate = np.log(err[8.0] / err[16.0]) / np.log(2.0)
    assert 1.7 < rate < 2.2, (err, rate)                    # measured 1.92 (M = 1.2), 1.97 (M = 2)
    rich = (4.0 * Q[16.0] - Q[8.0]) / 3.0
    assert (np.abs(rich - ref).max(axis=(1, 2)) / scale).max() < tol


@pytest.mark.parametrize("mach", [1.2, 2.0, 3.0])
def test_2d_reference_has_the_quasi_steady_limit(mach):
    """The exact 2D forces: Ackeret's steady forces at k = 0 and the damping factor (M^2-2)/(M^2-1) of the
    first-order expansion in k (the classical quasi-steady supersonic theory); measured 4e-8."""
    m = (1, 2, 3)
    beta = np.sqrt(mach**2 - 1)
    A = np.array([[0.0 if (r + s) % 2 == 0 else 2 * r * s / (r * r - s * s) for s in m] for r in m])
    np.testing.assert_allclose(gaf_2d(0.0, mach, m), (2 / beta) * A, atol=1e-12)
    eps = 1e-4
    d = (gaf_2d(eps, mach, m) - gaf_2d(-eps, mach, m)) / (2 * eps)
    expect = (2 / beta) * 1j * (mach**2 - 2) / (mach**2 - 1) * 0.5 * np.eye(3)
    assert np.abs(d - expect).max() < 1e-6 * np.abs(expect).max()


#: The quadrature of the tests: coarser than the default of AeroSettings (24, 12, 18, 1/6), to keep them fast.
TEST_RULE = Resolution(16, 8, 12, 0.25)


@pytest.mark.parametrize("yaw", [0.0, 45.0])
def test_quadrature_converges(yaw):
    """The forces of the nine modes (1..3, 1..3) of the square at M = 1.2, k up to 3, against a rule 1.5 x
    as fine: the error falls with the resolution and is below 2e-2 at the tests' rule."""
    mn = [(m, n) for m in (1, 2, 3) for n in (1, 2, 3)]
    sh = sine_shapes(mn, 1.0)
    panel = Panel(1.0, yaw, 1.2)
    ks = (0.0, 1.0, 3.0)
    with stage_blas():
        ref = gaf_operator(panel, sh, TEST_RULE.scaled(1.5)).table(ks)
        errs = [np.abs(gaf_operator(panel, sh, TEST_RULE.scaled(f)).table(ks) - ref).max() / np.abs(ref).max()
                for f in (0.5, 0.75, 1.0)]
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[2] < 2e-2, errs


def _aligned_reference(model):
    """The sine modes of ``model.mn`` with the signs of the FE modes (compared at their largest node)."""
    ex = sine_shapes(model.mn, 1.0)
    i = np.argmax(np.abs(model.w_modes), axis=0)
    sgn = np.array([np.sign(model.w_modes[i[r], r] * ex(model.nodes[i[r]][None] / model.a)[0][0, r])
                    for r in range(model.n)])
    return ex, np.diag(sgn)


def test_forces_of_the_fe_modes_converge_with_the_mesh():
    """Forces of the FE modes (bicubic spline of the nodal values) against those of the exact sine modes,
    square panel, M = 1.5, yaw 0, modes (1,1) and (2,1), on the meshes 8, 12, 16, 24 (whose nodes hold the
    modes' peaks, where the FE modes are normalised): the error falls faster than h^2.5 (least-squares
    rate; measured 3.7, errors 2.4e-3 ... 5.4e-5)."""
    errs = []
    meshes = (8, 12, 16, 24)
    with stage_blas():
        for nx in meshes:
            case = load_case(CONFIGS / "isotropic_square.yaml",
                             [f"mesh.nx={nx}", f"mesh.ny={nx}", "modes.count=2", "modes.mn_max=[2,1]"])
            model, _ = build_modal_model(case)
            panel = Panel(1.0, 0.0, 1.5)
            ex, S = _aligned_reference(model)
            op = gaf_operator(panel, spline_shapes(model.nodes, model.w_modes, model.a), TEST_RULE)
            ref_op = gaf_operator(panel, ex, TEST_RULE)
            ref = np.stack([S @ ref_op(k) @ S for k in (0.0, 1.0)])
            got = np.stack([op(k) for k in (0.0, 1.0)])
            errs.append(np.abs(got - ref).max() / np.abs(ref).max())
    rate = np.polyfit(np.log(1.0 / np.array(meshes)), np.log(errs), 1)[0]
    assert rate > 2.5, (errs, rate)
    assert errs[-1] < 1e-4, errs


@pytest.fixture(scope="module")
def square9():
    """The SS aluminium square, 12 x 12 mesh, the nine modes (1,1)..(3,3)."""
    case = load_case(CONFIGS / "isotropic_square.yaml", ["modes.count=9", "modes.mn_max=[3,3]"])
    with stage_blas():
        return build_modal_model(case)[0]


def _tab(model, mach, ua, yaw=0.0):
    st = AeroSettings(1.2 * float(model.omega.max()) / ua, n_k=20)
    return tabulate(model, mach, yaw, AeroSettings(st.k_max, n_k=20, resolution=st.resolution.scaled(0.75)))


def test_rational_fit_reproduces_the_table():
    """Roger's fit of the square's forces at M = 1.5 meets the 1 % tolerance with at most 8 roots, and the
    error falls as roots are added (measured 12 % / 4.1 % / 0.77 % with 2 / 4 / 8 roots)."""
    mn = [(m, n) for m in (1, 2, 3) for n in (1, 2, 3)]
    k = 3.0 * (np.arange(24) / 23) ** 1.5
    with stage_blas():
        Q = gaf_operator(Panel(1.0, 0.0, 1.5), sine_shapes(mn, 1.0), TEST_RULE).table(k)
        errs = [fit_roger(k, Q, nl).max_error for nl in (2, 4, 8)]
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[2] < 0.01


@pytest.mark.parametrize("mach", [1.3, 2.0])
def test_lag_state_boundary_matches_the_pk_method(square9, mach):
    """At the flutter boundary of the rational fit's state space (sea-level speed, density varied) the p-k
    method on the tabulated forces, with no fit, gives a root of the same frequency (within 0.2 %) that is
    neutral: ``|Re s| / |s| < 1e-3`` (the study measures below 2e-4 from M = 1.25 on, 16 modes)."""
    model = square9
    ua = mach * C0 / model.a
    with stage_blas():
        tab = _tab(model, mach, ua)
        pf = with_aero(model, PotentialFlow(mach, 0.0, tab.fit))
        b = boundary_at_speed(pf, 0.0, ua, lam_step=20.0)
        r2 = (model.omega0 / ua) ** 2
        roots = pk_roots(model, interpolant(tab.k, tab.Q), mach, b.lambda_cr, r2 * b.lambda_cr, tab.k.max())
    j = int(np.argmin(np.abs(np.abs(roots.imag) / (2 * np.pi) - b.frequency_hz)))
    assert abs(roots[j].imag / (2 * np.pi) / b.frequency_hz - 1) < 2e-3
    assert abs(roots[j].real) / abs(roots[j]) < 1e-3, roots[j]


def test_lag_states_in_the_compiled_plant(square9):
    """The compiled right-hand side with lag states is the augmented first-order matrix (nonlinear force
    off), and RK4 on it, started on the real part of the least damped eigenvector (lag states included),
    follows ``Re(exp(s t) v)``."""
    model = square9
    with stage_blas():
        tab = _tab(model, 1.5, 1.5 * C0 / model.a)
    pf = with_aero(model, PotentialFlow(1.5, 0.0, tab.fit))
    lam, ca = 300.0, 0.05
    M, C, K = pf.linear_matrices(lam, 0.0, ca)
    lag = pf.lag_states(lam, 0.0, ca)
    zero = CubicForce.from_model(model).scaled(0.0 * np.eye(model.n))
    ode = ModalODE.from_matrices(M, C, K, zero, lag=lag)
    A = state_matrix(pf, lam, 0.0, ca)
    assert ode.n_states == 2 * model.n + lag.size == A.shape[0] and lag.size == model.n * tab.fit.poles.size
    x = np.random.default_rng(1).standard_normal(ode.n_states) * 1e-4
    np.testing.assert_allclose(ode.rhs(0.0, x), A @ x, rtol=1e-10, atol=1e-12 * np.abs(A @ x).max())
    ev, V = np.linalg.eig(A)
    i = int(np.argmax(ev.real))
    v = V[:, i] * (1e-3 * model.h / np.abs(V[: model.n, i]).max())
    T = 0.01
    r = integrate_fixed(ode, v.real.copy(), T, dt=2e-6)
    exact = (np.exp(ev[i] * T) * v).real
    assert np.abs(r.x_final - exact).max() < 1e-7 * np.abs(exact).max()


def test_high_mach_limit_is_first_order_piston_theory():
    """The forces of the nine sine modes at yaw 0 and k = 0.5 approach first-order piston theory as M grows:
    the relative difference (largest entry over the largest piston entry) falls like M^-1.7 over M = 3..12
    (27 %, 12.5 %, 5.3 %, 2.5 % at M = 3, 5, 8, 12): the side-edge regions of the Mach cones, of width
    ~ a / beta, and the damping factor (M^2-2)/(M^2-1)."""
    mn = [(m, n) for m in (1, 2, 3) for n in (1, 2, 3)]
    machs = (3.0, 5.0, 8.0, 12.0)
    d = []
    with stage_blas():
        for mach in machs:
            op = gaf_operator(Panel(1.0, 0.0, mach), sine_shapes(mn, 1.0), TEST_RULE)
            q, p = op(0.5), op.piston(0.5)
            d.append(np.abs(q - p).max() / np.abs(p).max())
    slope = np.polyfit(np.log(machs), np.log(d), 1)[0]
    assert -2.1 < slope < -1.4, (d, slope)
    assert np.all(np.diff(d) < 0) and d[-1] < 0.03, d


def test_high_mach_flutter_boundary_approaches_piston_theory(square9):
    """lambda_cr (fixed c_a = 0.01) of potential flow against first-order piston theory on the same mode
    samples and quadrature (:func:`piston_fit`) at M = 3, 5, 8: the relative difference falls like M^-2
    (measured 7.5e-3, 2.6e-3, 9.9e-4: slope -2.06) and is below 0.5 % from M = 5. Against the FE model's own
    piston matrices the difference stops at the discretisation difference of the same integrals (spline
    samples against the FE interpolation: measured 5.1e-3 on this 12 x 12 mesh, 9 modes)."""
    from panelflutter_cli.aero.model import piston_fit

    model = square9
    fe = flutter_boundary(model, 0.0, 0.01).lambda_cr
    d, floor = [], []
    machs = (3.0, 5.0, 8.0)
    with stage_blas():
        for mach in machs:
            st = AeroSettings(1.2 * float(model.omega.max()) / model.omega0 * np.sqrt(0.01 / 100.0), n_k=20)
            tab = tabulate(model, mach, 0.0, AeroSettings(st.k_max, n_k=20, resolution=st.resolution.scaled(0.75)))
            pot = flutter_boundary(with_aero(model, PotentialFlow(mach, 0.0, tab.fit)), 0.0, 0.01).lambda_cr
            pis = flutter_boundary(with_aero(model, PotentialFlow(mach, 0.0, piston_fit(tab))), 0.0, 0.01).lambda_cr
            d.append(abs(pot / pis - 1))
            floor.append(abs(pis / fe - 1))
    slope = np.polyfit(np.log(machs), np.log(d), 1)[0]
    assert -2.6 < slope < -1.6, (d, slope)
    assert d[1] < 5e-3 and d[2] < d[1] < d[0], d
    assert max(floor) < 1e-2, floor


def test_single_mode_flutter_at_low_supersonic_mach(square9):
    """At sea level and M = 1.35 mode (3,1) alone has negative aerodynamic damping (growth without
    coalescence: its root keeps > 90 % of its shape); at M = 2 no mode has; the p-k method agrees on the
    growth rate within 5 % (measured 8.31 / 8.48 1/s at lambda = 100: 2.1 %)."""
    model = square9
    j31 = [tuple(m) for m in model.mn.tolist()].index((3, 1))
    with stage_blas():
        for mach, unstable in ((1.35, True), (2.0, False)):
            ua = mach * C0 / model.a
            r2 = (model.omega0 / ua) ** 2
            tab = _tab(model, mach, ua)
            pf = with_aero(model, PotentialFlow(mach, 0.0, tab.fit))
            roots = unstable_roots(pf, 100.0, 0.0, r2 * 100.0)
            if not unstable:
                assert roots == []
                continue
            assert len(roots) == 1 and roots[0][1] == j31 and roots[0][2] > 0.9, roots
            pk = pk_roots(model, interpolant(tab.k, tab.Q), mach, 100.0, r2 * 100.0, tab.k.max())
            assert abs(pk[j31].real / roots[0][0].real - 1) < 0.05, (pk[j31], roots[0][0])


@pytest.mark.slow
def test_single_mode_lco_is_one_mode(square9):
    """Time integration at M = 1.35, lambda = 150 (sea-level speed) from 0.05 h in mode (3,1): the LCO
    converges with 91 % of its first harmonic in mode (3,1) (measured W_max/h 0.99 at 518 Hz)."""
    from panelflutter_cli.dynamics.lco_time import OpenLoop, lco_time

    model = square9
    mach, lam = 1.35, 150.0
    ua = mach * C0 / model.a
    r2 = (model.omega0 / ua) ** 2
    with stage_blas():
        pf = with_aero(model, PotentialFlow(mach, 0.0, _tab(model, mach, ua).fit))
        j = [tuple(m) for m in model.mn.tolist()].index((3, 1))
        q0 = np.zeros(model.n)
        q0[j] = 0.05 * model.h
        r = lco_time(pf, lam, 0.0, r2 * lam, q0=q0, t_max=6.0)
    assert r.status is OpenLoop.PERIODIC, r.message
    jl, share = mode_share(r.Q, model.omega)
    assert jl == j and share > 0.85, share


TINY_PF = {
    "panel": {"a": 0.305, "b": 0.305, "boundary": "simply-supported",
              "layers": [{"material": "aluminum", "thickness": 1.27e-3}]},
    "mesh": {"nx": 6, "ny": 6}, "modes": {"count": 2, "mn_max": [2, 1]},
    "aero": {"yaw_deg": 0.0, "lambda": 0.0, "ca": 0.01, "theory": "potential-flow", "mach": 2.0, "quadrature": 0.5},
    "lco": {"method": "time", "lambda": [600.0], "t_end": 1.0},
}


#: The bimorph square with mirror-symmetric LE/TE patches (tests/test_hostile.py's case), four modes
#: (1,1) (2,1) (1,2) (2,2), potential flow at M = 3, the full-state LQR, the protocol's 1 s horizon.
PF_LMAX = {
    "panel": {"a": 0.305, "b": 0.305, "boundary": "simply-supported",
              "layers": [{"material": "pzt5a", "thickness": 2.54e-4}, {"material": "aluminum", "thickness": 1.27e-3},
                         {"material": "pzt5a", "thickness": 2.54e-4}]},
    "mesh": {"nx": 6, "ny": 6}, "modes": {"count": 4, "mn_max": [2, 2]},
    "aero": {"yaw_deg": 0.0, "lambda": 500.0, "ca": 0.01, "theory": "potential-flow", "mach": 3.0},
    "damping": {"modal_zeta": 0.01},
    "piezo": {"patches": [{"name": "le", "cells": [0, 1, 6, 7, 12, 13, 18, 19, 24, 25, 30, 31]},
                          {"name": "te", "cells": [4, 5, 10, 11, 16, 17, 22, 23, 28, 29, 34, 35]}]},
    "control": {"controller": "lqr", "r": 1.0},
    "simulation": {"duration": 1.0, "control_on": 0.01},
}

def _run(tmp_path, case, *args):
    p = tmp_path / "pf.yaml"
    p.write_text(yaml.safe_dump(case))
    return CliRunner().invoke(cli, [args[0], str(p), "--cache-dir", str(tmp_path / "cache"), *args[1:]])


def test_cli_lco_with_potential_flow(tmp_path):
    r = _run(tmp_path, TINY_PF, "lco", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["aero_theory"].startswith("potential flow") and np.isfinite(out["lambda_cr"])
    assert out["curve"]["wmax_over_h"][0] > 0


@pytest.mark.parametrize("change, cmd, field", [
    ({"lco": {"method": "continuation", "continuation_parameter": "yaw_deg", "continuation_yaw_range": [0.0, 45.0]},
      "aero": dict(TINY_PF["aero"], **{"lambda": 600.0})}, "lco", "lco.continuation_parameter"),
    ({"aero": dict(TINY_PF["aero"], mach=None)}, "lco", "aero.mach"),
    ({"aero": dict(TINY_PF["aero"], ca=0.0)}, "lco", "aero.ca"),
    ({**PF_LMAX, "control": {"controller": "lqr-ekf", "family": "y-symmetric"}}, "simulate", "control.family"),
    ({**PF_LMAX, "robust": {"gains": "fixed", "fixed_yaw_deg": 10.0}}, "simulate --find-lambda-max", "robust.gains"),
    ({**PF_LMAX, "sweep": {"yaw_deg": [0.0], "configurations": {"lete": PF_LMAX["piezo"]["patches"]}},
      "robust": {"gains": "fixed", "fixed_yaw_deg": 10.0}}, "sweep-yaw", "robust.gains"),
    ({}, "robust", "aero.theory"),
    ({}, "export", "aero.theory"),
])
def test_cli_refuses_what_potential_flow_does_not_run(tmp_path, change, cmd, field):
    case = {**TINY_PF, **change}
    if case["aero"].get("mach", 1) is None:
        case["aero"] = {k: v for k, v in case["aero"].items() if k != "mach"}
    args = (cmd, "-o", str(tmp_path / "x.npz")) if cmd == "export" else tuple(cmd.split())
    r = _run(tmp_path, case, *args)
    assert r.exit_code == 2, r.output
    assert field in r.output and "Traceback" not in r.output


def test_a_flight_condition_gives_the_potential_flow_its_mach_and_speed(write_case):
    """``aero.flight`` with potential flow: ``aero.mach`` is the flight's Mach number (also below sqrt 2, which
    piston theory refuses), ``lambda = 2 q a^3 / (beta D110)`` and ``a omega0 / U = sqrt(c_a / lambda)`` give the
    flight's q and speed back (c_a of F = 1, flight.piston.ca_factor); no piston-theory Mach warning."""
    import math

    from panelflutter_cli.case.sanity import case_warnings
    from panelflutter_cli.errors import CaseError
    from panelflutter_cli.flight.flow import FlightCondition, case_flow
    from panelflutter_cli.flight.scales import reference_scales

    flight = {"mach": 1.3, "altitude_m": "10 km"}
    case = load_case(write_case(dict(TINY_PF, aero={"theory": "potential-flow", "flight": flight})))
    f, s = FlightCondition.at_altitude(1.3, 1e4), reference_scales(case)
    omega0 = math.sqrt(s.D110 / (s.rho_h * s.a**4))
    assert case.aero.mach == 1.3
    assert case.aero.lam == pytest.approx(2 * f.dynamic_pressure * s.a**3 / (math.sqrt(1.3**2 - 1) * s.D110), rel=1e-13)
    assert s.a * omega0 * math.sqrt(case.aero.lam / case.aero.ca) == pytest.approx(f.velocity, rel=1e-13)
    assert case_flow(case).velocity(case.aero.lam) == pytest.approx(f.velocity, rel=1e-13)
    assert not any("piston theory is meant" in w for w in case_warnings(case))
    same = {"theory": "potential-flow", "mach": 1.3, "lambda": case.aero.lam, "ca": case.aero.ca}
    assert case_flow(load_case(write_case(dict(TINY_PF, aero=same), "m.yaml"))).density == pytest.approx(f.density,
                                                                                                         rel=1e-13)
    with pytest.raises(CaseError) as e:        # first-order piston theory at the same flight
        load_case(write_case(dict(TINY_PF, aero={"flight": flight}, lco={"amplitudes": [0.2]}), "p.yaml"))
    assert "aero.flight.mach" in str(e.value) and "potential-flow" in str(e.value)


def _le_te_loop(controller, mach, lam, duration, **replace):
    """The paper's LE/TE case with 4 modes under potential flow at ``mach``, its closed-loop settings (switch-on
    at 0, no early exit) and design at ``lam``: ``(case, model, pf, flight, config, design)``."""
    from panelflutter_cli.control.config import ClosedLoopConfig, Flight
    from panelflutter_cli.control.design import controller_design
    from panelflutter_cli.stages.modal import load_or_build_modal

    case = load_case(CONFIGS / "isotropic_le_te_patches.yaml",
                     ["modes.count=4", "modes.mn_max=[2,2]", f"control.controller={controller}",
                      f"simulation.duration={duration}", "simulation.control_on=0.0", "aero.theory=potential-flow",
                      f"aero.mach={mach}"])
    model = load_or_build_modal(case, None)[0]
    with stage_blas():
        tab = _tab(model, mach, mach * C0 / model.a)
    pf = with_aero(model, PotentialFlow(mach, 0.0, tab.fit))
    flight = Flight(lam, 0.0, case.aero.ca)
    config = ClosedLoopConfig.from_case(case, pf).replace(early_exit=False, **replace)
    return case, model, pf, flight, config, controller_design(pf, flight, config)


@pytest.mark.parametrize("lag_design", ["quasi-steady", "augmented"])
def test_closed_loop_lqr_with_lag_states_decays_at_the_sampled_linear_rate(lag_design):
    """``closedloop.simulate`` on a potential-flow plant (M = 2, lag states in the plant, 10 kHz, zero-order
    hold) from 1e-7 h in mode (1,1), below flutter: the response is linear, and W_max/h decays at the rate of
    the sampled linear closed loop computed independently, ``-ln rho / dt`` with rho the spectral radius of
    ``expm(A_aug dt) - Gamma K`` (A_aug the augmented first-order matrix, Gamma its ZOH input map), within 2 %
    (the fit over the second half of the run of an envelope whose slowest pair dominates). The full-state LQR
    designed on the fit's instantaneous part (``control.lag_design: quasi-steady``, K padded with zeros on the
    lag states; measured 14.10 against 14.05 1/s, 8 lag states, 3 RK4 substeps per sample; the same loop
    without the lag states decays at 16.5 1/s: the check sees them) or on the plant with its lag states
    (``augmented``, K on all 2n + n_a states)."""
    from panelflutter_cli.control.closedloop import simulate
    from panelflutter_cli.control.sampled import zoh
    from panelflutter_cli.dynamics.linear import augmented_matrix
    from panelflutter_cli.dynamics.plant import make_plant

    mach, lam = 2.0, 250.0
    case, model, pf, flight, config, design = _le_te_loop("lqr", mach, lam, 0.4, lag_design=lag_design)
    x0 = np.zeros(2 * model.n)
    x0[0] = 1e-7 * model.h
    sim = simulate(pf, flight, config, x0, design=design)
    M, C, K = pf.linear_matrices(lam, 0.0, case.aero.ca)
    lag = pf.lag_states(lam, 0.0, case.aero.ca)
    pl = make_plant(M, C, K, CubicForce.from_model(model), om=np.asarray(model.omega, float), Bv=model.Bv, lag=lag)
    ss = design.ss
    A = augmented_matrix(ss.A, pl.rate, pl.LF, pl.MD)
    B = np.zeros((A.shape[0], ss.B.shape[1]))
    B[: ss.B.shape[0]] = ss.B
    Phi, Gam = zoh(A, B, config.dt)
    Kp = np.zeros((ss.B.shape[1], A.shape[0]))
    Kp[:, : design.K.shape[1]] = design.K
    rho = float(np.abs(np.linalg.eigvals(Phi - Gam @ Kp)).max())
    assert lag.size > 0 and sim.status.name == "COMPLETED" and sim.peak_voltage < config.v_max
    assert sim.decay_rate == pytest.approx(-np.log(rho) / config.dt, rel=2e-2)
    assert design.K.shape[1] == (A.shape[0] if lag_design == "augmented" else ss.A.shape[0])
    if lag_design == "augmented":
        return
    Pq, Gq = zoh(ss.A, ss.B, config.dt)      # the same loop without the lag states: another rate
    rho_qs = float(np.abs(np.linalg.eigvals(Pq - Gq @ design.K)).max())
    assert abs(np.log(rho_qs) / np.log(rho) - 1) > 0.1



@pytest.mark.parametrize("controller", ["lqg", "lqr-ekf"])
def test_estimators_with_lag_states_decay_at_the_sampled_linear_rate(controller):
    """LQG and LQR/EKF on a potential-flow plant (M = 1.5, lambda 350 above its flutter at 310.9, 8 lag states):
    the estimators carry the lag states (``Ke`` (2n + n_a, p), the EKF's covariance in 2 Taylor-4 substeps).
    From 1e-7 h in every mode the response is linear and W_max/h decays at the rate of the sampled linear LQG
    loop built here independently: ``[[Phi, -Gamma K], [G_y C, F - G_u K]]`` with ``Phi, Gamma`` the ZOH of the
    augmented first-order matrix and ``F, G_u, G_y`` the ZOH of the filter ``A - K_e C`` on it, within 2 %
    (measured 27.07 (LQG) and 27.05 (LQR/EKF) against 27.05 1/s; the EKF's steady gain gives the same
    separated spectrum). A filter on the fit's instantaneous part alone (2n states, the lag states left out
    of the estimate) gives the loop a rate of 24.08 1/s: the check sees the estimator's lag states."""
    from scipy.linalg import expm

    from panelflutter_cli.control.closedloop import simulate
    from panelflutter_cli.control.riccati import kalman
    from panelflutter_cli.dynamics.linear import augmented_matrix

    def zoh(A, B, dt):
        N, m = B.shape
        E = expm(np.block([[A, B], [np.zeros((m, N + m))]]) * dt)
        return E[:N, :N], E[:N, N:]

    def rate(T, dt):
        return -np.log(np.abs(np.linalg.eigvals(T)).max()) / dt

    mach, lam = 1.5, 350.0
    case, model, pf, flight, config, design = _le_te_loop(controller, mach, lam, 0.6)
    x0 = np.zeros(2 * model.n)
    x0[: model.n] = 1e-7 * model.h
    sim = simulate(pf, flight, config, x0, design=design)
    ss, dt, lag = design.ss, config.dt, pf.lag_states(lam, 0.0, case.aero.ca)
    M, _, _ = pf.linear_matrices(lam, 0.0, case.aero.ca)
    A = augmented_matrix(ss.A, lag.rate, lag.F, np.linalg.solve(M, lag.D))
    N, n2, m = A.shape[0], ss.A.shape[0], ss.B.shape[1]
    B = np.vstack([ss.B, np.zeros((N - n2, m))])
    C = np.hstack([ss.C, np.zeros((ss.C.shape[0], N - n2))])
    K = np.hstack([design.K, np.zeros((m, N - design.K.shape[1]))])
    Phi, Gam = zoh(A, B, dt)

    def lqg_loop(Af, Bf, Cf, Ke, Kf):
        F, G = zoh(Af - Ke @ Cf, np.hstack([Bf, Ke]), dt)
        return np.block([[Phi, -Gam @ Kf], [G[:, m:] @ C, F - G[:, :m] @ Kf]])

    assert lag.size == 8 and design.Ke.shape == (N, ss.C.shape[0]) and sim.status.name == "COMPLETED"
    assert sim.peak_voltage < config.v_max and sim.wmax_after < 1e-9
    assert sim.decay_rate == pytest.approx(rate(lqg_loop(A, B, C, design.Ke, K), dt), rel=2e-2)
    Ke2 = kalman(ss.A, ss.C, np.eye(n2), design.Re)[0]     # the filter without the lag states
    assert abs(rate(lqg_loop(ss.A, ss.B, ss.C, Ke2, K[:, :n2]), dt) / sim.decay_rate - 1) > 0.1


def test_lambda_max_protocol_with_the_ekf_and_lag_states_stays_below_the_uncontrollable_familys_flutter(tmp_path):
    """``flutter simulate --find-lambda-max`` with LQR/EKF and potential flow (the estimator with the lag states):
    no lambda above the y-antisymmetric family's own flutter (637.9, computed independently from the open-loop
    eigenvalues with the lag states) can pass, since the mirror-symmetric patches neither reach nor see that
    family; the linear cap names it and the lag states. Measured: bracket [624.1, 631.2], first failure not
    suppressed; the full-state LQR's [631.2, 638.3] (the test above)."""
    from panelflutter_cli.dynamics.scan import first_crossing, stepped
    from panelflutter_cli.stages.aero import AERO
    from panelflutter_cli.stages.base import load_or_run
    from panelflutter_cli.stages.modal import MODAL

    r = _run(tmp_path, {**PF_LMAX, "control": {"controller": "lqr-ekf", "r": 1.0}}, "simulate", "--find-lambda-max",
             "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout.strip().splitlines()[-1])
    case = load_case(tmp_path / "pf.yaml")
    modal = load_or_run(MODAL, case, tmp_path / "cache")[0]
    aero = load_or_run(AERO, case, tmp_path / "cache", upstream=modal)[0]
    pf, even = with_aero(modal.model, aero.aero), modal.model.mn[:, 1] % 2 == 0
    lam_f = first_crossing(lambda lam, _: (any(even[j] for _, j, _ in unstable_roots(pf, lam, 0.0, case.aero.ca)),
                                           None), stepped(10.0, 10.0, 5000.0), 1e-9).hi
    assert out["lambda_cr"] < out["lambda_max"] < lam_f, (out["bracket"], lam_f)
    assert out["lambda_max"] > 1.5 * out["lambda_cr"]       # the EKF with the lag states suppresses the LCO
    assert "family n even" in out["lambda_lin_cause"] and "lag states" in out["lambda_lin_cause"]


def test_lambda_max_protocol_with_lag_states_stops_at_the_uncontrollable_familys_potential_flow_flutter(tmp_path):
    """``flutter simulate --find-lambda-max`` with potential flow (lag states in every run and in the linear cap):
    the patches are mirror-symmetric about y = b/2, so the y-antisymmetric family (n even: (1,2), (2,2)) is
    uncontrollable and flutters on its own. Its boundary, computed independently from the open-loop eigenvalues
    of the potential-flow model with its lag states (the first lambda with a growing root led by an n-even mode,
    bisected), must lie in the protocol's bracket (lambda_max, first failure], which the nonlinear runs set; the
    linear cap stops at lambda_max and names the family. Measured: bracket [631.2, 638.3], the family's boundary
    637.9 (without the lag states, the fit's quasi-steady part alone: 639.7; piston theory on the FE matrices:
    712.8)."""
    from panelflutter_cli.dynamics.scan import first_crossing, stepped
    from panelflutter_cli.stages.aero import AERO
    from panelflutter_cli.stages.base import load_or_run
    from panelflutter_cli.stages.modal import MODAL

    r = _run(tmp_path, PF_LMAX, "simulate", "--find-lambda-max", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout.strip().splitlines()[-1])
    p = tmp_path / "pf.yaml"
    case = load_case(p)
    modal = load_or_run(MODAL, case, tmp_path / "cache")[0]
    aero = load_or_run(AERO, case, tmp_path / "cache", upstream=modal)[0]
    pf, even = with_aero(modal.model, aero.aero), modal.model.mn[:, 1] % 2 == 0

    def family_grows(lam, _):
        return any(even[j] for _, j, _ in unstable_roots(pf, lam, 0.0, case.aero.ca)), None

    lam_f = first_crossing(family_grows, stepped(10.0, 10.0, 5000.0), 1e-9).hi
    assert aero.fit.poles.size > 0
    assert out["lambda_cr"] == pytest.approx(flutter_boundary(pf, 0.0, case.aero.ca).lambda_cr, rel=1e-12)
    assert out["lambda_max"] < lam_f <= out["first_failure"], (out["bracket"], lam_f)
    assert out["first_failure_outcome"] == "not suppressed" and out["first_failure_class"]["robust"]
    assert out["lambda_lin"] == pytest.approx(out["lambda_max"]) and "family n even" in out["lambda_lin_cause"]
    assert "lag states" in out["lambda_lin_cause"]
    # sweep-yaw with potential flow: each yaw's forces tabulated at that yaw; its flutter boundaries are those of
    # the protocol at yaw 0 and of `flutter lco` at yaw 45 (second paths through other stages). Its lambda_max
    # points run the protocol above (measured: [631.2, 638.3] at yaw 0 with sweep.configurations, docs).
    sweep_case = {**PF_LMAX, "sweep": {"yaw_deg": [0.0, 45.0]}}
    r = _run(tmp_path, sweep_case, "sweep-yaw", "--json")
    assert r.exit_code == 0, r.output
    sw = json.loads(r.stdout.strip().splitlines()[-1])
    r45 = _run(tmp_path, {**PF_LMAX, "aero": dict(PF_LMAX["aero"], yaw_deg=45.0), "lco": {"lambda": [600.0]}},
               "lco", "--json")
    assert r45.exit_code == 0, r45.output
    assert sw["lambda_cr"] == pytest.approx([out["lambda_cr"], json.loads(r45.stdout.strip().splitlines()[-1])["lambda_cr"]],
                                            rel=1e-12)
    assert sw["lambda_cr"][1] > sw["lambda_cr"][0]     # the yawed flow: a higher boundary, as with piston theory


def test_harmonic_balance_with_lag_states_meets_the_time_integration(tmp_path):
    """``flutter lco`` with potential flow, ``lco.method: both``: the harmonic balance (3 harmonics, the lag states
    eliminated per harmonic: the fit's ``Q(i h w a / U)``) against the time integration with the lag states, at
    lambda 550 and 650 (M = 2, 4 modes): W_max/h within 0.4 % and the frequency within 0.05 % (measured 0.11 / 0.19 %
    and 0.005 / 0.012 %, the truncation to 3 harmonics). The harmonic balance without the lag part (the fit's
    instantaneous part alone) misses by 1.0 / 1.9 % and 0.28 / 0.46 %: the check sees the lag states."""
    case = dict(TINY_PF, modes={"count": 4, "mn_max": [2, 2]},
                lco={"method": "both", "lambda": [550.0, 650.0], "harmonics": 3, "t_end": 4.0})
    r = _run(tmp_path, case, "lco", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout.strip().splitlines()[-1])
    hb, td = out["curve"], out["curve_time"]
    assert all(hb["converged"])
    np.testing.assert_allclose(hb["wmax_over_h"], td["wmax_over_h"], rtol=4e-3)
    np.testing.assert_allclose(hb["frequency_hz"], td["frequency_hz"], rtol=5e-4)


def test_harmonic_balance_lag_terms_have_exact_derivatives_and_the_flutter_point(tmp_path):
    """The lag part of the harmonic balance (:meth:`PanelOscillator.harmonic_terms`): its w and lambda derivatives
    in ``HBProblem.evaluate`` against central differences (measured 2e-10, 2e-9), and at the flutter boundary of the
    state-space model with its lag states the one-harmonic linear operator at the flutter frequency is singular
    (smallest over largest singular value measured 4e-9): frequency and state space describe one system."""
    from panelflutter_cli.dynamics.lco_freq import panel_problem
    from panelflutter_cli.stages.aero import AERO
    from panelflutter_cli.stages.base import load_or_run
    from panelflutter_cli.stages.modal import MODAL

    path = tmp_path / "pf.yaml"
    path.write_text(yaml.safe_dump(dict(TINY_PF, modes={"count": 4, "mn_max": [2, 2]})))
    case = load_case(path)
    modal = load_or_run(MODAL, case, None)[0]
    aero = load_or_run(AERO, case, None, upstream=modal)[0]
    pf = with_aero(modal.model, aero.aero)
    assert aero.fit.poles.size > 0
    hb = panel_problem(pf, 0.0, 0.01, 3)
    rng = np.random.default_rng(0)
    x, w, lam, e = 1e-3 * rng.standard_normal(hb.nk), 900.0, 600.0, 1e-6
    _, _, Rw, Rl = hb.evaluate(x, w, lam)
    dw = (hb.evaluate(x, w * (1 + e), lam)[0] - hb.evaluate(x, w * (1 - e), lam)[0]) / (2 * e * w)
    dl = (hb.evaluate(x, w, lam * (1 + e))[0] - hb.evaluate(x, w, lam * (1 - e))[0]) / (2 * e * lam)
    assert np.abs(dw - Rw).max() < 1e-7 * np.abs(Rw).max() and np.abs(dl - Rl).max() < 1e-7 * np.abs(Rl).max()
    fl = flutter_boundary(pf, 0.0, 0.01)
    hb1 = panel_problem(pf, 0.0, 0.01, 1)
    L = hb1.evaluate(np.zeros(hb1.nk), 2 * np.pi * fl.frequency_hz, fl.lambda_cr)[1][pf.n:, pf.n:]
    sv = np.linalg.svd(L, compute_uv=False)
    assert sv[-1] < 1e-6 * sv[0] and sv[-3] > 1e-3 * sv[0]


def test_lqr_on_the_plant_with_its_lag_states_suppresses_where_the_quasi_steady_design_fails(tmp_path):
    """M = 1.5 on the paper's LE/TE square (10 x 10 mesh, 4 modes), lambda 317.1 (1.02 lambda_cr): the LQR designed
    on the fit's instantaneous part leaves the plant with its lag states unstable (the linear cap names a y-symmetric
    root, family n odd) and the LCO stays (not suppressed); the LQR of the plant with its lag states
    (``control.lag_design: augmented``) makes ``A - B K`` with the lag states stable, as a stabilising Riccati
    solution must, and suppresses the LCO (measured W/h 0.251 -> 6.3e-4 in 1 s, 6.5 1/s; quasi-steady: 0.251 ->
    0.250)."""
    from panelflutter_cli.control.config import ClosedLoopConfig, Flight
    from panelflutter_cli.control.stabilizability import cap_point
    from panelflutter_cli.stages.aero import AERO
    from panelflutter_cli.stages.base import load_or_run
    from panelflutter_cli.stages.modal import MODAL

    sets = ["aero.theory=potential-flow", "aero.mach=1.5", "control.controller=lqr", "modes.count=4",
            "modes.mn_max=[2,2]", "aero.lambda=317.1"]
    case = load_case(CONFIGS / "isotropic_le_te_patches.yaml", sets)
    cache = tmp_path / "cache"
    cache.mkdir()
    modal = load_or_run(MODAL, case, cache)[0]
    pf = with_aero(modal.model, load_or_run(AERO, case, cache, upstream=modal)[0].aero)
    flight = Flight(317.1, 0.0, case.aero.ca)
    out = {}
    for lag_design in ("quasi-steady", "augmented"):
        cap = cap_point(pf, flight, ClosedLoopConfig.from_case(case, pf).replace(lag_design=lag_design))
        r = CliRunner().invoke(cli, ["simulate", str(CONFIGS / "isotropic_le_te_patches.yaml"), "--json",
                                     "--cache-dir", str(cache), *sum([["--set", x] for x in sets], []),
                                     "--set", f"control.lag_design={lag_design}"])
        assert r.exit_code == 0, r.output
        out[lag_design] = (cap, json.loads(r.stdout.strip().splitlines()[-1]))
    cap, sim = out["quasi-steady"]
    assert not cap.stable and "family n odd" in cap.cause and "lag states" in cap.cause
    assert sim["outcome"] == "not suppressed" and sim["wmax_over_h_after"] > 0.5 * sim["wmax_over_h_before"]
    cap, sim = out["augmented"]
    assert cap.stable and cap.max_real < 0
    assert sim["outcome"] == "suppressed" and sim["decay_rate"] > 0
    assert "plant with its aerodynamic lag states" in sim["protocol"]["lag_design"]


def _pf4(tmp_path):
    """TINY_PF with the four modes (1,1) (2,1) (1,2) (2,2): the model with its potential-flow forces (M = 2)."""
    from panelflutter_cli.stages.aero import AERO
    from panelflutter_cli.stages.base import load_or_run
    from panelflutter_cli.stages.modal import MODAL

    path = tmp_path / "pf.yaml"
    path.write_text(yaml.safe_dump(dict(TINY_PF, modes={"count": 4, "mn_max": [2, 2]})))
    case = load_case(path)
    modal = load_or_run(MODAL, case, None)[0]
    aero = load_or_run(AERO, case, None, upstream=modal)[0]
    assert aero.fit.poles.size > 0
    return with_aero(modal.model, aero.aero), case.aero.ca


def test_hill_with_lag_states_matches_the_monodromy_matrix(tmp_path, monkeypatch):
    """Floquet multipliers of a potential-flow LCO (M = 2, 4 modes, 2 poles: 8 lag states), lambda 402, W/h 0.57:
    Hill's method with the lag states as unknowns (16 multipliers) against the monodromy matrix of the orbit refined
    by shooting with the lag states integrated (from the HB state and its lag states, ``hb_state(..., lam)``):
    agree to 1e-6 (measured 1.0e-8), the trivial multiplier 1 within 1e-8 by both (measured 3e-14, 4e-14). Hill's
    method without them (the 2n exponents of the structure with the lag part eliminated at the harmonics, what the
    continuation would use without its lag states) misses by more than 1e-2 (measured 0.040): the check sees them."""
    from scipy.optimize import linear_sum_assignment

    from panelflutter_cli.dynamics import floquet
    from panelflutter_cli.dynamics.continuation import Settings, branch_from_hopf
    from panelflutter_cli.dynamics.panel_hb import PanelOscillator

    pf, ca = _pf4(tmp_path)
    fl = flutter_boundary(pf, 0.0, ca)
    osc = PanelOscillator.of(pf, 0.0, ca, fl.lambda_cr)
    with stage_blas():
        res = branch_from_hopf(osc, fl.lambda_cr, 2 * np.pi * fl.frequency_hz, fl.eigvec,
                               Settings(max_points=8, ds_max=0.15, energy_fraction=1e-9, h_max=11))
        p = res.points[-1]
        hb = p.problem(osc)
        fh = floquet.hill(hb, p.x, p.omega, p.lam)
    assert p.amplitude > 0.5 and fh.stable and fh.multipliers.size == 2 * pf.n + osc.lag_states(p.lam).size == 16
    ode = ModalODE.from_model(pf, p.lam, 0.0, ca)
    T = 2 * np.pi / p.omega
    orbit = floquet.shoot(ode, floquet.hb_state(hb, p.x, p.omega, p.lam), T, floquet.steps_per_period(ode, T))
    assert orbit.closure < 1e-11
    fm = orbit.floquet
    assert fm.trivial_error < 1e-8 and fh.trivial_error < 1e-8

    def distance(b):
        cost = np.abs(fm.multipliers[:b.size, None] - b[None, :])
        return cost[linear_sum_assignment(cost)].max()

    assert distance(fh.multipliers) < 1e-6
    monkeypatch.setattr(floquet, "oscillator_lag", lambda osc, lam: None)
    assert distance(floquet.hill(hb, p.x, p.omega, p.lam).multipliers) > 1e-2


def test_cli_continuation_with_potential_flow_meets_the_time_integration(tmp_path):
    """``flutter lco`` with potential flow and ``lco.method: continuation`` (M = 2, 4 modes): the branch from
    lambda_cr is supercritical and stable (Hill's method with the lag states) up to 1.4 lambda_cr and beyond;
    at lambda 550 and 650 its W_max/h and frequency (interpolated between branch points) meet the time integration
    with the lag states within 0.3 % and 0.1 % (measured 0.02 / 0.02 % and below 0.01 %)."""
    cont = dict(TINY_PF, modes={"count": 4, "mn_max": [2, 2]},
                lco={"method": "continuation", "continuation_points": 30, "continuation_lambda_max": 2.0})
    r = _run(tmp_path, cont, "lco", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout.strip().splitlines()[-1])
    b = out["branches"][0]
    lam = np.array(b["lambda"])
    assert out["bifurcations"][0]["note"] == "supercritical" and lam.max() > 1.4 * out["lambda_cr"]
    assert all(b["stable"])
    td = dict(cont, lco={"method": "time", "lambda": [550.0, 650.0], "t_end": 4.0})
    r = _run(tmp_path, td, "lco", "--json")
    assert r.exit_code == 0, r.output
    curve = json.loads(r.stdout.strip().splitlines()[-1])["curve"]
    np.testing.assert_allclose(np.interp([550.0, 650.0], lam, b["wmax_over_h"]), curve["wmax_over_h"], rtol=3e-3)
    np.testing.assert_allclose(np.interp([550.0, 650.0], lam, b["frequency_hz"]), curve["frequency_hz"], rtol=1e-3)
