"""Fig. 8: lambda_max / lambda_cr vs yaw (LQR/EKF) for the yaw-0-optimal, yaw-45-optimal and grouped
placements, with PZT5A only in the patch cells, beside the yaw x lambda suppression maps.

The panel is ``configs/isotropic_le_te_patches.yaml``: aluminium 0.05 in, the patch cells with
PZT5A in place of the outer aluminium, lambda in the aluminium D110 (``aero.lambda_reference: host``).
The ratio divides by lambda_cr of the aluminium panel without PZT at yaw 0, as the paper does (its
512). Configurations come from :func:`panelflutter_cli.placement.optimal_configurations` (the
placement itself on the PZT-on-every-cell candidate model, ``placement_case``); every patch of a
configuration acts and senses. lambda_max follows the protocol of
:mod:`panelflutter_cli.stages.lambda_max` (fixed grid 0.02 lambda_cr, coarse-to-fine, IC family,
outcome classes, 2 s re-check; its rules are in every point's ``protocol``).
Full run: 10x10 mesh, the lowest 16 modes of each configuration's panel, horizon 1.0 s; quick run:
6x6 mesh, 4 modes, yaws 0 and 45, 0.2 s.

Compared (regression record): per configuration and yaw the bracket [lambda_max, first failure]
(two adjacent grid points: a verdict flip at either end under round-off still overlaps), and the
grouped minimum over yaw as the bracket of the minima.
"""
from __future__ import annotations

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common
try:
    from studies.lambda_max_isotropic import le_te_overrides
except ImportError:  # run as a script from studies/
    from lambda_max_isotropic import le_te_overrides
from panelflutter_cli.dynamics.lco_time import OpenLoop
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.placement import optimal_configurations, placement_case
from panelflutter_cli.plots.control import lambda_max_ratio
from panelflutter_cli.plots.suppression import suppression_maps
from panelflutter_cli.stages.sweep import run_sweep
from panelflutter_cli.stages.sweep_plan import with_configurations

NAME = "fig08_lambda_max_isotropic"
#: full mode: one core (``run_all.py`` runs it beside the other lambda_max figure, each sweep in
#: its own process: the two end together instead of each leaving a core idle while its last searches
#: finish); quick mode: both cores (its sweep is a handful of searches)
CORES = 1
CORES_QUICK = 2
CASE = "isotropic_le_te_patches"
YAWS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
PAPER = {"opt0": {0.0: 3.41, 45.0: 3.03, 90.0: 1.56}, "opt45": {0.0: 3.0, 45.0: 3.71, 90.0: 3.0},
         "grouped_min": 3.52, "lambda_cr_plain": 512.0, "lambda_cr_piezo": 449.0}


def overrides(quick: bool) -> list[str]:
    ov = ["control.controller=lqr-ekf", "control.ekf_linearization=secant", "simulation.control_on=0.02"]
    if quick:
        # the case's LE/TE patches re-laid on the 6x6 mesh (the sweep replaces them by its configurations)
        return ov + common.mesh_overrides(True) + le_te_overrides(True) + [
                    "modes.count=4", "modes.mn_max=[2, 2]", "placement.n_elements=4",
                                                   "simulation.duration=0.2", "simulation.recheck_duration=0.4"]
    # the lowest 16 modes of each configuration's panel: with PZT in some cells the (m, n) box is not
    # an invariant subspace (the yaw-45 patches mix (4,4) with (5,1), (1,5): box shares 0.39 / 0.58)
    return ov + ["simulation.duration=1.0", "modes.mn_max=null", "modes.count=16"]


def lmax_points(res) -> list[dict]:
    """The ``lmax`` points of a sweep (their summaries)."""
    return [p for p in res.points if p.get("kind") == "lmax"]


def per_yaw(res, yaws, key: str, default=float("nan")) -> dict:
    """Configuration -> per-yaw value of the points' ``key``."""
    out = {c: [default] * len(yaws) for c in res.lambda_max}
    for p in lmax_points(res):
        v = p.get(key)
        out[p["configuration"]][yaws.index(p["yaw_deg"])] = default if v is None else v
    return out


def grid_brackets(res, yaws, key: str = "bracket") -> dict:
    """Per configuration, per yaw: ``[lambda_max, first failure]`` (two adjacent protocol grid points;
    [nan, nan] if the point failed)."""
    nan2 = [float("nan")] * 2
    return {c: [[float(x) for x in (v or nan2)] for v in vals] for c, vals in per_yaw(res, yaws, key, None).items()}


def sweep_record(res, yaws, confs, quick: bool, summary: list) -> dict:
    """What Figs. 8 and 10 record of their sweep beside the curves: first-failure outcomes and whether
    their class is a result (``first_failure_class``: :meth:`ClassCheck.to_dict` per configuration and
    yaw, None without a failing run), suppression maps, outcome counts, slow decays, the configurations' patches, the artifact path and the lambdas
    suppressed again above the first failure; appends the matching ``(info)`` lines to ``summary``."""
    counts = outcome_counts(res)
    classes = per_yaw(res, yaws, "first_failure_class", None)
    rec = {"first_failure_outcome": per_yaw(res, yaws, "first_failure_outcome", ""),
           "first_failure_class": classes, "suppression_maps": res.suppression_maps(), "counts": counts,
           "slow_decay": per_yaw(res, yaws, "slow_decay", []),
           "configurations": {k: v["patches"] for k, v in confs.items()}, "sweep_artifact": str(res.artifact),
           "not_monotone": not_monotone(res), "quick": quick, "summary": summary}
    checked = [c for vals in classes.values() for c in vals if c]
    summary += [("(info) first failures whose class is sensitive to round-off (twin rule, control/class_check.py)",
                 f"{sum(not c['robust'] for c in checked)} of {len(checked)}", None),
                ("(info) lambda_max points suppressed again above the first failure", len(rec["not_monotone"]), None),
                ("(info) evaluated lambdas per outcome", counts["outcomes"], None),
                ("(info) evaluated lambdas with a non-periodic open loop", counts["non_periodic_open_loop"], None)]
    return rec


def not_monotone(res) -> list[dict]:
    """The lambda_max points of a sweep suppressed again above their first failure."""
    return [{k: pt.get(k) for k in ("yaw_deg", "configuration", "lambda_max", "first_failure", "lambda_suppressed_max")}
            for pt in lmax_points(res) if not pt.get("monotone_ok", True)]


def outcome_counts(res) -> dict:
    """Evaluated lambdas per outcome over all points of the sweep, and how many of them started from
    a non-periodic open loop."""
    counts: dict = {}
    non_periodic = 0
    for p in lmax_points(res):
        for k, n in (p.get("counts") or {}).items():
            counts[k] = counts.get(k, 0) + int(n)
        non_periodic += sum(OpenLoop(o) == OpenLoop.NON_PERIODIC
                            for o in (p.get("suppression_map") or {}).get("open_loop", []))
    return {"outcomes": counts, "non_periodic_open_loop": non_periodic}


def main(quick: bool = False, jobs: int | None = None) -> dict:
    """The study (``jobs``: sweep workers; default the cores ``run_all.py`` gave it, else 2)."""
    jobs = common.study_jobs() if jobs is None else jobs
    yaws = [0.0, 45.0] if quick else YAWS
    ov = overrides(quick)
    base = common.case(CASE, ov)
    confs = optimal_configurations(base, yaws, model=common.model_of(placement_case(base)))
    res = run_sweep(with_configurations(base, confs, yaws), common.cache_dir(), jobs=jobs, progress=print)
    plain = common.case("isotropic_square", [o for o in ov if o.startswith(("mesh.", "modes."))]
                        + ["mesh.nx=%d" % base.mesh.nx, "mesh.ny=%d" % base.mesh.ny, "modes.count=%d" % base.modes.count,
                           "damping.modal_zeta=%g" % base.damping.modal_zeta])
    lcr_plain = float(flutter_boundary(common.model_of(plain), 0.0, plain.aero.ca).lambda_cr)
    grid = grid_brackets(res, yaws)
    gratio = {k: (np.asarray(v) / lcr_plain).tolist() for k, v in grid.items()}
    ratio = {k: (v / lcr_plain).tolist() for k, v in res.lambda_max.items()}
    summary = [("lambda_cr without PZT (yaw 0)", lcr_plain, PAPER["lambda_cr_plain"]),
               ("lambda_cr with PZT in the LE/TE cells (yaw 0)", float(res.lambda_cr[0]), PAPER["lambda_cr_piezo"])]
    for conf in ("opt0", "opt45"):
        for yaw, paper in PAPER[conf].items():
            if yaw in yaws:
                summary.append((f"{conf} lambda_max/lambda_cr at {yaw:g} deg: [lambda_max, first failure]",
                                gratio[conf][yaws.index(yaw)], paper))
    # the minimum over yaw of bracketed values lies in [min of the lower ends, min of the upper ends]
    g = np.asarray(gratio["grouped"])
    summary.append(("grouped min lambda_max/lambda_cr: [lambda_max, first failure]",
                    [float(g[:, 0].min()), float(g[:, 1].min())], PAPER["grouped_min"]))
    minima = {c: float(np.nanmin(np.asarray(v)[:, 0])) for c, v in gratio.items()}
    summary.append(("(info) min over yaw of lambda_max/lambda_cr, opt0 / opt45 / grouped",
                    [minima.get(c) for c in ("opt0", "opt45", "grouped")], None))
    hi = {c: (np.asarray(v, float) / lcr_plain).tolist() for c, v in per_yaw(res, yaws, "lambda_suppressed_max").items()}
    out = {"yaw_deg": yaws, "lambda_cr": lcr_plain, "lambda_cr_note": "aluminium panel without PZT, yaw 0",
           "lambda_cr_piezo": res.lambda_cr.tolist(), "ratio": ratio, "ratio_grid_bracket": gratio,
           "ratio_highest_suppressed": hi, "lambda_max": {k: v.tolist() for k, v in res.lambda_max.items()},
           "lambda_max_grid_bracket": grid, **sweep_record(res, yaws, confs, quick, summary)}
    common.save_json(NAME + ("_quick" if quick else ""), out)
    return out


def plot(out: dict) -> None:
    """lambda_max / lambda_cr against yaw per configuration, beside the suppression maps."""
    fig = suppression_maps(out["yaw_deg"], out["suppression_maps"], scale=out["lambda_cr"],
                           lambda_max={c: np.asarray(v) * out["lambda_cr"] for c, v in out["ratio"].items()},
                           ylabel=r"$\lambda/\lambda_{cr}$", curve=lambda ax: lambda_max_ratio(out, ax))
    common.save_png(fig, NAME + ("_quick" if out["quick"] else ""), cases=(CASE,))


if __name__ == "__main__":
    plot(common.cli_main(main))
