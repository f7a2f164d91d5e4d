"""The compiled sampled loop of the closed-loop simulation (`panelflutter_cli.control.closedloop`).

Per sample k: measure ``y = C_m x`` (plus the sensor noise of sample k when ``a.noisy``); EKF update (``"lqr-ekf"``); ``u = clip(-K x_c, +-v_max)``
from sample ``k_on`` on (``x_c`` the true state for ``"lqr"``, the estimate otherwise); record
``q``, ``u``, the estimation error and ``W_max/h``; advance the plant by RK4 substeps with u
held (plus the process-noise acceleration of sample k when ``a.noisy``), then the estimator (EKF
prediction on the estimator's plant ``pe``, or the discretised fixed-gain filter); stop when the
state is not finite or ``max|q|`` exceeds the bound (:attr:`RunStatus.DIVERGED`). With the early
exit on (``ee_n > 0``, :mod:`panelflutter_cli.control.early_exit`): stop (:attr:`RunStatus.EARLY_EXIT`)
once, from sample ``k_on`` on, ``W_max/h < ee_w`` and ``||x_hat - x|| < ee_e`` have held for ``ee_n``
consecutive samples. The kernel returns a :class:`LoopResult`.
"""
from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
from panelflutter_cli.jit import njit, objmode

from panelflutter_cli.control.config import Controller
from panelflutter_cli.control.ekf import ekf_predict, ekf_update, ekf_update_info
from panelflutter_cli.dynamics.integrate import rk4_steps
from panelflutter_cli.interrupt import POLL_SAMPLES, poll
from panelflutter_cli.rom.forces import FASTMATH

__all__ = ["Controller", "LoopArgs", "LoopResult", "RunStatus", "run_loop"]


class RunStatus(IntEnum):
    """How a closed-loop run (a call of :func:`run_loop`) ended."""

    COMPLETED = 0
    """The horizon was reached."""
    DIVERGED = 1
    """The divergence guard stopped it: a non-finite state or ``max|q|`` above the bound."""
    EARLY_EXIT = 2
    """It stopped early as suppressed (:mod:`panelflutter_cli.control.early_exit`)."""
    INTERRUPTED = 3
    """An interrupt arrived (:func:`panelflutter_cli.interrupt.kernel_call` raises it on return)."""


_COMPLETED, _DIVERGED, _EARLY_EXIT, _INTERRUPTED = (int(RunStatus.COMPLETED), int(RunStatus.DIVERGED),
                                                  int(RunStatus.EARLY_EXIT), int(RunStatus.INTERRUPTED))


class LoopArgs(NamedTuple):
    """Everything the compiled loop reads besides the plant and the evolving state.

    Attributes
    ----------
    ctrl : int
        A :class:`Controller` value.
    ns, nsub, k_on, rec : int
        Samples, RK4 substeps per sample, first controlled sample, samples per record.
    dt : float
        Sample period [s].
    K : ndarray, shape (m, 2n)
        LQR gain (scaled state) [V s/m].
    vmax : float
        Voltage limit [V].
    C : ndarray, shape (p, 2n)
        Scaled output matrix.
    Qd, Rd : ndarray, shapes (2n, 2n), (p, p)
        Discrete EKF noise covariances.
    mode : int
        EKF linearisation (:class:`~panelflutter_cli.dynamics.plant.Linearization`).
    info : bool
        Information-form EKF update (more sensors than states).
    CtRi, CtRiC : ndarray, shapes (2n, p), (2n, 2n)
        ``C^T R_d^-1`` and ``C^T R_d^-1 C`` of the information-form update.
    F, Gu, Gy : ndarray, shapes (2n, 2n), (2n, m), (2n, p)
        ZOH-discretised fixed-gain filter of the LQG.
    Wh : ndarray, shape (n_nodes, n)
        ``w_modes / h`` [1/m].
    qlim : float
        Divergence bound on ``max|q|`` [m].
    ee_n : int
        Early exit: consecutive calm samples that stop the run (0: never).
    ee_w, ee_e : float
        Early exit: bounds on W_max/h and on the scaled estimation error norm [m/s].
    Cm : ndarray, shape (p, 2n)
        Scaled output matrix of the simulated plant (the measurement; ``C`` is the estimator's).
    noisy : bool
        Add ``vy`` to the measurements and ``fb`` to the held acceleration.
    vy : ndarray, shape (ns_total, p)
        Sensor noise per sample [sensor units].
    fb : ndarray, shape (ns_total, n)
        Process-noise acceleration ``M^-1 F`` per sample [m/s^2].
    k0 : int
        Row of ``vy`` / ``fb`` of the first sample of this call.
    ncov : int
        Substeps of the EKF's covariance transition
        (:func:`panelflutter_cli.control.ekf.covariance_substeps`).
    """

    ctrl: int
    ns: int
    nsub: int
    k_on: int
    rec: int
    dt: float
    K: np.ndarray
    vmax: float
    C: np.ndarray
    Qd: np.ndarray
    Rd: np.ndarray
    mode: int
    info: bool
    CtRi: np.ndarray
    CtRiC: np.ndarray
    F: np.ndarray
    Gu: np.ndarray
    Gy: np.ndarray
    Wh: np.ndarray
    qlim: float
    ee_n: int = 0
    ee_w: float = 0.0
    ee_e: float = 0.0
    Cm: np.ndarray = np.zeros((0, 0))
    noisy: bool = False
    vy: np.ndarray = np.zeros((0, 0))
    fb: np.ndarray = np.zeros((0, 0))
    k0: int = 0
    ncov: int = 1


class LoopResult(NamedTuple):
    """What :func:`run_loop` returns (records at every ``rec``-th sample).

    Attributes
    ----------
    q : ndarray, shape (nr, n)
        Modal displacements [m].
    voltages : ndarray, shape (nr, m)
        Applied voltages [V].
    est_error : ndarray, shape (nr,)
        ``||x_hat - x||`` (scaled) [m/s] (0 without estimator).
    wmax_h : ndarray, shape (nr,)
        W_max/h over each record window.
    peak_voltage : float
        Largest applied |V| [V].
    n_saturated : int
        Controlled samples with some actuator at the limit.
    status : int
        A :class:`RunStatus` value.
    samples : int
        Samples run.
    x, x_hat : ndarray, shape (2n,)
        Plant state and estimate (scaled) after the last sample.
    """

    q: np.ndarray
    voltages: np.ndarray
    est_error: np.ndarray
    wmax_h: np.ndarray
    peak_voltage: float
    n_saturated: int
    status: int
    samples: int
    x: np.ndarray
    x_hat: np.ndarray


@njit(cache=True, fastmath=FASTMATH)
def _mv(A, x, out, add):
    """``out = A @ x`` (``add``: ``out += A @ x``) without BLAS calls or temporaries."""
    for r in range(A.shape[0]):
        acc = 0.0
        for s in range(A.shape[1]):
            acc += A[r, s] * x[s]
        out[r] = out[r] + acc if add else acc


@njit(cache=True, fastmath=FASTMATH)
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
def run_loop(x, xh, P, pl, a, pe):
    """Sampled loop over ``a.ns`` samples from the plant state x and estimate xh (scaled, (2n,));
    ``P`` the estimator's covariance (2n, 2n), ``pl`` the simulated plant, ``pe`` the EKF's model,
    ``a`` the :class:`LoopArgs`; returns a :class:`LoopResult`."""
    om, MB, K, C, Wh, ctrl, vmax = pl.om, pl.MB, a.K, a.C, a.Wh, a.ctrl, a.vmax
    n = om.shape[0]
    m = K.shape[0]
    N = x.shape[0]
    nr = (a.ns + a.rec - 1) // a.rec
    Tq = np.zeros((nr, n))
    Tu = np.zeros((nr, m))
    Te = np.zeros(nr)
    Tw = np.zeros(nr)
    u = np.zeros(m)
    b = np.zeros(n)
    y = np.zeros(C.shape[0])
    q = np.zeros(n)
    xn = np.zeros(N)
    peak = 0.0
    nsat = 0
    status = _COMPLETED
    k = 0
    calm = 0
    ekf = ctrl == Controller.LQR_EKF
    for k in range(a.ns):
        if k % POLL_SAMPLES == 0:
            with objmode(stop="int64"):
                stop = poll()
            if stop:
                status = _INTERRUPTED
                break
        _mv(a.Cm, x, y, False)
        if a.noisy:
            for i in range(y.shape[0]):
                y[i] += a.vy[a.k0 + k, i]
        if ekf:
            if a.info:
                xh, P, _ = ekf_update_info(xh, P, y, C, a.CtRi, a.CtRiC)
            else:
                xh, P, _ = ekf_update(xh, P, y, C, a.Rd)
        u[:] = 0.0
        if ctrl != Controller.NONE and k >= a.k_on:
            _mv(K, x if ctrl == Controller.LQR else xh, u, False)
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
        i = k // a.rec
        if k % a.rec == 0:
            Tq[i] = q
            Tu[i] = u
            if ctrl == Controller.LQG or ekf:
                e2 = 0.0
                for j in range(N):
                    e2 += (xh[j] - x[j]) ** 2
                Te[i] = np.sqrt(e2)
            Tw[i] = wk
        elif wk > Tw[i]:
            Tw[i] = wk
        if a.ee_n > 0 and k >= a.k_on:
            e2 = 0.0
            if ctrl == Controller.LQG or ekf:
                for j in range(N):
                    e2 += (xh[j] - x[j]) ** 2
            calm = calm + 1 if (wk < a.ee_w and e2 < a.ee_e * a.ee_e) else 0
        _mv(MB, u, b, False)
        if a.noisy:
            for j in range(n):
                b[j] += a.fb[a.k0 + k, j]
        x = rk4_steps(x, b, a.dt / a.nsub, a.nsub, pl)
        if ekf:
            xh, P = ekf_predict(xh, P, u, a.dt, a.nsub, a.Qd, pe, a.mode, a.ncov)
        elif ctrl == Controller.LQG:
            _mv(a.F, xh, xn, False)
            _mv(a.Gu, u, xn, True)
            _mv(a.Gy, y, xn, True)
            xh, xn = xn, xh
        bad = False
        for j in range(N):
            if not np.isfinite(x[j]) or (j < n and abs(x[j] / om[j]) > a.qlim):
                bad = True
        if bad:
            status = _DIVERGED
            break
        if a.ee_n > 0 and calm >= a.ee_n:
            status = _EARLY_EXIT
            break
    return LoopResult(Tq, Tu, Te, Tw, peak, nsat, status, k + 1, x, xh)
