"""Fig. 9: optimal actuator placement (NFCG only) on the SS [pzt/45/-45/90]s composite rectangle.

Case ``composite_rect_piezo`` (0.381 x 0.305 m, PZT5A replacing the outer 0-deg plies, 10x10
mesh, one patch per cell, 16 lowest modes, c_a = 0.01, zeta = 0.01) at lambda = 800 (paper)
for yaw 0..90 deg; displacement sensors, so only actuator rectangles are grouped (paper
Fig. 9f: two actuators). Quick mode: 6x6 mesh, 9 modes, 6 cells, yaw 0/45/90. The laminate's
D16/D26 terms break the mirror symmetry, so no two rectangles tie (within
``placement.TIE_RTOL``); the summary counts the rectangles tied for best (1: a unique optimum).
"""
from __future__ import annotations

try:
    from studies import common
    from studies.fig06_placement_isotropic import compute, leading_fraction, span
except ImportError:
    import common
    from fig06_placement_isotropic import compute, leading_fraction, span

from panelflutter_cli.plots.placement import placement_grid

NAME = "fig09_placement_composite"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1


def main(quick: bool = False) -> dict:
    """Compute Fig. 9; writes ``studies/out/fig09_placement_composite.json``."""
    res = compute("composite_rect_piezo", quick)
    nx, ny = res["nx"], res["ny"]
    for k in ("nkfeg", "sensor_cells", "sensor_rect", "sensor_rect_tied"):
        res.pop(k)
    summary = []
    for k, yaw in enumerate(res["yaw_deg"]):
        summary.append((f"yaw {yaw:g}: actuator rectangle (NFCG)", span(res["actuator_rect"][k], nx),
                        "LE" if yaw in (0.0, 90.0) else None))
        summary.append((f"yaw {yaw:g}: actuator rectangles tied for best", len(res["actuator_rect_tied"][k]), None))
        summary.append((f"yaw {yaw:g}: best NFCG cells upstream (fraction)",
                        leading_fraction(res["actuator_cells"][k], nx, ny, yaw), 1.0))
    g = res["grouped"]
    summary.append(("grouped: actuators", " ".join(p["name"] for p in g["patches"]), "0 deg + 90 deg"))
    summary.append(("grouped: number of actuators", len(g["patches"]), 2))
    res["summary"] = summary
    common.save_json(NAME, res)
    return res


def plot(res: dict) -> None:
    """Fig. 9 grid (NFCG)."""
    common.save_png(placement_grid(res, maps=("nfcg",), case=res["case"]), NAME)


if __name__ == "__main__":
    plot(common.cli_main(main))
