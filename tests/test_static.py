"""Piezoelectric actuation against paper Table 2 (PVDF bimorph cantilever, 5 x 2 MIN3 mesh, 1 V)."""
from pathlib import Path

import numpy as np
import pytest

from panelflutter_cli.case import load_case
from panelflutter_cli.rom.static import static_piezo_deflection

CASE = Path(__file__).resolve().parents[1] / "configs" / "bimorph.yaml"
X = np.array([0.02, 0.04, 0.06, 0.08, 0.10])
PAPER_SOLID_FE = np.array([0.138, 0.552, 1.242, 2.208, 3.450]) * 1e-7   # Table 2, solid FE (ref. 19)
PAPER_MIN3 = np.array([0.149, 0.587, 1.289, 2.256, 3.48]) * 1e-7        # Table 2, the paper's MIN3


def _line(case, volts):
    nodes, w = static_piezo_deflection(case, volts)
    xs = np.unique(nodes[:, 0])
    return np.interp(X, xs, [w[np.isclose(nodes[:, 0], x)].mean() for x in xs])


def test_table2_bimorph_deflection():
    case = load_case(CASE)
    w = np.abs(_line(case, [0.5]))       # 1 V across the series bimorph = 0.5 V per layer
    # the same element, the same mesh: within 2.5 % of the paper's MIN3 column at every station
    assert np.allclose(w, PAPER_MIN3, rtol=0.025)
    # tip deflection within 2 % of the solid finite-element reference
    assert w[-1] == pytest.approx(PAPER_SOLID_FE[-1], rel=0.02)


def test_bimorph_linear_in_voltage_and_pure_bending():
    case = load_case(CASE)
    w1, w2 = _line(case, [0.5]), _line(case, [-1.0])
    assert np.allclose(w2, -2.0 * w1, rtol=1e-10)
    # deflection grows as x^2 along a cantilever under a uniform moment
    assert np.allclose(w1 / w1[-1], (X / X[-1]) ** 2, atol=0.03)
