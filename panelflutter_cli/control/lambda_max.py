"""The lambda_max protocol: a fixed lambda grid, scanned coarse-to-fine, with the boundary re-checked.

Pure: the outcome at one lambda comes from a callable ``verdict(lam) -> record`` (any object with
``lam`` and ``outcome``, a :class:`panelflutter_cli.control.suppression.Outcome` or its name), and
the re-check from ``recheck(lam) -> outcome``, so the same protocol runs on closed-loop simulations
(:func:`panelflutter_cli.control.family.evaluate_family`, through :mod:`panelflutter_cli.stages.lambda_max`)
and on synthetic suppression functions (tests/test_lambda_max_search.py, tests/test_lambda_max_protocol.py).
The rules (also returned by :func:`protocol_rules`, part of every output):

* grid: ``lambda_k = lambda_cr (1 + step k)``, k = 1, 2, ... (``step`` = ``simulation.lambda_step``,
  a fraction of lambda_cr, default :data:`STEP`); with ``simulation.search_lambda`` [lo, hi]:
  ``lambda_k = lo + step lambda_cr k``, k = 0, 1, ... while ``lambda_k <= hi``;
* pass / failure: ``"persistent"``, ``"not suppressed"``, ``"diverged"`` and ``"no design"`` are failures;
  ``"suppressed"`` and ``"decaying slowly"`` pass; ``"open-loop diverged"`` is neither (the scan
  goes on past it);
* coarse-to-fine: first every ``coarse``-th grid point (the first grid point, then every
  ``coarse`` steps; ``simulation.coarse_factor``, default :data:`COARSE`) up to the first coarse
  failure; then the fine points between the last coarse pass and that failure, upward, until the
  first fine failure (that coarse failure when no fine point fails). A failure window narrower
  than the coarse step below the first coarse failure can be missed; ``coarse = 1`` is the plain
  fine scan;
* ``first_failure`` is that lambda; ``lambda_max`` the grid point just below it (lambda_cr itself when
  k = 1 fails; NaN when the first point of ``search_lambda`` fails);
* re-check: the first failure and the lambda_max point are re-run with the re-check horizon
  (``simulation.recheck_duration``); a first failure that passes its re-check is not the first
  failure: the fine scan continues upward from it, each new first failure re-checked the same way;
* suppressed again: above the first failure the coarse grid continues up to :data:`AGAIN_FACTOR`
  x first_failure; ``lambda_suppressed_max`` is the highest passing evaluated grid lambda and
  ``monotone_ok`` says that none passes above the first failure;
* stop: a grid lambda above :data:`LAMBDA_LIMIT` without a failure is a NumericalError; with
  ``search_lambda`` the grid ends at hi (``first_failure`` NaN when nothing fails there).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Sequence

from panelflutter_cli.control.suppression import Outcome, is_failure
from panelflutter_cli.errors import NumericalError

#: Grid step as a fraction of lambda_cr (default of ``simulation.lambda_step``).
STEP = 0.02
#: Coarse grid: every this many fine grid points (default of ``simulation.coarse_factor``).
COARSE = 8
#: Above the first failure the coarse grid runs up to this multiple of it.
AGAIN_FACTOR = 1.3
#: The scan gives up (NumericalError) beyond this lambda.
LAMBDA_LIMIT = 2e4


@dataclasses.dataclass(frozen=True)
class Recheck:
    """One re-check: lambda, horizon [s] and outcome."""

    lam: float
    horizon_s: float
    outcome: str

    def to_dict(self) -> dict:
        return {"lambda": self.lam, "horizon_s": self.horizon_s, "outcome": self.outcome}


@dataclasses.dataclass(frozen=True)
class LambdaMaxSearch:
    """Outcome of :func:`search_lambda_max`.

    Attributes
    ----------
    lambda_max : float
        Grid point just below ``first_failure`` (NaN when undefined).
    first_failure : float
        First failing grid lambda that its re-check confirms (NaN when none).
    first_failure_outcome : str
        Its outcome at the protocol horizon (empty when none).
    lambda_cr : float
    lambda_suppressed_max : float
        Highest passing evaluated grid lambda (NaN when none passes).
    monotone_ok : bool
        No evaluated lambda above ``first_failure`` passes.
    message : str
    history : tuple
        Every verdict record, in evaluation order.
    recheck : tuple of Recheck
        In evaluation order.
    step, coarse : float, int
        Grid step [lambda units] and coarse factor used.
    lambda_cr_note : str or None
        Why there is no flutter boundary (only when lambda_max is undefined).
    """

    lambda_max: float
    first_failure: float
    first_failure_outcome: str
    lambda_cr: float
    lambda_suppressed_max: float
    monotone_ok: bool
    message: str
    history: tuple
    recheck: tuple = ()
    step: float = float("nan")
    coarse: int = COARSE
    lambda_cr_note: str | None = None

    @property
    def bracket(self) -> tuple:
        """``(lambda_max, first_failure)``."""
        return (self.lambda_max, self.first_failure)

    @property
    def grid_bracket(self) -> tuple:
        """The same as :attr:`bracket` (the protocol has a single grid)."""
        return self.bracket


def protocol_rules(step: float, coarse: int, recheck_s: float) -> dict:
    """The grid, coarse-to-fine, re-check and suppressed-again rules as text (module docstring)."""
    return {"grid": f"lambda_k = lambda_cr (1 + {step:g} k), k = 1, 2, ...; with simulation.search_lambda "
                    f"[lo, hi]: lo + {step:g} lambda_cr k, k = 0, 1, ... up to hi",
            "coarse_factor": int(coarse),
            "coarse_to_fine": (f"every {coarse}-th grid point up to the first coarse failure, then the fine points "
                               "between the last coarse pass and it, upward, to the first fine failure; a failure "
                               "window narrower than the coarse step below the first coarse failure can be missed"),
            "failures": "persistent, not suppressed, diverged, no design; 'decaying slowly' passes only when "
                        "confirmed (time to the criterion <= simulation.slow_decay_max_s and, over the re-check "
                        "horizon, suppressed or a rate within a factor 2); 'open-loop diverged' is neither pass "
                        "nor failure",
            "lambda_max": "the grid point just below the first failure (lambda_cr when k = 1 fails)",
            "recheck": (f"the first failure and the lambda_max point re-run with a {recheck_s:g} s horizon; a first "
                        "failure that passes at that horizon is not one: the fine scan continues upward from it, "
                        "unless the failing run at the protocol horizon is sensitive to round-off by the twin rule "
                        "(control/class_check.py): a pass over a failure that hinges on round-off is not a pass"),
            "suppressed_again": (f"the coarse grid continues up to {AGAIN_FACTOR:g} x first_failure; "
                                 "lambda_suppressed_max = highest passing grid lambda, monotone_ok = none passes "
                                 "above first_failure"),
            "stop": f"no failure up to lambda = {LAMBDA_LIMIT:g}: error; with search_lambda the grid ends at hi"}


def _passes(rec) -> bool:
    return Outcome(rec.outcome).passes


def search_lambda_max(verdict: Callable[[float], Any], lambda_cr: float, *, found: bool = True, note: str = "",
                      search_lambda: Sequence[float] | None = None, step: float = STEP, coarse: int = COARSE,
                      recheck: Callable[[float], str] | None = None,
                      recheck_s: float = float("nan"),
                      sensitive: Callable[[float], bool] | None = None) -> LambdaMaxSearch:
    """The protocol of the module docstring.

    Parameters
    ----------
    verdict : callable(float) -> record
        ``record.lam``, ``record.outcome``.
    lambda_cr : float
        Linear flutter boundary.
    found : bool
        Whether a flutter boundary exists; without one (and without ``search_lambda``) lambda_max
        is undefined and nothing is evaluated.
    note : str
        Why there is no flutter boundary.
    search_lambda : (lo, hi), optional
        Grid range instead of the grid from lambda_cr.
    step : float
        Grid step as a fraction of lambda_cr.
    coarse : int
        Coarse factor (>= 1).
    recheck : callable(float) -> str, optional
        Outcome at the re-check horizon (none: no re-check).
    recheck_s : float
        That horizon [s] (recorded).
    sensitive : callable(float) -> bool, optional
        Whether the failure at the protocol horizon at a lambda hinges on round-off (the twin rule of
        :mod:`panelflutter_cli.control.class_check`). A failure whose re-check passes is passed over
        only when it does not: otherwise it stands (a pass that round-off decides is not a pass).

    Returns
    -------
    LambdaMaxSearch

    Raises
    ------
    NumericalError
        No failure up to :data:`LAMBDA_LIMIT`.
    """
    nan = float("nan")
    ds = step * lambda_cr
    records: dict[int, Any] = {}
    history: list = []
    checks: dict[int, str] = {}
    rechecks: list = []

    def result(**kw) -> LambdaMaxSearch:
        return LambdaMaxSearch(lambda_cr=lambda_cr, history=tuple(history), recheck=tuple(rechecks),
                               step=ds, coarse=int(coarse), **kw)

    if search_lambda is None and not found:
        return result(lambda_max=nan, first_failure=nan, first_failure_outcome="", lambda_suppressed_max=nan,
                      monotone_ok=True, lambda_cr_note=note,
                      message=f"lambda_max undefined: {note}; give simulation.search_lambda to search anyway")
    if search_lambda is None:
        k0, k_end = 1, math.inf
        grid = lambda k: float(lambda_cr * (1.0 + step * k))  # noqa: E731
    else:
        lo, hi = map(float, search_lambda)
        k0, k_end = 0, math.floor((hi - lo) / ds + 1e-9)
        grid = lambda k: float(lo + ds * k)  # noqa: E731

    def at(k: int):
        if k not in records:
            lam = grid(k)
            if lam > LAMBDA_LIMIT:
                raise NumericalError(f"stage lambda_max: suppressed up to lambda = {LAMBDA_LIMIT:g}; no failure")
            records[k] = verdict(lam)
            history.append(records[k])
        return records[k]

    def fails(k: int) -> bool:
        return is_failure(at(k).outcome)

    def scan_up(k: int) -> int | None:
        """First failing grid index from k upward (None: the range ends first)."""
        while k <= k_end:
            if fails(k):
                return k
            k += 1
        return None

    unsettled: list[float] = []

    def rechecked(k: int) -> str:
        if k not in checks:
            checks[k] = recheck(grid(k))
            rechecks.append(Recheck(grid(k), float(recheck_s), checks[k]))
        return checks[k]

    def confirmed(k: int) -> bool:
        """The failure at k stands: its re-check fails too, or it passes but the failure hinges on round-off."""
        if recheck is None or is_failure(rechecked(k)):
            return True
        if sensitive is not None and sensitive(grid(k)):
            unsettled.append(grid(k))
            return True
        return False

    last_pass, k = k0 - 1, k0
    while k <= k_end and not fails(k):
        last_pass, k = k, k + coarse
    k_ff = scan_up(last_pass + 1)
    while k_ff is not None and not confirmed(k_ff):
        k_ff = scan_up(k_ff + 1)
    if k_ff is None:
        top = grid(k_end)
        passing = [r.lam for r in records.values() if _passes(r)]
        return result(lambda_max=top, first_failure=nan, first_failure_outcome="",
                      lambda_suppressed_max=max(passing) if passing else nan, monotone_ok=True,
                      message=f"no failure on the grid of simulation.search_lambda up to {top:.1f}")
    if recheck is not None and k_ff - 1 >= k0:
        rechecked(k_ff - 1)
    ff = grid(k_ff)
    k = k0 + coarse * math.ceil((k_ff + 1 - k0) / coarse)
    while k <= k_end and grid(k) <= AGAIN_FACTOR * ff * (1 + 1e-12) and grid(k) <= LAMBDA_LIMIT:
        at(k)
        k += coarse
    again = sorted(r.lam for j, r in records.items() if j > k_ff and _passes(r))
    passing = [r.lam for r in records.values() if _passes(r)]
    lmax = grid(k_ff - 1) if k_ff >= 1 else nan
    msg = (f"grid step {step:g} lambda_cr = {ds:.4g}, coarse factor {coarse}: {len(records)} lambdas evaluated; "
           f"first failure {ff:.1f} ({records[k_ff].outcome}), lambda_max {lmax:.1f}")
    if rechecks:
        msg += "; re-checked at " + ", ".join(f"{r.lam:.1f}: {r.outcome}" for r in rechecks)
    if unsettled:
        msg += ("; the failure at " + ", ".join(f"{x:.1f}" for x in unsettled) + " stands although its re-check "
                "passes: its failing run is sensitive to round-off (twin rule)")
    excluded = sorted(r.lam for r in records.values() if r.outcome == Outcome.OPEN_LOOP_DIVERGED)
    if excluded:
        msg += f"; open loop diverged at {', '.join(f'{x:.1f}' for x in excluded)} (excluded)"
    if again:
        msg += f"; NOT monotone: suppressed again at lambda = {', '.join(f'{x:.1f}' for x in again)}"
    return result(lambda_max=lmax, first_failure=ff, first_failure_outcome=records[k_ff].outcome,
                  lambda_suppressed_max=max(passing) if passing else nan, monotone_ok=not again, message=msg)
