"""Pseudo-arclength continuation of harmonic-balance periodic solutions in a parameter lambda.

The system is ``M q'' + C(lam) q' + K(lam) q + f(q, q') = 0`` with a polynomial force f of degree
``p`` in (q, q') (the panel: ``f2 + f3`` of :mod:`panelflutter_cli.rom.model`, p = 3, no q'
dependence). A periodic solution ``q = a_0 + sum_h a_h cos(h w t) + b_h sin(h w t)`` (h = 1..H) is
the vector x = vec(X), X shape (2H+1, n) (rows: mean, then cos/sin per harmonic). The unknowns are
``y = (x, w, lam)`` (size nk + 2, nk = n (2H+1)); the equations

* harmonic balance ``R = L(w, lam) x + F(x, w) = 0`` (nk), with
  ``L = I (x) K + w D (x) C + w^2 D^2 (x) M`` (D the d/d(w t) operator on the coefficients),
* the integral phase condition ``int q(t) . q_prev'(t) dt = 0`` against the previous point,
* the pseudo-arclength condition ``t . (z - z_pred) = 0`` in the scaled unknowns ``z = y / S``.

The force coefficients F come from alternating frequency-time sampling (AFT) on N uniform samples
per period. **Anti-aliasing rule**: a force of degree p in q, q' holds harmonics up to pH; a sample
count N folds harmonic k onto |k - jN|, so the projection onto 0..H is exact iff
``N >= (p + 1) H + 1`` (4H + 1 for the cubic panel force). :func:`aft_samples` returns that N.

**Adaptive harmonics**: after each converged point the share of the kinetic energy
``E_h = h^2 (a_h^T M a_h + b_h^T M b_h)`` in the two highest harmonics (two, because symmetric
systems carry odd harmonics only) is compared with ``energy_fraction``; while it is larger and
``H < h_max``, H is raised by one and the point is corrected again. H never decreases along a branch.

Step control: the arclength step grows by 1.3 after a corrector of <= 4 iterations, shrinks by 0.7
above that and halves on failure (stop below ``ds_min``). Folds are passed without special treatment
(the tangent keeps its orientation: ``t_k . t_{k-1} > 0``).
"""
from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.linalg as sla

from panelflutter_cli.dynamics.aft import project_jacobian


class Oscillator(Protocol):
    """The second-order system whose periodic solutions are continued.

    Attributes
    ----------
    n : int
        Number of coordinates.
    degree : int
        Polynomial degree of the nonlinear force in (q, q') (sets the AFT grid).
    x_scale, lam_scale : float
        Typical size of the coordinates and of lambda (scaling of the arclength).
    """

    n: int
    degree: int
    x_scale: float
    lam_scale: float

    def matrices(self, lam: float) -> tuple:
        """``(M, C, K, dC/dlam, dK/dlam)``, each shape (n, n)."""

    def force_samples(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """f at samples q, v shape (N, n) -> (N, n)."""

    def jacobian_samples(self, q: np.ndarray, v: np.ndarray) -> tuple:
        """``(df/dq, df/dv)`` at samples, each (N, n, n); df/dv may be None (no q' dependence)."""

    def amplitude(self, X: np.ndarray) -> float:
        """Reported amplitude of the periodic solution with coefficients X (2H+1, n)."""

    # Optional: ``harmonic_terms(H, w, lam)`` -> ``(L, dL/dw, dL/dlam)`` ((2H+1) n square) or None, a linear
    # load that depends on the frequency (added to the operator of :meth:`HBProblem.evaluate`; the panel's
    # potential-flow lag states, :meth:`panelflutter_cli.dynamics.panel_hb.PanelOscillator.harmonic_terms`).


def newton_step(J: np.ndarray, r: np.ndarray):
    """``J^-1 r``; least squares where J is numerically singular (None if that fails too)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", sla.LinAlgWarning)
        try:
            return sla.solve(J, r)
        except (sla.LinAlgWarning, sla.LinAlgError, ValueError):
            pass
    try:
        return np.linalg.lstsq(J, r, rcond=None)[0]
    except np.linalg.LinAlgError:
        return None


def aft_samples(H: int, degree: int) -> int:
    """Alias-free AFT sample count ``(degree + 1) H + 1`` for a polynomial force of ``degree``."""
    return (int(degree) + 1) * int(H) + 1


def derivative_operator(H: int) -> np.ndarray:
    """d/d(theta) on the coefficients (mean, cos 1, sin 1, ..., sin H), shape (2H+1, 2H+1)."""
    D = np.zeros((2 * H + 1, 2 * H + 1))
    for h in range(1, H + 1):
        c, s = 2 * h - 1, 2 * h
        D[c, s] = h          # d/dtheta (b sin h th) = h b cos h th
        D[s, c] = -h
    return D


def trig_basis(H: int, N: int) -> np.ndarray:
    """Samples of (1, cos th, sin th, ..., sin H th) at th = 2 pi j / N, shape (N, 2H+1)."""
    th = 2 * np.pi * np.arange(N) / N
    cols = [np.ones(N)]
    for h in range(1, H + 1):
        cols += [np.cos(h * th), np.sin(h * th)]
    return np.column_stack(cols)


@dataclass(frozen=True)
class HBProblem:
    """Harmonic balance of an oscillator with H harmonics on N AFT samples per period."""

    osc: Oscillator
    H: int
    N: int

    @classmethod
    def alias_free(cls, osc: Oscillator, H: int) -> "HBProblem":
        """H harmonics on the alias-free grid of :func:`aft_samples`."""
        return cls(osc, int(H), aft_samples(H, osc.degree))

    @property
    def nk(self) -> int:
        return self.osc.n * (2 * self.H + 1)

    def operators(self):
        """``(B, P, D)``: basis (N, 2H+1), its projection pinv(B) (2H+1, N), derivative (2H+1, 2H+1)."""
        B = trig_basis(self.H, self.N)
        return B, np.linalg.pinv(B), derivative_operator(self.H)

    def evaluate(self, x: np.ndarray, w: float, lam: float):
        """Residual R (nk,) and its Jacobian columns ``(dR/dx (nk, nk), dR/dw (nk,), dR/dlam (nk,))``."""
        n, H = self.osc.n, self.H
        M, C, K, dC, dK = self.osc.matrices(lam)
        B, P, D = self.operators()
        I = np.eye(2 * H + 1)
        D2 = D @ D
        L = np.kron(I, K) + w * np.kron(D, C) + w * w * np.kron(D2, M)
        Lw = np.kron(D, C) + 2 * w * np.kron(D2, M)
        Ll = np.kron(I, dK) + w * np.kron(D, dC)
        lag = self.osc.harmonic_terms(H, w, lam) if hasattr(self.osc, "harmonic_terms") else None
        if lag is not None:   # a frequency-dependent linear load (the lag states of potential flow)
            L, Lw, Ll = L + lag[0], Lw + lag[1], Ll + lag[2]
        X = x.reshape(2 * H + 1, n)
        BD = B @ D
        q, v = B @ X, w * (BD @ X)
        F = (P @ self.osc.force_samples(q, v)).ravel()
        Jq, Jv = self.osc.jacobian_samples(q, v)
        JF = project_jacobian(P, Jq, B)
        dFw = np.zeros(x.size)
        if Jv is not None:
            JF = JF + w * project_jacobian(P, Jv, BD)
            dFw = (P @ np.einsum("jrs,js->jr", Jv, BD @ X)).ravel()
        return L @ x + F, L + JF, Lw @ x + dFw, Ll @ x

    def phase_row(self, x_ref: np.ndarray) -> np.ndarray:
        """Row g with ``g . x = int q . q_ref' dt`` (up to a positive factor), shape (nk,)."""
        D = derivative_operator(self.H)
        g = (D @ x_ref.reshape(2 * self.H + 1, self.osc.n)).ravel()
        return g / max(np.linalg.norm(g), 1e-300)

    def harmonic_energy_share(self, x: np.ndarray) -> float:
        """Share of ``E_h = h^2 (a_h^T M a_h + b_h^T M b_h)`` in the two highest harmonics."""
        M = self.osc.matrices(0.0)[0]
        X = x.reshape(2 * self.H + 1, self.osc.n)
        E = np.array([h * h * (X[2 * h - 1] @ M @ X[2 * h - 1] + X[2 * h] @ M @ X[2 * h])
                      for h in range(1, self.H + 1)])
        tot = E.sum()
        return float(E[-2:].sum() / tot) if tot > 0 else 0.0


def pad_harmonics(x: np.ndarray, n: int, H_new: int) -> np.ndarray:
    """Coefficients x (n (2H+1),) padded with zero harmonics to H_new >= H."""
    X = x.reshape(-1, n)
    out = np.zeros((2 * H_new + 1, n))
    out[: X.shape[0]] = X
    return out.ravel()


@dataclass(frozen=True)
class Settings:
    """Continuation controls (scaled arclength: coordinates / x_scale, lambda / lam_scale, w / w_0).

    Attributes
    ----------
    ds, ds_min, ds_max : float
        First, smallest and largest arclength step.
    lam_min, lam_max : float
        The branch stops when lambda leaves [lam_min, lam_max].
    amp_max : float
        The branch stops when the amplitude (:meth:`Oscillator.amplitude`) exceeds it.
    max_points : int
        Most points of one branch.
    harmonics, h_max : int
        Starting and largest number of harmonics.
    energy_fraction : float
        Largest allowed energy share of the two highest harmonics (adaptive H).
    tol : float
        Newton tolerance on the scaled update and residual (inf norms).
    max_iter : int
        Newton iterations per corrector.
    """

    ds: float = 0.02
    ds_min: float = 1e-5
    ds_max: float = 0.1
    lam_min: float = -np.inf
    lam_max: float = np.inf
    amp_max: float = np.inf
    max_points: int = 400
    harmonics: int = 3
    h_max: int = 9
    energy_fraction: float = 1e-4
    tol: float = 1e-9
    max_iter: int = 10


@dataclass(frozen=True)
class BranchPoint:
    """One converged periodic solution on a branch.

    Attributes
    ----------
    lam, omega : float
        Parameter and angular frequency [rad/s].
    x : ndarray, shape (n (2H+1),)
        Harmonic coefficients (vec of X (2H+1, n)).
    H, N : int
        Harmonics and AFT samples.
    tangent : ndarray, shape (n (2H+1) + 2,)
        Unit tangent in the scaled unknowns (x / x_scale, w / w_0, lam / lam_scale).
    amplitude : float
    det_sign : float
        Sign of the determinant of the bordered Jacobian (branch-point test function).
    iterations : int
    """

    lam: float
    omega: float
    x: np.ndarray
    H: int
    N: int
    tangent: np.ndarray
    amplitude: float
    det_sign: float
    iterations: int

    def problem(self, osc: Oscillator) -> HBProblem:
        return HBProblem(osc, self.H, self.N)


@dataclass(frozen=True)
class Tracer:
    """Predictor-corrector machinery of one oscillator (scales fixed at the start of the branch)."""

    osc: Oscillator
    settings: Settings
    w0: float

    def scale(self, nk: int) -> np.ndarray:
        return np.r_[np.full(nk, self.osc.x_scale), self.w0, self.osc.lam_scale]

    def jacobian(self, hb: HBProblem, y: np.ndarray, x_ref: np.ndarray):
        """Scaled residual (nk+1,) and Jacobian (nk+1, nk+2) of the HB equations and phase condition."""
        nk = hb.nk
        R, Jx, Jw, Jl = hb.evaluate(y[:nk], y[nk], y[nk + 1])
        g = hb.phase_row(x_ref)
        S = self.scale(nk)
        rs = 1.0 / max(np.abs(Jx).max() * self.osc.x_scale, 1e-300)
        J = np.vstack([np.column_stack([Jx, Jw, Jl]) * rs, np.r_[g / self.osc.x_scale, 0.0, 0.0][None]]) * S
        r = np.r_[R * rs, g @ y[:nk] / self.osc.x_scale]
        return r, J

    def correct(self, hb: HBProblem, y_pred: np.ndarray, t: np.ndarray, x_ref: np.ndarray):
        """Newton on the bordered system from y_pred; returns ``(y, iterations)`` or ``(None, it)``."""
        S = self.scale(hb.nk)
        y = y_pred.copy()
        for it in range(1, self.settings.max_iter + 1):
            r, J = self.jacobian(hb, y, x_ref)
            G = np.r_[r, t @ ((y - y_pred) / S)]
            d = newton_step(np.vstack([J, t[None]]), -G)
            if d is None or not np.all(np.isfinite(d)):
                return None, it
            y = y + d * S
            if np.abs(d).max() < self.settings.tol and np.abs(G).max() < 1e3 * self.settings.tol:
                return y, it
        return None, self.settings.max_iter

    def tangent(self, hb: HBProblem, y: np.ndarray, t_prev: np.ndarray, x_ref: np.ndarray):
        """Unit tangent (oriented along t_prev) and the sign of det of the bordered Jacobian."""
        _, J = self.jacobian(hb, y, x_ref)
        A = np.vstack([J, t_prev[None]])
        t = newton_step(A, np.r_[np.zeros(J.shape[0]), 1.0])
        t = t / np.linalg.norm(t)
        sign, _ = np.linalg.slogdet(np.vstack([J, t[None]]))
        return t, float(sign)

    def point(self, hb: HBProblem, y, t, sign, it) -> BranchPoint:
        nk = hb.nk
        X = y[:nk].reshape(2 * hb.H + 1, self.osc.n)
        return BranchPoint(float(y[nk + 1]), float(y[nk]), y[:nk].copy(), hb.H, hb.N, t, float(self.osc.amplitude(X)),
                           sign, int(it))

    def refine_harmonics(self, hb: HBProblem, y, t, x_ref):
        """Raise H while the two highest harmonics hold more than ``energy_fraction`` of the energy."""
        it = 0
        n = self.osc.n
        while hb.harmonic_energy_share(y[:hb.nk]) > self.settings.energy_fraction and hb.H < self.settings.h_max:
            big = HBProblem(hb.osc, hb.H + 1, max(hb.N, aft_samples(hb.H + 1, self.osc.degree)))
            yb = np.r_[pad_harmonics(y[:hb.nk], n, big.H), y[hb.nk:]]
            tb = np.r_[pad_harmonics(t[:hb.nk], n, big.H), t[hb.nk:]]
            xr = pad_harmonics(x_ref, n, big.H)
            ys, k = self.correct(big, yb, tb / np.linalg.norm(tb), xr)
            if ys is None:
                break
            hb, y, t, x_ref, it = big, ys, tb / np.linalg.norm(tb), xr, it + k
        return hb, y, t, x_ref, it


@dataclass(frozen=True)
class BranchResult:
    """A continued branch: its points in arclength order and why it stopped.

    ``end_hopf``: ``(lambda, omega)`` where the branch ran into the trivial solution (a Hopf point,
    interpolated between the last point and the first sign-changed corrector), else None.
    """

    points: tuple
    stop: str
    tracer: Tracer
    end_hopf: tuple | None = None


def hopf_start(osc: Oscillator, lam_cr: float, omega_cr: float, eigvec: np.ndarray, H: int):
    """Scaled-unknown start of the LCO branch at a Hopf point.

    Returns
    -------
    hb : HBProblem
    y0 : ndarray, shape (nk + 2,)
        ``(0, omega_cr, lam_cr)``: the Hopf point on the trivial branch.
    t0 : ndarray, shape (nk + 2,)
        Unit tangent of the periodic branch there: the critical eigenvector ``q = Re(v e^{i w t})``
        in the first harmonic, no change of w and lambda.
    """
    hb = HBProblem.alias_free(osc, H)
    n = osc.n
    X = np.zeros((2 * H + 1, n))
    v = np.asarray(eigvec, complex)
    X[1], X[2] = v.real, -v.imag
    t0 = np.r_[X.ravel() / np.linalg.norm(X), 0.0, 0.0]
    return hb, np.r_[np.zeros(hb.nk), omega_cr, lam_cr], t0


def continue_branch(osc: Oscillator, hb: HBProblem, y0: np.ndarray, t0: np.ndarray, settings: Settings,
                    w0: float, x_ref=None, progress=None, stop_if=None) -> BranchResult:
    """Trace a branch from y0 along t0 (unscaled unknowns y = (x, w, lam); t0 in the scaled ones).

    The first predictor is ``y0 + ds t0``; y0 itself is kept as a branch point only when it is
    not the trivial solution (x = 0). ``x_ref`` is the phase reference of the first corrector
    (default: the x-part of t0). ``stop_if(point)`` -> reason or None ends the branch after a point.
    """
    tr = Tracer(osc, settings, float(w0))
    ds = settings.ds
    y, t = y0.copy(), t0 / np.linalg.norm(t0)
    xr = t[:hb.nk].copy() if x_ref is None else x_ref
    pts = []
    if np.abs(y0[:hb.nk]).max() > 0:
        pts.append(tr.point(hb, y, t, tr.tangent(hb, y, t, xr)[1], 0))
        xr = y[:hb.nk]
    stop = f"max_points ({settings.max_points}) reached"
    end = None
    while len(pts) < settings.max_points:
        S = tr.scale(hb.nk)
        y_new, it = tr.correct(hb, y + ds * t * S, t, xr)
        if y_new is not None and pts and np.linalg.norm(y_new[:hb.nk]) < 1e-6 * np.linalg.norm(pts[-1].x):
            y_new = None        # landed on the trivial solution past a Hopf point: a shorter step crosses it
        if y_new is None:
            ds *= 0.5
            if ds < settings.ds_min:
                stop = f"corrector failed at ds < {settings.ds_min:g} (lambda {y[-1]:.6g})"
                break
            continue
        if pts and pad_harmonics(pts[-1].x, osc.n, hb.H) @ y_new[:hb.nk] < 0:
            # the solution changed sign: the branch went through x = 0, a Hopf point of the trivial solution
            a, b = np.linalg.norm(pts[-1].x), np.linalg.norm(y_new[:hb.nk])
            end = (float(y[-1] + (y_new[-1] - y[-1]) * a / (a + b)), float(y[-2] + (y_new[-2] - y[-2]) * a / (a + b)))
            stop = "reached the trivial solution (a Hopf point)"
            break
        hb, y_new, t_or, _, it2 = tr.refine_harmonics(hb, y_new, t, xr)
        t_new, sign = tr.tangent(hb, y_new, t_or, y_new[:hb.nk])
        y, t, xr = y_new, t_new, y_new[:hb.nk]
        pts.append(tr.point(hb, y, t, sign, it + it2))
        if progress:
            progress(pts[-1])
        why = stop_if(pts[-1]) if stop_if is not None else None
        if why:
            stop = why
            break
        ds = min(settings.ds_max, ds * 1.3) if it <= 4 else max(settings.ds_min, ds * 0.7)
        if not settings.lam_min <= y[-1] <= settings.lam_max:
            stop = f"lambda left [{settings.lam_min:g}, {settings.lam_max:g}]"
            break
        if pts[-1].amplitude > settings.amp_max:
            stop = f"amplitude above {settings.amp_max:g}"
            break
    return BranchResult(tuple(pts), stop, tr, end)


def branch_from_hopf(osc: Oscillator, lam_cr: float, omega_cr: float, eigvec, settings: Settings,
                     progress=None) -> BranchResult:
    """The periodic branch born at the Hopf point ``(lam_cr, omega_cr)`` with critical eigenvector."""
    hb, y0, t0 = hopf_start(osc, lam_cr, omega_cr, eigvec, settings.harmonics)
    return continue_branch(osc, hb, y0, t0, settings, omega_cr, progress=progress)


def with_settings(s: Settings, **kw) -> Settings:
    """A copy of ``s`` with fields replaced."""
    return dataclasses.replace(s, **kw)
