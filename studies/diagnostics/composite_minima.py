"""Diagnostic of the full model: what sets the Fig. 10 minima over yaw (the composite's opt45 and grouped
configurations at yaw 90 deg), and what ends it.

For each configuration of :data:`CASES` at the two lambdas of its full-run bracket (lambda_max and the
first failure, read from ``studies/out/fig10_lambda_max_composite.json``, which ``make reproduce``
writes), every initial condition of the protocol's family (``phase0`` .. ``phase3``, ``small``;
:meth:`panelflutter_cli.dynamics.open_loop.OpenLoopLCO.family`) is run through the closed loop, all of
them (the protocol stops at the first failing one), under three loops:

* ``protocol``: the protocol's (LQR/EKF, the case's voltage limit ``piezo.v_max``, 1 s horizon,
  "decaying slowly" confirmed over the re-check horizon: :func:`panelflutter_cli.control.family.run_start`);
* ``no voltage limit``: the same with ``v_max`` = inf;
* ``full-state LQR``: the LQR gains on the true state (no estimator), with the voltage limit.

Per run: outcome, W_max/h after, peak |V| and its fraction of the limit, the tail frequency, and the
fraction of the family that ends on a persistent state. Run: ``python studies/diagnostics/composite_minima.py [--out-dir=DIR]``
(about 2 min on 2 cores with the modal models and placements cached by ``make reproduce``; it
computes them otherwise). Writes ``studies/out/composite_minima.json`` and prints a table.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from studies import common  # noqa: E402
from studies.fig10_lambda_max_composite import NAME as FIG10, overrides  # noqa: E402

#: (configuration, yaw [deg]) of the Fig. 10 minima
CASES = (("opt45", 90.0), ("grouped", 90.0))
#: the loops compared: name -> (case overrides, ClosedLoopConfig changes)
LOOPS = {"protocol": ([], {}), "no voltage limit": ([], {"v_max": math.inf}),
         "full-state LQR": (["control.controller=lqr"], {})}
NAME = "composite_minima"


def _brackets() -> dict:
    """(configuration, yaw) -> [lambda_max, first failure] of the full Fig. 10 run."""
    path = common.out_dir() / f"{FIG10}.json"
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        raise SystemExit(f"{path} is missing: run `make reproduce` (the full Fig. 10) first") from None
    if d.get("quick"):
        raise SystemExit(f"{path} is a quick run: run `make reproduce` (the full Fig. 10) first")
    yaws = d["yaw_deg"]
    return {(c, y): d["lambda_max_grid_bracket"][c][yaws.index(y)] for c, y in CASES}


def run_family(case, lam: float, cfg_changes: dict) -> list[dict]:
    """Every initial condition of the family at ``lam`` through the closed loop of ``case``."""
    from panelflutter_cli.control.config import Flight
    from panelflutter_cli.control.design import controller_design
    from panelflutter_cli.control.family import run_start
    from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
    from panelflutter_cli.stages.lambda_max import protocol_config

    model = common.model_of(case)
    config = protocol_config(model, case).replace(**cfg_changes)
    flight = Flight(float(lam), case.aero.yaw_deg, case.aero.ca)
    start = OpenLoopLCO(model, case.aero.yaw_deg, case.aero.ca).family(lam)
    design = controller_design(model, flight, config)
    rows = []
    for ic, x0 in start.states:
        r = run_start(model, flight, config, ic, x0, design)
        rows.append({"ic": ic, "outcome": str(r.outcome), "wmax_before": r.wmax_before, "wmax_after": r.wmax_after,
                     "peak_voltage": r.peak_voltage,
                     "peak_over_v_max": r.peak_voltage / config.v_max if math.isfinite(config.v_max) else None,
                     "tail_voltage": r.tail_voltage, "frequency_hz": r.frequency_hz, "decay_rate": r.decay_rate,
                     "open_loop": str(start.open_loop)})
    return rows


def main() -> dict:
    from panelflutter_cli.placement import optimal_configurations, placement_case
    from panelflutter_cli.stages.sweep_plan import point_case
    from studies.fig10_lambda_max_composite import YAWS

    t0 = time.perf_counter()
    brackets = _brackets()
    base = common.case("composite_rect_patches", overrides(False))
    confs = optimal_configurations(base, YAWS, model=common.model_of(placement_case(base)))
    out = {"cases": []}
    for conf, yaw in CASES:
        c = confs[conf]
        patches = [dict(p) for p in (c["patches"] if isinstance(c, dict) else c)]
        for loop, (ov, changes) in LOOPS.items():
            case = point_case(common.case("composite_rect_patches", overrides(False) + ov), yaw, patches)
            for lam in brackets[conf, yaw]:
                rows = run_family(case, lam, changes)
                frac = sum(r["outcome"] == "persistent" for r in rows) / len(rows)
                out["cases"].append({"configuration": conf, "yaw_deg": yaw, "loop": loop, "lambda": lam,
                                     "runs": rows, "persistent_fraction": frac})
                print(f"{conf} yaw {yaw:g} {loop:<17} lambda {lam:7.1f}: "
                      + ", ".join(f"{r['ic']} {r['outcome']} (W/h {r['wmax_after']:.3g}, {r['peak_voltage']:.0f} V)"
                                  for r in rows), flush=True)
    out["wall_s"] = time.perf_counter() - t0
    common.save_json(NAME, out)
    return out


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1].startswith("--out-dir="):   # the folder of the full run (default studies/out)
        common.OUT = Path(sys.argv[1].split("=", 1)[1]).resolve()
    main()
