"""``flutter simulate CASE``: closed-loop simulation from the converged LCO, and ``--find-lambda-max``."""
from __future__ import annotations

import time

import click

from panelflutter_cli.cli.main import cli
from panelflutter_cli.cli.options import Run, case_options
from panelflutter_cli.stages.modal import load_or_build_modal


@cli.command("simulate")
@click.option("--find-lambda-max", is_flag=True, help="Search the largest lambda at which the controller suppresses the LCO.")
@case_options
def simulate(run: Run, find_lambda_max: bool) -> None:
    """Nonlinear closed-loop simulation (keys control.*, simulation.*, sensors.*, piezo.*)."""
    from panelflutter_cli.stages import control as cs

    t0 = time.perf_counter()
    case = run.case
    model, _, _ = load_or_build_modal(case, run.cache_dir, run.no_cache)
    ctl = case.control.controller
    if find_lambda_max:
        key = cs.sim_key(case, {"find_lambda_max": True})
        path = cs.cached_path(run.cache_dir, run.no_cache, "lambda_max", key)
        out = cs.load_summary(path, key, "lambda_max") if path else None
        cached = out is not None
        if out is None:
            out = cs.find_lambda_max(model, case, run.progress, cache_dir=None if run.no_cache else run.cache_dir)
            if path:
                cs.save_lambda_max(path, key, out)
        at = [h for h in out["history"] if h["lam"] == out["lambda_max"]]
        at = at[-1] if at else {}
        payload = {"artifact": None if path is None else str(path), "cached": cached, "controller": ctl,
                   "lambda": out["lambda_max"], "suppressed": bool(at.get("suppressed", False)),
                   "wmax_over_h_before": at.get("wmax_before"), "wmax_over_h_after": at.get("wmax_after"),
                   "peak_voltage": at.get("peak_voltage"),
                   "lambda_max": out["lambda_max"], "lambda_suppressed_max": out.get("lambda_suppressed_max"),
                   "lambda_cr": out["lambda_cr"], "bracket": out["bracket"], "grid_bracket": out.get("grid_bracket"),
                   "monotone_ok": out["monotone_ok"], "message": out["message"], "protocol": out["protocol"],
                   "wall_s": time.perf_counter() - t0}
        lines = [f"controller {ctl}, yaw {case.aero.yaw_deg:g} deg",
                 f"{'lambda':>10} {'suppressed':>11} {'W/h before':>11} {'W/h after':>10} {'peak V':>8}"]
        for h in out["history"]:
            lines.append(f"{h['lam']:10.1f} {str(bool(h['suppressed'])):>11} {h['wmax_before']:11.4f} "
                         f"{h['wmax_after']:10.2e} {h['peak_voltage']:8.1f}")
        lines += [f"lambda_cr  = {out['lambda_cr']:.1f}",
                  f"highest suppressed lambda evaluated = {out.get('lambda_suppressed_max', float('nan')):.1f}",
                  f"lambda_max = {out['lambda_max']:.1f}  bracket {out['bracket']}"
                  f"  ({out['message']})",
                  f"x1.3 search-grid bracket {out.get('grid_bracket')} (robust to round-off; the bisection "
                  f"endpoint inside it is not)", f"protocol: {out['protocol']}"]
        run.emit(payload, "\n".join(lines))
        return
    key = cs.sim_key(case)
    path = cs.cached_path(run.cache_dir, run.no_cache, "simulation", key)
    summ = cs.load_summary(path, key, "simulation") if path else None
    cached = summ is not None
    if summ is None:
        res = cs.run_simulation(model, case, progress=run.progress)
        if res.status not in ("ok",):
            from panelflutter_cli.errors import NumericalError
            raise NumericalError(f"stage simulate: {res.status} at t = {res.t_stop:.4f} s: {res.message}")
        summ = {"controller": ctl, "lambda": case.aero.lam, "suppressed": bool(res.suppressed),
                "wmax_over_h_before": res.wmax_before, "wmax_over_h_after": res.wmax_after,
                "peak_voltage": res.peak_voltage, "saturated_fraction": res.saturated_fraction,
                "decay_rate": res.decay_rate,
                "protocol": dict(cs.protocol_text(case), **{k: res.protocol.get(k) for k in
                                 ("lqr_residual", "kalman_residual", "Q_kind", "rk4_substeps", "re_mode")})}
        if path:
            cs.save_simulation(path, key, res, summ)
    payload = dict(summ, artifact=None if path is None else str(path), cached=cached,
                   wall_s=time.perf_counter() - t0)
    if not cached:
        payload["sim_wall_s"] = res.wall_s
    lines = [f"controller   {ctl}", f"lambda       {case.aero.lam:g}  (yaw {case.aero.yaw_deg:g} deg)",
             f"W/h before   {summ['wmax_over_h_before']:.4f}", f"W/h after    {summ['wmax_over_h_after']:.3e}",
             f"suppressed   {summ['suppressed']}", f"peak voltage {summ['peak_voltage']:.1f} V",
             f"Riccati      relative residual LQR {summ['protocol'].get('lqr_residual') or 0:.1e}, "
             f"Kalman {summ['protocol'].get('kalman_residual') or 0:.1e}",
             f"artifact     {payload['artifact']} ({'cache hit' if cached else 'computed'}, {payload['wall_s']:.2f} s)"]
    run.emit(payload, "\n".join(lines))
