"""Fig. 3: modal convergence, lambda at W_max/h = 1 against the number of modes (yaw 0 and 45 deg).

SS isotropic square, 12x12 mesh, c_a = 0.01; two families of mode sets at both yaw angles: the
square sets (1,1)..(m,m) for m = 2..6 and the lowest N modes (N = 6, 9, 16, 25, 30; mode 31 of 12x12 is (7,1), unresolved; a degenerate
(m,n)/(n,m) pair may be split at the cut), plus the six x-modes (1,1)..(6,1) at yaw 0. Harmonic balance with the case's harmonics.
Where the branch ends before W_max/h = 1 (``converged`` False) ``lambda_at_1`` is nan and
``wmax_reached`` is the largest amplitude of the converged part of the branch.
"""
from __future__ import annotations

import time

import numpy as np

try:
    from studies import common
except ImportError:
    import common

from panelflutter_cli.dynamics.lco_freq import lco_curve
from panelflutter_cli.plots.lco import modal_convergence

NAME = "fig03_modal_convergence"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
TARGET = 1.0  # W_max/h


def mode_sets(quick: bool):
    """(label, mn_max) of the square mode sets and of the x-only set."""
    square = [[2, 2], [3, 3]] if quick else [[2, 2], [3, 3], [4, 4], [5, 5], [6, 6]]
    xonly = [[3, 1]] if quick else [[6, 1]]   # the quick 6x6 mesh resolves (m, n) <= (3, 3) (fe/modes.py)
    return square, xonly


def lambda_at(name: str, mn_max, yaw: float, overrides, harmonics=None, count=None) -> dict:
    """lambda_cr and lambda at W_max/h = TARGET for one mode set (``mn_max``, or the lowest ``count``)."""
    if count is not None:
        ov = overrides + ["modes.mn_max=null", f"modes.count={count}", f"aero.yaw_deg={yaw}"]
    else:
        ov = overrides + [f"modes.mn_max=[{mn_max[0]},{mn_max[1]}]", f"modes.count={mn_max[0] * mn_max[1]}",
                          f"aero.yaw_deg={yaw}"]
    c = common.case(name, ov)
    model = common.model_of(c)
    H = c.lco.harmonics if harmonics is None else harmonics
    t0 = time.perf_counter()
    pts, fl = lco_curve(model, yaw, c.aero.ca, [0.25, 0.5, 0.75, TARGET], harmonics=H)
    p = pts[-1]
    # lco_curve continues from a failed point; only an all-converged branch counts
    good = all(q.converged for q in pts)
    ok = [q.wmax_over_h for q in pts[: next((i for i, q in enumerate(pts) if not q.converged), len(pts))]]
    return {"wmax_reached": max(ok) if ok else 0.0, "n_modes": model.n, "mn_max": mn_max, "lambda_cr": fl.lambda_cr,
            "lambda_at_1": p.lam if good else np.nan, "frequency_hz_at_1": p.frequency_hz if good else np.nan,
            "converged": good, "harmonics": H, "wall_s": time.perf_counter() - t0}


def _convergence_rows(summary: list, d: dict, where: str, family: str, paper_tol) -> None:
    """Summary rows of one mode family: lambda(W/h=1) per set and the relative changes 16->25, 25->30."""
    n, lam = d["n_modes"], d["lambda_at_1"]
    for i in range(len(n)):
        summary.append((f"{where}: lambda(W/h=1), {family}{n[i]} modes", lam[i], None))
    for a, b, tol in ((16, 25, paper_tol), (25, 30, None)):
        if a in n and b in n:
            d[f"rel_change_{a}_to_{b}"] = rel = abs(lam[n.index(b)] - lam[n.index(a)]) / lam[n.index(a)]
            summary.append((f"{where}: rel. change {family}{a} -> {b} modes", rel, tol))


def main(quick: bool = False) -> dict:
    """Compute the convergence table; writes ``studies/out/fig03_modal_convergence.json``."""
    square, xonly = mode_sets(quick)
    mesh = common.mesh_overrides(quick)
    res = {"quick": quick, "target_wmax_over_h": TARGET}
    for yaw in (0, 45):
        rows = [lambda_at("isotropic_square", s, yaw, mesh) for s in square]
        res[f"yaw_{yaw}"] = {k: [r[k] for r in rows] for k in rows[0]}
    counts = [4, 8] if quick else [6, 9, 16, 25, 30]
    # mode 9 of the 6x6 mesh is (4,1) and mode 31 of the 12x12 mesh is (7,1): not resolved (fe/modes.py)
    for yaw in (0, 45):
        rows = [lambda_at("isotropic_square", None, yaw, mesh, count=n) for n in counts]
        res[f"yaw_{yaw}_lowest"] = {k: [r[k] for r in rows] for k in rows[0]}
    xs = [lambda_at("isotropic_square", s, 0, mesh) for s in xonly]
    res["yaw_0_xmodes"] = {k: [r[k] for r in xs] for k in xs[0]}
    summary = []
    for yaw in (0, 45):
        _convergence_rows(summary, res[f"yaw_{yaw}"], f"yaw {yaw}", "", None)
        _convergence_rows(summary, res[f"yaw_{yaw}_lowest"], f"yaw {yaw}", "lowest ", 0.01)
    x = res["yaw_0_xmodes"]
    summary.append((f"yaw 0: lambda(W/h=1), {x['n_modes'][0]} x-modes", x["lambda_at_1"][0], None))
    res["summary"] = summary
    common.save_json(NAME, res)
    return res


def plot(res: dict) -> None:
    """lambda(W/h = 1) vs number of modes, one panel per yaw angle."""
    common.save_png(modal_convergence(res), NAME, cases=("isotropic_square",))


if __name__ == "__main__":
    plot(common.cli_main(main))
