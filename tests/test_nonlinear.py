"""Von Karman modal tensors vs the full FE nonlinear internal force, and vs the Ritz Duffing gamma."""
import numpy as np
import pytest

try:  # tests/ on sys.path (rootdir-less) or tests as a package
    from reference.ritz_plate import duffing_gamma
except ImportError:
    from tests.reference.ritz_plate import duffing_gamma

from panelflutter_cli.fe import condense, modes as fmodes, nonlinear
from panelflutter_cli.fe.assembly import assemble_model
from panelflutter_cli.fe.laminate import Ply, isotropic_Q, laminate, orthotropic_Q
from panelflutter_cli.fe.mesh import rect_mesh
from panelflutter_cli.rom.build import build_from_parts

E, NU, RHO, H, A = 72.4e9, 0.3, 2700.0, 1.27e-3, 0.305
RECT_A, RECT_B = 0.381, 0.305
N_MODES = 6
ROUND_OFF = 1e-12


def _plies(kind):
    if kind == "iso":
        Q, Qs = isotropic_Q(E, NU)
        return [Ply(Q=Q, Qs=Qs, rho=RHO, thickness=H)]
    Q, Qs = orthotropic_Q(155.1e9, 8.1e9, 4.6e9, 4.6e9, 3.0e9, 0.22)
    angles = {"unsym": (0, 45, -45, 90), "sym": (0, 45, -45, 90, 90, -45, 45, 0)}[kind]
    return [Ply(Q=Q, Qs=Qs, rho=1550.0, thickness=0.15e-3, angle_deg=t) for t in angles]


class Rom:
    """FE pieces and modal tensors of one small model (the same steps as modal_build)."""

    def __init__(self, kind, nx=6, ny=6):
        self.plies = _plies(kind)
        self.mesh = rect_mesh(RECT_A, RECT_B, nx, ny)
        self.fe = assemble_model(self.mesh, laminate(self.plies), "simply-supported")
        self.ins = condense.inplane_solver(self.fe)
        self.KL = condense.condensed_stiffness(self.fe, self.ins)
        fb = self.fe.free_b
        md = fmodes.solve_modes(self.KL, self.fe.Mb[fb][:, fb].toarray(), fb, self.fe.Kb.shape[0], self.mesh, 40)
        self.Phi = md.Phi[:, :N_MODES]
        Pf = self.Phi[fb]
        self.K = Pf.T @ self.KL @ Pf
        self.Kq, self.Kqq = nonlinear.modal_tensors(self.fe, self.ins, self.Phi)

    def rom_force(self, q):
        return (self.K @ q + np.einsum("rst,s,t->r", self.Kq, q, q)
                + np.einsum("rstu,s,t,u->r", self.Kqq, q, q, q))

    def fe_force(self, q):
        return self.Phi.T @ nonlinear.internal_force(self.fe, self.ins, self.Phi @ q)


@pytest.fixture(scope="module", params=["iso", "unsym", "sym"])
def rom(request):
    return Rom(request.param)


@pytest.mark.parametrize("amp", [1e-4, 1e-3, 5e-3])
def test_rom_force_equals_fe_internal_force(rom, amp):
    rng = np.random.default_rng(int(amp * 1e5))
    for _ in range(3):
        q = rng.standard_normal(N_MODES)
        q *= amp / np.abs(q).max()
        f_fe, f_rom = rom.fe_force(q), rom.rom_force(q)
        assert np.linalg.norm(f_rom - f_fe) <= ROUND_OFF * np.linalg.norm(f_fe)
        # and the nonlinear part is resolved too, not just swamped by K q
        f_lin = rom.K @ q
        nl = np.linalg.norm(f_fe - f_lin)
        assert np.linalg.norm(f_rom - f_fe) <= 1e-9 * nl


def test_quadratic_tensor_zero_iff_coupled(rom):
    """Kq comes only from B (kappa-membrane coupling): zero for symmetric stacks, O(1) otherwise."""
    lam = rom.fe.lam
    coupled = np.linalg.norm(lam.B) > 1e-10 * np.linalg.norm(lam.A) * lam.h
    ratio = np.abs(rom.Kq).max() * H / (np.abs(rom.Kqq).max() * H**2)   # |f2| / |f3| at q ~ h
    if coupled:
        assert ratio > 1e-2         # observed 0.053 for [0/45/-45/90]
    else:
        assert ratio <= 1e-12       # observed 0 (iso) and 6.5e-18 ([0/45/-45/90]s, B at round-off)


def test_tensor_symmetry_and_positive_quartic_energy(rom):
    Kqq = rom.Kqq
    s = np.abs(Kqq).max()
    for p in [(0, 1, 3, 2), (0, 2, 1, 3), (0, 3, 2, 1), (0, 2, 3, 1)]:
        assert np.abs(Kqq - Kqq.transpose(p)).max() <= ROUND_OFF * s
    # the force is the gradient of a potential: Kqq is symmetric in all four indices, Kq in all three
    assert np.abs(Kqq - Kqq.transpose(1, 0, 2, 3)).max() <= 1e-10 * s
    assert np.abs(rom.Kq - rom.Kq.transpose(1, 0, 2)).max() <= 1e-10 * max(np.abs(rom.Kq).max(), 1e-300)
    rng = np.random.default_rng(7)
    Q = rng.standard_normal((200, N_MODES))
    quartic = np.einsum("rstu,kr,ks,kt,ku->k", Kqq, Q, Q, Q, Q)
    assert np.all(quartic >= 0)   # membrane energy 1/2 int E2^T A E2 >= 0
    assert quartic.min() > 0


def test_linear_part_equals_condensed_stiffness(rom):
    """Odd-part extraction, exact for a cubic: f1 = [8 (f(t) - f(-t)) - (f(2t) - f(-2t))] / (12 t)."""
    fe, fb = rom.fe, rom.fe.free_b
    rng = np.random.default_rng(3)
    W = np.zeros(fe.Kb.shape[0])
    W[fb] = rng.standard_normal(fb.size) * 1e-3
    f = lambda t: nonlinear.internal_force(fe, rom.ins, t * W)[fb]
    f1 = (8 * (f(1.0) - f(-1.0)) - (f(2.0) - f(-2.0))) / 12.0
    ref = rom.KL @ W[fb]
    assert np.linalg.norm(f1 - ref) <= 1e-10 * np.linalg.norm(ref)
    assert np.abs(nonlinear.internal_force(fe, rom.ins, W)[fe.fixed_b]).max() > 0  # reactions exist


def test_modal_build_uses_the_same_tensors():
    r = Rom("unsym")
    model, _ = build_from_parts(r.plies, RECT_A, RECT_B, 6, 6, "simply-supported", count=N_MODES)
    assert np.allclose(model.K, r.K, rtol=0, atol=ROUND_OFF * np.abs(r.K).max())
    assert np.allclose(model.Kq, r.Kq, rtol=0, atol=1e-10 * np.abs(r.Kq).max())
    assert np.allclose(model.Kqq, r.Kqq, rtol=0, atol=1e-10 * np.abs(r.Kqq).max())


GAMMA_MESHES = (6, 12, 24)


@pytest.fixture(scope="module")
def gammas():
    plies = _plies("iso")
    out = []
    for nx in GAMMA_MESHES:
        m, _ = build_from_parts(plies, A, A, nx, nx, "simply-supported", count=1)
        assert tuple(m.mn[0]) == (1, 1)
        out.append(m.Kqq[0, 0, 0, 0] * H**2 / m.K[0, 0])
    return np.array(out)


def test_duffing_gamma_single_mode(gammas):
    """Mode (1,1), immovable edges: Ritz gamma = 1.32295. Observed FE 1.4107, 1.3471, 1.3292."""
    ref = duffing_gamma(A, A, H, E, NU)
    assert ref == pytest.approx(1.32295, rel=1e-4)
    err = gammas / ref - 1
    assert abs(err[1]) < 2e-2                                    # 12 x 12 (observed +1.82 %)
    assert np.all(err > 0) and np.all(np.diff(err) < 0)
    rate = np.polyfit(np.log(1.0 / np.array(GAMMA_MESHES)), np.log(err), 1)[0]
    assert rate == pytest.approx(2.0, abs=0.3)                   # observed 1.91
