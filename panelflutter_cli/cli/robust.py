"""``flutter robust CASE``: Monte Carlo of the closed loop per lambda (keys robust.*): P(suppressed) with its
confidence interval, percentiles of the residual W_max/h and the peak voltage, lambda_max at a confidence."""
from __future__ import annotations

import time

import click
import numpy as np

from panelflutter_cli.cli import sanity
from panelflutter_cli.cli.fmt import flight_text, flow_json, flow_text, num
from panelflutter_cli.cli.main import cli
from panelflutter_cli.cli.options import Run, case_options, png_parent, worker_options
from panelflutter_cli.cli.tables import Table
from panelflutter_cli.cli.sweep_yaw import check_scheduler_address
from panelflutter_cli.notices import warn_all
from panelflutter_cli.stages.base import load_or_run


def table(out: dict, flow=None) -> str:
    """Per lambda: P(suppressed) and its interval, median residual, median peak voltage (and q [Pa] at the
    case's Mach number with ``flow``)."""
    rows = [f"{out['controller']}, yaw {out['yaw_deg']:g} deg, {out['runs']} runs per lambda, gains {out['gains']}; "
            f"{out['interval']} interval at {out['confidence']:g}",
            f"{'lambda':>9} {'/l_cr':>6} {'P':>6} {'interval':>17} {'W/h after p50':>13} {'p95':>9} {'V p50':>7}"]
    for i, lam in enumerate(out["lambda"]):
        w, v = out["wmax_after_percentiles"][i], out["peak_voltage_percentiles"][i]
        rows.append(f"{lam:9.1f} {out['lambda_ratio'][i]:6.3f} {out['p_suppressed'][i]:6.3f} "
                    f"[{out['ci_low'][i]:6.3f}, {out['ci_high'][i]:6.3f}] {w[2]:13.3e} {w[4]:9.3e} {v[2]:7.1f}")
    rows += [f"initial states: {out['initial_state']}'s open-loop LCO; plant open loop decays (suppressed without a "
             f"run): {', '.join(map(str, out['plant_stable_open_loop']))} of {out['runs']} per lambda",
             f"lambda_cr  = {num(out['lambda_cr'])}",
             f"lambda_max (P >= {out['confidence']:g}) = {_lmax(out['lambda_max_p'], out)}; with the interval's lower "
             f"end: {_lmax(out['lambda_max_lcb'], out)} (needs >= {out['runs_needed_for_lcb']} runs without failure)",
             *([flow_text(flow, out["lambda_cr"], "cr"), flow_text(flow, out["lambda_max_p"], "max")]
               + ([flight_text(flow)] if flow.flight is not None else []) if flow is not None else []),
             f"{out['simulations']} simulations in {out['wall_s']:.1f} s ({out['simulations_per_s']:.2f} per s)"]
    return "\n".join(rows)


def _lmax(value, out: dict) -> str:
    """A lambda_max of the grid, or where it lies when no grid lambda qualifies."""
    if value is None or value != value:
        return f"below the lowest grid lambda {min(out['lambda']):.1f}"
    return f"{value:.1f}"


@cli.command("robust")
@worker_options
@case_options
def robust(run: Run, jobs: int, backend: str | None, scheduler: str | None, png: str | None) -> None:
    """Monte Carlo robustness: sensor/process noise, model mismatch, failed patches (keys robust.*)."""
    from panelflutter_cli.control.config import require_closed_loop
    from panelflutter_cli.stages.robust import ROBUST

    from panelflutter_cli.flight.flow import case_flow

    t0 = time.perf_counter()
    require_closed_loop(run.case, "robust")
    warn_all(sanity.no_controller(run.case) + sanity.no_uncertainty(run.case))
    backend = backend or run.case.sweep.backend
    if backend == "dask":
        check_scheduler_address(scheduler or run.case.sweep.scheduler)
    res, path, cached = load_or_run(ROBUST, run.case, run.cache_dir, run.no_cache, run.progress, jobs=jobs,
                                    backend=backend, scheduler=scheduler)
    flow = case_flow(run.case)
    out = dict(res.to_json(), artifact=None if path is None else str(path), cached=cached,
               total_wall_s=time.perf_counter() - t0)
    out.update(flow_json(flow, out["lambda_cr"], "cr"), **flow_json(flow, out["lambda_max_p"], "max"),
               q_max_lcb_pa=flow.q(out["lambda_max_lcb"]), q_pa=[flow.q(v) for v in out["lambda"]],
               flight=flow.to_json())
    if png:
        from panelflutter_cli.plots.common import save_figure
        from panelflutter_cli.plots.robust import robust_figure

        out["png"] = str(save_figure(robust_figure(out, run.case.name), png_parent(png)))
    run.emit(out, table(out, flow) + f"\nartifact {out['artifact']} ({'cache hit' if cached else 'computed'})",
             [csv_table(out)])


def csv_table(out: dict) -> Table:
    """``robust``: per lambda P(suppressed), its interval and the percentiles of W_max/h and peak voltage."""
    w, v = np.asarray(out["wmax_after_percentiles"], float), np.asarray(out["peak_voltage_percentiles"], float)
    cols = [("lambda", "1"), ("lambda_over_lambda_cr", "1"), ("p_suppressed", "1"), ("ci_low", "1"), ("ci_high", "1")]
    data = [out["lambda"], out["lambda_ratio"], out["p_suppressed"], out["ci_low"], out["ci_high"]]
    for k, pct in enumerate(out.get("percentiles", [5, 25, 50, 75, 95])):
        cols.append((f"wmax_after_over_h_p{pct:g}", "1"))
        data.append(w[:, k])
    for k, pct in enumerate(out.get("percentiles", [5, 25, 50, 75, 95])):
        cols.append((f"peak_voltage_p{pct:g}", "V"))
        data.append(v[:, k])
    return Table.of_columns("robust", cols, data)
