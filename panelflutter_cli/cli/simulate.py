"""``flutter simulate CASE``: closed-loop simulation from the converged LCO, and ``--find-lambda-max``."""
from __future__ import annotations

import time

import click

from panelflutter_cli.cli.main import cli
from panelflutter_cli.cli.options import Run, case_options
from panelflutter_cli.stages.base import load_or_run


@cli.command("simulate")
@click.option("--find-lambda-max", is_flag=True, help="Search the largest lambda at which the controller suppresses the LCO.")
@case_options
def simulate(run: Run, find_lambda_max: bool) -> None:
    """Nonlinear closed-loop simulation (keys control.*, simulation.*, sensors.*, piezo.*)."""
    (_lambda_max if find_lambda_max else _simulation)(run, time.perf_counter())


def _lambda_max(run: Run, t0: float) -> None:
    from panelflutter_cli.stages.lambda_max import LAMBDA_MAX, LINEAR_CAP_KEYS

    case = run.case
    res, path, cached = load_or_run(LAMBDA_MAX, case, run.cache_dir, run.no_cache, run.progress)
    out, at = res.to_dict(), res.at_lambda_max()
    payload = {"artifact": None if path is None else str(path), "cached": cached,
               "controller": case.control.controller, "lambda": out["lambda_max"],
               "suppressed": bool(at.suppressed) if at else False,
               "wmax_over_h_before": at.wmax_before if at else None,
               "wmax_over_h_after": at.wmax_after if at else None, "peak_voltage": at.peak_voltage if at else None,
               **{k: out[k] for k in ("lambda_max", "lambda_suppressed_max", "lambda_cr", "bracket", "grid_bracket",
                                      "monotone_ok", "message", "protocol", *LINEAR_CAP_KEYS)},
               "wall_s": time.perf_counter() - t0}
    lines = [f"controller {case.control.controller}, yaw {case.aero.yaw_deg:g} deg",
             f"{'lambda':>10} {'suppressed':>11} {'W/h before':>11} {'W/h after':>10} {'peak V':>8}"]
    for h in res.search.history:
        lines.append(f"{h.lam:10.1f} {str(bool(h.suppressed)):>11} {h.wmax_before:11.4f} "
                     f"{h.wmax_after:10.2e} {h.peak_voltage:8.1f}")
    lines += [f"lambda_cr  = {out['lambda_cr']:.1f}",
              f"highest suppressed lambda evaluated = {out['lambda_suppressed_max']:.1f}",
              f"lambda_max = {out['lambda_max']:.1f}  bracket {out['bracket']}"
              f"  ({out['message']})",
              f"x1.3 search-grid bracket {out['grid_bracket']} (robust to round-off; the bisection "
              f"endpoint inside it is not)",
              f"lambda_lin = {out['lambda_lin']:.1f} (linear cap, grid step {out['lambda_lin_step']:.1f}; "
              f"{out['lambda_lin_cause']})", f"protocol: {out['protocol']}"]
    run.emit(payload, "\n".join(lines))


def _simulation(run: Run, t0: float) -> None:
    from panelflutter_cli.stages.control import SIMULATION

    case = run.case
    res, path, cached = load_or_run(SIMULATION, case, run.cache_dir, run.no_cache, run.progress)
    summ = res.summary()
    payload = dict(summ, artifact=None if path is None else str(path), cached=cached,
                   wall_s=time.perf_counter() - t0)
    if not cached:
        payload["sim_wall_s"] = res.sim_wall_s
    lines = [f"controller   {res.controller}", f"lambda       {case.aero.lam:g}  (yaw {case.aero.yaw_deg:g} deg)",
             f"W/h before   {summ['wmax_over_h_before']:.4f}", f"W/h after    {summ['wmax_over_h_after']:.3e}",
             f"suppressed   {summ['suppressed']}", f"peak voltage {summ['peak_voltage']:.1f} V",
             f"Riccati      relative residual LQR {summ['protocol'].get('lqr_residual') or 0:.1e}, "
             f"Kalman {summ['protocol'].get('kalman_residual') or 0:.1e}",
             f"artifact     {payload['artifact']} ({'cache hit' if cached else 'computed'}, {payload['wall_s']:.2f} s)"]
    run.emit(payload, "\n".join(lines))
