"""The filed names other tools read (case keys, datasets, attributes, JSON fields, make targets),
kept as aliases of the current names.

Small case through the CLI: SS aluminium square on a 6x6 mesh, 4 modes (m, n) <= (2, 2). Checks the
``build-modal --json`` keys, the modal-artifact datasets (soft links to the ModalModel fields, and
the real datasets ``frequencies_hz`` and ``triangles``) and plain attributes, that the artifact
still reads back and rejects a tampered link, the informational ``versions`` attribute, the
validation case files of Fig. 1, the lock file and the Makefile targets.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from packaging.requirements import Requirement

from panelflutter_cli.stages.base import read, store
from panelflutter_cli.store.artifacts import ArtifactWarning, read_h5_verified
from panelflutter_cli.cli.main import cli
from panelflutter_cli.case import case_to_dict, load_case
from panelflutter_cli.stages.modal import MODAL, ModalResult, modal_key
from panelflutter_cli.versions import package_versions

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    tomllib = pytest.importorskip("tomli")

REPO = Path(__file__).resolve().parents[1]
CASE = REPO / "configs" / "isotropic_square.yaml"
SMALL = ["mesh.nx=6", "mesh.ny=6", "modes.count=4", "modes.mn_max=[2,2]"]
#: Filed dataset names -> the ModalModel field they alias (None: a dataset of its own).
DATASETS = {"frequencies_hz": None, "mode_mn": "mn", "shapes": "w_modes", "nodes": "nodes",
            "triangles": None, "M": "M", "K": "K", "A_x": "Ax", "A_y": "Ay", "G": "G", "Kq": "Kq",
            "Kqq": "Kqq", "B_piezo": "Bv", "C_sensor": "Cq"}
ATTRIBUTES = ("a", "b", "h", "D110", "rho_h", "omega_0", "case")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """``flutter build-modal CASE --set <SMALL> --json`` into a fresh cache: (json, artifact path)."""
    cache = tmp_path_factory.mktemp("cache")
    args = ["build-modal", str(CASE), *[a for s in SMALL for a in ("--set", s)], "--cache-dir", str(cache), "--json"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    return out, Path(out["artifact"])


def test_build_modal_json_has_modes_with_m_n_frequency(built):
    out, _ = built
    assert {"artifact", "cached", "modes", "n_modes", "frequencies_hz", "mn"} <= set(out)
    assert [set(m) for m in out["modes"]] == [{"m", "n", "frequency_hz"}] * out["n_modes"]
    assert [[m["m"], m["n"]] for m in out["modes"]] == out["mn"]
    assert [m["frequency_hz"] for m in out["modes"]] == out["frequencies_hz"]
    # (m, n) <= (2, 2) on a square: (1,1), the degenerate pair (1,2)/(2,1), then (2,2)
    assert sorted(map(tuple, out["mn"])) == [(1, 1), (1, 2), (2, 1), (2, 2)]


def test_modal_artifact_has_the_filed_datasets_as_aliases(built):
    _, path = built
    with h5py.File(path, "r") as f:
        assert set(DATASETS) <= set(f.keys())
        for alias, field in DATASETS.items():
            if field is not None and alias != field:
                assert f.get(alias, getlink=True).path == f"/{field}", alias  # a link, not a copy
                np.testing.assert_array_equal(f[alias][()], f[field][()], err_msg=alias)
        np.testing.assert_allclose(f["frequencies_hz"][()], f["omega"][()] / (2 * np.pi), rtol=1e-15)
        tris, nodes = f["triangles"][()], f["nodes"][()]
        a, b = float(f.attrs["a"]), float(f.attrs["b"])
    # Independent check of the connectivity: 2 triangles per cell, counter-clockwise, tiling a x b.
    assert tris.shape == (2 * 6 * 6, 3) and tris.min() == 0 and tris.max() == nodes.shape[0] - 1
    p0, p1, p2 = nodes[tris[:, 0]], nodes[tris[:, 1]], nodes[tris[:, 2]]
    area = 0.5 * ((p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1]))
    np.testing.assert_allclose(area, a * b / 72, rtol=1e-12)
    assert np.isclose(area.sum(), a * b, rtol=1e-12)


def test_modal_artifact_has_the_filed_plain_attributes(built):
    _, path = built
    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
    assert set(ATTRIBUTES) <= set(attrs)
    for name in ("a", "b", "h", "D110", "rho_h"):
        assert attrs[name] == attrs[f"field:{name}"], name  # the old names stay
    # omega_0 = sqrt(D110 / (rho h a^4)) from the stored panel data (rom.ModalModel.omega0)
    assert np.isclose(attrs["omega_0"], np.sqrt(attrs["D110"] / (attrs["rho_h"] * attrs["a"] ** 4)), rtol=1e-14)
    assert attrs["a"] == attrs["b"] == 0.305 and attrs["h"] == 1.27e-3  # configs/isotropic_square.yaml
    assert json.loads(attrs["case"]) == json.loads(json.dumps(case_to_dict(load_case(CASE, SMALL)), default=str))
    assert json.loads(attrs["versions"]) == package_versions()


def test_modal_artifact_reads_back_and_a_tampered_link_is_rejected(built, tmp_path):
    _, path = built
    key = modal_key(load_case(CASE, SMALL))
    model = read(MODAL, path, key).model
    assert model is not None and model.n == 4
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(model.Ax, f["A_x"][()])
    for tamper in ("retarget", "delete"):
        p = tmp_path / f"{tamper}.h5"
        p.write_bytes(path.read_bytes())
        with h5py.File(p, "r+") as f:
            del f["A_x"]
            if tamper == "retarget":
                f["A_x"] = h5py.SoftLink("/Ay")
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            assert read_h5_verified(p, key, "modal") is None, tamper
        assert any(issubclass(x.category, ArtifactWarning) and "soft links" in str(x.message) for x in w), tamper


def test_versions_are_informational_not_part_of_the_cache_key(built, tmp_path, monkeypatch):
    """An artifact written under other package versions is reused (the key is unchanged)."""
    import panelflutter_cli.store.artifacts as art

    _, path = built
    key = modal_key(load_case(CASE, SMALL))
    model = read(MODAL, path, key).model
    with h5py.File(path, "r") as f:
        meta = json.loads(f.attrs["meta"])
    other = dict(package_versions(), numpy="0.0.0-other")
    monkeypatch.setattr(art, "package_versions", lambda: other)
    cache = tmp_path / "cache"
    cache.mkdir()
    store(cache / path.name, key, MODAL, ModalResult(model, meta))
    monkeypatch.undo()
    args = ["build-modal", str(CASE), *[a for s in SMALL for a in ("--set", s)], "--cache-dir", str(cache), "--json"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0 and json.loads(r.stdout)["cached"] is True, r.output
    with h5py.File(cache / path.name, "r") as f:
        assert json.loads(f.attrs["versions"])["numpy"] == "0.0.0-other"


def test_package_versions_keys():
    v = package_versions()
    assert list(v) == ["python", "numpy", "scipy", "numba", "llvmlite", "h5py", "control", "pydantic",
                       "panelflutter_cli"]
    assert all(isinstance(s, str) and s for s in v.values())
    assert v["numpy"] == np.__version__ and v["h5py"] == h5py.__version__


@pytest.mark.parametrize("name, base, overrides", [
    ("validation_isotropic_lco", "isotropic_square", ["modes.count=6", "modes.mn_max=[6,1]", "aero.ca=0.1"]),
    ("validation_composite_lco", "composite_square", ["aero.ca=0.1"]),
])
def test_validation_case_files_are_the_fig1_cases(name, base, overrides):
    """Fig. 1 (paper): SS square 12x12 mesh, six x-modes (m,1), c_a = 0.1, zero yaw; the same modal model
    as the base case with the overrides the study used before (so its numbers do not change)."""
    c = load_case(REPO / "configs" / f"{name}.yaml")
    bd = c.panel.boundary
    assert (c.panel.a, c.panel.b) == (0.305, 0.305)
    assert {bd.x0, bd.xa, bd.y0, bd.yb} == {"simply-supported"}
    assert (c.mesh.nx, c.mesh.ny, c.modes.count, tuple(c.modes.mn_max)) == (12, 12, 6, (6, 1))
    assert (c.aero.ca, c.aero.yaw_deg) == (0.1, 0.0)
    old = load_case(REPO / "configs" / f"{base}.yaml", overrides)
    assert modal_key(c) == modal_key(old)
    d_new, d_old = case_to_dict(c), case_to_dict(old)
    d_new.pop("name", None), d_old.pop("name", None)
    assert d_new == d_old


@pytest.mark.slow  # a 12x12 build with the cubic tensors: ~10 s on 2 shared cores
def test_validation_isotropic_builds_the_six_x_modes(tmp_path):
    r = CliRunner().invoke(cli, ["build-modal", str(REPO / "configs" / "validation_isotropic_lco.yaml"),
                                 "--no-cache", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["mn"] == [[m, 1] for m in range(1, 7)]


def test_lock_pins_every_dependency_within_the_ranges_of_pyproject():
    lock = {}
    for line in (REPO / "requirements.lock").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==(\S+)", line.strip())
            assert m, f"requirements.lock: not an exact pin: {line!r}"
            lock[m.group(1).lower().replace("_", "-")] = m.group(2)
    assert not any(k.startswith("panelflutter") for k in lock)  # the package itself is not pinned
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    reqs = [Requirement(r) for r in project["dependencies"] + project["optional-dependencies"]["dev"]]
    for req in reqs:
        name = req.name.lower().replace("_", "-")
        assert name in lock, f"{req.name} is not pinned in requirements.lock"
        assert req.specifier.contains(lock[name], prereleases=True), f"{name}=={lock[name]} outside {req}"
    assert {"llvmlite", "pydantic-core", "distributed"} <= set(lock)  # transitive ones too


def test_makefile_has_table2_and_lock_targets_and_help_lists_them():
    out = subprocess.run(["make", "-s", "help"], cwd=REPO, capture_output=True, text=True, timeout=60).stdout
    assert re.search(r"^\s+table2\s", out, re.M) and re.search(r"^\s+lock\s", out, re.M), out
    mk = (REPO / "Makefile").read_text()
    assert re.search(r"^table2:.*\n\t\$\(PY\) studies/table2_bimorph\.py$", mk, re.M)
    assert re.search(r"^\$\(STAMP\): pyproject\.toml \$\(LOCK\)", mk, re.M)
    assert "pip install -c $(LOCK) -e '.[dev]'" in mk
