"""Cost of one LCO branch: pseudo-arclength continuation against the amplitude continuation of lco_freq.

Model: the isotropic square of ``configs/isotropic_square.yaml`` (16 modes), yaw 0. Amplitude continuation: ``lco_curve`` with H = 3 over W_max/h = 0.05..1.0 (20
targets; its internal sub-steps are not counted as points). Pseudo-arclength: ``branch_from_hopf``
with H = 3 fixed (``h_max = 3``) and with adaptive H (energy share 1e-4, ``h_max = 9``), up to the
same W_max/h; then Hill's multipliers of every point. Reported: points per second of each and the
wall time of the whole branch up to W_max/h = 1 (the points are spaced differently).
Run: ``python bench/bench_continuation.py``.
"""
from __future__ import annotations

import time

import numpy as np

from panelflutter_cli.case import load_case
from panelflutter_cli.dynamics.bifurcation import analyse
from panelflutter_cli.dynamics.continuation import Settings, branch_from_hopf
from panelflutter_cli.dynamics.lco_freq import lco_curve
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.panel_hb import PanelOscillator
from panelflutter_cli.rom.build import build_modal_model
from panelflutter_cli.stages.base import stage_blas

from common import CONFIGS


def main() -> dict:
    case = load_case(CONFIGS / "isotropic_square.yaml")
    model = build_modal_model(case)[0]
    ca = case.aero.ca
    amps = [round(0.05 * k, 10) for k in range(1, 21)]
    lco_curve(model, 0.0, ca, amps[:2], harmonics=3)            # warm-up
    t0 = time.perf_counter()
    pts, _ = lco_curve(model, 0.0, ca, amps, harmonics=3)
    t_amp = time.perf_counter() - t0
    n_amp = sum(p.converged for p in pts)
    fl = flutter_boundary(model, 0.0, ca)
    osc = PanelOscillator.of(model, 0.0, ca, fl.lambda_cr)
    out = {"amplitude continuation H=3": (n_amp, t_amp)}
    for label, s in (("arclength H=3", Settings(harmonics=3, h_max=3, amp_max=1.0)),
                     ("arclength adaptive H", Settings(harmonics=3, h_max=9, amp_max=1.0))):
        t0 = time.perf_counter()
        res = branch_from_hopf(osc, fl.lambda_cr, 2 * np.pi * fl.frequency_hz, fl.eigvec, s)
        t_c = time.perf_counter() - t0
        t0 = time.perf_counter()
        analyse(osc, res)
        t_h = time.perf_counter() - t0
        out[label] = (len(res.points), t_c)
        out[label + " + Hill"] = (len(res.points), t_c + t_h)
    for k, (n, t) in out.items():
        print(f"{k:<34} {n:4d} points {t:7.2f} s  {n / t:7.1f} points/s  (branch to W/h = 1 in {t:.2f} s)")
    return out


if __name__ == "__main__":
    with stage_blas():          # one BLAS thread, as every stage (two threads on two shared cores: 30x slower)
        main()
