"""lambda_cr with and without piezo layers, lambda_max of LQG and LQR/EKF (LE/TE patches, yaw 0),
the flutter boundary of the antisymmetric-in-y (n even) mode family that caps any controller
with y-symmetric patches, and the variants behind our lambda_cr with piezo (~500) vs the paper's 449."""
from __future__ import annotations

import dataclasses

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common

from panelflutter_cli.stages.base import load_or_run
from panelflutter_cli.stages.control import OpenLoopLCO, io_plan
from panelflutter_cli.stages.lambda_max import LAMBDA_MAX
from panelflutter_cli.stages.modal import ModalResult
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.control.statespace import design_model
from panelflutter_cli.plots.control import lambda_max_search

NAME = "lambda_max_isotropic"


def le_te_overrides(quick: bool) -> list[str]:
    """Quick mode (6x6 mesh): the LE/TE patches of the case file re-laid on the coarse mesh
    (LE = first column, TE = last column, rows 1..4: symmetric about y = b/2 like the paper's)."""
    if not quick:
        return []
    n = 6
    le = [0 + n * j for j in range(1, 5)]
    te = [n - 1 + n * j for j in range(1, 5)]
    return [f"piezo.patches=[{{name: LE, cells: {le}}}, {{name: TE, cells: {te}}}]"]


def sub_model(model, keep):
    """The modal model restricted to the modes `keep` (index array)."""
    k = np.asarray(keep)
    ix, ix3, ix4 = np.ix_(k, k), np.ix_(k, k, k), np.ix_(k, k, k, k)
    return dataclasses.replace(
        model, M=model.M[ix], K=model.K[ix], Cs=model.Cs[ix], G=model.G[ix], Ax=model.Ax[ix],
        Ay=model.Ay[ix], Kq=model.Kq[ix3], Kqq=model.Kqq[ix4], Bv=model.Bv[k], Cq=model.Cq[:, k],
        omega=model.omega[k], mn=model.mn[k], w_modes=model.w_modes[:, k])


def pbh_controllability(ss, lam_tol=0.0):
    """For each eigenvalue of A with Re > lam_tol: sigma_min([A - s I, B]) / ||[A, B]||, and the
    mode family (n odd/even) dominating its eigenvector."""
    ev = np.linalg.eigvals(ss.A)
    scale = np.linalg.norm(np.hstack([ss.A, ss.B]), 2)
    N = ss.A.shape[0]
    out = []
    for s in ev[ev.real > lam_tol]:
        sv = np.linalg.svd(np.hstack([ss.A - s * np.eye(N), ss.B]), compute_uv=False)
        svo = np.linalg.svd(np.vstack([ss.A - s * np.eye(N), ss.C]), compute_uv=False)
        out.append(dict(eig=complex(s), ctrb_sigma_min=float(sv[-1] / scale),
                        obsv_sigma_min=float(svo[-1] / np.linalg.norm(np.vstack([ss.A, ss.C]), 2))))
    return out


def main(quick: bool = False) -> dict:
    mesh = common.mesh_overrides(quick, full=10, coarse=6)
    modes = ["modes.count=9", "modes.mn_max=[3,3]"] if quick else []
    al = common.case("isotropic_square", mesh + modes)
    pz = common.case("isotropic_square_piezo", mesh + modes)
    m_al, m_pz = common.model_of(al), common.model_of(pz)
    yaw, ca = 0.0, al.aero.ca
    fl = lambda m, c=ca: float(flutter_boundary(m, yaw, c).lambda_cr)  # noqa: E731
    lam_al = fl(m_al)
    lam_pz = fl(m_pz)
    # variants behind 449 vs ours: each changes one thing, nothing tuned
    var = {
        "al_zeta0": lam_al,
        "al_zeta0.01": fl(common.model_of(common.case("isotropic_square", mesh + modes + ["damping.modal_zeta=0.01"]))),
        "piezo_zeta0.01": lam_pz,
        "piezo_zeta0": fl(common.model_of(common.case("isotropic_square_piezo", mesh + modes + ["damping.modal_zeta=0.0"]))),
        "piezo_ca0": fl(m_pz, 0.0),
        "piezo_in_al_D110": lam_pz * m_pz.D110 / m_al.D110,
    }
    ratios = {"D110_piezo/D110_al": m_pz.D110 / m_al.D110, "rho_h_piezo/rho_h_al": m_pz.rho_h / m_al.rho_h}
    # LE/TE case: lambda_max of both controllers
    mesh = mesh + le_te_overrides(quick)
    le = common.case("isotropic_piezo_le_te", mesh + modes)
    m_le = common.model_of(le)
    ol = OpenLoopLCO(m_le, yaw, ca)
    lm = {}
    for ctl in ("lqg", "lqr-ekf"):
        c = common.case("isotropic_piezo_le_te", mesh + modes + [f"control.controller={ctl}"])
        res, _, _ = load_or_run(LAMBDA_MAX, c, common.cache_dir(), progress=print, upstream=ModalResult(m_le, {}), ol=ol)
        lm[ctl] = res.to_dict()
    even = np.nonzero(m_le.mn[:, 1] % 2 == 0)[0]
    lam_even = fl(sub_model(m_le, even))
    lam_odd = fl(sub_model(m_le, np.nonzero(m_le.mn[:, 1] % 2 == 1)[0]))
    act, sensors = io_plan(m_le, le)
    lam_pbh = 1.05 * lam_even
    pbh = pbh_controllability(design_model(m_le, lam_pbh, yaw, ca, act, sensors))
    b_even = float(np.abs(m_le.Bv[even]).max() / np.abs(m_le.Bv).max())
    r_lqg, r_ekf = lm["lqg"]["lambda_max"], lm["lqr-ekf"]["lambda_max"]
    g_lqg, g_ekf = lm["lqg"]["grid_bracket"], lm["lqr-ekf"]["grid_bracket"]
    pbh_min = min((p["ctrb_sigma_min"] for p in pbh), default=None)
    tol = le.simulation.search_tol
    summary = [
        ("lambda_cr aluminium (no piezo)", lam_al, 512.0),
        ("lambda_cr with piezo layers", lam_pz, 449.0),
        ("lambda_cr piezo, in the aluminium D110", var["piezo_in_al_D110"], 449.0),
        ("lambda_cr piezo, zeta = 0", var["piezo_zeta0"], None),
        ("D110 piezo / D110 aluminium", ratios["D110_piezo/D110_al"], None),
        # lambda_max as its bracket on the fixed x1.3 search grid (1.1 lambda_cr x 1.3^k), compared by
        # overlap. The bisection inside it is not well-posed: its endpoint moved 867.2 -> 874.6 on
        # another machine, and under a 1e-13 relative perturbation of the modal matrices
        # (tests.regression.portable, "matrix") the bisection brackets moved by 7 % (LQG) and 11 %
        # (LQR/EKF) without overlapping, while the grid brackets did not move; so the bisection
        # value, its bracket and the ratio are "(info) " rows the regression record does not compare
        ("lambda_max LQG (LE/TE, yaw 0): x1.3 grid bracket [last suppressed, first failure]", g_lqg, 920.0),
        ("lambda_max LQR/EKF (LE/TE, yaw 0): x1.3 grid bracket [last suppressed, first failure]", g_ekf, 1750.0),
        (f"(info) lambda_max LQG (LE/TE, yaw 0): bisection bracket (to {tol:g})", lm["lqg"]["bracket"], 920.0),
        (f"(info) lambda_max LQR/EKF (LE/TE, yaw 0): bisection bracket (to {tol:g})", lm["lqr-ekf"]["bracket"], 1750.0),
        (f"(info) lambda_max LQG (LE/TE, yaw 0), bisection to {tol:g}", r_lqg, 920.0),
        (f"(info) lambda_max LQR/EKF (LE/TE, yaw 0), bisection to {tol:g}", r_ekf, 1750.0),
        ("(info) ratio LQR/EKF / LQG (bisection)", r_ekf / r_lqg, 1750.0 / 920.0),
        ("lambda_cr of the n-even family (cap)", lam_even, None),
        ("lambda_cr of the n-odd family", lam_odd, None),
        # zero in exact arithmetic (y-symmetric patches): compared as verdicts with a margin of 1e-8,
        # the round-off-sized numbers themselves are "(info) "
        ("n-even family not actuated (max |Bv| ratio < 1e-8)", bool(b_even < 1e-8), None),
        ("unstable n-even mode uncontrollable (PBH sigma_min < 1e-8)",
         None if pbh_min is None else bool(pbh_min < 1e-8), None),
        ("(info) max |Bv| n-even / max |Bv|", b_even, None),
        ("(info) PBH ctrb sigma_min, worst unstable eig", pbh_min, None),
    ]
    return {"quick": quick, "lambda_cr_variants": var, "ratios": ratios, "lambda_max": lm,
            "lambda_cr_n_even": lam_even, "lambda_cr_n_odd": lam_odd, "pbh_lambda": lam_pbh, "pbh": pbh,
            "summary": summary, "files": {"json": str(common.save_json(NAME, {"quick": quick, "variants": var,
                                                                             "ratios": ratios, "lambda_max": lm,
                                                                             "n_even": lam_even, "n_odd": lam_odd,
                                                                             "pbh": pbh, "summary": summary}))}}


def plot(res):
    """The lambda_max search of both controllers and the lambda_cr variants."""
    return common.save_png(lambda_max_search(res), NAME)


if __name__ == "__main__":
    plot(common.cli_main(main))
