"""Regression records of the paper studies: each study's quick run, its headline numbers, a tolerance.

``python -m tests.regression.regress update`` recomputes every record and prints what changed;
``tests/test_regression.py`` recomputes and compares. A record is ``tests/regression/<study>.json``::

    {"study": "fig01_lco_validation", "quick": true, "rel_tol": 1e-4,
     "values": {"<quantity>": <number | string | null>, ...}}
"""
from __future__ import annotations

import importlib
import json
import math
import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
#: studies with a regression record and their relative tolerance
STUDIES = {
    "table2_bimorph": 1e-6,
    "fig01_lco_validation": 1e-4,
    "fig03_modal_convergence": 1e-4,
    "fig04_yaw_lco": 1e-4,
    "fig05_flutter_shapes": 1e-4,
    "fig06_placement_isotropic": 1e-4,
    "fig09_placement_composite": 1e-4,
    "fig07_lqg_vs_ekf": 1e-3,
    "lambda_max_isotropic": 1e-3,
    "fig08_lambda_max_isotropic": 1e-3,
    "fig10_lambda_max_composite": 1e-3,
}


def _plain(v):
    if isinstance(v, float) and math.isnan(v):
        return None
    if hasattr(v, "item"):
        return _plain(v.item())
    if isinstance(v, (list, tuple)):
        return json.dumps(v, default=str)
    return v


def compute(name: str) -> dict:
    """Quick run of one study in a private cache and output folder; {quantity: ours}."""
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
    return {str(q): _plain(ours) for q, ours, _paper in res["summary"]}


def record_path(name: str) -> Path:
    return HERE / f"{name}.json"


def load(name: str) -> dict:
    return json.loads(record_path(name).read_text())


def differences(expected: dict, got: dict, rel_tol: float) -> list[str]:
    """Human-readable list of quantities that differ beyond the tolerance (or appear/disappear)."""
    out = []
    for q in sorted(set(expected) | set(got)):
        if q not in got or q not in expected:
            out.append(f"{q}: {'missing now' if q not in got else 'new'} ({expected.get(q)!r} -> {got.get(q)!r})")
            continue
        e, g = expected[q], got[q]
        if isinstance(e, (int, float)) and isinstance(g, (int, float)) and not isinstance(e, bool):
            if not math.isclose(e, g, rel_tol=rel_tol, abs_tol=1e-12):
                out.append(f"{q}: {e!r} -> {g!r} (rel {abs(g - e) / max(abs(e), 1e-300):.2e} > {rel_tol:g})")
        elif e != g:
            out.append(f"{q}: {e!r} -> {g!r}")
    return out


def update(names=None) -> int:
    """Recompute and rewrite the records; print the differences to the old ones."""
    for name in names or STUDIES:
        if not (ROOT / "studies" / f"{name}.py").exists():
            print(f"{name}: no such study, skipped")
            continue
        got = compute(name)
        old = load(name)["values"] if record_path(name).exists() else {}
        diff = differences(old, got, STUDIES[name])
        rec = {"study": name, "quick": True, "rel_tol": STUDIES[name], "values": got}
        record_path(name).write_text(json.dumps(rec, indent=1, sort_keys=True) + "\n")
        print(f"{name}: {'unchanged' if not diff else f'{len(diff)} change(s)'}")
        for d in diff:
            print(f"    {d}")
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["update"]:
        sys.exit(update(sys.argv[2:] or None))
    print(__doc__)
