"""The LQG gap: why the LQG's lambda_max with the yaw-0 LE/TE patches stays far below the paper's 920.

Four measurements on ``configs/isotropic_le_te_patches.yaml`` (PZT5A only in the patch cells; for
comparison the same patches with PZT over the whole panel, ``configs/isotropic_piezo_le_te.yaml``):

1. the estimators open loop on the converged LCO (no control): steady relative error
   ``||x_hat - x|| / ||x||`` (omega-scaled state, RMS over the second half of the run) and the
   estimated against the true W_max/h, for the linear Kalman filter of the LQG and for the EKF;
2. LQG lambda_max on this study's fixed grid (below) for one-at-a-time variations of the documented
   tuning around the case's: ``control.re_scale``, ``control.design_lambda``, ``control.r``,
   ``control.sample_rate_hz``. There is no Q_e knob and none is needed: scaling Q_e and R_e by the
   same factor scales the Riccati solution P_e by it and leaves K_e = P_e C^T R_e^-1 unchanged, so
   the factor on R_e is the Q_e / R_e ratio that sets the Kalman gain;
3. the estimator's start: ``control.estimator_start`` and a longer open-loop warm-up
   (``simulation.control_on``; the controlled span after switch-on is kept at 0.98 s);
4. the candidate causes side by side: the LQR with the true state and the LQG without a voltage
   limit on the same grid, the linear cap lambda_lin, the peak voltage and saturated fraction at
   the first failure.

Grid of this study (the coarse-to-fine scan of the lambda_max protocol,
:func:`panelflutter_cli.control.lambda_max.search_lambda_max`, on the range
``simulation.search_lambda = [lambda_cr (1 + 0.02 x 8), lambda_cr (1 + 0.02 x 72)]``, without its
re-check and with one start per lambda): ``lambda_k = lambda_cr (1 + 0.02 k)``, coarse pass over every
8th k from k = 8, then every k between the last coarse success and the first coarse failure; the
first failure is the first lambda whose closed loop, started from the converged open-loop LCO, is
not suppressed (W_max/h over the last 10 % of the horizon >= simulation.wmax_tol, diverged or no
design); lambda_max is the grid lambda below it (NaN when k = 8 fails). A failure window narrower
than 8 grid steps below the first coarse failure is not seen.
"""
from __future__ import annotations

import dataclasses

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common

from panelflutter_cli.control.closedloop import simulate
from panelflutter_cli.control.config import ClosedLoopConfig, Controller, EstimatorStart, Flight
from panelflutter_cli.control.estimator_error import estimator_error
from panelflutter_cli.control.lambda_max import LambdaMaxSearch, search_lambda_max
from panelflutter_cli.control.stabilizability import linear_cap
from panelflutter_cli.control.suppression import Outcome
from panelflutter_cli.dynamics.lco_time import lco_time
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.dynamics.open_loop import OpenLoopLCO
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.plots.estimator import lqg_gap_figure

NAME = "lqg_gap"
#: one process, no workers: `run_all.py` may run it beside another one-core study
CORES = 1
#: `studies/run_all.py --quick` skips this study: it measures the full model only
HAS_QUICK = False
CASE = "isotropic_le_te_patches"
CASE_PZT_EVERYWHERE = "isotropic_piezo_le_te"
GRID_STEP = 0.02      # grid step as a fraction of lambda_cr
COARSE = 8            # coarse pass: every COARSE-th grid point
K_MAX = 72            # last grid point 2.44 lambda_cr (above the n-even cap ~2.3 lambda_cr)
CONTROLLED_S = 0.98   # horizon after switch-on [s] (the case: control_on 0.02 s, duration 1 s)
ESTIMATOR_LAMBDAS = (500.0, 600.0, 700.0, 900.0)
#: R_e factors: the documented decades 1e-4 .. 1e2 and, below them, faster filters down to 1e-8 (the
#: Kalman backward error grows as R_e falls, to 7.6e-11 at 1e-8 on this case: round-off, far below the
#: threshold of panelflutter_cli.control.riccati, whose module notes give the measurement)
#: The R_e factor of the fast filter that studies/lambda_max_isotropic.py runs through the protocol
FAST_RE = 1e-7
RE_SCALES = (1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 1e1, 1e2)
PAPER_LQG = 920.0
#: Verdicts of the case's and the best setting at these lambdas, off the grid
PROBES = (620.0, 700.0, 800.0, 920.0, 1000.0)


@dataclasses.dataclass(frozen=True)
class GridPoint:
    """One closed-loop verdict of the study grid.

    Attributes
    ----------
    lam : float
    outcome : str
        ``"suppressed"``, ``"not suppressed"``, ``"diverged"`` or ``"no design"``.
    wmax_before, wmax_after : float
        W_max/h of the open-loop LCO and over the last 10 % of the horizon.
    peak_voltage : float
        [V].
    saturated_fraction : float
        Fraction of controlled samples with an actuator at the voltage limit.
    note : str
        Why there is no design (the design error's message), else "".
    """

    lam: float
    outcome: Outcome
    wmax_before: float
    wmax_after: float
    peak_voltage: float
    saturated_fraction: float
    note: str = ""

    @property
    def suppressed(self) -> bool:
        return self.outcome == Outcome.SUPPRESSED


def grid_scan(verdict, lambda_cr: float, k_max: int = K_MAX, coarse: int = COARSE,
              step: float = GRID_STEP) -> LambdaMaxSearch:
    """The study's scan (module docstring) of ``verdict(lam) -> GridPoint``: the protocol's coarse-to-fine
    search on ``lambda_cr (1 + step k)``, k = coarse .. k_max, without re-check."""
    return search_lambda_max(verdict, lambda_cr, search_lambda=(lambda_cr * (1 + step * coarse),
                                                                lambda_cr * (1 + step * k_max)),
                             step=step, coarse=coarse)


def at(scan: LambdaMaxSearch, lam: float) -> GridPoint | None:
    """The evaluated point of ``scan`` at `lam` (None when it was not evaluated)."""
    return next((p for p in scan.history if np.isclose(p.lam, lam)), None)


def verdict_fn(model, case, ol: OpenLoopLCO, controller: str, control_on: float,
               design_factor: float | None = None, **over):
    """``verdict(lam) -> GridPoint``: the closed loop from the converged LCO, horizon
    ``control_on + CONTROLLED_S``, the case's settings (:meth:`ClosedLoopConfig.from_case`, no early
    exit) with ``over`` replacing fields and, with `design_factor`, the linear design at
    ``design_factor lam``."""
    if "estimator_start" in over:
        over["estimator_start"] = EstimatorStart(over["estimator_start"])
    config = ClosedLoopConfig.from_case(case, model).replace(
        controller=Controller.parse(controller), duration=control_on + CONTROLLED_S, control_on=control_on,
        early_exit=False, **over)
    yaw, ca = case.aero.yaw_deg, case.aero.ca

    def verdict(lam: float) -> GridPoint:
        cfg = config if design_factor is None else config.replace(design_lam=design_factor * lam)
        try:
            x0 = ol(lam)
        except NumericalError:   # no periodic LCO by t_max: the state after the transient, as it is
            x0 = lco_time(model, lam, yaw, ca, t_max=ol.t_max).x_final
        try:
            r = simulate(model, Flight(lam, yaw, ca), cfg, x0)
        except NumericalError as exc:
            return GridPoint(float(lam), Outcome.NO_DESIGN, float("nan"), float("nan"), 0.0, 0.0, str(exc))
        outcome = Outcome.DIVERGED if r.diverged else (Outcome.SUPPRESSED if r.suppressed else Outcome.NOT_SUPPRESSED)
        return GridPoint(float(lam), outcome, float(r.wmax_before), float(r.wmax_after), float(r.peak_voltage),
                         float(r.saturated_fraction))
    return verdict


def tuning_settings(lambda_cr: float, control_on: float) -> dict:
    """One-at-a-time variations around the case: label -> keywords of :func:`verdict_fn`."""
    base = {"control_on": control_on}
    s = {f"case (re_scale 1, design at lambda, r 1, t0, control_on {control_on:g} s)": base}
    s.update({f"re_scale {v:g}": dict(base, re_scale=v) for v in RE_SCALES if v != 1.0})
    s.update({f"design_lambda {f:g} lambda": dict(base, design_factor=f) for f in (0.8, 1.2)})
    s[f"design_lambda lambda_cr ({lambda_cr:.1f})"] = dict(base, design_lam=float(lambda_cr))
    s.update({f"r {v:g}": dict(base, r=v) for v in (0.1, 10.0)})
    s["sample_rate_hz 40000"] = dict(base, sample_rate_hz=4e4)
    s["estimator_start switch_on"] = dict(base, estimator_start="switch_on")
    s.update({f"control_on {t:g} s": {"control_on": t} for t in (0.0, 0.1, 0.3)})
    s["estimator_start switch_on, re_scale 1e-4"] = dict(base, estimator_start="switch_on", re_scale=1e-4)
    s["estimator_start switch_on, re_scale 1e-7"] = dict(base, estimator_start="switch_on", re_scale=1e-7)
    s["control_on 0.1 s, re_scale 1e-7"] = {"control_on": 0.1, "re_scale": 1e-7}
    return s


def main(quick: bool = False) -> dict:
    """The study; its scans run no stage, so a warm run reads the result back (:func:`studies.common.memo`)."""
    out = common.memo(NAME, {"quick": quick}, lambda: _compute(quick))
    out["files"] = {"json": str(common.save_json(NAME, out))}
    return out


def _compute(quick: bool) -> dict:
    mesh = common.mesh_overrides(quick, full=10, coarse=6)
    case = common.case(CASE, mesh + ["control.controller=lqg"])
    model = common.model_of(case)
    yaw, ca = case.aero.yaw_deg, case.aero.ca
    lam_cr = float(flutter_boundary(model, yaw, ca).lambda_cr)
    ol = OpenLoopLCO(model, yaw, ca)
    config = ClosedLoopConfig.from_case(case, model)
    act, sens = config.actuators, config.sensors
    # 1. estimators open loop on the LCO, both models
    est = {CASE: [estimator_error(model, lam, yaw, ca, ol(lam), act, sens) for lam in ESTIMATOR_LAMBDAS]}
    est[f"{CASE}, re_scale {FAST_RE:g}"] = [estimator_error(model, lam, yaw, ca, ol(lam), act, sens, re_scale=FAST_RE)
                                         for lam in ESTIMATOR_LAMBDAS]
    x_small = np.zeros(2 * model.n)
    x_small[0] = 1e-8 * model.h
    linear = {f: estimator_error(model, ESTIMATOR_LAMBDAS[1], yaw, ca, x_small, act, sens, nonlinear=False,
                                 sample_rate_hz=f, duration=0.3) for f in (1e4, 2e4)}
    re_est = {}
    for v in RE_SCALES:
        try:
            re_est[v] = estimator_error(model, ESTIMATOR_LAMBDAS[1], yaw, ca, ol(ESTIMATOR_LAMBDAS[1]), act, sens,
                                        re_scale=v)
        except NumericalError:   # no stabilising Kalman design
            continue
    case_pz = common.case(CASE_PZT_EVERYWHERE, mesh)
    m_pz = common.model_of(case_pz)
    ol_pz = OpenLoopLCO(m_pz, yaw, ca)
    cfg_pz = ClosedLoopConfig.from_case(case_pz, m_pz)
    lam_cr_pz = float(flutter_boundary(m_pz, yaw, ca).lambda_cr)
    est[CASE_PZT_EVERYWHERE] = [estimator_error(m_pz, lam, yaw, ca, ol_pz(lam), cfg_pz.actuators,
                                                cfg_pz.sensors) for lam in ESTIMATOR_LAMBDAS
                                if lam > 1.1 * lam_cr_pz]   # an LCO that converges within 3 s
    # 2 + 3. LQG lambda_max per setting
    on = case.simulation.control_on
    scans = {label: grid_scan(verdict_fn(model, case, ol, "lqg", **setting), lam_cr)
             for label, setting in tuning_settings(lam_cr, on).items()}
    # 4. the other readings on the same grid
    others = {"lqr (true state)": grid_scan(verdict_fn(model, case, ol, "lqr", on), lam_cr),
              "lqg, no voltage limit": grid_scan(verdict_fn(model, case, ol, "lqg", on, v_max=np.inf), lam_cr),
              "lqr-ekf": grid_scan(verdict_fn(model, case, ol, "lqr-ekf", on), lam_cr)}
    pz_case = common.case(CASE_PZT_EVERYWHERE, mesh + ["control.controller=lqg"])
    others[f"lqg, {CASE_PZT_EVERYWHERE}"] = grid_scan(verdict_fn(m_pz, pz_case, ol_pz, "lqg", on), lam_cr_pz)
    cap = linear_cap(model, lam_cr, Flight(lam_cr, yaw, ca),
                     config.replace(controller=Controller.LQG, design_lam=None, reduced_order=True))
    base = scans[next(iter(scans))]
    best = max(scans, key=lambda k: np.nan_to_num(scans[k].lambda_max, nan=-np.inf))
    settings = tuning_settings(lam_cr, on)
    probes = {k: [verdict_fn(model, case, ol, "lqg", **settings[k])(lam) for lam in PROBES]
              for k in dict.fromkeys((next(iter(scans)), best))}
    fail = at(base, base.first_failure)
    summary = [("lambda_cr, PZT in the LE/TE patch cells (host D110)", lam_cr, 449.0)]
    for name, rows in est.items():
        for e in rows:
            summary += [(f"{name} lambda {e.lam:g}: W_max/h [true, LQG estimate, EKF estimate]",
                         [e.wmax_true, e.wmax_lqg, e.wmax_ekf], None),
                        (f"{name} lambda {e.lam:g}: rel. estimation error LQG", e.rel_lqg, None),
                        (f"{name} lambda {e.lam:g}: rel. estimation error EKF", e.rel_ekf, None)]
    summary += [(f"{CASE} lambda {e.lam:g}, plant without nonlinear stiffness (1e-8 h in mode 1), {f:g} Hz: "
                 "rel. estimation error LQG (ZOH bias, O(dt))", e.rel_lqg, None) for f, e in linear.items()]
    summary += [(f"{CASE} lambda {ESTIMATOR_LAMBDAS[1]:g}, re_scale {v:g}: [rel. estimation error LQG, "
                 "W_max/h estimate]", [e.rel_lqg, e.wmax_lqg], None) for v, e in re_est.items()]
    summary += [(f"LQG lambda_max (study grid), {k}", s.lambda_max, PAPER_LQG) for k, s in scans.items()]
    summary += [(f"lambda_max (study grid), {k}", s.lambda_max, None) for k, s in others.items()]
    summary += [(f"best LQG lambda_max: {best}", scans[best].lambda_max, PAPER_LQG),
                ("linear cap lambda_lin (LQG, reduced-order designs)", cap.lambda_lin, None),
                *((f"LQG {k}: verdict at lambda {p.lam:g}", p.outcome, None) for k, v in probes.items() for p in v),
                ("LQG first failure (case settings)", base.first_failure, None),
                ("LQG first failure: outcome", None if fail is None else fail.outcome, None),
                ("LQG first failure: peak |V| [V]", None if fail is None else fail.peak_voltage, 152.0),
                ("LQG first failure: saturated fraction", None if fail is None else fail.saturated_fraction, None)]
    out = {"quick": quick, "lambda_cr": lam_cr, "grid": {"step": GRID_STEP, "coarse": COARSE, "k_max": K_MAX,
                                                         "controlled_s": CONTROLLED_S},
           "estimator": {k: [dataclasses.asdict(e) for e in v] for k, v in est.items()},
           "estimator_linear_plant": {f"{f:g}": dataclasses.asdict(e) for f, e in linear.items()},
           "estimator_re_scale": {f"{v:g}": dataclasses.asdict(e) for v, e in re_est.items()},
           "scans": {k: _scan_dict(s) for k, s in scans.items()},
           "others": {k: _scan_dict(s) for k, s in others.items()},
           "probes": {k: [dataclasses.asdict(p) for p in v] for k, v in probes.items()},
           "lambda_lin": cap.lambda_lin, "lambda_lin_cause": cap.cause, "best": best, "summary": summary}
    return out


def _scan_dict(s: LambdaMaxSearch) -> dict:
    return {"lambda_max": s.lambda_max, "lambda_fail": s.first_failure,
            "points": [dict(dataclasses.asdict(p)) for p in s.history]}


def plot(res):
    """Estimation error against W_max/h and lambda_max per setting."""
    return common.save_png(lqg_gap_figure(res, PAPER_LQG), NAME, cases=(CASE,))


if __name__ == "__main__":
    plot(common.cli_main(main))
