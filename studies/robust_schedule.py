"""Beyond the paper: yaw-scheduled against fixed gains for the grouped configuration (LQR/EKF), noise-free.

Same patches (``configs/isotropic_grouped_patches.yaml``), three gain choices
(:mod:`panelflutter_cli.control.schedule`): ``exact`` (the paper's: designed at the flow yaw),
``fixed`` (designed at :data:`FIXED_YAW` and used at every yaw) and ``scheduled`` (designed at
:data:`GRID` and interpolated linearly at the measured yaw). Two measures at every yaw of :data:`YAWS`:

* nonlinear: lambda_max of the lambda_max protocol (:mod:`panelflutter_cli.stages.lambda_max`: grid
  lambda_cr (1 + 0.02 k) of the flow yaw, coarse-to-fine, the open-loop LCO initial-condition family,
  re-check at 2 s) with the design of ``robust.gains``; where a choice is the exact design on the
  same plant (``fixed`` at :data:`FIXED_YAW`, ``scheduled`` at a grid yaw) the exact result is used
  (equal bit for bit: tests/test_robust_schedule.py);
* linear: ``lambda_lin``, the highest lambda of the grid ``lambda_cr(yaw 0) (1 + step k)`` (:data:`LIN_STEP`; above the
  yaw's lambda_cr; lambda_cr itself when the first fails) up to which the sampled linear closed loop
  about rest (plant at the flow yaw, gains at the measured yaw; the EKF about rest with its
  steady-state discrete gain, predicting with the design's model as in the simulation;
  :func:`panelflutter_cli.control.early_exit.sampled_radius`) is stable.

The yaw error the schedule tolerates: flow at each yaw of :data:`ERROR_FLOWS` (mid-way between grid yaws),
measured yaw ``flow - e`` for e in :data:`YAW_ERRORS` (``aero.yaw_deg = flow - e``,
``robust.mismatch.yaw.bias = e``): the largest |e| up to which, at both signs, lambda_max is not
lower than the error-free one by more than one grid step (0.02 lambda_cr of the flow for the
protocol, the linear step x lambda_cr(yaw 0) for the linear measure).

Full run (``make reproduce-all``): 16 modes, 1.0 s horizon, the case as shipped, yaws :data:`FULL_YAWS`,
errors :data:`FULL_ERRORS` at flow 45 deg (8 searches, about 6 min on 2 cores); campaign (``make reproduce-campaign``): every
yaw of :data:`YAWS` and the errors :data:`YAW_ERRORS` at the flows :data:`ERROR_FLOWS` (28 searches, about
20 min on 2 cores by the full run's time per search, not measured); quick: 4 modes, 0.2 s, re-check 0.4 s, yaws 0 / 45 / 90, errors +-5 deg, linear
step :data:`QUICK_LIN_STEP`.
"""
from __future__ import annotations

import time

import numpy as np

try:
    from studies import common
except ImportError:  # run as a script from studies/
    import common
from panelflutter_cli.control.config import ClosedLoopConfig, Flight
from panelflutter_cli.control.design import controller_design
from panelflutter_cli.control.early_exit import sampled_radius
from panelflutter_cli.control.schedule import GainSchedule
from panelflutter_cli.control.statespace import design_model
from panelflutter_cli.dynamics.linear import flutter_boundary
from panelflutter_cli.errors import NumericalError
from panelflutter_cli.stages.base import load_or_run
from panelflutter_cli.stages.lambda_max import LAMBDA_MAX
from panelflutter_cli.stages.parallel import compute_cases

NAME = "robust_schedule"
CASE = "isotropic_grouped_patches"
GAINS = ("exact", "fixed", "scheduled")
GRID = (0.0, 30.0, 60.0, 90.0)
FIXED_YAW = 0.0
YAWS = tuple(float(y) for y in range(0, 91, 15))
#: flow yaws of the yaw-error measure (45: mid-way between grid yaws), quick mode's
ERROR_FLOWS, QUICK_ERROR_FLOWS = (45.0, 15.0), (45.0,)
YAW_ERRORS = (-10.0, -5.0, -2.0, 2.0, 5.0, 10.0)
#: linear grid step as a fraction of lambda_cr(yaw 0) (the protocol's step), quick mode's, last grid multiple
LIN_STEP, QUICK_LIN_STEP, LIN_MAX = 0.02, 0.1, 5.0
QUICK_OV = ["modes.count=4", "modes.mn_max=[2, 2]", "simulation.duration=0.2", "simulation.recheck_duration=0.4"]
QUICK_YAWS = (0.0, 45.0, 90.0)
QUICK_ERRORS = (-5.0, 5.0)
#: the full mode of ``make reproduce-all`` (within its budget): yaws, yaw errors and their flow yaws; the
#: campaign (:func:`studies.common.campaign`, ``make reproduce-campaign``) runs YAWS, YAW_ERRORS, ERROR_FLOWS
FULL_YAWS, FULL_ERRORS, FULL_ERROR_FLOWS = (0.0, 45.0, 90.0), (-5.0, 5.0), (45.0,)


class LinearCap:
    """The linear measure of the module docstring on the common grid ``lambda_k = lambda_cr(yaw 0) (1 + step k)``,
    designs memoised by (k, yaw) so that the schedule's grid designs serve every yaw."""

    def __init__(self, model, case, step: float = LIN_STEP):
        base = ClosedLoopConfig.from_case(case, model)
        #: the design of the controller at one yaw (LQR weight and reduced order of the case; paper eq. 33)
        self.config = ClosedLoopConfig(base.controller, actuators=base.actuators, sensors=base.sensors, r=base.r,
                                       reduced_order=base.reduced_order, sample_rate_hz=base.sample_rate_hz)
        self.model, self.case, self.step = model, case, step
        self.lcr0 = float(flutter_boundary(model, 0.0, case.aero.ca).lambda_cr)
        self.memo: dict = {}

    def lam(self, k: int) -> float:
        return self.lcr0 * (1 + self.step * k)

    def _design(self, k: int, yaw: float):
        if (k, yaw) not in self.memo:
            try:
                self.memo[k, yaw] = controller_design(self.model, Flight(self.lam(k), yaw, self.case.aero.ca),
                                                      self.config)
            except NumericalError as exc:
                self.memo[k, yaw] = exc
        got = self.memo[k, yaw]
        if isinstance(got, NumericalError):
            raise got
        return got

    def __call__(self, gains: str, yaw_flow: float, yaw_measured: float) -> float:
        cfg, c = self.config, self.case
        last = float(flutter_boundary(self.model, yaw_flow, c.aero.ca).lambda_cr)
        schedule = GainSchedule(gains, FIXED_YAW, GRID)
        for k in range(1, int(round((LIN_MAX - 1) / self.step)) + 1):
            if self.lam(k) <= last:
                continue
            model_at = lambda y, k=k: design_model(self.model, self.lam(k), y, c.aero.ca, cfg.actuators,  # noqa: E731
                                                   cfg.sensors)
            try:
                d = schedule.design(lambda y, k=k: self._design(k, y), model_at, yaw_measured)
            except NumericalError:
                return last
            if sampled_radius(d, model_at(yaw_flow), cfg.controller, cfg.dt, d.ss) >= 1.0:
                return last
            last = self.lam(k)
        return last


def same_as_exact(gains: str, yaw: float) -> bool:
    """The choice is the exact design at ``yaw`` on the same plant (module docstring)."""
    return gains == "exact" or (gains == "fixed" and yaw == FIXED_YAW) or (gains == "scheduled" and yaw in GRID)


def point_case(base, gains: str, yaw_measured: float, bias: float = 0.0):
    """The case of one protocol point: measured yaw ``yaw_measured`` [deg], flow ``yaw_measured + bias``."""
    ov = base + [f"aero.yaw_deg={yaw_measured:g}", f"robust.gains={gains}", f"robust.fixed_yaw_deg={FIXED_YAW:g}",
                 f"robust.schedule_yaw_deg=[{', '.join(map(str, GRID))}]", f"robust.mismatch.yaw.bias={bias:g}"]
    return common.case(CASE, ov)


def points(yaws, errors, flows) -> list[tuple]:
    """Every (gains, measured yaw, bias) whose lambda_max search :func:`main` needs, each once."""
    pts = [("exact", y, 0.0) for y in yaws]
    pts += [(g, y, 0.0) for g in GAINS for y in yaws if not same_as_exact(g, y)]
    pts += [("scheduled", f, 0.0) for f in flows if f not in yaws]
    pts += [("scheduled", f - e, e) for f in flows for e in errors]
    return list(dict.fromkeys(pts))


def protocol_point(base, gains: str, yaw_measured: float, bias: float = 0.0, jobs: int = 1, walls=None) -> dict:
    """lambda_max of the protocol at measured yaw ``yaw_measured`` [deg], flow ``yaw_measured + bias``:
    ``lambda_max, lambda_cr, ratio, first_failure, first_failure_outcome, peak_v_first_failure`` [V],
    ``lambda_suppressed_max, monotone_ok, lambda_lin_stage`` (the stage's linear cap, exact only),
    ``evaluated, rechecks, wall_s`` (0 when read from the cache; ``walls`` the walls of a
    :func:`panelflutter_cli.stages.parallel.compute_cases` run by (gains, yaw, bias))."""
    t0 = time.perf_counter()
    res, _, cached = load_or_run(LAMBDA_MAX, point_case(base, gains, yaw_measured, bias), common.cache_dir(), jobs=jobs)
    wall = (walls or {}).get((gains, yaw_measured, bias), 0.0) if cached else time.perf_counter() - t0
    s = res.search
    ff = [h for h in s.history if h.lam == s.first_failure]
    return {"lambda_max": s.lambda_max, "lambda_cr": s.lambda_cr, "ratio": s.lambda_max / s.lambda_cr,
            "first_failure": s.first_failure, "first_failure_outcome": s.first_failure_outcome,
            "peak_v_first_failure": ff[-1].peak_voltage if ff else float("nan"),
            "lambda_suppressed_max": s.lambda_suppressed_max, "monotone_ok": s.monotone_ok,
            "lambda_lin_stage": res.lambda_lin, "evaluated": len(s.history), "rechecks": len(s.recheck),
            "wall_s": wall}


def tolerated(errors, values, ref: float, step: float) -> float:
    """Largest |e| up to which every error of ``errors`` (both signs) keeps ``value >= ref - step`` [deg]."""
    tol = 0.0
    for mag in sorted({abs(e) for e in errors}):
        if any(v < ref - step * (1 + 1e-9) for e, v in zip(errors, values) if abs(e) <= mag):
            break
        tol = mag
    return tol


def yaw_error(base, cap: LinearCap, nl: dict, yaws, flow: float, errors, lambda_step: float, jobs: int,
              walls=None) -> dict:
    """The yaw-error measure of the module docstring at flow yaw ``flow`` [deg]: ``flow, errors, error_free``
    (:func:`protocol_point` of the error-free schedule), ``nonlinear`` (one per error), ``error_free_lambda_lin``,
    ``lambda_lin``, ``tolerated_deg``, ``tolerated_linear_deg``."""
    ref = nl["scheduled"][yaws.index(flow)] if flow in yaws else protocol_point(base, "scheduled", flow, jobs=jobs,
                                                                                  walls=walls)
    pts = [protocol_point(base, "scheduled", flow - e, e, jobs, walls) for e in errors]
    ref_lin, lin = cap("scheduled", flow, flow), [cap("scheduled", flow, flow - e) for e in errors]
    return {"flow": flow, "errors": list(errors), "error_free": ref, "nonlinear": pts, "error_free_lambda_lin": ref_lin,
            "lambda_lin": lin,
            "tolerated_deg": tolerated(errors, [p["lambda_max"] for p in pts], ref["lambda_max"],
                                       lambda_step * ref["lambda_cr"]),
            "tolerated_linear_deg": tolerated(errors, lin, ref_lin, cap.step * cap.lcr0)}


def main(quick: bool = False, jobs: int = 2) -> dict:
    base = QUICK_OV if quick else []
    case = common.case(CASE, base)
    model = common.model_of(case)
    yaws, errors, flows = ((QUICK_YAWS, QUICK_ERRORS, QUICK_ERROR_FLOWS) if quick else
                           (YAWS, YAW_ERRORS, ERROR_FLOWS) if common.campaign() else
                           (FULL_YAWS, FULL_ERRORS, FULL_ERROR_FLOWS))
    lcr = [float(flutter_boundary(model, y, case.aero.ca).lambda_cr) for y in yaws]
    cap = LinearCap(model, case, QUICK_LIN_STEP if quick else LIN_STEP)
    lin = {g: [cap(g, y, y) for y in yaws] for g in GAINS}
    lin_ratio = {g: (np.array(v) / np.array(lcr)).tolist() for g, v in lin.items()}
    # the searches side by side, one worker each (a search on 2 workers keeps them 1.6-1.8 busy, measured)
    todo = points(yaws, errors, flows)
    walls = dict(zip(todo, compute_cases(LAMBDA_MAX, [point_case(base, *p) for p in todo], common.cache_dir(), jobs,
                                           progress=print)))
    exact = {y: protocol_point(base, "exact", y, walls=walls) for y in yaws}
    nl = {g: [exact[y] if same_as_exact(g, y) else protocol_point(base, g, y, walls=walls) for y in yaws]
          for g in GAINS}
    errs = [yaw_error(base, cap, nl, yaws, f, errors, case.simulation.lambda_step, 1, walls) for f in flows]
    summary = [(f"linear: {g} gains, min over yaw 0..90 of lambda_lin / lambda_cr", float(min(r)), None)
               for g, r in lin_ratio.items()]
    summary += [(f"nonlinear: {g} gains, lambda_max / lambda_cr at yaw {y:g}", p["ratio"], None)
                for g in GAINS for y, p in zip(yaws, nl[g])]
    summary += [(f"nonlinear: {g} gains, min over yaw 0..90 of lambda_max / lambda_cr",
                 float(min(p["ratio"] for p in nl[g])), None) for g in GAINS]
    for m in errs:
        f = m["flow"]
        summary += [(f"nonlinear: scheduled at flow yaw {f:g}, measured {f - e:g}: lambda_max / lambda_cr",
                     p["ratio"], None) for e, p in zip(m["errors"], m["nonlinear"])]
        summary += [(f"nonlinear: yaw error tolerated by the schedule at {f:g} deg (lambda_max within one step) [deg]",
                     m["tolerated_deg"], None),
                    (f"linear: yaw error tolerated by the schedule at {f:g} deg (lambda_lin within one step) [deg]",
                     m["tolerated_linear_deg"], None)]
    searches = {id(p): p for p in [*nl["exact"], *nl["fixed"], *nl["scheduled"]]
                + [p for m in errs for p in (m["error_free"], *m["nonlinear"])]}
    summary += [("(info) wall time of the computed lambda_max searches [s]",
                 float(sum(p["wall_s"] for p in searches.values())), None)]
    out = {"quick": quick, "yaw_deg": list(yaws), "lambda_cr": lcr, "grid": list(GRID), "fixed_yaw_deg": FIXED_YAW,
           "lin_step": cap.step, "lambda_step": case.simulation.lambda_step, "lin_lcr0": cap.lcr0, "lambda_lin": lin,
           "lambda_lin_ratio": lin_ratio, "nonlinear": nl, "yaw_error": errs, "summary": summary}
    out["campaign"] = common.campaign() and not quick
    common.save_json(common.full_name(NAME, quick), out)
    return out


def plot(out: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
    for g, c, m in (("exact", "k", "o"), ("fixed", "C3", "s"), ("scheduled", "C0", "^")):
        axs[0].plot(out["yaw_deg"], [p["ratio"] for p in out["nonlinear"][g]], color=c, marker=m, ls="-",
                    label=f"{g}: $\\lambda_{{max}}$ (protocol)")
        axs[0].plot(out["yaw_deg"], out["lambda_lin_ratio"][g], color=c, marker=m, ls="--", mfc="none", lw=0.9,
                    label=f"{g}: $\\lambda_{{lin}}$ (linear)")
    for g in out["grid"]:
        axs[0].axvline(g, color="0.85", lw=0.8)
    axs[0].set_xlabel("flow yaw [deg]")
    axs[0].set_ylabel(r"$\lambda_{max}/\lambda_{cr}$ (yaw)")
    axs[0].legend(fontsize=7)
    axs[0].set_title(f"grouped patches, LQR/EKF; fixed at {out['fixed_yaw_deg']:g} deg, schedule on "
                     f"{'/'.join(f'{g:g}' for g in out['grid'])} deg", fontsize=8)
    for m, c in zip(out["yaw_error"], ("C0", "C2")):
        e, ref = np.array([0.0] + m["errors"]), m["error_free"]
        order = np.argsort(e)
        nl = np.array([ref["ratio"]] + [p["lambda_max"] / ref["lambda_cr"] for p in m["nonlinear"]])
        lin = np.array([m["error_free_lambda_lin"]] + m["lambda_lin"]) / ref["lambda_cr"]
        axs[1].plot(e[order], nl[order], color=c, marker="^", ls="-",
                    label=f"flow {m['flow']:g} deg: $\\lambda_{{max}}$ (protocol); tolerated {m['tolerated_deg']:g} deg")
        axs[1].plot(e[order], lin[order], color=c, marker="^", ls="--", mfc="none", lw=0.9,
                    label=f"flow {m['flow']:g} deg: $\\lambda_{{lin}}$ (linear); tolerated {m['tolerated_linear_deg']:g} deg")
        axs[1].axhline(ref["ratio"] - out["lambda_step"], color=c, ls=":", lw=0.8)
    axs[1].set_xlabel("flow yaw - measured yaw [deg]")
    axs[1].set_ylabel(r"$\lambda/\lambda_{cr}$ (flow yaw), scheduled")
    axs[1].legend(fontsize=7)
    axs[1].set_title("error of the measured yaw (dotted: error-free $\\lambda_{max}$ - one grid step)", fontsize=8)
    fig.tight_layout()
    common.save_png(fig, common.full_name(NAME, out["quick"]), cases=(CASE,))


if __name__ == "__main__":
    plot(common.cli_main(main))
