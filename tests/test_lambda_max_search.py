"""The pure lambda_max search (panelflutter_cli.control.lambda_max) on synthetic suppression functions."""
import dataclasses
import math

import pytest

from panelflutter_cli.control.lambda_max import search_lambda_max
from panelflutter_cli.errors import NumericalError


@dataclasses.dataclass(frozen=True)
class Verdict:
    lam: float
    suppressed: bool


class Counting:
    """verdict(lam) = suppressed(lam), counting the evaluations."""

    def __init__(self, suppressed):
        self.suppressed, self.lams = suppressed, []

    def __call__(self, lam):
        self.lams.append(lam)
        return Verdict(lam, bool(self.suppressed(lam)))


def test_monotone_step_is_bracketed_to_the_tolerance():
    step, lcr, tol = 873.4, 400.0, 5.0
    f = Counting(lambda lam: lam < step)
    r = search_lambda_max(f, lcr, tol)
    lo, hi = r.bracket
    assert lo < step <= hi and hi - lo <= tol and r.lambda_max == lo and r.monotone_ok
    # grid: 1.1 lambda_cr x 1.3^k, the step lies between its last suppressed and first failing point
    glo, ghi = r.grid_bracket
    k = round(math.log(glo / (1.1 * lcr)) / math.log(1.3))
    assert glo == pytest.approx(1.1 * lcr * 1.3 ** k) and ghi == pytest.approx(glo * 1.3)
    assert glo < step <= ghi and glo <= lo < hi <= ghi
    # evaluations: the grid up to the first failure, the bisection steps, the two probes
    n_grid = k + 2
    n_bisect = math.ceil(math.log2((ghi - glo) / tol))
    assert len(f.lams) == n_grid + n_bisect + 2 == len(r.history)
    assert f.lams[-2:] == [pytest.approx(1.15 * hi), pytest.approx(1.3 * hi)]
    assert r.lambda_suppressed_max == lo
    assert f"{n_bisect} steps" in r.message


def test_non_monotone_window_is_reported_with_its_lambdas():
    step, lcr, tol = 873.4, 400.0, 5.0
    # suppressed again in (990, 1020): between the grid points 966.68 and 1256.68, around the probe 1.15 hi
    f = Counting(lambda lam: lam < step or 990.0 < lam < 1020.0)
    r = search_lambda_max(f, lcr, tol)
    hi = r.bracket[1]
    assert not r.monotone_ok
    assert "NOT monotone" in r.message and f"{1.15 * hi:.1f}" in r.message and f"{1.3 * hi:.1f}" not in r.message
    assert r.lambda_suppressed_max == pytest.approx(1.15 * hi)


def test_given_bracket_violating_monotonicity():
    f = Counting(lambda lam: lam > 500.0)            # not suppressed at the low end
    r = search_lambda_max(f, 300.0, 5.0, search_lambda=(400.0, 600.0))
    assert not r.monotone_ok and r.lambda_max == 600.0 and f.lams == [400.0, 600.0]   # the high end suppressed
    assert r.message == "monotonicity violated at the bracket: suppressed(400) = False, suppressed(600) = True"


def test_given_bracket_not_suppressed_at_either_end():
    r = search_lambda_max(Counting(lambda lam: False), 300.0, 5.0, search_lambda=(400.0, 600.0))
    assert not r.monotone_ok and math.isnan(r.lambda_max)


def test_given_bracket_is_bisected():
    r = search_lambda_max(Counting(lambda lam: lam < 555.0), 300.0, 2.0, search_lambda=(400.0, 600.0))
    assert r.grid_bracket == (400.0, 600.0) and r.bracket[0] < 555.0 <= r.bracket[1]
    assert r.bracket[1] - r.bracket[0] <= 2.0 and r.monotone_ok


def test_not_suppressed_above_the_boundary():
    f = Counting(lambda lam: False)
    r = search_lambda_max(f, 400.0, 5.0)
    assert r.lambda_max == 400.0 and r.bracket == (400.0, pytest.approx(440.0)) and r.monotone_ok
    assert r.message == "not suppressed at 1.1 lambda_cr" and len(f.lams) == 1


def test_no_flutter_boundary_is_undefined_without_evaluations():
    f = Counting(lambda lam: True)
    r = search_lambda_max(f, math.inf, 5.0, found=False, note="no flutter up to lambda = 5000")
    assert math.isnan(r.lambda_max) and all(math.isnan(x) for x in r.bracket + r.grid_bracket)
    assert f.lams == [] and r.monotone_ok and r.lambda_cr_note == "no flutter up to lambda = 5000"
    assert r.message.startswith("lambda_max undefined: no flutter up to lambda = 5000")


def test_suppressed_everywhere_has_no_upper_bracket():
    with pytest.raises(NumericalError, match="no upper bracket"):
        search_lambda_max(Counting(lambda lam: True), 400.0, 5.0)
