"""Per-cell stacks (piezo.stack): uniform cases unchanged bit for bit, a stack on every cell equals that
stack's uniform laminate, split identical stacks equal one stack, mass of the cells, and lambda_cr
with PZT5A only in the patch cells against the paper (lambda in the aluminium D110)."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

try:  # tests/ on sys.path (rootdir-less) or tests as a package
    from reference.uniform_assembly import uniform_matrices
except ImportError:
    from tests.reference.uniform_assembly import uniform_matrices

from panelflutter_cli.case import load_case
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.fe import condense, nonlinear
from panelflutter_cli.fe.assembly import assemble_model
from panelflutter_cli.fe.laminate import Ply, laminate, orthotropic_Q
from panelflutter_cli.fe.layup import patch_layup
from panelflutter_cli.fe.mesh import rect_mesh
from panelflutter_cli.rom.build import build_from_parts, build_modal_model, layup_of_case, plies_of_case

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SMALL = ["mesh.nx=6", "mesh.ny=6", "modes.count=9", "modes.mn_max=[3,3]"]
ROUND_OFF = 1e-12


def _case(name, overrides=()):
    return load_case(CONFIGS / f"{name}.yaml", list(overrides))


def _fe_of_case(case):
    mesh = rect_mesh(case.panel.a, case.panel.b, case.mesh.nx, case.mesh.ny)
    layup = layup_of_case(case, mesh)
    return mesh, assemble_model(mesh, layup, case.panel.boundary, [np.asarray(p.cells) for p in case.patches()])


def _same_sparse(a, b):
    return (a != b).nnz == 0


def test_uniform_case_gives_the_one_laminate_matrices_bit_for_bit():
    """No piezo.stack (PZT plies in panel.layers): every matrix is that of the one-laminate assembly."""
    case = _case("isotropic_square_piezo", SMALL)
    assert case.piezo.stack is None
    mesh, fe = _fe_of_case(case)
    ref = uniform_matrices(mesh, laminate(plies_of_case(case)), [np.asarray(p.cells) for p in case.patches()])
    for k in ("Kb", "Km", "Kbm", "Mb"):
        assert _same_sparse(getattr(fe, k), ref[k]), k
    for k in ("Fb", "Fm", "phi2"):
        assert np.array_equal(getattr(fe, k), ref[k]), k


def test_lambda_reference_readings_agree_without_a_stack():
    """Without piezo.stack, host and laminate name the same stack: the same model bit for bit."""
    case = _case("isotropic_square_piezo", SMALL + ["modes.count=4", "modes.mn_max=[2,2]"])
    m_host, _ = build_modal_model(case)
    m_lam, _ = build_modal_model(case.model_copy(update={"aero": case.aero.model_copy(
        update={"lambda_reference": "laminate"})}))
    assert m_host.lambda_reference == "host" and m_lam.lambda_reference == "laminate"
    for f in dataclasses.fields(m_host):
        a, b = getattr(m_host, f.name), getattr(m_lam, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        elif f.name != "lambda_reference":
            assert a == b, f.name


def test_stack_on_every_cell_equals_the_uniform_laminate_of_that_stack():
    """isotropic_le_te_patches with the stack on all cells and lambda in its own D110 = the uniform
    PZT/Al/PZT panel of isotropic_square_piezo."""
    patched = _case("isotropic_le_te_patches", SMALL + ["piezo.patches=all-cells",
                                                        "aero.lambda_reference=laminate"])
    uniform = _case("isotropic_square_piezo", SMALL)
    mp, _ = build_modal_model(patched)
    mu, _ = build_modal_model(uniform)
    for name in ("M", "K", "G", "Ax", "Ay", "Kq", "Kqq", "Bv", "Cq", "omega", "w_modes"):
        a, b = getattr(mp, name), getattr(mu, name)
        assert np.allclose(a, b, rtol=0.0, atol=ROUND_OFF * np.abs(b).max()), name
    assert (mp.D110, mp.rho_h, mp.h) == (mu.D110, mu.rho_h, mu.h)


def _unsym_plies():
    Q, Qs = orthotropic_Q(155.1e9, 8.1e9, 4.6e9, 4.6e9, 3.0e9, 0.22)
    return [Ply(Q=Q, Qs=Qs, rho=1550.0, thickness=0.15e-3, angle_deg=t) for t in (0, 45, -45, 90)]


def test_split_identical_stacks_equal_one_stack():
    """An unsymmetric laminate (B != 0) as host and as the stack of a checkerboard of cells: the
    per-stack kernels and the per-element resultants of the von Karman force give the one-stack
    matrices, internal force and modal tensors to round-off."""
    mesh = rect_mesh(0.381, 0.305, 6, 4)
    lam = laminate(_unsym_plies())
    cells = [c for c in range(24) if (c % 6 + c // 6) % 2 == 0]
    one = assemble_model(mesh, lam, "simply-supported")
    split = assemble_model(mesh, patch_layup(lam, laminate(_unsym_plies()), mesh.cell, cells), "simply-supported")
    assert not split.layup.uniform
    for k in ("Kb", "Km", "Kbm", "Mb"):
        d = abs(getattr(split, k) - getattr(one, k)).max()
        assert d <= ROUND_OFF * abs(getattr(one, k)).max(), k
    ins1, ins2 = condense.inplane_solver(one), condense.inplane_solver(split)
    rng = np.random.default_rng(3)
    W = rng.standard_normal((one.Kb.shape[0], 3)) * 1e-3
    W[one.fixed_b] = 0.0
    f1, f2 = nonlinear.internal_force(one, ins1, W), nonlinear.internal_force(split, ins2, W)
    assert np.abs(f2 - f1).max() <= 1e-10 * np.abs(f1).max()
    Phi = W[:, :2] / np.abs(W[:, :2]).max(axis=0)
    for t1, t2 in zip(nonlinear.modal_tensors(one, ins1, Phi), nonlinear.modal_tensors(split, ins2, Phi)):
        assert np.abs(t2 - t1).max() <= 1e-10 * np.abs(t1).max()


def test_mass_of_the_cells():
    """Rigid translation w = 1: 1^T Mb 1 = sum over cells of rho h (area), the patch cells with
    2 x 0.254 mm PZT5A + 0.762 mm aluminium, the others 1.27 mm aluminium (densities of the case)."""
    case = _case("isotropic_le_te_patches")
    mesh, fe = _fe_of_case(case)
    rho_al, rho_pzt = case.material("aluminum").rho, case.material("pzt5a").rho
    n_patch = len(case.patch_cells())
    assert n_patch == 24
    cell_area = case.panel.a * case.panel.b / mesh.n_cells
    expect = cell_area * ((mesh.n_cells - n_patch) * rho_al * 1.27e-3
                          + n_patch * (2 * rho_pzt * 0.254e-3 + rho_al * 0.762e-3))
    one = np.zeros(fe.Kb.shape[0]); one[0::3] = 1.0
    assert one @ fe.Mb @ one == pytest.approx(expect, rel=1e-13)


def _lambda_cr(name, overrides=(), yaw=0.0):
    case = _case(name, overrides)
    patches = {p.name: np.asarray(p.cells) for p in case.patches()}
    model, _ = build_from_parts(plies_of_case(case), case.panel.a, case.panel.b, case.mesh.nx, case.mesh.ny,
                                case.panel.boundary, patches, case.modes.count, case.modes.mn_max,
                                zeta=case.damping.modal_zeta, nonlinear_terms=False,
                                patch_plies=plies_of_case(case, "patch"),
                                lambda_reference=case.aero.lambda_reference)
    return flutter_boundary(model, yaw, case.aero.ca).lambda_cr


def test_lambda_cr_pzt_only_in_the_le_te_cells_vs_paper():
    """Paper: 449 for the panel with embedded PZT5A, in the aluminium panel's D110 (observed 454.4,
    +1.2 %). More PZT area raises it: LE/TE (24 cells) < grouped frame (47 cells, observed 461.7) <
    PZT on every cell (observed 477.8; all in the aluminium D110; the aluminium panel alone 499.9)."""
    le_te = _lambda_cr("isotropic_le_te_patches")
    assert le_te == pytest.approx(449.0, rel=0.04)
    grouped = _lambda_cr("isotropic_grouped_patches")
    full = _lambda_cr("isotropic_le_te_patches", ["piezo.patches=all-cells"])
    assert le_te < grouped < full


@pytest.mark.parametrize("yaw,paper", [(0.0, 315.0), (45.0, 250.0), (90.0, 185.0)])
def test_composite_lambda_cr_with_pzt_in_the_patch_cells(yaw, paper):
    """composite_rect_patches ([pzt/45/-45/90]s in the 23 cells of the two actuators, lambda in the
    graphite/epoxy D110) against the paper's original panel (315, 250, 185; the same mesh without
    PZT gives 309.0, 246.8, 181.6). PZT5A (E = 68.3 GPa against E1 = 155 GPa, 5 x the density) in place of the 0-deg plies
    softens the patch cells along x and stiffens them along y: observed 275.9 (-11 %), 254.4 (+3 %),
    247.1 (+34 %), so lower at yaw 0 and higher at yaw 90 than the panel without PZT."""
    ov = ["modes.count=16", "damping.modal_zeta=0.01"]
    with_pzt = _lambda_cr("composite_rect_patches", yaw=yaw)
    without = _lambda_cr("composite_rect", ["mesh.nx=10", "mesh.ny=10"] + ov, yaw=yaw)
    assert without == pytest.approx(paper, rel=0.05)
    if yaw == 0.0:
        assert with_pzt < without
    if yaw == 90.0:
        assert with_pzt > without


def test_modal_key_follows_lambda_reference_not_lambda():
    """aero.lambda_reference changes the modal model (its D110), aero.lambda does not."""
    from panelflutter_cli.stages.modal import modal_key

    base = _case("isotropic_le_te_patches", SMALL[:2] + ["piezo.patches=all-cells"])
    other = _case("isotropic_le_te_patches", SMALL[:2] + ["piezo.patches=all-cells", "aero.lambda=900"])
    lam = _case("isotropic_le_te_patches", SMALL[:2] + ["piezo.patches=all-cells", "aero.lambda_reference=laminate"])
    assert modal_key(base) == modal_key(other) != modal_key(lam)


def test_modal_artifact_names_its_lambda_reference():
    from panelflutter_cli.stages.modal import ModalResult

    case = _case("isotropic_le_te_patches", SMALL + ["modes.count=4", "modes.mn_max=[2,2]",
                                                     "piezo.patches=all-cells", "aero.lambda_reference=laminate"])
    model, _ = build_modal_model(case)
    datasets, attrs, _ = ModalResult(model, {}).to_h5()
    assert attrs["lambda_reference"] == "laminate"
    assert ModalResult.from_h5(datasets, attrs).model.lambda_reference == "laminate"


@pytest.mark.parametrize("overrides,message", [
    (["piezo.stack={mode: replace}"], "mode replace takes `layers`"),
    (["piezo.stack={mode: add, layers: [{material: pzt5a, thickness: 1.0e-4}]}"], "mode add takes `below`"),
    (["piezo.patches=none", "control.controller=none"], "piezo.stack: given but piezo.patches is empty"),
    (["piezo.stack.layers=[{material: aluminum, thickness: 1.27e-3}]"], "no layer of the patch stack is piezoelectric"),
])
def test_bad_stacks_are_case_errors(overrides, message):
    from panelflutter_cli.errors import CaseError

    with pytest.raises(CaseError, match=message.replace("(", r"\(")):
        _case("isotropic_le_te_patches", overrides)


def test_add_mode_bonds_the_layers_on_the_host_faces():
    """mode add: below + panel.layers + above, z from the new mid-plane; thicker patch cells."""
    case = _case("isotropic_le_te_patches", [
        "piezo.stack={mode: add, below: [{material: pzt5a, thickness: 0.254e-3}], "
        "above: [{material: pzt5a, thickness: 0.254e-3}]}"])
    plies = case.patch_plies()
    assert [p.material_name for p in plies] == ["pzt5a", "aluminum", "pzt5a"]
    assert plies[0].z0 == pytest.approx(-0.5 * (1.27e-3 + 0.508e-3)) and plies[-1].z1 == pytest.approx(-plies[0].z0)
    assert [p.voltage_sign for p in plies] == [-1, 0, 1]
