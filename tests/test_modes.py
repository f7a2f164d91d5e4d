"""Vibration modes of the assembled MIN3 panel against Kirchhoff/Mindlin plate theory."""
import numpy as np
import pytest

import scipy.linalg as sla
from click.testing import CliRunner

from conftest import CONFIGS
from panelflutter_cli.cli.main import cli
from panelflutter_cli.errors import CaseError
from panelflutter_cli.fe import condense, modes as fmodes
from panelflutter_cli.fe.assembly import assemble_model
from panelflutter_cli.fe.laminate import Ply, isotropic_Q, laminate, orthotropic_Q
from panelflutter_cli.fe.mesh import rect_mesh
from panelflutter_cli.rom.build import build_from_parts

E, NU, RHO, H, A = 72.4e9, 0.3, 2700.0, 1.27e-3, 0.305
D = E * H**3 / (12 * (1 - NU**2))
Q, QS = isotropic_Q(E, NU)
ALU = [Ply(Q=Q, Qs=QS, rho=RHO, thickness=H)]
SS = "simply-supported"
CONV_MESHES = (12, 16, 24)   # 6x6 is pre-asymptotic for (2,2) (observed slope 1.27 over 6-12-24)
LEISSA_CCCC = 35.985         # Leissa (1969) Table 4.23: omega a^2 sqrt(rho h / D), clamped square


def kirchhoff(m, n, a=A, b=A, h=H):
    Dh = E * h**3 / (12 * (1 - NU**2))
    return np.pi**2 * ((m / a) ** 2 + (n / b) ** 2) * np.sqrt(Dh / (RHO * h))


def fsdt_navier(m, n, a, b, lam):
    """Exact lowest FSDT (Mindlin) frequency of a hard-SS specially orthotropic plate (Navier solution).

    w = W sin(al x) sin(be y), rotations X cos sin, Y sin cos (gamma_xz = w_,x + X-field), al = m pi/a,
    be = n pi/b; with A55 = k G13 h = As[1,1], A44 = k G23 h = As[0,0] (Reddy, Mechanics of laminated
    plates, FSDT Navier): det(S - w^2 diag(I0, I2, I2)) = 0 with the symmetric S below.
    """
    al, be = m * np.pi / a, n * np.pi / b
    Dm, A44, A55 = lam.D, lam.As[0, 0], lam.As[1, 1]
    S = np.array([[A55 * al**2 + A44 * be**2, A55 * al, A44 * be],
                  [A55 * al, Dm[0, 0] * al**2 + Dm[2, 2] * be**2 + A55, (Dm[0, 1] + Dm[2, 2]) * al * be],
                  [A44 * be, (Dm[0, 1] + Dm[2, 2]) * al * be, Dm[2, 2] * al**2 + Dm[1, 1] * be**2 + A44]])
    Mi = np.diag([lam.I0, lam.I2, lam.I2])
    return float(np.sqrt(np.linalg.eigvalsh(np.linalg.solve(np.sqrt(Mi), np.linalg.solve(np.sqrt(Mi), S).T))[0]))


def kirchhoff_ortho(m, n, a, b, lam):
    """pi^4 [D11 (m/a)^4 + 2 (D12 + 2 D66) (m/a)^2 (n/b)^2 + D22 (n/b)^4] = omega^2 rho h."""
    Dm = lam.D
    return np.pi**2 * np.sqrt((Dm[0, 0] * (m / a) ** 4 + 2 * (Dm[0, 1] + 2 * Dm[2, 2]) * (m / a) ** 2 * (n / b) ** 2
                               + Dm[1, 1] * (n / b) ** 4) / lam.I0)


def mindlin(m, n, a=A, b=A, h=H):
    """Isotropic aluminium plate of thickness h: :func:`fsdt_navier`."""
    return fsdt_navier(m, n, a, b, laminate([Ply(Q=Q, Qs=QS, rho=RHO, thickness=h)]))


def test_fsdt_reference_limits():
    """FSDT reference -> Kirchhoff for h -> 0; ~6e-5 below it for (1,1) at h/a = 1/240; and for the
    isotropic plate equals the closed-form root of the 2 x 2 irrotational problem."""
    ht = A / 1e4
    assert mindlin(1, 1, h=ht) / kirchhoff(1, 1, h=ht) - 1 == pytest.approx(0, abs=1e-7)
    corr = mindlin(1, 1) / kirchhoff(1, 1) - 1
    assert -1e-4 < corr < -3e-5          # observed -6.3e-5
    k2 = 2 * (np.pi / A) ** 2
    Sg = 5 / 6 * E / (2 * (1 + NU)) * H
    rh, I2 = RHO * H, RHO * H**3 / 12
    qa, qb, qc = rh * I2, -(rh * (D * k2 + Sg) + I2 * Sg * k2), Sg * D * k2**2
    w2 = 2 * qc / (-qb + np.sqrt(qb**2 - 4 * qa * qc))
    assert mindlin(1, 1) == pytest.approx(np.sqrt(w2), rel=1e-10)  # eigvalsh round-off


@pytest.fixture(scope="module")
def ss_series():
    return {nx: build_from_parts(ALU, A, A, nx, nx, SS, count=4, nonlinear_terms=False)[0]
            for nx in CONV_MESHES}


@pytest.mark.parametrize("mode", [(1, 1), (2, 1), (2, 2)])
def test_ss_frequency_converges_at_rate_two(ss_series, mode):
    errs = []
    for nx in CONV_MESHES:
        model = ss_series[nx]
        r = [i for i, mn in enumerate(model.mn.tolist()) if tuple(mn) == mode][0]
        errs.append(model.omega[r] / mindlin(*mode) - 1)
    errs = np.array(errs)
    rate = np.polyfit(np.log(A / np.array(CONV_MESHES)), np.log(np.abs(errs)), 1)[0]
    # observed: (1,1) 1.93, (2,1) 1.89, (2,2) 1.76
    assert rate == pytest.approx(2.0, abs=0.3), (errs, rate)
    assert np.all(np.diff(np.abs(errs)) < 0)


def test_ss_fundamental_within_half_percent_at_12(ss_series):
    err = ss_series[12].omega[0] / mindlin(1, 1) - 1
    assert abs(err) < 5e-3     # observed -1.33e-3
    assert abs(ss_series[12].omega[0] / kirchhoff(1, 1) - 1) < 5e-3


def test_shear_relaxation_effect():
    """Without relaxation (c_b = 1e9, phi^2 = 1) the 12x12 fundamental is 1.1 % too high, against
    -0.13 % relaxed. The brief expected > 5 % (shear locking); that does not happen: the unrelaxed
    error is the same at h/a = 1/240 and 1/24000, i.e. it is a discretisation error, not locking."""
    errs = {}
    for h in (H, A / 24000):
        for c_b in (None, 1e9):
            plies = [Ply(Q=Q, Qs=QS, rho=RHO, thickness=h)]
            model = build_from_parts(plies, A, A, 12, 12, SS, count=1, nonlinear_terms=False, c_b=c_b)[0]
            errs[h, c_b] = model.omega[0] / mindlin(1, 1, h=h) - 1
    relaxed, stiff = errs[H, None], errs[H, 1e9]
    assert abs(relaxed) < 5e-3                        # observed -1.3e-3
    assert stiff > 5 * abs(relaxed) and stiff > 0     # observed +1.14e-2: converges from above
    # locking would grow like (a/h)^2 (x 1e4 here); observed +1.121e-2 vs +1.142e-2: no locking
    assert abs(errs[A / 24000, 1e9] - stiff) < 0.05 * stiff
    assert abs(errs[A / 24000, None] - relaxed) < 1e-3   # relaxed element also fine when 100x thinner


@pytest.fixture(scope="module")
def clamped_series():
    return {nx: build_from_parts(ALU, A, A, nx, nx, "clamped", count=1, nonlinear_terms=False)[0].omega[0]
            for nx in (8, 12, 16)}


def test_clamped_square_vs_leissa(clamped_series):
    ref = LEISSA_CCCC * np.sqrt(D / (RHO * H * A**4))
    errs = np.array([clamped_series[nx] / ref - 1 for nx in (8, 12, 16)])
    assert abs(errs[-1]) < 1e-2                      # observed 16x16: -0.57 %
    assert np.all(np.diff(np.abs(errs)) < 0)         # observed -2.03 %, -0.97 %, -0.57 %
    rate = np.polyfit(np.log([1 / 8, 1 / 12, 1 / 16]), np.log(np.abs(errs)), 1)[0]
    assert rate == pytest.approx(2.0, abs=0.3)       # observed 1.8


@pytest.fixture(scope="module")
def square12():
    return build_from_parts(ALU, A, A, 12, 12, SS, count=None, mn_max=(4, 4), nonlinear_terms=False)[0]


def test_square_degenerate_pairs_labelled(square12):
    mn = [tuple(x) for x in square12.mn.tolist()]
    assert len(set(mn)) == len(mn) == 16
    nodes = square12.nodes
    # map node (x, y) -> (y, x)
    key = {tuple(np.round(p / A * 1e9).astype(int)): i for i, p in enumerate(nodes)}
    swap = np.array([key[tuple(np.round(p[::-1] / A * 1e9).astype(int))] for p in nodes])
    for m, n in [(2, 1), (3, 1), (3, 2), (4, 1)]:
        i, j = mn.index((m, n)), mn.index((n, m))
        assert abs(square12.omega[i] / square12.omega[j] - 1) <= 1e-10
        wi, wj = square12.w_modes[:, i], square12.w_modes[:, j][swap]
        assert min(np.abs(wi - wj).max(), np.abs(wi + wj).max()) <= 1e-8   # (m,n) = (n,m) transposed


@pytest.fixture(scope="module")
def fe12():
    """FE pieces of the 12x12 SS square: (mesh, KL, Mb, free_b, nb, lambda_max of K phi = lambda M phi)."""
    mesh = rect_mesh(A, A, 12, 12)
    fe = assemble_model(mesh, laminate(ALU), SS, [])
    KL = condense.condensed_stiffness(fe, condense.inplane_solver(fe))
    fb = fe.free_b
    Mb = fe.Mb[fb][:, fb].toarray()
    n = KL.shape[0]
    lmax = sla.eigh(KL, Mb, eigvals_only=True, subset_by_index=[n - 1, n - 1])[0]
    return mesh, KL, Mb, fb, fe.Kb.shape[0], lmax


def test_modes_normalised_and_modal_mass_diagonal(square12, fe12):
    """Projected K, M are diagonal and diag(K)/diag(M) = omega^2 to round-off.

    Round-off scale: eigh's eigenvalues and Rayleigh quotients are accurate to ~eps * lambda_max
    (absolute), i.e. relative eps * lambda_max / omega_i^2 (lambda_max / omega_1^2 = 1.4e6 here, so
    3e-10 for (1,1)). Measured |ratio - 1| / (eps lambda_max / omega_i^2) <= 0.53, and <= 0.69 over six
    runs with K perturbed by 1e-13 relative (random symmetric); off-diagonal K_ij / (eps lambda_max
    sqrt(M_ii M_jj)) <= 0.21. Tolerance: 10x that scale.
    """
    eps, lmax = np.finfo(float).eps, fe12[-1]
    assert np.allclose(np.abs(square12.w_modes).max(axis=0), 1.0, rtol=0, atol=1e-14)
    M, K, w2 = square12.M, square12.K, square12.omega**2
    dM = np.diag(M)
    off = M - np.diag(dM)
    assert np.abs(off).max() <= 1e-10 * dM.min()           # observed 3.5e-16
    tol = 10 * eps * lmax / w2
    assert np.all(np.abs(np.diag(K) / dM / w2 - 1) <= tol)
    offK = np.abs(K - np.diag(np.diag(K)))
    assert np.all(offK <= 10 * eps * lmax * np.sqrt(np.outer(dM, dM)))
    # w = sin sin at unit peak: modal mass ~ rho h a b / 4 (exact for the sine field)
    r = [tuple(x) for x in square12.mn.tolist()].index((1, 1))
    assert M[r, r] == pytest.approx(RHO * H * A * A / 4, rel=1e-2)


def _modes(nx, n_solve=40, a=A, b=A, bc=SS):
    mesh = rect_mesh(a, b, nx, nx)
    fe = assemble_model(mesh, laminate(ALU), bc, [])
    KL = condense.condensed_stiffness(fe, condense.inplane_solver(fe))
    fb = fe.free_b
    return mesh, fmodes.solve_modes(KL, fe.Mb[fb][:, fb].toarray(), fb, fe.Kb.shape[0], mesh, n_solve)


def test_labels_on_12x12_follow_analytic_ordering(fe12):
    """The lowest 23 modes of the 12x12 square (all with >= 2 cells per half-wave) carry valid, unique
    labels in the order of the analytic SS frequencies (m^2 + n^2), and no other labels."""
    mesh, KL, Mb, fb, nb, _ = fe12
    md = fmodes.solve_modes(KL, Mb, fb, nb, mesh, 40)
    k = 24                                   # (6,1)/(1,6) at 22, 23; (7,1) (1.7 cells) is next
    mn = [tuple(x) for x in md.mn[:k].tolist()]
    assert fmodes.AMBIGUOUS not in mn and len(set(mn)) == k
    cand = [(m, n) for m in range(1, 7) for n in range(1, 7)]
    analytic = sorted(cand, key=lambda q: q[0] ** 2 + q[1] ** 2)[:k]
    assert set(mn) == set(analytic)
    assert np.all(np.diff([m * m + n * n for m, n in mn]) >= 0)
    assert md.margin[:k].min() >= 0.9                   # observed 0.917 ((6,5) is beyond k; 0.994 here)
    assert np.all(np.abs(md.omega[:k] / [mindlin(*q) for q in mn] - 1) < 0.05)   # observed max 4.2 % (6,1)


def test_cells_per_half_wave_rule():
    """>= 2 cells per half-wave: clear labels (margin >= 0.9) and frequencies within 5 % of FSDT on
    6x6 and 12x12; between 1.5 and 2 cells exact ties occur ((4,2)/(2,4) on 6x6), so such labels are
    refused even when the projection is clear."""
    for nx in (6, 12):
        mesh, md = _modes(nx)
        M, N = fmodes.resolved_mn(nx, nx)
        assert (M, N) == (nx // 2, nx // 2)
        ok = md.mn[:, 0] > 0
        assert np.all(md.mn[ok] <= [M, N])
        first = {}
        for r, (m, n) in enumerate(md.mn_best.tolist()):
            first.setdefault((m, n), r)
        for (m, n), r in first.items():
            if m <= M and n <= N:
                assert tuple(md.mn[r]) == (m, n) and md.margin[r] >= 0.9, (nx, m, n, md.margin[r])
                assert abs(md.omega[r] / mindlin(m, n) - 1) < 0.05, (nx, m, n)


def test_aliased_labels_ambiguous_on_6x6():
    """On 6x6 the FE splits the analytically degenerate (4,2)/(2,4) pair (1.5 cells per half-wave) into
    the +/- combinations: both projections 1/sqrt(2), margin ~0: labelled AMBIGUOUS. The old argmax
    rule gave repeated labels among the first 40 modes; the labels are now unique."""
    mesh, md = _modes(6)
    i = [r for r in range(md.omega.size) if set(map(tuple, [md.mn_best[r]])) <= {(4, 2), (2, 4)}][:2]
    assert len(i) == 2
    assert abs(md.omega[i[1]] / md.omega[i[0]] - 1) > 1e-3        # split, not degenerate (observed 1.7 %)
    assert np.all(md.margin[i] < 1e-6)
    assert np.all(md.mn[i] == 0)
    best = [tuple(x) for x in md.mn_best.tolist()]
    assert len(set(best)) < len(best)                             # repeated argmax labels exist
    valid = [tuple(x) for x in md.mn.tolist() if x[0] > 0]
    assert len(set(valid)) == len(valid) and max(max(v) for v in valid) <= 3
    # a clear projection beyond the resolution, (4,1) with margin 0.99, is not a valid label either
    r = best.index((4, 1))
    assert md.margin[r] > 0.9 and tuple(md.mn[r]) == (0, 0)


def test_unresolvable_requests_are_input_errors():
    with pytest.raises(CaseError, match=r"modes\.mn_max.*resolves \(m, n\) up to \(3, 3\)"):
        build_from_parts(ALU, A, A, 6, 6, SS, count=6, mn_max=(6, 1), nonlinear_terms=False)
    with pytest.raises(CaseError, match=r"modes\.count = 200.*4 modes"):
        build_from_parts(ALU, A, A, 4, 4, SS, count=200, nonlinear_terms=False)
    with pytest.raises(CaseError, match=r"modes\.count = 9: mode 9 .* is \(4,1\)"):
        build_from_parts(ALU, A, A, 6, 6, SS, count=9, nonlinear_terms=False)
    with pytest.raises(CaseError, match=r"modes\.count = 16 exceeds the 9 modes"):
        build_from_parts(ALU, A, A, 6, 6, SS, count=16, mn_max=(3, 3), nonlinear_terms=False)
    # the clamped square's (1,3)/(3,1) modes are the +/- mixtures (margin 0): not selectable by label
    with pytest.raises(CaseError, match=r"modes\.mn_max.*\(3,1\)"):
        build_from_parts(ALU, A, A, 12, 12, "clamped", count=None, mn_max=(3, 1), nonlinear_terms=False)
    model = build_from_parts(ALU, A, A, 6, 6, SS, count=8, nonlinear_terms=False)[0]
    assert model.n == 8


def test_clamped_box_selects_mixed_pairs():
    """Clamped square: the (1,3)/(3,1) and (4,2)/(2,4) modes are the +/- mixtures (split frequencies,
    ambiguous labels), but they lie inside the (4,4) box, so mn_max = [4, 4] selects 16 modes that span it."""
    model = build_from_parts(ALU, A, A, 12, 12, "clamped", count=None, mn_max=(4, 4), nonlinear_terms=False)[0]
    mn = [tuple(x) for x in model.mn.tolist()]
    assert model.n == 16 and mn.count((0, 0)) == 4
    valid = [q for q in mn if q != (0, 0)]
    assert len(set(valid)) == 12 and max(max(q) for q in valid) <= 4
    amb = model.omega[[i for i, q in enumerate(mn) if q == (0, 0)]]
    assert abs(amb[1] / amb[0] - 1) > 1e-3 and abs(amb[3] / amb[2] - 1) > 1e-3     # split pairs


def test_free_edge_cantilever_selects_by_count():
    """Free edges: sine labels do not apply (all ambiguous) but the lowest modes are still selectable
    by count; the bound counts one extra shape per free edge (5x2 cantilever: 3 x 3)."""
    assert fmodes.resolvable_count(5, 2, {"x0": "clamped", "xa": "free", "y0": "free", "yb": "free"}) == 9
    model = build_from_parts(ALU, 0.1, 0.005, 5, 2, {"x0": "clamped", "xa": "free", "y0": "free", "yb": "free"},
                             count=4, nonlinear_terms=False)[0]
    assert model.n == 4 and np.all(np.diff(model.omega) > 0)


@pytest.mark.parametrize("extra, key", [
    (["--set", "mesh.nx=6", "--set", "mesh.ny=6", "--set", "modes.count=6", "--set", "modes.mn_max=[6,1]"],
     "modes.mn_max"),
    (["--set", "mesh.nx=4", "--set", "mesh.ny=4", "--set", "modes.count=200", "--set", "modes.mn_max=null"],
     "modes.count"),
])
def test_cli_unresolvable_exits_2(tmp_path, extra, key):
    r = CliRunner().invoke(cli, ["build-modal", str(CONFIGS / "isotropic_square.yaml"), "--no-cache", *extra])
    assert r.exit_code == 2, r.output
    assert key in r.output and "resolve" in r.output


def test_mn_max_selects_x_modes():
    model = build_from_parts(ALU, A, A, 12, 12, SS, count=None, mn_max=(6, 1), nonlinear_terms=False)[0]
    assert [tuple(x) for x in model.mn.tolist()] == [(m, 1) for m in range(1, 7)]
    assert np.all(np.diff(model.omega) > 0)


def test_rectangular_plate_ordering():
    a, b = 0.381, 0.305
    model = build_from_parts(ALU, a, b, 12, 12, SS, count=8, nonlinear_terms=False)[0]
    cand = [(m, n) for m in range(1, 6) for n in range(1, 6)]
    analytic = sorted(cand, key=lambda mn: kirchhoff(*mn, a=a, b=b))[:8]
    assert [tuple(x) for x in model.mn.tolist()] == analytic
    errs = {(m, n): w / mindlin(m, n, a=a, b=b) - 1 for (m, n), w in zip(analytic, model.omega)}
    assert all(e < 0 for e in errs.values())   # relaxed MIN3 converges from below here
    # >= 6 cells per half-wave: within 1 % (observed max -0.89 % for (1,2)); (1,3) has 4: -2.2 %
    assert all(abs(e) < 1e-2 for (m, n), e in errs.items() if m <= 2 and n <= 2), errs


@pytest.fixture(scope="module")
def ortho_series():
    a, b = 0.381, 0.305
    Qo, Qso = orthotropic_Q(155.1e9, 8.1e9, 4.6e9, 4.6e9, 3.0e9, 0.22)
    plies = [Ply(Q=Qo, Qs=Qso, rho=1550.0, thickness=0.15e-3) for _ in range(8)]
    lam = laminate(plies)
    out = {}
    for nx in (12, 24):
        model = build_from_parts(plies, a, b, nx, nx, SS, count=6, nonlinear_terms=False)[0]
        out[nx] = {tuple(mn): w for mn, w in zip(model.mn.tolist(), model.omega)}
    return a, b, lam, out


def test_orthotropic_zero_degree_plate(ortho_series):
    """0-deg graphite/epoxy (D11/D22 = 19) vs the orthotropic Kirchhoff formula and FSDT Navier.

    Observed at 12x12 vs Kirchhoff: (1,1) +0.33 %, (2,1) -0.71 %, but (1,2) +2.0 %, (1,3) +3.5 %,
    (2,2) +1.4 %, (2,3) +4.7 %: the modes bending across the fibres converge from above; a
    "within 1 % at 12x12" bound holds for (1,1) and (2,1) only. All converge at rate ~2.05 (12 -> 24).
    """
    a, b, lam, res = ortho_series
    for mn in [(1, 1), (2, 1)]:
        assert abs(res[12][mn] / kirchhoff_ortho(*mn, a, b, lam) - 1) < 1e-2, mn
    assert set(res[12]) == set(res[24])
    for mn in res[12]:
        ref = fsdt_navier(*mn, a, b, lam)
        e12, e24 = res[12][mn] / ref - 1, res[24][mn] / ref - 1
        rate = np.polyfit(np.log([1 / 12, 1 / 24]), np.log(np.abs([e12, e24])), 1)[0]
        assert rate == pytest.approx(2.0, abs=0.3), (mn, e12, e24)
        assert abs(e24) < 1.5e-2, mn        # observed max +1.14 % for (2,3)
        # shear deformation is a small correction here: FSDT within 0.1 % of Kirchhoff
        assert abs(ref / kirchhoff_ortho(*mn, a, b, lam) - 1) < 1e-3


def test_mode_signs_well_posed_under_round_off(fe12):
    """Mode signs do not hinge on round-off: the largest sine projection is positive.

    With the former rule (sign of w at the node of largest |w|) an antisymmetric mode has two
    such nodes of opposite sign, and 1e-13 noise in K flips it (measured on 12x12: several modes
    flip; 1 vs 2 BLAS threads flipped modes 3, 5, 8, 10, 12, 14, 15 of sweep_isotropic). The
    new signs must agree for every seed; the old rule must flip somewhere (so the test can fail).
    """
    mesh, KL, Mb, fb, nb, _ = fe12
    ref = fmodes.solve_modes(KL, Mb, fb, nb, mesh, 20)
    W0 = ref.Phi[0::3]
    old = lambda W: np.sign(W[np.argmax(np.abs(W), axis=0), np.arange(W.shape[1])])
    rng = np.random.default_rng(7)
    old_flips = 0
    for _ in range(4):
        E = rng.standard_normal(KL.shape)
        Kp = KL * (1 + 1e-13 * (E + E.T) / 2)
        md = fmodes.solve_modes(Kp, Mb, fb, nb, mesh, 20)
        W = md.Phi[0::3]
        assert np.array_equal(md.mn, ref.mn)
        assert np.all(np.einsum("ik,ik->k", W, W0) > 0), "a mode flipped its sign under 1e-13 noise"
        # the former rule applied to the same (now consistently signed) shapes
        old_flips += int(np.sum(old(W) != old(W0)))
    assert old_flips > 0, "the old rule did not flip: the perturbation does not exercise the ties"
