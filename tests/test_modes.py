"""Vibration modes of the assembled MIN3 panel against Kirchhoff/Mindlin plate theory."""
import numpy as np
import pytest

from panelflutter_cli.fe.laminate import Ply, isotropic_Q, laminate, orthotropic_Q
from panelflutter_cli.modal_build import build_from_parts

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


def test_modes_normalised_and_modal_mass_diagonal(square12):
    assert np.allclose(np.abs(square12.w_modes).max(axis=0), 1.0, rtol=0, atol=1e-14)
    M = square12.M
    off = M - np.diag(np.diag(M))
    assert np.abs(off).max() <= 1e-10 * np.diag(M).min()
    K = square12.K
    assert np.allclose(np.diag(K) / np.diag(M), square12.omega**2, rtol=1e-10)
    assert np.abs(K - np.diag(np.diag(K))).max() <= 1e-10 * np.diag(K).min()
    # w = sin sin at unit peak: modal mass ~ rho h a b / 4 (exact for the sine field)
    r = [tuple(x) for x in square12.mn.tolist()].index((1, 1))
    assert M[r, r] == pytest.approx(RHO * H * A * A / 4, rel=1e-2)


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
    (2,2) +1.4 %, (2,3) +4.7 %: the modes bending across the fibres converge from above; the brief's
    "within 1 % at 12x12" holds for (1,1) and (2,1) only. All converge at rate ~2.05 (12 -> 24).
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
