"""One Monte Carlo sample of ``flutter robust``: a perturbed, noisy panel through the lambda_max protocol's runs.

A sample at grid lambda index i, run j draws, from ``numpy.random.SeedSequence(robust.seed,
spawn_key=(i, j))`` (so the numbers do not depend on the worker or the order), first the mismatch
(:func:`panelflutter_cli.control.mismatch.draw`), then per initial condition the sensor and process
noise (:func:`panelflutter_cli.control.noise.sequences`). It runs the initial-condition family of the
lambda_max protocol (``phase0`` .. ``phase3``, ``small``) up to the first failing run, as
:func:`panelflutter_cli.stages.lambda_max.evaluate` does, and takes the worst outcome. The family
(:func:`initial_family`) is, with ``robust.initial_state: plant``, the open-loop LCO of the sample's
simulated plant at its own lambda and yaw (:class:`panelflutter_cli.stages.control.OpenLoopLCO` of
the perturbed model), with ``design`` the design model's at the nominal lambda; both are the design
model's family, the same arrays, when the draw is nominal. The open-loop phase before switch-on
always runs on the simulated plant. A plant whose own open loop decays (its lambda below its own
lambda_cr) has no LCO to suppress: the sample is ``suppressed`` without a run, as a decaying open
loop is in the lambda_max protocol, and its ``open_loop`` is ``decayed`` (counted per lambda as
``plant_stable_open_loop`` by the stage). Classification:

* without noise: the protocol's classification (:func:`panelflutter_cli.control.suppression.classify`);
  early exit where the case allows it and no patch failed (the sampled linear closed loop of the
  design on the simulated plant is checked);
* with noise: ``suppressed`` when W_max/h over the last 10 % of the horizon is below
  ``robust.wmax_tol`` (the residual random vibration is not a decay to rest), ``not suppressed``
  otherwise, ``diverged`` by the divergence guard; no early exit.

With no noise, no scatter, no failed patch and ``robust.gains: exact`` a sample is the
deterministic :class:`panelflutter_cli.control.suppression.MapPoint` of that lambda, bit for bit.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from panelflutter_cli.control.closedloop import simulate
from panelflutter_cli.control.early_exit import early_exit_for
from panelflutter_cli.control.mismatch import Draw, draw, true_plant
from panelflutter_cli.control.noise import NoiseLevels, sequences
from panelflutter_cli.control.statespace import design_model
from panelflutter_cli.control.suppression import FAILURES, RunOutcome, classify_run, map_point
from panelflutter_cli.stages.base import stage_blas
from panelflutter_cli.stages.control import IC_NAMES, OpenLoopLCO, OpenLoopStart


@dataclasses.dataclass(frozen=True)
class SampleSetup:
    """What every sample at one lambda shares (built once in the parent process).

    Attributes
    ----------
    lam_index : int
    model : ModalModel
        The design model.
    lam, yaw_deg, ca : float
        Nominal flight condition (the design's and the plant's before the mismatch).
    controller : str
    kw : dict
        :func:`panelflutter_cli.stages.control.sim_kwargs` of the case.
    design : ControllerDesign or None
        None: ``no_design`` holds why.
    start : OpenLoopStart
        The design model's initial-condition family at ``lam`` (no states when its open loop decays
        or diverges).
    levels : NoiseLevels
    load_acc : ndarray, shape (n,)
        ``M^-1 F`` per Pa of the uniform pressure [m/s^2/Pa].
    mismatch : panelflutter_cli.case.uncertainty.Mismatch
    dead_actuators, dead_sensor_rows : tuple of int
    seed : int
    horizon_s, control_on_s : float
    wmax_tol_noise : float
    early_ok : bool
        Early exit allowed (case setting, no noise, no failed patch).
    no_design : str
        Why there is no design (empty otherwise).
    exact_gains : bool
        ``robust.gains: exact`` (the design's model is the nominal plant's).
    initial_state : {"plant", "design"}
        ``robust.initial_state``: whose open-loop LCO the family comes from.
    """

    lam_index: int
    model: object
    lam: float
    yaw_deg: float
    ca: float
    controller: str
    kw: dict
    design: object
    start: OpenLoopStart
    levels: NoiseLevels
    load_acc: np.ndarray
    mismatch: object
    dead_actuators: tuple
    dead_sensor_rows: tuple
    seed: int
    horizon_s: float
    control_on_s: float
    wmax_tol_noise: float
    early_ok: bool
    no_design: str = ""
    exact_gains: bool = True
    initial_state: str = "plant"

    @property
    def states(self) -> tuple:
        """The design model's family: ``(name, [q, q'])`` pairs."""
        return self.start.states

    @property
    def open_loop(self) -> str:
        """The design model's open-loop status at ``lam``."""
        return self.start.open_loop


@dataclasses.dataclass(frozen=True)
class Sample:
    """One Monte Carlo sample.

    Attributes
    ----------
    lam_index, run : int
    outcome : str
        The point's outcome: the worst over its runs, or the outcome without runs.
    point : MapPoint
        The sample as a suppression-map point.
    draw : Draw
    est_rms : float
        RMS of the scaled estimation error ``||x_hat - x||`` over the last 10 % of the horizon of the
        last run, over ``omega_1 h`` [1] (nan for LQR or without runs).
    wall_s : float
        Seconds of the sample, its open-loop LCO included [s].
    wmax_open_loop : float
        Open-loop W_max/h of the LCO the family comes from [1] (0 when it decays).
    """

    lam_index: int
    run: int
    outcome: str
    point: object
    draw: Draw
    est_rms: float
    wall_s: float
    wmax_open_loop: float = float("nan")


def _noisy_outcome(ic: str, sim, tol: float) -> RunOutcome:
    """The with-noise classification of the module docstring."""
    if sim.status != "ok":
        outcome = "diverged"
    else:
        outcome = "suppressed" if sim.wmax_after < tol else "not suppressed"
    return RunOutcome(ic, outcome, float(sim.wmax_before), float(sim.wmax_after), float(sim.peak_voltage),
                      float(sim.decay_rate), float("nan"), float(sim.t_stop), bool(sim.early_exit),
                      f"{sim.message}; with noise: W_max/h after {sim.wmax_after:.3g} against {tol:g}")


def sample_rng(s: SampleSetup, j: int) -> np.random.Generator:
    """The generator of sample ``j`` at the lambda of ``s``: the mismatch is its first draw (module docstring)."""
    return np.random.default_rng(np.random.SeedSequence(s.seed, spawn_key=(s.lam_index, j)))


def initial_family(s: SampleSetup, d: Draw, truth) -> OpenLoopStart:
    """The initial-condition family of a sample with draw ``d`` and simulated plant ``truth`` (module docstring)."""
    if s.initial_state == "design" or d.nominal:
        return s.start
    return OpenLoopLCO(truth.model, truth.yaw_deg, s.ca).family(truth.lam)


def run_sample(s: SampleSetup, j: int, omega1_h: float) -> Sample:
    """Sample ``j`` at the lambda of ``s`` (module docstring); a joblib task (stage BLAS threads)."""
    import time

    t0 = time.perf_counter()
    rng = sample_rng(s, j)
    d = draw(rng, s.mismatch)
    model, kw = s.model, s.kw
    failed = bool(s.dead_actuators or s.dead_sensor_rows)
    truth = None
    if s.design is not None and (not d.nominal or failed or not s.exact_gains):
        truth = true_plant(model, s.lam, s.yaw_deg, s.ca, kw["actuators"], kw["sensors"], d, s.dead_actuators,
                           s.dead_sensor_rows)
    with stage_blas():
        start = s.start if truth is None else initial_family(s, d, truth)
    if s.design is None or not start.states:
        outcome = {"diverged": "open-loop diverged", "decayed": "suppressed"}.get(start.open_loop, "no design")
        why = s.no_design or start.open_loop
        if start is not s.start and start.open_loop == "decayed":
            why = "the simulated plant's open loop decays (its lambda below its own lambda_cr): nothing to suppress"
        pt = map_point(s.lam, start.open_loop, (), IC_NAMES, s.horizon_s, outcome, why)
        return Sample(s.lam_index, j, outcome, pt, d, float("nan"), time.perf_counter() - t0, start.amplitude)
    early = None
    if s.early_ok:
        plant = truth.ss if truth is not None else s.design.ss if kw["design_lam"] in (None, s.lam) else \
            design_model(model, s.lam, s.yaw_deg, s.ca, kw["actuators"], kw["sensors"])
        early = early_exit_for(s.design, plant, s.controller, 1.0 / kw["sample_rate_hz"], kw["wmax_tol"])
    dt = 1.0 / kw["sample_rate_hz"]
    ns = int(round(s.horizon_s / dt))
    runs, est = [], float("nan")
    with stage_blas():
        for name, x0 in start.states:
            noise = sequences(rng, s.levels, s.load_acc, dt, ns) if s.levels.any else None
            r = simulate(model, s.lam, s.yaw_deg, s.ca, controller=s.controller, duration=s.horizon_s,
                         control_on=s.control_on_s, x0=x0, design=s.design, early_exit=early, truth=truth,
                         noise=noise, **kw)
            ro = _noisy_outcome(name, r, s.wmax_tol_noise) if noise is not None else classify_run(
                name, r, kw["wmax_tol"])
            runs.append(ro)
            tail = r.t >= 0.9 * r.t_stop
            if s.controller in ("lqg", "lqr-ekf") and tail.any():
                est = float(np.sqrt(np.mean(r.est_error[tail] ** 2)) / omega1_h)
            if ro.outcome in FAILURES:
                break
    pt = map_point(s.lam, start.open_loop, tuple(runs), tuple(IC_NAMES[len(runs):]), s.horizon_s)
    return Sample(s.lam_index, j, pt.outcome, pt, d, est, time.perf_counter() - t0, start.amplitude)
