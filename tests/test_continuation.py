"""Pseudo-arclength continuation and its stability on an oscillator with a subcritical Hopf and a fold.

Reference (first-order averaging). ``x'' - eps (mu + a x^2 - b x^4) x' + x = 0`` is
``x'' + x = eps g(x, x')``; with ``x = r cos(phi)``, ``x' = -r sin(phi)`` and averaging over phi
(``<sin^2> = 1/2``, ``<cos^2 sin^2> = 1/8``, ``<cos^4 sin^2> = 1/16``)::

    r' = (eps r / 2) (mu + a r^2 / 4 - b r^4 / 8) + O(eps^2).

Periodic solutions: ``mu = -a s/4 + b s^2/8`` (s = r^2). They are born at mu = 0 towards mu < 0
(subcritical Hopf), and the branch folds at ``s = a/b``: ``mu_fold = -a^2/(8b)``, ``r_fold = sqrt(a/b)``.
The nontrivial Floquet multiplier is ``exp(2 pi eps r (a r - b r^3) / 4)``: the lower branch
(r < r_fold) unstable, the upper one stable. The corrections are O(eps^2): with eps = 0.05 below 1 %.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
import pytest
from click.testing import CliRunner

from conftest import CONFIGS
from panelflutter_cli.cli.main import cli
from panelflutter_cli.plots.bifurcation import bifurcation_diagram
from panelflutter_cli.stages.lco import LcoBifurcation, LcoBranch

from panelflutter_cli.dynamics.bifurcation import analyse, detect
from panelflutter_cli.dynamics.continuation import (HBProblem, Settings, aft_samples, branch_from_hopf,
                                                    continue_branch, hopf_start, trig_basis)

EPS, A, B = 0.05, 1.0, 1.0
MU_FOLD, R_FOLD = -A * A / (8 * B), np.sqrt(A / B)


@dataclass(frozen=True)
class Rayleigh5:
    """``x'' - eps (mu + a x^2 - b x^4) x' + x = 0``, mu the parameter; force of degree 5 in (x, x')."""

    eps: float = EPS
    a: float = A
    b: float = B
    n: int = 1
    degree: int = 5
    x_scale: float = 1.0
    lam_scale: float = 1.0

    def matrices(self, lam):
        e = self.eps
        return np.eye(1), np.array([[-e * lam]]), np.eye(1), np.array([[-e]]), np.zeros((1, 1))

    def force_samples(self, q, v):
        return -self.eps * (self.a * q ** 2 - self.b * q ** 4) * v

    def jacobian_samples(self, q, v):
        e = self.eps
        return (-e * (2 * self.a * q - 4 * self.b * q ** 3) * v)[:, :, None], \
            (-e * (self.a * q ** 2 - self.b * q ** 4))[:, :, None]

    def amplitude(self, X):
        H = (X.shape[0] - 1) // 2
        return float(np.abs(trig_basis(H, 512) @ X).max())


SET = Settings(ds=0.02, ds_max=0.05, amp_max=2.5, harmonics=1, h_max=9, energy_fraction=1e-10,
               lam_min=-1.0, lam_max=1.0)


@pytest.fixture(scope="module")
def branch():
    osc = Rayleigh5()
    res = branch_from_hopf(osc, 0.0, 1.0, np.array([1.0 + 0j]), SET)
    br = analyse(osc, res)
    return osc, res, br, detect(osc, res.tracer, br, hopf=(0.0, 1.0))


def test_subcritical_hopf_and_fold_by_averaging(branch):
    _, res, br, bif = branch
    kinds = [b.kind for b in bif]
    assert kinds == ["hopf", "fold"], bif
    assert bif[0].note == "subcritical" and bif[0].lam == 0.0
    fold = bif[1]
    assert fold.lam == pytest.approx(MU_FOLD, rel=0.01)
    assert fold.amplitude == pytest.approx(R_FOLD, rel=0.01)
    # the branch went round the fold and on to mu > 0 (the upper branch)
    assert br.lam.min() < MU_FOLD * 0.99 and br.lam[-1] > 0.5


def test_stability_by_averaging(branch):
    osc, _, br, _ = branch
    r = br.amplitude
    lower, upper = r < 0.9 * R_FOLD, r > 1.1 * R_FOLD
    assert not br.stable[lower].any() and br.stable[upper].all()
    for k in np.flatnonzero(lower | upper)[::5]:
        f = br.floquet[k]
        assert f.trivial_error < 1e-8
        ref = np.exp(2 * np.pi * EPS * r[k] * (A * r[k] - B * r[k] ** 3) / 4)
        assert abs(f.nontrivial[0] - ref) < 0.01 * max(abs(np.log(ref)), 0.05)


def test_adaptive_harmonics(branch):
    osc, _, br, _ = branch
    assert br.harmonics[0] < br.harmonics[-1] <= SET.h_max
    for p in br.points[::10]:
        assert p.problem(osc).harmonic_energy_share(p.x) <= SET.energy_fraction or p.H == SET.h_max


def _fold(osc, H, N):
    hb, y0, t0 = hopf_start(osc, 0.0, 1.0, np.array([1.0 + 0j]), H)
    res = continue_branch(osc, HBProblem(osc, H, N), y0, t0,
                          Settings(ds=0.02, ds_max=0.05, amp_max=2.5, harmonics=H, h_max=H, lam_min=-1, lam_max=1), 1.0)
    k = int(np.argmin([p.lam for p in res.points]))
    return res.points[k]


def test_aliasing_gives_spurious_solutions_and_the_rule_removes_them():
    """One harmonic, degree 5: the rule asks for N = 6H + 1 = 7 samples. With N = 6 the 5th harmonic
    of x^4 x' folds onto the first: the HB then has LCOs down to mu = -0.25, twice as far as the true
    fold, and they do not satisfy the alias-free equations."""
    osc = Rayleigh5()
    assert aft_samples(1, osc.degree) == 7
    bad, good = _fold(osc, 1, 6), _fold(osc, 1, 7)
    assert good.lam == pytest.approx(MU_FOLD, rel=0.01)
    assert bad.lam < 1.5 * MU_FOLD
    exact = HBProblem.alias_free(osc, 1)
    assert np.abs(exact.evaluate(bad.x, bad.omega, bad.lam)[0]).max() > 1e-3
    assert np.abs(exact.evaluate(good.x, good.omega, good.lam)[0]).max() < 1e-12


def test_cli_continuation_json_table_and_artifact(tmp_path):
    """``flutter lco --continuation``: JSON branches/bifurcations beside lambda_cr, the table, the cached
    artifact read back identically; a bad continuation key exits 2 naming the field."""
    args = ["lco", str(CONFIGS / "isotropic_square.yaml"), "--cache-dir", str(tmp_path), "--set", "mesh.nx=8",
            "--set", "mesh.ny=4", "--set", "modes.mn_max=[4,1]", "--set", "modes.count=4",
            "--set", "lco.continuation_points=25", "--continuation"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    assert "branch 0:" in r.output and "hopf" in r.output
    r2 = CliRunner().invoke(cli, args + ["--json"])
    assert r2.exit_code == 0, r2.output
    d = json.loads(r2.stdout)
    assert d["cached"] is True and d["method"] == "continuation"
    b = d["branches"][0]
    assert {"lambda", "wmax_over_h", "frequency_hz", "stable"} <= set(b)
    assert len(b["lambda"]) == len(b["stable"]) == 25
    assert d["bifurcations"][0]["kind"] == "hopf" and d["bifurcations"][0]["lambda"] == pytest.approx(d["lambda_cr"])
    assert {"kind", "lambda", "wmax_over_h", "branch"} <= set(d["bifurcations"][0])
    assert d["curve"]["lambda"] == b["lambda"]
    bad = CliRunner().invoke(cli, args + ["--set", "lco.energy_fraction=2"])
    assert bad.exit_code == 2 and "lco.energy_fraction" in bad.output
    png = tmp_path / "figs" / "bif.png"
    r3 = CliRunner().invoke(cli, args + ["--json", "--png", str(png)])   # from the cache, with the diagram
    assert r3.exit_code == 0, r3.output
    assert json.loads(r3.stdout)["png"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    no = CliRunner().invoke(cli, args[:-1] + ["--png", str(png)])        # without continuation: exit 2
    assert no.exit_code == 2 and "--png" in no.output


def test_bifurcation_diagram_styles(branch):
    """Stable runs solid, unstable dashed (sharing the point where stability changes), one marker per bifurcation."""
    osc, _, br, bif = branch
    lb = LcoBranch.of(br, 1)
    fs = [LcoBifurcation(b.kind, b.lam, b.amplitude, b.omega / (2 * np.pi), b.branch, b.note) for b in bif]
    fig, ax = plt.subplots()
    bifurcation_diagram(ax, [lb], fs, "Rayleigh", 0.0)
    styles = [(ln.get_linestyle(), len(ln.get_xdata())) for ln in ax.lines if len(ln.get_xdata()) > 1]
    n_unstable = int((~lb.stable).sum())
    # the lower (unstable) branch comes first and ends on the first stable point
    assert not lb.stable[0] and lb.stable[-1]
    assert ("--", n_unstable + 1) in styles and ("-", int(lb.stable.sum())) in styles
    markers = [ln for ln in ax.lines if ln.get_marker() in ("o", "s") and len(ln.get_xdata()) == 1]
    assert len(markers) == len(fs)
    plt.close(fig)
