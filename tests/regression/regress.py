"""Regression records of the paper studies: each study's quick run, its headline numbers, per-quantity tolerances.

``python -m tests.regression.regress update [STUDY ...]`` recomputes the values of the records and
prints what changed; ``tests/test_regression.py`` recomputes and compares;
``python -m tests.regression.portable --measure`` recomputes every study under the perturbations of
:mod:`tests.regression.perturb` and writes the measured spread and the tolerances derived from it.
A record is ``tests/regression/<study>.json``::

    {"study": "fig03_modal_convergence", "quick": true,
     "values":     {"<quantity>": <number | string | [lo, hi] | null>, ...},
     "tolerances": {"<quantity>": <relative tolerance>, ...},
     "spread":     {"<quantity>": <max relative deviation measured under the perturbations>, ...},
     "floors":     {"<quantity>": "<name of the FLOORS rule>" | "exact", ...},
     "versions":   {"numpy": "2.4.6", ...}}

Comparison rules (:func:`deviation`): numbers by relative deviation ``|got - rec| / |rec|``;
integers, booleans, strings and null exactly; ``[lo, hi]`` pairs (brackets) by overlap (the
deviation is the gap between the two intervals over the record's midpoint, 0 when they overlap).
Summary rows whose quantity starts with ``"(info) "`` are informational: never recorded or compared.

Tolerance of a quantity (:func:`derive_tolerance`): ``max(10 x spread, floor)``, where ``floor``
comes from :data:`FLOORS` (relative, or ``("abs", x)`` in the quantity's units, divided by the
value), the first rule whose pattern matches the quantity name: the accuracy
to which the computation that produces it is defined (a bisection's bracket, a Newton or
time-domain convergence tolerance), so that a spread of exactly 0 on this machine still leaves the
round-off that another machine's last bisection step or Newton iterate may legitimately differ by.
"""
from __future__ import annotations

import importlib
import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
#: studies with a regression record, in order of cost (cheap first)
STUDIES = (
    "table2_bimorph",
    "fig05_flutter_shapes",
    "fig04_yaw_lco",
    "fig03_modal_convergence",
    "fig06_placement_isotropic",
    "fig09_placement_composite",
    "fig01_lco_validation",
    "fig07_lqg_vs_ekf",
    "fig10_lambda_max_composite",
    "fig08_lambda_max_isotropic",
    "lambda_max_isotropic",
    "piston_theory_order",
    "continuation_panels",
    "thermal_regions",
    "thermal_composite",
    "robust_estimator",
    "robust_schedule",
    "robust_mc",
    "potential_flow_mach",
    "layout_lete",
    "layout_grouped",
    "layout_composite",
)
#: tolerance of a quantity that has no measured tolerance yet (older records carry ``rel_tol``)
DEFAULT_REL_TOL = 1e-4
INFO_PREFIX = "(info) "
SPREAD_FACTOR = 10.0

#: (name, quantity regex, relative floor, reason); first match wins, the last rule matches everything.
#: A record's ``floors`` field names the rule of each quantity ("exact" for exact comparisons).
FLOORS = [
    ("lambda_max-search", r"lambda_max|highest suppressed", 1e-3,
     "closed-loop lambda_max search, bisection on suppressed / not suppressed to simulation.search_tol: "
     "1e-3 covers the probes' own round-off; a probe whose outcome flips moves a scalar by a whole "
     "bracket, so such records hold the bracket [lo, hi] (compared by overlap)"),
    ("flutter-bisection-ratio", r"lambda_cr .* / ", 4e-7,
     "ratio of two flutter-boundary bisections (rtol 1e-7 each): each end may move by a bracket of 2e-7"),
    ("flutter-bisection", r"lambda_cr", 2e-7,
     "flutter_boundary bisection, rtol 1e-7: two runs each return the upper end of a bracket "
     "of relative width 1e-7 around the root"),
    ("time-vs-hb-difference", r"\|W_time-W_HB\|/W_HB", ("abs", 1e-4),
     "difference quotient of a time-domain amplitude (converged to lco tol 1e-4 relative) and an HB "
     "amplitude (Newton 1e-10): defined to 1e-4 absolute, i.e. 1e-4 / value relative"),
    ("input-amplitude", r"converged to W/h", 1e-12,
     "the largest amplitude of the study's input list at which harmonic balance converged: it moves "
     "only by a whole step of that list"),
    ("time-domain-lco", r"W_time|W_max/h|peak \|V\|", 1e-3,
     "time-domain LCO amplitude, converged to lco tol 1e-4 relative per cycle; a ratio of two "
     "such amplitudes or a difference quotient inherits ~10x"),
    ("harmonic-balance", r"lambda ?\(W/h=1\)|lambda at W/h=1", 1e-8,
     "harmonic-balance Newton, residual tol 1e-10, then linear interpolation between HB points"),
    ("linear-algebra", r"", 1e-9,
     "direct linear algebra (solve, eigh, projection) on the quick meshes: round-off eps ~1e-16 "
     "times condition numbers up to ~1e7"),
]


def floor_of(quantity: str) -> tuple[float, str, str]:
    """Relative floor of ``quantity``, the rule's name and its reason (first matching :data:`FLOORS` rule)."""
    for name, pattern, floor, reason in FLOORS:
        if re.search(pattern, quantity):
            return floor, name, reason
    raise AssertionError("the last FLOORS rule matches everything")


def derive_tolerance(quantity: str, value, spread: float) -> float | None:
    """``max(SPREAD_FACTOR x spread, floor)`` for numbers; 0 (exact) for exact kinds; None if not comparable."""
    if kind(value) in ("exact", "null"):
        return 0.0
    floor = floor_of(quantity)[0]
    if isinstance(floor, tuple):                  # ("abs", x): x in the quantity's units
        ref = abs(0.5 * sum(value)) if kind(value) == "bracket" else abs(value)
        floor = floor[1] / max(ref, 1e-300)
    return max(SPREAD_FACTOR * spread, floor)


def package_versions() -> dict:
    """Versions of Python and the numerical packages (``panelflutter_cli.versions`` when it exists)."""
    try:
        from panelflutter_cli.versions import package_versions as pv
        return dict(pv())
    except ImportError:
        import platform
        from importlib import metadata
        out = {"python": platform.python_version()}
        for dist in ("numpy", "scipy", "numba", "control", "h5py", "threadpoolctl", "panelflutter-cli"):
            try:
                out[dist] = metadata.version(dist)
            except metadata.PackageNotFoundError:
                pass
        return out


def _plain(v):
    """JSON value of a summary entry: floats (NaN -> None), ints, strings, [lo, hi] brackets."""
    if hasattr(v, "item") and not hasattr(v, "__len__"):
        return _plain(v.item())
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, (list, tuple)) or hasattr(v, "tolist"):
        v = list(v.tolist() if hasattr(v, "tolist") else v)
        if len(v) == 2 and all(isinstance(_plain(x), (int, float)) and not isinstance(x, bool) for x in v):
            return [float(_plain(x)) for x in v]
        return json.dumps(v, default=str)
    return v


def kind(v) -> str:
    """'number', 'bracket', 'exact' (int, bool, str) or 'null'."""
    if v is None:
        return "null"
    if isinstance(v, bool) or isinstance(v, (int, str)):
        return "exact"
    if isinstance(v, float):
        return "number"
    if isinstance(v, list) and len(v) == 2:
        return "bracket"
    return "exact"


def deviation(rec, got) -> float:
    """Relative deviation of ``got`` from the record value ``rec`` (0 = equal, inf = different kind)."""
    kr, kg = kind(rec), kind(got)
    if kr != kg:
        # an int record compared with a float computation (e.g. 0 vs 0.0) is still a number
        if {kr, kg} == {"exact", "number"} and not isinstance(rec, (bool, str)) and not isinstance(got, (bool, str)):
            kr = kg = "number"
        else:
            return math.inf
    if kr == "null":
        return 0.0
    if kr == "exact":
        return 0.0 if rec == got else math.inf
    if kr == "number":
        if rec == got:
            return 0.0
        if not (math.isfinite(rec) and math.isfinite(got)):
            return math.inf
        return abs(got - rec) / max(abs(rec), 1e-300)
    lo, hi = sorted(rec)
    glo, ghi = sorted(got)
    gap = max(glo - hi, lo - ghi, 0.0)
    return gap / max(abs(0.5 * (lo + hi)), 1e-300)


def compute(name: str) -> dict:
    """Quick run of one study in a private cache and output folder; {quantity: value}, "(info) " rows left out."""
    sys.path.insert(0, str(ROOT))
    with tempfile.TemporaryDirectory() as tmp:
        old = os.environ.get("FLUTTER_CACHE_DIR")
        os.environ["FLUTTER_CACHE_DIR"] = str(Path(tmp) / "cache")
        common = importlib.import_module("studies.common")
        old_out, common.OUT = common.OUT, Path(tmp) / "out"
        try:
            res = importlib.import_module(f"studies.{name}").main(quick=True)
        finally:
            common.OUT = old_out
            if old is None:
                os.environ.pop("FLUTTER_CACHE_DIR", None)
            else:
                os.environ["FLUTTER_CACHE_DIR"] = old
    return values_of(res["summary"])


def values_of(summary, info: bool = False) -> dict:
    """{quantity: value} of a study's summary rows ``(quantity, ours, paper)``; the "(info) " rows only when
    ``info``."""
    return {str(q): _plain(ours) for q, ours, _paper in summary if info or not str(q).startswith(INFO_PREFIX)}


def record_path(name: str) -> Path:
    return HERE / f"{name}.json"


def load(name: str) -> dict:
    return json.loads(record_path(name).read_text())


def tolerance(rec: dict, quantity: str) -> float:
    """Tolerance of ``quantity`` in record ``rec``: its measured one, else the record's old ``rel_tol``."""
    tols = rec.get("tolerances", {})
    if quantity in tols and tols[quantity] is not None:
        return float(tols[quantity])
    value = rec.get("values", {}).get(quantity)
    if kind(value) in ("exact", "null"):
        return 0.0
    return float(rec.get("rel_tol", DEFAULT_REL_TOL))


def compare(rec: dict, got: dict) -> list[dict]:
    """One row per quantity: ``quantity, record, got, deviation, tolerance, ok`` (missing/new quantities fail)."""
    rows = []
    expected = rec["values"]
    for q in sorted(set(expected) | set(got)):
        if q not in got or q not in expected:
            rows.append({"quantity": q, "record": expected.get(q), "got": got.get(q), "deviation": math.inf,
                         "tolerance": 0.0, "ok": False, "note": "missing now" if q not in got else "new"})
            continue
        d, t = deviation(expected[q], got[q]), tolerance(rec, q)
        rows.append({"quantity": q, "record": expected[q], "got": got[q], "deviation": d, "tolerance": t,
                     "ok": d <= t, "note": ""})
    return rows


def differences(rec: dict, got: dict) -> list[str]:
    """Human-readable list of the quantities that moved beyond their tolerance (or appear/disappear)."""
    out = []
    for r in compare(rec, got):
        if r["ok"]:
            continue
        if r["note"]:
            out.append(f"{r['quantity']}: {r['note']} ({r['record']!r} -> {r['got']!r})")
        elif math.isinf(r["deviation"]):
            out.append(f"{r['quantity']}: {r['record']!r} -> {r['got']!r}")
        else:
            out.append(f"{r['quantity']}: {r['record']!r} -> {r['got']!r} "
                       f"(rel {r['deviation']:.2e} > {r['tolerance']:.2g})")
    return out


def write(name: str, rec: dict) -> None:
    """Write a record (keys sorted, one level of indentation)."""
    rec = dict(rec, study=name, quick=True)
    record_path(name).write_text(json.dumps(rec, indent=1, sort_keys=True) + "\n")


def update(names=None) -> int:
    """Recompute the values of the records (tolerances and spread kept for unchanged quantities); print changes."""
    for name in names or STUDIES:
        if not (ROOT / "studies" / f"{name}.py").exists():
            print(f"{name}: no such study, skipped")
            continue
        got = compute(name)
        old = load(name) if record_path(name).exists() else {"values": {}}
        diff = differences(old, got)
        rec = dict(old, values=got, versions=package_versions())
        # a tolerance measured for another kind of value (e.g. null, now a number) is void
        same = {q for q in got if q in old["values"] and kind(old["values"][q]) == kind(got[q])}
        for key in ("tolerances", "spread", "floors"):
            if key in rec:
                rec[key] = {q: v for q, v in rec[key].items() if q in same}
        write(name, rec)
        print(f"{name}: {'unchanged' if not diff else f'{len(diff)} change(s)'}")
        for d in diff:
            print(f"    {d}")
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["update"]:
        sys.exit(update(sys.argv[2:] or None))
    print(__doc__)
