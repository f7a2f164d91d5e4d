"""Heated SS aluminium square (immovable edges): thermal buckling, post-buckling and the stability regions.

Beyond the paper. ``configs/isotropic_square_thermal.yaml``: delta_T_cr of the modal model against
the plate closed form ``pi^2 h^2 / (6 alpha (1 + nu) a^2)``; the (1,1)-dominated post-buckled
deflection at delta_T / delta_T_cr = 2 against the single-mode closed form
``(W/h)^2 = 8 (r - 1) / (3 (1 + nu) (3 - nu))`` (derived for straight edges that slide along
themselves; the immovable edges used here add the tangential constraint); the flat panel's linear
lambda_cr at delta_T / delta_T_cr = 0.5 and 0.9; and the region map of ``flutter thermal-map``
(labels flat-stable, buckled-stable, LCO, non-periodic over lambda x delta_T / delta_T_cr, yaw 0,
c_a = 0.01) with its LCO amplitude curves. Quick mode: 8 x 8 mesh, the four x-modes (1,1)..(4,1),
a 6 x 5 grid; full mode: 12 x 12 mesh, 16 modes, a 20 x 13 grid on 2 workers.
"""
from __future__ import annotations

import time

import numpy as np

try:
    from studies import common
except ImportError:
    import common

from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.thermal_map import LABELS
from panelflutter_cli.plots.thermal import thermal_map_figure
from panelflutter_cli.rom import thermal
from panelflutter_cli.stages.base import load_or_run
from panelflutter_cli.stages.thermal_map import THERMAL_MAP

NAME = "thermal_regions"
#: quick mode runs in this process (no workers): `run_all.py` may run it beside another one-core study
CORES_QUICK = 1
CASE = "isotropic_square_thermal"


def overrides(quick: bool) -> list[str]:
    """Mesh, modes and map grid of the quick or the full study."""
    if quick:
        return ["mesh.nx=8", "mesh.ny=8", "modes.mn_max=[4,1]", "modes.count=4",
                "thermal.map_lambda=[100,250,400,550,700,850]", "thermal.map_ratio=[0,0.5,1,1.5,2.5]",
                "thermal.map_t_end=1.5"]
    return ["thermal.map_t_end=1.5"]


def main(quick: bool = False) -> dict:
    c = common.case(CASE, overrides(quick))
    model = common.model_of(c)
    mat = c.plies()[0].material
    a, h, nu, alpha = c.panel.a, c.panel.h, mat.nu, mat.alpha
    dT_ref = np.pi**2 * h**2 / (6 * alpha * (1 + nu) * a**2)
    post = thermal.buckled_branch(model, [1.25, 1.5, 1.75, 2.0])[-1].w_max_h
    post_ref = float(np.sqrt(8 / (3 * (1 + nu) * (3 - nu))))
    flat = flat_boundaries(model, c.aero.ca)
    summary = [("delta_T_cr [K]", model.delta_T_cr, dT_ref),
               ("post-buckled W_max/h at dT/dT_cr = 2", post, post_ref)]
    return run_map(NAME, c, model, quick, summary, flat)


def flat_boundaries(model, ca: float, ratios=(0.0, 0.5, 0.9)) -> dict:
    """The flat heated panel's linear lambda_cr at yaw 0 per delta_T / delta_T_cr."""
    return {r: flutter_boundary(thermal.heated_model(model, r * model.delta_T_cr), 0.0, ca).lambda_cr
            for r in ratios}


def run_map(name: str, c, model, quick: bool, summary: list, flat: dict) -> dict:
    """Run (or read) the thermal map of case ``c``, add the flat boundaries and the label counts to
    ``summary`` and write the study's JSON as ``name``."""
    t0 = time.perf_counter()
    res, _, cached = load_or_run(THERMAL_MAP, c, common.cache_dir(), jobs=1 if quick else 2)
    wall = time.perf_counter() - t0
    counts = {lab: int(np.sum(res.grid["label"] == i)) for i, lab in enumerate(LABELS)}
    summary = summary + [(f"flat lambda_cr at dT/dT_cr = {r:g}", v, None) for r, v in flat.items()]
    # informational (not in the regression record): a grid point next to a region boundary may
    # change label with the round-off of the time integration on another machine
    summary += [(f"(info) map points {lab}", n, None) for lab, n in counts.items()]
    out = {"quick": quick, "n_modes": model.n, "delta_T_cr": model.delta_T_cr, "map": res.to_json(),
           "map_wall_s": wall, "map_cached": cached, "summary": summary}
    common.save_json(name, out)
    return {**out, "result": res}


def plot(res: dict) -> None:
    """The region map and the LCO amplitude curves."""
    title = f"heated SS aluminium square, yaw 0, {res['n_modes']} modes"
    common.save_png(thermal_map_figure(res["result"], LABELS, title), NAME, cases=(CASE,))


if __name__ == "__main__":
    plot(common.cli_main(main))
