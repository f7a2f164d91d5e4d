"""First- against third-order piston theory: LCO amplitude W_max/h against lambda at M = 2, 5, 8.

(a) SS isotropic square of Fig. 1a (``validation_isotropic_lco.yaml``: 12 x 12 mesh, the six x-modes,
c_a = 0.1), yaw 0; (b) the same panel with the 16 modes (1,1)..(4,4) of ``isotropic_square.yaml``
(c_a = 0.01) at yaw 45 deg. Time integration of the modal equations (``lco_time``) with the
aerodynamic force of :mod:`panelflutter_cli.rom.piston`; lambda is read as 2 q a^3 / (M D110) in
third order (M in place of beta), so the linear terms and lambda_cr are those of first order.
Besides W_max/h (which includes the mean deflection) each point records the mean offset
``max |w_mean|/h`` and the first-harmonic peak ``max |w_1|/h`` over the nodes, which separate the
static push of the quadratic term from the change of the oscillation.
"""
from __future__ import annotations

import sys
import time

import numpy as np

try:
    from studies import common
except ImportError:
    import common

from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.rom.piston import PistonTheory

NAME = "piston_theory_order"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
MACHS = (2.0, 5.0, 8.0)


def _point(model, lam, yaw, ca, theory) -> dict:
    r = lco_time(model, lam, yaw, ca, t_max=3.0, theory=theory)
    w = np.asarray(model.w_modes)
    return {"status": r.status.time_status, "wmax_over_h": r.amplitude, "frequency_hz": r.frequency / (2 * np.pi),
            "mean_over_h": float(np.abs(w @ r.q_mean).max() / model.h),
            "first_harmonic_over_h": float(np.abs(w @ r.Q).max() / model.h), "t_final": r.t_final}


def panel(name: str, yaw: float, overrides, ratios) -> dict:
    """One panel: lambda_cr and the LCO points of every theory at ``ratios`` x lambda_cr."""
    t0 = time.perf_counter()
    c = common.case(name, list(overrides) + ["aero.theory=third-order", "aero.mach=5"])
    model = common.model_of(c)
    first = common.model_of(common.case(name, list(overrides)))
    ca = c.aero.ca
    fl, fl1 = flutter_boundary(model, yaw, ca), flutter_boundary(first, yaw, ca)
    lams = np.asarray(ratios) * fl.lambda_cr
    theories = {"first": None, **{f"M{m:g}": PistonTheory(3, m) for m in MACHS}}
    curves = {k: [_point(model, float(L), yaw, ca, th) for L in lams] for k, th in theories.items()}
    wall = time.perf_counter() - t0
    print(f"  {name} yaw {yaw:g}: {len(lams)} lambdas x {len(theories)} theories, {wall:.1f} s",
          file=sys.stderr, flush=True)
    return {"case": name, "yaw_deg": yaw, "ca": ca, "n_modes": model.n, "lambda_cr": fl.lambda_cr,
            "lambda_cr_first_order_model": fl1.lambda_cr, "lambda": lams, "ratios": np.asarray(ratios),
            "curves": {k: {f: np.array([p[f] for p in v]) if f != "status" else [p[f] for p in v]
                           for f in v[0]} for k, v in curves.items()}, "wall_s": wall}


def main(quick: bool = False) -> dict:
    """Compute both panels; writes ``studies/out/piston_theory_order.json``."""
    res = {"quick": quick, "machs": list(MACHS)}
    mesh = common.mesh_overrides(quick, coarse=8)
    setups = {"a_yaw0": ("validation_isotropic_lco", 0.0, [],
                         (1.5, 2.5) if quick else (1.1, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0)),
              "b_yaw45": ("isotropic_square", 45.0,
                          mesh + ["modes.count=9", "modes.mn_max=[3,3]"] if quick else [],
                          (1.5,) if quick else (1.25, 1.5, 2.0, 3.0))}
    summary = []
    for key, (name, yaw, ov, ratios) in setups.items():
        p = res[key] = panel(name, yaw, ov, ratios)
        summary.append((f"{key}: lambda_cr third order (first-order model)", p["lambda_cr"],
                        p["lambda_cr_first_order_model"]))
        k = int(np.argmin(np.abs(p["ratios"] - 1.5)))
        base = p["curves"]["first"]
        for m in MACHS:
            cv = p["curves"][f"M{m:g}"]
            summary.append((f"{key}: W_max/h third order M={m:g} / first order at 1.5 x the critical lambda",
                            cv["wmax_over_h"][k] / base["wmax_over_h"][k], None))
            summary.append((f"{key}: W_max/h mean offset, third order M={m:g} at 1.5 x the critical lambda",
                            cv["mean_over_h"][k], None))
    res["summary"] = summary
    common.save_json(NAME, res)
    return res


def plot(res: dict) -> None:
    """Top: W_max/h (solid) and the first-harmonic peak (dotted) against lambda, per theory. Bottom: the
    change of W_max/h from first order (solid) and the mean offset (dashed), in % of first-order W_max/h."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex="col")
    for col, key in enumerate(("a_yaw0", "b_yaw45")):
        p = res[key]
        lam = np.r_[p["lambda_cr"], p["lambda"]]
        base = np.asarray(p["curves"]["first"]["wmax_over_h"])
        top, bottom = axes[0, col], axes[1, col]
        for k, cv in p["curves"].items():
            label = "first order" if k == "first" else f"third order, M = {k[1:]}"
            line, = top.plot(lam, np.r_[0.0, cv["wmax_over_h"]], "o-", ms=3, label=label)
            top.plot(lam, np.r_[0.0, cv["first_harmonic_over_h"]], ":", color=line.get_color())
            if k != "first":
                bottom.plot(p["lambda"], 100 * (np.asarray(cv["wmax_over_h"]) / base - 1), "o-", ms=3,
                            color=line.get_color(), label=f"$W_{{max}}/h$ change, M = {k[1:]}")
                bottom.plot(p["lambda"], 100 * np.asarray(cv["mean_over_h"]) / base, "--",
                            color=line.get_color(), label=f"mean offset, M = {k[1:]}")
        top.set(ylabel=r"$W_{max}/h$ (solid), first harmonic (dotted)",
                title=f"{p['case']}, yaw {p['yaw_deg']:g} deg, {p['n_modes']} modes, $c_a$={p['ca']:g}")
        bottom.set(xlabel=r"$\lambda$", ylabel="% of first-order $W_{max}/h$")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    common.save_png(fig, NAME, cases=("validation_isotropic_lco", "isotropic_square"))


if __name__ == "__main__":
    plot(common.cli_main(main))
