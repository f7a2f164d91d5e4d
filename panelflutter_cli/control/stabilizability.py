"""Stabilisability first: the PBH verdict of a design at each lambda and the linear cap lambda_lin.

At each lambda of a grid :func:`linear_cap` builds the design model
(:func:`panelflutter_cli.control.statespace.design_model`), runs the PBH tests of its unstable and
marginal eigenvalues (:func:`panelflutter_cli.control.pbh.pbh_report`: uncontrollable modes from
the actuators, unobservable modes from the sensors, named by their (m, n) family), designs the
controller (:func:`panelflutter_cli.control.design.controller_design`, reduced-order where the full
design has no stabilising solution, when the configuration allows it) and takes the eigenvalues of
the closed-loop linearisation:

* ``A - B K`` (every controller), ``A - K_e C`` (the estimated controllers, LQG and LQR/EKF: the
  EKF linearised about the equilibrium is the Kalman filter of the design); with potential-flow
  aerodynamics (a full-state LQR) ``A - B K`` of the plant with its aerodynamic lag states
  (:meth:`panelflutter_cli.control.statespace.StateSpace.with_lag`), with the gain of the design
  (``control.lag_design``: on the augmented state, or on the 2n structural states only), as in the
  simulated loop;
* for LQG also the loop ``[x; x_hat]`` of
  :func:`panelflutter_cli.control.design.lqg_closed_loop_matrix` on the plant at lambda (it differs
  from the union of the two when the design lambda is fixed, ``design_lam``).

``lambda_lin`` is the last grid lambda at which the design exists and every closed-loop eigenvalue
has a negative real part; the first grid lambda where this fails and the cause (the families that
cannot be controlled or observed, or the closed-loop eigenvalue that crossed and the modes that
carry it) are reported with it. Eigenvalues only: no time integration.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panelflutter_cli.control.config import ClosedLoopConfig, Controller, Flight
from panelflutter_cli.control.design import controller_design, estimator_model, lqg_closed_loop_matrix, pad_columns
from panelflutter_cli.control.pbh import PBHReport, pbh_report
from panelflutter_cli.control.statespace import design_model
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.rom.model import ModalModel

#: Grid step of the scan, as a fraction of lambda_cr.
STEP_FRACTION = 0.02
#: The scan stops at this multiple of lambda_cr when nothing fails before.
MAX_FACTOR = 4.0


@dataclass(frozen=True)
class CapPoint:
    """The linear verdict at one lambda.

    Attributes
    ----------
    lam : float
        Dynamic pressure lambda.
    uncontrollable, unobservable : tuple of str
        Parity families (``"n even"`` ...) of the unstable or marginal eigenvalues the actuators
        cannot control / the sensors cannot observe (a mode label when it belongs to no family).
    design : {"full", "reduced", "none"}
        The design used; ``"none"`` when it failed (`cause` says why).
    max_real : float
        Largest real part of the closed-loop eigenvalues [1/s] (NaN without a design).
    stable : bool
        The design exists and ``max_real < 0``.
    cause : str
        Why the point fails ("" when stable).
    """

    lam: float
    uncontrollable: tuple
    unobservable: tuple
    design: str
    max_real: float
    stable: bool
    cause: str


@dataclass(frozen=True)
class LinearCap:
    """The scan of :func:`linear_cap`.

    Attributes
    ----------
    controller : Controller
    lambda_cr : float
        Linear flutter boundary the grid starts from.
    step : float
        Grid step ``STEP_FRACTION * lambda_cr``.
    points : tuple of CapPoint
        The grid up to and including the first failure.
    reduced_order : bool
        Whether reduced-order designs were allowed.
    """

    controller: Controller
    lambda_cr: float
    step: float
    points: tuple
    reduced_order: bool

    @property
    def grid(self) -> np.ndarray:
        """Evaluated lambdas, shape (k,)."""
        return np.array([p.lam for p in self.points])

    @property
    def max_real(self) -> np.ndarray:
        """Largest closed-loop real part per lambda [1/s], shape (k,)."""
        return np.array([p.max_real for p in self.points])

    @property
    def first_failure(self) -> CapPoint | None:
        """The first point without a stabilising design or with an unstable linearisation."""
        bad = [p for p in self.points if not p.stable]
        return bad[0] if bad else None

    @property
    def lambda_lin(self) -> float:
        """Last stable grid lambda before the first failure (NaN when the first point fails)."""
        ok = [p.lam for p in self.points if p.stable]
        return float(ok[-1]) if ok else float("nan")

    @property
    def lambda_fail(self) -> float:
        """First failing grid lambda (NaN when nothing fails up to ``MAX_FACTOR lambda_cr``)."""
        f = self.first_failure
        return float("nan") if f is None else f.lam

    @property
    def cause(self) -> str:
        """Why the design or the linearisation fails at `lambda_fail`."""
        f = self.first_failure
        if f is None:
            return f"no failure up to {self.points[-1].lam:.1f} ({MAX_FACTOR:g} lambda_cr)"
        return f"at lambda = {f.lam:.1f}: {f.cause}"


def _names(modes) -> tuple:
    return tuple(" & ".join(c.families) if c.families else c.label for c in modes)


def _crossing(F: np.ndarray, what: str, labels) -> str:
    """The closed-loop eigenvalues of ``F`` with ``Re >= 0`` and the modes carrying them."""
    # with tol = 0 the "critical" eigenvalues of the report are exactly those with Re >= 0
    rep = pbh_report(F, mode_labels=labels, tol=0.0)
    return f"{what} unstable: " + "; ".join(
        c.describe() + (f" (family {' & '.join(c.families)})" if c.families else "") for c in rep.critical)


def cap_point(model: ModalModel, flight: Flight, config: ClosedLoopConfig) -> CapPoint:
    """PBH tests, design and closed-loop eigenvalues at one lambda (module notes).

    Parameters
    ----------
    model : ModalModel
    flight : Flight
        Plant dynamic pressure, yaw [deg], aerodynamic damping coefficient.
    config : ClosedLoopConfig
        Controller (LQR, LQG or LQR/EKF), actuators, sensors, weights, design lambda (default the
        plant's) and whether reduced-order designs are allowed.

    Returns
    -------
    CapPoint
    """
    lam, ctl = float(flight.lam), config.controller
    plant = design_model(model, lam, flight.yaw_deg, flight.ca, config.actuators, config.sensors)
    rep: PBHReport = pbh_report(plant.A, plant.B, plant.C if ctl.estimated else None, model.mn)
    unc, uno = _names(rep.uncontrollable), _names(rep.unobservable)
    try:
        d = controller_design(model, flight, config)
    except NumericalError as exc:
        return CapPoint(lam, unc, uno, "none", float("nan"), False, f"no stabilising design: {exc}")
    kind = "reduced" if d.reduced else "full"
    lag = model.lag_states(lam, flight.yaw_deg, flight.ca)
    # potential flow: the loop closed on the plant with its lag states (the estimators carry them too)
    A, B, C = estimator_model(plant, lag if lag.size else None)
    K = pad_columns(d.K, A.shape[0])
    labels = {A.shape[0]: model.mn, 2 * A.shape[0]: (np.concatenate([model.mn, model.mn]) if not lag.size
                                                      else model.mn)}   # lag: the structural states' shares
    mats = [("A - B K (with the aerodynamic lag states)" if lag.size else "A - B K", A - B @ K)]
    if ctl.estimated:
        Ae, Be, Ce = d.estimator_matrices
        mats.append(("A - K_e C", Ae - d.Ke @ Ce))
    if ctl is Controller.LQG:
        mats.append(("LQG loop", lqg_closed_loop_matrix(A, B, C, K, d.Ke) if config.designed_at(lam) else np.block(
            [[A, -B @ K], [d.Ke @ C, Ae - Be @ K - d.Ke @ Ce]])))
    reals = {what: float(np.linalg.eigvals(F).real.max()) for what, F in mats}
    worst = max(reals.values())
    if worst < 0.0:
        return CapPoint(lam, unc, uno, kind, worst, True, "")
    # the LQG loop is named only when its crossing is not one of A - B K or A - K_e C (fixed design lambda)
    failing = [(what, F) for what, F in mats if reals[what] >= 0.0]
    failing = failing[:-1] if len(failing) > 1 and failing[-1][0] == "LQG loop" else failing
    parts = [_crossing(F, what, labels[F.shape[0]]) for what, F in failing]
    if d.reduced:
        parts.insert(0, "reduced-order design leaves out " + "; ".join(x.describe() for x in d.left_out))
    return CapPoint(lam, unc, uno, kind, worst, False, "; ".join(parts))


def linear_cap(model: ModalModel, lambda_cr: float, flight: Flight, config: ClosedLoopConfig,
               step_fraction: float = STEP_FRACTION, max_factor: float = MAX_FACTOR) -> LinearCap:
    """Scan ``lambda = lambda_cr (1 + k step_fraction)`` upward to the first failing :func:`cap_point`.

    Parameters
    ----------
    model : ModalModel
    lambda_cr : float
        Linear flutter boundary (first grid point).
    flight : Flight
        Yaw and ca of the scan (its lambda is not used).
    config : ClosedLoopConfig
        As :func:`cap_point`.
    step_fraction : float
        Grid step as a fraction of lambda_cr (default `STEP_FRACTION`).
    max_factor : float
        Last grid point at most ``max_factor lambda_cr`` (default `MAX_FACTOR`).

    Returns
    -------
    LinearCap
    """
    if not config.controller.feedback:
        raise ValueError("`config.controller` must be LQR, LQG or LQR/EKF.")
    if not (lambda_cr > 0 and step_fraction > 0 and max_factor >= 1):
        raise ValueError("need lambda_cr > 0, step_fraction > 0 and max_factor >= 1.")
    step = step_fraction * lambda_cr
    points = []
    for k in range(int(np.floor((max_factor - 1) / step_fraction + 1e-9)) + 1):
        p = cap_point(model, flight.at(lambda_cr + k * step), config)
        points.append(p)
        if not p.stable:
            break
    return LinearCap(config.controller, float(lambda_cr), float(step), tuple(points), bool(config.reduced_order))
