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
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.dynamics.panel_hb import lco_branches
from panelflutter_cli.plots.bifurcation import bifurcation_figure
from panelflutter_cli.stages.lco import LcoBifurcation, LcoBranch, continuation_settings

NAME = "continuation_panels"
#: Continuation settings of the quick (coarse) and the full models.
QUICK = ["lco.continuation_points=150"]
FULL = ["lco.continuation_points=80", "lco.harmonics_max=7", "lco.energy_fraction=1e-3",
        "lco.continuation_step_max=0.2", "lco.continuation_lambda_max=2.0"]
CASES = (("isotropic_square", 0.0), ("isotropic_square", 45.0), ("composite_rect", 0.0),
         ("composite_rect", 45.0), ("composite_rect", 90.0))


def _witness(model, ca, yaw, pb, n_stable: int, n_unstable: int) -> list[dict]:
    """Time integration from points on the stable and the unstable parts of every branch."""
    out = []
    for b, br in enumerate(pb.branches):
        for want, count in ((True, n_stable), (False, n_unstable)):
            idx = np.flatnonzero((br.stable == want) & (br.amplitude > 0.05))
            pick = idx[np.unique(np.linspace(0, idx.size - 1, count).round().astype(int))] if idx.size else []
            for k in pick:
                p = br.points[k]
                r = lco_time(model, p.lam, yaw, ca, q0=hb_state(p.problem(pb.osc), p.x, p.omega), t_max=1.5)
                out.append({"branch": b, "lambda": p.lam, "stable": want, "hb_wmax_over_h": p.amplitude,
                            "hb_frequency_hz": p.omega / (2 * np.pi), "time_status": r.status,
                            "time_wmax_over_h": r.amplitude, "time_frequency_hz": r.frequency / (2 * np.pi),
                            "rel_diff": abs(r.amplitude - p.amplitude) / p.amplitude})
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
            "witness": wit, "wall_s": wall, "points_per_s": n_pts / wall}


def main(quick: bool = False, only=None) -> dict:
    """The five panel cases (or those whose key, e.g. ``composite_rect_yaw45``, is in ``only``); writes
    ``studies/out/continuation_panels[_<keys>][_quick].json``."""
    keys = {f"{n}_yaw{int(y)}": (n, y) for n, y in CASES}
    sel = [k for k in keys if only is None or k in only]
    res = {"quick": quick, "cases": {k: run_case(*keys[k], quick) for k in sel}}
    summary = []
    for key, cv in res["cases"].items():
        summary.append((f"{key}: lambda_cr", cv["lambda_cr"], None))
        summary.append((f"{key}: branches", len(cv["branches"]), None))
        summary.append((f"{key}: bifurcations", len(cv["bifurcations"]), None))
        st = [w["rel_diff"] for w in cv["witness"] if w["stable"] and w["time_status"] == "converged"]
        summary.append((f"{key}: stable witnesses, max rel. diff. W/h", max(st) if st else np.nan, None))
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
