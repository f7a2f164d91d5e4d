"""Case sections of the analyses: aerodynamics, damping, LCO, control, sensors, simulation, placement, sweep."""
from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import AfterValidator, Field, StrictBool, ValidationInfo, field_validator, model_validator

from panelflutter_cli.case.fields import Int, NonNegReal, PosReal, Real, YawDeg, _Model
from panelflutter_cli.case.flight import Flight
from panelflutter_cli.case.limits import MAX_DURATION_S
from panelflutter_cli.case.quantities import Hertz, Kelvin, MetresAny, Seconds, SecondsNonNeg
from panelflutter_cli.case.structure import PatchSpec


class Aero(_Model):
    """Aerodynamics: piston theory (first order, or third order with ``theory: third-order``) or
    linearised potential flow (``theory: potential-flow``, :mod:`panelflutter_cli.aero`); ``lambda`` and
    ``ca``, or the ``flight`` condition they follow from (:mod:`panelflutter_cli.case.flight`)."""

    yaw_deg: YawDeg = 0.0
    lam: NonNegReal = Field(0.0, alias="lambda")
    ca: NonNegReal = 0.01
    flight: Flight | None = Field(None, description=(
        "flight condition instead of lambda and ca: {mach, dynamic_pressure_pa, density_kg_m3} or {mach, "
        "altitude_m} (ICAO standard atmosphere, geometric altitude), gamma (1.4); lambda = 2 q a^3/(beta D110) "
        "and ca = (rho a/(rho h)) (M^2-2)^2/beta^5 (paper eq. 10) of the lambda-reference stack (with "
        "potential-flow: ca = (rho a/(rho h))/beta, i.e. a omega0/U = sqrt(ca/lambda)); its mach sets aero.mach"))
    #: whose D110 (and areal mass, in omega0) normalises lambda: ``host`` = ``panel.layers`` (the
    #: panel without patches), ``laminate`` = the piezo laminate (``piezo.stack`` if given, else
    #: ``panel.layers``); the two agree when the case has no ``piezo.stack``.
    lambda_reference: Literal["host", "laminate"] = "host"
    theory: Literal["first-order", "third-order", "potential-flow"] = Field(
        "first-order", description="Piston theory: `first-order` (the linear terms only) or `third-order` "
        "(Ashley-Zartarian: adds the quadratic and cubic terms of the downwash, "
        "panelflutter_cli.rom.piston); the linear terms, hence lambda_cr, are the same in both. "
        "`potential-flow`: linearised supersonic potential flow over the panel in a rigid wall at aero.mach and "
        "aero.yaw_deg, its generalised forces fitted by rational functions with aerodynamic lag states "
        "(panelflutter_cli.aero; docs/potential_flow.md).")
    mach: Annotated[Real, Field(gt=1.0)] | None = Field(
        None, description="Free-stream Mach number [-], > 1: the case's one Mach number (set by aero.flight.mach "
        "when a flight is given); required for `third-order` (it sets the quadratic and cubic coefficients) and "
        "`potential-flow` (unless aero.flight gives it). First order does not use it: lambda and ca carry the "
        "flow (it gives q [Pa] of a lambda).")
    k_max: PosReal | None = Field(
        None, description="potential-flow: largest tabulated reduced frequency omega a / U [-] of the "
        "generalised forces and their fit (default: 1.2 x that of the highest retained mode at lambda = 100 "
        "and aero.ca).")
    rfa_tolerance: Annotated[Real, Field(gt=0.0, le=0.5)] = Field(
        0.01, description="potential-flow: largest accepted relative error [1] of the rational fit of the "
        "generalised forces (0 < value <= 0.5); the fewest lag roots that meet it are used.")
    rfa_max_lags: Annotated[int, Field(ge=2, le=24)] = Field(
        16, description="potential-flow: most lag roots of the rational fit (2..24; default 16: more make "
        "ill-conditioned fits with spurious growing roots, docs/potential_flow.md); each adds one lag state per mode.")
    quadrature: Annotated[Real, Field(ge=0.5, le=4.0)] = Field(
        1.0, description="potential-flow: refinement factor [1] of the quadrature of the generalised forces "
        "(0.5..4; 1 = the default rule of panelflutter_cli.aero.model.AeroSettings).")
    gamma_gas: Annotated[Real, Field(gt=1.0, le=5.0 / 3.0)] = Field(
        1.4, description="Ratio of specific heats of the gas [-], 1 < gamma <= 5/3 (third order only).")

    @model_validator(mode="after")
    def _mach_for_third_order(self) -> "Aero":
        if self.theory in ("third-order", "potential-flow") and self.mach is None and self.flight is None:
            raise ValueError(f"aero.mach (or aero.flight) is required with theory {self.theory}; allowed: a real "
                             f"number > 1")
        if self.theory == "potential-flow" and self.flight is None and not self.ca > 0:
            raise ValueError("aero.ca must be > 0 with theory potential-flow (with lambda it sets the flow "
                             "speed, a omega0 / U = sqrt(ca / lambda)); allowed: a real number > 0 (or aero.flight)")
        return self


class Damping(_Model):
    """Structural damping."""

    modal_zeta: Annotated[Real, Field(ge=0.0, lt=1.0)] = 0.0



class Lco(_Model):
    """Limit-cycle analysis settings."""

    method: Literal["lum-ntf", "time", "both", "continuation"] = Field(
        "lum-ntf", description="lum-ntf (harmonic balance along lco.amplitudes / lco.lambda), time (time "
        "integration), both, or continuation (LCO branches from lambda_cr by pseudo-arclength continuation "
        "in lambda, with Floquet stability and bifurcations)")
    lam: Annotated[tuple[NonNegReal, ...], Field(min_length=1)] | None = Field(None, alias="lambda")
    amplitudes: Annotated[tuple[PosReal, ...], Field(min_length=1)] | None = None
    t_end: Annotated[Seconds, Field(le=MAX_DURATION_S)] = 2.0
    rtol: PosReal = 1e-4
    harmonics: Annotated[int, Field(ge=1, le=9)] = 3
    harmonics_max: Annotated[int, Field(ge=1, le=15, description=(
        "continuation: largest number of harmonics the adaptive choice may reach (1..15)"))] = 9
    energy_fraction: Annotated[float, Field(gt=0.0, lt=1.0, description=(
        "continuation: largest share of the kinetic energy in the two highest harmonics before H is raised "
        "(dimensionless, 0 < value < 1)"))] = 1e-4
    continuation_step: Annotated[float, Field(gt=0.0, le=1.0, description=(
        "continuation: first arclength step [1] in the scaled unknowns (q / h, lambda / lambda_cr, w / w_cr); "
        "0 < value <= 1"))] = 0.02
    continuation_step_max: Annotated[float, Field(gt=0.0, le=1.0, description=(
        "continuation: largest arclength step [1], same scaling (0 < value <= 1)"))] = 0.1
    continuation_lambda_max: Annotated[float, Field(gt=1.0, le=20.0, description=(
        "continuation: the branch stops beyond this multiple of lambda_cr [1] (1 < value <= 20)"))] = 3.0
    continuation_points: Annotated[int, Field(ge=2, le=5000, description=(
        "continuation: most points of the branch (2..5000)"))] = 400
    continuation_parameter: Literal["lambda", "yaw_deg", "delta_T"] = Field("lambda", description=(
        "continuation: the parameter continued: lambda (from every Hopf point at aero.yaw_deg), yaw_deg (the "
        "LCO at aero.lambda and aero.yaw_deg continued in the yaw angle [deg] over lco.continuation_yaw_range) "
        "or delta_T (the LCO at aero.lambda, aero.yaw_deg of the panel heated by thermal.delta_T continued in "
        "the uniform temperature rise [K] over lco.continuation_delta_T_range, thermal.gradient fixed)"))
    continuation_yaw_range: tuple[YawDeg, YawDeg] = Field((0.0, 90.0), description=(
        "continuation in yaw: [lo, hi] yaw angles [deg] the branch stays within, lo < hi, containing aero.yaw_deg"))
    continuation_delta_T_range: tuple[Kelvin, Kelvin] | None = Field(None, description=(
        "continuation in delta_T: [lo, hi] uniform temperature rises [K] the branch stays within, lo < hi, "
        "containing thermal.delta_T (required with lco.continuation_parameter: delta_T)"))
    branch_switching: StrictBool = Field(True, description=(
        "continuation: also follow the branches crossing at located branch points and the period-2T branches "
        "born at period doublings (from the branches born at Hopf points); true or false"))

    @field_validator("continuation_yaw_range")
    @classmethod
    def _yaw_range_ordered(cls, v):
        if not v[0] < v[1]:
            raise ValueError(f"[lo, hi] with lo < hi [deg] (got [{v[0]:g}, {v[1]:g}])")
        return v

    @field_validator("continuation_delta_T_range")
    @classmethod
    def _delta_T_range_ordered(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"[lo, hi] with lo < hi [K] (got [{v[0]:g}, {v[1]:g}])")
        return v

    @property
    def amplitude_grid(self) -> tuple[float, ...] | None:
        """``amplitudes``, or 0.1..1.6 step 0.1 when neither lambda nor amplitudes are given."""
        if self.amplitudes is None and self.lam is None:
            return tuple(round(0.1 * k, 10) for k in range(1, 17))
        return self.amplitudes


#: ``all`` or a family name of :func:`panelflutter_cli.rom.symmetry.family_name` (mirrors joined by ``+``).
FAMILY_PATTERN = r"^(all|(x|y|diag|anti)-(anti)?symmetric(\+(x|y|diag|anti)-(anti)?symmetric)*)$"


def _check_family(v: str) -> str:
    if not re.fullmatch(FAMILY_PATTERN, v):
        raise ValueError("allowed: all, or a symmetry family name <mirror>-symmetric / <mirror>-antisymmetric "
                         "with mirror x, y, diag or anti (e.g. y-symmetric; several mirrors joined by '+'); "
                         "the families of a case are listed by flutter lco / flutter simulate")
    return v


class Control(_Model):
    """Controller design settings."""

    controller: Literal["none", "lqr", "lqg", "lqr-ekf"] = "none"
    r: PosReal = 1.0
    ekf_linearization: Literal["secant", "jacobian"] = "jacobian"
    design_lambda: NonNegReal | None = None
    sample_rate_hz: Hertz = 10000.0
    actuators: tuple[str, ...] | None = None
    re_scale: PosReal = 1.0
    reduced_order: StrictBool = True
    lag_design: Literal["augmented", "quasi-steady"] = Field(
        "augmented", description="With aero.theory potential-flow (full-state LQR): 'augmented' (default) designs "
        "the LQR on the plant with its aerodynamic lag states (a linear filter of q', known with the full state), "
        "'quasi-steady' on the fit's instantaneous part alone (2n states), the lag states left to the plant. "
        "No effect with piston theory.")
    family: Annotated[str, AfterValidator(_check_family)] = Field(
        "all", description="'all' (default): design, simulate and judge on every retained mode; or the name "
        "of a symmetry family of the case at its yaw (e.g. 'y-symmetric', reported as `families` by flutter "
        "lco / simulate): the same in that family's invariant subspace only (panelflutter_cli.rom.symmetry).")
    estimator_start: Literal["t0", "switch_on"] = Field(
        "t0", description="When the LQG / LQR-EKF estimator starts from x_hat = 0: 't0' (default) at "
        "t = 0 of the closed-loop run, running through the open-loop phase [0, simulation.control_on) s "
        "on the measurements; 'switch_on' at simulation.control_on [s], the open-loop phase running "
        "without estimator.")


def _point_in_panel(v: tuple[float, float], info: ValidationInfo) -> tuple[float, float]:
    ab = (info.context or {}).get("ab")
    if ab is not None and not (0.0 <= v[0] <= ab[0] and 0.0 <= v[1] <= ab[1]):
        raise ValueError(f"point {list(v)} outside the panel [0, {ab[0]}] x [0, {ab[1]}]")
    return v


Point = Annotated[tuple[MetresAny, MetresAny], AfterValidator(_point_in_panel)]


class Sensors(_Model):
    """Measurements available to the estimator; ``points`` are [x, y] in m."""

    kind: Literal["charge", "displacement"] = "charge"
    points: tuple[Point, ...] = ()
    patches: tuple[str, ...] | None = None


class Simulation(_Model):
    """Closed-loop time simulation and the lambda_max protocol (:mod:`panelflutter_cli.control.lambda_max`)."""

    #: The horizon of every shipped closed-loop case: 0.98 s of control after a switch-on at 0.02 s.
    duration: Annotated[Seconds, Field(le=MAX_DURATION_S, description=(
        "horizon of a closed-loop run [s], from the converged open-loop LCO (0 < T <= 100)"))] = 1.0
    control_on: SecondsNonNeg = Field(0.02, description="switch-on time of the controller [s], < duration")
    wmax_tol: PosReal = 1e-3
    #: grid range [lo, hi] of the lambda_max protocol instead of the grid from lambda_cr
    search_lambda: tuple[PosReal, PosReal] | None = None
    #: accepted for the tools that read it; the lambda_max protocol (a fixed grid) does not use it
    search_tol: PosReal = 10.0
    lambda_step: Annotated[PosReal, Field(le=1.0, description=(
        "grid step of the lambda_max protocol as a fraction of lambda_cr (dimensionless, 0 < step <= 1)"))] = 0.02
    coarse_factor: Annotated[Int, Field(ge=1, le=1000, description=(
        "coarse grid of the lambda_max protocol: every this many grid points (integer 1..1000; 1 = plain "
        "fine scan)"))] = 8
    recheck_duration: Annotated[Seconds, Field(le=MAX_DURATION_S, description=(
        "horizon [s] of the re-check of the lambda_max point and the first failure (0 < T <= 100)"))] = 2.0
    slow_decay_max_s: Annotated[PosReal | None, Field(description=(
        "largest extrapolated time [s] at which a 'decaying slowly' run reaches wmax_tol; a slower decay is "
        "'persistent', a failure (> 0; default 3 x simulation.duration)"))] = None
    early_exit: Annotated[StrictBool, Field(description=(
        "lambda_max protocol runs may stop early as suppressed (true/false; "
        ":mod:`panelflutter_cli.control.early_exit`)"))] = True


class Placement(_Model):
    """Actuator/sensor placement study."""

    yaw_deg: Annotated[tuple[YawDeg, ...], Field(min_length=1)] = (0.0,)
    lam: PosReal = Field(800.0, alias="lambda")
    n_elements: Annotated[Int, Field(ge=1)] = 12
    re_mode: Literal["diag", "reg", "full"] = "diag"
    group_cover: Annotated[Real, Field(gt=0.0, le=1.0)] = 0.5


class Sweep(_Model):
    """Yaw-angle sweep and its parallel backend."""

    yaw_deg: Annotated[tuple[YawDeg, ...], Field(min_length=1)] = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
    backend: Literal["loky", "dask"] = "loky"
    scheduler: str | None = None
    configurations: dict[str, tuple[PatchSpec, ...]] | None = None


class Optimize(_Model):
    """Patch-layout search of ``flutter optimize`` (:mod:`panelflutter_cli.stages.optimize`)."""

    yaw_deg: Annotated[tuple[YawDeg, ...], Field(min_length=1, max_length=19, description=(
        "yaw angles [deg] of the objective: the minimum over them of lambda_max / lambda_cr(yaw) (1..19 values)"))] = (0.0,)
    space: Literal["rectangles", "cells"] = Field("rectangles", description=(
        "search space: rectangles (each patch an axis-aligned rectangle of cells) or cells (each patch a "
        "4-connected set of cells)"))
    n_patches: Annotated[Int, Field(ge=1, le=8, description="number of patches (1..8)")] = 2
    patch_cells: Annotated[Annotated[Int, Field(ge=1)] | None, Field(description=(
        "cells of every patch exactly (integer >= 1, >= optimize.min_patch_cells); null: any size from "
        "optimize.min_patch_cells up to the area / mass limits"))] = None
    min_patch_cells: Annotated[Int, Field(ge=1, description="fewest cells of a patch (integer >= 1)")] = 2
    max_area_fraction: Annotated[Annotated[Real, Field(gt=0.0, le=1.0)] | None, Field(description=(
        "largest share of the panel's cells covered by patches [1] (0 < value <= 1; null: no area limit)"))] = None
    max_added_mass_kg: Annotated[PosReal | None, Field(description=(
        "largest added mass [kg]: (areal mass of piezo.stack - of panel.layers) x the patch cells' area "
        "(> 0; null: no mass limit)"))] = None
    objectives: Annotated[tuple[Literal["lambda_max", "added_mass"], ...], Field(min_length=1, max_length=2, description=(
        "what is optimised: lambda_max alone (maximise the min-over-yaw lambda_max / lambda_cr) or lambda_max "
        "and added_mass (the Pareto front of both, added mass minimised)"))] = ("lambda_max",)
    population: Annotated[Int, Field(ge=2, le=1000, description="NSGA-II population size (2..1000)")] = 24
    generations: Annotated[Int, Field(ge=1, le=1000, description=(
        "NSGA-II offspring generations after the initial population (1..1000)"))] = 8
    seed: Annotated[Int, Field(ge=0, description="seed of the optimiser (integer >= 0): the same seed, the same search")] = 0
    n_verify: Annotated[Int, Field(ge=1, le=500, description=(
        "layouts verified by the nonlinear lambda_max protocol, best by the proxies first (1..500)"))] = 8
    references: tuple[Literal["case", "opt0", "opt45", "grouped"], ...] = Field(("case",), description=(
        "layouts verified beside the search's and marked on the front: case (the case's piezo.patches), "
        "opt0 / opt45 / grouped (the NFCG configurations of flutter place on the all-cells case at "
        "optimize.yaw_deg plus 0 and 45 deg)"))

    @model_validator(mode="after")
    def _sizes(self) -> "Optimize":
        if self.patch_cells is not None and self.patch_cells < self.min_patch_cells:
            raise ValueError(f"optimize.patch_cells ({self.patch_cells}) must be >= optimize.min_patch_cells "
                             f"({self.min_patch_cells})")
        if len(set(self.objectives)) != len(self.objectives) or self.objectives[0] != "lambda_max":
            raise ValueError("optimize.objectives: allowed [lambda_max] or [lambda_max, added_mass]")
        return self
