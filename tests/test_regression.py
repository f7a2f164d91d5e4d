"""CI regression: the quick run of every paper study reproduces its stored headline numbers.

Records live in ``tests/regression/<study>.json`` (``make regression-update`` rewrites their values
and prints the differences). Each quantity has its own tolerance, derived from the spread measured
under the perturbations of ``tests/regression/perturb.py`` (``python -m tests.regression.portable
--measure``); a quantity that moves beyond it fails here with the list of quantities that moved.
"""
import math
from pathlib import Path

import pytest

from tests.regression import regress

CASES = [n for n in regress.STUDIES if regress.record_path(n).exists()]


@pytest.mark.parametrize("name", CASES)
def test_study_matches_record(name, quick_reproduction):
    """The study's numbers in the session's quick reproduction (``make reproduce --quick``, one cache for all
    studies, as a user runs it) against its record; a study the reproduction does not run is run alone."""
    rec = regress.load(name)
    runs = {r["study"]: r for r in quick_reproduction[2]["studies"]}
    if name in runs:
        assert runs[name]["ok"], f"{name} failed in the quick reproduction: {runs[name].get('error')}"
        got = regress.values_of(runs[name]["summary"])
    else:
        got = regress.compute(name)
    diff = regress.differences(rec, got)
    assert not diff, f"{name} moved:\n" + "\n".join(diff)


@pytest.mark.parametrize("name", CASES)
def test_tolerances_follow_from_the_measured_spread(name):
    """Every measured tolerance is max(10 x spread, floor of its quantity); no info rows recorded."""
    rec = regress.load(name)
    assert not [q for q in rec["values"] if q.startswith(regress.INFO_PREFIX)]
    for q, tol in rec.get("tolerances", {}).items():
        assert q in rec["spread"], f"{name}: tolerance of {q!r} without a measured spread"
        want = regress.derive_tolerance(q, rec["values"][q], rec["spread"][q])
        assert math.isclose(tol, want, rel_tol=1e-12), f"{name}: {q!r} tolerance {tol} != {want}"
        assert rec["spread"][q] <= 0.01, \
            f"{name}: {q!r} moves {rec['spread'][q]:.1e} under round-off: such a quantity is not a record"
    if rec.get("tolerances"):
        assert rec.get("versions", {}).get("numpy"), f"{name}: measured record without package versions"


def test_deviation_rules():
    """Numbers relative, exact kinds exactly, brackets by overlap."""
    assert regress.deviation(100.0, 100.1) == pytest.approx(1e-3)
    assert regress.deviation("i 0-1", "i 0-1") == 0.0 and math.isinf(regress.deviation("i 0-1", "i 1-2"))
    assert regress.deviation(3, 3) == 0.0 and math.isinf(regress.deviation(3, 4))
    assert regress.deviation(None, None) == 0.0 and math.isinf(regress.deviation(None, 1.0))
    assert regress.deviation([600.0, 610.0], [605.0, 620.0]) == 0.0
    assert regress.deviation([600.0, 610.0], [611.0, 620.0]) == pytest.approx(1.0 / 605.0)
    assert regress.compute.__doc__ and "(info) " in regress.compute.__doc__


def test_every_study_has_a_record():
    """Every paper study (the files ``studies/run_all.py`` runs) has a regression record."""
    from studies import run_all

    studies = {p.stem for pat in run_all.PATTERNS for p in (Path(regress.ROOT) / "studies").glob(pat)
               if getattr(run_all.load(p), "HAS_QUICK", True)}   # full-model diagnostics have no quick record
    assert studies <= set(regress.STUDIES), f"studies without a regression entry: {studies - set(regress.STUDIES)}"
    missing = [n for n in regress.STUDIES if not regress.record_path(n).exists()]
    assert not missing, f"no record for {missing}: run `make regression-update`"


def test_summary_diff_reports_exactly_the_rows_that_moved(tmp_path, capsys):
    """``tests.regression.summary_diff`` (what a rerun changed): the committed full summary against itself
    differs nowhere; with one number moved by 1e-6, one bracket end by 1e-12 (below rtol) and one row
    removed, it names exactly the moved and the removed row."""
    import copy
    import json

    from tests.regression import summary_diff

    path = Path(__file__).resolve().parents[1] / "studies" / "summary_full.json"
    d = json.loads(path.read_text())
    mod = copy.deepcopy(d)
    numbers = [(s, r) for s in mod["studies"] for r in s["summary"]
               if isinstance(r[1], float) and r[1] != 0.0 and not r[0].startswith(regress.INFO_PREFIX)]
    brackets = [(s, r) for s in mod["studies"] for r in s["summary"]
                if regress.kind(regress._plain(r[1])) == "bracket" and not r[0].startswith(regress.INFO_PREFIX)]
    (s1, r1), (s2, r2), (s3, r3) = numbers[0], brackets[0], numbers[-1]
    r1[1] *= 1 + 1e-6
    r2[1] = [r2[1][0] * (1 + 1e-12), r2[1][1]]
    s3["summary"].remove(r3)
    new = tmp_path / "new.json"
    new.write_text(json.dumps(mod))
    assert summary_diff.main([str(path), str(path)]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("0 of ")
    summary_diff.main([str(path), str(new)])
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith("2 of "), out
    named = sorted(line.split(" | ")[1] for line in out[:-1])
    assert named == sorted([r1[0], r3[0]]), named
