"""The pure lambda_max protocol (panelflutter_cli.control.lambda_max) on synthetic suppression functions.

The grid is lambda_k = lambda_cr (1 + 0.02 k); with lambda_cr = 400 its points are 408, 416, ...
(8 apart) and the coarse grid (factor 8) is k = 1, 9, 17, ... (64 apart).
"""
import dataclasses
import math

import pytest

from panelflutter_cli.control.lambda_max import search_lambda_max
from panelflutter_cli.errors import NumericalError

LCR = 400.0


@dataclasses.dataclass(frozen=True)
class Verdict:
    lam: float
    outcome: str


class Counting:
    """verdict(lam) = Verdict(lam, outcome(lam)), recording the evaluated lambdas."""

    def __init__(self, outcome):
        self.outcome, self.lams = outcome, []

    def __call__(self, lam):
        self.lams.append(lam)
        return Verdict(lam, self.outcome(lam))


def below(threshold, fail="not suppressed"):
    return lambda lam: "suppressed" if lam < threshold else fail


def grid(k, lcr=LCR):
    return lcr * (1 + 0.02 * k)


def test_plain_fine_scan_stops_at_the_first_failure():
    f = Counting(below(873.4))
    r = search_lambda_max(f, LCR, coarse=1)
    k = math.ceil((873.4 / LCR - 1) / 0.02)            # first grid index at or above the step: 60 (880)
    assert r.first_failure == pytest.approx(grid(k)) and r.lambda_max == pytest.approx(grid(k - 1))
    assert r.bracket == r.grid_bracket == (r.lambda_max, r.first_failure)
    assert r.first_failure_outcome == "not suppressed" and r.monotone_ok
    assert r.lambda_suppressed_max == r.lambda_max and r.step == pytest.approx(8.0)
    # every grid point up to the failure, then every point up to 1.3 x first failure (all failing)
    n_again = math.floor((1.3 * grid(k) / LCR - 1) / 0.02 + 1e-9) - k
    assert f.lams == pytest.approx([grid(j) for j in range(1, k + 1 + n_again)])


def test_coarse_to_fine_finds_the_same_first_failure_on_a_step():
    fine, coarse = Counting(below(873.4)), Counting(below(873.4))
    rf = search_lambda_max(fine, LCR, coarse=1)
    rc = search_lambda_max(coarse, LCR, coarse=8)
    assert rc.first_failure == rf.first_failure and rc.lambda_max == rf.lambda_max
    # coarse points 1, 9, ..., 57 pass, 65 fails; fine 58, 59, 60 (the first failure)
    assert coarse.lams[:10] == pytest.approx([grid(k) for k in (1, 9, 17, 25, 33, 41, 49, 57, 65, 58)])
    assert len(coarse.lams) < len(fine.lams) / 4


def test_failure_window_wider_than_the_coarse_step_is_found_by_both():
    """Failing in [700, 800) (100 wide, more than the coarse step 64), suppressed again in [800, 1000)."""
    def outcome(lam):
        return "not suppressed" if 700 <= lam < 800 or lam >= 1000 else "suppressed"

    rf = search_lambda_max(Counting(outcome), LCR, coarse=1)
    rc = search_lambda_max(Counting(outcome), LCR, coarse=8)
    assert rf.first_failure == rc.first_failure == pytest.approx(704.0)   # k = 38
    assert rf.lambda_max == rc.lambda_max == pytest.approx(696.0)
    # both see the suppression above the window (up to 1.3 x 704 = 915.2)
    assert not rf.monotone_ok and not rc.monotone_ok
    assert rf.lambda_suppressed_max == pytest.approx(912.0) and rc.lambda_suppressed_max == pytest.approx(856.0)
    assert "NOT monotone" in rc.message


def test_failure_window_narrower_than_the_coarse_step_can_be_missed():
    """The documented limitation: a window of 10 between two coarse points (592, 664) is seen by the
    fine scan only."""
    def outcome(lam):
        return "not suppressed" if 650 <= lam < 660 or lam >= 873.4 else "suppressed"

    rf = search_lambda_max(Counting(outcome), LCR, coarse=1)
    rc = search_lambda_max(Counting(outcome), LCR, coarse=8)
    assert rf.first_failure == pytest.approx(656.0)
    assert rc.first_failure == pytest.approx(880.0)


def test_recheck_that_passes_moves_the_first_failure_up():
    """At the protocol horizon [700, 720) fails, but its re-check (longer horizon) passes: the fine
    scan goes on to the next failure, which the re-check confirms; the lambda_max point is re-checked."""
    short = Counting(lambda lam: "not suppressed" if 700 <= lam < 720 or lam >= 801 else "suppressed")
    checked = []

    def recheck(lam):
        checked.append(lam)
        return "decaying slowly" if lam < 801 else "not suppressed"

    r = search_lambda_max(short, LCR, coarse=1, recheck=recheck, recheck_s=2.0)
    assert r.first_failure == pytest.approx(808.0) and r.lambda_max == pytest.approx(800.0)
    assert checked == pytest.approx([704.0, 712.0, 808.0, 800.0])
    assert [(c.lam, c.horizon_s, c.outcome) for c in r.recheck] == [
        (pytest.approx(704.0), 2.0, "decaying slowly"), (pytest.approx(712.0), 2.0, "decaying slowly"),
        (pytest.approx(808.0), 2.0, "not suppressed"), (pytest.approx(800.0), 2.0, "decaying slowly")]
    # 704 and 712 fail at the protocol horizon but lie below the confirmed first failure
    assert r.monotone_ok


def test_a_recheck_pass_over_a_failure_sensitive_to_round_off_is_not_a_pass():
    """The scan passes over a failure whose re-check passes only when the failure's class is robust (the
    twin rule): at 712 the re-check passes but the failing run is sensitive, so 712 stands as the first
    failure and lambda_max is 704 (without the rule: the scan continues to 808). The twin check runs only
    for failures whose re-check passes."""
    short = Counting(lambda lam: "not suppressed" if 712 <= lam < 720 or lam >= 801 else "suppressed")
    asked = []

    def sensitive(lam):
        asked.append(lam)
        return True

    r = search_lambda_max(short, LCR, coarse=1, recheck=lambda lam: "decaying slowly" if lam < 801 else
                          "not suppressed", recheck_s=2.0, sensitive=sensitive)
    assert r.first_failure == pytest.approx(712.0) and r.lambda_max == pytest.approx(704.0)
    assert asked == pytest.approx([712.0]) and "712.0 stands although its re-check passes" in r.message
    robust = search_lambda_max(Counting(short.outcome), LCR, coarse=1, recheck=lambda lam: "decaying slowly" if lam < 801
                               else "not suppressed", recheck_s=2.0, sensitive=lambda lam: False)
    assert robust.first_failure == pytest.approx(808.0)


def test_decaying_slowly_passes_and_open_loop_divergence_is_excluded():
    def outcome(lam):
        if 500 <= lam < 520:
            return "open-loop diverged"
        return "decaying slowly" if lam < 600 else below(873.4)(lam)

    f = Counting(outcome)
    r = search_lambda_max(f, LCR, coarse=1)
    assert r.first_failure == pytest.approx(880.0)
    excluded = [h.lam for h in r.history if h.outcome == "open-loop diverged"]
    assert excluded == pytest.approx([504.0, 512.0])       # evaluated, then passed over
    assert "open loop diverged at 504.0, 512.0 (excluded)" in r.message


def test_failure_at_k1_gives_lambda_cr():
    f = Counting(lambda lam: "diverged")
    r = search_lambda_max(f, LCR)
    assert r.lambda_max == LCR and r.first_failure == pytest.approx(408.0) and r.first_failure_outcome == "diverged"
    assert f.lams == pytest.approx([408.0, 472.0])      # then the coarse grid up to 1.3 x 408 = 530.4
    assert math.isnan(r.lambda_suppressed_max) and r.monotone_ok


def test_search_lambda_grid_runs_over_the_range_only():
    f = Counting(below(601.0))
    r = search_lambda_max(f, LCR, search_lambda=(500.0, 700.0))
    assert r.first_failure == pytest.approx(604.0) and r.lambda_max == pytest.approx(596.0)
    assert max(f.lams) <= 700.0 and min(f.lams) == 500.0
    assert f.lams[:3] == pytest.approx([500.0, 564.0, 628.0])
    everywhere = search_lambda_max(Counting(lambda lam: "suppressed"), LCR, search_lambda=(500.0, 700.0))
    assert everywhere.lambda_max == pytest.approx(700.0) and math.isnan(everywhere.first_failure)
    at_lo = search_lambda_max(Counting(lambda lam: "no design"), LCR, search_lambda=(500.0, 700.0))
    assert math.isnan(at_lo.lambda_max) and at_lo.first_failure == 500.0


def test_no_flutter_boundary_is_undefined_without_evaluations():
    f = Counting(lambda lam: "suppressed")
    r = search_lambda_max(f, math.inf, found=False, note="no flutter up to lambda = 5000")
    assert math.isnan(r.lambda_max) and all(math.isnan(x) for x in r.bracket + r.grid_bracket)
    assert f.lams == [] and r.monotone_ok and r.lambda_cr_note == "no flutter up to lambda = 5000"
    assert r.message.startswith("lambda_max undefined: no flutter up to lambda = 5000")


def test_suppressed_everywhere_has_no_failure():
    with pytest.raises(NumericalError, match="no failure"):
        search_lambda_max(Counting(lambda lam: "suppressed"), LCR)


def test_full_points_rule_is_the_protocols():
    """The portability rule of ``tests.regression.full_points`` (lambda_max passes at the horizon or at its
    re-check; the first failure fails at both) judges the protocol's own bracket as the protocol does,
    including a lambda_max point that fails at the horizon and passes its re-check (the case of three
    full-figure brackets), and it rejects a bracket whose first failure passes its re-check."""
    from tests.regression.full_points import protocol_verdicts

    lmax_fails_short = lambda lam: "persistent" if 792 <= lam < 808 or lam >= 808 else "suppressed"  # noqa: E731
    rechecked = lambda lam: "suppressed" if lam < 801 else "not suppressed"  # noqa: E731
    r = search_lambda_max(Counting(lmax_fails_short), LCR, coarse=1, recheck=rechecked, recheck_s=2.0)
    assert r.lambda_max == pytest.approx(800.0) and r.first_failure == pytest.approx(808.0)
    lams = (r.lambda_max, r.first_failure)
    out = {f"{lam!r}@{h:g}": (lmax_fails_short if h == 1.0 else rechecked)(lam) for lam in lams for h in (1.0, 2.0)}
    assert out[f"{r.lambda_max!r}@1"] == "persistent"        # fails at the horizon, passes its re-check
    assert protocol_verdicts(out, lams, (1.0, 2.0)) == (True, True)
    assert protocol_verdicts(dict(out, **{f"{r.lambda_max!r}@2": "persistent"}), lams, (1.0, 2.0))[0] is False
    assert protocol_verdicts(dict(out, **{f"{r.first_failure!r}@2": "decaying slowly"}), lams, (1.0, 2.0))[1] is False
    assert protocol_verdicts(dict(out, **{f"{r.first_failure!r}@1": "open-loop diverged"}), lams, (1.0, 2.0))[1] is False
