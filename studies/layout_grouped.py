"""Patch layouts on the isotropic square over yaw 0..90 at the grouped frame's area: the front of added
PZT mass against min-over-yaw lambda_max / lambda_cr_host, with the NFCG layouts marked.

The panel is ``configs/isotropic_grouped_patches.yaml`` (aluminium, PZT5A only in the patch cells,
10 x 10, the lowest 16 modes of each layout's panel as in Fig. 8, LQR/EKF, horizon 1 s); the search
space: up to four self-sensing rectangles of at least 4 cells covering at most 47 % of the panel (the
grouped frame's 47 cells); two objectives (``optimize.objectives: [lambda_max, added_mass]``), so the
front runs from light layouts to the frame's area. References verified in the same run and marked:
the case's grouped frame (today's NFCG grouping, 0LE 0TE 90LE 90TE), and the NFCG opt0 (the paper's
Fig. 6a LE/TE) and opt45 configurations. Reported: the best verified min over yaw of
lambda_max / lambda_cr_host, and with the host's yaw-0 lambda_cr for every yaw (Fig. 8's scale, where
the grouped frame reached 3.21 and the paper 3.52), evaluations and wall time.
Campaign (:func:`studies.common.campaign`, ``make reproduce-campaign``; hours on 2 cores): the
seven yaws 0..90, a 20 x 6 search (population x generations), 6 verified beside the case, opt0 and
opt45 (what the paragraph above describes). Full mode (``make reproduce-all``, within its budget): the
yaws :data:`FULL_YAWS`, an 8 x 2 search, the best candidate verified beside the case.
Quick mode: 6 x 6, 4 modes, yaws 0 and 90, two patches, a 4 x 2 search, 1 verified beside the case.
"""
from __future__ import annotations

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common

NAME = "layout_grouped"
#: quick mode runs in this process (no workers): `run_all.py` may run it beside another one-core study
CORES_QUICK = 1
CASE = "isotropic_grouped_patches"
YAWS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
#: yaws of the full mode that `make reproduce-all` runs: where the grouped layouts' minima over yaw lie
#: (Fig. 8's grouped frame at 0 and 90 deg, Fig. 10's configurations at 90 deg)
FULL_YAWS = [0.0, 90.0]


def overrides(quick: bool) -> list[str]:
    ov = ["optimize.space=rectangles", "optimize.objectives=[lambda_max, added_mass]", "optimize.seed=0"]
    if quick:
        return ov + common.LAYOUT_QUICK + [
            "piezo.patches=[{name: 0LE, cells: [6, 12, 18, 24]}, {name: 0TE, cells: [11, 17, 23, 29]}, "
            "{name: 90LE, cells: [1, 2, 3, 4]}, {name: 90TE, cells: [31, 32, 33, 34]}]",
            "optimize.yaw_deg=[0, 90]", "optimize.n_patches=2", "optimize.min_patch_cells=3",
            "optimize.max_area_fraction=0.45", "optimize.n_verify=1", "optimize.references=[case]"]
    ov += ["modes.mn_max=null", "modes.count=16", "optimize.n_patches=4", "optimize.min_patch_cells=4",
           "optimize.max_area_fraction=0.47"]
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
    refs = res.summary["references"]
    best, frame = res.best, refs["case"]
    lcr0 = float(res.lambda_cr_host[list(res.yaw_deg).index(0.0)])
    s = res.summary
    summary = [
        ("best verified layout: [min over yaw of lambda_max, of first failure] / lambda_cr_host(yaw)",
         common.min_bracket_ratio(res, best), None),
        ("grouped frame (the case): [min lambda_max, min first failure] / lambda_cr_host(yaw)",
         common.min_bracket_ratio(res, frame), None),
        ("best verified layout, Fig. 8's scale (lambda_cr_host at yaw 0): [min lambda_max, min first failure]",
         common.min_bracket_ratio(res, best, lcr0), None),
        ("grouped frame, Fig. 8's scale: [min lambda_max, min first failure]",
         common.min_bracket_ratio(res, frame, lcr0), None),
        ("(info) added mass of the best / of the frame [g]", [1e3 * res.added_mass[best] if best >= 0 else None, 1e3 * res.added_mass[frame]],
         None),
        ("(info) front: added mass [g], objective", [[1e3 * res.added_mass[i], float(res.objective[i])] for i in res.front],
         None),
        ("(info) layouts evaluated / verified / pruned",
         [s["counts"]["layouts"], s["counts"]["verified"], s["counts"]["pruned"]], None),
        ("(info) wall time of the search and verification [s]", [s["wall_s"]["search"], s["wall_s"]["verify"]], None),
    ]
    out["summary"] = summary
    out["lambda_cr_host_yaw0"] = lcr0
    return common.save_layout_study(NAME, out, res, quick, case.name)


def plot(out: dict) -> None:
    """The front with the NFCG layouts marked, the best layouts drawn on the panel."""
    common.plot_layout_study(out, NAME)


if __name__ == "__main__":
    plot(common.cli_main(main))
