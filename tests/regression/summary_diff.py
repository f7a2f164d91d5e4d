"""The rows of two ``run_all`` summaries that differ: what a rerun changed.

``python -m tests.regression.summary_diff OLD NEW [--rtol R] [--info]`` compares the summaries
(``studies/summary_full.json`` or a run's ``studies/out/summary-all.json``) study by study, row by row
(:func:`tests.regression.regress.values_of`: the "(info)" rows only with ``--info``), numbers and each end
of a bracket to ``R`` relative (default 1e-9), everything else exactly; prints each differing row
``study | quantity | old -> new`` (rows present in one summary only included) and a count. Exit 0.
"""
from __future__ import annotations

import argparse
import json
import math

from tests.regression.regress import deviation, kind, values_of


def rows(path: str, info: bool) -> dict:
    """{(study, quantity): value} of a summary file."""
    d = json.loads(open(path).read())
    out = {}
    for s in d["studies"]:
        vals = values_of([tuple(r) for r in s.get("summary", [])], info)
        out.update({(s["study"], q): v for q, v in vals.items()})
    return out


def same(a, b, rtol: float) -> bool:
    """Equal to ``rtol`` relative (numbers, each end of a bracket), else exactly."""
    if kind(a) == kind(b) == "bracket":
        return all(same(x, y, rtol) for x, y in zip(a, b))
    d = deviation(a, b)
    return d == 0.0 or (math.isfinite(d) and kind(a) != "exact" and d <= rtol)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--info", action="store_true", help="compare the (info) rows too")
    a = ap.parse_args(argv)
    old, new = rows(a.old, a.info), rows(a.new, a.info)
    keys = sorted(set(old) | set(new))
    bad = [k for k in keys if k not in old or k not in new or not same(old[k], new[k], a.rtol)]
    for k in bad:
        print(f"{k[0]} | {k[1]} | {old.get(k, '<absent>')!r} -> {new.get(k, '<absent>')!r}")
    print(f"{len(bad)} of {len(keys)} rows differ (rtol {a.rtol:g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
