"""Fig. 1: LCO validation, W_max/h vs lambda by harmonic balance and by time integration.

(a) SS isotropic square 12x12, six x-modes (1,1)..(6,1), c_a = 0.1 (``validation_isotropic_lco.yaml``);
(b) SS [0/45/-45/90]s composite square (``validation_composite_lco.yaml``), six x-modes, c_a = 0.1.
Both at zero yaw.
The time integration is run at the harmonic-balance lambdas, from a small disturbance.
"""
from __future__ import annotations

import time

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common

from panelflutter_cli.dynamics.lco_freq import lco_curve
from panelflutter_cli.dynamics.lco_time import OpenLoop, lco_time
from panelflutter_cli.plots.lco import lco_validation

NAME = "fig01_lco_validation"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
#: Reference value from the paper's text (section IV.C): 16-mode isotropic panel, c_a = 0.01.
PAPER = {"lambda_cr_isotropic_16mode_ca001": 512.0}

#: The validation cases: the same cases as ``isotropic_square`` with
#: ``modes.count=6, modes.mn_max=[6,1], aero.ca=0.1`` and ``composite_square`` (same modal keys).
#: Quick mesh: the six x-modes need nx >= 12 (2 cells per half-wave, fe/modes.py); n = 1 needs
#: ny >= 2, ny = 4 keeps 4 cells per y half-wave at a third of the 12x12 cost.
QUICK_MESH = ["mesh.nx=12", "mesh.ny=4"]
PANELS = {
    "a_isotropic": ("validation_isotropic_lco", []),
    "b_composite": ("validation_composite_lco", []),
}


def panel_curves(name: str, overrides, amplitudes, harmonics: int, t_max: float = 2.0) -> dict:
    """HB curve at ``amplitudes`` and time-domain W_max/h at the HB lambdas."""
    c = common.case(name, overrides)
    model = common.model_of(c)
    yaw, ca = c.aero.yaw_deg, c.aero.ca
    t0 = time.perf_counter()
    pts, fl = lco_curve(model, yaw, ca, amplitudes, harmonics=harmonics)
    t_hb = time.perf_counter() - t0
    ok = [p for p in pts if p.converged]
    lam = np.array([p.lam for p in ok])
    t0 = time.perf_counter()
    runs = [lco_time(model, float(L), yaw, ca, t_max=t_max, tol=1e-4) for L in lam]
    t_time = time.perf_counter() - t0
    w_hb = np.array([p.wmax_over_h for p in ok])
    w_t = np.array([r.amplitude if r.status == OpenLoop.PERIODIC else np.nan for r in runs])
    f_hb = np.array([p.frequency_hz for p in ok])
    f_t = np.array([r.frequency / (2 * np.pi) for r in runs])
    rel = np.abs(w_t - w_hb) / w_hb
    return {"lambda_cr": fl.lambda_cr, "flutter_frequency_hz": fl.frequency_hz, "flutter_modes": fl.mn,
            "n_modes": model.n, "mesh": [c.mesh.nx, c.mesh.ny], "ca": ca, "harmonics": harmonics,
            "lambda_hb": lam, "wmax_hb": w_hb, "freq_hb": f_hb,
            "lambda_time": lam, "wmax_time": w_t, "freq_time": f_t,
            "time_status": [r.status.time_status for r in runs],
            "hb_failed": [p.wmax_over_h for p in pts if not p.converged],
            "max_rel_diff": float(np.nanmax(rel)) if rel.size else np.nan,
            "max_rel_diff_freq": float(np.nanmax(np.abs(f_t - f_hb) / f_hb)) if rel.size else np.nan,
            "wall_s": {"hb": t_hb, "time": t_time}}


def main(quick: bool = False) -> dict:
    """Compute both panels; write ``studies/out/fig01_lco_validation.{json,png}`` (png under __main__)."""
    amps = [0.25, 0.75, 1.25] if quick else [round(0.1 * k, 10) for k in range(1, 17)]
    res = {"quick": quick}
    for key, (name, ov) in PANELS.items():
        res[key] = panel_curves(name, ov + (QUICK_MESH if quick else []), amps, harmonics=3)
    a, b = res["a_isotropic"], res["b_composite"]
    res["summary"] = [
        ("Fig1a iso 6x-mode ca=0.1 lambda_cr", a["lambda_cr"], None),
        ("  (paper: 16-mode ca=0.01 lambda_cr)", None, PAPER["lambda_cr_isotropic_16mode_ca001"]),
        ("Fig1a max |W_time-W_HB|/W_HB", a["max_rel_diff"], None),
        ("Fig1a lambda at W/h=1 (HB)", _at(a, 1.0), None),
        ("Fig1b composite sq ca=0.1 lambda_cr", b["lambda_cr"], None),
        ("Fig1b max |W_time-W_HB|/W_HB", b["max_rel_diff"], None),
        ("Fig1b lambda at W/h=1 (HB)", _at(b, 1.0), None),
    ]
    common.save_json(NAME, res)
    return res


def _at(panel: dict, amp: float) -> float:
    w, lam = np.asarray(panel["wmax_hb"]), np.asarray(panel["lambda_hb"])
    return float(np.interp(amp, w, lam)) if w.size and w.min() <= amp <= w.max() else np.nan


def plot(res: dict) -> None:
    """Two panels: HB curve (line) and time-integration points (markers)."""
    common.save_png(lco_validation(res), NAME, cases=tuple(name for name, _ in PANELS.values()))


if __name__ == "__main__":
    plot(common.cli_main(main))
