"""Portability of the full Figs. 8 and 10 where it matters: the points that set each lambda_max.

Usage::

    python -m tests.regression.full_points [--jobs N] [--perturb NAME ...] [--minima] [STUDY ...]

STUDY: ``fig08_lambda_max_isotropic`` and/or ``fig10_lambda_max_composite`` (default both). Reads the
full run of each study (``studies/out/<study>.json``, written by ``make reproduce``: its
configurations and, per configuration and yaw, the grid bracket [lambda_max, first failure]),
rebuilds every (configuration, yaw) case as the sweep plans it (:func:`panelflutter_cli.stages.sweep.plan`)
and evaluates the protocol's point (the initial-condition family through the closed loop up to the
first failing run; :func:`panelflutter_cli.stages.lambda_max.evaluate`) at both lambdas of the
bracket, at the protocol horizon and at the re-check horizon, once unperturbed and once under each
perturbation of :mod:`tests.regression.perturb` (BLAS threads, 1e-13 matrix noise, renumbered and
mirrored meshes), each with its own modal model built under the perturbation (no cache).

Another CPU's BLAS kernels: run the harness with ``OPENBLAS_CORETYPE`` set (e.g. ``SkylakeX``; the workers
inherit it) and ``--perturb`` with no name (the unperturbed run only): its verdicts are then judged against a
full run made with the machine's own kernels.

``--minima``: only the bracket at each configuration's minimum over yaw (the figures' headline numbers).
``--rejudge FILE``: the verdicts of a written ``full_points.json`` judged again (no run).

A bracket is **portable** when in every run the protocol's verdicts at both lambdas are the same as
unperturbed: the lambda_max point passes as the protocol passes it (at the horizon, or, failing
there, at its re-check: :func:`panelflutter_cli.control.lambda_max.find_lambda_max` continues past
a failure that passes its re-check) and the first failure fails at both horizons (so lambda_max and its
first failure are the same on every perturbed path; :func:`protocol_verdicts`);
whether the *classes* of the four outcomes are the same in every run is reported beside it (a failure
class that changes under round-off, e.g. "persistent" against "not suppressed" near the boundary
W/h after = 0.5 W/h before, is not a result: ``classes_identical`` false). Writes ``studies/out/full_points.json``, prints a
table; exit status 1 when a bracket is not portable. Cost: 7 runs x 4 evaluations per bracket (about
40 min for the 42 brackets of both figures on 2 idle cores); with ``--perturb matrix permute mirror``
(4 runs) 2327 s with 2 workers at load 5-7 (docs/verdict.md).
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ("fig08_lambda_max_isotropic", "fig10_lambda_max_composite")
#: the case file each study's sweep starts from
#: the outcomes that pass (the protocol's)
PASS = ("suppressed", "decaying slowly")
BASE_CASE = {"fig08_lambda_max_isotropic": "isotropic_le_te_patches",
             "fig10_lambda_max_composite": "composite_rect_patches"}


def brackets(study: str) -> list[dict]:
    """``{study, configuration, yaw_deg, case, lambdas}`` of every (configuration, yaw) of the full run
    with a bracket, in sweep order."""
    sys.path.insert(0, str(ROOT))
    from panelflutter_cli.stages.sweep import plan
    from panelflutter_cli.stages.sweep_plan import with_configurations
    from studies import common

    mod = importlib.import_module(f"studies.{study}")
    path = common.out_dir() / f"{mod.NAME}.json"
    d = json.loads(path.read_text())
    if d.get("quick"):
        raise SystemExit(f"{path} is a quick run: run `make reproduce` (full mode) first")
    yaws, got = d["yaw_deg"], d["lambda_max_grid_bracket"]
    case = with_configurations(common.case(BASE_CASE[study], mod.overrides(False)), d["configurations"], yaws)
    out = []
    for t in plan(case):
        if t.kind != "lmax":
            continue
        lam = got[t.configuration][yaws.index(t.yaw_deg)]
        if lam and all(x == x for x in lam):
            out.append({"study": study, "configuration": t.configuration, "yaw_deg": t.yaw_deg, "case": t.case,
                        "lambdas": [float(x) for x in lam]})
    return out


def outcomes(case_dict: dict, lambdas, perturbation: str, classes: bool | None = None) -> dict:
    """The four outcomes (lambda x horizon) of one bracket under ``perturbation`` ("none": unperturbed),
    with the modal model built under it; ``{outcomes: {"<lambda>@<horizon>": outcome}, classes, wall_s}``:
    ``classes`` (unperturbed, or with ``classes`` true) the twin check of every failing evaluation
    (:func:`panelflutter_cli.control.family.twin_check`, ``{key: ClassCheck.to_dict()}``)."""
    sys.path.insert(0, str(ROOT))
    from panelflutter_cli.case.validate import validate_case
    from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
    from panelflutter_cli.stages.base import load_or_run, stage_blas
    from panelflutter_cli.stages.families import case_family_report
    from panelflutter_cli.stages.lambda_max import evaluate, flow_yaw, point_class, protocol_config
    from panelflutter_cli.stages.modal import MODAL
    from tests.regression import perturb

    t0 = time.perf_counter()
    ctx = contextlib.nullcontext() if perturbation == "none" else perturb.PERTURBATIONS[perturbation]()
    got, checks = {}, {}
    classes = perturbation == "none" if classes is None else classes
    with ctx:
        case = validate_case(case_dict, source="full_points")
        model = load_or_run(MODAL, case, None, no_cache=True)[0].model
        with stage_blas():
            yaw = flow_yaw(case)
            ol = OpenLoopLCO(model, yaw, case.aero.ca)
            config = protocol_config(model, case)
            families = case_family_report(case, model, yaw)
            for lam in lambdas:
                for h in (case.simulation.duration, case.simulation.recheck_duration):
                    cfg, key = config.with_horizon(h), f"{lam!r}@{h:g}"
                    pt = evaluate(model, case, lam, ol, cfg, families=families)
                    got[key] = str(pt.outcome)
                    if classes:
                        c = point_class(model, case, lam, ol, cfg, families, pt)
                        if c is not None:
                            checks[key] = c.to_dict()
    return {"outcomes": got, "classes": checks, "wall_s": time.perf_counter() - t0}


def protocol_verdicts(outcomes: dict, lambdas, horizons, sensitive=()) -> tuple[bool, bool]:
    """``(lambda_max passes, first failure fails)`` of one run under the protocol's rule.

    ``outcomes``: ``{"<lambda!r>@<horizon:g>": outcome}`` of the two lambdas at the protocol horizon and at
    the re-check horizon (``horizons``, in that order); ``sensitive``: the keys whose failure is sensitive to
    round-off by the twin rule (the unperturbed run's class checks). The lambda_max point passes when it
    passes at the horizon, or at the re-check over a failure at the horizon that is not sensitive (the scan
    passes over such a failure); the first failure fails when it fails at the horizon and either at the
    re-check too or sensitively at the horizon ("open-loop diverged" is neither).
    """
    lmax, ff = lambdas
    h1, h2 = (f"{h:g}" for h in horizons)
    key = lambda lam, h: f"{lam!r}@{h}"  # noqa: E731
    fail = lambda lam, h: outcomes[key(lam, h)] not in PASS + ("open-loop diverged",)  # noqa: E731
    passes = outcomes[key(lmax, h1)] in PASS or (outcomes[key(lmax, h2)] in PASS and key(lmax, h1) not in sensitive)
    fails = fail(ff, h1) and (fail(ff, h2) or key(ff, h1) in sensitive)
    return passes, fails


def _horizons(outcomes: dict) -> tuple[float, float]:
    """The two horizons of a run's outcome keys, in the order they were run (protocol, re-check)."""
    seen = []
    for key in outcomes:
        h = float(key.rsplit("@", 1)[1])
        if h not in seen:
            seen.append(h)
    return tuple(seen[:2])


def judge(b: dict, runs: dict) -> dict:
    """The row of one bracket ``b`` from its runs ``{perturbation: {"outcomes", "wall_s"}}`` (and, for
    ``"none"``, ``"classes"``: the twin checks of its failing evaluations)."""
    from panelflutter_cli.control.class_check import ClassCheck

    ref = runs["none"]["outcomes"]
    hs = _horizons(ref)
    checks = runs["none"].get("classes")
    # the twin rule holds when every evaluation whose class differs somewhere is flagged "sensitive"
    # (judged by the rule of today's control/class_check.py from the stored classes and amplitudes)
    flagged = None if checks is None else sorted(k for k, c in checks.items() if not ClassCheck.from_dict(c).robust)
    got = [protocol_verdicts(r["outcomes"], b["lambdas"], hs, flagged or ()) for r in runs.values()]
    passes, fails = all(g[0] for g in got), all(g[1] for g in got)
    differing = sorted(p for p, r in runs.items() if r["outcomes"] != ref)
    keys = sorted({k for r in runs.values() for k, o in r["outcomes"].items() if o != ref[k]})
    # the twin rule is about failure classes: a change between two failing classes must be flagged; a change
    # between a pass and a failure is a change of verdict, which protocol_verdicts judges (a passing
    # evaluation has no failing run to twin, e.g. the re-check of a failure that stands on its sensitive run)
    class_keys = [k for k in keys if ref[k] not in PASS and all(r["outcomes"][k] not in PASS for r in runs.values())]
    return ({k2: b[k2] for k2 in ("study", "configuration", "yaw_deg", "lambdas")}
            | {"outcomes": ref, "classes_identical": not differing, "lambda_max_passes": passes,
               "first_failure_fails": fails, "portable": passes and fails, "differing_runs": differing,
               "differing_evaluations": keys, "class_checks": checks, "sensitive_evaluations": flagged,
               "twin_rule_holds": None if checks is None else set(class_keys) <= set(flagged),
               "runs": {p: r["outcomes"] for p, r in runs.items()},
               "wall_s": {p: r.get("wall_s") for p, r in runs.items()}})


def report(rows: list, perts, wall_s: float, common) -> int:
    """Print the table, write ``full_points.json``; the number of brackets not portable."""
    bad = twin_bad = 0
    for row in rows:
        lmax, ff = row["lambdas"]
        ok, ref, runs, differing = row["portable"], row["outcomes"], row["runs"], row["differing_runs"]
        twin = row.get("twin_rule_holds")
        bad += not ok
        twin_bad += twin is False
        flags = ", ".join(f"{float(k.split('@')[0]):.2f} at {k.split('@')[1]} s"
                          for k in row.get("sensitive_evaluations") or [])
        print(f"{row['study'][:5]} {row['configuration']:<8} yaw {row['yaw_deg']:>4g}  [{lmax:8.2f}, {ff:8.2f}]  "
              f"{' / '.join(ref.values()):<70} {'OK' if ok else 'NOT PORTABLE'}"
              + (f" (classes differ under {', '.join(differing)}: "
                 + "; ".join(f"{p}: {' / '.join(runs[p].values())}" for p in differing) + ")"
                 if differing else "")
              + (f" [failure class sensitive to round-off (twin rule): {flags}]" if flags else "")
              + (" TWIN RULE MISSED A CHANGED CLASS" if twin is False else ""), flush=True)
    checked = [row for row in rows if row.get("twin_rule_holds") is not None]
    out = {"perturbations": list(perts), "brackets": rows, "not_portable": bad, "wall_s": wall_s,
           "twin_rule_missed": twin_bad, "twin_rule_checked": len(checked),
           "rule": "lambda_max passes at the horizon or at its re-check; the first failure fails at both",
           "class_rule": ("a class that differs under a perturbation is flagged sensitive by the unperturbed "
                          "twin check (control/class_check.py)")}
    common.save_json("full_points", out)
    print(f"{len(rows) - bad}/{len(rows)} brackets portable; "
          + (f"twin rule: every changed class flagged in {len(checked) - twin_bad}/{len(checked)} brackets; "
             if checked else "") + f"{common.out_dir() / 'full_points.json'}")
    return bad + twin_bad


def _task(k: int, case_dict, lambdas, perturbation):
    return k, perturbation, outcomes(case_dict, lambdas, perturbation)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.regression.full_points", description=__doc__.split("\n")[0])
    ap.add_argument("studies", nargs="*", metavar="STUDY", help=f"one of {', '.join(STUDIES)} (default: both)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--perturb", nargs="*", default=None, help="perturbations (default: all)")
    ap.add_argument("--out-dir", default=None, help="the full run's output folder (default studies/out)")
    ap.add_argument("--minima", action="store_true", help="only each configuration's minimum over yaw")
    ap.add_argument("--rejudge", default=None, metavar="FILE", help="judge a written full_points.json again (no run)")
    ap.add_argument("--classes", default=None, metavar="FILE",
                    help="add the unperturbed twin checks to a written full_points.json and judge it again")
    args = ap.parse_args(argv)
    if set(args.studies) - set(STUDIES):
        ap.error(f"unknown study {sorted(set(args.studies) - set(STUDIES))}; allowed: {', '.join(STUDIES)}")
    sys.path.insert(0, str(ROOT))
    from joblib import Parallel, delayed

    from studies import common
    from tests.regression import perturb

    if args.out_dir:
        common.OUT = Path(args.out_dir).resolve()
    if args.rejudge:
        return rejudge(Path(args.rejudge), common)
    if args.classes:
        return add_classes(Path(args.classes), common, args.jobs)

    perts = ["none"] + list(args.perturb if args.perturb is not None else perturb.PERTURBATIONS)
    pts = [b for s in (args.studies or STUDIES) for b in brackets(s)]
    if args.minima:
        low = {}
        for b in pts:
            key = (b["study"], b["configuration"])
            if key not in low or b["lambdas"][0] < low[key]["lambdas"][0]:
                low[key] = b
        pts = [b for b in pts if b in low.values()]
    print(f"{len(pts)} brackets x {len(perts)} runs ({', '.join(perts)}), {args.jobs} workers", flush=True)
    t0 = time.perf_counter()
    calls = [delayed(_task)(k, b["case"], b["lambdas"], p) for k, b in enumerate(pts) for p in perts]
    res: dict = {}
    for n, (k, p, r) in enumerate(Parallel(n_jobs=args.jobs, return_as="generator_unordered")(calls), 1):
        res.setdefault(k, {})[p] = r
        if n % 10 == 0 or n == len(calls):
            print(f"{n}/{len(calls)} evaluations ({time.perf_counter() - t0:.0f} s)", flush=True)
    rows = [judge(b, res[k]) for k, b in enumerate(pts)]
    return 1 if report(rows, perts, time.perf_counter() - t0, common) else 0


def add_classes(path: Path, common, jobs: int) -> int:
    """``--classes``: the twin checks of a written ``full_points.json`` (an older run without them),
    computed unperturbed for every bracket (the full run's brackets of ``--out-dir``), then judged."""
    from joblib import Parallel, delayed

    d = json.loads(Path(path).read_text())
    cases = {(b["study"], b["configuration"], b["yaw_deg"]): b for s in STUDIES for b in brackets(s)}
    todo = [cases[(r["study"], r["configuration"], r["yaw_deg"])] for r in d["brackets"]]
    t0 = time.perf_counter()
    got = Parallel(n_jobs=jobs)(delayed(outcomes)(b["case"], b["lambdas"], "none") for b in todo)
    rows = []
    for row, g in zip(d["brackets"], got):
        runs = {p: {"outcomes": o, "wall_s": (row.get("wall_s") or {}).get(p)} for p, o in row["runs"].items()}
        if g["outcomes"] != runs["none"]["outcomes"]:
            print(f"warning: {row['configuration']} yaw {row['yaw_deg']:g}: unperturbed outcomes now "
                  f"{g['outcomes']} against {runs['none']['outcomes']} in {path}", flush=True)
        runs["none"]["classes"] = g["classes"]
        rows.append(judge(row, runs))
    print(f"twin checks of {len(rows)} brackets in {time.perf_counter() - t0:.0f} s", flush=True)
    return 1 if report(rows, d["perturbations"], d.get("wall_s", 0.0), common) else 0


def rejudge(path: Path, common) -> int:
    """``--rejudge``: the rows of a written ``full_points.json`` judged again by :func:`judge`."""
    d = json.loads(Path(path).read_text())
    rows = [judge(row, {p: {"outcomes": o, "wall_s": (row.get("wall_s") or {}).get(p),
                            **({"classes": row["class_checks"]} if p == "none" and row.get("class_checks") is not None
                               else {})} for p, o in row["runs"].items()}) for row in d["brackets"]]
    return 1 if report(rows, d["perturbations"], d.get("wall_s", 0.0), common) else 0


if __name__ == "__main__":
    sys.exit(main())
