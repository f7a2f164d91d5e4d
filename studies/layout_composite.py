"""Patch layouts on the composite rectangle over yaw 0..90 at the two-actuator area of Fig. 10: actuators
with the case's three displacement sensors, against the grouped 0LE + 90LE pair.

The panel is ``configs/composite_rect_patches.yaml`` ([0/45/-45/90]s graphite/epoxy, PZT5A in place of
the outer 0-deg plies only in the patch cells, 10 x 10, 16 modes, LQR/EKF, horizon 1 s, the paper's
sensors at (3a/4, b/2), (3a/4, 3b/4), (a/2, 3b/4)); the search space: two actuator rectangles of at
least 4 cells covering at most 23 % of the panel (the grouped pair's 23 cells); two objectives (added
mass and min-over-yaw lambda_max / lambda_cr_host). References verified in the same run: the case's
grouped pair and the NFCG opt0 / opt45 actuators. Reported: the best verified min over yaw of
lambda_max (absolute, as Fig. 10 reports it: its grouped minimum 500 today, 900 in the paper) and of
lambda_max / lambda_cr_host, evaluations and wall time.
Campaign (:func:`studies.common.campaign`, ``make reproduce-campaign``; hours on 2 cores): the
seven yaws 0..90, a 20 x 6 search (population x generations), 6 verified beside the case, opt0 and
opt45 (what the paragraph above describes). Full mode (``make reproduce-all``, within its budget): the
yaws :data:`FULL_YAWS`, an 8 x 2 search, the best candidate verified beside the case.
Quick mode: 6 x 6, 4 modes, yaws 0 and 90, a 4 x 2 search, 1 verified beside the case.
"""
from __future__ import annotations

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common

NAME = "layout_composite"
#: quick mode runs in this process (no workers): `run_all.py` may run it beside another one-core study
CORES_QUICK = 1
CASE = "composite_rect_patches"
YAWS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
#: yaws of the full mode that `make reproduce-all` runs: where the grouped layouts' minima over yaw lie
#: (Fig. 8's grouped frame at 0 and 90 deg, Fig. 10's configurations at 90 deg)
FULL_YAWS = [0.0, 90.0]


def overrides(quick: bool) -> list[str]:
    ov = ["optimize.space=rectangles", "optimize.objectives=[lambda_max, added_mass]", "optimize.n_patches=2",
          "optimize.seed=0", "control.controller=lqr-ekf", "simulation.control_on=0.02"]
    if quick:
        return ov + common.LAYOUT_QUICK + [
            "piezo.patches=[{name: 0LE, cells: [7, 13, 19]}, {name: 90LE, cells: [8, 9, 10]}]",
            "optimize.yaw_deg=[0, 90]", "optimize.min_patch_cells=3", "optimize.max_area_fraction=0.23",
            "optimize.n_verify=1", "optimize.references=[case]"]
    ov += ["optimize.min_patch_cells=4", "optimize.max_area_fraction=0.23"]
    if common.campaign():
        return ov + [f"optimize.yaw_deg={YAWS}", "optimize.population=20", "optimize.generations=6",
                     "optimize.n_verify=6", "optimize.references=[case, opt0, opt45]"]
    return ov + [f"optimize.yaw_deg={FULL_YAWS}", "optimize.population=8", "optimize.generations=2",
                 "optimize.n_verify=1", "optimize.references=[case]"]


def main(quick: bool = False, jobs: int | None = None) -> dict:
    """The search and its verification (``jobs``: loky workers; default 1 in quick mode, in this process,
    so that the regression perturbations reach every evaluation, else 2)."""
    jobs = (1 if quick else 2) if jobs is None else jobs
    case = common.case(CASE, overrides(quick))
    res, wall = common.run_layout_search(case, jobs)
    out = common.layout_record(res, quick, wall)
    best, pair = res.best, res.summary["references"]["case"]
    s = res.summary

    def min_abs(i):
        if i < 0:   # no layout of the search verified
            return [float("nan")] * 2
        return [float(np.min(res.lambda_max[i])), float(np.min(res.first_failure[i]))]

    summary = [
        ("best verified layout: [min over yaw of lambda_max, of first failure]", min_abs(best), None),
        ("grouped pair (the case): [min over yaw of lambda_max, of first failure]", min_abs(pair), None),
        ("best verified layout: [min lambda_max, min first failure] / lambda_cr_host(yaw)",
         common.min_bracket_ratio(res, best), None),
        ("grouped pair: [min lambda_max, min first failure] / lambda_cr_host(yaw)", common.min_bracket_ratio(res, pair),
         None),
        ("(info) added mass of the best / of the pair [g]", [1e3 * res.added_mass[best] if best >= 0 else None, 1e3 * res.added_mass[pair]],
         None),
        ("(info) layouts evaluated / verified / pruned",
         [s["counts"]["layouts"], s["counts"]["verified"], s["counts"]["pruned"]], None),
        ("(info) wall time of the search and verification [s]", [s["wall_s"]["search"], s["wall_s"]["verify"]], None),
    ]
    out["summary"] = summary
    return common.save_layout_study(NAME, out, res, quick, case.name)


def plot(out: dict) -> None:
    """The front with the NFCG layouts marked, the best layouts drawn on the panel."""
    common.plot_layout_study(out, NAME)


if __name__ == "__main__":
    plot(common.cli_main(main))
