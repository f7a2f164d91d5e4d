"""Portability check of the regression records: every quick study recomputed under every perturbation.

Usage::

    python -m tests.regression.portable [--quick] [--measure] [--perturb NAME ...] [STUDY ...]

Each study (default: all of :data:`tests.regression.regress.STUDIES`; ``--quick``: only
:data:`QUICK_STUDIES`) is computed once unperturbed and once under each perturbation of
:data:`tests.regression.perturb.PERTURBATIONS`. For each quantity the table shows the record
value, the largest relative deviation from it over all runs, the record's tolerance and OK/FAIL;
the exit status is 1 when any quantity moves more than its tolerance.

``--measure`` writes into each record the measured spread (the same largest deviation) and the
tolerance derived from it, ``max(10 x spread, floor)`` (:func:`regress.derive_tolerance`), with the
floor's reason. A quantity whose unperturbed value already disagrees with the record beyond its
current tolerance is not measured (the record is stale: ``python -m tests.regression.regress update``
first); a numeric quantity that moves by more than :data:`UNSTABLE` under round-off is reported as
not belonging in a record and gets no tolerance.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from tests.regression import perturb, regress

#: the cheap subset run by ``make test`` (tests/test_portable.py)
QUICK_STUDIES = ("table2_bimorph", "fig05_flutter_shapes", "fig06_placement_isotropic", "fig09_placement_composite",
                 "fig07_lqg_vs_ekf")
#: a relative move this large under round-off means the quantity hinges on round-off
UNSTABLE = 1e-2


def runs(name: str, perturbations=None) -> dict[str, dict]:
    """{run: {quantity: value}} for the unperturbed run (``"none"``) and each perturbation."""
    out = {"none": regress.compute(name)}
    for p in perturbations or perturb.PERTURBATIONS:
        with perturb.PERTURBATIONS[p]():
            out[p] = regress.compute(name)
    return out


def spread(rec: dict, results: dict[str, dict]) -> dict[str, dict]:
    """Per quantity: the largest deviation from the record over the runs, the run that gave it, and
    the deviation of the unperturbed run alone."""
    out = {}
    for q, v in rec["values"].items():
        devs = {r: (regress.deviation(v, got[q]) if q in got else math.inf) for r, got in results.items()}
        worst = max(devs, key=devs.get)
        out[q] = {"spread": devs[worst], "worst": worst, "unperturbed": devs["none"],
                  "missing": [r for r, got in results.items() if q not in got]}
    for r, got in results.items():
        for q in set(got) - set(out):
            out[q] = {"spread": math.inf, "worst": r, "unperturbed": math.inf, "new": True}
    return out


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.5g}" for x in v) + "]"
    return repr(v)


def check(name: str, results: dict[str, dict], measure: bool = False) -> tuple[bool, list[str]]:
    """Compare (and with ``measure``, rewrite the tolerances of) one record; (all OK, table lines)."""
    rec = regress.load(name)
    sp = spread(rec, results)
    lines, ok_all = [], True
    tols = dict(rec.get("tolerances", {}))
    spreads = dict(rec.get("spread", {}))
    floors = dict(rec.get("floors", {}))
    for q in sorted(sp):
        s = sp[q]
        value = rec["values"].get(q)
        if s.get("new"):
            lines.append(f"{name:<28} {q:<58} {'-':>14} {'new':>9} {s['worst']:>7} {'-':>8} FAIL (not in the record)")
            ok_all = False
            continue
        note, unstable = "", False
        if s.get("missing"):
            note = f" (missing in run {', '.join(s['missing'])})"
        if measure:
            if s["unperturbed"] > regress.tolerance(rec, q):
                note = " (record stale: not measured)"
            elif regress.kind(value) in ("number", "bracket") and s["spread"] > UNSTABLE:
                note, unstable = " (moves > 1% under round-off: does not belong in a record)", True
                spreads[q] = s["spread"]
            else:
                finite = s["spread"] if math.isfinite(s["spread"]) else 0.0
                spreads[q] = finite
                tols[q] = regress.derive_tolerance(q, value, finite)
                floors[q] = "exact" if tols[q] == 0.0 else regress.floor_of(q)[1]
        tol = regress.tolerance(dict(rec, tolerances=tols), q)
        ok = s["spread"] <= tol and not unstable
        ok_all &= ok
        worst = s["worst"] if s["spread"] > 0 else "-"
        lines.append(f"{name:<28} {q:<58} {_fmt(value):>14} {s['spread']:9.2e} {worst:>7} {tol:8.1e} "
                     f"{'OK' if ok else 'FAIL (' + s['worst'] + ')'}{note}")
    if measure:
        rec = regress.load(name)      # re-read: the values may have been updated meanwhile by others
        keep = set(rec["values"])
        rec["tolerances"] = {q: t for q, t in tols.items() if q in keep}
        rec["spread"] = {q: t for q, t in spreads.items() if q in keep}
        rec["floors"] = {q: t for q, t in floors.items() if q in keep}
        rec["versions"] = regress.package_versions()
        rec["perturbations"] = ["none", *perturb.PERTURBATIONS]
        if set(rec["tolerances"]) >= keep:
            rec.pop("rel_tol", None)
        regress.write(name, rec)
    return ok_all, lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.regression.portable", description=__doc__.split("\n")[0])
    ap.add_argument("studies", nargs="*", help="studies to run (default: all, or the quick subset)")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK_STUDIES)}")
    ap.add_argument("--measure", action="store_true", help="write measured spread and tolerances into the records")
    ap.add_argument("--perturb", nargs="*", choices=list(perturb.PERTURBATIONS), help="subset of the perturbations")
    args = ap.parse_args(argv)
    names = args.studies or (QUICK_STUDIES if args.quick else regress.STUDIES)
    unknown = [n for n in names if n not in regress.STUDIES]
    if unknown:
        ap.error(f"unknown studies {unknown}; allowed: {', '.join(regress.STUDIES)}")
    if args.measure and args.perturb:
        ap.error("--measure needs every perturbation")
    print(f"{'study':<28} {'quantity':<58} {'record':>14} {'max dev':>9} {'by':>7} {'tol':>8}")
    ok_all = True
    for name in names:
        t0 = time.perf_counter()
        try:
            results = runs(name, args.perturb)
        except Exception as exc:          # a study that cannot run is a failure of its record, not of the harness
            ok, lines = False, [f"{name:<28} FAIL: the study raised {type(exc).__name__}: {exc}"]
        else:
            ok, lines = check(name, results, measure=args.measure)
        ok_all &= ok
        print("\n".join(lines))
        print(f"{name}: {'OK' if ok else 'FAIL'} ({time.perf_counter() - t0:.1f} s, "
              f"runs: none, {', '.join(args.perturb or perturb.PERTURBATIONS)})", flush=True)
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
