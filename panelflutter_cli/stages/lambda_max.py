"""lambda_max stage: the protocol of :mod:`panelflutter_cli.control.lambda_max` on closed-loop simulations.

At each grid lambda (one artifact per lambda and horizon, kind ``lambda_max_point``, holding a
:class:`panelflutter_cli.control.suppression.MapPoint`, so an interrupted search resumes) the
initial-condition family of the open loop (:meth:`panelflutter_cli.dynamics.open_loop.OpenLoopLCO.family`)
runs through the closed loop by :func:`panelflutter_cli.control.family.evaluate_family`: open loop
diverged -> ``"open-loop diverged"``, excluded from the search (neither pass nor failure); decayed
-> ``"suppressed"`` without a simulation; not converged by its integration limit -> the state after
the transient and the states k T/4 later are the initial conditions, evaluated like the periodic
case (a chaotic open loop is a flight condition, never a control failure by itself); the controller
is designed once per lambda (a NumericalError is ``"no design"``); the runs ``phase0`` .. ``phase3``,
``small`` stop at the first failing one; early exit (``simulation.early_exit``) where the sampled
linear closed loop at that lambda is stable.

Gains against yaw (:data:`GAIN_KEYS`): the controller is designed by
:func:`panelflutter_cli.control.schedule.gain_design` (``robust.gains`` exact / fixed / scheduled,
``robust.fixed_yaw_deg``, ``robust.schedule_yaw_deg``, ``robust.schedule``) at the measured yaw
``aero.yaw_deg``; the flow is at ``aero.yaw_deg + robust.mismatch.yaw.bias`` (the error of the
measured yaw, as in ``flutter robust``; the other mismatch entries are the Monte Carlo's and are not
read here). lambda_cr, the grid and the open-loop initial conditions are the flow's; the simulated
plant is the model at the flow yaw (:func:`plant_for`), the EKF keeps the design's model. With
``robust.gains: exact`` and no yaw bias nothing changes (the plant is the design's model).

With ``jobs > 1`` the runs of one lambda go to loky workers (:func:`panelflutter_cli.stages.parallel.batch_runner`)
in batches of ``jobs`` in initial-condition order, and the runs after the first failing one are
dropped, so the result does not depend on ``jobs``. Every run uses the stage BLAS thread count
(:func:`panelflutter_cli.stages.base.stage_blas`). The result also carries the linear cap lambda_lin
(:func:`panelflutter_cli.control.stabilizability.linear_cap`, eigenvalues only).
"""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from panelflutter_cli.control.class_check import ClassCheck, rule_text
from panelflutter_cli.control.config import ClosedLoopConfig, Flight, require_closed_loop
from panelflutter_cli.control.design import controller_design
from panelflutter_cli.control.family import evaluate_family, serial, twin_check
from panelflutter_cli.control.lambda_max import LambdaMaxSearch, Recheck, protocol_rules, search_lambda_max
from panelflutter_cli.control.mismatch import Draw, true_plant
from panelflutter_cli.control.schedule import GainSchedule
from panelflutter_cli.control.stabilizability import linear_cap
from panelflutter_cli.control.suppression import (OUTCOME_CODES, MapPoint, Outcome, SuppressionMap,
                                                  points_datasets, slow_decay_bound)
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
from panelflutter_cli.errors import CaseError
from panelflutter_cli.progress import advance
from panelflutter_cli.stages.base import Stage, StageRun, load_or_run, stage_blas
from panelflutter_cli.stages.control import CONTROL_SECTIONS, protocol_text
from panelflutter_cli.stages.modal import MODAL, ModalResult
from panelflutter_cli.stages.parallel import batch_runner

#: The linear-cap fields of :class:`LambdaMaxResult` (and of its dict / JSON).
LINEAR_CAP_KEYS = ("lambda_lin", "lambda_lin_cause", "lambda_lin_first_failure", "lambda_lin_step")
#: Case keys of the gain choice against yaw and of the measured-yaw error (module docstring); they
#: enter the keys of the lambda_max stages.
GAIN_KEYS = ("robust.gains", "robust.fixed_yaw_deg", "robust.schedule_yaw_deg", "robust.schedule", "robust.mismatch")


def nominal_gains(case) -> bool:
    """``robust.gains: exact`` and no error of the measured yaw: the design model is the plant."""
    return case.robust.gains == "exact" and case.robust.mismatch.yaw.bias == 0.0


def flow_yaw(case) -> float:
    """The flow yaw [deg]: ``aero.yaw_deg`` (the measured yaw) plus ``robust.mismatch.yaw.bias``."""
    return float(case.aero.yaw_deg + case.robust.mismatch.yaw.bias)


def protocol(case) -> dict:
    """Every rule of the protocol (:func:`panelflutter_cli.stages.control.protocol_text` of the case,
    :func:`panelflutter_cli.control.lambda_max.protocol_rules`, initial conditions, classification,
    early exit)."""
    s = case.simulation
    return dict(protocol_text(case), **protocol_rules(s.lambda_step, s.coarse_factor, s.recheck_duration),
                initial_conditions=("phase0..phase3: the open-loop LCO state at the end of its integration and "
                                    "k T/4 later (T its period; the linear lco_period when it did not converge: "
                                    "the state after the transient, open_loop non-periodic, evaluated, never a "
                                    "failure by itself); small: 1e-6 h in every mode, zero velocity; open loop "
                                    "decayed: suppressed without simulation; open loop diverged: excluded"),
                estimator_start=("estimator from zero at switch-on (simulation.control_on), the open-loop phase "
                                 "without estimator" if case.control.estimator_start == "switch_on" else
                                 "estimator from zero at t = 0 of each run, through the open-loop phase, control on "
                                 "at simulation.control_on"),
                classification=(f"suppressed: W_max/h over the last 10% of the horizon < {s.wmax_tol:g} and not "
                                "growing there (fitted rate < 0 above W_max/h 1e-12 is not suppressed); decaying "
                                "slowly: not suppressed, fitted decay rate over the second half of the controlled "
                                "horizon > 0, W_max/h after < 0.5 W_max/h before and the decay confirmed (time "
                                f"to tolerance <= simulation.slow_decay_max_s = {slow_decay_bound(s):g} s, the "
                                "re-run over the re-check horizon suppressed or at a rate within a factor 2); "
                                "persistent: W_max/h after < 0.5 W_max/h before, not a confirmed decay (a "
                                "failure); not suppressed: the LCO held near its open-loop size or growing; "
                                "diverged: divergence guard; no design: the design failed. A lambda takes the "
                                "worst outcome of its runs, which stop at the first failing one"),
                failure_class=f"first failure's class: {rule_text()}",
                recheck_s=s.recheck_duration,
                early_exit=(("on: a run stops as suppressed when W_max/h and the scaled estimation error / "
                             "(omega_1 h) stay below 1e-3 wmax_tol for 3 LCO periods after switch-on and the "
                             "sampled linear closed loop is stable (spectral radius < 1 of the one-sample map of "
                             "control/sampled.py; LQR/EKF: the EKF about rest, steady-state discrete gain; "
                             "potential flow: the loop with the plant's and the estimator's lag states)")
                            if s.early_exit else "off"),
                search_tol="accepted, not used by the protocol",
                **({} if nominal_gains(case) else {"gains": _gains_text(case)}))


def _gains_text(case) -> str:
    rb = case.robust
    how = {"exact": "designed at the measured yaw", "fixed": f"designed at {rb.fixed_yaw_deg:g} deg",
           "scheduled": f"{rb.schedule} on the yaw grid {list(rb.schedule_yaw_deg)} deg (LQR gain; LQG also the "
                        "Kalman gain; the design model at the measured yaw)"}[rb.gains]
    return (f"robust.gains {rb.gains}: {how}; measured yaw {case.aero.yaw_deg:g} deg, flow yaw {flow_yaw(case):g} deg "
            "(lambda_cr, grid, initial conditions and plant at the flow yaw; linear cap not computed)")


def protocol_config(model, case) -> ClosedLoopConfig:
    """The closed loop of the protocol: the case's (:meth:`ClosedLoopConfig.from_case`) with its gain
    choice against yaw (:class:`panelflutter_cli.control.schedule.GainSchedule`, ``robust.gains``)."""
    return ClosedLoopConfig.from_case(case, model).replace(gains=GainSchedule.from_case(case))


def plant_for(model, flight: Flight, config: ClosedLoopConfig, case):
    """The simulated plant at ``flight.lam`` and the flow yaw (:func:`flow_yaw`) as a
    :class:`panelflutter_cli.control.mismatch.TruePlant`; None when :func:`nominal_gains` (the plant
    is then the design's model)."""
    if nominal_gains(case):
        return None
    return true_plant(model, flight.lam, flight.yaw_deg, flight.ca, config.actuators, config.sensors,
                      Draw(yaw=float(case.robust.mismatch.yaw.bias)))


def evaluate(model, case, lam: float, ol: OpenLoopLCO, config: ClosedLoopConfig, batch: int = 1,
             run_batch=serial, families=None) -> MapPoint:
    """The :class:`MapPoint` at ``lam`` over the horizon ``config.duration`` (module docstring):
    :func:`panelflutter_cli.control.family.evaluate_family` of the open-loop family at the flow yaw,
    the design at the measured yaw ``aero.yaw_deg``; ``families`` (the family report of ``model``)
    names the family of a persisting response."""
    flight = Flight(float(lam), case.aero.yaw_deg, case.aero.ca)
    return evaluate_family(model, flight, config, ol.family(lam), lambda: controller_design(model, flight, config),
                           truth=plant_for(model, flight, config, case), batch=batch, run_batch=run_batch,
                           families=families)


def _compute_point(run: StageRun, modal: ModalResult) -> MapPoint:
    o = run.options
    return evaluate(modal.model, run.case, run.params["lam"], o["ol"], o["config"].with_horizon(run.params["horizon_s"]),
                    o.get("batch", 1), o.get("run_batch", serial), o.get("families"))


LAMBDA_MAX_POINT = Stage("lambda_max_point", CONTROL_SECTIONS + GAIN_KEYS, _compute_point, MapPoint, MODAL)


@dataclasses.dataclass(frozen=True)
class LambdaMaxResult:
    """The protocol's result and the rules it ran under.

    Attributes
    ----------
    search : LambdaMaxSearch
        ``history`` holds :class:`MapPoint` records at the protocol horizon.
    protocol : dict
        :func:`protocol`.
    lambda_lin, lambda_lin_cause, lambda_lin_first_failure, lambda_lin_step : float, str, float, float
        The linear cap of :func:`panelflutter_cli.control.stabilizability.linear_cap` (last grid lambda
        with a stabilising design and a stable closed-loop linearisation), why the next grid point
        fails, that point and the grid step (NaN / the reason when there is no cap).
    first_failure_class : ClassCheck or None
        Whether the class of the first failure (its failing run at the protocol horizon) is a result
        (:mod:`panelflutter_cli.control.class_check`); None without a failing run there.
    """

    search: LambdaMaxSearch
    protocol: dict
    lambda_lin: float = float("nan")
    lambda_lin_cause: str = ""
    lambda_lin_first_failure: float = float("nan")
    lambda_lin_step: float = float("nan")
    first_failure_class: ClassCheck | None = None

    def suppression_map(self) -> SuppressionMap:
        """The evaluated lambdas, ascending, with their outcomes."""
        return SuppressionMap.from_points(self.search.history)

    def counts(self) -> dict:
        """Evaluated lambdas per outcome (every outcome, zeros included)."""
        out = dict.fromkeys(OUTCOME_CODES, 0)
        for o in self.suppression_map().outcome:
            out[o] += 1
        return out

    def slow_decay(self) -> list:
        """``{lambda, decay_rate, time_to_tol}`` of the lambdas "decaying slowly" (slowest run)."""
        pts = {p.lam: p for p in self.search.history if p.outcome == Outcome.DECAYING_SLOWLY}
        return [{"lambda": lam, "decay_rate": p.decay_rate,
                 "time_to_tol": max((r.time_to_tol for r in p.runs if not math.isnan(r.time_to_tol)),
                                    default=float("nan"))} for lam, p in sorted(pts.items())]

    def to_dict(self) -> dict:
        """``lambda_cr, protocol, lambda_suppressed_max, lambda_max, bracket, grid_bracket, monotone_ok,
        history`` (one dict per evaluated lambda), ``lambda_cr_note`` (only when lambda_max is
        undefined), ``message``, the linear cap keys, ``first_failure, first_failure_outcome,
        first_failure_class`` (:meth:`ClassCheck.to_dict`, or None), ``counts, recheck, suppression_map,
        slow_decay, persistent``."""
        s = self.search
        out = {"lambda_cr": s.lambda_cr, "protocol": self.protocol, "lambda_suppressed_max": s.lambda_suppressed_max,
               "lambda_max": s.lambda_max, "bracket": list(s.bracket), "grid_bracket": list(s.grid_bracket),
               "monotone_ok": s.monotone_ok, "history": [_history_entry(h) for h in s.history]}
        if s.lambda_cr_note is not None:
            out["lambda_cr_note"] = s.lambda_cr_note
        out["message"] = s.message
        out.update({k: getattr(self, k) for k in LINEAR_CAP_KEYS})
        ffc = self.first_failure_class
        out.update(first_failure=s.first_failure, first_failure_outcome=s.first_failure_outcome,
                   first_failure_class=ffc.to_dict() if ffc is not None else None, counts=self.counts(), recheck=[r.to_dict() for r in s.recheck],
                   suppression_map=self.suppression_map().to_json(), slow_decay=self.slow_decay(),
                   persistent=self.persistent())
        return out

    def persistent(self) -> list:
        """``{lambda, horizon_s, ic, wmax_after, frequency_hz, tail_voltage, family, decay_rate, time_to_tol}``
        of every "persistent" run, in evaluation order (the lambda_max points and the re-checks)."""
        return [{"lambda": p.lam, "horizon_s": p.horizon_s, "ic": r.ic, "wmax_after": r.wmax_after,
                 "frequency_hz": r.frequency_hz, "tail_voltage": r.tail_voltage, "family": r.family,
                 "decay_rate": r.decay_rate, "time_to_tol": r.time_to_tol}
                for p in self.search.history for r in p.runs if r.outcome == Outcome.PERSISTENT]

    def at_lambda_max(self) -> MapPoint | None:
        """The last record evaluated at ``lambda_max`` (None if it was not evaluated)."""
        at = [h for h in self.search.history if h.lam == self.search.lambda_max]
        return at[-1] if at else None

    def to_h5(self):
        hist = self.search.history
        ds = {"lam": np.array([h.lam for h in hist], float), "suppressed": np.array([h.suppressed for h in hist], bool),
              **self.suppression_map().datasets(), **points_datasets(hist)}
        points = [dataclasses.asdict(h) for h in hist]
        return ds, {"summary": json.dumps(self.to_dict(), default=float), "points": json.dumps(points, default=float),
                    "map_codes": SuppressionMap.code_table()}, None

    def headline(self) -> dict:
        """``flutter cache ls`` numbers."""
        s = self.search
        return {"lambda_max": s.lambda_max, "lambda_cr": s.lambda_cr, "lambda_suppressed_max": s.lambda_suppressed_max,
                "monotone_ok": s.monotone_ok}

    def lambda_table(self) -> list[dict]:
        """The per-lambda rows the text output prints: one per evaluated lambda (the last record of
        it at the protocol horizon), ascending: ``lambda``, ``lambda_over_lambda_cr``, ``outcome``,
        ``open_loop``, ``wmax_before``, ``wmax_after``, ``peak_voltage`` [V], ``decay_rate`` [1/s],
        ``ics_run``, ``detail``."""
        lcr = self.search.lambda_cr
        return [{"lambda": p.lam, "lambda_over_lambda_cr": p.lam / lcr if lcr else None, "outcome": p.outcome,
                 "open_loop": p.open_loop, "wmax_before": p.wmax_before, "wmax_after": p.wmax_after,
                 "peak_voltage": p.peak_voltage, "decay_rate": p.decay_rate, "ics_run": [r.ic for r in p.runs],
                 "detail": p.detail}
                for p in sorted({h.lam: h for h in self.search.history}.values(), key=lambda h: h.lam)]

    @classmethod
    def from_h5(cls, datasets, attrs) -> "LambdaMaxResult | None":
        if "points" not in attrs:
            return None
        d = json.loads(attrs["summary"])
        hist = tuple(MapPoint.from_h5({}, {"summary": json.dumps(p)}) for p in json.loads(attrs["points"]))
        search = LambdaMaxSearch(
            lambda_max=d["lambda_max"], first_failure=d["first_failure"],
            first_failure_outcome=d["first_failure_outcome"], lambda_cr=d["lambda_cr"],
            lambda_suppressed_max=d["lambda_suppressed_max"], monotone_ok=d["monotone_ok"], message=d["message"],
            history=hist, recheck=tuple(Recheck(r["lambda"], r["horizon_s"], r["outcome"]) for r in d["recheck"]),
            step=d["protocol"].get("grid_step", float("nan")), coarse=d["protocol"]["coarse_factor"],
            lambda_cr_note=d.get("lambda_cr_note"))
        ffc = d.get("first_failure_class")
        return cls(search, d["protocol"], **{k: d[k] for k in LINEAR_CAP_KEYS},
                   first_failure_class=ClassCheck.from_dict(ffc) if ffc else None)


def _history_entry(p: MapPoint) -> dict:
    return {"lam": p.lam, "suppressed": p.suppressed, "wmax_before": p.wmax_before, "wmax_after": p.wmax_after,
            "peak_voltage": p.peak_voltage, "status": p.status, "outcome": p.outcome, "open_loop": p.open_loop,
            "decay_rate": p.decay_rate, "ics_run": [r.ic for r in p.runs],
            "early_exit": bool(p.runs) and all(r.early_exit for r in p.runs)}


def find_lambda_max(model, case, progress=None, ol: OpenLoopLCO | None = None, cache_dir=None,
                    jobs: int = 1) -> LambdaMaxResult:
    """The protocol of :func:`panelflutter_cli.control.lambda_max.search_lambda_max` on the closed loop of
    ``case`` (module docstring); with ``cache_dir`` every evaluated lambda is read from or written to
    its ``lambda_max_point`` artifact; ``jobs`` loky workers run the runs of one lambda; ``ol`` the
    open-loop LCO at the flow yaw (:func:`flow_yaw`) when the caller holds it."""
    from panelflutter_cli.stages.families import case_family_report, restricted_model

    require_protocol(case)
    fam = restricted_model(model, case)           # control.family: the family's model, else the model
    model, ol = fam.model, (ol if fam.basis is None else None)
    yaw, ca, sim = flow_yaw(case), case.aero.ca, case.simulation
    modal = ModalResult(model, {})
    with stage_blas():
        ol = ol or OpenLoopLCO(model, yaw, ca, progress=progress)
        fl = flutter_boundary(model, yaw, ca)     # with potential flow: of the plant with its lag states
        config = protocol_config(model, case)
        # the symmetry families and their PBH margins: of piston theory's model (potential flow's 2n design
        # model has the same mode shapes; the names of a persisting response's family hold for both)
        families = case_family_report(case, piston_model(model), yaw) if fam.basis is None else None
        run_batch = batch_runner(jobs) if jobs > 1 else serial

        def point(lam: float, horizon: float) -> MapPoint:
            return load_or_run(LAMBDA_MAX_POINT, case, cache_dir, params={"lam": lam, "horizon_s": horizon},
                               upstream=modal, ol=ol, config=config, batch=jobs, run_batch=run_batch,
                               families=families)[0]

        def verdict(lam: float) -> MapPoint:
            h = point(lam, sim.duration)
            verdicts.append(lam)
            advance(progress, "lambda_max", len(verdicts))
            if progress:
                progress(f"lambda={lam:.1f}: {h.outcome} (open loop {h.open_loop}; W/h {h.wmax_before:.3f} -> "
                         f"{h.wmax_after:.2e}, peak {h.peak_voltage:.0f} V, runs {len(h.runs)}; {h.detail})")
            return h

        def recheck(lam: float) -> Outcome:
            h = point(lam, sim.recheck_duration)
            if progress:
                progress(f"re-check lambda={lam:.1f} ({sim.recheck_duration:g} s): {h.outcome}")
            return h.outcome

        def sensitive(lam: float) -> bool:
            c = point_class(model, case, lam, ol, config, families, point(lam, sim.duration))
            if progress and c is not None:
                progress(f"failure at lambda={lam:.1f} passes its re-check; its class at the horizon: {c.describe()}")
            return c is not None and not c.robust

        verdicts: list[float] = []
        search = search_lambda_max(verdict, fl.lambda_cr, found=fl.found, note=fl.note,
                                   search_lambda=sim.search_lambda, step=sim.lambda_step,
                                   coarse=sim.coarse_factor, recheck=recheck, recheck_s=sim.recheck_duration,
                                   sensitive=sensitive)
        cap = _linear_cap(model, case, fl, config)
        ffc = point_class(model, case, search.first_failure, ol, config, families,
                          point(search.first_failure, sim.duration) if math.isfinite(search.first_failure) else None)
        if ffc is not None and progress:
            progress(f"first failure lambda={search.first_failure:.1f}: {ffc.describe()}")
    proto = dict(protocol(case), grid_step=search.step, family=fam.describe())
    return LambdaMaxResult(search, proto, **cap, first_failure_class=ffc)


def point_class(model, case, lam: float, ol: OpenLoopLCO, config: ClosedLoopConfig, families,
                at: MapPoint | None) -> ClassCheck | None:
    """The twin check (:func:`panelflutter_cli.control.family.twin_check`) of the failing run of the
    protocol point ``at`` at ``lam`` with the loop ``config`` (its horizon); None when ``at`` is None
    or it did not fail."""
    if at is None:
        return None
    flight = Flight(float(lam), case.aero.yaw_deg, case.aero.ca)
    return twin_check(model, flight, config, ol.family(flight.lam), at,
                      lambda: controller_design(model, flight, config),
                      truth=plant_for(model, flight, config, case), families=families)


def _linear_cap(model, case, fl, config: ClosedLoopConfig) -> dict:
    """The `LINEAR_CAP_KEYS` of the case's controller (reduced-order designs per ``control.reduced_order``)."""
    nan, ctl = float("nan"), config.controller
    if not ctl.feedback or not fl.found or not nominal_gains(case):
        why = ("no controller" if not ctl.feedback else f"no flutter boundary: {fl.note}" if not fl.found else
               f"not computed for robust.gains {case.robust.gains} / a measured-yaw error (the design's plant only)")
        return dict(zip(LINEAR_CAP_KEYS, (nan, why, nan, nan)))
    cap = linear_cap(model, fl.lambda_cr, Flight(fl.lambda_cr, case.aero.yaw_deg, case.aero.ca), config)
    return dict(zip(LINEAR_CAP_KEYS, (cap.lambda_lin, cap.cause, cap.lambda_fail, cap.step)))


def require_protocol(case) -> None:
    """What the lambda_max protocol runs on (exit 2 otherwise): :func:`require_closed_loop` with the lag
    states of potential flow (every controller, every mode), and with potential flow the
    exact gains and no measured-yaw error (the mismatch plant is piston theory's)."""
    require_closed_loop(case, "the lambda_max protocol", lag_states=True)
    if case.aero.theory == "potential-flow" and not nominal_gains(case):
        raise CaseError(f"robust.gains: the lambda_max protocol with aero.theory potential-flow runs the exact gains "
                        f"with no measured-yaw error (got robust.gains {case.robust.gains}, robust.mismatch.yaw.bias "
                        f"{case.robust.mismatch.yaw.bias:g}); allowed: exact, bias 0")


def piston_model(model):
    """``model`` without its potential-flow aerodynamics (first-order piston theory's matrices)."""
    return model if model.aero is None else dataclasses.replace(model, aero=None)


def _compute(run: StageRun, modal: ModalResult) -> LambdaMaxResult:
    from panelflutter_cli.stages.aero import model_with_aero

    require_protocol(run.case)   # before the potential-flow forces are computed
    return find_lambda_max(model_with_aero(run, modal), run.case, run.progress, run.options.get("ol"), run.cache_dir,
                           run.options.get("jobs", 1))


LAMBDA_MAX = Stage("lambda_max", CONTROL_SECTIONS + GAIN_KEYS, _compute, LambdaMaxResult, MODAL)
