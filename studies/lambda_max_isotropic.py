"""lambda_cr with PZT5A only in the patch cells against the paper's 449, lambda_max of LQG and LQR/EKF
with the LE/TE patches at yaw 0 by the lambda_max protocol against the paper's 920 / 1750, and the
measured causes of the gaps: the flutter boundary of the antisymmetric-in-y (n even) mode family
that no y-symmetric patch pair can reach (PBH), and the linear cap lambda_lin.

The panel is ``configs/isotropic_le_te_patches.yaml`` (aluminium 0.05 in, PZT5A in place of the
outer aluminium only in the 24 LE/TE cells, lambda in the aluminium D110); the variants change one
thing each: PZT in the grouped frame (``isotropic_grouped_patches.yaml``), on every cell, and the
old model with PZT layers over the whole panel in its own D110 (``isotropic_square_piezo.yaml``).
The n-even / n-odd split uses the mirror symmetry of each mode shape about y = b/2 (exact for a
y-symmetric layout, whether or not a mode has an (m, n) label).
"""
from __future__ import annotations

import dataclasses

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common

from panelflutter_cli.stages.base import load_or_run
from panelflutter_cli.control.config import io_plan
from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
from panelflutter_cli.stages.lambda_max import LAMBDA_MAX
from panelflutter_cli.stages.modal import ModalResult
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.control.pbh import pbh_report
from panelflutter_cli.control.statespace import design_model
from panelflutter_cli.plots.control import lambda_max_search

NAME = "lambda_max_isotropic"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
CASE = "isotropic_le_te_patches"
PAPER = {"lambda_cr_al": 512.0, "lambda_cr_pzt": 449.0, "lqg": 920.0, "lqr-ekf": 1750.0, "lqg fast filter": 920.0}
#: R_e factor of the fast LQG filter (``control.re_scale``)
FAST_RE = 1e-7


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


def y_parity(model) -> np.ndarray:
    """Per mode +1 (symmetric about y = b/2, the n-odd family) or -1 (antisymmetric, n even), from
    the mode shape at mirrored nodes; 0 for a mode that is neither (to 1e-6 of its maximum)."""
    x, y = model.nodes[:, 0], model.nodes[:, 1]
    key = {(round(a, 9), round(b, 9)): i for i, (a, b) in enumerate(zip(x, y))}
    mirror = np.array([key[(round(a, 9), round(model.b - b, 9))] for a, b in zip(x, y)])
    W = model.w_modes
    scale = np.abs(W).max(axis=0)
    sym = np.abs(W - W[mirror]).max(axis=0) <= 1e-6 * scale
    anti = np.abs(W + W[mirror]).max(axis=0) <= 1e-6 * scale
    return np.where(sym, 1, np.where(anti, -1, 0))


def main(quick: bool = False) -> dict:
    mesh = common.mesh_overrides(quick, full=10, coarse=6)
    modes = ["modes.count=9", "modes.mn_max=[3,3]"] if quick else []
    ov = mesh + modes + le_te_overrides(quick)
    al = common.case("isotropic_square", mesh + modes + ["damping.modal_zeta=0.01"])
    le = common.case(CASE, ov)
    m_al, m_le = common.model_of(al), common.model_of(le)
    yaw, ca = 0.0, le.aero.ca
    fl = lambda m, c=ca: float(flutter_boundary(m, yaw, c).lambda_cr)  # noqa: E731
    # lambda_cr of the variants: each changes one thing, nothing tuned
    var = {"aluminium": fl(m_al), "PZT in the LE/TE cells": fl(m_le)}
    if not quick:
        var["PZT in the grouped frame"] = fl(common.model_of(common.case("isotropic_grouped_patches", ov)))
    var["PZT on every cell"] = fl(common.model_of(common.case(CASE, ov + ["piezo.patches=all-cells"])))
    old = common.case("isotropic_square_piezo", mesh + modes)
    var["PZT layers over the whole panel, own D110 (old model)"] = fl(common.model_of(old))
    ol = OpenLoopLCO(m_le, yaw, ca)
    lm = {}
    # the case's tuning (paper eq. 33) for both, and the LQG with a fast filter (R_e x 1e-7;
    # studies/lqg_gap.py sweeps the factor from 1e-8 to 1e2)
    for key, ctl, extra in (("lqg", "lqg", []), ("lqr-ekf", "lqr-ekf", []),
                            ("lqg fast filter", "lqg", [f"control.re_scale={FAST_RE:g}"])):
        c = common.case(CASE, ov + [f"control.controller={ctl}"] + extra)
        res, _, _ = load_or_run(LAMBDA_MAX, c, common.cache_dir(), progress=print, upstream=ModalResult(m_le, {}), ol=ol)
        lm[key] = res.to_dict()
    if not quick:
        # the other reading of the n-even cap: the LE patch moved one row towards y = 0 (no longer
        # symmetric about y = b/2, the same cells otherwise): if the cap is the cause, lambda_max passes it
        le_cells = [c - le.mesh.nx for c in next(p.cells for p in le.piezo.patches if p.name == "LE")]
        te_cells = list(next(p.cells for p in le.piezo.patches if p.name == "TE"))
        shifted = ov + ["control.controller=lqr-ekf",
                        f"piezo.patches=[{{name: LE, cells: {le_cells}}}, {{name: TE, cells: {te_cells}}}]"]
        c = common.case(CASE, shifted)
        m_sh = common.model_of(c)
        res, _, _ = load_or_run(LAMBDA_MAX, c, common.cache_dir(), progress=print, upstream=ModalResult(m_sh, {}))
        lm["lqr-ekf, LE patch shifted"] = res.to_dict()
    parity = y_parity(m_le)
    even, odd = np.nonzero(parity == -1)[0], np.nonzero(parity == 1)[0]
    lam_even, lam_odd = fl(sub_model(m_le, even)), fl(sub_model(m_le, odd))
    act, sensors = io_plan(m_le, le)
    lam_pbh = 1.05 * lam_even
    ss = design_model(m_le, lam_pbh, yaw, ca, act, sensors)
    rep = pbh_report(ss.A, ss.B, ss.C, m_le.mn)
    # the unstable eigenvalue of the n-even family: the one of the full model nearest to the unstable
    # eigenvalue of the n-even modes alone (by mode-shape parity: the PBH families need (m, n) labels,
    # which some modes of the patched panel lack)
    ev_even = np.linalg.eigvals(design_model(sub_model(m_le, even), lam_pbh, yaw, ca, act, sensors).A)
    s_even = ev_even[np.argmax(ev_even.real)]
    crit_even = [min(rep.critical, key=lambda c: abs(c.eigenvalue - complex(s_even.real, abs(s_even.imag))))] \
        if rep.critical and s_even.real > 0 else []
    b_even = float(np.abs(m_le.Bv[even]).max() / np.abs(m_le.Bv).max())
    summary = [
        ("lambda_cr aluminium (no PZT)", var["aluminium"], PAPER["lambda_cr_al"]),
        ("lambda_cr with PZT5A only in the LE/TE cells (aluminium D110)", var["PZT in the LE/TE cells"],
         PAPER["lambda_cr_pzt"]),
        ("lambda_cr with PZT5A on every cell (aluminium D110)", var["PZT on every cell"], None),
        ("lambda_cr old model: PZT layers over the whole panel (own D110)",
         var["PZT layers over the whole panel, own D110 (old model)"], PAPER["lambda_cr_pzt"]),
    ]
    if "PZT in the grouped frame" in var:
        summary.insert(2, ("lambda_cr with PZT5A only in the grouped frame (aluminium D110)",
                           var["PZT in the grouped frame"], None))
    for ctl, label in (("lqg", "LQG"), ("lqr-ekf", "LQR/EKF"), ("lqg fast filter", f"LQG, R_e x {FAST_RE:g}")):
        d = lm[ctl]
        # the fast filter sits near the accuracy limit of the Kalman Riccati solve (on the quick model
        # its residual is 4.6e-12 against the 4.0e-12 limit at lambda 574): where it has a design
        # hinges on round-off there, so its quick rows are informational
        info = "(info) " if quick and ctl == "lqg fast filter" else ""
        # compared: the bracket [lambda_max, first failure] of two adjacent protocol grid points, by
        # overlap (a verdict flip at either end under round-off moves it by one grid step)
        summary += [(f"{info}lambda_max {label} (LE/TE, yaw 0): [lambda_max, first failure]",
                     [d["lambda_max"], d["first_failure"]], PAPER[ctl]),
                    (f"(info) {label} first failure outcome", d["first_failure_outcome"], None),
                    (f"{info}{label} linear cap lambda_lin", d["lambda_lin"], None),
                    (f"(info) {label} lambda_lin cause", d["lambda_lin_cause"], None),
                    (f"(info) {label} evaluated lambdas per outcome", d["counts"], None)]
    if "lqr-ekf, LE patch shifted" in lm:
        d = lm["lqr-ekf, LE patch shifted"]
        summary += [("lambda_max LQR/EKF, LE patch one row off symmetry: [lambda_max, first failure]",
                     [d["lambda_max"], d["first_failure"]], None),
                    ("LQR/EKF, LE patch one row off symmetry: linear cap lambda_lin", d["lambda_lin"], None),
                    ("(info) LQR/EKF, LE patch one row off symmetry: lambda_lin cause", d["lambda_lin_cause"], None)]
    summary += [
        ("lambda_cr of the n-even family (y-antisymmetric modes) alone", lam_even, None),
        ("lambda_cr of the n-odd family (y-symmetric modes) alone", lam_odd, None),
        ("modes neither symmetric nor antisymmetric about y = b/2", int(np.sum(parity == 0)), None),
        # zero in exact arithmetic (y-symmetric patches): compared as verdicts with a margin of 1e-8,
        # the round-off-sized numbers themselves are "(info) "
        ("n-even family not actuated (max |Bv| ratio < 1e-8)", bool(b_even < 1e-8), None),
        ("unstable n-even eigenvalue uncontrollable and unobservable at 1.05 x its flutter (PBH margins < 1e-8)",
         bool(crit_even) and all(c.ctrb < 1e-8 and c.obsv < 1e-8 for c in crit_even), None),
        ("(info) max |Bv| n-even / max |Bv|", b_even, None),
        ("(info) PBH margins (ctrb, obsv) of the unstable n-even eigenvalues",
         [[c.ctrb, c.obsv] for c in crit_even], None),
    ]
    out = {"quick": quick, "lambda_cr_variants": var, "lambda_max": lm, "lambda_cr_n_even": lam_even,
           "lambda_cr_n_odd": lam_odd, "pbh_lambda": lam_pbh, "summary": summary}
    out["files"] = {"json": str(common.save_json(NAME, out))}
    return out


def plot(res):
    """The lambda_max search of both controllers and the lambda_cr variants."""
    return common.save_png(lambda_max_search(res), NAME, cases=(CASE,))


if __name__ == "__main__":
    plot(common.cli_main(main))
