"""LCO branches by pseudo-arclength continuation with Floquet stability, bifurcations and branch switching.

The isotropic square (``isotropic_square.yaml``) at yaw 0 and 45 deg and the composite rectangle
(``composite_rect.yaml``) at 0, 45 and 90 deg (16 modes in the full mode, 8-9 on coarse meshes in the
quick mode), continued in lambda from every Hopf point up to ``continuation_lambda_max`` lambda_cr,
past the amplitudes where the amplitude continuation of Fig. 4 stops, with the branches switched at
branch points and period doublings. Witness: time integration (``lco_time``) from the
harmonic-balance state at points of the stable and unstable parts of each branch (W_max/h and
frequency where it converges), and past every loss of stability of a branch a long integration:
Poincare section, spectrum and the largest Lyapunov exponent with its chaos verdict
(:func:`panelflutter_cli.dynamics.orbit_checks.characterise`). ``table`` lists every bifurcation
other than Hopf points: case, kind, lambda, W_max/h and what time integration shows there.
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
from panelflutter_cli.dynamics.lco_time import OpenLoop, lco_time
from panelflutter_cli.dynamics.panel_hb import lco_branches
from panelflutter_cli.plots.bifurcation import bifurcation_figure
from panelflutter_cli.stages.base import stage_blas
from panelflutter_cli.stages.lco import LcoBifurcation, LcoBranch, continuation_settings

NAME = "continuation_panels"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
#: Continuation settings of the quick (coarse) models; the full models use the case's lco keys.
QUICK = ["lco.continuation_points=60"]
FULL = ["lco.continuation_points=150"]
#: Prefix of the summary rows left out of the regression record (time-integration witnesses).
INFO = "(info) "
#: Section spread below which a time history counts as periodic (one Poincare point).
PERIODIC_SPREAD = 1e-2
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
                            "hb_frequency_hz": p.omega / (2 * np.pi), "time_status": r.status.time_status,
                            "time_wmax_over_h": r.amplitude, "time_frequency_hz": r.frequency / (2 * np.pi),
                            "rel_diff": abs(r.amplitude - p.amplitude) / p.amplitude,
                            "left": bool(abs(r.amplitude - p.amplitude) > 0.01 * p.amplitude)})
    return out


def _verdict(c, branch_amp: float) -> str:
    """What the long integration shows: chaotic (Lyapunov verdict), quasi-periodic (spread Poincare
    section, not chaotic) or periodic (one section point), then whether it is the branch's orbit."""
    if c.verdict == "chaotic":
        return "chaotic"
    if not c.section_spread < PERIODIC_SPREAD:
        return "quasi-periodic"
    return "periodic, on the branch" if abs(c.wmax_over_h - branch_amp) < 0.01 * branch_amp else \
        f"periodic, another orbit (W/h {c.wmax_over_h:.3f})"


def _beyond(model, ca, yaw, pb, t_window: float) -> list[dict]:
    """Past each loss of stability of a branch (NS, PD, fold, branch point after stable points): the
    motion at 1.02 lambda_b from the first unstable HB state, slightly perturbed: Poincare section,
    spectrum, largest Lyapunov exponent (renormalised every 2 periods, at least 12 chunks)."""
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
        chunk = 2 * 2 * np.pi / p.omega
        c = characterise(model, ode, x0, t_window, t_window, dt, chunk, int(np.ceil(chunk / dt)))
        out.append({"after": f.kind, "branch": f.branch, "bifurcation_lambda": f.lam, "lambda": lam,
                    "section_spread": c.section_spread, "peaks_hz": c.peaks_hz, "lyapunov_per_s": c.lyapunov,
                    "lyapunov_error_per_s": c.lyapunov_error, "lyapunov_verdict": c.verdict,
                    "lyapunov_per_period": c.lyapunov * 2 * np.pi / p.omega, "wmax_over_h": c.wmax_over_h,
                    "branch_frequency_hz": p.omega / (2 * np.pi), "branch_wmax_over_h": p.amplitude,
                    "verdict": _verdict(c, p.amplitude)})
    return out


def _table(pb, beyond: list[dict], witness: list[dict]) -> list[dict]:
    """One row per bifurcation other than a Hopf point: where, and what time integration shows there
    (the long integration past a loss of stability; else what the witnesses of its branch did)."""
    rows = []
    for f in pb.bifurcations:
        if f.kind == "hopf":
            continue
        br = pb.branches[f.branch]
        k = f.index
        after = [b for b in beyond if b["branch"] == f.branch and b["bifurcation_lambda"] == f.lam
                 and b["after"] == f.kind]
        if after:
            what = after[0]["verdict"] + f" (Lyapunov {after[0]['lyapunov_per_s']:.2g} +- " \
                f"{after[0]['lyapunov_error_per_s']:.1g} 1/s, {after[0]['lyapunov_verdict']})"
        else:
            st = "stable" if br.stable[min(k + 1, len(br.points) - 1)] else "unstable"
            left = [w["left"] for w in witness if w["branch"] == f.branch and not w["stable"]]
            what = f"branch {st} after it" + (f"; unstable witnesses left it {sum(left)}/{len(left)}" if left else "")
        rows.append({"kind": f.kind, "lambda": f.lam, "wmax_over_h": f.amplitude, "branch": f.branch,
                     "origin": br.origin, "time": what})
    return rows


def run_case(name: str, yaw: float, quick: bool) -> dict:
    ov = common.mesh_overrides(True) + (["modes.mn_max=[3,3]", "modes.count=9"] if name == "isotropic_square"
                                        else ["modes.count=8"]) if quick else []
    c = common.case(name, ov + (QUICK if quick else FULL))
    model = common.model_of(c)
    t0 = time.perf_counter()
    pb = lco_branches(model, yaw, c.aero.ca, continuation_settings(c.lco), switching=c.lco.branch_switching)
    wall = time.perf_counter() - t0
    n_pts = sum(len(b.points) for b in pb.branches)
    t0 = time.perf_counter()
    wit = _witness(model, c.aero.ca, yaw, pb, 2 if quick else 5, 1 if quick else 2)
    beyond = _beyond(model, c.aero.ca, yaw, pb, 0.1 if quick else 0.3)
    table = _table(pb, beyond, wit)
    for r in table:
        print(f"  {name} yaw {yaw:g}: {r['kind']:<16} lambda {r['lambda']:8.1f}  W/h {r['wmax_over_h']:6.3f}  "
              f"branch {r['branch']} ({r['origin']}): {r['time']}", file=sys.stderr, flush=True)
    print(f"  {name} yaw {yaw:g}: {len(pb.branches)} branches, {n_pts} points in {wall:.1f} s, witnesses "
          f"{time.perf_counter() - t0:.1f} s; bifurcations "
          f"{[(b.kind, round(b.lam, 1), b.branch) for b in pb.bifurcations]}", file=sys.stderr, flush=True)
    branches = []
    for br in pb.branches:
        lb = LcoBranch.of(br, model.n)
        branches.append({"lambda": lb.lam, "wmax_over_h": lb.wmax_over_h, "frequency_hz": lb.frequency_hz,
                         "stable": lb.stable, "harmonics": lb.harmonics, "stop": br.stop, "origin": br.origin,
                         "parent": br.parent, "period_multiple": br.period_multiple})
    return {"case": name, "yaw_deg": yaw, "n_modes": model.n, "lambda_cr": pb.flutter.lambda_cr,
            "branches": branches,
            "bifurcations": [{"kind": b.kind, "lambda": b.lam, "wmax_over_h": b.amplitude,
                              "frequency_hz": b.omega / (2 * np.pi), "branch": b.branch, "note": b.note}
                             for b in pb.bifurcations],
            "witness": wit, "beyond": beyond, "table": table, "wall_s": wall, "points_per_s": n_pts / wall}


def main(quick: bool = False, only=None) -> dict:
    """The five panel cases (or those whose key, e.g. ``composite_rect_yaw45``, is in ``only``); writes
    ``studies/out/continuation_panels[_<keys>][_quick].json``."""
    keys = {f"{n}_yaw{int(y)}": (n, y) for n, y in CASES}
    sel = [k for k in keys if only is None or k in only]
    with stage_blas():
        # no stage keeps a branch set: a warm run reads each case back (common.memo)
        res = {"quick": quick, "cases": {k: common.memo(f"{NAME}.case", {"case": keys[k][0], "yaw": keys[k][1],
                                                                          "quick": quick},
                                                        lambda k=k: run_case(*keys[k], quick)) for k in sel}}
    summary = []
    for key, cv in res["cases"].items():
        summary.append((f"{key}: lambda_cr", cv["lambda_cr"], None))
        summary.append((f"{key}: branches", len(cv["branches"]), None))
        summary.append((f"{key}: switched branches", sum(b["origin"] != "hopf" for b in cv["branches"]), None))
        summary.append((f"{key}: bifurcations", len(cv["bifurcations"]), None))
        kinds = [b["kind"] for b in cv["bifurcations"]]
        for kind in ("fold", "branch_point", "period_doubling", "neimark_sacker"):
            summary.append((f"{key}: {kind} count", kinds.count(kind), None))
        first = [b for b in cv["bifurcations"] if b["branch"] == 0 and b["kind"] != "hopf"]
        summary.append((f"{key}: first bifurcation on branch 0, lambda", first[0]["lambda"] if first else None, None))
        st = [w["rel_diff"] for w in cv["witness"] if w["stable"] and w["time_status"] == OpenLoop.PERIODIC.time_status]
        summary.append((f"{INFO}{key}: stable witnesses, max rel. diff. W/h", max(st) if st else np.nan, None))
        un = [w["left"] for w in cv["witness"] if not w["stable"]]
        summary.append((f"{INFO}{key}: unstable witnesses that left the branch", f"{sum(un)}/{len(un)}", None))
        summary.append((f"{INFO}{key}: chaotic verdicts past a loss of stability",
                        sum(b["lyapunov_verdict"] == "chaotic" for b in cv["beyond"]), None))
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
    common.save_png(bifurcation_figure(panels), _name(res.get("only"), res["quick"]),
                    cases=tuple(dict.fromkeys(n for n, _ in CASES)))


if __name__ == "__main__":
    picked = [a for a in sys.argv[1:] if not a.startswith("--")] or None
    out = main(quick="--quick" in sys.argv[1:], only=picked)
    out["only"] = picked
    common.print_summary(out["summary"])
    plot(out)
