"""The lambda_max search: the largest dynamic pressure at which a controller suppresses the LCO.

Pure: the verdict at one lambda comes from a callable ``verdict(lam) -> record`` (any object with
``lam`` and ``suppressed``), so the same search runs on closed-loop simulations
(:mod:`panelflutter_cli.stages.control`) and on synthetic suppression functions
(tests/test_lambda_max_search.py).

Algorithm: start at 1.1 lambda_cr (or at the given bracket ``search_lambda``), multiply lambda by
:data:`GRID_FACTOR` until the LCO is not suppressed, then bisect to ``search_tol``. ``lambda_max`` is
the lower end of the first failing bracket (failure windows narrower than the x1.3 search grid can
be missed); ``lambda_suppressed_max`` the largest evaluated lambda that was suppressed (the two
differ when suppression is not monotone). The bracket ends are checked (suppressed at the low end,
not at the high end) and two probes at :data:`PROBES` times the first failure must fail too, else
``monotone_ok`` is False and the message names the lambdas suppressed again.

Well-posedness: near lambda_max the saturated closed-loop transient is chaotic, so the verdict at a
lambda inside the final bisection bracket can flip with round-off (another machine, another BLAS
thread count), and the bisection endpoints move by up to the search grid step. The result therefore
also carries ``grid_bracket`` = [last suppressed, first failing] lambda of the expanding grid
(1.1 lambda_cr x 1.3^k, or ``search_lambda``): its ends are fixed numbers and only the verdicts at
them, made with W_max/h far from the suppression threshold except by chance, can change.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

from panelflutter_cli.errors import NumericalError

#: Factor between the lambdas of the expanding search grid.
GRID_FACTOR = 1.3
#: The expanding search starts at this multiple of lambda_cr.
START_FACTOR = 1.1
#: Monotonicity probes, as multiples of the first failing lambda.
PROBES = (1.15, 1.3)
#: The expanding search gives up (NumericalError) beyond this lambda.
LAMBDA_LIMIT = 2e4
#: At most this many bisection steps.
MAX_BISECTIONS = 40


@dataclasses.dataclass(frozen=True)
class LambdaMaxSearch:
    """Outcome of :func:`search_lambda_max`.

    Attributes
    ----------
    lambda_max : float
        Lower end of the bisection bracket (NaN when undefined).
    bracket : tuple of float
        Bisection bracket [suppressed, not suppressed].
    grid_bracket : tuple of float
        [last suppressed, first failing] lambda of the expanding grid.
    lambda_cr : float
        Linear flutter boundary the search started from.
    monotone_ok : bool
        False when the bracket ends or the probes contradict monotone suppression.
    message : str
    history : tuple
        Every verdict record, in evaluation order.
    lambda_suppressed_max : float
        Largest evaluated suppressed lambda (NaN unless the bisection ran).
    lambda_cr_note : str or None
        Why there is no flutter boundary (only when lambda_max is undefined).
    """

    lambda_max: float
    bracket: tuple
    grid_bracket: tuple
    lambda_cr: float
    monotone_ok: bool
    message: str
    history: tuple
    lambda_suppressed_max: float = float("nan")
    lambda_cr_note: str | None = None


def search_lambda_max(verdict: Callable[[float], Any], lambda_cr: float, search_tol: float, *,
                      found: bool = True, note: str = "",
                      search_lambda: Sequence[float] | None = None) -> LambdaMaxSearch:
    """Expanding search then bisection for lambda_max (module docstring).

    Parameters
    ----------
    verdict : callable(float) -> record
        The record of one lambda; ``record.suppressed`` is the verdict.
    lambda_cr : float
        Linear flutter boundary.
    search_tol : float
        Bisection stops when the bracket is narrower than this.
    found : bool
        Whether a flutter boundary exists; without one (and without ``search_lambda``) lambda_max
        is undefined and nothing is evaluated.
    note : str
        Why there is no flutter boundary (from :class:`panelflutter_cli.dynamics.linear` results).
    search_lambda : (lo, hi), optional
        Start bracket instead of the expanding grid.

    Returns
    -------
    LambdaMaxSearch

    Raises
    ------
    NumericalError
        Suppressed up to :data:`LAMBDA_LIMIT` (no upper bracket).
    """
    history = []

    def ok(lam) -> bool:
        rec = verdict(float(lam))
        history.append(rec)
        return bool(rec.suppressed)

    def result(**kw) -> LambdaMaxSearch:
        return LambdaMaxSearch(lambda_cr=lambda_cr, history=tuple(history), **kw)

    nan = float("nan")
    if search_lambda is None and not found:
        return result(lambda_max=nan, bracket=(nan, nan), grid_bracket=(nan, nan), monotone_ok=True,
                      lambda_cr_note=note,
                      message=f"lambda_max undefined: {note}; give simulation.search_lambda to search anyway")
    if search_lambda is not None:
        lo, hi = map(float, search_lambda)
        ok_lo, ok_hi = ok(lo), ok(hi)
        if not ok_lo or ok_hi:
            msg = (f"monotonicity violated at the bracket: suppressed({lo:g}) = {ok_lo}, "
                   f"suppressed({hi:g}) = {ok_hi}")
            return result(lambda_max=hi if ok_hi else nan, bracket=(lo, hi), grid_bracket=(lo, hi),
                          monotone_ok=False, message=msg)
    else:
        lo = START_FACTOR * lambda_cr
        if not ok(lo):
            return result(lambda_max=float(lambda_cr), bracket=(float(lambda_cr), lo),
                          grid_bracket=(float(lambda_cr), lo), monotone_ok=True,
                          message="not suppressed at 1.1 lambda_cr")
        hi = lo * GRID_FACTOR
        while ok(hi):
            lo, hi = hi, hi * GRID_FACTOR
            if hi > LAMBDA_LIMIT:
                raise NumericalError("stage lambda_max: suppressed up to lambda = 2e4; no upper bracket")
    grid = (float(lo), float(hi))
    steps = 0
    while hi - lo > search_tol and steps < MAX_BISECTIONS:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        steps += 1
    msg = f"expanding search + bisection: {steps} steps, bracket width {hi - lo:.4g}"
    # the bisection assumes suppression is monotone in lambda: probe above the bracket
    again = [lam for lam in (PROBES[0] * hi, PROBES[1] * hi) if ok(lam)]
    if again:
        msg += (f"; NOT monotone: suppressed again at lambda = {', '.join(f'{x:.1f}' for x in again)} "
                f"above the first failure at {hi:.1f}")
    return result(lambda_max=lo, bracket=(lo, hi), grid_bracket=grid, monotone_ok=not again, message=msg,
                  lambda_suppressed_max=max(r.lam for r in history if r.suppressed))
