"""CI regression: the quick run of every paper study reproduces its stored headline numbers.

Records live in ``tests/regression/<study>.json`` (``make regression-update`` rewrites them and
prints the differences). A change beyond a record's ``rel_tol`` fails here with the list of
quantities that moved.
"""
import pytest

from tests.regression import regress

CASES = [n for n in regress.STUDIES if regress.record_path(n).exists()]


@pytest.mark.parametrize("name", CASES)
def test_study_matches_record(name):
    rec = regress.load(name)
    got = regress.compute(name)
    diff = regress.differences(rec["values"], got, rec["rel_tol"])
    assert not diff, f"{name} moved:\n" + "\n".join(diff)


def test_every_study_has_a_record():
    from pathlib import Path
    studies = {p.stem for p in (Path(regress.ROOT) / "studies").glob("*.py")} - {"common", "run_all", "__init__"}
    assert studies <= set(regress.STUDIES), f"studies without a regression entry: {studies - set(regress.STUDIES)}"
    missing = [n for n in regress.STUDIES if not regress.record_path(n).exists()]
    assert not missing, f"no record for {missing}: run `make regression-update`"
