"""Symmetry families of the paper's control configurations and the mesh diagonal pattern (docs/symmetry.md).

Computes, without closed-loop runs (the lambda_max numbers of docs/symmetry.md come from
``flutter simulate --find-lambda-max``, commands there):

* ``families``: for ``isotropic_le_te_patches``, ``isotropic_grouped_patches`` and ``composite_rect_patches``
  at yaw 0, 45 and 90 deg, each mirror's verdict and each family's modes, own lambda_cr and PBH margins
  (:func:`panelflutter_cli.stages.families.case_family_report`);
* ``patterns``: the LE/TE case at yaw 0 on each ``mesh.pattern``: lambda_cr, the families, the y mirror's
  FE residuals, and the coupling of the y mirror's near-families (``||off-family blocks|| / ||blocks||`` of
  A(yaw), G, K, M in M-orthonormal family coordinates, the actuators' force share on the near-antisymmetric
  family, each near-family's own lambda_cr and PBH margins with its coupling ignored).

``python studies/symmetry_families.py`` prints the Markdown tables and writes ``studies/out/symmetry_families.json``
(``--quick``: 6 x 6 meshes).
"""
from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from panelflutter_cli.control.families import family_report
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.fe.mesh import PATTERNS
from panelflutter_cli.fe.symmetry import mirror_fe, node_image
from panelflutter_cli.rom.build import case_fe
from panelflutter_cli.rom.symmetry import linear_coupling, modal_representation, mode_impurity, near_families
from panelflutter_cli.stages.families import case_family_report, io_sets
from studies import common

CONFIGURATIONS = ("isotropic_le_te_patches", "isotropic_grouped_patches", "composite_rect_patches")
YAWS = (0.0, 45.0, 90.0)


def _quick(quick: bool) -> list[str]:
    return ["mesh.nx=6", "mesh.ny=6", "modes.count=9", "modes.mn_max=[3,3]",
            "piezo.patches=[{name: LE, cells: [6, 12, 18, 24]}, {name: TE, cells: [11, 17, 23, 29]}]"] if quick else []


def families_table(quick: bool = False) -> list[dict]:
    rows = []
    for name in CONFIGURATIONS:
        if quick and name != "isotropic_le_te_patches":
            continue
        case = common.case(name, _quick(quick))
        model = common.model_of(case)
        fe = case_fe(case)
        for yaw in YAWS:
            rep = case_family_report(case, model, yaw, fe=fe)
            rows.append({"case": name, "yaw_deg": yaw, "lambda_cr": flutter_boundary(model, yaw, case.aero.ca).lambda_cr,
                         **rep.to_json(), "mirrors": [m.short() for m in rep.mirrors]})
    return rows


def patterns_table(quick: bool = False) -> list[dict]:
    rows = []
    for pattern in PATTERNS:
        case = common.case("isotropic_le_te_patches", _quick(quick) + [f"mesh.pattern={pattern}"])
        model = common.model_of(case)
        fe = case_fe(case)
        rep = case_family_report(case, model, 0.0, fe=fe)
        fy = dict(mirror_fe(fe, "y", 0.0).residuals)
        near = near_families(model, "y")
        _, act, sensors = io_sets(model, case)
        nrep = family_report(model, list(rep.mirrors), 0.0, case.aero.ca, act, sensors, bases=near)
        rows.append({"pattern": pattern, "lambda_cr": flutter_boundary(model, 0.0, case.aero.ca).lambda_cr,
                     "families": [f["name"] for f in rep.to_json()["families"]],
                     "y_residual_M": fy["M"], "y_residual_K": fy["K_bending"], "y_residual_A": fy["A(yaw)"],
                     "coupling": linear_coupling(model, near, 0.0),
                     "closure_y": modal_representation(model, node_image(model.nodes, model.a, model.b, "y"))[1],
                     "impurity": {f"({m},{n})" if m else f"#{k}": float(v) for k, ((m, n), v) in
                                  enumerate(zip(model.mn, mode_impurity(model, "y")))},
                     "near": [f.to_json() for f in nrep.families]})
    return rows


FIGURES = ("fig08_lambda_max_isotropic", "fig10_lambda_max_composite")


def figures_table(quick: bool = False) -> list[dict]:
    """The families of every (configuration, yaw) point of the Fig. 8 and Fig. 10 sweeps."""
    import importlib

    from panelflutter_cli.placement import optimal_configurations, placement_case
    from panelflutter_cli.stages.sweep_plan import point_case

    rows = []
    for name in FIGURES:
        study = importlib.import_module(f"studies.{name}")
        yaws = ([0.0, 45.0] if name.startswith("fig08") else [0.0, 90.0]) if quick else study.YAWS
        case_name = getattr(study, "CASE", "composite_rect_patches")
        base = common.case(case_name, study.overrides(quick))
        confs = optimal_configurations(base, yaws, model=common.model_of(placement_case(base)))
        for conf, c in confs.items():
            patches = [dict(p) for p in (c["patches"] if isinstance(c, dict) else c)]
            pcase = point_case(base, yaws[0], patches)
            model = common.model_of(pcase)
            fe = case_fe(pcase)
            for yaw in yaws:
                rep = case_family_report(point_case(base, yaw, patches), model, yaw, fe=fe)
                fams = rep.to_json()["families"]
                rows.append({"figure": name, "configuration": conf, "yaw_deg": yaw,
                             "families": [{k: f[k] for k in ("name", "lambda_cr", "controllable", "observable",
                                                              "ctrb_margin", "obsv_margin")} for f in fams],
                             "mirrors": [m.short() for m in rep.mirrors]})
    return rows


def _num(v, spec=".1f") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def markdown(res: dict) -> str:
    out = ["| case | yaw | lambda_cr | family | modes (m, n) | own lambda_cr | PBH ctrb / obsv (smallest) | "
           "controllable / observable |", "|---|---|---|---|---|---|---|---|"]
    for r in res["families"]:
        if not r["families"]:
            why = "; ".join(r["mirrors"])
            out.append(f"| {r['case']} | {r['yaw_deg']:g} | {_num(r['lambda_cr'])} | none | - | - | - | {why} |")
        for f in r["families"]:
            mods = " ".join(f"({m},{n})" if m else f"#{k}" for k, (m, n) in zip(f["modes"], f["mode_mn"]))
            out.append(f"| {r['case']} | {r['yaw_deg']:g} | {_num(r['lambda_cr'])} | {f['name']} | {mods} | "
                       f"{_num(f['lambda_cr'])} | {_num(f['ctrb_margin'], '.1e')} / {_num(f['obsv_margin'], '.1e')} | "
                       f"{f['controllable']} / {f['observable']} |")
    out += ["", "| mesh.pattern | lambda_cr | families at yaw 0 | y mirror residual M / K / A(0) | closure of the "
            "16 modes under y | mode impurity (1,1) / (2,1) / (1,2) / (2,2) / largest | "
            "near-family coupling A(0) / G / K / M | near-antisymmetric: actuator share, own lambda_cr, PBH ctrb / obsv |",
            "|---|---|---|---|---|---|---|---|"]
    for r in res["patterns"]:
        c = r["coupling"]
        anti = next((f for f in r["near"] if f["name"].endswith("antisymmetric")), None)
        na = "-" if anti is None else (f"{_num(anti['input_share'], '.1e')}, {_num(anti['lambda_cr'])}, "
                                       f"{_num(anti['ctrb_margin'], '.1e')} / {_num(anti['obsv_margin'], '.1e')}")
        imp = r["impurity"]
        ims = " / ".join(_num(imp.get(k), ".1e") for k in ("(1,1)", "(2,1)", "(1,2)", "(2,2)"))
        out.append(f"| {r['pattern']} | {_num(r['lambda_cr'])} | {', '.join(r['families']) or 'none'} | "
                   f"{r['y_residual_M']:.1e} / {r['y_residual_K']:.1e} / {r['y_residual_A']:.1e} | "
                   f"{r['closure_y']:.1e} | {ims} / {max(imp.values()):.1e} | "
                   f"{c.get('A(yaw)', float('nan')):.1e} / {c.get('G', float('nan')):.1e} / "
                   f"{c.get('K', float('nan')):.1e} / {c.get('M', float('nan')):.1e} | {na} |")
    out += ["", "| figure | configuration | yaws with a family | families there | mirrors at yaw 0 (first failing test) |",
            "|---|---|---|---|---|"]
    for (fig, conf) in dict.fromkeys((r["figure"], r["configuration"]) for r in res.get("figures", [])):
        rs = [r for r in res["figures"] if r["figure"] == fig and r["configuration"] == conf]
        have = [r for r in rs if r["families"]]
        fams = "; ".join(f"{r['yaw_deg']:g} deg: " + ", ".join(
            f"{f['name']} ({_num(f['lambda_cr'])}, ctrb {f['controllable']})" for f in r["families"]) for r in have)
        yaws = ", ".join(format(r["yaw_deg"], "g") for r in have) or "none"
        out.append(f"| {fig[:5]} | {conf} | {yaws} | {fams or '-'} | {'; '.join(rs[0]['mirrors'])} |")
    return "\n".join(out)


def main(quick: bool = False) -> dict:
    res = {"families": families_table(quick), "patterns": patterns_table(quick), "figures": figures_table(quick)}
    common.save_json("symmetry_families", res)
    le = next(r for r in res["families"] if r["case"] == "isotropic_le_te_patches" and r["yaw_deg"] == 0.0)
    anti = next((f for f in le["families"] if f["name"] == "y-antisymmetric"), None)
    res["summary"] = [("LE/TE yaw 0: y-antisymmetric own lambda_cr", anti and anti["lambda_cr"], None)]
    return res


if __name__ == "__main__":
    r = main(quick="--quick" in sys.argv[1:])
    print(markdown(r))
