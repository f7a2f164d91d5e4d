"""Largest Lyapunov exponent by Benettin's renormalisation, with a convergence check and a chaos verdict.

One tangent vector v is carried along the trajectory by the variational equations and renormalised
after every chunk of length ``tau``; the exponent is the mean of ``log |growth| / tau`` over the
chunks (Benettin, Galgani, Giorgilli and Strelcyn 1980). Two biases are removed before averaging:

* the first ``transient`` chunks are dropped: there v rotates from its arbitrary start into the
  most expanding direction (in a damped modal system a random start carries strongly damped
  components whose decay would count as a large negative exponent);
* the estimate comes with its error: the chunks after the transient are cut into ``windows``
  consecutive windows; ``spread`` is the standard error of the window means and ``drift`` the
  change of the running mean between the first half and the whole record. ``error = max(spread,
  drift)``.

**Verdict**: ``"chaotic"`` when the exponent exceeds ``CHAOS_FACTOR`` times its error and the
averaged growth ``exponent * time`` exceeds ``MIN_EFOLDS``; otherwise ``"not chaotic"``. Periodic and
quasi-periodic motion have largest exponent 0: the tangent vector aligns with the neutral direction
along the flow, its log-growth stays bounded (on a periodic orbit it is ``log |f(x(t))| / |f(x(0))|``,
f the vector field) and the finite-time estimate decays like 1/t; such a bounded growth can drift
slowly over a record (the sampling phase beating with the period), which the window error does not
see, hence the second condition.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from panelflutter_cli.dynamics.variational import integrate_variational

#: The exponent must exceed this multiple of its error for a "chaotic" verdict.
CHAOS_FACTOR = 5.0
#: ... and the averaged log-growth must exceed this many e-folds.
MIN_EFOLDS = 20.0


@dataclass(frozen=True)
class Lyapunov:
    """Largest Lyapunov exponent of a trajectory.

    Attributes
    ----------
    exponent : float
        Mean over the chunks after the transient [1 / time unit of the system].
    spread : float
        Standard error of the window means [1 / time].
    drift : float
        |mean over the first half - mean over the whole| [1 / time].
    windows : ndarray, shape (k,)
        Window means [1 / time].
    verdict : str
        ``"chaotic"`` or ``"not chaotic"`` (see the module docstring).
    time : float
        Averaged time (after the transient).
    """

    exponent: float
    spread: float
    drift: float
    windows: np.ndarray
    verdict: str
    time: float

    @property
    def error(self) -> float:
        return max(self.spread, self.drift)


def benettin(advance: Callable, x0: np.ndarray, tau: float, n_chunks: int, transient: int, windows: int = 10,
             seed: int = 0) -> Lyapunov:
    """Largest Lyapunov exponent from a chunked tangent integration.

    Parameters
    ----------
    advance : callable
        ``advance(x, v) -> (x_new, v_new)``: state (m,) and tangent vector (m,) carried over one chunk
        of length ``tau`` by the equations of motion and their variational equations.
    x0 : ndarray, shape (m,)
        Start state (ideally on the attractor already).
    tau : float
        Chunk length (renormalisation interval).
    n_chunks, transient : int
        Chunks in total and the first ones dropped (transient < n_chunks).
    windows : int
        Number of windows of the error estimate (>= 2).
    seed : int
        Seed of the random start vector.
    """
    if not 0 <= transient < n_chunks or windows < 2 or n_chunks - transient < windows:
        raise ValueError("need 0 <= transient < n_chunks and at least `windows` (>= 2) chunks after it")
    x = np.asarray(x0, float).copy()
    v = np.random.default_rng(seed).standard_normal(x.size)
    v /= np.linalg.norm(v)
    logs = np.empty(n_chunks)
    for k in range(n_chunks):
        x, v = advance(x, v)
        g = float(np.linalg.norm(v))
        if not np.isfinite(g) or g == 0.0:
            raise FloatingPointError("tangent vector lost (non-finite or zero) in the Lyapunov integration")
        logs[k] = np.log(g)
        v = v / g
    rates = logs[transient:] / tau
    wins = np.array([w.mean() for w in np.array_split(rates, windows)])
    lam = float(rates.mean())
    spread = float(wins.std(ddof=1) / np.sqrt(windows))
    drift = float(abs(rates[: rates.size // 2].mean() - lam))
    T = float(rates.size * tau)
    chaotic = lam > CHAOS_FACTOR * max(spread, drift) and lam * T > MIN_EFOLDS
    return Lyapunov(lam, spread, drift, wins, "chaotic" if chaotic else "not chaotic", T)


def modal_tangent(ode, tau: float, steps: int) -> Callable:
    """An ``advance(x, v)`` for :func:`benettin` on the nonlinear modal plant: the state-transition
    matrix over ``tau`` [s] by :func:`panelflutter_cli.dynamics.variational.integrate_variational`
    (``steps`` RK4 steps, exact Jacobian of the cubic force)."""
    def advance(x, v):
        x_new, Phi = integrate_variational(ode, x, tau, steps)
        return x_new, Phi @ v
    return advance
