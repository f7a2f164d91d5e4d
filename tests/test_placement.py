"""Placement by NFCG / NKFEG: maps on a coarse square panel, rectangles, grouping, fragments, CLI."""
from __future__ import annotations

import dataclasses
import itertools
import json
import math
import re

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from panelflutter_cli import placement as pl
from panelflutter_cli.case import load_case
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
    from panelflutter_cli.rom.build import build_modal_model

    return build_modal_model(quick_case)[0]


# ------------------------------------------------------------------------------ maps (physics)
def test_gain_norms_match_python_control(quick_model):
    """NFCG / NKFEG against gains from python-control's lqr / lqe on the same design model."""
    control = pytest.importorskip("control")
    from panelflutter_cli.control.riccati import measurement_noise
    from panelflutter_cli.control.statespace import design_model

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


def _perturbed(model, rel, seed):
    """Modal matrices times (1 + rel u), u uniform in [-1, 1] (symmetric for M, K, Cs, G)."""
    rng = np.random.default_rng(seed)
    upd = {}
    for k in ("M", "K", "Cs", "G", "Ax", "Ay", "Bv", "Cq"):
        X = np.asarray(getattr(model, k), float)
        u = rng.uniform(-1.0, 1.0, X.shape)
        if k in ("M", "K", "Cs", "G"):
            u = 0.5 * (u + u.T)
        upd[k] = X * (1.0 + rel * u)
    return dataclasses.replace(model, **upd)


def test_isotropic_yaw0_placement_unchanged_by_round_off(quick_model, quick_case):
    """Yaw 0 on the square: the best actuator rectangles are a mirror pair (j0 and ny - h - j0);
    the rule takes the lower one, on the model and on models perturbed by 1e-13 relative or run
    with 1 / 2 BLAS threads (what another machine changes)."""
    from threadpoolctl import threadpool_limits

    ref = pl.place(quick_model, quick_case, [0.0])[0]
    cands = pl.best_rectangle_candidates(ref.nfcg, NX, NX, 6)
    (i0, j0, w, h), (i1, j1, w1, h1) = cands
    assert (i1, w1, h1) == (i0, w, h) and j1 == NX - h - j0 > j0  # an exact mirror tie, lower one first
    assert ref.actuator_rect == pl.rect_cells(i0, j0, w, h, NX)
    runs = [pl.place(_perturbed(quick_model, 1e-13, s), quick_case, [0.0])[0] for s in range(1, 5)]
    for r in runs:  # the perturbation moves the maps, by far less than the tie tolerance (measured 1.1e-11)
        for m, m0 in ((r.nfcg, ref.nfcg), (r.nkfeg, ref.nkfeg)):
            assert 0.0 < np.abs(m - m0).max() <= 0.1 * pl.TIE_RTOL * m0.max()
    for t in (1, 2):
        with threadpool_limits(limits=t, user_api="blas"):
            runs.append(pl.place(quick_model, quick_case, [0.0])[0])
    for r in runs:
        assert (r.actuator_rect, r.sensor_rect) == (ref.actuator_rect, ref.sensor_rect)
        assert (r.actuator_cells, r.sensor_cells) == (ref.actuator_cells, ref.sensor_cells)


def test_singular_re_is_a_clear_case_error(quick_model):
    with pytest.raises(CaseError, match=r"placement.re_mode='full'.*singular.*'diag'"):
        pl.gain_norms(quick_model, LAM, 0.0, CA, re_mode="full")


# ------------------------------------------------------------------------------ selection
def test_best_cells_order_and_ties():
    v = np.array([1.0, 5.0, 3.0, 5.0, 0.0])
    assert pl.best_cells(v, 3) == (1, 3, 2)
    # a 1e-12 excess is a tie (lowest index first), a 1e-6 one is a genuine difference
    assert pl.best_cells(v * [1, 1, 1, 1 + 1e-12, 1], 3) == (1, 3, 2)
    assert pl.best_cells(v * [1, 1, 1, 1 + 1e-6, 1], 3) == (3, 1, 2)
    with pytest.raises(ValueError, match="`n`"):
        pl.best_cells(v, 6)
    with pytest.raises(ValueError, match="finite"):
        pl.best_cells([1.0, np.nan], 1)


# ------------------------------------------------------------------------------ ties (round-off)
# TIE_RTOL = 1e-9 sits between the measured round-off spread of the maps (<= 1.1e-11 of the map
# maximum under 1e-13 model perturbations and 1/2 BLAS threads) and the smallest genuine gap
# between scores on the paper cases (1.9e-7); see the placement module.
_G = np.array([0.1, 0.7, 1.0, 1.0, 0.7, 0.1])  # symmetric about the centre line
_F = np.array([1.0, 0.9, 0.3, 0.2, 0.1, 0.05])  # leading edge first


def _mirror_map(kind):
    """6 x 6 map (cell i + 6 j) with exact mirror ties between its best rectangles.

    ``"j"``: symmetric about y = b/2 (square at yaw 0), best 2x3 at j 1-3 and its mirror j 2-4;
    ``"i"``: symmetric about x = a/2 (yaw 90), best 3x2 at i 1-3 and i 2-4;
    ``"diag"``: symmetric about x = y (yaw 45), best 2x3 and its transpose 3x2 at corner (0, 0).
    Returns the map, the rectangle the rule must pick and the tied mirror image (as cells).
    """
    if kind == "j":
        V = np.outer(_G, _F)  # V[j, i]
        return V.ravel(), pl.rect_cells(0, 1, 2, 3, 6), pl.rect_cells(0, 2, 2, 3, 6)
    if kind == "i":
        V = np.outer(_F, _G)
        return V.ravel(), pl.rect_cells(1, 0, 3, 2, 6), pl.rect_cells(2, 0, 3, 2, 6)
    V = np.outer(_F, _F)
    return V.ravel(), pl.rect_cells(0, 0, 2, 3, 6), pl.rect_cells(0, 0, 3, 2, 6)


@pytest.mark.parametrize("kind", ["j", "i", "diag"])
def test_best_rectangle_mirror_ties_go_to_lowest_corner(kind):
    v, want, mirror = _mirror_map(kind)
    assert v[list(want)].sum() == pytest.approx(v[list(mirror)].sum(), rel=1e-15)
    cands = pl.best_rectangle_candidates(v, 6, 6, 6)
    assert len(cands) == 2 and pl.rect_cells(*cands[0], 6) == want and pl.rect_cells(*cands[1], 6) == mirror
    assert pl.best_rectangle(v, 6, 6, 6) == want
    # ties perturbed at 1e-12: random, and adversarial (the mirror image raised)
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert pl.best_rectangle(v * (1 + 1e-12 * rng.uniform(-1, 1, v.size)), 6, 6, 6) == want
    up = v.copy()
    up[list(set(mirror) - set(want))] *= 1 + 1e-12
    assert v[list(mirror)].sum() < up[list(mirror)].sum()
    assert pl.best_rectangle(up, 6, 6, 6) == want
    # a plain argmax (no tolerance) follows the round-off; a genuine 1e-6 excess wins over the rule
    assert pl.best_rectangle(up, 6, 6, 6, rtol=0.0) == mirror
    up[list(set(mirror) - set(want))] *= 1 + 1e-6
    assert pl.best_rectangle(up, 6, 6, 6) == mirror


@pytest.mark.parametrize("kind", ["j", "i", "diag"])
def test_best_cells_mirror_ties_perturbed(kind):
    v, _, _ = _mirror_map(kind)
    ref = pl.best_cells(v, 12)
    # each tied group is taken lowest index first
    for a, b in zip(ref, ref[1:]):
        assert v[a] > v[b] * (1 + 1e-9) or (v[a] == pytest.approx(v[b], rel=1e-12) and a < b)
    rng = np.random.default_rng(1)
    for _ in range(20):
        assert pl.best_cells(v * (1 + 1e-12 * rng.uniform(-1, 1, v.size)), 12) == ref


def _brute_rectangle(v, nx, ny, n, rtol=pl.TIE_RTOL):
    """Every rectangle summed cell by cell; best sum, ties within rtol by lowest (j0, i0, w)."""
    found = []
    for w in range(1, n + 1):
        if n % w or w > nx or n // w > ny:
            continue
        h = n // w
        for j0, i0 in itertools.product(range(ny - h + 1), range(nx - w + 1)):
            cells = pl.rect_cells(i0, j0, w, h, nx)
            found.append((math.fsum(v[list(cells)]), (j0, i0, w), cells))
    best = max(f[0] for f in found)
    return min((f for f in found if f[0] >= best - rtol * abs(best)), key=lambda f: f[1])[2]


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
    # quantised values: many exact ties between rectangles, resolved by the rule
    q = np.round(4 * v) / 4
    assert pl.best_rectangle(q, nx, ny, n) == _brute_rectangle(q, nx, ny, n)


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


def _merged_case(tmp_path, fragment_text):
    """configs/isotropic_square_piezo.yaml with the fragment's sections merged in, loaded as a case."""
    data = yaml.safe_load((CONFIGS / "isotropic_square_piezo.yaml").read_text())
    for section, keys in yaml.safe_load(fragment_text).items():
        data.setdefault(section, {}).update(keys)
    path = tmp_path / "merged.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_case(path)


@pytest.mark.parametrize("self_sensing", [True, False])
def test_fragment_file_loads_through_the_case_loader(tmp_path, self_sensing):
    """The whole fragment file merged into a case gives the configuration's patches, actuators,
    sensors and sweep configurations, as do its --set items (the header comments)."""
    by = {0: {"actuator": _rect(0, 2, 2, 6), "sensor": _rect(8, 2, 2, 6) if self_sensing else None},
          90: {"actuator": _rect(2, 0, 6, 2), "sensor": _rect(2, 8, 6, 2) if self_sensing else None}}
    confs = {"opt0": pl.group({0: by[0]}, cover=1.0), "grouped": pl.group(by)}
    text = pl.case_fragment("isotropic_square_piezo", 800.0, [0.0, 90.0], 12, confs)
    g = confs["grouped"]
    sets = [m.group(1) for m in re.finditer(r"^#   --set '(.*)'$", text, re.M)]
    assert sets == pl.fragment_overrides(g)
    merged = _merged_case(tmp_path, text)
    via_set = load_case(CONFIGS / "isotropic_square_piezo.yaml", sets)
    for case in (merged, via_set):
        assert [(p.name, list(p.cells)) for p in case.patches()] == [(p["name"], p["cells"]) for p in g["patches"]]
        assert list(case.control.actuators) == g["actuators"]
        assert case.piezo.v_max == 152.0
        if self_sensing:
            assert case.sensors.kind == "charge" and list(case.sensors.patches) == g["sensors"]
        else:
            assert g["sensors"] is None and case.sensors.patches is None
    assert {k: [(p.name, list(p.cells)) for p in v] for k, v in merged.sweep.configurations.items()} == \
        {k: [(p["name"], p["cells"]) for p in c["patches"]] for k, c in confs.items()}


def test_fragment_keys_are_plain_data():
    """numpy integer cells come out as YAML integers, names as strings ("0LE" is not a number)."""
    conf = {"patches": [{"name": "0LE", "cells": np.array([3, 4])}], "actuators": ["0LE"], "sensors": None}
    assert yaml.safe_load(pl.config_fragment(conf)) == {"piezo": {"patches": [{"name": "0LE", "cells": [3, 4]}]},
                                                         "control": {"actuators": ["0LE"]}}
    assert pl.fragment_overrides(conf) == ["piezo.patches=[{name: 0LE, cells: [3, 4]}]", "control.actuators=[0LE]"]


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


def test_cli_place_help_states_the_tie_rule():
    from panelflutter_cli.cli.main import cli

    res = CliRunner().invoke(cli, ["place", "--help"])
    assert res.exit_code == 0
    text = " ".join(res.output.split())
    stated = re.search(r"Scores within (\S+) relative \(placement.TIE_RTOL\)", text)
    assert stated and float(stated.group(1)) == pl.TIE_RTOL
    assert "lowest cell index" in text and "lowest corner (j0, then i0, then narrowest)" in text
