"""Stability of periodic solutions: Floquet multipliers by Hill's method and from the monodromy matrix.

**Hill's method** (fast path). A perturbation ``e^{s t} p(t)`` of the periodic solution, p of the
harmonic basis of :mod:`panelflutter_cli.dynamics.continuation`, satisfies the quadratic eigenproblem

    (s^2 A2 + s A1 + A0) p = 0,   A2 = I (x) M,   A1 = 2 w D (x) M + I (x) C + [df/dq'],
    A0 = dR/dx (the harmonic-balance Jacobian),

with ``[J] = P J B`` the AFT Galerkin matrix of a sampled Jacobian. Its 2 nk eigenvalues are the
Floquet exponents repeated at ``s + i k w``; every copy gives the same multiplier ``exp(s T)``, but
the truncation resolves best the copy whose eigenvector is centred on harmonic 0. The 2n exponents
kept are those whose eigenvectors have the smallest |centroid| ``|sum_h h |c_h|^2| / sum_h |c_h|^2``
of the harmonic weights in the complex exponential basis (``c_0 = a_0``,
``c_{+-h} = (a_h -+ i b_h)/2``; the symmetry criterion of Lazarus and Thomas), an exponent being
skipped when it is a copy (shifted by i k w, k != 0) of one kept already. The trivial exponent's
eigenvector, the orbit's derivative, is symmetric about h = 0, so its copy s = 0 is the one kept.

**Monodromy** (reference). The periodic orbit of the modal equations is first refined by shooting
(Newton on ``x(T) - x_0 = 0`` with the phase condition ``f(x_ref) . (x_0 - x_ref) = 0``); the
multipliers are the eigenvalues of the state-transition matrix over one period
(:func:`panelflutter_cli.dynamics.variational.integrate_variational`, RK4).

**Lag states** (potential flow, :meth:`~panelflutter_cli.dynamics.panel_hb.PanelOscillator.lag_states`). The
harmonic balance eliminates them per harmonic; a perturbation ``e^{s t}`` is not periodic, so Hill's method
keeps them as unknowns: with ``A0`` without the eliminated lag part, ``Xa`` the lag states' coefficients and
``S = s Q``,

    s Q  = S,
    s S  = -A2^-1 (A0 Q + A1 S + (I (x) D) Xa),
    s Xa = -(w D (x) I + I (x) diag(rate)) Xa + (I (x) F) S + w (D (x) F) Q,

a linear eigenproblem of size (2n + n_a)(2H + 1), of which 2n + n_a exponents are kept (the centroid of
the Q and Xa parts). The monodromy matrix integrates the lag states with the structure.

The **trivial multiplier** (the phase shift along the orbit, exactly 1) is the one closest to 1; its
distance to 1 is reported as a check and it is left out of the stability decision.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from panelflutter_cli.dynamics.aft import project_jacobian
from panelflutter_cli.dynamics.continuation import HBProblem, derivative_operator, trig_basis
from panelflutter_cli.dynamics.integrate import ModalODE
from panelflutter_cli.dynamics.variational import integrate_variational


@dataclass(frozen=True)
class Floquet:
    """Floquet multipliers of one periodic solution.

    Attributes
    ----------
    multipliers : ndarray, complex, shape (2n + n_a,)
        Sorted by decreasing modulus (n_a: the lag states, 0 for piston theory).
    trivial : int
        Index (in ``multipliers``) of the trivial multiplier.
    trivial_error : float
        ``|mu_trivial - 1|``.
    """

    multipliers: np.ndarray
    trivial: int
    trivial_error: float

    @property
    def nontrivial(self) -> np.ndarray:
        """The multipliers without the trivial one, shape (2n + n_a - 1,)."""
        return np.delete(self.multipliers, self.trivial)

    @property
    def stable(self) -> bool:
        """Every nontrivial multiplier inside the unit circle."""
        return bool(np.all(np.abs(self.nontrivial) < 1.0))


def _floquet(mu: np.ndarray) -> Floquet:
    mu = mu[np.argsort(-np.abs(mu), kind="stable")]
    k = int(np.argmin(np.abs(mu - 1.0)))
    return Floquet(mu, k, float(abs(mu[k] - 1.0)))


def oscillator_lag(osc, lam: float):
    """The lag states of ``osc`` at ``lam`` (:class:`~panelflutter_cli.rom.lag.LagStates`), None without."""
    lag = osc.lag_states(lam) if hasattr(osc, "lag_states") else None
    return lag if lag is not None and lag.size else None


def hill_exponents(hb: HBProblem, x: np.ndarray, w: float, lam: float) -> np.ndarray:
    """The Floquet exponents [1/s] of the HB solution ``(x, w, lam)`` by Hill's method, shape (2n + n_a,)
    (n_a lag states, module docstring; shape (n,) for a first-order system, ``M = 0``:
    ``C q' + K q + f(q, q') = 0``)."""
    osc, H, n = hb.osc, hb.H, hb.osc.n
    nk = hb.nk
    M, C = osc.matrices(lam)[:2]
    _, A0, _, _ = hb.evaluate(x, w, lam)
    B, P, D = hb.operators()
    I = np.eye(2 * H + 1)
    A1 = 2 * w * np.kron(D, M) + np.kron(I, C)
    X = x.reshape(2 * H + 1, n)
    _, Jv = osc.jacobian_samples(B @ X, w * (B @ D @ X))
    if Jv is not None:
        A1 = A1 + project_jacobian(P, Jv, B)
    lag = oscillator_lag(osc, lam)
    if lag is not None:
        A0 = A0 - osc.harmonic_terms(H, w, lam)[0]          # the lag part stays as states
        na = lag.size
        A2i = np.kron(I, np.linalg.inv(M))
        Ia = np.eye(na)
        s, V = sla.eig(np.block([
            [np.zeros((nk, nk)), np.eye(nk), np.zeros((nk, na * (2 * H + 1)))],
            [-A2i @ A0, -A2i @ A1, -A2i @ np.kron(I, lag.D)],
            [w * np.kron(D, lag.F), np.kron(I, lag.F), -(w * np.kron(D, Ia) + np.kron(I, np.diag(lag.rate)))]]))
        Vp = np.concatenate((V[:nk].reshape(2 * H + 1, n, -1), V[2 * nk:].reshape(2 * H + 1, na, -1)), axis=1)
        return _centred(s, Vp, H, w, 2 * n + na)
    if np.any(M):
        A2i = np.kron(I, np.linalg.inv(M))
        Z = np.zeros((nk, nk))
        s, V = sla.eig(np.block([[Z, np.eye(nk)], [-A2i @ A0, -A2i @ A1]]))
        m = 2 * n
    else:                      # first-order system (M = 0): (s A1 + A0) p = 0, n exponents
        s, V = sla.eig(-np.linalg.solve(A1, A0))
        m = n
    return _centred(s, V[:nk].reshape(2 * H + 1, n, -1), H, w, m)


def _centred(s: np.ndarray, Vp: np.ndarray, H: int, w: float, m: int) -> np.ndarray:
    """The m exponents of ``s`` whose eigenvectors ``Vp`` (2H+1, coordinates, len(s)) are centred on
    harmonic 0, one per copy (module docstring)."""
    # weights |c_h|^2 of harmonics h = 0, +-1, ..., +-H of each eigenvector (summed over coordinates)
    a, b = Vp[1::2], Vp[2::2]
    cp = np.sum(np.abs(a - 1j * b) ** 2, axis=1) / 4
    cm = np.sum(np.abs(a + 1j * b) ** 2, axis=1) / 4
    h = np.arange(1, H + 1)[:, None]
    tot = np.sum(np.abs(Vp[0]) ** 2, axis=0) + cp.sum(axis=0) + cm.sum(axis=0)
    centroid = np.abs(np.sum(h * (cp - cm), axis=0)) / tot
    keep: list[int] = []
    for j in np.argsort(centroid, kind="stable"):
        if len(keep) == m:
            break
        if not any(_copies(s[j], s[i], w) for i in keep):
            keep.append(j)
    return s[np.array(keep, int)]


def _copies(s1: complex, s2: complex, w: float, tol: float = 1e-5) -> bool:
    """s1 = s2 + i k w with an integer k != 0: two copies of one exponent (the conjugate copies
    sigma +- i w / 2 of a real negative multiplier have the same centroid)."""
    k = (s1 - s2).imag / w
    return abs((s1 - s2).real) < tol * w and round(k) != 0 and abs(k - round(k)) < tol


def hill(hb: HBProblem, x: np.ndarray, w: float, lam: float) -> Floquet:
    """Floquet multipliers ``exp(s 2 pi / w)`` from :func:`hill_exponents`."""
    return _floquet(np.exp(hill_exponents(hb, x, w, lam) * 2 * np.pi / w))


@dataclass(frozen=True)
class Orbit:
    """A periodic orbit of the modal equations refined by shooting.

    Attributes
    ----------
    x0 : ndarray, shape (m,)
        State ``[q, q']`` on the orbit [m, m/s] (m = 2n), then the lag states (m = 2n + n_a).
    period : float
        [s].
    monodromy : ndarray, shape (m, m)
        State-transition matrix over one period from x0.
    closure : float
        ``|x(T) - x0|_inf / |x0|_inf`` of the last integration.
    iterations : int
    """

    x0: np.ndarray
    period: float
    monodromy: np.ndarray
    closure: float
    iterations: int

    @property
    def floquet(self) -> Floquet:
        return _floquet(np.linalg.eigvals(self.monodromy))


def hb_state(hb: HBProblem, x: np.ndarray, w: float, lam: float | None = None) -> np.ndarray:
    """State ``[q, q']`` (2n,) of the HB solution at phase 0, followed by the lag states on the orbit
    (n_a,) when the oscillator has them at ``lam``: each harmonic h of ``F q'``, complex amplitude c,
    gives ``Re(c / (rate + i h w))``."""
    n = hb.osc.n
    X = x.reshape(2 * hb.H + 1, n)
    B = trig_basis(hb.H, 1)
    V = w * (derivative_operator(hb.H) @ X)          # coefficients of q'
    state = np.r_[(B @ X)[0], (B @ V)[0]]
    lag = None if lam is None else oscillator_lag(hb.osc, lam)
    if lag is None:
        return state
    xa = np.zeros(lag.size)
    for h in range(1, hb.H + 1):
        c = lag.F @ (V[2 * h - 1] - 1j * V[2 * h])   # F q' = Re(c e^{i h w t})
        xa += (c / (lag.rate + 1j * h * w)).real
    return np.r_[state, xa]


def shoot(ode: ModalODE, x0: np.ndarray, period: float, steps: int, tol: float = 1e-12,
          max_iter: int = 8) -> Orbit:
    """Refine the periodic orbit through ``x0`` with period guess ``period`` [s] by Newton shooting.

    Parameters
    ----------
    steps : int
        RK4 steps per period of the variational integration.
    tol : float
        Closure ``|x(T) - x0|_inf / |x0|_inf`` that counts as periodic.
    """
    x0 = np.asarray(x0, float).copy()
    T = float(period)
    ref = x0.copy()
    f_ref = ode.rhs(0.0, ref)
    m = x0.size
    for it in range(1, max_iter + 1):
        xT, Phi = integrate_variational(ode, x0, T, steps)
        r = xT - x0
        closure = float(np.abs(r).max() / np.abs(x0).max())
        if closure < tol:
            return Orbit(x0, T, Phi, closure, it)
        J = np.block([[Phi - np.eye(m), ode.rhs(0.0, xT)[:, None]], [f_ref[None], np.zeros((1, 1))]])
        d = np.linalg.solve(J, -np.r_[r, f_ref @ (x0 - ref)])
        x0, T = x0 + d[:m], T + d[m]
    xT, Phi = integrate_variational(ode, x0, T, steps)
    return Orbit(x0, T, Phi, float(np.abs(xT - x0).max() / np.abs(x0).max()), max_iter)


def steps_per_period(ode: ModalODE, period: float, h_omega: float = 0.004) -> int:
    """RK4 steps over one period with ``omega_max dt = h_omega`` (local error ~ h_omega^5 / 120)."""
    return int(np.ceil(period * ode.omega_max / h_omega))
