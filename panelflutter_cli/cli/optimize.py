"""``flutter optimize CASE``: patch layouts searched on cheap proxies and verified by the lambda_max protocol (keys optimize.*)."""
from __future__ import annotations

import click

from panelflutter_cli.cli.main import cli
from panelflutter_cli.cli.options import Run, case_options, png_parent, worker_options
from panelflutter_cli.cli.sweep_yaw import check_scheduler_address
from panelflutter_cli.cli.tables import Table


def _cells(patches) -> str:
    return " | ".join(",".join(map(str, p)) for p in patches)


def table(out: dict) -> str:
    """The verified layouts (front marked), the best, counts, rank correlation and wall time."""
    s = out["summary"]
    c = s["counts"]
    front = {r["index"] for r in out["front"]}
    yaws = ", ".join(f"{y:g}" for y in out["yaw_deg"])
    rows = [f"{s['optimiser']} (pymoo {s['optimiser_version']}), seed {s['settings']['seed']}: "
            f"{s['settings']['population']} x {s['settings']['generations'] + 1} generations, "
            f"{c['genomes']} genomes, {c['layouts']} layouts ({c['infeasible']} infeasible genomes)",
            f"objective: min over yaw {yaws} deg of lambda_max / lambda_cr_host "
            f"(lambda_cr_host {', '.join(f'{v:.1f}' for v in out['lambda_cr_host'])})",
            f"{'#':>4} {'role':<22} {'cells':>5} {'mass g':>7} {'proxy':>6} {'status':<9} {'objective':>9}  front  patches"]
    for r in out["verified"]:
        obj = "-" if r["objective"] is None else f"{r['objective']:.3f}"
        rows.append(f"{r['index']:4d} {r['role']:<22} {r['cells']:5d} {r['added_mass_g']:7.1f} {r['proxy']:6.3f} "
                    f"{r['status']:<9} {obj:>9}  {'*' if r['index'] in front else ' ':^5}  {_cells(r['patches'])}")
    sp = s["spearman"]["proxy"]
    rho = "n/a" if sp["rho"] is None else f"{sp['rho']:.3f} (p {sp['p_value']:.2g})"
    w = s["wall_s"]
    rows += [f"Spearman rank correlation proxy vs verified objective: {rho} on {sp['n']} layouts",
             f"proxies: {c['proxies_computed']} computed, {c['proxies_read']} read; lambda_max searches: "
             f"{c['protocol_computed']} computed, {c['protocol_read']} read; {c['verified']} verified, "
             f"{c['pruned']} pruned",
             f"wall {w['total']:.1f} s (search {w['search']:.1f} s, verification {w['verify']:.1f} s, "
             f"{w['jobs']} job(s), {w['backend']})"]
    if out["best"] is not None:
        b = out["best"]
        rows.append(f"best: layout {b['index']} objective {b['objective']:.3f}, {b['cells']} cells, "
                    f"{b['added_mass_g']:.1f} g: {_cells(b['patches'])}")
    return "\n".join(rows)


def csv_tables(out: dict) -> list[Table]:
    """``optimize_layouts``: one row per verified (or pruned) layout; ``optimize_front``: the front."""
    cols = (("index", "1"), ("role", "1"), ("cells", "1"), ("added_mass", "g"), ("proxy", "1"), ("status", "1"),
            ("objective", "1"), ("patches", "1"))

    def rows(rs):
        return tuple((r["index"], r["role"], r["cells"], r["added_mass_g"], r["proxy"], r["status"], r["objective"],
                      _cells(r["patches"])) for r in rs)

    return [Table("optimize_layouts", cols, rows(out["verified"])), Table("optimize_front", cols, rows(out["front"]))]


@cli.command("optimize")
@worker_options
@case_options
def optimize(run: Run, jobs: int, backend: str | None, scheduler: str | None, png=None) -> None:
    """Patch-layout search (keys optimize.*): proxies first, the lambda_max protocol on the best; resumable."""
    from panelflutter_cli.stages.optimize import run_optimization

    backend = backend or run.case.sweep.backend
    if backend == "dask":
        check_scheduler_address(scheduler or run.case.sweep.scheduler)
    res, path, cached, wall = run_optimization(run.case, run.cache_dir, run.no_cache, jobs=jobs, backend=backend,
                                               scheduler=scheduler, progress=run.progress)
    out = dict(res.to_json(), artifact=None if path is None else str(path), cached=cached, run_wall_s=wall)
    if png is not None:
        from panelflutter_cli.plots.common import save_figure
        from panelflutter_cli.plots.optimize import optimization_figure

        out["png"] = str(save_figure(optimization_figure(res, case=run.case.name), png_parent(png)))
    text = table(out) + f"\nartifact {out['artifact']} ({'cache hit' if cached else 'computed'})"
    if png is not None:
        text += f"\nfigure {out['png']}"
    run.emit(out, text, csv_tables(out))
