"""Heated composite rectangle ([0/45/-45/90]s graphite-epoxy, SS, immovable edges): thermal buckling and
the stability regions.

Beyond the paper. ``configs/composite_rect_thermal.yaml``: delta_T_cr of the modal model (the
independent Ritz check of the same stack is ``tests/test_thermal.py``), the flat panel's linear
lambda_cr at delta_T / delta_T_cr = 0, 0.5 and 0.9, and the region map of ``flutter thermal-map``
(flat-stable, buckled-stable, LCO, non-periodic over lambda x delta_T / delta_T_cr, yaw 0,
c_a = 0.01) on a lambda grid in multiples of the unheated lambda_cr. Quick mode: 8 x 8 mesh, 4 modes,
a 6 x 5 grid; full mode: 12 x 12 mesh, 16 modes, a 12 x 9 grid on 2 workers.
"""
from __future__ import annotations

import numpy as np

try:
    from studies import common
    from studies.thermal_regions import flat_boundaries, run_map
except ImportError:
    import common
    from thermal_regions import flat_boundaries, run_map

from panelflutter_cli.dynamics.thermal_map import LABELS
from panelflutter_cli.plots.thermal import thermal_map_figure

NAME = "thermal_composite"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
CASE = "composite_rect_thermal"
#: lambda grid of the map in multiples of the unheated lambda_cr, and the temperature ratios
QUICK_GRID = ((0.2, 0.5, 0.8, 1.1, 1.4, 1.7), (0.0, 0.5, 1.0, 1.5, 2.5))
FULL_GRID = (tuple(np.round(np.linspace(0.1, 2.0, 12), 3)), (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0))


def overrides(quick: bool) -> list[str]:
    """Mesh and modes of the quick or the full study."""
    base = ["thermal.map_t_end=1.5"]
    return base + (["mesh.nx=8", "mesh.ny=8", "modes.count=4"] if quick else [])


def main(quick: bool = False) -> dict:
    c0 = common.case(CASE, overrides(quick))
    model = common.model_of(c0)
    flat = flat_boundaries(model, c0.aero.ca)
    lams, ratios = QUICK_GRID if quick else FULL_GRID
    grid = [f"thermal.map_lambda=[{','.join(f'{x * flat[0.0]:.2f}' for x in lams)}]",
            f"thermal.map_ratio=[{','.join(f'{r:g}' for r in ratios)}]"]
    c = common.case(CASE, overrides(quick) + grid)
    return run_map(NAME, c, model, quick, [("delta_T_cr [K]", model.delta_T_cr, None)], flat)


def plot(res: dict) -> None:
    """The region map and the LCO amplitude curves."""
    title = f"heated SS [0/45/-45/90]s graphite-epoxy rectangle, yaw 0, {res['n_modes']} modes"
    common.save_png(thermal_map_figure(res["result"], LABELS, title), NAME, cases=(CASE,))


if __name__ == "__main__":
    plot(common.cli_main(main))
