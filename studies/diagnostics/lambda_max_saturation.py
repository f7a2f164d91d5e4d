"""At the first failure of three Fig. 8 points: the protocol's verdict with the 152 V limit and without it;
with ``lqr`` as argument, the LQR on the true state instead of the case's LQR/EKF (the estimator is the
cause where the true-state loop suppresses). Usage: python studies/diagnostics/lambda_max_saturation.py [lqr]"""
import sys
from pathlib import Path
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / 'studies')); sys.path.insert(0, str(ROOT))
import common
from panelflutter_cli.placement import optimal_configurations, placement_case
from panelflutter_cli.stages.sweep_plan import with_configurations, point_case, configurations
from panelflutter_cli.stages.control import sim_kwargs, OpenLoopLCO
from panelflutter_cli.stages.lambda_max import evaluate
import fig08_lambda_max_isotropic as f8
base = common.case(f8.CASE, f8.overrides(False))
confs = optimal_configurations(base, f8.YAWS, model=common.model_of(placement_case(base)))
case = with_configurations(base, confs, f8.YAWS)
for name, yaw, lam in (("opt0", 90.0, 587.8), ("opt45", 0.0, 936.2), ("opt0", 45.0, 1145.0)):
    for vmax in (None, 1e6):
        cp = point_case(case, yaw, configurations(case)[name])
        if vmax:
            cp = cp.model_copy(update={"piezo": cp.piezo.model_copy(update={"v_max": vmax})})
        if sys.argv[1:] == ["lqr"]:
            cp = cp.model_copy(update={"control": cp.control.model_copy(update={"controller": "lqr"})})
        m = common.model_of(cp)
        kw = sim_kwargs(m, cp)
        ol = OpenLoopLCO(m, yaw, cp.aero.ca)
        p = evaluate(m, cp, lam, ol, kw, cp.simulation.duration)
        print(f"{cp.control.controller}: {name} yaw {yaw:g} lambda {lam}: v_max {kw['v_max']:g} V -> {p.outcome}, W/h after {p.wmax_after:.3g}, peak {p.peak_voltage:.0f} V", flush=True)
