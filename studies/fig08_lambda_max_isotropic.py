"""Fig. 8: lambda_max / lambda_cr vs yaw (LQR/EKF) for the yaw-0-optimal, yaw-45-optimal and grouped placements.

The ratio divides by lambda_cr of the same panel *without* piezoelectric layers (aluminium,
0.05 in, same mesh and modes) at yaw 0, as the paper does (its lambda_cr = 512).
Configurations come from :func:`panelflutter_cli.placement.optimal_configurations`; every patch
of a configuration acts and senses (self-sensing). Full run: 10x10 mesh, 16 modes, horizon 1.0 s,
bisection to ``simulation.search_tol`` = 50; quick run: 6x6 mesh, 4 modes, yaws 0 and 45.
The summary (and the regression record) gives lambda_max/lambda_cr as its bracket on the x1.3 search
grid; the bisection value inside it is informational (it moves with round-off). The figure draws the
bisection values with the grid brackets as bars.
"""
from __future__ import annotations

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.placement import optimal_configurations, placement_case
from panelflutter_cli.plots.control import lambda_max_ratio
from panelflutter_cli.stages.sweep import run_sweep
from panelflutter_cli.stages.sweep_plan import with_configurations

NAME = "fig08_lambda_max_isotropic"
YAWS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
PAPER = {"opt0": {0.0: 3.41, 45.0: 3.03, 90.0: 1.56}, "opt45": {0.0: 3.0, 45.0: 3.71, 90.0: 3.0},
         "grouped_min": 3.52, "lambda_cr_plain": 512.0}


def overrides(quick: bool) -> list[str]:
    ov = ["control.controller=lqr-ekf", "control.ekf_linearization=secant", "simulation.control_on=0.02"]
    if quick:
        return ov + common.mesh_overrides(True) + ["modes.count=4", "modes.mn_max=[2, 2]", "placement.n_elements=4",
                                                   "simulation.duration=0.2", "simulation.search_tol=100"]
    return ov + ["simulation.duration=1.0", "simulation.search_tol=50"]


def main(quick: bool = False, jobs: int = 2) -> dict:
    yaws = [0.0, 45.0] if quick else YAWS
    ov = overrides(quick)
    base = common.case("isotropic_square_piezo", ov)
    confs = optimal_configurations(base, yaws, model=common.model_of(placement_case(base)))
    case = with_configurations(base, confs, yaws)
    res = run_sweep(case, common.cache_dir(), jobs=jobs, progress=print)
    plain = common.case("isotropic_square_piezo", ov + [
        "panel.layers=[{material: aluminum, thickness: 1.27e-3}]", "piezo.patches=none", "control.controller=none"])
    lcr_plain = float(flutter_boundary(common.model_of(plain), 0.0, plain.aero.ca).lambda_cr)
    ratio = {k: (v / lcr_plain).tolist() for k, v in res.lambda_max.items()}
    grid = grid_brackets(res, yaws)
    gratio = {k: (np.asarray(v) / lcr_plain).tolist() for k, v in grid.items()}
    bratio = {k: (np.asarray(v) / lcr_plain).tolist() for k, v in grid_brackets(res, yaws, "bracket").items()}
    tol = base.simulation.search_tol
    # compared: lambda_max/lambda_cr as its bracket on the fixed x1.3 search grid (its ends are fixed
    # numbers; only a verdict at one of them can change), by overlap. The bisection inside it depends on
    # round-off (chaotic saturated transients near the boundary; opt45 at 45 deg: its bracket moved by
    # 12 % under a 1e-13 perturbation of the modal matrices), so its bracket and endpoint are "(info) ".
    summary = [("lambda_cr without piezo layers (yaw 0)", lcr_plain, PAPER["lambda_cr_plain"]),
               ("lambda_cr with piezo layers (yaw 0)", float(res.lambda_cr[0]), 449.0)]
    for conf in ("opt0", "opt45"):
        for yaw, paper in PAPER[conf].items():
            if yaw in yaws:
                k = yaws.index(yaw)
                summary += [(f"{conf} lambda_max/lambda_cr at {yaw:g} deg: x1.3 grid bracket", gratio[conf][k], paper),
                            (f"(info) {conf} lambda_max/lambda_cr at {yaw:g} deg: bisection bracket (to {tol:g})",
                             bratio[conf][k], paper),
                            (f"(info) {conf} lambda_max/lambda_cr at {yaw:g} deg, bisection to {tol:g}",
                             ratio[conf][k], paper)]
    # the minimum over yaw of bracketed values lies in [min of the lower ends, min of the upper ends]
    g, bb = np.asarray(gratio["grouped"]), np.asarray(bratio["grouped"])
    summary += [("grouped min lambda_max/lambda_cr: x1.3 grid bracket", [float(g[:, 0].min()), float(g[:, 1].min())],
                 PAPER["grouped_min"]),
                (f"(info) grouped min lambda_max/lambda_cr: bisection bracket (to {tol:g})",
                 [float(bb[:, 0].min()), float(bb[:, 1].min())], PAPER["grouped_min"]),
                (f"(info) grouped min lambda_max/lambda_cr, bisection to {tol:g}", float(np.min(ratio["grouped"])),
                 PAPER["grouped_min"])]
    out = {"yaw_deg": yaws, "lambda_cr": lcr_plain, "lambda_cr_note": "panel without piezo layers, yaw 0",
           "lambda_cr_piezo": res.lambda_cr.tolist(), "ratio": ratio,
           "lambda_max": {k: v.tolist() for k, v in res.lambda_max.items()},
           "lambda_max_grid_bracket": grid, "ratio_grid_bracket": gratio,
           "configurations": {k: v["patches"] for k, v in confs.items()}, "sweep_artifact": str(res.artifact),
           "not_monotone": not_monotone(res),
           "quick": quick, "summary": summary}
    summary.append(("(info) lambda_max points suppressed again above the first failure",
                    len(out["not_monotone"]), None))
    hi = {c: [float("nan")] * len(yaws) for c in res.lambda_max}
    for pt in res.points:
        if pt.get("kind") == "lmax" and pt.get("lambda_suppressed_max") is not None:
            hi[pt["configuration"]][yaws.index(pt["yaw_deg"])] = pt["lambda_suppressed_max"] / lcr_plain
    out["ratio_highest_suppressed"] = hi
    summary.append(("(info) grouped min over yaw of the highest suppressed lambda / lambda_cr",
                    float(np.nanmin(hi["grouped"])) if "grouped" in hi else None, PAPER["grouped_min"]))
    common.save_json(NAME + ("_quick" if quick else ""), out)
    return out


def not_monotone(res) -> list[dict]:
    """The lambda_max points of a sweep that were suppressed again above their first failure."""
    return [{k: pt.get(k) for k in ("yaw_deg", "configuration", "lambda_max", "lambda_suppressed_max", "message")}
            for pt in res.points if pt.get("kind") == "lmax" and not pt.get("monotone_ok", True)]


def grid_brackets(res, yaws, key: str = "grid_bracket") -> dict:
    """Per configuration, per yaw: ``[last suppressed, first failing]`` lambda of the x1.3 search grid
    (``grid_bracket`` of :func:`panelflutter_cli.stages.lambda_max.find_lambda_max`; ``key="bracket"``:
    the bisection's bracket; [nan, nan] if the point failed)."""
    out = {c: [[float("nan")] * 2 for _ in yaws] for c in res.lambda_max}
    for pt in res.points:
        if pt.get("kind") == "lmax" and pt.get(key):
            out[pt["configuration"]][yaws.index(pt["yaw_deg"])] = [float(x) for x in pt[key]]
    return out


def plot(out: dict) -> None:
    """lambda_max / lambda_cr against yaw per configuration."""
    common.save_png(lambda_max_ratio(out), NAME + ("_quick" if out["quick"] else ""))


if __name__ == "__main__":
    plot(common.cli_main(main))
