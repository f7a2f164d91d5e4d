"""The panel's modal equations as an :class:`~panelflutter_cli.dynamics.continuation.Oscillator`.

``M q'' + (Cs + (g_a/omega0) G) q' + (K + lam A(yaw)) q + f2(q) + f3(q) = 0`` with
``g_a = sqrt(ca lam)`` (:mod:`panelflutter_cli.rom.model`); the force is cubic in q and does not
depend on q'. The amplitude is W_max/h: the largest |w| over the nodes and 256 samples of the period.

With potential-flow aerodynamics (:class:`panelflutter_cli.aero.model.PotentialFlow` on the model) the
linear load is the rational fit ``q a (A0 + A1 p + sum_j B_j p / (p + g_j))`` of ``p = s a / U``: its
instantaneous part is in :meth:`PanelOscillator.matrices`, and the lag part, linear, is eliminated per
harmonic: at harmonic h of the frequency w it is the complex matrix ``G_h = q a sum_j B_j p_h / (p_h + g_j)``,
``p_h = i h w a / U``, acting on the cosine and sine coefficients ``(a_h, b_h)`` as the real block
``[[Re G_h, Im G_h], [-Im G_h, Re G_h]]`` (:meth:`PanelOscillator.harmonic_terms`; nothing on the mean term).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from panelflutter_cli.dynamics.bifurcation import analyse, detect
from panelflutter_cli.dynamics.branch_switch import switch_all
from panelflutter_cli.dynamics.continuation import branch_from_hopf, trig_basis, with_settings
from panelflutter_cli.dynamics.linear import flutter_boundary, state_matrix
from panelflutter_cli.dynamics.scan import bisect
from panelflutter_cli.dynamics.validity import amplitude_limit
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.rom.forces import CubicForce
from panelflutter_cli.rom.model import ModalModel


#: Samples of the period over which W_max/h is taken.
AMPLITUDE_SAMPLES = 256


@dataclass(frozen=True)
class PanelOscillator:
    """The modal panel at one yaw angle and ``ca``; lambda is the continuation parameter.

    Attributes
    ----------
    model : ModalModel
    yaw_deg, ca : float
    cubic : CubicForce
    lam_scale : float
        Arclength scale of lambda (e.g. lambda_cr).
    """

    model: ModalModel
    yaw_deg: float
    ca: float
    cubic: CubicForce
    lam_scale: float
    degree: int = 3

    @classmethod
    def of(cls, model: ModalModel, yaw_deg: float, ca: float, lam_scale: float) -> "PanelOscillator":
        return cls(model, float(yaw_deg), float(ca), CubicForce.from_model(model), float(lam_scale))

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def x_scale(self) -> float:
        """The thickness h [m] (q_r is the peak |w| of mode r)."""
        return float(self.model.h)

    def matrices(self, lam: float):
        """``(M, C, K_t, dC/dlam, dK_t/dlam)`` at lambda, each (n, n) (with potential flow: of the fit's
        instantaneous part, ``K + q a A0`` and ``Cs + q a (a/U) A1`` with ``q a`` linear in lambda and
        ``U / a`` like its square root)."""
        m = self.model
        M, C, K = m.linear_matrices(lam, self.yaw_deg, self.ca)
        if m.aero is not None:
            f, qa1 = m.aero.fit, m.aero.qa(m, 1.0)
            if not lam > 0:
                return M, C, K, np.zeros_like(M), qa1 * f.A0
            dC = 0.5 * (m.aero.qa(m, lam) / m.aero.u_over_a(m, lam, self.ca)) / lam * f.A1
            return M, C, K, dC, qa1 * f.A0
        dC = (0.5 * np.sqrt(self.ca / lam) / m.omega0) * m.G if lam > 0 and self.ca > 0 else np.zeros_like(m.G)
        return M, C, K, dC, m.aero_stiffness(self.yaw_deg)

    def harmonic_terms(self, H: int, w: float, lam: float):
        """The lag part of the potential-flow load on the coefficients ``(X_0, a_1, b_1, ..., b_H)``
        (module docstring) and its derivatives in w and lambda: ``(L, dL/dw, dL/dlam)``, each
        ((2H+1) n, (2H+1) n); None without lag states."""
        m = self.model
        if m.aero is None or m.aero.fit.poles.size == 0 or not lam > 0:
            return None
        f, n = m.aero.fit, self.n
        qa, ua = m.aero.qa(m, lam), m.aero.u_over_a(m, lam, self.ca)
        L, Lw, Ll = (np.zeros(((2 * H + 1) * n,) * 2) for _ in range(3))
        for h in range(1, H + 1):
            p = 1j * h * w / ua
            r = p / (p + f.poles)                             # (n_lag,)
            dr = f.poles / (p + f.poles) ** 2                 # d r / d p
            G = qa * np.einsum("j,jrs->rs", r, f.B)
            Gp = qa * np.einsum("j,jrs->rs", dr, f.B)          # d G / d p
            Gw = Gp * (1j * h / ua)                            # d p / d w = i h a / U
            Gl = G / lam + Gp * (-0.5 * p / lam)               # q a ~ lam, p ~ lam^(-1/2)
            i = slice((2 * h - 1) * n, (2 * h + 1) * n)
            for out, g in ((L, G), (Lw, Gw), (Ll, Gl)):
                out[i, i] = np.block([[g.real, g.imag], [-g.imag, g.real]])
        return L, Lw, Ll

    def lag_states(self, lam: float):
        """The model's lag states at lambda (:class:`~panelflutter_cli.rom.lag.LagStates`; size 0 without),
        the time-domain form of :meth:`harmonic_terms` (Hill's method keeps them,
        :mod:`panelflutter_cli.dynamics.floquet`)."""
        return self.model.lag_states(lam, self.yaw_deg, self.ca)

    def force_samples(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.cubic.force_samples(q)

    def jacobian_samples(self, q: np.ndarray, v: np.ndarray):
        return self.cubic.jacobian_samples(q), None

    def amplitude(self, X: np.ndarray) -> float:
        """W_max/h of the coefficients X (2H+1, n)."""
        H = (X.shape[0] - 1) // 2
        w = (trig_basis(H, AMPLITUDE_SAMPLES) @ X) @ self.model.w_modes.T
        return float(np.abs(w).max() / self.model.h)

    def amplitude_gradient(self, X: np.ndarray) -> tuple[float, np.ndarray]:
        """W_max/h of X (2H+1, n) and its gradient with respect to X (flattened, shape ((2H+1) n,))."""
        m = self.model
        B = trig_basis((X.shape[0] - 1) // 2, AMPLITUDE_SAMPLES)
        w = (B @ X) @ m.w_modes.T                                      # (samples, n_nodes)
        j, i = np.unravel_index(np.argmax(np.abs(w)), w.shape)
        grad = np.sign(w[j, i]) * np.outer(B[j], m.w_modes[i]) / m.h
        return float(abs(w[j, i]) / m.h), grad.ravel()


@dataclass(frozen=True)
class HopfPoint:
    """A pair of eigenvalues of the linear modal system crossing the imaginary axis.

    Attributes
    ----------
    lam, omega : float
        Where (omega [rad/s]).
    eigvec : ndarray, complex, shape (n,)
        Displacement part of the critical eigenvector.
    gaining : bool
        True when the pair becomes unstable with increasing lambda (lambda_cr is the first such point).
    """

    lam: float
    omega: float
    eigvec: np.ndarray
    gaining: bool


def _n_unstable(model, lam, yaw, ca, tiny) -> int:
    ev = np.linalg.eigvals(state_matrix(model, lam, yaw, ca))
    return int(np.sum((ev.real > tiny) & (ev.imag > 0)))


def hopf_points(model: ModalModel, yaw_deg: float, ca: float, lam_max: float, lam_step: float,
                rtol: float = 1e-9) -> list[HopfPoint]:
    """Hopf points of the trivial solution in (0, lam_max]: scan at ``lam_step``, bisect each change of
    the number of unstable oscillatory pairs (threshold 1e-9 omega_1, as :func:`flutter_boundary`;
    :func:`panelflutter_cli.dynamics.scan.bisect`)."""
    tiny = 1e-9 * float(model.omega.min())
    out = []
    grid = np.arange(0.0, lam_max + lam_step, lam_step)
    counts = [_n_unstable(model, L, yaw_deg, ca, tiny) for L in grid]
    for k in range(1, grid.size):
        if counts[k] == counts[k - 1]:
            continue
        c_lo = counts[k - 1]
        lam = bisect(lambda x, _: (_n_unstable(model, x, yaw_deg, ca, tiny) != c_lo, None),
                     grid[k - 1], grid[k], rtol).mid
        ev, V = np.linalg.eig(state_matrix(model, lam, yaw_deg, ca))
        up = np.flatnonzero(ev.imag > 0)
        j = up[np.argmin(np.abs(ev.real[up]))]
        q = V[: model.n, j]
        out.append(HopfPoint(float(lam), float(ev[j].imag), q / q[np.argmax(np.abs(q))], counts[k] > c_lo))
    return out


@dataclass(frozen=True)
class PanelBranches:
    """LCO branches of a panel at one flight condition.

    Attributes
    ----------
    branches : tuple of :class:`~panelflutter_cli.dynamics.bifurcation.Branch`
    bifurcations : tuple of :class:`~panelflutter_cli.dynamics.bifurcation.Bifurcation`
    flutter : FlutterResult
    osc : PanelOscillator
    """

    branches: tuple
    bifurcations: tuple
    flutter: object
    osc: PanelOscillator


def lco_branches(model: ModalModel, yaw_deg: float, ca: float, settings, progress=None,
                 switching: bool = False) -> PanelBranches:
    """The LCO branches born at the Hopf points of the trivial solution up to ``lam_max``, continued in
    lambda, with their stability and bifurcations (lambda_cr first; a Hopf point where an earlier
    branch ended starts no new one). ``switching``: also the branches switched at their branch points
    and period doublings (:func:`panelflutter_cli.dynamics.branch_switch.switch_all`), after them.

    ``settings``: :class:`~panelflutter_cli.dynamics.continuation.Settings` whose ``lam_max`` and
    ``amp_max`` are multiples of lambda_cr and absolute W_max/h (the von Karman range applied here).
    """
    fl = flutter_boundary(model, yaw_deg, ca)
    if not fl.found:
        raise NumericalError(f"stage lco (continuation): {fl.note}: no LCO branch to trace")
    osc = PanelOscillator.of(model, yaw_deg, ca, fl.lambda_cr)
    s = with_settings(settings, lam_max=settings.lam_max * fl.lambda_cr, lam_min=0.0,
                      amp_max=min(settings.amp_max, amplitude_limit(model.h, model.a, model.b)))
    hopfs = [HopfPoint(fl.lambda_cr, 2 * np.pi * fl.frequency_hz, fl.eigvec, True)]
    hopfs += [h for h in hopf_points(model, yaw_deg, ca, s.lam_max, 0.01 * fl.lambda_cr)
              if abs(h.lam - fl.lambda_cr) > 1e-6 * fl.lambda_cr]
    branches, bifs, reached, tracers = [], [], [], []
    for hp in hopfs:
        if any(abs(hp.lam - l) < 1e-3 * hp.lam and abs(hp.omega - w) < 1e-3 * hp.omega for l, w in reached):
            continue                      # a branch already continued ends there
        res = branch_from_hopf(osc, hp.lam, hp.omega, hp.eigvec, s, progress)
        if not res.points:
            continue
        br = analyse(osc, res)
        found = detect(osc, res.tracer, br, len(branches), (hp.lam, hp.omega))
        # supercritical: the branch lies on the side where the critical pair is unstable
        up = res.points[0].tangent[-1] > 0
        found[0] = dataclasses.replace(found[0], note="supercritical" if up == hp.gaining else "subcritical")
        branches.append(br)
        tracers.append(res.tracer)
        bifs += found
        if res.end_hopf is not None:
            reached.append(res.end_hopf)
    if not branches:
        raise NumericalError("stage lco (continuation): no point converged next to the Hopf points")
    if switching:
        more, more_bifs = switch_all(osc, tracers, branches, bifs, s, progress)
        branches, bifs = branches + more, bifs + more_bifs
    return PanelBranches(tuple(branches), tuple(bifs), fl, osc)
