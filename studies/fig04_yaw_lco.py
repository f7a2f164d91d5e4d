"""Fig. 4: LCO amplitude W_max/h vs lambda at several flow yaw angles.

(a) SS isotropic square (``isotropic_square.yaml``, 16 modes (1,1)..(4,4)) at yaw 0, 15, 30, 45 deg;
(b) SS [0/45/-45/90]s rectangular composite (``composite_rect.yaml``, lowest 16 modes) at yaw 0,
45, 90 deg; c_a = 0.01. Primary curve: harmonic balance with the case's harmonics (H = 3);
also the single-harmonic LUM/NTF curve (H = 1, the paper's method) and time-integration checks at
three lambdas per curve. Where the H = 3 branch stops converging (3:1 internal resonances of
the LCO third harmonic with a higher mode), its remaining points are nan and reported.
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
from panelflutter_cli.dynamics.lco_freq import lco_curve
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.plots.lco import yaw_lco

NAME = "fig04_yaw_lco"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
#: Paper, section IV.C.2: lambda_cr of the composite rectangle at yaw 0, 45, 90 deg.
PAPER_COMPOSITE_LCR = {0: 315.0, 45: 250.0, 90: 185.0}
#: Paper, section IV.C: lambda_cr of the isotropic panel (16 modes, yaw 0).
PAPER_ISO_LCR = 512.0
PANELS = {"a_isotropic": ("isotropic_square", (0, 15, 30, 45)), "b_composite": ("composite_rect", (0, 45, 90))}


class _Stop(Exception):
    pass


def traced(model, yaw, ca, amps, harmonics):
    """``lco_curve`` stopped at its first non-converged point (lco_curve itself would continue
    from the failed state, at up to 50 Newton iterations per sub-step); returns (points, flutter)."""
    got = []

    def keep(k, n, p):
        got.append(p)
        if not _valid(p):
            raise _Stop

    try:
        pts, fl = lco_curve(model, yaw, ca, amps, harmonics=harmonics, progress=keep)
    except _Stop:
        pts, fl = got, flutter_boundary(model, yaw, ca)
    return pts + [got[-1]] * (len(amps) - len(pts)), fl


def _valid(p) -> bool:
    """Converged, and the first harmonic carries most of the motion: the HB Newton can land on
    a period-tripled alias (fundamental w/3, first harmonic ~ 0) that satisfies its phase condition."""
    return p.converged and np.linalg.norm(p.X[1:3]) > 0.5 * np.linalg.norm(p.X)


def _branch(pts):
    """Arrays (lambda, W/h, f) with nan from the first invalid point on."""
    stop = next((i for i, p in enumerate(pts) if not _valid(p)), len(pts))
    lam = np.array([p.lam if i < stop else np.nan for i, p in enumerate(pts)])
    w = np.array([p.wmax_over_h if i < stop else np.nan for i, p in enumerate(pts)])
    f = np.array([p.frequency_hz if i < stop else np.nan for i, p in enumerate(pts)])
    return lam, w, f, stop


def curve(model, yaw: float, ca: float, amps, harmonics: int, n_time: int) -> dict:
    """One yaw angle: HB curves (H and 1) and time-domain W/h at ``n_time`` of the H=1 lambdas."""
    t0 = time.perf_counter()
    pts, fl = traced(model, yaw, ca, amps, harmonics)
    lam, w, f, stop = _branch(pts)
    t_hb = time.perf_counter() - t0
    pts1, _ = traced(model, yaw, ca, amps, 1)
    lam1, w1, f1, stop1 = _branch(pts1)
    idx = np.unique(np.linspace(0, stop1 - 1, n_time).round().astype(int)) if stop1 else np.array([], int)
    t0 = time.perf_counter()
    runs = [lco_time(model, float(lam1[i]), yaw, ca, t_max=1.5) for i in idx]
    t_time = time.perf_counter() - t0
    print(f"  yaw {yaw}: HB {t_hb:.1f} s (H={harmonics} converged to W/h {amps[stop - 1] if stop else 0}), "
          f"time {t_time:.1f} s {[r.status.time_status for r in runs]}", file=sys.stderr, flush=True)
    return {"yaw_deg": yaw, "lambda_cr": fl.lambda_cr, "flutter_frequency_hz": fl.frequency_hz,
            "flutter_modes": fl.mn, "amplitudes": np.asarray(amps, float),
            "harmonics": harmonics, "lambda": lam, "frequency_hz": f,
            "hb_converged_up_to": float(amps[stop - 1]) if stop else 0.0,
            "lambda_h1": lam1, "frequency_hz_h1": f1,
            "time_lambda": lam1[idx], "time_wmax": np.array([r.amplitude for r in runs]),
            "time_status": [r.status.time_status for r in runs], "time_t_final": np.array([r.t_final for r in runs]),
            "time_frequency_hz": np.array([r.frequency / (2 * np.pi) for r in runs]),
            "wall_s": {"hb": t_hb, "time": t_time}}


def main(quick: bool = False) -> dict:
    """Compute all curves; writes ``studies/out/fig04_yaw_lco.json``."""
    amps = [0.2, 0.5] if quick else [round(0.05 * k, 10) for k in range(1, 29)]
    res = {"quick": quick}
    summary = []
    for key, (name, yaws) in PANELS.items():
        ov = common.mesh_overrides(True) + ["modes.mn_max=[3,3]", "modes.count=9"] if quick else []
        if quick and name == "composite_rect":
            ov = common.mesh_overrides(True) + ["modes.count=8"]   # mode 9 of 6x6 is (1,4): unresolved
        c = common.case(name, ov)
        model = common.model_of(c)
        yl = yaws[::len(yaws) - 1] if quick else yaws
        res[key] = {"case": name, "n_modes": model.n,
                    "curves": {str(y): curve(model, y, c.aero.ca, amps, c.lco.harmonics, 2 if quick else 3)
                               for y in yl}}
        for y in yl:
            cv = res[key]["curves"][str(y)]
            paper = PAPER_COMPOSITE_LCR.get(y) if name == "composite_rect" else (PAPER_ISO_LCR if y == 0 else None)
            summary.append((f"Fig4{key[0]} {name} yaw {y}: lambda_cr", cv["lambda_cr"], paper))
            summary.append((f"Fig4{key[0]} yaw {y}: lambda(W/h=1) H={cv['harmonics']}", _at(cv, "lambda", 1.0), None))
            summary.append((f"Fig4{key[0]} yaw {y}: lambda(W/h=1) H=1", _at(cv, "lambda_h1", 1.0), None))
            summary.append((f"Fig4{key[0]} yaw {y}: H={cv['harmonics']} converged to W/h", cv["hb_converged_up_to"], None))
    res["summary"] = summary
    common.save_json(NAME, res)
    return res


def _at(cv: dict, key: str, amp: float) -> float:
    a, lam = np.asarray(cv["amplitudes"]), np.asarray(cv[key], float)
    ok = np.isfinite(lam)
    return float(np.interp(amp, a[ok], lam[ok])) if ok.any() and a[ok].min() <= amp <= a[ok].max() else np.nan


def plot(res: dict) -> None:
    """W/h vs lambda per yaw: H=3 solid, H=1 dashed, time integration markers."""
    common.save_png(yaw_lco(res), NAME, cases=tuple(name for name, _ in PANELS.values()))


if __name__ == "__main__":
    plot(common.cli_main(main))
