"""``flutter simulate CASE``: closed-loop simulation from the converged LCO, and ``--find-lambda-max``."""
from __future__ import annotations

import time

import click

from panelflutter_cli.cli import sanity
from panelflutter_cli.cli.fmt import flight_text, flow_json, flow_text, num, qty
from panelflutter_cli.cli.main import cli
from panelflutter_cli.cli.options import Run, case_options
from panelflutter_cli.cli.tables import Table
from panelflutter_cli.notices import warn_all
from panelflutter_cli.stages.base import load_or_run
from panelflutter_cli.stages.modal import MODAL


@cli.command("simulate")
@click.option("--find-lambda-max", is_flag=True,
              help="Run the lambda_max protocol (grid, initial-condition family, suppression map).")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="--find-lambda-max: loky worker processes for the runs of one lambda (results do not depend on it).")
@case_options
def simulate(run: Run, find_lambda_max: bool, jobs: int) -> None:
    """Nonlinear closed-loop simulation (keys control.*, simulation.*, sensors.*, piezo.*)."""
    if find_lambda_max:
        _lambda_max(run, time.perf_counter(), jobs)
    else:
        _simulation(run, time.perf_counter())


def _lambda_max(run: Run, t0: float, jobs: int) -> None:
    from panelflutter_cli.flight.flow import case_flow
    from panelflutter_cli.stages.families import case_family_report
    from panelflutter_cli.stages.lambda_max import LAMBDA_MAX, LINEAR_CAP_KEYS, require_protocol

    case = run.case
    require_protocol(case)
    warn_all(sanity.no_controller(case))
    modal = load_or_run(MODAL, case, run.cache_dir, run.no_cache, run.progress)[0]
    res, path, cached = load_or_run(LAMBDA_MAX, case, run.cache_dir, run.no_cache, run.progress, jobs=jobs,
                                    upstream=modal)
    fams = case_family_report(case, modal.model)
    out, at = res.to_dict(), res.at_lambda_max()
    warn_all(sanity.slow_decays(case, out["slow_decay"]))
    flow = case_flow(case)
    payload = {"artifact": None if path is None else str(path), "cached": cached,
               "controller": case.control.controller, "lambda": out["lambda_max"],
               "suppressed": bool(at.suppressed) if at else False,
               "wmax_over_h_before": at.wmax_before if at else None,
               "wmax_over_h_after": at.wmax_after if at else None, "peak_voltage": at.peak_voltage if at else None,
               **{k: out[k] for k in ("lambda_max", "lambda_suppressed_max", "lambda_cr", "bracket", "grid_bracket",
                                      "monotone_ok", "message", "protocol", *LINEAR_CAP_KEYS, "first_failure",
                                      "first_failure_outcome", "first_failure_class", "counts", "recheck", "suppression_map",
                                      "slow_decay", "persistent", "history")},
               **flow_json(flow, out["lambda_max"], "max"), **flow_json(flow, out["lambda_cr"], "cr"),
               "flight": flow.to_json(),
               "lambda_table": [dict(r, q_pa=flow.q(r["lambda"])) for r in res.lambda_table()],
               **fams.to_json(), "family": case.control.family,
               "wall_s": time.perf_counter() - t0}
    cols = (("lambda", "1"), ("lambda_over_lambda_cr", "1"), ("outcome", ""), ("open_loop", ""), ("wmax_before", "1"),
            ("wmax_after", "1"), ("peak_voltage", "V"), ("decay_rate", "1/s"), ("ics_run", ""), ("detail", ""))
    table = Table("lambda_max", cols, tuple(tuple(",".join(r[c]) if c == "ics_run" else r[c] for c, _ in cols)
                                            for r in payload["lambda_table"]))
    run.emit(payload, "\n".join(_map_table(res, case, flow) + fams.lines() + _pf_note(case)), [table])


def protocol_summary(p: dict) -> str:
    """The lambda_max protocol in one line (every rule is in the JSON ``protocol``)."""
    grid = f"grid step {num(p['grid_step'])}" if "grid_step" in p else "grid"
    return (f"protocol: control on at {qty(p['control_on_s'], 's')}, horizon {qty(p['duration_s'], 's')} "
            f"(re-check {qty(p['recheck_s'], 's')}); suppressed when {p['criterion']}; |V| <= "
            f"{qty(p['v_max_V'], 'V')}, {p['controller']} at {qty(p['sample_rate_hz'], 'Hz')}; {grid} (coarse every "
            f"{p.get('coarse_factor', '?')}); initial states phase0..phase3 of the open-loop LCO and small; "
            f"early exit {'on' if str(p.get('early_exit', '')).startswith('on') else 'off'} (every rule: --json, "
            f"key protocol)")


def _map_table(res, case, flow) -> list[str]:
    """The suppression map as a table and the headline numbers."""
    out, lcr = res.to_dict(), res.search.lambda_cr
    lines = [f"controller {case.control.controller}, yaw {case.aero.yaw_deg:g} deg; suppression map "
             f"(horizon {case.simulation.duration:g} s)",
             *([flight_text(flow)] if flow.flight is not None else []),
             *([f"control.family {case.control.family}: {out['protocol'].get('family')}"]
               if case.control.family != "all" else []),
             f"{'lambda':>9} {'/l_cr':>6} {'outcome':<19} {'open loop':<12} {'W/h before -> after':>21} "
             f"{'peak V':>7} {'decay 1/s':>9}  ICs run"]
    for p in sorted({h.lam: h for h in res.search.history}.values(), key=lambda h: h.lam):
        lines.append(f"{p.lam:9.1f} {p.lam / lcr:6.3f} {p.outcome:<19} {p.open_loop:<12} "
                     f"{p.wmax_before:9.4f} -> {p.wmax_after:9.2e} {p.peak_voltage:7.1f} {p.decay_rate:9.3g}  "
                     f"{','.join(r.ic for r in p.runs) or '-'}")
    counts = ", ".join(f"{k} {v}" for k, v in out["counts"].items() if v)
    rc = "; ".join(f"{r['lambda']:.1f}: {r['outcome']}" for r in out["recheck"]) or "none"
    slow = "; ".join(f"{d['lambda']:.1f} (rate {d['decay_rate']:.3g} 1/s, W/h reaches the criterion at "
                     f"t = {d['time_to_tol']:.3g} s)" for d in out["slow_decay"]) or "none"
    return lines + [f"lambda_cr  = {num(lcr)}", flow_text(flow, lcr, "cr"),
                    f"lambda_max = {num(out['lambda_max'])}  first failure {num(out['first_failure'])} "
                    f"({out['first_failure_outcome'] or '-'})",
                    *([f"  first failure: {res.first_failure_class.describe()}"] if res.first_failure_class else []),
                    flow_text(flow, out["lambda_max"], "max"),
                    f"lambda_suppressed_max = {num(out['lambda_suppressed_max'])}  monotone_ok {out['monotone_ok']}",
                    f"counts: {counts}", f"re-check ({case.simulation.recheck_duration:g} s): {rc}",
                    f"decaying slowly: {slow}", f"persistent: {_persistent_text(out['persistent'])}",
                    f"({out['message']})",
                    f"lambda_lin = {num(out['lambda_lin'])} (linear cap, grid step {num(out['lambda_lin_step'])}; "
                    f"{out['lambda_lin_cause']})", protocol_summary(out["protocol"])]


def _no_lcr(case, fl) -> str:
    """Why the text output gives no lambda_cr."""
    if case.aero.theory == "potential-flow":
        return "of potential flow: flutter lco (the case's piston-theory boundary does not apply)"
    return "none: " + fl.note


def _simulation(run: Run, t0: float) -> None:
    from panelflutter_cli.dynamics.linear import flutter_boundary
    from panelflutter_cli.flight.flow import case_flow
    from panelflutter_cli.control.config import require_closed_loop
    from panelflutter_cli.stages.control import SIMULATION
    from panelflutter_cli.stages.families import case_family_report

    case = run.case
    require_closed_loop(case, "simulate", lag_states=True)
    warn_all(sanity.no_controller(case))
    modal = load_or_run(MODAL, case, run.cache_dir, run.no_cache, run.progress)[0]
    fl = flutter_boundary(modal.model, case.aero.yaw_deg, case.aero.ca)
    if case.aero.theory != "potential-flow":   # (piston theory's boundary; flutter lco gives potential flow's)
        warn_all(sanity.below_flutter(case, fl, case.aero.lam))
    res, path, cached = load_or_run(SIMULATION, case, run.cache_dir, run.no_cache, run.progress, upstream=modal)
    fams = case_family_report(case, modal.model)
    summ = res.summary()
    warn_all(sanity.still_decaying(case, res.suppressed, res.decay_rate, res.wmax_over_h_before,
                                   res.wmax_over_h_after))
    flow = case_flow(case)
    lcr = fl.lambda_cr if fl.found and case.aero.theory != "potential-flow" else None
    payload = dict(summ, artifact=None if path is None else str(path), cached=cached, lambda_cr=lcr,
                   **flow_json(flow, case.aero.lam, "case"), flight=flow.to_json(), **fams.to_json(),
                   family=case.control.family, wall_s=time.perf_counter() - t0)
    if not cached:
        payload["sim_wall_s"] = res.sim_wall_s
    p = summ["protocol"]
    riccati = ("none (no controller)" if res.controller == "none" else
               f"relative residual LQR {num(p.get('lqr_residual'), 2)}, Kalman {num(p.get('kalman_residual'), 2)}")
    lines = [f"controller   {res.controller}",
             f"lambda       {num(case.aero.lam)}  (yaw {case.aero.yaw_deg:g} deg; lambda_cr "
             f"{num(lcr) if lcr is not None else _no_lcr(case, fl)})",
             *([flight_text(flow)] if flow.flight is not None else []),
             f"flow         {flow_text(flow, case.aero.lam, 'case')}",
             f"horizon      {qty(case.simulation.duration, 's')}, control on at {qty(case.simulation.control_on, 's')}"
             if res.controller != "none" else f"horizon      {qty(case.simulation.duration, 's')} (open loop)",
             f"W/h before   {num(summ['wmax_over_h_before'], 4)}", f"W/h after    {num(summ['wmax_over_h_after'], 4)}",
             f"suppressed   {summ['suppressed']} (W_max/h over the last 10 % of the horizon < "
             f"{num(case.simulation.wmax_tol)})", *_verdict_lines(summ),
             f"peak voltage {qty(summ['peak_voltage'], 'V', 4)}",
             f"decay rate   {qty(summ['decay_rate'], '1/s', 4)}",
             f"Riccati      {riccati}",
             f"artifact     {payload['artifact']} ({'cache hit' if cached else 'computed'}, {payload['wall_s']:.2f} s)"]
    if case.control.family != "all":
        lines.insert(2, f"family       {summ['protocol'].get('family')}")
    run.emit(payload, "\n".join(lines + fams.lines() + _pf_note(case)), [history_table(res)])


def _pf_note(case) -> list[str]:
    """Under the family table of a potential-flow case: whose numbers those are."""
    return (["(the families' lambda_cr and PBH margins above are piston theory's; the runs' aerodynamics "
             "are potential flow)"] if case.aero.theory == "potential-flow" else [])


def _persistent_text(rows: list) -> str:
    """The persistent runs of a suppression map, one clause each ("none" without)."""
    return "; ".join(f"{d['lambda']:.1f} {d['ic']} (W/h {d['wmax_after']:.3g} at {d['frequency_hz']:.4g} Hz, "
                     f"|V| {d['tail_voltage']:.3g} V" + (f", {d['family']}" if d["family"] else "") + ")"
                     for d in rows) or "none"


def _verdict_lines(summ: dict) -> list[str]:
    """The run's outcome with its extrapolated time to the criterion, and for a persistent run its W/h,
    frequency, tail voltage and family (a horizon too short to decide is the warning of
    :func:`panelflutter_cli.cli.sanity.still_decaying`)."""
    v = summ.get("verdict") or {}
    if not v:
        return []
    t_tol = v["time_to_tol"]
    lines = [f"outcome      {v['outcome']}" + (f"  (W/h would reach the criterion at t = {t_tol:.3g} s; "
                                               f"simulation.slow_decay_max_s {v.get('slow_decay_max_s', t_tol):g} s)"
                                               if t_tol == t_tol else "")]
    if v["outcome"] == "persistent":      # a horizon too short to decide is the still-decaying warning (sanity)
        lines.append(f"             W/h {v['wmax_after']:.4g} at {v['frequency_hz']:.4g} Hz, |V| {v['tail_voltage']:.4g} V "
                     f"over the last 10 %" + (f", family {v['family']}" if v.get("family") else ""))
    return lines


def history_table(res) -> Table:
    """``simulation``: t [s], W_max/h, estimation error [m/s] and one voltage column [V] per patch."""
    V = res.voltages.reshape(res.t.size, -1)
    names = list(res.patch_names) or [f"patch{j}" for j in range(V.shape[1])]
    return Table.of_columns("simulation", [("t", "s"), ("wmax_over_h", "1"), ("est_error", "m/s")]
                            + [(f"voltage {n}", "V") for n in names],
                            [res.t.tolist(), res.wmax_h.tolist(), res.est_error.tolist()] + [V[:, j].tolist()
                                                                                            for j in range(V.shape[1])])
