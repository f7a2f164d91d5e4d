"""Patch layouts at the paper's area, yaw 0: two 12-cell self-sensing patches on the isotropic square,
searched by ``flutter optimize`` and verified by the lambda_max protocol, against the symmetric LE/TE pair.

The panel is ``configs/isotropic_le_te_patches.yaml`` (aluminium, PZT5A only in the patch cells, 10 x 10,
the lowest 16 modes of each layout's panel as in Fig. 8 (an off-mirror layout mixes the (m, n) box of the
case file, which then cannot be selected), LQR/EKF, horizon 1 s): the search space is two rectangles of exactly 12 cells
(``optimize.patch_cells``, every factorisation w x h = 12 that fits) anywhere on the mesh, not
overlapping; the case's own LE/TE pair is the reference (``optimize.references: [case]``), verified in
the same run. Objective: lambda_max / lambda_cr_host at yaw 0 (strict lambda_max of the protocol).
Reported: the best verified bracket against the LE/TE's, the family its first failure belongs to, the
rank correlation of the proxies with the verdict over every verified layout, evaluations and wall time.
Full mode (``make reproduce-all``): an 8 x 3 search (population x generations), the 3 best candidates
verified beside the reference; campaign (:func:`studies.common.campaign`, ``make
reproduce-campaign``): a 16 x 5 search, 30 verified (hours on 2 cores). Quick mode: 6 x 6 mesh, 4 modes,
two 4-cell patches, 0.1 s horizon, a 4 x 2 search, 2 verified.
"""
from __future__ import annotations

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common
try:
    from studies.lambda_max_isotropic import le_te_overrides
except ImportError:  # run as a script from studies/
    from lambda_max_isotropic import le_te_overrides

NAME = "layout_lete"
#: quick mode runs in this process (no workers): `run_all.py` may run it beside another one-core study
CORES_QUICK = 1
CASE = "isotropic_le_te_patches"


def overrides(quick: bool) -> list[str]:
    ov = ["optimize.yaw_deg=[0]", "optimize.space=rectangles", "optimize.n_patches=2", "optimize.references=[case]",
          "optimize.seed=0"]
    if quick:
        return ov + common.LAYOUT_QUICK + le_te_overrides(True) + [
            "optimize.patch_cells=4", "optimize.min_patch_cells=4", "optimize.max_area_fraction=0.23",
            "optimize.n_verify=2"]
    # the lowest 16 modes of each layout's panel, as Fig. 8 (PZT off the mirror mixes the (m, n) box)
    ov += ["modes.mn_max=null", "modes.count=16", "optimize.patch_cells=12", "optimize.min_patch_cells=12",
           "optimize.max_area_fraction=0.24"]
    if common.campaign():
        return ov + ["optimize.population=16", "optimize.generations=5", "optimize.n_verify=30"]
    return ov + ["optimize.population=8", "optimize.generations=3", "optimize.n_verify=3"]


def main(quick: bool = False, jobs: int | None = None) -> dict:
    """The search and its verification (``jobs``: loky workers; default 1 in quick mode, in this process,
    so that the regression perturbations reach every evaluation, else 2)."""
    jobs = (1 if quick else 2) if jobs is None else jobs
    case = common.case(CASE, overrides(quick))
    res, wall = common.run_layout_search(case, jobs)
    out = common.layout_record(res, quick, wall)
    ref, best = res.summary["references"]["case"], res.best
    s = res.summary
    sp = s["spearman"]
    out["best_cause"] = s["lambda_lin_cause"].get(f"{best},0")
    out["lete_cause"] = s["lambda_lin_cause"].get(f"{ref},0")
    out["best_families"] = {"input_share": res.input_share[best, 0].tolist() if best >= 0 else None,
                            "output_share": res.output_share[best, 0].tolist() if best >= 0 else None,
                            "families": s["families"]}
    summary = [
        ("best verified layout, yaw 0: [lambda_max, first failure]", common.bracket_of(res, best, 0), None),
        ("LE/TE (the case's layout), yaw 0: [lambda_max, first failure]", common.bracket_of(res, ref, 0), None),
        ("lambda_cr_host, yaw 0", float(res.lambda_cr_host[0]), None),
        ("(info) best verified lambda_max / lambda_cr_host", float(res.objective[best]) if best >= 0 else None, None),
        ("(info) Spearman proxy vs verdict (rho, n)", [sp["proxy"]["rho"], sp["proxy"]["n"]], None),
        ("(info) Spearman linear cap / gain score vs verdict", [sp["linear_cap"]["rho"], sp["gain_score"]["rho"]], None),
        ("(info) layouts evaluated / verified", [s["counts"]["layouts"], s["counts"]["verified"]], None),
        ("(info) wall time of the search and verification [s]", [s["wall_s"]["search"], s["wall_s"]["verify"]], None),
    ]
    out["summary"] = summary
    return common.save_layout_study(NAME, out, res, quick, case.name)


def plot(out: dict) -> None:
    """Proxy against verdict, the verified layouts' masses and objectives, the best layouts on the panel."""
    common.plot_layout_study(out, NAME)


if __name__ == "__main__":
    plot(common.cli_main(main))
