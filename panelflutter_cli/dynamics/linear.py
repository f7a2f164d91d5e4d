"""Linear flutter boundary of the damped modal system.

lambda_cr is the smallest lambda at which the damped linear modal system has an eigenvalue with a
positive real part.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panelflutter_cli.rom.model import ModalModel


@dataclass(frozen=True)
class FlutterResult:
    """Linear flutter boundary.

    Attributes
    ----------
    lambda_cr : float
        Smallest lambda at which an eigenvalue has positive real part (inf if none up to lam_max).
    frequency_hz : float
        Frequency of the destabilising eigenvalue at lambda_cr [Hz].
    modes : tuple of int
        Indices of the two modes with the largest participation in the flutter eigenvector.
    mn : tuple
        Their (m, n) labels.
    eigvec : ndarray, shape (n,)
        Complex modal flutter shape (displacement part), normalised to max |.| = 1.
    note : str
        Empty when a boundary was found; else why ``lambda_cr`` is inf (the range scanned).
    """

    lambda_cr: float
    frequency_hz: float
    modes: tuple
    mn: tuple
    eigvec: np.ndarray
    note: str = ""

    @property
    def found(self) -> bool:
        """True when the scanned range contains the flutter boundary."""
        return bool(np.isfinite(self.lambda_cr))


def state_matrix(model: ModalModel, lam: float, yaw_deg: float, ca: float) -> np.ndarray:
    """First-order system matrix (2n, 2n) of the linear modal equations, x = [q, q']."""
    M, C, K = model.linear_matrices(lam, yaw_deg, ca)
    n = model.n
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ K
    A[n:, n:] = -Minv @ C
    return A


def growth_rate(model: ModalModel, lam: float, yaw_deg: float, ca: float) -> tuple[float, complex, np.ndarray]:
    """Largest real part of the eigenvalues [1/s], that eigenvalue and its eigenvector (2n,)."""
    ev, V = np.linalg.eig(state_matrix(model, lam, yaw_deg, ca))
    k = int(np.argmax(ev.real))
    return float(ev[k].real), ev[k], V[:, k]


def flutter_boundary(model: ModalModel, yaw_deg: float, ca: float, lam_max: float = 5000.0,
                     lam_step: float = 10.0, rtol: float = 1e-7) -> FlutterResult:
    """Scan lambda upward, then bisect the first crossing of max Re(eig) through 0.

    The threshold is relative: Re > 1e-9 * omega_1 counts as unstable, so round-off on
    lightly damped modes is not reported as flutter.
    """
    tiny = 1e-9 * float(model.omega.min())
    unstable = lambda lam: growth_rate(model, lam, yaw_deg, ca)[0] > tiny
    lo = 0.0
    if unstable(lo):
        hi = 0.0
    else:
        hi = None
        lam = lam_step
        while lam <= lam_max:
            if unstable(lam):
                hi = lam
                break
            lo = lam
            lam += lam_step
        if hi is None:
            return FlutterResult(np.inf, np.nan, (), (), np.zeros(model.n, complex),
                                 f"no flutter boundary for lambda <= {lam_max:g} (every eigenvalue of the "
                                 f"damped linear system stable there)")
        while hi - lo > rtol * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    _, ev, v = growth_rate(model, hi, yaw_deg, ca)
    q = v[: model.n]
    q = q / q[np.argmax(np.abs(q))]
    part = np.abs(q) / np.abs(q).sum()
    top = tuple(int(i) for i in np.argsort(-part)[:2])
    return FlutterResult(float(hi), abs(ev.imag) / (2 * np.pi), top,
                         tuple(tuple(int(x) for x in model.mn[i]) for i in top), q)
