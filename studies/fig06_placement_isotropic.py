"""Fig. 6: optimal self-sensing actuator (NFCG) and sensor (NKFEG) placement on the SS isotropic square.

Case ``isotropic_square_piezo`` (10x10 mesh, one PZT5A patch per cell, 16 modes (1,1)..(4,4),
c_a = 0.01, zeta = 0.01, r = 1) at ``placement.lambda`` = 800 for yaw 0, 15, ..., 90 deg; the
12 best cells and the best 12-cell rectangle per yaw, and the grouped configuration over
0..90 deg (:func:`panelflutter_cli.placement.layout.group`). Quick mode: 6x6 mesh, 9 modes, 6 cells,
yaw 0/45/90.

On the square, mirror-image rectangles tie at yaw 0, 45 and 90 deg (equal sums in exact
arithmetic); scores within ``placement.TIE_RTOL`` are ties and the lowest corner (j0, i0) is
taken, so the rectangles are the same on every machine. The tied rectangles of each yaw are
listed (``actuator_rect_tied``, ``sensor_rect_tied``, chosen one first) and counted in the summary.
"""
from __future__ import annotations

import time

import numpy as np

try:
    from studies import common
except ImportError:
    import common

from panelflutter_cli import placement as pl
from panelflutter_cli.plots.placement import placement_grid
from panelflutter_cli.stages.placement import run_placement

NAME = "fig06_placement_isotropic"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
YAWS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
QUICK = ["mesh.nx=6", "mesh.ny=6", "modes.count=9", "modes.mn_max=[3,3]", "placement.n_elements=6"]


def span(cells, nx: int) -> str:
    """``i a-b, j c-d`` of a set of cells."""
    i, j = [c % nx for c in cells], [c // nx for c in cells]
    return f"i {min(i)}-{max(i)}, j {min(j)}-{max(j)}"


def compute(case_name: str, quick: bool) -> dict:
    """Placement maps, cells, rectangles and configurations of one case (the cached placement stage)."""
    yaws = [0.0, 45.0, 90.0] if quick else YAWS
    c = common.case(case_name, (QUICK if quick else []) + [f"placement.yaw_deg={yaws}"])
    t0 = time.perf_counter()
    c, res, _, _ = run_placement(c, common.cache_dir())
    confs = res.configurations
    nx, ny, n = c.mesh.nx, c.mesh.ny, c.placement.n_elements

    def tied(values):
        return [span(pl.rect_cells(*r, nx), nx) for r in pl.best_rectangle_candidates(values, nx, ny, n)]
    return {"quick": quick, "case": case_name, "nx": c.mesh.nx, "ny": c.mesh.ny, "a": c.panel.a, "b": c.panel.b,
            "lambda": c.placement.lam, "n_elements": c.placement.n_elements, "yaw_deg": res.yaw_deg,
            "coordinates": "NFCG/NKFEG in the omega-scaled design coordinates; cell c = i + nx j",
            "nfcg": list(res.nfcg), "nkfeg": list(res.nkfeg),
            "actuator_cells": res.actuator_cells, "sensor_cells": res.sensor_cells,
            "actuator_rect": res.actuator_rect, "sensor_rect": res.sensor_rect,
            "tie_rtol": pl.TIE_RTOL, "actuator_rect_tied": [tied(v) for v in res.nfcg],
            "sensor_rect_tied": [tied(v) for v in res.nkfeg],
            "residuals": res.residuals,
            "configurations": confs, "grouped": confs["grouped"], "wall_s": time.perf_counter() - t0}


def leading_fraction(cells, nx: int, ny: int, yaw: float) -> float:
    """Fraction of cells upstream of the panel centre along the flow direction at ``yaw``."""
    t = np.deg2rad(yaw)
    i, j = np.array(cells) % nx, np.array(cells) // nx
    s = (i + 0.5 - nx / 2) / nx * np.cos(t) + (j + 0.5 - ny / 2) / ny * np.sin(t)
    return float(np.mean(s < 0))


def main(quick: bool = False) -> dict:
    """Compute Fig. 6; writes ``studies/out/fig06_placement_isotropic.json``."""
    res = compute("isotropic_square_piezo", quick)
    nx, ny = res["nx"], res["ny"]
    summary = []
    for k, yaw in enumerate(res["yaw_deg"]):
        summary.append((f"yaw {yaw:g}: actuator rectangle (NFCG)", span(res["actuator_rect"][k], nx),
                        "LE" if yaw in (0.0, 90.0) else None))
        summary.append((f"yaw {yaw:g}: sensor rectangle (NKFEG)", span(res["sensor_rect"][k], nx),
                        "TE" if yaw in (0.0, 90.0) else None))
        summary.append((f"yaw {yaw:g}: actuator rectangles tied for best", len(res["actuator_rect_tied"][k]),
                        None))
        summary.append((f"yaw {yaw:g}: sensor rectangles tied for best", len(res["sensor_rect_tied"][k]),
                        None))
        summary.append((f"yaw {yaw:g}: best NFCG cells upstream (fraction)",
                        leading_fraction(res["actuator_cells"][k], nx, ny, yaw), 1.0))
        summary.append((f"yaw {yaw:g}: best NKFEG cells downstream (fraction)",
                        1.0 - leading_fraction(res["sensor_cells"][k], nx, ny, yaw), 1.0))
    g = res["grouped"]
    summary.append(("grouped: patches", " ".join(p["name"] for p in g["patches"]), "0LE 90LE 0TE 90TE"))
    summary.append(("grouped: % of panel covered", 100.0 * sum(len(p["cells"]) for p in g["patches"]) / (nx * ny), 48.0))
    res["summary"] = summary
    common.save_json(NAME, res)
    return res


def plot(res: dict) -> None:
    """Fig. 6 grid."""
    common.save_png(placement_grid(res, case=res["case"]), NAME)

if __name__ == "__main__":
    plot(common.cli_main(main))
