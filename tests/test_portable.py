"""Records survive a change of machine: perturbations that change round-off, not physics (quick form of
``make test-portable``).

``tests/regression/perturb.py`` holds the perturbations (BLAS threads, 1e-13 matrix noise, permuted
and mirrored DOF numbering); ``tests/regression/portable.py`` recomputes studies under each one.
"""
import pytest

from tests.regression import perturb, portable, regress


@pytest.fixture(scope="module")
def reference_model():
    return perturb.demo_model(None)


def _default_blas_threads() -> int:
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    return max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")


@pytest.mark.parametrize("name", list(perturb.PERTURBATIONS))
def test_perturbation_changes_round_off_not_physics(name, reference_model):
    """The modal matrices move at round-off level (1e-17..1e-9 of their largest entry), the frequencies
    by less than 1e-8 and the (m, n) labels not at all."""
    if name.startswith("blas") and int(name[4:]) == _default_blas_threads():
        pytest.skip(f"{name[4:]} BLAS threads is this machine's default: the unperturbed path")
    r = perturb.fp_effect(name, reference_model)
    assert 0.0 < r["matrix_rel_diff"] < 1e-9, r
    assert r["frequency_rel_diff"] < 1e-8, r
    assert r["labels_equal"], r


def test_renumbered_mesh_is_the_same_mesh():
    """Permuted and mirrored numberings: same node set, same triangles as point sets, same cells, same edges."""
    import numpy as np

    from panelflutter_cli.fe.mesh import rect_mesh

    m = rect_mesh(0.3, 0.2, 4, 3)
    rng = np.random.default_rng(0)
    for numbering in (perturb._random_numbering, perturb._mirror_numbering):
        p = perturb.renumber(m, *numbering(m, rng))
        key = lambda mesh: sorted((int(c), tuple(sorted(map(tuple, mesh.nodes[t].round(12).tolist()))))
                                  for c, t in zip(mesh.cell, mesh.tris))
        assert key(p) == key(m)
        for e in ("x0", "xa", "y0", "yb"):
            assert sorted(map(tuple, p.nodes[p.edge_nodes(e)].tolist())) == sorted(map(tuple, m.nodes[m.edge_nodes(e)].tolist()))
        xy = p.nodes[p.tris]
        area2 = (xy[:, 1, 0] - xy[:, 0, 0]) * (xy[:, 2, 1] - xy[:, 0, 1]) - (xy[:, 2, 0] - xy[:, 0, 0]) * (xy[:, 1, 1] - xy[:, 0, 1])
        assert (area2 > 0).all(), "triangles must stay counter-clockwise"
        assert not np.array_equal(p.tris, m.tris)


@pytest.mark.parametrize("study", portable.QUICK_STUDIES)
def test_quick_study_within_tolerance_under_every_perturbation(study):
    ok, lines = portable.check(study, portable.runs(study))
    assert ok, "\n".join(l for l in lines if "FAIL" in l)


def test_harness_fails_when_a_quantity_moves(monkeypatch):
    """A run whose value is off by more than the record's tolerance is a FAIL; one within it is OK."""
    rec = regress.load("table2_bimorph")
    monkeypatch.setattr(regress, "load", lambda name: rec)
    q = sorted(rec["values"])[0]
    tol = regress.tolerance(rec, q)
    within = {"none": dict(rec["values"]), "blas1": dict(rec["values"], **{q: rec["values"][q] * (1 + 0.5 * tol)})}
    beyond = dict(within, blas1=dict(rec["values"], **{q: rec["values"][q] * (1 + 2 * tol)}))
    assert portable.check("table2_bimorph", within)[0]
    ok, lines = portable.check("table2_bimorph", beyond)
    assert not ok and any("FAIL (blas1)" in l for l in lines), lines
