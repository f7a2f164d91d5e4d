"""Simulation stage: the closed-loop run of a case from its converged open-loop LCO (kind ``simulation``).

Protocol (stated in every output): the open-loop LCO at lambda is first converged by
:func:`panelflutter_cli.dynamics.lco_time.lco_time` (peak-amplitude criterion); the closed-loop run starts
from that state, runs open loop until ``simulation.control_on`` (the estimator runs from t = 0,
or from switch-on with ``control.estimator_start: switch_on``),
then applies the controller with |V| <= ``piezo.v_max``; the LCO counts as suppressed when
W_max/h over the last 10 % of ``simulation.duration`` is below ``simulation.wmax_tol``.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from panelflutter_cli.control.closedloop import simulate
from panelflutter_cli.control.config import ClosedLoopConfig, Flight, io_plan, require_closed_loop
from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.stages.base import Stage, StageRun, stage_blas
from panelflutter_cli.stages.modal import MODAL

#: Case sections of the closed-loop analyses (simulation, lambda_max and its points).
CONTROL_SECTIONS = ("aero", "control", "sensors", "simulation", "piezo")


def protocol_text(case) -> dict:
    """The simulation protocol of ``case`` as text and numbers (part of every output)."""
    s = case.simulation
    return {"open_loop": "LCO converged by time integration (relative change of W_max/h < 1e-4 over 3 periods); "
                         "where it does not converge within 3 s, the state after the transient",
            "control_on_s": s.control_on, "duration_s": s.duration,
            "criterion": f"W_max/h over the last 10% of the horizon < {s.wmax_tol:g}", "wmax_tol": s.wmax_tol,
            "v_max_V": float(case.v_max() or np.inf), "controller": case.control.controller,
            "sample_rate_hz": case.control.sample_rate_hz,
            **({"lag_design": ("LQR on the plant with its aerodynamic lag states (2n + n_a)"
                               if case.control.lag_design == "augmented" else
                               "LQR on the fit's instantaneous part (2n); the lag states in the plant only")}
               if case.aero.theory == "potential-flow" and case.control.controller == "lqr" else {})}


def simulation_config(model, case) -> ClosedLoopConfig:
    """The closed loop ``flutter simulate`` runs: the case's (:meth:`ClosedLoopConfig.from_case`) over the
    whole horizon (no early exit: its time histories are the output); without a controller the whole
    horizon is open loop."""
    cfg = ClosedLoopConfig.from_case(case, model).replace(early_exit=False)
    return cfg if cfg.controller.feedback else cfg.replace(control_on=cfg.duration)


def run_simulation(model, case, lam=None, progress=None, ol: OpenLoopLCO | None = None):
    """Closed-loop simulation at ``lam`` (default ``aero.lambda``) from the converged LCO (from the
    state after the transient where the open loop does not converge: :meth:`OpenLoopLCO.start`).

    Returns
    -------
    panelflutter_cli.control.closedloop.SimResult
    """
    require_closed_loop(case, "simulate", lag_states=True)
    flight = Flight(case.aero.lam if lam is None else lam, case.aero.yaw_deg, case.aero.ca)
    ol = ol or OpenLoopLCO(model, flight.yaw_deg, flight.ca, progress=progress)
    config = simulation_config(model, case)
    with stage_blas():
        x0, _ = ol.start(flight.lam)
        try:
            return simulate(model, flight, config, x0)
        except NumericalError as exc:
            raise NumericalError(f"stage simulate ({config.controller.label} design at lambda={flight.lam:.2f}): "
                                 f"{exc}") from exc


#: Protocol entries of the simulation result copied into the summary.
PROTOCOL_KEYS = ("lqr_residual", "kalman_residual", "Q_kind", "rk4_substeps", "re_mode", "design", "left_out")
#: Arrays of the simulation artifact: dataset name -> SimulationResult field.
SIM_DATASETS = {"t": "t", "q": "q", "voltages": "voltages", "est_error": "est_error", "wmax_over_h": "wmax_h"}


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """Closed-loop run at ``aero.lambda``.

    Attributes
    ----------
    controller : str
    lam : float
        Dynamic pressure lambda.
    suppressed : bool
    wmax_over_h_before, wmax_over_h_after : float
        W_max/h of the open-loop LCO and over the last 10 % of the horizon.
    peak_voltage : float
        [V].
    saturated_fraction : float
    decay_rate : float
        [1/s].
    protocol : dict
        :func:`protocol_text` plus the design residuals and integrator facts.
    t : ndarray, shape (k,)
        [s].
    q : ndarray, shape (k, n)
        Modal coordinates.
    voltages : ndarray, shape (k, p)
        [V].
    est_error : ndarray, shape (k,)
    wmax_h : ndarray, shape (k,)
        W_max/h history.
    sim_wall_s : float or None
        Seconds of the simulation (None when read from the cache).
    patch_names : tuple of str
        The actuator patch of each column of ``voltages`` (attribute ``voltage_columns``).
    verdict : dict
        The run's classification (:meth:`panelflutter_cli.control.suppression.RunOutcome.to_json`:
        ``outcome``, ``decay_rate``, ``time_to_tol``, ..., ``detail``), without the confirmation run
        of the lambda_max protocol.
    """

    controller: str
    lam: float
    suppressed: bool
    wmax_over_h_before: float
    wmax_over_h_after: float
    peak_voltage: float
    saturated_fraction: float
    decay_rate: float
    protocol: dict
    t: np.ndarray
    q: np.ndarray
    voltages: np.ndarray
    est_error: np.ndarray
    wmax_h: np.ndarray
    sim_wall_s: float | None = None
    patch_names: tuple = ()
    verdict: dict = dataclasses.field(default_factory=dict)

    def summary(self) -> dict:
        """The scalar fields under their JSON names (``lambda``, not ``lam``): ``outcome`` and
        ``time_to_tol`` from :attr:`verdict`, which is also given whole."""
        return {"controller": self.controller, "lambda": self.lam, "suppressed": self.suppressed,
                "outcome": self.verdict.get("outcome", ""), "decay_rate": self.decay_rate,
                "time_to_tol": self.verdict.get("time_to_tol", float("nan")),
                "wmax_over_h_before": self.wmax_over_h_before, "wmax_over_h_after": self.wmax_over_h_after,
                "peak_voltage": self.peak_voltage, "saturated_fraction": self.saturated_fraction,
                "protocol": self.protocol, "verdict": self.verdict}

    def record(self) -> dict:
        """The stored time histories' sampling: ``record_rate_hz`` (1 / record interval [Hz]),
        ``control_rate_hz`` (``control.sample_rate_hz``), ``decimation`` (their ratio, rounded)
        and ``decimated`` (records are the start of each window of ``decimation`` controller
        samples; ``wmax_over_h`` is the maximum over the window)."""
        dt = float(np.median(np.diff(self.t))) if self.t.size > 1 else float("nan")
        rate = round(1.0 / dt, 6) if dt > 0 else float("nan")
        ctl = float(self.protocol.get("sample_rate_hz") or float("nan"))
        factor = int(round(ctl / rate)) if np.isfinite(rate) and np.isfinite(ctl) else 1
        return {"record_rate_hz": rate, "control_rate_hz": ctl, "decimation": factor, "decimated": factor > 1}

    def headline(self) -> dict:
        """``flutter cache ls`` numbers."""
        return {"lambda": self.lam, "controller": self.controller, "suppressed": self.suppressed,
                "wmax_over_h_after": self.wmax_over_h_after, "peak_voltage": self.peak_voltage}

    def dataset_attrs(self) -> dict:
        """``patch_names`` of the ``voltages`` columns; the sampling (:meth:`record`) on ``t``."""
        return {"t": self.record(), "voltages": {"patch_names": list(self.patch_names), "axes": "time, patch"},
                "q": {"axes": "time, mode"}}

    def to_h5(self):
        ds = {name: getattr(self, f) for name, f in SIM_DATASETS.items()}
        attrs = {"summary": json.dumps(self.summary(), default=float), "voltage_columns": json.dumps(list(self.patch_names)),
                 "record": json.dumps(self.record())}
        return ds, attrs, None

    @classmethod
    def from_h5(cls, datasets, attrs) -> "SimulationResult":
        s = json.loads(attrs["summary"])
        return cls(s["controller"], s["lambda"], s["suppressed"], s["wmax_over_h_before"], s["wmax_over_h_after"],
                   s["peak_voltage"], s["saturated_fraction"], s["decay_rate"], s["protocol"],
                   **{f: datasets[name] for name, f in SIM_DATASETS.items()},
                   patch_names=tuple(json.loads(attrs.get("voltage_columns", "[]"))), verdict=s.get("verdict", {}))


def _compute_simulation(run: StageRun, modal) -> SimulationResult:
    from panelflutter_cli.control.suppression import classify_run, slow_decay_bound
    from panelflutter_cli.stages.families import case_family_report, restricted_model

    case = run.case
    run.say(f"closed loop: {case.control.controller} at lambda={case.aero.lam:g}, {case.simulation.duration:g} s "
            f"from the converged open-loop LCO")
    from panelflutter_cli.stages.aero import model_with_aero

    # potential flow: the model with its lag states (the design per control.lag_design, the lag states in the plant)
    fam = restricted_model(model_with_aero(run, modal), case)   # control.family: the family's model
    res = run_simulation(fam.model, case, progress=run.progress)
    if res.diverged:
        raise NumericalError(f"stage simulate: diverged at t = {res.t_stop:.4f} s: {res.message}")
    protocol = dict(protocol_text(case), **{k: res.protocol.get(k) for k in PROTOCOL_KEYS}, family=fam.describe())
    families = case_family_report(case, modal.model) if fam.basis is None else None
    verdict = classify_run("converged LCO", res, case.simulation.wmax_tol, None, slow_decay_bound(case.simulation),
                           float(case.v_max() or np.inf), families, fam.model).to_json()
    verdict["slow_decay_max_s"] = slow_decay_bound(case.simulation)
    return SimulationResult(case.control.controller, case.aero.lam, bool(res.suppressed), float(res.wmax_before),
                            float(res.wmax_after), float(res.peak_voltage), float(res.saturated_fraction),
                            float(res.decay_rate), protocol, res.t, fam.lift(res.q), res.voltages, res.est_error, res.wmax_h,
                            res.wall_s, tuple(modal.model.patch_names[i] for i in io_plan(modal.model, case)[0]),
                            verdict)


SIMULATION = Stage("simulation", CONTROL_SECTIONS, _compute_simulation, SimulationResult, MODAL)
