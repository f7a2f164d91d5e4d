"""Diagnostic of the full model: what sets the lambda_max points of Figs. 8 and 10 that the paper
reports, and what ends them.

Points (read from the full run's ``studies/out/<figure>.json``, which ``make reproduce`` writes):

* ``--figure=10`` (default): the composite's minima over yaw of ``opt45`` and ``grouped`` (the paper's
  750 / 900), written to ``studies/out/composite_minima.json``;
* ``--figure=8``: the paper's isotropic points, ``opt0`` and ``opt45`` at 0, 45 and 90 deg (3.41 / 3.03 /
  1.56 and 3.0 / 3.71 / 3.0 lambda_cr) and ``grouped`` at its minimum over yaw (>= 3.52), written to
  ``studies/out/isotropic_points.json``.

At each point, at the two lambdas of its full-run bracket (lambda_max and the first failure), every
initial condition of the protocol's family (``phase0`` .. ``phase3``, ``small``;
:meth:`panelflutter_cli.dynamics.open_loop.OpenLoopLCO.family`) is run through the closed loop, all of
them (the protocol stops at the first failing one), under three loops:

* ``protocol``: the protocol's (LQR/EKF, the case's voltage limit ``piezo.v_max``, 1 s horizon,
  "decaying slowly" confirmed over the re-check horizon: :func:`panelflutter_cli.control.family.run_start`);
* ``no voltage limit``: the same with ``v_max`` = inf;
* ``full-state LQR``: the LQR gains on the true state (no estimator), with the voltage limit.

Per point: its symmetry families at its yaw (:func:`panelflutter_cli.stages.families.case_family_report`:
where there is none, the family-restricted reading ``control.family`` does not exist there and the
strict lambda_max is the only one). Per run: outcome, W_max/h after, peak |V| and its fraction of the
limit, the tail frequency, the family a persistent response lies in, and per point and loop the fraction
of the initial-condition family that ends on a persistent state.

Run: ``python studies/diagnostics/lambda_max_causes.py [--figure=8|10] [--out-dir=DIR]`` (Fig. 10 about
2 min, Fig. 8 about 10 min on 2 cores with the modal models and placements cached by ``make reproduce``;
it computes them otherwise). Prints a table.
"""
from __future__ import annotations

import importlib
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from studies import common  # noqa: E402

#: the loops compared: name -> (case overrides, ClosedLoopConfig changes)
LOOPS = {"protocol": ([], {}), "no voltage limit": ([], {"v_max": math.inf}),
         "full-state LQR": (["control.controller=lqr"], {})}


@dataclass(frozen=True)
class Figure:
    """A lambda_max figure whose paper points are diagnosed.

    Attributes
    ----------
    study : str
        Its study module (``NAME``, ``YAWS``, ``overrides``, ``CASE`` or ``case_name``).
    case_name : str
        The case of the sweep.
    out : str
        The diagnostic's JSON name.
    fixed : tuple of (str, float, float)
        (configuration, yaw [deg], paper value) points.
    minima : tuple of (str, float)
        (configuration, paper value): the point is the configuration's minimum over yaw.
    ratio : bool
        The paper reports lambda / lambda_cr (the JSON's ``lambda_cr``) rather than lambda.
    """

    study: str
    case_name: str
    out: str
    fixed: tuple = ()
    minima: tuple = ()
    ratio: bool = False


FIGURES = {
    8: Figure("studies.fig08_lambda_max_isotropic", "isotropic_le_te_patches", "isotropic_points",
              fixed=(("opt0", 0.0, 3.41), ("opt0", 45.0, 3.03), ("opt0", 90.0, 1.56),
                     ("opt45", 0.0, 3.0), ("opt45", 45.0, 3.71), ("opt45", 90.0, 3.0)),
              minima=(("grouped", 3.52),), ratio=True),
    10: Figure("studies.fig10_lambda_max_composite", "composite_rect_patches", "composite_minima",
               minima=(("opt45", 750.0), ("grouped", 900.0))),
}


def _record(study) -> dict:
    path = common.out_dir() / f"{study.NAME}.json"
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        raise SystemExit(f"{path} is missing: run `make reproduce` (the full figure) first") from None
    if d.get("quick"):
        raise SystemExit(f"{path} is a quick run: run `make reproduce` (the full figure) first")
    return d


def points(fig: Figure, rec: dict) -> list[tuple[str, float, float]]:
    """(configuration, yaw, paper value) of the figure's diagnosed points; a minimum over yaw is taken
    on the lambda_max of the full run (the first yaw of a tie)."""
    out = list(fig.fixed)
    yaws = rec["yaw_deg"]
    for conf, paper in fig.minima:
        lm = [b[0] for b in rec["lambda_max_grid_bracket"][conf]]
        out.append((conf, float(yaws[min(range(len(yaws)), key=lambda k: (lm[k], k))]), paper))
    return out


def run_family(case, lam: float, cfg_changes: dict, families) -> list[dict]:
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
        r = run_start(model, flight, config, ic, x0, design, families=families)
        rows.append({"ic": ic, "outcome": str(r.outcome), "wmax_before": r.wmax_before, "wmax_after": r.wmax_after,
                     "peak_voltage": r.peak_voltage,
                     "peak_over_v_max": r.peak_voltage / config.v_max if math.isfinite(config.v_max) else None,
                     "tail_voltage": r.tail_voltage, "frequency_hz": r.frequency_hz, "decay_rate": r.decay_rate,
                     "family": r.family, "open_loop": str(start.open_loop)})
    return rows


def main(figure: int = 10) -> dict:
    from panelflutter_cli.placement import optimal_configurations, placement_case
    from panelflutter_cli.stages.families import case_family_report
    from panelflutter_cli.stages.sweep_plan import point_case

    t0 = time.perf_counter()
    fig = FIGURES[figure]
    study = importlib.import_module(fig.study)
    rec = _record(study)
    scale = float(rec["lambda_cr"]) if fig.ratio else 1.0
    base = common.case(fig.case_name, study.overrides(False))
    confs = optimal_configurations(base, study.YAWS, model=common.model_of(placement_case(base)))
    out = {"figure": figure, "scale": scale, "scale_note": "lambda_cr of the figure's ratio" if fig.ratio else "1",
           "points": [], "cases": []}
    for conf, yaw, paper in points(fig, rec):
        c = confs[conf]
        patches = [dict(p) for p in (c["patches"] if isinstance(c, dict) else c)]
        bracket = rec["lambda_max_grid_bracket"][conf][rec["yaw_deg"].index(yaw)]
        pcase = point_case(base, yaw, patches)
        rep = case_family_report(pcase, common.model_of(pcase))
        fams = rep.to_json()
        out["points"].append({"configuration": conf, "yaw_deg": yaw, "paper": paper, "bracket": bracket,
                              "bracket_scaled": [b / scale for b in bracket], "families": fams["families"],
                              "mirrors": [m.short() for m in rep.mirrors]})
        for loop, (ov, changes) in LOOPS.items():
            case = point_case(common.case(fig.case_name, study.overrides(False) + ov), yaw, patches)
            for lam in bracket:
                rows = run_family(case, lam, changes, rep)
                frac = sum(r["outcome"] == "persistent" for r in rows) / len(rows)
                out["cases"].append({"configuration": conf, "yaw_deg": yaw, "loop": loop, "lambda": lam,
                                     "runs": rows, "persistent_fraction": frac})
                print(f"{conf} yaw {yaw:g} {loop:<17} lambda {lam:7.1f}: "
                      + ", ".join(f"{r['ic']} {r['outcome']} (W/h {r['wmax_after']:.3g}, {r['peak_voltage']:.0f} V)"
                                  for r in rows), flush=True)
    out["wall_s"] = time.perf_counter() - t0
    common.save_json(fig.out, out)
    print(markdown(out))
    return out


def _loop_cell(runs: list[dict]) -> str:
    counts: dict = {}
    for r in runs:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    peak = max(r["peak_voltage"] for r in runs)
    volts = f"{peak:.0f} V" if peak < 1e4 else f"{peak:.1e} V"   # a diverged run's voltage
    return ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) + f" ({volts})"


def markdown(out: dict) -> str:
    """Per point: paper, bracket, families, and per loop the outcomes of the family at lambda_max and at
    the first failure (peak voltage over the five starts)."""
    lines = ["| configuration | yaw | paper | [lambda_max, first failure] | families | loop | at lambda_max | "
             "at the first failure |", "|---|---|---|---|---|---|---|---|"]
    for p in out["points"]:
        fam = ", ".join(f["name"] for f in p["families"]) or "none"
        for loop in LOOPS:
            cells = [next(c for c in out["cases"] if c["configuration"] == p["configuration"]
                          and c["yaw_deg"] == p["yaw_deg"] and c["loop"] == loop and c["lambda"] == lam)
                     for lam in p["bracket"]]
            br = ", ".join(f"{b:.3g}" if out["scale"] != 1.0 else f"{b:.1f}" for b in p["bracket_scaled"])
            lines.append(f"| {p['configuration']} | {p['yaw_deg']:g} | {p['paper']:g} | [{br}] | {fam} | {loop} | "
                         f"{_loop_cell(cells[0]['runs'])} | {_loop_cell(cells[1]['runs'])} |")
    return "\n".join(lines)


if __name__ == "__main__":
    figure = 10
    for arg in sys.argv[1:]:
        if arg.startswith("--out-dir="):   # the folder of the full run (default studies/out)
            common.OUT = Path(arg.split("=", 1)[1]).resolve()
        elif arg.startswith("--figure="):
            figure = int(arg.split("=", 1)[1])
            if figure not in FIGURES:
                raise SystemExit(f"--figure: {figure} is not one of {sorted(FIGURES)}")
        else:
            raise SystemExit(f"unknown argument {arg!r} (allowed: --figure=8|10, --out-dir=DIR)")
    main(figure)
