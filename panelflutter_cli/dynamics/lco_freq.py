"""Limit-cycle oscillations in the frequency domain: harmonic balance solved by Newton.

With one harmonic this is the LUM/NTF system of the paper: the
amplitude-dependent equivalent linear system ``K + lam A + (3/4) Kqq(Q, Q, conj Q)`` is
neutrally stable at the LCO frequency. Solving for the modal amplitudes, the frequency and
lambda together by Newton (one amplitude condition on W_max/h, one phase condition) is the
robust form of the same iteration; ``harmonics > 1`` adds the mean and higher harmonics
(needed when Kq != 0, i.e. unsymmetric laminates). The nonlinear force is evaluated by
alternating frequency/time sampling (exact for the cubic force with 4H+1 samples).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from panelflutter_cli.dynamics.aft import project_jacobian
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.rom.forces import CubicForce
from panelflutter_cli.rom.model import ModalModel
from panelflutter_cli.dynamics.validity import amplitude_limit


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
    note : str
        Why a point is missing (``converged=False``): ``"branch ended"`` (the continuation could
        not go on, e.g. at an internal resonance) or ``"beyond the von Karman range"`` (the branch
        reached :func:`panelflutter_cli.dynamics.validity.amplitude_limit` first); empty otherwise.
    """

    lam: float
    wmax_over_h: float
    frequency_hz: float
    Q: np.ndarray
    X: np.ndarray
    residual: float
    iterations: int
    converged: bool
    note: str = ""


@dataclass(frozen=True)
class _HB:
    model: ModalModel
    yaw_deg: float
    ca: float
    H: int
    cubic: CubicForce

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
        B = self.basis(self.N)
        P = np.linalg.pinv(B)
        q = B @ Xc                                                 # (N, n)
        F = P @ self.cubic.force_samples(q)
        J = self.cubic.jacobian_samples(q)                         # (N, n, n)
        return F, project_jacobian(P, J, B)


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
            Jm = np.vstack(rows); r = np.concatenate(res)  # unknowns: x, w, lam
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
        from panelflutter_cli.errors import NumericalError
        raise NumericalError(f"stage lco (lum-ntf): no linear flutter boundary below lambda = 5000 at yaw "
                             f"{hb.yaw_deg:g} deg: no LCO to trace")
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


def _valid(hb: _HB, Xc, lam, ok) -> bool:
    """A converged solution that is a genuine LCO at its fundamental frequency.

    The phase condition is also met by the same orbit described at 1/k of its frequency
    (first harmonic zero, motion carried by harmonic k): reject solutions whose first
    harmonic holds less than half of the motion.
    """
    if not ok or not lam > 0:
        return False
    if _wmax(hb, Xc)[0] < 1e-6:          # the trivial solution also satisfies the equations
        return False
    return float(np.linalg.norm(Xc[1:3])) >= 0.5 * float(np.linalg.norm(Xc[1:]))


class _Branch:
    """Pseudo-arclength-free continuation of the LCO branch in W_max/h (secant predictor, step control)."""

    MAX_STEP, MIN_STEP, MAXIT = 0.1, 2e-3, 30

    def __init__(self, hb: _HB, start: float):
        self.hb = hb
        m = hb.model
        #: W_max/h at which continuation stops (beyond the von Karman range; keeps it bounded)
        self.amp_limit = amplitude_limit(m.h, m.a, m.b)
        Xc, w, lam, self.p, self.flutter = _initial(hb, start)
        Xc, w, lam, err, it, ok = _newton(hb, Xc, w, lam, start, "amplitude", self.p)
        if not _valid(hb, Xc, lam, ok):
            raise_nonconvergence(start, lam, err)
        self.pts = [(start, Xc, w, lam, err, it)]
        self.step = self.MAX_STEP
        self.failed = None             # (amplitude, residual) where the branch could not be continued
        self.beyond_limit = False      # True when it stopped at amp_limit

    def advance(self, a_target: float) -> bool:
        """Continue the branch up to amplitude ``a_target``; False if it cannot be reached."""
        while self.failed is None and self.pts[-1][0] < a_target - 1e-12:
            if self.pts[-1][0] >= self.amp_limit - 1e-12:
                self.failed = (self.pts[-1][0], float("nan"))
                self.beyond_limit = True
                break
            a_new = min(a_target, self.pts[-1][0] + self.step, self.amp_limit)
            Xg, wg, lg = _predict(self.hb, self.pts[-1], self.pts[-2] if len(self.pts) > 1 else None, a_new)
            Xn, wn, ln, err, it, ok = _newton(self.hb, Xg, wg, lg, a_new, "amplitude", self.p, maxit=self.MAXIT)
            if _valid(self.hb, Xn, ln, ok):
                self.pts.append((a_new, Xn, wn, ln, err, it))
                self.step = min(self.MAX_STEP, 1.5 * self.step)
            else:
                self.step *= 0.5
                if self.step < self.MIN_STEP:
                    self.failed = (a_new, err)
        return self.failed is None

    def point(self) -> LCOPoint:
        a, Xc, w, lam, err, it = self.pts[-1]
        return _point(self.hb, Xc, w, lam, err, it, True)


def _failed_point(hb: _HB, lam: float, amp: float, err: float, br: "_Branch | None" = None) -> LCOPoint:
    n = hb.model.n
    note = "beyond the von Karman range" if br is not None and br.beyond_limit else "branch ended"
    return LCOPoint(float(lam), float(amp), float("nan"), np.full(n, np.nan + 0j),
                    np.full((2 * hb.H + 1, n), np.nan), float(err), 0, False, note)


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
        Points beyond the end of the continuable branch (e.g. an internal resonance) are
        returned with ``converged=False``, lambda NaN and the last residual.
    flutter : FlutterResult of the linear system
    """
    hb = _HB(model, float(yaw_deg), float(ca), int(harmonics), CubicForce.from_model(model))
    targets = sorted(float(a) for a in amplitudes)
    br = _Branch(hb, min(1e-3, 0.5 * targets[0]))
    out = []
    for k, A in enumerate(targets):
        if br.advance(A):
            out.append(br.point())
        else:
            out.append(_failed_point(hb, float("nan"), A, br.failed[1], br))
        if progress:
            progress(k + 1, len(targets), out[-1])
    return out, br.flutter


def raise_nonconvergence(amp, lam, err):
    """Harmonic balance failed at its very first (small-amplitude) point."""
    from panelflutter_cli.errors import NumericalError
    raise NumericalError(f"stage lco (lum-ntf): harmonic balance did not converge at W/h={amp:g}, "
                         f"lambda={lam:.2f} (residual {err:.2e})")


def _predict(hb, prev, older, a_new):
    """Secant predictor in amplitude (or rescaling from the last point when only one exists)."""
    a1, X1, w1, l1 = prev[:4]
    if older is None:
        amp, _ = _wmax(hb, X1)
        return X1 * (a_new / amp), w1, l1
    a0, X0, w0, l0 = older[:4]
    t = (a_new - a1) / (a1 - a0)
    return X1 + t * (X1 - X0), w1 + t * (w1 - w0), l1 + t * (l1 - l0)


def lco_at_lambdas(model: ModalModel, yaw_deg: float, ca: float, lambdas, harmonics: int = 1,
                   progress=None) -> tuple[list[LCOPoint], object]:
    """LCO amplitude at given lambda values (0 amplitude at or below the flutter boundary).

    The branch is continued in amplitude until it passes each lambda; the point is then
    solved at fixed lambda from the interpolated neighbours.
    """
    hb = _HB(model, float(yaw_deg), float(ca), int(harmonics), CubicForce.from_model(model))
    fl = flutter_boundary(model, yaw_deg, ca)
    lams = [float(x) for x in lambdas]
    n = model.n
    out: list[LCOPoint | None] = [None] * len(lams)
    br = None
    for cnt, k in enumerate(np.argsort(lams), 1):
        L = lams[k]
        if not np.isfinite(fl.lambda_cr) or L <= fl.lambda_cr:
            out[k] = LCOPoint(L, 0.0, float("nan"), np.zeros(n, complex), np.zeros((2 * hb.H + 1, n)), 0.0, 0, True)
        else:
            br = br or _Branch(hb, 1e-3)
            while br.failed is None and br.pts[-1][3] < L:
                br.advance(br.pts[-1][0] + br.step)
            if br.pts[-1][3] < L:
                out[k] = _failed_point(hb, L, float("nan"), br.failed[1] if br.failed else np.nan, br)
            else:
                # bracket [j-1, j] with lambda_{j-1} < L <= lambda_j; interpolate the guess
                lam_pts = np.array([p[3] for p in br.pts])
                j = int(np.argmax(lam_pts >= L))
                j = max(j, 1)
                a0, X0, w0, l0 = br.pts[j - 1][:4]
                a1, X1, w1, l1 = br.pts[j][:4]
                t = (L - l0) / (l1 - l0) if l1 != l0 else 1.0
                Xs, ws, _, err, it, ok = _newton(hb, X0 + t * (X1 - X0), w0 + t * (w1 - w0), L, None, "lambda",
                                                 br.p, maxit=_Branch.MAXIT)
                out[k] = _point(hb, Xs, ws, L, err, it, _valid(hb, Xs, L, ok)) if _valid(hb, Xs, L, ok) \
                    else _failed_point(hb, L, float("nan"), err)
        if progress:
            progress(cnt, len(lams), out[k])
    return out, fl
