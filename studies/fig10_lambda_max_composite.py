"""Fig. 10: lambda_max vs yaw (LQR/EKF, PZT5A actuators, three displacement sensors) of the composite
panel, with PZT5A in place of the 0-deg plies only in the patch cells, beside the suppression maps.

The panel is ``configs/composite_rect_patches.yaml`` (lambda in the graphite/epoxy D110). Actuator
configurations from :func:`panelflutter_cli.placement.optimal_configurations` (placement on the
PZT-on-every-cell candidate model); sensors at (3a/4, b/2), (3a/4, 3b/4), (a/2, 3b/4) (the case's).
``lambda_cr_open`` is the flutter boundary of ``composite_rect.yaml`` (no piezo) on the same mesh
and modes. lambda_max by the protocol of :mod:`panelflutter_cli.stages.lambda_max`. Full run: 10x10
mesh, 16 modes, horizon 1.0 s; quick: 6x6, 4 modes, 2 yaws, 0.2 s.
"""
from __future__ import annotations

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.placement import optimal_configurations, placement_case
from panelflutter_cli.plots.control import lambda_max_composite
from panelflutter_cli.plots.suppression import suppression_maps
from panelflutter_cli.stages.sweep import run_sweep
from panelflutter_cli.stages.sweep_plan import with_configurations

try:
    from studies.fig08_lambda_max_isotropic import grid_brackets, per_yaw, sweep_record
except ImportError:  # run as a script from studies/
    from fig08_lambda_max_isotropic import grid_brackets, per_yaw, sweep_record

NAME = "fig10_lambda_max_composite"
#: full mode: one core (``run_all.py`` runs it beside the other lambda_max figure, each sweep in
#: its own process: the two end together instead of each leaving a core idle while its last searches
#: finish); quick mode: both cores (its sweep is a handful of searches)
CORES = 1
CORES_QUICK = 2
YAWS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
PAPER = {"opt45_min": 750.0, "grouped_min": 900.0, "open_min": 185.0, "open": {0.0: 315.0, 45.0: 250.0, 90.0: 185.0}}


def overrides(quick: bool) -> list[str]:
    ov = ["control.controller=lqr-ekf", "simulation.control_on=0.02"]
    if quick:
        # the case's patches re-laid on the 6x6 mesh (the sweep replaces them by its configurations)
        return ov + common.mesh_overrides(True) + [
                    "piezo.patches=[{name: 0LE, cells: [7, 13, 19]}, {name: 90LE, cells: [8, 9, 10]}]",
                    "modes.count=4", "placement.n_elements=4",
                                                   "simulation.duration=0.2", "simulation.recheck_duration=0.4"]
    return ov + ["mesh.nx=10", "mesh.ny=10", "simulation.duration=1.0"]


def main(quick: bool = False, jobs: int | None = None) -> dict:
    """The study (``jobs``: sweep workers; default the cores ``run_all.py`` gave it, else 2)."""
    jobs = common.study_jobs() if jobs is None else jobs
    yaws = [0.0, 90.0] if quick else YAWS
    ov = overrides(quick)
    base = common.case("composite_rect_patches", ov)
    confs = optimal_configurations(base, yaws, model=common.model_of(placement_case(base)))
    res = run_sweep(with_configurations(base, confs, yaws), common.cache_dir(), jobs=jobs, progress=print)
    open_case = common.case("composite_rect", [o for o in ov if o.startswith(("mesh.", "modes."))])
    m_open = common.model_of(open_case)
    lcr_open = [float(flutter_boundary(m_open, y, open_case.aero.ca).lambda_cr) for y in yaws]
    lmax = {k: v.tolist() for k, v in res.lambda_max.items()}
    grid = grid_brackets(res, yaws)
    summary = [(f"open-loop lambda_cr at {y:g} deg", lcr_open[yaws.index(y)], p)
               for y, p in PAPER["open"].items() if y in yaws]
    summary.append(("open-loop min lambda_cr", min(lcr_open), PAPER["open_min"]))
    summary += [(f"lambda_cr with PZT in the patch cells at {y:g} deg", float(res.lambda_cr[yaws.index(y)]), None)
                for y in (0.0, 45.0, 90.0) if y in yaws]
    # compared: min over yaw of lambda_max as the bracket [min of the lambda_max, min of the first
    # failures] (adjacent protocol grid points), by overlap
    for conf, paper in (("opt45", PAPER["opt45_min"]), ("grouped", PAPER["grouped_min"]), ("opt0", None)):
        g = np.asarray(grid[conf], float)
        summary.append((f"{conf} min lambda_max: [lambda_max, first failure]",
                        [float(g[:, 0].min()), float(g[:, 1].min())], paper))
    out = {"yaw_deg": yaws, "lambda_max": lmax, "lambda_max_grid_bracket": grid, "lambda_cr_open": lcr_open,
           "lambda_cr_piezo": res.lambda_cr.tolist(),
           "lambda_suppressed_max": per_yaw(res, yaws, "lambda_suppressed_max"),
           **sweep_record(res, yaws, confs, quick, summary)}
    common.save_json(NAME + ("_quick" if quick else ""), out)
    return out


def plot(out: dict) -> None:
    """lambda_max against yaw per configuration, with the open-loop lambda_cr."""
    fig = suppression_maps(out["yaw_deg"], out["suppression_maps"], lambda_max=out["lambda_max"],
                           curve=lambda ax: lambda_max_composite(out, ax))
    common.save_png(fig, NAME + ("_quick" if out["quick"] else ""), cases=("composite_rect_patches",))


if __name__ == "__main__":
    plot(common.cli_main(main))
