"""The panel's modal equations as an :class:`~panelflutter_cli.dynamics.continuation.Oscillator`.

``M q'' + (Cs + (g_a/omega0) G) q' + (K + lam A(yaw)) q + f2(q) + f3(q) = 0`` with
``g_a = sqrt(ca lam)`` (:mod:`panelflutter_cli.rom.model`); the force is cubic in q and does not
depend on q'. The amplitude is W_max/h: the largest |w| over the nodes and 256 samples of the period.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panelflutter_cli.dynamics.continuation import trig_basis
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
