"""Time integration of the nonlinear modal equations: the compiled RK4 and Dormand-Prince 5(4).

The equations are those of :mod:`panelflutter_cli.dynamics.plant` (state ``[om q, q']``,
constant acceleration ``b``); :class:`ModalODE` is the physical-state case ``om = 1``::

    x' = A x + [0; b] - [0; M^-1 (f2(q) + f3(q))],
    A  = [[0, I], [-M^-1 K_t, -M^-1 C]],   b = M^-1 F

with a constant modal force F [N] (zero by default). :func:`rk4_step` is the one RK4
step: the recording integrator :func:`integrate_fixed` and the sampled closed loop /
EKF (:func:`rk4_steps`, omega-scaled state, ``b = M^-1 Bv u``) both call it. Both
integrators stop with a status, not NaN arrays, when the state leaves
``|q_r| <= q_bound`` or stops being finite.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from panelflutter_cli.jit import njit, objmode

from panelflutter_cli.dynamics.plant import ModalODE, rhs, scratch
from panelflutter_cli.interrupt import POLL_STEPS, kernel_call, poll
from panelflutter_cli.rom.forces import FASTMATH

__all__ = ["IntegrationResult", "IntegrationStatus", "ModalODE", "STATUS_MESSAGES", "default_dt", "integrate",
           "integrate_adaptive", "integrate_fixed", "rk4_step", "rk4_steps"]


class IntegrationStatus(IntEnum):
    """How a time integration ended (the value the compiled loops return)."""

    END = 0
    Q_BOUND = 1
    NON_FINITE = 2
    STEP_FAILURE = -1
    INTERRUPTED = 3
    """An interrupt arrived (:func:`panelflutter_cli.interrupt.kernel_call` raises it on return)."""


STATUS_MESSAGES = {
    IntegrationStatus.END: "Reached the end time.",
    IntegrationStatus.Q_BOUND: "A modal coordinate exceeded q_bound: the response diverged.",
    IntegrationStatus.NON_FINITE: "The state became non-finite: the response diverged.",
    IntegrationStatus.STEP_FAILURE: "The adaptive step size fell below its minimum or max_steps was reached.",
    IntegrationStatus.INTERRUPTED: "Interrupted.",
}


@njit(cache=True)
def _guard(x, n, q_bound):
    """0 if fine, 1 if some |q| > q_bound, 2 if the state is not finite."""
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return 2
    for i in range(n):
        if not abs(x[i]) <= q_bound:
            return 1
    return 0


@njit(cache=True)
def _stages(m):
    """Scratch arrays of :func:`rk4_step`: k1..k4 and the stage state, each shape (m,)."""
    return np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)


@njit(cache=True, fastmath=FASTMATH)
def rk4_step(x, b, h, pl, ks, work, xn):
    """One classical RK4 step of size h from x into xn (shapes (2n,)), b held.

    ``ks``: five scratch arrays (2n,) (:func:`_stages`); ``work``: :func:`~panelflutter_cli.dynamics.plant.scratch`.
    """
    m = x.shape[0]
    k1, k2, k3, k4, xt = ks
    rhs(x, b, pl, k1, work)
    for i in range(m):
        xt[i] = x[i] + 0.5 * h * k1[i]
    rhs(xt, b, pl, k2, work)
    for i in range(m):
        xt[i] = x[i] + 0.5 * h * k2[i]
    rhs(xt, b, pl, k3, work)
    for i in range(m):
        xt[i] = x[i] + h * k3[i]
    rhs(xt, b, pl, k4, work)
    for i in range(m):
        xn[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, fastmath=FASTMATH)
def rk4_steps(x, b, h, nsteps, pl):
    """Advance x (2n,) by ``nsteps`` RK4 steps of size h with b held; returns a new array."""
    m = x.shape[0]
    ks = _stages(m)
    work = scratch(pl)
    xa = x.copy()
    xb = np.empty(m)
    for _ in range(nsteps):
        rk4_step(xa, b, h, pl, ks, work, xb)
        xa, xb = xb, xa
    return xa


@njit(cache=True, fastmath=FASTMATH)
def _rk4_loop(x0, t0, dt, nsteps, record_every, q_bound, pl, b):
    m = x0.shape[0]
    n = pl.om.shape[0]
    nrec = nsteps // record_every + 1
    T = np.empty(nrec)
    X = np.empty((nrec, m))
    x = x0.copy()
    T[0] = t0
    X[0] = x
    irec = 1
    ks = _stages(m)
    work = scratch(pl)
    xn = np.empty(m)
    status = 0
    done = 0
    for k in range(nsteps):
        if k % POLL_STEPS == 0:
            with objmode(stop="int64"):
                stop = poll()
            if stop:
                status = 3
                break
        rk4_step(x, b, dt, pl, ks, work, xn)
        status = _guard(xn, n, q_bound)
        if status == 2:
            break  # keep the last finite state
        x[:] = xn
        done = k + 1
        if status == 1:
            break
        if done % record_every == 0:
            T[irec] = t0 + done * dt
            X[irec] = x
            irec += 1
    return T[:irec], X[:irec], x, t0 + done * dt, done, status


# Dormand-Prince 5(4) tableau
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_AT = np.zeros((7, 7))
_AT[1, :1] = [1 / 5]
_AT[2, :2] = [3 / 40, 9 / 40]
_AT[3, :3] = [44 / 45, -56 / 15, 32 / 9]
_AT[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
_AT[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
_AT[6, :6] = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
_B5 = _AT[6].copy()
_B4 = np.array([5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])
_E = _B5 - _B4


@njit(cache=True, fastmath=FASTMATH)
def _dopri5_loop(x0, t0, t_end, h0, rtol, atol, h_max, max_steps, record_every, q_bound,
                 AT, E, pl, b):
    m = x0.shape[0]
    n = pl.om.shape[0]
    cap = max_steps // record_every + 3
    T = np.empty(cap)
    X = np.empty((cap, m))
    K = np.empty((7, m))
    x = x0.copy()
    xs = np.empty(m)
    xn = np.empty(m)
    T[0] = t0
    X[0] = x
    irec = 1
    t = t0
    h = h0
    work = scratch(pl)
    rhs(x, b, pl, K[0], work)
    nfev = 1
    naccept = 0
    status = 0
    h_min_rel = 1e-14
    npoll = 0
    while t < t_end:
        npoll += 1
        if npoll % POLL_STEPS == 0:
            with objmode(stop="int64"):
                stop = poll()
            if stop:
                status = 3
                break
        if naccept >= max_steps:
            status = -1
            break
        if h > h_max:
            h = h_max
        last = False
        if t + h >= t_end:
            h = t_end - t
            last = True
        for s in range(1, 7):
            for i in range(m):
                acc = x[i]
                for j in range(s):
                    acc += h * AT[s, j] * K[j, i]
                xs[i] = acc
            rhs(xs, b, pl, K[s], work)
        nfev += 6
        # stage 6 state is the 5th-order solution (FSAL)
        xn[:] = xs
        err = 0.0
        for i in range(m):
            e = 0.0
            for j in range(7):
                e += E[j] * K[j, i]
            sc = atol[i] + rtol * max(abs(x[i]), abs(xn[i]))
            err += (h * e / sc) ** 2
        err = np.sqrt(err / m)
        if not np.isfinite(err):
            err = 1e10
        if err <= 1.0:
            st = _guard(xn, n, q_bound)
            if st == 2:
                status = 2
                break
            t = t_end if last else t + h
            x[:] = xn
            K[0] = K[6]
            naccept += 1
            if st == 1:
                status = 1
                break
            if naccept % record_every == 0 or last:
                T[irec] = t
                X[irec] = x
                irec += 1
            fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
            h = h * fac
        else:
            h = h * max(0.2, 0.9 * err ** -0.2)
            if h < h_min_rel * max(abs(t), 1e-300) or h <= 0.0:
                status = -1
                break
    if status != 0 and (irec == 0 or T[irec - 1] != t):
        T[irec] = t
        X[irec] = x
        irec += 1
    return T[:irec], X[:irec], x, t, naccept, nfev, status, h


@dataclass(frozen=True)
class IntegrationResult:
    """Outcome of a time integration.

    Attributes
    ----------
    success : bool
        True when the end time was reached.
    status : IntegrationStatus
        End reached, ``|q| > q_bound``, non-finite state, or step-size failure.
    message : str
    t : ndarray, shape (n_rec,)
        Recorded times [s] (the initial time first).
    x : ndarray, shape (n_rec, 2n)
        Recorded states ``[q, q']`` [m, m/s]; all finite.
    nsteps : int
        Accepted steps.
    nfev : int
        Right-hand-side evaluations.
    t_final : float
        Time of the last accepted (finite) state [s].
    x_final : ndarray, shape (2n,)
        Last accepted state; on status 1 it is the first state past the bound.
    dt : float
        Fixed step (RK4) or the next proposed step (adaptive) [s].
    """

    success: bool
    status: IntegrationStatus
    message: str
    t: np.ndarray
    x: np.ndarray
    nsteps: int
    nfev: int
    t_final: float
    x_final: np.ndarray
    dt: float


def default_dt(ode: ModalODE, factor: float = 0.5) -> float:
    """RK4 step ``factor / omega_max`` [s], with omega_max the largest ``|eig(A)|``.

    RK4 is stable for ``dt |lambda| < 2.8`` on the imaginary axis; 0.5 keeps the
    highest retained mode's numerical damping per step near 1e-4 relative
    (``1 - |R(0.5 i)| = 0.5^6/144``). That is a stability choice, not an accuracy
    one: the phase error of that mode is ``0.5^5/120 = 2.6e-4`` per step, and
    nonlinear stiffening raises the effective frequencies; pass a smaller
    ``factor`` (lco_time uses 0.1) when the high modes' phase matters.
    """
    return factor / ode.omega_max


def check_x0(ode: ModalODE, x0) -> np.ndarray:
    """The initial state as a contiguous float array of shape (2n,); ValueError naming ``x0`` otherwise."""
    x0 = np.ascontiguousarray(x0, dtype=float)
    if x0.shape != (ode.n_states,):
        raise ValueError(f"`x0` must have shape ({ode.n_states},), got {x0.shape}.")
    if not np.all(np.isfinite(x0)):
        raise ValueError("`x0` must be finite.")
    return x0


def integrate_fixed(ode: ModalODE, x0, t_end: float, dt: float | None = None,
                    record_every: int = 1, q_bound: float = np.inf,
                    t0: float = 0.0) -> IntegrationResult:
    """Compiled fixed-step classical RK4 from ``t0`` to ``t_end``.

    Parameters
    ----------
    ode : ModalODE
    x0 : array_like, shape (2n + n_a,)
        Initial state ``[q, q']`` [m, m/s] (and the lag states [m], if any).
    t_end : float
        End time [s]; the step is shrunk slightly so that it is reached exactly.
    dt : float, optional
        Step [s]; default :func:`default_dt` (0.5 / omega_max).
    record_every : int
        Keep every ``record_every``-th step (and the initial state).
    q_bound : float
        Stop with status 1 when some ``|q_r|`` exceeds it [m] (e.g. 100 h).
    t0 : float
        Start time [s].
    """
    x0 = check_x0(ode, x0)
    if record_every < 1:
        raise ValueError("`record_every` must be a positive integer.")
    if not t_end > t0:
        raise ValueError("`t_end` must be greater than `t0`.")
    dt = default_dt(ode) if dt is None else float(dt)
    if not dt > 0:
        raise ValueError("`dt` must be positive.")
    nsteps = int(np.ceil((t_end - t0) / dt - 1e-9))
    dt = (t_end - t0) / nsteps
    with kernel_call():
        T, X, xf, tf, done, status = _rk4_loop(x0, float(t0), dt, nsteps, int(record_every),
                                               float(q_bound), ode.plant, ode.b)
    if status != 0 and (T.size == 0 or T[-1] != tf):
        T = np.append(T, tf)
        X = np.vstack([X, xf])
    return IntegrationResult(status == 0, IntegrationStatus(int(status)), STATUS_MESSAGES[int(status)], T, X,
                             int(done), 4 * int(done) + (4 if status == 2 else 0),
                             float(tf), xf, dt)


def _initial_step(ode, x0, t_span, rtol, atol):
    """Hairer's starting-step heuristic (as in scipy's select_initial_step), order 5."""
    f0 = ode.rhs(0.0, x0)
    sc = atol + rtol * np.abs(x0)
    d0 = np.sqrt(np.mean((x0 / sc) ** 2))
    d1 = np.sqrt(np.mean((f0 / sc) ** 2))
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, t_span, 1.0 / ode.omega_max)
    f1 = ode.rhs(0.0, x0 + h0 * f0)
    d2 = np.sqrt(np.mean(((f1 - f0) / sc) ** 2)) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1 / 5)
    return min(100 * h0, h1, t_span)


def integrate_adaptive(ode: ModalODE, x0, t_end: float, rtol: float = 1e-8,
                       atol=None, h_max: float = np.inf, max_steps: int = 10_000_000,
                       record_every: int = 1, q_bound: float = np.inf,
                       t0: float = 0.0, h0: float | None = None) -> IntegrationResult:
    """Compiled adaptive Dormand-Prince 5(4) (local extrapolation, FSAL).

    Error control as scipy's RK45: ``rms(err / (atol + rtol max(|x|, |x_new|))) <= 1``.

    Parameters
    ----------
    ode, x0, t_end, record_every, q_bound, t0
        As in :func:`integrate_fixed`; records every ``record_every``-th
        accepted step (times are not uniform) and the final state.
    rtol : float
        Relative tolerance.
    atol : float or array_like, shape (2n + n_a,), optional
        Absolute tolerance [m, m/s]. Default ``rtol * 1e-6`` for q (and lag states) and
        ``rtol * 1e-6 * omega_max`` for q' (q ~ 1e-6 m is "small").
    h_max : float
        Largest step [s].
    max_steps : int
        Stop with status -1 after this many accepted steps.
    h0 : float, optional
        First step [s]; default from Hairer's heuristic.
    """
    x0 = check_x0(ode, x0)
    n = ode.n
    if atol is None:      # lag states are in metres, like q
        atol = np.concatenate([np.full(n, 1e-6 * rtol), np.full(n, 1e-6 * rtol * ode.omega_max),
                               np.full(ode.n_states - 2 * n, 1e-6 * rtol)])
    atol = np.ascontiguousarray(np.broadcast_to(np.asarray(atol, dtype=float), (ode.n_states,)))
    if not rtol > 0 or np.any(atol <= 0):
        raise ValueError("`rtol` and `atol` must be positive.")
    if not t_end > t0:
        raise ValueError("`t_end` must be greater than `t0`.")
    if h0 is None:
        h0 = _initial_step(ode, x0, t_end - t0, rtol, atol)
    with kernel_call():
        T, X, xf, tf, nacc, nfev, status, h = _dopri5_loop(
            x0, float(t0), float(t_end), float(h0), float(rtol), atol, float(h_max),
            int(max_steps), int(record_every), float(q_bound), _AT, _E, ode.plant, ode.b)
    return IntegrationResult(status == 0, IntegrationStatus(int(status)), STATUS_MESSAGES[int(status)], T, X,
                             int(nacc), int(nfev), float(tf), xf, float(h))


def integrate(ode: ModalODE, x0, t_end: float, method: str = "dopri5", **kw) -> IntegrationResult:
    """Dispatch to :func:`integrate_adaptive` (``"dopri5"``, default) or :func:`integrate_fixed` (``"rk4"``).

    Adaptive Dormand-Prince is the default because it is cheaper at equal accuracy: on the random
    16-mode model of bench/bench_integrate.py (omega_max 6600 rad/s, 0.05 s) rtol 1e-6 gives an
    end-state error of 1e-5 for about 0.7 of the cost of RK4 at dt = 0.1/omega_max (error 5e-5).
    Use ``"rk4"`` when uniform samples are needed (the LCO post-processing does).
    """
    if method == "rk4":
        return integrate_fixed(ode, x0, t_end, **kw)
    if method == "dopri5":
        return integrate_adaptive(ode, x0, t_end, **kw)
    raise ValueError(f"`method` must be 'rk4' or 'dopri5', got {method!r}.")
