"""The panel's modal equations as an :class:`~panelflutter_cli.dynamics.continuation.Oscillator`.

``M q'' + (Cs + (g_a/omega0) G) q' + (K + lam A(yaw)) q + f2(q) + f3(q) = 0`` with
``g_a = sqrt(ca lam)`` (:mod:`panelflutter_cli.rom.model`); the force is cubic in q and does not
depend on q'. The amplitude is W_max/h: the largest |w| over the nodes and 256 samples of the period.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panelflutter_cli.dynamics.bifurcation import analyse, detect
from panelflutter_cli.dynamics.continuation import branch_from_hopf, trig_basis, with_settings
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.validity import amplitude_limit
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.rom.forces import CubicForce
from panelflutter_cli.rom.model import ModalModel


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
        """``(M, C, K_t, dC/dlam, dK_t/dlam)`` at lambda, each (n, n)."""
        m = self.model
        M, C, K = m.linear_matrices(lam, self.yaw_deg, self.ca)
        dC = (0.5 * np.sqrt(self.ca / lam) / m.omega0) * m.G if lam > 0 and self.ca > 0 else np.zeros_like(m.G)
        return M, C, K, dC, m.aero_stiffness(self.yaw_deg)

    def force_samples(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.cubic.force_samples(q)

    def jacobian_samples(self, q: np.ndarray, v: np.ndarray):
        return self.cubic.jacobian_samples(q), None

    def amplitude(self, X: np.ndarray) -> float:
        """W_max/h of the coefficients X (2H+1, n)."""
        H = (X.shape[0] - 1) // 2
        w = (trig_basis(H, 256) @ X) @ self.model.w_modes.T
        return float(np.abs(w).max() / self.model.h)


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


def lco_branches(model: ModalModel, yaw_deg: float, ca: float, settings, progress=None) -> PanelBranches:
    """The LCO branch born at lambda_cr, continued in lambda, with its stability and bifurcations.

    ``settings``: :class:`~panelflutter_cli.dynamics.continuation.Settings` whose ``lam_max`` and
    ``amp_max`` are multiples of lambda_cr and absolute W_max/h (the von Karman range applied here).
    """
    fl = flutter_boundary(model, yaw_deg, ca)
    if not fl.found:
        raise NumericalError(f"stage lco (continuation): {fl.note}: no LCO branch to trace")
    osc = PanelOscillator.of(model, yaw_deg, ca, fl.lambda_cr)
    s = with_settings(settings, lam_max=settings.lam_max * fl.lambda_cr, lam_min=0.0,
                      amp_max=min(settings.amp_max, amplitude_limit(model.h, model.a, model.b)))
    w_cr = 2 * np.pi * fl.frequency_hz
    res = branch_from_hopf(osc, fl.lambda_cr, w_cr, fl.eigvec, s, progress)
    if not res.points:
        raise NumericalError(f"stage lco (continuation): no point converged next to the Hopf point ({res.stop})")
    br = analyse(osc, res)
    return PanelBranches((br,), tuple(detect(osc, res.tracer, br, 0, (fl.lambda_cr, w_cr))), fl, osc)
