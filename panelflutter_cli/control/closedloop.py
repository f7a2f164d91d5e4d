"""Closed-loop nonlinear flutter simulation (LQR, LQG, LQR/EKF) with voltage saturation.

Protocol of :func:`simulate` (the settings are a :class:`panelflutter_cli.control.config.ClosedLoopConfig`):

* plant: the nonlinear modal equations, fixed-step RK4 in scaled coordinates with
  ``nsub`` substeps per control sample, ``nsub`` chosen so that
  ``(dt / nsub) * max|eig(A)| <= max_omega_dt`` (default 0.5);
* controller: sampled at ``sample_rate_hz`` (default 10 kHz, about 10 x the highest retained mode
  frequency of the 16-mode panel), zero-order hold, switched on at ``control_on`` (``u = 0``
  before), ``u = clip(-K x, -v_max, v_max)``; ``x`` is the true state for LQR, the estimate for
  LQG and LQR/EKF;
* estimators start from ``x_hat = 0`` (prior covariance ``I``, scaled frame) at t = 0 and run
  through the open-loop phase (``estimator_start`` t0, default), or start from zero at
  switch-on, the open-loop phase running without estimator (``switch_on``):
  LQG: the fixed-gain continuous Kalman filter, exact ZOH discretisation
  (:func:`panelflutter_cli.control.sampled.lqg_filter`; a reduced-order filter estimates only the
  observable coordinates: its model is projected on their subspace); LQR/EKF: the discrete EKF of
  :mod:`panelflutter_cli.control.ekf` (information-form update when there are more sensors than states);
* gains designed on the linear model at the simulated lambda (paper eqs. 21-33;
  :func:`panelflutter_cli.control.design.controller_design`): ``Q = blockdiag(K_L, M)``,
  ``R = r I``, ``Q_e = I`` (scaled frame by default), ``R_e = diag(C C^T)`` by default;
* the simulated plant: :func:`panelflutter_cli.control.sampled.plant_at`;
* ``W_max/h`` = max over nodes of ``|w_modes @ q| / h`` at every sample; recorded as the
  maximum over each decimation window;
* divergence guard: non-finite state or ``max|q| > 100 h`` stops the run;
* early exit (``config.early_exit``): the run stops as suppressed once W_max/h and the estimation
  error have stayed below a small level for a few LCO periods after switch-on, where the sampled
  linear closed loop is stable (:mod:`panelflutter_cli.control.early_exit`);
* aerodynamic lag states (potential flow, :meth:`ModalModel.lag_states`): the plant carries them
  (``x = [om q, q', x_a]``, RK4 substeps from the spectral radius of the augmented matrix), the LQR
  acts on them or not (``control.lag_design``), and the estimators (LQG, LQR/EKF) estimate them:
  their model is the design model with the same lag states (``ControllerDesign.lag``; the EKF's
  covariance transition in :func:`panelflutter_cli.control.ekf.covariance_substeps` substeps).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from panelflutter_cli.control.config import ClosedLoopConfig, Controller, EstimatorStart, Flight
from panelflutter_cli.control.design import ControllerDesign, controller_design, pad_columns, pad_noise
from panelflutter_cli.control.early_exit import EarlyExit, early_exit_for
from panelflutter_cli.control.ekf import build_plant, covariance_substeps
from panelflutter_cli.control.loop import LoopArgs, LoopResult, RunStatus, run_loop
from panelflutter_cli.control.sampled import estimator_model, lqg_filter, plant_at, substeps
from panelflutter_cli.dynamics.linear import lco_period
from panelflutter_cli.interrupt import kernel_call
from panelflutter_cli.rom.model import ModalModel

__all__ = ["SimResult", "decay_rate", "initial_state", "simulate"]


@dataclass(frozen=True)
class SimResult:
    """Time histories and verdict of one closed-loop run.

    Attributes
    ----------
    t : ndarray, shape (nr,)
        Record times [s] (start of each decimation window).
    q : ndarray, shape (nr, n)
        Modal displacements [m] at the record times.
    voltages : ndarray, shape (nr, m)
        Applied (saturated) voltages [V].
    est_error : ndarray, shape (nr,)
        ``||x_hat - x||`` in scaled coordinates [m/s] (0 without estimator).
    wmax_h : ndarray, shape (nr,)
        ``W_max/h`` over each decimation window (max over nodes and samples).
    status : RunStatus
        Completed, diverged, or stopped early as suppressed.
    message : str
    t_stop : float
        Time reached [s].
    x_stop : ndarray, shape (2n,)
        Physical state ``[q, q']`` at `t_stop`.
    suppressed : bool
        Completed with `wmax_after` < ``wmax_tol``, or an early exit.
    wmax_before : float
        ``W_max/h`` over the last LCO period before `control_on`.
    wmax_after : float
        ``W_max/h`` over the last 10 % of the horizon (inf if diverged; over the calm window of an
        early exit).
    peak_voltage : float
        Largest applied ``|V|`` [V].
    saturated_fraction : float
        Fraction of controlled samples with some actuator at the limit.
    wall_s : float
    controller : Controller
    control_on : float
        Switch-on time [s].
    omega1_h : float
        ``omega_1 h`` [m/s], the scale of the relative estimation error (lowest retained mode).
    protocol : dict
        Sample rate, substeps, switch-on time, horizon, criterion, design residuals (a record for
        the outputs).
    decay_rate : float
        Fitted exponential decay rate of W_max/h [1/s] over the second half of the controlled
        horizon (see :func:`decay_rate`); positive when the response decays, nan if diverged.
        Unlike peaks of the saturated transient it is set by the slowest closed-loop mode once
        the response is small, so it is a smooth function of the model for suppressed runs.
        After an early exit the window is the second half of [control_on, t_stop].
    """

    t: np.ndarray
    q: np.ndarray
    voltages: np.ndarray
    est_error: np.ndarray
    wmax_h: np.ndarray
    status: RunStatus
    message: str
    t_stop: float
    x_stop: np.ndarray
    suppressed: bool
    wmax_before: float
    wmax_after: float
    peak_voltage: float
    saturated_fraction: float
    wall_s: float
    controller: Controller
    control_on: float
    omega1_h: float
    protocol: dict = field(default_factory=dict)
    decay_rate: float = float("nan")

    @property
    def early_exit(self) -> bool:
        """The run stopped early as suppressed (`t_stop` < horizon)."""
        return self.status == RunStatus.EARLY_EXIT

    @property
    def diverged(self) -> bool:
        """The divergence guard stopped the run."""
        return self.status == RunStatus.DIVERGED


def decay_rate(t: np.ndarray, wmax_h: np.ndarray, t_from: float) -> float:
    """Exponential decay rate of W_max/h [1/s]: minus the least-squares slope of ``ln(W_max/h)``
    against t over the records with ``t >= t_from`` (and W_max/h > 0).

    Parameters
    ----------
    t : ndarray, shape (nr,)
        Record times [s].
    wmax_h : ndarray, shape (nr,)
        W_max/h per record window.
    t_from : float
        Start of the fit window [s].

    Returns
    -------
    float
        Positive for a decaying response; nan with fewer than 3 usable records.
    """
    sel = (np.asarray(t) >= t_from) & (np.asarray(wmax_h) > 0) & np.isfinite(wmax_h)
    if sel.sum() < 3:
        return float("nan")
    slope = np.polyfit(np.asarray(t)[sel], np.log(np.asarray(wmax_h)[sel]), 1)[0]
    return float(-slope)


def initial_state(x0, n: int, h: float) -> np.ndarray:
    """The physical start state ``[q, q']`` (2n,): ``x0`` as given, ``q`` (n,) with ``q' = 0``, or by
    default ``q_1 = 0.01 h``."""
    if x0 is None:
        xp = np.zeros(2 * n)
        xp[0] = 0.01 * h
        return xp
    xp = np.asarray(x0, dtype=float).ravel()
    if xp.size == n:
        xp = np.concatenate([xp, np.zeros(n)])
    if xp.size != 2 * n:
        raise ValueError(f"`x0` must have {n} or {2 * n} entries, got {xp.size}.")
    return xp


def _start_state(plant_ss, lag, x0, n: int, h: float) -> tuple:
    """The loop's start state (scaled ``[om q, q']``, then the lag states ``lag``) and the matrix whose
    spectral radius sets the RK4 substeps (None: ``plant_ss.A``). ``x0`` may carry the lag states
    after its 2n structural entries (an open-loop state of a potential-flow model); else they start
    at rest."""
    if not lag.size:
        return plant_ss.to_scaled(initial_state(x0, n, h)), None
    xa = np.zeros(lag.size)
    if x0 is not None and np.asarray(x0).size == 2 * n + lag.size:
        x0 = np.asarray(x0, dtype=float).ravel()
        x0, xa = x0[:2 * n], x0[2 * n:].copy()
    xs = np.concatenate([plant_ss.to_scaled(initial_state(x0, n, h)), xa])
    return xs, plant_ss.with_lag(lag)[0]


def _loop_args(model: ModalModel, config: ClosedLoopConfig, design: ControllerDesign, plant_ss, h: float,
               early: EarlyExit | None, period: float, noise, A_run=None, N: int | None = None) -> LoopArgs:
    """The :class:`LoopArgs` of a run: discretised filter, EKF noise, early-exit bounds, noise; ``N`` the
    loop's state size (2n, or 2n + n_a with the plant's lag states; the estimator's state is the same)."""
    N = 2 * model.n if N is None else N
    c = np.ascontiguousarray
    ss, dt = design.ss, config.dt
    Ce = pad_columns(design.estimator_matrices[2], N)   # the estimator's output matrix on its whole state
    F, Gu, Gy = np.eye(N), np.zeros((N, ss.B.shape[1])), np.zeros((N, ss.C.shape[0]))
    if config.controller is Controller.LQG:
        F, Gu, Gy = lqg_filter(design, dt)
    Rd = design.Re / dt
    CtRi = c(np.linalg.solve(Rd, Ce).T)
    CtRiC = c(0.5 * (CtRi @ Ce + (CtRi @ Ce).T))
    ee_w = 0.0 if early is None else early.level
    args = LoopArgs(ctrl=int(config.controller), ns=int(round(config.duration / dt)),
                    nsub=substeps(plant_ss.A if A_run is None else A_run, dt, config.max_omega_dt), k_on=int(round(config.control_on / dt)),
                    rec=int(config.record_every), dt=dt, K=c(design.K), vmax=float(config.v_max), C=c(Ce),
                    Qd=c(pad_noise(design.Qe, N) * dt), Rd=c(Rd), mode=int(config.linearization),
                    info=bool(Ce.shape[0] > N),  # many sensors: information-form EKF update
                    CtRi=CtRi, CtRiC=CtRiC, F=c(F), Gu=c(Gu), Gy=c(Gy), Wh=c(model.w_modes / h), qlim=100.0 * h,
                    ee_n=0 if early is None else int(np.ceil(early.periods * period / dt)), ee_w=float(ee_w),
                    ee_e=float(ee_w * float(np.min(model.omega)) * h), Cm=c(plant_ss.C),
                    ncov=covariance_substeps(plant_ss.A if A_run is None else A_run, dt))
    if noise is not None:
        args = args._replace(noisy=True, vy=c(noise[0]), fb=c(noise[1]))
    return args


def _run_phases(x, args: LoopArgs, config: ClosedLoopConfig, pl, pe):
    """The loop in one phase, or (``switch_on``) open loop without estimator, then the estimator from
    zero at switch-on; returns the concatenated records and the last :class:`LoopResult`."""
    N, ns, k_on = x.size, args.ns, args.k_on
    k_est = k_on if config.estimator_start == EstimatorStart.SWITCH_ON and 0 < k_on < ns else 0
    phases = [(0, args._replace(ctrl=int(Controller.NONE), ns=k_est)), (k_est, args._replace(
        ns=ns - k_est, k_on=k_on - k_est, k0=k_est))] if k_est else [(0, args)]
    t, recs, peak, nsat, kend, rec = [], [], 0.0, 0, 0, args.rec
    for k0, a in phases:
        with kernel_call():
            r: LoopResult = run_loop(x, np.zeros(N), np.eye(N), pl, a, pe)   # estimate from 0, prior covariance I
        nr = (r.samples + rec - 1) // rec
        t.append((k0 + np.arange(nr) * rec) * args.dt)
        recs.append((r.q[:nr], r.voltages[:nr], r.est_error[:nr], r.wmax_h[:nr]))
        peak, nsat, kend, x = max(peak, r.peak_voltage), nsat + r.n_saturated, k0 + r.samples, r.x
        if r.status != RunStatus.COMPLETED:
            break
    Tq, Tu, Te, Tw = (np.concatenate(v) for v in zip(*recs))
    return np.concatenate(t), Tq, Tu, Te, Tw, peak, nsat, kend, RunStatus(r.status), x


def simulate(model: ModalModel, flight: Flight, config: ClosedLoopConfig, x0=None, *,
             design: ControllerDesign | None = None, truth=None, noise: tuple | None = None,
             h: float | None = None) -> SimResult:
    """Simulate the nonlinear panel with a sampled, saturated controller (module docstring).

    Parameters
    ----------
    model : ModalModel
    flight : Flight
        Dynamic pressure, yaw (the measured one, where the design is made) and ``ca`` of the plant.
    config : ClosedLoopConfig
    x0 : array_like, shape (2n,) or (n,), optional
        Initial physical state ``[q, q']`` or ``q`` (then q' = 0); default ``q_1 = 0.01 h``.
    design : ControllerDesign, optional
        Precomputed gains (must match the actuators and sensors of ``config``); default
        :func:`panelflutter_cli.control.design.controller_design`.
    truth : panelflutter_cli.control.mismatch.TruePlant, optional
        The simulated plant when it differs from the design model (mismatch, failed patches): its
        model and linear state space (same state scaling as the design); the EKF keeps the design
        model. Default: the plant is the model at ``flight.lam``.
    noise : (vy, fb), optional
        Sensor noise per sample, shape (ns, p) [sensor units], and process-noise acceleration per
        sample, shape (ns, n) [m/s^2] (:func:`panelflutter_cli.control.noise.sequences`).
    h : float, optional
        Thickness for ``W_max/h`` [m] (default ``model.h``).

    Returns
    -------
    SimResult
    """
    wall0 = time.perf_counter()
    h = float(model.h if h is None else h)
    ctrl = config.controller
    design = controller_design(model, flight, config) if design is None else design
    plant_ss = plant_at(model, flight, config, design, truth)
    plant_model = model if truth is None else truth.model
    lag = plant_model.lag_states(flight.lam, flight.yaw_deg, flight.ca)
    if ctrl.estimated and (design.lag.size if design.lag is not None else 0) != lag.size:
        raise ValueError(f"the estimator carries {0 if design.lag is None else design.lag.size} aerodynamic lag "
                         f"states, the plant {lag.size}: design and plant must share the aerodynamics")
    pl = build_plant(plant_model, plant_ss, lag=lag if lag.size else None)
    pe = pl if truth is None else build_plant(model, design.ss, lag=design.lag)
    period = lco_period(plant_ss.A)
    early = (early_exit_for(design, plant_ss, ctrl, config.dt, config.wmax_tol, estimator_model(plant_ss, design, truth),
                            plant_lag=lag) if config.early_exit else None)
    xs0, A_run = _start_state(plant_ss, lag, x0, model.n, h)
    args = _loop_args(model, config, design, plant_ss, h, early, period, noise, A_run, N=xs0.size)
    # the loop's small (2n x 2n) products lose to BLAS threading overhead: one BLAS thread here
    with threadpool_limits(limits=1, user_api="blas"):
        t, Tq, Tu, Te, Tw, peak, nsat, kend, status, xend = _run_phases(np.ascontiguousarray(xs0), args, config,
                                                                         pl, pe)
    dt, rec, control_on, duration = config.dt, config.record_every, config.control_on, config.duration
    t_stop = kend * dt
    before = (t < control_on) & (t >= control_on - period - rec * dt)
    wmax_before = float(Tw[before].max()) if before.any() else float("nan")
    if status == RunStatus.EARLY_EXIT:
        wmax_after = float(Tw[t >= t_stop - args.ee_n * dt].max())
        message = (f"stopped early at t = {t_stop:.6g} s: W_max/h and the estimation error below "
                   f"{early.level:.3g} for {early.periods:g} LCO periods (sampled closed loop spectral radius "
                   f"{early.radius:.6f})")
    elif status == RunStatus.COMPLETED:
        after = t >= 0.9 * duration
        wmax_after = float(Tw[after].max()) if after.any() else float(Tw[-1])
        message = "completed"
    else:
        wmax_after = float("inf")
        message = f"diverged at t = {t_stop:.6g} s (non-finite state or max|q| > 100 h)"
    n_ctrl = max(kend - args.k_on, 0)
    ss = design.ss
    protocol = dict(controller=ctrl.label, lam=float(flight.lam), yaw_deg=float(flight.yaw_deg), ca=float(flight.ca),
                    design_lam=float(ss.lam), sample_rate_hz=float(config.sample_rate_hz), rk4_substeps=args.nsub,
                    control_on_s=float(control_on), duration_s=float(duration), v_max=float(config.v_max),
                    criterion=f"W_max/h over last 10% of horizon < {config.wmax_tol:g}",
                    decay_rate_window="second half of [control_on, duration], LSQ fit of ln(W_max/h)",
                    wmax_before_window_s=period, r=float(config.r), linearization=config.linearization.name.lower(),
                    noise_frame=config.noise_frame, re_mode=config.re_mode, re_scale=float(config.re_scale),
                    Q_kind=ss.Q_kind, estimator_start=config.estimator_start.value,
                    lqr_residual=design.lqr_residual, kalman_residual=design.kalman_residual,
                    design="reduced-order" if design.reduced else "full",
                    left_out=[lo.describe() for lo in design.left_out],
                    **({} if early is None else {"early_exit": dataclasses.asdict(early)}))
    fit_end = t_stop if status == RunStatus.EARLY_EXIT else duration
    return SimResult(
        t=t, q=Tq, voltages=Tu, est_error=Te, wmax_h=Tw, status=status, message=message,
        t_stop=t_stop, x_stop=np.concatenate([plant_ss.from_scaled(xend[:2 * model.n]), xend[2 * model.n:]]),
        suppressed=bool(status == RunStatus.EARLY_EXIT or (status == RunStatus.COMPLETED
                                                            and wmax_after < config.wmax_tol)),
        wmax_before=wmax_before, wmax_after=wmax_after, peak_voltage=float(peak),
        saturated_fraction=float(nsat / n_ctrl) if n_ctrl else 0.0, wall_s=time.perf_counter() - wall0,
        controller=ctrl, control_on=float(control_on), omega1_h=float(np.min(model.omega)) * h, protocol=protocol,
        decay_rate=(decay_rate(t, Tw, control_on + 0.5 * (fit_end - control_on))
                    if status != RunStatus.DIVERGED else float("nan")))
