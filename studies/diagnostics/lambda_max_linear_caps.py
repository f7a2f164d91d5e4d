"""Linear cap lambda_lin of every Fig. 8 / Fig. 10 (configuration, yaw) against its protocol lambda_max (reads
the study JSON of the last full run). Usage: python studies/diagnostics/lambda_max_linear_caps.py fig08|fig10"""
import json, sys
from pathlib import Path
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / 'studies')); sys.path.insert(0, str(ROOT))
import numpy as np
import common
from panelflutter_cli.placement import optimal_configurations, placement_case
from panelflutter_cli.stages.sweep_plan import with_configurations, point_case, configurations
from panelflutter_cli.stages.control import sim_kwargs
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.control.stabilizability import linear_cap
import fig08_lambda_max_isotropic as f8
which = sys.argv[1]
mod = f8 if which == "fig08" else __import__("fig10_lambda_max_composite")
base = common.case(f8.CASE if which == "fig08" else "composite_rect_patches", mod.overrides(False))
yaws = mod.YAWS
confs = optimal_configurations(base, yaws, model=common.model_of(placement_case(base)))
case = with_configurations(base, confs, yaws)
out = json.load(open(ROOT / 'studies' / 'out' / f'{mod.NAME}.json'))
rows = []
for name, patches in configurations(case).items():
    for k, yaw in enumerate(yaws):
        cp = point_case(case, yaw, patches)
        m = common.model_of(cp)
        fl = flutter_boundary(m, yaw, cp.aero.ca)
        kw = sim_kwargs(m, cp)
        cap = linear_cap(m, fl.lambda_cr, yaw, cp.aero.ca, cp.control.controller, kw["actuators"], kw["sensors"],
                         kw["r"], kw["re_scale"], kw["design_lam"], cp.control.reduced_order)
        lm = out["lambda_max"][name][k]
        rows.append((name, yaw, lm, cap.lambda_lin, cap.cause[:160]))
        print(f"{name:8s} {yaw:5.0f} lambda_max {lm:8.1f} lambda_lin {cap.lambda_lin:8.1f} ratio {lm/cap.lambda_lin:5.2f}  {cap.cause[:150]}", flush=True)
json.dump(rows, open(ROOT / 'studies' / 'out' / f'{which}_linear_caps.json', 'w'))
