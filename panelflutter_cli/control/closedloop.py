"""Closed-loop nonlinear flutter simulation (LQR, LQG, LQR/EKF) with voltage saturation, and lambda_max.

Protocol of `simulate`:

* plant: the nonlinear modal equations, fixed-step RK4 in scaled coordinates with
  ``nsub`` substeps per control sample, ``nsub`` chosen so that
  ``(dt / nsub) * max|eig(A)| <= max_omega_dt`` (default 0.5);
* controller: sampled at ``sample_rate_hz`` (default 10 kHz, about 10 x the highest retained mode frequency of the 16-mode panel), zero-order hold, switched on
  at ``control_on`` (``u = 0`` before), ``u = clip(-K x, -v_max, v_max)``; ``x`` is the true
  state for ``"lqr"``, the estimate for ``"lqg"`` / ``"lqr-ekf"``;
* estimators run from t = 0 (they converge on the open-loop LCO before switch-on):
  ``"lqg"``: the fixed-gain continuous Kalman filter, exact ZOH discretisation;
  ``"lqr-ekf"``: the discrete EKF of `panelflutter_cli.control.ekf` (information-form
  update when there are more sensors than states);
* gains designed on the linear model at the simulated lambda (paper eqs. 21-33):
  ``Q = blockdiag(K_L, M)``, ``R = r I``, ``Q_e = I`` (scaled frame by default),
  ``R_e = diag(C C^T)`` by default;
* ``W_max/h`` = max over nodes of ``|w_modes @ q| / h`` at every sample; recorded as the
  maximum over each decimation window;
* divergence guard: non-finite state or ``max|q| > 100 h`` stops the run.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit, objmode
from threadpoolctl import threadpool_limits

from panelflutter_cli.interrupt import POLL_SAMPLES, poll

from panelflutter_cli.control.ekf import (DEFAULT_SAMPLE_RATE_HZ, LINEARIZATIONS, build_plant, discretize_filter,
                         ekf_predict, ekf_update, ekf_update_info, rk4_steps)
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.control.riccati import kalman, lqr, measurement_noise
from panelflutter_cli.rom.model import ModalModel
from panelflutter_cli.control.statespace import StateSpace, design_model

CONTROLLERS = {"none": 0, "lqr": 1, "lqg": 2, "lqr-ekf": 3}


@dataclass(frozen=True)
class ControllerDesign:
    """Gains of the linear design (scaled coordinates; see `StateSpace` for conversions).

    Attributes
    ----------
    ss : StateSpace
    K : ndarray, shape (m, 2n)
        LQR gain, ``u = -K x_s`` [V s/m].
    Ke : ndarray, shape (2n, p)
        Continuous Kalman filter gain (filter convention).
    Qe, Re : ndarray
        Noise intensities used (scaled frame / sensor units).
    lqr_residual, kalman_residual : float
        Relative Riccati residuals.
    """

    ss: StateSpace
    K: np.ndarray
    Ke: np.ndarray
    Qe: np.ndarray
    Re: np.ndarray
    lqr_residual: float
    kalman_residual: float


def design_gains(model: ModalModel, lam: float, yaw_deg: float, ca: float, actuators=None,
                 sensors="charge", r: float = 1.0, noise_frame: str = "scaled",
                 re_mode: str = "diag", re_scale: float = 1.0, with_kalman: bool = True,
                 with_lqr: bool = True) -> ControllerDesign:
    """LQR (paper eq. 32) and Kalman (eq. 33) gains at the design point.

    Parameters
    ----------
    r : float
        Control weight, ``R = r I`` [1/V^2 in the energy units of Q].
    noise_frame : {"scaled", "physical"}
        Frame in which paper eq. 33 (``Q_e = I``, ``R_e = C C^T``) is applied, both in the
        same frame: the scaled state (default; ``R_e`` from the scaled C) or the physical
        state ``[q, q']`` (``Q_e,s = T T^T``, ``R_e`` from the physical C).  Mixing the frames
        gives a filter with 1e6-fold mismatched noise levels and an ill-conditioned ARE.
    re_mode : see `panelflutter_cli.control.riccati.measurement_noise` (default ``"diag"``).
    re_scale : float
        Tuning factor on ``R_e`` (default 1, the paper's eq. 33); smaller is a faster filter.
    """
    ss = design_model(model, lam, yaw_deg, ca, actuators, sensors)
    N = ss.A.shape[0]
    if noise_frame not in ("scaled", "physical"):
        raise ValueError("`noise_frame` must be 'scaled' or 'physical'.")
    if with_lqr:
        K, _, res_k = lqr(ss.A, ss.B, ss.Q, r, mode_labels=model.mn)
    else:
        K, res_k = np.zeros((ss.B.shape[1], N)), float("nan")
    if noise_frame == "scaled":
        Qe, Re = np.eye(N), measurement_noise(ss.C, re_mode)
    else:
        Qe, Re = ss.cov_to_scaled(np.eye(N)), measurement_noise(ss.C_phys, re_mode)
    if not re_scale > 0:
        raise ValueError("`re_scale` must be positive.")
    Re = Re * re_scale
    if with_kalman:
        Ke, _, res_e = kalman(ss.A, ss.C, Qe, Re, mode_labels=model.mn)
    else:
        Ke, res_e = np.zeros((N, ss.C.shape[0])), float("nan")
    return ControllerDesign(ss=ss, K=K, Ke=Ke, Qe=Qe, Re=Re, lqr_residual=res_k,
                            kalman_residual=res_e)


def lqg_closed_loop_matrix(A, B, C, K, Ke) -> np.ndarray:
    """Continuous LQG loop ``[x; x_hat]`` on a linear plant, shape (2N, 2N).

    Separation principle: its eigenvalues are ``eig(A - B K) U eig(A - K_e C)``.
    """
    return np.block([[A, -B @ K], [Ke @ C, A - B @ K - Ke @ C]])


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
        ``||x_hat - x||`` in scaled coordinates [m/s] (0 for "none"/"lqr").
    wmax_h : ndarray, shape (nr,)
        ``W_max/h`` over each decimation window (max over nodes and samples).
    status : str
        ``"ok"`` or ``"diverged"``.
    message : str
    t_stop : float
        Time reached [s].
    x_stop : ndarray, shape (2n,)
        Physical state ``[q, q']`` at `t_stop`.
    suppressed : bool
        ``status == "ok"`` and `wmax_after` < ``wmax_tol``.
    wmax_before : float
        ``W_max/h`` over the last LCO period before `control_on`.
    wmax_after : float
        ``W_max/h`` over the last 10 % of the horizon (inf if diverged).
    peak_voltage : float
        Largest applied ``|V|`` [V].
    saturated_fraction : float
        Fraction of controlled samples with some actuator at the limit.
    wall_s : float
    protocol : dict
        Sample rate, substeps, switch-on time, horizon, criterion, design residuals.
    decay_rate : float
        Fitted exponential decay rate of W_max/h [1/s] over the second half of the controlled
        horizon (see :func:`decay_rate`); positive when the response decays, nan if diverged.
        Unlike peaks of the saturated transient it is set by the slowest closed-loop mode once
        the response is small, so it is a smooth function of the model for suppressed runs.
    """

    t: np.ndarray
    q: np.ndarray
    voltages: np.ndarray
    est_error: np.ndarray
    wmax_h: np.ndarray
    status: str
    message: str
    t_stop: float
    x_stop: np.ndarray
    suppressed: bool
    wmax_before: float
    wmax_after: float
    peak_voltage: float
    saturated_fraction: float
    wall_s: float
    protocol: dict = field(default_factory=dict)
    decay_rate: float = float("nan")


@njit(cache=True)
def _mv(A, x, out, add):
    """``out = A @ x`` (``add``: ``out += A @ x``) without BLAS calls or temporaries."""
    for r in range(A.shape[0]):
        acc = 0.0
        for s in range(A.shape[1]):
            acc += A[r, s] * x[s]
        out[r] = out[r] + acc if add else acc


@njit(cache=True)
def _absmax_mv(A, x):
    """``max |A @ x|``."""
    best = 0.0
    for r in range(A.shape[0]):
        acc = 0.0
        for s in range(A.shape[1]):
            acc += A[r, s] * x[s]
        if abs(acc) > best:
            best = abs(acc)
    return best


@njit(cache=True)
def _run(x, xh, P, ns, dt, nsub, pl, ctrl, K, vmax, k_on, C, Qd, Rd, mode, F, Gu, Gy,
         Wh, rec, qlim, info, CtRi, CtRiC):
    n = pl[0].shape[0]
    m = K.shape[0]
    N = x.shape[0]
    nr = (ns + rec - 1) // rec
    Tq = np.zeros((nr, n))
    Tu = np.zeros((nr, m))
    Te = np.zeros(nr)
    Tw = np.zeros(nr)
    om = pl[0]
    u = np.zeros(m)
    y = np.zeros(C.shape[0])
    q = np.zeros(n)
    xn = np.zeros(N)
    peak = 0.0
    nsat = 0
    status = 0
    k = 0
    for k in range(ns):
        if k % POLL_SAMPLES == 0:
            with objmode():
                poll()
        _mv(C, x, y, False)
        if ctrl == 3:
            if info:
                xh, P, _ = ekf_update_info(xh, P, y, C, CtRi, CtRiC)
            else:
                xh, P, _ = ekf_update(xh, P, y, C, Rd)
        u[:] = 0.0
        if ctrl > 0 and k >= k_on:
            _mv(K, x if ctrl == 1 else xh, u, False)
            sat = False
            for j in range(m):
                u[j] = -u[j]
                if u[j] > vmax:
                    u[j] = vmax
                    sat = True
                elif u[j] < -vmax:
                    u[j] = -vmax
                    sat = True
                if abs(u[j]) > peak:
                    peak = abs(u[j])
            if sat:
                nsat += 1
        for j in range(n):
            q[j] = x[j] / om[j]
        wk = _absmax_mv(Wh, q)
        i = k // rec
        if k % rec == 0:
            Tq[i] = q
            Tu[i] = u
            if ctrl >= 2:
                e2 = 0.0
                for j in range(N):
                    e2 += (xh[j] - x[j]) ** 2
                Te[i] = np.sqrt(e2)
            Tw[i] = wk
        elif wk > Tw[i]:
            Tw[i] = wk
        x = rk4_steps(x, u, dt / nsub, nsub, pl)
        if ctrl == 3:
            xh, P = ekf_predict(xh, P, u, dt, nsub, Qd, pl, mode)
        elif ctrl == 2:
            _mv(F, xh, xn, False)
            _mv(Gu, u, xn, True)
            _mv(Gy, y, xn, True)
            xh, xn = xn, xh
        bad = False
        for j in range(N):
            if not np.isfinite(x[j]) or (j < n and abs(x[j] / om[j]) > qlim):
                bad = True
        if bad:
            status = 1
            break
    return Tq, Tu, Te, Tw, peak, nsat, status, k + 1, x, xh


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


def substeps(A: np.ndarray, dt: float, max_omega_dt: float = 0.5) -> int:
    """RK4 substeps per sample so that ``(dt/nsub) max|eig(A)| <= max_omega_dt``."""
    rho = float(np.abs(np.linalg.eigvals(A)).max())
    return max(1, int(np.ceil(dt * rho / max_omega_dt)))


def lco_period(A: np.ndarray, omega: np.ndarray) -> float:
    """Period [s] of the least stable eigenvalue of A (fallback: the lowest omega)."""
    ev = np.linalg.eigvals(A)
    e = ev[np.argmax(ev.real)]
    w = abs(e.imag) if abs(e.imag) > 1e-9 * np.abs(ev).max() else float(np.min(omega))
    return 2.0 * np.pi / w


def simulate(model: ModalModel, lam: float, yaw_deg: float, ca: float, h: float | None = None,
             controller: str = "lqr-ekf", actuators=None, sensors="charge", r: float = 1.0,
             v_max: float = np.inf, duration: float = 0.2, control_on: float = 0.0, x0=None,
             sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ, linearization: str = "secant",
             wmax_tol: float = 1e-3, record_every: int = 4, max_omega_dt: float = 0.5,
             noise_frame: str = "scaled", re_mode: str = "diag", re_scale: float = 1.0, design_lam: float | None = None,
             design: ControllerDesign | None = None) -> SimResult:
    """Simulate the nonlinear panel with a sampled, saturated controller.

    Parameters
    ----------
    model : ModalModel
    lam, yaw_deg, ca : float
        Dynamic pressure, yaw [deg], aerodynamic damping coefficient of the plant.
    h : float, optional
        Thickness for ``W_max/h`` [m] (default ``model.h``).
    controller : {"none", "lqr", "lqg", "lqr-ekf"}
    actuators, sensors : see `panelflutter_cli.control.statespace.design_model`
    r : float
        LQR control weight ``R = r I``.
    v_max : float
        Voltage limit ``|V| <= v_max`` [V].
    duration : float
        Horizon [s].
    control_on : float
        Switch-on time [s].
    x0 : array_like, shape (2n,) or (n,), optional
        Initial physical state ``[q, q']`` or ``q`` (then q' = 0); default ``q_1 = 0.01 h``.
    sample_rate_hz : float
        Controller / estimator rate [Hz] (default 10 kHz, about 10 x the highest retained mode frequency of the 16-mode panel).
    linearization : {"secant", "jacobian"}
        EKF covariance linearisation.
    wmax_tol : float
        Suppression criterion on `wmax_after`.
    record_every : int
        Decimation of the recorded histories (samples per record).
    design_lam : float, optional
        Lambda of the linear design (default: `lam`).
    design : ControllerDesign, optional
        Precomputed gains (must match actuators/sensors); skips the design.

    Returns
    -------
    SimResult
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"`controller` must be one of {sorted(CONTROLLERS)}.")
    if duration <= 0 or sample_rate_hz <= 0:
        raise ValueError("`duration` and `sample_rate_hz` must be positive.")
    if v_max <= 0:
        raise ValueError("`v_max` must be positive.")
    wall0 = time.perf_counter()
    h = float(model.h if h is None else h)
    ctrl = CONTROLLERS[controller]
    if design is None:
        design = design_gains(model, lam if design_lam is None else design_lam, yaw_deg, ca,
                              actuators, sensors, r, noise_frame, re_mode, re_scale, with_kalman=ctrl >= 2,
                              with_lqr=ctrl >= 1)
    ss = design.ss
    plant_ss = ss if design_lam is None or design_lam == lam else design_model(
        model, lam, yaw_deg, ca, actuators, sensors)
    pl = build_plant(model, plant_ss)
    n = model.n
    N = 2 * n
    dt = 1.0 / sample_rate_hz
    ns = int(round(duration / dt))
    nsub = substeps(plant_ss.A, dt, max_omega_dt)
    k_on = int(round(control_on / dt))

    if x0 is None:
        xp = np.zeros(N)
        xp[0] = 0.01 * h
    else:
        xp = np.asarray(x0, dtype=float).ravel()
        if xp.size == n:
            xp = np.concatenate([xp, np.zeros(n)])
        if xp.size != N:
            raise ValueError(f"`x0` must have {n} or {N} entries, got {xp.size}.")
    xs0 = plant_ss.to_scaled(xp)
    F = np.eye(N)
    Gu = np.zeros((N, ss.B.shape[1]))
    Gy = np.zeros((N, ss.C.shape[0]))
    if ctrl == 2:
        F, Gu, Gy = discretize_filter(ss.A, ss.B, ss.C, design.Ke, dt)
    P0 = np.eye(N)  # scaled-frame prior of the estimators (estimate starts at 0)
    c = np.ascontiguousarray
    Rd = design.Re / dt
    info = ss.C.shape[0] > N  # many sensors: information-form EKF update
    CtRi = c(np.linalg.solve(Rd, ss.C).T)
    CtRiC = c(0.5 * (CtRi @ ss.C + (CtRi @ ss.C).T))
    # the loop's small (2n x 2n) products lose to BLAS threading overhead: one BLAS thread here
    with threadpool_limits(limits=1, user_api="blas"):
        Tq, Tu, Te, Tw, peak, nsat, st, kend, xend, _ = _run(
            c(xs0), np.zeros(N), P0, ns, dt, nsub, pl.as_tuple(), ctrl, c(design.K), float(v_max),
            k_on, c(ss.C), c(design.Qe * dt), c(Rd), LINEARIZATIONS[linearization],
            c(F), c(Gu), c(Gy), c(model.w_modes / h), int(record_every), 100.0 * h, info, CtRi, CtRiC)
    nr = (kend + record_every - 1) // record_every
    t = np.arange(nr) * record_every * dt
    Tq, Tu, Te, Tw = Tq[:nr], Tu[:nr], Te[:nr], Tw[:nr]
    t_stop = kend * dt
    status = "ok" if st == 0 else "diverged"
    period = lco_period(plant_ss.A, plant_ss.omega)
    before = (t < control_on) & (t >= control_on - period - record_every * dt)
    wmax_before = float(Tw[before].max()) if before.any() else float("nan")
    if st == 0:
        after = t >= 0.9 * duration
        wmax_after = float(Tw[after].max()) if after.any() else float(Tw[-1])
        message = "completed"
    else:
        wmax_after = float("inf")
        message = f"diverged at t = {t_stop:.6g} s (non-finite state or max|q| > 100 h)"
    n_ctrl = max(kend - k_on, 0)
    protocol = dict(controller=controller, lam=float(lam), yaw_deg=float(yaw_deg), ca=float(ca),
                    design_lam=float(ss.lam), sample_rate_hz=float(sample_rate_hz), rk4_substeps=nsub,
                    control_on_s=float(control_on), duration_s=float(duration), v_max=float(v_max),
                    criterion=f"W_max/h over last 10% of horizon < {wmax_tol:g}",
                    decay_rate_window="second half of [control_on, duration], LSQ fit of ln(W_max/h)",
                    wmax_before_window_s=period, r=float(r), linearization=linearization,
                    noise_frame=noise_frame, re_mode=re_mode, re_scale=float(re_scale), Q_kind=ss.Q_kind,
                    lqr_residual=design.lqr_residual, kalman_residual=design.kalman_residual)
    return SimResult(
        t=t, q=Tq, voltages=Tu, est_error=Te, wmax_h=Tw, status=status, message=message,
        t_stop=t_stop, x_stop=plant_ss.from_scaled(xend), suppressed=bool(st == 0 and wmax_after < wmax_tol),
        wmax_before=wmax_before, wmax_after=wmax_after, peak_voltage=float(peak),
        saturated_fraction=float(nsat / n_ctrl) if n_ctrl else 0.0,
        wall_s=time.perf_counter() - wall0, protocol=protocol,
        decay_rate=(decay_rate(t, Tw, control_on + 0.5 * (duration - control_on)) if st == 0 else float("nan")))


@dataclass(frozen=True)
class LambdaMaxResult:
    """Outcome of the lambda_max bisection.

    Attributes
    ----------
    lambda_max : float
        Largest lambda found suppressed (the lower end of the final bracket; nan when
        the lower end of the initial bracket is not suppressed).
    bracket : tuple of float
        Final ``(lam_suppressed, lam_not_suppressed)``.
    history : list of dict
        Every evaluation: lam, suppressed, wmax_before, wmax_after, peak_voltage, status.
    monotone_ok : bool
        Whether the initial bracket behaved (suppressed at the low end, not at the high end).
    message : str
    protocol : dict
    """

    lambda_max: float
    bracket: tuple
    history: list
    monotone_ok: bool
    message: str
    protocol: dict


def _failed_result(controller: str, lam: float, message: str) -> SimResult:
    """A SimResult standing for 'no controller could be designed' (never suppressed)."""
    e = np.zeros(0)
    return SimResult(t=e, q=np.zeros((0, 0)), voltages=np.zeros((0, 0)), est_error=e, wmax_h=e,
                     status="design failed", message=message, t_stop=0.0, x_stop=e, suppressed=False,
                     wmax_before=float("nan"), wmax_after=float("nan"), peak_voltage=0.0,
                     saturated_fraction=0.0, wall_s=0.0, protocol={"controller": controller, "lam": float(lam)})


def lambda_max(model: ModalModel, yaw_deg: float, ca: float, lam_lo: float, lam_hi: float,
               controller: str = "lqr-ekf", t_settle: float = 0.3, control_on: float = 0.02,
               duration: float = 0.2, lam_tol: float = 10.0, max_iter: int = 12,
               x0_provider=None, **sim_kwargs) -> LambdaMaxResult:
    """Largest lambda at which the controller suppresses the converged LCO (bisection).

    For each lambda the open-loop LCO is first converged (``x0_provider(lam)`` if given,
    else an open-loop run of `t_settle` s from ``q_1 = 0.01 h``); the closed-loop run starts
    from that state, switches the controller on at `control_on` and is judged by
    ``SimResult.suppressed`` over `duration`.

    Parameters
    ----------
    lam_lo, lam_hi : float
        Initial bracket: expected suppressed at `lam_lo` and not at `lam_hi`.
    lam_tol : float
        Stop when the bracket is narrower than this.
    x0_provider : callable ``lam -> ndarray (2n,)``, optional
        Converged open-loop LCO state (physical ``[q, q']``).
    sim_kwargs
        Passed to `simulate` (actuators, sensors, r, v_max, sample_rate_hz, ...).
    """
    if not lam_hi > lam_lo:
        raise ValueError("`lam_hi` must exceed `lam_lo`.")
    history = []

    def judge(lam):
        if x0_provider is not None:
            try:
                x0 = np.asarray(x0_provider(lam), dtype=float)
            except NumericalError as exc:   # no converged open-loop LCO to start from
                history.append(dict(lam=float(lam), suppressed=False, wmax_before=float("nan"),
                                    wmax_after=float("nan"), peak_voltage=0.0,
                                    status=f"open-loop LCO failed: {exc}", wall_s=0.0))
                return _failed_result(controller, lam, str(exc))
        else:
            kw = {k: v for k, v in sim_kwargs.items() if k in ("h", "sample_rate_hz", "max_omega_dt",
                                                              "actuators", "sensors")}
            ol = simulate(model, lam, yaw_deg, ca, controller="none", duration=t_settle, **kw)
            if ol.status != "ok":  # no LCO to suppress: the open-loop response blew up
                history.append(dict(lam=float(lam), suppressed=False, wmax_before=float("nan"),
                                    wmax_after=float("inf"), peak_voltage=0.0,
                                    status="open-loop diverged", wall_s=ol.wall_s))
                return ol
            x0 = ol.x_stop
        try:
            res = simulate(model, lam, yaw_deg, ca, controller=controller, duration=duration,
                           control_on=control_on, x0=x0, **sim_kwargs)
        except NumericalError as exc:   # no stabilising design exists at this lambda
            history.append(dict(lam=float(lam), suppressed=False, wmax_before=float("nan"),
                                wmax_after=float("nan"), peak_voltage=0.0,
                                status=f"design failed: {exc}", wall_s=0.0))
            return _failed_result(controller, lam, str(exc))
        history.append(dict(lam=float(lam), suppressed=res.suppressed, wmax_before=res.wmax_before,
                            wmax_after=res.wmax_after, peak_voltage=res.peak_voltage,
                            status=res.status, wall_s=res.wall_s))
        return res

    def ok(res):
        return res.suppressed and res.protocol.get("controller") == controller

    r_lo = judge(lam_lo)
    r_hi = judge(lam_hi)
    protocol = dict(r_lo.protocol, controller=controller, t_settle_s=float(t_settle), lam_tol=float(lam_tol),
                    x0="x0_provider" if x0_provider is not None else f"open-loop run of {t_settle} s")
    if not ok(r_lo) or ok(r_hi):
        msg = ("monotonicity violated at the bracket: "
               f"suppressed({lam_lo:g}) = {ok(r_lo)}, suppressed({lam_hi:g}) = {ok(r_hi)}")
        lm = float(lam_hi) if ok(r_hi) else float("nan")
        return LambdaMaxResult(lm, (float(lam_lo), float(lam_hi)), history, False, msg, protocol)
    lo, hi = float(lam_lo), float(lam_hi)
    it = 0
    while hi - lo > lam_tol and it < max_iter:
        mid = 0.5 * (lo + hi)
        if ok(judge(mid)):
            lo = mid
        else:
            hi = mid
        it += 1
    msg = f"bisection: {it} steps, bracket width {hi - lo:.4g}"
    return LambdaMaxResult(lo, (lo, hi), history, True, msg, protocol)
