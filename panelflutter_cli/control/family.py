"""The initial-condition family of one lambda through the closed loop: the one place it is run.

:func:`evaluate_family` is the lambda_max protocol's evaluation of a lambda
(:mod:`panelflutter_cli.control.lambda_max`) and the Monte Carlo's evaluation of a sample
(``flutter robust``): given the open-loop family (:meth:`panelflutter_cli.dynamics.open_loop.OpenLoopLCO.family`)

* open loop diverged: the point is ``"open-loop diverged"`` (no run; neither pass nor failure);
* open loop decayed: ``"suppressed"`` without a run (no LCO to suppress);
* the design (called once, only where there are runs to do) fails: ``"no design"``, its message the cause;
* else each initial condition ``phase0`` .. ``phase3``, ``small`` in order: a closed-loop run from
  its state (:func:`panelflutter_cli.control.closedloop.simulate`, the estimator from zero at
  t = 0 of the run, control on at ``config.control_on``, horizon ``config.duration``), classified
  by :func:`panelflutter_cli.control.suppression.classify_run` (with noise: its noisy
  classification), up to the first failing run; the rest are recorded as not run. A run
  ``"decaying slowly"`` is run again from the same start over ``config.confirm_duration`` when that
  is longer than the horizon, and its outcome is the confirmed one
  (:func:`panelflutter_cli.control.suppression.confirm_slow_decay`: a decay that does not hold over
  the longer horizon is ``"persistent"``, a failure).

:func:`twin_check` runs the failing run of a point again from its start moved by round-off and
says whether its failure class is a result (:mod:`panelflutter_cli.control.class_check`).

The runs may go to worker processes in batches of ``batch`` (``run_batch``: the caller's parallel
dispatch), in initial-condition order, and the runs after the first failing one are dropped, so the
point does not depend on ``batch``. With ``noise`` every run draws its sequences (in
initial-condition order) before it runs.
"""
from __future__ import annotations

from typing import Callable

from panelflutter_cli.control.class_check import ClassCheck, check_class, failing_run, twin_state
from panelflutter_cli.control.closedloop import simulate
from panelflutter_cli.control.config import ClosedLoopConfig, Flight
from panelflutter_cli.control.suppression import (MapPoint, Outcome, RunOutcome, classify_run, confirm_slow_decay,
                                                  map_point)
from panelflutter_cli.dynamics.open_loop import IC_NAMES, OpenLoop, OpenLoopStart
from panelflutter_cli.errors import NumericalError

__all__ = ["DECAYED_DETAIL", "evaluate_family", "run_start", "serial", "twin_check"]

#: Detail of a lambda whose open loop decays.
DECAYED_DETAIL = "open-loop response decays (no LCO): suppressed without simulation"


def run_start(model, flight: Flight, config: ClosedLoopConfig, ic: str, x0, design, truth=None, noise=None,
              noise_tol: float | None = None, families=None) -> RunOutcome:
    """One run of the family from ``x0`` (a task a worker can run), classified; a "decaying slowly"
    run is confirmed over ``config.confirm_duration`` (module docstring). ``families``: the family
    report of ``model`` that names the family of a persisting response."""
    sim = simulate(model, flight, config, x0, design=design, truth=truth, noise=noise)
    r = classify_run(ic, sim, config.wmax_tol, noise_tol if noise is not None else None, config.slow_decay_max_s,
                     config.v_max, families, model)
    if r.outcome == Outcome.DECAYING_SLOWLY and config.confirm_duration > config.duration:
        longer = config.with_horizon(config.confirm_duration)
        again = simulate(model, flight, longer, x0, design=design, truth=truth)
        r = confirm_slow_decay(r, classify_run(ic, again, longer.wmax_tol, None, longer.slow_decay_max_s,
                                               longer.v_max, families, model))
    return r


def serial(fn, arg_tuples) -> list:
    """Run ``fn(*args)`` for each tuple, in this process, in order."""
    return [fn(*a) for a in arg_tuples]


def evaluate_family(model, flight: Flight, config: ClosedLoopConfig, start: OpenLoopStart,
                    design: Callable[[], object], *, truth=None, noise: Callable[[], tuple] | None = None,
                    noise_tol: float | None = None, batch: int = 1, run_batch=serial, families=None) -> MapPoint:
    """The :class:`panelflutter_cli.control.suppression.MapPoint` of the family ``start`` at ``flight`` (module docstring).

    Parameters
    ----------
    model : ModalModel
        The design model.
    flight : Flight
        The flight condition of the runs (lambda, the measured yaw of the design, ca).
    config : ClosedLoopConfig
        The loop; ``config.duration`` is the horizon (the re-check horizon: :meth:`ClosedLoopConfig.with_horizon`).
    start : OpenLoopStart
        The initial-condition family.
    design : callable() -> ControllerDesign
        The gains (NumericalError: no design).
    truth : panelflutter_cli.control.mismatch.TruePlant, optional
        The simulated plant when it is not the design model.
    noise : callable() -> (vy, fb), optional
        Draws one run's sensor and process noise (:func:`panelflutter_cli.control.noise.sequences`).
    noise_tol : float, optional
        W_max/h criterion of a noisy run.
    batch : int
        Runs per call of ``run_batch``.
    run_batch : callable(fn, list of argument tuples) -> list
        Runs a batch in order (:func:`serial` by default; the stages pass their parallel dispatch).
    families : panelflutter_cli.control.families.FamilyReport, optional
        The symmetry families of ``model``: a persisting response is reported with its family.
    """
    lam, horizon = flight.lam, config.duration
    if start.open_loop == OpenLoop.DIVERGED:
        return map_point(lam, start.open_loop, (), IC_NAMES, horizon, Outcome.OPEN_LOOP_DIVERGED, start.message)
    if start.open_loop == OpenLoop.DECAYED:
        return map_point(lam, start.open_loop, (), IC_NAMES, horizon, Outcome.SUPPRESSED, DECAYED_DETAIL)
    try:
        gains = design()
    except NumericalError as exc:
        return map_point(lam, start.open_loop, (), IC_NAMES, horizon, Outcome.NO_DESIGN, str(exc))
    runs: list[RunOutcome] = []
    states, b = list(start.states), max(1, int(batch))
    for i in range(0, len(states), b):
        args = [(model, flight, config, name, x0, gains, truth, None if noise is None else noise(), noise_tol, families)
                for name, x0 in states[i:i + b]]
        for r in run_batch(run_start, args):
            runs.append(r)
            if r.outcome.failure:
                break
        if runs[-1].outcome.failure:
            break
    return map_point(lam, start.open_loop, tuple(runs), tuple(IC_NAMES[len(runs):]), horizon)


def twin_check(model, flight: Flight, config: ClosedLoopConfig, start: OpenLoopStart, point: MapPoint,
               design: Callable[[], object], *, truth=None, families=None) -> ClassCheck | None:
    """The :class:`panelflutter_cli.control.class_check.ClassCheck` of the failing run of ``point`` (the
    family ``start`` at ``flight`` over ``config.duration``, :func:`evaluate_family` without noise): that
    run again from :func:`panelflutter_cli.control.class_check.twin_state` of its start, classified the
    same way (a slow decay confirmed alike). None when no run of ``point`` failed (a pass, "no design",
    no run)."""
    run = failing_run(point)
    if run is None:
        return None
    x0 = dict(start.states)[run.ic]
    twin = run_start(model, flight, config, run.ic, twin_state(x0), design(), truth, None, None, families)
    return check_class(run, twin, config.dt)
