"""Run every paper study (``studies/fig*.py``, ``table*.py``, ``lambda_max*.py``) and collect a summary.

Usage: ``python studies/run_all.py [--quick] [NAME_SUBSTRING ...]``. Each study's ``main(quick)``
returns a dict whose ``"summary"`` is a list of (quantity, ours, paper) rows; the rows of all
studies are printed as one table and written to ``studies/out/summary.json``. Exit status 1 if
any study raised (the failing studies are listed).
"""
from __future__ import annotations

import importlib.util
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
PATTERNS = ("fig*.py", "table*.py", "lambda_max*.py")


def discover(filters=()) -> list[Path]:
    """Study scripts present in ``studies/``, sorted, optionally filtered by substrings."""
    files = sorted({p for pat in PATTERNS for p in HERE.glob(pat)})
    return [p for p in files if not filters or any(f in p.stem for f in filters)]


def load(path: Path):
    """Import a study module from its file."""
    spec = importlib.util.spec_from_file_location(f"studies.{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run(paths, quick: bool = False) -> tuple[list[dict], list[str]]:
    """Run each study's ``main``; returns per-study records and the names of those that failed."""
    records, failed = [], []
    for k, path in enumerate(paths, 1):
        print(f"[{k}/{len(paths)}] {path.stem} ...", flush=True)
        t0 = time.perf_counter()
        try:
            res = load(path).main(quick=quick)
            plot = getattr(sys.modules.get(f"studies.{path.stem}"), "plot", None)
            wall = time.perf_counter() - t0
            rows = [list(r) for r in res.get("summary", [])]
            records.append({"study": path.stem, "ok": True, "wall_s": wall, "summary": rows})
            print(f"[{k}/{len(paths)}] {path.stem} done in {wall:.1f} s ({len(rows)} summary rows)", flush=True)
            if plot is not None:
                plot(res)
        except Exception as exc:  # report and continue with the next study
            wall = time.perf_counter() - t0
            traceback.print_exc()
            records.append({"study": path.stem, "ok": False, "wall_s": wall, "error": repr(exc), "summary": []})
            failed.append(path.stem)
            print(f"[{k}/{len(paths)}] {path.stem} FAILED after {wall:.1f} s: {exc!r}", flush=True)
    return records, failed


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    filters = [a for a in argv if not a.startswith("--")]
    if str(HERE.parent) not in sys.path:
        sys.path.insert(0, str(HERE.parent))
    from studies import common

    t0 = time.perf_counter()
    records, failed = run(discover(filters), quick)
    print()
    print(f"{'study':<26} {'quantity':<44} {'ours':>12} {'paper':>12}")
    for r in records:
        for q, ours, paper in r["summary"]:
            print(f"{r['study']:<26} {q:<44} {common._fmt(ours):>12} {common._fmt(paper):>12}")
    for r in records:
        print(f"{r['study']:<26} {'OK' if r['ok'] else 'FAILED'} {r['wall_s']:.1f} s")
    total = time.perf_counter() - t0
    print(f"total {total:.1f} s")
    common.save_json("summary", {"quick": quick, "total_wall_s": total, "studies": records, "failed": failed})
    if failed:
        print("failed studies: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
