"""Paper Table 2: static deflection of the clamped PVDF bimorph cantilever under 1 V (MIN3 5 x 2 mesh)."""
from __future__ import annotations

import numpy as np

try:
    from studies.common import save_json
except ImportError:  # run as a script from studies/
    from common import save_json

from panelflutter_cli.case import load_case
from panelflutter_cli.rom.static import static_piezo_deflection

from pathlib import Path

CASE = Path(__file__).resolve().parents[1] / "configs" / "bimorph.yaml"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
X_CM = [2.0, 4.0, 6.0, 8.0, 10.0]
# paper Table 2 (1e-7 m): reference values for comparison only
PAPER_MIN3 = [0.149, 0.587, 1.289, 2.256, 3.48]
PAPER_SOLID = [0.138, 0.552, 1.242, 2.208, 3.450]


def beam_theory(x, case) -> np.ndarray:
    """Euler-Bernoulli bimorph: w = 3 d31 V x^2 / (2 t^2), series bimorph, V across the total thickness t."""
    t = case.panel.h
    d31 = case.plies()[0].material.d31
    return 1.5 * abs(d31) * 1.0 * np.asarray(x) ** 2 / t**2


def main(quick: bool = False, overrides=()) -> dict:
    case = load_case(CASE, list(overrides))
    # 1 V across the total thickness of the series bimorph = 0.5 V across each layer
    nodes, w = static_piezo_deflection(case, [0.5])
    x = np.unique(nodes[:, 0])
    wline = np.array([w[np.isclose(nodes[:, 0], xi)].mean() for xi in x])
    ours = np.interp(np.array(X_CM) / 100.0, x, wline)
    sign = np.sign(ours[-1]) or 1.0
    ours = sign * ours
    beam = beam_theory(np.array(X_CM) / 100.0, case)
    out = {"x_cm": X_CM, "deflection_1e-7m": (ours / 1e-7).tolist(), "beam_theory_1e-7m": (beam / 1e-7).tolist(),
           "paper_min3_1e-7m": PAPER_MIN3, "paper_solid_1e-7m": PAPER_SOLID,
           "summary": [(f"bimorph w({xc:g} cm) [1e-7 m]", float(o / 1e-7), p) for xc, o, p in zip(X_CM, ours, PAPER_SOLID)]}
    save_json("table2_bimorph", out)
    return out


if __name__ == "__main__":
    r = main()
    print(f"{'x [cm]':>7} {'ours':>8} {'beam':>8} {'solid FE':>9} {'paper MIN3':>11}")
    for i, xc in enumerate(r["x_cm"]):
        print(f"{xc:7.1f} {r['deflection_1e-7m'][i]:8.4f} {r['beam_theory_1e-7m'][i]:8.4f} "
              f"{r['paper_solid_1e-7m'][i]:9.3f} {r['paper_min3_1e-7m'][i]:11.3f}")
