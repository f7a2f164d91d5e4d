"""Placement by NFCG / NKFEG: maps on a coarse square panel, rectangles, grouping, fragments, CLI."""
from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from panelflutter_cli import placement as pl
from panelflutter_cli.config import load_case
from panelflutter_cli.errors import CaseError

from conftest import CONFIGS

NX = 6
QUICK = [f"mesh.nx={NX}", f"mesh.ny={NX}", "modes.count=9", "modes.mn_max=[3,3]", "placement.n_elements=6"]
LAM, CA = 800.0, 0.01


@pytest.fixture(scope="module")
def quick_case():
    return load_case(CONFIGS / "isotropic_square_piezo.yaml", QUICK)


@pytest.fixture(scope="module")
def quick_model(quick_case):
    from panelflutter_cli.modal_build import build_modal_model

    return build_modal_model(quick_case)[0]


# ------------------------------------------------------------------------------ maps (physics)
def test_gain_norms_match_python_control(quick_model):
    """NFCG / NKFEG against gains from python-control's lqr / lqe on the same design model."""
    control = pytest.importorskip("control")
    from panelflutter_cli.lqr import measurement_noise
    from panelflutter_cli.statespace import design_model

    nf, nk = pl.gain_norms(quick_model, LAM, 30.0, CA)
    ss = design_model(quick_model, LAM, 30.0, CA)
    K, _, _ = control.lqr(ss.A, ss.B, ss.Q, np.eye(ss.B.shape[1]))
    N = ss.A.shape[0]
    L, _, _ = control.lqe(ss.A, np.eye(N), ss.C, np.eye(N), measurement_noise(ss.C, "diag"))
    assert nf.shape == nk.shape == (NX * NX,)
    np.testing.assert_allclose(nf, np.linalg.norm(K, axis=1), rtol=1e-6)
    np.testing.assert_allclose(nk, np.linalg.norm(L, axis=0), rtol=1e-6)


def test_yaw0_actuators_leading_edge_sensors_trailing_edge(quick_model, quick_case):
    r0, r90 = pl.place(quick_model, quick_case, [0.0, 90.0])
    i = lambda cells: np.array(cells) % NX  # noqa: E731
    j = lambda cells: np.array(cells) // NX  # noqa: E731
    # yaw 0: flow along +x, leading edge x = 0
    assert np.all(i(r0.actuator_cells) < NX / 2) and np.all(i(r0.actuator_rect) < NX / 2)
    assert np.all(i(r0.sensor_cells) >= NX / 2) and np.all(i(r0.sensor_rect) >= NX / 2)
    # yaw 90: flow along +y, leading edge y = 0
    assert np.all(j(r90.actuator_cells) < NX / 2) and np.all(j(r90.actuator_rect) < NX / 2)
    assert np.all(j(r90.sensor_cells) >= NX / 2) and np.all(j(r90.sensor_rect) >= NX / 2)


@pytest.mark.parametrize("theta", [0.0, 30.0])
def test_square_panel_map_at_theta_is_transpose_at_90_minus_theta(quick_model, theta):
    """Mesh symmetry about x = y; observed agreement ~1e-12 relative, tolerance 1e-8."""
    a = pl.gain_norms(quick_model, LAM, theta, CA)
    b = pl.gain_norms(quick_model, LAM, 90.0 - theta, CA)
    for m1, m2 in zip(a, b):
        A, B = m1.reshape(NX, NX), m2.reshape(NX, NX).T
        assert np.abs(A - B).max() <= 1e-8 * A.max()
    # and the maps do turn with yaw: yaw 0 differs from yaw 90 by O(1)
    c = pl.gain_norms(quick_model, LAM, 90.0, CA)[0] if theta == 0.0 else None
    if c is not None:
        assert np.abs(a[0] - c).max() > 0.3 * a[0].max()


def test_singular_re_is_a_clear_case_error(quick_model):
    with pytest.raises(CaseError, match=r"placement.re_mode='full'.*singular.*'diag'"):
        pl.gain_norms(quick_model, LAM, 0.0, CA, re_mode="full")


# ------------------------------------------------------------------------------ selection
def test_best_cells_order_and_ties():
    v = np.array([1.0, 5.0, 3.0, 5.0, 0.0])
    assert pl.best_cells(v, 3) == (1, 3, 2)
    with pytest.raises(ValueError, match="`n`"):
        pl.best_cells(v, 6)


def _brute_rectangle(v, nx, ny, n):
    best, arg = -np.inf, None
    for w in range(1, n + 1):
        if n % w or w > nx or n // w > ny:
            continue
        h = n // w
        for j0, i0 in itertools.product(range(ny - h + 1), range(nx - w + 1)):
            cells = pl.rect_cells(i0, j0, w, h, nx)
            s = v[list(cells)].sum()
            if s > best:
                best, arg = s, cells
    return arg


def test_best_rectangle_finds_planted_rectangle():
    nx, ny = 10, 8
    rng = np.random.default_rng(1)
    v = rng.uniform(0.0, 1.0, nx * ny)
    planted = pl.rect_cells(6, 2, 3, 4, nx)  # i 6..8, j 2..5
    v[list(planted)] += 2.0
    assert pl.best_rectangle(v, nx, ny, 12) == planted
    # a 2 x 6 strip is found among 1x12 (does not fit), 2x6, 3x4, 4x3, 6x2
    v2 = rng.uniform(0.0, 1.0, nx * ny)
    strip = pl.rect_cells(0, 1, 2, 6, nx)
    v2[list(strip)] += 2.0
    assert pl.best_rectangle(v2, nx, ny, 12) == strip


@pytest.mark.parametrize("seed", range(5))
def test_best_rectangle_equals_brute_force(seed):
    nx, ny, n = 7, 5, 6
    v = np.random.default_rng(seed).uniform(0.0, 1.0, nx * ny)
    assert pl.best_rectangle(v, nx, ny, n) == _brute_rectangle(v, nx, ny, n)


def test_best_rectangle_rejects_unfittable_size():
    assert pl.rectangles(6, 6, 7) == []
    with pytest.raises(ValueError, match="no rectangle of 7 cells"):
        pl.best_rectangle(np.ones(36), 6, 6, 7)


# ------------------------------------------------------------------------------ grouping
def test_visit_order_ends_first_then_bisection():
    assert pl.visit_order([30, 0, 90, 45, 15, 60, 75]) == [0.0, 90.0, 45.0, 15.0, 30.0, 60.0, 75.0]
    assert pl.visit_order([10]) == [10.0]


def _rect(i0, j0, w, h, nx=10):
    return pl.rect_cells(i0, j0, w, h, nx)


def test_group_paper_fig6f_four_self_sensing_patches():
    """Yaw 0 LE/TE strips, yaw 90 strips, yaw 45 corner blocks half covered by them."""
    by = {0: {"actuator": _rect(0, 2, 2, 6), "sensor": _rect(8, 2, 2, 6)},
          90: {"actuator": _rect(2, 0, 6, 2), "sensor": _rect(2, 8, 6, 2)},
          45: {"actuator": _rect(0, 0, 4, 3), "sensor": _rect(6, 7, 4, 3)}}
    g = pl.group(by)
    assert [p["name"] for p in g["patches"]] == ["0LE", "0TE", "90LE", "90TE"]
    assert g["actuators"] == g["sensors"] == ["0LE", "0TE", "90LE", "90TE"]
    cells = [c for p in g["patches"] for c in p["cells"]]
    assert len(cells) == len(set(cells)) == 48  # disjoint, 48 % of the panel (paper)
    covered = [e for e in g["log"] if e["yaw_deg"] == 45.0]
    assert all(e["action"] == "covered" for e in covered)
    # 45 actuator block (i 0-3, j 0-2): 0LE holds i 0-1 x j 2 (2 cells), 90LE i 2-3 x j 0-1 (4 cells)
    assert covered[0]["covered_fraction"] == pytest.approx(6 / 12)


def test_group_new_patch_for_uncovered_rectangle_and_overlap_removed():
    by = {0: {"actuator": _rect(0, 0, 2, 6)}, 90: {"actuator": _rect(1, 0, 6, 2)},
          45: {"actuator": _rect(5, 5, 3, 4)}}
    g = pl.group(by)
    names = [p["name"] for p in g["patches"]]
    assert names == ["0LE", "90LE", "45LE"]
    assert g["sensors"] is None  # no sensor rectangles: actuators only (displacement sensors)
    le90 = set(g["patches"][1]["cells"])
    assert len(le90) == 10 and not le90 & set(_rect(0, 0, 2, 6))  # overlap (i = 1, j 0-1) went to 0LE
    with pytest.raises(ValueError, match="`cover`"):
        pl.group(by, cover=0.0)


def test_group_cover_threshold_decides():
    by = {0: {"actuator": _rect(0, 0, 2, 6)}, 90: {"actuator": _rect(4, 0, 2, 6)},
          45: {"actuator": _rect(1, 0, 4, 3)}}  # 6 of 12 cells in existing patches
    assert [p["name"] for p in pl.group(by, cover=0.5)["patches"]] == ["0LE", "90LE"]
    assert [p["name"] for p in pl.group(by, cover=0.6)["patches"]] == ["0LE", "90LE", "45LE"]


# ------------------------------------------------------------------------------ fragments
def test_fragment_is_valid_yaml_and_accepted_as_overrides():
    conf = pl.group({0: {"actuator": _rect(0, 2, 2, 6), "sensor": _rect(8, 2, 2, 6)}})
    frag = yaml.safe_load(pl.config_fragment(conf))
    assert frag["piezo"]["patches"][0] == {"name": "0LE", "cells": list(_rect(0, 2, 2, 6))}
    assert frag["control"]["actuators"] == ["0LE", "0TE"] == frag["sensors"]["patches"]
    case = load_case(CONFIGS / "isotropic_square_piezo.yaml", pl.fragment_overrides(conf))
    assert [p.name for p in case.patches()] == ["0LE", "0TE"]
    assert case.control.actuators == ("0LE", "0TE") and case.piezo.v_max == 152.0
    sweep = yaml.safe_load(pl.sweep_fragment({"opt0": conf}))
    assert sweep["sweep"]["configurations"]["opt0"][1]["name"] == "0TE"


def test_optimal_configurations_quick(quick_model, quick_case):
    confs = pl.optimal_configurations(quick_case, [0.0, 90.0], model=quick_model)
    assert set(confs) == {"opt0", "opt45", "grouped"}
    assert [p["name"] for p in confs["opt0"]["patches"]] == ["0LE", "0TE"]
    assert [p["name"] for p in confs["grouped"]["patches"]] == ["0LE", "0TE", "90LE", "90TE"]
    assert all(len(p["cells"]) <= 6 for p in confs["grouped"]["patches"])


# ------------------------------------------------------------------------------ CLI
def test_cli_place_json(tmp_path):
    from panelflutter_cli.cli.main import cli

    args = ["place", str(CONFIGS / "isotropic_square_piezo.yaml"), "--json", "--cache-dir", str(tmp_path / "c"),
            "--out-dir", str(tmp_path / "o"), "--set", "placement.yaw_deg=[0, 90]",
            *[x for o in QUICK for x in ("--set", o)]]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    for k in ("artifact", "yaw_deg", "nfcg", "nkfeg", "actuator_cells", "sensor_cells", "grouped"):
        assert k in out
    assert out["yaw_deg"] == [0.0, 90.0]
    assert np.asarray(out["nfcg"]).shape == np.asarray(out["nkfeg"]).shape == (2, NX * NX)
    assert [len(c) for c in out["actuator_cells"]] == [6, 6]
    assert (tmp_path / "o" / "isotropic_square_piezo-placement-yaw90.png").stat().st_size > 0
    frag = yaml.safe_load((tmp_path / "o" / "isotropic_square_piezo-placement.yaml").read_text())
    assert set(frag["sweep"]["configurations"]) == {"opt0", "grouped"}
    again = json.loads(CliRunner().invoke(cli, args).stdout)
    assert again["cached"] is True and again["nfcg"] == out["nfcg"]


def test_cli_place_without_patches_exits_2(tmp_path):
    from panelflutter_cli.cli.main import cli

    res = CliRunner().invoke(cli, ["place", str(CONFIGS / "isotropic_square.yaml"), "--no-cache",
                                   "--out-dir", str(tmp_path)])
    assert res.exit_code == 2
    assert "piezo.patches: all-cells" in res.output
