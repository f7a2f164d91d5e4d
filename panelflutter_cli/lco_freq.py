"""Limit-cycle oscillations in the frequency domain: harmonic balance solved by Newton.

With one harmonic this is the LUM/NTF system of the paper (NOTES section 6): the
amplitude-dependent equivalent linear system ``K + lam A + (3/4) Kqq(Q, Q, conj Q)`` is
neutrally stable at the LCO frequency. Solving for the modal amplitudes, the frequency and
lambda together by Newton (one amplitude condition on W_max/h, one phase condition) is the
robust form of the same iteration; ``harmonics > 1`` adds the mean and higher harmonics
(needed when Kq != 0, i.e. unsymmetric laminates). The nonlinear force is evaluated by
alternating frequency/time sampling (exact for the cubic force with 4H+1 samples).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import warnings

import numpy as np
import scipy.linalg as sla

from .flutter import flutter_boundary
from .rom import ModalModel


@dataclass(frozen=True)
class LCOPoint:
    """One converged limit cycle.

    Attributes
    ----------
    lam : float
        Nondimensional dynamic pressure.
    wmax_over_h : float
        Largest |w| over the nodes and the period, over h.
    frequency_hz : float
        LCO frequency [Hz].
    Q : ndarray, complex, shape (n,)
        First-harmonic modal amplitudes [m]: q ~ Re(Q exp(i w t)) + higher harmonics.
    X : ndarray, shape (2H+1, n)
        All harmonic coefficients [m]: mean, then (cos, sin) for h = 1..H.
    residual : float
        Final relative residual of the harmonic-balance equations.
    iterations : int
    converged : bool
    """

    lam: float
    wmax_over_h: float
    frequency_hz: float
    Q: np.ndarray
    X: np.ndarray
    residual: float
    iterations: int
    converged: bool


@dataclass(frozen=True)
class _HB:
    model: ModalModel
    yaw_deg: float
    ca: float
    H: int
    nt: int = field(default=0)

    @property
    def N(self) -> int:
        return max(16, 8 * self.H)

    def basis(self, N: int) -> np.ndarray:
        th = 2 * np.pi * np.arange(N) / N
        cols = [np.ones(N)]
        for h in range(1, self.H + 1):
            cols += [np.cos(h * th), np.sin(h * th)]
        return np.column_stack(cols)                      # (N, 2H+1)

    def linear_op(self, w: float, lam: float):
        """Block operator L (nk, nk) and its derivatives wrt w and lam."""
        m = self.model
        n, H = m.n, self.H
        M = m.M
        Ay = m.aero_stiffness(self.yaw_deg)
        K = m.K + lam * Ay
        ga = np.sqrt(self.ca * max(lam, 0.0))
        C = m.Cs + ga / m.omega0 * m.G
        dC = (0.5 * np.sqrt(self.ca / lam) / m.omega0 * m.G) if lam > 0 and self.ca > 0 else 0 * m.G
        nk = n * (2 * H + 1)
        L = np.zeros((nk, nk)); Lw = np.zeros((nk, nk)); Ll = np.zeros((nk, nk))
        L[:n, :n] = K; Ll[:n, :n] = Ay
        for h in range(1, H + 1):
            c, s = slice((2 * h - 1) * n, 2 * h * n), slice(2 * h * n, (2 * h + 1) * n)
            D = K - (h * w) ** 2 * M
            L[c, c] = D; L[s, s] = D; L[c, s] = h * w * C; L[s, c] = -h * w * C
            Lw[c, c] = Lw[s, s] = -2 * h * h * w * M; Lw[c, s] = h * C; Lw[s, c] = -h * C
            Ll[c, c] = Ll[s, s] = Ay; Ll[c, s] = h * w * dC; Ll[s, c] = -h * w * dC
        return L, Lw, Ll

    def nonlinear(self, Xc: np.ndarray):
        """AFT nonlinear force coefficients (2H+1, n) and Jacobian (nk, nk)."""
        m = self.model
        B = self.basis(self.N)
        P = np.linalg.pinv(B)
        q = B @ Xc                                                 # (N, n)
        f2 = np.einsum("rst,js,jt->jr", m.Kq, q, q)
        f3 = np.einsum("rstu,js,jt,ju->jr", m.Kqq, q, q, q)
        F = P @ (f2 + f3)
        Kqs = m.Kq + m.Kq.transpose(0, 2, 1)
        J = np.einsum("rst,jt->jrs", Kqs, q) + 3 * np.einsum("rstu,jt,ju->jrs", m.Kqq, q, q)
        Jf = np.einsum("kj,jrs,jl->krls", P, J, B)
        nk = Xc.size
        return F, Jf.reshape(nk, nk)


def _wmax(hb: _HB, Xc: np.ndarray, nf: int = 256):
    """W_max/h over nodes and nf samples, and its gradient wrt Xc (flattened)."""
    m = hb.model
    Bf = hb.basis(nf)
    w = (Bf @ Xc) @ m.w_modes.T                                   # (nf, n_nodes)
    j, i = np.unravel_index(np.argmax(np.abs(w)), w.shape)
    sgn = np.sign(w[j, i])
    grad = sgn * np.outer(Bf[j], m.w_modes[i]) / m.h
    return abs(w[j, i]) / m.h, grad.ravel()


def _newton(hb: _HB, Xc, w, lam, target, fix: str, phase_mode: int, tol=1e-10, maxit=50):
    """Solve the HB system. fix='amplitude' (unknown lam) or 'lambda' (lam fixed, amplitude free)."""
    n, H = hb.model.n, hb.H
    nk = n * (2 * H + 1)
    ref = None
    for it in range(1, maxit + 1):
        L, Lw, Ll = hb.linear_op(w, lam)
        x = Xc.ravel()
        F, JF = hb.nonlinear(Xc)
        R = L @ x + F.ravel()
        amp, gamp = _wmax(hb, Xc)
        if ref is None:
            ref = np.abs(L[:n, :n]).max() * max(np.abs(x).max(), 1e-30)
        res = [R / ref]
        rows = [np.column_stack([(L + JF) / ref, (Lw @ x) / ref, (Ll @ x) / ref])]
        ph = np.zeros(nk + 2); ph[2 * n + phase_mode] = 1.0 / max(np.abs(x).max(), 1e-30)
        res.append(np.array([x[2 * n + phase_mode] / max(np.abs(x).max(), 1e-30)]))
        rows.append(ph[None])
        if fix == "amplitude":
            res.append(np.array([amp - target]))
            rows.append(np.concatenate([gamp, [0.0, 0.0]])[None])
            Jm = np.vstack(rows); r = np.concatenate(res)
            Jm = Jm  # unknowns: x, w, lam
        else:
            Jm = np.vstack(rows)[:, : nk + 1]; r = np.concatenate(res)
        err = np.linalg.norm(r, np.inf)
        if err < tol:
            return Xc, w, lam, err, it, True
        # column equilibration
        cs = np.linalg.norm(Jm, axis=0); cs[cs == 0] = 1.0
        d = _solve(Jm / cs, -r) / cs
        if d is None:
            return Xc, w, lam, err, it, False
        step = 1.0
        dx = d[:nk].reshape(Xc.shape)
        # limit the step: lambda and frequency changes of at most 20 % per iteration
        if fix == "amplitude":
            step = min(step, 0.2 * abs(lam) / max(abs(d[nk + 1]), 1e-30))
        step = min(step, 0.2 * abs(w) / max(abs(d[nk]), 1e-30))
        Xc = Xc + step * dx
        w = w + step * d[nk]
        if fix == "amplitude":
            lam = lam + step * d[nk + 1]
    return Xc, w, lam, err, maxit, False


def _solve(J: np.ndarray, r: np.ndarray):
    """Newton step; least squares where J is numerically singular (None if it fails)."""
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


def _point(hb, Xc, w, lam, err, it, ok) -> LCOPoint:
    amp, _ = _wmax(hb, Xc)
    Q = Xc[1] - 1j * Xc[2]
    return LCOPoint(lam=float(lam), wmax_over_h=float(amp), frequency_hz=float(w / (2 * np.pi)),
                    Q=Q, X=Xc.copy(), residual=float(err), iterations=int(it), converged=bool(ok))


def _initial(hb: _HB, amplitude: float):
    fl = flutter_boundary(hb.model, hb.yaw_deg, hb.ca)
    if not np.isfinite(fl.lambda_cr):
        raise ValueError("no linear flutter boundary below lambda = 5000: no LCO to trace")
    n = hb.model.n
    Xc = np.zeros((2 * hb.H + 1, n))
    v = fl.eigvec
    Xc[1], Xc[2] = v.real, -v.imag
    a0, _ = _wmax(hb, Xc)
    Xc *= amplitude / a0
    p = int(np.argmax(np.abs(v)))
    # rotate the phase so that mode p is a pure cosine (phase condition b1_p = 0)
    phi = np.angle(Xc[1, p] - 1j * Xc[2, p])
    Qc = (Xc[1] - 1j * Xc[2]) * np.exp(-1j * phi)
    Xc[1], Xc[2] = Qc.real, -Qc.imag
    return Xc, 2 * np.pi * fl.frequency_hz, fl.lambda_cr, p, fl


def lco_curve(model: ModalModel, yaw_deg: float, ca: float, amplitudes, harmonics: int = 1,
              progress=None) -> tuple[list[LCOPoint], object]:
    """Trace the LCO branch by continuation in W_max/h from the flutter boundary.

    Parameters
    ----------
    amplitudes : sequence of float
        Target W_max/h values (> 0), solved in increasing order.
    harmonics : int
        Number of harmonics H (1 = LUM/NTF).

    Returns
    -------
    points : list of LCOPoint, in the order of ``sorted(amplitudes)``
    flutter : FlutterResult of the linear system
    """
    hb = _HB(model, float(yaw_deg), float(ca), int(harmonics))
    targets = sorted(float(a) for a in amplitudes)
    start = min(1e-3, 0.5 * targets[0])
    Xc, w, lam, p, fl = _initial(hb, start)
    Xc, w, lam, err, it, ok = _newton(hb, Xc, w, lam, start, "amplitude", p)
    prev_amp = start
    out = []
    for k, A in enumerate(targets):
        # sub-steps keep the continuation on the branch for large jumps
        nsub = max(1, int(np.ceil((A - prev_amp) / 0.1)))
        for s in range(1, nsub + 1):
            a_s = prev_amp + (A - prev_amp) * s / nsub
            amp_now, _ = _wmax(hb, Xc)
            Xc = Xc * (a_s / amp_now)
            Xc, w, lam, err, it, ok = _newton(hb, Xc, w, lam, a_s, "amplitude", p)
        prev_amp = A
        out.append(_point(hb, Xc, w, lam, err, it, ok))
        if progress:
            progress(k + 1, len(targets), out[-1])
    return out, fl


def lco_at_lambdas(model: ModalModel, yaw_deg: float, ca: float, lambdas, harmonics: int = 1,
                   progress=None) -> tuple[list[LCOPoint], object]:
    """LCO amplitude at given lambda values (0 amplitude below the flutter boundary)."""
    hb = _HB(model, float(yaw_deg), float(ca), int(harmonics))
    fl = flutter_boundary(model, yaw_deg, ca)
    lams = [float(x) for x in lambdas]
    out: list[LCOPoint | None] = [None] * len(lams)
    order = np.argsort(lams)
    state = None
    n = model.n
    for cnt, k in enumerate(order, 1):
        L = lams[k]
        if not np.isfinite(fl.lambda_cr) or L <= fl.lambda_cr:
            out[k] = LCOPoint(L, 0.0, float("nan"), np.zeros(n, complex), np.zeros((2 * hb.H + 1, n)), 0.0, 0, True)
        else:
            if state is None:
                Xc, w, lam0, p, _ = _initial(hb, 1e-3)
                state = _newton(hb, Xc, w, lam0, 1e-3, "amplitude", p)[:3] + (p,)
            Xc, w, lam0, p = state
            # amplitude continuation towards L, then a fixed-lambda solve
            while lam0 < L:
                amp, _ = _wmax(hb, Xc)
                a_new = amp * 1.25 + 0.02
                Xg = Xc * (a_new / amp)
                Xn, wn, ln, err, it, ok = _newton(hb, Xg, w, lam0, a_new, "amplitude", p)
                if not ok or ln > L * 1.5:
                    break
                Xc, w, lam0 = Xn, wn, ln
            Xs, ws, _, err, it, ok = _newton(hb, Xc, w, L, None, "lambda", p)
            out[k] = _point(hb, Xs, ws, L, err, it, ok)
            state = (Xs, ws, L, p) if ok else state
        if progress:
            progress(cnt, len(lams), out[k])
    return out, fl
