"""``robust`` stage: Monte Carlo of the closed loop per lambda under noise, mismatch and failed patches.

Per grid lambda ``robust.lambda_ratio x lambda_cr`` (lambda_cr of the design model at the case's
yaw) ``robust.runs`` samples (:mod:`panelflutter_cli.stages.robust_runs`), each seeded from
``(robust.seed, lambda index, run)``: the numbers do not depend on ``--jobs`` or the backend. The
samples run in this process (``jobs = 1``), on joblib loky workers, or on Dask (``sweep.backend`` /
``sweep.scheduler`` or the CLI options), as the sweep dispatches its points
(:func:`panelflutter_cli.stages.sweep.dispatch_calls`). One artifact (kind ``robust``) per case.
The estimator is designed with the stated noise intensities when the case states any
(:func:`panelflutter_cli.control.noise.estimator_intensities`), else with paper eq. 33.
"""
from __future__ import annotations

import dataclasses
import json
import time

import numpy as np

from panelflutter_cli.control.config import Flight
from panelflutter_cli.control.design import controller_design
from panelflutter_cli.control.mismatch import PARAMETERS
from panelflutter_cli.control.noise import NoiseLevels, estimator_intensities, pressure_load
from panelflutter_cli.control.robust_stats import PERCENTILES, interval, last_passing, percentiles, runs_needed
from panelflutter_cli.control.statespace import design_model
from panelflutter_cli.control.suppression import OPEN_LOOP_CODES, OUTCOME_CODES
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.lco_time import OpenLoop
from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
from panelflutter_cli.errors import CaseError, NumericalError
from panelflutter_cli.stages.base import Stage, StageRun, stage_blas
from panelflutter_cli.stages.control import CONTROL_SECTIONS
from panelflutter_cli.stages.lambda_max import protocol_config
from panelflutter_cli.stages.modal import MODAL
from panelflutter_cli.stages.parallel import dispatch_calls
from panelflutter_cli.stages.robust_runs import SampleSetup, run_sample

#: Per-run arrays of the artifact, shape (k lambdas, N runs): name -> units.
RUN_UNITS = {"outcome": "1", "suppressed": "1", "wmax_before": "1", "wmax_after": "1", "peak_voltage": "V",
             "decay_rate": "1/s", "est_error_rms": "1", "wall_s": "s", "open_loop": "1", "wmax_open_loop": "1",
             **{f"draw_{k}": ("deg" if k == "yaw" else "1") for k in PARAMETERS}}
#: Per-lambda arrays: name -> units.
LAMBDA_UNITS = {"lambda": "1", "lambda_ratio": "1", "p_suppressed": "1", "ci_low": "1", "ci_high": "1",
                "wmax_after_percentiles": "1", "peak_voltage_percentiles": "V", "percentiles": "%",
                "plant_stable_open_loop": "1"}


@dataclasses.dataclass(frozen=True)
class RobustResult:
    """Monte Carlo outcome per lambda (arrays (k,) per lambda, (k, N) per run).

    Attributes
    ----------
    arrays : dict of str -> ndarray
        :data:`RUN_UNITS` and :data:`LAMBDA_UNITS` names.
    summary : dict
        Scalars, the protocol and the statistics' rules (:meth:`to_json`).
    """

    arrays: dict
    summary: dict

    def to_json(self) -> dict:
        per_lam = {k: self.arrays[k].tolist() for k in LAMBDA_UNITS}
        counts = [{o: int(np.sum(row == c)) for o, c in OUTCOME_CODES.items() if np.any(row == c)}
                  for row in self.arrays["outcome"]]
        est = self.arrays["est_error_rms"]
        med = [float(np.nanmedian(r)) if np.isfinite(r).any() else float("nan") for r in est]
        return dict(self.summary, **per_lam, outcome_counts=counts, est_error_rms_median=med)

    def headline(self) -> dict:
        """``flutter cache ls`` numbers: runs per lambda, the lambda_max at the stated confidence."""
        return {k: self.summary.get(k) for k in ("controller", "yaw_deg", "runs", "lambda_max_p", "lambda_max_lcb")}

    def to_h5(self):
        units = dict(RUN_UNITS, **LAMBDA_UNITS)
        return dict(self.arrays), {"summary": json.dumps(self.summary, default=float),
                                   "units": json.dumps(units), "outcome_codes": json.dumps(OUTCOME_CODES)}, None

    @classmethod
    def from_h5(cls, datasets, attrs) -> "RobustResult | None":
        if "units" not in attrs or any(k not in datasets for k in RUN_UNITS):
            return None
        return cls({k: np.asarray(v) for k, v in datasets.items()}, json.loads(attrs["summary"]))


def _levels(case, model, ss, states, dt: float) -> NoiseLevels:
    rb = case.robust
    p = ss.C.shape[0]
    std = np.zeros(p)
    if rb.sensor_noise.density is not None:
        std = np.full(p, rb.sensor_noise.density * np.sqrt(0.5 / dt))
    elif rb.sensor_noise.snr_db is not None and states:
        ys = np.array([ss.C @ ss.to_scaled(x) for name, x in states if name.startswith("phase")])
        std = np.sqrt(np.mean(ys ** 2, axis=0)) * 10.0 ** (-rb.sensor_noise.snr_db / 20.0)
    return NoiseLevels(std, float(rb.pressure_noise.rms), float(rb.pressure_noise.band_hz))


def failed_indices(model, case, actuators) -> tuple[tuple, tuple]:
    """``(dead actuator patch indices, dead sensor rows)`` of the actuator patch indices ``actuators``;
    CaseError naming the field when a name is not an actuator / sensor patch of the case."""
    names = list(model.patch_names)
    act_names = [names[i] for i in actuators]
    if case.sensors.kind == "displacement":
        rows = []
    else:
        rows = list(case.sensors.patches) if case.sensors.patches is not None else act_names
    fa, fs = case.robust.failed.actuators, case.robust.failed.sensors
    for field, given, allowed in (("actuators", fa, act_names), ("sensors", fs, rows)):
        bad = [n for n in given if n not in allowed]
        if bad:
            raise CaseError(f"robust.failed.{field}: {bad} are not {field} of the case; allowed: "
                            f"{', '.join(allowed) or 'none (displacement sensors)'}")
    return tuple(names.index(n) for n in fa), tuple(rows.index(n) for n in fs)


def setups(model, case, progress=None) -> tuple[list[SampleSetup], float]:
    """The :class:`SampleSetup` of every grid lambda and lambda_cr (open-loop LCOs, designs, noise levels)."""
    rb, sim, yaw, ca = case.robust, case.simulation, case.aero.yaw_deg, case.aero.ca
    config = protocol_config(model, case)
    if not config.controller.feedback:
        raise CaseError("control.controller: robust needs a controller (lqr, lqg or lqr-ekf)")
    dt = config.dt
    if not rb.pressure_noise.band_hz < 0.5 * config.sample_rate_hz:
        raise CaseError(f"robust.pressure_noise.band_hz: {rb.pressure_noise.band_hz:g} Hz; allowed: below half the "
                        f"controller rate ({0.5 * config.sample_rate_hz:g} Hz)")
    dead_a, dead_s = failed_indices(model, case, config.actuators)
    fl = flutter_boundary(model, yaw, ca)
    if not fl.found:
        raise NumericalError(f"stage robust: no flutter boundary at yaw {yaw:g} deg ({fl.note})")
    ol = OpenLoopLCO(model, yaw, ca, progress=progress)
    load = pressure_load(model)
    out = []
    for i, ratio in enumerate(rb.lambda_ratio):
        flight = Flight(float(ratio * fl.lambda_cr), yaw, ca)
        start = ol.family(flight.lam)
        ss = design_model(model, config.design_lambda(flight.lam), yaw, ca, config.actuators, config.sensors)
        levels = _levels(case, model, ss, start.states, dt)
        cov = estimator_intensities(ss, levels, load, dt) if rb.noise_stated else None
        try:
            design, why = controller_design(model, flight, config, cov), ""
        except NumericalError as exc:
            design, why = None, str(exc)
        early = bool(sim.early_exit and rb.early_exit and not levels.any and not (dead_a or dead_s))
        out.append(SampleSetup(
            lam_index=i, model=model, flight=flight, config=config.replace(early_exit=early), design=design,
            start=start, levels=levels, load_acc=np.linalg.solve(ss.M, -load), mismatch=rb.mismatch,
            dead_actuators=dead_a, dead_sensor_rows=dead_s, seed=rb.seed, wmax_tol_noise=rb.wmax_tol or sim.wmax_tol,
            no_design=why, initial_state=rb.initial_state))
    return out, float(fl.lambda_cr)


def run_samples(sets: list[SampleSetup], runs: int, jobs: int = 1, backend: str = "loky", scheduler=None,
                progress=None) -> list:
    """Every sample, sorted by (lambda index, run)."""
    todo = [(s, j) for s in sets for j in range(runs)]
    if jobs == 1 and backend == "loky":
        gen = (run_sample(s, j) for s, j in todo)
    else:
        from joblib import delayed

        gen = dispatch_calls((delayed(run_sample)(s, j) for s, j in todo), jobs, backend, scheduler)
    got, step = [], max(1, len(todo) // 20)
    for k, smp in enumerate(gen, 1):
        got.append(smp)
        if progress and (k % step == 0 or k == len(todo)):
            progress(f"robust: {k}/{len(todo)} samples")
    return sorted(got, key=lambda x: (x.lam_index, x.run))


def assemble(case, sets, samples, lambda_cr: float, wall_s: float) -> RobustResult:
    """The :class:`RobustResult` of sorted samples."""
    rb = case.robust
    k, n = len(sets), rb.runs
    get = lambda f: np.array([f(x) for x in samples], float).reshape(k, n)  # noqa: E731
    arr = {"outcome": get(lambda x: OUTCOME_CODES[x.outcome]).astype(np.int64),
           "suppressed": get(lambda x: x.outcome.passes).astype(bool),
           "wmax_before": get(lambda x: x.point.wmax_before), "wmax_after": get(lambda x: x.point.wmax_after),
           "peak_voltage": get(lambda x: x.point.peak_voltage), "decay_rate": get(lambda x: x.point.decay_rate),
           "est_error_rms": get(lambda x: x.est_rms), "wall_s": get(lambda x: x.wall_s),
           "open_loop": get(lambda x: OPEN_LOOP_CODES[x.point.open_loop]).astype(np.int64),
           "wmax_open_loop": get(lambda x: x.wmax_open_loop),
           **{f"draw_{p}": get(lambda x, p=p: getattr(x.draw, p)) for p in PARAMETERS}}
    lam = np.array([s.lam for s in sets])
    ks = arr["suppressed"].sum(axis=1)
    ci = np.array([interval(int(c), n, rb.confidence, rb.interval) for c in ks])
    p = ks / n
    arr.update({"lambda": lam, "lambda_ratio": lam / lambda_cr, "p_suppressed": p, "ci_low": ci[:, 0],
                "ci_high": ci[:, 1], "wmax_after_percentiles": percentiles(arr["wmax_after"]),
                "peak_voltage_percentiles": percentiles(arr["peak_voltage"]), "percentiles": np.array(PERCENTILES),
                "plant_stable_open_loop": np.sum(arr["open_loop"] == OPEN_LOOP_CODES[OpenLoop.DECAYED], axis=1)})
    n_runs = int(sum(len(x.point.runs) for x in samples))
    summary = {
        "lambda_cr": lambda_cr, "yaw_deg": case.aero.yaw_deg, "controller": case.control.controller,
        "runs": n, "seed": rb.seed, "confidence": rb.confidence, "interval": rb.interval, "gains": rb.gains,
        "initial_state": rb.initial_state,
        "lambda_max_p": last_passing(lam, p >= rb.confidence),
        "lambda_max_lcb": last_passing(lam, ci[:, 0] >= rb.confidence),
        "runs_needed_for_lcb": runs_needed(rb.confidence, rb.confidence, rb.interval),
        "simulations": n_runs, "samples": k * n, "wall_s": wall_s,
        "simulations_per_s": n_runs / wall_s if wall_s > 0 else float("nan"),
        "protocol": protocol(case)}
    return RobustResult(arr, summary)


def protocol(case) -> dict:
    """The rules of the Monte Carlo as text."""
    rb = case.robust
    family = {"plant": "the open-loop LCO of the sample's simulated plant at its own lambda and yaw",
              "design": "the design model's open-loop LCO at the nominal lambda"}[rb.initial_state]
    return {"sample": "one draw of mismatch and noise through the lambda_max protocol's initial-condition family "
                      f"(phase0..phase3, small; {family}), stopping at the first failing run; the sample takes the "
                      "worst outcome",
            "plant_stable_open_loop": "samples whose initial-condition family decays in open loop (no LCO to "
                                      "suppress): counted as suppressed, their number per lambda reported",
            "seed": f"numpy SeedSequence({rb.seed}, spawn_key=(lambda index, run))",
            "classification": ("with noise: suppressed when W_max/h over the last 10% of the horizon < "
                               f"{rb.wmax_tol or case.simulation.wmax_tol:g}; without noise: the lambda_max "
                               "protocol's classes"),
            "passes": "suppressed and (confirmed) decaying slowly count as suppressed; persistent is a failure",
            "interval": f"two-sided {rb.interval} interval at level {rb.confidence:g}",
            "lambda_max_p": f"highest grid lambda up to which every grid lambda has P_hat >= {rb.confidence:g}",
            "lambda_max_lcb": f"the same with the interval's lower end >= {rb.confidence:g}",
            "estimator": ("Q_e, R_e from the stated noise (control/noise.py)" if rb.noise_stated else
                          "paper eq. 33 (Q_e = I, R_e = diag(C C^T)), no noise stated"),
            "est_error_rms": "RMS of ||x_hat - x|| (scaled state) over the last 10% of the horizon of the last run / "
                             "(omega_1 h)",
            "mismatch": "simulated plant = design model with scattered thickness, modulus, density, modal damping "
                        "(same modes, nominal piezo coupling), lambda and yaw (control/mismatch.py)",
            "gains": rb.gains, "schedule_yaw_deg": list(rb.schedule_yaw_deg), "schedule": rb.schedule,
            "fixed_yaw_deg": rb.fixed_yaw_deg, "duration_s": case.simulation.duration,
            "control_on_s": case.simulation.control_on, "v_max_V": float(case.v_max() or float("inf"))}


def _compute(run: StageRun, modal) -> RobustResult:
    t0 = time.perf_counter()
    o, case, model = run.options, run.case, modal.model
    if case.control.family != "all":
        raise CaseError(f"control.family: flutter robust runs every retained mode (got {case.control.family!r}); "
                        "allowed: all (the family-restricted protocol: flutter simulate --find-lambda-max)")
    with stage_blas():
        sets, lcr = setups(model, case, run.progress)
    samples = run_samples(sets, case.robust.runs, o.get("jobs", 1), o.get("backend") or case.sweep.backend,
                          o.get("scheduler") or case.sweep.scheduler, run.progress)
    return assemble(case, sets, samples, lcr, time.perf_counter() - t0)


ROBUST = Stage("robust", CONTROL_SECTIONS + ("robust",), _compute, RobustResult, MODAL)
