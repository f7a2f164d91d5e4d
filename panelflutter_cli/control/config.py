"""The closed loop of a case as typed values: the controller, the flight condition and :class:`ClosedLoopConfig`.

:meth:`ClosedLoopConfig.from_case` is the one place where the case's ``control``, ``sensors``,
``simulation`` and ``piezo`` sections (and the gain choice of ``robust.gains``) become the settings
of a closed-loop run; below it nothing reads the case or compares mode names as strings. The
guards :func:`require_first_order`, :func:`require_unheated` and :func:`require_closed_loop` say
what the closed loop supports (exit 2 otherwise).
"""
from __future__ import annotations

import dataclasses
from enum import IntEnum, StrEnum

import numpy as np

from panelflutter_cli.control.schedule import GainSchedule
from panelflutter_cli.dynamics.plant import Linearization
from panelflutter_cli.errors import CaseError

__all__ = ["ClosedLoopConfig", "Controller", "EstimatorStart", "Flight", "displacement_matrix", "io_plan",
           "require_closed_loop", "require_first_order", "require_piston", "require_unheated", "sensor_count"]

#: Default controller / estimator rate [Hz]: about 10 x the highest retained mode of the 16-mode panels.
DEFAULT_SAMPLE_RATE_HZ = 10_000.0


class Controller(IntEnum):
    """Controller of the closed loop; the value is what the compiled loop dispatches on, the
    :attr:`label` the case's and the outputs' name."""

    NONE = 0
    LQR = 1
    LQG = 2
    LQR_EKF = 3

    @property
    def label(self) -> str:
        """``"none"``, ``"lqr"``, ``"lqg"`` or ``"lqr-ekf"`` (``control.controller``)."""
        return self.name.lower().replace("_", "-")

    @classmethod
    def parse(cls, name: str) -> "Controller":
        """The member of a label; ValueError naming the labels otherwise."""
        for c in cls:
            if c.label == name:
                return c
        raise ValueError(f"`controller` must be one of {[c.label for c in cls]}, got {name!r}.")

    @property
    def feedback(self) -> bool:
        """A controller that applies voltages (every one but :attr:`NONE`)."""
        return self is not Controller.NONE

    @property
    def estimated(self) -> bool:
        """The control uses a state estimate (LQG: fixed-gain Kalman filter; LQR/EKF: the EKF)."""
        return self in (Controller.LQG, Controller.LQR_EKF)


class EstimatorStart(StrEnum):
    """When the estimator starts from ``x_hat = 0`` (``control.estimator_start``): at t = 0 of the
    run, running through the open-loop phase, or at switch-on."""

    T0 = "t0"
    SWITCH_ON = "switch_on"


@dataclasses.dataclass(frozen=True)
class Flight:
    """A flight condition of the modal equations.

    Attributes
    ----------
    lam : float
        Nondimensional dynamic pressure lambda [-].
    yaw_deg : float
        Flow yaw [deg].
    ca : float
        Aerodynamic damping coefficient [-].
    """

    lam: float
    yaw_deg: float
    ca: float

    def at(self, lam: float) -> "Flight":
        """The same yaw and ``ca`` at another lambda."""
        return dataclasses.replace(self, lam=float(lam))


@dataclasses.dataclass(frozen=True, eq=False)
class ClosedLoopConfig:
    """Everything a closed-loop run needs besides the model, the flight condition and the start state.

    Attributes
    ----------
    controller : Controller
    actuators : tuple of int or None
        Actuator patches (indices into ``model.patch_names``); None: every patch.
    sensors : "charge" or ndarray, shape (p, n)
        ``"charge"``: the charge of every actuator patch; else the sensor rows acting on q
        (:func:`io_plan`).
    r : float
        LQR control weight ``R = r I``.
    v_max : float
        Voltage limit ``|V| <= v_max`` [V] (inf: none).
    sample_rate_hz : float
        Controller / estimator rate [Hz].
    linearization : Linearization
        EKF covariance linearisation (secant or Jacobian).
    noise_frame : {"scaled", "physical"}
        Frame of paper eq. 33 (:func:`panelflutter_cli.control.design.design_gains`).
    re_mode : str
        ``R_e`` of paper eq. 33 (:func:`panelflutter_cli.control.riccati.measurement_noise`).
    re_scale : float
        Factor on ``R_e``.
    design_lam : float or None
        Lambda of the linear design (None: the simulated lambda).
    reduced_order : bool
        Reduced-order design where the full one has no stabilising solution.
    lag_design : {"augmented", "quasi-steady"}
        With potential-flow lag states: the LQR of the plant with them, or of the fit's instantaneous
        part alone (:func:`panelflutter_cli.control.design.design_gains`; ``control.lag_design``).
    estimator_start : EstimatorStart
    duration : float
        Horizon [s].
    control_on : float
        Switch-on time [s].
    wmax_tol : float
        Suppression criterion on W_max/h over the last 10 % of the horizon.
    slow_decay_max_s : float
        Largest extrapolated time to ``wmax_tol`` [s] of a "decaying slowly" run
        (:func:`panelflutter_cli.control.suppression.classify`; ``simulation.slow_decay_max_s``).
    confirm_duration : float
        Horizon [s] of the run that confirms a "decaying slowly" start
        (:func:`panelflutter_cli.control.suppression.confirm_slow_decay`, run by
        :func:`panelflutter_cli.control.family.evaluate_family` when longer than ``duration``;
        ``simulation.recheck_duration``); 0: none.
    early_exit : bool
        Whether runs may stop early as suppressed (:mod:`panelflutter_cli.control.early_exit`; the
        lambda_max protocol and the Monte Carlo set it per lambda where the sampled loop is stable).
    gains : GainSchedule
        The gains against yaw (``robust.gains``; exact by default).
    record_every : int
        Controller samples per recorded sample.
    max_omega_dt : float
        RK4 substeps per sample so that ``(dt / nsub) max|eig(A)| <= max_omega_dt``.
    """

    controller: Controller = Controller.LQR_EKF
    actuators: tuple | None = None
    sensors: object = "charge"
    r: float = 1.0
    v_max: float = float("inf")
    sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ
    linearization: Linearization = Linearization.SECANT
    noise_frame: str = "scaled"
    re_mode: str = "diag"
    re_scale: float = 1.0
    design_lam: float | None = None
    reduced_order: bool = False
    lag_design: str = "augmented"
    estimator_start: EstimatorStart = EstimatorStart.T0
    duration: float = 0.2
    control_on: float = 0.0
    wmax_tol: float = 1e-3
    slow_decay_max_s: float = float("inf")
    confirm_duration: float = 0.0
    early_exit: bool = False
    gains: GainSchedule = GainSchedule()
    record_every: int = 4
    max_omega_dt: float = 0.5

    def __post_init__(self):
        if not isinstance(self.controller, Controller):
            raise TypeError("`controller` must be a Controller (Controller.parse(name) reads a label).")
        if not (self.duration > 0 and self.sample_rate_hz > 0):
            raise ValueError("`duration` and `sample_rate_hz` must be positive.")
        if not self.v_max > 0:
            raise ValueError("`v_max` must be positive.")
        EstimatorStart(self.estimator_start)

    @classmethod
    def from_case(cls, case, model) -> "ClosedLoopConfig":
        """The closed loop of ``case`` on ``model`` (its patch names resolve the actuators and sensors).

        CaseError (exit 2) when the controller rate is below twice the highest retained mode
        frequency: a sampled controller cannot act on a mode above its Nyquist frequency.
        """
        from panelflutter_cli.control.suppression import slow_decay_bound

        c, s = case.control, case.simulation
        controller = Controller.parse(c.controller)
        f_max = float(np.max(model.omega)) / (2 * np.pi)
        if controller.feedback and c.sample_rate_hz < 2.0 * f_max:
            raise CaseError(f"control.sample_rate_hz: {c.sample_rate_hz:g} Hz is below twice the highest retained "
                            f"mode frequency ({f_max:.1f} Hz); allowed: >= {2.0 * f_max:.0f} Hz "
                            f"(about 10 x, the default 10000 Hz, is advisable)")
        act, sensors = io_plan(model, case)
        return cls(controller=controller, actuators=tuple(act), sensors=sensors, r=c.r,
                   v_max=float(case.v_max() or np.inf), sample_rate_hz=c.sample_rate_hz,
                   linearization=Linearization[c.ekf_linearization.upper()], re_scale=c.re_scale,
                   design_lam=c.design_lambda, reduced_order=c.reduced_order, lag_design=c.lag_design,
                   estimator_start=EstimatorStart(c.estimator_start), duration=s.duration,
                   control_on=s.control_on, wmax_tol=s.wmax_tol, slow_decay_max_s=slow_decay_bound(s),
                   confirm_duration=s.recheck_duration, early_exit=s.early_exit,
                   gains=GainSchedule.from_case(case))

    @property
    def dt(self) -> float:
        """Controller sample period [s]."""
        return 1.0 / self.sample_rate_hz

    def with_horizon(self, duration: float) -> "ClosedLoopConfig":
        """The same loop over another horizon [s] (the re-check horizon of the lambda_max protocol)."""
        return dataclasses.replace(self, duration=float(duration))

    def replace(self, **kw) -> "ClosedLoopConfig":
        """A copy with fields replaced (:func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **kw)

    def design_lambda(self, lam: float) -> float:
        """The lambda of the design when the plant runs at ``lam``."""
        return float(lam if self.design_lam is None else self.design_lam)

    def designed_at(self, lam: float) -> bool:
        """Whether the design model is the plant at ``lam`` (no fixed design lambda, or that lambda)."""
        return self.design_lam is None or self.design_lam == lam


def sensor_count(config: ClosedLoopConfig) -> int:
    """Number of sensors (rows of the output matrix) of a loop: the actuator patches' charges, or the
    rows of the sensor matrix."""
    if not isinstance(config.sensors, str):
        return int(np.asarray(config.sensors).shape[0])
    if config.actuators is None:
        raise ValueError("`config.actuators` None (every patch): the sensor count is the model's patch count.")
    return len(config.actuators)


def displacement_matrix(model, points) -> np.ndarray:
    """Rows mapping q to w at each point (bilinear interpolation on the node grid), shape (p, n) [1]."""
    x, y = model.nodes[:, 0], model.nodes[:, 1]
    xs, ys = np.unique(x), np.unique(y)
    W = model.w_modes.reshape(ys.size, xs.size, -1)
    rows = []
    for px, py in points:
        i = int(np.clip(np.searchsorted(xs, px) - 1, 0, xs.size - 2))
        j = int(np.clip(np.searchsorted(ys, py) - 1, 0, ys.size - 2))
        tx = (px - xs[i]) / (xs[i + 1] - xs[i]); ty = (py - ys[j]) / (ys[j + 1] - ys[j])
        rows.append((1 - tx) * (1 - ty) * W[j, i] + tx * (1 - ty) * W[j, i + 1]
                    + (1 - tx) * ty * W[j + 1, i] + tx * ty * W[j + 1, i + 1])
    return np.array(rows)


def io_plan(model, case):
    """Actuator indices (into the model's patches) and the sensor matrix or ``'charge'``."""
    names = list(model.patch_names)
    act = list(range(len(names))) if case.control.actuators is None else [names.index(n) for n in case.control.actuators]
    if case.sensors.kind == "displacement":
        sensors = displacement_matrix(model, case.sensors.points)
    elif case.sensors.patches is None and case.control.actuators is None:
        sensors = "charge"
    else:
        sel = act if case.sensors.patches is None else [names.index(n) for n in case.sensors.patches]
        sensors = model.Cq[sel]
    return act, sensors


def require_first_order(case, what: str, lag_states: bool = False) -> None:
    """Refuse third-order piston theory or potential flow where only the first-order closed loop exists
    (exit 2).

    The yaw sweep, the Monte Carlo, the layout search and the estimators integrate the first-order
    aerodynamics; third-order piston theory is built for ``flutter lco`` (``lco.method: time``). With
    ``lag_states`` (``flutter simulate``, with or without ``--find-lambda-max``, and ``flutter sweep-yaw``) potential flow is
    accepted for every controller on all modes: the LQR is designed on the plant with its lag states or on
    the fit's instantaneous part (``control.lag_design``), the estimators (LQG, LQR/EKF) run on the plant
    with its lag states (``Ke`` (2n + n_a, p)), and the simulated plant carries the lag states.
    """
    if lag_states and case.aero.theory == "potential-flow":
        if case.control.family != "all":
            raise CaseError(f"control.family: {what} with aero.theory potential-flow runs on all modes (got "
                            f"{case.control.family}); allowed: all")
        return
    if case.aero.theory != "first-order":
        extra = (" (flutter simulate, with or without --find-lambda-max, and sweep-yaw run it with every "
                 "controller; robust, optimize, place and export do not take the aerodynamic lag states yet)"
                 if case.aero.theory == "potential-flow" else "")
        raise CaseError(f"aero.theory: {what} runs first-order piston theory only (got {case.aero.theory}){extra}; "
                        f"allowed: first-order (third-order: flutter lco with lco.method time; potential-flow: "
                        f"flutter lco, flutter simulate and flutter sweep-yaw)")


def require_piston(case, what: str) -> None:
    """Refuse potential-flow aerodynamics where only the piston-theory matrices are used (exit 2)."""
    if case.aero.theory == "potential-flow":
        raise CaseError(f"aero.theory: {what} uses the piston-theory aerodynamic matrices (got potential-flow, "
                        f"whose lag states it does not take); allowed: first-order or third-order "
                        f"(potential-flow: flutter lco, flutter simulate and flutter sweep-yaw)")


def require_unheated(case, what: str) -> None:
    """Refuse a heated case where the analysis uses the unheated panel (exit 2).

    The closed-loop kernel, the lambda_max protocol, the yaw sweep, the robustness runs and the
    linear exports (``place``, ``export``) are built on the unheated stiffness ``K`` with no thermal
    force; the heated modal equations are integrated by ``flutter lco`` and ``flutter thermal-map``.
    """
    t = case.thermal
    if t.delta_T != 0.0 or t.gradient != 0.0:
        field = "thermal.delta_T" if t.delta_T != 0.0 else "thermal.gradient"
        raise CaseError(f"{field}: {what} analyses the unheated panel only (got thermal.delta_T = {t.delta_T:g} K, "
                        f"thermal.gradient = {t.gradient:g} K); allowed: thermal.delta_T 0 and thermal.gradient 0 "
                        f"(heated panels: flutter lco, flutter thermal-map)")


def require_closed_loop(case, what: str, lag_states: bool = False) -> None:
    """What the closed loop supports: first-order piston theory (:func:`require_first_order`; with
    ``lag_states`` also potential flow under a full-state LQR) on the unheated panel
    (:func:`require_unheated`); exit 2 otherwise."""
    require_first_order(case, what, lag_states)
    require_unheated(case, what)
