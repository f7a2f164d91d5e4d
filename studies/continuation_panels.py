"""LCO branches by pseudo-arclength continuation with Floquet stability and bifurcations.

The isotropic square (``isotropic_square.yaml``) at yaw 0 and 45 deg and the composite rectangle
(``composite_rect.yaml``) at 0, 45 and 90 deg, continued in lambda from lambda_cr up to
``continuation_lambda_max`` lambda_cr, past the amplitudes where the amplitude continuation of
Fig. 4 stops. Witness: time integration (``lco_time``) from the harmonic-balance state at points of
the stable and unstable parts of each branch: W_max/h and frequency where it converges.
"""
from __future__ import annotations

import sys
import time

import numpy as np

try:
    from studies import common
except ImportError:
    import common

from panelflutter_cli.dynamics.floquet import hb_state
from panelflutter_cli.dynamics.integrate import ModalODE
from panelflutter_cli.dynamics.orbit_checks import characterise
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.dynamics.panel_hb import lco_branches
from panelflutter_cli.plots.bifurcation import bifurcation_figure
from panelflutter_cli.stages.base import stage_blas
from panelflutter_cli.stages.lco import LcoBifurcation, LcoBranch, continuation_settings

NAME = "continuation_panels"
#: Continuation settings of the quick (coarse) models; the full models use the case's lco keys.
QUICK = ["lco.continuation_points=150"]
FULL: list[str] = []
CASES = (("isotropic_square", 0.0), ("isotropic_square", 45.0), ("composite_rect", 0.0),
         ("composite_rect", 45.0), ("composite_rect", 90.0))


def _witness(model, ca, yaw, pb, n_stable: int, n_unstable: int) -> list[dict]:
    """Time integration from points on the stable and the unstable parts of every branch (``left``: the
    last period's W_max/h differs from the branch by more than 1 %)."""
    out = []
    for b, br in enumerate(pb.branches):
        for want, count in ((True, n_stable), (False, n_unstable)):
            idx = np.flatnonzero((br.stable == want) & (br.amplitude > 0.05))
            pick = idx[np.unique(np.linspace(0, idx.size - 1, count).round().astype(int))] if idx.size else []
            for k in pick:
                p = br.points[k]
                x0 = hb_state(p.problem(pb.osc), p.x, p.omega)
                # stable: from the HB state until converged; unstable: perturbed by 1 %, over all of t_max
                r = lco_time(model, p.lam, yaw, ca, q0=x0, t_max=1.5) if want else \
                    lco_time(model, p.lam, yaw, ca, q0=1.01 * x0, t_max=1.5, tol=1e-12)
                out.append({"branch": b, "lambda": p.lam, "stable": want, "hb_wmax_over_h": p.amplitude,
                            "hb_frequency_hz": p.omega / (2 * np.pi), "time_status": r.status,
                            "time_wmax_over_h": r.amplitude, "time_frequency_hz": r.frequency / (2 * np.pi),
                            "rel_diff": abs(r.amplitude - p.amplitude) / p.amplitude,
                            "left": bool(abs(r.amplitude - p.amplitude) > 0.01 * p.amplitude)})
    return out


def _beyond(model, ca, yaw, pb, t_window: float) -> list[dict]:
    """Past each loss of stability of a branch (NS, PD, fold, branch point after stable points): the
    motion at 1.02 lambda_b from the first unstable HB state, slightly perturbed: Poincare section,
    spectrum, largest Lyapunov exponent."""
    out = []
    for f in pb.bifurcations:
        br = pb.branches[f.branch]
        k = f.index
        if f.kind == "hopf" or not (br.stable[k] and k + 1 < len(br.points) and not br.stable[k + 1]):
            continue
        p = br.points[k + 1]
        lam = 1.02 * f.lam
        ode = ModalODE.from_model(model, lam, yaw, ca)
        x0 = hb_state(p.problem(pb.osc), p.x, p.omega) * 1.01
        dt = 0.1 / ode.omega_max
        c = characterise(model, ode, x0, t_window, t_window, dt, 20 * 2 * np.pi / p.omega,
                         int(np.ceil(20 * 2 * np.pi / p.omega / dt)))
        out.append({"after": f.kind, "branch": f.branch, "lambda": lam, "section_spread": c.section_spread,
                    "peaks_hz": c.peaks_hz, "lyapunov_per_s": c.lyapunov,
                    "lyapunov_per_period": c.lyapunov * 2 * np.pi / p.omega, "wmax_over_h": c.wmax_over_h,
                    "branch_frequency_hz": p.omega / (2 * np.pi), "branch_wmax_over_h": p.amplitude})
    return out


def run_case(name: str, yaw: float, quick: bool) -> dict:
    ov = common.mesh_overrides(True) + (["modes.mn_max=[3,3]", "modes.count=9"] if name == "isotropic_square"
                                        else ["modes.count=8"]) if quick else []
    c = common.case(name, ov + (QUICK if quick else FULL))
    model = common.model_of(c)
    t0 = time.perf_counter()
    pb = lco_branches(model, yaw, c.aero.ca, continuation_settings(c.lco))
    wall = time.perf_counter() - t0
    n_pts = sum(len(b.points) for b in pb.branches)
    t0 = time.perf_counter()
    wit = _witness(model, c.aero.ca, yaw, pb, 3 if quick else 10, 2 if quick else 3)
    beyond = _beyond(model, c.aero.ca, yaw, pb, 0.3 if quick else 0.5)
    rows = [(b["after"], round(b["lambda"], 1), round(b["section_spread"], 3), np.round(b["peaks_hz"][:3], 1).tolist(),
             round(b["lyapunov_per_s"], 2)) for b in beyond]
    print(f"  {name} yaw {yaw:g}: beyond (after, lambda, section spread, peaks [Hz], Lyapunov [1/s]): {rows}",
          file=sys.stderr, flush=True)
    print(f"  {name} yaw {yaw:g}: {len(pb.branches)} branches, {n_pts} points in {wall:.1f} s, witnesses "
          f"{time.perf_counter() - t0:.1f} s; bifurcations "
          f"{[(b.kind, round(b.lam, 1), b.branch) for b in pb.bifurcations]}", file=sys.stderr, flush=True)
    branches = []
    for br in pb.branches:
        lb = LcoBranch.of(br, model.n)
        branches.append({"lambda": lb.lam, "wmax_over_h": lb.wmax_over_h, "frequency_hz": lb.frequency_hz,
                         "stable": lb.stable, "harmonics": lb.harmonics, "stop": br.stop})
    return {"case": name, "yaw_deg": yaw, "n_modes": model.n, "lambda_cr": pb.flutter.lambda_cr,
            "branches": branches,
            "bifurcations": [{"kind": b.kind, "lambda": b.lam, "wmax_over_h": b.amplitude,
                              "frequency_hz": b.omega / (2 * np.pi), "branch": b.branch, "note": b.note}
                             for b in pb.bifurcations],
            "witness": wit, "beyond": beyond, "wall_s": wall, "points_per_s": n_pts / wall}


def main(quick: bool = False, only=None) -> dict:
    """The five panel cases (or those whose key, e.g. ``composite_rect_yaw45``, is in ``only``); writes
    ``studies/out/continuation_panels[_<keys>][_quick].json``."""
    keys = {f"{n}_yaw{int(y)}": (n, y) for n, y in CASES}
    sel = [k for k in keys if only is None or k in only]
    with stage_blas():
        res = {"quick": quick, "cases": {k: run_case(*keys[k], quick) for k in sel}}
    summary = []
    for key, cv in res["cases"].items():
        summary.append((f"{key}: lambda_cr", cv["lambda_cr"], None))
        summary.append((f"{key}: branches", len(cv["branches"]), None))
        summary.append((f"{key}: bifurcations", len(cv["bifurcations"]), None))
        st = [w["rel_diff"] for w in cv["witness"] if w["stable"] and w["time_status"] == "converged"]
        summary.append((f"{key}: stable witnesses, max rel. diff. W/h", max(st) if st else np.nan, None))
        un = [w["left"] for w in cv["witness"] if not w["stable"]]
        summary.append((f"{key}: unstable witnesses that left the branch", f"{sum(un)}/{len(un)}", None))
    res["summary"] = summary
    common.save_json(_name(only, quick), res)
    return res


def _name(only, quick: bool) -> str:
    return NAME + ("_" + "_".join(only) if only else "") + ("_quick" if quick else "")


def plot(res: dict) -> None:
    """One bifurcation diagram per case."""
    panels = {}
    for key, cv in res["cases"].items():
        brs = [LcoBranch(np.asarray(b["lambda"]), np.asarray(b["wmax_over_h"]), np.asarray(b["frequency_hz"]),
                         np.asarray(b["stable"], bool), np.asarray(b["harmonics"]), np.zeros((0, 0)), np.zeros(0),
                         b["stop"]) for b in cv["branches"]]
        bifs = [LcoBifurcation(b["kind"], b["lambda"], b["wmax_over_h"], b["frequency_hz"], b["branch"], b["note"])
                for b in cv["bifurcations"]]
        panels[f"{cv['case']} yaw {cv['yaw_deg']:g} ({cv['n_modes']} modes)"] = (brs, bifs, cv["lambda_cr"])
    common.save_png(bifurcation_figure(panels), _name(res.get("only"), res["quick"]))


if __name__ == "__main__":
    picked = [a for a in sys.argv[1:] if not a.startswith("--")] or None
    out = main(quick="--quick" in sys.argv[1:], only=picked)
    out["only"] = picked
    common.print_summary(out["summary"])
    plot(out)
