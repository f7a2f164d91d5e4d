"""Fig. 10: lambda_max vs yaw (LQR/EKF, PZT5A actuators, three displacement sensors) of the composite panel.

Actuator configurations from :func:`panelflutter_cli.placement.optimal_configurations` of
``composite_rect_piezo.yaml``; sensors at (3a/4, b/2), (3a/4, 3b/4), (a/2, 3b/4) (the case's).
``lambda_cr_open`` is the flutter boundary of ``composite_rect.yaml`` (no piezo) on the same mesh
and modes. Full run: 10x10 mesh, 16 modes, horizon 1.0 s, ``search_tol`` 50; quick: 6x6, 4 modes, 2 yaws.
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
from panelflutter_cli.stages.sweep import run_sweep
from panelflutter_cli.stages.sweep_plan import with_configurations

try:
    from studies.fig08_lambda_max_isotropic import grid_brackets, not_monotone
except ImportError:  # run as a script from studies/
    from fig08_lambda_max_isotropic import grid_brackets, not_monotone

NAME = "fig10_lambda_max_composite"
YAWS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
PAPER = {"opt45_min": 750.0, "grouped_min": 900.0, "open_min": 185.0, "open": {0.0: 315.0, 45.0: 250.0, 90.0: 185.0}}


def overrides(quick: bool) -> list[str]:
    ov = ["control.controller=lqr-ekf", "simulation.control_on=0.02"]
    if quick:
        return ov + common.mesh_overrides(True) + ["modes.count=4", "placement.n_elements=4",
                                                   "simulation.duration=0.2", "simulation.search_tol=100"]
    return ov + ["mesh.nx=10", "mesh.ny=10", "simulation.duration=1.0", "simulation.search_tol=50"]


def main(quick: bool = False, jobs: int = 2) -> dict:
    yaws = [0.0, 90.0] if quick else YAWS
    ov = overrides(quick)
    base = common.case("composite_rect_piezo", ov)
    confs = optimal_configurations(base, yaws, model=common.model_of(placement_case(base)))
    res = run_sweep(with_configurations(base, confs, yaws), common.cache_dir(), jobs=jobs, progress=print)
    open_case = common.case("composite_rect", [o for o in ov if o.startswith(("mesh.", "modes."))])
    m_open = common.model_of(open_case)
    lcr_open = [float(flutter_boundary(m_open, y, open_case.aero.ca).lambda_cr) for y in yaws]
    lmax = {k: v.tolist() for k, v in res.lambda_max.items()}
    grid, bis = grid_brackets(res, yaws), grid_brackets(res, yaws, "bracket")
    tol = base.simulation.search_tol
    summary = [(f"open-loop lambda_cr at {y:g} deg", lcr_open[yaws.index(y)], p)
               for y, p in PAPER["open"].items() if y in yaws]
    summary.append(("open-loop min lambda_cr", min(lcr_open), PAPER["open_min"]))
    # compared: min over yaw of lambda_max as its x1.3 search-grid bracket (by overlap); the bisection
    # inside it moves with round-off (see fig08_lambda_max_isotropic), so its bracket and value are "(info) "
    for conf, paper in (("opt45", PAPER["opt45_min"]), ("grouped", PAPER["grouped_min"]), ("opt0", None)):
        g, bb = np.asarray(grid[conf], float), np.asarray(bis[conf], float)
        # min over yaw of bracketed values: [min of the lower ends, min of the upper ends], by overlap
        summary += [(f"{conf} min lambda_max: x1.3 grid bracket", [float(g[:, 0].min()), float(g[:, 1].min())], paper),
                    (f"(info) {conf} min lambda_max: bisection bracket (to {tol:g})",
                     [float(bb[:, 0].min()), float(bb[:, 1].min())], paper),
                    (f"(info) {conf} min lambda_max, bisection to {tol:g}", float(np.min(lmax[conf])), paper)]
    out = {"yaw_deg": yaws, "lambda_max": lmax, "lambda_max_grid_bracket": grid, "lambda_cr_open": lcr_open,
           "lambda_cr_piezo": res.lambda_cr.tolist(),
           "configurations": {k: v["patches"] for k, v in confs.items()}, "sweep_artifact": str(res.artifact),
           "not_monotone": not_monotone(res),
           "quick": quick, "summary": summary}
    summary.append(("(info) lambda_max points suppressed again above the first failure",
                    len(out["not_monotone"]), None))
    common.save_json(NAME + ("_quick" if quick else ""), out)
    return out


def plot(out: dict) -> None:
    """lambda_max against yaw per configuration, with the open-loop lambda_cr."""
    common.save_png(lambda_max_composite(out), NAME + ("_quick" if out["quick"] else ""))


if __name__ == "__main__":
    plot(common.cli_main(main))
